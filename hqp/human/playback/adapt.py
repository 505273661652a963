"""Motion adaptation and play-back: captured segment orientations onto the manikin.

Paper §IV.B: the manikin mimics a capture through a stack of orientation
tasks, one level per body from the trunk outwards (thorax, head, upper arm,
forearm, hand), iterated frame by frame to the least-error posture. By
default only orientations are matched, never positions, so a subject taller
or shorter than the manikin (or with other segment proportions) plays back
without conflict: every manikin frame's orientation depends on q alone, not
on the stature. Options add position levels where orientations alone leave
the hand elsewhere than the person's: the girdle's shoulder centre
(``shoulder_centre``), the thorax's translation (``thorax_translation``) and
joint centres or markers on the arm (``joint_centres``), each with its
residual in the result.

Per frame ``t`` (warm-started from frame ``t - 1``)::

    targets R*_s = world @ R_capture_s(t) @ R_off_s     for each segment s
    repeat: dq = scheme.step(q); q = q ⊕ dq              until max|dq| <= tolerance

Because the tasks are strictly prioritised, a level only uses the joints the
levels above leave free: the shoulder's three joints match the upper arm
exactly, while the forearm (elbow flexion and pronation, 2 dof for a 3-dof
orientation) keeps a residual wherever the subject's forearm leaves the
manikin's elbow plane (carrying angle, marker artefacts). That residual is
reported per segment and frame.

Segment names and manikin frames (``side`` = "right" or "left"):

========== ====================
segment    manikin frame
========== ====================
abdomen    ``abdomen``
thorax     ``thorax``
head       ``head``
upper_arm  ``<side>_upper_arm``
forearm    ``<side>_forearm``
hand       ``<side>_hand``
========== ====================

Calibration (``calibration``): the capture's segment axes are assumed to be
the manikin's segment axes (true for :mod:`hqp.human.playback.segments`, which
builds them in the manikin's convention) unless an offset is given. A
per-segment offset ``R_off_s`` is a fixed rotation in the segment's own frame
(right-multiplied), absorbing a different axis convention or a systematic
marker misplacement:

* ``"none"``: ``R_off = I``;
* ``"first_frame"``: the first frame where the segment is tracked is taken to
  be in the manikin's ``calibration_posture`` (default: the start posture),
  ``R_off_s = R_capture_s(t0)ᵀ R_manikin_s(q_cal)``; the first frame then
  plays back onto that posture exactly (for the joints the segments
  determine);
* a mapping ``segment -> (3, 3)``: explicit offsets, e.g. from
  :func:`calibration_offsets` on a static trial held in a known posture.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from hqp.errors import (
    HqpError,
    InvalidInputError,
    NameNotFound,
    NonFiniteError,
    ShapeError,
)
from hqp.filtering import Filter
from hqp.human.metrics import LimitViolations, joint_limit_violations
from hqp.human.playback.bvh import BvhMotion, bvh_from_rotations
from hqp.human.playback.segments import SegmentOrientations
from hqp.plugins import make_scheme, make_task
from hqp.robot import Robot
from hqp.stack import Level, Stack
from hqp.task import Task

__all__ = [
    "DEFAULT_FILTER",
    "PLAYBACK_SEGMENTS",
    "PlaybackResult",
    "SegmentNotFound",
    "UntrackedSegmentError",
    "adapt",
    "calibration_offsets",
    "manikin_bvh",
    "manikin_for_subject",
    "recording_from_trajectory",
    "segment_frame",
    "segment_rotations",
]

#: Segments the manikin can play back, trunk outwards (the default level order).
PLAYBACK_SEGMENTS = ("abdomen", "thorax", "head", "upper_arm", "forearm", "hand")

_TRUNK = ("abdomen", "thorax", "head")

#: Capture segments not played back by orientation; a SegmentOrientations's
#: entries for them are left out (the girdle follows the shoulder centre).
_NOT_ON_MANIKIN = ("shoulder",)

#: Default per-level filter: damping only near a singularity (σ < 0.1 rad/rad,
#: e.g. the shoulder's gimbal lock), where an undamped Newton step would jump.
#: Damping changes the step, not the converged posture (the fixed point of the
#: iteration is the prioritised least-squares posture either way).
DEFAULT_FILTER = Filter(threshold=0.1, max_damping=0.1)


class SegmentNotFound(NameNotFound):
    """A segment name that the manikin has no frame for."""

    kind = "segment"


class UntrackedSegmentError(NonFiniteError):
    """A segment's orientations are NaN in every frame (nothing to play back)."""


# ------------------------------------------------------------------ names
def _side(side: str) -> str:
    """Normalise ``"right"``/``"R"``/``"left"``/``"L"`` to "right"/"left"."""
    key = str(side).strip().lower()
    sides = {"right": "right", "r": "right", "left": "left", "l": "left"}
    if key not in sides:
        raise InvalidInputError(f"side must be 'right' or 'left' (or 'R'/'L'), got {side!r}")
    return sides[key]


def segment_frame(segment: str, side: str = "right") -> str:
    """The manikin frame of a capture segment (see the module table).

    Args:
        segment: One of :data:`PLAYBACK_SEGMENTS`.
        side: "right" or "left" (or "R"/"L"), for the arm segments.

    Raises:
        SegmentNotFound: The manikin has no such segment.
    """
    if segment not in PLAYBACK_SEGMENTS:
        hint = ("the manikin has no shoulder girdle; leave 'shoulder' out"
                if segment in _NOT_ON_MANIKIN else "")
        raise SegmentNotFound(str(segment), PLAYBACK_SEGMENTS, hint=hint)
    return segment if segment in _TRUNK else f"{_side(side)}_{segment}"


