"""Per-step speed benchmark (issue 5): hqp's schemes beside placo and pink.

``python -m benchmarks speed`` (or ``python -m benchmarks.speed``) times, in one
process and on one problem, the wall time of a step — solve plus integrate —
of every solver, and writes ``speed.md`` and ``speed.csv`` (plus
``speed_profile.csv``) to the results folder.

The problem
    The manikin (23 dof) tracks a moving reach: the right palm follows a slow
    3-D figure (0.1 m, 400 steps a lap), the right hand's orientation swings
    about a moving axis (up to ~0.5 rad) and the head looks at the hand
    target (its gaze target glides there from straight ahead during the
    first :data:`GAZE_RAMP` steps, inside the warm-up). Three strict
    levels: translation (3 rows), orientation (3) and gaze (3), joint
    limits on. Every solver sees the same target sequence;
    each step asks for the next sample with gain 1 (tracking). A second
    variant swings the orientation :data:`SWING_AT_LIMITS` times wider, which
    keeps the forearm and wrist at their limits (``hqp`` then solves QPs in
    most steps).

The solvers
    * ``global``, ``stack`` (joint limits through the null-space term
      :class:`hqp.JointLimitAvoidance`, the only way these schemes know them)
      and ``hqp`` (joint limits as hard bounds, ``k_lim = 0.5``) on proxsuite
      and on every other installed QP back-end.
    * ``placo (via hqp)``: the ``"placo"`` scheme, if installed.
    * ``placo``: placo's own ``KinematicsSolver`` driven directly: position
      task hard, orientation and axis-align (gaze) tasks soft with weights
      0.1 and 0.01, joint limits on, ``update_kinematics()`` +
      ``solve(True)`` per step. The axis-align task keeps the sight axis on
      the target (2 rows: placo has no look-at task with a roll row); its
      target axis is recomputed from the head position each step, outside
      the timed region. Its Jacobian treats that axis as a fixed world
      direction (the head's translation is ignored); with the target
      0.65–0.8 m from the eyes, that feedback lets placo's gaze diverge for
      a few steps in parts of the lap (with the same directions 20× farther
      away it tracks within 0.01°). A regularisation task (1e-4) is added.
    * ``pink``: ``pink.solve_ik`` with one weighted QP: a ``FrameTask`` on
      ``right_palm`` with position and orientation costs (``right_palm`` has
      the axes of ``right_hand``, so one frame task carries both the
      translation and the orientation task), and :class:`LookAtTask`, a small
      pink task written here with the same three rows as hqp's ``gaze``
      (sight axis on the target plus head roll), because pink has no gaze
      task; costs 1, 0.32 and 0.1 (the square roots of the placo weights);
      ``ConfigurationLimit`` (gain 0.5, as hqp); ``dt = 1`` so the velocity
      is the step; solvers daqp and proxqp at their default settings
      (``safety_break=False``: ProxQP's default tolerance lets q leave its
      limits by ~1e-6 rad, which pink's next check would raise on).

Timing
    ``time.perf_counter_ns`` around the step only (targets are set outside),
    and this thread's CPU clock around the same interval (it leaves out the
    time the process was descheduled, which dominates the wall p95 on a
    loaded machine); the garbage collector is off while timing. After a warm-up, the steps
    are split into blocks and the solvers run their blocks interleaved, in
    a new random order each round, so that slow phases of a shared machine
    spread over all solvers. Medians and 95th percentiles over all timed
    steps. The tracking error (position, orientation, gaze) is sampled every
    few steps, outside the timing, to show that every solver tracks.

Also: growth with the number of levels (1 to 6 on the manikin) and of dof
(manikin 23, Talos reduced 32, a generated 60-dof serial chain), and a
profile of ``stack`` and ``hqp`` (where the time goes, per phase, and
cProfile's top entries).
"""

from __future__ import annotations

import abc
import argparse
import contextlib
import cProfile
import csv
import datetime as _dt
import gc
import logging
import os
import platform
import pstats
import re
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

import hqp
from hqp.qp import available_backends
from hqp.robot import example_robot_urdf

try:  # optional comparators: their rows say "unavailable" when missing
    import pink
    import pink.limits
    import pink.tasks
except ImportError:  # pragma: no cover - depends on the environment
    pink = None
try:
    import placo
except ImportError:  # pragma: no cover - depends on the environment
    placo = None

RESULTS = Path(__file__).resolve().parent / "results"
"""Default output folder."""

PERIOD = 400
"""Steps per lap of the target figure."""

FILTER = hqp.Filter(threshold=0.05, max_damping=0.05)
"""Singular-value filter of every hqp level (a mild one, as in the paper)."""

PLACO_REGULARIZATION = 1e-4
"""Weight of the regularisation task added to placo's solver."""

PLACO_REFERENCE = "placo"
PINK_DAQP = "pink (daqp)"
PINK_PROXQP = "pink (proxqp)"

TARGETS = {
    "stack": 4.0,  # stack's median step <= 4x placo's
    "hqp": 6.0,  # hqp's median step <= 6x placo's
    "pink_speedup": 2.0,  # pink's median step >= 2x hqp's
}


# ---------------------------------------------------------------- problems
@dataclass
class TaskSpec:
    """One task of the benchmark, in library-neutral terms.

    Attributes:
        kind: ``"translation"``, ``"orientation"``, ``"gaze"`` or ``"posture"``.
        frame: Frame name (None for posture).
        targets: Per-step targets: points (K, 3), rotations (K, 3, 3) or,
            for posture, the reference configuration (nq,).
        label: Name in reports.
    """

    kind: str
    frame: str | None
    targets: np.ndarray
    label: str

    def rows(self, nv: int) -> int:
        """Task rows (hqp's definition; posture covers every dof)."""
        return nv if self.kind == "posture" else 3


@dataclass
class Problem:
    """A robot, a start configuration and a priority-ordered list of tasks.

    Attributes:
        name: Name in reports.
        robot: The hqp robot (each runner wraps its model in its own Robot).
        q0: Start configuration (nq,), strictly inside the joint limits.
        tasks: The tasks, highest priority first (one level each).
        urdf: URDF text of the same model for placo (no meshes), or None.
    """

    name: str
    robot: hqp.Robot
    q0: np.ndarray
    tasks: list[TaskSpec]
    urdf: str | None

    @property
    def horizon(self) -> int:
        """Number of target samples available."""
        return len(self.tasks[0].targets)

    def with_levels(self, n: int) -> Problem:
        """The same problem with its first ``n`` tasks only."""
        return Problem(self.name, self.robot, self.q0, self.tasks[:n], self.urdf)


