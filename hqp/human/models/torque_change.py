"""Minimum torque change (Uno, Kawato & Suzuki 1989).

The rest-to-rest joint trajectory from q0 to q1 in time T minimising
``∫ |dτ/dt|² dt`` over the reaching arm's joints, τ the inverse dynamics of
the manikin (pinocchio RNEA with gravity, de Leva 1996 segment inertias).
Wada et al. (2001) found it the closest of four criteria to human 3-D
reaching paths. Solved by the spline transcription of
:mod:`hqp.human.models.transcription` (``knots`` interior control points per
joint; the minimum-jerk quintic as the initial guess). For a pure inertia
(τ = I q̈) it is minimum jerk.
"""

from __future__ import annotations

import numpy as np

from hqp.human.models import ReachProblem, _check_params
from hqp.human.models.transcription import solve_optimal_control

__all__ = ["MinimumTorqueChange"]


class MinimumTorqueChange:
    """Minimum torque change between the end postures (see the module docstring)."""

    name = "torque-change"
    #: Whether the model reads ``problem.q1`` (the end posture).
    needs_end_posture = True
    description = ("minimum torque change between the end postures (Uno, Kawato & Suzuki "
                   "1989), quintic B-spline transcription")

    def __init__(self) -> None:
        self.params: dict[str, float] = {"knots": 4.0}

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad]; needs ``problem.q1``."""
        p = _check_params(self, params)
        return solve_optimal_control(problem, {"torque_change": 1.0},
                                     knots=int(p["knots"])).q
