"""Holding of met tasks: after a step, the tasks it kept met are restored exactly.

A step meets its tasks to first order only: a foot held by an equality task
drifts by the second-order term of the step (centimetres for a 0.5 rad step,
a millimetre at 0.05 rad on Talos), an inequality task (support polygon,
clearance) leaves its bound by as much. Holding removes that drift. The
*held* tasks of a step are those

* met before it: an equality task within :data:`HOLD_MET_TOLERANCE` of its
  target, an inequality task within it of its bounds (a ``self_collision``
  with no pair near is met), and
* kept met by it to first order: the step's linear prediction ``e + J δq``
  within the same tolerance (a met posture the hand's reach moves away is
  not held: a higher level needed it).

At the candidate ``q ⊕ δq`` a Newton projection solves the levels down to the
lowest held one, with the levels' priorities,
undamped (no filter: the corrections are small, and a damped level would
leave a share of its error at every iterate), each level's equality rows
before its inequality rows so that the equalities are solved exactly: a
held task asks for ``J c = −e`` (back to its target), every inequality task of those levels for
``lower ≤ e + J c ≤ upper`` (back inside its bounds; rows farther inside than
:data:`HOLD_ROW_BAND` times the largest held error are left out, the check of
the next iterate watching them), a task that is not held for ``J c = 0`` (its
step is kept), and the regularisation makes ``c`` the smallest correction, so
the step of the levels below is kept in the held levels' null space. The joint step bounds
of the step apply to the total ``δq + c``. When every level of that problem can be met
(the usual case) its optimum is one small least-norm problem — the held, kept and
pinned rows as equalities under the joint bounds — solved directly and kept only with
its KKT certificate (:func:`_direct`); the scheme's cascade solves the projection
otherwise (a conflict, dependent rows, a metric). The projection repeats (the error
falls quadratically) until every held task is within
:data:`HOLD_TOLERANCE`, at most ``hold_iterations`` times, and the total
displacement ``(q ⊕ δq ⊕ c) ⊖ q`` becomes ``result.dq``: the caller's
``robot.integrate(q, result.dq)`` lands on the held configuration. A held
task still off after that (a conflict, a joint limit, the budget) is named
in ``result.status`` (``"degraded: not held: ..."``).

A stack the fused native step runs (:mod:`hqp.executors.native.step`) is
held inside that call by the same algorithm with the same constants
(``hqp_native/holding.hpp``); this module holds every other stack (the
pipeline: plugin tasks, ``time_budget``, a ``self_collision`` on its Python
path...) and the fused steps the native holding hands back.
"""

from __future__ import annotations

import functools
import math
import time
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from hqp.executors.constants import (
    ACTIVE_BOUND_TOLERANCE,
    EXACT_DUAL_TOLERANCE,
    FEASIBILITY_TOLERANCE,
    HOLD_KKT_TOLERANCE,
    HOLD_MET_TOLERANCE,
    HOLD_ROW_BAND,
    HOLD_ROW_TOLERANCE,
    HOLD_TOLERANCE,
    RANK_TOLERANCE,
)
from hqp.filtering import NO_FILTER
from hqp.problem import StepProblem, StepResult, TaskRows

HOLD_ITERATIONS = 6
"""Default Newton projections per step at most (:attr:`hqp.Scheme.hold_iterations`):
the feet's drift of a 0.5 rad step on Talos falls 5e-2 → 4e-4 → 2e-7 m, and a
clearance or support row the feet's correction moves takes one or two more
(a 0.05 rad step: one or two projections)."""


PIN_ROUNDS = 3
"""Rounds at most of the holding projection's pinned-row solves (:func:`_solve`):
rows a correction takes out of their bounds are pinned there and the equality
problem solved again; then the projection's QP."""

BOUND_ROUNDS = 8
"""Rounds at most of the direct projection's joint-bound active set
(:func:`_least_norm`): violated bounds are fixed, bounds whose multiplier has
the wrong sign released; a far reach's projection fixes 2–6 bounds in 1–3
rounds. At the cap the projection is solved by the cascade (:func:`_solve`)."""

HOLD_MIN_STEP = 3e-4
"""Steps with ``‖δq‖ ≤`` this [rad] are not checked (a cost choice): their
second-order drift, about ``½ L ‖δq‖²`` for links reaching ``L`` from the
joints, stays under 1e-7 for ``L`` up to 2 m, a tenth of
:data:`HOLD_TOLERANCE`. It spares a converged loop (the manikin's reach, held
on 288 of 300 steps: 200 → 350 µs per step) the evaluation at ``q ⊕ δq``."""


