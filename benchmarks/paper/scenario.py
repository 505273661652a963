"""The paper's scene: the points of Table I on a table in front of the seated manikin.

Conventions (the paper gives neither Fig. 1 nor the table's placement, so
these are our choices, all configurable):

Paper frame → manikin world (:class:`Placement`)
    The paper's X axis points to the subject's right, Y away from the
    subject, both in the table plane; θ is the hand yaw about the vertical,
    positive counter-clockwise seen from above (this frame is right-handed
    with z up). The manikin world has x forward, y to the left, z up, origin
    at the hip-centre midpoint on the seat. So a table point (X, Y) [cm] goes
    to ``world = origin + (Y, −X, 0) / 100 + (0, 0, height)`` [m] (for
    ``yaw = 0``). The default origin puts E, the point nearest the subject,
    34 cm in front of the hip centres and 10 cm to the right of the midline
    (between the midline and the right shoulder, 22.7 cm to the right), and
    the TCP plane 24 cm above the hip centres: a table top about 22 cm above
    the hip joints (~30 cm above the seat) with the palm centre just above it.
    With it every point is reached within the joint limits (static check,
    :func:`check_reachability`); only A and C (θ = +90° far left, −45° far
    right) bring the wrist to its radial / ulnar deviation limit.

Hand orientation (:class:`HandConvention`)
    A palm-down grasp: the hand frame's x (wrist → fingers) horizontal at yaw
    θ from straight ahead, its z (palm normal, out of the palm) pointing
    down: ``R(θ) = Rz(θ) · Rx(π) · Rx(tilt)``. θ = 0 points the fingers
    forward, θ = +90° to the left, −45° forward-right. Between two points
    the orientation then changes by a pure yaw, so the geodesic is a rotation
    about the vertical, and DI measures the roll and pitch the hand adds.
    ``tilt`` (default 30°) rolls the hand thumb-up about its finger axis: a
    relaxed grasp rather than a flat, fully pronated palm (the manikin's
    forearm pronates 80° at most from thumb-up).

Gaze
    The head frame's +x is the straight-ahead sight axis with the eyes
    level. Looking at the table with the head alone would need 60-70° of
    neck flexion, so the gaze task's sight axis is tilted
    ``gaze_depression`` (default 30°) below the head's x axis: the eyes'
    normal downward line of sight relative to the head. This is our
    assumption; the paper does not say how the gaze is modelled.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

import hqp
import hqp.human
from hqp.human.simulate import Waypoint

from . import published

CM = 0.01  # [m]

#: Frames the tasks use.
TCP_FRAME = "right_palm"
HAND_FRAME = "right_hand"
HEAD_FRAME = "head"


class UnreachablePlacement(hqp.errors.HqpError):
    """A point of the scene cannot be reached by the manikin's right hand."""


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@dataclass(frozen=True)
class Placement:
    """Where the paper's table plane lies in the manikin's world.

    Attributes:
        origin: World (x, y) [m] of the paper's (X, Y) = (0, 0), point E.
        height: World z [m] of the TCP plane (the hand's working plane).
        yaw: Rotation [deg] of the paper's frame about the vertical (0: the
            paper's Y is straight ahead, world +x).
    """

    origin: tuple[float, float] = (0.34, -0.10)
    height: float = 0.24
    yaw: float = 0.0

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World directions (3,) of the paper's +X and +Y."""
        R = _rz(math.radians(self.yaw))
        return R @ np.array([0.0, -1.0, 0.0]), R @ np.array([1.0, 0.0, 0.0])

    def to_world(self, X: float, Y: float) -> np.ndarray:
        """World position (3,) [m] of a table point (X, Y) [cm]."""
        ex, ey = self._axes()
        base = np.array([self.origin[0], self.origin[1], self.height])
        return base + CM * (X * ex + Y * ey)

    def to_paper(self, points: np.ndarray) -> np.ndarray:
        """Table coordinates (X, Y) [cm] of world points (k, 3) → (k, 2); height dropped."""
        pts = np.atleast_2d(np.asarray(points, float))
        ex, ey = self._axes()
        rel = pts - np.array([self.origin[0], self.origin[1], self.height])
        return np.column_stack([rel @ ex, rel @ ey]) / CM

    def yaw_to_world(self, theta: float) -> float:
        """World hand yaw [rad] of a paper yaw θ [deg]."""
        return math.radians(theta + self.yaw)


