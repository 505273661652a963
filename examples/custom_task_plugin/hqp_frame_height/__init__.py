"""An outside task plugin: keep a frame origin at a given height.

Install it next to hqp (``pip install ./examples/custom_task_plugin``) and it
is available as ``hqp.make_task("frame_height", "right_palm", height=0.2)``.
"""

from __future__ import annotations

import numpy as np

import hqp


class FrameHeight(hqp.Task):
    """Height (world z) of a frame origin: e = z(q) − z* (1,) [m]."""

    name = "frame_height"

    def __init__(self, frame: str, height: float = 0.0, **kwargs):
        super().__init__(**kwargs)
        self.frame = frame
        self.height = float(height)
        self.frame_id: int | None = None

    @property
    def dim(self) -> int:
        """One row."""
        return 1

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> FrameHeight:
        """The last frame of the model to a random height."""
        return cls(robot.frame_names[-1], height=float(rng.uniform(-0.5, 0.5)))

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Use the frame's current height."""
        self.height = float(robot.frame_pose(q, self.frame).translation[2])

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame name."""
        self.frame_id = robot.frame_id(self.frame)

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error and Jacobian at the robot's last update."""
        if self.frame_id is None:
            self.bind(robot)
        z = robot.frame_placement(self.frame_id).translation[2]
        J = robot.frame_jacobian(self.frame_id)[2:3]
        return hqp.TaskTerm(np.array([z - self.height]), J.copy())
