"""The compiled cascade's description of a problem's levels (its ``spec``)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from hqp.executors.compiled.cascade import level_spec
from hqp.filtering import Filter
from hqp.problem import StepProblem


def plan_of(problem: StepProblem) -> tuple[np.ndarray, int] | None:
    """``(spec, p_max)`` of :func:`~hqp.executors.compiled.cascade.level_spec`, or None.

    None when a level's filter profile has no compiled form. Memoised on the
    level layout and the filters (values, not identities): a stack keeps
    both from step to step.
    """
    return _plan(problem.offsets, problem.filters, problem.nv)


@lru_cache(maxsize=256)
def _plan(offsets: tuple[int, ...], filters: tuple[Filter, ...], n: int):
    dims = [b - a for a, b in zip(offsets[:-1], offsets[1:], strict=True)]
    return level_spec(filters, dims, n)
