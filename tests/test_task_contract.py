"""The plugin contract, checked with hqp.testing.check_task on every registered task and two
robots, and a deliberately wrong plugin that it must catch."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import hqp
from hqp.testing import ContractReport, TaskContractError, check_task

TASKS = hqp.plugins.available("task")
ROBOTS = ["manikin", "ur5", "panda"]
N_CONFIGURATIONS = 10
EVERY_CHECK = ["build", "bind", "dim", "shapes", "finite", "jacobian", "compute_into", "target"]


def test_builtin_tasks_are_registered():
    """The built-in tasks are discovered through the entry-point group."""
    assert {"translation", "orientation", "gaze", "posture", "half_space", "distance",
            "self_collision"} <= set(TASKS)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", TASKS)
def test_contract(name, robot_name, request, rng):
    """Shapes, finite values, J against central finite differences through pin.integrate,
    compute_into against compute (strided views, bounds), zero error at the target — at 10
    random configurations inside the limits (check_task's tolerances: 1e-6·max(1, |J|) for
    J, 1e-12 at the target; the built-in half_space checks the target too)."""
    robot = request.getfixturevalue(robot_name)
    if _needs_geometry(name) and robot.collision_model is None:
        pytest.skip(f"{name} needs collision geometry; {robot_name} has none here")
    if _needs_geometry(name) and robot_name == "ur5":
        # UR5's geometry is the convex hulls of its meshes: at random configurations some
        # pairs interpenetrate or meet face to face, where the distance is not smooth; the
        # Panda's sphere primitives cover the contract, tests/test_collision.py the hull
        # pairs apart (UR5, Talos)
        pytest.skip(f"{name}: hull pairs in contact have no smooth distance to differentiate")
    report = check_task(hqp.plugins.get("task", name), robot, rng=rng,
                        configurations=N_CONFIGURATIONS, inequality_target=True)
    assert isinstance(report, ContractReport)
    if name == "self_collision":
        # one min_distance for every pair: no target makes every row's error zero
        assert report.passed == EVERY_CHECK[:-1] and list(report.skipped) == ["target"]
        return
    assert report.passed == EVERY_CHECK, report.skipped


def _needs_geometry(name: str) -> bool:
    return bool(getattr(hqp.plugins.get("task", name), "needs_collision_geometry", False))


@pytest.fixture
def example_robot(name, request):
    """The manikin, or a robot with collision geometry for the tasks that need one."""
    return request.getfixturevalue("panda" if _needs_geometry(name) else "manikin")


@pytest.mark.parametrize("name", TASKS)
def test_repr_names_the_class(name, example_robot, rng):
    """repr shows the class and its gain and weight."""
    text = repr(hqp.plugins.get("task", name).example(example_robot, rng))
    assert hqp.plugins.get("task", name).__name__ in text and "gain=" in text and "weight=" in text


@pytest.mark.parametrize("name", TASKS)
def test_invalid_gain_and_weight_rejected(name, example_robot, rng):
    """gain outside (0, 1] or weight <= 0 raises TaskDefinitionError."""
    task = hqp.plugins.get("task", name).example(example_robot, rng)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="gain"):
        task.gain = 0.0
    with pytest.raises(hqp.errors.TaskDefinitionError, match="weight"):
        task.weight = -1.0
    assert task.gain > 0 and task.weight > 0  # unchanged after the failed sets


# ------------------------------------------------------ a wrong plugin
class PalmHeightAndReach(hqp.Task):
    """The palm position (3,) [m]; its Jacobian has a sign error in column ``bad_column``."""

    name = "palm_sign_error"
    bad_column = 2

    def __init__(self, frame="right_palm", **kwargs):
        super().__init__(**kwargs)
        self.frame = frame
        self.target = np.zeros(3)
        self.fid = None

    @property
    def dim(self):
        return 3

    def bind(self, robot):
        self.fid = robot.frame_id(self.frame)

    def set_target_from_configuration(self, robot, q):
        self.target = robot.frame_pose(q, self.frame).translation.copy()

    def compute(self, robot):
        p = robot.frame_placement(self.fid).translation
        J = robot.frame_jacobian(self.fid)[:3].copy()
        J[:, self.bad_column] *= -1.0
        return hqp.TaskTerm(p - self.target, J)


def test_wrong_jacobian_names_the_check_and_the_column(manikin):
    """A sign error in one Jacobian column fails the 'jacobian' check, naming that column,
    the configuration, and the analytic and finite-difference values."""
    with pytest.raises(TaskContractError) as info:
        check_task(PalmHeightAndReach(), manikin)
    err = info.value
    assert isinstance(err, AssertionError) and isinstance(err, hqp.errors.HqpError)
    msg = str(err)
    assert err.check == "jacobian" and "'jacobian'" in msg
    assert f"column {PalmHeightAndReach.bad_column}" in msg
    assert "configuration 0 of 5" in msg and "finite-difference" in msg
    assert "PalmHeightAndReach" in msg


def test_factory_and_instance_and_skips(manikin):
    """A factory (robot, rng) -> Task works; an inequality target and a task without
    set_target_from_configuration are skipped with the reason."""

    class Correct(PalmHeightAndReach):
        bad_column = 0

        def compute(self, robot):
            p = robot.frame_placement(self.fid).translation
            return hqp.TaskTerm(p - self.target, robot.frame_jacobian(self.fid)[:3].copy())

    report = check_task(lambda robot, rng: Correct(), manikin, configurations=2)
    assert report.passed == EVERY_CHECK

    class NoTarget(Correct):
        set_target_from_configuration = hqp.Task.set_target_from_configuration

    report = check_task(NoTarget(), manikin, configurations=1)
    assert "target" in report.skipped and "set_target_from_configuration" in \
        report.skipped["target"]
    report = check_task(hqp.plugins.get("task", "half_space"), manikin, configurations=1)
    assert "inequality" in report.skipped["target"]


def test_class_without_example_is_reported(manikin):
    """A class whose example() returns None fails the 'build' check, saying what to add."""

    class NoExample(PalmHeightAndReach):
        @classmethod
        def example(cls, robot, rng):
            return None

    with pytest.raises(TaskContractError, match="example"):
        check_task(NoExample, manikin)


def test_default_example_builds_a_two_method_task(manikin):
    """A task of two methods (error, jacobian) with a target check gets its example from
    the base class (a frame, the target of a random configuration) and passes the contract."""

    class PalmPoint(hqp.Task):
        name = "palm_point_test"
        dim = 3

        def __init__(self, frame, **kwargs):
            super().__init__(**kwargs)
            self.frame = frame

        def check_target(self, value):
            return hqp.as_vector(value, 3, "target", "PalmPoint")

        def set_target_from_configuration(self, robot, q):
            self.set_target(robot.frame_pose(q, self.frame).translation)

        def error(self, robot):
            fid = robot.frame_id(self.frame)
            return robot.frame_placement(fid).translation - self.required_target()

        def jacobian(self, robot):
            return robot.frame_jacobian(robot.frame_id(self.frame))[:3]

    report = check_task(PalmPoint, manikin, configurations=2)
    assert report.passed == EVERY_CHECK
    task = PalmPoint.example(manikin, np.random.default_rng(0))
    assert task.frame == "right_hand" and task.target.shape == (3,)
    with pytest.raises(hqp.errors.TargetNotSet, match="set_target"):
        PalmPoint("right_hand").error(manikin)


def test_wrong_shapes_are_reported(manikin):
    """A Jacobian of the wrong width fails the 'shapes' check with both shapes."""

    class Narrow(PalmHeightAndReach):
        def compute(self, robot):
            term = super().compute(robot)
            return hqp.TaskTerm(term.error, term.jacobian[:, :-1])

    with pytest.raises(TaskContractError, match="'shapes'.*expected"):
        check_task(Narrow(), manikin)


@pytest.mark.parametrize("robot_name", ["ur5", "panda"])
def test_translation_compute_into_equals_pinocchio_directly(robot_name, request, rng):
    """compute_into of a TCP translation against pinocchio itself (not against compute,
    which the frame tasks implement with compute_into): e = p_tcp − p*, J = J_v − [R o]× J_ω
    in world-aligned axes, to 1e-12, into strided views of a larger buffer."""
    robot = request.getfixturevalue(robot_name)
    model = robot.model
    frame = "tool0" if robot_name == "ur5" else "panda_hand"
    fid = model.getFrameId(frame)
    offset, target = rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.5, 0.5, 3)
    task = hqp.make_task("translation", frame, target=target, offset=offset)
    task.bind(robot)
    data = model.createData()
    for _ in range(5):
        q = robot.random_configuration(rng)
        robot.update(q)
        e_all, J_all = np.zeros(7), np.zeros((7, robot.nv))
        task.compute_into(robot, e_all[2:5], J_all[2:5])
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        M = data.oMf[fid]
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        r = M.rotation @ offset
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        np.testing.assert_allclose(e_all[2:5], M.translation + r - target, atol=1e-12)
        np.testing.assert_allclose(J_all[2:5], J6[:3] - skew @ J6[3:], atol=1e-12)
        assert not e_all[:2].any() and not e_all[5:].any() and not J_all[:2].any()
