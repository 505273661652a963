"""Compiled arithmetic of the built-in frame tasks (numba).

Each function takes what pinocchio returned for one frame and gives the
task's error and Jacobian in one call: the same formulas in numpy cost 15–25
small-array calls (0.5–1 µs each) per task and step. The formulas are those
in the task docstrings; the contract tests check every Jacobian against
finite differences.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, error_model="numpy")
def point_terms(R, origin, offset, J6):
    """World position of a point fixed in a frame, and its Jacobian.

    Args:
        R: Frame rotation (3, 3).
        origin: Frame origin in the world (3,) [m].
        offset: The point in frame coordinates (3,) [m].
        J6: Frame Jacobian (6, nv), world-aligned axes at the frame origin.

    Returns:
        ``p`` (3,) [m] and ``J`` (3, nv) [m/rad]: ``ṗ = v_o + ω × arm``
        with ``arm = R offset``.
    """
    nv = J6.shape[1]
    arm = R @ offset
    p = origin + arm
    J = np.empty((3, nv))
    ax, ay, az = arm[0], arm[1], arm[2]
    for c in range(nv):
        wx, wy, wz = J6[3, c], J6[4, c], J6[5, c]
        J[0, c] = J6[0, c] + wy * az - wz * ay
        J[1, c] = J6[1, c] + wz * ax - wx * az
        J[2, c] = J6[2, c] + wx * ay - wy * ax
    return p, J


@nb.njit(cache=True, error_model="numpy")
def orientation_terms(Rd, e_local, Jlog, J_local):
    """World rotation-vector error and its Jacobian from pinocchio's log3/Jlog3.

    Args:
        Rd: Target rotation (3, 3).
        e_local: ``log3(Rdᵀ R)`` (3,) [rad].
        Jlog: ``Jlog3(Rdᵀ R)`` (3, 3).
        J_local: Frame Jacobian in the local frame (6, nv).

    Returns:
        ``e = Rd e_local`` (3,) [rad] and ``J = Rd Jlog J_ω,local`` (3, nv).
    """
    M = Rd @ Jlog
    return Rd @ e_local, M @ np.ascontiguousarray(J_local[3:])


@nb.njit(cache=True, error_model="numpy")
def gaze_terms(R, origin, target, J_local, basis, lateral, roll, look_at):
    """Gaze error and Jacobian (see :class:`tasks.gaze.Gaze` for the formulas).

    Args:
        R: Head frame rotation (3, 3).
        origin: Head frame origin (3,) [m].
        target: Target point (3,) [m].
        J_local: Head frame Jacobian in the local frame (6, nv).
        basis: Lateral and up axes as rows (2, 3), local.
        lateral: Lateral axis (3,), local.
        roll: Target height of the world lateral axis.
        look_at: True for the 3-row look-at task, False for the 2-row axis task.

    Returns:
        ``e`` (m,), ``J`` (m, nv) and the eye-to-target distance [m]; when
        the distance is below 1e-9 the arrays are not filled (the caller
        raises).
    """
    nv = J_local.shape[1]
    m = 3 if look_at else 2
    e = np.zeros(m)
    J = np.zeros((m, nv))
    d0 = target[0] - origin[0]
    d1 = target[1] - origin[1]
    d2 = target[2] - origin[2]
    v = np.empty(3)  # v = Rᵀ (target − origin), the target in head coordinates
    for i in range(3):
        v[i] = R[0, i] * d0 + R[1, i] * d1 + R[2, i] * d2
    dist = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if dist < 1e-9:
        return e, J, dist
    n = v / dist
    for i in range(2):
        e[i] = basis[i, 0] * n[0] + basis[i, 1] * n[1] + basis[i, 2] * n[2]
    # dv = [v]× ω_local − v_local; dn = (I − n nᵀ) dv / |v|; J = basis dn.
    b0 = np.empty(3)
    b1 = np.empty(3)
    s0 = basis[0, 0] * n[0] + basis[0, 1] * n[1] + basis[0, 2] * n[2]
    s1 = basis[1, 0] * n[0] + basis[1, 1] * n[1] + basis[1, 2] * n[2]
    for i in range(3):  # rows of basis (I − n nᵀ) / |v|
        b0[i] = (basis[0, i] - s0 * n[i]) / dist
        b1[i] = (basis[1, i] - s1 * n[i]) / dist
    if look_at:
        lw = R @ lateral
        e[2] = lw[2] - roll
        # d(R l)_z = (ω_world × R l)_z with ω_world = R ω_local, so the row
        # is gᵀ ω_local with g = Rᵀ (l_y, −l_x, 0) (l = R lateral).
        g = np.empty(3)
        for i in range(3):
            g[i] = R[0, i] * lw[1] - R[1, i] * lw[0]
    for c in range(nv):
        wx, wy, wz = J_local[3, c], J_local[4, c], J_local[5, c]
        dv0 = v[1] * wz - v[2] * wy - J_local[0, c]
        dv1 = v[2] * wx - v[0] * wz - J_local[1, c]
        dv2 = v[0] * wy - v[1] * wx - J_local[2, c]
        J[0, c] = b0[0] * dv0 + b0[1] * dv1 + b0[2] * dv2
        J[1, c] = b1[0] * dv0 + b1[1] * dv1 + b1[2] * dv2
        if look_at:
            J[2, c] = g[0] * wx + g[1] * wy + g[2] * wz
    return e, J, dist


_warm = False


def warm_up() -> None:
    """Load (or compile, the first time) these kernels now, not in the first step."""
    global _warm
    if _warm:
        return
    R, v, J6 = np.eye(3), np.ones(3), np.ones((6, 4))
    point_terms(R, v, v, J6)
    orientation_terms(R, v, R, J6)
    gaze_terms(R, np.zeros(3), v, J6, R[:2].copy(), v, 0.0, True)
    _warm = True

