"""Playing a UE-ADL trial back on the manikin and analysing its first reach (paper §IV.B).

A trial is compared with the lab's ``*angles.csv`` (:func:`play_trial`); its
first reach is analysed like a simulation and beside one (:func:`analyse_reach`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import hqp
import hqp.human
from hqp.human import metrics
from hqp.human.playback import (
    DEFAULT_FILTER,
    UE_ADL_ANGLES,
    LabAngle,
    MarkerData,
    PlaybackResult,
    SegmentOrientations,
    adapt,
    lab_angle,
    read_lab_angles,
    read_vicon_csv,
    recording_from_trajectory,
    segment_orientations,
)

from .capture import SPINE, fingertip, movement_window, speed, trial_side

#: Played-back joint (right side; the trial's side is used) and lab column of
#: the two angles compared raw (no convention) in the detailed section.
LAB_ANGLES = {
    "elbow_flexion": ("right_elbow_flexion", "elbow flexion-extension"),
    "forearm_pronation": ("right_forearm_pronation", "forearm pronation-supination"),
}
CASES = {2: ("gaze", "translation", "orientation"), 3: ("gaze", "orientation", "translation")}



@dataclass
class AngleComparison:
    """A played-back joint angle against the lab's, over the lab's frames.

    Attributes:
        joint: Manikin joint name.
        column: Lab column.
        correlation: Pearson correlation.
        rms: RMS of (played-back − lab) [deg].
        rms_static: RMS of (played-back − its static-trial value − lab) [deg].
        rms_static_opposite: The same with the lab's sign reversed [deg]
            (for a lab convention of the opposite sign).
        amplitude_ratio: Standard deviation of the lab's over the
            played-back's.
        mean_difference: Mean of (played-back − lab) [deg].
        static: The played-back angle in the static trial [deg].
        frames: Number of frames compared.
    """

    joint: str
    column: str
    correlation: float
    rms: float
    rms_static: float
    rms_static_opposite: float
    amplitude_ratio: float
    mean_difference: float
    static: float
    frames: int


def compare_angle(ours_deg: np.ndarray, lab_deg: np.ndarray, static_deg: float,
                  joint: str, column: str) -> AngleComparison:
    """Correlation and RMS differences of two aligned angle series [deg]."""
    ok = np.isfinite(ours_deg) & np.isfinite(lab_deg)
    x, y = ours_deg[ok], lab_deg[ok]
    return AngleComparison(
        joint=joint, column=column, correlation=float(np.corrcoef(x, y)[0, 1]),
        rms=float(np.sqrt(np.mean((x - y) ** 2))),
        rms_static=float(np.sqrt(np.mean((x - static_deg - y) ** 2))),
        rms_static_opposite=float(np.sqrt(np.mean((x - static_deg + y) ** 2))),
        amplitude_ratio=float(np.std(y) / np.std(x)),
        mean_difference=float(np.mean(x - y)), static=float(static_deg), frames=int(ok.sum()),
    )


@dataclass
class ConventionComparison:
    """A played-back joint in the lab's convention against the lab's column.

    Attributes:
        column: Lab column.
        joint: Manikin joint.
        correlation: Pearson r of the converted angle with the lab's (positive
            when the sign convention holds).
        rms: RMS of (converted − lab) [deg].
        mean_difference: Mean of (converted − lab) [deg].
        lab_std: Standard deviation of the lab's angle over the trial [deg].
        frames: Number of frames compared.
    """

    column: str
    joint: str
    correlation: float
    rms: float
    mean_difference: float
    lab_std: float
    frames: int


def compare_convention(convention: LabAngle, joint: str, ours_deg: np.ndarray,
                       lab_deg: np.ndarray, static_deg: float) -> ConventionComparison:
    """Compare a manikin angle [deg], converted by ``convention``, with the lab's [deg]."""
    x = lab_angle(convention, ours_deg, static_deg)
    ok = np.isfinite(x) & np.isfinite(lab_deg)
    x, y = x[ok], np.asarray(lab_deg, dtype=float)[ok]
    r = float(np.corrcoef(x, y)[0, 1]) if x.size > 1 and x.std() > 0 and y.std() > 0 else 0.0
    return ConventionComparison(
        column=convention.column, joint=joint, correlation=r,
        rms=float(np.sqrt(np.mean((x - y) ** 2))), mean_difference=float(np.mean(x - y)),
        lab_std=float(np.std(y)), frames=int(ok.sum()))


