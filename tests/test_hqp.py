"""The hierarchical QP scheme (DESIGN §4.4): equivalences, lexicographic optimality, limits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from conftest import FlakyBackend, far_reach

import hqp
import hqp.human
from hqp.executors.constants import CLIP_TOLERANCE, QP_RELAXATION, TIE_BREAK
from hqp.plugins import available


class WarmStart:
    """Holds the warm start from one solve_hqp call to the next, as a scheme does."""

    def __init__(self):
        self.warm = None


def solve_hqp(levels, W=None, lower=None, upper=None, state=None, **options):
    """The hqp scheme on matrices (hqp.solve_levels), carrying ``state.warm`` along."""
    res = hqp.solve_levels(levels, "hqp", W, lower, upper,
                           warm=None if state is None else state.warm, **options)
    if state is not None:
        state.warm = res.warm
    return res

FILTERS = [hqp.Filter(), hqp.Filter(0.3, 0.1), hqp.Filter(0.3, 0.1, profile="step")]

BY_ACTIVE_SET = ("optimal",)
"""Status word of a level QP the native core's own active set settled (the reference's
word), not a QP back-end."""


# ----------------------------------------------------------------- helpers
def random_levels(rng, n=10, dims=(3, 4, 5), conflict=True, filt=None):
    """Levels with ranks from 1 to full; level 2 repeats a row of level 1 with another target."""
    levels = []
    for i, m in enumerate(dims):
        rank = int(rng.integers(1, m + 1))
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        dx = rng.normal(size=m)
        if conflict and i == 1:
            J[0] = 1.5 * levels[0].J[0]
        levels.append(hqp.LevelProblem(J, dx, filter=filt or hqp.Filter()))
    return levels


def tight_bounds(rng, n):
    """Small step bounds, most joints at one of their limits (lower = 0 or upper = 0)."""
    span = rng.uniform(0.05, 0.5, n)
    pos = rng.uniform(0.0, 1.0, n)
    at = rng.random(n) < 0.6
    pos[at] = rng.choice([0.0, 1.0], int(at.sum()))
    return -pos * span, (1.0 - pos) * span


def level_value(lv, dq):
    return 0.5 * float(np.sum((lv.J @ dq - lv.dx) ** 2))


def reference_level_optimum(levels, i, dq, lower, upper):
    """Level i alone as one dense QP on the whole δq, by daqp directly (not hqp's cascade).

    ``min ½‖J_i x − δX_i‖²`` subject to ``J_j x = J_j δq`` for j < i (the values hqp's
    higher levels achieved, rows made independent by one SVD) and ``lower ≤ x ≤ upper``.
    Returns None when daqp gives up (degenerate active sets), else the optimal value.
    """
    n = dq.size
    J, dx = levels[i].J, levels[i].dx
    A = b = None
    if i:
        above = np.vstack([lv.J for lv in levels[:i]])
        U, s, _ = np.linalg.svd(above, full_matrices=False)
        A = U[:, s > 1e-9 * s[0]].T @ above
        b = A @ dq
    # daqp needs P > 0: the 1e-12 shift moves the optimal value by < 1e-12.
    x = qpsolvers.solve_qp(J.T @ J + 1e-12 * np.eye(n), -J.T @ dx, A=A, b=b, lb=lower,
                           ub=upper, solver="daqp", primal_tol=1e-12)
    return None if x is None else level_value(levels[i], x)


def manikin_pool(robot, rng, q_target):
    """Every manikin task type, with targets read at a reachable configuration."""
    tasks = []
    for frame in ("right_palm", "left_palm"):
        t = hqp.make_task("translation", frame, gain=float(rng.uniform(0.1, 1.0)))
        t.set_target_from_configuration(robot, q_target)
        tasks.append(t)
    t = hqp.make_task("orientation", "right_hand", gain=float(rng.uniform(0.1, 1.0)))
    t.set_target_from_configuration(robot, q_target)
    tasks.append(t)
    head = robot.frame_pose(q_target, "head")
    tasks.append(hqp.make_task("gaze", "head", target=head.act(np.array([0.6, 0.0, 0.0])),
                               mode=str(rng.choice(["look_at", "axis"])),
                               gain=float(rng.uniform(0.1, 1.0))))
    tasks.append(hqp.make_task("posture", target=hqp.human.rest_configuration(robot),
                               gain=float(rng.uniform(0.05, 0.5))))
    return tasks


def random_start(robot, rng, outside):
    """Uniform inside the limits with half the joints at (or, if outside, beyond) a limit."""
    lo, hi = robot.lower, robot.upper
    span = hi - lo
    q = robot.random_configuration(rng)
    pick = rng.random(robot.nq) < 0.5
    side = rng.random(robot.nq) < 0.5
    shift = rng.uniform(0.01, 0.1, robot.nq) * span if outside else 1e-4 * span
    beyond = -1.0 if outside else 1.0
    q[pick] = np.where(side, lo + beyond * shift, hi - beyond * shift)[pick]
    return q


# --------------------------------------------------- equivalences (no bound active)
@pytest.mark.parametrize("filt", FILTERS, ids=["exact", "continuous", "step"])
def test_unbounded_hqp_equals_stack_on_random_problems(rng, filt):
    """With no bound and W = I, hqp equals stack to 1e-8 (ranks 1..full, conflicting rows):
    hqp on either executor against the reference executor's stack (numpy, no shared code
    with the native core that runs both native schemes)."""
    for _ in range(30):
        levels = random_levels(rng, filt=filt)
        a = hqp.solve_levels(levels, scheme="stack", executor="reference").dq
        for executor in ("native", "reference"):
            b = hqp.solve_levels(levels, scheme="hqp", executor=executor).dq
            np.testing.assert_allclose(b, a, atol=1e-8)


def test_far_bounds_hqp_equals_stack_and_skips_every_qp(rng):
    """Bounds that are never reached change nothing: hqp equals stack and runs no QP."""
    for _ in range(20):
        levels = random_levels(rng, filt=hqp.Filter(0.3, 0.1))
        stack = hqp.solve_levels(levels, scheme="stack", executor="reference").dq
        res = hqp.solve_levels(levels, scheme="hqp", lower=np.full(10, -1e3),
                               upper=np.full(10, 1e3))
        np.testing.assert_allclose(res.dq, stack, atol=1e-8)
        assert all(lv.qp_skipped for lv in res.levels)


def test_unbounded_hqp_equals_stack_on_the_manikin(manikin):
    """On the manikin without joint limits, hqp and stack give the same step, every step."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm")
    target = palm.translation + [0.15, 0.1, 0.1]
    stack = [[hqp.make_task("translation", "right_palm", target=target, gain=0.3)],
             [hqp.make_task("gaze", "head", target=target, gain=0.3)],
             [hqp.make_task("orientation", "right_hand", target=palm.rotation, gain=0.3)],
             [hqp.make_task("posture", target=manikin.neutral(), gain=0.1)]]
    filt = hqp.Filter(0.2, 0.05)
    a = hqp.make_scheme("stack", manikin, stack, filter=filt)
    b = hqp.make_scheme("hqp", manikin, stack, filter=filt, joint_limits=False)
    for _ in range(20):
        da, db = a.step(q).dq, b.step(q).dq
        np.testing.assert_allclose(db, da, atol=1e-8)
        q = manikin.integrate(q, da)