class HoldReport(NamedTuple):
    """What holding did in one step (``result.extras["hold"]``).

    Attributes:
        tasks: Labels of the held tasks.
        errors: Each held task's error after the step [task units]: its
            norm (equality) or largest distance outside its bounds
            (inequality), at ``q ⊕ result.dq``.
        iterations: Newton projections applied.
        not_held: Labels of held tasks still farther than
            :data:`HOLD_TOLERANCE` after the step.
        stopped_by: ``"budget"`` (the scheme's ``time_budget``),
            ``"iterations"`` (``hold_iterations`` used up) or ``""``.
    """

    tasks: tuple[str, ...]
    errors: dict
    iterations: int
    not_held: tuple[str, ...]
    stopped_by: str



@functools.cache
def _triangular_solve():
    """LAPACK's ``dtrtrs`` (scipy), imported at the first holding that needs it.

    Importing ``scipy.linalg`` takes ~0.3 s, which a scheme whose holdings all
    run in the native step never needs to pay.
    """
    from scipy.linalg.lapack import dtrtrs

    return dtrtrs

def _violation(e: np.ndarray, lower, upper) -> float:
    """Largest error component (lower is None: equality) or distance outside the bounds."""
    if e.size == 0:
        return 0.0
    if lower is None:
        return float(np.abs(e).max())
    out = np.maximum(np.maximum(lower - e, e - upper), 0.0)
    return float(out.max())


def held_tasks(problem: StepProblem, tasks, dq: np.ndarray) -> list[int]:
    """Indices (into ``tasks``) of the tasks a step of ``dq`` holds (module docstring).

    Args:
        problem: The step's problem (errors, Jacobians, bounds at ``q``).
        tasks: The stack's tasks in row order (the problem's layout).
        dq: The step (nv,).
    """
    predicted = problem.J @ dq
    out = []
    tol = HOLD_MET_TOLERANCE
    for i, (task, rows) in enumerate(zip(tasks, problem.tasks, strict=True)):
        a, b = rows.start, rows.stop
        e0 = problem.errors[a:b]
        s = 1.0 if task.weight == 1.0 else 1.0 / math.sqrt(task.weight)
        e1 = e0 + predicted[a:b] * s
        if task.is_inequality:
            if b == a:
                out.append(i)  # no row near its bound: met, and its rows at q ⊕ δq are watched
                continue
            lo, hi = problem.row_lower[a:b] * s, problem.row_upper[a:b] * s
            if _violation(e0, lo, hi) <= tol and _violation(e1, lo, hi) <= tol:
                out.append(i)
        elif b > a and _violation(e0, None, None) <= tol and _violation(e1, None, None) <= tol:
            out.append(i)
    return out


