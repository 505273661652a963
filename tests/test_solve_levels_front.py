"""``hqp.solve_levels`` keeps a built-in scheme's solver between calls: never a stale one."""

from __future__ import annotations

import numpy as np

import hqp
from hqp.schemes.hqp import HqpScheme


def _levels(rng):
    J1, J2 = rng.normal(size=(2, 6)), rng.normal(size=(3, 6))
    return [hqp.LevelProblem(J1, rng.normal(size=2), lower=np.array([-0.1, -np.inf]),
                             upper=np.array([0.1, 0.2])),
            hqp.LevelProblem(J2, rng.normal(size=3))]


class TaggedHqp(HqpScheme):
    """The hqp scheme, its results tagged."""

    def solve(self, problem, warm=None):
        result = super().solve(problem, warm)
        result.scheme = "tagged"
        return result


def test_a_registration_after_a_call_is_used_by_the_next_call(rng):
    """An explicit registration wins over the entry point, also after the entry point's
    solver was kept; removing it brings the built-in back."""
    levels = _levels(rng)
    first = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0)
    assert first.scheme == "hqp"
    hqp.plugins.register("scheme", "hqp", TaggedHqp)
    try:
        tagged = hqp.solve_levels(levels, scheme="hqp", null_damping=0.0)
        assert tagged.scheme == "tagged"
        np.testing.assert_array_equal(tagged.dq, first.dq)
    finally:
        hqp.plugins.unregister("scheme", "hqp")
    assert hqp.solve_levels(levels, scheme="hqp", null_damping=0.0).scheme == "hqp"


def test_kept_solver_gives_the_step_of_a_new_one(rng):
    """The second call (kept solver) equals a scheme built and solved by hand, bit for bit;
    options that do not hash (a list) build the scheme each call and agree too."""
    for _ in range(5):
        levels = _levels(rng)
        lower, upper = -np.full(6, 0.3), np.full(6, 0.3)
        by_hand = HqpScheme(None, None, null_damping=0.0).solve(
            hqp.StepProblem.from_levels(levels, lower=lower, upper=upper))
        for _ in range(2):
            kept = hqp.solve_levels(levels, "hqp", lower=lower, upper=upper, null_damping=0.0)
            np.testing.assert_array_equal(kept.dq, by_hand.dq)
            assert [lv.residual for lv in kept.levels] == [lv.residual for lv in by_hand.levels]
        listed = hqp.solve_levels(levels, "hqp", lower=lower, upper=upper, null_damping=0.0,
                                  fallback=["proxsuite"])
        np.testing.assert_array_equal(listed.dq, by_hand.dq)


def test_options_of_another_type_are_another_solver(rng):
    """``null_damping=0`` and ``null_damping=1e-3`` are two solvers; ``0`` and ``0.0`` the
    same step."""
    levels = _levels(rng)
    # Bounds that bind some joints, not all: at a vertex of the box μ changes nothing.
    lower, upper = -np.full(6, 0.2), np.full(6, 0.2)
    exact = hqp.solve_levels(levels, "hqp", lower=lower, upper=upper, null_damping=0)
    again = hqp.solve_levels(levels, "hqp", lower=lower, upper=upper, null_damping=0.0)
    damped = hqp.solve_levels(levels, "hqp", lower=lower, upper=upper, null_damping=1e-3)
    np.testing.assert_array_equal(exact.dq, again.dq)
    assert np.max(np.abs(exact.dq - damped.dq)) > 1e-6
