"""An outside QP back-end for hqp: ``scipy.optimize.minimize(method="trust-constr")``.

Install it next to hqp (``pip install ./examples/custom_backend_plugin``) and
the hqp scheme can use it by name::

    hqp.solve_levels(levels, scheme="hqp", backend="trust_constr", lower=lb, upper=ub)

It solves ``min ½xᵀHx + gᵀx  s.t.  l ≤ Cx ≤ u`` with scipy's interior-point
trust-region method, then polishes the result on the bounds it found active
(an exact KKT solve, kept only when it verifies). Slow (milliseconds, against
microseconds for daqp), but it needs nothing beyond scipy. Its status is
honest: success only when scipy reports convergence *and* the point is
feasible to ``feasibility_tol``.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.optimize import LinearConstraint, minimize

import hqp
from hqp.qp import QpBackend, QpResult

# scipy's trust-constr status codes (OptimizeResult.status).
_STATUS = {0: "iteration limit", 1: "optimal (gradient tolerance)",
           2: "optimal (step tolerance)", 3: "stopped by callback", -1: "failed"}


class TrustConstrBackend(QpBackend):
    """Dense QP by ``scipy.optimize.minimize(method="trust-constr")``.

    Args:
        gtol: Tolerance on the norm of the Lagrangian gradient.
        xtol: Tolerance on the trust-region radius (a step this small stops it).
        barrier_tol: Final barrier parameter of the interior-point method
            (scipy's default 1e-8 leaves the optimum by ~1e-5 on hqp's QPs).
        maxiter: Iteration cap.
        feasibility_tol: Largest bound violation of ``C x`` accepted as a
            success (hqp clips up to 1e-6).
        polish_tol: Rows this close to a bound at the interior-point
            solution are tried as the active set of an exact polishing step
            (kept only when it verifies; see :func:`_polish`).

    Raises:
        hqp.errors.InvalidInputError: A tolerance is not > 0 or maxiter not >= 1.
    """

    name = "trust_constr"

    def __init__(self, gtol: float = 1e-12, xtol: float = 1e-14, barrier_tol: float = 1e-12,
                 maxiter: int = 5000, feasibility_tol: float = 1e-8, polish_tol: float = 1e-5):
        for label, value in (("gtol", gtol), ("xtol", xtol), ("barrier_tol", barrier_tol),
                             ("feasibility_tol", feasibility_tol)):
            if not (np.isfinite(value) and value > 0):
                raise hqp.errors.InvalidInputError(f"TrustConstrBackend: {label} must be > 0, got "
                                            f"{value!r}")
        if int(maxiter) < 1:
            raise hqp.errors.InvalidInputError(f"TrustConstrBackend: maxiter must be >= 1, got "
                                        f"{maxiter!r}")
        self.gtol, self.xtol, self.maxiter = float(gtol), float(xtol), int(maxiter)
        self.barrier_tol = float(barrier_tol)
        self.polish_tol = float(polish_tol)
        self.feasibility_tol = float(feasibility_tol)

    def solve(self, H: np.ndarray, g: np.ndarray, C: np.ndarray, l: np.ndarray,
              u: np.ndarray, x0: np.ndarray | None = None) -> QpResult:
        """Solve the QP (H (n, n) symmetric PSD, g (n,), C (m, n), l and u (m,)).

        ``x0`` is used as the starting point. Returns the solution (n,) when
        scipy converged to a point feasible to ``feasibility_tol``, else
        ``x = None`` with scipy's status.
        """
        H = np.asarray(H, dtype=float)
        g = np.asarray(g, dtype=float)
        n = H.shape[0]
        start = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).copy()
        constraints = [LinearConstraint(C, l, u)] if C.shape[0] else []
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            # "delta_grad == 0.0": harmless for a quadratic (exact Hessian given)
            warnings.simplefilter("ignore", UserWarning)
            res = minimize(lambda x: 0.5 * x @ H @ x + g @ x, start, jac=lambda x: H @ x + g,
                           hess=lambda x: H, method="trust-constr", constraints=constraints,
                           options={"gtol": self.gtol, "xtol": self.xtol,
                                    "barrier_tol": self.barrier_tol, "maxiter": self.maxiter,
                                    "verbose": 0})
        x = np.asarray(res.x, dtype=float)
        converged = res.status in (1, 2)
        status = _STATUS.get(int(res.status), f"status {res.status}")
        if converged and np.all(np.isfinite(x)):
            # the active set guessed at a few distances from the bounds; the
            # verified candidate of lowest objective wins
            best = None
            for tol in self.polish_tol * np.array([10.0, 1.0, 0.1, 0.01]):
                xp = _polish(H, g, C, l, u, x, tol)
                if xp is not None and (best is None or _f(H, g, xp) < _f(H, g, best)):
                    best = xp
            if best is not None:
                x, status = best, status + ", polished"
        elapsed = time.perf_counter() - t0
        Cx = C @ x if C.shape[0] else np.zeros(0)
        violation = max(float(np.max(Cx - u, initial=0.0)), float(np.max(l - Cx, initial=0.0)))
        ok = converged and bool(np.all(np.isfinite(x))) and violation <= self.feasibility_tol
        if converged and not ok:
            status += f", but infeasible by {violation:.1e}"
        return QpResult(x=x if ok else None, success=ok, status=status,
                        iterations=int(getattr(res, "nit", 0)), solve_time=elapsed)


def _f(H: np.ndarray, g: np.ndarray, x: np.ndarray) -> float:
    return float(0.5 * x @ H @ x + g @ x)


def _polish(H: np.ndarray, g: np.ndarray, C: np.ndarray, l: np.ndarray, u: np.ndarray,
            x: np.ndarray, tol: float) -> np.ndarray | None:
    """The exact optimum on the face the interior point is near, or None.

    The interior-point iterate stops ~1e-6 inside the active bounds. The rows
    within ``tol`` of a bound are taken as active and the equality-constrained
    QP on them is solved exactly (KKT system, least squares). The result is
    kept only when it verifies: feasible to 1e-10, multipliers of the right
    sign (≥ 0 on upper rows, ≤ 0 on lower rows, 1e-9 slack), and an objective
    no higher than the iterate's. Otherwise None (the iterate stands).
    """
    Cx = C @ x
    upper = np.isfinite(u) & (u - Cx <= tol)
    lower = np.isfinite(l) & (Cx - l <= tol) & ~upper
    rows = upper | lower
    A = C[rows]
    b = np.where(upper, u, l)[rows]
    n, k = H.shape[0], A.shape[0]
    K = np.block([[H, A.T], [A, np.zeros((k, k))]])
    sol = np.linalg.lstsq(K, np.concatenate([-g, b]), rcond=None)[0]
    xp, mu = sol[:n], sol[n:]
    Cp = C @ xp
    feasible = np.all(Cp <= u + 1e-10) and np.all(Cp >= l - 1e-10)
    signs = np.all(np.where(upper[rows], mu >= -1e-9, mu <= 1e-9)) if k else True
    better = _f(H, g, xp) <= _f(H, g, x) + 1e-12
    return xp if (feasible and signs and better and np.all(np.isfinite(xp))) else None


__all__ = ["TrustConstrBackend"]