@pytest.mark.parametrize("filt", FILTERS, ids=["exact", "continuous", "step"])
def test_single_level_hqp_equals_global(rng, filt):
    """With one level and no bound, hqp equals global (to 1e-8), on either executor: both
    against ``hqp.filtered_pinv(J, filter) δX`` (paper eq. 5), which no scheme calls."""
    for _ in range(20):
        levels = random_levels(rng, dims=(7,), conflict=False, filt=filt)
        (lv,) = levels
        exact = hqp.filtered_pinv(lv.J, filt) @ lv.dx
        np.testing.assert_allclose(hqp.solve_levels(levels, scheme="global").dq, exact,
                                   atol=1e-8)
        for executor in ("native", "reference"):
            b = hqp.solve_levels(levels, scheme="hqp", executor=executor).dq
            np.testing.assert_allclose(b, exact, atol=1e-8)


# ------------------------------------------------ lexicographic optimality (bounds active)
@pytest.mark.parametrize("active_set", [True, False], ids=["active set", "back-end"])
def test_every_level_is_optimal_given_the_levels_above(rng, active_set):
    """With bounds active, each level's value equals its optimum under the higher levels' values.

    Reference: the level alone as one dense QP on δq (daqp directly), with ``J_j δq`` of
    the levels above fixed at what hqp achieved, and the bounds. Tolerance 1e-6 (relative):
    QP rows are relaxed by QP_RELAXATION (1e-7) and the step is clipped by up to
    CLIP_TOLERANCE (1e-6), each moving a level's value by about its gradient times that.
    Both ways of solving a level's QP are checked: the KKT-verified active set, and the
    back-end alone.
    """
    assert QP_RELAXATION <= 1e-7 and CLIP_TOLERANCE <= 1e-6
    compared = qps = 0
    for _ in range(40):
        levels = random_levels(rng, n=10, dims=(2, 3, 4))
        lower, upper = -rng.uniform(0.02, 0.3, 10), rng.uniform(0.02, 0.3, 10)
        res = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper,
                               null_damping=0.0,  # the exact lexicographic optimum
                               active_set=active_set)
        dq = res.dq
        assert np.all(dq >= lower) and np.all(dq <= upper)
        qps += sum(not lv.qp_skipped for lv in res.levels)
        for i, lv in enumerate(levels):
            best = reference_level_optimum(levels, i, dq, lower, upper)
            if best is None:  # daqp's own failure on a degenerate face, not hqp's
                continue
            compared += 1
            assert abs(level_value(lv, dq) - best) <= 1e-6 * (1.0 + best), (i, best)
    assert qps > 40 and compared > 60  # the bounds did bite; most levels were checked


