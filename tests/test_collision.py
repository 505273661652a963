"""Distance and self-collision constraints: values against pinocchio, Jacobians against finite
differences, the row set changing with the configuration, and the hqp scheme keeping the
clearance at level 1 and at level 2 (checked with pinocchio's own distances)."""

from __future__ import annotations

import pickle
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import hqp
from hqp import collision
from hqp.robot import example_robot_urdf
from hqp.testing import check_task, numeric_jacobian

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02])
"""The Panda's usual ready posture (no pair closer than 0.16 m)."""
HAND = "panda_hand"
MIN_DISTANCE = 0.01
ACTIVATION = 0.05
JOINT_STEP = 0.01
"""The trust region of the runs [rad per joint per step]: no pair closes more than
``ACTIVATION − MIN_DISTANCE`` in one step, so every pair that could cross its limit has a
row, and the linearisation's second-order loss while sliding along a limit stays below
1e-4 m (at 0.05 rad it reaches 0.5 mm on the Panda)."""


@pytest.fixture(scope="module")
def srdf() -> str:
    path = example_robot_urdf("panda_description/srdf/panda.srdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    return path


def pinocchio_distances(robot: hqp.Robot, q: np.ndarray, pairs) -> np.ndarray:
    """Distances of ``pairs`` (index pairs) by pinocchio.computeDistances, on a fresh model."""
    gm = robot.collision_model.copy()
    gm.removeAllCollisionPairs()
    for i, j in pairs:
        gm.addCollisionPair(pin.CollisionPair(int(i), int(j)))
    gd = gm.createData()
    pin.computeDistances(robot.model, robot.model.createData(), gm, gd, q)
    return np.array([r.min_distance for r in gd.distanceResults])


def srdf_pairs(robot: hqp.Robot, srdf: str) -> list[tuple[int, int]]:
    """The pairs to watch, selected here without hqp.collision (the independent check)."""
    disabled = {frozenset((e.get("link1"), e.get("link2")))
                for e in ET.parse(srdf).getroot().iter("disable_collisions")}
    objects = robot.collision_model.geometryObjects
    model = robot.model
    link = [robot.model.frames[o.parentFrame].name for o in objects]
    out = []
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            a, b = objects[i].parentJoint, objects[j].parentJoint
            if a == b or model.parents[a] == b or model.parents[b] == a:
                continue
            if frozenset((link[i], link[j])) in disabled:
                continue
            out.append((i, j))
    return out


def closest(robot: hqp.Robot, q: np.ndarray, pairs) -> float:
    return float(pinocchio_distances(robot, q, pairs).min())


# ----------------------------------------------------------------------- values
def test_pair_selection_excludes_same_adjacent_and_srdf(panda, srdf):
    """No pair on one joint or adjacent joints; the SRDF's disabled link pairs are gone; the
    selection equals one made independently from the SRDF's XML."""
    objects = panda.collision_model.geometryObjects
    every = collision.self_collision_pairs(panda)
    filtered = collision.self_collision_pairs(panda, srdf)
    assert set(filtered) < set(every) and len(filtered) > 100
    for i, j in every:
        a, b = objects[i].parentJoint, objects[j].parentJoint
        assert a != b and not collision.adjacent_joints(panda.model, a, b)
    assert filtered == srdf_pairs(panda, srdf)
    # the robot's own pair list is untouched
    assert len(panda.collision_model.collisionPairs) == 0
    with pytest.raises(hqp.errors.ModelError, match="does not exist"):
        collision.self_collision_pairs(panda, "/nonexistent.srdf")


@pytest.mark.parametrize("robot_name", ["panda", "ur5_collision"])
def test_distances_match_pinocchio(robot_name, request, rng):
    """Every watched pair's distance equals pinocchio.computeDistances' at 5 random
    configurations (to 2e-6 m: pinocchio's GJK stops at 1e-6; spheres and meshes exactly)."""
    robot = request.getfixturevalue(robot_name)
    task = hqp.make_task("self_collision", activation=np.inf)
    task.bind(robot)
    pairs = collision.self_collision_pairs(robot)
    objects = robot.collision_model.geometryObjects
    exact = np.array([all(type(objects[i].geometry).__name__ in ("Sphere", "BVHModelOBBRSS")
                          for i in p) for p in pairs])
    for _ in range(5):
        q = robot.random_configuration(rng, margin=0.05)
        robot.update(q)
        ours = task.distances()
        ref = pinocchio_distances(robot, q, pairs)
        assert ours.shape == ref.shape == (len(pairs),)
        np.testing.assert_allclose(ours, ref, atol=2e-6)
        np.testing.assert_allclose(ours[exact], ref[exact], atol=1e-9)
    i, j = pairs[0]
    d = hqp.make_task("distance", objects[i].name, objects[j].name, min_distance=0.02)
    d.bind(robot)
    assert d.compute(robot).error[0] == pytest.approx(ours[0] - 0.02, abs=1e-12)


@pytest.mark.parametrize("robot_name", ["panda", "ur5_collision"])
def test_distance_jacobian_against_finite_differences(robot_name, request, rng):
    """∂d/∂q from the witness points against central differences through pin.integrate, for
    pairs at least 1 cm apart (sphere pairs on the Panda, meshes on the UR5), 1e-6 relative."""
    robot = request.getfixturevalue(robot_name)
    objects = robot.collision_model.geometryObjects
    pairs = collision.self_collision_pairs(robot)
    if robot_name == "panda":
        pairs = [p for p in pairs if all(type(objects[i].geometry).__name__ == "Sphere"
                                         for i in p)]
    checked = 0
    for _ in range(4):
        q = robot.random_configuration(rng, margin=0.05)
        robot.update(q)
        for k in rng.choice(len(pairs), size=min(8, len(pairs)), replace=False):
            i, j = pairs[k]
            task = hqp.make_task("distance", objects[i].name, objects[j].name)
            task.bind(robot)
            robot.update(q)
            term = task.compute(robot)
            if term.error[0] < 0.01:
                continue
            J_fd = numeric_jacobian(robot, task, q)
            scale = max(1.0, float(np.abs(term.jacobian).max()))
            np.testing.assert_allclose(term.jacobian, J_fd, atol=1e-6 * scale, rtol=0)
            assert np.abs(term.jacobian).max() > 1e-3  # the pair does depend on q
            checked += 1
    assert checked >= 10


def test_geometry_placed_once_per_update(panda, srdf, monkeypatch):
    """One updateGeometryPlacements per step however many collision tasks; none without."""
    calls = []
    real = pin.updateGeometryPlacements

    def counting(*args):
        calls.append(len(args))
        return real(*args)

    monkeypatch.setattr(collision.pin, "updateGeometryPlacements", counting)
    objects = panda.collision_model.geometryObjects
    tasks = [hqp.make_task("self_collision", activation=0.05, srdf=srdf),
             hqp.make_task("distance", objects[1].name, objects[30].name),
             hqp.make_task("distance", objects[4].name, objects[33].name)]
    reach = hqp.make_task("translation", HAND, target=[0.3, 0.0, 0.5])
    # without the predicted-vs-achieved check and the holding, which evaluate the tasks
    # again at q ⊕ δq (one more robot update each, so one more placement)
    scheme = hqp.make_scheme("hqp", panda, [tasks, [reach]], linearity_ratio=None,
                             hold=False)
    q = READY.copy()
    per_step = []
    for _ in range(3):
        calls.clear()
        q = panda.integrate(q, scheme.step(q).dq)
        per_step.append(list(calls))
    # (model, data, geometry, geometry data): the shared update from the step's kinematics
    assert per_step == [[4], [4], [4]]
    calls.clear()
    plain = hqp.make_scheme("hqp", panda, [[reach]])
    plain.step(q)
    assert calls == []


# ------------------------------------------------------------- changing row set
def test_self_collision_rows_follow_the_pairs_within_activation(panda, srdf):
    """At the ready posture no pair is within 5 cm (0 rows); along a reach through the base
    pairs come within: rows are exactly the pairs pinocchio finds closer than activation, in
    the watched order, with errors d − min_distance."""
    task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                         srdf=srdf)
    task.bind(panda)
    pairs = srdf_pairs(panda, srdf)
    names = collision.pair_names(panda, pairs)
    panda.update(READY)
    assert task.dim == 0 and task.active_pairs == []
    term = task.compute(panda)
    assert term.error.shape == (0,) and term.jacobian.shape == (0, panda.nv)
    seen = {0}
    free = hqp.make_scheme("hqp", panda, [[hqp.make_task("translation", HAND,
                                                         target=[0.15, 0.0, 0.15])]])
    free.set_step_limits(max_joint_step=0.05)
    q = READY.copy()
    for step in range(60):  # a reach through the base, no collision constraint
        q = panda.integrate(q, free.step(q).dq)
        if step % 4:
            continue
        panda.update(q)
        ref = pinocchio_distances(panda, q, pairs)
        near = [names[k] for k in np.flatnonzero(ref < ACTIVATION)]
        assert task.active_pairs == near
        assert task.dim == len(near)
        term = task.compute(panda)
        np.testing.assert_allclose(term.error, ref[ref < ACTIVATION] - MIN_DISTANCE, atol=2e-6)
        assert np.all(term.lower == 0) and np.all(term.upper == np.inf)
        seen.add(task.dim)
    assert len(seen) >= 3  # the row count changed along the way


