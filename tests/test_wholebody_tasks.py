"""Whole-body tasks (frame, relative_frame, com, com_support) on a floating-base humanoid
(Talos, free-flyer) and fixed-base robots, and the schemes stepping a standing Talos."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_pose

import hqp
from hqp.robot import example_robot_urdf
from hqp.testing import check_task

TALOS = "talos_data/robots/talos_reduced.urdf"
SRDF = "talos_data/srdf/talos.srdf"
NEW = ["frame", "relative_frame", "com", "com_support"]
FEET = ["left_sole_link", "right_sole_link"]
SOLE = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]])
HAND = "gripper_right_base_link"


@pytest.fixture(scope="module")
def talos() -> hqp.Robot:
    path = example_robot_urdf(TALOS)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path, floating_base=True)


@pytest.fixture(scope="module")
def standing(talos) -> np.ndarray:
    """Talos' half-sitting posture from its SRDF (feet flat on the ground)."""
    pin.loadReferenceConfigurations(talos.model, example_robot_urdf(SRDF), False)
    return np.array(talos.model.referenceConfigurations["half_sitting"])


def talos_examples(robot, rng):
    """Whole-body instances on Talos' own frames (the examples pick generic frames)."""
    yield hqp.make_task("frame", HAND, target=random_pose(rng))
    yield hqp.make_task("frame", "left_sole_link", target=random_pose(rng), convention="local")
    for part in ("pose", "translation", "orientation"):
        yield hqp.make_task("relative_frame", HAND, "gripper_left_base_link",
                            target=random_pose(rng), part=part)
    yield hqp.make_task("com", target=[0.1, 0.0, 0.9], axes="xy")
    yield hqp.make_task("com_support", FEET, SOLE, margin=0.02, q=robot.neutral())


@pytest.mark.parametrize("name", NEW)
def test_contract_on_floating_base(name, talos, rng):
    """Every new task's example passes the whole contract on Talos with a free-flyer:
    J against central finite differences through pin.integrate, zero error at the target."""
    report = check_task(hqp.plugins.get("task", name), talos, rng=rng, configurations=4,
                        inequality_target=True)
    assert "jacobian" in report.passed and "target" in report.passed


def test_contract_of_talos_instances(talos, rng):
    """Local convention, the three relative parts, CoM subsets and contact-frame polygons."""
    for task in talos_examples(talos, rng):
        report = check_task(task, talos, rng=rng, configurations=3, inequality_target=True)
        assert "jacobian" in report.passed and "target" in report.passed, repr(task)


@pytest.mark.parametrize("robot_name", ["manikin", "ur5"])
def test_local_convention_fixed_base(robot_name, request, rng):
    """The local (log6) convention also matches finite differences on fixed-base robots."""
    robot = request.getfixturevalue(robot_name)
    frame = robot.frame_names[-1]
    task = hqp.make_task("frame", frame, target=random_pose(rng), convention="local")
    assert check_task(task, robot, rng=rng, configurations=4).passed[-1] == "target"


def test_frame_errors_are_the_documented_quantities(talos, rng):
    """World convention: rows 0-2 = p − p*, rows 3-5 = log3(R R*ᵀ) (world axes), i.e. the
    translation and orientation tasks stacked; local: log6(T*⁻¹ T)."""
    q = talos.random_configuration(rng)
    target = random_pose(rng)
    talos.update(q)
    pose = talos.frame_pose(q, HAND)
    e = hqp.make_task("frame", HAND, target=target).evaluate(talos).error
    assert np.allclose(e[:3], pose.translation - target.translation, atol=1e-12)
    assert np.allclose(e[3:], pin.log3(pose.rotation @ target.rotation.T), atol=1e-9)
    world = hqp.make_task("frame", HAND, target=target).evaluate(talos)
    tr = hqp.make_task("translation", HAND, target=target.translation).evaluate(talos)
    ori = hqp.make_task("orientation", HAND, target=target.rotation).evaluate(talos)
    assert np.allclose(world.jacobian, np.vstack([tr.jacobian, ori.jacobian]), atol=1e-12)
    local = hqp.make_task("frame", HAND, target=target, convention="local").evaluate(talos)
    assert np.allclose(local.error, pin.log6(target.actInv(pose)).vector, atol=1e-12)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="convention"):
        hqp.make_task("frame", HAND, convention="body")
    with pytest.raises(hqp.errors.HqpError, match=r"\(4, 4\)"):
        hqp.make_task("frame", HAND, target=np.eye(3))


def test_relative_frame_ignores_the_base(talos, rng):
    """The relative pose equals T_ref⁻¹ T_frame, and its Jacobian has zero base columns."""
    q = talos.random_configuration(rng)
    talos.update(q)
    task = hqp.make_task("relative_frame", HAND, "gripper_left_base_link",
                         target=pin.SE3.Identity())
    term = task.evaluate(talos)
    rel = talos.frame_pose(q, "gripper_left_base_link").actInv(talos.frame_pose(q, HAND))
    assert np.allclose(term.error[:3], rel.translation, atol=1e-12)
    assert np.allclose(term.error[3:], pin.log3(rel.rotation), atol=1e-9)
    assert np.abs(term.jacobian[:, :6]).max() < 1e-12


