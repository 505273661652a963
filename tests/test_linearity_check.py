"""The predicted-vs-achieved check stops where halving the levels below cannot help.

Talos standing on both feet (feet + ``com_support`` | hand ``translation`` | gaze |
posture, the whole-body benchmark's stack without ``self_collision``) reaching for a
target 1.2 m ahead: at the edge of the workspace the hand's own step moves it away from
the target, and no scaling of the gaze and posture levels changes that. The check then
tries the levels below at rest once and gives up there (status and scales say so)
instead of halving them four times; the fused native step and the Python pipeline do
the same. Where the levels below are the cause (a near-singular orientation level under
a met hand), the halving goes on: ``tests/test_near_singular_levels.py``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from conftest import talos_half_sitting
from test_fused_step import WHOLE_BODY_TOL, _same_step

import hqp
from hqp.executors.native.kinematics import NativeModel

SOLES = ("left_sole_link", "right_sole_link")
SOLE = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]])
"""Talos' sole corners in each sole frame [m]."""
HAND, HEAD = "gripper_right_base_link", "rgbd_link"
FAR = np.array([1.2, 0.0, 0.2])
"""The out-of-reach hand target, from the hand's start [m] (the benchmark's second)."""
NEAR = np.array([0.0525, -0.0467, 0.0195])
"""A hand target 7 cm from the hand's start [m] (the whole-body benchmark's second near one)."""


def _stack(robot, q0, target, pose: bool = False):
    """The stack toward ``target`` (3,) [m]; ``pose``: the hand a ``frame`` task keeping its
    start orientation (the benchmark's near reaches), else a ``translation``."""
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q0, f), label=f) for f in SOLES]
    support = hqp.make_task("com_support", list(SOLES), SOLE, margin=0.02, q=q0)
    if pose:
        goal = pin.SE3(robot.frame_pose(q0, HAND))
        goal.translation = target
        hand = hqp.make_task("frame", HAND, target=goal, gain=0.5, label="hand")
    else:
        hand = hqp.make_task("translation", HAND, target=target, gain=0.5, label="hand")
    gaze = hqp.make_task("gaze", HEAD, target=target, gain=0.5)
    posture = hqp.make_task("posture", target=q0, gain=0.1)
    return [[*feet, support], [hand], [gaze], [posture]]


def _twins(robot, stack):
    """(fused, pipeline, pipeline's stack): one stack, ``stack(robot)``, on ``robot`` (the
    fused native step) and on a copy of it run by the Python pipeline (a timed scheme)."""
    fused = hqp.make_scheme("hqp", robot, stack(robot))
    pipeline_robot = robot.copy()
    levels = stack(pipeline_robot)
    pipeline = hqp.make_scheme("hqp", pipeline_robot, levels)
    pipeline.timer = hqp.StepTimer()  # a timed scheme runs the Python pipeline
    return fused, pipeline, levels


def _counting_solves(scheme):
    """Count the pipeline's main solve and the check's re-solves (``_solve_step``,
    ``_solve_again``; not the holding's projections, which go through
    ``solve_projection``); returns the call counter."""
    calls = [0]

    def counting(method):
        def counted(*args, **kwargs):
            calls[0] += 1
            return method(*args, **kwargs)
        return counted

    scheme._solve_step = counting(scheme._solve_step)
    scheme._solve_again = counting(scheme._solve_again)
    return calls


def test_an_out_of_reach_hand_gives_up_after_the_levels_below_at_rest():
    """40 steps toward the far target: the fused step equals the pipeline at every q; on the
    steps whose check gave up with the levels below at rest (scales 1 down to the failing
    level, 0 below) the pipeline solved three times (step, one halving, the levels below at
    rest); where the hand's level gave up, the hand did end farther from its target than it
    started (what the status says)."""
    robot, q0 = talos_half_sitting()
    target = robot.frame_pose(q0, HAND).translation + FAR
    fused, pipeline, _ = _twins(robot, lambda r: _stack(r, q0, target))
    calls = _counting_solves(pipeline)
    q = q0.copy()
    at_rest = []
    for k in range(40):
        a = fused.step(q)
        before = calls[0]
        b = pipeline.step(q)
        _same_step(a, b, f"step {k}", kinds=False, dq_tol=WHOLE_BODY_TOL)
        scales = a.extras.get("linearity_scale")
        if scales is not None and scales[-1] == 0.0 and "gave up" not in a.status:
            assert calls[0] - before == 4, (k, calls[0] - before)  # an agreeing rest, taken
        elif scales is not None and scales[-1] == 0.0:
            at_rest.append(k)
            assert a.status.startswith("degraded: linearity check gave up at level "), a.status
            level = int(a.status.split("gave up at level ")[1].split()[0])  # 1-based
            assert scales == (1.0,) * level + (0.0,) * (4 - level), (k, scales)
            shown = ", ".join(f"{t:g}" for t in scales)
            assert f"level scales {shown}" in a.status
            assert calls[0] - before == 3, (k, calls[0] - before)
            if level == 2:
                step = a.extras["step_dq"] if "step_dq" in a.extras else a.dq
                moved = robot.frame_pose(robot.integrate(q, step), HAND).translation
                start = robot.frame_pose(q, HAND).translation
                assert np.linalg.norm(moved - target) > np.linalg.norm(start - target), k
        q = a.q_next
    assert len(at_rest) >= 3, at_rest


