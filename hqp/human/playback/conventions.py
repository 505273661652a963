"""The UE-ADL lab's joint-angle conventions, mapped onto the manikin's joints.

The lab's ``*angles.csv`` files (one column per angle, degrees, from movement
onset to offset) do not document their conventions. The table
:data:`UE_ADL_ANGLES` states, for each compared column, which manikin joint it
is compared with and how the manikin's angle is turned into the lab's:

``lab = sign * (q_joint - zero)``, in degrees, where ``zero`` is the joint's
value in the played-back static trial (``zero="static"``) or 0
(``zero="none"``), and ``twist`` names the forearm-twist source of the
play-back it is read from (``pronation=`` of
:func:`hqp.human.playback.segment_orientations`).

How the entries were established (ADL001 and ADL002, all 40 reaching trials,
``python -m hqp_benchmarks playback --data ../shared/data/ue-adl --subjects
ADL001 ADL002 --trials all``, ``benchmarks/results/playback/playback.md``):

* elbow flexion: same sign, zero at the static trial (r >= 0.97 on every trial,
  RMS 1-8 degrees once static-referred). This fixes the lab's zero as the
  static posture (the lab's angles are 0 in its calibration).
* forearm pronation-supination: **opposite sign** (the lab's is supination
  positive), zero at the static trial, and the twist of the **forearm
  cluster** (``twist="forearm"``), not the hand's: the lab's amplitude is the
  cluster's (a mid-forearm skin cluster follows only part of the radius'
  rotation) and its values match the cluster twist within a few degrees RMS,
  (converted: r 0.44-0.97, RMS 3-14 degrees on all 42 trials), while the
  hand-derived twist is ~3 times larger and, in the across reaches,
  mixes in wrist motion (its correlation with the lab's falls to about 0). The
  per-trial swing of r reported before came from comparing the lab's
  cluster-based angle with the hand-derived twist (plus the lab's small
  amplitude, 2-9 degrees of standard deviation per trial, which makes r
  sensitive to a few degrees of disagreement).
* shoulder: the manikin's shoulder is flexion, abduction, rotation (in that
  order); the lab's columns are horizontal abduction-adduction,
  flexion-extension and internal-external rotation. Flexion and rotation share
  the lab's sign, abduction has the opposite one. The lab's flexion zero is
  not the static trial's (a constant offset of -20 to -25 degrees remains:
  the decompositions differ); no offset is fitted.
* wrist: the lab's wrist angles are compared with the manikin's wrist joints
  for completeness; their sign is not consistent across trials and sides
  (the hand frame of the lab is not documented), so no convention here
  matches them like for like (see the report). Nor does any constant axis:
  the axis of the forearm -> hand rotation that best correlates with a lab
  wrist column on one participant (r 0.93-0.94 there) gives r 0.30-0.80 on
  the other, and in a reach every angle moves with every other, so a high r
  does not single out an axis.

The sign is the same for both sides: the manikin's left joints are mirrored
so that a positive angle means the same anatomical motion on either side, and
so are the lab's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from hqp.errors import InvalidInputError

__all__ = ["UE_ADL_ANGLES", "LabAngle", "lab_angle"]


@dataclass(frozen=True)
class LabAngle:
    """How one lab column relates to a manikin joint.

    Attributes:
        column: The ``*angles.csv`` column name.
        joint: Manikin joint without the side prefix (e.g. "elbow_flexion").
        sign: +1 or -1: lab = sign * (manikin - zero).
        zero: "static" (the played-back static trial's value) or "none".
        twist: Forearm-twist source of the play-back compared ("hand" or
            "forearm", the ``pronation=`` option of segment_orientations).
        resolved: Whether the convention is established (r consistent across
            trials and sides); False for the wrist.
    """

    column: str
    joint: str
    sign: float
    zero: Literal["static", "none"] = "static"
    twist: Literal["hand", "forearm"] = "hand"
    resolved: bool = True

    def manikin_joint(self, side: str) -> str:
        """The manikin joint name for ``side`` ("R"/"L" or "right"/"left")."""
        prefix = {"R": "right", "L": "left", "right": "right", "left": "left"}.get(side)
        if prefix is None:
            raise InvalidInputError(f"side must be 'R', 'L', 'right' or 'left', got {side!r}")
        return f"{prefix}_{self.joint}"


#: Lab column -> convention (see the module docstring for the evidence).
UE_ADL_ANGLES: dict[str, LabAngle] = {
    a.column: a for a in (
        LabAngle("elbow flexion-extension", "elbow_flexion", +1.0),
        LabAngle("forearm pronation-supination", "forearm_pronation", -1.0, twist="forearm"),
        LabAngle("Shoulder flexion-extension", "shoulder_flexion", +1.0),
        LabAngle("Shoulder horiz abd-adduction", "shoulder_abduction", -1.0),
        LabAngle("Shoulder internal-external rotation", "shoulder_rotation", +1.0),
        LabAngle("wrist flexion-extension", "wrist_flexion", +1.0, resolved=False),
        LabAngle("wrist radial-ulnar deviation", "wrist_deviation", +1.0, resolved=False),
    )
}


def lab_angle(convention: LabAngle, q_deg: np.ndarray, static_deg: float) -> np.ndarray:
    """A manikin joint angle expressed in the lab's convention [deg].

    Args:
        convention: The column's :class:`LabAngle`.
        q_deg: The manikin joint's angle over the frames [deg], shape (k,).
        static_deg: Its value in the played-back static trial [deg].

    Returns:
        ``sign * (q_deg - zero)`` [deg], shape (k,).
    """
    zero = static_deg if convention.zero == "static" else 0.0
    return convention.sign * (np.asarray(q_deg, dtype=float) - zero)