def test_com_task_matches_pinocchio(talos, rng):
    """com error = centerOfMass − target on the chosen axes."""
    q = talos.random_configuration(rng)
    talos.update(q)
    c = pin.centerOfMass(talos.model, talos.model.createData(), q)
    target = np.array([0.3, -0.2, 0.5])
    term = hqp.make_task("com", target=target, axes="zx").evaluate(talos)
    assert np.allclose(term.error, (c - target)[[2, 0]], atol=1e-12)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="axes"):
        hqp.make_task("com", axes="xw")


def _edge_distance(p, a, b):
    """Signed distance of p to the line a→b, positive on the left (inside a CCW polygon)."""
    t = (b - a) / np.linalg.norm(b - a)
    return t[0] * (p[1] - a[1]) - t[1] * (p[0] - a[0])


def test_com_support_rows_are_edge_distances(talos, standing, rng):
    """The polygon is the hull of the 8 sole corners (4 vertices around both feet); each
    row's error is the signed distance of the CoM projection to its edge minus the margin,
    computed independently; the standing CoM is inside."""
    task = hqp.make_task("com_support", FEET, SOLE, margin=0.01, q=standing)
    task.bind(talos)
    poly = task.polygon
    corners = task.contact_positions(talos, standing)
    assert poly.shape == (4, 2) and task.dim == 4
    assert np.ptp(corners[:, 2]) < 1e-3  # feet (nearly) flat in half-sitting
    for q in (standing, talos.random_configuration(rng)):
        talos.update(q)
        c = talos.com()[:2]
        e = task.evaluate(talos).error
        ref = [_edge_distance(c, poly[i], poly[(i + 1) % 4]) - 0.01 for i in range(4)]
        assert np.allclose(e, ref, atol=1e-12)
    talos.update(standing)
    assert np.all(task.evaluate(talos).error > 0)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="non-collinear"):
        hqp.make_task("com_support", FEET, q=standing).bind(talos)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="either"):
        hqp.make_task("com_support")


def standing_stack(talos, q0, hand_offset=(0.1, -0.4, -0.4)):
    feet = [hqp.make_task("frame", f, target=talos.frame_pose(q0, f), label=f) for f in FEET]
    support = hqp.make_task("com_support", FEET, SOLE, margin=0.02, q=q0)
    hand_target = pin.SE3(talos.frame_pose(q0, HAND))
    hand_target.translation = hand_target.translation + np.array(hand_offset)
    hand = hqp.make_task("frame", HAND, target=hand_target, gain=0.5)
    posture = hqp.make_task("posture", target=q0, gain=0.1)
    return feet, support, hand, posture


def test_hqp_steps_standing_talos(talos, standing):
    """hqp with feet frames + com_support at level 1, the right hand low and out at level 2,
    posture at level 3: every step finite, CoM inside the polygon (margin less 1e-4), joint
    limits held, the base (unbounded) moves, the hand converges. The feet rows are met to
    first order only: the first steps (0.5 rad, the trust region) leave a linearisation drift
    (measured 1.4e-2 at step 0), which level 1 then removes (below 1e-6 from step 11)."""
    q = standing.copy()
    feet, support, hand, posture = standing_stack(talos, q)
    scheme = hqp.make_scheme("hqp", talos, hqp.Stack([feet + [support], [hand], [posture]]))
    talos.update(q)
    start_hand = np.linalg.norm(hand.evaluate(talos).error[:3])
    drift = []
    for _ in range(40):
        result = scheme.step(q)
        assert np.all(np.isfinite(result.dq))
        q = talos.integrate(q, result.dq)
        talos.update(q)
        drift.append(max(np.abs(f.evaluate(talos).error).max() for f in feet))
        assert support.distances(talos).min() > 0.02 - 1e-4  # active rows: 2e-6 drift seen
        assert talos.limit_violation(q).max() <= 1e-9
    assert max(drift) < 0.03 and max(drift[15:]) < 1e-6
    assert np.linalg.norm(talos.difference(standing, q)[:6]) > 1e-3  # the base moved
    assert np.linalg.norm(hand.evaluate(talos).error) < 1e-3 * start_hand


@pytest.mark.parametrize("scheme_name", ["stack", "global"])
def test_analytic_schemes_on_floating_base(scheme_name, talos, standing):
    """stack and global step Talos with feet + CoM equality tasks (finite, feet held by the
    stack's strict first level); com_support is rejected by them."""
    q = standing.copy()
    feet, support, hand, posture = standing_stack(talos, q, hand_offset=(0.05, -0.05, -0.05))
    com = hqp.make_task("com", target=talos.com(q), axes="xy")
    levels = [feet + [com], [hand], [posture]] if scheme_name == "stack" else \
        [feet + [com] + [hand]]
    scheme = hqp.make_scheme(scheme_name, talos, hqp.Stack(levels))
    for _ in range(10):
        result = scheme.step(q)
        assert np.all(np.isfinite(result.dq))
        q = talos.integrate(q, result.dq)
    talos.update(q)
    for f in feet:
        assert np.abs(f.evaluate(talos).error).max() < 1e-3
    with pytest.raises(hqp.errors.HqpError):
        hqp.make_scheme(scheme_name, talos, hqp.Stack([feet + [support], [hand]])).step(q)


def test_a_relative_frames_frames_and_part_are_fixed():
    """frame, reference and part set the task's rows: none is assignable after construction."""
    task = hqp.make_task("relative_frame", "right_palm", "head", part="translation")
    for name, value in (("frame", "left_palm"), ("reference", "torso"), ("part", "pose")):
        with pytest.raises(AttributeError):
            setattr(task, name, value)
    assert (task.frame, task.reference, task.part, task.dim) == (
        "right_palm", "head", "translation", 3)
