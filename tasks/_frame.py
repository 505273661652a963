"""Shared helper of the frame-based task plugins: a frame point and its Jacobian."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp
from tasks._kernels import point_terms, point_terms_into, warm_up

_ORIGIN = np.zeros(3)
_WORLD_ALIGNED = pin.LOCAL_WORLD_ALIGNED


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

    def position_and_jacobian(self, robot: hqp.Robot,
                              target: np.ndarray = _ORIGIN) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) [m] less ``target``, and its Jacobian (3, nv) [m/rad]."""
        if self.frame_id is None:
            self.bind(robot)
        # robot.frame_placement / frame_jacobian, without their Python frames
        # (this runs for every point task at every step).
        data = robot.data
        J6 = pin.getFrameJacobian(robot.model, data, self.frame_id, _WORLD_ALIGNED)
        return point_terms(data.oMf[self.frame_id].homogeneous, self.offset, target, J6)

    def write_position_and_jacobian(self, robot: hqp.Robot, target: np.ndarray,
                                    error: np.ndarray, jacobian: np.ndarray) -> None:
        """:meth:`position_and_jacobian` into ``error`` (3,) and ``jacobian`` (3, nv)."""
        if self.frame_id is None:
            self.bind(robot)
        data = robot.data
        J6 = pin.getFrameJacobian(robot.model, data, self.frame_id, _WORLD_ALIGNED)
        point_terms_into(data.oMf[self.frame_id].homogeneous, self.offset, target, J6, error,
                         jacobian)

def pick_frame(robot: hqp.Robot, preferred: str) -> str:
    """``preferred`` if the robot has it, else the model's last frame (for examples)."""
    names = robot.frame_names
    return preferred if preferred in names else names[-1]

