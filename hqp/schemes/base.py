"""Scheme base class: tasks + robot → one step δq with per-level reports."""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from hqp import kernel
from hqp.errors import HqpError, InvalidInputError, NonFiniteError, ShapeError
from hqp.filtering import NO_FILTER, Filter
from hqp.problem import LevelProblem, StackedLevels, StepResult
from hqp.robot import MetricSpec, Robot, resolve_metric
from hqp.stack import Stack
from hqp.task import Task
from hqp.timing import StepTimer

_BASE_DESIRED_STEP = Task.desired_step

NullSpaceTerm = Callable[[Robot, np.ndarray], np.ndarray]
"""``z = term(robot, q)`` (nv,): a joint-space vector projected into the null
space of every task (see :mod:`hqp.limits`)."""


class Scheme(abc.ABC):
    """Turns a :class:`~hqp.Stack` into a joint displacement at each step.

    Subclasses implement :meth:`_solve` on the matrix-level problems.

    Args:
        robot: The robot.
        stack: The priority levels (a :class:`Stack`, or anything
            ``Stack(...)`` accepts).
        W: Joint-space metric: None/"identity", "inertia" (M(q) each step),
            joint weights (nv,) or a symmetric positive-definite (nv, nv).
        filter: Default filter for levels that set none.
        null_space: Optional null-space term ``(robot, q) -> z``.
    """

    name: ClassVar[str] = ""

    def __init__(self, robot: Robot, stack, *, W: MetricSpec = None,
                 filter: Filter | None = None, null_space: NullSpaceTerm | None = None):
        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be an hqp.Robot, got {type(robot).__name__}; "
                                    "use hqp.Robot.from_urdf(path) or hqp.manikin()")
        self.robot = robot
        self.stack = stack if isinstance(stack, Stack) else Stack(stack)
        if filter is not None and not isinstance(filter, Filter):
            raise InvalidInputError(f"filter must be an hqp.Filter, got {type(filter).__name__}")
        self.default_filter = filter or NO_FILTER
        # Validate the metric once now, so a bad W fails at construction.
        self._metric_spec = W
        if not (isinstance(W, str) and W == "inertia"):
            self._W_fixed = resolve_metric(W, robot.nv)
        if null_space is not None and not callable(null_space):
            raise InvalidInputError("null_space must be a callable (robot, q) -> z")
        self.null_space = null_space
        self.timer: StepTimer | None = None
        """Set to a :class:`hqp.StepTimer` to time each step's phases."""
        self._plan: tuple | None = None  # (dims, filters, kernel.level_spec(...))
        for task in self.stack.tasks:
            task.bind(robot)
        kernel.warm_up()

    def _null_space_term(self, q: np.ndarray) -> np.ndarray | None:
        if self.null_space is None:
            return None
        z = np.asarray(self.null_space(self.robot, q), dtype=float)
        if z.shape != (self.robot.nv,):
            raise ShapeError(f"null_space term returned shape {z.shape}, "
                             f"expected ({self.robot.nv},)")
        return z

    def metric(self, q: np.ndarray) -> np.ndarray | None:
        """The metric W at ``q`` (None for the identity)."""
        if isinstance(self._metric_spec, str) and self._metric_spec == "inertia":
            return self.robot.mass_matrix(q)
        return self._W_fixed

    def build_levels(self) -> StackedLevels:
        """Evaluate every task at the robot's last update and build the levels.

        The levels' J and δX are consecutive row blocks of one stacked array
        (``levels.J``, ``levels.dx``), new at each call.

        Raises:
            ShapeError: A task returned arrays of the wrong shape.
            NonFiniteError: A task returned NaN or inf (the task is named).
        """
        robot = self.robot
        nv = robot.nv
        stack_levels = self.stack.levels
        rows = 0
        for level in stack_levels:
            for task in level.tasks:
                rows += task.dim
        J_all = np.empty((rows, nv))
        dx_all = np.empty(rows)
        default_filter = self.default_filter
        problems, filters, dims = [], [], []
        # δX = −gain e per task, its rows scaled like J's: written as e first,
        # then multiplied once for the whole stack when every task has the
        # same factor (the usual case: one small-array call instead of one
        # per task).
        factors, custom = [], False
        equality = True
        a = 0
        for level in stack_levels:
            start = a
            los = his = None
            for task in level.tasks:
                b = a + task.dim
                # e into δX's rows, J into J's: scaled in place below.
                lower, upper = task.compute_into(robot, dx_all[a:b], J_all[a:b])
                weight = task.weight
                scale = 1.0 if weight == 1.0 else math.sqrt(weight)
                if scale != 1.0:
                    J_all[a:b] *= scale
                if task.max_step is None and type(task).desired_step is _BASE_DESIRED_STEP:
                    factors.append(-task.gain * scale)
                else:
                    dx_all[a:b] = scale * task.desired_step(dx_all[a:b].copy())
                    factors.append(None)
                    custom = True
                if lower is not None or upper is not None:
                    if los is None:  # the level's equality rows so far: [0, 0]
                        los, his = [np.zeros(a - start)], [np.zeros(a - start)]
                    m = b - a
                    los.append(scale * (np.full(m, -np.inf) if lower is None
                                        else np.asarray(lower, float)))
                    his.append(scale * (np.full(m, np.inf) if upper is None
                                        else np.asarray(upper, float)))
                elif los is not None:
                    los.append(np.zeros(b - a))
                    his.append(np.zeros(b - a))
                a = b
            filt = level.filter or default_filter
            filters.append(filt)
            dims.append(a - start)
            if los is None:
                problems.append(LevelProblem.trusted(J_all[start:a], dx_all[start:a], filt,
                                                     name=level.name))
            else:
                equality = False
                problems.append(LevelProblem(J_all[start:a], dx_all[start:a], filt,
                                             np.concatenate(los), np.concatenate(his),
                                             level.name))
        first = factors[0]
        if not custom and factors.count(first) == len(factors):
            dx_all *= first
        else:
            a = 0
            for task, factor in zip(self.stack.tasks, factors, strict=True):
                b = a + task.dim
                if factor is not None:
                    dx_all[a:b] *= factor
                a = b
        # The compiled cascade's level description, rebuilt only when a
        # level's filter or size changes.
        plan = self._plan
        if plan is None or plan[0] != dims or plan[1] != filters:
            plan = self._plan = (dims, filters, kernel.level_spec(filters, dims, nv))
        problems = StackedLevels(J_all, dx_all, problems, plan[2], equality)
        # One finiteness test for the whole stack.
        if not kernel.all_finite(J_all, dx_all):
            for task in self.stack.tasks:
                task.evaluate(robot)  # raises NonFiniteError naming the task
                if not np.all(np.isfinite(task.desired_step(task.compute(robot).error))):
                    raise NonFiniteError(f"{task!r} returned a desired step with non-finite "
                                         "entries; check its desired_step")
            raise NonFiniteError("the stacked levels hold non-finite entries; please report "
                                 "this with the configuration")
        return problems

    def step(self, q: np.ndarray) -> StepResult:
        """Compute one step δq at configuration ``q``.

        Nothing is modified: not ``q``, not the tasks, not the stack (the
        robot's kinematic cache is refreshed for ``q``).

        Args:
            q: Configuration (nq,).

        Returns:
            The step result; ``result.dq`` is finite.

        Raises:
            ConfigurationError, NonFiniteError: ``q`` is malformed.
            HqpError: A task or the solver failed (see the subclass).
        """
        q = self.robot.check_configuration(q)
        timer = self.timer
        if timer is None:
            self.robot._update_checked(q)
            problems = self.build_levels()
            z = self._null_space_term(q)
            result = self._solve(q, problems, self.metric(q), z)
        else:
            t0 = time.perf_counter_ns()
            self.robot._update_checked(q)
            t1 = time.perf_counter_ns()
            problems = self.build_levels()
            t2 = time.perf_counter_ns()
            z = self._null_space_term(q)
            t3 = time.perf_counter_ns()
            result = self._solve(q, problems, self.metric(q), z)
            t4 = time.perf_counter_ns()
            qp_ns = int(sum(lv.solve_time for lv in result.levels) * 1e9)
            timer.add("kinematics", t1 - t0)
            timer.add("assemble", t2 - t1)
            timer.add("limits", t3 - t2)
            timer.add("solve", t4 - t3 - qp_ns)
            timer.add("qp", qp_ns)
            timer.steps += 1
        dq = result.dq
        if not math.isfinite(dq @ dq) and not np.all(np.isfinite(dq)):
            # A scheme never returns NaN: this is a bug, say so loudly.
            raise NonFiniteError(f"scheme {self.name!r} produced a non-finite dq; "
                                 "please report this with the configuration")
        result.scheme = self.name
        return result

    @abc.abstractmethod
    def _solve(self, q: np.ndarray, problems: list[LevelProblem], W: np.ndarray | None,
               z: np.ndarray | None) -> StepResult:
        """Solve the matrix-level problem for one step."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({len(self.stack)} levels, robot nv={self.robot.nv})"


__all__ = ["Scheme", "NullSpaceTerm", "HqpError"]
