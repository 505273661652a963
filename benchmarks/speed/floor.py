"""The floor of an hqp step: its native work timed alone, on the step's own inputs.

For each problem, an ``hqp`` runner steps along the targets as in the timed
table; at every step, before the step itself, the native step call
(``FusedStep.prepared(scheme).run``: kinematics, the tasks' rows, the step bounds, the
cascade, the linearity check and ``q ⊕ δq``, all in C++) is timed alone on
that step's inputs, then the step's cascade alone (the native core's
``solve_hqp`` on the step's problem, from the same warm start). Each is the
smallest of a few repetitions (warm caches, no Python around it): the work
hqp cannot go below without a faster core; the first of the native step's
repetitions is kept too (caches as the Python before it left them). CPU
time of this thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hqp.executors.native import _core
from hqp.executors.native.run import TOLERANCES, NativeWarmStart, _hqp_arguments

from .runners import HqpRunner

REPEATS = 3
"""Repetitions of each timed call per step; the smallest is kept."""


@dataclass
class Floor:
    """The native work of an hqp step on one problem.

    Attributes:
        name: The problem.
        step_ns: The native step call alone, per step: the smallest of the
            repetitions [ns].
        first_ns: The first of those repetitions, per step [ns] (caches as
            the Python work before the call left them).
        cascade_ns: The cascade alone, per step [ns].
        reason: Why there is no floor (the step runs the Python pipeline), or "".
    """

    name: str
    step_ns: list[int] = field(default_factory=list)
    first_ns: list[int] = field(default_factory=list)
    cascade_ns: list[int] = field(default_factory=list)
    reason: str = ""

    def median(self, which: str = "step") -> float:
        """Median of ``"step"``, ``"first"`` or ``"cascade"`` [µs]; nan without measurements."""
        data = {"step": self.step_ns, "first": self.first_ns, "cascade": self.cascade_ns}[which]
        return float(np.median(data)) / 1e3 if data else float("nan")


def _times(call, repeats: int) -> tuple[int, int]:
    """The first and the smallest CPU time [ns] of ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        c0 = time.thread_time_ns()
        call()
        times.append(time.thread_time_ns() - c0)
    return times[0], min(times)


def measure_floor(make: Callable[[], HqpRunner], steps: int, warmup: int,
                  repeats: int = REPEATS) -> Floor:
    """The floor of the hqp runner ``make()`` builds, over ``steps`` steps after ``warmup``."""
    runner = make()
    out = Floor(runner.problem.name)
    for _ in range(warmup):
        runner.step()
    scheme = runner.scheme
    for _ in range(steps):
        runner.prepare()
        fused = scheme._fused_step()
        if fused is None:
            out.reason = (scheme._fused.reason if scheme._fused is not None
                          else "the Python pipeline (a timer or a time budget)")
            return out
        native, args = fused.prepared(scheme), fused.arguments(scheme, runner.q)
        warm = scheme.warm if isinstance(scheme.warm, NativeWarmStart) else None
        first, best = _times(lambda n=native, a=args: n.run(*a), repeats)
        out.first_ns.append(first)
        out.step_ns.append(best)
        runner.advance()
        runner.finish()
        runner.k += 1
        problem_args = _hqp_arguments(runner.result.problem)
        if warm is not None and problem_args is not None:
            out.cascade_ns.append(_times(
                lambda p=problem_args, w=warm: _core.solve_hqp(
                    *p, w.working, w.lengths, float(scheme.null_damping), TOLERANCES),
                repeats)[1])
    return out
