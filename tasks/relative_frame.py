"""Relative-frame task: the pose of one frame expressed in another (e.g. hand in hand)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._frame import as_pose, frame_name

PARTS = {"pose": slice(0, 6), "translation": slice(0, 3), "orientation": slice(3, 6)}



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
    repr_fields = ("frame", "reference", "part")

    def __init__(self, frame: str, reference: str, target=None, *, part: str = "pose",
                 gain: float = 1.0, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        frame_name(frame, "RelativeFrame")
        if not isinstance(reference, str):
            raise hqp.errors.TaskDefinitionError(f"RelativeFrame: reference must be a frame "
                                                 f"name (str), got {reference!r}")
        if part not in PARTS:
            raise hqp.errors.TaskDefinitionError(
                f"RelativeFrame: part must be one of {list(PARTS)}, "
                                          f"got {part!r}")
        self._frame, self._reference, self._part = frame, reference, part
        self._rows = PARTS[part]
        self.frame_id: int | None = None
        self.reference_id: int | None = None
        if target is not None:
            self.set_target(target)

    @property
    def frame(self) -> str:
        """The moving frame's name (fixed: make a new task for another)."""
        return self._frame

    @property
    def reference(self) -> str:
        """The reference frame's name (fixed: make a new task for another)."""
        return self._reference

    @property
    def part(self) -> str:
        """``"pose"``, ``"translation"`` or ``"orientation"`` (fixed: it sets the row count)."""
        return self._part

    @property
    def dim(self) -> int:
        """6 rows for ``part="pose"`` (translation [m], rotation [rad]), else 3."""
        return 6 if self.part == "pose" else 3

    def check_target(self, pose) -> pin.SE3:
        """A target pose of ``frame`` in ``reference`` (SE3 or (4, 4))."""
        return as_pose(pose, "target", "RelativeFrame")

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

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error and Jacobian at the robot's last update (the selected ``part``'s rows)."""
        target = self.required_target()
        if self.frame_id is None:
            self.bind(robot)
        Tf = robot.frame_placement(self.frame_id)
        Tr = robot.frame_placement(self.reference_id)
        Jf = robot.frame_jacobian(self.frame_id)
        Jr = robot.frame_jacobian(self.reference_id)
        Rr, Rf = Tr.rotation, Tf.rotation
        d = Tf.translation - Tr.translation
        e = np.zeros(6)
        J = np.zeros((6, robot.nv))
        if self.part != "orientation":
            e[:3] = Rr.T @ d - target.translation
            J[:3] = Rr.T @ (Jf[:3] - Jr[:3] + pin.skew(d) @ Jr[3:])
        if self.part != "translation":
            Rd = target.rotation
            rel = Rd.T @ (Rr.T @ Rf)
            e[3:] = Rd @ pin.log3(rel)
            J[3:] = (Rd @ pin.Jlog3(rel) @ Rf.T) @ (Jf[3:] - Jr[3:])
        return hqp.TaskTerm(e[self._rows], J[self._rows])
