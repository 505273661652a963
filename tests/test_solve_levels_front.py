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


def _assert_same_result(a, b):
    """Two results equal in every number, report and problem field."""
    np.testing.assert_array_equal(a.dq, b.dq)
    assert (a.scheme, a.executor, a.status) == (b.scheme, b.executor, b.status)
    assert repr(a.levels) == repr(b.levels)
    assert repr(a.extras) == repr(b.extras)
    np.testing.assert_array_equal(a.warm.working, b.warm.working)
    np.testing.assert_array_equal(a.warm.lengths, b.warm.lengths)
    for name in hqp.StepProblem._fields:
        x, y = getattr(a.problem, name), getattr(b.problem, name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x == y, name


def test_levels_solved_without_the_problem_equal_the_scheme_on_the_problem(rng):
    """``solve_levels``' hqp path (the problem built at its first read) gives what the scheme
    gives on ``StepProblem.from_levels``: with and without step bounds, joint names, a warm
    start, an equality-only hierarchy, the reports read before and after the problem."""
    from hqp_benchmarks.speed.hierarchies import FAMILIES, random_hierarchy

    scheme = HqpScheme(None, None, null_damping=0.0)
    for family in FAMILIES:
        for i in range(6):
            levels = random_hierarchy(rng, family)
            n = levels[0].J.shape[1]
            bounds = {} if i % 2 else {"lower": -np.full(n, 0.5), "upper": np.full(n, 0.5)}
            names = None if i % 3 else [f"j{j}" for j in range(n)]
            by_hand = scheme.solve(hqp.StepProblem.from_levels(levels, joint_names=names,
                                                               **bounds))
            fast = hqp.solve_levels(levels, "hqp", null_damping=0.0, joint_names=names,
                                    **bounds)
            # This path builds no StepProblem in the call: it is built at the first read.
            assert not isinstance(fast.__dict__["_problem"], hqp.StepProblem)
            if i % 2:
                fast.problem  # noqa: B018 (the problem read first, the reports after)
            _assert_same_result(fast, by_hand)
            warm = hqp.solve_levels(levels, "hqp", null_damping=0.0, joint_names=names,
                                    warm=fast.warm, **bounds)
            _assert_same_result(warm, scheme.solve(hqp.StepProblem.from_levels(
                levels, joint_names=names, **bounds), by_hand.warm))
    equalities = [hqp.LevelProblem(rng.normal(size=(2, 5)), rng.normal(size=2)),
                  hqp.LevelProblem(np.eye(5), np.zeros(5))]
    _assert_same_result(hqp.solve_levels(equalities, "hqp", null_damping=0.0),
                        scheme.solve(hqp.StepProblem.from_levels(equalities)))


def test_plugin_state_changes_on_what_may_change_a_look_up(tmp_path):
    """``hqp.plugins.state()`` (what a kept solver is checked against) changes on a
    registration, a removal, a change of ``sys.path`` and ``importlib.invalidate_caches()``."""
    import importlib
    import sys

    before = hqp.plugins.state()
    assert hqp.plugins.state() == before
    hqp.plugins.register("scheme", "hqp_state_test", TaggedHqp)
    registered = hqp.plugins.state()
    hqp.plugins.unregister("scheme", "hqp_state_test")
    assert len({before, registered, hqp.plugins.state()}) == 3
    removed = hqp.plugins.state()
    sys.path.append(str(tmp_path))
    try:
        assert hqp.plugins.state() != removed
    finally:
        sys.path.remove(str(tmp_path))
    assert hqp.plugins.state() == removed
    importlib.invalidate_caches()
    assert hqp.plugins.state() != removed
