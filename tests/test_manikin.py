"""Tests of the built-in 23-dof seated manikin (hqp.human.manikin)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hqp.errors import InvalidInputError, ModelError
from hqp.human.body import (
    FRAME_NAMES,
    JOINT_NAMES,
    default_mass,
    manikin,
    manikin_urdf,
    rest_configuration,
    write_manikin_urdf,
)
from hqp.robot import Robot

MIRROR = np.diag([1.0, -1.0, 1.0])


@pytest.fixture(scope="module")
def robot() -> Robot:
    return manikin()


def configuration(**angles: float) -> np.ndarray:
    q = np.zeros(len(JOINT_NAMES))
    for name, value in angles.items():
        q[JOINT_NAMES.index(name)] = value
    return q


def test_degrees_of_freedom_and_joint_order(robot):
    """The model has exactly 23 revolute dof, named as documented, in q order."""
    assert robot.nq == robot.nv == len(JOINT_NAMES) == 23
    assert robot.joint_names == list(JOINT_NAMES)
    assert JOINT_NAMES[9] == "right_shoulder_flexion"
    assert JOINT_NAMES[16] == "left_shoulder_flexion"
    assert all(joint.nq == 1 for joint in robot.model.joints[1:])


def test_documented_frames_exist(robot):
    """Every documented frame is a frame of the pinocchio model."""
    assert len(FRAME_NAMES) == 12
    missing = [name for name in FRAME_NAMES if name not in robot.frame_names]
    assert missing == []


def test_limits_are_finite(robot):
    """Every joint has finite position limits with lower < upper and a finite speed limit."""
    assert np.all(np.isfinite(robot.lower)) and np.all(np.isfinite(robot.upper))
    assert np.all(robot.lower < robot.upper)
    assert np.all(np.isfinite(robot.velocity_limit)) and np.all(robot.velocity_limit > 0)
    assert np.all(robot.lower <= 0.0) and np.all(robot.upper >= 0.0)


@pytest.mark.parametrize("side", ["right", "left"])
def test_arm_length_scales_linearly_with_stature(side):
    """Shoulder-to-wrist distance at q = 0 is (0.186 + 0.146) x stature."""
    lengths = []
    for stature in (1.5, 1.75, 2.0):
        r = manikin(stature=stature)
        q = r.neutral()
        shoulder = r.frame_pose(q, f"{side}_upper_arm").translation
        wrist = r.frame_pose(q, f"{side}_hand").translation
        lengths.append(np.linalg.norm(wrist - shoulder) / stature)
    np.testing.assert_allclose(lengths, 0.186 + 0.146, rtol=1e-12)


@pytest.mark.parametrize("sex", ["male", "female"])
@pytest.mark.parametrize(("stature", "mass"), [(1.75, None), (1.6, 55.0), (1.9, 95.5)])
def test_total_mass_equals_body_mass(stature, mass, sex):
    """The link masses add up to the mass argument (BMI-23 default when None)."""
    r = manikin(stature=stature, mass=mass, sex=sex)
    total = sum(inertia.mass for inertia in r.model.inertias)
    expected = 23.0 * stature**2 if mass is None else mass
    assert total == pytest.approx(expected, abs=1e-9)
    assert default_mass(stature) == pytest.approx(23.0 * stature**2)


def test_head_sight_axis_is_forward_and_level_at_zero(robot):
    """At q = 0 the head frame looks along world +x with z up, above the shoulders."""
    q = robot.neutral()
    head = robot.frame_pose(q, "head")
    np.testing.assert_allclose(head.rotation, np.eye(3), atol=1e-12)
    shoulder = robot.frame_pose(q, "right_upper_arm").translation
    assert head.translation[2] > shoulder[2]
    assert head.translation[1] == pytest.approx(0.0, abs=1e-12)


def test_hand_axes_at_zero(robot):
    """At q = 0 the hands point down (x) with the palms (z) facing each other."""
    q = robot.neutral()
    right = robot.frame_pose(q, "right_hand").rotation
    left = robot.frame_pose(q, "left_hand").rotation
    np.testing.assert_allclose(right[:, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(right[:, 2], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(left[:, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(left[:, 2], [0, -1, 0], atol=1e-12)
    palm = robot.frame_pose(q, "right_palm")
    wrist = robot.frame_pose(q, "right_hand")
    local = wrist.actInv(palm.translation)
    assert local[0] == pytest.approx(0.4 * 0.108 * 1.75)
    assert local[2] > 0 and local[1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_left_side_mirrors_right_side(robot, seed):
    """With equal arm angles on both sides and a straight spine, left frames mirror right ones."""
    q = robot.neutral()
    if seed is not None:
        arm = robot.random_configuration(np.random.default_rng(seed))[9:16]
        q[9:16] = arm
        q[16:23] = arm
    for segment in ("upper_arm", "forearm", "hand", "palm"):
        right = robot.frame_pose(q, f"right_{segment}")
        left = robot.frame_pose(q, f"left_{segment}")
        np.testing.assert_allclose(left.translation, MIRROR @ right.translation, atol=1e-12)
        np.testing.assert_allclose(left.rotation, MIRROR @ right.rotation @ MIRROR, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_anatomical_sign_conventions(robot, side):
    """Positive flexion, abduction, internal rotation, pronation, wrist flexion and ulnar
    deviation move the segments as anatomy says."""
    outward = -1.0 if side == "right" else 1.0  # the world y direction away from the body

    def moved(frame: str, base: dict, **extra: float) -> np.ndarray:
        q0 = configuration(**base)
        q1 = configuration(**base, **extra)
        return robot.frame_pose(q1, frame).translation - robot.frame_pose(q0, frame).translation

    elbow = f"{side}_forearm"
    assert moved(elbow, {}, **{f"{side}_shoulder_flexion": 0.3})[0] > 0.0
    assert moved(elbow, {}, **{f"{side}_shoulder_abduction": 0.3})[1] * outward > 0.0
    bent = {f"{side}_elbow_flexion": math.pi / 2}
    assert moved(f"{side}_hand", bent, **{f"{side}_shoulder_rotation": 0.3})[1] * outward < 0.0
    assert moved(f"{side}_hand", {}, **{f"{side}_elbow_flexion": 0.3})[0] > 0.0
    palm_down = robot.frame_pose(
        configuration(**bent, **{f"{side}_forearm_pronation": math.pi / 2}), f"{side}_hand")
    np.testing.assert_allclose(palm_down.rotation[:, 2], [0, 0, -1], atol=1e-12)
    # palmar flexion moves the fingers medially (the palms face medially at q = 0)
    assert moved(f"{side}_palm", {}, **{f"{side}_wrist_flexion": 0.3})[1] * outward < 0.0
    # ulnar deviation moves the fingers backwards (the thumbs point forward at q = 0)
    assert moved(f"{side}_palm", {}, **{f"{side}_wrist_deviation": 0.3})[0] < 0.0


def test_spine_sign_conventions(robot):
    """Spine flexion bends forward, lateral bending goes right, rotation turns the face left."""
    q0 = robot.neutral()
    head0 = robot.frame_pose(q0, "head").translation
    for level in ("lumbar", "thoracic", "cervical"):
        forward = robot.frame_pose(configuration(**{f"{level}_flexion": 0.3}), "head")
        assert forward.translation[0] > head0[0]
        lateral = robot.frame_pose(configuration(**{f"{level}_lateral": 0.3}), "head")
        assert lateral.translation[1] < 0.0
        turned = robot.frame_pose(configuration(**{f"{level}_rotation": 0.3}), "head")
        assert turned.rotation[1, 0] > 0.0


def test_rest_configuration_is_a_seated_reaching_start(robot):
    """The rest posture is inside the limits and holds the palms forward of the body,
    below the shoulders, with horizontal forearms."""
    q = rest_configuration(robot)
    assert q.shape == (23,)
    margin = 0.04 * (robot.upper - robot.lower)
    assert np.all(q >= robot.lower + margin) and np.all(q <= robot.upper - margin)
    for side in ("right", "left"):
        shoulder = robot.frame_pose(q, f"{side}_upper_arm").translation
        elbow = robot.frame_pose(q, f"{side}_forearm").translation
        wrist = robot.frame_pose(q, f"{side}_hand")
        palm = robot.frame_pose(q, f"{side}_palm").translation
        assert palm[0] > 0.1
        assert palm[2] < shoulder[2]
        forearm = wrist.translation - elbow
        assert abs(forearm[2]) < 0.05 * np.linalg.norm(forearm)
        assert forearm[0] > 0.95 * np.linalg.norm(forearm)
        assert wrist.rotation[2, 2] < -0.5  # the palm faces downwards
    head = robot.frame_pose(q, "head").rotation
    np.testing.assert_allclose(head, np.eye(3), atol=1e-12)


def test_rest_configuration_respects_overridden_limits():
    """rest_configuration clips into limits moved by ranges."""
    r = manikin(ranges={"right_elbow_flexion": (0.0, 1.0)})
    q = rest_configuration(r)
    assert r.lower[12] < q[12] < r.upper[12] <= 1.0


def test_rest_configuration_rejects_other_robots():
    """rest_configuration on a robot without the manikin joints raises ModelError."""
    text = """<robot name="one"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      </robot>"""
    with pytest.raises(ModelError, match="manikin"):
        rest_configuration(Robot.from_urdf_string(text))


def test_inertia_matrix_is_symmetric_positive_definite(robot):
    """pin.crba gives a symmetric positive-definite M(q) at random configurations."""
    rng = np.random.default_rng(7)
    data = robot.model.createData()
    for _ in range(5):
        q = robot.random_configuration(rng)
        upper = np.triu(pin.crba(robot.model, data, q))
        m = upper + np.triu(upper, 1).T
        np.testing.assert_allclose(robot.mass_matrix(q), m, atol=1e-12)
        np.testing.assert_allclose(m, m.T, atol=1e-12)
        assert np.linalg.eigvalsh(m).min() > 1e-6


def test_ranges_override_limits():
    """ranges replaces the named joints' limits and leaves the others alone."""
    default = manikin()
    r = manikin(ranges={"right_elbow_flexion": (0.1, 2.0), "cervical_rotation": (-1.0, 0.5)})
    i, j = JOINT_NAMES.index("right_elbow_flexion"), JOINT_NAMES.index("cervical_rotation")
    assert (r.lower[i], r.upper[i]) == pytest.approx((0.1, 2.0))
    assert (r.lower[j], r.upper[j]) == pytest.approx((-1.0, 0.5))
    others = np.ones(23, bool)
    others[[i, j]] = False
    np.testing.assert_array_equal(r.lower[others], default.lower[others])
    np.testing.assert_array_equal(r.upper[others], default.upper[others])


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"ranges": {"right_elbow": (0.0, 1.0)}}, "right_elbow_flexion"),
        ({"ranges": {"right_elbow_flexion": (1.0, 1.0)}}, "lower >= upper"),
        ({"ranges": {"right_elbow_flexion": (2.0, 1.0)}}, "lower >= upper"),
        ({"ranges": {"right_elbow_flexion": (0.0, math.inf)}}, "finite"),
        ({"ranges": {"right_elbow_flexion": 1.0}}, "two numbers"),
        ({"ranges": {"right_elbow_flexion": "12"}}, "two numbers"),
        ({"ranges": [("right_elbow_flexion", (0.0, 1.0))]}, "dict"),
        ({"stature": 0.0}, "stature"),
        ({"stature": -1.75}, "stature"),
        ({"stature": math.nan}, "stature"),
        ({"stature": "tall"}, "stature"),
        ({"stature": 175.0}, "metres"),
        ({"mass": -70.0}, "mass"),
        ({"sex": "robot"}, "female"),
    ],
)
def test_bad_arguments_raise_helpful_errors(kwargs, fragment):
    """Bad stature, mass, sex or ranges raise InvalidInputError naming the problem."""
    with pytest.raises(InvalidInputError, match=fragment):
        manikin_urdf(**kwargs)


