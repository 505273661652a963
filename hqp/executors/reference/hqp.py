"""The hierarchical QP by the reference executor: exact, in numpy.

Each level's QP is solved exactly by :mod:`.lexicographic` (a finite
active-set method for positive semi-definite QPs, no tie-break, no row
relaxation), so with ``null_damping = 0`` and no filter every level's residual
is the lexicographic optimum. No warm start: the step depends on its problem
alone.
"""

from __future__ import annotations

import numpy as np

from hqp.executors.reference.lexicographic import LexLevel, solve_lexicographic
from hqp.problem import LevelReport, StepProblem, StepResult


def solve_hqp(problem: StepProblem, null_damping: float) -> StepResult:
    """One hqp step, exactly.

    Args:
        problem: The step, with its joint bounds (or none).
        null_damping: μ ≥ 0 of the free-motion damping of each level.
    """
    levels = []
    for i in range(problem.k):
        a, b = problem.offsets[i], problem.offsets[i + 1]
        lower = upper = None
        if not problem.level_equality(i):
            lower, upper = problem.row_lower[a:b], problem.row_upper[a:b]
        levels.append(LexLevel(problem.J[a:b], problem.dx[a:b], lower, upper,
                               problem.filters[i].damping))
    solution = solve_lexicographic(levels, problem.lower, problem.upper,
                                   problem.metric_factor, null_damping)
    names = problem.joint_names
    reports = [_report(problem.names[i], problem.offsets[i + 1] - problem.offsets[i],
                       problem.filters[i].threshold, lv, names)
               for i, lv in enumerate(solution.levels)]
    reg = solution.regularization
    reg_report = _report("regularization", int(reg.rank), 0.0, reg, names)
    return StepResult(dq=np.asarray(solution.dq, dtype=float), levels=reports, scheme="hqp",
                      extras={"regularization": reg_report, "lower": problem.lower,
                              "upper": problem.upper},
                      problem=problem, executor="reference")


def _report(name: str, dim: int, threshold: float, lv, joint_names) -> LevelReport:
    active = tuple(joint_names[j] for j in np.flatnonzero(lv.active))
    return LevelReport(name, dim, float(lv.residual), np.asarray(lv.singular_values),
                       int(lv.rank), np.asarray(lv.alpha2), threshold, active, lv.status,
                       int(lv.iterations), 0.0, lv.status == "unconstrained")
