"""One closed-loop episode: a random stack on one robot, run on one QP back-end.

An episode is drawn from ``(seed, robot, index)`` alone, so every back-end
runs the same episodes (a paired comparison) and a run is reproducible. It
draws 1–5 priority levels of one or two tasks each (every built-in task kind:
translation, orientation, gaze, posture, half-space inequality), reachable
or far targets, fixed or moving targets, a start inside the joint limits or
(:data:`OUTSIDE_SHARE` of the episodes) with some joints beyond a limit, the
identity or the inertia metric, with or without joint speed limits, then
runs ``steps`` closed-loop steps ``q ← q ⊕ δq`` of the ``hqp`` scheme.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

import hqp
from hqp.limits import DEFAULT_MAX_JOINT_STEP

from ..common.robots import ROBOTS, LoadedRobot, load

KINDS = ("translation", "orientation", "gaze", "posture", "half_space")
"""The built-in task kinds an episode draws from."""

OUTSIDE_SHARE = 0.3
"""Share of the episodes that start with some joints beyond a limit."""

FAR_SHARE = 0.3
"""Probability that a task's target is far (out of reach)."""

DT = 0.01
"""Time step [s] of the episodes with joint speed limits."""

CONSECUTIVE_EXCEPTIONS = 3
"""An episode ends after this many steps in a row raised."""

VIOLATION_TOL = 1e-9
"""A configuration leaves its limits when it is more than this outside [rad]."""


@dataclass
class TaskDraw:
    """One task of an episode, in numbers only.

    Attributes:
        kind: One of :data:`KINDS`.
        hand: Index into the robot's hands (frame tasks).
        far: Whether the target is out of reach.
        targets: ``(start, end)`` targets: points (3,), rotations (3, 3) or
            configurations (nq,); for ``half_space`` the plane point (3,) twice.
        normal: Plane normal (3,) (``half_space`` only).
        margin: Clearance [m] (``half_space`` only).
    """

    kind: str
    hand: int
    far: bool
    targets: tuple[np.ndarray, np.ndarray]
    normal: np.ndarray | None = None
    margin: float = 0.0


@dataclass
class EpisodeDraw:
    """Everything random about an episode.

    Attributes:
        robot: Robot name.
        index: Episode index.
        levels: Tasks per level, highest priority first.
        q0: Start configuration (nq,).
        outside: q indices of the joints that start beyond a limit.
        metric: ``"identity"`` or ``"inertia"``.
        dt: Time step [s] (joint speed limits), or None.
        moving: Whether the targets move from their start to their end value.
    """

    robot: str
    index: int
    levels: list[list[TaskDraw]]
    q0: np.ndarray
    outside: np.ndarray
    metric: str
    dt: float | None
    moving: bool

    @property
    def kinds(self) -> list[str]:
        """Every task kind used, in priority order."""
        return [t.kind for lv in self.levels for t in lv]


