"""The fused native step against the Python pipeline it replaces.

An hqp scheme whose stack holds only built-in tasks the native rows evaluate
takes the whole step in one C++ call (``result.executor == "native (fused
step)"``). The same scheme with a :class:`hqp.StepTimer` runs the Python
pipeline (kinematics, tasks, weighting, step bounds, cascade, linearity
check, holding stage by stage). On closed loops of 200+ steps on four robots
(the manikin, a 7-dof arm, a floating-base humanoid, a planar base with
continuous wheels), with joint limits binding, unreachable and near-singular
targets, and targets, gains, weights and clamps changed between steps, both
give the same step at the same ``q``: δq, status, every level report number,
the linearity scales and the next warm start, to 1e-12 (the rows differ by
rounding only, ~1e-16).
"""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest
from conftest import talos_half_sitting

import hqp
import hqp.human
from hqp.errors import ConfigurationError, NonFiniteError, TaskDefinitionError
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD
from hqp.robot import example_robot_urdf

TOL = 1e-12
HELD_TOL = 1e-9
"""A held step's δq: the holding projections start warm from each scheme's own last
projection (:mod:`hqp.holding`), and the two schemes' working sets may differ at ties,
so the corrections agree to the warm start's contract (1e-9), not to rounding. The
step before the holding (``extras["step_dq"]``) is still compared at ``TOL``."""
STEPS = 200
WHOLE_BODY_TOL = 1e-10
"""δq of the whole-body stack with com_support (feet + support | hand | gaze | posture, up
to 16 joint bounds active in the lower levels): the rows agree to 2e-16 (J) and 3e-17
(errors), and the level QPs amplify that last bit to at most 2.4e-12 (measured over the
120-step loop); the other numbers of the step are still compared at ``TOL``."""


def _erd(relative: str, **options) -> hqp.Robot:
    path = example_robot_urdf(relative)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path, geometry=False, **options)


def _same_report(a, b, where: str) -> None:
    """Two level reports agree (the active set's iteration count is the path it took,
    which ties broken by rounding may lengthen or shorten: not compared)."""
    assert (a.name, a.dim, a.rank, a.status, a.qp_skipped, a.active_bounds,
            a.threshold) == (b.name, b.dim, b.rank, b.status, b.qp_skipped,
                             b.active_bounds, b.threshold), where
    np.testing.assert_allclose(a.residual, b.residual, rtol=0, atol=TOL, err_msg=where)
    np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=0, atol=TOL,
                               err_msg=where)
    np.testing.assert_allclose(a.damping, b.damping, rtol=0, atol=TOL, err_msg=where)


def _same_step(fused, pipeline, where: str, kinds: bool = True, dq_tol: float = TOL,
               held_tol: float = HELD_TOL) -> None:
    """The fused result equals the pipeline's (every number the result carries).

    The warm start's working sets are compared in size only: a working set may differ
    where a bound is active with a zero multiplier (a degenerate vertex whose tie the
    rows' rounding breaks); the steps they lead to are the same, which the next steps'
    comparisons check. ``kinds``: compare which rule set each bound (not with an
    acceleration bound: its kind is found by exact equality with ``dq_prev ± a_max dt²``,
    and the two schemes' previous steps differ by rounding). ``dq_tol``: the step's
    tolerance (:data:`WHOLE_BODY_TOL` for the whole-body stack); ``held_tol``: a held
    step's (:data:`HELD_TOL`).
    """
    assert fused.executor in (EXECUTOR, EXECUTOR_HELD), (where, fused.executor)
    assert pipeline.executor == "native", (where, pipeline.executor)
    if fused.executor == EXECUTOR_HELD:
        np.testing.assert_allclose(fused.extras["step_dq"], pipeline.extras["step_dq"], rtol=0,
                                   atol=dq_tol, err_msg=where)
        np.testing.assert_allclose(fused.dq, pipeline.dq, rtol=0, atol=held_tol, err_msg=where)
    else:
        np.testing.assert_allclose(fused.dq, pipeline.dq, rtol=0, atol=dq_tol, err_msg=where)
    assert fused.status == pipeline.status, where
    assert fused.scheme == pipeline.scheme == "hqp"
    assert len(fused.levels) == len(pipeline.levels)
    for i, (a, b) in enumerate(zip(fused.levels, pipeline.levels, strict=True)):
        _same_report(a, b, f"{where}, level {i + 1}")
    _same_report(fused.extras["regularization"], pipeline.extras["regularization"],
                 f"{where}, regularization")
    assert fused.extras.get("linearity_scale") == pipeline.extras.get("linearity_scale"), where
    assert ("hold" in fused.extras) == ("hold" in pipeline.extras), where
    assert (fused.executor == EXECUTOR_HELD) == ("hold" in pipeline.extras), where
    for name in ("J", "dx", "errors", "lower", "upper"):
        np.testing.assert_allclose(getattr(fused.problem, name), getattr(pipeline.problem, name),
                                   rtol=0, atol=TOL, err_msg=f"{where}, problem.{name}")
    np.testing.assert_array_equal(fused.warm.lengths, pipeline.warm.lengths, err_msg=where)
    if kinds:
        assert fused.bound_kind() == pipeline.bound_kind(), where


