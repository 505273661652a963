"""The native self-collision rows leave a pair out only where it is proven beyond activation.

Besides the bounding spheres and the bound carried from the last call, the C++ evaluator
(``src/collision.cpp``) skips a pair whose gap along its last separating direction is
beyond activation, and stops coal's GJK on a pair once GJK's separating plane proves it
beyond; the pairs' distances are computed on one GJK solver reset before each pair. Each
of these decides only how much GJK runs: along a walk (small steps and jumps) the rows of
a long-lived evaluator are bitwise those of a fresh one at the same configuration, and its
pairs are exactly those an independent evaluation (coal on fresh objects at pinocchio's
placements) puts within activation, their rows within 1e-9 of it. Talos and Romeo
(free-flyers, every SRDF pair, convex hulls) and the Panda (a fixed-base arm, on hulls and
on its spheres and cylinders).
"""

from __future__ import annotations

import numpy as np
import pytest
import test_collision
import test_native_collision
from test_fused_step import _same_step
from test_native_collision import TOLERANCE, reference_rows

import hqp
from hqp.executors.native.collision import NativeSelfCollision
from hqp.executors.native.step import EXECUTOR_HELD
from hqp.robot import example_robot_urdf

talos = test_collision.talos
romeo = test_collision.romeo
panda_arm = test_native_collision.panda_arm

MIN_DISTANCE = 0.01
ACTIVATION = 0.05


def _walk(robot, q0, rng, steps):
    """Configurations of a walk inside the limits: mostly small steps (the carried bounds
    and axes stay informative), a jump every seventh step (they must not mislead)."""
    free_flyer = robot.model.joints[1].shortname() == "JointModelFreeFlyer"
    q = q0.copy()
    for k in range(steps):
        scale = 0.3 if k % 7 == 6 else rng.choice([1e-3, 1e-2, 0.03])
        q = np.clip(robot.integrate(q, rng.normal(scale=scale, size=robot.nv)),
                    robot.lower, robot.upper)
        if free_flyer:
            q[3:7] /= np.linalg.norm(q[3:7])
        yield q


def _start(robot, q0, pairs, rng):
    """``q0``, or for a fixed-base arm (whose pairs are far apart at ``q0``) the first of
    uniform samples within its limits with pairs within activation."""
    if robot.model.joints[1].shortname() == "JointModelFreeFlyer":
        return q0
    probe = NativeSelfCollision(robot, pairs)
    for _ in range(200):
        q = rng.uniform(robot.lower, robot.upper)
        if len(probe.evaluate(q, ACTIVATION)[0]) >= 2:
            return q
    raise AssertionError("no sample with pairs within activation")


@pytest.fixture(scope="module")
def panda_primitives(panda):
    """The Panda on its spheres and cylinders (coal keeps a sphere's radius out of its
    support point unless asked: the axis bound must count it), its SRDF."""
    srdf = example_robot_urdf("panda_description/srdf/panda.srdf")
    if srdf is None:
        pytest.skip("example-robot-data is not installed")
    return panda, np.zeros(panda.nq), srdf


