"""Direct transcription of rest-to-rest optimal-control reaching models.

The moved joints follow a clamped quintic B-spline on [0, T] whose first and
last three control points are q0 and q1: position, velocity (zero) and
acceleration (zero) are then held at both ends, the boundary conditions of
Flash & Hogan (1985) and Uno et al. (1989). The ``knots`` interior control
points (per joint) are the unknowns; the spline space holds every polynomial
of degree <= 5, so the minimum-jerk quintic is one of its members (the
initial guess). The other joints follow joint minimum jerk (prescribed);
the dynamics hold them locked at q0 (:meth:`ReachProblem.arm_model`: with
the thorax held still in the play-back they barely move, and the head and
the other arm do not load the reaching arm).

The cost is a weighted sum of sums of squares, integrated by Gauss-Legendre
quadrature (5 nodes per knot span, exact for the jerk term):

* ``jerk``: ∫ |q⃛_J|² dt (angle jerk of the moved joints J);
* ``torque_change``: ∫ |τ̇_J|² dt, τ̇ = ∂τ/∂q q̇ + ∂τ/∂v q̈ + M(q) q⃛
  (pinocchio's RNEA derivatives; exact for the spline, no finite difference
  in time);
* ``commanded_torque_change``: ∫ |S_J⁻¹ τ̇_J|² dt, each joint's torque rate
  over its strength S (Wada et al. 2001's commanded torque change on the
  muscles' scale; :mod:`hqp.human.strength` by default, or ``strengths``);
* ``effort``: ∫ |τ_J|² dt;
* ``energy``: ∫ q̇ᵀ M(q) q̇ dt (twice the kinetic energy);

τ = RNEA(q, q̇, q̈) with gravity, on the arm model.

``clearance`` names frames (e.g. the fingertip and the wrist) that must not
pass below the surface the hand leaves and lands on: each frame's height
(world z, against gravity) stays at or above the lower of its heights at q0
and q1, a horizontal floor through the rest points, as a table is. It is a
penalty, ∫ (max(0, floor − z) / CLEARANCE_SCALE)² dt / T at the quadrature
nodes, added to the normalised cost: 1 mm below the floor over the whole
reach costs 1, what a term of weight 1 costs along joint minimum jerk, so
the surface holds to a few millimetres (:attr:`OptimalControlResult.penetration`
reports the depth along the trajectory).

Each term is divided by
its value along joint minimum jerk, so that the weights are dimensionless
and comparable across reaches. The problem is solved with scipy's ``least_squares`` (trust-region
reflective, finite-difference Jacobian); the free control points are bounded
by the joint limits, so the whole spline stays inside them (convex hull).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import BSpline
from scipy.optimize import least_squares

from hqp.errors import InvalidInputError
from hqp.executors.constants import CLEARANCE_SCALE, OPTIMAL_CONTROL_TOLERANCE
from hqp.human.models import ReachProblem, minimum_jerk_trajectory
from hqp.human.strength import joint_strengths

__all__ = ["SCALED_TERMS", "TERMS", "OptimalControlResult", "solve_optimal_control"]

#: Cost terms, in a fixed order (each reported by every solve).
TERMS = ("jerk", "torque_change", "effort", "energy")
#: The terms that need joint strengths (reported where strengths were read).
SCALED_TERMS = ("commanded_torque_change",)

#: A cost key: a term over every moved joint, or (term, joint group).
Key = str | tuple[str, str]
#: A cost part: a term and the columns (moved-joint positions) it covers.
Part = tuple[str, np.ndarray]

_DEGREE = 5
_NODES = 5  # Gauss-Legendre nodes per knot span


@dataclass(frozen=True)
class OptimalControlResult:
    """A solved transcription.

    Attributes:
        q: Joint trajectory at the problem's sample times (k, nq) [rad].
        costs: Term (over every moved joint; ``commanded_torque_change``
            only where strengths were read) and each ``(term, group)`` key
            weighted -> value of the raw (unnormalised) integral at the optimum.
        costs_minimum_jerk: The same keys -> their value along joint minimum jerk.
        success: Whether scipy reported convergence.
        message: scipy's message.
        evaluations: Cost evaluations.
        knots: Interior control points per joint.
        penetration: Largest depth [m] of a ``clearance`` frame below its
            floor at the problem's sample times (0 without clearance).
    """

    q: np.ndarray
    costs: dict[Key, float]
    costs_minimum_jerk: dict[Key, float]
    success: bool
    message: str
    evaluations: int
    knots: int
    penetration: float = 0.0


class _Transcription:
    """The spline, quadrature and residuals of one problem."""

    def __init__(self, problem: ReachProblem, knots: int,
                 clearance: Sequence[str] = (),
                 strength: np.ndarray | None = None) -> None:
        self.p = problem
        #: The moved joints' strengths [N m] (|J|,), None without a scaled term.
        self.strength = strength
        self.robot = problem.robot
        self.model, _ = problem.arm_model()
        self.data = self.model.createData()
        self.J = problem.indices
        q1 = problem.end_posture()
        self.q0, self.q1 = problem.q0, q1
        T = problem.duration
        inner = np.linspace(0.0, T, knots + 2)[1:-1]
        self.t_knots = np.concatenate([[0.0] * (_DEGREE + 1), inner, [T] * (_DEGREE + 1)])
        self.n_ctrl = knots + 6
        x, w = np.polynomial.legendre.leggauss(_NODES)
        edges = np.linspace(0.0, T, knots + 2)
        a, b = edges[:-1, None], edges[1:, None]
        self.t = ((b - a) / 2 * x + (b + a) / 2).ravel()
        self.sqrt_w = np.sqrt(((b - a) / 2 * w).ravel())
        self.lower = self.robot.lower[self.J]
        self.upper = self.robot.upper[self.J]
        unit = BSpline(self.t_knots, np.eye(self.n_ctrl), _DEGREE)
        # Basis values of q, q̇, q̈, q⃛ at the nodes: (n_nodes, n_ctrl) each.
        self.basis = [unit(self.t)] + [unit.derivative(k)(self.t) for k in (1, 2, 3)]
        self.lower_index = np.tril_indices(len(self.J), -1)
        unknown = [f for f in clearance if not self.model.existFrame(f)]
        if unknown:
            raise InvalidInputError(f"clearance frames {unknown} are not frames of the robot; "
                                    f"give frames of problem.robot (e.g. '{self.p.hand}_palm')")
        self.clear_ids = [self.model.getFrameId(f) for f in clearance]
        self.floors = np.minimum(self.heights(self.q0[self.J]), self.heights(self.q1[self.J]))

    def heights(self, q: np.ndarray) -> np.ndarray:
        """World heights [m] of the clearance frames at the moved joints' ``q`` (|J|,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([self.data.oMf[f].translation[2] for f in self.clear_ids])

    def clearance_residual(self, x: np.ndarray) -> np.ndarray:
        """Depths below the floors at the nodes, as the penalty's residual (module docstring)."""
        q = self.basis[0] @ self.control(x)
        depth = np.array([np.maximum(self.floors - self.heights(qi), 0.0) for qi in q])
        return (self.sqrt_w[:, None] * depth).ravel() / (
            CLEARANCE_SCALE * np.sqrt(self.p.duration))

    def penetration(self, q: np.ndarray) -> float:
        """Largest depth [m] below the floors along a trajectory (k, nq) (0 if none)."""
        if not self.clear_ids:
            return 0.0
        return float(max(0.0, max(np.max(self.floors - self.heights(qk[self.J])) for qk in q)))

    def _symmetric(self, upper: np.ndarray) -> np.ndarray:
        """The symmetric matrix of pinocchio's upper-triangular M."""
        m = upper.copy()
        m[self.lower_index] = upper.T[self.lower_index]
        return m

    def control(self, x: np.ndarray) -> np.ndarray:
        """All control points (n_ctrl, |J|) from the free ones."""
        free = x.reshape(self.n_ctrl - 6, len(self.J))
        q0, q1 = self.q0[self.J], self.q1[self.J]
        return np.vstack([np.tile(q0, (3, 1)), free, np.tile(q1, (3, 1))])

    def spline(self, x: np.ndarray) -> BSpline:
        return BSpline(self.t_knots, self.control(x), _DEGREE)

    def initial(self) -> np.ndarray:
        """Free control points of the minimum-jerk quintic (least squares, exact)."""
        t = np.linspace(0.0, self.p.duration, 4 * self.n_ctrl)
        basis = BSpline.design_matrix(t, self.t_knots, _DEGREE).toarray()
        tau = t / self.p.duration
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        target = self.q0[self.J] + np.outer(s, (self.q1 - self.q0)[self.J])
        ctrl, *_ = np.linalg.lstsq(basis, target, rcond=None)
        return ctrl[3:-3].ravel()

    def states(self, x: np.ndarray) -> list[np.ndarray]:
        """q_J, q̇_J, q̈_J, q⃛_J (n_nodes, |J|) at the quadrature nodes."""
        c = self.control(x)
        return [b @ c for b in self.basis]

    def residuals(self, x: np.ndarray, parts: Sequence[Part]) -> list[np.ndarray]:
        """Each part's residual vector r with ∫ term over its joints dt = |r|²."""
        q, v, a, j = self.states(x)
        rows: list[list[np.ndarray]] = [[] for _ in parts]
        terms = {term for term, _ in parts}
        model, data = self.model, self.data
        for i in range(len(self.t)):
            sw = self.sqrt_w[i]
            full: dict[str, np.ndarray] = {}
            if "jerk" in terms:
                full["jerk"] = j[i]
            if "torque_change" in terms or "commanded_torque_change" in terms:
                pin.computeRNEADerivatives(model, data, q[i], v[i], a[i])
                M = self._symmetric(data.M)
                full["torque_change"] = data.dtau_dq @ v[i] + data.dtau_dv @ a[i] + M @ j[i]
                if self.strength is not None:
                    full["commanded_torque_change"] = full["torque_change"] / self.strength
            if "effort" in terms:
                full["effort"] = pin.rnea(model, data, q[i], v[i], a[i])
            if "energy" in terms:
                M = self._symmetric(pin.crba(model, data, q[i]))
            for k, (term, cols) in enumerate(parts):
                if term == "energy":
                    # A group's own kinetic energy: ½ v_Gᵀ M_GG v_G (the others still).
                    rows[k].append(sw * (np.linalg.cholesky(M[np.ix_(cols, cols)]).T
                                         @ v[i][cols]))
                else:
                    rows[k].append(sw * full[term][cols])
        return [np.concatenate(r) for r in rows]

    def trajectory(self, x: np.ndarray) -> np.ndarray:
        q = minimum_jerk_trajectory(self.p)
        q[:, self.J] = self.spline(x)(self.p.times)
        return q


