"""An outside scheme package registered through the ``hqp.schemes`` entry point."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO, installed_example

import hqp
import hqp.human

PLUGIN = REPO / "examples" / "dls_scheme_plugin"


@pytest.fixture(scope="module")
def installed_scheme(tmp_path_factory):
    """The example package examples/dls_scheme_plugin, pip-installed for this module."""
    with installed_example(tmp_path_factory, "dls_scheme_plugin") as target:
        yield target


def test_outside_scheme_runs_through_make_scheme(installed_scheme, manikin):
    """Listed after install, built by name, and it reaches a hand target in closed loop."""
    assert "dls" in hqp.plugins.available("scheme")
    q = hqp.human.rest_configuration(manikin)
    target = manikin.frame_pose(q, "right_palm").translation + [0.05, -0.03, 0.04]
    hand = hqp.make_task("translation", "right_palm", target=target, gain=0.5)
    scheme = hqp.make_scheme("dls", manikin, [[hand]], damping=0.01)
    for _ in range(60):
        result = scheme.step(q)
        q = manikin.integrate(q, result.dq)
    assert result.scheme == "dls" and result.problem is not None
    assert np.linalg.norm(manikin.frame_pose(q, "right_palm").translation - target) < 1e-4


def test_outside_scheme_runs_through_solve_levels(installed_scheme, rng):
    """At matrix level it is the damped least-squares formula, and its reports hold residuals."""
    J, dx = rng.normal(size=(3, 7)), rng.normal(size=3)
    res = hqp.solve_levels([hqp.LevelProblem(J, dx)], scheme="dls", damping=0.1)
    expected = J.T @ np.linalg.solve(J @ J.T + 0.01 * np.eye(3), dx)
    np.testing.assert_allclose(res.dq, expected, atol=1e-12)
    assert res.levels[0].residual == pytest.approx(np.linalg.norm(J @ expected - dx))
    with pytest.raises(hqp.errors.InvalidInputError, match="damping"):
        hqp.solve_levels([hqp.LevelProblem(J, dx)], scheme="dls", damping_factor=0.1)
