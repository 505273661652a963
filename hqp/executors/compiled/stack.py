"""The analytic stack of tasks by the compiled cascade (compiled executor)."""

from __future__ import annotations

import numpy as np

from hqp.executors.compiled.cascade import run_cascade
from hqp.executors.compiled.plan import plan_of
from hqp.problem import LevelReport, StepProblem, StepResult


def solve_stack(problem: StepProblem) -> StepResult | None:
    """The corrected algorithm 6 in one compiled call.

    Returns:
        The step, or None when a level's filter profile has no compiled form
        (the caller then runs the reference executor).

    """
    plan = plan_of(problem)
    if plan is None:
        return None
    S = problem.metric_factor
    z = problem.z
    Sinv = None if (S is None or z is None) else np.linalg.inv(S)
    run = run_cascade(problem.J, problem.dx, plan[0], plan[1], S, Sinv, z)
    reports = []
    residual, rank = run.residual, run.rank
    names, offsets, filters = problem.names, problem.offsets, problem.filters
    for i, (sv, damping) in enumerate(run.spectra()):
        reports.append(LevelReport(names[i], offsets[i + 1] - offsets[i], residual[i], sv,
                                   rank[i], damping, filters[i].threshold))
    return StepResult(dq=run.dq, levels=reports, scheme="stack", problem=problem,
                      executor="compiled")