@dataclass(frozen=True)
class HandConvention:
    """The grasp orientation at a point of hand yaw θ.

    Attributes:
        tilt: Roll [deg] of the hand about its finger axis, thumb up > 0.
    """

    tilt: float = 30.0

    def rotation(self, yaw: float) -> np.ndarray:
        """Hand-frame rotation (3, 3) for a world yaw [rad] of the fingers."""
        return _rz(yaw) @ _rx(math.pi) @ _rx(math.radians(self.tilt))

    @property
    def base(self) -> np.ndarray:
        """The rotation at yaw 0 (3, 3); ``R Rᵀ_base`` is a pure yaw on the grasp."""
        return self.rotation(0.0)


@dataclass(frozen=True)
class Scenario:
    """The scene: Table I points, placement, hand and gaze conventions.

    Attributes:
        placement: Where the table plane lies.
        hand: The grasp orientation convention.
        gaze_depression: Tilt [deg] of the gaze sight axis below the head's x.
        points: The points (X [cm], Y [cm], θ [deg]) — Table I by default.
        sequence: The order of visit — sequence (7) by default.
    """

    placement: Placement = field(default_factory=Placement)
    hand: HandConvention = field(default_factory=HandConvention)
    gaze_depression: float = 30.0
    points: dict[str, tuple[float, float, float]] = field(
        default_factory=lambda: dict(published.POINTS))
    sequence: tuple[str, ...] = published.SEQUENCE

    def waypoint(self, name: str) -> Waypoint:
        """The world hand pose of a named point."""
        X, Y, theta = self.points[name]
        return Waypoint(name, self.placement.to_world(X, Y),
                        self.hand.rotation(self.placement.yaw_to_world(theta)))

    def table_points(self) -> dict[str, np.ndarray]:
        """Paper (X, Y) [cm] of every point."""
        return {n: np.array(v[:2]) for n, v in self.points.items()}

    @property
    def sight_axis(self) -> tuple[float, float, float]:
        """Gaze sight axis in the head frame (unit)."""
        a = math.radians(self.gaze_depression)
        return (math.cos(a), 0.0, -math.sin(a))

    def describe(self) -> dict:
        """JSON-able description."""
        return {"placement": asdict(self.placement), "hand": asdict(self.hand),
                "gaze_depression_deg": self.gaze_depression,
                "sequence": list(self.sequence)}


@dataclass
class Tasks:
    """The three tasks of the experiment (targets set by the trajectories)."""

    translation: hqp.Task
    orientation: hqp.Task
    gaze: hqp.Task

    def by_name(self, name: str) -> hqp.Task:
        """The task called ``translation``, ``orientation`` or ``gaze``."""
        return getattr(self, name)


def make_tasks(scenario: Scenario) -> Tasks:
    """Fresh translation (TCP), orientation (hand) and gaze (head) tasks, gain 1."""
    return Tasks(
        translation=hqp.make_task("translation", TCP_FRAME, label="translation"),
        orientation=hqp.make_task("orientation", HAND_FRAME, label="orientation"),
        gaze=hqp.make_task("gaze", HEAD_FRAME, sight_axis=scenario.sight_axis, label="gaze"),
    )


def rest_pose(robot: hqp.Robot, q: np.ndarray, scenario: Scenario,
              gaze_distance: float = 0.5) -> tuple[Waypoint, np.ndarray]:
    """The hand pose at ``q`` and a gaze point ``gaze_distance`` [m] along the sight axis."""
    tcp = robot.frame_pose(q, TCP_FRAME)
    hand = robot.frame_pose(q, HAND_FRAME)
    head = robot.frame_pose(q, HEAD_FRAME)
    look = head.translation + gaze_distance * (head.rotation @ np.asarray(scenario.sight_axis))
    return Waypoint("rest", np.array(tcp.translation), np.array(hand.rotation)), look