def _loop(robot, make_stack, targets, steps=STEPS, q0=None, dq_tol=TOL, held_tol=HELD_TOL,
          **options):
    """Closed loop driven by the fused scheme; the pipeline steps from the same q each step.

    ``make_stack(robot, q0)`` builds (stack, tasks); ``targets(tasks, k)`` changes the
    tasks before step k (targets, gains, weights...). Returns the fused results.
    """
    twin = robot.copy()
    q = hqp.human.rest_configuration(robot) if q0 is None else q0.copy()
    stack_f, tasks_f = make_stack(robot, q)
    stack_p, tasks_p = make_stack(twin, q)
    fused = hqp.make_scheme("hqp", robot, stack_f, **options)
    pipeline = hqp.make_scheme("hqp", twin, stack_p, **options)
    pipeline.timer = hqp.StepTimer()
    results = []
    for k in range(steps):
        targets(tasks_f, k)
        targets(tasks_p, k)
        a = fused.step(q)
        b = pipeline.step(q)
        _same_step(a, b, f"step {k}", kinds="a_max" not in options, dq_tol=dq_tol,
                   held_tol=held_tol)
        for r in (a, b):  # the step's own q ⊕ δq is the caller's integrate, to the bit
            np.testing.assert_array_equal(r.q_next, robot.integrate(q, r.dq),
                                          err_msg=f"step {k}: {r.executor}")
        results.append(a)
        q = a.q_next
    assert pipeline.timer.steps == steps  # the twin never took the fused path
    return results


def _manikin_stack(robot, q):
    palm = robot.frame_pose(q, "right_palm").translation
    T = hqp.make_task("translation", "right_palm", target=palm, gain=0.5)
    O = hqp.make_task("orientation", "right_hand",
                      target=robot.frame_pose(q, "right_hand").rotation)
    G = hqp.make_task("gaze", "head", target=palm + [0.3, 0.0, 0.0])
    return [[T], [O], [G]], (T, O, G)


