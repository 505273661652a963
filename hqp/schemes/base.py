"""Scheme base class: tasks + robot → one step δq with per-level reports."""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from hqp.errors import HqpError, InvalidInputError, NonFiniteError, ShapeError
from hqp.filtering import NO_FILTER, Filter
from hqp.problem import LevelProblem, StepResult
from hqp.robot import MetricSpec, Robot, resolve_metric
from hqp.stack import Stack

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
        for task in self.stack.tasks:
            task.bind(robot)

    def metric(self, q: np.ndarray) -> np.ndarray | None:
        """The metric W at ``q`` (None for the identity)."""
        if isinstance(self._metric_spec, str) and self._metric_spec == "inertia":
            return self.robot.mass_matrix(q)
        return self._W_fixed

    def build_levels(self) -> list[LevelProblem]:
        """Evaluate every task at the robot's last update and build the levels.

        Raises:
            ShapeError: A task returned arrays of the wrong shape.
            NonFiniteError: A task returned NaN or inf (the task is named).
        """
        problems = []
        nv = self.robot.nv
        for level in self.stack.levels:
            Js, dxs, los, his = [], [], [], []
            inequality = False
            for task in level.tasks:
                term = task.compute(self.robot)
                e, J = term.error, term.jacobian
                m = task.dim
                if e.shape != (m,) or J.shape != (m, nv):
                    task.evaluate(self.robot)  # raises with the details
                dx = task.desired_step(e)
                if task.weight != 1.0:
                    scale = np.sqrt(task.weight)
                    J, dx = scale * J, scale * dx
                Js.append(J)
                dxs.append(dx)
                if term.lower is not None or term.upper is not None:
                    inequality = True
                    scale = np.sqrt(task.weight)
                    los.append(scale * (np.full(m, -np.inf) if term.lower is None
                                        else np.asarray(term.lower, float)))
                    his.append(scale * (np.full(m, np.inf) if term.upper is None
                                        else np.asarray(term.upper, float)))
                else:
                    los.append(np.zeros(m))
                    his.append(np.zeros(m))
            single = len(Js) == 1
            J = Js[0] if single else np.vstack(Js)
            dx = dxs[0] if single else np.concatenate(dxs)
            # One finiteness test per level: a NaN or inf anywhere makes the sum
            # non-finite (finite entries would need ~1e308 to overflow).
            if not np.isfinite(J.sum() + dx.sum()):
                for task in level.tasks:
                    task.evaluate(self.robot)  # raises NonFiniteError naming the task
            if inequality:
                lower = los[0] if single else np.concatenate(los)
                upper = his[0] if single else np.concatenate(his)
                problems.append(LevelProblem(J, dx, level.filter or self.default_filter,
                                             lower, upper, level.name))
            else:
                problems.append(LevelProblem.trusted(J, dx, level.filter or self.default_filter,
                                                     name=level.name))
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
        self.robot._update_checked(q)
        problems = self.build_levels()
        z = None
        if self.null_space is not None:
            z = np.asarray(self.null_space(self.robot, q), dtype=float)
            if z.shape != (self.robot.nv,):
                raise ShapeError(f"null_space term returned shape {z.shape}, "
                                 f"expected ({self.robot.nv},)")
        result = self._solve(q, problems, self.metric(q), z)
        if not np.all(np.isfinite(result.dq)):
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
