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

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hqp.errors import InvalidInputError, ProfileNotFound
from hqp.registry import Registry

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


def _continuous_scalar(s: float, eps: float, lam2: float) -> float:
    return lam2 * (1.0 - (s / eps) ** 2) if 0.0 < eps and s < eps else 0.0


def _step_scalar(s: float, eps: float, lam2: float) -> float:
    return lam2 if s < eps else 0.0


def _none_scalar(s: float, eps: float, lam2: float) -> float:
    return 0.0


ScalarProfile = Callable[[float, float, float], float]
"""``scalar(sigma, threshold, max_damping²) -> alpha²`` on one float."""


@dataclass(frozen=True)
class ProfileSpec:
    """One filter profile: what :class:`Filter` evaluates, fixed at the Filter's construction.

    Attributes:
        name: The registered name.
        damping: ``damping(sigma, threshold, max_damping) -> alpha²``, sigma
            (k,) singular values, alpha² (k,) in the squared units of sigma.
        scalar: The same formula on one float, called as
            ``scalar(sigma, threshold, max_damping**2)`` (note: λ² given), or
            None; used on a level's few singular values, where it is cheaper.
        compiled_code: The code by which the compiled kernel
            (:mod:`hqp.executors.compiled.cascade`) evaluates this profile itself (built-ins:
            continuous 0, step 1, none 2), or None: the kernel cannot, and the
            schemes take the numpy path. Every custom profile has None.
    """

    name: str
    damping: ProfileFunction
    scalar: ScalarProfile | None = None
    compiled_code: int | None = None

    @property
    def builtin(self) -> bool:
        """True for the three built-in profiles (known well-formed: no output checks)."""
        return self.compiled_code is not None


BUILTIN_PROFILES: tuple[ProfileSpec, ...] = (
    ProfileSpec("continuous", continuous_profile, _continuous_scalar, 0),
    ProfileSpec("step", step_profile, _step_scalar, 1),
    ProfileSpec("none", no_profile, _none_scalar, 2),
)
"""The built-in profiles (the kernel's codes 0, 1, 2)."""

_BY_FUNCTION = {spec.damping: spec for spec in BUILTIN_PROFILES}

PROFILES: Registry[ProfileSpec] = Registry(
    "filter profile", None, ProfileSpec, not_found=ProfileNotFound, instances=True,
    hint="register one with hqp.register_profile(name, fn)")
"""The one table of filter profiles (explicit registrations; no entry-point group)."""

for _spec in BUILTIN_PROFILES:
    PROFILES.register(_spec.name, _spec)
del _spec


def _spec_of(name: str, function: ProfileFunction) -> ProfileSpec:
    """The spec registered for ``function`` under ``name``.

    A built-in function under its own built-in name is the built-in again
    (compiled code and scalar twin): re-registering ``"step"`` to
    :func:`step_profile` restores it. Anything else is custom (no code).
    """
    builtin = _BY_FUNCTION.get(function)
    if builtin is not None and builtin.name == name:
        return builtin
    return ProfileSpec(name, function, None, None)


def register_profile(name: str, function: ProfileFunction | ProfileSpec, *,
                     replace: bool = False) -> ProfileSpec:
    """Register a filter profile under ``name``.

    Filters built before keep the profile they resolved (:attr:`Filter.spec`);
    only Filters built afterwards see the new one. A built-in name registered
    to another function is not the built-in: the kernel does not evaluate it
    (``compiled_code`` None).

    Args:
        name: The name used in ``Filter(profile=name)``.
        function: ``function(sigma, threshold, max_damping) -> alpha²``; must
            return finite, non-negative values of the same shape as ``sigma``
            (or a whole :class:`ProfileSpec`, given a scalar twin; its
            ``compiled_code`` is dropped unless it is a built-in's own spec).
        replace: Required to register a name that exists. For now a name
            replaced without it only warns (``FutureWarning``); it will raise.

    Returns:
        The registered spec.

    Raises:
        InvalidInputError: ``function`` is not callable.
    """
    if isinstance(function, ProfileSpec):
        spec = function
        if spec not in BUILTIN_PROFILES or spec.name != name:
            spec = ProfileSpec(name, spec.damping, spec.scalar, None)
    elif callable(function):
        spec = _spec_of(name, function)
    else:
        raise InvalidInputError(f"profile {name!r} must be callable (sigma, threshold, "
                                f"max_damping) -> alpha², got {type(function).__name__}")
    if name in PROFILES and not replace:
        warnings.warn(f"filter profile {name!r} is already registered; pass replace=True to "
                      "replace it (registering an existing name without it will raise)",
                      FutureWarning, stacklevel=2)
        replace = True
    return PROFILES.register(name, spec, replace=replace)


