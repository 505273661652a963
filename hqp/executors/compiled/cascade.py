"""The compiled cascade: every level of a step in one numba call.

Per level: the SVD of the projected Jacobian, the filter gains, the step and
the projector update; with step bounds (``hqp``) the feasibility test of each
level's analytic step, and for a level whose step leaves the bounds its QP by
the KKT-verified active set (:mod:`.active_set`); then the null-space term and
the residuals. A step crosses into compiled code once instead of a few
hundred times on 3×23 matrices, where each numpy call costs 0.5–2 µs.

Mathematics, in the variable ``y`` (``δq = S y``, ``S Sᵀ = W⁻¹``): ``P``
starts at the identity; level i takes ``A = J̃_i P`` (``J̃ = J S``),
``y += V diag(g) Uᵀ (δX_i − J̃_i y)`` over the ``p = min(m_i, r)`` leading
singular triplets, and ``P −= V_k V_kᵀ`` over the ``k`` singular values above
the rank tolerance. ``P`` is kept as ``I − V_b V_bᵀ``, ``V_b`` the directions
used so far (``docs/mathematics.md`` §2).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba as nb
import numpy as np

from hqp.executors.compiled.active_set import (
    active_set_qp,
    active_sides,
    initial_working_set,
    primal_active_set_qp,
)
from hqp.executors.compiled.svd import thin_svd
from hqp.executors.constants import (
    ACTIVE_SET_ITERATIONS,
    ACTIVE_SET_TOLERANCE,
    CLIP_TOLERANCE,
    FEASIBILITY_TOLERANCE,
    PROXIMAL_ITERATIONS,
    PROXIMAL_TOLERANCE,
    RANK_TOLERANCE,
    TIE_BREAK,
)
from hqp.filtering import Filter

_TINY = RANK_TOLERANCE * RANK_TOLERANCE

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
def _bounded_qp(H, g, S, metric, Vb, used, y, lb, ub, widen, guess, max_iter):
    """``min ½δᵀHδ + gᵀδ`` over ``δ`` with ``V_bᵀδ = 0`` and ``lb ≤ S(y + δ) ≤ ub``.

    By :func:`active_set_qp`; rows violated at ``δ = 0`` by solver noise
    (≤ CLIP_TOLERANCE, only when ``widen``: after the first level) are
    widened, as :mod:`hqp.schemes.hqp` does. When that does not verify and
    ``δ = 0`` is feasible, by :func:`primal_active_set_qp` from there (a
    step length: no inconsistent working set; only on that failure path).

    Returns:
        ``(ok, δ (n,), KKT systems solved)``.
    """
    M, lo, hi, W = _level_rows(S, metric, Vb, used, y, lb, ub, widen, guess)
    ok, delta, it = active_set_qp(H, g, M, lo, hi, W, max_iter, ACTIVE_SET_TOLERANCE)
    if ok or max_iter == 0:  # 0: every QP to the back-end
        return ok, delta, it
    rows = M.shape[0]
    zero = np.zeros(y.shape[0])
    for j in range(rows):
        if lo[j] > ACTIVE_SET_TOLERANCE or hi[j] < -ACTIVE_SET_TOLERANCE:
            return False, delta, it
    W0 = _equality_rows(rows, y.shape[0])
    ok, d2, it2 = primal_active_set_qp(H, g, M, lo, hi, zero, W0, max_iter + 6 * rows,
                                       ACTIVE_SET_TOLERANCE)
    return ok, d2, it + it2


@nb.njit(cache=True, error_model="numpy")
def _equality_rows(rows, n):
    """The first working set of :func:`primal_active_set_qp`: the ``V_bᵀδ = 0`` rows.

    The bounds tight at the start enter one by one through the ratio test
    (blocking at a zero step), so that the working set stays linearly
    independent: at a degenerate point (more tight rows than freedom) a
    working set of every tight row has non-unique multipliers, and its
    dual steps can cycle.
    """
    W = np.zeros(rows, dtype=np.int8)
    W[n:] = 1
    return W


@nb.njit(cache=True, error_model="numpy")
def _tight_rows(M, lo, hi, x, n):
    """The working set of the rows tight at ``x`` (box rows; the V_b rows).

    The first working set of the polish: with a semidefinite Hessian the
    rows tight at the tie-broken optimum are what makes its reduced
    Hessian regular.
    """
    rows = M.shape[0]
    W = np.zeros(rows, dtype=np.int8)
    for j in range(rows):
        if j >= n:
            W[j] = 1
            continue
        v = 0.0
        for t in range(M.shape[1]):
            v += M[j, t] * x[t]
        if np.isfinite(hi[j]) and hi[j] - v <= FEASIBILITY_TOLERANCE:
            W[j] = 1
        elif np.isfinite(lo[j]) and v - lo[j] <= FEASIBILITY_TOLERANCE:
            W[j] = -1
    return W


@nb.njit(cache=True, error_model="numpy")
def _level_rows(S, metric, Vb, used, y, lb, ub, widen, guess):
    """The rows ``lo ≤ M δ ≤ hi`` of a level's QP (box, then ``V_bᵀδ = 0``), and ``W``.

    ``W`` is the first working set of :func:`active_set_qp` (see :func:`_bounded_qp`).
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
    return M, lo, hi, W


