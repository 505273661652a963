"""The built-in manikin: a seated 23-dof virtual-human upper body, as URDF text.

:func:`manikin_urdf` generates the model from stature (and optionally body
mass, sex and joint ranges); :func:`manikin` wraps it in a
:class:`hqp.robot.Robot` whose ``urdf`` attribute holds the same text, so that
pinocchio and placo load one and the same model. The joint list is proposal A
of ``docs/sources.md`` §1.1 (the paper gives only "23 dof").

World frame
    Origin at the midpoint of the two hip joint centres, on the seat; x points
    forward (in front of the manikin), y to the manikin's left, z up. The
    pelvis is fixed to the world (no floating base): the root link ``pelvis``
    coincides with the world frame.

Joints (23 revolute, in model order, :data:`JOINT_NAMES`)
    ``lumbar_*`` (L5/S1, pelvis -> abdomen), ``thoracic_*`` (T12/L1,
    abdomen -> thorax) and ``cervical_*`` (C7/T1, thorax -> head), each as
    flexion, lateral bending, axial rotation; then per arm, right first,
    ``shoulder_flexion``, ``shoulder_abduction``, ``shoulder_rotation``,
    ``elbow_flexion``, ``forearm_pronation``, ``wrist_flexion``,
    ``wrist_deviation``. A multi-dof joint is a chain of revolute joints with
    a common centre, through massless zero-length links named
    ``<joint>_link``. The lumbar joint is put at the hip-centre midpoint: in
    seated reaching much of the "trunk flexion" is hip flexion, which this
    joint stands in for.

Signs (right-hand rule about the axis; q = 0 is the zero position below)
    * spine and neck: flexion > 0 bends forward, lateral > 0 bends to the
      manikin's right, rotation > 0 turns the trunk / face to the left.
    * both arms, anatomical conventions (the left axes are the mirror images
      of the right ones, so equal angles give mirror-image postures):
      shoulder flexion > 0 raises the arm forward, abduction > 0 away from the
      body, rotation > 0 internal; elbow flexion > 0; pronation > 0; wrist
      flexion > 0 palmar; deviation > 0 ulnar.

Zero position (q = 0)
    Trunk and head upright, looking straight ahead; arms hanging along the
    trunk; forearms in the neutral (mid) position of goniometry, thumbs
    forward and palms facing the thighs (medially), so that the AAOS
    pronation and supination ranges are symmetric about 0; wrists neutral.
    The elbows are at their lower limit (full extension). The seated rest
    posture that starts a reach is :func:`rest_configuration`.

Frames (:data:`FRAME_NAMES`; at q = 0 all axes are world-aligned except the
hands')
    * ``pelvis``: the world frame (origin at the hip-centre midpoint).
    * ``abdomen``: at the lumbar joint centre (= ``pelvis`` origin).
    * ``thorax``: at the thoracic joint centre, 0.4 x 0.288 H above the hips.
    * ``head``: between the eyes, at eye height; +x is the sight axis
      (world +x, level, at q = 0), z up, y to the left.
    * ``right_upper_arm`` / ``left_upper_arm``: at the shoulder joint centre;
      ``right_forearm`` / ``left_forearm``: at the elbow joint centre (after
      pronation, so they turn with the radius). The segments run along -z.
    * ``right_hand`` / ``left_hand``: at the wrist joint centre; x distal
      (wrist -> fingers), z the palm normal pointing out of the palm (volar),
      y = z x x. At q = 0: x = world -z (down); z = world +y for the right hand
      and world -y for the left (palms face each other); so y = world -x
      (towards the little finger) for the right hand and world +x (towards the
      thumb) for the left. Both frames stay right-handed, so the left one is
      the mirror image of the right one with y reversed:
      ``R_left = S R_right S`` with ``S = diag(1, -1, 1)``, for any posture
      with equal angles on both sides and a straight spine.
    * ``right_palm`` / ``left_palm``: the tool centre point, 0.4 x hand length
      from the wrist along x and 0.1 x hand length volar along z; same axes as
      the hand frame.
    Auxiliary frames: ``right_shoulder`` / ``left_shoulder`` (massless, fixed
    to the thorax at the shoulder joint centres, world-aligned), ``head_neck``
    (the massive head link, at the cervical joint centre), one frame per joint
    and per intermediate ``<joint>_link``, and the fixed-joint frames
    ``head_fixed``, ``*_palm_fixed``, ``right_shoulder_fixed`` and
    ``thorax_to_left_shoulder``. The left arm hangs from ``left_shoulder``
    only because pinocchio orders sibling joints by name: the fixed joint's
    name sorts after ``right_shoulder_flexion``, so q lists the right arm
    first.

Shoulder girdle (opt-in, ``girdle=True``; 27 dof, :data:`GIRDLE_JOINT_NAMES`)
    Per side a sternoclavicular joint pair between the thorax and the
    shoulder: ``<side>_clavicle_protraction`` about the thorax vertical, then
    ``<side>_clavicle_elevation`` about the clavicle's antero-posterior axis
    (> 0 moves the shoulder centre forward / up, both sides), so that the
    shoulder joint centre can follow the person's acromion. The SC joint
    centre is the shoulder centre minus the clavicle vector (``clavicle=``,
    default 0.012 H lateral of the midline, the clavicle 20° behind the
    frontal plane and rising 6°); at zero girdle angles every frame sits
    where the 23-dof manikin has it. Ranges: elevation 45°, depression 10°,
    protraction and retraction 30° (Neumann 2010, ch. 5). The girdle's
    rotation turns the shoulder's joint axes with it, so the shoulder angles
    are then gleno-humeral (relative to the clavicle), not thoraco-humeral.

Dimensions (H = stature)
    Drillis & Contini (1966) ratios as tabulated in Winter, *Biomechanics and
    Motor Control of Human Movement*, Fig. 4.1: trunk hip -> shoulder
    0.288 H (shoulder 0.818 H minus hip 0.530 H standing), split 40 % lumbar
    (hip -> T12/L1) and 60 % thoracic (T12/L1 -> shoulders); shoulder centres
    0.259 H apart (biacromial width); upper arm 0.186 H, forearm 0.146 H,
    hand (wrist -> fingertip) 0.108 H; eyes 0.118 H above the shoulders
    (eye height 0.936 H) and vertex 0.182 H above them. The eyes sit 0.05 H in
    front of the neck axis: an assumption, no table gives it. The cervical
    joint is on the trunk axis at shoulder height. ``lengths=`` overrides
    any of trunk, biacromial, upper arm, forearm and hand
    (:data:`SEGMENT_LENGTHS`; :mod:`hqp.human.scaling` measures them on a
    person), and ``carrying_angle=`` gives the elbow a carrying angle (the
    forearm deviating laterally from the upper arm's line; 0 by default).

Mass distribution
    Body mass ``mass`` [kg], by default ``23 H**2`` (body-mass index 23 kg/m²,
    about 70 kg at 1.75 m). Segment mass fractions, centre-of-mass positions
    and radii of gyration from de Leva (1996), *J. Biomech.* 29(9):1223-1230,
    male or female (tables transcribed in BMClab/BMC ``data/BSP_ZdeLeva.txt``):
    head + neck (VERT-CERV), upper / middle / lower trunk, upper arm, forearm,
    and hand (WJC-DAC3, which matches the model's wrist -> fingertip hand).
    Centre-of-mass fractions and radii are applied to the model's segment
    lengths (for the head + neck: vertex -> cervical joint, 0.182 H); the
    radii give the principal inertias (sagittal radius about the
    antero-posterior axis, transverse about the medio-lateral axis,
    longitudinal about the segment axis). The trunk is cut into lower, middle
    and upper trunk in de Leva's male length proportions 145.7 : 215.5 :
    170.7 mm (recalled from de Leva's Table 1, used for both sexes; checked
    at 1.75 m: the three bodies reproduce the whole-trunk MIDS-MIDH row of
    the same table within 7 % in inertia and 12 % in centre-of-mass height).
    The lower trunk goes to ``abdomen``; the middle and upper trunk, whose
    centres of mass lie above T12/L1, go to ``thorax``. The fixed ``pelvis``
    carries the rest of the body (the legs), lumped near the seated thighs; it
    changes neither M(q) nor any Jacobian, but makes the total mass right.

Joint limits
    AAOS normal ranges of motion (Norkin & White, Table A.1) for the shoulder
    complex, elbow, forearm and wrist; AAOS (1965) for the spine, the
    thoracolumbar range split 50/50 between the lumbar and thoracic joints
    (``docs/sources.md`` §1.4). Shoulder adduction, which the AAOS
    table does not give (the trunk is in the way), is set to 45° so that the
    hand can reach across the body. All of them can be overridden with
    ``ranges``. Velocity limits are plausible peak human joint speeds (3 rad/s
    for the spine, 5 rad/s for the neck, 8-10 rad/s for the arm); efforts are
    nominal adult maximum torques. Neither comes from a cited table and hqp
    uses only the velocities.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from hqp.errors import InvalidInputError, ModelError, closest_names
from hqp.robot import Robot

__all__ = [
    "FRAME_NAMES",
    "GIRDLE_JOINT_NAMES",
    "JOINT_NAMES",
    "REST_POSTURE",
    "ARM_SEGMENTS",
    "SEGMENT_LENGTHS",
    "segment_lengths",
    "default_clavicle",
    "default_mass",
    "manikin",
    "manikin_urdf",
    "rest_configuration",
    "write_manikin_urdf",
]

_SIDES = ("right", "left")

_SPINE_JOINTS = tuple(
    f"{level}_{motion}"
    for level in ("lumbar", "thoracic", "cervical")
    for motion in ("flexion", "lateral", "rotation")
)
_ARM_MOTIONS = (
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_pronation",
    "wrist_flexion",
    "wrist_deviation",
)

JOINT_NAMES: tuple[str, ...] = _SPINE_JOINTS + tuple(
    f"{side}_{motion}" for side in _SIDES for motion in _ARM_MOTIONS
)
"""The 23 joint names, in model (q-vector) order."""

GIRDLE_JOINT_NAMES: tuple[str, ...] = _SPINE_JOINTS + tuple(
    f"{side}_{motion}" for side in _SIDES
    for motion in ("clavicle_protraction", "clavicle_elevation") + _ARM_MOTIONS
)
"""The 27 joint names of ``manikin(girdle=True)``, in model (q-vector) order."""

FRAME_NAMES: tuple[str, ...] = ("pelvis", "abdomen", "thorax", "head") + tuple(
    f"{side}_{segment}"
    for side in _SIDES
    for segment in ("upper_arm", "forearm", "hand", "palm")
)
"""The documented named frames (see the module docstring for origins and axes)."""

BODY_MASS_INDEX = 23.0
"""Body-mass index [kg/m²] behind the default mass ``BODY_MASS_INDEX * H**2``."""

# ---------------------------------------------------------------- dimensions
# Ratios of stature H (Drillis & Contini 1966, in Winter Fig. 4.1).
_TRUNK = 0.288  # hip -> shoulder (0.818 H - 0.530 H standing)
_LUMBAR_SHARE = 0.4  # share of the trunk below T12/L1
_BIACROMIAL = 0.259
_UPPER_ARM = 0.186
_FOREARM = 0.146
_HAND = 0.108  # wrist -> fingertip
_EYE_ABOVE_SHOULDER = 0.936 - 0.818
_VERTEX_ABOVE_SHOULDER = 1.0 - 0.818
_EYE_FORWARD = 0.05  # assumption: no table gives it
# Sternoclavicular joint centre 0.012 H lateral of the midline (an assumption:
# the joints flank the jugular notch, about 2 cm each side). The default
# clavicle (SC joint -> shoulder centre) runs 20° behind the frontal plane and
# rises 6° (the clavicle's resting orientation, Neumann 2010 ch. 5).
_SC_LATERAL = 0.012
_CLAVICLE_RETRACTION = math.radians(20.0)
_CLAVICLE_SLOPE = math.radians(6.0)

#: Lengths :func:`manikin_urdf` accepts as overrides (``lengths=``) [m], and
#: their default as a fraction of stature: ``trunk`` hip -> shoulder height,
#: ``biacromial`` the distance between the two shoulder joint centres,
#: ``upper_arm`` shoulder -> elbow centre, ``forearm`` elbow -> wrist centre,
#: ``hand`` wrist centre -> fingertip.
SEGMENT_LENGTHS: dict[str, float] = {"trunk": _TRUNK, "biacromial": _BIACROMIAL,
                                     "upper_arm": _UPPER_ARM, "forearm": _FOREARM,
                                     "hand": _HAND}
#: Arm segments whose length may differ between the sides: ``lengths=`` also
#: accepts ``"right_<segment>"`` / ``"left_<segment>"`` for these, which
#: override the common key on that side only.
ARM_SEGMENTS = ("upper_arm", "forearm", "hand")
# TCP in the hand frame, as fractions of the hand length.
_PALM_DISTAL = 0.4
_PALM_VOLAR = 0.1
# de Leva (1996) male sub-trunk lengths [mm], lower : middle : upper, used as
# proportions of the model's hip -> shoulder trunk.
_SUBTRUNK_LENGTHS = (145.7, 215.5, 170.7)


@dataclass(frozen=True)
class _SegmentParameters:
    """de Leva (1996) parameters of one segment.

    Attributes:
        mass: Fraction of body mass.
        com: Centre of mass from the first-listed endpoint, fraction of length.
        radii: Radii of gyration (sagittal, transverse, longitudinal), fractions
            of length.
    """

    mass: float
    com: float
    radii: tuple[float, float, float]


# de Leva (1996) via BMClab/BMC data/BSP_ZdeLeva.txt. Endpoints: head VERT-CERV,
# upper trunk SUPR-XYPH, middle XYPH-OMPH, lower OMPH-MIDH, upper arm SJC-EJC,
# forearm EJC-WJC, hand WJC-DAC3.
_DE_LEVA: dict[str, dict[str, _SegmentParameters]] = {
    "male": {
        "head": _SegmentParameters(0.0694, 0.5002, (0.303, 0.315, 0.261)),
        "upper_trunk": _SegmentParameters(0.1596, 0.2999, (0.716, 0.454, 0.659)),
        "middle_trunk": _SegmentParameters(0.1633, 0.4502, (0.482, 0.383, 0.468)),
        "lower_trunk": _SegmentParameters(0.1117, 0.6115, (0.615, 0.551, 0.587)),
        "upper_arm": _SegmentParameters(0.0271, 0.5772, (0.285, 0.269, 0.158)),
        "forearm": _SegmentParameters(0.0162, 0.4574, (0.276, 0.265, 0.121)),
        "hand": _SegmentParameters(0.0061, 0.3624, (0.288, 0.235, 0.184)),
    },
    "female": {
        "head": _SegmentParameters(0.0668, 0.4841, (0.271, 0.295, 0.261)),
        "upper_trunk": _SegmentParameters(0.1545, 0.2077, (0.746, 0.502, 0.718)),
        "middle_trunk": _SegmentParameters(0.1465, 0.4512, (0.433, 0.354, 0.415)),
        "lower_trunk": _SegmentParameters(0.1247, 0.4920, (0.433, 0.402, 0.444)),
        "upper_arm": _SegmentParameters(0.0255, 0.5754, (0.278, 0.260, 0.148)),
        "forearm": _SegmentParameters(0.0138, 0.4559, (0.261, 0.257, 0.094)),
        "hand": _SegmentParameters(0.0056, 0.3427, (0.244, 0.208, 0.154)),
    },
}

# Legs lumped on the fixed pelvis: centre of mass [fraction of H], roughly
# that of de Leva's thighs, shanks and feet seated with horizontal thighs and
# vertical shanks (Drillis lengths); nominal radius of gyration [fraction of H].
_LEGS_COM = (0.14, 0.0, -0.04)
_LEGS_RADIUS = 0.1

# ------------------------------------------------------------------- joints
# Unit axes in world coordinates at q = 0 for the spine and the right arm;
# the left arm's are mirrored in _mirror_axis.
_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
_MINUS_X, _MINUS_Y = (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)


@dataclass(frozen=True)
class _JointSpec:
    """One joint's axis and default limits.

    Attributes:
        axis: Unit axis, world coordinates at q = 0 (right arm for arm joints).
        range_deg: Default (lower, upper) limit [deg].
        velocity: Speed limit [rad/s].
        effort: Torque limit [N m].
    """

    axis: tuple[float, float, float]
    range_deg: tuple[float, float]
    velocity: float
    effort: float


_SPINE_SPECS: dict[str, _JointSpec] = {
    # thoracolumbar: flexion 80, extension 25 (20-30), lateral 35, rotation 45,
    # split half and half between the lumbar and the thoracic joint.
    "lumbar_flexion": _JointSpec(_Y, (-12.5, 40.0), 3.0, 200.0),
    "lumbar_lateral": _JointSpec(_X, (-17.5, 17.5), 3.0, 150.0),
    "lumbar_rotation": _JointSpec(_Z, (-22.5, 22.5), 3.0, 100.0),
    "thoracic_flexion": _JointSpec(_Y, (-12.5, 40.0), 3.0, 200.0),
    "thoracic_lateral": _JointSpec(_X, (-17.5, 17.5), 3.0, 150.0),
    "thoracic_rotation": _JointSpec(_Z, (-22.5, 22.5), 3.0, 100.0),
    # cervical: flexion 45, extension 45, lateral 45, rotation 60.
    "cervical_flexion": _JointSpec(_Y, (-45.0, 45.0), 5.0, 30.0),
    "cervical_lateral": _JointSpec(_X, (-45.0, 45.0), 5.0, 30.0),
    "cervical_rotation": _JointSpec(_Z, (-60.0, 60.0), 5.0, 20.0),
}

_RIGHT_ARM_SPECS: dict[str, _JointSpec] = {
    # flexion about -y raises the hanging arm forward (+x).
    "shoulder_flexion": _JointSpec(_MINUS_Y, (-60.0, 180.0), 8.0, 80.0),
    # abduction about -x swings the right arm to -y, away from the body.
    "shoulder_abduction": _JointSpec(_MINUS_X, (-45.0, 180.0), 8.0, 80.0),
    # internal rotation about +z turns the front of the right arm medially.
    "shoulder_rotation": _JointSpec(_Z, (-90.0, 70.0), 8.0, 50.0),
    "elbow_flexion": _JointSpec(_MINUS_Y, (0.0, 150.0), 10.0, 70.0),
    # pronation about +z turns the right palm (facing +y) backwards (-x).
    "forearm_pronation": _JointSpec(_Z, (-80.0, 80.0), 10.0, 10.0),
    # palmar flexion about +x moves the right fingers towards the palm (+y).
    "wrist_flexion": _JointSpec(_X, (-70.0, 80.0), 10.0, 15.0),
    # ulnar deviation about +y moves the right fingers towards the little
    # finger (-x, the thumb being forward).
    "wrist_deviation": _JointSpec(_Y, (-20.0, 30.0), 10.0, 15.0),
}

# The shoulder girdle (opt-in, ``girdle=True``): the sternoclavicular joint as
# protraction about the thorax vertical, then elevation about the clavicle's
# antero-posterior axis (the Y-X order of the ISB clavicle sequence, Wu et al.
# 2005). Ranges: clavicle elevation 45°, depression 10°, protraction and
# retraction 15-30° each (Neumann 2010, Kinesiology of the Musculoskeletal
# System, 2nd ed., ch. 5); the upper ends are taken.
_RIGHT_GIRDLE_SPECS: dict[str, _JointSpec] = {
    # protraction about +z swings the right clavicle's lateral end (at -y) forward.
    "clavicle_protraction": _JointSpec(_Z, (-30.0, 30.0), 3.0, 50.0),
    # elevation about -x raises the right clavicle's lateral end.
    "clavicle_elevation": _JointSpec(_MINUS_X, (-10.0, 45.0), 3.0, 50.0),
}

# Rotation (world-aligned link -> hand frame) at q = 0: columns are the hand
# axes x (distal = down), y = z x x, z (volar = medial).
_HAND_ROTATION = {
    "right": np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]),
    "left": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]),
}

REST_POSTURE: Mapping[str, float] = MappingProxyType({
    **{f"{side}_shoulder_flexion": 0.2 for side in _SIDES},
    # shoulder flexion + elbow flexion = 90°: the forearm is horizontal.
    **{f"{side}_elbow_flexion": math.pi / 2 - 0.2 for side in _SIDES},
    # halfway from thumb-up to palm-down: the palm faces down and inwards.
    **{f"{side}_forearm_pronation": math.pi / 4 for side in _SIDES},
})
"""Seated rest posture [rad] by joint name (read-only); joints not listed are at 0."""

_REST_MARGIN = 0.05  # fraction of each joint range kept clear by the rest posture
_MAX_STATURE = 3.0  # [m]; larger values are statures in cm or mm


# ------------------------------------------------------------------ public
def default_mass(stature: float) -> float:
    """Default body mass for a stature: ``BODY_MASS_INDEX * stature**2``.

    Args:
        stature: Standing height H [m].

    Returns:
        Body mass [kg] (70.4 kg at 1.75 m).
    """
    stature = _stature(stature)
    return BODY_MASS_INDEX * stature**2


def manikin_urdf(
    stature: float = 1.75,
    mass: float | None = None,
    sex: str = "male",
    ranges: Mapping[str, tuple[float, float]] | None = None,
    lengths: Mapping[str, float] | None = None,
    carrying_angle: float | Mapping[str, float] = 0.0,
    fingertips: Mapping[str, Sequence[float]] | None = None,
    girdle: bool = False,
    clavicle: Sequence[float] | None = None,
) -> str:
    """Generate the manikin as URDF text.

    Args:
        stature: Standing height H [m]; every length scales with it unless
            ``lengths`` gives it.
        mass: Body mass [kg]; :func:`default_mass` of the stature when None.
        sex: ``"male"`` or ``"female"``: which de Leva (1996) table gives the
            masses and inertias (the segment lengths are the same).
        ranges: Joint limits to override, ``{joint_name: (lower, upper)}`` in
            [rad]; the other joints keep the AAOS defaults.
        lengths: Segment lengths to override [m], by :data:`SEGMENT_LENGTHS`
            key (e.g. measured on a subject, :mod:`hqp.human.scaling`); the
            others keep their stature ratios. Both arms get the same lengths
            unless a per-side key (``"left_upper_arm"``, ... of
            :data:`ARM_SEGMENTS`) gives one side its own; the de Leva
            centre-of-mass and gyration fractions apply to them.
        carrying_angle: The elbow's carrying angle [rad], >= 0 and < 0.7, or
            ``{"right": a, "left": b}``, one per elbow: the
            forearm's long axis (and the pronation axis along it) deviates
            laterally from the upper arm's by this angle about the forearm's
            anterior axis, after elbow flexion (the elbow's Z-X-Y sequence of
            Wu et al. 2005). 0 (default) keeps the forearm frame world-aligned
            at q = 0; otherwise the forearm and hand frames are tilted by it
            at q = 0 (both arms, mirrored).
        fingertips: A person's fingertip marker in each hand frame [m],
            ``{"right": (x, y, z), "left": ...}`` (e.g. registered from a
            static trial, :func:`hqp.human.scaling.fingertip_in_hand`): each
            becomes a massless frame ``<side>_fingertip`` fixed to the hand,
            as OpenSim attaches markers to bodies. None (default): no such
            frame.
        girdle: Add a shoulder girdle (27 dof, :data:`GIRDLE_JOINT_NAMES`):
            per side a sternoclavicular joint pair between the thorax and the
            shoulder, ``<side>_clavicle_protraction`` (about the thorax
            vertical; > 0 moves the shoulder forward) then
            ``<side>_clavicle_elevation`` (about the clavicle's
            antero-posterior axis; > 0 raises the shoulder), links
            ``<side>_clavicle`` (massless), and ``<side>_shoulder`` becomes
            the shoulder centre carried by the clavicle. At zero girdle
            angles every frame the 23-dof manikin has is where it has it.
            False (default): the paper's 23-dof manikin, unchanged.
        clavicle: With ``girdle``, the right side's vector from the
            sternoclavicular joint centre to the shoulder joint centre in
            thorax axes [m] (mirrored for the left), e.g. measured on a
            static trial (:func:`hqp.human.scaling.measure_clavicle`);
            default: the SC joint 0.012 H lateral of the midline and a
            clavicle 20° behind the frontal plane rising 6°.

    Returns:
        The URDF document (a ``str``), robot name ``hqp_manikin``.

    Raises:
        InvalidInputError: A non-positive or non-finite stature or mass, an
            unknown sex, an unknown joint name in ``ranges``, or a range that
            is not two finite numbers with lower < upper; an unknown key or a
            non-positive value in ``lengths``; a ``fingertips`` side that is
            not "right"/"left" or a point that is not 3 finite numbers; a
            ``clavicle`` without ``girdle``, or one that is not 3 finite
            numbers pointing laterally (y < 0) with a length of 0.05-0.4 m.
    """
    stature = _stature(stature)
    mass = default_mass(stature) if mass is None else _positive_finite(
        "mass", mass, "kg", "or pass mass=None for the default BMI-23 mass"
    )
    table = _de_leva_table(sex)
    if not isinstance(girdle, bool | np.bool_):
        raise InvalidInputError(f"girdle must be True or False, got {girdle!r}")
    limits = _joint_limits(ranges, bool(girdle))
    carrying = _carrying_angles(carrying_angle)
    lengths_m = segment_lengths(stature, lengths)
    vector = _clavicle(clavicle, bool(girdle), stature, lengths_m["biacromial"])
    return _Builder(stature, mass, table, limits, lengths_m, carrying,
                    _fingertips(fingertips), vector).build()


def _carrying_angles(value: object) -> dict[str, float]:
    """Validate ``carrying_angle`` of :func:`manikin_urdf`: side -> angle [rad]."""
    per_side = value if isinstance(value, Mapping) else dict.fromkeys(_SIDES, value)
    unknown = [side for side in per_side if side not in _SIDES]
    if unknown or len(per_side) != len(_SIDES):
        raise InvalidInputError(f"carrying_angle per side needs exactly the keys 'right' and "
                                f"'left', got {list(per_side)!r}")
    for side, angle in per_side.items():
        if isinstance(angle, bool) or not isinstance(
                angle, int | float | np.integer | np.floating) or not (0.0 <= float(angle) < 0.7):
            raise InvalidInputError(f"carrying_angle must be a number in [0, 0.7) rad (or a dict "
                                    f"of two, by side), got {angle!r} for the {side} elbow "
                                    "(people's are 0.1-0.4 rad)")
    return {side: float(per_side[side]) for side in _SIDES}


def default_clavicle(stature: float = 1.75, biacromial: float | None = None) -> np.ndarray:
    """The default right clavicle (SC joint -> shoulder centre), thorax axes [m], shape (3,).

    Args:
        stature: Standing height H [m].
        biacromial: Distance between the shoulder centres [m]; default its
            stature ratio.

    Returns:
        ``(-t tan 20°, -t, t tan 6°)`` with ``t = biacromial / 2 - 0.012 H``
        the clavicle's lateral extent (see :func:`manikin_urdf`).
    """
    stature = _stature(stature)
    width = _BIACROMIAL * stature if biacromial is None else float(biacromial)
    lateral = width / 2 - _SC_LATERAL * stature
    return np.array([-lateral * math.tan(_CLAVICLE_RETRACTION), -lateral,
                     lateral * math.tan(_CLAVICLE_SLOPE)])


def _finite_3(value: object) -> np.ndarray | None:
    """``value`` as a float array (3,) if it is 3 finite numbers, else None."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return v if v.shape == (3,) and np.isfinite(v).all() else None


