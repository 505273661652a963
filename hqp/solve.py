"""``solve_levels``: any registered scheme at matrix level, for users with their own kinematics."""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from functools import cache

import numpy as np

from hqp import plugins
from hqp.errors import InvalidInputError
from hqp.plugins import SCHEMES
from hqp.problem import (
    LevelProblem,
    StepProblem,
    StepResult,
    check_levels,
    check_step_arguments,
)
from hqp.robot import resolve_metric

_BUILT_IN = ("hqp.schemes.hqp", "hqp.schemes.stack", "hqp.schemes.global_")
"""Modules of the schemes whose solvers :func:`solve_levels` keeps between calls: their
``solve`` reads nothing but its arguments and the options given at construction."""

_KEPT = 32
"""Solvers kept (one per scheme and options); the oldest goes first."""

_SOLVERS: dict[tuple, tuple[tuple, type, object]] = {}
"""(scheme, options) -> (the plugins' state it was built at, its class, the solver)."""


def solve_levels(levels: Sequence[LevelProblem], scheme: str = "stack", W=None,
                 lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 z: np.ndarray | None = None, *, joint_names: Sequence[str] | None = None,
                 warm: object = None, **options) -> StepResult:
    """Solve one step given the levels as matrices.

    The scheme is looked up in the registry (built-in or plugin), built on
    matrices (``robot=None``) with ``options``, and asked to solve the
    :class:`~hqp.StepProblem` of ``levels``. A built-in scheme built with the
    same options is reused while no plugin was registered or installed since
    (:func:`hqp.plugins.state`): its ``solve`` depends on its arguments only.
    The hqp scheme on the native executor solves the levels without building
    the problem first (:meth:`~hqp.schemes.hqp.HqpScheme.solve_checked_levels`,
    the same numbers): ``result.problem`` is built at its first read.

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
    key = _options_key(scheme, options)
    state = plugins.state() if key is not None else None
    kept = _SOLVERS.get(key) if key is not None else None
    if kept is not None and kept[0] == state:
        cls, solver = kept[1], kept[2]
    else:
        cls, solver = SCHEMES.get(scheme), None
    if (lower is not None or upper is not None) and not cls.takes_bounds:
        raise InvalidInputError(f"scheme {scheme!r} cannot honour step bounds; use "
                                "scheme='hqp' for bounds")
    if z is not None and not cls.takes_null_space:
        raise InvalidInputError(f"scheme {scheme!r} takes no z; add a posture level instead")
    metric = resolve_metric(W, n)
    checked = check_step_arguments(n, lower, upper, z, joint_names)
    built_in = cls.__module__ in _BUILT_IN
    if solver is None:
        solver = _build(scheme, cls, options)
        if key is not None and built_in:
            if len(_SOLVERS) >= _KEPT:
                del _SOLVERS[next(iter(_SOLVERS))]
            _SOLVERS[key] = (state, cls, solver)
    if built_in and metric is None and checked[2] is None and \
            hasattr(solver, "solve_checked_levels"):
        lb, ub, _, names = checked
        result = solver.solve_checked_levels(levels, lb, ub, names, warm)
        if result is not None:
            return result
    return solver.solve(StepProblem.stacked(levels, n, metric, *checked), warm)


def _options_key(scheme: str, options: dict) -> tuple | None:
    """A hashable key of the scheme name and its options (their types too), or None."""
    key = (scheme, *((k, type(v), v) for k, v in sorted(options.items())))
    try:
        hash(key)
    except TypeError:  # an array or a list among the options: built every call
        return None
    return key


@cache
def _signature(cls: type) -> tuple[inspect.Signature, list[str]]:
    """The constructor's signature and the option names it takes."""
    signature = inspect.signature(cls)
    return signature, [p for p in signature.parameters
                       if p not in ("robot", "stack", "self", "options", "kwargs")]


def _build(scheme: str, cls: type, options: dict):
    """``cls(None, None, **options)``; an option it does not take is an InvalidInputError."""
    signature, accepted = _signature(cls)
    try:
        signature.bind(None, None, **options)
        return cls(None, None, **options)
    except TypeError as exc:
        if "argument" not in str(exc):  # not a signature mismatch: a real error
            raise
        raise InvalidInputError(f"scheme {scheme!r} does not take the options "
                                f"{sorted(options)} ({exc}); it takes {accepted}") from None
