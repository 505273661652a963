"""Movement and Jacobian metrics: LI, DI, singular values, manipulability.

The path metrics are those of the paper's eq. (8):

- linearity index ``LI = D_max / LT``: largest distance from the hand path to
  the straight line between its ends, over the straight length;
- deviation index ``DI = dr_max / DT``: largest distance from the orientation
  path to the SO(3) geodesic arc between its end orientations, over the
  distance between those end orientations.

Both are returned as fractions (0.0416 means 4.16 %). Both are undefined when
the ends coincide, and then NaN is returned rather than dividing by zero.

This module works on plain arrays (a recorded path, a Jacobian), so it does
not depend on any scheme.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from hqp.errors import BoundsError, InvalidInputError, NonFiniteError, ShapeError
from hqp.human.geometry import (
    _as_array,
    _as_rotations,
    _as_vector,
    _require_finite,
    distance_to_geodesic,
    rotation_distance,
)

_REFERENCES = ("line", "segment")


# ----------------------------------------------------------------- validation
def _as_matrix(x: Any, name: str) -> np.ndarray:
    """Validate a finite 2-D array."""
    arr = _as_array(x, name)
    if arr.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D array, got shape {arr.shape}")
    _require_finite(arr, name)
    return arr


def _path_and_ends(
    path: Any, start: Any, end: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate a ``(k, 3)`` position path and its end points (default: its own)."""
    points = _as_array(path, "path")
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] == 0:
        raise ShapeError(
            f"path must have shape (k, 3) with k >= 1 (hand positions [m]), "
            f"got shape {points.shape}"
        )
    _require_finite(points, "path")
    a = points[0] if start is None else _as_vector(start, "start", 3)
    b = points[-1] if end is None else _as_vector(end, "end", 3)
    return points, a, b