@dataclass
class EpisodeStats:
    """What one episode on one back-end measured.

    Attributes:
        robot: Robot name.
        backend: QP back-end name.
        index: Episode index.
        steps: Steps attempted.
        exceptions: Exceptions raised by ``scheme.step``, by type name (and the
            solver's status for :class:`hqp.errors.NoSolutionFound`).
        ended_early: Whether the episode ended on :data:`CONSECUTIVE_EXCEPTIONS`.
        degraded: Steps a level's solve degraded (``result.status`` "degraded", alone or
            first among the reasons); the step policies' own statuses (a task not held,
            the linearity check giving up) do not depend on the back-end and are not counted.
        fallbacks: Levels solved by a fallback (a status with "→", or naming
            another back-end than the one asked for).
        retried: Levels the back-end solved on a retry (a status that
            mentions a restart, e.g. a cold restart after a failed warm start).
        nan: Steps whose δq was not finite (returned or raised as
            :class:`hqp.errors.NonFiniteError`).
        inside_start: Whether every joint started inside its limits.
        violation_max: Largest amount q left its limits over the episode
            (inside starts) [rad].
        violation_steps: Steps after which q was more than
            :data:`VIOLATION_TOL` outside its limits (inside starts).
        recovery_increase: Largest step-to-step increase of the distance
            outside the limits of a joint that started outside [rad] (0: it
            never moved further out).
        still_outside: Whether a joint that started outside was still outside
            at the end.
        tangent_excess: Largest amount a step ``|δq_j|`` exceeded
            ``min(v_max_j dt, max_joint_step)`` (:func:`step_limit`) on a
            tangent coordinate [rad or m], over every joint kind (continuous
            and planar joints included) [rad or m]; 0: never.
        tangent_excess_steps: Steps with such an excess above
            :data:`VIOLATION_TOL`.
        step_times: Wall time of each successful ``scheme.step`` [s].
        conditions: The episode's draw in words: ``"levels=3"``, the task
            kinds, the metric, ``"dt"`` or ``"no dt"``, ``"moving"`` or
            ``"fixed"``, ``"inside"`` or ``"outside"`` (for the report's counts).
    """

    robot: str
    backend: str
    index: int
    steps: int = 0
    exceptions: Counter = field(default_factory=Counter)
    ended_early: bool = False
    degraded: int = 0
    fallbacks: int = 0
    retried: int = 0
    nan: int = 0
    inside_start: bool = True
    violation_max: float = 0.0
    violation_steps: int = 0
    recovery_increase: float = 0.0
    still_outside: bool = False
    tangent_excess: float = 0.0
    tangent_excess_steps: int = 0
    step_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    conditions: tuple[str, ...] = ()


def step_limit(robot: hqp.Robot, dt: float | None) -> np.ndarray:
    """Largest ``|δq_j|`` of one step (nv,): ``min(URDF speed · dt, max_joint_step)``.

    Computed from the URDF (:attr:`hqp.Robot.velocity_limit`) and the
    default trust region, independently of :class:`hqp.StepBounds`; a
    free-flyer's coordinates have no default bound (inf).
    """
    limit = np.full(robot.nv, DEFAULT_MAX_JOINT_STEP)
    if dt is not None:
        limit = np.minimum(limit, robot.velocity_limit * dt)
    model = robot.model
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.shortname() == "JointModelFreeFlyer":
            limit[joint.idx_v:joint.idx_v + 6] = np.inf
    return limit


def _tangent_span(robot: hqp.Robot) -> np.ndarray:
    """Range of each tangent coordinate (nv,): ``upper − lower``, 2π where unbounded."""
    span = np.full(robot.nv, 2.0 * np.pi)
    model = robot.model
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq == joint.nv:
            q, v = joint.idx_q, joint.idx_v
            s = robot.upper[q:q + joint.nq] - robot.lower[q:q + joint.nq]
            span[v:v + joint.nv] = np.where(np.isfinite(s), s, 2.0 * np.pi)
    return span


# ----------------------------------------------------------------- drawing
def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return pin.exp3(axis * rng.uniform(0.0, np.pi))


def _far_point(lr: LoadedRobot, rng: np.random.Generator) -> np.ndarray:
    d = rng.normal(size=3)
    return lr.centre + lr.radius * rng.uniform(2.0, 3.0) * d / np.linalg.norm(d)


def _inside_q(lr: LoadedRobot, rng: np.random.Generator) -> np.ndarray:
    return lr.robot.random_configuration(rng, margin=0.05)


def _task_draw(kind: str, lr: LoadedRobot, rng: np.random.Generator, q0: np.ndarray
               ) -> TaskDraw:
    robot, spec = lr.robot, lr.spec
    hand = int(rng.integers(len(spec.hands)))
    point, rot = spec.hands[hand]
    far = bool(rng.random() < FAR_SHARE)
    goals = (_inside_q(lr, rng), _inside_q(lr, rng))
    if kind == "translation":
        targets = tuple(_far_point(lr, rng) if far else robot.frame_pose(g, point).translation
                        for g in goals)
    elif kind == "orientation":
        targets = tuple(_random_rotation(rng) if far else robot.frame_pose(g, rot).rotation
                        for g in goals)
    elif kind == "gaze":
        sight = np.asarray(spec.sight)

        def look(g):
            pose = robot.frame_pose(g, spec.head)
            return pose.translation + pose.rotation @ sight

        targets = tuple(_far_point(lr, rng) if far else look(g) for g in goals)
    elif kind == "posture":
        # Far: a posture up to half a range beyond the limits, in the tangent space
        # (q ⊕ d: continuous joints keep a unit (cos, sin); q + d where nq = nv).
        span = _tangent_span(robot)
        targets = tuple(robot.integrate(g, rng.uniform(-0.5, 0.5, robot.nv) * span) if far
                        else g for g in goals)
    else:  # half_space: start 10 cm inside to 20 cm outside, far: 0.5–1 m outside
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        p0 = robot.frame_pose(q0, point).translation
        depth = rng.uniform(0.5, 1.0) if far else rng.uniform(-0.1, 0.2)
        plane = p0 + depth * normal
        return TaskDraw(kind, hand, far, (plane, plane), normal,
                        float(rng.choice([0.0, 0.02])))
    return TaskDraw(kind, hand, far, targets)


