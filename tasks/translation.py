"""Translation task: a point of a frame (a TCP) to a target position."""

from __future__ import annotations

import numpy as np

import hqp

from ._frame import FramePoint, pick_frame


class Translation(hqp.Task):
    """Position of a point fixed in a frame.

    Error ``e = p(q) − p*`` (3,) [m] in world axes; Jacobian (3, nv) [m/rad]
    (:meth:`FramePoint.jacobian`).

    Args:
        frame: Frame name (e.g. ``"right_palm"``).
        target: Target position in the world (3,) [m]; set later with
            :meth:`set_target` if None.
        offset: The point (TCP) in frame coordinates (3,) [m].
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "translation"
    dim = 3
    records = frozenset({"point"})
    placo_mapping = "position"
    repr_fields = ("frame", "offset", "target")

    def __init__(self, frame: str, target=None, offset=(0.0, 0.0, 0.0), *,
                 gain: float = 1.0, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        self.point = FramePoint(frame, offset, "Translation")
        if target is not None:
            self.set_target(target)

    @property
    def frame(self) -> str:
        """The frame's name."""
        return self.point.frame

    @property
    def offset(self) -> np.ndarray:
        """The point in frame coordinates (3,) [m]."""
        return self.point.offset

    def check_target(self, position) -> np.ndarray:
        """A target position (3,) [m] in the world."""
        return hqp.as_vector(position, 3, "target", "Translation")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the point's position at ``q``."""
        self.set_target(self.point.position_at(robot, q))

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Translation:
        """A TCP offset on the hand (or last) frame, random target."""
        return cls(pick_frame(robot, "right_hand"), target=rng.uniform(-0.5, 0.5, 3),
                   offset=rng.uniform(-0.05, 0.05, 3))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame."""
        self.point.bind(robot)

    def position(self, robot: hqp.Robot) -> np.ndarray:
        """World position of the point (3,) [m] at the robot's last update."""
        return self.point.position(robot)

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """``e = p − p*`` (3,) [m] and ``J = ∂p/∂q`` (3, nv) [m/rad] at the last update."""
        e, J = np.empty(3), np.empty((3, robot.nv))
        self.compute_into(robot, e, J)
        return hqp.TaskTerm(e, J)

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[None, None]:
        """:meth:`compute` written in place (``tasks/_kernels.py``)."""
        self.point.write_terms(robot, self.required_target(), error, jacobian)
        return None, None
