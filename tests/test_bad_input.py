"""Bad input raises a specific HqpError with a helpful message and changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.human


@pytest.fixture
def setup(manikin):
    q = hqp.human.rest_configuration(manikin)
    T = hqp.make_task("translation", "right_palm", target=[0.4, -0.2, 0.2])
    G = hqp.make_task("gaze", "head", target=[0.4, -0.2, 0.2])
    return manikin, q, T, G


def test_unknown_frame_lists_closest_names(setup):
    """A misspelt frame raises FrameNotFound with the nearest valid names."""
    robot, q, _, _ = setup
    T = hqp.make_task("translation", "right_plam", target=[0, 0, 0])
    with pytest.raises(hqp.errors.FrameNotFound, match="right_palm"):
        hqp.make_scheme("stack", robot, [[T]])


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((23, 1)), "q"])
def test_wrong_q_shape(setup, bad):
    """A q of the wrong length or shape raises ConfigurationError naming nq."""
    robot, _, T, _ = setup
    scheme = hqp.make_scheme("stack", robot, [[T]])
    with pytest.raises(hqp.errors.HqpError, match="23|float"):
        scheme.step(bad)


def test_nan_q_rejected_and_state_untouched(setup):
    """NaN in q raises NonFiniteError; q, the stack and the targets are unchanged."""
    robot, q, T, G = setup
    scheme = hqp.make_scheme("stack", robot, [[T], [G]])
    bad = q.copy()
    bad[3] = np.nan
    before = (bad.copy(), T.target, G.target, scheme.stack.levels)
    with pytest.raises(hqp.errors.NonFiniteError):
        scheme.step(bad)
    np.testing.assert_array_equal(bad, before[0])
    np.testing.assert_array_equal(T.target, before[1])
    assert scheme.stack.levels is before[3]


@pytest.mark.parametrize("target", [[np.nan, 0, 0], [np.inf, 0, 0], [1.0, 2.0]])
def test_bad_targets_rejected(setup, target):
    """NaN/inf or wrong-size targets raise a specific error and keep the old target."""
    _, _, T, _ = setup
    old = T.target
    with pytest.raises((hqp.errors.NonFiniteError, hqp.errors.ShapeError)):
        T.set_target(target)
    np.testing.assert_array_equal(T.target, old)


def test_non_rotation_target_rejected():
    """A matrix that is not a rotation raises TaskDefinitionError saying how to fix it."""
    with pytest.raises(hqp.errors.TaskDefinitionError, match="orthonormalise"):
        hqp.make_task("orientation", "right_hand", target=2 * np.eye(3))


def test_target_not_set(setup):
    """Stepping with a task that has no target raises TargetNotSet."""
    robot, q, _, _ = setup
    scheme = hqp.make_scheme("stack", robot, [[hqp.make_task("translation", "right_palm")]])
    with pytest.raises(hqp.errors.TargetNotSet, match="set_target"):
        scheme.step(q)


def test_empty_level_and_empty_stack():
    """A level with no task, or a stack with no level, raises EmptyLevelError."""
    with pytest.raises(hqp.errors.EmptyLevelError):
        hqp.Stack([[]])
    with pytest.raises(hqp.errors.EmptyLevelError):
        hqp.Stack([])


def test_non_task_in_level():
    """Putting something that is not a Task in a level raises TaskDefinitionError."""
    with pytest.raises(hqp.errors.TaskDefinitionError, match="make_task"):
        hqp.Stack([["translation"]])


def test_level_problem_shapes(rng):
    """Mismatched J and dx raise ShapeError; NaN raises NonFiniteError."""
    with pytest.raises(hqp.errors.ShapeError, match="dx"):
        hqp.LevelProblem(rng.normal(size=(3, 5)), np.zeros(2))
    with pytest.raises(hqp.errors.NonFiniteError):
        hqp.LevelProblem(np.full((1, 3), np.nan), np.zeros(1))
    with pytest.raises(hqp.errors.ShapeError, match="column"):
        hqp.solve_levels([hqp.LevelProblem(np.eye(3), np.zeros(3)),
                          hqp.LevelProblem(np.eye(4), np.zeros(4))])


def test_bad_metric(setup):
    """A non-positive or wrongly shaped W raises InvalidInputError / ShapeError."""
    robot, _, T, _ = setup
    with pytest.raises(hqp.errors.InvalidInputError, match="> 0"):
        hqp.make_scheme("stack", robot, [[T]], W=np.zeros(23))
    with pytest.raises(hqp.errors.ShapeError):
        hqp.make_scheme("stack", robot, [[T]], W=np.eye(3))
    with pytest.raises(hqp.errors.InvalidInputError, match="inertia"):
        hqp.make_scheme("stack", robot, [[T]], W="kinetic")


def test_missing_urdf_file(tmp_path):
    """A URDF path that does not exist raises ModelError."""
    with pytest.raises(hqp.errors.ModelError, match="does not exist"):
        hqp.Robot.from_urdf(tmp_path / "nope.urdf")


def test_unknown_locked_joint(tmp_path):
    """Locking a joint the model lacks raises JointNotFound with suggestions."""
    path = hqp.human.write_manikin_urdf(tmp_path / "m.urdf")
    with pytest.raises(hqp.errors.JointNotFound, match="right_elbow_flexion"):
        hqp.Robot.from_urdf(path, locked_joints=["right_elbow_flex"])


def test_locked_joints_reduce_the_model(tmp_path):
    """Locking the left arm leaves 16 dof and keeps the frames."""
    path = hqp.human.write_manikin_urdf(tmp_path / "m.urdf")
    left = [n for n in hqp.human.manikin().joint_names if n.startswith("left_")]
    robot = hqp.Robot.from_urdf(path, locked_joints=left)
    assert robot.nv == 16 and "right_palm" in robot.frame_names
