"""A hierarchical-QP step a controller can trust: fallback chain, degraded steps, bounded
time and bit-for-bit determinism (native executor, QP back-end path)."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest
from conftest import FlakyBackend, far_reach

import hqp
import hqp.human


def in_bounds(result):
    lo, hi = result.extras["lower"], result.extras["upper"]
    return bool(np.all(result.dq >= lo - 1e-9) and np.all(result.dq <= hi + 1e-9))


def test_a_failing_backend_falls_back_and_the_report_names_both_attempts(manikin):
    q, stack = far_reach(manikin)
    flaky = FlakyBackend("flaky", fail_from=1)
    scheme = hqp.make_scheme("hqp", manikin, stack, backend=flaky, active_set=False,
                             fallback=("daqp",))
    result = scheme.step(q)
    assert result.status == "ok" and in_bounds(result)
    status = result.levels[0].status
    assert status.startswith("flaky: injected failure → daqp: "), status
    assert not result.levels[0].qp_skipped
    # The same step as daqp alone (the fallback's answer is taken as is).
    alone = hqp.make_scheme("hqp", manikin, stack, backend="daqp", active_set=False,
                            fallback=()).step(q)
    np.testing.assert_allclose(result.dq, alone.dq, atol=1e-12)


def test_default_chain_is_daqp_then_proxsuite():
    chain = hqp.make_scheme("hqp", None, [], backend=FlakyBackend("x", fail_from=1)).backends
    assert [b.name for b in chain] == ["x", "daqp", "proxsuite"]
    assert [b.name for b in hqp.make_scheme("hqp", None, [], backend="daqp").backends] == [
        "daqp", "proxsuite"]
    assert [b.name for b in hqp.make_scheme("hqp", None, []).backends] == ["daqp", "proxsuite"]
    assert [b.name for b in hqp.make_scheme("hqp", None, [], fallback=()).backends] == ["daqp"]
    assert [b.name for b in hqp.make_scheme("hqp", None, [], backend="proxsuite").backends] == [
        "proxsuite", "daqp"]


def test_every_backend_failing_degrades_keeping_the_levels_above_and_the_bounds(manikin):
    q, stack = far_reach(manikin)
    plain = hqp.make_scheme("hqp", manikin, stack, backend="proxsuite",
                            active_set=False).step(q)
    # Level 1's QP is the first call; every later one fails (level 2, then the
    # regularisation) on both back-ends of the chain.
    first, second = FlakyBackend("first", fail_from=2), FlakyBackend("second", fail_from=1)
    scheme = hqp.make_scheme("hqp", manikin, stack, backend=first, fallback=(second,),
                             active_set=False)
    result = scheme.step(q)
    assert result.status == "degraded" and in_bounds(result)
    assert np.all(np.isfinite(result.dq))
    assert result.levels[0].status == plain.levels[0].status
    report = result.levels[1].status
    assert report.startswith("degraded") and "first: injected failure" in report \
        and "second: injected failure" in report, report
    # What level 1 achieved is unchanged (its J δq), though level 2 was not solved.
    J1 = result.problem.levels[0].J
    np.testing.assert_allclose(J1 @ result.dq, J1 @ plain.dq, atol=1e-6)  # CLIP_TOLERANCE
    assert abs(result.levels[0].residual - plain.levels[0].residual) <= 1e-6
    # The next step starts from the degraded step's warm start without trouble.
    first.fail_from = second.fail_from = 10**9
    nxt = scheme.step(manikin.integrate(q, result.dq))
    assert nxt.status == "ok" and in_bounds(nxt)


def test_degraded_at_the_first_level_keeps_the_bounds(rng):
    n = 6
    J = rng.normal(size=(3, n))
    lower, upper = np.full(n, 0.01), np.full(n, 0.05)  # δq = 0 is outside: a pull-back
    result = hqp.solve_levels([hqp.LevelProblem(J, 10 * rng.normal(size=3))], "hqp",
                              lower=lower, upper=upper, active_set=False,
                              backend=FlakyBackend("a", fail_from=1),
                              fallback=(FlakyBackend("b", fail_from=1),))
    assert result.status == "degraded"
    assert np.all(result.dq >= lower - 1e-9) and np.all(result.dq <= upper + 1e-9)
    assert "a: injected failure → b: injected failure" in result.levels[0].status


def test_on_failure_raise_gives_no_solution_found_with_every_attempt(manikin):
    q, stack = far_reach(manikin)
    scheme = hqp.make_scheme("hqp", manikin, stack, backend=FlakyBackend("first", fail_from=1),
                             fallback=(FlakyBackend("second", fail_from=1),), active_set=False,
                             on_failure="raise")
    with pytest.raises(hqp.errors.NoSolutionFound) as info:
        scheme.step(q)
    err = info.value
    assert err.level == 1 and err.backend == "second" and err.status == "injected failure"
    assert err.attempts == (("first", "injected failure"), ("second", "injected failure"))
    assert {"H", "g", "C", "l", "u"} <= set(err.problem)
    assert "level 1" in str(err) and "first: injected failure" in str(err)


def test_bad_failure_options_raise(rng):
    with pytest.raises(hqp.errors.InvalidInputError, match="on_failure"):
        hqp.make_scheme("hqp", None, [], on_failure="ignore")
    with pytest.raises(hqp.errors.InvalidInputError, match="fallback"):
        hqp.make_scheme("hqp", None, [], fallback="daqp")


@pytest.mark.parametrize("backend", ["proxsuite", "daqp"])
@pytest.mark.parametrize("inequality", [False, True])
def test_huge_entries_return_a_bounded_step_or_a_typed_error(rng, backend, inequality):
    """J entries of 1e150 and bounds of 1e-3: every back-end call has an iteration budget,
    so the step returns (a finite step inside the bounds) or raises an HqpError — it cannot
    hang. No timing threshold: only that it returns."""
    n = 8
    levels = []
    for m in (3, 2):
        J = rng.normal(size=(m, n)) * 1e150
        levels.append(hqp.LevelProblem(J, rng.normal(size=m)))
    if inequality:
        J = rng.normal(size=(2, n)) * 1e150
        levels.insert(1, hqp.LevelProblem(J, rng.normal(size=2), lower=np.array([-1.0, -1.0]),
                                          upper=np.array([np.inf, 1.0])))
    lower, upper = np.full(n, -1e-3), np.full(n, 1e-3)
    try:
        result = hqp.solve_levels(levels, "hqp", lower=lower, upper=upper, active_set=False,
                                  backend=backend)
    except hqp.errors.HqpError:
        return
    assert np.all(np.isfinite(result.dq))
    assert np.all(result.dq >= lower - 1e-9) and np.all(result.dq <= upper + 1e-9)


_LOOP = '''
import hashlib
import numpy as np
import hqp
import hqp.human


def closed_loop_hash(seed=7, steps=300):
    """A seeded closed-loop run on the manikin: 3 levels toward far targets (joints reach
    their limits); the sha256 of the dq sequence."""
    robot = hqp.human.manikin()
    rng = np.random.default_rng(seed)
    q = hqp.human.rest_configuration(robot)
    right = robot.frame_pose(q, "right_palm").translation
    left = robot.frame_pose(q, "left_palm").translation
    T = hqp.make_task("translation", "right_palm", target=right + [0.9, -0.4, 0.5]
                      + rng.uniform(-0.3, 0.3, 3))
    L = hqp.make_task("translation", "left_palm", target=left + [0.6, 0.8, -0.4]
                      + rng.uniform(-0.3, 0.3, 3))
    G = hqp.make_task("gaze", "head", target=right + rng.uniform(-2.0, 2.0, 3))
    scheme = hqp.make_scheme("hqp", robot, [[T], [L], [G]])
    digest = hashlib.sha256()
    active = 0
    for _ in range(steps):
        result = scheme.step(q)
        digest.update(result.dq.tobytes())
        active += bool(result.levels[0].active_bounds)
        q = robot.integrate(q, result.dq)
    return digest.hexdigest(), active
'''


def test_closed_loop_is_deterministic_in_and_across_processes():
    space: dict = {}
    exec(compile(_LOOP, "closed_loop", "exec"), space)
    first, active = space["closed_loop_hash"]()
    second, _ = space["closed_loop_hash"]()
    assert active > 50  # joints at their limits for much of the run
    assert first == second
    code = _LOOP + "\nprint(closed_loop_hash()[0])\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=600)
    assert out.stdout.strip().splitlines()[-1] == first


def test_same_problem_and_warm_start_give_the_same_step_bit_for_bit(rng):
    """The back-end path (inequality rows) after unrelated solves in between."""
    n = 7
    levels = [hqp.LevelProblem(rng.normal(size=(2, n)), rng.normal(size=2),
                               lower=np.array([-0.1, -np.inf]), upper=np.array([np.inf, 0.1])),
              hqp.LevelProblem(rng.normal(size=(3, n)), rng.normal(size=3))]
    span = np.full(n, 0.05)
    a = hqp.solve_levels(levels, "hqp", lower=-span, upper=span, active_set=False)
    for _ in range(5):  # other problems of the same sizes through the same back-ends
        other = [hqp.LevelProblem(rng.normal(size=lv.J.shape), rng.normal(size=lv.dim),
                                  lower=lv.lower, upper=lv.upper) for lv in levels]
        hqp.solve_levels(other, "hqp", lower=-span, upper=span, active_set=False)
    b = hqp.solve_levels(levels, "hqp", lower=-span, upper=span, active_set=False)
    assert hashlib.sha256(a.dq.tobytes()).digest() == hashlib.sha256(b.dq.tobytes()).digest()


def _locked_by_lp(A):
    """Independent reference: row i is locked iff max −a_i u over {A u ≤ 0, |u| ≤ 1} is 0."""
    from scipy.optimize import linprog

    k, r = A.shape
    out = np.zeros(k, dtype=bool)
    for i in range(k):
        lp = linprog(A[i], A_ub=A, b_ub=np.zeros(k), bounds=[(-1.0, 1.0)] * r, method="highs")
        out[i] = -lp.fun < 1e-9
    return out


def test_locked_rows_of_a_cone_match_a_per_row_lp():
    """The implicit equalities of {A u ≤ 0} (no LP in the hot path) against one LP per row,
    on cones built with a known number of locked rows (0 to 4 dependent rows), including
    dependent rows that are *not* locked (e1, e2, −e1 − e2 is locked; e1, e2, e1 + e2 is not)."""
    from hqp.executors.backend_path import _free_basis, _locked_rows

    e = np.eye(3)
    assert not _locked_rows(np.array([e[0], e[1], (e[0] + e[1]) / np.sqrt(2)])).any()
    assert _locked_rows(np.array([e[0], e[1], -(e[0] + e[1]) / np.sqrt(2)])).all()
    assert list(_locked_rows(np.array([e[0], -e[0], e[1]]))) == [True, True, False]
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(200):
        r = int(rng.integers(3, 9))
        rows = []
        n_locked_groups = int(rng.integers(0, 3))
        for _ in range(n_locked_groups):  # a positive combination summing to 0: all locked
            g = rng.normal(size=(int(rng.integers(1, 3)), r))
            rows += list(g) + [-(rng.uniform(0.5, 2.0, len(g)) @ g)]
        rows += list(rng.normal(size=(int(rng.integers(0, 4)), r)))  # free rows
        if rng.random() < 0.5 and len(rows) >= 2:  # a dependent but free row
            rows.append(rows[-1] + rows[-2] if len(rows) > 2 else 2 * rows[-1])
        if len(rows) < 2:
            continue
        A = np.array(rows)
        A /= np.linalg.norm(A, axis=1)[:, None]
        A = A[rng.permutation(len(A))]
        got, ref = _locked_rows(A), _locked_by_lp(A)
        np.testing.assert_array_equal(got, ref)
        seen.add(int(got.sum()))
        # The basis spans exactly the kernel of the locked rows (every direction of the cone).
        B = _free_basis(A, np.full(len(A), -np.inf), np.zeros(len(A)))
        if got.any():
            assert np.abs(A[got] @ B).max(initial=0.0) < 1e-9
            assert B.shape[1] == r - np.linalg.matrix_rank(A[got], tol=1e-9)
        else:
            assert B is None
    assert len(seen) >= 3  # cones with 0, some and more locked rows were tried
