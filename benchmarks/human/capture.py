"""One captured reach: read, play back on the subject's manikin, measure.

The movement is the first one of the trial: from onset to offset at 3 % of
the peak fingertip speed (:func:`hqp_benchmarks.playback.movement_window`,
fingertip low-passed at 10 Hz as the lab did). Captured metrics:

* LI of the fingertip marker (``RFTP``/``LFTP``) path;
* DI and dr_max of the hand cluster's orientation (the ``hand`` segment);
* duration (offset − onset) / rate [s].

The play-back (:func:`hqp.human.playback.adapt`, thorax orientation held
still, every path in the subject world, i.e. the static thorax frame: x
forward, y left, z up) gives the simulation its start posture (at onset) and
its end hand pose (at offset). Two play-backs (:data:`PLAYBACKS`):

* ``"follow"`` (default), for hand paths: the 27-dof manikin with the shoulder
  girdle; below the trunk's orientation, position levels for the sternum
  marker's translation, the shoulder centre carried by the acromion cluster,
  the person's wrist centre and the fingertip marker (:func:`follow_options`),
  then the arm's orientation levels, which keep what the positions leave (the
  humerus's axial rotation, the hand's roll). The played-back fingertip is
  the person's within a few millimetres.
* ``"orientations"``: the 23-dof manikin, segment orientations only; the
  lab-angle tables stand on this one (the position levels bend the elbow).

On either, the head is aimed at the reach target (the capture has no head
markers) by a gaze level under a held spine. The gaze's sight axis is
the paper benchmark's (:data:`SIGHT_AXIS`: the eyes look 30° below the
head's x axis): the targets lie 55-70° below the eyes, beyond the neck's
45° flexion with the head's own x axis. The play-back runs the ``hqp``
scheme, so the played-back postures stay inside the manikin's joint
limits. What the played-back head does is measured, not assumed:
:attr:`CapturedReach.look` is the point it looks at over the window, and
:attr:`CapturedReach.aim_residual_deg` its angle to the target; the
simulations' gaze starts at ``look[0]``.

The models move the joints :func:`arm_joint_names` gives (``arm``: the
reaching arm's 7, or ``"arm+girdle"``, default: with the girdle's 2 of that
side): with the girdle held at its onset angles no posture of the 7 reaches
the played-back end hand pose, whose shoulder the person's girdle has moved.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import hqp
import hqp.human
from hqp.human import metrics
from hqp.human.playback import (
    PlaybackResult,
    adapt,
    read_subject_info,
    read_vicon_csv,
    shoulder_centre_displacement,
)
from hqp.human.playback.centres import (
    JOINT_CENTRE_FRAMES,
    joint_centre_targets,
    sternum_displacement,
)
from hqp.human.scaling import scaled_manikin

from ..paper.scenario import Scenario
from ..playback.capture import SPINE, first_movement
from .trials import DataNotFound, TrialSpec

#: Manikin frames of the hand: TCP (translation task) and hand (orientation).
PALM, HAND = "{side}_palm", "{side}_hand"
#: The gaze sight axis in the head frame: the paper benchmark's (eyes 30° down).
SIGHT_AXIS = Scenario().sight_axis
#: The play-backs a study can stand on (:func:`capture_reach`): ``"follow"`` (default)
#: and ``"orientations"``.
PLAYBACKS = ("follow", "orientations")
#: The follow play-back's position levels, in level order: the person's wrist
#: centre, then the fingertip marker (which only aims the hand).
FOLLOW_CENTRES = ("wrist", "fingertip")
#: The joints the models move (:func:`arm_joint_names`): ``"arm"``, the reaching
#: arm's seven (shoulder, elbow, forearm, wrist), or ``"arm+girdle"``, those and
#: the girdle manikin's two clavicle joints of that side.
ARMS = ("arm", "arm+girdle")
#: The girdle's joints of a side, ``side`` filled in.
GIRDLE_JOINTS = ("{side}_clavicle_protraction", "{side}_clavicle_elevation")


def _one_of(value: str, choices: tuple[str, ...], what: str) -> str:
    """``value`` if it is one of ``choices``, else an InvalidInputError naming ``what``."""
    if value not in choices:
        raise hqp.errors.InvalidInputError(f"{what} must be one of {list(choices)}, got {value!r}")
    return value


def check_arm(arm: str) -> str:
    """``arm`` if it is one of :data:`ARMS`.

    Raises:
        hqp.errors.InvalidInputError: Anything else.
    """
    return _one_of(arm, ARMS, "arm")


def arm_joint_names(robot: hqp.Robot, hand: str, arm: str = "arm+girdle") -> tuple[str, ...]:
    """The joints the models move, in the robot's order.

    Args:
        robot: The manikin.
        hand: "right" or "left".
        arm: One of :data:`ARMS`; ``"arm+girdle"`` on a manikin without a
            girdle is the seven arm joints.

    Raises:
        hqp.errors.InvalidInputError: Unknown ``arm``.
    """
    check_arm(arm)
    girdle = {g.format(side=hand) for g in GIRDLE_JOINTS}
    return tuple(n for n in robot.joint_names if n.startswith(f"{hand}_")
                 and (arm == "arm+girdle" or n not in girdle))


def check_playback(playback: str) -> str:
    """``playback`` if it is one of :data:`PLAYBACKS`.

    Raises:
        hqp.errors.InvalidInputError: Anything else.
    """
    return _one_of(playback, PLAYBACKS, "playback")


def gaze_task(target: np.ndarray, label: str | None = None) -> hqp.Task:
    """The head's gaze on ``target`` [m] (3,), with :data:`SIGHT_AXIS`."""
    return hqp.make_task("gaze", "head", target=np.asarray(target, float),
                         sight_axis=SIGHT_AXIS, label=label)


