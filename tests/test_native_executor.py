"""The native (C++) executor against the numpy reference executor (they share no code).

Both solve hqp exactly, so every number of the report that the mathematics
determines must agree to rounding: the step, each level's residual, singular
values, damping, rank and status, and the bounds active at the final step.
A level's own intermediate point (its active bounds and iteration count) is
only unique when the level's optimum is; where it is not, the two executors
may stop at different optimal points (their SVDs pick different bases of the
kernel, so rounding settles degenerate ties differently) and the lower levels
and the regularisation still end at the same step.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import hqp
import hqp.human
from hqp.errors import InvalidInputError, SlowPathWarning, UnsupportedTaskError
from hqp.robot import example_robot_urdf

FILTERS = [hqp.Filter(), hqp.Filter(0.8, 0.3), hqp.Filter(0.8, 0.3, profile="step")]
TOL = 1e-9


def random_problem(rng, trial):
    """Filter × bounds × metric × inequality rows × null damping, by trial index."""
    n = int(rng.integers(3, 16))
    filt = FILTERS[trial % 3]
    levels = []
    for m in rng.integers(1, 5, size=int(rng.integers(1, 4))):
        m = int(m)
        rank = int(rng.integers(1, m + 1)) if trial % 5 == 4 else m
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        dx = rng.normal(size=m)
        if (trial // 2) % 2 and rng.random() < 0.6:
            lo = np.where(rng.random(m) < 0.5, -np.inf, -0.1)
            hi = np.where(lo == -np.inf, 0.1, np.inf)
            eq = rng.random(m) < 0.25  # some equality rows inside an inequality level
            lo[eq], hi[eq] = 0.0, 0.0
            levels.append(hqp.LevelProblem(J, dx, filter=filt, lower=lo, upper=hi))
        else:
            levels.append(hqp.LevelProblem(J, dx, filter=filt))
    span = rng.uniform(0.02, 0.5, n)
    if trial % 7 == 6:  # a start outside the range: pulled back (lb > 0 somewhere)
        lower, upper = span * 0.1, span
    else:
        lower, upper = -span, span
    W = np.diag(rng.uniform(0.3, 3.0, n)) if trial % 4 == 3 else None
    if trial % 8 == 7:
        A = rng.normal(size=(n, n))
        W = A @ A.T + n * np.eye(n)
    mu = (0.0, 1e-3, 0.1)[trial % 3 - 1 if trial % 3 else 0]
    return levels, W, lower, upper, mu


def assert_reports_agree(a, b, scale=1.0):
    assert a.status == b.status, (a.name, a.status, b.status)
    assert a.rank == b.rank, (a.name, a.rank, b.rank)
    assert abs(a.residual - b.residual) <= TOL * scale, (a.name, a.residual, b.residual)
    np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=0, atol=TOL * scale)
    np.testing.assert_allclose(a.damping, b.damping, rtol=0, atol=TOL * scale)
    assert a.qp_skipped == b.qp_skipped


def test_native_hqp_equals_reference_on_random_problems(rng):
    """480 problems (n 3–15, 1–3 levels, every filter profile, equality and inequality rows,
    rank-deficient levels, diagonal and full metrics, starts outside the range, μ 0, 1e-3,
    0.1): the step and every level's report agree with the exact reference to 1e-9.

    One exception, which the mathematics allows: a level's filter damping acts on the
    level's own step from the point the levels above reached. When a level above has many
    optimal points (e.g. residual 0 with μ = 0) the two executors may stop at different ones,
    and a damped level below then ends elsewhere. So the problems whose filters damp nothing
    must agree exactly; those with damping must agree down to the first damped level, and
    may differ below it (measured: 2 of the 192 damped problems).
    """
    worst = 0.0
    ran_qp = 0
    path_dependent = 0
    damped_problems = 0
    for trial in range(480):
        levels, W, lower, upper, mu = random_problem(rng, trial)
        a = hqp.solve_levels(levels, "hqp", W, lower, upper, null_damping=mu, executor="native")
        b = hqp.solve_levels(levels, "hqp", W, lower, upper, null_damping=mu,
                             executor="reference")
        assert a.executor == "native", a.executor
        assert np.all(a.dq >= lower) and np.all(a.dq <= upper)
        damped = [i for i, x in enumerate(b.levels) if np.any(x.damping > 0)]
        damped_problems += bool(damped)
        if damped and not np.allclose(a.dq, b.dq, rtol=0, atol=TOL):
            first = damped[0]
            for x, y in zip(a.levels[:first + 1], b.levels, strict=False):
                assert x.rank == y.rank and x.status == y.status, trial
            for lv, x, y in zip(levels[:first], a.levels, b.levels, strict=False):
                assert_reports_agree(x, y, 1.0 + np.linalg.norm(lv.dx))
            path_dependent += 1
            continue
        worst = max(worst, float(np.abs(a.dq - b.dq).max()))
        np.testing.assert_allclose(a.dq, b.dq, rtol=0, atol=TOL, err_msg=str(trial))
        for lv, x, y in zip(levels, a.levels, b.levels, strict=True):
            assert_reports_agree(x, y, 1.0 + np.linalg.norm(lv.dx))
            ran_qp += not x.qp_skipped
        ra, rb = a.extras["regularization"], b.extras["regularization"]
        assert_reports_agree(ra, rb, 1.0 + np.linalg.norm(b.dq))
        assert ra.active_bounds == rb.active_bounds  # at the final step: unique
    assert worst <= TOL
    assert damped_problems >= 150  # measured: 192
    assert path_dependent <= 0.02 * damped_problems, path_dependent
    assert ran_qp > 200  # the level QPs ran, not only the analytic steps


@pytest.mark.parametrize("scheme", ["stack", "global"])
def test_native_analytic_schemes_equal_reference(rng, scheme):
    """The stack of tasks and the global scheme, with filters, rank-deficient levels, a
    metric and a null-space vector z: step and reports to 1e-9."""
    for trial in range(160):
        levels, W, _, _, _ = random_problem(rng, trial)
        levels = [hqp.LevelProblem(lv.J, lv.dx, filter=lv.filter) for lv in levels]
        n = levels[0].J.shape[1]
        z = rng.normal(size=n) if trial % 3 == 0 else None
        a = hqp.solve_levels(levels, scheme, W, z=z, executor="native")
        b = hqp.solve_levels(levels, scheme, W, z=z, executor="reference")
        assert a.executor == "native" and a.scheme == scheme
        np.testing.assert_allclose(a.dq, b.dq, rtol=0, atol=TOL, err_msg=str(trial))
        for x, y in zip(a.levels, b.levels, strict=True):
            assert_reports_agree(x, y, 1.0 + np.linalg.norm(b.dq))


def test_custom_profile_runs_on_the_reference_executor_and_says_so(rng):
    def soft(sigma, threshold, max_damping):
        return np.full_like(sigma, max_damping**2)

    J = rng.normal(size=(3, 6))
    with pytest.warns(SlowPathWarning, match="reference"):
        profile = hqp.Filter(0.1, 0.2, soft)
    levels = [hqp.LevelProblem(J, rng.normal(size=3), filter=profile)]
    for scheme, options in (("stack", {}), ("hqp", {"lower": -np.ones(6),
                                                    "upper": np.ones(6)})):
        a = hqp.solve_levels(levels, scheme, executor="native", **options)
        b = hqp.solve_levels(levels, scheme, executor="reference", **options)
        assert a.executor == "reference (a filter profile has no compiled form)"
        np.testing.assert_array_equal(a.dq, b.dq)


def test_inequality_rows_are_refused_by_the_native_stack(rng):
    J = rng.normal(size=(2, 5))
    lv = hqp.LevelProblem(J, rng.normal(size=2), lower=np.full(2, -0.1), upper=np.full(2, 0.1))
    with pytest.raises(UnsupportedTaskError):
        hqp.solve_levels([lv], "stack", executor="native")


def test_unknown_executor_names_the_native_one():
    with pytest.raises(InvalidInputError, match="native"):
        hqp.solve_levels([hqp.LevelProblem(np.eye(2), np.ones(2))], "stack", executor="numba")


def test_native_steps_from_threads_equal_the_serial_ones(rng):
    """The core releases the GIL: steps from several threads are those of a serial loop."""
    problems = [random_problem(rng, trial) for trial in range(40)]

    def solve(p):
        levels, W, lower, upper, mu = p
        return hqp.solve_levels(levels, "hqp", W, lower, upper, null_damping=mu,
                                executor="native").dq

    serial = [solve(p) for p in problems]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(solve, problems))
    for s, t in zip(serial, threaded, strict=True):
        np.testing.assert_array_equal(s, t)


def closed_loop(robot, q, make_stack, scheme, steps, **options):
    """Run the native scheme in closed loop; at every step the reference executor solves
    the same configuration. Returns the largest step difference and the final q."""
    native = hqp.make_scheme(scheme, robot, make_stack(), executor="native", **options)
    reference = hqp.make_scheme(scheme, robot, make_stack(), executor="reference", **options)
    worst = 0.0
    for _ in range(steps):
        a, b = native.step(q), reference.step(q)
        # the hqp scheme takes the fused native step (hqp.executors.native.step)
        assert a.executor.startswith("native") and b.executor == "reference"
        assert np.all(np.isfinite(a.dq))
        worst = max(worst, float(np.abs(a.dq - b.dq).max()))
        for x, y in zip(a.levels, b.levels, strict=True):
            assert x.status == y.status and x.rank == y.rank
            assert abs(x.residual - y.residual) <= TOL
        q = robot.integrate(q, a.dq)
    return worst, q


@pytest.mark.parametrize("scheme", ["hqp", "stack"])
def test_closed_loop_manikin_native_equals_reference(manikin, scheme):
    """A reach with gaze and a hand orientation, 40 steps, a filter on every level."""
    q0 = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q0, "right_palm")
    target = palm.translation + np.array([0.25, 0.1, 0.15])

    def make_stack():
        return [[hqp.make_task("translation", "right_palm", target=target, gain=0.3)],
                [hqp.make_task("gaze", "head", target=target, gain=0.3)],
                [hqp.make_task("orientation", "right_hand", target=palm.rotation, gain=0.3)]]

    worst, q = closed_loop(manikin, q0, make_stack, scheme, 40, filter=hqp.Filter(0.05, 0.05))
    assert worst <= TOL
    err = np.linalg.norm(manikin.frame_pose(q, "right_palm").translation - target)
    assert err < 0.5 * np.linalg.norm(target - palm.translation)


def test_closed_loop_floating_base_talos_native_equals_reference():
    """Talos (free flyer, 38 dof) under its joint limits: both feet held, the left hand
    reaching, a posture below; 25 hqp steps."""
    path = example_robot_urdf("talos_data/robots/talos_reduced.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    q0 = robot.neutral()
    feet = {f: robot.frame_pose(q0, f) for f in ("left_sole_link", "right_sole_link")}
    hand = robot.frame_pose(q0, "gripper_left_base_link").translation + [0.15, 0.1, 0.2]

    def make_stack():
        return [[hqp.make_task("frame", f, target=pose, gain=0.5) for f, pose in feet.items()],
                [hqp.make_task("translation", "gripper_left_base_link", target=hand,
                               gain=0.3)],
                [hqp.make_task("posture", q0, gain=0.1)]]

    worst, _ = closed_loop(robot, q0, make_stack, "hqp", 25, filter=hqp.Filter(0.02, 0.05))
    assert worst <= TOL


def test_batch_equals_one_call_per_problem_bit_for_bit(rng):
    """solve_hqp_batch on 2 and 3 threads returns, for each problem, exactly (bit for bit)
    what one solve_hqp call returns; a custom profile in the batch goes to the reference."""
    from hqp.executors.native import solve_hqp, solve_hqp_batch
    from hqp.problem import StepProblem
    from hqp.robot import resolve_metric

    problems = []
    for trial in range(60):
        levels, W, lower, upper, _ = random_problem(rng, trial)
        n = levels[0].J.shape[1]
        problems.append(StepProblem.from_levels(levels, resolve_metric(W, n), lower, upper))

    def soft(sigma, threshold, max_damping):
        return np.full_like(sigma, max_damping**2)

    with pytest.warns(SlowPathWarning, match="reference"):
        profile = hqp.Filter(0.1, 0.2, soft)
    custom = [hqp.LevelProblem(rng.normal(size=(2, 5)), rng.normal(size=2), filter=profile)]
    problems.insert(7, StepProblem.from_levels(custom, None, -np.ones(5), np.ones(5)))
    serial = [solve_hqp(p, 1e-3) for p in problems[:7] + problems[8:]]
    for threads in (2, 3):
        batch = solve_hqp_batch(problems, 1e-3, threads=threads)
        assert batch[7].executor.startswith("reference")
        for one, many in zip(serial, batch[:7] + batch[8:], strict=True):
            assert many.executor == "native"
            np.testing.assert_array_equal(one.dq, many.dq)
            for x, y in zip(one.levels + [one.extras["regularization"]],
                            many.levels + [many.extras["regularization"]], strict=True):
                assert (x.residual, x.rank, x.status, x.iterations, x.active_bounds) == (
                    y.residual, y.rank, y.status, y.iterations, y.active_bounds)
                np.testing.assert_array_equal(x.singular_values, y.singular_values)
    assert solve_hqp_batch([], 0.0) == []
    with pytest.raises(InvalidInputError):
        solve_hqp_batch(problems, 0.0, threads=0)


def test_rounding_of_an_accepted_point_is_not_an_infeasible_start():
    """A level's accepted point with an inertia metric may sit 7e-12 outside a bound
    (S Z u against S y); the next level starts from it instead of calling it a bug.
    The robustness benchmark's manikin episode 6 met it at step 12 (native default)."""
    from hqp_benchmarks.robustness import episodes as ep

    draw = ep.draw_episode("manikin", 0, 6)
    assert draw.metric == "inertia"
    stats = ep.run_episode(draw, "daqp", 100, ("daqp",))  # the schedule depends on it
    assert not stats.exceptions, stats.exceptions
    assert stats.steps == 100 and stats.nan == 0
