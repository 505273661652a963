"""The shoulder girdle in play-back: the shoulder centre carried by the acromion cluster.

A manikin with a shoulder girdle (``hqp.human.manikin(girdle=True)``) can put
its shoulder joint centre where the person's is. This marker set has no
gleno-humeral landmark in the trials, so the shoulder centre is the static
trial's greater tubercle (SGTH, the stand-in of
:mod:`hqp.human.playback.segments`) carried, frame by frame, by the rigid
motion of the acromion cluster (``SSHO1-4``, the "shoulder" segment) — the
calibrated anatomical systems technique applied to a point. Its position
relative to the thorax (origin STRN, thorax axes), minus the same in the
static trial, is the shoulder centre's displacement by the girdle
(:func:`shoulder_centre_displacement`); :func:`hqp.human.playback.adapt`
plays it back with ``shoulder_centre=``, as a translation level of the
manikin's ``<side>_shoulder`` frame in its ``thorax`` frame between the trunk
and the arm segments.

With the girdle the manikin's shoulder joints are gleno-humeral (their axes
turn with the clavicle); :func:`thoracohumeral_angles` gives the humerus
relative to the thorax in the shoulder's own joint sequence, i.e. the angles
the 23-dof manikin's shoulder joints would read for the same upper arm.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from hqp.errors import InvalidInputError, MarkerMissingError
from hqp.human.playback.segments import AnatomicalFrames
from hqp.human.playback.vicon import MarkerData
from hqp.robot import Robot

__all__ = ["shoulder_centre_displacement", "shoulder_sequence_angles", "thoracohumeral_angles"]

_SIDES = {"R": "R", "L": "L", "right": "R", "left": "L"}


def _relative_centre(frames: AnatomicalFrames, trial: MarkerData, local: np.ndarray,
                     thorax: str, max_gap: int) -> np.ndarray:
    """SGTH carried by the acromion cluster, in thorax axes from STRN [m], (k, 3)."""
    so = frames.track(trial, max_gap=max_gap, world="subject", thorax=thorax)
    centre = so.origins["shoulder"] + np.einsum("kij,j->ki", so.rotations["shoulder"], local)
    return np.einsum("kji,kj->ki", so.rotations["thorax"], centre - so.origins["thorax"])


def shoulder_centre_displacement(static: MarkerData, trial: MarkerData, side: str = "R",
                                 thorax: Literal["still", "markers"] = "still",
                                 max_gap: int = 10) -> np.ndarray:
    """How far the girdle moves the shoulder centre, relative to the thorax.

    Args:
        static: The static calibration trial (STRN, both shoulder clusters,
            SGTH of ``side``).
        trial: A dynamic trial of the same session.
        side: "R"/"L" (or "right"/"left").
        thorax: The thorax frame: "still" (static orientation, origin
            following STRN: the play-back reports' default) or "markers"
            (STRN and both shoulder clusters); see
            :meth:`~hqp.human.playback.AnatomicalFrames.track`.
        max_gap: Longest marker gap to interpolate [frames].

    Returns:
        The shoulder centre's position in the thorax frame minus its mean
        static position, thorax axes (x forward, y left, z up) [m], shape
        (k, 3); NaN where the acromion cluster or STRN is lost.

    Raises:
        InvalidInputError: Unknown side or thorax option.
        MarkerMissingError: STRN, a shoulder cluster or SGTH missing.
    """
    if side not in _SIDES:
        raise InvalidInputError(f"side must be 'R' or 'L', got {side!r}")
    if thorax not in ("still", "markers"):
        raise InvalidInputError(f"thorax must be 'still' or 'markers', got {thorax!r}")
    s = _SIDES[side]
    name = f"{s}GTH"
    if not (static.has(name) and static.valid(name).any()):
        raise MarkerMissingError(f"the shoulder centre needs {name} in the static trial; it "
                                 "is never seen", path=static.path)
    frames = AnatomicalFrames.from_static(static, s, ("thorax", "shoulder"))
    if frames.subject_rotation is None:
        raise MarkerMissingError("the shoulder centre needs STRN and both shoulder clusters "
                                 "in the static trial", path=static.path)
    shoulder = frames.frames["shoulder"]
    gth = np.nanmean(static.marker(name), axis=0)
    local = shoulder.rotation.T @ (gth - shoulder.origin)
    rest = np.nanmean(_relative_centre(frames, static, local, thorax, max_gap), axis=0)
    return _relative_centre(frames, trial, local, thorax, max_gap) - rest


def shoulder_sequence_angles(relative: np.ndarray, side: str = "right") -> np.ndarray:
    """A humerus rotation split in the manikin's shoulder joint sequence [rad].

    Flexion about −y, then abduction about −x, then internal rotation about z
    (right arm; the left arm's axes mirrored), i.e. ``R = R_y(−f) R_x(−a)
    R_z(r)`` on the right. Abduction is taken in (−90°, 90°) (the Euler
    sequence's middle angle).

    Args:
        relative: Rotations of the upper arm in its parent's frame (the
            thorax, or the acromion cluster's "shoulder" segment), shape
            (k, 3, 3) or (3, 3), in the manikin's axis convention.
        side: "right" or "left" (or "R"/"L").

    Returns:
        (flexion, abduction, rotation) [rad], shape (k, 3) (or (3,)); NaN
        where ``relative`` is.

    Raises:
        InvalidInputError: Unknown side.
    """
    if side not in _SIDES:
        raise InvalidInputError(f"side must be 'right' or 'left', got {side!r}")
    rel = np.asarray(relative, dtype=float)
    single = rel.ndim == 2
    rel = rel.reshape(-1, 3, 3)
    out = np.full((len(rel), 3), np.nan)
    ok = np.isfinite(rel).all(axis=(1, 2))
    if ok.any():
        a, b, c = Rotation.from_matrix(rel[ok]).as_euler("YXZ").T
        out[ok] = np.column_stack([-a, -b, c] if _SIDES[side] == "R" else [-a, b, -c])
    return out[0] if single else out


def thoracohumeral_angles(robot: Robot, q: np.ndarray, side: str = "right") -> np.ndarray:
    """The upper arm relative to the thorax, in the shoulder's joint sequence [rad].

    The rotation ``R_thoraxᵀ R_upper_arm`` split as the manikin's shoulder
    chain (:func:`shoulder_sequence_angles`): on the 23-dof manikin these are
    its shoulder joints' values; on the girdle manikin they add the clavicle's
    rotation.

    Args:
        robot: A manikin (with or without the girdle).
        q: Configurations, shape (k, nq) or (nq,) [rad].
        side: "right" or "left" (or "R"/"L").

    Returns:
        (flexion, abduction, rotation) [rad], shape (k, 3) (or (3,)).

    Raises:
        InvalidInputError: Unknown side.
        FrameNotFound: The robot lacks the thorax or upper-arm frame.
    """
    if side not in _SIDES:
        raise InvalidInputError(f"side must be 'right' or 'left', got {side!r}")
    name = "right" if _SIDES[side] == "R" else "left"
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    qs = q.reshape(1, -1) if single else q
    rel = np.array([robot.frame_pose(qk, "thorax").rotation.T
                    @ robot.frame_pose(qk, f"{name}_upper_arm").rotation for qk in qs])
    out = shoulder_sequence_angles(rel, name)
    return out[0] if single else out