@pytest.mark.parametrize("name", ["talos", "romeo", "panda_arm", "panda_primitives"])
def test_pairs_left_out_are_beyond_activation(name, request):
    """A long-lived evaluator (its bounds, axes and GJK solver carried across calls) gives
    at every configuration and activation distance the rows of a fresh evaluator to the bit,
    exactly the pairs coal finds closer than activation (every pair left out is at least
    that far) with their rows within 1e-9; and it gives coal fewer pairs than a fresh one."""
    robot, q0, srdf = request.getfixturevalue(name)
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    task.bind(robot)
    pairs = task._pairs
    lived = NativeSelfCollision(robot, pairs)
    rng = np.random.default_rng(21)
    rows = lived_computed = fresh_computed = 0
    for k, q in enumerate(_walk(robot, _start(robot, q0, pairs, rng), rng, 42)):
        for activation in (ACTIVATION, 0.02, MIN_DISTANCE + 1e-3):
            got = lived.evaluate(q, activation)
            fresh = NativeSelfCollision(robot, pairs).evaluate(q, activation)
            for x, y in zip(got[:6], fresh[:6], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"{name} step {k}")
            lived_computed += got[6]
            fresh_computed += fresh[6]
            if activation != ACTIVATION and k % 3:
                continue  # the independent evaluation of every pair is slow in Python
            near, distances, witnesses, J = reference_rows(robot, q, pairs, activation)
            np.testing.assert_array_equal(got[0], near, err_msg=f"{name} step {k}")
            left_out = np.setdiff1d(np.arange(len(pairs)), got[0])
            assert np.all(distances[left_out] >= activation), (name, k)
            np.testing.assert_allclose(got[1], distances[near], rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(got[5], J, rtol=0, atol=TOLERANCE)
            for row, w in enumerate(witnesses):
                np.testing.assert_allclose(got[2][row], w.point1, rtol=0, atol=TOLERANCE)
                np.testing.assert_allclose(got[3][row], w.point2, rtol=0, atol=TOLERANCE)
            rows += len(near)
    assert rows > 0
    assert lived_computed < fresh_computed


def test_the_separating_axes_spare_coal_the_pairs_just_beyond(talos):
    """Along small steps, the pairs a long-lived evaluator gives coal are the active ones
    and few others: the pairs just beyond activation, which the spheres and the carried
    bound send to coal at every call, are ruled out by their separating axis."""
    robot, q0, srdf = talos
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    task.bind(robot)
    lived = NativeSelfCollision(robot, task._pairs)
    rng = np.random.default_rng(4)
    q = q0.copy()
    lived.evaluate(q, ACTIVATION)
    active = computed = spheres = 0
    for _ in range(20):
        q = robot.integrate(q, rng.normal(scale=1e-3, size=robot.nv))
        q[3:7] /= np.linalg.norm(q[3:7])
        out = lived.evaluate(q, ACTIVATION)
        active += len(out[0])
        computed += out[6]
        spheres += NativeSelfCollision(robot, task._pairs).evaluate(q, ACTIVATION)[6]
    assert active > 0
    assert computed - active < 0.25 * (spheres - active)


def test_an_arm_steps_fused_on_one_kinematics_per_configuration_as_the_pipeline(panda_arm):
    """A fixed-base arm with self_collision (the Panda, its SRDF's pairs, hulls): the fused
    step, which computes the kinematics once per configuration (a holding candidate's rows
    without and then with the pairs, the linearity check's candidate taken as the holding's
    first, the next step from ``q_next``), equals the pipeline twin, which computes them at
    every evaluation: the pairs' rows to the bit, every number of the step to 1e-12."""
    robot, q0, srdf = panda_arm
    pairs_probe = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    pairs_probe.bind(robot)
    q = _start(robot, q0, pairs_probe._pairs, np.random.default_rng(21))
    twin = robot.copy()
    hand = "panda_hand"
    start = robot.frame_pose(q, hand)

    def stack():
        collision = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
        reach = hqp.make_task("translation", hand, target=start.translation, label="hand")
        posture = hqp.make_task("posture", target=q.copy(), gain=0.1)
        return [[collision], [reach], [posture]], reach, collision

    stack_f, reach_f, collision_f = stack()
    stack_p, reach_p, _ = stack()
    fused = hqp.make_scheme("hqp", robot, stack_f, max_joint_step=0.05)
    pipeline = hqp.make_scheme("hqp", twin, stack_p, max_joint_step=0.05)
    pipeline.timer = hqp.StepTimer()
    rows_seen = held = 0
    for k in range(30):
        point = start.translation + (k / 30) * np.array([-0.15, 0.1, -0.2])
        reach_f.set_target(point)
        reach_p.set_target(point)
        r_f, r_p = fused.step(q), pipeline.step(q)
        where = f"panda step {k}"
        rows = next(t for t in r_f.problem.tasks if t.label == collision_f.label)
        assert r_f.problem.tasks == r_p.problem.tasks, where
        for part in ("J", "errors", "dx"):
            np.testing.assert_array_equal(getattr(r_f.problem, part)[rows.start:rows.stop],
                                          getattr(r_p.problem, part)[rows.start:rows.stop],
                                          err_msg=where)
        _same_step(r_f, r_p, where)
        rows_seen += rows.stop - rows.start
        held += r_f.executor == EXECUTOR_HELD
        q = r_f.q_next
    assert pipeline.timer.steps == 30
    assert rows_seen > 0
    assert held >= 10  # the holding's candidates, evaluated natively
