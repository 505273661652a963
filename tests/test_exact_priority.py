"""The exact lexicographic reference executor against an independent brute force.

:func:`hqp.executors.reference.lexicographic.solve_lexicographic` must reach,
level by level, the exact lexicographic optimum: what
:func:`tests.lexref.reference_lexicographic` finds by enumerating active sets
(no code shared). Five seeded random categories, 300 problems each, plus the
analytic stack where no bound binds.
"""

from __future__ import annotations

import numpy as np
import pytest
from lexref import RefLevel, reference_lexicographic

import hqp
from hqp.errors import BoundsError, ShapeError
from hqp.executors.reference.lexicographic import (
    LexLevel,
    active_set_qp,
    solve_lexicographic,
)

COUNT = 300
TOL = 1e-9


def _metric(rng, n):
    """(W, S) with S Sᵀ = W⁻¹, or (None, None) half of the time."""
    if rng.random() < 0.5:
        return None, None
    A = rng.standard_normal((n, n))
    W = A @ A.T + 0.5 * n * np.eye(n)
    return W, np.linalg.inv(np.linalg.cholesky(W)).T


def _box(rng, n, outside=False):
    lb = -rng.uniform(0.05, 1.0, n)
    ub = rng.uniform(0.05, 1.0, n)
    if outside:  # some joints outside their range: the box excludes 0
        for j in rng.choice(n, size=rng.integers(1, n + 1), replace=False):
            if rng.random() < 0.5:
                lb[j] = rng.uniform(0.01, 0.5)
                ub[j] = lb[j] + rng.uniform(0.0, 0.5)
            else:
                ub[j] = -rng.uniform(0.01, 0.5)
                lb[j] = ub[j] - rng.uniform(0.0, 0.5)
    return lb, ub


def _check_against_reference(levels, lb, ub, W, S):
    """Solve both ways; return the worst relative gap; assert the properties."""
    sol = solve_lexicographic([LexLevel(*lv) for lv in levels], lb, ub, S)
    ref = reference_lexicographic([RefLevel(*lv) for lv in levels], lb, ub, W)
    assert np.all(np.isfinite(sol.dq))
    assert np.all(sol.dq >= lb - 1e-12) and np.all(sol.dq <= ub + 1e-12)
    worst = 0.0
    for lv, res, ref_res in zip(levels, sol.levels, ref.residuals, strict=True):
        assert res.status in ("unconstrained", "optimal", "no freedom"), res.status
        scale = np.linalg.norm(lv[1]) + 1.0
        gap = (res.residual - ref_res) / scale
        assert gap <= TOL, f"level worse than the exact optimum by {gap:.2e} (priority inversion)"
        assert gap >= -TOL, f"level better than the exact optimum by {-gap:.2e}: reference bug?"
        worst = max(worst, abs(gap))
    # The final δq is unique (the last level is strictly convex).
    assert np.linalg.norm(sol.dq - ref.dq) <= 1e-7 * (1 + np.linalg.norm(ref.dq))
    return worst


def _levels(rng, n, k, rows=(1, 3)):
    return [(rng.standard_normal((m, n)), 2.0 * rng.standard_normal(m))
            for m in rng.integers(rows[0], rows[1] + 1, size=k)]


# ------------------------------------------------------------------ categories
def test_feasible_with_bounds_reaches_zero_residual():
    """(a) dx = J δq_true with δq_true in the box: every level can reach 0."""
    rng = np.random.default_rng(1)
    for _ in range(COUNT):
        n = int(rng.integers(2, 9))
        k = int(rng.integers(1, 4))
        lb, ub = _box(rng, n, outside=rng.random() < 0.3)
        dq_true = rng.uniform(lb, ub)
        _, S = _metric(rng, n)
        levels = []
        for m in rng.integers(1, 4, size=k):
            J = rng.standard_normal((m, n))
            levels.append(LexLevel(J, J @ dq_true))
        sol = solve_lexicographic(levels, lb, ub, S)
        assert np.all(sol.dq >= lb - 1e-12) and np.all(sol.dq <= ub + 1e-12)
        for lv, res in zip(levels, sol.levels, strict=True):
            assert res.residual <= TOL * (np.linalg.norm(lv.dx) + 1.0), res


def test_conflicting_levels_with_bounds_match_reference():
    """(b) random dx: each level's residual is the exact optimum, none inverted."""
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(COUNT):
        n = int(rng.integers(2, 5))
        lb, ub = _box(rng, n)
        W, S = _metric(rng, n)
        worst = max(worst, _check_against_reference(_levels(rng, n, int(rng.integers(1, 4))),
                                                    lb, ub, W, S))
    assert worst <= TOL


