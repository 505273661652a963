"""The benchmark's problems: a robot, a start configuration and moving targets.

Every solver sees the same target sequence; each step asks for the next
sample with gain 1 (tracking).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

import hqp
import hqp.human
from hqp.robot import example_robot_urdf

from .chain import chain_axis, chain_model, chain_urdf

PERIOD = 400
"""Steps per lap of the target figure."""

GAZE_RAMP = 100
"""Steps over which the manikin's gaze target moves from straight ahead onto the hand."""

ARM = "Panda (7-dof arm)"
"""Name of the arm problem (:func:`arm_problem`)."""

ARM_READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
"""The Panda's start configuration [rad]: franka's "ready" posture."""

SWING_AT_LIMITS = 3.0
"""Orientation swing of the "at the limits" variant (× the free reach's):
up to ~1.3 rad, which drives the forearm and wrist into their limits."""


@dataclass
class TaskSpec:
    """One task of the benchmark, in library-neutral terms.

    Attributes:
        kind: ``"translation"``, ``"orientation"``, ``"gaze"`` or ``"posture"``.
        frame: Frame name (None for posture).
        targets: Per-step targets: points (K, 3), rotations (K, 3, 3) or,
            for posture, the reference configuration (nq,).
        label: Name in reports.
    """

    kind: str
    frame: str | None
    targets: np.ndarray
    label: str

    def rows(self, nv: int) -> int:
        """Task rows (hqp's definition; posture covers every dof)."""
        return nv if self.kind == "posture" else 3


@dataclass
class Problem:
    """A robot, a start configuration and a priority-ordered list of tasks.

    Attributes:
        name: Name in reports.
        robot: The hqp robot (each runner wraps its model in its own Robot).
        q0: Start configuration (nq,), strictly inside the joint limits.
        tasks: The tasks, highest priority first (one level each).
        urdf: URDF text of the same model for placo (its meshes are left out by
            :func:`hqp.schemes.placo_.placo_urdf`), or None.
    """

    name: str
    robot: hqp.Robot
    q0: np.ndarray
    tasks: list[TaskSpec]
    urdf: str | None

    def with_levels(self, n: int) -> Problem:
        """The same problem with its first ``n`` tasks only."""
        return Problem(self.name, self.robot, self.q0, self.tasks[:n], self.urdf)


