"""The follow section of ``python -m hqp_benchmarks playback --follow``: the hand's error budget.

For every trial, :func:`follow_trial` measures where the played-back
fingertip's path error against the person's fingertip marker comes from, and
how much the play-back's position options remove.

*Budget* (on the default play-back: scaled 23-dof manikin, orientations only,
thorax still, root fixed): the manikin's fingertip path is compared with the
marker's (the scaled section's metric: first movement, relative to the start,
equal arc length) after substituting, one at a time, a captured quantity for
the manikin's:

* *trunk*: the manikin's path plus the sternum marker's displacement (the
  trunk translation a fixed root does not follow);
* *shoulder / elbow / wrist*: the person's joint centre (SGTH, EJC, WJC,
  each carried by its segment's cluster) plus the manikin's fingertip
  relative to its own joint there: what is left below that joint;
* *IK*: the manikin's fingertip against the chain of the captured target
  orientations with the manikin's segment vectors, hung from the manikin's
  shoulder: what the play-back's levels leave of the orientations.

*Variants* (each a play-back option of :func:`hqp.human.playback.adapt`):

* ``orientations``: the default (``tp.playback``);
* ``+ trunk``: ``thorax_translation`` from the sternum marker
  (:func:`hqp.human.playback.centres.sternum_displacement`);
* ``+ trunk, girdle``: the girdle manikin, ``shoulder_centre`` as
  ``--girdle`` does, and the trunk;
* ``+ trunk, girdle, wrist, fingertip``: and ``joint_centres`` with the
  wrist centre then the fingertip marker
  (:func:`hqp.human.playback.centres.joint_centre_targets`), above the arm's
  orientation levels.

Each variant: fingertip-frame and palm paths against the marker, position
levels' residuals, converged frames, and the lab's angles
(:data:`hqp.human.playback.UE_ADL_ANGLES`; girdle variants read the
shoulder columns thoraco-humerally, as ``--girdle`` does), the static
posture played back with the same options.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import hqp
from hqp.human.playback import (
    UE_ADL_ANGLES,
    adapt,
    read_vicon_csv,
    segment_orientations,
    shoulder_centre_displacement,
)
from hqp.human.playback.centres import (
    JOINT_CENTRE_FRAMES,
    joint_centre_targets,
    sternum_displacement,
)
from hqp.human.playback.girdle import thoracohumeral_angles
from hqp.human.scaling import fingertip_point

from ..human.compare import path_distance
from .run import ConventionComparison, TrialPlayback, compare_convention

__all__ = ["FollowTrial", "VARIANTS", "follow_section", "follow_trial", "person_point"]

#: Variant label -> (girdle manikin, trunk translation, joint centres in level order).
VARIANTS = {
    "orientations": (False, False, ()),
    "+ trunk": (False, True, ()),
    "+ trunk, girdle": (True, True, ()),
    "+ trunk, girdle, wrist, fingertip": (True, True, ("wrist", "fingertip")),
}
_SHOULDER_COLUMNS = {"Shoulder flexion-extension": 0, "Shoulder horiz abd-adduction": 1,
                     "Shoulder internal-external rotation": 2}
BUDGET = ("baseline", "trunk", "shoulder", "elbow", "wrist", "IK")


@dataclass
class FollowTrial:
    """One trial's budget and play-back variants (see the module docstring).

    Attributes:
        subject: Participant code.
        trial: Trial code.
        budget: Row of :data:`BUDGET` -> RMS [mm].
        fingertip_mm: Variant -> fingertip frame vs marker RMS [mm].
        palm_mm: Variant -> palm frame vs marker RMS [mm].
        person_palm_mm: Variant -> palm frame vs the person's palm RMS [mm]:
            the same point of the hand, the manikin's palm offset carried by
            the person's hand frame (:func:`person_point`).
        residual_mm: Variant -> position level -> median residual over the
            first movement [mm].
        converged: Variant -> fraction of the first movement's frames converged.
        conventions: Variant -> lab column -> :class:`ConventionComparison`.
    """

    subject: str
    trial: str
    budget: dict[str, float]
    fingertip_mm: dict[str, float] = field(default_factory=dict)
    palm_mm: dict[str, float] = field(default_factory=dict)
    person_palm_mm: dict[str, float] = field(default_factory=dict)
    residual_mm: dict[str, dict[str, float]] = field(default_factory=dict)
    converged: dict[str, float] = field(default_factory=dict)
    conventions: dict[str, dict[str, ConventionComparison]] = field(default_factory=dict)


def _points(robot: hqp.Robot, q: np.ndarray, frame: str) -> np.ndarray:
    return np.array([robot.frame_pose(qk, frame).translation for qk in q])


def person_point(tp: TrialPlayback, robot: hqp.Robot, frame: str) -> np.ndarray:
    """A manikin hand point on the person's hand: the captured path of the same point [m].

    The point's offset in the manikin's hand frame (constant: the hand is
    rigid) is carried by the person's hand frame (origin WJC, axes from the
    hand markers, the frame the manikin's hand is matched to), as the
    fingertip marker is registered the other way round
    (:func:`hqp.human.scaling.fingertip_in_hand`). The palm has no marker:
    against the fingertip marker its path differs by the hand's rotation
    times the 10-20 cm between the two points, whatever the posture.

    Args:
        tp: The played-back trial (its ``orientations``: the person's frames).
        robot: The manikin, with ``frame`` fixed to ``<side>_hand``.
        frame: A frame of the hand, e.g. ``"right_palm"``.

    Returns:
        The point's path in the play-back's subject world [m], shape (k, 3).
    """
    side = "right" if tp.side == "R" else "left"
    q0 = robot.neutral()
    hand = robot.frame_pose(q0, f"{side}_hand")
    local = hand.rotation.T @ (robot.frame_pose(q0, frame).translation - hand.translation)
    so = tp.orientations
    return so.origins["hand"] + np.einsum("kij,j->ki", so.rotations["hand"], local)


def _budget(robot: hqp.Robot, tp: TrialPlayback) -> dict[str, float]:
    a, b = tp.onset, tp.offset
    side = "right" if tp.side == "R" else "left"
    q = tp.playback.q[a:b + 1]
    tip = tp.fingertip[a:b + 1]

    def rms(p: np.ndarray, ref: np.ndarray = tip) -> float:
        return path_distance(p - p[0], ref - ref[0])[0]

    m_tip = np.array([fingertip_point(robot, qk, side) for qk in q])
    joints = {"shoulder": f"{side}_upper_arm", "elbow": f"{side}_forearm",
              "wrist": f"{side}_hand"}
    m = {k: _points(robot, q, f) for k, f in joints.items()}
    origins = tp.orientations.origins
    person = {"shoulder": origins["upper_arm"], "elbow": origins["forearm"],
              "wrist": origins["hand"]}
    strn = origins["thorax"][a:b + 1]
    out = {"baseline": rms(m_tip), "trunk": rms(m_tip + strn - strn[0])}
    for k in joints:
        out[k] = rms(person[k][a:b + 1] + m_tip - m[k])
    q0 = q[0]
    vectors = []
    for parent, child in (("shoulder", "elbow"), ("elbow", "wrist")):
        frame = robot.frame_pose(q0, joints[parent])
        vectors.append(frame.rotation.T @ (m[child][0] - m[parent][0]))
    hand = robot.frame_pose(q0, joints["wrist"])
    vectors.append(hand.rotation.T @ (m_tip[0] - m["wrist"][0]))
    targets = tp.playback.targets
    chain = m["shoulder"] + sum(targets[s][a:b + 1] @ v for s, v in
                                zip(("upper_arm", "forearm", "hand"), vectors, strict=True))
    out["IK"] = rms(m_tip, chain)
    return out


_STATIC_CACHE: dict[tuple, np.ndarray] = {}


def _options(robot: hqp.Robot, static, trial, side: str, spec) -> dict:
    girdle, trunk, centres = spec
    kwargs = {}
    if trunk:
        kwargs["thorax_translation"] = sternum_displacement(static, trial, side)
    if girdle:
        kwargs["shoulder_centre"] = shoulder_centre_displacement(static, trial, side)
    if centres:
        kwargs["joint_centres"] = joint_centre_targets(robot, static, trial, side, centres)
    return kwargs


def _static_q(robot: hqp.Robot, static, side: str, twist: str, spec, scheme: str
              ) -> np.ndarray:
    """Median static play-back with ``spec``'s options (cached), started as the trials are."""
    key = (str(static.path), id(robot), side, twist, spec, scheme)
    if key not in _STATIC_CACHE:
        so = segment_orientations(static, static, side=side, world="subject", thorax="still",
                                  pronation=twist)
        start = None
        if spec[2]:  # positions: from the same manikin's orientation-only static posture
            start = _static_q(robot, static, side, twist, spec[:2] + ((),), scheme)
        kwargs = _options(robot, static, static, side, spec)
        _STATIC_CACHE[key] = np.median(adapt(robot, so, scheme=scheme, initial=start,
                                             **kwargs).q, axis=0)
    return _STATIC_CACHE[key]


def follow_trial(data_dir: Path, tp: TrialPlayback, plain: hqp.Robot, girdle: hqp.Robot,
                 scheme: str = "stack") -> FollowTrial:
    """The budget and every :data:`VARIANTS` play-back of ``tp``'s trial.

    Args:
        data_dir: The ``ue-adl`` directory.
        tp: The trial played back on ``plain`` (the default play-back).
        plain: The participant's scaled 23-dof manikin (with fingertip frames).
        girdle: The same with the shoulder girdle.
        scheme: Play-back scheme.

    Raises:
        HqpError: A marker an option needs is missing, or a play-back failed.
    """
    folder = Path(data_dir) / tp.subject
    static = read_vicon_csv(folder / f"{tp.subject}_static.csv")
    capture = read_vicon_csv(folder / f"{tp.subject}{tp.trial}.csv")
    side = "right" if tp.side == "R" else "left"
    a, b = tp.onset, tp.offset
    out = FollowTrial(tp.subject, tp.trial, _budget(plain, tp))
    twists = sorted({c.twist for c in UE_ADL_ANGLES.values()} | {"hand"})
    tip = tp.fingertip[a:b + 1]
    previous: dict[tuple[bool, str], np.ndarray] = {}
    for label, spec in VARIANTS.items():
        robot = girdle if spec[0] else plain
        runs = {}
        for twist in twists:
            if label == "orientations" and twist == "hand":
                runs[twist] = tp.playback
                continue
            so = tp.orientations if twist == "hand" else segment_orientations(
                static, capture, side=tp.side, world="subject", thorax="still", pronation=twist)
            # Start where the previous option on the same manikin started, not from the
            # rest posture: position levels alone admit a flipped wrist far from it.
            start = previous.get((spec[0], twist))
            runs[twist] = adapt(robot, so, scheme=scheme, initial=start,
                                **_options(robot, static, capture, tp.side, spec))
        for twist, run in runs.items():
            previous[(spec[0], twist)] = run.q[0]
        played = runs["hand"]
        q = played.q[a:b + 1]
        ft = np.array([fingertip_point(robot, qk, side) for qk in q])
        palm = _points(robot, q, f"{side}_palm")
        out.fingertip_mm[label] = path_distance(ft - ft[0], tip - tip[0])[0]
        out.palm_mm[label] = path_distance(palm - palm[0], tip - tip[0])[0]
        own = person_point(tp, robot, f"{side}_palm")[a:b + 1]
        out.person_palm_mm[label] = path_distance(palm - palm[0], own - own[0])[0]
        out.residual_mm[label] = {_level_name(k, side): float(1e3 * np.nanmedian(v[a:b + 1]))
                                  for k, v in played.position_residual.items()}
        if played.shoulder_residual is not None:
            out.residual_mm[label]["shoulder"] = float(
                1e3 * np.nanmedian(played.shoulder_residual[a:b + 1]))
        out.converged[label] = float(np.mean(played.converged[a:b + 1]))
        frames = tp.lab_frames
        out.conventions[label] = {}
        for column, conv in UE_ADL_ANGLES.items():
            if column not in tp.lab:
                continue
            qc = runs[conv.twist].q
            qs0 = _static_q(robot, static, tp.side, conv.twist, spec, scheme)
            joint = conv.manikin_joint(tp.side)
            if spec[0] and column in _SHOULDER_COLUMNS:
                k = _SHOULDER_COLUMNS[column]
                ours = np.degrees(thoracohumeral_angles(robot, qc[frames], side)[:, k])
                zero = float(np.degrees(thoracohumeral_angles(robot, qs0, side)[k]))
            else:
                j = robot.joint_index_v(joint)
                ours, zero = np.degrees(qc[frames, j]), float(np.degrees(qs0[j]))
            out.conventions[label][column] = compare_convention(
                conv, joint, ours, tp.lab[column][: len(ours)], zero)
    return out


def _level_name(level: str, side: str) -> str:
    """A position level's name without its side, so that both arms pool: "fingertip"."""
    for centre, template in JOINT_CENTRE_FRAMES.items():
        if level == template.format(side=side):
            return centre
    return level


def _stat(values) -> str:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not v.size:
        return "–"
    return f"{np.median(v):.1f} ({v.min():.1f} .. {v.max():.1f})"


def _stat_r(values) -> str:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not v.size:
        return "–"
    return f"{np.median(v):+.2f} ({v.min():+.2f} .. {v.max():+.2f})"


def follow_section(trials: list[FollowTrial]) -> list[str]:
    """Markdown lines: the error budget and the variants' paths, residuals and lab angles."""
    groups: dict[str, list[FollowTrial]] = {}
    for ft in trials:
        groups.setdefault(ft.subject, []).append(ft)
    groups["all"] = list(trials)
    lines = ["## Following the person (`--follow`): the hand's error budget", "",
             "Fingertip frame (the person's marker registered on the manikin's hand) against "
             "the fingertip marker over the first movement, RMS, relative to the start, equal "
             "arc length [mm], on the default play-back (scaled 23-dof manikin, orientations "
             "only, thorax still, root fixed). *baseline*: as played back; *trunk*: plus the "
             "sternum marker's displacement; *shoulder / elbow / wrist*: the person's joint "
             "centre (SGTH, EJC, WJC, carried by their clusters) plus the manikin's fingertip "
             "relative to its own joint (what is left below that joint); *IK*: the manikin's "
             "fingertip against the chain of the captured target orientations with the "
             "manikin's segment vectors from its shoulder (what the levels leave of the "
             "orientations, not a substitution against the marker).", "",
             "| participant | trials | " + " | ".join(BUDGET) + " |",
             "|---|---|" + "---|" * len(BUDGET)]
    for name, group in groups.items():
        lines.append(f"| {name} | {len(group)} | " + " | ".join(
            _stat([ft.budget[k] for ft in group]) for k in BUDGET) + " |")
    lines += ["", "Median (min .. max) over the trials. Per trial:", "",
              "| participant | trial | " + " | ".join(BUDGET) + " |",
              "|---|---|" + "---|" * len(BUDGET)]
    for ft in trials:
        lines.append(f"| {ft.subject} | {ft.trial} | "
                     + " | ".join(f"{ft.budget[k]:.1f}" for k in BUDGET) + " |")
    labels = list(VARIANTS)
    lines += ["", "### Play-back options", "",
              "Variants of `adapt`: *+ trunk* `thorax_translation=sternum_displacement(...)` "
              "(the thorax origin follows STRN from the trial's first frame; the lumbar pair "
              "moves it, the root stays fixed); *girdle* the girdle manikin with "
              "`shoulder_centre` (as `--girdle`); *wrist, fingertip* `joint_centres=` "
              "`joint_centre_targets(..., centres=(\"wrist\", \"fingertip\"))`: the person's "
              "wrist centre, then the fingertip marker, relative to the still thorax and moved "
              "so the static shoulders coincide, as position levels above the arm's "
              "orientation levels. *converged*: frames of the first movement whose iteration "
              "reached the tolerance within 50 steps. *palm* is the manikin's palm against the "
              "fingertip marker (two points of the hand: a turning hand separates their "
              "paths); *palm vs person's palm* against the same point on the person's hand "
              "(the manikin's palm offset carried by the person's hand frame, WJC and the "
              "hand markers).", "",
              "| participant | variant | fingertip [mm] | palm [mm] | palm vs person's palm "
              "[mm] | position residuals, median [mm] | converged |",
              "|---|---|---|---|---|---|---|"]
    for name, group in groups.items():
        for label in labels:
            keys = sorted({k for ft in group for k in ft.residual_mm[label]})
            medians = {k: np.median([ft.residual_mm[label][k] for ft in group
                                     if k in ft.residual_mm[label]]) for k in keys}
            res = ", ".join(f"{k} {v:.1f}" for k, v in medians.items()) or "–"
            lines.append(f"| {name} | {label} | "
                         f"{_stat([ft.fingertip_mm[label] for ft in group])} | "
                         f"{_stat([ft.palm_mm[label] for ft in group])} | "
                         f"{_stat([ft.person_palm_mm[label] for ft in group])} | {res} | "
                         f"{np.mean([ft.converged[label] for ft in group]):.2f} |")
    lines += ["", "Per trial, fingertip / palm / palm vs person's palm [mm]:", "",
              "| participant | trial | " + " | ".join(labels) + " |",
              "|---|---|" + "---|" * len(labels)]
    for ft in trials:
        lines.append(f"| {ft.subject} | {ft.trial} | " + " | ".join(
            f"{ft.fingertip_mm[v]:.1f} / {ft.palm_mm[v]:.1f} / {ft.person_palm_mm[v]:.1f}"
            for v in labels) + " |")
    columns = [c for c in UE_ADL_ANGLES if any(c in ft.conventions[labels[0]] for ft in trials)]
    lines += ["", "### Lab angles per option", "",
              "r and RMS [deg] of each converted angle against the lab's (`UE_ADL_ANGLES`), "
              "median (min .. max) over the trials; girdle variants read the shoulder columns "
              "thoraco-humerally (as `--girdle`).", "",
              "| participant | lab column | " + " | ".join(f"r {v}" for v in labels) + " | "
              + " | ".join(f"RMS {v}" for v in labels) + " |",
              "|---|---|" + "---|" * (2 * len(labels))]
    for name, group in groups.items():
        for column in columns:
            rs = [_stat_r([ft.conventions[v][column].correlation for ft in group
                           if column in ft.conventions[v]]) for v in labels]
            rms = [_stat([ft.conventions[v][column].rms for ft in group
                          if column in ft.conventions[v]]) for v in labels]
            lines.append(f"| {name} | {column} | " + " | ".join(rs + rms) + " |")
    return lines + [""]
