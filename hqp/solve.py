"""``solve_levels``: any registered scheme at matrix level, for users with their own kinematics."""

from __future__ import annotations

import inspect
from collections.abc import Sequence

import numpy as np

from hqp.errors import InvalidInputError
from hqp.plugins import SCHEMES
from hqp.problem import LevelProblem, StepProblem, StepResult, check_levels
from hqp.robot import resolve_metric


def solve_levels(levels: Sequence[LevelProblem], scheme: str = "stack", W=None,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 z: np.ndarray | None = None, *, joint_names: Sequence[str] | None = None,
                 warm: object = None, **options) -> StepResult:
    """Solve one step given the levels as matrices.

    The scheme is looked up in the registry (built-in or plugin), built on
    matrices (``robot=None``) with ``options``, and asked to solve the
    :class:`~hqp.StepProblem` of ``levels``.

    Args:
        levels: :class:`hqp.LevelProblem` per priority level, highest first.
        scheme: A registered scheme name (``hqp.plugins.available("scheme")``).
        W: Joint-space metric: None, joint weights (nv,) or a matrix (nv, nv).
        lower: Lower step bounds on δq (nv,) (schemes that take bounds).
        upper: Upper step bounds on δq (nv,).
        z: Null-space vector (nv,) (schemes that take one).
        joint_names: Names for the active-bound report (indices otherwise).
        warm: A previous result's ``warm`` value (schemes with a warm start).
        **options: The scheme's options, e.g. ``literal=True`` (stack),
            ``filter=`` (global), ``backend=``, ``null_damping=``,
            ``active_set=`` (hqp), ``executor=`` (every built-in scheme).

    Raises:
        SchemeNotFound: Unknown scheme (the message lists the registered ones).
        InvalidInputError: An option, bounds or z the scheme does not take.
    """
    levels = list(levels)
    n = check_levels(levels)
    cls = SCHEMES.get(scheme)
    if (lower is not None or upper is not None) and not cls.takes_bounds:
        raise InvalidInputError(f"scheme {scheme!r} cannot honour step bounds; use "
                                "scheme='hqp' for bounds")
    if z is not None and not cls.takes_null_space:
        raise InvalidInputError(f"scheme {scheme!r} takes no z; add a posture level instead")
    problem = StepProblem.from_levels(levels, resolve_metric(W, n), lower, upper, z,
                                      joint_names)
    accepted = [p for p in inspect.signature(cls).parameters
                if p not in ("robot", "stack", "self", "options", "kwargs")]
    try:
        inspect.signature(cls).bind(None, None, **options)
        solver = cls(None, None, **options)
    except TypeError as exc:
        if "argument" not in str(exc):  # not a signature mismatch: a real error
            raise
        raise InvalidInputError(f"scheme {scheme!r} does not take the options "
                                f"{sorted(options)} ({exc}); it takes {accepted}") from None
    return solver.solve(problem, warm)