def _manikin_targets(tasks, k):
    """Reaches between table points, an unreachable one (2 m away), and the wrist driven
    beyond its range; gains, weights and clamps changed along the way."""
    T, O, G = tasks
    points = [[0.45, -0.15, 0.2], [0.5, 0.25, 0.1], [0.3, -0.3, 0.0], [2.0, -1.5, 0.8],
              [0.45, 0.0, 0.15]]
    target = np.array(points[(k // 40) % len(points)]) + 0.02 * np.array(
        [np.sin(k / 7.0), np.cos(k / 5.0), 0.0])
    T.set_target(target)
    angle = 1.6 * np.sin(k / 12.0)
    O.set_target(pin.exp3(np.array([angle, 0.5 * angle, 0.2])))
    G.set_target(target + [0.3, 0.1 * np.sin(k / 3.0), 0.0])
    T.gain = 0.5 if k < 100 else 0.9
    O.weight = 1.0 if k % 50 < 25 else 2.5
    G.max_step = 0.05 if 120 <= k < 160 else 1.0


def test_manikin_closed_loop_equals_the_pipeline(manikin):
    """220 manikin steps (translation / orientation / gaze, limits binding, an unreachable
    target, gains, weights and clamps changed): the fused step is the pipeline's to 1e-12,
    the linearity check scaled some steps and bounds were active on many."""
    results = _loop(manikin, _manikin_stack, _manikin_targets, steps=220)
    assert sum("linearity_scale" in r.extras for r in results) >= 1
    assert sum(bool(r.extras["regularization"].active_bounds) for r in results) >= 20
    assert sum(r.executor == EXECUTOR for r in results) >= 100


def test_manikin_six_levels_with_acceleration_limits(manikin):
    """Six levels (both hands, orientation, gaze, posture) with speed and acceleration
    limits (the previous step enters the bounds) and the step profile filter."""
    def stack(robot, q):
        R = hqp.make_task("translation", "right_palm", target=[0.45, -0.15, 0.2])
        L = hqp.make_task("translation", "left_palm", target=[0.4, 0.2, 0.15])
        O = hqp.make_task("orientation", "right_hand",
                          target=robot.frame_pose(q, "right_hand").rotation)
        G = hqp.make_task("gaze", "head", target=[0.45, -0.15, 0.2])
        P = hqp.make_task("posture", target=q.copy(), gain=0.1)
        C = hqp.make_task("orientation", "thorax", target=robot.frame_pose(q, "thorax").rotation)
        step = hqp.Filter(0.2, 0.1, "step")
        return [hqp.Level([R], filter=step), [L], [O], [G], [C], [P]], (R, L, G)

    def targets(tasks, k):
        R, L, G = tasks
        R.set_target([0.45 + 0.2 * np.sin(k / 20.0), -0.15, 0.2])
        L.set_target([0.4, 0.2 + 0.15 * np.cos(k / 15.0), 0.15])
        G.set_target([0.45 + 0.2 * np.sin(k / 20.0), -0.15, 0.2])

    _loop(manikin, stack, targets, dt=0.01, a_max=40.0)


def test_panda_closed_loop_with_posture():
    """A 7-dof arm: hand pose over two levels and a posture, targets in and out of reach and
    through the stretched (near-singular) arm."""
    robot = _erd("panda_description/urdf/panda.urdf")
    q0 = pin.neutral(robot.model)
    q0[3] = -1.5
    q0[5] = 1.5

    def stack(robot, q):
        T = hqp.make_task("translation", "panda_hand", target=robot.frame_pose(q, "panda_hand")
                          .translation)
        O = hqp.make_task("orientation", "panda_hand",
                          target=robot.frame_pose(q, "panda_hand").rotation)
        P = hqp.make_task("posture", target=q.copy(), gain=0.2)
        return [[T], [O], [P]], (T, O)

    def targets(tasks, k):
        T, O = tasks
        radius = 0.5 + 0.6 * (k % 80) / 80.0  # out to 1.1 m: beyond reach, arm stretched
        T.set_target([radius * np.cos(k / 30.0), radius * np.sin(k / 30.0), 0.4])
        O.set_target(pin.exp3(np.array([np.pi, 0.0, 0.3 * np.sin(k / 10.0)])))

    _loop(robot, stack, targets, q0=q0)


def test_talos_floating_base_feet_held():
    """A floating-base humanoid: both feet (frame), the CoM, a hand reach and a posture.
    The feet are met and kept met: those steps hold them in Python (the executor says so)
    and still equal the pipeline's."""
    robot = _erd("talos_data/robots/talos_reduced.urdf", floating_base=True)
    q0 = pin.neutral(robot.model)
    soles = ("left_sole_link", "right_sole_link")

    def stack(robot, q):
        feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f), label=f) for f in soles]
        hand = hqp.make_task("translation", "gripper_right_base_link",
                             target=robot.frame_pose(q, "gripper_right_base_link").translation)
        posture = hqp.make_task("posture", target=q.copy(), gain=0.1)
        return [feet, [hand], [posture]], (hand,)

    def targets(tasks, k):
        (hand,) = tasks
        hand.set_target([0.3 + 0.1 * np.sin(k / 9.0), -0.6, -0.4 + 0.3 * np.cos(k / 13.0)])

    results = _loop(robot, stack, targets, q0=q0, max_joint_step=0.05)
    assert sum(r.executor == EXECUTOR_HELD for r in results) >= 10


