"""The native executor's warm start: the same step as a cold start, in fewer iterations.

Each level's QP starts from the working set it ended with in the previous
step and keeps that point only where it meets the KKT conditions; where the
level's optimum is unique (the default null damping > 0) the warm and the
cold step must agree to 1e-9, and the warm one must take fewer active-set
iterations when the bounds bind from step to step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

import hqp
import hqp.human
from hqp.executors.native import NativeWarmStart
from hqp.schemes.hqp import solve_hqp


def _iterations(result):
    return sum(lv.iterations for lv in result.levels) + \
        result.extras["regularization"].iterations


def _wrist_at_limits_loop(robot, steps):
    """(StepProblem, scheme) of a closed loop that drives the forearm and wrist to their limits."""
    q = hqp.human.rest_configuration(robot)
    palm = robot.frame_pose(q, "right_palm").translation
    R0 = robot.frame_pose(q, "right_hand").rotation
    T = hqp.make_task("translation", "right_palm", target=palm)
    O = hqp.make_task("orientation", "right_hand", target=R0)
    G = hqp.make_task("gaze", "head", target=palm + [0.3, 0.0, 0.0])
    scheme = hqp.make_scheme("hqp", robot, [[T], [O], [G]])
    problems = []
    for k in range(steps):
        angle = 1.6 * np.sin(k / 12.0)  # far beyond the forearm and wrist ranges
        target = palm + 0.1 * np.array([np.sin(k / 9.0), np.cos(k / 11.0) - 1.0, 0.0])
        T.set_target(target)
        O.set_target(pin.exp3(np.array([angle, 0.5 * angle, 0.0])) @ R0)
        G.set_target(target + [0.3, 0.0, 0.0])
        result = scheme.step(q)
        problems.append(result.problem)
        q = robot.integrate(q, result.dq)
    return problems, scheme


def test_warm_steps_equal_cold_steps_in_fewer_iterations(manikin):
    """On 60 manikin steps with the wrist at its limits (QPs on most steps), the step warm-
    started from the previous one equals the cold step to 1e-9 and the warm run takes fewer
    active-set iterations; a warm start is what every native step returns."""
    problems, scheme = _wrist_at_limits_loop(manikin, 60)
    chain, mu = scheme.backends, scheme.null_damping
    warm, warm_iters, cold_iters, qp_steps = None, 0, 0, 0
    for problem in problems:
        w = solve_hqp(problem, chain, mu, warm, True, "native")
        c = solve_hqp(problem, chain, mu, None, True, "native")
        assert w.executor == c.executor == "native"
        assert isinstance(w.warm, NativeWarmStart)
        np.testing.assert_allclose(w.dq, c.dq, rtol=0, atol=1e-9)
        warm_iters += _iterations(w)
        cold_iters += _iterations(c)
        qp_steps += any(not lv.qp_skipped for lv in c.levels)
        warm = w.warm
    assert qp_steps >= 30, qp_steps  # the QPs ran: the warm start had work to do
    assert warm_iters < cold_iters, (warm_iters, cold_iters)


def test_a_warm_start_of_another_problem_is_ignored(manikin, rng):
    """A warm start whose working sets do not fit the problem (another stack, or sizes that
    are not sizes) starts cold: the step is the cold step, bit for bit."""
    problems, scheme = _wrist_at_limits_loop(manikin, 12)
    chain, mu = scheme.backends, scheme.null_damping
    levels = [hqp.LevelProblem(rng.normal(size=(2, 5)), rng.normal(size=2))]
    other = hqp.solve_levels(levels, "hqp", lower=-0.01 * np.ones(5), upper=0.01 * np.ones(5))
    assert isinstance(other.warm, NativeWarmStart)
    # Sizes that add up but are not sizes (a hand-made warm start) are no warm start either.
    forged = NativeWarmStart(np.ones(3, dtype=np.int32), np.array([-1, 2, 1, 1], dtype=np.int32))
    for problem in problems:
        b = solve_hqp(problem, chain, mu, None, True, "native")
        for warm in (other.warm, forged):
            a = solve_hqp(problem, chain, mu, warm, True, "native")
            assert np.array_equal(a.dq, b.dq)


def _level_with_free_inequality_directions(seed, shift=0.0):
    """(levels, lower, upper) of a seeded two-level matrix hierarchy whose first level mixes
    equality and inequality rows under tight joint bounds: its optimum is not unique (the
    damped directions exclude the inequality rows), so which optimal point it returns
    decides what the damped level below measures its step from. ``shift`` moves the
    targets, as the next step of a loop would."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 10))
    m_e, m_i = int(rng.integers(1, 3)), int(rng.integers(2, 4))
    J = rng.normal(size=(m_e + m_i, n))
    dx = rng.normal(size=m_e + m_i)
    lo = np.concatenate([np.zeros(m_e), -rng.uniform(0.0, 1.0, m_i)])
    hi = np.concatenate([np.zeros(m_e), rng.uniform(0.0, 1.0, m_i)])
    m2 = int(rng.integers(2, 4))
    J2, dx2 = rng.normal(size=(m2, n)), 2.0 * rng.normal(size=m2)
    b = np.where(rng.random(n) < 0.4, rng.uniform(0.02, 0.1, n), rng.uniform(0.5, 1.0, n))
    moved = np.random.default_rng(seed + 10_000)
    dx = dx + shift * moved.normal(size=dx.size)
    dx2 = dx2 + shift * moved.normal(size=m2)
    return [hqp.LevelProblem(J, dx, lower=lo, upper=hi), hqp.LevelProblem(J2, dx2)], -b, b


