"""Singular-value filters and the weighted, filtered pseudoinverse (paper eq. 5).

The filtered inverse of a Jacobian ``J`` in the joint-space metric ``W`` is::

    J#_{W,F} = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + F)⁻¹,   F = Σ α_i² u_i u_iᵀ

with ``u_i, σ_i`` from the SVD of ``J W^(-1/2)``. Equivalently
``J#_{W,F} = W^(-1/2) Σ σ_i / (σ_i² + α_i²) v_i u_iᵀ``: each singular
direction is damped on its own. A *profile* maps the singular values to the
damping ``α_i²``; profiles are plugins (:class:`FilterProfile`, :mod:`hqp.plugins`).

Built-in profiles:

* ``"continuous"`` (default; Chiaverini 1997, eq. 15, applied to every σ):
  ``α² = λ_max² (1 − (σ/ε)²)`` when ``σ < ε``, else 0. The gain
  ``σ/(σ²+α²)`` is continuous at ``σ = ε``.
* ``"step"`` (the paper's literal "switch"): ``α² = λ_max²`` when ``σ < ε``.
  The gain jumps at ``σ = ε``.
* ``"none"``: no damping; an exact pseudoinverse with a rank tolerance.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hqp.errors import InvalidInputError, SlowPathWarning
from hqp.executors.constants import RANK_TOLERANCE
from hqp.plugins import PROFILES

ProfileFunction = Callable[[np.ndarray, float, float], np.ndarray]
"""``profile(sigma, threshold, max_damping) -> alpha²`` (same shape as sigma)."""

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
class FilterProfile:
    """A filter profile: the damping law ``α²(σ)`` of a :class:`Filter`, in one object.

    Register one with ``hqp.plugins.register("filter_profile", name, profile)``
    or under the entry-point group ``hqp.filter_profiles``; a bare damping
    function registered there is wrapped into a FilterProfile.

    A profile the native core cannot evaluate (``compiled_code`` None,
    i.e. every custom profile) makes the schemes that use it run the numpy
    reference executor, several times slower; building such a profile warns
    (:class:`hqp.errors.SlowPathWarning`) so the cost is never silent.

    Attributes:
        name: The registered name.
        damping: ``damping(sigma, threshold, max_damping) -> alpha²``, sigma
            (k,) singular values, alpha² (k,) in the squared units of sigma;
            finite and >= 0.
        scalar: The same formula on one float, called as
            ``scalar(sigma, threshold, max_damping**2)`` (note: λ² given), or
            None; used on a level's few singular values, where it is cheaper.
        compiled_code: The code by which the native core
            (:mod:`hqp.executors.native`) evaluates this profile
            itself (built-ins: continuous 0, step 1, none 2), or None.
    """

    name: str
    damping: ProfileFunction
    scalar: ScalarProfile | None = None
    compiled_code: int | None = None

    def __post_init__(self) -> None:
        if not callable(self.damping):
            raise InvalidInputError(
                f"filter profile {self.name!r}: damping must be callable (sigma, threshold, "
                f"max_damping) -> alpha², got {type(self.damping).__name__}")
        if self.scalar is not None and not callable(self.scalar):
            raise InvalidInputError(f"filter profile {self.name!r}: scalar must be callable "
                                    f"or None, got {type(self.scalar).__name__}")
        if self.compiled_code is not None and self.compiled_code not in _BUILTIN_CODES:
            raise InvalidInputError(
                f"filter profile {self.name!r}: compiled_code {self.compiled_code!r} is not "
                f"one the native core evaluates ({sorted(_BUILTIN_CODES)}); leave it None")
        if self.compiled_code is None:
            warnings.warn(
                f"filter profile {self.name!r} has no compiled code: schemes using it run "
                "the numpy reference executor (several times slower than the native one)",
                SlowPathWarning, stacklevel=_outside_stacklevel())

    @property
    def builtin(self) -> bool:
        """True for the three built-in profiles (known well-formed: no output checks)."""
        return self.compiled_code is not None


_BUILTIN_CODES = {0: "continuous", 1: "step", 2: "none"}
_PACKAGE = os.path.dirname(os.path.abspath(__file__))


def _outside_stacklevel() -> int:
    """The ``stacklevel`` of the first caller outside hqp (so a warning names user code)."""
    level, frame = 1, sys._getframe(1)
    while frame is not None and (frame.f_code.co_filename.startswith(_PACKAGE)
                                 or frame.f_code.co_filename.startswith("<")):
        frame = frame.f_back
        level += 1
    return level

BUILTIN_PROFILES: tuple[FilterProfile, ...] = (
    FilterProfile("continuous", continuous_profile, _continuous_scalar, 0),
    FilterProfile("step", step_profile, _step_scalar, 1),
    FilterProfile("none", no_profile, _none_scalar, 2),
)
"""The built-in profiles (the kernel's codes 0, 1, 2)."""

_BY_FUNCTION = {spec.damping: spec for spec in BUILTIN_PROFILES}

for _spec in BUILTIN_PROFILES:
    PROFILES.register(_spec.name, _spec)
del _spec


def as_profile(name: str, profile: ProfileFunction | FilterProfile) -> FilterProfile:
    """The FilterProfile registered as ``name`` for ``profile``.

    A built-in's own profile (or damping function) under its own name is the
    built-in (compiled code and scalar twin); anything else under a name is
    a custom profile of that name (no compiled code).

    Raises:
        InvalidInputError: ``profile`` is neither a FilterProfile nor callable.
    """
    if isinstance(profile, FilterProfile):
        if profile in BUILTIN_PROFILES and profile.name == name:
            return profile
        if profile.name == name and profile.compiled_code is None:
            return profile
        return FilterProfile(name, profile.damping, profile.scalar, None)
    if not callable(profile):
        raise InvalidInputError(f"filter profile {name!r} must be callable (sigma, threshold, "
                                f"max_damping) -> alpha² or a FilterProfile, got "
                                f"{type(profile).__name__}")
    builtin = _BY_FUNCTION.get(profile)
    if builtin is not None and builtin.name == name:
        return builtin
    return FilterProfile(name, profile, None, None)


def resolve_profile(profile: str | ProfileFunction | FilterProfile) -> FilterProfile:
    """The FilterProfile of a profile name, function or FilterProfile.

    A name is looked up among the registered profiles; a built-in function
    stands for its built-in profile; any other function is a custom profile
    named after it.

    Raises:
        ProfileNotFound: Unknown name (the message lists the registered ones).
        InvalidInputError: Neither a name, a callable nor a FilterProfile.
    """
    if isinstance(profile, FilterProfile):
        return profile
    if isinstance(profile, str):
        return PROFILES.get(profile)
    if callable(profile):
        builtin = _BY_FUNCTION.get(profile)
        if builtin is not None:
            return builtin
        return FilterProfile(getattr(profile, "__name__", repr(profile)), profile, None, None)
    raise InvalidInputError(
        f"Filter.profile must be a profile name, a callable or a FilterProfile, got "
        f"{profile!r}; names: {', '.join(PROFILES.names())}")


@dataclass(frozen=True)
class Filter:
    """A singular-value filter for one priority level.

    The profile is resolved when the Filter is built and kept (:attr:`spec`):
    a later registration of its name does not change existing Filters.
    Equality and hashing compare ``threshold``, ``max_damping`` and ``spec``.

    Attributes:
        threshold: ε, the singular value below which damping starts, in the
            units of the level's singular values (m/rad for translation,
            rad/rad for orientation). 0 disables damping.
        max_damping: λ_max, the damping reached at σ = 0 (same units).
        profile: Name of a registered profile, a callable
            ``(sigma, threshold, max_damping) -> alpha²`` or a
            :class:`FilterProfile`, as given.
        spec: The resolved profile.
    """

    threshold: float = 0.0
    max_damping: float = 0.0
    profile: str | ProfileFunction | FilterProfile = field(default="continuous", compare=False)
    spec: FilterProfile = field(init=False, repr=False, compare=True)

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
