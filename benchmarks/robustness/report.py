"""Aggregate the episodes per back-end and robot; write ``robustness.md`` and ``robustness.csv``."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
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
    "step_time_median_ms", "step_time_p99_ms", "step_time_p999_ms", "step_time_max_ms",
)
"""The columns of ``robustness.csv``, in order."""

FLOATS = ("bound_violation_max_rad", "recovery_worst_increase_rad", "tangent_excess_max")
"""The columns written with three significant digits."""


def _percentile_ms(times: pd.Series, pct: float) -> float:
    """Percentile ``pct`` of the concatenated step times [ms] (0 without a step)."""
    t = np.concatenate(list(times)) if len(times) else np.zeros(0)
    return float(np.percentile(t, pct) * 1e3) if t.size else 0.0


def _exception_types(counts: pd.Series) -> str:
    """The exceptions of a group by type: ``"Type:count;..."``, sorted by type."""
    total = sum(counts, Counter())
    return ";".join(f"{k}:{v}" for k, v in sorted(total.items()))


AGGREGATES = {
    "episodes": ("steps", "size"), "steps": ("steps", "sum"),
    "exceptions": ("exceptions", "sum"), "exception_types": ("types", _exception_types),
    "episodes_ended": ("ended_early", "sum"), "degraded_steps": ("degraded", "sum"),
    "fallbacks": ("fallbacks", "sum"), "retried_levels": ("retried", "sum"),
    "nan_steps": ("nan", "sum"), "inside_starts": ("inside_start", "sum"),
    "bound_violation_max_rad": ("violation_max", "max"),
    "bound_violation_steps": ("violation_steps", "sum"),
    "outside_starts": ("outside_start", "sum"),
    "recovery_worst_increase_rad": ("recovery_increase", "max"),
    "recovery_increase_episodes": ("recovered_outward", "sum"),
    "still_outside_episodes": ("still_outside", "sum"),
    "tangent_excess_max": ("tangent_excess", "max"),
    "tangent_excess_steps": ("tangent_excess_steps", "sum"),
    "step_time_median_ms": ("step_times", lambda t: _percentile_ms(t, 50.0)),
    "step_time_p99_ms": ("step_times", lambda t: _percentile_ms(t, 99.0)),
    "step_time_p999_ms": ("step_times", lambda t: _percentile_ms(t, 99.9)),
    "step_time_max_ms": ("step_times", lambda t: _percentile_ms(t, 100.0)),
}
"""Column of :data:`COLUMNS` -> (column of the episode frame, reduction over a group).

Only the episodes that start inside the limits add bound violations, only those that
start outside add recoveries (:func:`.episodes.run_episode`), so each reduction runs over
all of a group's episodes."""


def aggregate(stats: Sequence[EpisodeStats], backends: Sequence[str], robots: Sequence[str]
              ) -> pd.DataFrame:
    """One row per back-end and robot, then one per back-end over every robot (:data:`ALL`).

    Every back-end has episodes on every robot (the command refuses ``--episodes 0``).

    Returns:
        The :data:`COLUMNS`, numbers unformatted; ``failures`` is exceptions + NaN
        steps + bound-violation steps + episodes whose outside joints moved further out
        + steps beyond the speed or trust-region limit in the tangent space.
    """
    episodes = pd.DataFrame([vars(s) for s in stats]).assign(
        types=lambda d: d.exceptions, exceptions=lambda d: d.exceptions.map(
            lambda c: sum(c.values())), outside_start=lambda d: ~d.inside_start,
        recovered_outward=lambda d: d.recovery_increase > 1e-9)
    per_robot = episodes.groupby(["backend", "robot"]).agg(**AGGREGATES)
    total = episodes.groupby("backend").agg(**AGGREGATES).assign(robot=ALL)
    rows = pd.concat([per_robot.reset_index(), total.reset_index()]).set_index(
        ["backend", "robot"]).loc[[(b, r) for b in backends for r in [*robots, ALL]]]
    rows["failures"] = rows[["exceptions", "nan_steps", "bound_violation_steps",
                             "recovery_increase_episodes", "tangent_excess_steps"]].sum(axis=1)
    return rows.reset_index()[list(COLUMNS)]


