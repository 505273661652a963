"""``report.md``: our numbers beside the paper's, section by section.

Every section heading is always written, so the report's structure does not
depend on which runs succeeded (missing values are shown as "—" and the
reason is given under "Failures and unavailable runs"). The prose is kept as
templates (:func:`_paragraphs`), the tables as rows of preformatted cells
(:func:`hqp_benchmarks.common.tables.table`).
"""

from __future__ import annotations

import datetime
import math
import os
import platform
from functools import partial

import numpy as np

import hqp
import hqp.human
import hqp.human.geometry
import hqp.human.metrics
import hqp.human.simulate

from ..common.machine import versions
from ..common.tables import DASH, number, percent, table
from . import published
from .outcome import (
    Experiment,
    end_error,
    filter_activity,
    fit_inputs,
    level_spectrum,
    movement_metrics,
    movement_window,
    sequence_rows,
    settle_phases,
    start_steps,
)
from .runs import order_code

#: Section headings, in order (tests check that each one is present).
SECTIONS = (
    "## Status",
    "## Setup",
    "## Table II analogue: E→A",
    "## Table III analogue: D→F",
    "## Distance to Tables II–III",
    "## The paper's qualitative patterns",
    "## LI and DI of every movement",
    "## Settle phases",
    "## Table VII analogue: start step of each movement",
    "## Singular values",
    "## Filter activity",
    "## Joint-limit violations",
    "## Failures and unavailable runs",
    "## Figures",
    "## Animations",
    "## Data",
    "## Environment",
)

#: Tolerance of the paper's "≈" and "=" between two cases: the values agree when
#: they differ by at most PATTERN_REL of the larger or PATTERN_ABS (0.1 point).
PATTERN_REL, PATTERN_ABS = 0.15, 0.001


def _paragraphs(template: str, **values: object) -> list[str]:
    """The template's paragraphs (blank-line separated), each on one line, then formatted."""
    return [" ".join(p.split()).format(**values) for p in template.strip().split("\n\n")]


def _moves(exp: Experiment) -> list[str]:
    """The movements of the sequence run, ``"E→B"``, ..."""
    return [f"{a}→{b}" for a, b in zip(exp.sequence[:-1], exp.sequence[1:], strict=True)]


def _status_cell(r) -> str:
    """The cell of a run without a value: why it has none."""
    return r.status if r.status in ("unavailable", "failed") else "not run"


def _label(r) -> str:
    """The run's label, with its status when it did not complete."""
    return r.spec.label + ("" if r.status == "ok" else f" ({r.status})")


def _end_error(end: tuple[float, float]) -> str:
    """TCP and orientation error to the target at the end of a movement."""
    return f"{1000 * end[0]:.1f} mm, {math.degrees(end[1]):.1f}°"


# ------------------------------------------------------------------ the text
_INTRO = """
Mode **{mode}**{mode_text}. Command: `{command}`. Generated {now}; run time {elapsed:.1f} s.

Percentages are LI = D_max / LT and DI = dr_max / DT (paper eq. 8) of the simulated hand path,
each movement taken from its first state to the state its last trajectory step reached: the
settle phase that follows is excluded (it is reported apart, under Settle phases); dr_max, the
largest angle to the geodesic, is given in degrees beside each DI. The paper's values are
transcribed from its Tables II, III and VII and §V.B; the filters' origin (which fit, to which
values) is stated under Setup.
"""

