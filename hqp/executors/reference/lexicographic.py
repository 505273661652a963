"""An exact lexicographic (hierarchical) QP solver in pure numpy.

The reference executor of the ``hqp`` scheme: the same mathematics as
:mod:`hqp.schemes.hqp`, solved exactly (to rounding), with no QP back-end,
no LP, no relaxation of the rows and no tie-break regularisation. It imports
nothing from the native code it checks.

Mathematics. The variable is the joint step ``δq`` (n,); with a metric factor
``S`` (``S Sᵀ = W⁻¹``, None for the identity) the solver works in
``y = S⁻¹ δq``. Level 0 is hard: ``lb ≤ δq ≤ ub``. Level i = 1..k minimises::

    ½‖J_e δq − δX_e‖² + ½ uᵀ D_i u + ½‖w‖² + ½ μ ‖N_iᵀ u‖²

subject to the box, every higher level keeping what it achieved, and
``lower_I ≤ J_I δq − δX_I − w ≤ upper_I`` (``e`` the equality rows, ``I``
the inequality rows, ``w`` their slacks). ``Z`` is an orthonormal basis of
the freedom the levels above leave (in y), ``u`` the level's step in it
(``y ← y + Z u``), ``A = J_e S Z = U diag(σ) Vᵀ``, ``α² = damping(σ)``,
``D = V diag(α²) Vᵀ`` and ``N_i`` the directions that
move none of the level's rows (unfiltered rank, :data:`RANK_TOLERANCE`).
Both act on the level's own step u, not on the point it starts from, as the
filtered inverse of the analytic stack shapes its increment (and as the
native executor does). A last level, ``min ½‖y‖²``, makes ``δq`` unique.

Singular values at or below :data:`RANK_TOLERANCE` count as zero, as in the
analytic stack; so the
level's cost depends on ``u`` only through ``z = Vᵀ u`` restricted to the
*frozen* directions (``σ > RANK_TOLERANCE``), strictly convexly,
plus the slacks. Its set of optima is therefore exactly
``{feasible u : z = z*, w = w*}``: the lower levels are restricted to the
kernel of the frozen directions (``Z`` shrinks, the point ``y`` is kept) and
the inequality rows are carried down as ``lower + w* ≤ J_I δq − δX_I ≤ upper
+ w*``. A damped direction with ``σ ≤ RANK_TOLERANCE`` counts as kernel, as
in the analytic stack: its pairing with a direction of ``u`` is arbitrary (any
orthonormal basis of a zero singular value's space serves), so ``D`` is not
defined there; the level's cost ignores it and the lower levels keep it.
``μ`` only picks the level's point; what is carried down is what the level
achieved on its rows. A level with inequality rows has many optima (moving
its rows inside their bands costs nothing); its point is the least-norm
step ``u`` among them (frozen coordinates, μ-damped ones and slacks fixed),
so that the levels below, whose filter and μ act on their own step from
this point, have one answer.

Each level first tries the unconstrained optimum (the analytic stack's
filtered step); it is the answer when it meets the box and the carried rows.
Otherwise a primal active-set method (:func:`active_set_qp`) solves the level
exactly from a feasible point: minimum-norm subspace steps (the Hessian is
only semi-definite), linearly independent working sets, Bland's rule for
both the entering and the leaving row, and a finite iteration cap.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from hqp.errors import BoundsError, InvalidInputError, NonFiniteError, NoSolutionFound, ShapeError
from hqp.executors.constants import ACTIVE_BOUND_TOLERANCE as ACTIVE_TOLERANCE
from hqp.executors.constants import (
    BLOCKING_DIRECTION_TOLERANCE,
    INDEPENDENT_ROW_TOLERANCE,
    LSTSQ_RCOND,
    RANK_TOLERANCE,
    TIE_TOLERANCE,
    WORKING_RANK_TOLERANCE,
    ZERO_ROW_TOLERANCE,
)
from hqp.executors.constants import EXACT_CLIP_TOLERANCE as CLIP_TOLERANCE
from hqp.executors.constants import EXACT_DUAL_TOLERANCE as DUAL_TOLERANCE
from hqp.executors.constants import EXACT_FEASIBILITY_TOLERANCE as FEASIBILITY_TOLERANCE
from hqp.executors.constants import EXACT_ITERATIONS_PER_ROW as ITERATIONS_PER_ROW
from hqp.executors.constants import EXACT_STEP_TOLERANCE as STEP_TOLERANCE

Damping = Callable[[np.ndarray], np.ndarray]
"""``damping(sigma) -> alpha²``: finite, ≥ 0, the same shape as ``sigma``."""

@dataclass(frozen=True)
class LexLevel:
    """One priority level.

    Attributes:
        J: Jacobian (m, n) [task units per joint unit].
        dx: Desired task displacement δX (m,) [task units].
        lower: Lower bound of ``J δq − δX`` (m,) or None (every row an
            equality). ``-inf`` for none; ``lower = upper = 0`` is an
            equality row.
        upper: Upper bound of ``J δq − δX`` (m,) or None, as ``lower``.
        damping: The level's singular-value filter ``sigma -> alpha²``
            (e.g. ``hqp.Filter(0.3, 0.1).damping``), None for none.
    """

    J: np.ndarray
    dx: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    damping: Damping | None = None


@dataclass(frozen=True)
class LexLevelResult:
    """What one level did.

    Attributes:
        singular_values: σ of ``J_e S Z`` (p,), descending.
        alpha2: The filter's α² for those σ (p,).
        rank: Number of σ above :data:`RANK_TOLERANCE`.
        residual: ``‖(J_e δq − δX_e, excess_I)‖`` at the final δq, where
            ``excess_I`` is how far ``J_I δq − δX_I`` lies outside
            ``[lower_I, upper_I]`` [task units]. For the regularisation level:
            ``‖y‖`` at the final δq.
        slack: The optimal slacks w* of the inequality rows (m_I,), or empty.
        active: (n,) int8: −1 at the lower bound, +1 at the upper bound, 0
            inside, at the δq this level produced (the final δq for the
            regularisation level), within :data:`ACTIVE_TOLERANCE`.
        status: ``"unconstrained"`` (the analytic step was feasible),
            ``"optimal"`` (active-set QP, KKT conditions met), ``"no freedom"``
            (the levels above leave nothing to move) or ``"iteration limit"``
            (the cap was hit; the point is feasible but may not be optimal).
        iterations: Active-set iterations used.
    """

    singular_values: np.ndarray
    alpha2: np.ndarray
    rank: int
    residual: float
    slack: np.ndarray
    active: np.ndarray
    status: str
    iterations: int


@dataclass(frozen=True)
class LexSolution:
    """The lexicographic optimum.

    Attributes:
        dq: The joint step δq (n,), inside ``[lb, ub]`` exactly (rounding
            noise up to :data:`CLIP_TOLERANCE` is clipped off).
        levels: One result per level, highest priority first.
        regularization: The last level, ``min ½‖y‖²``.
    """

    dq: np.ndarray
    levels: tuple[LexLevelResult, ...]
    regularization: LexLevelResult


# --------------------------------------------------------------------- the QP
def active_set_qp(R: np.ndarray, b: np.ndarray, G: np.ndarray, lo: np.ndarray,
                  hi: np.ndarray, x0: np.ndarray,
                  max_iter: int | None = None) -> tuple[np.ndarray, str, int]:
    """``min ½‖R x − b‖²`` subject to ``lo ≤ G x ≤ hi``, from a feasible ``x0``.

    A primal active-set method for a convex QP with the semi-definite Hessian
    ``RᵀR``. The objective is bounded below, so an optimum always exists.
    Each iteration minimises over the affine set of the working rows (the
    minimum-norm least-squares step ``p`` on their null space); a nonzero
    ``p`` is followed until the first blocking row (which joins the working
    set: it is independent of it since ``p`` is not tangent to it); at a
    subspace minimum the multipliers decide: optimal when none is negative,
    otherwise the row with the smallest index among the negative ones leaves
    (Bland's rule, also used to break ties between blocking rows).

    Args:
        R: Cost factor (q, v).
        b: Cost target (q,).
        G: Constraint rows (c, v).
        lo: Lower bounds (c,); ``-inf`` for none; ``lo = hi`` for equalities.
        hi: Upper bounds (c,); ``+inf`` for none.
        x0: A feasible start (v,) (rows may be violated by rounding).
        max_iter: Iteration cap; None: ``ITERATIONS_PER_ROW × (c + v) + 100``.

    Returns:
        ``(x (v,), status, iterations)`` with status ``"optimal"`` or
        ``"iteration limit"`` (then x is the last, feasible iterate).
    """
    nv = x0.shape[0]
    x = np.array(x0, dtype=float)
    norms = np.linalg.norm(G, axis=1) if G.shape[0] else np.zeros(0)
    big = max(1.0, float(norms.max(initial=0.0)))
    keep = (norms > ZERO_ROW_TOLERANCE * big) & (np.isfinite(lo) | np.isfinite(hi))
    # The scale of x from the bounds as given: a row of tiny norm has a huge
    # normalised bound, which would loosen the step test by as much.
    given = np.concatenate([lo[keep], hi[keep]])
    bound_max = float(np.abs(given[np.isfinite(given)]).max(initial=0.0))
    G = G[keep] / norms[keep, None]
    lo = lo[keep] / norms[keep]
    hi = hi[keep] / norms[keep]
    c = G.shape[0]
    if max_iter is None:
        max_iter = ITERATIONS_PER_ROW * (c + nv) + 100
    equality = lo == hi
    finite_lo, finite_hi = np.isfinite(lo), np.isfinite(hi)
    r_norm = float(np.linalg.norm(R)) if R.size else 0.0
    b_norm = float(np.linalg.norm(b))
    work: list[int] = []
    side = np.zeros(c, dtype=np.int8)  # −1 held at lo, +1 held at hi
    in_work = np.zeros(c, dtype=bool)
    # Equality rows hold from the start (x0 meets them); keep an independent subset.
    for j in np.flatnonzero(equality):
        trial = G[work + [int(j)]]
        if np.linalg.svd(trial, compute_uv=False).min() > INDEPENDENT_ROW_TOLERANCE:
            work.append(int(j))
            in_work[j] = True
            side[j] = 1
    for it in range(1, max_iter + 1):
        # Scaled by the iterate, not the start: an ill-conditioned level's optimum can lie
        # 1e5 from it, where the rounding of p and of the multipliers grows with |x|.
        x_scale = 1.0 + float(np.linalg.norm(x)) + bound_max
        dual_scale = 1.0 + r_norm * (r_norm * x_scale + b_norm)
        if work:
            Gw = G[work]
            _, s, Vt = np.linalg.svd(Gw, full_matrices=True)
            Y = Vt[int(np.count_nonzero(s > WORKING_RANK_TOLERANCE)):].T
        else:
            Gw = np.zeros((0, nv))
            Y = np.eye(nv)
        if Y.shape[1] and R.shape[0]:
            v = np.linalg.lstsq(R @ Y, b - R @ x, rcond=LSTSQ_RCOND)[0]
            p = Y @ v
        else:
            p = np.zeros(nv)
        p_norm = float(np.linalg.norm(p))
        # A step that changes the cost by no more than its rounding is zero too: along a
        # tiny singular value of R Y the least-squares step is rounding noise divided by it.
        if (p_norm <= STEP_TOLERANCE * x_scale
                or float(np.linalg.norm(R @ p)) <= STEP_TOLERANCE * (r_norm * x_scale + b_norm)):
            if not work:
                return x, "optimal", it
            grad = R.T @ (R @ x - b)
            lam = np.linalg.lstsq(Gw.T, -grad, rcond=LSTSQ_RCOND)[0]
            nu = side[work] * lam  # ≥ 0 at a KKT point
            leaving = [j for j, m in zip(work, nu, strict=True)
                       if not equality[j] and m < -DUAL_TOLERANCE * dual_scale]
            if not leaving:
                return x, "optimal", it
            j = min(leaving)  # Bland
            work.remove(j)
            in_work[j] = False
            side[j] = 0
            continue
        Gp = G @ p
        Gx = G @ x
        free = ~in_work
        tol_dir = BLOCKING_DIRECTION_TOLERANCE * p_norm
        ratio = np.full(c, np.inf)
        up = free & finite_hi & (Gp > tol_dir)
        down = free & finite_lo & (Gp < -tol_dir)
        ratio[up] = np.maximum(hi[up] - Gx[up], 0.0) / Gp[up]
        ratio[down] = np.maximum(Gx[down] - lo[down], 0.0) / -Gp[down]
        t = float(ratio.min(initial=np.inf))
        if t >= 1.0:
            x = x + p
            continue
        ties = np.flatnonzero(ratio <= t * (1.0 + TIE_TOLERANCE) + 1e-300)
        j = int(ties.min())  # Bland
        x = x + t * p
        work.append(j)
        in_work[j] = True
        side[j] = 1 if up[j] else -1
    return x, "iteration limit", max_iter


# ----------------------------------------------------------------- the cascade
def solve_lexicographic(levels: Sequence[LexLevel], lb: np.ndarray | None,
                        ub: np.ndarray | None, S: np.ndarray | None = None,
                        null_damping: float = 0.0) -> LexSolution:
    """Solve a hierarchy of levels under the box ``lb ≤ δq ≤ ub``, exactly.

    Args:
        levels: The priority levels, highest first.
        lb: Lower bounds of δq (n,) [joint units], ``-inf`` allowed; None for none.
            ``lb > 0`` is legal (a joint outside its range is pulled back).
        ub: Upper bounds of δq (n,), ``+inf`` allowed; None for none.
        S: Metric factor (n, n) with ``S Sᵀ = W⁻¹`` (invertible), or None for
            the identity.
        null_damping: μ ≥ 0 of ``½ μ ‖N_iᵀ y‖²`` (see the module doc); 0 gives
            the exact lexicographic optimum.

    Returns:
        The step δq (n,), inside the box (only rounding noise, at most
        :data:`CLIP_TOLERANCE` relative, is clipped off), and one
        :class:`LexLevelResult` per level and for the regularisation.

    Raises:
        ShapeError: An array has the wrong shape.
        NonFiniteError: J, δX or S hold NaN/inf, or a bound holds NaN.
        BoundsError: ``lb > ub`` or ``lower > upper`` somewhere.
        InvalidInputError: μ is negative or not finite, or a damping callable
            returns bad values.
        NoSolutionFound: The final δq leaves the box by more than rounding
            (a bug: every iterate is feasible).
    """
    levels = tuple(levels)
    n = _check_levels(levels, lb, ub, S)
    levels = tuple(_as_arrays(lv) for lv in levels)
    lb = np.full(n, -np.inf) if lb is None else np.asarray(lb, dtype=float)
    ub = np.full(n, np.inf) if ub is None else np.asarray(ub, dtype=float)
    if lb.shape != (n,) or ub.shape != (n,):
        raise ShapeError(f"lb and ub must have shape ({n},), got {lb.shape} and {ub.shape}")
    if np.any(np.isnan(lb)) or np.any(np.isnan(ub)):
        raise NonFiniteError("lb/ub hold NaN; use -inf/+inf for no bound")
    if np.any(lb > ub):
        raise BoundsError(f"lb > ub at joints {np.flatnonzero(lb > ub).tolist()}")
    mu = float(null_damping)
    if not (np.isfinite(mu) and mu >= 0.0):
        raise InvalidInputError(f"null_damping must be finite and >= 0, got {null_damping!r}")
    cascade = _Cascade(n, lb, ub, None if S is None else np.asarray(S, dtype=float), mu)
    raw = [cascade.level(lv) for lv in levels]
    reg = cascade.regularize()
    dq = cascade.finish()
    results = tuple(
        LexLevelResult(sv, a2, rank, _residual(lv, dq), w, active, status, iters)
        for lv, (sv, a2, rank, w, active, status, iters) in zip(levels, raw, strict=True))
    sv, a2, rank, w, _, status, iters = reg
    y = cascade.y
    regularization = LexLevelResult(sv, a2, rank, float(np.linalg.norm(y)), w,
                                    _sides(dq, lb, ub), status, iters)
    return LexSolution(dq=dq, levels=results, regularization=regularization)


class _Cascade:
    """The state between levels: point y, free basis Z, carried rows."""

    def __init__(self, n: int, lb: np.ndarray, ub: np.ndarray, S: np.ndarray | None,
                 mu: float):
        self.n, self.lb, self.ub, self.S, self.mu = n, lb, ub, S, mu
        self.boxed = np.flatnonzero(np.isfinite(lb) | np.isfinite(ub))
        self.y = np.zeros(n)
        self.Z = np.eye(n)
        self.C = np.zeros((0, n))  # carried rows on δq: c_lo ≤ C δq ≤ c_hi
        self.c_lo = np.zeros(0)
        self.c_hi = np.zeros(0)
        self.started = False  # False until a level has produced a feasible point
        self.row_scale = 0.0  # set by _rows
        finite = np.concatenate([np.abs(lb[np.isfinite(lb)]), np.abs(ub[np.isfinite(ub)])])
        self.box_scale = 1.0 + float(finite.max(initial=0.0))

    def to_dq(self, y: np.ndarray) -> np.ndarray:
        return y if self.S is None else self.S @ y

    # ------------------------------------------------------------ constraints
    def _rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Box and carried rows on u: ``lo ≤ G u ≤ hi`` around the current point.

        Also sets :attr:`row_scale`, the size of the terms ``lo`` and ``hi`` are
        differences of (their rounding grows with it).
        """
        SZ = self.Z if self.S is None else self.S @ self.Z
        dq0 = self.to_dq(self.y)
        box = self.boxed
        G = np.vstack([SZ[box], self.C @ SZ])
        shift = self.C @ dq0
        lo = np.concatenate([self.lb[box] - dq0[box], self.c_lo - shift])
        hi = np.concatenate([self.ub[box] - dq0[box], self.c_hi - shift])
        # |C| |δq0|: the rounding of C δq0 grows with its terms, not with its value.
        self.row_scale = max(_largest(dq0[box]), _largest(np.abs(self.C) @ np.abs(dq0)),
                             _largest(self.c_lo), _largest(self.c_hi))
        return G, lo, hi

    def _meets(self, v: np.ndarray, lo: np.ndarray, hi: np.ndarray, scale: float = 0.0) -> bool:
        """Whether ``lo ≤ v ≤ hi`` up to rounding (``scale``: the size of the bounds' terms)."""
        tol = FEASIBILITY_TOLERANCE * (self.box_scale + float(np.abs(v).max(initial=0.0))
                                       + scale)
        return bool(np.all(v >= lo - tol) and np.all(v <= hi + tol))

    def _start(self, G: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """A feasible u: 0 when the current point is feasible, else the box projection.

        Only the first QP can start outside: before any level has produced a
        point, y = 0 may violate the box (``lb > 0``); then nothing is carried
        and Z is the identity, so ``y = S⁻¹ clip(0, lb, ub)`` is feasible.
        """
        r = self.Z.shape[1]
        if self._meets(np.zeros(G.shape[0]), lo, hi, self.row_scale):
            return np.zeros(r)
        rounding = CLIP_TOLERANCE * (self.box_scale + self.row_scale)
        if self.started and np.all(lo <= rounding) and np.all(hi >= -rounding):
            # The rounding of an accepted point (S Z u against S y: up to 7e-12
            # with an inertia metric); the QP's start absorbs it.
            return np.zeros(r)
        if self.started or self.C.shape[0] or r != self.n:
            raise NoSolutionFound("the point the levels above reached violates their "
                                  "constraints (a bug)", level=0, status="infeasible start")
        dq = np.clip(self.to_dq(self.y), self.lb, self.ub)
        y = dq if self.S is None else np.linalg.solve(self.S, dq)
        return self.Z.T @ (y - self.y)

    # ----------------------------------------------------------------- levels
    def level(self, lv: LexLevel):
        """Solve one level; returns (σ, α², rank, w*, active, status, iterations)."""
        Z = self.Z
        r = Z.shape[1]
        J = np.asarray(lv.J, dtype=float)
        dx = np.asarray(lv.dx, dtype=float)
        Jt = J if self.S is None else J @ self.S
        eq = _equality_rows(lv)
        ineq = ~eq
        A = Jt[eq] @ Z
        r_e = dx[eq] - Jt[eq] @ self.y
        U, s, Vt = _svd(A)
        p = s.size
        alpha2 = _damping(lv, s)
        rank = int(np.count_nonzero(s > RANK_TOLERANCE))
        # Directions the level's cost sees (frozen below), the analytic gains.
        d2 = s * s + alpha2
        frozen = s > RANK_TOLERANCE
        # The analytic stack's gains, to the bit (including the tiny gain of a
        # damped σ ≤ RANK_TOLERANCE, which the cost below treats as kernel).
        gains = np.zeros(p)
        np.divide(s, d2, out=gains, where=d2 > RANK_TOLERANCE**2)
        gains[(s <= RANK_TOLERANCE) & (alpha2 == 0.0)] = 0.0
        c = U[:, :p].T @ r_e
        # D and μ act on the level's own step u (as the filtered stack's
        # increment does), not on the point it starts from: zeta = 0.
        zeta = np.zeros(r)
        zeta_p = Vt[:p] @ zeta
        pull = np.zeros(p)
        np.divide(alpha2 * zeta_p, d2, out=pull, where=frozen)
        u = Vt[:p].T @ (gains * c - pull)
        M_I = Jt[ineq] @ Z
        N = _kernel(np.vstack([A, M_I])) if self.mu > 0.0 else np.zeros((r, 0))
        u = u - N @ (N.T @ zeta)  # μ's optimum on N (nothing when zeta = 0)
        r_I = dx[ineq] - Jt[ineq] @ self.y
        lo_I = (lv.lower[ineq] + r_I) if ineq.any() else np.zeros(0)
        hi_I = (lv.upper[ineq] + r_I) if ineq.any() else np.zeros(0)
        m_I = int(ineq.sum())
        w = np.zeros(m_I)
        status, iters = ("unconstrained", 0) if r else ("no freedom", 0)
        G, lo, hi = self._rows()
        level_scale = max(_largest(dx[ineq]), _largest(np.abs(Jt[ineq]) @ np.abs(self.y)),
                          _largest(lo_I), _largest(hi_I))
        if r and not (self._meets(G @ u, lo, hi, self.row_scale)
                      and self._meets(M_I @ u, lo_I, hi_I, level_scale)):
            # The level's QP in x = (u, w).
            d = np.sqrt(np.where(frozen, d2, 0.0))
            target = np.zeros(p)
            np.divide(s * c - alpha2 * zeta_p, d, out=target, where=frozen)
            R_u = [d[:, None] * Vt[:p]]
            b_u = [target]
            if self.mu > 0.0:
                R_u.append(np.sqrt(self.mu) * N.T)
                b_u.append(-np.sqrt(self.mu) * (N.T @ zeta))
            R_u = np.vstack(R_u)
            R = np.block([[R_u, np.zeros((R_u.shape[0], m_I))],
                          [np.zeros((m_I, r)), np.eye(m_I)]])
            b = np.concatenate(b_u + [np.zeros(m_I)])
            GG = np.block([[G, np.zeros((G.shape[0], m_I))], [M_I, -np.eye(m_I)]])
            LL = np.concatenate([lo, lo_I])
            HH = np.concatenate([hi, hi_I])
            u0 = self._start(G, lo, hi)
            v0 = M_I @ u0
            x0 = np.concatenate([u0, v0 - np.clip(v0, lo_I, hi_I)])
            x, status, iters = active_set_qp(R, b, GG, LL, HH, x0)
            u, w = x[:r], x[r:]
            if m_I:
                u, w, more = _least_norm_point(u, G, lo, hi, Vt[:p][frozen],
                                               N if self.mu > 0.0 else np.zeros((r, 0)),
                                               M_I, lo_I, hi_I)
                iters += more
        elif not r and m_I:
            w = -np.clip(np.zeros(m_I), lo_I, hi_I)  # u = 0: the slacks in closed form
        self.y = self.y + Z @ u
        self.started = True
        if m_I:
            self.C = np.vstack([self.C, J[ineq]])
            self.c_lo = np.concatenate([self.c_lo, lv.lower[ineq] + dx[ineq] + w])
            self.c_hi = np.concatenate([self.c_hi, lv.upper[ineq] + dx[ineq] + w])
        keep = np.ones(r, dtype=bool)
        keep[:p] = ~frozen
        self.Z = Z @ Vt[keep].T
        return s, alpha2, rank, w, _sides(self.to_dq(self.y), self.lb, self.ub), status, iters

    def regularize(self):
        """Last level: ``min ½‖y‖²`` over what remains."""
        r = self.Z.shape[1]
        u = -self.Z.T @ self.y
        status, iters = ("unconstrained", 0) if r else ("no freedom", 0)
        G, lo, hi = self._rows()
        if r and not self._meets(G @ u, lo, hi, self.row_scale):
            u, status, iters = active_set_qp(np.eye(r), -self.Z.T @ self.y, G, lo, hi,
                                             self._start(G, lo, hi))
        self.y = self.y + self.Z @ u
        self.started = True
        return np.ones(r), np.zeros(r), r, np.zeros(0), None, status, iters

    def finish(self) -> np.ndarray:
        """The final δq, rounding noise clipped off the box."""
        dq = self.to_dq(self.y)
        excess = float(np.maximum(self.lb - dq, dq - self.ub).max(initial=0.0))
        if excess > CLIP_TOLERANCE * self.box_scale:
            raise NoSolutionFound(f"the step leaves its bounds by {excess:.2e} (a bug: "
                                  "every iterate is feasible)", level=0,
                                  status="bound violation")
        return np.clip(dq, self.lb, self.ub)


def _least_norm_point(u, G, lo, hi, Vf, N, M_I, lo_I, hi_I):
    """The least-norm step among a level's optima, from one optimum ``u``.

    With inequality rows a level's optimum is not unique: a step that moves
    its inequality rows inside their bands costs nothing. Its optimal set is
    ``{u feasible : Vfᵀu = Vfᵀu*, Nᵀu = Nᵀu*, excess of M_I u = w*}`` (the
    frozen coordinates, the μ-damped ones and the slacks are unique); the
    level's point is the least-norm ``u`` in it, so that the levels below
    (whose filter and μ act on their own step from this point) do not depend
    on how the QP was solved.

    Returns:
        ``(u, w*, iterations)``.
    """
    v = M_I @ u
    w = v - np.clip(v, lo_I, hi_I)
    fixed = np.vstack([Vf, N.T])
    f = fixed @ u
    G2 = np.vstack([G, fixed, M_I])
    lo2 = np.concatenate([lo, f, lo_I + w])
    hi2 = np.concatenate([hi, f, hi_I + w])
    r = u.shape[0]
    x, _, iters = active_set_qp(np.eye(r), np.zeros(r), G2, lo2, hi2, u)
    return x, w, iters


# -------------------------------------------------------------------- helpers
def _svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD of an (m, r) matrix; empty factors of the right shapes if empty."""
    m, r = A.shape
    if m == 0 or r == 0:
        return np.eye(m), np.zeros(0), np.eye(r)
    return np.linalg.svd(A, full_matrices=True)


def _kernel(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis (r, r − rank) of the kernel of A (rank tolerance)."""
    _, s, Vt = _svd(A)
    return Vt[int(np.count_nonzero(s > RANK_TOLERANCE)):].T


def _as_arrays(lv: LexLevel) -> LexLevel:
    """The level with float arrays (validated already)."""
    def arr(a):
        return None if a is None else np.asarray(a, dtype=float)
    return LexLevel(np.asarray(lv.J, dtype=float), np.asarray(lv.dx, dtype=float),
                    arr(lv.lower), arr(lv.upper), lv.damping)


def _equality_rows(lv: LexLevel) -> np.ndarray:
    m = np.asarray(lv.J).shape[0]
    if lv.lower is None:
        return np.ones(m, dtype=bool)
    return (lv.lower == 0.0) & (lv.upper == 0.0)


def _damping(lv: LexLevel, s: np.ndarray) -> np.ndarray:
    if lv.damping is None:
        return np.zeros_like(s)
    a2 = np.asarray(lv.damping(s), dtype=float)
    if a2.shape != s.shape or not np.all(np.isfinite(a2)) or np.any(a2 < 0):
        raise InvalidInputError(f"damping returned {a2!r} for sigma {s!r}; it must return "
                                "finite values >= 0 of the same shape")
    return a2


def _largest(v: np.ndarray) -> float:
    """The largest finite ``|v_i|`` (0 for none)."""
    finite = np.abs(v[np.isfinite(v)])
    return float(finite.max(initial=0.0))


def _sides(dq: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """(n,) int8: +1 at the upper bound, −1 at the lower, 0 inside."""
    out = np.zeros(dq.shape[0], dtype=np.int8)
    out[np.isfinite(lb) & (dq <= lb + ACTIVE_TOLERANCE)] = -1
    out[np.isfinite(ub) & (dq >= ub - ACTIVE_TOLERANCE)] = 1
    return out


def _residual(lv: LexLevel, dq: np.ndarray) -> float:
    v = np.asarray(lv.J, dtype=float) @ dq - np.asarray(lv.dx, dtype=float)
    if lv.lower is None:
        return float(np.linalg.norm(v))
    excess = np.maximum(np.maximum(lv.lower - v, v - lv.upper), 0.0)
    return float(np.linalg.norm(excess))


def _check_levels(levels: tuple[LexLevel, ...], lb, ub, S) -> int:
    """Validate shapes and values; returns n."""
    if levels:
        n = np.asarray(levels[0].J).shape[-1]
    elif lb is not None:
        n = np.asarray(lb).shape[0]
    elif ub is not None:
        n = np.asarray(ub).shape[0]
    elif S is not None:
        n = np.asarray(S).shape[0]
    else:
        raise InvalidInputError("no level, bound or metric: the size n is unknown")
    for i, lv in enumerate(levels, start=1):
        J, dx = np.asarray(lv.J), np.asarray(lv.dx)
        if J.ndim != 2 or J.shape[1] != n:
            raise ShapeError(f"level {i}: J has shape {J.shape}, expected (m, {n})")
        m = J.shape[0]
        if dx.shape != (m,):
            raise ShapeError(f"level {i}: dx has shape {dx.shape}, expected ({m},)")
        if not (np.all(np.isfinite(J)) and np.all(np.isfinite(dx))):
            raise NonFiniteError(f"level {i}: J or dx has non-finite entries")
        if (lv.lower is None) != (lv.upper is None):
            raise InvalidInputError(f"level {i}: give both lower and upper, or neither")
        if lv.lower is not None:
            lo, hi = np.asarray(lv.lower), np.asarray(lv.upper)
            if lo.shape != (m,) or hi.shape != (m,):
                raise ShapeError(f"level {i}: lower/upper must have shape ({m},)")
            if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
                raise NonFiniteError(f"level {i}: lower/upper hold NaN")
            if np.any(lo > hi):
                raise BoundsError(f"level {i}: lower > upper at rows "
                                  f"{np.flatnonzero(lo > hi).tolist()}")
    if S is not None:
        S = np.asarray(S)
        if S.shape != (n, n):
            raise ShapeError(f"S has shape {S.shape}, expected ({n}, {n})")
        if not np.all(np.isfinite(S)):
            raise NonFiniteError("S has non-finite entries")
    return n
