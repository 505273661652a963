"""Table rows and verdicts shared by the markdown report and the console."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .problems import ARM
from .profile import PHASES, REST, Profile
from .solvers import PINK_DAQP, PINK_PROXQP, PLACO_REFERENCE
from .timing import Case

HQP_TARGETS = {
    "manikin": 1.0,
    "manikin, orientation swing ×3": 1.2,
    "6": 2.0,
    ARM: 1.0,
    "Talos, standing": 1.0,
    "Talos, standing, no self-collision": 1.5,
}
"""The hqp step's target, as a ratio of medians to placo's, per case (a main case by its
name, the level study's case by its number of levels, the standing humanoid with and
without the collision rows)."""

PINK_SPEEDUP = {"manikin": 8.0}
"""pink's median step over hqp's, at least, per case."""


def fmt(x: float, digits: int = 1) -> str:
    """``x`` with ``digits`` decimals and thousands separators; a dash if not finite."""
    return "—" if not np.isfinite(x) else f"{x:,.{digits}f}"


def ratio(a: float, b: float) -> float:
    """``a / b``, nan unless both are finite and ``b > 0``."""
    return a / b if np.isfinite(a) and np.isfinite(b) and b > 0 else float("nan")


def refs(case: Case) -> dict[str, float]:
    """Median steps of the reference solvers (placo, pink) in ``case`` [µs]."""
    return {k: case.median(k) for k in (PLACO_REFERENCE, PINK_DAQP, PINK_PROXQP)}


MAIN_HEADER = ["solver", "median µs", "p95 µs", "min µs", "max µs", "CPU median µs",
               "CPU p95 µs", "× placo", "× pink daqp", "× pink proxqp", "QP steps %",
               "back-end %", "pos err mm", "ori err °", "gaze err °", "limit viol. °", "status"]


def main_rows(case: Case) -> list[list[str]]:
    """The main table's rows for one case (markdown cells, :data:`MAIN_HEADER`)."""
    ref = refs(case)
    rows = []
    for t in case.timings.values():
        med = t.stat("median")
        rows.append([
            t.label, fmt(med), fmt(t.stat("p95")), fmt(t.stat("min")), fmt(t.stat("max"), 0),
            fmt(t.stat("median", "cpu")), fmt(t.stat("p95", "cpu")),
            fmt(ratio(med, ref[PLACO_REFERENCE]), 2), fmt(ratio(med, ref[PINK_DAQP]), 2),
            fmt(ratio(med, ref[PINK_PROXQP]), 2), fmt(100.0 * t.qp_fraction, 0),
            fmt(100.0 * t.backend_fraction, 0), fmt(t.error(0), 2), fmt(t.error(1), 2),
            fmt(t.error(2), 2), fmt(t.error(3), 2),
            t.status if t.status != "ok" else f"ok ({len(t.times_ns)} steps)",
        ])
    return rows


Verdict = tuple[str, float, float, bool | None]
"""(statement, median ratio, p95 ratio, met or None when a solver is missing)."""


def _verdict(case: Case, text: str, a: str, b: str, limit: float, at_most: bool) -> Verdict:
    """Whether ``a``'s step over ``b``'s (medians) is at most (else at least) ``limit``."""
    ta, tb = case.timings.get(a), case.timings.get(b)
    ran = ta is not None and tb is not None and ta.ok and tb.ok
    r, r95 = ((ratio(ta.stat(s), tb.stat(s)) if ran else float("nan")) for s in ("median", "p95"))
    return text, r, r95, None if not np.isfinite(r) else bool(r <= limit if at_most
                                                              else r >= limit)


def verdicts(case: Case) -> list[Verdict]:
    """The speed targets on a main case or the level study's six-level case."""
    out = []
    limit = HQP_TARGETS.get(case.name)
    if limit is not None:
        out.append(_verdict(case, f"`hqp` step ≤ {limit:g}× placo's", "hqp", PLACO_REFERENCE,
                            limit, True))
    speedup = PINK_SPEEDUP.get(case.name)
    if speedup is not None:
        out += [_verdict(case, f"{pink} step ≥ {speedup:g}× hqp's (ratio pink / hqp)", pink,
                         "hqp", speedup, False) for pink in (PINK_DAQP, PINK_PROXQP)]
    return out


def humanoid_verdicts(case: Case) -> list[Verdict]:
    """The standing humanoid's targets: hqp against placo, with and without collision rows."""
    return [_verdict(case, f"`{a}` step ≤ {HQP_TARGETS[name]:g}× `{b}`'s", a, b,
                     HQP_TARGETS[name], True)
            for a, b, name in (("hqp", "placo", "Talos, standing"),
                               ("hqp, no self_collision", "placo, no self-collision",
                                "Talos, standing, no self-collision"))]


def verdict_lines(case: Case, humanoid: bool = False) -> list[str]:
    """Markdown bullets of :func:`verdicts` (``humanoid``: of :func:`humanoid_verdicts`)."""
    lines = []
    for text, r, r95, met in (humanoid_verdicts(case) if humanoid else verdicts(case)):
        state = ("unknown (a solver is missing)" if met is None
                 else "**met**" if met else "**not met**")
        lines.append(f"- {text}: median ratio {fmt(r, 2)}, p95 ratio {fmt(r95, 2)} — {state}")
    return lines


