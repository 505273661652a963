"""Post-hoc diagnosis of a step: which task is left unmet, and what blocks it.

:func:`diagnose` reads only ``result.problem`` and ``result.dq`` (plus the
optional bound kinds, and ``result.extras["step_dq"]``, the
step before the holding of :mod:`hqp.holding`, in place of ``result.dq``), so
it works for the result of any scheme, built-in or outside
(``StepResult.from_dq``), and on any executor. Nothing here runs during a
step: :meth:`hqp.StepResult.summary` calls it lazily when the result is
printed.

For each level it reports

- every task's residual over its rows of ``J δq − δX`` (equality rows) or
  their excess over the band (inequality rows), in the problem's row units:
  task units scaled by ``sqrt(weight)`` (task units when the weight is 1),
  so that the tasks' squares sum to the level's squared residual;
- when the level is not met, its *blockers*, from the KKT conditions of the
  level at the solution. The descent direction of the level's cost
  ``d = −J_iᵀ ρ_i`` (``ρ_i`` the residual of equality rows, the excess of
  inequality rows) must be balanced by the rows of the higher levels and the
  active joint bounds::

      d = Σ_{k<i} J_kᵀ λ_k + Σ_{j active} s_j μ_j e_j,    μ_j ≥ 0

  (``s_j = +1`` at an upper bound, ``−1`` at a lower one), written in the
  coordinates ``y`` of the metric (``δq = S y``, columns multiplied by ``Sᵀ``)
  when the problem has one. The higher levels' multipliers are free, so they
  are eliminated first: the bound multipliers are the non-negative least
  squares solution (``scipy.optimize.nnls``) in the orthogonal complement of
  the higher levels' rows, and the λ_k the least-squares fit of what is left.
  A blocker's contribution is ``‖Sᵀ J_kᵀ λ_k‖`` or ``μ_j ‖Sᵀ e_j‖``; its share
  is that over the sum of all contributions and the part of ``d`` nothing
  explains (filter damping, free-motion damping, or an inexact solver).
  A bound direction that lies in the span of higher rows is credited to
  those rows.
- the directions the level loses: the rank of its rows alone (the robot's
  singularities) and in the null space of each prefix of higher levels, so
  the loss is attributed to the level whose rows take it.

Joint bounds: a StepProblem holds only the combined box ``lower ≤ δq ≤ upper``
(position, velocity and acceleration limits intersected), so a bound is
reported as ``"lower"`` or ``"upper"``. Its kind (values such as
``"position"``, ``"velocity"``, ``"acceleration"``) is reported as well from
the result's ``extras["bound_kind"]`` when an outside scheme sets it — a
sequence of ``nv`` strings (the same kind for both sides) or a pair of such
sequences ``(lower kinds, upper kinds)`` — and otherwise from
:meth:`hqp.StepResult.bound_kind` (hqp's steps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hqp.errors import InvalidInputError
from hqp.executors.constants import DIAGNOSIS_ACTIVE_TOLERANCE as ACTIVE_BOUND_TOLERANCE
from hqp.executors.constants import MET_FLOOR, MET_TOLERANCE, RANK_TOLERANCE

if TYPE_CHECKING:  # hqp.problem imports this module: its result prints the diagnosis
    from hqp.problem import StepProblem, StepResult

_PROBLEM_FIELDS = ("J", "dx", "offsets", "names", "row_lower", "row_upper", "lower", "upper",
                   "metric_factor", "tasks", "joint_names", "nv", "k")
"""What :func:`diagnose` reads of ``result.problem`` (a :class:`hqp.StepProblem`)."""

BLOCKER_SHARE = 0.02
"""A higher level or an active bound blocks when its share of the balance is
at least this fraction."""

MESSAGE_BLOCKERS = 8
"""At most this many blockers are named in a message (all are in ``blockers``)."""


@dataclass(frozen=True)
class TaskResidual:
    """One task's part of its level's residual.

    Attributes:
        label: The task's label.
        level: Index of its level (0-based).
        start: First row in the problem's stacked arrays.
        stop: One past its last row.
        residual: ``‖J δq − δX‖`` over its equality rows, plus the excess of
            its inequality rows over their band [row units: task units
            times ``sqrt(weight)``].
        requested: ``‖δX‖`` over its rows [row units].
    """

    label: str
    level: int
    start: int
    stop: int
    residual: float
    requested: float


@dataclass(frozen=True)
class ActiveBound:
    """A joint bound the step sits on.

    Attributes:
        joint: The joint's (velocity coordinate's) name.
        index: Its column in the problem.
        side: ``"lower"`` or ``"upper"``.
        value: The bound on δq [rad].
        kind: What the bound comes from (``"position"``, ``"velocity"``,
            ``"acceleration"``) when the result's ``extras["bound_kind"]``
            or :meth:`~hqp.StepResult.bound_kind` says so, else ``""``.
    """

    joint: str
    index: int
    side: str
    value: float
    kind: str = ""

    def describe(self) -> str:
        """E.g. ``right_elbow_flexion at its upper bound (position)``."""
        return f"{self.joint} at its {self.side} bound" + (f" ({self.kind})" if self.kind else "")


@dataclass(frozen=True)
class Blocker:
    """A higher level or an active bound that keeps a level from being met.

    Attributes:
        kind: ``"level"`` or ``"bound"``.
        name: The level's label or the joint's name.
        share: Its share of the KKT balance of the blocked level's cost
            gradient, in [0, 1].
        contribution: ``‖Sᵀ J_kᵀ λ_k‖`` or ``μ_j ‖Sᵀ e_j‖`` [row units² per
            rad, in the metric].
        level: The blocking level's index (0-based), or -1 for a bound.
        bound: The :class:`ActiveBound`, or None for a level.
    """

    kind: str
    name: str
    share: float
    contribution: float
    level: int = -1
    bound: ActiveBound | None = None

    def describe(self) -> str:
        """E.g. ``level 1 (head gaze)`` or ``right_elbow_flexion at its upper bound``."""
        if self.bound is not None:
            return self.bound.describe()
        return f"level {self.level + 1} ({self.name})"


@dataclass(frozen=True)
class LostRank:
    """Directions a level's rows lose, and to what.

    Attributes:
        lost: How many of the level's ``dim`` directions are lost.
        to_level: Index (0-based) of the higher level whose null space takes
            them, or -1 when the level's rows alone are rank deficient
            (a singular configuration).
        name: That level's label ("" for a singularity).
    """

    lost: int
    to_level: int
    name: str = ""


@dataclass(frozen=True)
class LevelDiagnosis:
    """The diagnosis of one priority level.

    Attributes:
        index: The level's index (0-based).
        name: Its label.
        dim: Its number of rows.
        residual: ``‖J δq − δX‖`` (equality rows) plus the band excess of
            inequality rows [row units].
        scale: ``max(‖δX‖, ‖J δq‖)`` the met test is relative to [row units].
        met: True when the residual is within :data:`MET_TOLERANCE` of scale.
        tasks: Each task's :class:`TaskResidual`; their squares sum to
            ``residual²``.
        blockers: For an unmet level, the higher levels and active bounds
            that balance its cost gradient, largest share first (empty when
            met).
        unexplained: Share of the gradient neither higher levels nor bounds
            balance (filter or free-motion damping, an inexact step) in
            [0, 1]; 0 when met.
        rank: Rank of the level's rows in the null space of the higher levels.
        lost: Where the level's lost directions go (:class:`LostRank`).
        damped: True when the scheme reported filter damping at this level.
        message: One line saying what is left and what blocks it ("" when met).
    """

    index: int
    name: str
    dim: int
    residual: float
    scale: float
    met: bool
    tasks: tuple[TaskResidual, ...]
    blockers: tuple[Blocker, ...] = ()
    unexplained: float = 0.0
    rank: int = 0
    lost: tuple[LostRank, ...] = ()
    damped: bool = False
    message: str = ""

    def blocked_by(self, name: str) -> bool:
        """True when a blocker is named ``name`` (a level label or a joint)."""
        return any(b.name == name for b in self.blockers)


@dataclass(frozen=True)
class StepDiagnosis:
    """The diagnosis of one step (:func:`diagnose`).

    Attributes:
        levels: One :class:`LevelDiagnosis` per level of the problem.
        active_bounds: Every joint bound the step sits on.
        scheme: The scheme that produced the result.
    """

    levels: tuple[LevelDiagnosis, ...]
    active_bounds: tuple[ActiveBound, ...]
    scheme: str = ""

    @property
    def unmet(self) -> tuple[LevelDiagnosis, ...]:
        """The levels not met."""
        return tuple(lv for lv in self.levels if not lv.met)

    @property
    def messages(self) -> tuple[str, ...]:
        """The message of every unmet level."""
        return tuple(lv.message for lv in self.unmet)

    def __str__(self) -> str:
        lines = [f"  level {lv.index + 1}: {lv.message}" for lv in self.unmet]
        return "\n".join(lines) if lines else "  every level met"


def diagnose(result: StepResult, *, tol: float = MET_TOLERANCE) -> StepDiagnosis:
    """Which tasks are left unmet by a step, and which levels and bounds block them.

    Args:
        result: A step's result; it must carry its problem (every built-in
            scheme's does; ``StepResult.from_dq`` for outside schemes).
        tol: Relative tolerance of the met test (see :data:`MET_TOLERANCE`).

    Returns:
        The :class:`StepDiagnosis`.

    Raises:
        InvalidInputError: The result carries no problem, or its dq does not
            match the problem's columns.
    """
    problem = result.problem
    if not (isinstance(problem, tuple) and all(hasattr(problem, f) for f in _PROBLEM_FIELDS)):
        raise InvalidInputError(
            f"result.problem is {type(problem).__name__}, expected an hqp.StepProblem; build "
            "outside results with hqp.StepResult.from_dq(problem, dq)")
    # The step that solved the problem: before the holding's correction, which is
    # second order and answers the problem at another configuration.
    dq = np.asarray((result.extras or {}).get("step_dq", result.dq), dtype=float)
    if dq.shape != (problem.nv,):
        raise InvalidInputError(f"result.dq has shape {dq.shape}, expected ({problem.nv},) "
                                "for its problem")
    kinds = (result.extras or {}).get("bound_kind")
    if kinds is None and hasattr(result, "bound_kind"):
        kinds = result.bound_kind()
    bounds = active_bounds(problem, dq, kinds)
    S = problem.metric_factor
    r = problem.J @ dq - problem.dx
    rho = _excess(problem, r)
    damped = [bool(np.any(np.asarray(rep.damping) > 0)) for rep in result.levels] \
        if len(result.levels) == problem.k else [False] * problem.k
    levels = []
    for i in range(problem.k):
        levels.append(_level(problem, i, dq, r, rho, bounds, S, tol, damped[i]))
    return StepDiagnosis(tuple(levels), bounds, result.scheme)


def active_bounds(problem: StepProblem, dq: np.ndarray, bound_kind=None) -> tuple[ActiveBound, ...]:
    """The joint bounds ``δq`` sits on (see :data:`ACTIVE_BOUND_TOLERANCE`).

    Args:
        problem: The step's problem.
        dq: The step (nv,) [rad].
        bound_kind: Optional kinds per joint: ``nv`` strings, or a pair
            ``(lower kinds, upper kinds)``.
    """
    if problem.lower is None and problem.upper is None:
        return ()
    lower_kind, upper_kind = _kinds(bound_kind, problem.nv)
    out = []
    for side, b, kinds in (("lower", problem.lower, lower_kind),
                           ("upper", problem.upper, upper_kind)):
        if b is None:
            continue
        finite = np.isfinite(b)
        tol = ACTIVE_BOUND_TOLERANCE + 1e-6 * np.abs(np.where(finite, b, 0.0))
        hit = finite & ((dq <= b + tol) if side == "lower" else (dq >= b - tol))
        for j in np.flatnonzero(hit):
            out.append(ActiveBound(problem.joint_names[j], int(j), side, float(b[j]),
                                   kinds[j] if kinds is not None else ""))
    out.sort(key=lambda ab: ab.index)
    return tuple(out)


def _kinds(bound_kind, nv: int) -> tuple[list[str] | None, list[str] | None]:
    if bound_kind is None:
        return None, None
    arr = np.asarray(bound_kind, dtype=object)
    if arr.shape == (nv,):
        kinds = [str(k) for k in arr]
        return kinds, kinds
    if arr.shape == (2, nv):
        return [str(k) for k in arr[0]], [str(k) for k in arr[1]]
    raise InvalidInputError(f"extras['bound_kind'] has shape {arr.shape}; expected ({nv},) kinds "
                            f"per joint or (2, {nv}) for (lower, upper)")


def _excess(problem: StepProblem, r: np.ndarray) -> np.ndarray:
    """``ρ``: r on equality rows, the signed excess over the band on inequality rows."""
    if problem.row_lower is None:
        return r.copy()
    lo, hi = problem.row_lower, problem.row_upper
    return np.where(r > hi, r - hi, np.where(r < lo, r - lo, 0.0))


def _higher_rows(problem: StepProblem, i: int, r: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """Rows each higher level holds fixed.

    Its equality rows, and its inequality rows at (or past) their band's edge.
    """
    out = []
    for k in range(i):
        a, b = problem.offsets[k], problem.offsets[k + 1]
        rows = np.arange(a, b)
        if problem.row_lower is not None:
            lo, hi, rk = problem.row_lower[a:b], problem.row_upper[a:b], r[a:b]
            scale = 1e-9 * (1.0 + np.abs(rk))
            eq = (lo == 0.0) & (hi == 0.0)
            at_edge = (rk <= lo + scale) | (rk >= hi - scale)
            rows = rows[eq | at_edge]
        out.append((k, rows))
    return out


def _rank(M: np.ndarray) -> int:
    if M.size == 0:
        return 0
    return int(np.sum(np.linalg.svd(M, compute_uv=False) > RANK_TOLERANCE))


def _null_basis(M: np.ndarray, n: int) -> np.ndarray:
    """Orthonormal basis (n, n − rank) of the kernel of M (rows × n)."""
    if M.shape[0] == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(M, full_matrices=True)
    rank = int(np.sum(s > RANK_TOLERANCE))
    return vt[rank:].T


def _lost_rank(Ji: np.ndarray, higher: list[tuple[int, np.ndarray]], Jy: np.ndarray,
               names: tuple[str, ...]) -> tuple[int, tuple[LostRank, ...]]:
    """Rank of level rows Ji (in y) in the null space of the higher rows, and the losses."""
    m, n = Ji.shape
    lost = []
    rank = _rank(Ji)
    if rank < m:
        lost.append(LostRank(m - rank, -1, ""))
    stacked = np.zeros((0, n))
    for k, rows in higher:
        if rows.size == 0:
            continue
        stacked = np.vstack([stacked, Jy[rows]])
        N = _null_basis(stacked, n)
        new = _rank(Ji @ N) if N.shape[1] else 0
        if new < rank:
            lost.append(LostRank(rank - new, k, names[k]))
        rank = new
    return rank, tuple(lost)


def _level(problem: StepProblem, i: int, dq: np.ndarray, r: np.ndarray, rho: np.ndarray,
           bounds: tuple[ActiveBound, ...], S: np.ndarray | None, tol: float,
           damped: bool) -> LevelDiagnosis:
    a, b = problem.offsets[i], problem.offsets[i + 1]
    name = problem.names[i]
    tasks = tuple(
        TaskResidual(t.label, i, t.start, t.stop, float(np.linalg.norm(rho[t.start:t.stop])),
                     float(np.linalg.norm(problem.dx[t.start:t.stop])))
        for t in problem.tasks if t.level == i)
    residual = float(np.linalg.norm(rho[a:b]))
    scale = max(float(np.linalg.norm(problem.dx[a:b])),
                float(np.linalg.norm(problem.J[a:b] @ dq)))
    met = residual <= tol * scale + MET_FLOOR
    Jy = problem.J if S is None else problem.J @ S
    higher = _higher_rows(problem, i, r)
    rank, lost = _lost_rank(Jy[a:b], higher, Jy, problem.names)
    if met:
        return LevelDiagnosis(i, name, b - a, residual, scale, True, tasks, rank=rank,
                              lost=lost, damped=damped)
    blockers, unexplained = _blockers(problem, i, rho, bounds, higher, Jy, S)
    diag = LevelDiagnosis(i, name, b - a, residual, scale, False, tasks, blockers, unexplained,
                          rank, lost, damped)
    return _with_message(diag)


def _blockers(problem: StepProblem, i: int, rho: np.ndarray, bounds: tuple[ActiveBound, ...],
              higher: list[tuple[int, np.ndarray]], Jy: np.ndarray,
              S: np.ndarray | None) -> tuple[tuple[Blocker, ...], float]:
    """The KKT balance of level i's descent direction (module docstring)."""
    a, b = problem.offsets[i], problem.offsets[i + 1]
    n = problem.nv
    d = -(Jy[a:b].T @ rho[a:b])                        # descent direction in y (n,)
    dnorm = float(np.linalg.norm(d))
    scale = float(np.linalg.norm(Jy[a:b])) * float(np.linalg.norm(rho[a:b]))
    if dnorm <= 1e-9 * scale or dnorm == 0.0:
        # The residual lies where the level's rows cannot move: nothing to balance.
        return (), 0.0
    groups = [(k, rows) for k, rows in higher if rows.size]
    A = np.concatenate([Jy[rows].T for _, rows in groups], axis=1) if groups else np.zeros((n, 0))
    # Bound columns s_j Sᵀ e_j (rows of Sᵀ for column j: S[j, :]).
    B = np.zeros((n, len(bounds)))
    for c, ab in enumerate(bounds):
        col = np.zeros(n)
        col[ab.index] = 1.0
        if S is not None:
            col = S.T @ col
        B[:, c] = col if ab.side == "upper" else -col
    if A.shape[1]:
        u, s, _ = np.linalg.svd(A, full_matrices=False)
        Q = u[:, s > RANK_TOLERANCE * max(1.0, float(s[0]) if s.size else 1.0)]
    else:
        Q = np.zeros((n, 0))
    PB = B - Q @ (Q.T @ B)
    Pd = d - Q @ (Q.T @ d)
    from scipy.optimize import nnls  # scipy.optimize costs ~0.1 s to import: only when asked

    mu = nnls(PB, Pd)[0] if B.shape[1] else np.zeros(0)
    rest = d - B @ mu
    lam = np.linalg.lstsq(A, rest, rcond=None)[0] if A.shape[1] else np.zeros(0)
    unexplained = float(np.linalg.norm(rest - A @ lam))
    contributions: list[tuple[float, Blocker]] = []
    col = 0
    for k, rows in groups:
        block = A[:, col:col + rows.size] @ lam[col:col + rows.size]
        col += rows.size
        contributions.append((float(np.linalg.norm(block)),
                              Blocker("level", problem.names[k], 0.0, 0.0, level=k)))
    for c, ab in enumerate(bounds):
        contributions.append((float(mu[c] * np.linalg.norm(B[:, c])),
                              Blocker("bound", ab.joint, 0.0, 0.0, bound=ab)))
    total = sum(c for c, _ in contributions) + unexplained
    if total <= 0.0:
        return (), 0.0
    out = [Blocker(bl.kind, bl.name, c / total, c, bl.level, bl.bound)
           for c, bl in contributions if c / total >= BLOCKER_SHARE]
    out.sort(key=lambda bl: -bl.share)
    return tuple(out), unexplained / total