def _projection(robot, problem: StepProblem, tasks, held: set[int], last_level: int,
                lower, upper) -> tuple[StepProblem, dict[int, float]]:
    """The projection problem at the robot's current update, and each held task's error.

    Each level of the step down to ``last_level`` becomes two levels: its
    equality rows, then its inequality rows near their bounds. The equalities
    are then solved exactly (a level with inequality rows goes to the QP
    back-end, whose equality residual is its tolerance, ~1e-6), and what they
    may not do to the inequalities the next level restores, within their null
    space.
    """
    nv = robot.nv
    equality_blocks: list[list] = [[] for _ in range(last_level + 1)]
    inequality_blocks: list[list] = [[] for _ in range(last_level + 1)]
    errors: dict[int, float] = {}
    for i, (task, rows) in enumerate(zip(tasks, problem.tasks, strict=True)):
        if rows.level > last_level:
            break
        s = 1.0 if task.weight == 1.0 else math.sqrt(task.weight)
        if i in held or task.is_inequality:
            m = task.dim
            e = np.empty(m)
            J = np.empty((m, nv))
            lo, hi = task.compute_into(robot, e, J)
            if task.is_inequality:
                lo = np.full(m, -np.inf) if lo is None else np.asarray(lo, float)
                hi = np.full(m, np.inf) if hi is None else np.asarray(hi, float)
                if i in held:
                    errors[i] = _violation(e, lo, hi)
            else:
                # the norm, not the largest component: a frame's position (3 rows)
                # and angle each within the tolerance, as a user measures them
                errors[i] = float(np.linalg.norm(e))
            if s != 1.0:
                J *= s
                e = e * s
                if task.is_inequality:
                    lo, hi = lo * s, hi * s
            if task.is_inequality:
                if m:
                    slack = np.minimum(e / s - lo / s, hi / s - e / s)
                    inequality_blocks[rows.level].append((rows.label, J, -e, lo, hi, slack))
            else:
                equality_blocks[rows.level].append((rows.label, J, -e, None, None))
        else:  # not held: its step is kept, J c = 0 (J at q, scaled)
            m = rows.stop - rows.start
            equality_blocks[rows.level].append((rows.label, problem.J[rows.start:rows.stop],
                                                np.zeros(m), None, None))
    # Rows far inside their bounds cannot leave them by a correction of the size of
    # the errors: only those within a band of them enter the QP (the check of the
    # next iterate sees every row).
    band = HOLD_ROW_BAND * max(max(errors.values(), default=0.0), HOLD_TOLERANCE)
    # Rows far inside their bounds cannot leave them by a correction of the size of
    # the errors: only those within a band of them enter the QP (the check of the
    # next iterate sees every row); with none, the projection is an equality
    # problem, one compiled call.
    for level, group in enumerate(inequality_blocks):
        near = []
        for label, J, dx, lo, hi, slack in group:
            keep = slack < band
            if keep.all():
                near.append((label, J, dx, lo, hi))
            elif keep.any():
                near.append((label, J[keep], dx[keep], lo[keep], hi[keep]))
        inequality_blocks[level] = near
    blocks, offsets, names, filters, task_rows = [], [0], [], [], []
    a = 0
    for level in range(last_level + 1):
        for kind, group in (("equalities", equality_blocks[level]),
                            ("inequalities", inequality_blocks[level])):
            if not group:
                continue
            for label, J, dx, lo, hi in group:
                task_rows.append(TaskRows(label, len(names), a, a + J.shape[0]))
                blocks.append((J, dx, lo, hi))
                a += J.shape[0]
            offsets.append(a)
            names.append(f"{problem.names[level]} ({kind})")
            # Exact Newton: a filter's damping would make the projection converge
            # linearly (a damped level leaves a share of the error at each iterate).
            filters.append(NO_FILTER)
    if blocks:
        J = np.ascontiguousarray(np.concatenate([b[0] for b in blocks]))
        dx = np.concatenate([b[1] for b in blocks])
    else:
        J, dx = np.zeros((0, nv)), np.zeros(0)
    row_lower = row_upper = None
    if any(b[2] is not None for b in blocks):
        row_lower = np.concatenate([np.zeros(b[1].size) if b[2] is None else b[2]
                                    for b in blocks])
        row_upper = np.concatenate([np.zeros(b[1].size) if b[3] is None else b[3]
                                    for b in blocks])
    proj = StepProblem(J, dx, -dx, tuple(offsets), tuple(names), tuple(filters),
                       tuple(task_rows), row_lower, row_upper, lower, upper, problem.metric,
                       problem.metric_factor, None, problem.joint_names, robot._q)
    return proj, errors


def _projected(scheme, problem: StepProblem, warms: dict) -> np.ndarray:
    """``scheme.solve_projection(problem)``, warm from the last projection of its shape.

    ``warms`` maps a projection's shape (its levels) to the warm start its
    last solve in this step ended with: the pinned solve's working set is the
    refinement's, and a second projection often has the first one's. The warm
    start is kept only where it meets the KKT conditions, so the correction is
    the cold one.
    """
    key = (problem.offsets, problem.names)
    result = scheme.solve_projection(problem, warms.get(key))
    warms[key] = result.warm
    return result.dq


