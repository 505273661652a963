"""The arithmetic of the translation, orientation and gaze tasks (numpy).

Each kernel writes a task's error and Jacobian into the step loop's rows
(:meth:`hqp.Task.compute_into`); the tasks' ``compute`` calls the same kernel
into new arrays, so the two agree bit for bit. The few 3-vector operations
are Python floats (a numpy call on 3 numbers costs more than its arithmetic);
each Jacobian is one small matrix (3 × 6 at most) times the frame's 6 × nv
Jacobian, written by one ``matmul`` into the output rows. The formulas are those in the task
docstrings; the contract tests check the Jacobians against finite
differences.
"""

from __future__ import annotations

import math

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
    rows = pose.tolist()
    ox, oy, oz = offset.tolist()
    tx, ty, tz = target.tolist()
    ax, ay, az = (r[0] * ox + r[1] * oy + r[2] * oz for r in rows[:3])
    e[:] = (rows[0][3] + ax - tx, rows[1][3] + ay - ty, rows[2][3] + az - tz)
    # [I | −[arm]×]: the linear rows plus ω × arm.
    np.matmul(np.array(((1.0, 0.0, 0.0, 0.0, az, -ay),
                        (0.0, 1.0, 0.0, -az, 0.0, ax),
                        (0.0, 0.0, 1.0, ay, -ax, 0.0))), J6, out=J)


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
    rows4 = pose.tolist()
    R0, R1, R2 = (r[:3] for r in rows4[:3])
    tx, ty, tz = target.tolist()
    d0, d1, d2 = tx - rows4[0][3], ty - rows4[1][3], tz - rows4[2][3]
    # v = Rᵀ (target − origin), the target in head coordinates
    v0, v1, v2 = (R0[i] * d0 + R1[i] * d1 + R2[i] * d2 for i in range(3))
    dist = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if dist < 1e-9:
        return dist
    n0, n1, n2 = v0 / dist, v1 / dist, v2 / dist
    # dv = [v]× ω_local − v_local; dn = (I − n nᵀ) dv / |v|; the rows are basis dn:
    # b (I − n nᵀ)/|v| = c, and the row of J is (−c, c [v]×).
    rows = []
    sight = []
    for b0, b1, b2 in basis.tolist():
        s = b0 * n0 + b1 * n1 + b2 * n2
        sight.append(s)
        c0, c1, c2 = (b0 - s * n0) / dist, (b1 - s * n1) / dist, (b2 - s * n2) / dist
        rows.append((-c0, -c1, -c2, c1 * v2 - c2 * v1, c2 * v0 - c0 * v2, c0 * v1 - c1 * v0))
    if look_at:
        lx, ly, lz = lateral.tolist()
        lw0, lw1, lw2 = (R[0] * lx + R[1] * ly + R[2] * lz for R in (R0, R1, R2))
        sight.append(lw2 - roll)
        # d(R l)_z = (ω_world × R l)_z with ω_world = R ω_local, so the row
        # is gᵀ ω_local with g = Rᵀ (l_y, −l_x, 0) (l = R lateral).
        rows.append((0.0, 0.0, 0.0, R0[0] * lw1 - R1[0] * lw0, R0[1] * lw1 - R1[1] * lw0,
                     R0[2] * lw1 - R1[2] * lw0))
    e[:] = sight
    np.matmul(np.array(rows), J_local, out=J)
    return dist
