"""Batch throughput: many manikin schemes stepped by :func:`hqp.step_batch` on 1 and 2 threads.

``SCHEMES`` runners of the manikin free reach (three levels), each on its own
robot, all along the same targets; per batch step every runner's targets
are set (untimed), the batch is stepped in one ``hqp.step_batch`` call
(timed, wall clock) and every runner moves to its ``result.q_next`` (untimed). The
thread counts take turns in blocks, as the solvers of the main table do.
Steps per second: schemes × batch steps / the timed wall time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import hqp

from .problems import Problem
from .solvers import hqp_factory
from .timing import gc_off

SCHEMES = 8
"""Schemes per batch."""

THREADS = (1, 2)
"""The thread counts compared."""


@dataclass
class BatchRun:
    """Throughput of :func:`hqp.step_batch` per thread count.

    Attributes:
        schemes: Schemes per batch.
        batch_steps: Timed batch steps per thread count.
        wall_s: Thread count -> timed wall time [s] of each block.
        steps: Thread count -> scheme steps of each block.
        executors: The ``result.executor`` values seen.
    """

    schemes: int
    batch_steps: int = 0
    wall_s: dict[int, list[float]] = field(default_factory=dict)
    steps: dict[int, list[int]] = field(default_factory=dict)
    executors: set[str] = field(default_factory=set)

    def rate(self, threads: int) -> float:
        """Scheme steps per second on ``threads`` threads (all blocks)."""
        wall = sum(self.wall_s.get(threads, ()))
        return sum(self.steps.get(threads, ())) / wall if wall > 0 else float("nan")


def run_batch(problem: Problem, batch_steps: int, warmup: int, rounds: int,
              schemes: int = SCHEMES) -> BatchRun:
    """Measure :func:`hqp.step_batch` on ``schemes`` copies of ``problem``."""
    out = BatchRun(schemes)
    runners = {t: [hqp_factory(problem)() for _ in range(schemes)] for t in THREADS}
    for group in runners.values():
        for runner in group:
            for _ in range(warmup):
                runner.step()
    rounds = max(1, min(rounds, batch_steps))
    block = max(1, batch_steps // rounds)
    with gc_off():
        for _ in range(rounds):
            for threads, group in runners.items():
                wall = 0.0
                for _ in range(block):
                    for runner in group:
                        runner.prepare()
                    batch = [runner.scheme for runner in group]
                    qs = [runner.q for runner in group]
                    t0 = time.perf_counter()
                    results = hqp.step_batch(batch, qs, threads=threads)
                    wall += time.perf_counter() - t0
                    for runner, result in zip(group, results, strict=True):
                        runner.result = result
                        runner.q = result.q_next
                        runner.k += 1
                        out.executors.add(result.executor)
                out.wall_s.setdefault(threads, []).append(wall)
                out.steps.setdefault(threads, []).append(block * schemes)
            out.batch_steps += block
    return out