def _solve(scheme, proj: StepProblem, warms: dict | None = None) -> np.ndarray:
    """The projection's correction: equality solves first, the QP only when they cannot tell.

    1. Without its inequality levels: one compiled call. When the correction
       keeps every inequality row inside its bounds (to
       :data:`~hqp.executors.constants.FEASIBILITY_TOLERANCE`), it is the
       lexicographic optimum with them too (optimal over a larger set and
       inside the smaller one, at every level).
    2. Else the rows it takes out are pinned to the bound they cross, as an
       equality level in place of their inequality level, and solved again
       (one compiled call; rows the new correction takes out join, at most
       :data:`PIN_ROUNDS` times). A correction that meets every equality and
       pinned row, keeps the other rows inside, stays off the joint bounds and
       satisfies the KKT conditions of ``min ½ cᵀWc`` under those constraints
       (stationarity to :data:`~hqp.executors.constants.HOLD_KKT_TOLERANCE`,
       every pinned row's multiplier of the sign that holds it at its bound) is
       that QP's unique optimum, so the lexicographic one: the problem is
       feasible at every level.
    3. Otherwise (a conflict, a bound, a sign) the whole problem is solved
       (the QP back-end path).

    Before all of these, :func:`_direct` tries the same pinned-row scheme as
    one small least-norm problem (no cascade); a correction it returns carries
    its own KKT certificate, so it is the one the steps above would find.

    Step 2 is what a support row on its margin needs (the feet's correction
    moves the CoM to first order): two compiled calls instead of the QP.

    ``warms``: the step's warm starts by projection shape (:func:`_projected`).
    """
    direct = _direct(proj)
    if direct is not None:
        return direct
    warms = {} if warms is None else warms
    if proj.row_lower is None:
        return _projected(scheme, proj, warms)
    inequality = np.zeros(proj.J.shape[0], dtype=bool)
    for i in range(proj.k):
        if not proj.level_equality(i):
            inequality[proj.offsets[i]:proj.offsets[i + 1]] = True
    watched = np.flatnonzero(inequality)
    lo, hi = proj.row_lower[watched], proj.row_upper[watched]
    pinned: dict[int, float] = {}  # row → the bound it is held at
    free = np.ones(watched.size, dtype=bool)  # watched rows not pinned
    for round_ in range(PIN_ROUNDS + 1):
        sub = _pinned(proj, pinned)
        c = _projected(scheme, sub, warms) if sub.J.shape[0] else np.zeros(proj.nv)
        if pinned and np.all(np.isfinite(c)):
            c = _refined(scheme, sub, c, warms)
        if not np.all(np.isfinite(c)):
            break
        r = proj.J[watched] @ c - proj.dx[watched]  # e + J c of the watched rows
        below = r < lo - FEASIBILITY_TOLERANCE
        above = r > hi + FEASIBILITY_TOLERANCE
        out = below | above
        if not out.any():
            if not pinned or _optimal(proj, sub, c, pinned):
                return c
            break
        if round_ == PIN_ROUNDS or not np.all(free[out]):
            break  # a pinned row still out: its level conflicts with the rows above it
        for j in np.flatnonzero(out):
            pinned[int(watched[j])] = float(lo[j] if below[j] else hi[j])
            free[j] = False
    return _projected(scheme, proj, warms)


def _least_norm(A: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """``min ½‖c‖²`` subject to ``A c = b`` and ``lower ≤ c ≤ upper`` (a joint-bound active set).

    Each round solves the rows for the least-norm ``c`` on the free joints (a
    QR factorisation of their columns, transposed), the fixed ones at their
    bound; violated bounds are then fixed, and otherwise the fixed bound whose
    multiplier ``ν = c − Aᵀλ`` has the wrong sign (< 0 at a lower bound,
    > 0 at an upper one) is released. At most :data:`BOUND_ROUNDS` rounds.

    Args:
        A: The rows (m, n), m ≤ n.
        b: Their targets (m,).
        lower: The lower joint bounds on ``c`` (n,), −inf for none.
        upper: The upper joint bounds (n,), +inf for none.

    Returns:
        ``(c, λ, fixed)`` (n,), (m,), (n,) bool — ``λ`` the rows' multipliers
        (``c = Aᵀλ`` on the free joints) — or None when no round ended
        optimal (rows dependent on the free joints — a diagonal of the
        factor at or below :data:`~hqp.executors.constants.RANK_TOLERANCE` —,
        a cycle, the cap).
    """
    m, n = A.shape
    fixed = np.zeros(n, dtype=bool)
    c = np.zeros(n)
    for _ in range(BOUND_ROUNDS + 1):
        free = ~fixed
        if int(free.sum()) < m:
            return None
        r = b - A[:, fixed] @ c[fixed]
        if m:
            Q, R = np.linalg.qr(A[:, free].T)
            if float(np.abs(np.diag(R)).min()) <= RANK_TOLERANCE:
                return None  # rows (nearly) dependent on the free joints: the cascade's case
            dtrtrs = _triangular_solve()
            t, _ = dtrtrs(R, r, lower=0, trans=1)  # Rᵀ t = r
            lam, _ = dtrtrs(R, t, lower=0)
            c[free] = Q @ t
        else:
            lam = np.zeros(0)
            c[free] = 0.0
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(lam))):
            return None
        below = free & (c < lower - ACTIVE_BOUND_TOLERANCE)
        above = free & (c > upper + ACTIVE_BOUND_TOLERANCE)
        if below.any() or above.any():
            c[below], c[above] = lower[below], upper[above]
            fixed |= below | above
            continue
        nu = np.where(fixed, c - A.T @ lam, 0.0)
        sign = np.where(lower == upper, 0.0, np.where(c == lower, 1.0, -1.0))
        big = max(float(np.abs(lam).max(initial=0.0)), float(np.abs(nu).max(initial=0.0)))
        wrong = fixed & (sign * nu < -EXACT_DUAL_TOLERANCE * big)
        if not wrong.any():
            return c, lam, fixed
        fixed[int(np.argmax(np.where(wrong, np.abs(nu), -1.0)))] = False
    return None


