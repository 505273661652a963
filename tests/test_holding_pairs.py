"""The holding's candidates evaluate only the self-collision pairs it can read.

A held step re-evaluates level 1 at each Newton candidate; the projection reads an
inequality row only within ``HOLD_ROW_BAND`` times the held tasks' largest error of its
bound, so the fused step's holding asks coal only for the pairs within twice that band
of their minimum distance (the carried broad-phase bound is a lower bound, so a pair left
out is one whose distance is truly beyond it). Checked here: the evaluator's rows under a
narrow band are exactly a full evaluation's rows inside it, after any history; and on a
whole-body closed loop the fused holding equals the pipeline's (which evaluates every pair
within activation), its reported clearance is the exact one at ``q ⊕ δq`` over every
watched pair, and that clearance holds.
"""

from __future__ import annotations

import numpy as np
import test_collision
from test_fused_step import WHOLE_BODY_TOL, _same_step
from test_native_collision import _walk

import hqp
from hqp.executors.constants import HOLD_TOLERANCE
from hqp.executors.native.collision import NativeSelfCollision
from hqp.executors.native.step import EXECUTOR_HELD
from hqp_benchmarks.common.robots import WHOLE_BODY

talos = test_collision.talos

MIN_DISTANCE = 0.01
ACTIVATION = 0.05
EVERY_PAIR = 10.0
"""An activation distance [m] beyond every pair of the robot: all rows."""


def test_a_narrow_band_keeps_exactly_the_pairs_inside_it(talos):
    """After a full evaluation at q, a candidate near q evaluated with a band of 1 mm or
    10 µm over the minimum distance gives exactly the rows (pairs, distances, witnesses,
    Jacobians, to the bit) of a fresh full evaluation there that lie inside the band; the
    10 µm band sends fewer pairs to coal than the activation distance after the same
    history."""
    robot, q0, srdf = talos
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    task.bind(robot)
    pairs = task._pairs
    carried, at_activation = NativeSelfCollision(robot, pairs), NativeSelfCollision(robot, pairs)
    rng = np.random.default_rng(11)
    inside = fewer = 0
    for q in _walk(robot, q0, rng, 24):
        carried.evaluate(q, ACTIVATION)
        at_activation.evaluate(q, ACTIVATION)
        near = robot.integrate(q, rng.normal(scale=2e-3, size=robot.nv))
        near[3:7] /= np.linalg.norm(near[3:7])
        full = NativeSelfCollision(robot, pairs).evaluate(near, EVERY_PAIR)
        sent = at_activation.evaluate(near, ACTIVATION)[6]  # the same history, no band
        for band in (1e-5, 1e-3, 0.02):
            narrow = carried.evaluate(near, MIN_DISTANCE + band)
            if band == 1e-5:
                fewer += narrow[6] < sent
            keep = full[1] < MIN_DISTANCE + band
            assert np.array_equal(narrow[0], full[0][keep])
            for a, b in zip(narrow[1:6], full[1:6], strict=True):
                assert np.array_equal(a, b[keep])
            inside += int(keep.sum())
    assert inside > 0
    assert fewer >= 12


def _stack(robot, q0, srdf, target):
    spec = WHOLE_BODY["talos"]
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q0, f), label=f)
            for f in spec.feet]
    support = hqp.make_task("com_support", list(spec.feet), spec.sole, margin=spec.margin,
                            q=q0)
    clearance = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf,
                              label="clearance")
    hand = hqp.make_task("translation", spec.hand, target=target, gain=0.5, label="hand")
    gaze = hqp.make_task("gaze", spec.head, target=target, gain=0.5)
    posture = hqp.make_task("posture", target=q0.copy(), gain=0.1)
    return [[*feet, support, clearance], [hand], [gaze], [posture]], clearance


def test_held_steps_report_the_exact_clearance_and_equal_the_pipeline(talos):
    """Talos reaching out of reach (the whole-body benchmark's far target), 30 steps at the
    defaults: every fused held step equals the pipeline's from the same q (δq, status,
    reports); where the clearance is held, its reported error is the exact one at
    ``q ⊕ δq`` over every watched pair (1e-12), within HOLD_TOLERANCE; held steps with
    2 or more projections occur (the narrow bands)."""
    robot, q0, srdf = talos
    twin = robot.copy()
    target = robot.frame_pose(q0, WHOLE_BODY["talos"].hand).translation + [1.2, 0.0, 0.2]
    stack_f, clearance = _stack(robot, q0, srdf, target)
    stack_p, _ = _stack(twin, q0, srdf, target)
    fused = hqp.make_scheme("hqp", robot, stack_f)
    pipeline = hqp.make_scheme("hqp", twin, stack_p)
    pipeline.timer = hqp.StepTimer()
    exact = NativeSelfCollision(robot, clearance._pairs)
    q = q0.copy()
    held = projections = 0
    for k in range(30):
        a = fused.step(q)
        b = pipeline.step(q)
        _same_step(a, b, f"step {k}", kinds=False, dq_tol=WHOLE_BODY_TOL)
        if a.executor == EXECUTOR_HELD and "clearance" in a.extras["hold"].tasks:
            d = exact.evaluate(a.q_next, EVERY_PAIR)[1]
            violation = max(0.0, MIN_DISTANCE - float(d.min()))
            assert abs(a.extras["hold"].errors["clearance"] - violation) <= 1e-12, k
            assert violation <= HOLD_TOLERANCE, (k, violation)
            held += 1
            projections += a.extras["hold"].iterations >= 2
        q = a.q_next
    assert held >= 20
    assert projections >= 5