# ------------------------------------------------------------- reachability
@dataclass(frozen=True)
class PointReach:
    """Whether and how the right hand reaches one point (static IK, joint limits on).

    Attributes:
        name: The point.
        position_error: Remaining TCP error [m].
        orientation_error: Remaining hand orientation error [rad].
        gaze_error: Remaining gaze error (direction cosines).
        margin: Smallest distance of a joint to a limit, as a fraction of
            its range (0: at a limit).
        at_limits: Joints within 2 % of their range from a limit.
        reached: Errors below 2 mm, 2° and 0.02.
        error: Why the solve stopped, if the scheme failed ("" otherwise).
    """

    name: str
    position_error: float
    orientation_error: float
    gaze_error: float
    margin: float
    at_limits: tuple[str, ...]
    reached: bool
    error: str = ""


def check_reachability(robot: hqp.Robot, scenario: Scenario, q0: np.ndarray,
                       iterations: int = 80, posture_gain: float = 0.05) -> list[PointReach]:
    """Solve the static pose (TCP, hand orientation, gaze) at every point.

    The ``hqp`` scheme (joint limits as hard bounds) with the order gaze /
    translation / orientation and a posture attraction to ``q0`` at the
    lowest level, in closed loop from ``q0`` with gain 0.5.

    Args:
        robot: The manikin.
        scenario: The scene.
        q0: Start posture (the rest posture).
        iterations: Closed-loop iterations per point.
        posture_gain: Gain of the posture level.

    Returns:
        One :class:`PointReach` per distinct point of the sequence.
    """
    tasks = make_tasks(scenario)
    for t in (tasks.translation, tasks.orientation, tasks.gaze):
        t.gain = 0.5
    posture = hqp.make_task("posture", target=q0, gain=posture_gain, label="posture")
    stack = hqp.Stack([[tasks.gaze], [tasks.translation], [tasks.orientation], [posture]])
    scheme = hqp.make_scheme("hqp", robot, stack)
    span = robot.upper - robot.lower
    out = []
    for name in dict.fromkeys(scenario.sequence):
        wp = scenario.waypoint(name)
        tasks.translation.set_target(wp.position)
        tasks.orientation.set_target(wp.rotation)
        tasks.gaze.set_target(wp.position)
        q = np.array(q0, float)
        failure = ""
        try:
            for _ in range(iterations):
                q = robot.integrate(q, scheme.step(q).dq)
        except hqp.errors.HqpError as exc:  # e.g. a QP that fails with the arm stretched out
            failure = f"{type(exc).__name__}: {exc}"
        robot.update(q)
        et = float(np.linalg.norm(tasks.translation.evaluate(robot).error))
        eo = float(np.linalg.norm(tasks.orientation.evaluate(robot).error))
        eg = float(np.linalg.norm(tasks.gaze.evaluate(robot).error))
        margins = np.minimum(q - robot.lower, robot.upper - q) / span
        near = tuple(robot.joint_names[j] for j in np.flatnonzero(margins < 0.02))
        reached = not failure and et < 2e-3 and eo < math.radians(2.0) and eg < 0.02
        out.append(PointReach(name, et, eo, eg, float(margins.min()), near, reached, failure))
    return out


def require_reachable(results: list[PointReach]) -> None:
    """Raise :class:`UnreachablePlacement` naming every point not reached."""
    bad = [r for r in results if not r.reached]
    if bad:
        detail = "; ".join(f"{r.name}: TCP {r.position_error * 100:.1f} cm, orientation "
                           f"{math.degrees(r.orientation_error):.1f}°, gaze {r.gaze_error:.2f}"
                           + (f" (solver stopped: {r.error.split(';')[0]})" if r.error else "")
                           for r in bad)
        raise UnreachablePlacement(
            f"{len(bad)} point(s) out of the right hand's reach with this placement ({detail}); "
            "move the table origin closer (--origin X Y) or change its height (--height Z)")
