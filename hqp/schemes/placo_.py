"""The ``placo`` scheme: the same stack handed to placo, as an outside comparator.

`placo <https://github.com/Rhoban/placo>`_ (Rhoban) solves one QP per step
with ``hard`` tasks (equality constraints) and ``soft`` tasks (weighted
costs). This scheme loads the robot's URDF into ``placo.RobotWrapper`` (kinematics
only: visual and collision elements are stripped, so ``package://`` meshes
need not be found; joints locked in hqp's robot stay in placo's model, masked
at their locked value) and maps the stack onto a ``placo.KinematicsSolver``:

* level 1 is **hard**; levels 2..k are **soft**, with decreasing weights
  (``1, 1e-2, 1e-4, ...`` by default, see ``weights``/``weight_ratio``),
  times each task's own ``weight``;
* joint limits are on (``enable_joint_limits(True)``); with ``dt`` the joint
  speed limits too.

Joints: placo's ``RobotWrapper`` always loads the URDF on a free-flyer. For a
floating-base robot (``hqp.Robot.from_urdf(path, floating_base=True)``)
hqp's free-flyer is placo's: both are pinocchio's ``JointModelFreeFlyer``
(``q`` = x, y, z, qx, qy, qz, qw), so the base configuration is copied as is
and the base's tangent (pinocchio's, in the base frame) comes back as hqp's
``δq[:6]``; placo's base is free. For a fixed-base robot placo's base is
held at the identity and masked (``mask_fbase(True)``). Every other joint
is matched by name and type (revolute, prismatic, continuous), its
coordinates copied into placo's state and its tangent read back from
``pinocchio.difference`` on placo's model; a joint placo lacks, or loads as
another type, is refused with :class:`hqp.ModelError`.

**placo is not a strict hierarchy.** Only the first level is protected;
lower levels trade against each other by their weights, so a lower level can
disturb a higher soft one, and a weight ratio only approximates priority. Its
joint limits are the full range per step (hqp's ``k_lim = 1``), and a start
outside the limits makes its QP infeasible (:class:`hqp.errors.NoSolutionFound`).
It has no SVD filter and no joint-space metric: ``filter`` is used for the
report only, and ``W`` must be the identity. It is the comparator the
benchmark runs beside ``global``, ``stack`` and ``hqp``.

Task mapping (placo has no task gain: each placo task is given, every step,
an intermediate target one hqp step away, ``δX = task.desired_step(e)``, so
the task's gain and ``max_step`` carry over):

* ``translation`` → ``add_position_task`` on a frame whose origin is the TCP:
  the task's own frame when its offset is zero, else another frame of the
  same body whose origin is at the offset (the manikin's ``right_palm`` for
  ``right_hand`` plus the palm offset); otherwise
  :class:`hqp.errors.UnsupportedTaskError`;
* ``orientation`` → ``add_orientation_task``;
* ``frame`` → ``add_frame_task`` (position and orientation weights equal);
* ``gaze`` → a position task on a virtual point fixed on the sight axis at
  the eye-to-target distance (a link added to the URDF placo loads, placed
  every step), masked to the two directions normal to the line of sight, so
  that the eye's own motion is in its Jacobian as in hqp's; in ``"look_at"``
  mode plus an orientation task masked to the one rotation that changes the
  head-roll row (see :class:`_GazeMapping`). Before, placo's axis-align /
  orientation tasks left the eye's motion out: on the manikin a 7 cm reach
  (hand hard, gaze soft) oscillated by cm or turned infeasible;
* ``posture`` → ``add_joints_task`` on the task's one-dof joints, plus a
  frame task on the root link for the free-flyer's six rows (its target
  ``T* exp6(e + δX)``, pinocchio's free-flyer difference being
  ``log6(T*⁻¹ T)``); posture rows on other multi-dof joints →
  :class:`hqp.errors.UnsupportedTaskError`;
* inequality tasks (``half_space``) and any other task →
  :class:`hqp.errors.UnsupportedTaskError`.

The report (``StepResult.levels``) is computed with hqp's own task
Jacobians: residual ``‖J_i δq − δX_i‖``, singular values and rank of
``J_i`` projected into the null space of the levels above (identity metric,
as placo), no damping, status ``"placo"``.
"""

