"""Command line: ``python -m hqp_benchmarks speed [--quick] [--out DIR] [--only SECTION] ...``."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from ..common.cli import PROG, Study, study_main
from ..common.machine import load_average, machine_info
from .batch import run_batch
from .console import print_console
from .hierarchies import FAMILIES, run_family
from .hierarchies import report_lines as hierarchy_lines
from .hierarchies import write_csv_file as write_hierarchy_csv
from .humanoid import run_humanoid
from .problems import (
    SWING_AT_LIMITS,
    arm_problem,
    chain_problem,
    manikin_problem,
    talos_problem,
)
from .profile import Profile, profile_scheme
from .report import command_line, write_report
from .solvers import hqp_factory, main_factories, ordered_backends, scaling_factories, stack_factory
from .timing import Case, run_cases, short

RESULTS = Path(__file__).resolve().parent.parent / "results"
"""Default output folder."""

SECTIONS = ("table", "levels", "dof", "batch", "humanoid", "profile", "hierarchies")
"""``hierarchies``: general hierarchies as matrices (:mod:`.hierarchies`); run alone
(``--only hierarchies``) it writes its own files and leaves ``speed.md`` as it is."""


DESCRIPTION = ("Per-step speed of hqp's schemes, placo and pink on one moving-reach "
               "problem, growth with levels and dof, a standing humanoid and a profile; "
               "writes speed.md, speed.csv, speed_profile.csv and speed_humanoid.csv.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``speed`` (see ``--help``)."""
    parser.add_argument("--steps", type=int, default=None,
                        help="timed steps per solver (default 2000; 200 with --quick)")
    parser.add_argument("--quick", action="store_true",
                        help="a fast check: 200 steps, 20 warm-up steps, 4 blocks")
    parser.add_argument("--warmup", type=int, default=None,
                        help="untimed steps per solver first (default 200; 20 with --quick)")
    parser.add_argument("--rounds", type=int, default=None,
                        help="interleaved blocks the timed steps are split into "
                             "(default 10; 4 with --quick)")
    parser.add_argument("--out", type=Path, default=RESULTS,
                        help="output folder (default: benchmarks/results)")
    parser.add_argument("--only", action="append", choices=SECTIONS, default=None,
                        help="run only this section (repeatable; default: all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the block order")
    parser.add_argument("--hierarchies", type=int, default=None,
                        help="random problems per hierarchy family (default 40; 10 with "
                             "--quick)")


FULL = {"steps": 2000, "warmup": 200, "rounds": 10, "hierarchies": 40}
"""The defaults of the sizes; :data:`QUICK` with ``--quick``."""
QUICK = {"steps": 200, "warmup": 20, "rounds": 4, "hierarchies": 10}


def _resolve(args: argparse.Namespace, parser: argparse.ArgumentParser) -> argparse.Namespace:
    """Fill the ``--quick``-dependent defaults and check the sizes."""
    for name, default in (QUICK if args.quick else FULL).items():
        if getattr(args, name) is None:
            setattr(args, name, default)
    if args.steps < 1 or args.warmup < 0 or args.rounds < 1 or args.hierarchies < 1:
        parser.error("--steps, --rounds and --hierarchies must be >= 1, --warmup >= 0")
    args.sections = tuple(dict.fromkeys(args.only or SECTIONS))
    return args


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Command-line options of ``speed`` with their defaults filled (see ``--help``)."""
    parser = argparse.ArgumentParser(prog=f"{PROG} speed", description=DESCRIPTION)
    add_arguments(parser)
    return _resolve(parser.parse_args(argv), parser)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the speed benchmark; print the tables and write them to ``--out``.

    Args:
        argv: Command-line arguments without the program name; None reads
            ``sys.argv[1:]``.

    Returns:
        0 on success (missed targets are reported, not an error); 1 when
        neither ``stack`` nor ``hqp`` could run in any measured case.
    """
    return study_main(SPEED, argv)


