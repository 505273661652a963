"""An outside QP back-end package registering under the entry-point group ``hqp.backends``."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO, installed_example

import hqp

PLUGIN = REPO / "examples" / "custom_backend_plugin"
NAME = "trust_constr"
TOLERANCE = 1e-6
"""δq agreement with daqp: trust-constr's interior point alone reaches ~1e-5, its polishing
on the active bounds ~1e-12; 1e-6 is the cascade's own clipping tolerance."""


@pytest.fixture(scope="module")
def installed_backend(tmp_path_factory):
    """The example package examples/custom_backend_plugin, pip-installed for this module."""
    with installed_example(tmp_path_factory, "custom_backend_plugin") as target:
        yield target


def bounded_problem(rng, n=10):
    """Two conflicting levels and tight step bounds, most joints at one of their limits."""
    levels = []
    for i, m in enumerate((3, 3)):
        J = rng.normal(size=(m, n))
        if i == 1:
            J[0] = 1.5 * levels[0].J[0]
        levels.append(hqp.LevelProblem(J, rng.normal(size=m)))
    span = rng.uniform(0.05, 0.5, n)
    pos = rng.uniform(0.0, 1.0, n)
    at = rng.random(n) < 0.6
    pos[at] = rng.choice([0.0, 1.0], int(at.sum()))
    return levels, -pos * span, (1.0 - pos) * span


def test_outside_backend_is_discovered_and_solves_like_daqp(installed_backend, rng):
    """After pip install the back-end is listed and, used for every QP of the cascade,
    gives daqp's step on bounded problems, with its own status in the reports."""
    assert NAME in hqp.plugins.available("backend")
    backend = hqp.make_backend(NAME)
    assert type(backend).__module__ == "hqp_trust_constr"
    solved = 0
    for _ in range(5):
        levels, lower, upper = bounded_problem(rng)
        res = hqp.solve_levels(levels, scheme="hqp", backend=NAME, active_set=False,
                               lower=lower, upper=upper)
        ref = hqp.solve_levels(levels, scheme="hqp", backend="daqp", active_set=False,
                               lower=lower, upper=upper)
        np.testing.assert_allclose(res.dq, ref.dq, atol=TOLERANCE, rtol=0)
        assert np.all(res.dq >= lower - 1e-12) and np.all(res.dq <= upper + 1e-12)
        solved += sum(lv.status.startswith("optimal") for lv in res.levels)
    assert solved > 0  # the back-end's own QPs, not only the analytic shortcut


def test_outside_backend_solves_a_qp_and_reports_failure_honestly(installed_backend):
    """Directly: min ½xᵀHx + gᵀx, l ≤ Cx ≤ u against daqp; an infeasible QP is a failure."""
    rng = np.random.default_rng(7)
    A = rng.normal(size=(4, 6))
    H, g = A.T @ A + 1e-3 * np.eye(6), rng.normal(size=6)
    C = np.vstack([np.eye(6), rng.normal(size=(2, 6))])
    l = np.concatenate([-0.2 * np.ones(6), [-np.inf, 0.1]])
    u = np.concatenate([0.2 * np.ones(6), [0.05, np.inf]])
    ours = hqp.make_backend(NAME).solve(H, g, C, l, u)
    ref = hqp.make_backend("daqp").solve(H, g, C, l, u)
    assert ours.success and ref.success
    np.testing.assert_allclose(ours.x, ref.x, atol=TOLERANCE)
    infeasible = hqp.make_backend(NAME).solve(H, g, np.ones((2, 6)), np.array([1.0, -np.inf]),
                                              np.array([np.inf, -1.0]))
    assert not infeasible.success and infeasible.x is None and infeasible.status