# ----------------------------------------------------------- closed loop on the manikin
def test_ten_thousand_random_steps_respect_the_joint_limits(manikin):
    """100 episodes x 100 steps, random stacks of 1-4 manikin levels and targets.

    Starts inside (near the limits) never leave them beyond 1e-9; starts outside move
    monotonically back and end inside; δq is always finite.
    """
    rng = np.random.default_rng(3)
    steps = 0
    for episode in range(100):
        q_target = manikin.random_configuration(rng, margin=0.05)
        pool = manikin_pool(manikin, rng, q_target)
        order = rng.permutation(len(pool))[: int(rng.integers(1, 5))]
        scheme = hqp.make_scheme("hqp", manikin, [[pool[i]] for i in order], limit_gain=0.5)
        outside = episode % 2 == 1
        q = random_start(manikin, rng, outside)
        distance = manikin.limit_violation(q).max()
        assert (distance > 0) == outside
        for _ in range(100):
            dq = scheme.step(q).dq
            assert np.all(np.isfinite(dq))
            q = manikin.integrate(q, dq)
            new = manikin.limit_violation(q).max()
            if outside:
                assert new <= distance + 1e-12  # never farther out
            else:
                assert new <= 1e-9
            distance = new
            steps += 1
        assert distance <= 1e-9  # back inside
    assert steps == 10_000


# ---------------------------------------------------------------------- back-ends
def bounded_problem(rng):
    """Two levels of total rank < n with bounds active; the last level makes δq unique."""
    levels = random_levels(rng, n=10, dims=(3, 3), conflict=True)
    lower, upper = tight_bounds(rng, 10)
    return levels, lower, upper