def _run(robot, stack, q, steps, pairs, executor="native"):
    scheme = hqp.make_scheme("hqp", robot, stack, executor=executor)
    scheme.set_step_limits(max_joint_step=JOINT_STEP)
    worst, dims = np.inf, []
    for _ in range(steps):
        res = scheme.step(q)
        assert res.status == "ok" and np.all(np.isfinite(res.dq))
        dims.append(tuple(lv.dim for lv in res.levels))
        q = robot.integrate(q, res.dq)
        assert np.all(robot.limit_violation(q) <= 1e-9)
        worst = min(worst, closest(robot, q, pairs))
    return q, worst, dims


REACHES = {"through the base": [0.15, 0.0, 0.15], "beside the shoulder": [0.0, 0.25, 0.3]}


@pytest.mark.parametrize("executor", ["native", "reference"])
@pytest.mark.parametrize("where", list(REACHES))
def test_hqp_keeps_self_collision_clearance_at_level_1(panda, srdf, where, executor):
    """Level 1 self_collision, level 2 a hand target inside the robot, level 3 posture: over
    200 steps no watched pair comes closer than min_distance − 1e-4 m (pinocchio's distances),
    the level's row count changes (0 at the start); without level 1 the reach collides."""
    pairs = srdf_pairs(panda, srdf)
    target = np.array(REACHES[where])

    def stack(with_collision):
        levels = [[hqp.make_task("translation", HAND, target=target)],
                  [hqp.make_task("posture", target=READY, gain=0.1)]]
        if with_collision:
            levels.insert(0, [hqp.make_task("self_collision", min_distance=MIN_DISTANCE,
                                            activation=ACTIVATION, srdf=srdf)])
        return levels

    _, worst, dims = _run(panda, stack(True), READY.copy(), 200, pairs, executor)
    assert worst >= MIN_DISTANCE - 1e-4
    rows = {d[0] for d in dims}
    assert dims[0][0] == 0 and len(rows) >= 3
    _, worst_free, _ = _run(panda, stack(False), READY.copy(), 200, pairs, executor)
    assert worst_free < MIN_DISTANCE - 0.005


