"""The self-collision rows in C++ on coal (hqp.executors.native.collision) against an
independent evaluation: coal's distance of every pair on fresh objects, pinocchio's
Jacobians, several robots with an SRDF (Talos, Romeo on free-flyers; the Panda)."""

from __future__ import annotations

import pickle
import warnings

import coal
import numpy as np
import pinocchio as pin
import pytest
import test_collision
from test_collision import point_lever

import hqp
from hqp import collision
from hqp.executors.native import collision as native_collision
from hqp.robot import example_robot_urdf

MIN_DISTANCE = 0.01
ACTIVATION = 0.05
TOLERANCE = 1e-9
"""Rows against the independent evaluation [m, m/rad]: both run coal's GJK at 1e-10 on
the same hulls, from fresh solvers."""


talos = test_collision.talos  # the same standing robots as the Python path's tests
romeo = test_collision.romeo


@pytest.fixture(scope="module")
def panda_arm():
    path = example_robot_urdf("panda_description/urdf/panda.urdf")
    srdf = example_robot_urdf("panda_description/srdf/panda.srdf")
    if path is None or srdf is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path)
    q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
    return robot, q0, srdf


def _walk(robot, q0, rng, steps):
    """Configurations of a random walk from ``q0`` inside the limits (base included), the
    steps large enough to bring pairs within activation and away again."""
    free_flyer = robot.model.joints[1].shortname() == "JointModelFreeFlyer"
    q = q0.copy()
    for k in range(steps):
        scale = 0.3 if k % 6 == 5 else rng.choice([1e-3, 0.03, 0.1])
        q = np.clip(robot.integrate(q, rng.normal(scale=scale, size=robot.nv)),
                    robot.lower, robot.upper)
        if free_flyer:
            q[3:7] /= np.linalg.norm(q[3:7])
        yield q


def reference_rows(robot: hqp.Robot, q: np.ndarray, pairs, activation: float):
    """Every pair's distance by coal on fresh requests and results at pinocchio's placements
    (fresh data), and the rows of those closer than ``activation`` from pinocchio's
    one-joint Jacobians: (near positions, distances, witnesses, J)."""
    model, geometry = robot.model, robot.collision_model
    data, gdata = model.createData(), geometry.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, gdata)
    objects = geometry.geometryObjects
    distances, witnesses = [], []
    for i, j in pairs:
        request = coal.DistanceRequest()
        request.enable_signed_distance = True
        request.gjk_tolerance = collision.GJK_TOLERANCE
        result = coal.DistanceResult()
        coal.distance(objects[i].geometry, gdata.oMg[i], objects[j].geometry, gdata.oMg[j],
                      request, result)
        p1, p2 = np.array(result.getNearestPoint1()), np.array(result.getNearestPoint2())
        n = np.array(result.normal)
        distances.append(result.min_distance)
        witnesses.append(collision.Witness(result.min_distance, p1, p2, n / np.linalg.norm(n)))
    distances = np.array(distances)
    near = np.flatnonzero(distances < activation)
    robot.update(q)
    J = np.array([collision.distance_jacobian(robot, objects[pairs[k][0]].parentJoint,
                                              objects[pairs[k][1]].parentJoint, witnesses[k])
                  for k in near]).reshape(-1, robot.nv)
    return near, distances, [witnesses[k] for k in near], J


