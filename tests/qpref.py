"""An independent dense solver of the filtered hierarchical QP, for small problems.

Shares no code with the executors. Works in ``y = S⁻¹ δq`` (``S Sᵀ = W⁻¹``)
with projectors built from the *stacked* rows of the levels above (not the
executors' level-by-level bases), and solves each level's strictly convex QP by
enumerating the rows held at a bound (a dense KKT system per set; the
feasible candidate of least cost is the unique optimum). Equality levels only; ``null_damping > 0``
or a filter on every level makes every level's QP strictly convex.

Level i minimises (docs/mathematics.md §4)::

    ½‖J_i δq − δX_i‖² + ½ (y − y_{i−1})ᵀ (D_i + μ N_i N_iᵀ) (y − y_{i−1})

over ``y`` keeping ``J_j S y`` of the levels above and ``lb ≤ S y ≤ ub``, where
``J_i S P = U diag(σ) V'ᵀ`` (``P`` the projector onto the kernel of the levels
above), ``D_i = Σ_{σ_j > tol} α²(σ_j) v'_j v'_jᵀ`` and ``N_i`` the kernel of
``[J_A S; J_i S]``. A last level minimises ``½‖y‖²``.
"""

from __future__ import annotations

import itertools

import numpy as np

RANK_TOL = 1e-9
FEAS = 1e-12


def _kernel(A: np.ndarray, n: int) -> np.ndarray:
    if A.shape[0] == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(A)
    return Vt[int(np.sum(s > RANK_TOL)):].T


def box_qp(H, g, G, lo, hi):
    """``min ½xᵀHx + gᵀx`` s.t. ``lo ≤ G x ≤ hi`` (H positive definite), by enumeration.

    Every set of rows held at one of their bounds gives an equality-constrained
    minimiser (one KKT system; dependent sets are skipped: an independent subset
    spans the same face). The optimum is the minimiser on its own active set, so
    the feasible candidate of least cost is the optimum; no multiplier test.
    """
    nv, c = H.shape[0], G.shape[0]
    best, best_cost = None, np.inf
    for size in range(0, min(nv, c) + 1):
        for rows in itertools.combinations(range(c), size):
            for sides in itertools.product((-1, 1), repeat=size):
                idx = list(rows)
                e = np.array([hi[j] if sd > 0 else lo[j] for j, sd in zip(idx, sides, strict=True)])
                if size and not np.all(np.isfinite(e)):
                    continue
                E = G[idx]
                K = np.block([[H, E.T], [E, np.zeros((size, size))]])
                if size and np.linalg.matrix_rank(E, tol=1e-10) < size:
                    continue
                rhs = np.concatenate([-g, e])
                sol = np.linalg.solve(K, rhs)
                sol += np.linalg.solve(K, rhs - K @ sol)  # refined: K reaches cond 1e9
                x = sol[:nv]
                v = G @ x
                if np.any(v < lo - FEAS) or np.any(v > hi + FEAS):
                    continue
                cost = 0.5 * x @ H @ x + g @ x
                if cost < best_cost:
                    best, best_cost = x, cost
    if best is None:
        raise RuntimeError("no feasible candidate (infeasible box?)")
    return best


def solve(levels, filters, lb, ub, W=None, mu=1e-3):
    """The filtered lexicographic optimum δq (n,) of equality levels ``(J, dx)``."""
    n = levels[0][0].shape[1]
    if W is None:
        S = np.eye(n)
    else:
        L = np.linalg.cholesky(np.asarray(W, dtype=float))  # W = L Lᵀ, W⁻¹ = L⁻ᵀ L⁻¹
        S = np.linalg.inv(L).T
    y = np.zeros(n)
    JA = np.zeros((0, n))
    for (J, dx), f in zip(levels, filters, strict=True):
        Js = J @ S
        B = _kernel(JA, n)  # y = y0 + B v: the levels above keep J_A S y
        P = B @ B.T
        _, s, Vt = np.linalg.svd(Js @ P)
        a2 = np.where(s > RANK_TOL, f.damping(s), 0.0)
        D = (Vt[:s.size].T * a2) @ Vt[:s.size]
        N = _kernel(np.vstack([JA, Js]), n)
        Q = D + mu * N @ N.T
        # cost in v: ½‖Js (y + B v) − dx‖² + ½ vᵀ Bᵀ Q B v
        A = Js @ B
        H = A.T @ A + B.T @ Q @ B
        g = A.T @ (Js @ y - dx)
        G = S @ B
        v = box_qp(H, g, G, lb - S @ y, ub - S @ y)
        y = y + B @ v
        JA = np.vstack([JA, Js])
    B = _kernel(JA, n)
    if B.shape[1]:
        v = box_qp(np.eye(B.shape[1]), B.T @ y, S @ B, lb - S @ y, ub - S @ y)
        y = y + B @ v
    return S @ y