def test_unknown_joint_error_lists_the_joint_names():
    """An unknown joint name in ranges gives a message listing every joint."""
    with pytest.raises(InvalidInputError) as info:
        manikin(ranges={"knee": (0.0, 1.0)})
    message = str(info.value)
    assert "'knee'" in message
    assert all(name in message for name in JOINT_NAMES)


def test_robot_keeps_the_urdf_text(robot):
    """manikin().urdf is the text manikin_urdf generates, and write_manikin_urdf writes it."""
    assert robot.urdf == manikin_urdf()
    assert manikin(stature=1.6).urdf == manikin_urdf(stature=1.6)


def test_write_manikin_urdf(tmp_path):
    """write_manikin_urdf writes the URDF text and returns its path."""
    path = write_manikin_urdf(tmp_path / "m.urdf", stature=1.6, sex="female")
    assert path == tmp_path / "m.urdf"
    assert path.read_text(encoding="utf-8") == manikin_urdf(stature=1.6, sex="female")
    with pytest.raises(InvalidInputError, match="directory"):
        write_manikin_urdf(tmp_path)


def test_placo_loads_the_same_model(robot, tmp_path):
    """placo loads the written URDF and agrees with pinocchio's frame placements."""
    placo = pytest.importorskip("placo", reason='placo is not installed (pip install "hqp[bench]")')
    path = write_manikin_urdf(tmp_path / "manikin.urdf")
    wrapper = placo.RobotWrapper(str(path))
    assert list(wrapper.joint_names()) == list(JOINT_NAMES)
    placo_frames = set(wrapper.frame_names())
    assert set(FRAME_NAMES) <= placo_frames
    q = robot.random_configuration(np.random.default_rng(3))
    for name, value in zip(JOINT_NAMES, q, strict=True):
        wrapper.set_joint(name, float(value))
    wrapper.update_kinematics()
    for frame in FRAME_NAMES:
        np.testing.assert_allclose(wrapper.get_T_world_frame(frame),
                                   robot.frame_pose(q, frame).homogeneous, atol=1e-10)
    assert wrapper.total_mass() == pytest.approx(default_mass(1.75), abs=1e-9)
