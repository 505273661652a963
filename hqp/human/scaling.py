"""The manikin scaled to a person from the markers of a static trial.

Like OpenSim's scale tool with marker pairs: each segment's length is the
distance between two points built from static-trial markers (the mean over
the static frames, the subject holding still), and the manikin is rebuilt
with those lengths (:func:`hqp.human.body.manikin_urdf`'s ``lengths``); the
masses and inertias follow from de Leva (1996) applied to the new lengths.
Marker pairs (``S`` = "R" or "L"; EJC = (SLEP + SMEP) / 2, WJC = (SSPR +
SSPU) / 2, the centres :mod:`hqp.human.playback.segments` uses):

============ ============================ ===================================
length       from                         to
============ ============================ ===================================
upper_arm    SGTH (greater tubercle)      EJC
forearm      EJC                          WJC
hand         WJC                          SFTP (fingertip)
biacromial   RGTH                         LGTH
============ ============================ ===================================

The elbow's carrying angle (the forearm's lateral deviation from the upper
arm, 24-30° in the UE-ADL static trials) is measured too
(:func:`measure_carrying_angle`) and built into the manikin's elbow
(``carrying_angle`` of :func:`hqp.human.body.manikin_urdf`): without it the
manikin's forearm cannot follow the captured one and the static wrist
centre is missed by about 12 cm.

The greater tubercle stands in for the gleno-humeral centre, as in the
segment frames (this marker set cannot locate it; the tubercle lies 2-3 cm
lateral to it, so the biacromial width is too large by about that much on
each side). The trunk (hip -> shoulder) has no marker pair (no pelvis
markers): it keeps its stature ratio. By default both arms get one length
per segment, the mean of the sides measured; ``per_side=True`` gives each arm
its own (``"right_upper_arm"``, ... of :func:`hqp.human.body.manikin_urdf`),
since a person's sides can differ by more than the marker error (ADL002's
upper arm: 257 mm right, 214 mm left). The per-side values are kept in
:attr:`SegmentScaling.per_side` either way.

The shoulder girdle (``girdle=True``, :func:`measure_clavicle`): the
clavicle vector, sternoclavicular joint centre -> shoulder centre, is
measured in the static thorax axes (the play-back's: y from the right to the
left shoulder cluster, z the lab vertical) from STRN to SGTH, the SC joint
taken 0.012 H lateral of STRN (no marker of this set locates it; the joints
flank the jugular notch); the manikin gets the mean of the two sides (left
mirrored) and each side's distance from it is its residual.

Residuals (:func:`scaling_residuals`): the scaled manikin, put in the static
trial's played-back posture, against the static landmarks in the subject
world (the static thorax frame), each relative to its shoulder centre (the
manikin's upper-arm origin against SGTH): the distance left at EJC, WJC and
the fingertip. The lengths match by construction; what remains is where the
manikin's joint chain cannot put the landmarks (the elbow's carrying angle,
a fingertip off the hand's long axis, the other side's length).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from hqp.errors import InvalidInputError, MarkerMissingError
from hqp.human.body import SEGMENT_LENGTHS, segment_lengths
from hqp.human.playback.vicon import MarkerData
from hqp.robot import Robot

__all__ = [
    "MARKER_PAIRS",
    "ClavicleScaling",
    "measure_clavicle",
    "SegmentScaling",
    "fingertip_point",
    "fingertip_in_hand",
    "measure_carrying_angle",
    "measure_segments",
    "scaled_manikin",
    "scaling_residuals",
    "static_landmarks",
]

#: Length -> (first point, second point); each point is the mean of the
#: markers named (``{s}`` is the side letter).
MARKER_PAIRS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "upper_arm": (("{s}GTH",), ("{s}LEP", "{s}MEP")),
    "forearm": (("{s}LEP", "{s}MEP"), ("{s}SPR", "{s}SPU")),
    "hand": (("{s}SPR", "{s}SPU"), ("{s}FTP",)),
}
_BIACROMIAL = (("RGTH",), ("LGTH",))
_SIDE_NAMES = {"R": "right", "L": "left"}


@dataclass(frozen=True)
class SegmentScaling:
    """Segment lengths measured on a static trial.

    Attributes:
        lengths: The lengths given to the manikin [m], by
            :data:`hqp.human.body.SEGMENT_LENGTHS` key (measured ones only).
        per_side: Side ("R"/"L") -> segment -> length measured on that side [m].
        stature_lengths: The stature-ratio lengths they replace [m] (every key).
        scale_factors: Measured over stature-ratio length, per measured key.
        unmeasured: Keys left at their stature ratio (no marker pair).
        stature: The stature the ratios used [m].
        carrying_angle: The carrying angle given to the manikin [rad], or
            None (not measured; the manikin's is 0).
        clavicle: The girdle's clavicle, or None (no girdle).
        carrying_per_side: Side ("R"/"L") -> carrying angle measured on it
            [rad] (empty when not measured).
        sides_apart: Each arm got its own lengths (``per_side`` of
            :func:`scaled_manikin`); False: both got ``lengths``.
    """

    lengths: dict[str, float]
    per_side: dict[str, dict[str, float]]
    stature_lengths: dict[str, float]
    scale_factors: dict[str, float]
    unmeasured: tuple[str, ...]
    stature: float
    carrying_angle: float | None = None
    clavicle: ClavicleScaling | None = None
    sides_apart: bool = False
    carrying_per_side: dict[str, float] = field(default_factory=dict)

    def manikin_lengths(self) -> dict[str, float]:
        """The ``lengths`` to build the manikin with [m].

        The common keys, and with :attr:`sides_apart` each measured side's arm
        segments.
        """
        out = dict(self.lengths)
        if self.sides_apart:
            for s, values in self.per_side.items():
                out.update({f"{_SIDE_NAMES[s]}_{k}": v for k, v in values.items()})
        return out

    def manikin_carrying_angle(self) -> float | dict[str, float]:
        """The ``carrying_angle`` to build the manikin with [rad].

        The mean, or with :attr:`sides_apart` one per elbow (an unmeasured
        side takes the mean).
        """
        if self.carrying_angle is None:
            return 0.0
        if not self.sides_apart:
            return self.carrying_angle
        return {name: self.carrying_per_side.get(s, self.carrying_angle)
                for s, name in _SIDE_NAMES.items()}

    def table(self) -> list[str]:
        """Markdown table rows: length, per side, used, stature ratio, factor."""
        used = "used per side [mm]" if self.sides_apart else "used [mm]"
        rows = [f"| length | right [mm] | left [mm] | {used} | from stature [mm] | factor |",
                "|---|---|---|---|---|---|"]
        for key in SEGMENT_LENGTHS:
            if key in self.lengths:
                side = [f"{1e3 * self.per_side[s][key]:.1f}" if key in self.per_side.get(s, {})
                        else "–" for s in ("R", "L")]
                value = (" / ".join(side) if self.sides_apart and key in MARKER_PAIRS
                         else f"{1e3 * self.lengths[key]:.1f}")
                rows.append(f"| {key} | {side[0]} | {side[1]} | {value} | "
                            f"{1e3 * self.stature_lengths[key]:.1f} | "
                            f"{self.scale_factors[key]:.3f} |")
            else:
                rows.append(f"| {key} | – | – | {1e3 * self.stature_lengths[key]:.1f} "
                            f"(not measured) | {1e3 * self.stature_lengths[key]:.1f} | 1 |")
        if self.carrying_angle is not None:
            side = [f"{np.degrees(self.carrying_per_side[s]):.1f}"
                    if s in self.carrying_per_side else "–" for s in ("R", "L")]
            value = (" / ".join(side) if self.sides_apart
                     else f"{np.degrees(self.carrying_angle):.1f}")
            rows.append(f"| carrying angle [deg] | {side[0]} | {side[1]} | {value} | 0 | |")
        if self.clavicle is not None:
            rows += self.clavicle.rows()
        return rows


@dataclass(frozen=True)
class ClavicleScaling:
    """The shoulder girdle's clavicle measured on a static trial.

    Attributes:
        vector: The right clavicle (SC joint centre -> shoulder centre) in
            thorax axes [m], shape (3,): the mean of the sides measured, the
            left mirrored (``clavicle`` of :func:`hqp.human.body.manikin_urdf`).
        per_side: Side ("R"/"L") -> that side's vector, mirrored to the right [m].
        residual: Side -> distance of its vector from ``vector`` [m].
        default: The stature-ratio clavicle it replaces [m]
            (:func:`hqp.human.body.default_clavicle`).
        sc_lateral: The SC joint's assumed offset lateral of STRN [m].
    """

    vector: np.ndarray
    per_side: dict[str, np.ndarray]
    residual: dict[str, float]
    default: np.ndarray
    sc_lateral: float

    def rows(self) -> list[str]:
        """Markdown table rows (same columns as :meth:`SegmentScaling.table`)."""
        def length(s):
            return f"{1e3 * np.linalg.norm(self.per_side[s]):.1f}" if s in self.per_side else "–"

        def vec(v):
            return "(" + ", ".join(f"{1e3 * c:.0f}" for c in v) + ")"

        rows = [f"| clavicle SC–shoulder centre | {length('R')} | {length('L')} | "
                f"{1e3 * np.linalg.norm(self.vector):.1f} | "
                f"{1e3 * np.linalg.norm(self.default):.1f} | "
                f"{np.linalg.norm(self.vector) / np.linalg.norm(self.default):.3f} |"]
        sides = [f"{vec(self.per_side[s])}, residual {1e3 * self.residual[s]:.1f}"
                 if s in self.per_side else "–" for s in ("R", "L")]
        rows.append(f"| clavicle vector (x fwd, y left, z up) [mm] | {sides[0]} | {sides[1]} | "
                    f"{vec(self.vector)} | {vec(self.default)} | |")
        return rows


def _point(static: MarkerData, names: Sequence[str], side: str) -> np.ndarray:
    """Mean static position [m] of the markers ``names`` (side filled in)."""
    out = []
    for template in names:
        name = template.format(s=side)
        if not static.has(name) or not static.valid(name).any():
            raise MarkerMissingError(
                f"marker {name!r}, needed to scale the manikin, is not seen in the static "
                "trial; scale from the other side (sides=...) or keep the stature manikin",
                path=static.path)
        out.append(np.nanmean(static.marker(name), axis=0))
    return np.mean(out, axis=0)


def static_landmarks(static: MarkerData, side: str) -> dict[str, np.ndarray]:
    """Static shoulder (SGTH), EJC, WJC and fingertip (SFTP) [m], lab frame.

    Raises:
        MarkerMissingError: A landmark is not seen in the static trial.
        InvalidInputError: ``side`` is not "R" or "L".
    """
    if side not in _SIDE_NAMES:
        raise InvalidInputError(f"side must be 'R' or 'L', got {side!r}")
    return {"shoulder": _point(static, ("{s}GTH",), side),
            "elbow": _point(static, ("{s}LEP", "{s}MEP"), side),
            "wrist": _point(static, ("{s}SPR", "{s}SPU"), side),
            "fingertip": _point(static, ("{s}FTP",), side)}


def measure_segments(static: MarkerData, stature: float,
                     sides: Sequence[str] = ("R", "L")) -> SegmentScaling:
    """Segment lengths from the static trial's marker pairs (:data:`MARKER_PAIRS`).

    Args:
        static: The static calibration trial.
        stature: The subject's stature [m] (for the unmeasured trunk and the
            scale factors).
        sides: Arms to measure; the manikin gets the mean of their lengths.
            The biacromial width needs both.

    Returns:
        The :class:`SegmentScaling`.

    Raises:
        MarkerMissingError: A marker of a pair is not seen.
        InvalidInputError: No or an unknown side.
    """
    sides = tuple(sides)
    if not sides or any(s not in _SIDE_NAMES for s in sides) or len(set(sides)) != len(sides):
        raise InvalidInputError(f"sides must be distinct 'R'/'L' letters, got {sides!r}")
    default = segment_lengths(stature)
    per_side: dict[str, dict[str, float]] = {}
    for s in sides:
        per_side[s] = {key: float(np.linalg.norm(_point(static, a, s) - _point(static, b, s)))
                       for key, (a, b) in MARKER_PAIRS.items()}
    lengths = {key: float(np.mean([per_side[s][key] for s in sides])) for key in MARKER_PAIRS}
    if set(sides) == {"R", "L"}:
        lengths["biacromial"] = float(np.linalg.norm(_point(static, _BIACROMIAL[0], "R")
                                                     - _point(static, _BIACROMIAL[1], "L")))
    unmeasured = tuple(k for k in SEGMENT_LENGTHS if k not in lengths)
    return SegmentScaling(lengths=lengths, per_side=per_side, stature_lengths=default,
                          scale_factors={k: v / default[k] for k, v in lengths.items()},
                          unmeasured=unmeasured, stature=float(stature))


def measure_clavicle(static: MarkerData, stature: float,
                     sides: Sequence[str] = ("R", "L"),
                     biacromial: float | None = None) -> ClavicleScaling:
    """The clavicle vector (SC joint centre -> shoulder centre) from a static trial.

    Both points in the static thorax axes of :mod:`hqp.human.playback.segments`
    (origin STRN): the shoulder centre is SGTH (as everywhere in the
    play-back), the SC joint centre STRN moved 0.012 H laterally (the
    manikin's default SC offset; see the module docstring).

    Args:
        static: The static calibration trial (STRN, both shoulder clusters,
            SGTH of each side in ``sides``).
        stature: The subject's stature [m] (the SC offset and the default).
        sides: Sides measured; the result is their mean (left mirrored).
        biacromial: Shoulder-centre distance for the default clavicle [m];
            default its stature ratio.

    Returns:
        The :class:`ClavicleScaling`.

    Raises:
        MarkerMissingError: STRN, a shoulder cluster or an SGTH is not seen.
        InvalidInputError: No or an unknown side.
    """
    from hqp.human.body import _SC_LATERAL, default_clavicle
    from hqp.human.playback.segments import AnatomicalFrames

    sides = tuple(sides)
    if not sides or any(s not in _SIDE_NAMES for s in sides) or len(set(sides)) != len(sides):
        raise InvalidInputError(f"sides must be distinct 'R'/'L' letters, got {sides!r}")
    frames = AnatomicalFrames.from_static(static, "R", ("thorax",))
    if frames.subject_rotation is None:
        raise MarkerMissingError("the clavicle needs STRN and both shoulder clusters in the "
                                 "static trial", path=static.path)
    axes, origin = frames.subject_rotation, frames.subject_origin
    lateral = _SC_LATERAL * float(stature)
    mirror = np.array([1.0, -1.0, 1.0])
    per_side = {}
    for s in sides:
        gth = axes.T @ (_point(static, ("{s}GTH",), s) - origin)
        sign = -1.0 if s == "R" else 1.0
        vector = gth - np.array([0.0, sign * lateral, 0.0])
        per_side[s] = vector if s == "R" else mirror * vector
    mean = np.mean(list(per_side.values()), axis=0)
    return ClavicleScaling(vector=mean, per_side=per_side,
                           residual={s: float(np.linalg.norm(v - mean))
                                     for s, v in per_side.items()},
                           default=default_clavicle(float(stature), biacromial),
                           sc_lateral=lateral)


def measure_carrying_angle(static: MarkerData, sides: Sequence[str] = ("R", "L")
                           ) -> dict[str, float]:
    """The elbow's carrying angle [rad] in the static trial, per side.

    The X angle of the elbow's Z-X-Y decomposition
    (:func:`hqp.human.playback.elbow_angles`) of the static segment frames,
    mean over the static frames; positive is valgus.

    Raises:
        MarkerMissingError: A landmark or cluster of the arm is missing.
    """
    from hqp.human.playback.segments import elbow_angles, segment_orientations

    out = {}
    for side in sides:
        so = segment_orientations(static, static, side=side, world="subject", thorax="still",
                                  segments=("thorax", "upper_arm", "forearm", "hand"))
        angles = elbow_angles(so.rotations["upper_arm"], so.rotations["forearm"], side)
        out[side] = float(np.nanmean(angles[:, 1]))
    return out


def fingertip_in_hand(static: MarkerData, side: str) -> np.ndarray:
    """The fingertip marker (SFTP) in the static trial's hand frame [m], shape (3,).

    The hand frame is the play-back's (:mod:`hqp.human.playback.segments`:
    origin WJC, x to the finger base, z out of the palm), which the manikin's
    hand frame is matched to, so the point is where the person's fingertip
    marker sits on the manikin's hand (``fingertips`` of
    :func:`hqp.human.body.manikin_urdf`).

    Raises:
        MarkerMissingError: A hand landmark or the fingertip marker is missing.
        InvalidInputError: ``side`` is not "R" or "L".
    """
    from hqp.human.playback.segments import _hand_axes

    if side not in _SIDE_NAMES:
        raise InvalidInputError(f"side must be 'R' or 'L', got {side!r}")
    p = {name.format(s=side): _point(static, (name,), side)
         for name in ("{s}SPR", "{s}SPU", "{s}FB", "{s}FTP")}
    wrist = (p[f"{side}SPR"] + p[f"{side}SPU"]) / 2
    return _hand_axes(p, side).T @ (p[f"{side}FTP"] - wrist)


def scaled_manikin(static: MarkerData, info: Mapping[str, object] | None = None,
                   stature: float | None = None, sides: Sequence[str] = ("R", "L"),
                   carrying: bool = True, fingertips: bool = True, girdle: bool = False,
                   per_side: bool = False, **kwargs) -> tuple[Robot, SegmentScaling]:
    """The manikin with the segment lengths of a static trial.

    Args:
        static: The static calibration trial.
        info: Subject metadata (:func:`hqp.human.playback.read_subject_info`):
            height, mass and gender, as for
            :func:`hqp.human.playback.manikin_for_subject`.
        stature: Stature [m]; overrides ``info["height"]``.
        sides: Arms measured (see :func:`measure_segments`).
        carrying: Also give the manikin the static trial's carrying angle
            (:func:`measure_carrying_angle`, mean of ``sides``, or one per
            elbow with ``per_side``; default), so
            that its forearm can follow the captured one's deviation from the
            upper arm (stored in ``scaling.carrying_angle``); False keeps the
            manikin's straight elbow.
        fingertips: Also attach each measured side's fingertip marker to the
            manikin's hand (:func:`fingertip_in_hand`; frames
            ``<side>_fingertip``, which :func:`fingertip_point` then uses;
            default); False leaves the hand without them.
        girdle: Also give the manikin a shoulder girdle whose clavicle is
            measured on the static trial (:func:`measure_clavicle`, mean of
            ``sides``; stored in ``scaling.clavicle``); False (default): the
            23-dof manikin.
        per_side: Give each measured arm its own segment lengths and
            carrying angle (:meth:`SegmentScaling.manikin_lengths`,
            :meth:`SegmentScaling.manikin_carrying_angle`); False (default):
            both arms get the mean of ``sides``.
        **kwargs: Passed on to :func:`hqp.human.manikin` (not ``lengths``
            nor ``clavicle``).

    Returns:
        ``(robot, scaling)``.

    Raises:
        InvalidInputError: No stature, or ``lengths`` in kwargs.
        MarkerMissingError: A marker of a pair is not seen.
    """
    from hqp.human.playback.adapt import manikin_for_subject

    for given in ("lengths", "clavicle"):
        if given in kwargs:
            raise InvalidInputError(f"scaled_manikin measures {given} itself; call "
                                    f"hqp.human.manikin({given}=...) to give it")
    height = stature if stature is not None else (info or {}).get("height")
    if height is None:
        raise InvalidInputError("no stature: pass stature=... [m] or info with a 'height' [m]")
    if not isinstance(per_side, bool | np.bool_):
        raise InvalidInputError(f"per_side must be True or False, got {per_side!r}")
    scaling = replace(measure_segments(static, float(height), sides), sides_apart=bool(per_side))
    if carrying:
        angles = measure_carrying_angle(static, sides)
        scaling = replace(scaling, carrying_angle=float(np.mean(list(angles.values()))),
                          carrying_per_side=angles)
        kwargs["carrying_angle"] = scaling.manikin_carrying_angle()
    if fingertips:
        kwargs["fingertips"] = {_SIDE_NAMES[s]: fingertip_in_hand(static, s) for s in sides}
    if girdle:
        clavicle = measure_clavicle(static, float(height), sides,
                                    biacromial=scaling.lengths.get("biacromial"))
        scaling = replace(scaling, clavicle=clavicle)
        kwargs["girdle"], kwargs["clavicle"] = True, clavicle.vector
    robot = manikin_for_subject(info, stature=float(height), lengths=scaling.manikin_lengths(),
                                **kwargs)
    return robot, scaling


def fingertip_point(robot: Robot, q: np.ndarray, side: str = "right",
                    local: np.ndarray | None = None) -> np.ndarray:
    """The manikin's fingertip [m], world frame, shape (3,).

    Args:
        robot: The manikin.
        q: Configuration (nq,) [rad].
        side: "right" or "left".
        local: The fingertip in the hand frame [m] (3,); default the
            robot's ``<side>_fingertip`` frame where it has one (the person's
            marker, :func:`scaled_manikin`), else the hand length along the
            hand's x axis (wrist -> fingers), i.e. the palm frame's offset
            divided by 0.4 along x.
    """
    if local is None and robot.model.existFrame(f"{side}_fingertip"):
        return robot.frame_pose(q, f"{side}_fingertip").translation.copy()
    hand = robot.frame_pose(q, f"{side}_hand")
    if local is None:
        palm = robot.frame_pose(q, f"{side}_palm")
        along = hand.rotation.T @ (palm.translation - hand.translation)
        local = np.array([along[0] / 0.4, 0.0, 0.0])
    return hand.translation + hand.rotation @ np.asarray(local, dtype=float)


@dataclass(frozen=True)
class ScalingResiduals:
    """Landmark distances between a manikin posture and a static trial.

    Attributes:
        distance: Landmark ("elbow", "wrist", "fingertip") -> distance [m],
            each point relative to its shoulder centre.
        lengths: Manikin segment lengths used [m].
        side: "R" or "L".
    """

    distance: dict[str, float]
    lengths: dict[str, float] = field(default_factory=dict)
    side: str = "R"


def scaling_residuals(robot: Robot, static: MarkerData, q: np.ndarray, side: str,
                      world_rotation: np.ndarray) -> ScalingResiduals:
    """How far the manikin at ``q`` puts the static landmarks (see the module docstring).

    Args:
        robot: The (scaled) manikin.
        static: The static trial.
        q: The manikin's posture for the static trial (nq,) [rad], e.g. the
            static trial played back on it.
        side: "R" or "L".
        world_rotation: Lab -> manikin-world rotation (3, 3) of the play-back
            (``SegmentOrientations.world_rotation``).

    Returns:
        The :class:`ScalingResiduals`.
    """
    marks = static_landmarks(static, side)
    w = np.asarray(world_rotation, dtype=float)
    s = _SIDE_NAMES[side]
    model = {"shoulder": robot.frame_pose(q, f"{s}_upper_arm").translation,
             "elbow": robot.frame_pose(q, f"{s}_forearm").translation,
             "wrist": robot.frame_pose(q, f"{s}_hand").translation,
             "fingertip": fingertip_point(robot, q, s)}
    distance = {}
    for name in ("elbow", "wrist", "fingertip"):
        measured = w @ (marks[name] - marks["shoulder"])
        distance[name] = float(np.linalg.norm(model[name] - model["shoulder"] - measured))
    hand = robot.frame_pose(q, f"{s}_hand")
    lengths = {"upper_arm": float(np.linalg.norm(model["elbow"] - model["shoulder"])),
               "forearm": float(np.linalg.norm(model["wrist"] - model["elbow"])),
               "hand": float(np.linalg.norm(model["fingertip"] - hand.translation))}
    return ScalingResiduals(distance, lengths, side)
