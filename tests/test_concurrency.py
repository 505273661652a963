"""Threads and processes: one scheme per thread is exact, a shared one is refused; pickling."""

from __future__ import annotations

import concurrent.futures
import copy
import pickle
import sys
import threading

import numpy as np
import pytest

import hqp
import hqp.human
from hqp.errors import ConcurrentUseError
from hqp.robot import example_robot_urdf

STEPS = 150


def manikin_tasks(robot, q, inequality=True):
    """The paper's tasks plus a posture and, for hqp, a half-space, toward reachable targets."""
    palm = robot.frame_pose(q, "right_palm")
    target = palm.translation + np.array([0.12, 0.1, 0.1])
    tasks = [
        [hqp.make_task("translation", "right_palm", target=target, gain=0.3)],
        [hqp.make_task("orientation", "right_hand", target=palm.rotation, gain=0.3)],
        [hqp.make_task("gaze", "head", target=target, gain=0.3)],
        [hqp.make_task("posture", target=q, gain=0.1)],
    ]
    if inequality:
        # The hand kept above a plane it must approach: an active inequality.
        plane = palm.translation + np.array([0.0, 0.0, 0.05])
        tasks.insert(0, [hqp.make_task("half_space", "right_palm", normal=[0.0, 0.0, 1.0],
                                       point=plane)])
    return tasks


def build(name, robot=None):
    """A scheme of ``name`` on its own manikin (or on ``robot``) and its start q."""
    robot = hqp.human.manikin() if robot is None else robot
    q = hqp.human.rest_configuration(robot)
    return hqp.make_scheme(name, robot, manikin_tasks(robot, q, name == "hqp")), q


def trajectory(scheme, q, steps=STEPS):
    """The closed-loop steps dq (steps, nv) from q."""
    out = []
    for _ in range(steps):
        dq = scheme.step(q).dq
        out.append(dq)
        q = scheme.robot.integrate(q, dq)
    return np.array(out)


@pytest.fixture
def fast_switching():
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        yield
    finally:
        sys.setswitchinterval(old)


# ------------------------------------------------------------------- threads
@pytest.mark.parametrize("name", ["stack", "hqp"])
def test_one_scheme_per_thread_is_bit_for_bit(name, fast_switching):
    """Two threads, each with its own robot and scheme: every step equals the reference."""
    scheme, q0 = build(name)
    reference = trajectory(scheme, q0)
    results: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []

    def run(i):
        try:
            s, q = build(name)
            results[i] = trajectory(s, q)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for i in range(2):
        np.testing.assert_array_equal(results[i], reference)


def test_robot_copy_gives_independent_threads(fast_switching):
    """robot.copy() per thread: same steps, bit for bit, as the original robot alone."""
    robot = hqp.human.manikin()
    scheme, q0 = build("stack", robot)
    reference = trajectory(scheme, q0)
    copies = [robot.copy() for _ in range(2)]
    assert all(c.data is not robot.data and c.model == robot.model for c in copies)
    results = {}

    def run(i):
        s, q = build("stack", copies[i])
        results[i] = trajectory(s, q)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        np.testing.assert_array_equal(results[i], reference)


@pytest.mark.parametrize("name", ["stack", "global", "hqp"])
def test_shared_scheme_is_refused_never_wrong(name, fast_switching):
    """One scheme stepped from two threads: each step equals the reference or raises.

    The configurations are fixed (open loop); the warm-start-free schemes
    must match bit for bit, hqp (whose warm start the other thread moved) to
    its active-set tolerance — the unguarded scheme was off by up to 1.5 rad.
    """
    scheme, q0 = build(name)
    rng = np.random.default_rng(11)
    qs = [q0 + rng.uniform(-0.05, 0.05, q0.shape) for _ in range(300)]
    reference = [build(name)[0].step(q).dq for q in qs]
    outcome = {"ok": 0, "refused": 0, "wrong": [], "other": []}
    lock = threading.Lock()

    def run(order):
        for i in order:
            try:
                dq = scheme.step(qs[i]).dq
            except ConcurrentUseError:
                with lock:
                    outcome["refused"] += 1
                continue
            except Exception as exc:  # noqa: BLE001 - a spurious failure is a bug
                with lock:
                    outcome["other"].append(repr(exc))
                continue
            exact = np.array_equal(dq, reference[i])
            close = np.allclose(dq, reference[i], rtol=0.0, atol=1e-9)
            with lock:
                if exact or (name == "hqp" and close):
                    outcome["ok"] += 1
                else:
                    outcome["wrong"].append((i, float(np.abs(dq - reference[i]).max())))

    orders = [range(len(qs)), range(len(qs) - 1, -1, -1)]
    threads = [threading.Thread(target=run, args=(o,)) for o in orders]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcome["wrong"] == [] and outcome["other"] == []
    assert outcome["ok"] + outcome["refused"] == 2 * len(qs)
    # The holder of the guard always finishes its step: refusals never stop both threads.
    assert outcome["ok"] > 0