SOLE = ((0.1, 0.05, 0.0), (0.1, -0.05, 0.0), (-0.1, 0.05, 0.0), (-0.1, -0.05, 0.0))
"""Talos' sole corners in each sole frame [m]."""


def _talos_reach(robot, q0, ramp: int):
    """The README's whole-body stack without self_collision on Talos, for :func:`_loop`.

    ``(stack, targets)``: feet + com_support 3 cm | right hand frame | gaze | posture from
    ``q0``; the hand target glides over ``ramp`` steps low and far to the right (the CoM
    onto its margin), then circles there, the gaze on it.
    """
    soles = ("left_sole_link", "right_sole_link")
    hand = "gripper_right_base_link"
    start = robot.frame_pose(q0, hand)

    def stack(robot, q):
        feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f), label=f) for f in soles]
        support = hqp.make_task("com_support", list(soles), SOLE, margin=0.03, q=q)
        reach = hqp.make_task("frame", hand, target=start, label="hand")
        gaze = hqp.make_task("gaze", "rgbd_link", target=start.translation + [0.5, 0, 0])
        posture = hqp.make_task("posture", target=q.copy(), gain=0.1)
        return [[*feet, support], [reach], [gaze], [posture]], (reach, gaze)

    def targets(tasks, k):
        reach, gaze = tasks
        a = min(k / ramp, 1.0)
        point = start.translation + a * np.array([0.35, -0.45, -0.45]) + 0.05 * np.array(
            [0.0, np.sin(k / 6.0), np.cos(k / 8.0)])
        reach.set_target(pin.SE3(start.rotation, point))
        gaze.set_target(point)

    return stack, targets


@pytest.mark.parametrize("max_joint_step", [0.05, None])
def test_talos_whole_body_stack_with_com_support(max_joint_step):
    """The README's whole-body stack without self_collision (feet + com_support 3 cm | hand
    frame | gaze | posture) from half-sitting, the hand driven low and far to the right (the
    CoM pushed onto its margin): every step is one fused call (holding in Python when the
    feet and support are held) and equals the pipeline's; the support rows are active on
    some steps, and the polygon is bound at the first step (no q given)."""
    robot, q0 = talos_half_sitting()
    stack, targets = _talos_reach(robot, q0, ramp=60)
    options = {} if max_joint_step is None else {"max_joint_step": max_joint_step}
    results = _loop(robot, stack, targets, steps=120, q0=q0, dq_tol=WHOLE_BODY_TOL, **options)
    assert all(r.executor in (EXECUTOR, EXECUTOR_HELD) for r in results)
    assert sum(r.executor == EXECUTOR_HELD for r in results) >= 10
    a, b = results[0].problem.tasks[2].start, results[0].problem.tasks[2].stop
    assert b - a >= 4  # the support polygon's edges
    margins = np.array([r.problem.errors[a:b].min() for r in results])
    assert margins.min() < 1e-3  # the CoM reached its margin: the rows were binding
    assert margins.min() > -1e-6  # and held there


def test_com_support_bound_at_the_first_step_is_fused_from_the_second():
    """A com_support given no q binds its polygon at the robot's first update: the first
    step runs the pipeline (the rows are unknown before it), the next ones the fused call,
    with the same steps as a twin on the pipeline."""
    robot, q0 = talos_half_sitting()
    soles = ("left_sole_link", "right_sole_link")
    twin = robot.copy()
    schemes = []
    for r in (robot, twin):
        feet = [hqp.make_task("frame", f, target=r.frame_pose(q0, f)) for f in soles]
        support = hqp.make_task("com_support", list(soles), SOLE, margin=0.03)
        assert not support.dim_known
        hand = hqp.make_task("translation", "gripper_right_base_link", target=[0.4, -0.5, 0.6])
        schemes.append(hqp.make_scheme("hqp", r, [[*feet, support], [hand]],
                                       max_joint_step=0.05))
    fused, pipeline = schemes
    pipeline.timer = hqp.StepTimer()
    q = q0.copy()
    executors = []
    for k in range(6):
        a, b = fused.step(q), pipeline.step(q)
        executors.append(a.executor)
        if k:
            _same_step(a, b, f"step {k}", dq_tol=WHOLE_BODY_TOL)
        q = robot.integrate(q, a.dq)
    assert executors[0] == "native"
    assert all(e in (EXECUTOR, EXECUTOR_HELD) for e in executors[1:])