def look_point(robot: hqp.Robot, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Where the head looks at ``q``: its sight line's point nearest to ``target`` [m] (3,)."""
    head = robot.frame_pose(q, "head")
    axis = head.rotation @ np.asarray(SIGHT_AXIS, float)
    depth = max(float(axis @ (np.asarray(target, float) - head.translation)), 0.0)
    return head.translation + depth * axis


def aim_residual_deg(robot: hqp.Robot, q: np.ndarray, target: np.ndarray) -> float:
    """Angle [deg] between the head's sight axis at ``q`` and the direction to ``target``."""
    head = robot.frame_pose(q, "head")
    axis = head.rotation @ np.asarray(SIGHT_AXIS, float)
    d = np.asarray(target, float) - head.translation
    c = float(axis @ d) / max(float(np.linalg.norm(d)), 1e-12)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


_LOCAL = threading.local()


def subject_robot(data: str, subject: str, playback: str = "follow") -> hqp.Robot:
    """The manikin scaled to a subject, for ``playback`` (cached per thread).

    Segment lengths and the elbow's carrying angle from the subject's static
    trial (:func:`hqp.human.scaling.scaled_manikin`, marker pairs as
    OpenSim's scale tool), the trunk and the masses from the stature and mass
    of ``<data>/ADLinfo.xlsx``. For the ``"follow"`` play-back the 27-dof
    manikin with the shoulder girdle (clavicle measured on the static trial),
    for ``"orientations"`` the 23-dof one.

    A robot holds its kinematic state, so each thread (a dask worker runs
    several) gets its own.

    Raises:
        DataNotFound: No ADLinfo.xlsx in ``data``.
        hqp.errors.InvalidInputError: Unknown ``playback``.
    """
    key = (data, subject, check_playback(playback))
    cache = _LOCAL.__dict__.setdefault("robots", {})
    if key not in cache:
        cache[key] = _subject_robot(data, subject, girdle=playback == "follow")
    return cache[key]


def _subject_robot(data: str, subject: str, girdle: bool) -> hqp.Robot:
    info_path = Path(data) / "ADLinfo.xlsx"
    if not info_path.is_file():
        raise DataNotFound(f"no participant sheet at {str(info_path)!r}: the data folder must "
                           "hold ADLinfo.xlsx (database layout)")
    info = read_subject_info(info_path, subject)
    static = Path(data) / subject / f"{subject}_static.csv"
    if not static.is_file():
        raise DataNotFound(f"no static trial at {str(static)!r}: the scaling needs "
                           "<subject>/<subject>_static.csv (database layout)")
    return scaled_manikin(read_vicon_csv(static), info, girdle=girdle)[0]


@dataclass
class CapturedReach:
    """One captured reach, played back on the manikin.

    Attributes:
        spec: The trial.
        onset: Movement onset, index into the trial's samples.
        offset: Movement offset, index.
        onset_frame: The CSV frame number at onset.
        offset_frame: The CSV frame number at offset.
        rate: Sample rate [Hz].
        fingertip: Fingertip marker path over the window [m], (k, 3), subject world.
        hand_rotation: Hand-cluster orientation over the window, (k, 3, 3)
            (NaN rows where untracked).
        q: Played-back posture over the window, head on the target, (k, nq) [rad].
        palm: The played-back palm (TCP) path [m], (k, 3).
        palm_rotation: The played-back hand frame, (k, 3, 3).
        target: The reach target: the played-back palm at offset [m], (3,).
        li: Fingertip LI (fraction).
        di: Hand-cluster DI (fraction).
        dr_max: Hand-cluster dr_max [rad].
        look: Where the played-back head looks over the window [m], (k, 3)
            (:func:`look_point`).
        sternum: The sternum marker (the thorax origin) over the window [m],
            (k, 3), subject world, NaN where untracked; None when not read.
        acromion: The acromion (shoulder) cluster's centroid over the window
            [m], (k, 3), likewise. The manikin has no shoulder girdle and a
            fixed pelvis: only orientations are played back, so these
            translations of the person's trunk and shoulder are not.
        person_palm: The person's palm [m], (k, 3), subject world: the
            manikin's palm offset in its hand frame carried by the person's
            hand frame (WJC and the hand markers, the frame the manikin's
            hand is matched to), NaN where untracked; None when not made.
            The palm has no marker: this is the same point of the hand as
            the played-back ``palm``, where the fingertip marker is not.
        playback: Which play-back (:data:`PLAYBACKS`).
        arm: The joints the models move (:func:`arm_joint_names`).
        position_residual_mm: The play-back's position levels (trunk, shoulder
            centre, wrist, fingertip) -> median residual over the window [mm];
            empty for ``"orientations"``.
        converged: Fraction of the window's frames whose iteration reached
            the play-back's tolerance.
    """

    spec: TrialSpec
    onset: int
    offset: int
    onset_frame: int
    offset_frame: int
    rate: float
    fingertip: np.ndarray
    hand_rotation: np.ndarray
    q: np.ndarray
    palm: np.ndarray
    palm_rotation: np.ndarray
    target: np.ndarray
    li: float
    di: float
    dr_max: float
    look: np.ndarray
    sternum: np.ndarray | None = None
    acromion: np.ndarray | None = None
    person_palm: np.ndarray | None = None
    playback: str = "follow"
    arm: tuple[str, ...] = ()
    position_residual_mm: dict[str, float] = field(default_factory=dict)
    converged: float = 1.0

    @property
    def gaze_start(self) -> np.ndarray:
        """Where the gaze starts: the played-back head's look point at onset [m] (3,)."""
        return self.look[0].copy()

    @property
    def dt(self) -> float:
        """The capture's sample period [s]: one simulation step."""
        return 1.0 / self.rate

    @property
    def fingertip_peak_speed(self) -> float:
        """Peak fingertip speed over the window [m/s]."""
        return float(np.max(np.linalg.norm(np.diff(self.fingertip, axis=0), axis=1)) * self.rate)

    @property
    def steps(self) -> int:
        """Duration in samples (offset − onset)."""
        return self.offset - self.onset

    @property
    def duration(self) -> float:
        """Duration [s]."""
        return self.steps / self.rate

    def captured(self) -> dict[str, float]:
        """The ``captured`` entry of human.json (LI, DI in percent)."""
        return {"li": 100.0 * self.li, "di": 100.0 * self.di,
                "dr_max_deg": float(np.degrees(self.dr_max)), "duration_s": self.duration}


def orientation_deviation(rotations: np.ndarray) -> tuple[float, float]:
    """(DI, dr_max [rad]) of an orientation path, untracked (NaN) rows left out.

    Raises:
        hqp.errors.InvalidInputError: Fewer than 2 tracked rows, or the ends coincide.
    """
    ok = np.isfinite(rotations).all(axis=(1, 2))
    if ok.sum() < 2:
        raise hqp.errors.InvalidInputError(f"the hand orientation is tracked in {int(ok.sum())} "
                                    "samples of the movement; need at least 2")
    r = rotations[ok]
    di = metrics.deviation_index(r)
    if not np.isfinite(di):
        raise hqp.errors.InvalidInputError(
            "the hand ends the movement at its start orientation: DI "
                                    "is undefined")
    return float(di), float(metrics.max_orientation_deviation(r))


def _aim(robot: hqp.Robot, rots: dict[str, np.ndarray], side: str, rate: float,
         q_start: np.ndarray, frame: str, options: dict) -> tuple[PlaybackResult, np.ndarray]:
    """Replay a window with the spine held and the head on the final palm position."""
    target = np.asarray(robot.frame_pose(q_start, frame).translation, float)
    for _ in range(2):  # target from the un-aimed end posture, then from the aimed one
        hold = hqp.make_task("posture", target=q_start, joints=list(SPINE))
        gaze = gaze_task(target)
        played = adapt(robot, rots, side=side, rate=rate, initial=q_start,
                       extra_levels=[[hold], [gaze]], scheme="hqp", **options)
        new = robot.frame_pose(played.q[-1], frame).translation
        if np.linalg.norm(new - target) < 1e-6:
            break
        target = np.asarray(new, float)
    return played, target


def follow_options(robot: hqp.Robot, static, trial, side: str, onset: int, offset: int
                   ) -> dict:
    """The follow play-back's ``adapt`` options over a window (onset..offset, inclusive).

    The sternum marker's translation (``thorax_translation``, from the trial's
    first frame), the shoulder centre carried by the acromion cluster
    (``shoulder_centre``, for the girdle manikin) and the person's wrist
    centre then fingertip marker (``joint_centres``, :data:`FOLLOW_CENTRES`),
    each cut to the window.

    Args:
        robot: The girdle manikin with fingertip frames (:func:`subject_robot`).
        static: The static trial's markers.
        trial: The trial's markers.
        side: "R" or "L".
        onset: First frame of the window.
        offset: Its last frame.

    Raises:
        hqp.errors.MarkerMissingError: A marker an option needs is missing.
    """
    window = slice(onset, offset + 1)
    centres = joint_centre_targets(robot, static, trial, side, FOLLOW_CENTRES)
    return {"thorax_translation": sternum_displacement(static, trial, side)[window],
            "shoulder_centre": shoulder_centre_displacement(static, trial, side)[window],
            "joint_centres": {f: v[window] for f, v in centres.items()}}


def _first_frame(options: dict) -> dict:
    return {k: ({f: v[:1] for f, v in o.items()} if isinstance(o, dict) else o[:1])
            for k, o in options.items()}


def capture_reach(spec: TrialSpec, data: Path, playback: str = "follow",
                  arm: str = "arm+girdle") -> CapturedReach:
    """Read, play back and measure one reach (see the module docstring).

    Args:
        spec: The trial (:func:`hqp_benchmarks.human.trials.list_trials`).
        data: The data folder (for ADLinfo.xlsx).
        playback: ``"follow"`` (default: the girdle manikin, the trunk's and
            the shoulder centre's translations, the wrist centre and the
            fingertip marker as position levels above the segment
            orientations) or ``"orientations"`` (the 23-dof manikin, segment
            orientations only).
        arm: The joints the models move (:data:`ARMS`, :func:`arm_joint_names`).

    Returns:
        The :class:`CapturedReach`.

    Raises:
        hqp.errors.HqpError: Unreadable files, untracked markers, no movement,
            an unknown ``playback``.
    """
    check_arm(arm)
    robot = subject_robot(str(data), spec.subject, playback)
    moved = arm_joint_names(robot, spec.hand, arm)
    trial, so, tip, a, b, rots = first_movement(spec)
    options = {}
    if playback == "follow":
        options = follow_options(robot, read_vicon_csv(spec.static), trial, spec.side, a, b)
    first_rots = {s: r[:1] for s, r in rots.items()}
    # The position levels alone admit a flipped wrist far from the rest posture:
    # start them where the trunk and girdle levels put the first frame.
    plain = {k: v for k, v in options.items() if k != "joint_centres"}
    first = adapt(robot, first_rots, side=spec.hand, rate=trial.rate, scheme="hqp",
                  **_first_frame(plain))
    q_start = first.q[0]
    if "joint_centres" in options:
        q_start = adapt(robot, first_rots, side=spec.hand, rate=trial.rate, scheme="hqp",
                        initial=q_start, **_first_frame(options)).q[0]
    frame = PALM.format(side=spec.hand)
    played, target = _aim(robot, rots, spec.hand, trial.rate, q_start, frame, options)
    q = played.q
    palm = np.array([robot.frame_pose(qk, frame).translation for qk in q])
    palm_rot = np.array([robot.frame_pose(qk, HAND.format(side=spec.hand)).rotation for qk in q])
    di, dr_max = orientation_deviation(so.rotations["hand"][a:b + 1])
    rest = robot.neutral()
    hand = robot.frame_pose(rest, HAND.format(side=spec.hand))
    local = hand.rotation.T @ (robot.frame_pose(rest, frame).translation - hand.translation)
    person_palm = so.origins["hand"][a:b + 1] + np.einsum(
        "kij,j->ki", so.rotations["hand"][a:b + 1], local)
    frames = np.asarray(trial.frames)
    return CapturedReach(
        spec=spec, onset=a, offset=b, onset_frame=int(frames[a]), offset_frame=int(frames[b]),
        rate=float(trial.rate), fingertip=tip[a:b + 1], hand_rotation=so.rotations["hand"][a:b + 1],
        q=q, palm=palm, palm_rotation=palm_rot, target=target,
        li=float(metrics.linearity_index(tip[a:b + 1])), di=di, dr_max=dr_max,
        look=np.array([look_point(robot, qk, target) for qk in q]),
        sternum=so.origins["thorax"][a:b + 1], acromion=so.origins["shoulder"][a:b + 1],
        person_palm=person_palm, playback=playback, arm=moved,
        position_residual_mm={_level(k, spec.hand): float(1e3 * np.nanmedian(v))
                              for k, v in played.position_residual.items()}
        | ({} if played.shoulder_residual is None
           else {"shoulder": float(1e3 * np.nanmedian(played.shoulder_residual))}),
        converged=float(np.mean(played.converged)))


def _level(frame: str, hand: str) -> str:
    """A position level's name without its side: "right_hand" -> "wrist"."""
    for centre, template in JOINT_CENTRE_FRAMES.items():
        if frame == template.format(side=hand):
            return centre
    return frame