def available_profiles() -> list[str]:
    """Names of the registered filter profiles."""
    return PROFILES.names()


def resolve_profile(profile: str | ProfileFunction | ProfileSpec) -> ProfileSpec:
    """The spec of a profile name, function or spec.

    A name is looked up in :data:`PROFILES`; a built-in function stands for
    its built-in profile; any other function is a custom profile named after it.

    Raises:
        ProfileNotFound: Unknown name (the message lists the registered ones).
        InvalidInputError: Neither a name, a callable nor a ProfileSpec.
    """
    if isinstance(profile, ProfileSpec):
        return profile
    if isinstance(profile, str):
        return PROFILES.get(profile)
    if callable(profile):
        builtin = _BY_FUNCTION.get(profile)
        if builtin is not None:
            return builtin
        return ProfileSpec(getattr(profile, "__name__", repr(profile)), profile, None, None)
    raise InvalidInputError(
        f"Filter.profile must be a profile name, a callable or a ProfileSpec, got {profile!r}; "
        f"names: {', '.join(available_profiles())}")


@dataclass(frozen=True)
class Filter:
    """A singular-value filter for one priority level.

    The profile is resolved when the Filter is built and kept (:attr:`spec`):
    a later :func:`register_profile` does not change existing Filters.
    Equality and hashing compare ``threshold``, ``max_damping`` and ``spec``.

    Attributes:
        threshold: ε, the singular value below which damping starts, in the
            units of the level's singular values (m/rad for translation,
            rad/rad for orientation). 0 disables damping.
        max_damping: λ_max, the damping reached at σ = 0 (same units).
        profile: Name of a registered profile, a callable
            ``(sigma, threshold, max_damping) -> alpha²`` or a
            :class:`ProfileSpec`, as given.
        spec: The resolved profile.
    """

    threshold: float = 0.0
    max_damping: float = 0.0
    profile: str | ProfileFunction | ProfileSpec = field(default="continuous", compare=False)
    spec: ProfileSpec = field(init=False, repr=False, compare=True)

    def __post_init__(self) -> None:
        for name in ("threshold", "max_damping"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidInputError(f"Filter.{name} must be finite and >= 0, got {value!r}")
        object.__setattr__(self, "spec", resolve_profile(self.profile))

    @property
    def profile_function(self) -> ProfileFunction:
        """The profile's damping function (``spec.damping``)."""
        return self.spec.damping

    def damping(self, sigma: np.ndarray) -> np.ndarray:
        """Return α² for each singular value (same shape as ``sigma``)."""
        spec = self.spec
        alpha2 = np.asarray(spec.damping(sigma, self.threshold, self.max_damping), dtype=float)
        if spec.builtin:  # known to be well-formed; skip the checks in the hot path
            return alpha2
        if alpha2.shape != sigma.shape or not np.all(np.isfinite(alpha2)) or np.any(alpha2 < 0):
            raise InvalidInputError(
                f"filter profile {spec.name!r} returned {alpha2!r} for sigma {sigma!r}; "
                "it must return finite values >= 0 of the same shape"
            )
        return alpha2

    def gains(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the inverse gains ``σ/(σ²+α²)`` and the damping ``α²``.

        Singular values at or below :data:`RANK_TOLERANCE` get zero gain
        unless they are damped (then the gain is ``σ/(σ²+α²)``, tiny anyway).
        """
        scalar = self.spec.scalar
        if sigma.size <= _SCALAR_PATH_MAX and scalar is not None:
            return self._scalar_gains(sigma, scalar)
        alpha2 = self.damping(sigma)
        denom = sigma * sigma + alpha2
        safe = denom > RANK_TOLERANCE**2
        gains = np.zeros_like(sigma)
        np.divide(sigma, denom, out=gains, where=safe)
        gains[(sigma <= RANK_TOLERANCE) & (alpha2 == 0.0)] = 0.0
        return gains, alpha2

    def _scalar_gains(self, sigma: np.ndarray, alpha: ScalarProfile
                      ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`gains` in plain floats (cheaper on a level's few values)."""
        eps, lam2 = self.threshold, self.max_damping * self.max_damping
        g, a = [], []
        for s in sigma.tolist():
            a2 = alpha(s, eps, lam2)
            d = s * s + a2
            g.append(0.0 if (d <= _TINY or (s <= RANK_TOLERANCE and a2 == 0.0)) else s / d)
            a.append(a2)
        return np.array(g), np.array(a)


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
