"""The native kinematics and task rows against Python pinocchio and the Python tasks.

:class:`NativeModel` rebuilds each robot's model in C++ from its data: at 20
seeded random configurations every frame placement, every frame Jacobian
(world-aligned and local), the centre of mass and its Jacobian, and
``integrate`` equal pinocchio's Python values to 1e-12, on robots covering
the joint kinds of example-robot-data (free-flyer, planar base, continuous
joints, unaligned axes, spherical...). :class:`NativeRows` gives what
:func:`hqp.assemble.evaluate_tasks` and :func:`hqp.assemble.weigh` give for
the same built-in tasks, with seeded targets, gains, weights and clamps, to
1e-12 absolute and relative: a rotation error near π rad is conditioned like
1/(π − θ) (log3), so one ulp of difference in ``R*ᵀ R`` (Eigen's product
against numpy's) shows there as ~1e-12 on a 2 rad error.
"""

from __future__ import annotations

import math
import threading
import zlib

import coal
import numpy as np
import pinocchio as pin
import pytest

import hqp
import hqp.human
from hqp.assemble import evaluate_tasks, weigh
from hqp.errors import (
    ConfigurationError,
    ModelError,
    NonFiniteError,
    ShapeError,
    TargetNotSet,
    TaskDefinitionError,
    UnsupportedTaskError,
)
from hqp.executors.native.kinematics import NativeModel, NativeRows
from hqp.robot import example_robot_urdf

TOL = 1e-12
CONFIGURATIONS = 20


def _erd(relative: str) -> str:
    path = example_robot_urdf(relative)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return path


def _urdf(relative: str, floating_base: bool = False) -> hqp.Robot:
    return hqp.Robot.from_urdf(_erd(relative), floating_base=floating_base, geometry=False)


def _tiago() -> hqp.Robot:
    """Tiago on a planar base (x, y, cos, sin) with its two continuous wheels."""
    model = pin.buildModelFromUrdf(_erd("tiago_description/robots/tiago_no_hand.urdf"),
                                   pin.JointModelPlanar())
    return hqp.Robot.from_model(model)


def _continuous_unaligned():
    """A continuous joint about (0, 0.6, 0.8), from a URDF (the Python binding builds none)."""
    urdf = ('<robot name="r"><link name="a"/><link name="b"/><joint name="w" type="continuous">'
            '<parent link="a"/><child link="b"/><axis xyz="0 0.6 0.8"/></joint></robot>')
    joint = pin.buildModelFromXML(urdf).joints[1]
    assert joint.shortname() == "JointModelRevoluteUnboundedUnaligned"
    return joint


def _every_kind() -> hqp.Robot:
    """A chain with each joint kind the URDF robots above lack (unaligned axes,
    unbounded unaligned, spherical, ZYX spherical, translation, prismatic)."""
    model = pin.Model()
    rng = np.random.default_rng(7)
    joints = [pin.JointModelRevoluteUnaligned(np.array([1.0, 2.0, 3.0]) / math.sqrt(14)),
              _continuous_unaligned(),
              pin.JointModelPrismaticUnaligned(np.array([0.8, 0.0, 0.6])),
              pin.JointModelSpherical(), pin.JointModelSphericalZYX(),
              pin.JointModelTranslation(), pin.JointModelPY(), pin.JointModelRUBZ()]
    parent = 0
    for i, joint in enumerate(joints):
        placement = pin.SE3(pin.exp3(rng.uniform(-1, 1, 3)), rng.uniform(-0.3, 0.3, 3))
        parent = model.addJoint(parent, joint, placement, f"j{i}")
        inertia = pin.Inertia(rng.uniform(0.5, 2.0), rng.uniform(-0.1, 0.1, 3),
                              np.diag(rng.uniform(0.01, 0.1, 3)))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.addJointFrame(parent)
        model.addFrame(pin.Frame(f"tip{i}", parent, model.nframes - 1,
                                 pin.SE3(np.eye(3), rng.uniform(-0.1, 0.1, 3)),
                                 pin.FrameType.OP_FRAME))
    return hqp.Robot.from_model(model)