def test_distance_constraint_at_level_1_and_level_2(panda):
    """The distance between a hand sphere and the base's sphere, ≥ 5 cm: at level 1 above a
    reach beside the base, and at level 2 under a level-1 task it does not conflict with (the
    first joint held), it stays ≥ min_distance − 1e-4 m over 150 steps (pinocchio), ends on
    its limit, and the reach still succeeds through the redundancy; without it the hand
    comes 5 cm too close."""
    gm = panda.collision_model
    names = ("panda_link0_1", "panda_hand_1")
    pair = [(gm.getGeometryId(names[0]), gm.getGeometryId(names[1]))]
    min_distance = 0.05
    target = np.array([0.1, 0.05, 0.1])

    def stack(level):
        dist = hqp.make_task("distance", *names, min_distance=min_distance)
        reach = hqp.make_task("translation", HAND, target=target)
        posture = hqp.make_task("posture", target=READY, gain=0.1)
        if level == 0:
            return [[reach], [posture]], reach
        if level == 1:
            return [[dist], [reach], [posture]], reach
        hold = hqp.make_task("posture", target=READY, joints=["panda_joint1"])
        return [[hold], [dist], [reach], [posture]], reach

    _, free, _ = _run(panda, stack(0)[0], READY.copy(), 150, pair)
    assert free < min_distance - 0.04
    for level in (1, 2):
        levels, reach = stack(level)
        q, worst, _ = _run(panda, levels, READY.copy(), 150, pair)
        final = pinocchio_distances(panda, q, pair)[0]
        assert worst >= min_distance - 1e-4, (level, worst)
        assert final <= min_distance + 1e-3, (level, final)  # on its limit
        panda.update(q)
        assert np.linalg.norm(reach.compute(panda).error) < 1e-4
        if level == 2:
            assert q[0] == READY[0]  # level 1 undisturbed


# ------------------------------------------------------------ empty levels
@pytest.mark.parametrize("executor", ["native", "reference"])
def test_a_level_without_rows_constrains_nothing(panda, srdf, executor):
    """self_collision with no pair near: alone in a level (0 rows) or sharing one with an
    equality task, the step equals the step of the stack without it; reports say dim 0."""
    reach = hqp.make_task("translation", HAND, target=[0.4, 0.1, 0.5])
    posture = hqp.make_task("posture", target=READY, gain=0.1)
    sc = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                       srdf=srdf)
    ref = hqp.make_scheme("hqp", panda, [[reach], [posture]], executor=executor).step(READY)
    alone = hqp.make_scheme("hqp", panda, [[sc], [reach], [posture]],
                            executor=executor).step(READY)
    assert alone.levels[0].dim == 0 and alone.problem.offsets[:2] == (0, 0)
    np.testing.assert_allclose(alone.dq, ref.dq, atol=1e-12)
    shared = hqp.make_scheme("hqp", panda, [[reach, sc], [posture]],
                             executor=executor).step(READY)
    assert shared.levels[0].dim == 3
    np.testing.assert_allclose(shared.dq, ref.dq, atol=1e-12)
    last = hqp.make_scheme("hqp", panda, [[sc, reach], [posture]],
                           executor=executor).step(READY)
    np.testing.assert_allclose(last.dq, ref.dq, atol=1e-12)
    assert isinstance(alone.summary(), str)  # the report renders a level of 0 rows


def test_warm_start_and_layout_survive_row_changes(panda, srdf):
    """Steps whose level-1 row count goes 0 → n → m on one scheme match cold-started steps
    of fresh schemes at the same configurations (the warm start and the cached layout do not
    depend on the row count)."""
    sc = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                       srdf=srdf)
    reach = hqp.make_task("translation", HAND, target=np.array([0.15, 0.0, 0.15]))
    stack = [[sc], [reach]]
    scheme = hqp.make_scheme("hqp", panda, stack)
    scheme.set_step_limits(max_joint_step=JOINT_STEP)
    q = READY.copy()
    dims = []
    for _ in range(40):
        res = scheme.step(q)
        dims.append(res.levels[0].dim)
        fresh = hqp.make_scheme("hqp", panda, stack)
        fresh.set_step_limits(max_joint_step=JOINT_STEP)
        cold = fresh.step(q)
        np.testing.assert_allclose(res.dq, cold.dq, atol=1e-8)
        assert res.problem.offsets[1] == res.levels[0].dim
        assert scheme._layout.dims == (res.levels[0].dim, 3)  # the kept layout follows
        q = panda.integrate(q, res.dq)
    assert dims[0] == 0 and len(set(dims)) >= 3


