"""The hierarchical QP by the compiled executor.

Equality levels with compiled filter profiles (the common case) run in one
compiled call: each level's analytic step where it is feasible, else the
level's QP by the KKT-verified active set from the previous step's active
bounds. Inequality rows, or a level QP whose active set does not verify, go
to the QP back-end path (:mod:`hqp.executors.compiled.backend_cascade`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hqp.errors import NoSolutionFound
from hqp.executors.compiled.backend_cascade import Cascade, _residual
from hqp.executors.compiled.cascade import run_cascade
from hqp.executors.compiled.plan import plan_of
from hqp.executors.constants import CLIP_TOLERANCE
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


def solve_hqp(problem: StepProblem, backends: Sequence[QpBackend], null_damping: float,
              warm: HqpWarmStart, active_set_iterations: int,
              on_failure: str = "degrade") -> StepResult | None:
    """One hqp step; None when a filter profile has no compiled form.

    Args:
        problem: The step, with its joint bounds (or none).
        backends: The fallback chain: QP back-ends tried in order on a level
            the compiled active set cannot settle, until one returns a
            verified point (empty: none, a level the active set cannot
            settle fails).
        null_damping: μ of the free-motion damping (see :data:`~hqp.executors.constants.
            NULL_DAMPING`); below the tie-break the compiled cascade iterates
            to the exact optimum.
        warm: The previous step's :class:`HqpWarmStart`.
        active_set_iterations: KKT systems per active-set QP (0: every QP to
            the back-end).
        on_failure: ``"degrade"``: when every back-end fails at level k, keep
            what levels < k achieved (their point, then the regularisation
            over their remaining freedom), report the failure in level k's
            report and return ``status="degraded"``; ``"raise"``: raise.

    Raises:
        NoSolutionFound: Every back-end failed on a level (``on_failure="raise"``).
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
    return _backend_result(problem, backends, null_damping, warm, active_set_iterations,
                           on_failure)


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


def _backend_result(problem: StepProblem, backends: Sequence[QpBackend], null_damping: float,
                    warm: HqpWarmStart, active_set_iterations: int,
                    on_failure: str) -> StepResult:
    k, n = problem.k, problem.nv
    lb, ub = problem.lower, problem.upper
    points = {} if warm.points is None or warm.points.shape != (k, n) else {
        i + 1: warm.points[i] for i in range(k)}
    sides = {} if warm.sides is None or warm.sides.shape != (k + 1, n) else {
        i + 1: warm.sides[i] for i in range(k + 1)}
    cascade = Cascade(n, problem.metric_factor, lb, ub, backends, list(problem.joint_names),
                      points, null_damping, sides, active_set_iterations)
    levels = problem.levels
    reports: list[LevelReport] = []
    status = "ok"
    for i, lv in enumerate(levels, start=1):
        try:
            reports.append(cascade.level(i, lv))
        except NoSolutionFound as exc:
            if on_failure == "raise":
                raise
            # Levels < i are met exactly by the current point, which is
            # feasible: keep it for level i and below (the regularisation
            # below then picks the smallest such step over their freedom).
            status = "degraded"
            reports += [_failed_report(cascade, j, lv_j, exc, i)
                        for j, lv_j in enumerate(levels[i - 1:], start=i)]
            break
    reg = cascade.regularize(k + 1)
    dq = cascade.dq()
    if lb is not None:
        if status == "degraded":
            # The point of the levels above is feasible up to the back-ends'
            # noise, or δq = 0 when level 1 failed (then its pull-back of
            # joints outside their range is the box's nearest point).
            dq = np.clip(dq, lb, ub)
        else:
            try:
                dq = cascade.clip(dq, k + 1)
            except NoSolutionFound as exc:
                if on_failure == "raise":
                    raise
                excess = np.maximum(lb - dq, dq - ub).max(initial=0.0)
                status = "degraded"
                reg.status += (f"; degraded: the step left its bounds by {excess:.1e} "
                               f"(> {CLIP_TOLERANCE:.0e}), clipped ({exc.status})")
                dq = np.clip(dq, lb, ub)
    for lv, rep in zip(levels, reports, strict=True):
        rep.residual = _residual(lv, dq)
    y_end = cascade.y
    new_points = np.array([cascade.solutions.get(i, y_end) for i in range(1, k + 1)])
    new_sides = None
    if lb is not None:
        new_sides = np.zeros((k + 1, n), dtype=np.int8)
        for i, row in cascade.active_sets.items():
            new_sides[i - 1] = row
    return StepResult(dq=dq, levels=reports, scheme="hqp",
                      extras={"regularization": reg, "lower": lb, "upper": ub},
                      problem=problem, status=status, executor="compiled",
                      warm=HqpWarmStart(new_points, new_sides))


def _failed_report(cascade: Cascade, index: int, lv, exc: NoSolutionFound,
                   failed: int) -> LevelReport:
    """The report of level ``index`` of a degraded step (every back-end failed at ``failed``)."""
    if index == failed:
        status = (f"degraded: every QP back-end failed ({exc.status if not exc.attempts else ''}"
                  + " → ".join(f"{a}: {b}" for a, b in exc.attempts)
                  + "); kept the point of the levels above")
    else:
        status = f"degraded: not solved (every QP back-end failed at level {failed})"
    return LevelReport(name=lv.name, dim=lv.dim, residual=0.0, singular_values=np.zeros(0),
                       rank=0, damping=np.zeros(0), threshold=lv.filter.threshold,
                       active_bounds=cascade._active(cascade.dq()), status=status,
                       iterations=0, solve_time=0.0, qp_skipped=False)
