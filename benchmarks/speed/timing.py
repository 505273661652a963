"""The measurement: warm-up, then interleaved timed blocks with the collector off."""

from __future__ import annotations

import argparse
import contextlib
import gc
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from .floor import Floor, measure_floor
from .problems import Problem
from .runners import Runner


@dataclass
class Timing:
    """The measured steps of one runner.

    Attributes:
        label: Solver name.
        times_ns: Wall time of the timed steps [ns].
        cpu_ns: Thread CPU time of the same steps [ns].
        qp_steps: Timed steps in which a QP ran.
        backend_steps: Timed steps in which the QP back-end was called.
        errors: Sampled tracking errors (n, 4): position [mm], orientation
            [deg], gaze [deg], largest joint-limit violation [deg].
        status: ``"ok"``, ``"unavailable: ..."`` or ``"failed: ..."``.
    """

    label: str
    times_ns: list[int] = field(default_factory=list)
    cpu_ns: list[int] = field(default_factory=list)
    qp_steps: int = 0
    backend_steps: int = 0
    errors: list[tuple[float, float, float, float]] = field(default_factory=list)
    status: str = "ok"

    @property
    def ok(self) -> bool:
        """True when the runner ran every step."""
        return self.status == "ok" and bool(self.times_ns)

    def stat(self, name: str, clock: str = "wall") -> float:
        """``median``, ``p95``, ``mean``, ``min`` or ``max`` of the step time [µs]; nan if none.

        Args:
            name: The statistic.
            clock: ``"wall"`` or ``"cpu"`` (this thread's CPU time).
        """
        return stat_us(self.times_ns if clock == "wall" else self.cpu_ns, name)

    @property
    def qp_fraction(self) -> float:
        """Fraction of the timed steps in which a QP ran (nan if none timed)."""
        return self.qp_steps / len(self.times_ns) if self.times_ns else float("nan")

    @property
    def backend_fraction(self) -> float:
        """Fraction of the timed steps in which the QP back-end was called."""
        return self.backend_steps / len(self.times_ns) if self.times_ns else float("nan")

    def error(self, i: int) -> float:
        """Mean sampled tracking error ``i`` (0 mm, 1 deg, 2 deg); 3: the largest violation."""
        vals = [e[i] for e in self.errors if np.isfinite(e[i])]
        if not vals:
            return float("nan")
        return float(np.max(vals) if i == 3 else np.mean(vals))


def stat_us(times_ns: Sequence[int], name: str) -> float:
    """``median``, ``p95``, ``mean``, ``min`` or ``max`` of ``times_ns`` [µs]; nan if empty."""
    if not len(times_ns):
        return float("nan")
    t = np.asarray(times_ns, dtype=float) / 1e3
    return float({"median": np.median, "p95": lambda a: np.percentile(a, 95),
                  "mean": np.mean, "min": np.min, "max": np.max}[name](t))


Factory = Callable[[], Runner]
Key = tuple[str, str]
"""(case, solver)."""


@contextlib.contextmanager
def gc_off() -> Iterator[None]:
    """Collect once, then keep the garbage collector off inside the block."""
    was = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def measure(factories: dict[Key, Factory], steps: int, warmup: int, rounds: int,
            seed: int = 0, error_every: int = 5, log: Callable[[str], None] = print
            ) -> dict[Key, Timing]:
    """Build every runner, warm each up, then time them in interleaved blocks.

    Args:
        factories: (case, solver) -> zero-argument runner constructor.
        steps: Timed steps per runner.
        warmup: Untimed steps per runner first (along the same targets).
        rounds: Number of blocks the timed steps are split into; each round
            runs one block of every runner, in a fresh random order.
        seed: Seed of the block order.
        error_every: Sample the tracking error every this many timed steps.
        log: Progress printer.

    Returns:
        (case, solver) -> timing, in the factories' order. A runner that
        cannot be built (or fails during its warm-up) is ``unavailable``;
        one that raises mid-run is ``failed`` and keeps the steps it timed.
    """
    out = {key: Timing(key[1]) for key in factories}
    runners: dict[Key, Runner] = {}
    for key, make in factories.items():
        try:
            runner = make()
            for _ in range(warmup):
                runner.step()
            runners[key] = runner
        except Exception as exc:  # noqa: BLE001 - report any comparator failure as a row
            out[key].status = f"unavailable: {type(exc).__name__}: {short(exc)}"
            log(f"  {key[0]} | {key[1]}: {out[key].status}")
    rng = np.random.default_rng(seed)
    rounds = max(1, min(rounds, steps))
    blocks = np.diff(np.linspace(0, steps, rounds + 1).astype(int))
    with gc_off():
        for size in blocks:
            order = list(runners)
            rng.shuffle(order)
            for key in order:
                runner, timing = runners.get(key), out[key]
                if runner is None:
                    continue
                qp_before, backend_before = runner.qp_steps, runner.backend_steps
                try:
                    for _ in range(size):
                        wall, cpu = runner.step()
                        timing.times_ns.append(wall)
                        timing.cpu_ns.append(cpu)
                        if len(timing.times_ns) % error_every == 0:
                            timing.errors.append(runner.errors())
                except Exception as exc:  # noqa: BLE001
                    timing.status = f"failed: {type(exc).__name__}: {short(exc)}"
                    log(f"  {key[0]} | {key[1]}: {timing.status}")
                    runners.pop(key)
                timing.qp_steps += runner.qp_steps - qp_before
                timing.backend_steps += runner.backend_steps - backend_before
    return out


def short(exc: BaseException, n: int = 160) -> str:
    """The exception's message on one line, at most ``n`` characters."""
    text = " ".join(str(exc).split())
    return text if len(text) <= n else text[: n - 3] + "..."


@dataclass
class Case:
    """Rows measured together on one problem.

    Attributes:
        section: ``"main"``, ``"levels"`` or ``"dof"``.
        name: Case name (the problem, or the number of levels).
        nv: Degrees of freedom.
        rows: Task rows (hqp's count).
        timings: Solver -> timing.
        floor: hqp's native work timed alone on this problem (:mod:`.floor`), or None.
    """

    section: str
    name: str
    nv: int
    rows: int
    timings: dict[str, Timing]
    floor: Floor | None = None

    def median(self, solver: str) -> float:
        """Median step of ``solver`` [µs], nan when it did not run."""
        t = self.timings.get(solver)
        return t.stat("median") if t is not None and t.ok else float("nan")


def run_cases(section: str, groups: Sequence[tuple[str, Problem, dict[str, Factory]]],
              args: argparse.Namespace, seed: int, log: Callable[[str], None]) -> list[Case]:
    """Measure every (case, solver) of ``groups`` in one interleaved schedule."""
    factories = {(name, label): f for name, _p, fs in groups for label, f in fs.items()}
    timings = measure(factories, args.steps, args.warmup, args.rounds, seed, log=log)
    cases = []
    for name, p, fs in groups:
        floor = None
        if "hqp" in fs:
            try:
                # The same steps as the timed ones: later laps of the figure reach more limits.
                floor = measure_floor(fs["hqp"], args.steps, args.warmup)
            except Exception as exc:  # noqa: BLE001 - reported as the floor's reason
                floor = Floor(p.name, reason=f"{type(exc).__name__}: {short(exc)}")
        cases.append(Case(section, name, p.robot.nv, sum(t.rows(p.robot.nv) for t in p.tasks),
                          {label: timings[(name, label)] for label in fs}, floor))
    return cases
