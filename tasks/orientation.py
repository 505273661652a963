"""Orientation task: a frame's orientation to a target rotation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._frame import FramePlacement, frame_name, pick_frame
from ._kernels import orientation_terms_into


class Orientation(hqp.Task):
    """Orientation of a frame.

    Error ``e = log(R R*ᵀ)`` (3,) [rad], a rotation vector in world axes
    (equal to ``R* log(R*ᵀ R)``); Jacobian
    ``J = R* Jlog3(R*ᵀ R) J_ω,local`` (3, nv) [rad/rad], exact (it reduces to
    the world angular-velocity Jacobian at the target).

    Args:
        frame: Frame name (e.g. ``"right_hand"``).
        target: Target rotation (3, 3) or a pinocchio SE3 (its rotation).
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "orientation"
    dim = 3
    records = frozenset({"rotation"})
    placo_mapping = "orientation"
    repr_fields = ("frame",)

    def __init__(self, frame: str, target=None, *, gain: float = 1.0, weight: float = 1.0,
                 label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        self.frame = frame_name(frame, "Orientation")
        self.frame_id: int | None = None
        self._placement = FramePlacement()
        if target is not None:
            self.set_target(target)

    def check_target(self, rotation) -> np.ndarray:
        """A target rotation (3, 3), or an SE3 (its rotation)."""
        return hqp.as_rotation(rotation, "target", "Orientation")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the frame's orientation at ``q``."""
        self.set_target(robot.frame_pose(q, self.frame).rotation)

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Orientation:
        """The hand (or last) frame toward a random rotation."""
        return cls(pick_frame(robot, "right_hand"),
                   target=pin.exp3(rng.uniform(-np.pi, np.pi, 3) / np.sqrt(3)))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame."""
        self.frame_id = robot.frame_id(self.frame)
        self._placement = FramePlacement()

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error (3,) [rad] and Jacobian (3, nv) at the robot's last update."""
        e, J = np.empty(3), np.empty((3, robot.nv))
        self.compute_into(robot, e, J)
        return hqp.TaskTerm(e, J)

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[None, None]:
        """:meth:`compute` written in place (``tasks/_kernels.py``)."""
        Rd = self.required_target()
        if self.frame_id is None:
            self.bind(robot)
        data = robot.data
        rel = Rd.T @ self._placement.homogeneous(data, self.frame_id)[:3, :3]
        J_local = pin.getFrameJacobian(robot.model, data, self.frame_id, pin.LOCAL)
        orientation_terms_into(Rd, pin.log3(rel), pin.Jlog3(rel), J_local, error, jacobian)
        return None, None
