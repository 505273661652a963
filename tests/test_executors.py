"""The native executor against the reference executor (they share no code)."""

from __future__ import annotations

import numpy as np
import pytest

import hqp

FILTERS = [hqp.Filter(), hqp.Filter(0.8, 0.3), hqp.Filter(0.8, 0.3, profile="step")]


def random_levels(rng, n, dims, filt, rank_deficient=False):
    levels = []
    for m in dims:
        rank = int(rng.integers(1, m + 1)) if rank_deficient else m
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        levels.append(hqp.LevelProblem(J, rng.normal(size=m), filter=filt))
    return levels


def random_stack(rng, trial, filt):
    n = int(rng.integers(4, 25))
    dims = tuple(int(m) for m in rng.integers(1, 8, size=int(rng.integers(1, 5))))
    levels = random_levels(rng, n, dims, filt, rank_deficient=trial % 2 == 1)
    W = np.diag(rng.uniform(0.3, 3.0, n)) if trial % 3 == 2 else None
    z = rng.normal(size=n) if trial % 4 == 3 else None
    return levels, W, z


@pytest.mark.parametrize("scheme", ["stack", "global"])
@pytest.mark.parametrize("filt", FILTERS, ids=["exact", "continuous", "step"])
def test_native_equals_reference_on_random_stacks(rng, scheme, filt):
    """Same δq, singular values, ranks, damping and residuals on 40 random stacks per
    filter (120 per scheme): rank-deficient, conflicting, weighted, with z (1e-10)."""
    for trial in range(40):
        levels, W, z = random_stack(rng, trial, filt)
        fast = hqp.solve_levels(levels, scheme, W, z=z, executor="native")
        ref = hqp.solve_levels(levels, scheme, W, z=z, executor="reference")
        assert (fast.executor, ref.executor) == ("native", "reference")
        np.testing.assert_allclose(fast.dq, ref.dq, atol=1e-10)
        assert len(fast.levels) == len(ref.levels)
        for a, b in zip(fast.levels, ref.levels, strict=True):
            np.testing.assert_allclose(a.singular_values, b.singular_values, atol=1e-10)
            np.testing.assert_allclose(a.damping, b.damping, atol=1e-10)
            assert a.rank == b.rank
            assert a.residual == pytest.approx(b.residual, abs=1e-10)


@pytest.mark.parametrize("scheme", ["stack", "global", "hqp"])
def test_an_executor_that_does_not_exist_is_refused(ur5, scheme):
    """executor="compiled", "numba" and other names that are no executor: InvalidInputError
    listing the executors, from a scheme on a robot and from solve_levels; the configuration
    is left as it was and the default scheme then steps on the native core."""
    q = ur5.neutral()
    before = q.copy()
    task = hqp.make_task("posture", target=q + 0.1)
    for name in ("compiled", "numba", "", None):
        with pytest.raises(hqp.errors.InvalidInputError, match="'native'.*'reference'"):
            hqp.make_scheme(scheme, ur5, [[task]], executor=name)
        with pytest.raises(hqp.errors.InvalidInputError, match="'native'.*'reference'"):
            hqp.solve_levels([hqp.LevelProblem(np.eye(2), np.ones(2))], scheme,
                             lower=-np.ones(2) if scheme == "hqp" else None,
                             upper=np.ones(2) if scheme == "hqp" else None, executor=name)
    np.testing.assert_array_equal(q, before)
    # "native" or, for hqp on built-in tasks, "native (fused step)": the same core
    assert hqp.make_scheme(scheme, ur5, [[task]]).step(q).executor.startswith("native")


def test_custom_profile_runs_on_the_reference_executor_and_says_so(rng):
    """A custom profile has no compiled form: the reference runs, the result says so, and a
    custom copy of a built-in profile gives the built-in's step."""
    def continuous_copy(sigma, threshold, max_damping):
        return hqp.filtering.continuous_profile(sigma, threshold, max_damping)

    with pytest.warns(hqp.errors.SlowPathWarning, match="continuous_copy"):
        custom = hqp.Filter(0.8, 0.3, profile=continuous_copy)
    levels = random_levels(rng, 10, (3, 3, 3), custom)
    res = hqp.solve_levels(levels)
    assert res.executor.startswith("reference") and "compiled form" in res.executor
    builtin = [hqp.LevelProblem(lv.J, lv.dx, filter=hqp.Filter(0.8, 0.3)) for lv in levels]
    fast = hqp.solve_levels(builtin)
    assert fast.executor == "native"
    np.testing.assert_allclose(res.dq, fast.dq, atol=1e-12)


def test_a_name_registered_again_is_not_taken_for_the_builtin(rng):
    """Re-registering "step" to another function must not run the built-in formula."""
    original = hqp.filtering.step_profile
    try:
        with pytest.warns(hqp.errors.SlowPathWarning, match="'step'"):
            hqp.plugins.register("filter_profile", "step",
                                 lambda s, eps, lam: np.full_like(s, lam**2), replace=True)
        f = hqp.Filter(1e-6, 0.5, profile="step")  # damps every σ by 0.25
        levels = random_levels(rng, 8, (3,), f)
        res = hqp.solve_levels(levels)
        assert res.executor.startswith("reference")
        np.testing.assert_allclose(res.levels[0].damping, 0.25)
    finally:
        hqp.plugins.register("filter_profile", "step", original, replace=True)