def test_an_agreeing_rest_is_taken_after_one_more_halving():
    """40 steps toward a target 7 cm away: where one halving of the levels below fell short
    and every task agreed with them at rest, the check halves once more and, that failing
    too, takes the step at rest: scales 1 down to the hand's level and 0 below, no
    "gave up" in the status, four solves (the step, one halving, the rest, one more
    halving), and the hand no farther from its target after the step than before (the
    check's test at ρ = 1). The fused native step takes the same steps as the pipeline."""
    robot, q0 = talos_half_sitting()
    target = robot.frame_pose(q0, HAND).translation + NEAR
    fused, pipeline, stack = _twins(robot, lambda r: _stack(r, q0, target, pose=True))
    hand = stack[1][0]
    calls = _counting_solves(pipeline)
    q = q0.copy()
    taken = []
    for k in range(40):
        a = fused.step(q)
        before = calls[0]
        b = pipeline.step(q)
        _same_step(a, b, f"step {k}", kinds=False, dq_tol=WHOLE_BODY_TOL)
        scales = b.extras.get("linearity_scale")
        if scales is not None and scales[-1] == 0.0:
            assert "linearity check" not in b.status, (k, b.status)
            assert scales == (1.0, 1.0, 0.0, 0.0), (k, scales)
            assert calls[0] - before == 4, (k, calls[0] - before)
            rows = b.problem.tasks[3]  # the hand's
            step = b.extras["step_dq"] if "step_dq" in b.extras else b.dq
            e0 = np.linalg.norm(b.problem.errors[rows.start:rows.stop])
            pipeline.robot.update(pipeline.robot.integrate(q, step))
            assert np.linalg.norm(hand.compute(pipeline.robot).error) <= e0, k
            taken.append(k)
        q = a.q_next
    assert len(taken) >= 5, taken


def test_the_levels_below_are_tried_at_rest_only_to_save_halvings():
    """``linearity_tries`` counts halvings: with 0 the check gives up at once (nothing
    scaled); with 1 it has no halving left to save after the first, so it never tries the
    levels below at rest; with 2 it does, and gives up there on some steps."""
    robot, q0 = talos_half_sitting()
    target = robot.frame_pose(q0, HAND).translation + FAR
    seen = {}
    for tries in (0, 1, 2):
        scheme = hqp.make_scheme("hqp", robot, _stack(robot, q0, target), linearity_tries=tries)
        q, out = q0.copy(), []
        for _ in range(20):
            result = scheme.step(q)
            out.append(result)
            q = result.q_next
        seen[tries] = [r.extras.get("linearity_scale") for r in out], [r.status for r in out]
    assert all(s is None for s in seen[0][0])
    assert any("linearity check gave up" in s for s in seen[0][1])
    assert any(s is not None for s in seen[1][0])
    assert not any(s is not None and 0.0 in s for s in seen[1][0])
    assert any(s is not None and 0.0 in s for s in seen[2][0])


def test_schemes_on_one_robot_share_its_native_model_and_step_the_same():
    """The fused step's model build is the robot's (NativeModel.of): a second scheme's first
    step reuses it and equals the first scheme's first step bit for bit; a copy of the robot
    (pickled state) builds its own and steps the same; another model on the robot rebuilds."""
    robot, q0 = talos_half_sitting()
    target = robot.frame_pose(q0, HAND).translation + FAR
    first = hqp.make_scheme("hqp", robot, _stack(robot, q0, target)).step(q0)
    model = NativeModel.of(robot)
    assert NativeModel.of(robot) is model
    second = hqp.make_scheme("hqp", robot, _stack(robot, q0, target)).step(q0)
    assert NativeModel.of(robot) is model
    np.testing.assert_array_equal(first.dq, second.dq)
    assert first.status == second.status
    copy = robot.copy()
    assert "_native_model" not in copy.__dict__
    third = hqp.make_scheme("hqp", copy, _stack(copy, q0, target)).step(q0)
    np.testing.assert_array_equal(first.dq, third.dq)
    assert NativeModel.of(copy) is not model
    robot.model = pin.Model(robot.model)
    assert NativeModel.of(robot) is not model


def test_a_scaled_level_keeps_its_inequality_rows_bounds():
    """The check scales a level's δX on its equality rows only: an inequality task's δX is
    its bound (here the left hand kept behind a plane 2 cm ahead of it, beside the gaze), so
    the fused step, like the pipeline, keeps it whatever the level's scale. The two equal
    each other (δX included) on 40 steps toward the far target, some of them with the
    plane's level scaled."""
    robot, q0 = talos_half_sitting()
    target = robot.frame_pose(q0, HAND).translation + FAR
    left = "gripper_left_base_link"

    def stack(r):
        levels = _stack(r, q0, target)
        x0 = r.frame_pose(q0, left).translation[0]
        levels[2].append(hqp.make_task("half_space", left, normal=(-1.0, 0.0, 0.0),
                                       point=(x0 + 0.02, 0.0, 0.0), label="plane"))
        return levels

    fused, pipeline, _ = _twins(robot, stack)
    q, scaled = q0.copy(), 0
    for k in range(40):
        a = fused.step(q)
        b = pipeline.step(q)
        _same_step(a, b, f"step {k}", kinds=False, dq_tol=WHOLE_BODY_TOL)
        scales = a.extras.get("linearity_scale")
        scaled += scales is not None and 0.0 < scales[2] < 1.0
        q = a.q_next
    assert scaled >= 3
