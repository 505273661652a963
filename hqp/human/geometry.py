"""SO(3) and R³ geometry: exp/log, distances, geodesics, time laws, angle sets.

Everything here is a pure function of arrays. Conventions:

- A rotation matrix ``R`` maps body coordinates to world coordinates, so
  ``R0.T @ R1`` is the rotation from frame 0 to frame 1 seen in frame 0.
- Angles are in radians [rad], positions in metres [m].
- A single rotation has shape ``(3, 3)``; where a function says so it also
  takes a stack of shape ``(k, 3, 3)`` and then returns one result per matrix.
- Quaternions are ``(x, y, z, w)``, scipy's order; on output ``w >= 0``.
- Rotation matrices are checked orthonormal (``max |RᵀR - I| <= 1e-6``, det
  +1); matrices further off raise :class:`~hqp.errors.InvalidInputError`.

The rotation path between two orientations is the SO(3) geodesic
:func:`geodesic`, ``R0 exp(s log(R0ᵀR1))``. It is the same curve as slerp
(Shoemake 1985), so no separate ``slerp`` is offered. The translation path is
:func:`straight_line`. Both are driven by one time law ``s(τ)``, by default
:func:`minimum_jerk`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from hqp.errors import InvalidInputError, NonFiniteError, ShapeError, closest_names

#: Largest accepted ``max |RᵀR - I|`` for a rotation matrix.
_ORTHO_TOL = 1e-6
#: Largest accepted ``| ‖q‖ - 1 |`` for a unit quaternion.
_UNIT_TOL = 1e-6
#: Slack on the path parameter ``s`` so that round-off such as 1 + 1e-16 passes.
_S_TOL = 1e-9
#: Below this ``sin(Φ)`` the two ends of an arc are treated as one rotation.
_ARC_EPS = 1e-12

#: Rotation metrics and how each relates to the angle θ (for the docs and DI).
_METRIC_SCALE = {"angle": 1.0, "frobenius": float(np.sqrt(2.0)), "nuclear": 2.0}


# ----------------------------------------------------------------- validation
def _as_array(x: Any, name: str) -> np.ndarray:
    """Return ``x`` as a float array, or raise InvalidInputError."""
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{name} must be an array of numbers, got {type(x).__name__} ({exc}); "
            "pass a numpy array or a nested list of floats"
        ) from exc


def _require_finite(arr: np.ndarray, name: str) -> None:
    """Raise NonFiniteError if ``arr`` holds NaN or infinity."""
    bad = ~np.isfinite(arr)
    if np.any(bad):
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise NonFiniteError(
            f"{name} holds {int(bad.sum())} non-finite value(s), the first at index "
            f"{first}; expected finite numbers; check the computation that produced it"
        )


def _as_vector(x: Any, name: str, size: int) -> np.ndarray:
    """Validate a finite vector of shape ``(size,)``."""
    arr = _as_array(x, name)
    if arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got shape {arr.shape}")
    _require_finite(arr, name)
    return arr


def _as_vectors(x: Any, name: str, size: int) -> tuple[np.ndarray, bool]:
    """Validate ``(size,)`` or ``(k, size)``; return ``(k, size)`` and is-a-stack."""
    arr = _as_array(x, name)
    if arr.ndim == 1 and arr.shape[0] == size:
        batched = False
    elif arr.ndim == 2 and arr.shape[1] == size:
        batched = True
    else:
        raise ShapeError(
            f"{name} must have shape ({size},) or (k, {size}), got shape {arr.shape}"
        )
    _require_finite(arr, name)
    return arr.reshape(-1, size), batched


def _as_rotations(R: Any, name: str = "R", batch: bool = True) -> tuple[np.ndarray, bool]:
    """Validate one rotation matrix or a stack of them.

    Args:
        R: Shape ``(3, 3)``, or ``(k, 3, 3)`` when ``batch`` is true.
        name: Argument name used in error messages.
        batch: Whether a stack is accepted.

    Returns:
        The rotations as a ``(k, 3, 3)`` array and whether the input was a stack.

    Raises:
        ShapeError: Wrong shape.
        NonFiniteError: NaN or infinity.
        InvalidInputError: Not orthonormal to 1e-6, or a reflection.
    """
    arr = _as_array(R, name)
    if arr.shape == (3, 3):
        batched = False
    elif batch and arr.ndim == 3 and arr.shape[1:] == (3, 3):
        batched = True
    else:
        expected = "(3, 3) or (k, 3, 3)" if batch else "(3, 3)"
        raise ShapeError(f"{name} must have shape {expected}, got shape {arr.shape}")
    _require_finite(arr, name)
    stack = arr.reshape(-1, 3, 3)
    if stack.shape[0] == 0:
        return stack, batched
    gram_error = np.abs(np.swapaxes(stack, 1, 2) @ stack - np.eye(3)).max(axis=(1, 2))
    worst = int(np.argmax(gram_error))
    label = f"{name}[{worst}]" if batched else name
    if gram_error[worst] > _ORTHO_TOL:
        raise InvalidInputError(
            f"{label} is not a rotation matrix: max |RᵀR - I| = {gram_error[worst]:.3g}, "
            f"expected <= {_ORTHO_TOL:g}; re-orthonormalise it, e.g. with "
            "scipy.spatial.transform.Rotation.from_matrix(R).as_matrix() (nearest rotation)"
        )
    det = np.linalg.det(stack)
    if np.any(det < 0):
        first = int(np.flatnonzero(det < 0)[0])
        label = f"{name}[{first}]" if batched else name
        raise InvalidInputError(
            f"{label} is orthogonal but has det = -1 (a reflection), expected a rotation "
            "(det = +1); flip the sign of one axis (column) of the frame"
        )
    return stack, batched


def _as_parameter(s: Any, name: str = "s") -> tuple[np.ndarray, bool]:
    """Validate a path parameter in [0, 1]; return a 1-D array and is-a-scalar."""
    arr = _as_array(s, name)
    if arr.ndim > 1:
        raise ShapeError(f"{name} must be a scalar or a 1-D array, got shape {arr.shape}")
    _require_finite(arr, name)
    if arr.size and (arr.min() < -_S_TOL or arr.max() > 1.0 + _S_TOL):
        raise InvalidInputError(
            f"{name} must lie in [0, 1], got values in [{arr.min():.6g}, {arr.max():.6g}]; "
            "map time to [0, 1] first, e.g. with minimum_jerk(t / T)"
        )
    # Clip the round-off slack so the ends are hit exactly.
    return np.clip(arr, 0.0, 1.0).reshape(-1), arr.ndim == 0


def _check_metric(metric: Any) -> float:
    """Return the factor from angle to ``metric``, or raise for an unknown name."""
    if metric not in _METRIC_SCALE:
        raise InvalidInputError(
            f"unknown rotation metric {metric!r}; expected one of "
            f"{', '.join(_METRIC_SCALE)}"
        )
    return _METRIC_SCALE[metric]


# ------------------------------------------------------------------- exp / log
def exp3(omega: Any) -> np.ndarray:
    """Rotation matrix of a rotation vector (exponential map of SO(3)).

    Args:
        omega: Rotation vector ``θ·u`` [rad], shape ``(3,)``.

    Returns:
        ``exp([omega]×)``, shape ``(3, 3)``.
    """
    return np.asarray(pin.exp3(_as_vector(omega, "omega", 3)))


def log3(R: Any) -> np.ndarray:
    """Rotation vector of a rotation matrix (principal logarithm of SO(3)).

    Args:
        R: Rotation matrix, shape ``(3, 3)``.

    Returns:
        ``θ·u`` [rad], shape ``(3,)``, with θ in [0, π]. At θ = π the axis
        sign is not unique; pinocchio picks one.
    """
    stack, _ = _as_rotations(R, "R", batch=False)
    return np.asarray(pin.log3(np.ascontiguousarray(stack[0])))


def _relative_log(R0: np.ndarray, R1: np.ndarray) -> np.ndarray:
    """``log(R0ᵀR1)`` as a rotation vector, for validated (3, 3) inputs."""
    return np.asarray(pin.log3(np.ascontiguousarray(R0.T @ R1)))


# ------------------------------------------------------------------ distances
def rotation_angle(R0: Any, R1: Any) -> float:
    """Angle of the relative rotation, θ = ‖log(R0ᵀR1)‖₂.

    This is the geodesic (bi-invariant) distance on SO(3); it is symmetric.

    Args:
        R0: Rotation matrix, shape ``(3, 3)``.
        R1: Rotation matrix, shape ``(3, 3)``.

    Returns:
        θ [rad] in [0, π].
    """
    A, _ = _as_rotations(R0, "R0", batch=False)
    B, _ = _as_rotations(R1, "R1", batch=False)
    return float(np.linalg.norm(_relative_log(A[0], B[0])))


def rotation_distance(R0: Any, R1: Any, metric: str = "angle") -> float:
    """Distance between two rotations in one of three equivalent metrics.

    With ``log(R0ᵀR1) = θ[u]×`` (θ in [0, π]) the skew matrix has singular
    values (θ, θ, 0), so:

    - ``"angle"``: θ = ‖log(R0ᵀR1)^∨‖₂, the rotation angle;
    - ``"frobenius"``: ‖log(R0ᵀR1)‖_F = √(trace(AᵀA)) = √2·θ. This is the
      paper's d_r;
    - ``"nuclear"``: trace(√(AᵀA)) = Σσᵢ = 2θ.

    The paper writes ``‖A‖_fro = trace(√(AᵀA)) = √(Σσᵢ²)``. That mixes the
    two norms: the middle term is the nuclear norm (2θ) and the right one the
    Frobenius norm (√2·θ). All three are constant multiples of θ, so a ratio
    such as DI does not depend on the choice, provided numerator and
    denominator use the same metric.

    Args:
        R0: Rotation matrix, shape ``(3, 3)``.
        R1: Rotation matrix, shape ``(3, 3)``.
        metric: ``"angle"``, ``"frobenius"`` or ``"nuclear"``.

    Returns:
        The distance [rad].

    Raises:
        InvalidInputError: Unknown metric, or inputs that are not rotations.
    """
    _check_metric(metric)
    A, _ = _as_rotations(R0, "R0", batch=False)
    B, _ = _as_rotations(R1, "R1", batch=False)
    w = _relative_log(A[0], B[0])
    if metric == "angle":
        return float(np.linalg.norm(w))
    # The matrix norms are computed from the matrix itself, not from the
    # factors above, so the identities are checked rather than assumed.
    ord_ = "fro" if metric == "frobenius" else "nuc"
    return float(np.linalg.norm(pin.skew(w), ord_))


# ------------------------------------------------------------------------ paths
def geodesic(R0: Any, R1: Any, s: Any) -> np.ndarray:
    """Point(s) on the SO(3) geodesic from R0 to R1, ``R0·exp(s·log(R0ᵀR1))``.

    This is the same curve as spherical linear interpolation (slerp) of the
    end quaternions; use it wherever slerp is wanted. The world angular
    velocity along it is ``ṡ·R0·log(R0ᵀR1)^∨``, constant in direction. When
    R0ᵀR1 is a half turn (θ = π) two geodesics exist; pinocchio's logarithm
    picks one.

    Args:
        R0: Start rotation, shape ``(3, 3)``.
        R1: End rotation, shape ``(3, 3)``.
        s: Path parameter in [0, 1], scalar or shape ``(k,)``.

    Returns:
        Shape ``(3, 3)`` for scalar ``s``, else ``(k, 3, 3)``.

    Raises:
        InvalidInputError: ``s`` outside [0, 1] (beyond 1e-9 of round-off).
    """
    A, _ = _as_rotations(R0, "R0", batch=False)
    B, _ = _as_rotations(R1, "R1", batch=False)
    params, scalar = _as_parameter(s)
    omega = _relative_log(A[0], B[0])
    if scalar:
        return A[0] @ np.asarray(pin.exp3(params[0] * omega))
    if params.size == 0:
        return np.empty((0, 3, 3))
    steps = Rotation.from_rotvec(params[:, None] * omega).as_matrix()
    return A[0] @ steps


def straight_line(p0: Any, p1: Any, s: Any) -> np.ndarray:
    """Point(s) on the segment from p0 to p1, ``p0 + s·(p1 - p0)``.

    Args:
        p0: Start point [m], shape ``(3,)``.
        p1: End point [m], shape ``(3,)``.
        s: Path parameter in [0, 1], scalar or shape ``(k,)``.

    Returns:
        Shape ``(3,)`` for scalar ``s``, else ``(k, 3)``.
    """
    a = _as_vector(p0, "p0", 3)
    b = _as_vector(p1, "p1", 3)
    params, scalar = _as_parameter(s)
    points = a + params[:, None] * (b - a)
    return points[0] if scalar else points


# ------------------------------------------------------------ distance to arc
def _quaternions(stack: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of a validated ``(k, 3, 3)`` stack."""
    if stack.shape[0] == 0:
        return np.empty((0, 4))
    return Rotation.from_matrix(stack).as_quat()