from __future__ import annotations

import os
import re
import tempfile
import time
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from hqp.errors import (
    InvalidInputError,
    MissingDependencyError,
    ModelError,
    NoSolutionFound,
    UnsupportedTaskError,
)
from hqp.executors.constants import ACTIVE_BOUND_TOLERANCE as ACTIVE_TOLERANCE
from hqp.linalg import null_space_basis, numerical_rank, svd
from hqp.problem import LevelReport, StepProblem, StepResult
from hqp.schemes.base import Scheme

DEFAULT_WEIGHT_RATIO = 1e-2
"""Weight of soft level i+1 relative to soft level i (level 2 weighs 1)."""

FRAME_MATCH_TOLERANCE = 1e-9
"""How close [m] a frame's origin must be to a TCP offset to stand for it."""


GAZE_POINT_PREFIX = "hqp_gaze_point_"
"""Name prefix of the virtual links placo's gaze tasks act on."""

MIN_GAZE_DISTANCE = 1e-3
"""Smallest eye-to-target distance [m] the gaze point is placed at."""

MIN_ROLL_LEVER = 1e-3
"""Smallest ‖l × z‖ (lateral axis vertical) the roll row is scaled by."""

_SUPPORTED = ("position", "orientation", "frame", "gaze", "joints")
"""The placo mappings (:attr:`hqp.Task.placo_mapping`) this scheme mirrors."""


