"""Frame task: the pose (position and orientation) of a frame to a target pose."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import hqp

from ._frame import as_pose, frame_name, pick_frame, rotation_error

CONVENTIONS = ("world", "local")


class Frame(hqp.Task):
    """Pose of a frame toward a target pose (6 rows: 3 translation, 3 rotation).

    Two error conventions; the default is ``"world"``:

    * ``"world"`` (world-aligned, pinocchio's ``LOCAL_WORLD_ALIGNED``):
      ``e = (p − p*, R* log3(R*ᵀ R))`` — the frame origin's position error in
      world axes [m] and the rotation vector taking ``R*`` to ``R``, in world
      axes [rad]. Jacobian ``(J_v,world, R* Jlog3(R*ᵀ R) J_ω,local)``, exact.
      The task is exactly the :class:`~tasks.translation.Translation` and
      :class:`~tasks.orientation.Orientation` tasks of the frame stacked: a
      step with gain < 1 moves the origin along the straight line to ``p*``,
      and a target or error read off a plot means the same thing in all
      three tasks.
    * ``"local"``: ``e = log6(T*⁻¹ T)`` (pink's and placo's ``FrameTask``):
      a twist in the **target** frame's axes whose linear part couples with
      the rotation (a screw motion: with gain < 1 the origin follows a helix,
      not the line to the target). Jacobian ``Jlog6(T*⁻¹ T) J_local``, exact.

    Why world by default: the translation rows of a local log6 are neither
    world nor frame axes (they are the target's, twisted by the rotation
    error), which is the usual confusion (pink issue #153: a "position"
    error that is not the position difference); world-aligned rows equal
    ``p − p*`` and can be compared with a measured position directly.

    Args:
        frame: Frame name (e.g. ``"left_sole_link"``).
        target: Target pose, a ``pin.SE3`` or a homogeneous (4, 4) array in the
            world; set later with :meth:`set_target` if None.
        convention: ``"world"`` or ``"local"`` (see above).
        gain, weight, label, max_step: See :class:`hqp.Task`.
    """

    name = "frame"
    dim = 6
    placo_mapping = "frame"
    repr_fields = ("frame", "convention")

    def __init__(self, frame: str, target=None, *, convention: str = "world",
                 gain: float = 1.0, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        super().__init__(gain=gain, weight=weight, label=label, max_step=max_step)
        if convention not in CONVENTIONS:
            raise hqp.errors.TaskDefinitionError(f"Frame: convention must be one of {CONVENTIONS}, "
                                          f"got {convention!r}")
        self.frame = frame_name(frame, "Frame")
        self.convention = convention
        self.frame_id: int | None = None
        if target is not None:
            self.set_target(target)

    def check_target(self, pose) -> pin.SE3:
        """A target pose: a ``pin.SE3`` or a homogeneous (4, 4) array."""
        return as_pose(pose, "target", "Frame")

    def set_target_from_configuration(self, robot: hqp.Robot, q) -> None:
        """Set the target to the frame's pose at ``q``."""
        self.set_target(robot.frame_pose(q, self.frame))

    @classmethod
    def example(cls, robot: hqp.Robot, rng: np.random.Generator) -> Frame:
        """The hand (or last) frame toward a random pose."""
        target = pin.SE3(pin.exp3(rng.uniform(-1.5, 1.5, 3)), rng.uniform(-0.5, 0.5, 3))
        return cls(pick_frame(robot, "right_hand"), target=target)

    def bind(self, robot: hqp.Robot) -> None:
        """Resolve the frame name (raises hqp.errors.FrameNotFound)."""
        self.frame_id = robot.frame_id(self.frame)

    def compute(self, robot: hqp.Robot) -> hqp.TaskTerm:
        """Error (6,) [m, rad] and Jacobian (6, nv) at the robot's last update."""
        target = self.required_target()
        if self.frame_id is None:
            self.bind(robot)
        pose = robot.frame_placement(self.frame_id)
        J_local = robot.frame_jacobian(self.frame_id, pin.LOCAL)
        if self.convention == "local":
            rel = target.actInv(pose)
            return hqp.TaskTerm(pin.log6(rel).vector, pin.Jlog6(rel) @ J_local)
        R = pose.rotation
        e_rot, J_rot = rotation_error(R, target.rotation, J_local[3:])
        return hqp.TaskTerm(np.concatenate([pose.translation - target.translation, e_rot]),
                            np.vstack([R @ J_local[:3], J_rot]))
