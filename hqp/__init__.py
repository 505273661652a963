"""hqp: task-priority inverse kinematics for redundant robots.

Schemes (see :func:`make_scheme`): ``"global"`` (one weighted, SVD-filtered
pseudoinverse of all tasks), ``"stack"`` (strict priorities by null-space
projection, a filter per level), ``"hqp"`` (a lexicographic cascade of QPs
with joint limits as hard constraints and inequality tasks) and ``"placo"``
(the same stack handed to placo, an outside comparator).

The names below are loaded on first use, so ``import hqp`` costs a few
milliseconds and loads neither pinocchio nor the native core.
Exceptions are in :mod:`hqp.errors`, plugin registration in
:mod:`hqp.plugins`; the virtual-human study is the subpackage
:mod:`hqp.human`, which ``import hqp`` does not load.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_LAZY: dict[str, str] = {
    # the robot and the task contract
    "Robot": "hqp.robot",
    "Task": "hqp.task",
    "TaskTerm": "hqp.task",
    "as_vector": "hqp.task",
    "as_rotation": "hqp.task",
    # priorities and filters
    "Stack": "hqp.stack",
    "Level": "hqp.stack",
    "Filter": "hqp.filtering",
    "filtered_pinv": "hqp.filtering",
    "StepBounds": "hqp.limits",
    "JointLimitAvoidance": "hqp.limits",
    "PostureAttraction": "hqp.limits",
    # building and stepping
    "make_task": "hqp.plugins",
    "make_scheme": "hqp.plugins",
    "make_backend": "hqp.plugins",
    "Scheme": "hqp.schemes.base",
    "assemble": "hqp.assemble",
    "solve_levels": "hqp.solve",
    "StepProblem": "hqp.problem",
    "LevelProblem": "hqp.problem",
    "StepResult": "hqp.problem",
    "LevelReport": "hqp.problem",
    "diagnose": "hqp.diagnostics",
    "StepTimer": "hqp.timing",
    "step_batch": "hqp.batch",
}
"""Public name -> the module defining it (imported on first access)."""

_SUBMODULES = ("errors", "plugins", "human", "testing", "qp", "executors", "filtering",
               "limits", "robot", "task", "stack", "schemes", "problem", "diagnostics",
               "collision", "concurrency", "assemble", "solve", "timing", "linalg", "batch")

__all__ = [  # the names of _LAZY, spelled out for linters and readers
    "Filter", "JointLimitAvoidance", "Level", "LevelProblem", "LevelReport",
    "PostureAttraction", "Robot", "Scheme", "Stack", "StepBounds", "StepProblem", "StepResult",
    "StepTimer", "Task", "TaskTerm", "__version__", "as_rotation", "as_vector", "assemble",
    "diagnose", "errors", "filtered_pinv", "make_backend", "make_scheme", "make_task",
    "plugins", "solve_levels", "step_batch",
]

if TYPE_CHECKING:
    from hqp import errors, plugins
    from hqp.assemble import assemble
    from hqp.batch import step_batch
    from hqp.diagnostics import diagnose
    from hqp.filtering import Filter, filtered_pinv
    from hqp.limits import JointLimitAvoidance, PostureAttraction, StepBounds
    from hqp.plugins import make_backend, make_scheme, make_task
    from hqp.problem import LevelProblem, LevelReport, StepProblem, StepResult
    from hqp.robot import Robot
    from hqp.schemes.base import Scheme
    from hqp.solve import solve_levels
    from hqp.stack import Level, Stack
    from hqp.task import Task, TaskTerm, as_rotation, as_vector
    from hqp.timing import StepTimer


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(module), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"hqp.{name}")
    errors = importlib.import_module("hqp.errors")
    error = getattr(errors, name, None)
    if isinstance(error, type) and issubclass(error, (errors.HqpError, Warning)):
        # Deprecated spelling kept for code written against the older namespace.
        warnings.warn(f"hqp.{name} is deprecated: use hqp.errors.{name}", DeprecationWarning,
                      stacklevel=2)
        return error
    raise AttributeError(f"module 'hqp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY, *_SUBMODULES})