@dataclass
class TrialPlayback:
    """One trial played back and compared with the lab's angles.

    Attributes:
        trial: Trial code, e.g. "FR1".
        orientations: The captured segment orientations.
        playback: The play-back (no gaze level).
        static_q: Played-back static trial, median posture (nq,) [rad].
        fingertip: RFTP path in the subject world [m], (k, 3).
        speed: Its speed [m/s], (k,).
        onset: Movement onset (frame index).
        offset: End of the first movement (frame index).
        lab: The lab's columns over its frames (onset .. onset + L - 1).
        speed_check: Lab "Finger Velocity" vs our speed over the lab frames:
            correlation at lag 0, best lag [frames] in ±20 and its
            correlation, amplitude ratio lab / ours.
        comparison: Angle name -> :class:`AngleComparison`.
        variants: Pronation source -> comparison, for other ``pronation=``
            options of :func:`hqp.human.playback.segment_orientations`.
        seconds: Wall time of the play-back [s].
        subject: Participant code.
        side: Moving hand, "R" or "L".
        conventions: Lab column -> :class:`ConventionComparison` (the lab's
            conventions, :data:`hqp.human.playback.UE_ADL_ANGLES`).
    """

    trial: str
    orientations: SegmentOrientations
    playback: PlaybackResult
    static_q: np.ndarray
    fingertip: np.ndarray
    speed: np.ndarray
    onset: int
    offset: int
    lab: dict[str, np.ndarray]
    speed_check: dict[str, float]
    comparison: dict[str, AngleComparison]
    variants: dict[str, dict[str, AngleComparison]] = field(default_factory=dict)
    seconds: float = 0.0
    subject: str = ""
    side: str = "R"
    conventions: dict[str, ConventionComparison] = field(default_factory=dict)

    @property
    def lab_frames(self) -> slice:
        """Trial frames covered by the lab file."""
        n = len(next(iter(self.lab.values())))
        return slice(self.onset, self.onset + n)


_STATIC_CACHE: dict[tuple, np.ndarray] = {}


def _static_posture(static: MarkerData, robot: hqp.Robot, side: str, pronation: str,
                    scheme: str) -> np.ndarray:
    """Median played-back posture of the static trial (nq,) [rad] (cached per robot)."""
    key = (str(static.path), id(robot), side, pronation, scheme)
    if key not in _STATIC_CACHE:
        so = segment_orientations(static, static, side=side, world="subject", thorax="still",
                                  pronation=pronation)
        _STATIC_CACHE[key] = np.median(adapt(robot, so, scheme=scheme).q, axis=0)
    return _STATIC_CACHE[key]


def _side_joint(joint: str, side: str) -> str:
    return joint.replace("right_", "left_", 1) if side == "L" else joint


def _compare(robot: hqp.Robot, q: np.ndarray, static_q: np.ndarray, lab: dict,
             frames: slice, side: str = "R") -> dict[str, AngleComparison]:
    out = {}
    for name, (joint, column) in LAB_ANGLES.items():
        joint = _side_joint(joint, side)
        j = robot.joint_index_v(joint)
        ours = np.degrees(q[frames, j])
        lab_values = lab[column][: len(ours)]
        out[name] = compare_angle(ours, lab_values, float(np.degrees(static_q[j])), joint,
                                  column)
    return out


def _speed_check(v: np.ndarray, lab_speed: np.ndarray, onset: int) -> dict[str, float]:
    n = len(lab_speed)
    lags = range(-20, 21)
    corr = {}
    for d in lags:
        if onset + d >= 0 and onset + d + n <= len(v):
            corr[d] = float(np.corrcoef(v[onset + d:onset + d + n], lab_speed)[0, 1])
    best = max(corr, key=corr.get)
    return {"correlation": corr.get(0, float("nan")), "best_lag": float(best),
            "best_correlation": corr[best],
            "ratio": float(np.nanmax(lab_speed) / np.max(v[onset:onset + n]))}


