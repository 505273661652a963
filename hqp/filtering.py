"""Singular-value filters and the weighted, filtered pseudoinverse (paper eq. 5).

The filtered inverse of a Jacobian ``J`` in the joint-space metric ``W`` is::

    J#_{W,F} = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + F)⁻¹,   F = Σ α_i² u_i u_iᵀ

with ``u_i, σ_i`` from the SVD of ``J W^(-1/2)``. Equivalently
``J#_{W,F} = W^(-1/2) Σ σ_i / (σ_i² + α_i²) v_i u_iᵀ``: each singular
direction is damped on its own. A *profile* maps the singular values to the
damping ``α_i²``; profiles are pluggable (:func:`register_profile`).

Built-in profiles:

* ``"continuous"`` (default; Chiaverini 1997, eq. 15, applied to every σ):
  ``α² = λ_max² (1 − (σ/ε)²)`` when ``σ < ε``, else 0. The gain
  ``σ/(σ²+α²)`` is continuous at ``σ = ε``.
* ``"step"`` (the paper's literal "switch"): ``α² = λ_max²`` when ``σ < ε``.
  The gain jumps at ``σ = ε``.
* ``"none"``: no damping; an exact pseudoinverse with a rank tolerance.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hqp.errors import InvalidInputError, NameNotFound

ProfileFunction = Callable[[np.ndarray, float, float], np.ndarray]
"""``profile(sigma, threshold, max_damping) -> alpha²`` (same shape as sigma)."""

RANK_TOLERANCE = 1e-9
"""Singular values at or below this (absolute) count as zero: rank and
projectors ignore them and the exact pseudoinverse gives them zero gain."""


def continuous_profile(sigma: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """Chiaverini's variable damping: ``λ_max² (1 − (σ/ε)²)`` below ε, else 0."""
    if threshold <= 0.0:
        return np.zeros_like(sigma)
    ratio = sigma / threshold
    return np.where(ratio < 1.0, max_damping**2 * (1.0 - ratio * ratio), 0.0)


