"""``assemble``: tasks → one :class:`hqp.StepProblem` per step.

Three jobs, each its own function: :func:`evaluate_tasks` writes every task's
error and Jacobian into the stacked arrays, :func:`weigh` turns errors into
desired displacements and applies the tasks' weights, and :func:`assemble`
puts them with the level layout, the bounds and the metric into the frozen
problem, validated once (shapes, finiteness, the task named when it
misbehaves).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hqp.errors import NonFiniteError, ShapeError
from hqp.filtering import NO_FILTER, Filter
from hqp.problem import StepProblem, TaskRows
from hqp.robot import Robot
from hqp.stack import Stack
from hqp.task import Task, clamp_norm

_BASE_DESIRED_STEP = Task.desired_step


def evaluate_tasks(robot: Robot, tasks: Sequence[Task], errors: np.ndarray,
                   J: np.ndarray) -> list[tuple[int, np.ndarray | None, np.ndarray | None]]:
    """Write every task's error and Jacobian into consecutive rows.

    The robot's kinematics must be up to date (``robot.update(q)``).

    Args:
        robot: The robot.
        tasks: The tasks, in row order.
        errors: Output (m,): each task's error e.
        J: Output (m, nv): each task's Jacobian.

    Returns:
        ``(task index, lower, upper)`` of every inequality task that has rows
        this step (its bounds on ``J δq − δX``, unscaled). A task whose row
        count is 0 this step (e.g. ``self_collision`` with no pair near) is
        evaluated but contributes nothing.
    """
    bounds = []
    a = 0
    for i, task in enumerate(tasks):
        b = a + task.dim
        lower, upper = task.compute_into(robot, errors[a:b], J[a:b])
        if b > a and (lower is not None or upper is not None):
            bounds.append((i, lower, upper))
        a = b
    return bounds


def weigh(tasks: Sequence[Task], errors: np.ndarray, J: np.ndarray, dx: np.ndarray) -> None:
    """Desired displacements ``δX = desired_step(e)`` and the weights, in place.

    ``δX = −gain e`` with its norm clamped to the task's ``max_step``
    (:attr:`hqp.Task.max_step`, a loose default for every task: a far or
    absurd target asks for a bounded step in the same direction). Each
    task's rows of ``J`` and ``δX`` are then scaled by ``sqrt(weight)``, so
    that tasks sharing a level trade off by weight.

    Args:
        tasks: The tasks, in row order.
        errors: Their errors (m,).
        J: Their Jacobians (m, nv), scaled in place.
        dx: Output (m,): δX, scaled.
    """
    # The usual case, every task −gain·e with one gain and weight 1 and no
    # clamp reached: one array operation for the whole stack.
    gain = tasks[0].gain
    uniform = True
    smallest_clamp = math.inf
    for t in tasks:
        if (t.weight != 1.0 or t.gain != gain
                or type(t).desired_step is not _BASE_DESIRED_STEP):
            uniform = False
            break
        smallest_clamp = min(smallest_clamp, t.max_step)
    if uniform:
        np.multiply(errors, -gain, out=dx)
        # ‖δX_task‖ ≤ ‖δX‖ ≤ √m max|δX|: no clamp can bind below the smallest
        # (max|·| rather than δX·δX, which overflows on absurd targets).
        if float(np.abs(dx).max(initial=0.0)) * math.sqrt(dx.size) <= smallest_clamp:
            return
    a = 0
    for task in tasks:
        b = a + task.dim
        scale = 1.0 if task.weight == 1.0 else math.sqrt(task.weight)
        if type(task).desired_step is _BASE_DESIRED_STEP:
            np.multiply(errors[a:b], -task.gain, out=dx[a:b])
            clamp_norm(dx[a:b], task.max_step)
            if scale != 1.0:
                dx[a:b] *= scale
        else:
            dx[a:b] = scale * np.asarray(task.desired_step(errors[a:b].copy()), dtype=float)
        if scale != 1.0:
            J[a:b] *= scale
        a = b


class StackLayout(NamedTuple):
    """Where every level and task of a stack sits in the stacked arrays.

    Fixed while the tasks' row counts are: :func:`assemble` takes it from
    the caller (a scheme keeps one) instead of rebuilding it each step, and
    rebuilds it when a task's row count changed (a task may have a
    different number of rows at each step, 0 included: ``self_collision``).

    Attributes:
        tasks: Every task, in row order.
        dims: Each task's row count.
        offsets: Level row ranges (k + 1,).
        names: Level labels.
        filters: Level filters (the default filter where a level sets none).
        task_rows: Each task's :class:`~hqp.problem.TaskRows`.
        joint_names: The robot's velocity-coordinate names.
    """

    tasks: tuple[Task, ...]
    dims: tuple[int, ...]
    offsets: tuple[int, ...]
    names: tuple[str, ...]
    filters: tuple[Filter, ...]
    task_rows: tuple[TaskRows, ...]
    joint_names: tuple[str, ...]


def layout_of(robot: Robot, stack: Stack, default_filter: Filter = NO_FILTER) -> StackLayout:
    """The :class:`StackLayout` of ``stack`` as its tasks stand now."""
    tasks = tuple(stack.tasks)
    offsets = [0]
    task_rows = []
    a = 0
    for i, level in enumerate(stack.levels):
        for task in level.tasks:
            task_rows.append(TaskRows(task.label, i, a, a + task.dim))
            a += task.dim
        offsets.append(a)
    return StackLayout(tasks, tuple(t.dim for t in tasks), tuple(offsets),
                       tuple(lv.name for lv in stack.levels),
                       tuple(lv.filter or default_filter for lv in stack.levels),
                       tuple(task_rows), tuple(robot.joint_names))


def assemble(robot: Robot, stack: Stack, *, default_filter: Filter = NO_FILTER,
             metric: np.ndarray | None = None, metric_factor: np.ndarray | None = None,
             lower: np.ndarray | None = None, upper: np.ndarray | None = None,
             z: np.ndarray | None = None, q: np.ndarray | None = None,
             layout: StackLayout | None = None) -> StepProblem:
    """Evaluate, weigh and stack every task of ``stack`` into a :class:`StepProblem`.

    The robot's kinematics must be up to date at the step's ``q``
    (:meth:`hqp.Robot.update`).

    Args:
        robot: The robot.
        stack: The priority levels.
        default_filter: Filter of the levels that set none.
        metric: The joint-space metric W (nv, nv), or None.
        metric_factor: ``S`` with ``S Sᵀ = W⁻¹``, or None.
        lower: Joint step bounds (nv,) [rad], or None.
        upper: Joint step bounds (nv,) [rad], or None.
        z: Null-space vector (nv,), or None.
        q: The configuration the robot was updated at (nq,), kept in the problem.
        layout: The stack's :class:`StackLayout` (:func:`layout_of`); rebuilt
            when None or when a task's row count changed.

    Raises:
        ShapeError: A task returned arrays of the wrong shape.
        NonFiniteError: A task returned NaN or inf (the task is named).
    """
    if layout is None or tuple(t.dim for t in layout.tasks) != layout.dims:
        layout = layout_of(robot, stack, default_filter)
    tasks = layout.tasks
    rows = layout.offsets[-1]
    J = np.empty((rows, robot.nv))
    errors = np.empty(rows)
    dx = np.empty(rows)
    inequalities = evaluate_tasks(robot, tasks, errors, J)
    weigh(tasks, errors, J, dx)
    task_rows = layout.task_rows
    row_lower = row_upper = None
    if inequalities:
        row_lower = np.zeros(rows)
        row_upper = np.zeros(rows)
        for i, lo, hi in inequalities:
            rows_t, task = task_rows[i], tasks[i]
            a, b = rows_t.start, rows_t.stop
            scale = 1.0 if task.weight == 1.0 else math.sqrt(task.weight)
            row_lower[a:b] = scale * _bound(lo, b - a, -np.inf, task, "lower")
            row_upper[a:b] = scale * _bound(hi, b - a, np.inf, task, "upper")
    if not (math.isfinite(float(dx @ dx)) and math.isfinite(float(J.sum()))):
        _name_the_non_finite_task(tasks, task_rows, errors, J, dx)
    return StepProblem(J, dx, errors, layout.offsets, layout.names, layout.filters, task_rows,
                       row_lower, row_upper, lower, upper, metric, metric_factor, z,
                       layout.joint_names, q)


def _bound(value, m: int, default: float, task: Task, which: str) -> np.ndarray:
    if value is None:
        return np.full(m, default)
    arr = np.asarray(value, dtype=float)
    if arr.shape != (m,):
        raise ShapeError(f"{task!r} returned {which} bounds of shape {arr.shape}, "
                         f"expected ({m},)")
    if np.any(np.isnan(arr)):
        raise NonFiniteError(f"{task!r} returned {which} bounds holding NaN; use -inf/+inf "
                             "for no bound")
    return arr


def _name_the_non_finite_task(tasks, task_rows, errors, J, dx) -> None:
    """Raise NonFiniteError naming the first task with non-finite output."""
    for t, task in zip(task_rows, tasks, strict=True):
        a, b = t.start, t.stop
        if not np.all(np.isfinite(errors[a:b])) or not np.all(np.isfinite(J[a:b])):
            raise NonFiniteError(f"{task!r} returned non-finite entries (error "
                                 f"{errors[a:b]}); check its compute()")
        if not np.all(np.isfinite(dx[a:b])):
            raise NonFiniteError(f"{task!r} returned a desired step with non-finite entries "
                                 f"({dx[a:b]}); check its desired_step")