def play_trial(data_dir: Path, subject: str, trial: str, robot: hqp.Robot, *,
               side: str | None = None, scheme: str = "stack",
               pronation_variants: Sequence[str] = ()) -> TrialPlayback:
    """Play one UE-ADL trial back and compare it with the lab's angles.

    Args:
        data_dir: The ``ue-adl`` directory (holding ``<subject>/``).
        subject: Participant code, e.g. "ADL001".
        trial: Trial code, e.g. "FR1".
        robot: The manikin.
        side: Captured arm, "R" or "L"; default the trial's moving hand
            (:func:`trial_side`), whose angles the lab's file holds.
        scheme: Play-back scheme.
        pronation_variants: Other forearm-twist sources ("forearm") to
            compare as well (the main play-back uses the hand's).

    Returns:
        The :class:`TrialPlayback`, with the lab-convention comparisons
        (:data:`hqp.human.playback.UE_ADL_ANGLES`; the forearm-twist play-back they
        need is run as well).
    """
    side = trial_side(trial) if side is None else side
    folder = Path(data_dir) / subject
    static = read_vicon_csv(folder / f"{subject}_static.csv")
    capture = read_vicon_csv(folder / f"{subject}{trial}.csv")
    lab = read_lab_angles(folder / f"{subject}{trial}angles.csv")
    so = segment_orientations(static, capture, side=side, world="subject", thorax="still")
    start = time.perf_counter()
    played = adapt(robot, so, scheme=scheme)
    seconds = time.perf_counter() - start
    tip = fingertip(capture, so.world_rotation, marker=f"{side}FTP")
    v = speed(tip, capture.rate)
    onset, offset = movement_window(v)
    frames = slice(onset, onset + len(lab[LAB_ANGLES["elbow_flexion"][1]]))
    static_q = _static_posture(static, robot, side, "hand", scheme)
    result = TrialPlayback(
        trial=trial, orientations=so, playback=played, static_q=static_q, fingertip=tip,
        speed=v, onset=onset, offset=offset, lab=lab,
        speed_check=_speed_check(v, lab["Finger Velocity"], onset),
        comparison=_compare(robot, played.q, static_q, lab, frames, side), seconds=seconds,
        subject=subject, side=side,
    )
    twists = {"hand": (played.q, static_q)}
    needed = {c.twist for c in UE_ADL_ANGLES.values()} | set(pronation_variants)
    for source in sorted(needed - {"hand"}):
        so_v = segment_orientations(static, capture, side=side, world="subject",
                                    thorax="still", pronation=source)
        twists[source] = (adapt(robot, so_v, scheme=scheme).q,
                          _static_posture(static, robot, side, source, scheme))
    for source in pronation_variants:
        q_v, static_v = twists[source]
        result.variants[source] = _compare(robot, q_v, static_v, lab, frames, side)
    for column, conv in UE_ADL_ANGLES.items():
        if column not in lab:
            continue
        q_c, static_c = twists[conv.twist]
        joint = conv.manikin_joint(side)
        j = robot.joint_index_v(joint)
        ours = np.degrees(q_c[frames, j])
        result.conventions[column] = compare_convention(
            conv, joint, ours, lab[column][: len(ours)], float(np.degrees(static_c[j])))
    return result


# -------------------------------------------------------------- task side
def paper_tasks(target: np.ndarray) -> dict[str, hqp.Task]:
    """Fresh gaze (on ``target`` [m]), TCP translation and hand orientation tasks."""
    return {"gaze": hqp.make_task("gaze", "head", target=target),
            "translation": hqp.make_task("translation", "right_palm"),
            "orientation": hqp.make_task("orientation", "right_hand")}


def case_stack(case: int, tasks: dict[str, hqp.Task],
               filter: hqp.Filter | None = None) -> hqp.Stack:
    """The paper's priority case as a stack (one task per level)."""
    return hqp.Stack([hqp.Level([tasks[name]], filter=filter) for name in CASES[case]])


