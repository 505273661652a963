"""Centre-of-mass task: the robot's CoM (or some of its coordinates) to a target."""

from __future__ import annotations

import numpy as np

import hqp

_AXES = {"x": 0, "y": 1, "z": 2}


def parse_axes(axes: str, owner: str) -> np.ndarray:
    """World axis indices of an axes string such as ``"xy"`` (distinct, in order)."""
    if not isinstance(axes, str) or not axes or any(a not in _AXES for a in axes) \
            or len(set(axes)) != len(axes):
        raise hqp.errors.TaskDefinitionError(
            f"{owner}: axes must be distinct letters of 'xyz' (e.g. "
                                      f"'xyz' or 'xy'), got {axes!r}")
    return np.array([_AXES[a] for a in axes], dtype=np.int64)


class CoM(hqp.Task):
    """Centre of mass of the whole robot toward a target point.

    Error ``e = c(q)[axes] − c*[axes]`` [m] in world axes; Jacobian
    ``J_com[axes]`` (``pin.jacobianCenterOfMass``, computed once per step on
    the kinematics :meth:`hqp.Robot.update` ran, see
    :meth:`hqp.Robot.com_jacobian`).

    Args:
        target: Target CoM position in the world (3,) [m] (only ``axes`` are
            used); set later with :meth:`set_target` if None.
        axes: The world axes constrained, e.g. ``"xy"`` for the ground
            projection only (2 rows); default all three.
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "com"
    repr_fields = ("axes", "target")

    def __init__(self, target=None, *, axes: str = "xyz", gain: float = 1.0,
                 weight: float = 1.0, label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        self.axes = axes
        self._idx = parse_axes(axes, "CoM")
        if target is not None:
            self.set_target(target)

    @property
    def dim(self) -> int:
        """One row per axis in ``axes`` (3 by default)."""
        return len(self._idx)

    def check_target(self, position) -> np.ndarray:
        """A target CoM position (3,) [m] (only ``axes`` are used)."""
        return hqp.as_vector(position, 3, "target", "CoM")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the CoM at ``q``."""
        self.set_target(robot.com(q))

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> CoM:
        """A random target within 0.3 m of the origin."""
        return cls(target=rng.uniform(-0.3, 0.3, 3))

    def error(self, robot: hqp.Robot) -> np.ndarray:
        """``c[axes] − c*[axes]`` [m]."""
        target = self.required_target()
        robot.com_jacobian()  # fills robot.data.com for the last update
        return robot.data.com[0][self._idx] - target[self._idx]

    def jacobian(self, robot: hqp.Robot) -> np.ndarray:
        """``J_com[axes]`` (len(axes), nv) [m/rad]."""
        return robot.com_jacobian()[self._idx]
