"""The kinetic-energy geodesic between two postures (Biess, Liebermann & Flash 2007).

The joint path from q0 to q1 that is straight in the Riemannian metric of the
arm's inertia M(q): the minimiser of ``∫₀¹ q'ᵀ M(q) q' ds``, whose
Euler-Lagrange equation is the motion of the arm with no torque and no
gravity, ``M(q) q'' + C(q, q') q' = 0``. Only the moved joints J (the
reaching arm) travel along it; their block M_JJ of the manikin's mass matrix
depends on the arm's own joints only, so the rest of the body does not enter.
The path is then timed by minimum jerk, ``q(t) = γ(s(t/T))`` with
``s = 10τ³ - 15τ⁴ + 6τ⁵``, as Biess et al. do.

Discretisation: the boundary-value problem is first solved by collocation
(scipy ``solve_bvp`` from the straight joint line), then polished by single
shooting on the initial path velocity γ'(0) (scipy ``root``, Powell hybrid,
from the collocation's γ'(0)) until γ(1) is within
:data:`~hqp.executors.constants.GEODESIC_TOLERANCE` of q1. Each shot is an
RK4 integration of ``γ'' = -M⁻¹ c(γ, γ')`` on the arm model
(:meth:`~hqp.human.models.ReachProblem.arm_model`) over ``steps`` equal
steps in s (c the Coriolis and centrifugal terms: pinocchio's non-linear
effects minus gravity); the path between nodes is the cubic Hermite
interpolant of (γ, γ'). When M is
constant the geodesic is the straight joint line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
from scipy.integrate import solve_bvp
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import root

from hqp.errors import InvalidInputError
from hqp.executors.constants import GEODESIC_TOLERANCE
from hqp.human.models import ModelFailed, ReachProblem, _check_params, minimum_jerk_trajectory

__all__ = ["Geodesic", "KineticEnergyGeodesic", "geodesic_path", "path_energy"]


@dataclass(frozen=True)
class Geodesic:
    """A geodesic path γ(s), s in [0, 1], of the moved joints.

    Attributes:
        s: Nodes in [0, 1], shape (n,).
        q: γ at the nodes, moved joints only, shape (n, |J|) [rad].
        dq: γ' at the nodes, shape (n, |J|) [rad per unit s].
        end_error: max |γ(1) - q1| [rad] reached by the shooting.
    """

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    end_error: float

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """γ at ``s`` (m,) in [0, 1], shape (m, |J|) (cubic Hermite between nodes)."""
        return CubicHermiteSpline(self.s, self.q, self.dq)(np.clip(s, 0.0, 1.0))


def _acceleration(model, data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """γ'' of the geodesic equation: ABA with zero torque and no gravity."""
    c = pin.nonLinearEffects(model, data, q, v) - pin.computeGeneralizedGravity(model, data, q)
    M = pin.crba(model, data, q)  # upper triangle filled: solve with it as symmetric
    return -scipy.linalg.solve(M, c, assume_a="sym", lower=False)


def _shoot(model, data, q0J, v0, steps):
    h = 1.0 / steps
    qs, vs = [q0J.copy()], [v0.copy()]
    q, v = q0J.copy(), v0.copy()
    for _ in range(steps):
        k1q, k1v = v, _acceleration(model, data, q, v)
        k2q, k2v = v + h / 2 * k1v, _acceleration(model, data, q + h / 2 * k1q, v + h / 2 * k1v)
        k3q, k3v = v + h / 2 * k2v, _acceleration(model, data, q + h / 2 * k2q, v + h / 2 * k2v)
        k4q, k4v = v + h * k3v, _acceleration(model, data, q + h * k3q, v + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        qs.append(q)
        vs.append(v)
    return np.array(qs), np.array(vs)


def geodesic_path(problem: ReachProblem, steps: int = 40) -> Geodesic:
    """The kinetic-energy geodesic of the moved joints from q0 to q1.

    Args:
        problem: The reach; needs ``q1``.
        steps: RK4 steps over s in [0, 1] (>= 4).

    Returns:
        The :class:`Geodesic`.

    Raises:
        ModelFailed: The shooting did not bring γ(1) within
            :data:`~hqp.executors.constants.GEODESIC_TOLERANCE` of q1.
        InvalidInputError: No end posture, or bad ``steps``.
    """
    if not (isinstance(steps, int | np.integer) and steps >= 4):
        raise InvalidInputError(f"steps must be an int >= 4, got {steps!r}")
    q1 = problem.end_posture()
    J = problem.indices
    model, q0J = problem.arm_model()
    data = model.createData()
    q1J = q1[J]

    n = len(J)

    def miss(v0: np.ndarray) -> np.ndarray:
        qs, _ = _shoot(model, data, q0J, v0, int(steps))
        return qs[-1] - q1J

    def rhs(_s: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.empty_like(y)
        out[:n] = y[n:]
        for i in range(y.shape[1]):
            out[n:, i] = _acceleration(model, data, y[:n, i], y[n:, i])
        return out

    def ends(ya: np.ndarray, yb: np.ndarray) -> np.ndarray:
        return np.concatenate([ya[:n] - q0J, yb[:n] - q1J])

    # Collocation from the straight line gives the shooting a start close
    # enough to converge on long, strongly curved geodesics.
    d = q1J - q0J
    s0 = np.linspace(0.0, 1.0, 11)
    guess = np.vstack([q0J[:, None] + np.outer(d, s0), np.tile(d[:, None], (1, len(s0)))])
    bvp = solve_bvp(rhs, ends, s0, guess, tol=1e-6, max_nodes=5000)
    start = bvp.sol(0.0)[n:] if bvp.success else d
    sol = root(miss, start, method="hybr", tol=GEODESIC_TOLERANCE * 1e-3)
    err = float(np.max(np.abs(miss(sol.x))))
    if not np.isfinite(err) or err > GEODESIC_TOLERANCE:
        raise ModelFailed(f"the geodesic shooting ends {err:.3g} rad from q1 (tolerance "
                          f"{GEODESIC_TOLERANCE:g}; collocation: {bvp.message}; shooting: "
                          f"{sol.message})")
    qs, vs = _shoot(model, data, q0J, sol.x, int(steps))
    return Geodesic(np.linspace(0.0, 1.0, int(steps) + 1), qs, vs, err)


def path_energy(problem: ReachProblem, path: np.ndarray) -> float:
    """Discrete path energy ``Σ Δq_Jᵀ M_JJ(q_mid) Δq_J · n`` of a joint path (n + 1, nq).

    The midpoint-rule approximation of ``∫₀¹ q'ᵀ M q' ds`` for a path sampled
    at equal steps of s; the geodesic minimises it (in the limit of fine
    sampling) over paths with the same ends.
    """
    J = problem.indices
    model, _ = problem.arm_model()
    data = model.createData()
    path = np.asarray(path, dtype=float)[:, J]
    n = len(path) - 1
    total = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        M = pin.crba(model, data, (a + b) / 2)
        M = np.triu(M) + np.triu(M, 1).T
        total += float((b - a) @ M @ (b - a)) * n
    return total


class KineticEnergyGeodesic:
    """The geodesic between the end postures timed by minimum jerk (module docstring)."""

    name = "geodesic"
    #: Whether the model reads ``problem.q1`` (the end posture).
    needs_end_posture = True
    description = ("kinetic-energy geodesic between the end postures, timed by minimum jerk "
                   "(Biess, Liebermann & Flash 2007)")

    def __init__(self) -> None:
        self.params: dict[str, float] = {"steps": 40.0}

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad]; needs ``problem.q1``."""
        p = _check_params(self, params)
        gamma = geodesic_path(problem, int(p["steps"]))
        from hqp.human.geometry import minimum_jerk

        q = minimum_jerk_trajectory(problem)
        s = np.asarray(minimum_jerk(problem.times / problem.duration), dtype=float)
        q[:, problem.indices] = gamma(s)
        return q
