"""The native executor's steps: a StepProblem's arrays to the C++ core, its numbers to reports.

The arrays are already validated (:class:`~hqp.problem.StepProblem`); the core
gets every tolerance from :mod:`hqp.executors.constants`. A filter profile the
core does not evaluate (a custom one) returns None: the scheme then runs the
reference executor and says so (`result.executor`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hqp.errors import InvalidInputError, NoSolutionFound
from hqp.executors import constants as c
from hqp.executors.native import _core
from hqp.problem import (
    DeferredReports,
    DeferredStep,
    LevelProblem,
    LevelReport,
    StepProblem,
    StepResult,
    level_names,
    stack_levels,
)
from hqp.qp import QpBackend

STATUSES = ("unconstrained", "optimal", "no freedom", "iteration limit")
"""The core's level statuses, by code (the reference executor's words)."""

_ITERATION_LIMIT = 3
_ERRORS = {1: "infeasible start", 2: "bound violation"}


def _tolerances() -> _core.Tolerances:
    tol = _core.Tolerances()
    tol.rank = c.RANK_TOLERANCE
    tol.feasibility = c.EXACT_FEASIBILITY_TOLERANCE
    tol.clip = c.EXACT_CLIP_TOLERANCE
    tol.active = c.ACTIVE_BOUND_TOLERANCE
    tol.step = c.EXACT_STEP_TOLERANCE
    tol.dual = c.EXACT_DUAL_TOLERANCE
    tol.lstsq_rcond = c.LSTSQ_RCOND
    tol.zero_row = c.ZERO_ROW_TOLERANCE
    tol.independent_row = c.INDEPENDENT_ROW_TOLERANCE
    tol.working_rank = c.WORKING_RANK_TOLERANCE
    tol.direction = c.BLOCKING_DIRECTION_TOLERANCE
    tol.tie = c.TIE_TOLERANCE
    tol.iterations_per_row = c.EXACT_ITERATIONS_PER_ROW
    return tol


TOLERANCES = _tolerances()
"""The core's tolerances (built once from :mod:`hqp.executors.constants`)."""

_NO_MATRIX = np.zeros((0, 0))
_NO_VECTOR = np.zeros(0)
_NO_INTS = np.zeros(0, dtype=np.int32)


class NativeWarmStart(NamedTuple):
    """What one native hqp step leaves for the next to start from (read-only).

    Attributes:
        working: The working sets the level QPs and the regularisation ended
            with, one side per QP row (−1 held at its lower bound, +1 at its
            upper, 0 free), in a row (int32).
        lengths: The rows of each of the k + 1 QPs (int32; 0 where no QP ran).
    """

    working: np.ndarray
    lengths: np.ndarray


NO_WARM_START = NativeWarmStart(_NO_INTS, _NO_INTS)
"""Start cold (the first step)."""


def _filters(problem: StepProblem):
    """(profile codes, thresholds, max dampings) as lists, or None for a custom profile."""
    codes = [f.spec.compiled_code for f in problem.filters]
    if None in codes:
        return None
    return (codes, [f.threshold for f in problem.filters],
            [f.max_damping for f in problem.filters])


def solve_stack(problem: StepProblem) -> StepResult | None:
    """The corrected algorithm 6 in one native call; None for a custom filter profile.

    Args:
        problem: The step; equality rows only. ``problem.z``, when set, is
            projected into the null space of the whole stack.

    """
    filters = _filters(problem)
    if filters is None:
        return None
    S = _NO_MATRIX if problem.metric_factor is None else problem.metric_factor
    z = _NO_VECTOR if problem.z is None else problem.z
    dq, sigma, alpha2, rank, residual = _core.solve_stack(
        problem.J, problem.dx, problem.offsets, *filters, S, z, TOLERANCES)
    names, offsets, flt = problem.names, problem.offsets, problem.filters
    reports = [LevelReport(names[i], offsets[i + 1] - offsets[i], residual[i], sigma[i],
                           rank[i], alpha2[i], flt[i].threshold)
               for i in range(problem.k)]
    return StepResult(dq=dq, levels=reports, scheme="stack", problem=problem,
                      executor="native")