@dataclass
class ReachAnalysis:
    """The first movement of a trial, captured (played back) and simulated.

    Attributes:
        window: (onset, offset) frames.
        q: Played-back joint trajectory with the head on the target (n, nq).
        target: Reach target = final played-back palm position [m] (3,).
        captured: Case -> Recording of the played-back trajectory.
        simulated: Case -> Recording of the simulation.
        deviation: "fingertip" (the RFTP marker, LI only), "capture" (the
            manikin's palm and hand), case -> simulated: PathDeviation.
        gaze_residual: Largest gaze error left in the played-back window [rad].
    """

    window: tuple[int, int]
    q: np.ndarray
    target: np.ndarray
    captured: dict[int, object]
    simulated: dict[int, object]
    deviation: dict[str, metrics.PathDeviation | float]
    gaze_residual: float


def _aim_head(robot: hqp.Robot, tp: TrialPlayback, a: int, b: int, scheme: str
              ) -> tuple[np.ndarray, np.ndarray, float]:
    """Re-play frames a..b with the spine held and the head on the reach target."""
    palm = robot.frame_id("right_palm")
    robot.update(tp.playback.q[b])
    target = robot.frame_placement(palm).translation.copy()
    rots = {s: r[a:b + 1] for s, r in tp.orientations.rotations.items() if s != "shoulder"}
    hold = hqp.make_task("posture", target=tp.playback.q[a], joints=list(SPINE))
    gaze = hqp.make_task("gaze", "head", target=target)
    played = adapt(robot, rots, side=tp.orientations.side, rate=tp.orientations.rate,
                   scheme=scheme, initial=tp.playback.q[a], extra_levels=[[hold], [gaze]])
    errors = []
    for q in played.q:
        robot.update(q)
        errors.append(float(np.linalg.norm(gaze.evaluate(robot).error)))
    return played.q, target, max(errors)


def simulate_reach(robot: hqp.Robot, q0: np.ndarray, q1: np.ndarray, target: np.ndarray,
                   steps: int, rate: float, case: int, filter: hqp.Filter = DEFAULT_FILTER):
    """Closed-loop stack-of-tasks reach from the hand pose at q0 to the one at q1.

    Straight TCP line and orientation geodesic on a minimum-jerk law over
    ``steps`` steps, the gaze held on ``target``, through
    :func:`hqp.human.simulate.simulate`.

    Returns:
        The :class:`hqp.human.simulate.Recording`.
    """
    from hqp.human.simulate import Waypoint, reach, simulate

    tasks = paper_tasks(target)
    ends = []
    for q in (q0, q1):
        ends.append((robot.frame_pose(q, "right_palm").translation,
                     robot.frame_pose(q, "right_hand").rotation))
    start, end = (Waypoint(n, p, R) for n, (p, R) in zip(("start", "target"), ends,
                                                        strict=True))
    movement = reach(start, end, translation=tasks["translation"],
                     orientation=tasks["orientation"], gaze=tasks["gaze"], gaze_from=target,
                     steps=steps, name="reach")
    scheme = hqp.make_scheme("stack", robot, case_stack(case, tasks, filter))
    return simulate(robot, scheme, movement, q0, dt=1.0 / rate)


def analyse_reach(robot: hqp.Robot, tp: TrialPlayback, scheme: str = "stack") -> ReachAnalysis:
    """Task-space analysis of a trial's first movement beside its simulation."""
    a, b = tp.onset, tp.offset
    rate = tp.orientations.rate
    q, target, gaze_residual = _aim_head(robot, tp, a, b, scheme)
    captured, simulated = {}, {}
    for case in CASES:
        tasks = paper_tasks(target)
        captured[case] = recording_from_trajectory(robot, q, rate, case_stack(case, tasks))
        simulated[case] = simulate_reach(robot, q[0], q[-1], target, b - a, rate, case)
    rec = captured[2]
    deviation: dict[str, metrics.PathDeviation | float] = {
        "fingertip": metrics.linearity_index(tp.fingertip[a:b + 1]),
        "capture": metrics.path_deviation(rec.hand_position, rec.hand_rotation),
    }
    for case, sim in simulated.items():
        deviation[f"case {case}"] = sim.deviation(0)
    return ReachAnalysis((a, b), q, target, captured, simulated, deviation, gaze_residual)