class _Blocking(hqp.Task):
    """A one-row task whose evaluation waits for an event (holds a step open)."""

    name = "blocking"

    def __init__(self):
        super().__init__()
        self.entered = threading.Event()
        self.release = threading.Event()

    @property
    def dim(self):
        return 1

    def compute(self, robot):
        self.entered.set()
        assert self.release.wait(30.0)
        J = np.zeros((1, robot.nv))
        J[0, 0] = 1.0
        return hqp.TaskTerm(np.zeros(1), J)


def _while_stepping(scheme, q, action):
    """Run ``action()`` in this thread while ``scheme.step(q)`` is inside another thread."""
    blocker = next(t for t in scheme.stack.tasks if isinstance(t, _Blocking))
    blocker.entered.clear()
    blocker.release.clear()
    worker = threading.Thread(target=scheme.step, args=(q,))
    worker.start()
    try:
        assert blocker.entered.wait(30.0)
        return action()
    finally:
        blocker.release.set()
        worker.join()


def test_each_shared_object_is_detected(manikin):
    """Scheme, robot, task and back-end instance in use by another thread: refused, named."""
    robot = manikin.copy()
    q = hqp.human.rest_configuration(robot)
    blocker = _Blocking()
    posture = hqp.make_task("posture", target=q)
    backend = hqp.make_backend("daqp")
    scheme = hqp.make_scheme("hqp", robot, [[blocker], [posture]], backend=backend)

    with pytest.raises(ConcurrentUseError, match="scheme .* in use in another thread"):
        _while_stepping(scheme, q, lambda: scheme.step(q))
    other = hqp.make_scheme("stack", robot, [[hqp.make_task("posture", target=q)]])
    with pytest.raises(ConcurrentUseError, match=r"robot .*robot\.copy\(\)"):
        _while_stepping(scheme, q, lambda: other.step(q))
    with pytest.raises(ConcurrentUseError, match="robot"):
        _while_stepping(scheme, q, lambda: robot.update(q))
    sharing_task = hqp.make_scheme("stack", robot.copy(), [[posture]])
    with pytest.raises(ConcurrentUseError, match="task") as info:
        _while_stepping(scheme, q, lambda: sharing_task.step(q))
    assert "posture" in info.value.obj.lower()
    sharing_backend = hqp.make_scheme("hqp", robot.copy(), [[hqp.make_task("posture", target=q)]],
                                      backend=backend)
    with pytest.raises(ConcurrentUseError, match="QP back-end"):
        _while_stepping(scheme, q, lambda: sharing_backend.step(q))
    assert isinstance(ConcurrentUseError("x"), hqp.errors.HqpError)
    # Released after each step: the same objects serve one thread in turn.
    blocker.release.set()
    for s in (scheme, other, sharing_task, sharing_backend):
        assert np.all(np.isfinite(s.step(q).dq))


def test_refused_step_leaves_nothing_held(manikin):
    """A refusal takes no guard: the holder's step and later steps all succeed."""
    robot = manikin.copy()
    q = hqp.human.rest_configuration(robot)
    blocker = _Blocking()
    scheme = hqp.make_scheme("stack", robot, [[blocker]])
    plain = hqp.make_scheme("stack", robot.copy(), [[hqp.make_task("posture", target=q)]])
    # ``plain`` takes its scheme, robot and task guards, then fails on none: it runs.
    assert np.all(np.isfinite(_while_stepping(scheme, q, lambda: plain.step(q)).dq))
    blocker.release.set()
    assert np.all(np.isfinite(scheme.step(q).dq))


# ----------------------------------------------------------------- processes
def _robots():
    robots = {"manikin": hqp.human.manikin()}
    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if path is not None:
        robots["ur5"] = hqp.Robot.from_urdf(path)
    robots["locked"] = hqp.Robot.from_urdf_string(
        hqp.human.manikin_urdf(), locked_joints=["right_elbow_flexion", "lumbar_rotation"])
    return robots


