"""A scheme builds its fused native step at construction; no step pays for it.

``hqp.make_scheme("hqp", ...)`` on a stack the fused step evaluates builds that step
(:meth:`hqp.schemes.hqp.HqpScheme.prepare`) before it returns. The steps are those of a
scheme that built it at its first step, bit for bit: a scheme made with a
``time_budget`` builds nothing at construction, and with the budget removed its first
step builds the fused step as every scheme once did. Robots: Talos and Romeo standing
with ``self_collision`` (free-flyers, every SRDF pair), UR5 (a fixed-base arm), the
manikin, and Kinova (continuous joints). A stack the fused step cannot run builds
nothing at construction and says why at :meth:`prepare`.
"""

from __future__ import annotations

import numpy as np
import pytest
import test_collision
from conftest import example_robot_urdf

import hqp
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD, FusedStep
from hqp_benchmarks.common.robots import WHOLE_BODY

talos = test_collision.talos  # the standing robots with hulls and their SRDFs
romeo = test_collision.romeo

STEPS = 8


def _standing(name, robot, q0, srdf):
    """The README's whole-body stack with self_collision, the hand toward a near target."""
    spec = WHOLE_BODY[name]
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q0, f), label=f)
            for f in spec.feet]
    support = hqp.make_task("com_support", list(spec.feet), spec.sole, margin=spec.margin,
                            q=q0)
    collision = hqp.make_task("self_collision", 0.01, 0.05, srdf=srdf)
    target = robot.frame_pose(q0, spec.hand).translation + [0.1, -0.1, -0.2]
    hand = hqp.make_task("translation", spec.hand, target=target, gain=0.5, label="hand")
    gaze = hqp.make_task("gaze", spec.head, target=target, gain=0.5)
    posture = hqp.make_task("posture", target=q0.copy(), gain=0.1)
    return [[*feet, support, collision], [hand], [gaze], [posture]]


def _arm(frame):
    """A hand toward a point 0.6 m ahead (leaves the step bounds), posture below."""
    def stack(robot, q0):
        target = robot.frame_pose(q0, frame).translation + [0.3, 0.4, 0.3]
        return [[hqp.make_task("translation", frame, target=target)],
                [hqp.make_task("posture", target=q0.copy(), gain=0.2)]]
    return stack


def _same(a, b, where):
    """Two results bit for bit: δq, q ⊕ δq, status, executor, warm start."""
    assert a.executor == b.executor, where
    assert a.executor in (EXECUTOR, EXECUTOR_HELD), (where, a.executor)
    assert a.status == b.status, where
    np.testing.assert_array_equal(a.dq, b.dq, err_msg=where)
    np.testing.assert_array_equal(a.q_next, b.q_next, err_msg=where)
    np.testing.assert_array_equal(a.warm.working, b.warm.working, err_msg=where)
    np.testing.assert_array_equal(a.warm.lengths, b.warm.lengths, err_msg=where)
    assert a.extras.get("linearity_scale") == b.extras.get("linearity_scale"), where


def _compare(robot, q0, stack, **options):
    """The prepared scheme drives the loop; the lazily built one steps from the same q."""
    twin = robot.copy()
    prepared = hqp.make_scheme("hqp", robot, stack(robot, q0), **options)
    assert prepared._fused is not None and prepared._fused.reason == ""
    lazy = hqp.make_scheme("hqp", twin, stack(twin, q0), time_budget=1.0, **options)
    assert lazy._fused is None  # a budget's steps run the pipeline: nothing built
    lazy.time_budget = None  # ... until it is removed: the first step builds it
    q = q0.copy()
    for k in range(STEPS):
        a, b = prepared.step(q), lazy.step(q)
        _same(a, b, f"step {k}")
        q = robot.integrate(q, a.dq)
    assert lazy._fused is not None and lazy._fused.reason == ""


