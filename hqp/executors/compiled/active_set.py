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
def _lu_solve(A, perm, b):
    """Solve with the factors of :func:`_solve_dense` (``A`` holds L below, U on and above)."""
    n = A.shape[0]
    x = np.empty(n)
    for i in range(n):
        x[i] = b[perm[i]]
    for c in range(n):
        for r in range(c + 1, n):
            x[r] -= A[r, c] * x[c]
    for c in range(n - 1, -1, -1):
        acc = x[c]
        for j in range(c + 1, n):
            acc -= A[c, j] * x[j]
        x[c] = acc / A[c, c]
    return x


@nb.njit(cache=True, error_model="numpy")
def _solve_dense(K, rhs, pivot_tolerance):
    """Solve ``K x = rhs`` (square) by Gaussian elimination with partial pivoting.

    One step of iterative refinement follows (the residual of the first
    solution solved with the same factors): KKT systems of ill-scaled levels
    reach condition numbers of 1e9, where the plain solution is off by 1e-9.

    Returns ``(x, ok)``; ``ok`` is False when a pivot falls below
    ``pivot_tolerance`` times the largest entry (K singular, or nearly).
    """
    n = K.shape[0]
    A = K.copy()
    perm = np.arange(n)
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
            return rhs.copy(), False
        if piv != c:
            for j in range(n):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            perm[c], perm[piv] = perm[piv], perm[c]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] * inv
            A[r, c] = f
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r, j] -= f * A[c, j]
    x = _lu_solve(A, perm, rhs)
    res = rhs.copy()
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += K[i, j] * x[j]
        res[i] -= acc
    dx = _lu_solve(A, perm, res)
    for i in range(n):
        x[i] += dx[i]
    return x, True


@nb.njit(cache=True, error_model="numpy")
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
    f = Hf.shape[0]
    kg = C.shape[0]
    A = np.ascontiguousarray(C.T).copy()  # (f, kg)
    Q = np.eye(f)
    perm = np.arange(kg)
    lam = np.zeros(kg)
    u = np.zeros(f)
    dependent = np.zeros(kg, dtype=np.bool_)
    rho = 0
    first = 0.0
    for j in range(min(f, kg)):
        best, col = -1.0, j
        for sweep in range(2):
            for c in range(j, kg):
                if sweep == 0 and not first_rows[perm[c]]:
                    continue
                acc = 0.0
                for t in range(j, f):
                    acc += A[t, c] * A[t, c]
                if acc > best:
                    best, col = acc, c
            if j > 0 and best > (1e-10 * first) ** 2:
                break
            if j == 0 and best > 0.0:
                break
        norm = np.sqrt(best)
        if j == 0:
            first = norm
        if norm <= 1e-10 * max(first, 1e-300) or norm == 0.0:
            break
        if col != j:
            for t in range(f):
                A[t, j], A[t, col] = A[t, col], A[t, j]
            perm[j], perm[col] = perm[col], perm[j]
        # Householder vector for A[j:, j].
        alpha = -norm if A[j, j] >= 0.0 else norm
        v = A[j:, j].copy()
        v[0] -= alpha
        vn = 0.0
        for t in range(v.shape[0]):
            vn += v[t] * v[t]
        if vn > 0.0:
            for c in range(j, kg):
                d = 0.0
                for t in range(v.shape[0]):
                    d += v[t] * A[j + t, c]
                d *= 2.0 / vn
                for t in range(v.shape[0]):
                    A[j + t, c] -= d * v[t]
            for r in range(f):  # Q <- Q (I - 2 v vᵀ / vn) on columns j:
                d = 0.0
                for t in range(v.shape[0]):
                    d += Q[r, j + t] * v[t]
                d *= 2.0 / vn
                for t in range(v.shape[0]):
                    Q[r, j + t] -= d * v[t]
        rho += 1
    # Rᵀ v1 = (Pᵀ b)[:ρ], forward substitution.
    v1 = np.zeros(rho)
    for i in range(rho):
        acc = b[perm[i]]
        for t in range(i):
            acc -= A[t, i] * v1[t]
        v1[i] = acc / A[i, i]
    for r in range(f):
        acc = 0.0
        for t in range(rho):
            acc += Q[r, t] * v1[t]
        u[r] = acc
    nz = f - rho
    Hc = np.ascontiguousarray(Hf)
    if nz > 0:
        Q2 = np.ascontiguousarray(Q[:, rho:])
        Q2t = np.ascontiguousarray(Q2.T)
        Hr = Q2t @ (Hc @ Q2)
        rr = Q2t @ (h - Hc @ u)
        w, ok = _solve_dense(Hr, rr, 1e-12)
        if not ok:
            return u, lam, False, dependent
        u += Q2 @ w
    t_vec = h - Hc @ u
    mu = np.zeros(rho)
    for i in range(rho - 1, -1, -1):
        acc = 0.0
        for r in range(f):
            acc += Q[r, i] * t_vec[r]
        for t in range(i + 1, rho):
            acc -= A[i, t] * mu[t]
        mu[i] = acc / A[i, i]
    for i in range(rho):
        lam[perm[i]] = mu[i]
    for i in range(rho, kg):
        dependent[perm[i]] = True
    for a in range(kg):
        acc = -b[a]
        for t in range(f):
            acc += C[a, t] * u[t]
        if abs(acc) > tol:
            return u, lam, False, dependent
    return u, lam, True, dependent


