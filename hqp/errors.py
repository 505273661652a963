"""Exceptions raised by hqp.

Every exception the library raises on purpose derives from :class:`HqpError`, so
``except hqp.errors.HqpError`` catches all of them and nothing from a back-end leaks
out unwrapped. Messages say what was given, what was expected and how to fix
it. Classes that describe bad input also derive from :class:`ValueError` (or
:class:`LookupError` for unknown names) so generic handlers keep working.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


class HqpError(Exception):
    """Base class of every error raised by hqp."""


class InvalidInputError(HqpError, ValueError):
    """An argument has the wrong type, shape or value."""


class ShapeError(InvalidInputError):
    """An array has the wrong shape."""


class NonFiniteError(InvalidInputError):
    """An array holds NaN or infinite values where finite ones are required."""


class ConfigurationError(InvalidInputError):
    """A joint configuration ``q`` or displacement ``dq`` is malformed."""


class BoundsError(InvalidInputError):
    """Lower and upper bounds are inconsistent (lower > upper somewhere)."""


class TaskDefinitionError(InvalidInputError):
    """A task was given parameters it cannot work with."""


class TargetNotSet(HqpError):
    """A task was evaluated before its target was set."""


class EmptyLevelError(InvalidInputError):
    """A priority level holds no task."""


class UnsupportedTaskError(HqpError):
    """A scheme was handed a task it cannot honour (an inequality in ``stack``)."""


class ModelError(HqpError):
    """A robot model could not be built or loaded."""


class NoDegreesOfFreedomError(ModelError, ValueError):
    """A robot model has no degree of freedom (nv = 0): nothing for a task to move.

    A URDF of fixed joints only, or every joint locked (``locked_joints``).
    """


class CaptureFormatError(HqpError, ValueError):
    """A motion-capture file could not be read.

    Attributes:
        path: The file.
        line: 1-based line number where the problem was found, or None.
    """

    def __init__(self, message: str, path: Any = None, line: int | None = None):
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f", line {line}"
            where += ": "
        super().__init__(where + message)
        self.path = path
        self.line = line


class MarkerMissingError(CaptureFormatError):
    """A marker that a segment needs is absent from a capture."""


def closest_names(name: str, names: Iterable[str], n: int = 5) -> list[str]:
    """Return the names in ``names`` that look most like ``name``.

    Args:
        name: The name that was not found.
        names: The valid names.
        n: Maximum number of suggestions.

    Returns:
        Up to ``n`` valid names, closest first.
    """
    names = list(names)
    close = difflib.get_close_matches(name, names, n=n, cutoff=0.4)
    if not close:
        close = [c for c in names if name.lower() in c.lower()][:n]
    return close


class NameNotFound(HqpError, LookupError):
    """A name (frame, joint, task, scheme, back-end, ...) is unknown.

    Attributes:
        name: The name that was given.
        available: Every valid name.
    """

    kind = "name"

    def __init__(self, name: str, available: Iterable[str], hint: str = ""):
        self.name = name
        self.available = sorted(available)
        close = closest_names(name, self.available)
        msg = f"unknown {self.kind} {name!r}"
        if close:
            msg += f"; closest: {', '.join(close)}"
        if len(self.available) <= 30:
            msg += f"; available: {', '.join(self.available) or '(none)'}"
        else:
            msg += f" ({len(self.available)} {self.kind}s exist)"
        if hint:
            msg += f". {hint}"
        super().__init__(msg)

    def __str__(self) -> str:  # LookupError would quote the message
        return str(self.args[0])


class FrameNotFound(NameNotFound):
    """A frame name is not in the robot model."""

    kind = "frame"


class JointNotFound(NameNotFound):
    """A joint name is not in the robot model."""

    kind = "joint"


class TaskNotFound(NameNotFound):
    """No task plugin is registered under this name."""

    kind = "task"


class SchemeNotFound(NameNotFound):
    """No scheme plugin is registered under this name."""

    kind = "scheme"


class BackendNotFound(NameNotFound):
    """No QP back-end of this name is installed."""

    kind = "QP back-end"


class PluginError(HqpError):
    """An entry-point plugin failed to load or is not of the expected type."""


class TaskContractError(HqpError, AssertionError):
    """A task plugin breaks the task contract (pytest shows it as a test failure).

    Raised by :func:`hqp.testing.check_task`.

    Attributes:
        task: ``repr`` of the task (or of what was given, if no task was built).
        check: The failing check (``"jacobian"``, ``"shapes"``, ...).
        configuration: Index of the random configuration, or None.
    """

    def __init__(self, message: str, task: str, check: str, configuration: int | None = None):
        super().__init__(message)
        self.task = task
        self.check = check
        self.configuration = configuration


class MissingDependencyError(HqpError, ImportError):
    """An optional library that a feature needs is not installed.

    The message names the library and the extra that installs it (for
    instance ``pip install "hqp[bench]"`` for placo).
    """


class ProfileNotFound(NameNotFound):
    """No singular-value filter profile of this name is registered."""

    kind = "filter profile"


class NoSolutionFound(HqpError):
    """A QP back-end failed to solve a level.

    Attributes:
        level: Index of the priority level (1-based; 0 is the joint bounds).
        problem: The QP that failed, as a dict of arrays (H, g, C, l, u, ...).
        status: The solver's own status string (of the last back-end tried).
        backend: Name of the back-end (the last one tried).
        attempts: Every back-end tried on the level, in order, as
            ``(name, status)`` pairs (the fallback chain); empty when none ran.
    """

    def __init__(self, message: str, level: int, problem: dict | None = None,
                 status: str = "", backend: str = "",
                 attempts: tuple[tuple[str, str], ...] = ()):
        super().__init__(message)
        self.level = level
        self.problem = problem or {}
        self.status = status
        self.backend = backend
        self.attempts = tuple(attempts)


class ConcurrentUseError(HqpError, RuntimeError):
    """An object that holds per-step state is already in use in another thread.

    A scheme (its warm start), its robot (pinocchio's kinematic data) and its
    tasks are mutated by every step, so :meth:`hqp.Scheme.step` takes each of
    them for the duration of the step and refuses, rather than blocks, when
    another thread holds one: a shared object would otherwise give wrong
    steps silently. Give each thread its own robot (``robot.copy()``), tasks
    and scheme.

    Attributes:
        obj: ``repr`` of the object that was busy.
    """

    def __init__(self, message: str, obj: str = ""):
        super().__init__(message)
        self.obj = obj


class SlowPathWarning(UserWarning):
    """A choice that makes the step leave its fast path.

    E.g. a filter profile the native core cannot evaluate: the schemes
    using it run the numpy reference executor.
    """
