"""Simulated against captured: hand-path distance and end posture.

Paths are compared in the manikin's thorax frame at onset (for the played-back
capture, whose thorax is held still, this is the subject's static thorax
frame: x forward, y left, z up), each relative to its start point, resampled
at ``n`` points of equal arc length, point to point.
"""

from __future__ import annotations

import numpy as np

import hqp

#: Points of the arc-length resampling.
SAMPLES = 100


def resample_arc_length(path: np.ndarray, n: int = SAMPLES) -> np.ndarray:
    """A path resampled at ``n`` points equally spaced along its length.

    Args:
        path: Positions (k, 3) [m], k >= 2.
        n: Number of output points (>= 2).

    Returns:
        (n, 3) [m]; the first and last points are the path's. A path of zero
        length gives ``n`` copies of its start.

    Raises:
        hqp.errors.ShapeError: ``path`` is not (k >= 2, 3).
        hqp.errors.InvalidInputError: Non-finite points or n < 2.
    """
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise hqp.errors.ShapeError(f"path must have shape (k >= 2, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise hqp.errors.InvalidInputError("path has non-finite points; drop or fill them first")
    if n < 2:
        raise hqp.errors.InvalidInputError(f"n must be >= 2, got {n}")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] <= 0.0:
        return np.repeat(p[:1], n, axis=0)
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, p[:, a]) for a in range(3)], axis=1)


def in_frame(path: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """``path`` (k, 3) relative to its start, in the frame of ``rotation`` (3, 3) [m]."""
    p = np.asarray(path, dtype=float)
    return (p - p[0]) @ np.asarray(rotation, dtype=float)


def path_distance(a: np.ndarray, b: np.ndarray, n: int = SAMPLES) -> tuple[float, float]:
    """(RMS, max) distance [mm] between two paths resampled at equal arc length.

    Args:
        a: Path (k, 3) [m], in the comparison frame, relative to its start.
        b: Path (k', 3) [m], same frame.
        n: Resampling points.
    """
    d = np.linalg.norm(resample_arc_length(a, n) - resample_arc_length(b, n), axis=1)
    return float(1e3 * np.sqrt(np.mean(d ** 2))), float(1e3 * d.max())


def arm_joints(robot: hqp.Robot, hand: str) -> list[int]:
    """Velocity indices of the reaching arm's joints (``<hand>_...``)."""
    return [i for i, name in enumerate(robot.joint_names) if name.startswith(f"{hand}_")]


def joint_rms_deg(q_a: np.ndarray, q_b: np.ndarray, joints: list[int]) -> float:
    """RMS over ``joints`` of (q_a − q_b) [deg] (revolute joints: nq = nv)."""
    d = np.asarray(q_a, float)[joints] - np.asarray(q_b, float)[joints]
    return float(np.degrees(np.sqrt(np.mean(d ** 2))))
