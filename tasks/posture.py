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

    def __init__(self, target=None, joints: Sequence[str] | None = None, *, gain: float = 1.0,
                 weight: float = 1.0, label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        self.joints = None if joints is None else list(joints)
        self._target: np.ndarray | None = None
        self._rows: np.ndarray | None = None
        self._nq: int | None = None
        if target is not None:
            self.set_target(target)

    @property
    def dim(self) -> int:
        """Number of selected dof (known once bound to a robot)."""
        if self._rows is None:
            raise hqp.TaskDefinitionError(
                "Posture: dimension unknown until the task is bound to a robot "
                "(task.bind(robot), done by every scheme)"
            )
        return len(self._rows)

    @property
    def target(self) -> np.ndarray | None:
        """Reference configuration (nq,) (a copy), or None."""
        return None if self._target is None else self._target.copy()

    def set_target(self, q) -> None:
        """Set the reference configuration (nq,) (copied)."""
        size = self._nq if self._nq is not None else int(np.size(q))
        self._target = hqp.as_vector(q, size, "target", "Posture")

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
            raise hqp.ShapeError(f"Posture: target has {self._target.size} entries, the robot "
                                 f"has nq = {robot.nq}{hint}")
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

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error and Jacobian at the robot's last update."""
        if self._rows is None:
            self.bind(robot)
        if self._target is None:
            raise hqp.TargetNotSet(f"{self!r} has no target; call set_target(q)")
        q = robot.q
        e = pin.difference(robot.model, self._target, q)[self._rows]
        if robot.nq == robot.nv:
            J = np.eye(robot.nv)[self._rows]
        else:
            J = pin.dDifference(robot.model, self._target, q, pin.ARG1)[self._rows]
        return hqp.TaskTerm(np.asarray(e), np.asarray(J))

    def _params(self) -> str:
        return f"joints={self.joints!r}"
