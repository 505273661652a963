"""The warm start changes how fast a step is found, never which step.

A scheme reused along a closed loop starts each level's QP from the bounds the
previous step held (``result.warm``); a fresh scheme at the same configuration
starts cold. Where the level QPs are strictly convex (the default
``null_damping`` > 0) the two must agree to 1e-9, and the warm start must pay:
it solves fewer KKT systems.
"""

from __future__ import annotations

import numpy as np
import pytest

import hqp
from hqp.robot import example_robot_urdf

ARMS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
}


def _arm(name):
    path = example_robot_urdf(ARMS[name][0])
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path), ARMS[name][1]


def _stack(frame, target, rotation):
    return [[hqp.make_task("translation", frame, target=target, gain=0.5)],
            [hqp.make_task("orientation", frame, target=rotation, gain=0.5)]]


def _kkt_systems(result):
    return sum(lv.iterations for lv in result.levels) + \
        result.extras["regularization"].iterations


def _held(result):
    """The bounds each level and the regularisation hold, as a comparable value."""
    return tuple(lv.active_bounds for lv in result.levels) + (
        result.extras["regularization"].active_bounds,)


def _run(robot, frame, rng, options, episodes=4, steps=30):
    """Reused vs fresh scheme along closed loops toward far targets (bounds active).

    Returns the largest |δq_reused − δq_fresh|, the KKT systems of each on the steps
    whose bounds are those the previous step held (where the warm start is right), and
    the number of steps with an active bound.
    """
    worst, warm_kkt, cold_kkt, bounded = 0.0, 0, 0, 0
    for _ in range(episodes):
        previous = None
        q = robot.random_configuration(rng)
        pose = robot.frame_pose(q, frame)
        target = pose.translation + rng.normal(size=3) * 0.4  # often out of reach
        reused = hqp.make_scheme("hqp", robot, _stack(frame, target, pose.rotation),
                                 **options)
        for _ in range(steps):
            fresh = hqp.make_scheme("hqp", robot, _stack(frame, target, pose.rotation),
                                    **options)
            cold = fresh.step(q)
            warm = reused.step(q)
            worst = max(worst, float(np.abs(warm.dq - cold.dq).max()))
            if previous is not None and _held(warm) == previous and any(previous):
                warm_kkt += _kkt_systems(warm)
                cold_kkt += _kkt_systems(cold)
            previous = _held(warm)
            bounded += bool(warm.levels[0].active_bounds)
            q = robot.integrate(q, warm.dq)
    return worst, warm_kkt, cold_kkt, bounded


@pytest.mark.parametrize("name", list(ARMS))
@pytest.mark.parametrize("filt", [None, hqp.Filter(0.05, 0.05)], ids=["no filter", "filter"])
def test_fresh_and_reused_schemes_take_the_same_step(name, filt):
    """Along closed loops with joints at their limits, a reused (warm-started) scheme and
    a fresh one at the same q give the same δq to 1e-9, with and without a filter."""
    robot, frame = _arm(name)
    options = {} if filt is None else {"filter": filt}
    worst, _, _, bounded = _run(robot, frame, np.random.default_rng(3), options)
    assert bounded >= 20  # the QPs ran: bounds were active on many steps
    assert worst <= 1e-9


def test_the_warm_start_saves_kkt_systems():
    """The warm start is used: on the steps that hold the bounds the previous step held,
    the reused scheme solves fewer KKT systems than fresh ones (those bounds are its
    first guess), and it takes the same steps. (Where the active set changes from step
    to step, e.g. a loop alternating between two sets, the guess can cost more.)"""
    robot, frame = _arm("panda")
    worst, warm_kkt, cold_kkt, bounded = _run(robot, frame, np.random.default_rng(4), {})
    assert bounded >= 20
    assert worst <= 1e-9
    assert warm_kkt < cold_kkt, (warm_kkt, cold_kkt)