def test_far_bounds_hqp_equals_stack_on_both_executors(rng):
    """With bounds that never bind, hqp is the stack of tasks on either executor."""
    for trial in range(30):
        levels, _, _ = random_stack(rng, trial, FILTERS[trial % 3])
        n = levels[0].J.shape[1]
        free = hqp.solve_levels(levels, "stack").dq
        big = 10.0 * (1.0 + np.abs(free).max())
        for executor in ("native", "reference"):
            res = hqp.solve_levels(levels, "hqp", lower=np.full(n, -big), upper=np.full(n, big),
                                   executor=executor)
            np.testing.assert_allclose(res.dq, free, atol=1e-9)


def _bounded_problem(rng, trial):
    """A random bounded problem: exactly feasible, conflicting or rank-deficient."""
    kind = ("feasible", "conflicting", "rank-deficient")[trial % 3]
    n = int(rng.integers(3, 13))
    dims = [int(m) for m in rng.integers(1, 4, size=int(rng.integers(1, 4)))]
    target = rng.uniform(-0.5, 0.5, n)
    levels = []
    for m in dims:
        rank = int(rng.integers(1, m + 1)) if kind == "rank-deficient" else m
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        levels.append(hqp.LevelProblem(J, J @ target if kind == "feasible" else
                                       rng.normal(size=m)))
    if kind == "feasible":  # an exact solution inside the box
        lower = np.minimum(target, 0.0) - rng.uniform(0.0, 0.05, n)
        upper = np.maximum(target, 0.0) + rng.uniform(0.0, 0.05, n)
    else:  # a box that cuts the unconstrained step
        free = hqp.solve_levels(levels, "stack").dq
        half = np.abs(free) * rng.uniform(0.2, 0.9, n) + 1e-3
        lower, upper = -half, half
    W = np.diag(rng.uniform(0.3, 3.0, n)) if trial % 4 == 3 else None
    return levels, W, lower, upper


def test_native_hqp_is_exact_without_damping(rng):
    """null_damping=0: every level's residual is the exact lexicographic optimum (1e-9).

    The native executor (the default) against the reference
    executor on 330 bounded problems, n 3–12, 1–3 levels, a diagonal metric on
    a quarter of them; and no level below the reference where the levels above
    it agree (no priority inversion).
    """
    worst = 0.0
    for trial in range(330):
        levels, W, lower, upper = _bounded_problem(rng, trial)
        c = hqp.solve_levels(levels, "hqp", W, lower, upper, null_damping=0.0)
        r = hqp.solve_levels(levels, "hqp", W, lower, upper, null_damping=0.0,
                             executor="reference")
        assert c.executor == "native"
        assert np.all(c.dq >= lower) and np.all(c.dq <= upper)
        for lv, a, b in zip(levels, c.levels, r.levels, strict=True):
            tol = 1e-9 * (1.0 + np.linalg.norm(lv.dx))
            gap = a.residual - b.residual
            worst = max(worst, abs(gap) / (1.0 + np.linalg.norm(lv.dx)))
            assert gap >= -tol, (trial, "priority inversion", a.residual, b.residual)
            assert gap <= tol, (trial, a.residual, b.residual, [x.status for x in c.levels])
    assert worst <= 1e-9


def _inequality_problem(rng):
    n = int(rng.integers(4, 13))
    levels = []
    for m in rng.integers(1, 5, size=int(rng.integers(1, 4))):
        J, dx = rng.normal(size=(m, n)), rng.normal(size=m)
        if rng.random() < 0.5:
            lo = np.where(rng.random(m) < 0.5, -np.inf, -0.1)
            levels.append(hqp.LevelProblem(J, dx, lower=lo, upper=np.where(lo == -np.inf,
                                                                            0.1, np.inf)))
        else:
            levels.append(hqp.LevelProblem(J, dx))
    return levels, rng.uniform(0.05, 0.5, n)


def test_inequality_levels_native_exact_without_damping(rng):
    """null_damping=0, no filter: levels with inequality rows (the native core's carried rows
    and slacks) meet the exact reference to 1e-9·(1+‖dx‖) on every level (measured: ~5e-13),
    and no level beats it where the levels above agree (no priority inversion)."""
    for trial in range(120):
        levels, span = _inequality_problem(rng)
        fast = hqp.solve_levels(levels, "hqp", lower=-span, upper=span, null_damping=0.0)
        ref = hqp.solve_levels(levels, "hqp", lower=-span, upper=span, null_damping=0.0,
                               executor="reference")
        assert fast.executor == "native" and fast.status == "ok"
        assert np.all(np.abs(fast.dq) <= span + 1e-12)
        for a, b, lv in zip(fast.levels, ref.levels, levels, strict=True):
            tol = 1e-9 * (1.0 + np.linalg.norm(lv.dx))
            assert abs(a.residual - b.residual) <= tol, (trial, a.residual, b.residual,
                                                         a.status)


def test_inequality_levels_native_near_the_exact_reference(rng):
    """With the default damping, levels with inequality rows stay near the exact (undamped)
    reference: held to 1e-4 (relative) here; and the native first level
    never beats the exact optimum (that would be a reference bug)."""
    worst = 0.0
    for _ in range(120):
        levels, span = _inequality_problem(rng)
        fast = hqp.solve_levels(levels, "hqp", lower=-span, upper=span)
        ref = hqp.solve_levels(levels, "hqp", lower=-span, upper=span, executor="reference")
        assert np.all(np.abs(fast.dq) <= span + 1e-12) and np.all(np.abs(ref.dq) <= span + 1e-12)
        scale = 1.0 + np.linalg.norm(levels[0].dx)
        assert fast.levels[0].residual >= ref.levels[0].residual - 1e-9 * scale
        for a, b, lv in zip(fast.levels, ref.levels, levels, strict=True):
            worst = max(worst, abs(a.residual - b.residual) / (1.0 + np.linalg.norm(lv.dx)))
    assert worst <= 1e-4