# ------------------------------------------------------------ errors, pickling
def test_analytic_schemes_refuse_collision_tasks(panda, srdf):
    """stack and global refuse distance and self_collision when built (even with 0 rows)."""
    for task in (hqp.make_task("self_collision", srdf=srdf),
                 hqp.make_task("distance", "panda_link0_2", "panda_hand_0")):
        for name in ("stack", "global"):
            with pytest.raises(hqp.errors.UnsupportedTaskError, match="inequality.*'hqp'"):
                hqp.make_scheme(name, panda, [[task]])


def test_bad_definitions_are_refused(panda, manikin):
    """Unknown geometry names, a robot without geometry, bad numbers: HqpErrors saying why."""
    with pytest.raises(collision.GeometryNotFound, match="panda_hand_0"):
        hqp.make_scheme("hqp", panda, [[hqp.make_task("distance", "panda_hand_O",
                                                      "panda_link0_2")]])
    assert issubclass(collision.GeometryNotFound, hqp.errors.HqpError)
    with pytest.raises(hqp.errors.ModelError, match="collision geometry.*package_dirs"):
        hqp.make_scheme("hqp", manikin, [[hqp.make_task("self_collision")]])
    with pytest.raises(hqp.errors.TaskDefinitionError, match="activation"):
        hqp.make_task("self_collision", min_distance=0.05, activation=0.02)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="two different"):
        hqp.make_task("distance", "a", "a")
    with pytest.raises(hqp.errors.TaskDefinitionError, match="finite"):
        hqp.make_task("distance", "a", "b", min_distance=np.nan)
    with pytest.raises(hqp.errors.ModelError, match="GeometryModel"):
        hqp.Robot(panda.model, geometry="not a model")


def test_collision_robot_and_tasks_pickle_and_copy(panda, srdf):
    """A robot with geometry and a stack of collision tasks survive pickle and copy: equal
    errors and Jacobians after the round trip."""
    objects = panda.collision_model.geometryObjects
    spheres = [p for p in collision.self_collision_pairs(panda, srdf)
               if all(type(objects[i].geometry).__name__ == "Sphere" for i in p)]
    # sphere pairs: closed-form distances (GJK's witness points on cylinders move with its
    # warm start, which a new robot does not share)
    sc = hqp.make_task("self_collision", activation=np.inf,
                       pairs=collision.pair_names(panda, spheres))
    d = hqp.make_task("distance", "panda_link0_2", "panda_hand_1")
    stack = hqp.Stack([[sc, d]])
    hqp.make_scheme("hqp", panda, stack).step(READY)
    robot2, stack2 = pickle.loads(pickle.dumps((panda, stack)))
    clone = panda.copy()
    assert (robot2.collision_model.ngeoms == panda.collision_model.ngeoms
            == clone.collision_model.ngeoms)
    q = panda.random_configuration(np.random.default_rng(3), margin=0.1)
    panda.update(q)
    robot2.update(q)
    for a, b in zip(stack.tasks, stack2.tasks, strict=True):
        b.bind(robot2)
        ta, tb = a.evaluate(panda), b.evaluate(robot2)
        np.testing.assert_allclose(ta.error, tb.error, atol=1e-12, rtol=0)
        np.testing.assert_allclose(ta.jacobian, tb.jacobian, atol=1e-12, rtol=0)


def test_locked_joints_keep_their_geometry(panda):
    """from_urdf(..., locked_joints, package_dirs): every geometry is kept, re-attached to the
    reduced model, and a finger–base distance equals the full robot's with the fingers at the
    reference configuration."""
    path = example_robot_urdf("panda_description/urdf/panda_collision.urdf")
    share = path.split("/example-robot-data/")[0]
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    reduced = hqp.Robot.from_urdf(path, locked_joints=fingers, package_dirs=[share],
                                  reference=np.concatenate([READY[:7], [0.03, 0.03]]))
    assert reduced.nq == 7 and reduced.collision_model.ngeoms == panda.collision_model.ngeoms
    q_full = np.concatenate([READY[:7], [0.03, 0.03]])
    for robot, q in ((panda, q_full), (reduced, READY[:7])):
        task = hqp.make_task("distance", "panda_leftfinger_1", "panda_link0_1")
        task.bind(robot)
        robot.update(q)
        robot_d = task.compute(robot).error[0]
        if robot is panda:
            full_d = robot_d
    assert robot_d == pytest.approx(full_d, abs=1e-9)
    meshes = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")  # its meshes not found
    with pytest.raises(hqp.errors.ModelError, match="package_dirs"):
        hqp.Robot.from_urdf(meshes, package_dirs=["/nonexistent"])


def test_a_pair_watched_both_ways_round(panda):
    """distance(a, b) and distance(b, a) on one robot: equal distances, opposite normals,
    equal Jacobians (the working model stores the pair once)."""
    ab = hqp.make_task("distance", "panda_link0_1", "panda_hand_1")
    ba = hqp.make_task("distance", "panda_hand_1", "panda_link0_1")
    scheme = hqp.make_scheme("hqp", panda, [[ab, ba]])
    res = scheme.step(READY)
    assert res.problem.errors[0] == res.problem.errors[1]
    np.testing.assert_array_equal(res.problem.J[0], res.problem.J[1])
    np.testing.assert_array_equal(ab.witness.normal, -ba.witness.normal)
    np.testing.assert_array_equal(ab.witness.point1, ba.witness.point2)


