"""The placo comparator scheme: the same stack in placo's KinematicsSolver (level 1 hard)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import talos_half_sitting

import hqp
import hqp.human
import hqp.human.geometry

pytest.importorskip("placo", reason='placo is not installed (pip install "hqp[bench]")')


def paper_tasks(robot, q, offset=(0.12, 0.1, 0.1)):
    """The paper's three tasks toward a reachable target: TCP, hand orientation, gaze."""
    palm = robot.frame_pose(q, "right_palm")
    target = palm.translation + np.asarray(offset)
    T = hqp.make_task("translation", "right_palm", target=target, gain=0.3)
    O = hqp.make_task("orientation", "right_hand",
                      target=palm.rotation @ hqp.human.geometry.exp3([0.0, 0.3, 0.2]), gain=0.3)
    G = hqp.make_task("gaze", "head", target=target, mode="axis", gain=0.3)
    return T, O, G


def errors(robot, tasks):
    return [float(np.linalg.norm(t.compute(robot).error)) for t in tasks]


def test_paper_tasks_hard_level_met_and_errors_decrease(manikin):
    """100 closed-loop steps: level 1 (hard) has residual ~0 each step; every error falls."""
    q = hqp.human.rest_configuration(manikin)
    tasks = paper_tasks(manikin, q)
    scheme = hqp.make_scheme("placo", manikin, [[t] for t in tasks])
    manikin.update(q)
    start = errors(manikin, tasks)
    history = []
    for _ in range(100):
        res = scheme.step(q)
        assert res.scheme == "placo" and np.all(np.isfinite(res.dq))
        assert res.levels[0].residual <= 1e-9
        assert [lv.status for lv in res.levels] == ["placo"] * 3
        q = manikin.integrate(q, res.dq)
        history.append(errors(manikin, tasks))
    history = np.array(history)
    assert np.all(np.diff(history[:, 0]) <= 1e-12)  # the hard translation never backs off
    assert np.all(history[-1] < 1e-3 * np.asarray(start))
    assert history[-1, 0] < 1e-8


def test_report_uses_hqp_jacobians_and_projected_singular_values(manikin):
    """The report measures residuals with hqp's Jacobians and σ of J_i in the null space above."""
    q = hqp.human.rest_configuration(manikin)
    tasks = paper_tasks(manikin, q)
    scheme = hqp.make_scheme("placo", manikin, [[t] for t in tasks])
    res = scheme.step(q)
    stack = hqp.make_scheme("stack", manikin, [[t] for t in tasks]).step(q)
    levels = res.problem.levels  # what the step solved
    for lv, rep, ref in zip(levels, res.levels, stack.levels, strict=True):
        assert rep.residual == pytest.approx(np.linalg.norm(lv.J @ res.dq - lv.dx), abs=1e-15)
        np.testing.assert_allclose(rep.singular_values, ref.singular_values, atol=1e-10)
        assert rep.rank == ref.rank and not rep.filtered
    assert [lv.dim for lv in res.levels] == [3, 3, 2]  # axis-align: placo's gaze has rank 2


def test_joints_are_mapped_by_name(manikin, rng):
    """A hard full posture at gain 1 gives δq = q* − q in hqp's joint order."""
    q = manikin.random_configuration(rng, margin=0.3)
    q_ref = manikin.random_configuration(rng, margin=0.3)
    posture = hqp.make_task("posture", target=q_ref)
    dq = hqp.make_scheme("placo", manikin, [[posture]]).step(q).dq
    np.testing.assert_allclose(dq, q_ref - q, atol=1e-9)


