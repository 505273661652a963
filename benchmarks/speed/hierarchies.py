"""General hierarchies as matrices: ``hqp.solve_levels`` on seeded random families.

The families follow the generator of hlq's benchmark (``tests/support/problems.hpp`` of
gianluca-garofalo/hlq, cited in ``/work/shared/reference/peers.md``), so that its published
times stand beside ours; :func:`random_hierarchy` says how a problem is drawn (every level
holds an inequality row; the ``ill-conditioned`` variant shrinks one level's smallest
singular value as hlq's ``make_ill_conditioned``), :func:`level_gaps` how a level is
compared with the reference executor, :func:`report_lines` what the report shows.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

import hqp
from hqp.errors import HqpError
from hqp.executors.native import _core
from hqp.executors.native.run import NO_WARM_START, TOLERANCES, _hqp_arguments

from ..common.tables import frame, table, write_csv
from .timing import gc_off, stat_us


@dataclass(frozen=True)
class Family:
    """A family of random hierarchies.

    Attributes:
        name: Its label in the report.
        cols: Smallest and largest number of variables n.
        levels: Smallest and largest number of levels (the final x = 0 level not counted).
        rows: Smallest and largest number of rows per level.
        ill_conditioned: Shrink one level's smallest singular value (see the module).
        published: The published exact C++ times of the same family, or "" (peers.md).
    """

    name: str
    cols: tuple[int, int]
    levels: tuple[int, int]
    rows: tuple[int, int]
    ill_conditioned: bool = False
    published: str = ""


HLQ = "hlq README (gianluca-garofalo/hlq), 1 core at 2.1 GHz, cold, setup included"

FAMILIES = (
    Family("small", (2, 8), (1, 6), (1, 5),
           published=f"hlq 11 µs, DAQP 4.4 µs, LexLS 21 µs ({HLQ})"),
    Family("small, ill-conditioned", (2, 8), (1, 6), (1, 5), ill_conditioned=True),
    Family("medium", (9, 19), (2, 6), (1, 8)),
    Family("large", (20, 40), (3, 8), (2, 10),
           published=f"hlq 163 µs, DAQP 53 µs, LexLS 597 µs ({HLQ})"),
    Family("large, ill-conditioned", (20, 40), (3, 8), (2, 10), ill_conditioned=True),
)
"""The families of the report (hlq's "random" and "large", and one between)."""


def random_hierarchy(rng: np.random.Generator, family: Family) -> list[hqp.LevelProblem]:
    """One random hierarchy of ``family`` (the final x = 0 level included).

    Each level holds rows ``lower ≤ a x ≤ upper`` with ``a`` uniform in [−10, 10]ⁿ, 30 %
    of them equalities (``lower = upper`` uniform in [−20, 20]), the others a sorted pair
    of uniform bounds in [−20, 20], every row scaled to unit norm, at least one inequality
    row; a final level ``x = 0`` (n rows) makes the solution unique. ``ill_conditioned``:
    one level's (not the final one's) smallest singular value times 10^−U(1, 6). In hqp's
    form a row is ``J δq − δX`` with ``δX`` the middle of its band.

    Args:
        rng: The random generator (seeded by the caller).
        family: Sizes and variant.

    Returns:
        The levels, highest priority first.
    """
    n = int(rng.integers(family.cols[0], family.cols[1] + 1))
    k = int(rng.integers(family.levels[0], family.levels[1] + 1))
    levels = []
    for _ in range(k):
        m = int(rng.integers(family.rows[0], family.rows[1] + 1))
        a = rng.uniform(-10.0, 10.0, (m, n))
        equality = rng.random(m) < 0.3
        equality[-1] = equality[-1] and not equality.all()  # one inequality row at least
        b = np.sort(rng.uniform(-20.0, 20.0, (m, 2)), axis=1)
        b[equality, 1] = b[equality, 0]
        norm = np.linalg.norm(a, axis=1)
        a, b = a / norm[:, None], b / norm[:, None]
        mid = b.mean(axis=1)
        lower, upper = b[:, 0] - mid, b[:, 1] - mid
        lower[equality] = upper[equality] = 0.0
        levels.append([a, mid, lower, upper])
    if family.ill_conditioned:
        i = int(rng.integers(0, k))
        J = levels[i][0]
        if J.shape[0] >= 2:
            U, s, Vt = np.linalg.svd(J, full_matrices=False)
            s[-1] *= 10.0 ** -rng.uniform(1.0, 6.0)
            levels[i][0] = (U * s) @ Vt
    out = [hqp.LevelProblem(J, dx, lower=lo, upper=hi) for J, dx, lo, hi in levels]
    out.append(hqp.LevelProblem(np.eye(n), np.zeros(n), name="x = 0"))
    return out


def level_gaps(levels: Sequence[hqp.LevelProblem], result: hqp.StepResult,
               reference: hqp.StepResult) -> np.ndarray:
    """Per level, ``(r − r_reference) / (1 + ‖δX‖ + ‖ |J| |δq| ‖)`` (k,)."""
    return np.array([(a.residual - b.residual)
                     / (1.0 + np.linalg.norm(lv.dx) + np.linalg.norm(np.abs(lv.J)
                                                                     @ np.abs(reference.dq)))
                     for lv, a, b in zip(levels, result.levels, reference.levels, strict=True)])


@dataclass
class FamilyRun:
    """The measured calls of one family.

    Attributes:
        family: The family.
        problems: Problems solved.
        times_ns: Wall time of every timed call [ns].
        cpu_ns: This thread's CPU time of the same calls [ns].
        core_ns: Wall time of the native core's call alone on the same problem, after each
            timed call (``_core.solve_hqp`` on the arguments the call gives it: the binding's
            conversions, the cascade, the packed result) [ns].
        cascade_ns: Wall time of the cascade alone, timed in C++ after each core call
            (``_core.time_hqp``: no argument conversion, no result) [ns].
        worst_gap: Largest ``|gap|`` of any level against the reference.
        below: Largest amount by which a level beat the reference (a reference defect).
        fallbacks: Problems the native core handed to the QP back-ends (its active set hit
            its iteration cap on a level).
        errors: Problems on which an executor raised, as ``"executor: message"``.
    """

    family: Family
    problems: int = 0
    times_ns: list[int] = field(default_factory=list)
    cpu_ns: list[int] = field(default_factory=list)
    core_ns: list[int] = field(default_factory=list)
    cascade_ns: list[int] = field(default_factory=list)
    worst_gap: float = 0.0
    below: float = 0.0
    fallbacks: int = 0
    errors: list[str] = field(default_factory=list)

    def stat(self, name: str, clock: str = "wall") -> float:
        """``median`` or ``p95`` of the call time [µs].

        Args:
            name: The statistic.
            clock: ``"wall"``, ``"cpu"`` (this thread's CPU time), ``"core"`` (the core's
                call alone) or ``"cascade"`` (the cascade alone).
        """
        data = {"wall": self.times_ns, "cpu": self.cpu_ns, "core": self.core_ns,
                "cascade": self.cascade_ns}[clock]
        return stat_us(data, name)


def run_family(family: Family, count: int, repeats: int, seed: int) -> FamilyRun:
    """Solve ``count`` seeded problems of ``family``; time each ``repeats`` times.

    The exactness is checked once per problem against the reference executor (untimed).
    """
    rng = np.random.default_rng(seed)
    run = FamilyRun(family)
    problems = [random_hierarchy(rng, family) for _ in range(count)]
    timed = []
    for levels in problems:
        run.problems += 1
        try:
            result = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0)
        except HqpError as exc:
            run.errors.append(f"native: {exc}")
            continue
        timed.append(levels)
        run.fallbacks += "QP back-ends" in result.executor
        try:
            reference = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0,
                                         executor="reference")
        except HqpError as exc:
            run.errors.append(f"reference: {exc}")
            continue
        gaps = level_gaps(levels, result, reference)
        run.worst_gap = max(run.worst_gap, float(np.abs(gaps).max()))
        run.below = max(run.below, float(-gaps.min()))
    # The core's arguments of each call, as the call hands them over (built untimed).
    arguments = [_hqp_arguments(hqp.StepProblem.from_levels(levels)) for levels in timed]
    cold = (NO_WARM_START.working, NO_WARM_START.lengths, 0.0, TOLERANCES)
    with gc_off():
        for _ in range(repeats):
            # Three passes over the problems, so that each timed call follows another
            # problem's (the same caches for the three).
            for levels in timed:
                t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
                hqp.solve_levels(levels, scheme="hqp", null_damping=0.0)
                c1, t1 = time.thread_time_ns(), time.perf_counter_ns()
                run.times_ns.append(t1 - t0)
                run.cpu_ns.append(c1 - c0)
            for args in arguments:
                t0 = time.perf_counter_ns()
                _core.solve_hqp(*args, *cold)
                run.core_ns.append(time.perf_counter_ns() - t0)
            run.cascade_ns += [int(_core.time_hqp(*args, *cold, 1)[0]) for args in arguments]
    return run


