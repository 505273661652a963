"""The numerical tolerances of the step, its diagnosis and the task contract, in one place.

Both executors read their tolerances here (and only here), so that the native
and the reference executor solve the same problem to the same standard; the
diagnosis (:mod:`hqp.diagnostics`) and the contract test (:mod:`hqp.testing`)
read theirs here too. The reasons behind each value are in ``docs/decisions.md``.
``tests/test_constants.py`` fails on a tolerance defined twice. Defined beside
the code they belong to (one definition each): the quaternion check of
:mod:`hqp.robot`, coal's GJK tolerance (:mod:`hqp.collision`), the placo
scheme's frame match and the geometry of :mod:`hqp.human.geometry`.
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
"""Working-set changes of the first active set that polishes a QP back-end's
answer (plus four: :mod:`hqp.executors.backend_path`)."""

POLISH_ITERATIONS_PER_ROW = 6
"""KKT systems per QP row of the primal active set that polishes a QP
back-end's answer when its active rows are degenerate (a finite cap)."""

ACTIVE_SET_TOLERANCE = 1e-12
"""Primal and dual tolerance of a KKT-verified active-set solution."""

NULL_DAMPING = 1e-3
"""Default μ of ``½ μ ‖δq_free‖²`` in each level's QP (only when a QP runs):
joint motion that moves none of the level's rows (``docs/decisions.md``)."""

TIE_BREAK = 1e-6
"""Smallest curvature the QP back-end path gives a level's QP on the kernel of
its rows; below it (``null_damping`` < TIE_BREAK) it runs proximal iterations
so that the optimum is the exact one."""

PROXIMAL_ITERATIONS = 30
"""Proximal iterations of the QP back-end path when ``null_damping`` <
:data:`TIE_BREAK` (each one warm-started from the last working set)."""

PROXIMAL_TOLERANCE = 1e-13
"""Step between two proximal iterates [rad] below which they have converged."""

NNLS_ITERATIONS_PER_ROW = 3
"""Iteration cap of one non-negative least-squares solve of the implicit-
equality search, per candidate row (scipy's own default, made explicit);
at the cap the row is not shown locked and stays in the back-end's QP."""

QP_RELAXATION = 1e-7
"""Slack the QP back-end path adds to both sides of each row (back-ends
misreport faces thinner than their own tolerance as infeasible)."""

ACTIVE_TOLERANCE = FEASIBILITY_TOLERANCE
"""A row whose bound lies within this of the current point counts as active
when looking for implicit equalities (QP back-end path)."""


UNIT_NORM_TOLERANCE = 1e-6
"""Largest accepted ``| ‖u‖² − 1 |`` of a configuration's unit parts: a
free-flyer's or spherical joint's quaternion, a continuous or planar joint's
(cos θ, sin θ) pair (:meth:`hqp.Robot.check_configuration`)."""
# --- the diagnosis (hqp.diagnostics)

MET_TOLERANCE = 1e-6
"""A level is met when its residual is at most this fraction of its scale
(``max(‖δX_i‖, ‖J_i δq‖)``), plus :data:`MET_FLOOR`."""

MET_FLOOR = 1e-9
"""Absolute floor of the met test [row units]."""

DIAGNOSIS_ACTIVE_TOLERANCE = 1e-8
"""A joint bound is active when ``δq`` is within this (plus 1e-6 of the
bound's size) of it [rad]. Looser than the executors' own tolerance so that
back-end results clipped to the box count as active."""


# --- the task contract test (hqp.testing)

JACOBIAN_TOLERANCE = 1e-6
"""Largest |analytic − finite difference| entry, relative to max(1, max|J|)."""

TARGET_TOLERANCE = 1e-12
"""Largest |error| entry at the configuration the target was set from."""

# The active set of the QP back-end path (:mod:`hqp.executors.qp_active_set`).

PIVOT_TOLERANCE = 1e-12
"""A KKT system counts as singular when an LU pivot falls below this times its
largest entry (the null-space method then takes the dependent rows out)."""

DEPENDENT_ROW_TOLERANCE = 1e-10
"""A working-set row is dependent on those before it when its part outside
their span is below this times the first row's norm."""

NULL_STEP_TOLERANCE = 1e-10
"""A primal active-set step shorter than this times ``1 + ‖u‖∞`` is no step:
no row blocks it."""

BLOCKING_RATE_TOLERANCE = 1e-12
"""A row blocks a primal active-set step p only when ``|a p|`` exceeds this
times ``‖a‖∞ ‖p‖∞`` (smaller is the rounding of a row dependent on the working set)."""

