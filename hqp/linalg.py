"""Small linear-algebra helpers shared by the schemes (pure numpy)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from hqp.executors.constants import RANK_TOLERANCE


def svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD ``A = U diag(s) Vt`` of an (m, r) matrix.

    Returns U (m, m), s (min(m, r),) descending, Vt (r, r). An empty matrix
    gives empty factors of the right shapes.
    """
    m, r = A.shape
    if m == 0 or r == 0:
        return np.eye(m), np.zeros(0), np.eye(r)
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