def test_a_warm_start_does_not_choose_among_optimal_points():
    """Seed 41, warm-started from the step before: the first level's optimum is not unique
    and the guessed rows give another optimum than the cold iteration's; the native core
    kept it and the damped second level moved by 3.8e-6 rad. Warm and cold must both give
    the level's least-norm optimum (the reference executor's rule), hence one step."""
    levels, lb, ub = _level_with_free_inequality_directions(41)
    before = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub)
    levels, lb, ub = _level_with_free_inequality_directions(41, 0.05)
    cold = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub)
    warm = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, warm=before.warm)
    exact = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, executor="reference")
    assert cold.levels[0].iterations > 1  # the first level's QP ran
    np.testing.assert_allclose(cold.dq, exact.dq, rtol=0, atol=1e-9)
    np.testing.assert_allclose(warm.dq, cold.dq, rtol=0, atol=1e-12)


def _negated(warm: NativeWarmStart) -> NativeWarmStart:
    return NativeWarmStart(-warm.working, warm.lengths)


def test_warm_starts_pay_and_never_change_the_step():
    """120 seeded hierarchies, each solved from the working sets of the same problem, of the
    problem one step before, of that one negated, and of random sides: every one gives the
    cold δq to 1e-9 (which equals the reference's on every fifth). The right guesses take fewer
    KKT systems than cold starts; the negated ones more (a wrong guess is detected, paid
    for, and changes nothing)."""
    rng = np.random.default_rng(7)
    own = previous = negated = cold_total = 0
    for seed in range(120):
        levels, lb, ub = _level_with_free_inequality_directions(seed)
        before = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub)
        levels, lb, ub = _level_with_free_inequality_directions(seed, 0.05)
        cold = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub)
        if seed % 5 == 0:
            exact = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub,
                                     executor="reference")
            np.testing.assert_allclose(cold.dq, exact.dq, rtol=0, atol=1e-9)
        random = NativeWarmStart(rng.integers(-1, 2, cold.warm.working.size).astype(np.int32),
                                 cold.warm.lengths)
        counts = []
        for guess in (cold.warm, before.warm, _negated(cold.warm), random):
            warm = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, warm=guess)
            np.testing.assert_allclose(warm.dq, cold.dq, rtol=0, atol=1e-9,
                                       err_msg=f"seed {seed}")
            counts.append(_iterations(warm))
        cold_total += _iterations(cold)
        own, previous, negated = own + counts[0], previous + counts[1], negated + counts[2]
    assert own < cold_total and previous < cold_total, (own, previous, cold_total)
    assert negated > cold_total, (negated, cold_total)