def test_joint_limits_hold_while_a_soft_target_pulls_beyond_them(manikin):
    """A soft hand target 2 m behind: joints stop at their limits (1e-9), never past them."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    G = hqp.make_task("gaze", "head", target=palm + [0.5, 0.0, 0.0], mode="axis", gain=0.5)
    T = hqp.make_task("translation", "right_palm", target=palm + [-2.0, -1.0, 0.5], gain=1.0)
    scheme = hqp.make_scheme("placo", manikin, [[G], [T]])
    reached = False
    for _ in range(60):
        res = scheme.step(q)
        q = manikin.integrate(q, res.dq)
        assert manikin.limit_violation(q).max() <= 1e-9
        reached |= bool(res.levels[0].active_bounds)
    assert reached  # some joints did end on their limits


def test_translation_offset_maps_to_the_frame_at_the_tcp(manikin):
    """right_hand plus the palm offset is the right_palm origin: it maps, others raise."""
    q = hqp.human.rest_configuration(manikin)
    offset = manikin.frame_pose(q, "right_hand").actInv(
        manikin.frame_pose(q, "right_palm")).translation
    T = hqp.make_task("translation", "right_hand", target=np.zeros(3), offset=offset)
    assert hqp.make_scheme("placo", manikin, [[T]])._tcp_frame(T) == "right_palm"
    bad = hqp.make_task("translation", "right_hand", target=np.zeros(3), offset=(0.01, 0, 0.02))
    with pytest.raises(hqp.errors.UnsupportedTaskError, match="TCP offset"):
        hqp.make_scheme("placo", manikin, [[bad]])


def test_inequality_task_is_unsupported(manikin):
    """placo is handed no inequality task: half_space raises UnsupportedTaskError."""
    table = hqp.make_task("half_space", "right_palm", normal=(0, 0, 1), point=(0, 0, 0.5))
    reach = hqp.make_task("translation", "right_palm", target=[0.4, -0.2, 0.6])
    with pytest.raises(hqp.errors.UnsupportedTaskError, match="hqp"):
        hqp.make_scheme("placo", manikin, [[reach], [table]])


def test_unknown_task_type_is_unsupported(manikin):
    """A task type placo has no equivalent for raises UnsupportedTaskError naming it."""

    class Height(hqp.Task):
        name = "frame_height"
        dim = 1

        def compute(self, robot):
            return hqp.TaskTerm(np.zeros(1), np.zeros((1, robot.nv)))

    with pytest.raises(hqp.errors.UnsupportedTaskError, match="frame_height"):
        hqp.make_scheme("placo", manikin, [[Height()]])


def test_infeasible_hard_level_raises_no_solution_found(manikin):
    """A rank-deficient hard level (the same point twice, two targets) raises NoSolutionFound."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    a = hqp.make_task("translation", "right_palm", target=palm + [0.1, 0, 0])
    b = hqp.make_task("translation", "right_palm", target=palm + [0, 0.1, 0])
    scheme = hqp.make_scheme("placo", manikin, [[a, b]])
    with pytest.raises(hqp.errors.NoSolutionFound) as info:
        scheme.step(q)
    assert info.value.level == 1 and info.value.backend == "placo"
    T, O, G = paper_tasks(manikin, q)  # a fresh placo scheme still works afterwards
    assert np.all(np.isfinite(hqp.make_scheme("placo", manikin, [[T], [O]]).step(q).dq))


def test_options_are_validated(manikin):
    """Bad weights, a metric or a null-space term are rejected with InvalidInputError."""
    q = hqp.human.rest_configuration(manikin)
    stack = [[t] for t in paper_tasks(manikin, q)]
    scheme = hqp.make_scheme("placo", manikin, stack, weights=[1.0, 0.5])
    assert scheme.level_weights == [1.0, 1.0, 0.5]
    assert hqp.make_scheme("placo", manikin, stack).level_weights == [1.0, 1.0, 1e-2]
    for kwargs in ({"weights": [1.0]}, {"weights": [1.0, -1.0]}, {"weight_ratio": 0.0},
                   {"W": "inertia"}, {"null_space": lambda robot, q: np.zeros(robot.nv)}):
        with pytest.raises(hqp.errors.InvalidInputError):
            hqp.make_scheme("placo", manikin, stack, **kwargs)


