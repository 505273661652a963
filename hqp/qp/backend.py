"""The QP back-end interface and the back-end registry.

Every back-end solves the dense problem::

    minimise ½ xᵀ H x + gᵀ x   subject to   l ≤ C x ≤ u

(rows with ``l = −inf`` or ``u = +inf`` are one-sided). Names:
``"proxsuite"`` (default, warm-started), ``"daqp"`` (DAQP called directly) and
``"qpsolvers:<solver>"`` for any
solver that qpsolvers finds installed (``qpsolvers.available_solvers``).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from hqp.errors import BackendNotFound


@dataclass
class QpResult:
    """A back-end's answer.

    Attributes:
        x: The primal solution (n,), or None when the solver found none.
        success: True when the solver reports an optimal solution.
        status: The solver's own status text.
        iterations: Solver iterations (0 where the solver does not say).
        solve_time: Wall time of the solve [s].
    """

    x: np.ndarray | None
    success: bool
    status: str
    iterations: int = 0
    solve_time: float = 0.0


class QpBackend(abc.ABC):
    """A dense QP solver. Subclasses implement :meth:`solve`."""

    name: str = ""

    @abc.abstractmethod
    def solve(self, H: np.ndarray, g: np.ndarray, C: np.ndarray, l: np.ndarray,
              u: np.ndarray, x0: np.ndarray | None = None) -> QpResult:
        """Solve the QP; ``x0`` is a warm start (may be ignored)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


def available_backends() -> list[str]:
    """Every back-end name usable here: proxsuite and qpsolvers' installed solvers."""
    names = []
    try:
        import proxsuite  # noqa: F401

        names.append("proxsuite")
    except ImportError:
        pass
    try:
        import daqp  # noqa: F401

        names.append("daqp")
    except ImportError:
        pass
    try:
        import qpsolvers

        names += [f"qpsolvers:{s}" for s in qpsolvers.available_solvers]
    except ImportError:
        pass
    return names


def make_backend(name: str | QpBackend = "proxsuite") -> QpBackend:
    """Build a back-end by name (or return a :class:`QpBackend` as is).

    Raises:
        BackendNotFound: The name is not installed; the message lists what
            is, and how to install more.
    """
    if isinstance(name, QpBackend):
        return name
    hint = ("install a solver with e.g. `pip install qpsolvers[open_source_solvers]` or "
            "`pip install daqp`; names are 'proxsuite' or 'qpsolvers:<solver>'")
    available = available_backends()
    if not isinstance(name, str) or name not in available:
        raise BackendNotFound(str(name), available, hint=hint)
    if name == "proxsuite":
        from hqp.qp.proxsuite_ import ProxsuiteBackend

        return ProxsuiteBackend()
    if name == "daqp":
        from hqp.qp.daqp_ import DaqpBackend

        return DaqpBackend()
    from hqp.qp.qpsolvers_ import QpsolversBackend

    return QpsolversBackend(name.split(":", 1)[1])
