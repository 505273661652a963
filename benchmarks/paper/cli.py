"""The paper study's commands: ``paper`` (the experiment) and ``calibrate`` (its filter fit).

Exit status of both: 0 when everything ran and was written; 1 when a run
failed (its scheme raised mid-sequence) or an output could not be written; 2
for a usage error or an output folder that cannot be written; 3 when a point
of the scene is out of reach (the runs still go on and are reported).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

import hqp

from ..common.cli import PROG, Study, error
from .runs import RunSpec, Settings, default_runs, load_settings, settings_names
from .scenario import Placement, Scenario

DEFAULT_OUT = os.path.join("benchmarks", "results")
EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_UNREACHABLE = 0, 1, 2, 3


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="smoke test: one movement (E→A) per run, a few seconds")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                        help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--settings", metavar="NAME|FILE", default=None,
                        help="settings by name (" + ", ".join(settings_names())
                             + "; default paper: the fit to the paper's Tables II-III) or a "
                               "JSON file (a settings.json or calibration.json)")
    parser.add_argument("--origin", nargs=2, type=float, metavar=("X", "Y"),
                        help="world x y [m] of the paper's point E (table placement)")
    parser.add_argument("--height", type=float, metavar="Z",
                        help="world z [m] of the TCP plane (table placement)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _paper_arguments(p: argparse.ArgumentParser) -> None:
    _common(p)
    p.add_argument("--runs", metavar="LABELS",
                   help="comma-separated subset of runs, e.g. stack-2,hqp-3,global")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-animations", action="store_true", help="skip the HTML animations")


def _calibrate_arguments(c: argparse.ArgumentParser) -> None:
    _common(c)
    c.add_argument("--target", default="paper", choices=("paper", "capture"),
                   help="fit to the paper's simulated Tables II-III, cases 1-4 (default; "
                        "writes calibration_paper.md/json) or to the captured LI/DI "
                        "(calibration.md/json)")
    c.add_argument("--budget", type=int, default=None, metavar="N",
                   help="maximum number of evaluations (default 160 for paper, 60 for "
                        "capture, 12 with --quick)")
    c.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes (default 2; 0 runs in this process)")
    c.add_argument("--scheme", default=None, choices=("stack", "hqp"),
                   help="scheme simulated by the objective (default stack for paper, hqp for "
                        "capture)")
    c.add_argument("--case", type=int, default=2, choices=(1, 2, 3, 4),
                   help="priority order simulated by the capture objective (default 2, G/T/O)")


def _settings(args) -> Settings:
    """The --settings; by default ``paper``, or ``capture`` for ``calibrate --target capture``."""
    if args.settings is None and getattr(args, "target", "paper") == "capture":
        return load_settings("capture")
    return load_settings(args.settings)


def _scenario(args) -> Scenario:
    base = Placement()
    placement = Placement(origin=tuple(args.origin) if args.origin else base.origin,
                          height=args.height if args.height is not None else base.height,
                          yaw=base.yaw)
    return Scenario(placement=placement)


def _runs(text: str | None, settings: Settings) -> list[RunSpec] | None:
    if not text:
        return None
    known = {r.label: r for r in default_runs(settings)}
    out = []
    for label in (s.strip() for s in text.split(",") if s.strip()):
        if label not in known:
            raise hqp.errors.InvalidInputError(f"unknown run {label!r}; known: {', '.join(known)}")
        out.append(known[label])
    return out


def _run_paper_or_calibrate(args, parser: argparse.ArgumentParser, argv: list[str]) -> int:
    command = f"{PROG} " + shlex.join([args.command, *argv])
    try:
        settings = _settings(args)
        scenario = _scenario(args)
    except (OSError, hqp.errors.HqpError) as exc:
        error(f"bad --settings/--origin/--height: {exc}")
        return EXIT_USAGE
    if args.command == "calibrate":
        return _calibrate(args, settings, scenario, command)
    return _paper(args, settings, scenario, command)


def _paper(args, settings: Settings, scenario: Scenario, command: str) -> int:
    from .run import run_experiment

    try:
        runs = _runs(args.runs, settings)
    except hqp.errors.HqpError as exc:
        error(str(exc))
        return EXIT_USAGE
    try:
        exp = run_experiment(args.out, settings=settings, scenario=scenario, quick=args.quick,
                             runs=runs, figures=not args.no_figures,
                             animations=not args.no_animations, show_progress=not args.quiet,
                             command=command, settings_source=args.settings or "paper")
    except OSError as exc:
        error(f"{exc}; choose another folder with --out DIR")
        return EXIT_USAGE
    report = os.path.join(args.out, "report.md")
    for r in exp.failed:
        where = f" in movement {r.movement} (row {r.row})" if r.movement else ""
        error(f"scheme {r.spec.scheme!r} ({r.spec.title}) failed{where}: {r.error}")
    for r in exp.unavailable:
        print(f"hqp-bench: note: {r.spec.title} unavailable: {r.error}", file=sys.stderr)
    for p in exp.problems:
        error(p)
    print(f"hqp-bench: report written to {report} ({exp.elapsed:.1f} s)", file=sys.stderr)
    if exp.reach_error:
        return EXIT_UNREACHABLE
    if exp.failed or any(not p.startswith("unreachable") for p in exp.problems):
        return EXIT_RUN_FAILED
    return EXIT_OK


def _calibrate(args, settings: Settings, scenario: Scenario, command: str) -> int:
    from .calibrate import CalibrationError, run_calibration

    try:
        result = run_calibration(args.out, settings=settings, scenario=scenario,
                                 quick=args.quick, budget=args.budget, workers=args.workers,
                                 scheme=args.scheme, case=args.case,
                                 show_progress=not args.quiet, command=command,
                                 target=args.target)
    except OSError as exc:
        error(f"{exc}; choose another folder with --out DIR")
        return EXIT_USAGE
    except CalibrationError as exc:
        error(str(exc))
        return EXIT_RUN_FAILED
    print(f"hqp-bench: calibration written to {result.path} (best distance "
          f"{result.best.distance:.3f}, {len(result.evaluations)} evaluations, "
          f"{result.elapsed:.1f} s)", file=sys.stderr)
    return EXIT_RUN_FAILED if result.failures else EXIT_OK


PAPER = Study("paper", "the full experiment: every scheme and priority order, report.md, "
              "figures, data, animations", "The paper's experiment through every scheme.",
              _paper_arguments, _run_paper_or_calibrate)
CALIBRATE = Study("calibrate", "search filter thresholds/damping and the hqp joint-limit gain "
                  "toward the paper's simulated Tables II-III or the captured LI/DI",
                  "Fit the filters to the paper's Tables II-III or the captured LI/DI.",
                  _calibrate_arguments, _run_paper_or_calibrate)