def _direct(proj: StepProblem) -> np.ndarray | None:
    """The projection's correction as one small least-norm problem, or None.

    Without a metric, the projection's optimum, when every level of it is met
    (the usual case: the held rows, the kept rows and the rows pinned at
    their bounds are independent and the joints can move), is the
    ``min ½‖c‖²`` over those rows as equalities, the other inequality rows
    inside their bounds and the joint bounds: :func:`_solve`'s pinned-row
    scheme with :func:`_least_norm` for the cascade. A correction is returned
    only with its certificate: every row met to
    :data:`~hqp.executors.constants.HOLD_ROW_TOLERANCE`, every other watched
    row inside its bounds (to
    :data:`~hqp.executors.constants.FEASIBILITY_TOLERANCE`), stationarity
    ``c = Aᵀλ + ν`` (``ν`` on the fixed joints) to
    :data:`~hqp.executors.constants.HOLD_KKT_TOLERANCE` relative, and every
    pinned row's and fixed bound's multiplier of the sign that holds it: the
    strictly convex QP's unique optimum, so the lexicographic one. None (the
    cascade decides) otherwise, or with a metric.
    """
    if proj.metric is not None:
        return None
    n = proj.nv
    lower = np.full(n, -np.inf) if proj.lower is None else proj.lower
    upper = np.full(n, np.inf) if proj.upper is None else proj.upper
    equality = np.ones(proj.J.shape[0], dtype=bool)
    for i in range(proj.k):
        if not proj.level_equality(i):
            equality[proj.offsets[i]:proj.offsets[i + 1]] = False
    rows_eq, watched = np.flatnonzero(equality), np.flatnonzero(~equality)
    pinned: dict[int, float] = {}  # row → the bound it is held at
    for round_ in range(PIN_ROUNDS + 1):
        order = sorted(pinned)
        rows = np.concatenate([rows_eq, np.array(order, dtype=int)])
        A = proj.J[rows]
        b = np.concatenate([proj.dx[rows_eq], [pinned[r] + proj.dx[r] for r in order]])
        found = _least_norm(A, b, lower, upper)
        if found is None:
            return None
        c, lam, fixed = found
        if np.any(np.abs(A @ c - b) > HOLD_ROW_TOLERANCE):
            return None
        free_c = c[~fixed] - A[:, ~fixed].T @ lam
        if np.linalg.norm(free_c) > HOLD_KKT_TOLERANCE * np.linalg.norm(c):
            return None
        open_ = np.array([r not in pinned for r in watched], dtype=bool)
        w = watched[open_]
        v = proj.J[w] @ c - proj.dx[w]  # e + J c of the open watched rows
        below = v < proj.row_lower[w] - FEASIBILITY_TOLERANCE if w.size else np.zeros(0, bool)
        above = v > proj.row_upper[w] + FEASIBILITY_TOLERANCE if w.size else np.zeros(0, bool)
        if not (below.any() or above.any()):
            signs = np.array([1.0 if pinned[r] == proj.row_lower[r] else -1.0 for r in order])
            held_lam = lam[rows_eq.size:]
            big = float(np.abs(lam).max(initial=0.0))
            if np.any(signs * held_lam < -EXACT_DUAL_TOLERANCE * big):
                return None
            return c
        if round_ == PIN_ROUNDS:
            return None
        for j in np.flatnonzero(below | above):
            pinned[int(w[j])] = float(proj.row_lower[w[j]] if below[j] else proj.row_upper[w[j]])
    return None


