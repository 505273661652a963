"""Where the step of an hqp scheme goes: per phase, and cProfile's top functions."""

from __future__ import annotations

import contextlib
import cProfile
import pstats
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .runners import HqpRunner
from .timing import gc_off


# --------------------------------------------------------------- profiling
class PhaseTimer:
    """Exclusive wall time per phase, from wrapped callables (nesting-aware)."""

    def __init__(self) -> None:
        self.exclusive: dict[str, int] = defaultdict(int)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[int] = []

    def wrap(self, phase: str, fn: Callable) -> Callable:
        """``fn`` timed as ``phase``; time spent in wrapped callees is theirs."""

        def timed(*args, **kwargs):
            t0 = time.perf_counter_ns()
            self._stack.append(0)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter_ns() - t0
                inner = self._stack.pop()
                self.exclusive[phase] += elapsed - inner
                self.calls[phase] += 1
                if self._stack:
                    self._stack[-1] += elapsed

        return timed


PHASES = (
    ("step", "step overhead (input checks, result, finiteness check)"),
    ("kinematics", "kinematics: robot.update (FK + joint Jacobians)"),
    ("frame_jacobian", "task evaluation: robot.frame_jacobian (plugins; the built-in tasks "
                       "call pinocchio directly, counted in the next rows)"),
    ("task_kernels", "task evaluation: compiled task arithmetic (tasks/_kernels.py)"),
    ("tasks", "task evaluation: build_levels, the tasks' Python and their pinocchio calls"),
    ("limits", "joint limits: step bounds / null-space term"),
    ("kernel", "compiled cascade (hqp.kernel: SVDs, steps, active-set QPs)"),
    ("svd", "SVDs of the numpy path (hqp.linalg.svd)"),
    ("qp", "QP back-end calls (set-up + solve)"),
    ("cascade", "cascade, rest (Python glue, reports; the numpy QP path)"),
    ("integrate", "integrate: robot.integrate"),
)


@contextlib.contextmanager
def _instrumented(runner: HqpRunner, timer: PhaseTimer) -> Iterator[None]:
    """Wrap the runner's robot and scheme (instance attributes) and the SVD helper."""
    scheme, robot = runner.scheme, runner.robot
    patches: list[tuple[object, str, object]] = []

    def patch(obj: object, attr: str, phase: str) -> None:
        fn = getattr(obj, attr, None)
        if callable(fn):
            patches.append((obj, attr, obj.__dict__.get(attr, _MISSING)
                            if hasattr(obj, "__dict__") else _MISSING))
            setattr(obj, attr, timer.wrap(phase, fn))

    patch(scheme, "step", "step")
    patch(robot, "update", "kinematics")
    patch(robot, "_update_checked", "kinematics")
    patch(robot, "frame_jacobian", "frame_jacobian")
    patch(robot, "integrate", "integrate")
    patch(scheme, "build_levels", "tasks")
    patch(scheme, "_solve", "cascade")
    if getattr(scheme, "null_space", None) is not None:
        patch(scheme, "null_space", "limits")
    if getattr(scheme, "bounds", None) is not None:
        patch(scheme, "bounds", "limits")
    backend = getattr(scheme, "backend", None)
    if backend is not None:
        patch(backend, "solve", "qp")
    modules = [sys.modules.get(m) for m in ("hqp.schemes.stack", "hqp.schemes.hqp",
                                            "hqp.schemes.global_")]
    for mod in modules:
        if mod is not None and callable(getattr(mod, "svd", None)):
            patches.append((mod, "svd", mod.svd))
            mod.svd = timer.wrap("svd", mod.svd)
    # Module attributes looked up at call time: the compiled cascade, its
    # active-set QP on the numpy path, and the task kernels where tasks use them.
    for mod_name, attr, phase in (("hqp.kernel", "cascade", "kernel"),
                                  ("hqp.kernel", "active_set_qp", "kernel"),
                                  ("tasks._frame", "point_terms_into", "task_kernels"),
                                  ("tasks.orientation", "orientation_terms_into",
                                   "task_kernels"),
                                  ("tasks.gaze", "gaze_terms_into", "task_kernels")):
        mod = sys.modules.get(mod_name)
        if mod is not None and callable(getattr(mod, attr, None)):
            patches.append((mod, attr, getattr(mod, attr)))
            setattr(mod, attr, timer.wrap(phase, getattr(mod, attr)))
    try:
        yield
    finally:
        for obj, attr, old in reversed(patches):
            if old is _MISSING:
                with contextlib.suppress(AttributeError):
                    delattr(obj, attr)
            else:
                setattr(obj, attr, old)


_MISSING = object()


@dataclass
class Profile:
    """Where one scheme's step goes.

    Attributes:
        label: Scheme row name.
        steps: Profiled steps.
        phases: Phase key -> mean exclusive time per step [µs].
        plain_mean: Mean step time without instrumentation [µs].
        top: cProfile's top entries: (function, calls per step, tottime per
            step [µs], cumtime per step [µs]).
        qp_fraction: Fraction of steps in which a QP ran.
    """

    label: str
    steps: int
    phases: dict[str, float]
    plain_mean: float
    top: list[tuple[str, float, float, float]]
    qp_fraction: float

    @property
    def total(self) -> float:
        """Sum of the phases [µs per step] (instrumented)."""
        return float(sum(self.phases.values()))


def profile_scheme(label: str, make: Callable[[], HqpRunner], steps: int, warmup: int,
                   top: int = 15) -> Profile:
    """Phase breakdown and cProfile top entries of one hqp scheme.

    Three passes over the same ``steps`` (after ``warmup``), each on a fresh
    runner: plain timing, wrapped phases (:class:`PhaseTimer`), cProfile.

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
    timer = PhaseTimer()
    qp_before = runner.qp_steps
    with _instrumented(runner, timer), gc_off():
        for _ in range(steps):
            runner.step()
    qp_fraction = (runner.qp_steps - qp_before) / steps
    phases = {key: timer.exclusive.get(key, 0) / steps / 1e3 for key, _ in PHASES}
    runner = fresh()
    prof = cProfile.Profile()
    runner.profiler = prof
    with gc_off():
        for _ in range(steps):
            runner.step()
    stats = pstats.Stats(prof)
    rows = []
    entries = stats.stats.items()  # type: ignore[attr-defined]
    for (path, line, func), (_cc, nc, tt, ct, _callers) in entries:
        rows.append((_function_name(path, line, func), nc / steps, tt / steps * 1e6,
                     ct / steps * 1e6))
    rows.sort(key=lambda r: -r[2])
    return Profile(label, steps, phases, float(np.mean(plain)) / 1e3, rows[:top],
                   qp_fraction)


def _function_name(path: str, line: int, func: str) -> str:
    if path == "~":
        return func.strip("<>")
    p = Path(path)
    parts = p.parts
    for anchor in ("hqp", "tasks", "benchmarks", "numpy", "scipy", "pinocchio", "qpsolvers"):
        if anchor in parts:
            i = len(parts) - 1 - parts[::-1].index(anchor)
            return f"{'/'.join(parts[i:])}:{line}({func})"
    return f"{p.name}:{line}({func})"
