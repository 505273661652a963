"""Scheme base class: a robot and a stack → one step δq with per-level reports.

A scheme is configuration plus one warm-start value. :meth:`Scheme.step`
assembles the step's :class:`~hqp.StepProblem` at ``q`` and hands it to
:meth:`Scheme.solve`, a function of the problem and an explicit warm start;
the result carries both the problem and the next warm start.
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Callable, Mapping
from typing import ClassVar

import numpy as np
import pinocchio as pin

from hqp.assemble import assemble, layout_of
from hqp.concurrency import exclusive_step
from hqp.errors import InvalidInputError, NoDegreesOfFreedomError, NonFiniteError, ShapeError
from hqp.executors import check_executor
from hqp.executors.constants import UNIT_NORM_TOLERANCE
from hqp.filtering import NO_FILTER, Filter, metric_root_inverse
from hqp.holding import (
    HOLD_ITERATIONS,
    HOLD_MIN_STEP,
    degraded,
    describe,
    held_tasks,
    hold,
)
from hqp.limits import (
    DEFAULT_LIMIT_GAIN,
    DEFAULT_MAX_JOINT_STEP,
    FLOAT64,
    SANE_CONFIGURATION,
    StepBounds,
    check_sane_configuration,
)
from hqp.problem import StepBoundsAt, StepProblem, StepResult
from hqp.robot import MetricSpec, Robot, resolve_metric
from hqp.stack import Stack
from hqp.timing import StepTimer

LINEARITY_RATIO = 1.0
"""Default ρ of the predicted-vs-achieved check (:meth:`Scheme.step`, hqp scheme).

A trust-region acceptance test: after a step, each equality task the step is
meant to bring closer to its target (predicted decrease ``‖e‖ − ‖e + J δq‖``
above :data:`LINEARITY_FLOOR`) is evaluated at ``q ⊕ δq``; when its achieved
decrease ``‖e‖ − ‖e(q ⊕ δq)‖`` is below ``(1 − ρ)`` of the predicted one, the
step left the region where the linearisation holds and δX of the levels below
is scaled down. With the default ρ = 1 the test is "no task the step should
bring closer ends it farther from its target" (it catches a reach from rest
whose unchecked step moves the hand from 9.3 to 9.8 cm of its target); ρ < 1
asks more: ``‖e(q ⊕ δq)‖ ≤ (1 − (1 − ρ) g) ‖e(q)‖`` for a task reached
exactly (``J δq = −g e``). Tasks the higher levels push away (a posture under
a reach) and inequality tasks are not checked.

Why not ρ = 0.5 by default: near convergence, the second-order drift a met
task gets from the levels below (Talos' feet under a hand reach, a manikin
hand under a turning gaze) keeps failing the stricter test, the levels below
are halved step after step and stall (Talos' hand 6 cm from its target after
40 steps instead of converging). Only the levels below are scaled: halving the
failing level too leaves the manikin's hand 0.2 mm off after 20 steps.
"""

LINEARITY_FLOOR = 1e-6
"""Predicted decrease [task units: m, rad] below which a task is not checked:
it is at its target already, and the drift lower levels give it is corrected
by the next step."""

LINEARITY_SHARE = 0.01
"""Predicted decrease, as a share of the task's error, below which the task is
not checked: a task held off its target (by a joint limit, by a higher level)
is asked for almost nothing, and the second-order drift of its steady state
would otherwise fail the test at every step (an out-of-reach hand under its
gaze: the hand level halved to 1/16 at every step)."""

LINEARITY_TRIES = 4
"""Halvings of δX at most per step (down to 1/16) by the predicted-vs-achieved check.

A halving that removes less than half the failing task's shortfall (the amount
its achieved error decrease falls short of the test) is followed by one solve
with the levels below at rest, not counted here; when the task still fails
there, the check gives up at once: no halving below can help (an arm at the
edge of its workspace, its own step overshooting). On Talos reaching out of
reach this cuts such a step from 4 re-solves and 5 evaluations to 2 and 3.
When every task agrees at rest, one more halving is tried, and if it does not
agree either, the step at rest is taken (an agreeing step, one re-solve after
the rest, where halving on to 1/16 took up to three and often still
disagreed)."""

LINEARITY_MIN_STEP = 0.1
"""Steps whose largest joint step ``max |δq_i|`` is at most this [rad] skip the
predicted-vs-achieved check (a cost choice).