def segment_rotations(robot: Robot, q_traj: np.ndarray, segments: Iterable[str],
                      side: str = "right") -> dict[str, np.ndarray]:
    """World rotations of manikin segment frames along a joint trajectory.

    The inverse of play-back: what a perfect capture of the manikin would give.

    Args:
        robot: The manikin.
        q_traj: Configurations, shape (k, nq) [rad].
        segments: Segment names (see :func:`segment_frame`).
        side: Arm side.

    Returns:
        Segment -> rotations, shape (k, 3, 3).
    """
    q_traj = _trajectory(robot, q_traj)
    ids = {s: robot.frame_id(segment_frame(s, side)) for s in segments}
    out = {s: np.empty((len(q_traj), 3, 3)) for s in ids}
    data = robot.model.createData()
    for t, q in enumerate(q_traj):
        pin.framesForwardKinematics(robot.model, data, q)
        for s, fid in ids.items():
            out[s][t] = data.oMf[fid].rotation
    return out


#: Each segment's parent in the manikin's tree (None for the root).
_PARENT = {"abdomen": None, "thorax": "abdomen", "head": "thorax", "upper_arm": "thorax",
           "forearm": "upper_arm", "hand": "forearm"}

#: Where a segment's BVH joint sits: the head's frame is at the eyes, which
#: move in the thorax frame as the neck turns, so its joint is the neck centre.
_JOINT_ORIGIN = {"head": "head_neck"}


def manikin_bvh(robot: Robot, q_traj: np.ndarray, rate: float,
                segments: Sequence[str] = PLAYBACK_SEGMENTS, side: str = "right",
                order: str = "ZXY") -> BvhMotion:
    """Export a manikin joint trajectory as a BVH skeleton of its segments.

    Joint names are the segment names, so ``read_bvh(path).world_rotations()``
    is directly an ``orientations`` argument of :func:`adapt`. Each joint's
    rotation is its manikin frame's world rotation; offsets are the manikin's
    segment vectors [m] (the child's joint centre in the parent's frame, at
    the first frame; constant for this tree), the root's position its frame
    origin.

    Args:
        robot: The manikin.
        q_traj: Configurations, shape (k, nq) [rad].
        rate: Frame rate [Hz].
        segments: Segments to export (a subset of :data:`PLAYBACK_SEGMENTS`);
            a segment's parent is its nearest exported ancestor, and exactly
            one must have none (e.g. include a trunk segment with the arm).
        side: Arm side.
        order: Euler channel order of the file.

    Returns:
        The :class:`~hqp.human.playback.BvhMotion` (write it with
        :func:`~hqp.human.playback.write_bvh`).

    Raises:
        SegmentNotFound: An unknown segment.
        InvalidInputError: The segments do not form one tree.
    """
    q_traj = _trajectory(robot, q_traj)
    if not (np.isfinite(rate) and rate > 0):
        raise InvalidInputError(f"rate must be > 0 [Hz], got {rate!r}")
    names = [s for s in PLAYBACK_SEGMENTS if s in set(segments)]
    for s in segments:
        segment_frame(s, side)
    parents = []
    for s in names:
        p = _PARENT[s]
        while p is not None and p not in names:
            p = _PARENT[p]
        parents.append(-1 if p is None else names.index(p))
    if parents.count(-1) != 1:
        roots = [s for s, p in zip(names, parents, strict=True) if p < 0]
        raise InvalidInputError(f"segments {names} have {len(roots)} roots {roots}; a BVH needs "
                                "one: add a trunk segment (e.g. 'thorax')")
    rotations = segment_rotations(robot, q_traj, names, side)
    first = {s: robot.frame_pose(q_traj[0], _JOINT_ORIGIN.get(s, segment_frame(s, side)))
             for s in names}
    offsets = np.zeros((len(names), 3))
    for j, s in enumerate(names):
        if parents[j] >= 0:
            parent = first[names[parents[j]]]
            offsets[j] = parent.rotation.T @ (first[s].translation - parent.translation)
    root = names[parents.index(-1)]
    frame = robot.frame_id(_JOINT_ORIGIN.get(root, segment_frame(root, side)))
    data = robot.model.createData()
    root_positions = np.empty((len(q_traj), 3))
    for t, q in enumerate(q_traj):
        pin.framesForwardKinematics(robot.model, data, q)
        root_positions[t] = data.oMf[frame].translation
    return bvh_from_rotations(names, parents, offsets, root_positions, rotations, 1.0 / rate,
                              order=order)


# ---------------------------------------------------------------- stature
def manikin_for_subject(info: Mapping[str, object] | None = None,
                        stature: float | None = None, **kwargs) -> Robot:
    """A manikin sized for a subject.

    Args:
        info: Subject metadata, e.g. :func:`hqp.human.playback.read_subject_info`'s
            dict: ``height`` [m] gives the stature, ``mass`` [kg] the body
            mass, ``gender`` ("F"/"M") the de Leva table. Missing or empty
            entries fall back to the manikin defaults.
        stature: Stature [m]; overrides ``info["height"]``.
        **kwargs: Passed on to :func:`hqp.human.manikin` (e.g. ``ranges``).

    Returns:
        The manikin. Play-back matches orientations only, so the stature
        changes the played-back hand path (its size), not the joint angles.

    Raises:
        InvalidInputError: No stature in either argument.
    """
    from hqp.human.body import manikin

    info = dict(info or {})
    height = stature if stature is not None else info.get("height")
    if height is None:
        raise InvalidInputError("no stature: pass stature=... [m] or info with a 'height' [m] "
                                "(e.g. read_subject_info(path, code))")
    if info.get("mass") is not None and "mass" not in kwargs:
        kwargs["mass"] = float(info["mass"])
    gender = str(info.get("gender") or "").strip().upper()
    if gender in ("F", "M") and "sex" not in kwargs:
        kwargs["sex"] = "female" if gender == "F" else "male"
    return manikin(stature=float(height), **kwargs)


