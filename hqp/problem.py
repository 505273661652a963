"""Matrix-level problem and result types shared by every scheme.

A step is a list of :class:`LevelProblem` (one per priority level, highest
first). Each asks for ``J δq = δX`` (equality rows) or
``lower ≤ J δq − δX ≤ upper`` (inequality rows). A scheme returns a
:class:`StepResult`: the joint displacement ``δq`` and one
:class:`LevelReport` per level.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hqp.errors import BoundsError, InvalidInputError, NonFiniteError, ShapeError
from hqp.filtering import NO_FILTER, Filter


@dataclass
class LevelProblem:
    """One priority level as matrices.

    Attributes:
        J: Jacobian (m, nv) [task units per rad].
        dx: Desired task displacement δX (m,).
        filter: Singular-value filter applied to this level's projected
            Jacobian.
        lower: For inequality rows, lower bound of ``J δq − δX`` (m,);
            ``None`` means every row is an equality. Use ``-inf`` for no
            lower bound and ``lower = upper = 0`` for an equality row.
        upper: Upper bound of ``J δq − δX`` (m,), as ``lower``.
        name: A label for reports (task names joined).
    """

    J: np.ndarray
    dx: np.ndarray
    filter: Filter = NO_FILTER
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        self.J = np.atleast_2d(np.asarray(self.J, dtype=float))
        self.dx = np.atleast_1d(np.asarray(self.dx, dtype=float))
        label = f"level {self.name!r}" if self.name else "level"
        if self.J.ndim != 2:
            raise ShapeError(f"{label}: J must be 2-D (m, nv), got shape {self.J.shape}")
        m = self.J.shape[0]
        if self.dx.shape != (m,):
            raise ShapeError(f"{label}: dx has shape {self.dx.shape} but J has {m} rows; "
                             f"expected dx of shape ({m},)")
        if not np.all(np.isfinite(self.J)):
            raise NonFiniteError(f"{label}: J has non-finite entries")
        if not np.all(np.isfinite(self.dx)):
            raise NonFiniteError(f"{label}: dx has non-finite entries "
                                 f"{np.flatnonzero(~np.isfinite(self.dx)).tolist()}")
        if not isinstance(self.filter, Filter):
            raise InvalidInputError(f"{label}: filter must be an hqp.Filter, "
                                    f"got {type(self.filter).__name__}")
        if self.lower is None and self.upper is None:
            return
        lo = np.zeros(m) if self.lower is None else np.asarray(self.lower, dtype=float)
        hi = np.zeros(m) if self.upper is None else np.asarray(self.upper, dtype=float)
        for nm, arr in (("lower", lo), ("upper", hi)):
            if arr.shape != (m,):
                raise ShapeError(f"{label}: {nm} has shape {arr.shape}, expected ({m},)")
            if np.any(np.isnan(arr)):
                raise NonFiniteError(f"{label}: {nm} holds NaN; use -inf/+inf for no bound")
        if np.any(lo > hi):
            rows = np.flatnonzero(lo > hi).tolist()
            raise BoundsError(f"{label}: lower > upper at rows {rows} "
                              f"(lower={lo[rows]}, upper={hi[rows]}); swap or fix them")
        self.lower, self.upper = lo, hi

    @classmethod
    def trusted(cls, J: np.ndarray, dx: np.ndarray, filter: Filter, lower=None, upper=None,
                name: str = "") -> LevelProblem:
        """Build without validation, for schemes that have checked the arrays.

        The step loop checks finiteness once per level on the stacked arrays
        (see :meth:`hqp.Scheme.build_levels`); this skips the per-field checks.
        """
        obj = cls.__new__(cls)
        obj.J, obj.dx, obj.filter, obj.lower, obj.upper, obj.name = (
            J, dx, filter, lower, upper, name)
        return obj

    @property
    def dim(self) -> int:
        """Number of rows m."""
        return self.J.shape[0]

    @property
    def equality_rows(self) -> np.ndarray:
        """Boolean mask (m,) of rows that are equalities."""
        if self.lower is None:
            return np.ones(self.dim, dtype=bool)
        return (self.lower == 0.0) & (self.upper == 0.0)

    @property
    def is_equality(self) -> bool:
        """True when every row is an equality."""
        return self.lower is None or bool(np.all(self.equality_rows))


class StackedLevels(tuple):
    """The levels of one step (a tuple of :class:`LevelProblem`), stacked.

    The levels' J and δX are consecutive row blocks of ``J`` and ``dx``, as
    :meth:`hqp.Scheme.build_levels` builds them: the compiled cascade reads
    the stacked arrays and ``spec`` directly. A tuple, so that the levels
    cannot be replaced behind those arrays; treat the arrays as read-only.

    Args:
        J: Every level's rows stacked (m, nv).
        dx: Every level's δX stacked (m,).
        levels: The levels, whose arrays are those blocks, in order.
        spec: ``(spec, p_max)`` of :func:`hqp.kernel.level_spec` for these
            levels' filters, or None (a custom profile: no compiled path).

    Attributes:
        equality: True when no level has inequality rows.
    """

    J: np.ndarray
    dx: np.ndarray
    spec: tuple | None
    equality: bool

    def __new__(cls, J: np.ndarray, dx: np.ndarray, levels=(), spec: tuple | None = None,
                equality: bool | None = None):
        """Build from the stacked arrays and the levels (see the class doc).

        ``equality`` may be given by a caller that knows it (else computed).
        """
        obj = super().__new__(cls, levels)
        obj.J, obj.dx, obj.spec = J, dx, spec
        obj.equality = (all(lv.lower is None for lv in obj) if equality is None
                        else bool(equality))
        return obj


@dataclass
class LevelReport:
    """What happened at one priority level during a step.

    Attributes:
        name: The level's label (its task names joined by ``+``).
        dim: Number of task rows m.
        residual: ``‖J δq − δX‖`` over equality rows, plus the distance of
            inequality rows to their bounds [task units].
        singular_values: Singular values of the level's Jacobian projected
            into the null space of the levels above, in the W metric,
            descending (min(m, r),).
        rank: Number of singular values above the rank tolerance.
        damping: α² applied to each singular value (same shape).
        threshold: The filter threshold ε used.
        active_bounds: Joint names whose step bound is active (hqp only).
        status: ``"analytic"``, ``"unconstrained"`` (QP skipped, the
            unconstrained optimum was feasible), or the QP solver's status.
        iterations: QP iterations (0 when no QP ran).
        solve_time: QP solve time [s] (0 when no QP ran).
        qp_skipped: True when no QP was needed at this level.
    """

    # The step loop builds reports positionally: keep this order.
    name: str
    dim: int
    residual: float
    singular_values: np.ndarray
    rank: int
    damping: np.ndarray
    threshold: float = 0.0
    active_bounds: tuple[str, ...] = ()
    status: str = "analytic"
    iterations: int = 0
    solve_time: float = 0.0
    qp_skipped: bool = True

    @property
    def sigma_min(self) -> float:
        """Smallest singular value (0 for an empty level)."""
        return float(self.singular_values[-1]) if self.singular_values.size else 0.0

    @property
    def filtered(self) -> bool:
        """True when any singular value was damped."""
        return bool(np.any(self.damping > 0))


@dataclass
class StepResult:
    """The outcome of one scheme step.

    Attributes:
        dq: Joint displacement δq (nv,) [rad]; always finite.
        levels: One report per priority level, highest priority first.
        scheme: Name of the scheme that produced it.
        extras: Scheme-specific diagnostics (e.g. the bounds used by hqp).
    """

    dq: np.ndarray
    levels: list[LevelReport]
    scheme: str = ""
    extras: dict = field(default_factory=dict)

    def summary(self) -> str:
        """A per-level text report (one line per level)."""
        lines = [f"{self.scheme} step: |dq| = {np.linalg.norm(self.dq):.3e} rad"]
        for i, lv in enumerate(self.levels, start=1):
            sv = ", ".join(f"{s:.3g}" for s in lv.singular_values)
            extra = ""
            if lv.active_bounds:
                extra += f", active bounds: {', '.join(lv.active_bounds)}"
            if not lv.qp_skipped:
                extra += f", QP {lv.status} in {lv.iterations} it"
            lines.append(
                f"  {i}. {lv.name:<28s} residual {lv.residual:.3e}  rank {lv.rank}/{lv.dim}  "
                f"sigma [{sv}]  damping max {lv.damping.max(initial=0.0):.2e}{extra}"
            )
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()


def check_levels(levels: list[LevelProblem], nv: int | None = None) -> int:
    """Validate a list of levels and return nv.

    Raises:
        InvalidInputError: No level, or a level that is not a LevelProblem.
        ShapeError: Levels with different numbers of columns, or not nv.
    """
    if not levels:
        raise InvalidInputError("no level given; pass a list of hqp.LevelProblem")
    for i, lv in enumerate(levels, start=1):
        if not isinstance(lv, LevelProblem):
            raise InvalidInputError(
                f"level {i} is a {type(lv).__name__}, expected hqp.LevelProblem(J, dx, ...)"
            )
    cols = {lv.J.shape[1] for lv in levels}
    if len(cols) != 1:
        raise ShapeError(f"levels have Jacobians with different column counts {sorted(cols)}; "
                         "every J must have nv columns")
    n = cols.pop()
    if nv is not None and n != nv:
        raise ShapeError(f"Jacobians have {n} columns, expected nv = {nv}")
    return n


def check_bounds(lower, upper, n: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Validate step bounds ``lower ≤ δq ≤ upper`` (either may be None)."""
    if lower is None and upper is None:
        return None, None
    lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
    hi = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=float)
    for nm, arr in (("lower", lo), ("upper", hi)):
        if arr.shape != (n,):
            raise ShapeError(f"step bound {nm} has shape {arr.shape}, expected ({n},)")
        if np.any(np.isnan(arr)):
            raise NonFiniteError(f"step bound {nm} holds NaN; use -inf/+inf for no bound")
    if np.any(lo > hi):
        idx = np.flatnonzero(lo > hi).tolist()
        raise BoundsError(f"step bounds have lower > upper at joints {idx} "
                          f"(lower={lo[idx]}, upper={hi[idx]})")
    return lo, hi
