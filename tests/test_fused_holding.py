"""The holding inside the fused step against the Python holding it replaces.

A whole-body stack of built-in tasks (both feet ``frame`` + ``com_support`` |
hand ``frame`` | gaze | posture) takes its step in one native call, the held
tasks' Newton projection included (``result.executor == "native (fused step;
held)"``). The same scheme given a :class:`hqp.StepTimer` runs the Python
pipeline and :mod:`hqp.holding`. Stepped from the same ``q`` on three
floating-base humanoids (Talos, Romeo, G1), reachable and far hand targets,
the defaults and ``max_joint_step`` 0.05: the same δq, status and hold report,
and the feet on their start poses (pinocchio on fresh data) after every step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_holding import foot_drift

import hqp
from hqp.executors.constants import HOLD_TOLERANCE
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD
from hqp.robot import example_robot_urdf

TOL = 1e-10
"""δq of a held step, fused against the pipeline (the brief's exactness)."""
FEET_TOL = 1e-6
"""Foot drift after every step [m, rad] (the holding's target, HOLD_TOLERANCE)."""
STEPS = 40

ROBOTS = {
    # urdf, srdf (half_sitting) or None (bent knees), feet, sole corners, margin, hand, head
    "talos": ("talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf",
              ("left_sole_link", "right_sole_link"),
              [[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]],
              0.03, "gripper_right_base_link", "rgbd_link"),
    "romeo": ("romeo_description/urdf/romeo_small.urdf",
              "romeo_description/srdf/romeo_small.srdf", ("l_sole", "r_sole"),
              [[0.07, 0.035, 0.0], [0.07, -0.035, 0.0], [-0.07, 0.035, 0.0],
               [-0.07, -0.035, 0.0]], 0.02, "r_wrist", "CameraLeft_frame"),
    "g1": ("g1_description/urdf/g1_29dof_rev_1_0.urdf", None,
           ("left_ankle_roll_link", "right_ankle_roll_link"),
           [[0.12, 0.03, -0.03], [0.12, -0.03, -0.03], [-0.05, 0.03, -0.03],
            [-0.05, -0.03, -0.03]], 0.01, "right_rubber_hand", "head_link"),
}
TARGETS = {"reachable": (0.1, -0.1, -0.1), "far": (0.35, -0.45, -0.45)}
"""Where the hand glides to over the first 20 steps (offset from its start) [m]."""


def _standing(name: str) -> tuple[hqp.Robot, np.ndarray]:
    urdf, srdf = ROBOTS[name][:2]
    path = example_robot_urdf(urdf)
    srdf_path = None if srdf is None else example_robot_urdf(srdf)
    if path is None or (srdf is not None and srdf_path is None):
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    robot = hqp.Robot.from_urdf(path, floating_base=True, geometry=False)
    model = robot.model
    if srdf_path is not None:
        pin.loadReferenceConfigurations(model, srdf_path, False)
        return robot, np.array(model.referenceConfigurations["half_sitting"])
    q = pin.neutral(model)
    for joint, angle in (("hip_pitch", -0.3), ("knee", 0.6), ("ankle_pitch", -0.3)):
        for side in ("left", "right"):
            q[model.joints[model.getJointId(f"{side}_{joint}_joint")].idx_q] = angle
    return robot, q


def _scheme(name: str, robot: hqp.Robot, q0: np.ndarray, **options):
    """The README's whole-body stack without self_collision; (scheme, reach, gaze)."""
    _, _, feet, sole, margin, hand, head = ROBOTS[name]
    start = robot.frame_pose(q0, hand)
    held = [hqp.make_task("frame", f, target=robot.frame_pose(q0, f), label=f) for f in feet]
    support = hqp.make_task("com_support", list(feet), np.array(sole), margin=margin, q=q0)
    reach = hqp.make_task("frame", hand, target=start, label="hand")
    gaze = hqp.make_task("gaze", head, target=start.translation + [0.5, 0.0, 0.0])
    posture = hqp.make_task("posture", target=q0.copy(), gain=0.1)
    scheme = hqp.make_scheme("hqp", robot, [[*held, support], [reach], [gaze], [posture]],
                             **options)
    return scheme, reach, gaze, start


def _aim(reach, gaze, start: pin.SE3, offset, k: int) -> None:
    a = min(k / 20.0, 1.0)
    point = start.translation + a * np.asarray(offset) + 0.05 * np.array(
        [0.0, np.sin(k / 6.0), np.cos(k / 8.0)])
    reach.set_target(pin.SE3(start.rotation, point))
    gaze.set_target(point)


def _closed_loop(name: str, offset, steps: int = STEPS, change=None, **options):
    """The fused scheme drives the loop; its pipeline twin steps from the same q.

    Returns the (fused, pipeline) results and the largest foot drift (m, rad) over the
    loop. ``change(schemes, k)`` may change both schemes before step k.
    """
    robot, q0 = _standing(name)
    twin = robot.copy()
    fused, reach_f, gaze_f, start = _scheme(name, robot, q0, **options)
    pipeline, reach_p, gaze_p, _ = _scheme(name, twin, q0, **options)
    pipeline.timer = hqp.StepTimer()
    feet = ROBOTS[name][2]
    feet_start = [robot.frame_pose(q0, f) for f in feet]
    q = q0.copy()
    out, drift = [], np.zeros(2)
    for k in range(steps):
        if change is not None:
            change((fused, pipeline), k)
        _aim(reach_f, gaze_f, start, offset, k)
        _aim(reach_p, gaze_p, start, offset, k)
        a, b = fused.step(q), pipeline.step(q)
        out.append((a, b))
        q = robot.integrate(q, a.dq)
        drift = np.maximum(drift, foot_drift(robot, q, feet, feet_start))
    assert pipeline.timer.steps == steps  # the twin never took the fused path
    return out, drift


def _same_held_step(a, b, where: str) -> None:
    """The fused step ``a`` equals the pipeline's ``b``, its hold report included."""
    np.testing.assert_allclose(a.dq, b.dq, rtol=0, atol=TOL, err_msg=where)
    assert a.status == b.status, where
    assert ("hold" in a.extras) == ("hold" in b.extras), where
    if "hold" not in b.extras:
        assert a.executor == EXECUTOR, where
        return
    assert a.executor == EXECUTOR_HELD, (where, a.executor)
    ha, hb = a.extras["hold"], b.extras["hold"]
    assert (ha.tasks, ha.iterations, ha.not_held, ha.stopped_by) == (
        hb.tasks, hb.iterations, hb.not_held, hb.stopped_by), where
    for label in hb.tasks:
        assert abs(ha.errors[label] - hb.errors[label]) <= TOL, (where, label)
    np.testing.assert_allclose(a.extras["step_dq"], b.extras["step_dq"], rtol=0, atol=TOL,
                               err_msg=where)


@pytest.mark.parametrize("max_joint_step", [None, 0.05])
@pytest.mark.parametrize("target", sorted(TARGETS))
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_native_holding_equals_the_python_holding(name, target, max_joint_step):
    """Every held step is held inside the native call, with the pipeline's δq (1e-10),
    status and hold report, and the feet stay within 1e-6 m and rad of their start."""
    options = {} if max_joint_step is None else {"max_joint_step": max_joint_step}
    results, (lin, ang) = _closed_loop(name, TARGETS[target], **options)
    for k, (a, b) in enumerate(results):
        _same_held_step(a, b, f"{name} {target} {options} step {k}")
    held = sum("hold" in a.extras for a, _ in results)
    assert held >= STEPS // 2, held  # the holding ran on most steps (hand moving)
    assert lin <= FEET_TOL and ang <= FEET_TOL, (lin, ang)


def test_hold_iterations_and_a_hold_it_cannot_make():
    """``hold_iterations`` changed between steps reaches the native holding: at 0 no
    projection runs and the first step's second-order foot drift is named in the status
    ("degraded: not held: ..."), as the Python holding names it (the feet, 3 mm off, are
    then not met, so not held, until their own level brings them back); at 6 again, every
    held task is held."""
    def change(schemes, k):
        for s in schemes:
            s.hold_iterations = 0 if k < 4 else 6

    results, _ = _closed_loop("talos", TARGETS["far"], steps=12, change=change)
    for k, (a, b) in enumerate(results):
        _same_held_step(a, b, f"step {k}")
    first = results[0][0]
    assert first.status.startswith("degraded: not held: left_sole_link"), first.status
    assert "right_sole_link" in first.status
    report = first.extras["hold"]
    assert (report.iterations, report.stopped_by) == (0, "iterations")
    assert min(report.errors[f] for f in ROBOTS["talos"][2]) > 1e-3  # the drift, unrestored
    held = [a for a, _ in results[4:] if "hold" in a.extras]
    assert held and all(not a.extras["hold"].not_held for a in held)
    assert all(max(a.extras["hold"].errors.values()) <= HOLD_TOLERANCE for a in held)
    assert any(a.extras["hold"].iterations > 0 for a in held)


def test_held_configuration_is_where_the_robot_is_left():
    """After a held fused step the robot's kinematics are those of ``q ⊕ result.dq``
    (the held configuration), as the Python holding leaves them."""
    robot, q0 = _standing("talos")
    scheme, reach, gaze, start = _scheme("talos", robot, q0)
    q = q0.copy()
    for k in range(6):
        _aim(reach, gaze, start, TARGETS["far"], k)
        result = scheme.step(q)
        q = robot.integrate(q, result.dq)
        if "hold" in result.extras:
            np.testing.assert_allclose(robot.q, q, rtol=0, atol=1e-12)
            frame = ROBOTS["talos"][2][0]
            fresh = robot.model.createData()
            pin.framesForwardKinematics(robot.model, fresh, q)
            np.testing.assert_allclose(
                robot.frame_placement(robot.frame_id(frame)).homogeneous,
                fresh.oMf[robot.model.getFrameId(frame)].homogeneous, rtol=0, atol=1e-12)
    assert "hold" in result.extras