def draw_episode(robot: str, seed: int, index: int, kinds: tuple[str, ...] = KINDS
                 ) -> EpisodeDraw:
    """The episode ``index`` of ``robot`` for ``seed`` (same on every back-end)."""
    lr = load(robot)
    rng = np.random.default_rng([seed, list(ROBOTS).index(robot), index])
    q0 = _inside_q(lr, rng)
    outside = np.zeros(0, dtype=np.int64)
    if rng.random() < OUTSIDE_SHARE and lr.bounded.size:
        n = int(rng.integers(1, min(3, lr.bounded.size) + 1))
        outside = np.sort(rng.choice(lr.bounded, size=n, replace=False))
        for j in outside:
            beyond = rng.uniform(0.02, 0.3)
            q0[j] = lr.robot.upper[j] + beyond if rng.random() < 0.5 else lr.robot.lower[j] - beyond
    levels = []
    for _ in range(int(rng.integers(1, 6))):
        count = 2 if rng.random() < 0.3 else 1
        levels.append([_task_draw(str(rng.choice(kinds)), lr, rng, q0) for _ in range(count)])
    metric = str(rng.choice(["identity", "inertia"]))
    dt = DT if rng.random() < 0.5 else None
    moving = bool(rng.random() < 0.5)
    return EpisodeDraw(robot, index, levels, q0, outside, metric, dt, moving)


# ----------------------------------------------------------------- running
def _build_task(draw: TaskDraw, lr: LoadedRobot, label: str) -> hqp.Task:
    point, rot = lr.spec.hands[draw.hand]
    start = draw.targets[0]
    if draw.kind == "translation":
        return hqp.make_task("translation", point, start, label=label)
    if draw.kind == "orientation":
        return hqp.make_task("orientation", rot, start, label=label)
    if draw.kind == "gaze":
        return hqp.make_task("gaze", lr.spec.head, start, sight_axis=lr.spec.sight,
                             up_axis=lr.spec.up, label=label)
    if draw.kind == "posture":
        return hqp.make_task("posture", start, label=label)
    return hqp.make_task("half_space", point, normal=draw.normal, point=start,
                         margin=draw.margin, label=label)


def _target_at(draw: TaskDraw, a: float):
    """The target at fraction ``a`` in [0, 1] of the move from start to end."""
    t0, t1 = draw.targets
    if draw.kind == "orientation":
        return pin.exp3(a * pin.log3(t1 @ t0.T)) @ t0
    return (1.0 - a) * t0 + a * t1


def _exception_key(exc: Exception) -> str:
    """The type name and, for a QP failure, the solver's status: ``"NoSolutionFound[...]"``."""
    name = type(exc).__name__
    status = str(getattr(exc, "status", "") or "").split(" (")[0].replace(";", ",").strip()
    return f"{name}[{status}]" if status else name


def _retried_levels(result: hqp.StepResult) -> int:
    return sum("restart" in str(lv.status) for lv in result.levels)


def _fallback_levels(result: hqp.StepResult, backend: str, others: tuple[str, ...]) -> int:
    other = [o for o in others if o != backend and o not in backend]
    return sum("→" in str(lv.status) or any(o in str(lv.status) for o in other)
               for lv in result.levels)


