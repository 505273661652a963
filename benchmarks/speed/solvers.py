"""Which solvers run in each section, with their settings and row labels."""

from __future__ import annotations

from collections.abc import Sequence

import hqp
from hqp.plugins import available
from hqp.schemes.hqp import DEFAULT_BACKEND

from .problems import Problem
from .runners import HqpRunner, PinkRunner, PlacoRunner
from .timing import Factory

FILTER = hqp.Filter(threshold=0.05, max_damping=0.05)
"""Singular-value filter of every hqp level (a mild one, as in the paper)."""

PLACO_REFERENCE = PlacoRunner.label
PINK_DAQP = "pink (daqp)"
PINK_PROXQP = "pink (proxqp)"


def stack_factory(problem: Problem, scheme: str = "stack") -> Factory:
    """``stack`` (or ``global``): joint limits through the null-space term only."""
    return lambda: HqpRunner(problem, scheme, scheme, filter=FILTER,
                             null_space=hqp.JointLimitAvoidance())


def _backend_label(backend: str) -> str:
    """Row label of an hqp back-end: ``hqp`` (the default), ``hqp (proxsuite)``, ...."""
    if backend == DEFAULT_BACKEND:
        return "hqp"
    return f"hqp ({backend.replace('qpsolvers:', 'qpsolvers ')})"


def hqp_factory(problem: Problem, backend: str = DEFAULT_BACKEND) -> Factory:
    """``hqp`` on QP back-end ``backend``: joint limits as hard step bounds."""
    label = _backend_label(backend)
    return lambda: HqpRunner(problem, "hqp", label, filter=FILTER, backend=backend)


def main_factories(problem: Problem, backends: Sequence[str]) -> dict[str, Factory]:
    """Every solver of the main table on ``problem``."""
    out: dict[str, Factory] = {
        PLACO_REFERENCE: lambda: PlacoRunner(problem),
        "placo (via hqp)": lambda: HqpRunner(problem, "placo", "placo (via hqp)"),
        PINK_DAQP: lambda: PinkRunner(problem, "daqp"),
        PINK_PROXQP: lambda: PinkRunner(problem, "proxqp"),
        "global": stack_factory(problem, "global"),
        "stack": stack_factory(problem),
    }
    for backend in backends:
        label = _backend_label(backend)
        out[label] = hqp_factory(problem, backend)
    return out


def scaling_factories(problem: Problem) -> dict[str, Factory]:
    """stack, hqp (its default back-end) and placo on ``problem``."""
    return {"stack": stack_factory(problem), "hqp": hqp_factory(problem),
            "placo": lambda: PlacoRunner(problem)}


def ordered_backends() -> list[str]:
    """The installed QP back-ends, hqp's default (:data:`hqp.schemes.hqp.DEFAULT_BACKEND`) first."""
    names = available("backend")
    return sorted(names, key=lambda b: (b != DEFAULT_BACKEND, b))
