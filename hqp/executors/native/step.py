"""The fused hqp step: the whole step of a stack of built-in tasks in one native call.

:meth:`hqp.Scheme.step` of the hqp scheme is a pipeline of Python stages:
kinematics, the tasks' rows (:func:`hqp.assemble.evaluate_tasks`), their
weighting (:func:`hqp.assemble.weigh`), the step bounds
(:class:`hqp.StepBounds`), the cascade, the predicted-vs-achieved check
(``Scheme._linearity_checked``) and the detection of the tasks the step holds
(:func:`hqp.holding.held_tasks`). When every task of the stack is one that
:class:`~hqp.executors.native.kinematics.NativeRows` evaluates, a
:class:`FusedStep` does all of that in one C++ call with the GIL released
(``hqp_native/step.hpp``), and the result is the pipeline's: the same δq,
status, reports and warm start, the rows differing by rounding only.

Which path a step took is in ``result.executor``: ``"native (fused step)"``,
``"native (fused step; held)"`` when the step holds tasks (the Newton
projection of :mod:`hqp.holding`, run inside the same call by
``hqp_native/holding.hpp``), ``"native (fused step; holding in Python)"``
when that projection handed the step to :mod:`hqp.holding` (a projection's
level at the active set's cap, which the QP back-ends then solve, or rows
that fail at a candidate, which Python raises as it always does), and the
pipeline's own text otherwise (``"native"``, ...).
Whether a scheme can take the fused path is decided when its layout or step
limits change (:meth:`FusedStep.of`), and says why not in
:attr:`FusedStep.reason`; per step, the fused call hands the step back to
the pipeline (which then raises or falls back exactly as it always does)
when a task's rows fail, when the cascade reports an error, or when a level
hits the active set's iteration cap (the QP back-ends solve it).

The inequality tasks com_support, half_space and distance (between two
spheres) are rows of the fused call too (bounds ``0 ≤ J δq − δX``);
self_collision and plugin tasks run the pipeline.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hqp.errors import HqpError
from hqp.executors import constants as c
from hqp.executors.native.run import NativeWarmStart, _Reports
from hqp.filtering import NO_FILTER
from hqp.holding import BOUND_ROUNDS, HOLD_MIN_STEP, PIN_ROUNDS, HoldReport, degraded, describe
from hqp.problem import DeferredStep, StepBoundsAt, StepProblem, StepResult

EXECUTOR = "native (fused step)"
"""``result.executor`` of a step the fused call computed whole."""

EXECUTOR_HELD = "native (fused step; held)"
"""``result.executor`` of a fused step whose held tasks the native call projected."""

EXECUTOR_HELD_IN_PYTHON = "native (fused step; holding in Python)"
"""``result.executor`` of a fused step whose held tasks :mod:`hqp.holding` projected."""

_HELD = 1
"""``Step.last_hold()`` code: the native call held the step."""

_HOLD_TOLERANCES = [c.TIE_BREAK, c.HOLD_TOLERANCE, c.HOLD_ROW_BAND, c.FEASIBILITY_TOLERANCE,
                    c.HOLD_ROW_TOLERANCE, c.HOLD_KKT_TOLERANCE, c.ACTIVE_BOUND_TOLERANCE,
                    c.EXACT_DUAL_TOLERANCE]
"""The holding's tolerances in the order ``Step.set_holding`` takes them."""

_NO_VECTOR = np.zeros(0)
_NO_MATRIX = np.zeros((0, 0))
_NO_INTS = np.zeros(0, dtype=np.int32)

_TOLERANCES = [c.RANK_TOLERANCE, c.EXACT_FEASIBILITY_TOLERANCE, c.EXACT_CLIP_TOLERANCE,
               c.ACTIVE_BOUND_TOLERANCE, c.EXACT_STEP_TOLERANCE, c.EXACT_DUAL_TOLERANCE,
               c.LSTSQ_RCOND, c.ZERO_ROW_TOLERANCE, c.INDEPENDENT_ROW_TOLERANCE,
               c.WORKING_RANK_TOLERANCE, c.BLOCKING_DIRECTION_TOLERANCE, c.TIE_TOLERANCE]
"""The cascade's tolerances in the order of hqp_native::Tolerances (as run.py sets them)."""


