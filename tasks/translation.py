"""Translation task: a point of a frame (a TCP) to a target position."""

from __future__ import annotations

import numpy as np

import hqp

from ._frame import FramePoint, pick_frame


class Translation(hqp.Task):
    """Position of a point fixed in a frame.

    Error ``e = p(q) − p*`` (3,) [m] in world axes; Jacobian (3, nv) [m/rad].

    Args:
        frame: Frame name (e.g. ``"right_palm"``).
        target: Target position in the world (3,) [m]; set later with
            :meth:`set_target` if None.
        offset: The point (TCP) in frame coordinates (3,) [m].
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "translation"

    def __init__(self, frame: str, target=None, offset=(0.0, 0.0, 0.0), *,
                 gain: float = 1.0, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        self.point = FramePoint(frame, offset, type(self).__name__)
        self._target: np.ndarray | None = None
        if target is not None:
            self.set_target(target)

    @property
    def dim(self) -> int:
        """3 rows: x, y, z."""
        return 3

    @property
    def target(self) -> np.ndarray | None:
        """The target position (3,) [m] (a copy), or None."""
        return None if self._target is None else self._target.copy()

    def set_target(self, position) -> None:
        """Set the target position (3,) [m] (copied)."""
        self._target = hqp.as_vector(position, 3, "target", type(self).__name__)

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the point's current position at ``q``."""
        pose = robot.frame_pose(q, self.point.frame)
        self.set_target(pose.translation + pose.rotation @ self.point.offset)

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Translation:
        """A TCP offset on the hand (or last) frame, random target."""
        return cls(pick_frame(robot, "right_hand"), target=rng.uniform(-0.5, 0.5, 3),
                   offset=rng.uniform(-0.05, 0.05, 3))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame."""
        self.point.bind(robot)

    def position(self, robot: hqp.Robot) -> np.ndarray:
        """Current world position of the point (3,) [m]."""
        return self.point.position_and_jacobian(robot)[0]

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error and Jacobian at the robot's last update."""
        if self._target is None:
            raise hqp.errors.TargetNotSet(f"{self!r} has no target; call set_target(position)")
        e, J = self.point.position_and_jacobian(robot, self._target)
        return hqp.TaskTerm(e, J)

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[None, None]:
        """:meth:`compute` written into the step loop's arrays (see hqp.Task)."""
        if self._target is None:
            raise hqp.errors.TargetNotSet(f"{self!r} has no target; call set_target(position)")
        self.point.write_position_and_jacobian(robot, self._target, error, jacobian)
        return None, None

    def _params(self) -> str:
        return (f"frame={self.point.frame!r}, offset={self.point.offset.tolist()}, "
                f"target={None if self._target is None else self._target.tolist()}")
