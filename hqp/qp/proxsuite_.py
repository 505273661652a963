"""proxsuite (ProxQP, dense) back-end."""

from __future__ import annotations

import time

import numpy as np
import proxsuite

from hqp.qp.base import QpBackend, QpResult

_SOLVED = {
    proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED,
}
_CLOSEST = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE


class ProxsuiteBackend(QpBackend):
    """Dense ProxQP, warm-started from ``x0``.

    Every solve builds its own solver object (≈ 60 µs of a 20-variable
    solve): a cached object reused through ``update`` carries its proximal
    parameters and factorisation from one problem to the next, so that the
    same QP could end differently depending on which QPs the process solved
    before it (and changing settings after ``init`` then ``update`` +
    ``solve`` crashes proxsuite 0.8.0 with a segmentation fault).

    Args:
        eps_abs: Absolute primal/dual tolerance.
        max_iter: Iteration budget of one solve (deterministic; proxsuite has
            no wall-time limit): an exhausted budget is a failure (status
            ``PROXQP_MAX_ITER_REACHED``), handled by the cascade's fallback
            chain.
    """

    name = "proxsuite"

    def __init__(self, eps_abs: float = 1e-9, max_iter: int = 10_000):
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)

    def __getstate__(self) -> dict:
        """Pickle state: the settings, without the solver objects (rebuilt on use).

        A copy or an unpickled back-end starts with no solver object and
        creates its own at the first problem of each size, so no proxsuite
        object is ever shared or carried between processes.
        """
        state = self.__dict__.copy()
        state["_solvers"] = {}
        state.pop("_hqp_use_guard", None)
        return state

    def solve(self, H, g, C, l, u, x0=None) -> QpResult:
        """Solve ``min ½xᵀHx + gᵀx, l ≤ Cx ≤ u`` (see :class:`QpBackend`).

        A warm start is a hint: when the warm-started solve fails, the same
        problem is solved once more from a cold start (proxsuite 0.8 can stall
        at MAX_ITER from a previous step's point), and the status says so.
        """
        result = self._solve_once(H, g, C, l, u, x0)
        if x0 is not None and not result.success:
            cold = self._solve_once(H, g, C, l, u, None)
            cold.status = f"{cold.status} (cold restart after warm start: {result.status})"
            cold.iterations += result.iterations
            cold.solve_time += result.solve_time
            return cold
        return result

    def _new_solver(self, n: int, n_in: int, warm: bool) -> proxsuite.proxqp.dense.QP:
        """A solver object with every setting fixed (before its ``init``)."""
        qp = proxsuite.proxqp.dense.QP(n, 0, n_in)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.verbose = False
        # The cascade's QPs are feasible by construction; proxsuite's default
        # infeasibility tests misfire on thin feasible sets (docs/decisions.md).
        qp.settings.eps_primal_inf = 1e-12
        qp.settings.eps_dual_inf = 1e-12
        qp.settings.primal_infeasibility_solving = True
        # Stop on the duality gap too: small residuals alone are reached at
        # non-complementary points of near-singular Hessians (docs/decisions.md).
        qp.settings.check_duality_gap = True
        qp.settings.eps_duality_gap_abs = self.eps_abs
        qp.settings.eps_duality_gap_rel = 0.0
        qp.settings.initial_guess = (proxsuite.proxqp.InitialGuess.WARM_START if warm
                                     else proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS)
        return qp

    def _solve_once(self, H, g, C, l, u, x0) -> QpResult:
        n, n_in = H.shape[0], C.shape[0]
        # proxsuite wants finite-ish bounds; it treats ±1e20 as infinite.
        big = 1e20
        l, u = np.clip(l, -big, big), np.clip(u, -big, big)
        qp = self._new_solver(n, n_in, x0 is not None)
        qp.init(H, g, None, None, C, l, u)
        start = time.perf_counter()
        if x0 is not None:
            qp.solve(np.asarray(x0, dtype=float), None, None)
        else:
            qp.solve()
        elapsed = time.perf_counter() - start
        info = qp.results.info
        status = str(info.status).split(".")[-1]
        ok = info.status in _SOLVED
        x = np.array(qp.results.x)
        if not ok and info.status == _CLOSEST and np.all(np.isfinite(x)):
            # proxsuite 0.8 can end a feasible problem so with an optimal
            # iterate: accepted only once primal and dual feasibility verify.
            viol = max(float(np.max(C @ x - u, initial=-np.inf)),
                       float(np.max(l - C @ x, initial=-np.inf)), 0.0)
            loose = max(self.eps_abs * 1e3, 1e-6)
            if viol <= self.eps_abs * 10 and info.dua_res <= loose and \
                    abs(info.duality_gap) <= loose:
                ok, status = True, f"{status} (verified feasible and optimal)"
        return QpResult(x=x if ok else None, success=ok, status=status,
                        iterations=int(info.iter), solve_time=elapsed)