def _clavicle(vector: Sequence[float] | None, girdle: bool, stature: float,
              biacromial: float) -> np.ndarray | None:
    """Validate ``clavicle`` of :func:`manikin_urdf`; None without a girdle."""
    if not girdle:
        if vector is not None:
            raise InvalidInputError("clavicle= is the shoulder girdle's; pass girdle=True with it")
        return None
    if vector is None:
        return default_clavicle(stature, biacromial)
    v = _finite_3(vector)
    if v is None:
        raise InvalidInputError(f"clavicle must be 3 finite numbers [m] (right SC joint -> "
                                f"shoulder centre, thorax axes), got {vector!r}")
    length = float(np.linalg.norm(v))
    if v[1] >= 0.0 or not 0.05 <= length <= 0.4:
        raise InvalidInputError(
            f"clavicle {vector!r} must point to the right shoulder (y < 0) and be 0.05-0.4 m "
            f"long (got {length:.3f} m); give the right side's vector in metres")
    return v


def _fingertips(points: Mapping[str, Sequence[float]] | None) -> dict[str, np.ndarray]:
    """Validate ``fingertips`` of :func:`manikin_urdf`: side -> (3,) [m]."""
    if points is None:
        return {}
    if not isinstance(points, Mapping):
        raise InvalidInputError(f"fingertips must be a dict {{'right'|'left': (x, y, z)}} [m], "
                                f"got {type(points).__name__}")
    out = {}
    for side, point in points.items():
        if side not in _SIDES:
            raise InvalidInputError(f"fingertips: unknown side {side!r}; use 'right' or 'left'")
        p = _finite_3(point)
        if p is None:
            raise InvalidInputError(f"fingertips[{side!r}] must be 3 finite numbers [m] in the "
                                    f"hand frame, got {point!r}")
        out[side] = p
    return out