HEADER = ["family", "n", "levels (+ x = 0)", "rows per level", "problems", "median µs",
          "p95 µs", "CPU median µs", "CPU p95 µs", "max gap to the reference",
          "native → back-ends", "errors", "published"]

SPLIT_HEADER = ["family", "whole call µs", "core call alone µs", "cascade alone µs",
                "Python µs", "binding µs", "cascade share", "published", "cascade ÷ published"]
"""Where a call's time goes: medians of the three timed calls, Python = whole − core call,
binding = core call − cascade (differences of medians)."""

_PUBLISHED_US = {"small": 11.0, "large": 163.0}
"""hlq's published times of the families that have one [µs] (:data:`FAMILIES`)."""


def _rows(runs: Sequence[FamilyRun]) -> list[list[str]]:
    rows = []
    for r in runs:
        f = r.family
        rows.append([f.name, f"{f.cols[0]}–{f.cols[1]}", f"{f.levels[0]}–{f.levels[1]}",
                     f"{f.rows[0]}–{f.rows[1]}", str(r.problems)]
                    + [f"{r.stat(s, c):.1f}" for c in ("wall", "cpu") for s in ("median", "p95")]
                    + [f"{r.worst_gap:.1e}", str(r.fallbacks), str(len(r.errors)),
                       f.published or "—"])
    return rows