@pytest.mark.parametrize("backend", [b for b in available("backend") if b != "proxsuite"])
def test_every_backend_gives_the_proxsuite_step(rng, backend):
    """Each installed back-end gives proxsuite's δq to 1e-6 on bounded problems (every QP
    by the back-end: the active-set shortcut off)."""
    for _ in range(10):
        levels, lower, upper = bounded_problem(rng)
        ref = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper, active_set=False)
        assert not all(lv.qp_skipped for lv in ref.levels)
        assert all(lv.qp_skipped or not lv.status.startswith("active set") for lv in ref.levels)
        res = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper, backend=backend,
                               active_set=False)
        np.testing.assert_allclose(res.dq, ref.dq, atol=1e-6)


def test_warm_started_active_set_is_the_lexicographic_optimum(rng):
    """Warm-started from the previous step's active bounds (the same bounded problem three
    times), the active-set levels are the exact lexicographic optimum (independent QP,
    1e-8 relative) and agree with the back-end alone (1e-5: its rows are relaxed by 1e-7,
    which ill-conditioned random levels amplify)."""
    solved_by_active_set = compared = 0
    for _ in range(30):
        levels, lower, upper = bounded_problem(rng)
        state = WarmStart()
        for _ in range(3):
            fast = solve_hqp(levels, lower=lower, upper=upper, state=state, null_damping=0.0)
            ref = solve_hqp(levels, lower=lower, upper=upper, active_set=False,
                            null_damping=0.0)
            np.testing.assert_allclose(fast.dq, ref.dq, atol=1e-5)
            assert np.all(fast.dq >= lower) and np.all(fast.dq <= upper)
            reports = fast.levels + [fast.extras["regularization"]]
            by_active_set = [r.status.startswith(BY_ACTIVE_SET) for r in reports]
            solved_by_active_set += sum(by_active_set)
            if not any(by_active_set):
                continue
            for i, lv in enumerate(levels):
                best = reference_level_optimum(levels, i, fast.dq, lower, upper)
                if best is not None:
                    compared += 1
                    assert abs(level_value(lv, fast.dq) - best) <= 1e-8 * (1.0 + best)
    assert solved_by_active_set > 30 and compared > 30


def test_active_set_with_a_joint_metric_equals_the_backend(rng):
    """With W = diag(w) (the box rows are then not unit rows in y) the active-set levels
    meet the bounds, and each level's value is its optimum under the levels above
    (independent QP; 1e-6 relative, the TIE_BREAK's reach in this metric)."""
    solved = 0
    for _ in range(20):
        levels, lower, upper = bounded_problem(rng)
        W = np.diag(rng.uniform(0.3, 3.0, 10))
        state = WarmStart()
        for _ in range(2):
            fast = solve_hqp(levels, W=W, lower=lower, upper=upper, state=state,
                             null_damping=0.0)
            assert np.all(fast.dq >= lower) and np.all(fast.dq <= upper)
            for i, lv in enumerate(levels):
                best = reference_level_optimum(levels, i, fast.dq, lower, upper)
                if best is not None:
                    assert abs(level_value(lv, fast.dq) - best) <= 1e-6 * (1.0 + best)
            reports = fast.levels + [fast.extras["regularization"]]
            solved += sum(r.status.startswith(BY_ACTIVE_SET) for r in reports)
    assert solved > 10


