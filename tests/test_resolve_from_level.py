"""The native cascade solved again from a level on equals a whole new solve.

A linearity check re-solves a step with the δX of the levels below a disagreeing task
scaled; ``hqp_native::ResumableHqp`` keeps the levels above as the first solve left
them and runs the cascade from the first scaled level only.
:func:`hqp.executors.native.run.solve_hqp_again` runs that entry: on seeded random
problems (equality and inequality rows, rank-deficient levels, active joint bounds,
filters, μ > 0, metrics) its step is :func:`~hqp.executors.native.run.solve_hqp`'s on
the changed problem from the same warm start to 1e-12, and the reference executor's to
1e-9; the levels' reports agree.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_metric

import hqp
from hqp.errors import InvalidInputError
from hqp.executors.native import run
from hqp.executors.reference.hqp import solve_hqp as reference
from hqp.problem import LevelProblem, StepProblem

EXACT = 1e-12
REFERENCE = 1e-9


def _problem(rng: np.random.Generator) -> StepProblem:
    """A random hierarchy: 2–4 levels of 1–4 rows on 5–9 joints, a third of the levels
    with inequality rows, rank deficiency, tight joint bounds, filters, a metric."""
    n, k = int(rng.integers(5, 10)), int(rng.integers(2, 5))
    levels = []
    for i in range(k):
        m = int(rng.integers(1, 5))
        rank = int(rng.integers(1, m + 1))
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        dx = rng.normal(size=m)
        lower = upper = None
        if rng.random() < 0.35:
            lower, upper = np.zeros(m), np.zeros(m)
            rows = rng.random(m) < 0.7
            upper[rows] = np.inf  # J δq − δX ≥ 0 on those rows
        flt = hqp.Filter(0.3, 0.1) if rng.random() < 0.4 else hqp.Filter()
        levels.append(LevelProblem(J, dx, filter=flt, lower=lower, upper=upper,
                                   name=f"level {i + 1}"))
    box = rng.uniform(0.05, 0.4, n)
    W = random_metric(rng, n, int(rng.integers(0, 3)))
    if W is not None and W.ndim == 1:  # joint weights: the diagonal metric
        W = np.diag(W)
    return StepProblem.from_levels(levels, W=W, lower=-box, upper=box)


def _scaled(problem: StepProblem, start: int, scales: np.ndarray) -> np.ndarray:
    """problem.dx with level i ≥ start's rows times scales[i] (the check's halvings)."""
    dx = problem.dx.copy()
    for i in range(start, problem.k):
        a, b = problem.offsets[i], problem.offsets[i + 1]
        dx[a:b] *= scales[i]
    return dx


def _same_levels(a, b, tol, where):
    for i, (x, y) in enumerate(zip(a.levels, b.levels, strict=True)):
        assert x.rank == y.rank, (where, i)
        np.testing.assert_allclose(x.residual, y.residual, rtol=0, atol=tol,
                                   err_msg=f"{where}, level {i + 1}")
        np.testing.assert_allclose(x.singular_values, y.singular_values, rtol=0, atol=tol,
                                   err_msg=f"{where}, level {i + 1}")


@pytest.mark.parametrize("seed", range(6))
def test_a_re_solve_from_a_level_is_the_whole_solve(seed):
    rng = np.random.default_rng(1000 + seed)
    compared = 0
    for trial in range(40):
        problem = _problem(rng)
        mu = float(rng.choice([0.0, 1e-3]))
        first = run.solve_hqp(problem, mu)
        start = int(rng.integers(1, problem.k)) if problem.k > 1 else 0
        scales = np.where(rng.random(problem.k) < 0.5, 0.5, rng.choice([0.0, 0.25]))
        dx = _scaled(problem, start, scales)
        changed = problem._replace(dx=dx)
        again = run.solve_hqp_again(problem, dx, start, mu, first.warm)
        whole = run.solve_hqp(changed, mu, warm=first.warm)
        where = f"seed {seed}, trial {trial}, from level {start + 1}"
        np.testing.assert_allclose(again.dq, whole.dq, rtol=0, atol=EXACT, err_msg=where)
        _same_levels(again, whole, EXACT, where)
        np.testing.assert_allclose(again.dq, reference(changed, mu).dq, rtol=0,
                                   atol=REFERENCE, err_msg=where)
        assert np.all(again.dq >= changed.lower) and np.all(again.dq <= changed.upper)
        compared += 1
    assert compared == 40


def test_the_levels_above_keep_the_first_solve_exactly():
    """The levels before the re-solved one report the first solve's numbers bit for bit:
    they were not solved again."""
    rng = np.random.default_rng(7)
    problem = _problem(rng)
    while problem.k < 3:
        problem = _problem(rng)
    first = run.solve_hqp(problem, 1e-3)
    dx = _scaled(problem, 2, np.full(problem.k, 0.5))
    again = run.solve_hqp_again(problem, dx, 2, 1e-3, first.warm)
    for i in range(2):
        np.testing.assert_array_equal(again.levels[i].singular_values,
                                      first.levels[i].singular_values)
        assert again.levels[i].rank == first.levels[i].rank


def test_a_re_solve_that_changes_a_level_above_is_refused():
    rng = np.random.default_rng(3)
    problem = _problem(rng)
    while problem.k < 2:
        problem = _problem(rng)
    dx = problem.dx.copy()
    dx[0] += 1.0  # level 1 changed: a re-solve from level 2 would keep the wrong level 1
    with pytest.raises(InvalidInputError, match="before level 1"):
        run.solve_hqp_again(problem, dx, 1, 0.0)
    with pytest.raises(InvalidInputError, match="from_level"):
        run.solve_hqp_again(problem, problem.dx, problem.k, 0.0)
    with pytest.raises(InvalidInputError, match="shape"):
        run.solve_hqp_again(problem, problem.dx[:-1], 0, 0.0)


@pytest.mark.parametrize("seed", range(3))
def test_a_kept_step_re_solves_as_a_linearity_check_does(seed):
    """KeptHqp (the pipeline's linearity check): its solve is solve_hqp's bit for bit; each
    re-solve, from the first level whose factor changed since the last, is a whole solve
    of the scaled problem from the last solve's warm start (1e-12) and the reference's."""
    rng = np.random.default_rng(2000 + seed)
    for trial in range(30):
        problem = _problem(rng)
        mu = float(rng.choice([0.0, 1e-3]))
        kept = run.KeptHqp.of(problem, mu, (), "degrade", run.NO_WARM_START)
        first = kept.solve()
        plain = run.solve_hqp(problem, mu)
        np.testing.assert_array_equal(first.dq, plain.dq)
        last, factors = first, np.ones(problem.k)
        for attempt in range(3):  # halvings below a level, then the levels below at rest
            level = int(rng.integers(0, problem.k))
            factors = factors.copy()
            factors[level:] *= 0.0 if attempt == 2 else 0.5
            scaled = problem._replace(dx=_scaled(problem, 0, factors))
            again = kept.again(scaled, factors.tolist(), last.warm)
            whole = run.solve_hqp(scaled, mu, warm=last.warm)
            where = f"seed {seed}, trial {trial}, attempt {attempt}, from level {level + 1}"
            np.testing.assert_allclose(again.dq, whole.dq, rtol=0, atol=EXACT, err_msg=where)
            _same_levels(again, whole, EXACT, where)
            np.testing.assert_allclose(again.dq, reference(scaled, mu).dq, rtol=0,
                                       atol=REFERENCE, err_msg=where)
            last = again
