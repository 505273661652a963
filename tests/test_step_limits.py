"""Steps a controller can trust: speed/acceleration bounds, starts outside the limits,
finite steps for absurd inputs, steps inside the linearisation (issue 11)."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.human
from hqp.limits import DEFAULT_MAX_JOINT_STEP

SCHEMES = ["global", "stack", "hqp"]


def reach(robot, q, offset, gain=1.0, gaze_below=0.0):
    palm = robot.frame_pose(q, "right_palm")
    target = palm.translation + np.asarray(offset, dtype=float)
    T = hqp.make_task("translation", "right_palm", target=target, gain=gain)
    G = hqp.make_task("gaze", "head", target=target - [0.0, 0.0, gaze_below], gain=gain)
    return T, G, target


def test_speed_and_acceleration_bounds_hold_toward_moving_targets(manikin):
    """500 hqp steps, dt = 0.01, a_max given: |δq| ≤ v_max dt and |δq − δq_prev| ≤ a_max dt²."""
    dt, a_max = 0.01, 20.0
    q = hqp.human.rest_configuration(manikin)
    T, G, start = reach(manikin, q, [0.0, 0.0, 0.0])
    scheme = hqp.make_scheme("hqp", manikin, [[T], [G]], dt=dt, a_max=a_max)
    vdt = manikin.velocity_limit * dt
    prev, binding = None, 0
    for n in range(500):
        t = n * dt
        goal = start + 0.15 * np.array([np.sin(2 * t), 0.5 * np.sin(3 * t), np.sin(t)])
        T.set_target(goal)
        G.set_target(goal)
        dq = scheme.step(q).dq
        assert np.all(np.abs(dq) <= vdt + 1e-9)
        if prev is not None:
            assert np.all(np.abs(dq - prev) <= a_max * dt * dt + 1e-9)
            binding += int(np.any(np.abs(dq - prev) > 0.99 * a_max * dt * dt))
        prev = dq
        q = manikin.integrate(q, dq)
    assert binding > 0  # the acceleration bound was reached, so it was tested


@pytest.mark.parametrize("gain", [0.1, 0.5, 1.0])
def test_braking_bound_keeps_every_box_reachable_under_the_acceleration_bound(gain):
    """Random walks that push joints into their limits (a step at the box's upper or lower
    end, or anywhere inside): the acceleration bound never has to override the box (the next
    box always meets |δq − δq_prev| ≤ A), and q never leaves its range."""
    from hqp.limits import braking_factor, step_bounds

    rng = np.random.default_rng(int(gain * 10))
    n = 6
    q_min, q_max = -np.ones(n), np.ones(n)
    idx = np.arange(n)
    overrides = 0
    for _ in range(40):
        A = rng.uniform(1e-4, 0.05, n)
        s = rng.uniform(0.01, 0.5, n)
        q = rng.uniform(-0.9, 0.9, n)
        prev = np.zeros(n)
        for _ in range(120):
            lo, hi = step_bounds(q, idx, q_min, q_max, gain, s, prev, np.full(n, np.inf),
                                 False, A / braking_factor(gain))
            overrides += int(np.any(prev - A > hi + 1e-12) or np.any(prev + A < lo - 1e-12))
            lo, hi = np.maximum(lo, prev - A), np.minimum(hi, prev + A)
            assert np.all(lo <= hi + 1e-15)
            pick = rng.random(n)
            dq = np.where(pick < 0.4, hi, np.where(pick < 0.8, lo, rng.uniform(lo, hi)))
            q, prev = q + dq, dq
            assert np.all(q <= q_max + 1e-12) and np.all(q >= q_min - 1e-12)
    assert overrides == 0


def test_acceleration_wins_when_the_previous_step_heads_in_too_fast(manikin):
    """A joint already moving into its upper limit faster than braking allows: the step is
    δq_prev − a_max dt² (kind "acceleration"), never past the limit itself."""
    dt, a_max = 0.01, 20.0
    b = hqp.StepBounds(manikin, dt=dt, a_max=a_max, v_max=10.0)
    q = hqp.human.rest_configuration(manikin)
    j = int(np.flatnonzero(b.q_index >= 0)[3])
    A = a_max * dt * dt
    q[b.q_index[j]] = b.q_max[j] - 0.02
    prev = np.zeros(manikin.nv)
    prev[j] = 0.015  # braking allows ≈ sqrt(2 · 0.02 · A / α) ≈ 0.0032 rad per step
    lo, hi = b(q, prev)
    assert lo[j] == hi[j] == pytest.approx(prev[j] - A)
    assert b.kinds(q, prev)[1][j] == "acceleration"
    prev[j] = 0.05  # so fast that even braking by A would pass the limit: the limit holds
    lo, hi = b(q, prev)
    assert hi[j] == pytest.approx(0.02) and lo[j] == hi[j]
    # The first step (no δq_prev) near the limit: the braking bound, not k_lim d, sets it.
    lo, hi = b(q)
    assert A < hi[j] < 0.5 * 0.02 and b.kinds(q)[1][j] == "braking"


def test_v_max_given_and_free_flyer_unbounded(manikin):
    """v_max= overrides the URDF; a_max without dt is refused."""
    b = hqp.StepBounds(manikin, dt=0.1, v_max=0.2, max_joint_step=None)
    q = hqp.human.rest_configuration(manikin)
    lo, hi = b(q)
    assert np.all(hi <= 0.02 + 1e-15) and np.all(lo >= -0.02 - 1e-15)
    with pytest.raises(hqp.errors.InvalidInputError, match="dt"):
        hqp.StepBounds(manikin, a_max=1.0)


def test_starts_outside_the_limits_return_monotonically(manikin):
    """30 starts with joints up to 0.5 rad outside, 200 hqp steps toward reachable targets:
    no joint's distance outside its range grows, and every return step is within its bound."""
    rng = np.random.default_rng(11)
    lo, hi = manikin.lower, manikin.upper
    for _ in range(30):
        q = manikin.random_configuration(rng, margin=0.1)
        out = rng.choice(manikin.nq, size=6, replace=False)
        side = rng.random(6) < 0.5
        q[out] = np.where(side, lo[out] - rng.uniform(0.01, 0.5, 6),
                          hi[out] + rng.uniform(0.01, 0.5, 6))
        target_q = manikin.random_configuration(rng, margin=0.1)
        T = hqp.make_task("translation", "right_palm",
                          target=manikin.frame_pose(target_q, "right_palm").translation)
        scheme = hqp.make_scheme("hqp", manikin, [[T]])
        bound = scheme.step_bounds.step_max
        dist = np.maximum(lo - q, 0) + np.maximum(q - hi, 0)
        for _ in range(200):
            dq = scheme.step(q).dq
            q = manikin.integrate(q, dq)
            new = np.maximum(lo - q, 0) + np.maximum(q - hi, 0)
            assert np.all(new <= dist + 1e-12)
            outside = dist > 0
            assert np.all(np.abs(dq[outside]) <= bound[outside] + 1e-12)
            dist = new
        assert dist.max() < 1e-6  # and they are back inside