@nb.njit(cache=True, error_model="numpy")
def _polish(H0, g, S, metric, Vb, used, y, lb, ub, widen, delta, max_iter):
    """The level's QP with its exact Hessian ``H0`` from the bounds active at ``y + δ``.

    ``H0`` (μ < TIE_BREAK) may be singular on the kernel of the level's rows;
    the KKT system on a working set is regular when the active rows cover
    that kernel. A KKT-verified point is then an exact optimum of the level
    (sufficient for a convex QP). By :func:`primal_active_set_qp` from the
    feasible ``δ`` (the tie-broken optimum). Returns ``(True, δ', KKT systems, True)``
    when it verifies, else ``(True, δ, KKT systems, False)``: keep ``δ``.
    """
    n = y.shape[0]
    M, lo, hi, _ = _level_rows(S, metric, Vb, used, y, lb, ub, widen,
                               np.zeros(0, dtype=np.int8))
    W = _tight_rows(M, lo, hi, delta, n)
    ok, d0, it = primal_active_set_qp(H0, g, M, lo, hi, delta, W, max_iter + 2 * M.shape[0],
                                      ACTIVE_SET_TOLERANCE)
    if ok:
        return True, d0, it, True
    return True, delta, it, False


@nb.njit(cache=True, error_model="numpy")
def _in_bounds(dq, lb, ub, tol):
    for j in range(dq.shape[0]):
        if dq[j] < lb[j] - tol or dq[j] > ub[j] + tol:
            return False
    return True


@nb.njit(cache=True, error_model="numpy")
def _mark_active(step, lb, ub, row):
    """:func:`active_sides` into ``row`` (zeroed first); returns how many bounds are active."""
    row[:] = 0
    active_sides(step, lb, ub, row)
    count = 0
    for j in range(row.shape[0]):
        if row[j] != 0:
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
    tie = max(mu, TIE_BREAK)
    extra = tie - mu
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
                # The level's QP: ½‖A δ − res‖² + ½ δᵀ(V_r α² V_rᵀ + μ (P − V_r V_rᵀ))δ
                # over δ in the range of P (the equality rows V_bᵀδ = 0). There
                # μ P acts as μ I: the term −μ V_b V_bᵀ vanishes on the feasible
                # set, so it is left out. The filter acts on the r_i directions
                # with σ > RANK_TOLERANCE only: the direction of a zero singular
                # value is an arbitrary one of the kernel, where D is undefined
                # and the level's cost is μ alone (as in the reference).
                H = A.T @ A
                for j in range(r_i):
                    wj = alpha2[i, j] - tie
                    for t in range(n):
                        vt = V[t, j] * wj
                        if vt != 0.0:
                            for u in range(n):
                                H[t, u] += vt * V[u, j]
                for t in range(n):
                    H[t, t] += tie
                g_qp = -(A.T @ res)
                row_guess = guess[i] if warm else np.zeros(0, dtype=np.int8)
                ok, delta, it = _bounded_qp(H, g_qp, S, metric, Vb, used, y, lb, ub, i > 0,
                                            row_guess, max_iter)
                iters[i] = it
                if not ok:
                    counts[3 * k + 1] = free
                    return i + 1
                if extra > 0.0:
                    # The level's exact Hessian (damping μ < TIE_BREAK): H less the
                    # tie-break's extra curvature on the kernel of the level's rows.
                    H0 = H.copy()
                    for t in range(n):
                        H0[t, t] -= extra
                    for j in range(r_i):
                        for t in range(n):
                            vt = V[t, j] * extra
                            for u in range(n):
                                H0[t, u] += vt * V[u, j]
                    ok, delta, it, done = _polish(H0, g_qp, S, metric, Vb, used, y, lb, ub,
                                                  i > 0, delta, max_iter)
                    iters[i] += it
                    # Proximal iterations: the tie-break curvature moved onto the
                    # previous iterate, so that a fixed point is an exact optimum
                    # of the level with the damping asked for (docs/mathematics.md §4).
                    for _ in range(0 if done else PROXIMAL_ITERATIONS):
                        free_part = delta - _range_part(V, r_i, delta)
                        g_k = g_qp - extra * free_part
                        step_guess = np.zeros(n, dtype=np.int8)
                        active_sides(S @ (y + delta) if metric else y + delta, lb, ub,
                                     step_guess)
                        ok, d_next, it = _bounded_qp(H, g_k, S, metric, Vb, used, y, lb, ub,
                                                     i > 0, step_guess, max_iter)
                        iters[i] += it
                        if not ok:
                            counts[3 * k + 1] = free
                            return i + 1
                        change = 0.0
                        size = 0.0
                        for t in range(n):
                            change = max(change, abs(d_next[t] - delta[t]))
                            size = max(size, abs(d_next[t]))
                        delta = d_next
                        if change <= PROXIMAL_TOLERANCE * (1.0 + size):
                            break
                    if not done:
                        ok, delta, it, done = _polish(H0, g_qp, S, metric, Vb, used, y, lb,
                                                      ub, i > 0, delta, max_iter)
                        iters[i] += it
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
            active[i] = _mark_active(step, lb, ub, sides[i])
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
            active[k] = _mark_active(step, lb, ub, sides[k])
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


def run_cascade(J: np.ndarray, dx: np.ndarray, spec: np.ndarray, pm: int,
                S: np.ndarray | None = None, Sinv: np.ndarray | None = None,
                z: np.ndarray | None = None, lb: np.ndarray | None = None,
                ub: np.ndarray | None = None, regularize: bool = False, mu: float = 0.0,
                guess: np.ndarray | None = None,
                max_iter: int = ACTIVE_SET_ITERATIONS) -> CascadeRun:
    """Run :func:`cascade` on stacked equality levels.

    Args:
        J: Every level's rows stacked (m, n), C-ordered.
        dx: Desired displacements stacked (m,).
        spec: The levels' description from :func:`level_spec`.
        pm: Its ``p_max``.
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
    k = (spec.shape[0] - 1) // 4
    n = J.shape[1]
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
