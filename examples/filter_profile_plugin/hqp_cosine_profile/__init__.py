"""An outside filter profile: raised-cosine damping below the threshold.

``α² = λ_max² · (1 + cos(π σ/ε)) / 2`` for ``σ < ε``, else 0: λ_max² at σ = 0,
0 with a zero slope at σ = ε (smoother than the built-in "continuous"
profile, whose damping has a kink there). Install it next to hqp
(``pip install ./examples/filter_profile_plugin``) and use it as
``hqp.Filter(0.05, 0.1, profile="cosine")``.

The native executor evaluates only the built-in profiles: a scheme using
this one runs the numpy reference executor, and building the profile warns
(``hqp.errors.SlowPathWarning``) so that the cost is never silent.
"""

from __future__ import annotations

import math

import numpy as np

from hqp.filtering import FilterProfile


def cosine_damping(sigma: np.ndarray, threshold: float, max_damping: float) -> np.ndarray:
    """α² (same shape as ``sigma``) of the raised-cosine profile."""
    if threshold <= 0.0:
        return np.zeros_like(sigma)
    ratio = np.minimum(sigma / threshold, 1.0)
    return max_damping**2 * 0.5 * (1.0 + np.cos(np.pi * ratio))


def cosine_scalar(sigma: float, threshold: float, max_damping2: float) -> float:
    """The same on one float, given λ_max² (the cheap path on a level's few values)."""
    if threshold <= 0.0 or sigma >= threshold:
        return 0.0
    return max_damping2 * 0.5 * (1.0 + math.cos(math.pi * sigma / threshold))


COSINE = FilterProfile("cosine", cosine_damping, cosine_scalar)
"""The profile, one object: its name, its damping law and the scalar twin."""
