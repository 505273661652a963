"""The person's trunk translation and joint centres as play-back position targets.

Orientation play-back (:func:`hqp.human.playback.adapt`) puts each manikin
segment at the person's orientation; with the root fixed, the thorax still and
segment lengths that are not the person's, the hand then lands elsewhere than
the person's (see ``benchmarks/results/playback_follow/playback.md`` for the
budget). This module turns markers into the two kinds of position targets
``adapt`` can follow:

* :func:`sternum_displacement`: the sternum marker's (STRN) displacement since
  the static trial, subject-world axes [m] (``adapt(thorax_translation=...)``;
  with the thorax kept still every thorax point moves by it);
* :func:`joint_centre_targets`: the person's elbow centre (EJC, carried by the
  forearm cluster), wrist centre (WJC, carried by the hand cluster) and
  fingertip marker (SFTP, measured) relative to the thorax (origin STRN, the
  thorax axes of :mod:`hqp.human.playback.segments`), moved rigidly so that
  the person's static shoulder centre (SGTH) falls on the manikin's
  (``adapt(joint_centres=...)``). The positions are the person's own, not
  scaled: on a manikin scaled to the person
  (:func:`hqp.human.scaling.scaled_manikin`) the static elbow, wrist and
  fingertip then sit where the manikin's do, up to the scaling residuals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from hqp.errors import InvalidInputError, MarkerMissingError
from hqp.human.playback.segments import AnatomicalFrames, segment_orientations
from hqp.human.playback.vicon import MarkerData, fill_gaps
from hqp.robot import Robot

__all__ = ["JOINT_CENTRE_FRAMES", "joint_centre_targets", "sternum_displacement"]

#: Joint centre -> (the manikin frame whose origin it is, template, ``side`` filled in).
JOINT_CENTRE_FRAMES = {"elbow": "{side}_forearm", "wrist": "{side}_hand",
                       "fingertip": "{side}_fingertip"}

_SIDES = {"R": "R", "L": "L", "right": "R", "left": "L"}
_SIDE_NAMES = {"R": "right", "L": "left"}


def _side(side: str) -> str:
    if side not in _SIDES:
        raise InvalidInputError(f"side must be 'R' or 'L' (or 'right'/'left'), got {side!r}")
    return _SIDES[side]


def _subject_points(static: MarkerData, trial: MarkerData, name: str, side: str,
                    max_gap: int) -> np.ndarray:
    """A trial marker in the subject world (static thorax axes, origin static STRN) [m]."""
    if not (trial.has(name) and trial.valid(name).any()):
        raise MarkerMissingError(f"marker {name!r} is never seen in the trial", path=trial.path)
    frames = AnatomicalFrames.from_static(static, side, ("thorax",))
    if frames.subject_rotation is None:
        raise MarkerMissingError("the subject world needs STRN and both shoulder clusters in "
                                 "the static trial", path=static.path)
    raw, _ = fill_gaps(trial.marker(name), max_gap)
    return (raw - frames.subject_origin) @ frames.subject_rotation


def sternum_displacement(static: MarkerData, trial: MarkerData, side: str = "R",
                         reference: Literal["first", "static"] = "first",
                         max_gap: int = 10) -> np.ndarray:
    """The sternum marker's displacement from its static position [m], shape (k, 3).

    Args:
        static: The static calibration trial (STRN and both shoulder clusters).
        trial: A dynamic trial of the same session.
        side: Any side ("R"/"L"); only the subject world depends on the
            static trial, not on the side.
        reference: "first" (default): from STRN's first seen position in the
            trial, so that a trial starts with the trunk where the play-back
            puts it (the person sits a few centimetres elsewhere than in the
            static trial, e.g. 47 mm forward and 34 mm lower in ADL001 FR1,
            a shift the fixed-root manikin cannot make with its orientation
            held); "static": from its mean static position.
        max_gap: Longest marker gap to interpolate [frames].

    Returns:
        STRN(t) minus its reference position, subject-world axes (x forward,
        y left, z up); NaN where STRN is lost for longer than ``max_gap``.

    Raises:
        InvalidInputError: Unknown side or reference.
        MarkerMissingError: STRN or a shoulder cluster is missing.
    """
    if reference not in ("first", "static"):
        raise InvalidInputError(f"reference must be 'first' or 'static', got {reference!r}")
    p = _subject_points(static, trial, "STRN", _side(side), max_gap)
    if reference == "static":
        return p
    seen = np.isfinite(p).all(axis=1)
    return p - p[int(np.argmax(seen))]


def joint_centre_targets(robot: Robot, static: MarkerData, trial: MarkerData,
                         side: str = "R", centres: Sequence[str] = ("elbow", "wrist"),
                         max_gap: int = 10) -> dict[str, np.ndarray]:
    """The person's joint centres as ``adapt(joint_centres=...)`` targets.

    Args:
        robot: The manikin the targets are for (its shoulder centre, the
            ``<side>_upper_arm`` origin at zero girdle angles, anchors them;
            for ``"fingertip"`` it needs the ``<side>_fingertip`` frame of
            :func:`hqp.human.scaling.scaled_manikin`).
        static: The static calibration trial.
        trial: A dynamic trial of the same session.
        side: "R"/"L" (or "right"/"left").
        centres: Which of :data:`JOINT_CENTRE_FRAMES`, in level order.
        max_gap: Longest marker gap to interpolate [frames].

    Returns:
        Manikin frame -> its target in the thorax frame [m], shape (k, 3):
        ``m_shoulder + P(t) - STRN(t) - (SGTH_static - STRN_static)``, with
        ``m_shoulder`` the manikin's shoulder centre in its thorax frame (zero
        girdle angles), P the person's point and SGTH the person's static
        shoulder centre, in the static thorax axes (the trunk held still, as
        in the play-back): the person's points relative to the trunk, moved
        rigidly so that the static shoulders coincide (marker-based inverse
        kinematics, as OpenSim's, with the segment lengths of the scaled
        manikin); NaN where a carrier is lost.

    Raises:
        InvalidInputError: Unknown side or centre, or a repeated centre.
        MarkerMissingError: A marker or cluster the centres need is missing.
        FrameNotFound: The robot lacks a centre's frame.
    """
    s = _side(side)
    name = _SIDE_NAMES[s]
    centres = tuple(centres)
    unknown = [c for c in centres if c not in JOINT_CENTRE_FRAMES]
    if unknown or len(set(centres)) != len(centres) or not centres:
        raise InvalidInputError(f"centres must be distinct names of {list(JOINT_CENTRE_FRAMES)}, "
                                f"got {list(centres)}")
    frames = {c: JOINT_CENTRE_FRAMES[c].format(side=name) for c in centres}
    for frame in frames.values():
        robot.frame_id(frame)
    zero = robot.neutral()
    shoulder = robot.frame_pose(zero, "thorax").actInv(
        robot.frame_pose(zero, f"{name}_upper_arm")).translation
    segments = ("thorax", "upper_arm", "forearm", "hand")
    ref = segment_orientations(static, static, side=s, max_gap=max_gap, segments=segments,
                               world="subject", thorax="still")
    so = segment_orientations(static, trial, side=s, max_gap=max_gap, segments=segments,
                              world="subject", thorax="still")
    sgth = np.nanmedian(ref.origins["upper_arm"] - ref.origins["thorax"], axis=0)
    points = {"elbow": so.origins["forearm"], "wrist": so.origins["hand"]}
    if "fingertip" in centres:
        points["fingertip"] = _subject_points(static, trial, f"{s}FTP", s, max_gap)
    thorax_t = np.swapaxes(so.rotations["thorax"], 1, 2)
    return {frame: shoulder - sgth + np.einsum("kij,kj->ki", thorax_t,
                                               points[c] - so.origins["thorax"])
            for c, frame in frames.items()}