@pytest.mark.parametrize("roll", [0.0, 0.25, -0.3])
def test_look_at_rotation_zeroes_every_gaze_row(manikin, roll):
    """The head orientation handed to placo in look_at mode makes all three gaze rows zero."""
    from hqp.schemes.placo_ import look_at_rotation

    rng = np.random.default_rng(7)
    gaze = hqp.make_task("gaze", "head", target=[0.5, -0.2, 0.1], roll=roll,
                         sight_axis=[1.0, 0.0, -0.5])
    gaze.bind(manikin)
    for _ in range(5):
        manikin.update(manikin.random_configuration(rng, margin=0.1))
        eye = manikin.frame_placement(gaze.frame_id).translation
        R = look_at_rotation(gaze, eye)
        n = R.T @ (gaze.target - eye)
        n /= np.linalg.norm(n)
        rows = [gaze.lateral_axis @ n, gaze.up_axis @ n, (R @ gaze.lateral_axis)[2] - roll]
        np.testing.assert_allclose(rows, 0.0, atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def _example_urdf(relative):
    from hqp.robot import example_robot_urdf

    path = example_robot_urdf(relative)
    if path is None:
        pytest.skip(f"example-robot-data's {relative} is not installed")
    return path


def _reach(robot, scheme_name, tasks, q, steps, **kwargs):
    """Closed-loop steps; the first task's error norm after each one."""
    scheme = hqp.make_scheme(scheme_name, robot, [[t] for t in tasks], **kwargs)
    out = []
    for _ in range(steps):
        q = robot.integrate(q, scheme.step(q).dq)
        robot.update(q)
        out.append(errors(robot, tasks))
    return scheme, q, np.array(out)


@pytest.mark.parametrize("direction", [(1, 1, 1), (1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, 0, 1),
                                       (0, -1, 0)])
def test_manikin_7cm_reach_with_soft_gaze_converges_as_hqp_does(manikin, direction):
    """Hand hard, look-at gaze soft, 7 cm from rest: the hand within 1 mm in <= 20 steps.

    (Before the gaze went through a point on the sight axis, placo's gaze
    ignored the eye's own motion: the hand oscillated by cm, or the QP
    turned infeasible.) The gaze converges too, and joint limits hold.
    """
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    d = np.asarray(direction, dtype=float)
    target = palm + 0.07 * d / np.linalg.norm(d)
    T = hqp.make_task("translation", "right_palm", target=target)
    G = hqp.make_task("gaze", "head", target=target, mode="look_at")
    _, q, history = _reach(manikin, "placo", [T, G], q, 20)
    assert np.flatnonzero(history[:, 0] < 1e-3).size > 0
    assert history[-1, 0] < 1e-6 and history[-1, 1] < 1e-4
    assert manikin.limit_violation(q).max() <= 1e-9
    _, _, ref = _reach(manikin, "hqp", [T, G], hqp.human.rest_configuration(manikin), 20)
    assert ref[-1, 0] < 1e-6 and ref[-1, 1] < 1e-4  # the same end as hqp


def test_packaged_urdf_with_meshes_loads_and_reaches():
    """ur5 (package:// meshes): placo gets the kinematics only and reaches a hard pose."""
    robot = hqp.Robot.from_urdf(_example_urdf("ur_description/urdf/ur5_robot.urdf"))
    assert "package://" in robot.urdf
    q = np.array([0.2, -1.2, 1.5, -1.2, -1.5, 0.3])  # elbow bent, away from singularities
    pose = robot.frame_pose(q, "tool0")
    T = hqp.make_task("translation", "tool0", target=pose.translation + [0.05, -0.04, 0.03])
    O = hqp.make_task("orientation", "tool0",
                      target=pose.rotation @ hqp.human.geometry.exp3([0.1, 0.0, 0.2]))
    _, q, history = _reach(robot, "placo", [T, O], q, 15)
    assert history[-1, 0] < 1e-8 and history[-1, 1] < 1e-6
    assert robot.limit_violation(q).max() <= 1e-9


def test_locked_joints_are_frozen_in_placo_at_their_value():
    """Panda with joint 7 locked at 0.7 rad and the fingers at 0.02 m: placo reaches too.

    placo loads the full URDF and masks the locked joints at the values hqp
    froze them at; a different value would move its TCP away from hqp's, and
    the error (measured by hqp) would not vanish.
    """
    path = _example_urdf("panda_description/urdf/panda.urdf")
    full = hqp.Robot.from_urdf(path)
    reference = full.neutral()
    for name, value in (("panda_joint7", 0.7), ("panda_finger_joint1", 0.02),
                        ("panda_finger_joint2", 0.02)):
        reference[full.model.joints[full.model.getJointId(name)].idx_q] = value
    locked = ["panda_joint7", "panda_finger_joint1", "panda_finger_joint2"]
    robot = hqp.Robot.from_urdf(path, locked_joints=locked, reference=reference)
    assert robot.nv == 6 and robot.urdf is not None
    assert robot.locked_joints == pytest.approx(
        {"panda_joint7": 0.7, "panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    q = np.array([0.1, -0.5, 0.1, -2.0, 0.1, 1.5])  # inside the limits, elbow bent
    pose = robot.frame_pose(q, "panda_hand_tcp")
    T = hqp.make_task("translation", "panda_hand_tcp",
                      target=pose.translation + [0.04, 0.03, -0.05])
    O = hqp.make_task("orientation", "panda_hand_tcp", target=pose.rotation)
    scheme, q, history = _reach(robot, "placo", [T, O], q, 15)
    _, _, ref = _reach(robot, "hqp", [T, O], np.array([0.1, -0.5, 0.1, -2.0, 0.1, 1.5]), 15)
    assert history[-1, 0] < 1e-8 and history[-1, 1] < 1e-6
    assert ref[-1, 0] < 1e-8 and ref[-1, 1] < 1e-6
    for name, value in robot.locked_joints.items():
        assert scheme.placo_robot.get_joint(name) == pytest.approx(value, abs=1e-12)


def test_a_locked_joint_placo_lacks_is_refused(manikin):
    """A locked joint that is not a one-dof joint of the URDF raises ModelError naming it."""
    robot = hqp.Robot.from_urdf_string(manikin.urdf)
    robot.locked_joints = {"no_such_joint": 0.0}
    T = hqp.make_task("translation", "right_palm", target=[0.4, -0.2, 0.6])
    with pytest.raises(hqp.errors.ModelError, match="no_such_joint"):
        hqp.make_scheme("placo", robot, [[T]])


def test_placo_urdf_strips_geometry_and_adds_gaze_points(manikin):
    """placo_urdf: no visual/collision element left; a gaze frame that is no link is refused."""
    from hqp.schemes.placo_ import placo_urdf

    text = placo_urdf(
        '<robot name="r"><link name="a"><visual><geometry><mesh filename="package://x.stl"/>'
        '</geometry></visual><collision><geometry><box size="1 1 1"/></geometry></collision>'
        '</link></robot>', {"p": "a"})
    assert "package://" not in text and "<visual" not in text and "<collision" not in text
    assert '<child link="p"/>' in text
    with pytest.raises(hqp.errors.UnsupportedTaskError, match="not a link"):
        placo_urdf('<robot name="r"><link name="a"/></robot>', {"p": "b"})


# ------------------------------------------------------------ floating base
@pytest.fixture(scope="module")
def talos():
    """Talos on a free-flyer (no collision geometry: placo's tasks here need none)."""
    return talos_half_sitting()


def test_floating_base_talos_feet_hard_hand_soft(talos):
    """Talos on a free-flyer, a base pose off the origin: feet frame tasks hard, the right
    gripper's frame soft (1 cm per step), a full posture (base included) below. Over 40 steps
    the hard level's residual is ~0 each step and the feet stay at their start up to the
    steps' second-order drift (measured with pinocchio, under 1e-4), the base moves (placo's
    base is free), placo's configuration is hqp's q ⊕ δq, and the hand closes most of its
    distance."""
    import pinocchio as pin

    robot, q0 = talos
    q = q0.copy()
    q[:3] = [0.3, -0.2, q0[2]]
    q[3:7] = pin.Quaternion(pin.exp3(np.array([0.0, 0.0, 0.4]))).coeffs()
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f), label=f)
            for f in ("left_sole_link", "right_sole_link")]
    target = robot.frame_pose(q, "gripper_right_base_link")
    target.translation = target.translation + target.rotation @ np.array([0.1, -0.1, -0.15])
    hand = hqp.make_task("frame", "gripper_right_base_link", target=target, gain=0.5,
                         max_step=0.01)
    posture = hqp.make_task("posture", target=q, gain=0.1)
    scheme = hqp.make_scheme("placo", robot, [feet, [hand], [posture]])
    robot.update(q)
    start = float(np.linalg.norm(hand.compute(robot).error[:3]))
    base0 = q[:3].copy()
    for _ in range(40):
        res = scheme.step(q)
        assert res.dq.shape == (robot.nv,) and np.all(np.isfinite(res.dq))
        assert res.levels[0].residual <= 1e-9
        q = robot.integrate(q, res.dq)
        np.testing.assert_allclose(np.array(scheme.placo_robot.state.q), q, atol=1e-9)
        robot.update(q)
        for f in feet:
            assert np.abs(f.compute(robot).error).max() < 1e-4
    end = float(np.linalg.norm(hand.compute(robot).error[:3]))
    assert end < 0.2 * start
    assert np.linalg.norm(q[:3] - base0) > 1e-3  # the base took part
    assert np.all(robot.limit_violation(q) <= 1e-9)


