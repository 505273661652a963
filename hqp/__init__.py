"""hqp: task-priority inverse kinematics for redundant robots and virtual humans.

Schemes (see :func:`make_scheme`): ``"global"`` (one weighted, SVD-filtered
pseudoinverse of all tasks), ``"stack"`` (strict priorities by null-space
projection, a filter per level), ``"hqp"`` (a lexicographic cascade of QPs
with joint limits as hard constraints and inequality tasks) and ``"placo"``
(the same stack handed to placo, an outside comparator).
"""

from hqp.assemble import assemble
from hqp.diagnostics import LevelDiagnosis, StepDiagnosis, diagnose
from hqp.errors import (
    BackendNotFound,
    BoundsError,
    CaptureFormatError,
    ConcurrentUseError,
    ConfigurationError,
    EmptyLevelError,
    FrameNotFound,
    HqpError,
    InvalidInputError,
    JointNotFound,
    MarkerMissingError,
    MissingDependencyError,
    ModelError,
    NoDegreesOfFreedomError,
    NonFiniteError,
    NoSolutionFound,
    PluginError,
    ProfileNotFound,
    SchemeNotFound,
    ShapeError,
    TargetNotSet,
    TaskContractError,
    TaskDefinitionError,
    TaskNotFound,
    UnsupportedTaskError,
)
from hqp.executors.compiled import compile  # noqa: A004
from hqp.filtering import (
    Filter,
    ProfileSpec,
    available_profiles,
    filtered_pinv,
    register_profile,
)
from hqp.limits import JointLimitAvoidance, PostureAttraction, StepBounds
from hqp.problem import LevelProblem, LevelReport, StepProblem, StepResult, TaskRows
from hqp.registry import (
    Registry,
    available_backends,
    available_schemes,
    available_tasks,
    make_backend,
    make_scheme,
    make_task,
    register_backend,
    register_scheme,
    register_task,
    scheme_class,
    task_class,
)
from hqp.robot import Robot
from hqp.schemes.base import Scheme
from hqp.solve import solve_levels
from hqp.stack import Level, Stack
from hqp.task import Task, TaskTerm, as_rotation, as_vector
from hqp.timing import StepTimer

__version__ = "0.1.0"


__all__ = [
    "BackendNotFound", "BoundsError", "CaptureFormatError", "ConcurrentUseError",
    "ConfigurationError",
    "EmptyLevelError", "Filter", "FrameNotFound", "HqpError", "InvalidInputError",
    "JointLimitAvoidance", "JointNotFound", "Level", "LevelProblem", "LevelReport",
    "MarkerMissingError", "ModelError", "NoDegreesOfFreedomError", "NoSolutionFound",
    "NonFiniteError", "PluginError",
    "PostureAttraction", "Robot", "Scheme", "SchemeNotFound", "ShapeError", "Stack",
    "StepBounds", "StepProblem", "StepTimer", "TaskRows", "assemble", "compile",
    "StepResult", "TargetNotSet", "Task", "TaskDefinitionError", "TaskNotFound", "TaskTerm",
    "UnsupportedTaskError", "__version__", "as_rotation", "as_vector", "available_profiles",
    "available_schemes", "available_tasks", "filtered_pinv", "make_scheme",
    "make_task",
    "register_profile", "scheme_class", "solve_levels", "task_class",
    "MissingDependencyError", "ProfileNotFound", "ProfileSpec", "Registry", "available_backends",
    "make_backend", "register_backend", "register_scheme", "register_task", "TaskContractError",
    "LevelDiagnosis", "StepDiagnosis", "diagnose",
]