@nb.njit(cache=True, error_model="numpy")
def _unit_rows(M):
    """Per row of ``M``: the column v if the row is the unit vector e_v, else −1."""
    c, r = M.shape
    unit = np.full(c, -1, dtype=np.int64)
    for j in range(c):
        nz, col = 0, -1
        for i in range(r):
            if M[j, i] != 0.0:
                nz += 1
                col = i
        if nz == 1 and M[j, col] == 1.0:
            unit[j] = col
    return unit


@nb.njit(cache=True, error_model="numpy")
def _kkt_point(H, g, M, lo, hi, W, unit, u, lam, tol):
    """The minimiser ``u`` of the QP with the rows of ``W`` at their bounds, and ``λ``.

    One KKT system (written into ``u`` and ``λ``, ``Hu + g + Mᵀλ = 0``).
    Rows that are a unit vector e_v (the box rows of an identity metric) fix
    u_v when active: eliminated from the KKT system instead of bordering it
    (28 instead of 38 unknowns on the manikin's third level). Returns False
    when the system is singular beyond dependent rows, or inconsistent.
    """
    r = H.shape[0]
    c = M.shape[0]
    fixed_by = np.empty(r, dtype=np.int64)
    fixed_value = np.zeros(r)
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
        # Dependent working-set rows (singular KKT): eliminate properly.
        # They hold at the solution and leave the working set, so that it stays
        # independent and its multipliers unique (else a dual step can cycle).
        equality = np.zeros(kg, dtype=np.bool_)
        for a in range(kg):
            equality[a] = lo[rows_g[a]] == hi[rows_g[a]]
        uf, lg, ok, dependent = _solve_kkt_nullspace(K[:f, :f], rhs[:f], K[f:, :f], rhs[f:],
                                                     equality, tol)
        if not ok:
            return False
        sol[:f] = uf
        sol[f:] = lg
        for a in range(kg):
            if dependent[a]:
                W[rows_g[a]] = 0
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
    return True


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
    unit = _unit_rows(M)
    lam = np.zeros(c)
    for it in range(max_iter):
        if not _kkt_point(H, g, M, lo, hi, W, unit, u, lam, tol):
            return False, u, it + 1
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



@nb.njit(cache=True, error_model="numpy")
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
    r = H.shape[0]
    c = M.shape[0]
    u = u0.copy()
    target = np.zeros(r)
    unit = _unit_rows(M)
    lam = np.zeros(c)
    for it in range(max_iter):
        if not _kkt_point(H, g, M, lo, hi, W, unit, target, lam, tol):
            return False, u, it + 1
        # Ratio test along p = target − u over the rows outside W; a row
        # whose rate along p is rounding (a row dependent on W) cannot block.
        pnorm = 0.0
        for i in range(r):
            pnorm = max(pnorm, abs(target[i] - u[i]))
        alpha, block, block_side = 1.0, -1, 0
        unorm = 0.0
        for i in range(r):
            unorm = max(unorm, abs(u[i]))
        for j in range(c if pnorm > 1e-10 * (1.0 + unorm) else 0):  # a null step: none
            if W[j] != 0:
                continue
            ap, au, an = 0.0, 0.0, 0.0
            for i in range(r):
                ap += M[j, i] * (target[i] - u[i])
                au += M[j, i] * u[i]
                an = max(an, abs(M[j, i]))
            if abs(ap) <= 1e-12 * an * pnorm:
                continue
            if ap > 0.0 and np.isfinite(hi[j]):
                a_j = max(hi[j] - au, 0.0) / ap
                if a_j < alpha:
                    alpha, block, block_side = a_j, j, 1
            elif ap < 0.0 and np.isfinite(lo[j]):
                a_j = max(au - lo[j], 0.0) / -ap
                if a_j < alpha:
                    alpha, block, block_side = a_j, j, -1
        if block >= 0:
            for i in range(r):
                u[i] += alpha * (target[i] - u[i])
            W[block] = block_side
            continue
        u[:] = target
        # Bland's rule: the first row of a wrong sign leaves (the ratio test
        # already takes the first of tied blocking rows), so that a degenerate
        # vertex (more tight rows than freedom) cannot make the method cycle.
        worst_row = -1
        for j in range(c):
            if W[j] == 0 or lo[j] == hi[j]:  # an equality row: either sign
                continue
            wrong = -lam[j] if W[j] > 0 else lam[j]
            if wrong > tol:
                worst_row = j
                break
        if worst_row < 0:
            # Verified: feasible within tol and the multipliers' signs right.
            for j in range(c):
                v = 0.0
                for i in range(r):
                    v += M[j, i] * u[i]
                if v - hi[j] > tol or lo[j] - v > tol:
                    return False, u, it + 1
            return True, u, it + 1
        W[worst_row] = 0
    return False, u, max_iter