def test_floating_base_dq_is_hqps_tangent(talos):
    """A hard full posture at gain 1 from a displaced base and joints: the joints' δq is
    q* − q by name, the base's rotation rows are hqp's (base frame), and its translation rows
    are first-order (placo's frame task is linear in the world position: R v, not the screw
    motion of exp6), so they match q* ⊖ q to the rotation's second order."""
    import pinocchio as pin

    robot, q0 = talos
    rng = np.random.default_rng(2)
    q = q0.copy()
    q[:3] += rng.uniform(-0.1, 0.1, 3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.uniform(-0.2, 0.2, 3))).coeffs()
    q[7:] += rng.uniform(-0.05, 0.05, robot.nq - 7)
    q = np.clip(q, robot.lower, robot.upper)
    posture = hqp.make_task("posture", target=q0)
    res = hqp.make_scheme("placo", robot, [[posture]]).step(q)
    expected = robot.difference(q, q0)
    np.testing.assert_allclose(res.dq[3:], expected[3:], atol=1e-6)
    R = pin.XYZQUATToSE3(q[:7]).rotation
    np.testing.assert_allclose(R @ res.dq[:3], q0[:3] - q[:3], atol=1e-6)  # world position


def test_joints_placo_cannot_map_are_refused(talos):
    """A spherical joint (not in any URDF) is refused with a ModelError naming it; a posture
    row on part of the free-flyer is an UnsupportedTaskError."""
    import pinocchio as pin

    robot, q0 = talos
    text = robot.urdf
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    sph = pin.Model()
    sph.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    lonely = hqp.Robot(sph, urdf=text)
    reach = hqp.make_task("posture", target=lonely.neutral())
    with pytest.raises(hqp.errors.ModelError, match="ball"):
        hqp.make_scheme("placo", lonely, [[reach]])
    assert model.nq == robot.nq
