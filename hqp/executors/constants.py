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


UNIT_NORM_TOLERANCE = 1e-6
"""Largest accepted ``| ‖u‖² − 1 |`` of a configuration's unit parts: a
free-flyer's or spherical joint's quaternion, a continuous or planar joint's
(cos θ, sin θ) pair (:meth:`hqp.Robot.check_configuration`)."""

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