def test_contract_on_a_floating_base(rng):
    """distance and self_collision on a free-flyer Panda (primitive shapes): the contract's
    finite differences go through pin.integrate on SE(3) × Rⁿ, and the base columns vanish
    (moving the whole robot changes none of its own distances)."""
    path = example_robot_urdf("panda_description/urdf/panda_collision.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    share = path.split("/example-robot-data/")[0]
    robot = hqp.Robot.from_urdf(path, floating_base=True, package_dirs=[share])
    assert robot.floating_base and robot.collision_model is not None
    for name in ("distance", "self_collision"):
        report = check_task(hqp.plugins.get("task", name), robot, rng=rng, configurations=6,
                            inequality_target=True)
        assert "jacobian" in report.passed, name
    task = hqp.plugins.get("task", "self_collision").example(robot, rng)
    task.bind(robot)
    for _ in range(3):
        robot.update(robot.random_configuration(rng))
        J = task.compute(robot).jacobian
        if J.size:
            assert np.abs(J[:, :6]).max() < 1e-9


# ------------------------------------------------- witness Jacobians, broad phase
@pytest.fixture(scope="module")
def talos():
    """Talos standing on a free-flyer, convex-hull collision geometry, and its SRDF."""
    path = example_robot_urdf("talos_data/robots/talos_reduced.urdf")
    srdf = example_robot_urdf("talos_data/srdf/talos.srdf")
    if path is None or srdf is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    return robot, np.array(robot.model.referenceConfigurations["half_sitting"]), srdf


def point_lever(robot: hqp.Robot, joint: int, point: np.ndarray) -> float:
    """Smallest speed [m per unit joint velocity] of a world point fixed to ``joint`` over the
    joint's own dofs at the robot's update: 0 on a revolute joint's axis."""
    if joint == 0:
        return np.inf
    jm = robot.model.joints[joint]
    J6 = pin.getJointJacobian(robot.model, robot.data, joint, pin.LOCAL_WORLD_ALIGNED)
    cols = J6[:, jm.idx_v:jm.idx_v + jm.nv]
    r = point - robot.data.oMi[joint].translation
    return float(np.linalg.norm(cols[:3] + np.cross(cols[3:].T, r).T, axis=0).min())


def off_axis_pairs(robot, q, pairs, rng, wanted, min_distance=0.02, min_lever=0.02):
    """Up to ``wanted`` pairs (index pairs, random order, either orientation) at least
    ``min_distance`` apart at ``q`` whose two witness points are at least ``min_lever`` off
    their joints' axes (a point on a joint's axis does not move with it)."""
    objects = robot.collision_model.geometryObjects
    distances = pinocchio_distances(robot, q, pairs)
    robot.update(q)
    out = []
    for k in rng.permutation(len(pairs)):
        if distances[k] < min_distance:
            continue
        i, j = pairs[k]
        if rng.random() < 0.5:
            i, j = j, i  # the pair stored the other way round
        task = hqp.make_task("distance", objects[i].name, objects[j].name)
        task.bind(robot)
        w = task._witness(robot)
        if min(point_lever(robot, objects[i].parentJoint, w.point1),
               point_lever(robot, objects[j].parentJoint, w.point2)) >= min_lever:
            out.append((i, j))
        if len(out) == wanted:
            break
    return out


def _exchanged_joints(original):
    """The two geometries' joints exchanged (the points and the normal kept). Swapping the
    witness points alone is no slip: they differ along n, and nᵀ J(w) is constant along n."""
    def jacobian(robot, joint1, joint2, witness, out=None, _cache=None):
        return original(robot, joint2, joint1, witness, out, _cache)
    return jacobian


def _lever_sign(original):
    """r = origin − w instead of w − origin: the witness mirrored about each joint's origin."""
    def jacobian(robot, joint1, joint2, witness, out=None, _cache=None):
        row = np.zeros(robot.nv)
        for joint, point, sign in ((joint2, witness.point2, 1.0), (joint1, witness.point1, -1.0)):
            if joint:
                mirrored = 2 * robot.data.oMi[joint].translation - point
                row += sign * witness.normal @ collision.point_jacobian(robot, joint, mirrored)
        if out is not None:
            out[:] = row
            return out
        return row
    return jacobian


def _unflipped(robot_pairset_witness):
    def witness(self, robot, k):
        ws = self._ready(robot)
        ws.compute(self._rows[k:k + 1])
        return collision._witness(ws.data.distanceResults[int(self._rows[k])])
    return witness


MUTANTS = {"joints exchanged": ("distance_jacobian", _exchanged_joints),
           "lever sign": ("distance_jacobian", _lever_sign),
           "pair orientation ignored": ("witness", _unflipped)}


def _jacobian_errors(robot, q, pairs) -> list[float]:
    objects = robot.collision_model.geometryObjects
    errors = []
    for i, j in pairs:
        task = hqp.make_task("distance", objects[i].name, objects[j].name)
        task.bind(robot)
        robot.update(q)
        J = task.compute(robot).jacobian
        J_fd = numeric_jacobian(robot, task, q)
        errors.append(float(np.abs(J - J_fd).max() / max(1.0, np.abs(J_fd).max())))
    return errors


@pytest.mark.parametrize("robot_name", ["panda", "talos"])
@pytest.mark.parametrize("mutant", [None, *MUTANTS])
def test_distance_jacobian_fails_when_the_witness_jacobian_is_wrong(robot_name, mutant,
                                                                     request, monkeypatch):
    """Six pairs per robot (Panda spheres; Talos convex hulls and boxes on a free-flyer),
    stored either way round, with both witness points at least 2 cm off their joints' axes:
    ∂d/∂q equals central differences (1e-6 relative), and each of three slips — the lever
    arm's sign (the one a witness point on a joint axis hides), the two joints exchanged,
    the pair's stored orientation ignored — breaks it on most of them."""
    rng = np.random.default_rng(17)
    if robot_name == "talos":
        robot, q0, srdf = request.getfixturevalue("talos")
        objects = robot.collision_model.geometryObjects
        # hulls and boxes: GJK's witness points on cylinders move with its tolerance
        pairs = [p for p in collision.self_collision_pairs(robot, srdf)
                 if all(type(objects[i].geometry).__name__ != "Cylinder" for i in p)]
        q = q0.copy()
        q[7:] += rng.uniform(-0.2, 0.2, robot.nv - 6)
        q = np.clip(q, robot.lower, robot.upper)
    else:
        robot = request.getfixturevalue("panda")
        objects = robot.collision_model.geometryObjects
        pairs = [p for p in collision.self_collision_pairs(robot)
                 if all(type(objects[i].geometry).__name__ == "Sphere" for i in p)]
        q = robot.random_configuration(rng, margin=0.05)
    chosen = off_axis_pairs(robot, q, pairs, rng, wanted=6)
    assert len(chosen) == 6
    assert any(i > j for i, j in chosen) and any(i < j for i, j in chosen)
    if mutant is None:
        assert max(_jacobian_errors(robot, q, chosen)) < 1e-6
        return
    where, make = MUTANTS[mutant]
    if where == "witness":
        monkeypatch.setattr(collision.PairSet, "witness", make(collision.PairSet.witness))
    else:
        monkeypatch.setattr(collision, "distance_jacobian", make(collision.distance_jacobian))
    errors = _jacobian_errors(robot, q, chosen)
    wrong = sum(e > 1e-3 for e in errors)
    if mutant == "pair orientation ignored":
        flipped = sum(i > j for i, j in chosen)
        assert wrong == flipped, errors  # the pairs stored as given are unaffected
    else:
        assert wrong >= 5, errors


def test_broad_phase_keeps_exactly_the_pairs_within_activation(talos):
    """Standing Talos, 883 SRDF pairs on convex hulls, 20 perturbed postures: the rows are
    exactly the pairs pinocchio.computeDistances finds closer than activation, their errors
    its distances (2e-6 m), and coal is asked for a small part of the pairs."""
    robot, q0, srdf = talos
    task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                         srdf=srdf)
    task.bind(robot)
    pairs = collision.self_collision_pairs(robot, srdf)
    names = collision.pair_names(robot, pairs)
    assert len(pairs) > 800
    rng = np.random.default_rng(3)
    computed, rows = [], 0
    assert task._native is not None  # the broad phase that runs is the C++ one
    for _ in range(20):
        q = q0.copy()
        q[7:] += rng.uniform(-0.3, 0.3, robot.nv - 6)
        q = np.clip(q, robot.lower, robot.upper)
        robot.update(q)
        term = task.compute(robot)
        computed.append(task._coal_pairs)
        ref = pinocchio_distances(robot, q, pairs)
        near = np.flatnonzero(ref < ACTIVATION)
        assert task.active_pairs == [names[k] for k in near]
        np.testing.assert_allclose(term.error, ref[near] - MIN_DISTANCE, atol=2e-6)
        rows += len(near)
        np.testing.assert_allclose(task.distances(), ref, atol=2e-6)  # every pair, on demand
    assert rows > 20  # the postures do bring pairs within activation
    assert max(computed) < 0.25 * len(pairs)