_SETUP = """
- Manikin: `hqp.human.manikin(stature=1.75)`, {nv} dof, seated, pelvis fixed; every run starts
at `hqp.human.rest_configuration` (upper arms 0.2 rad forward, forearms horizontal, palms half
down).

- Table plane: the paper's (X, Y) [cm] maps to world `({pl.origin[0]:.2f}, {pl.origin[1]:.2f},
{pl.height:.2f}) + (Y, -X, 0)/100` m (paper frame rotated by {pl.yaw:g}° about the vertical): X
to the subject's right, Y away from the subject; world x forward, y left, z up, origin at the
hip-centre midpoint on the seat. E (0, 0) is {front:.0f} cm in front of the hips and {right:.0f}
cm right of the midline; the TCP plane is {up:.0f} cm above the hip centres.

- Hand orientation at yaw θ: palm down, fingers (hand x) horizontal at θ from straight ahead
(counter-clockwise seen from above), rolled {sc.hand.tilt:g}° thumb-up about the finger axis:
R(θ) = Rz(θ) Rx(π) Rx({sc.hand.tilt:g}°). The orientation task drives frame `right_hand`, the
translation task the TCP `right_palm`.

- Gaze: frame `head`, `look_at` mode (3 rows), sight axis tilted {sc.gaze_depression:g}° below
the head's x axis (eyes looking down in the head); it moves to each movement's target during the
first {lead:.0f} % of the movement (minimum jerk) and stays there.

- Trajectories: straight TCP line and SO(3) geodesic of the hand orientation on one
`{st.time_law}` time law; duration {st.steps_per_cm:g} step(s) per cm of straight line (Table
VII); the first movement (rest → {first}) takes {first_steps} steps. Each step sets every target
to the next sample (gain 1). After each movement a settle phase holds the end targets until
every task error is below {st.settle_tolerance:g} (m, rad), at most {st.settle_max_steps} steps.
dt = {st.dt:g} s (labels only).

- Null space: posture attraction to the rest posture with gain {st.posture_gain:g}
(`PostureAttraction` P z for stack and global; a lowest-priority posture task for hqp and
placo). Metric W: {metric}.
"""

_ORIGINS = {
    "paper": """These are the `paper` settings (`benchmarks/settings/paper.json`, the default):
        filters fitted to the paper's *simulated* Tables II–III (stack, cases 1–4, E→A and D→F)
        with thresholds that leave σ1 of each filtered level undamped in most steps (`python -m
        hqp_benchmarks calibrate --target paper`, see `calibration_paper.md`); the paper does not
        publish its thresholds. The fit toward the *captured* LI/DI is `--settings capture`
        (`calibration.md`).""",
    "capture": """These are the `capture` settings (`benchmarks/settings/capture.json`): filters
        fitted toward the captured LI/DI of E→A and D→F (hqp, case 2; `calibrate --target
        capture`, see `calibration.md`).""",
}

#: The paragraph under each heading that has one before its first table.
_LEADS = {
    "## Table II analogue: E→A": """
        The paper's simulated values are for its stack of tasks; they are shown beside both our
        `stack` and `hqp` runs of the same order (hqp = stack plus joint limits). The paper gives
        no values for the global scheme or placo.""",
    "## Distance to Tables II–III": """
        Relative error (ours − paper) / paper of each value the paper tabulates (its stack of
        tasks, cases 1–4), for our stack and hqp runs, and the relative RMS over the 16 values. d
        is the objective of `calibrate --target paper` evaluated on these runs (RMS², plus the
        end-of-movement and always-on-filter penalties, under a square root; its activity term
        here covers the whole sequence).""",
    "## The paper's qualitative patterns": """
        Checked on our stack runs (the paper's scheme) and hqp runs. Two values "agree" (≈, =)
        when they differ by at most {rel:.0f} % of the larger or {abs:.1f} percentage point; the
        paper's own cases 1 and 2 differ by 1 % (E→A LI 1.62 / 1.60 %), its cases 3 and 4 not at
        all.""",
    "## LI and DI of every movement": """
        LI / DI (dr_max) per movement, settle phases excluded; DI is undefined (n/a) where the
        target orientations coincide (E→B and F→C, θ unchanged), however far the recorded ends
        differ by lag.""",
    "## Settle phases": """
        After each movement the end targets are held until every task error is at most
        {st.settle_tolerance:g} (m, rad), for at most {st.settle_max_steps} steps. Cells: settle
        steps used; **cap** when the phase used all of its steps (the last column names the task
        furthest above the tolerance when it stopped). These steps are excluded from LI/DI and
        from Table VII.""",
    "## Table VII analogue: start step of each movement": """
        Steps counted from 1 like the paper; step 1 is the rest posture, the first movement (rest
        → {first}) comes before E→B. Durations are {st.steps_per_cm:g} step/cm; only trajectory
        steps are counted (the settle steps, listed under Settle phases, are left out), as in the
        paper's simulation.""",
    "## Singular values": """
        Over the sequence (the first movement from rest excluded). Units: translation rows in
        m/rad, orientation and gaze rows in rad/rad (or direction cosines per rad).

        ### Global Jacobian (translation, orientation and gaze stacked: 9 values)

        The paper (Table VI) sees three groups of three for captured and simulated motion: about
        2.1 (2.4, 2.1, 1.9), 1.3 (1.4, 1.3, 1.1) and 0.4 (0.5, 0.4, 0.3).""",
    "## Filter activity": """
        Share of trajectory steps (over the sequence, the first movement from rest and the settle
        steps excluded) at which each level's filter damps each direction (α² > 0, i.e. σ_p <
        ε): σ1 / σ2 / σ3 of the level. Filters: translation {t}, orientation {o}, gaze {g}. A
        filter that acts only near its threshold leaves σ1 undamped in most steps; 100 % on σ1
        means the threshold sits above every singular value of its level. (placo has no
        singular-value filter; the global scheme's single filter on the 9 stacked rows is not a
        level filter and is not listed.)""",
    "## Joint-limit violations": """
        Configurations beyond a joint limit by more than 1e-9 rad, over the whole run (hqp keeps
        every joint inside by construction; stack, global and placo may not).""",
}

