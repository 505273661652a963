"""The :class:`Recording` of a simulated run: preallocated buffers, metrics, .npz I/O.

:func:`simulate` records, for every visited configuration ``q_0 .. q_K``, the
state (hand pose, gaze point, the singular values of all tasks stacked, the
manipulability) and the scheme's step at that state (δq and one report per
level). The step of the last row is evaluated at the final state but not
applied (``applied[K]`` is False), so that every recorded state carries its
reports. Work per step is O(1): the arrays are preallocated.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hqp.errors import InvalidInputError
from hqp.human import metrics
from hqp.robot import Robot
from hqp.task import Task

#: Version of the .npz layout written by :meth:`Recording.save`.
FORMAT_VERSION = 1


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

        See :func:`hqp.human.metrics.movement_spans`.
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
        """LI and DI of one movement (:func:`hqp.human.metrics.path_deviation`).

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