def test_collision_shapes_option(tmp_path):
    """from_urdf loads convex hulls by default and the meshes with collision='mesh'; a hull
    distance is a lower bound of the mesh distance; the option survives pickling; a bad value
    is an InvalidInputError."""
    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    hulls = hqp.Robot.from_urdf(path)
    meshes = hqp.Robot.from_urdf(path, collision="mesh")
    kinds = {type(o.geometry).__name__ for o in hulls.collision_model.geometryObjects}
    assert "BVHModelOBBRSS" not in kinds and "Convex" in kinds
    assert "Convex" not in {type(o.geometry).__name__
                            for o in meshes.collision_model.geometryObjects}
    pairs = collision.self_collision_pairs(hulls)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = hulls.random_configuration(rng, margin=0.05)
        d_hull = pinocchio_distances(hulls, q, pairs)
        d_mesh = pinocchio_distances(meshes, q, pairs)
        assert np.all(d_hull <= d_mesh + 1e-9)
    again = pickle.loads(pickle.dumps(meshes))
    assert "Convex" not in {type(o.geometry).__name__
                            for o in again.collision_model.geometryObjects}
    copied = hulls.copy()
    assert "BVHModelOBBRSS" not in {type(o.geometry).__name__
                                    for o in copied.collision_model.geometryObjects}
    with pytest.raises(hqp.errors.InvalidInputError, match="convex"):
        hqp.Robot.from_urdf(path, collision="hull")


