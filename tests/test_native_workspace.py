"""The native cascade's reused arrays leave nothing behind: a solve after solves of other
shapes (other sizes, levels, bounds and warm starts on the same pooled workspace) is the
solve on fresh arrays, bit for bit, and so are the threads of a batch."""

from __future__ import annotations

import numpy as np

import hqp
from hqp.executors.native import solve_hqp, solve_hqp_batch


def _problem(rng, n: int, k: int, bounded: bool) -> hqp.StepProblem:
    """k random levels on n variables, inequality rows at every level, optional joint box."""
    levels = []
    for _ in range(k):
        m = int(rng.integers(1, 6))
        J = rng.normal(size=(m, n))
        lower = np.where(rng.random(m) < 0.4, 0.0, -rng.uniform(0.0, 0.5, m))
        upper = np.where(lower == 0.0, 0.0, rng.uniform(0.0, 0.5, m))
        levels.append(hqp.LevelProblem(J, rng.normal(size=m), lower=lower, upper=upper))
    box = (np.full(n, -0.4), np.full(n, 0.4)) if bounded else (None, None)
    return hqp.StepProblem.from_levels(levels, lower=box[0], upper=box[1])


def _same(a: hqp.StepResult, b: hqp.StepResult) -> None:
    np.testing.assert_array_equal(a.dq, b.dq)
    assert [lv.residual for lv in a.levels] == [lv.residual for lv in b.levels]
    assert [lv.rank for lv in a.levels] == [lv.rank for lv in b.levels]
    for x, y in zip(a.levels, b.levels, strict=True):
        np.testing.assert_array_equal(x.singular_values, y.singular_values)
        np.testing.assert_array_equal(x.damping, y.damping)
        assert (x.status, x.iterations, x.active_bounds) == (y.status, y.iterations,
                                                             y.active_bounds)


def test_a_solve_after_other_shapes_is_the_first_solve(rng):
    problems = [_problem(rng, n, k, bounded)
                for n, k, bounded in [(6, 2, True), (15, 4, True), (3, 1, False), (6, 2, True),
                                      (25, 5, True), (15, 3, False)]]
    first = [solve_hqp(p, 0.01) for p in problems]
    warm = [solve_hqp(p, 0.01, warm=f.warm) for p, f in zip(problems, first, strict=True)]
    for _ in range(2):  # the pool's workspaces now hold every shape's arrays
        for p, f, w in zip(problems[::-1], first[::-1], warm[::-1], strict=True):
            _same(solve_hqp(p, 0.01), f)
            _same(solve_hqp(p, 0.01, warm=f.warm), w)


def test_batch_threads_give_the_serial_solves(rng):
    problems = [_problem(rng, n, 3, True) for n in (4, 9, 4, 16, 9, 4, 16, 9)]
    serial = [solve_hqp(p, 0.0) for p in problems]
    for threads in (1, 2):
        for got, want in zip(solve_hqp_batch(problems, 0.0, threads=threads), serial,
                             strict=True):
            _same(got, want)
