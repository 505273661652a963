"""The fused native step with ``W="inertia"`` against the Python pipeline it replaces.

With the inertia metric the fused call computes M(q) by pinocchio's CRBA on its
own model, its Cholesky factor and ``S = L⁻ᵀ`` at every step, and hands them to
the cascade, the linearity check's re-solves and the holding (whose projections
keep the step's metric, as :mod:`hqp.holding` does). The same scheme with a
:class:`hqp.StepTimer` runs the pipeline (``Robot.mass_matrix``,
``metric_root_inverse``, the cascade, :mod:`hqp.holding`). Closed loops on a
fixed-base arm (half-space and sphere distances, a filter, joint limits
binding), the manikin and a floating-base humanoid (feet and support held)
give the same step at the same ``q``, to the tolerances of
``tests/test_fused_step.py``, and the problem of a fused step shows its own W and S.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import talos_half_sitting
from test_fused_step import _loop, _manikin_stack, _manikin_targets, _talos_reach

import hqp
import hqp.human
from hqp.errors import InvalidInputError
from hqp.executors.native.kinematics import NativeModel
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD
from hqp.robot import example_robot_urdf

M_TOL = 1e-12
"""M(q) of the native model against ``Robot.mass_matrix``, relative to its largest entry."""
INERTIA_TOL = 1e-10
"""δq with W = M(q): the two factors S = L⁻ᵀ (Eigen's Cholesky and triangular solve, numpy's
Cholesky and inverse) agree to rounding, and the cascade on J S amplifies that last bit
(the manikin's ill-conditioned M: at most 9.5e-12 over its 120-step loop, where the
constant metric gives 1e-12); every other number of the step is compared at ``TOL``."""
INERTIA_HELD_TOL = 1e-8
"""A held step's δq with W = M(q): every projection is a cascade solve on J S (the direct
least-norm solve needs the identity), whose answer moves with the rounding of S: the
pipeline against itself with S by a triangular solve instead of an inverse differs by
1.7e-9 on the Talos loop below, as the fused step does (at most 1.7e-9)."""


def _same_metric(results, robot) -> None:
    """Each fused step's problem carries M(q) of its own q and that metric's factor."""
    for k, r in enumerate(results):
        W, S = r.problem.metric, r.problem.metric_factor
        M = robot.mass_matrix(r.problem.q)
        np.testing.assert_array_equal(W, M, err_msg=f"step {k}")
        np.testing.assert_allclose(S @ S.T @ W, np.eye(robot.nv), rtol=0, atol=1e-8,
                                   err_msg=f"step {k}")


@pytest.mark.parametrize("name", ["manikin", "panda", "talos"])
def test_native_mass_matrix_is_pinocchios(name, manikin):
    """The native model's M(q) is pinocchio's CRBA on the robot's own model, to rounding,
    at random configurations, and an armature on the model enters it as pinocchio's."""
    if name == "manikin":
        robot = manikin
    elif name == "panda":
        path = example_robot_urdf("panda_description/urdf/panda.urdf")
        if path is None:
            pytest.skip("example-robot-data is not installed")
        robot = hqp.Robot.from_urdf(path, geometry=False)
    else:
        robot, _ = talos_half_sitting()
    rng = np.random.default_rng(3)
    native = NativeModel(robot)._model
    for _ in range(5):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(native.mass_matrix(q), M, rtol=0,
                                   atol=M_TOL * np.abs(M).max())
    armed = robot.copy()
    armed.model.armature[:] = rng.uniform(0.01, 0.2, robot.nv)
    q = pin.neutral(robot.model)
    M = armed.mass_matrix(q)
    assert np.abs(M - robot.mass_matrix(q)).max() > 1e-3  # the armature is in pinocchio's
    np.testing.assert_allclose(NativeModel(armed)._model.mass_matrix(q), M, rtol=0,
                               atol=M_TOL * np.abs(M).max())


def test_robot_mass_matrix_keeps_its_data_and_the_answer(manikin):
    """``Robot.mass_matrix`` runs CRBA on a Data it keeps: at a sequence of configurations it
    is pinocchio's CRBA on fresh data (symmetrised) to the bit, and a copy keeps its own."""
    robot = manikin.copy()
    for _ in range(20):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
        fresh = np.array(pin.crba(robot.model, robot.model.createData(), q))
        np.testing.assert_array_equal(robot.mass_matrix(q), np.triu(fresh) + np.triu(fresh, 1).T)
    clone = robot.copy()
    q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
    np.testing.assert_array_equal(clone.mass_matrix(q), robot.mass_matrix(q))
    assert clone._mass_data[1] is not robot._mass_data[1]


def test_manikin_inertia_closed_loop_equals_the_pipeline(manikin):
    """120 manikin steps with W='inertia' (translation / orientation / gaze, limits
    binding, an unreachable target, gains, weights and clamps changed): every step is one
    fused call and the pipeline's (δq to INERTIA_TOL); the linearity check re-solved some."""
    results = _loop(manikin, _manikin_stack, _manikin_targets, steps=120,
                    dq_tol=INERTIA_TOL, W="inertia")
    assert all(r.executor == EXECUTOR for r in results)
    assert sum("linearity_scale" in r.extras for r in results) >= 1
    assert sum(bool(r.extras["regularization"].active_bounds) for r in results) >= 10
    _same_metric(results, manikin)