def segment_lengths(stature: float = 1.75,
                    lengths: Mapping[str, float] | None = None) -> dict[str, float]:
    """The manikin's segment lengths [m]: stature ratios, overridden by ``lengths``.

    Args:
        stature: Standing height H [m].
        lengths: Overrides by :data:`SEGMENT_LENGTHS` key [m]; for the arm
            (:data:`ARM_SEGMENTS`) also ``"right_<segment>"`` /
            ``"left_<segment>"``, one side's length.

    Returns:
        Every :data:`SEGMENT_LENGTHS` key -> length [m], plus the per-side
        keys given.

    Raises:
        InvalidInputError: Bad stature, unknown key or non-positive length.
    """
    stature = _stature(stature)
    out = {key: ratio * stature for key, ratio in SEGMENT_LENGTHS.items()}
    if lengths is None:
        return out
    if not isinstance(lengths, Mapping):
        raise InvalidInputError(f"lengths must be a dict {{segment: length}} in m, got "
                                f"{type(lengths).__name__}")
    known = (*SEGMENT_LENGTHS, *(f"{side}_{k}" for side in _SIDES for k in ARM_SEGMENTS))
    for key, value in lengths.items():
        if key not in known:
            close = closest_names(str(key), known)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise InvalidInputError(f"lengths names unknown segment {key!r}{hint}; known: "
                                    f"{', '.join(known)}")
        out[key] = _positive_finite(f"lengths[{key!r}]", value, "m", "give a length in metres")
        if out[key] > _MAX_STATURE:
            raise InvalidInputError(f"lengths[{key!r}] is in metres, got {value!r}; convert it "
                                    "(e.g. 0.30 for 30 cm)")
    return out


