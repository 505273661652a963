"""Motion-capture play-back: capture readers and segment orientations.

* :mod:`hqp.human.playback.vicon`: Vicon "Trajectories" CSV exports
  (:func:`read_vicon_csv` -> :class:`MarkerData`, metres, NaN in gaps),
  gap filling, the UE-ADL lab angles and subject sheet.
* :mod:`hqp.human.playback.bvh`: BVH files (:func:`read_bvh`, :func:`write_bvh`,
  :func:`bvh_from_rotations`) and their forward kinematics.
* :mod:`hqp.human.playback.segments`: anatomical segment frames from marker
  clusters calibrated on a static trial (:func:`segment_orientations`), in
  the axis convention of the manikin (documented there).
* :mod:`hqp.human.playback.girdle`: the shoulder centre carried by the
  acromion cluster, for a manikin with a shoulder girdle
  (:func:`shoulder_centre_displacement`, ``adapt(shoulder_centre=...)``), and
  shoulder angles in the manikin's joint sequence.
* :mod:`hqp.human.playback.centres`: the sternum's displacement and the
  person's joint centres and fingertip as position targets
  (``adapt(thorax_translation=..., joint_centres=...)``).
"""

from hqp.human.playback.adapt import (
    DEFAULT_FILTER,
    PLAYBACK_SEGMENTS,
    PlaybackResult,
    SegmentNotFound,
    UntrackedSegmentError,
    adapt,
    calibration_offsets,
    manikin_bvh,
    manikin_for_subject,
    recording_from_trajectory,
    segment_frame,
    segment_rotations,
)
from hqp.human.playback.bvh import BVH_CHANNELS, BvhMotion, bvh_from_rotations, read_bvh, write_bvh
from hqp.human.playback.centres import (
    JOINT_CENTRE_FRAMES,
    joint_centre_targets,
    sternum_displacement,
)
from hqp.human.playback.conventions import UE_ADL_ANGLES, LabAngle, lab_angle
from hqp.human.playback.girdle import (
    shoulder_centre_displacement,
    shoulder_sequence_angles,
    thoracohumeral_angles,
)
from hqp.human.playback.segments import (
    HQP_TO_ISB,
    SEGMENTS,
    AnatomicalFrame,
    AnatomicalFrames,
    SegmentOrientations,
    SegmentReport,
    elbow_angles,
    elbow_flexion,
    forearm_pronation,
    rigid_fit,
    segment_orientations,
)
from hqp.human.playback.vicon import (
    GapReport,
    MarkerData,
    SubjectNotFound,
    fill_gaps,
    read_lab_angles,
    read_subject_info,
    read_vicon_csv,
)

__all__ = [
    "BVH_CHANNELS",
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
    "HQP_TO_ISB",
    "SEGMENTS",
    "AnatomicalFrame",
    "AnatomicalFrames",
    "BvhMotion",
    "GapReport",
    "MarkerData",
    "SegmentOrientations",
    "SegmentReport",
    "SubjectNotFound",
    "bvh_from_rotations",
    "elbow_angles",
    "elbow_flexion",
    "fill_gaps",
    "forearm_pronation",
    "read_bvh",
    "read_lab_angles",
    "read_subject_info",
    "read_vicon_csv",
    "rigid_fit",
    "segment_orientations",
    "shoulder_centre_displacement",
    "shoulder_sequence_angles",
    "thoracohumeral_angles",
    "write_bvh",
    "JOINT_CENTRE_FRAMES",
    "joint_centre_targets",
    "sternum_displacement",
    "UE_ADL_ANGLES",
    "LabAngle",
    "lab_angle",
]