class FusedStep:
    """The fused native step of one hqp scheme, as its layout and limits stand.

    Build it with :meth:`of`; when the scheme cannot take the fused path,
    :attr:`reason` says why and :meth:`step` is never called.

    Attributes:
        reason: Why the scheme's steps run the Python pipeline ("" when they
            may take the fused path).
    """

    def __init__(self, scheme, gates: tuple[float, float] = (0.0, 0.0), reason: str = ""):
        self._key = self._key_of(scheme)
        self.reason = reason
        self._rows = None  # the NativeRows whose C++ object is the fused step
        if reason:
            return
        # Loaded at the first fused step: the task rows know the built-in task
        # classes (hqp_tasks), which `import hqp` does not load.
        from hqp.executors.native import kinematics

        robot, layout, bounds = scheme.robot, scheme._layout, scheme.step_bounds
        S = _NO_MATRIX if scheme._S is None else np.ascontiguousarray(scheme._S, dtype=float)
        task_start, task_level = [0], []
        for rows in layout.task_rows:
            task_start.append(rows.stop)
            task_level.append(rows.level)
        filters = layout.filters
        q_index = [int(j) for j in bounds.q_index]

        def handle(model, specs):
            return kinematics._kinematics.Step(
                model, specs, list(layout.offsets), [f.spec.compiled_code for f in filters],
                [f.threshold for f in filters], [f.max_damping for f in filters],
                task_start, task_level, S, q_index, bounds.q_min, bounds.q_max,
                bounds.step_max, bounds.accel_max, bounds.brake_decel, bounds.limit_gain,
                not bounds._no_accel, _TOLERANCES, c.EXACT_ITERATIONS_PER_ROW,
                [*gates, c.HOLD_MET_TOLERANCE, HOLD_MIN_STEP])

        self._rows = kinematics.NativeRows(robot, layout.tasks,
                                           model=kinematics.NativeModel.of(robot), handle=handle)
        self._layout = layout
        self._row_lower, self._row_upper = _row_bounds(layout)
        self._W = _NO_MATRIX if scheme._W is None else np.ascontiguousarray(scheme._W, dtype=float)
        self._metric, self._metric_factor = scheme._W, scheme._S  # as the problem shows them
        self._k1 = len(layout.offsets)  # the levels and the regularisation
        self._warm_at = 4 * self._k1 + self._k1 * robot.nv  # the working sets in the ints
        self._hold_iterations = None  # hold_iterations as last handed to the native holding

    @staticmethod
    def _key_of(scheme) -> tuple:
        """What the eligibility depends on: a change rebuilds the fused step."""
        return (scheme._layout, scheme.step_bounds, scheme.executor, scheme.joint_limits,
                scheme.active_set, scheme._S)

    def current(self, scheme) -> bool:
        """Whether this was built for the scheme's layout, limits and settings as they are."""
        layout, bounds, executor, limits, active, S = self._key
        return (scheme._layout is layout and scheme.step_bounds is bounds and scheme._S is S
                and scheme.executor == executor and scheme.joint_limits == limits
                and scheme.active_set == active)

    @classmethod
    def of(cls, scheme, floor: float, share: float) -> FusedStep:
        """The fused step of ``scheme``, or one whose :attr:`reason` says why there is none.

        Args:
            scheme: An hqp scheme on a robot.
            floor: The linearity check's ``LINEARITY_FLOOR`` [task units].
            share: Its ``LINEARITY_SHARE``.
        """
        reason = _ineligible(scheme)
        if reason:
            return cls(scheme, reason=reason)
        try:
            return cls(scheme, (floor, share))
        except HqpError as exc:  # a task or joint the native core does not evaluate
            return cls(scheme, reason=str(exc))

    def arguments(self, scheme, q: np.ndarray) -> tuple:
        """The native call's arguments for a step at ``q`` (the targets already sent).

        For timing the native call alone (the speed benchmark's floor):
        ``self.prepared(scheme).run(*self.arguments(scheme, q))`` is the step's C++ work.
        """
        warm = scheme.warm
        prev = scheme._dq_prev
        ratio = scheme.linearity_ratio
        native = type(warm) is NativeWarmStart
        return (q, _NO_VECTOR if prev is None else prev, warm.working if native else _NO_INTS,
                warm.lengths if native else _NO_INTS, scheme.null_damping, ratio is not None,
                1.0 if ratio is None else ratio, float(scheme.linearity_min_step),
                int(scheme.linearity_tries), scheme.hold)

    def prepared(self, scheme):
        """The C++ step object (``run(*arguments)``), the tasks' current targets handed over.

        The holding's settings follow ``scheme.hold_iterations`` (handed over
        again when it changed since the last step).
        """
        rows = self._rows
        rows._send_all()
        if scheme.hold_iterations != self._hold_iterations:
            rows._rows.set_holding(self._W, NO_FILTER.spec.compiled_code, NO_FILTER.threshold,
                                   NO_FILTER.max_damping, _HOLD_TOLERANCES, PIN_ROUNDS,
                                   BOUND_ROUNDS, scheme.hold_iterations)
            self._hold_iterations = scheme.hold_iterations
        return rows._rows

    def step(self, scheme, q: np.ndarray) -> StepResult | None:
        """The step at ``q`` (validated, (nq,)), or None: the pipeline takes it.

        Does what :meth:`hqp.Scheme.step` does after its checks: the scheme's
        warm start and ``dq_prev`` become the result's, the robot is at ``q``
        afterwards (its kinematics computed at their first read,
        :meth:`hqp.Robot._defer_update`; at the held configuration after a
        hold, as the pipeline leaves them).
        """
        native = self.prepared(scheme)
        return self.finish(scheme, q, native.run(*self.arguments(scheme, q)))

    def finish(self, scheme, q: np.ndarray, output: tuple) -> StepResult | None:
        """The step at ``q`` from the native call's ``output``, or None: the pipeline takes it.

        Args:
            scheme: The scheme this was built for.
            q: The configuration of :meth:`arguments`.
            output: ``prepared(scheme).run(*arguments(scheme, q))`` (or its entry of
                ``_kinematics.run_steps``), made before the scheme's state
                moved on.
        """
        if output[0]:  # handed back
            return None
        (_, _code, _task, errors, J, _dx0, dx, lower, upper, dq, reals, ints, scales,
         gave_up, _checked, held, q_next) = output
        prev = scheme._dq_prev
        scheme._refresh(q, deferred=True)
        at = self._warm_at
        result = StepResult.deferred(
            dq, _FusedOutput(self, q, errors, J, dx, lower, upper, reals, ints, scales), "hqp",
            EXECUTOR, NativeWarmStart(ints[at + self._k1:], ints[at: at + self._k1]),
            StepBoundsAt(scheme.step_bounds, q, prev), q_next)
        if gave_up >= 0:
            shown = ", ".join(f"{t:g}" for t in scales)
            result.status = degraded(result.status,
                                     f"linearity check gave up at level {gave_up + 1} (task "
                                     f"error grows; level scales {shown})")
        if held:
            code, total, q_held, hold_errors, iterations, stopped = self._rows._rows.last_hold()
            if code == _HELD:
                self._held(scheme, result, held, total, q_held, hold_errors, iterations, stopped)
            else:
                result = scheme._held(q, result, None)
                if "hold" in result.extras:
                    result.executor = EXECUTOR_HELD_IN_PYTHON
            if result.dq is not dq:  # held: q ⊕ the held displacement
                result.q_next = pin.integrate(scheme.robot.model, q, result.dq)
        scheme.warm = result.warm
        scheme._dq_prev = result.dq
        return result

    def _held(self, scheme, result: StepResult, held: list[int], total: np.ndarray,
              q_held: np.ndarray, errors: list[float], iterations: int, stopped: bool) -> None:
        """Fold the native holding into ``result`` as :meth:`hqp.Scheme._hold_step` does.

        ``total`` (nv,) is the displacement from ``q`` to the held configuration
        ``q_held`` (nq,); ``errors`` the held tasks' errors there, in the order of
        ``held``. The robot is left at ``q_held`` (its kinematics computed at their
        first read), where the Python holding leaves it.
        """
        tasks = self._layout.tasks
        labels = tuple(tasks[i].label for i in held)
        tolerance = c.HOLD_TOLERANCE
        report = HoldReport(labels, dict(zip(labels, errors, strict=True)), iterations,
                            tuple(label for label, e in zip(labels, errors, strict=True)
                                  if e > tolerance), "iterations" if stopped else "")
        robot = scheme.robot
        robot._defer_update(q_held)
        scheme._left_at = (robot.update_count, robot._q)
        # Into the deferred extras (built at their first read), or the built dict.
        extras = result.__dict__["_extras"]
        extras = extras.added if type(extras) is _FusedOutput else result.extras
        extras["step_dq"] = result.dq
        extras["hold"] = report
        result.dq = total
        result.executor = EXECUTOR_HELD
        if report.not_held:
            result.status = degraded(result.status, describe(report))


