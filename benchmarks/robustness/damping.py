"""How far the default damping (``null_damping`` 1e-3) is from the exact lexicographic optimum.

Draws seeded random level problems of the categories of
``tests/test_exact_priority.py`` (feasible with bounds, conflicting levels,
inequality rows, degenerate stacks, starts outside the box; same generators,
written again here), solves each with the ``hqp`` scheme at the default
settings and at ``null_damping=0`` (the exact optimum: the test suite checks
it against an independent reference to 1e-9), and measures per level the
residual difference ``(r_default − r_exact) / (‖δX‖ + 1)``, relative to the
level's scale as in the tests. Positive: the damping leaves the level
further from its target than the exact optimum.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import hqp
from hqp.executors.constants import NULL_DAMPING

from ..common.tables import table

CATEGORIES = ("feasible", "conflicting", "inequality", "degenerate", "outside")
"""The problem categories, as in ``tests/test_exact_priority.py``."""

COUNT = 300
"""Problems per category of the full run."""

QUICK_COUNT = 20
"""Problems per category with ``--quick``."""


def _box(rng, n, outside=False):
    lb = -rng.uniform(0.05, 1.0, n)
    ub = rng.uniform(0.05, 1.0, n)
    if outside:
        for j in rng.choice(n, size=rng.integers(1, n + 1), replace=False):
            if rng.random() < 0.5:
                lb[j] = rng.uniform(0.01, 0.5)
                ub[j] = lb[j] + rng.uniform(0.0, 0.5)
            else:
                ub[j] = -rng.uniform(0.01, 0.5)
                lb[j] = ub[j] - rng.uniform(0.0, 0.5)
    return lb, ub


def _metric(rng, n):
    if rng.random() < 0.5:
        return None
    A = rng.standard_normal((n, n))
    return A @ A.T + 0.5 * n * np.eye(n)


def _eq(rng, n, m=None):
    m = int(rng.integers(1, 4)) if m is None else m
    return hqp.LevelProblem(rng.standard_normal((m, n)), 2.0 * rng.standard_normal(m))


def _ineq(rng, n):
    m = int(rng.integers(1, 4))
    lower, upper = np.zeros(m), np.zeros(m)
    for i in range(m):
        kind = rng.integers(4)
        if kind == 1:
            lower[i], upper[i] = -np.inf, rng.uniform(-1.0, 1.0)
        elif kind == 2:
            lower[i], upper[i] = rng.uniform(-1.0, 1.0), np.inf
        elif kind == 3:
            lower[i] = rng.uniform(-1.0, 0.5)
            upper[i] = lower[i] + rng.uniform(0.0, 1.0)
    return hqp.LevelProblem(rng.standard_normal((m, n)), 2.0 * rng.standard_normal(m),
                            lower=lower, upper=upper)


def draw(category: str, rng: np.random.Generator):
    """One random problem ``(levels, lower, upper, W)`` of ``category``."""
    if category == "feasible":
        n = int(rng.integers(2, 9))
        lb, ub = _box(rng, n, outside=rng.random() < 0.3)
        dq = rng.uniform(lb, ub)
        levels = []
        for m in rng.integers(1, 4, size=int(rng.integers(1, 4))):
            J = rng.standard_normal((m, n))
            levels.append(hqp.LevelProblem(J, J @ dq))
        return levels, lb, ub, _metric(rng, n)
    if category == "conflicting":
        n = int(rng.integers(2, 5))
        lb, ub = _box(rng, n)
        return [_eq(rng, n) for _ in range(int(rng.integers(1, 4)))], lb, ub, _metric(rng, n)
    if category == "inequality":
        n = int(rng.integers(2, 5))
        k = int(rng.integers(1, 4))
        lb, ub = _box(rng, n, outside=rng.random() < 0.2)
        levels = [_ineq(rng, n) if rng.random() < 0.5 else _eq(rng, n) for _ in range(k)]
        if all(lv.lower is None for lv in levels):
            levels[int(rng.integers(k))] = _ineq(rng, n)
        return levels, lb, ub, _metric(rng, n)
    if category == "degenerate":
        n = int(rng.integers(2, 6))
        lb, ub = _box(rng, n)
        if rng.random() < 0.2:
            j = rng.integers(n)
            lb[j] = ub[j] = rng.uniform(lb[j], ub[j])
        levels = []
        for _ in range(int(rng.integers(1, 4))):
            m = int(rng.integers(1, 4))
            rank = int(rng.integers(1, min(m, n) + 1))
            J = rng.standard_normal((m, rank)) @ rng.standard_normal((rank, n))
            if rng.random() < 0.3:
                J[:, rng.integers(n)] = 0.0
            far = np.where(rng.random(n) < 0.5, ub, lb) * rng.uniform(2.0, 6.0, n)
            levels.append(hqp.LevelProblem(J, J @ far + 0.1 * rng.standard_normal(m)))
        return levels, lb, ub, _metric(rng, n)
    if category == "outside":
        n = int(rng.integers(2, 5))
        lb, ub = _box(rng, n, outside=True)
        levels = [_eq(rng, n) for _ in range(int(rng.integers(1, 4)))]
        if rng.random() < 0.3:
            levels[-1] = _ineq(rng, n)
        return levels, lb, ub, _metric(rng, n)
    raise hqp.errors.InvalidInputError(f"unknown category {category!r}; known: {CATEGORIES}")


def measure(count: int = COUNT, seed: int = 0) -> pd.DataFrame:
    """Per-level gaps of the default damping against ``null_damping=0``, per category.

    Args:
        count: Problems per category.
        seed: Random seed (category ``i`` draws from ``seed + i``).

    Returns:
        One row per level solved: ``category``, ``problem`` (its index in the
        category) and ``gap``, the signed relative residual difference.
    """
    rows = []
    default_scheme = hqp.make_scheme("hqp", None, [])  # built once: a scheme per solve is slow
    exact_scheme = hqp.make_scheme("hqp", None, [], null_damping=0.0)
    for i, category in enumerate(CATEGORIES):
        rng = np.random.default_rng(seed + i)
        for k in range(count):
            levels, lb, ub, W = draw(category, rng)
            problem = hqp.StepProblem.from_levels(levels, W, lb, ub)
            default = default_scheme.solve(problem)
            exact = exact_scheme.solve(problem)
            rows += [(category, k, (a.residual - b.residual) / (np.linalg.norm(lv.dx) + 1.0))
                     for lv, a, b in zip(levels, default.levels, exact.levels, strict=True)]
    return pd.DataFrame(rows, columns=["category", "problem", "gap"])


def _summary(gaps: pd.DataFrame) -> list[object]:
    """Problems, levels, ``|gap| > 1e-9`` count, ``|gap|`` median/p99/max, worst positive gap."""
    g = gaps.gap.to_numpy(dtype=float)
    a = np.abs(g)
    stats = ((np.median(a), np.percentile(a, 99), a.max(), max(g.max(), 0.0)) if g.size
             else (0.0, 0.0, 0.0, 0.0))
    problems = len(gaps.drop_duplicates(["category", "problem"]))
    return [problems, g.size, int(np.count_nonzero(a > 1e-9)), *(f"{float(x):.2e}" for x in stats)]


def markdown(gaps: pd.DataFrame) -> list[str]:
    """The report's section on the default damping (markdown lines) from :func:`measure`."""
    lines = ["## Default damping against the exact optimum", "",
             f"`null_damping` = {NULL_DAMPING:g} (the default) against `null_damping=0` (the "
             "exact lexicographic optimum, checked against an independent reference in "
             "`tests/test_exact_priority.py`), on seeded random level problems of that test's "
             "categories (no filter, native executor, default back-end): per level, "
             "`(r_default − r_exact) / (‖δX‖ + 1)`; *worse max* is the largest amount by which "
             "the damping leaves a level further from its target (a negative difference: a "
             "lower level gains what a damped higher one left).", ""]
    rows = [[c, *_summary(gaps[gaps.category == c])] for c in CATEGORIES]
    rows.append(["**all**", *_summary(gaps)])
    return lines + table(["category", "problems", "levels", "levels > 1e-9", "median", "p99",
                          "max", "worse max"], rows)
