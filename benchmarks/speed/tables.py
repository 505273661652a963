"""Table rows and verdicts shared by the markdown report and the console."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .profile import PHASES, REST, Profile
from .solvers import PINK_DAQP, PINK_PROXQP, PLACO_REFERENCE
from .timing import Case

TARGETS = {
    "stack": 4.0,  # stack's median step <= 4x placo's
    "hqp": 6.0,  # hqp's median step <= 6x placo's
    "pink_speedup": 2.0,  # pink's median step >= 2x hqp's
}
"""Issue 5's speed targets (ratios of median steps)."""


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


def verdicts(case: Case) -> list[tuple[str, float, float, bool | None]]:
    """Issue 5's targets on one case: (statement, median ratio, p95 ratio, met or None)."""
    def get(label: str, stat: str) -> float:
        t = case.timings.get(label)
        return t.stat(stat) if t is not None and t.ok else float("nan")

    out = []
    for label in ("stack", "hqp"):
        limit = TARGETS[label]
        r = ratio(get(label, "median"), get(PLACO_REFERENCE, "median"))
        r95 = ratio(get(label, "p95"), get(PLACO_REFERENCE, "p95"))
        out.append((f"`{label}` step ≤ {limit:g}× placo's", r, r95,
                    None if not np.isfinite(r) else bool(r <= limit)))
    for pink_label in (PINK_DAQP, PINK_PROXQP):
        r = ratio(get(pink_label, "median"), get("hqp", "median"))
        r95 = ratio(get(pink_label, "p95"), get("hqp", "p95"))
        out.append((f"`hqp` (3 strict levels) ≥ {TARGETS['pink_speedup']:g}× faster than "
                    f"{pink_label} (ratio pink / hqp)", r, r95,
                    None if not np.isfinite(r) else bool(r >= TARGETS["pink_speedup"])))
    return out


def verdict_lines(case: Case) -> list[str]:
    """Markdown bullets of :func:`verdicts`."""
    lines = []
    for text, r, r95, met in verdicts(case):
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