def _undamped_level_above_a_filtered_one(seed, shift=0.0):
    """(levels, lower, upper): an equality level with a kernel under tight joint bounds
    above a near-singular level whose filter damps; with ``null_damping=0`` the first
    level's optimum is a set (its kernel is free) and the filter below acts on the step
    from the point chosen. ``shift`` moves the targets as a loop's next step would."""
    rng = np.random.default_rng(seed)
    n, m1, m2 = int(rng.integers(5, 9)), int(rng.integers(1, 4)), int(rng.integers(2, 4))
    J, dx = rng.normal(size=(m1, n)), 2.0 * rng.normal(size=m1)
    J2, dx2 = rng.normal(size=(m2, n)), 2.0 * rng.normal(size=m2)
    J2[-1] = J2[0] + 1e-2 * rng.normal(size=n)
    b = np.where(rng.random(n) < 0.4, rng.uniform(0.02, 0.1, n), rng.uniform(0.3, 0.6, n))
    moved = np.random.default_rng(seed + 10_000)
    dx = dx + shift * moved.normal(size=m1)
    dx2 = dx2 + shift * moved.normal(size=m2)
    return [hqp.LevelProblem(J, dx),
            hqp.LevelProblem(J2, dx2, filter=hqp.Filter(0.3, 0.1))], -b, b


def test_without_damping_a_warm_start_does_not_choose_in_a_kernel():
    """Seeds 83 and 91 (μ = 0): the warm point of the first level was an optimum, not the
    only one, and the filtered level below moved by 4.8e-6 and 1.3e-2 rad. A warm point is
    kept only where it is the QP's only optimum; the step is the cold one, the
    reference's."""
    for seed in (83, 91):
        levels, lb, ub = _undamped_level_above_a_filtered_one(seed)
        before = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0)
        levels, lb, ub = _undamped_level_above_a_filtered_one(seed, 0.05)
        cold = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0)
        warm = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0,
                                warm=before.warm)
        exact = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0,
                                 executor="reference")
        assert cold.levels[0].iterations > 1, seed  # the first level's QP ran
        np.testing.assert_allclose(cold.dq, exact.dq, rtol=0, atol=1e-9, err_msg=str(seed))
        np.testing.assert_allclose(warm.dq, cold.dq, rtol=0, atol=1e-12, err_msg=str(seed))


def _undamped_hierarchy(seed, shift=0.0):
    """(levels, lower, upper): two to four levels of equality and inequality rows under
    joint bounds, no filter (with ``null_damping=0`` no level damps its step), so that a
    level's optimum is a set wherever its rows leave directions free. ``shift`` moves the
    targets as a loop's next step would."""
    rng = np.random.default_rng(seed)
    moved = np.random.default_rng(seed + 10_000)
    n = int(rng.integers(4, 10))
    levels = []
    for _ in range(int(rng.integers(2, 5))):
        m = int(rng.integers(1, 4))
        J, dx = rng.normal(size=(m, n)), rng.normal(size=m) + shift * moved.normal(size=m)
        equality = rng.random(m) < 0.3
        lo, hi = -rng.uniform(0.0, 0.5, m), rng.uniform(0.0, 0.5, m)
        lo[equality] = hi[equality] = 0.0
        levels.append(hqp.LevelProblem(J, dx, lower=lo, upper=hi))
    b = rng.uniform(0.05, 0.5, n)
    return levels, -b, b


def test_without_damping_any_optimum_of_a_level_gives_the_step():
    """μ = 0 and no filter: no level's QP depends on the point the level above returned
    (only on the set it leaves), so the core takes any optimum there (no least-norm
    choice, warm points kept). 150 seeded hierarchies, warm-started from the step before,
    from their own working sets and from random sides: every step is the cold one and the
    reference's to 1e-9."""
    rng = np.random.default_rng(3)
    for seed in range(150):
        levels, lb, ub = _undamped_hierarchy(seed)
        before = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0)
        levels, lb, ub = _undamped_hierarchy(seed, 0.05)
        cold = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0)
        exact = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub, null_damping=0.0,
                                 executor="reference")
        assert cold.executor == "native", seed
        np.testing.assert_allclose(cold.dq, exact.dq, rtol=0, atol=1e-9, err_msg=str(seed))
        random = NativeWarmStart(rng.integers(-1, 2, cold.warm.working.size).astype(np.int32),
                                 cold.warm.lengths)
        for guess in (before.warm, cold.warm, random):
            warm = hqp.solve_levels(levels, scheme="hqp", lower=lb, upper=ub,
                                    null_damping=0.0, warm=guess)
            np.testing.assert_allclose(warm.dq, cold.dq, rtol=0, atol=1e-9, err_msg=str(seed))


