"""The task plugin contract.

A task maps a configuration to an error ``e(q)`` (m,) and its Jacobian
``J = ∂e/∂q`` (m, nv) in the tangent space, world frame unless the task says
otherwise.

Sign convention (followed everywhere in hqp): a step asks for
``J δq = δX`` with ``δX = −gain · e``. In closed loop toward a fixed target
this is a proportional step; along a trajectory, set the target to the next
desired value and keep ``gain = 1``: ``δX`` is then the displacement from
the current value to the next one.

An *inequality* task also has bounds: it asks for
``lower ≤ J δq − δX ≤ upper`` instead of equality (only the ``hqp`` scheme
honours them).

A plugin is a :class:`Task` subclass with a ``name``, its number of rows
:attr:`Task.dim` and two methods, :meth:`Task.error` and
:meth:`Task.jacobian` (or one, :meth:`Task.compute`, when the two share
work), plus :meth:`Task.bounds` for an inequality. The base class provides
the rest: writing into the step loop's arrays (:meth:`Task.compute_into`),
the target (:attr:`Task.target`, :meth:`Task.set_target`, checked by
:meth:`Task.check_target`), ``repr`` (from :attr:`Task.repr_fields`) and a
default :meth:`Task.example` for the contract tests. Register the class in
your package's ``pyproject.toml``::

    [project.entry-points."hqp.tasks"]
    my_task = "my_package.module:MyTask"

Capabilities are declared, never inferred from the name: :attr:`Task.records`
says what the task lets a recording read (its point, its frame's rotation,
its gaze point) and :attr:`Task.placo_mapping` which placo task mirrors it.
"""

from __future__ import annotations

import inspect
import math
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np

from hqp.errors import NonFiniteError, ShapeError, TargetNotSet, TaskDefinitionError

if TYPE_CHECKING:
    from hqp.robot import Robot

RECORDS = frozenset({"point", "rotation", "gaze_point"})
"""What a task may declare in :attr:`Task.records`:

* ``"point"``: :meth:`position` ``(robot) -> (3,)`` gives a recorded point
  (the hand position of a recording) [m];
* ``"rotation"``: the attribute ``frame`` names a frame whose rotation is
  recorded (the hand orientation);
* ``"gaze_point"``: :meth:`gaze_point` ``(robot) -> (3,)`` gives the gaze point.
"""

PLACO_MAPPINGS = frozenset({"position", "orientation", "frame", "gaze", "joints"})
"""The placo task kinds a task may declare in :attr:`Task.placo_mapping`."""


def missing_methods(cls: type) -> list[str]:
    """The methods of the pair ``error``/``jacobian`` a task class lacks ([] with ``compute``).

    Args:
        cls: A :class:`Task` subclass.
    """
    if getattr(cls, "compute", None) is not Task.compute:
        return []
    pair = [m for m in ("error", "jacobian") if getattr(cls, m, None) is getattr(Task, m)]
    return pair


class TaskTerm(NamedTuple):
    """A task evaluated at one configuration.

    Attributes:
        error: e(q), shape (m,).
        jacobian: ∂e/∂q, shape (m, nv).
        lower: For inequality tasks, lower bound of ``J δq − δX`` (m,);
            None for an equality task.
        upper: Upper bound of ``J δq − δX`` (m,); None for equality.
    """

    error: np.ndarray
    jacobian: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None


