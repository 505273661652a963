"""The compiled executor: a step's cascade in numba-compiled code.

:func:`compile` loads the machine code (or, the first time after install,
compiles and caches it); this function and the first scheme built with ``executor="compiled"`` call
it, so that no control step pays for it.
"""

from __future__ import annotations

import functools
import sys
import time

import numpy as np

from hqp.executors.compiled import active_set, cascade, svd
from hqp.executors.constants import ACTIVE_SET_ITERATIONS, ACTIVE_SET_TOLERANCE
from hqp.filtering import Filter


def _dispatchers():
    for module in (cascade, active_set, svd):
        for value in vars(module).values():
            if hasattr(value, "stats") and hasattr(value, "py_func"):
                yield value


@functools.cache
def compile() -> float:  # noqa: A001 - the public name says what it does
    """Load (or compile, once per install) every compiled kernel of the step.

    Prints one line to stderr when numba had to compile (about 10 s, once per
    install: the machine code is cached beside the sources).

    Returns:
        The wall time it took [s].
    """
    start = time.perf_counter()
    n = 3
    J = np.eye(2, n)
    spec, pm = cascade.level_spec([_FILTER, _FILTER], [1, 1], n)
    lb, ub = np.full(n, -0.1), np.full(n, 0.1)
    for S, z, lo, hi in ((np.eye(n), np.ones(n), lb, ub), (None, None, lb, ub),
                         (None, None, None, None), (np.eye(n), np.ones(n), None, None)):
        cascade.run_cascade(J, np.ones(2), spec, pm, S, S, z, lo, hi, lo is not None, 0.0,
                            np.zeros((3, n), dtype=np.int8), ACTIVE_SET_ITERATIONS)
        cascade.run_cascade(J, np.ones(2), spec, pm, S, S, z, lo, hi, lo is not None, 1e-3,
                            None, ACTIVE_SET_ITERATIONS)
    svd.thin_svd(np.eye(12))
    W = np.zeros(n, dtype=np.int8)
    active_set.initial_working_set(lb, ub, np.ones(n, dtype=np.bool_), W, W)
    active_set.initial_working_set(lb, ub, np.ones(n, dtype=np.bool_),
                                   np.zeros(0, dtype=np.int8), W)
    active_set.active_sides(np.zeros(n), lb, ub, W)
    active_set.active_set_qp(np.eye(n), np.ones(n), np.eye(n), lb, ub, W,
                             ACTIVE_SET_ITERATIONS, ACTIVE_SET_TOLERANCE)
    active_set.primal_active_set_qp(np.eye(n), np.ones(n), np.eye(n), lb, ub, np.zeros(n), W,
                                    ACTIVE_SET_ITERATIONS, ACTIVE_SET_TOLERANCE)
    elapsed = time.perf_counter() - start
    if any(sum(d.stats.cache_misses.values()) for d in _dispatchers()):
        print(f"hqp: compiled the step kernels in {elapsed:.1f} s (numba; once per install, "
              "cached beside the sources)", file=sys.stderr)
    return elapsed


_FILTER = Filter(0.1, 0.1)
