"""One command line for every study: ``python -m hqp_benchmarks <study> [options]``.

Each study is a :class:`Study` (its options and its run function) that
:func:`add_study` registers as an argparse sub-command of the top parser;
:func:`study_main` runs one study alone (``python -m hqp_benchmarks.speed``,
``hqp_benchmarks.speed.main(argv)``) with the same parser.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

__all__ = ["PROG", "Study", "add_study", "error", "study_main"]

PROG = "python -m hqp_benchmarks"


@dataclass(frozen=True)
class Study:
    """A sub-command.

    Attributes:
        name: The sub-command (``speed``).
        help: One line for the top-level ``--help``.
        description: The sub-command's own ``--help`` text.
        add_arguments: Adds the study's options to its parser.
        run: ``run(args, parser, argv) -> exit status``; ``argv`` is the
            study's own arguments (for the command line written in reports),
            ``parser`` reports usage errors (``parser.error``, exit status 2).
    """

    name: str
    help: str
    description: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, argparse.ArgumentParser, list[str]], int]


def add_study(subparsers: argparse._SubParsersAction, study: Study) -> argparse.ArgumentParser:
    """Register ``study`` as a sub-command of ``subparsers``; returns its parser."""
    parser = subparsers.add_parser(study.name, help=study.help, description=study.description)
    study.add_arguments(parser)
    parser.set_defaults(study=study, study_parser=parser)
    return parser


def study_main(study: Study, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``) with the study's parser and run it."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog=f"{PROG} {study.name}", description=study.description)
    study.add_arguments(parser)
    return int(study.run(parser.parse_args(argv), parser, argv) or 0)


def error(message: str, command: str = "") -> None:
    """Print ``hqp-bench[ command]: error: message`` on stderr."""
    print(f"hqp-bench{' ' + command if command else ''}: error: {message}", file=sys.stderr)
