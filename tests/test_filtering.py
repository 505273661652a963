"""The weighted, filtered pseudoinverse (paper eq. 5) and its profiles."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
from hqp.filtering import continuous_profile


def test_filtered_pinv_equals_hand_built_sum(rng):
    """J#_F = Σ σ/(σ²+α²) v uᵀ with α² from the continuous profile."""
    J = rng.normal(size=(4, 9))
    f = hqp.Filter(threshold=2.5, max_damping=0.7)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    alpha2 = np.where(s < 2.5, 0.7**2 * (1 - (s / 2.5) ** 2), 0.0)
    expected = sum(s[i] / (s[i] ** 2 + alpha2[i]) * np.outer(Vt[i], U[:, i]) for i in range(4))
    np.testing.assert_allclose(hqp.filtered_pinv(J, f), expected, atol=1e-13)


def test_filtered_pinv_equals_paper_formula_with_weights(rng):
    """W⁻¹Jᵀ(JW⁻¹Jᵀ + F)⁻¹ with F = Σ α² u uᵀ from the SVD of J W^(-1/2)."""
    J = rng.normal(size=(3, 7))
    w = rng.uniform(0.5, 3.0, 7)
    f = hqp.Filter(threshold=1.5, max_damping=0.4, profile="step")
    Wi_half = np.diag(w**-0.5)
    U, s, _ = np.linalg.svd(J @ Wi_half, full_matrices=False)
    F = sum(a * np.outer(U[:, i], U[:, i]) for i, a in enumerate(f.damping(s)))
    Wi = np.diag(1 / w)
    expected = Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T + F)
    np.testing.assert_allclose(hqp.filtered_pinv(J, f, np.diag(w)), expected, atol=1e-12)


def test_no_filter_is_the_moore_penrose_inverse(rng):
    """With no damping the filtered inverse is numpy's pinv, also for rank-deficient J."""
    J = rng.normal(size=(4, 6))
    J[3] = J[0] + J[1]
    np.testing.assert_allclose(hqp.filtered_pinv(J), np.linalg.pinv(J), atol=1e-12)


def test_continuous_profile_gain_is_continuous_at_threshold():
    """σ/(σ²+α²) has no jump at σ = ε for the continuous profile (it does for step)."""
    eps, lam = 0.8, 0.5
    below, above = np.array([eps - 1e-9]), np.array([eps + 1e-9])
    cont = hqp.Filter(eps, lam)
    step = hqp.Filter(eps, lam, profile="step")
    assert abs(cont.gains(below)[0][0] - cont.gains(above)[0][0]) < 1e-8
    assert abs(step.gains(below)[0][0] - step.gains(above)[0][0]) > 0.1


def test_continuous_profile_reaches_max_damping_at_zero():
    """α²(0) = λ_max² and α²(σ ≥ ε) = 0."""
    a = continuous_profile(np.array([0.0, 0.5, 1.0, 2.0]), 1.0, 0.3)
    np.testing.assert_allclose(a, [0.09, 0.09 * 0.75, 0.0, 0.0])


def test_inertia_weighted_inverse_minimises_kinetic_metric(manikin, rng):
    """With W = M(q), J#_W δX is the solution of min δqᵀWδq s.t. J δq = δX (KKT solve)."""
    q = manikin.random_configuration(rng, margin=0.1)
    W = manikin.mass_matrix(q)
    manikin.update(q)
    J = manikin.frame_jacobian(manikin.frame_id("right_palm"))[:3]
    dx = rng.normal(size=3) * 0.01
    dq = hqp.filtered_pinv(J, W=W) @ dx
    n = manikin.nv
    kkt = np.block([[W, J.T], [J, np.zeros((3, 3))]])
    direct = np.linalg.solve(kkt, np.concatenate([np.zeros(n), dx]))[:n]
    np.testing.assert_allclose(dq, direct, atol=1e-12)


def test_custom_profile_is_pluggable(rng):
    """A registered profile is used by Filter(profile=name)."""
    with pytest.warns(hqp.errors.SlowPathWarning, match="constant_test"):
        hqp.plugins.register("filter_profile", "constant_test",
                             lambda s, eps, lam: np.full_like(s, lam**2))
    J = rng.normal(size=(2, 5))
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    expected = (Vt.T * (s / (s**2 + 0.25))) @ U.T
    got = hqp.filtered_pinv(J, hqp.Filter(0.0, 0.5, profile="constant_test"))
    np.testing.assert_allclose(got, expected, atol=1e-13)
    assert "constant_test" in hqp.plugins.available("filter_profile")


def test_unknown_profile_lists_available():
    """An unknown profile name raises a LookupError-style HqpError listing the names."""
    with pytest.raises(hqp.errors.HqpError, match="continuous"):
        hqp.Filter(1.0, 0.1, profile="smooth")


@pytest.mark.parametrize("kwargs", [dict(threshold=-1.0), dict(max_damping=float("nan"))])
def test_bad_filter_parameters(kwargs):
    """Negative or NaN filter parameters raise InvalidInputError."""
    with pytest.raises(hqp.errors.InvalidInputError):
        hqp.Filter(**kwargs)


@pytest.mark.parametrize("profile", ["continuous", "step", "none"])
def test_scalar_and_vector_gain_paths_agree(profile, rng):
    """The small-size scalar path of Filter.gains equals the numpy path."""
    f = hqp.Filter(0.8, 0.3, profile=profile)
    sigma = np.sort(np.concatenate([rng.uniform(0, 2, 20), [0.0, 1e-12, 0.8]]))[::-1]
    vec_g, vec_a = f.gains(sigma)  # 23 values: the numpy path
    for chunk in np.array_split(sigma, 4):  # ≤ 6 values: the scalar path
        g, a = f.gains(chunk)
        idx = np.searchsorted(-sigma, -chunk)
        np.testing.assert_allclose(g, vec_g[idx], rtol=1e-14, atol=0)
        np.testing.assert_allclose(a, vec_a[idx], rtol=1e-14, atol=0)