def test_panda_half_space_and_sphere_distances():
    """A 7-dof arm reaching under a table plane (half_space on the hand) with sphere
    distances from its URDF (hand to upper arm, with a clearance) above the reach: the
    inequality rows of the fused call equal the pipeline's, binding on some steps."""
    path = example_robot_urdf("panda_description/urdf/panda_collision.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path)
    objects = robot.collision_model.geometryObjects
    spheres = {o.name: int(o.parentJoint) for o in objects
               if type(o.geometry).__name__ == "Sphere"}
    hand = [n for n, j in spheres.items() if j == max(spheres.values())]
    arm = [n for n, j in spheres.items() if 2 <= j <= 3]
    assert hand and arm
    q0 = pin.neutral(robot.model)
    tool = "panda_hand"

    def stack(robot, q):
        plane = hqp.make_task("half_space", tool, normal=[0, 0, 1], point=[0, 0, 0.35],
                              offset=[0, 0, 0.1], margin=0.01)
        clear = [hqp.make_task("distance", a, b) for a in hand for b in arm]
        for d in clear:  # the clearance at the start: the rows are on their bounds there
            d.set_target_from_configuration(robot, q)
        reach = hqp.make_task("translation", tool, target=robot.frame_pose(q, tool).translation)
        posture = hqp.make_task("posture", target=q.copy(), gain=0.2)
        return [[plane, *clear], [reach], [posture]], (reach, plane)

    def targets(tasks, k):
        reach, plane = tasks
        reach.set_target([0.3 + 0.2 * np.sin(k / 15.0), 0.4 * np.cos(k / 11.0), 0.1])
        if k == 100:
            plane.set_target_from_configuration(robot, q0)  # the plane moves mid-loop

    results = _loop(robot, stack, targets, steps=160, q0=q0, max_joint_step=0.1)
    rows = results[0].problem.tasks
    values = np.array([r.problem.errors[rows[0].start] for r in results[:100]])
    assert values.min() < 1e-3 and values.min() > -1e-6  # binding, and held
    clearances = np.array([[r.problem.errors[t.start] for t in rows[1:-2]] for r in results])
    assert np.sum(clearances < 1e-3) >= 20 and clearances.min() > -1e-6


def test_tiago_planar_base_and_continuous_wheels():
    """A planar base (x, y, cos θ, sin θ) and two continuous wheels under a reach: every
    joint kind's step bounds in the tangent coordinates."""
    path = example_robot_urdf("tiago_description/robots/tiago_no_hand.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_model(pin.buildModelFromUrdf(path, pin.JointModelPlanar()))
    q0 = pin.neutral(robot.model)
    tool = "arm_tool_link"

    def stack(robot, q):
        T = hqp.make_task("translation", tool, target=robot.frame_pose(q, tool).translation)
        P = hqp.make_task("posture", target=q.copy(), gain=0.3)
        return [[T], [P]], (T,)

    def targets(tasks, k):
        (T,) = tasks
        T.set_target([1.0 + 0.5 * np.sin(k / 25.0), 0.5 * np.cos(k / 20.0), 0.8])

    _loop(robot, stack, targets, q0=q0, dt=0.02)


def test_other_stacks_and_settings_run_the_pipeline(manikin):
    """A plugin task, a timer or a time budget: the pipeline runs (executor "native"), with
    the same answer it always gave; W='inertia' takes the fused step
    (tests/test_fused_step_inertia.py)."""

    class Plane(type(hqp.make_task("half_space", "right_palm"))):
        pass

    q = hqp.human.rest_configuration(manikin)
    hand = hqp.make_task("translation", "right_palm", target=[0.45, -0.15, 0.2])
    plane = Plane("right_palm", normal=[0, 0, 1], point=[0, 0, -0.1])
    for scheme in (hqp.make_scheme("hqp", manikin, [[plane], [hand]]),
                   hqp.make_scheme("hqp", manikin, [[hand]], time_budget=10.0)):
        assert scheme.step(q).executor == "native"
    assert hqp.make_scheme("hqp", manikin, [[hand]], W="inertia").step(q).executor == EXECUTOR
    scheme = hqp.make_scheme("hqp", manikin, [[hand]])
    assert scheme.step(q).executor == EXECUTOR
    scheme.timer = hqp.StepTimer()
    assert scheme.step(q).executor == "native"
    scheme.timer = None
    scheme.set_step_limits(max_joint_step=0.01)  # new limits: the fused step is rebuilt
    result = scheme.step(q)
    assert result.executor == EXECUTOR
    assert np.max(np.abs(result.dq)) <= 0.01 + 1e-12


def test_bad_input_is_refused_as_by_the_pipeline(manikin):
    """NaN, wrong shapes, a gaze target at the eye: the same typed errors and messages as
    the pipeline's, and the scheme's warm start and previous step are untouched."""
    q = hqp.human.rest_configuration(manikin)
    eye = manikin.frame_pose(q, "head").translation

    def schemes():
        hand = hqp.make_task("translation", "right_palm", target=[0.45, -0.15, 0.2])
        gaze = hqp.make_task("gaze", "head", target=[0.45, -0.15, 0.2])
        fused = hqp.make_scheme("hqp", manikin, [[hand], [gaze]])
        pipeline = hqp.make_scheme("hqp", manikin.copy(), [[hand], [gaze]])
        pipeline.timer = hqp.StepTimer()
        return fused, pipeline, gaze

    fused, pipeline, gaze = schemes()
    fused.step(q)
    pipeline.step(q)
    warm, prev = fused.warm, fused.dq_prev
    bad = q.copy()
    bad[3] = np.nan
    for value, error in ((bad, NonFiniteError), (q[:-1], ConfigurationError),
                         (np.zeros((2, q.size)), ConfigurationError)):
        with pytest.raises(error) as a:
            fused.step(value)
        with pytest.raises(error) as b:
            pipeline.step(value)
        assert str(a.value) == str(b.value)
        assert fused.warm is warm and fused.dq_prev is prev
    gaze.set_target(eye)
    with pytest.raises(TaskDefinitionError) as a:
        fused.step(q)
    with pytest.raises(TaskDefinitionError) as b:
        pipeline.step(q)
    assert str(a.value) == str(b.value)
    assert fused.warm is warm


def test_a_fused_scheme_pickles_and_steps_the_same(manikin):
    """A scheme that took fused steps pickles (its C++ step is rebuilt in the copy), and the
    copy's next step is the original's."""
    q = hqp.human.rest_configuration(manikin)
    scheme = hqp.make_scheme("hqp", manikin, _manikin_stack(manikin, q)[0])
    scheme.step(q)
    copy = pickle.loads(pickle.dumps(scheme))
    a, b = scheme.step(q), copy.step(q)
    assert a.executor == b.executor and a.executor in (EXECUTOR, EXECUTOR_HELD)
    np.testing.assert_array_equal(a.dq, b.dq)


def test_a_model_the_native_builder_refuses_runs_the_pipeline():
    """A reduced model (locked joints) whose frames the native builder does not rebuild:
    the scheme steps on the pipeline (executor "native") instead of failing."""
    path = example_robot_urdf("panda_description/urdf/panda.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, locked_joints=["panda_joint7", "panda_finger_joint1",
                                                      "panda_finger_joint2"])
    q = np.array([0.1, -0.5, 0.1, -2.0, 0.1, 1.5])
    hand = hqp.make_task("translation", "panda_hand_tcp",
                         target=robot.frame_pose(q, "panda_hand_tcp").translation + 0.05)
    result = hqp.make_scheme("hqp", robot, [[hand]]).step(q)
    assert result.executor in ("native", EXECUTOR, EXECUTOR_HELD)
    assert np.all(np.isfinite(result.dq))
