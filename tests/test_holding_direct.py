"""The holding's direct projection solve against the numpy reference executor.

:func:`hqp.holding._least_norm` is ``min ½‖c‖²`` under equality rows and
joint bounds (a joint-bound active set on a QR factorisation);
:func:`hqp.holding._direct` is a holding projection solved with it, rows a
correction takes out of their bounds pinned there. Both are checked on
random problems against the reference executor's hierarchical QP of the same
rows, undamped (its regularisation is the least-norm step), and a problem the direct
solve cannot settle (dependent rows, a conflict with the bounds) is left to
the cascade (None), never answered wrongly.
"""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.holding
import hqp.schemes.hqp
from hqp.executors.constants import HOLD_ROW_TOLERANCE
from hqp.filtering import NO_FILTER
from hqp.holding import _direct, _least_norm
from hqp.problem import StepProblem

TOL = 1e-9
"""The direct solve against the reference executor (both exact)."""


def _feasible(rng, m: int, n: int):
    """Rows A (m, n), bounds around 0, and targets b = A c0 of a c0 inside the bounds."""
    A = rng.normal(size=(m, n))
    lower, upper = -rng.uniform(0.01, 0.3, n), rng.uniform(0.01, 0.3, n)
    c0 = rng.uniform(lower, upper)
    return A, A @ c0, lower, upper


def _reference(levels, lower, upper) -> np.ndarray:
    # undamped: the free-motion damping trades a level's residual for the step's size
    result = hqp.solve_levels(levels, scheme="hqp", lower=lower, upper=upper,
                              executor="reference", null_damping=0.0)
    assert result.status == "ok", result.status
    return result.dq


def test_least_norm_is_the_reference_least_norm_step():
    """300 feasible problems (1–6 rows, 6–14 joints, bounds that bind on most): where
    _least_norm answers, it is the reference's step to 1e-9, inside the bounds, rows met;
    it answers on most of them."""
    rng = np.random.default_rng(17)
    answered = bound = 0
    for _ in range(300):
        m, n = int(rng.integers(1, 7)), int(rng.integers(6, 15))
        A, b, lower, upper = _feasible(rng, m, n)
        found = _least_norm(A, b, lower, upper)
        if found is None:
            continue
        c, lam, fixed = found
        answered += 1
        bound += bool(fixed.any())
        ref = _reference([hqp.LevelProblem(A, b)], lower, upper)
        np.testing.assert_allclose(c, ref, rtol=0, atol=TOL)
        assert np.all(c >= lower) and np.all(c <= upper)
        assert float(np.abs(A @ c - b).max()) <= HOLD_ROW_TOLERANCE
        np.testing.assert_allclose(c[~fixed], (A.T @ lam)[~fixed], rtol=0, atol=1e-12)
    assert answered >= 290, answered  # measured 299
    assert bound >= 140, bound  # the bounds' active set is exercised (measured 153)


