"""Support-polygon task (an inequality): the CoM's ground projection inside the support."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

import hqp


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of planar points, counter-clockwise, collinear points dropped (k, 2).

    Andrew's monotone chain.

    Args:
        points: (n, 2) points [m].
    """
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, float)})
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


class CoMSupport(hqp.Task):
    """Keep the CoM's ground projection inside a convex support polygon, with a margin.

    The polygon (vertices ``v_i`` counter-clockwise in the world's x-y plane)
    has one row per edge: with ``n_i`` the edge's unit inward normal, the
    signed distance of the CoM's projection ``c_xy`` to the edge's line is
    ``d_i = n_iᵀ (c_xy − v_i)`` (> 0 inside), and the row asks
    ``d_i ≥ margin``: error ``e_i = d_i − margin`` [m], Jacobian
    ``n_iᵀ J_com,xy``, bounds ``0 ≤ J δq − δX ≤ +inf`` (as
    :class:`~tasks.half_space.HalfSpace`: with ``gain = 1`` one step may
    reach the margin, smaller gains slow the approach).

    The polygon is either given (``polygon``, world x-y vertices), or the
    convex hull of contact points fixed in ``contact_frames`` (e.g. the four
    corners of each sole, ``contact_points`` in each frame's coordinates),
    projected on the ground along world z. It is computed **once**, at
    :meth:`bind` from the configuration ``q`` given (or the robot's last
    :meth:`hqp.Robot.update` when ``q`` is None; a robot never updated: at
    its first update, i.e. at the first step of the scheme), and then frozen: the feet
    are meant to be held by a higher-priority (or the same) level, and a
    frozen polygon makes the rows' Jacobian exact. Recompute it with
    :meth:`set_support_from_configuration` when the contacts change (the
    number of rows may change: rebuild the scheme then).

    Only the ``hqp`` scheme honours inequality rows.

    Args:
        contact_frames: Frame names of the contacts (e.g. both soles).
        contact_points: Points in every contact frame's coordinates (p, 3) [m]
            (e.g. sole corners); default the frame origin.
        polygon: Instead of contact frames, the polygon's vertices (k, 2) in
            world x-y [m] (any order: the convex hull is taken).
        margin: Required distance from every edge [m] (may be negative).
        q: Configuration (nq,) at which the contact frames' polygon is
            computed in :meth:`bind`.
        gain, weight, label, max_step: See :class:`hqp.Task`.

    Raises:
        TaskDefinitionError: Neither or both of ``contact_frames`` and
            ``polygon``, or a polygon of fewer than 3 non-collinear points.
    """

    name = "com_support"

    def __init__(self, contact_frames: Sequence[str] | None = None, contact_points=None, *,
                 polygon=None, margin: float = 0.0, q=None, gain: float = 1.0,
                 weight: float = 1.0, label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        owner = "CoMSupport"
        if (contact_frames is None) == (polygon is None):
            raise hqp.errors.TaskDefinitionError(
                f"{owner}: give either contact_frames (frame names) or "
                "polygon (k, 2) world x-y vertices, not both or neither")
        if not np.isfinite(margin):
            raise hqp.errors.TaskDefinitionError(
                f"{owner}: margin must be finite [m], got {margin!r}")
        self.margin = float(margin)
        self.contact_frames = None if contact_frames is None else list(contact_frames)
        if self.contact_frames is not None and (
                not self.contact_frames or not all(isinstance(f, str)
                                                   for f in self.contact_frames)):
            raise hqp.errors.TaskDefinitionError(
                f"{owner}: contact_frames must be a non-empty list "
                f"of frame names, got {contact_frames!r}")
        pts = np.zeros((1, 3)) if contact_points is None else np.array(contact_points, float)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise hqp.errors.TaskDefinitionError(
                f"{owner}: contact_points must be a finite (p, 3) "
                f"array [m], got shape {pts.shape}")
        if pts.shape[0] == 0:
            raise hqp.errors.TaskDefinitionError(
                f"{owner}: contact_points is empty (shape (0, 3)); "
                "give at least one point per contact frame (e.g. "
                "the four sole corners), or None for the frame "
                "origins")
        self.contact_points = pts
        self.q = None if q is None else np.array(q, float)
        self._vertices: np.ndarray | None = None
        self._pending: hqp.Robot | None = None  # bound before the robot's first update
        self._normals = np.zeros((0, 2))
        self._offsets = np.zeros(0)
        if polygon is not None:
            poly = np.array(polygon, float)
            if poly.ndim != 2 or poly.shape[1] != 2 or not np.all(np.isfinite(poly)):
                raise hqp.errors.TaskDefinitionError(
                    f"{owner}: polygon must be a finite (k, 2) array "
                    f"of world x-y vertices [m], got shape {poly.shape}")
            self._set_polygon(poly)

    # ----------------------------------------------------------- polygon
    def _set_polygon(self, points: np.ndarray) -> None:
        hull = convex_hull(points)
        if len(hull) < 3:
            raise hqp.errors.TaskDefinitionError(

                f"CoMSupport: the support polygon of {len(points)} points has only {len(hull)} "
                "non-collinear vertices, expected at least 3; give contact_points (e.g. the "
                "four corners of each sole) or a polygon with area")
        edges = np.roll(hull, -1, axis=0) - hull
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        self._vertices = hull
        self._normals = normals
        self._offsets = np.einsum("ij,ij->i", normals, hull)

    @property
    def polygon(self) -> np.ndarray | None:
        """The support polygon's vertices (k, 2) [m], counter-clockwise (a copy), or None."""
        return None if self._vertices is None else self._vertices.copy()

    def contact_positions(self, robot: hqp.Robot, q) -> np.ndarray:
        """World positions (n_frames · p, 3) [m] of the contact points at ``q``."""
        out = []
        for frame in self.contact_frames:
            pose = robot.frame_pose(q, frame)
            out.append(pose.translation + self.contact_points @ pose.rotation.T)
        return np.concatenate(out)

    def set_support_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Recompute the polygon from the contact frames at ``q`` (nq,)."""
        if self.contact_frames is None:
            raise hqp.errors.TaskDefinitionError(
                "CoMSupport: this task has a given polygon and no "
                "contact_frames to recompute it from")
        self._set_polygon(self.contact_positions(robot, q)[:, :2])

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Move every edge parallel to itself to ``margin`` from the CoM projection at ``q``.

        Each row's constraint boundary then passes through ``q`` (every error
        zero), as :meth:`tasks.half_space.HalfSpace.set_target_from_configuration`
        does for one plane; the polygon shrinks to a point (for contract tests).
        """
        if self._vertices is None:
            self.bind(robot)
        self._offsets = self._normals @ robot.com(q)[:2] - self.margin

    # ---------------------------------------------------------- contract
    @property
    def dim_known(self) -> bool:
        """Whether :attr:`dim` can be read: the polygon is, or can now be, computed."""
        return self._vertices is not None or (self._pending is not None
                                              and self._pending._q is not None)

    @property
    def dim(self) -> int:
        """One row per polygon edge.

        Known once the polygon is: at construction, at bind, or at the bound
        robot's first update.
        """
        if self._vertices is None and self._pending is not None and self._pending._q is not None:
            self.set_support_from_configuration(self._pending, self._pending.q)
            self._pending = None
        if self._vertices is None:
            raise hqp.errors.TaskDefinitionError(
                "CoMSupport: the support polygon is not computed "
                "yet; bind the task to a robot first")
        return len(self._offsets)

    @property
    def is_inequality(self) -> bool:
        """Always True."""
        return True

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> CoMSupport:
        """A random hexagon-ish polygon within 0.3 m of the origin, random margin."""
        angles = np.sort(rng.uniform(0, 2 * np.pi, 6))
        radii = rng.uniform(0.1, 0.3, 6)
        poly = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
        return cls(polygon=poly, margin=float(rng.uniform(0.0, 0.05)))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the contact frames and compute the polygon (see the class docstring).

        With no ``q`` given and a robot never updated, the polygon is
        computed at the robot's first update (the scheme's first step).

        Raises:
            hqp.errors.FrameNotFound: A contact frame is not in the model.
        """
        if self.contact_frames is None:
            return
        for frame in self.contact_frames:
            robot.frame_id(frame)
        if self._vertices is None:
            q = self.q
            if q is None:
                if getattr(robot, "_q", None) is None:
                    self._pending = robot  # computed at its first update (:attr:`dim`)
                    return
                q = robot.q
            self.set_support_from_configuration(robot, q)

    def distances(self, robot: hqp.Robot) -> np.ndarray:
        """Signed distances (k,) [m] of the CoM's projection to each edge (> 0 inside)."""
        return self._normals @ robot.com()[:2] - self._offsets

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error, Jacobian and bounds ``0 ≤ J δq − δX ≤ +inf``."""
        if self._vertices is None:
            self._pending = None
            self.bind(robot)
        e = self.distances(robot) - self.margin
        J = self._normals @ robot.com_jacobian()[:2]
        k = len(e)
        return hqp.TaskTerm(e, J, lower=np.zeros(k), upper=np.full(k, np.inf))

    def _params(self) -> str:
        k = None if self._vertices is None else len(self._vertices)
        src = self.contact_frames if self.contact_frames is not None else "polygon"
        return f"support={src!r}, vertices={k}, margin={self.margin:g}"
