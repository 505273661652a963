"""Distances between collision geometries, their witness points and Jacobians.

The collision tasks (``distance``, ``self_collision``) read the robot's
collision geometry (:attr:`hqp.Robot.collision_model`, a pinocchio
``GeometryModel`` of coal shapes) through this module (``self_collision``
evaluates the same broad phase, distances and rows in one C++ call where it
can, :mod:`hqp.executors.native.collision`; this module is its Python path):

* :class:`PairSet` reads the signed distances and witness points
  (:class:`Witness`) of a task's pairs at the robot's last
  :meth:`hqp.Robot.update`. Every pair any task watches on a robot lives in
  one working copy of its collision model: at each update the first task
  that asks runs one ``pinocchio.updateGeometryPlacements``
  (:func:`update_geometry`), and each pair's distance is computed at most
  once per update, when a task asks, by ``pinocchio.computeDistances``
  (coal, in C++) over the pairs asked for, its witness points read only
  when a task asks for its rows; a stack without collision tasks never
  pays for it, and an update at a bitwise-equal configuration keeps it
  all. :meth:`PairSet.near` is the broad phase: pairs whose distance is
  provably ``activation`` or more are not given to coal, by their
  bounding spheres (:func:`bounding_spheres`) or by a lower bound carried
  from placement to placement (their last distance less how far their
  shapes have moved since, so the small corrections of a step's holding
  recompute only the near pairs);
* :func:`convex_hulls` replaces meshes by their convex hulls (what
  :meth:`hqp.Robot.from_urdf` does by default);
* :class:`PairDistance` computes one pair's distance straight with coal (at
  placements of your own);
* :func:`distance_jacobian` is the distance's derivative from the witness
  points: with ``n`` the unit normal from geometry 1 to geometry 2 (coal's
  convention, ``d = nᵀ(w₂ − w₁)`` when apart),
  ``∂d/∂q = nᵀ (J(w₂) − J(w₁))``, ``J(w)`` the Jacobian (3, nv) of the
  point ``w`` moving with its geometry's parent joint (the joint's
  LOCAL_WORLD_ALIGNED Jacobian from the update, shifted to ``w``);
* :func:`self_collision_pairs` selects the pairs a self-collision
  constraint watches (every pair of geometries on different joints, minus
  adjacent joints and minus the pairs an SRDF disables).

The derivative is exact where the distance is differentiable: shapes apart,
with a unique nearest pair of points (strictly convex shapes, or flat faces
not parallel). On contact or penetration coal's signed distance for convex
primitives (GJK/EPA) stays valid; mesh (BVH) pairs report 0 there. Sphere
pairs are computed in closed form; pairs involving cylinders go through
GJK, whose witness points move with its tolerance and warm start (the
Jacobian of a Panda cylinder pair is within ~4e-5 of finite differences,
not 1e-6), and flat caps make their distance non-smooth where faces align.

Distances are computed by coal through pinocchio with GJK's tolerance
tightened to :data:`~hqp.executors.constants.GJK_TOLERANCE` (pinocchio's default request stops at
1e-6 m).
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, NamedTuple

import coal
import numpy as np
import pinocchio as pin

from hqp.errors import ConfigurationError, InvalidInputError, ModelError, NameNotFound
from hqp.executors.constants import COLLISION_BOUND_SLACK, GJK_TOLERANCE

if TYPE_CHECKING:
    from hqp.robot import Robot

_WORLD_ALIGNED = pin.LOCAL_WORLD_ALIGNED


class GeometryNotFound(NameNotFound):
    """A collision geometry name is not in the robot's collision model."""

    kind = "collision geometry"


class LinkNotFound(NameNotFound):
    """A link named by an SRDF is not in the robot model."""

    kind = "link"


