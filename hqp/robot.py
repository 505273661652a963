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
    NonFiniteError,
    ShapeError,
)

MetricSpec = None | Literal["identity", "inertia"] | np.ndarray | Sequence[float]


class Robot:
    """A kinematic model with joint limits, frames and a joint-space metric.

    Build one with :meth:`from_urdf`, :meth:`from_urdf_string`,
    :meth:`from_model`, or :func:`hqp.manikin`.

    Attributes:
        model: The pinocchio model (do not modify it behind the robot's back).
        data: The pinocchio data the robot updates in :meth:`update`.
        urdf: The URDF text the robot was built from, when known (placo needs
            it to load the same model).
        collision_model: The collision geometry (pinocchio's GeometryModel,
            shapes from coal), or None when the robot has none.
        collision_data: Its placements and distance results (rebuilt with
            the robot's data), or None.
    """

    def __init__(self, model: pin.Model, urdf: str | None = None,
                 geometry: pin.GeometryModel | None = None):
        if not isinstance(model, pin.Model):
            raise ModelError(
                f"Robot expects a pinocchio.Model, got {type(model).__name__}; "
                "use Robot.from_urdf(path) to load a URDF file"
            )
        self.model = model
        self.data = model.createData()
        self.urdf = urdf
        if geometry is not None and not isinstance(geometry, pin.GeometryModel):
            raise ModelError(f"Robot: geometry must be a pinocchio.GeometryModel or None, got "
                             f"{type(geometry).__name__}; load one with "
                             "pinocchio.buildGeomFromUrdf(model, path, pinocchio.COLLISION)")
        self.collision_model = geometry
        self.collision_data = None if geometry is None else geometry.createData()
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        # URDF continuous joints come in as +-max float; keep them unbounded.
        big = np.abs(lower) > 1e10
        lower[big] = -np.inf
        upper[np.abs(upper) > 1e10] = np.inf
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
        self._mass_q: np.ndarray | None = None
        self._mass: np.ndarray | None = None
        # The contract schemes rely on: one q-vector entry per velocity entry
        # for revolute/prismatic models (true for the manikin). Models with
        # free-flyers or unbounded joints still work through integrate().

    # ------------------------------------------- copies, pickling, processes
    def copy(self) -> Robot:
        """An independent robot on a copy of the model, for another thread.

        A robot's pinocchio ``Data`` is rewritten by every step, so two
        threads stepping on one robot would read each other's kinematics
        (:meth:`hqp.Scheme.step` refuses with
        :class:`hqp.ConcurrentUseError`). Build each thread's tasks and
        scheme on its own copy.

        Returns:
            A robot with an equal (copied) model, the same URDF text, limits
            and metric cache, its own data and the same last :meth:`update`.
        """
        return _copy.deepcopy(self)

    def __getstate__(self) -> dict:
        """Pickle state: everything but pinocchio's ``Data`` and the thread guard.

        The model pickles through pinocchio (≥ 3); ``Data`` does not (its
        unpickling fails with ``RuntimeError: input stream error``), so it is
        rebuilt from the model in :meth:`__setstate__`, and the kinematics of
        the last :meth:`update` are recomputed.
        """
        state = self.__dict__.copy()
        state.pop("data", None)
        state.pop("collision_data", None)
        state.pop("_hqp_use_guard", None)
        state["_hqp_readonly"] = sorted(k for k, v in state.items()
                                        if isinstance(v, np.ndarray) and not v.flags.writeable)
        return state

    def __setstate__(self, state: dict) -> None:
        """Rebuild the robot from :meth:`__getstate__`'s state (new ``Data``)."""
        state = dict(state)
        readonly = state.pop("_hqp_readonly", ())
        self.__dict__.update(state)
        for key in readonly:
            self.__dict__[key] = _readonly(np.array(self.__dict__[key]))
        self.data = self.model.createData()
        geometry = self.__dict__.get("collision_model")
        self.collision_data = None if geometry is None else geometry.createData()
        if self.__dict__.get("_q") is not None:
            self._update_checked(self._q)

    # ------------------------------------------------------------------ build
    @classmethod
    def from_model(cls, model: pin.Model, urdf: str | None = None,
                   geometry: pin.GeometryModel | None = None) -> Robot:
        """Wrap an existing pinocchio model.

        Args:
            model: Any pinocchio model (a copy is not made).
            urdf: The URDF text, if known.
            geometry: Its collision geometry (a pinocchio GeometryModel), or None.
        """
        return cls(model, urdf=urdf, geometry=geometry)

    @classmethod
    def from_urdf(cls, path: str | os.PathLike, locked_joints: Sequence[str] = (),
                  reference: np.ndarray | None = None,
                  package_dirs: Sequence[str | os.PathLike] | None = None) -> Robot:
        """Load a URDF file.

        Args:
            path: Path to the ``.urdf`` file.
            locked_joints: Joint names to lock (removed from the model) at the
                ``reference`` configuration.
            reference: Configuration (nq,) at which locked joints are frozen;
                the neutral configuration when None.
            package_dirs: Folders that ``package://`` mesh paths resolve
                against; when given, the URDF's collision geometry is loaded
                too (:attr:`collision_model`).

        Raises:
            ModelError: The file does not exist, pinocchio cannot parse it, or
                its collision meshes are not found under ``package_dirs``.
            JointNotFound: A locked joint is not in the model.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise ModelError(f"URDF file {path!r} does not exist; give the path to a .urdf file")
        with open(path, encoding="utf-8") as f:
            text = f.read()
        robot = cls.from_urdf_string(text, locked_joints=locked_joints, reference=reference,
                                     source=path)
        if package_dirs is not None:
            dirs = [os.fspath(d) for d in package_dirs]
            try:
                full = pin.buildModelFromUrdf(path)
                geometry = pin.buildGeomFromUrdf(full, path, pin.COLLISION, package_dirs=dirs)
            except Exception as exc:  # pinocchio raises plain ValueError / RuntimeError
                raise ModelError(f"could not load the collision geometry of {path} with "
                                 f"package_dirs={dirs}: {exc}; give the folder that holds "
                                 "the package the mesh paths name") from exc
            if locked_joints:
                # the same reduction as the kinematic model's, geometry re-attached
                ids = [full.getJointId(name) for name in locked_joints]
                q_ref = pin.neutral(full) if reference is None else np.asarray(reference, float)
                _, geometry = pin.buildReducedModel(full, geometry, ids, q_ref)
            robot.collision_model = geometry
            robot.collision_data = geometry.createData()
        return robot

    @classmethod
    def from_urdf_string(cls, text: str, locked_joints: Sequence[str] = (),
                         reference: np.ndarray | None = None, source: str = "<string>") -> Robot:
        """Build a robot from URDF text (see :meth:`from_urdf` for arguments)."""
        try:
            model = pin.buildModelFromXML(text)
        except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
            raise ModelError(f"pinocchio could not parse URDF {source}: {exc}") from exc
        if locked_joints:
            names = list(model.names)
            ids = []
            for name in locked_joints:
                if name not in names:
                    raise JointNotFound(name, names[1:])
                ids.append(model.getJointId(name))
            q_ref = pin.neutral(model) if reference is None else np.asarray(reference, float)
            model = pin.buildReducedModel(model, ids, q_ref)
            text = None  # the URDF no longer describes the reduced model
        return cls(model, urdf=text)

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
        if self.model.nq != self.model.nv:
            # Normalise quaternion / unit-complex parts by a round trip.
            q = pin.integrate(self.model, pin.normalize(self.model, q), np.zeros(self.nv))
        return q

    def check_configuration(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        """Validate a configuration and return it as a float array (nq,).

        Raises:
            ConfigurationError: Wrong length or not a vector.
            NonFiniteError: NaN or inf entries.
        """
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise ConfigurationError(f"{name} must be an array of {self.nq} floats, got "
                                     f"{type(q).__name__} {q!r:.40}") from None
        if arr.shape != (self.nq,):
            raise ConfigurationError(
                f"{name} has shape {arr.shape}, expected ({self.nq},) for this robot "
                f"(nq={self.nq}); start from robot.neutral()"
            )
        # q·q is finite when every entry is (one BLAS call, the step loop's
        # common case); entries ≳ 1e154 overflow it, hence the exact test.
        if not math.isfinite(arr @ arr) and not np.all(np.isfinite(arr)):
            bad = np.flatnonzero(~np.isfinite(arr)).tolist()
            raise NonFiniteError(f"{name} has non-finite entries at indices {bad}")
        return arr

    def check_tangent(self, dq: np.ndarray, name: str = "dq") -> np.ndarray:
        """Validate a tangent vector and return it as a float array (nv,)."""
        arr = np.asarray(dq, dtype=float)
        if arr.shape != (self.nv,):
            raise ConfigurationError(
                f"{name} has shape {arr.shape}, expected ({self.nv},) (nv={self.nv})"
            )
        if not math.isfinite(arr @ arr) and not np.all(np.isfinite(arr)):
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
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        self._q = q.copy()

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

    # ----------------------------------------------------------------- metric
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (nv, nv) [kg m²], symmetric."""
        q = self.check_configuration(q)
        if self._mass_q is not None and np.array_equal(q, self._mass_q):
            return self._mass
        data = self.model.createData()
        m = np.array(pin.crba(self.model, data, q))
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
