"""Matrix-level problem and result types shared by every scheme.

A step is a :class:`StepProblem`: every level's rows stacked, the row ranges
of each level and task, the filters, the bounds and the metric. Each level
asks for ``J δq = δX`` (equality rows) or ``lower ≤ J δq − δX ≤ upper``
(inequality rows); :class:`LevelProblem` is one level as matrices, for users
with their own kinematics. A scheme returns a :class:`StepResult`: the joint
displacement ``δq``, one :class:`LevelReport` per level and the problem.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import NamedTuple

import numpy as np

from hqp.diagnostics import diagnose
from hqp.errors import BoundsError, InvalidInputError, NonFiniteError, ShapeError
from hqp.filtering import NO_FILTER, Filter, metric_root_inverse


@dataclass
class LevelProblem:
    """One priority level as matrices.

    Attributes:
        J: Jacobian (m, nv) [task units per rad].
        dx: Desired task displacement δX (m,).
        filter: Singular-value filter applied to this level's projected
            Jacobian.
        lower: For inequality rows, lower bound of ``J δq − δX`` (m,);
            ``None`` means every row is an equality. Use ``-inf`` for no
            lower bound and ``lower = upper = 0`` for an equality row.
        upper: Upper bound of ``J δq − δX`` (m,), as ``lower``.
        name: A label for reports (task names joined).
    """

    J: np.ndarray
    dx: np.ndarray
    filter: Filter = NO_FILTER
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        self.J = np.atleast_2d(np.asarray(self.J, dtype=float))
        self.dx = np.atleast_1d(np.asarray(self.dx, dtype=float))
        label = f"level {self.name!r}" if self.name else "level"
        if self.J.ndim != 2:
            raise ShapeError(f"{label}: J must be 2-D (m, nv), got shape {self.J.shape}")
        m = self.J.shape[0]
        if self.dx.shape != (m,):
            raise ShapeError(f"{label}: dx has shape {self.dx.shape} but J has {m} rows; "
                             f"expected dx of shape ({m},)")
        if not np.all(np.isfinite(self.J)):
            raise NonFiniteError(f"{label}: J has non-finite entries")
        if not np.all(np.isfinite(self.dx)):
            raise NonFiniteError(f"{label}: dx has non-finite entries "
                                 f"{np.flatnonzero(~np.isfinite(self.dx)).tolist()}")
        if not isinstance(self.filter, Filter):
            raise InvalidInputError(f"{label}: filter must be an hqp.Filter, "
                                    f"got {type(self.filter).__name__}")
        if self.lower is None and self.upper is None:
            return
        lo = np.zeros(m) if self.lower is None else np.asarray(self.lower, dtype=float)
        hi = np.zeros(m) if self.upper is None else np.asarray(self.upper, dtype=float)
        for nm, arr in (("lower", lo), ("upper", hi)):
            if arr.shape != (m,):
                raise ShapeError(f"{label}: {nm} has shape {arr.shape}, expected ({m},)")
            if np.any(np.isnan(arr)):
                raise NonFiniteError(f"{label}: {nm} holds NaN; use -inf/+inf for no bound")
        if np.any(lo > hi):
            rows = np.flatnonzero(lo > hi).tolist()
            raise BoundsError(f"{label}: lower > upper at rows {rows} "
                              f"(lower={lo[rows]}, upper={hi[rows]}); swap or fix them")
        self.lower, self.upper = lo, hi

    @classmethod
    def trusted(cls, J: np.ndarray, dx: np.ndarray, filter: Filter, lower=None, upper=None,
                name: str = "") -> LevelProblem:
        """Build without validation, for schemes that have checked the arrays.

        :func:`hqp.assemble` checks finiteness once on the stacked arrays;
        this skips the per-field checks.
        """
        obj = cls.__new__(cls)
        obj.J, obj.dx, obj.filter, obj.lower, obj.upper, obj.name = (
            J, dx, filter, lower, upper, name)
        return obj

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return self.J.shape[0]

    @property
    def equality_rows(self) -> np.ndarray:
        """Boolean mask (m,) of rows that are equalities."""
        if self.lower is None:
            return np.ones(self.dim, dtype=bool)
        return (self.lower == 0.0) & (self.upper == 0.0)

    @property
    def is_equality(self) -> bool:
        """True when every row is an equality."""
        return self.lower is None or bool(np.all(self.equality_rows))


class TaskRows(NamedTuple):
    """Where one task's rows sit in a :class:`StepProblem`.

    Attributes:
        label: The task's label.
        level: Index of its level (0-based).
        start: First row in the stacked arrays.
        stop: One past its last row.
    """

    label: str
    level: int
    start: int
    stop: int


class StepProblem(NamedTuple):
    """Everything one step solves, assembled once and read-only.

    Built by :func:`hqp.assemble` from a robot, a stack and ``q`` (or by
    :func:`StepProblem.from_levels` from matrices). Every scheme solves a
    StepProblem and returns it inside its :class:`StepResult`, so nothing
    downstream evaluates a task again. Treat the arrays as read-only.

    Attributes:
        J: Every level's rows stacked (m, nv), each task's rows scaled by
            ``sqrt(weight)`` [task units per rad].
        dx: Desired task displacements δX stacked (m,), scaled like J.
        errors: The tasks' errors e (m,), unscaled [task units].
        offsets: Level row ranges: level i is rows ``offsets[i]:offsets[i+1]``
            (k + 1,).
        names: Each level's label (k,).
        filters: Each level's singular-value filter (k,).
        tasks: Where each task's rows sit (:class:`TaskRows`), in order.
        row_lower: Lower bounds of ``J δq − δX`` (m,) for inequality rows (0
            on equality rows), or None when every row is an equality.
        row_upper: Upper bounds (m,), as ``row_lower``.
        lower: Joint step bounds ``lower ≤ δq`` (nv,) [rad], or None.
        upper: Joint step bounds ``δq ≤ upper`` (nv,) [rad], or None.
        metric: The joint-space metric W (nv, nv), or None for the identity.
        metric_factor: ``S`` with ``S Sᵀ = W⁻¹`` (nv, nv), or None.
        z: Null-space vector (nv,) (global and stack schemes), or None.
        joint_names: The name of each velocity coordinate (nv,).
        q: The configuration it was assembled at (nq,), or None (matrices).
    """

    J: np.ndarray
    dx: np.ndarray
    errors: np.ndarray
    offsets: tuple[int, ...]
    names: tuple[str, ...]
    filters: tuple[Filter, ...]
    tasks: tuple[TaskRows, ...]
    row_lower: np.ndarray | None
    row_upper: np.ndarray | None
    lower: np.ndarray | None
    upper: np.ndarray | None
    metric: np.ndarray | None
    metric_factor: np.ndarray | None
    z: np.ndarray | None
    joint_names: tuple[str, ...]
    q: np.ndarray | None = None

    @property
    def nv(self) -> int:
        """Number of columns (velocity coordinates)."""
        return self.J.shape[1]

    @property
    def k(self) -> int:
        """Number of priority levels."""
        return len(self.names)

    @property
    def equality(self) -> bool:
        """True when every row of every level is an equality."""
        return self.row_lower is None

    def level_equality(self, i: int) -> bool:
        """True when level ``i`` (0-based) has only equality rows."""
        if self.row_lower is None:
            return True
        a, b = self.offsets[i], self.offsets[i + 1]
        return bool(np.all(self.row_lower[a:b] == 0.0) and np.all(self.row_upper[a:b] == 0.0))

    def level(self, i: int) -> LevelProblem:
        """Level ``i`` (0-based) as a :class:`LevelProblem` (views of the arrays)."""
        a, b = self.offsets[i], self.offsets[i + 1]
        if self.row_lower is None or self.level_equality(i):
            return LevelProblem.trusted(self.J[a:b], self.dx[a:b], self.filters[i],
                                        name=self.names[i])
        return LevelProblem.trusted(self.J[a:b], self.dx[a:b], self.filters[i],
                                    self.row_lower[a:b], self.row_upper[a:b], self.names[i])

    @property
    def levels(self) -> list[LevelProblem]:
        """Every level as a :class:`LevelProblem`, highest priority first."""
        return [self.level(i) for i in range(self.k)]

    def task_error(self, label: str) -> np.ndarray:
        """The error e of the task labelled ``label`` (a view)."""
        for t in self.tasks:
            if t.label == label:
                return self.errors[t.start:t.stop]
        raise InvalidInputError(f"no task labelled {label!r} in this step; labels: "
                                f"{[t.label for t in self.tasks]}")

    def merged(self, filter: Filter | None = None) -> StepProblem:
        """Every level's rows as one level (the global scheme's problem).

        Args:
            filter: The merged level's filter; the first level's when None.
        """
        name = "+".join(n for n in self.names if n)
        return self._replace(offsets=(0, self.J.shape[0]), names=(name,),
                             filters=(self.filters[0] if filter is None else filter,),
                             tasks=tuple(t._replace(level=0) for t in self.tasks))

    def without_bounds(self) -> StepProblem:
        """The same problem with no joint step bounds."""
        return self._replace(lower=None, upper=None)

    @classmethod
    def from_levels(cls, levels: Sequence[LevelProblem], W: np.ndarray | None = None,
                    lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                    z: np.ndarray | None = None,
                    joint_names: Sequence[str] | None = None) -> StepProblem:
        """A step problem from matrices (for users with their own kinematics).

        Args:
            levels: :class:`LevelProblem` per priority level, highest first.
            W: Joint-space metric (nv, nv) (symmetric positive definite) or None.
            lower: Joint step bounds (nv,) or None.
            upper: Joint step bounds (nv,) or None.
            z: Null-space vector (nv,) or None.
            joint_names: A name per column (indices when None).

        Raises:
            InvalidInputError, ShapeError, NonFiniteError, BoundsError: Bad input.
        """
        levels = list(levels)
        return cls.from_checked_levels(levels, check_levels(levels), W, lower, upper, z,
                                       joint_names)

    @classmethod
    def from_checked_levels(cls, levels: list[LevelProblem], n: int, W: np.ndarray | None,
                            lower: np.ndarray | None, upper: np.ndarray | None,
                            z: np.ndarray | None,
                            joint_names: Sequence[str] | None) -> StepProblem:
        """:meth:`from_levels` for levels :func:`check_levels` accepted (``nv = n``).

        Each level was validated when it was built; this checks the bounds, z
        and the names (:func:`check_step_arguments`), and stacks the levels'
        arrays (:meth:`stacked`).

        Raises:
            InvalidInputError, ShapeError, NonFiniteError, BoundsError: Bad input.
        """
        return cls.stacked(levels, n, W, *check_step_arguments(n, lower, upper, z, joint_names))

    @classmethod
    def stacked(cls, levels: list[LevelProblem], n: int, W: np.ndarray | None,
                lower: np.ndarray | None, upper: np.ndarray | None, z: np.ndarray | None,
                joint_names: tuple[str, ...]) -> StepProblem:
        """The problem of checked levels and checked arguments (:func:`check_step_arguments`).

        One concatenation per stacked array (:func:`stack_levels`).

        Raises:
            InvalidInputError: W is not positive definite.
        """
        J, dx, offsets, row_lower, row_upper = stack_levels(levels)
        names = level_names([lv.name for lv in levels])
        return cls.of_stacked(J, dx, offsets, names, tuple(lv.filter for lv in levels),
                              row_lower, row_upper, lower, upper, W,
                              metric_root_inverse(W, n), z, joint_names)

    @classmethod
    def of_stacked(cls, J: np.ndarray, dx: np.ndarray, offsets: tuple[int, ...],
                   names: tuple[str, ...], filters: tuple[Filter, ...],
                   row_lower: np.ndarray | None, row_upper: np.ndarray | None,
                   lower: np.ndarray | None, upper: np.ndarray | None, W: np.ndarray | None,
                   metric_factor: np.ndarray | None, z: np.ndarray | None,
                   joint_names: tuple[str, ...]) -> StepProblem:
        """The problem of levels already stacked (:func:`stack_levels`), one task per level."""
        return cls(J, dx, dx.copy(), offsets, names, filters,
                   tuple(TaskRows(names[i], i, offsets[i], offsets[i + 1])
                         for i in range(len(names))),
                   row_lower, row_upper, lower, upper, W, metric_factor, z, joint_names)


def check_step_arguments(n: int, lower, upper, z, joint_names) -> tuple:
    """Validate the step bounds, z and the joint names of an ``n``-column problem.

    Returns:
        ``(lower, upper, z, joint_names)``: the bounds as float arrays (n,) or
        None, z as a float array (n,) or None, the names as a tuple (the
        indices when None).

    Raises:
        ShapeError, NonFiniteError, BoundsError: Bad input.
    """
    lb, ub = check_bounds(lower, upper, n)
    if z is not None:
        z = np.asarray(z, dtype=float)
        if z.shape != (n,):
            raise ShapeError(f"z has shape {z.shape}, expected ({n},)")
        if not np.all(np.isfinite(z)):
            raise NonFiniteError("z has non-finite entries")
    if joint_names is None:
        joint_names = _index_names(n)
    elif len(joint_names) != n:
        raise ShapeError(f"{len(joint_names)} joint names for {n} columns")
    return lb, ub, z, tuple(joint_names)


def stack_levels(levels: list[LevelProblem]) -> tuple:
    """The levels' arrays stacked: ``(J, dx, offsets, row_lower, row_upper)``.

    ``J`` (m, nv) C-contiguous and ``dx`` (m,) are new arrays (``dx`` and the
    row bounds views of one); ``offsets`` the levels' row ranges (k + 1,); the
    row bounds (m,) (0 on the rows of a level without bounds), or None when no
    level has any.
    """
    offsets = [0]
    for lv in levels:
        offsets.append(offsets[-1] + lv.J.shape[0])
    J = np.ascontiguousarray(np.concatenate([lv.J for lv in levels]))
    if all(lv.lower is None for lv in levels):
        return J, np.concatenate([lv.dx for lv in levels]), tuple(offsets), None, None
    # δX and the row bounds in one concatenation (each numpy call costs µs here), then views.
    m = offsets[-1]
    rows = np.concatenate([lv.dx for lv in levels]
                          + [np.zeros(lv.dim) if lv.lower is None else lv.lower for lv in levels]
                          + [np.zeros(lv.dim) if lv.upper is None else lv.upper for lv in levels])
    return J, rows[:m], tuple(offsets), rows[m:2 * m], rows[2 * m:]


def level_names(names: list[str]) -> tuple[str, ...]:
    """The report labels of levels named ``names``: ``"level i"`` (1-based) where empty."""
    return tuple(name or f"level {i}" for i, name in enumerate(names, start=1))


@cache
def _index_names(n: int) -> tuple[str, ...]:
    """The default joint names of n columns: their indices."""
    return tuple(str(i) for i in range(n))


@dataclass
class LevelReport:
    """What happened at one priority level during a step.

    Attributes:
        name: The level's label (its task names joined by ``+``).
        dim: Number of task rows m.
        residual: ``‖J δq − δX‖`` over equality rows, plus the distance of
            inequality rows to their bounds [task units].
        singular_values: Singular values of the level's Jacobian projected
            into the null space of the levels above, in the W metric,
            descending (min(m, r),).
        rank: Number of singular values above the rank tolerance.
        damping: α² applied to each singular value (same shape).
        threshold: The filter threshold ε used.
        active_bounds: Joint names whose step bound is active (hqp only).
        status: ``"analytic"``, ``"unconstrained"`` (QP skipped, the
            unconstrained optimum was feasible), or the QP solver's status.
        iterations: QP iterations (0 when no QP ran).
        solve_time: QP solve time [s] (0 when no QP ran).
        qp_skipped: True when no QP was needed at this level.
    """

    # The step loop builds reports positionally: keep this order.
    name: str
    dim: int
    residual: float
    singular_values: np.ndarray
    rank: int
    damping: np.ndarray
    threshold: float = 0.0
    active_bounds: tuple[str, ...] = ()
    status: str = "analytic"
    iterations: int = 0
    solve_time: float = 0.0
    qp_skipped: bool = True

    @property
    def sigma_min(self) -> float:
        """Smallest singular value (0 for an empty level)."""
        return float(self.singular_values[-1]) if self.singular_values.size else 0.0

    @property
    def filtered(self) -> bool:
        """True when any singular value was damped."""
        return bool(np.any(self.damping > 0))


class StepBoundsAt(NamedTuple):
    """A step's bounds and where they were computed, for its reports.

    Attributes:
        bounds: The scheme's :class:`hqp.StepBounds`.
        q: The step's configuration (nq,).
        dq_prev: The previous step (nv,), or None.
    """

    bounds: object
    q: np.ndarray
    dq_prev: np.ndarray | None


@dataclass
class StepResult:
    """The outcome of one scheme step.

    Attributes:
        dq: Joint displacement δq (nv,) [rad]; always finite.
        levels: One report per priority level, highest priority first. An
            executor may hand over a :class:`DeferredReports` instead of the
            list; the list is built from it at the first read.
        scheme: Name of the scheme that produced it.
        extras: Scheme-specific diagnostics (e.g. the bounds used by hqp).
        problem: The :class:`StepProblem` this step solved.
        status: ``"ok"``, or ``"degraded"`` with the reason in the reports.
        executor: Which executor computed it (``"native"``, ``"reference"``,
            or the scheme's own name for schemes without executors), and why
            when it is not the one asked for.
        warm: The warm-start value the next step of the same scheme starts
            from (opaque; see :meth:`hqp.Scheme.solve`).
        step_bounds: The step bounds of a robot step and where they were
            computed (:meth:`bound_kind` reads them), or None.
        q_next: The configuration the step leads to, ``q ⊕ dq`` (nq,): equal
            to ``robot.integrate(q, result.dq)``, computed by the step itself
            (a closed loop sets ``q = result.q_next`` and pays no second
            integration); None for a step solved from matrices
            (:meth:`hqp.Scheme.solve`).

    An executor may hand over :attr:`levels`, :attr:`problem` and
    :attr:`extras` as one :class:`DeferredStep` (:meth:`deferred`): each is
    then built from the executor's arrays at its first read, and a step whose
    caller reads only ``dq`` or ``q_next`` pays for none of them.
    """

    dq: np.ndarray
    levels: list[LevelReport]
    scheme: str = ""
    extras: dict = field(default_factory=dict)
    problem: StepProblem | None = None
    status: str = "ok"
    executor: str = ""
    warm: object = None
    step_bounds: StepBoundsAt | None = field(default=None, repr=False)
    q_next: np.ndarray | None = field(default=None, repr=False, compare=False)

    @classmethod
    def deferred(cls, dq: np.ndarray, source: DeferredStep, scheme: str, executor: str,
                 warm: object, step_bounds: StepBoundsAt | None,
                 q_next: np.ndarray | None) -> StepResult:
        """A result whose levels, problem and extras ``source`` builds at their first read.

        The status is ``"ok"``. Arguments as the attributes of the same names.
        """
        result = cls.__new__(cls)
        result.__dict__ = {"dq": dq, "_levels": source, "scheme": scheme, "_extras": source,
                           "_problem": source, "status": "ok", "executor": executor,
                           "warm": warm, "step_bounds": step_bounds, "q_next": q_next}
        return result

    def __getstate__(self) -> dict:
        # A copy or pickle holds the built objects, not the executor's deferred source.
        state = self.__dict__.copy()
        state["_levels"], state["_problem"], state["_extras"] = (self.levels, self.problem,
                                                                 self.extras)
        return state

    def bound_kind(self) -> tuple[list[str], list[str]] | None:
        """Which rule set each step bound: ``(lower kinds, upper kinds)``, (nv,) each.

        Computed on this call from :attr:`step_bounds`
        (:meth:`hqp.StepBounds.kinds`); None for a step without them.
        """
        at = self.step_bounds
        return None if at is None else at.bounds.kinds(at.q, at.dq_prev)

    def summary(self, diagnosis: bool = True) -> str:
        """A per-level text report (one line per level).

        Args:
            diagnosis: Append, for every level not met, what is left and what
                blocks it (:func:`hqp.diagnose`, computed here, never in the
                step). Needs the result's problem; skipped without one.
        """
        lines = [f"{self.scheme} step: |dq| = {np.linalg.norm(self.dq):.3e} rad"
                 + (f" ({self.status})" if self.status != "ok" else "")]
        for i, lv in enumerate(self.levels, start=1):
            sv = ", ".join(f"{s:.3g}" for s in lv.singular_values)
            extra = ""
            if lv.active_bounds:
                extra += f", active bounds: {', '.join(lv.active_bounds)}"
            if not lv.qp_skipped:
                extra += f", QP {lv.status} in {lv.iterations} it"
            lines.append(
                f"  {i}. {lv.name:<28s} residual {lv.residual:.3e}  rank {lv.rank}/{lv.dim}  "
                f"sigma [{sv}]  damping max {lv.damping.max(initial=0.0):.2e}{extra}"
            )
        if diagnosis and self.problem is not None:
            unmet = diagnose(self).unmet
            if unmet:
                lines.append("  not met:")
                lines.extend(f"    {lv.index + 1}. {lv.message}" for lv in unmet)
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()

    @classmethod
    def from_dq(cls, problem: StepProblem, dq: np.ndarray, scheme: str = "") -> StepResult:
        """A result for a step computed by other means: residuals per level, no spectra.

        For outside schemes that compute ``dq`` themselves.

        Args:
            problem: The problem the step solves.
            dq: The step (nv,) [rad].
            scheme: The scheme's name.
        """
        dq = np.asarray(dq, dtype=float)
        if dq.shape != (problem.nv,):
            raise ShapeError(f"dq has shape {dq.shape}, expected ({problem.nv},)")
        reports = []
        for i in range(problem.k):
            a, b = problem.offsets[i], problem.offsets[i + 1]
            r = problem.J[a:b] @ dq - problem.dx[a:b]
            if problem.row_lower is not None:
                r = np.maximum(np.maximum(problem.row_lower[a:b] - r, r - problem.row_upper[a:b]),
                               0.0)
            reports.append(LevelReport(problem.names[i], b - a, float(np.linalg.norm(r)),
                                       np.zeros(0), 0, np.zeros(0),
                                       problem.filters[i].threshold, status=scheme or "outside"))
        return cls(dq=dq, levels=reports, scheme=scheme, problem=problem, executor=scheme)


class DeferredReports(ABC):
    """The numbers of a step's level reports, built into :class:`LevelReport` objects on read.

    An executor that returns its report numbers in arrays passes one of these
    as :attr:`StepResult.levels`: the step then pays for no Python objects it
    is not asked for.
    """

    __slots__ = ()

    @abstractmethod
    def reports(self) -> list[LevelReport]:
        """The level reports, highest priority first."""


class DeferredStep(DeferredReports):
    """A step's level reports, problem and extras, built from an executor's arrays on read.

    Passed to :meth:`StepResult.deferred`; each of the three is built once, at
    its first read through the result.
    """

    __slots__ = ()

    @abstractmethod
    def problem(self) -> StepProblem:
        """The step's problem."""

    @abstractmethod
    def extras(self) -> dict:
        """The step's ``extras`` (a new dict: the result owns it)."""


def _levels(self: StepResult) -> list[LevelReport]:
    levels = self.__dict__["_levels"]
    if type(levels) is not list and isinstance(levels, DeferredReports):
        levels = self.__dict__["_levels"] = levels.reports()
    return levels


def _set_levels(self: StepResult, levels: list[LevelReport] | DeferredReports) -> None:
    self.__dict__["_levels"] = levels


def _problem(self: StepResult) -> StepProblem | None:
    problem = self.__dict__["_problem"]
    if problem is not None and type(problem) is not StepProblem \
            and isinstance(problem, DeferredStep):
        problem = self.__dict__["_problem"] = problem.problem()
    return problem


def _set_problem(self: StepResult, problem: StepProblem | None) -> None:
    self.__dict__["_problem"] = problem


def _extras(self: StepResult) -> dict:
    extras = self.__dict__["_extras"]
    if type(extras) is not dict and isinstance(extras, DeferredStep):
        extras = self.__dict__["_extras"] = extras.extras()
    return extras


def _set_extras(self: StepResult, extras: dict) -> None:
    self.__dict__["_extras"] = extras


# Properties over the dataclass fields (set after the class is built, so that the dataclass
# does not take them for the fields' defaults): a deferred source is built at the first read.
StepResult.levels = property(_levels, _set_levels, doc="One report per priority level, "
                             "highest priority first (built at the first read).")
StepResult.problem = property(_problem, _set_problem, doc="The StepProblem this step solved "
                              "(built at the first read).")
StepResult.extras = property(_extras, _set_extras, doc="Scheme-specific diagnostics (built "
                             "at the first read).")


def check_levels(levels: list[LevelProblem], nv: int | None = None) -> int:
    """Validate a list of levels and return nv.

    Raises:
        InvalidInputError: No level, or a level that is not a LevelProblem.
        ShapeError: Levels with different numbers of columns, or not nv.
    """
    if not levels:
        raise InvalidInputError("no level given; pass a list of hqp.LevelProblem")
    for i, lv in enumerate(levels, start=1):
        if not isinstance(lv, LevelProblem):
            raise InvalidInputError(
                f"level {i} is a {type(lv).__name__}, expected hqp.LevelProblem(J, dx, ...)"
            )
    cols = {lv.J.shape[1] for lv in levels}
    if len(cols) != 1:
        raise ShapeError(f"levels have Jacobians with different column counts {sorted(cols)}; "
                         "every J must have nv columns")
    n = cols.pop()
    if nv is not None and n != nv:
        raise ShapeError(f"Jacobians have {n} columns, expected nv = {nv}")
    return n


def check_bounds(lower, upper, n: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Validate step bounds ``lower ≤ δq ≤ upper`` (either may be None)."""
    if lower is None and upper is None:
        return None, None
    lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
    hi = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=float)
    for nm, arr in (("lower", lo), ("upper", hi)):
        if arr.shape != (n,):
            raise ShapeError(f"step bound {nm} has shape {arr.shape}, expected ({n},)")
        if np.any(np.isnan(arr)):
            raise NonFiniteError(f"step bound {nm} holds NaN; use -inf/+inf for no bound")
    if np.any(lo > hi):
        idx = np.flatnonzero(lo > hi).tolist()
        raise BoundsError(f"step bounds have lower > upper at joints {idx} "
                          f"(lower={lo[idx]}, upper={hi[idx]})")
    return lo, hi
