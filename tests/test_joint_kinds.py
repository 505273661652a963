"""Step limits on every kind of joint, in the tangent space the step lives in.

Continuous joints (q a unit (cos θ, sin θ)), a planar base (q = (x, y, cos θ,
sin θ)), spherical joints and a free-flyer: the trust region ``max_joint_step``,
the URDF speed limit ``v_max dt`` and the acceleration bound ``a_max dt²`` hold
on their tangent coordinates, in closed loop, on both executors.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import hqp
from hqp.robot import example_robot_urdf

TOL = 1e-9
EXECUTORS = ["native", "reference"]


def _erd(relative: str) -> str:
    path = example_robot_urdf(relative)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return path


@pytest.fixture(scope="module")
def kinova() -> hqp.Robot:
    """Kinova Jaco 6-dof: joints 1, 4 and 6 are continuous (URDF speed 0.63–0.84 rad/s)."""
    return hqp.Robot.from_urdf(_erd("kinova_description/robots/kinova.urdf"), geometry=False)


@pytest.fixture(scope="module")
def tiago_planar() -> hqp.Robot:
    """Tiago on a planar base (x, y, yaw), with its two continuous wheels."""
    model = pin.buildModelFromUrdf(_erd("tiago_description/robots/tiago_no_hand.urdf"),
                                   pin.JointModelPlanar())
    return hqp.Robot.from_model(model)


@pytest.fixture(scope="module")
def solo() -> hqp.Robot:
    """Solo-12 on a free-flyer base."""
    return hqp.Robot.from_urdf(_erd("solo_description/robots/solo12.urdf"), floating_base=True,
                               geometry=False)


def continuous_dofs(robot: hqp.Robot) -> np.ndarray:
    """Tangent indices of the joints with nq = 2, nv = 1."""
    m = robot.model
    return np.array([m.joints[j].idx_v for j in range(1, m.njoints)
                     if m.joints[j].nq == 2 and m.joints[j].nv == 1], dtype=int)


def expected_step_max(robot: hqp.Robot, dt: float, max_joint_step: float) -> np.ndarray:
    """``min(URDF speed · dt, max_joint_step)`` per tangent coordinate, the free-flyer free."""
    out = np.minimum(robot.velocity_limit * dt, max_joint_step)
    m = robot.model
    for j in range(1, m.njoints):
        if m.joints[j].shortname() == "JointModelFreeFlyer":
            v = m.joints[j].idx_v
            out[v:v + 6] = robot.velocity_limit[v:v + 6] * dt
    return out


def far_reach(robot: hqp.Robot, q: np.ndarray, frame: str, offset) -> hqp.Task:
    target = robot.frame_pose(q, frame).translation + np.asarray(offset, dtype=float)
    return hqp.make_task("translation", frame, target=target)


def run(robot, scheme, q, steps):
    """Closed loop ``q ← q ⊕ δq``; the steps (steps, nv)."""
    out = []
    for _ in range(steps):
        dq = scheme.step(q).dq
        out.append(dq)
        q = robot.integrate(q, dq)
    return np.array(out)


@pytest.mark.parametrize("executor", EXECUTORS)
def test_continuous_wrist_steps_hold_trust_region_speed_and_acceleration(kinova, executor):
    """A far reach (1 m off) and a posture that turns the continuous joints by 3 rad: every
    step of every joint (the continuous ones included) within min(v_max dt, max_joint_step)
    and within a_max dt² of the previous step, and the continuous joints' bound is reached."""
    robot = kinova
    dt, a_max, mjs = 0.05, 2.0, 0.02
    q0 = robot.neutral()
    cont = continuous_dofs(robot)
    assert cont.size == 3
    T = far_reach(robot, q0, "j2s6s200_end_effector", [0.6, -0.5, 0.5])
    turn = np.zeros(robot.nv)
    turn[cont] = 3.0
    P = hqp.make_task("posture", robot.integrate(q0, turn))
    scheme = hqp.make_scheme("hqp", robot, [[T], [P]], dt=dt, a_max=a_max,
                             max_joint_step=mjs, executor=executor)
    steps = run(robot, scheme, q0, 40)
    bound = expected_step_max(robot, dt, mjs)
    assert np.all(np.abs(steps) <= bound + TOL)
    assert np.all(np.abs(np.diff(steps, axis=0)) <= a_max * dt * dt + TOL)
    # The bound binds on a continuous joint, so the test tests it.
    assert np.max(np.abs(steps[:, cont]) / bound[cont]) > 0.99


