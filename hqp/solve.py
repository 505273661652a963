"""``solve_levels``: the schemes at matrix level, for users with their own kinematics."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hqp.errors import InvalidInputError, SchemeNotFound, ShapeError
from hqp.filtering import Filter
from hqp.problem import LevelProblem, StepResult, check_levels
from hqp.robot import resolve_metric

MATRIX_SCHEMES = ("global", "stack", "hqp")


def solve_levels(levels: Sequence[LevelProblem], scheme: str = "stack", W=None,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 z: np.ndarray | None = None, *, literal: bool = False,
                 filter: Filter | None = None, backend="proxsuite",
                 joint_names: Sequence[str] | None = None,
                 null_damping: float | None = None, active_set: bool = True) -> StepResult:
    """Solve one step given the levels as matrices.

    Args:
        levels: :class:`hqp.LevelProblem` per priority level, highest first.
        scheme: ``"stack"``, ``"global"`` or ``"hqp"``.
        W: Joint-space metric: None, joint weights (nv,) or a matrix (nv, nv).
        lower: Lower step bounds on δq (nv,) (``hqp`` only).
        upper: Upper step bounds on δq (nv,) (``hqp`` only).
        z: Null-space vector (nv,) (``global`` and ``stack`` only).
        literal: ``stack`` only: the paper's printed algorithm.
        filter: ``global`` only: the single filter (first level's if None).
        backend: ``hqp`` only: QP back-end name.
        joint_names: ``hqp`` only: names for the active-bound report.
        null_damping: ``hqp`` only: free-motion damping μ (None: the
            default; 0: the exact lexicographic optimum).
        active_set: ``hqp`` only: try each QP from the previous active set
            (KKT-verified) before the back-end; False: the back-end solves all.

    Raises:
        SchemeNotFound: Unknown scheme.
        InvalidInputError: An option the scheme does not take.
    """
    levels = list(levels)
    n = check_levels(levels)
    Wm = resolve_metric(W, n)
    if z is not None:
        z = np.asarray(z, dtype=float)
        if z.shape != (n,):
            raise ShapeError(f"z has shape {z.shape}, expected ({n},)")
    if scheme == "hqp":
        if z is not None:
            raise InvalidInputError("scheme 'hqp' takes no z; add a posture level instead")
        from hqp.schemes.hqp import solve_hqp

        return solve_hqp(levels, W=Wm, lower=lower, upper=upper, backend=backend,
                         joint_names=joint_names, null_damping=null_damping,
                         active_set=active_set)
    if lower is not None or upper is not None:
        raise InvalidInputError(f"scheme {scheme!r} cannot honour step bounds; use "
                                "scheme='hqp' for bounds")
    if scheme == "stack":
        from hqp.schemes.stack import solve_stack

        return solve_stack(levels, W=Wm, z=z, literal=literal)
    if scheme == "global":
        from hqp.schemes.global_ import solve_global

        return solve_global(levels, W=Wm, z=z, filter=filter)
    raise SchemeNotFound(str(scheme), MATRIX_SCHEMES)