def _figure(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit 3-D figure (K, 3) through the origin at k = 0, and rotation vectors (K, 3)."""
    th = 2.0 * np.pi * k / PERIOD
    offset = np.stack([1.0 - np.cos(th), np.sin(th), 0.5 * np.sin(2.0 * th)], axis=1)
    rotvec = np.stack([0.35 * np.sin(th), 0.25 * np.sin(2.0 * th),
                       0.25 * (1.0 - np.cos(th))], axis=1)
    return offset, rotvec


def _rotations(R0: np.ndarray, rotvecs: np.ndarray) -> np.ndarray:
    return np.array([pin.exp3(w) @ R0 for w in rotvecs])


def _frame_pose(robot: hqp.Robot, q: np.ndarray, frame: str) -> pin.SE3:
    return robot.frame_pose(q, frame)


GAZE_RAMP = 100
"""Steps over which the manikin's gaze target moves from straight ahead onto the hand."""

SWING_AT_LIMITS = 3.0
"""Orientation swing of the "at the limits" variant (× the free reach's):
up to ~1.3 rad, which drives the forearm and wrist into their limits."""


def manikin_problem(horizon: int, swing: float = 1.0) -> Problem:
    """The paper's problem on the manikin, plus three more levels for the level study.

    Levels: right-palm translation, right-hand orientation, gaze on the hand
    target; then (level study only) left-palm translation and left-hand
    orientation (the mirror image of the right), and a posture on every dof.

    Args:
        horizon: Number of target samples (warm-up + timed steps).
        swing: Scale of the hand's orientation swing (1: up to ~0.5 rad,
            joint limits reached now and then; :data:`SWING_AT_LIMITS`: the
            wrist and forearm work at their limits most of the time).
    """
    robot = hqp.manikin()
    q0 = hqp.manikin_rest_configuration(robot)
    k = np.arange(horizon)
    offset, rotvec = _figure(k)
    offset = 0.1 * offset
    rotvec = swing * rotvec
    mirror = np.array([1.0, -1.0, 1.0])
    right = _frame_pose(robot, q0, "right_palm")
    left = _frame_pose(robot, q0, "left_palm")
    points = right.translation + offset
    # The gaze starts (2 cm off) on the sight axis of the rest posture and moves onto
    # the hand target over the first GAZE_RAMP steps, inside the warm-up: a step
    # with gain 1 on the whole initial gaze error would be a jump, not tracking.
    eye = _frame_pose(robot, q0, "head")
    start = (eye.translation + np.linalg.norm(points[0] - eye.translation) * eye.rotation[:, 0]
             + eye.rotation[:, 1:] @ [0.02, 0.02])
    a = np.clip(k / GAZE_RAMP, 0.0, 1.0)[:, None]
    a = a * a * (3.0 - 2.0 * a)  # smoothstep
    gaze = (1.0 - a) * start + a * points
    tasks = [
        TaskSpec("translation", "right_palm", points, "right hand translation"),
        TaskSpec("orientation", "right_hand", _rotations(right.rotation, rotvec),
                 "right hand orientation"),
        TaskSpec("gaze", "head", gaze, "gaze on the hand target"),
        TaskSpec("translation", "left_palm", left.translation + offset * mirror,
                 "left hand translation"),
        # The mirror S R S of exp(w) R0 is exp(-S w) S R0 S.
        TaskSpec("orientation", "left_hand", _rotations(left.rotation, -rotvec * mirror),
                 "left hand orientation"),
        TaskSpec("posture", None, q0.copy(), "posture"),
    ]
    name = "manikin" if swing == 1.0 else f"manikin, orientation swing ×{swing:g}"
    return Problem(name, robot, q0, tasks, robot.urdf)


def _inside(robot: hqp.Robot, q: np.ndarray, margin: float = 0.1) -> np.ndarray:
    lo, hi = robot.lower, robot.upper
    span = np.where(np.isfinite(hi - lo), hi - lo, 2.0 * np.pi)
    return np.clip(q, np.where(np.isfinite(lo), lo + margin * span, -np.inf),
                   np.where(np.isfinite(hi), hi - margin * span, np.inf))


def _generic_problem(name: str, robot: hqp.Robot, q0: np.ndarray, hand: str, head: str,
                     scale: float, horizon: int, urdf: str | None) -> Problem:
    """Hand translation + orientation on one frame, gaze at a point 1 m ahead."""
    k = np.arange(horizon)
    offset, rotvec = _figure(k)
    pose = _frame_pose(robot, q0, hand)
    eye = _frame_pose(robot, q0, head)
    # Turn the figure so that it starts toward the base (inside the workspace).
    inward = -pose.translation / np.linalg.norm(pose.translation)
    side = np.cross(inward, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.cross(inward, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    axes = np.column_stack([inward, side, np.cross(inward, side)])
    points = pose.translation + 0.1 * scale * offset @ axes.T
    # Look 1 m ahead, 2 cm off the sight axis at first (placo's axis-align task is
    # singular when the axes coincide exactly), moving along the same figure.
    look = (eye.translation + eye.rotation[:, 0] + eye.rotation[:, 1:] @ [0.02, 0.02]
            + 0.1 * offset[:, [1, 0, 2]])
    tasks = [
        TaskSpec("translation", hand, points, "hand translation"),
        TaskSpec("orientation", hand, _rotations(pose.rotation, rotvec), "hand orientation"),
        TaskSpec("gaze", head, look, "gaze"),
    ]
    return Problem(name, robot, q0, tasks, urdf)


def _strip_geometry(urdf: str) -> str:
    """URDF text without visual/collision elements (placo would load their meshes)."""
    return re.sub(r"<(visual|collision)\b.*?</\1>", "", urdf, flags=re.S)


def talos_problem(horizon: int) -> Problem | None:
    """Talos (reduced, 32 dof, fixed base) from example-robot-data; None if missing.

    Tasks: right wrist tool frame translation and orientation, gaze of
    ``head_2_link`` (x forward) at a point 1 m ahead.
    """
    path = example_robot_urdf("talos_data/robots/talos_reduced.urdf")
    if path is None:
        return None
    robot = hqp.Robot.from_urdf(path)
    q0 = _inside(robot, robot.neutral())
    urdf = _strip_geometry(Path(path).read_text(encoding="utf-8"))
    return _generic_problem("Talos (reduced)", robot, q0, "wrist_right_ft_tool_link",
                            "head_2_link", 1.0, horizon, urdf)


CHAIN_LINK = 0.03
"""Link length of the generated serial chain [m]."""


def _chain_axis(i: int) -> str:
    return "YXZ"[i % 3]


def chain_model(n: int = 60) -> pin.Model:
    """A serial chain of ``n`` revolute joints (axes y, x, z in turn), built in pinocchio.

    Links of :data:`CHAIN_LINK` m along z, joint limits ±1.5 rad, frames
    ``link<i>``, ``eye`` (on joint ``2n/3``, for the gaze) and ``tip``.
    """
    model = pin.Model()
    joint_types = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}
    parent, parent_frame = 0, 0
    for i in range(n):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, CHAIN_LINK if i else 0.0]))
        jid = model.addJoint(parent, joint_types[_chain_axis(i)](), placement, f"j{i}",
                             np.array([100.0]), np.array([2.0]), np.array([-1.5]),
                             np.array([1.5]))
        inertia = pin.Inertia(0.1, np.array([0.0, 0.0, CHAIN_LINK / 2]), 1e-4 * np.eye(3))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent_frame = model.addFrame(pin.Frame(f"link{i}", jid, parent_frame,
                                                pin.SE3.Identity(), pin.FrameType.BODY))
        if i == (2 * n) // 3:
            model.addFrame(pin.Frame("eye", jid, parent_frame, pin.SE3.Identity(),
                                     pin.FrameType.OP_FRAME))
        parent = jid
    model.addFrame(pin.Frame("tip", parent, parent_frame,
                             pin.SE3(np.eye(3), np.array([0.0, 0.0, CHAIN_LINK])),
                             pin.FrameType.OP_FRAME))
    return model