def manikin(
    stature: float = 1.75,
    mass: float | None = None,
    sex: str = "male",
    ranges: Mapping[str, tuple[float, float]] | None = None,
    lengths: Mapping[str, float] | None = None,
    carrying_angle: float | Mapping[str, float] = 0.0,
    fingertips: Mapping[str, Sequence[float]] | None = None,
    girdle: bool = False,
    clavicle: Sequence[float] | None = None,
) -> Robot:
    """Build the manikin as a :class:`~hqp.robot.Robot`.

    Args:
        stature: Standing height H [m].
        mass: Body mass [kg]; :func:`default_mass` of the stature when None.
        sex: ``"male"`` or ``"female"`` (de Leva table).
        ranges: Joint-limit overrides ``{joint_name: (lower, upper)}`` [rad].
        lengths: Segment-length overrides [m] (:data:`SEGMENT_LENGTHS` keys, and
            per-side arm keys such as ``"left_upper_arm"``; see :func:`manikin_urdf`).
        carrying_angle: The elbow's carrying angle [rad], or one per side (see
            :func:`manikin_urdf`).
        fingertips: Fingertip frames by side [m] (see :func:`manikin_urdf`).
        girdle: Add the shoulder girdle (27 dof; see :func:`manikin_urdf`).
        clavicle: The girdle's right clavicle vector [m] (see :func:`manikin_urdf`).

    Returns:
        A robot with nq = nv = 23 (27 with ``girdle``) whose ``urdf``
        attribute holds the URDF text (see :func:`manikin_urdf` for the
        arguments and errors).
    """
    text = manikin_urdf(stature=stature, mass=mass, sex=sex, ranges=ranges, lengths=lengths,
                        carrying_angle=carrying_angle, fingertips=fingertips, girdle=girdle,
                        clavicle=clavicle)
    return Robot.from_urdf_string(text, source="<hqp manikin>")


