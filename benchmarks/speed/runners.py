"""The solvers under test, each stepping along a problem's shared target sequence."""

from __future__ import annotations

import abc
import cProfile
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

import hqp
from hqp.schemes.placo_ import placo_urdf

from ..common import placo_driver
from ..common.pink_driver import PinkDriver, pink
from ..common.placo_driver import GAZE_POINT, SightPointGaze, placo
from ..common.placo_driver import REGULARIZATION as PLACO_REGULARIZATION
from .look_at import LookAtTask
from .problems import Problem, TaskSpec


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

    Args:
        problem: The problem.
        evaluate: ``evaluate(q, k)``, the untimed checks of a configuration against
            step ``k``'s targets (default: an :class:`Evaluator` of ``problem``).

    Attributes:
        label: Row name.
        k: Index of the next target sample.
        qp_steps: Steps in which a QP ran (hqp only; others always solve one).
        backend_steps: Steps in which the QP back-end was called (hqp: the
            QPs the warm-started active set did not settle).
    """

    label: str = ""

    def __init__(self, problem, evaluate: Callable | None = None):
        self.problem = problem
        self.k = 0
        self.qp_steps = 0
        self.backend_steps = 0
        self.evaluate = evaluate or Evaluator(problem)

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

    def count_qp(self, result) -> None:
        """Count an hqp step: a QP ran (``qp_steps``), its back-end ran (``backend_steps``)."""
        reports = list(result.levels)
        reg = result.extras.get("regularization")
        if reg is not None:
            reports.append(reg)
        solved = [lv for lv in reports if not getattr(lv, "qp_skipped", True)]
        self.qp_steps += bool(solved)
        if str(getattr(result, "executor", "")).startswith("native"):
            # The native core solves its QPs itself; a back-end runs only past its cap.
            called = "back-end" in result.executor
        else:
            called = any(not getattr(lv, "status", "").startswith("active set")
                         for lv in solved)
        self.backend_steps += called

    def finish(self) -> None:  # noqa: B027 - optional hook
        """Untimed: bookkeeping after the step."""

    @abc.abstractmethod
    def configuration(self) -> np.ndarray:
        """The current configuration in the hqp robot's layout (nq,)."""

    def errors(self) -> tuple[float, float, float, float]:
        """Tracking errors after the last step (see :class:`Evaluator`)."""
        return self.evaluate(self.configuration(), self.k - 1)


class HqpRunner(Runner):
    """An hqp scheme: ``scheme.step(q)``, then ``q = result.q_next`` as the README does.

    The step computes ``q ⊕ δq`` itself (``result.q_next``), as placo's
    ``solve(True)`` integrates inside its solve.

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
        self.timer: hqp.StepTimer | None = None
        """When set (:meth:`time_phases`), each step's phases are added to it."""

    def time_phases(self, timer: hqp.StepTimer | None) -> None:
        """Add the phases of every following step to ``timer`` (None: stop timing).

        The scheme reports its own phases through its timing hook
        (``scheme.timer``); the runner adds ``"integrate"``.
        """
        self.timer = timer
        self.scheme.timer = timer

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
        """``scheme.step(q)``; the next q is the step's ``q_next``."""
        self.result = self.scheme.step(self.q)
        self.q = self.result.q_next

    def finish(self) -> None:
        """Count the steps in which a QP ran."""
        if self.profiler is not None:
            self.profiler.disable()
        self.count_qp(self.result)

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return self.q


class PinkStep(Runner):
    """pink's step (``solve_ik`` + ``integrate_inplace``); ``setters`` set step k's targets.

    pink's warnings are muted from :meth:`prepare` to :meth:`finish` (untimed).
    """

    driver: PinkDriver
    setters: list[Callable[[int], None]]

    def prepare(self) -> None:
        """See :meth:`Runner.prepare`."""
        for setter in self.setters:
            setter(self.k)
        self.driver.mute()

    def advance(self) -> None:
        """``solve_ik`` and ``integrate_inplace`` (which runs the kinematics)."""
        self.driver.step()

    def finish(self) -> None:
        """Restore logging; count the QP."""
        self.driver.unmute()
        self.qp_steps += 1
        self.backend_steps += 1

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return self.driver.q


class PlacoStep(Runner):
    """placo's step (``update_kinematics()`` + ``solve(True)``); ``setters`` set the targets."""

    setters: list[Callable[[int], None]]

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


class PinkRunner(PinkStep):
    """pink: one weighted QP per step (``solve_ik``), then ``integrate_inplace``.

    Args:
        problem: The problem.
        solver: qpsolvers name (``"daqp"``, ``"proxqp"``).
    """

    def __init__(self, problem: Problem, solver: str):
        super().__init__(problem)
        self.label = f"pink ({solver})"
        self.driver = PinkDriver(problem.robot.model, problem.q0, solver)
        self.setters: list[Callable[[int], None]] = []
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
                R = self.driver.rotation(spec.frame)
                task = LookAtTask(spec.frame, cost, roll=float(R[2, 1]))
                self.setters.append(lambda k, t=task, s=spec: t.set_target(s.targets[k]))
                i += 1
            else:  # posture
                task = pink.tasks.PostureTask(cost=cost)
                task.set_target(spec.targets)
                i += 1
            self.driver.tasks.append(task)

    def _same_axes(self, a: str, b: str) -> bool:
        return bool(np.allclose(self.driver.rotation(a), self.driver.rotation(b), atol=1e-9))

    @staticmethod
    def _frame_setter(task, points: np.ndarray | None,
                      rotations: np.ndarray | None) -> Callable[[int], None]:
        def set_target(k: int) -> None:
            R = np.eye(3) if rotations is None else rotations[k]
            p = np.zeros(3) if points is None else points[k]
            task.set_target(pin.SE3(R, p))
        return set_target

class PlacoRunner(PlacoStep):
    """placo's own ``KinematicsSolver``: ``update_kinematics()`` + ``solve(True)``.

    The first task is hard, the others soft with :func:`priority_weight`;
    joint limits on, floating base masked.
    """

    label = "placo"

    def __init__(self, problem: Problem):
        super().__init__(problem)
        if placo is None:
            raise RuntimeError("placo is not installed (pip install placo)")
        if problem.urdf is None:
            raise RuntimeError("no URDF for placo")
        frames = [t.frame for t in problem.tasks if t.kind == "gaze"]
        gaze = {GAZE_POINT: frames[0]} if frames else {}
        self.robot = placo_driver.load_robot(placo_urdf(problem.urdf, gaze),
                                             placo.Flags.ignore_collisions)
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
            gaze = SightPointGaze(s, self.robot, spec.frame, spec.targets[0], spec.label,
                                  "hard" if i == 0 else "soft", priority_weight(i + 1))
            self.setters.append(lambda k, g=gaze, x=spec.targets: g.set_target(x[k]))
            return
        else:
            task = s.add_joints_task()
            task.set_joints({n: float(spec.targets[j]) for j, n in enumerate(names)})
        task.configure(spec.label, "hard" if i == 0 else "soft", priority_weight(i + 1))

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return np.asarray(self.robot.state.q)[self.index]
