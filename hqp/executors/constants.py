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


# ---------------------------------------------------------- human-motion models
GEODESIC_TOLERANCE = 1e-9
"""End-posture error [rad] at which the shooting method of the kinetic-energy
geodesic (:mod:`hqp.human.models.geodesic`) has converged."""

OPTIMAL_CONTROL_TOLERANCE = 1e-10
"""Relative cost decrease (scipy ``ftol``/``xtol``) at which the spline
transcription of the optimal-control models (:mod:`hqp.human.models.transcription`)
stops."""

END_POSTURE_TOLERANCE = 1e-6
"""Hand-pose error (m, rad) the end-posture prediction
(:mod:`hqp.human.models.end_posture`) must reach to count as solved."""
