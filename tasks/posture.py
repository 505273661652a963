"""Posture task: joints toward a reference configuration."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

import hqp


class Posture(hqp.Task):
    """Joint-space reference posture.

    Error ``e = q ⊖ q*`` (pinocchio.difference, tangent space) restricted to
    the selected joints [rad]; Jacobian ``∂e/∂q`` (pinocchio.dDifference),
    which is a selection of identity rows for revolute joints.

    Args:
        target: Reference configuration (nq,); set later if None.
        joints: Joint names to include (default: every dof).
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "posture"
    placo_mapping = "joints"
    repr_fields = ("joints",)

    def __init__(self, target=None, joints: Sequence[str] | None = None, *, gain: float = 1.0,
                 weight: float = 1.0, label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        self.joints = None if joints is None else list(joints)
        self._rows: np.ndarray | None = None
        self._nq: int | None = None
        if target is not None:
            self.set_target(target)

    @property
    def dim(self) -> int:
        """Number of selected dof (known once bound to a robot)."""
        if self._rows is None:
            raise hqp.errors.TaskDefinitionError(
                "Posture: dimension unknown until the task is bound to a robot "
                "(task.bind(robot), done by every scheme)"
            )
        return len(self._rows)

    def check_target(self, q) -> np.ndarray:
        """A reference configuration (nq,) (nq known once bound)."""
        size = self._nq if self._nq is not None else int(np.size(q))
        return hqp.as_vector(q, size, "target", "Posture")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Use ``q`` as the reference."""
        self.set_target(robot.check_configuration(q))

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Posture:
        """A random reference inside the limits, on every joint."""
        return cls(target=robot.random_configuration(rng))

    def bind(self, robot: hqp.Robot) -> None:
        """Select the rows and check the target against the robot."""
        if self._target is not None and self._target.shape != (robot.nq,):
            hint = ""
            if self._target.shape == (robot.nv,):
                hint = ("; it has nv entries, one per velocity coordinate: a continuous, "
                        "planar or spherical joint (or a free-flyer) takes more q entries than "
                        "dof (cos θ, sin θ; a quaternion): build the target with "
                        "robot.integrate(robot.neutral(), angles)")
            raise hqp.errors.ShapeError(f"Posture: target has {self._target.size} entries, "
                                        f"the robot has nq = {robot.nq}{hint}")
        if self._target is not None:  # unit quaternions and (cos, sin) pairs
            robot.check_configuration(self._target, "Posture target")
        rows = []
        for name in self.joints if self.joints is not None else ():
            joint = robot.model.joints[robot.model.getJointId(name)] \
                if name in robot.model.names else None
            if joint is None:
                robot.joint_index_v(name)  # raises JointNotFound with suggestions
            rows.extend(range(joint.idx_v, joint.idx_v + joint.nv))
        self._rows = np.arange(robot.nv) if self.joints is None else np.array(rows, dtype=int)
        self._nq = robot.nq

    def _selected_rows(self, robot: hqp.Robot) -> np.ndarray:
        if self._rows is None:
            self.bind(robot)
        return self._rows

    def error(self, robot: hqp.Robot) -> np.ndarray:
        """``q ⊖ q*`` on the selected dof [rad]."""
        target = self.required_target()
        rows = self._selected_rows(robot)
        return pin.difference(robot.model, target, robot.q)[rows]

    def jacobian(self, robot: hqp.Robot) -> np.ndarray:
        """``∂(q ⊖ q*)/∂q`` on the selected dof (identity rows where nq = nv)."""
        target = self.required_target()
        rows = self._selected_rows(robot)
        if robot.nq == robot.nv:
            return np.eye(robot.nv)[rows]
        return pin.dDifference(robot.model, target, robot.q, pin.ARG1)[rows]