def _figure(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit 3-D figure (K, 3) through the origin at k = 0, and rotation vectors (K, 3)."""
    th = 2.0 * np.pi * k / PERIOD
    offset = np.stack([1.0 - np.cos(th), np.sin(th), 0.5 * np.sin(2.0 * th)], axis=1)
    rotvec = np.stack([0.35 * np.sin(th), 0.25 * np.sin(2.0 * th),
                       0.25 * (1.0 - np.cos(th))], axis=1)
    return offset, rotvec


def _rotations(R0: np.ndarray, rotvecs: np.ndarray) -> np.ndarray:
    return np.array([pin.exp3(w) @ R0 for w in rotvecs])


def manikin_problem(horizon: int, swing: float = 1.0) -> Problem:
    """The paper's problem on the manikin, plus three more levels for the level study.

    Levels: right-palm translation, right-hand orientation, gaze on the hand
    target; then (level study only) left-palm translation and left-hand
    orientation (the mirror image of the right), and a posture on every dof.

    Args:
        horizon: Number of target samples (warm-up + timed steps).
        swing: Scale of the hand's orientation swing (1: up to ~0.5 rad,
            joint limits reached now and then; :data:`SWING_AT_LIMITS`: the
            wrist and forearm work at their limits most of the time).
    """
    robot = hqp.human.manikin()
    q0 = hqp.human.rest_configuration(robot)
    k = np.arange(horizon)
    offset, rotvec = _figure(k)
    offset = 0.1 * offset
    rotvec = swing * rotvec
    mirror = np.array([1.0, -1.0, 1.0])
    right = robot.frame_pose(q0, "right_palm")
    left = robot.frame_pose(q0, "left_palm")
    points = right.translation + offset
    # The gaze starts (2 cm off) on the sight axis of the rest posture and moves onto
    # the hand target over the first GAZE_RAMP steps, inside the warm-up: a step
    # with gain 1 on the whole initial gaze error would be a jump, not tracking.
    eye = robot.frame_pose(q0, "head")
    start = (eye.translation + np.linalg.norm(points[0] - eye.translation) * eye.rotation[:, 0]
             + eye.rotation[:, 1:] @ [0.02, 0.02])
    a = np.clip(k / GAZE_RAMP, 0.0, 1.0)[:, None]
    a = a * a * (3.0 - 2.0 * a)  # smoothstep
    gaze = (1.0 - a) * start + a * points
    tasks = [
        TaskSpec("translation", "right_palm", points, "right hand translation"),
        TaskSpec("orientation", "right_hand", _rotations(right.rotation, rotvec),
                 "right hand orientation"),
        TaskSpec("gaze", "head", gaze, "gaze on the hand target"),
        TaskSpec("translation", "left_palm", left.translation + offset * mirror,
                 "left hand translation"),
        # The mirror S R S of exp(w) R0 is exp(-S w) S R0 S.
        TaskSpec("orientation", "left_hand", _rotations(left.rotation, -rotvec * mirror),
                 "left hand orientation"),
        TaskSpec("posture", None, q0.copy(), "posture"),
    ]
    name = "manikin" if swing == 1.0 else f"manikin, orientation swing ×{swing:g}"
    return Problem(name, robot, q0, tasks, robot.urdf)


def _inside(robot: hqp.Robot, q: np.ndarray, margin: float = 0.1) -> np.ndarray:
    lo, hi = robot.lower, robot.upper
    span = np.where(np.isfinite(hi - lo), hi - lo, 2.0 * np.pi)
    return np.clip(q, np.where(np.isfinite(lo), lo + margin * span, -np.inf),
                   np.where(np.isfinite(hi), hi - margin * span, np.inf))


def _generic_problem(name: str, robot: hqp.Robot, q0: np.ndarray, hand: str, head: str,
                     scale: float, horizon: int, urdf: str | None) -> Problem:
    """Hand translation + orientation on one frame, gaze at a point 1 m ahead."""
    k = np.arange(horizon)
    offset, rotvec = _figure(k)
    pose = robot.frame_pose(q0, hand)
    eye = robot.frame_pose(q0, head)
    # Turn the figure so that it starts toward the base (inside the workspace).
    inward = -pose.translation / np.linalg.norm(pose.translation)
    side = np.cross(inward, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.cross(inward, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    axes = np.column_stack([inward, side, np.cross(inward, side)])
    points = pose.translation + 0.1 * scale * offset @ axes.T
    # Look 1 m ahead, 2 cm off the sight axis at first (placo's axis-align task is
    # singular when the axes coincide exactly), moving along the same figure.
    look = (eye.translation + eye.rotation[:, 0] + eye.rotation[:, 1:] @ [0.02, 0.02]
            + 0.1 * offset[:, [1, 0, 2]])
    tasks = [
        TaskSpec("translation", hand, points, "hand translation"),
        TaskSpec("orientation", hand, _rotations(pose.rotation, rotvec), "hand orientation"),
        TaskSpec("gaze", head, look, "gaze"),
    ]
    return Problem(name, robot, q0, tasks, urdf)


def talos_problem(horizon: int) -> Problem | None:
    """Talos (reduced, 32 dof, fixed base) from example-robot-data; None if missing.

    Tasks: right wrist tool frame translation and orientation, gaze of
    ``head_2_link`` (x forward) at a point 1 m ahead.
    """
    path = example_robot_urdf("talos_data/robots/talos_reduced.urdf")
    if path is None:
        return None
    robot = hqp.Robot.from_urdf(path)
    q0 = _inside(robot, robot.neutral())
    return _generic_problem("Talos (reduced)", robot, q0, "wrist_right_ft_tool_link",
                            "head_2_link", 1.0, horizon, Path(path).read_text(encoding="utf-8"))


def chain_problem(horizon: int, n: int = 60) -> Problem:
    """The generated ``n``-dof chain (pinocchio model wrapped by ``Robot.from_model``)."""
    robot = hqp.Robot.from_model(chain_model(n))
    q0 = np.array([{"Y": 0.12, "X": 0.06, "Z": 0.03}[chain_axis(i)] for i in range(n)])
    return _generic_problem(f"serial chain ({n} dof)", robot, q0, "tip", "eye",
                            1.0, horizon, chain_urdf(n))


def _fixed_joints(urdf: str, names: Sequence[str]) -> str:
    """URDF text with the joints ``names`` made fixed and every mimic tag removed."""
    for name in names:
        urdf = re.sub(rf'(<joint\s+name="{re.escape(name)}"\s+type=")\w+"', r'\1fixed"', urdf)
    return re.sub(r"<mimic\b[^>]*/>", "", urdf)


def arm_problem(horizon: int) -> Problem | None:
    """The Panda arm (7 dof, fingers locked) from example-robot-data; None if missing.

    Levels: hand (``panda_hand_tcp``) translation along the figure (0.1 m,
    from the "ready" posture), its orientation swinging as the manikin's
    hand does, and a posture on every dof toward the start (the arm's one
    redundant dof).
    """
    path = example_robot_urdf("panda_description/urdf/panda.urdf")
    if path is None:
        return None
    text = Path(path).read_text(encoding="utf-8")
    fingers = re.findall(r'<joint\s+name="([^"]*finger[^"]*)"', text)
    robot = hqp.Robot.from_urdf(path, geometry=False, locked_joints=fingers)
    q0 = _inside(robot, np.array(ARM_READY))
    k = np.arange(horizon)
    offset, rotvec = _figure(k)
    pose = robot.frame_pose(q0, "panda_hand_tcp")
    tasks = [
        TaskSpec("translation", "panda_hand_tcp", pose.translation + 0.1 * offset,
                 "hand translation"),
        TaskSpec("orientation", "panda_hand_tcp", _rotations(pose.rotation, rotvec),
                 "hand orientation"),
        TaskSpec("posture", None, q0.copy(), "posture"),
    ]
    return Problem(ARM, robot, q0, tasks, _fixed_joints(text, fingers))