def _parts(problem: ReachProblem, weights: Mapping[Key, float],
           groups: Mapping[str, Sequence[str]] | None
           ) -> tuple[list[Key], list[Part], list[float]]:
    """The weighted parts (key, (term, columns of the moved joints), weight) of a cost."""
    groups = dict(groups or {})
    moved = list(problem.joints or [])
    cols: dict[str, np.ndarray] = {}
    for name, joints in groups.items():
        unknown = [n for n in joints if n not in moved]
        if unknown or not joints:
            raise InvalidInputError(f"joint group {name!r} lists {unknown or 'no joints'}; the "
                                    f"moved joints are {', '.join(moved)}")
        cols[name] = np.array([moved.index(n) for n in joints], dtype=int)
    keys, parts, w = [], [], []
    for key, value in weights.items():
        term, group = (key, None) if isinstance(key, str) else tuple(key)
        if term not in TERMS + SCALED_TERMS:
            raise InvalidInputError(f"unknown cost term {term!r}; known: "
                                    f"{', '.join(TERMS + SCALED_TERMS)}")
        if group is not None and group not in cols:
            raise InvalidInputError(f"unknown joint group {group!r} in {key!r}; groups: "
                                    f"{sorted(cols) or 'none given'}")
        value = float(value)
        if not np.isfinite(value) or value < 0:
            raise InvalidInputError(f"weights must be finite and >= 0, got {key!r}: {value}")
        keys.append(key)
        parts.append((term, cols[group] if group is not None else np.arange(len(moved))))
        w.append(value)
    if sum(w) <= 0:
        raise InvalidInputError(f"the weights must not all be 0, got {dict(weights)}")
    return keys, parts, w


