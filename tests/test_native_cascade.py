"""The native cascade's step and reports: warm or cold, against the numpy reference.

Filter × bounds × metric × inequality rows × warm/cold: a closed sequence of
steps whose targets drift, each step solved cold, warm-started from the
previous warm step, and by the reference executor (which shares no code with
the core). Without damping (μ = 0 and no singular value filtered) the
lexicographic optimum is unique and all three must agree to 1e-9. With
damping a damped level acts from the point the levels above stopped at, which
is not unique where their optimum is not (see ``tests/test_native_executor.py``;
measured here: μ = 0.1 under a level with residual 0, 1.8e-4 rad apart);
there warm and cold must still agree.
The level reports are built from the core's arrays at the first read: they
must be the reports, read once or many times, copied or pickled.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
from conftest import random_metric

import hqp
from hqp.problem import LevelReport

FILTERS = (hqp.Filter(), hqp.Filter(0.5, 0.2), hqp.Filter(0.5, 0.2, profile="step"))
TOL = 1e-9


def drifting_problem(rng, trial):
    """Levels (J, dx, row bounds), a metric, a box and μ; dx drifts from step to step."""
    n = int(rng.integers(3, 14))
    levels = []
    for _ in range(int(rng.integers(1, 5))):
        m = int(rng.integers(1, 5))
        rank = int(rng.integers(1, m + 1)) if trial % 4 == 3 else m
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        lo = hi = None
        if rng.random() < 0.4:
            lo = np.where(rng.random(m) < 0.5, -np.inf, -0.1)
            hi = np.where(np.isinf(lo), 0.1, np.inf)
            eq = rng.random(m) < 0.25  # equality rows inside an inequality level
            lo[eq], hi[eq] = 0.0, 0.0
        levels.append((J, rng.normal(size=m), lo, hi, FILTERS[int(rng.integers(0, 3))]))
    W = random_metric(rng, n, trial % 3)
    span = rng.uniform(0.02, 0.4, n)
    lower, upper = -span, span
    lower[rng.random(n) < 0.2] = 0.0  # joints at a limit
    mu = (0.0, 1e-3, 0.1)[trial % 3]
    return levels, W, lower, upper, mu


def _same_reports(a, b):
    """Report lists equal field by field (arrays bit for bit)."""
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for f in dataclasses.fields(LevelReport):
            u, v = getattr(x, f.name), getattr(y, f.name)
            assert np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v, f.name


def _levels(levels, step, rng):
    out = []
    for J, dx, lo, hi, f in levels:
        d = dx + 0.05 * step * rng.normal(size=dx.size)
        out.append(hqp.LevelProblem(J, d, filter=f, lower=lo, upper=hi))
    return out


def test_warm_and_cold_steps_equal_the_reference():
    """120 sequences of 5 steps: warm = cold always; both = reference where nothing damps
    (μ = 0, no singular value filtered)."""
    rng = np.random.default_rng(19)
    compared = warm_qps = 0
    for trial in range(120):
        levels, W, lower, upper, mu = drifting_problem(rng, trial)
        warm = None
        for step in range(5):
            lv = _levels(levels, step, rng)
            options = dict(W=W, lower=lower, upper=upper, null_damping=mu)
            w = hqp.solve_levels(lv, "hqp", warm=warm, **options)
            c = hqp.solve_levels(lv, "hqp", **options)
            r = hqp.solve_levels(lv, "hqp", executor="reference", **options)
            assert w.executor == c.executor == "native", (w.executor, c.executor)
            for res in (w, c):
                assert np.all(res.dq >= lower) and np.all(res.dq <= upper), trial
                assert np.all(np.isfinite(res.dq))
            np.testing.assert_allclose(w.dq, c.dq, rtol=0, atol=TOL, err_msg=str(trial))
            if mu == 0.0 and not any(np.any(x.damping > 0) for x in r.levels):
                np.testing.assert_allclose(c.dq, r.dq, rtol=0, atol=TOL, err_msg=str(trial))
                for x, y, z in zip(w.levels, c.levels, r.levels, strict=True):
                    assert abs(x.residual - z.residual) <= TOL * (1 + abs(z.residual))
                    assert abs(y.residual - z.residual) <= TOL * (1 + abs(z.residual))
                    assert x.rank == y.rank == z.rank
                compared += 1
            warm_qps += sum(not x.qp_skipped for x in w.levels) if warm is not None else 0
            warm = w.warm
    assert compared >= 100, compared  # the undamped steps are checked against the reference
    assert warm_qps >= 100, warm_qps  # the warm starts had QPs to start


def test_reports_read_late_are_the_reports():
    """Reports read after other steps ran, read twice, copied and pickled: the same numbers."""
    rng = np.random.default_rng(20)
    results = []
    for trial in range(30):
        levels, W, lower, upper, mu = drifting_problem(rng, trial)
        lv = _levels(levels, 0, rng)
        options = dict(W=W, lower=lower, upper=upper, null_damping=mu)
        results.append((hqp.solve_levels(lv, "hqp", **options),
                        hqp.solve_levels(lv, "hqp", executor="reference", **options), lv))
    for native, reference, lv in results:
        levels = native.levels
        assert levels is native.levels  # built once: edits to a report stay
        assert len(levels) == len(lv) and all(isinstance(x, LevelReport) for x in levels)
        for x, y, level in zip(levels, reference.levels, lv, strict=True):
            assert x.name == y.name and x.dim == y.dim == level.J.shape[0]
            assert x.singular_values.shape == x.damping.shape
            if not any(np.any(z.damping > 0) for z in reference.levels):
                assert abs(x.residual - y.residual) <= TOL * (1 + np.linalg.norm(level.dx))
                np.testing.assert_allclose(x.singular_values, y.singular_values, atol=TOL)
        reg = native.extras["regularization"]
        assert isinstance(reg, LevelReport) and reg.name == "regularization"
        _same_reports(pickle.loads(pickle.dumps(native)).levels, levels)
        _same_reports(copy.copy(native).levels, levels)
        _same_reports(dataclasses.replace(native).levels, levels)
        assert str(native).count("\n") >= len(levels)


def test_reports_not_read_are_built_when_read():
    """A result whose levels were never read builds them when first read, after later steps
    on the same problem (the core's arrays are the result's own)."""
    rng = np.random.default_rng(21)
    levels, W, lower, upper, mu = drifting_problem(rng, 2)
    lv = _levels(levels, 0, rng)
    first = hqp.solve_levels(lv, "hqp", W=W, lower=lower, upper=upper, null_damping=mu)
    unread = pickle.loads(pickle.dumps(first))
    for _ in range(5):
        hqp.solve_levels(lv, "hqp", W=W, lower=lower, upper=upper, null_damping=mu)
    last = hqp.solve_levels(lv, "hqp", W=W, lower=lower, upper=upper, null_damping=mu)
    _same_reports(first.levels, last.levels)
    _same_reports(unread.levels, last.levels)
    first.levels = []
    assert first.levels == []
