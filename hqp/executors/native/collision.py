"""The self-collision rows in C++ on coal: broad phase, distances, witnesses, rows in one call.

:class:`NativeSelfCollision` hands a robot's collision geometries (convex
hulls as their vertices and triangles, spheres, capsules, cylinders and
boxes as their sizes), the watched pairs and their bounding spheres
(:func:`hqp.collision.bounding_spheres`) over to C++ once; each
:meth:`~NativeSelfCollision.evaluate` then computes, with the GIL released,
the kinematics at ``q``, the geometries' placements, the broad phase of
:meth:`hqp.collision.PairSet.near` (the spheres' gap and the bound carried
from the last call) and, per pair, the gap along its last separating
direction (a lower bound of its distance from two support points), coal's
signed distance of every pair left (coal's distance function for the two
shapes on one GJK solver reset before each pair to a fresh solver's start,
so the witness points do not depend on earlier queries; GJK stops on a pair
once its separating plane proves it beyond activation), and the rows
``nᵀ (J(w₂) − J(w₁))`` of the pairs closer than the activation distance
(:func:`hqp.collision.witness_jacobians`). Every bound is a lower bound of
the distance: the carried state decides how much GJK runs, never which
pairs or rows come out.

coal is a compiled library of the pin wheels (``libcoal.so``, whose soname
carries no version): the coal part is a shared library of its own
(``libhqp_collision``) that the kinematics module opens only after
:func:`coal_mismatch` has found the runtime coal to be the version it was
built against, so a different coal makes ``self_collision`` take its Python
path (with the reason) and cannot break the rest of the native core.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import coal
import numpy as np

from hqp.collision import GJK_TOLERANCE, bounding_spheres
from hqp.errors import ModelError, UnsupportedTaskError
from hqp.executors.constants import COLLISION_BOUND_SLACK
from hqp.executors.native import _kinematics
from hqp.executors.native.kinematics import NativeModel
from hqp.robot import Robot

BUILT_COAL_VERSION: str = str(_kinematics.COAL_VERSION)
"""The coal version the native self-collision rows were compiled against."""

# Shape kind codes of hqp_native/collision.hpp (ShapeKind).
_CONVEX, _SPHERE, _CAPSULE, _CYLINDER, _BOX = range(5)
_REBUILT = frozenset({"Convex", "Sphere", "Capsule", "Cylinder", "Box"})
"""The coal shape classes the C++ rows rebuild (Convex: coal's Convex of triangles)."""


def _library() -> Path | None:
    """The coal part's shared library next to the kinematics module, or None."""
    here = Path(_kinematics.__file__).parent
    found = sorted(here.glob("libhqp_collision.*"))
    return found[0] if found else None


def coal_mismatch() -> str | None:
    """Why the native self-collision rows cannot run in this process, or None when they can.

    They can when the coal that pinocchio loaded (``coal.__version__``, the
    Python binding of the same ``libcoal.so``) is the version they were
    built against, and their library is installed.
    """
    runtime = getattr(coal, "__version__", None)
    if runtime != BUILT_COAL_VERSION:
        return (f"hqp's native self-collision rows were built against coal {BUILT_COAL_VERSION}, "
                f"but this process runs coal {runtime}: linking a different coal could break "
                "silently, so self_collision runs on its Python path; reinstall hqp against this "
                "pin (pip install --force-reinstall --no-deps hqp) to get the native rows")
    if _library() is None:
        return (f"hqp's native self-collision library (libhqp_collision) is not next to "
                f"{_kinematics.__file__}; reinstall hqp (pip install --force-reinstall hqp)")
    return None


def _shape(obj, used: bool) -> tuple:
    """(kind, points, triangles, sizes) of a geometry for C++, or raise UnsupportedTaskError."""
    shape = obj.geometry
    if not used:  # in no watched pair: never given to coal
        return (_SPHERE, [], [], [0.0])
    kind = type(shape).__name__
    if kind not in _REBUILT:
        raise UnsupportedTaskError(f"collision geometry {obj.name!r} is a {kind}; the native "
                                   "self-collision rows take convex hulls (the default of "
                                   "hqp.Robot.from_urdf), spheres, capsules, cylinders and boxes")
    if shape.getSweptSphereRadius() != 0.0:
        raise UnsupportedTaskError(f"collision geometry {obj.name!r} ({kind}) has a swept-sphere "
                                   "radius, which the native rows do not rebuild")
    if kind == "Convex":
        points = np.asarray(shape.points(), dtype=float).reshape(-1)
        triangles = []
        for i in range(shape.num_polygons):
            face = shape.polygons(i)
            triangles.extend((int(face[0]), int(face[1]), int(face[2])))
        return (_CONVEX, points.tolist(), triangles, [])
    if kind == "Sphere":
        return (_SPHERE, [], [], [float(shape.radius)])
    if kind == "Capsule":
        return (_CAPSULE, [], [], [float(shape.radius), float(shape.halfLength)])
    if kind == "Cylinder":
        return (_CYLINDER, [], [], [float(shape.radius), float(shape.halfLength)])
    return (_BOX, [], [], [float(x) for x in shape.halfSide])


class NativeSelfCollision:
    """A self-collision task's pairs evaluated in C++ (see the module docstring).

    Args:
        robot: The robot (its model and collision model are read once).
        pairs: Geometry index pairs ``(i, j)`` with ``i < j``, in row order.

    Raises:
        UnsupportedTaskError: The runtime coal is not the one the rows were
            built against (:func:`coal_mismatch`), a watched geometry is a
            shape the rows do not rebuild (a mesh: ``collision="mesh"``), or
            the robot has a joint kind the native kinematics does not build;
            the message says which.
    """

    def __init__(self, robot: Robot, pairs: Sequence[tuple[int, int]]):
        reason = coal_mismatch()
        if reason is not None:
            raise UnsupportedTaskError(reason)
        geometry = robot.collision_model
        objects = geometry.geometryObjects
        pairs = [(int(i), int(j)) for i, j in pairs]
        if any(not i < j for i, j in pairs):
            raise ValueError("pairs must be (i, j) with i < j")  # the task's own sorted pairs
        used = {g for pair in pairs for g in pair}
        shapes = [_shape(obj, g in used) for g, obj in enumerate(objects)]
        try:
            model = NativeModel.of(robot)  # the robot's one build (copied by the C++ rows)
        except ModelError as exc:
            raise UnsupportedTaskError(f"the native self-collision rows need the native "
                                       f"kinematics: {exc}") from None
        placements = np.array([np.concatenate([obj.placement.rotation.reshape(9),
                                               obj.placement.translation]) for obj in objects],
                              dtype=float).reshape(-1)
        centres, radii = bounding_spheres(geometry)
        self.arguments = (str(_library()), shapes, [int(obj.parentJoint) for obj in objects],
                          placements.tolist(), centres.reshape(-1).tolist(), radii.tolist(),
                          [i for i, _ in pairs], [j for _, j in pairs], GJK_TOLERANCE,
                          COLLISION_BOUND_SLACK)
        """What the C++ evaluator is built from after the model (the fused step
        builds its own: ``Step.attach_self_collision(task, *arguments)``)."""
        self._handle = _kinematics.SelfCollision(model._model, *self.arguments)
        self.robot = robot
        self.pairs = pairs

    def evaluate(self, q: np.ndarray, activation: float) -> tuple[np.ndarray, ...]:
        """The pairs closer than ``activation`` [m] at ``q`` (nq,), one C++ call.

        ``q`` must be a valid configuration (the task reads the robot's, which
        :meth:`hqp.Robot.update` checked).

        Returns:
            Positions in :attr:`pairs` of the pairs closer than ``activation``
            (m,) int, increasing; their signed distances (m,) [m]; witness
            points on the first (m, 3) and second (m, 3) geometry [m]; unit
            normals from the first to the second (m, 3); ``∂d/∂q`` (m, nv)
            [m/rad]; and how many pairs went to coal (int).
        """
        return self._handle.evaluate(q, float(activation))


__all__ = ["BUILT_COAL_VERSION", "NativeSelfCollision", "coal_mismatch"]
