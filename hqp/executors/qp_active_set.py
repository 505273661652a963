"""The KKT-verified active-set QPs of the QP back-end path (numpy).

Solve ``min ½uᵀHu + gᵀu  s.t.  lo ≤ M u ≤ hi`` from a working set: each
iteration is one KKT system, and a point is returned only when it is primal
feasible and its multipliers have the right signs, which for a positive
definite ``H`` makes it the unique optimum. The back-end path
(:mod:`hqp.executors.backend_path`) uses them to polish a back-end's answer
into the exact optimum of its active rows, and for the least-norm point of a
level with inequality rows.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack, solve_triangular

from hqp.executors.constants import (
    ACTIVE_BOUND_TOLERANCE,
    BLOCKING_RATE_TOLERANCE,
    DEPENDENT_ROW_TOLERANCE,
    NULL_STEP_TOLERANCE,
    PIVOT_TOLERANCE,
)


def active_sides(dq: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """+1 / −1 / 0 per joint (nv,) int8: ``dq`` at its upper / lower bound, or neither.

    Within :data:`~hqp.executors.constants.ACTIVE_BOUND_TOLERANCE`, at finite
    bounds (the upper side wins where both hold).
    """
    sides = np.zeros(dq.shape[0], dtype=np.int8)
    with np.errstate(invalid="ignore"):
        upper = np.isfinite(ub) & (dq >= ub - ACTIVE_BOUND_TOLERANCE)
        lower = ~upper & np.isfinite(lb) & (dq <= lb + ACTIVE_BOUND_TOLERANCE)
    sides[upper] = 1
    sides[lower] = -1
    return sides


def _solve_dense(K: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, bool]:
    """Solve ``K x = rhs`` (square) by LU with partial pivoting and one refinement step.

    The refinement (the residual of the first solution solved with the same
    factors) matters: KKT systems of ill-scaled levels reach condition numbers
    of 1e9, where the plain solution is off by 1e-9.

    Returns:
        ``(x, ok)``; ``ok`` is False when a pivot falls below
        :data:`~hqp.executors.constants.PIVOT_TOLERANCE` times the largest entry of ``K``.
    """
    n = K.shape[0]
    if n == 0:
        return np.zeros(0), True
    floor = PIVOT_TOLERANCE * max(float(np.abs(K).max()), 1e-300)
    lu, piv, info = lapack.dgetrf(K)
    if info < 0 or np.abs(np.diagonal(lu)).min() <= floor:
        return rhs.copy(), False
    x, _ = lapack.dgetrs(lu, piv, rhs)
    dx, _ = lapack.dgetrs(lu, piv, rhs - K @ x)
    return x + dx, True


def _solve_kkt_nullspace(Hf, h, C, b, first_rows, tol):
    """``Hf u + Cᵀλ = h``, ``C u = b`` by the null-space method, rows of C possibly dependent.

    The fallback of :func:`_solve_dense` when the KKT system is singular
    because working-set rows are linearly dependent (tight bounds together
    with the equality rows of the levels above, a row on a fixed variable):
    a Householder QR with column pivoting of ``Cᵀ`` finds the independent
    rows, the dependent ones get a zero multiplier and must hold at the
    solution (within ``tol``; else the working set is inconsistent). Rows
    marked in ``first_rows`` (equality rows) are taken first, so that only
    inequality rows are left out when possible. The reduced Hessian must be
    nonsingular.

    Returns:
        ``(u, λ, ok, dependent)``: ``dependent`` (kg,) marks the rows left
        out (zero multiplier).
    """
    f, kg = Hf.shape[0], C.shape[0]
    A = np.array(C.T, dtype=float)  # (f, kg), reduced in place
    Q = np.eye(f)
    perm = np.arange(kg)
    lam = np.zeros(kg)
    dependent = np.zeros(kg, dtype=bool)
    rho, first = 0, 0.0
    for j in range(min(f, kg)):
        norms = np.einsum("ij,ij->j", A[j:, j:], A[j:, j:])
        preferred = np.where(first_rows[perm[j:]], norms, -1.0)
        col = int(np.argmax(preferred))
        best = preferred[col]
        if not (best > (DEPENDENT_ROW_TOLERANCE * first) ** 2 if j else best > 0.0):
            col = int(np.argmax(norms))
            best = norms[col]
        col += j
        norm = float(np.sqrt(best))
        if j == 0:
            first = norm
        if norm <= DEPENDENT_ROW_TOLERANCE * max(first, 1e-300) or norm == 0.0:
            break
        if col != j:
            A[:, [j, col]] = A[:, [col, j]]
            perm[[j, col]] = perm[[col, j]]
        v = A[j:, j].copy()
        v[0] -= -norm if A[j, j] >= 0.0 else norm
        vn = float(v @ v)
        if vn > 0.0:
            A[j:, j:] -= np.outer(v, (2.0 / vn) * (v @ A[j:, j:]))
            Q[:, j:] -= np.outer(Q[:, j:] @ v, (2.0 / vn) * v)
        rho += 1
    R = np.triu(A[:rho, :rho])
    Q1 = Q[:, :rho]
    u = Q1 @ solve_triangular(R, b[perm[:rho]], trans="T", check_finite=False) if rho \
        else np.zeros(f)
    if rho < f:
        Q2 = Q[:, rho:]
        w, ok = _solve_dense(Q2.T @ Hf @ Q2, Q2.T @ (h - Hf @ u))
        if not ok:
            return u, lam, False, dependent
        u = u + Q2 @ w
    if rho:
        lam[perm[:rho]] = solve_triangular(R, Q1.T @ (h - Hf @ u), check_finite=False)
    dependent[perm[rho:]] = True
    ok = bool(np.all(np.abs(C @ u - b) <= tol))
    return u, lam, ok, dependent


def _unit_rows(M: np.ndarray) -> np.ndarray:
    """Per row of ``M``: the column v if the row is the unit vector e_v, else −1."""
    if M.shape[1] == 0:
        return np.full(M.shape[0], -1, dtype=np.int64)
    nonzero = M != 0.0
    col = np.argmax(nonzero, axis=1)
    unit = (nonzero.sum(axis=1) == 1) & (M[np.arange(M.shape[0]), col] == 1.0)
    return np.where(unit, col, -1)


def _kkt_point(H, g, M, lo, hi, W, unit, tol):
    """The minimiser ``u`` of the QP with the rows of ``W`` at their bounds, and ``λ``.

    One KKT system (``Hu + g + Mᵀλ = 0``). Rows that are a unit vector e_v
    (the box rows of an identity metric) fix u_v when active: eliminated from
    the KKT system instead of bordering it. Dependent working-set rows leave
    ``W`` (updated in place), so that it stays independent and its
    multipliers unique (else a dual step can cycle).

    Returns:
        ``(u, λ)``, or None when the system is singular beyond dependent
        rows, or inconsistent.
    """
    r = H.shape[0]
    active = np.flatnonzero(W)
    bound = np.where(W[active] > 0, hi[active], lo[active])
    on_unit = active[unit[active] >= 0]
    # The first active row on each variable fixes it; a second one borders the system.
    _, first = np.unique(unit[on_unit], return_index=True)
    fixing = on_unit[first]
    is_fixing = np.zeros(M.shape[0], dtype=bool)
    is_fixing[fixing] = True
    general = active[~is_fixing[active]]
    b_general = bound[~is_fixing[active]]
    fixed = unit[fixing]
    fixed_value = np.where(W[fixing] > 0, hi[fixing], lo[fixing])
    free_mask = np.ones(r, dtype=bool)
    free_mask[fixed] = False
    free = np.flatnonzero(free_mask)
    f, kg = free.size, general.size
    Mg = M[general]
    K = np.zeros((f + kg, f + kg))
    K[:f, :f] = H[np.ix_(free, free)]
    K[f:, :f] = Mg[:, free]
    K[:f, f:] = Mg[:, free].T
    rhs = np.concatenate([-g[free] - H[np.ix_(free, fixed)] @ fixed_value,
                          b_general - Mg[:, fixed] @ fixed_value])
    sol, ok = _solve_dense(K, rhs)
    if not ok:
        uf, lg, ok, dependent = _solve_kkt_nullspace(
            K[:f, :f], rhs[:f], K[f:, :f], rhs[f:], lo[general] == hi[general], tol)
        if not ok:
            return None
        sol = np.concatenate([uf, lg])
        W[general[dependent]] = 0
    u = np.zeros(r)
    u[fixed] = fixed_value
    u[free] = sol[:f]
    lam = np.zeros(M.shape[0])
    lam[general] = sol[f:]
    # The multipliers of the eliminated unit rows from their variable's row.
    lam[fixing] = -(g[fixed] + H[fixed] @ u + Mg[:, fixed].T @ sol[f:])
    return u, lam


def active_set_qp(H, g, M, lo, hi, W, max_iter, tol):
    """``min ½uᵀHu + gᵀu  s.t.  lo ≤ M u ≤ hi`` from a guessed active set, KKT-verified.

    Each iteration solves the equality-constrained problem with the rows of
    the working set ``W`` at their bounds (one KKT system), then adds the most
    violated inactive row, or else drops the active row of the most
    wrongly-signed multiplier. Only a point that passes both tests (primal
    feasible, multipliers of the right sign, each within ``tol``) is
    returned: for a strictly convex QP that is its unique optimum. It has no
    step length, so it can fail to settle: it gives up after ``max_iter``
    systems, and the caller solves the QP another way.

    Args:
        H: Hessian (r, r), positive definite.
        g: Linear term (r,).
        M: Constraint rows (c, r).
        lo: Lower bounds (c,) (−inf for none).
        hi: Upper bounds (c,) (+inf for none).
        W: Working set guess (c,) int8: −1 row at ``lo``, +1 at ``hi``, 0
            inactive; updated in place to the final working set.
        max_iter: Largest number of KKT systems solved.
        tol: Primal and dual tolerance.

    Returns:
        ``(ok, u, iterations)``.
    """
    u = np.zeros(H.shape[0])
    unit = _unit_rows(M)
    equality = lo == hi
    for it in range(max_iter):
        point = _kkt_point(H, g, M, lo, hi, W, unit, tol)
        if point is None:
            return False, u, it + 1
        u, lam = point
        v = M @ u
        with np.errstate(invalid="ignore"):
            above, below = v - hi, lo - v
        violation = np.where(W == 0, np.maximum(above, below), -np.inf)
        worst = int(np.argmax(violation)) if violation.size else -1
        if worst >= 0 and violation[worst] > tol:
            W[worst] = 1 if above[worst] >= below[worst] else -1
            continue
        # Dual: λ ≥ 0 at an upper bound, ≤ 0 at a lower one (an equality row: either sign).
        wrong = np.where((W != 0) & ~equality, np.where(W > 0, -lam, lam), -np.inf)
        worst = int(np.argmax(wrong)) if wrong.size else -1
        if worst < 0 or not wrong[worst] > tol:
            return True, u, it + 1
        W[worst] = 0
    return False, u, max_iter


def primal_active_set_qp(H, g, M, lo, hi, u0, W, max_iter, tol):
    """``min ½uᵀHu + gᵀu  s.t.  lo ≤ M u ≤ hi`` by a primal active set from a feasible ``u0``.

    Unlike :func:`active_set_qp` every iterate stays feasible: a step toward
    the working set's minimiser stops at the first row it would cross (which
    joins ``W``), so no row dependent on ``W`` ever enters and the method
    cannot settle on an inconsistent working set. ``H`` need only be
    positive semidefinite with each working set's reduced Hessian regular
    (a singular one returns False). ``W`` (int8, updated in place) must hold
    only rows tight at ``u0``. A point is returned only when KKT-verified.

    Returns:
        ``(ok, u, KKT systems)``.
    """
    u = np.array(u0, dtype=float)
    unit = _unit_rows(M)
    equality = lo == hi
    row_scale = np.abs(M).max(axis=1, initial=0.0)
    finite_hi, finite_lo = np.isfinite(hi), np.isfinite(lo)
    for it in range(max_iter):
        point = _kkt_point(H, g, M, lo, hi, W, unit, tol)
        if point is None:
            return False, u, it + 1
        target, lam = point
        # Ratio test along p = target − u over the rows outside W; a row
        # whose rate along p is rounding (a row dependent on W) cannot block.
        p = target - u
        pnorm = np.abs(p).max(initial=0.0)
        # A null step: no row blocks it.
        if pnorm > NULL_STEP_TOLERANCE * (1.0 + np.abs(u).max(initial=0.0)):
            ap, au = M @ p, M @ u
            moving = (W == 0) & (np.abs(ap) > BLOCKING_RATE_TOLERANCE * row_scale * pnorm)
            rise = moving & (ap > 0.0) & finite_hi
            fall = moving & (ap < 0.0) & finite_lo
            ratio = np.full(M.shape[0], np.inf)
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio[rise] = np.maximum(hi[rise] - au[rise], 0.0) / ap[rise]
                ratio[fall] = np.maximum(au[fall] - lo[fall], 0.0) / -ap[fall]
            block = int(np.argmin(ratio)) if ratio.size else -1
            if block >= 0 and ratio[block] < 1.0:
                u = u + ratio[block] * p
                W[block] = 1 if rise[block] else -1
                continue
        u = target
        # Bland's rule: the first row of a wrong sign leaves (the ratio test
        # already takes the first of tied blocking rows), so that a degenerate
        # vertex (more tight rows than freedom) cannot make the method cycle.
        wrong = (W != 0) & ~equality & (np.where(W > 0, -lam, lam) > tol)
        if not wrong.any():
            v = M @ u
            feasible = not (np.any(v - hi > tol) or np.any(lo - v > tol))
            return feasible, u, it + 1
        W[int(np.argmax(wrong))] = 0
    return False, u, max_iter