def write_manikin_urdf(path: str | os.PathLike, stature: float = 1.75, **kwargs) -> pathlib.Path:
    """Write the manikin URDF to a file (e.g. for placo or a viewer).

    Args:
        path: Destination file; its directory must exist.
        stature: Standing height H [m].
        **kwargs: ``mass``, ``sex``, ``ranges`` as in :func:`manikin_urdf`.

    Returns:
        The path written, as a :class:`pathlib.Path`.

    Raises:
        InvalidInputError: Bad model arguments, or ``path`` is a directory or
            lies in a directory that does not exist.
    """
    target = pathlib.Path(path)
    if target.is_dir():
        raise InvalidInputError(
            f"write_manikin_urdf got the directory {str(target)!r}; give a file path "
            "such as 'manikin.urdf'"
        )
    if not target.parent.is_dir():
        raise InvalidInputError(
            f"cannot write {str(target)!r}: directory {str(target.parent)!r} does not exist; "
            "create it first"
        )
    target.write_text(manikin_urdf(stature=stature, **kwargs), encoding="utf-8")
    return target


def rest_configuration(robot: Robot) -> np.ndarray:
    """The seated rest posture, the start of a reaching movement.

    Trunk and head upright; upper arms hanging 0.2 rad forward; elbows flexed
    by pi/2 - 0.2 rad, so that the forearms point forward horizontally; forearms
    pronated by pi/4 (palms facing down and inwards); wrists neutral. Each
    value is clipped to stay 5 % of its joint range inside the robot's limits
    (this matters only when ``ranges`` moved the limits).

    Args:
        robot: A manikin built by :func:`manikin`.

    Returns:
        The configuration q, shape (23,) [rad].

    Raises:
        ModelError: ``robot`` lacks some manikin joint.
    """
    model = robot.model
    missing = [name for name in JOINT_NAMES if not model.existJointName(name)]
    if missing:
        raise ModelError(
            f"rest_configuration needs the manikin's joints; this robot lacks "
            f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}; "
            "build the robot with hqp.human.manikin.manikin()"
        )
    q = robot.neutral()
    for name, value in REST_POSTURE.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    span = robot.upper - robot.lower
    return np.clip(q, robot.lower + _REST_MARGIN * span, robot.upper - _REST_MARGIN * span)


