"""self_collision inside the fused native step, against the Python pipeline.

A whole-body stack with ``self_collision`` (feet + ``com_support`` + ``self_collision`` |
hand ``frame`` | ``gaze`` | ``posture``, as the README builds it) takes the fused path:
its rows are the pairs within activation at each step's ``q``, so the step's layout
follows them. The same scheme with a :class:`hqp.StepTimer` runs the pipeline; both step
from the same ``q`` and give the same step (δq, status, reports, problem, warm start).
Talos and Romeo (free-flyers, every SRDF pair, convex hulls), the hand driven across the
body (on Talos, pairs enter and leave the activation band), at two step limits.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import test_collision
from test_fused_step import TOL, WHOLE_BODY_TOL, _same_step

import hqp
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD
from hqp_benchmarks.common.robots import WHOLE_BODY

talos = test_collision.talos  # the standing robots with hulls and their SRDFs
romeo = test_collision.romeo

MIN_DISTANCE = 0.01
ACTIVATION = 0.05
REACH = {"talos": (0.05, 0.25, -0.35), "romeo": (0.05, 0.15, -0.2)}
"""Where the hand goes from its start [m]: across the body and down, by the hip."""


def _whole_body(name, robot, q, srdf):
    """(stack, (hand, gaze, self_collision)) as the README writes a whole-body stack (the
    feet, soles, margin, hand and head of the whole-body benchmark's robots)."""
    spec = WHOLE_BODY[name]
    start = robot.frame_pose(q, spec.hand)
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f), label=f)
            for f in spec.feet]
    support = hqp.make_task("com_support", list(spec.feet), spec.sole, margin=spec.margin, q=q)
    collision = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    reach = hqp.make_task("frame", spec.hand, target=start, label="hand")
    gaze = hqp.make_task("gaze", spec.head, target=start.translation + [0.5, 0, 0])
    posture = hqp.make_task("posture", target=q.copy(), gain=0.1)
    return [[*feet, support, collision], [reach], [gaze], [posture]], (reach, gaze, collision)


def _closed_loop(name, robot, q0, srdf, steps, strict=True, **options):
    """The fused scheme drives the loop; the pipeline twin steps from the same q each step.

    Every step: the same layout and rows as the pipeline's (the pairs' rows to the bit),
    the same status and held tasks, and δq the cascade's on the step's own problem (a
    third scheme solving ``result.problem`` from the fused scheme's warm start). With
    ``strict``, every number of the step as the pipeline's (:func:`_same_step`). Returns
    the fused results, the self_collision row count at each step, and the largest δq
    difference from the pipeline at each step.
    """
    twin = robot.copy()
    start = robot.frame_pose(q0, WHOLE_BODY[name].hand)
    stack_f, tasks_f = _whole_body(name, robot, q0, srdf)
    stack_p, tasks_p = _whole_body(name, twin, q0, srdf)
    fused = hqp.make_scheme("hqp", robot, stack_f, **options)
    pipeline = hqp.make_scheme("hqp", twin, stack_p, **options)
    pipeline.timer = hqp.StepTimer()
    solver = hqp.make_scheme("hqp", twin, stack_p, **options)
    goal = np.array(REACH[name])
    q, results, counts, differences = q0.copy(), [], [], []
    for k in range(steps):
        # to the goal and back (pairs enter the band, then leave it), with a small wobble
        a = min(k, steps - k) / (steps / 2)
        point = start.translation + a * goal + 0.02 * np.array([0, np.sin(k / 5), 0])
        for reach, gaze, _ in (tasks_f, tasks_p):
            reach.set_target(pin.SE3(start.rotation, point))
            gaze.set_target(point)
        warm = fused.warm
        r_f = fused.step(q)
        r_p = pipeline.step(q)
        where = f"{name} step {k}"
        if strict:
            assert r_f.executor in (EXECUTOR, EXECUTOR_HELD), (where, r_f.executor)
        rows = next(t for t in r_f.problem.tasks if t.label == tasks_f[2].label)
        assert r_f.problem.tasks == r_p.problem.tasks, where  # the same layout at q
        for part in ("J", "errors", "dx"):  # the pairs' rows to the bit, the others' to TOL
            np.testing.assert_array_equal(getattr(r_f.problem, part)[rows.start:rows.stop],
                                          getattr(r_p.problem, part)[rows.start:rows.stop],
                                          err_msg=where)
            np.testing.assert_allclose(getattr(r_f.problem, part), getattr(r_p.problem, part),
                                       rtol=0, atol=TOL, err_msg=where)
        assert r_f.status == r_p.status, where
        assert r_f.extras.get("linearity_scale") == r_p.extras.get("linearity_scale"), where
        hold_f, hold_p = r_f.extras.get("hold"), r_p.extras.get("hold")
        assert (hold_f and hold_f.tasks) == (hold_p and hold_p.tasks), where
        if r_f.executor in (EXECUTOR, EXECUTOR_HELD) and "linearity_scale" not in r_f.extras:
            again = solver.solve(r_f.problem, warm)
            np.testing.assert_allclose(again.dq, r_f.extras.get("step_dq", r_f.dq), rtol=0,
                                       atol=TOL, err_msg=where)
        if strict:
            _same_step(r_f, r_p, where, dq_tol=WHOLE_BODY_TOL)
        differences.append(float(np.abs(r_f.dq - r_p.dq).max()))
        counts.append(rows.stop - rows.start)
        np.testing.assert_array_equal(r_f.q_next, robot.integrate(q, r_f.dq), err_msg=where)
        results.append(r_f)
        q = r_f.q_next
    assert pipeline.timer.steps == steps  # the twin never took the fused path
    return results, counts, differences