def _with_message(diag: LevelDiagnosis) -> LevelDiagnosis:
    parts = []
    head = f"{diag.name}: {diag.residual:.3g} left"
    if len(diag.tasks) > 1:
        worst = sorted(diag.tasks, key=lambda t: -t.residual)
        head += " (" + ", ".join(f"{t.label} {t.residual:.3g}" for t in worst
                                 if t.residual > 0.0) + ")"
    asked = float(np.sqrt(sum(t.requested ** 2 for t in diag.tasks)))
    head += f" of {asked:.3g} asked"
    parts.append(head)
    if diag.blockers:
        names = [bl.describe() for bl in diag.blockers[:MESSAGE_BLOCKERS]]
        if len(diag.blockers) > MESSAGE_BLOCKERS:
            names.append(f"{len(diag.blockers) - MESSAGE_BLOCKERS} more")
        parts.append("blocked by " + (names[0] if len(names) == 1
                                      else ", ".join(names[:-1]) + " and " + names[-1]))
    for ls in diag.lost:
        if ls.to_level < 0:
            parts.append(f"its rows span only {diag.dim - ls.lost} of {diag.dim} directions "
                         "(dependent rows or a singular configuration)")
        else:
            parts.append(f"loses {ls.lost} of {diag.dim} directions in the null space of level "
                         f"{ls.to_level + 1} ({ls.name})")
    if diag.unexplained >= BLOCKER_SHARE:
        why = ("filter damping" if diag.damped
               else "free-motion damping (null_damping) or an inexact step")
        parts.append(f"{100 * diag.unexplained:.0f}% unexplained ({why})")
    if not diag.blockers and not diag.lost and diag.unexplained < BLOCKER_SHARE:
        parts.append("nothing blocks it: the residual lies where its rows cannot move")
    return LevelDiagnosis(diag.index, diag.name, diag.dim, diag.residual, diag.scale, diag.met,
                          diag.tasks, diag.blockers, diag.unexplained, diag.rank, diag.lost,
                          diag.damped, "; ".join(parts))
