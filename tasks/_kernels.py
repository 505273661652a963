"""The arithmetic of the translation, orientation and gaze tasks, compiled (numba).

Each kernel writes a task's error and Jacobian into the step loop's rows
(:meth:`hqp.Task.compute_into`) in one call; the tasks' ``compute`` calls
the same kernel into new arrays, so the two agree bit for bit. The numpy
form costs 15–25 small-array calls per task and step (2–3× the whole
evaluation, measured on the manikin). The formulas are those in the task
docstrings; the contract tests check the Jacobians against finite
differences. A frame task's error and Jacobian in numpy are
:class:`tasks._frame.FramePoint` (half-space) and :class:`tasks.frame.Frame`.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import pinocchio as pin


@nb.njit(cache=True, error_model="numpy")
def point_terms_into(pose, offset, target, J6, e, J):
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
    nv = J6.shape[1]
    arm = np.empty(3)
    for i in range(3):
        arm[i] = pose[i, 0] * offset[0] + pose[i, 1] * offset[1] + pose[i, 2] * offset[2]
        e[i] = pose[i, 3] + arm[i] - target[i]
    ax, ay, az = arm[0], arm[1], arm[2]
    for c in range(nv):
        wx, wy, wz = J6[3, c], J6[4, c], J6[5, c]
        J[0, c] = J6[0, c] + wy * az - wz * ay
        J[1, c] = J6[1, c] + wz * ax - wx * az
        J[2, c] = J6[2, c] + wx * ay - wy * ax


@nb.njit(cache=True, error_model="numpy")
def orientation_terms_into(Rd, e_local, Jlog, J_local, e, J):
    """World rotation-vector error and its Jacobian from pinocchio's log3/Jlog3.

    Args:
        Rd: Target rotation (3, 3).
        e_local: ``log3(Rdᵀ R)`` (3,) [rad].
        Jlog: ``Jlog3(Rdᵀ R)`` (3, 3).
        J_local: Frame Jacobian in the local frame (6, nv).
        e: Output ``Rd e_local`` (3,) [rad].
        J: Output ``Rd Jlog J_ω,local`` (3, nv).
    """
    nv = J_local.shape[1]
    M = np.empty((3, 3))  # Rd Jlog
    for i in range(3):
        acc = 0.0
        for k in range(3):
            acc += Rd[i, k] * e_local[k]
        e[i] = acc
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += Rd[i, k] * Jlog[k, j]
            M[i, j] = acc
    for i in range(3):
        for c in range(nv):
            J[i, c] = M[i, 0] * J_local[3, c] + M[i, 1] * J_local[4, c] + M[i, 2] * J_local[5, c]


@nb.njit(cache=True, error_model="numpy")
def gaze_terms_into(pose, target, J_local, basis, lateral, roll, look_at, e, J):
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
    nv = J_local.shape[1]
    d0 = target[0] - pose[0, 3]
    d1 = target[1] - pose[1, 3]
    d2 = target[2] - pose[2, 3]
    v = np.empty(3)  # v = Rᵀ (target − origin), the target in head coordinates
    for i in range(3):
        v[i] = pose[0, i] * d0 + pose[1, i] * d1 + pose[2, i] * d2
    dist = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if dist < 1e-9:
        return dist
    n = v / dist
    for i in range(2):
        e[i] = basis[i, 0] * n[0] + basis[i, 1] * n[1] + basis[i, 2] * n[2]
    # dv = [v]× ω_local − v_local; dn = (I − n nᵀ) dv / |v|; J = basis dn.
    b0 = np.empty(3)
    b1 = np.empty(3)
    s0 = e[0]
    s1 = e[1]
    for i in range(3):  # rows of basis (I − n nᵀ) / |v|
        b0[i] = (basis[0, i] - s0 * n[i]) / dist
        b1[i] = (basis[1, i] - s1 * n[i]) / dist
    g = np.zeros(3)
    if look_at:
        lw = np.empty(3)  # R lateral
        for i in range(3):
            lw[i] = pose[i, 0] * lateral[0] + pose[i, 1] * lateral[1] + pose[i, 2] * lateral[2]
        e[2] = lw[2] - roll
        # d(R l)_z = (ω_world × R l)_z with ω_world = R ω_local, so the row
        # is gᵀ ω_local with g = Rᵀ (l_y, −l_x, 0) (l = R lateral).
        for i in range(3):
            g[i] = pose[0, i] * lw[1] - pose[1, i] * lw[0]
    for c in range(nv):
        wx, wy, wz = J_local[3, c], J_local[4, c], J_local[5, c]
        dv0 = v[1] * wz - v[2] * wy - J_local[0, c]
        dv1 = v[2] * wx - v[0] * wz - J_local[1, c]
        dv2 = v[0] * wy - v[1] * wx - J_local[2, c]
        J[0, c] = b0[0] * dv0 + b0[1] * dv1 + b0[2] * dv2
        J[1, c] = b1[0] * dv0 + b1[1] * dv1 + b1[2] * dv2
        if look_at:
            J[2, c] = g[0] * wx + g[1] * wy + g[2] * wz
    return dist


_warm = False


def warm_up() -> None:
    """Load (or compile, the first time) these kernels now, not in the first step."""
    global _warm
    if _warm:
        return
    # The array layouts the tasks pass (one compiled version per layout):
    # pinocchio's homogeneous poses and Jacobians, C-ordered targets, the
    # step loop's row views.
    identity = pin.SE3.Identity()
    pose, R, v, J6 = identity.homogeneous, np.eye(3), np.ones(3), np.ones((6, 4))
    log, jlog = pin.log3(identity.rotation), pin.Jlog3(identity.rotation)
    E, JJ = np.zeros(6), np.zeros((6, 4))
    e, J = E[:3], JJ[:3]
    point_terms_into(pose, v, v, J6, e, J)
    orientation_terms_into(R, log, jlog, J6, e, J)
    gaze_terms_into(pose, v, J6, R[:2].copy(), v, 0.0, True, e, J)
    _warm = True