def chain_urdf(n: int = 60) -> str:
    """The URDF of :func:`chain_model` (for placo, which loads URDF files)."""
    axes = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}
    inertial = (f'<inertial><origin xyz="0 0 {CHAIN_LINK / 2}"/><mass value="0.1"/>'
                '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>')
    parts = ['<?xml version="1.0"?>', '<robot name="chain">', '<link name="base"/>']
    parent = "base"
    for i in range(n):
        z = CHAIN_LINK if i else 0.0
        parts.append(f'<link name="link{i}">{inertial}</link>')
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="link{i}"/><origin xyz="0 0 {z}"/>'
                     f'<axis xyz="{axes[_chain_axis(i)]}"/>'
                     '<limit lower="-1.5" upper="1.5" effort="100" velocity="2"/></joint>')
        if i == (2 * n) // 3:
            parts.append('<link name="eye"/>')
            parts.append(f'<joint name="eye_joint" type="fixed"><parent link="link{i}"/>'
                         '<child link="eye"/></joint>')
        parent = f"link{i}"
    parts.append('<link name="tip"/>')
    parts.append(f'<joint name="tip_joint" type="fixed"><parent link="{parent}"/>'
                 f'<child link="tip"/><origin xyz="0 0 {CHAIN_LINK}"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)


def chain_problem(horizon: int, n: int = 60) -> Problem:
    """The generated ``n``-dof chain (pinocchio model wrapped by ``Robot.from_model``)."""
    robot = hqp.Robot.from_model(chain_model(n))
    q0 = np.array([{"Y": 0.12, "X": 0.06, "Z": 0.03}[_chain_axis(i)] for i in range(n)])
    return _generic_problem(f"serial chain ({n} dof)", robot, q0, "tip", "eye",
                            1.0, horizon, chain_urdf(n))


# ------------------------------------------------------------------ runners
class Evaluator:
    """Tracking errors of a configuration against step ``k``'s targets (untimed)."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.robot = problem.robot
        self.model = problem.robot.model
        self.data = self.model.createData()
        self.ids = {t.frame: self.model.getFrameId(t.frame) for t in problem.tasks if t.frame}

    def __call__(self, q: np.ndarray, k: int) -> tuple[float, float, float, float]:
        """Errors against step ``k``'s targets.

        Returns:
            Position [mm], orientation [deg] and gaze [deg] errors of the
            first such tasks, and the largest joint-limit violation [deg].
        """
        pin.framesForwardKinematics(self.model, self.data, q)
        out = [np.nan, np.nan, np.nan, float(np.degrees(self.robot.limit_violation(q).max()))]
        for t in self.problem.tasks:
            if t.frame is None:
                continue
            pose = self.data.oMf[self.ids[t.frame]]
            if t.kind == "translation" and np.isnan(out[0]):
                out[0] = 1e3 * float(np.linalg.norm(pose.translation - t.targets[k]))
            elif t.kind == "orientation" and np.isnan(out[1]):
                out[1] = float(np.degrees(np.linalg.norm(pin.log3(t.targets[k].T @ pose.rotation))))
            elif t.kind == "gaze" and np.isnan(out[2]):
                d = t.targets[k] - pose.translation
                c = float(pose.rotation[:, 0] @ d / max(np.linalg.norm(d), 1e-12))
                out[2] = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
        return out[0], out[1], out[2], out[3]


def priority_weight(level: int) -> float:
    """Weight of level ``level`` (1-based) for the weighted solvers: 10^-(level-1)."""
    return 10.0 ** -(level - 1)


class Runner(abc.ABC):
    """One solver on one problem, stepping along the shared target sequence.

    Attributes:
        label: Row name.
        k: Index of the next target sample.
        qp_steps: Steps in which a QP ran (hqp only; others always solve one).
        backend_steps: Steps in which the QP back-end was called (hqp: the
            QPs the warm-started active set did not settle).
    """

    label: str = ""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.k = 0
        self.qp_steps = 0
        self.backend_steps = 0
        self.evaluate = Evaluator(problem)

    def step(self) -> tuple[int, int]:
        """Set step ``k``'s targets, take one timed step.

        Returns:
            The wall time and the CPU time of this thread [ns] of the timed
            region (:meth:`advance`); the CPU clock excludes the time the
            thread was descheduled (~0.8 µs of its own reading cost included).
        """
        self.prepare()
        c0 = time.thread_time_ns()
        w0 = time.perf_counter_ns()
        self.advance()
        w1 = time.perf_counter_ns()
        c1 = time.thread_time_ns()
        self.finish()
        self.k += 1
        return w1 - w0, c1 - c0

    @abc.abstractmethod
    def prepare(self) -> None:
        """Untimed: set step ``k``'s targets."""

    @abc.abstractmethod
    def advance(self) -> None:
        """Timed: solve the step and integrate it (kinematics included)."""

    def finish(self) -> None:  # noqa: B027 - optional hook
        """Untimed: bookkeeping after the step."""

    @abc.abstractmethod
    def configuration(self) -> np.ndarray:
        """The current configuration in the hqp robot's layout (nq,)."""

    def errors(self) -> tuple[float, float, float, float]:
        """Tracking errors after the last step (see :class:`Evaluator`)."""
        return self.evaluate(self.configuration(), self.k - 1)


class HqpRunner(Runner):
    """An hqp scheme: ``scheme.step(q)`` then ``robot.integrate``.

    Args:
        problem: The problem.
        scheme: Scheme name for :func:`hqp.make_scheme`.
        label: Row name.
        **options: Scheme options.
    """

    def __init__(self, problem: Problem, scheme: str, label: str, **options):
        super().__init__(problem)
        self.label = label
        self.robot = hqp.Robot.from_model(problem.robot.model, urdf=problem.robot.urdf)
        self.q = problem.q0.copy()
        self.tasks = [self._task(spec) for spec in problem.tasks]
        self.scheme = hqp.make_scheme(scheme, self.robot, [[t] for t in self.tasks], **options)
        self.profiler: cProfile.Profile | None = None
        """When set, enabled around the timed region only."""

    def _task(self, spec: TaskSpec) -> hqp.Task:
        if spec.kind == "posture":
            return hqp.make_task("posture", target=spec.targets, label=spec.label)
        task = hqp.make_task(spec.kind, spec.frame, target=spec.targets[0], label=spec.label)
        if spec.kind == "gaze":
            # Keep the head roll of the start posture, then aim at the target.
            task.set_target_from_configuration(self.robot, self.q)
            task.set_target(spec.targets[0])
        return task

    def prepare(self) -> None:
        """See :meth:`Runner.prepare`."""
        for spec, task in zip(self.problem.tasks, self.tasks, strict=True):
            if spec.kind != "posture":
                task.set_target(spec.targets[self.k])
        if self.profiler is not None:
            self.profiler.enable()

    def advance(self) -> None:
        """``scheme.step(q)`` and ``robot.integrate``."""
        self.result = self.scheme.step(self.q)
        self.q = self.robot.integrate(self.q, self.result.dq)

    def finish(self) -> None:
        """Count the steps in which a QP ran."""
        if self.profiler is not None:
            self.profiler.disable()
        reports = list(self.result.levels)
        reg = self.result.extras.get("regularization")
        if reg is not None:
            reports.append(reg)
        if any(not getattr(lv, "qp_skipped", True) for lv in reports):
            self.qp_steps += 1
        if any(not getattr(lv, "qp_skipped", True)
               and not getattr(lv, "status", "").startswith("active set") for lv in reports):
            self.backend_steps += 1

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return self.q


if pink is not None:

    class LookAtTask(pink.tasks.Task):
        """A pink task with the rows of hqp's ``gaze`` (``look_at`` mode).

        With ``n`` the unit vector from the frame origin to the target in
        frame axes, sight axis ``a = x``, up ``u = z`` and lateral
        ``l = u × a = y``: ``e = (lᵀn, uᵀn, z_worldᵀ R l − roll)``, with its
        exact Jacobian from the frame's local Jacobian. Pink has no gaze
        task; this one uses only pink's public ``Task`` and ``Configuration``
        API. The error and Jacobian are computed once per configuration.

        Args:
            frame: Frame name.
            cost: Cost of the three rows [cost / unit].
            roll: Target height of the lateral axis (0: head upright).
        """

        def __init__(self, frame: str, cost: float, roll: float = 0.0):
            super().__init__(cost=float(cost), gain=1.0, lm_damping=0.0)
            self.frame = frame
            self.roll = float(roll)
            self.target = np.array([1.0, 0.0, 0.0])
            self._key: bytes | None = None
            self._terms: tuple[np.ndarray, np.ndarray] | None = None

        def set_target(self, point: np.ndarray) -> None:
            """Set the point to look at, in the world [m]."""
            self.target = np.asarray(point, dtype=float).copy()
            self._key = None

        def _compute(self, configuration) -> tuple[np.ndarray, np.ndarray]:
            key = configuration.q.tobytes()
            if key == self._key and self._terms is not None:
                return self._terms
            pose = configuration.get_transform_frame_to_world(self.frame)
            R = pose.rotation
            v = R.T @ (self.target - pose.translation)
            dist = float(np.linalg.norm(v))
            n = v / dist
            J = configuration.get_frame_jacobian(self.frame)  # LOCAL, (6, nv)
            dv = _skew(v) @ J[3:] - J[:3]  # d(Rᵀ(t − o))
            dn = (dv - np.outer(n, n @ dv)) / dist
            lateral = R[:, 1]
            error = np.array([n[1], n[2], lateral[2] - self.roll])
            roll_row = -(_skew(lateral) @ (R @ J[3:]))[2]
            jacobian = np.vstack([dn[1], dn[2], roll_row])
            self._key, self._terms = key, (error, jacobian)
            return self._terms

        def compute_error(self, configuration) -> np.ndarray:
            """Task error (3,)."""
            return self._compute(configuration)[0]

        def compute_jacobian(self, configuration) -> np.ndarray:
            """Task Jacobian (3, nv)."""
            return self._compute(configuration)[1]

        def __repr__(self) -> str:
            return f"LookAtTask(frame={self.frame!r}, cost={self.cost})"

else:  # pragma: no cover
    LookAtTask = None  # type: ignore[assignment,misc]


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class PinkRunner(Runner):
    """pink: one weighted QP per step (``solve_ik``), then ``integrate_inplace``.

    Args:
        problem: The problem.
        solver: qpsolvers name (``"daqp"``, ``"proxqp"``).
    """

    def __init__(self, problem: Problem, solver: str):
        super().__init__(problem)
        if pink is None:
            raise RuntimeError("pink is not installed (pip install pin-pink)")
        self.label = f"pink ({solver})"
        self.solver = solver
        model = problem.robot.model
        self.config = pink.Configuration(model, model.createData(), problem.q0.copy())
        self.limits = [pink.limits.ConfigurationLimit(model, config_limit_gain=0.5)]
        self.setters: list[Callable[[int], None]] = []
        self.tasks: list = []
        self._build(problem)

    def _build(self, problem: Problem) -> None:
        specs = problem.tasks
        i = 0
        while i < len(specs):
            spec, cost = specs[i], np.sqrt(priority_weight(i + 1))
            nxt = specs[i + 1] if i + 1 < len(specs) else None
            if (spec.kind == "translation" and nxt is not None and nxt.kind == "orientation"
                    and self._same_axes(spec.frame, nxt.frame)):
                # One frame task: position on the TCP frame, orientation of its axes.
                task = pink.tasks.FrameTask(spec.frame, position_cost=cost,
                                            orientation_cost=np.sqrt(priority_weight(i + 2)))
                self.setters.append(self._frame_setter(task, spec.targets, nxt.targets))
                i += 2
            elif spec.kind == "translation":
                task = pink.tasks.FrameTask(spec.frame, position_cost=cost, orientation_cost=0.0)
                self.setters.append(self._frame_setter(task, spec.targets, None))
                i += 1
            elif spec.kind == "orientation":
                task = pink.tasks.FrameTask(spec.frame, position_cost=0.0, orientation_cost=cost)
                self.setters.append(self._frame_setter(task, None, spec.targets))
                i += 1
            elif spec.kind == "gaze":
                R = self.config.get_transform_frame_to_world(spec.frame).rotation
                task = LookAtTask(spec.frame, cost, roll=float(R[2, 1]))
                self.setters.append(lambda k, t=task, s=spec: t.set_target(s.targets[k]))
                i += 1
            else:  # posture
                task = pink.tasks.PostureTask(cost=cost)
                task.set_target(spec.targets)
                i += 1
            self.tasks.append(task)

    def _same_axes(self, a: str, b: str) -> bool:
        Ra = self.config.get_transform_frame_to_world(a).rotation
        Rb = self.config.get_transform_frame_to_world(b).rotation
        return bool(np.allclose(Ra, Rb, atol=1e-9))

    @staticmethod
    def _frame_setter(task, points: np.ndarray | None,
                      rotations: np.ndarray | None) -> Callable[[int], None]:
        def set_target(k: int) -> None:
            R = np.eye(3) if rotations is None else rotations[k]
            p = np.zeros(3) if points is None else points[k]
            task.set_target(pin.SE3(R, p))
        return set_target

    def prepare(self) -> None:
        """See :meth:`Runner.prepare`."""
        for setter in self.setters:
            setter(self.k)
        # safety_break=False: ProxQP's default tolerance lets q leave its limits by a
        # few 1e-6 rad, which pink's check would turn into an exception; its warning
        # is silenced (the limit violation is reported with the tracking errors).
        self._muted = logging.root.manager.disable
        logging.disable(logging.WARNING)

    def advance(self) -> None:
        """``solve_ik`` and ``integrate_inplace`` (which runs the kinematics)."""
        velocity = pink.solve_ik(self.config, self.tasks, 1.0, solver=self.solver,
                                 limits=self.limits, safety_break=False)
        self.config.integrate_inplace(velocity, 1.0)

    def finish(self) -> None:
        """Restore logging."""
        logging.disable(self._muted)
        self.qp_steps += 1
        self.backend_steps += 1

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return np.asarray(self.config.q)


class PlacoRunner(Runner):
    """placo's own ``KinematicsSolver``: ``update_kinematics()`` + ``solve(True)``.

    The first task is hard, the others soft with :func:`priority_weight`;
    joint limits on, floating base masked.
    """

    label = PLACO_REFERENCE

    def __init__(self, problem: Problem):
        super().__init__(problem)
        if placo is None:
            raise RuntimeError("placo is not installed (pip install placo)")
        if problem.urdf is None:
            raise RuntimeError("no URDF for placo")
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "robot.urdf"
            path.write_text(problem.urdf, encoding="utf-8")
            self.robot = placo.RobotWrapper(str(path), placo.Flags.ignore_collisions)
        model = problem.robot.model
        names = [model.names[j] for j in range(1, model.njoints)]
        for name in names:
            idx = model.joints[model.getJointId(name)].idx_q
            self.robot.set_joint(name, float(problem.q0[idx]))
        pmodel = self.robot.model
        self.index = np.array([pmodel.joints[pmodel.getJointId(model.names[j])].idx_q
                               for j in range(1, model.njoints)])
        self.robot.update_kinematics()
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        # A small regularisation (‖δq‖², soft): without it the soft tasks are
        # undamped and a near-singular axis-align row throws the arm in one step.
        self.solver.add_regularization_task(PLACO_REGULARIZATION)
        self.setters: list[Callable[[int], None]] = []
        for i, spec in enumerate(problem.tasks):
            self._add(i, spec, names)

    def _add(self, i: int, spec: TaskSpec, names: list[str]) -> None:
        s = self.solver
        if spec.kind == "translation":
            task = s.add_position_task(spec.frame, spec.targets[0])
            self.setters.append(lambda k, t=task, x=spec.targets: setattr(t, "target_world", x[k]))
        elif spec.kind == "orientation":
            task = s.add_orientation_task(spec.frame, spec.targets[0])
            self.setters.append(lambda k, t=task, x=spec.targets:
                                setattr(t, "R_world_frame", x[k]))
        elif spec.kind == "gaze":
            task = s.add_axisalign_task(spec.frame, np.array([1.0, 0.0, 0.0]),
                                        self._direction(spec.frame, spec.targets[0]))
            self.setters.append(lambda k, t=task, f=spec.frame, x=spec.targets:
                                setattr(t, "targetAxis_world", self._direction(f, x[k])))
        else:
            task = s.add_joints_task()
            task.set_joints({n: float(spec.targets[j]) for j, n in enumerate(names)})
        task.configure(spec.label, "hard" if i == 0 else "soft", priority_weight(i + 1))

    def _direction(self, frame: str, point: np.ndarray) -> np.ndarray:
        eye = self.robot.get_T_world_frame(frame)[:3, 3]
        d = point - eye
        return d / np.linalg.norm(d)

    def prepare(self) -> None:
        """Untimed kinematics for the gaze direction, then the targets."""
        self.robot.update_kinematics()
        for setter in self.setters:
            setter(self.k)

    def advance(self) -> None:
        """``update_kinematics()`` (timed again, as every solver's) + ``solve(True)``."""
        self.robot.update_kinematics()
        self.solver.solve(True)

    def finish(self) -> None:
        """Count the QP."""
        self.qp_steps += 1
        self.backend_steps += 1

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return np.asarray(self.robot.state.q)[self.index]


# ------------------------------------------------------------- measurement
@dataclass
class Timing:
    """The measured steps of one runner.

    Attributes:
        label: Solver name.
        times_ns: Wall time of the timed steps [ns].
        cpu_ns: Thread CPU time of the same steps [ns].
        qp_steps: Timed steps in which a QP ran.
        backend_steps: Timed steps in which the QP back-end was called.
        errors: Sampled tracking errors (n, 4): position [mm], orientation
            [deg], gaze [deg], largest joint-limit violation [deg].
        status: ``"ok"``, ``"unavailable: ..."`` or ``"failed: ..."``.
    """

    label: str
    times_ns: list[int] = field(default_factory=list)
    cpu_ns: list[int] = field(default_factory=list)
    qp_steps: int = 0
    backend_steps: int = 0
    errors: list[tuple[float, float, float, float]] = field(default_factory=list)
    status: str = "ok"

    @property
    def ok(self) -> bool:
        """True when the runner ran every step."""
        return self.status == "ok" and bool(self.times_ns)

    def stat(self, name: str, clock: str = "wall") -> float:
        """``median``, ``p95``, ``mean``, ``min`` or ``max`` of the step time [µs]; nan if none.

        Args:
            name: The statistic.
            clock: ``"wall"`` or ``"cpu"`` (this thread's CPU time).
        """
        data = self.times_ns if clock == "wall" else self.cpu_ns
        if not data:
            return float("nan")
        t = np.asarray(data, dtype=float) / 1e3
        return float({"median": np.median, "p95": lambda a: np.percentile(a, 95),
                      "mean": np.mean, "min": np.min, "max": np.max}[name](t))

    @property
    def qp_fraction(self) -> float:
        """Fraction of the timed steps in which a QP ran (nan if none timed)."""
        return self.qp_steps / len(self.times_ns) if self.times_ns else float("nan")

    @property
    def backend_fraction(self) -> float:
        """Fraction of the timed steps in which the QP back-end was called."""
        return self.backend_steps / len(self.times_ns) if self.times_ns else float("nan")

    def error(self, i: int) -> float:
        """Mean sampled tracking error ``i`` (0 mm, 1 deg, 2 deg); 3: the largest violation."""
        vals = [e[i] for e in self.errors if np.isfinite(e[i])]
        if not vals:
            return float("nan")
        return float(np.max(vals) if i == 3 else np.mean(vals))


Factory = Callable[[], Runner]
Key = tuple[str, str]
"""(case, solver)."""


@contextlib.contextmanager
def _gc_off() -> Iterator[None]:
    was = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def measure(factories: dict[Key, Factory], steps: int, warmup: int, rounds: int,
            seed: int = 0, error_every: int = 5, log: Callable[[str], None] = print
            ) -> dict[Key, Timing]:
    """Build every runner, warm each up, then time them in interleaved blocks.

    Args:
        factories: (case, solver) -> zero-argument runner constructor.
        steps: Timed steps per runner.
        warmup: Untimed steps per runner first (along the same targets).
        rounds: Number of blocks the timed steps are split into; each round
            runs one block of every runner, in a fresh random order.
        seed: Seed of the block order.
        error_every: Sample the tracking error every this many timed steps.
        log: Progress printer.

    Returns:
        (case, solver) -> timing, in the factories' order. A runner that
        cannot be built (or fails during its warm-up) is ``unavailable``;
        one that raises mid-run is ``failed`` and keeps the steps it timed.
    """
    out = {key: Timing(key[1]) for key in factories}
    runners: dict[Key, Runner] = {}
    for key, make in factories.items():
        try:
            runner = make()
            for _ in range(warmup):
                runner.step()
            runners[key] = runner
        except Exception as exc:  # noqa: BLE001 - report any comparator failure as a row
            out[key].status = f"unavailable: {type(exc).__name__}: {_short(exc)}"
            log(f"  {key[0]} | {key[1]}: {out[key].status}")
    rng = np.random.default_rng(seed)
    rounds = max(1, min(rounds, steps))
    blocks = np.diff(np.linspace(0, steps, rounds + 1).astype(int))
    with _gc_off():
        for size in blocks:
            order = list(runners)
            rng.shuffle(order)
            for key in order:
                runner, timing = runners.get(key), out[key]
                if runner is None:
                    continue
                qp_before, backend_before = runner.qp_steps, runner.backend_steps
                try:
                    for _ in range(size):
                        wall, cpu = runner.step()
                        timing.times_ns.append(wall)
                        timing.cpu_ns.append(cpu)
                        if len(timing.times_ns) % error_every == 0:
                            timing.errors.append(runner.errors())
                except Exception as exc:  # noqa: BLE001
                    timing.status = f"failed: {type(exc).__name__}: {_short(exc)}"
                    log(f"  {key[0]} | {key[1]}: {timing.status}")
                    runners.pop(key)
                timing.qp_steps += runner.qp_steps - qp_before
                timing.backend_steps += runner.backend_steps - backend_before
    return out


def _short(exc: BaseException, n: int = 160) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= n else text[: n - 3] + "..."


@dataclass
class Case:
    """Rows measured together on one problem.

    Attributes:
        section: ``"main"``, ``"levels"`` or ``"dof"``.
        name: Case name (the problem, or the number of levels).
        nv: Degrees of freedom.
        rows: Task rows (hqp's count).
        timings: Solver -> timing.
    """

    section: str
    name: str
    nv: int
    rows: int
    timings: dict[str, Timing]

    def median(self, solver: str) -> float:
        """Median step of ``solver`` [µs], nan when it did not run."""
        t = self.timings.get(solver)
        return t.stat("median") if t is not None and t.ok else float("nan")


def run_cases(section: str, groups: Sequence[tuple[str, Problem, dict[str, Factory]]],
              args: argparse.Namespace, seed: int, log: Callable[[str], None]) -> list[Case]:
    """Measure every (case, solver) of ``groups`` in one interleaved schedule."""
    factories = {(name, label): f for name, _p, fs in groups for label, f in fs.items()}
    timings = measure(factories, args.steps, args.warmup, args.rounds, seed, log=log)
    return [Case(section, name, p.robot.nv, sum(t.rows(p.robot.nv) for t in p.tasks),
                 {label: timings[(name, label)] for label in fs}) for name, p, fs in groups]


def _stack_factory(problem: Problem, scheme: str = "stack") -> Factory:
    return lambda: HqpRunner(problem, scheme, scheme, filter=FILTER,
                             null_space=hqp.JointLimitAvoidance())


def _backend_label(backend: str) -> str:
    """Row label of an hqp back-end: ``hqp``, ``hqp (daqp)``, ``hqp (qpsolvers daqp)``."""
    if backend == "proxsuite":
        return "hqp"
    return f"hqp ({backend.replace('qpsolvers:', 'qpsolvers ')})"


def _hqp_factory(problem: Problem, backend: str = "proxsuite") -> Factory:
    label = _backend_label(backend)
    return lambda: HqpRunner(problem, "hqp", label, filter=FILTER, backend=backend)


def main_factories(problem: Problem, backends: Sequence[str]) -> dict[str, Factory]:
    """Every solver of the main table on ``problem``."""
    out: dict[str, Factory] = {
        PLACO_REFERENCE: lambda: PlacoRunner(problem),
        "placo (via hqp)": lambda: HqpRunner(problem, "placo", "placo (via hqp)"),
        PINK_DAQP: lambda: PinkRunner(problem, "daqp"),
        PINK_PROXQP: lambda: PinkRunner(problem, "proxqp"),
        "global": _stack_factory(problem, "global"),
        "stack": _stack_factory(problem),
    }
    for backend in backends:
        label = _backend_label(backend)
        out[label] = _hqp_factory(problem, backend)
    return out


def scaling_factories(problem: Problem) -> dict[str, Factory]:
    """stack, hqp (proxsuite) and placo on ``problem``."""
    return {"stack": _stack_factory(problem), "hqp": _hqp_factory(problem),
            "placo": lambda: PlacoRunner(problem)}


def _ordered_backends() -> list[str]:
    names = available_backends()
    return sorted(names, key=lambda b: (b != "proxsuite", b))


# --------------------------------------------------------------- profiling
class PhaseTimer:
    """Exclusive wall time per phase, from wrapped callables (nesting-aware)."""

    def __init__(self) -> None:
        self.exclusive: dict[str, int] = defaultdict(int)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[int] = []

    def wrap(self, phase: str, fn: Callable) -> Callable:
        """``fn`` timed as ``phase``; time spent in wrapped callees is theirs."""

        def timed(*args, **kwargs):
            t0 = time.perf_counter_ns()
            self._stack.append(0)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter_ns() - t0
                inner = self._stack.pop()
                self.exclusive[phase] += elapsed - inner
                self.calls[phase] += 1
                if self._stack:
                    self._stack[-1] += elapsed

        return timed


PHASES = (
    ("step", "step overhead (input checks, result, finiteness check)"),
    ("kinematics", "kinematics: robot.update (FK + joint Jacobians)"),
    ("frame_jacobian", "task evaluation: robot.frame_jacobian (plugins; the built-in tasks "
                       "call pinocchio directly, counted in the next rows)"),
    ("task_kernels", "task evaluation: compiled task arithmetic (tasks/_kernels.py)"),
    ("tasks", "task evaluation: build_levels, the tasks' Python and their pinocchio calls"),
    ("limits", "joint limits: step bounds / null-space term"),
    ("kernel", "compiled cascade (hqp.kernel: SVDs, steps, active-set QPs)"),
    ("svd", "SVDs of the numpy path (hqp.linalg.svd)"),
    ("qp", "QP back-end calls (set-up + solve)"),
    ("cascade", "cascade, rest (Python glue, reports; the numpy QP path)"),
    ("integrate", "integrate: robot.integrate"),
)


@contextlib.contextmanager
def _instrumented(runner: HqpRunner, timer: PhaseTimer) -> Iterator[None]:
    """Wrap the runner's robot and scheme (instance attributes) and the SVD helper."""
    scheme, robot = runner.scheme, runner.robot
    patches: list[tuple[object, str, object]] = []

    def patch(obj: object, attr: str, phase: str) -> None:
        fn = getattr(obj, attr, None)
        if callable(fn):
            patches.append((obj, attr, obj.__dict__.get(attr, _MISSING)
                            if hasattr(obj, "__dict__") else _MISSING))
            setattr(obj, attr, timer.wrap(phase, fn))

    patch(scheme, "step", "step")
    patch(robot, "update", "kinematics")
    patch(robot, "_update_checked", "kinematics")
    patch(robot, "frame_jacobian", "frame_jacobian")
    patch(robot, "integrate", "integrate")
    patch(scheme, "build_levels", "tasks")
    patch(scheme, "_solve", "cascade")
    if getattr(scheme, "null_space", None) is not None:
        patch(scheme, "null_space", "limits")
    if getattr(scheme, "bounds", None) is not None:
        patch(scheme, "bounds", "limits")
    backend = getattr(scheme, "backend", None)
    if backend is not None:
        patch(backend, "solve", "qp")
    modules = [sys.modules.get(m) for m in ("hqp.schemes.stack", "hqp.schemes.hqp",
                                            "hqp.schemes.global_")]
    for mod in modules:
        if mod is not None and callable(getattr(mod, "svd", None)):
            patches.append((mod, "svd", mod.svd))
            mod.svd = timer.wrap("svd", mod.svd)
    # Module attributes looked up at call time: the compiled cascade, its
    # active-set QP on the numpy path, and the task kernels where tasks use them.
    for mod_name, attr, phase in (("hqp.kernel", "cascade", "kernel"),
                                  ("hqp.kernel", "active_set_qp", "kernel"),
                                  ("tasks._frame", "point_terms_into", "task_kernels"),
                                  ("tasks.orientation", "orientation_terms_into",
                                   "task_kernels"),
                                  ("tasks.gaze", "gaze_terms_into", "task_kernels")):
        mod = sys.modules.get(mod_name)
        if mod is not None and callable(getattr(mod, attr, None)):
            patches.append((mod, attr, getattr(mod, attr)))
            setattr(mod, attr, timer.wrap(phase, getattr(mod, attr)))
    try:
        yield
    finally:
        for obj, attr, old in reversed(patches):
            if old is _MISSING:
                with contextlib.suppress(AttributeError):
                    delattr(obj, attr)
            else:
                setattr(obj, attr, old)


_MISSING = object()


@dataclass
class Profile:
    """Where one scheme's step goes.

    Attributes:
        label: Scheme row name.
        steps: Profiled steps.
        phases: Phase key -> mean exclusive time per step [µs].
        plain_mean: Mean step time without instrumentation [µs].
        top: cProfile's top entries: (function, calls per step, tottime per
            step [µs], cumtime per step [µs]).
        qp_fraction: Fraction of steps in which a QP ran.
    """

    label: str
    steps: int
    phases: dict[str, float]
    plain_mean: float
    top: list[tuple[str, float, float, float]]
    qp_fraction: float

    @property
    def total(self) -> float:
        """Sum of the phases [µs per step] (instrumented)."""
        return float(sum(self.phases.values()))


def profile_scheme(label: str, make: Callable[[], HqpRunner], steps: int, warmup: int,
                   top: int = 15) -> Profile:
    """Phase breakdown and cProfile top entries of one hqp scheme.

    Three passes over the same ``steps`` (after ``warmup``), each on a fresh
    runner: plain timing, wrapped phases (:class:`PhaseTimer`), cProfile.

    Args:
        label: Name in the report.
        make: Runner constructor.
        steps: Steps per pass.
        warmup: Untimed steps before each pass.
        top: Number of cProfile entries kept.
    """
    def fresh() -> HqpRunner:
        runner = make()
        for _ in range(warmup):
            runner.step()
        return runner

    runner = fresh()
    with _gc_off():
        plain = [runner.step()[0] for _ in range(steps)]
    runner = fresh()
    timer = PhaseTimer()
    qp_before = runner.qp_steps
    with _instrumented(runner, timer), _gc_off():
        for _ in range(steps):
            runner.step()
    qp_fraction = (runner.qp_steps - qp_before) / steps
    phases = {key: timer.exclusive.get(key, 0) / steps / 1e3 for key, _ in PHASES}
    runner = fresh()
    prof = cProfile.Profile()
    runner.profiler = prof
    with _gc_off():
        for _ in range(steps):
            runner.step()
    stats = pstats.Stats(prof)
    rows = []
    entries = stats.stats.items()  # type: ignore[attr-defined]
    for (path, line, func), (_cc, nc, tt, ct, _callers) in entries:
        rows.append((_function_name(path, line, func), nc / steps, tt / steps * 1e6,
                     ct / steps * 1e6))
    rows.sort(key=lambda r: -r[2])
    return Profile(label, steps, phases, float(np.mean(plain)) / 1e3, rows[:top],
                   qp_fraction)


def _function_name(path: str, line: int, func: str) -> str:
    if path == "~":
        return func.strip("<>")
    p = Path(path)
    parts = p.parts
    for anchor in ("hqp", "tasks", "benchmarks", "numpy", "scipy", "pinocchio", "qpsolvers"):
        if anchor in parts:
            i = len(parts) - 1 - parts[::-1].index(anchor)
            return f"{'/'.join(parts[i:])}:{line}({func})"
    return f"{p.name}:{line}({func})"


# ------------------------------------------------------------------ report
def machine_info() -> dict[str, str]:
    """Platform, CPU, load, library versions and BLAS/thread environment variables."""
    info = {
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": _cpu_model(),
        "cores": f"{os.cpu_count()} (usable by this process: {_usable_cores()})",
        "load average (1, 5, 15 min)": ", ".join(f"{x:.2f}" for x in _loadavg()),
    }
    for dist, mod in (("numpy", "numpy"), ("pin", "pinocchio"), ("placo", "placo"),
                      ("pin-pink", "pink"), ("proxsuite", "proxsuite"), ("qpsolvers", "qpsolvers"),
                      ("daqp", "daqp"), ("scipy", "scipy")):
        try:
            info[mod] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            info[mod] = "not installed"
    info["numpy BLAS"] = _numpy_blas()
    keys = sorted(k for k in os.environ
                  if re.match(r"^(OPENBLAS|OMP|MKL|BLIS|GOTO|VECLIB|NUMEXPR)_", k))
    info["BLAS/thread env vars"] = ", ".join(f"{k}={os.environ[k]}" for k in keys) or "none set"
    return info


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _usable_cores() -> int | str:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return "?"


def _loadavg() -> tuple[float, float, float]:
    try:
        return os.getloadavg()
    except OSError:
        return (float("nan"),) * 3


def _numpy_blas() -> str:
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        return f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except Exception:  # noqa: BLE001 - older numpy
        return "?"


def _command(argv: Sequence[str]) -> str:
    return " ".join(["python -m benchmarks speed", *argv])


def _fmt(x: float, digits: int = 1) -> str:
    return "—" if not np.isfinite(x) else f"{x:,.{digits}f}"


def _ratio(a: float, b: float) -> float:
    return a / b if np.isfinite(a) and np.isfinite(b) and b > 0 else float("nan")


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines



def _refs(case: Case) -> dict[str, float]:
    return {k: case.median(k) for k in (PLACO_REFERENCE, PINK_DAQP, PINK_PROXQP)}


MAIN_HEADER = ["solver", "median µs", "p95 µs", "min µs", "max µs", "CPU median µs",
               "CPU p95 µs", "× placo", "× pink daqp", "× pink proxqp", "QP steps %",
               "back-end %", "pos err mm", "ori err °", "gaze err °", "limit viol. °", "status"]


def main_rows(case: Case) -> list[list[str]]:
    """The main table's rows for one case (markdown cells, :data:`MAIN_HEADER`)."""
    ref = _refs(case)
    rows = []
    for t in case.timings.values():
        med = t.stat("median")
        rows.append([
            t.label, _fmt(med), _fmt(t.stat("p95")), _fmt(t.stat("min")), _fmt(t.stat("max"), 0),
            _fmt(t.stat("median", "cpu")), _fmt(t.stat("p95", "cpu")),
            _fmt(_ratio(med, ref[PLACO_REFERENCE]), 2), _fmt(_ratio(med, ref[PINK_DAQP]), 2),
            _fmt(_ratio(med, ref[PINK_PROXQP]), 2), _fmt(100.0 * t.qp_fraction, 0),
            _fmt(100.0 * t.backend_fraction, 0), _fmt(t.error(0), 2), _fmt(t.error(1), 2),
            _fmt(t.error(2), 2), _fmt(t.error(3), 2),
            t.status if t.status != "ok" else f"ok ({len(t.times_ns)} steps)",
        ])
    return rows


def verdicts(case: Case) -> list[tuple[str, float, float, bool | None]]:
    """Issue 5's targets on one case: (statement, median ratio, p95 ratio, met or None)."""
    def get(label: str, stat: str) -> float:
        t = case.timings.get(label)
        return t.stat(stat) if t is not None and t.ok else float("nan")

    out = []
    for label in ("stack", "hqp"):
        limit = TARGETS[label]
        r = _ratio(get(label, "median"), get(PLACO_REFERENCE, "median"))
        r95 = _ratio(get(label, "p95"), get(PLACO_REFERENCE, "p95"))
        out.append((f"`{label}` step ≤ {limit:g}× placo's", r, r95,
                    None if not np.isfinite(r) else bool(r <= limit)))
    for pink_label in (PINK_DAQP, PINK_PROXQP):
        r = _ratio(get(pink_label, "median"), get("hqp", "median"))
        r95 = _ratio(get(pink_label, "p95"), get("hqp", "p95"))
        out.append((f"`hqp` (3 strict levels) ≥ {TARGETS['pink_speedup']:g}× faster than "
                    f"{pink_label} (ratio pink / hqp)", r, r95,
                    None if not np.isfinite(r) else bool(r >= TARGETS["pink_speedup"])))
    return out


def _verdict_lines(case: Case) -> list[str]:
    lines = []
    for text, r, r95, met in verdicts(case):
        state = ("unknown (a solver is missing)" if met is None
                 else "**met**" if met else "**not met**")
        lines.append(f"- {text}: median ratio {_fmt(r, 2)}, p95 ratio {_fmt(r95, 2)} — {state}")
    return lines


SCALING_HEADER = ["nv", "task rows", "stack median / p95 µs", "hqp median / p95 µs",
                  "hqp QP steps %", "placo median / p95 µs", "stack × placo", "hqp × placo"]


def scaling_rows(cases: Sequence[Case]) -> list[list[str]]:
    """Rows of a scaling table (one per case; :data:`SCALING_HEADER` after the name)."""
    rows = []
    for case in cases:
        cells = [case.name, str(case.nv), str(case.rows)]
        for solver in ("stack", "hqp", "placo"):
            t = case.timings.get(solver)
            if t is None or not t.ok:
                cells.append("n/a" if t is None else t.status.split(":")[0])
            else:
                cells.append(f"{_fmt(t.stat('median'))} / {_fmt(t.stat('p95'))}")
            if solver == "hqp":
                cells.append(_fmt(100.0 * t.qp_fraction, 0) if t is not None else "—")
        placo_med = case.median("placo")
        cells += [_fmt(_ratio(case.median(s), placo_med), 1) for s in ("stack", "hqp")]
        rows.append(cells)
    return rows


def _failures(cases: Sequence[Case]) -> list[str]:
    return [f"- {c.name} | {t.label}: {t.status}" for c in cases for t in c.timings.values()
            if t.status != "ok"]


TRACKING_TOLERANCE = (5.0, 5.0, 5.0)
"""Mean position [mm], orientation [deg] and gaze [deg] errors above which a row is flagged."""


def _tracking_warnings(cases: Sequence[Case]) -> list[str]:
    """Rows whose mean tracking error is large: their times are not of a tracking step."""
    out = []
    for c in cases:
        for t in c.timings.values():
            errs = [t.error(i) for i in range(3)]
            if any(np.isfinite(e) and e > tol for e, tol in zip(errs, TRACKING_TOLERANCE,
                                                                 strict=True)):
                out.append(f"- {c.name} | {t.label}: mean errors {_fmt(errs[0], 2)} mm, "
                           f"{_fmt(errs[1], 2)}°, gaze {_fmt(errs[2], 2)}° (largest limit "
                           f"violation {_fmt(t.error(3), 2)}°)")
    return out


def _profile_lines(profiles: Sequence[Profile]) -> list[str]:
    if not profiles:
        return []
    header = (["phase"] + [f"`{p.label}` µs/step" for p in profiles]
              + [f"`{p.label}` %" for p in profiles])
    rows = []
    for key, text in PHASES:
        cells = [text] + [_fmt(p.phases.get(key, 0.0)) for p in profiles]
        cells += [_fmt(100.0 * p.phases.get(key, 0.0) / p.total, 0) if p.total else "—"
                  for p in profiles]
        rows.append(cells)
    rows.append(["**total (instrumented)**"] + [_fmt(p.total) for p in profiles]
                + ["100" for _ in profiles])
    rows.append(["mean step, not instrumented"] + [_fmt(p.plain_mean) for p in profiles]
                + ["" for _ in profiles])
    rows.append(["steps in which a QP ran"] + [f"{100 * p.qp_fraction:.0f} %" for p in profiles]
                + ["" for _ in profiles])
    lines = _md_table(header, rows)
    lines += ["", "Exclusive times, means over the profiled steps: a phase excludes the wrapped "
              "phases it calls (e.g. the cascade excludes its SVDs and QPs). The wrappers add "
              "~0.1–0.3 µs per call, counted in the caller."]
    for p in profiles:
        lines += ["", f"cProfile, `{p.label}`, top {len(p.top)} by own time ({p.steps} steps; "
                  "µs per step, inflated by the profiler's own cost per call):", "", "```",
                  f"{'calls/step':>10} {'own µs':>8} {'cum µs':>8}  function"]
        lines += [f"{nc:10.1f} {tt:8.1f} {ct:8.1f}  {name}" for name, nc, tt, ct in p.top]
        lines.append("```")
    return lines


def _analysis_lines(placo_med: float, profiles: Sequence[Profile]) -> list[str]:
    names = dict(PHASES)
    lines = []
    for p in profiles:
        if not p.total:
            continue
        share = sorted(((v, k) for k, v in p.phases.items()), reverse=True)
        top3 = "; ".join(f"{names[k]} {_fmt(v)} µs ({100 * v / p.total:.0f} %)"
                         for v, k in share[:3])
        pin_time = sum(p.phases.get(k, 0.0) for k in ("kinematics", "frame_jacobian",
                                                       "integrate"))
        compiled = sum(p.phases.get(k, 0.0) for k in ("kernel", "task_kernels", "svd"))
        qp = p.phases.get("qp", 0.0)
        glue = p.total - pin_time - compiled - qp
        text = (f"- `{p.label}`: {_fmt(p.plain_mean)} µs per step (mean, not instrumented). "
                f"Largest phases: {top3}. Calls into compiled code (with their Python "
                f"wrappers): pinocchio (kinematics, frame Jacobians, integrate) "
                f"{_fmt(pin_time)} µs, hqp's numba kernels and LAPACK {_fmt(compiled)} µs, "
                f"QP back-end {_fmt(qp)} µs (a QP ran in {100 * p.qp_fraction:.0f} % of the "
                f"steps). The other {_fmt(glue)} µs ({100 * glue / p.total:.0f} %) is Python "
                "around them: the tasks' code with their own calls into pinocchio's "
                "bindings, level and report objects, input checks.")
        if np.isfinite(placo_med):
            text += (f" placo's whole step is {_fmt(placo_med)} µs: the compiled calls alone "
                     f"take {_fmt((pin_time + compiled + qp) / placo_med, 1)}× it, the glue "
                     f"{_fmt(glue / placo_med, 1)}×.")
        lines.append(text)
    return lines


FIXES = (
    "Where the rest goes: the whole cascade (SVDs, filters, steps, bound checks and, with "
    "bounds active, the levels' QPs from the previous step's active set) is one numba call "
    "(`hqp.kernel.cascade`) and each built-in task's arithmetic another; what remains is "
    "the Python around them (the cProfile tables above): task objects, pinocchio's "
    "bindings, level and report objects, input checks, each call 0.1–1 µs, more when the "
    "caches are cold between steps. Going below that means evaluating the tasks inside the "
    "compiled call, i.e. reading frame placements and Jacobians without pinocchio's Python "
    "bindings (a C++ extension against pinocchio), which would also drop the plugin "
    "contract's per-task Python call for the built-ins."
)


def write_report(out: Path, info: dict[str, str], args: argparse.Namespace,
                 main_cases: Sequence[Case], level_cases: Sequence[Case],
                 dof_cases: Sequence[Case], profiles: Sequence[Profile]) -> tuple[Path, Path]:
    """Write ``speed.md``, ``speed.csv`` and ``speed_profile.csv`` into ``out``.

    Returns:
        The paths of ``speed.md`` and ``speed.csv``.
    """
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Per-step speed (issue 5)", "",
          f"Generated by `{_command(args.argv)}`: {args.steps} timed steps per solver after "
          f"{args.warmup} warm-up steps, in {args.rounds} interleaved blocks (a new random "
          "solver order per block), garbage collector off while timing. A step is solve + "
          "integrate (+ forward kinematics); the targets are set outside the timed region. "
          "Medians, 95th percentiles, minima and maxima of the wall time over all timed "
          "steps; `CPU` columns: the same steps on this thread's CPU clock, which leaves out "
          "the time the process was descheduled (on a loaded machine the wall p95 and max "
          "mostly measure the other processes; the CPU clock costs ~0.8 µs per reading, "
          "half of it inside the measured interval).", "",
          "## Machine", ""]
    md += [f"- {k}: {v}" for k, v in info.items()]
    md += ["", "On a shared or loaded machine the times are noisy: compare the rows of one "
           "run (they were interleaved), not runs; the load averages above tell how loaded "
           "the machine was.", ""]
    if main_cases:
        md += ["## One problem, every solver", "",
               "The manikin (23 dof), three strict levels: right-palm translation (3 rows), "
               "right-hand orientation (3), gaze on the hand target (3, look-at with head roll); "
               "joint limits on. The targets move along a 0.1 m 3-D figure (one lap every "
               f"{PERIOD} steps) while the hand's orientation swings about a moving axis, the "
               "same sequence for every solver, each asked with gain 1. Two variants: the free "
               "reach (swing up to ~0.5 rad; limits are reached now and then, as the redundant "
               "joints drift over the laps) and the same with the swing "
               f"×{SWING_AT_LIMITS:g}, which keeps the forearm and wrist at their limits "
               "most of the time. `QP steps %`: the share of steps in which `hqp` had to "
               "solve a QP (otherwise every analytic step was feasible); `back-end %`: the "
               "share in which it called its QP back-end, i.e. in which the QPs did not all "
               "settle from the previous step's active bounds (a KKT-verified active set, "
               "solved in the compiled cascade); placo and pink always solve one.", "",
               "Solvers: `global`/`stack` know joint limits only through the null-space term "
               "`hqp.JointLimitAvoidance`; `hqp` takes them as hard step bounds (k_lim 0.5, "
               "the gain of pink's ConfigurationLimit), on every installed QP back-end. "
               "`placo`: placo's own KinematicsSolver — position hard, orientation and "
               "axis-align (gaze, 2 rows: no roll) soft with weights 0.1 and 0.01, a "
               f"regularisation task ({PLACO_REGULARIZATION:g}), joint limits on, "
               "`update_kinematics()` + `solve(True)` per step. Its axis-align task treats "
               "the target axis as a fixed world direction (the head's translation is not "
               "in its Jacobian); with the target 0.65–0.8 m from the eyes this lets its gaze "
               "(and for a few steps even its hard position task) diverge in parts of the "
               "lap, hence its larger mean errors; with the same directions 20× farther away "
               "it tracks within 0.01°. Its step time does not depend on that. `placo (via hqp)`: "
               "hqp's placo scheme. `pink`: `solve_ik`, one weighted QP — a FrameTask on "
               "right_palm (position cost 1, orientation cost 0.32; right_palm has the axes of "
               "right_hand) and a LookAtTask (cost 0.1), a small pink Task subclass in this "
               "file with the three rows of hqp's gaze, since pink has no gaze task — with "
               "ConfigurationLimit (gain 0.5), dt = 1, solvers at their defaults, "
               "`safety_break=False` (ProxQP's default tolerance lets q overshoot a limit by "
               "~1e-6 rad, on which pink's check would raise). Ratios are of medians. Errors: mean "
               "tracking error after the step, sampled every 5 steps (palm position, hand "
               "orientation, angle between the sight axis and the target); limit viol.: the "
               "largest joint-limit violation seen in those samples.", ""]
        for case in main_cases:
            md += [f"### {case.name}", ""] + _md_table(MAIN_HEADER, main_rows(case)) + [""]
        md += ["## Targets (issue 5)", ""]
        for case in main_cases:
            md += [f"{case.name}:", ""] + _verdict_lines(case) + [""]
    if level_cases:
        md += ["## Growth with the number of levels (manikin, free reach)", "",
               "One task per level, added in this order: right-palm translation, right-hand "
               "orientation, gaze, left-palm translation, left-hand orientation (the mirror "
               "image of the right hand's targets), posture (every dof, toward the start "
               "posture). placo: the first task hard, the others soft with weights "
               "10^-(level-1).", ""]
        md += _md_table(["levels"] + SCALING_HEADER, scaling_rows(level_cases)) + [""]
    if dof_cases:
        md += ["## Growth with the number of dof (three levels)", "",
               "Translation, orientation and gaze (3 rows each) on: the manikin (free reach); "
               "Talos (example-robot-data's talos_reduced.urdf, fixed base, legs included) with "
               "the right wrist tool frame and head_2_link; a serial chain of 60 revolute joints "
               "(about y, x, z in turn, 3 cm links, limits ±1.5 rad) built with pinocchio and "
               "wrapped by `hqp.Robot.from_model` (placo loads the equivalent URDF), with its "
               "tip and a frame two thirds along it. Hand targets: the same figure, turned to "
               "start toward the base; gaze at a point 1 m ahead (manikin: the hand target).",
               ""]
        md += _md_table(["robot"] + SCALING_HEADER, scaling_rows(dof_cases)) + [""]
    failures = _failures([*main_cases, *level_cases, *dof_cases])
    if failures:
        md += ["Rows that did not run:", ""] + failures + [""]
    warnings = _tracking_warnings([*main_cases, *level_cases, *dof_cases])
    if warnings:
        md += ["Rows that did not track well (mean error above "
               f"{TRACKING_TOLERANCE[0]:g} mm / {TRACKING_TOLERANCE[1]:g}° / "
               f"{TRACKING_TOLERANCE[2]:g}°):", ""] + warnings + [""]
    if profiles:
        md += ["## What limits them (profile of `stack` and `hqp`)", ""]
        md += _profile_lines(profiles) + [""]
        placo_med = main_cases[0].median(PLACO_REFERENCE) if main_cases else float("nan")
        md += _analysis_lines(placo_med, profiles) + ["", FIXES, ""]
    md_path = out / "speed.md"
    md_path.write_text("\n".join(md), encoding="utf-8")
    csv_path = out / "speed.csv"
    _write_csv(csv_path, [*main_cases, *level_cases, *dof_cases])
    _write_profile_csv(out / "speed_profile.csv", profiles)
    return md_path, csv_path


