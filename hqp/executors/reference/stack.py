"""The analytic stack of tasks and the global scheme in numpy (reference executor).

Written from the mathematics (``docs/mathematics.md`` §2), importing nothing
from the native executor, so that each checks the other. In the W metric
(``δq = S y``, ``S Sᵀ = W⁻¹``) every projector is orthogonal; the cascade
keeps an orthonormal basis ``Z`` of the freedom left, level i inverts the
small matrix ``J_i S Z`` with its filter and the basis shrinks by the level's
(unfiltered) rank.
"""

from __future__ import annotations

import math

import numpy as np

from hqp.linalg import numerical_rank, svd
from hqp.problem import LevelReport, StepProblem, StepResult


def solve_stack(problem: StepProblem, literal: bool = False) -> StepResult:
    """The corrected (or, ``literal``, the printed) algorithm 6 of the paper.

    Args:
        problem: The step; equality rows only. ``problem.z``, when set, is
            projected into the null space of the whole stack and added.
        literal: The paper's printed algorithm (single-task projectors,
            previous-increment residual); it breaks strict priority from the
            third level on and is kept for reproduction only.

    """
    S = problem.metric_factor
    n = problem.nv
    run = _literal_cascade if literal else _cascade
    y, spectra = run(problem, S, n)
    dq = y if S is None else S @ y
    if problem.z is not None:
        dq = dq + _project_z(problem, S, problem.z, literal)
    return StepResult(dq=dq, levels=_reports(problem, dq, spectra), scheme="stack",
                      problem=problem, executor="reference")


def _rows(problem: StepProblem, i: int, S):
    a, b = problem.offsets[i], problem.offsets[i + 1]
    J = problem.J[a:b]
    return (J if S is None else J @ S), problem.dx[a:b]


def _cascade(problem: StepProblem, S, n: int):
    y = np.zeros(n)
    Z = None  # the identity at the first level
    spectra = []
    for i in range(problem.k):
        Jt, dx = _rows(problem, i, S)
        A = Jt if Z is None else Jt @ Z
        U, s, Vt = svd(A)
        gains, alpha2 = problem.filters[i].gains(s)
        p = s.size
        u = (gains * ((dx - Jt @ y) @ U[:, :p])) @ Vt[:p]
        y += u if Z is None else Z @ u
        rank = numerical_rank(s)
        kernel = Vt[rank:].T
        Z = kernel if Z is None else Z @ kernel
        spectra.append((s, alpha2, rank))
    return y, spectra


def _literal_cascade(problem: StepProblem, S, n: int):
    y = np.zeros(n)
    step = np.zeros(n)  # δq_{i-1}: the previous level's increment only
    P = np.eye(n)
    spectra = []
    for i in range(problem.k):
        Jt, dx = _rows(problem, i, S)
        U, s, Vt = svd(Jt @ P)
        gains, alpha2 = problem.filters[i].gains(s)
        p = s.size
        step = P @ (Vt[:p].T @ (gains * (U[:, :p].T @ (dx - Jt @ step))))
        y += step
        # The printed projector: task i alone, unfiltered.
        _, s_i, Vt_i = svd(Jt)
        r_i = numerical_rank(s_i)
        P = np.eye(n) - Vt_i[:r_i].T @ Vt_i[:r_i]
        spectra.append((s, alpha2, numerical_rank(s)))
    return y, spectra


def _project_z(problem: StepProblem, S, z: np.ndarray, literal: bool) -> np.ndarray:
    """``P_k z`` with P_k the W-orthogonal projector of the whole stack."""
    if literal:
        a, b = problem.offsets[-2], problem.offsets[-1]
        JA = problem.J[a:b]
    else:
        JA = problem.J
    Jt = JA if S is None else JA @ S
    _, s, Vt = svd(Jt)
    Vr = Vt[:numerical_rank(s)].T
    if S is None:
        return z - Vr @ (Vr.T @ z)
    y = np.linalg.solve(S, z)  # P = S (I − V Vᵀ) S⁻¹
    return S @ (y - Vr @ (Vr.T @ y))


def _reports(problem: StepProblem, dq: np.ndarray, spectra) -> list[LevelReport]:
    out = []
    for i, (s, alpha2, rank) in enumerate(spectra):
        a, b = problem.offsets[i], problem.offsets[i + 1]
        r = problem.J[a:b] @ dq - problem.dx[a:b]
        out.append(LevelReport(problem.names[i], b - a, math.sqrt(float(r @ r)), s, rank,
                               alpha2, problem.filters[i].threshold))
    return out