def _refined(scheme, sub: StepProblem, c: np.ndarray, warms: dict) -> np.ndarray:
    """``c`` and one refinement: the correction's own residual ``sub.dx − J c`` solved again.

    The compiled equality solve leaves ~1e-9 on a pinned row nearly dependent on
    the rows above it (Romeo's support row under the feet), ten times
    :data:`~hqp.executors.constants.FEASIBILITY_TOLERANCE`; one more compiled
    call on the residual (the joint bounds shifted by ``c``) removes it.
    """
    residual = sub.dx - sub.J @ c
    if float(np.abs(residual).max(initial=0.0)) <= FEASIBILITY_TOLERANCE:
        return c
    lower = None if sub.lower is None else sub.lower - c
    upper = None if sub.upper is None else sub.upper - c
    step = _projected(scheme, sub._replace(dx=residual, errors=-residual, lower=lower,
                                           upper=upper), warms)
    return c + step


def _pinned(proj: StepProblem, pinned: dict[int, float]) -> StepProblem:
    """The equality problem of ``proj``: its equality levels, each inequality level's pinned rows.

    A row pinned at bound ``b`` asks ``J c = b − e`` (``proj.dx`` is ``−e``).
    """
    rows, targets, offsets, names, filters = [], [], [0], [], []
    for i in range(proj.k):
        a, b = proj.offsets[i], proj.offsets[i + 1]
        if proj.level_equality(i):
            idx = np.arange(a, b)
            dx = proj.dx[a:b]
        else:
            idx = np.array(sorted(r for r in pinned if a <= r < b), dtype=int)
            dx = np.array([pinned[r] for r in idx]) + proj.dx[idx]
        if idx.size == 0:
            continue
        rows.append(idx)
        targets.append(dx)
        offsets.append(offsets[-1] + idx.size)
        names.append(proj.names[i])
        filters.append(proj.filters[i])
    if rows:
        index = np.concatenate(rows)
        J, dx = np.ascontiguousarray(proj.J[index]), np.concatenate(targets)
    else:
        J, dx = np.zeros((0, proj.nv)), np.zeros(0)
    return proj._replace(J=J, dx=dx, errors=-dx, offsets=tuple(offsets), names=tuple(names),
                         filters=tuple(filters), tasks=(), row_lower=None, row_upper=None)


def _optimal(proj: StepProblem, sub: StepProblem, c: np.ndarray,
             pinned: dict[int, float]) -> bool:
    """Whether ``c`` satisfies the KKT conditions of ``min ½ cᵀWc`` under ``sub``'s rows.

    ``sub``'s rows are equalities, those pinned (:func:`_pinned`) active
    inequalities, and the joint bounds ``c`` lies on (within
    :data:`~hqp.executors.constants.ACTIVE_BOUND_TOLERANCE`) active ones:
    every row met (to :data:`~hqp.executors.constants.HOLD_ROW_TOLERANCE`),
    ``W c = Aᵀ λ`` (to :data:`~hqp.executors.constants.HOLD_KKT_TOLERANCE`,
    relative), and each active inequality's multiplier of the sign that holds
    it (≥ 0 at a lower bound, ≤ 0 at an upper bound, relative to the largest).
    """
    A = sub.J
    if np.any(np.abs(A @ c - sub.dx) > HOLD_ROW_TOLERANCE):
        return False  # a level not met: the lexicographic optimum is not the constrained one
    order = [r for i in range(proj.k) for r in (
        range(proj.offsets[i], proj.offsets[i + 1]) if proj.level_equality(i)
        else sorted(r for r in pinned if proj.offsets[i] <= r < proj.offsets[i + 1]))]
    # +1: held at a lower bound (multiplier ≥ 0), −1: at an upper one, 0: free sign
    signs = [0.0 if row not in pinned else (1.0 if pinned[row] == proj.row_lower[row] else -1.0)
             for row in order]
    if proj.lower is not None:
        at_lower = c <= proj.lower + ACTIVE_BOUND_TOLERANCE
        at_upper = c >= proj.upper - ACTIVE_BOUND_TOLERANCE
        active = np.flatnonzero(at_lower | at_upper)
        if active.size:
            unit = np.zeros((active.size, proj.nv))
            unit[np.arange(active.size), active] = 1.0
            A = np.vstack([A, unit])
            signs += [0.0 if at_lower[j] and at_upper[j] else (1.0 if at_lower[j] else -1.0)
                      for j in active]
    g = c if proj.metric is None else proj.metric @ c
    lam, *_ = np.linalg.lstsq(A.T, g, rcond=None)
    if np.linalg.norm(A.T @ lam - g) > HOLD_KKT_TOLERANCE * np.linalg.norm(g):
        return False
    sign = np.array(signs)
    return bool(np.all(sign * lam >= -EXACT_DUAL_TOLERANCE * float(np.abs(lam).max())))