def solve_hqp(problem: StepProblem, null_damping: float,
              backends: Sequence[QpBackend] = (), on_failure: str = "degrade",
              warm: NativeWarmStart = NO_WARM_START) -> StepResult | None:
    """One exact hqp step in one native call; None for a custom filter profile.

    Each level's QP first tries the working set it ended with in the previous
    step (``warm``), kept only where it meets the KKT conditions, so a warm
    step is the cold step wherever the level's optimum is unique.

    Args:
        problem: The step, with its joint bounds (or none).
        null_damping: μ ≥ 0 of the free-motion damping of each level.
        backends: The QP back-end chain that solves the step when the core's
            active set hits its iteration cap on a level (it is finite by
            Bland's rule; the cap guards against cycling by rounding).
        on_failure: How the back-end path handles a level every back-end fails.
        warm: A previous step's ``result.warm`` (any other value: cold).

    Raises:
        NoSolutionFound: The core found its own iterate infeasible (a bug).
    """
    args = _hqp_arguments(problem)
    if args is None:
        return None
    if not isinstance(warm, NativeWarmStart):
        warm = NO_WARM_START
    raw = _core.solve_hqp(*args, warm.working, warm.lengths, float(null_damping), TOLERANCES)
    return _hqp_result(problem, raw, null_damping, backends, on_failure)


def solve_hqp_levels(levels: list[LevelProblem], lower: np.ndarray | None,
                     upper: np.ndarray | None, joint_names: tuple[str, ...],
                     null_damping: float, backends: Sequence[QpBackend] = (),
                     on_failure: str = "degrade",
                     warm: NativeWarmStart = NO_WARM_START) -> StepResult | None:
    """:func:`solve_hqp` of the levels' problem, the problem built at its first read.

    The result is that of ``solve_hqp(StepProblem.stacked(levels, n, None, lower,
    upper, None, joint_names), ...)``, bit for bit (the same arrays reach the
    core); its :attr:`~hqp.StepResult.problem` is built from the arrays stacked
    here when it is read. The identity metric; no z.

    Args:
        levels: Levels :func:`hqp.problem.check_levels` accepted.
        lower: Checked joint step bounds (nv,) or None (``check_step_arguments``).
        upper: As ``lower``.
        joint_names: Checked names, one per column.
        null_damping: μ ≥ 0, checked.
        backends: As :func:`solve_hqp`.
        on_failure: As :func:`solve_hqp`.
        warm: As :func:`solve_hqp`.

    Returns:
        The step, or None for a custom filter profile (the caller takes the
        general path).

    Raises:
        NoSolutionFound: The core found its own iterate infeasible (a bug).
    """
    filters = tuple([lv.filter for lv in levels])
    codes = [f.spec.compiled_code for f in filters]
    if None in codes:
        return None
    J, dx, offsets, row_lower, row_upper = stack_levels(levels)
    if not isinstance(warm, NativeWarmStart):
        warm = NO_WARM_START
    raw = _core.solve_hqp(
        J, dx, offsets, _NO_VECTOR if row_lower is None else row_lower,
        _NO_VECTOR if row_upper is None else row_upper, codes,
        [f.threshold for f in filters], [f.max_damping for f in filters],
        _NO_VECTOR if lower is None else lower, _NO_VECTOR if upper is None else upper,
        _NO_MATRIX, warm.working, warm.lengths, float(null_damping), TOLERANCES)
    stacked = (J, dx, offsets, [lv.name for lv in levels], filters, row_lower, row_upper,
               lower, upper, joint_names)
    return _hqp_result(stacked, raw, null_damping, backends, on_failure)


class KeptHqp:
    """One native hqp step kept for the linearity check's re-solves (``_core.KeptHqp``).

    :meth:`solve` is :func:`solve_hqp`, bit for bit, and keeps the cascade
    before each level; :meth:`again` solves the problem with the δX factors of
    its levels changed, from the first level whose factor changed, as the
    fused step's check does (``hqp_native::FusedStep::resolve``): the two paths
    then agree to rounding where re-solving every level would part them by
    what a near-singular level below amplifies. A step that leaves the core
    (a level at its iteration cap, the back-end chain) is not kept: its
    re-solves are whole ones.

    Args:
        problem: The step (a compiled filter profile on every level).
        null_damping: μ ≥ 0.
        backends: The back-end chain (:func:`solve_hqp`'s).
        on_failure: :func:`solve_hqp`'s.
        warm: The previous step's warm start.
    """

    def __init__(self, problem: StepProblem, null_damping: float,
                 backends: Sequence[QpBackend], on_failure: str, warm: NativeWarmStart):
        args = _hqp_arguments(problem)
        if not isinstance(warm, NativeWarmStart):
            warm = NO_WARM_START
        self.problem = problem
        self._args = (null_damping, backends, on_failure)
        self._core = _core.KeptHqp(*args, warm.working, warm.lengths, float(null_damping),
                                   TOLERANCES)
        self._factors: list[float] | None = None

    @classmethod
    def of(cls, problem: StepProblem, null_damping: float, backends: Sequence[QpBackend],
           on_failure: str, warm: object) -> KeptHqp | None:
        """The kept step of ``problem``, or None for a filter profile without a compiled form."""
        if _filters(problem) is None:
            return None
        return cls(problem, null_damping, backends, on_failure, warm)

    def solve(self) -> StepResult:
        """The step (:func:`solve_hqp`'s result); the levels' factors are 1."""
        result = _hqp_result(self.problem, self._core.solve(), *self._args)
        self._factors = [1.0] * self.problem.k if _in_core(result) else None
        return result

    def again(self, scaled: StepProblem, factors: list[float], warm: object) -> StepResult:
        """``scaled`` (this problem with its levels' δX times ``factors``) solved again.

        From the first level whose factor changed since the last solve, from
        the last solve's working sets (``warm`` is that solve's ``result.warm``,
        used when the last solve was not kept).
        """
        null_damping, backends, on_failure = self._args
        if self._factors is None:
            return solve_hqp(scaled, null_damping, backends, on_failure, warm)
        start = 0
        while start < len(factors) and factors[start] == self._factors[start]:
            start += 1
        result = _hqp_result(scaled, self._core.resolve(scaled.dx, start), *self._args)
        self._factors = list(factors) if _in_core(result) else None
        return result


