"""The compiled cascade (hqp.kernel) against the numpy reference and LAPACK."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
from hqp import kernel
from hqp.schemes import stack as stack_module
from hqp.schemes.hqp import HqpState, solve_hqp

FILTERS = [hqp.Filter(), hqp.Filter(0.8, 0.3), hqp.Filter(0.8, 0.3, profile="step")]


def random_levels(rng, n, dims, filt, rank_deficient=False):
    levels = []
    for m in dims:
        rank = int(rng.integers(1, m + 1)) if rank_deficient else m
        J = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))
        levels.append(hqp.LevelProblem(J, rng.normal(size=m), filter=filt))
    return levels


def reference(levels, S=None, z=None):
    """The numpy cascade of hqp.schemes.stack (the kernel's reference)."""
    n = levels[0].J.shape[1]
    y, spectra = stack_module._cascade(levels, S, n)
    dq = y if S is None else S @ y
    if z is not None:
        dq = dq + stack_module._project_z(levels, S, z, n, False)
    return dq, spectra


@pytest.mark.parametrize("shape", [(1, 7), (3, 23), (6, 6), (9, 23), (10, 4), (12, 30),
                                   (23, 23), (40, 23)])
def test_thin_svd_reconstructs_and_matches_lapack(rng, shape):
    """U diag(s) Vᵀ = A, orthonormal factors, singular values equal to LAPACK's (1e-12)."""
    for rank_deficient in (False, True):
        A = rng.normal(size=shape)
        if rank_deficient and min(shape) > 1:
            A[-1] = A[0] - 2.0 * A[1 % shape[0]] if shape[0] > 1 else A[-1]
            A[:, -1] = A[:, 0]
        U, s, V = kernel.thin_svd(A)
        p = min(shape)
        assert U.shape == (shape[0], p) and s.shape == (p,) and V.shape == (shape[1], p)
        np.testing.assert_allclose((U * s) @ V.T, A, atol=1e-12)
        np.testing.assert_allclose(s, np.linalg.svd(A, compute_uv=False), atol=1e-12)
        assert np.all(np.diff(s) <= 1e-15)
        keep = s > 1e-9  # vectors of zero singular values may be zero
        np.testing.assert_allclose(V[:, keep].T @ V[:, keep], np.eye(keep.sum()), atol=1e-12)
        np.testing.assert_allclose(U[:, keep].T @ U[:, keep], np.eye(keep.sum()), atol=1e-12)


def test_thin_svd_of_zero_and_of_tiny_entries():
    """A zero matrix gives zero singular values; entries of 1e-200 are not noise."""
    U, s, V = kernel.thin_svd(np.zeros((3, 8)))
    assert np.all(s == 0.0)
    A = np.diag([3e-200, 2e-200, 1e-200])
    np.testing.assert_allclose(kernel.thin_svd(A)[1], [3e-200, 2e-200, 1e-200], rtol=1e-12)


@pytest.mark.parametrize("filt", FILTERS, ids=["exact", "continuous", "step"])
def test_kernel_equals_numpy_cascade(rng, filt):
    """Same δq, singular values, ranks and damping as the numpy cascade, also
    rank-deficient, conflicting and weighted (1e-10)."""
    for trial in range(40):
        n = int(rng.integers(4, 25))
        dims = tuple(int(m) for m in rng.integers(1, 8, size=int(rng.integers(1, 5))))
        levels = random_levels(rng, n, dims, filt, rank_deficient=trial % 2 == 1)
        S = None
        if trial % 3 == 2:
            S = hqp.filtering.metric_root_inverse(np.diag(rng.uniform(0.3, 3.0, n)), n)
        z = rng.normal(size=n) if trial % 4 == 3 else None
        dq_ref, spectra = reference(levels, S, z)
        Sinv = None if (S is None or z is None) else np.linalg.inv(S)
        run = kernel.run_cascade(levels, S, Sinv, z)
        assert run.status == 0
        np.testing.assert_allclose(run.dq, dq_ref, atol=1e-10)
        for i, ((s, alpha2, rank, _), (sv, damping)) in enumerate(
                zip(spectra, run.spectra(), strict=True)):
            np.testing.assert_allclose(sv, s, atol=1e-10)
            np.testing.assert_allclose(damping, alpha2, atol=1e-10)
            assert run.rank[i] == rank
        for i, lv in enumerate(levels):
            assert run.residual[i] == pytest.approx(np.linalg.norm(lv.J @ run.dq - lv.dx),
                                                    abs=1e-10)


def test_custom_profile_takes_the_numpy_path_with_the_same_result(rng):
    """A custom profile is not compiled: the numpy cascade runs, and a custom
    profile equal to a built-in one gives the built-in's step."""
    def continuous_copy(sigma, threshold, max_damping):
        return hqp.filtering.continuous_profile(sigma, threshold, max_damping)

    custom = hqp.Filter(0.8, 0.3, profile=continuous_copy)
    levels = random_levels(rng, 10, (3, 3, 3), custom)
    assert kernel.run_cascade(levels) is None
    builtin = [hqp.LevelProblem(lv.J, lv.dx, filter=hqp.Filter(0.8, 0.3)) for lv in levels]
    np.testing.assert_allclose(hqp.solve_levels(levels).dq, hqp.solve_levels(builtin).dq,
                               atol=1e-12)


def test_a_name_registered_again_is_not_taken_for_the_builtin(rng):
    """Re-registering "step" to another function must not run the built-in formula."""
    original = hqp.filtering.step_profile
    try:
        hqp.register_profile("step", lambda s, eps, lam: np.full_like(s, lam**2))
        f = hqp.Filter(1e-6, 0.5, profile="step")  # damps every σ by 0.25
        assert kernel.profile_code(f) is None
        levels = random_levels(rng, 8, (3,), f)
        rep = hqp.solve_levels(levels).levels[0]
        np.testing.assert_allclose(rep.damping, 0.25)
    finally:
        hqp.register_profile("step", original)


def test_infeasible_analytic_step_is_handed_to_the_qp(rng):
    """With bounds cutting the analytic step, the kernel reports the level and
    solve_hqp's QP result respects the bounds; with far bounds it equals stack."""
    levels = random_levels(rng, 12, (3, 3), hqp.Filter())
    free = hqp.solve_levels(levels).dq
    lo, hi = -np.abs(free) * 0.5 - 1e-3, np.abs(free) * 0.5 + 1e-3
    run = kernel.run_cascade(levels, None, None, None, lo, hi, regularize=True)
    assert run.status == 1
    res = solve_hqp(levels, lower=lo, upper=hi)
    assert np.all(res.dq >= lo - 1e-12) and np.all(res.dq <= hi + 1e-12)
    assert not res.levels[0].qp_skipped
    far = solve_hqp(levels, lower=np.full(12, -1e3), upper=np.full(12, 1e3),
                    state=HqpState())
    assert all(lv.qp_skipped for lv in far.levels)
    np.testing.assert_allclose(far.dq, free, atol=1e-12)


def test_step_bounds_kernel_matches_the_formula(manikin, rng):
    """StepBounds = max(k (q_min − q), −v dt) ≤ δq ≤ min(k (q_max − q), v dt), pinned
    toward the range when a joint outside it cannot be pulled back in one step."""
    b = hqp.StepBounds(manikin, limit_gain=0.5, dt=0.01)
    for _ in range(20):
        q = manikin.random_configuration(rng)
        q[:5] = manikin.lower[:5] - rng.uniform(0.0, 1.0, 5)  # some outside
        lo, hi = b(q)
        vdt = manikin.velocity_limit * 0.01
        exp_lo = np.maximum(0.5 * (manikin.lower - q), -vdt)
        exp_hi = np.minimum(0.5 * (manikin.upper - q), vdt)
        conflict = exp_lo > exp_hi
        pinned = np.where(q < manikin.lower, vdt, -vdt)
        np.testing.assert_allclose(lo, np.where(conflict, pinned, exp_lo), atol=1e-15)
        np.testing.assert_allclose(hi, np.where(conflict, pinned, exp_hi), atol=1e-15)
        assert np.all(lo <= hi)


def test_joint_limit_avoidance_is_minus_gain_times_the_gradient(manikin, rng):
    """z = −gain ∇H with H = Σ ((q − q̄)/(q_max − q_min))², against central differences."""
    avoid = hqp.JointLimitAvoidance(gain=0.3)
    lo, hi = manikin.lower, manikin.upper

    def H(q):
        return float(np.sum(((q - 0.5 * (lo + hi)) / (hi - lo)) ** 2))

    for _ in range(5):
        q = manikin.random_configuration(rng)
        grad = np.array([(H(q + h) - H(q - h)) / 2e-6 for h in np.eye(manikin.nq) * 1e-6])
        np.testing.assert_allclose(avoid(manikin, q), -0.3 * grad, atol=1e-8)
