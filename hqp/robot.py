"""Robot: a pinocchio model, its data, joint limits and the joint-space metric.

A :class:`Robot` is the only place where hqp calls pinocchio's kinematics. A
scheme calls :meth:`Robot.update` once per step; tasks then read frame poses
and Jacobians from the cached data (:meth:`Robot.frame_placement`,
:meth:`Robot.frame_jacobian`), so the kinematics run once per step however
many tasks there are.
"""

from __future__ import annotations

import copy as _copy
import math
import os
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pinocchio as pin

from hqp.concurrency import exclusive_robot
from hqp.errors import (
    ConfigurationError,
    FrameNotFound,
    InvalidInputError,
    JointNotFound,
    ModelError,
    NoDegreesOfFreedomError,
    NonFiniteError,
    ShapeError,
)
from hqp.executors.constants import UNIT_NORM_TOLERANCE

MetricSpec = None | Literal["identity", "inertia"] | np.ndarray | Sequence[float]
CollisionShapes = Literal["convex", "mesh"]
"""How :meth:`Robot.from_urdf` loads collision meshes: their convex hulls, or as they are."""


class Robot:
    """A kinematic model with joint limits, frames and a joint-space metric.

    Build one with :meth:`from_urdf`, :meth:`from_urdf_string`,
    :meth:`from_model`, or :func:`hqp.human.manikin`.

    Attributes:
        model: The pinocchio model (do not modify it behind the robot's back).
        data: The pinocchio data the robot updates in :meth:`update`.
        urdf: The URDF text the robot was built from, when known (placo needs
            it to load the same model); for a robot built with
            ``locked_joints`` it still describes the full model.
        locked_joints: The joints removed from that URDF's model, by name, and
            the position [rad or m] each is frozen at (empty when none).
    """

    def __init__(self, model: pin.Model, urdf: str | None = None,
                 geometry: pin.GeometryModel | None = None):
        if not isinstance(model, pin.Model):
            raise ModelError(
                f"Robot expects a pinocchio.Model, got {type(model).__name__}; "
                "use Robot.from_urdf(path) to load a URDF file"
            )
        if geometry is not None and not isinstance(geometry, pin.GeometryModel):
            raise ModelError(f"Robot geometry must be a pinocchio.GeometryModel or None, got "
                             f"{type(geometry).__name__}; load one with "
                             "pin.buildGeomFromUrdf(model, path, pin.GeometryType.COLLISION)")
        if model.nv == 0:
            # pinocchio's Jacobians of a 0-dof model crash the process: refuse it here.
            raise NoDegreesOfFreedomError(
                f"the model {model.name!r} has no degree of freedom (nv = 0, {model.njoints - 1} "
                "joints): a URDF of fixed joints only, or every joint locked; expected at least "
                "one moving joint: lock fewer joints (locked_joints=...) or check the URDF's "
                "joint types")
        self.model = model
        self._data = model.createData()
        self._stale = False  # at _q, kinematics not computed yet (_defer_update)
        self.urdf = urdf
        self.locked_joints: dict[str, float] = {}
        self.collision_model: pin.GeometryModel | None = geometry
        self._collision_data: pin.GeometryData | None = None
        self._recipe: dict | None = None  # how from_urdf built it (pickling rebuilds from it)
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        # URDF continuous joints come in as +-max float; keep them unbounded.
        big = np.abs(lower) > 1e10
        lower[big] = -np.inf
        upper[np.abs(upper) > 1e10] = np.inf
        # Joints whose configuration is not one entry per dof (free-flyer,
        # spherical, planar, continuous): unbounded, and their unit
        # quaternion / unit complex never gets a position bound.
        quaternions, complexes = [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nq != joint.nv:
                lower[joint.idx_q:joint.idx_q + joint.nq] = -np.inf
                upper[joint.idx_q:joint.idx_q + joint.nq] = np.inf
                kind = joint.shortname()
                if kind in ("JointModelFreeFlyer", "JointModelSpherical"):
                    quaternions.append((joint.idx_q + joint.nq - 4, jid))
                elif kind == "JointModelPlanar" or (joint.nq == 2 and joint.nv == 1):
                    # planar (x, y, cos, sin); continuous (cos, sin)
                    complexes.append((joint.idx_q + joint.nq - 2, jid))
        self._quaternions = quaternions  # (q index of x, joint id)
        self._complexes = complexes  # (q index of cos θ, joint id)
        if np.any(lower > upper):
            bad = np.flatnonzero(lower > upper)
            raise ModelError(f"model has lower > upper position limit at q indices {bad.tolist()}")
        self._lower = _readonly(lower)
        self._upper = _readonly(upper)
        vel = np.array(model.velocityLimit, dtype=float)
        vel[~np.isfinite(vel) | (vel <= 0) | (vel > 1e10)] = np.inf
        self._velocity_limit = _readonly(vel)
        self._frame_ids = {model.frames[i].name: i for i in range(model.nframes)}
        self._joint_names_v = _velocity_joint_names(model)
        self._q: np.ndarray | None = None
        self._updates = 0  # counts update() calls: the lazy caches below key on it
        self._com_at = -1
        self._geometry_at = -1
        self._mass_q: np.ndarray | None = None
        self._mass: np.ndarray | None = None
        self._mass_data: tuple | None = None  # (model, Data) of mass_matrix's CRBA

    @property
    def floating_base(self) -> bool:
        """True when the model's first joint is a free-flyer (configuration on SE(3) × Rⁿ)."""
        return self.model.njoints > 1 and \
            self.model.joints[1].shortname() == "JointModelFreeFlyer"

    # ------------------------------------------- copies, pickling, processes
    def copy(self) -> Robot:
        """An independent robot on a copy of the model, for another thread.

        A robot's pinocchio ``Data`` is rewritten by every step, so two
        threads stepping on one robot would read each other's kinematics
        (:meth:`hqp.Scheme.step` refuses with
        :class:`hqp.errors.ConcurrentUseError`). Build each thread's tasks and
        scheme on its own copy.

        Returns:
            A robot with an equal (copied) model, the same URDF text, limits
            and metric cache, its own data and the same last :meth:`update`.
        """
        return _copy.deepcopy(self)

    def __getstate__(self) -> dict:
        """Pickle state: everything but pinocchio's ``Data`` and the thread guard.

        The model pickles through pinocchio (≥ 3); ``Data`` and
        ``GeometryData`` do not (their unpickling fails), so they are rebuilt
        in :meth:`__setstate__`, and the kinematics of the last
        :meth:`update` are recomputed. A collision model loaded by
        :meth:`from_urdf` is not pickled (tens of MB of meshes) but rebuilt
        from the URDF text, the floating-base flag, the locked joints and
        the package folders; its collision pairs are kept.
        """
        state = self.__dict__.copy()
        state.pop("_data", None)
        state.pop("_stale", None)
        state.pop("_hqp_use_guard", None)
        state.pop("_native_model", None)  # C++ (hqp.executors.native.NativeModel.of): rebuilt
        state["_mass_data"] = None  # mass_matrix's Data: rebuilt at its next call
        state["_collision_data"] = None
        if state.get("collision_model") is not None and state.get("_recipe") is not None:
            geom = state.pop("collision_model")
            state["_hqp_pairs"] = [(int(p.first), int(p.second)) for p in geom.collisionPairs]
        state["_hqp_readonly"] = sorted(k for k, v in state.items()
                                        if isinstance(v, np.ndarray) and not v.flags.writeable)
        return state

    def __setstate__(self, state: dict) -> None:
        """Rebuild the robot from :meth:`__getstate__`'s state (new ``Data``)."""
        state = dict(state)
        readonly = state.pop("_hqp_readonly", ())
        pairs = state.pop("_hqp_pairs", None)
        self.__dict__.update(state)
        for key in readonly:
            self.__dict__[key] = _readonly(np.array(self.__dict__[key]))
        self._data = self.model.createData()
        self._stale = False
        if pairs is not None:
            _, geom, _ = _build_from_recipe(**self._recipe)
            for first, second in pairs:
                geom.addCollisionPair(pin.CollisionPair(first, second))
            self.collision_model = geom
        self._com_at = self._geometry_at = -1
        if self.__dict__.get("_q") is not None:
            self._update_checked(self._q)

    # ------------------------------------------------------------------ build
    @classmethod
    def from_model(cls, model: pin.Model, geometry: pin.GeometryModel | None = None,
                   urdf: str | None = None) -> Robot:
        """Wrap an existing pinocchio model.

        Args:
            model: Any pinocchio model (a copy is not made), e.g. one built with
                ``pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())``.
            geometry: Its collision ``pin.GeometryModel`` (coal shapes), or None.
            urdf: The URDF text, if known.
        """
        return cls(model, urdf=urdf, geometry=geometry)

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, floating_base: bool = False,
                  locked_joints: Sequence[str] = (),
                  package_dirs: Sequence[str | os.PathLike] = (),
                  reference: np.ndarray | None = None, geometry: bool = True,
                  collision: CollisionShapes = "convex") -> Robot:
        """Load a URDF file, with its collision geometry.

        Args:
            path: Path to the ``.urdf`` file.
            floating_base: Put a free-flyer joint (``pin.JointModelFreeFlyer``)
                between the world and the root link: the configuration is then
                on SE(3) × Rⁿ (``q[:3]`` base position [m], ``q[3:7]`` base
                quaternion (x, y, z, w)), nq = nv + 1, and the base is unbounded.
            locked_joints: Joint names to lock (removed from the model, and
                the collision model reduced consistently) at ``reference``.
            package_dirs: Folders in which ``package://`` mesh paths are looked
                up (each must contain the package's folder). By default the
                URDF's folder and its ancestors.
            reference: Configuration (nq of the full model) at which locked
                joints are frozen; the neutral configuration when None.
            geometry: False to skip the collision geometry
                (:attr:`collision_model` is then None).
            collision: ``"convex"`` (default) replaces each collision mesh by
                its convex hull (:func:`hqp.collision.convex_hulls`;
                primitives stay): a hull contains its mesh, so its clearance
                is a lower bound of the mesh's, it keeps a signed distance in
                contact, and coal computes a hull pair tens of times faster
                than a mesh pair (the humanoid's self-collision step in about
                a millisecond instead of half a second). ``"mesh"`` keeps the
                exact meshes.

        Raises:
            ModelError: The file does not exist, pinocchio cannot parse it, or a
                collision mesh cannot be found (the message names it).
            NoDegreesOfFreedomError: The model (after locking) has no degree
                of freedom.
            JointNotFound: A locked joint is not in the model.
            InvalidInputError: ``collision`` is not ``"convex"`` or ``"mesh"``.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ModelError(f"URDF file {path!r} does not exist; give the path to a .urdf file")
        with open(path, encoding="utf-8") as f:
            text = f.read()
        dirs = [os.fspath(d) for d in package_dirs] or _ancestors(os.path.dirname(
            os.path.abspath(path)))
        return cls.from_urdf_string(text, floating_base=floating_base,
                                    locked_joints=locked_joints, package_dirs=dirs,
                                    reference=reference, source=path, geometry=geometry,
                                    collision=collision)

    @classmethod
    def from_urdf_string(cls, text: str, floating_base: bool = False,
                         locked_joints: Sequence[str] = (),
                         package_dirs: Sequence[str | os.PathLike] = (),
                         reference: np.ndarray | None = None, source: str = "<string>",
                         geometry: bool = True, collision: CollisionShapes = "convex") -> Robot:
        """Build a robot from URDF text (see :meth:`from_urdf` for arguments).

        ``package_dirs`` has no default here (the text has no folder); meshes
        given by absolute paths resolve without it.
        """
        recipe = {"text": text, "floating_base": bool(floating_base),
                  "locked_joints": tuple(locked_joints),
                  "package_dirs": tuple(os.fspath(d) for d in package_dirs),
                  "reference": None if reference is None else np.array(reference, float),
                  "source": source, "geometry": bool(geometry),
                  "collision": _collision_shapes(collision)}
        model, geom, locked = _build_from_recipe(**recipe)
        robot = cls(model, urdf=text, geometry=geom)  # the full URDF, with what was locked
        robot.locked_joints = locked
        robot._recipe = recipe
        return robot

    @classmethod
    def from_mjcf(cls, path: str | os.PathLike, geometry: bool = True) -> Robot:
        """Load a MuJoCo MJCF file through pinocchio's parser (``pin.buildModelFromMJCF``).

        A ``<freejoint>`` in the file becomes a free-flyer base.

        Args:
            path: Path to the ``.xml`` file.
            geometry: False to skip the collision geometry.

        Raises:
            ModelError: The file does not exist or pinocchio cannot parse it.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ModelError(f"MJCF file {path!r} does not exist; give the path to a MuJoCo "
                             ".xml file")
        try:
            model = pin.buildModelFromMJCF(path)
        except Exception as exc:
            raise ModelError(f"pinocchio could not parse MJCF {path}: {exc}") from exc
        geom = None
        if geometry:
            try:
                geom = pin.buildGeomFromMJCF(model, path, pin.GeometryType.COLLISION)
            except Exception as exc:
                raise ModelError(f"pinocchio could not load the collision geometry of MJCF "
                                 f"{path}: {exc}; pass geometry=False to skip it") from exc
            if geom.ngeoms == 0:
                geom = None
        return cls(model, geometry=geom)

    # ------------------------------------------------------------ dimensions
    @property
    def nq(self) -> int:
        """Size of a configuration vector q."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of a tangent vector dq (number of degrees of freedom)."""
        return self.model.nv

    @property
    def lower(self) -> np.ndarray:
        """Lower joint position limits, shape (nq,) [rad or m]; -inf if none."""
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        """Upper joint position limits, shape (nq,) [rad or m]; +inf if none."""
        return self._upper

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint speed limits, shape (nv,) [rad/s or m/s]; +inf if none."""
        return self._velocity_limit

    @property
    def frame_names(self) -> list[str]:
        """Every frame name of the model, in model order."""
        return list(self._frame_ids)

    @property
    def joint_names(self) -> list[str]:
        """One name per tangent (velocity) index, shape (nv,)."""
        return list(self._joint_names_v)

    # ---------------------------------------------------------- configuration
    def neutral(self) -> np.ndarray:
        """The neutral configuration, clipped into the joint limits, shape (nq,)."""
        q = np.array(pin.neutral(self.model))
        return np.clip(q, self._lower, self._upper)

    def random_configuration(self, rng: np.random.Generator | None = None,
                             margin: float = 0.0) -> np.ndarray:
        """A configuration drawn uniformly inside the (finite) joint limits.

        Unbounded one-dof joints are drawn in [-π, π]; a free-flyer base's
        position in [-1, 1]³ m and its orientation from a normalised random
        quaternion (so the result is always a valid, finite configuration).

        Args:
            rng: Random generator (a fresh default one when None).
            margin: Fraction of each range kept clear at both ends, in [0, 0.5).
        """
        rng = np.random.default_rng() if rng is None else rng
        lo, hi = self._lower.copy(), self._upper.copy()
        unbounded = ~np.isfinite(lo) | ~np.isfinite(hi)
        lo[unbounded], hi[unbounded] = -np.pi, np.pi
        span = hi - lo
        q = rng.uniform(lo + margin * span, hi - margin * span)
        if self.floating_base:  # base position in a 2 m cube around the origin
            q[:3] = rng.uniform(-1.0, 1.0, 3)
        if self.model.nq != self.model.nv:
            # Normalise quaternion / unit-complex parts by a round trip.
            q = pin.integrate(self.model, pin.normalize(self.model, q), np.zeros(self.nv))
        return q

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Validate a configuration and return it as a float array (nq,).

        Raises:
            ConfigurationError: Wrong length, not a vector, a free-flyer's
                (or spherical joint's) quaternion or a continuous (or planar)
                joint's (cos θ, sin θ) pair not of unit norm (within
                :data:`hqp.executors.constants.UNIT_NORM_TOLERANCE`); the
                message names the joint.
            NonFiniteError: NaN or inf entries.
        """
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ConfigurationError(f"{name} must be an array of {self.nq} floats, got "
                                     f"{type(q).__name__} {q!r:.40}") from None
        if arr.shape != (self.nq,):
            hint = "start from robot.neutral()"
            if arr.shape == (self.nv,) and self._complexes:
                joints = ", ".join(repr(self.model.names[j]) for _, j in self._complexes[:3])
                hint = (f"it has nv={self.nv} entries, as if each angle were one number: a "
                        f"continuous or planar joint ({joints}) takes (cos θ, sin θ); build q "
                        "from angles with robot.integrate(robot.neutral(), angles)")
            raise ConfigurationError(
                f"{name} has shape {arr.shape}, expected ({self.nq},) for this robot "
                f"(nq={self.nq}); {hint}"
            )
        # q·q is finite when every entry is (one BLAS call, the step loop's
        # common case); entries ≳ 1e154 overflow it, hence the exact test.
        if not math.isfinite(arr.dot(arr)) and not np.all(np.isfinite(arr)):
            bad = np.flatnonzero(~np.isfinite(arr)).tolist()
            raise NonFiniteError(f"{name} has non-finite entries at indices {bad}")
        for i, jid in self._quaternions:
            norm2 = arr[i] ** 2 + arr[i + 1] ** 2 + arr[i + 2] ** 2 + arr[i + 3] ** 2
            if abs(norm2 - 1.0) > UNIT_NORM_TOLERANCE:
                raise ConfigurationError(
                    f"{name}[{i}:{i + 4}] (the quaternion x, y, z, w of joint "
                    f"{self.model.names[jid]!r}) has norm {math.sqrt(norm2):.6g}, expected 1 "
                    f"(within {UNIT_NORM_TOLERANCE:g} on the squared norm); normalise it with "
                    "pinocchio.normalize(robot.model, q)")
        for i, jid in self._complexes:
            norm2 = arr[i] ** 2 + arr[i + 1] ** 2
            if abs(norm2 - 1.0) > UNIT_NORM_TOLERANCE:
                raise ConfigurationError(
                    f"{name}[{i}:{i + 2}] (the (cos θ, sin θ) pair of joint "
                    f"{self.model.names[jid]!r}) is {[float(arr[i]), float(arr[i + 1])]} of norm "
                    f"{math.sqrt(norm2):.6g}, expected 1 (within {UNIT_NORM_TOLERANCE:g} on the "
                    "squared norm): its forward kinematics would be wrong; normalise it with "
                    "pinocchio.normalize(robot.model, q), or give the angle θ as "
                    "(cos θ, sin θ)")
        return arr

    def check_tangent(self, dq: np.ndarray, name: str = "dq") -> np.ndarray:
        """Validate a tangent vector and return it as a float array (nv,)."""
        arr = np.asarray(dq, dtype=float)
        if arr.shape != (self.nv,):
            raise ConfigurationError(
                f"{name} has shape {arr.shape}, expected ({self.nv},) (nv={self.nv})"
            )
        if not math.isfinite(arr.dot(arr)) and not np.all(np.isfinite(arr)):
            raise NonFiniteError(f"{name} has non-finite entries at "
                                 f"{np.flatnonzero(~np.isfinite(arr)).tolist()}")
        return arr

    def integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Return ``q ⊕ dq`` (pinocchio.integrate), a new array (nq,)."""
        q = self.check_configuration(q)
        dq = self.check_tangent(dq)
        return pin.integrate(self.model, q, dq)  # a new array (owns its data)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Return ``q1 ⊖ q0`` (pinocchio.difference), shape (nv,)."""
        return np.array(pin.difference(self.model, self.check_configuration(q0),
                                       self.check_configuration(q1)))

    def limit_violation(self, q: np.ndarray) -> np.ndarray:
        """Amount by which each q entry lies outside its limits, shape (nq,), >= 0."""
        q = np.asarray(q, float)
        return np.maximum(np.maximum(self._lower - q, q - self._upper), 0.0)

    # ------------------------------------------------------------- kinematics
    @exclusive_robot
    def update(self, q: np.ndarray) -> None:
        """Run forward kinematics and joint Jacobians for ``q`` (once per step).

        After this call :meth:`frame_placement` and :meth:`frame_jacobian` read
        the cached results for ``q``.

        Raises:
            ConcurrentUseError: Another thread is stepping a scheme on this
                robot (give each thread its own robot, :meth:`copy`).
        """
        q = self.check_configuration(q)
        self._update_checked(q)

    def _update_checked(self, q: np.ndarray) -> None:
        """:meth:`update` for a ``q`` the caller has validated (the step loop)."""
        pin.computeJointJacobians(self.model, self._data, q)
        pin.updateFramePlacements(self.model, self._data)
        self._stale = False
        self._q = q.copy()
        self._updates += 1

    def _defer_update(self, q: np.ndarray) -> None:
        """:meth:`_update_checked` computed at the first read of :attr:`data`.

        The robot is at ``q`` (:attr:`q`, :attr:`update_count` move on now);
        the kinematics are computed by the first reader, so a step whose
        caller reads nothing of them pays nothing for them.
        """
        self._q = q.copy()
        self._stale = True
        self._updates += 1

    @property
    def data(self) -> pin.Data:
        """The robot's pinocchio ``Data`` at the last :meth:`update`.

        Joint placements, joint Jacobians and frame placements are those of
        :attr:`q`; the centre of mass and its Jacobian after
        :meth:`com_jacobian`. Computed on this read when the last update was
        left to its first reader (a fused hqp step does so).
        """
        if self._stale:
            pin.computeJointJacobians(self.model, self._data, self._q)
            pin.updateFramePlacements(self.model, self._data)
            self._stale = False
        return self._data

    @property
    def update_count(self) -> int:
        """How many times the kinematics were updated.

        Caches of per-update quantities (CoM, geometry placements, collision
        distances) key on it.
        """
        return self._updates

    @property
    def q(self) -> np.ndarray:
        """The configuration of the last :meth:`update` (a copy)."""
        if self._q is None:
            raise ConfigurationError("robot.update(q) has not been called yet")
        return self._q.copy()

    def frame_id(self, name: str) -> int:
        """Index of a frame by name.

        Raises:
            FrameNotFound: Unknown name; the message lists the closest names.
        """
        try:
            return self._frame_ids[name]
        except (KeyError, TypeError):
            raise FrameNotFound(str(name), self._frame_ids) from None

    def joint_index_v(self, name: str) -> int:
        """First tangent index of a joint, by joint name."""
        if name not in self.model.names:
            raise JointNotFound(name, list(self.model.names)[1:])
        return self.model.joints[self.model.getJointId(name)].idx_v

    def frame_placement(self, frame_id: int) -> pin.SE3:
        """Pose of a frame in the world, from the last :meth:`update`."""
        return self.data.oMf[frame_id]

    def frame_jacobian(self, frame_id: int,
                       reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED) -> np.ndarray:
        """Frame Jacobian (6, nv) from the last :meth:`update`.

        Rows 0-2 are the linear velocity of the frame origin, rows 3-5 the
        angular velocity, both in world-aligned axes by default.
        """
        return pin.getFrameJacobian(self.model, self.data, frame_id, reference)

    def frame_pose(self, q: np.ndarray, name: str) -> pin.SE3:
        """Pose of frame ``name`` at configuration ``q`` (runs forward kinematics).

        Convenience for users; inside the step loop use :meth:`update` and
        :meth:`frame_placement`. Leaves the step cache untouched.
        """
        fid = self.frame_id(name)
        q = self.check_configuration(q)
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return pin.SE3(data.oMf[fid])

    # ----------------------------------------------------- centre of mass
    def com(self, q: np.ndarray | None = None) -> np.ndarray:
        """Centre of mass in the world (3,) [m].

        Args:
            q: Configuration (nq,): runs the kinematics on scratch data (the
                step cache is untouched). None: the CoM at the last
                :meth:`update` (cached, see :meth:`com_jacobian`).
        """
        if q is None:
            self._com_terms()
            return self.data.com[0].copy()
        q = self.check_configuration(q)
        return np.array(pin.centerOfMass(self.model, self.model.createData(), q))

    def com_jacobian(self) -> np.ndarray:
        """Jacobian of the centre of mass at the last :meth:`update` (3, nv) [m/rad].

        Computed on the first call after an update (``pin.jacobianCenterOfMass``
        on the kinematics :meth:`update` already ran) and cached, so robots
        without a CoM task never pay for it. The returned array is the cache:
        do not modify it.
        """
        self._com_terms()
        return self.data.Jcom

    def _com_terms(self) -> None:
        if self._com_at != self._updates:
            if self._q is None:
                raise ConfigurationError("robot.update(q) has not been called yet")
            pin.jacobianCenterOfMass(self.model, self.data, False)
            self._com_at = self._updates

    # ------------------------------------------------------------- collision
    @property
    def collision_data(self) -> pin.GeometryData | None:
        """Collision data of :attr:`collision_model`, placed at the last :meth:`update`.

        ``pin.updateGeometryPlacements`` runs on the first access after an
        update (not in :meth:`update`: robots without a distance task never
        pay for it). Rebuilt when collision pairs were added to
        :attr:`collision_model` since it was made. None without a collision
        model.
        """
        geom = self.collision_model
        if geom is None:
            return None
        gd = self._collision_data
        if gd is None or len(gd.activeCollisionPairs) != len(geom.collisionPairs):
            gd = self._collision_data = pin.GeometryData(geom)
            self._geometry_at = -1
        if self._geometry_at != self._updates and self._q is not None:
            pin.updateGeometryPlacements(self.model, self.data, geom, gd)
            self._geometry_at = self._updates
        return gd

    # ----------------------------------------------------------------- metric
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (nv, nv) [kg m²], symmetric."""
        q = self.check_configuration(q)
        if self._mass_q is not None and np.array_equal(q, self._mass_q):
            return self._mass
        # A Data of its own, kept (building one is most of the call): CRBA writes every
        # entry of M's upper triangle it reads, except the += of mimic joints.
        model = self.model
        kept = self.__dict__.get("_mass_data")  # absent from an older pickle
        if kept is not None and kept[0] is model:
            data = kept[1]
        else:
            data = model.createData()
            if not len(model.mimicking_joints):
                self._mass_data = (model, data)
        m = np.array(pin.crba(model, data, q))
        m = np.triu(m) + np.triu(m, 1).T
        self._mass_q, self._mass = q.copy(), m
        return m

    def metric(self, q: np.ndarray | None, spec: MetricSpec) -> np.ndarray | None:
        """Joint-space metric W as a matrix, or None for the identity.

        Args:
            q: Configuration (needed for ``"inertia"``).
            spec: None or ``"identity"``; ``"inertia"`` for M(q); a vector of
                nv positive joint weights; or a symmetric positive-definite
                (nv, nv) matrix.

        Raises:
            InvalidInputError: The spec is not one of those.
        """
        return resolve_metric(spec, self.nv, lambda: self.mass_matrix(q))


def example_robot_urdf(relative: str) -> str | None:
    """Path of a URDF shipped by the ``example-robot-data`` distribution, or None.

    Args:
        relative: The end of the file's path inside the distribution, e.g.
            ``"ur_description/urdf/ur5_robot.urdf"``.

    Returns:
        The absolute path, or None when the distribution or the file is absent.
    """
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if str(f).endswith(relative):
            return str(dist.locate_file(f))
    return None


def resolve_metric(spec: MetricSpec, nv: int, inertia=None) -> np.ndarray | None:
    """Turn a metric spec into an (nv, nv) matrix, or None for the identity.

    Args:
        spec: See :meth:`Robot.metric`.
        nv: Number of degrees of freedom.
        inertia: Zero-argument callable returning M(q), for ``"inertia"``.
    """
    if spec is None or (isinstance(spec, str) and spec == "identity"):
        return None
    if isinstance(spec, str):
        if spec == "inertia":
            if inertia is None:
                raise InvalidInputError("W='inertia' needs a robot; pass W as a matrix instead")
            return inertia()
        raise InvalidInputError(
            f"unknown metric {spec!r}; expected 'identity', 'inertia', a vector of {nv} "
            "positive joint weights or an (nv, nv) positive-definite matrix"
        )
    w = np.asarray(spec, dtype=float)
    if not np.all(np.isfinite(w)):
        raise NonFiniteError("the metric W has non-finite entries")
    if w.shape == (nv,):
        if np.any(w <= 0):
            raise InvalidInputError(f"joint weights must be > 0, got min {w.min():.3g}")
        return np.diag(w)
    if w.shape == (nv, nv):
        if not np.allclose(w, w.T, atol=1e-12 * max(1.0, np.abs(w).max())):
            raise InvalidInputError("the metric W must be symmetric")
        return w
    raise ShapeError(f"metric W has shape {w.shape}, expected ({nv},) weights or ({nv}, {nv})")


def _ancestors(folder: str) -> list[str]:
    """``folder`` and every folder above it (where ``package://`` paths may resolve)."""
    out = [folder]
    while os.path.dirname(out[-1]) != out[-1]:
        out.append(os.path.dirname(out[-1]))
    return out


def _collision_shapes(collision: object) -> str:
    """``collision`` checked: ``"convex"`` or ``"mesh"``."""
    if not isinstance(collision, str) or collision not in ("convex", "mesh"):
        raise InvalidInputError(f"collision must be 'convex' (each collision mesh replaced by "
                                f"its convex hull, the default) or 'mesh' (the exact meshes), "
                                f"got {collision!r}")
    return collision


def _build_from_recipe(text: str, floating_base: bool, locked_joints: tuple,
                       package_dirs: tuple, reference: np.ndarray | None, source: str,
                       geometry: bool, collision: str = "convex"
                       ) -> tuple[pin.Model, pin.GeometryModel | None, dict[str, float]]:
    """The model, collision model and locked joint values :meth:`Robot.from_urdf_string` builds."""
    try:
        if floating_base:
            model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromXML(text)
    except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
        raise ModelError(f"pinocchio could not parse URDF {source}: {exc}") from exc
    geom = None
    if geometry and "<collision" in text:
        try:
            geom = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.COLLISION,
                                               package_dirs=list(package_dirs))
        except ValueError as exc:
            raise ModelError(
                f"could not load the collision geometry of URDF {source}: {exc} (looked in "
                f"package_dirs={list(package_dirs)}); pass package_dirs=[folder containing "
                "the package folder] or geometry=False to skip collision geometry") from exc
        if geom.ngeoms == 0:
            geom = None
        elif collision == "convex":
            from hqp.collision import convex_hulls

            convex_hulls(geom)
    locked: dict[str, float] = {}
    if locked_joints:
        names = list(model.names)
        ids = []
        for name in locked_joints:
            if name not in names:
                raise JointNotFound(name, names[1:])
            ids.append(model.getJointId(name))
        if reference is None:
            q_ref = pin.neutral(model)
        else:
            q_ref = np.asarray(reference, float)
            if q_ref.shape != (model.nq,):
                raise ConfigurationError(
                    f"reference has shape {q_ref.shape}, expected ({model.nq},) (the full "
                    "model's nq, before locking joints)")
        locked = {name: float(q_ref[model.joints[i].idx_q])
                  for name, i in zip(locked_joints, ids, strict=True)}
        if geom is None:
            model = pin.buildReducedModel(model, ids, q_ref)
        else:
            model, geom = pin.buildReducedModel(model, geom, ids, q_ref)
    return model, geom, locked


def _velocity_joint_names(model: pin.Model) -> list[str]:
    names = [""] * model.nv
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        for k in range(joint.nv):
            names[joint.idx_v + k] = model.names[jid] if joint.nv == 1 else \
                f"{model.names[jid]}[{k}]"
    return names


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a
