"""The report files: ``speed.md``, ``speed.csv`` and ``speed_profile.csv``."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..common.tables import frame, table, write_csv
from .batch import CONTROL_PRODUCTS, THREADS, BatchRun
from .floor import REPEATS
from .humanoid import report_lines as humanoid_lines
from .humanoid import write_csv as write_humanoid_csv
from .problems import ARM, ARM_READY, PERIOD, SWING_AT_LIMITS
from .profile import PHASES, REST, Profile
from .runners import PLACO_REGULARIZATION
from .solvers import PINK_DAQP, PINK_PROXQP, PLACO_REFERENCE
from .tables import (
    FLOOR_HEADER,
    HQP_TARGETS,
    MAIN_HEADER,
    PLAIN_STEP,
    SCALING_HEADER,
    TIMED_STEP,
    TRACKING_TOLERANCE,
    failures,
    floor_rows,
    fmt,
    main_rows,
    phase_rows,
    ratio,
    refs,
    scaling_rows,
    tracking_warnings,
    verdict_lines,
)
from .timing import Case


def command_line(argv: Sequence[str]) -> str:
    """The command that produced a report, as typed."""
    return " ".join(["python -m hqp_benchmarks speed", *argv])


def _profile_lines(profiles: Sequence[Profile]) -> list[str]:
    if not profiles:
        return []
    header = (["phase"] + [f"`{p.label}` µs/step" for p in profiles]
              + [f"`{p.label}` %" for p in profiles])
    lines = table(header, phase_rows(profiles, shares=True))
    lines += ["", "Means over the profiled steps. The phases are the schemes' own timing hook "
              "(`scheme.timer = hqp.StepTimer()`: every `Scheme.step` adds the wall time of "
              "its phases); they do not "
              "overlap (`solve` excludes the QP back-end calls, which are `qp`). Shares are "
              "of the mean step with the timer on. The hook's own cost (clock reads and "
              "bookkeeping, a few µs per step) shows in the difference between that step and "
              "the one with the timer off, which was measured on another runner and so also "
              "carries run-to-run noise. `qp` sums the levels' reported QP solve times; a "
              "QP that the native core's own active set settles (warm-started from the "
              "previous step's working set) is part of `solve`."]
    for p in profiles:
        lines += ["", f"cProfile, `{p.label}`, top {len(p.top)} by own time ({p.steps} steps; "
                  "µs per step, inflated by the profiler's own cost per call):", "", "```",
                  f"{'calls/step':>10} {'own µs':>8} {'cum µs':>8}  function"]
        lines += [f"{nc:10.1f} {tt:8.1f} {ct:8.1f}  {name}" for name, nc, tt, ct in p.top]
        lines.append("```")
    return lines


def _analysis_lines(placo_med: float, profiles: Sequence[Profile]) -> list[str]:
    lines = []
    for p in profiles:
        if not p.timed_mean > 0:
            continue
        share = sorted(((v, k) for k, v in p.phases.items()), reverse=True)
        top3 = "; ".join(f"`{k}` {fmt(v)} µs ({100 * v / p.timed_mean:.0f} %)"
                         for v, k in share[:3])
        pin_time = p.phases.get("kinematics", 0.0)
        qp = p.phases.get("qp", 0.0)
        own = p.timed_mean - pin_time - qp
        text = (f"- `{p.label}`: {fmt(p.plain_mean)} µs per step (mean, timer off). "
                f"Largest phases: {top3}. pinocchio's kinematics take "
                f"{fmt(pin_time)} µs, the QP back-end {fmt(qp)} µs (a QP ran in "
                f"{100 * p.qp_fraction:.0f} % of the steps, the back-end in "
                f"{100 * p.backend_fraction:.0f} %). The other {fmt(own)} µs "
                f"({100 * own / p.timed_mean:.0f} %) is hqp's own: evaluating and stacking "
                "the tasks (with their calls into pinocchio's bindings), the limits, the "
                "solve (its native core call and the Python around it) and the step's checks "
                "and result; the cProfile tables tell which calls.")
        if np.isfinite(placo_med):
            text += (f" placo's whole step is {fmt(placo_med)} µs: pinocchio and the QP "
                     f"back-end alone take {fmt((pin_time + qp) / placo_med, 1)}× it, hqp's "
                     f"own part {fmt(own / placo_med, 1)}×.")
        lines.append(text)
    return lines


FIXES = (
    "Where the rest goes: the whole cascade (SVDs, filters, steps, bound checks and, with "
    "bounds active, the levels' QPs from the previous step's working set) is one call into "
    "the native core (`hqp.executors.native`); each built-in task's arithmetic is a few "
    "numpy calls (`hqp_tasks._kernels`); what remains is the Python around them (the "
    "cProfile tables above): task objects, pinocchio's bindings, level and report objects, "
    "input checks, each call 0.1–1 µs, more when the caches are cold between steps. Going "
    "below that means evaluating the tasks inside the native call, i.e. reading frame "
    "placements and Jacobians without pinocchio's Python bindings, which would also drop "
    "the plugin contract's per-task Python call for the built-ins."
)


def write_report(out: Path, info: dict[str, str], args: argparse.Namespace,
                 main_cases: Sequence[Case], level_cases: Sequence[Case],
                 dof_cases: Sequence[Case], profiles: Sequence[Profile],
                 humanoid_cases: Sequence[Case] = (),
                 hierarchy_lines: Sequence[str] = (),
                 batch: BatchRun | None = None) -> tuple[Path, Path]:
    """Write ``speed.md``, ``speed.csv`` and ``speed_profile.csv`` into ``out``.

    With ``humanoid_cases``, their section in ``speed.md`` and ``speed_humanoid.csv``
    (a file of its own: its columns are the humanoid's checks). ``hierarchy_lines``: the
    section of general hierarchies (:mod:`.hierarchies`), written after the humanoid's.

    Returns:
        The paths of ``speed.md`` and ``speed.csv``.
    """
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Per-step speed", "",
          f"Generated by `{command_line(args.argv)}`: {args.steps} timed steps per solver after "
          f"{args.warmup} warm-up steps, in {args.rounds} interleaved blocks (a new random "
          "solver order per block), garbage collector off while timing. A step is solve + "
          "integrate (+ forward kinematics; hqp's integration is the step's own `result.q_next`, "
          "as the README's loop uses it, placo's is inside its `solve(True)`); the targets "
          "are set outside the timed region. "
          "Medians, 95th percentiles, minima and maxima of the wall time over all timed "
          "steps; `CPU` columns: the same steps on this thread's CPU clock, which leaves out "
          "the time the process was descheduled (on a loaded machine the wall p95 and max "
          "mostly measure the other processes; the CPU clock costs ~0.8 µs per reading, "
          "half of it inside the measured interval).", "",
          "## Machine", ""]
    md += [f"- {k}: {v}" for k, v in info.items()]
    md += ["", "On a shared or loaded machine the times are noisy: compare the rows of one "
           "run (they were interleaved), not runs; the load averages above tell how loaded "
           "the machine was.", ""]
    if main_cases:
        md += ["## One problem, every solver", "",
               "The manikin (23 dof), three strict levels: right-palm translation (3 rows), "
               "right-hand orientation (3), gaze on the hand target (3, look-at with head roll); "
               "joint limits on. The targets move along a 0.1 m 3-D figure (one lap every "
               f"{PERIOD} steps) while the hand's orientation swings about a moving axis, the "
               "same sequence for every solver, each asked with gain 1. Two variants: the free "
               "reach (swing up to ~0.5 rad; limits are reached now and then, as the redundant "
               "joints drift over the laps) and the same with the swing "
               f"×{SWING_AT_LIMITS:g}, which keeps the forearm and wrist at their limits "
               "most of the time. `QP steps %`: the share of steps in which `hqp` had to "
               "solve a QP (otherwise every analytic step was feasible); `back-end %`: the "
               "share in which it called its QP back-end (the native executor solves its level "
               "QPs with its own exact active set, warm-started from the previous step's "
               "working sets, and calls a back-end only where that set hits its iteration "
               "cap); placo and pink always solve one.", "",
               "Solvers: `global`/`stack` know joint limits only through the null-space term "
               "`hqp.JointLimitAvoidance`; `hqp` takes them as hard step bounds (k_lim 0.5, "
               "the gain of pink's ConfigurationLimit), on every installed QP back-end. "
               "`placo`: placo's own KinematicsSolver — position hard, orientation and "
               "gaze (2 rows: no roll) soft with weights 0.1 and 0.01, a "
               f"regularisation task ({PLACO_REGULARIZATION:g}), joint limits on, "
               "`update_kinematics()` + `solve(True)` per step. The gaze is a position task "
               "on a point fixed on the sight axis at the target's distance (moved there "
               "before each step, untimed), masked to the two directions normal to the line "
               "of sight: placo's axis-align task leaves the eye's own motion out of its "
               "Jacobian, and with the target 0.65–0.8 m from the eyes its gaze and then its "
               "hard position task diverged on the swing ×3 (gaze error up to 118°). "
               "`placo (via hqp)`: "
               "hqp's placo scheme. `pink`: `solve_ik`, one weighted QP — a FrameTask on "
               "right_palm (position cost 1, orientation cost 0.32; right_palm has the axes of "
               "right_hand) and a LookAtTask (cost 0.1), a small pink Task subclass in this "
               "file with the three rows of hqp's gaze, since pink has no gaze task — with "
               "ConfigurationLimit (gain 0.5), dt = 1, solvers at their defaults, "
               "`safety_break=False` (ProxQP's default tolerance lets q overshoot a limit by "
               "~1e-6 rad, on which pink's check would raise). Ratios are of medians. Errors: mean "
               "tracking error after the step, sampled every 5 steps (palm position, hand "
               "orientation, angle between the sight axis and the target); limit viol.: the "
               "largest joint-limit violation seen in those samples.", "",
               f"{ARM}: example-robot-data's panda.urdf with the finger joints locked "
               "(placo loads the same URDF with them fixed), from franka's \"ready\" "
               f"posture ({', '.join(f'{x:g}' for x in ARM_READY)} rad): hand "
               "(`panda_hand_tcp`) translation along the same 0.1 m figure, its orientation "
               "swinging as the manikin's hand does, and a posture on every dof toward the "
               "start (the arm's one redundant dof); placo: the translation hard, the "
               "orientation and the posture soft (0.1, 0.01); pink: one FrameTask and a "
               "PostureTask. No gaze: its error column is empty.", ""]
        for case in main_cases:
            md += [f"### {case.name}", ""] + table(MAIN_HEADER, main_rows(case)) + [""]
        md += ["## Targets", "",
               "Ratios of median steps from this run's interleaved blocks (the six-level "
               "case is in the level study below, the standing humanoid in its own section).",
               ""]
        six = [c for c in level_cases if c.name in HQP_TARGETS]
        for case in [*main_cases, *six]:
            name = case.name if case in main_cases else f"{case.name} levels (manikin)"
            md += [f"{name}:", ""] + verdict_lines(case) + [""]
        for case in humanoid_cases:
            md += ["standing humanoid:", ""] + verdict_lines(case, humanoid=True) + [""]
    if level_cases:
        md += ["## Growth with the number of levels (manikin, free reach)", "",
               "One task per level, added in this order: right-palm translation, right-hand "
               "orientation, gaze, left-palm translation, left-hand orientation (the mirror "
               "image of the right hand's targets), posture (every dof, toward the start "
               "posture). placo: the first task hard, the others soft with weights "
               "10^-(level-1).", ""]
        md += table(["levels"] + SCALING_HEADER, scaling_rows(level_cases)) + [""]
    if dof_cases:
        md += ["## Growth with the number of dof (three levels)", "",
               "Translation, orientation and gaze (3 rows each) on: the manikin (free reach); "
               "Talos (example-robot-data's talos_reduced.urdf, fixed base, legs included) with "
               "the right wrist tool frame and head_2_link; a serial chain of 60 revolute joints "
               "(about y, x, z in turn, 3 cm links, limits ±1.5 rad) built with pinocchio and "
               "wrapped by `hqp.Robot.from_model` (placo loads the equivalent URDF), with its "
               "tip and a frame two thirds along it. Hand targets: the same figure, turned to "
               "start toward the base; gaze at a point 1 m ahead (manikin: the hand target).",
               ""]
        md += table(["robot"] + SCALING_HEADER, scaling_rows(dof_cases)) + [""]
    floors = floor_rows([*main_cases, *level_cases, *dof_cases])
    if floors:
        md += ["## How far hqp is from the floor", "",
               "The floor of a case: hqp's native work on that case's own steps, timed "
               "alone. An `hqp` runner steps along the same targets; before each step, the "
               "native step call (`FusedStep.prepared(scheme).run`: kinematics, the tasks' rows, "
               "their weighting, the step bounds, the cascade with its SVD filters and "
               "level QPs, the linearity check and q ⊕ δq, all in C++ with the GIL "
               f"released) is timed on that step's inputs (the smallest of {REPEATS} "
               "calls, and the first of them: caches as the Python work before it left "
               "them), then the cascade alone (the native core's `solve_hqp` on the "
               "step's problem from the same warm start). Medians over the steps, this "
               "thread's CPU clock; `hqp CPU median` is the timed table's, whose steps ran "
               "interleaved with the other solvers' (colder caches). `hqp − floor`: the "
               "Python around the native call (checks, targets handed over, the result, "
               "integrate) and the cost of cold caches. The standing humanoid has no floor "
               "here: its step holds the contacts in Python after the native call.", ""]
        md += table(FLOOR_HEADER, floors) + [""]
    if batch is not None:
        md += ["## Batches (`hqp.step_batch`)", "",
               f"{batch.schemes} hqp schemes of the manikin free reach (three levels), each on "
               "its own robot, stepped in one `hqp.step_batch(schemes, qs, threads=...)` "
               f"call per batch step; {batch.batch_steps} batch steps per thread count, the "
               "thread counts taking turns in blocks; the targets are set and the "
               "configurations integrated outside the timed call. Wall clock (the threads "
               "run at once). Steps the schemes took: "
               f"{', '.join(sorted(batch.executors))}.", ""]
        rates = {t: batch.rate(t) for t in THREADS}
        md += table(["threads", "scheme steps / s", "× 1 thread", "process CPU ÷ wall"],
                    [[str(t), fmt(r, 0), fmt(ratio(r, rates[THREADS[0]]), 2),
                      fmt(batch.busy(t), 2)] for t, r in rates.items()]) + [""]
        control = np.array(batch.control)
        md += [f"Control, once per round: {CONTROL_PRODUCTS} products of two 200 × 200 "
               "matrices per thread (numpy, BLAS on one thread, the GIL released), run "
               "serially and on two threads: × "
               f"{fmt(float(np.median(control)), 2)} median (min {fmt(float(control.min()), 2)}, "
               f"max {fmt(float(control.max()), 2)}) — what this machine gave two threads "
               "during the run. `process CPU ÷ wall` near 1 on two threads: the second "
               "thread mostly waited.", ""]
        md += ["With 2 threads the steps are queued on one native batch: a thread of the "
               "process's native pool (started once, kept idle between batches) runs them "
               "with the GIL released while the calling thread builds the "
               "results in order and runs a queued step itself when the next result is not "
               "ready. The Python work of a step (checks, targets, the result) runs on the "
               "calling thread only, so the gain is bounded by the Python share of a step "
               "(the floor table above) and by the other processes of the machine (see the "
               "load averages).", ""]
    md += humanoid_lines(humanoid_cases)
    md += list(hierarchy_lines)
    not_run = failures([*main_cases, *level_cases, *dof_cases, *humanoid_cases])
    if not_run:
        md += ["Rows that did not run:", ""] + not_run + [""]
    warnings = tracking_warnings([*main_cases, *level_cases, *dof_cases, *humanoid_cases])
    if warnings:
        md += ["Rows that did not track well (mean error above "
               f"{TRACKING_TOLERANCE[0]:g} mm / {TRACKING_TOLERANCE[1]:g}° / "
               f"{TRACKING_TOLERANCE[2]:g}°):", ""] + warnings + [""]
    if profiles:
        md += ["## What limits them (profile of `stack` and `hqp`)", ""]
        md += _profile_lines(profiles) + [""]
        placo_med = main_cases[0].median(PLACO_REFERENCE) if main_cases else float("nan")
        md += _analysis_lines(placo_med, profiles) + ["", FIXES, ""]
    md_path = out / "speed.md"
    md_path.write_text("\n".join(md), encoding="utf-8")
    csv_path = out / "speed.csv"
    _write_csv(csv_path, [*main_cases, *level_cases, *dof_cases])
    _write_profile_csv(out / "speed_profile.csv", profiles)
    if humanoid_cases:
        write_humanoid_csv(out / "speed_humanoid.csv", humanoid_cases)
    return md_path, csv_path


CSV_HEADER = ["section", "case", "solver", "nv", "task_rows", "steps", "median_us", "p95_us",
              "mean_us", "min_us", "max_us", "cpu_median_us", "cpu_p95_us", "ratio_placo",
              "ratio_pink_daqp", "ratio_pink_proxqp", "qp_step_fraction",
              "backend_step_fraction", "pos_err_mm",
              "ori_err_deg", "gaze_err_deg", "max_limit_violation_deg", "status",
              "floor_step_us", "floor_cascade_us"]


def _write_csv(path: Path, cases: Sequence[Case]) -> None:
    rows = []
    for case in cases:
        ref = refs(case)
        for solver, t in case.timings.items():
            med = t.stat("median")
            rows.append([case.section, case.name, solver, case.nv, case.rows, len(t.times_ns)]
                        + [f"{t.stat(s):.2f}" for s in ("median", "p95", "mean", "min", "max")]
                        + [f"{t.stat(s, 'cpu'):.2f}" for s in ("median", "p95")]
                        + [f"{ratio(med, ref[k]):.3f}"
                           for k in (PLACO_REFERENCE, PINK_DAQP, PINK_PROXQP)]
                        + [f"{t.qp_fraction:.3f}", f"{t.backend_fraction:.3f}"]
                        + [f"{t.error(i):.4f}" for i in range(4)] + [t.status]
                        + (["", ""] if solver != "hqp" or case.floor is None else
                           [f"{case.floor.median(w):.2f}" for w in ("step", "cascade")]))
    write_csv(frame(CSV_HEADER, rows), path)


def _write_profile_csv(path: Path, profiles: Sequence[Profile]) -> None:
    rows = []
    for p in profiles:
        parts = [(text, p.phases.get(key, 0.0)) for key, text in PHASES]
        for text, v in [*parts, (REST, p.rest)]:
            share = f"{v / p.timed_mean:.3f}" if p.timed_mean > 0 else ""
            rows.append([p.label, text, f"{v:.2f}", share])
        rows.append([p.label, TIMED_STEP, f"{p.timed_mean:.2f}", "1.000"])
        rows.append([p.label, PLAIN_STEP, f"{p.plain_mean:.2f}", ""])
    write_csv(frame(["scheme", "phase", "us_per_step", "share"], rows), path)
