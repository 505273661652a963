"""Minimum commanded torque change (Wada et al. 2001), on the muscles' scale.

The rest-to-rest joint trajectory from q0 to q1 in time T minimising
``∫ |S⁻¹ dτ/dt|² dt`` over the reaching arm's joints: the torque rate of
:mod:`hqp.human.models.torque_change` with each joint's row divided by its
strength S (the peak isometric moment of its muscles,
:mod:`hqp.human.strength`), the commanded torque change of Wada et al.
(2001) with the motor command proportional to the torque over the joint's
strength. A change of wrist torque then costs what the same fraction of
the shoulder's strength costs, not its (seven times smaller) newton-metres.
For a constant inertia (τ = M q̈) the cost is ∫ q⃛ᵀ M S⁻² M q⃛ dt, a constant
quadratic form of the jerk, and the optimum is minimum jerk. Solved by the
spline transcription of :mod:`hqp.human.models.transcription`.

As in :mod:`hqp.human.models.grouped`, the hand leaves a surface and lands
on one (``table`` = 1, the default): the fingertip point and the wrist stay
above the horizontal floor through the lower of their rest heights.
"""

from __future__ import annotations

import numpy as np

from hqp.human.models import ReachProblem, _check_params
from hqp.human.models.grouped import hand_clearance
from hqp.human.models.transcription import solve_optimal_control

__all__ = ["MinimumCommandedTorqueChange"]


class MinimumCommandedTorqueChange:
    """Minimum strength-scaled torque change between the end postures (module docstring).

    Parameters (``params``): ``knots`` (interior spline control points) and
    ``table`` (1: the hand's points stay above the surface of its rest
    points; 0: no surface).
    """

    name = "commanded-torque-change"
    #: Whether the model reads ``problem.q1`` (the end posture).
    needs_end_posture = True
    description = ("minimum commanded torque change between the end postures (Wada et al. "
                   "2001): each joint's torque rate over its strength, the fingertip and wrist "
                   "kept above the table")

    def __init__(self) -> None:
        self.params: dict[str, float] = {"knots": 4.0, "table": 1.0}
        #: The parameter points the benchmark's fit tries: with and without the table.
        self.grid: tuple[dict[str, float], ...] = ({"table": 1.0}, {"table": 0.0})

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad]; needs ``problem.q1`` and a tabulated arm."""
        p = _check_params(self, params)
        clearance = hand_clearance(problem, self.name) if p["table"] >= 0.5 else ()
        return solve_optimal_control(problem, {"commanded_torque_change": 1.0},
                                     knots=int(p["knots"]), clearance=clearance).q
