"""Exactness on ill-conditioned general hierarchies (``solve_levels``, ``null_damping=0``).

Seeded hierarchies after hlq's generator (``hqp_benchmarks.speed.hierarchies``): unit rows
``lower ≤ a x ≤ upper``, 30 % equalities, inequality rows at every level, a final ``x = 0``
level, no joint bounds; the first level's smallest singular value shrunk by 10^−U(1, 6).
Its exact optimum can then lie 1e5–1e6 from 0, which the exact solvers' rounding tests
must follow; a level's gap is relative to ``1 + ‖δX‖ + ‖ |J| |δq| ‖``.

The independent check of the first level: with no bounds, ``min ½‖w‖²`` subject to
``lower ≤ J x − δX − w ≤ upper`` equals ``min ½‖(I − P) v‖²`` over ``v`` in the band
``[δX + lower, δX + upper]`` (``P`` the projector onto the range of ``J``): a bounded
least-squares problem in the band's coordinates, well conditioned whatever ``x`` is, solved
by scipy's BVLS (no hqp code).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import lsq_linear

import hqp
from hqp_benchmarks.speed.hierarchies import FAMILIES, random_hierarchy

COUNT = 150
TOL = 1e-9


def _ill_first_level(rng: np.random.Generator) -> list[hqp.LevelProblem]:
    """A small hierarchy whose first level has 2+ rows and a shrunk smallest singular value."""
    while True:
        levels = random_hierarchy(rng, FAMILIES[0])
        first = levels[0]
        if first.dim >= 2 and len(levels) >= 3:
            break
    U, s, Vt = np.linalg.svd(first.J, full_matrices=False)
    s[-1] *= 10.0 ** -rng.uniform(1.0, 6.0)
    levels[0] = hqp.LevelProblem((U * s) @ Vt, first.dx, lower=first.lower, upper=first.upper)
    return levels


def _scale(level: hqp.LevelProblem, dq: np.ndarray) -> float:
    """The level's scale: ``1 + ‖δX‖ + ‖ |J| |δq| ‖``, the size of the terms its residual is
    made of (with ``|δq|`` at 1e6 the rounding of ``J δq`` alone is ~1e-10)."""
    return 1.0 + float(np.linalg.norm(level.dx)) + float(np.linalg.norm(np.abs(level.J)
                                                                         @ np.abs(dq)))


def _band_optimum(level: hqp.LevelProblem) -> float:
    """The first level's optimal residual, by BVLS in the band's coordinates."""
    U, s, _ = np.linalg.svd(level.J, full_matrices=False)
    rank = int(np.count_nonzero(s > 1e-12 * s[0]))
    Q = np.eye(level.dim) - U[:, :rank] @ U[:, :rank].T
    lo, hi = level.dx + level.lower, level.dx + level.upper
    fixed = lo == hi
    if fixed.all():
        return float(np.linalg.norm(Q @ lo))
    free = ~fixed
    target = -Q[:, fixed] @ lo[fixed]
    v = lsq_linear(Q[:, free], target, bounds=(lo[free], hi[free]), method="bvls",
                   tol=1e-15, max_iter=1000).x
    return float(np.linalg.norm(Q[:, free] @ v - target))


def test_reference_first_level_is_exact_when_ill_conditioned():
    """The reference executor: every level solved (no iteration limit, no 'a bug' error), the
    first level at the band optimum to 1e-9 (before the exact solver's rounding tests
    followed the iterate, 3 of 300 such hierarchies raised NoSolutionFound and 36 of their
    1,325 levels stopped at the iteration limit; this seed stops at one on trial 5)."""
    rng = np.random.default_rng(19)
    worst = 0.0
    for trial in range(COUNT):
        levels = _ill_first_level(rng)
        result = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0,
                                  executor="reference")
        assert all(lv.status != "iteration limit" for lv in result.levels), trial
        assert np.all(np.isfinite(result.dq))
        best = _band_optimum(levels[0])
        gap = (result.levels[0].residual - best) / _scale(levels[0], result.dq)
        assert abs(gap) <= TOL, (trial, result.levels[0].residual, best)
        worst = max(worst, abs(gap))
    assert worst <= TOL


def test_native_first_level_is_exact_when_ill_conditioned():
    """The native executor on the same problems, against the same check."""
    rng = np.random.default_rng(19)
    for trial in range(COUNT):
        levels = _ill_first_level(rng)
        result = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0)
        best = _band_optimum(levels[0])
        gap = (result.levels[0].residual - best) / _scale(levels[0], result.dq)
        assert result.executor == "native", (trial, result.executor)  # no back-end hand-over
        assert abs(gap) <= TOL, (trial, result.levels[0].residual, best, result.executor)


def test_native_every_level_matches_the_reference_when_one_is_ill_conditioned():
    """The speed report's ill-conditioned families (any one level's smallest singular value
    shrunk by 10^−U(1, 6), not only the first): the native core leaves no level above the
    reference executor's exact optimum by more than 1e-9 (relative to the level's scale),
    and hands no level to the QP back-ends."""
    from hqp_benchmarks.speed.hierarchies import level_gaps

    rng = np.random.default_rng(21)
    for family, count in ((FAMILIES[1], 60), (FAMILIES[4], 8)):
        assert family.ill_conditioned
        for trial in range(count):
            levels = random_hierarchy(rng, family)
            native = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0)
            reference = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0,
                                         executor="reference")
            assert native.executor == "native", (family.name, trial, native.executor)
            gaps = level_gaps(levels, native, reference)
            assert np.abs(gaps).max() <= TOL, (family.name, trial, gaps)
