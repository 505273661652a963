"""Joint limits as step bounds and as a null-space term."""

from __future__ import annotations

import numpy as np

import hqp
import hqp.human


def test_step_bounds_match_the_formula(manikin, rng):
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


def test_joint_limit_avoidance_follows_the_robot_it_is_called_with(rng):
    """One term used on two robots of different ranges gives each its own gradient."""
    a = hqp.human.manikin(stature=1.75)
    b = hqp.human.manikin(stature=1.75, ranges={"right_elbow_flexion": (0.0, 1.0)})
    avoid = hqp.JointLimitAvoidance(gain=0.3)
    q = hqp.human.rest_configuration(a)
    za, zb, za2 = avoid(a, q), avoid(b, q), avoid(a, q)
    np.testing.assert_array_equal(za, za2)
    assert not np.allclose(za, zb)