def _inequality_level(rng, n):
    m = int(rng.integers(1, 4))
    J = rng.standard_normal((m, n))
    dx = 2.0 * rng.standard_normal(m)
    lower = np.zeros(m)
    upper = np.zeros(m)
    for i in range(m):
        kind = rng.integers(4)
        if kind == 0:  # equality row
            continue
        if kind == 1:  # one-sided
            lower[i], upper[i] = -np.inf, rng.uniform(-1.0, 1.0)
        elif kind == 2:
            lower[i], upper[i] = rng.uniform(-1.0, 1.0), np.inf
        else:  # a band
            lower[i] = rng.uniform(-1.0, 0.5)
            upper[i] = lower[i] + rng.uniform(0.0, 1.0)
    return (J, dx, lower, upper)


def test_inequality_rows_match_reference():
    """(c) inequality rows (bands, one-sided, mixed with equalities) at some levels."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(COUNT):
        n = int(rng.integers(2, 5))
        k = int(rng.integers(1, 4))
        lb, ub = _box(rng, n, outside=rng.random() < 0.2)
        W, S = _metric(rng, n)
        levels = [_inequality_level(rng, n) if rng.random() < 0.5 else _levels(rng, n, 1)[0]
                  for _ in range(k)]
        if all(len(lv) == 2 for lv in levels):
            levels[int(rng.integers(k))] = _inequality_level(rng, n)
        worst = max(worst, _check_against_reference(levels, lb, ub, W, S))
    assert worst <= TOL


def test_degenerate_problems_match_reference():
    """(d) many joints pushed to bounds, rank-deficient J, duplicated rows, fixed joints."""
    rng = np.random.default_rng(4)
    worst = 0.0
    for trial in range(COUNT):
        n = int(rng.integers(2, 6))
        lb, ub = _box(rng, n)
        if trial % 5 == 0:  # a joint fixed (lb = ub)
            j = rng.integers(n)
            lb[j] = ub[j] = rng.uniform(lb[j], ub[j])
        W, S = _metric(rng, n)
        levels = []
        for _ in range(int(rng.integers(1, 4))):
            m = int(rng.integers(1, 4))
            rank = int(rng.integers(1, min(m, n) + 1))
            J = rng.standard_normal((m, rank)) @ rng.standard_normal((rank, n))
            if rng.random() < 0.3 and n > 1:  # exact zeros: joints no task moves
                J[:, rng.integers(n)] = 0.0
            # Far outside the box: most joints end up at a bound.
            far = np.where(rng.random(n) < 0.5, ub, lb) * rng.uniform(2.0, 6.0, n)
            levels.append((J, J @ far + 0.1 * rng.standard_normal(m)))
        if rng.random() < 0.5 and levels:  # a row repeated, within and across levels
            J0, d0 = levels[0]
            levels[0] = (np.vstack([J0, J0[:1]]), np.concatenate([d0, d0[:1]]))
            levels.append((J0[:1].copy(), d0[:1] + rng.standard_normal(1)))
        worst = max(worst, _check_against_reference(levels, lb, ub, W, S))
    assert worst <= TOL


def test_starts_outside_the_limits_match_reference():
    """(e) lb > 0 or ub < 0 for some joints: δq = 0 is infeasible at level 1."""
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(COUNT):
        n = int(rng.integers(2, 5))
        lb, ub = _box(rng, n, outside=True)
        W, S = _metric(rng, n)
        levels = _levels(rng, n, int(rng.integers(1, 4)))
        if rng.random() < 0.3:
            levels[-1] = _inequality_level(rng, n)
        worst = max(worst, _check_against_reference(levels, lb, ub, W, S))
    assert worst <= TOL


def test_smallest_failing_case_of_the_qp_cascade():
    """One level, an exact solution inside the box: the QP cascade left 4.4e-5."""
    J = np.array([[0.5, 0.8, -0.7], [0.4, 0.5, -0.6]])
    dx = J @ np.array([1.28, 0.26, 0.2])
    lb, ub = -0.05 * np.ones(3), np.array([1.33, 0.31, 0.25])
    sol = solve_lexicographic([LexLevel(J, dx)], lb, ub)
    assert sol.levels[0].residual <= 1e-12
    assert np.all(sol.dq >= lb) and np.all(sol.dq <= ub)
    assert sol.levels[0].status == "optimal"  # the analytic step leaves the box


# ----------------------------------------------------------- the analytic stack
def _stack_problem(rng, n, k, small_sigma=False):
    out = []
    for m in rng.integers(1, 4, size=k):
        m = int(m)
        J = rng.standard_normal((m, n))
        if small_sigma:  # singular values across the filter's threshold
            U, _, Vt = np.linalg.svd(J, full_matrices=False)
            J = U @ np.diag(rng.uniform(0.02, 1.0, U.shape[1])) @ Vt
        out.append((J, rng.standard_normal(m)))
    return out


def test_without_bounds_equals_the_stack():
    rng = np.random.default_rng(6)
    for trial in range(COUNT):
        n = int(rng.integers(2, 9))
        levels = _stack_problem(rng, n, int(rng.integers(1, 5)))
        if trial % 3 == 0:  # rank-deficient and duplicated rows too
            J0, d0 = levels[0]
            levels.append((np.vstack([J0, J0]), np.concatenate([d0, d0 + 1.0])))
        W, S = _metric(rng, n)
        stack = hqp.solve_levels([hqp.LevelProblem(J, dx) for J, dx in levels], scheme="stack",
                                 W=W)
        sol = solve_lexicographic([LexLevel(J, dx) for J, dx in levels], None, None, S)
        assert np.linalg.norm(sol.dq - stack.dq) <= 1e-10 * (1 + np.linalg.norm(stack.dq))
        assert all(r.status in ("unconstrained", "no freedom") for r in sol.levels)


@pytest.mark.parametrize("wide_box", [False, True])
def test_filter_without_active_bounds_equals_the_filtered_stack(wide_box):
    rng = np.random.default_rng(7)
    filt = hqp.Filter(0.3, 0.1)
    damped = 0
    for _ in range(COUNT):
        n = int(rng.integers(3, 9))
        levels = _stack_problem(rng, n, int(rng.integers(1, 4)), small_sigma=True)
        W, S = _metric(rng, n)
        stack = hqp.solve_levels([hqp.LevelProblem(J, dx, filter=filt) for J, dx in levels],
                                 scheme="stack", W=W)
        lb = ub = None
        if wide_box:
            # Wide for the point after every level, not only the last: hqp equals the
            # stack when no level's step leaves the box.
            reach = np.abs(stack.dq)
            for i in range(1, len(levels)):
                part = hqp.solve_levels([hqp.LevelProblem(J, dx, filter=filt)
                                         for J, dx in levels[:i]], scheme="stack", W=W)
                reach = np.maximum(reach, np.abs(part.dq))
            span = reach + rng.uniform(0.1, 1.0, n)
            lb, ub = -span, span
        sol = solve_lexicographic([LexLevel(J, dx, damping=filt.damping) for J, dx in levels],
                                  lb, ub, S)
        damped += sum(bool(np.any(r.alpha2 > 0)) for r in sol.levels)
        assert np.linalg.norm(sol.dq - stack.dq) <= 1e-10 * (1 + np.linalg.norm(stack.dq))
    assert damped > COUNT // 4  # the filter did act


def test_null_damping_is_accepted_and_keeps_the_box():
    rng = np.random.default_rng(8)
    for _ in range(50):
        n = int(rng.integers(2, 6))
        lb, ub = _box(rng, n, outside=rng.random() < 0.3)
        _, S = _metric(rng, n)
        levels = [LexLevel(*lv) for lv in _levels(rng, n, 2)]
        sol = solve_lexicographic(levels, lb, ub, S, null_damping=1e-3)
        assert np.all(np.isfinite(sol.dq))
        assert np.all(sol.dq >= lb) and np.all(sol.dq <= ub)


# ------------------------------------------------------------------ mechanics
def test_iteration_cap_returns_a_status_not_a_loop():
    rng = np.random.default_rng(9)
    n = 6
    R, b = rng.standard_normal((n, n)), 10.0 * rng.standard_normal(n)
    G = np.eye(n)
    x, status, iters = active_set_qp(R, b, G, -0.1 * np.ones(n), 0.1 * np.ones(n),
                                     np.zeros(n), max_iter=2)
    assert status == "iteration limit" and iters == 2
    assert np.all(np.isfinite(x)) and np.all(np.abs(x) <= 0.1 + 1e-15)
    x, status, _ = active_set_qp(R, b, G, -0.1 * np.ones(n), 0.1 * np.ones(n), np.zeros(n))
    assert status == "optimal"
    # KKT: the gradient is balanced by the active bounds, with the right signs.
    grad = R.T @ (R @ x - b)
    at_hi, at_lo = x >= 0.1 - 1e-12, x <= -0.1 + 1e-12
    free = ~(at_hi | at_lo)
    assert np.all(np.abs(grad[free]) <= 1e-9)
    assert np.all(grad[at_hi] <= 1e-9) and np.all(grad[at_lo] >= -1e-9)


def test_reports_active_bounds_and_slacks():
    J = np.array([[1.0, 1.0]])
    sol = solve_lexicographic(
        [LexLevel(J, np.array([5.0])),
         LexLevel(np.array([[1.0, -1.0]]), np.array([0.0]), np.array([-np.inf]),
                  np.array([-3.0]))],
        -np.ones(2), np.ones(2))
    np.testing.assert_array_equal(sol.levels[0].active, [1, 1])
    assert sol.levels[0].residual == pytest.approx(3.0)
    # x1 − x2 ≤ −3 cannot hold at (1, 1): slack 3, kept at the final point.
    assert sol.levels[1].slack == pytest.approx([3.0])
    assert sol.levels[1].residual == pytest.approx(3.0)


def test_bad_input_raises():
    J = np.ones((1, 2))
    with pytest.raises(BoundsError):
        solve_lexicographic([LexLevel(J, np.ones(1))], np.ones(2), np.zeros(2))
    with pytest.raises(ShapeError):
        solve_lexicographic([LexLevel(J, np.ones(2))], None, None)