_SETTLE_CAP = """
Why phases hit the cap (investigated, not a bug of the settle loop): a settle step removes a
direction's remaining error only in the ratio σ²/(σ² + α²), so a damped direction keeps α²/(σ² +
α²) of it per step. With the former defaults (ε_O = 2.5 above every orientation singular value,
λ_O = 3.5) that was about one half on every orientation direction at every step: the
orientation lagged 1–10° behind its trajectory at each movement's end and every phase hit the
cap. Measured with the `paper` filters (the numbers in this paragraph are for them): the phases
of cases 1–2 end in 0–4 steps (F→C: 9); in cases 3–4 the translation level is last and its σ3
(≈ 0.3) stays below ε_T, so the translation error falls by only ≈ 10 % per step (hqp-4, rest→E:
29 → 11 mm in 10 steps). The posture attraction, tested apart, is a minor part: with its gain at
0 stack-3 still caps 4 of its 8 phases. global (one filter on all 9 rows) lags the same way;
placo does not meet the gaze after B→D and rest→E. The settle steps are left out of LI/DI and
Table VII, so the cap no longer shifts either.
"""

_FIT_LIMITS = """
What limits the fit: a filter bends a movement only where a singular value of its level falls
below the threshold, and one threshold per level serves all four cases. The level singular
values during the two movements (stack, min–max over the trajectory window) beside ε_T =
{st.translation.threshold:.3g} and ε_O = {st.orientation.threshold:.3g}:
"""

_FIT_OVERLAP = """
Where the cases' ranges overlap (e.g. translation σ3 of cases 1–2 and σ1 of cases 3–4), a
threshold high enough to bend the path of one case damps every direction of the same level in
another, which the fit's always-on penalty forbids; the paper's flat pattern (cases 1 ≈ 2, 3 =
4) also needs the gaze to leave the translation level's singular values unchanged; ours does not
(case 2's translation σ sit below case 1's in the table: the gaze task above it shares the trunk
joints with the arm).

Median |relative error| over the 16 values: {medians} (goal ≤ 20 %). What the paper does not
give, each of which moves these numbers: (1) the body: a "23 dof virtual human upper-body" with
no stature, segment lengths, joint axes or limits, so the paper's stature cannot be tried (our
manikin: 1.75 m, de Leva proportions, AAOS ranges) and the scaled manikin of the capture's
participant is another person; (2) the filters: α_i² "switch from zero to a non-null value when
σ_i is under a given threshold", but no threshold, damping value or profile is stated (ours are
fitted: ε_T {st.translation.threshold:.3g}, ε_O {st.orientation.threshold:.3g}), nor whether the
thresholds differ between the four cases (the text allows translation and orientation
thresholds to differ, "by tuning the thresholds"; a fit per case has 8 parameters for 16 values
and was not run here); the singular values it quotes (translation 0.32–1.1 in case 2, 0.27–0.6
in case 3; rotation 0.75–2.0 and 1.3–2.3) have no stated units or Jacobian scaling, and ours lie
inside them (table above), so they do not pin the thresholds; (3) the sequence: the targets A–F
and the hand orientations have no coordinates, Table VII gives the movements' start samples
(simulated E→A at 215, A→F at 255) without the sample period or the time law; (4) its own
Tables: cases 1 and 2 differ by 1 % and cases 3 and 4 not at all, which a stack whose gaze
shares the trunk with the arm does not produce (above). With the body, the filter values and
the targets unstated, the remaining distance cannot be assigned to the scheme: it is the
reconstruction's.
"""