def _in_core(result: StepResult) -> bool:
    """Whether the core's own cascade gave ``result`` (not the back-end chain)."""
    return type(result.warm) is NativeWarmStart


def solve_hqp_again(problem: StepProblem, dx: np.ndarray, from_level: int,
                    null_damping: float, warm: NativeWarmStart = NO_WARM_START) -> StepResult:
    """``problem`` solved, then solved again with δX ``dx`` from level ``from_level`` on.

    ``_core.KeptHqp`` (``hqp_native::ResumableHqp``): the levels before ``from_level`` keep the
    first solve's point, basis and reports (they are not solved again), and
    the levels from there on start from the first solve's working sets, as a
    linearity check's re-solve would. The result is that of
    :func:`solve_hqp` on ``problem`` with ``dx``, warm-started from the first
    solve's ``result.warm``, up to rounding; this entry lets the two be compared.

    Args:
        problem: The first problem (a compiled filter profile on every level).
        dx: The second problem's δX (m,), equal to ``problem.dx`` on every row
            of the levels before ``from_level``.
        from_level: The first level (0-based) whose δX may differ; 0 solves
            the whole cascade again.
        null_damping: μ ≥ 0 of both solves.
        warm: The first solve's warm start.

    Returns:
        The second solve's step (its levels' reports, warm start and
        regularisation report, as :func:`solve_hqp`'s).

    Raises:
        InvalidInputError: ``dx`` has another shape, differs on the levels
            before ``from_level``, ``from_level`` is not a level, or a
            level's filter profile has no compiled form.
        NoSolutionFound: The core found its own iterate infeasible (a bug).
    """
    dx = np.ascontiguousarray(dx, dtype=float)
    if dx.shape != problem.dx.shape:
        raise InvalidInputError(f"dx must have shape {problem.dx.shape}, got {dx.shape}")
    if isinstance(from_level, bool) or not isinstance(from_level, int | np.integer) or not (
            0 <= from_level < problem.k):
        raise InvalidInputError(f"from_level must be a level in 0..{problem.k - 1}, got "
                                f"{from_level!r}")
    above = problem.offsets[int(from_level)]
    if not np.array_equal(dx[:above], problem.dx[:above]):
        raise InvalidInputError(f"dx differs from problem.dx before level {from_level} (rows "
                                f"0..{above - 1}): re-solve from the first level that changed")
    args = _hqp_arguments(problem)
    if args is None:
        raise InvalidInputError("a filter profile has no compiled form: the native cascade "
                                "does not solve this problem")
    if not isinstance(warm, NativeWarmStart):
        warm = NO_WARM_START
    kept = _core.KeptHqp(*args, warm.working, warm.lengths, float(null_damping), TOLERANCES)
    raw = kept.solve()
    if not raw[0]:  # the first solve's error is the answer
        raw = kept.resolve(dx, int(from_level))
    return _hqp_result(problem._replace(dx=dx), raw, null_damping, (), "degrade")


