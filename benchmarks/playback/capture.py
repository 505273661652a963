"""A captured UE-ADL trial's signals: hand, task, fingertip path, speed, movement window.

The library part of the play-back study: the ``human`` benchmark and the
``lab-conventions`` and ``human-models`` commands read captures through it.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.signal import butter, filtfilt

import hqp
from hqp.human import metrics
from hqp.human.playback import (
    MarkerData,
    SegmentOrientations,
    fill_gaps,
    read_vicon_csv,
    segment_orientations,
)

from ..data import parse_trial_code, trial_files

TRIAL_NAMES = {"forward": "forward reach", "across": "reach across", "drinking": "drinking",
               "comb": "combing the hair"}

ONSET_FRACTION = 0.03  # the lab's onset rule: 3 % of the peak finger speed
#: [m/s] Peak fingertip speed below which a trial holds no movement (marker noise
#: and filtering leave a frozen marker ~1e-15 m/s; a reach peaks near 0.5 m/s).
MIN_PEAK_SPEED = 0.05
CUTOFF = 10.0  # [Hz] the lab's low-pass (4th-order Butterworth)
SPINE = tuple(f"{a}_{b}" for a in ("lumbar", "thoracic") for b in ("flexion", "lateral",
                                                                    "rotation"))

#: Distance [rad] to a joint limit within which a joint counts as *at* the limit.
AT_LIMIT = 1e-6


def joints_at_limits(robot: hqp.Robot, q: np.ndarray, tol: float = AT_LIMIT) -> dict[str, str]:
    """Joints of ``q`` (nq,) [rad] at or outside a limit: name -> ``"lower"``/``"upper"``.

    Only joints with one q per dof (the manikin's) are checked.
    """
    out = {}
    for i, name in enumerate(robot.joint_names):
        if q[i] <= robot.lower[i] + tol:
            out[name] = "lower"
        elif q[i] >= robot.upper[i] - tol:
            out[name] = "upper"
    return out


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


class FirstMovement(NamedTuple):
    """A trial's first movement, read and cut from its markers (:func:`first_movement`).

    Attributes:
        trial: The trial's markers.
        orientations: Its segment orientations (subject world, thorax held still), every frame.
        tip: The fingertip marker path (k, 3) [m], every frame.
        onset: First frame of the movement (:func:`movement_window`).
        offset: Its last frame.
        rotations: The segments' rotations (onset..offset, 3, 3) the play-back adapts to,
            shoulder left out.
    """

    trial: MarkerData
    orientations: SegmentOrientations
    tip: np.ndarray
    onset: int
    offset: int
    rotations: dict[str, np.ndarray]


def first_movement(spec) -> FirstMovement:
    """Read ``spec``'s static and trial files and cut the trial's first movement.

    Args:
        spec: A trial (``static``, ``path``, ``side``: the attributes of
            :class:`hqp_benchmarks.human.trials.TrialSpec`).

    Raises:
        hqp.errors.HqpError: Unreadable files, untracked markers, no movement.
    """
    static = read_vicon_csv(spec.static)
    trial = read_vicon_csv(spec.path)
    so = segment_orientations(static, trial, side=spec.side, world="subject", thorax="still")
    tip = fingertip(trial, so.world_rotation, marker=f"{spec.side}FTP")
    a, b = movement_window(speed(tip, trial.rate))
    rots = {s: r[a:b + 1] for s, r in so.rotations.items() if s != "shoulder"}
    return FirstMovement(trial, so, tip, a, b, rots)
