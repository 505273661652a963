"""Small linear-algebra helpers shared by the schemes (pure numpy)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from hqp.executors.constants import RANK_TOLERANCE

DIVIDE_AND_CONQUER_MAX = 25
"""Largest ``min(m, r)`` whose SVD uses LAPACK's divide-and-conquer driver
(``dgesdd``); larger ones use the QR-iteration driver (``dgesvd``).

Up to 25 (LAPACK's ``SMLSIZ``) ``dgesdd`` runs QR iteration on the bidiagonal
itself, with no level-3 BLAS. Above, its divide-and-conquer merges call
``dgemm``, which scipy's OpenBLAS threads: on a shared 2-core machine a
(40, 38) SVD (Talos' first level) then took 118 ms median, 166 ms p99, against
0.43 ms with one BLAS thread and 0.48 ms for ``dgesvd`` (which stays under
1 ms up to (60, 44) with the default threads); the whole-body step's p99 was
that SVD."""


def svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD ``A = U diag(s) Vt`` of an (m, r) matrix.

    Returns U (m, m), s (min(m, r),) descending, Vt (r, r). An empty matrix
    gives empty factors of the right shapes.
    """
    m, r = A.shape
    if m == 0 or r == 0:
        return np.eye(m), np.zeros(0), np.eye(r)
    if min(m, r) > DIVIDE_AND_CONQUER_MAX:
        U, s, Vt, info = lapack.dgesvd(A, full_matrices=1)
        if info == 0:
            return U, s, Vt
        return np.linalg.svd(A, full_matrices=True)  # raises LinAlgError if it fails too
    # LAPACK's divide-and-conquer driver directly: half the cost of
    # numpy.linalg.svd's wrapper on the small matrices of a step.
    U, s, Vt, info = lapack.dgesdd(A, full_matrices=1)
    if info != 0:
        # dgesdd did not converge (rare); the QR-iteration driver is slower but
        # more robust. numpy raises LinAlgError if that fails too.
        return np.linalg.svd(A, full_matrices=True)
    return U, s, Vt


def numerical_rank(s: np.ndarray, tol: float = RANK_TOLERANCE) -> int:
    """Number of singular values above ``tol`` (absolute)."""
    return int(np.count_nonzero(s > tol))


def null_space_basis(Vt: np.ndarray, rank: int) -> np.ndarray:
    """Orthonormal basis (r, r - rank) of the kernel, from a full SVD's Vt."""
    return Vt[rank:].T


def projector(Vt: np.ndarray, rank: int) -> np.ndarray:
    """Orthogonal projector (r, r) onto the kernel: ``I − V_r V_rᵀ``."""
    Vr = Vt[:rank].T
    return np.eye(Vt.shape[0]) - Vr @ Vr.T
