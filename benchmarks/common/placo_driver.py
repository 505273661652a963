"""placo's own ``KinematicsSolver`` driven directly, as the benchmarks compare against it.

:func:`load_robot` loads a URDF text into a ``placo.RobotWrapper`` (through a
temporary file, placo reads only files); :class:`SightPointGaze` is the gaze
the benchmarks give placo: a position task on a point fixed on the sight axis
at the target's distance (moved there before each step), masked to the two
directions normal to the line of sight, as in hqp's placo scheme
(:class:`hqp.schemes.placo_._GazeMapping`): placo's axis-align task leaves
the eye's own motion out of its Jacobian, and its gaze then diverged.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from hqp.schemes.placo_ import GAZE_POINT_PREFIX, frame_with_last_axis

try:  # optional comparator: the rows that need it say "unavailable" when missing
    import placo
except ImportError:  # pragma: no cover - depends on the environment
    placo = None

__all__ = ["GAZE_POINT", "REGULARIZATION", "SightPointGaze", "load_robot", "placo"]

GAZE_POINT = f"{GAZE_POINT_PREFIX}0"
"""The virtual link placo's gaze task acts on (see :func:`hqp.schemes.placo_.placo_urdf`)."""

REGULARIZATION = 1e-4
"""Weight of the regularisation task added to placo's solver (‖δq‖², soft): without it
the soft tasks are undamped and a near-singular row throws the arm in one step."""

MIN_DISTANCE = 1e-3
"""Smallest eye-to-target distance the sight point is put at [m]."""


def load_robot(urdf_text: str, flags: int | None = None,
               collision_pairs: Sequence[tuple[str, str]] | None = None,
               prepare_collision: Callable[[pin.GeometryModel], None] | None = None):
    """A ``placo.RobotWrapper`` of ``urdf_text``.

    Args:
        urdf_text: The URDF (meshes, if any, at absolute paths: placo has no
            package path).
        flags: ``placo.Flags`` for the wrapper (None: placo's default).
        collision_pairs: (link, link) pairs for ``load_collision_pairs``.
        prepare_collision: Called on the wrapper's collision model before the
            pairs are loaded (e.g. to put convex hulls in place of the meshes).

    Raises:
        RuntimeError: placo is not installed.
    """
    if placo is None:
        raise RuntimeError("placo is not installed (pip install placo)")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(urdf_text, encoding="utf-8")
        robot = (placo.RobotWrapper(str(path)) if flags is None
                 else placo.RobotWrapper(str(path), flags))
        if prepare_collision is not None:
            prepare_collision(robot.collision_model)
        if collision_pairs is not None:
            pairs = Path(tmp) / "pairs.json"
            pairs.write_text(json.dumps([list(p) for p in collision_pairs]), encoding="utf-8")
            robot.load_collision_pairs(str(pairs))
    return robot


class SightPointGaze:
    """The sight-point gaze of a frame whose x axis is the line of sight (module doc).

    Args:
        solver: The ``placo.KinematicsSolver``.
        robot: Its ``placo.RobotWrapper`` (with the :data:`GAZE_POINT` link).
        frame: The gaze frame.
        target: The first target point (3,) [m].
        name: The task's name.
        priority: ``"hard"`` or ``"soft"``.
        weight: Weight of the gaze [1/rad²]; the task's is ``weight / D²``
            at the eye-to-target distance ``D`` [m].
    """

    def __init__(self, solver, robot, frame: str, target: np.ndarray, name: str,
                 priority: str, weight: float):
        self.robot, self.frame = robot, frame
        self.name, self.priority, self.weight = name, priority, weight
        self.task = solver.add_position_task(GAZE_POINT, target)
        self.task.mask.set_axises("xy", "custom")
        self.task.configure(name, priority, weight)

    def set_target(self, target: np.ndarray) -> None:
        """Move the sight point to the target's distance; target, mask and weight.

        Reads the frame's pose: call after ``update_kinematics()``.
        """
        pose = self.robot.get_T_world_frame(self.frame)
        eye = pose[:3, 3]
        distance = max(float(np.linalg.norm(target - eye)), MIN_DISTANCE)
        pmodel = self.robot.model
        head = pmodel.frames[pmodel.getFrameId(self.frame)].placement
        pmodel.frames[pmodel.getFrameId(GAZE_POINT)].placement = head * pin.SE3(
            np.eye(3), np.array([distance, 0.0, 0.0]))
        self.task.target_world = target
        self.task.mask.R_custom_world = frame_with_last_axis((target - eye) / distance).T
        self.task.configure(self.name, self.priority, self.weight / distance**2)