_FIGURE_TEXT = {
    "hand_paths": "TCP path in the table plane per run, straight segments dashed "
                  "(paper Fig. 2 / Table IV)",
    "global_singular_values": "the 9 global singular values over the sequence (Table VI)",
    "level_singular_values": "translation and orientation level singular values, stack cases "
                             "2 and 3 (Tables VIII–IX)",
    "orientation_E-A": "E→A hand yaw / pitch / roll against the geodesic",
    "orientation_D-F": "D→F hand yaw / pitch / roll against the geodesic",
    "li_di": "LI and DI of E→A and D→F per run, with the captured value and the paper's stack "
             "range",
}

_ANIMATIONS = """
Self-contained meshcat HTML files (viewer script embedded, no server, open offline in a WebGL
browser); each scheme's runs play side by side, 1.2 m apart along the world −y axis, with the
points, straight segments, table and the recorded TCP path.
"""

_DATA = """
Every run's per-step recording, loadable with `hqp.human.simulate.Recording.load(path)` (arrays:
time, q, dq, hand_position, hand_rotation, gaze_point, residuals, level_singular_values,
level_damping, active_bounds, global_singular_values, manipulability, movement, ...). The
settings used are in `settings.json`.
"""


def _text(template: str, **values: object) -> list[str]:
    """:func:`_paragraphs` with a blank line between two paragraphs."""
    out: list[str] = []
    for p in _paragraphs(template, **values):
        out += [p, ""]
    return out[:-1]


# ------------------------------------------------------------------ the report
def render(exp: Experiment) -> str:
    """The whole report as Markdown text."""
    st = exp.settings
    lines = ["# hqp benchmark: the experiment of Datas, Chiron & Fourquet (ICARCV 2012)", ""]
    lines += _text(_INTRO, mode=exp.mode, elapsed=exp.elapsed,
                   mode_text=(" (only rest → E and E→A; D→F and the rest of the sequence are "
                              "not run)" if exp.mode == "quick" else " (the full sequence (7))"),
                   command=exp.command or "python -m hqp_benchmarks",
                   now=datetime.datetime.now().astimezone().isoformat(timespec="seconds"))
    values = {"st": st, "first": exp.sequence[0], "rel": 100 * PATTERN_REL,
              "abs": 100 * PATTERN_ABS, "t": st.translation.describe(),
              "o": st.orientation.describe(), "g": st.gaze.describe()}
    sections = (_status, _setup, partial(_deviation_table, move="E→A"),
                partial(_deviation_table, move="D→F"), _distance, _patterns, _all_movements,
                _settle, _table_vii, _singular_values, _activity, _violations, _failures,
                _figures, _animations, _data, _environment)
    lines.append("")
    for heading, section in zip(SECTIONS, sections, strict=True):
        lead = _text(_LEADS[heading], **values) + [""] if heading in _LEADS else []
        lines += [heading, "", *lead, *section(exp), ""]
    return "\n".join(lines)


def _status(exp: Experiment) -> list[str]:
    ok = [r for r in exp.results if r.status == "ok"]
    out = [f"{len(ok)} of {len(exp.results)} runs completed"
           + (f", {len(exp.failed)} failed" if exp.failed else "")
           + (f", {len(exp.unavailable)} unavailable" if exp.unavailable else "") + "."]
    for r in exp.failed:
        where = f" in movement {r.movement} at row {r.row}" if r.movement else ""
        out.append(f"- **{r.spec.label} failed**{where}: {r.error}")
    out += [f"- **{r.spec.label} unavailable**: {r.error}" for r in exp.unavailable]
    return out + [f"- **problem**: {p}" for p in exp.problems]


