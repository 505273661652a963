"""Native kinematics and the built-in tasks' rows: pinocchio's C++ inside hqp's module.

:class:`NativeModel` rebuilds a robot's pinocchio model in C++ from plain
data (joints: kind, axis, parent, placement, inertia; frames: name, parent
joint, parent frame, placement, type). pinocchio is compiled in header-only,
so the module works with whatever pin 3.x the user has installed: nothing of
the Python pinocchio object's memory crosses over (``docs/decisions.md``).

:class:`NativeRows` evaluates a list of built-in tasks (translation,
orientation, frame, relative_frame, gaze, com, posture, and the inequality
tasks com_support, half_space and distance between two spheres) at a
configuration in one call with the GIL released: the kinematics, each task's
error and Jacobian (what :func:`hqp.assemble.evaluate_tasks` writes), and
optionally the weighted rows and desired displacements
(:func:`hqp.assemble.weigh`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from hqp.errors import (
    ConcurrentUseError,
    ModelError,
    NonFiniteError,
    ShapeError,
    TaskDefinitionError,
    UnsupportedTaskError,
)
from hqp.executors.native import _kinematics
from hqp.robot import Robot
from hqp.task import Task
from hqp_tasks.com import CoM
from hqp_tasks.com_support import CoMSupport
from hqp_tasks.distance import Distance
from hqp_tasks.frame import Frame
from hqp_tasks.gaze import Gaze
from hqp_tasks.half_space import HalfSpace
from hqp_tasks.orientation import Orientation
from hqp_tasks.posture import Posture
from hqp_tasks.relative_frame import PARTS, RelativeFrame
from hqp_tasks.self_collision import SelfCollision
from hqp_tasks.translation import Translation

JOINT_KINDS: tuple[str, ...] = tuple(_kinematics.JOINT_KINDS)
"""The joint kinds (pinocchio ``JointModel.shortname()``) :class:`NativeModel` builds."""

_KIND_CODE = {kind: code for code, kind in enumerate(JOINT_KINDS)}
_UNALIGNED = frozenset({"JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned",
                        "JointModelPrismaticUnaligned"})

# Task kind codes of hqp_native/task_rows.hpp (TaskKind).
(_TRANSLATION, _ORIENTATION, _FRAME_WORLD, _FRAME_LOCAL, _RELATIVE, _GAZE, _COM, _POSTURE,
 _COM_SUPPORT, _HALF_SPACE, _DISTANCE, _SELF_COLLISION) = range(12)
NATIVE_TASKS: tuple[type[Task], ...] = (Translation, Orientation, Frame, RelativeFrame, Gaze,
                                        CoM, Posture, CoMSupport, HalfSpace, Distance)
"""The task classes :class:`NativeRows` evaluates in C++ (exactly these, not subclasses;
a :class:`~hqp_tasks.distance.Distance` between two spheres only)."""

_GEOMETRY_TASKS = (CoMSupport, HalfSpace, Distance, SelfCollision)
"""The inequality tasks: no target; their geometry is handed over (:meth:`NativeRows._setting`)."""

# Evaluation status codes of hqp_native/task_rows.hpp (RowsStatus).
_STATUS_NON_FINITE, _STATUS_GAZE_AT_EYE, _STATUS_BUSY, _STATUS_COINCIDENT = 1, 2, 3, 4
_STATUS_NO_EVALUATOR = 5


def _pose12(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """A pose as 12 numbers: the rotation row by row (9), then the translation (3)."""
    return np.concatenate([np.asarray(rotation, dtype=float).reshape(9),
                           np.asarray(translation, dtype=float).reshape(3)])


def _axis(joint, kind: str) -> np.ndarray:
    """The axis (3,) of an unaligned joint (zeros for the others).

    Read from the motion subspace ``S`` (6, 1) (angular part for a revolute,
    linear part for a prismatic joint): pinocchio's Python binding does not
    expose the axis of every unaligned kind.
    """
    if kind not in _UNALIGNED:
        return np.zeros(3)
    jdata = joint.createData()
    joint.calc(jdata, np.zeros(joint.nq) if joint.nq == joint.nv else np.array([1.0, 0.0]))
    S = np.asarray(jdata.S, dtype=float).reshape(6)
    return S[:3].copy() if kind == "JointModelPrismaticUnaligned" else S[3:].copy()


class NativeModel:
    """A robot's pinocchio model rebuilt in C++ from its data.

    Args:
        robot: The robot; its model is read once (later changes to it are not
            seen: build a new :class:`NativeModel`).

    Raises:
        ModelError: The model has a joint kind the native core does not build
            (e.g. a composite, mimic, helical or universal joint): the message
            names the joint, its kind and the kinds that are built; or its
            frames are laid out in a way the C++ builder refuses.

    Attributes:
        robot: The robot it was built from.
        nq: Configuration size.
        nv: Tangent-space size.
    """

    def __init__(self, robot: Robot):
        model = robot.model
        kinds, parents, placements, axes, names = [], [], [], [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            kind = joint.shortname()
            if kind not in _KIND_CODE:
                raise ModelError(
                    f"joint {model.names[jid]!r} (id {jid}) is a {kind}, which the native "
                    f"kinematics does not build; it builds {', '.join(JOINT_KINDS)}. Use the "
                    "Python kinematics for this robot (hqp.Robot), or lock the joint "
                    "(Robot.from_urdf(..., locked_joints=[...]))")
            kinds.append(_KIND_CODE[kind])
            parents.append(int(model.parents[jid]))
            placement = model.jointPlacements[jid]
            placements.append(_pose12(placement.rotation, placement.translation))
            axes.append(_axis(joint, kind))
            names.append(str(model.names[jid]))
        inertias = []
        for jid in range(model.njoints):
            inertia = model.inertias[jid]
            rot = np.asarray(inertia.inertia)
            inertias.append([inertia.mass, *np.asarray(inertia.lever),
                             rot[0, 0], rot[0, 1], rot[1, 1], rot[0, 2], rot[1, 2], rot[2, 2]])
        frames = [model.frames[f] for f in range(1, model.nframes)]
        try:
            self._model = self._build(model, kinds, parents, placements, axes, names, inertias,
                                      frames)
        except ValueError as exc:  # the C++ builder's checks (e.g. a frame's parent after it)
            raise ModelError(f"the native kinematics cannot rebuild the model of "
                             f"{model.name!r}: {exc}; use the Python kinematics for this robot "
                             "(hqp.Robot)") from None
        if list(self._model.idx_qs) != list(model.idx_qs) or \
                list(self._model.idx_vs) != list(model.idx_vs):
            raise ModelError(f"the native model of {model.name!r} lays out q or v differently "
                             "from pinocchio's (a joint kind's nq or nv changed); use the "
                             "Python kinematics (hqp.Robot)")
        self.robot = robot
        self.nq = int(self._model.nq)
        self.nv = int(self._model.nv)

    @classmethod
    def of(cls, robot: Robot) -> NativeModel:
        """The robot's :class:`NativeModel`, built at the first call for its model.

        Reading the model is most of a fused step's one-time work (~4 ms on
        Talos: 34 joints, 121 frames), so every scheme and task row set on one
        robot shares one build. Those that use it copy the C++ model (each
        keeps its own pinocchio data), so sharing it shares no state. A
        :class:`hqp.Robot` reads its model's limits once, at construction;
        this reads the rest once: assigning another model to ``robot.model``
        rebuilds it, changing a model in place is not seen (build a new Robot).

        Raises:
            ModelError: As the constructor.
        """
        # On the robot (not pickled, hqp.Robot.__getstate__): (the model read, its build)
        cached = robot.__dict__.get("_native_model")
        if cached is not None and cached[0] is robot.model:
            return cached[1]
        built = cls(robot)
        robot._native_model = (robot.model, built)
        return built

    @staticmethod
    def _build(model, kinds, parents, placements, axes, names, inertias, frames):
        """The C++ model of the joint and frame data read by :meth:`__init__`."""
        return _kinematics.build_model(
            kinds, parents, np.array(placements).reshape(-1, 12),
            np.array(axes).reshape(-1, 3), names, np.array(inertias, dtype=float),
            [f.name for f in frames], [int(f.parentJoint) for f in frames],
            # pinocchio's reduced models make a locked joint's frame its own parent; the
            # parent frame carries no kinematics (a frame is placed on its parent joint),
            # so such a frame goes over as a child of the universe.
            [int(f.parentFrame) if f.parentFrame < i else 0
             for i, f in enumerate(frames, start=1)],
            np.array([_pose12(f.placement.rotation, f.placement.translation)
                      for f in frames]).reshape(-1, 12),
            [int(f.type) for f in frames],
            np.array(model.lowerPositionLimit, dtype=float),
            np.array(model.upperPositionLimit, dtype=float),
            np.array(model.velocityLimit, dtype=float), np.array(model.effortLimit, dtype=float),
            np.array(model.armature, dtype=float))  # CRBA adds it to M(q)

    def update(self, q: np.ndarray) -> None:
        """Kinematics at ``q`` (nq,): placements, Jacobians and centre of mass.

        Raises:
            ConfigurationError, NonFiniteError: ``q`` is not a valid
                configuration of the robot (:meth:`hqp.Robot.check_configuration`).
        """
        self._model.update(self.robot.check_configuration(q))

    def frame_placement(self, frame_id: int) -> np.ndarray:
        """Pose of frame ``frame_id`` in the world at the last :meth:`update`, (4, 4)."""
        return self._model.frame_placement(self._frame(frame_id))

    def frame_jacobian(self, frame_id: int,
                       reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED) -> np.ndarray:
        """Frame Jacobian (6, nv) at the last :meth:`update` (linear rows, then angular).

        Args:
            frame_id: The frame.
            reference: ``pin.LOCAL_WORLD_ALIGNED`` (world axes at the frame
                origin, :meth:`hqp.Robot.frame_jacobian`'s default) or ``pin.LOCAL``.
        """
        if reference not in (pin.LOCAL_WORLD_ALIGNED, pin.LOCAL):
            raise TaskDefinitionError(f"reference must be pin.LOCAL_WORLD_ALIGNED or pin.LOCAL, "
                                      f"got {reference!r}")
        return self._model.frame_jacobian(self._frame(frame_id), reference == pin.LOCAL)

    def com(self) -> np.ndarray:
        """Centre of mass (3,) [m] at the last :meth:`update`."""
        return self._model.com()

    def com_jacobian(self) -> np.ndarray:
        """Centre-of-mass Jacobian (3, nv) [m/rad] at the last :meth:`update`."""
        return self._model.com_jacobian()

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``q ⊕ v`` (nq,), pinocchio's integrate.

        Raises:
            ConfigurationError, NonFiniteError, ShapeError: Bad ``q`` or ``v``.
        """
        q = self.robot.check_configuration(q)
        v = self.robot.check_tangent(v)
        return self._model.integrate(q, v)

    def _frame(self, frame_id: int) -> int:
        nframes = self._model.nframes
        if not (isinstance(frame_id, int | np.integer) and 0 <= frame_id < nframes):
            raise ShapeError(f"frame id {frame_id!r} is not in [0, {nframes}); look it up with "
                             "robot.frame_id(name)")
        return int(frame_id)


class NativeRows:
    """The built-in tasks' rows at a configuration, in one C++ call.

    The structure of each task (its class, frames, TCP offset, gaze axes and
    mode, frame convention, relative-frame part, CoM axes, posture joints) is
    read at construction; its target, gain, weight, ``max_step`` and gaze
    roll are read again at every :meth:`evaluate` (a task whose row count
    changed is refused: build a new :class:`NativeRows`).

    Args:
        robot: The robot.
        tasks: The tasks, in row order; each is bound to ``robot``
            (:meth:`hqp.Task.bind`).
        model: The robot's :class:`NativeModel`, when built already.
        handle: What builds the C++ object from ``(model, specs)`` (default
            the rows alone; :class:`hqp.executors.native.step.FusedStep`
            passes the fused step's).
        variable_rows: Also take self_collision tasks whose pairs run in C++
            (the fused step's, whose layout follows their row count at each
            evaluation; the handle then attaches each one's pairs with
            ``attach_self_collision``).

    The inequality tasks' geometry (com_support's polygon and margin,
    half_space's plane, point and margin, distance's minimum distance,
    self_collision's minimum and activation distances) is
    handed over when it changes: the polygon when
    :meth:`~hqp_tasks.com_support.CoMSupport.set_support_from_configuration`
    (or the first update) computes it, compared by identity as targets are.

    Raises:
        UnsupportedTaskError: Some tasks are not built-in tasks the core
            evaluates (self_collision without ``variable_rows`` or on its
            Python path, a distance between geometries other than two
            spheres, user plugins, or subclasses of the built-in ones); the
            message lists them all.
        ModelError: The robot has a joint kind :class:`NativeModel` does not build.

    Attributes:
        rows: m, the stacked row count.
        tasks: The tasks.
    """

    def __init__(self, robot: Robot, tasks: Sequence[Task], *,
                 model: NativeModel | None = None, handle=None, variable_rows: bool = False):
        tasks = tuple(tasks)
        for task in tasks:
            if type(task) is SelfCollision and variable_rows and not _bound(task, robot):
                task.bind(robot)  # its C++ evaluator, or native_reason
        refused = [f"{i}: {task!r}" + _python_rows_reason(task) for i, task in enumerate(tasks)
                   if not (type(task) in NATIVE_TASKS or (
                       variable_rows and type(task) is SelfCollision and task._native is not None))
                   or type(task).desired_step is not Task.desired_step]
        if refused:
            raise UnsupportedTaskError(
                "NativeRows evaluates the built-in tasks "
                f"{', '.join(t.name for t in NATIVE_TASKS)} only; not these: "
                f"{'; '.join(refused)}. Evaluate them in Python (hqp.assemble.evaluate_tasks)")
        for task in tasks:
            if not (type(task) is SelfCollision and _bound(task, robot)):
                task.bind(robot)  # (a bound self_collision keeps its pairs and evaluator)
        refused = [f"{i}: {task!r} (geometries {', '.join(kinds)})"
                   for i, task in enumerate(tasks) if type(task) is Distance
                   for kinds in [_shape_names(robot, task)] if kinds != ("Sphere", "Sphere")]
        if refused:
            raise UnsupportedTaskError(
                "NativeRows evaluates a distance between two spheres only; not these: "
                f"{'; '.join(refused)}. Evaluate them in Python (hqp.assemble.evaluate_tasks)")
        model = model if model is not None else NativeModel(robot)
        specs = [self._spec(robot, task) for task in tasks]
        # `handle(model, specs)` builds another C++ object on the same specs
        # (the fused step, hqp/executors/native/step.py); its set_task is Rows'.
        self._rows = (handle or _kinematics.Rows)(model._model, specs)
        self.robot = robot
        self.tasks = tasks
        self.rows = int(self._rows.rows)
        # the row counts a task must keep (-1: self_collision's change with q)
        self._dims = tuple(-1 if type(task) is SelfCollision else task.dim for task in tasks)
        # What was last handed over per task: (version, roll), or the geometry's key.
        self._sent: list[tuple | None] = [None] * len(tasks)
        # A pose target's 12 numbers (rotation row by row, translation), written in
        # place at each send; None: the target's own array is sent.
        self._values = [np.zeros(12) if type(task) in (Frame, RelativeFrame, Orientation)
                        else None for task in tasks]
        self._gaze = [type(task) is Gaze for task in tasks]
        self._geometry = [type(task) in _GEOMETRY_TASKS for task in tasks]

    @staticmethod
    def _spec(robot: Robot, task: Task) -> tuple:
        """(kind, dim, frame, reference, rows, geometry) of a task for the C++ Rows."""
        kind = type(task)
        if kind is Translation:
            return (_TRANSLATION, 3, robot.frame_id(task.frame), 0, [],
                    [float(x) for x in task.offset])
        if kind is Orientation:
            return (_ORIENTATION, 3, robot.frame_id(task.frame), 0, [], [])
        if kind is Frame:
            code = _FRAME_LOCAL if task.convention == "local" else _FRAME_WORLD
            return (code, 6, robot.frame_id(task.frame), 0, [], [])
        if kind is RelativeFrame:
            part = PARTS[task.part]
            return (_RELATIVE, task.dim, robot.frame_id(task.frame),
                    robot.frame_id(task.reference), list(range(part.start, part.stop)), [])
        if kind is Gaze:
            geometry = [*np.asarray(task._basis, dtype=float).reshape(6),
                        *np.asarray(task.lateral_axis, dtype=float),
                        1.0 if task.mode == "look_at" else 0.0]
            return (_GAZE, task.dim, robot.frame_id(task.frame), 0, [], geometry)
        if kind is CoM:
            return (_COM, task.dim, 0, 0, [int(i) for i in task._idx], [])
        if kind is CoMSupport:
            return (_COM_SUPPORT, task.dim, 0, 0, [], [])
        if kind is HalfSpace:
            return (_HALF_SPACE, 1, robot.frame_id(task.frame), 0, [], [])
        if kind is SelfCollision:
            # no rows until the first evaluation (its pairs within activation there)
            return (_SELF_COLLISION, 0, 0, 0, [], [])
        if kind is Distance:
            # In the order of the geometry ids, whichever way round the task names them:
            # the distance and its gradient are symmetric, and distance(a, b) then equals
            # distance(b, a) to the bit, as coal's one stored pair gives them.
            objects = robot.collision_model.geometryObjects
            ids = sorted(task._ids)
            geometry = []
            for gid in ids:
                geometry.extend(float(x) for x in objects[gid].placement.translation)
            radii = [float(objects[gid].geometry.radius) for gid in ids]
            joints = [int(objects[gid].parentJoint) for gid in ids]
            return (_DISTANCE, 1, 0, 0, joints, geometry + radii)
        return (_POSTURE, task.dim, 0, 0, [int(i) for i in task._selected_rows(robot)], [])

    def _setting(self, i: int, task: Task) -> tuple | None:
        """Task ``i``'s ``(setting, key)`` for C++ when its settings changed, else None.

        ``setting`` is what ``set_tasks`` takes: ``(i, gain, weight, max_step,
        values, roll)``; ``key`` what :attr:`_sent` keeps to see the next
        change. A target task's change is seen by its :attr:`~hqp.Task.version`
        (moved by every setter of target, gain, weight and max_step) and, for a
        gaze, by the value of its ``roll``.
        """
        if self._geometry[i]:
            return self._geometry_setting(i, task)
        roll = task.roll if self._gaze[i] else 0.0
        version = task._version
        sent = self._sent[i]
        if sent is not None and sent[0] == version and sent[1] == roll:
            return None
        target = task.required_target()
        if task.dim != self._dims[i]:
            raise TaskDefinitionError(f"{task!r} has {task.dim} rows now, {self._dims[i]} when "
                                      "NativeRows was built; build a new NativeRows")
        values = self._values[i]
        if values is None:
            values = target if type(target) is np.ndarray and target.dtype == np.float64 \
                else np.asarray(target, dtype=float)
        elif isinstance(target, pin.SE3):  # written in place: C++ copies them at the send
            values[:9] = target.rotation.reshape(9)
            values[9:] = target.translation
        else:  # an Orientation's rotation (3, 3); the translation part stays 0
            values[:9] = target.reshape(9)
        max_step = task._max_step
        return ((i, task._gain, task._weight, task.max_step if max_step is None else max_step,
                 values, roll), (version, roll))

    def _send_all(self) -> None:
        """Hand the settings of every task that changed since the last send to C++, in one call."""
        sent, gaze, geometry = self._sent, self._gaze, self._geometry
        changed = None
        for i, task in enumerate(self.tasks):
            # _setting's test inlined for a target task whose settings did not move.
            last = sent[i]
            if (geometry[i] or last is None or last[0] != task._version
                    or (gaze[i] and last[1] != task.roll)):
                setting = self._setting(i, task)
                if setting is not None:
                    if changed is None:
                        changed = []
                    changed.append(setting)
        if changed is not None:
            self._hand_over(changed)

    def _hand_over(self, changed: list[tuple]) -> None:
        """Send ``changed`` to C++ in one call and remember each task's key as sent.

        ``changed``: the ``(setting, key)`` pairs of :meth:`_setting`.
        """
        self._rows.set_tasks([setting for setting, _ in changed])
        sent = self._sent
        for setting, key in changed:
            sent[setting[0]] = key

    def _geometry_setting(self, i: int, task: Task) -> tuple | None:
        """:meth:`_setting` of an inequality task: its geometry, gain, weight and max_step.

        Arrays are compared by identity (each is replaced, not edited, by the
        task's methods: a new polygon, a moved plane), numbers by value.
        """
        kind = type(task)
        if kind is CoMSupport:
            key = (task._normals, task._offsets, task.margin)
        elif kind is HalfSpace:
            key = (task.normal, task.plane_point, task.point.offset, task.margin)
        elif kind is SelfCollision:
            key = (task.min_distance, task.activation)
        else:
            key = (task.min_distance,)
        key = (*key, task._gain, task._weight, task._max_step)
        sent = self._sent[i]
        if sent is not None and all(a is b or (type(a) is float and a == b)
                                    for a, b in zip(sent, key, strict=True)):
            return None
        if self._dims[i] >= 0 and task.dim != self._dims[i]:
            raise TaskDefinitionError(f"{task!r} has {task.dim} rows now, {self._dims[i]} when "
                                      "NativeRows was built; build a new NativeRows")
        if kind is CoMSupport:
            values = np.concatenate([np.asarray(task._normals, dtype=float).reshape(-1),
                                     np.asarray(task._offsets, dtype=float), [task.margin]])
        elif kind is HalfSpace:
            values = np.concatenate([task.normal, task.plane_point, task.point.offset,
                                     [task.margin]]).astype(float)
        elif kind is SelfCollision:
            values = np.array([task.min_distance, task.activation], dtype=float)
        else:
            values = np.array([task.min_distance], dtype=float)
        return (i, task.gain, task.weight, task.max_step, values, 0.0), key

    def evaluate(self, q: np.ndarray, errors: np.ndarray, J: np.ndarray,
                 dx: np.ndarray | None = None) -> None:
        """Every task's error and Jacobian at ``q``, written into the caller's arrays.

        Without ``dx``: ``errors`` and ``J`` are what
        :func:`hqp.assemble.evaluate_tasks` writes (after ``robot.update(q)``).
        With ``dx``: also :func:`hqp.assemble.weigh` (``dx`` the desired
        displacements δX, ``J`` scaled by each task's √weight). The robot's
        own kinematics (``robot.data``) are not touched.

        Args:
            q: Configuration (nq,).
            errors: Output (m,) float64, C-contiguous.
            J: Output (m, nv) float64, C-contiguous.
            dx: Optional output (m,) float64, C-contiguous.

        Raises:
            ConfigurationError, NonFiniteError: Bad ``q``.
            ShapeError: An output array of the wrong shape, dtype or layout.
            TargetNotSet: A task has no target.
            TaskDefinitionError: A gaze target at the eye point (the arrays
                then hold the rows of the tasks before it), or a task's row
                count changed.
            ConcurrentUseError: Another thread is evaluating these rows.
        """
        q = self.robot.check_configuration(q)
        self._send_all()
        try:
            code, which = self._rows.evaluate(q, errors, J, dx)
        except (TypeError, ValueError):
            raise ShapeError(
                f"NativeRows.evaluate needs C-contiguous float64 arrays errors ({self.rows},), "
                f"J ({self.rows}, {self.robot.nv})" + ("" if dx is None else f", dx ({self.rows},)")
                + f"; got {_describe(errors)}, {_describe(J)}"
                + ("" if dx is None else f", {_describe(dx)}")) from None
        if code:
            self._raise(code, which)

    def time_evaluate(self, q: np.ndarray, errors: np.ndarray, J: np.ndarray,
                      dx: np.ndarray | None = None, repeats: int = 2000) -> float:
        """Median time [ns] of one evaluation measured inside C++ (``repeats`` runs)."""
        q = self.robot.check_configuration(q)
        self._send_all()
        return float(self._rows.time_evaluate(q, errors, J, dx, int(repeats)))

    def _raise(self, code: int, which: int) -> None:
        if code == _STATUS_NON_FINITE:
            raise NonFiniteError("q has non-finite entries")
        if code == _STATUS_GAZE_AT_EYE:
            raise TaskDefinitionError(
                "Gaze: the target coincides with the eye point; move the target away")
        if code == _STATUS_COINCIDENT:
            raise TaskDefinitionError(
                f"{self.tasks[which]!r}: the two spheres' centres coincide, so the distance "
                "has no direction; move the configuration or the geometries apart")
        if code == _STATUS_NO_EVALUATOR:  # only a fused step has self_collision rows
            raise AssertionError("self_collision rows outside a fused step")
        if code == _STATUS_BUSY:
            raise ConcurrentUseError(
                "another thread is evaluating these NativeRows; give each thread its own")
        raise AssertionError(f"unknown status {code}")  # a code the C++ core does not return


def is_variable(task: Task) -> bool:
    """Whether a task's row count in :class:`NativeRows` follows ``q`` (self_collision)."""
    return type(task) is SelfCollision


def _bound(task: SelfCollision, robot: Robot) -> bool:
    """Whether a self_collision task is bound to ``robot`` already (its pairs selected)."""
    return task._robot is robot and task._set is not None


def _python_rows_reason(task: Task) -> str:
    """Why a task's own rows run in Python (self_collision's ``native_reason``), or ""."""
    reason = getattr(task, "native_reason", None)
    return f" (its rows are evaluated in Python: {reason})" if reason else ""


def _shape_names(robot: Robot, task: Distance) -> tuple[str, ...]:
    """The coal shape class names of a distance task's two geometries."""
    objects = robot.collision_model.geometryObjects
    return tuple(type(objects[gid].geometry).__name__ for gid in task._ids)


def _describe(arr) -> str:
    return (f"{type(arr).__name__} {getattr(arr, 'shape', '?')} {getattr(arr, 'dtype', '')}"
            .strip())
