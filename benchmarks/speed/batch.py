"""Batch throughput: many manikin schemes stepped by :func:`hqp.step_batch` on 1 and 2 threads.

``SCHEMES`` runners of the manikin free reach (three levels), each on its own
robot, all along the same targets; per batch step every runner's targets
are set (untimed), the batch is stepped in one ``hqp.step_batch`` call
(timed, wall clock) and every runner moves to its ``result.q_next`` (untimed). The
thread counts take turns in blocks, as the solvers of the main table do.
Steps per second: schemes × batch steps / the timed wall time. Beside it, the
process's CPU time over the same calls (÷ wall: ~2 when both threads ran at once)
and, once per round, a control of what the machine gives two threads: the same
numpy matrix products (BLAS on one thread each, the GIL released) run serially
and on two threads.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

import hqp

from .problems import Problem
from .solvers import hqp_factory
from .timing import gc_off

SCHEMES = 8
"""Schemes per batch."""

THREADS = (1, 2)
"""The thread counts compared."""

CONTROL_PRODUCTS = 60
"""Products of two 200 × 200 matrices per thread in one control run."""


@dataclass
class BatchRun:
    """Throughput of :func:`hqp.step_batch` per thread count.

    Attributes:
        schemes: Schemes per batch.
        batch_steps: Timed batch steps per thread count.
        wall_s: Thread count -> timed wall time [s] of each block.
        steps: Thread count -> scheme steps of each block.
        cpu_s: Thread count -> the process's CPU time [s] over each block's calls.
        executors: The ``result.executor`` values seen.
        control: Per round, serial ÷ two-thread wall time of the numpy control.
    """

    schemes: int
    batch_steps: int = 0
    wall_s: dict[int, list[float]] = field(default_factory=dict)
    steps: dict[int, list[int]] = field(default_factory=dict)
    cpu_s: dict[int, list[float]] = field(default_factory=dict)
    executors: set[str] = field(default_factory=set)
    control: list[float] = field(default_factory=list)

    def rate(self, threads: int) -> float:
        """Scheme steps per second on ``threads`` threads (all blocks)."""
        wall = sum(self.wall_s.get(threads, ()))
        return sum(self.steps.get(threads, ())) / wall if wall > 0 else float("nan")

    def busy(self, threads: int) -> float:
        """The process's CPU time ÷ wall time over the calls on ``threads`` threads."""
        wall = sum(self.wall_s.get(threads, ()))
        return sum(self.cpu_s.get(threads, ())) / wall if wall > 0 else float("nan")


def control_speedup(products: int = CONTROL_PRODUCTS) -> float:
    """Serial ÷ two-thread wall time of the same numpy products (the machine's two cores)."""
    a = np.random.default_rng(0).random((200, 200))

    def work() -> None:
        for _ in range(products):
            a @ a

    t0 = time.perf_counter()
    work()
    work()
    serial = time.perf_counter() - t0
    threads = [threading.Thread(target=work) for _ in range(2)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return serial / (time.perf_counter() - t0)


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
            out.control.append(control_speedup())
            for threads, group in runners.items():
                wall = cpu = 0.0
                for _ in range(block):
                    for runner in group:
                        runner.prepare()
                    batch = [runner.scheme for runner in group]
                    qs = [runner.q for runner in group]
                    c0, t0 = time.process_time(), time.perf_counter()
                    results = hqp.step_batch(batch, qs, threads=threads)
                    wall += time.perf_counter() - t0
                    cpu += time.process_time() - c0
                    for runner, result in zip(group, results, strict=True):
                        runner.result = result
                        runner.q = result.q_next
                        runner.k += 1
                        out.executors.add(result.executor)
                out.wall_s.setdefault(threads, []).append(wall)
                out.cpu_s.setdefault(threads, []).append(cpu)
                out.steps.setdefault(threads, []).append(block * schemes)
            out.batch_steps += block
    return out
