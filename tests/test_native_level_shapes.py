"""The native cascade on levels of every shape against what the levels above leave free.

A level's SVD is taken from a QR of A (more rows than free directions: a tall A) or of Aᵀ
(fewer: a wide A), and the null space below it from the same factors; both shapes, the square
one between them, rank-deficient levels, an empty freedom and inequality rows must give the
reference executor's step (which shares no code with the core) wherever the optimum is unique
(no damping), and the same step warm or cold where it damps.
"""

from __future__ import annotations

import numpy as np
import pytest

import hqp

TOL = 1e-9


def shaped_levels(rng, n, shapes, inequality):
    """One level per entry of ``shapes``: (rows relative to the freedom left, rank drop)."""
    levels, free = [], n
    for extra, drop in shapes:
        m = max(1, free + extra)
        rank = max(1, min(m, free) - drop) if free else 1
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        dx = rng.normal(size=m)
        if inequality and m > 1:
            lo = np.where(rng.random(m) < 0.5, -np.inf, -0.05)
            hi = np.where(np.isinf(lo), 0.05, np.inf)
            lo[0] = hi[0] = 0.0  # an equality row inside the inequality level
            levels.append(hqp.LevelProblem(J, dx, lower=lo, upper=hi))
        else:
            levels.append(hqp.LevelProblem(J, dx))
        free = max(0, free - min(rank, free))
    return levels


SHAPES = {
    "wide": [(-2, 0), (-1, 0), (-1, 1)],
    "square": [(0, 0), (0, 0)],
    "tall": [(3, 0), (2, 1)],
    "wide then tall": [(-3, 1), (4, 0), (1, 0)],
    "rank-deficient tall": [(-4, 0), (5, 2), (3, 1)],
}


@pytest.mark.parametrize("inequality", [False, True])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_every_level_shape_gives_the_reference_step(shape, inequality):
    rng = np.random.default_rng(7 + len(shape) + 31 * inequality)
    compared = 0
    for _ in range(25):
        n = int(rng.integers(6, 14))
        levels = shaped_levels(rng, n, SHAPES[shape], inequality)
        span = rng.uniform(0.02, 0.3, n)
        options = dict(lower=-span, upper=span)
        native = hqp.solve_levels(levels, "hqp", null_damping=0.0, **options)
        reference = hqp.solve_levels(levels, "hqp", null_damping=0.0, executor="reference",
                                     **options)
        assert native.executor == "native"
        assert np.all(native.dq >= -span) and np.all(native.dq <= span)
        np.testing.assert_allclose(native.dq, reference.dq, rtol=0, atol=TOL)
        for a, b in zip(native.levels, reference.levels, strict=True):
            assert a.rank == b.rank
            np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=0,
                                       atol=TOL)
        compared += 1
        # Damped (μ > 0): warm from this step equals cold.
        damped = dict(null_damping=1e-3, **options)
        cold = hqp.solve_levels(levels, "hqp", **damped)
        warm = hqp.solve_levels(levels, "hqp", warm=cold.warm, **damped)
        np.testing.assert_allclose(warm.dq, cold.dq, rtol=0, atol=TOL)
    assert compared == 25
