"""An outside filter profile registering under the entry-point group ``hqp.filter_profiles``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import installed_example

import hqp


@pytest.fixture(scope="module")
def installed_profile(tmp_path_factory):
    """The example package examples/filter_profile_plugin, pip-installed for this module."""
    with installed_example(tmp_path_factory, "filter_profile_plugin") as target:
        yield target


def test_outside_profile_is_discovered_and_damps(installed_profile, rng):
    """After pip install the profile is listed, loads with a SlowPathWarning (no compiled
    form), and the global scheme's step equals the filtered pseudoinverse it defines."""
    with pytest.warns(hqp.errors.SlowPathWarning, match="cosine"):
        assert "cosine" in hqp.plugins.available("filter_profile")
        profile = hqp.plugins.get("filter_profile", "cosine")
    assert profile.name == "cosine" and profile.compiled_code is None
    f = hqp.Filter(0.5, 0.2, profile="cosine")
    sigma = np.array([1.0, 0.5, 0.25, 0.0])
    np.testing.assert_allclose(f.damping(sigma), [0.0, 0.0, 0.02, 0.04], atol=1e-15)
    gains, _ = f.gains(sigma)  # scalar path
    np.testing.assert_allclose(gains[:3], sigma[:3] / (sigma[:3] ** 2 + [0.0, 0.0, 0.02]))

    J = rng.normal(size=(3, 7)) * [[1.0], [0.3], [0.01]]
    dx = rng.normal(size=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", hqp.errors.SlowPathWarning)  # resolved, not rebuilt
        result = hqp.solve_levels([hqp.LevelProblem(J, dx, filter=f)], scheme="global")
    np.testing.assert_allclose(result.dq, hqp.filtered_pinv(J, f) @ dx, atol=1e-12)
    assert result.executor.startswith("reference")
