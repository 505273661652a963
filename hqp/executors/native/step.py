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
A scheme builds its fused step at construction when :meth:`FusedStep.evaluates`
says it can take the fused path (:meth:`hqp.schemes.hqp.HqpScheme.prepare`), and
again at the step after its layout or step limits change (:meth:`FusedStep.of`),
which says why not in :attr:`FusedStep.reason`; per step, the fused call hands the step back to
the pipeline (which then raises or falls back exactly as it always does)
when a task's rows fail, when the cascade reports an error, or when a level
hits the active set's iteration cap (the QP back-ends solve it).

The inequality tasks com_support, half_space, distance (between two
spheres) and self_collision are rows of the fused call too (bounds
``0 ≤ J δq − δX``); plugin tasks run the pipeline, and so does a
self_collision whose pairs run in Python (its ``native_reason``: another
coal than the build's, meshes). A self_collision task has a row per pair
within its activation distance at ``q``, so the fused call lays its rows
out at each step (the level offsets and the rows' bounds follow), the
linearity check leaves its pairs out at ``q ⊕ δq`` (the check skips
inequality tasks), and the holding evaluates them at every candidate;
the problem of a step carries the layout of that step.

With ``W="inertia"`` the fused call computes the step's metric M(q) (pinocchio's
CRBA on the native model, which carries the model's armature), its Cholesky
factor and ``S = L⁻ᵀ``, and uses them in the cascade, the linearity check's
re-solves and the holding (every projection at the step's M(q), as
:mod:`hqp.holding`); an M(q) that is not positive definite hands the step back
(the pipeline raises its :class:`~hqp.errors.InvalidInputError`). The
problem of such a step computes its W and S in Python when first read
(``Robot.mass_matrix``, :func:`hqp.filtering.metric_root_inverse`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hqp.concurrency import _scheme_guards, take_all
from hqp.errors import HqpError
from hqp.executors import constants as c
from hqp.executors.native.run import NativeWarmStart, _Reports
from hqp.filtering import NO_FILTER, metric_root_inverse
from hqp.holding import BOUND_ROUNDS, HOLD_MIN_STEP, PIN_ROUNDS, HoldReport, degraded, describe
from hqp.limits import FLOAT64, SANE_CONFIGURATION
from hqp.problem import DeferredStep, StepBoundsAt, StepProblem, StepResult, TaskRows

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
        self._variable = False  # a task's row count changes with q (self_collision)
        if reason:
            return
        # Loaded at the first fused step: the task rows know the built-in task
        # classes (hqp_tasks), which `import hqp` does not load.
        from hqp.executors.native import kinematics

        robot, layout, bounds = scheme.robot, scheme._layout, scheme.step_bounds
        S = _NO_MATRIX if scheme._S is None else np.ascontiguousarray(scheme._S, dtype=float)
        # self_collision tasks go over with no rows: C++ lays them out at each evaluation
        variable = [kinematics.is_variable(task) for task in layout.tasks]
        task_start, task_level, offsets = [0], [], [0] * len(layout.offsets)
        for rows, var in zip(layout.task_rows, variable, strict=True):
            task_start.append(task_start[-1] + (0 if var else rows.stop - rows.start))
            task_level.append(rows.level)
            offsets[rows.level + 1] = task_start[-1]
        for i in range(1, len(offsets)):
            offsets[i] = max(offsets[i], offsets[i - 1])
        filters = layout.filters
        q_index = [int(j) for j in bounds.q_index]

        def handle(model, specs):
            return kinematics._kinematics.Step(
                model, specs, offsets, [f.spec.compiled_code for f in filters],
                [f.threshold for f in filters], [f.max_damping for f in filters],
                task_start, task_level, S, q_index, bounds.q_min, bounds.q_max,
                bounds.step_max, bounds.accel_max, bounds.brake_decel, bounds.limit_gain,
                not bounds._no_accel, _TOLERANCES, c.EXACT_ITERATIONS_PER_ROW,
                [*gates, c.HOLD_MET_TOLERANCE, HOLD_MIN_STEP], scheme._inertia)

        self._rows = kinematics.NativeRows(robot, layout.tasks,
                                           model=kinematics.NativeModel.of(robot), handle=handle,
                                           variable_rows=True)
        # run hands back a q outside Scheme._checked's fast test before reading anything
        self._rows._rows.set_q_limit(_SANE_SQUARED)
        self._q_refused = kinematics._kinematics.FALLBACK_Q
        self._variable_tasks = tuple(variable)  # the self_collision tasks
        self._variable = any(variable)
        for i, (task, var) in enumerate(zip(layout.tasks, variable, strict=True)):
            if var:
                self._rows._rows.attach_self_collision(i, *task._native.arguments)
        self._layout = layout
        self._row_lower, self._row_upper = _row_bounds(layout)
        self._layouts: dict[tuple, tuple] = {}  # with self_collision: the layouts seen, by rows
        self._shown = None  # the layout of the last step, kept as the scheme's (as the pipeline)
        self._W = _NO_MATRIX if scheme._W is None else np.ascontiguousarray(scheme._W, dtype=float)
        self._metric, self._metric_factor = scheme._W, scheme._S  # as the problem shows them
        self._inertia = scheme._inertia  # W = M(q): the problem's metric is its step's
        self._k1 = len(layout.offsets)  # the levels and the regularisation
        self._warm_at = 4 * self._k1 + self._k1 * robot.nv  # the working sets in the ints
        self._lengths_end = self._warm_at + self._k1  # the working sets' lengths before
        self._hold_iterations = None  # hold_iterations as last handed to the native holding
        self._q_shape = (robot.nq,)
        self._plain_q = not robot._quaternions and not robot._complexes  # no unit-norm pairs
        self._nv, self._nq, self._k = robot.nv, robot.nq, self._k1 - 1
        self._q_end = robot.nv + robot.nq  # q ⊕ δq ends there in the reals
        rows = self._rows
        # The target tasks' settings: C++ reads each task's own block at every run
        # (Task._shared_settings, written by the task's setters), so a step hands
        # nothing over for them; the inequality tasks' geometry goes through
        # NativeRows._setting when it changed.
        for i, (task, values, geometry) in enumerate(zip(rows.tasks, rows._values,
                                                         rows._geometry, strict=True)):
            if not geometry:
                size = (12 if values is not None else robot.nq
                        if type(task) is kinematics.Posture else 3)
                rows._rows.share_settings(i, task._shared_settings(size),
                                          task._kind_max_step())
        self._geometries = tuple((i, task) for i, (task, geometry) in enumerate(zip(
            rows.tasks, rows._geometry, strict=True)) if geometry)

    @staticmethod
    def _key_of(scheme) -> tuple:
        """What the eligibility depends on: a change rebuilds the fused step."""
        return (scheme._layout, scheme.step_bounds, scheme.executor, scheme.joint_limits,
                scheme.active_set, scheme._S)

    def current(self, scheme) -> bool:
        """Whether this was built for the scheme's layout, limits and settings as they are.

        A layout that differs only in a self_collision task's row count (the
        pipeline's, after a step it took) is the same fused step.
        """
        layout, bounds, executor, limits, active, S = self._key
        kept = scheme._layout
        return ((kept is layout or (self._variable and (kept is self._shown or _same_structure(
                    kept, layout, self._variable_tasks))))
                and scheme.step_bounds is bounds and scheme._S is S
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

    @staticmethod
    def evaluates(scheme) -> bool:
        """Whether :meth:`of` would build a fused step for ``scheme``, told without building.

        Its settings allow one (no reason of :func:`_ineligible`) and every task
        is one :class:`~hqp.executors.native.kinematics.NativeRows` evaluates:
        a built-in task class itself (a ``distance`` between two spheres), or a
        ``self_collision`` whose pairs run in C++ (``native_reason`` empty), none
        with its own ``desired_step``. False on anything else, where :meth:`of`
        would say why after trying (the same rules, checked again there).
        """
        if _ineligible(scheme):
            return False
        from hqp.executors.native import kinematics
        from hqp.task import Task

        robot = scheme.robot
        for task in scheme._layout.tasks:
            kind = type(task)
            if kind.desired_step is not Task.desired_step:
                return False
            if kinematics.is_variable(task):
                if task._native is None or not kinematics._bound(task, robot):
                    return False
            elif kind not in kinematics.NATIVE_TASKS:
                return False
            elif (kind is kinematics.Distance
                  and kinematics._shape_names(robot, task) != ("Sphere", "Sphere")):
                return False
        return True

    def arguments(self, scheme, q: np.ndarray) -> tuple:
        """The native call's arguments for a step at ``q`` (the geometry already sent).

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
        """The C++ step object (``run(*arguments)``), the inequality tasks' geometry handed over.

        The target tasks' settings need no hand-over: ``run`` reads them from
        the tasks' own blocks (:meth:`hqp.Task._shared_settings`).

        The holding's settings follow ``scheme.hold_iterations`` (handed over
        again when it changed since the last step).
        """
        rows = self._rows
        self._send()
        if scheme.hold_iterations != self._hold_iterations:
            rows._rows.set_holding(self._W, NO_FILTER.spec.compiled_code, NO_FILTER.threshold,
                                   NO_FILTER.max_damping, _HOLD_TOLERANCES, PIN_ROUNDS,
                                   BOUND_ROUNDS, scheme.hold_iterations)
            self._hold_iterations = scheme.hold_iterations
        return rows._rows

    def guarded_step(self, scheme, q) -> StepResult:
        """:meth:`hqp.Scheme.step` of the scheme this was built for: its guards, check and step.

        What ``Scheme.step`` does, in the order it does it, with nothing the
        fused call does not need: the scheme's guards
        (:func:`hqp.concurrency.exclusive_step`'s), the check of ``q`` (the same
        typed errors, raised before any step is computed: the native call hands a
        ``q`` beyond ``SANE_CONFIGURATION`` or non-finite back before it reads
        anything, and ``Scheme._checked`` raises), the test that this fused step
        is still the scheme's (:meth:`current`), the native call, the result.
        A step the native call hands back, and a scheme whose settings changed
        since this was built, take ``Scheme._step_checked`` (the pipeline, or a
        new fused step).
        """
        items, locks = _scheme_guards(scheme)
        for i, lock in enumerate(locks):  # take_all's loop, without its call
            if not lock.acquire(False):
                for held in reversed(locks[:i]):
                    held.release()
                # Raises the ConcurrentUseError naming the object (or takes them all,
                # when the other thread let go in between).
                take_all(items, locks)
                break
        try:
            # Scheme._checked's fast test for a robot without unit-norm pairs, on the
            # length read when this was built; its |q|² ≤ SANE_CONFIGURATION² is the
            # native call's first test (set_q_limit). Anything else takes Scheme._checked.
            if not (self._plain_q and type(q) is np.ndarray and q.dtype is FLOAT64
                    and q.shape == self._q_shape):
                q = scheme._checked(q)
            if (scheme.timer is not None or scheme.time_budget is not None
                    or not self.current(scheme)):
                return scheme._step_checked(scheme._checked(q))
            try:
                native = self.prepared(scheme)
            except HqpError:  # a bad q's error comes first, as in Scheme.step
                scheme._checked(q)
                raise
            output = native.run(*self.arguments(scheme, q))
            if output[0] == self._q_refused:  # Scheme._checked raises what is wrong with q
                return scheme._step_checked(scheme._checked(q))
            result = self.finish(scheme, q, output)
            return scheme._pipeline_step(q) if result is None else result
        finally:
            for lock in reversed(locks):
                lock.release()

    def _send(self) -> None:
        """Hand over the inequality tasks' geometry where it changed, in one call.

        The target tasks hand nothing over: C++ reads their settings blocks
        (:meth:`hqp.Task._shared_settings`) at every run, and hands the step
        back to the pipeline (which raises what it raises) when a target is not
        set. A geometry goes through ``NativeRows._setting``.
        """
        rows = self._rows
        changed = None
        for i, task in self._geometries:
            setting = rows._setting(i, task)
            if setting is not None:
                if changed is None:
                    changed = [setting]
                else:
                    changed.append(setting)
        if changed is not None:
            rows._hand_over(changed)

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
                ``_kinematics.StepBatch.wait``), made before the scheme's state
                moved on.
        """
        if output[0]:  # handed back
            return None
        reals, ints, gave_up, held = output[3], output[4], output[5], output[7]
        n, end = self._nv, self._q_end
        dq, q_next = reals[:n], reals[n:end]  # views of the step's one block
        prev = scheme._dq_prev
        if scheme._left_at is None:  # Scheme._refresh(q, deferred=True) without a hold to keep
            scheme.robot._defer_update(q)
        else:
            scheme._refresh(q, deferred=True)
        rows = None
        if self._variable:  # the scheme keeps the step's layout, as the pipeline does
            rows = self._layout_at(output[8])
            self._shown = scheme._layout = rows[0]
        at, lengths_end = self._warm_at, self._lengths_end
        # The two named tuples made by tuple.__new__: the same objects, without the
        # Python frame of their generated __new__.
        warm = _tuple_new(NativeWarmStart, (ints[lengths_end:], ints[at:lengths_end]))
        result = StepResult.deferred(dq, _FusedOutput(self, q, output, rows), "hqp", EXECUTOR,
                                     warm, _tuple_new(StepBoundsAt, (scheme.step_bounds, q, prev)),
                                     q_next)
        if gave_up >= 0:
            shown = ", ".join(f"{t:g}" for t in reals[end: end + self._k].tolist())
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
            warm = result.warm
        scheme.warm = warm
        scheme._dq_prev = result.dq
        return result

    def _layout_at(self, starts: list[int]) -> tuple:
        """(layout, row_lower, row_upper) of a step whose tasks start at rows ``starts``."""
        key = tuple(starts)
        found = self._layouts.get(key)
        if found is None:
            layout = self._layout
            k = len(layout.offsets) - 1
            offsets = [0] * (k + 1)
            task_rows = []
            for i, rows in enumerate(layout.task_rows):
                task_rows.append(TaskRows(rows.label, rows.level, starts[i], starts[i + 1]))
                offsets[rows.level + 1] = starts[i + 1]
            for i in range(1, k + 1):
                offsets[i] = max(offsets[i], offsets[i - 1])
            dims = tuple(b - a for a, b in zip(starts, starts[1:], strict=False))
            shaped = layout._replace(dims=dims, offsets=tuple(offsets),
                                     task_rows=tuple(task_rows))
            found = self._layouts[key] = (shaped, *_row_bounds(shaped))
        return found

    def _held(self, scheme, result: StepResult, held: list[int], total: np.ndarray,
              q_held: np.ndarray, errors: list[float], iterations: int, stopped: bool) -> None:
        """Fold the native holding into ``result`` as :meth:`hqp.Scheme._hold_step` does.

        ``total`` (nv,) is the displacement from ``q`` to the held configuration
        ``q_held`` (nq,); ``errors`` the held tasks' errors there, in the order of
        ``held``. The robot is left at ``q_held`` (its kinematics computed at their
        first read), where the Python holding leaves it.
        """
        tasks = self._layout.tasks
        labels = tuple([tasks[i].label for i in held])
        robot = scheme.robot
        robot._defer_update(q_held)
        scheme._left_at = (robot.update_count, robot._q)
        stopped_by = "iterations" if stopped else ""
        extras = result.__dict__["_extras"]
        if type(extras) is _FusedOutput and max(errors, default=0.0) <= c.HOLD_TOLERANCE:
            # Every held task held: the report is built with the other extras, when read.
            extras.hold = (labels, errors, iterations, stopped_by)
            extras.added = {"step_dq": result.dq}
        else:
            report = _hold_report(labels, errors, iterations, stopped_by)
            # Into the deferred extras (built at their first read), or the built dict.
            if type(extras) is _FusedOutput:
                if extras.added is None:
                    extras.added = {}
                extras = extras.added
            else:
                extras = result.extras
            extras["step_dq"] = result.dq
            extras["hold"] = report
            if report.not_held:
                result.status = degraded(result.status, describe(report))
        result.dq = total
        result.executor = EXECUTOR_HELD


def _hold_report(labels: tuple[str, ...], errors: list[float], iterations: int,
                 stopped_by: str) -> HoldReport:
    """The :class:`hqp.holding.HoldReport` of a native holding (errors in the order of labels)."""
    tolerance = c.HOLD_TOLERANCE
    return HoldReport(labels, dict(zip(labels, errors, strict=True)), iterations,
                      tuple(label for label, e in zip(labels, errors, strict=True)
                            if e > tolerance), stopped_by)


_tuple_new = tuple.__new__
_SANE_SQUARED = SANE_CONFIGURATION * SANE_CONFIGURATION


class _FusedOutput(DeferredStep):
    """A fused step's problem, level reports and extras, from the native call's arrays.

    Built at the first read of the result's ``problem``, ``levels`` or
    ``extras``; the three share one :class:`StepProblem` and one set of
    reports.
    """

    __slots__ = ("fused", "q", "output", "rows", "added", "hold", "_problem", "_reports",
                 "_arrays")

    def __init__(self, fused: FusedStep, q: np.ndarray, output: tuple,
                 rows: tuple | None = None):
        self.fused, self.q, self.output = fused, q, output  # output: the native call's tuple
        self.rows = rows  # (layout, row_lower, row_upper) of this step, None: the fused step's
        # Extras known at the step (the holding's), after the others; None: none.
        self.added: dict | None = None
        # A native holding that held every task: (labels, errors, iterations, stopped_by)
        # of its report, built with the extras (_hold_report).
        self.hold: tuple | None = None
        self._problem = self._reports = self._arrays = None

    def arrays(self) -> tuple:
        """The native call's arrays, views of its one block of reals.

        ``(scales, e, J, dx as weighed, dx solved, lower, upper, report reals)``,
        laid out by ``step_tuple`` in kinematics.cpp.
        """
        if self._arrays is None:
            fused, output = self.fused, self.output
            reals, n = output[3], fused._nv
            m = output[8][-1]  # the step's rows (its task starts' last)
            cuts = np.cumsum([n + fused._nq, fused._k, m, m * n, m, m, n, n]).tolist()
            scales, e, J, dx0, dx, lower, upper, report = np.split(reals, cuts)[1:]
            self._arrays = (scales, e, J.reshape(m, n), dx0, dx, lower, upper, report)
        return self._arrays

    def problem(self) -> StepProblem:
        """See :meth:`hqp.problem.DeferredStep.problem`."""
        if self._problem is None:
            fused = self.fused
            layout, row_lower, row_upper = self.rows or (fused._layout, fused._row_lower,
                                                         fused._row_upper)
            _, e, J, _, dx, lower, upper, _ = self.arrays()
            W, S = fused._metric, fused._metric_factor
            if fused._inertia:  # the step's M(q) and factor, as the pipeline's _assemble
                robot = fused._rows.robot
                W = robot.mass_matrix(self.q)
                S = metric_root_inverse(W, robot.nv)
            self._problem = StepProblem(
                J, dx, e, layout.offsets, layout.names, layout.filters,
                layout.task_rows, row_lower, row_upper, lower, upper,
                W, S, None, layout.joint_names, self.q)
        return self._problem

    def _native_reports(self) -> _Reports:
        if self._reports is None:
            k1 = self.fused._k1
            ints = self.output[4]
            self._reports = _Reports(self.problem(), self.arrays()[7], ints,
                                     ints[: 4 * k1].tolist())
        return self._reports

    def reports(self) -> list:
        """See :meth:`hqp.problem.DeferredReports.reports`."""
        return self._native_reports().reports()

    def extras(self) -> dict:
        """See :meth:`hqp.problem.DeferredStep.extras`."""
        arrays = self.arrays()
        extras = {"regularization": self._native_reports().report(self.fused._k1 - 1),
                  "lower": arrays[5], "upper": arrays[6]}
        scales = arrays[0].tolist()
        if scales.count(1.0) != len(scales):
            extras["linearity_scale"] = tuple(scales)
        added = self.added
        if self.hold is not None:  # in the order the holding adds them: step_dq, hold
            extras["step_dq"] = added["step_dq"]
            extras["hold"] = _hold_report(*self.hold)
        if added is not None:
            extras.update(added)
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


def _same_structure(a, b, variable: tuple[bool, ...]) -> bool:
    """Whether layouts ``a`` and ``b`` differ at most in the row counts of tasks ``variable``."""
    if a is None or a.tasks != b.tasks or a.filters != b.filters or a.names != b.names:
        return False
    return all(x == y or v for v, x, y in zip(variable, a.dims, b.dims, strict=True))


def _ineligible(scheme) -> str:
    """Why ``scheme`` cannot take the fused path, or "" (its tasks are checked by building)."""
    if scheme.executor != "native":
        return f"executor {scheme.executor!r} (the fused step is the native executor's)"
    if not scheme.joint_limits:
        return "joint_limits=False (the analytic stack's treatment)"
    if not scheme.active_set:
        return "active_set=False (every level QP on the back-ends)"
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
