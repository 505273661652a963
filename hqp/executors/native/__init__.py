"""The native executor: a step's cascade in C++ (``src/``, Eigen), compiled at install.

One call per step, with the GIL released; no JIT at run time. The hqp
cascade is the reference executor's exact lexicographic mathematics
(:mod:`hqp.executors.reference.lexicographic`), the stack the corrected
algorithm 6, both written again in C++ (they share no code with either
Python executor, so the equivalence tests check one against the other).
Every tolerance comes from :mod:`hqp.executors.constants`. Each level's QP
starts from the working set it ended with in the previous step
(:class:`NativeWarmStart`, a step's ``result.warm``), kept only where it meets
the QP's KKT conditions, so the warm step is the cold one wherever the
level's optimum is unique. :func:`solve_hqp_batch` steps many independent
problems in one call across threads, each bit for bit as alone. The same
module ``_core`` holds the step bounds (:func:`hqp.limits.step_bounds`).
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