ROBOTS = {
    "manikin": hqp.human.manikin,
    "talos": lambda: _urdf("talos_data/robots/talos_reduced.urdf", floating_base=True),
    "romeo": lambda: _urdf("romeo_description/urdf/romeo.urdf", floating_base=True),
    "ur5": lambda: _urdf("ur_description/urdf/ur5_robot.urdf"),
    "panda": lambda: _urdf("panda_description/urdf/panda.urdf"),
    # a reduced model: each locked finger joint's frame is its own parent frame
    "panda_without_fingers": lambda: hqp.Robot.from_urdf(
        _erd("panda_description/urdf/panda.urdf"), geometry=False,
        locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
    "tiago": _tiago,
    "kinova": lambda: _urdf("kinova_description/robots/kinova.urdf"),
    "solo12": lambda: _urdf("solo_description/robots/solo12.urdf", floating_base=True),
    "every_kind": _every_kind,
}
_CACHE: dict[str, hqp.Robot] = {}


def robot_named(name: str) -> hqp.Robot:
    if name not in _CACHE:
        _CACHE[name] = ROBOTS[name]()
    return _CACHE[name]


def random_configuration(robot: hqp.Robot, rng: np.random.Generator) -> np.ndarray:
    """pin.randomConfiguration within the limits, the unbounded ones taken as ±1.5."""
    lower = np.clip(robot.lower, -1.5, 1.5)
    upper = np.clip(robot.upper, -1.5, 1.5)
    seed = int(rng.integers(2**31))
    pin.seed(seed)
    return np.array(pin.randomConfiguration(robot.model, lower, upper))


@pytest.mark.parametrize("name", list(ROBOTS))
def test_native_model_equals_pinocchio(name):
    """Placements, Jacobians, CoM and integrate equal Python pinocchio's to 1e-12."""
    robot = robot_named(name)
    native = NativeModel(robot)
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(19)
    worst = 0.0
    for _ in range(CONFIGURATIONS):
        q = random_configuration(robot, rng)
        native.update(q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f in range(model.nframes):
            H = data.oMf[f].homogeneous
            J_world = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
            J_local = pin.getFrameJacobian(model, data, f, pin.LOCAL)
            worst = max(worst, np.abs(native.frame_placement(f) - H).max(),
                        np.abs(native.frame_jacobian(f) - J_world).max(),
                        np.abs(native.frame_jacobian(f, pin.LOCAL) - J_local).max())
        Jcom = pin.jacobianCenterOfMass(model, data, False)
        worst = max(worst, np.abs(native.com() - data.com[0]).max(),
                    np.abs(native.com_jacobian() - Jcom).max())
        v = rng.normal(size=robot.nv)
        worst = max(worst, np.abs(native.integrate(q, v) - pin.integrate(model, q, v)).max())
    assert worst <= TOL, f"{name}: largest difference {worst:.3g}"
    assert (native.nq, native.nv) == (model.nq, model.nv)


def test_unsupported_joint_kind_is_refused_by_name():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "shoulder")
    model.addJoint(jid, pin.JointModelHX(0.1), pin.SE3.Identity(), "screw")
    robot = hqp.Robot.from_model(model)
    with pytest.raises(ModelError, match=r"'screw'.*JointModelHX"):
        NativeModel(robot)


def test_native_model_refuses_bad_input():
    robot = robot_named("ur5")
    native = NativeModel(robot)
    with pytest.raises(ConfigurationError):
        native.update(np.zeros(robot.nq + 1))
    with pytest.raises(NonFiniteError):
        native.update(np.full(robot.nq, np.nan))
    native.update(robot.neutral())
    with pytest.raises(ShapeError):
        native.frame_jacobian(robot.model.nframes)
    with pytest.raises(ShapeError):
        native.frame_placement(-1)


# ----------------------------------------------------------------- task rows
def _frames(robot: hqp.Robot) -> list[str]:
    """Body frames at least 4 joints from the root (so that tasks move several dofs)."""
    names = []
    for f in robot.model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint >= min(4, robot.model.njoints - 1):
            names.append(f.name)
    return names


def random_tasks(robot: hqp.Robot, rng: np.random.Generator) -> list[hqp.Task]:
    """Every native task kind and mode, seeded frames, targets, gains, weights, clamps."""
    frames = _frames(robot)

    def frame() -> str:
        return str(frames[int(rng.integers(len(frames)))])

    def settings() -> dict:
        # Every other task clamps hard (max_step 0.05): the clamp binds on far targets.
        return dict(gain=float(rng.uniform(0.1, 1.0)),
                    weight=float(rng.choice([1.0, rng.uniform(0.1, 10.0)])),
                    max_step=float(rng.choice([0.05, math.inf, 2.0])))

    def pose() -> pin.SE3:
        return pin.SE3(pin.exp3(rng.uniform(-2, 2, 3)), rng.uniform(-1, 1, 3))

    joints = [str(n) for n in robot.model.names[1:]]
    chosen = [joints[i] for i in rng.choice(len(joints), size=min(3, len(joints)),
                                             replace=False)]
    tasks = [
        hqp.make_task("translation", frame(), target=rng.uniform(-1, 1, 3),
                      offset=rng.uniform(-0.1, 0.1, 3), **settings()),
        hqp.make_task("orientation", frame(), target=pin.exp3(rng.uniform(-2, 2, 3)),
                      **settings()),
        hqp.make_task("frame", frame(), target=pose(), **settings()),
        hqp.make_task("frame", frame(), target=pose(), convention="local", **settings()),
        hqp.make_task("gaze", frame(), target=rng.uniform(-1, 1, 3) + [3.0, 0, 0],
                      mode="look_at", roll=float(rng.uniform(-0.3, 0.3)),
                      sight_axis=rng.normal(size=3), **settings()),
        hqp.make_task("gaze", frame(), target=rng.uniform(-1, 1, 3) + [0, 3.0, 0], mode="axis",
                      **settings()),
        hqp.make_task("com", target=rng.uniform(-0.3, 0.3, 3), **settings()),
        hqp.make_task("com", target=rng.uniform(-0.3, 0.3, 3), axes="yx", **settings()),
        hqp.make_task("posture", target=random_configuration(robot, rng), **settings()),
        hqp.make_task("posture", target=random_configuration(robot, rng), joints=chosen,
                      **settings()),
    ]
    for part in ("pose", "translation", "orientation"):
        a, b = frame(), frame()
        tasks.append(hqp.make_task("relative_frame", a, b, target=pose(), part=part,
                                   **settings()))
    for t in tasks:
        t.bind(robot)
    return tasks


def python_rows(robot, tasks, q):
    """evaluate_tasks then weigh, as hqp.assemble does (after robot.update)."""
    robot.update(q)
    m = sum(t.dim for t in tasks)
    e, J, dx = np.empty(m), np.empty((m, robot.nv)), np.empty(m)
    evaluate_tasks(robot, tasks, e, J)
    Jw = J.copy()
    weigh(tasks, e, Jw, dx)
    return e, J, Jw, dx


@pytest.mark.parametrize("name", ["manikin", "talos", "tiago", "kinova", "panda", "solo12"])
def test_native_rows_equal_evaluate_tasks_and_weigh(name):
    robot = robot_named(name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    native_model = NativeModel(robot)
    clamped = 0
    for _ in range(6):
        tasks = random_tasks(robot, rng)
        rows = NativeRows(robot, tasks, model=native_model)
        m = rows.rows
        for _ in range(4):
            q = random_configuration(robot, rng)
            e, J, Jw, dx = python_rows(robot, tasks, q)
            e1, J1 = np.full(m, np.nan), np.full((m, robot.nv), np.nan)
            rows.evaluate(q, e1, J1)
            e2, J2, dx2 = np.full(m, np.nan), np.full((m, robot.nv), np.nan), np.full(m, np.nan)
            rows.evaluate(q, e2, J2, dx2)
            np.testing.assert_allclose(e1, e, rtol=TOL, atol=TOL)
            np.testing.assert_allclose(J1, J, rtol=TOL, atol=TOL)
            np.testing.assert_allclose(e2, e, rtol=TOL, atol=TOL)
            np.testing.assert_allclose(J2, Jw, rtol=TOL, atol=TOL)
            np.testing.assert_allclose(dx2, dx, rtol=TOL, atol=TOL)
            clamped += sum(1 for t, (a, b) in zip(tasks, _spans(tasks), strict=True)
                           if np.linalg.norm(dx[a:b]) < t.gain * math.sqrt(t.weight)
                           * np.linalg.norm(e[a:b]) - 1e-9)
        # New targets, gains and weights are read at the next evaluation.
        for t in tasks:
            t.set_target_from_configuration(robot, random_configuration(robot, rng))
            t.gain = float(rng.uniform(0.1, 1.0))
            t.weight = float(rng.uniform(0.1, 3.0))
        q = random_configuration(robot, rng)
        e, J, Jw, dx = python_rows(robot, tasks, q)
        e2, J2, dx2 = np.empty(m), np.empty((m, robot.nv)), np.empty(m)
        rows.evaluate(q, e2, J2, dx2)
        np.testing.assert_allclose(e2, e, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(J2, Jw, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(dx2, dx, rtol=TOL, atol=TOL)
    assert clamped > 0, "no clamp bound: the test does not exercise max_step"


def _spans(tasks):
    a = 0
    for t in tasks:
        yield a, a + t.dim
        a += t.dim


def test_native_rows_are_deterministic_and_leave_the_robot_alone(manikin):
    rng = np.random.default_rng(3)
    tasks = random_tasks(manikin, rng)
    rows = NativeRows(manikin, tasks)
    q0 = random_configuration(manikin, rng)
    manikin.update(q0)
    before = manikin.frame_placement(5).homogeneous.copy()
    q = random_configuration(manikin, rng)
    out = []
    for _ in range(2):
        e, J, dx = np.empty(rows.rows), np.empty((rows.rows, manikin.nv)), np.empty(rows.rows)
        rows.evaluate(q, e, J, dx)
        out.append((e, J, dx))
    for a, b in zip(*out, strict=True):
        assert np.array_equal(a, b)
    np.testing.assert_array_equal(manikin.frame_placement(5).homogeneous, before)


def test_native_rows_refuse_tasks_they_do_not_evaluate(manikin):
    class Custom(hqp.Task):
        name = "custom"
        dim = 1

        def error(self, robot):
            return np.zeros(1)

        def jacobian(self, robot):
            return np.zeros((1, robot.nv))

    class Reach(type(hqp.make_task("translation", "right_palm"))):
        pass

    hand = hqp.make_task("translation", "right_palm", target=[0.4, -0.2, 0.2])
    with pytest.raises(UnsupportedTaskError) as info:
        NativeRows(manikin, [hand, Reach("right_palm", target=[0.4, -0.2, 0.2]), Custom()])
    message = str(info.value)
    assert "1: Reach" in message and "2: Custom" in message and "0:" not in message


def test_native_rows_refuse_a_distance_between_shapes_other_than_spheres(panda):
    """A distance pair with a cylinder is refused (coal's GJK is not in the core)."""
    objects = panda.collision_model.geometryObjects
    kinds = [type(o.geometry).__name__ for o in objects]
    sphere, cylinder = kinds.index("Sphere"), kinds.index("Cylinder")
    d = hqp.make_task("distance", objects[sphere].name, objects[cylinder].name)
    with pytest.raises(UnsupportedTaskError, match="two spheres only.*Sphere, Cylinder"):
        NativeRows(panda, [d])


def test_native_rows_bad_input(manikin):
    hand = hqp.make_task("translation", "right_palm", target=[0.4, -0.2, 0.2])
    eye = hqp.make_task("gaze", "head")
    rows = NativeRows(manikin, [hand])
    q = manikin.neutral()
    with pytest.raises(ShapeError, match=r"errors \(3,\)"):
        rows.evaluate(q, np.empty(4), np.empty((3, manikin.nv)))
    with pytest.raises(ShapeError):
        rows.evaluate(q, np.empty(3), np.empty((manikin.nv, 3)).T)  # not C-contiguous
    with pytest.raises(ShapeError):
        rows.evaluate(q, np.empty(3, dtype=np.float32), np.empty((3, manikin.nv)))
    with pytest.raises(NonFiniteError):
        rows.evaluate(np.full(manikin.nq, np.inf), np.empty(3), np.empty((3, manikin.nv)))
    with pytest.raises(ConfigurationError):
        rows.evaluate(np.zeros(manikin.nq + 2), np.empty(3), np.empty((3, manikin.nv)))
    rows_eye = NativeRows(manikin, [eye])
    with pytest.raises(TargetNotSet):
        rows_eye.evaluate(q, np.empty(3), np.empty((3, manikin.nv)))
    manikin.update(q)
    eye.set_target(manikin.frame_placement(manikin.frame_id("head")).translation)
    with pytest.raises(TaskDefinitionError, match="eye point"):
        rows_eye.evaluate(q, np.empty(3), np.empty((3, manikin.nv)))
    # Still usable after the errors.
    e, J = np.empty(3), np.empty((3, manikin.nv))
    rows.evaluate(q, e, J)
    assert np.all(np.isfinite(e)) and np.all(np.isfinite(J))


def test_native_rows_in_threads_match_serial(manikin):
    """One NativeRows per thread (each its own C++ data): same numbers as serial."""
    rng = np.random.default_rng(11)
    qs = [random_configuration(manikin, rng) for _ in range(50)]
    task_sets = [random_tasks(manikin, np.random.default_rng(5)) for _ in range(2)]
    rows = [NativeRows(manikin, ts) for ts in task_sets]
    m = rows[0].rows

    def run(r):
        out = []
        for q in qs:
            e, J = np.empty(m), np.empty((m, manikin.nv))
            r.evaluate(q, e, J)
            out.append((e, J))
        return out

    serial = run(rows[0])
    results = [None, None]
    threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, run(rows[i])))
               for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for result in results:
        for (e, J), (e0, J0) in zip(result, serial, strict=True):
            assert np.array_equal(e, e0) and np.array_equal(J, J0)


def _with_spheres(robot: hqp.Robot, rng: np.random.Generator, count: int = 7) -> hqp.Robot:
    """The robot with a collision model of spheres only: one on the world, the others on
    seeded joints, centres 5–25 cm from their joints' origins (off the axes)."""
    geometry = pin.GeometryModel()
    model = robot.model
    joints = [0, *(int(j) for j in rng.integers(1, model.njoints, count - 1))]
    for k, joint in enumerate(joints):
        direction = rng.normal(size=3)
        centre = direction / np.linalg.norm(direction) * rng.uniform(0.05, 0.25)
        geometry.addGeometryObject(pin.GeometryObject(
            f"ball{k}", joint, pin.SE3(np.eye(3), centre), coal.Sphere(rng.uniform(0.0, 0.05))))
    return hqp.Robot.from_model(model, geometry)


def inequality_tasks(robot: hqp.Robot, rng: np.random.Generator) -> list[hqp.Task]:
    """com_support (contact frames and a given polygon), half_space and sphere distances,
    seeded geometry, margins, gains, weights and clamps."""
    frames = _frames(robot)

    def frame() -> str:
        return str(frames[int(rng.integers(len(frames)))])

    def settings() -> dict:
        return dict(gain=float(rng.uniform(0.1, 1.0)),
                    weight=float(rng.choice([1.0, rng.uniform(0.1, 10.0)])),
                    max_step=float(rng.choice([0.01, math.inf])))

    corners = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0],
                        [-0.1, -0.05, 0.0]])
    contacts = [frame(), frame()]
    tasks = [
        hqp.make_task("com_support", contacts, corners, margin=float(rng.uniform(-0.1, 0.05)),
                      q=random_configuration(robot, rng), **settings()),
        hqp.make_task("com_support", polygon=rng.uniform(-0.5, 0.5, (6, 2)),
                      margin=float(rng.uniform(0.0, 0.05)), **settings()),
    ]
    for _ in range(3):
        tasks.append(hqp.make_task("half_space", frame(), normal=rng.normal(size=3),
                                   point=rng.uniform(-0.5, 0.5, 3),
                                   offset=rng.uniform(-0.1, 0.1, 3),
                                   margin=float(rng.uniform(-0.05, 0.05)), **settings()))
    names = [o.name for o in robot.collision_model.geometryObjects]
    for _ in range(4):
        a, b = rng.choice(len(names), size=2, replace=False)
        tasks.append(hqp.make_task("distance", names[a], names[b],
                                   min_distance=float(rng.uniform(0.0, 0.05)), **settings()))
    for t in tasks:
        t.bind(robot)
    return tasks


