"""The work one hqp step may do at most: KKT systems and QP back-end calls.

Every loop of the step has a cap (``hqp.executors.constants``); this module
adds them up, so that a step-level budget (a time or work limit around
:meth:`hqp.Scheme.step`, which may re-solve the step for its linearity check)
can rely on a bound known before the step runs. The bound is loose (every loop
at its cap, every fallback taken) but finite and cheap to compute.

Per level, in ``n`` joints with ``c`` rows in its QP (box, carried rows, its
own inequality rows):

* native cascade: one exact active-set QP per level, capped at
  ``EXACT_ITERATIONS_PER_ROW × (c + v) + 100`` KKT systems, with ``c ≤ n + 2 m``
  rows (the box, the carried inequality rows, the level's own) and ``v ≤ n + m``
  variables (the free directions and the level's slacks), ``m`` the inequality
  rows of the stack;
* QP back-end path (when the cascade does not settle a level): the same
  active-set attempts, then one call per back-end of the fallback chain, the
  polish (``max(ACTIVE_SET_ITERATIONS, 6) + 4``, then
  ``POLISH_ITERATIONS_PER_ROW × c``), up to ``PROXIMAL_ITERATIONS`` proximal
  polishes, and for a level with inequality rows the least-norm point (two
  active sets of ``POLISH_ITERATIONS_PER_ROW × 2c`` each, its rows doubled at
  most by the fixed coordinates). The implicit-equality search solves at most
  ``c`` non-negative least-squares problems of ``NNLS_ITERATIONS_PER_ROW × c``
  iterations each (not KKT systems of the active set; counted apart).

The regularisation level counts as one more level.
"""

from __future__ import annotations

from typing import NamedTuple

from hqp.executors.constants import (
    ACTIVE_SET_ITERATIONS,
    EXACT_ITERATIONS_PER_ROW,
    NNLS_ITERATIONS_PER_ROW,
    POLISH_ITERATIONS_PER_ROW,
    PROXIMAL_ITERATIONS,
    TIE_BREAK,
)


class StepWork(NamedTuple):
    """Upper bounds of the work of one solve of a step.

    Attributes:
        kkt_systems: Linear (KKT) systems of the active-set methods.
        backend_calls: Calls to QP back-ends (each within its own iteration
            budget, e.g. daqp ``iter_limit``, proxsuite ``max_iter``).
        nnls_iterations: Iterations of the implicit-equality search.
    """

    kkt_systems: int
    backend_calls: int
    nnls_iterations: int


def step_work_bound(nv: int, levels: int, inequality_rows: int = 0,
                    backends: int = 2, null_damping: float = 1e-3) -> StepWork:
    """The most work one :func:`hqp.schemes.hqp.solve_hqp` call may do.

    Args:
        nv: Number of joints n.
        levels: Number of levels k.
        inequality_rows: Inequality rows over all levels (carried down).
        backends: Length of the fallback chain (``len(HqpScheme.backends)``).
        null_damping: μ of the scheme (below ``TIE_BREAK`` the proximal
            iterations run).

    Returns:
        The bound, for one solve; a step whose linearity check re-solves it
        ``s`` times does at most ``s + 1`` times this.
    """
    k = int(levels)
    a = ACTIVE_SET_ITERATIONS
    proximal = null_damping < TIE_BREAK or inequality_rows > 0
    kkt = 0
    for _ in range(k + 1):
        rows, variables = nv + 2 * inequality_rows, nv + inequality_rows
        native = EXACT_ITERATIONS_PER_ROW * (rows + variables) + 100
        c = nv + 2 * inequality_rows  # box, carried rows, the level's own (u, w) rows
        polish = (max(a, 6) + 4) + POLISH_ITERATIONS_PER_ROW * c
        backend = a + (a + 6 * c) + polish
        if proximal:
            backend += PROXIMAL_ITERATIONS * polish
        if inequality_rows:
            backend += 2 * POLISH_ITERATIONS_PER_ROW * 2 * c
        kkt += native + backend
    c = nv + inequality_rows
    return StepWork(kkt_systems=kkt, backend_calls=backends * (k + 1),
                    nnls_iterations=(k + 1) * c * NNLS_ITERATIONS_PER_ROW * c)