# --------------------------------------------------------------- validation
def _positive_finite(name: str, value: object, unit: str, hint: str) -> float:
    """Return ``value`` as a float, or raise if it is not a positive finite number."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInputError(
            f"{name} must be a number [{unit}], got {type(value).__name__} {value!r}; {hint}"
        )
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise InvalidInputError(
            f"{name} must be a finite number > 0 [{unit}], got {value!r}; {hint}"
        )
    return value


def _stature(value: object) -> float:
    """Validate a stature [m]; catches values given in cm or mm."""
    stature = _positive_finite("stature", value, "m", "e.g. stature=1.75")
    if stature > _MAX_STATURE:
        raise InvalidInputError(
            f"stature is in metres and must be at most {_MAX_STATURE} m, got {stature!r}; "
            "convert it to metres (e.g. stature=1.75 for 175 cm)"
        )
    return stature


def _de_leva_table(sex: str) -> dict[str, _SegmentParameters]:
    """The de Leva parameters for ``sex`` ("male" or "female", any case)."""
    key = sex.lower() if isinstance(sex, str) else None
    if key not in _DE_LEVA:
        raise InvalidInputError(
            f"sex must be 'male' or 'female' (which de Leva 1996 table to use), got {sex!r}"
        )
    return _DE_LEVA[key]


def _joint_specs(girdle: bool = False) -> dict[str, _JointSpec]:
    """Axis and default limits of every joint, in model order."""
    specs = dict(_SPINE_SPECS)
    arm = {**_RIGHT_GIRDLE_SPECS, **_RIGHT_ARM_SPECS} if girdle else _RIGHT_ARM_SPECS
    for side in _SIDES:
        for motion, spec in arm.items():
            axis = spec.axis if side == "right" else _mirror_axis(spec.axis)
            specs[f"{side}_{motion}"] = _JointSpec(axis, spec.range_deg, spec.velocity,
                                                   spec.effort)
    return specs


def _mirror_axis(axis: tuple[float, float, float]) -> tuple[float, float, float]:
    """Axis of the mirror-image joint in the sagittal plane.

    A rotation R(a, t) mirrored by S = diag(1, -1, 1) is S R(a, t) S =
    R(-S a, t), so equal angles give mirror-image motions with axis -S a.
    """
    x, y, z = axis
    return (-x, y, -z)


def _joint_limits(
    ranges: Mapping[str, tuple[float, float]] | None, girdle: bool = False,
) -> dict[str, tuple[float, float]]:
    """Default limits [rad] by joint name, with ``ranges`` overriding them."""
    limits = {
        name: (math.radians(spec.range_deg[0]), math.radians(spec.range_deg[1]))
        for name, spec in _joint_specs(girdle).items()
    }
    names = GIRDLE_JOINT_NAMES if girdle else JOINT_NAMES
    if ranges is None:
        return limits
    if not isinstance(ranges, Mapping):
        raise InvalidInputError(
            f"ranges must be a dict {{joint_name: (lower, upper)}} in rad, got "
            f"{type(ranges).__name__}"
        )
    for name, bounds in ranges.items():
        if name not in limits:
            close = closest_names(str(name), names)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise InvalidInputError(
                f"ranges names unknown joint {name!r}{hint}; the manikin's joints are: "
                f"{', '.join(names)}"
            )
        limits[name] = _check_range(name, bounds)
    return limits


def _check_range(name: str, bounds: object) -> tuple[float, float]:
    """Return ``bounds`` as (lower, upper) floats, or raise if malformed."""
    try:
        if isinstance(bounds, str | bytes):
            raise TypeError  # a 2-character string would unpack into two numbers
        lower, upper = (float(b) for b in bounds)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"range of joint {name!r} must be two numbers (lower, upper) in rad, got {bounds!r}"
        ) from None
    if not (math.isfinite(lower) and math.isfinite(upper)):
        raise InvalidInputError(
            f"range of joint {name!r} must be finite, got ({lower}, {upper}); the manikin "
            "has no unbounded joint"
        )
    if lower >= upper:
        raise InvalidInputError(
            f"range of joint {name!r} has lower >= upper: ({lower}, {upper}) rad; give "
            "(lower, upper) with lower < upper"
        )
    return lower, upper


# ----------------------------------------------------------------- inertia
@dataclass(frozen=True)
class _Inertial:
    """Rigid-body inertia in a link frame.

    Attributes:
        mass: [kg].
        com: Centre of mass, shape (3,) [m], link coordinates.
        inertia: Inertia about the centre of mass, shape (3, 3) [kg m²], link axes.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


def _segment_inertial(params: _SegmentParameters, body_mass: float, length: float,
                      com: np.ndarray, axes: tuple[int, int, int]) -> _Inertial:
    """Inertia of a de Leva segment.

    Args:
        params: The segment's de Leva parameters.
        body_mass: Whole-body mass [kg].
        length: Segment length the fractions apply to [m].
        com: Centre of mass in link coordinates, shape (3,) [m].
        axes: Link axis index (0 x, 1 y, 2 z) of the sagittal, transverse and
            longitudinal radii.
    """
    mass = params.mass * body_mass
    principal = np.zeros(3)
    for axis, radius in zip(axes, params.radii, strict=True):
        principal[axis] = mass * (radius * length) ** 2
    return _Inertial(mass, np.asarray(com, float), np.diag(principal))


