"""Run the whole experiment and write its outputs (data, figures, animations, report).

Every run is independent: a run that fails (an :class:`hqp.HqpError` from a
step, or a scheme that cannot be built) is recorded as such, its partial data
are kept, and the other runs go on. Output problems (a folder that cannot be
written, a missing optional library) are collected too; the caller turns
them into a non-zero exit status.
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

import hqp
from hqp import geometry
from hqp.simulate import Recording, SimulationError

from .progress import Progress
from .runs import RunSpec, RunUnavailable, Settings, default_runs, run_one
from .scenario import (
    PointReach,
    Scenario,
    UnreachablePlacement,
    check_reachability,
    require_reachable,
)

QUICK_SEQUENCE = ("E", "A")
"""``--quick``: rest → E, then the single movement E→A."""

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


def prepare_output(out: str) -> None:
    """Create the output folders and check they can be written.

    Raises:
        OSError: With a message naming the folder and the reason.
    """
    try:
        for sub in ("", "data", "figures", "animations"):
            os.makedirs(os.path.join(out, sub), exist_ok=True)
        probe = os.path.join(out, ".write-test")
        with open(probe, "w", encoding="utf-8") as f:
            f.write("ok")
        os.remove(probe)
    except OSError as exc:
        raise OSError(f"cannot write results to {out!r}: {exc.strerror or exc}") from exc


def run_experiment(out: str, settings: Settings | None = None, scenario: Scenario | None = None,
                   quick: bool = False, runs: list[RunSpec] | None = None,
                   figures: bool = True, animations: bool = True, show_progress: bool = True,
                   command: str = "", settings_source: str = "") -> Experiment:
    """Run every scheme and case, write data, figures, animations and the report.

    Args:
        out: Output folder (created; must be writable, see :func:`prepare_output`).
        settings: Filters, gains and timing; :class:`Settings` defaults if None.
        scenario: The scene; :class:`Scenario` defaults if None.
        quick: Only the movement E→A (after rest → E), for smoke tests.
        runs: The runs; :func:`default_runs` if None.
        figures: Write the PNG figures.
        animations: Write the meshcat HTML animations.
        show_progress: Draw a progress bar on stderr.
        command: The command line, for the report.
        settings_source: Where the settings came from (a file), for the report;
            empty for the defaults.

    Returns:
        The :class:`Experiment`; ``report.md`` has been written into ``out``.

    Raises:
        OSError: The output folder cannot be written.
    """
    start = time.perf_counter()
    settings = settings or Settings()
    scenario = scenario or Scenario()
    prepare_output(out)
    robot = hqp.manikin(stature=1.75)
    q_rest = hqp.manikin_rest_configuration(robot)
    sequence = QUICK_SEQUENCE if quick else scenario.sequence
    exp = Experiment(out=out, mode="quick" if quick else "paper", settings=settings,
                     scenario=scenario, sequence=tuple(sequence), robot=robot, q_rest=q_rest,
                     command=command, settings_source=settings_source)
    specs = runs if runs is not None else default_runs(settings)
    bar = Progress(len(specs) + 1, "hqp-bench", enabled=show_progress)
    bar.update(0, "reachability")
    exp.reach = check_reachability(robot, scenario, q_rest)
    try:
        require_reachable(exp.reach)
    except UnreachablePlacement as exc:
        exp.reach_error = str(exc)
        exp.problems.append(f"unreachable placement: {exc}")
    for i, spec in enumerate(specs, start=1):
        bar.update(i, spec.label)  # i items done; the label names the one running
        exp.results.append(_run(exp, spec))
    bar.update(len(specs) + 1, "writing outputs")
    bar.close()
    _save_data(exp)
    if figures:
        from .figures import write_figures

        _guard(exp, "figures", lambda: write_figures(exp))
    if animations:
        from .figures import write_animations

        _guard(exp, "animations", lambda: write_animations(exp))
    _guard(exp, "settings.json", lambda: _write_text(os.path.join(out, "settings.json"),
                                                      settings.to_json() + "\n"))
    exp.elapsed = time.perf_counter() - start
    from .report import render

    _guard(exp, "report.md", lambda: _write_text(os.path.join(out, "report.md"), render(exp)))
    return exp


def _run(exp: Experiment, spec: RunSpec) -> RunResult:
    t0 = time.perf_counter()
    seq = exp.sequence if exp.mode == "quick" else None
    try:
        rec = run_one(spec, exp.robot, exp.q_rest, exp.scenario, exp.settings, sequence=seq)
    except RunUnavailable as exc:
        return RunResult(spec, "unavailable", error=str(exc), seconds=time.perf_counter() - t0)
    except SimulationError as exc:
        return RunResult(spec, "failed", recording=exc.recording,
                         error=f"{type(exc.cause).__name__}: {exc.cause}", movement=exc.movement,
                         row=exc.step, seconds=time.perf_counter() - t0)
    except hqp.HqpError as exc:  # building the scheme or the tasks failed
        return RunResult(spec, "failed", error=f"{type(exc).__name__}: {exc}",
                         seconds=time.perf_counter() - t0)
    except Exception as exc:  # a bug: keep the other runs, say so loudly
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return RunResult(spec, "failed", error=f"unexpected {tb}",
                         seconds=time.perf_counter() - t0)
    return RunResult(spec, "ok", recording=rec, seconds=time.perf_counter() - t0)


def _save_data(exp: Experiment) -> None:
    for r in exp.results:
        if r.recording is None:
            continue
        name = r.spec.label + (".partial" if r.status != "ok" else "") + ".npz"
        path = os.path.join(exp.out, "data", name)
        try:
            r.recording.save(path)
            r.data_file = os.path.join("data", name)
        except OSError as exc:
            exp.problems.append(f"could not write {path}: {exc}")


def _guard(exp: Experiment, what: str, fn) -> None:
    """Run an output step; record (not raise) what goes wrong."""
    try:
        fn()
    except ImportError as exc:
        exp.problems.append(f"{what} skipped: {exc}")
    except OSError as exc:
        exp.problems.append(f"could not write {what}: {exc}")
    except Exception as exc:  # a plotting bug must not lose the data and report
        exp.problems.append(f"{what} failed: {type(exc).__name__}: {exc}")


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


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


__all__ = ["Experiment", "RunResult", "prepare_output", "run_experiment"]
