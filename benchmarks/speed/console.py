"""The console summary of a run."""

from __future__ import annotations

from collections.abc import Sequence

from tabulate import tabulate

from .humanoid import HEADER as HUMANOID_HEADER
from .humanoid import collision_cost
from .humanoid import table_rows as humanoid_rows
from .profile import Profile
from .tables import (
    MAIN_HEADER,
    SCALING_HEADER,
    failures,
    main_rows,
    phase_rows,
    scaling_rows,
    tracking_warnings,
    verdict_lines,
)
from .timing import Case


def print_console(info: dict[str, str], main_cases: Sequence[Case],
                   level_cases: Sequence[Case], dof_cases: Sequence[Case],
                   profiles: Sequence[Profile], humanoid_cases: Sequence[Case] = ()) -> None:
    """Print the run's tables (the main table without its error columns)."""
    print(f"\nmachine: {info['cpu']}; {info['cores']} cores; load "
          f"{info['load average (1, 5, 15 min)']} (start), {info['load average at the end']} "
          "(end)")
    for case in main_cases:
        print(f"\n{case.name}, 3 strict levels, joint limits on (µs per step):")
        print_table(MAIN_HEADER[:11], [r[:11] for r in main_rows(case)])
        for line in verdict_lines(case):
            print(line.replace("**", ""))
    if level_cases:
        print("\nlevels (manikin):")
        print_table(["levels"] + SCALING_HEADER, scaling_rows(level_cases))
    if dof_cases:
        print("\ndof (three levels):")
        print_table(["robot"] + SCALING_HEADER, scaling_rows(dof_cases))
    for case in humanoid_cases:
        print(f"\n{case.name} (µs per step; checks in mm / °):")
        print_table(HUMANOID_HEADER, humanoid_rows(case))
        for line in collision_cost(case):
            print(line[2:].replace("`", ""))
    for line in failures([*main_cases, *level_cases, *dof_cases, *humanoid_cases]):
        print(line)
    for line in tracking_warnings([*main_cases, *level_cases, *dof_cases, *humanoid_cases]):
        print("tracking:", line[2:])
    if profiles:
        print("\nwhere the step goes (µs per step, exclusive):")
        print_table(["phase"] + [p.label for p in profiles], phase_rows(profiles))


def print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """Print a table with left-aligned, space-padded columns."""
    print(tabulate(rows, header, tablefmt="plain", disable_numparse=True, stralign="left"))
