"""Relative-frame task: the pose of one frame expressed in another (e.g. hand in hand)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._frame import FramePlacement, as_pose

PARTS = {"pose": slice(0, 6), "translation": slice(0, 3), "orientation": slice(3, 6)}


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class RelativeFrame(hqp.Task):
    """Pose of ``frame`` expressed in ``reference`` toward a target relative pose.

    With ``T_rel = T_ref⁻¹ T_frame = (R_rel, p_rel)`` and the target
    ``(R*, p*)`` (a pose in the reference frame), the error is, in the
    **reference frame's axes** (the relative version of
    :class:`~tasks.frame.Frame`'s ``"world"`` convention):

    * translation rows ``p_rel − p*`` [m], Jacobian
      ``R_refᵀ (J_v,frame − J_v,ref + [p_frame − p_ref]× J_ω,ref)``;
    * orientation rows ``R* log3(R*ᵀ R_rel)`` [rad], Jacobian
      ``R* Jlog3(R*ᵀ R_rel) R_frameᵀ (J_ω,frame − J_ω,ref)``,

    with ``J_v``, ``J_ω`` the world-aligned frame Jacobians. Both are exact
    and move both frames (moving the reference moves the task). A free-flyer
    base drops out of the error: the relative pose does not depend on it.

    Args:
        frame: The moving frame's name (e.g. ``"gripper_right_base_link"``).
        reference: The frame the pose is expressed in (e.g. the other hand).
        target: Target pose of ``frame`` in ``reference``: a ``pin.SE3`` or a
            homogeneous (4, 4) array; set later with :meth:`set_target` if None.
        part: ``"pose"`` (6 rows), ``"translation"`` (3) or ``"orientation"`` (3).
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "relative_frame"

    def __init__(self, frame: str, reference: str, target=None, *, part: str = "pose",
                 gain: float = 1.0, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        for what, value in (("frame", frame), ("reference", reference)):
            if not isinstance(value, str):
                raise hqp.errors.TaskDefinitionError(f"RelativeFrame: {what} must be a frame name "
                                              f"(str), got {value!r}")
        if part not in PARTS:
            raise hqp.errors.TaskDefinitionError(
                f"RelativeFrame: part must be one of {list(PARTS)}, "
                                          f"got {part!r}")
        self.frame = frame
        self.reference = reference
        self.part = part
        self._rows = PARTS[part]
        self.frame_id: int | None = None
        self.reference_id: int | None = None
        self._placements = (FramePlacement(), FramePlacement())
        self._target: pin.SE3 | None = None
        if target is not None:
            self.set_target(target)

    @property
    def dim(self) -> int:
        """6 rows for ``part="pose"`` (translation [m], rotation [rad]), else 3."""
        return 6 if self.part == "pose" else 3

    @property
    def target(self) -> pin.SE3 | None:
        """The target relative pose (a copy), or None."""
        return None if self._target is None else pin.SE3(self._target)

    def set_target(self, pose) -> None:
        """Set the target pose of ``frame`` in ``reference`` (SE3 or (4, 4), copied)."""
        self._target = as_pose(pose, "target", "RelativeFrame")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the relative pose at ``q``."""
        self.set_target(robot.frame_pose(q, self.reference).actInv(
            robot.frame_pose(q, self.frame)))

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> RelativeFrame:
        """The last frame relative to a frame halfway down the list, random target."""
        names = robot.frame_names
        frame, reference = names[-1], names[len(names) // 2]
        if "right_hand" in names and "left_hand" in names:
            frame, reference = "right_hand", "left_hand"
        target = pin.SE3(pin.exp3(rng.uniform(-1.5, 1.5, 3)), rng.uniform(-0.5, 0.5, 3))
        return cls(frame, reference, target=target)

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve both frame names (raises hqp.errors.FrameNotFound)."""
        self.frame_id = robot.frame_id(self.frame)
        self.reference_id = robot.frame_id(self.reference)
        self._placements = (FramePlacement(), FramePlacement())

    compute = hqp.Task.compute_from_into  # error and Jacobian at the last update

    def compute_into(self, robot: hqp.Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[None, None]:
        """:meth:`compute` written into the step loop's arrays (see hqp.Task)."""
        if self._target is None:
            raise hqp.errors.TargetNotSet(f"{self!r} has no target; call set_target(pose)")
        if self.frame_id is None:
            self.bind(robot)
        model, data = robot.model, robot.data
        Tf = self._placements[0].homogeneous(data, self.frame_id)
        Tr = self._placements[1].homogeneous(data, self.reference_id)
        Jf = pin.getFrameJacobian(model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        Jr = pin.getFrameJacobian(model, data, self.reference_id, pin.LOCAL_WORLD_ALIGNED)
        Rr, Rf = Tr[:3, :3], Tf[:3, :3]
        d = Tf[:3, 3] - Tr[:3, 3]
        e = np.empty(6)
        J = np.empty((6, robot.nv))
        if self.part != "orientation":
            e[:3] = Rr.T @ d - self._target.translation
            J[:3] = Rr.T @ (Jf[:3] - Jr[:3] + _skew(d) @ Jr[3:])
        if self.part != "translation":
            Rd = self._target.rotation
            rel = Rd.T @ (Rr.T @ Rf)
            e[3:] = Rd @ pin.log3(rel)
            J[3:] = (Rd @ pin.Jlog3(rel) @ Rf.T) @ (Jf[3:] - Jr[3:])
        error[:] = e[self._rows]
        jacobian[:] = J[self._rows]
        return None, None

    def _params(self) -> str:
        return f"frame={self.frame!r}, reference={self.reference!r}, part={self.part!r}"
