"""Tests of hqp.human.simulate (trajectories, closed loop, Recording) and the movement metrics."""

from __future__ import annotations

import builtins
import math

import numpy as np
import pytest

import hqp
import hqp.human
from hqp.human import geometry as geo
from hqp.human import metrics
from hqp.human.simulate import (
    Movement,
    Recording,
    SimulationError,
    TaskTrajectory,
    Waypoint,
    geodesic_trajectory,
    reach,
    reach_sequence,
    simulate,
    steps_for_distance,
    straight_line_trajectory,
)


def rz(angle: float) -> np.ndarray:
    return geo.exp3(np.array([0.0, 0.0, angle]))


PALM_DOWN = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def robot():
    return hqp.human.manikin(stature=1.75)


@pytest.fixture(scope="module")
def q0(robot):
    return hqp.human.rest_configuration(robot)


def make_tasks():
    return (hqp.make_task("translation", "right_palm"),
            hqp.make_task("orientation", "right_hand"),
            hqp.make_task("gaze", "head", sight_axis=(math.cos(0.5), 0.0, -math.sin(0.5))))


def start_pose(robot, q0):
    return Waypoint("rest", robot.frame_pose(q0, "right_palm").translation,
                    robot.frame_pose(q0, "right_hand").rotation)


E = Waypoint("E", np.array([0.34, -0.10, 0.24]), rz(math.radians(45)) @ PALM_DOWN)
A = Waypoint("A", np.array([0.64, 0.15, 0.24]), rz(math.radians(90)) @ PALM_DOWN)


@pytest.fixture(scope="module")
def run(robot, q0):
    """rest → E → A with the unfiltered stack (gaze, translation, orientation)."""
    T, O, G = make_tasks()
    scheme = hqp.make_scheme("stack", robot, hqp.Stack([[G], [T], [O]]))
    moves = reach_sequence(start_pose(robot, q0), [E, A], translation=T, orientation=O, gaze=G,
                           gaze_from=E.position)
    return simulate(robot, scheme, moves, q0)


# ------------------------------------------------------------ trajectories
def test_minimum_jerk_line_hits_both_ends_and_the_midpoint():
    """Samples 0 and n are the ends; sample n/2 is the midpoint (s(1/2) = 1/2)."""
    T = hqp.make_task("translation", "right_palm")
    p0, p1 = np.array([0.1, 0.2, 0.3]), np.array([0.5, -0.2, 0.3])
    tr = straight_line_trajectory(T, p0, p1, 10)
    assert tr.steps == 10
    np.testing.assert_allclose(tr.target(0), p0, atol=1e-15)
    np.testing.assert_allclose(tr.target(10), p1, atol=1e-15)
    np.testing.assert_allclose(tr.target(5), 0.5 * (p0 + p1), atol=1e-15)


def test_minimum_jerk_line_follows_the_time_law():
    """Sample i lies at s = 10τ³ − 15τ⁴ + 6τ⁵ of the way, τ = i/n."""
    T = hqp.make_task("translation", "right_palm")
    p0, p1 = np.zeros(3), np.array([0.4, 0.0, 0.0])
    tr = straight_line_trajectory(T, p0, p1, 8)
    tau = np.arange(9) / 8
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    np.testing.assert_allclose([tr.target(i)[0] / 0.4 for i in range(9)], s, atol=1e-14)


def test_linear_time_law_spaces_samples_evenly():
    """With the linear law the samples are equally spaced."""
    T = hqp.make_task("translation", "right_palm")
    tr = straight_line_trajectory(T, np.zeros(3), np.array([0.0, 0.3, 0.0]), 6, "linear")
    steps = np.diff([tr.target(i)[1] for i in range(7)])
    np.testing.assert_allclose(steps, 0.05, atol=1e-15)


def test_geodesic_trajectory_ends_and_rotation_angle_timing():
    """Geodesic samples start at R0, end at R1, and rotate by s(i/n)·θ about one axis."""
    O = hqp.make_task("orientation", "right_hand")
    R0 = rz(0.3) @ PALM_DOWN
    R1 = rz(1.5) @ PALM_DOWN
    tr = geodesic_trajectory(O, R0, R1, 12)
    np.testing.assert_allclose(tr.target(0), R0, atol=1e-14)
    np.testing.assert_allclose(tr.target(12), R1, atol=1e-14)
    for i in (3, 6, 9):
        s = float(geo.minimum_jerk(i / 12))
        assert geo.rotation_angle(R0, tr.target(i)) == pytest.approx(1.2 * s, abs=1e-12)
        assert geo.distance_to_geodesic(tr.target(i), R0, R1) < 1e-7


def test_default_duration_is_steps_per_cm_times_distance():
    """reach() takes round(steps_per_cm × distance in cm) steps by default."""
    T = hqp.make_task("translation", "right_palm")
    a = Waypoint("a", np.zeros(3), np.eye(3))
    b = Waypoint("b", np.array([0.3, 0.0, 0.4]), np.eye(3))  # 50 cm
    assert reach(a, b, translation=T).steps == 50
    assert reach(a, b, translation=T, steps_per_cm=2.0).steps == 100
    assert steps_for_distance(0.3905) == 39


def test_movement_rejects_trajectories_of_different_lengths():
    """All trajectories of a movement must share one step count."""
    T, O, _ = make_tasks()
    with pytest.raises(hqp.errors.InvalidInputError, match="different step"):
        Movement("m", [TaskTrajectory(T, [np.zeros(3)] * 3),
                       TaskTrajectory(O, [np.eye(3)] * 4)])