@pytest.mark.parametrize("name", SCHEMES)
@pytest.mark.parametrize("far", [1e300, -1e300, 1e-300])
def test_absurd_targets_give_bounded_finite_steps(manikin, name, far):
    """A target of ±1e300 (or 1e-300) gives a finite step with |δq| ≤ max_joint_step."""
    q = hqp.human.rest_configuration(manikin)
    T = hqp.make_task("translation", "right_palm", target=[far, far, far])
    O = hqp.make_task("orientation", "right_hand",
                      target=manikin.frame_pose(q, "right_hand").rotation)
    scheme = hqp.make_scheme(name, manikin, [[T], [O]])
    for _ in range(3):
        dq = scheme.step(q).dq
        assert np.all(np.isfinite(dq))
        assert np.abs(dq).max() <= DEFAULT_MAX_JOINT_STEP * (1 + 1e-9)
        q = manikin.integrate(q, dq)


@pytest.mark.parametrize("name", SCHEMES)
def test_absurd_configuration_names_the_joint(manikin, name):
    """|q| > 1e6 or NaN on a joint raises ConfigurationError naming it."""
    q = hqp.human.rest_configuration(manikin)
    T, _, _ = reach(manikin, q, [0.05, 0.0, 0.0])
    scheme = hqp.make_scheme(name, manikin, [[T]])
    joint = manikin.joint_names[4]
    for bad in (1e7, np.nan, np.inf):
        qb = q.copy()
        qb[4] = bad
        with pytest.raises(hqp.errors.ConfigurationError, match=joint):
            scheme.step(qb)