# ----------------------------------------------------------------- result
@dataclass
class PlaybackResult:
    """A capture played back on the manikin.

    Attributes:
        q: Joint trajectory, shape (k, nq) [rad].
        segments: The segment levels, highest priority first.
        frames: Segment -> manikin frame name.
        targets: Segment -> target rotations after world mapping and
            calibration, shape (k, 3, 3), NaN where the segment is missing.
        offsets: Segment -> calibration offset ``R_off`` (3, 3).
        residual: Segment -> orientation error at the played-back posture,
            the rotation angle of ``R*ᵀ R(q)`` [rad], shape (k,); NaN where
            the segment is missing.
        missing: Segment -> frames where it was NaN and so dropped from that
            frame's stack, boolean (k,).
        skipped: Frames where no segment was available: q is held from the
            previous frame, boolean (k,).
        iterations: Steps taken per frame, shape (k,), int.
        converged: Whether max|dq| reached the tolerance, boolean (k,).
        limit_violations: Joint-limit violations along ``q``
            (:func:`hqp.human.metrics.joint_limit_violations`).
        rate: Frame rate [Hz], or None when unknown.
        side: "right" or "left".
        scheme: The scheme name.
        shoulder_target: The girdle level's shoulder-centre targets in the
            thorax frame [m], shape (k, 3), or None (no ``shoulder_centre``).
        shoulder_residual: The played-back shoulder centre's distance from
            them [m], shape (k,) (NaN where the target is), or None.
        position_target: Position level (``"thorax_translation"``: world
            frame; a ``joint_centres`` frame: thorax frame) -> its targets
            [m], shape (k, 3); empty without such levels.
        position_residual: The same levels -> the played-back point's
            distance from its target [m], shape (k,), NaN where the target is.
    """

    q: np.ndarray
    segments: tuple[str, ...]
    frames: dict[str, str]
    targets: dict[str, np.ndarray]
    offsets: dict[str, np.ndarray]
    residual: dict[str, np.ndarray]
    missing: dict[str, np.ndarray]
    skipped: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    limit_violations: LimitViolations
    rate: float | None = None
    side: str = "right"
    scheme: str = "stack"
    shoulder_target: np.ndarray | None = None
    shoulder_residual: np.ndarray | None = None
    position_target: dict[str, np.ndarray] = field(default_factory=dict)
    position_residual: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """Number of frames k."""
        return int(self.q.shape[0])

    @property
    def time(self) -> np.ndarray:
        """Time of each frame [s] from the first, shape (k,).

        Raises:
            InvalidInputError: The rate is unknown.
        """
        if self.rate is None:
            raise InvalidInputError("the play-back has no rate; pass rate=... [Hz] to adapt()")
        return np.arange(self.n_frames) / self.rate

    def median_residual(self) -> dict[str, float]:
        """Median orientation residual per segment over its present frames [rad]."""
        return {s: float(np.nanmedian(r)) if np.isfinite(r).any() else float("nan")
                for s, r in self.residual.items()}

    def joint(self, robot: Robot, name: str) -> np.ndarray:
        """One joint's trajectory by name, shape (k,) [rad]."""
        return self.q[:, robot.joint_index_v(name)].copy()

    def summary(self) -> str:
        """A few lines: residual medians, iterations, missing frames, limits."""
        med = self.median_residual()
        lines = [f"play-back of {self.n_frames} frames ({self.scheme} scheme, {self.side} side): "
                 f"{int(self.converged.sum())} converged, iterations median "
                 f"{np.median(self.iterations):g} max {int(self.iterations.max(initial=0))}, "
                 f"{int(self.skipped.sum())} frames skipped"]
        for s in self.segments:
            lines.append(f"  {s:<10s} median residual {np.degrees(med[s]):8.3f} deg, "
                         f"missing in {int(self.missing[s].sum())} frames")
        lv = self.limit_violations
        lines.append(f"  joint-limit violations: {lv.count} (worst {lv.worst:.3g} rad)")
        return "\n".join(lines)


