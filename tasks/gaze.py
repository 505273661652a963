"""Gaze task: the head's sight axis on a target point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._frame import FramePlacement, frame_name, pick_frame
from ._kernels import gaze_terms_into

_MODES = ("look_at", "axis")


class Gaze(hqp.Task):
    """Point a frame's sight axis at a target point.

    Let ``n`` be the unit vector from the frame origin to the target, in frame
    coordinates, ``a`` the sight axis, ``u`` the up axis (orthogonalised
    against ``a``) and ``l = u × a`` the lateral axis (all local).

    * ``mode="axis"`` (2 rows): ``e = (lᵀn, uᵀn)`` — zero when the target is on
      the sight axis (or behind it: keep targets in front). Rank 2.
    * ``mode="look_at"`` (3 rows, default): the two rows above plus
      ``e₃ = z_worldᵀ R l − roll*``, the head's roll: the height of the
      lateral axis, 0 when upright (``roll*`` defaults to 0, "look at, head
      upright"). Full rank 3, as the paper's 9-dimensional global task needs.

    Errors are direction cosines (≈ rad for small errors); Jacobians are
    exact.

    Args:
        frame: Frame name (e.g. ``"head"``).
        target: Target point in the world (3,) [m].
        sight_axis: Sight axis in frame coordinates (3,), default +x.
        up_axis: Up axis in frame coordinates (3,), default +z.
        mode: ``"look_at"`` or ``"axis"``.
        roll: ``roll*``, the target height of the unit lateral axis (sine of
            the head roll angle), in [-1, 1]; 0 keeps the head upright.
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "gaze"
    records = frozenset({"gaze_point"})
    placo_mapping = "gaze"
    repr_fields = ("frame", "mode", "sight_axis")

    def __init__(self, frame: str, target=None, *, sight_axis=(1.0, 0.0, 0.0),
                 up_axis=(0.0, 0.0, 1.0), mode: str = "look_at", roll: float = 0.0,
                 gain: float = 1.0,
                 weight: float = 1.0, label: str | None = None, max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        owner = "Gaze"
        if mode not in _MODES:
            raise hqp.errors.TaskDefinitionError(
                f"Gaze: unknown mode {mode!r}; expected one of {_MODES}")
        frame = frame_name(frame, owner)
        a = hqp.as_vector(sight_axis, 3, "sight_axis", owner)
        u = hqp.as_vector(up_axis, 3, "up_axis", owner)
        if np.linalg.norm(a) < 1e-9:
            raise hqp.errors.TaskDefinitionError("Gaze: sight_axis must be non-zero")
        a = a / np.linalg.norm(a)
        u = u - a * (a @ u)
        if np.linalg.norm(u) < 1e-6:
            raise hqp.errors.TaskDefinitionError("Gaze: up_axis must not be parallel to sight_axis")
        u = u / np.linalg.norm(u)
        self.frame = frame
        self.mode = mode
        self.roll = roll
        self.sight_axis, self.up_axis = a, u
        self.lateral_axis = np.cross(u, a)
        self._basis = np.vstack([self.lateral_axis, self.up_axis])  # (2, 3)
        self.frame_id: int | None = None
        self._placement = FramePlacement()
        if target is not None:
            self.set_target(target)

    @property
    def mode(self) -> str:
        """``"look_at"`` (3 rows) or ``"axis"`` (2 rows)."""
        return self._mode

    @mode.setter
    def mode(self, value: str) -> None:
        if value not in _MODES:
            raise hqp.errors.TaskDefinitionError(
                f"Gaze: unknown mode {value!r}; expected one of {_MODES}")
        if value != self.__dict__.get("_mode", value):
            # Another row count: a native step that read this task's settings block
            # hands its steps to the pipeline, which lays the rows out again.
            self._give_up_shared()
        self._mode = value

    @property
    def roll(self) -> float:
        """``roll*``, the target height of the unit lateral axis, in [-1, 1]."""
        return self._roll

    @roll.setter
    def roll(self, value: float) -> None:
        if not (isinstance(value, int | float | np.floating | np.integer)
                and np.isfinite(value) and -1.0 <= value <= 1.0):
            raise hqp.errors.TaskDefinitionError(f"Gaze: roll must be in [-1, 1], got {value!r}")
        self._roll = value = float(value)
        if self._shared is not None:
            self._shared[4] = value

    def _settings_extra(self) -> float:
        """The roll, for the block a native step reads (:meth:`hqp.Task._shared_settings`)."""
        return self._roll

    @property
    def dim(self) -> int:
        """3 rows in ``look_at`` mode, 2 in ``axis`` mode."""
        return 3 if self.mode == "look_at" else 2

    def check_target(self, point) -> np.ndarray:
        """A target point (3,) [m] in the world."""
        return hqp.as_vector(point, 3, "target", "Gaze")

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Gaze:
        """The head (or last) frame looking at a random point, random mode."""
        frame = pick_frame(robot, "head")
        mode = str(rng.choice(_MODES))
        return cls(frame, target=rng.uniform(-1.0, 1.0, 3) + [2.0, 0.0, 0.0], mode=mode,
                   roll=float(rng.uniform(-0.3, 0.3)))

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Put the target 1 m along the sight axis at ``q`` and keep its roll."""
        pose = robot.frame_pose(q, self.frame)
        self.set_target(pose.translation + pose.rotation @ self.sight_axis)
        # |R l| = 1: clipped to the roll's range, which rounding can leave by an ulp
        self.roll = min(1.0, max(-1.0, float((pose.rotation @ self.lateral_axis)[2])))

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame."""
        self.frame_id = robot.frame_id(self.frame)
        self._placement = FramePlacement()

    def gaze_point(self, robot: hqp.Robot) -> np.ndarray:
        """Point of the sight line nearest to the target (3,) [m]."""
        if self.frame_id is None:
            self.bind(robot)
        pose = robot.frame_placement(self.frame_id)
        axis = pose.rotation @ self.sight_axis
        target = pose.translation + axis if self._target is None else self._target
        depth = max(float(axis @ (target - pose.translation)), 0.0)
        return pose.translation + depth * axis

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error and Jacobian at the robot's last update.

        With ``v = Rᵀ (target − o)`` (the target in frame coordinates) and
        ``n = v / |v|``: the sight rows are ``basis n`` and, from
        ``v̇ = [v]× ω_local − v_local``, their Jacobian is
        ``basis (I − n nᵀ) v̇ / |v|``; the roll row ``(R l)_z − roll*`` has
        the Jacobian ``(Rᵀ (l_y, −l_x, 0))ᵀ ω_local`` with ``l = R lateral``.
        """
        e, J = np.empty(self.dim), np.empty((self.dim, robot.nv))
        self.compute_into(robot, e, J)
        return hqp.TaskTerm(e, J)

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[None, None]:
        """:meth:`compute` written in place (``tasks/_kernels.py``)."""
        target = self.required_target()
        if self.frame_id is None:
            self.bind(robot)
        data = robot.data
        J_local = pin.getFrameJacobian(robot.model, data, self.frame_id, pin.LOCAL)
        dist = gaze_terms_into(self._placement.homogeneous(data, self.frame_id), target, J_local,
                               self._basis, self.lateral_axis, self.roll,
                               self.mode == "look_at", error, jacobian)
        if dist < 1e-9:
            raise hqp.errors.TaskDefinitionError(
                "Gaze: the target coincides with the eye point; move the target away")
        return None, None
