"""hqp.diagnose: per-task residuals, active bounds, and the blockers of unmet levels."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.human
from hqp.diagnostics import LostRank
from hqp.problem import StepProblem, StepResult

ELBOW = "right_elbow_flexion"


def _conflict_levels(rng: np.random.Generator) -> list[hqp.LevelProblem]:
    """Level b's row is in level a's row space and asks for something else."""
    J1 = rng.standard_normal((3, 6))
    dx1 = rng.standard_normal(3)
    J2 = np.array([[1.0, 0.5, 0.0]]) @ J1
    dx2 = np.array([float(np.array([1.0, 0.5, 0.0]) @ dx1) + 2.0])   # disagrees by 2
    return [hqp.LevelProblem(J1, dx1, name="a"), hqp.LevelProblem(J2, dx2, name="b")]


def _reach(manikin: hqp.Robot, executor: str, null_damping: float = 1e-3, steps: int = 100,
           filter: hqp.Filter | None = None):
    """Step toward a hand target 1.2 m in front of the shoulder (out of reach)."""
    q = hqp.human.rest_configuration(manikin)
    manikin.update(q)
    shoulder = np.array(manikin.frame_placement(manikin.frame_id("right_shoulder")).translation)
    target = shoulder + np.array([1.2, 0.0, 0.0])
    hand = hqp.make_task("translation", "right_palm", target=target, gain=0.5,
                         label="right_palm translation")
    gaze = hqp.make_task("gaze", "head", target=target, label="head gaze")
    posture = hqp.make_task("posture", target=q.copy(), gain=0.1)
    scheme = hqp.make_scheme("hqp", manikin, hqp.Stack([[gaze], [hand], [posture]]),
                             executor=executor, null_damping=null_damping, filter=filter)
    for _ in range(steps):
        result = scheme.step(q)
        q = manikin.integrate(q, result.dq)
        yield result


def _elbow_on_bound(result: StepResult) -> bool:
    """Independent of hqp.diagnostics: the elbow's step equals one of its bounds."""
    p = result.problem
    j = p.joint_names.index(ELBOW)
    return bool(min(abs(result.dq[j] - p.lower[j]), abs(result.dq[j] - p.upper[j])) < 1e-8)


@pytest.mark.parametrize("executor", ["native", "reference"])
def test_the_elbow_limit_blocks_an_out_of_reach_hand(manikin, executor):
    assert ELBOW in manikin.joint_names
    checked = 0
    for result in _reach(manikin, executor):
        if not _elbow_on_bound(result):
            continue
        diag = hqp.diagnose(result)
        hand = diag.levels[1]
        assert hand.name == "right_palm translation"
        assert not hand.met
        if not hand.blocked_by(ELBOW):
            # on its bound with a zero multiplier: the hand's residual does not push it
            # further there (lumbar flexion and the gaze hold it back instead)
            continue
        (elbow,) = [b for b in hand.blockers if b.name == ELBOW]
        assert elbow.kind == "bound" and elbow.bound.side in ("lower", "upper")
        assert 0.0 < elbow.share <= 1.0
        assert f"{ELBOW} at its {elbow.bound.side} bound" in str(result)
        assert f"{ELBOW} at its {elbow.bound.side} bound" in hand.message
        checked += 1
    assert checked >= 10   # the elbow does saturate, and block, on this reach


def test_without_free_motion_damping_the_blockers_balance_the_gradient_exactly(manikin):
    unmet = 0
    for result in _reach(manikin, "reference", null_damping=0.0, steps=60, filter=hqp.Filter()):
        for lv in hqp.diagnose(result).levels[:2]:
            if not lv.met:
                unmet += 1
                assert lv.unexplained < 1e-8, lv.message
                assert lv.blockers
                assert sum(b.share for b in lv.blockers) <= 1.0 + 1e-12
    assert unmet > 0


