"""The global scheme (paper eq. 3-5): all tasks in one weighted, filtered inverse.

``δq = J#_{W,F} δX + P z`` with ``J``, ``δX`` every task stacked, one filter
(one threshold) for all singular values and ``P = I − J#_W J`` the unfiltered
null-space projector.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hqp.filtering import Filter
from hqp.kernel import stacked_arrays
from hqp.problem import LevelProblem, StackedLevels, StepResult, check_levels
from hqp.schemes.base import Scheme
from hqp.schemes.stack import solve_stack


def merge_levels(levels: Sequence[LevelProblem], filter: Filter | None = None) -> LevelProblem:
    """Stack every level's rows into one level.

    Args:
        levels: The levels to merge (equality rows).
        filter: The filter of the merged level; the first level's when None.
    """
    if not isinstance(levels, StackedLevels):
        levels = list(levels)
    check_levels(levels)
    if len(levels) == 1 and filter is None:
        return levels[0]
    if isinstance(levels, StackedLevels) and all(lv.lower is None for lv in levels):
        J, dx = stacked_arrays(levels, sum(lv.J.shape[0] for lv in levels))
        return LevelProblem.trusted(J, dx, levels[0].filter if filter is None else filter,
                                    name="+".join(lv.name for lv in levels if lv.name))
    return LevelProblem(
        J=np.vstack([lv.J for lv in levels]),
        dx=np.concatenate([lv.dx for lv in levels]),
        filter=levels[0].filter if filter is None else filter,
        name="+".join(lv.name for lv in levels if lv.name),
    )


def solve_global(levels: Sequence[LevelProblem], W: np.ndarray | None = None,
                 z: np.ndarray | None = None, filter: Filter | None = None) -> StepResult:
    """Solve every level at once with one filtered, weighted pseudoinverse.

    Args:
        levels: Task rows (the level structure is ignored: no priorities).
        W: Joint-space metric (nv, nv) or None for the identity.
        z: Optional null-space vector (nv,); ``P z`` is added.
        filter: The single filter; the first level's when None.
    """
    result = solve_stack([merge_levels(levels, filter)], W=W, z=z)
    result.scheme = "global"
    return result


class GlobalScheme(Scheme):
    """Global weighted, SVD-filtered pseudoinverse of all tasks (no priorities).

    Args:
        robot: The robot.
        stack: The tasks; levels are merged into one (their order is ignored).
        W: Joint-space metric (see :class:`~hqp.schemes.stack.StackScheme`).
        filter: The single filter (one threshold for all singular values);
            defaults to the first level's filter.
        null_space: Optional null-space term ``(robot, q) -> z``.
    """

    name = "global"

    def __init__(self, robot, stack, *, W=None, filter=None, null_space=None):
        super().__init__(robot, stack, W=W, filter=filter, null_space=null_space)
        self._global_filter = filter

    def _solve(self, q, problems, W, z):
        return solve_global(problems, W=W, z=z, filter=self._global_filter)
