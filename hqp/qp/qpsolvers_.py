"""Any qpsolvers solver as a back-end (``"qpsolvers:<solver>"``)."""

from __future__ import annotations

import time

import numpy as np
import qpsolvers

from hqp.errors import BackendNotFound
from hqp.qp.base import QpBackend, QpResult

# Tolerances the cascade needs (its QPs are small and often degenerate once
# bounds are active): solver defaults such as daqp's primal_tol 1e-6 leave the
# bounds by more than the clipping tolerance. Quirks as data, per solver.
# Every solver also gets a deterministic iteration budget and, where it has one,
# a wall-time budget as the last guard [s]: an exhausted budget is a failure,
# which the cascade's fallback chain handles.
SOLVER_OPTIONS: dict[str, dict] = {
    "daqp": {"primal_tol": 1e-10, "iter_limit": 2000, "time_limit": 1.0},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 10_000},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "polishing": True, "max_iter": 20_000,
             "time_limit": 1.0},
    "clarabel": {"tol_feas": 1e-10, "tol_gap_abs": 1e-10, "max_iter": 200, "time_limit": 1.0},
    "piqp": {"max_iter": 1000},
    "qpalm": {"max_iter": 10_000, "time_limit": 1.0},
    "highs": {"time_limit": 1.0},
}


class QpsolversBackend(QpBackend):
    """A qpsolvers solver, through ``qpsolvers.solve_problem``.

    Two-sided rows ``l ≤ Cx ≤ u`` become ``G x ≤ h`` rows (infinite sides
    dropped); rows with ``l = u`` become equalities.

    Args:
        solver: A name from ``qpsolvers.available_solvers``.
        **options: Passed to the solver, over the defaults in
            :data:`SOLVER_OPTIONS`.
    """

    @classmethod
    def variants(cls) -> list[str]:
        """The solvers qpsolvers finds installed (``qpsolvers.available_solvers``)."""
        return list(qpsolvers.available_solvers)

    def __init__(self, solver: str, **options):
        if solver not in qpsolvers.available_solvers:
            raise BackendNotFound(f"qpsolvers:{solver}",
                                  [f"qpsolvers:{s}" for s in qpsolvers.available_solvers],
                                  hint="install the solver, e.g. `pip install "
                                       "qpsolvers[open_source_solvers]`")
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self.options = {**SOLVER_OPTIONS.get(solver, {}), **options}

    def solve(self, H, g, C, l, u, x0=None) -> QpResult:
        """Solve the QP (see :class:`QpBackend`)."""
        eq = np.isfinite(l) & np.isfinite(u) & (l == u)
        up = np.isfinite(u) & ~eq
        lo = np.isfinite(l) & ~eq
        G = np.vstack([C[up], -C[lo]])
        h = np.concatenate([u[up], -l[lo]])
        problem = qpsolvers.Problem(
            P=H, q=g,
            G=G if G.shape[0] else None, h=h if h.shape[0] else None,
            A=C[eq] if eq.any() else None, b=l[eq] if eq.any() else None,
        )
        start = time.perf_counter()
        try:
            solution = qpsolvers.solve_problem(problem, solver=self.solver, initvals=x0,
                                               **self.options)
        except Exception as exc:  # solver-specific exceptions: report as a failure
            return QpResult(x=None, success=False, status=f"{type(exc).__name__}: {exc}",
                            solve_time=time.perf_counter() - start)
        elapsed = time.perf_counter() - start
        ok = bool(solution.found) and solution.x is not None and np.all(np.isfinite(solution.x))
        iters = solution.extras.get("iter", 0) if isinstance(solution.extras, dict) else 0
        status = "solved" if ok else "not found"
        return QpResult(x=np.asarray(solution.x) if ok else None, success=ok, status=status,
                        iterations=int(iters) if np.isscalar(iters) else 0, solve_time=elapsed)
