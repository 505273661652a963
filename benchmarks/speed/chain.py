"""A generated serial chain (60 dof by default), as a pinocchio model and as URDF."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

CHAIN_LINK = 0.03
"""Link length of the generated serial chain [m]."""


def chain_axis(i: int) -> str:
    """Rotation axis (``"X"``, ``"Y"`` or ``"Z"``) of joint ``i``."""
    return "YXZ"[i % 3]


def chain_model(n: int = 60) -> pin.Model:
    """A serial chain of ``n`` revolute joints (axes y, x, z in turn), built in pinocchio.

    Links of :data:`CHAIN_LINK` m along z, joint limits ±1.5 rad, frames
    ``link<i>``, ``eye`` (on joint ``2n/3``, for the gaze) and ``tip``.
    """
    model = pin.Model()
    joint_types = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}
    parent, parent_frame = 0, 0
    for i in range(n):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, CHAIN_LINK if i else 0.0]))
        jid = model.addJoint(parent, joint_types[chain_axis(i)](), placement, f"j{i}",
                             np.array([100.0]), np.array([2.0]), np.array([-1.5]),
                             np.array([1.5]))
        inertia = pin.Inertia(0.1, np.array([0.0, 0.0, CHAIN_LINK / 2]), 1e-4 * np.eye(3))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent_frame = model.addFrame(pin.Frame(f"link{i}", jid, parent_frame,
                                                pin.SE3.Identity(), pin.FrameType.BODY))
        if i == (2 * n) // 3:
            model.addFrame(pin.Frame("eye", jid, parent_frame, pin.SE3.Identity(),
                                     pin.FrameType.OP_FRAME))
        parent = jid
    model.addFrame(pin.Frame("tip", parent, parent_frame,
                             pin.SE3(np.eye(3), np.array([0.0, 0.0, CHAIN_LINK])),
                             pin.FrameType.OP_FRAME))
    return model


def chain_urdf(n: int = 60) -> str:
    """The URDF of :func:`chain_model` (for placo, which loads URDF files)."""
    axes = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}
    inertial = (f'<inertial><origin xyz="0 0 {CHAIN_LINK / 2}"/><mass value="0.1"/>'
                '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>')
    parts = ['<?xml version="1.0"?>', '<robot name="chain">', '<link name="base"/>']
    parent = "base"
    for i in range(n):
        z = CHAIN_LINK if i else 0.0
        parts.append(f'<link name="link{i}">{inertial}</link>')
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="link{i}"/><origin xyz="0 0 {z}"/>'
                     f'<axis xyz="{axes[chain_axis(i)]}"/>'
                     '<limit lower="-1.5" upper="1.5" effort="100" velocity="2"/></joint>')
        if i == (2 * n) // 3:
            parts.append('<link name="eye"/>')
            parts.append(f'<joint name="eye_joint" type="fixed"><parent link="link{i}"/>'
                         '<child link="eye"/></joint>')
        parent = f"link{i}"
    parts.append('<link name="tip"/>')
    parts.append(f'<joint name="tip_joint" type="fixed"><parent link="{parent}"/>'
                 f'<child link="tip"/><origin xyz="0 0 {CHAIN_LINK}"/></joint>')
    parts.append("</robot>")
    return "\n".join(parts)