def _captured_whole_body_step():
    """(StepProblem, NativeWarmStart) of step 10 of a Romeo whole-body loop (feet,
    com_support and self_collision on level 1, a hand frame, gaze, posture): its hand
    level's QP meets dependent working rows, whose multipliers are a least-squares solve."""
    data = np.load(Path(__file__).parent / "data" / "romeo_whole_body_step.npz")
    o = data["offsets"]
    levels = [hqp.LevelProblem(data["J"][a:b], data["dx"][a:b],
                               filter=hqp.Filter(float(t), float(d)),
                               lower=data["row_lower"][a:b], upper=data["row_upper"][a:b])
              for a, b, t, d in zip(o[:-1], o[1:], data["threshold"], data["max_damping"],
                                    strict=True)]
    problem = hqp.StepProblem.from_levels(levels, lower=data["lower"], upper=data["upper"])
    return problem, NativeWarmStart(data["working"], data["lengths"])


def test_a_warm_solve_repeated_gives_one_answer_bit_for_bit():
    """The same problem from the same warm start, solved 30 times in one process, gives one
    δq to the bit: no solve may read memory another left behind (a rank-revealing
    factorisation whose cut-off is set after it was computed reads reflectors it never
    wrote)."""
    problem, warm = _captured_whole_body_step()
    answers = {solve_hqp(problem, warm=warm).dq.tobytes() for _ in range(30)}
    cold = solve_hqp(problem)
    assert len(answers) == 1
    np.testing.assert_allclose(np.frombuffer(answers.pop()), cold.dq, rtol=0, atol=1e-9)
def _reach_loop(seed, steps):
    """(levels, lower, upper) per step of a closed loop toward targets out of reach: two
    task levels and a posture level on n joints whose ranges the task drives them into, so
    that the joints at their limits change from step to step."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 16))
    J1, J2 = rng.normal(size=(3, n)), rng.normal(size=(2, n))
    t1, t2 = 3.0 * rng.normal(size=3), 3.0 * rng.normal(size=2)
    q_min, q_max = -rng.uniform(0.1, 0.6, n), rng.uniform(0.1, 0.6, n)
    q, out = np.zeros(n), []
    for k in range(steps):
        drift = 1.0 + 0.02 * np.sin(k / 3.0)
        levels = [hqp.LevelProblem(J1 * drift, t1 - J1 @ q),
                  hqp.LevelProblem(J2, t2 - J2 @ q),
                  hqp.LevelProblem(np.eye(n), -q)]
        lower, upper = np.maximum(q_min - q, -0.05), np.minimum(q_max - q, 0.05)
        out.append((levels, lower, upper))
        q = q + hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper,
                                 executor="reference").dq
    return out


def _sides(warm: NativeWarmStart, i: int) -> np.ndarray:
    """QP ``i``'s working set in a warm start."""
    a = int(warm.lengths[:i].sum())
    return warm.working[a: a + int(warm.lengths[i])]


def test_a_partly_right_warm_start_pays_and_never_changes_the_step():
    """Closed loops toward unreachable targets (the joints at their limits change from step
    to step, μ > 0: every level's QP has one optimum). Where a QP's working set changed
    since the step before, the previous one is not its optimum; the active set then starts
    from the part of it the start can hold and drops wrong rows one at a time: on those QPs
    the warm starts take fewer iterations than cold ones in total, and every warm step is
    the cold step and the reference's to 1e-9."""
    changed_warm = changed_cold = changed = 0
    for seed in range(12):
        warm = None
        for levels, lower, upper in _reach_loop(seed, 15):
            w = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper, warm=warm)
            c = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper)
            exact = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper,
                                     executor="reference")
            assert w.executor == c.executor == "native"
            np.testing.assert_allclose(w.dq, c.dq, rtol=0, atol=1e-9, err_msg=str(seed))
            np.testing.assert_allclose(c.dq, exact.dq, rtol=0, atol=1e-9, err_msg=str(seed))
            if warm is not None:
                reports = [*w.levels, w.extras["regularization"]]
                cold_reports = [*c.levels, c.extras["regularization"]]
                for i, (rw, rc) in enumerate(zip(reports, cold_reports, strict=True)):
                    before, after = _sides(warm, i), _sides(w.warm, i)
                    if before.size and before.size == after.size and \
                            not np.array_equal(before, after):
                        changed += 1
                        changed_warm += rw.iterations
                        changed_cold += rc.iterations
            warm = w.warm
    assert changed >= 20, changed  # the working sets did change: the partial start ran
    assert changed_warm < changed_cold, (changed_warm, changed_cold)
