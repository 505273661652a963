"""The KKT-verified active-set QP of the compiled executor (numba).

Solves ``min ½uᵀHu + gᵀu  s.t.  lo ≤ M u ≤ hi`` from a guessed working set
(the previous step's active bounds): each iteration is one KKT system, and a
point is returned only when it is primal feasible and its multipliers have the
right signs, which for a positive definite ``H`` makes it the unique optimum.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hqp.executors.constants import ACTIVE_BOUND_TOLERANCE, FEASIBILITY_TOLERANCE


@nb.njit(cache=True, error_model="numpy")
def active_sides(dq, lb, ub, out):
    """Write +1 / −1 into ``out`` (int8) where ``dq`` is at its upper / lower bound.

    Within :data:`ACTIVE_BOUND_TOLERANCE`, at finite bounds; other entries are
    left as they are. The one rule for "this bound is active" (reports and
    the next step's active-set guess, compiled and numpy paths alike).
    """
    for j in range(dq.shape[0]):
        if np.isfinite(ub[j]) and dq[j] >= ub[j] - ACTIVE_BOUND_TOLERANCE:
            out[j] = 1
        elif np.isfinite(lb[j]) and dq[j] <= lb[j] + ACTIVE_BOUND_TOLERANCE:
            out[j] = -1


@nb.njit(cache=True, error_model="numpy")
def initial_working_set(lo, hi, movable, guess, W):
    """The first working set of :func:`active_set_qp`, written into ``W`` (int8).

    A row enters at the side the previous step's solution held it (``guess``,
    same length, or empty), or at the side where it is already tight (within
    :data:`FEASIBILITY_TOLERANCE`: a bound the levels above have just
    reached); never at an infinite bound, and never when the remaining
    freedom cannot move it (``movable`` False: it stays where it is, and in
    the working set it would only make the KKT system singular).
    """
    warm = guess.shape[0] == lo.shape[0]
    for j in range(lo.shape[0]):
        if not movable[j]:
            W[j] = 0
            continue
        side = guess[j] if warm else 0
        if abs(hi[j]) <= FEASIBILITY_TOLERANCE:
            side = 1
        elif abs(lo[j]) <= FEASIBILITY_TOLERANCE:
            side = -1
        if (side > 0 and not np.isfinite(hi[j])) or (side < 0 and not np.isfinite(lo[j])):
            side = 0
        W[j] = side


@nb.njit(cache=True, error_model="numpy")
def _solve_dense(K, rhs, pivot_tolerance):
    """Solve ``K x = rhs`` (square) by Gaussian elimination with partial pivoting.

    Returns ``(x, ok)``; ``ok`` is False when a pivot falls below
    ``pivot_tolerance`` times the largest entry (K singular, or nearly).
    """
    n = K.shape[0]
    A = K.copy()
    b = rhs.copy()
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    floor = pivot_tolerance * max(scale, 1e-300)
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if abs(A[piv, c]) <= floor:
            return b, False
        if piv != c:
            for j in range(n):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            b[c], b[piv] = b[piv], b[c]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            if f != 0.0:
                for j in range(c, n):
                    A[r, j] -= f * A[c, j]
                b[r] -= f * b[c]
    for c in range(n - 1, -1, -1):
        acc = b[c]
        for j in range(c + 1, n):
            acc -= A[c, j] * b[j]
        b[c] = acc / A[c, c]
    return b, True


@nb.njit(cache=True, error_model="numpy")
def active_set_qp(H, g, M, lo, hi, W, max_iter, tol):
    """``min ½uᵀHu + gᵀu  s.t.  lo ≤ M u ≤ hi`` from a guessed active set, KKT-verified.

    Each iteration solves the equality-constrained problem with the rows of
    the working set ``W`` at their bounds (one KKT system), then adds the most
    violated inactive row, or else drops the active row of the most
    wrongly-signed multiplier. Only a point that passes both tests (primal
    feasible, multipliers of the right sign, each within ``tol``) is
    returned: for a strictly convex QP that is its unique optimum. It is not
    a solver for every case (no step length, so it can fail to settle): it
    gives up after ``max_iter`` systems, and the caller solves the QP.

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
    r = H.shape[0]
    c = M.shape[0]
    u = np.zeros(r)
    # Rows that are a unit vector e_v (the box rows of an identity metric) fix
    # u_v when active: eliminated from the KKT system instead of bordering it
    # (28 instead of 38 unknowns on the manikin's third level).
    unit = np.full(c, -1, dtype=np.int64)
    for j in range(c):
        nz, col = 0, -1
        for i in range(r):
            if M[j, i] != 0.0:
                nz += 1
                col = i
        if nz == 1 and M[j, col] == 1.0:
            unit[j] = col
    fixed_by = np.empty(r, dtype=np.int64)
    fixed_value = np.zeros(r)
    lam = np.zeros(c)
    for it in range(max_iter):
        fixed_by[:] = -1
        kg = 0
        for j in range(c):
            if W[j] == 0:
                continue
            v = unit[j]
            if v >= 0 and fixed_by[v] < 0:
                fixed_by[v] = j
                fixed_value[v] = hi[j] if W[j] > 0 else lo[j]
            else:
                kg += 1
        free = np.empty(r, dtype=np.int64)
        f = 0
        for i in range(r):
            if fixed_by[i] < 0:
                free[f] = i
                f += 1
        rows_g = np.empty(kg, dtype=np.int64)
        kg = 0
        for j in range(c):
            if W[j] != 0 and not (unit[j] >= 0 and fixed_by[unit[j]] == j):
                rows_g[kg] = j
                kg += 1
        K = np.zeros((f + kg, f + kg))
        rhs = np.zeros(f + kg)
        for a in range(f):
            i = free[a]
            acc = -g[i]
            for t in range(r):
                if fixed_by[t] >= 0:
                    acc -= H[i, t] * fixed_value[t]
            rhs[a] = acc
            for b in range(f):
                K[a, b] = H[i, free[b]]
        for a in range(kg):
            j = rows_g[a]
            acc = hi[j] if W[j] > 0 else lo[j]
            for t in range(r):
                if fixed_by[t] >= 0:
                    acc -= M[j, t] * fixed_value[t]
            rhs[f + a] = acc
            for b in range(f):
                K[f + a, b] = M[j, free[b]]
                K[b, f + a] = M[j, free[b]]
        sol, ok = _solve_dense(K, rhs, 1e-12)
        if not ok:
            return False, u, it + 1
        for i in range(r):
            u[i] = fixed_value[i] if fixed_by[i] >= 0 else 0.0
        for a in range(f):
            u[free[a]] = sol[a]
        # Multipliers: Hu + g + Mᵀλ = 0 (λ of the general rows from the
        # system, of the eliminated unit rows from their variable's row).
        lam[:] = 0.0
        for a in range(kg):
            lam[rows_g[a]] = sol[f + a]
        for v in range(r):
            j = fixed_by[v]
            if j < 0:
                continue
            acc = g[v]
            for t in range(r):
                acc += H[v, t] * u[t]
            for a in range(kg):
                acc += M[rows_g[a], v] * sol[f + a]
            lam[j] = -acc
        # Primal: the most violated inactive row.
        worst, worst_row, worst_side = tol, -1, 0
        for j in range(c):
            if W[j] != 0:
                continue
            v = 0.0
            for i in range(r):
                v += M[j, i] * u[i]
            if v - hi[j] > worst:
                worst, worst_row, worst_side = v - hi[j], j, 1
            elif lo[j] - v > worst:
                worst, worst_row, worst_side = lo[j] - v, j, -1
        if worst_row >= 0:
            W[worst_row] = worst_side
            continue
        # Dual: λ ≥ 0 at an upper bound, ≤ 0 at a lower one.
        worst, worst_row = tol, -1
        for j in range(c):
            if W[j] == 0 or lo[j] == hi[j]:  # an equality row: either sign
                continue
            wrong = -lam[j] if W[j] > 0 else lam[j]
            if wrong > worst:
                worst, worst_row = wrong, j
        if worst_row < 0:
            return True, u, it + 1
        W[worst_row] = 0
    return False, u, max_iter