def step_profile(sigma: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """The paper's literal switch: ``λ_max²`` below ε, else 0."""
    return np.where(sigma < threshold, max_damping**2, 0.0)


def no_profile(sigma: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """No damping (exact pseudoinverse with :data:`RANK_TOLERANCE`)."""
    return np.zeros_like(sigma)


_PROFILES: dict[str, ProfileFunction] = {
    "continuous": continuous_profile,
    "step": step_profile,
    "none": no_profile,
}


_BUILTIN = frozenset(_PROFILES.values())


class ProfileNotFound(NameNotFound):
    """No singular-value filter profile of this name is registered."""

    kind = "filter profile"


def register_profile(name: str, function: ProfileFunction) -> None:
    """Register a filter profile under ``name``.

    Args:
        name: The name used in ``Filter(profile=name)``.
        function: ``function(sigma, threshold, max_damping) -> alpha²``; must
            return finite, non-negative values of the same shape as ``sigma``.
    """
    if not callable(function):
        raise InvalidInputError(f"profile {name!r} must be callable, got {type(function).__name__}")
    _PROFILES[name] = function


def available_profiles() -> list[str]:
    """Names of the registered filter profiles."""
    return sorted(_PROFILES)


@dataclass(frozen=True)
class Filter:
    """A singular-value filter for one priority level.

    Attributes:
        threshold: ε, the singular value below which damping starts, in the
            units of the level's singular values (m/rad for translation,
            rad/rad for orientation). 0 disables damping.
        max_damping: λ_max, the damping reached at σ = 0 (same units).
        profile: Name of a registered profile, or a callable
            ``(sigma, threshold, max_damping) -> alpha²``.
    """

    threshold: float = 0.0
    max_damping: float = 0.0
    profile: str | ProfileFunction = "continuous"

    def __post_init__(self) -> None:
        for field in ("threshold", "max_damping"):
            value = getattr(self, field)
            if not np.isfinite(value) or value < 0:
                raise InvalidInputError(f"Filter.{field} must be finite and >= 0, got {value!r}")
        if isinstance(self.profile, str):
            if self.profile not in _PROFILES:
                raise ProfileNotFound(self.profile, _PROFILES,
                                      hint="register one with hqp.register_profile(name, fn)")
        elif not callable(self.profile):
            raise InvalidInputError(
                f"Filter.profile must be a profile name or a callable, got {self.profile!r}"
            )

    @property
    def profile_function(self) -> ProfileFunction:
        """The profile as a function (a name is looked up in the registry)."""
        return _PROFILES[self.profile] if isinstance(self.profile, str) else self.profile

    def damping(self, sigma: np.ndarray) -> np.ndarray:
        """Return α² for each singular value (same shape as ``sigma``)."""
        fn = self.profile_function
        alpha2 = np.asarray(fn(sigma, self.threshold, self.max_damping), dtype=float)
        if fn in _BUILTIN:  # known to be well-formed; skip the checks in the hot path
            return alpha2
        if alpha2.shape != sigma.shape or not np.all(np.isfinite(alpha2)) or np.any(alpha2 < 0):
            raise InvalidInputError(
                f"filter profile {self.profile!r} returned {alpha2!r} for sigma {sigma!r}; "
                "it must return finite values >= 0 of the same shape"
            )
        return alpha2

    def gains(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the inverse gains ``σ/(σ²+α²)`` and the damping ``α²``.

        Singular values at or below :data:`RANK_TOLERANCE` get zero gain
        unless they are damped (then the gain is ``σ/(σ²+α²)``, tiny anyway).
        """
        scalar = _SCALAR_PROFILES.get(self.profile_function)
        if sigma.size <= _SCALAR_PATH_MAX and scalar is not None:
            return self._scalar_gains(sigma, scalar)
        alpha2 = self.damping(sigma)
        denom = sigma * sigma + alpha2
        safe = denom > RANK_TOLERANCE**2
        gains = np.zeros_like(sigma)
        np.divide(sigma, denom, out=gains, where=safe)
        gains[(sigma <= RANK_TOLERANCE) & (alpha2 == 0.0)] = 0.0
        return gains, alpha2


    def _scalar_gains(self, sigma: np.ndarray, alpha) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`gains` in plain floats (cheaper on a level's few values)."""
        eps, lam2 = self.threshold, self.max_damping * self.max_damping
        g, a = [], []
        for s in sigma.tolist():
            a2 = alpha(s, eps, lam2)
            d = s * s + a2
            g.append(0.0 if (d <= _TINY or (s <= RANK_TOLERANCE and a2 == 0.0)) else s / d)
            a.append(a2)
        return np.array(g), np.array(a)


def _continuous_scalar(s: float, eps: float, lam2: float) -> float:
    return lam2 * (1.0 - (s / eps) ** 2) if 0.0 < eps and s < eps else 0.0


def _step_scalar(s: float, eps: float, lam2: float) -> float:
    return lam2 if s < eps else 0.0


def _none_scalar(s: float, eps: float, lam2: float) -> float:
    return 0.0


# Scalar twins of the built-in profiles (same formulas; tests check they agree).
# Keyed by function: a name re-registered to another function has no twin.
_SCALAR_PROFILES = {continuous_profile: _continuous_scalar, step_profile: _step_scalar,
                    no_profile: _none_scalar}
_SCALAR_PATH_MAX = 12
_TINY = RANK_TOLERANCE**2

NO_FILTER = Filter()
"""The exact pseudoinverse (no damping)."""


def filtered_pinv(J: np.ndarray, filter: Filter = NO_FILTER,
                  W: np.ndarray | None = None) -> np.ndarray:
    """The weighted, filtered pseudoinverse ``J#_{W,F}`` (n, m).

    A reference implementation for users and tests; the schemes use the same
    SVD inline.

    Args:
        J: Jacobian (m, n).
        filter: The singular-value filter.
        W: Joint-space metric (n, n), symmetric positive definite; identity
            when None.
    """
    J = np.atleast_2d(np.asarray(J, dtype=float))
    S = metric_root_inverse(W, J.shape[1])
    Jt = J if S is None else J @ S
    U, sigma, Vt = np.linalg.svd(Jt, full_matrices=False)
    g, _ = filter.gains(sigma)
    pinv = (Vt.T * g) @ U.T
    return pinv if S is None else S @ pinv


def metric_root_inverse(W: np.ndarray | None, n: int) -> np.ndarray | None:
    """A factor ``S`` with ``S Sᵀ = W⁻¹`` (``S = L⁻ᵀ`` for ``W = L Lᵀ``), or None.

    Any such factor gives the same singular values and left singular vectors
    as ``W^(-1/2)``, since ``J S = J W^(-1/2) Q`` for an orthogonal ``Q``;
    Cholesky is cheaper than a matrix square root.

    Raises:
        InvalidInputError: W is not symmetric positive definite.
    """
    if W is None:
        return None
    try:
        L = np.linalg.cholesky(W)
    except np.linalg.LinAlgError:
        raise InvalidInputError(
            f"the metric W ({n}x{n}) is not positive definite; use joint weights > 0 "
            "or W='inertia'"
        ) from None
    return np.linalg.inv(L).T