class Task:
    """Base class of every task plugin.

    Args:
        gain: Proportional gain in (0, 1]: ``δX = −gain · e``.
        weight: Weight (> 0) of this task among the tasks sharing its level;
            rows are scaled by ``sqrt(weight)``.
        label: Name used in reports; defaults to the plugin name.
        max_step: Largest norm of ``‖δX‖`` per step, in task units [m or rad
            per step]; None: the kind's :attr:`default_max_step`
            (0.5 task units per row unless the plugin
            sets its own); ``math.inf``: no clamp. Far or absurd targets
            otherwise ask for steps too large for the linearisation (a target
            1e300 away asks for 1e300); the clamp keeps the direction.

    Raises:
        TaskDefinitionError: gain not in (0, 1], weight not > 0 or max_step
            not > 0; or the class implements neither :meth:`compute` nor
            :meth:`error` and :meth:`jacobian`.
    """

    name: ClassVar[str] = "task"
    """Registry name of the plugin (the entry-point name)."""
    default_max_step: ClassVar[float | None] = None
    """The clamp on ``‖δX‖`` when ``max_step`` is None, in task units per step.
    None (the base class): ``DEFAULT_MAX_TASK_STEP · √m``, i.e. 0.5 task
    units per row (0.87 m for a translation, 0.87 rad for an orientation,
    2.4 rad for a 23-joint posture). A plugin may set its own, e.g. 0.1 m
    for a translation. It is loose on purpose: it bounds absurd requests (a
    target 1e300 away) without binding on ordinary reaches;
    :data:`hqp.limits.DEFAULT_MAX_JOINT_STEP` bounds the joint step itself."""
    records: ClassVar[frozenset[str]] = frozenset()
    """What a recording may read from this task (a subset of :data:`RECORDS`)."""
    placo_mapping: ClassVar[str | None] = None
    """The placo task that mirrors this one (one of :data:`PLACO_MAPPINGS`), or
    None: the placo scheme refuses the task."""
    repr_fields: ClassVar[tuple[str, ...]] = ()
    """Attributes shown by ``repr`` before gain and weight."""

    _target: Any = None
    _version: int = 0
    """Counts the changes of target, gain, weight and max_step through their setters
    (see :attr:`version`)."""
    _shared: np.ndarray | None = None
    """The settings block a native step reads (:meth:`_shared_settings`), once one asked;
    every setter of target, gain, weight, max_step (and a gaze's roll) writes into it."""

    def __init__(self, *, gain: float = 1.0, weight: float = 1.0, label: str | None = None,
                 max_step: float | None = None):
        missing = missing_methods(type(self))
        if missing:
            raise TaskDefinitionError(
                f"{type(self).__name__} implements neither compute() nor error()/jacobian(): "
                f"missing {', '.join(missing)} (or define compute(robot) -> TaskTerm)")
        self.gain = gain
        self.weight = weight
        self.label = label or self.name
        self.max_step = max_step

    # -------------------------------------------------------------- settings
    @property
    def gain(self) -> float:
        """Proportional gain in (0, 1]."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        value = float(value)
        if not (0.0 < value <= 1.0):
            raise TaskDefinitionError(
                f"{type(self).__name__}: gain must be in (0, 1], got {value!r}; "
                "a gain of 1 asks for the whole error to be removed in one step"
            )
        self._gain = value
        self._version += 1
        if self._shared is not None:
            self._shared[1] = value

    @property
    def weight(self) -> float:
        """Weight among the tasks of the same level (> 0)."""
        return self._weight

    @weight.setter
    def weight(self, value: float) -> None:
        value = float(value)
        if not (np.isfinite(value) and value > 0.0):
            raise TaskDefinitionError(f"{type(self).__name__}: weight must be finite and > 0, "
                                      f"got {value!r}")
        self._weight = value
        self._version += 1
        if self._shared is not None:
            self._shared[2] = value

    @property
    def max_step(self) -> float:
        """Largest ``‖δX‖`` per step, in task units (``inf``: no clamp)."""
        if self._max_step is not None:
            return self._max_step
        return self._kind_max_step()

    def _kind_max_step(self) -> float:
        """The kind's ``max_step`` for this task's rows (:attr:`max_step` when None is set)."""
        default = type(self).default_max_step
        return DEFAULT_MAX_TASK_STEP * math.sqrt(self.dim) if default is None else default

    @max_step.setter
    def max_step(self, value: float | None) -> None:
        if value is not None:
            value = float(value)
            if not value > 0:  # NaN fails too
                raise TaskDefinitionError(f"{type(self).__name__}: max_step must be > 0 "
                                          "(math.inf for no clamp, None for the default), "
                                          f"got {value!r}")
        self._max_step = value
        self._version += 1
        if self._shared is not None:
            self._shared[3] = math.nan if value is None else value

    # ---------------------------------------------------------------- target
    @property
    def target(self) -> Any:
        """The target (a copy), or None when unset."""
        target = self._target
        return None if target is None else getattr(target, "copy", lambda: target)()

    @target.setter
    def target(self, value: Any) -> None:
        # A plugin that does not declare check_target keeps its own target.
        if type(self).check_target is Task.check_target:
            self._target = value
            self._version += 1
        else:
            self.set_target(value)

    @property
    def dim_known(self) -> bool:
        """Whether :attr:`dim` can be read now.

        False: only after the robot's first :meth:`hqp.Robot.update` (a support
        polygon taken at the first step's configuration); a scheme then lays out
        its rows at its first step.
        """
        return True

    def set_target(self, value: Any) -> None:
        """Set the target, checked by :meth:`check_target` (and copied)."""
        self._target = self.check_target(value)
        self._version += 1
        if self._shared is not None:
            self._share_target()

    def _shared_settings(self, size: int) -> np.ndarray:
        """The task's settings as one float64 block of ``5 + size`` numbers, kept current.

        ``[state, gain, weight, max_step, extra, target...]``: state 1 when the
        target is set (0 not yet or being written, -1 the task gave the block
        up: a later target of another size); max_step NaN for the kind's
        default; extra :meth:`_settings_extra` (a gaze's roll); the
        target's ``size`` numbers: a point (3), a pose's rotation row by row
        then its translation (12; an orientation's translation 0), a
        configuration (nq). Made at the first call for a
        size and written by every setter from then on, so a native step that
        holds it reads the task's settings without a hand-over. A copy or
        pickle of the task makes its own block when asked.

        Args:
            size: The target's number count the reader expects.
        """
        block = self._shared
        if block is None or block.shape[0] != 5 + size:
            if block is not None:
                block[0] = -1.0
            max_step = self._max_step
            block = np.zeros(5 + size)
            block[1:5] = (self._gain, self._weight, math.nan if max_step is None else max_step,
                          self._settings_extra())
            self._shared = block
            # The views a target is written through: the numbers, and for a pose its
            # rotation (3, 3) and translation (3,).
            numbers = block[5:]
            self._shared_views = ((numbers, numbers[:9].reshape(3, 3), numbers[9:])
                                  if size == 12 else (numbers, None, None))
            self._share_target()
        return block

    def _settings_extra(self) -> float:
        """The kind's one extra setting in :meth:`_shared_settings`'s block (0: none).

        A kind with one (a gaze's roll) returns it here and writes
        ``self._shared[4]`` in its setter.
        """
        return 0.0

    def _give_up_shared(self) -> None:
        """Give the settings block up (state -1), for a change of the task's rows.

        The block's readers hand their steps to the pipeline from then on (which
        lays the rows out again); the next :meth:`_shared_settings` makes a new one.
        """
        block = self._shared
        if block is not None:
            block[0] = -1.0
            self._shared = None

    def _share_target(self) -> None:
        """Write the target into :attr:`_shared` (see :meth:`_shared_settings`)."""
        block, target = self._shared, self._target
        # 0 while the numbers are written: a step that reads the block then (another
        # thread's) finds no target there and hands itself to the pipeline, which
        # reads self._target, already the new one.
        block[0] = 0.0
        if target is None:
            return
        numbers, rotation, translation = self._shared_views
        if type(target) is np.ndarray:
            if rotation is not None and target.shape == (3, 3):  # an orientation's
                rotation[...] = target
                block[0] = 1.0
                return
            if target.shape == numbers.shape:
                numbers[...] = target
                block[0] = 1.0
                return
        elif rotation is not None:  # a pose (pin.SE3)
            rotation[...] = target.rotation
            translation[...] = target.translation
            block[0] = 1.0
            return
        # A target of another size than the block's (a posture of another robot).
        self._give_up_shared()

    def __getstate__(self) -> dict:
        # A copy or pickle makes its own settings block when a native step asks for one
        # (a shared block would carry one task's settings into the other's steps).
        state = self.__dict__.copy()
        state.pop("_shared", None)
        state.pop("_shared_views", None)
        return state

    @property
    def version(self) -> int:
        """A number that changes whenever the target, gain, weight or max_step is set.

        A consumer that copies these settings elsewhere (the native task rows,
        :class:`~hqp.executors.native.kinematics.NativeRows`) re-reads them only
        when the number moved; the fused step reads the task's settings block
        (:meth:`_shared_settings`) instead. A target
        edited in place (``task.target`` is a copy; the stored array is
        replaced by every setter) is not seen: set it again.
        """
        return self._version

    def check_target(self, value: Any) -> Any:
        """The target ``value`` validated and copied; a plugin with targets overrides it.

        The default refuses: the task has no target.

        Raises:
            TaskDefinitionError: The task takes no target.
        """
        raise TaskDefinitionError(f"{type(self).__name__} takes no target")

    def required_target(self) -> Any:
        """The target itself (not a copy), for :meth:`error` and friends.

        Raises:
            TargetNotSet: No target was set.
        """
        target = self._target
        if target is None:
            raise TargetNotSet(f"{self!r} has no target; call set_target(...) or "
                               "set_target_from_configuration(robot, q)")
        return target

    def set_target_from_configuration(self, robot: Robot, q: np.ndarray) -> None:  # noqa: B027
        """Make the task's error zero at ``q`` (override where it makes sense)."""

    # -------------------------------------------------------------- contract
    @property
    def dim(self) -> int:
        """Number of task rows m (a plugin sets it, as a class attribute or a property)."""
        raise TaskDefinitionError(f"{type(self).__name__} does not say its number of rows: "
                                  "set the class attribute dim (or a dim property)")

    def bind(self, robot: Robot) -> None:  # noqa: B027 - optional hook, no-op by default
        """Resolve names (frames, joints) against ``robot``; called once by a scheme.

        Raise :class:`hqp.errors.FrameNotFound` (or another HqpError) for names
        the robot lacks, so a bad task fails when the scheme is built, not mid-run.
        """

    def error(self, robot: Robot) -> np.ndarray:
        """The error ``e(q)`` (m,) at the robot's last :meth:`Robot.update`.

        Read kinematics with ``robot.frame_placement(frame_id)`` (or
        ``robot.data``); never run forward kinematics here.
        """
        raise TaskDefinitionError(f"{type(self).__name__} implements compute(), not error(); "
                                  "read compute(robot).error")

    def jacobian(self, robot: Robot) -> np.ndarray:
        """The Jacobian ``∂e/∂q`` (m, nv) at the robot's last :meth:`Robot.update`.

        Read it with ``robot.frame_jacobian(frame_id)`` (or ``robot.data``).
        """
        raise TaskDefinitionError(f"{type(self).__name__} implements compute(), not "
                                  "jacobian(); read compute(robot).jacobian")

    def bounds(self, robot: Robot) -> tuple[np.ndarray, np.ndarray] | None:
        """For an inequality task, ``(lower, upper)`` (m,) on ``J δq − δX``; None otherwise."""
        return None

    def compute(self, robot: Robot) -> TaskTerm:
        """Error, Jacobian and bounds at the robot's last :meth:`Robot.update`.

        The default assembles :meth:`error`, :meth:`jacobian` and
        :meth:`bounds`; a plugin whose error and Jacobian share work may
        implement this one method instead.
        """
        bounds = self.bounds(robot)
        lower, upper = (None, None) if bounds is None else bounds
        return TaskTerm(self.error(robot), self.jacobian(robot), lower, upper)

    @classmethod
    def example(cls, robot: Robot, rng: np.random.Generator) -> Task | None:
        """An instance on ``robot`` with a random target, for the contract tests.

        The contract test suite builds every registered task through this
        hook (shapes, finite values, Jacobian against finite differences,
        zero error at the target). The default builds ``cls(frame)`` when
        the constructor takes a ``frame`` (the robot's ``right_hand`` or last
        frame), else ``cls()``, and sets the target of a random configuration
        (:meth:`set_target_from_configuration`); override it when the task
        needs more. None makes the contract test fail, saying so.
        """
        params = inspect.signature(cls.__init__).parameters
        names = robot.frame_names
        frame = "right_hand" if "right_hand" in names else names[-1]
        task = cls(frame) if "frame" in params else cls()
        if cls.check_target is not Task.check_target:
            task.bind(robot)
            task.set_target_from_configuration(robot, robot.random_configuration(rng))
        return task

    @property
    def is_inequality(self) -> bool:
        """True for an inequality task (one that implements :meth:`bounds`)."""
        return type(self).bounds is not Task.bounds

    # ------------------------------------------------------------- helpers
    def desired_step(self, error: np.ndarray) -> np.ndarray:
        """``δX = −gain · e`` (m,), its norm clamped to ``max_step`` (direction kept)."""
        dx = -self._gain * error
        clamp_norm(dx, self.max_step)
        return dx

    def compute_into(self, robot: Robot, error: np.ndarray,
                     jacobian: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """:meth:`compute`, written into the caller's arrays (the step loop's).

        Schemes call this on every task at every step, with ``error`` (m,) and
        ``jacobian`` (m, nv) views of their stacked level buffers.

        Returns:
            ``(lower, upper)`` as in :class:`TaskTerm` (None, None for an
            equality task).

        Raises:
            ShapeError: The task returned arrays of the wrong shape.
        """
        e, J, lower, upper = self.compute(robot)
        if np.shape(e) != error.shape or np.shape(J) != jacobian.shape:
            self.evaluate(robot)  # raises ShapeError with the details
        error[:] = e
        jacobian[:] = J
        return lower, upper

    def evaluate(self, robot: Robot) -> TaskTerm:
        """:meth:`compute` plus a check of shapes and finiteness."""
        term = self.compute(robot)
        m, nv = self.dim, robot.nv
        e = np.asarray(term.error)
        J = np.asarray(term.jacobian)
        if e.shape != (m,) or J.shape != (m, nv):
            raise ShapeError(f"{self!r} returned error {e.shape} and Jacobian {J.shape}; "
                             f"expected ({m},) and ({m}, {nv})")
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(J))):
            raise NonFiniteError(f"{self!r} returned a non-finite error or Jacobian")
        return term

    def _params(self) -> str:
        parts = []
        for field in self.repr_fields:
            value = getattr(self, field, None)
            if isinstance(value, np.ndarray):
                value = value.tolist()
            parts.append(f"{field}={value!r}")
        return ", ".join(parts)

    def __repr__(self) -> str:
        extra = self._params()
        extra = f"{extra}, " if extra else ""
        return (f"{type(self).__name__}({extra}gain={self._gain:g}, weight={self._weight:g}"
                + (f", label={self.label!r}" if self.label != self.name else "") + ")")


DEFAULT_MAX_TASK_STEP = 0.5
"""Default clamp on a task's ``‖δX‖`` per step and per row [task units: m or
rad]: ``‖δX‖ ≤ 0.5 √m`` for a task of m rows (:attr:`Task.default_max_step`)."""


def clamp_norm(dx: np.ndarray, max_norm: float) -> None:
    """Scale ``dx`` in place so that ``‖dx‖ ≤ max_norm``, keeping its direction.

    Safe for entries up to the float range (the norm is taken after scaling
    by the largest entry, so 1e300 does not overflow to inf).
    """
    if max_norm == np.inf or dx.size == 0:
        return
    big = float(np.max(np.abs(dx)))
    if big == 0.0 or big * math.sqrt(dx.size) <= max_norm:
        return
    norm = big * float(np.linalg.norm(dx / big))
    if norm > max_norm:
        dx *= max_norm / norm


def as_vector(value, size: int, what: str, owner: str) -> np.ndarray:
    """Validate a finite vector of a given size (a copy), for task setters."""
    arr = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else None
    if arr is None or arr.shape != (size,):
        shape = np.shape(value)
        raise ShapeError(f"{owner}: {what} has shape {shape}, expected ({size},)")
    if not _all_finite(arr):
        raise NonFiniteError(f"{owner}: {what} has non-finite entries: {arr}")
    return arr


def _all_finite(arr: np.ndarray) -> bool:
    """Whether every entry of the float64 vector ``arr`` is finite.

    A finite sum of the entries says so at once (a NaN or an infinity makes it
    NaN or infinite); one that is not is NaN, ±inf or an overflow of the sum,
    which the entries then tell apart. Python's float sum overflows silently,
    where numpy's ``dot`` or ``sum`` would warn; numpy's reductions,
    ``np.isfinite(arr).all()``, cost several µs per call.
    """
    numbers = arr.tolist()
    return math.isfinite(sum(numbers)) or all(map(math.isfinite, numbers))


def as_rotation(value, what: str, owner: str) -> np.ndarray:
    """Validate a rotation matrix (a copy); accepts a (3, 3) array or a pin.SE3."""
    rot = getattr(value, "rotation", value)
    arr = np.array(rot, dtype=float, order="C")
    if arr.shape != (3, 3):
        raise ShapeError(f"{owner}: {what} has shape {arr.shape}, expected a (3, 3) rotation")
    if not _all_finite(arr.reshape(9)):
        raise NonFiniteError(f"{owner}: {what} has non-finite entries")
    # |RᵀR − I| and det R on the nine numbers (numpy's reductions and det cost tens of µs
    # per call on 3 × 3)
    (a, b, c), (d, e, f), (g, h, i) = arr.tolist()
    err = max(abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0),
              abs(c * c + f * f + i * i - 1.0), abs(a * b + d * e + g * h),
              abs(a * c + d * f + g * i), abs(b * c + e * f + h * i))
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if not (err <= 1e-6) or det < 0:
        raise TaskDefinitionError(
            f"{owner}: {what} is not a rotation (|RᵀR − I| = {err:.1e}, det = "
            f"{det:.3f}); re-orthonormalise it, e.g. with "
            "scipy.spatial.transform.Rotation.from_matrix(R).as_matrix()"
        )
    return arr
