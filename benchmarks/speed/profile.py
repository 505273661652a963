"""Where the step of an hqp scheme goes: per phase, and cProfile's top functions.

The phase times come from the scheme's timing hook (``scheme.timer =
hqp.StepTimer()``, see :mod:`hqp.timing`); the step's own ``q ⊕ δq`` (``result.q_next``)
is part of the rest of the step.
cProfile gives the fine-grained view, per function.
"""

from __future__ import annotations

import cProfile
import pstats
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import hqp

from .runners import HqpRunner
from .timing import gc_off

PHASES = (
    ("kinematics", "kinematics: the robot's kinematic update at q (pinocchio)"),
    ("assemble", "assemble: task evaluation, weighting and stacking into the step problem"),
    ("limits", "limits: the step bounds (hqp) or the null-space term (global, stack)"),
    ("solve", "solve: the scheme's solve of the assembled problem, QP calls excluded"),
    ("qp", "qp: QP back-end calls made during the solve"),

)
"""(phase, meaning) in step order: the hook's phases (:data:`hqp.timing.PHASES`)."""

REST = "rest of the step: input checks, result, q ⊕ δq, finiteness check, clock reads"
"""Meaning of the time of a timed step outside its phases."""

_OWN_PACKAGE = Path(__file__).resolve().parents[1].name
"""Top-level folder of this benchmark suite, for short function names."""


@dataclass
class Profile:
    """Where one scheme's step goes.

    Attributes:
        label: Scheme row name.
        steps: Profiled steps.
        phases: Phase key -> mean time per step [µs] (exclusive phases).
        timed_mean: Mean step time with the timing hook on [µs].
        plain_mean: Mean step time with the hook off [µs].
        top: cProfile's top entries: (function, calls per step, tottime per
            step [µs], cumtime per step [µs]).
        qp_fraction: Fraction of steps in which a QP ran.
        backend_fraction: Fraction of steps in which the QP back-end was called.
    """

    label: str
    steps: int
    phases: dict[str, float]
    timed_mean: float
    plain_mean: float
    top: list[tuple[str, float, float, float]]
    qp_fraction: float
    backend_fraction: float

    @property
    def rest(self) -> float:
        """Time of a timed step outside its phases [µs per step]."""
        return self.timed_mean - float(sum(self.phases.values()))


def profile_scheme(label: str, make: Callable[[], HqpRunner], steps: int, warmup: int,
                   top: int = 15) -> Profile:
    """Phase breakdown and cProfile top entries of one hqp scheme.

    Three passes over the same ``steps`` (after ``warmup``), each on a fresh
    runner: plain timing, the scheme's timing hook, cProfile.

    Args:
        label: Name in the report.
        make: Runner constructor.
        steps: Steps per pass.
        warmup: Untimed steps before each pass.
        top: Number of cProfile entries kept.
    """
    def fresh() -> HqpRunner:
        runner = make()
        for _ in range(warmup):
            runner.step()
        return runner

    runner = fresh()
    with gc_off():
        plain = [runner.step()[0] for _ in range(steps)]

    runner = fresh()
    timer = hqp.StepTimer()
    runner.time_phases(timer)
    qp_before, backend_before = runner.qp_steps, runner.backend_steps
    with gc_off():
        timed = [runner.step()[0] for _ in range(steps)]
    qp_fraction = (runner.qp_steps - qp_before) / steps
    backend_fraction = (runner.backend_steps - backend_before) / steps
    n = max(timer.steps, 1)
    phases = {key: timer.total_ns[key] / n / 1e3 for key, _ in PHASES if key in timer.total_ns}

    runner = fresh()
    prof = cProfile.Profile()
    runner.profiler = prof
    with gc_off():
        for _ in range(steps):
            runner.step()
    rows = []
    entries = pstats.Stats(prof).stats.items()  # type: ignore[attr-defined]
    for (path, line, func), (_cc, nc, tt, ct, _callers) in entries:
        rows.append((_function_name(path, line, func), nc / steps, tt / steps * 1e6,
                     ct / steps * 1e6))
    rows.sort(key=lambda r: -r[2])
    return Profile(label, steps, phases, float(np.mean(timed)) / 1e3,
                   float(np.mean(plain)) / 1e3, rows[:top], qp_fraction,
                   backend_fraction)


def _function_name(path: str, line: int, func: str) -> str:
    if path == "~":
        return func.strip("<>")
    p = Path(path)
    parts = p.parts
    for anchor in ("hqp", "tasks", _OWN_PACKAGE, "numpy", "scipy", "pinocchio", "qpsolvers"):
        if anchor in parts:
            i = len(parts) - 1 - parts[::-1].index(anchor)
            return f"{'/'.join(parts[i:])}:{line}({func})"
    return f"{p.name}:{line}({func})"