def _quaternion_angle(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Rotation angle between quaternions ``q`` (k, 4) and ``p`` (4,) [rad].

    Uses 4·atan2(‖q - p‖, ‖q + p‖) after putting p on q's hemisphere; unlike
    2·arccos|⟨q, p⟩| it stays accurate for small angles.
    """
    sign = np.where(q @ p < 0.0, -1.0, 1.0)[:, None]
    near = sign * p
    return 4.0 * np.arctan2(
        np.linalg.norm(q - near, axis=1), np.linalg.norm(q + near, axis=1)
    )


def _arc_distance(q: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Angle [rad] from rotations ``q`` (k, 4) to the geodesic arc q0 → q1.

    The arc in S³ is ``cos φ·q0 + sin φ·e`` for φ in [0, Φ], with e the unit
    vector of q1 orthogonal to q0 and Φ ≤ π/2 once q1 is on q0's hemisphere.
    The rotation distance from q to the point at φ is
    ``2·arccos(r·|cos(φ - φ*)|)`` with r = √(a² + b²), a = ⟨q, q0⟩,
    b = ⟨q, e⟩, φ* = atan2(b, a). Taking φ* modulo π covers both q and -q
    (the double cover). If φ* lies on [0, Φ] the closest point is interior and
    the distance is 2·arccos(r); otherwise |cos| is largest at an end of the
    interval, so the closest point is the nearer end.
    """
    c = float(q0 @ q1)
    if c < 0.0:  # same rotation, other sheet: take the short arc
        q1, c = -q1, -c
    perp = q1 - c * q0
    sin_half_arc = float(np.linalg.norm(perp))
    if sin_half_arc < _ARC_EPS:  # R0 == R1: the arc is one point
        return _quaternion_angle(q, q0)
    e = perp / sin_half_arc
    e = e - (e @ q0) * q0  # re-orthogonalise: a² + b² must not exceed 1
    e /= np.linalg.norm(e)
    half_arc = np.arctan2(sin_half_arc, c)
    a = q @ q0
    b = q @ e
    phi = np.mod(np.arctan2(b, a), np.pi)
    inside = phi <= half_arc
    # 2·atan2(out-of-plane part, in-plane part) = 2·arccos(r), accurate near 0.
    out_of_plane = np.linalg.norm(q - a[:, None] * q0 - b[:, None] * e, axis=1)
    on_arc = 2.0 * np.arctan2(out_of_plane, np.hypot(a, b))
    to_ends = np.minimum(_quaternion_angle(q, q0), _quaternion_angle(q, q1))
    return np.where(inside, on_arc, to_ends)


def distance_to_geodesic(R: Any, R0: Any, R1: Any, metric: str = "angle") -> float | np.ndarray:
    """Distance from rotation(s) R to the geodesic arc between R0 and R1.

    Closed form with unit quaternions (no sampling): the arc is a great-circle
    arc on S³; the distance to it is either the angle to the plane of that
    circle, when the closest point lies inside the arc, or the angle to the
    nearer end. Both signs of each quaternion are considered, so the result
    does not depend on which sign scipy returns. Only the arc between the ends
    counts, not its extension: beyond either end the distance is to the
    nearer end. When R0 == R1 the result is the angle from R to R0. When
    R0ᵀR1 is a half turn, the arc used may be either of the two geodesics.

    Args:
        R: Rotation matrix ``(3, 3)`` or stack ``(k, 3, 3)``.
        R0: Start of the arc, shape ``(3, 3)``.
        R1: End of the arc, shape ``(3, 3)``.
        metric: ``"angle"`` (default), ``"frobenius"`` (√2·angle) or
            ``"nuclear"`` (2·angle); see :func:`rotation_distance`.

    Returns:
        The distance [rad]: a float for one rotation, shape ``(k,)`` for a stack.
    """
    scale = _check_metric(metric)
    stack, batched = _as_rotations(R, "R")
    A, _ = _as_rotations(R0, "R0", batch=False)
    B, _ = _as_rotations(R1, "R1", batch=False)
    q0 = _quaternions(A)[0]
    q1 = _quaternions(B)[0]
    d = scale * _arc_distance(_quaternions(stack), q0, q1)
    return d if batched else float(d[0])


# ------------------------------------------------------------------ time laws
def _as_tau(tau: Any) -> tuple[np.ndarray, bool]:
    """Validate normalised time(s) and clip them to [0, 1]."""
    arr = _as_array(tau, "tau")
    _require_finite(arr, "tau")
    return np.clip(arr, 0.0, 1.0), arr.ndim == 0


def _scalar_or_array(values: np.ndarray, scalar: bool) -> float | np.ndarray:
    return float(values) if scalar else values


def minimum_jerk(tau: Any) -> float | np.ndarray:
    """Minimum-jerk time law, s = 10τ³ − 15τ⁴ + 6τ⁵ (Flash & Hogan 1985).

    Zero velocity and acceleration at both ends, so the speed profile is
    bell-shaped with peak ds/dτ = 1.875 at τ = 0.5.

    Args:
        tau: Normalised time t/T, scalar or array; clipped to [0, 1].

    Returns:
        s in [0, 1], same shape as ``tau``.
    """
    t, scalar = _as_tau(tau)
    return _scalar_or_array(t**3 * (10.0 + t * (-15.0 + 6.0 * t)), scalar)


def minimum_jerk_rate(tau: Any) -> float | np.ndarray:
    """Rate of the minimum-jerk law, ds/dτ = 30τ²(1 − τ)².

    Multiply by 1/T [1/s] for ds/dt. Zero outside [0, 1] (τ is clipped).

    Args:
        tau: Normalised time t/T, scalar or array; clipped to [0, 1].

    Returns:
        ds/dτ, same shape as ``tau``.
    """
    t, scalar = _as_tau(tau)
    return _scalar_or_array(30.0 * t**2 * (1.0 - t) ** 2, scalar)


def linear(tau: Any) -> float | np.ndarray:
    """Linear time law, s = τ (constant speed, jumps at the ends).

    Args:
        tau: Normalised time t/T, scalar or array; clipped to [0, 1].

    Returns:
        s in [0, 1], same shape as ``tau``.
    """
    t, scalar = _as_tau(tau)
    return _scalar_or_array(t, scalar)


_TIME_LAWS: dict[str, Callable[[Any], float | np.ndarray]] = {
    "minimum_jerk": minimum_jerk,
    "linear": linear,
}


def time_law(name: str) -> Callable[[Any], float | np.ndarray]:
    """Look up a time law s(τ) by name.

    Args:
        name: ``"minimum_jerk"`` or ``"linear"``.

    Returns:
        The function τ → s.

    Raises:
        InvalidInputError: Unknown name (the message lists the valid ones).
    """
    if not isinstance(name, str) or name not in _TIME_LAWS:
        close = closest_names(name, _TIME_LAWS) if isinstance(name, str) else []
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InvalidInputError(
            f"unknown time law {name!r}{hint}; available: {', '.join(_TIME_LAWS)}"
        )
    return _TIME_LAWS[name]


# ------------------------------------------------------------ angle sets etc.
def yaw_pitch_roll(R: Any) -> np.ndarray:
    """Yaw, pitch and roll of rotation(s), intrinsic z-y'-x'' angles.

    ``R = Rz(yaw) · Ry(pitch) · Rx(roll)``: yaw about the world vertical z
    first, then pitch about the new y, then roll about the newest x (scipy's
    ``as_euler("ZYX")``). Yaw and roll are in [−π, π], pitch in [−π/2, π/2].
    At pitch = ±π/2 (gimbal lock) yaw and roll are not separable; scipy then
    warns and sets roll to zero.

    Args:
        R: Rotation matrix ``(3, 3)`` or stack ``(k, 3, 3)``.

    Returns:
        ``(yaw, pitch, roll)`` [rad], shape ``(3,)`` or ``(k, 3)``.
    """
    stack, batched = _as_rotations(R, "R")
    if stack.shape[0] == 0:
        return np.empty((0, 3))
    angles = Rotation.from_matrix(stack).as_euler("ZYX")
    return angles if batched else angles[0]


def rotation_from_yaw_pitch_roll(ypr: Any) -> np.ndarray:
    """Rotation matrix from intrinsic z-y'-x'' angles (inverse of :func:`yaw_pitch_roll`).

    Args:
        ypr: ``(yaw, pitch, roll)`` [rad], shape ``(3,)`` or ``(k, 3)``.

    Returns:
        ``Rz(yaw) · Ry(pitch) · Rx(roll)``, shape ``(3, 3)`` or ``(k, 3, 3)``.
    """
    angles, batched = _as_vectors(ypr, "ypr", 3)
    if angles.shape[0] == 0:
        return np.empty((0, 3, 3))
    matrices = Rotation.from_euler("ZYX", angles).as_matrix()
    return matrices if batched else matrices[0]


def quaternion_from_matrix(R: Any) -> np.ndarray:
    """Unit quaternion(s) of rotation matrices, in (x, y, z, w) order.

    The order is scipy's (scalar last); pinocchio's ``pin.Quaternion`` takes
    ``(w, x, y, z)`` in its constructor, so reorder when passing it there.
    The sign is fixed so that w >= 0.

    Args:
        R: Rotation matrix ``(3, 3)`` or stack ``(k, 3, 3)``.

    Returns:
        Shape ``(4,)`` or ``(k, 4)``.
    """
    stack, batched = _as_rotations(R, "R")
    q = _quaternions(stack)
    q = np.where(q[:, 3:4] < 0.0, -q, q)  # one of the two signs, by convention
    return q if batched else q[0]


def matrix_from_quaternion(q: Any) -> np.ndarray:
    """Rotation matrix (or matrices) of unit quaternion(s) in (x, y, z, w) order.

    Args:
        q: Shape ``(4,)`` or ``(k, 4)``, scalar last (scipy's order), unit norm
            to 1e-6.

    Returns:
        Shape ``(3, 3)`` or ``(k, 3, 3)``.

    Raises:
        InvalidInputError: A quaternion whose norm is not 1 to 1e-6.
    """
    quats, batched = _as_vectors(q, "q", 4)
    if quats.shape[0] == 0:
        return np.empty((0, 3, 3))
    norm_error = np.abs(np.linalg.norm(quats, axis=1) - 1.0)
    worst = int(np.argmax(norm_error))
    if norm_error[worst] > _UNIT_TOL:
        label = f"q[{worst}]" if batched else "q"
        raise InvalidInputError(
            f"{label} is not a unit quaternion: | ‖q‖ - 1 | = {norm_error[worst]:.3g}, "
            f"expected <= {_UNIT_TOL:g}; normalise it first (q / np.linalg.norm(q))"
        )
    matrices = Rotation.from_quat(quats).as_matrix()
    return matrices if batched else matrices[0]