def _rotations_and_ends(
    rotations: Any, start: Any, end: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate a ``(k, 3, 3)`` orientation path and its end orientations."""
    stack, batched = _as_rotations(rotations, "rotations")
    if not batched or stack.shape[0] == 0:
        raise ShapeError(
            f"rotations must have shape (k, 3, 3) with k >= 1, got shape "
            f"{np.shape(rotations)}; wrap a single matrix as R[None]"
        )
    R0 = stack[0] if start is None else _as_rotations(start, "start", batch=False)[0][0]
    R1 = stack[-1] if end is None else _as_rotations(end, "end", batch=False)[0][0]
    return stack, R0, R1


# ---------------------------------------------------------------- position path
def _distances_to_reference(
    points: np.ndarray, a: np.ndarray, b: np.ndarray, reference: str
) -> np.ndarray:
    """Distance [m] of each point to the line or segment through a and b."""
    if reference not in _REFERENCES:
        raise InvalidInputError(
            f"unknown reference {reference!r}; expected one of {', '.join(_REFERENCES)}"
        )
    chord = b - a
    length = np.linalg.norm(chord)
    rel = points - a
    if length == 0.0:  # the line degenerates to the point a
        return np.linalg.norm(rel, axis=1)
    u = chord / length
    if reference == "line":
        # ‖rel × u‖ is the perpendicular distance without cancellation.
        return np.linalg.norm(np.cross(rel, u), axis=1)
    along = np.clip(rel @ u, 0.0, length)
    return np.linalg.norm(rel - along[:, None] * u, axis=1)


def max_position_deviation(
    path: Any, start: Any = None, end: Any = None, reference: str = "line"
) -> float:
    """Largest distance D_max from a position path to its straight reference.

    Args:
        path: Hand positions [m], shape ``(k, 3)``.
        start: Start point [m], shape ``(3,)``; default ``path[0]``.
        end: End point [m], shape ``(3,)``; default ``path[-1]``.
        reference: ``"line"``, the infinite line through the ends (the
            paper's reading), or ``"segment"``, the segment between them. They
            differ only where the path overshoots an end.

    Returns:
        D_max [m]. If start == end the reference is that point.
    """
    points, a, b = _path_and_ends(path, start, end)
    return float(np.max(_distances_to_reference(points, a, b, reference)))


def linearity_index(
    path: Any,
    start: Any = None,
    end: Any = None,
    reference: str = "line",
    tol: float = 1e-12,
) -> float:
    """Linearity index LI = D_max / LT of a hand path (paper eq. 8).

    Args:
        path: Hand positions [m], shape ``(k, 3)``.
        start: Start point [m], shape ``(3,)``; default ``path[0]``.
        end: End point [m], shape ``(3,)``; default ``path[-1]``.
        reference: ``"line"`` (perpendicular distance to the infinite line
            through the ends, the default) or ``"segment"``.
        tol: Straight lengths LT <= tol [m] count as zero.

    Returns:
        LI as a fraction (0.0416 = 4.16 %). NaN when LT <= tol: the index is
        undefined for a movement that ends where it started.
    """
    points, a, b = _path_and_ends(path, start, end)
    length = float(np.linalg.norm(b - a))
    d_max = float(np.max(_distances_to_reference(points, a, b, reference)))
    return d_max / length if length > tol else float("nan")


# ------------------------------------------------------------- orientation path
def max_orientation_deviation(
    rotations: Any, start: Any = None, end: Any = None, metric: str = "angle"
) -> float:
    """Largest distance dr_max from an orientation path to the geodesic arc.

    Args:
        rotations: Orientation path, shape ``(k, 3, 3)``.
        start: Start orientation ``(3, 3)``; default ``rotations[0]``.
        end: End orientation ``(3, 3)``; default ``rotations[-1]``.
        metric: ``"angle"`` [rad], ``"frobenius"`` (√2·angle) or
            ``"nuclear"`` (2·angle); see :func:`hqp.human.geometry.rotation_distance`.

    Returns:
        dr_max in the chosen metric. If start == end, the largest distance
        to that orientation.
    """
    stack, R0, R1 = _rotations_and_ends(rotations, start, end)
    return float(np.max(distance_to_geodesic(stack, R0, R1, metric=metric)))


def deviation_index(
    rotations: Any,
    start: Any = None,
    end: Any = None,
    metric: str = "angle",
    tol: float = 1e-9,
) -> float:
    """Deviation index DI = dr_max / DT of an orientation path (paper eq. 8).

    dr_max is the largest distance from the path to the geodesic arc between
    the end orientations (closed form, :func:`hqp.human.geometry.distance_to_geodesic`)
    and DT the distance between the ends. Both use the same ``metric``, so
    the choice cancels: "angle", "frobenius" and "nuclear" give the same DI.

    Args:
        rotations: Orientation path, shape ``(k, 3, 3)``.
        start: Start orientation ``(3, 3)``; default ``rotations[0]``.
        end: End orientation ``(3, 3)``; default ``rotations[-1]``.
        metric: ``"angle"``, ``"frobenius"`` or ``"nuclear"``.
        tol: DT <= tol (in the units of ``metric``) counts as zero.

    Returns:
        DI as a fraction. NaN when the end orientations coincide (DT <= tol):
        DI is undefined there (the paper's E→B and F→C moves). Use
        :func:`max_orientation_deviation` for the absolute deviation then.
    """
    stack, R0, R1 = _rotations_and_ends(rotations, start, end)
    dt = rotation_distance(R0, R1, metric)
    if dt <= tol:
        return float("nan")
    dr_max = float(np.max(distance_to_geodesic(stack, R0, R1, metric=metric)))
    return dr_max / dt


@dataclass(frozen=True)
class PathDeviation:
    """How far a hand movement strays from its straight / geodesic reference.

    Attributes:
        li: Linearity index D_max / LT (fraction; NaN if LT = 0).
        di: Deviation index dr_max / DT (fraction; NaN if DT = 0).
        d_max: Largest distance to the straight reference [m].
        length: Straight-line length LT between the end points [m].
        dr_max: Largest angle to the geodesic arc [rad].
        angle: Rotation angle DT between the end orientations [rad].
    """

    li: float
    di: float
    d_max: float
    length: float
    dr_max: float
    angle: float


def path_deviation(
    positions: Any, rotations: Any, reference: str = "line", tol: float = 1e-9
) -> PathDeviation:
    """LI and DI of one movement together with their absolute parts.

    The end points and end orientations are the first and last samples.
    Angles use the rotation-angle metric [rad].

    Args:
        positions: Hand positions [m], shape ``(k, 3)``.
        rotations: Hand orientations, shape ``(k', 3, 3)`` (usually k' = k).
        reference: ``"line"`` or ``"segment"``, see :func:`linearity_index`.
        tol: Lengths [m] and angles [rad] at or below this count as zero.

    Returns:
        A :class:`PathDeviation`.
    """
    points, a, b = _path_and_ends(positions, None, None)
    stack, R0, R1 = _rotations_and_ends(rotations, None, None)
    length = float(np.linalg.norm(b - a))
    d_max = float(np.max(_distances_to_reference(points, a, b, reference)))
    angle = rotation_distance(R0, R1, "angle")
    dr_max = float(np.max(distance_to_geodesic(stack, R0, R1)))
    return PathDeviation(
        li=d_max / length if length > tol else float("nan"),
        di=dr_max / angle if angle > tol else float("nan"),
        d_max=d_max,
        length=length,
        dr_max=dr_max,
        angle=angle,
    )


# ------------------------------------------------------------ singular values
def _cholesky_factor(W: Any, n: int) -> np.ndarray:
    """Lower Cholesky factor L of an SPD ``(n, n)`` metric, W = L Lᵀ."""
    metric = _as_matrix(W, "W")
    if metric.shape != (n, n):
        raise ShapeError(
            f"W must have shape ({n}, {n}) to match J's {n} columns, got {metric.shape}"
        )
    asym = float(np.max(np.abs(metric - metric.T))) if n else 0.0
    if asym > 1e-10 * max(1.0, float(np.max(np.abs(metric)))):
        raise InvalidInputError(
            f"W must be symmetric, got max |W - Wᵀ| = {asym:.3g}; pass (W + W.T) / 2"
        )
    try:
        return np.linalg.cholesky(0.5 * (metric + metric.T))
    except np.linalg.LinAlgError as exc:
        smallest = float(np.linalg.eigvalsh(metric).min())
        raise InvalidInputError(
            f"W must be positive definite, got smallest eigenvalue {smallest:.3g}; "
            "use a metric with strictly positive weights (e.g. add a small multiple of I)"
        ) from exc


def singular_values(J: Any, W: Any = None) -> np.ndarray:
    """Singular values of a Jacobian, optionally in a joint-space metric W.

    With W = L Lᵀ (Cholesky), ``J L⁻ᵀ`` and ``J W^(-1/2)`` have the same
    singular values (they differ by an orthogonal factor on the right), so
    the factor is used instead of a matrix square root. These are the
    singular values the weighted pseudo-inverse ``W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹`` sees.

    Args:
        J: Jacobian, shape ``(m, n)`` ([m/rad] or [rad/rad] rows).
        W: Symmetric positive definite metric, shape ``(n, n)``; None for I.

    Returns:
        Shape ``(min(m, n),)``, in descending order.
    """
    jac = _as_matrix(J, "J")
    if W is not None:
        L = _cholesky_factor(W, jac.shape[1])
        # X = J L⁻ᵀ  <=>  L Xᵀ = Jᵀ: one triangular solve, no inverse.
        jac = solve_triangular(L, jac.T, lower=True).T
    return np.linalg.svd(jac, compute_uv=False)


def manipulability(J: Any, W: Any = None) -> float:
    """Yoshikawa manipulability, sqrt(det(J W⁻¹ Jᵀ)).

    Computed as the product of the singular values of ``J W^(-1/2)``. With
    more rows than columns (m > n) J W⁻¹ Jᵀ is singular, so 0.0 is returned.

    Args:
        J: Jacobian, shape ``(m, n)``.
        W: Symmetric positive definite metric, shape ``(n, n)``; None for I.

    Returns:
        The manipulability (units of the product of the rows' units).
    """
    sigma = singular_values(J, W)
    m, n = np.shape(J)
    if m > n:
        return 0.0
    return float(np.prod(sigma))


def singular_value_summary(series: Any) -> dict[str, np.ndarray]:
    """Per-index mean, minimum and maximum of a series of singular values.

    NaN entries are ignored, so steps that were not recorded (rows of NaN),
    or levels whose rank drops (NaN padding), do not bias the summary. An
    index with no finite value gives NaN.

    Args:
        series: Shape ``(k, p)``: k steps, p singular values per step.

    Returns:
        ``{"mean": (p,), "min": (p,), "max": (p,)}``.
    """
    values = _as_array(series, "series")
    if values.ndim != 2:
        raise ShapeError(
            f"series must have shape (k, p), got shape {values.shape}; "
            "reshape a single series with series.reshape(-1, 1)"
        )
    if np.any(np.isinf(values)):
        first = tuple(int(i) for i in np.argwhere(np.isinf(values))[0])
        raise NonFiniteError(
            f"series holds an infinite value at index {first}; expected finite singular "
            "values, with NaN (ignored) for steps or indices that were not recorded"
        )
    present = ~np.isnan(values)
    count = present.sum(axis=0)
    seen = count > 0
    # Masked reductions instead of np.nanmean & co., which warn on empty columns.
    total = np.where(present, values, 0.0).sum(axis=0)
    mean = np.divide(total, count, out=np.full(values.shape[1], np.nan), where=seen)
    low = np.where(present, values, np.inf).min(axis=0, initial=np.inf)
    high = np.where(present, values, -np.inf).max(axis=0, initial=-np.inf)
    return {
        "mean": mean,
        "min": np.where(seen, low, np.nan),
        "max": np.where(seen, high, np.nan),
    }


# --------------------------------------------------------------- joint limits
@dataclass(frozen=True)
class LimitViolations:
    """Joint-limit violations along a configuration series.

    Attributes:
        count: Number of (step, joint) pairs beyond a limit by more than tol.
        steps: Number of steps with at least one violation.
        worst: Largest excess beyond a limit [rad] (or [m]); 0.0 if none.
        worst_joint: Index of the joint with the largest excess, or None.
    """

    count: int
    steps: int
    worst: float
    worst_joint: int | None


def joint_limit_violations(
    q_series: Any, lower: Any, upper: Any, tol: float = 1e-9
) -> LimitViolations:
    """Count the joint-limit violations of a configuration series.

    Args:
        q_series: Configurations, shape ``(k, n)`` [rad].
        lower: Lower limits, shape ``(n,)`` [rad]; -inf for none.
        upper: Upper limits, shape ``(n,)`` [rad]; +inf for none.
        tol: Excesses up to tol [rad] are not violations (solver round-off).

    Returns:
        A :class:`LimitViolations`.

    Raises:
        BoundsError: lower > upper somewhere.
    """
    q = _as_matrix(q_series, "q_series")
    n = q.shape[1]
    lo, hi = _as_array(lower, "lower"), _as_array(upper, "upper")
    for name, bound in (("lower", lo), ("upper", hi)):
        if bound.shape != (n,):
            raise ShapeError(f"{name} must have shape ({n},) like q_series rows, got {bound.shape}")
        if np.any(np.isnan(bound)):
            raise InvalidInputError(f"{name} holds NaN; use -inf / +inf for an unbounded joint")
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise BoundsError(f"lower > upper at joints {bad}; swap or fix those limits")
    # Subtractions with infinite bounds give -inf, never a violation.
    excess = np.maximum(np.maximum(lo - q, q - hi), 0.0)
    violated = excess > tol
    if not np.any(violated):
        return LimitViolations(count=0, steps=0, worst=0.0, worst_joint=None)
    step, joint = np.unravel_index(int(np.argmax(excess)), excess.shape)
    return LimitViolations(
        count=int(violated.sum()),
        steps=int(violated.any(axis=1).sum()),
        worst=float(excess[step, joint]),
        worst_joint=int(joint),
    )


# -------------------------------------------------------------- captured data
def movement_onsets(speed: Any, threshold_fraction: float = 0.03) -> list[int]:
    """Indices where a speed signal rises above a fraction of its peak.

    The usual rule for captured reaches (the lab uses 3 %): a movement starts
    at the first sample whose speed exceeds ``threshold_fraction`` times the
    peak speed of the whole signal, after at least one sample at or below
    it. A signal already above the threshold at index 0 has no onset there.
    One global peak is used; split the signal first if movements differ
    much in speed.

    Args:
        speed: Tangential speed [m/s] (or any non-negative signal), shape ``(k,)``.
        threshold_fraction: Fraction of the peak, in (0, 1).

    Returns:
        Onset indices in increasing order (empty for a signal that never
        moves).
    """
    v = _as_array(speed, "speed")
    if v.ndim != 1:
        raise ShapeError(
            f"speed must have shape (k,), got shape {v.shape}; for velocities "
            "pass np.linalg.norm(velocity, axis=1)"
        )
    _require_finite(v, "speed")
    if np.any(v < 0):
        raise InvalidInputError(
            "speed must be non-negative; pass the norm of the velocity, "
            "np.linalg.norm(velocity, axis=1)"
        )
    if not 0.0 < threshold_fraction < 1.0:
        raise InvalidInputError(
            f"threshold_fraction must lie in (0, 1), got {threshold_fraction!r}; "
            "e.g. 0.03 for 3 % of the peak speed"
        )
    if v.size == 0 or v.max() == 0.0:
        return []
    above = v > threshold_fraction * v.max()
    return (np.flatnonzero(above[1:] & ~above[:-1]) + 1).tolist()


# ------------------------------------------------------------- movements
def _movement_index(index: Any, count: int | None) -> tuple[np.ndarray, int]:
    """Validate a per-row movement index (k,) of integers >= 0; return it and M."""
    idx = _as_array(index, "index")
    if idx.ndim != 1:
        raise ShapeError(f"index must have shape (k,) (one movement number per row), "
                         f"got shape {idx.shape}")
    _require_finite(idx, "index")
    if idx.size and (np.any(idx < 0) or np.any(idx != np.round(idx))):
        raise InvalidInputError("index must hold integers >= 0 (movement numbers)")
    idx = idx.astype(np.int64)
    if idx.size and np.any(np.diff(idx) < 0):
        raise InvalidInputError("index must be non-decreasing: movements follow one another")
    top = int(idx.max()) + 1 if idx.size else 0
    if count is None:
        count = top
    elif count < top:
        raise InvalidInputError(f"count={count} but index holds movement {top - 1}")
    return idx, int(count)


def movement_starts(index: Any, count: int | None = None) -> np.ndarray:
    """First row of each movement (the paper's Table VII, 0-based).

    Args:
        index: Movement number of each row, shape ``(k,)``, non-decreasing
            integers >= 0 (e.g. ``Recording.movement``).
        count: Number of movements M; default ``max(index) + 1``.

    Returns:
        Shape ``(M,)`` int: the first row of movement m, or -1 if it has no
        row. Add 1 for the paper's 1-based step numbers.
    """
    idx, count = _movement_index(index, count)
    starts = np.full(count, -1, dtype=np.int64)
    if idx.size:
        first = np.flatnonzero(np.r_[True, np.diff(idx) != 0])
        starts[idx[first]] = first
    return starts


def movement_spans(index: Any, count: int | None = None) -> list[tuple[int, int]]:
    """(first, last) row of each movement's path, ``last`` inclusive.

    A movement's path runs from its first row to the first row of the next
    movement, which is the state its last step reached; the last movement
    runs to the last row. A movement with no row gives (-1, -1).

    Args:
        index: Movement number of each row, as :func:`movement_starts`.
        count: Number of movements M; default ``max(index) + 1``.

    Returns:
        M pairs of row indices.
    """
    idx, count = _movement_index(index, count)
    starts = movement_starts(idx, count)
    spans = []
    for m in range(count):
        if starts[m] < 0:
            spans.append((-1, -1))
            continue
        later = starts[m + 1:]
        later = later[later >= 0]
        last = int(later[0]) if later.size else int(idx.size - 1)
        spans.append((int(starts[m]), last))
    return spans


def movement_deviations(positions: Any, rotations: Any, index: Any, count: int | None = None,
                        reference: str = "line") -> list[PathDeviation | None]:
    """LI and DI of every movement of a recorded sequence.

    Args:
        positions: Hand positions [m], shape ``(k, 3)``.
        rotations: Hand orientations, shape ``(k, 3, 3)``.
        index: Movement number of each row, shape ``(k,)`` (see
            :func:`movement_spans` for which rows make a movement's path).
        count: Number of movements M; default ``max(index) + 1``.
        reference: ``"line"`` or ``"segment"``, see :func:`linearity_index`.

    Returns:
        One :class:`PathDeviation` per movement (its ends are its first and
        last path samples), or None for a movement with fewer than two rows.
    """
    points = _as_array(positions, "positions")
    idx, count = _movement_index(index, count)
    if points.shape[:1] != idx.shape:
        raise ShapeError(f"positions has {points.shape[0]} rows but index has {idx.size}")
    rots = _as_array(rotations, "rotations")
    if rots.shape[:1] != idx.shape:
        raise ShapeError(f"rotations has {rots.shape[0]} rows but index has {idx.size}")
    out: list[PathDeviation | None] = []
    for first, last in movement_spans(idx, count):
        if first < 0 or last <= first:
            out.append(None)
            continue
        out.append(path_deviation(points[first:last + 1], rots[first:last + 1],
                                  reference=reference))
    return out