def solve_hqp_batch(problems: Sequence[StepProblem], null_damping: float,
                    threads: int | None = None, backends: Sequence[QpBackend] = (),
                    on_failure: str = "degrade") -> list[StepResult]:
    """Many independent hqp steps in one native call, across threads (GIL released).

    Each result is the one :func:`solve_hqp` returns for that problem, bit for
    bit: every problem is solved by the same sequential code, whichever thread
    takes it. A problem with a custom filter profile is solved by the reference
    executor (its ``executor`` says so).

    Args:
        problems: The steps (any sizes).
        null_damping: μ ≥ 0, the same for every problem.
        threads: Worker threads; None for ``os.cpu_count()``.
        backends: As :func:`solve_hqp`.
        on_failure: As :func:`solve_hqp`.

    Raises:
        InvalidInputError: ``threads`` is not a positive integer.
        NoSolutionFound: The core found its own iterate infeasible (a bug).
    """
    if threads is None:
        threads = os.cpu_count() or 1
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidInputError(f"threads must be a positive integer, got {threads!r}")
    problems = list(problems)
    args = [_hqp_arguments(p) for p in problems]
    native = [i for i, a in enumerate(args) if a is not None]
    columns = [list(col) for col in zip(*(args[i] for i in native), strict=True)] if native \
        else [[] for _ in range(11)]
    cold = [_NO_INTS] * len(native)
    raws = _core.solve_hqp_batch(*columns, cold, cold, float(null_damping), TOLERANCES, threads)
    results: list[StepResult | None] = [None] * len(problems)
    for i, raw in zip(native, raws, strict=True):
        results[i] = _hqp_result(problems[i], raw, null_damping, backends, on_failure)
    for i, result in enumerate(results):
        if result is None:
            from hqp.executors.reference.hqp import solve_hqp as reference

            results[i] = reference(problems[i], null_damping)
            results[i].executor = "reference (a filter profile has no compiled form)"
    return results


def _hqp_arguments(problem: StepProblem) -> tuple | None:
    """The core's arguments for ``problem`` (without μ and tolerances), or None."""
    filters = _filters(problem)
    if filters is None:
        return None
    # Empty arrays stand for the defaults: no bounds, equality rows, the identity metric.
    lb = _NO_VECTOR if problem.lower is None else problem.lower
    ub = _NO_VECTOR if problem.upper is None else problem.upper
    row_lower = _NO_VECTOR if problem.row_lower is None else problem.row_lower
    row_upper = _NO_VECTOR if problem.row_upper is None else problem.row_upper
    S = _NO_MATRIX if problem.metric_factor is None else problem.metric_factor
    return (problem.J, problem.dx, problem.offsets, row_lower, row_upper, *filters, lb, ub, S)


def _hqp_result(problem: StepProblem | tuple, raw: tuple, null_damping: float,
                backends: Sequence[QpBackend], on_failure: str) -> StepResult:
    """The StepResult of the core's numbers ``raw`` for ``problem``.

    ``problem``: the step, or the pieces :func:`solve_hqp_levels` stacked
    (:func:`_problem_of`). The levels' reports, the problem and ``extras``
    (the regularisation's report) are built at their first read (:class:`_Solved`).
    """
    error, message, dq, reals, ints = raw
    if error:
        raise NoSolutionFound(message, level=0, status=_ERRORS[error])
    stacked = type(problem) is tuple
    k1 = len(problem[2]) if stacked else problem.k + 1
    n = dq.shape[0]
    counts = ints[: 4 * k1].tolist()
    if _ITERATION_LIMIT in counts[k1: 2 * k1]:
        capped = counts[k1: 2 * k1].index(_ITERATION_LIMIT)
        return _on_backends(_problem_of(problem) if stacked else problem, backends,
                            null_damping, on_failure, capped)
    at = 4 * k1 + k1 * n
    warm = NativeWarmStart(ints[at + k1:], ints[at: at + k1])
    # The core's arrays are new for every call: the reports and the warm start share them.
    return StepResult.deferred(dq, _Solved(problem, reals, ints, counts), "hqp", "native", warm,
                               None, None)


def _problem_of(stacked: tuple) -> StepProblem:
    """The StepProblem of :func:`solve_hqp_levels`' pieces (the identity metric, no z)."""
    J, dx, offsets, names, filters, row_lower, row_upper, lower, upper, joint_names = stacked
    return StepProblem.of_stacked(J, dx, offsets, level_names(names), filters, row_lower,
                                  row_upper, lower, upper, None, None, None, joint_names)