def _setup(exp: Experiment) -> list[str]:
    sc, st, pl = exp.scenario, exp.settings, exp.scenario.placement
    out = _paragraphs(
        _SETUP, nv=exp.robot.nv, pl=pl, sc=sc, st=st, front=100 * pl.origin[0],
        right=-100 * pl.origin[1], up=100 * pl.height, lead=100 * st.gaze_lead,
        first=exp.sequence[0], metric="identity" if st.metric is None else st.metric,
        first_steps=st.first_steps if st.first_steps is not None else "steps-per-cm")
    out += ["", "Thresholds and filters used (continuous profile α² = λ_max² (1 − (σ/ε)²) below "
            "ε):", ""]
    out += table(["level / scheme", "filter"], [
        ["translation level (stack, hqp, placo)", st.translation.describe()],
        ["orientation level (stack, hqp, placo)", st.orientation.describe()],
        ["gaze level (stack, hqp, placo)", st.gaze.describe()],
        ["global scheme (all 9 rows)", st.global_filter.describe()],
        ["hqp joint-limit gain k_lim", f"{st.limit_gain:g}"],
    ])
    source = exp.settings_source or "paper"
    origin = _ORIGINS.get(source, f"These settings were read from `{source}`.")
    out += ["", " ".join(origin.split()), "",
            "Reachability of the points (static pose, hqp with joint limits, from rest):", ""]
    rows = []
    for p in exp.reach:
        w = sc.waypoint(p.name).position
        rows.append([p.name, f"({w[0]:.3f}, {w[1]:.3f}, {w[2]:.3f})",
                     "yes" if p.reached else "**no**", f"{1000 * p.position_error:.2f} mm",
                     f"{math.degrees(p.orientation_error):.2f}°", f"{p.gaze_error:.3f}",
                     f"{100 * p.margin:.1f} %", ", ".join(p.at_limits) or DASH])
    out += table(["point", "world TCP [m]", "reached", "TCP error", "orientation error",
                  "gaze error", "min joint margin", "joints within 2 % of a limit"], rows)
    return out + (["", f"**Unreachable placement:** {exp.reach_error}"] if exp.reach_error else [])


def _deviation_table(exp: Experiment, move: str) -> list[str]:
    """Tables II and III: LI and DI of one movement per run beside the paper's."""
    cap = published.CAPTURED[move]
    rows = [["captured, 8 subjects (paper)", DASH, percent(cap[0]), DASH, percent(cap[1]), DASH,
             DASH, DASH]]
    for r in exp.results:
        case, scheme = r.spec.case, r.spec.scheme
        sim = published.STACK_SIMULATED.get(case, {}).get(move) if (
            case is not None and scheme in ("stack", "hqp")) else None
        d = (movement_metrics(r.recording, move)
             if r.status == "ok" and r.recording is not None else None)
        order = ("(no priorities)" if scheme == "global" else
                 order_code(case) if case else DASH)
        rows.append([r.spec.label, order, percent(sim[0]) if sim else DASH,
                     percent(d.li) if d else _status_cell(r),
                     percent(sim[1]) if sim else DASH,
                     percent(d.di) if d else _status_cell(r),
                     f"{math.degrees(d.dr_max):.2f}°" if d else DASH,
                     _end_error(end_error(r.recording, exp.scenario, move)) if d else DASH])
    return table(["run", "order", "LI paper (sim.)", "LI ours", "DI paper (sim.)", "DI ours",
                  "dr_max ours", "end error (ours, after settling)"], rows)


def _all_movements(exp: Experiment) -> list[str]:
    moves = _moves(exp)
    rows = []
    for r in exp.results:
        cells = [r.spec.label]
        for m in moves:
            done = r.status == "ok" or (r.movement in moves
                                        and moves.index(m) < moves.index(r.movement))
            d = movement_metrics(r.recording, m) if (r.recording is not None and done) else None
            if d is None:
                cells.append(_status_cell(r))
                continue
            a, b = m.split("→")
            same = exp.scenario.points[a][2] == exp.scenario.points[b][2]
            di = ("n/a" if same or not np.isfinite(d.di)
                  else f"{percent(d.di, 1)} ({math.degrees(d.dr_max):.1f}°)")
            cells.append(f"{percent(d.li, 1)} / {di}")
        rows.append(cells)
    return table(["run"] + moves, rows)


def _table_vii(exp: Experiment) -> list[str]:
    names = list(published.MOVEMENTS) + ["end"]
    rows = [["captured (paper)"] + [str(published.START_STEPS_CAPTURED[n]) for n in names],
            ["simulated (paper)"] + [str(published.START_STEPS_SIMULATED[n]) for n in names]]
    for r in exp.results:
        if r.recording is None:
            rows.append([r.spec.label] + [_status_cell(r)] * len(names))
            continue
        starts = start_steps(r.recording)
        rows.append([_label(r)] + [DASH if (n == "end" and r.status != "ok") or n not in starts
                                   else str(starts[n]) for n in names])
    return table(["situation"] + names, rows)