class _FusedOutput(DeferredStep):
    """A fused step's problem, level reports and extras, from the native call's arrays.

    Built at the first read of the result's ``problem``, ``levels`` or
    ``extras``; the three share one :class:`StepProblem` and one set of
    reports.
    """

    __slots__ = ("fused", "q", "errors", "J", "dx", "lower", "upper", "reals", "ints", "scales",
                 "added", "_problem", "_reports")

    def __init__(self, fused: FusedStep, q: np.ndarray, errors: np.ndarray, J: np.ndarray,
                 dx: np.ndarray, lower: np.ndarray, upper: np.ndarray, reals: np.ndarray,
                 ints: np.ndarray, scales: list[float]):
        self.fused, self.q, self.errors, self.J, self.dx = fused, q, errors, J, dx
        self.lower, self.upper, self.reals, self.ints, self.scales = lower, upper, reals, ints, \
            scales
        self.added: dict = {}  # extras known at the step (the holding's), after the others
        self._problem = self._reports = None

    def problem(self) -> StepProblem:
        """See :meth:`hqp.problem.DeferredStep.problem`."""
        if self._problem is None:
            fused = self.fused
            layout = fused._layout
            self._problem = StepProblem(
                self.J, self.dx, self.errors, layout.offsets, layout.names, layout.filters,
                layout.task_rows, fused._row_lower, fused._row_upper, self.lower, self.upper,
                fused._metric, fused._metric_factor, None, layout.joint_names, self.q)
        return self._problem

    def _native_reports(self) -> _Reports:
        if self._reports is None:
            k1 = self.fused._k1
            self._reports = _Reports(self.problem(), self.reals, self.ints,
                                     self.ints[: 4 * k1].tolist())
        return self._reports

    def reports(self) -> list:
        """See :meth:`hqp.problem.DeferredReports.reports`."""
        return self._native_reports().reports()

    def extras(self) -> dict:
        """See :meth:`hqp.problem.DeferredStep.extras`."""
        extras = {"regularization": self._native_reports().report(self.fused._k1 - 1),
                  "lower": self.lower, "upper": self.upper}
        scales = self.scales
        if scales.count(1.0) != len(scales):
            extras["linearity_scale"] = tuple(scales)
        extras.update(self.added)
        return extras


