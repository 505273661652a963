"""One captured reach: read, play back on the subject's manikin, measure.

The movement is the first one of the trial: from onset to offset at 3 % of
the peak fingertip speed (:func:`hqp_benchmarks.playback.movement_window`,
fingertip low-passed at 10 Hz as the lab did). Captured metrics:

* LI of the fingertip marker (``RFTP``/``LFTP``) path;
* DI and dr_max of the hand cluster's orientation (the ``hand`` segment);
* duration (offset − onset) / rate [s].

The play-back (:func:`hqp.human.playback.adapt`, thorax held still, every path in
the subject world, i.e. the static thorax frame: x forward, y left, z up)
gives the simulation its start posture (at onset) and its end hand pose
(at offset), with the head aimed at the reach target (the capture has no
head markers) by a gaze level under a held spine. The gaze's sight axis is
the paper benchmark's (:data:`SIGHT_AXIS`: the eyes look 30° below the
head's x axis): the targets lie 55-70° below the eyes, beyond the neck's
45° flexion with the head's own x axis. The play-back runs the ``hqp``
scheme, so the played-back postures stay inside the manikin's joint
limits. What the played-back head does is measured, not assumed:
:attr:`CapturedReach.look` is the point it looks at over the window, and
:attr:`CapturedReach.aim_residual_deg` its angle to the target; the
simulations' gaze starts at ``look[0]``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import hqp
import hqp.human
from hqp.human import metrics
from hqp.human.playback import (
    adapt,
    read_subject_info,
    read_vicon_csv,
)
from hqp.human.scaling import scaled_manikin

from ..paper.scenario import Scenario
from ..playback.capture import SPINE, first_movement
from .trials import DataNotFound, TrialSpec

#: Manikin frames of the hand: TCP (translation task) and hand (orientation).
PALM, HAND = "{side}_palm", "{side}_hand"
#: The gaze sight axis in the head frame: the paper benchmark's (eyes 30° down).
SIGHT_AXIS = Scenario().sight_axis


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


def subject_robot(data: str, subject: str) -> hqp.Robot:
    """The manikin scaled to a subject (cached per thread).

    Segment lengths and the elbow's carrying angle from the subject's static
    trial (:func:`hqp.human.scaling.scaled_manikin`, marker pairs as
    OpenSim's scale tool), the trunk and the masses from the stature and mass
    of ``<data>/ADLinfo.xlsx``.

    A robot holds its kinematic state, so each thread (a dask worker runs
    several) gets its own.

    Raises:
        DataNotFound: No ADLinfo.xlsx in ``data``.
    """
    cache = _LOCAL.__dict__.setdefault("robots", {})
    if (data, subject) not in cache:
        cache[(data, subject)] = _subject_robot(data, subject)
    return cache[(data, subject)]


def _subject_robot(data: str, subject: str) -> hqp.Robot:
    info_path = Path(data) / "ADLinfo.xlsx"
    if not info_path.is_file():
        raise DataNotFound(f"no participant sheet at {str(info_path)!r}: the data folder must "
                           "hold ADLinfo.xlsx (database layout)")
    info = read_subject_info(info_path, subject)
    static = Path(data) / subject / f"{subject}_static.csv"
    if not static.is_file():
        raise DataNotFound(f"no static trial at {str(static)!r}: the scaling needs "
                           "<subject>/<subject>_static.csv (database layout)")
    return scaled_manikin(read_vicon_csv(static), info)[0]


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
         q_start: np.ndarray, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Replay a window with the spine held and the head on the final palm position."""
    palm = robot.frame_pose(q_start, frame).translation  # placeholder, replaced below
    target = np.asarray(palm, float)
    for _ in range(2):  # target from the un-aimed end posture, then from the aimed one
        hold = hqp.make_task("posture", target=q_start, joints=list(SPINE))
        gaze = gaze_task(target)
        q = adapt(robot, rots, side=side, rate=rate, initial=q_start,
                  extra_levels=[[hold], [gaze]], scheme="hqp").q
        new = robot.frame_pose(q[-1], frame).translation
        if np.linalg.norm(new - target) < 1e-6:
            break
        target = np.asarray(new, float)
    return q, target


def capture_reach(spec: TrialSpec, data: Path) -> CapturedReach:
    """Read, play back and measure one reach (see the module docstring).

    Args:
        spec: The trial (:func:`hqp_benchmarks.human.trials.list_trials`).
        data: The data folder (for ADLinfo.xlsx).

    Returns:
        The :class:`CapturedReach`.

    Raises:
        hqp.errors.HqpError: Unreadable files, untracked markers, no movement.
    """
    robot = subject_robot(str(data), spec.subject)
    trial, so, tip, a, b, rots = first_movement(spec)
    first = adapt(robot, {s: r[:1] for s, r in rots.items()}, side=spec.hand, rate=trial.rate,
                  scheme="hqp")
    frame = PALM.format(side=spec.hand)
    q, target = _aim(robot, rots, spec.hand, trial.rate, first.q[0], frame)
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
        person_palm=person_palm)