CSV_HEADER = ["section", "case", "solver", "nv", "task_rows", "steps", "median_us", "p95_us",
              "mean_us", "min_us", "max_us", "cpu_median_us", "cpu_p95_us", "ratio_placo",
              "ratio_pink_daqp", "ratio_pink_proxqp", "qp_step_fraction",
              "backend_step_fraction", "pos_err_mm",
              "ori_err_deg", "gaze_err_deg", "max_limit_violation_deg", "status"]


def _write_csv(path: Path, cases: Sequence[Case]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_HEADER)
        for case in cases:
            ref = _refs(case)
            for solver, t in case.timings.items():
                med = t.stat("median")
                w.writerow([case.section, case.name, solver, case.nv, case.rows,
                            len(t.times_ns)]
                           + [f"{t.stat(s):.2f}" for s in ("median", "p95", "mean", "min", "max")]
                           + [f"{t.stat(s, 'cpu'):.2f}" for s in ("median", "p95")]
                           + [f"{_ratio(med, ref[k]):.3f}"
                              for k in (PLACO_REFERENCE, PINK_DAQP, PINK_PROXQP)]
                           + [f"{t.qp_fraction:.3f}", f"{t.backend_fraction:.3f}"]
                           + [f"{t.error(i):.4f}" for i in range(4)] + [t.status])


