"""Aggregate the episodes per back-end and robot; write ``robustness.md`` and ``robustness.csv``."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..common.tables import table
from ..common.tables import write_csv as write_frame
from .episodes import CONSECUTIVE_EXCEPTIONS, DT, FAR_SHARE, OUTSIDE_SHARE, EpisodeStats

ALL = "all"
"""The robot name of the per-back-end totals."""

COLUMNS = (
    "backend", "robot", "episodes", "steps", "exceptions", "exception_types", "episodes_ended",
    "degraded_steps", "fallbacks", "retried_levels", "nan_steps", "inside_starts",
    "bound_violation_max_rad",
    "bound_violation_steps", "outside_starts", "recovery_worst_increase_rad",
    "recovery_increase_episodes", "still_outside_episodes", "tangent_excess_max",
    "tangent_excess_steps", "failures",
    "step_time_median_ms", "step_time_p99_ms",
)
"""The columns of ``robustness.csv``, in order."""


@dataclass
class Row:
    """One back-end on one robot (or on every robot, ``robot == ALL``).

    Attributes mirror :data:`COLUMNS`; ``failures`` is exceptions + NaN
    steps + bound-violation steps + episodes whose outside joints moved
    further out + steps beyond the speed or trust-region limit in the
    tangent space.
    """

    backend: str
    robot: str
    episodes: int = 0
    steps: int = 0
    exception_types: Counter = field(default_factory=Counter)
    episodes_ended: int = 0
    degraded_steps: int = 0
    fallbacks: int = 0
    retried_levels: int = 0
    nan_steps: int = 0
    inside_starts: int = 0
    bound_violation_max_rad: float = 0.0
    bound_violation_steps: int = 0
    outside_starts: int = 0
    recovery_worst_increase_rad: float = 0.0
    recovery_increase_episodes: int = 0
    still_outside_episodes: int = 0
    tangent_excess_max: float = 0.0
    tangent_excess_steps: int = 0
    times: list[np.ndarray] = field(default_factory=list)

    @property
    def exceptions(self) -> int:
        """Steps that raised."""
        return sum(self.exception_types.values())

    @property
    def failures(self) -> int:
        """Exceptions, NaN, bound-violation, outward-recovery and tangent-excess steps."""
        return (self.exceptions + self.nan_steps + self.bound_violation_steps
                + self.recovery_increase_episodes + self.tangent_excess_steps)

    def add(self, s: EpisodeStats) -> None:
        """Count one episode."""
        self.episodes += 1
        self.steps += s.steps
        self.exception_types.update(s.exceptions)
        self.episodes_ended += s.ended_early
        self.degraded_steps += s.degraded
        self.fallbacks += s.fallbacks
        self.retried_levels += s.retried
        self.nan_steps += s.nan
        if s.inside_start:
            self.inside_starts += 1
            self.bound_violation_max_rad = max(self.bound_violation_max_rad, s.violation_max)
            self.bound_violation_steps += s.violation_steps
        else:
            self.outside_starts += 1
            self.recovery_worst_increase_rad = max(self.recovery_worst_increase_rad,
                                                   s.recovery_increase)
            self.recovery_increase_episodes += s.recovery_increase > 1e-9
            self.still_outside_episodes += s.still_outside
        self.tangent_excess_max = max(self.tangent_excess_max, s.tangent_excess)
        self.tangent_excess_steps += s.tangent_excess_steps
        self.times.append(s.step_times)

    def _time_ms(self, pct: float) -> float:
        t = np.concatenate(self.times) if self.times else np.zeros(0)
        return float(np.percentile(t, pct) * 1e3) if t.size else 0.0

    @property
    def median_ms(self) -> float:
        """Median step time [ms] (0 without a successful step)."""
        return self._time_ms(50.0)

    @property
    def p99_ms(self) -> float:
        """99th-percentile step time [ms] (0 without a successful step)."""
        return self._time_ms(99.0)

    def record(self) -> dict[str, object]:
        """The CSV row."""
        types = ";".join(f"{k}:{v}" for k, v in sorted(self.exception_types.items()))
        return {
            "backend": self.backend, "robot": self.robot, "episodes": self.episodes,
            "steps": self.steps, "exceptions": self.exceptions, "exception_types": types,
            "episodes_ended": self.episodes_ended, "degraded_steps": self.degraded_steps,
            "fallbacks": self.fallbacks, "retried_levels": self.retried_levels,
            "nan_steps": self.nan_steps,
            "inside_starts": self.inside_starts,
            "bound_violation_max_rad": f"{self.bound_violation_max_rad:.3g}",
            "bound_violation_steps": self.bound_violation_steps,
            "outside_starts": self.outside_starts,
            "recovery_worst_increase_rad": f"{self.recovery_worst_increase_rad:.3g}",
            "recovery_increase_episodes": self.recovery_increase_episodes,
            "still_outside_episodes": self.still_outside_episodes,
            "tangent_excess_max": f"{self.tangent_excess_max:.3g}",
            "tangent_excess_steps": self.tangent_excess_steps,
            "failures": self.failures,
            "step_time_median_ms": f"{self.median_ms:.3f}",
            "step_time_p99_ms": f"{self.p99_ms:.3f}",
        }


def aggregate(stats: Sequence[EpisodeStats], backends: Sequence[str], robots: Sequence[str]
              ) -> list[Row]:
    """One row per back-end and robot, then one per back-end over every robot."""
    rows = {(b, r): Row(b, r) for b in backends for r in [*robots, ALL]}
    for s in stats:
        rows[(s.backend, s.robot)].add(s)
        rows[(s.backend, ALL)].add(s)
    return [rows[(b, r)] for b in backends for r in [*robots, ALL]]


def ranking(rows: Sequence[Row]) -> list[Row]:
    """The back-ends' total rows, best first.

    Failures first (exceptions, NaN, bound violations, outward recoveries), then degraded steps,
    then levels the back-end could not solve itself (a fallback took over), then the fastest
    median step: a back-end that needs its fallbacks is less robust, even when the chain
    hides it.
    """
    totals = [r for r in rows if r.robot == ALL]
    return sorted(totals, key=lambda r: (r.failures, r.degraded_steps, r.fallbacks,
                                         r.median_ms))


def verdict_lines(rows: Sequence[Row]) -> list[str]:
    """The "Verdict" section: the recommended default back-end and why."""
    order = ranking(rows)
    if not order:
        return ["No back-end ran."]
    best = order[0]
    lines = [f"**Recommended default back-end: `{best.backend}`** — {best.failures} failures "
             f"in {best.steps} steps ({best.exceptions} exceptions), median step "
             f"{best.median_ms:.3f} ms, p99 {best.p99_ms:.3f} ms.", "",
             "Ranking (failures first, then degraded steps, then levels a fallback had to solve, "
             "then the median step time over every robot):", ""]
    for i, r in enumerate(order, start=1):
        lines.append(f"{i}. `{r.backend}`: {r.failures} failures ({r.exceptions} exceptions, "
                     f"{r.nan_steps} NaN, {r.bound_violation_steps} bound-violation steps, "
                     f"{r.recovery_increase_episodes} outward recoveries), "
                     f"{r.degraded_steps} degraded steps, {r.fallbacks} fallback levels, "
                     f"median {r.median_ms:.3f} ms, "
                     f"p99 {r.p99_ms:.3f} ms")
    medians = [r.median_ms for r in order if r.median_ms > 0]
    if len(medians) > 1:
        spread = 100.0 * (max(medians) - min(medians)) / min(medians)
        lines += ["", f"The back-ends' median step times differ by {spread:.0f} % (most steps "
                  "never reach a back-end: the native cascade and its KKT-verified active "
                  "set solve them), so speed decides only among equal failure counts."]
    tied = [r.backend for r in order[1:]
            if (r.failures, r.degraded_steps, r.fallbacks)
            == (best.failures, best.degraded_steps, best.fallbacks)]
    if tied:
        lines += ["", f"`{best.backend}` ties on failures, degraded steps and fallbacks with "
                  + ", ".join(f"`{b}`" for b in tied) + "; the median step time decides, "
                  "within the run-to-run noise of the medians above."]
    lines += ["", "This is a measurement; the library's default back-end is chosen from it "
              "(docs/decisions.md) and not changed by the benchmark itself."]
    return lines


def write_csv(path: Path, rows: Sequence[Row]) -> None:
    """``robustness.csv``: one line per back-end and robot (and ``all``)."""
    write_frame(pd.DataFrame([r.record() for r in rows], columns=list(COLUMNS), dtype=object),
              path)


def write_markdown(path: Path, rows: Sequence[Row], *, command: str, machine: dict[str, str],
                   settings: dict[str, object], elapsed: float, kinds: Counter,
                   extra: Sequence[str] = ()) -> None:
    """``robustness.md``: the command, the machine, one table per back-end, the verdict.

    ``extra``: markdown lines of further sections (the default damping's
    distance from the exact optimum, :mod:`.damping`), written before the verdict.
    """
    lines = ["# Robustness benchmark", "",
             f"Command: `{command}`", "",
             f"Run time: {elapsed:.1f} s (wall, every worker).", "",
             "Closed-loop steps `q ← q ⊕ δq` of the `hqp` scheme (native executor, the "
             "default) on random stacks of 1–5 levels (one or two tasks each, drawn from "
             "every built-in task: translation, orientation, gaze, posture, half-space "
             "inequality), reachable or "
             f"far targets ({FAR_SHARE:.0%} far per task), fixed or moving targets, starts "
             f"inside the joint limits or ({OUTSIDE_SHARE:.0%}) with 1–3 joints 0.02–0.3 rad "
             "beyond a limit, the identity or the inertia metric, with or without joint speed "
             f"limits (`dt={DT}`). Every back-end runs the same episodes (drawn from the seed, "
             "the robot and the episode index). A step that raises leaves q unchanged and the "
             f"next starts without a warm start; {CONSECUTIVE_EXCEPTIONS} in a row end the "
             "episode.", "", "Settings:", ""]
    lines += [f"- {k}: {v}" for k, v in settings.items()]
    lines += ["", "What the episodes drew (counts over the episodes, the same for every "
              "back-end; task kinds and far targets counted per task): "
              + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())) + ".", ""]
    lines += ["## Machine", ""]
    lines += [f"- {k}: {v}" for k, v in machine.items()]
    header = ["robot", "episodes", "steps", "exceptions (by type)", "ended", "degraded",
              "fallbacks", "retried", "NaN", "bound viol. max [rad] (steps)",
              "outward recovery max [rad] (episodes)", "still outside",
              "tangent excess max [rad] (steps)", "median [ms]", "p99 [ms]"]
    for backend in dict.fromkeys(r.backend for r in rows):
        lines += ["", f"## `{backend}`", ""]
        cells = []
        for r in (r for r in rows if r.backend == backend):
            types = ", ".join(f"{k} {v}" for k, v in sorted(r.exception_types.items()))
            cells.append([
                f"**{r.robot}**" if r.robot == ALL else r.robot, r.episodes, r.steps,
                f"{r.exceptions}" + (f" ({types})" if types else ""), r.episodes_ended,
                r.degraded_steps, r.fallbacks, r.retried_levels, r.nan_steps,
                f"{r.bound_violation_max_rad:.3g} ({r.bound_violation_steps}) "
                f"/ {r.inside_starts} starts",
                f"{r.recovery_worst_increase_rad:.3g} ({r.recovery_increase_episodes}) "
                f"/ {r.outside_starts} starts",
                r.still_outside_episodes,
                f"{r.tangent_excess_max:.3g} ({r.tangent_excess_steps})",
                f"{r.median_ms:.3f}", f"{r.p99_ms:.3f}"])
        lines += table(header, cells)
    lines += ["", "Columns: *exceptions*, steps whose `scheme.step` raised "
              "(`NoSolutionFound[status]`: with the solver's status); *ended*, episodes "
              f"ended on {CONSECUTIVE_EXCEPTIONS} exceptions in a row; *degraded*, steps with "
              "`result.status == \"degraded\"`; *fallbacks*, levels whose status names a "
              "fallback (a `→`, or another back-end than the one asked for); *retried*, levels the "
              "back-end solved on a retry (the status mentions a restart); *NaN*, steps whose "
              "δq was not finite; *bound viol.*, over the episodes that start inside the "
              "limits, the largest amount q left [lower, upper] and the number of steps with "
              "more than 1e-9 rad; *outward recovery*, over the episodes that start outside, "
              "the largest step-to-step increase of a starting-outside joint's distance outside "
              "its limits and the number of episodes where it increased; *still outside*, "
              "episodes that ended with such a joint still outside; *tangent excess*, the "
              "largest amount a step |δq_j| exceeded min(URDF speed · dt, max_joint_step) "
              "on any tangent coordinate (continuous wrists and wheels, a planar base "
              "included; computed from the URDF, not from the scheme's bounds) and the "
              "steps with more than 1e-9; step times are of the "
              "successful `scheme.step` calls (2 workers share the machine).", "",
              "Reproducibility: the episodes (stacks, targets, starts, metric, speed limits) "
              "are drawn from the seed alone and are the same on every run. The daqp-based "
              "back-ends gave identical counts run to run; the proxsuite-based ones did not: "
              "on borderline QPs (iteration limit, qpsolvers' \"not found\") the same episode "
              "run twice in one process can fail on different steps, so their exception "
              "counts vary by a few between runs (observed when this benchmark was written).",
              ""]
    if extra:
        lines += [*extra, ""]
    lines += ["## Verdict", ""]
    lines += verdict_lines(rows)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
