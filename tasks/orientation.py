"""Orientation task: a frame's orientation to a target rotation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._frame import FramePlacement
from ._kernels import orientation_terms_into, warm_up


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

    def __init__(self, frame: str, target=None, *, gain: float = 1.0, weight: float = 1.0,
                 label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        if not isinstance(frame, str):
            raise hqp.errors.TaskDefinitionError(
                f"Orientation: frame must be a name, got {frame!r}")
        self.frame = frame
        self.frame_id: int | None = None
        self._placement = FramePlacement()
        self._target: np.ndarray | None = None
        if target is not None:
            self.set_target(target)

    @property
    def dim(self) -> int:
        """3 rows (rotation vector)."""
        return 3

    @property
    def target(self) -> np.ndarray | None:
        """Target rotation (3, 3) (a copy), or None."""
        return None if self._target is None else self._target.copy()

    def set_target(self, rotation) -> None:
        """Set the target rotation (3, 3) or SE3 (copied)."""
        self._target = hqp.as_rotation(rotation, "target", "Orientation")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the frame's current orientation at ``q``."""
        self.set_target(robot.frame_pose(q, self.frame).rotation)

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Orientation:
        """The hand (or last) frame toward a random rotation."""
        frame = "right_hand" if "right_hand" in robot.frame_names else robot.frame_names[-1]
        return cls(frame, target=pin.exp3(rng.uniform(-np.pi, np.pi, 3) / np.sqrt(3)))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame; load the compiled kernels (not in the first step)."""
        self.frame_id = robot.frame_id(self.frame)
        self._placement = FramePlacement()
        warm_up()

    compute = hqp.Task.compute_from_into  # error and Jacobian at the last update

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[None, None]:
        """:meth:`compute` written into the step loop's arrays (see hqp.Task)."""
        if self._target is None:
            raise hqp.errors.TargetNotSet(f"{self!r} has no target; call set_target(rotation)")
        if self.frame_id is None:
            self.bind(robot)
        # robot.frame_placement / frame_jacobian without their Python frames.
        data = robot.data
        Rd = self._target
        rel = Rd.T @ self._placement.homogeneous(data, self.frame_id)[:3, :3]
        J_local = pin.getFrameJacobian(robot.model, data, self.frame_id, pin.LOCAL)
        orientation_terms_into(Rd, pin.log3(rel), pin.Jlog3(rel), J_local, error, jacobian)
        return None, None

    def _params(self) -> str:
        return f"frame={self.frame!r}"
