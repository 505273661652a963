"""Closed-loop simulation of task trajectories through any scheme.

A run is a list of :class:`Movement` objects. A movement holds one
:class:`TaskTrajectory` per task it drives; all of them have the same number
of steps ``n`` and give ``n + 1`` desired samples (sample 0 is the start,
sample ``n`` the end). Before step ``i`` of a movement (``i = 0 .. n-1``) each
task's target is set to sample ``i + 1``, the next desired value, and the
scheme is asked for δq with the tasks' own gains (keep them at 1, see
:class:`hqp.Task`). After the last step a short *settle* phase holds the final
targets until every task error is below a tolerance, for at most a few steps.

Trajectories are in :mod:`hqp.human.trajectories` and the recording in
:mod:`hqp.human.recording`; both are re-exported here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from hqp.errors import HqpError, InvalidInputError
from hqp.human.recording import Recording, _Buffers, _finish, record_kinematics
from hqp.human.trajectories import (
    Movement,
    TaskTrajectory,
    Waypoint,
    geodesic_trajectory,
    hold_trajectory,
    reach,
    reach_sequence,
    shift_trajectory,
    steps_for_distance,
    straight_line_trajectory,
)
from hqp.problem import StepProblem
from hqp.robot import Robot
from hqp.task import Task

__all__ = [
    "Movement",
    "Recording",
    "SimulationError",
    "TaskTrajectory",
    "Waypoint",
    "geodesic_trajectory",
    "hold_trajectory",
    "reach",
    "reach_sequence",
    "shift_trajectory",
    "simulate",
    "steps_for_distance",
    "straight_line_trajectory",
]

class SimulationError(HqpError):
    """A scheme failed during :func:`simulate`.

    Attributes:
        recording: What was recorded up to the failure (the failing state is
            the last row, with NaN step fields); never None.
        movement: Name of the movement that was running.
        step: Row index of the failing state.
        cause: The exception the scheme raised.
    """

    def __init__(self, message: str, recording: Recording, movement: str, step: int,
                 cause: BaseException):
        super().__init__(message)
        self.recording = recording
        self.movement = movement
        self.step = step
        self.cause = cause


def _find(tasks: Sequence[Task], record: str) -> Task | None:
    """The first task that declares ``record`` in :attr:`hqp.Task.records`."""
    return next((t for t in tasks if record in getattr(t, "records", ())), None)


def simulate(robot: Robot, scheme, trajectories: Movement | Sequence[Movement]
             | Sequence[TaskTrajectory], q0: np.ndarray, *, dt: float = 0.01,
             settle_tolerance: float = 1e-3, settle_max_steps: int = 10,
             tcp: Task | None = None, hand: Task | None = None, gaze: Task | None = None,
             global_tasks: Sequence[Task] | None = None, meta: dict | None = None,
             progress: Callable[[int, int], None] | None = None) -> Recording:
    """Run task trajectories through a scheme in closed loop and record everything.

    Args:
        robot: The robot the scheme was built for.
        scheme: Any :class:`hqp.Scheme` (``scheme.step(q)`` → StepResult).
        trajectories: One :class:`Movement`, a list of them, or a list of
            :class:`TaskTrajectory` (taken as one movement named ``"move"``).
        q0: Start configuration (nq,).
        dt: Time per step [s] (only labels the time axis).
        settle_tolerance: A settle phase ends once every driven task's
            ``‖e‖`` is at most this [m or rad].
        settle_max_steps: Cap on each settle phase (0 disables settling).
        tcp: Task whose point is recorded as the hand position; default the
            first task of the stack that records a ``"point"``
            (:attr:`hqp.Task.records`, e.g. a translation).
        hand: Task whose frame's rotation is recorded as the hand
            orientation; default the first that records a ``"rotation"``.
        gaze: Task whose gaze point is recorded; default the first that
            records a ``"gaze_point"``.
        global_tasks: Tasks whose Jacobians, stacked, give the recorded global
            singular values and manipulability; default every task of the
            stack (leave out e.g. a posture task).
        meta: Extra description stored with the recording.
        progress: Called as ``progress(rows_done, capacity)`` after each row.

    Returns:
        The :class:`Recording`.

    Raises:
        SimulationError: The scheme raised an HqpError; the exception holds
            the recording up to the failure, the movement and the row.
        InvalidInputError: Bad trajectories or options.
    """
    moves = _as_movements(trajectories)
    if settle_max_steps < 0 or int(settle_max_steps) != settle_max_steps:
        raise InvalidInputError(f"settle_max_steps must be an integer >= 0, got "
                                f"{settle_max_steps!r}")
    if not (dt > 0 and math.isfinite(dt)):
        raise InvalidInputError(f"dt must be > 0 [s], got {dt!r}")
    stack_tasks = list(scheme.stack.tasks)
    known = {id(t) for t in stack_tasks}
    for mv in moves:
        for tr in mv.trajectories:
            if id(tr.task) not in known:
                raise InvalidInputError(f"movement {mv.name!r} drives task {tr.task!r}, which is "
                                        "not in the scheme's stack")
    tcp = tcp or _find(stack_tasks, "point")
    hand = hand or _find(stack_tasks, "rotation")
    gaze = gaze or _find(stack_tasks, "gaze_point")
    hand_fid = robot.frame_id(hand.frame) if hand is not None else None

    levels = scheme.stack.levels
    L = len(levels)
    P = max(lv.dim for lv in levels)
    global_tasks = list(global_tasks) if global_tasks is not None else stack_tasks
    in_global = [any(t is g for g in global_tasks) for t in stack_tasks]
    if sum(in_global) != len(global_tasks):
        raise InvalidInputError("global_tasks must be tasks of the scheme's stack")
    m = sum(t.dim for t in global_tasks)
    capacity = sum(mv.steps + (settle_max_steps if mv.settle else 0) for mv in moves) + 1
    buf = _Buffers(capacity, robot, stack_tasks, L, P, m)
    labels = [t.label for t in stack_tasks]

    q = robot.check_configuration(q0).copy()
    names = [mv.name for mv in moves]
    info = {"scheme": getattr(scheme, "name", type(scheme).__name__), "dt": dt,
            "settle_tolerance": settle_tolerance, "settle_max_steps": settle_max_steps,
            "levels": [lv.name for lv in levels], **(meta or {})}

    def record(m_index: int, settling: bool, apply: bool) -> np.ndarray:
        k = buf.rows
        buf.time[k] = k * dt
        buf.q[k] = q
        buf.movement[k] = m_index
        buf.settling[k] = settling
        for t in stack_tasks:
            tgt = getattr(t, "target", None)
            if tgt is not None:
                val = np.asarray(tgt, float)
                buf.target_array(t.label, val, capacity)[k] = val
        start = time.perf_counter()
        try:
            res = scheme.step(q)
        except HqpError as exc:
            buf.rows += 1
            try:
                _state(k)
            except HqpError:
                pass  # the state itself cannot be evaluated; q is recorded anyway
            rec = _finish(buf, labels, levels, names, robot, info)
            raise SimulationError(
                f"scheme {info['scheme']!r} failed in movement {names[m_index]!r} at row {k} "
                f"(t = {k * dt:.2f} s): {type(exc).__name__}: {exc}",
                recording=rec, movement=names[m_index], step=k, cause=exc) from exc
        buf.step_time[k] = time.perf_counter() - start
        buf.dq[k] = res.dq
        buf.applied[k] = apply
        for i, rep in enumerate(res.levels[:L]):
            buf.residuals[k, i] = rep.residual
            s = np.asarray(rep.singular_values, float)[:P]
            buf.level_singular_values[k, i, :s.size] = s
            d = np.asarray(rep.damping, float)[:P]
            buf.level_damping[k, i, :d.size] = d
            buf.level_rank[k, i] = rep.rank
            buf.active_bounds[k, i] = len(rep.active_bounds)
            buf.qp_iterations[k, i] = rep.iterations
        _state(k, res.problem)
        buf.rows += 1
        if progress is not None:
            progress(buf.rows, capacity)
        return res.dq

    def _state(k: int, problem: StepProblem | None = None) -> None:
        """Kinematic quantities at q (row k), read from the step's problem when there is one."""
        if problem is None or problem.q is None or len(problem.tasks) != len(stack_tasks):
            _evaluated_state(k)
            return
        robot.update(q)  # the scheme may have left the cache elsewhere
        Js = []
        for t_i, (t, rows) in enumerate(zip(stack_tasks, problem.tasks, strict=True)):
            if in_global[t_i]:
                J = problem.J[rows.start:rows.stop]
                Js.append(J if t.weight == 1.0 else J / math.sqrt(t.weight))
            e = problem.errors[rows.start:rows.stop]
            buf.task_errors[k, t_i] = math.sqrt(float(e @ e))
        record_kinematics(buf, k, robot, Js, problem.metric, tcp, hand_fid, gaze)

    def _evaluated_state(k: int) -> None:
        """:func:`_state` by evaluating the tasks (the row of a failed step)."""
        robot.update(q)
        Js = []
        for t_i, t in enumerate(stack_tasks):
            term = t.evaluate(robot)
            if in_global[t_i]:
                Js.append(np.asarray(term.jacobian, float))
            buf.task_errors[k, t_i] = float(np.linalg.norm(term.error))
        record_kinematics(buf, k, robot, Js, scheme.metric(q), tcp, hand_fid, gaze)

    def errors_small(move: Movement) -> bool:
        robot.update(q)
        return all(float(np.linalg.norm(tr.task.evaluate(robot).error)) <= settle_tolerance
                   for tr in move.trajectories)

    for m_index, move in enumerate(moves):
        for i in range(move.steps):
            for tr in move.trajectories:
                tr.task.set_target(tr.target(i + 1))
            dq = record(m_index, False, True)
            q = robot.integrate(q, dq)
        if move.steps == 0:
            for tr in move.trajectories:
                tr.task.set_target(tr.final)
        if move.settle:
            for _ in range(settle_max_steps):
                if errors_small(move):
                    break
                dq = record(m_index, True, True)
                q = robot.integrate(q, dq)
    # The final state, with the step the scheme would take there.
    record(len(moves) - 1, bool(moves[-1].settle and settle_max_steps), False)
    return _finish(buf, labels, levels, names, robot, info)


def _as_movements(trajectories) -> list[Movement]:
    if isinstance(trajectories, Movement):
        return [trajectories]
    items = list(trajectories)
    if not items:
        raise InvalidInputError("simulate needs at least one movement or trajectory")
    if all(isinstance(t, TaskTrajectory) for t in items):
        return [Movement("move", items)]
    if all(isinstance(t, Movement) for t in items):
        return items
    raise InvalidInputError("trajectories must be a Movement, a list of Movements or a list of "
                            "TaskTrajectory objects")