@pytest.mark.parametrize("which", ["manikin", "ur5", "locked"])
def test_robot_pickles_into_a_working_robot(which):
    robots = _robots()
    if which not in robots:
        pytest.skip("example-robot-data is not installed")
    robot = robots[which]
    q = robot.random_configuration(np.random.default_rng(3), margin=0.1)
    robot.update(q)
    clone = pickle.loads(pickle.dumps(robot))
    assert clone.model == robot.model and clone.urdf == robot.urdf
    assert clone.data is not robot.data
    np.testing.assert_array_equal(clone.q, q)  # the last update is restored
    for name in ("lower", "upper", "velocity_limit"):
        np.testing.assert_array_equal(getattr(clone, name), getattr(robot, name))
        assert not getattr(clone, name).flags.writeable
    fid = len(robot.frame_names) - 1
    np.testing.assert_array_equal(clone.frame_placement(fid).homogeneous,
                                  robot.frame_placement(fid).homogeneous)
    q2 = robot.random_configuration(np.random.default_rng(4))
    robot.update(q2)
    clone.update(q2)
    np.testing.assert_array_equal(clone.frame_jacobian(fid), robot.frame_jacobian(fid))
    np.testing.assert_array_equal(clone.mass_matrix(q2), robot.mass_matrix(q2))


def test_stack_of_every_task_pickles(manikin):
    rng = np.random.default_rng(5)
    # the collision tasks need geometry (pickled with it in tests/test_collision.py)
    tasks = [hqp.plugins.get("task", n).example(manikin, rng) for n in hqp.plugins.available("task")
             if not getattr(hqp.plugins.get("task", n), "needs_collision_geometry", False)]
    assert {t.name for t in tasks} >= {"translation", "orientation", "gaze", "posture",
                                       "half_space"}
    stack = hqp.Stack([[t] for t in tasks])
    scheme = hqp.make_scheme("hqp", manikin, stack)  # binds every task
    scheme.step(manikin.random_configuration(rng, margin=0.1))
    robot, clone = pickle.loads(pickle.dumps((manikin, stack)))
    assert [type(t) for t in clone.tasks] == [type(t) for t in tasks]
    q = manikin.random_configuration(rng, margin=0.1)
    manikin.update(q)
    robot.update(q)
    for a, b in zip(tasks, clone.tasks, strict=True):
        ta, tb = a.evaluate(manikin), b.evaluate(robot)
        np.testing.assert_array_equal(ta.error, tb.error)
        np.testing.assert_array_equal(ta.jacobian, tb.jacobian)


def _schemes():
    names = ["global", "stack", "hqp"]
    try:
        import placo  # noqa: F401
        names.append("placo")
    except ImportError:
        pass
    return names


@pytest.mark.parametrize("name", _schemes())
def test_scheme_pickles_bit_for_bit(name):
    """The unpickled scheme steps as the original, bit for bit, along a closed loop."""
    scheme, q = build(name)
    clone = pickle.loads(pickle.dumps(scheme))
    assert clone.robot is not scheme.robot and clone.robot.data is not scheme.robot.data
    np.testing.assert_array_equal(trajectory(clone, q, 40), trajectory(scheme, q, 40))
    # Mid-run too (the warm start travels; daqp keeps no solver state).
    if name == "hqp":
        scheme = hqp.make_scheme("hqp", scheme.robot, scheme.stack, backend="daqp")
        trajectory(scheme, q, 10)
    rng = np.random.default_rng(6)
    for _ in range(5):
        qr = q + rng.uniform(-0.1, 0.1, q.shape)
        clone = pickle.loads(pickle.dumps(scheme))
        np.testing.assert_array_equal(clone.step(qr).dq, scheme.step(qr).dq)
    deep = copy.deepcopy(scheme)
    qr = q + rng.uniform(-0.1, 0.1, q.shape)
    np.testing.assert_array_equal(deep.step(qr).dq, scheme.step(qr).dq)


def _step_dq(blob_and_q):
    blob, q = blob_and_q
    return pickle.loads(blob).step(q).dq


@pytest.mark.parametrize("name", ["stack", "hqp"])
def test_process_pool_steps_equal_in_process(name):
    scheme, q0 = build(name)
    blob = pickle.dumps(scheme)
    rng = np.random.default_rng(7)
    qs = [q0 + rng.uniform(-0.1, 0.1, q0.shape) for _ in range(4)]
    local = [pickle.loads(blob).step(q).dq for q in qs]
    direct = [build(name)[0].step(q).dq for q in qs]
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        remote = list(pool.map(_step_dq, [(blob, q) for q in qs]))
        bound = list(pool.map(scheme.step, qs))  # the scheme itself pickled per call
    for a, b, c, d in zip(local, direct, remote, bound, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(a, d.dq)
