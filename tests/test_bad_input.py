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


# ------------------------------------------- joint kinds, shapes, models (URDF robots)
@pytest.fixture(scope="module")
def kinova() -> hqp.Robot:
    """Kinova Jaco: three continuous joints (q holds (cos θ, sin θ) for each)."""
    path = hqp.robot.example_robot_urdf("kinova_description/robots/kinova.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path, geometry=False)


@pytest.fixture
def kinova_scheme(kinova):
    q = kinova.neutral()
    T = hqp.make_task("translation", "j2s6s200_end_effector",
                      target=kinova.frame_pose(q, "j2s6s200_end_effector").translation + 0.05)
    return kinova, q, hqp.make_scheme("hqp", kinova, [[T]], dt=0.01, a_max=5.0)


def test_unknown_frame_on_a_urdf_robot_lists_near_names(kinova):
    """A misspelt frame of a URDF robot: FrameNotFound at make_scheme, closest names listed."""
    T = hqp.make_task("translation", "j2s6s200_end_efector", target=[0.3, 0.0, 0.3])
    with pytest.raises(hqp.errors.FrameNotFound, match="closest: j2s6s200_end_effector"):
        hqp.make_scheme("hqp", kinova, [[T]])


def test_continuous_joint_given_as_an_angle(kinova_scheme):
    """q with one entry per dof (nv = 6 for nq = 9): ConfigurationError saying a continuous
    joint takes (cos θ, sin θ) and how to build q; the scheme still steps afterwards."""
    robot, q, scheme = kinova_scheme
    with pytest.raises(hqp.errors.ConfigurationError, match=r"\(cos θ, sin θ\).*robot.integrate"):
        scheme.step(np.zeros(robot.nv))
    assert np.all(np.isfinite(scheme.step(q).dq))
    with pytest.raises(hqp.errors.ShapeError, match="nv entries"):
        hqp.make_scheme("hqp", robot, [[hqp.make_task("posture", np.zeros(robot.nv))]])


@pytest.mark.parametrize("scale", [0.5, 1.01, 0.0])
def test_unnormalised_cos_sin_pair_refused(kinova_scheme, scale):
    """A (cos θ, sin θ) pair off the unit circle: ConfigurationError naming the joint and
    pin.normalize, at step and at make_scheme (a posture target); a pair within the
    tolerance is accepted."""
    robot, q, scheme = kinova_scheme
    m = robot.model
    j = next(j for j in range(1, m.njoints) if m.joints[j].nq == 2)
    i = m.joints[j].idx_q
    bad = q.copy()
    bad[i:i + 2] *= scale
    with pytest.raises(hqp.errors.ConfigurationError, match=f"{m.names[j]}.*pinocchio.normalize"):
        scheme.step(bad)
    with pytest.raises(hqp.errors.ConfigurationError, match=m.names[j]):
        hqp.make_scheme("hqp", robot, [[hqp.make_task("posture", bad)]])
    near = q.copy()
    near[i:i + 2] *= 1.0 + 1e-8
    assert np.all(np.isfinite(scheme.step(near).dq))


def test_zero_dof_robot_refused(tmp_path, ur5):
    """Every joint locked, or a URDF of fixed joints only: NoDegreesOfFreedomError (a
    ModelError) when the robot is built; pinocchio's Jacobians of such a model crash."""
    path = example_path("ur_description/urdf/ur5_robot.urdf")
    with pytest.raises(hqp.errors.NoDegreesOfFreedomError, match="nv = 0"):
        hqp.Robot.from_urdf(path, locked_joints=ur5.joint_names, geometry=False)
    urdf = ('<robot name="rigid"><link name="a"/><link name="b"/><joint name="j" '
            'type="fixed"><parent link="a"/><child link="b"/></joint></robot>')
    with pytest.raises(hqp.errors.ModelError, match="no degree of freedom"):
        hqp.Robot.from_urdf_string(urdf)


def example_path(relative: str) -> str:
    path = hqp.robot.example_robot_urdf(relative)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return path


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((6, 1)), [np.nan] * 6, "fast"])
def test_dq_prev_checked_and_state_untouched(kinova_scheme, bad):
    """scheme.dq_prev of the wrong shape or non-finite: ShapeError / NonFiniteError, the
    previous value kept, the next step's acceleration bound computed from it."""
    robot, q, scheme = kinova_scheme
    scheme.step(q)
    before = scheme.dq_prev.copy()
    with pytest.raises((hqp.errors.ShapeError, hqp.errors.NonFiniteError)):
        scheme.dq_prev = bad
    np.testing.assert_array_equal(scheme.dq_prev, before)
    dq = scheme.step(q).dq
    assert np.all(np.abs(dq - before) <= 5.0 * 0.01 ** 2 + 1e-9)
    scheme.dq_prev = None  # a new movement
    assert scheme.dq_prev is None


