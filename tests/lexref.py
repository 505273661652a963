"""An independent, brute-force lexicographic reference for small problems (n ≤ 5).

Shares no code with :mod:`hqp.executors.reference.lexicographic`. Works in δq
directly (no change of variables, no null-space basis, no active-set method):
for each level, every combination of

* a state per inequality row: inside its band (a hard constraint), above it
  or below it (then the row's excess is a least-squares term), and
* a set of box / carried rows held at one of their bounds (at most n minus
  the rank of the carried equalities),

gives an equality-constrained least-squares problem, solved in closed form by
batched pseudoinverses (``x = E⁺e + (I − E⁺E) (P(I − E⁺E))⁺ (q − P E⁺e)``).
Feasible candidates are kept and the smallest true cost wins. With a finite
box the feasible set is bounded, so some optimum has an active set on which
the level's least-squares problem has a unique solution: it is one of the
candidates, and the minimum over candidates is the exact optimum. What the
level achieved (``J_e δq``, the slacks) is then carried down as equalities and
shifted bands, and the last level minimises ``½ δqᵀ W δq``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

RCOND = 1e-10
FEAS_TOL = 1e-11


@dataclass
class RefLevel:
    J: np.ndarray
    dx: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None


@dataclass
class RefResult:
    residuals: list[float]  # per level: sqrt(2 × optimal cost)
    dq: np.ndarray


def _pinv(A: np.ndarray, tol: float) -> np.ndarray:
    """Batched pseudoinverse (B, m, n) -> (B, n, m), singular values ≤ tol (absolute) cut."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
    return np.einsum("bji,bj,bkj->bik", Vt, inv, U)


def _subsets(rows: int, kmax: int):
    """(indices, sides) per size k ≤ kmax, as arrays (B, k)."""
    for k in range(kmax + 1):
        combos = list(itertools.combinations(range(rows), k))
        if not combos:
            continue
        sides = list(itertools.product((-1, 1), repeat=k))
        idx = np.array([c for c in combos for _ in sides], dtype=int).reshape(len(combos)
                                                                              * len(sides), k)
        sgn = np.array([s for _ in combos for s in sides], dtype=int).reshape(idx.shape)
        yield idx, sgn


def _best(P, q, Eeq, eeq, H, hlo, hhi, extra_check, cost):
    """Minimise ½‖P x − q‖² s.t. Eeq x = eeq, hlo ≤ H x ≤ hhi (enumeration)."""
    n = P.shape[1]
    rank_eq = np.linalg.matrix_rank(Eeq, tol=1e-9) if Eeq.shape[0] else 0
    best_cost, best_x = np.inf, None
    for idx, sgn in _subsets(H.shape[0], n - rank_eq):
        B, k = idx.shape
        rows = H[idx]  # (B, k, n)
        rhs = np.where(sgn > 0, hhi[idx], hlo[idx])  # (B, k)
        ok = np.all(np.isfinite(rhs), axis=1)
        if not ok.any():
            continue
        rows, rhs = rows[ok], rhs[ok]
        B = rows.shape[0]
        E = np.concatenate([np.broadcast_to(Eeq, (B,) + Eeq.shape), rows], axis=1)
        e = np.concatenate([np.broadcast_to(eeq, (B, eeq.size)), rhs], axis=1)
        if E.shape[1] == 0:
            Ep = np.zeros((B, n, 0))
        else:
            Ep = np.linalg.pinv(E, rcond=RCOND)
        xp = np.einsum("bij,bj->bi", Ep, e)
        consistent = (np.linalg.norm(np.einsum("bij,bj->bi", E, xp) - e, axis=1)
                      <= 1e-9 * (1 + np.abs(e).max(axis=1, initial=0)))
        Pn = np.eye(n) - np.einsum("bij,bjk->bik", Ep, E)
        PPn = np.einsum("ij,bjk->bik", P, Pn)
        p_tol = RCOND * max(1.0, float(np.linalg.norm(P)))
        z = np.einsum("bij,bj->bi", _pinv(PPn, p_tol),
                      q[None, :] - np.einsum("ij,bj->bi", P, xp))
        x = xp + np.einsum("bij,bj->bi", Pn, z)
        Hx = x @ H.T
        scale = 1 + np.abs(np.concatenate([hlo[np.isfinite(hlo)], hhi[np.isfinite(hhi)]])
                           ).max(initial=0)
        feas = consistent & np.all((Hx >= hlo - FEAS_TOL * scale)
                                   & (Hx <= hhi + FEAS_TOL * scale), axis=1)
        if Eeq.shape[0]:
            feas &= np.all(np.abs(x @ Eeq.T - eeq) <= 1e-9 * (1 + np.abs(eeq).max()), axis=1)
        for b in np.flatnonzero(feas):
            if not extra_check(x[b]):
                continue
            c = cost(x[b])
            if c < best_cost:
                best_cost, best_x = c, x[b]
    return best_cost, best_x


