"""DAQP (dual active-set, Arnström et al. 2022) called directly: ``"daqp"``.

qpsolvers can reach DAQP too (``"qpsolvers:daqp"``), through a conversion of
two-sided rows into ``G x ≤ h`` pairs. DAQP takes ``l ≤ C x ≤ u`` natively, so
the direct call skips that and the wrapper's overhead: on the cascade's
20-variable QPs it solves in about 20 µs, against ~160 µs for proxsuite.
"""

from __future__ import annotations

import time
from ctypes import c_int

import daqp
import numpy as np

from hqp.qp.base import QpBackend, QpResult

_BIG = 1e30  # DAQP's "no bound"

# DAQP exit flags (https://darnstrom.github.io/daqp/parameters): > 0 is success.
_EXITFLAGS = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling",
              -3: "unbounded", -4: "iteration limit", -5: "non-convex", -6: "initial point"}


class DaqpBackend(QpBackend):
    """DAQP with the tolerances the cascade needs.

    Args:
        primal_tol: Primal feasibility tolerance (DAQP's default 1e-6 leaves the
            bounds by more than the cascade clips).
        iter_limit: Iteration budget (deterministic): an exhausted budget is a
            failure (status "iteration limit"), handled by the cascade's
            fallback chain.
        time_limit: Wall-time budget of one solve [s], the last guard (reached
            only by a problem that would otherwise run far beyond the
            iteration budget's time).
        **settings: Further DAQP settings (``eps_prox``, ...).
    """

    name = "daqp"

    def __init__(self, primal_tol: float = 1e-10, iter_limit: int = 2000,
                 time_limit: float = 1.0, **settings):
        self.settings = {"primal_tol": primal_tol, "iter_limit": int(iter_limit),
                         "time_limit": float(time_limit), **settings}

    def solve(self, H, g, C, l, u, x0=None) -> QpResult:
        """Solve ``min ½xᵀHx + gᵀx, l ≤ Cx ≤ u`` (see :class:`QpBackend`)."""
        sense = np.zeros(C.shape[0], dtype=c_int)
        upper = np.minimum(u, _BIG)
        lower = np.maximum(l, -_BIG)
        start = time.perf_counter()
        x, _, exitflag, info = daqp.solve(np.ascontiguousarray(H), np.asarray(g, float),
                                          np.ascontiguousarray(C), upper, lower, sense,
                                          **self.settings)
        elapsed = time.perf_counter() - start
        ok = exitflag > 0 and x is not None and bool(np.all(np.isfinite(x)))
        return QpResult(x=np.asarray(x) if ok else None, success=ok,
                        status=_EXITFLAGS.get(int(exitflag), f"exitflag {exitflag}"),
                        iterations=int(info.get("iterations", 0)), solve_time=elapsed)
