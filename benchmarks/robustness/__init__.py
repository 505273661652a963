"""``python -m hqp_benchmarks robustness``: closed-loop robustness of hqp per QP back-end.

Runs seeded random episodes (see :mod:`.episodes`) on the manikin and
example-robot-data robots for every QP back-end and writes
``robustness.md`` and ``robustness.csv``: steps, exceptions by type,
degraded steps, fallbacks, NaN, bound violations, recovery from outside the
limits and step times per back-end and robot, the default damping's
distance from the exact lexicographic optimum (:mod:`.damping`), and a
verdict (the back-end with the fewest failures, then the fastest). It
measures; it asserts nothing.

Options: ``python -m hqp_benchmarks robustness --help``.

The whole-body section (:mod:`.wholebody`: standing Talos and Romeo, feet,
support, self-collision, hand, gaze, posture, checked in pinocchio) runs
after the episodes; ``--wholebody-only`` runs it alone.

Exit status: 0 when the files were written; 2 for a usage error or an
output folder that cannot be written.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import hqp

from ..common.cli import Study, error, study_main
from ..common.machine import machine_info
from ..common.parallel import run_parallel
from ..common.robots import ROBOTS, available_robots
from . import damping, wholebody
from .episodes import EpisodeStats, run_batch
from .report import aggregate, ranking, write_csv, write_markdown

__all__ = ["ROBUSTNESS", "main", "run"]

DEFAULT_OUT = os.path.join("benchmarks", "results")
FULL = {"episodes": 80, "steps": 100}
"""Episodes per robot and steps per episode of the full run (≥ 100,000 steps)."""
QUICK = {"episodes": 2, "steps": 30}
"""The same for ``--quick`` (a few seconds)."""
BATCH = 5
"""Episodes per worker task."""


DESCRIPTION = ("Closed-loop robustness of the hqp scheme for every QP back-end: random "
               "seeded stacks, targets and starts on several robots; writes "
               "robustness.md and robustness.csv.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the ``robustness`` command."""
    p.add_argument("--quick", action="store_true",
                   help=f"smoke test: {QUICK['episodes']} episodes of {QUICK['steps']} steps "
                        "per robot and back-end")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default: {DEFAULT_OUT})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--episodes", type=int, metavar="N",
                   help=f"episodes per robot (default {FULL['episodes']}, "
                        f"{QUICK['episodes']} with --quick)")
    p.add_argument("--steps", type=int, metavar="N",
                   help=f"steps per episode (default {FULL['steps']}, "
                        f"{QUICK['steps']} with --quick)")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="worker processes (default 2; 0 runs in this process)")
    p.add_argument("--backends", metavar="NAMES",
                   help="comma-separated QP back-ends (default: hqp.plugins.available('backend'))")
    p.add_argument("--robots", metavar="NAMES",
                   help=f"comma-separated robots (default: those that load of {', '.join(ROBOTS)})")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--wholebody-only", action="store_true",
                   help="only the whole-body section (standing floating-base robots, "
                        "wholebody.py): writes robustness_wholebody.md and .csv")


def _names(text: str | None, known: Sequence[str], what: str) -> list[str]:
    if not text:
        return list(known)
    names = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise hqp.errors.InvalidInputError(f"unknown {what} {unknown or text!r}; known: "
                                    f"{', '.join(known)}")
    return names


def run(robots: Sequence[str], backends: Sequence[str], *, episodes: int, steps: int,
        seed: int = 0, workers: int = 2, progress: bool = False) -> list[EpisodeStats]:
    """Run ``episodes`` episodes of ``steps`` steps per robot on every back-end.

    Args:
        robots: Robot names (:data:`.robots.ROBOTS`).
        backends: QP back-end names.
        episodes: Episodes per robot (each runs on every back-end).
        steps: Steps per episode.
        seed: Random seed; the same seed gives the same episodes.
        workers: Worker processes (0 or 1: this process).
        progress: A progress bar of the batches on stderr.

    Returns:
        One :class:`EpisodeStats` per episode and back-end, ordered by robot,
        episode and back-end (independent of the workers' timing).
    """
    jobs = [(r, list(range(i, min(i + BATCH, episodes))), seed, steps, tuple(backends))
            for r in robots for i in range(0, episodes, BATCH)]
    batches = run_parallel(run_batch, jobs, workers=workers, progress=progress,
                           desc="robustness", context="spawn")
    out = [s for batch in batches for s in batch]
    order = {b: i for i, b in enumerate(backends)}
    robot_order = {r: i for i, r in enumerate(robots)}
    return sorted(out, key=lambda s: (robot_order[s.robot], s.index, order[s.backend]))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (see the module docstring)."""
    return study_main(ROBUSTNESS, argv)


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Run the command on parsed options (see :func:`main`)."""
    if args.wholebody_only:
        return wholebody.main(args, argv)
    command = "python -m hqp_benchmarks robustness " + shlex.join(argv)
    defaults = QUICK if args.quick else FULL
    episodes = args.episodes if args.episodes is not None else defaults["episodes"]
    steps = args.steps if args.steps is not None else defaults["steps"]
    out = Path(args.out)
    try:
        if episodes < 1 or steps < 1:
            raise hqp.errors.InvalidInputError(f"--episodes and --steps must be >= 1, got "
                                               f"{episodes} and {steps}")
        backends = _names(args.backends, hqp.plugins.available("backend"), "back-end")
        robots = _names(args.robots, available_robots(), "robot")
        out.mkdir(parents=True, exist_ok=True)
    except (hqp.errors.HqpError, OSError) as exc:
        return _usage_error(exc)
    machine = machine_info()
    t0 = time.perf_counter()
    stats = run(robots, backends, episodes=episodes, steps=steps, seed=args.seed,
                workers=args.workers, progress=not args.quiet)
    elapsed = time.perf_counter() - t0
    rows = aggregate(stats, backends, robots)
    gaps = damping.measure(damping.QUICK_COUNT if args.quick else damping.COUNT, args.seed)
    body = wholebody.section(quick=args.quick, seed=args.seed, progress=not args.quiet, out=out)
    conditions = Counter(c for s in stats if s.backend == backends[0] for c in s.conditions)
    settings = {"seed": args.seed, "robots": ", ".join(robots), "back-ends": ", ".join(backends),
                "episodes per robot": episodes, "steps per episode": steps,
                "workers": args.workers, "total steps": sum(s.steps for s in stats)}
    try:
        write_csv(out / "robustness.csv", rows)
        write_markdown(out / "robustness.md", rows, command=command, machine=machine,
                       settings=settings, elapsed=elapsed, kinds=conditions,
                       extra=[*damping.markdown(gaps), "", *body])
    except OSError as exc:
        return _usage_error(exc)
    best = next(ranking(rows).itertuples())
    print(f"hqp-bench robustness: {settings['total steps']} steps in {elapsed:.1f} s; "
          f"recommended default back-end: {best.backend} ({best.failures} failures, median "
          f"{best.step_time_median_ms:.3f} ms); written to {out / 'robustness.md'}",
          file=sys.stderr)
    return 0


def _usage_error(exc: Exception) -> int:
    """Print a refused option or an unwritable folder; the exit status 2."""
    hint = "; choose another folder with --out DIR" if isinstance(exc, OSError) else ""
    error(f"{exc}{hint}", "robustness")
    return 2


ROBUSTNESS = Study("robustness", "closed-loop robustness per QP back-end", DESCRIPTION,
                   add_arguments, _run)
