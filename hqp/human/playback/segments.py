"""Segment orientations from marker clusters (calibrated anatomical systems).

The marker protocol of the UE-ADL database (Freitas & Scholz 2009) puts rigid
4-marker clusters on each segment (shoulder ``SHO1-4``, upper arm ``UAR1-4``,
forearm ``LAR1-4``, hand ``HAN1-4``, prefixed ``R``/``L``) and records the
anatomical landmarks (epicondyles ``LEP``/``MEP``, styloids ``SPR``/``SPU``,
greater tubercle ``GTH``, ...) only in a static calibration trial. This is the
calibrated anatomical systems technique (CAST, Cappozzo et al. 1995):

1. On the static trial, each segment's anatomical frame is built from the
   landmarks (below), and the segment's cluster is recorded in the same pose.
2. In each trial frame the cluster's rigid motion from the static pose is fitted
   (:func:`rigid_fit`, least squares), and the anatomical frame is carried
   along with it: ``R(t) = R_fit(t) @ R_static``, ``o(t) = R_fit(t) @ o_static +
   t_fit(t)``. Landmarks are never needed in the trial itself.

Axis convention (every segment, both sides). The *reference posture* is:
trunk upright, upper arm hanging vertically along the trunk, elbow extended,
forearm in neutral pronation-supination so that the palm faces the thigh
(thumb forward), wrist neutral, fingers pointing down. In that posture

* ``thorax``, ``shoulder``, ``upper_arm`` and ``forearm`` frames have
  **x anterior (forward), y to the subject's left, z up** (z runs along the
  segment's long axis, pointing proximally for the arm segments), i.e. they
  are aligned with the manikin world (x forward, y left, z up);
* the ``hand`` frame has **x from the wrist to the fingers** (down), **z the
  palm normal pointing out of the palm** (medially: towards +y for the right
  hand, -y for the left) and ``y = z × x`` (backward for the right hand,
  forward for the left).

So when the subject and the manikin are in the same posture, the capture's
segment rotation equals the manikin's segment-frame rotation, provided the
manikin follows the same convention at its reference posture. To get the ISB
axes (Wu et al. 2005: X anterior, Y proximal, Z right for the right side) use
``R_isb = R @ HQP_TO_ISB``.

Anatomical definitions on the static trial (landmark prefix ``S`` = side,
"R" or "L"; ``unit(v) = v / |v|``; EJC = (SLEP + SMEP)/2 elbow centre; WJC =
(SSPR + SSPU)/2 wrist centre; ``left`` = SMEP - SLEP for the right side and
SLEP - SMEP for the left, i.e. the epicondylar axis pointing to the subject's
left; ``u`` = SSPR - SSPU, ulnar to radial styloid):

* thorax (ISB uses IJ, C7, PX, T8, none of which is recorded here): y =
  unit(centroid(LSHO1-4) - centroid(RSHO1-4)); z = ``up`` made orthogonal to
  y (the lab vertical, so the static trunk is taken as upright); x = y × z.
  Origin STRN. The thorax has no cluster; with ``thorax="markers"`` (default)
  it is carried by the three points present in every frame: STRN and the two
  shoulder-cluster centroids (each centroid carried by its own cluster fit,
  so one lost shoulder marker does not lose the thorax). The shoulder
  clusters sit on the acromia and follow the shoulder girdle, so
  shoulder-girdle motion leaks into the thorax: in ADL001 the centroids are
  36 mm further apart in the trials than in the static (arms forward there),
  the 3-point fit leaves 12-14 mm RMS, and the thorax pitch swings by ~7
  degrees within a trial while STRN moves less than 5 mm. ``thorax="still"``
  keeps the static orientation instead (the trunk assumed still, as the
  protocol instructs), its origin following STRN.
* shoulder (acromion cluster ``SSHO1-4``; no anatomical landmark): the static
  thorax axes, carried by the shoulder cluster; its rotation relative to the
  thorax is the identity in the static trial and measures shoulder-girdle
  motion. Origin at the cluster centroid.
* upper_arm (ISB humerus, option 1, with the greater tubercle SGTH standing in
  for the gleno-humeral centre, which this marker set cannot locate; the
  tubercle lies ~2-3 cm lateral to it, tilting the long axis by a few
  degrees): z = unit(SGTH - EJC); x = unit(left × z) (normal to the plane
  SGTH, SLEP, SMEP, forward); y = z × x. Origin SGTH.
* forearm: z = unit(EJC - WJC); x = unit(u - (u·z) z) (from ulna to radius,
  forward in the reference posture; ISB's forearm x is 90 degrees away because
  its reference is full supination); y = z × x. Origin EJC. With
  ``pronation="hand"`` (default) the forearm's twist about z is then replaced,
  frame by frame, by the hand's (the wrist has no axial rotation): the
  mid-forearm skin cluster follows only a fraction of pronation. In ADL001 with
  the palm flat on the table the cluster alone reads 24 degrees of pronation
  and leaves the hand twisted 84 degrees about the forearm; the hand gives
  ~108. ``pronation="forearm"`` keeps the pure cluster estimate.
* hand (ISB hand uses the 3rd metacarpal; here the finger-base marker SFB,
  which sits on the metacarpal heads): x = unit(SFB - WJC); z = s ·
  unit(u × x) with s = +1 for the right hand, -1 for the left (out of the
  palm); y = z × x. Origin WJC.

Frames where a segment's cluster has fewer than 3 markers (after filling gaps
of up to ``max_gap`` frames) are NaN and counted in the report.

World frame: rotations are in the capture's lab frame by default. The UE-ADL
lab frame, read off the static trial, has x to the subject's right, y forward
and z up; ``world="subject"`` re-expresses everything in the static thorax
frame (x forward, y left, z up, origin at the static STRN), i.e. the manikin
world when the manikin faces +x.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from hqp.errors import InvalidInputError, MarkerMissingError, ShapeError
from hqp.human.playback.vicon import MarkerData, fill_gaps

__all__ = [
    "HQP_TO_ISB",
    "SEGMENTS",
    "AnatomicalFrame",
    "AnatomicalFrames",
    "SegmentOrientations",
    "SegmentReport",
    "elbow_angles",
    "elbow_flexion",
    "forearm_pronation",
    "rigid_fit",
    "segment_orientations",
]

#: Segments this module can track, trunk outwards.
SEGMENTS = ("thorax", "shoulder", "upper_arm", "forearm", "hand")

#: Right-multiply a thorax/shoulder/upper_arm/forearm rotation of this module to
#: get ISB axes (X anterior, Y proximal, Z to the right): X=x, Y=z, Z=-y.
HQP_TO_ISB = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: Smallest ratio of the second to the first singular value of the
#: cross-covariance for which the markers are taken as non-collinear.
_COLLINEAR = 1e-10


# ---------------------------------------------------------------- rigid fit
def _fit_batch(reference: np.ndarray, current: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares rigid motions from ``reference`` to each frame of ``current``.

    Args:
        reference: Marker positions, shape (m, 3); NaN rows are ignored.
        current: Positions per frame, shape (k, m, 3); NaN rows are ignored.

    Returns:
        ``(R, t, rms)``: rotations (k, 3, 3), translations (k, 3) and RMS
        residuals (k,) [position unit]; NaN for frames with fewer than 3 valid,
        non-collinear markers.
    """
    ok = ~np.isnan(current).any(axis=2) & ~np.isnan(reference).any(axis=1)[None]
    w = ok.astype(float)
    n = w.sum(axis=1)
    ref = np.where(ok[..., None], reference[None], 0.0)
    cur = np.where(ok[..., None], current, 0.0)
    denom = np.maximum(n, 1.0)[:, None]
    ref_c = ref.sum(axis=1) / denom
    cur_c = cur.sum(axis=1) / denom
    a = (ref - ref_c[:, None]) * w[..., None]
    b = (cur - cur_c[:, None]) * w[..., None]
    h = np.einsum("kmi,kmj->kij", a, b)  # sum of p q^T over markers
    u, s, vt = np.linalg.svd(h)
    v = np.swapaxes(vt, 1, 2)
    # Reflection-safe (Kabsch): flip the weakest axis if V U^T is a reflection.
    d = np.sign(np.linalg.det(v @ np.swapaxes(u, 1, 2)))
    dmat = np.tile(np.eye(3), (len(h), 1, 1))
    dmat[:, 2, 2] = d
    rot = v @ dmat @ np.swapaxes(u, 1, 2)
    trans = cur_c - np.einsum("kij,kj->ki", rot, ref_c)
    fitted = np.einsum("kij,kmj->kmi", rot, ref) + trans[:, None]
    sq = (((fitted - cur) ** 2).sum(axis=2) * w).sum(axis=1)
    rms = np.sqrt(sq / denom[:, 0])
    bad = (n < 3) | (s[:, 1] <= _COLLINEAR * np.maximum(s[:, 0], 1e-300)) | (d == 0)
    rot[bad], trans[bad], rms[bad] = np.nan, np.nan, np.nan
    return rot, trans, rms