def test_analytic_schemes_report_their_limit_excess(manikin):
    """stack keeps its δq and reports how far it leaves the bounds hqp would use."""
    q = hqp.human.rest_configuration(manikin)
    T, G, _ = reach(manikin, q, [0.15, 0.1, 0.1])
    stack = hqp.make_scheme("stack", manikin, [[T], [G]])
    stack.set_step_limits(dt=0.01)
    res = stack.step(q)
    names = manikin.joint_names
    expected = stack.step_bounds.excess(q, res.dq)
    assert res.extras["limit_excess"] == {names[j]: pytest.approx(expected[j])
                                          for j in np.flatnonzero(expected > 1e-12)}
    assert res.extras["limit_excess"]  # 3 rad/s · 0.01 s is far below this reach's step


def hand_distances(robot, scheme, q, target, steps):
    out = [np.linalg.norm(robot.frame_pose(q, "right_palm").translation - target)]
    for _ in range(steps):
        q = robot.integrate(q, scheme.step(q).dq)
        out.append(np.linalg.norm(robot.frame_pose(q, "right_palm").translation - target))
    return np.array(out)


@pytest.mark.parametrize("name", ["stack", "hqp"])
@pytest.mark.parametrize("gain", [0.5, 1.0])
def test_reach_from_rest_never_moves_the_hand_further_away(manikin, name, gain):
    """The 7 cm reach with gaze below it, and 20 random reachable targets 7–20 cm away:
    the hand is never further from its target than at the start."""
    rng = np.random.default_rng(4)
    q0 = hqp.human.rest_configuration(manikin)
    offsets = [np.array([0.07, 0.0, 0.0])]
    while len(offsets) < 21:
        d = rng.normal(size=3)
        d *= rng.uniform(0.07, 0.20) / np.linalg.norm(d)
        offsets.append(d)
    for k, offset in enumerate(offsets):
        T, G, target = reach(manikin, q0, offset, gain=gain, gaze_below=0.3 if k == 0 else 0.0)
        scheme = hqp.make_scheme(name, manikin, [[T], [G]])
        dist = hand_distances(manikin, scheme, q0, target, 40)
        assert dist.max() <= dist[0] + 1e-9, (k, dist[:5])


def test_predicted_vs_achieved_check_scales_the_first_step_of_a_bad_reach(manikin):
    """The reach of the test above that moved the hand 9.3 → 9.8 cm (gain 0.5, gaze at the
    hand): the check halves the gaze level's δX (the translation level agrees) and the hand
    gets closer; without the check (linearity_ratio=None) the step is the old one."""
    rng = np.random.default_rng(4)
    q0 = hqp.human.rest_configuration(manikin)
    offsets = [np.array([0.07, 0.0, 0.0])]  # the draws of the test above
    while len(offsets) < 3:
        d = rng.normal(size=3)
        d *= rng.uniform(0.07, 0.20) / np.linalg.norm(d)
        offsets.append(d)
    T, G, target = reach(manikin, q0, offsets[2], gain=0.5)
    checked = hqp.make_scheme("hqp", manikin, [[T], [G]])
    unchecked = hqp.make_scheme("hqp", manikin, [[T], [G]], linearity_ratio=None)
    with_check = hand_distances(manikin, checked, q0, target, 1)
    without = hand_distances(manikin, unchecked, q0, target, 1)
    assert without[1] > without[0]  # the case is still a bad one for the linearisation
    assert with_check[1] < with_check[0]
    res = checked.step(q0)
    scale = res.extras["linearity_scale"]
    assert scale[0] == 1.0 and scale[1] < 1.0
    np.testing.assert_allclose(res.problem.dx[3:], checked.problem(q0).dx[3:] * scale[1])
    # The robot's kinematic cache is left at q (the step's contract).
    np.testing.assert_array_equal(manikin.q, q0)
    with pytest.raises(hqp.errors.InvalidInputError, match="linearity_ratio"):
        hqp.make_scheme("hqp", manikin, [[T]], linearity_ratio=0.0)
