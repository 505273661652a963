"""What the fused native step keeps between steps, and what it must not.

The fused step reads the target tasks' settings from blocks the tasks write
(``Task._shared_settings``), and its outputs are views of one numpy block
owning the core's buffer. These tests check, through the public API, that a
target, gain, weight, clamp or gaze roll set between steps is the one the
next step uses (against the Python pipeline of a twin scheme, which reads
the tasks afresh), that a result kept by the caller is not changed by the
steps after it, and that a step does not depend on whether the scheme is
warm: a fresh scheme started from the same warm start gives the same step.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest
from test_fused_step import TOL, _erd, _same_step

import hqp
import hqp.human
from hqp.errors import ConfigurationError, NonFiniteError
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD
from hqp.robot import example_robot_urdf


def _stack(robot, q):
    palm = robot.frame_pose(q, "right_palm").translation
    T = hqp.make_task("translation", "right_palm", target=palm, gain=0.5)
    O = hqp.make_task("orientation", "right_hand",
                      target=robot.frame_pose(q, "right_hand").rotation)
    G = hqp.make_task("gaze", "head", target=palm + [0.3, 0.0, 0.0])
    P = hqp.make_task("posture", target=q.copy(), weight=0.1)
    return [[T], [O], [G, P]], (T, O, G, P)


def _settings(tasks, k):
    """Change one setting every few steps, and nothing on the other steps."""
    T, O, G, P = tasks
    if k % 7 == 0:
        T.set_target(np.array([0.45, -0.15, 0.2]) + 0.03 * np.array(
            [np.sin(k / 5.0), np.cos(k / 3.0), 0.0]))
    if k % 11 == 3:
        O.set_target(pin.exp3(np.array([0.8 * np.sin(k / 9.0), 0.3, 0.1])))
    if k % 13 == 5:
        G.set_target(np.array([0.8, 0.1 * np.sin(k), 0.3]))
    if k % 17 == 2:
        T.gain = 0.3 if T.gain > 0.5 else 0.9
    if k % 19 == 4:
        O.weight = 3.0 if O.weight < 2.0 else 1.0
    if k % 23 == 6:
        G.max_step = 0.02 if G.max_step > 0.5 else 1.0
    if k % 29 == 8:
        G.roll = 0.2 if G.roll == 0.0 else 0.0
    if k == 40:
        P.target = P.target + 0.05  # the property setter (a checked copy)


def test_settings_changed_between_steps_are_used(manikin):
    """Fused and pipeline twins, settings changed on some steps only: same steps."""
    twin = manikin.copy()
    q = hqp.human.rest_configuration(manikin)
    stack_f, tasks_f = _stack(manikin, q)
    stack_p, tasks_p = _stack(twin, q)
    fused = hqp.make_scheme("hqp", manikin, stack_f)
    pipeline = hqp.make_scheme("hqp", twin, stack_p)
    pipeline.timer = hqp.StepTimer()
    for k in range(120):
        _settings(tasks_f, k)
        _settings(tasks_p, k)
        a, b = fused.step(q), pipeline.step(q)
        assert a.executor in (EXECUTOR, EXECUTOR_HELD), (k, a.executor)
        _same_step(a, b, f"step {k}")
        q = manikin.integrate(q, a.dq)


def test_a_target_moved_and_set_back_is_sent_both_times(manikin):
    """A target moved away and set back (new arrays, equal values) takes effect both times."""
    q = hqp.human.rest_configuration(manikin)
    stack, (T, _, _, _) = _stack(manikin, q)
    scheme = hqp.make_scheme("hqp", manikin, stack, hold=False)
    home = T.target
    first = scheme.step(q).dq
    T.set_target(home + [0.0, 0.2, 0.0])
    moved = scheme.step(q).dq
    assert np.max(np.abs(moved - first)) > 1e-3
    T.set_target(home.copy())
    np.testing.assert_allclose(scheme.step(q).dq, first, rtol=0, atol=TOL)


def _snapshot(result) -> dict:
    p = result.problem
    return {
        "dq": result.dq.copy(), "J": p.J.copy(), "dx": p.dx.copy(), "errors": p.errors.copy(),
        "lower": p.lower.copy(), "upper": p.upper.copy(), "status": result.status,
        "working": result.warm.working.copy(), "lengths": result.warm.lengths.copy(),
        "levels": [(lv.rank, lv.residual, lv.singular_values.copy(), lv.damping.copy(),
                    lv.active_bounds, lv.status) for lv in result.levels],
        "regularization": copy.deepcopy(result.extras["regularization"]),
        "bound_kind": result.bound_kind(),
    }


def _same_snapshot(a: dict, b: dict, where: str) -> None:
    for name in ("dq", "J", "dx", "errors", "lower", "upper", "working", "lengths"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=f"{where}: {name}")
    assert a["status"] == b["status"], where
    assert a["bound_kind"] == b["bound_kind"], where
    for i, (x, y) in enumerate(zip(a["levels"], b["levels"], strict=True)):
        assert (x[0], x[1], x[4], x[5]) == (y[0], y[1], y[4], y[5]), (where, i)
        np.testing.assert_array_equal(x[2], y[2], err_msg=f"{where}: level {i} σ")
        np.testing.assert_array_equal(x[3], y[3], err_msg=f"{where}: level {i} damping")
    ra, rb = a["regularization"], b["regularization"]
    assert (ra.rank, ra.residual, ra.status) == (rb.rank, rb.residual, rb.status), where


@pytest.mark.parametrize("robot_name", ["manikin", "panda"])
def test_kept_results_are_not_changed_by_later_steps(robot_name, manikin):
    """Results kept by the caller read the same after 30 more steps (levels read late)."""
    if robot_name == "manikin":
        robot = manikin
        q = hqp.human.rest_configuration(robot)
        stack, tasks = _stack(robot, q)
        frame = "right_palm"
    else:
        robot = _erd("panda_description/urdf/panda.urdf",
                     locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
        q = pin.neutral(robot.model)
        frame = "panda_hand_tcp"
        T = hqp.make_task("translation", frame, target=robot.frame_pose(q, frame).translation)
        P = hqp.make_task("posture", target=q.copy())
        stack, tasks = [[T], [P]], (T, P)
    scheme = hqp.make_scheme("hqp", robot, stack, hold=False)
    kept, early = [], []
    start = robot.frame_pose(q, frame).translation
    for k in range(40):
        tasks[0].set_target(start + 0.3 * np.array([np.sin(k / 6.0), np.cos(k / 4.0) - 1, 0.1]))
        result = scheme.step(q)
        assert result.executor == EXECUTOR
        if k % 10 == 0:
            kept.append(result)
            early.append(_snapshot(result))
        q = robot.integrate(q, result.dq)
    for i, (result, snap) in enumerate(zip(kept, early, strict=True)):
        _same_snapshot(_snapshot(result), snap, f"kept result {i}")
    # the arrays of different steps are different buffers
    assert len({id(r.dq) for r in kept}) == len(kept)
    assert not np.shares_memory(kept[0].problem.J, kept[1].problem.J)


def test_warm_and_cold_give_the_same_step(manikin):
    """A copy of the scheme (pickled: its own robot, tasks and C++ step) steps exactly as the
    scheme; the copy started cold (no warm start) agrees to rounding."""
    q = hqp.human.rest_configuration(manikin)
    stack, tasks = _stack(manikin, q)
    scheme = hqp.make_scheme("hqp", manikin, stack, hold=False)
    for k in range(60):
        _settings(tasks, k)
        if k % 15 == 14:
            warm = pickle.loads(pickle.dumps(scheme))
            cold = pickle.loads(pickle.dumps(scheme))
            cold.warm = None
            result = scheme.step(q)
            again, fresh = warm.step(q), cold.step(q)
            assert result.executor == again.executor == fresh.executor == EXECUTOR
            np.testing.assert_array_equal(again.dq, result.dq)
            np.testing.assert_allclose(fresh.dq, result.dq, rtol=0, atol=TOL)
        else:
            result = scheme.step(q)
        q = manikin.integrate(q, result.dq)


def test_task_version_moves_with_every_setter(manikin):
    q = hqp.human.rest_configuration(manikin)
    _, (T, O, G, P) = _stack(manikin, q)
    for task, change in [(T, lambda t: t.set_target(t.target)),
                         (T, lambda t: setattr(t, "gain", 0.7)),
                         (O, lambda t: setattr(t, "weight", 2.0)),
                         (G, lambda t: setattr(t, "max_step", 0.1)),
                         (G, lambda t: setattr(t, "max_step", None)),
                         (P, lambda t: setattr(t, "target", t.target))]:
        before = task.version
        change(task)
        assert task.version != before
    before = T.version
    with pytest.raises(hqp.errors.TaskDefinitionError):
        T.gain = 2.0
    assert T.version == before  # a refused setting changes nothing


@pytest.mark.parametrize("bad, error", [
    (lambda q: np.where(np.arange(q.size) == 3, np.nan, q), NonFiniteError),
    (lambda q: np.where(np.arange(q.size) == 3, 1e7, q), ConfigurationError),
    (lambda q: q[:-1], ConfigurationError),
    (lambda q: np.full_like(q, np.inf), NonFiniteError),
    (lambda q: list(q[:-1]), ConfigurationError),
])
def test_bad_configurations_are_refused_before_the_fused_call(manikin, bad, error):
    q = hqp.human.rest_configuration(manikin)
    stack, _ = _stack(manikin, q)
    scheme = hqp.make_scheme("hqp", manikin, stack)
    scheme.step(q)
    warm, prev = scheme.warm, scheme.dq_prev.copy()
    with pytest.raises(error):
        scheme.step(bad(q))
    assert scheme.warm is warm
    np.testing.assert_array_equal(scheme.dq_prev, prev)
    # a list of floats of the right length is accepted and steps as the array does
    same = hqp.make_scheme("hqp", manikin.copy(), _stack(manikin, q)[0])
    same.warm, same.dq_prev = warm, prev
    np.testing.assert_array_equal(same.step(list(q)).dq, scheme.step(q).dq)


def test_a_long_configuration_of_sane_joints_steps_by_the_pipeline(manikin):
    """|q| beyond SANE_CONFIGURATION with every |q_j| within it passes Scheme._checked: the
    native call hands it back before it reads anything, and the pipeline steps it."""
    from hqp.limits import SANE_CONFIGURATION

    q = hqp.human.rest_configuration(manikin)
    scheme = hqp.make_scheme("hqp", manikin, _stack(manikin, q)[0])
    twin = hqp.make_scheme("hqp", manikin.copy(), _stack(manikin, q)[0])
    twin.timer = hqp.StepTimer()  # the pipeline
    assert scheme.step(q).executor.startswith("native (fused step")
    twin.step(q)
    far = np.full_like(q, 0.9 * SANE_CONFIGURATION)
    assert float(far @ far) > SANE_CONFIGURATION ** 2
    result, expected = scheme.step(far), twin.step(far)
    assert result.executor == expected.executor == "native"
    np.testing.assert_array_equal(result.dq, expected.dq)
    # the next step from a sane q takes the fused path again
    assert scheme.step(q).executor.startswith("native (fused step")


def test_results_read_late_equal_results_read_at_once(manikin):
    """A result's problem, levels and extras are built at their first read: read after 30
    more steps (or first through a pickle) they are, to the bit, those of a twin scheme's
    result read at its step."""
    twin = manikin.copy()
    q = hqp.human.rest_configuration(manikin)
    stack_a, tasks_a = _stack(manikin, q)
    stack_b, tasks_b = _stack(twin, q)
    late_scheme = hqp.make_scheme("hqp", manikin, stack_a, hold=False)
    now_scheme = hqp.make_scheme("hqp", twin, stack_b, hold=False)
    unread, snapshots = [], []
    for k in range(40):
        _settings(tasks_a, k)
        _settings(tasks_b, k)
        late, now = late_scheme.step(q), now_scheme.step(q)
        assert late.executor == now.executor == EXECUTOR
        np.testing.assert_array_equal(late.dq, now.dq)
        if k % 5 == 0:
            unread.append(late)
            snapshots.append(_snapshot(now))
        q = late.q_next
    for i, (result, snap) in enumerate(zip(unread, snapshots, strict=True)):
        if i % 2:
            result = pickle.loads(pickle.dumps(result))  # built by the pickle, not by a read
        _same_snapshot(_snapshot(result), snap, f"result {i} read late")
        assert result.extras["lower"] is result.problem.lower
        assert result.problem.J.shape == (result.problem.offsets[-1], manikin.nv)


@pytest.mark.parametrize("options", [{"scheme": "hqp", "executor": "reference"},
                                     {"scheme": "stack"}, {"scheme": "hqp", "hold": True}])
def test_q_next_of_pipeline_steps_and_matrix_solves(manikin, options):
    """Every robot step carries q ⊕ δq; a solve from matrices has none."""
    options = dict(options)
    q = hqp.human.rest_configuration(manikin)
    stack, tasks = _stack(manikin, q)
    scheme = hqp.make_scheme(options.pop("scheme"), manikin, stack, **options)
    for k in range(15):
        _settings(tasks, k)
        result = scheme.step(q)
        np.testing.assert_array_equal(result.q_next, manikin.integrate(q, result.dq))
        q = result.q_next
    assert scheme.solve(result.problem).q_next is None


def test_settings_changed_after_the_fused_step_was_built(manikin):
    """A fused scheme whose executor, time budget or joint limits change steps as a fresh
    scheme with those settings does (the pipeline, or a rebuilt fused step), and back."""
    q = hqp.human.rest_configuration(manikin)
    stack, _ = _stack(manikin, q)
    scheme = hqp.make_scheme("hqp", manikin, stack)
    assert scheme.step(q).executor in (EXECUTOR, EXECUTOR_HELD)
    scheme.time_budget = 10.0
    assert scheme.step(q).executor == "native"
    scheme.time_budget = None
    scheme.executor = "reference"
    assert scheme.step(q).executor.startswith("reference")
    scheme.executor = "native"
    scheme.active_set = False
    assert scheme.step(q).executor.startswith("native → QP back-ends")
    scheme.active_set = True
    scheme.warm, scheme.dq_prev = None, None
    again = scheme.step(q)
    assert again.executor in (EXECUTOR, EXECUTOR_HELD)
    fresh = hqp.make_scheme("hqp", manikin.copy(), _stack(manikin, q)[0])
    np.testing.assert_array_equal(again.dq, fresh.step(q).dq)


def _solo12() -> hqp.Robot:
    return _erd("solo_description/robots/solo12.urdf", floating_base=True)


def _tiago() -> hqp.Robot:
    path = example_robot_urdf("tiago_description/robots/tiago_no_hand.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed")
    return hqp.Robot.from_model(pin.buildModelFromUrdf(path, pin.JointModelPlanar()))


@pytest.mark.parametrize("make", [_solo12, _tiago], ids=["solo12 free-flyer",
                                                         "tiago planar base"])
def test_unit_norm_pairs_are_checked_on_the_fused_path(make):
    """A free-flyer's quaternion or a continuous joint's (cos θ, sin θ) off unit norm is
    refused with the pipeline's ConfigurationError naming the joint, scheme untouched; one
    within the tolerance steps as the pipeline does."""
    robot = make()
    robot_path = make.__name__
    q = pin.neutral(robot.model)
    frame = robot.model.frames[robot.model.nframes - 1].name
    reach = hqp.make_task("translation", frame,
                          target=robot.frame_pose(q, frame).translation + [0.02, 0.0, 0.01])
    scheme = hqp.make_scheme("hqp", robot, [[reach]])
    assert scheme.step(q).executor in (EXECUTOR, EXECUTOR_HELD)
    pairs = robot._quaternions + robot._complexes
    assert pairs, robot_path
    i, joint = pairs[0]
    warm, prev = scheme.warm, scheme.dq_prev.copy()
    bad = q.copy()
    bad[i] *= 1.01
    bad[i + 1] += 0.02
    with pytest.raises(ConfigurationError) as fused_error:
        scheme.step(bad)
    with pytest.raises(ConfigurationError) as robot_error:
        robot.check_configuration(bad)
    assert str(fused_error.value) == str(robot_error.value)
    assert robot.model.names[joint] in str(fused_error.value)
    assert scheme.warm is warm
    np.testing.assert_array_equal(scheme.dq_prev, prev)
    near = q.copy()
    near[i] += 1e-8 * (1.0 if near[i] >= 0 else -1.0)  # within UNIT_NORM_TOLERANCE
    pipeline = hqp.make_scheme("hqp", robot.copy(), [[reach]])
    pipeline.timer = hqp.StepTimer()
    pipeline.warm, pipeline.dq_prev = warm, prev
    fused = scheme.step(near)
    _same_step(fused, pipeline.step(near), robot_path)


def _twins(manikin, **options):
    """A fused scheme and its pipeline twin (a robot copy) on the same stack at rest."""
    twin = manikin.copy()
    q = hqp.human.rest_configuration(manikin)
    stack_f, tasks_f = _stack(manikin, q)
    stack_p, tasks_p = _stack(twin, q)
    fused = hqp.make_scheme("hqp", manikin, stack_f, **options)
    pipeline = hqp.make_scheme("hqp", twin, stack_p, **options)
    pipeline.timer = hqp.StepTimer()
    return q, (fused, tasks_f), (pipeline, tasks_p)


_BAD_SETTINGS = [
    ("T", lambda t: t.set_target([np.nan, 0.0, 0.0]), NonFiniteError),
    ("T", lambda t: t.set_target([0.1, 0.2]), hqp.errors.ShapeError),
    ("O", lambda t: t.set_target(np.ones((3, 3))), hqp.errors.HqpError),
    ("O", lambda t: t.set_target(np.full((3, 3), np.inf)), hqp.errors.HqpError),
    ("G", lambda t: t.set_target(np.array([0.3, np.inf, 0.1])), NonFiniteError),
    ("G", lambda t: setattr(t, "roll", np.nan), hqp.errors.TaskDefinitionError),
    ("G", lambda t: setattr(t, "roll", 1.5), hqp.errors.TaskDefinitionError),
    ("P", lambda t: t.set_target(np.zeros(3)), hqp.errors.ShapeError),
    ("T", lambda t: setattr(t, "gain", np.nan), hqp.errors.TaskDefinitionError),
    ("O", lambda t: setattr(t, "weight", 0.0), hqp.errors.TaskDefinitionError),
    ("G", lambda t: setattr(t, "max_step", -1.0), hqp.errors.TaskDefinitionError),
]


@pytest.mark.parametrize("which, change, error", _BAD_SETTINGS)
def test_a_refused_setting_leaves_the_next_fused_step_unchanged(manikin, which, change, error):
    """A bad target, roll, gain, weight or clamp is refused by its setter with a typed error;
    the task keeps what it had, and the next fused step is the pipeline twin's, which was
    never given the bad value."""
    q, (fused, tasks_f), (pipeline, tasks_p) = _twins(manikin, hold=False)
    for k in range(3):
        _settings(tasks_f, k)
        _settings(tasks_p, k)
        _same_step(fused.step(q), pipeline.step(q), f"step {k}")
    task = dict(zip("TOGP", tasks_f, strict=True))[which]
    before = (task.version, task.gain, task.weight, task.max_step, task.target)
    with pytest.raises(error):
        change(task)
    after = (task.version, task.gain, task.weight, task.max_step, task.target)
    assert after[:4] == before[:4]
    np.testing.assert_array_equal(np.asarray(after[4]), np.asarray(before[4]))
    if which == "G":
        assert tasks_f[2].roll == tasks_p[2].roll
    _same_step(fused.step(q), pipeline.step(q), "after the refused setting")


def test_copied_tasks_keep_their_own_settings(manikin):
    """A task copied (copy, deepcopy, pickle) after a fused step read its settings has its
    own: setting the copy's target, gain and roll leaves the original's steps as the
    pipeline twin's, and a scheme of the copies steps by the copies' settings."""
    q, (fused, tasks_f), (pipeline, tasks_p) = _twins(manikin, hold=False)
    _same_step(fused.step(q), pipeline.step(q), "first step")
    T, O, G, P = tasks_f
    for copier in (copy.copy, copy.deepcopy, lambda t: pickle.loads(pickle.dumps(t))):
        T2, G2 = copier(T), copier(G)
        T2.set_target(T.target + [0.0, 0.3, 0.1])
        T2.gain = 0.2
        G2.roll = 0.4
        G2.set_target(G.target + [0.0, -0.2, 0.0])
        _same_step(fused.step(q), pipeline.step(q), f"original after {copier}")
        own = hqp.make_scheme("hqp", manikin.copy(), [[T2], [copier(O)], [G2, copier(P)]],
                              hold=False)
        twin = hqp.make_scheme("hqp", manikin.copy(), [[T2], [copier(O)], [G2, copier(P)]],
                               hold=False)
        twin.timer = hqp.StepTimer()
        _same_step(own.step(q), twin.step(q), f"the copies' scheme, {copier}")


def test_a_task_in_two_fused_schemes_is_seen_by_both(manikin):
    """One task object in two fused schemes: a target set between their steps is the one
    each scheme's next step uses."""
    q = hqp.human.rest_configuration(manikin)
    stack, (T, O, G, P) = _stack(manikin, q)
    other = manikin.copy()
    a = hqp.make_scheme("hqp", manikin, stack, hold=False)
    b = hqp.make_scheme("hqp", other, [[T], [O]], hold=False)
    a.step(q)
    b.step(q)
    T.set_target(T.target + [0.05, 0.1, 0.0])
    ra, rb = a.step(q), b.step(q)
    assert ra.executor == rb.executor == EXECUTOR
    twin = hqp.make_scheme("hqp", manikin.copy(), [[copy.deepcopy(T)], [copy.deepcopy(O)]],
                           hold=False)
    twin.warm, twin.dq_prev = None, None
    fresh_b = hqp.make_scheme("hqp", other.copy(), [[copy.deepcopy(T)], [copy.deepcopy(O)]],
                              hold=False)
    fresh_b.step(q)
    np.testing.assert_allclose(rb.dq, fresh_b.step(q).dq, rtol=0, atol=TOL)
    np.testing.assert_allclose(rb.problem.errors[:3], b.robot.frame_pose(
        q, "right_palm").translation - T.target, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ra.problem.errors[:3], rb.problem.errors[:3], rtol=0,
                               atol=1e-12)


