"""What an experiment produced, and the data derived from its recordings.

:class:`Experiment` and :class:`RunResult` are filled by
:func:`hqp_benchmarks.paper.run.run_experiment` and read by
:mod:`~hqp_benchmarks.paper.figures` and :mod:`~hqp_benchmarks.paper.report`; they live
here so that neither of those imports :mod:`~hqp_benchmarks.paper.run`
(which calls them): no import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import hqp
import hqp.human
from hqp.human import geometry
from hqp.human.simulate import Recording

from .runs import RunSpec, Settings
from .scenario import PointReach, Scenario

#: Runs compared in the orientation figures (when present).
ORIENTATION_RUNS = ("stack-2", "stack-3", "hqp-2", "global", "placo-2")


@dataclass
class RunResult:
    """The outcome of one run.

    Attributes:
        spec: The run.
        status: ``"ok"``, ``"failed"`` (the scheme raised mid-run) or
            ``"unavailable"`` (it could not be built).
        recording: The recording (partial for a failed run), or None.
        error: Why it failed, for the report.
        movement: The movement that was running when it failed.
        row: The row of the failing state.
        seconds: Wall time of the simulation [s].
        data_file: The .npz written, relative to the output folder.
    """

    spec: RunSpec
    status: str
    recording: Recording | None = None
    error: str = ""
    movement: str | None = None
    row: int | None = None
    seconds: float = 0.0
    data_file: str | None = None


@dataclass
class Experiment:
    """Everything the report is written from."""

    out: str
    mode: str
    settings: Settings
    scenario: Scenario
    sequence: tuple[str, ...]
    robot: hqp.Robot
    q_rest: np.ndarray
    results: list[RunResult] = field(default_factory=list)
    reach: list[PointReach] = field(default_factory=list)
    reach_error: str = ""
    figures: dict[str, str] = field(default_factory=dict)
    animations: dict[str, tuple[str, list[str]]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    elapsed: float = 0.0
    command: str = ""
    settings_source: str = ""

    def result(self, label: str) -> RunResult | None:
        """The result of a run by label (``"stack-2"``), or None."""
        return next((r for r in self.results if r.spec.label == label), None)

    def recording(self, label: str) -> Recording | None:
        """The complete recording of a successful run, or None."""
        r = self.result(label)
        return r.recording if r is not None and r.status == "ok" else None

    @property
    def failed(self) -> list[RunResult]:
        """Runs that failed mid-way."""
        return [r for r in self.results if r.status == "failed"]

    @property
    def unavailable(self) -> list[RunResult]:
        """Runs whose scheme could not be built."""
        return [r for r in self.results if r.status == "unavailable"]


# ------------------------------------------------------------ derived data
def sequence_rows(rec: Recording) -> slice:
    """Rows of the sequence proper: from the first movement after rest → start to the end."""
    starts = rec.movement_starts()
    first = int(starts[1]) if starts.size > 1 and starts[1] >= 0 else 0
    return slice(first, len(rec))


def movement_window(rec: Recording, name: str) -> slice | None:
    """Rows of a movement's trajectory, settle phase excluded, None if absent or too short.

    The window runs from the movement's first state to the state its last
    trajectory step reached (the first settle row, or the next movement's
    first row): the steps that follow the desired trajectory, without the
    steps that only hold the end targets.
    """
    if name not in rec.movement_names:
        return None
    m = rec.movement_index(name)
    first, last = rec.movement_spans()[m]
    if first < 0 or last <= first:
        return None
    own = np.flatnonzero((rec.movement[first:last + 1] == m)
                         & ~rec.settling[first:last + 1] & rec.applied[first:last + 1])
    if own.size == 0:
        return None
    stop = min(first + int(own[-1]) + 2, len(rec))
    return slice(first, stop) if stop - first >= 2 else None


def movement_metrics(rec: Recording, name: str) -> hqp.human.metrics.PathDeviation | None:
    """LI/DI of a movement's trajectory window (:func:`movement_window`), None if absent."""
    sl = movement_window(rec, name)
    if sl is None:
        return None
    return hqp.human.metrics.path_deviation(rec.hand_position[sl], rec.hand_rotation[sl], tol=1e-3)


def end_error(rec: Recording, scenario: Scenario, name: str) -> tuple[float, float]:
    """TCP [m] and hand orientation [rad] error to the target at a movement's end (settled)."""
    last = rec.rows(name).stop - 1
    goal = scenario.waypoint(name.split("→")[1])
    return (float(np.linalg.norm(rec.hand_position[last] - goal.position)),
            geometry.rotation_angle(rec.hand_rotation[last], goal.rotation))