def run_episode(draw: EpisodeDraw, backend: str, steps: int,
                backends: tuple[str, ...] = ()) -> EpisodeStats:
    """Run ``steps`` closed-loop steps of the ``hqp`` scheme on ``backend``.

    A step that raises leaves q unchanged: the loop goes on from the last q,
    without a warm start; :data:`CONSECUTIVE_EXCEPTIONS` in a row end the
    episode.

    Args:
        draw: The episode.
        backend: QP back-end name (``hqp.plugins.available("backend")``).
        steps: Steps to run.
        backends: Every back-end name, to recognise a fallback in a level's status.
    """
    lr = load(draw.robot)
    robot = lr.robot
    stats = EpisodeStats(draw.robot, backend, draw.index)
    tasks = [[_build_task(t, lr, f"{t.kind}{i}.{j}") for j, t in enumerate(lv)]
             for i, lv in enumerate(draw.levels)]
    scheme = hqp.make_scheme("hqp", robot, tasks, W=draw.metric, dt=draw.dt, backend=backend)
    pairs = [(tasks[i][j], t) for i, lv in enumerate(draw.levels) for j, t in enumerate(lv)
             if t.kind != "half_space"]
    q = draw.q0.copy()
    stats.inside_start = draw.outside.size == 0
    stats.conditions = (f"levels={len(draw.levels)}", *draw.kinds, f"W={draw.metric}",
                        "dt" if draw.dt else "no dt", "moving" if draw.moving else "fixed",
                        "inside" if stats.inside_start else "outside",
                        *(f"far {t.kind}" for lv in draw.levels for t in lv if t.far))
    outside_prev = robot.limit_violation(q)[draw.outside]
    limit = step_limit(robot, draw.dt)
    times = np.empty(steps)
    n_ok = streak = 0
    for k in range(steps):
        if draw.moving:
            a = k / max(steps - 1, 1)
            a = a * a * (3.0 - 2.0 * a)
            for task, d in pairs:
                task.set_target(_target_at(d, a))
        stats.steps += 1
        t0 = time.perf_counter()
        try:
            result = scheme.step(q)
        except Exception as exc:  # noqa: BLE001 - the benchmark counts every failure
            stats.exceptions[_exception_key(exc)] += 1
            if isinstance(exc, hqp.errors.NonFiniteError):
                stats.nan += 1
            scheme.warm = None  # retry from the last q without the warm start
            streak += 1
            if streak >= CONSECUTIVE_EXCEPTIONS:
                stats.ended_early = True
                break
            continue
        times[n_ok] = time.perf_counter() - t0
        n_ok += 1
        streak = 0
        dq = result.dq
        if not math.isfinite(float(dq @ dq)):
            stats.nan += 1
            continue
        if _solver_degraded(result.status):
            stats.degraded += 1
        stats.fallbacks += _fallback_levels(result, backend, backends)
        stats.retried += _retried_levels(result)
        excess = float(np.max(np.abs(dq) - limit, initial=0.0))
        stats.tangent_excess = max(stats.tangent_excess, excess)
        stats.tangent_excess_steps += excess > VIOLATION_TOL
        q = robot.integrate(q, dq)
        violation = robot.limit_violation(q)
        if stats.inside_start:
            worst = float(violation.max(initial=0.0))
            stats.violation_max = max(stats.violation_max, worst)
            stats.violation_steps += worst > VIOLATION_TOL
        else:
            now = violation[draw.outside]
            stats.recovery_increase = max(stats.recovery_increase,
                                          float(np.max(now - outside_prev)))
            outside_prev = now
    if not stats.inside_start:
        stats.still_outside = bool(np.any(outside_prev > VIOLATION_TOL))
    stats.step_times = times[:n_ok].copy()
    return stats


def run_batch(robot: str, indices: list[int], seed: int, steps: int,
              backends: tuple[str, ...]) -> list[EpisodeStats]:
    """Draw the episodes ``indices`` of ``robot`` and run each on every back-end.

    Module-level and built from plain values, so a worker process can run it.
    """
    out = []
    for i in indices:
        draw = draw_episode(robot, seed, i)
        for backend in backends:
            out.append(run_episode(draw, backend, steps, backends))
    return out


def _solver_degraded(status: str) -> bool:
    """Whether a step's status says a level's solve failed (not only a step policy)."""
    return status == "degraded" or status.startswith("degraded: a level's solve failed")
