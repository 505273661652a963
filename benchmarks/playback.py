"""``python -m hqp_benchmarks playback``: UE-ADL captures played back on the manikin (paper §IV.B).

Data: the vendored UE-ADL subset (:func:`hqp_benchmarks.data.default_data_dir`,
ADL001 static + FR1, AR1, FL1, AL1) or ``--data DIR``, any folder in the
database's layout (e.g. ``../shared/data/ue-adl``); ``--subjects`` and
``--trials all`` (every trial with an ``*angles.csv``) choose what is played.

Every trial is compared with the lab's ``*angles.csv`` in the lab's
conventions (:data:`hqp.human.playback.UE_ADL_ANGLES`: sign, zero and forearm-twist
source per column), per participant. The detailed analysis below runs on the
first participant's ``--detail`` trials (default FR1, AR1, DR1 when present):

1. segment orientations from the marker clusters (static-trial calibration,
   subject world, thorax kept still, forearm twist from the hand), played
   back on a manikin of the subject's stature by :func:`hqp.human.playback.adapt`;
2. per-segment residuals (median) and the played-back elbow flexion and
   forearm pronation against the lab's ``*angles.csv``, aligned on the
   movement onset (first sample above 3 % of the peak fingertip speed, RFTP
   low-passed at 10 Hz as the lab did): correlation and RMS difference, raw
   and with the manikin's angles referred to the static trial;
3. the reach (onset to the first stop) analysed like a simulation: hand path
   LI / DI, the 9 global singular values of gaze + TCP translation + hand
   orientation (gaze on the reach target, the final hand position; the
   capture has no head markers, so the played-back head is aimed at it by a
   lowest-priority gaze level) and per level in the paper's cases 2
   (gaze, translation, orientation) and 3 (gaze, orientation, translation),
   beside a closed-loop stack-of-tasks simulation of the same start and end
   (straight line and geodesic on a minimum-jerk law, same duration).

Writes ``playback.md`` and PNG figures into the results directory.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt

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
    fill_gaps,
    lab_angle,
    manikin_for_subject,
    read_lab_angles,
    read_subject_info,
    read_vicon_csv,
    recording_from_trajectory,
    segment_orientations,
)
from hqp.human.scaling import scaled_manikin

from .common.cli import Study, study_main
from .common.status import exit_status
from .common.tables import table
from .data import default_data_dir, find_subjects, parse_trial_code, trial_files
from .playback_scaling import palm_to_fingertip_mm, scaled_section

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = default_data_dir()
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "playback"
#: Trials given the detailed analysis (those present in the data folder).
TRIALS = ("FR1", "AR1", "DR1")
TRIAL_NAMES = {"forward": "forward reach", "across": "reach across", "drinking": "drinking",
               "comb": "combing the hair"}

#: Played-back joint (right side; the trial's side is used) and lab column of
#: the two angles compared raw (no convention) in the detailed section.
LAB_ANGLES = {
    "elbow_flexion": ("right_elbow_flexion", "elbow flexion-extension"),
    "forearm_pronation": ("right_forearm_pronation", "forearm pronation-supination"),
}
ONSET_FRACTION = 0.03  # the lab's onset rule: 3 % of the peak finger speed
#: [m/s] Peak fingertip speed below which a trial holds no movement (marker noise
#: and filtering leave a frozen marker ~1e-15 m/s; a reach peaks near 0.5 m/s).
MIN_PEAK_SPEED = 0.05
CUTOFF = 10.0  # [Hz] the lab's low-pass (4th-order Butterworth)
SPINE = tuple(f"{a}_{b}" for a in ("lumbar", "thoracic") for b in ("flexion", "lateral",
                                                                    "rotation"))
CASES = {2: ("gaze", "translation", "orientation"), 3: ("gaze", "orientation", "translation")}


# ------------------------------------------------------------ capture side
def trial_side(code: str) -> str:
    """The moving hand of a UE-ADL trial code: "R" or "L".

    Every code ``<activity><hand><n>`` names its hand (``FR1``, ``AL3``,
    ``DR1``, ``DL2``, ``CR5``; :func:`hqp_benchmarks.data.parse_trial_code`).

    Raises:
        InvalidInputError: The code is not a UE-ADL trial code.
    """
    return parse_trial_code(code).side


def trial_name(code: str) -> str:
    """Human-readable task of a trial code, e.g. "forward reach, right hand"."""
    c = parse_trial_code(code)
    return f"{TRIAL_NAMES[c.activity]}, {c.hand} hand"


def find_trials(data_dir: Path, subject: str) -> list[str]:
    """Trial codes of a participant with both the capture and its ``*angles.csv``.

    Ordered forward, across, drinking, comb, unknown codes last; right hand
    before left; by repetition.
    """
    folder = Path(data_dir) / subject
    codes = [c for c in trial_files(data_dir, subject)
             if (folder / f"{subject}{c}angles.csv").is_file()]
    return sorted(codes, key=_trial_rank)


def _trial_rank(code: str) -> tuple:
    try:
        c = parse_trial_code(code)
    except hqp.errors.InvalidInputError:
        return (len(TRIAL_NAMES), 0, 0, code)
    return (list(TRIAL_NAMES).index(c.activity), c.side != "R", c.number, code)


def fingertip(trial: MarkerData, world_rotation: np.ndarray, marker: str = "RFTP",
              cutoff: float = CUTOFF) -> np.ndarray:
    """Fingertip path [m] in the subject world, gap-filled and low-passed, shape (k, 3).

    Args:
        trial: The dynamic trial.
        world_rotation: Lab -> subject rotation (3, 3) (SegmentOrientations').
        marker: The fingertip marker.
        cutoff: Low-pass cut-off [Hz] (4th-order Butterworth, zero phase).
    """
    raw, _ = fill_gaps(trial.marker(marker), trial.n_frames)
    t = np.arange(trial.n_frames)
    for a in range(3):  # edge gaps: hold the nearest seen value
        ok = np.isfinite(raw[:, a])
        raw[:, a] = np.interp(t, t[ok], raw[ok, a])
    b, a = butter(4, cutoff / (trial.rate / 2.0))
    return filtfilt(b, a, raw, axis=0) @ world_rotation.T


def speed(path: np.ndarray, rate: float) -> np.ndarray:
    """Tangential speed [m/s] of a (k, 3) path sampled at ``rate`` [Hz]."""
    return np.linalg.norm(np.gradient(path, axis=0), axis=1) * rate


def movement_window(v: np.ndarray, fraction: float = ONSET_FRACTION,
                    min_frames: int = 10) -> tuple[int, int]:
    """(onset, offset) of the first movement: above ``fraction`` of the peak speed.

    The onset is :func:`hqp.human.metrics.movement_onsets`' first; the offset the
    first later sample (after ``min_frames``) back at or below the threshold,
    or the last sample.

    Raises:
        hqp.errors.InvalidInputError: The peak speed is below ``MIN_PEAK_SPEED``
            (no movement), or no onset.
    """
    peak = float(np.nanmax(v)) if np.size(v) else 0.0
    if not peak >= MIN_PEAK_SPEED:
        raise hqp.errors.InvalidInputError(
            f"the fingertip never moves: its peak speed is {peak:.3g} m/s, below "
            f"{MIN_PEAK_SPEED} m/s; no onset to detect (check the fingertip marker's trajectory)")
    onsets = metrics.movement_onsets(v, fraction)
    if not onsets:
        raise hqp.errors.InvalidInputError("the fingertip never moves: no onset")
    onset = onsets[0]
    below = np.flatnonzero(v[onset + min_frames:] <= fraction * v.max())
    offset = onset + min_frames + int(below[0]) if below.size else len(v) - 1
    return onset, offset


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


# --------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_residuals(trials: dict[str, TrialPlayback], path: Path) -> None:
    """Per-segment orientation residual [deg] over each trial."""
    plt = _plt()
    fig, axes = plt.subplots(len(trials), 1, figsize=(8, 2.6 * len(trials)), squeeze=False)
    for ax, (code, tp) in zip(axes[:, 0], trials.items(), strict=True):
        t = tp.playback.time
        for seg in tp.playback.segments:
            ax.plot(t, np.degrees(tp.playback.residual[seg]), label=seg)
        ax.axvspan(tp.onset / tp.orientations.rate, tp.offset / tp.orientations.rate,
                   color="0.9", zorder=0)
        ax.set_title(f"{code} ({trial_name(code)}): residual orientation error")
        ax.set_ylabel("deg")
    axes[-1, 0].set_xlabel("time [s] (shaded: first movement)")
    axes[0, 0].legend(ncol=4, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_angles(robot: hqp.Robot, trials: dict[str, TrialPlayback], path: Path) -> None:
    """Played-back elbow flexion and pronation (referred to the static trial) vs the lab's."""
    plt = _plt()
    fig, axes = plt.subplots(len(trials), 2, figsize=(11, 2.8 * len(trials)), squeeze=False)
    for row, (code, tp) in enumerate(trials.items()):
        frames = tp.lab_frames
        for col, (name, (joint, column)) in enumerate(LAB_ANGLES.items()):
            ax = axes[row, col]
            j = robot.joint_index_v(_side_joint(joint, tp.side))
            ours = np.degrees(tp.playback.q[frames, j] - tp.static_q[j])
            t = np.arange(len(ours)) / tp.orientations.rate
            cmp = tp.comparison[name]
            ax.plot(t, ours, label="played back − static")
            ax.plot(t, tp.lab[column][: len(ours)], "--", label=f"lab: {column}")
            ax.set_title(f"{code} {name}: r = {cmp.correlation:.3f}, RMS {cmp.rms:.1f}° "
                         f"(static-referred {cmp.rms_static:.1f}°)", fontsize=9)
            ax.set_ylabel("deg")
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time from onset [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_paths(trials: dict[str, TrialPlayback], reaches: dict[str, ReachAnalysis],
                 path: Path) -> None:
    """First-movement hand paths: fingertip marker, played-back palm, simulated palm."""
    plt = _plt()
    fig, axes = plt.subplots(len(reaches), 2, figsize=(10, 3.6 * len(reaches)), squeeze=False)
    for row, (code, ra) in enumerate(reaches.items()):
        a, b = ra.window
        paths = {"fingertip (RFTP)": trials[code].fingertip[a:b + 1],
                 "played-back palm": ra.captured[2].hand_position}
        for case, sim in ra.simulated.items():
            paths[f"simulated, case {case}"] = sim.hand_position[sim.rows(0)]
        for col, (i, j, label) in enumerate(((0, 1, "top view: y"), (0, 2, "side view: z"))):
            ax = axes[row, col]
            for name, p in paths.items():
                rel = p - p[0]
                ax.plot(rel[:, i], rel[:, j], label=name)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x forward from start [m]")
            ax.set_ylabel(f"{label.split(': ')[1]} [m]")
            ax.set_title(f"{code} first movement, {label.split(':')[0]}", fontsize=9)
        axes[row, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_global_sv(reaches: dict[str, ReachAnalysis], path: Path) -> None:
    """The 9 global singular values, played-back capture vs simulation (case 2)."""
    plt = _plt()
    fig, axes = plt.subplots(len(reaches), 2, figsize=(11, 2.8 * len(reaches)), squeeze=False,
                             sharey=True)
    for row, (code, ra) in enumerate(reaches.items()):
        sim = ra.simulated[2]
        series = {"played-back capture": ra.captured[2].global_singular_values,
                  "simulation": sim.global_singular_values[sim.rows(0)]}
        for col, (name, sv) in enumerate(series.items()):
            ax = axes[row, col]
            ax.plot(np.linspace(0, 1, len(sv)), sv)
            ax.set_title(f"{code}: {name}, 9 global singular values", fontsize=9)
        axes[row, 0].set_ylabel("σ")
    for ax in axes[-1]:
        ax.set_xlabel("normalised time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_level_sv(reaches: dict[str, ReachAnalysis], path: Path) -> None:
    """Translation and orientation level singular values, cases 2 and 3, capture vs sim."""
    plt = _plt()
    panels = [("translation", 2), ("translation", 3), ("orientation", 2), ("orientation", 3)]
    fig, axes = plt.subplots(len(reaches), 4, figsize=(15, 2.8 * len(reaches)), squeeze=False)
    for row, (code, ra) in enumerate(reaches.items()):
        for col, (task, case) in enumerate(panels):
            ax = axes[row, col]
            cap, sim = ra.captured[case], ra.simulated[case]
            i = CASES[case].index(task)
            c = cap.level_singular_values[:, i, :3]
            s = sim.level_singular_values[sim.rows(0), i, :3]
            for p in range(3):
                line, = ax.plot(np.linspace(0, 1, len(c)), c[:, p])
                ax.plot(np.linspace(0, 1, len(s)), s[:, p], "--", color=line.get_color())
            ax.set_title(f"{code}: {task}, case {case} (— capture, -- sim)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- report
def _deg(x: float) -> str:
    return f"{np.degrees(x):.2f}"


def _sv_summary(sv: np.ndarray) -> str:
    s = metrics.singular_value_summary(sv)
    return ", ".join(f"{m:.2f}" for m in s["mean"])


def _q(values: Sequence[float]) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):+.2f} ({v.min():+.2f} .. {v.max():+.2f})"


def _qr(values: Sequence[float]) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.1f} ({v.min():.1f} .. {v.max():.1f})"


def conventions_section(every: dict[str, dict[str, TrialPlayback]], data: str) -> list[str]:
    """The lab-convention table, the per-participant summary and the per-trial table."""
    lines = ["## The lab's joint-angle conventions", "",
             "`hqp.human.playback.UE_ADL_ANGLES` (hqp/playback/conventions.py): lab = sign × "
             "(manikin joint − zero) [deg], read from the play-back whose forearm twist comes "
             "from *twist* (`segment_orientations(..., pronation=twist)`); *zero* = the joint's "
             "value in the played-back static trial. Same sign on both sides (the manikin's "
             "and the lab's left angles are mirrored).", ""]
    lines += table(["lab column", "manikin joint", "sign", "zero", "twist", "established"],
                   [[c.column, f"`<side>_{c.joint}`", f"{c.sign:+.0f}", c.zero, c.twist,
                     "yes" if c.resolved else "no (see notes)"] for c in UE_ADL_ANGLES.values()])
    lines += ["", f"## Per-participant summary ({data})", "",
              "Every trial with an `*angles.csv`, each on its own hand, over the lab file's "
              "frames (from the onset detected here). r = Pearson correlation of the "
              "converted manikin angle with the lab's (positive when the sign holds), RMS = "
              "RMS of (converted − lab) [deg]; median (min .. max) over the trials. The last "
              "row of each participant is the former comparison: the default hand-derived "
              "twist, not converted.", ""]
    summary = []
    for subject, trials in every.items():
        n = len(trials)
        for column in UE_ADL_ANGLES:
            rows = [tp.conventions[column] for tp in trials.values() if column in tp.conventions]
            if rows:
                summary.append([subject, n, column, _q([c.correlation for c in rows]),
                                _qr([c.rms for c in rows]), _q([c.mean_difference for c in rows]),
                                _qr([c.lab_std for c in rows])])
        old = [tp.comparison["forearm_pronation"] for tp in trials.values()]
        summary.append([subject, n, "forearm pronation, hand twist, raw (former)",
                        _q([c.correlation for c in old]), _qr([c.rms for c in old]),
                        _q([c.mean_difference for c in old]), ""])
    lines += table(["participant", "trials", "lab column", "r", "RMS [deg]", "mean diff [deg]",
                    "lab std [deg]"], summary)
    short = {"elbow flexion-extension": "elbow", "forearm pronation-supination": "pronation",
             "Shoulder flexion-extension": "sh. flex", "Shoulder horiz abd-adduction":
             "sh. h-abd", "Shoulder internal-external rotation": "sh. rot",
             "wrist flexion-extension": "wr. flex", "wrist radial-ulnar deviation": "wr. dev"}
    cols = [c for c in UE_ADL_ANGLES if c in short]
    lines += ["", "### Per trial (r / RMS [deg])", ""]
    per_trial = []
    for subject, trials in every.items():
        for code, tp in trials.items():
            cells = []
            for c in cols:
                cc = tp.conventions.get(c)
                cells.append("" if cc is None else f"{cc.correlation:+.2f} / {cc.rms:.1f}")
            old = tp.comparison["forearm_pronation"]
            per_trial.append([subject, code, tp.onset, tp.lab_frames.stop - tp.onset, *cells,
                              f"{old.correlation:+.2f} / {old.rms:.1f}"])
    lines += table(["participant", "trial", "onset", "frames", *(short[c] for c in cols),
                    "pronation, hand twist raw (former)"], per_trial)
    return lines + [""]


def report(robot_info: dict, trials: dict[str, TrialPlayback],
           reaches: dict[str, ReachAnalysis], figures: list[str],
           conventions: Sequence[str] = ()) -> str:
    """The ``playback.md`` text (``conventions``: lines of :func:`conventions_section`)."""
    lines = ["# Motion-capture play-back on the manikin (paper §IV.B)", "",
             f"Generated by `{robot_info['command']}`. Data: UE-ADL "
             f"({robot_info['data']}); detailed sections: {robot_info['subject']} (MIT "
             "licence), right arm; manikin of stature "
             f"{robot_info['stature']:.3f} m ({robot_info['sex']}, {robot_info['mass']:.0f} kg) "
             "from ADLinfo.xlsx. Segment orientations: static-trial calibration, subject "
             "world, thorax kept still (`thorax=\"still\"`), forearm twist from the hand "
             f"(`pronation=\"hand\"`). Play-back: `adapt(..., scheme=\"{robot_info['scheme']}\")`, "
             "levels thorax > upper arm > forearm > hand, filter ε = λ = 0.1, tolerance 1e-8 rad "
             "on max|dq|, warm start from the previous frame.", "",
             "## Residual orientation error per segment", ""]
    residuals = []
    for code, tp in trials.items():
        pb = tp.playback
        med = pb.median_residual()
        lv = pb.limit_violations
        worst = "" if lv.worst_joint is None else \
            f" ({robot_info['joints'][lv.worst_joint]}, worst {_deg(lv.worst)}°)"
        residuals.append([
            code, pb.n_frames, *(f"{_deg(med[s])}°" for s in ("thorax", "upper_arm", "forearm",
                                                              "hand")),
            f"{np.median(pb.iterations):g} / {pb.iterations.max()}",
            f"{int(pb.converged.sum())}/{pb.n_frames}", f"{lv.steps} frames{worst}",
            f"{tp.seconds:.1f}"])
    lines += table(["trial", "frames", "thorax", "upper arm", "forearm", "hand",
                    "iterations (median / max)", "converged", "joint-limit violations",
                    "time [s]"], residuals)
    lines += ["", "Medians over the trial. The 3 shoulder joints match the upper arm exactly; "
              "the forearm keeps what its 2 joints (elbow flexion, pronation) cannot follow: the "
              "elbow's carrying angle, which the manikin's elbow lacks (see the notes).", "",
              "## Joint angles against the lab's (`*angles.csv`)", "",
              "Aligned on the movement onset detected here (RFTP low-passed at 10 Hz, first "
              "sample above 3 % of its peak speed) over the lab file's frames. *RMS* is "
              "played-back − lab; *RMS static* refers the played-back angle to its value in the "
              "static trial (the lab's zero is not documented; static-referred matches it for "
              "the elbow).", ""]
    angles = []
    for code, tp in trials.items():
        sc = tp.speed_check
        head = [code, tp.onset, tp.lab_frames.stop - tp.onset,
                f"{sc['correlation']:.3f} ({sc['best_lag']:+.0f}: {sc['best_correlation']:.3f})"]
        rows = [(name, c) for name, c in tp.comparison.items()]
        rows += [(f"{name} (twist from the {src} cluster)", c)
                 for src, cmp in tp.variants.items() for name, c in cmp.items()
                 if name == "forearm_pronation"]
        for i, (name, c) in enumerate(rows):
            angles.append([*(head if i == 0 else ["", "", "", ""]), name, f"{c.correlation:.3f}",
                           f"{c.rms:.1f}", f"{c.rms_static:.1f}",
                           f"{c.rms_static_opposite:.1f}", f"{c.mean_difference:+.1f}",
                           f"{c.amplitude_ratio:.2f}"])
    lines += table(["trial", "onset (frame)", "lab frames", "speed profile r at lag 0 (best lag)",
                    "angle", "r", "RMS [deg]", "RMS static [deg]",
                    "RMS static, lab sign reversed [deg]", "mean diff [deg]",
                    "std lab / std ours"], angles)
    lines += ["", "## First movement: hand path and singular values", "",
              "Window: onset to the first return below 3 % of the peak speed. The capture's "
              "hand path is the RFTP marker (the subject's fingertip) and the manikin's "
              "played-back palm (a different body: only orientations are played back). The "
              "simulation starts from the played-back posture at onset and reaches its final "
              "palm pose (straight line + geodesic, minimum jerk, same number of steps, "
              "stack scheme, filter ε = λ = 0.1 on every level, gaze on the target).", ""]
    paths = []
    for code, ra in reaches.items():
        d = ra.deviation
        paths.append([code, f"{ra.window[0]}–{ra.window[1]}", f"{100 * d['fingertip']:.2f} %",
                      *(f"{100 * d[k].li:.2f} % / {100 * d[k].di:.2f} %"
                        for k in ("capture", "case 2", "case 3")), f"{ra.gaze_residual:.1e}"])
    lines += table(["trial", "window", "fingertip LI", "played-back LI / DI",
                    "sim case 2 LI / DI", "sim case 3 LI / DI", "gaze error left [rad]"], paths)
    lines += ["", "Mean singular values over the first movement (played-back capture vs "
              "simulation). Global: all 9 rows of gaze + translation [m/rad] + orientation "
              "[rad/rad] stacked (order-free). Per level: the level's Jacobian projected "
              "into the null space of the levels above.", ""]
    svs = []
    for code, ra in reaches.items():
        sim2 = ra.simulated[2]
        svs.append([code, "global (9)", _sv_summary(ra.captured[2].global_singular_values),
                    _sv_summary(sim2.global_singular_values[sim2.rows(0)])])
        for task in ("translation", "orientation"):
            for case in CASES:
                i = CASES[case].index(task)
                sim = ra.simulated[case]
                svs.append([code, f"{task}, case {case} (level {i + 1})",
                            _sv_summary(ra.captured[case].level_singular_values[:, i, :3]),
                            _sv_summary(sim.level_singular_values[sim.rows(0), i, :3])])
    lines += table(["trial", "quantity", "capture", "simulation"], svs)
    lines += [""] + list(conventions)
    lines += ["## Figures", ""] + [f"- [{f}]({f})" for f in figures]
    lines += ["", "## Notes", ""] + NOTES
    return "\n".join(lines) + "\n"


NOTES = [
    "- The forearm residual is the elbow's carrying angle: the capture's elbow angles "
    "(`hqp.human.playback.elbow_angles`) give 18-23° of carrying angle in ADL001FR1 and the "
    "residual equals it frame by frame. The manikin's elbow has flexion and pronation only, so "
    "with the upper arm matched exactly (higher priority) no posture removes it; the least-error "
    "posture keeps the capture's flexion and pronation unchanged. It varies with the posture (it "
    "nearly vanishes in DR1 with the cup at the mouth, elbow flexed ~115°). The hand keeps a few "
    "degrees: the wrist's 2 joints cannot undo the twist that the forearm's residual leaves.",
    "- Forearm pronation reaches ~108° from neutral with the palm on the table, beyond the "
    "manikin's AAOS limit of 80°: the stack scheme ignores joint limits (reported as "
    "violations); `scheme=\"hqp\"` keeps them and leaves the excess in the forearm residual.",
    "- Pronation, like for like (item 4 of issue 13). The lab's forearm pronation-supination is "
    "the opposite sign of the manikin's (supination positive), zero in the static trial, and "
    "measured with the forearm cluster's twist, not the hand's. Compared raw with the default "
    "play-back (twist from the hand, ~3 times the cluster's amplitude, which in the across "
    "reaches also carries wrist motion) its r ranged from −0.98 to 0.00 over the 42 trials of "
    "ADL001 and ADL002 and its RMS was 55-114° (the +0.65 quoted in issue 13 was not "
    "reproduced here); converted by "
    "`UE_ADL_ANGLES` (sign −1, static zero, `pronation=\"forearm\"`) it is positive on every "
    "trial of both participants (r 0.44-0.97, RMS 3-14°, summary above); the lowest r are "
    "the across reaches, where the lab's pronation varies by only 1-3° (std). Left-hand trials are "
    "now played back on the left arm and compared with the left joints (the lab's file holds "
    "the moving hand's angles). Other decompositions of the elbow rotation (Cardan sequences "
    "ZYX, YXZ, XYZ, ..., referred to the static trial before or after) were tried on 24 "
    "trials: none correlates better than the manikin's joint (median r 0.84 for both ZXY and "
    "ZYX, the others lower), so the remaining scatter is the lab's frames (not documented), "
    "not a sign, zero or wrap.",
    "- Shoulder: flexion correlates at r ≈ 1 but its zero is not the static trial's (a "
    "constant offset of about −20 to −25° remains, see *mean diff*): the lab's shoulder "
    "decomposition (horizontal abduction, flexion, rotation) is not the manikin's "
    "(flexion, abduction, rotation), so only the signs are matched; no offset is fitted. "
    "ADL002's internal-external rotation varies by only 1-8° (std) per trial and its r "
    "changes sign between trials (FR3-FR5, AR3-AR5 negative): with so little motion the "
    "two decompositions' cross-talk dominates.",
    "- Wrist: neither sign nor zero of the lab's wrist angles is consistent across trials and "
    "hands (r from −0.9 to +1 with either twist source, offsets of ~50° in flexion); they "
    "are reported with the table's provisional convention and marked not established.",
    "- The lab's \"Finger Velocity\" is about 20 times our RFTP speed in m/s (its unit is not "
    "documented), but its profile matches ours at lag 0 (r ≥ 0.98), which confirms the onset "
    "alignment.",
    "- The capture has no head markers: the played-back head is aimed at the reach target by a "
    "gaze level below the segments (spine held by a posture level so that only the neck turns).",
    "- DR1's first movement runs from the start position to the mouth: the hand does not stop "
    "below 3 % of the peak speed at the cup.",
    "- The 9 global singular values fall in three groups of three in FR1 and AR1 (about 2.4, "
    "1.3 and 0.35, capture and simulation alike), the pattern the paper reports (2.1, 1.3, "
    "0.4). In DR1 the top two are larger (4-5): the gaze target (the hand at the mouth) is close "
    "to the eyes, and the gaze rows scale with 1 / distance.",
    "- The simulated paths are nearly straight by construction (straight-line targets tracked "
    "in closed loop, filter inactive at these singular values); the paper's curved simulated "
    "paths come from filter thresholds tuned against captures (`python -m hqp_benchmarks "
    "calibrate`).",
]


# ------------------------------------------------------------------ main
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the ``playback`` command."""
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help="a UE-ADL folder in the database's layout (default: the vendored "
                             "subset, hqp_benchmarks/data/ue-adl)")
    parser.add_argument("--subjects", nargs="+", default=None, metavar="ID",
                        help="participants (default: every <id>/ with <id>_static.csv)")
    parser.add_argument("--subject", default=None, help="one participant (= --subjects ID)")
    parser.add_argument("--trials", nargs="+", default=["all"], metavar="CODE",
                        help="trial codes compared with the lab's angles, or 'all' (default: "
                             "every trial with an *angles.csv)")
    parser.add_argument("--detail", nargs="*", default=list(TRIALS), metavar="CODE",
                        help="right-hand trials of the first participant given the detailed "
                             "analysis (default: FR1 AR1 DR1, those present)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="results directory")
    parser.add_argument("--scheme", default="stack", help="play-back scheme (stack or hqp)")
    parser.add_argument("--stature", type=float, default=None,
                        help="manikin stature [m] (default: the subject's height)")
    parser.add_argument("--scaled", action="store_true",
                        help="manikin scaled to the person from the static trial's markers "
                             "(hqp.human.scaling), not from stature alone")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the play-back analysis and write ``playback.md`` and figures.

    Args:
        argv: Command-line arguments (without the program and subcommand).

    Returns:
        The exit status: 0 when every trial was played back, 2 when the data
        are missing or a named trial is unknown, ``100 + n`` when n trials
        (or participants) were skipped (:func:`exit_status`; reasons in
        playback.md).
    """
    return study_main(PLAYBACK, argv)


def run(args: argparse.Namespace, parser: argparse.ArgumentParser, raw: list[str]) -> int:
    """Run the play-back analysis on parsed options (see :func:`main`)."""
    info_path = args.data / "ADLinfo.xlsx"
    if not args.data.is_dir() or not info_path.is_file():
        print(f"playback: UE-ADL data not found at {args.data} (need ADLinfo.xlsx and "
              "<id>/<id>_static.csv); pass --data DIR")
        return 2
    subjects = ([args.subject] if args.subject else args.subjects) or find_subjects(args.data)
    missing = [s for s in subjects if not (args.data / s / f"{s}_static.csv").is_file()]
    if missing or not subjects:
        print(f"playback: no participant {', '.join(missing) or '(none found)'} in "
              f"{args.data} (need <id>/<id>_static.csv); pass --subjects ID ...")
        return 2
    every: dict[str, dict[str, TrialPlayback]] = {}
    trials, reaches = {}, {}
    scalings: dict = {}
    scaled_distances: dict[str, dict[str, float]] = {}
    stature_distances: dict[str, dict[str, float]] = {}
    skipped: list[tuple[str, str]] = []  # (subject + code, reason)
    robot = info = None
    for subject in subjects:
        try:
            s_info = read_subject_info(info_path, subject)
            s_robot = manikin_for_subject(s_info, stature=args.stature)
            if args.scaled:
                stature_robot = s_robot
                s_robot, scalings[subject] = scaled_manikin(
                    read_vicon_csv(args.data / subject / f"{subject}_static.csv"), s_info,
                    stature=args.stature)
        except hqp.errors.HqpError as exc:
            skipped.append((subject, f"no manikin for the participant: {exc}"))
            continue
        available = find_trials(args.data, subject)
        codes = available if args.trials == ["all"] else list(args.trials)
        unknown = [c for c in codes if c not in available]
        if unknown and args.trials != ["all"]:
            print(f"playback: {subject} has no trial {', '.join(unknown)} with an angles file "
                  f"in {args.data} (available: {', '.join(available)})")
            return 2
        readable = []
        for code in codes:
            try:
                parse_trial_code(code)
                readable.append(code)
            except hqp.errors.InvalidInputError as exc:
                skipped.append((f"{subject}{code}", str(exc)))
        first = robot is None
        detail = [c for c in args.detail if c in readable and trial_side(c) == "R"] \
            if first else []
        every[subject] = {}
        for code in dict.fromkeys(readable + detail):
            start = time.perf_counter()
            try:
                tp = play_trial(args.data, subject, code, s_robot, scheme=args.scheme,
                                pronation_variants=("forearm",))
                if code in detail:
                    reaches[code] = analyse_reach(s_robot, tp, args.scheme)
            except hqp.errors.HqpError as exc:
                skipped.append((f"{subject}{code}", f"{type(exc).__name__}: {exc}"))
                print(f"playback: {subject} {code} skipped: {exc}", flush=True)
                continue
            if code in readable:
                every[subject][code] = tp
                if args.scaled:
                    scaled_distances.setdefault(subject, {})[code] = \
                        palm_to_fingertip_mm(s_robot, tp)
                    stature_distances.setdefault(subject, {})[code] = palm_to_fingertip_mm(
                        stature_robot, tp, adapt(stature_robot, tp.orientations,
                                                 scheme=args.scheme).q)
            if code in detail:
                trials[code] = tp
            print(f"playback: {subject} {code} done in {time.perf_counter() - start:.1f} s",
                  flush=True)
        if first:
            robot, info, detail_subject = s_robot, s_info, subject
    if robot is None:
        print(f"playback: no participant could be played back: {skipped}")
        return exit_status(len(skipped))
    args.out.mkdir(parents=True, exist_ok=True)
    figures = []
    if not args.no_figures and trials:
        for name, draw in (("residuals.png", lambda p: figure_residuals(trials, p)),
                           ("angles.png", lambda p: figure_angles(robot, trials, p)),
                           ("hand_paths.png", lambda p: figure_paths(trials, reaches, p)),
                           ("singular_values_global.png", lambda p: figure_global_sv(reaches, p)),
                           ("singular_values_levels.png", lambda p: figure_level_sv(reaches, p))):
            draw(args.out / name)
            figures.append(name)
    vendored = args.data.resolve() == DEFAULT_DATA.resolve()
    data = "the vendored subset hqp_benchmarks/data/ue-adl" if vendored else \
        f"{args.data.name}/ ({', '.join(subjects)})"
    command = "python -m hqp_benchmarks playback" + "".join(f" {a}" for a in raw)
    if not vendored:  # no machine-specific absolute path in the report
        command = command.replace(str(args.data), f".../{args.data.name}")
    robot_info = {"subject": detail_subject, "stature": float(args.stature or info["height"]),
                  "sex": "female" if info.get("gender") == "F" else "male",
                  "mass": float(info.get("mass") or float("nan")),
                  "scheme": args.scheme, "joints": robot.joint_names, "data": data,
                  "command": command}
    text = report(robot_info, trials, reaches, figures,
                  conventions=conventions_section(every, data))
    if args.scaled:
        text = text.replace("## Residual orientation error", "\n".join(
            scaled_section(scalings, scaled_distances, stature_distances))
            + "\n## Residual orientation error", 1)
    if skipped:
        text += "\n## Skipped\n\n" + "".join(f"- {what}: {why}\n" for what, why in skipped)
    (args.out / "playback.md").write_text(text, encoding="utf-8")
    print(f"playback: wrote {args.out / 'playback.md'}"
          + (f"; {len(skipped)} skipped (listed there)" if skipped else ""))
    return exit_status(len(skipped))


PLAYBACK = Study("playback", "UE-ADL captures played back on the manikin",
                 __doc__.splitlines()[0], add_arguments, run)

if __name__ == "__main__":
    raise SystemExit(main())