def _strengths(problem: ReachProblem, strengths: Mapping[str, float] | None) -> np.ndarray:
    """The moved joints' strengths [N m] (|J|,): given, or the manikin's table."""
    moved = list(problem.joints or [])
    if strengths is None:
        return joint_strengths(moved)
    missing = [n for n in moved if n not in strengths]
    if missing:
        raise InvalidInputError(f"strengths has no entry for the moved joints {missing}; give "
                                f"one per moved joint ({', '.join(moved)}) [N m]")
    out = np.array([float(strengths[n]) for n in moved])
    if not (np.isfinite(out).all() and (out > 0).all()):
        raise InvalidInputError(f"strengths must be finite and > 0 [N m], got "
                                f"{dict(zip(moved, out.tolist(), strict=True))}")
    return out


def solve_optimal_control(problem: ReachProblem, weights: Mapping[Key, float],
                          knots: int = 4, initial: np.ndarray | None = None,
                          max_evaluations: int = 2000,
                          groups: Mapping[str, Sequence[str]] | None = None,
                          clearance: Sequence[str] = (),
                          strengths: Mapping[str, float] | None = None
                          ) -> OptimalControlResult:
    """Minimise the weighted cost (see the module docstring) for one reach.

    Args:
        problem: The reach; needs ``q1``.
        weights: Key -> weight >= 0 of its normalised value; a key is a term
            (:data:`TERMS` or :data:`SCALED_TERMS`, over every moved joint)
            or ``(term, group)`` (the term over the joints of
            ``groups[group]`` only: their rows of q⃛, τ̇, S⁻¹τ̇ or τ, or their
            own kinetic energy ½ q̇_Gᵀ M_GG q̇_G).
            Missing keys weigh 0.
        knots: Interior control points per joint (>= 1).
        initial: Free control points to start from, shape (knots, |J|) [rad];
            default the minimum-jerk quintic.
        max_evaluations: Cost evaluations allowed to scipy.
        groups: Group name -> joint names (a subset of ``problem.joints``),
            for the ``(term, group)`` keys.
        clearance: Frames that stay above the floor through their rest
            heights (module docstring); none by default.
        strengths: Moved joint name -> strength [N m] (> 0) for
            ``commanded_torque_change``; default the table of
            :mod:`hqp.human.strength` (the manikin's arm). Read only when
            that term is weighted or strengths are given.

    Returns:
        The :class:`OptimalControlResult` (finite even when scipy stops
        early: ``success`` says whether it converged).

    Raises:
        InvalidInputError: Unknown term or group, negative or all-zero
            weights, bad knots or initial shape, no end posture, a
            clearance frame the robot does not have, strengths missing for
            a moved joint or not > 0.
    """
    keys, parts, w = _parts(problem, weights, groups)
    scaled = strengths is not None or any(parts[k][0] in SCALED_TERMS
                                          for k in range(len(w)) if w[k] > 0)
    strength = _strengths(problem, strengths) if scaled else None
    if not (isinstance(knots, int | np.integer) and knots >= 1):
        raise InvalidInputError(f"knots must be an int >= 1, got {knots!r}")
    if isinstance(clearance, str):
        raise InvalidInputError(f"clearance must be a sequence of frame names, got the string "
                                f"{clearance!r}; pass [{clearance!r}]")
    tr = _Transcription(problem, int(knots), tuple(clearance), strength)
    reported = [*TERMS, *(SCALED_TERMS if strength is not None else ())]
    every = [(t, np.arange(len(tr.J))) for t in reported]
    x_mj = tr.initial()
    ref_parts = [float(r @ r) for r in tr.residuals(x_mj, parts)]
    active = [k for k, wk in enumerate(w) if wk > 0]
    scale = [np.sqrt(w[k] / ref_parts[k]) if ref_parts[k] > 0 else np.sqrt(w[k])
             for k in active]
    active_parts = [parts[k] for k in active]

    n_free = (tr.n_ctrl - 6) * len(tr.J)
    if initial is None:
        x0 = x_mj
    else:
        x0 = np.asarray(initial, dtype=float).ravel()
        if x0.shape != (n_free,):
            raise InvalidInputError(f"initial must have shape ({knots}, {len(tr.J)}), got "
                                    f"{np.shape(initial)}")
    lo = np.tile(tr.lower, tr.n_ctrl - 6)
    hi = np.tile(tr.upper, tr.n_ctrl - 6)
    margin = 1e-9 * (hi - lo)
    x0 = np.clip(x0, lo + margin, hi - margin)  # least_squares needs a strictly inside start

    def fun(x: np.ndarray) -> np.ndarray:
        r = [c * r for c, r in zip(scale, tr.residuals(x, active_parts), strict=True)]
        if tr.clear_ids:
            r.append(tr.clearance_residual(x))
        return np.concatenate(r)

    sol = least_squares(fun, x0, bounds=(lo, hi), method="trf", x_scale="jac",
                        ftol=OPTIMAL_CONTROL_TOLERANCE, xtol=OPTIMAL_CONTROL_TOLERANCE,
                        gtol=OPTIMAL_CONTROL_TOLERANCE, max_nfev=max_evaluations)
    costs = dict(zip(reported, (float(r @ r) for r in tr.residuals(sol.x, every)), strict=True))
    ref = dict(zip(reported, (float(r @ r) for r in tr.residuals(x_mj, every)), strict=True))
    grouped = [k for k in keys if not isinstance(k, str)]
    if grouped:
        idx = [keys.index(k) for k in grouped]
        costs.update(zip(grouped, (float(r @ r) for r in tr.residuals(
            sol.x, [parts[i] for i in idx])), strict=True))
        ref.update((k, ref_parts[i]) for k, i in zip(grouped, idx, strict=True))
    q = tr.trajectory(sol.x)
    return OptimalControlResult(q=q, costs=costs, costs_minimum_jerk=ref,
                                success=bool(sol.status > 0), message=str(sol.message),
                                evaluations=int(sol.nfev), knots=int(knots),
                                penetration=tr.penetration(q))