def rigid_fit(reference: np.ndarray, current: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray] | None:
    """Least-squares rigid motion taking ``reference`` markers onto ``current``.

    Minimises ``sum_i |R @ reference[i] + t - current[i]|^2`` over rotations R
    (Kabsch / Horn, by SVD of the cross-covariance, with the reflection case
    corrected so ``det R = +1``). Markers that are NaN in either array are left
    out.

    Args:
        reference: Marker positions, shape (n, 3).
        current: The same markers in another pose, shape (n, 3).

    Returns:
        ``(R, t)`` with R shape (3, 3), t shape (3,), or None when fewer than 3
        markers are valid in both arrays or the valid ones are collinear (the
        rotation about their line is then undetermined; the caller skips the
        frame).

    Raises:
        ShapeError: The arrays are not both (n, 3).
    """
    reference = np.asarray(reference, dtype=float)
    current = np.asarray(current, dtype=float)
    if reference.ndim != 2 or reference.shape[1] != 3 or current.shape != reference.shape:
        raise ShapeError(f"rigid_fit expects two (n, 3) arrays, got {reference.shape} and "
                         f"{current.shape}")
    rot, trans, _ = _fit_batch(reference, current[None])
    if np.isnan(rot[0, 0, 0]):
        return None
    return rot[0], trans[0]