@pytest.mark.parametrize("executor", EXECUTORS)
def test_continuous_joint_speed_limit_from_the_urdf(kinova, executor):
    """dt only (URDF speeds 0.63 and 0.84 rad/s, no trust region): the continuous joints
    step at most v_max dt, and reach it."""
    robot = kinova
    dt = 0.01
    q0 = robot.neutral()
    cont = continuous_dofs(robot)
    turn = np.zeros(robot.nv)
    turn[cont] = 2.0
    P = hqp.make_task("posture", robot.integrate(q0, turn))
    scheme = hqp.make_scheme("hqp", robot, [[P]], dt=dt, max_joint_step=None,
                             executor=executor)
    steps = run(robot, scheme, q0, 10)
    vdt = robot.velocity_limit * dt
    assert np.all(np.abs(steps) <= vdt + TOL)
    np.testing.assert_allclose(np.abs(steps[:, cont]).max(axis=0), vdt[cont], rtol=1e-9)


@pytest.mark.parametrize("executor", EXECUTORS)
def test_planar_base_and_wheels_hold_their_bounds(tiago_planar, executor):
    """Tiago's planar base (v_x, v_y, ω) and wheels under max_joint_step, the URDF speeds
    and a_max, reaching 2 m away: every tangent coordinate within its bounds; the base's
    trust region binds."""
    robot = tiago_planar
    dt, a_max, mjs = 0.05, 4.0, 0.03
    q0 = robot.neutral()
    T = far_reach(robot, q0, "arm_tool_link", [2.0, 1.0, 0.0])
    turn = np.zeros(robot.nv)
    turn[continuous_dofs(robot)] = 5.0
    P = hqp.make_task("posture", robot.integrate(q0, turn))
    scheme = hqp.make_scheme("hqp", robot, [[T], [P]], dt=dt, a_max=a_max,
                             max_joint_step=mjs, executor=executor)
    steps = run(robot, scheme, q0, 30)
    bound = expected_step_max(robot, dt, mjs)
    assert np.all(np.abs(steps) <= bound + TOL)
    assert np.all(np.abs(np.diff(steps, axis=0)) <= a_max * dt * dt + TOL)
    assert np.max(np.abs(steps[:, :3])) > 0.99 * mjs  # the base moved as fast as allowed
    assert np.max(np.abs(steps[:, continuous_dofs(robot)])) > 0.99 * mjs


@pytest.mark.parametrize("executor", EXECUTORS)
def test_free_flyer_base_step_limit(solo, executor):
    """Solo-12 moving its base 1 m with max_base_step = (1 cm, 0.02 rad): the base's
    linear and angular tangent coordinates stay within them (and reach the translation
    bound); without it the base moves further in one step."""
    robot = solo
    q0 = robot.neutral()
    pose = robot.frame_pose(q0, "base_link")
    B = hqp.make_task("frame", "base_link",
                      target=pin.SE3(pin.exp3(np.array([0.0, 0.0, 1.0])),
                                     pose.translation + [1.0, 0.0, 0.0]))
    limited = hqp.make_scheme("hqp", robot, [[B]], max_base_step=(0.01, 0.02),
                              executor=executor)
    steps = run(robot, limited, q0, 5)
    assert np.all(np.abs(steps[:, :3]) <= 0.01 + TOL)
    assert np.all(np.abs(steps[:, 3:6]) <= 0.02 + TOL)
    assert np.max(np.abs(steps[:, :3])) > 0.99 * 0.01
    free = hqp.make_scheme("hqp", robot, [[B]], executor=executor)
    assert np.max(np.abs(free.step(q0).dq[:3])) > 0.1  # off by default
    kinds = limited.step_bounds.kinds(q0)[1]
    assert kinds[:3] == ["base step"] * 3 and kinds[6] == "trust region"