def _write_profile_csv(path: Path, profiles: Sequence[Profile]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["scheme", "phase", "us_per_step", "share"])
        for p in profiles:
            for key, text in PHASES:
                v = p.phases.get(key, 0.0)
                w.writerow([p.label, text, f"{v:.2f}", f"{v / p.total:.3f}" if p.total else ""])
            w.writerow([p.label, "mean step, not instrumented", f"{p.plain_mean:.2f}", ""])


# --------------------------------------------------------------------- main
SECTIONS = ("table", "levels", "dof", "profile")


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Command-line options (see ``--help``)."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks speed",
        description="Per-step speed of hqp's schemes, placo and pink on one moving-reach "
                    "problem, growth with levels and dof, and a profile; writes speed.md, "
                    "speed.csv and speed_profile.csv.")
    parser.add_argument("--steps", type=int, default=None,
                        help="timed steps per solver (default 2000; 200 with --quick)")
    parser.add_argument("--quick", action="store_true",
                        help="a fast check: 200 steps, 20 warm-up steps, 4 blocks")
    parser.add_argument("--warmup", type=int, default=None,
                        help="untimed steps per solver first (default 200; 20 with --quick)")
    parser.add_argument("--rounds", type=int, default=None,
                        help="interleaved blocks the timed steps are split into "
                             "(default 10; 4 with --quick)")
    parser.add_argument("--out", type=Path, default=RESULTS,
                        help="output folder (default: benchmarks/results)")
    parser.add_argument("--only", action="append", choices=SECTIONS, default=None,
                        help="run only this section (repeatable; default: all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the block order")
    args = parser.parse_args(argv)
    if args.steps is None:
        args.steps = 200 if args.quick else 2000
    if args.warmup is None:
        args.warmup = 20 if args.quick else 200
    if args.rounds is None:
        args.rounds = 4 if args.quick else 10
    if args.steps < 1 or args.warmup < 0 or args.rounds < 1:
        parser.error("--steps and --rounds must be >= 1, --warmup >= 0")
    args.sections = tuple(dict.fromkeys(args.only or SECTIONS))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the speed benchmark; print the tables and write them to ``--out``.

    Args:
        argv: Command-line arguments without the program name; None reads
            ``sys.argv[1:]``.

    Returns:
        0 on success (missed targets are reported, not an error); 1 when
        neither ``stack`` nor ``hqp`` could run in any measured case.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    args.argv = argv
    log = print
    horizon = args.warmup + args.steps + 1
    info = machine_info()
    log(f"speed: {args.steps} steps after {args.warmup} warm-up steps, {args.rounds} blocks; "
        f"sections: {', '.join(args.sections)}")
    free = manikin_problem(horizon).with_levels(3)
    at_limits = manikin_problem(horizon, SWING_AT_LIMITS).with_levels(3)
    backends = _ordered_backends()

    main_cases: list[Case] = []
    if "table" in args.sections:
        log("main table: manikin, three levels (free reach, and at the limits)")
        main_cases = run_cases("main", [(p.name, p, main_factories(p, backends))
                                        for p in (free, at_limits)], args, args.seed, log)
    level_cases: list[Case] = []
    if "levels" in args.sections:
        log("levels: manikin, 1 to 6 levels")
        full = manikin_problem(horizon)
        subs = [full.with_levels(n) for n in range(1, len(full.tasks) + 1)]
        level_cases = run_cases("levels", [(str(len(p.tasks)), p, scaling_factories(p))
                                           for p in subs], args, args.seed + 1, log)
    dof_cases: list[Case] = []
    if "dof" in args.sections:
        log("dof: manikin, Talos, 60-dof chain")
        problems = [free, talos_problem(horizon), chain_problem(horizon)]
        if problems[1] is None:
            log("  Talos skipped: example-robot-data is not installed")
        dof_cases = run_cases("dof", [(p.name, p, scaling_factories(p)) for p in problems
                                      if p is not None], args, args.seed + 2, log)
    profiles: list[Profile] = []
    if "profile" in args.sections:
        log("profile: stack and hqp")
        for label, make in (("stack", _stack_factory(free)), ("hqp", _hqp_factory(free)),
                            (f"hqp, swing ×{SWING_AT_LIMITS:g}", _hqp_factory(at_limits))):
            try:
                profiles.append(profile_scheme(label, make, args.steps, args.warmup))
            except Exception as exc:  # noqa: BLE001
                log(f"  profile of {label} failed: {type(exc).__name__}: {_short(exc)}")
    info["load average at the end"] = ", ".join(f"{x:.2f}" for x in _loadavg())

    md_path, csv_path = write_report(args.out, info, args, main_cases, level_cases, dof_cases,
                                     profiles)
    _print_console(info, main_cases, level_cases, dof_cases, profiles)
    log(f"\nwrote {md_path}, {csv_path} and {csv_path.with_name('speed_profile.csv')}")
    cases = [*main_cases, *level_cases, *dof_cases]
    ran = any(c.timings[s].ok for c in cases for s in ("stack", "hqp") if s in c.timings)
    return 0 if ran or not cases else 1