def hold(scheme, q: np.ndarray, result: StepResult, held: list[int],
         deadline: float | None, *, at_candidate: bool = False
         ) -> tuple[np.ndarray, HoldReport]:
    """Newton-project the step of ``result`` onto its held tasks (module docstring).

    Leaves the robot's kinematics at the returned configuration
    ``q ⊕ total`` (the evaluation that checked it, reused by a next step from
    there).

    Args:
        scheme: The scheme (its robot, layout, ``solve_projection``, ``hold_iterations``).
        q: The step's configuration (nq,).
        result: The step's result (``result.dq`` is the step to hold).
        held: Indices of the held tasks (:func:`held_tasks`).
        deadline: ``time.perf_counter()`` value after which no projection
            starts, or None.
        at_candidate: The robot's kinematics are already at ``q ⊕ result.dq``
            (the linearity check evaluated the tasks there): the first
            evaluation reuses them.

    Returns:
        The total displacement (nv,) from ``q`` and the :class:`HoldReport`.
    """
    robot, problem = scheme.robot, result.problem
    model = robot.model
    tasks = scheme._layout.tasks
    held_set = set(held)
    last_level = max(problem.tasks[i].level for i in held)
    lower, upper = problem.lower, problem.upper
    total = result.dq
    qc = pin.integrate(model, q, total)
    corrections = 0
    stopped = ""
    fresh = at_candidate  # the robot is at qc already
    warms: dict = {}  # the projections' warm starts in this step, by shape
    while True:
        if not fresh:
            robot._update_checked(qc)
        fresh = False
        proj_lower = None if lower is None else lower - total
        proj_upper = None if upper is None else upper - total
        proj, errors = _projection(robot, problem, tasks, held_set, last_level, proj_lower,
                                   proj_upper)
        if max(errors.values(), default=0.0) <= HOLD_TOLERANCE:
            break
        if corrections >= scheme.hold_iterations:
            stopped = "iterations"
            break
        if deadline is not None and time.perf_counter() > deadline:
            stopped = "budget"
            break
        c = _solve(scheme, proj, warms)
        if not np.all(np.isfinite(c)):
            break
        step = np.asarray(pin.difference(model, q, pin.integrate(model, qc, c)))
        if lower is not None:
            np.clip(step, lower, upper, out=step)
        total = step
        qc = pin.integrate(model, q, total)
        corrections += 1
    labels = tuple(tasks[i].label for i in held)
    by_label = {tasks[i].label: errors.get(i, 0.0) for i in held}
    not_held = tuple(tasks[i].label for i in held if errors.get(i, 0.0) > HOLD_TOLERANCE)
    return np.array(total, dtype=float), HoldReport(labels, by_label, corrections, not_held,
                                                    stopped if not_held else "")


def degraded(status: str, reason: str) -> str:
    """``status`` with ``reason`` added: ``"degraded: reason"`` (reasons joined by ``; ``)."""
    if status == "ok":
        return f"degraded: {reason}"
    if status == "degraded":
        return f"degraded: a level's solve failed (see its report); {reason}"
    return f"{status}; {reason}"


def describe(report: HoldReport) -> str:
    """The status reason of a hold with tasks not held, e.g. ``"not held: foot 3.1e-05"``."""
    parts = ", ".join(f"{label} {report.errors[label]:.1e}" for label in report.not_held)
    prefix = "budget; " if report.stopped_by == "budget" else ""
    return f"{prefix}not held: {parts}"


__all__ = ["HOLD_ITERATIONS", "HOLD_MIN_STEP", "HoldReport", "degraded", "describe", "hold",
           "held_tasks"]
