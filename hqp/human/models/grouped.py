"""A composite cost whose terms act per joint group: torque change proximal, smoothness distal.

The rest-to-rest trajectory from q0 to q1 minimising a weighted sum of
normalised terms of :mod:`hqp.human.models.transcription`, each over one
joint group of the reaching arm:

* proximal (the clavicle's protraction and elevation where the manikin has a
  shoulder girdle; shoulder flexion, abduction, rotation; elbow flexion): torque
  change ∫|τ̇_P|² dt and kinetic energy ∫ q̇_Pᵀ M_PP q̇_P dt, τ the inverse
  dynamics with gravity on the scaled manikin's segments (masses, centres
  of mass and radii of gyration of de Leva 1996, by sex, times the
  participant's mass: upper arm 2.71 / 2.55 %, forearm 1.62 / 1.38 %, hand
  0.61 / 0.56 % of body mass, male / female; :mod:`hqp.human.body`);
* distal (forearm pronation; wrist flexion, deviation): angle jerk
  ∫|q⃛_D|² dt and kinetic energy ∫ q̇_Dᵀ M_DD q̇_D dt.

The clavicle joints are proximal: they carry the whole arm, so their torques
(and its changes) are the arm's weight about the sternoclavicular joint; left
out of every group they would cost nothing, and the solver would swing the
girdle to lower the shoulder's torque change.

The hand leaves a surface and lands on one (``table`` = 1, the default): the
fingertip point (``<hand>_fingertip`` where the manikin has it, else the
palm) and the wrist (``<hand>_hand``'s origin) stay above the horizontal
floor through the lower of their rest heights
(:func:`~hqp.human.models.transcription.solve_optimal_control`'s
``clearance``): a path that sags below the chord of a reach over a table
goes through the table.

Why the split: minimum torque change with gravity lifts the hand over the
chord the way people do (the heavy segments work against gravity), but
over the light distal joints it turns the hand far more than people do;
a single weight vector over every joint trades one against the other.
Here the torque-change term is the proximal joints' rows of τ̇ only
(Uno, Kawato & Suzuki 1989 for the arm; the wrist's own torques are small
and follow smoothness, as in the minimum-jerk account of Flash & Hogan
1985). Each term is divided by its value along joint minimum jerk; the
weights are normalised to sum 1. Their inverse-optimal-control fit
(Berret et al. 2011) is the benchmark's grid search over :attr:`grid`,
trained on one participant and tested on the other.
"""

from __future__ import annotations

import numpy as np

from hqp.errors import InvalidInputError
from hqp.human.models import ReachProblem, _check_params
from hqp.human.models.transcription import solve_optimal_control

__all__ = ["DISTAL", "PROXIMAL", "GroupedComposite", "hand_clearance"]

#: The proximal joints (unsided names): the girdle (where the manikin has one), shoulder, elbow.
PROXIMAL = ("clavicle_protraction", "clavicle_elevation", "shoulder_flexion",
            "shoulder_abduction", "shoulder_rotation", "elbow_flexion")
#: The distal joints (unsided names): forearm and wrist.
DISTAL = ("forearm_pronation", "wrist_flexion", "wrist_deviation")

#: Parameter -> (term, group) of the cost.
_KEYS = {"w_proximal_torque_change": ("torque_change", "proximal"),
         "w_proximal_energy": ("energy", "proximal"),
         "w_distal_jerk": ("jerk", "distal"),
         "w_distal_energy": ("energy", "distal")}


class GroupedComposite:
    """Per-joint-group composite between the end postures (see the module docstring).

    Parameters (``params``): the weights of :data:`_KEYS` (>= 0, not all 0;
    normalised to sum 1), ``knots`` (interior spline control points) and
    ``table`` (1: the hand's points stay above the surface of its rest
    points; 0: no surface).
    """

    name = "grouped"
    #: Whether the model reads ``problem.q1`` (the end posture).
    needs_end_posture = True
    description = ("per-joint-group composite: torque change (and kinetic energy) on the "
                   "girdle, shoulder and elbow, angle jerk (and kinetic energy) on the forearm "
                   "and wrist, the fingertip and wrist kept above the table, weights fitted by "
                   "inverse optimal control")

    def __init__(self) -> None:
        self.params: dict[str, float] = {"w_proximal_torque_change": 0.5,
                                         "w_proximal_energy": 0.0,
                                         "w_distal_jerk": 0.5, "w_distal_energy": 0.0,
                                         "knots": 4.0, "table": 1.0}
        #: The weight vectors the benchmark's fit tries: the proximal share
        #: (1/2 or 3/4 of the total), a quarter of it on kinetic energy or
        #: none, and the distal share on angle jerk, energy or half each.
        self.grid: tuple[dict[str, float], ...] = tuple(
            {"w_proximal_torque_change": share * (1 - pe), "w_proximal_energy": share * pe,
             "w_distal_jerk": (1 - share) * dj, "w_distal_energy": (1 - share) * (1 - dj)}
            for share in (0.5, 0.75) for pe in (0.0, 0.25) for dj in (1.0, 0.5, 0.0))

    def groups(self, problem: ReachProblem) -> dict[str, list[str]]:
        """Group name -> the problem's moved joints in it (sided names)."""
        side = problem.hand
        out = {"proximal": [f"{side}_{n}" for n in PROXIMAL],
               "distal": [f"{side}_{n}" for n in DISTAL]}
        return {g: [n for n in names if n in (problem.joints or [])] for g, names in out.items()}

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad]; needs ``problem.q1``."""
        p = _check_params(self, params)
        groups = self.groups(problem)
        weights = {_KEYS[k]: p[k] for k in _KEYS if groups[_KEYS[k][1]]}
        groups = {g: j for g, j in groups.items() if j}
        return solve_optimal_control(problem, weights, knots=int(p["knots"]), groups=groups,
                                     clearance=self.clearance(problem) if p["table"] >= 0.5
                                     else ()).q

    def clearance(self, problem: ReachProblem) -> tuple[str, ...]:
        """The frames kept above the surface: the fingertip point (or palm) and the wrist."""
        return hand_clearance(problem, self.name)


def hand_clearance(problem: ReachProblem, model: str) -> tuple[str, ...]:
    """The frames a model's table term keeps above the surface (``model`` names it in errors).

    The fingertip point (``<hand>_fingertip`` where the manikin has it, else
    the palm) and the wrist (``<hand>_hand``).

    Raises:
        InvalidInputError: The robot has no such frames (pass ``table=0``).
    """
    side, robot = problem.hand, problem.robot
    tip = f"{side}_fingertip" if robot.model.existFrame(f"{side}_fingertip") \
        else f"{side}_palm"
    frames = (tip, f"{side}_hand")
    missing = [f for f in frames if not robot.model.existFrame(f)]
    if missing:
        raise InvalidInputError(f"the {model} model's table term keeps {list(frames)} above "
                                f"the surface, and the robot has no {missing}; pass "
                                "table=0 for a robot without a hand")
    return frames
