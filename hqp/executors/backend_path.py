"""The QP back-end path of the hierarchical QP: every level's QP by the back-end chain.

Runs when the native core does not settle a step by itself: ``active_set=False``
(every level's QP to the back-ends), or a level where the core's active set hit
its iteration cap. The cascade is the lexicographic one of
``docs/mathematics.md`` §4, in numpy: each level's unconstrained step where it
is feasible, else its QP by the back-ends of the fallback chain in order
(proxsuite, daqp, qpsolvers, outside plugins), each answer polished into the
exact optimum of its active rows by :mod:`hqp.executors.qp_active_set`. What
makes back-end QPs well-posed — implicit equalities removed, rows relaxed by
``QP_RELAXATION``, solver noise clipped — is in ``docs/decisions.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hqp.errors import NoSolutionFound
from hqp.executors.constants import (
    ACTIVE_SET_ITERATIONS,
    ACTIVE_SET_TOLERANCE,
    ACTIVE_TOLERANCE,
    CLIP_TOLERANCE,
    FEASIBILITY_TOLERANCE,
    NNLS_ITERATIONS_PER_ROW,
    POLISH_ITERATIONS_PER_ROW,
    PROXIMAL_ITERATIONS,
    PROXIMAL_TOLERANCE,
    QP_RELAXATION,
    TIE_BREAK,
)
from hqp.executors.qp_active_set import active_set_qp, active_sides, primal_active_set_qp
from hqp.linalg import numerical_rank, svd
from hqp.problem import LevelProblem, LevelReport, StepProblem, StepResult
from hqp.qp import QpBackend


def solve_on_backends(problem: StepProblem, backends: Sequence[QpBackend], null_damping: float,
                      on_failure: str) -> StepResult:
    """One hqp step with every level's QP solved by the QP back-end chain.

    Args:
        problem: The step, with its joint bounds (or none).
        backends: The fallback chain: QP back-ends tried in order on each
            level's QP until one returns a point that verifies (empty: none,
            and a level that needs a QP fails).
        null_damping: μ of the free-motion damping (see :data:`~hqp.executors.
            constants.NULL_DAMPING`); below the tie-break proximal iterations
            reach the exact optimum.
        on_failure: ``"degrade"``: when every back-end fails at level k, keep
            what levels < k achieved (their point, then the regularisation
            over their remaining freedom), report the failure in level k's
            report and return ``status="degraded"``; ``"raise"``: raise.

    Returns:
        The step (``executor="QP back-ends"``, no warm start: the next step
        of the native core starts cold).

    Raises:
        NoSolutionFound: Every back-end failed on a level (``on_failure="raise"``).
    """
    k = problem.k
    lb, ub = problem.lower, problem.upper
    cascade = Cascade(problem.nv, problem.metric_factor, lb, ub, backends,
                      list(problem.joint_names), null_damping)
    levels = problem.levels
    reports: list[LevelReport] = []
    status = "ok"
    for i, lv in enumerate(levels, start=1):
        try:
            reports.append(cascade.level(i, lv))
        except NoSolutionFound as exc:
            if on_failure == "raise":
                raise
            # Levels < i are met exactly by the current point, which is
            # feasible: keep it for level i and below (the regularisation
            # below then picks the smallest such step over their freedom).
            status = "degraded"
            reports += [_failed_report(cascade, j, lv_j, exc, i)
                        for j, lv_j in enumerate(levels[i - 1:], start=i)]
            break
    reg = cascade.regularize(k + 1)
    dq = cascade.dq()
    if lb is not None:
        if status == "degraded":
            # The point of the levels above is feasible up to the back-ends'
            # noise, or δq = 0 when level 1 failed (then its pull-back of
            # joints outside their range is the box's nearest point).
            dq = np.clip(dq, lb, ub)
        else:
            try:
                dq = cascade.clip(dq, k + 1)
            except NoSolutionFound as exc:
                if on_failure == "raise":
                    raise
                excess = np.maximum(lb - dq, dq - ub).max(initial=0.0)
                status = "degraded"
                reg.status += (f"; degraded: the step left its bounds by {excess:.1e} "
                               f"(> {CLIP_TOLERANCE:.0e}), clipped ({exc.status})")
                dq = np.clip(dq, lb, ub)
    for lv, rep in zip(levels, reports, strict=True):
        rep.residual = _residual(lv, dq)
    return StepResult(dq=dq, levels=reports, scheme="hqp",
                      extras={"regularization": reg, "lower": lb, "upper": ub},
                      problem=problem, status=status, executor="QP back-ends")


NO_WARM_START = None
"""The warm start of the back-end path: none (every level's QP starts cold)."""


def _backend_result(problem: StepProblem, backends: Sequence[QpBackend], null_damping: float,
                    warm: None, active_set_iterations: int, on_failure: str) -> StepResult:
    """:func:`solve_on_backends` under the arguments :mod:`hqp.executors.native.run` passes.

    Args:
        problem: See :func:`solve_on_backends`.
        backends: See :func:`solve_on_backends`.
        null_damping: See :func:`solve_on_backends`.
        warm: :data:`NO_WARM_START`, the only one the back-end path takes.
        active_set_iterations: 0: the native core's active set has run before
            (or ``active_set=False``), the back-ends solve every level's QP.
        on_failure: See :func:`solve_on_backends`.

    Raises:
        ValueError: Another warm start or iteration count (a caller's bug).
    """
    if warm is not NO_WARM_START or active_set_iterations != 0:
        raise ValueError("the QP back-end path starts cold: warm=NO_WARM_START, "
                         f"active_set_iterations=0 (got {warm!r}, {active_set_iterations!r})")
    return solve_on_backends(problem, backends, null_damping, on_failure)


def _failed_report(cascade: Cascade, index: int, lv, exc: NoSolutionFound,
                   failed: int) -> LevelReport:
    """The report of level ``index`` of a degraded step (every back-end failed at ``failed``)."""
    if index == failed:
        status = (f"degraded: every QP back-end failed ({exc.status if not exc.attempts else ''}"
                  + " → ".join(f"{a}: {b}" for a, b in exc.attempts)
                  + "); kept the point of the levels above")
    else:
        status = f"degraded: not solved (every QP back-end failed at level {failed})"
    return LevelReport(name=lv.name, dim=lv.dim, residual=0.0, singular_values=np.zeros(0),
                       rank=0, damping=np.zeros(0), threshold=lv.filter.threshold,
                       active_bounds=cascade._active(cascade.dq()), status=status,
                       iterations=0, solve_time=0.0, qp_skipped=False)


class Cascade:
    """State of the lexicographic cascade while one step is solved.

    Args:
        n: Number of joints nv.
        S: The metric factor ``δq = S y`` (nv, nv), or None for the identity.
        lb, ub: Step bounds (nv,), or None for none.
        solvers: The fallback chain of QP back-ends.
        names: Joint names (nv), for the reports' active bounds.
        null_damping: μ of the free-motion damping.
    """

    def __init__(self, n, S, lb, ub, solvers, names, null_damping):
        # Exact mode (null_damping < TIE_BREAK): each level's QP gets the
        # tie-break curvature on the kernel of its equality rows (positive
        # definite, so every QP has one optimum) and proximal iterations then
        # move that curvature onto the previous iterate, so that the fixed
        # point is an exact optimum of the level with the damping asked for
        # (docs/mathematics.md §4).
        self.exact = null_damping < TIE_BREAK
        self.null_damping = null_damping
        self.n, self.S, self.lb, self.ub = n, S, lb, ub
        # The fallback chain: each level's QP goes to these in order until one
        # returns a point that verifies (see _qp).
        self.solvers, self.names = tuple(solvers), names
        self.y = np.zeros(n)
        self.Z = np.eye(n)
        # Carried inequality rows on δq: lo ≤ C δq ≤ hi.
        self.C = np.zeros((0, n))
        self.c_lo = np.zeros(0)
        self.c_hi = np.zeros(0)
        # False until a level has produced a point: before that the current
        # point is δq = 0, which violates the bounds of joints outside their
        # limits by a genuine pull-back, not by solver noise (see _qp).
        self.reached = False
        if lb is not None:  # fixed for the step: precomputed for the hot checks
            self._lo_tol = lb - FEASIBILITY_TOLERANCE
            self._hi_tol = ub + FEASIBILITY_TOLERANCE
            self._at_lo = np.isfinite(lb)
            self._at_hi = np.isfinite(ub)

    # ------------------------------------------------------------ helpers
    def _feasible(self, step: np.ndarray) -> bool:
        """Whether the current δq plus ``step`` (nv,) meets the box and carried rows.

        The same test as ``l ≤ M u ≤ h`` on the QP rows, without building M:
        the common case (the analytic step is feasible) stays cheap.
        """
        dq = self.dq() + step
        if self.lb is not None and not ((dq >= self._lo_tol).all()
                                        and (dq <= self._hi_tol).all()):
            return False
        if self.C.shape[0]:
            v = self.C @ dq
            return bool((v >= self.c_lo - FEASIBILITY_TOLERANCE).all()
                        and (v <= self.c_hi + FEASIBILITY_TOLERANCE).all())
        return True

    def to_dq(self, y: np.ndarray) -> np.ndarray:
        """``δq = S y``."""
        return y if self.S is None else self.S @ y

    def dq(self) -> np.ndarray:
        """The current point as δq (nv,)."""
        return self.to_dq(self.y)

    def _rows_in_u(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Constraints of the current level on u: l ≤ M u ≤ h (box + carried)."""
        SZ = self.Z if self.S is None else self.S @ self.Z
        dq0 = self.dq()
        blocks, lo, hi = [], [], []
        if self.lb is not None:
            blocks.append(SZ)
            lo.append(self.lb - dq0)
            hi.append(self.ub - dq0)
        if self.C.shape[0]:
            blocks.append(self.C @ SZ)
            shift = self.C @ dq0
            lo.append(self.c_lo - shift)
            hi.append(self.c_hi - shift)
        if not blocks:
            r = self.Z.shape[1]
            return np.zeros((0, r)), np.zeros(0), np.zeros(0)
        return np.vstack(blocks), np.concatenate(lo), np.concatenate(hi)

    def _active(self, dq: np.ndarray) -> tuple[str, ...]:
        if self.lb is None:
            return ()
        return tuple(self.names[i] for i in np.flatnonzero(active_sides(dq, self.lb, self.ub)))

    # -------------------------------------------------------------- levels
    def level(self, index: int, lv: LevelProblem) -> LevelReport:
        """Solve level ``index`` (1-based) and restrict the freedom to its optimal set."""
        if lv.lower is None:
            return self._equality_level(index, lv)
        eq = lv.equality_rows
        Jt = lv.J if self.S is None else lv.J @ self.S
        r = self.Z.shape[1]
        A_full = Jt @ self.Z
        A_e = A_full[eq]
        r_e = lv.dx[eq] - Jt[eq] @ self.y
        U, s, Vt = svd(A_e)
        gains, alpha2 = lv.filter.gains(s)
        p = s.size
        rank = numerical_rank(s)
        u = Vt[:p].T @ (gains * (U[:, :p].T @ r_e))
        ineq = ~eq
        J_I, r_I = Jt[ineq] @ self.Z, lv.dx[ineq] - Jt[ineq] @ self.y
        lo_I = (lv.lower[ineq] + r_I) if ineq.any() else np.zeros(0)
        hi_I = (lv.upper[ineq] + r_I) if ineq.any() else np.zeros(0)
        w = np.zeros(int(ineq.sum()))
        status, iters, elapsed, skipped = "unconstrained", 0, 0.0, True
        if r and not (self._feasible(self.to_dq(self.Z @ u)) and _within(J_I @ u, lo_I, hi_I)):
            M, m_lo, m_hi = self._rows_in_u()
            H, P = self._level_hessian(A_e, Vt, p, rank, alpha2,
                                       None if not ineq.any() else np.vstack([A_e, J_I]))
            g = -A_e.T @ r_e
            u, w, status, iters, elapsed = self._qp(index, H, g, M, m_lo, m_hi, J_I, lo_I, hi_I)
            if P is not None:
                u, w = self._proximal(H, g, P, M, m_lo, m_hi, J_I, lo_I, hi_I, u, w)
            if ineq.any():
                u, w = self._least_norm_point(u, M, m_lo, m_hi, Vt[:rank],
                                              _kernel(np.vstack([A_e, J_I]))
                                              if self.null_damping > 0.0 else np.zeros((r, 0)),
                                              J_I, lo_I, hi_I)
            skipped = False
        self.y = self.y + self.Z @ u
        self.reached = True
        if ineq.any():
            J_dq = lv.J[ineq]
            self.C = np.vstack([self.C, J_dq])
            self.c_lo = np.concatenate([self.c_lo, lv.lower[ineq] + lv.dx[ineq] + w])
            self.c_hi = np.concatenate([self.c_hi, lv.upper[ineq] + lv.dx[ineq] + w])
        self.Z = self.Z @ Vt[rank:].T
        s_report = s if not ineq.any() else np.linalg.svd(A_full, compute_uv=False)
        a_report = alpha2 if not ineq.any() else np.zeros_like(s_report)
        return LevelReport(
            name=lv.name, dim=lv.dim, residual=0.0, singular_values=s_report,
            rank=rank if not ineq.any() else numerical_rank(s_report), damping=a_report,
            threshold=lv.filter.threshold, active_bounds=self._active(self.dq()),
            status=status, iterations=iters, solve_time=elapsed, qp_skipped=skipped,
        )

    def _equality_level(self, index: int, lv: LevelProblem) -> LevelReport:
        """:meth:`level` for a level of equality rows only (the common case)."""
        Jt = lv.J if self.S is None else lv.J @ self.S
        r = self.Z.shape[1]
        A = Jt @ self.Z
        res = lv.dx - Jt @ self.y
        U, s, Vt = svd(A)
        gains, alpha2 = lv.filter.gains(s)
        p = s.size
        rank = numerical_rank(s)
        u = Vt[:p].T @ (gains * (U[:, :p].T @ res))
        step = self.Z @ u
        status, iters, elapsed, skipped = "unconstrained", 0, 0.0, True
        if r and not self._feasible(self.to_dq(step)):
            M, m_lo, m_hi = self._rows_in_u()
            H, P = self._level_hessian(A, Vt, p, rank, alpha2, None)
            g = -A.T @ res
            empty = np.zeros((0, r))
            u, _, status, iters, elapsed = self._qp(index, H, g, M, m_lo, m_hi, empty,
                                                    np.zeros(0), np.zeros(0))
            if P is not None:
                u, _ = self._proximal(H, g, P, M, m_lo, m_hi, empty, np.zeros(0), np.zeros(0),
                                      u, np.zeros(0))
            step = self.Z @ u
            skipped = False
        self.y = self.y + step
        self.reached = True
        self.Z = self.Z @ Vt[rank:].T
        return LevelReport(
            name=lv.name, dim=lv.dim, residual=0.0, singular_values=s, rank=rank,
            damping=alpha2, threshold=lv.filter.threshold, active_bounds=self._active(self.dq()),
            status=status, iterations=iters, solve_time=elapsed, qp_skipped=skipped,
        )

    def _level_hessian(self, A_e, Vt, p, rank, alpha2, rows_all):
        """``A_eᵀA_e + D`` (the level's filter) ``+ μ N Nᵀ`` (free-motion damping).

        Returns:
            ``(H, P)``: the Hessian (r, r) and, in exact mode, the projector
            ``P`` (r, r) on the kernel of the equality rows that carries the
            tie-break curvature (None otherwise).
        """
        H = A_e.T @ A_e
        if rank:
            # The filter on the directions with σ > RANK_TOLERANCE only: a zero
            # singular value's direction is an arbitrary one of the kernel,
            # where D is undefined and the level's cost is μ alone.
            Vr = Vt[:rank].T
            H += (Vr * alpha2[:rank]) @ Vr.T
        # Damp only directions that move none of this level's rows: they cost
        # the level nothing, and left free a strict hierarchy spends any
        # amount of joint motion there for a marginal gain once bounds are
        # active. Inequality rows are excluded so slacks stay exact.
        N = Vt[rank:].T if rows_all is None else _kernel(rows_all)
        H += self.null_damping * (N @ N.T)
        N_e = Vt[rank:].T
        if self.exact:
            P = N_e @ N_e.T
        elif rows_all is not None:
            # Directions that move only inequality rows have no curvature (the
            # slacks absorb them): the tie-break there, moved off by the
            # proximal iterations, makes each QP regular and its answer exact.
            P = N_e @ N_e.T - N @ N.T
        else:
            return H, None
        return H + TIE_BREAK * P, P

    def _proximal(self, H, g, P, M, lo, hi, J_I, lo_I, hi_I, u, w):
        """Proximal iterations from ``(u, w)`` to an exact optimum of the level (exact mode).

        Each iterate solves the level's QP with the tie-break curvature ``P``
        centred on the previous iterate (gradient ``g − TIE_BREAK P u_k``) by
        the active set from the previous iterate's active rows; a
        fixed point is a KKT point of the QP without the tie-break. Stops
        when the iterates move by less than PROXIMAL_TOLERANCE, or keeps the
        last verified iterate when the active set does not verify.
        """
        if self.reached:
            lo, hi = _widened(lo, hi)
        for _ in range(PROXIMAL_ITERATIONS):
            step = _polish(H, g - TIE_BREAK * (P @ u), M, lo, hi, J_I, lo_I, hi_I, u, w)
            if step is None:
                break
            change = max(np.abs(step[0] - u).max(initial=0.0),
                         np.abs(step[1] - w).max(initial=0.0))
            size = max(np.abs(step[0]).max(initial=0.0), np.abs(step[1]).max(initial=0.0))
            u, w = step
            if change <= PROXIMAL_TOLERANCE * (1.0 + size):
                break
        return u, w

    def _least_norm_point(self, u, M, lo, hi, Vf, N, J_I, lo_I, hi_I):
        """The least-norm step among the level's optima, from the optimum ``u``.

        A level with inequality rows has many optima (moving its rows inside
        their bands costs nothing); its point is the least-norm one, so that
        the levels below (their filter and μ act on their own step from it)
        do not depend on how the QP was solved: ``min ½‖u‖²`` with the frozen
        coordinates ``Vfᵀu``, the μ-damped ones ``Nᵀu`` and the slacks fixed
        (the reference executor's rule). Keeps ``u`` when the active
        set does not verify.

        Returns:
            ``(u, w*)``.
        """
        v = J_I @ u
        w = v - np.clip(v, lo_I, hi_I)
        if self.reached:
            lo, hi = _widened(lo, hi)
        fixed = np.vstack([Vf, N.T])
        f = fixed @ u
        M2 = np.ascontiguousarray(np.vstack([M, fixed, J_I]))
        lo2 = np.concatenate([lo, f, lo_I + w])
        hi2 = np.concatenate([hi, f, hi_I + w])
        r = u.shape[0]
        x = M2 @ u
        W = np.zeros(M2.shape[0], dtype=np.int8)
        W[x <= lo2 + CLIP_TOLERANCE] = -1
        W[(x >= hi2 - CLIP_TOLERANCE) | (lo2 == hi2)] = 1
        ok, u2, _ = active_set_qp(np.eye(r), np.zeros(r), M2, lo2, hi2, W,
                                  POLISH_ITERATIONS_PER_ROW * M2.shape[0], ACTIVE_SET_TOLERANCE)
        if not ok:
            W = np.where(lo2 == hi2, 1, 0).astype(np.int8)
            ok, u2, _ = primal_active_set_qp(np.eye(r), np.zeros(r), M2, lo2, hi2, u, W,
                                             POLISH_ITERATIONS_PER_ROW * M2.shape[0],
                                             ACTIVE_SET_TOLERANCE)
        if not ok or not np.all(np.isfinite(u2)):
            return u, w
        return u2, w

    def regularize(self, index: int) -> LevelReport:
        """Last level: min ½‖y‖² over the remaining freedom."""
        r = self.Z.shape[1]
        u = -self.Z.T @ self.y
        status, iters, elapsed, skipped = "unconstrained", 0, 0.0, True
        if r and not self._feasible(self.to_dq(self.Z @ u)):
            M, m_lo, m_hi = self._rows_in_u()
            empty = np.zeros((0, r))
            skipped = False
            H, g = np.eye(r), self.Z.T @ self.y
            try:
                u, _, status, iters, elapsed = self._qp(index, H, g, M, m_lo, m_hi, empty,
                                                        np.zeros(0), np.zeros(0))
            except NoSolutionFound as exc:
                # Every level and bound is already met by the current point;
                # this level only picks the smallest such step. Keep the point
                # and say so in the report rather than fail the whole step.
                u = np.zeros(r)
                status = f"kept the levels' point (regularization QP failed: {exc.status})"
        if r:
            self.y = self.y + self.Z @ u
        return LevelReport(name="regularization", dim=r, residual=float(np.linalg.norm(self.y)),
                           singular_values=np.ones(r), rank=r, damping=np.zeros(r),
                           active_bounds=self._active(self.dq()), status=status,
                           iterations=iters, solve_time=elapsed, qp_skipped=skipped)

    def _qp(self, index, H, g, M, m_lo, m_hi, J_I, lo_I, hi_I):
        """Solve the level's QP in (u, w); returns u, w and solver info."""
        r, k = H.shape[0], J_I.shape[0]
        # u = 0 is the point the levels above reached; where it violates a row
        # only by solver noise, widen that row so the QP stays feasible. Every
        # row is also relaxed by QP_RELAXATION: once bounds are active the
        # feasible set can shrink to a sliver of the solver's tolerance, which
        # interior and ALM solvers misreport as infeasible. The final step is
        # clipped back into the exact bounds.
        # Not at the first level: there u = 0 is δq = 0, and a joint outside
        # its range has a positive lower (negative upper) bound, its pull-back,
        # which may be as small as the noise (k_lim × a tiny overshoot).
        # Widening it would let the QP skip the pull-back and the final clip
        # fail with "bound violation" (starts outside the limits, once they
        # were nearly back: 2 episodes in 200 on random manikin runs).
        if self.reached:
            m_lo, m_hi = _widened(m_lo, m_hi)
        # Implicit equalities. Once several joints sit on their bounds, the
        # levels above can leave them no room: bound rows active at u = 0 may
        # admit only directions on which they stay exactly at 0 (16 active
        # rows of rank 11 in 14 dimensions, say). The feasible set is then a
        # lower-dimensional face, thickened only by QP_RELAXATION, and ALM
        # and active-set solvers misreport it (proxsuite: closest-feasible,
        # primal infeasible or max-iter; daqp: not found). Every feasible u
        # keeps those rows at 0, so restrict u to their null space (u = B v)
        # and drop them: same optimum, a QP with a proper interior.
        exact = (H, g, M, m_lo, m_hi, J_I, lo_I, hi_I)  # before reduction and relaxation
        B = _free_basis(M, m_lo, m_hi)
        if B is not None and B.shape[1] == 0:
            # Every direction is locked: u = 0 is the only feasible point; the
            # slacks of the level's inequality rows follow in closed form.
            w = -np.clip(0.0, lo_I, hi_I)
            return np.zeros(r), w, "locked by the bounds (no QP needed)", 0, 0.0
        if B is not None:
            H, g = B.T @ H @ B, B.T @ g
            M, J_I = M @ B, J_I @ B
            keep = np.linalg.norm(M, axis=1) > 1e-12  # the locked rows vanish
            M, m_lo, m_hi = M[keep], m_lo[keep], m_hi[keep]
            r = B.shape[1]
        m_lo = m_lo - QP_RELAXATION
        m_hi = m_hi + QP_RELAXATION
        if k:
            H = np.block([[H, np.zeros((r, k))], [np.zeros((k, r)), np.eye(k)]])
            g = np.concatenate([g, np.zeros(k)])
            M = np.hstack([M, np.zeros((M.shape[0], k))])
            M = np.vstack([M, np.hstack([J_I, -np.eye(k)])])
            m_lo = np.concatenate([m_lo, lo_I])
            m_hi = np.concatenate([m_hi, hi_I])
        attempts: list[tuple[str, str]] = []
        found = None
        for solver in self.solvers:
            try:
                result = solver.solve(H, g, M, m_lo, m_hi, None)
            except Exception as exc:  # a back-end's own error is a failed attempt
                attempts.append((solver.name, f"{type(exc).__name__}: {exc}"))
                continue
            x = result.x
            if not result.success or x is None or not np.all(np.isfinite(x)):
                attempts.append((solver.name, result.status))
                continue
            excess = _excess(M @ x, m_lo, m_hi)
            if excess > CLIP_TOLERANCE:
                attempts.append((solver.name, f"{result.status} but leaves its rows by "
                                              f"{excess:.1e}"))
                continue
            attempts.append((solver.name, result.status))
            found = result
            break
        if found is None:
            chain = _chain(attempts) or "no back-end to try (fallback=())"
            raise NoSolutionFound(
                f"every QP back-end failed at level {index} ({chain}); the previous steps are "
                "unaffected. Try another back-end (backend='qpsolvers:<solver>', "
                "fallback=(...)) or check the level's inequalities",
                level=index, problem={"H": H, "g": g, "C": M, "l": m_lo, "u": m_hi,
                                      "basis": B},
                status=attempts[-1][1] if attempts else "no back-end",
                backend=attempts[-1][0] if attempts else "", attempts=tuple(attempts))
        x = found.x
        status = found.status if len(attempts) == 1 else _chain(attempts)
        u = x[:r] if B is None else B @ x[:r]
        w = x[r:]
        polished = _polish(*exact, u, w)
        if polished is not None:
            u, w = polished
            status += " (polished: KKT verified)"
        return u, w, status, found.iterations, found.solve_time

    def clip(self, dq: np.ndarray, index: int) -> np.ndarray:
        """Clip solver noise (≤ CLIP_TOLERANCE) off the step bounds."""
        excess = np.maximum(self.lb - dq, dq - self.ub).max(initial=0.0)
        if excess > CLIP_TOLERANCE:
            raise NoSolutionFound(f"the step leaves its bounds by {excess:.2e}; the QP "
                                  "back-end's tolerance is too loose", level=index,
                                  status="bound violation",
                                  backend=self.solvers[0].name if self.solvers else "")
        return np.clip(dq, self.lb, self.ub)


def _widened(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows violated at u = 0 by solver noise (≤ CLIP_TOLERANCE) widened to 0 (see _qp)."""
    return (np.where((lo > 0) & (lo <= CLIP_TOLERANCE), 0.0, lo),
            np.where((hi < 0) & (hi >= -CLIP_TOLERANCE), 0.0, hi))


def _free_basis(M: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """Orthonormal basis of the directions that keep every locked row at 0.

    The rows of ``l ≤ M u ≤ h`` active at ``u = 0`` (within
    :data:`ACTIVE_TOLERANCE`) define the cone of feasible directions
    ``{u : a_i u ≤ 0}`` (rows sign-adjusted, unit norm). A row is an
    *implicit equality* (locked) when ``a_i u = 0`` on the whole cone. When
    the active rows are linearly independent the cone has an interior and
    none is locked, so the common case costs one small SVD; otherwise
    :func:`_locked_rows` finds them exactly (no LP).

    Returns:
        ``B`` (r, r') with orthonormal columns spanning the null space of the
        locked rows, or None when no row is locked.
    """
    act_hi = hi <= ACTIVE_TOLERANCE
    act_lo = lo >= -ACTIVE_TOLERANCE
    A = np.vstack([M[act_hi], -M[act_lo]])
    norms = np.linalg.norm(A, axis=1)
    A = A[norms > 1e-12] / norms[norms > 1e-12, None]
    if A.shape[0] < 2 or numerical_rank(np.linalg.svd(A, compute_uv=False)) == A.shape[0]:
        return None  # independent rows: the cone has an interior
    locked = A[_locked_rows(A)]
    if not locked.shape[0]:
        return None
    _, s, Vt = svd(locked)
    return Vt[numerical_rank(s):].T


LOCK_RESIDUAL = 1e-9
"""A row counts as locked when it can leave its bound by at most this per unit
of ``‖u‖`` inside the cone (the distance of ``−a_i`` to the cone of the
others, :func:`_locked_rows`; rows of unit norm)."""


def _locked_rows(A: np.ndarray) -> np.ndarray:
    """Which rows of the cone ``{u : A u ≤ 0}`` are implicit equalities, (k,) bool.

    By Gordan's alternative, row ``i`` is locked iff some ``y ≥ 0`` with
    ``y_i > 0`` has ``Aᵀ y = 0``: ``−a_i`` lies in the cone of the other rows.
    Such a ``y`` lies in the left null space ``N`` of ``A`` (from its SVD),
    so only rows in the support of ``N`` can be locked, and:

    - no left null space (independent rows, the common case): none is locked;
    - a one-dimensional one, ``N = n``: the support of ``n`` is locked when
      ``n`` has one sign on it, else no row is;
    - otherwise, per candidate row, the non-negative least-squares distance
      ``min_{y ≥ 0} ‖A_oᵀ y + a_i‖`` over the other candidates ``o`` (a finite
      active-set method, exact up to rounding): locked when it is at most
      :data:`LOCK_RESIDUAL`, and then so is every row the ``y`` uses (with a
      weight above :data:`LOCK_RESIDUAL`; the others are tested in turn).

    This replaces an LP (``max Σ t  s.t.  a_i u + t_i ≤ 0, 0 ≤ t ≤ 1`` with a
    box on ``u``) that cost ≈ 2 ms per call and, through its box, also
    reported rows that can move only along long directions as locked.

    Args:
        A: Active rows (k, r), sign-adjusted to ``a_i u ≤ 0``, unit norm.
    """
    k = A.shape[0]
    locked = np.zeros(k, dtype=bool)
    U, s, _ = np.linalg.svd(A, full_matrices=True)
    N = U[:, numerical_rank(s):]  # left null space (k, m)
    if N.shape[1] == 0:
        return locked
    if N.shape[1] == 1:
        n = N[:, 0]
        support = np.abs(n) > LOCK_RESIDUAL
        if np.all(n[support] > 0) or np.all(n[support] < 0):
            locked[support] = True
        return locked
    from scipy.optimize import nnls

    candidate = np.linalg.norm(N, axis=1) > LOCK_RESIDUAL
    unknown = candidate.copy()
    for i in np.flatnonzero(candidate):
        if not unknown[i]:
            continue
        unknown[i] = False
        others = np.flatnonzero(candidate & (np.arange(k) != i))
        try:
            y, distance = nnls(A[others].T, -A[i],
                               maxiter=NNLS_ITERATIONS_PER_ROW * max(others.size, 1))
        except RuntimeError:  # iteration cap: not shown locked, the back-end gets the row
            continue
        if distance <= LOCK_RESIDUAL:
            used = others[y > LOCK_RESIDUAL]  # rounding leaves ~1e-17 on unused rows
            locked[i] = True
            locked[used] = True
            unknown[used] = False
    return locked


def _polish(H, g, M, lo, hi, J_I, lo_I, hi_I, u, w):
    """The exact optimum of the QP in (u, w) from the active rows of a back-end's answer.

    A back-end's point is only as exact as its tolerance (and for the rows
    relaxed by QP_RELAXATION, up to that), and proxsuite's last digits
    depend on the memory alignment of its buffers, so that the same QP can
    end on different points from run to run. The rows active at the answer
    (within CLIP_TOLERANCE) are the working-set guess of the active
    set on the exact (unrelaxed, unreduced) QP; its KKT-verified point is
    exact, and a function of that active set alone: deterministic.

    Returns:
        ``(u, w)`` or None when the active set does not verify from there.
    """
    r, k = H.shape[0], J_I.shape[0]
    if k:
        H = np.block([[H, np.zeros((r, k))], [np.zeros((k, r)), np.eye(k)]])
        g = np.concatenate([g, np.zeros(k)])
        M = np.vstack([np.hstack([M, np.zeros((M.shape[0], k))]),
                       np.hstack([J_I, -np.eye(k)])])
        lo, hi = np.concatenate([lo, lo_I]), np.concatenate([hi, hi_I])
    x = np.concatenate([u, w])
    v = M @ x
    W = np.zeros(M.shape[0], dtype=np.int8)
    W[v <= lo + CLIP_TOLERANCE] = -1
    W[(v >= hi - CLIP_TOLERANCE) | (lo == hi)] = 1
    H, g, M = np.ascontiguousarray(H), np.ascontiguousarray(g), np.ascontiguousarray(M)
    ok, x_new, _ = active_set_qp(H, g, M, lo, hi, W, ACTIVE_SET_ITERATIONS + 4,
                                 ACTIVE_SET_TOLERANCE)
    if not ok and np.all(lo[:M.shape[0] - k] <= 0.0) and np.all(hi[:M.shape[0] - k] >= 0.0):
        # The answer's active rows are degenerate (more tight rows than
        # freedom, so the KKT system of all of them is inconsistent): the
        # primal active set from the level's start u = 0 (feasible: the
        # levels above reached it), the slacks of u = 0 in closed form. Its
        # step length keeps the working set independent.
        x0 = np.concatenate([np.zeros(r), -np.clip(0.0, lo_I, hi_I)])
        W = np.where(lo == hi, 1, 0).astype(np.int8)
        ok, x_new, _ = primal_active_set_qp(H, g, M, lo, hi, x0, W,
                                            POLISH_ITERATIONS_PER_ROW * M.shape[0],
                                            ACTIVE_SET_TOLERANCE)
    if not ok or not np.all(np.isfinite(x_new)):
        return None
    return x_new[:r], x_new[r:]


def _excess(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest violation of ``lo ≤ v ≤ hi`` (0 when met)."""
    return float(max(np.max(lo - v, initial=0.0), np.max(v - hi, initial=0.0)))


def _chain(attempts: list[tuple[str, str]]) -> str:
    """``"proxsuite: MAX_ITER → daqp: optimal"``: the attempts on one level, in order."""
    return " → ".join(f"{name}: {status}" for name, status in attempts)


def _kernel(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the kernel of A (r, r − rank)."""
    _, s, Vt = svd(A)
    return Vt[numerical_rank(s):].T


def _within(v: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            tol: float = FEASIBILITY_TOLERANCE) -> bool:
    return bool(np.all(v >= lo - tol) and np.all(v <= hi + tol))


def _residual(lv: LevelProblem, dq: np.ndarray) -> float:
    v = lv.J @ dq - lv.dx
    if lv.lower is None:
        return float(np.linalg.norm(v))
    excess = np.maximum(np.maximum(lv.lower - v, v - lv.upper), 0.0)
    return float(np.linalg.norm(excess))
