"""Joint limits as step bounds, and null-space terms for the analytic schemes.

Step bounds (level 0 of the hierarchical QP, ``docs/mathematics.md`` §4), per
joint, with ``s = min(v_max dt, max_joint_step)``, ``A = a_max dt²`` and ``d``
the distance to a limit::

    position  k_lim (q_min − q) ≤ δq ≤ k_lim (q_max − q)
    speed     −s ≤ δq ≤ s
    braking   |δq| ≤ b(d) toward a limit, b (b + A/α) = 2 (A/α) d   (with a_max)
    accel     δq_prev − A ≤ δq ≤ δq_prev + A

``k_lim`` in (0, 1] is the fraction of the remaining distance to a limit that
one step may use (Kanoun 2012; pink's ConfigurationLimit uses 0.5). The
braking bound (``v ≤ sqrt(2 a d)`` in per-step units, with the factor
``α = (1 + k_lim/2)² / (2 k_lim)`` of :func:`braking_factor`) makes the box
invariant under the acceleration bound: from a step inside it, braking by
``A`` always reaches the next box. When the rules still conflict (a previous
step that did not come from these bounds) the box is never empty; the
priority (:class:`StepBounds`) is: never move further out of the range nor
past a limit, and the speed bound; then the acceleration bound; then the
position fraction and the braking bound.
"""

from __future__ import annotations

import numpy as np

from hqp.errors import ConfigurationError, InvalidInputError, NonFiniteError, ShapeError
from hqp.executors.native import _core
from hqp.robot import Robot

DEFAULT_LIMIT_GAIN = 0.5
"""Default ``k_lim``: half the remaining distance per step at most."""

DEFAULT_MAX_JOINT_STEP = 0.5
"""Default trust region on the joint step [rad (or m) per tangent coordinate per step].

Applies to every tangent coordinate but a free-flyer's (revolute, prismatic,
continuous, planar, spherical joints; the free-flyer has its own, optional
``max_base_step``); 0.5 rad is far beyond a step that the linearisation still
describes, so it binds only on absurd requests (a target 1e300 away) and on
the first steps of very large ones. ``math.inf`` (or None) disables it."""

SANE_CONFIGURATION = 1e6
"""Largest ``|q_j|`` [rad or m] accepted for a one-dof joint (:func:`check_sane_configuration`)."""

FLOAT64 = np.dtype(np.float64)
"""The dtype of the configurations a step's fast check takes as they are (no copy)."""


class NonFiniteConfigurationError(ConfigurationError, NonFiniteError):
    """A configuration entry is NaN or infinite (the joint is named)."""


def check_sane_configuration(robot: Robot, q: np.ndarray, bound: float = SANE_CONFIGURATION,
                             name: str = "q") -> None:
    """Raise when an entry of ``q`` is non-finite or absurdly large.

    Args:
        robot: The robot.
        q: Configuration (nq,), already of the right shape.
        bound: Largest accepted ``|q_j|`` of a one-dof joint [rad or m].
        name: What ``q`` is called in the message.

    Raises:
        NonFiniteConfigurationError: An entry is NaN or inf (a
            :class:`hqp.errors.ConfigurationError` and a :class:`hqp.errors.NonFiniteError`).
        ConfigurationError: A one-dof joint has ``|q_j| > bound``.
    """
    if float(q @ q) <= bound * bound:  # the step loop's case: one dot product (|q_j| ≤ ‖q‖)
        return
    model = robot.model
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        seg = q[joint.idx_q:joint.idx_q + joint.nq]
        jname = model.names[jid]
        if not np.all(np.isfinite(seg)):
            raise NonFiniteConfigurationError(
                f"{name} of joint {jname!r} (q index {joint.idx_q}) is {seg.tolist()}; "
                "expected finite values: start from robot.neutral()")
        if joint.nq == joint.nv and np.any(np.abs(seg) > bound):
            raise ConfigurationError(
                f"{name} of joint {jname!r} (q index {joint.idx_q}) is {seg.tolist()}, beyond "
                f"the sane bound |q| <= {bound:g}; a revolute joint there is not a posture "
                "(wrap it into [-pi, pi] or start from robot.neutral())")


