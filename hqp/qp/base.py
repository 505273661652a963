"""The QP back-end interface: :class:`QpBackend` and :class:`QpResult`.

Every back-end solves the dense problem::

    minimise ½ xᵀ H x + gᵀ x   subject to   l ≤ C x ≤ u

(rows with ``l = −inf`` or ``u = +inf`` are one-sided). Names:
``"daqp"`` (DAQP called directly; the hqp scheme's default,
:data:`hqp.schemes.hqp.DEFAULT_BACKEND`), ``"proxsuite"`` (warm-started) and
``"qpsolvers:<solver>"`` for any
solver that qpsolvers finds installed (``qpsolvers.available_solvers``).

This module imports no implementation: the back-ends import it, and the
registry (:mod:`hqp.plugins`, entry-point group ``hqp.backends``) finds them.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np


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
    """A dense QP solver. Subclasses implement :meth:`solve`.

    A back-end registers under the entry-point group ``hqp.backends`` (or with
    ``hqp.plugins.register("backend", name, cls)``); ``hqp.make_backend(name)`` then calls the
    class with no argument. A *family* of back-ends (one class, many solvers,
    as ``"qpsolvers:<solver>"``) overrides :meth:`variants`; the class is then
    called with the part of the name after the colon.
    """

    name: str = ""

    @classmethod
    def variants(cls) -> list[str] | None:
        """The solver names of a family (``"<family>:<variant>"``), or None.

        None (the default) for a single back-end. A family returns the
        variants usable here (installed), e.g. qpsolvers' available solvers.
        """
        return None

    @abc.abstractmethod
    def solve(self, H: np.ndarray, g: np.ndarray, C: np.ndarray, l: np.ndarray,
              u: np.ndarray, x0: np.ndarray | None = None) -> QpResult:
        """Solve the QP; ``x0`` is a warm start (may be ignored)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"
