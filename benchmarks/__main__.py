"""``python -m hqp_benchmarks`` (or ``hqp-bench``): the paper's experiment and its calibration.

Commands (argparse sub-commands; each study registers its own, a
:class:`~hqp_benchmarks.common.cli.Study`)::

    python -m hqp_benchmarks [paper] [--quick] [--out DIR] [--settings paper|capture|FILE] ...
    python -m hqp_benchmarks calibrate [--target paper|capture] [--quick] [--out DIR]
                                       [--budget N] [--workers N]
    python -m hqp_benchmarks speed ...       # per-step timing (hqp_benchmarks.speed)
    python -m hqp_benchmarks playback ...    # capture play-back (hqp_benchmarks.playback)
    python -m hqp_benchmarks robustness ...  # per back-end (hqp_benchmarks.robustness)
    python -m hqp_benchmarks human ...       # the virtual-human study
    python -m hqp_benchmarks human-models ...    # scaled manikin + literature models
    python -m hqp_benchmarks lab-conventions ... # search the UE-ADL lab's angle conventions

Exit status of ``paper`` and ``calibrate``: 0 when everything ran and was
written; 1 when a run failed (its scheme raised mid-sequence) or an output
could not be written; 2 for a usage error or an output folder that cannot be
written; 3 when a point of the scene is out of reach (the runs still go on and
are reported).
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
import sys
from collections.abc import Sequence

import hqp

from .common.cli import PROG, Study, add_study, error
from .playback import PLAYBACK
from .robustness import ROBUSTNESS
from .runs import RunSpec, Settings, default_runs, load_settings, settings_names
from .scenario import Placement, Scenario
from .speed.cli import SPEED

DEFAULT_OUT = os.path.join("benchmarks", "results")
#: Sub-commands whose modules parse their own options: the arguments after the
#: sub-command go to ``module.main(argv)`` unparsed. (module, help)
PASS_THROUGH = {
    "human": (".human", "the virtual-human study: every model on the captured trials"),
    "human-models": (".human_models", "scaled manikin + literature models"),
    "lab-conventions": (".playback_conventions", "search the UE-ADL lab's angle conventions"),
}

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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser: one sub-command per study (``paper`` is the default)."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Reproduce the experiment of Datas, Chiron & Fourquet (ICARCV 2012) with "
                    "the hqp schemes. Without a command, runs 'paper'.")
    sub = parser.add_subparsers(dest="command")
    for study in STUDIES:
        add_study(sub, study)
    for name, (_, text) in PASS_THROUGH.items():
        sub.add_parser(name, help=text, add_help=False)
    return parser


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


def _error(message: str) -> None:
    error(message)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (see the module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {*(s.name for s in STUDIES), *PASS_THROUGH}
    if not argv or (argv[0] not in commands and argv[0] not in ("-h", "--help")):
        argv = ["paper", *argv]
    if argv[0] in PASS_THROUGH:
        try:
            module = importlib.import_module(PASS_THROUGH[argv[0]][0], __package__)
        except ImportError as exc:
            _error(f"command {argv[0]!r} is not available: {exc}")
            return EXIT_USAGE
        return int(module.main(argv[1:]) or 0)
    args = build_parser().parse_args(argv)
    return int(args.study.run(args, args.study_parser, argv[1:]) or 0)


def _run_paper_or_calibrate(args, parser: argparse.ArgumentParser, argv: list[str]) -> int:
    command = f"{PROG} " + shlex.join([args.command, *argv])
    try:
        settings = _settings(args)
        scenario = _scenario(args)
    except (OSError, hqp.errors.HqpError) as exc:
        _error(f"bad --settings/--origin/--height: {exc}")
        return EXIT_USAGE
    if args.command == "calibrate":
        return _calibrate(args, settings, scenario, command)
    return _paper(args, settings, scenario, command)


def _paper(args, settings: Settings, scenario: Scenario, command: str) -> int:
    from .experiment import run_experiment

    try:
        runs = _runs(args.runs, settings)
    except hqp.errors.HqpError as exc:
        _error(str(exc))
        return EXIT_USAGE
    try:
        exp = run_experiment(args.out, settings=settings, scenario=scenario, quick=args.quick,
                             runs=runs, figures=not args.no_figures,
                             animations=not args.no_animations, show_progress=not args.quiet,
                             command=command, settings_source=args.settings or "paper")
    except OSError as exc:
        _error(f"{exc}; choose another folder with --out DIR")
        return EXIT_USAGE
    report = os.path.join(args.out, "report.md")
    for r in exp.failed:
        where = f" in movement {r.movement} (row {r.row})" if r.movement else ""
        _error(f"scheme {r.spec.scheme!r} ({r.spec.title}) failed{where}: {r.error}")
    for r in exp.unavailable:
        print(f"hqp-bench: note: {r.spec.title} unavailable: {r.error}", file=sys.stderr)
    for p in exp.problems:
        _error(p)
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
        _error(f"{exc}; choose another folder with --out DIR")
        return EXIT_USAGE
    except CalibrationError as exc:
        _error(str(exc))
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
STUDIES = (PAPER, CALIBRATE, SPEED, PLAYBACK, ROBUSTNESS)

if __name__ == "__main__":
    sys.exit(main())