def _split_rows(runs: Sequence[FamilyRun]) -> list[list[str]]:
    rows = []
    for r in runs:
        whole, core, cascade = (r.stat("median", c) for c in ("wall", "core", "cascade"))
        published = _PUBLISHED_US.get(r.family.name)
        rows.append([r.family.name, f"{whole:.1f}", f"{core:.1f}", f"{cascade:.1f}",
                     f"{whole - core:.1f}", f"{core - cascade:.1f}", f"{cascade / whole:.0%}",
                     "—" if published is None else f"hlq {published:g} µs",
                     "—" if published is None else f"{cascade / published:.1f}×"])
    return rows


def report_lines(runs: Sequence[FamilyRun], command: str) -> list[str]:
    """The section's markdown lines (empty when it did not run)."""
    if not runs:
        return []
    lines = ["## General hierarchies as matrices (`hqp.solve_levels`)", "",
             f"Generated by `{command}`. Seeded random hierarchies after hlq's generator "
             "(rows `lower ≤ a x ≤ upper`, unit norm, 30 % equalities, at least one inequality "
             "row per level, a final `x = 0` level; `hqp_benchmarks.speed.hierarchies`), no "
             "joint bounds, solved by `hqp.solve_levels(levels, scheme=\"hqp\", "
             "null_damping=0)` on the native executor: the whole call, validation and reports "
             "included, each problem timed once per repeat, the collector off. *max gap*: the "
             "largest `|r − r_ref|` of any level against the reference executor "
             "(`executor=\"reference\"`, the exact numpy solver), relative to "
             "`1 + ‖δX‖ + ‖ |J| |δq| ‖` (the size of the terms the residual is made of: an "
             "ill-conditioned level's optimum can lie 1e6 from 0). *native → back-ends*: "
             "problems on which the native core's active set hit its iteration cap and handed "
             "the step to the QP back-end chain (not exact); *errors*: problems an executor "
             "raised on (left out of the times). The published times were measured on "
             "another machine, cold, setup included (peers.md).", ""]
    lines += table(HEADER, _rows(runs)) + [""]
    lines += ["Where the time goes. After each timed call the same problem is solved by the "
              "native core's binding alone (`_core.solve_hqp` on the arguments the call hands "
              "it: argument conversion, the cascade, the packed result) and then by the "
              "cascade alone, timed in C++ (`_core.time_hqp`: the problem built once, no "
              "conversion, no result). Medians of wall times; *Python* = whole call − core "
              "call (validation, stacking, dispatch, the deferred result), *binding* = core "
              "call − cascade. *cascade ÷ published*: how far the cascade alone is from "
              "the published time of the family, which no Python or binding work can close.",
              ""]
    lines += table(SPLIT_HEADER, _split_rows(runs)) + [""]
    errors = [f"- {r.family.name}: {e}" for r in runs for e in r.errors[:3]]
    if errors:
        lines += ["Errors (the first three per family):", ""] + errors + [""]
    return lines


def write_csv_file(path, runs: Sequence[FamilyRun]) -> None:
    """The section's numbers as CSV."""
    write_csv(frame(HEADER, _rows(runs)), path)