@pytest.mark.parametrize("name", ["talos", "romeo", "panda_arm"])
def test_native_rows_equal_an_independent_evaluation(name, request):
    """Every SRDF pair, 36 configurations of a walk: the task's rows (one C++ call) are
    exactly the pairs coal finds closer than activation, their errors, witness points and
    Jacobians within 1e-9 of coal and pinocchio evaluated separately; most rows have both
    witness points off their joints' axes (a point on an axis would hide a wrong lever)."""
    robot, q0, srdf = request.getfixturevalue(name)
    task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                         srdf=srdf)
    task.bind(robot)
    assert task.native_reason is None and task._native is not None
    pairs = task._pairs
    objects = robot.collision_model.geometryObjects
    rng = np.random.default_rng(5)
    rows = off_axis = 0
    for q in _walk(robot, q0, rng, 36):
        robot.update(q)
        term = task.compute(robot)
        near, distances, witnesses, J = reference_rows(robot, q, pairs, ACTIVATION)
        assert task.active_pairs == [task.pairs[k] for k in near]
        np.testing.assert_allclose(term.error, distances[near] - MIN_DISTANCE, rtol=0,
                                   atol=TOLERANCE)
        np.testing.assert_allclose(term.jacobian, J, rtol=0, atol=TOLERANCE)
        _, _, p1, p2, normals, _, _ = task._native.evaluate(q, ACTIVATION)
        for row, (k, w) in enumerate(zip(near, witnesses, strict=True)):
            np.testing.assert_allclose(p1[row], w.point1, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(p2[row], w.point2, rtol=0, atol=TOLERANCE)
            np.testing.assert_allclose(normals[row], w.normal, rtol=0, atol=TOLERANCE)
            i, j = pairs[k]
            if min(point_lever(robot, objects[i].parentJoint, w.point1),
                   point_lever(robot, objects[j].parentJoint, w.point2)) > 0.02:
                off_axis += 1
        rows += len(near)
    assert rows >= 20
    assert off_axis >= rows // 2


def test_same_configuration_same_rows(talos):
    """The rows are a function of the configuration: the same q after other queries (the
    carried bound moved, coal asked about other placements) and on a fresh task give the
    same rows to the bit."""
    robot, q0, srdf = talos
    rng = np.random.default_rng(3)
    walk = list(_walk(robot, q0, rng, 12))
    first = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    first.bind(robot)
    seen = [first._native.evaluate(q, ACTIVATION) for q in walk]
    again = [first._native.evaluate(q, ACTIVATION) for q in reversed(walk)][::-1]
    fresh = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    fresh.bind(robot)
    for q, a, b in zip(walk, seen, again, strict=True):
        c = fresh._native.evaluate(q, ACTIVATION)
        for x, y, z in zip(a[:6], b[:6], c[:6], strict=True):
            assert np.array_equal(x, y) and np.array_equal(x, z)
    assert sum(len(a[0]) for a in seen) > 0


def test_the_broad_phase_leaves_most_pairs_out(talos):
    """Along small steps the carried bound sends only the near pairs to coal."""
    robot, q0, srdf = talos
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    task.bind(robot)
    rng = np.random.default_rng(8)
    q = q0.copy()
    task._native.evaluate(q, ACTIVATION)
    computed = []
    for _ in range(10):
        q = robot.integrate(q, rng.normal(scale=1e-3, size=robot.nv))
        q[3:7] /= np.linalg.norm(q[3:7])
        computed.append(task._native.evaluate(q, ACTIVATION)[6])
    assert max(computed) < 0.1 * len(task._pairs)


def test_another_coal_takes_the_python_path_and_says_so(romeo, monkeypatch):
    """A runtime coal other than the build's: the task warns, names both versions in
    native_reason, and its rows (Python path) are the same pairs and distances."""
    robot, q0, srdf = romeo
    monkeypatch.setattr(coal, "__version__", "99.0.0")
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    with pytest.warns(hqp.errors.SlowPathWarning, match="99.0.0"):
        task.bind(robot)
    assert task._native is None
    assert "99.0.0" in task.native_reason
    assert native_collision.BUILT_COAL_VERSION in task.native_reason
    q = next(_walk(robot, q0, np.random.default_rng(1), 1))
    robot.update(q)
    term = task.compute(robot)
    near, distances, _, _ = reference_rows(robot, q, task._pairs, ACTIVATION)
    assert task.active_pairs == [task.pairs[k] for k in near]
    np.testing.assert_allclose(term.error, distances[near] - MIN_DISTANCE, atol=1e-6)
    scheme = hqp.make_scheme("hqp", robot, [[task], [hqp.make_task("posture", target=q0)]])
    result = scheme.step(q)
    assert np.all(np.isfinite(result.dq))
    assert result.executor == "native"  # the pipeline (the fused step takes native rows only)
    assert "99.0.0" in scheme._fused.reason  # the scheme's reason for its path says it too


def test_meshes_take_the_python_path_and_say_so(panda_arm):
    """Exact meshes (collision="mesh") are not rebuilt in C++: the reason names the mesh."""
    _, q0, srdf = panda_arm
    robot = hqp.Robot.from_urdf(example_robot_urdf("panda_description/urdf/panda.urdf"),
                                collision="mesh")
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    with pytest.warns(hqp.errors.SlowPathWarning, match="BVHModel"):
        task.bind(robot)
    assert "BVHModel" in task.native_reason
    robot.update(q0)
    assert task.dim == len(task.active_pairs)


def test_a_pickled_task_evaluates_natively_again(romeo):
    robot, q0, srdf = romeo
    task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=srdf)
    task.bind(robot)
    q = next(_walk(robot, q0, np.random.default_rng(2), 1))
    robot.update(q)
    term = task.compute(robot)
    copy_robot, copy_task = pickle.loads(pickle.dumps((robot, task)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", hqp.errors.SlowPathWarning)
        copy_robot.update(q)
        again = copy_task.compute(copy_robot)
    assert copy_task._native is not None
    assert np.array_equal(term.error, again.error)
    assert np.array_equal(term.jacobian, again.jacobian)


def _romeo_with_box(size: float):
    """Romeo loaded afresh with geometry 0 of its first near pair at half-sitting replaced
    by a box of half side ``size`` [m]; the robot, q0, the SRDF, the geometry's index."""
    path = example_robot_urdf("romeo_description/urdf/romeo_small.urdf")
    srdf = example_robot_urdf("romeo_description/srdf/romeo_small.srdf")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    q0 = np.array(robot.model.referenceConfigurations["half_sitting"])
    pairs = collision.self_collision_pairs(robot, srdf)
    near, _, _, _ = reference_rows(robot, q0, pairs, ACTIVATION)
    g = pairs[int(near[0])][0]
    robot.collision_model.geometryObjects[g].geometry = coal.Box(2 * size, 2 * size, 2 * size)
    return robot, q0, srdf, g


def test_evaluators_share_only_the_shapes_of_the_same_data(romeo):
    """The C++ evaluators share coal shapes built from the same data: two robots whose
    one watched geometry differs only in a box's size each evaluate their own box (rows
    equal to coal on each robot, 1e-9; the pairs of that box differ between them), and a
    robot loaded again from the same URDF gives the first one's rows to the bit."""
    if example_robot_urdf("romeo_description/urdf/romeo_small.urdf") is None:
        pytest.skip("example-robot-data is not installed")
    small, q0, srdf, g = _romeo_with_box(0.03)
    large, _, _, g_large = _romeo_with_box(0.06)
    again, _, _, _ = _romeo_with_box(0.03)
    assert g == g_large
    pairs = collision.self_collision_pairs(small, srdf)
    evaluators = [native_collision.NativeSelfCollision(r, pairs) for r in (small, large, again)]
    watched = [k for k, pair in enumerate(pairs) if g in pair]
    rng = np.random.default_rng(4)
    differ = 0
    for q in [q0, *_walk(small, q0, rng, 8)]:
        rows = [e.evaluate(q, 1.0) for e in evaluators]  # every pair within 1 m: all rows
        for robot, (active, d, *_rest) in zip((small, large), rows, strict=False):
            near, distances, _, _ = reference_rows(robot, q, pairs, 1.0)
            assert np.array_equal(active, near)
            np.testing.assert_allclose(d, distances[near], rtol=0, atol=TOLERANCE)
        for x, y in zip(rows[0][:6], rows[2][:6], strict=True):
            assert np.array_equal(x, y)
        by_pair = [dict(zip(r[0].tolist(), r[1].tolist(), strict=True)) for r in rows[:2]]
        differ += sum(abs(by_pair[0][k] - by_pair[1][k]) > 1e-3 for k in watched
                      if k in by_pair[0] and k in by_pair[1])
    assert differ >= len(watched)