def _settle(exp: Experiment) -> list[str]:
    st = exp.settings
    names = [f"rest→{exp.sequence[0]}"] + _moves(exp)
    rows, capped, total = [], 0, 0
    for r in exp.results:
        rec = r.recording
        if rec is None:
            continue
        used = settle_phases(rec)
        cells, worst = [r.spec.label], (0.0, "", "")
        for n in names:
            if n not in used:
                cells.append(DASH)
                continue
            hit = used[n] >= st.settle_max_steps > 0
            capped += hit
            total += 1
            cells.append(f"{used[n]}" + (" **cap**" if hit else ""))
            if hit:
                m = rec.movement_names.index(n)
                row = min(int(np.flatnonzero((rec.movement == m) & rec.settling
                                             & rec.applied)[-1]) + 1, len(rec) - 1)
                driven = [i for i, lab in enumerate(rec.task_labels) if lab != "posture"]
                err = rec.task_errors[row, driven] / st.settle_tolerance
                k = int(np.nanargmax(err))
                if err[k] > worst[0]:
                    worst = (float(err[k]), rec.task_labels[driven[k]], n)
        cells.append(f"{worst[1]} {worst[0]:.0f}× ({worst[2]})" if worst[1] else DASH)
        rows.append(cells)
    out = table(["run"] + names + ["largest error at a cap (× tolerance)"], rows)
    out += ["", f"{capped} of {total} settle phases used all of their {st.settle_max_steps} "
            "steps (\"hit the cap\").", ""]
    return out + _paragraphs(_SETTLE_CAP)


def _case_metrics(exp: Experiment, scheme: str) -> tuple[dict, dict, dict]:
    """:func:`~hqp_benchmarks.paper.outcome.fit_inputs` of a scheme's four cases, merged."""
    merged: tuple[dict, dict, dict] = ({}, {}, {})
    for case in published.CASES:
        rec = exp.recording(f"{scheme}-{case}")
        if rec is not None:
            for into, part in zip(merged, fit_inputs(rec, exp.scenario, f"{case} "),
                                  strict=True):
                into.update(part)
    return merged


def _distance(exp: Experiment) -> list[str]:
    from .calibrate import paper_distance, paper_terms

    rows, medians = [], {}
    for scheme in ("stack", "hqp"):
        metrics, ends, activity = _case_metrics(exp, scheme)
        rel = paper_terms(metrics)
        if not rel:
            continue
        medians[scheme] = float(np.median([abs(x) for p in rel.values() for x in p]))
        rms = math.sqrt(float(np.mean([x * x for p in rel.values() for x in p])))
        d = paper_distance(metrics, ends, activity)
        cells = [scheme] + [f"{e[0]:+.2f} / {e[1]:+.2f}" if (e := rel.get(f"{c} {m}")) else DASH
                            for c in published.CASES for m in ("E→A", "D→F")]
        rows.append(cells + [f"**{rms:.3f}**", number(d, 3)])
    header = ["scheme"] + [f"{c} {m} LI / DI" for c in published.CASES for m in ("E→A", "D→F")]
    out = table(header + ["RMS", "d"], rows) if rows else ["No stack or hqp case completed."]
    st = exp.settings
    out += ["", *_paragraphs(_FIT_LIMITS, st=st), ""]
    srows = []
    for case in published.CASES:
        rec = exp.recording(f"stack-{case}")
        for move in ("E→A", "D→F"):
            sl = movement_window(rec, move) if rec is not None else None
            if sl is None:
                continue
            cells = [f"{case} ({order_code(case)})", move]
            for level in ("translation", "orientation"):
                sv = rec.level_singular_values[sl, rec.level_index(level), :3]
                cells += [f"{np.nanmin(sv[:, 0]):.2f}–{np.nanmax(sv[:, 0]):.2f}",
                          f"{np.nanmin(sv[:, 2]):.2f}–{np.nanmax(sv[:, 2]):.2f}"]
            srows.append(cells)
    out += table(["case", "movement", "translation σ1", "translation σ3", "orientation σ1",
                  "orientation σ3"], srows) if srows else ["No stack run completed."]
    med = ", ".join(f"{k} {100 * v:.0f} %" for k, v in medians.items()) or DASH
    return out + [""] + _text(_FIT_OVERLAP, st=st, medians=med)


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= max(PATTERN_ABS, PATTERN_REL * max(abs(a), abs(b)))


