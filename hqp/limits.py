"""Joint limits as step bounds, and null-space terms for the analytic schemes.

Step bounds (level 0 of the hierarchical QP, ``docs/mathematics.md`` §4)::

    max(k_lim (q_min − q), −v_max dt) ≤ δq ≤ min(k_lim (q_max − q), v_max dt)

``k_lim`` in (0, 1] is the fraction of the remaining distance to a limit that
one step may use (Kanoun 2012; pink's ConfigurationLimit uses 0.5). A joint
already outside its range gets a positive lower (or negative upper) bound and
is pulled back inside; when the speed bound cannot allow the full pull-back,
the step is pinned at ``±v_max dt`` toward the range, so the problem is never
infeasible and the joint moves monotonically back.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from hqp.errors import InvalidInputError
from hqp.robot import Robot

DEFAULT_LIMIT_GAIN = 0.5
"""Default ``k_lim``: half the remaining distance per step at most."""


class StepBounds:
    """Turns a robot's joint limits into bounds on δq.

    Args:
        robot: The robot; only joints with one q entry per dof and finite
            limits are bounded.
        limit_gain: ``k_lim`` in (0, 1].
        dt: Time step [s]; when given, speed limits ``|δq| ≤ v_max dt`` apply.
    """

    def __init__(self, robot: Robot, limit_gain: float = DEFAULT_LIMIT_GAIN,
                 dt: float | None = None):
        if not (0.0 < limit_gain <= 1.0):
            raise InvalidInputError(f"limit_gain (k_lim) must be in (0, 1], got {limit_gain!r}")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be a positive time step [s], got {dt!r}")
        self.robot = robot
        self.limit_gain = float(limit_gain)
        self.dt = dt
        model = robot.model
        idx_q, idx_v = [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nq == 1 and joint.nv == 1:
                idx_q.append(joint.idx_q)
                idx_v.append(joint.idx_v)
        self.idx_q = np.array(idx_q, dtype=np.int64)
        self.idx_v = np.array(idx_v, dtype=np.int64)
        self.q_min = robot.lower[self.idx_q]
        self.q_max = robot.upper[self.idx_q]
        vmax = robot.velocity_limit[self.idx_v]
        self.step_max = np.full(len(idx_v), np.inf) if dt is None else vmax * dt
        # Every dof is a bounded 1-dof joint in order (the manikin, most arms):
        # the bounds need no scatter into an nv vector.
        self._identity_map = (len(idx_v) == robot.nv
                              and np.array_equal(self.idx_v, np.arange(robot.nv)))

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(lower, upper)`` on δq, each (nv,), at configuration ``q``."""
        lo, hi = step_bounds(np.asarray(q, dtype=float), self.idx_q, self.q_min,
                                    self.q_max, self.limit_gain, self.step_max)
        if self._identity_map:
            return lo, hi
        lower = np.full(self.robot.nv, -np.inf)
        upper = np.full(self.robot.nv, np.inf)
        lower[self.idx_v] = lo
        upper[self.idx_v] = hi
        return lower, upper


class JointLimitAvoidance:
    """Null-space term: gradient step away from the joint limits (``docs/mathematics.md`` §3).

    Criterion ``H(q) = Σ ((q_j − q̄_j) / (q_max_j − q_min_j))²`` with ``q̄`` the
    middle of each range; ``z = −gain ∇H``. Use with the ``global`` and
    ``stack`` schemes' ``null_space=`` argument.

    Args:
        gain: Step size of the gradient descent [rad² per unit of H] (> 0).
    """

    def __init__(self, gain: float = 0.1):
        if not (np.isfinite(gain) and gain > 0):
            raise InvalidInputError(f"gain must be > 0, got {gain!r}")
        self.gain = float(gain)
        self._robot: Robot | None = None  # the robot the arrays below were made for
        self._arrays: tuple = ()

    def __call__(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        """``z`` (nv,) at ``q``."""
        if self._robot is not robot:  # a held reference: `is` cannot be fooled
            b = StepBounds(robot)
            finite = np.isfinite(b.q_min) & np.isfinite(b.q_max)
            span = np.where(finite, b.q_max - b.q_min, 1.0)
            mid = np.where(finite, 0.5 * (b.q_max + b.q_min), 0.0)
            # Every dof a bounded 1-dof joint in q order: no gather or scatter.
            aligned = b._identity_map and np.array_equal(b.idx_q, np.arange(robot.nq))
            self._arrays = (b, mid, np.where(finite, 1.0 / span**2, 0.0), aligned)
            self._robot = robot
        b, mid, inv_span2, aligned = self._arrays
        if aligned:
            return limit_gradient(np.asarray(q, dtype=float), mid, inv_span2, self.gain)
        z = np.zeros(robot.nv)
        z[b.idx_v] = -self.gain * 2.0 * (q[b.idx_q] - mid) * inv_span2
        return z


class PostureAttraction:
    """Null-space term: attraction to a reference posture, ``z = gain (q_ref ⊖ q)``.

    Args:
        reference: Reference configuration (nq,).
        gain: Fraction of the posture error removed per step, in (0, 1].
    """

    def __init__(self, reference: np.ndarray, gain: float = 0.1):
        if not (0.0 < gain <= 1.0):
            raise InvalidInputError(f"gain must be in (0, 1], got {gain!r}")
        self.reference = np.array(reference, dtype=float)
        self.gain = float(gain)

    def __call__(self, robot: Robot, q: np.ndarray) -> np.ndarray:
        """``z`` (nv,) at ``q``."""
        ref = robot.check_configuration(self.reference, "reference posture")
        return self.gain * robot.difference(q, ref)


@nb.njit(cache=True, error_model="numpy")
def limit_gradient(q, mid, weight, gain):
    """``−gain ∇H`` of ``H = Σ w_j (q_j − q̄_j)²`` (:class:`hqp.JointLimitAvoidance`) (n,)."""
    n = q.shape[0]
    z = np.empty(n)
    for j in range(n):
        z[j] = -2.0 * gain * (q[j] - mid[j]) * weight[j]
    return z


@nb.njit(cache=True, error_model="numpy")
def step_bounds(q, idx_q, q_min, q_max, gain, step_max):
    """Joint-limit step bounds (the formula of :class:`hqp.StepBounds`).

    Args:
        q: Configuration (nq,).
        idx_q: q index of each bounded joint (b,).
        q_min: Lower limits of those joints (b,) (−inf for none).
        q_max: Upper limits (b,) (+inf for none).
        gain: ``k_lim``.
        step_max: Speed bound per step (b,) (inf for none).

    Returns:
        ``(lo, hi)`` (b,) each.
    """
    b = idx_q.shape[0]
    lo = np.empty(b)
    hi = np.empty(b)
    for j in range(b):
        qj = q[idx_q[j]]
        lo_j = gain * (q_min[j] - qj) if np.isfinite(q_min[j]) else -np.inf
        hi_j = gain * (q_max[j] - qj) if np.isfinite(q_max[j]) else np.inf
        lo_j = max(lo_j, -step_max[j])
        hi_j = min(hi_j, step_max[j])
        if lo_j > hi_j:
            # Outside the range with a speed limit too small for the
            # pull-back: the fastest move back toward the range.
            lo_j = hi_j = step_max[j] if qj < q_min[j] else -step_max[j]
        lo[j] = lo_j
        hi[j] = hi_j
    return lo, hi