class _Reports(DeferredReports):
    """The level reports of one native step, from the core's packed arrays.

    Args:
        problem: The step.
        reals: The core's reals: residual (k + 1), then every level's σ, then
            every level's α².
        ints: The core's ints: rank, status, iterations, σ count (k + 1 each),
            then the bound sides (k + 1, nv) row-major, then the working sets.
        counts: ``ints[:4 (k + 1)]`` as a list.
    """

    __slots__ = ("problem", "reals", "ints", "counts")

    def __init__(self, problem: StepProblem, reals: np.ndarray, ints: np.ndarray,
                 counts: list[int]):
        self.problem, self.reals, self.ints, self.counts = problem, reals, ints, counts

    def report(self, i: int) -> LevelReport:
        """The report of QP ``i`` (a level, or the regularisation at k)."""
        counts, n = self.counts, self.problem.nv
        k1 = len(counts) // 4
        sigmas = counts[3 * k1:]
        a = k1 + sum(sigmas[:i])  # σ of every level from k1, then α² of every level
        return self._report(i, a, sum(sigmas),
                            self.ints[4 * k1 + i * n: 4 * k1 + (i + 1) * n].tolist())

    def reports(self) -> list[LevelReport]:
        """See :meth:`hqp.problem.DeferredReports.reports`."""
        counts, k, n = self.counts, self.problem.k, self.problem.nv
        k1 = k + 1
        sides = self.ints[4 * k1: 4 * k1 + k * n].tolist()
        sigmas = counts[3 * k1:]
        shift, out, a = sum(sigmas), [], k1
        for i in range(k):
            out.append(self._report(i, a, shift, sides[i * n: (i + 1) * n]))
            a += sigmas[i]
        return out

    def _report(self, i: int, a: int, shift: int, row: list[int]) -> LevelReport:
        """QP ``i``'s report: σ from ``reals[a]``, α² ``shift`` further, ``row`` its sides."""
        problem, reals, counts = self.problem, self.reals, self.counts
        k1 = problem.k + 1
        last = i == k1 - 1
        b = a + counts[3 * k1 + i]
        active = tuple(problem.joint_names[j] for j, v in enumerate(row) if v) \
            if any(row) else ()
        word = STATUSES[counts[k1 + i]]
        rank = counts[i]
        return LevelReport(
            "regularization" if last else problem.names[i],
            rank if last else problem.offsets[i + 1] - problem.offsets[i],
            float(reals[i]), reals[a:b], rank, reals[a + shift: b + shift],
            0.0 if last else problem.filters[i].threshold, active, word, counts[2 * k1 + i],
            0.0, word == "unconstrained")


class _Solved(DeferredStep):
    """A native hqp solve's level reports, problem and extras (built on read).

    Args:
        problem: The step, or :func:`solve_hqp_levels`' pieces of it (the
            StepProblem is then built at the first read of any of the three).
        reals: The core's reals (:class:`_Reports`).
        ints: The core's ints.
        counts: ``ints[:4 (k + 1)]`` as a list.
    """

    __slots__ = ("_step", "_numbers")

    def __init__(self, problem: StepProblem | tuple, reals: np.ndarray, ints: np.ndarray,
                 counts: list[int]):
        self._step = problem
        self._numbers = (reals, ints, counts)

    def problem(self) -> StepProblem:
        """See :meth:`hqp.problem.DeferredStep.problem`."""
        step = self._step
        if type(step) is tuple:
            step = self._step = _problem_of(step)
        return step

    def _reports(self) -> _Reports:
        return _Reports(self.problem(), *self._numbers)

    def reports(self) -> list[LevelReport]:
        """See :meth:`hqp.problem.DeferredReports.reports`."""
        return self._reports().reports()

    def extras(self) -> dict:
        """See :meth:`hqp.problem.DeferredStep.extras`."""
        problem = self.problem()
        return {"regularization": self._reports().report(problem.k), "lower": problem.lower,
                "upper": problem.upper}


def _on_backends(problem: StepProblem, backends: Sequence[QpBackend], null_damping: float,
                 on_failure: str, level: int) -> StepResult:
    """The step by the QP back-end chain, after the core's cap at ``level`` (0-based)."""
    from hqp.executors.backend_path import NO_WARM_START, _backend_result

    result = _backend_result(problem, backends, null_damping, NO_WARM_START, 0, on_failure)
    where = ("the regularisation" if level == problem.k
             else f"level {level + 1} ({problem.names[level]!r})")
    result.executor = (f"native → QP back-ends ({where}: the native active set hit its "
                       "iteration cap)")
    report = (result.extras["regularization"] if level == problem.k
              else result.levels[level])
    report.status = f"native active set: iteration limit; QP back-end: {report.status}"
    return result


def solve_on_backends(problem: StepProblem, backends: Sequence[QpBackend], null_damping: float,
                      on_failure: str) -> StepResult:
    """The step with every level QP solved by the QP back-end chain (``active_set=False``)."""
    from hqp.executors.backend_path import NO_WARM_START, _backend_result

    result = _backend_result(problem, backends, null_damping, NO_WARM_START, 0, on_failure)
    result.executor = "native → QP back-ends (active_set=False)"
    return result
