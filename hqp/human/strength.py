"""Joint strengths of the manikin's arm: the scale of the commanded torque change.

Wada et al. (2001)'s minimum *commanded* torque change prices the motor
command, not the torque: a joint moved by strong muscles changes its torque
more cheaply than a weak one. Here each joint's torque rate is divided by
its strength, the peak isometric moment of its muscle group (one value per
axis, the mean of its two directions, adult males, N m):

* wrist flexion-extension 9.65 (flexion 12.2, extension 7.1) and
  radial-ulnar deviation 10.25 (radial 11.0, ulnar 9.5): Delp, Grierson &
  Buchanan (1996), *J. Biomech.* 29(10):1371-1375, 10 males (the abstract's
  means, checked);
* shoulder flexion 70, abduction 60, rotation 40; elbow flexion 60 (flexion
  72, extension 48); forearm pronation 8 (pronation 7, supination 9): the
  experimental peak isometric moments Holzbaur, Murray & Delp (2005), *Ann.
  Biomed. Eng.* 33(6):829-840, compare their model with (males), rounded;
  recalled, not checked against the paper's figure: treat them as to within
  about 20 %;
* the clavicle's protraction and elevation: no measured sternoclavicular
  moment is tabulated there; they carry the arm as the shoulder flexors do
  and get shoulder flexion's 70 (an assumption, not a measurement).

Only the ratios between joints matter to the models: each cost term is
divided by its value along joint minimum jerk, so a common factor (a
stronger or weaker person, a female table proportional to the male one)
cancels.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType

import numpy as np

from hqp.errors import InvalidInputError

__all__ = ["JOINT_STRENGTH", "joint_strengths"]

#: Unsided joint name -> strength [N m] (the module docstring gives each source).
JOINT_STRENGTH = MappingProxyType({
    "clavicle_protraction": 70.0,
    "clavicle_elevation": 70.0,
    "shoulder_flexion": 70.0,
    "shoulder_abduction": 60.0,
    "shoulder_rotation": 40.0,
    "elbow_flexion": 60.0,
    "forearm_pronation": 8.0,
    "wrist_flexion": 9.65,
    "wrist_deviation": 10.25,
})

_SIDES = ("left_", "right_")


def joint_strengths(joints: Sequence[str]) -> np.ndarray:
    """The strengths [N m] of sided joint names (``right_elbow_flexion``, ...), shape (n,).

    Raises:
        InvalidInputError: A joint the table does not have (the spine, the
            neck, a robot that is not the manikin): pass strengths explicitly.
    """
    out, unknown = [], []
    for name in joints:
        base = next((name[len(s):] for s in _SIDES if name.startswith(s)), name)
        if base in JOINT_STRENGTH:
            out.append(JOINT_STRENGTH[base])
        else:
            unknown.append(name)
    if unknown:
        raise InvalidInputError(f"no tabulated strength for joints {unknown}; the table "
                                f"(hqp.human.strength.JOINT_STRENGTH) has the arm's "
                                f"{sorted(JOINT_STRENGTH)}; pass strengths= explicitly")
    return np.array(out, dtype=float)