def test_active_set_matches_the_backend_along_a_manikin_run(manikin):
    """Along 300 steps with the wrist held at its limits, most QPs come from the active
    set, every level is met as well as by the back-end alone (½‖J δq − δX‖² within 1e-5:
    the back-end's relaxed, 1e-9-tolerance QPs drift from the exact optimum where the
    free-motion damping makes the levels nearly flat), and the limits hold. Exactness is
    checked on random problems above."""
    q0 = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q0, "right_palm").translation
    R0 = manikin.frame_pose(q0, "right_hand").rotation
    schemes = []
    for active_set in (True, False):
        T = hqp.make_task("translation", "right_palm", target=palm)
        O = hqp.make_task("orientation", "right_hand", target=R0)
        G = hqp.make_task("gaze", "head", target=palm + [0.3, 0.0, 0.0])
        schemes.append((hqp.make_scheme("hqp", manikin, [[T], [O], [G]], active_set=active_set),
                        T, O, G))
    q = q0.copy()
    shortcut = qps = 0
    for k in range(300):
        angle = 1.6 * np.sin(k / 40.0)  # far beyond the forearm and wrist ranges
        target = palm + 0.1 * np.array([np.sin(k / 25.0), np.cos(k / 31.0) - 1.0, 0.0])
        rot = pin.exp3(np.array([angle, 0.5 * angle, 0.0])) @ R0
        steps = []
        for scheme, T, O, G in schemes:
            T.set_target(target)
            O.set_target(rot)
            G.set_target(target + [0.3, 0.0, 0.0])
            steps.append(scheme.step(q))
        levels = steps[0].problem.levels  # what the step solved
        for lv in levels:
            fast, ref = level_value(lv, steps[0].dq), level_value(lv, steps[1].dq)
            assert abs(fast - ref) <= 1e-5
        reports = steps[0].levels + [steps[0].extras["regularization"]]
        qps += sum(not r.qp_skipped for r in reports)
        shortcut += sum(r.status.startswith(BY_ACTIVE_SET) for r in reports)
        q = manikin.integrate(q, steps[0].dq)
        assert np.all(manikin.limit_violation(q) <= 1e-9)
    assert qps > 100 and shortcut > 0.8 * qps


def test_failing_backend_raises_with_level_problem_and_status(manikin):
    """With no fallback and on_failure="raise", a back-end failure raises NoSolutionFound
    with the level, the QP and the status (tests/test_qp_fallback.py: the fallback chain)."""
    q, stack = far_reach(manikin)
    scheme = hqp.make_scheme("hqp", manikin, stack, backend=FlakyBackend(fail_at={1}),
                             active_set=False, fallback=(), on_failure="raise")
    with pytest.raises(hqp.errors.NoSolutionFound) as info:
        scheme.step(q)
    err = info.value
    assert err.level == 1 and err.status == "injected failure" and err.backend == "flaky"
    assert {"H", "g", "C", "l", "u"} <= set(err.problem)
    assert err.attempts == (("flaky", "injected failure"),)
    assert "level 1" in str(err) and "injected failure" in str(err)


def test_scheme_stays_usable_after_a_backend_failure(manikin):
    """After a failed step the warm start is intact: the retried step equals an unbroken run."""
    q, stack = far_reach(manikin)
    plain = hqp.make_scheme("hqp", manikin, stack, active_set=False)
    dq1 = plain.step(q).dq
    q2 = manikin.integrate(q, dq1)
    expected = plain.step(q2).dq
    flaky = FlakyBackend()
    scheme = hqp.make_scheme("hqp", manikin, stack, backend=flaky, active_set=False,
                             fallback=(), on_failure="raise")
    np.testing.assert_allclose(scheme.step(q).dq, dq1, atol=1e-12)
    flaky.fail_at = {flaky.calls + 1}
    with pytest.raises(hqp.errors.NoSolutionFound):
        scheme.step(q2)
    np.testing.assert_allclose(scheme.step(q2).dq, expected, atol=1e-12)