# ------------------------------------------------------------- simulation
def test_unfiltered_stack_follows_the_straight_line(run):
    """E→A with the exact stack: the TCP stays within 1 % of the segment length (LI < 1 %)."""
    d = run.deviation("E→A")
    assert d.li < 0.01
    assert d.length == pytest.approx(np.linalg.norm(A.position - E.position), rel=1e-3)


def test_recording_rows_cover_every_step_and_the_final_state(run):
    """K applied steps give K + 1 rows; only the last one is not applied."""
    assert len(run) == run.steps + 1
    assert not run.applied[-1] and run.applied[:-1].all()
    np.testing.assert_allclose(run.time, np.arange(len(run)) * 0.01)


def test_recording_has_no_nan(run):
    """States, steps, level reports and global singular values are all finite."""
    for name in ("q", "dq", "hand_position", "hand_rotation", "gaze_point", "residuals",
                 "global_singular_values", "manipulability", "task_errors"):
        assert np.all(np.isfinite(getattr(run, name))), name
    assert np.all(np.isfinite(run.level_singular_values[:, :, :3]))


def test_recording_round_trips_through_npz(run, tmp_path):
    """Recording.save then Recording.load gives the same arrays, names and metadata."""
    path = run.save(tmp_path / "run")
    back = Recording.load(path)
    for name in Recording._ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name), err_msg=name)
    assert back.movement_names == run.movement_names
    assert back.level_names == run.level_names
    assert set(back.targets) == set(run.targets)
    assert back.meta["scheme"] == "stack"


def test_global_singular_values_are_nine_and_sorted(run):
    """Three 3-row tasks give 9 global singular values per row, descending."""
    sv = run.global_singular_values
    assert sv.shape == (len(run), 9)
    assert np.all(np.diff(sv, axis=1) <= 1e-12)


def test_movement_starts_follow_the_durations(run):
    """The second movement starts after the first one's steps and its settle steps."""
    starts = run.movement_starts()
    n_first = steps_for_distance(float(np.linalg.norm(E.position - run.hand_position[0])))
    settle = int(run.settling[:starts[1]].sum())
    assert run.movement_names == ["rest→E", "E→A"]
    assert starts[0] == 0
    assert starts[1] == n_first + settle


def test_settle_phase_is_capped(robot, q0):
    """A target the scheme cannot reach in time settles for at most settle_max_steps."""
    T = hqp.make_task("translation", "right_palm")
    scheme = hqp.make_scheme("stack", robot, hqp.Stack(
        [hqp.Level([T], filter=hqp.Filter(5.0, 5.0))]))  # very strong damping: slow
    p0 = robot.frame_pose(q0, "right_palm").translation
    tr = straight_line_trajectory(T, p0, p0 + np.array([0.1, 0.0, 0.0]), 5)
    rec = simulate(robot, scheme, [tr], q0, settle_max_steps=3)
    assert int(rec.settling[:-1].sum()) == 3
    assert len(rec) == 5 + 3 + 1


class _FailingScheme:
    """Wraps a scheme and raises NoSolutionFound from the given step on."""

    def __init__(self, inner, fail_at: int):
        self.inner, self.fail_at, self.calls = inner, fail_at, 0
        self.stack, self.name, self.metric = inner.stack, "failing", inner.metric

    def step(self, q):
        self.calls += 1
        if self.calls > self.fail_at:
            raise hqp.errors.NoSolutionFound("injected failure", level=1)
        return self.inner.step(q)


def test_a_failing_scheme_raises_with_the_partial_recording(robot, q0):
    """A step's HqpError becomes SimulationError naming the movement, with the rows so far."""
    T, O, G = make_tasks()
    inner = hqp.make_scheme("stack", robot, hqp.Stack([[T], [O], [G]]))
    moves = reach_sequence(start_pose(robot, q0), [E, A], translation=T, orientation=O, gaze=G)
    with pytest.raises(SimulationError, match="E→A") as info:
        simulate(robot, _FailingScheme(inner, fail_at=30), moves, q0)
    err = info.value
    assert err.movement == "E→A" and err.step == 30
    assert isinstance(err.cause, hqp.errors.NoSolutionFound)
    assert len(err.recording) == 31
    assert np.all(np.isfinite(err.recording.q))


def test_to_dataframe_without_pandas_says_what_to_install(run, monkeypatch):
    """Without pandas, to_dataframe raises ImportError naming pandas."""
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "pandas":
            raise ImportError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ImportError, match="pip install pandas"):
        run.to_dataframe()


# ---------------------------------------------------------- movement metrics
def test_movement_starts_and_spans_share_boundary_states():
    """A movement's path ends at the first row of the next movement."""
    index = np.array([0, 0, 0, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(metrics.movement_starts(index), [0, 3, 5])
    assert metrics.movement_spans(index) == [(0, 3), (3, 5), (5, 7)]
    assert metrics.movement_spans(index, count=4)[3] == (-1, -1)


def test_movement_deviations_match_path_deviation_on_each_span():
    """movement_deviations equals path_deviation over each movement's rows."""
    t = np.linspace(0, 1, 9)
    pos = np.column_stack([t, 0.1 * np.sin(np.pi * t), np.zeros_like(t)])
    rot = np.stack([rz(0.5 * x) for x in t])
    index = np.array([0] * 4 + [1] * 5)
    devs = metrics.movement_deviations(pos, rot, index)
    expect = metrics.path_deviation(pos[4:], rot[4:])
    assert devs[1].li == pytest.approx(expect.li)
    assert devs[1].di == pytest.approx(expect.di, abs=1e-12)


def test_movement_index_must_not_decrease():
    """Movement numbers that go backwards are rejected."""
    with pytest.raises(hqp.errors.InvalidInputError, match="non-decreasing"):
        metrics.movement_starts([0, 1, 0])
