"""The hierarchical QP by the compiled executor.

Equality levels with compiled filter profiles (the common case) run in one
compiled call: each level's analytic step where it is feasible, else the
level's QP by the KKT-verified active set from the previous step's active
bounds. Inequality rows, or a level QP whose active set does not verify, go
to the QP back-end path (:mod:`hqp.executors.compiled.backend_cascade`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hqp.executors.compiled.backend_cascade import Cascade, _residual
from hqp.executors.compiled.cascade import run_cascade
from hqp.executors.compiled.plan import plan_of
from hqp.executors.constants import TIE_BREAK
from hqp.problem import LevelReport, StepProblem, StepResult
from hqp.qp import QpBackend


class HqpWarmStart(NamedTuple):
    """What one hqp step leaves for the next one to start from (read-only).

    Attributes:
        points: The point y after each level (k, nv), or None.
        sides: The bounds active after each level and the regularisation
            (k + 1, nv) int8: −1 lower, +1 upper, 0 inactive; or None.
    """

    points: np.ndarray | None
    sides: np.ndarray | None


NO_WARM_START = HqpWarmStart(None, None)
"""Start from nothing (the first step)."""

_MODES = ("unconstrained", "active set (KKT verified)")


def solve_hqp(problem: StepProblem, backend: QpBackend, null_damping: float,
              warm: HqpWarmStart, active_set_iterations: int) -> StepResult | None:
    """One hqp step; None when a filter profile has no compiled form.

    Args:
        problem: The step, with its joint bounds (or none).
        backend: The QP back-end of the levels the active set cannot settle.
        null_damping: μ of the free-motion damping (see :data:`~hqp.executors.constants.
            NULL_DAMPING`); below the tie-break the compiled cascade iterates
            to the exact optimum.
        warm: The previous step's :class:`HqpWarmStart`.
        active_set_iterations: KKT systems per active-set QP (0: every QP to
            the back-end).

    Raises:
        NoSolutionFound: The back-end failed on a level.
    """
    plan = plan_of(problem)
    if plan is None:
        return None
    k, n = problem.k, problem.nv
    lb, ub = problem.lower, problem.upper
    if problem.equality:
        guess = warm.sides
        run = run_cascade(problem.J, problem.dx, plan[0], plan[1], problem.metric_factor,
                          None, None, lb, ub, regularize=True, mu=null_damping,
                          guess=guess if guess is not None and guess.shape == (k + 1, n)
                          else None, max_iter=active_set_iterations)
        if run.status == 0:
            return _compiled_result(problem, run)
    return _backend_result(problem, backend, null_damping, warm, active_set_iterations)


def _compiled_result(problem: StepProblem, run) -> StepResult:
    names = problem.joint_names
    active, mode, iters, sides = run.active, run.mode, run.iterations, run.sides
    residual, rank = run.residual, run.rank
    offsets, filters, labels = problem.offsets, problem.filters, problem.names
    k = len(labels)
    reports = []
    for i, (sv, damping) in enumerate(run.spectra()):
        # LevelReport's fields in order (positional: cheaper in the hot path)
        reports.append(LevelReport(
            labels[i], offsets[i + 1] - offsets[i], residual[i], sv, rank[i], damping,
            filters[i].threshold,
            tuple(names[j] for j in np.flatnonzero(sides[i])) if active[i] else (),
            _MODES[mode[i]], iters[i], 0.0, not mode[i]))
    r = run.free
    ones, zeros = (_ONES[:r], _ZEROS[:r]) if r <= _ONES.size else (np.ones(r), np.zeros(r))
    reg = LevelReport("regularization", r, run.y_norm, ones, r, zeros, 0.0,
                      tuple(names[j] for j in np.flatnonzero(sides[k])) if active[k] else (),
                      _MODES[mode[k]], iters[k], 0.0, not mode[k])
    # run's arrays are new for every call: the warm start may keep views of them.
    return StepResult(run.dq, reports, "hqp",
                      {"regularization": reg, "lower": problem.lower, "upper": problem.upper},
                      problem, "ok", "compiled", HqpWarmStart(run.points(), sides))


# Read-only, shared by the regularisation reports of the compiled path.
_ONES = np.ones(512)
_ONES.flags.writeable = False
_ZEROS = np.zeros(512)
_ZEROS.flags.writeable = False


def _backend_result(problem: StepProblem, backend: QpBackend, null_damping: float,
                    warm: HqpWarmStart, active_set_iterations: int) -> StepResult:
    k, n = problem.k, problem.nv
    lb, ub = problem.lower, problem.upper
    points = {} if warm.points is None or warm.points.shape != (k, n) else {
        i + 1: warm.points[i] for i in range(k)}
    sides = {} if warm.sides is None or warm.sides.shape != (k + 1, n) else {
        i + 1: warm.sides[i] for i in range(k + 1)}
    cascade = Cascade(n, problem.metric_factor, lb, ub, backend, list(problem.joint_names),
                      points, max(null_damping, TIE_BREAK), sides, active_set_iterations)
    levels = problem.levels
    reports = [cascade.level(i, lv) for i, lv in enumerate(levels, start=1)]
    reg = cascade.regularize(k + 1)
    dq = cascade.dq()
    if lb is not None:
        dq = cascade.clip(dq, k + 1)
    for lv, rep in zip(levels, reports, strict=True):
        rep.residual = _residual(lv, dq)
    new_points = np.array([cascade.solutions[i] for i in range(1, k + 1)])
    new_sides = None
    if lb is not None:
        new_sides = np.zeros((k + 1, n), dtype=np.int8)
        for i, row in cascade.active_sets.items():
            new_sides[i - 1] = row
    return StepResult(dq=dq, levels=reports, scheme="hqp",
                      extras={"regularization": reg, "lower": lb, "upper": ub},
                      problem=problem, executor="compiled",
                      warm=HqpWarmStart(new_points, new_sides))
