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

The exit statuses of ``paper`` and ``calibrate`` are in :mod:`hqp_benchmarks.paper.cli`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .common.cli import PROG, add_study, error
from .paper.cli import CALIBRATE, EXIT_USAGE, PAPER
from .playback.cli import PLAYBACK
from .playback.conventions import LAB_CONVENTIONS
from .playback.models import HUMAN_MODELS
from .robustness import ROBUSTNESS
from .speed.cli import SPEED

#: Sub-commands whose modules parse their own options: the arguments after the
#: sub-command go to ``module.main(argv)`` unparsed. (module, help)
PASS_THROUGH = {
    "human": (".human", "the virtual-human study: every model on the captured trials"),
}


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
            error(f"command {argv[0]!r} is not available: {exc}")
            return EXIT_USAGE
        return int(module.main(argv[1:]) or 0)
    args = build_parser().parse_args(argv)
    return int(args.study.run(args, args.study_parser, argv[1:]) or 0)


STUDIES = (PAPER, CALIBRATE, SPEED, PLAYBACK, ROBUSTNESS, HUMAN_MODELS, LAB_CONVENTIONS)

if __name__ == "__main__":
    sys.exit(main())
