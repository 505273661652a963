"""Distance task (an inequality): two collision geometries at least ``min_distance`` apart."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp
from hqp import collision


class Distance(hqp.Task):
    """Keep two collision geometries of the robot at least ``min_distance`` apart.

    Constraint ``d(q) ≥ min_distance`` on coal's signed distance ``d`` [m]
    between geometries ``geometry1`` and ``geometry2`` of
    :attr:`hqp.Robot.collision_model`. Error ``e = d − min_distance`` (1,)
    [m], Jacobian ``∂d/∂q = nᵀ (J(w₂) − J(w₁))`` from the witness points
    ``w₁, w₂`` and the normal ``n`` from geometry 1 to geometry 2
    (:func:`hqp.collision.distance_jacobian`). As an inequality the step asks
    ``J δq − δX ≥ 0`` with ``δX = −gain·e`` (as ``half_space``): the
    linearised distance after the step stays above
    ``min_distance + (1 − gain)·e``, so ``gain`` is a velocity damper —
    ``gain = 1`` allows closing the whole gap in one step, smaller gains
    approach geometrically (the default 0.5 leaves room for the distance's
    curvature, which the linearisation does not see). Only the ``hqp`` scheme
    honours it; the analytic schemes refuse it.

    The Jacobian is exact where the distance is differentiable (shapes apart
    with a unique nearest pair of points). Pairs of curved convex shapes
    other than spheres and capsules go through coal's GJK, whose distance is
    accurate to about 1e-9 m (:data:`hqp.executors.constants.GJK_TOLERANCE`).

    Args:
        geometry1: Name of a collision geometry of the robot.
        geometry2: Name of another one.
        min_distance: Required clearance [m] (may be negative to allow a
            penetration depth, convex shapes only).
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "distance"
    needs_collision_geometry = True
    """The task reads :attr:`hqp.Robot.collision_model` (the contract suite
    runs it on robots that have one)."""

    def __init__(self, geometry1: str, geometry2: str, min_distance: float = 0.0, *,
                 gain: float = 0.5, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        for what, value in (("geometry1", geometry1), ("geometry2", geometry2)):
            if not isinstance(value, str):
                raise hqp.errors.TaskDefinitionError(
                    f"Distance: {what} must be a collision geometry "
                    f"name (str), got {value!r}")
        if geometry1 == geometry2:
            raise hqp.errors.TaskDefinitionError(
                f"Distance: geometry1 and geometry2 are both "
                f"{geometry1!r}; give two different geometries")
        self.geometry1, self.geometry2 = geometry1, geometry2
        min_distance = float(min_distance)
        if not np.isfinite(min_distance):
            raise hqp.errors.TaskDefinitionError(
                f"Distance: min_distance must be finite [m], got "
                f"{min_distance!r}")
        self.min_distance = min_distance
        self._ids: tuple[int, int] | None = None
        self._joints: tuple[int, int] = (0, 0)
        self._pair: collision.PairSet | None = None
        self._last_witness: collision.Witness | None = None
        self._robot: hqp.Robot | None = None  # the bound robot, whose updates `witness` follows
        self._witness_update = -1  # the robot's update count at which _witness was computed

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_robot"] = None  # a copy is bound again by its scheme
        return state

    @property
    def witness(self) -> collision.Witness | None:
        """The pair's :class:`hqp.collision.Witness` at the bound robot's last update.

        Computed on read when the robot was updated since the last :meth:`compute`
        (a step that evaluates the rows natively does not call it); None before the
        robot's first update.
        """
        robot = self._robot
        if (robot is not None and robot._q is not None
                and robot.update_count != self._witness_update):
            self._witness(robot)
        return self._last_witness

    @property
    def dim(self) -> int:
        """1 row (the signed distance)."""
        return 1

    @property
    def is_inequality(self) -> bool:
        """Always True."""
        return True

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Distance | None:
        """Two geometries on non-adjacent joints, spheres off their joints' axes if any.

        Spheres when the robot has them (closed-form distance, no GJK noise in
        the finite differences), preferring spheres whose centres move with
        every dof of their joint (at least :data:`EXAMPLE_LEVER` off a revolute
        axis): a witness point on a joint's axis hides a wrong lever arm in
        the Jacobian. None when the robot has no collision geometry or no pair.
        """
        if not collision.has_collision_geometry(robot):
            return None
        objects = robot.collision_model.geometryObjects
        pairs = collision.self_collision_pairs(robot)
        if not pairs:
            return None
        spheres = [p for p in pairs if all(_is_sphere(objects[i].geometry) for i in p)]
        off_axis = [p for p in spheres
                    if all(_centre_lever(robot, objects[i]) >= EXAMPLE_LEVER for i in p)]
        chosen = off_axis or spheres or pairs
        i, j = chosen[int(rng.integers(len(chosen)))]
        if rng.random() < 0.5:
            i, j = j, i  # either orientation (hqp stores one of them)
        return cls(objects[i].name, objects[j].name, min_distance=float(rng.uniform(0, 0.05)))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the geometry names (raises GeometryNotFound / ModelError)."""
        i = collision.geometry_id(robot, self.geometry1, "Distance")
        j = collision.geometry_id(robot, self.geometry2, "Distance")
        objects = robot.collision_model.geometryObjects
        self._ids = (i, j)
        self._joints = (int(objects[i].parentJoint), int(objects[j].parentJoint))
        self._pair = collision.PairSet([(i, j)])
        self._pair.bind(robot)
        self._robot, self._witness_update = robot, -1

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set ``min_distance`` to the distance at ``q`` (the boundary through ``q``)."""
        if self._ids is None:
            self.bind(robot)
        q = robot.check_configuration(q)
        geometry = robot.collision_model.copy()
        geometry.removeAllCollisionPairs()
        geometry.addCollisionPair(pin.CollisionPair(*self._ids))
        gdata = geometry.createData()
        gdata.distanceRequests[0].gjk_tolerance = collision.GJK_TOLERANCE
        # the step's computation (pinocchio.computeDistances), at q, on private data
        pin.computeDistances(robot.model, robot.model.createData(), geometry, gdata, q)
        self.min_distance = float(gdata.distanceResults[0].min_distance)

    def distance(self, robot: hqp.Robot) -> float:
        """Signed distance [m] at the robot's last update (``min_distance`` not removed)."""
        return self._witness(robot).distance

    def _witness(self, robot: hqp.Robot) -> collision.Witness:
        if self._pair is None:
            self.bind(robot)
        self._last_witness = self._pair.witness(robot, 0)
        self._witness_update = robot.update_count if robot is self._robot else -1
        return self._last_witness

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error ``d − min_distance``, ``∂d/∂q`` and bounds ``0 ≤ J δq − δX ≤ +inf``."""
        w = self._witness(robot)
        J = collision.distance_jacobian(robot, *self._joints, w)[None, :]
        return hqp.TaskTerm(np.array([w.distance - self.min_distance]), J,
                            lower=np.zeros(1), upper=np.full(1, np.inf))

    def _params(self) -> str:
        return (f"geometry1={self.geometry1!r}, geometry2={self.geometry2!r}, "
                f"min_distance={self.min_distance:g}")


EXAMPLE_LEVER = 0.02
"""Smallest speed [m/s per unit joint velocity] of an example sphere's centre
(:meth:`Distance.example`)."""


def _centre_lever(robot: hqp.Robot, obj) -> float:
    """Smallest speed of a geometry's origin over its joint's own dofs (inf on the world)."""
    joint = int(obj.parentJoint)
    if joint == 0:
        return np.inf
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    jm = model.joints[joint]
    S = pin.getJointJacobian(model, data, joint, pin.LOCAL)[:, jm.idx_v:jm.idx_v + jm.nv]
    t = np.asarray(obj.placement.translation)
    return float(np.linalg.norm(S[:3] + np.cross(S[3:].T, t).T, axis=0).min())


def _is_sphere(shape) -> bool:
    return type(shape).__name__ == "Sphere"