@pytest.mark.parametrize("name", ["talos", "romeo", "panda", "tiago", "manikin"])
def test_native_inequality_rows_equal_the_python_tasks(name):
    """com_support, half_space and distance rows (error, Jacobian, weighted δX) equal the
    Python tasks' compute (coal's sphere distances, pinocchio's CoM) to 1e-12, also after
    their geometry changes: a new polygon (set_support_from_configuration), a moved plane,
    new margins and minimum distances are read at the next evaluation."""
    rng = np.random.default_rng(zlib.crc32(("inequalities " + name).encode()))
    robot = _with_spheres(robot_named(name), rng)
    native_model = NativeModel(robot)
    for _ in range(3):
        tasks = inequality_tasks(robot, rng)
        rows = NativeRows(robot, tasks, model=native_model)
        m = rows.rows
        for rounds in range(2):
            for _ in range(4):
                q = random_configuration(robot, rng)
                e, J, Jw, dx = python_rows(robot, tasks, q)
                e2, J2, dx2 = np.full(m, np.nan), np.full((m, robot.nv), np.nan), np.full(m, np.nan)
                rows.evaluate(q, e2, J2, dx2)
                np.testing.assert_allclose(e2, e, rtol=TOL, atol=TOL)
                np.testing.assert_allclose(J2, Jw, rtol=TOL, atol=TOL)
                np.testing.assert_allclose(dx2, dx, rtol=TOL, atol=TOL)
                e1, J1 = np.full(m, np.nan), np.full((m, robot.nv), np.nan)
                rows.evaluate(q, e1, J1)
                np.testing.assert_allclose(J1, J, rtol=TOL, atol=TOL)
            if rounds:
                break
            support, _, *others = tasks
            before = support.polygon
            support.set_support_from_configuration(robot, random_configuration(robot, rng))
            if len(support.polygon) != len(before):  # another row count: a new NativeRows
                with pytest.raises(TaskDefinitionError, match="rows now"):
                    rows.evaluate(q, np.empty(m), np.empty((m, robot.nv)))
                break
            assert not np.allclose(support.polygon, before)
            for t in others:
                if t.name == "half_space":
                    t.set_target_from_configuration(robot, random_configuration(robot, rng))
                    t.point.offset = rng.uniform(-0.1, 0.1, 3)
                else:
                    t.min_distance = float(rng.uniform(-0.01, 0.05))
                t.gain = float(rng.uniform(0.1, 1.0))


def test_native_distance_on_the_robots_own_spheres(panda):
    """Panda's URDF spheres: every sphere pair's distance row equals the Python task's (1e-12),
    at configurations where the pairs are apart and where some overlap."""
    rng = np.random.default_rng(41)
    objects = panda.collision_model.geometryObjects
    spheres = [o.name for o in objects if type(o.geometry).__name__ == "Sphere"]
    pairs = [(a, b) for i, a in enumerate(spheres) for b in spheres[i + 1:]]
    tasks = [hqp.make_task("distance", a, b, min_distance=0.01) for a, b in pairs]
    for t in tasks:
        t.bind(panda)
    rows = NativeRows(panda, tasks)
    m = rows.rows
    negative = 0
    for _ in range(6):
        q = random_configuration(panda, rng)
        e, J, _, _ = python_rows(panda, tasks, q)
        e1, J1 = np.empty(m), np.empty((m, panda.nv))
        rows.evaluate(q, e1, J1)
        np.testing.assert_allclose(e1, e, rtol=TOL, atol=TOL)
        np.testing.assert_allclose(J1, J, rtol=TOL, atol=TOL)
        negative += int(np.sum(e < -0.01))
    assert len(pairs) >= 10 and negative > 0
