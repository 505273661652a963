"""An outside task plugin: keep a frame origin at a given height.

Install it next to hqp (``pip install ./examples/custom_task_plugin``) and it
is available as ``hqp.make_task("frame_height", "right_palm", height=0.2)``.
A task is its number of rows and two methods, ``error`` and ``jacobian``;
the base class :class:`hqp.Task` provides the rest (target checks, repr,
the contract-test example, writing into the step's arrays).
"""

from __future__ import annotations

import numpy as np

import hqp


class FrameHeight(hqp.Task):
    """Height (world z) of a frame origin: e = z(q) − z* (1,) [m]."""

    name = "frame_height"
    dim = 1
    repr_fields = ("frame", "target")

    def __init__(self, frame: str, height: float = 0.0, **kwargs):
        super().__init__(**kwargs)
        self.frame = frame
        self.set_target(height)

    def check_target(self, height) -> np.ndarray:
        """The target height z* (a float) [m], kept as a (1,) array."""
        return hqp.as_vector(np.atleast_1d(height), 1, "height", "FrameHeight")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Use the frame's height at ``q``."""
        self.set_target(robot.frame_pose(q, self.frame).translation[2])

    def error(self, robot: hqp.Robot) -> np.ndarray:
        """``z − z*`` (1,) [m] at the robot's last update."""
        z = robot.frame_placement(robot.frame_id(self.frame)).translation[2]
        return np.array([z]) - self.required_target()

    def jacobian(self, robot: hqp.Robot) -> np.ndarray:
        """The z row of the frame's world-aligned Jacobian (1, nv) [m/rad]."""
        return robot.frame_jacobian(robot.frame_id(self.frame))[2:3]