def test_spherical_joint_gets_the_trust_region_on_each_tangent_coordinate():
    """A spherical joint (quaternion, 3 dof) under max_joint_step: a box on each rotation
    coordinate, reported as "trust region", and excess agrees with it."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.addJointFrame(j)
    model.appendBodyToJoint(j, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    model.addBodyFrame("link", j, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5])), -1)
    robot = hqp.Robot.from_model(model)
    b = hqp.StepBounds(robot, max_joint_step=0.1)
    q = robot.neutral()
    lo, hi = b(q)
    np.testing.assert_array_equal(hi, [0.1] * 3)
    np.testing.assert_array_equal(lo, [-0.1] * 3)
    assert b.kinds(q) == (["trust region"] * 3, ["trust region"] * 3)
    np.testing.assert_allclose(b.excess(q, np.array([0.3, -0.05, -0.2])), [0.2, 0.0, 0.1])


@pytest.mark.parametrize("name", ["stack", "global"])
def test_analytic_schemes_scale_into_the_trust_region_and_report_speed_excess(kinova, name):
    """The analytic schemes honour max_joint_step on the continuous joints by scaling δX,
    and report their excess over v_max dt in result.extras["limit_excess"] by joint name."""
    robot = kinova
    q0 = robot.neutral()
    cont = continuous_dofs(robot)
    turn = np.zeros(robot.nv)
    turn[cont] = 3.0
    P = hqp.make_task("posture", robot.integrate(q0, turn))
    scheme = hqp.make_scheme(name, robot, [[P]])
    scheme.set_step_limits(dt=0.01, max_joint_step=0.2)
    res = scheme.step(q0)
    assert np.max(np.abs(res.dq)) <= 0.2 + TOL
    assert np.max(np.abs(res.dq[cont])) > 0.99 * 0.2
    assert "trust_region_scale" in res.extras
    excess = res.extras["limit_excess"]
    names = robot.joint_names
    for j in cont:  # 0.2 rad per step against 0.63–0.84 rad/s · 0.01 s
        assert excess[names[j]] == pytest.approx(abs(res.dq[j]) - robot.velocity_limit[j] * 0.01)


def test_kinds_and_excess_agree_with_the_bounds_on_every_joint(tiago_planar):
    """At random configurations, each coordinate's kind names the rule that sets its bound,
    and excess is the distance outside the same bounds."""
    robot = tiago_planar
    rng = np.random.default_rng(3)
    b = hqp.StepBounds(robot, dt=0.01, max_joint_step=0.02)
    step_max = expected_step_max(robot, 0.01, 0.02)
    np.testing.assert_array_equal(b.step_max, step_max)
    for _ in range(5):
        q = robot.random_configuration(rng)
        lo, hi = b(q)
        lo_kind, hi_kind = b.kinds(q)
        for j in range(robot.nv):
            if b.q_index[j] < 0:  # no position limit: speed or trust region
                want = "velocity" if robot.velocity_limit[j] * 0.01 < 0.02 else "trust region"
                assert hi[j] == step_max[j] and hi_kind[j] == want
                assert lo[j] == -step_max[j] and lo_kind[j] == want
        dq = rng.normal(scale=0.05, size=robot.nv)
        np.testing.assert_array_equal(b.excess(q, dq),
                                      np.maximum(np.maximum(lo - dq, dq - hi), 0.0))


@pytest.mark.parametrize("name", ["stack", "global"])
def test_analytic_schemes_honour_the_base_step_and_the_joint_trust_region_together(solo, name):
    """A far base move with max_base_step = (1 cm, 0.02 rad) and max_joint_step = 0.05: the
    analytic step, scaled by one factor per level, keeps every tangent coordinate within its
    own limit (three different limits at once), and one of them is reached."""
    robot = solo
    q0 = robot.neutral()
    pose = robot.frame_pose(q0, "base_link")
    B = hqp.make_task("frame", "base_link",
                      target=pin.SE3(pin.exp3(np.array([0.0, 0.3, 1.0])),
                                     pose.translation + [1.0, 0.5, 0.0]))
    F = far_reach(robot, q0, "FL_FOOT", [0.3, 0.2, 0.2])
    scheme = hqp.make_scheme(name, robot, [[B], [F]])
    scheme.set_step_limits(max_joint_step=0.05, max_base_step=(0.01, 0.02))
    limit = np.r_[np.full(3, 0.01), np.full(3, 0.02), np.full(robot.nv - 6, 0.05)]
    q = q0
    for _ in range(3):
        res = scheme.step(q)
        assert np.all(np.abs(res.dq) <= limit + TOL)
        assert np.max(np.abs(res.dq) / limit) > 0.99
        q = robot.integrate(q, res.dq)