SCALING_HEADER = ["nv", "task rows", "stack median / p95 µs", "hqp median / p95 µs",
                  "hqp QP steps %", "placo median / p95 µs", "stack × placo", "hqp × placo"]


def scaling_rows(cases: Sequence[Case]) -> list[list[str]]:
    """Rows of a scaling table (one per case; :data:`SCALING_HEADER` after the name)."""
    rows = []
    for case in cases:
        cells = [case.name, str(case.nv), str(case.rows)]
        for solver in ("stack", "hqp", "placo"):
            t = case.timings.get(solver)
            if t is None or not t.ok:
                cells.append("n/a" if t is None else t.status.split(":")[0])
            else:
                cells.append(f"{fmt(t.stat('median'))} / {fmt(t.stat('p95'))}")
            if solver == "hqp":
                cells.append(fmt(100.0 * t.qp_fraction, 0) if t is not None else "—")
        placo_med = case.median("placo")
        cells += [fmt(ratio(case.median(s), placo_med), 1) for s in ("stack", "hqp")]
        rows.append(cells)
    return rows


FLOOR_HEADER = ["case", "hqp CPU median µs", "floor: native step alone µs",
                "its first call µs", "cascade alone µs", "hqp ÷ floor", "hqp − floor µs",
                "placo median µs", "floor × placo"]


def floor_rows(cases: Sequence[Case]) -> list[list[str]]:
    """How far each case's hqp step is from its floor (:data:`FLOOR_HEADER`)."""
    rows = []
    for case in cases:
        floor, t = case.floor, case.timings.get("hqp")
        if floor is None or t is None:
            continue
        name = {"levels": f"{case.name} levels (manikin)",
                "dof": f"{case.name} (dof study)"}.get(case.section, case.name)
        if floor.reason:
            rows.append([name, fmt(t.stat("median", "cpu")), f"n/a: {floor.reason}", "", "",
                         "", "", fmt(case.median(PLACO_REFERENCE)), ""])
            continue
        ours, alone = t.stat("median", "cpu"), floor.median()
        placo_med = case.median(PLACO_REFERENCE)
        rows.append([name, fmt(ours), fmt(alone), fmt(floor.median("first")),
                     fmt(floor.median("cascade")),
                     fmt(ratio(ours, alone), 2), fmt(ours - alone), fmt(placo_med),
                     fmt(ratio(alone, placo_med), 2)])
    return rows


def failures(cases: Sequence[Case]) -> list[str]:
    """Markdown bullets of the rows that did not run."""
    return [f"- {c.name} | {t.label}: {t.status}" for c in cases for t in c.timings.values()
            if t.status != "ok"]


TRACKING_TOLERANCE = (5.0, 5.0, 5.0)
"""Mean position [mm], orientation [deg] and gaze [deg] errors above which a row is flagged."""


def tracking_warnings(cases: Sequence[Case]) -> list[str]:
    """Rows whose mean tracking error is large: their times are not of a tracking step."""
    out = []
    for c in cases:
        for t in c.timings.values():
            errs = [t.error(i) for i in range(3)]
            if any(np.isfinite(e) and e > tol for e, tol in zip(errs, TRACKING_TOLERANCE,
                                                                 strict=True)):
                out.append(f"- {c.name} | {t.label}: mean errors {fmt(errs[0], 2)} mm, "
                           f"{fmt(errs[1], 2)}°, gaze {fmt(errs[2], 2)}° (largest limit "
                           f"violation {fmt(t.error(3), 2)}°)")
    return out


TIMED_STEP = "total: mean step with the timer on"
PLAIN_STEP = "mean step, timer off"


def phase_rows(profiles: Sequence[Profile], shares: bool = False) -> list[list[str]]:
    """Rows of the phase table: meaning, then µs per step of each profile.

    Args:
        profiles: The profiles, one column each.
        shares: Also one column per profile with each row's share of the
            mean step with the timer on [%].
    """
    def row(text: str, values: Sequence[float], share: Sequence[str] | None = None) -> list[str]:
        cells = [text] + [fmt(v) for v in values]
        if shares:
            cells += share if share is not None else [
                fmt(100.0 * v / p.timed_mean, 0) if p.timed_mean > 0 else "—"
                for v, p in zip(values, profiles, strict=True)]
        return cells

    blank = ["" for _ in profiles]
    rows = [row(text, [p.phases.get(key, 0.0) for p in profiles]) for key, text in PHASES]
    rows.append(row(REST, [p.rest for p in profiles]))
    rows.append(row(TIMED_STEP, [p.timed_mean for p in profiles], ["100" for _ in profiles]))
    rows.append(row(PLAIN_STEP, [p.plain_mean for p in profiles], blank))
    qp = ["steps in which a QP ran"] + [f"{100 * p.qp_fraction:.0f} %" for p in profiles]
    rows.append(qp + (blank if shares else []))
    backend = (["steps in which the QP back-end was called"]
               + [f"{100 * p.backend_fraction:.0f} %" for p in profiles])
    rows.append(backend + (blank if shares else []))
    return rows