def _combine(parts: list[_Inertial]) -> _Inertial:
    """One rigid body from several in the same link frame (parallel-axis theorem)."""
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * p.com for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.com - com
        inertia += p.inertia + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return _Inertial(mass, com, inertia)


# ----------------------------------------------------------------- builder
_SAGITTAL_X = (0, 1, 2)  # sagittal radius about x, transverse about y (trunk, head, upper arm)
_SAGITTAL_Y = (1, 0, 2)  # forearm at q = 0: the palm normal is along y
_HAND_AXES = (2, 1, 0)  # hand frame: palm normal z, across the palm y, long axis x


class _Builder:
    """Assembles the URDF text for one set of manikin parameters."""

    def __init__(self, stature: float, mass: float, table: dict[str, _SegmentParameters],
                 limits: dict[str, tuple[float, float]], lengths: dict[str, float],
                 carrying_angle: Mapping[str, float] | None = None,
                 fingertips: dict[str, np.ndarray] | None = None,
                 clavicle: np.ndarray | None = None):
        self.h = stature
        self.fingertips = fingertips or {}
        self.len = lengths
        self.carrying = dict(carrying_angle or dict.fromkeys(_SIDES, 0.0))
        self.mass = mass
        self.table = table
        self.limits = limits
        self.clavicle = clavicle  # right SC joint -> shoulder centre [m], None: no girdle
        self.specs = _joint_specs(girdle=clavicle is not None)
        self.lines: list[str] = []

    # ------------------------------------------------------------ skeleton
    def build(self) -> str:
        """Return the whole URDF document."""
        h = self.h
        trunk = self.len["trunk"]
        lumbar = _LUMBAR_SHARE * trunk
        inertials = self._inertials()
        self.lines = ['<?xml version="1.0"?>', '<robot name="hqp_manikin">']
        self._link("pelvis", inertials["pelvis"])
        self._chain("lumbar", "pelvis", "abdomen", (0.0, 0.0, 0.0), inertials["abdomen"])
        self._chain("thoracic", "abdomen", "thorax", (0.0, 0.0, lumbar), inertials["thorax"])
        # The cervical joint comes first among the thorax's children so that
        # the model order is spine, neck, right arm, left arm.
        self._chain("cervical", "thorax", "head_neck", (0.0, 0.0, trunk - lumbar),
                    inertials["head_neck"])
        self._fixed("head", "head_neck", (_EYE_FORWARD * h, 0.0, _EYE_ABOVE_SHOULDER * h))
        shoulder_height = trunk - lumbar
        for side in _SIDES:
            self._arm(side, shoulder_height, inertials)
        self.lines.append("</robot>")
        return "\n".join(self.lines) + "\n"

    def _arm(self, side: str, shoulder_height: float, inertials: dict[str, _Inertial]) -> None:
        """Emit one arm, from the shoulder on the thorax to the palm."""
        sign = -1.0 if side == "right" else 1.0
        shoulder = (0.0, sign * self.len["biacromial"] / 2, shoulder_height)
        # Pinocchio orders sibling joints by name, and "left_..." sorts before
        # "right_...". The left arm therefore hangs from the thorax through a
        # fixed joint whose name sorts after "right_shoulder_flexion", so that
        # q lists the right arm first. The right arm gets the same (leaf)
        # shoulder frame for symmetry.
        if self.clavicle is not None:
            mount, origin = self._girdle(side, np.asarray(shoulder)), (0.0, 0.0, 0.0)
        elif side == "right":
            self._fixed("right_shoulder", "thorax", shoulder, joint="right_shoulder_fixed")
            mount, origin = "thorax", shoulder
        else:
            self._fixed("left_shoulder", "thorax", shoulder, joint="thorax_to_left_shoulder")
            mount, origin = "left_shoulder", (0.0, 0.0, 0.0)
        self._chain(f"{side}_shoulder", mount, f"{side}_upper_arm", origin,
                    inertials[f"{side}_upper_arm"])
        self._chain(f"{side}_elbow", f"{side}_upper_arm", f"{side}_elbow_flexion_link",
                    (0.0, 0.0, -self._arm_length(side, "upper_arm")), None)
        # Valgus: the right forearm's distal end swings to -y (lateral), the
        # left one's to +y, about the forearm's anterior x axis.
        angle = -self.carrying[side] if side == "right" else self.carrying[side]
        tilt = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(angle), -math.sin(angle)],
                         [0.0, math.sin(angle), math.cos(angle)]])
        self._chain(f"{side}_forearm", f"{side}_elbow_flexion_link", f"{side}_forearm",
                    (0.0, 0.0, 0.0), inertials[f"{side}_forearm"],
                    tilt=tilt if self.carrying[side] else None)
        self._chain(f"{side}_wrist", f"{side}_forearm", f"{side}_hand",
                    (0.0, 0.0, -self._arm_length(side, "forearm")), inertials[f"{side}_hand"],
                    rotation=_HAND_ROTATION[side])
        hand = self._arm_length(side, "hand")
        self._fixed(f"{side}_palm", f"{side}_hand", (_PALM_DISTAL * hand, 0.0, _PALM_VOLAR * hand))
        if side in self.fingertips:
            self._fixed(f"{side}_fingertip", f"{side}_hand", tuple(self.fingertips[side]))

    def _arm_length(self, side: str, segment: str) -> float:
        """One side's arm segment length [m]: its per-side override, else the common one."""
        return self.len.get(f"{side}_{segment}", self.len[segment])

    def _girdle(self, side: str, shoulder: np.ndarray) -> str:
        """Emit one side's sternoclavicular pair; return the shoulder-centre link.

        The SC joint sits at ``shoulder - clavicle`` (mirrored for the left),
        so at zero girdle angles the shoulder centre is where the manikin
        without a girdle has it. Same naming trick as the arm: the left side
        hangs from a fixed link whose joint name sorts after ``right_*``.
        """
        mirror = np.array([1.0, -1.0, 1.0]) if side == "left" else np.ones(3)
        clavicle = mirror * self.clavicle
        sc = tuple(shoulder - clavicle)
        if side == "right":
            mount, origin = "thorax", sc
        else:
            self._fixed("left_sternoclavicular", "thorax", sc, joint="thorax_to_left_girdle")
            mount, origin = "left_sternoclavicular", (0.0, 0.0, 0.0)
        # The clavicle and scapula masses stay in de Leva's upper trunk.
        self._chain(f"{side}_clavicle", mount, f"{side}_clavicle", origin, None)
        self._fixed(f"{side}_shoulder", f"{side}_clavicle", tuple(clavicle))
        return f"{side}_shoulder"

    def _chain(self, prefix: str, parent: str, child: str, xyz: tuple[float, float, float],
               inertial: _Inertial | None, rotation: np.ndarray | None = None,
               tilt: np.ndarray | None = None) -> None:
        """Emit the revolute joints named ``prefix_*`` between parent and child.

        Args:
            prefix: Joint-group prefix, e.g. ``"lumbar"`` or ``"right_wrist"``.
            parent: Parent link name.
            child: Name of the link after the last joint (the segment).
            xyz: Joint centre in the parent frame [m].
            inertial: The segment's inertia in the child frame, or None.
            rotation: Child frame axes in the world-aligned frame at q = 0
                (columns), identity when None.
            tilt: A rotation of the first joint's frame in the parent frame
                whose axes carry the joint specs' axes along (the tilted
                pronation axis of a carrying angle), or None.
        """
        names = [name for name in self.specs if name.startswith(prefix + "_")]
        for k, name in enumerate(names):
            last = k == len(names) - 1
            link = child if last else f"{name}_link"
            origin = xyz if k == 0 else (0.0, 0.0, 0.0)
            rot = rotation if (last and rotation is not None) else np.eye(3)
            if k == 0 and tilt is not None:
                self._revolute(name, parent, link, origin, tilt, axis_in_child=True)
            else:
                self._revolute(name, parent, link, origin, rot)
            self._link(link, inertial if last else None)
            parent = link

    # -------------------------------------------------------------- inertia
    def _inertials(self) -> dict[str, _Inertial]:
        """Inertia of every massive link, in its own frame."""
        h, m, t = self.h, self.mass, self.table
        trunk = self.len["trunk"]
        lower_l, middle_l, upper_l = (trunk * x / sum(_SUBTRUNK_LENGTHS) for x in
                                      _SUBTRUNK_LENGTHS)
        thoracic_height = _LUMBAR_SHARE * trunk
        # de Leva measures the trunk CoMs from the upper endpoint: heights
        # above the hips are (1 - com) of each piece above its lower end.
        lower = _segment_inertial(t["lower_trunk"], m, lower_l,
                                  (0, 0, (1 - t["lower_trunk"].com) * lower_l), _SAGITTAL_X)
        middle = _segment_inertial(
            t["middle_trunk"], m, middle_l,
            (0, 0, lower_l + (1 - t["middle_trunk"].com) * middle_l - thoracic_height),
            _SAGITTAL_X)
        upper = _segment_inertial(
            t["upper_trunk"], m, upper_l,
            (0, 0, lower_l + middle_l + (1 - t["upper_trunk"].com) * upper_l - thoracic_height),
            _SAGITTAL_X)
        head_l = _VERTEX_ABOVE_SHOULDER * h
        head = _segment_inertial(t["head"], m, head_l, (0, 0, (1 - t["head"].com) * head_l),
                                 _SAGITTAL_X)
        arms: dict[str, _Inertial] = {}
        for side in _SIDES:
            ua, fa, hd = (self._arm_length(side, k) for k in ARM_SEGMENTS)
            arms[f"{side}_upper_arm"] = _segment_inertial(
                t["upper_arm"], m, ua, (0, 0, -t["upper_arm"].com * ua), _SAGITTAL_X)
            arms[f"{side}_forearm"] = _segment_inertial(
                t["forearm"], m, fa, (0, 0, -t["forearm"].com * fa), _SAGITTAL_Y)
            arms[f"{side}_hand"] = _segment_inertial(t["hand"], m, hd, (t["hand"].com * hd, 0, 0),
                                                     _HAND_AXES)
        # de Leva's mass fractions do not depend on the lengths: both arms weigh the same.
        modelled = (lower.mass + middle.mass + upper.mass + head.mass
                    + 2 * sum(arms[f"right_{k}"].mass for k in ARM_SEGMENTS))
        legs_mass = m - modelled  # > 0: the tables' upper body is ~60 % of the mass
        legs = _Inertial(legs_mass, np.array(_LEGS_COM) * h,
                         legs_mass * (_LEGS_RADIUS * h) ** 2 * np.eye(3))
        return {"pelvis": legs, "abdomen": lower, "thorax": _combine([middle, upper]),
                "head_neck": head, **arms}

    # ------------------------------------------------------------- emitters
    def _link(self, name: str, inertial: _Inertial | None) -> None:
        """Emit a link, massless when ``inertial`` is None."""
        if inertial is None:
            self.lines.append(f'  <link name="{name}"/>')
            return
        i = inertial.inertia
        self.lines += [
            f'  <link name="{name}">',
            "    <inertial>",
            f'      <origin xyz="{_vec(inertial.com)}" rpy="0 0 0"/>',
            f'      <mass value="{_num(inertial.mass)}"/>',
            f'      <inertia ixx="{_num(i[0, 0])}" ixy="{_num(i[0, 1])}" ixz="{_num(i[0, 2])}" '
            f'iyy="{_num(i[1, 1])}" iyz="{_num(i[1, 2])}" izz="{_num(i[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]

    def _revolute(self, name: str, parent: str, child: str, xyz: tuple[float, float, float],
                  rotation: np.ndarray, axis_in_child: bool = False) -> None:
        """Emit a revolute joint; its axis is given in world axes at q = 0.

        With ``axis_in_child`` the spec's axis is taken in the joint's own
        (rotated) frame instead.
        """
        spec = self.specs[name]
        # URDF axes live in the joint (child) frame.
        axis = np.asarray(spec.axis, float) if axis_in_child else rotation.T @ np.asarray(spec.axis)
        lower, upper = self.limits[name]
        self.lines += [
            f'  <joint name="{name}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{child}"/>',
            f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(pin.rpy.matrixToRpy(rotation))}"/>',
            f'    <axis xyz="{_vec(axis)}"/>',
            f'    <limit lower="{_num(lower)}" upper="{_num(upper)}" '
            f'effort="{_num(spec.effort)}" velocity="{_num(spec.velocity)}"/>',
            "  </joint>",
        ]

    def _fixed(self, name: str, parent: str, xyz: tuple[float, float, float],
               joint: str | None = None) -> None:
        """Emit a massless frame link ``name`` fixed to ``parent`` with the same axes.

        The fixed joint is called ``joint``, by default ``<name>_fixed``.
        """
        self.lines += [
            f'  <joint name="{joint or name + "_fixed"}" type="fixed">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{name}"/>',
            f'    <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>',
            "  </joint>",
        ]
        self._link(name, None)


def _num(x: float) -> str:
    """Format a float for URDF, round-trip exact (signed zeros dropped)."""
    x = float(x)
    return "0" if x == 0.0 else repr(x)


def _vec(v) -> str:
    """Format a 3-vector for URDF."""
    return " ".join(_num(c) for c in np.asarray(v, float).ravel())