# ------------------------------------------------------- anatomical frames
def _unit(v: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(v)
    if not np.isfinite(norm) or norm < 1e-9:
        raise InvalidInputError(f"cannot build an axis from {what}: the points coincide or "
                                "are collinear in the static trial")
    return v / norm


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rotation matrix whose columns are the given (orthonormal) axes."""
    return np.column_stack([x, y, z])


@dataclass(frozen=True)
class AnatomicalFrame:
    """One segment's calibration, built on the static trial.

    Attributes:
        segment: Segment name (one of :data:`SEGMENTS`).
        carriers: The points whose rigid motion carries the frame. Each is a
            tuple of marker names: a single marker, or a cluster whose centroid
            is carried by that cluster's own rigid fit.
        carriers_static: Their static positions [m], shape (m, 3), lab frame.
        rotation: Anatomical axes in the lab frame at the static trial
            (columns x, y, z), shape (3, 3).
        origin: Origin in the lab frame at the static trial [m], shape (3,).
        landmarks: Static markers that defined the axes.
        markers_static: Static position [m] of every carrier marker, by name.
        dropped: Carrier markers left out because the static trial lacks them.
    """

    segment: str
    carriers: tuple[tuple[str, ...], ...]
    carriers_static: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    landmarks: tuple[str, ...]
    markers_static: dict[str, np.ndarray] = field(default_factory=dict)
    dropped: tuple[str, ...] = ()


def _static_points(static: MarkerData, names: Iterable[str], segment: str
                   ) -> dict[str, np.ndarray]:
    """Mean static position [m] of each marker; absent ones raise."""
    out = {}
    for name in names:
        if not static.has(name) or not static.valid(name).any():
            why = "is not in" if not static.has(name) else "is never seen in"
            raise MarkerMissingError(
                f"marker {name!r}, needed to define the {segment} frame, {why} the static "
                "trial; record it there (it is a calibration landmark) or choose fewer "
                "segments", path=static.path,
            )
        out[name] = np.nanmean(static.marker(name), axis=0)
    return out


def _cluster(side: str, stem: str) -> tuple[str, ...]:
    return tuple(f"{side}{stem}{i}" for i in range(1, 5))


def _seen(static: MarkerData, name: str) -> bool:
    return static.has(name) and bool(static.valid(name).any())


def _carrier_static(static: MarkerData, carriers: Sequence[tuple[str, ...]]
                    ) -> tuple[tuple[tuple[str, ...], ...], np.ndarray, dict[str, np.ndarray]]:
    """Carriers seen in the static, their static positions and their markers' positions.

    Markers not seen in the static trial are dropped; a centroid carrier needs
    3 markers left (a trackable cluster).
    """
    kept, points, members = [], [], {}
    for group in carriers:
        group = tuple(m for m in group if _seen(static, m))
        if not group or 1 < len(group) < 3:
            continue
        kept.append(group)
        pos = {m: np.nanmean(static.marker(m), axis=0) for m in group}
        members.update(pos)
        points.append(np.mean(list(pos.values()), axis=0))
    return tuple(kept), np.array(points).reshape(-1, 3), members


def _thorax_axes(p: dict[str, np.ndarray], up: np.ndarray) -> np.ndarray:
    right = np.mean([p[m] for m in _cluster("R", "SHO")], axis=0)
    left = np.mean([p[m] for m in _cluster("L", "SHO")], axis=0)
    y = _unit(left - right, "the shoulder-cluster centroids")
    z = _unit(up - (up @ y) * y, "the vertical 'up' (parallel to the shoulder line?)")
    return _frame(np.cross(y, z), y, z)


def _upper_arm_axes(p: dict[str, np.ndarray], s: str) -> np.ndarray:
    ejc = (p[f"{s}LEP"] + p[f"{s}MEP"]) / 2
    left = p[f"{s}MEP"] - p[f"{s}LEP"] if s == "R" else p[f"{s}LEP"] - p[f"{s}MEP"]
    z = _unit(p[f"{s}GTH"] - ejc, f"{s}GTH and the elbow centre")
    x = _unit(np.cross(left, z), f"{s}GTH, {s}LEP, {s}MEP")
    return _frame(x, np.cross(z, x), z)


def _forearm_axes(p: dict[str, np.ndarray], s: str) -> np.ndarray:
    ejc = (p[f"{s}LEP"] + p[f"{s}MEP"]) / 2
    wjc = (p[f"{s}SPR"] + p[f"{s}SPU"]) / 2
    z = _unit(ejc - wjc, "the elbow and wrist centres")
    u = p[f"{s}SPR"] - p[f"{s}SPU"]
    x = _unit(u - (u @ z) * z, f"{s}SPR, {s}SPU and the elbow centre")
    return _frame(x, np.cross(z, x), z)


def _hand_axes(p: dict[str, np.ndarray], s: str) -> np.ndarray:
    wjc = (p[f"{s}SPR"] + p[f"{s}SPU"]) / 2
    x = _unit(p[f"{s}FB"] - wjc, f"the wrist centre and {s}FB")
    sign = 1.0 if s == "R" else -1.0
    z = sign * _unit(np.cross(p[f"{s}SPR"] - p[f"{s}SPU"], x), f"{s}SPR, {s}SPU, {s}FB")
    return _frame(x, np.cross(z, x), z)


def _definition(segment: str, s: str) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """(landmarks, carriers) of a segment on side ``s``."""
    shoulders = _cluster("R", "SHO") + _cluster("L", "SHO")
    if segment == "thorax":
        return ("STRN",) + shoulders, (("STRN",), _cluster("R", "SHO"), _cluster("L", "SHO"))
    if segment == "shoulder":
        return ("STRN",) + shoulders, tuple((m,) for m in _cluster(s, "SHO"))
    if segment == "upper_arm":
        return (f"{s}GTH", f"{s}LEP", f"{s}MEP"), tuple((m,) for m in _cluster(s, "UAR"))
    if segment == "forearm":
        return ((f"{s}LEP", f"{s}MEP", f"{s}SPR", f"{s}SPU"),
                tuple((m,) for m in _cluster(s, "LAR")))
    return (f"{s}SPR", f"{s}SPU", f"{s}FB"), tuple((m,) for m in _cluster(s, "HAN"))


def _axes_and_origin(segment: str, s: str, p: dict[str, np.ndarray], up: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    if segment == "thorax":
        return _thorax_axes(p, up), p["STRN"]
    if segment == "shoulder":
        return _thorax_axes(p, up), np.mean([p[m] for m in _cluster(s, "SHO")], axis=0)
    if segment == "upper_arm":
        return _upper_arm_axes(p, s), p[f"{s}GTH"]
    if segment == "forearm":
        return _forearm_axes(p, s), (p[f"{s}LEP"] + p[f"{s}MEP"]) / 2
    return _hand_axes(p, s), (p[f"{s}SPR"] + p[f"{s}SPU"]) / 2


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class SegmentReport:
    """How well one segment was tracked in a trial.

    Attributes:
        tracked: Frames with a rotation.
        skipped: Frames left NaN (fewer than 3 usable carrier points).
        carriers: The carrier points used (tuples of marker names).
        dropped: Carrier markers never seen in the trial (or in the static),
            left out of the fit.
        filled_gaps: Marker -> gaps (row ranges) interpolated.
        long_gaps: Marker -> gaps left NaN (longer than ``max_gap`` or at the
            start/end of the trial).
        rms_residual: Mean over tracked frames of the fit's RMS residual [m]
            (cluster deformation / soft-tissue artefact; for the thorax, the
            shoulder-girdle motion relative to STRN).
        max_residual: Largest per-frame RMS residual [m].
        notes: Anything else worth knowing (e.g. where the forearm twist
            came from).
    """

    tracked: int
    skipped: int
    carriers: tuple[tuple[str, ...], ...]
    dropped: tuple[str, ...] = ()
    filled_gaps: dict[str, list[tuple[int, int]]] = field(default_factory=dict)
    long_gaps: dict[str, list[tuple[int, int]]] = field(default_factory=dict)
    rms_residual: float = float("nan")
    max_residual: float = float("nan")
    notes: tuple[str, ...] = ()


@dataclass
class SegmentOrientations:
    """Segment frames over a trial.

    Attributes:
        rate: Frame rate [Hz].
        frames: Frame numbers of the trial, shape (k,).
        side: "R" or "L", the arm tracked.
        rotations: Segment -> rotation matrices, shape (k, 3, 3): columns are
            the segment axes (see the module docstring) in the output world
            frame; NaN where the segment could not be tracked.
        origins: Segment -> origin [m], shape (k, 3), same world frame, NaN
            where untracked.
        report: Segment -> :class:`SegmentReport`.
        world: "lab" (the capture's frame) or "subject" (x forward, y left,
            z up of the subject's static thorax, origin at the static STRN).
        world_rotation: Rotation from lab coordinates to the output world,
            shape (3, 3): ``R_world = world_rotation @ R_lab``.
    """

    rate: float
    frames: np.ndarray
    side: str
    rotations: dict[str, np.ndarray]
    origins: dict[str, np.ndarray]
    report: dict[str, SegmentReport]
    world: str = "lab"
    world_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def tracked(self, segment: str) -> np.ndarray:
        """Frames where ``segment`` has a rotation, boolean shape (k,)."""
        return ~np.isnan(self.rotations[segment]).any(axis=(1, 2))

    def relative(self, parent: str, child: str) -> np.ndarray:
        """Rotation of ``child`` in ``parent``'s frame, ``R_p^T R_c``, shape (k, 3, 3)."""
        return np.swapaxes(self.rotations[parent], 1, 2) @ self.rotations[child]


@dataclass
class AnatomicalFrames:
    """The anatomical frames of one side, calibrated on a static trial.

    Build with :meth:`from_static`, then :meth:`track` any trial of the same
    session (same marker placement).

    Attributes:
        side: "R" or "L".
        frames: Segment -> :class:`AnatomicalFrame`.
        up: Lab vertical used for the thorax, unit (3,).
        subject_rotation: Static thorax axes in the lab (columns), the
            "subject" world of :meth:`track`; None if the thorax could not be
            calibrated.
        subject_origin: Static STRN [m] or None.
        static_path: The static trial's file.
    """

    side: str
    frames: dict[str, AnatomicalFrame]
    up: np.ndarray
    subject_rotation: np.ndarray | None = None
    subject_origin: np.ndarray | None = None
    static_path: Path | None = None

    @classmethod
    def from_static(cls, static: MarkerData, side: str = "R",
                    segments: Sequence[str] = SEGMENTS,
                    up: Sequence[float] = (0.0, 0.0, 1.0)) -> AnatomicalFrames:
        """Define each segment's anatomical frame on the static trial.

        Each marker's static position is its mean over the static frames (the
        subject holds still).

        Args:
            static: The static calibration trial.
            side: "R" or "L", the arm to calibrate.
            segments: Which of :data:`SEGMENTS` to calibrate.
            up: Lab vertical (Vicon's default lab frame is z up).

        Returns:
            The calibration.

        Raises:
            InvalidInputError: Unknown side or segment, or degenerate landmarks.
            MarkerMissingError: A landmark is absent from the static trial, or
                a segment has fewer than 3 carrier points in it.
        """
        side = _check_side(side)
        segments = _check_segments(segments)
        up_v = _unit(np.asarray(up, dtype=float), "'up'")
        frames = {}
        for seg in segments:
            landmarks, carriers = _definition(seg, side)
            points = _static_points(static, landmarks, seg)
            kept, ref, members = _carrier_static(static, carriers)
            if len(kept) < 3:
                missing = [m for g in carriers for m in g if not _seen(static, m)]
                raise MarkerMissingError(
                    f"the {seg} frame needs at least 3 of its carrier markers in the static "
                    f"trial; missing: {', '.join(missing)}", path=static.path,
                )
            rot, origin = _axes_and_origin(seg, side, points, up_v)
            dropped = tuple(m for g in carriers for m in g if m not in members)
            frames[seg] = AnatomicalFrame(seg, kept, ref, rot, origin, landmarks, members,
                                          dropped)
        subject_rotation = subject_origin = None
        if "thorax" in frames:
            subject_rotation, subject_origin = frames["thorax"].rotation, frames["thorax"].origin
        elif all(_seen(static, m) for m in _definition("thorax", side)[0]):
            p = _static_points(static, _definition("thorax", side)[0], "thorax")
            subject_rotation, subject_origin = _thorax_axes(p, up_v), p["STRN"]
        return cls(side, frames, up_v, subject_rotation, subject_origin, static.path)

    def track(self, trial: MarkerData, max_gap: int = 10,
              world: Literal["lab", "subject"] = "lab",
              thorax: Literal["markers", "still"] = "markers",
              pronation: Literal["hand", "forearm"] = "hand") -> SegmentOrientations:
        """Carry the anatomical frames through a trial.

        Args:
            trial: A dynamic trial of the same session.
            max_gap: Longest marker gap to interpolate linearly [frames];
                longer gaps leave the marker out of those frames.
            world: "lab" (rotations and origins in the capture frame) or
                "subject" (in the static thorax frame: x forward, y left, z up,
                origin at the static STRN).
            thorax: "markers" carries the thorax with STRN and the two
                shoulder-cluster centroids (real trunk motion, plus a few
                degrees of shoulder-girdle artefact); "still" keeps the static
                thorax orientation in every frame (the trunk assumed still, as
                the UE-ADL protocol instructs), its origin following STRN.
            pronation: Where the forearm's rotation about its own long axis
                comes from. "hand" (default): the forearm long axis is the
                cluster's, its twist is the hand's (the wrist has no axial
                rotation), because a skin cluster on the mid forearm follows
                only a fraction of pronation (see the module docstring);
                frames without a hand keep the cluster's twist. "forearm":
                the pure cluster estimate.

        Returns:
            The :class:`SegmentOrientations`.

        Raises:
            MarkerMissingError: A segment has fewer than 3 carrier points seen
                in the trial (the message names markers, segment and file).
            InvalidInputError: ``world="subject"`` without a thorax calibration.
        """
        if world not in ("lab", "subject"):
            raise InvalidInputError(f"world must be 'lab' or 'subject', got {world!r}")
        if thorax not in ("markers", "still"):
            raise InvalidInputError(f"thorax must be 'markers' or 'still', got {thorax!r}")
        if pronation not in ("hand", "forearm"):
            raise InvalidInputError(f"pronation must be 'hand' or 'forearm', got {pronation!r}")
        if world == "subject" and self.subject_rotation is None:
            raise InvalidInputError("world='subject' needs STRN and both shoulder clusters in "
                                    "the static trial")
        w_rot = np.eye(3) if world == "lab" else self.subject_rotation.T
        w_org = np.zeros(3) if world == "lab" else self.subject_origin
        rotations, origins, report = {}, {}, {}
        for seg, frame in self.frames.items():
            if seg == "thorax" and thorax == "still":
                rotations[seg], origins[seg], report[seg] = _track_still(frame, trial, max_gap)
            else:
                rotations[seg], origins[seg], report[seg] = _track_segment(frame, trial,
                                                                           max_gap)
        if pronation == "hand" and "forearm" in rotations and "hand" in rotations:
            rotations["forearm"], report["forearm"] = _twist_from_hand(
                rotations["forearm"], rotations["hand"], self.side, report["forearm"])
        for seg in rotations:
            rotations[seg] = w_rot @ rotations[seg]
            origins[seg] = (origins[seg] - w_org) @ w_rot.T
        return SegmentOrientations(trial.rate, trial.frames.copy(), self.side, rotations,
                                   origins, report, world, w_rot)


def _check_side(side: str) -> str:
    if side not in ("R", "L"):
        raise InvalidInputError(f"side must be 'R' or 'L', got {side!r}")
    return side


def _check_segments(segments: Sequence[str]) -> list[str]:
    segments = list(segments)
    bad = [s for s in segments if s not in SEGMENTS]
    if bad or not segments:
        raise InvalidInputError(f"unknown segment(s) {bad}; choose from {', '.join(SEGMENTS)}")
    return segments


def _trial_points(frame: AnatomicalFrame, trial: MarkerData, max_gap: int
                  ) -> tuple[np.ndarray, np.ndarray, list[str], dict, dict]:
    """Carrier positions in the trial (k, m, 3) and their static ones, gap-filled."""
    dropped: list[str] = list(frame.dropped)
    filled: dict[str, list[tuple[int, int]]] = {}
    long: dict[str, list[tuple[int, int]]] = {}
    points, refs = [], []
    for group, ref in zip(frame.carriers, frame.carriers_static, strict=True):
        seen = [m for m in group if trial.has(m) and trial.valid(m).any()]
        dropped += [m for m in group if m not in seen]
        tracks = {}
        for m in seen:
            tracks[m], rep = fill_gaps(trial.marker(m), max_gap)
            if rep.filled:
                filled[m] = rep.filled
            if rep.unfilled:
                long[m] = rep.unfilled
        if len(group) == 1:
            if seen:
                points.append(tracks[group[0]])
                refs.append(ref)
            continue
        if len(seen) < 3:
            continue
        # A cluster centroid: carry its static position with the fit of the
        # cluster markers seen in this trial (robust to one lost marker).
        cur = np.stack([tracks[m] for m in seen], axis=1)
        members = np.stack([frame.markers_static[m] for m in seen])
        rot, trans, _ = _fit_batch(members, cur)
        points.append(np.einsum("kij,j->ki", rot, ref) + trans)
        refs.append(ref)
    return (np.stack(points, axis=1) if points else np.empty((trial.n_frames, 0, 3)),
            np.array(refs).reshape(-1, 3), dropped, filled, long)


def _track_segment(frame: AnatomicalFrame, trial: MarkerData, max_gap: int
                   ) -> tuple[np.ndarray, np.ndarray, SegmentReport]:
    cur, ref, dropped, filled, long = _trial_points(frame, trial, max_gap)
    if cur.shape[1] < 3:
        raise MarkerMissingError(
            f"the {frame.segment} segment needs at least 3 of its markers "
            f"({', '.join(m for g in frame.carriers for m in g)}) in the trial; never seen "
            f"(here or in the static trial): {', '.join(dropped)}", path=trial.path,
        )
    rot, trans, rms = _fit_batch(ref, cur)
    rotations = rot @ frame.rotation
    origins = np.einsum("kij,j->ki", rot, frame.origin) + trans
    ok = ~np.isnan(rms)
    report = SegmentReport(
        tracked=int(ok.sum()), skipped=int((~ok).sum()), carriers=frame.carriers,
        dropped=tuple(dropped), filled_gaps=filled, long_gaps=long,
        rms_residual=float(np.mean(rms[ok])) if ok.any() else float("nan"),
        max_residual=float(np.max(rms[ok])) if ok.any() else float("nan"),
    )
    return rotations, origins, report


#: The hand frame in forearm axes in the reference posture (x down, z out of
#: the palm, i.e. medial), per side.
_HAND_IN_FOREARM = {
    "R": np.column_stack([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    "L": np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]),
}


def _twist_from_hand(forearm: np.ndarray, hand: np.ndarray, side: str,
                     report: SegmentReport) -> tuple[np.ndarray, SegmentReport]:
    """Give the forearm the hand's rotation about the forearm long axis.

    The wrist rotation ``W = R_fa^T R_hand H^T`` (H the reference hand frame
    in forearm axes) is split as ``W = T S``, T a twist about the forearm z
    axis and S a swing about an axis normal to it (flexion and deviation);
    the forearm becomes ``R_fa T``, so the wrist keeps only the swing. The
    twist is the projection of W's quaternion onto z, the same for ``T S`` and
    ``S T``.
    """
    both = np.isfinite(forearm).all(axis=(1, 2)) & np.isfinite(hand).all(axis=(1, 2))
    out = forearm.copy()
    if both.any():
        w = np.swapaxes(forearm[both], 1, 2) @ hand[both] @ _HAND_IN_FOREARM[side].T
        q = Rotation.from_matrix(w).as_quat()  # x, y, z, w
        angle = 2.0 * np.arctan2(q[:, 2], q[:, 3])
        out[both] = forearm[both] @ Rotation.from_euler("z", angle[:, None]).as_matrix()
    only = int((np.isfinite(forearm).all(axis=(1, 2)) & ~both).sum())
    note = f"twist about the long axis from the hand in {int(both.sum())} frames"
    if only:
        note += f", from the forearm cluster in {only} frames without a hand"
    return out, replace(report, notes=report.notes + (note,))


def _track_still(frame: AnatomicalFrame, trial: MarkerData, max_gap: int
                 ) -> tuple[np.ndarray, np.ndarray, SegmentReport]:
    """The thorax kept at its static orientation, its origin following STRN."""
    if not (trial.has("STRN") and trial.valid("STRN").any()):
        raise MarkerMissingError("the thorax ('still') needs STRN in the trial; it is never "
                                 "seen", path=trial.path)
    strn, gaps = fill_gaps(trial.marker("STRN"), max_gap)
    ok = ~np.isnan(strn).any(axis=1)
    rot = np.where(ok[:, None, None], frame.rotation, np.nan)
    report = SegmentReport(
        tracked=int(ok.sum()), skipped=int((~ok).sum()), carriers=(("STRN",),),
        filled_gaps={"STRN": gaps.filled} if gaps.filled else {},
        long_gaps={"STRN": gaps.unfilled} if gaps.unfilled else {},
        rms_residual=0.0, max_residual=0.0,
    )
    return rot, strn, report


def segment_orientations(static: MarkerData, trial: MarkerData, side: str = "R",
                         max_gap: int = 10, segments: Sequence[str] = SEGMENTS,
                         world: Literal["lab", "subject"] = "lab",
                         up: Sequence[float] = (0.0, 0.0, 1.0),
                         thorax: Literal["markers", "still"] = "markers",
                         pronation: Literal["hand", "forearm"] = "hand",
                         ) -> SegmentOrientations:
    """Anatomical segment orientations over a trial, calibrated on a static trial.

    Shorthand for ``AnatomicalFrames.from_static(static, side, segments,
    up).track(trial, max_gap, world, thorax, pronation)``; see the module docstring for
    the axis convention and the anatomical definitions.

    Args:
        static: Static calibration trial (landmarks and clusters).
        trial: Dynamic trial (clusters; landmarks may be absent).
        side: "R" or "L".
        max_gap: Longest marker gap to interpolate [frames].
        segments: Which of :data:`SEGMENTS` to compute.
        world: "lab" or "subject" output frame (see :meth:`AnatomicalFrames.track`).
        up: Lab vertical, unit vector (Vicon default: z up).
        thorax: "markers" or "still" (see :meth:`AnatomicalFrames.track`).
        pronation: "hand" or "forearm" (see :meth:`AnatomicalFrames.track`).

    Returns:
        The :class:`SegmentOrientations`, NaN in frames where a segment could
        not be tracked, with a per-segment report.

    Raises:
        MarkerMissingError: A landmark missing from the static trial, or a
            segment with fewer than 3 carrier markers in either trial.
        InvalidInputError: Unknown side, segment or world.
    """
    frames = AnatomicalFrames.from_static(static, side, segments, up)
    return frames.track(trial, max_gap, world, thorax, pronation)


# ------------------------------------------------------------ joint angles
def elbow_angles(upper_arm: np.ndarray, forearm: np.ndarray, side: str = "R") -> np.ndarray:
    """Elbow angles from upper-arm and forearm rotations (ISB-style sequence).

    The forearm rotation relative to the upper arm, ``R_ua^T R_fa``, is split
    into intrinsic rotations about the upper arm's -y axis (flexion), the
    floating x axis (carrying angle) and the forearm's z axis (pronation), the
    Z-X-Y sequence of Wu et al. (2005) written in this module's axes. All three
    are zero in the reference posture (elbow straight, forearm neutral, palm
    towards the thigh), so pronation here is measured from neutral, not from
    ISB's full supination (which reads -90 degrees).

    Args:
        upper_arm: Upper-arm rotations, shape (k, 3, 3) or (3, 3).
        forearm: Forearm rotations, same shape.
        side: "R" or "L": signs are mirrored so both sides read the same.

    Returns:
        Angles [rad], shape (k, 3) (or (3,)): flexion (+ flexes), carrying angle
        (+ valgus, forearm deviating laterally) and pronation (+ pronates);
        NaN where either rotation is NaN.

    Raises:
        ShapeError: Shapes differ or are not (..., 3, 3).
    """
    side = _check_side(side)
    ua = np.asarray(upper_arm, dtype=float)
    fa = np.asarray(forearm, dtype=float)
    if ua.shape != fa.shape or ua.shape[-2:] != (3, 3) or ua.ndim not in (2, 3):
        raise ShapeError(f"expected two (k, 3, 3) rotation arrays, got {ua.shape}, {fa.shape}")
    single = ua.ndim == 2
    ua, fa = ua.reshape(-1, 3, 3), fa.reshape(-1, 3, 3)
    rel = HQP_TO_ISB.T @ np.swapaxes(ua, 1, 2) @ fa @ HQP_TO_ISB
    out = np.full((len(rel), 3), np.nan)
    ok = np.isfinite(rel).all(axis=(1, 2))
    if ok.any():
        out[ok] = Rotation.from_matrix(rel[ok]).as_euler("ZXY")
    sign = np.array([1.0, -1.0, 1.0]) if side == "R" else np.array([1.0, 1.0, -1.0])
    out *= sign
    return out[0] if single else out


def elbow_flexion(upper_arm: np.ndarray, forearm: np.ndarray, side: str = "R") -> np.ndarray:
    """Elbow flexion [rad], + flexes, 0 with the elbow straight; see :func:`elbow_angles`."""
    return elbow_angles(upper_arm, forearm, side)[..., 0]


def forearm_pronation(upper_arm: np.ndarray, forearm: np.ndarray,
                      side: str = "R") -> np.ndarray:
    """Forearm pronation [rad] from neutral (thumb forward); see :func:`elbow_angles`."""
    return elbow_angles(upper_arm, forearm, side)[..., 2]