def _changing(counts):
    """The self_collision row count changed from step to step, down and up."""
    assert len(set(counts)) >= 3, counts
    assert any(b < a for a, b in zip(counts, counts[1:], strict=False)), counts  # pairs left
    assert any(b > a for a, b in zip(counts, counts[1:], strict=False)), counts  # and came


@pytest.mark.parametrize("max_joint_step", [0.05, None])
def test_talos_whole_body_with_self_collision_equals_the_pipeline(max_joint_step, talos):
    """Every step fused (held natively where the feet, support or clearance are held) and
    equal to the pipeline's in every number; the self_collision rows change in count
    between steps (pairs entering and leaving the band)."""
    robot, q0, srdf = talos
    options = {} if max_joint_step is None else {"max_joint_step": max_joint_step}
    results, counts, _ = _closed_loop("talos", robot, q0, srdf, 60, **options)
    _changing(counts)
    assert sum(r.executor == EXECUTOR_HELD for r in results) >= 10
    for r in results:
        assert "not held" not in r.status, r.status


@pytest.mark.parametrize("max_joint_step", [0.05, None])
def test_romeo_whole_body_with_self_collision_has_the_pipelines_rows(max_joint_step, romeo):
    """Romeo: the same layout, rows, statuses and held tasks as the pipeline at every step,
    and each fused δq the cascade's on that problem. δq itself is not compared with the
    pipeline's: its levels are near-degenerate with the clearance rows at level 1 (34 rows
    on 37 dof), and the rows' last bit (2e-16 in the hand and gaze rows, fused vs Python)
    moves the cascade's and the holding's answer by up to 4e-2 rad on some steps, the same
    on either path's problem whatever the warm start (docs/decisions.md)."""
    robot, q0, srdf = romeo
    options = {} if max_joint_step is None else {"max_joint_step": max_joint_step}
    results, counts, differences = _closed_loop("romeo", robot, q0, srdf, 60, strict=False,
                                                **options)
    assert min(counts) > 0  # its pairs within 5 cm (hips, knees, shoulders: 18 throughout)
    fused = [r for r in results if r.executor in (EXECUTOR, EXECUTOR_HELD)]
    assert len(fused) >= 0.9 * len(results)
    assert np.median(differences) < 1e-9  # most steps agree to rounding all the same


def test_a_row_count_change_keeps_the_fused_step(talos):
    """The pipeline's layout after a step it took (a self_collision count of its own) is the
    fused step's structure: the next fused step reuses the C++ step, not a rebuilt one."""
    robot, q0, srdf = talos
    stack, (reach, _, collision) = _whole_body("talos", robot, q0, srdf)
    scheme = hqp.make_scheme("hqp", robot, stack, max_joint_step=0.05)
    first = scheme.step(q0)
    assert first.executor in (EXECUTOR, EXECUTOR_HELD)
    built = scheme._fused
    scheme.timer = hqp.StepTimer()  # one pipeline step, at a q with other pairs near
    q = robot.integrate(q0, np.r_[np.zeros(6), 0.2 * np.ones(robot.nv - 6)])
    q = np.clip(q, robot.lower, robot.upper)
    q[3:7] = q0[3:7]
    scheme.step(q)
    assert scheme._layout.dims != built._layout.dims
    scheme.timer = None
    assert scheme.step(q).executor in (EXECUTOR, EXECUTOR_HELD)
    assert scheme._fused is built


def test_a_batch_of_whole_body_steps_with_self_collision_equals_serial_steps(talos):
    """hqp.step_batch on two threads steps self_collision stacks as serial steps do (each
    fused step has its own pairs' evaluator): the same statuses, δq to 1e-15 — not to the
    bit: one entry of one step differs by 5e-29 on the first schemes built in a fresh process,
    with one thread too (not found: docs/decisions.md)."""
    robot, q0, srdf = talos
    rng = np.random.default_rng(7)
    qs = []
    for _ in range(3):
        q = robot.integrate(q0, np.r_[np.zeros(6), rng.normal(scale=0.05, size=robot.nv - 6)])
        qs.append(np.clip(q, robot.lower, robot.upper))
        qs[-1][3:7] = q0[3:7]

    def schemes():
        out = []
        for q in qs:
            copy = robot.copy()
            stack, _ = _whole_body("talos", copy, q, srdf)
            out.append(hqp.make_scheme("hqp", copy, stack, max_joint_step=0.05))
        return out

    serial, batched = schemes(), schemes()
    for _ in range(3):
        expected = [s.step(q) for s, q in zip(serial, qs, strict=True)]
        got = hqp.step_batch(batched, qs, threads=2)
        for a, b in zip(got, expected, strict=True):
            assert a.executor == b.executor and a.executor in (EXECUTOR, EXECUTOR_HELD)
            np.testing.assert_array_equal(a.dq, b.dq)
            assert a.status == b.status
        qs = [r.q_next for r in expected]