class PlacoScheme(Scheme):
    """The stack solved by placo's ``KinematicsSolver`` (level 1 hard, the rest soft).

    Args:
        robot: The robot; it must carry its URDF text (``robot.urdf``, as the
            manikin and :meth:`hqp.Robot.from_urdf` robots do); a fixed or a
            free-flyer base (see the module doc for the joints).
        stack: Priority levels of built-in equality tasks (see the module doc).
        W: Must be None or ``"identity"`` (placo has no joint-space metric).
        filter: Default filter, used only to fill the reports' thresholds
            (placo applies no SVD filtering).
        weights: Weights of levels 2..k (one per soft level); None for
            ``weight_ratio ** (i - 2)`` at level i.
        weight_ratio: Ratio of successive soft-level weights, in (0, 1].
        joint_limits: Keep placo's joint-limit constraints (default True).
        dt: Time step [s]; when set, placo's joint speed limits apply too.
        null_space: Not supported; must be None.

    Raises:
        UnsupportedTaskError: An inequality task, an unknown task type, or a
            translation offset that no frame's origin carries.
        ModelError: The robot has no URDF text, or a joint placo's model of
            the URDF does not have as the same type (e.g. a spherical joint
            or a free-flyer below the root, which a URDF cannot describe).
        InvalidInputError: Bad weights, a non-identity W or a null_space term.
    """

    name = "placo"
    takes_null_space = False

    def __init__(self, robot, stack, *, W=None, filter=None,
                 weights: Sequence[float] | None = None,
                 weight_ratio: float = DEFAULT_WEIGHT_RATIO, joint_limits: bool = True,
                 dt: float | None = None, null_space=None):
        if null_space is not None:
            raise InvalidInputError("the placo scheme takes no null_space term; put a posture "
                                    "task in the last level instead")
        if not (W is None or (isinstance(W, str) and W == "identity")):
            raise InvalidInputError("the placo scheme has no joint-space metric: W must be None "
                                    "or 'identity' (use 'stack' or 'hqp' for a weighted metric)")
        super().__init__(robot, stack, W=None, filter=filter)
        if not (np.isfinite(weight_ratio) and 0.0 < weight_ratio <= 1.0):
            raise InvalidInputError(f"weight_ratio must be in (0, 1], got {weight_ratio!r}")
        n_soft = len(self.stack) - 1
        if weights is None:
            weights = [weight_ratio**i for i in range(n_soft)]
        weights = [float(w) for w in weights]
        if len(weights) != n_soft or not all(np.isfinite(w) and w > 0 for w in weights):
            raise InvalidInputError(f"weights must be {n_soft} positive numbers (one per level "
                                    f"below the first), got {weights!r}")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be a positive time step [s], got {dt!r}")
        self.level_weights = [1.0, *weights]
        self.joint_limits = bool(joint_limits)
        self.dt = dt
        for task in self.stack.tasks:
            _check_supported(task)
        self._load(robot)
        self._mappings = [[self._add_task(task, i) for task in level.tasks]
                          for i, level in enumerate(self.stack.levels)]

    # ------------------------------------------------------------ set-up
    def _load(self, robot) -> None:
        try:
            import placo  # optional (the "bench" extra): imported only when used
        except ImportError as exc:
            raise MissingDependencyError(
                f"the placo scheme needs the placo library, which is not installed ({exc}); "
                'install it with pip install "hqp[bench]" (placo==0.10.2, which requires '
                "pin==3.8.0)") from exc

        if robot.urdf is None:
            raise ModelError("the placo scheme needs the robot's URDF text (robot.urdf), and this "
                             "robot has none (built from a pinocchio model); build it with "
                             "hqp.Robot.from_urdf(path), from_urdf_string(text) or "
                             "hqp.human.manikin()")
        self._gaze_points = {}
        text = placo_urdf(robot.urdf, self._gaze_links())
        with tempfile.TemporaryDirectory(prefix="hqp_placo_") as tmp:
            path = os.path.join(tmp, "robot.urdf")
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
            try:
                self.placo_robot = placo.RobotWrapper(path, placo.Flags.ignore_collisions)
            except Exception as exc:  # placo raises plain RuntimeError
                raise ModelError(f"placo could not load the robot's URDF: {exc}") from exc
        self.floating = bool(robot.floating_base)
        self._joint_map = joint_map(robot.model, self.placo_robot.model, self.floating)
        self.joint_names = list(robot.joint_names)
        # Joints locked in hqp's model stay in placo's, frozen at their value
        # (masked: placo's δq is 0 on them).
        self.locked_joints = dict(getattr(robot, "locked_joints", {}) or {})
        absent = sorted(set(self.locked_joints) - set(self.placo_robot.joint_names()))
        if absent:
            raise ModelError(f"the robot's locked joints {absent} are not one-dof joints of its "
                             "URDF, which placo loads; lock only revolute/prismatic joints")
        for name, value in self.locked_joints.items():
            self.placo_robot.set_joint(name, value)
        self.placo_robot.update_kinematics()
        solver = placo.KinematicsSolver(self.placo_robot)
        solver.mask_fbase(not self.floating)
        for name in self.locked_joints:
            solver.mask_dof(name)
        solver.enable_joint_limits(self.joint_limits)
        if self.dt is not None:
            solver.dt = self.dt
            solver.enable_velocity_limits(True)
        self.solver = solver

    def _gaze_links(self) -> dict[str, str]:
        """Names of the virtual gaze-point links placo gets, each with its gaze frame."""
        links = {}
        for k, task in enumerate(t for t in self.stack.tasks if t.placo_mapping == "gaze"):
            name = f"{GAZE_POINT_PREFIX}{k}"
            self._gaze_points[id(task)] = name
            links[name] = task.frame
        return links

    def _add_task(self, task, level: int) -> _Mapping:
        hard = level == 0
        weight = self.level_weights[level] * task.weight
        kind = task.placo_mapping
        label = f"{task.label}@{level + 1}"
        priority = "hard" if hard else "soft"
        if kind == "gaze":
            point = self.solver.add_position_task(self._gaze_points[id(task)], np.zeros(3))
            point.mask.set_axises("xy", "custom")
            point.configure(f"{label}:sight", priority, weight)
            roll = None
            if task.mode == "look_at":
                roll = self.solver.add_orientation_task(task.frame, np.eye(3))
                roll.mask.set_axises("z", "custom")
                roll.configure(f"{label}:roll", priority, weight)
            pmodel = self.placo_robot.model
            return _GazeMapping(task, point, roll, weight, priority, pmodel,
                                pmodel.getFrameId(task.frame),
                                pmodel.getFrameId(self._gaze_points[id(task)]))
        if kind == "position":
            frame = self._tcp_frame(task)
            placo_task = self.solver.add_position_task(frame, np.zeros(3))
        elif kind == "orientation":
            placo_task = self.solver.add_orientation_task(task.frame, np.eye(3))
        elif kind == "frame":
            placo_task = self.solver.add_frame_task(task.frame, np.eye(4))
            placo_task.configure(label, priority, weight, weight)
            return _Mapping(task, placo_task)
        else:  # posture
            return self._posture(task, label, priority, weight)
        placo_task.configure(label, priority, weight)
        return _Mapping(task, placo_task)

    def _posture(self, task, label: str, priority: str, weight: float) -> _PostureMapping:
        """A joints task on the posture's one-dof rows, a base frame task on its free-flyer rows."""
        model = self.robot.model
        if task.joints is None:
            rows = np.arange(self.robot.nv)
        else:  # the posture's rows: its joints' tangent coordinates, in its order
            rows = np.array([v for name in task.joints
                             for jm in [model.joints[model.getJointId(name)]]
                             for v in range(jm.idx_v, jm.idx_v + jm.nv)], dtype=int)
        joints, base = [], []
        for position, v in enumerate(rows.tolist()):
            j = _joint_of_v(model, v)
            jm = model.joints[j]
            if self.floating and j == 1:
                base.append(position)
            elif jm.nq == 1 and jm.nv == 1:
                joints.append((position, model.names[j], jm.idx_q))
            else:
                raise UnsupportedTaskError(
                    f"the placo scheme maps posture rows onto placo's joints task, which takes "
                    f"one-dof joints, and the posture {task!r} has a row on joint "
                    f"{model.names[j]!r} ({jm.shortname()}); give the posture joints=[...] "
                    "of revolute/prismatic joints (the free-flyer is mapped)")
        if base and len(base) != 6:
            raise UnsupportedTaskError(f"posture {task!r} has {len(base)} of the free-flyer's "
                                       "6 rows; the placo scheme maps all six or none")
        joints_task = self.solver.add_joints_task()
        joints_task.configure(label, priority, weight)
        base_task = None
        if base:
            base_task = self.solver.add_frame_task(root_frame(model), np.eye(4))
            base_task.configure(f"{label}:base", priority, weight, weight)
        return _PostureMapping(task, joints_task, joints, base_task, np.array(base, dtype=int))

    def _tcp_frame(self, task) -> str:
        """A frame whose origin is the translation task's point (its TCP)."""
        frame, offset = task.point.frame, np.asarray(task.point.offset, dtype=float)
        if np.linalg.norm(offset) <= FRAME_MATCH_TOLERANCE:
            return frame
        model = self.robot.model
        fid = self.robot.frame_id(frame)
        parent = model.frames[fid].parentJoint
        data = model.createData()
        q = self.robot.neutral()
        pin.framesForwardKinematics(model, data, q)
        point = data.oMf[fid].act(offset)
        found = [f for i, f in enumerate(model.frames)
                 if f.parentJoint == parent and i != fid
                 and np.linalg.norm(data.oMf[i].translation - point) <= FRAME_MATCH_TOLERANCE]
        if found:  # a body frame (a link) rather than the fixed joint's frame
            found.sort(key=lambda f: f.type != pin.FrameType.BODY)
            return found[0].name
        raise UnsupportedTaskError(
            f"placo's position task acts on a frame origin, and no frame of the body of "
            f"{frame!r} has its origin at the TCP offset {offset.tolist()}; add such a frame to "
            "the URDF (a fixed joint) or use a zero offset on a frame at the TCP")

    # ---------------------------------------------------------- pickling
    _PLACO_STATE = ("placo_robot", "solver", "_mappings")

    def __getstate__(self) -> dict:
        """Pickle state: hqp's side only; placo's objects do not pickle.

        The placo robot, solver and tasks are rebuilt from ``robot.urdf`` and
        the stack by :meth:`__setstate__`, exactly as the constructor built
        them (placo sets its joints from ``q`` at every step, so the rebuilt
        solver steps as the original does).
        """
        state = self.__dict__.copy()
        for key in (*self._PLACO_STATE, "_hqp_use_guard", "_hqp_step_guards"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore hqp's side, then rebuild placo's robot, solver and tasks."""
        self.__dict__.update(state)
        self._load(self.robot)
        self._mappings = [[self._add_task(task, i) for task in level.tasks]
                          for i, level in enumerate(self.stack.levels)]

    # ------------------------------------------------------------- step
    def solve(self, problem: StepProblem, warm: object = None) -> StepResult:
        """Hand the step to placo's solver at ``problem.q`` (placo keeps its own state)."""
        if problem.q is None:
            raise InvalidInputError("the placo scheme solves problems assembled on its robot "
                                    "(scheme.problem(q)), not matrices")
        q = problem.q
        problems = problem.levels
        robot = self.placo_robot
        state = np.array(robot.state.q)  # locked joints keep their value
        if not self.floating:
            state[:7] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        for ours_q, theirs_q, _, _ in self._joint_map:
            state[theirs_q] = q[ours_q]
        robot.state.q = state
        for level in self._mappings:  # targets (and gaze points) before placo's kinematics
            for mapping in level:
                mapping.update(self.robot, q, self.joint_names)
        robot.update_kinematics()
        before = state
        start = time.perf_counter()
        try:
            self.solver.solve(True)
        except Exception as exc:  # placo's QPError arrives as a RuntimeError
            raise NoSolutionFound(
                f"placo failed to solve the step ({exc}); its first level is hard: check that "
                "it is feasible and full rank, and that q is inside the joint limits",
                level=1, problem={"levels": problems}, status=str(exc), backend="placo",
            ) from exc
        elapsed = time.perf_counter() - start
        tangent = pin.difference(robot.model, before, np.array(robot.state.q))
        dq = np.zeros(self.robot.nv)
        for _, _, ours_v, theirs_v in self._joint_map:
            dq[ours_v] = tangent[theirs_v]
        return StepResult(dq=dq, levels=self._reports(q, problems, dq, elapsed), scheme="placo",
                          extras={"solve_time": elapsed, "level_weights": self.level_weights},
                          problem=problem, executor="placo")

    def _reports(self, q, problems, dq, elapsed) -> list[LevelReport]:
        q_new = pin.integrate(self.robot.model, q, dq)
        lo, hi = self.robot.lower, self.robot.upper
        hit = (q_new <= lo + ACTIVE_TOLERANCE) | (q_new >= hi - ACTIVE_TOLERANCE)
        model = self.robot.model
        active = tuple(model.names[j] for j in range(1, model.njoints)
                       if model.joints[j].nq == 1 and hit[model.joints[j].idx_q])
        n = self.robot.nv
        Z = np.eye(n)
        reports = []
        for i, (lv, level) in enumerate(zip(problems, self.stack.levels, strict=True)):
            _, s, Vt = svd(lv.J @ Z)
            rank = numerical_rank(s)
            reports.append(LevelReport(
                name=lv.name, dim=lv.dim, residual=float(np.linalg.norm(lv.J @ dq - lv.dx)),
                singular_values=s, rank=rank, damping=np.zeros_like(s),
                threshold=(level.filter or self.default_filter).threshold,
                active_bounds=active, status="placo", iterations=0,
                solve_time=elapsed if i == 0 else 0.0, qp_skipped=False,
            ))
            Z = Z @ null_space_basis(Vt, rank)
        return reports


class _Mapping:
    """One hqp task and the placo task standing for it; sets placo's target each step."""

    def __init__(self, task, placo_task):
        self.task = task
        self.placo_task = placo_task

    def update(self, robot, q: np.ndarray, joint_names: list[str]) -> None:
        """Give placo the intermediate target one hqp step (δX) away."""
        task = self.task
        e = np.asarray(task.compute(robot).error, dtype=float)
        dx = task.desired_step(e)
        kind = task.placo_mapping
        if kind == "position":
            p = e + task.target  # e = p − p*
            self.placo_task.target_world = p + dx
        elif kind == "orientation":
            R = robot.frame_placement(robot.frame_id(task.frame)).rotation
            # e = log(R R*ᵀ) in world axes; with δX = −e this is R*.
            self.placo_task.R_world_frame = pin.exp3(dx) @ R
        else:  # frame
            self.placo_task.T_world_frame = frame_step_target(robot, task, e, dx)


def frame_step_target(robot, task, e: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """The pose (4, 4) one hqp step ``δX`` from a ``frame`` task's current pose.

    ``"world"`` convention (``e = (p − p*, rotation vector of R R*ᵀ)``):
    position ``p + δX[:3]``, rotation ``exp3(δX[3:]) R``. ``"local"``
    (``e = log6(T*⁻¹ T)``): ``T* exp6(e + δX)``.
    """
    if task.convention == "local":
        return np.array((task.target * pin.exp6(e + dx)).homogeneous)
    pose = robot.frame_placement(robot.frame_id(task.frame))
    T = np.eye(4)
    T[:3, :3] = pin.exp3(dx[3:]) @ pose.rotation
    T[:3, 3] = pose.translation + dx[:3]
    return T


class _PostureMapping:
    """A posture as placo's joints task (one-dof rows) and a base frame task (free-flyer rows)."""

    def __init__(self, task, joints_task, joints: list[tuple[int, str, int]], base_task,
                 base_rows: np.ndarray):
        self.task = task
        self.placo_task = joints_task
        self.joints = joints  # (row of the posture, joint name, q index)
        self.base_task = base_task
        self.base_rows = base_rows

    def update(self, robot, q: np.ndarray, joint_names: list[str]) -> None:
        """Joint targets ``q_j + δX_j``; the base target ``T* exp6(e_base + δX_base)``."""
        task = self.task
        e = np.asarray(task.compute(robot).error, dtype=float)
        dx = task.desired_step(e)
        self.placo_task.set_joints({name: float(q[iq] + dx[row])
                                    for row, name, iq in self.joints})
        if self.base_task is not None:
            rows = self.base_rows
            base_target = pin.XYZQUATToSE3(task.target[:7])
            self.base_task.T_world_frame = np.array(
                (base_target * pin.exp6(e[rows] + dx[rows])).homogeneous)


def joint_map(model: pin.Model, placo_model: pin.Model, floating: bool) -> list[tuple]:
    """The robot's joints in placo's model: ``(q slice, placo q slice, v slice, placo v slice)``.

    Joint 1 of a floating-base ``model`` is placo's free-flyer (joint 1 of
    placo's model); every other joint is matched by name and must have the
    same type.

    Raises:
        ModelError: A joint placo's model lacks or has as another type.
    """
    out = []
    for j in range(1, model.njoints):
        jm, name = model.joints[j], model.names[j]
        if floating and j == 1:
            theirs = 1
        elif placo_model.existJointName(name):
            theirs = placo_model.getJointId(name)
        else:
            raise ModelError(f"placo's model of the robot's URDF lacks joint {name!r}; the "
                             "placo scheme maps joints by name (a robot built from a URDF "
                             "keeps them)")
        pm = placo_model.joints[theirs]
        if pm.shortname() != jm.shortname() or (pm.nq, pm.nv) != (jm.nq, jm.nv):
            raise ModelError(
                f"joint {name!r} is a {jm.shortname()} in hqp's model and a {pm.shortname()} in "
                "placo's (which loads the URDF on a free-flyer); the placo scheme maps joints "
                "of the same type only (a free-flyer only as the robot's base: "
                "Robot.from_urdf(path, floating_base=True))")
        out.append((slice(jm.idx_q, jm.idx_q + jm.nq), slice(pm.idx_q, pm.idx_q + pm.nq),
                    slice(jm.idx_v, jm.idx_v + jm.nv), slice(pm.idx_v, pm.idx_v + pm.nv)))
    return out


def root_frame(model: pin.Model) -> str:
    """Name of the body frame on the free-flyer at its origin (the URDF's root link)."""
    for frame in model.frames:
        if (frame.parentJoint == 1 and frame.type == pin.FrameType.BODY
                and frame.placement.isIdentity()):
            return frame.name
    raise ModelError("the free-flyer carries no body frame at its origin; the placo scheme "
                     "maps a posture's base rows onto such a frame (the URDF's root link)")


def _joint_of_v(model: pin.Model, v: int) -> int:
    """The joint whose tangent coordinates hold index ``v``."""
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.idx_v <= v < jm.idx_v + jm.nv:
            return j
    raise ModelError(f"tangent index {v} belongs to no joint")


def look_at_rotation(task, eye: np.ndarray) -> np.ndarray:
    """Orientation (3, 3) of a gaze task's frame that zeroes its three rows.

    The sight axis points from ``eye`` to the target and the lateral axis has
    height ``task.roll`` (0: head upright).
    """
    d = task.target - eye
    d = d / np.linalg.norm(d)
    horizontal = np.cross([0.0, 0.0, 1.0], d)
    if np.linalg.norm(horizontal) < 1e-9:  # looking straight up or down
        horizontal = np.cross([1.0, 0.0, 0.0], d)
    l0 = horizontal / np.linalg.norm(horizontal)
    u0 = np.cross(d, l0)
    # Rotate the lateral axis about d until its height is roll*: l·z = sin φ (u0·z).
    sin_phi = float(np.clip(task.roll / max(u0[2], 1e-9), -1.0, 1.0))
    lateral = np.sqrt(1.0 - sin_phi**2) * l0 + sin_phi * u0
    world = np.column_stack([d, lateral, np.cross(d, lateral)])
    local = np.column_stack([task.sight_axis, task.lateral_axis, task.up_axis])
    return world @ local.T


def _look_at_step(robot, task, e: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Head orientation one hqp step from the current one toward the look-at one."""
    R = robot.frame_placement(robot.frame_id(task.frame)).rotation
    R_goal = look_at_rotation(task, robot.frame_placement(robot.frame_id(task.frame)).translation)
    err = float(np.linalg.norm(e))
    ratio = 1.0 if err < 1e-12 else min(float(np.linalg.norm(dx)) / err, 1.0)
    return pin.exp3(ratio * pin.log3(R_goal @ R.T)) @ R


class _GazeMapping:
    """A gaze task as placo tasks whose Jacobians are hqp's gaze rows to first order.

    * the two sight rows: a position task on a virtual point ``P`` fixed to
      the head on the sight axis, at the eye-to-target distance ``D`` (moved
      there every step), masked to the two directions normal to the
      eye-to-target direction ``d``. Its rows ``(v_eye + ω × D a)⊥`` are
      ``D`` times the change of the sight axis relative to ``d``: the eye's
      own motion counts, as in hqp's gaze Jacobian (placo's axis-align and
      orientation tasks leave it out, which is what made the gaze diverge);
      weight ``w / D²`` (metres turned into radians);
    * the roll row (``look_at`` mode, ``l_z − roll*`` with ``l`` the lateral
      axis in the world): an orientation task masked to the rotation about
      ``u = l × z / ‖l × z‖``, whose rate ``u·ω`` is that row's rate divided
      by ``‖l × z‖``; weight ``w ‖l × z‖²``. (The look-at orientation as a
      full orientation target, as before, asked for a rotation that hqp's
      rows do not: placo's hard level then turned infeasible.)

    Both are given targets one hqp step away: the same fraction
    ``‖δX‖ / ‖e‖`` of the error as hqp's gaze rows ask for.
    """

    def __init__(self, task, point, roll, weight: float, priority: str, pmodel,
                 head_fid: int, point_fid: int):
        self.task = task
        self.priority = priority
        self.point = point
        self.roll = roll
        self.weight = weight
        self.pmodel = pmodel
        self.head_fid = head_fid
        self.point_fid = point_fid
        self.placo_task = point

    def update(self, robot, q: np.ndarray, joint_names: list[str]) -> None:
        """Move the virtual point to the target's distance and set both targets."""
        task = self.task
        e = np.asarray(task.compute(robot).error, dtype=float)
        dx = task.desired_step(e)
        err = float(np.linalg.norm(e))
        ratio = 1.0 if err < 1e-12 else min(float(np.linalg.norm(dx)) / err, 1.0)
        pose = robot.frame_placement(robot.frame_id(task.frame))
        eye = pose.translation
        sight = np.asarray(task.sight_axis, dtype=float)
        to_target = task.target - eye
        D = max(float(np.linalg.norm(to_target)), MIN_GAZE_DISTANCE)
        d = to_target / D
        head = self.pmodel.frames[self.head_fid].placement
        self.pmodel.frames[self.point_fid].placement = head * pin.SE3(np.eye(3), D * sight)
        frame = frame_with_last_axis(d)  # rows of .T: e1, e2, d
        P = eye + D * (pose.rotation @ sight)
        self.point.target_world = P + ratio * (task.target - P)
        self.point.mask.R_custom_world = frame.T
        self.point.configure(self.point.name, self.priority, self.weight / D**2)
        if self.roll is not None:
            # Row 3 is l_z − roll* (l the lateral axis in the world): its rate is
            # ω·(l × z), a rotation about u = l × z / ‖l × z‖ scaled by ‖l × z‖.
            lateral = pose.rotation @ np.asarray(task.lateral_axis, dtype=float)
            axis = np.cross(lateral, [0.0, 0.0, 1.0])
            scale = max(float(np.linalg.norm(axis)), MIN_ROLL_LEVER)
            u = axis / max(float(np.linalg.norm(axis)), 1e-12)
            self.roll.R_world_frame = pin.exp3(u * (dx[2] / scale)) @ pose.rotation
            self.roll.mask.R_custom_world = frame_with_last_axis(u).T
            self.roll.configure(self.roll.name, self.priority, self.weight * scale**2)


def frame_with_last_axis(d: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose last column is the unit vector ``d``."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, d)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(d, e1), d])


def placo_urdf(urdf: str, gaze_links: dict[str, str] | None = None) -> str:
    """The URDF text placo loads: kinematics only, plus the virtual gaze points.

    ``<visual>`` and ``<collision>`` elements are removed: the comparator
    needs no geometry, and their ``package://`` meshes would otherwise have to
    be found by placo (which has no package path option). Each gaze point is
    a massless link fixed to its gaze frame's link (placed every step, see
    :class:`_GazeMapping`).

    Args:
        urdf: URDF text.
        gaze_links: Virtual link name -> the URDF link it is fixed to.

    Returns:
        The URDF text.

    Raises:
        UnsupportedTaskError: A gaze frame is not a link of the URDF.
    """
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", urdf, flags=re.S)
    text = re.sub(r"<(visual|collision)\b[^>]*/>", "", text)
    extra = []
    for name, parent in (gaze_links or {}).items():
        if not re.search(rf"<link\s+name\s*=\s*[\"']{re.escape(parent)}[\"']", text):
            raise UnsupportedTaskError(
                f"the placo scheme maps a gaze task onto a point fixed to its frame's link, and "
                f"{parent!r} is not a link of the robot's URDF; use a link name as the gaze frame")
        extra.append(f'<link name="{name}"/><joint name="{name}_joint" type="fixed">'
                     f'<parent link="{parent}"/><child link="{name}"/>'
                     '<origin xyz="1 0 0" rpy="0 0 0"/></joint>')
    if extra:
        end = text.rindex("</robot>")
        text = text[:end] + "\n".join(extra) + "\n" + text[end:]
    return text


def _check_supported(task) -> None:
    if task.is_inequality:
        raise UnsupportedTaskError(
            f"the placo scheme cannot take the inequality task {task!r}: placo's tasks are "
            "equalities here; use the 'hqp' scheme for inequality tasks")
    if getattr(task, "placo_mapping", None) not in _SUPPORTED:
        raise UnsupportedTaskError(
            f"the placo scheme has no placo equivalent for task {task.name!r} (its "
            f"placo_mapping is {getattr(task, 'placo_mapping', None)!r}); supported mappings: "
            f"{', '.join(_SUPPORTED)} (translation, orientation, frame, gaze, posture)")