# ------------------------------------------------------------- validation
def _trajectory(robot: Robot, q_traj) -> np.ndarray:
    q = np.asarray(q_traj, dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.nq or q.shape[0] == 0:
        raise ShapeError(f"q trajectory must have shape (k, {robot.nq}) with k >= 1, "
                         f"got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise NonFiniteError("q trajectory holds NaN/inf")
    return q


def _orientation_arrays(orientations, side: str | None
                        ) -> tuple[dict[str, np.ndarray], str | None, float | None]:
    """Unpack a dict or a SegmentOrientations into segment -> (k, 3, 3) arrays."""
    if isinstance(orientations, SegmentOrientations):
        rots = {s: r for s, r in orientations.rotations.items() if s not in _NOT_ON_MANIKIN}
        capture_side = orientations.side
        if side is not None and _side(side) != _side(capture_side):
            raise InvalidInputError(f"side={side!r} but the capture tracks side "
                                    f"{capture_side!r}")
        return rots, capture_side, float(orientations.rate)
    if not isinstance(orientations, Mapping):
        raise InvalidInputError(
            "orientations must be a mapping segment -> (k, 3, 3) rotations or a "
            f"SegmentOrientations, got {type(orientations).__name__}")
    return dict(orientations), side, None


def _check_rotations(rots: Mapping[str, object]) -> tuple[dict[str, np.ndarray], int]:
    """Validate shapes, a common k, proper rotations and at least one tracked frame."""
    arrays: dict[str, np.ndarray] = {}
    for s, r in rots.items():
        segment_frame(s)  # raises SegmentNotFound for unknown names
        a = np.asarray(r, dtype=float)
        if a.ndim != 3 or a.shape[1:] != (3, 3) or a.shape[0] == 0:
            raise ShapeError(f"orientations[{s!r}] has shape {a.shape}, expected (k, 3, 3) "
                             "with k >= 1; wrap a single rotation as R[None]")
        arrays[s] = a
    if not arrays:
        raise InvalidInputError("no segment orientations given")
    lengths = {s: a.shape[0] for s, a in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise ShapeError(f"segments have different frame counts {lengths}; they must share "
                         "one time base")
    for s, a in arrays.items():
        finite = np.isfinite(a).all(axis=(1, 2))
        if not finite.any():
            raise UntrackedSegmentError(
                f"segment {s!r} is NaN in every frame: nothing to play back; leave it out "
                "of orientations (its markers may be missing from the trial)")
        if np.any(~finite & ~np.isnan(a).any(axis=(1, 2))):
            raise NonFiniteError(f"orientations[{s!r}] holds inf; use NaN for untracked frames")
        good = a[finite]
        ortho = np.abs(np.swapaxes(good, 1, 2) @ good - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(good)
        bad = (ortho > 1e-6) | (det < 0)
        if bad.any():
            t = int(np.flatnonzero(finite)[np.argmax(bad)])
            raise InvalidInputError(
                f"orientations[{s!r}] frame {t} is not a rotation (|RᵀR − I| = "
                f"{ortho[bad][0]:.1e}, det = {det[bad][0]:.3f}); re-orthonormalise it")
    return arrays, next(iter(lengths.values()))


def _order(order: Sequence[str] | None, present: Iterable[str]) -> tuple[str, ...]:
    present = list(present)
    if order is None:
        return tuple(s for s in PLAYBACK_SEGMENTS if s in present)
    order = tuple(order)
    for s in order:
        segment_frame(s)
    if len(set(order)) != len(order):
        raise InvalidInputError(f"order repeats a segment: {order}")
    absent = [s for s in order if s not in present]
    if absent or not order:
        raise InvalidInputError(f"order names segments without orientations: {absent}; "
                                f"given: {', '.join(present)}")
    return order


# ------------------------------------------------------------ calibration
def calibration_offsets(robot: Robot, captured: Mapping[str, np.ndarray], q: np.ndarray,
                        side: str = "right") -> dict[str, np.ndarray]:
    """Per-segment offsets making a captured pose coincide with a manikin posture.

    ``R_off_s = R_captured_sᵀ R_manikin_s(q)``, so that ``R_captured_s @
    R_off_s`` is the manikin's frame rotation at ``q``: pass the result as
    ``adapt(..., calibration=offsets)``.

    Args:
        robot: The manikin.
        captured: Segment -> one rotation (3, 3) in the calibration pose (e.g.
            a static trial's mean), in the same world as the trial.
        q: The manikin posture of that pose, shape (nq,) [rad].
        side: Arm side.

    Returns:
        Segment -> offset rotation (3, 3).

    Raises:
        SegmentNotFound, ShapeError, NonFiniteError: Bad segment or rotation.
    """
    q = robot.check_configuration(q)
    out = {}
    for s, r in captured.items():
        r = np.asarray(r, dtype=float)
        if r.shape != (3, 3):
            raise ShapeError(f"captured[{s!r}] has shape {r.shape}, expected (3, 3)")
        if not np.all(np.isfinite(r)):
            raise NonFiniteError(f"captured[{s!r}] holds NaN/inf")
        out[s] = r.T @ robot.frame_pose(q, segment_frame(s, side)).rotation
    return out


def _offsets(robot: Robot, rots: dict[str, np.ndarray], order: tuple[str, ...],
             calibration, q_cal: np.ndarray, side: str, world: np.ndarray
             ) -> dict[str, np.ndarray]:
    if isinstance(calibration, str):
        if calibration == "none":
            return {s: np.eye(3) for s in order}
        if calibration == "first_frame":
            first = {}
            for s in order:
                t0 = int(np.argmax(np.isfinite(rots[s]).all(axis=(1, 2))))
                first[s] = world @ rots[s][t0]
            return calibration_offsets(robot, first, q_cal, side)
        raise InvalidInputError(f"calibration must be 'none', 'first_frame' or a mapping "
                                f"segment -> (3, 3) offset, got {calibration!r}")
    if not isinstance(calibration, Mapping):
        raise InvalidInputError("calibration must be 'none', 'first_frame' or a mapping "
                                f"segment -> (3, 3), got {type(calibration).__name__}")
    unknown = sorted(set(calibration) - set(order))
    if unknown:
        raise InvalidInputError(f"calibration offsets for segments not played back: {unknown}")
    out = {}
    for s in order:
        r = np.asarray(calibration.get(s, np.eye(3)), dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise ShapeError(f"calibration[{s!r}] must be a finite (3, 3) rotation, got "
                             f"shape {r.shape}")
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
            raise InvalidInputError(f"calibration[{s!r}] is not a rotation")
        out[s] = r
    return out


def _world(world) -> np.ndarray:
    if world is None:
        return np.eye(3)
    w = np.asarray(world, dtype=float)
    if w.shape != (3, 3) or not np.all(np.isfinite(w)) or \
            np.abs(w.T @ w - np.eye(3)).max() > 1e-6 or np.linalg.det(w) < 0:
        raise InvalidInputError(f"world must be a (3, 3) rotation from the capture's world to "
                                f"the manikin's, got {w!r}")
    return w


def _initial(robot: Robot, initial) -> np.ndarray:
    if initial is not None:
        return robot.check_configuration(initial).copy()
    try:
        from hqp.human.body import rest_configuration

        return rest_configuration(robot)
    except HqpError:  # not a manikin: start from the neutral posture
        return robot.neutral()


# -------------------------------------------------------------- play-back
def adapt(
    robot: Robot,
    orientations: Mapping[str, np.ndarray] | SegmentOrientations,
    *,
    order: Sequence[str] | None = None,
    side: str | None = None,
    rate: float | None = None,
    max_iterations: int = 50,
    tolerance: float = 1e-8,
    scheme: str = "stack",
    filter: Filter | None = DEFAULT_FILTER,
    W=None,
    calibration: Literal["none", "first_frame"] | Mapping[str, np.ndarray] = "none",
    calibration_posture: np.ndarray | None = None,
    world: np.ndarray | None = None,
    initial: np.ndarray | None = None,
    extra_levels: Sequence[Task | Sequence[Task]] = (),
    shoulder_centre: np.ndarray | None = None,
    thorax_translation: np.ndarray | None = None,
    joint_centres: Mapping[str, np.ndarray] | None = None,
) -> PlaybackResult:
    """Play captured segment orientations back on the manikin (paper §IV.B).

    Every frame is solved by iterating a stack of orientation tasks (one level
    per segment, in ``order``) to convergence, starting from the previous
    frame's posture. Segments NaN in a frame are dropped from that frame's
    stack (reported in ``missing``); a frame with no segment at all keeps the
    previous posture (``skipped``). All input is validated before the first
    frame: on error nothing is returned.

    Args:
        robot: The manikin (e.g. :func:`manikin_for_subject`); any robot with
            the frames of :func:`segment_frame` works.
        orientations: Segment -> world rotations (k, 3, 3), columns the
            segment axes in the manikin's convention, NaN where untracked; or
            a :class:`~hqp.human.playback.SegmentOrientations` (its side and rate
            are used, its ``shoulder`` entry is left out: a shoulder girdle is
            played back from the shoulder centre, ``shoulder_centre``, not
            from the acromion cluster's orientation). Use ``world="subject"``
            there so the capture's world is the manikin's.
        order: Segment levels, highest priority first; default the segments
            given, trunk outwards (:data:`PLAYBACK_SEGMENTS` order).
        side: "right"/"left" (or "R"/"L"): which manikin arm the arm
            segments drive; default the capture's side, else "right".
        rate: Frame rate [Hz] (for :attr:`PlaybackResult.time`); default the
            capture's.
        max_iterations: Most scheme steps per frame (> 0).
        tolerance: Convergence threshold on max|dq| [rad] (> 0).
        scheme: A scheme name: "stack" (default, the paper's), "hqp" (joint
            limits as hard constraints) or any plugin.
        filter: Singular-value filter of every level (:data:`DEFAULT_FILTER`);
            None for exact pseudoinverses.
        W: Joint-space metric passed to the scheme.
        calibration: "none", "first_frame" or offsets by segment (see the
            module docstring).
        calibration_posture: Manikin posture (nq,) of the first frame for
            ``calibration="first_frame"``; default ``initial``'s.
        world: Rotation (3, 3) from the capture's world axes to the manikin's
            (x forward, y left, z up); identity when None. E.g. for a
            Y-up BVH file whose subject faces +Z.
        initial: Start posture (nq,) of the first frame's iteration; default
            the manikin's rest posture (the robot's neutral one if it is not
            a manikin).
        extra_levels: Tasks appended below the segment levels, targets set by
            the caller and held, e.g. a gaze task for a capture without head
            markers. Each item is a task or a list of tasks (one level).
            Such a level may use any freedom the segments leave, including
            the thorax level's lumbar/thoracic counter-rotations (they move
            the head): put a posture task on the spine above it to keep them.
        shoulder_centre: For a manikin with a shoulder girdle
            (``manikin(girdle=True)``): the shoulder centre's displacement
            relative to the thorax since the static trial, thorax axes [m],
            shape (k, 3), NaN where unknown
            (:func:`hqp.human.playback.girdle.shoulder_centre_displacement`).
            It becomes a level ``"shoulder"`` right below the trunk segments:
            the ``<side>_shoulder`` frame's position in the ``thorax`` frame
            (a ``relative_frame`` translation task) held at its zero-girdle
            position plus the displacement. The girdle's 2 joints cannot
            follow a change of the clavicle's length: what they leave is in
            :attr:`PlaybackResult.shoulder_residual`. None (default): no such
            level (the girdle joints then follow the arm levels freely).
        thorax_translation: The thorax's displacement in the world since the
            static trial [m], shape (k, 3), NaN where unknown (e.g. the
            sternum marker's, :func:`hqp.human.playback.centres.sternum_displacement`):
            a level ``"thorax_translation"`` right below the trunk segments
            holds the ``thorax`` frame's origin at its zero-spine position
            plus the displacement. The root stays fixed: the spine's
            lumbar/thoracic pair, which the thorax orientation leaves free,
            carries the thorax. Needs ``"thorax"`` in the segments. None
            (default): no such level (the thorax origin goes where the spine
            orientations put it).
        joint_centres: Manikin frame -> its origin's position in the ``thorax``
            frame [m], shape (k, 3), NaN where unknown (e.g. the person's
            elbow, wrist and fingertip, :func:`hqp.human.playback.centres.joint_centre_targets`):
            one ``relative_frame`` translation level per frame, in the
            mapping's order, below the trunk (and shoulder) levels and above
            the arm's orientation levels, which then keep what the positions
            leave (the humerus's axial rotation, the hand's roll). A length
            the manikin's segment lacks stays as that level's residual
            (:attr:`PlaybackResult.position_residual`). None (default): no
            position level.

    Returns:
        The :class:`PlaybackResult`.

    Raises:
        ShapeError: An orientation array is not (k, 3, 3), or frame counts
            differ.
        SegmentNotFound: A segment the manikin lacks (e.g. "shoulder" in a
            plain dict, or a misspelt name).
        UntrackedSegmentError: A segment NaN in every frame.
        InvalidInputError: Non-rotation matrices, bad options.
        FrameNotFound: The robot lacks a segment's frame.
    """
    rots, capture_side, capture_rate = _orientation_arrays(orientations, side)
    side = _side(capture_side or side or "right")
    rate = capture_rate if rate is None else rate
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise InvalidInputError(f"rate must be > 0 [Hz], got {rate!r}")
    if not (isinstance(max_iterations, int | np.integer) and max_iterations > 0):
        raise InvalidInputError(f"max_iterations must be a positive int, got {max_iterations!r}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InvalidInputError(f"tolerance must be > 0 [rad], got {tolerance!r}")
    rots, k = _check_rotations(rots)
    order = _order(order, rots)
    frames = {s: segment_frame(s, side) for s in order}
    ids = {s: robot.frame_id(f) for s, f in frames.items()}  # FrameNotFound before any work
    w = _world(world)
    q0 = _initial(robot, initial)
    q_cal = q0 if calibration_posture is None else robot.check_configuration(calibration_posture)
    offsets = _offsets(robot, rots, order, calibration, q_cal, side, w)
    targets = {s: w @ rots[s] @ offsets[s] for s in order}  # NaN stays NaN
    extra = [lv if isinstance(lv, Level) else Level(lv) for lv in extra_levels]
    tasks = {s: make_task("orientation", frames[s], label=s) for s in order}
    missing = {s: ~np.isfinite(targets[s]).all(axis=(1, 2)) for s in order}
    levels = tuple(order)
    centre = None
    below = next((i for i, s in enumerate(order) if s not in _TRUNK), len(order))
    inserted: list[str] = []
    positions: dict[str, np.ndarray] = {}  # level -> (k, 3) targets [m]
    if thorax_translation is not None:
        if "thorax" not in order:
            raise InvalidInputError("thorax_translation needs the 'thorax' segment among the "
                                    f"orientations (given: {', '.join(order)})")
        positions[_THORAX_T], tasks[_THORAX_T] = _thorax_level(robot, thorax_translation, k)
        inserted.append(_THORAX_T)
    if shoulder_centre is not None:
        centre, tasks[_SHOULDER] = _shoulder_level(robot, shoulder_centre, k, side, q0)
        missing[_SHOULDER] = ~np.isfinite(centre).all(axis=1)
        inserted.append(_SHOULDER)
    for frame, target in _joint_centres(robot, joint_centres, k, set(order) | set(inserted)):
        positions[frame] = target
        tasks[frame] = make_task("relative_frame", frame, "thorax", part="translation",
                                 label=frame)
        inserted.append(frame)
    for name, target in positions.items():
        missing[name] = ~np.isfinite(target).all(axis=1)
    levels = tuple(order[:below]) + tuple(inserted) + tuple(order[below:])
    player = _Player(robot, tasks, extra, scheme, filter, W)
    player.schemes(levels)  # build (and so validate) the full stack up front

    q_traj = np.empty((k, robot.nq))
    iterations = np.zeros(k, dtype=int)
    converged = np.zeros(k, dtype=bool)
    skipped = np.all([missing[s] for s in order], axis=0)
    q = q0
    for t in range(k):
        present = tuple(s for s in levels if not missing[s][t])
        if any(s in targets for s in present):
            for s in present:
                if s == _SHOULDER:
                    tasks[s].set_target(pin.SE3(np.eye(3), centre[t]))
                elif s == _THORAX_T:
                    tasks[s].set_target(positions[s][t])
                elif s in positions:
                    tasks[s].set_target(pin.SE3(np.eye(3), positions[s][t]))
                else:
                    tasks[s].set_target(targets[s][t])
            try:
                q, iterations[t], converged[t] = player.solve(present, q, max_iterations,
                                                              tolerance)
            except HqpError as exc:  # e.g. a QP back-end failure: say where, return nothing
                exc.add_note(f"while playing back frame {t} of {k} (segments "
                             f"{', '.join(present)})")
                raise
        q_traj[t] = q
    residual = _residuals(robot, q_traj, ids, targets, missing)
    shoulder_residual = None
    if centre is not None:
        shoulder_residual = _shoulder_residual(robot, q_traj, side, centre)
        missing.pop(_SHOULDER)
    position_residual = {name: _position_residual(robot, q_traj, name, target)
                         for name, target in positions.items()}
    for name in positions:
        missing.pop(name)
    return PlaybackResult(
        q=q_traj, segments=order, frames=frames, targets=targets, offsets=offsets,
        residual=residual, missing=missing, skipped=skipped, iterations=iterations,
        converged=converged,
        limit_violations=joint_limit_violations(q_traj, robot.lower, robot.upper),
        rate=rate, side=side, scheme=scheme, shoulder_target=centre,
        shoulder_residual=shoulder_residual, position_target=positions,
        position_residual=position_residual,
    )


_SHOULDER = "shoulder"
_THORAX_T = "thorax_translation"


def _positions(value, k: int, what: str) -> np.ndarray:
    """A (k, 3) array of positions [m], NaN allowed, inf refused."""
    try:
        d = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what} must be a (k, 3) = ({k}, 3) array [m], got "
                                f"{type(value).__name__}") from None
    if d.shape != (k, 3):
        raise ShapeError(f"{what} must be (k, 3) = ({k}, 3) [m], got {d.shape}")
    if np.isinf(d).any():
        raise InvalidInputError(f"{what} holds infinite values; use NaN for unknown frames")
    return d


def _thorax_level(robot: Robot, displacement, k: int) -> tuple[np.ndarray, Task]:
    """World targets (k, 3) [m] and task of the thorax-translation level."""
    d = _positions(displacement, k, "thorax_translation")
    rest = robot.frame_pose(robot.neutral(), "thorax").translation
    return rest + d, make_task("translation", "thorax", label=_THORAX_T)


def _joint_centres(robot: Robot, centres, k: int, taken: set[str]
                   ) -> list[tuple[str, np.ndarray]]:
    """Validated ``joint_centres`` of :func:`adapt`: (frame, (k, 3) targets [m]) pairs."""
    if centres is None:
        return []
    if not isinstance(centres, Mapping):
        raise InvalidInputError("joint_centres must be a mapping manikin frame -> (k, 3) "
                                f"positions in the thorax frame [m], got {type(centres).__name__}")
    out = []
    for frame, target in centres.items():
        if not isinstance(frame, str) or frame == "thorax" or frame in taken:
            raise InvalidInputError(f"joint_centres: {frame!r} cannot be a position level (a "
                                    "frame other than 'thorax' and the segment level names)")
        robot.frame_id(frame)  # FrameNotFound before any work
        out.append((frame, _positions(target, k, f"joint_centres[{frame!r}]")))
    return out


def _position_residual(robot: Robot, q_traj: np.ndarray, level: str, target: np.ndarray
                       ) -> np.ndarray:
    """Distance [m] of a position level's point from its target, (k,), NaN if none."""
    out = np.full(len(q_traj), np.nan)
    for t, q in enumerate(q_traj):
        if np.isfinite(target[t]).all():
            if level == _THORAX_T:
                p = robot.frame_pose(q, "thorax").translation
            else:
                p = robot.frame_pose(q, "thorax").actInv(robot.frame_pose(q, level)).translation
            out[t] = float(np.linalg.norm(p - target[t]))
    return out


def _shoulder_level(robot: Robot, displacement, k: int, side: str, q0: np.ndarray
                    ) -> tuple[np.ndarray, Task]:
    """Targets (k, 3) [m] and task of the girdle's shoulder-centre level."""
    frame = f"{side}_shoulder"
    if not robot.model.existFrame(f"{side}_clavicle"):
        raise InvalidInputError(
            "shoulder_centre needs a manikin with a shoulder girdle (hqp.human.manikin("
            f"girdle=True)); this robot has no {side}_clavicle frame")
    d = _positions(displacement, k, "shoulder_centre")
    zero = q0.copy()
    for name in (f"{side}_clavicle_protraction", f"{side}_clavicle_elevation"):
        zero[robot.joint_index_v(name)] = 0.0
    rest = robot.frame_pose(zero, "thorax").actInv(robot.frame_pose(zero, frame)).translation
    task = make_task("relative_frame", frame, "thorax", part="translation", label=_SHOULDER)
    return rest + d, task


def _shoulder_residual(robot: Robot, q_traj: np.ndarray, side: str, centre: np.ndarray
                       ) -> np.ndarray:
    """Distance [m] of the played-back shoulder centre from its target, (k,), NaN if none."""
    out = np.full(len(q_traj), np.nan)
    for t, q in enumerate(q_traj):
        if np.isfinite(centre[t]).all():
            p = robot.frame_pose(q, "thorax").actInv(
                robot.frame_pose(q, f"{side}_shoulder")).translation
            out[t] = float(np.linalg.norm(p - centre[t]))
    return out


class _Player:
    """The schemes of one play-back, one per subset of present segments (cached)."""

    def __init__(self, robot: Robot, tasks: dict[str, Task], extra: list[Level], scheme: str,
                 filter: Filter | None, W) -> None:
        self.robot, self.tasks, self.extra = robot, tasks, extra
        self.name, self.filter, self.W = scheme, filter, W
        self._cache: dict[tuple[str, ...], object] = {}

    def schemes(self, present: tuple[str, ...]):
        if present not in self._cache:
            levels = [Level([self.tasks[s]], name=s) for s in present] + self.extra
            self._cache[present] = make_scheme(self.name, self.robot, Stack(levels),
                                               filter=self.filter, W=self.W)
        return self._cache[present]

    def solve(self, present: tuple[str, ...], q: np.ndarray, max_iterations: int,
              tolerance: float) -> tuple[np.ndarray, int, bool]:
        """Iterate the scheme from ``q``; returns (q, steps taken, converged)."""
        scheme = self.schemes(present)
        for it in range(1, max_iterations + 1):
            dq = scheme.step(q).dq
            q = self.robot.integrate(q, dq)
            if np.max(np.abs(dq)) <= tolerance:
                return q, it, True
        return q, max_iterations, False


def _residuals(robot: Robot, q_traj: np.ndarray, ids: dict[str, int],
               targets: dict[str, np.ndarray], missing: dict[str, np.ndarray]
               ) -> dict[str, np.ndarray]:
    """Rotation angle [rad] between each target and the played-back frame."""
    out = {s: np.full(len(q_traj), np.nan) for s in ids}
    data = robot.model.createData()
    for t, q in enumerate(q_traj):
        pin.framesForwardKinematics(robot.model, data, q)
        for s, fid in ids.items():
            if not missing[s][t]:
                rel = targets[s][t].T @ data.oMf[fid].rotation
                out[s][t] = float(np.linalg.norm(pin.log3(rel)))
    return out


# -------------------------------------------------------------- recording
_FOLLOWING = frozenset({"point", "rotation"})
"""Records (:attr:`hqp.Task.records`) of the tasks whose target follows a played-back trajectory."""


def recording_from_trajectory(robot: Robot, q_traj: np.ndarray, rate: float,
                              tasks: Stack | Sequence, *, follow: Iterable[Task] | None = None,
                              W=None, name: str = "playback"):
    """A :class:`hqp.human.simulate.Recording` of a given joint trajectory (e.g. a play-back).

    Computes, row by row, what :func:`hqp.human.simulate.simulate` records for a
    state (hand pose, gaze point, task errors, per-level and global singular
    values, manipulability), so a played-back capture and a simulation are
    analysed by the same code. Differences, since no scheme drove the motion:
    ``dq[k]`` is the displacement actually taken, ``q[k+1] ⊖ q[k]`` (the last
    row's is 0 and not ``applied``); ``residuals`` and ``step_time`` are NaN;
    the per-level reports come from an unfiltered stack scheme on ``tasks``.

    Targets: each task in ``follow`` gets, at row k, its own value at row
    k + 1 (``set_target_from_configuration``), as along a simulated
    trajectory where the target is the next sample; the other tasks (a gaze
    on the reach target, say) keep the target the caller set. The targets
    enter the orientation and gaze Jacobians, hence the singular values.

    Args:
        robot: The robot.
        q_traj: Configurations, shape (k, nq) [rad].
        rate: Sample rate [Hz]: ``time = row / rate``.
        tasks: Task levels (a :class:`~hqp.Stack` or what it accepts), e.g.
            ``[[gaze], [translation], [orientation]]`` (the paper's case 2).
            Held targets must be set. The tasks' targets are left at the last
            row's.
        follow: Tasks whose target follows the trajectory; default every
            task of the stack that records a ``"point"`` or a ``"rotation"``
            (:attr:`hqp.Task.records`: translations, orientations).
        W: Joint-space metric of the singular values (None: identity).
        name: The one movement's name.

    Returns:
        The Recording (one movement, ``k`` rows).

    Raises:
        ShapeError, NonFiniteError: A malformed trajectory.
        InvalidInputError: A bad rate, or ``follow`` names a task not in the stack.
        TargetNotSet: A held task has no target.
    """
    from hqp.human.simulate import Recording, record_kinematics

    q_traj = _trajectory(robot, q_traj)
    if not (np.isfinite(rate) and rate > 0):
        raise InvalidInputError(f"rate must be > 0 [Hz], got {rate!r}")
    stack = tasks if isinstance(tasks, Stack) else Stack(tasks)
    all_tasks = stack.tasks
    following = ([t for t in all_tasks if _FOLLOWING & t.records] if follow is None
                 else list(follow))
    if any(all(t is not u for u in all_tasks) for t in following):
        raise InvalidInputError("follow names a task that is not in tasks")
    scheme = make_scheme("stack", robot, stack, W=W)
    k, L = len(q_traj), len(stack.levels)
    P = max(lv.dim for lv in stack.levels)
    m = sum(t.dim for t in all_tasks)
    tcp = next((t for t in all_tasks if "point" in t.records), None)
    hand = next((t for t in all_tasks if "rotation" in t.records), None)
    gaze = next((t for t in all_tasks if "gaze_point" in t.records), None)
    hand_id = robot.frame_id(hand.frame) if hand is not None else None
    rec = _RecordingBuffers(k, robot, all_tasks, L, P, m)
    for row, q in enumerate(q_traj):
        for t in following:
            t.set_target_from_configuration(robot, q_traj[min(row + 1, k - 1)])
        reports = scheme.step(q).levels  # also runs robot.update(q)
        rec.levels(row, reports, P)
        Js = []
        for i, t in enumerate(all_tasks):
            term = t.evaluate(robot)
            Js.append(np.asarray(term.jacobian, dtype=float))
            rec.task_errors[row, i] = float(np.linalg.norm(term.error))
            target = getattr(t, "target", None)
            if target is not None:
                rec.target(t.label, np.asarray(target, dtype=float))[row] = target
        record_kinematics(rec, row, robot, Js, scheme.metric(q), tcp, hand_id, gaze)
        if row + 1 < k:
            rec.dq[row] = robot.difference(q, q_traj[row + 1])
    applied = np.arange(k) < k - 1
    return Recording(
        time=np.arange(k) / float(rate), q=q_traj.copy(), dq=rec.dq, applied=applied,
        movement=np.zeros(k, dtype=np.int64), settling=np.zeros(k, dtype=bool),
        hand_position=rec.hand_position, hand_rotation=rec.hand_rotation,
        gaze_point=rec.gaze_point, task_labels=[t.label for t in all_tasks],
        task_errors=rec.task_errors, targets=rec.targets,
        level_names=[lv.name for lv in stack.levels], residuals=np.full((k, L), np.nan),
        level_singular_values=rec.level_singular_values, level_damping=rec.level_damping,
        level_rank=rec.level_rank, active_bounds=np.zeros((k, L), dtype=np.int64),
        qp_iterations=np.zeros((k, L), dtype=np.int64),
        global_singular_values=rec.global_singular_values, manipulability=rec.manipulability,
        step_time=np.full(k, np.nan), movement_names=[name],
        joint_names=list(robot.joint_names),
        meta={"source": "trajectory", "rate": float(rate),
              "levels": [lv.name for lv in stack.levels],
              "follow": [t.label for t in following]},
    )


class _RecordingBuffers:
    """Preallocated per-row arrays of :func:`recording_from_trajectory`."""

    def __init__(self, k: int, robot: Robot, tasks: list[Task], L: int, P: int, m: int):
        self.k = k
        self.dq = np.zeros((k, robot.nv))
        self.hand_position = np.full((k, 3), np.nan)
        self.hand_rotation = np.full((k, 3, 3), np.nan)
        self.gaze_point = np.full((k, 3), np.nan)
        self.task_errors = np.full((k, len(tasks)), np.nan)
        self.targets: dict[str, np.ndarray] = {}
        self.level_singular_values = np.full((k, L, P), np.nan)
        self.level_damping = np.full((k, L, P), np.nan)
        self.level_rank = np.zeros((k, L), dtype=np.int64)
        self.global_singular_values = np.full((k, m), np.nan)
        self.manipulability = np.full(k, np.nan)

    def target(self, label: str, value: np.ndarray) -> np.ndarray:
        if label not in self.targets:
            self.targets[label] = np.full((self.k, *value.shape), np.nan)
        return self.targets[label]

    def levels(self, row: int, reports, P: int) -> None:
        for i, rep in enumerate(reports):
            s = np.asarray(rep.singular_values, dtype=float)[:P]
            self.level_singular_values[row, i, :s.size] = s
            d = np.asarray(rep.damping, dtype=float)[:P]
            self.level_damping[row, i, :d.size] = d
            self.level_rank[row, i] = rep.rank
