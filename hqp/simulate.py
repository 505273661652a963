"""Closed-loop simulation of task trajectories through any scheme, and its Recording.

A run is a list of :class:`Movement` objects. A movement holds one
:class:`TaskTrajectory` per task it drives; all of them have the same number
of steps ``n`` and give ``n + 1`` desired samples (sample 0 is the start,
sample ``n`` the end). Before step ``i`` of a movement (``i = 0 .. n-1``) each
task's target is set to sample ``i + 1``, the next desired value, and the
scheme is asked for δq with the tasks' own gains (keep them at 1, see
:class:`hqp.Task`). After the last step a short *settle* phase holds the final
targets until every task error is below a tolerance, for at most a few steps.

Build trajectories with :func:`straight_line_trajectory` (TCP translation),
:func:`geodesic_trajectory` (hand orientation, the SO(3) geodesic) and
:func:`shift_trajectory` (a gaze point moving to the next target), all on one
time law (minimum jerk by default), or with :func:`reach` and
:func:`reach_sequence` for whole waypoint sequences. The default duration is
proportional to the straight-line distance, ``steps = round(steps_per_cm ×
distance [cm])``: the paper's Table VII uses one step per cm.

:func:`simulate` records, for every visited configuration ``q_0 .. q_K``, the
state (hand pose, gaze point, the singular values of all tasks stacked, the
manipulability) and the scheme's step at that state (δq and one report per
level). The step of the last row is evaluated at the final state but not
applied (``applied[K]`` is False), so that every recorded state carries its
reports. Work per step is O(1): the arrays are preallocated.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hqp import geometry, metrics
from hqp.errors import HqpError, InvalidInputError
from hqp.problem import StepProblem
from hqp.robot import Robot
from hqp.task import Task

__all__ = [
    "Movement",
    "Recording",
    "SimulationError",
    "TaskTrajectory",
    "Waypoint",
    "geodesic_trajectory",
    "hold_trajectory",
    "reach",
    "reach_sequence",
    "shift_trajectory",
    "simulate",
    "steps_for_distance",
    "straight_line_trajectory",
]

#: Version of the .npz layout written by :meth:`Recording.save`.
FORMAT_VERSION = 1


class SimulationError(HqpError):
    """A scheme failed during :func:`simulate`.

    Attributes:
        recording: What was recorded up to the failure (the failing state is
            the last row, with NaN step fields); never None.
        movement: Name of the movement that was running.
        step: Row index of the failing state.
        cause: The exception the scheme raised.
    """

    def __init__(self, message: str, recording: Recording, movement: str, step: int,
                 cause: BaseException):
        super().__init__(message)
        self.recording = recording
        self.movement = movement
        self.step = step
        self.cause = cause


# ---------------------------------------------------------------- trajectories
class TaskTrajectory:
    """The desired targets of one task along one movement.

    Args:
        task: The task whose target is set (``task.set_target``).
        samples: Either a sequence of ``steps + 1`` targets, or a callable
            ``i -> target`` for ``i = 0 .. steps``.
        steps: Number of steps n (required with a callable; ``len(samples) - 1``
            otherwise).

    Raises:
        InvalidInputError: Missing or inconsistent ``steps``, or not a task.
    """

    def __init__(self, task: Task, samples: Callable[[int], Any] | Sequence[Any],
                 steps: int | None = None):
        if not isinstance(task, Task):
            raise InvalidInputError(f"TaskTrajectory needs an hqp.Task, got {type(task).__name__}")
        self.task = task
        if callable(samples):
            if steps is None:
                raise InvalidInputError("TaskTrajectory with a callable needs steps=n")
            self._fn = samples
            self._table = None
        else:
            table = list(samples)
            if len(table) < 1:
                raise InvalidInputError("TaskTrajectory needs at least one sample")
            if steps is not None and steps != len(table) - 1:
                raise InvalidInputError(f"steps={steps} but {len(table)} samples were given; "
                                        "expected steps + 1 samples")
            steps = len(table) - 1
            self._fn = None
            self._table = table
        if int(steps) != steps or steps < 0:
            raise InvalidInputError(f"steps must be an integer >= 0, got {steps!r}")
        self.steps = int(steps)

    def target(self, i: int) -> Any:
        """The desired target at sample ``i`` (0 = start, ``steps`` = end)."""
        if not 0 <= i <= self.steps:
            raise InvalidInputError(f"sample {i} outside 0..{self.steps}")
        return self._table[i] if self._table is not None else self._fn(i)

    @property
    def final(self) -> Any:
        """The last sample (the movement's end target)."""
        return self.target(self.steps)

    def __len__(self) -> int:
        return self.steps

    def __repr__(self) -> str:
        return f"TaskTrajectory({self.task.label!r}, steps={self.steps})"


def _law(time_law: str | Callable[[Any], Any]) -> Callable[[Any], Any]:
    return geometry.time_law(time_law) if isinstance(time_law, str) else time_law


def _parameters(steps: int, time_law) -> np.ndarray:
    """Path parameters s_i = s(i / n), i = 0..n (n + 1,); s = 1 for n = 0."""
    if steps == 0:
        return np.ones(1)
    return np.asarray(_law(time_law)(np.arange(steps + 1) / steps), dtype=float)


def straight_line_trajectory(task: Task, start, end, steps: int,
                             time_law: str | Callable = "minimum_jerk") -> TaskTrajectory:
    """Samples on the segment ``start → end`` on a time law (a TCP translation).

    Args:
        task: A task whose target is a point (3,) [m], e.g. ``translation``.
        start: Start point (3,) [m].
        end: End point (3,) [m].
        steps: Number of steps n; sample i is at ``s(i / n)``.
        time_law: ``"minimum_jerk"`` (default), ``"linear"`` or a callable τ → s.
    """
    points = geometry.straight_line(start, end, _parameters(steps, time_law))
    return TaskTrajectory(task, list(points))


def geodesic_trajectory(task: Task, start, end, steps: int,
                        time_law: str | Callable = "minimum_jerk") -> TaskTrajectory:
    """Samples on the SO(3) geodesic ``start → end`` on a time law (a hand orientation).

    Args:
        task: A task whose target is a rotation (3, 3), e.g. ``orientation``.
        start: Start rotation (3, 3).
        end: End rotation (3, 3).
        steps: Number of steps n; sample i is ``R0 exp(s(i/n) log(R0ᵀR1))``.
        time_law: As :func:`straight_line_trajectory`.
    """
    rotations = geometry.geodesic(start, end, _parameters(steps, time_law))
    return TaskTrajectory(task, list(rotations))


def hold_trajectory(task: Task, target, steps: int) -> TaskTrajectory:
    """A constant target for ``steps`` steps."""
    return TaskTrajectory(task, lambda i: target, steps=steps)


def shift_trajectory(task: Task, start, end, steps: int, lead: float = 0.25,
                     time_law: str | Callable = "minimum_jerk") -> TaskTrajectory:
    """A point that moves from ``start`` to ``end`` during the first ``lead`` of the steps.

    Used for the gaze: the head turns to the next target at the start of a
    reach (it leads the hand), then holds it.

    Args:
        task: A task whose target is a point (3,) [m], e.g. ``gaze``.
        start: Previous target point (3,) [m].
        end: Next target point (3,) [m].
        steps: Number of steps n of the movement.
        lead: Fraction of the movement, in (0, 1], over which the point
            moves; the shift takes ``max(1, round(lead · n))`` steps.
        time_law: As :func:`straight_line_trajectory`.
    """
    if not 0.0 < lead <= 1.0:
        raise InvalidInputError(f"lead must be in (0, 1], got {lead!r}")
    if steps == 0:
        return TaskTrajectory(task, [np.asarray(end, float)])
    shift = max(1, round(lead * steps))
    moving = geometry.straight_line(start, end, _parameters(shift, time_law))
    samples = list(moving) + [moving[-1]] * (steps - shift)
    return TaskTrajectory(task, samples)


def steps_for_distance(distance: float, steps_per_cm: float = 1.0, min_steps: int = 1) -> int:
    """Number of steps of a movement of ``distance`` metres: ``round(steps_per_cm · cm)``.

    The paper's Table VII moves the hand one centimetre per step.

    Args:
        distance: Straight-line distance [m].
        steps_per_cm: Steps per centimetre (> 0).
        min_steps: Lower bound on the result (>= 1).
    """
    if not (math.isfinite(steps_per_cm) and steps_per_cm > 0):
        raise InvalidInputError(f"steps_per_cm must be > 0, got {steps_per_cm!r}")
    if not (math.isfinite(distance) and distance >= 0):
        raise InvalidInputError(f"distance must be finite and >= 0 [m], got {distance!r}")
    return max(int(min_steps), int(round(steps_per_cm * 100.0 * distance)))


@dataclass
class Movement:
    """One phase of a run: task trajectories that share a step count.

    Attributes:
        name: Label (e.g. ``"E→A"``).
        trajectories: One trajectory per task driven, all with the same steps.
        settle: Whether a settle phase follows the movement.
    """

    name: str
    trajectories: list[TaskTrajectory]
    settle: bool = True

    def __post_init__(self) -> None:
        self.trajectories = list(self.trajectories)
        if not self.trajectories:
            raise InvalidInputError(f"movement {self.name!r} has no trajectory")
        counts = {t.steps for t in self.trajectories}
        if len(counts) != 1:
            raise InvalidInputError(f"movement {self.name!r}: trajectories have different step "
                                    f"counts {sorted(counts)}; give them all the same steps")
        tasks = [id(t.task) for t in self.trajectories]
        if len(set(tasks)) != len(tasks):
            raise InvalidInputError(f"movement {self.name!r}: two trajectories drive one task")

    @property
    def steps(self) -> int:
        """Number of steps n."""
        return self.trajectories[0].steps


@dataclass(frozen=True)
class Waypoint:
    """A hand pose to reach.

    Attributes:
        name: Label (e.g. ``"A"``).
        position: TCP position (3,) [m], world.
        rotation: Hand orientation (3, 3), world.
    """

    name: str
    position: np.ndarray
    rotation: np.ndarray


def reach(start: Waypoint, end: Waypoint, *, translation: Task, orientation: Task | None = None,
          gaze: Task | None = None, gaze_from=None, steps: int | None = None,
          steps_per_cm: float = 1.0, time_law: str | Callable = "minimum_jerk",
          gaze_lead: float = 0.25, name: str | None = None) -> Movement:
    """One reach: straight TCP line, orientation geodesic, gaze on the target.

    Args:
        start: Where the hand starts.
        end: Where it goes.
        translation: The TCP translation task.
        orientation: The hand orientation task, or None.
        gaze: The gaze task, or None; its point shifts from ``gaze_from``
            (default ``start.position``) to ``end.position``.
        gaze_from: Previous gaze point (3,) [m].
        steps: Duration in steps; default :func:`steps_for_distance`.
        steps_per_cm: Steps per cm of straight-line distance.
        time_law: ``"minimum_jerk"``, ``"linear"`` or a callable, shared by
            translation and rotation.
        gaze_lead: See :func:`shift_trajectory`.
        name: Label; ``"start→end"`` by default.
    """
    p0, p1 = np.asarray(start.position, float), np.asarray(end.position, float)
    n = steps if steps is not None else steps_for_distance(float(np.linalg.norm(p1 - p0)),
                                                            steps_per_cm)
    trajs = [straight_line_trajectory(translation, p0, p1, n, time_law)]
    if orientation is not None:
        trajs.append(geodesic_trajectory(orientation, start.rotation, end.rotation, n, time_law))
    if gaze is not None:
        origin = p0 if gaze_from is None else np.asarray(gaze_from, float)
        trajs.append(shift_trajectory(gaze, origin, p1, n, gaze_lead, time_law))
    return Movement(name or f"{start.name}→{end.name}", trajs)


def reach_sequence(start: Waypoint, waypoints: Iterable[Waypoint], *, translation: Task,
                   orientation: Task | None = None, gaze: Task | None = None, gaze_from=None,
                   steps_per_cm: float = 1.0, time_law: str | Callable = "minimum_jerk",
                   gaze_lead: float = 0.25, first_steps: int | None = None) -> list[Movement]:
    """Reaches from ``start`` through every waypoint in turn (see :func:`reach`).

    Args:
        start: The initial hand pose (e.g. at the rest posture).
        waypoints: The poses to visit, in order.
        translation: The TCP translation task.
        orientation: The hand orientation task, or None.
        gaze: The gaze task, or None.
        gaze_from: Initial gaze point; default the start position.
        steps_per_cm: Steps per cm of straight-line distance (see :func:`reach`).
        time_law: The time law shared by every trajectory.
        gaze_lead: Fraction of each movement over which the gaze shifts.
        first_steps: Duration of the first movement (from ``start``); default
            from its distance.

    Returns:
        One movement per waypoint.
    """
    moves = []
    here, look = start, gaze_from
    for k, wp in enumerate(waypoints):
        moves.append(reach(here, wp, translation=translation, orientation=orientation, gaze=gaze,
                           gaze_from=look, steps=first_steps if k == 0 else None,
                           steps_per_cm=steps_per_cm, time_law=time_law, gaze_lead=gaze_lead))
        here, look = wp, wp.position
    return moves


# ------------------------------------------------------------------ recording
@dataclass
class Recording:
    """Everything recorded by :func:`simulate`, one row per visited state.

    Rows ``k = 0 .. K``: the state ``q_k`` and the scheme's step at it. ``K``
    steps were applied; the last row's step is evaluated, not applied.

    Attributes:
        time: (K+1,) [s], ``k · dt``.
        q: (K+1, nq) configurations [rad].
        dq: (K+1, nv) step computed at each state [rad].
        applied: (K+1,) bool, whether ``dq`` was integrated.
        movement: (K+1,) int, index into ``movement_names`` of the movement
            whose step the row computes (the last row: the last movement).
        settling: (K+1,) bool, the row's step belongs to a settle phase.
        hand_position: (K+1, 3) TCP position [m] (NaN without a translation task).
        hand_rotation: (K+1, 3, 3) hand orientation (NaN without an orientation task).
        gaze_point: (K+1, 3) point of the sight line nearest the gaze target [m].
        task_labels: Labels of the tasks, in stack order (T).
        task_errors: (K+1, T) ‖e‖ of each task toward the row's targets [m or rad].
        targets: Task label → (K+1, ...) target used at each row.
        level_names: Names of the priority levels (L).
        residuals: (K+1, L) ‖J_i δq − δX_i‖ per level.
        level_singular_values: (K+1, L, P) singular values of each level's
            projected Jacobian, NaN-padded to P = largest level dimension.
        level_damping: (K+1, L, P) α² applied to them, NaN-padded.
        level_rank: (K+1, L) rank per level.
        active_bounds: (K+1, L) number of active joint bounds per level (hqp).
        qp_iterations: (K+1, L) QP iterations per level (0 when no QP ran).
        global_singular_values: (K+1, m) singular values of every task's
            Jacobian stacked (m = total task rows, in the scheme's metric W).
        manipulability: (K+1,) product of those singular values.
        step_time: (K+1,) wall time of the scheme's step [s].
        movement_names: Names of the movements, in order.
        joint_names: One name per velocity index (nv).
        meta: Free-form description (scheme, filters, dt, ...), JSON-able.
    """

    time: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    applied: np.ndarray
    movement: np.ndarray
    settling: np.ndarray
    hand_position: np.ndarray
    hand_rotation: np.ndarray
    gaze_point: np.ndarray
    task_labels: list[str]
    task_errors: np.ndarray
    targets: dict[str, np.ndarray]
    level_names: list[str]
    residuals: np.ndarray
    level_singular_values: np.ndarray
    level_damping: np.ndarray
    level_rank: np.ndarray
    active_bounds: np.ndarray
    qp_iterations: np.ndarray
    global_singular_values: np.ndarray
    manipulability: np.ndarray
    step_time: np.ndarray
    movement_names: list[str]
    joint_names: list[str]
    meta: dict = field(default_factory=dict)

    _ARRAYS = ("time", "q", "dq", "applied", "movement", "settling", "hand_position",
               "hand_rotation", "gaze_point", "task_errors", "residuals",
               "level_singular_values", "level_damping", "level_rank", "active_bounds",
               "qp_iterations", "global_singular_values", "manipulability", "step_time")
    _LISTS = ("task_labels", "level_names", "movement_names", "joint_names")

    # ------------------------------------------------------------- access
    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def steps(self) -> int:
        """Number of applied steps K."""
        return int(np.count_nonzero(self.applied))

    def movement_spans(self) -> list[tuple[int, int]]:
        """(first, last) row of each movement, last inclusive.

        See :func:`hqp.metrics.movement_spans`.
        """
        return metrics.movement_spans(self.movement, len(self.movement_names))

    def movement_starts(self) -> np.ndarray:
        """First row of each movement (M,) (Table VII's beginning times, 0-based)."""
        return metrics.movement_starts(self.movement, len(self.movement_names))

    def movement_index(self, name: str) -> int:
        """Index of a movement by name."""
        try:
            return self.movement_names.index(name)
        except ValueError:
            raise InvalidInputError(f"no movement {name!r}; movements: "
                                    f"{', '.join(self.movement_names)}") from None

    def rows(self, movement: int | str) -> slice:
        """Rows of one movement's path, its end state included."""
        m = self.movement_index(movement) if isinstance(movement, str) else int(movement)
        first, last = self.movement_spans()[m]
        return slice(first, last + 1)

    def deviation(self, movement: int | str, reference: str = "line",
                  tol: float = 1e-9) -> metrics.PathDeviation:
        """LI and DI of one movement (:func:`hqp.metrics.path_deviation`).

        Args:
            movement: Index or name.
            reference: ``"line"`` or ``"segment"``.
            tol: End distances [m] and angles [rad] at or below this make LI
                or DI undefined (NaN); raise it (e.g. 1e-3) for movements
                whose targets share an orientation but whose recorded ends
                differ by a small lag.
        """
        sl = self.rows(movement)
        return metrics.path_deviation(self.hand_position[sl], self.hand_rotation[sl],
                                      reference=reference, tol=tol)

    def deviations(self, reference: str = "line",
                   tol: float = 1e-9) -> dict[str, metrics.PathDeviation]:
        """LI and DI of every movement that was recorded, by name (see :meth:`deviation`)."""
        out = {}
        spans = self.movement_spans()
        for m, name in enumerate(self.movement_names):
            first, last = spans[m]
            if first < 0 or last <= first:
                continue
            out[name] = self.deviation(m, reference, tol)
        return out

    def level_index(self, name: str) -> int:
        """Index of the first level whose name contains ``name``."""
        for i, lv in enumerate(self.level_names):
            if name in lv:
                return i
        raise InvalidInputError(f"no level named like {name!r}; levels: "
                                f"{', '.join(self.level_names)}")

    # --------------------------------------------------------------- I/O
    def save(self, path: str | os.PathLike) -> str:
        """Write the recording to a compressed ``.npz`` file.

        Args:
            path: Destination; ``.npz`` is appended by numpy if missing.

        Returns:
            The path written.

        Raises:
            OSError: The file cannot be written.
        """
        path = os.fspath(path)
        if not path.endswith(".npz"):
            path += ".npz"
        arrays = {name: getattr(self, name) for name in self._ARRAYS}
        for name in self._LISTS:
            arrays[name] = np.array(getattr(self, name), dtype=str)
        target_keys = list(self.targets)
        for i, key in enumerate(target_keys):
            arrays[f"target_{i}"] = self.targets[key]
        header = {"format": FORMAT_VERSION, "target_keys": target_keys, "meta": self.meta}
        arrays["header"] = np.array(json.dumps(header, default=_json_default))
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Recording:
        """Read a recording written by :meth:`save`.

        Raises:
            InvalidInputError: The file is not a recording of a known format.
        """
        with np.load(os.fspath(path), allow_pickle=False) as data:
            if "header" not in data:
                raise InvalidInputError(f"{os.fspath(path)!r} is not an hqp Recording (.npz "
                                        "written by Recording.save)")
            header = json.loads(str(data["header"]))
            if header.get("format") != FORMAT_VERSION:
                raise InvalidInputError(f"{os.fspath(path)!r} has recording format "
                                        f"{header.get('format')!r}; expected {FORMAT_VERSION}")
            kwargs: dict[str, Any] = {name: np.array(data[name]) for name in cls._ARRAYS}
            for name in cls._LISTS:
                kwargs[name] = [str(s) for s in data[name]]
            kwargs["targets"] = {key: np.array(data[f"target_{i}"])
                                 for i, key in enumerate(header["target_keys"])}
            kwargs["meta"] = header.get("meta", {})
        return cls(**kwargs)

    def to_dataframe(self):
        """One row per recorded state as a :class:`pandas.DataFrame`.

        Columns: time, movement (name), settling, applied, ``q_<joint>``,
        ``dq_<joint>``, hand x/y/z, gaze point, ``error_<task>``,
        ``residual_<level>``, ``sigma_<level>_<i>``, ``global_sigma_<i>``,
        manipulability.

        Raises:
            ImportError: pandas is not installed.
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("Recording.to_dataframe needs pandas, which is not installed; "
                              "install it with `pip install pandas`, or use the numpy arrays "
                              "of the Recording directly") from exc
        cols: dict[str, np.ndarray] = {
            "time": self.time,
            "movement": np.array(self.movement_names, dtype=object)[self.movement]
            if self.movement_names else self.movement,
            "settling": self.settling,
            "applied": self.applied,
        }
        for j, name in enumerate(self.joint_names):
            cols[f"q_{name}"] = self.q[:, j]
        for j, name in enumerate(self.joint_names):
            cols[f"dq_{name}"] = self.dq[:, j]
        for a, axis in enumerate("xyz"):
            cols[f"hand_{axis}"] = self.hand_position[:, a]
        for a, axis in enumerate("xyz"):
            cols[f"gaze_{axis}"] = self.gaze_point[:, a]
        for t, label in enumerate(self.task_labels):
            cols[f"error_{label}"] = self.task_errors[:, t]
        for i, lv in enumerate(self.level_names):
            cols[f"residual_{lv}"] = self.residuals[:, i]
            for p in range(self.level_singular_values.shape[2]):
                cols[f"sigma_{lv}_{p + 1}"] = self.level_singular_values[:, i, p]
        for p in range(self.global_singular_values.shape[1]):
            cols[f"global_sigma_{p + 1}"] = self.global_singular_values[:, p]
        cols["manipulability"] = self.manipulability
        return pd.DataFrame(cols)


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


# ----------------------------------------------------------------- simulate
def record_kinematics(buf, row: int, robot: Robot, jacobians: list[np.ndarray],
                      W: np.ndarray | None, tcp, hand_frame_id: int | None, gaze) -> None:
    """Fill one row of a recording buffer with what the robot's state shows.

    The global singular values of the stacked task Jacobians (in the metric
    W), the manipulability (their product; 0 when there are more rows than
    dof), the TCP position, the hand orientation and the gaze point, read at
    the robot's last :meth:`Robot.update`. Shared by :func:`simulate` and the
    play-back's recording of a captured trajectory, so both measure alike.

    Args:
        buf: Buffers with ``global_singular_values``, ``manipulability``,
            ``hand_position``, ``hand_rotation`` and ``gaze_point`` arrays.
        row: The row to fill.
        robot: The robot, updated at the row's configuration.
        jacobians: Every task's Jacobian (m_i, nv) in the global task.
        W: Joint-space metric or None.
        tcp: The translation task giving the hand point, or None.
        hand_frame_id: Frame of the hand orientation, or None.
        gaze: The gaze task, or None.
    """
    J = np.vstack(jacobians)
    sigma = metrics.singular_values(J, W)
    buf.global_singular_values[row, :sigma.size] = sigma
    buf.manipulability[row] = float(np.prod(sigma)) if J.shape[0] <= robot.nv else 0.0
    if tcp is not None:
        buf.hand_position[row] = tcp.position(robot)
    if hand_frame_id is not None:
        buf.hand_rotation[row] = robot.frame_placement(hand_frame_id).rotation
    if gaze is not None:
        buf.gaze_point[row] = gaze.gaze_point(robot)


class _Buffers:
    """Preallocated arrays for at most ``capacity`` rows."""

    def __init__(self, capacity: int, robot: Robot, tasks: list[Task], L: int, P: int, m: int):
        k, nq, nv = capacity, robot.nq, robot.nv
        nan = np.nan
        self.time = np.zeros(k)
        self.q = np.full((k, nq), nan)
        self.dq = np.full((k, nv), nan)
        self.applied = np.zeros(k, dtype=bool)
        self.movement = np.zeros(k, dtype=np.int64)
        self.settling = np.zeros(k, dtype=bool)
        self.hand_position = np.full((k, 3), nan)
        self.hand_rotation = np.full((k, 3, 3), nan)
        self.gaze_point = np.full((k, 3), nan)
        self.task_errors = np.full((k, len(tasks)), nan)
        self.targets: dict[str, np.ndarray] = {}
        self.residuals = np.full((k, L), nan)
        self.level_singular_values = np.full((k, L, P), nan)
        self.level_damping = np.full((k, L, P), nan)
        self.level_rank = np.zeros((k, L), dtype=np.int64)
        self.active_bounds = np.zeros((k, L), dtype=np.int64)
        self.qp_iterations = np.zeros((k, L), dtype=np.int64)
        self.global_singular_values = np.full((k, m), nan)
        self.manipulability = np.full(k, nan)
        self.step_time = np.full(k, nan)
        self.rows = 0

    def target_array(self, label: str, value: np.ndarray, capacity: int) -> np.ndarray:
        arr = self.targets.get(label)
        if arr is None:
            arr = np.full((capacity, *value.shape), np.nan)
            self.targets[label] = arr
        return arr


def _find(tasks: Sequence[Task], kind: str) -> Task | None:
    return next((t for t in tasks if getattr(t, "name", "") == kind), None)


def simulate(robot: Robot, scheme, trajectories: Movement | Sequence[Movement]
             | Sequence[TaskTrajectory], q0: np.ndarray, *, dt: float = 0.01,
             settle_tolerance: float = 1e-3, settle_max_steps: int = 10,
             tcp: Task | None = None, hand: Task | None = None, gaze: Task | None = None,
             global_tasks: Sequence[Task] | None = None, meta: dict | None = None,
             progress: Callable[[int, int], None] | None = None) -> Recording:
    """Run task trajectories through a scheme in closed loop and record everything.

    Args:
        robot: The robot the scheme was built for.
        scheme: Any :class:`hqp.Scheme` (``scheme.step(q)`` → StepResult).
        trajectories: One :class:`Movement`, a list of them, or a list of
            :class:`TaskTrajectory` (taken as one movement named ``"move"``).
        q0: Start configuration (nq,).
        dt: Time per step [s] (only labels the time axis).
        settle_tolerance: A settle phase ends once every driven task's
            ``‖e‖`` is at most this [m or rad].
        settle_max_steps: Cap on each settle phase (0 disables settling).
        tcp: Translation task whose point is recorded as the hand position;
            default the first ``translation`` task of the scheme's stack.
        hand: Orientation task whose frame is recorded as the hand
            orientation; default the first ``orientation`` task.
        gaze: Gaze task whose gaze point is recorded; default the first
            ``gaze`` task.
        global_tasks: Tasks whose Jacobians, stacked, give the recorded global
            singular values and manipulability; default every task of the
            stack (leave out e.g. a posture task).
        meta: Extra description stored with the recording.
        progress: Called as ``progress(rows_done, capacity)`` after each row.

    Returns:
        The :class:`Recording`.

    Raises:
        SimulationError: The scheme raised an HqpError; the exception holds
            the recording up to the failure, the movement and the row.
        InvalidInputError: Bad trajectories or options.
    """
    moves = _as_movements(trajectories)
    if settle_max_steps < 0 or int(settle_max_steps) != settle_max_steps:
        raise InvalidInputError(f"settle_max_steps must be an integer >= 0, got "
                                f"{settle_max_steps!r}")
    if not (dt > 0 and math.isfinite(dt)):
        raise InvalidInputError(f"dt must be > 0 [s], got {dt!r}")
    stack_tasks = list(scheme.stack.tasks)
    known = {id(t) for t in stack_tasks}
    for mv in moves:
        for tr in mv.trajectories:
            if id(tr.task) not in known:
                raise InvalidInputError(f"movement {mv.name!r} drives task {tr.task!r}, which is "
                                        "not in the scheme's stack")
    tcp = tcp or _find(stack_tasks, "translation")
    hand = hand or _find(stack_tasks, "orientation")
    gaze = gaze or _find(stack_tasks, "gaze")
    hand_fid = robot.frame_id(hand.frame) if hand is not None else None

    levels = scheme.stack.levels
    L = len(levels)
    P = max(lv.dim for lv in levels)
    global_tasks = list(global_tasks) if global_tasks is not None else stack_tasks
    in_global = [any(t is g for g in global_tasks) for t in stack_tasks]
    if sum(in_global) != len(global_tasks):
        raise InvalidInputError("global_tasks must be tasks of the scheme's stack")
    m = sum(t.dim for t in global_tasks)
    capacity = sum(mv.steps + (settle_max_steps if mv.settle else 0) for mv in moves) + 1
    buf = _Buffers(capacity, robot, stack_tasks, L, P, m)
    labels = [t.label for t in stack_tasks]

    q = robot.check_configuration(q0).copy()
    names = [mv.name for mv in moves]
    info = {"scheme": getattr(scheme, "name", type(scheme).__name__), "dt": dt,
            "settle_tolerance": settle_tolerance, "settle_max_steps": settle_max_steps,
            "levels": [lv.name for lv in levels], **(meta or {})}

    def record(m_index: int, settling: bool, apply: bool) -> np.ndarray:
        k = buf.rows
        buf.time[k] = k * dt
        buf.q[k] = q
        buf.movement[k] = m_index
        buf.settling[k] = settling
        for t in stack_tasks:
            tgt = getattr(t, "target", None)
            if tgt is not None:
                val = np.asarray(tgt, float)
                buf.target_array(t.label, val, capacity)[k] = val
        start = time.perf_counter()
        try:
            res = scheme.step(q)
        except HqpError as exc:
            buf.rows += 1
            try:
                _state(k)
            except HqpError:
                pass  # the state itself cannot be evaluated; q is recorded anyway
            rec = _finish(buf, labels, levels, names, robot, info)
            raise SimulationError(
                f"scheme {info['scheme']!r} failed in movement {names[m_index]!r} at row {k} "
                f"(t = {k * dt:.2f} s): {type(exc).__name__}: {exc}",
                recording=rec, movement=names[m_index], step=k, cause=exc) from exc
        buf.step_time[k] = time.perf_counter() - start
        buf.dq[k] = res.dq
        buf.applied[k] = apply
        for i, rep in enumerate(res.levels[:L]):
            buf.residuals[k, i] = rep.residual
            s = np.asarray(rep.singular_values, float)[:P]
            buf.level_singular_values[k, i, :s.size] = s
            d = np.asarray(rep.damping, float)[:P]
            buf.level_damping[k, i, :d.size] = d
            buf.level_rank[k, i] = rep.rank
            buf.active_bounds[k, i] = len(rep.active_bounds)
            buf.qp_iterations[k, i] = rep.iterations
        _state(k, res.problem)
        buf.rows += 1
        if progress is not None:
            progress(buf.rows, capacity)
        return res.dq

    def _state(k: int, problem: StepProblem | None = None) -> None:
        """Kinematic quantities at q (row k), read from the step's problem when there is one."""
        if problem is None or problem.q is None or len(problem.tasks) != len(stack_tasks):
            _evaluated_state(k)
            return
        robot.update(q)  # the scheme may have left the cache elsewhere
        Js = []
        for t_i, (t, rows) in enumerate(zip(stack_tasks, problem.tasks, strict=True)):
            if in_global[t_i]:
                J = problem.J[rows.start:rows.stop]
                Js.append(J if t.weight == 1.0 else J / math.sqrt(t.weight))
            e = problem.errors[rows.start:rows.stop]
            buf.task_errors[k, t_i] = math.sqrt(float(e @ e))
        record_kinematics(buf, k, robot, Js, problem.metric, tcp, hand_fid, gaze)

    def _evaluated_state(k: int) -> None:
        """:func:`_state` by evaluating the tasks (the row of a failed step)."""
        robot.update(q)
        Js = []
        for t_i, t in enumerate(stack_tasks):
            term = t.evaluate(robot)
            if in_global[t_i]:
                Js.append(np.asarray(term.jacobian, float))
            buf.task_errors[k, t_i] = float(np.linalg.norm(term.error))
        record_kinematics(buf, k, robot, Js, scheme.metric(q), tcp, hand_fid, gaze)

    def errors_small(move: Movement) -> bool:
        robot.update(q)
        return all(float(np.linalg.norm(tr.task.evaluate(robot).error)) <= settle_tolerance
                   for tr in move.trajectories)

    for m_index, move in enumerate(moves):
        for i in range(move.steps):
            for tr in move.trajectories:
                tr.task.set_target(tr.target(i + 1))
            dq = record(m_index, False, True)
            q = robot.integrate(q, dq)
        if move.steps == 0:
            for tr in move.trajectories:
                tr.task.set_target(tr.final)
        if move.settle:
            for _ in range(settle_max_steps):
                if errors_small(move):
                    break
                dq = record(m_index, True, True)
                q = robot.integrate(q, dq)
    # The final state, with the step the scheme would take there.
    record(len(moves) - 1, bool(moves[-1].settle and settle_max_steps), False)
    return _finish(buf, labels, levels, names, robot, info)


def _as_movements(trajectories) -> list[Movement]:
    if isinstance(trajectories, Movement):
        return [trajectories]
    items = list(trajectories)
    if not items:
        raise InvalidInputError("simulate needs at least one movement or trajectory")
    if all(isinstance(t, TaskTrajectory) for t in items):
        return [Movement("move", items)]
    if all(isinstance(t, Movement) for t in items):
        return items
    raise InvalidInputError("trajectories must be a Movement, a list of Movements or a list of "
                            "TaskTrajectory objects")


def _finish(buf: _Buffers, labels, levels, names, robot: Robot, info: dict) -> Recording:
    k = buf.rows
    arrays = {name: np.array(getattr(buf, name)[:k]) for name in Recording._ARRAYS}
    return Recording(
        **arrays,
        task_labels=list(labels),
        targets={key: np.array(v[:k]) for key, v in buf.targets.items()},
        level_names=[lv.name for lv in levels],
        movement_names=list(names),
        joint_names=list(robot.joint_names),
        meta=dict(info),
    )