@pytest.fixture(scope="module")
def romeo():
    """Romeo (small) standing on a free-flyer, convex-hull collision geometry, and its SRDF."""
    path = example_robot_urdf("romeo_description/urdf/romeo_small.urdf")
    srdf = example_robot_urdf("romeo_description/srdf/romeo_small.srdf")
    if path is None or srdf is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    return robot, np.array(robot.model.referenceConfigurations["half_sitting"]), srdf


def tight_distances(robot: hqp.Robot, q: np.ndarray, pairs) -> np.ndarray:
    """:func:`pinocchio_distances` with GJK's tolerance at hqp's (pinocchio's default 1e-6 m
    leaves the hull distances noisy at 1e-7 m)."""
    gm = robot.collision_model.copy()
    gm.removeAllCollisionPairs()
    for i, j in pairs:
        gm.addCollisionPair(pin.CollisionPair(int(i), int(j)))
    gd = gm.createData()
    for request in gd.distanceRequests:
        request.gjk_tolerance = collision.GJK_TOLERANCE
    pin.computeDistances(robot.model, robot.model.createData(), gm, gd, q)
    return np.array([r.min_distance for r in gd.distanceResults])


def _walk(robot, q0, rng, steps):
    """Configurations along a random walk from ``q0``: mostly small steps (the broad phase's
    bound from the last distance), a few jumps (its bound from the spheres); base included."""
    q = q0.copy()
    for k in range(steps):
        scale = 0.3 if k % 7 == 6 else rng.choice([1e-4, 0.01, 0.05])
        q = robot.integrate(q, rng.normal(scale=scale, size=robot.nv))
        q = np.clip(q, robot.lower, robot.upper)
        q[3:7] /= np.linalg.norm(q[3:7])
        yield q


@pytest.mark.parametrize("name", ["talos", "romeo"])
def test_broad_phase_skips_only_pairs_beyond_activation(name, request):
    """Two standing humanoids, every SRDF pair, 40 configurations of a random walk: every
    lower bound the broad phase uses is below the pair's distance by pinocchio on fresh data,
    the rows are exactly the pairs closer than activation, their errors those distances
    (1e-6 m: GJK/EPA on hulls from another warm start), and their Jacobians the one-pair
    ``distance_jacobian`` of the same witnesses (1e-12)."""
    robot, q0, srdf = request.getfixturevalue(name)
    task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                         srdf=srdf)
    task.bind(robot)
    task._native = None  # the Python path (a different coal, meshes); tests/test_native_collision
    pairs = collision.self_collision_pairs(robot, srdf)
    names = collision.pair_names(robot, pairs)
    ws = collision._workspace(robot)
    rows_of = np.array([ws.index[p] for p in pairs])
    rng = np.random.default_rng(11)
    rows = skipped = 0
    for q in _walk(robot, q0, rng, 40):
        robot.update(q)
        ref = tight_distances(robot, q, pairs)
        ws.refresh(robot)
        bounds = ws.lower_bounds(rows_of)
        assert np.all(bounds <= ref), (bounds - ref).max()
        skipped += int(np.sum(bounds >= ACTIVATION))
        term = task.compute(robot)
        near = np.flatnonzero(ref < ACTIVATION)
        assert task.active_pairs == [names[k] for k in near]
        np.testing.assert_allclose(term.error, ref[near] - MIN_DISTANCE, rtol=0, atol=1e-6)
        for row, k in enumerate(near):
            w = task._set.witness(robot, k)
            assert w.distance - MIN_DISTANCE == term.error[row]
            one = collision.distance_jacobian(robot, *map(int, task._joints[k]), w)
            np.testing.assert_allclose(term.jacobian[row], one, rtol=0, atol=1e-12)
        rows += len(near)
    assert rows > 40  # the walk brings pairs within activation
    assert skipped > 0.7 * 40 * len(pairs)  # and most pairs never reach coal


def _robot_and_srdf(name, request):
    """(robot, start configuration, SRDF) of a humanoid fixture or the Panda."""
    if name == "panda":
        return request.getfixturevalue("panda"), READY.copy(), request.getfixturevalue("srdf")
    return request.getfixturevalue(name)


def _random_walk(robot, q0, rng, steps):
    """A walk from ``q0`` for any robot: small steps (the carried bound decides), a jump
    every fifth (the spheres decide: 0.3 rad on a free-flyer, a random configuration of
    an arm), kept inside the joint limits; a free-flyer's quaternion kept unit."""
    free_flyer = robot.model.joints[1].shortname() == "JointModelFreeFlyer"
    q = q0.copy()
    for k in range(steps):
        if k % 5 == 4 and not free_flyer:
            q = robot.random_configuration(rng, margin=0.05)
            yield q
            continue
        scale = 0.3 if k % 5 == 4 else rng.choice([1e-3, 0.02])
        q = np.clip(robot.integrate(q, rng.normal(scale=scale, size=robot.nv)),
                    robot.lower, robot.upper)
        if free_flyer:
            q[3:7] /= np.linalg.norm(q[3:7])
        yield q