def check_srdf_links(robot: Robot, path: str) -> None:
    """Raise when an SRDF's ``disable_collisions`` names a link the robot lacks.

    pinocchio skips such pairs silently: an SRDF written for another robot
    (or another version of it) would then disable nothing.

    Raises:
        ModelError: The file is not XML.
        LinkNotFound: A ``link1``/``link2`` is not a frame of the model (the
            message names the SRDF and the closest links).
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ModelError(f"could not read SRDF {path}: {exc}") from exc
    links = {f.name for f in robot.model.frames if f.type == pin.FrameType.BODY}
    for element in root.iter("disable_collisions"):
        for attr in ("link1", "link2"):
            name = element.get(attr)
            if name is None or name not in links:
                raise LinkNotFound(str(name), links,
                                   hint=f"SRDF {path} disables the pair ({element.get('link1')}, "
                                        f"{element.get('link2')}), but the robot "
                                        f"{robot.model.name!r} has no such link: is the SRDF "
                                        "written for this robot?")


class Witness(NamedTuple):
    """One pair's distance and nearest points, in the world.

    Attributes:
        distance: Signed distance [m] (< 0: penetration depth, convex shapes).
        point1: Nearest point of geometry 1 (3,) [m].
        point2: Nearest point of geometry 2 (3,) [m].
        normal: Unit normal from geometry 1 to geometry 2 (3,).
    """

    distance: float
    point1: np.ndarray
    point2: np.ndarray
    normal: np.ndarray


def has_collision_geometry(robot: Robot) -> bool:
    """True when ``robot`` carries a collision model with at least one geometry."""
    geometry = getattr(robot, "collision_model", None)
    return geometry is not None and geometry.ngeoms > 0


def require_geometry(robot: Robot, owner: str) -> pin.GeometryModel:
    """The robot's collision model, or a :class:`hqp.errors.ModelError` saying how to load one.

    Args:
        robot: The robot.
        owner: Who asks (named in the message).
    """
    if not has_collision_geometry(robot):
        raise ModelError(
            f"{owner} needs collision geometry, but the robot has none (collision_model is "
            f"{'empty' if getattr(robot, 'collision_model', None) is not None else 'None'}); "
            "load it with hqp.Robot.from_urdf(path, package_dirs=[...]) or pass "
            "geometry=pinocchio.buildGeomFromUrdf(model, path, pinocchio.COLLISION)")
    return robot.collision_model


def geometry_id(robot: Robot, name: str, owner: str = "collision") -> int:
    """Index of a collision geometry by name.

    Raises:
        ModelError: The robot has no collision geometry.
        GeometryNotFound: Unknown name; the message lists the closest names.
    """
    geometry = require_geometry(robot, owner)
    if not isinstance(name, str) or not geometry.existGeometryName(name):
        raise GeometryNotFound(str(name), [o.name for o in geometry.geometryObjects])
    return int(geometry.getGeometryId(name))


class _Workspace:
    """hqp's working copy of a robot's collision model: every pair a task watches, their data.

    One per robot (and collision model). Tasks register their pairs at bind
    time. At each robot update the first task that asks places the
    geometries (one ``pinocchio.updateGeometryPlacements``); distances are
    then computed on demand, each pair at most once per update, in one
    ``pinocchio.computeDistances`` (C++) per request over the pairs not yet
    computed (the others are deactivated in the data for that call), and
    their witness points and normals read in the same pass. A task that
    only needs the pairs closer than some ``activation`` first drops,
    without calling coal, every pair whose distance is provably that large
    (:meth:`lower_bounds`, :meth:`near`). The robot's own
    ``collision_model`` pair list and ``collision_data`` are left to the
    user.
    """

    def __init__(self, robot: Robot):
        self.source = robot.collision_model
        self.geometry = robot.collision_model.copy()
        self.geometry.removeAllCollisionPairs()
        self.index: dict[tuple[int, int], int] = {}
        self.data = self.geometry.createData()
        self.version = 0
        self.placed_at = -1  # the robot's update_count at the last refresh
        self._placed_q: np.ndarray | None = None  # the configuration the geometries are at
        self.placement = 0  # counts the placements (a new q each)
        self.first = np.zeros(0, dtype=int)  # geometry 1 of each stored pair (i < j)
        self.second = np.zeros(0, dtype=int)
        self.ends = np.zeros((0, 2), dtype=int)  # both geometries of each stored pair
        self.cell = np.zeros(0, dtype=int)  # each pair's entry in a flat (ngeoms, ngeoms) array
        self.reach = np.zeros(0)  # both spheres' radii and the bound's slack, per pair [m]
        self.computed = np.zeros(0, dtype=bool)  # pair distance current at this update
        self.witnessed = np.zeros(0, dtype=bool)  # pair witness read at this update
        self._results: list = []  # the data's distance results, one Python handle each
        self.centres_local, self.radii = bounding_spheres(self.geometry)
        # World pose of every geometry at this update, (ngeoms, 12): its sphere's centre
        # [m], then its rotation's rows; and the centres' pairwise distances [m].
        self._poses: np.ndarray | None = None
        self._gaps: np.ndarray | None = None
        self._reset_pairs(0)
        self.support = _support_mask(robot.model)

    def _reset_pairs(self, count: int) -> None:
        """Forget every pair's last distance and witness (``count`` pairs)."""
        self.distance = np.full(count, np.nan)  # each pair's last distance computed [m]
        self.points1 = np.zeros((count, 3))  # its witness points [m] and unit normal,
        self.points2 = np.zeros((count, 3))  # from the stored first geometry to the second
        self.normals = np.zeros((count, 3))
        # each pair's distance lower bound [m] at the poses _bound_poses (of placement
        # _bound_at); -inf: none known yet
        self.bound = np.full(count, -np.inf)
        self._bound_poses: np.ndarray | None = None
        self._bound_at = -1

    def register(self, pairs: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """Pair indices in the working model of ``pairs`` (index pairs), added if new.

        Returns:
            The indices (pairs,), and whether each pair is stored the other
            way round (pinocchio keeps one of ``(i, j)`` and ``(j, i)``).
        """
        keys = [(min(i, j), max(i, j)) for i, j in pairs]
        new = [p for p in dict.fromkeys(keys) if p not in self.index]
        for i, j in new:
            self.index[(i, j)] = len(self.index)
            self.geometry.addCollisionPair(pin.CollisionPair(int(i), int(j)))
            if len(self.geometry.collisionPairs) != len(self.index):
                raise ModelError(f"collision pair ({i}, {j}) was not added to hqp's working "
                                 "collision model; please report this")
        if new:
            self.data = self.geometry.createData()
            for request in self.data.distanceRequests:
                request.gjk_tolerance = GJK_TOLERANCE
            # handles made once: they read the results in place, and indexing pinocchio's
            # vector costs as much per element as reading the result
            self._results = list(self.data.distanceResults)
            stored = np.array(list(self.index), dtype=int).reshape(-1, 2)
            self.first, self.second = stored[:, 0].copy(), stored[:, 1].copy()
            self.ends = stored
            self.cell = self.first * self.geometry.ngeoms + self.second
            self.reach = self.radii[self.first] + self.radii[self.second] + COLLISION_BOUND_SLACK
            self.computed = np.zeros(len(self.index), dtype=bool)
            self.witnessed = np.zeros(len(self.index), dtype=bool)
            self._reset_pairs(len(self.index))
            self.version += 1
            self.placed_at = -1
            self._placed_q = None
        flipped = np.array([i > j for i, j in pairs], dtype=bool)
        return np.array([self.index[p] for p in keys], dtype=int), flipped

    def refresh(self, robot: Robot) -> None:
        """Place the geometries, once per robot update (distances follow on demand)."""
        if robot._q is None:
            raise ConfigurationError("collision distances: robot.update(q) has not been called "
                                     "yet; update the robot at the step's q first")
        if self.placed_at == robot.update_count:
            return
        self.placed_at = robot.update_count
        if self._placed_q is not None and np.array_equal(self._placed_q, robot._q):
            return  # updated again at the same q: same placements, distances and witnesses
        pin.updateGeometryPlacements(robot.model, robot.data, self.geometry, self.data)
        self.computed[:] = False
        self.witnessed[:] = False
        self._poses = self._gaps = None
        self._placed_q = robot._q.copy()
        self.placement += 1

    def _placed(self) -> np.ndarray:
        """World poses (ngeoms, 12) at this update: sphere centre [m], rotation rows."""
        if self._poses is None:
            # tolist(): one conversion of the vector, then plain Python objects (iterating
            # pinocchio's vector itself costs ~3x as much per element)
            H = np.array([M.homogeneous for M in self.data.oMg.tolist()],
                         dtype=float).reshape(-1, 4, 4)
            rotations = H[:, :3, :3]
            poses = np.empty((H.shape[0], 12))
            poses[:, :3] = np.einsum("gij,gj->gi", rotations, self.centres_local) + H[:, :3, 3]
            poses[:, 3:] = rotations.reshape(-1, 9)
            self._poses = poses
        return self._poses

    def _centre_gaps(self) -> np.ndarray:
        """Distances [m] between every two geometries' sphere centres, flat (ngeoms²,)."""
        if self._gaps is None:
            # every pair of geometries at once (ngeoms² entries, in C): faster here than
            # gathering the watched pairs' centres, which outnumber the geometries
            centres = np.ascontiguousarray(self._placed()[:, :3])
            self._gaps = _cdist()(centres, centres).reshape(-1)
        return self._gaps

    def compute(self, rows: np.ndarray) -> None:
        """Make the distances of pairs ``rows`` (indices) current (after :meth:`refresh`)."""
        todo = rows[~self.computed[rows]]
        if todo.size == 0:
            return
        mask = np.zeros((self.geometry.ngeoms, self.geometry.ngeoms), dtype=bool)
        mask[self.first[todo], self.second[todo]] = True
        self.data.setActiveCollisionPairs(self.geometry, mask, True)
        pin.computeDistances(self.geometry, self.data)
        self.computed[todo] = True
        results = self._results
        self._advance()  # the bounds at this update, which the new distances then raise
        self.distance[todo] = [results[k].min_distance for k in todo.tolist()]
        self.bound[todo] = np.maximum(self.bound[todo],
                                      self.distance[todo] - COLLISION_BOUND_SLACK)

    def witness(self, rows: np.ndarray) -> None:
        """Make the witness points and normals of pairs ``rows`` current (after :meth:`compute`)."""
        todo = rows[~self.witnessed[rows]]
        if todo.size == 0:
            return
        results = self._results
        p1, p2, n = [], [], []
        for k in todo.tolist():
            res = results[k]
            p1.append(res.getNearestPoint1())
            p2.append(res.getNearestPoint2())
            n.append(res.normal)
        self.witnessed[todo] = True
        p1 = np.array(p1, dtype=float).reshape(-1, 3)
        p2 = np.array(p2, dtype=float).reshape(-1, 3)
        self.points1[todo], self.points2[todo] = p1, p2
        self.normals[todo] = _unit_normals(p1, p2, np.array(n, dtype=float).reshape(-1, 3))

    def lower_bounds(self, rows: np.ndarray) -> np.ndarray:
        """Lower bounds [m] of the distances of pairs ``rows`` at this update.

        Each pair's bound is the larger of two, each exact as a bound (not
        as a distance, and possibly negative), less
        :data:`COLLISION_BOUND_SLACK`:

        * the spheres: a shape lies inside its bounding sphere, so no point
          of one is closer to a point of the other than the centres' gap
          minus both radii;
        * the bound of the last update it was asked at (its distance, when
          it was computed then) less how far the two shapes' points can
          have moved since: a point of a shape within ``r`` of its sphere's
          centre moved at most ``|Δc| + r ‖ΔR‖₂`` (the centre's
          displacement, the rotation's change on a lever of at most ``r``;
          ``‖ΔR‖₂ ≤ ‖ΔR‖_F / √2`` for the difference of two rotations).
          Carried from update to update, the moves add up (the triangle
          inequality), so the bound stays one.
        """
        self._advance()
        return self.bound[rows].copy()

    def _advance(self) -> None:
        """Carry every pair's bound to this update (once per update; :meth:`lower_bounds`)."""
        if self._bound_at == self.placement:
            return
        poses = self._placed()
        sphere = self._centre_gaps()[self.cell] - self.reach
        if self._bound_poses is None:
            self.bound = sphere
        else:
            change = poses - self._bound_poses
            shift = np.einsum("gk,gk->g", change[:, :3], change[:, :3])
            turn = np.einsum("gk,gk->g", change[:, 3:], change[:, 3:])
            moved = np.sqrt(shift) + self.radii * np.sqrt(0.5 * turn)  # per geometry [m]
            self.bound = np.maximum(sphere, self.bound - moved[self.first] - moved[self.second])
        self._bound_poses = poses
        self._bound_at = self.placement

    def near(self, rows: np.ndarray, activation: float) -> np.ndarray:
        """Positions in ``rows`` of the pairs closer than ``activation`` [m], distances current.

        Pairs whose distance is provably ``activation`` or more
        (:meth:`lower_bounds`) are not given to coal.
        """
        self._advance()
        candidates = np.flatnonzero(self.bound[rows] < activation)
        self.compute(rows[candidates])
        d = self.distance[rows[candidates]]
        return candidates[d < activation]


def _cdist():
    """The function ``scipy.spatial.distance.cdist``, imported at its first use (~0.3 s)."""
    from scipy.spatial.distance import cdist

    return cdist


def _unit_normals(points1: np.ndarray, points2: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Unit normals (m, 3) from coal's; where coal left one unset, the witness points' gap.

    coal leaves the normal unset (zero) for some shape pairs; the direction from
    the first witness point to the second replaces it (+z when they coincide).
    """
    norms = np.sqrt(np.add.reduce(normals * normals, axis=1))  # np.linalg.norm's sum
    unset = ~(norms > 0.5)
    if unset.any():
        gap = points2[unset] - points1[unset]
        size = np.linalg.norm(gap, axis=1)
        fallback = np.tile([0.0, 0.0, 1.0], (gap.shape[0], 1))
        apart = size > 0
        fallback[apart] = gap[apart] / size[apart, None]
        normals[unset] = fallback
        norms[unset] = 1.0
    return normals / norms[:, None]


def _support_mask(model: pin.Model) -> np.ndarray:
    """(njoints, nv) 1.0 where a velocity coordinate moves joint ``j`` (its support), else 0."""
    mask = np.zeros((model.njoints, model.nv))
    for j in range(1, model.njoints):
        for s in model.supports[j]:
            if s > 0:
                a = model.joints[s].idx_v
                mask[j, a:a + model.joints[s].nv] = 1.0
    return mask


def bounding_spheres(geometry: pin.GeometryModel) -> tuple[np.ndarray, np.ndarray]:
    """A sphere containing each geometry, in the geometry's own frame.

    The centre of the shape's local bounding box and the largest distance
    from it to a vertex (convex hulls and meshes) or the box's half diagonal
    (primitives: coal's ``aabb_radius``).

    Returns:
        Centres (ngeoms, 3) [m] in each shape's own frame (where ``oMg``
        places it), and radii (ngeoms,) [m].
    """
    centres, radii = [], []
    for obj in geometry.geometryObjects:
        shape = obj.geometry
        shape.computeLocalAABB()
        centre = np.array(shape.aabb_center, dtype=float)
        radius = float(shape.aabb_radius)
        points = _vertices(shape)
        if points is not None and len(points):
            radius = min(radius, float(np.linalg.norm(points - centre, axis=1).max()))
        centres.append(centre)
        radii.append(radius)
    return np.array(centres, dtype=float).reshape(-1, 3), np.array(radii, dtype=float)


def _vertices(shape) -> np.ndarray | None:
    """The vertices (k, 3) [m] of a convex hull or a mesh, None for a primitive."""
    try:
        if isinstance(shape, coal.ConvexBase):
            return np.array(shape.points(), dtype=float).reshape(-1, 3)
        if isinstance(shape, coal.BVHModelBase):
            return np.array(shape.vertices(), dtype=float).reshape(-1, 3)
    except (AttributeError, TypeError):  # a coal build without these accessors
        return None
    return None


_WORKSPACES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _workspace(robot: Robot) -> _Workspace:
    require_geometry(robot, "collision distances")
    ws = _WORKSPACES.get(robot)
    if ws is None or ws.source is not robot.collision_model:
        ws = _WORKSPACES[robot] = _Workspace(robot)
    return ws


def update_geometry(robot: Robot) -> pin.GeometryData:
    """Place every collision geometry at the robot's last update, once per update.

    The first call after a :meth:`hqp.Robot.update` runs
    ``pinocchio.updateGeometryPlacements`` on hqp's working collision model
    of the robot; later calls at the same update return at once. Pair
    distances are computed when a :class:`PairSet` asks for them.

    Returns:
        hqp's working geometry data of the robot (``oMg`` current).

    Raises:
        ModelError: The robot has no collision geometry.
        ConfigurationError: ``robot.update(q)`` has not been called.
    """
    ws = _workspace(robot)
    ws.refresh(robot)
    return ws.data


class PairSet:
    """Pairs of collision geometries whose distances a task reads at each update.

    The distances come from the robot's shared working model (one placement
    update per robot update for all collision tasks, each pair's distance
    computed at most once per update, by ``pinocchio.computeDistances``).

    Args:
        pairs: Geometry index pairs ``(i, j)``; the witness points and normal
            are reported from ``i`` to ``j``.
    """

    def __init__(self, pairs: Sequence[tuple[int, int]]):
        self.pairs = [(int(i), int(j)) for i, j in pairs]
        self._ws: _Workspace | None = None
        self._version = -1
        self._rows = np.zeros(0, dtype=int)
        self._flipped = np.zeros(0, dtype=bool)

    def __getstate__(self) -> dict:
        return {"pairs": self.pairs}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["pairs"])

    def _ready(self, robot: Robot) -> _Workspace:
        ws = _workspace(robot)
        if ws is not self._ws or ws.version != self._version:
            self._rows, self._flipped = ws.register(self.pairs)
            self._ws, self._version = ws, ws.version
        ws.refresh(robot)
        return ws

    def bind(self, robot: Robot) -> None:
        """Register the pairs on ``robot`` (at build time, so steps never add any)."""
        ws = _workspace(robot)
        self._rows, self._flipped = ws.register(self.pairs)
        self._ws, self._version = ws, ws.version

    def placement(self, robot: Robot) -> tuple:
        """What the pairs' distances are a function of at the robot's last update.

        Equal for two updates at the same configuration (bitwise), so a task
        may keep what it computed from them: ``(workspace, placement count)``.
        """
        ws = self._ready(robot)
        return ws, ws.placement

    def distances(self, robot: Robot) -> np.ndarray:
        """Every pair's signed distance [m] at the robot's last update, (pairs,)."""
        ws = self._ready(robot)
        ws.compute(self._rows)
        return ws.distance[self._rows].copy()

    def near(self, robot: Robot, activation: float) -> tuple[np.ndarray, np.ndarray]:
        """The pairs closer than ``activation`` [m] at the robot's last update.

        Exact: a pair is left out only when its distance is ``activation`` or
        more (its bounding spheres that far apart, or coal's distance).

        Returns:
            Their positions in :attr:`pairs` (increasing) and their signed
            distances [m].
        """
        ws = self._ready(robot)
        if activation == np.inf:
            ws.compute(self._rows)
            chosen = np.arange(len(self._rows))
        else:
            chosen = ws.near(self._rows, float(activation))
        return chosen, ws.distance[self._rows[chosen]].copy()

    def witness(self, robot: Robot, k: int) -> Witness:
        """Pair ``k``'s :class:`Witness` at the robot's last update."""
        d, p1, p2, n = self.witnesses(robot, [k])
        return Witness(float(d[0]), p1[0], p2[0], n[0])

    def witnesses(self, robot: Robot, ks: Sequence[int]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The :class:`Witness` of pairs ``ks`` at the robot's last update, as arrays.

        Returns:
            Distances (m,) [m], points on geometry 1 (m, 3) and on geometry 2
            (m, 3) [m], unit normals from 1 to 2 (m, 3), each pair reported
            from its ``i`` to its ``j`` as :meth:`witness` does.
        """
        ws = self._ready(robot)
        ks = np.asarray(ks, dtype=int).reshape(-1)
        rows = self._rows[ks]
        ws.compute(rows)
        ws.witness(rows)
        p1, p2, n = ws.points1[rows], ws.points2[rows], ws.normals[rows]
        flipped = self._flipped[ks]
        if flipped.any():  # stored as (j, i): report from i to j
            p1[flipped], p2[flipped] = p2[flipped], p1[flipped]
            n[flipped] *= -1.0
        return ws.distance[rows], p1, p2, n


def _witness(res) -> Witness:
    p1 = np.array(res.getNearestPoint1())
    p2 = np.array(res.getNearestPoint2())
    n = np.array(res.normal)
    norm = float(np.linalg.norm(n))
    if not norm > 0.5:  # coal leaves the normal unset for some shape pairs
        gap = p2 - p1
        size = float(np.linalg.norm(gap))
        n = gap / size if size > 0 else np.array([0.0, 0.0, 1.0])
    else:
        n = n / norm
    return Witness(float(res.min_distance), p1, p2, n)


class PairDistance:
    """Signed distance of one pair of collision geometries, straight from coal.

    For placements outside a robot update (e.g. at another configuration);
    the tasks use :class:`PairSet`.

    Args:
        geometry: The collision model.
        id1: Index of geometry 1.
        id2: Index of geometry 2.
    """

    __slots__ = ("id1", "id2", "_shape1", "_shape2", "_request", "_result")

    def __init__(self, geometry: pin.GeometryModel, id1: int, id2: int):
        self.id1, self.id2 = int(id1), int(id2)
        self._shape1 = geometry.geometryObjects[self.id1].geometry
        self._shape2 = geometry.geometryObjects[self.id2].geometry
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._request.gjk_tolerance = GJK_TOLERANCE
        self._result = coal.DistanceResult()

    def compute(self, gdata: pin.GeometryData) -> Witness:
        """The pair's :class:`Witness` at the placements ``gdata.oMg``."""
        res = self._result
        res.clear()
        coal.distance(self._shape1, gdata.oMg[self.id1], self._shape2, gdata.oMg[self.id2],
                      self._request, res)
        return _witness(res)


def point_jacobian(robot: Robot, joint: int, point: np.ndarray) -> np.ndarray:
    """Jacobian (3, nv) [m/rad] of a world point moving with joint ``joint``.

    From the joint Jacobians of the last update (world-aligned axes):
    ``J(w) = J_v − [w − p_j]× J_ω``. Joint 0 (the world) gives zeros.
    """
    if joint == 0:
        return np.zeros((3, robot.nv))
    J6 = pin.getJointJacobian(robot.model, robot.data, joint, _WORLD_ALIGNED)
    r = point - robot.data.oMi[joint].translation
    return J6[:3] - _skew(r) @ J6[3:]


def distance_jacobian(robot: Robot, joint1: int, joint2: int, witness: Witness,
                      out: np.ndarray | None = None, _cache: dict | None = None) -> np.ndarray:
    """``∂d/∂q = nᵀ (J(w₂) − J(w₁))`` (nv,) [m/rad] from a pair's witness points.

    Args:
        robot: The robot, updated where the witness was computed.
        joint1: Parent joint of geometry 1.
        joint2: Parent joint of geometry 2.
        witness: The pair's :class:`Witness`.
        out: Optional output (nv,), written in place.

    Returns:
        The row (``out`` when given).
    """
    out = np.zeros(robot.nv) if out is None else out
    out[:] = 0.0
    n = witness.normal
    n0, n1, n2 = float(n[0]), float(n[1]), float(n[2])
    cache = {} if _cache is None else _cache
    for joint, point, sign in ((joint2, witness.point2, 1.0), (joint1, witness.point1, -1.0)):
        if joint == 0:
            continue
        entry = cache.get(joint)
        if entry is None:
            entry = cache[joint] = (
                pin.getJointJacobian(robot.model, robot.data, joint, _WORLD_ALIGNED),
                robot.data.oMi[joint].translation)
        J6, origin = entry
        r0, r1, r2 = (float(x) for x in point - origin)
        # nᵀ (J_v − [r]× J_ω) = [n; r × n]ᵀ J6
        lever = np.array([sign * n0, sign * n1, sign * n2, sign * (r1 * n2 - r2 * n1),
                          sign * (r2 * n0 - r0 * n2), sign * (r0 * n1 - r1 * n0)])
        out += lever @ J6
    return out


def distance_jacobians(robot: Robot, joints: np.ndarray, witnesses: Sequence[Witness],
                       out: np.ndarray) -> np.ndarray:
    """:func:`distance_jacobian` of many pairs into the rows of ``out`` (m, nv).

    Args:
        robot: The robot, updated where the witnesses were computed.
        joints: Parent joints of each pair's geometries (m, 2).
        witnesses: The pairs' witnesses (m,).
        out: Output (m, nv).
    """
    m = len(witnesses)
    if m == 0:
        out[:] = 0.0
        return out
    return witness_jacobians(robot, joints,
                             np.array([w.point1 for w in witnesses], dtype=float),
                             np.array([w.point2 for w in witnesses], dtype=float),
                             np.array([w.normal for w in witnesses], dtype=float), out)


def witness_jacobians(robot: Robot, joints: np.ndarray, points1: np.ndarray,
                      points2: np.ndarray, normals: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``nᵀ (J(w₂) − J(w₁))`` of many pairs into the rows of ``out`` (m, nv) [m/rad].

    One product with the robot's world Jacobian (pinocchio's ``data.J`` of the
    update, 6 × nv, spatial velocities at the world origin): a point ``w``
    moving with joint ``j`` has velocity ``v + ω × w`` from the columns of
    ``j``'s support, so ``nᵀ J(w) = [n; w × n]ᵀ J`` on those columns.

    Args:
        robot: The robot, updated where the witness points were computed.
        joints: Parent joints of each pair's geometries (m, 2).
        points1: Witness points on geometry 1 (m, 3) [m].
        points2: Witness points on geometry 2 (m, 3) [m].
        normals: Unit normals from geometry 1 to geometry 2 (m, 3).
        out: Output (m, nv).
    """
    m = points1.shape[0]
    if m == 0:
        out[:] = 0.0
        return out
    joints = np.asarray(joints, dtype=int).reshape(m, 2)
    support = _workspace(robot).support
    # Both ends of every pair as one list: geometry 2 adds, geometry 1 subtracts.
    lever = np.empty((2 * m, 6))
    normal, moment = lever[:, :3], lever[:, 3:]
    normal[:m], normal[m:] = normals, -normals
    point = np.concatenate([points2, points1])
    # w × n by rolled columns: np.cross costs more than the product that follows here
    np.subtract(point[:, _NEXT] * normal[:, _AFTER], point[:, _AFTER] * normal[:, _NEXT],
                out=moment)
    rows = lever @ robot.data.J
    rows *= support[np.concatenate([joints[:, 1], joints[:, 0]])]
    np.add(rows[:m], rows[m:], out=out)
    return out


_NEXT, _AFTER = [1, 2, 0], [2, 0, 1]  # (a × b)_k = a_{k+1} b_{k+2} − a_{k+2} b_{k+1}


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def convex_hulls(geometry: pin.GeometryModel) -> pin.GeometryModel:
    """Replace every mesh of ``geometry`` by its convex hull, in place (primitives stay).

    coal's ``buildConvexHull`` (qhull, triangulated faces). A hull contains
    its mesh, so a distance between hulls is a lower bound of the distance
    between the meshes; hulls keep a signed distance (GJK/EPA) where meshes
    in contact report 0.

    Returns:
        ``geometry``.
    """
    for obj in geometry.geometryObjects:
        mesh = obj.geometry
        if isinstance(mesh, coal.BVHModelBase):
            try:
                mesh.buildConvexHull(True, "Qt")
            except Exception as exc:  # qhull refuses flat or degenerate meshes
                raise ModelError(f"could not build the convex hull of collision mesh "
                                 f"{obj.name!r} ({mesh.num_vertices} vertices): {exc}; load "
                                 "the robot with collision='mesh' to keep the meshes") from exc
            obj.geometry = mesh.convex
    return geometry


def adjacent_joints(model: pin.Model, joint1: int, joint2: int) -> bool:
    """True when one joint is the other's parent in the kinematic tree."""
    return model.parents[joint1] == joint2 or model.parents[joint2] == joint1


def self_collision_pairs(robot: Robot, srdf: str | os.PathLike | None = None, *,
                         exclude_adjacent: bool = True,
                         exclude: Iterable[tuple[str, str]] = ()) -> list[tuple[int, int]]:
    """The geometry pairs a self-collision constraint watches, as index pairs (i < j).

    Every pair of the robot's collision geometries, minus:

    * pairs on the same joint (they never move relative to each other; links
      merged by fixed joints count as one);
    * pairs on adjacent joints (one the other's parent), when
      ``exclude_adjacent`` — their meshes touch at the joint by construction;
    * pairs an SRDF disables (``<disable_collisions link1= link2=>``, through
      ``pinocchio.removeCollisionPairs``), when ``srdf`` is given;
    * pairs named in ``exclude`` (geometry names, either order).

    The robot's own ``collision_model.collisionPairs`` is left untouched.

    Args:
        robot: A robot with collision geometry.
        srdf: Path of an SRDF file, or None.
        exclude_adjacent: Drop pairs on parent/child joints.
        exclude: More pairs to drop, by geometry name.

    Returns:
        Sorted ``(i, j)`` geometry indices.

    Raises:
        ModelError: No collision geometry, or the SRDF cannot be read.
        LinkNotFound: The SRDF names a link the robot lacks.
        GeometryNotFound: A name in ``exclude`` is unknown.
    """
    geometry = require_geometry(robot, "self_collision_pairs")
    model = robot.model
    objects = geometry.geometryObjects
    work = geometry.copy()
    work.addAllCollisionPairs()
    if srdf is not None:
        path = os.fspath(srdf)
        if not os.path.isfile(path):
            raise ModelError(f"SRDF file {path!r} does not exist; give the path to a .srdf "
                             "file (or srdf=None to use adjacency only)")
        check_srdf_links(robot, path)
        try:
            pin.removeCollisionPairs(model, work, path)
        except Exception as exc:  # pinocchio raises plain RuntimeError
            raise ModelError(f"pinocchio could not read SRDF {path}: {exc}") from exc
    dropped = set()
    for pair in exclude:
        if len(pair) != 2:
            raise InvalidInputError(f"exclude holds {pair!r}; expected pairs of geometry names")
        a, b = (geometry_id(robot, name, "self_collision_pairs") for name in pair)
        dropped.add((min(a, b), max(a, b)))
    pairs = []
    for cp in work.collisionPairs:
        i, j = sorted((int(cp.first), int(cp.second)))
        ji, jj = objects[i].parentJoint, objects[j].parentJoint
        if ji == jj or (exclude_adjacent and adjacent_joints(model, ji, jj)):
            continue
        if (i, j) in dropped:
            continue
        pairs.append((i, j))
    return sorted(set(pairs))


def native_self_collision(robot: Robot, pairs: Sequence[tuple[int, int]]):
    """The C++ evaluator of ``pairs`` (i < j) on ``robot``: broad phase, distances and rows.

    See :class:`hqp.executors.native.collision.NativeSelfCollision`.

    Raises:
        UnsupportedTaskError: The rows cannot run in C++ here (another coal
            than the build's, a mesh, ...); the message says why.
    """
    # the native core's kinematics module loads the built-in task rows, which import this
    # module: loaded when a task binds, not at import
    from hqp.executors.native.collision import NativeSelfCollision

    return NativeSelfCollision(robot, pairs)


def pair_names(robot: Robot, pairs: Sequence[tuple[int, int]]) -> list[tuple[str, str]]:
    """Geometry names of index pairs."""
    objects = robot.collision_model.geometryObjects
    return [(objects[i].name, objects[j].name) for i, j in pairs]


__all__ = ["GJK_TOLERANCE", "GeometryNotFound", "LinkNotFound", "PairDistance", "PairSet",
           "Witness", "adjacent_joints", "bounding_spheres", "check_srdf_links", "convex_hulls",
           "distance_jacobian", "distance_jacobians", "geometry_id", "has_collision_geometry",
           "native_self_collision", "pair_names", "point_jacobian", "require_geometry",
           "self_collision_pairs", "update_geometry", "witness_jacobians"]
