"""The analytic stack of tasks (paper algorithm 6, corrected).

Strict priorities by null-space projection, each level with its own SVD
filter::

    P_0 = I, δq = 0, J_A = []
    for level i = 1..k:
        Ĵ_i   = J_i P_{i-1}
        δq   += P_{i-1} Ĵ_i#_{W,F_i} (δX_i − J_i δq)   # residual of the ACCUMULATED δq
        J_A   = [J_A; J_i]
        P_i   = I − J_A#_W J_A                          # projector of the whole stack so far
    δq += P_k z

The paper prints ``P_i = I − J_i#_W J_i`` (task i only) and the residual
``δX_i − J_i δq_{i−1}`` (the previous level's increment only). Taken
literally, level 3 disturbs level 1 (``P_2`` does not annihilate ``J_1``).
That variant is kept behind ``literal=True`` to reproduce the printed
algorithm.

Implementation: in the W metric, with ``W = L Lᵀ`` and ``S = L⁻ᵀ``, the
change of variables ``δq = S y`` makes every projector orthogonal. The
cascade keeps an orthonormal basis ``Z`` of the remaining freedom (``P = Z
Zᵀ`` in y), so level i inverts the small matrix ``J_i S Z`` (the same
singular values as ``Ĵ_i W^(-1/2)``) and the basis shrinks with each level's
rank. The projectors use unfiltered inverses (rank tolerance only), as the
paper does: a filtered inverse would not give a projector.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hqp import kernel
from hqp.errors import UnsupportedTaskError
from hqp.filtering import metric_root_inverse
from hqp.linalg import numerical_rank, svd
from hqp.problem import LevelProblem, LevelReport, StackedLevels, StepResult, check_levels
from hqp.schemes.base import Scheme


def solve_stack(levels: Sequence[LevelProblem], W: np.ndarray | None = None,
                z: np.ndarray | None = None, literal: bool = False) -> StepResult:
    """Solve a stack of equality levels by the corrected (or literal) algorithm 6.

    Args:
        levels: Priority levels, highest first; equality rows only.
        W: Joint-space metric (nv, nv) or None for the identity.
        z: Optional joint-space vector (nv,) projected into the null space of
            the whole stack and added (``δq += P_k z``).
        literal: Use the paper's printed algorithm (single-task projectors,
            previous-increment residual). For reproduction only: it breaks
            strict priority from the third level on.

    Returns:
        The step result with one report per level.

    Raises:
        UnsupportedTaskError: A level has inequality rows (use scheme="hqp").
    """
    if not isinstance(levels, StackedLevels):
        levels = list(levels)
    n = check_levels(levels)
    for lv in levels:
        if not lv.is_equality:
            raise UnsupportedTaskError(
                f"level {lv.name!r} has inequality rows; the analytic stack only handles "
                "equalities: use the 'hqp' scheme for inequality tasks"
            )
    return _solve_checked(levels, n, metric_root_inverse(W, n), z, literal)


def _solve_checked(levels, n, S, z, literal) -> StepResult:
    """:func:`solve_stack` on validated equality levels."""
    if not literal:
        compiled = _solve_compiled(levels, S, z)
        if compiled is not None:
            return compiled
    run = _literal_cascade if literal else _cascade
    y, sv = run(levels, S, n)
    dq = y if S is None else S @ y
    if z is not None:
        dq = dq + _project_z(levels, S, z, n, literal)
    return StepResult(dq=dq, levels=_reports(levels, dq, sv), scheme="stack")


def _solve_compiled(levels, S, z) -> StepResult | None:
    """The corrected cascade in :mod:`hqp.kernel`; None if a filter is custom."""
    Sinv = None if (S is None or z is None) else np.linalg.inv(S)
    run = kernel.run_cascade(levels, S, Sinv, None if z is None else np.asarray(z, float))
    if run is None:
        return None
    reports = []
    residual, rank = run.residual, run.rank
    for i, (lv, (sv, damping)) in enumerate(zip(levels, run.spectra(), strict=True)):
        # LevelReport's fields in order (positional: cheaper)
        reports.append(LevelReport(lv.name, lv.J.shape[0], residual[i], sv, rank[i], damping,
                                   lv.filter.threshold))
    return StepResult(dq=run.dq, levels=reports, scheme="stack")


def _cascade(levels, S, n):
    """The corrected cascade in numpy.

    The reference of :mod:`hqp.kernel`, and the path of custom filter profiles.
    """
    y = np.zeros(n)
    Z = None  # None stands for the identity (first level): saves two n×n products
    spectra = []
    for lv in levels:
        Jt = lv.J if S is None else lv.J @ S
        A = Jt if Z is None else Jt @ Z
        U, s, Vt = svd(A)
        gains, alpha2 = lv.filter.gains(s)
        p = s.size
        residual = lv.dx - Jt @ y
        u = (gains * (residual @ U[:, :p])) @ Vt[:p]
        y += u if Z is None else Z @ u
        rank = numerical_rank(s)
        kernel = Vt[rank:].T
        Z = kernel if Z is None else Z @ kernel
        spectra.append((s, alpha2, rank, lv.filter.threshold))
    return y, spectra


def _literal_cascade(levels, S, n):
    y = np.zeros(n)
    step = np.zeros(n)  # δq_{i-1}: the previous level's increment only
    P = np.eye(n)
    spectra = []
    for lv in levels:
        Jt = lv.J if S is None else lv.J @ S
        A = Jt @ P
        U, s, Vt = svd(A)
        gains, alpha2 = lv.filter.gains(s)
        p = s.size
        step = P @ (Vt[:p].T @ (gains * (U[:, :p].T @ (lv.dx - Jt @ step))))
        y += step
        # The printed projector: task i alone, unfiltered.
        _, s_i, Vt_i = svd(Jt)
        r_i = numerical_rank(s_i)
        P = np.eye(n) - Vt_i[:r_i].T @ Vt_i[:r_i]
        spectra.append((s, alpha2, numerical_rank(s), lv.filter.threshold))
    return y, spectra


def _project_z(levels, S, z, n, literal):
    """``P_k z`` with P_k the (W-orthogonal) projector of the whole stack."""
    z = np.asarray(z, dtype=float)
    JA = np.vstack([lv.J for lv in levels]) if not literal else levels[-1].J
    Jt = JA if S is None else JA @ S
    _, s, Vt = svd(Jt)
    r = numerical_rank(s)
    Vr = Vt[:r].T
    if S is None:
        return z - Vr @ (Vr.T @ z)
    # P = S (I − V Vᵀ) S⁻¹ and S⁻¹ = Lᵀ = inv(S).
    y = np.linalg.solve(S, z)
    return S @ (y - Vr @ (Vr.T @ y))


def _reports(levels, dq, spectra) -> list[LevelReport]:
    out = []
    for lv, (s, alpha2, rank, eps) in zip(levels, spectra, strict=True):
        r = lv.J @ dq - lv.dx
        out.append(LevelReport(
            name=lv.name, dim=lv.dim, residual=math.sqrt(float(r @ r)),
            singular_values=s, rank=rank, damping=alpha2, threshold=eps,
        ))
    return out


class StackScheme(Scheme):
    """Analytic stack of tasks with per-level SVD filtering (paper algorithm 6).

    Args:
        robot: The robot.
        stack: The priority levels.
        W: Joint-space metric: None/"identity", "inertia" (M(q)), joint
            weights (nv,) or a matrix (nv, nv).
        filter: Default filter for levels that set none.
        null_space: Optional null-space term (see :mod:`hqp.limits`), a
            callable ``(robot, q) -> z`` whose projection ``P_k z`` is added.
        literal: Reproduce the paper's printed algorithm (see module doc).
    """

    name = "stack"

    def __init__(self, robot, stack, *, W=None, filter=None, null_space=None,
                 literal: bool = False):
        super().__init__(robot, stack, W=W, filter=filter, null_space=null_space)
        self.literal = bool(literal)

    def _solve(self, q, problems, W, z):
        if isinstance(problems, StackedLevels) and problems.equality:
            # build_levels' equality levels: checked already.
            n = self.robot.nv
            return _solve_checked(problems, n, metric_root_inverse(W, n), z, self.literal)
        return solve_stack(problems, W=W, z=z, literal=self.literal)
