"""One-sided Jacobi SVD for the small matrices of a step (numba).

One-sided Jacobi (Hestenes 1958; Demmel & Veselić 1992) is accurate to the
relative precision of each singular value and, on the few rows of a level,
3× cheaper than LAPACK's drivers with their workspace queries (2 µs against
6 µs for 3×23); above :data:`JACOBI_MAX_ROWS` values LAPACK is the faster.
"""

from __future__ import annotations

import numba as nb
import numpy as np

JACOBI_MAX_ROWS = 10
"""Above this many singular values LAPACK's driver is used (equal cost at 12)."""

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

