"""Priority properties of the analytic schemes (DESIGN §4.2-4.3)."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.human
import hqp.human.geometry


def random_levels(rng, n=12, dims=(3, 3, 3), filt=hqp.Filter()):
    return [hqp.LevelProblem(rng.normal(size=(m, n)), rng.normal(size=m), filter=filt)
            for m in dims]


@pytest.mark.parametrize("filt", [hqp.Filter(), hqp.Filter(2.0, 0.5)])
def test_lower_levels_never_change_level_one(rng, filt):
    """J_1 δq is the same with or without levels 2..k, and whatever they ask (1e-10)."""
    for _ in range(20):
        levels = random_levels(rng, dims=(3, 4, 5, 2), filt=filt)
        alone = hqp.solve_levels(levels[:1]).dq
        J1 = levels[0].J
        for k in range(2, 5):
            full = hqp.solve_levels(levels[:k]).dq
            np.testing.assert_allclose(J1 @ full, J1 @ alone, atol=1e-10)
        changed = levels[:1] + random_levels(rng, dims=(4, 5), filt=filt)
        np.testing.assert_allclose(J1 @ hqp.solve_levels(changed).dq, J1 @ alone, atol=1e-10)


def test_level_two_is_kept_when_level_three_conflicts(rng):
    """Level 2 is not disturbed by level 3 either (strict priority at every depth)."""
    levels = random_levels(rng, n=9, dims=(3, 3, 6))
    two = hqp.solve_levels(levels[:2]).dq
    three = hqp.solve_levels(levels).dq
    for lv in levels[:2]:
        np.testing.assert_allclose(lv.J @ three, lv.J @ two, atol=1e-10)


def test_feasible_stack_with_exact_inverses_meets_every_level(rng):
    """When the stacked tasks are compatible (total rank ≤ n), every level is met."""
    levels = random_levels(rng, n=12, dims=(3, 4, 5))
    res = hqp.solve_levels(levels)
    for lv, rep in zip(levels, res.levels, strict=True):
        np.testing.assert_allclose(lv.J @ res.dq, lv.dx, atol=1e-10)
        assert rep.residual < 1e-10 and rep.rank == lv.dim


def test_one_level_stack_equals_global(rng):
    """With one level, stack and global give the same δq, also filtered and weighted."""
    lv = random_levels(rng, n=8, dims=(5,), filt=hqp.Filter(1.5, 0.4))
    W = np.diag(rng.uniform(0.5, 2.0, 8))
    a = hqp.solve_levels(lv, scheme="stack", W=W).dq
    b = hqp.solve_levels(lv, scheme="global", W=W).dq
    np.testing.assert_allclose(a, b, atol=1e-13)
    # Both are the weighted, filtered pseudoinverse (paper eq. 5), which no scheme calls.
    np.testing.assert_allclose(a, hqp.filtered_pinv(lv[0].J, lv[0].filter, W) @ lv[0].dx,
                               atol=1e-12)


def conflicting_levels(rng, n=9):
    """Two levels that cannot both be met: level 2 asks other values of level 1's rows.

    Level 1: 3 rows; level 2: two of level 1's rows (mixed) plus one row of its own,
    asking targets that differ from level 1's. Whatever the order, only the level with
    priority gets its rows.
    """
    J1 = rng.normal(size=(3, n))
    J2 = np.vstack([rng.normal(size=(2, 3)) @ J1, rng.normal(size=(1, n))])
    return [hqp.LevelProblem(J1, rng.normal(size=3)), hqp.LevelProblem(J2, rng.normal(size=3))]


@pytest.mark.parametrize("scheme", ["stack", "hqp"])
@pytest.mark.parametrize("executor", ["native", "reference"])
def test_the_higher_of_two_conflicting_levels_wins(rng, scheme, executor):
    """Conflicting levels: the higher one achieves what it achieves alone (1e-10; met
    exactly when it fits the bounds), the lower one only what is left, and swapping the
    two swaps who wins — with and without a filter, and (hqp) under joint bounds."""
    n = 9
    for trial in range(10):
        filt = hqp.Filter() if trial % 2 == 0 else hqp.Filter(0.05, 0.01)
        one, two = conflicting_levels(rng, n)
        one, two = (hqp.LevelProblem(lv.J, lv.dx, filter=filt) for lv in (one, two))
        bounds = {}
        if scheme == "hqp":
            free = hqp.solve_levels([one], "stack", executor="reference").dq
            half = np.abs(free) + rng.uniform(0.05, 0.2, n)  # level 1 alone fits
            bounds = {"lower": -half, "upper": half}
        for first, second in ((one, two), (two, one)):
            alone = hqp.solve_levels([first], scheme, executor=executor, **bounds).dq
            res = hqp.solve_levels([first, second], scheme, executor=executor, **bounds)
            if first is one:
                np.testing.assert_allclose(first.J @ res.dq, first.dx, atol=1e-10)
            np.testing.assert_allclose(first.J @ res.dq, first.J @ alone, atol=1e-10)
            assert res.levels[1].residual > 1e-3  # the conflict is real


def test_rank_deficient_and_repeated_levels(rng):
    """A level repeating rows of a higher one gets rank 0 and changes nothing."""
    levels = random_levels(rng, n=10, dims=(3, 3))
    levels.append(hqp.LevelProblem(levels[0].J[:2] * 2.0, rng.normal(size=2)))
    res = hqp.solve_levels(levels)
    assert res.levels[2].rank == 0
    np.testing.assert_allclose(res.dq, hqp.solve_levels(levels[:2]).dq, atol=1e-12)


def test_weighted_stack_keeps_priority(rng):
    """Priorities also hold in a non-identity metric W."""
    levels = random_levels(rng, n=10, dims=(3, 4, 6))
    A = rng.normal(size=(10, 10))
    W = A @ A.T + 10 * np.eye(10)
    one = hqp.solve_levels(levels[:1], W=W).dq
    full = hqp.solve_levels(levels, W=W).dq
    np.testing.assert_allclose(levels[0].J @ full, levels[0].J @ one, atol=1e-10)


def test_null_space_term_does_not_disturb_tasks(rng):
    """Adding P z changes δq but not J δq for any level."""
    levels = random_levels(rng, n=12, dims=(3, 3))
    z = rng.normal(size=12)
    a = hqp.solve_levels(levels).dq
    b = hqp.solve_levels(levels, z=z).dq
    assert np.linalg.norm(a - b) > 1e-3
    for lv in levels:
        np.testing.assert_allclose(lv.J @ b, lv.J @ a, atol=1e-10)


def conflicting_manikin_stack(robot, q):
    """Three tasks on the right arm that cannot all be met: hand pose vs posture."""
    pose = robot.frame_pose(q, "right_palm")
    T = hqp.make_task("translation", "right_palm", target=pose.translation + [0.15, 0.1, 0.1])
    O = hqp.make_task("orientation", "right_hand",
                      target=pose.rotation @ hqp.human.geometry.exp3([0.0, 0.8, 0.4]))
    P = hqp.make_task("posture", target=robot.neutral())
    return T, O, P


def test_manikin_level_three_does_not_disturb_level_one(manikin):
    """On the manikin, the corrected stack keeps level 1; the paper's literal one does not."""
    q = hqp.human.rest_configuration(manikin)
    T, O, P = conflicting_manikin_stack(manikin, q)
    manikin.update(q)
    J1 = T.compute(manikin).jacobian
    one = hqp.make_scheme("stack", manikin, [[T]]).step(q).dq
    full = hqp.make_scheme("stack", manikin, [[T], [O], [P]]).step(q).dq
    literal = hqp.make_scheme("stack", manikin, [[T], [O], [P]], literal=True).step(q).dq
    np.testing.assert_allclose(J1 @ full, J1 @ one, atol=1e-10)
    assert np.linalg.norm(J1 @ literal - J1 @ one) > 1e-4


