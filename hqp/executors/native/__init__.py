"""The native executor: a step's cascade in C++ (``src/``, Eigen), compiled at install.

One call per step, with the GIL released; no JIT at run time. The hqp
cascade is the reference executor's exact lexicographic mathematics
(:mod:`hqp.executors.reference.lexicographic`), the stack the corrected
algorithm 6, both written again in C++ (they share no code with either
Python executor, so the equivalence tests check one against the other).
Every tolerance comes from :mod:`hqp.executors.constants`.
:func:`solve_hqp_batch` steps many independent problems in one call across
threads, each bit for bit as alone.
"""

from __future__ import annotations

from hqp.executors.native.run import (
    NO_WARM_START,
    NativeWarmStart,
    solve_hqp,
    solve_hqp_batch,
    solve_stack,
)

__all__ = ["NO_WARM_START", "NativeWarmStart", "solve_hqp", "solve_hqp_batch", "solve_stack"]
