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
``δX_i − J_i δq_{i−1}``; taken literally, level 3 disturbs level 1. That
variant is kept behind ``literal=True`` (reference executor only) to
reproduce the printed algorithm (``docs/mathematics.md`` §2).
"""

from __future__ import annotations

from hqp.errors import UnsupportedTaskError
from hqp.executors import check_executor
from hqp.executors.native import solve_stack as _native
from hqp.problem import StepProblem, StepResult
from hqp.schemes.base import Scheme


def solve_stack(problem: StepProblem, literal: bool = False,
                executor: str = "native") -> StepResult:
    """Solve a step by the corrected (or literal) algorithm 6.

    Args:
        problem: The step; equality rows only.
        literal: The paper's printed algorithm (reference executor).
        executor: ``"native"`` or ``"reference"``. A filter profile without a
            compiled form, or ``literal``, runs on the reference executor;
            ``result.executor`` says so.

    Raises:
        UnsupportedTaskError: A level has inequality rows (use scheme="hqp").
        InvalidInputError: ``executor`` names no executor.
    """
    check_executor(executor)
    _require_equalities(problem)
    if executor == "native" and not literal:
        result = _native(problem)
        if result is not None:
            return result
        result = _reference(problem)
        result.executor = "reference (a filter profile has no compiled form)"
        return result
    result = _reference(problem, literal)
    if executor != "reference":
        result.executor = "reference (literal=True has no compiled form)"
    return result


def _reference(problem: StepProblem, literal: bool = False) -> StepResult:
    """The reference executor's step, imported at its first use (it loads scipy, ~0.3 s)."""
    from hqp.executors.reference.stack import solve_stack

    return solve_stack(problem, literal)


def _require_equalities(problem: StepProblem) -> None:
    """Refuse a problem with inequality rows, before any executor sees it."""
    if problem.equality:
        return
    for i in range(problem.k):
        if not problem.level_equality(i):
            raise UnsupportedTaskError(
                f"level {problem.names[i]!r} has inequality rows; the analytic schemes only "
                "handle equalities: use the 'hqp' scheme for inequality tasks")


def reject_inequality_tasks(scheme: Scheme) -> None:
    """Refuse a stack holding an inequality task, when the analytic scheme is built.

    The analytic schemes also refuse inequality rows in a problem; checking
    the tasks at build time catches an inequality task that has no rows at
    the first steps (``self_collision`` while no pair is near).

    Raises:
        UnsupportedTaskError: A task's ``is_inequality`` is True.
    """
    if scheme.stack is None:
        return
    for i, level in enumerate(scheme.stack.levels, start=1):
        for task in level.tasks:
            if task.is_inequality:
                raise UnsupportedTaskError(
                    f"task {task.label!r} at level {i} is an inequality ({task!r}); the "
                    f"analytic scheme {scheme.name!r} only handles equalities: use the 'hqp' "
                    "scheme for inequality tasks (half_space, distance, self_collision)")


class StackScheme(Scheme):
    """Analytic stack of tasks with per-level SVD filtering (paper algorithm 6).

    Args:
        robot: The robot (None: matrices only).
        stack: The priority levels.
        W: Joint-space metric: None/"identity", "inertia" (M(q)), joint
            weights (nv,) or a matrix (nv, nv).
        filter: Default filter for levels that set none.
        null_space: Optional null-space term (see :mod:`hqp.limits`), a
            callable ``(robot, q) -> z`` whose projection ``P_k z`` is added.
        literal: Reproduce the paper's printed algorithm (see module doc).
        executor: ``"native"`` (default, the C++ core) or ``"reference"``.

    Raises:
        UnsupportedTaskError: The stack holds an inequality task.
    """

    name = "stack"
    linear_in_dx = True

    def __init__(self, robot, stack=None, *, W=None, filter=None, null_space=None,
                 literal: bool = False, executor: str = "native"):
        super().__init__(robot, stack, W=W, filter=filter, null_space=null_space,
                         executor=executor)
        reject_inequality_tasks(self)
        self.literal = bool(literal)

    def solve(self, problem: StepProblem, warm: object = None) -> StepResult:
        """The step of ``problem`` (no warm start: the stack has none)."""
        return solve_stack(problem, self.literal, self.executor)