@pytest.mark.parametrize("field", ["v_max", "a_max"])
def test_step_limit_arrays_shape_checked(kinova_scheme, field):
    """v_max / a_max of the wrong length: ShapeError naming nv; the old limits kept."""
    robot, q, scheme = kinova_scheme
    old = scheme.step_bounds
    with pytest.raises(hqp.errors.ShapeError, match=f"{field}.*\\(6,\\)"):
        scheme.set_step_limits(dt=0.01, **{field: np.ones(9)})
    assert scheme.step_bounds is old
    with pytest.raises(hqp.errors.ShapeError):
        hqp.make_scheme("hqp", robot, scheme.stack, dt=0.01, **{field: np.ones(3)})
    with pytest.raises(hqp.errors.InvalidInputError, match="max_base_step"):
        scheme.set_step_limits(max_base_step=(0.1, -1.0))
    assert scheme.step_bounds is old


def test_step_bounds_of_another_robot_refused(kinova_scheme, ur5):
    """A StepBounds made for another robot, set by hand: ShapeError at the step (never read
    out of bounds by the native bound kernel); called directly, wrong q / dq_prev too."""
    robot, q, scheme = kinova_scheme
    scheme.step_bounds = hqp.StepBounds(ur5)
    with pytest.raises(hqp.errors.ShapeError, match="set_step_limits"):
        scheme.step(q)
    b = hqp.StepBounds(robot, dt=0.01, a_max=1.0)
    with pytest.raises(hqp.errors.ConfigurationError, match="nq"):
        b(np.zeros(robot.nv))
    with pytest.raises(hqp.errors.ShapeError, match="dq_prev"):
        b(q, np.zeros(robot.nv + 3))


@pytest.mark.parametrize("z", [np.zeros(3), np.full(6, np.nan)])
def test_null_space_term_checked(kinova, z):
    """A null-space term of the wrong shape or non-finite: ShapeError / NonFiniteError."""
    q = kinova.neutral()
    T = hqp.make_task("translation", "j2s6s200_end_effector", target=[0.2, 0.0, 0.6])
    scheme = hqp.make_scheme("stack", kinova, [[T]], null_space=lambda robot, q: z)
    with pytest.raises((hqp.errors.ShapeError, hqp.errors.NonFiniteError)):
        scheme.step(q)


def test_support_without_contact_points_or_area(kinova):
    """com_support: empty contact_points refused at make_task; collinear or duplicate polygon
    vertices at make_task; contacts whose points span no area at make_scheme."""
    with pytest.raises(hqp.errors.TaskDefinitionError, match="contact_points is empty"):
        hqp.make_task("com_support", ["j2s6s200_link_base"], np.zeros((0, 3)))
    for poly in ([[0, 0], [1, 1], [2, 2]], [[0, 0], [0, 0], [1, 0], [1, 0]]):
        with pytest.raises(hqp.errors.TaskDefinitionError, match="non-collinear"):
            hqp.make_task("com_support", polygon=poly)
    S = hqp.make_task("com_support", ["j2s6s200_link_base"], q=kinova.neutral())
    with pytest.raises(hqp.errors.TaskDefinitionError, match="at least 3"):
        hqp.make_scheme("hqp", kinova, [[S]])


def test_srdf_naming_unknown_links(panda, tmp_path):
    """An SRDF whose disable_collisions names a link the robot lacks (written for another
    robot): LinkNotFound at make_scheme, naming the SRDF and the closest links."""
    srdf = tmp_path / "other.srdf"
    srdf.write_text('<robot name="other"><disable_collisions link1="panda_link1" '
                    'link2="panda_lnk2" reason="Adjacent"/></robot>')
    task = hqp.make_task("self_collision", srdf=srdf)
    with pytest.raises(hqp.errors.HqpError, match="unknown link 'panda_lnk2'.*panda_link2"):
        hqp.make_scheme("hqp", panda, [[task]])


@pytest.mark.parametrize("name", ["hqp", "stack", "global"])
def test_replacing_a_schemes_robot_or_stack_refused(setup, name):
    """A scheme's robot and stack are fixed: assigning either raises and changes no step."""
    robot, q, T, G = setup
    scheme = hqp.make_scheme(name, robot, [[T], [G]])
    twin = hqp.make_scheme(name, hqp.human.manikin(stature=1.75), [
        [hqp.make_task("translation", "right_palm", target=T.target)],
        [hqp.make_task("gaze", "head", target=G.target)]])
    scheme.step(q)
    twin.step(q)
    other = hqp.make_task("translation", "right_palm", target=[0.3, -0.4, 0.5])
    with pytest.raises(hqp.errors.InvalidInputError, match="stack is fixed.*make_scheme"):
        scheme.stack = hqp.Stack([[other]])
    with pytest.raises(hqp.errors.InvalidInputError, match="robot is fixed.*make_scheme"):
        scheme.robot = hqp.human.manikin(stature=1.5)
    assert scheme.stack.tasks == [T, G] and scheme.robot is robot
    assert np.array_equal(scheme.step(q).dq, twin.step(q).dq)