def pattern_checks(exp: Experiment, scheme: str = "stack") -> list[tuple[str, bool | None, str]]:
    """The paper's qualitative patterns on our runs of one scheme.

    Returns:
        (pattern, holds (None when the runs are missing), the numbers) per pattern.
    """
    metrics = _case_metrics(exp, scheme)[0]
    out: list[tuple[str, bool | None, str]] = []
    for c1, c2, sign in ((1, 2, "≈"), (3, 4, "=")):
        name = f"cases {c1} {sign} {c2} (LI and DI of E→A and D→F)"
        vals = [(metrics.get(f"{c1} {m}"), metrics.get(f"{c2} {m}"), m, i)
                for m in ("E→A", "D→F") for i in (0, 1)]
        if any(a is None or b is None for a, b, _, _ in vals):
            out.append((name, None, "runs missing"))
            continue
        nums = "; ".join(f"{m} {'LI' if i == 0 else 'DI'} {percent(a[i])} vs {percent(b[i])}"
                         for a, b, m, i in vals)
        out.append((name, all(_same(a[i], b[i]) for a, b, _, i in vals), nums))
    li = {c: metrics.get(f"{c} E→A", (math.nan,))[0] for c in published.CASES}
    name = "E→A LI of cases 3–4 above cases 1–2"
    if all(np.isfinite(v) for v in li.values()):
        out.append((name, min(li[3], li[4]) > max(li[1], li[2]),
                    ", ".join(f"case {c} {percent(v)}" for c, v in li.items())))
    else:
        out.append((name, None, "runs missing"))
    for case in published.CASES:
        rec = exp.recording(f"{scheme}-{case}")
        t = level_spectrum(rec, "translation") if rec is not None else None
        o = level_spectrum(rec, "orientation") if rec is not None else None
        name = f"rotation σ above translation σ (case {case}, level means)"
        if t is None or o is None:
            out.append((name, None, "runs missing"))
            continue
        mt, mo = float(np.nanmean(t)), float(np.nanmean(o))
        out.append((name, mo > mt, f"orientation {mo:.2f}, translation {mt:.2f}"))
    return out


def _patterns(exp: Experiment) -> list[str]:
    rows = [[scheme, name, f"**{'holds' if ok else 'does not hold'}**" if ok is not None
             else f"**{DASH}**", nums]
            for scheme in ("stack", "hqp") for name, ok, nums in pattern_checks(exp, scheme)]
    return table(["scheme", "pattern", "verdict", "numbers"], rows)


def _activity(exp: Experiment) -> list[str]:
    rows = []
    for r in exp.results:
        if r.spec.scheme not in ("stack", "hqp") or r.recording is None:
            continue
        cells = [r.spec.label]
        for level in ("translation", "orientation", "gaze"):
            a = filter_activity(r.recording, level)
            cells.append(" / ".join(percent(x, 0) for x in a) if a is not None else DASH)
        rows.append(cells)
    return table(["run", "translation σ1 / σ2 / σ3", "orientation σ1 / σ2 / σ3",
                  "gaze σ1 / σ2 / σ3"], rows)


