"""Self-collision task (an inequality): every watched pair at least ``min_distance`` apart."""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Iterable

import numpy as np

import hqp
from hqp import collision


class SelfCollision(hqp.Task):
    """Keep the robot's collision geometries apart from each other.

    Watches the pairs of :func:`hqp.collision.self_collision_pairs` (every
    pair on different, non-adjacent joints, minus those an SRDF disables and
    those in ``exclude``), or the ``pairs`` given. At each step it has one
    row per watched pair closer than ``activation`` [m], in the order of
    :attr:`pairs`: error ``e = d − min_distance`` [m], Jacobian
    ``∂d/∂q = nᵀ (J(w₂) − J(w₁))`` from the witness points, and the bound
    ``J δq − δX ≥ 0`` with ``δX = −gain·e`` (a velocity damper, as
    :class:`hqp_tasks.distance.Distance`).

    Its row count (:attr:`dim`) therefore changes from step to step, and is
    0 while every pair is farther than ``activation``: the step pipeline
    rebuilds its layout when a task's row count changes, and a level whose
    tasks have no rows that step is an empty level (its report has
    ``dim == 0``; it constrains nothing). ``activation = math.inf`` keeps a
    row for every watched pair (a constant :attr:`dim`).

    ``dim`` is read at the robot's current update: asking for it finds the
    pairs closer than ``activation`` once per :meth:`hqp.Robot.update` (the
    rows' :meth:`compute` reuses them). A broad phase keeps that cheap: a
    pair whose bounding spheres (one per geometry, fixed to its joint) are
    ``activation`` or more apart cannot be closer, nor can a pair whose last
    computed distance, less how far its two shapes have moved since, is
    that large; coal is not asked for their distances, the others are
    computed exactly (:meth:`hqp.collision.PairSet.near`). On the standing
    Talos (883 SRDF pairs, convex hulls) reaching out, that leaves about 25
    pairs for coal per evaluation, 19 of them within activation.

    The evaluation is one C++ call where it can be
    (:func:`hqp.collision.native_self_collision`: the
    kinematics, that broad phase, coal's distances, the witness points and
    the rows, with the GIL released). It cannot when the runtime coal is not
    the one hqp was built against, or a watched geometry is a mesh
    (``collision="mesh"``): the task then runs the same evaluation in Python
    (pinocchio's ``computeDistances``, :func:`hqp.collision.witness_jacobians`),
    says why in :attr:`native_reason` and warns once
    (:class:`hqp.errors.SlowPathWarning`).
    The rows are kept for the placement they were computed at: an update at
    a bitwise-equal configuration (the holding's last check and the next
    step's start) reuses them. The task keeps the robot it was bound to.

    Geometry: :meth:`hqp.Robot.from_urdf` replaces each collision mesh by
    its convex hull by default (``collision="convex"``; a hull contains its
    mesh, so a hull clearance is a lower bound of the mesh clearance, and
    hulls in contact keep a signed distance); ``collision="mesh"`` keeps the
    exact meshes (coal's BVH distance, tens of times slower per pair, and 0
    for meshes in contact).

    Choosing ``activation``: a pair without a row is not constrained in that
    step, so ``activation − min_distance`` must exceed the most a pair can
    close in one step. With the default trust region (0.5 rad per joint) a
    Panda pair went from 0.24 m to 3 mm in one step; with
    ``scheme.set_step_limits(max_joint_step=0.01)`` and the default 5 cm
    activation no pair came closer than ``min_distance − 4e-5`` m in the
    tests. The rows are linearised: while a pair slides along its limit the
    distance loses the second-order term of each step (0.5 mm per step at
    0.05 rad, under 1e-4 m at 0.01 rad on the Panda), so small steps also
    keep the clearance exact. Pairs of flat-capped cylinders have a
    non-smooth distance (and GJK's witness points on them are noisy at
    1e-5 in the Jacobian); spheres and capsules give smooth, exact rows.

    Args:
        min_distance: Required clearance of every pair [m].
        activation: Pairs closer than this get a row [m] (> ``min_distance``;
            ``math.inf``: every pair).
        srdf: SRDF whose ``disable_collisions`` pairs are not watched.
        pairs: Explicit geometry-name pairs to watch instead of the automatic
            selection (``srdf``, ``exclude_adjacent`` and ``exclude`` then
            do not apply).
        exclude_adjacent: Drop pairs on parent/child joints.
        exclude: More geometry-name pairs not to watch.
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "self_collision"
    needs_collision_geometry = True
    """The task reads :attr:`hqp.Robot.collision_model`."""
    default_max_step = math.inf
    """No clamp on δX: the rows are bounds, and the damper keeps them small."""

    def __init__(self, min_distance: float = 0.01, activation: float = 0.05, *,
                 srdf: str | os.PathLike | None = None,
                 pairs: Iterable[tuple[str, str]] | None = None, exclude_adjacent: bool = True,
                 exclude: Iterable[tuple[str, str]] = (), gain: float = 0.5, weight: float = 1.0,
                 label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        min_distance, activation = float(min_distance), float(activation)
        if not math.isfinite(min_distance):
            raise hqp.errors.TaskDefinitionError(f"SelfCollision: min_distance must be finite [m], "
                                          f"got {min_distance!r}")
        if not activation > min_distance:
            raise hqp.errors.TaskDefinitionError(
                f"SelfCollision: activation ({activation!r} m) must exceed min_distance "
                f"({min_distance!r} m): a pair gets its row before it reaches the limit "
                "(e.g. activation = min_distance + 0.05)")
        self.min_distance, self.activation = min_distance, activation
        self.srdf = None if srdf is None else os.fspath(srdf)
        self._given_pairs = None if pairs is None else [tuple(p) for p in pairs]
        self.exclude_adjacent = bool(exclude_adjacent)
        self.exclude = [tuple(p) for p in exclude]
        self._robot: hqp.Robot | None = None
        self._pairs: list[tuple[int, int]] = []
        self._joints: np.ndarray = np.zeros((0, 2), dtype=int)
        self._set: collision.PairSet | None = None
        self._stamp: tuple | None = None
        self._active_distances = np.zeros(0)
        self._active: list[int] = []
        self._rows: tuple | None = None  # (stamp, min_distance, e, J) of the last rows computed
        self._native = None  # the C++ evaluator (NativeSelfCollision), None: the Python path
        self.native_reason: str | None = None
        """Why the rows are evaluated in Python (None: in C++, or not bound yet)."""
        self._native_at: tuple | None = None  # (update_count, q, activation) of _native_rows
        self._native_rows: tuple | None = None  # the last evaluation: (d, J) of the active pairs
        self._coal_pairs = 0  # pairs the last C++ evaluation gave to coal (the broad phase's)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_stamp"] = None
        state["_rows"] = None
        # the C++ evaluator is rebuilt by the next bind (an unpickled task rebinds at first use)
        state["_set"] = None
        state["_native"] = state["_native_at"] = state["_native_rows"] = None
        return state

    # ------------------------------------------------------------------ setup
    @property
    def is_inequality(self) -> bool:
        """Always True."""
        return True

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> SelfCollision | None:
        """Every sphere pair (every pair if none) always active, on a robot with geometry.

        ``activation = inf`` keeps the row count fixed, which the contract
        checks need. Sphere pairs when the robot has them: coal computes
        their distance in closed form, so the finite-difference check of the
        Jacobian sees no GJK noise. None without collision geometry.
        """
        if not collision.has_collision_geometry(robot):
            return None
        pairs = collision.self_collision_pairs(robot)
        if not pairs:
            return None
        objects = robot.collision_model.geometryObjects
        spheres = [p for p in pairs if all(type(objects[i].geometry).__name__ == "Sphere"
                                           for i in p)]
        chosen = spheres or pairs
        k = min(len(chosen), 12)
        picked = sorted(rng.choice(len(chosen), size=k, replace=False).tolist())
        names = collision.pair_names(robot, [chosen[i] for i in picked])
        return cls(min_distance=float(rng.uniform(0.0, 0.02)), activation=math.inf, pairs=names)

    def bind(self, robot: hqp.Robot) -> None:
        """Select the watched pairs on ``robot`` (raises ModelError without geometry)."""
        collision.require_geometry(robot, "SelfCollision")
        if self._given_pairs is not None:
            pairs = set()
            for pair in self._given_pairs:
                if len(pair) != 2:
                    raise hqp.errors.TaskDefinitionError(f"SelfCollision: pairs holds {pair!r}; "
                                                  "expected pairs of geometry names")
                i, j = (collision.geometry_id(robot, n, "SelfCollision") for n in pair)
                if i == j:
                    raise hqp.errors.TaskDefinitionError(f"SelfCollision: pair {pair!r} names one "
                                                  "geometry twice")
                pairs.add((min(i, j), max(i, j)))
            self._pairs = sorted(pairs)
        else:
            self._pairs = collision.self_collision_pairs(
                robot, self.srdf, exclude_adjacent=self.exclude_adjacent, exclude=self.exclude)
        objects = robot.collision_model.geometryObjects
        self._joints = np.array([(objects[i].parentJoint, objects[j].parentJoint)
                                 for i, j in self._pairs], dtype=int).reshape(-1, 2)
        self._robot = robot
        self._set = collision.PairSet(self._pairs)
        self._set.bind(robot)
        self._stamp = None
        self._active = list(range(len(self._pairs))) if self.activation == math.inf else []
        self._bind_native(robot)

    def _bind_native(self, robot: hqp.Robot) -> None:
        """Build the C++ evaluator of the pairs, or say why the Python path runs."""
        previous = self.native_reason
        self._native = self._native_at = self._native_rows = None
        self.native_reason = None
        if not self._pairs:
            return
        try:
            self._native = collision.native_self_collision(robot, self._pairs)
        except hqp.errors.UnsupportedTaskError as exc:
            self.native_reason = str(exc)
            if self.native_reason != previous:  # once per reason, not at every rebind
                warnings.warn(f"self_collision evaluates its rows in Python: {exc}",
                              hqp.errors.SlowPathWarning, stacklevel=3)

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """The watched pairs, by geometry name (empty before :meth:`bind`)."""
        if self._robot is None:
            return []
        return collision.pair_names(self._robot, self._pairs)

    @property
    def active_pairs(self) -> list[tuple[str, str]]:
        """The pairs that have a row at the robot's current update, in row order."""
        if self._robot is None:
            return []
        self._refresh(self._robot)
        return collision.pair_names(self._robot, [self._pairs[k] for k in self._active])

    def distances(self, robot: hqp.Robot | None = None) -> np.ndarray:
        """Every watched pair's signed distance [m] at the robot's current update, (pairs,)."""
        robot = robot or self._robot
        if robot is None:
            raise hqp.errors.TaskDefinitionError("SelfCollision: bind(robot) first")
        if self._robot is not robot or self._set is None:
            self.bind(robot)
        return self._set.distances(robot)

    # ----------------------------------------------------------------- rows
    @property
    def dim(self) -> int:
        """Rows at the robot's current update: the watched pairs closer than ``activation``."""
        if self.activation == math.inf:
            return len(self._pairs)
        robot = self._robot
        if robot is None or robot._q is None:
            return 0
        self._refresh(robot)
        return len(self._active)

    def _refresh(self, robot: hqp.Robot) -> None:
        """Every watched pair's distance at the robot's current update (once per update)."""
        if self._robot is not robot or self._set is None:
            self.bind(robot)
        if self._native is not None:
            self._refresh_native(robot)
            return
        old = self._stamp
        if old is not None and old[3] == robot.update_count and old[2] is robot.data:
            return  # asked again at this update (the step reads dim, then the rows)
        # the same placement (an update at the same q) gives the same rows: the holding's
        # last check and the next step's start, a user's update at an unchanged q
        stamp = (*self._set.placement(robot), robot.data, robot.update_count)
        if (old is not None and old[0] is stamp[0] and old[1] == stamp[1]
                and old[2] is stamp[2]):
            self._stamp = (*old[:3], stamp[3])
            return
        active, self._active_distances = self._set.near(robot, self.activation)
        self._active = active.tolist()
        self._stamp = stamp

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Errors ``d − min_distance``, ``∂d/∂q`` rows and bounds ``0 ≤ J δq − δX ≤ +inf``."""
        e, J = self._rows_now(robot)
        m = e.shape[0]
        return hqp.TaskTerm(e.copy(), J.copy(), lower=np.zeros(m), upper=np.full(m, np.inf))

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`compute` written into the caller's arrays (no copy of its own)."""
        e, J = self._rows_now(robot)
        if e.shape != error.shape or J.shape != jacobian.shape:
            self.evaluate(robot)  # raises ShapeError with the details
        error[:] = e
        jacobian[:] = J
        m = e.shape[0]
        return np.zeros(m), np.full(m, np.inf)

    def _rows_now(self, robot: hqp.Robot) -> tuple[np.ndarray, np.ndarray]:
        """The active rows' errors (m,) and Jacobian (m, nv) at the current update.

        Computed once per update: the step's holding evaluates the tasks at
        the held configuration, and the next step, from there, evaluates them
        again (witness points and their Jacobians are most of the cost).
        """
        self._refresh(robot)
        if self._native is not None:
            d, J = self._native_rows
            return d - self.min_distance, J
        rows = self._rows
        stamp = self._stamp
        if (rows is not None and rows[0][0] is stamp[0] and rows[0][1] == stamp[1]
                and rows[0][2] is stamp[2] and rows[1] == self.min_distance):
            return rows[2], rows[3]
        m = len(self._active)
        J = np.empty((m, robot.nv))
        d, p1, p2, n = self._set.witnesses(robot, self._active)
        e = d - self.min_distance
        collision.witness_jacobians(robot, self._joints[self._active], p1, p2, n, J)
        self._rows = (self._stamp, self.min_distance, e, J)
        return e, J

    def _refresh_native(self, robot: hqp.Robot) -> None:
        """The active pairs and their rows by one C++ call, once per configuration.

        An update at a bitwise-equal configuration (the holding's last check
        and the next step's start) keeps them.
        """
        at = self._native_at
        if at is not None and at[2] == self.activation:
            if at[0] == robot.update_count:
                return
            if np.array_equal(at[1], robot._q):
                self._native_at = (robot.update_count, at[1], at[2])
                return
        if robot._q is None:
            raise hqp.errors.ConfigurationError("self_collision: robot.update(q) has not been "
                                                "called yet; update the robot at q first")
        q = robot._q.copy()
        active, d, _, _, _, J, self._coal_pairs = self._native.evaluate(q, self.activation)
        self._active = active.tolist()
        self._active_distances = d
        self._native_rows = (d, J)
        self._native_at = (robot.update_count, q, self.activation)

    def _params(self) -> str:
        return (f"min_distance={self.min_distance:g}, activation={self.activation:g}, "
                f"pairs={len(self._pairs)}")