def _per_dof(value, n: int, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what} must be a scalar or an array of {n} floats (one per "
                                f"velocity coordinate), got {value!r:.60}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ShapeError(f"{what} must be a scalar or an array of shape ({n},) (one per "
                         f"velocity coordinate, nv={n}), got shape {arr.shape}")
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise InvalidInputError(f"{what} must be > 0 (inf for none), got {arr}")
    return arr


class StepBounds:
    """Turns a robot's joint limits into bounds on δq (level 0 of hqp).

    Per joint, with ``s = min(v_max dt, max_joint_step)`` (the speed bound
    of one step) and ``A = a_max dt²``, the box is built in this order, each
    stage intersected with the previous one or, when they do not meet,
    pinned at the previous stage's end nearest to it (so it is never empty):

    1. **Position and speed**: ``max(k_lim (q_min − q), −s) ≤ δq ≤
       min(k_lim (q_max − q), s)``. Inside the range this contains 0.
    2. **Outside the range** (``q < q_min``; ``q > q_max`` mirrors it): the
       lower bound ``k_lim (q_min − q)`` is positive, so the joint never moves
       further out and returns toward its range; when that pull-back exceeds
       ``s``, the step is pinned at ``+s``: back at the fastest allowed rate.
       The distance outside therefore never grows and the return speed never
       exceeds ``v_max`` (``max_joint_step`` per step without ``dt``).
    3. **Braking distance** (with ``a_max``): toward a limit ``d`` away,
       ``δq ≤ b(d)`` with ``b (b + A') = 2 A' d``, ``A' = A / α``
       (:func:`braking_step`, :func:`braking_factor`): the joint can still
       stop within ``d`` braking by ``A`` per step, and the next step's
       ``k_lim`` row is met too. The box of 1–3 is invariant: from any step
       inside it, ``δq_prev − A`` (or ``+ A``) meets the next box, so step 4
       never overrides it for steps that came from these bounds.
    4. **Acceleration**: ``δq_prev − A ≤ δq ≤ δq_prev + A`` (``δq_prev`` the
       previous step, given to :meth:`__call__`). Where it does not meet the
       box of 1–3 (a previous step that did not come from it: a start
       outside the range, a ``q`` set by hand, solver noise), the
       acceleration bound wins: the step is its end nearest to the box
       (kind ``"acceleration"``), kept within the hard box — the speed
       bound, never past the limit itself (``d``, not ``k_lim d``), never
       further out of the range.

    Every bound is on the step δq in the tangent space (one entry per
    velocity coordinate), for every kind of joint:

    * revolute and prismatic joints (one q entry per dof): all four rules;
    * continuous joints (q a unit (cos θ, sin θ), one dof) and planar joints
      (q = (x, y, cos θ, sin θ), tangent (v_x, v_y, ω) in the joint's frame):
      no position limits, but the speed bound (``v_max dt``; the URDF's
      velocity limit by default), the trust region (``max_joint_step`` on each
      tangent coordinate) and the acceleration bound;
    * spherical joints (q a unit quaternion, tangent the rotation vector's
      three coordinates in the joint's frame): the same, a box on each of the
      three coordinates (so the rotation of one step is at most
      ``√3 · max_joint_step``);
    * free-flyers (a floating base, tangent pinocchio's local twist
      (v, ω)): speed and acceleration bounds only where ``v_max`` / ``a_max``
      give finite ones, and the trust region ``max_base_step`` =
      ``(translation [m], rotation [rad])`` per tangent coordinate when given
      (off by default: a floating base is usually held by contact tasks, not
      by a step limit).

    Args:
        robot: The robot; joints with one q entry per dof and finite limits
            get position bounds.
        limit_gain: ``k_lim`` in (0, 1].
        dt: Time step [s]; when given, speed limits ``|δq| ≤ v_max dt`` apply
            (and acceleration limits when ``a_max`` is given).
        v_max: Speed limits [rad/s or m/s], scalar or (nv,); None: the
            URDF's ``<limit velocity>`` (:attr:`hqp.Robot.velocity_limit`,
            per tangent coordinate, inf where the URDF gives none).
        a_max: Acceleration limits [rad/s² or m/s²], scalar or (nv,), or
            None (none). Needs ``dt``.
        max_joint_step: Trust region ``|δq_j| ≤ max_joint_step`` [rad or m
            per step] on every tangent coordinate but a free-flyer's
            (:data:`DEFAULT_MAX_JOINT_STEP`); None or inf: none.
        position_limits: False to drop the position bounds (speed,
            acceleration and trust region stay).
        max_base_step: Trust region of the free-flyer's tangent coordinates,
            ``(translation, rotation)`` [m, rad per step] or one value for
            both; None (default): none.

    Raises:
        InvalidInputError: A gain, time step or limit out of range, or
            ``a_max`` without ``dt``.
        ShapeError: ``v_max`` or ``a_max`` of the wrong length.
    """

    def __init__(self, robot: Robot, limit_gain: float = DEFAULT_LIMIT_GAIN,
                 dt: float | None = None, *, v_max=None, a_max=None,
                 max_joint_step: float | None = DEFAULT_MAX_JOINT_STEP,
                 position_limits: bool = True, max_base_step=None):
        if not (0.0 < limit_gain <= 1.0):
            raise InvalidInputError(f"limit_gain (k_lim) must be in (0, 1], got {limit_gain!r}")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise InvalidInputError(f"dt must be a positive time step [s], got {dt!r}")
        if a_max is not None and dt is None:
            raise InvalidInputError("a_max needs the time step: pass dt= [s] as well")
        mjs = np.inf if max_joint_step is None else float(max_joint_step)
        if not mjs > 0:
            raise InvalidInputError(f"max_joint_step must be > 0 [rad per step] (inf or None "
                                    f"for none), got {max_joint_step!r}")
        base_step = _base_step(max_base_step)
        self.robot = robot
        self.limit_gain = float(limit_gain)
        self.dt = dt
        self.max_joint_step = mjs
        self.max_base_step = base_step
        """``(translation [m], rotation [rad])`` trust region of a free-flyer ((inf, inf): none)."""
        model = robot.model
        nv = robot.nv
        trust = np.full(nv, mjs)
        base = np.zeros(nv, dtype=bool)
        q_index = np.full(nv, -1, dtype=np.int64)  # q entry of each position-bounded dof
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nq == joint.nv:
                if position_limits:
                    for k in range(joint.nv):
                        q_index[joint.idx_v + k] = joint.idx_q + k
            elif joint.shortname() == "JointModelFreeFlyer":
                v = joint.idx_v
                base[v:v + 6] = True
                trust[v:v + 3] = base_step[0]  # pinocchio's twist: linear part first
                trust[v + 3:v + 6] = base_step[1]
        self.base = base
        """Tangent coordinates of free-flyers (nv,) bool: ``max_base_step`` bounds them."""
        self.trust_max = trust
        """Trust region per tangent coordinate (nv,) [rad or m per step], inf for none."""
        self.q_index = q_index
        qi = np.where(q_index >= 0, q_index, 0)
        self.q_min = np.where(q_index >= 0, robot.lower[qi], -np.inf)
        self.q_max = np.where(q_index >= 0, robot.upper[qi], np.inf)
        if v_max is None:
            self.v_max = np.array(robot.velocity_limit, dtype=float)
        else:
            self.v_max = _per_dof(v_max, nv, "v_max")
        self.a_max = None if a_max is None else _per_dof(a_max, nv, "a_max")
        speed = np.full(nv, np.inf) if dt is None else self.v_max * dt
        self.step_max = np.minimum(speed, trust)
        """Largest ``|δq|`` per step (nv,): ``min(v_max dt, trust region)``."""
        self.accel_max = (np.full(nv, np.inf) if self.a_max is None
                          else self.a_max * dt * dt)
        """Largest ``|δq − δq_prev|`` per step (nv,): ``a_max dt²``."""
        self._no_accel = self.a_max is None
        self.brake_decel = self.accel_max / braking_factor(self.limit_gain)
        """Deceleration per step of the braking-distance bound (nv,): ``a_max dt² / α``."""

    def _checked_prev(self, dq_prev) -> np.ndarray:
        prev = np.asarray(dq_prev, dtype=float)
        if prev.shape != self.step_max.shape:
            raise ShapeError(f"dq_prev (the previous step) has shape {prev.shape}, expected "
                             f"({self.step_max.shape[0]},) (nv); set scheme.dq_prev = None to "
                             "start a new movement")
        return prev

    def __call__(self, q: np.ndarray,
                 dq_prev: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(lower, upper)`` on δq, each (nv,), at configuration ``q``.

        Args:
            q: Configuration (nq,).
            dq_prev: The previous step δq (nv,) for the acceleration bound;
                None: no acceleration bound this step (the first step).
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,):
            raise ConfigurationError(f"q has shape {q.shape}, expected ({self.robot.nq},) (nq)")
        use_prev = dq_prev is not None and not self._no_accel
        prev = self._checked_prev(dq_prev) if use_prev else self.step_max
        return step_bounds(q, self.q_index, self.q_min, self.q_max,
                           self.limit_gain, self.step_max, prev, self.accel_max, use_prev,
                           self.brake_decel)

    def kinds(self, q: np.ndarray,
              dq_prev: np.ndarray | None = None) -> tuple[list[str], list[str]]:
        """Which rule sets each bound at ``q``: ``(lower kinds, upper kinds)``, (nv,) each.

        Each entry is ``"position"`` (``k_lim`` times the distance to the range),
        ``"velocity"`` (``v_max dt``), ``"trust region"`` (``max_joint_step``),
        ``"base step"`` (a free-flyer's ``max_base_step``),
        ``"acceleration"`` (``a_max dt²`` from the previous step; also where it
        overrides the position fraction or the braking bound), ``"braking"``
        (the braking-distance bound toward a limit, with ``a_max``) or ``"none"``
        (no finite bound). For reports (:func:`hqp.diagnose`), not the hot path.
        """
        q = np.asarray(q, dtype=float)
        lo, hi = self(q, dq_prev)
        nv = lo.shape[0]
        qi = np.where(self.q_index >= 0, self.q_index, 0)
        qj = q[qi]
        with np.errstate(invalid="ignore"):
            pos_lo = np.where(self.q_index >= 0, self.limit_gain * (self.q_min - qj), -np.inf)
            pos_hi = np.where(self.q_index >= 0, self.limit_gain * (self.q_max - qj), np.inf)
        speed = (np.full(nv, np.inf) if self.dt is None else self.v_max * self.dt)
        use_prev = dq_prev is not None and not self._no_accel
        prev = self._checked_prev(dq_prev) if use_prev else None

        with np.errstate(invalid="ignore", divide="ignore"):
            brake_hi = np.where(pos_hi > 0, braking_step_array(self.q_max - qj, self.brake_decel),
                                np.inf)
            brake_lo = np.where(pos_lo < 0, -braking_step_array(qj - self.q_min,
                                                                 self.brake_decel), -np.inf)

        def kind(value, j, side):
            if not np.isfinite(value):
                return "none"
            if use_prev and value in (prev[j] + self.accel_max[j], prev[j] - self.accel_max[j]):
                return "acceleration"  # its own side, or overriding the other side's rule
            if value == (pos_hi[j] if side > 0 else pos_lo[j]):
                return "position"
            if value == (brake_hi[j] if side > 0 else brake_lo[j]):
                return "braking"
            if abs(value) == speed[j]:
                return "velocity"
            if abs(value) == self.trust_max[j]:
                return "base step" if self.base[j] else "trust region"
            return "position"  # a pull-back pinned toward the range

        return ([kind(lo[j], j, -1) for j in range(nv)], [kind(hi[j], j, 1) for j in range(nv)])

    def excess(self, q: np.ndarray, dq: np.ndarray,
               dq_prev: np.ndarray | None = None) -> np.ndarray:
        """How far ``dq`` leaves the bounds at ``q`` per tangent coordinate (nv,) [rad or m].

        0 inside; every joint kind's coordinates are checked (see the class
        docstring), in the tangent space the step lives in.
        """
        lo, hi = self(q, dq_prev)
        return np.maximum(np.maximum(lo - dq, dq - hi), 0.0)


def _base_step(value) -> tuple[float, float]:
    """``max_base_step`` as ``(translation, rotation)``, (inf, inf) for None."""
    if value is None:
        return (np.inf, np.inf)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.ndim == 0:
        arr = np.array([arr, arr])
    if arr.shape != (2,) or np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise InvalidInputError(f"max_base_step must be (translation [m], rotation [rad]) per "
                                f"step, each > 0 (inf for none), or one value for both, or "
                                f"None; got {value!r}")
    return (float(arr[0]), float(arr[1]))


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
            idx_v = np.flatnonzero(b.q_index >= 0)
            idx_q = b.q_index[idx_v]
            q_min, q_max = b.q_min[idx_v], b.q_max[idx_v]
            finite = np.isfinite(q_min) & np.isfinite(q_max)
            span = np.where(finite, q_max - q_min, 1.0)
            mid = np.where(finite, 0.5 * (q_max + q_min), 0.0)
            # Every dof a bounded 1-dof joint in q order: no gather or scatter.
            aligned = (len(idx_v) == robot.nv == robot.nq
                       and np.array_equal(idx_q, np.arange(robot.nq)))
            self._arrays = (idx_v, idx_q, mid, np.where(finite, 1.0 / span**2, 0.0), aligned)
            self._robot = robot
        idx_v, idx_q, mid, inv_span2, aligned = self._arrays
        if aligned:
            return limit_gradient(np.asarray(q, dtype=float), mid, inv_span2, self.gain)
        z = np.zeros(robot.nv)
        z[idx_v] = -self.gain * 2.0 * (q[idx_q] - mid) * inv_span2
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


def limit_gradient(q, mid, weight, gain):
    """``−gain ∇H`` of ``H = Σ w_j (q_j − q̄_j)²`` (:class:`hqp.JointLimitAvoidance`) (n,)."""
    return -2.0 * gain * (q - mid) * weight


def braking_factor(limit_gain: float) -> float:
    """``α = (1 + k_lim/2)² / (2 k_lim)`` (≥ 1): the braking bound uses ``A / α``.

    With the braking bound computed for the deceleration ``A' = A / α``
    (``A = a_max dt²``), the box ``δq ≤ min(k_lim d, b(d))`` is invariant:
    from any step inside it, the next step may brake by ``A`` and still be
    inside the next box, for the ``k_lim`` row too (``docs/mathematics.md``
    §4). ``α`` is 1.5625 for the default ``k_lim = 0.5``, 1.125 for 1.
    """
    return (1.0 + 0.5 * limit_gain) ** 2 / (2.0 * limit_gain)


def braking_step(d, decel):
    """Largest step toward a limit ``d`` away from which a stop within ``d`` remains possible.

    The step ``b`` with ``b (b + A') = 2 A' d``: stepping ``b`` and then ``b − A'``,
    ``b − 2A'``, … covers at most ``d`` (the discrete form of ``v ≤ sqrt(2 a d)``,
    in per-step units), written ``2d / (1/2 + sqrt(1/4 + 2d/A'))`` so that
    ``d = 0`` gives 0 and ``A' = inf`` gives ``2d`` (never binding under ``k_lim d``).

    Args:
        d: Distance to the limit [rad or m], ≥ 0.
        decel: Deceleration per step ``A'`` [rad (or m) per step²], > 0.
    """
    return 2.0 * d / (0.5 + np.sqrt(0.25 + 2.0 * d / decel))


def braking_step_array(d: np.ndarray, decel: np.ndarray) -> np.ndarray:
    """:func:`braking_step` on arrays (nv,), in numpy: the same expression, bit for bit."""
    return 2.0 * d / (0.5 + np.sqrt(0.25 + 2.0 * d / decel))


def step_bounds(q, q_index, q_min, q_max, gain, step_max, prev, accel_max, use_prev,
                brake_decel):
    """Step bounds per dof (the rules of :class:`hqp.StepBounds`), in C++.

    The rules (``hqp/executors/native/src/hqp_native/kernels.hpp``), per dof:
    the speed bound ``±s``; toward a finite limit ``d``
    away, ``k_lim d`` and the braking step; a dof outside its range with a
    speed bound too small for the pull-back moves back at ``s``; then the
    acceleration bound ``prev ± A``, which wins over position only inside the
    hard box (the speed bound, the limit itself).

    Args:
        q: Configuration (nq,).
        q_index: q entry of each dof with position bounds, −1 for none (nv,).
        q_min: Lower limits (nv,) (−inf for none).
        q_max: Upper limits (nv,) (+inf for none).
        gain: ``k_lim``.
        step_max: Speed bound per step ``s`` (nv,) (inf for none).
        prev: The previous step (nv,) (read when ``use_prev``).
        accel_max: ``A = a_max dt²`` (nv,) (inf for none).
        use_prev: Apply the acceleration bound.
        brake_decel: ``A / α`` (:func:`braking_factor`) per dof (nv,) for the
            braking-distance bound (inf for none).

    Returns:
        ``(lo, hi)`` (nv,) each, ``lo ≤ hi``.
    """
    return _core.step_bounds(q, q_index, q_min, q_max, gain, step_max, prev, accel_max,
                             use_prev, brake_decel)
