"""Every numerical tolerance of the step, in one place.

Both executors read their tolerances here (and only here), so that the compiled
and the reference executor solve the same problem to the same standard. The
reasons behind each value are in ``docs/decisions.md``.
"""

RANK_TOLERANCE = 1e-9
"""Singular values at or below this (absolute) count as zero: ranks and
projectors ignore them and an undamped inverse gives them zero gain."""

FEASIBILITY_TOLERANCE = 1e-10
"""Bound violation accepted for an analytic (unconstrained) step [rad]."""

ACTIVE_BOUND_TOLERANCE = 1e-9
"""A joint whose step lies within this of a bound counts as active [rad]."""

CLIP_TOLERANCE = 1e-6
"""Largest bound violation of a QP solution treated as solver noise and
clipped back onto the bound [rad]; a larger one is a failed solve."""

ACTIVE_SET_ITERATIONS = 6
"""Working-set changes the compiled active-set QP may make before the QP
back-end takes over."""

ACTIVE_SET_TOLERANCE = 1e-9
"""Primal and dual tolerance of a KKT-verified active-set solution."""

NULL_DAMPING = 1e-3
"""Default μ of ``½ μ ‖δq_free‖²`` in each level's QP (only when a QP runs):
joint motion that moves none of the level's rows (``docs/decisions.md``)."""

TIE_BREAK = 1e-6
"""Smallest curvature the compiled executor gives a level's QP on the kernel of
its rows; below it (``null_damping`` < TIE_BREAK) the compiled executor runs
proximal iterations so that the optimum is the exact one."""

PROXIMAL_ITERATIONS = 30
"""Proximal iterations of the compiled executor when ``null_damping`` <
:data:`TIE_BREAK` (each one warm-started from the last working set)."""

PROXIMAL_TOLERANCE = 1e-13
"""Step between two proximal iterates [rad] below which they have converged."""

QP_RELAXATION = 1e-7
"""Slack the QP back-end path adds to both sides of each row (back-ends
misreport faces thinner than their own tolerance as infeasible)."""

ACTIVE_TOLERANCE = FEASIBILITY_TOLERANCE
"""A row whose bound lies within this of the current point counts as active
when looking for implicit equalities (QP back-end path)."""


HOLD_MET_TOLERANCE = 1e-4
"""Largest error [task units: m, rad] of an equality task (largest distance
outside its bounds, of an inequality task) for which it counts as met before a
step, and, for the step's linear prediction ``e + J δq``, as kept met by it:
the tasks the step then holds (:mod:`hqp.holding`). Loose on purpose, so that a
task a degraded step left slightly off is held again at the next one."""

HOLD_TOLERANCE = 1e-6
"""Error [m, rad] within which a held task counts as held after the step (an
inequality task: distance outside its bounds): the holding projection stops
when every held task is within it, and names those that are not in
``result.status``. Not smaller: coal's witness points on convex hulls are
noisy at ~1e-7 m, and the QP back-ends' row tolerance is ~1e-7."""

HOLD_ROW_BAND = 10.0
"""An inequality row enters the holding projection when it lies within this
factor times the largest held task's error of its bounds (farther inside, a
correction of that size cannot take it out; the check of the projected
configuration sees every row): the projection stays an equality problem,
solved in one compiled call, while no bound is near."""
