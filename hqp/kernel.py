"""The compiled cascade: the hot path of ``stack``, ``global`` and ``hqp``.

One call runs every level of the corrected stack (see
:mod:`hqp.schemes.stack`) for the built-in filter profiles: per level the SVD
of the projected Jacobian, the filter gains, the step and the projector
update; with step bounds (``hqp``), the feasibility test of every level's
analytic step and of the regularisation level, and for a level whose step
leaves the bounds its QP, solved from the previous step's active bounds and
kept only when its KKT conditions verify (:func:`active_set_qp`); then the
null-space term and the residuals. A step thus crosses into compiled code
once instead of a few hundred times on 3×23 matrices, where each numpy call
costs 0.5–2 µs whatever the size. Anything else (a failed verification,
inequality rows, custom filter profiles) goes back to the numpy cascades of
:mod:`hqp.schemes.stack` and :mod:`hqp.schemes.hqp`, which stay the
reference; tests check that the two agree.

Mathematics, in the variable ``y`` (``δq = S y``, ``S Sᵀ = W⁻¹``):
``P`` starts at the identity; level i takes ``A = J̃_i P`` (``J̃ = J S``),
``y += V diag(g) Uᵀ (δX_i − J̃_i y)`` over the ``p = min(m_i, r)`` leading
singular triplets (``r`` the freedom left), and ``P −= V_k V_kᵀ`` over the
``k`` singular values above the rank tolerance. The right singular vectors of
``J̃_i P`` lie in the range of ``P``, so ``P`` stays the orthogonal projector
onto the kernel of every level so far, as the shrinking basis ``Z`` of the
numpy cascade (``P = Z Zᵀ``). ``P`` is kept as ``I − V_b V_bᵀ``, ``V_b`` the
directions used so far.

The SVD is one-sided Jacobi (Hestenes 1958; Demmel & Veselić 1992) on the
m ≤ 23 rows of a level: it is accurate to the relative precision of each
singular value and, for so few rows, 3× cheaper than LAPACK's drivers with
their workspace queries (measured: 2 µs against 6 µs for 3×23).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from hqp.filtering import RANK_TOLERANCE, Filter
from hqp.problem import StackedLevels

if TYPE_CHECKING:
    from hqp.problem import LevelProblem

FEASIBILITY_TOLERANCE = 1e-10
"""Bound violation accepted for an analytic step (as :mod:`hqp.schemes.hqp`)."""

ACTIVE_BOUND_TOLERANCE = 1e-9
"""A bound within this of the step counts as active in the reports."""

JACOBI_MAX_ROWS = 10
"""Above this many singular values LAPACK's driver is the faster (measured:
equal at 12, Jacobi 1.4× slower at 15)."""

CLIP_TOLERANCE = 1e-6
"""Largest bound violation clipped as solver noise (as :mod:`hqp.schemes.hqp`)."""

ACTIVE_SET_ITERATIONS = 6
"""KKT systems :func:`active_set_qp` may solve before the QP back-end takes over."""

ACTIVE_SET_TOLERANCE = 1e-9
"""Primal and dual tolerance of a KKT-verified active-set solution."""

_TINY = RANK_TOLERANCE * RANK_TOLERANCE
_JACOBI_TOLERANCE = 1e-15
_MAX_SWEEPS = 60

@nb.njit(cache=True, error_model="numpy")
def _lapack_svd(A):
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    return U, s, Vt.T.copy()


@nb.njit(cache=True, error_model="numpy")
def thin_svd(A):
    """Thin SVD ``A = U diag(s) Vᵀ`` by one-sided Jacobi.

    Args:
        A: (m, n) matrix.

    Returns:
        U (m, p), s (p,) descending, V (n, p) with p = min(m, n). The
        vectors of a zero singular value may be zero.
    """
    m, n = A.shape
    wide = m <= n
    if min(m, n) > JACOBI_MAX_ROWS:
        return _lapack_svd(A)
    # Orthogonalise the p vectors of the short side (the rows of A when it
    # is wide, its columns when tall), stored as the rows of B (p, L), and
    # accumulate the rotations in R (p, p). Then the normalised rows of B
    # are the singular vectors on the long side and R those on the short one.
    # Scaled to a largest entry of 1: the squared norms below neither
    # underflow (entries < 1e-154) nor overflow.
    scale = 0.0
    for i in range(m):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    if scale == 0.0 or not np.isfinite(scale):
        return _lapack_svd(A) if scale != 0.0 else (np.eye(m, min(m, n)), np.zeros(min(m, n)),
                                                     np.zeros((n, min(m, n))))
    if wide:
        B = A / scale
    else:
        B = A.T / scale
    p, L = B.shape
    R = np.eye(p)
    sq = np.empty(p)  # squared norms of B's rows
    total = 0.0
    for i in range(p):
        acc = 0.0
        for t in range(L):
            acc += B[i, t] * B[i, t]
        sq[i] = acc
        total += acc
    # Vectors at the rounding level of A are zero: rotating them against each
    # other only stirs noise, and the sweeps would never settle.
    negligible = (p * 1e-15) ** 2 * total
    converged = False
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(p - 1):
            if sq[i] <= negligible:
                continue
            for j in range(i + 1, p):
                a = sq[i]
                b = sq[j]
                if b <= negligible:
                    continue
                c = 0.0
                for t in range(L):
                    c += B[i, t] * B[j, t]
                if abs(c) <= _JACOBI_TOLERANCE * np.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * c)
                tn = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / np.sqrt(1.0 + tn * tn)
                sn = cs * tn
                a = 0.0
                b = 0.0
                for t in range(L):
                    bi = B[i, t]
                    bj = B[j, t]
                    ni = cs * bi - sn * bj
                    nj = sn * bi + cs * bj
                    B[i, t] = ni
                    B[j, t] = nj
                    a += ni * ni
                    b += nj * nj
                sq[i] = a
                sq[j] = b
                for t in range(p):
                    ri = R[t, i]
                    rj = R[t, j]
                    R[t, i] = cs * ri - sn * rj
                    R[t, j] = sn * ri + cs * rj
        if not rotated:
            converged = True
            break
    if not converged:  # never seen; LAPACK's driver is the safe answer
        return _lapack_svd(A)
    # Descending order by insertion (p is small).
    order = np.arange(p)
    for i in range(1, p):
        cur = order[i]
        j = i - 1
        while j >= 0 and sq[order[j]] < sq[cur]:
            order[j + 1] = order[j]
            j -= 1
        order[j + 1] = cur
    s = np.empty(p)
    long_side = np.zeros((L, p))
    short_side = np.empty((p, p))
    for jj in range(p):
        j = order[jj]
        sj = np.sqrt(sq[j])
        s[jj] = sj * scale
        if sj > 0.0:
            inv = 1.0 / sj
            for t in range(L):
                long_side[t, jj] = B[j, t] * inv
        for t in range(p):
            short_side[t, jj] = R[t, j]
    if wide:
        return short_side, s, long_side
    return long_side, s, short_side


@nb.njit(cache=True, error_model="numpy")
def _damping(code, sigma, threshold, lam2):
    """α² of the built-in profile ``code`` (same formulas as hqp.filtering)."""
    if code == 0:
        if threshold > 0.0 and sigma < threshold:
            ratio = sigma / threshold
            return lam2 * (1.0 - ratio * ratio)
        return 0.0
    if code == 1:
        return lam2 if sigma < threshold else 0.0
    return 0.0


@nb.njit(cache=True, error_model="numpy")
def _range_part(Vb, used, x):
    """``Vb Vbᵀ x`` over the first ``used`` columns (= x − P x)."""
    n = x.shape[0]
    out = np.zeros(n)
    for j in range(used):
        c = 0.0
        for t in range(n):
            c += Vb[t, j] * x[t]
        for t in range(n):
            out[t] += c * Vb[t, j]
    return out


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
def _bounded_qp(H, g, S, metric, Vb, used, y, lb, ub, widen, guess, max_iter):
    """``min ½δᵀHδ + gᵀδ`` over ``δ`` with ``V_bᵀδ = 0`` and ``lb ≤ S(y + δ) ≤ ub``.

    By :func:`active_set_qp`; rows violated at ``δ = 0`` by solver noise
    (≤ CLIP_TOLERANCE, only when ``widen``: after the first level) are
    widened, as :mod:`hqp.schemes.hqp` does.

    Returns:
        ``(ok, δ (n,), KKT systems solved)``.
    """
    n = y.shape[0]
    rows = n + used
    M = np.zeros((rows, n))
    lo = np.empty(rows)
    hi = np.empty(rows)
    W = np.zeros(rows, dtype=np.int8)
    movable = np.empty(n, dtype=np.bool_)
    dq0 = S @ y if metric else y
    for j in range(n):
        if metric:
            for t in range(n):
                M[j, t] = S[j, t]
        else:
            M[j, j] = 1.0
        lo_j = lb[j] - dq0[j]
        hi_j = ub[j] - dq0[j]
        if widen:
            if 0.0 < lo_j <= CLIP_TOLERANCE:
                lo_j = 0.0
            if -CLIP_TOLERANCE <= hi_j < 0.0:
                hi_j = 0.0
        lo[j] = lo_j
        hi[j] = hi_j
        # A row the remaining freedom cannot move (its projection on the
        # range of P vanishes) stays where it is: never in the working set.
        if metric:
            norm2 = 0.0
            for t in range(n):
                norm2 += M[j, t] * M[j, t]
            for c in range(used):
                proj = 0.0
                for t in range(n):
                    proj += Vb[t, c] * M[j, t]
                norm2 -= proj * proj
        else:  # the row is e_j: |P e_j|² = 1 − Σ_c V_b[j, c]²
            norm2 = 1.0
            for c in range(used):
                norm2 -= Vb[j, c] * Vb[j, c]
        movable[j] = norm2 > 1e-20
    initial_working_set(lo[:n], hi[:n], movable, guess, W[:n])
    for c in range(used):
        for t in range(n):
            M[n + c, t] = Vb[t, c]
        lo[n + c] = 0.0
        hi[n + c] = 0.0
        W[n + c] = 1
    return active_set_qp(H, g, M, lo, hi, W, max_iter, ACTIVE_SET_TOLERANCE)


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
def _in_bounds(dq, lb, ub, tol):
    for j in range(dq.shape[0]):
        if dq[j] < lb[j] - tol or dq[j] > ub[j] + tol:
            return False
    return True


@nb.njit(cache=True, error_model="numpy")
def _count_active(dq, lb, ub):
    count = 0
    for j in range(dq.shape[0]):
        if ((np.isfinite(lb[j]) and dq[j] <= lb[j] + ACTIVE_BOUND_TOLERANCE)
                or (np.isfinite(ub[j]) and dq[j] >= ub[j] - ACTIVE_BOUND_TOLERANCE)):
            count += 1
    return count


@nb.njit(cache=True, error_model="numpy")
def cascade(J, dx, spec, S, Sinv, z, lb, ub, regularize, mu, guess, max_iter, out, counts,
            sides):
    """All levels of the corrected stack in one call (see the module doc).

    Args:
        J: Every level's rows stacked (m, n) [task units per rad].
        dx: Desired task displacements stacked (m,).
        spec: The k levels (4k + 1,): row offsets (k + 1, from 0), filter
            thresholds ε (k), filter ``λ_max²`` (k) and built-in profile
            codes (k) (:func:`profile_code`), in one array to pass one
            argument instead of four.
        S: ``S`` with ``S Sᵀ = W⁻¹`` (n, n), or (0, 0) for the identity.
        Sinv: ``S⁻¹`` (n, n), or (0, 0); used only with ``z``.
        z: Null-space vector (n,) to add as ``S P S⁻¹ z``, or (0,).
        lb: Lower step bounds (n,), or (0,) for none.
        ub: Upper step bounds (n,), or (0,).
        regularize: Finish with ``y −= P y`` (hqp's last level: the least-norm
            point that keeps every level).
        mu: Free-motion damping of the levels' QPs (see
            :data:`hqp.schemes.hqp.NULL_DAMPING`).
        guess: The bounds active in the previous step's solution of each
            level and of the regularisation (k + 1, n) int8 (−1 lower, +1
            upper), or (0, 0): the first guess of :func:`active_set_qp`.
        max_iter: KKT systems an active-set QP may solve (0: none, every
            bounded QP goes back to the caller).
        out: Float results, written in place (layout in :class:`CascadeRun`):
            ``dq`` (n,), ``Y`` (k, n) the point after each level, the
            singular values and the damping α² (k, p_max) per level, the
            residuals ``‖J_i δq − δX_i‖`` (k,) and ``‖y‖`` (1,).
        counts: Integer results, written in place: the number of valid
            singular values (k,), the ranks (k,), the active bounds after
            each level and the regularisation (k + 1,), the freedom left
            after the last level (1,), how each level and the
            regularisation was solved (k + 1,: 0 analytic step, 1 active-set
            QP) and the KKT systems that took (k + 1,).
        sides: Output (k + 1, n) int8: the bounds active after each level and
            the regularisation (the next step's ``guess``).

    With bounds, a level whose analytic step leaves them solves its QP here
    by :func:`active_set_qp` (from ``guess`` and the rows already tight):
    the same QP as :mod:`hqp.schemes.hqp` builds, in the variable ``y``
    restricted to the range of ``P`` by equality rows ``V_bᵀ δ = 0``.

    Returns:
        0 when every level (and the regularisation) was solved, else the
        1-based index of the first one that was not (k + 1: the
        regularisation): its active-set attempt failed; only the levels
        before it are filled.
    """
    m, n = J.shape
    k = (spec.shape[0] - 1) // 4
    offsets = np.empty(k + 1, dtype=np.int64)
    for i in range(k + 1):
        offsets[i] = int(spec[i])
    thresholds = spec[k + 1:2 * k + 1]
    lam2 = spec[2 * k + 1:3 * k + 1]
    codes = spec[3 * k + 1:4 * k + 1]
    p_max = 0
    for i in range(k):
        p_max = max(p_max, min(offsets[i + 1] - offsets[i], n))
    dq = out[:n]
    Y = out[n:n + k * n].reshape((k, n))
    base = n + k * n
    sv = out[base:base + k * p_max].reshape((k, p_max))
    alpha2 = out[base + k * p_max:base + 2 * k * p_max].reshape((k, p_max))
    residual = out[base + 2 * k * p_max:base + 2 * k * p_max + k]
    nsv = counts[:k]
    rank = counts[k:2 * k]
    active = counts[2 * k:3 * k + 1]
    mode = counts[3 * k + 2:4 * k + 3]
    iters = counts[4 * k + 3:5 * k + 4]
    sv[:] = 0.0
    alpha2[:] = 0.0
    active[:] = 0
    mode[:] = 0
    iters[:] = 0
    sides[:] = 0
    warm = guess.shape[0] == k + 1
    metric = S.shape[0] > 0
    bounded = lb.shape[0] > 0
    Jt = J @ S if metric else J
    y = np.zeros(n)
    # P = I − Vb Vbᵀ, kept as the orthonormal directions Vb (n, n − free) the
    # levels so far have used: projecting costs m·n·(n − free) instead of m·n².
    Vb = np.zeros((n, n))
    used = 0
    free = n
    for i in range(k):
        a, b = offsets[i], offsets[i + 1]
        mi = b - a
        # A = J̃_i P and the residual δX_i − J̃_i y, in loops: numba's BLAS
        # calls cost ~0.5 µs each on these sizes, more than the arithmetic.
        A = np.empty((mi, n))
        res = np.empty(mi)
        c_used = np.empty(used)
        for r in range(mi):
            acc = dx[a + r]
            for t in range(n):
                acc -= Jt[a + r, t] * y[t]
                A[r, t] = Jt[a + r, t]
            res[r] = acc
            for j in range(used):
                c = 0.0
                for t in range(n):
                    c += Jt[a + r, t] * Vb[t, j]
                c_used[j] = c
            for j in range(used):
                c = c_used[j]
                for t in range(n):
                    A[r, t] -= c * Vb[t, j]
        U, s, V = thin_svd(A)
        p = min(mi, free)
        lam2_i = lam2[i]
        eps_i = thresholds[i]
        code = int(codes[i])
        r_i = 0
        y_new = y.copy()
        for j in range(p):
            sj = s[j]
            a2 = _damping(code, sj, eps_i, lam2_i)
            d = sj * sj + a2
            g = 0.0 if (d <= _TINY or (sj <= RANK_TOLERANCE and a2 == 0.0)) else sj / d
            sv[i, j] = sj
            alpha2[i, j] = a2
            if g != 0.0:
                c = 0.0
                for r in range(mi):
                    c += U[r, j] * res[r]
                c *= g
                for t in range(n):
                    y_new[t] += c * V[t, j]
            if sj > RANK_TOLERANCE:
                r_i += 1
        if bounded:
            step = S @ y_new if metric else y_new
            if not _in_bounds(step, lb, ub, FEASIBILITY_TOLERANCE):
                # The level's QP: ½‖A δ − res‖² + ½ δᵀ(V_p α² V_pᵀ + μ (P − V_r V_rᵀ))δ
                # over δ in the range of P (the equality rows V_bᵀδ = 0). There
                # μ P acts as μ I: the term −μ V_b V_bᵀ vanishes on the feasible
                # set, so it is left out.
                H = A.T @ A
                for j in range(p):
                    a2 = alpha2[i, j]
                    wj = a2 - mu if j < r_i else a2
                    for t in range(n):
                        vt = V[t, j] * wj
                        if vt != 0.0:
                            for u in range(n):
                                H[t, u] += vt * V[u, j]
                for t in range(n):
                    H[t, t] += mu
                g_qp = -(A.T @ res)
                row_guess = guess[i] if warm else np.zeros(0, dtype=np.int8)
                ok, delta, it = _bounded_qp(H, g_qp, S, metric, Vb, used, y, lb, ub, i > 0,
                                            row_guess, max_iter)
                iters[i] = it
                if not ok:
                    counts[3 * k + 1] = free
                    return i + 1
                mode[i] = 1
                y_new = y + delta
        y = y_new
        for j in range(r_i):
            for t in range(n):
                Vb[t, used] = V[t, j]
            used += 1
        nsv[i] = p
        rank[i] = r_i
        free -= r_i
        Y[i] = y
        if bounded:
            step = S @ y if metric else y
            active[i] = _count_active(step, lb, ub)
            active_sides(step, lb, ub, sides[i])
    counts[3 * k + 1] = free
    if regularize:
        y_reg = _range_part(Vb, used, y)  # y − P y
        if bounded:
            step = S @ y_reg if metric else y_reg
            if not _in_bounds(step, lb, ub, FEASIBILITY_TOLERANCE):
                # min ½‖y + δ‖² over δ in the range of P, within the bounds.
                row_guess = guess[k] if warm else np.zeros(0, dtype=np.int8)
                ok, delta, it = _bounded_qp(np.eye(n), y.copy(), S, metric, Vb, used, y, lb,
                                            ub, True, row_guess, max_iter)
                iters[k] = it
                if not ok:
                    return k + 1
                mode[k] = 1
                y_reg = y + delta
                step = S @ y_reg if metric else y_reg
            active[k] = _count_active(step, lb, ub)
            active_sides(step, lb, ub, sides[k])
        y = y_reg
    acc = 0.0
    for t in range(n):
        acc += y[t] * y[t]
    out[base + 2 * k * p_max + k] = np.sqrt(acc)
    if metric:
        dq[:] = S @ y
    else:
        dq[:] = y
    if z.shape[0] > 0:
        zy = Sinv @ z if metric else z
        pz = zy - _range_part(Vb, used, zy)  # P z
        if metric:
            dq += S @ pz
        else:
            dq += pz
    if bounded:
        # Within FEASIBILITY_TOLERANCE, or CLIP_TOLERANCE after an active-set
        # QP (its tolerance, and rows widened over solver noise): clip to the
        # exact bounds; a larger excess is a failure (the QP cascade decides).
        for t in range(n):
            if dq[t] < lb[t] - CLIP_TOLERANCE or dq[t] > ub[t] + CLIP_TOLERANCE:
                return k + 1
            dq[t] = min(max(dq[t], lb[t]), ub[t])
    for i in range(k):
        acc = 0.0
        for r in range(offsets[i], offsets[i + 1]):
            v = -dx[r]
            for t in range(n):
                v += J[r, t] * dq[t]
            acc += v * v
        residual[i] = np.sqrt(acc)
    return 0


@nb.njit(cache=True, error_model="numpy")
def all_finite(J, dx):
    """True when every entry of J (m, n) and dx (m,) is finite."""
    m, n = J.shape
    for r in range(m):
        if not np.isfinite(dx[r]):
            return False
        for c in range(n):
            if not np.isfinite(J[r, c]):
                return False
    return True


@nb.njit(cache=True, error_model="numpy")
def limit_gradient(q, mid, weight, gain):
    """``−gain ∇H`` of ``H = Σ w_j (q_j − q̄_j)²`` (:class:`hqp.JointLimitAvoidance`) (n,)."""
    n = q.shape[0]
    z = np.empty(n)
    for j in range(n):
        z[j] = -2.0 * gain * (q[j] - mid[j]) * weight[j]
    return z


@nb.njit(cache=True, error_model="numpy")
def step_bounds(q, idx_q, q_min, q_max, gain, step_max):
    """Joint-limit step bounds (the formula of :class:`hqp.StepBounds`).

    Args:
        q: Configuration (nq,).
        idx_q: q index of each bounded joint (b,).
        q_min: Lower limits of those joints (b,) (−inf for none).
        q_max: Upper limits (b,) (+inf for none).
        gain: ``k_lim``.
        step_max: Speed bound per step (b,) (inf for none).

    Returns:
        ``(lo, hi)`` (b,) each.
    """
    b = idx_q.shape[0]
    lo = np.empty(b)
    hi = np.empty(b)
    for j in range(b):
        qj = q[idx_q[j]]
        lo_j = gain * (q_min[j] - qj) if np.isfinite(q_min[j]) else -np.inf
        hi_j = gain * (q_max[j] - qj) if np.isfinite(q_max[j]) else np.inf
        lo_j = max(lo_j, -step_max[j])
        hi_j = min(hi_j, step_max[j])
        if lo_j > hi_j:
            # Outside the range with a speed limit too small for the
            # pull-back: the fastest move back toward the range.
            lo_j = hi_j = step_max[j] if qj < q_min[j] else -step_max[j]
        lo[j] = lo_j
        hi[j] = hi_j
    return lo, hi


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


class CascadeRun:
    """What :func:`run_cascade` computed, read from the kernel's output arrays.

    Attributes:
        status: 0 when every level (and the regularisation) was solved, else
            the 1-based index of the first one (k + 1: the regularisation)
            whose active-set QP failed; then only the levels before it are
            filled.
        dq: The step (n,) [rad] (bounds applied, null-space term added).
        residual: ``‖J_i δq − δX_i‖`` per level (list of k floats).
        y_norm: ``‖y‖`` of the final point.
        nsv: Number of valid singular values per level.
        rank: Rank per level.
        active: Active bounds after each level and the regularisation.
        free: Freedom left after the last level (dimension of ker J_A).
        mode: Per level and the regularisation: 0 analytic step, 1 active-set QP.
        iterations: KKT systems solved per level and the regularisation.
        sides: Bounds active after each level and the regularisation
            (k + 1, n) int8: −1 lower, +1 upper (the next step's guess).
    """

    __slots__ = ("status", "dq", "residual", "y_norm", "nsv", "rank", "active", "free",
                 "mode", "iterations", "sides", "_out", "_n", "_k", "_pm")

    def __init__(self, status: int, out: np.ndarray, counts: np.ndarray, sides: np.ndarray,
                 n: int, k: int, pm: int):
        self.status = status
        self._out, self._n, self._k, self._pm = out, n, k, pm
        self.dq = out[:n]
        base = n + k * n + 2 * k * pm
        self.residual = out[base:base + k].tolist()
        self.y_norm = float(out[base + k])
        c = counts.tolist()
        self.nsv, self.rank, self.active, self.free = (c[:k], c[k:2 * k], c[2 * k:3 * k + 1],
                                                       c[3 * k + 1])
        self.mode, self.iterations = c[3 * k + 2:4 * k + 3], c[4 * k + 3:5 * k + 4]
        self.sides = sides

    def spectra(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(singular values, α²)`` of every level (views of the output)."""
        out, n, k, pm = self._out, self._n, self._k, self._pm
        base = n + k * n
        shift = k * pm
        return [(out[o:o + p], out[o + shift:o + shift + p])
                for o, p in zip(range(base, base + shift, pm), self.nsv, strict=True)]

    def points(self) -> np.ndarray:
        """The point ``y`` after each level (k, n) (a view of the output)."""
        n, k = self._n, self._k
        return self._out[n:n + k * n].reshape(k, n)


def profile_code(filter: Filter) -> int | None:
    """The kernel's code of ``filter``'s profile, or None for a custom one."""
    return filter.spec.compiled_code


def stacked_arrays(levels: Sequence[LevelProblem], rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Every level's J and δX stacked.

    :class:`hqp.StackedLevels`' own arrays when the levels are still its
    blocks, else new ones.
    """
    if isinstance(levels, StackedLevels):
        return levels.J, levels.dx
    if len(levels) == 1:
        return np.ascontiguousarray(levels[0].J), levels[0].dx
    return (np.concatenate([lv.J for lv in levels]),
            np.concatenate([lv.dx for lv in levels]))


def level_spec(filters: Sequence[Filter], dims: Sequence[int],
               n: int) -> tuple[np.ndarray, int] | None:
    """The ``spec`` argument of :func:`cascade`, and ``p_max``.

    None if a filter's profile is custom (the kernel cannot evaluate it).

    Args:
        filters: Each level's filter.
        dims: Each level's number of rows.
        n: Number of columns (nv).
    """
    k = len(dims)
    spec = [0.0] * (4 * k + 1)
    rows = 0
    pm = 0
    for i, (f, m) in enumerate(zip(filters, dims, strict=True)):
        code = profile_code(f)
        if code is None:
            return None
        rows += m
        pm = max(pm, min(m, n))
        spec[i + 1] = rows
        spec[k + 1 + i] = f.threshold
        spec[2 * k + 1 + i] = f.max_damping * f.max_damping
        spec[3 * k + 1 + i] = code
    return np.array(spec), pm


def run_cascade(levels: Sequence[LevelProblem], S: np.ndarray | None = None,
                Sinv: np.ndarray | None = None, z: np.ndarray | None = None,
                lb: np.ndarray | None = None, ub: np.ndarray | None = None,
                regularize: bool = False, mu: float = 0.0,
                guess: np.ndarray | None = None,
                max_iter: int = ACTIVE_SET_ITERATIONS) -> CascadeRun | None:
    """Run :func:`cascade` on equality levels; None if a filter is custom.

    Args:
        levels: The levels (equality rows only; the caller checks).
        S: Metric factor (n, n) or None (identity).
        Sinv: ``S⁻¹`` (n, n), needed with ``S`` and ``z``.
        z: Null-space vector (n,) or None.
        lb: Lower step bounds (n,) or None (then ``ub`` is None too).
        ub: Upper step bounds (n,) or None.
        regularize: Finish with the minimum-norm level (hqp).
        mu: Free-motion damping of the levels' QPs (hqp).
        guess: Previous step's active bounds (k + 1, n) int8, or None.
        max_iter: KKT systems per active-set QP (0: none).
    """
    k = len(levels)
    if isinstance(levels, StackedLevels):
        if levels.spec is None:
            return None
        spec, pm = levels.spec
        rows = levels.J.shape[0]
    else:
        built = level_spec([lv.filter for lv in levels], [lv.J.shape[0] for lv in levels],
                           levels[0].J.shape[1])
        if built is None:
            return None
        spec, pm = built
        rows = int(spec[k])
    n = levels[0].J.shape[1]
    J, dx = stacked_arrays(levels, rows)
    # Zeroed: when a level's step is infeasible the later ones stay unfilled.
    out = np.zeros(n + k * n + 2 * k * pm + k + 1)
    counts = np.zeros(5 * k + 4, dtype=np.int64)
    sides = np.zeros((k + 1, n), dtype=np.int8)
    if guess is None or guess.shape != (k + 1, n):
        guess = _NO_GUESS
    status = cascade(
        J, dx, spec, EMPTY_MATRIX if S is None else S,
        EMPTY_MATRIX if Sinv is None else Sinv, EMPTY_VECTOR if z is None else z,
        EMPTY_VECTOR if lb is None else lb, EMPTY_VECTOR if ub is None else ub,
        regularize, mu, guess, max_iter, out, counts, sides)
    return CascadeRun(status, out, counts, sides, n, k, pm)


_NO_GUESS = np.zeros((0, 0), dtype=np.int8)

EMPTY_VECTOR = np.zeros(0)
"""Stands for "none" in the kernel's optional vector arguments."""

EMPTY_MATRIX = np.zeros((0, 0))
"""Stands for the identity in the kernel's optional matrix arguments."""


_warm = False


def warm_up() -> None:
    """Load (or, the first time after install, compile) every kernel now.

    numba compiles on first call and caches the machine code beside the
    sources; loading it takes ~0.2 s per process, compiling ~10 s once.
    Schemes call this when they are built, so that the first control step
    does not pay it.
    """
    global _warm
    if _warm:
        return
    n = 3
    J = np.eye(2, n)
    spec, pm = level_spec([_WARM_FILTER, _WARM_FILTER], [1, 1], n)
    out = np.zeros(n + 2 * n + 2 * 2 * pm + 2 + 1)
    counts = np.zeros(5 * 2 + 4, dtype=np.int64)
    sides = np.zeros((3, n), dtype=np.int8)
    lb, ub = np.full(n, -0.1), np.full(n, 0.1)
    cascade(J, np.ones(2), spec, np.eye(n), np.eye(n), np.ones(n), lb, ub, True, 1e-3,
            sides.copy(), ACTIVE_SET_ITERATIONS, out, counts, sides)
    cascade(J, np.ones(2), spec, EMPTY_MATRIX, EMPTY_MATRIX, EMPTY_VECTOR, lb, ub, True, 1e-3,
            _NO_GUESS, ACTIVE_SET_ITERATIONS, out, counts, sides)
    cascade(J, np.ones(2), spec, EMPTY_MATRIX, EMPTY_MATRIX, EMPTY_VECTOR, EMPTY_VECTOR,
            EMPTY_VECTOR, False, 0.0, _NO_GUESS, 0, out, counts, sides)
    thin_svd(np.eye(12))
    all_finite(J, np.ones(2))
    # The numpy QP path's calls (hqp.schemes.hqp._Cascade._active_set).
    W = np.zeros(n, dtype=np.int8)
    initial_working_set(lb, ub, np.ones(n, dtype=np.bool_), W, W)
    initial_working_set(lb, ub, np.ones(n, dtype=np.bool_), np.zeros(0, dtype=np.int8), W)
    active_sides(np.zeros(n), lb, ub, W)
    active_set_qp(np.eye(n), np.ones(n), np.eye(n), lb, ub, W, ACTIVE_SET_ITERATIONS,
                  ACTIVE_SET_TOLERANCE)
    step_bounds(np.zeros(n), np.arange(n), lb, ub, 0.5, np.full(n, np.inf))
    limit_gradient(np.zeros(n), lb, ub, 0.1)
    _warm = True


_WARM_FILTER = Filter(0.1, 0.1)

