"""Closed-loop behaviour on the manikin: reach with gaze, unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.human

SCHEMES = ["global", "stack", "hqp"]


def reach_tasks(robot, q, offset):
    palm = robot.frame_pose(q, "right_palm")
    target = palm.translation + np.asarray(offset)
    T = hqp.make_task("translation", "right_palm", target=target, gain=0.3)
    G = hqp.make_task("gaze", "head", target=target, gain=0.3)
    O = hqp.make_task("orientation", "right_hand", target=palm.rotation, gain=0.3)
    return T, G, O


def run(robot, scheme, q, steps):
    errors = []
    for _ in range(steps):
        res = scheme.step(q)
        assert np.all(np.isfinite(res.dq))
        q = robot.integrate(q, res.dq)
        errors.append([np.linalg.norm(t.compute(robot).error) for lv in scheme.stack
                       for t in lv.tasks])
    return q, np.array(errors)


@pytest.mark.parametrize("name", SCHEMES)
def test_reachable_target_is_reached_with_gaze(manikin, name):
    """Hand target 20 cm away with gaze on it: errors decrease and end below 1e-6."""
    q = hqp.human.rest_configuration(manikin)
    T, G, O = reach_tasks(manikin, q, [0.12, 0.1, 0.1])
    scheme = hqp.make_scheme(name, manikin, [[T], [G], [O]])
    q, err = run(manikin, scheme, q, 60)
    assert np.all(np.diff(err[:, 0]) <= 1e-12)  # translation error never grows
    assert err[-1].max() < 1e-6


@pytest.mark.parametrize("name", SCHEMES)
def test_unreachable_target_ends_stretched_and_finite(manikin, name):
    """A target 2 m away: the hand ends as close as it can (arm stretched), no NaN."""
    q0 = hqp.human.rest_configuration(manikin)
    T, G, _ = reach_tasks(manikin, q0, [2.0, -0.5, 0.3])
    T.max_step = 0.03  # keep each step within the linearisation
    scheme = hqp.make_scheme(name, manikin, [[T], [G]], filter=hqp.Filter(0.05, 0.05))
    q, err = run(manikin, scheme, q0, 150)
    assert np.all(np.isfinite(q))
    assert err[-1, 0] < err[0, 0] - 0.1
    shoulder = manikin.frame_pose(q, "right_upper_arm").translation
    palm = manikin.frame_pose(q, "right_palm").translation
    forearm = manikin.frame_pose(q, "right_forearm").translation
    arm = np.linalg.norm(forearm - shoulder) + np.linalg.norm(palm - forearm)
    assert np.linalg.norm(palm - shoulder) > 0.95 * arm  # nearly straight


def test_hqp_respects_limits_where_stack_may_not(manikin):
    """Pushing the hand far behind: hqp keeps every joint inside its limits."""
    q = hqp.human.rest_configuration(manikin)
    T, _, _ = reach_tasks(manikin, q, [-0.8, -0.6, -0.4])
    scheme = hqp.make_scheme("hqp", manikin, [[T]], filter=hqp.Filter(0.05, 0.05))
    for _ in range(100):
        q = manikin.integrate(q, scheme.step(q).dq)
        assert manikin.limit_violation(q).max() <= 1e-9


def test_inertia_metric_runs_and_reaches(manikin):
    """W = M(q) (minimum kinetic energy) also reaches the target."""
    q = hqp.human.rest_configuration(manikin)
    T, G, _ = reach_tasks(manikin, q, [0.1, 0.1, 0.05])
    scheme = hqp.make_scheme("stack", manikin, [[T], [G]], W="inertia")
    q, err = run(manikin, scheme, q, 60)
    assert err[-1].max() < 1e-6


def test_joint_limit_avoidance_term_moves_toward_mid_range(manikin):
    """The null-space z term lowers the joint-limit criterion without moving the hand."""
    q = hqp.human.rest_configuration(manikin)
    T, _, _ = reach_tasks(manikin, q, [0.0, 0.0, 0.0])
    avoid = hqp.JointLimitAvoidance(gain=0.05)
    scheme = hqp.make_scheme("global", manikin, [[T]], null_space=avoid)
    mid = 0.5 * (manikin.lower + manikin.upper)
    span = manikin.upper - manikin.lower

    def criterion(x):
        return float(np.sum(((x - mid) / span) ** 2))

    h0 = criterion(q)
    q1, _ = run(manikin, scheme, q, 20)
    assert criterion(q1) < h0
    # P z moves the hand only at second order (and the task corrects it).
    np.testing.assert_allclose(manikin.frame_pose(q1, "right_palm").translation, T.target,
                               atol=1e-4)