@pytest.mark.parametrize("scheme", ["stack", "hqp"])
def test_a_conflicting_lower_level_is_blocked_by_the_higher_one(rng, scheme):
    result = hqp.solve_levels(_conflict_levels(rng), scheme)
    diag = hqp.diagnose(result)
    a, b = diag.levels
    assert a.met and a.blockers == () and a.message == ""
    assert not b.met
    assert b.residual == pytest.approx(2.0, rel=1e-9)
    assert [bl.name for bl in b.blockers] == ["a"]
    assert b.blockers[0].kind == "level" and b.blockers[0].share == pytest.approx(1.0)
    assert b.rank == 0 and b.lost == (LostRank(1, 0, "a"),)
    assert "blocked by level 1 (a)" in b.message
    assert "loses 1 of 1 directions in the null space of level 1 (a)" in b.message
    text = str(result)
    assert "not met" in text and "blocked by level 1 (a)" in text


def test_the_metric_does_not_change_who_blocks(rng):
    levels = _conflict_levels(rng)
    W = np.diag(rng.uniform(0.5, 3.0, 6))
    diag = hqp.diagnose(hqp.solve_levels(levels, "hqp", W=W))
    assert [bl.name for bl in diag.levels[1].blockers] == ["a"]
    assert diag.levels[1].unexplained < 1e-9


def test_a_bound_blocks_a_single_level():
    level = hqp.LevelProblem(np.array([[1.0, 0.0]]), np.array([1.0]), name="x")
    result = hqp.solve_levels([level], "hqp", lower=np.array([-1.0, -1.0]),
                              upper=np.array([0.3, 1.0]), joint_names=["j0", "j1"])
    diag = hqp.diagnose(result)
    assert [(b.joint, b.side) for b in diag.active_bounds] == [("j0", "upper")]
    (lv,) = diag.levels
    assert lv.residual == pytest.approx(0.7)
    assert [b.name for b in lv.blockers] == ["j0"] and lv.blockers[0].share == pytest.approx(1.0)
    assert lv.message.startswith("x: 0.7 left of 1 asked; blocked by j0 at its upper bound")


def test_the_bound_kind_from_extras_is_reported():
    level = hqp.LevelProblem(np.array([[1.0, 0.0]]), np.array([-1.0]), name="x")
    result = hqp.solve_levels([level], "hqp", lower=np.array([-0.2, -1.0]),
                              upper=np.array([0.3, 1.0]), joint_names=["j0", "j1"])
    result.extras["bound_kind"] = (["velocity", "position"], ["position", "position"])
    diag = hqp.diagnose(result)
    assert diag.active_bounds[0].kind == "velocity"
    assert "j0 at its lower bound (velocity)" in diag.levels[0].message
    result.extras["bound_kind"] = ["acceleration", "position"]
    assert hqp.diagnose(result).active_bounds[0].kind == "acceleration"
    result.extras["bound_kind"] = ["position"]
    with pytest.raises(hqp.errors.HqpError, match="bound_kind"):
        hqp.diagnose(result)


def test_an_inequality_level_reports_its_excess_over_the_band():
    eq = hqp.LevelProblem(np.array([[1.0, 1.0]]), np.array([1.0]), name="sum")
    # asks δq0 − δq1 ≤ −3 on a sum fixed at 1 with |δq| ≤ 1: δq0 − δq1 ≥ −1, excess 2
    ineq = hqp.LevelProblem(np.array([[1.0, -1.0]]), np.array([0.0]), name="band",
                            lower=np.array([-np.inf]), upper=np.array([-3.0]))
    result = hqp.solve_levels([eq, ineq], "hqp", lower=-np.ones(2), upper=np.ones(2),
                              executor="reference", null_damping=0.0)
    diag = hqp.diagnose(result)
    band = diag.levels[1]
    assert band.residual == pytest.approx(2.0, abs=1e-7)
    assert band.residual == pytest.approx(result.levels[1].residual, abs=1e-7)
    names = {b.name for b in band.blockers}
    assert names <= {"sum", "0", "1"} and names & {"0", "1"}
    assert band.unexplained < 1e-8


