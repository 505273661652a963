"""The arithmetic of the translation, orientation and gaze tasks (numpy).

Each kernel writes a task's error and Jacobian into the step loop's rows
(:meth:`hqp.Task.compute_into`); the tasks' ``compute`` calls the same kernel
into new arrays, so the two agree bit for bit. Each Jacobian is one small
matrix (3 × 6 at most) times the frame's 6 × nv Jacobian, written by one
``matmul`` into the output rows. The formulas are those in the task
docstrings; the contract tests check the Jacobians against finite
differences.
"""

from __future__ import annotations

import numpy as np


def point_terms_into(pose: np.ndarray, offset: np.ndarray, target: np.ndarray,
                     J6: np.ndarray, e: np.ndarray, J: np.ndarray) -> None:
    """World position of a point fixed in a frame, less a target, and its Jacobian.

    Args:
        pose: Frame pose, homogeneous (4, 4).
        offset: The point in frame coordinates (3,) [m].
        target: Subtracted from the position (3,) [m] (zeros for the position).
        J6: Frame Jacobian (6, nv), world-aligned axes at the frame origin.
        e: Output ``p − target`` (3,) [m].
        J: Output Jacobian (3, nv) [m/rad]: ``ṗ = v_o + ω × arm`` with
            ``arm = R offset``.
    """
    arm = pose[:3, :3] @ offset
    np.subtract(pose[:3, 3] + arm, target, out=e)
    ax, ay, az = arm
    # [I | −[arm]×]: the linear rows plus ω × arm.
    np.matmul(np.array([[1.0, 0.0, 0.0, 0.0, az, -ay],
                        [0.0, 1.0, 0.0, -az, 0.0, ax],
                        [0.0, 0.0, 1.0, ay, -ax, 0.0]]), J6, out=J)


def orientation_terms_into(Rd: np.ndarray, e_local: np.ndarray, Jlog: np.ndarray,
                           J_local: np.ndarray, e: np.ndarray, J: np.ndarray) -> None:
    """World rotation-vector error and its Jacobian from pinocchio's log3/Jlog3.

    Args:
        Rd: Target rotation (3, 3).
        e_local: ``log3(Rdᵀ R)`` (3,) [rad].
        Jlog: ``Jlog3(Rdᵀ R)`` (3, 3).
        J_local: Frame Jacobian in the local frame (6, nv).
        e: Output ``Rd e_local`` (3,) [rad].
        J: Output ``Rd Jlog J_ω,local`` (3, nv).
    """
    np.matmul(Rd, e_local, out=e)
    np.matmul(Rd @ Jlog, J_local[3:], out=J)


def gaze_terms_into(pose: np.ndarray, target: np.ndarray, J_local: np.ndarray,
                    basis: np.ndarray, lateral: np.ndarray, roll: float, look_at: bool,
                    e: np.ndarray, J: np.ndarray) -> float:
    """Gaze error and Jacobian (see :class:`tasks.gaze.Gaze` for the formulas).

    Args:
        pose: Head frame pose, homogeneous (4, 4).
        target: Target point (3,) [m].
        J_local: Head frame Jacobian in the local frame (6, nv).
        basis: Lateral and up axes as rows (2, 3), local.
        lateral: Lateral axis (3,), local.
        roll: Target height of the world lateral axis.
        look_at: True for the 3-row look-at task, False for the 2-row axis task.
        e: Output error (m,), m = 3 (look-at) or 2.
        J: Output Jacobian (m, nv).

    Returns:
        The eye-to-target distance [m]; below 1e-9 the outputs are not
        filled (the caller raises).
    """
    R = pose[:3, :3]
    v = (target - pose[:3, 3]) @ R  # Rᵀ (target − origin): the target in head coordinates
    dist = float(np.sqrt(v @ v))
    if dist < 1e-9:
        return dist
    n = v / dist
    sight = basis @ n
    # dv = [v]× ω_local − v_local; dn = (I − n nᵀ) dv / |v|; the rows are basis dn.
    B = (basis - np.outer(sight, n)) / dist
    vx, vy, vz = v
    A = np.empty((3 if look_at else 2, 6))
    A[:2, :3] = -B
    A[:2, 3:] = B @ np.array([[0.0, -vz, vy], [vz, 0.0, -vx], [-vy, vx, 0.0]])
    e[:2] = sight
    if look_at:
        lw = R @ lateral
        e[2] = lw[2] - roll
        # d(R l)_z = (ω_world × R l)_z with ω_world = R ω_local, so the row
        # is gᵀ ω_local with g = Rᵀ (l_y, −l_x, 0) (l = R lateral).
        A[2, :3] = 0.0
        A[2, 3:] = R[0] * lw[1] - R[1] * lw[0]
    np.matmul(A, J_local, out=J)
    return dist