@pytest.mark.parametrize("name", ["talos", "romeo", "panda"])
def test_rows_equal_the_one_pair_path_from_coal_results(name, request):
    """Two humanoids (convex hulls, free-flyer) and the Panda (spheres, cylinders), every SRDF
    pair, 30 configurations of a walk with jumps (activation 5 cm; 15 cm on the Panda, whose
    random postures seldom come closer): the rows are exactly the pairs the fresh
    distances put within activation, and each row equals what the one-pair path makes of
    coal's own result for that pair (read from pinocchio's GeometryData, not from hqp's
    arrays; turned into a Witness, reported from i to j, its row by ``distance_jacobian``
    with one ``getJointJacobian`` per joint) to 1e-12."""
    robot, q0, srdf = _robot_and_srdf(name, request)
    activation = 0.15 if name == "panda" else ACTIVATION
    task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=activation,
                         srdf=srdf)
    task.bind(robot)
    task._native = None  # the Python path (a different coal, meshes); tests/test_native_collision
    pairs = collision.self_collision_pairs(robot, srdf)
    names = collision.pair_names(robot, pairs)
    objects = robot.collision_model.geometryObjects
    ws = collision._workspace(robot)
    rng = np.random.default_rng(5)
    rows = 0
    for q in _random_walk(robot, q0, rng, 30):
        robot.update(q)
        term = task.compute(robot)
        near = np.flatnonzero(tight_distances(robot, q, pairs) < activation)
        assert task.active_pairs == [names[k] for k in near]
        for row, k in enumerate(near):
            i, j = pairs[k]
            stored = ws.index[(i, j)]
            w = collision._witness(ws.data.distanceResults[stored])
            if (int(ws.first[stored]), int(ws.second[stored])) != (i, j):
                w = collision.Witness(w.distance, w.point2, w.point1, -w.normal)
            assert term.error[row] == w.distance - MIN_DISTANCE
            one = collision.distance_jacobian(robot, objects[i].parentJoint,
                                              objects[j].parentJoint, w)
            np.testing.assert_allclose(term.jacobian[row], one, rtol=0, atol=1e-12)
        rows += len(near)
    assert rows > 30  # the walk brings pairs within activation


@pytest.mark.parametrize("path", ["native", "python"])
def test_an_update_at_the_same_q_reuses_the_evaluation(talos, monkeypatch, path):
    """Talos: a second ``robot.update`` at a bitwise-equal q (a copy) places no geometry,
    asks coal for nothing and gives the same rows; a different q does both again. On the
    C++ path one call evaluates everything; on the Python path it is one placement and
    one ``computeDistances``."""
    robot, q0, srdf = talos
    task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                         srdf=srdf)
    task.bind(robot)
    calls = {"placements": 0, "distances": 0}
    if path == "python":
        task._native = None
        place, distances = pin.updateGeometryPlacements, pin.computeDistances

        def counting_place(*args):
            calls["placements"] += 1
            return place(*args)

        def counting_distances(*args):
            calls["distances"] += 1
            return distances(*args)

        monkeypatch.setattr(collision.pin, "updateGeometryPlacements", counting_place)
        monkeypatch.setattr(collision.pin, "computeDistances", counting_distances)
    else:
        native = task._native

        class Counting:
            def evaluate(self, q, activation):
                calls["placements"] += 1
                calls["distances"] += 1
                return native.evaluate(q, activation)

        task._native = Counting()
    q = q0.copy()
    q[7:] += np.random.default_rng(2).uniform(-0.2, 0.2, robot.nv - 6)
    robot.update(q)
    first = task.compute(robot)
    assert calls["placements"] == 1 and calls["distances"] >= 1
    assert first.error.size > 0  # the posture brings pairs within activation
    before = dict(calls)
    robot.update(q.copy())
    again = task.compute(robot)
    assert calls == before
    np.testing.assert_array_equal(again.error, first.error)
    np.testing.assert_array_equal(again.jacobian, first.jacobian)
    moved = q.copy()
    moved[7:] += 1e-3
    robot.update(moved)
    task.compute(robot)
    assert calls["placements"] == before["placements"] + 1
    assert calls["distances"] == before["distances"] + 1


def test_linearity_check_does_not_evaluate_inequality_tasks(panda, srdf):
    """Large default steps (the check runs at q ⊕ δq): on the pipeline (a timer keeps the
    scheme on it; the fused step's check leaves the pairs out the same way), the
    self_collision rows are computed for the assemble and the holding, never inside the
    check, and the check still runs and evaluates the equality tasks there."""
    collision_task = hqp.make_task("self_collision", min_distance=MIN_DISTANCE,
                                   activation=ACTIVATION, srdf=srdf)
    hand = hqp.make_task("translation", HAND, target=np.array(REACHES["beside the shoulder"]))
    scheme = hqp.make_scheme("hqp", panda, [[collision_task], [hand],
                                            [hqp.make_task("posture", target=READY,
                                                           gain=0.1)]])
    scheme.timer = hqp.StepTimer()
    inside, calls = [False], {"check": 0, "collision in check": 0, "hand in check": 0,
                              "collision": 0, "hand": 0}
    check = scheme._disagreeing_level

    def counted_check(*args):
        inside[0] = True
        calls["check"] += 1
        try:
            return check(*args)
        finally:
            inside[0] = False

    def counting(task, key):
        method = task.compute_into

        def compute_into(*args):
            calls[key + (" in check" if inside[0] else "")] += 1
            return method(*args)
        return compute_into

    scheme._disagreeing_level = counted_check
    collision_task.compute_into = counting(collision_task, "collision")
    hand.compute_into = counting(hand, "hand")
    q = READY.copy()
    for _ in range(5):
        q = panda.integrate(q, scheme.step(q).dq)
    assert calls["check"] >= 3 and calls["hand in check"] == calls["check"]
    assert calls["collision in check"] == 0 and calls["collision"] >= 5