def run(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Run the speed benchmark on parsed options (see :func:`main`)."""
    args = _resolve(args, parser)
    args.argv = argv
    log = print
    horizon = args.warmup + args.steps + 1
    info = machine_info()
    log(f"speed: {args.steps} steps after {args.warmup} warm-up steps, {args.rounds} blocks; "
        f"sections: {', '.join(args.sections)}")
    free = manikin_problem(horizon).with_levels(3)
    at_limits = manikin_problem(horizon, SWING_AT_LIMITS).with_levels(3)
    backends = ordered_backends()

    main_cases: list[Case] = []
    if "table" in args.sections:
        log("main table: manikin, three levels (free reach, and at the limits); a 7-dof arm")
        arm = arm_problem(horizon)
        if arm is None:
            log("  the arm skipped: example-robot-data is not installed")
        main_cases = run_cases("main", [(p.name, p, main_factories(p, backends))
                                        for p in (free, at_limits, arm) if p is not None],
                               args, args.seed, log)
    level_cases: list[Case] = []
    if "levels" in args.sections:
        log("levels: manikin, 1 to 6 levels")
        full = manikin_problem(horizon)
        subs = [full.with_levels(n) for n in range(1, len(full.tasks) + 1)]
        level_cases = run_cases("levels", [(str(len(p.tasks)), p, scaling_factories(p))
                                           for p in subs], args, args.seed + 1, log)
    dof_cases: list[Case] = []
    if "dof" in args.sections:
        log("dof: manikin, Talos, 60-dof chain")
        problems = [free, talos_problem(horizon), chain_problem(horizon)]
        if problems[1] is None:
            log("  Talos skipped: example-robot-data is not installed")
        dof_cases = run_cases("dof", [(p.name, p, scaling_factories(p)) for p in problems
                                      if p is not None], args, args.seed + 2, log)
    batch = None
    if "batch" in args.sections:
        log("batch: hqp.step_batch on manikin schemes, 1 and 2 threads")
        batch = run_batch(manikin_problem(horizon).with_levels(3), args.steps, args.warmup,
                          args.rounds)
        log("  " + ", ".join(f"{t} thread(s) {batch.rate(t):.0f} steps/s"
                             for t in sorted(batch.wall_s)))
    humanoid_cases: list[Case] = []
    if "humanoid" in args.sections:
        log("humanoid: standing Talos, floating base, feet + CoM + self-collision")
        humanoid_cases = run_humanoid(args, args.seed + 3, log)
    profiles: list[Profile] = []
    if "profile" in args.sections:
        log("profile: stack and hqp")
        for label, make in (("stack", stack_factory(free)), ("hqp", hqp_factory(free)),
                            (f"hqp, swing ×{SWING_AT_LIMITS:g}", hqp_factory(at_limits))):
            try:
                profiles.append(profile_scheme(label, make, args.steps, args.warmup))
            except Exception as exc:  # noqa: BLE001
                log(f"  profile of {label} failed: {type(exc).__name__}: {short(exc)}")
    hierarchy_runs = []
    if "hierarchies" in args.sections:
        log("hierarchies: solve_levels on random general hierarchies")
        for i, family in enumerate(FAMILIES):
            hierarchy_runs.append(run_family(family, args.hierarchies, args.rounds,
                                             args.seed + 10 + i))
            r = hierarchy_runs[-1]
            log(f"  {family.name}: median {r.stat('median'):.1f} µs, max gap "
                f"{r.worst_gap:.1e}, {r.fallbacks} to the back-ends, {len(r.errors)} errors")
    info["load average at the end"] = ", ".join(f"{x:.2f}" for x in load_average())
    if args.sections == ("hierarchies",):
        return _write_hierarchies(args, info, hierarchy_runs, log)

    md_path, csv_path = write_report(args.out, info, args, main_cases, level_cases, dof_cases,
                                     profiles, humanoid_cases,
                                     hierarchy_lines(hierarchy_runs, command_line(args.argv)),
                                     batch)
    if hierarchy_runs:
        write_hierarchy_csv(args.out / "speed_hierarchies.csv", hierarchy_runs)
    print_console(info, main_cases, level_cases, dof_cases, profiles, humanoid_cases)
    log(f"\nwrote {md_path}, {csv_path}, {csv_path.with_name('speed_profile.csv')}"
        + (f" and {csv_path.with_name('speed_humanoid.csv')}" if humanoid_cases else ""))
    cases = [*main_cases, *level_cases, *dof_cases]
    ran = any(c.timings[s].ok for c in cases for s in ("stack", "hqp") if s in c.timings)
    return 0 if ran or not cases else 1


def _write_hierarchies(args: argparse.Namespace, info: dict[str, str], runs, log) -> int:
    """``--only hierarchies``: ``speed_hierarchies.md`` and ``.csv``, speed.md untouched."""
    args.out.mkdir(parents=True, exist_ok=True)
    md = ["# General hierarchies as matrices", "", "## Machine", ""]
    md += [f"- {k}: {v}" for k, v in info.items()]
    md += [""] + hierarchy_lines(runs, command_line(args.argv))
    md_path = args.out / "speed_hierarchies.md"
    md_path.write_text("\n".join(md), encoding="utf-8")
    write_hierarchy_csv(args.out / "speed_hierarchies.csv", runs)
    log("\n".join(hierarchy_lines(runs, command_line(args.argv))))
    log(f"wrote {md_path} and {md_path.with_suffix('.csv')}")
    return 0


SPEED = Study("speed", "per-step timing against placo and pink", DESCRIPTION, add_arguments, run)
