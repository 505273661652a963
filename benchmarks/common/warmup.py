"""Compile what compiles lazily before anything is timed."""

from __future__ import annotations

import numpy as np

import hqp
import hqp.human

KERNEL_TASKS = ("translation", "orientation", "gaze")
"""The built-in tasks whose arithmetic is numba-compiled (``hqp_tasks._kernels``)."""


def warm_up() -> None:
    """Evaluate each task of :data:`KERNEL_TASKS` once on the manikin.

    numba compiles their kernels on first use (a few seconds once per install,
    then loaded from its cache beside the sources); doing it here keeps that
    out of the first timed step of every worker.
    """
    robot = hqp.human.manikin()
    rng = np.random.default_rng(0)
    q = hqp.human.rest_configuration(robot)
    robot.update(q)
    for name in KERNEL_TASKS:
        task = hqp.plugins.get("task", name).example(robot, rng)
        if task is not None:
            task.compute(robot)