def test_paper_literal_equals_corrected_for_two_levels(rng):
    """The printed algorithm only differs from the third level on."""
    levels = random_levels(rng, n=10, dims=(3, 4))
    a = hqp.solve_levels(levels).dq
    b = hqp.solve_levels(levels, literal=True).dq
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_reports_expose_singular_values_rank_and_damping(rng):
    """Each level reports σ of its projected Jacobian, rank and the damping applied."""
    levels = random_levels(rng, n=8, dims=(3, 3), filt=hqp.Filter(50.0, 0.5))
    res = hqp.solve_levels(levels)
    for lv in res.levels:
        assert lv.singular_values.shape == (3,) and lv.rank == 3
        assert np.all(lv.damping > 0) and lv.filtered
        assert np.all(np.diff(lv.singular_values) <= 0)
    # The projected singular values of level 2 never exceed those of J_2 alone (interlacing).
    assert res.levels[1].singular_values[0] <= np.linalg.svd(levels[1].J)[1][0] + 1e-12
    assert "translation" not in res.summary() and "rank 3/3" in res.summary()


def test_inequality_level_rejected_by_analytic_schemes(rng):
    """stack and global raise UnsupportedTaskError for inequality rows."""
    lv = hqp.LevelProblem(rng.normal(size=(1, 5)), [0.0], lower=[0.0], upper=[np.inf])
    for scheme in ("stack", "global"):
        with pytest.raises(hqp.errors.UnsupportedTaskError, match="hqp"):
            hqp.solve_levels([lv], scheme=scheme)
