"""What an experiment produced, and the data derived from its recordings.

:class:`Experiment` and :class:`RunResult` are filled by
:func:`hqp_benchmarks.experiment.run_experiment` and read by
:mod:`~hqp_benchmarks.figures` and :mod:`~hqp_benchmarks.report`; they live
here so that neither of those imports :mod:`~hqp_benchmarks.experiment`
(which calls them): no import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import hqp
from hqp import geometry
from hqp.simulate import Recording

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


def movement_metrics(rec: Recording, name: str) -> hqp.metrics.PathDeviation | None:
    """LI/DI of a movement of a recording, None if absent or too short."""
    if name not in rec.movement_names:
        return None
    m = rec.movement_index(name)
    first, last = rec.movement_spans()[m]
    if first < 0 or last <= first:
        return None
    sl = slice(first, last + 1)
    return hqp.metrics.path_deviation(rec.hand_position[sl], rec.hand_rotation[sl], tol=1e-3)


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
    except hqp.InvalidInputError:
        return None
    return rec.level_singular_values[sequence_rows(rec), i, :3]


__all__ = ["ORIENTATION_RUNS", "Experiment", "RunResult", "geodesic_angles", "hand_angles",
           "level_spectrum", "movement_metrics", "sequence_rows"]
