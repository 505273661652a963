"""The robot's kinematics after a fused step: at q for every reader, computed on read.

A fused hqp step leaves ``robot.data`` "at q, not yet computed"; the first
read of the kinematics (``robot.data``, frame placements and Jacobians, the
centre of mass, collision placements) computes them. Each reader must see
exactly what a robot updated at ``q`` holds.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest

import hqp
import hqp.human
from hqp.executors.native.step import EXECUTOR
from hqp.robot import example_robot_urdf


def _updated(robot: hqp.Robot, q: np.ndarray) -> hqp.Robot:
    fresh = hqp.Robot.from_model(robot.model.copy())
    fresh.update(q)
    return fresh


def _manikin_step():
    robot = hqp.human.manikin()
    q = hqp.human.rest_configuration(robot)
    palm = robot.frame_pose(q, "right_palm").translation
    hand = hqp.make_task("translation", "right_palm", target=palm + [0.1, -0.05, 0.1])
    com = hqp.make_task("com", target=robot.com(q) + [0.01, 0.0, 0.0])
    scheme = hqp.make_scheme("hqp", robot, [[hand], [com]])
    return robot, scheme, q


def test_every_reader_sees_the_kinematics_at_q_after_a_fused_step():
    robot, scheme, q = _manikin_step()
    fid = robot.frame_id("right_palm")
    for _ in range(3):
        before = robot.update_count
        result = scheme.step(q)
        assert result.executor == EXECUTOR
        assert robot.update_count == before + 1  # moved on, as the pipeline's update does
        assert np.array_equal(robot.q, q)
        ref = _updated(robot, q)
        for reader in (lambda r: r.frame_placement(fid).homogeneous,
                       lambda r: r.frame_jacobian(fid),
                       lambda r: r.frame_jacobian(fid, pin.LOCAL),
                       lambda r: r.com(), lambda r: r.com_jacobian(),
                       lambda r: r.data.oMi[5].homogeneous, lambda r: r.data.J):
            assert np.array_equal(reader(robot), reader(ref))
        q = robot.integrate(q, result.dq)


def test_a_copy_or_pickle_of_a_robot_left_at_q_is_at_q():
    robot, scheme, q = _manikin_step()
    scheme.step(q)
    fid = robot.frame_id("right_palm")
    ref = _updated(robot, q).frame_placement(fid).homogeneous
    for twin in (robot.copy(), copy.deepcopy(robot), pickle.loads(pickle.dumps(robot))):
        assert np.array_equal(twin.q, q)
        assert np.array_equal(twin.frame_placement(fid).homogeneous, ref)
    assert np.array_equal(robot.frame_placement(fid).homogeneous, ref)


def test_collision_placements_follow_a_fused_step():
    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path)
    if robot.collision_model is None or robot.collision_model.ngeoms == 0:
        pytest.skip("no collision geometry")
    q = np.clip(robot.neutral() + 0.3, robot.lower + 0.1, robot.upper - 0.1)
    tool = robot.frame_pose(q, "tool0").translation
    scheme = hqp.make_scheme("hqp", robot, [[hqp.make_task("translation", "tool0",
                                                           target=tool + [0.05, 0.0, 0.0])]])
    for _ in range(2):
        result = scheme.step(q)
        assert result.executor == EXECUTOR
        ref = hqp.Robot.from_urdf(path)
        ref.update(q)
        for a, b in zip(robot.collision_data.oMg, ref.collision_data.oMg, strict=True):
            assert np.array_equal(a.homogeneous, b.homogeneous)
        q = robot.integrate(q, result.dq)