The check costs about 85 µs per step on the manikin (hqp's median step 73 →
158 µs in ``python -m hqp_benchmarks speed --quick``: two kinematics updates,
an integration and a task evaluation in Python), so it runs only on the large
steps, where the linearisation fails: a reach from rest (‖δq‖ ≈ 1 rad on the
first step of the reach that moved the hand 9.3 → 9.8 cm); tracking steps of a
few 0.01 rad skip it, and so does every step of a scheme whose per-joint trust
region (``max_joint_step``) is at most this: the user has bounded the
linearisation already (on the standing Talos with ``max_joint_step=0.05`` the
check, gated on ``‖δq‖`` over 38 joints, ran on every step, re-solved half of
them and tripled the step time, 3.6 → 10.6 ms). Set
:attr:`Scheme.linearity_min_step` to 0 to check every step."""

NullSpaceTerm = Callable[[Robot, np.ndarray], np.ndarray]
"""``z = term(robot, q)`` (nv,): a joint-space vector projected into the null
space of every task (see :mod:`hqp.limits`)."""


class LimitExcess(Mapping):
    """Joint name → how far a step leaves the step bounds [rad], joints that do only.

    What the analytic schemes report in ``result.extras["limit_excess"]``
    (they take no hard bounds); computed on first access.
    """

    def __init__(self, bounds, q: np.ndarray, dq: np.ndarray, dq_prev, names):
        self._args = (bounds, q, dq, dq_prev, names)
        self._values: dict[str, float] | None = None

    def _computed(self) -> dict[str, float]:
        if self._values is None:
            bounds, q, dq, dq_prev, names = self._args
            excess = bounds.excess(q, dq, dq_prev)
            self._values = {names[j]: float(excess[j]) for j in np.flatnonzero(excess > 1e-12)}
        return self._values

    def __getitem__(self, name: str) -> float:
        return self._computed()[name]

    def __iter__(self):
        return iter(self._computed())

    def __len__(self) -> int:
        return len(self._computed())

    def __repr__(self) -> str:
        return f"LimitExcess({self._computed()!r})"


class Scheme(abc.ABC):
    """Turns a :class:`~hqp.Stack` into a joint displacement at each step.

    Subclasses implement :meth:`solve` on the assembled problem. The object
    holds only its configuration and :attr:`warm`, the warm start the next
    :meth:`step` begins from (``None`` for schemes without one); use one
    scheme per control loop.

    Args:
        robot: The robot (None for a scheme used on matrices only, through
            :func:`hqp.solve_levels`).
        stack: The priority levels (a :class:`Stack`, or anything
            ``Stack(...)`` accepts); None with ``robot=None``.
        W: Joint-space metric: None/"identity", "inertia" (M(q) each step),
            joint weights (nv,) or a symmetric positive-definite (nv, nv).
        filter: Default filter for levels that set none.
        null_space: Optional null-space term ``(robot, q) -> z``.
        executor: ``"native"`` (default, the C++ core) or ``"reference"``
            (numpy, the check); schemes without executors ignore it.

    Step limits. Every scheme on a robot holds :attr:`step_bounds`, the
    joint step bounds of :class:`hqp.StepBounds` (position, speed with
    ``dt``, acceleration with ``a_max``, the trust region
    ``max_joint_step``). The hqp scheme solves under them. The analytic
    schemes (global, stack) take no hard bounds: :meth:`step` keeps their
    δq and reports how far it leaves the bounds in
    ``result.extras["limit_excess"]`` ({joint name: excess [rad]}, only the
    joints that exceed), except for the trust region, which they honour by
    scaling δX level by level, the lowest priority first (z, then level k,
    …): their step is linear in (δX, z), so ``max |δq_j| ≤ max_joint_step``
    exactly. When it binds, ``result.extras["trust_region_scale"]`` holds the
    factor of each level and of z, and ``result.problem.dx`` is the scaled
    request that was solved. Change the limits with :meth:`set_step_limits`.

    Steps inside the linearisation. With :attr:`linearity_ratio` ρ set (the
    hqp scheme: :data:`LINEARITY_RATIO`), :meth:`step` evaluates the tasks at
    the candidate ``q ⊕ δq`` (one kinematics update, then one back at ``q``)
    and compares each equality task's achieved error decrease with the
    predicted one (from ``J δq``), on the steps with ``max |δq_i| >``
    :attr:`linearity_min_step` (0.1 rad; the check costs ~85 µs,
    :data:`LINEARITY_MIN_STEP`). When a task achieves less than ``1 − ρ`` of
    its predicted decrease (:data:`LINEARITY_RATIO`), the δX of every level
    below its level is halved (their motion in its null space is what its
    linearisation misses; its own δX only when it is the lowest level), and
    the step solved again, at most :data:`LINEARITY_TRIES` times: a trust
    region on the task error; the levels above keep their full δX. When a
    halving removes less than half the task's shortfall, the levels below
    are tried at rest (scale 0) once, and the check gives up there if the
    task still disagrees: no halving below could help; if every task agrees
    at rest, one more halving is tried, and the step at rest is taken when
    that one does not agree either. Then
    ``result.extras["linearity_scale"]`` holds each level's factor and
    ``result.problem.dx`` is the scaled request. A task reached exactly
    ends no checked step farther from its target (ρ = 1; closer by a share
    for ρ < 1, :data:`LINEARITY_RATIO`).

    What is met stays met. With :attr:`hold` (the hqp scheme's default),
    :meth:`step` then holds the tasks that were met before the step and that
    the step kept met to first order (:mod:`hqp.holding`): a Newton
    projection at ``q ⊕ δq`` restores them to within
    :data:`hqp.executors.constants.HOLD_TOLERANCE` under the same step
    bounds, and ``result.dq`` becomes the whole displacement (the step
    before it is ``result.extras["step_dq"]``, the report
    ``result.extras["hold"]``, a :class:`hqp.holding.HoldReport`). A held
    task it cannot restore is named in ``result.status`` (``"degraded: not
    held: ..."``). :attr:`time_budget` caps the re-solves and projections
    by wall time (``"degraded: budget; ..."``).

    Attributes:
        warm: The warm-start value of the next step.
        dq_prev: The previous step's δq (nv,), or None (the next step is a
            first step); the acceleration bound of the next step starts
            from it. Set it to None to start a new movement.
        step_bounds: The :class:`hqp.StepBounds` of every step, or None.
        timer: Set to a :class:`hqp.StepTimer` to time each step's phases.
    """

    name: ClassVar[str] = ""
    takes_bounds: ClassVar[bool] = False
    """Whether :meth:`solve` honours joint step bounds (``problem.lower/upper``)."""
    takes_null_space: ClassVar[bool] = True
    """Whether :meth:`solve` adds a null-space vector (``problem.z``)."""
    linear_in_dx: ClassVar[bool] = False
    """Whether the step of a problem without bounds is linear in (δX, z): then
    :meth:`step` honours the trust region by scaling δX (class docstring)."""
    linearity_ratio: float | None = None
    """ρ of the predicted-vs-achieved check (:data:`LINEARITY_RATIO`), or None
    for none (the default of the analytic schemes; hqp's is 0.5)."""
    linearity_min_step: float = LINEARITY_MIN_STEP
    """Steps with ``‖δq‖`` at most this [rad] skip the check (:data:`LINEARITY_MIN_STEP`)."""
    linearity_tries: int = LINEARITY_TRIES
    """Re-solves of the predicted-vs-achieved check per step at most (:data:`LINEARITY_TRIES`)."""
    hold: bool = False
    """Whether :meth:`step` holds the tasks it kept met (:mod:`hqp.holding`); the
    hqp scheme's default is True, the analytic schemes' False."""
    hold_iterations: int = HOLD_ITERATIONS
    """Newton projections of the holding per step at most (:data:`hqp.holding.HOLD_ITERATIONS`)."""
    time_budget: float | None = None
    """Wall time [s] after which a step starts no more re-solve (linearity check)
    nor projection (holding): it returns the best step found so far, with
    ``status`` ``"degraded: budget ..."`` when that left something undone; None:
    no wall-time cap (the re-solves and projections are capped by count:
    :attr:`linearity_tries`, :attr:`hold_iterations`)."""

    def __init__(self, robot: Robot | None, stack=None, *, W: MetricSpec = None,
                 filter: Filter | None = None, null_space: NullSpaceTerm | None = None,
                 executor: str = "native"):
        if robot is not None and not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be an hqp.Robot, got {type(robot).__name__}; "
                                    "use hqp.Robot.from_urdf(path) or hqp.human.manikin()")
        if robot is not None and robot.nv == 0:  # a model changed behind the robot's back
            raise NoDegreesOfFreedomError("a scheme needs a robot with at least one degree of "
                                          "freedom; this one has nv = 0")
        if robot is not None and stack is None:
            raise InvalidInputError("a scheme on a robot needs a stack of tasks")
        self._robot = robot
        self._stack = None if robot is None else (
            stack if isinstance(stack, Stack) else Stack(stack))
        if filter is not None and not isinstance(filter, Filter):
            raise InvalidInputError(f"filter must be an hqp.Filter, got {type(filter).__name__}")
        self.default_filter = filter or NO_FILTER
        self._inertia = isinstance(W, str) and W == "inertia"
        self._W: np.ndarray | None = None
        self._S: np.ndarray | None = None
        if not self._inertia and robot is not None:
            self._W = resolve_metric(W, robot.nv)
            self._S = metric_root_inverse(self._W, robot.nv)
        elif self._inertia and robot is None:
            raise InvalidInputError("W='inertia' needs a robot; pass the matrix itself")
        if null_space is not None and not callable(null_space):
            raise InvalidInputError("null_space must be a callable (robot, q) -> z")
        self.null_space = null_space
        self.executor = check_executor(executor)
        self.warm: object = None
        self.dq_prev = None
        self.step_bounds: StepBounds | None = None
        if robot is not None:
            self.step_bounds = StepBounds(robot)
        self.timer: StepTimer | None = None
        self._left_at: tuple[int, np.ndarray] | None = None  # (update count, q) a hold left
        # update count at which the linearity check left the robot at its candidate
        self._candidate_at: int | None = None
        self._layout = None  # where levels and tasks sit in the stacked arrays
        if robot is not None:
            for task in self.stack.tasks:
                task.bind(robot)
            if all(getattr(t, "dim_known", True) for t in self.stack.tasks):
                self._layout = layout_of(robot, self.stack, self.default_filter)

    @property
    def robot(self) -> Robot | None:
        """The robot the scheme steps (None: a scheme on matrices); fixed when built."""
        return self._robot

    @robot.setter
    def robot(self, value) -> None:
        _refuse_replacing("robot", value)

    @property
    def stack(self) -> Stack | None:
        """The stack of tasks the scheme steps (None without a robot); fixed when built."""
        return self._stack

    @stack.setter
    def stack(self, value) -> None:
        _refuse_replacing("stack", value)

    @property
    def dq_prev(self) -> np.ndarray | None:
        """The previous step's δq (nv,), or None: the acceleration bound starts from it.

        Set it to None to start a new movement, or to a step (nv,) of your
        own (a copy is kept).

        Raises:
            ShapeError: A value that is not a vector of nv floats (the
                previous value is kept).
            NonFiniteError: A value with NaN or inf entries.
        """
        return self._dq_prev

    @dq_prev.setter
    def dq_prev(self, value) -> None:
        if value is None:
            self._dq_prev = None
            return
        nv = None if self.robot is None else self.robot.nv
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ShapeError(f"dq_prev must be None or an array of {nv or 'nv'} floats, got "
                             f"{type(value).__name__}") from None
        if arr.ndim != 1 or (nv is not None and arr.shape != (nv,)):
            raise ShapeError(f"dq_prev has shape {arr.shape}, expected ({nv or 'nv'},) (one "
                             "entry per velocity coordinate), or None for a first step")
        if not math.isfinite(float(arr @ arr)):
            raise NonFiniteError(f"dq_prev has non-finite entries at "
                                 f"{np.flatnonzero(~np.isfinite(arr)).tolist()}")
        self._dq_prev = arr

    def set_step_limits(self, *, limit_gain: float = DEFAULT_LIMIT_GAIN,
                        dt: float | None = None, v_max=None, a_max=None,
                        max_joint_step: float | None = DEFAULT_MAX_JOINT_STEP,
                        position_limits: bool = True, max_base_step=None) -> None:
        """Set the joint step bounds (see :class:`hqp.StepBounds` for the arguments).

        The hqp scheme solves under them; the analytic schemes report their
        excess and honour the trust region (class docstring).
        """
        if self.robot is None:
            raise InvalidInputError("step limits need a robot; this scheme was built for "
                                    "matrices")
        self.step_bounds = StepBounds(self.robot, limit_gain, dt, v_max=v_max, a_max=a_max,
                                      max_joint_step=max_joint_step,
                                      position_limits=position_limits,
                                      max_base_step=max_base_step)

    # ------------------------------------------------------------ the step
    def metric(self, q: np.ndarray) -> np.ndarray | None:
        """The metric W at ``q`` (None for the identity)."""
        if self._inertia:
            return self.robot.mass_matrix(q)
        return self._W

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Joint step bounds ``(lower, upper)`` at ``q``; none by default."""
        return None, None

    @exclusive_step
    def problem(self, q: np.ndarray) -> StepProblem:
        """Assemble the step's problem at ``q`` (updates the robot's kinematics).

        Raises:
            ConfigurationError, NonFiniteError: ``q`` is malformed.
            ShapeError, NonFiniteError: A task misbehaved (it is named).
        """
        q = self._checked(q)
        self.robot._update_checked(q)
        return self._assemble(q, *self.bounds(q), self._null_space_term(q))

    def _checked(self, q: np.ndarray) -> np.ndarray:
        if self.robot is None:
            raise InvalidInputError(f"this {self.name!r} scheme was built for matrices (no "
                                    "robot); call solve(problem) or build it with a robot")
        robot = self.robot
        if (type(q) is np.ndarray and q.dtype is FLOAT64 and q.shape == (robot.nq,)
                and float(q.dot(q)) <= SANE_CONFIGURATION * SANE_CONFIGURATION
                and (not robot._quaternions and not robot._complexes or _unit_norms(q, robot))):
            # What the two checks below accept, in one dot product and the unit-norm
            # tests: the robot's length, every entry finite and |q_j| ≤ ‖q‖ sane.
            return q
        try:
            arr = robot.check_configuration(q)
        except NonFiniteError:
            check_sane_configuration(self.robot, np.asarray(q, dtype=float))  # names the joint
            raise
        check_sane_configuration(self.robot, arr)
        return arr

    def _assemble(self, q, lower, upper, z) -> StepProblem:
        if self._inertia:
            W = self.robot.mass_matrix(q)
            S = metric_root_inverse(W, self.robot.nv)
        else:
            W, S = self._W, self._S
        layout = self._layout
        if layout is None and self.robot is not None:
            # a task's rows were unknown until the robot's first update (com_support)
            layout = self._layout = layout_of(self.robot, self.stack, self.default_filter)
        elif layout is not None and tuple(t.dim for t in layout.tasks) != layout.dims:
            # a task's row count changed (self_collision): keep the new layout
            layout = self._layout = layout_of(self.robot, self.stack, self.default_filter)
        return assemble(self.robot, self.stack, default_filter=self.default_filter, metric=W,
                        metric_factor=S, lower=lower, upper=upper, z=z, q=q,
                        layout=layout)

    def _null_space_term(self, q: np.ndarray) -> np.ndarray | None:
        if self.null_space is None:
            return None
        z = np.asarray(self.null_space(self.robot, q), dtype=float)
        if z.shape != (self.robot.nv,):
            raise ShapeError(f"null_space term returned shape {z.shape}, "
                             f"expected ({self.robot.nv},)")
        if not math.isfinite(float(z @ z)):
            raise NonFiniteError(f"null_space term returned non-finite entries at "
                                 f"{np.flatnonzero(~np.isfinite(z)).tolist()}")
        return z

    @exclusive_step  # one thread at a time: scheme, robot, tasks (hqp.concurrency)
    def step(self, q: np.ndarray) -> StepResult:
        """Compute one step δq at configuration ``q``, and keep its warm start.

        ``q``, the tasks and the stack are not modified; :attr:`warm` becomes
        the result's. The robot's kinematic cache is refreshed for ``q``; after
        a step that held tasks (:attr:`hold`) it is left at the held
        configuration ``q ⊕ result.dq`` instead, where the check of the hold
        evaluated the tasks: a next step from exactly there (the caller's
        ``robot.integrate(q, result.dq)``) reuses that update and its
        per-update caches (collision distances) rather than computing them again.

        Args:
            q: Configuration (nq,).

        Returns:
            The step result; ``result.dq`` is finite and ``result.problem`` is
            what was solved.

        Raises:
            ConfigurationError, NonFiniteError: ``q`` is malformed.
            ConcurrentUseError: The scheme, its robot, a task or its back-end
                instance is in use in another thread (one scheme per thread,
                each on its own robot: ``robot.copy()``).
            HqpError: A task or the solver failed (see the subclass).
        """
        return self._step_checked(self._checked(q))

    def _step_checked(self, q: np.ndarray) -> StepResult:
        """:meth:`step` at the checked ``q`` (guards held by the caller): fused or pipeline."""
        fused = self._fused_step()
        if fused is not None:
            result = fused.step(self, q)
            if result is not None:
                return result
        return self._pipeline_step(q)

    def _pipeline_step(self, q: np.ndarray) -> StepResult:
        """:meth:`step` by the Python pipeline at the checked ``q`` (guards held by the caller)."""
        timer = self.timer
        deadline = (None if self.time_budget is None
                    else time.perf_counter() + float(self.time_budget))
        if timer is None:
            self._refresh(q)
            lower, upper = self.bounds(q)
            problem = self._assemble(q, lower, upper, self._null_space_term(q))
            result = self._solve_step(problem, self.warm)
        else:
            t0 = time.perf_counter_ns()
            self._refresh(q)
            t1 = time.perf_counter_ns()
            lower, upper = self.bounds(q)
            z = self._null_space_term(q)
            t2 = time.perf_counter_ns()
            problem = self._assemble(q, lower, upper, z)
            t3 = time.perf_counter_ns()
            result = self._solve_step(problem, self.warm)
            t4 = time.perf_counter_ns()
            qp_ns = int(sum(lv.solve_time for lv in result.levels) * 1e9)
            timer.add("kinematics", t1 - t0)
            timer.add("limits", t2 - t1)
            timer.add("assemble", t3 - t2)
            timer.add("solve", t4 - t3 - qp_ns)
            timer.add("qp", qp_ns)
            timer.steps += 1
        if not self.takes_bounds and self.step_bounds is not None:
            result = self._limit_analytic(q, problem, result)
        if (self.linearity_ratio is not None
                and float(np.max(np.abs(result.dq), initial=0.0)) > self.linearity_min_step):
            t0 = time.perf_counter_ns()
            result = self._linearity_checked(q, result, deadline, keep_candidate=self.hold)
            if timer is not None:
                timer.add("linearity", time.perf_counter_ns() - t0)
        if self.hold:
            t0 = time.perf_counter_ns()
            result = self._held(q, result, deadline)
            if timer is not None:
                timer.add("hold", time.perf_counter_ns() - t0)
        dq = result.dq
        if not math.isfinite(float(dq @ dq)) and not np.all(np.isfinite(dq)):
            # A scheme never returns NaN: this is a bug, say so loudly.
            raise NonFiniteError(f"scheme {self.name!r} produced a non-finite dq; "
                                 "please report this with the configuration")
        result.scheme = self.name
        if self.takes_bounds and self.step_bounds is not None:
            # Which rule set each active bound, computed only if a report asks.
            result.step_bounds = StepBoundsAt(self.step_bounds, q, self.dq_prev)
        result.q_next = pin.integrate(self.robot.model, q, dq)  # q checked, dq finite (nv,)
        self.warm = result.warm
        self._dq_prev = dq  # finite and (nv,): the setter's checks are for user input
        return result

    def _fused_step(self):
        """The scheme's fused native step when this step may take it, else None.

        None here: the pipeline below runs (the hqp scheme's override,
        :mod:`hqp.executors.native.step`).
        """
        return None

    def _trust_region_scales(self, problem: StepProblem, mask: np.ndarray,
                             limit: float | np.ndarray) -> list[float]:
        """Per-level factors on δX (and last, on z) that bring ``max |δq_j| / limit_j`` to 1.

        ``limit`` is one value, or one per masked coordinate (``mask.sum()``,).

        The analytic step is linear in (δX_1, …, δX_k, z): ``δq = Σ c_i``,
        each level's contribution ``c_i`` the step of the problem with every
        other δX (and z) zeroed. The lowest priority gives way first: from z
        up to level 1, each contribution is kept whole while the sum of it
        and the ones above stays within ``limit``, scaled to meet the limit
        when it does not, and zeroed when the levels above already reach it.
        """
        k = len(problem.offsets) - 1
        parts = []
        for i in range(k):
            dx = np.zeros_like(problem.dx)
            a, b = problem.offsets[i], problem.offsets[i + 1]
            dx[a:b] = problem.dx[a:b]
            parts.append(self.solve(problem._replace(dx=dx, z=None), None).dq[mask] / limit)
        if problem.z is not None:
            zero = np.zeros_like(problem.dx)
            parts.append(self.solve(problem._replace(dx=zero), None).dq[mask] / limit)
        else:
            parts.append(np.zeros(int(mask.sum())))
        limit = 1.0  # the parts are in units of their coordinate's limit
        scales = [1.0] * (k + 1)
        above = np.zeros_like(parts[0])
        kept = k + 1  # levels [0, kept) kept whole so far
        for i in range(k + 1):  # the largest prefix of levels that fits
            if float(np.max(np.abs(above + parts[i]))) > limit:
                kept = i
                break
            above = above + parts[i]
        if kept <= k:
            c = parts[kept]
            # Largest t in [0, 1] with |above_j + t c_j| ≤ limit for every j
            # (|above_j| ≤ limit: t = 0 fits).
            t = 1.0
            for a_j, c_j in zip(above, c, strict=True):
                if c_j > 0:
                    t = min(t, (limit - a_j) / c_j)
                elif c_j < 0:
                    t = min(t, (-limit - a_j) / c_j)
            scales[kept] = max(0.0, t) * (1.0 - 1e-12)
            for i in range(kept + 1, k + 1):
                scales[i] = 0.0
        return scales

    def _limit_analytic(self, q: np.ndarray, problem: StepProblem,
                        result: StepResult) -> StepResult:
        """The trust region by scaling δX, and the excess over the step bounds."""
        b = _checked_bounds(self.step_bounds, self.robot)
        mask = np.isfinite(b.trust_max)  # every joint kind's tangent coordinates (StepBounds)
        if mask.any() and self.linear_in_dx:
            dq = result.dq
            limit = b.trust_max[mask]
            # |δq_j| ≤ ‖δq‖: one dot product settles the usual case.
            if (float(dq @ dq) > float(limit.min()) ** 2
                    and np.any(np.abs(dq[mask]) > limit)):
                scales = self._trust_region_scales(problem, mask, limit)
                dx = problem.dx.copy()
                for i, t in enumerate(scales[:-1]):
                    dx[problem.offsets[i]:problem.offsets[i + 1]] *= t
                z = None if problem.z is None else problem.z * scales[-1]
                result = self.solve(problem._replace(dx=dx, z=z), self.warm)
                result.extras["trust_region_scale"] = tuple(scales)
        # Computed when read: most control loops never look at it.
        result.extras["limit_excess"] = LimitExcess(b, q, result.dq, self.dq_prev,
                                                    problem.joint_names)
        return result

    def _disagreeing_level(self, q: np.ndarray, result: StepResult,
                           tasks) -> tuple[int, int, float] | None:
        """The first task of the highest level whose achieved error change disagrees, or None.

        Updates the robot's kinematics at ``q ⊕ δq`` (the caller restores it).

        Returns:
            ``(level, task, shortfall)``: the task's level and index in ``tasks``,
            and how far its achieved decrease falls short of ``(1 − ρ)`` of the
            predicted one [task units] (inf when its error is not finite); None
            when every checked task agrees.
        """
        problem, dq = result.problem, result.dq
        robot = self.robot
        m = problem.errors.shape[0]
        robot._update_checked(robot.integrate(q, dq))
        e1 = np.empty(m)
        predicted = problem.J @ dq
        rho = self.linearity_ratio
        for index, (task, rows) in enumerate(zip(tasks, problem.tasks, strict=True)):
            if task.is_inequality:
                # Not evaluated: its δX shifts a bound and the bound's own rows keep it;
                # the holding evaluates the met ones at the step's end (self_collision:
                # a full evaluation per candidate, most of a whole-body check's cost).
                continue
            a, b = rows.start, rows.stop
            if task.dim != b - a:
                continue  # its rows changed at q ⊕ δq: no like for like
            task.compute_into(robot, e1[a:b], np.empty((b - a, robot.nv)))
            scale = 1.0 if task.weight == 1.0 else 1.0 / math.sqrt(task.weight)
            pred = predicted[a:b] * scale  # J is scaled by sqrt(weight), errors are not
            if not np.all(np.isfinite(e1[a:b])):
                return rows.level, index, math.inf
            e0 = problem.errors[a:b]
            # math.hypot scales internally: a 1e300 error does not overflow to inf
            before = math.hypot(*e0)
            predicted_decrease = before - math.hypot(*(e0 + pred))
            # Only tasks the step is meant to bring closer (a lower level that the
            # higher ones push away is not the linearisation's fault), and not
            # those already at their target.
            if predicted_decrease <= LINEARITY_FLOOR + LINEARITY_SHARE * before:
                continue
            achieved_decrease = before - math.hypot(*e1[a:b])
            if achieved_decrease < (1.0 - rho) * predicted_decrease:
                return rows.level, index, (1.0 - rho) * predicted_decrease - achieved_decrease
        return None

    def _refresh(self, q: np.ndarray, deferred: bool = False) -> None:
        """Update the robot's kinematics at ``q``, unless a hold left them there untouched.

        Args:
            q: The validated configuration (nq,).
            deferred: Leave the computation to the first reader of the robot's
                kinematics (:meth:`hqp.Robot._defer_update`): a step that
                does not read them itself.
        """
        left, self._left_at = self._left_at, None
        robot = self.robot
        if (left is not None and left[0] == robot.update_count and robot._q is not None
                and robot._q.tolist() == q.tolist()):  # q is checked: finite, (nq,)
            return
        if deferred:
            robot._defer_update(q)
        else:
            robot._update_checked(q)

    def _held(self, q: np.ndarray, result: StepResult, deadline: float | None) -> StepResult:
        """Hold the tasks the step kept met (:mod:`hqp.holding`), folded into ``result.dq``."""
        candidate, self._candidate_at = self._candidate_at, None
        at_candidate = candidate is not None and candidate == self.robot.update_count
        try:
            held_result = self._hold_step(q, result, deadline, at_candidate)
        except BaseException:
            self.robot._update_checked(q)  # the cache stays at q (step's contract)
            raise
        if held_result is None:  # nothing held: the robot goes back to q
            if at_candidate:
                self.robot._update_checked(q)
            return result
        return held_result

    def _hold_step(self, q: np.ndarray, result: StepResult, deadline: float | None,
                   at_candidate: bool) -> StepResult | None:
        """:meth:`_held` once the robot's state is settled; None when nothing is held."""
        problem = result.problem
        layout = self._layout
        if (layout is None or problem is None or problem.q is None
                or len(layout.tasks) != len(problem.tasks)
                or not np.all(np.isfinite(result.dq))):
            return None
        dq = result.dq
        if float(dq @ dq) <= HOLD_MIN_STEP * HOLD_MIN_STEP:
            return None  # its drift is below the tolerance (HOLD_MIN_STEP)
        held = held_tasks(problem, layout.tasks, dq)
        if not held:
            return None
        dq, report = hold(self, q, result, held, deadline, at_candidate=at_candidate)
        # the robot is at q ⊕ dq, checked there: the next step may start from it
        self._left_at = (self.robot.update_count, self.robot._q)
        result.extras["step_dq"] = result.dq
        result.dq = dq
        result.extras["hold"] = report
        if report.not_held:
            result.status = degraded(result.status, describe(report))
        return result

    def _linearity_checked(self, q: np.ndarray, result: StepResult,
                           deadline: float | None = None, *,
                           keep_candidate: bool = False) -> StepResult:
        """The predicted-vs-achieved check (class docstring): scale δX until they agree.

        When it stops before the tasks agree (after :attr:`linearity_tries`
        re-solves, or at the ``deadline``), ``result.status`` says so:
        ``"degraded: linearity check gave up at level L (scales ...)"`` or
        ``"degraded: budget; linearity check stopped at level L (...)"``.

        Every stop follows an evaluation at ``q ⊕ result.dq`` of the result
        it returns. With ``keep_candidate`` (the holding runs next) the
        robot's kinematics are left there and :attr:`_candidate_at` says so:
        the holding evaluates its tasks at that same configuration first, and
        reuses the update and the per-update caches (collision rows) instead
        of computing them again; :meth:`_refresh` and :meth:`_held` bring the
        robot back to ``q`` otherwise.
        """
        problem = result.problem
        layout = self._layout
        if (layout is None or problem.q is None or problem.errors.shape[0] == 0
                or len(layout.tasks) != len(problem.tasks)
                or sum(layout.dims) != problem.errors.shape[0]):
            return result
        tasks = layout.tasks
        k = len(problem.offsets) - 1
        equality = np.ones(problem.errors.shape[0], dtype=bool)
        for task, rows in zip(tasks, problem.tasks, strict=True):
            if task.is_inequality:
                equality[rows.start:rows.stop] = False  # their δX shifts a bound: kept

        def solve_at(factors: list[float], warm: object) -> StepResult:
            dx = problem.dx.copy()
            for i in range(k):
                a, b = problem.offsets[i], problem.offsets[i + 1]
                dx[a:b] = np.where(equality[a:b], problem.dx[a:b] * factors[i], dx[a:b])
            scaled = problem._replace(dx=dx)
            # warm: the unscaled solve's working sets (the scaled problem's levels are the same)
            out = self._solve_again(problem, scaled, factors, warm)
            if not self.takes_bounds and self.step_bounds is not None:
                out = self._limit_analytic(q, scaled, out)
            return out

        scales = [1.0] * k
        last = None  # (level, task, shortfall) of the previous disagreement
        probed = False  # the levels below were tried at rest
        rested = None  # (result, scales) of the levels below at rest, when every task agreed
        gave_up = None  # (level, why) when the check stops before the tasks agree
        kept = False
        try:
            for attempt in range(self.linearity_tries + 1):
                found = self._disagreeing_level(q, result, tasks)
                if found is None:
                    break
                if rested is not None:
                    # One halving after an agreeing rest did not agree either: the
                    # rest is taken (halving on would stop, at best, a few sixteenths
                    # of the levels below away from it, at a solve each).
                    result, scales = rested
                    self._disagreeing_level(q, result, tasks)  # its candidate, as the others
                    break
                level = found[0]
                if attempt == self.linearity_tries:
                    gave_up = (level, "gave up")
                    break
                if deadline is not None and time.perf_counter() > deadline:
                    gave_up = (level, "budget")
                    break
                if not probed and level + 1 < k and _halving_fell_short(last, found):
                    # Would any halving below help? The levels below at rest say
                    # (one solve; not counted as a try).
                    probed = True
                    rest = scales[:level + 1] + [0.0] * (k - level - 1)
                    at_rest = solve_at(rest, result.warm)
                    still = self._disagreeing_level(q, at_rest, tasks)
                    if still is not None and still[0] <= level:
                        result, scales = at_rest, rest
                        gave_up = (still[0], "gave up")
                        break
                    if still is None:
                        rested = (at_rest, rest)
                last = found
                # The levels below give way (their motion in the failing level's
                # null space is second order for it); the failing level itself
                # only when it is the lowest. Halving a met level for the drift
                # the levels below give it would only slow it down.
                first = level + 1 if level + 1 < k else level
                for i in range(first, k):
                    scales[i] *= 0.5
                result = solve_at(scales, result.warm)
            kept = keep_candidate
        finally:
            if kept:  # at q ⊕ result.dq, evaluated there: the holding starts from it
                self._candidate_at = self.robot.update_count
            else:
                self.robot._update_checked(q)  # the cache stays at q (step's contract)
        if any(t != 1.0 for t in scales):
            result.extras["linearity_scale"] = tuple(scales)
        if gave_up is not None:
            level, why = gave_up
            shown = ", ".join(f"{t:g}" for t in scales)
            what = (f"linearity check gave up at level {level + 1} (task error grows; level "
                    f"scales {shown})" if why == "gave up" else
                    f"budget; linearity check stopped at level {level + 1} (level scales "
                    f"{shown})")
            result.status = degraded(result.status, what)
        return result

    def _solve_step(self, problem: StepProblem, warm: object) -> StepResult:
        """The pipeline's solve of a step's problem: :meth:`solve`.

        A scheme whose re-solves can start below the levels they leave
        unchanged keeps here what :meth:`_solve_again` needs (the hqp scheme).
        """
        return self.solve(problem, warm)

    def _solve_again(self, problem: StepProblem, scaled: StepProblem, factors: list[float],
                     warm: object) -> StepResult:
        """A linearity-check re-solve: ``scaled`` is ``problem`` with its levels' δX × ``factors``.

        ``warm`` is the last solve's ``result.warm``. The default solves
        ``scaled`` whole (:meth:`solve`).
        """
        return self.solve(scaled, warm)

    def solve_projection(self, problem: StepProblem, warm: object = None) -> StepResult:
        """Solve one holding projection (:mod:`hqp.holding`): :meth:`solve` from ``warm``.

        ``warm`` is the ``result.warm`` of a projection of the same shape in
        the same step, or None (cold).
        """
        return self.solve(problem, warm)

    @abc.abstractmethod
    def solve(self, problem: StepProblem, warm: object = None) -> StepResult:
        """Solve one assembled step; a function of its arguments only.

        Args:
            problem: The step problem (from :meth:`problem`, :func:`hqp.assemble`
                or :meth:`hqp.StepProblem.from_levels`).
            warm: The previous result's ``warm`` value (None: a cold start).

        Returns:
            The result, carrying ``problem`` and the next warm start.
        """

    def __repr__(self) -> str:
        if self.robot is None:
            return f"{type(self).__name__}(matrices)"
        return f"{type(self).__name__}({len(self.stack)} levels, robot nv={self.robot.nv})"


