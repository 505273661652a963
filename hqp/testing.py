"""Contract checks for task plugins, to call from any package's own tests.

``check_task`` runs what hqp's own contract suite checks on every registered
task, on one task and one robot::

    import hqp
    from hqp.testing import check_task

    def test_my_task_honours_the_contract():
        check_task(MyTask, hqp.human.manikin())      # uses MyTask.example(robot, rng)

Checks, in order (names as they appear in failure messages):

* ``build``: the task (an instance, a class through its ``example(robot,
  rng)``, or a factory ``(robot, rng) -> Task``) is a :class:`hqp.Task`;
* ``bind``: ``task.bind(robot)`` succeeds;
* ``dim``: ``task.dim`` is a positive int;
* at each of ``configurations`` random configurations inside the joint
  limits: ``shapes`` (error (dim,), Jacobian (dim, nv), bounds (dim,) or
  None), ``finite`` (error and Jacobian), ``jacobian`` (against central
  finite differences of the error through ``pin.integrate``), and
  ``compute_into`` (writes exactly what ``compute`` returns into strided row
  views like the step loop's stacked buffers, and returns its bounds);
* ``target``: after ``set_target_from_configuration(robot, q)`` the error at
  ``q`` is zero (skipped, with the reason, for a task that does not override
  it, and for inequality tasks unless ``inequality_target=True``).

A failure raises :class:`TaskContractError` naming the task, the check, the
configuration and the worst entry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from hqp.errors import TaskContractError
from hqp.executors.constants import JACOBIAN_TOLERANCE, TARGET_TOLERANCE
from hqp.task import Task

if TYPE_CHECKING:
    from hqp.robot import Robot

JACOBIAN_STEP = 1e-6
"""Finite-difference step [rad or m along each tangent direction]."""

TaskSource = Task | type[Task] | Callable[["Robot", np.random.Generator], Task]
"""What :func:`check_task` accepts: an instance, a class, or a factory."""


@dataclass
class ContractReport:
    """What :func:`check_task` verified.

    Attributes:
        task: ``repr`` of the task.
        passed: The checks that passed (each once, in order).
        skipped: Skipped checks and why.
    """

    task: str
    passed: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)

    def _ok(self, check: str) -> None:
        if check not in self.passed:
            self.passed.append(check)


def _fail(task: Any, check: str, detail: str, configuration: int | None = None,
          total: int | None = None) -> TaskContractError:
    label = repr(task)
    plugin = getattr(task, "name", None)
    where = f" at configuration {configuration} of {total}" if configuration is not None else ""
    name = f" (plugin {plugin!r})" if isinstance(plugin, str) else ""
    return TaskContractError(f"task contract check {check!r} failed for {label}{name}{where}: "
                             f"{detail}", label, check, configuration)


def _build(source: Any, robot: Robot, rng: np.random.Generator) -> Task:
    if isinstance(source, Task):
        return source
    if isinstance(source, type) and issubclass(source, Task):
        task = source.example(robot, rng)
        if task is None:
            raise _fail(source.__name__, "build",
                        f"{source.__name__}.example(robot, rng) returned None; implement the "
                        "classmethod example(robot, rng) -> instance (a task on robot with a "
                        "random target), or pass an instance or a factory")
    elif callable(source):
        task = source(robot, rng)
    else:
        raise _fail(source, "build", "expected a Task instance, a Task subclass or a factory "
                                     f"(robot, rng) -> Task, got {type(source).__name__}")
    if not isinstance(task, Task):
        raise _fail(source, "build", f"the factory returned {task!r}, not an hqp.Task")
    return task


def numeric_jacobian(robot: Robot, task: Task, q: np.ndarray,
                     step: float = JACOBIAN_STEP) -> np.ndarray:
    """Central finite differences of ``task``'s error at ``q`` (dim, nv), through ``pin.integrate``.

    Leaves ``robot`` updated at ``q``.
    """
    J = np.zeros((task.dim, robot.nv))
    dq = np.zeros(robot.nv)
    for k in range(robot.nv):
        dq[k] = step
        robot.update(pin.integrate(robot.model, q, dq))
        plus = np.array(task.compute(robot).error, dtype=float)
        robot.update(pin.integrate(robot.model, q, -dq))
        minus = np.array(task.compute(robot).error, dtype=float)
        J[:, k] = (plus - minus) / (2 * step)
        dq[k] = 0.0
    robot.update(q)
    return J


def _worst(a: np.ndarray, b: np.ndarray) -> tuple[tuple[int, ...], float]:
    diff = np.abs(a - b)
    idx = np.unravel_index(int(np.argmax(diff)), diff.shape)
    return tuple(int(i) for i in idx), float(diff[idx])


def _entry(idx: tuple[int, ...]) -> str:
    return f"row {idx[0]}, column {idx[1]}" if len(idx) == 2 else f"row {idx[0]}"


def check_task(task_or_factory: TaskSource, robot: Robot, *,
               rng: np.random.Generator | int | None = None, configurations: int = 5,
               margin: float = 0.05, step: float = JACOBIAN_STEP,
               jacobian_tolerance: float = JACOBIAN_TOLERANCE,
               target_tolerance: float = TARGET_TOLERANCE,
               inequality_target: bool = False) -> ContractReport:
    """Check a task plugin against the task contract on ``robot``.

    Args:
        task_or_factory: A :class:`hqp.Task` instance, a Task subclass (built
            with its ``example(robot, rng)``), or a callable
            ``(robot, rng) -> Task``.
        robot: The :class:`hqp.Robot` to check on.
        rng: Random generator or seed (configurations and examples); seed 0
            when None.
        configurations: Number of random configurations inside the limits.
        margin: Fraction of each joint range kept clear at both ends.
        step: Finite-difference step.
        jacobian_tolerance: Largest accepted |J − J_fd| entry, times
            ``max(1, max|J|)``.
        target_tolerance: Largest accepted |e| entry at the target.
        inequality_target: Also check the zero error at the target for an
            inequality task (whose ``set_target_from_configuration`` puts the
            constraint boundary through q, as ``half_space`` does).

    Returns:
        The checks that passed and those skipped (with the reason).

    Raises:
        TaskContractError: A check failed; the message names the task, the
            check, the configuration index and the worst entry.
    """
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng or 0)
    task = _build(task_or_factory, robot, rng)
    report = ContractReport(repr(task))
    report._ok("build")
    try:
        task.bind(robot)
    except Exception as exc:
        raise _fail(task, "bind", f"bind(robot) raised {type(exc).__name__}: {exc}") from exc
    report._ok("bind")
    m, nv = task.dim, robot.nv
    if not isinstance(m, int | np.integer) or m < 1:
        raise _fail(task, "dim", f"dim is {m!r}; expected a positive int (the number of rows)")
    m = int(m)
    report._ok("dim")

    for i in range(configurations):
        q = robot.random_configuration(rng, margin=margin)
        robot.update(q)
        term = task.compute(robot)
        e, J = np.asarray(term.error), np.asarray(term.jacobian)
        if e.shape != (m,) or J.shape != (m, nv):
            raise _fail(task, "shapes", f"compute returned error {e.shape} and Jacobian "
                                        f"{J.shape}; expected ({m},) and ({m}, {nv})",
                        i, configurations)
        for bound_name, bound in (("lower", term.lower), ("upper", term.upper)):
            if bound is not None and np.shape(bound) != (m,):
                raise _fail(task, "shapes", f"{bound_name} bound has shape {np.shape(bound)}; "
                                            f"expected ({m},) or None", i, configurations)
        if task.is_inequality and (term.lower is None and term.upper is None):
            raise _fail(task, "shapes", "is_inequality is True but compute returned no "
                                        "bounds", i, configurations)
        report._ok("shapes")
        for what, arr in (("error", e), ("Jacobian", J)):
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                raise _fail(task, "finite", f"{what} has non-finite entries, first at "
                                            f"{_entry(tuple(bad[0]))}: {arr[tuple(bad[0])]}",
                            i, configurations)
        report._ok("finite")

        J_fd = numeric_jacobian(robot, task, q, step)
        tol = jacobian_tolerance * max(1.0, float(np.abs(J).max(initial=0.0)))
        idx, worst = _worst(J, J_fd)
        if worst > tol:
            raise _fail(task, "jacobian",
                        f"worst entry {_entry(idx)}: analytic {J[idx]:.9g} vs finite-difference "
                        f"{J_fd[idx]:.9g} (|difference| {worst:.3g} > tolerance {tol:.3g}; "
                        "J must be ∂e/∂q in the tangent space, columns in velocity order)",
                        i, configurations)
        report._ok("jacobian")

        e_all, J_all = np.full(m + 4, np.nan), np.full((m + 4, nv), np.nan)
        bounds = task.compute_into(robot, e_all[2:2 + m], J_all[2:2 + m])
        for what, got, ref in (("error", e_all[2:2 + m], e), ("Jacobian", J_all[2:2 + m], J)):
            if not np.array_equal(got, ref):
                idx, worst = _worst(np.nan_to_num(got, nan=np.inf), ref)
                raise _fail(task, "compute_into",
                            f"{what} written differs from compute's at {_entry(idx)}: "
                            f"{got[idx]!r} vs {ref[idx]!r}", i, configurations)
        if not (np.all(np.isnan(e_all[:2])) and np.all(np.isnan(e_all[2 + m:]))
                and np.all(np.isnan(J_all[:2])) and np.all(np.isnan(J_all[2 + m:]))):
            raise _fail(task, "compute_into", "wrote outside the rows it was given (the "
                                              "arrays are views of the stacked level buffers)",
                        i, configurations)
        if not (isinstance(bounds, tuple) and len(bounds) == 2):
            raise _fail(task, "compute_into", f"returned {bounds!r}; expected (lower, upper)",
                        i, configurations)
        for side, got, ref in zip(("lower", "upper"), bounds, (term.lower, term.upper),
                                  strict=True):
            same = (got is None and ref is None) or (
                got is not None and ref is not None and np.array_equal(got, ref))
            if not same:
                raise _fail(task, "compute_into", f"returned {side} bound {got!r}; compute "
                                                  f"returned {ref!r}", i, configurations)
        report._ok("compute_into")

    overridden = type(task).set_target_from_configuration is not Task.set_target_from_configuration
    if not overridden:
        report.skipped["target"] = ("the task does not implement "
                                    "set_target_from_configuration")
    elif task.is_inequality and not inequality_target:
        report.skipped["target"] = ("inequality task: its zero error is a constraint boundary, "
                                    "not a target (pass inequality_target=True to check it)")
    else:
        q = robot.random_configuration(rng, margin=margin)
        task.set_target_from_configuration(robot, q)
        robot.update(q)
        e = np.asarray(task.compute(robot).error, dtype=float)
        k = int(np.argmax(np.abs(e))) if e.size else 0
        if e.size and not abs(e[k]) <= target_tolerance:
            raise _fail(task, "target", f"after set_target_from_configuration(robot, q) the "
                                        f"error at q is {e[k]:.3g} in row {k} (tolerance "
                                        f"{target_tolerance:g})")
        report._ok("target")
    return report


__all__ = ["ContractReport", "TaskContractError", "check_task", "numeric_jacobian"]