def _spectrum_stats(values: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if values is None or values.size == 0:
        nan = np.full(1, np.nan)
        return nan, nan, nan
    s = hqp.human.metrics.singular_value_summary(values)
    return s["mean"], s["min"], s["max"]


def _singular_values(exp: Experiment) -> list[str]:
    runs = [lab for lab in ("global", "stack-2", "stack-3", "hqp-2") if exp.recording(lab)]
    members = [m for _, group in published.GLOBAL_GROUPS for m in group]
    stats = {}
    for lab in runs:
        rec = exp.recording(lab)
        stats[lab] = _spectrum_stats(rec.global_singular_values[sequence_rows(rec)])
    rows = [[str(i + 1), f"{members[i]:g}"]
            + [f"{number(mean[i])} ({number(lo[i])}–{number(hi[i])})" if i < mean.size else DASH
               for mean, lo, hi in (stats[lab] for lab in runs)] for i in range(9)]
    out = table(["σ", "paper"] + [f"{lab}: mean (min–max)" for lab in runs], rows)
    out += ["", "Group means (σ1–3, σ4–6, σ7–9):", ""]
    rows = [[f"group {g + 1}", f"≈ {centre:g}"]
            + [number(float(np.mean(stats[lab][0][3 * g:3 * g + 3])))
               if stats[lab][0].size >= 9 else DASH for lab in runs]
            for g, (centre, _) in enumerate(published.GLOBAL_GROUPS)]
    out += table(["group", "paper"] + runs, rows)
    out += ["", "### Level Jacobians J_i P_(i-1) of the stack (paper Tables VIII–IX)", "",
            "Range = smallest σ3 to largest σ1 over the sequence; the paper gives the ranges "
            "for cases 2 and 3.", ""]
    rows = []
    for level in ("translation", "orientation", "gaze"):
        for case in published.CASES:
            rec = exp.recording(f"stack-{case}")
            spec = level_spectrum(rec, level) if rec is not None else None
            mean, lo, hi = _spectrum_stats(spec)
            ref = published.LEVEL_RANGES.get(level, {}).get(case)
            ours, means = ((f"{number(np.nanmin(lo))}–{number(np.nanmax(hi))}",
                            ", ".join(number(m) for m in mean)) if spec is not None
                           else (DASH, DASH))
            rows.append([level, f"{case} ({order_code(case)})",
                         f"{ref[0]:g}–{ref[1]:g}" if ref else DASH, ours, means])
    return out + table(["level", "case", "paper range", "ours range", "ours mean σ1, σ2, σ3"],
                       rows)


def _violations(exp: Experiment) -> list[str]:
    rows, robot = [], exp.robot
    for r in exp.results:
        if r.recording is None:
            rows.append([r.spec.label, _status_cell(r), DASH, DASH, DASH])
            continue
        v = hqp.human.metrics.joint_limit_violations(r.recording.q, robot.lower, robot.upper)
        rows.append([_label(r), str(v.count), str(v.steps), f"{math.degrees(v.worst):.2f}",
                     robot.joint_names[v.worst_joint] if v.worst_joint is not None else DASH])
    return table(["run", "violations (state × joint)", "states", "worst excess [deg]",
                  "worst joint"], rows)


def _failures(exp: Experiment) -> list[str]:
    if not exp.failed and not exp.unavailable and not exp.problems:
        return ["None: every run completed and every output was written."]
    out = []
    for r in exp.failed:
        where = (f"in movement **{r.movement}** at row {r.row}" if r.movement
                 else "before the first step")
        keep = f"; partial data kept in `{r.data_file}`" if r.data_file else ""
        out.append(f"- scheme **{r.spec.scheme}** ({r.spec.title}) failed {where}: "
                   f"{r.error}{keep}.")
    out += [f"- scheme **{r.spec.scheme}** ({r.spec.title}) is unavailable: {r.error}"
            for r in exp.unavailable]
    return out + [f"- {p}" for p in exp.problems]


def _figures(exp: Experiment) -> list[str]:
    if not exp.figures:
        return ["No figure was written (see Status)."]
    out = []
    for key, path in exp.figures.items():
        out += [f"- `{path}`: {_FIGURE_TEXT.get(key, key)}", "", f"  ![{key}]({path})", ""]
    return out


def _animations(exp: Experiment) -> list[str]:
    if not exp.animations:
        return ["No animation was written (see Status)."]
    return _paragraphs(_ANIMATIONS) + [""] + [
        f"- `{path}` ({_size(os.path.join(exp.out, path))}): " + "; ".join(
            f"{t} at y = {-1.2 * i + 0.0:.1f} m" for i, t in enumerate(titles))
        for path, titles in exp.animations.values()]


def _data(exp: Experiment) -> list[str]:
    return _paragraphs(_DATA) + [""] + [
        f"- `{r.data_file}` ({_size(os.path.join(exp.out, r.data_file))}): {r.spec.title}, "
        f"{len(r.recording)} states, simulated in {r.seconds:.2f} s"
        for r in exp.results if r.data_file]


def _size(path: str) -> str:
    try:
        n = os.path.getsize(path)
    except OSError:
        return "?"
    return f"{n / 1e6:.2f} MB" if n >= 1e5 else f"{n / 1e3:.0f} kB"


def _environment(exp: Experiment) -> list[str]:
    rows = [list(item) for item in versions((
        ("hqp", "hqp"), ("pinocchio", "pin"), ("proxsuite", "proxsuite"), ("placo", "placo"),
        ("numpy", "numpy"), ("scipy", "scipy"), ("matplotlib", "matplotlib"),
        ("meshcat", "meshcat"))).items()]
    rows += [["python", platform.python_version()],
             ["platform", platform.platform()],
             ["machine", f"{platform.machine()}, {os.cpu_count()} CPU(s)"],
             ["date", datetime.datetime.now().astimezone().isoformat(timespec="seconds")],
             ["run time", f"{exp.elapsed:.1f} s (simulations "
                          f"{sum(r.seconds for r in exp.results):.1f} s)"]]
    return table(["item", "value"], rows)