def ranking(rows: pd.DataFrame) -> pd.DataFrame:
    """The back-ends' total rows, best first.

    Failures first (exceptions, NaN, bound violations, outward recoveries), then degraded steps,
    then levels the back-end could not solve itself (a fallback took over), then the fastest
    median step: a back-end that needs its fallbacks is less robust, even when the chain
    hides it.
    """
    return rows[rows.robot == ALL].sort_values(
        ["failures", "degraded_steps", "fallbacks", "step_time_median_ms"], kind="stable")


def verdict_lines(rows: pd.DataFrame) -> list[str]:
    """The "Verdict" section: the recommended default back-end and why."""
    order = list(ranking(rows).itertuples())
    if not order:
        return ["No back-end ran."]
    best = order[0]
    lines = [f"**Recommended default back-end: `{best.backend}`** — {best.failures} failures "
             f"in {best.steps} steps ({best.exceptions} exceptions), median step "
             f"{best.step_time_median_ms:.3f} ms, p99 {best.step_time_p99_ms:.3f} ms.", "",
             "Ranking (failures first, then degraded steps, then levels a fallback had to solve, "
             "then the median step time over every robot):", ""]
    for i, r in enumerate(order, start=1):
        lines.append(f"{i}. `{r.backend}`: {r.failures} failures ({r.exceptions} exceptions, "
                     f"{r.nan_steps} NaN, {r.bound_violation_steps} bound-violation steps, "
                     f"{r.recovery_increase_episodes} outward recoveries), "
                     f"{r.degraded_steps} degraded steps, {r.fallbacks} fallback levels, "
                     f"median {r.step_time_median_ms:.3f} ms, "
                     f"p99 {r.step_time_p99_ms:.3f} ms")
    medians = [r.step_time_median_ms for r in order if r.step_time_median_ms > 0]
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


def write_csv(path: Path, rows: pd.DataFrame) -> None:
    """``robustness.csv``: one line per back-end and robot (and ``all``)."""
    out = rows.astype(object)
    for c in FLOATS:
        out[c] = rows[c].map("{:.3g}".format)
    for c in ("step_time_median_ms", "step_time_p99_ms", "step_time_p999_ms",
              "step_time_max_ms"):
        out[c] = rows[c].map("{:.3f}".format)
    write_frame(out, path)


def _cells(r) -> list[object]:
    """The markdown cells of one row of :func:`aggregate` (a named tuple)."""
    types = ", ".join(" ".join(t.rsplit(":", 1)) for t in r.exception_types.split(";") if t)
    return [f"**{r.robot}**" if r.robot == ALL else r.robot, r.episodes, r.steps,
            f"{r.exceptions}" + (f" ({types})" if types else ""), r.episodes_ended,
            r.degraded_steps, r.fallbacks, r.retried_levels, r.nan_steps,
            f"{r.bound_violation_max_rad:.3g} ({r.bound_violation_steps}) "
            f"/ {r.inside_starts} starts",
            f"{r.recovery_worst_increase_rad:.3g} ({r.recovery_increase_episodes}) "
            f"/ {r.outside_starts} starts", r.still_outside_episodes,
            f"{r.tangent_excess_max:.3g} ({r.tangent_excess_steps})",
            f"{r.step_time_median_ms:.3f}", f"{r.step_time_p99_ms:.3f}",
            f"{r.step_time_p999_ms:.3f}", f"{r.step_time_max_ms:.3f}"]


def write_markdown(path: Path, rows: pd.DataFrame, *, command: str, machine: dict[str, str],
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
              "tangent excess max [rad] (steps)", "median [ms]", "p99 [ms]",
              "p99.9 [ms]", "max [ms]"]
    for backend, group in rows.groupby("backend", sort=False):
        lines += ["", f"## `{backend}`", ""]
        lines += table(header, [_cells(r) for r in group.itertuples()])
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