def _two_task_stack(manikin: hqp.Robot):
    q = hqp.human.rest_configuration(manikin)
    hand = hqp.make_task("translation", "right_palm", target=[0.45, -0.15, 0.2], gain=0.5,
                         label="hand")
    left = hqp.make_task("translation", "left_palm", target=[0.5, 0.3, 0.6], gain=0.5,
                         weight=2.0, label="left")
    gaze = hqp.make_task("gaze", "head", target=[0.45, 0.6, 0.2], label="gaze")
    posture = hqp.make_task("posture", target=q, gain=0.1)
    return q, hqp.Stack([[hand, left], [gaze, posture]])


def _outside(problem: StepProblem) -> StepResult:
    dq = np.linalg.lstsq(problem.J, problem.dx, rcond=None)[0]
    return StepResult.from_dq(problem, dq, scheme="outside")


@pytest.mark.parametrize("scheme", ["global", "stack", "hqp", "outside"])
def test_task_residuals_sum_to_the_level_residual(manikin, scheme):
    q, stack = _two_task_stack(manikin)
    inner = hqp.make_scheme("stack" if scheme == "outside" else scheme, manikin, stack)
    result = inner.step(q)
    if scheme == "outside":
        result = _outside(result.problem)
    diag = hqp.diagnose(result)
    assert len(diag.levels) == result.problem.k == len(result.levels)
    for lv, report in zip(diag.levels, result.levels, strict=True):
        assert sum(t.residual ** 2 for t in lv.tasks) == pytest.approx(lv.residual ** 2,
                                                                       rel=1e-12, abs=1e-24)
        assert lv.residual == pytest.approx(report.residual, rel=1e-9, abs=1e-12)
        assert len(lv.tasks) == (4 if scheme == "global" else 2)
        assert np.isfinite([lv.residual, lv.scale, lv.unexplained]).all()
        assert all(np.isfinite(b.share) and 0.0 <= b.share <= 1.0 for b in lv.blockers)
        if lv.met:
            assert lv.blockers == () and lv.message == ""
        else:
            assert lv.message and lv.message in str(result)


def test_outside_scheme_conflict_is_diagnosed(rng):
    problem = StepProblem.from_levels(_conflict_levels(rng))
    # an outside scheme that meets level a exactly (its minimum-norm solution)
    dq = np.linalg.pinv(problem.J[:3]) @ problem.dx[:3]
    diag = hqp.diagnose(StepResult.from_dq(problem, dq, scheme="mine"))
    assert diag.scheme == "mine" and diag.levels[0].met
    assert [b.name for b in diag.levels[1].blockers] == ["a"]


def test_a_met_step_prints_no_diagnosis(rng):
    J = rng.standard_normal((2, 5))
    result = hqp.solve_levels([hqp.LevelProblem(J, rng.standard_normal(2), name="a")], "hqp")
    diag = hqp.diagnose(result)
    assert diag.unmet == () and diag.messages == () and diag.levels[0].blockers == ()
    assert "not met" not in str(result)
    assert "not met" not in result.summary(diagnosis=False)


def test_a_result_without_problem_is_refused():
    result = StepResult(dq=np.zeros(2), levels=[])
    with pytest.raises(hqp.errors.InvalidInputError, match="from_dq"):
        hqp.diagnose(result)
    assert "not met" not in str(result)


def test_hqp_reports_which_rule_sets_each_active_bound(manikin):
    """With a tiny dt the speed limits bind, and the diagnosis says so; StepBounds.kinds agrees
    with the bounds it returns."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    hand = hqp.make_task("translation", "right_palm", target=palm + [0.3, -0.2, 0.1])
    result = hqp.make_scheme("hqp", manikin, [[hand]], dt=0.001).step(q)
    bounds = hqp.diagnose(result).active_bounds
    assert bounds and all(b.kind == "velocity" for b in bounds)
    assert "(velocity)" in str(result)
    b = hqp.StepBounds(manikin, dt=0.001)
    lower_kind, upper_kind = b.kinds(q)
    lo, hi = b(q)
    for j in range(manikin.nv):
        speed = manikin.velocity_limit[j] * 0.001
        assert (upper_kind[j] == "velocity") == (hi[j] == speed)
        assert (lower_kind[j] == "velocity") == (lo[j] == -speed)
