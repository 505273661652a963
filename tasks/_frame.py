"""Shared helper of the frame-based task plugins: a frame point and its Jacobian."""

from __future__ import annotations

import numpy as np

import hqp
from tasks._kernels import point_terms, warm_up


class FramePoint:
    """A point fixed in a robot frame: its world position and Jacobian.

    Args:
        frame: Frame name.
        offset: Point in the frame's coordinates (3,) [m].
        owner: Name of the task using it (for messages).
    """

    def __init__(self, frame: str, offset, owner: str):
        if not isinstance(frame, str):
            raise hqp.TaskDefinitionError(f"{owner}: frame must be a frame name (str), "
                                          f"got {frame!r}")
        self.frame = frame
        self.offset = hqp.as_vector(offset, 3, "offset", owner)
        self.frame_id: int | None = None

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame name (raises hqp.FrameNotFound), load the kernels."""
        self.frame_id = robot.frame_id(self.frame)
        warm_up()

    def position_and_jacobian(self, robot: hqp.Robot) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) [m] and its Jacobian (3, nv) [m/rad]."""
        if self.frame_id is None:
            self.bind(robot)
        pose = robot.frame_placement(self.frame_id)
        J6 = robot.frame_jacobian(self.frame_id)  # world-aligned, at the frame origin
        return point_terms(pose.rotation, pose.translation, self.offset, J6)

def pick_frame(robot: hqp.Robot, preferred: str) -> str:
    """``preferred`` if the robot has it, else the model's last frame (for examples)."""
    names = robot.frame_names
    return preferred if preferred in names else names[-1]