def test_panda_inertia_half_space_distances_and_filter():
    """A 7-dof arm with W='inertia': a half_space and sphere distances (binding), a reach
    under the step profile filter, a posture, joint step bounds active, the inequalities held
    inside the fused call: the fused step is the pipeline's."""
    path = example_robot_urdf("panda_description/urdf/panda_collision.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path)
    objects = robot.collision_model.geometryObjects
    spheres = {o.name: int(o.parentJoint) for o in objects
               if type(o.geometry).__name__ == "Sphere"}
    hand = [n for n, j in spheres.items() if j == max(spheres.values())]
    arm = [n for n, j in spheres.items() if 2 <= j <= 3]
    q0 = pin.neutral(robot.model)
    tool = "panda_hand"

    def stack(robot, q):
        plane = hqp.make_task("half_space", tool, normal=[0, 0, 1], point=[0, 0, 0.35],
                              offset=[0, 0, 0.1], margin=0.01)
        clear = [hqp.make_task("distance", a, b) for a in hand for b in arm]
        for d in clear:
            d.set_target_from_configuration(robot, q)
        reach = hqp.make_task("translation", tool, target=robot.frame_pose(q, tool).translation)
        posture = hqp.make_task("posture", target=q.copy(), gain=0.2)
        step = hqp.Filter(0.2, 0.1, "step")
        return [[plane, *clear], hqp.Level([reach], filter=step), [posture]], (reach,)

    def targets(tasks, k):
        (reach,) = tasks
        reach.set_target([0.3 + 0.2 * np.sin(k / 15.0), 0.4 * np.cos(k / 11.0), 0.1])

    results = _loop(robot, stack, targets, steps=80, q0=q0, max_joint_step=0.1,
                    dq_tol=INERTIA_TOL, held_tol=INERTIA_HELD_TOL, W="inertia")
    assert all(r.executor in (EXECUTOR, EXECUTOR_HELD) for r in results)
    assert sum(r.executor == EXECUTOR_HELD for r in results) >= 10  # the plane held natively
    rows = results[0].problem.tasks
    values = np.array([r.problem.errors[rows[0].start] for r in results])
    assert values.min() < 1e-3 and values.min() > -1e-6  # the plane binds, and holds
    assert sum(bool(r.extras["regularization"].active_bounds) for r in results) >= 5
    _same_metric(results, robot)


def test_talos_inertia_whole_body_held_natively():
    """Talos on a free-flyer with W='inertia': feet + com_support 3 cm | hand | gaze |
    posture from half-sitting, the hand driven low and far (the CoM onto its margin), 0.05
    rad steps: the feet and support are held inside the fused call with the step's M(q)
    (executor "native (fused step; held)") and the steps equal the pipeline's."""
    robot, q0 = talos_half_sitting()
    stack, targets = _talos_reach(robot, q0, ramp=40)
    results = _loop(robot, stack, targets, steps=60, q0=q0, dq_tol=INERTIA_TOL,
                    held_tol=INERTIA_HELD_TOL, max_joint_step=0.05, W="inertia")
    assert all(r.executor in (EXECUTOR, EXECUTOR_HELD) for r in results)
    held = [r for r in results if r.executor == EXECUTOR_HELD]
    assert len(held) >= 10
    assert sum(r.extras["hold"].iterations for r in held) >= 10  # projections ran
    assert all(not r.extras["hold"].not_held for r in held)
    _same_metric(results, robot)


def _massless_tip() -> hqp.Robot:
    """Two revolute joints, the second carrying no mass: M(q) is singular at every q."""
    model = pin.Model()
    inertia = pin.Inertia(1.0, np.array([0.0, 0.0, 0.25]), np.eye(3) * 0.01)
    j1 = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, inertia, pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, 0.5])), "j2")
    model.addFrame(pin.Frame("tip", j2, 0, pin.SE3(np.eye(3), np.array([0, 0, 0.5])),
                             pin.FrameType.OP_FRAME))
    model.lowerPositionLimit[:] = -3.0
    model.upperPositionLimit[:] = 3.0
    model.velocityLimit[:] = 1.0
    model.effortLimit[:] = 1.0
    return hqp.Robot.from_model(model)


def test_a_singular_inertia_metric_raises_as_the_pipeline():
    """M(q) not positive definite (a massless link): the fused step hands the step back and
    the pipeline's InvalidInputError is raised, the same for a twin on the pipeline, with
    the scheme's warm start and previous step untouched."""
    robot = _massless_tip()
    q = np.array([0.3, 0.4])
    schemes = []
    for r in (robot, robot.copy()):
        tip = hqp.make_task("translation", "tip", target=[0.3, 0.0, 0.8])
        schemes.append(hqp.make_scheme("hqp", r, [[tip]], W="inertia"))
    fused, pipeline = schemes
    pipeline.timer = hqp.StepTimer()
    assert fused._fused is not None and fused._fused.reason == ""  # it takes the fused path
    messages = []
    for scheme in (fused, pipeline):
        warm, prev = scheme.warm, scheme.dq_prev
        with pytest.raises(InvalidInputError, match="not positive definite") as info:
            scheme.step(q)
        messages.append(str(info.value))
        assert scheme.warm is warm and scheme.dq_prev is prev
    assert messages[0] == messages[1]