def reference_lexicographic(levels: list[RefLevel], lb: np.ndarray, ub: np.ndarray,
                            W: np.ndarray | None = None) -> RefResult:
    """The exact lexicographic optimum by enumeration (finite box required)."""
    n = lb.shape[0]
    assert np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))
    Eeq, eeq = np.zeros((0, n)), np.zeros(0)
    H, hlo, hhi = np.eye(n), lb.astype(float), ub.astype(float)
    residuals = []
    for lv in levels:
        if lv.lower is None:
            eq = np.ones(lv.J.shape[0], dtype=bool)
            low = upp = np.zeros(lv.J.shape[0])
        else:
            eq = (lv.lower == 0) & (lv.upper == 0)
            low, upp = lv.lower, lv.upper
        Je, de = lv.J[eq], lv.dx[eq]
        JI, dI, loI, hiI = lv.J[~eq], lv.dx[~eq], low[~eq], upp[~eq]

        def cost(x, Je=Je, de=de, JI=JI, dI=dI, loI=loI, hiI=hiI):
            v = JI @ x - dI
            ex = v - np.clip(v, loI, hiI)
            return 0.5 * float(np.sum((Je @ x - de) ** 2) + np.sum(ex**2))

        best_cost, best_x = np.inf, None
        for state in itertools.product((0, 1, -1), repeat=JI.shape[0]):
            st = np.array(state, dtype=int)
            tgt = np.where(st > 0, dI + hiI, dI + loI)
            sel = st != 0
            if not np.all(np.isfinite(tgt[sel])):
                continue
            P = np.vstack([Je, JI[sel]])
            q = np.concatenate([de, tgt[sel]])
            inside = ~sel

            def check(x, inside=inside, JI=JI, dI=dI, loI=loI, hiI=hiI):
                v = (JI @ x - dI)[inside]
                return bool(np.all(v >= loI[inside] - 1e-11) and np.all(v <= hiI[inside] + 1e-11))

            c, x = _best(P, q, Eeq, eeq, H, hlo, hhi, check, cost)
            if c < best_cost:
                best_cost, best_x = c, x
        assert best_x is not None, "the reference found no feasible candidate"
        residuals.append(float(np.sqrt(2 * max(best_cost, 0.0))))
        # Carry down what the level achieved.
        Eeq = np.vstack([Eeq, Je])
        eeq = np.concatenate([eeq, Je @ best_x])
        if JI.shape[0]:
            v = JI @ best_x - dI
            w = v - np.clip(v, loI, hiI)
            H = np.vstack([H, JI])
            hlo = np.concatenate([hlo, loI + dI + w])
            hhi = np.concatenate([hhi, hiI + dI + w])
    Wm = np.eye(n) if W is None else W
    L = np.linalg.cholesky(Wm)
    _, x = _best(L.T, np.zeros(n), Eeq, eeq, H, hlo, hhi, lambda x: True,
                 lambda x: 0.5 * float(x @ Wm @ x))
    assert x is not None
    return RefResult(residuals=residuals, dq=x)
