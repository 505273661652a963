"""Task trajectories for closed-loop simulation: straight lines, geodesics, reaches.

Build trajectories with :func:`straight_line_trajectory` (TCP translation),
:func:`geodesic_trajectory` (hand orientation, the SO(3) geodesic) and
:func:`shift_trajectory` (a gaze point moving to the next target), all on one
time law (minimum jerk by default), or with :func:`reach` and
:func:`reach_sequence` for whole waypoint sequences. The default duration is
proportional to the straight-line distance, ``steps = round(steps_per_cm ×
distance [cm])``: the paper's Table VII uses one step per cm.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hqp.errors import InvalidInputError
from hqp.human import geometry
from hqp.task import Task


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