def _row_bounds(layout) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The rows' bounds on ``J δq − δX`` as :func:`hqp.assemble.assemble` builds them.

    None, None without inequality tasks; otherwise 0 on every equality row and
    ``[0, +inf)`` on the inequality tasks' rows (the built-in inequality tasks'
    bounds, which their √weight leaves as they are). Read-only: every step's
    problem shares them.
    """
    spans = [(rows.start, rows.stop) for rows, task in zip(layout.task_rows, layout.tasks,
                                                           strict=True) if task.is_inequality]
    if not spans:
        return None, None
    m = layout.offsets[-1]
    lower, upper = np.zeros(m), np.zeros(m)
    for a, b in spans:
        upper[a:b] = np.inf
    lower.flags.writeable = upper.flags.writeable = False
    return lower, upper


def _ineligible(scheme) -> str:
    """Why ``scheme`` cannot take the fused path, or "" (its tasks are checked by building)."""
    if scheme.executor != "native":
        return f"executor {scheme.executor!r} (the fused step is the native executor's)"
    if not scheme.joint_limits:
        return "joint_limits=False (the analytic stack's treatment)"
    if not scheme.active_set:
        return "active_set=False (every level QP on the back-ends)"
    if scheme._inertia:
        return "W='inertia' (the metric changes with q)"
    if scheme.null_space is not None:
        return "a null_space term"
    if scheme.step_bounds is None or scheme._layout is None:
        return "the stack's rows are known only after the first update"
    robot, bounds = scheme.robot, scheme.step_bounds
    if bounds.step_max.shape != (robot.nv,) or bounds.robot.nq != robot.nq:
        return "step_bounds of another robot (the pipeline says so)"
    if scheme._layout.offsets[-1] == 0:
        return "a stack without rows"
    custom = [f.spec.name for f in scheme._layout.filters if f.spec.compiled_code is None]
    if custom:
        return f"filter profile {custom[0]!r} has no compiled form"
    return ""


__all__ = ["EXECUTOR", "EXECUTOR_HELD", "EXECUTOR_HELD_IN_PYTHON", "FusedStep"]