def fit_inputs(rec: Recording, scenario: Scenario, prefix: str = "",
               moves: tuple[str, ...] = ("E→A", "D→F"),
               levels: tuple[str, ...] = ("translation", "orientation")
               ) -> tuple[dict, dict, dict]:
    """What the calibration objectives read from one recording.

    Args:
        rec: The recording.
        scenario: The scene (the movements' targets).
        prefix: Put before every key (``"2 "`` for case 2).
        moves: The movements measured, when present.
        levels: The levels whose filter activity is measured, when present.

    Returns:
        ``prefix + move`` → (LI, DI) of its trajectory window
        (:func:`movement_metrics`); the same keys → (TCP [m], orientation
        [rad]) error at its end (:func:`end_error`); ``prefix + level`` → its
        :func:`filter_activity` (σ1, σ2, σ3).
    """
    metrics, ends = {}, {}
    for move in moves:
        d = movement_metrics(rec, move)
        if d is not None:
            metrics[prefix + move] = (d.li, d.di)
            ends[prefix + move] = end_error(rec, scenario, move)
    activity = {prefix + level: tuple(float(x) for x in a) for level in levels
                if (a := filter_activity(rec, level)) is not None}
    return metrics, ends, activity


def settle_phases(rec: Recording) -> dict[str, int]:
    """Movement name → number of settle steps applied after its trajectory."""
    steps = rec.settling & rec.applied
    return {name: int(np.count_nonzero(steps & (rec.movement == m)))
            for m, name in enumerate(rec.movement_names)}


def start_steps(rec: Recording) -> dict[str, int]:
    """Table VII: movement name → 1-based start step counting trajectory steps only.

    Settle steps are left out, so the starts depend only on the durations
    (steps per cm); ``"end"`` is the step after the last trajectory step.
    Movements that were not reached are missing.
    """
    traj = rec.applied & ~rec.settling
    before = np.concatenate([[0], np.cumsum(traj)])  # trajectory steps before each row
    out = {}
    for name, first in zip(rec.movement_names, rec.movement_starts(), strict=True):
        if first >= 0:
            out[name] = int(before[first]) + 1
    out["end"] = int(before[-1]) + 1
    return out


def filter_activity(rec: Recording, level: str) -> np.ndarray | None:
    """Share of trajectory steps whose filter damps each direction of a level.

    Over the sequence rows (the first movement from rest excluded), applied
    trajectory steps only (no settle steps). A direction p is damped at a
    step when its α² (``level_damping``) is > 0.

    Returns:
        (3,) fractions in [0, 1] for σ1, σ2, σ3 (NaN for a direction the
        level does not have), or None if the level is absent.
    """
    try:
        i = rec.level_index(level)
    except hqp.errors.InvalidInputError:
        return None
    rows = np.zeros(len(rec), dtype=bool)
    rows[sequence_rows(rec)] = True
    rows &= rec.applied & ~rec.settling
    alpha2 = rec.level_damping[rows, i, :3]
    if alpha2.shape[0] == 0:
        return None
    present = np.isfinite(alpha2)
    damped = np.where(present, alpha2, 0.0) > 0.0
    share = damped.sum(axis=0) / np.maximum(present.sum(axis=0), 1)
    return np.where(present.any(axis=0), share, np.nan)


def hand_angles(rec: Recording, rows: slice, base: np.ndarray) -> np.ndarray:
    """Hand yaw, pitch, roll relative to the grasp base [deg], unwrapped (k, 3)."""
    R = rec.hand_rotation[rows] @ base.T
    return np.degrees(np.unwrap(geometry.yaw_pitch_roll(R), axis=0))


def geodesic_angles(rec: Recording, rows: slice, base: np.ndarray, law: str) -> np.ndarray:
    """Yaw, pitch, roll [deg] along the geodesic between a movement's end orientations."""
    R0, R1 = rec.hand_rotation[rows][0], rec.hand_rotation[rows][-1]
    k = rec.hand_rotation[rows].shape[0]
    s = np.asarray(geometry.time_law(law)(np.linspace(0.0, 1.0, k)), float)
    R = geometry.geodesic(R0, R1, s) @ base.T
    return np.degrees(np.unwrap(geometry.yaw_pitch_roll(R), axis=0))


def level_spectrum(rec: Recording, level: str) -> np.ndarray | None:
    """The singular values of a named level (k, 3) over the sequence, or None."""
    try:
        i = rec.level_index(level)
    except hqp.errors.InvalidInputError:
        return None
    return rec.level_singular_values[sequence_rows(rec), i, :3]


__all__ = ["ORIENTATION_RUNS", "Experiment", "RunResult", "filter_activity", "fit_inputs",
           "geodesic_angles",
           "hand_angles", "level_spectrum", "movement_metrics", "movement_window",
           "sequence_rows", "settle_phases", "start_steps"]
