"""Shared helpers of the frame-based task plugins: a point fixed in a frame, pose checks."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

import hqp

from ._kernels import point_terms_into


class FramePoint:
    """A point fixed in a robot frame: its world position and Jacobian.

    Args:
        frame: Frame name.
        offset: Point in the frame's coordinates (3,) [m].
        owner: Name of the task using it (for messages).
    """

    def __init__(self, frame: str, offset, owner: str):
        if not isinstance(frame, str):
            raise hqp.errors.TaskDefinitionError(f"{owner}: frame must be a frame name (str), "
                                                 f"got {frame!r}")
        self.frame = frame
        self.offset = hqp.as_vector(offset, 3, "offset", owner)
        self.frame_id: int | None = None

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame name (raises hqp.errors.FrameNotFound)."""
        self.frame_id = robot.frame_id(self.frame)
        self.placement = FramePlacement()

    def _id(self, robot: hqp.Robot) -> int:
        if self.frame_id is None:
            self.bind(robot)
        return self.frame_id

    def write_terms(self, robot: hqp.Robot, target: np.ndarray, error: np.ndarray,
                    jacobian: np.ndarray) -> None:
        """``position − target`` into ``error`` (3,) and :meth:`jacobian` into ``jacobian``."""
        fid = self._id(robot)
        data = robot.data
        J6 = pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        point_terms_into(self.placement.homogeneous(data, fid), self.offset, target, J6, error,
                         jacobian)

    def position(self, robot: hqp.Robot) -> np.ndarray:
        """World position (3,) [m] at the robot's last update: ``p = o + R offset``."""
        pose = robot.frame_placement(self._id(robot))
        return pose.translation + pose.rotation @ self.offset

    def position_at(self, robot: hqp.Robot, q) -> np.ndarray:
        """World position (3,) [m] at configuration ``q`` (runs forward kinematics)."""
        pose = robot.frame_pose(q, self.frame)
        return pose.translation + pose.rotation @ self.offset

    def jacobian(self, robot: hqp.Robot) -> np.ndarray:
        """Jacobian (3, nv) [m/rad] of :meth:`position`: ``ṗ = v_o + ω × (R offset)``."""
        fid = self._id(robot)
        J6 = robot.frame_jacobian(fid)  # world-aligned axes at the frame origin
        arm = robot.frame_placement(fid).rotation @ self.offset
        return J6[:3] - pin.skew(arm) @ J6[3:]


class FramePlacement:
    """A frame's pose in a robot's kinematic data, read without indexing ``data.oMf``.

    pinocchio's ``data.oMf[i]`` returns a reference to the pose inside
    ``data``, which the kinematics update in place: kept, it reads the pose of
    the robot's last update without building a new Python object each step.
    The reference is renewed when the data object changes (a copied or
    pickled task starts without it).
    """

    __slots__ = ("_data", "_pose")

    def __init__(self):
        self._data = None
        self._pose = None

    def __reduce__(self):
        return (FramePlacement, ())

    def homogeneous(self, data: pin.Data, frame_id: int) -> np.ndarray:
        """The pose (4, 4) of frame ``frame_id`` in ``data`` (a new array)."""
        if data is not self._data:
            self._pose = data.oMf[frame_id]
            self._data = data
        return self._pose.homogeneous


def pick_frame(robot: hqp.Robot, preferred: str) -> str:
    """``preferred`` if the robot has it, else the model's last frame (for examples)."""
    names = robot.frame_names
    return preferred if preferred in names else names[-1]


def as_pose(value, what: str, owner: str) -> pin.SE3:
    """Validate a pose (a copy): a ``pin.SE3`` or a homogeneous (4, 4) array.

    Raises:
        hqp.errors.ShapeError: Not (4, 4).
        hqp.errors.NonFiniteError: Non-finite entries.
        hqp.errors.TaskDefinitionError: The rotation block is not a rotation,
            or the last row is not (0, 0, 0, 1).
    """
    if isinstance(value, pin.SE3):
        arr = np.array(value.homogeneous, dtype=float)
    else:
        arr = np.array(value, dtype=float)
        if arr.shape != (4, 4):
            raise hqp.errors.ShapeError(f"{owner}: {what} has shape {arr.shape}, expected a "
                                        "pin.SE3 or a homogeneous (4, 4) transform")
    numbers = arr.tolist()
    if not all(map(math.isfinite, numbers[0] + numbers[1] + numbers[2] + numbers[3])):
        raise hqp.errors.NonFiniteError(f"{owner}: {what} has non-finite entries")
    x, y, z, w = numbers[3]
    if max(abs(x), abs(y), abs(z), abs(w - 1.0)) > 1e-12:
        raise hqp.errors.TaskDefinitionError(f"{owner}: {what} has last row {numbers[3]}, "
                                             "expected [0, 0, 0, 1] (a homogeneous transform)")
    rotation = hqp.as_rotation(arr[:3, :3], f"{what}'s rotation", owner)
    return pin.SE3(rotation, arr[:3, 3].copy())


def frame_name(frame, owner: str) -> str:
    """``frame`` if it is a name (str).

    Raises:
        hqp.errors.TaskDefinitionError: Not a str.
    """
    if not isinstance(frame, str):
        raise hqp.errors.TaskDefinitionError(f"{owner}: frame must be a frame name (str), "
                                             f"got {frame!r}")
    return frame


def rotation_error(R: np.ndarray, Rd: np.ndarray, J_local_angular: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``e = Rd log3(Rdᵀ R)`` (3,) [rad] in world axes and its Jacobian (3, nv).

    Args:
        R: The frame's rotation (3, 3).
        Rd: The target rotation (3, 3).
        J_local_angular: The frame's angular Jacobian in its own axes (3, nv).
    """
    rel = Rd.T @ R
    return Rd @ pin.log3(rel), (Rd @ pin.Jlog3(rel)) @ J_local_angular