def test_a_target_not_set_is_refused_as_by_the_pipeline_then_fused(manikin):
    """A task without a target: the fused scheme raises the pipeline's TargetNotSet (same
    message), warm start untouched; once the target is set, the step is fused."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation

    def scheme(robot):
        T = hqp.make_task("translation", "right_palm", target=palm)
        G = hqp.make_task("gaze", "head")
        return hqp.make_scheme("hqp", robot, [[T], [G]], hold=False), G

    fused, G = scheme(manikin)
    pipeline, G2 = scheme(manikin.copy())
    pipeline.timer = hqp.StepTimer()
    for attempt in range(2):
        with pytest.raises(hqp.errors.TargetNotSet) as a:
            fused.step(q)
        with pytest.raises(hqp.errors.TargetNotSet) as b:
            pipeline.step(q)
        assert str(a.value) == str(b.value), attempt
        assert fused.warm is None and fused.dq_prev is None
    G.set_target(palm + [0.3, 0.0, 0.0])
    G2.set_target(palm + [0.3, 0.0, 0.0])
    _same_step(fused.step(q), pipeline.step(q), "after the target was set")


def test_gaze_roll_is_a_checked_float(manikin):
    """The roll set from a configuration is in [-1, 1]; one set as an int is kept a float."""
    q = hqp.human.rest_configuration(manikin)
    G = hqp.make_task("gaze", "head")
    G.set_target_from_configuration(manikin, q)
    assert -1.0 <= G.roll <= 1.0
    G.roll = 1
    assert G.roll == 1.0 and type(G.roll) is float


def test_a_block_being_written_hands_the_step_to_the_pipeline(manikin):
    """A step that finds a target task's block mid-write (state 0: another thread's setter
    between its writes) takes the pipeline, which reads the task's target itself: the same
    step as a fused twin's; the next step, the block complete, is fused again."""
    q, (fused, tasks_f), (pipeline, tasks_p) = _twins(manikin, hold=False)
    _same_step(fused.step(q), pipeline.step(q), "first step")
    T = tasks_f[0]
    T._shared[0] = 0.0  # what a reader sees between a setter's writes
    a = fused.step(q)
    assert a.executor == "native"
    np.testing.assert_allclose(a.dq, pipeline.step(q).dq, rtol=0, atol=TOL)
    T.set_target(T.target)  # the setter completes the block
    _same_step(fused.step(q), pipeline.step(q), "block complete")


def test_a_gaze_mode_changed_between_steps_is_laid_out_again(manikin):
    """A gaze switched from look_at (3 rows) to axis (2 rows) and back between fused steps:
    each step has the pipeline twin's rows and step, and the fused path resumes."""
    q, (fused, tasks_f), (pipeline, tasks_p) = _twins(manikin, hold=False)
    executors = []
    for k, mode in enumerate(["look_at", "look_at", "axis", "axis", "axis", "look_at", "look_at"]):
        tasks_f[2].mode = tasks_p[2].mode = mode
        a, b = fused.step(q), pipeline.step(q)
        assert a.problem.J.shape == b.problem.J.shape, k
        np.testing.assert_allclose(a.dq, b.dq, rtol=0, atol=TOL, err_msg=f"step {k}")
        np.testing.assert_allclose(a.problem.J, b.problem.J, rtol=0, atol=TOL)
        executors.append(a.executor)
        q = a.q_next
    assert executors[1] == executors[4] == executors[6] == EXECUTOR, executors
    with pytest.raises(hqp.errors.TaskDefinitionError):
        tasks_f[2].mode = "stare"
    assert tasks_f[2].mode == "look_at"
