"""A near-singular lower level does not wreck a met level above it (hqp's default filter).

Level 1 puts the hand 3 mm from its target, level 2 asks for an orientation
far away; at configurations where level 2's projected Jacobian is
near-singular an unfiltered level 2 asks for joint steps whose second-order
effect moves the hand by centimetres (the first-order hierarchy keeps
``J_1 δq`` exact). The measurement behind the default is in docs/decisions.md.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import hqp
from hqp.robot import example_robot_urdf

ARMS = {"kinova": "kinova_description/robots/kinova.urdf",
        "ur5": "ur_description/urdf/ur5_robot.urdf"}


def _hand_drift(robot, frame, rng, trials, **options):
    """Per trial: how much farther from its target the hand is after one step [m]."""
    out = []
    for _ in range(trials):
        q = robot.random_configuration(rng)
        pose = robot.frame_pose(q, frame)
        d = rng.normal(size=3)
        target = pose.translation + 0.003 * d / np.linalg.norm(d)
        rotation = pose.rotation @ pin.exp3(rng.normal(size=3) * 0.8)
        stack = [[hqp.make_task("translation", frame, target=target, gain=1.0)],
                 [hqp.make_task("orientation", frame, target=rotation, gain=0.5)]]
        dq = hqp.make_scheme("hqp", robot, stack, **options).step(q).dq
        after = robot.frame_pose(robot.integrate(q, dq), frame).translation
        out.append(np.linalg.norm(after - target) - np.linalg.norm(pose.translation - target))
    return np.array(out)


@pytest.mark.parametrize("name", list(ARMS))
def test_a_near_singular_lower_level_leaves_the_met_hand_within_a_centimetre(name):
    """Default hqp, 120 random configurations: the hand never ends more than 1 cm farther
    from its target than before the step; without a filter it does (kinova: 5 of 120)."""
    path = example_robot_urdf(ARMS[name])
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    robot = hqp.Robot.from_urdf(path)
    frame = robot.frame_names[-1] if name == "kinova" else "tool0"
    default = _hand_drift(robot, frame, np.random.default_rng(0), 120)
    assert default.max() <= 0.01, default.max()
    unfiltered = _hand_drift(robot, frame, np.random.default_rng(0), 120, filter=hqp.Filter())
    assert unfiltered.max() > 0.01  # the hazard is real on these configurations
