"""Shared helper of the frame-based task plugins: a frame point and its Jacobian."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._kernels import point_terms_into, warm_up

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
            raise hqp.errors.TaskDefinitionError(f"{owner}: frame must be a frame name (str), "
                                          f"got {frame!r}")
        self.frame = frame
        self.offset = hqp.as_vector(offset, 3, "offset", owner)
        self.frame_id: int | None = None
        self._placement = FramePlacement()

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame name (raises hqp.errors.FrameNotFound), load the kernels."""
        self.frame_id = robot.frame_id(self.frame)
        self._placement = FramePlacement()
        warm_up()

    def position_and_jacobian(self, robot: hqp.Robot,
                              target: np.ndarray = _ORIGIN) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) [m] less ``target``, and its Jacobian (3, nv) [m/rad]."""
        e, J = np.empty(3), np.empty((3, robot.nv))
        self.write_position_and_jacobian(robot, target, e, J)
        return e, J

    def write_position_and_jacobian(self, robot: hqp.Robot, target: np.ndarray,
                                    error: np.ndarray, jacobian: np.ndarray) -> None:
        """:meth:`position_and_jacobian` into ``error`` (3,) and ``jacobian`` (3, nv)."""
        if self.frame_id is None:
            self.bind(robot)
        # robot.frame_placement / frame_jacobian, without their Python frames
        # (this runs for every point task at every step).
        data = robot.data
        J6 = pin.getFrameJacobian(robot.model, data, self.frame_id, _WORLD_ALIGNED)
        point_terms_into(self._placement.homogeneous(data, self.frame_id), self.offset, target,
                         J6, error, jacobian)

class FramePlacement:
    """A frame's pose in a robot's kinematic data, read without indexing ``data.oMf``.

    pinocchio's ``data.oMf[i]`` returns a reference to the pose inside
    ``data``, which the kinematics update in place: kept, it reads the pose of
    the robot's last update for 0.2 µs instead of 0.5 µs (this runs for
    every frame task at every step). The reference is renewed when the data
    object changes.
    """

    __slots__ = ("_data", "_pose")

    def __init__(self):
        self._data = None
        self._pose = None

    def __reduce__(self):
        # A copied or pickled task starts without the reference (renewed on use).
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
        hqp.errors.TaskDefinitionError: The rotation block is not a rotation, or the
            last row is not (0, 0, 0, 1).
    """
    if isinstance(value, pin.SE3):
        arr = np.array(value.homogeneous, dtype=float)
    else:
        arr = np.array(value, dtype=float)
        if arr.shape != (4, 4):
            raise hqp.errors.ShapeError(
                f"{owner}: {what} has shape {arr.shape}, expected a pin.SE3 "
                                 "or a homogeneous (4, 4) transform")
    if not np.all(np.isfinite(arr)):
        raise hqp.errors.NonFiniteError(f"{owner}: {what} has non-finite entries")
    if np.abs(arr[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-12:
        raise hqp.errors.TaskDefinitionError(f"{owner}: {what} has last row {arr[3].tolist()}, "
                                      "expected [0, 0, 0, 1] (a homogeneous transform)")
    rotation = hqp.as_rotation(arr[:3, :3], f"{what}'s rotation", owner)
    return pin.SE3(rotation, arr[:3, 3].copy())


def pose_terms_into(pose: np.ndarray, target: pin.SE3, J_local: np.ndarray,
                    convention: str, error: np.ndarray, jacobian: np.ndarray) -> None:
    """Error (6,) and Jacobian (6, nv) of a pose toward ``target`` (see :class:`tasks.frame.Frame`).

    Args:
        pose: The frame's pose, homogeneous (4, 4).
        target: Target pose.
        J_local: The frame's Jacobian in its own (LOCAL) axes (6, nv).
        convention: ``"world"`` or ``"local"``.
        error: Output (6,): [m, rad].
        jacobian: Output (6, nv).
    """
    R = pose[:3, :3]
    Rd = target.rotation
    if convention == "world":
        error[:3] = pose[:3, 3] - target.translation
        jacobian[:3] = R @ J_local[:3]
        rel = Rd.T @ R
        error[3:] = Rd @ pin.log3(rel)
        jacobian[3:] = (Rd @ pin.Jlog3(rel)) @ J_local[3:]
    else:
        rel = target.actInv(pin.SE3(R.copy(), pose[:3, 3].copy()))
        error[:] = pin.log6(rel).vector
        jacobian[:] = pin.Jlog6(rel) @ J_local