def _unit_norms(q: np.ndarray, robot: Robot) -> bool:
    """Whether every quaternion and (cos θ, sin θ) pair of ``q`` is of unit norm.

    The test of :meth:`hqp.Robot.check_configuration`, summed in the same order
    (so the same answer to the bit); False sends ``q`` to that check, which
    names the joint.
    """
    for i, _ in robot._quaternions:
        x, y, z, w = q[i:i + 4].tolist()
        if abs(x * x + y * y + z * z + w * w - 1.0) > UNIT_NORM_TOLERANCE:
            return False
    for i, _ in robot._complexes:
        c, s = q[i:i + 2].tolist()
        if abs(c * c + s * s - 1.0) > UNIT_NORM_TOLERANCE:
            return False
    return True


def _halving_fell_short(last: tuple[int, int, float] | None,
                        found: tuple[int, int, float]) -> bool:
    """Whether one halving of the levels below removed less than half the failing task's shortfall.

    ``last`` and ``found`` are :meth:`Scheme._disagreeing_level`'s answers before
    and after one halving of the levels below the failing one. Were the
    shortfall a quadratic in the scale ``s`` of the levels below,
    ``g(s) = g0 + b s + c s²`` with ``c ≥ 0``, then ``g0 ≥ 2 g(½) − g(1)``: the
    levels below at rest would not remove it either, and further halvings are
    re-solves that cannot help (an arm at the edge of its workspace, its own
    step overshooting). Joint bounds break the model (a near-singular level's
    step, clipped by the trust region, does not halve with its δX), so this only
    says when :meth:`Scheme._linearity_checked` should try the levels below at
    rest. Shortfalls of different tasks, or non-finite ones, are not compared.
    """
    if last is None or last[0] != found[0] or last[1] != found[1]:
        return False
    before, after = last[2], found[2]
    return math.isfinite(before) and math.isfinite(after) and 2.0 * after > before


def _checked_bounds(bounds: StepBounds, robot: Robot) -> StepBounds:
    """``bounds`` when made for a robot of ``robot``'s dimensions (a scheme's step_bounds)."""
    if (bounds.step_max.shape != (robot.nv,) or bounds.robot.nq != robot.nq):
        raise ShapeError(f"scheme.step_bounds is for a robot of nq={bounds.robot.nq}, "
                         f"nv={bounds.step_max.shape[0]}; this scheme's robot has nq={robot.nq}, "
                         f"nv={robot.nv}: set the limits with scheme.set_step_limits(...)")
    return bounds


def _refuse_replacing(what: str, value) -> None:
    """Refuse an assignment of a scheme's robot or stack (their state is the scheme's)."""
    raise InvalidInputError(
        f"a scheme's {what} is fixed when the scheme is built (its layout, step bounds, "
        f"metric and warm start are derived from it); got an assignment of "
        f"{type(value).__name__}: build a new scheme instead, "
        f"hqp.make_scheme(name, robot, stack)")


__all__ = ["LINEARITY_FLOOR", "LINEARITY_MIN_STEP", "LINEARITY_RATIO", "LINEARITY_SHARE",
           "LINEARITY_TRIES",
           "NullSpaceTerm", "Scheme"]