def _print_console(info: dict[str, str], main_cases: Sequence[Case],
                   level_cases: Sequence[Case], dof_cases: Sequence[Case],
                   profiles: Sequence[Profile]) -> None:
    print(f"\nmachine: {info['cpu']}; {info['cores']} cores; load "
          f"{info['load average (1, 5, 15 min)']} (start), {info['load average at the end']} "
          "(end)")
    for case in main_cases:
        print(f"\n{case.name}, 3 strict levels, joint limits on (µs per step):")
        _print_table(MAIN_HEADER[:11], [r[:11] for r in main_rows(case)])
        for line in _verdict_lines(case):
            print(line.replace("**", ""))
    if level_cases:
        print("\nlevels (manikin):")
        _print_table(["levels"] + SCALING_HEADER, scaling_rows(level_cases))
    if dof_cases:
        print("\ndof (three levels):")
        _print_table(["robot"] + SCALING_HEADER, scaling_rows(dof_cases))
    for line in _failures([*main_cases, *level_cases, *dof_cases]):
        print(line)
    for line in _tracking_warnings([*main_cases, *level_cases, *dof_cases]):
        print("tracking:", line[2:])
    if profiles:
        print("\nwhere the step goes (µs per step, exclusive):")
        rows = [[text] + [_fmt(p.phases.get(key, 0.0)) for p in profiles]
                for key, text in PHASES]
        rows.append(["total (instrumented)"] + [_fmt(p.total) for p in profiles])
        rows.append(["mean step, not instrumented"] + [_fmt(p.plain_mean) for p in profiles])
        rows.append(["steps with a QP"] + [f"{100 * p.qp_fraction:.0f} %" for p in profiles])
        _print_table(["phase"] + [p.label for p in profiles], rows)


def _print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=False)]
    print("  ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True)).rstrip())
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())


if __name__ == "__main__":
    raise SystemExit(main())