# ------------------------------------------------------------------ inequality tasks
def test_half_space_keeps_the_hand_above_the_table(manikin):
    """Level 1 keeps the palm above the table; level 2's target below it is met in x-y."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    z_table = palm[2] - 0.05
    target = palm + [0.08, -0.05, -0.15]  # 10 cm under the table top
    table = hqp.make_task("half_space", "right_palm", normal=(0, 0, 1), point=(0, 0, z_table),
                          gain=0.5)
    reach = hqp.make_task("translation", "right_palm", target=target, gain=0.3)
    scheme = hqp.make_scheme("hqp", manikin, [[table], [reach]])
    for _ in range(150):
        q = manikin.integrate(q, scheme.step(q).dq)
        z = manikin.frame_pose(q, "right_palm").translation[2]
        assert z >= z_table - 1e-4  # linearisation error only
    p = manikin.frame_pose(q, "right_palm").translation
    assert abs(p[2] - z_table) < 1e-3  # ends on the plane
    np.testing.assert_allclose(p[:2], target[:2], atol=1e-2)
    assert manikin.limit_violation(q).max() <= 1e-9


def test_inequality_rows_at_a_lower_level_leave_higher_levels_untouched(rng):
    """A satisfiable inequality level under an equality level: J_1 δq is unchanged."""
    for _ in range(20):
        top = random_levels(rng, n=10, dims=(4,), conflict=False)
        J = rng.normal(size=(3, 10))
        ineq = hqp.LevelProblem(J, rng.normal(size=3), lower=np.array([-0.1, 0.0, -np.inf]),
                                upper=np.array([0.1, np.inf, 0.2]))
        eq = random_levels(rng, n=10, dims=(3,), conflict=False)
        alone = hqp.solve_levels(top, scheme="hqp").dq
        res = hqp.solve_levels([*top, ineq, *eq], scheme="hqp")
        np.testing.assert_allclose(top[0].J @ res.dq, top[0].J @ alone, atol=1e-9)
        # It holds up to 1e-5: the level's QP trades its slack against the TIE_BREAK (1e-6)
        # weight on ‖u‖², and lower levels may use QP_RELAXATION (1e-7) on carried rows.
        assert res.levels[1].residual <= 10 * TIE_BREAK


def test_unsatisfiable_inequality_level_keeps_higher_levels_and_reports_slack(rng):
    """An inequality level that conflicts with level 1 takes a slack; level 1 is untouched."""
    for _ in range(20):
        n = 8
        top = random_levels(rng, n=n, dims=(3,), conflict=False)
        lower, upper = tight_bounds(rng, n)
        alone = hqp.solve_levels(top, scheme="hqp", lower=lower, upper=upper).dq
        row = top[0].J[:1]
        value = float((row @ alone)[0])
        # Ask row·δq ≥ value + 1: impossible without changing level 1.
        ineq = hqp.LevelProblem(row, np.array([value + 1.0]), lower=np.zeros(1),
                                upper=np.full(1, np.inf))
        res = hqp.solve_levels([*top, ineq], scheme="hqp", lower=lower, upper=upper)
        np.testing.assert_allclose(top[0].J @ res.dq, top[0].J @ alone, atol=1e-7)
        assert res.levels[1].residual == pytest.approx(1.0, abs=1e-6)  # the slack


# ---------------------------------------------------------------------- bad input
def test_inconsistent_bounds_raise_bounds_error(rng):
    """Step bounds with lower > upper raise BoundsError naming the joints."""
    levels = random_levels(rng, dims=(3,))
    lower, upper = -np.ones(10), np.ones(10)
    lower[4] = 2.0
    with pytest.raises(hqp.errors.BoundsError, match="4"):
        hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper)


@pytest.mark.parametrize("where", ["J", "dx"])
def test_nan_in_a_level_raises_non_finite_error(rng, where):
    """NaN in J or δX raises NonFiniteError before any solve."""
    J, dx = rng.normal(size=(3, 10)), rng.normal(size=3)
    if where == "J":
        J[1, 2] = np.nan
    else:
        dx[1] = np.nan
    with pytest.raises(hqp.errors.NonFiniteError):
        hqp.solve_levels([hqp.LevelProblem(J, dx)], scheme="hqp")


def test_mismatched_shapes_raise_shape_error(rng):
    """J/δX of different lengths, levels of different nv or bounds of the wrong size."""
    with pytest.raises(hqp.errors.ShapeError):
        hqp.LevelProblem(rng.normal(size=(3, 10)), rng.normal(size=4))
    levels = [hqp.LevelProblem(rng.normal(size=(3, 10)), rng.normal(size=3)),
              hqp.LevelProblem(rng.normal(size=(3, 9)), rng.normal(size=3))]
    with pytest.raises(hqp.errors.ShapeError):
        hqp.solve_levels(levels, scheme="hqp")
    with pytest.raises(hqp.errors.ShapeError):
        hqp.solve_levels(levels[:1], scheme="hqp", lower=-np.ones(9), upper=np.ones(9))


def test_unknown_backend_lists_installed_ones_and_how_to_install(rng):
    """An unknown back-end name raises BackendNotFound listing the installed ones."""
    with pytest.raises(hqp.errors.BackendNotFound) as info:
        hqp.solve_levels(random_levels(rng, dims=(3,)), scheme="hqp", backend="gurobix")
    msg = str(info.value)
    assert "proxsuite" in msg and "pip install" in msg
    assert set(info.value.available) == set(available("backend"))


@pytest.mark.parametrize("scheme", ["stack", "global"])
def test_analytic_schemes_reject_inequality_levels(rng, scheme):
    """stack and global raise UnsupportedTaskError for an inequality level."""
    ineq = hqp.LevelProblem(rng.normal(size=(1, 10)), np.zeros(1), lower=np.zeros(1),
                            upper=np.full(1, np.inf))
    with pytest.raises(hqp.errors.UnsupportedTaskError):
        hqp.solve_levels([ineq], scheme=scheme)


# --------------------------------------------------------------------------- reports
def test_reports_name_active_bounds_and_qp_statistics(manikin):
    """Each level reports active joints by name, QP status, iterations, time, qp_skipped."""
    q, stack = far_reach(manikin)
    res = hqp.make_scheme("hqp", manikin, stack, backend="proxsuite", active_set=False).step(q)
    first = res.levels[0]
    assert not first.qp_skipped and first.status.startswith("PROXQP_SOLVED")
    assert first.iterations > 0 and first.solve_time > 0.0
    assert first.active_bounds and set(first.active_bounds) <= set(manikin.joint_names)
    # Lower levels may move a joint off a bound level 1 hit; the last report
    # (regularization) names the bounds active in the final step.
    lower, upper = res.extras["lower"], res.extras["upper"]
    final = res.extras["regularization"].active_bounds
    assert final
    for name in final:
        j = manikin.joint_names.index(name)
        assert min(abs(res.dq[j] - lower[j]), abs(res.dq[j] - upper[j])) <= 1e-9
    # A step with nothing to do skips every QP and says so.
    calm = solve_hqp([hqp.LevelProblem(np.eye(3), np.zeros(3))], lower=-np.ones(3),
                     upper=np.ones(3))
    rep = calm.levels[0]
    assert rep.qp_skipped and rep.status == "unconstrained" and rep.iterations == 0
    assert rep.solve_time == 0.0 and rep.active_bounds == ()
    assert "active bounds" in res.summary()


def test_null_damping_keeps_steps_small_toward_a_far_target(manikin):
    """Toward an unreachable target with bounds active, the default free-motion damping keeps
    every step below 0.5 rad and the hand error from jumping; with null_damping=0 the exact
    lexicographic optimum without the trust region takes steps above 1 rad (the behaviour the
    damping exists to fix)."""
    q0 = hqp.human.rest_configuration(manikin)
    target = manikin.frame_pose(q0, "right_palm").translation + [2.0, -0.5, 0.3]

    def run(**kw):
        T = hqp.make_task("translation", "right_palm", target=target, gain=0.3, max_step=0.03)
        G = hqp.make_task("gaze", "head", target=target, gain=0.3)
        scheme = hqp.make_scheme("hqp", manikin, [[T], [G]], filter=hqp.Filter(0.05, 0.05),
                                 **kw)
        q, largest, errors = q0.copy(), 0.0, []
        for _ in range(150):
            dq = scheme.step(q).dq
            largest = max(largest, float(np.abs(dq).max()))
            q = manikin.integrate(q, dq)
            errors.append(np.linalg.norm(manikin.frame_pose(q, "right_palm").translation - target))
        return largest, float(np.max(np.diff(errors)))

    damped_step, damped_jump = run()
    exact_step, _ = run(null_damping=0.0, max_joint_step=None)  # no trust region
    assert damped_step < 0.5 and damped_jump < 0.01
    assert exact_step > 1.0