# The exact solver: the reference executor's lexicographic QP and the native
# executor's, which follows it step for step. Relative values scale with the
# problem's own sizes (``1 +`` the bounds, the iterate, the cost).

EXACT_FEASIBILITY_TOLERANCE = 1e-12
"""Relative violation under which a point counts as meeting a row: rounding, never more."""

EXACT_CLIP_TOLERANCE = 1e-10
"""Largest relative box violation of the final δq clipped as rounding noise
(beyond it the exact solver reports a bug: every iterate is feasible)."""

EXACT_STEP_TOLERANCE = 1e-12
"""A subspace step shorter than this (relative) is zero: the point is the
subspace minimum and the multipliers decide."""

EXACT_DUAL_TOLERANCE = 1e-12
"""A multiplier below ``-EXACT_DUAL_TOLERANCE`` (relative) is negative."""

LSTSQ_RCOND = 1e-12
"""Relative cut-off of the exact solver's minimum-norm least-squares solves."""

EXACT_ITERATIONS_PER_ROW = 50
"""Iteration cap of one exact QP: ``EXACT_ITERATIONS_PER_ROW × (rows + variables) + 100``."""

ZERO_ROW_TOLERANCE = 1e-14
"""A constraint row whose norm is below this times the largest row's (or 1) is dropped."""

INDEPENDENT_ROW_TOLERANCE = 1e-10
"""Smallest singular value of the equality rows kept in the first working set
(a row that brings it below is dependent and left out)."""

WORKING_RANK_TOLERANCE = 1e-12
"""Singular values of the working rows above this span them (the rest is the
subspace the step moves in)."""

BLOCKING_DIRECTION_TOLERANCE = 1e-12
"""A row blocks a step p only when ``|G p|`` exceeds this times ``‖p‖``."""

TIE_TOLERANCE = 1e-12
"""Relative slack under which two blocking rows tie (Bland's rule picks the first)."""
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

HOLD_ROW_TOLERANCE = 1e-8
"""Residual [task units] within which a row of a holding projection's equality
solve counts as met (:func:`hqp.holding.hold`): a hundredth of
:data:`HOLD_TOLERANCE`; the compiled equality solve leaves ~1e-9 on the feet's
rows of a 0.05 rad Talos step."""

HOLD_KKT_TOLERANCE = 1e-9
"""Relative stationarity residual ``‖W c − Aᵀλ‖ / ‖W c‖`` below which a holding
correction found with its violated inequality rows pinned to their bounds (by
the direct least-norm solve or the cascade's equality solves) is accepted as the
projection's optimum (:func:`hqp.holding.hold`); above it, or with a multiplier
of the wrong sign, the next way of solving it is tried, the projection's QP last."""

COLLISION_BOUND_SLACK = 1e-6
"""Margin [m] taken off every distance lower bound of the collision broad phase
(:meth:`hqp.collision.PairSet.near`): a pair is given to coal unless its
bound, less this, is at least the activation distance. It covers the rounding
of the bound's arithmetic and coal's GJK tolerance on the distance the bound
starts from (1e-10 m); the cost of a larger margin is a few more coal calls."""

# ---------------------------------------------------------- human-motion models
GEODESIC_TOLERANCE = 1e-9
"""End-posture error [rad] at which the shooting method of the kinetic-energy
geodesic (:mod:`hqp.human.models.geodesic`) has converged."""

OPTIMAL_CONTROL_TOLERANCE = 1e-10
"""Relative cost decrease (scipy ``ftol``/``xtol``) at which the spline
transcription of the optimal-control models (:mod:`hqp.human.models.transcription`)
stops."""

CLEARANCE_SCALE = 1e-3
"""Penetration [m] below a surface that the optimal-control transcription's clearance
penalty (:mod:`hqp.human.models.transcription`, ``clearance=``) prices, held over the
whole reach, like a cost term of weight 1 along joint minimum jerk (1): the surface is a
near-hard bound, a few millimetres of penetration at most."""

END_POSTURE_TOLERANCE = 1e-6
"""Hand-pose error (m, rad) the end-posture prediction
(:mod:`hqp.human.models.end_posture`) must reach to count as solved."""

GJK_TOLERANCE = 1e-10
"""Convergence tolerance of coal's GJK [m] for the pair distances (``hqp.collision``
and the native step's pairs). coal's default (1e-6) leaves distances noisy at 1e-7 m,
which a finite-difference check of the Jacobian (and a 1e-4 m clearance test) would see."""