def test_least_norm_leaves_dependent_and_infeasible_rows_to_the_cascade():
    """Two equal rows with different targets, and rows the bounds cannot meet: None."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(2, 6))
    A[1] = A[0]
    assert _least_norm(A, np.array([1.0, 2.0]), np.full(6, -1.0), np.full(6, 1.0)) is None
    A = rng.normal(size=(3, 6))
    far = A @ np.full(6, 10.0)  # needs |c| ~ 10 against bounds of 0.1
    assert _least_norm(A, far, np.full(6, -0.1), np.full(6, 0.1)) is None


def _projection(J_eq, dx_eq, J_in, dx_in, lower, upper) -> StepProblem:
    """A holding projection: an equality level, then an inequality level e + J c ≥ 0."""
    J = np.vstack([J_eq, J_in])
    dx = np.concatenate([dx_eq, dx_in])
    m_eq, m = J_eq.shape[0], J.shape[0]
    row_lower = np.concatenate([np.zeros(m_eq), np.zeros(m - m_eq)])
    row_upper = np.concatenate([np.zeros(m_eq), np.full(m - m_eq, np.inf)])
    return StepProblem(J, dx, -dx, (0, m_eq, m), ("held", "rows"), (NO_FILTER, NO_FILTER), (),
                       row_lower, row_upper, lower, upper, None, None, None, None, None)


def test_direct_projection_is_the_reference_projection():
    """200 random projections (held rows, inequality rows e + J c ≥ 0 of which the
    correction takes some out, joint bounds): where _direct answers, its correction is the
    reference executor's lexicographic one to 1e-9 and inside every row; rows are pinned on
    many of them (the pinned path runs)."""
    rng = np.random.default_rng(23)
    answered = pinned = 0
    for _ in range(200):
        n = int(rng.integers(8, 16))
        m_eq, m_in = int(rng.integers(1, 5)), int(rng.integers(1, 4))
        J_eq, dx_eq, lower, upper = _feasible(rng, m_eq, n)
        J_in = rng.normal(size=(m_in, n))
        c_eq = _least_norm(J_eq, dx_eq, lower, upper)
        if c_eq is None:
            continue
        # rows near their bound: e ≥ 0 small, so that the equality correction crosses some
        e_in = np.abs(rng.normal(scale=0.05, size=m_in))
        proj = _projection(J_eq, dx_eq, J_in, -e_in, lower, upper)
        c = _direct(proj)
        if c is None:
            continue
        answered += 1
        crossed = (J_in @ c_eq[0] + e_in < -1e-10).any()
        pinned += bool(crossed)
        levels = [hqp.LevelProblem(J_eq, dx_eq),
                  hqp.LevelProblem(J_in, -e_in, lower=np.zeros(m_in), upper=np.full(m_in, np.inf))]
        ref = _reference(levels, lower, upper)
        np.testing.assert_allclose(c, ref, rtol=0, atol=TOL)
        assert np.all(J_in @ c + e_in >= -1e-10)
        assert float(np.abs(J_eq @ c - dx_eq).max()) <= HOLD_ROW_TOLERANCE
    assert answered >= 185, answered  # measured 196
    assert pinned >= 95, pinned  # measured 105


@pytest.mark.parametrize("metric", [np.diag(np.linspace(1.0, 2.0, 8))])
def test_direct_projection_leaves_a_metric_to_the_cascade(metric):
    """With a metric W the least-norm problem is another one: the cascade solves it."""
    rng = np.random.default_rng(5)
    J_eq, dx_eq, lower, upper = _feasible(rng, 2, 8)
    proj = _projection(J_eq, dx_eq, rng.normal(size=(1, 8)), np.zeros(1), lower, upper)
    assert _direct(proj._replace(metric=metric)) is None


@pytest.mark.parametrize("name", ["talos", "romeo"])
def test_direct_and_cascade_projections_hold_the_same_steps(name, monkeypatch):
    """The README's whole-body stack (no self_collision) toward a far hand target at the
    defaults, 30 steps on the pipeline: at every q, the step held with the direct solve and
    the one held with the cascade's projections only (``_direct`` off, undamped like the
    direct solve: its default free-motion damping ``TIE_BREAK`` leaves ~1e-8 of a
    bound-active projection's rows) are the same to 1e-9 with the same status and
    projections; the direct solve settled most projections."""
    from test_fused_holding import TARGETS, _aim, _scheme, _standing

    robot, q0 = _standing(name)
    twin = robot.copy()
    a, reach_a, gaze_a, start = _scheme(name, robot, q0)
    b, reach_b, gaze_b, _ = _scheme(name, twin, q0)
    a.timer, b.timer = hqp.StepTimer(), hqp.StepTimer()  # the pipeline: hqp.holding
    direct, used = hqp.holding._direct, []

    def counted(proj):
        c = direct(proj)
        used.append(c is not None)
        return c

    q = q0.copy()
    held = 0
    for k in range(30):
        _aim(reach_a, gaze_a, start, TARGETS["far"], k)
        _aim(reach_b, gaze_b, start, TARGETS["far"], k)
        monkeypatch.setattr(hqp.holding, "_direct", counted)
        ra = a.step(q)
        monkeypatch.setattr(hqp.holding, "_direct", lambda proj: None)
        monkeypatch.setattr(hqp.schemes.hqp, "TIE_BREAK", 0.0)  # undamped projections
        rb = b.step(q)
        monkeypatch.undo()
        np.testing.assert_allclose(ra.dq, rb.dq, rtol=0, atol=1e-9, err_msg=f"step {k}")
        assert ra.status == rb.status, (k, ra.status, rb.status)
        ha, hb = ra.extras.get("hold"), rb.extras.get("hold")
        assert (ha is None) == (hb is None)
        if ha is not None:
            held += 1
            assert ha.iterations == hb.iterations and ha.not_held == hb.not_held == ()
        q = robot.integrate(q, ra.dq)
    assert held >= 25, held
    assert sum(used) >= 0.9 * len(used) > 0, (sum(used), len(used))
