"""The global scheme (paper eq. 3-5): all tasks in one weighted, filtered inverse.

``δq = J#_{W,F} δX + P z`` with ``J``, ``δX`` every task stacked, one filter
(one threshold) for all singular values and ``P = I − J#_W J`` the unfiltered
null-space projector.
"""

from __future__ import annotations

from hqp.filtering import Filter
from hqp.problem import StepProblem, StepResult
from hqp.schemes.base import Scheme
from hqp.schemes.stack import reject_inequality_tasks, solve_stack


def solve_global(problem: StepProblem, filter: Filter | None = None,
                 executor: str = "native") -> StepResult:
    """Solve every level at once with one filtered, weighted pseudoinverse.

    Args:
        problem: The step (its level structure is ignored: no priorities).
        filter: The single filter; the first level's when None.
        executor: ``"native"`` or ``"reference"``.
    """
    merged = problem.merged(filter)
    result = solve_stack(merged, executor=executor)
    result.scheme = "global"
    return result


class GlobalScheme(Scheme):
    """Global weighted, SVD-filtered pseudoinverse of all tasks (no priorities).

    Args:
        robot: The robot (None: matrices only).
        stack: The tasks; levels are merged into one (their order is ignored).
        W: Joint-space metric (see :class:`~hqp.schemes.stack.StackScheme`).
        filter: The single filter (one threshold for all singular values);
            defaults to the first level's filter.
        null_space: Optional null-space term ``(robot, q) -> z``.
        executor: ``"native"`` (default, the C++ core) or ``"reference"``.

    Raises:
        UnsupportedTaskError: The stack holds an inequality task.
    """

    name = "global"
    linear_in_dx = True

    def __init__(self, robot, stack=None, *, W=None, filter=None, null_space=None,
                 executor: str = "native"):
        super().__init__(robot, stack, W=W, filter=filter, null_space=null_space,
                         executor=executor)
        reject_inequality_tasks(self)
        self.global_filter = filter

    def solve(self, problem: StepProblem, warm: object = None) -> StepResult:
        """The step of ``problem`` (no warm start)."""
        return solve_global(problem, self.global_filter, self.executor)