@pytest.mark.parametrize("name", ["talos", "romeo"])
def test_a_standing_robot_with_self_collision_steps_as_if_built_at_its_first_step(
        name, talos, romeo):
    robot, q0, srdf = {"talos": talos, "romeo": romeo}[name]
    _compare(robot, q0, lambda r, q: _standing(name, r, q, srdf))
    _compare(robot, q0, lambda r, q: _standing(name, r, q, srdf), max_joint_step=0.05)


def test_arms_and_the_manikin_step_as_if_built_at_their_first_step(ur5, manikin):
    _compare(ur5, np.array([0.0, -1.2, 1.4, -0.4, 1.2, 0.1]), _arm("tool0"))
    _compare(manikin, hqp.human.rest_configuration(manikin), _arm("right_palm"),
             max_joint_step=0.05)
    path = example_robot_urdf("kinova_description/robots/kinova.urdf")
    if path is None:
        pytest.skip("example-robot-data lacks kinova")
    kinova = hqp.Robot.from_urdf(path)
    q0 = kinova.neutral()
    assert kinova.nq > kinova.nv  # continuous joints: (cos, sin) pairs
    _compare(kinova, q0, _arm(kinova.frame_names[-1]))


def test_prepare_after_a_change_of_step_limits_gives_the_steps_of_a_rebuild(ur5):
    """set_step_limits makes the fused step stale; prepare() builds the new one at once, and
    its steps are those a scheme rebuilding at its next step takes."""
    q0 = np.array([0.0, -1.2, 1.4, -0.4, 1.2, 0.1])
    stack = _arm("tool0")
    twin = ur5.copy()
    a = hqp.make_scheme("hqp", ur5, stack(ur5, q0))
    b = hqp.make_scheme("hqp", twin, stack(twin, q0))
    built = a._fused
    for scheme in (a, b):
        scheme.set_step_limits(max_joint_step=0.02)
    assert not built.current(a)
    assert a.prepare() == ""
    assert a._fused is not built and a._fused.current(a)
    assert not b._fused.current(b)  # b rebuilds at its step
    q = q0.copy()
    for k in range(4):
        ra, rb = a.step(q), b.step(q)
        _same(ra, rb, f"step {k}")
        assert np.abs(ra.dq).max() <= 0.02 + 1e-12
        q = ur5.integrate(q, ra.dq)


class _Height(hqp.Task):
    """A plugin task (rows in Python): the fused step does not evaluate it."""

    name = "test_height"
    dim = 1

    def __init__(self, frame):
        super().__init__()
        self.frame = frame

    def compute(self, robot):
        return hqp.TaskTerm(np.zeros(1), np.zeros((1, robot.nv)))


def test_a_stack_the_fused_step_cannot_run_builds_nothing_at_construction(ur5, manikin):
    """A plugin task, a time budget: make_scheme builds no fused step (nor the robot's
    native model); prepare() says why; the steps run the pipeline. The inertia metric is
    fused (built at construction)."""
    q0 = np.array([0.0, -1.2, 1.4, -0.4, 1.2, 0.1])
    robot = ur5.copy()  # a copy: no native model built on it yet
    target = robot.frame_pose(q0, "tool0").translation + [0.1, 0.0, 0.0]
    plugin = hqp.make_scheme("hqp", robot, [[hqp.make_task("translation", "tool0",
                                                           target=target)], [_Height("tool0")]])
    assert not FusedStep.evaluates(plugin)
    assert plugin._fused is None and "_native_model" not in robot.__dict__
    assert "test_height" in plugin.prepare() or "_Height" in plugin.prepare()
    assert plugin.step(q0).executor == "native"

    inertia = hqp.make_scheme("hqp", manikin, _arm("right_palm")(
        manikin, hqp.human.rest_configuration(manikin)), W="inertia")
    assert inertia._fused is not None
    assert inertia.prepare() == ""

    budget = hqp.make_scheme("hqp", ur5, _arm("tool0")(ur5, q0), time_budget=0.5)
    assert budget._fused is None
    assert budget.prepare() == ""  # it could run fused, but a budget's steps run the pipeline
    assert budget.step(q0).executor == "native"
