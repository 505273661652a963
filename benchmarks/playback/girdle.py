"""The shoulder-girdle section of ``python -m hqp_benchmarks playback --girdle``.

Every trial is played back twice on the scaled manikin of its participant:
as in the rest of the report (23 dof, the shoulder centre fixed to the
thorax) and with the shoulder girdle (``scaled_manikin(girdle=True)``, 27
dof) whose shoulder centre follows the person's (SGTH carried by the acromion
cluster, :func:`hqp.human.playback.girdle.shoulder_centre_displacement`, a
level between the thorax and the upper arm). :func:`girdle_trial` measures,
for both: the fingertip (the registered ``<side>_fingertip`` frame) and palm
paths against the fingertip marker over the first movement (the scaled
section's metric: relative to the start, equal arc length, static thorax
frame), the joints at or outside a limit at onset, and the lab's angles
(:data:`hqp.human.playback.UE_ADL_ANGLES`). With the girdle the shoulder's
joints are gleno-humeral; the lab's shoulder columns are compared both with
them and with the thoraco-humeral angles
(:func:`hqp.human.playback.girdle.thoracohumeral_angles`, the angles the
23-dof shoulder would read). The lab's ``Scap_X/Y/Z`` columns (their
convention is not documented) are correlated with the girdle's two joints.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import hqp
from hqp.human.playback import (
    UE_ADL_ANGLES,
    adapt,
    read_vicon_csv,
    segment_orientations,
)
from hqp.human.playback.girdle import (
    shoulder_centre_displacement,
    shoulder_sequence_angles,
    thoracohumeral_angles,
)
from hqp.human.scaling import fingertip_point

from ..human.compare import path_distance
from .capture import joints_at_limits
from .run import ConventionComparison, TrialPlayback, compare_convention

__all__ = ["GirdleTrial", "girdle_section", "girdle_trial"]

_SHOULDER_COLUMNS = {"Shoulder flexion-extension": 0, "Shoulder horiz abd-adduction": 1,
                     "Shoulder internal-external rotation": 2}
_SCAP_COLUMNS = ("Scap_X", "Scap_Y", "Scap_Z")
_GIRDLE_JOINTS = ("clavicle_protraction", "clavicle_elevation")


@dataclass
class GirdleTrial:
    """One trial on the scaled manikin without and with the shoulder girdle.

    Attributes:
        subject: Participant code.
        trial: Trial code.
        side: "R" or "L".
        fingertip_mm: "plain" / "girdle" -> fingertip point vs marker RMS [mm].
        palm_mm: The same for the palm frame [mm].
        relative_mm: The fingertip point relative to the manikin's shoulder
            centre against the marker relative to the person's (the carried
            SGTH), RMS [mm]: what the arm below the shoulder leaves.
        shoulder_residual_mm: Median distance of the girdle's shoulder centre
            from its target over the first movement [mm].
        shoulder_travel_mm: The target's travel over the first movement
            (|end - start|) [mm]; the manikin's ("girdle") and the 23-dof
            manikin's ("plain", its thorax still) shoulder-centre travel.
        girdle_range_deg: Girdle joint -> (min, max) over the first movement [deg].
        at_limits: "plain" / "girdle" -> joints at or outside a limit at onset.
        conventions: "plain", "girdle" (shoulder columns thoraco-humeral)
            and "girdle-gh" (shoulder columns from the gleno-humeral joints)
            -> lab column -> :class:`ConventionComparison`.
        scap: (lab column, girdle joint) -> Pearson r over the lab frames.
    """

    subject: str
    trial: str
    side: str
    fingertip_mm: dict[str, float]
    palm_mm: dict[str, float]
    relative_mm: dict[str, float]
    shoulder_residual_mm: float
    shoulder_travel_mm: dict[str, float]
    girdle_range_deg: dict[str, tuple[float, float]]
    at_limits: dict[str, dict[str, str]]
    conventions: dict[str, dict[str, ConventionComparison]] = field(default_factory=dict)
    scap: dict[tuple[str, str], float] = field(default_factory=dict)


def _path_mm(robot: hqp.Robot, q: np.ndarray, tp: TrialPlayback, frame: str | None) -> float:
    """Fingertip point (frame None) or ``frame`` origin vs the marker, RMS [mm]."""
    a, b = tp.onset, tp.offset
    side = "right" if tp.side == "R" else "left"
    if frame is None:
        p = np.array([fingertip_point(robot, qk, side) for qk in q[a:b + 1]])
    else:
        p = np.array([robot.frame_pose(qk, f"{side}_{frame}").translation for qk in q[a:b + 1]])
    tip = tp.fingertip[a:b + 1]
    return path_distance(p - p[0], tip - tip[0])[0]


def _shoulder_travel(robot: hqp.Robot, q: np.ndarray, side: str, a: int, b: int) -> float:
    p = [robot.frame_pose(q[i], f"{side}_shoulder").translation for i in (a, b)]
    return float(1e3 * np.linalg.norm(p[1] - p[0]))


_STATIC_CACHE: dict[tuple, np.ndarray] = {}


def _static_q(robot: hqp.Robot, static, side: str, twist: str, scheme: str) -> np.ndarray:
    """Median girdle play-back of the static trial (nq,) [rad] (cached per robot)."""
    key = (str(static.path), id(robot), side, twist, scheme)
    if key not in _STATIC_CACHE:
        so = segment_orientations(static, static, side=side, world="subject", thorax="still",
                                  pronation=twist)
        centre = shoulder_centre_displacement(static, static, side)
        _STATIC_CACHE[key] = np.median(adapt(robot, so, scheme=scheme,
                                             shoulder_centre=centre).q, axis=0)
    return _STATIC_CACHE[key]


def _relative_to_shoulder_mm(robot: hqp.Robot, q: np.ndarray, tp: TrialPlayback,
                             centre: np.ndarray) -> float:
    """Fingertip relative to the shoulder centre, manikin vs person, RMS [mm].

    The person's shoulder centre: STRN + the thorax rotation times the carried
    SGTH displacement (its static offset drops out of the relative paths).
    """
    a, b = tp.onset, tp.offset
    side = "right" if tp.side == "R" else "left"
    p = np.array([fingertip_point(robot, qk, side)
                  - robot.frame_pose(qk, f"{side}_shoulder").translation for qk in q[a:b + 1]])
    so = tp.orientations
    person = so.origins["thorax"][a:b + 1] + np.einsum(
        "kij,kj->ki", so.rotations["thorax"][a:b + 1], centre[a:b + 1])
    tip = tp.fingertip[a:b + 1] - person
    return path_distance(p - p[0], tip - tip[0])[0]


def girdle_trial(data_dir: Path, tp: TrialPlayback, plain: hqp.Robot, girdle: hqp.Robot,
                 scheme: str = "stack") -> GirdleTrial:
    """Play ``tp``'s trial back with the girdle and compare it with ``tp`` (see the module).

    Args:
        data_dir: The ``ue-adl`` directory.
        tp: The trial played back on ``plain`` (:func:`~hqp_benchmarks.playback.run.play_trial`).
        plain: The scaled 23-dof manikin ``tp`` was played back on.
        girdle: The same participant's scaled manikin with the girdle.
        scheme: Play-back scheme.

    Raises:
        HqpError: A marker the girdle needs is missing, or the play-back failed.
    """
    folder = Path(data_dir) / tp.subject
    static = read_vicon_csv(folder / f"{tp.subject}_static.csv")
    capture = read_vicon_csv(folder / f"{tp.subject}{tp.trial}.csv")
    side = "right" if tp.side == "R" else "left"
    centre = shoulder_centre_displacement(static, capture, tp.side)
    runs = {"hand": adapt(girdle, tp.orientations, scheme=scheme, shoulder_centre=centre)}
    for twist in sorted({c.twist for c in UE_ADL_ANGLES.values()} - {"hand"}):
        so = segment_orientations(static, capture, side=tp.side, world="subject",
                                  thorax="still", pronation=twist)
        runs[twist] = adapt(girdle, so, scheme=scheme, shoulder_centre=centre)
    girdle_static = {t: _static_q(girdle, static, tp.side, t, scheme) for t in runs}
    q = runs["hand"].q
    a, b = tp.onset, tp.offset
    residual = runs["hand"].shoulder_residual
    ranges = {}
    for joint in _GIRDLE_JOINTS:
        j = girdle.joint_index_v(f"{side}_{joint}")
        ranges[joint] = (float(np.degrees(q[a:b + 1, j].min())),
                         float(np.degrees(q[a:b + 1, j].max())))
    target = runs["hand"].shoulder_target
    out = GirdleTrial(
        subject=tp.subject, trial=tp.trial, side=tp.side,
        fingertip_mm={"plain": _path_mm(plain, tp.playback.q, tp, None),
                      "girdle": _path_mm(girdle, q, tp, None)},
        palm_mm={"plain": _path_mm(plain, tp.playback.q, tp, "palm"),
                 "girdle": _path_mm(girdle, q, tp, "palm")},
        relative_mm={"plain": _relative_to_shoulder_mm(plain, tp.playback.q, tp, centre),
                     "girdle": _relative_to_shoulder_mm(girdle, q, tp, centre)},
        shoulder_residual_mm=float(1e3 * np.nanmedian(residual[a:b + 1])),
        shoulder_travel_mm={"target": float(1e3 * np.linalg.norm(target[b] - target[a])),
                            "girdle": _shoulder_travel(girdle, q, side, a, b),
                            "plain": _shoulder_travel(plain, tp.playback.q, side, a, b)},
        girdle_range_deg=ranges,
        at_limits={"plain": joints_at_limits(plain, tp.playback.q[a]),
                   "girdle": joints_at_limits(girdle, q[a])},
    )
    frames = tp.lab_frames
    out.conventions["plain"] = dict(tp.conventions)
    for label in ("girdle", "girdle-gh"):
        robot, qs, statics = girdle, {t: r.q for t, r in runs.items()}, girdle_static
        out.conventions[label] = {}
        for column, conv in UE_ADL_ANGLES.items():
            if column not in tp.lab:
                continue
            joint = conv.manikin_joint(tp.side)
            qc, qs0 = qs[conv.twist], statics[conv.twist]
            if label == "girdle" and column in _SHOULDER_COLUMNS:
                k = _SHOULDER_COLUMNS[column]
                ours = np.degrees(thoracohumeral_angles(robot, qc[frames], side)[:, k])
                zero = float(np.degrees(thoracohumeral_angles(robot, qs0, side)[k]))
                joint = f"thoraco-humeral {conv.joint}"
            else:
                j = robot.joint_index_v(joint)
                ours, zero = np.degrees(qc[frames, j]), float(np.degrees(qs0[j]))
            out.conventions[label][column] = compare_convention(
                conv, joint, ours, tp.lab[column][: len(ours)], zero)
    # The capture's own humerus relative to the acromion cluster (no manikin).
    so_static = segment_orientations(static, static, side=tp.side, world="subject",
                                     thorax="still", segments=("thorax", "shoulder",
                                                               "upper_arm"))
    acromion = shoulder_sequence_angles(tp.orientations.relative("shoulder", "upper_arm"),
                                        side)
    acromion_zero = np.nanmedian(shoulder_sequence_angles(
        so_static.relative("shoulder", "upper_arm"), side), axis=0)
    out.conventions["acromion"] = {}
    for column, k in _SHOULDER_COLUMNS.items():
        if column in tp.lab:
            conv = UE_ADL_ANGLES[column]
            ours = np.degrees(acromion[frames, k])
            out.conventions["acromion"][column] = compare_convention(
                conv, f"capture humerus in acromion cluster, {conv.joint}", ours,
                tp.lab[column][: len(ours)], float(np.degrees(acromion_zero[k])))
    for column in _SCAP_COLUMNS:
        if column not in tp.lab:
            continue
        for joint in _GIRDLE_JOINTS:
            x = q[frames, girdle.joint_index_v(f"{side}_{joint}")]
            y = np.asarray(tp.lab[column][: len(x)], dtype=float)
            x = x[: len(y)]
            ok = np.isfinite(x) & np.isfinite(y)
            r = float(np.corrcoef(x[ok], y[ok])[0, 1]) if ok.sum() > 2 and x[ok].std() > 0 \
                and y[ok].std() > 0 else float("nan")
            out.scap[(column, joint)] = r
    return out


def _med(values: Sequence[float]) -> str:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not v.size:
        return "–"
    return f"{np.median(v):.1f} ({v.min():.1f} .. {v.max():.1f})"


def _med_r(values: Sequence[float]) -> str:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not v.size:
        return "–"
    return f"{np.median(v):+.2f} ({v.min():+.2f} .. {v.max():+.2f})"


def girdle_section(trials: Sequence[GirdleTrial]) -> list[str]:
    """Markdown lines of the girdle section (see the module docstring)."""
    lines = ["## The shoulder girdle (`--girdle`)", "",
             "Each trial played back on the participant's scaled manikin without (*plain*, "
             "23 dof, the section above) and with the shoulder girdle (*girdle*, "
             "`scaled_manikin(girdle=True)`, 27 dof: sternoclavicular protraction and "
             "elevation per side, the clavicle measured on the static trial, rows "
             "*clavicle* of the scaling tables). The girdle's level sits between the thorax "
             "and the upper arm: the manikin's shoulder centre in its thorax frame follows "
             "the person's (SGTH carried by the acromion cluster SSHO1-4, relative to the "
             "thorax, minus its static position; "
             "`hqp.human.playback.girdle.shoulder_centre_displacement`). Paths over the first "
             "movement against the fingertip marker, RMS, relative to the start, equal arc "
             "length; *fingertip* is the registered `<side>_fingertip` frame.", ""]
    by_subject: dict[str, list[GirdleTrial]] = {}
    for t in trials:
        by_subject.setdefault(t.subject, []).append(t)
    groups = list(by_subject.items()) + ([("all", list(trials))] if len(by_subject) > 1 else [])
    lines += ["| participant | trials | fingertip plain [mm] | fingertip girdle [mm] | "
              "fingertip relative to the shoulder, girdle [mm] | palm plain [mm] | palm girdle "
              "[mm] | shoulder target travel [mm] | girdle shoulder travel [mm] | shoulder "
              "residual [mm] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, ts in groups:
        lines.append(
            f"| {name} | {len(ts)} | {_med([t.fingertip_mm['plain'] for t in ts])} | "
            f"{_med([t.fingertip_mm['girdle'] for t in ts])} | "
            f"{_med([t.relative_mm['girdle'] for t in ts])} | "
            f"{_med([t.palm_mm['plain'] for t in ts])} | "
            f"{_med([t.palm_mm['girdle'] for t in ts])} | "
            f"{_med([t.shoulder_travel_mm['target'] for t in ts])} | "
            f"{_med([t.shoulder_travel_mm['girdle'] for t in ts])} | "
            f"{_med([t.shoulder_residual_mm for t in ts])} |")
    lines += ["", "Median (min .. max) over the trials. *Fingertip relative to the "
              "shoulder*: the manikin's fingertip point relative to its shoulder centre "
              "against the marker relative to the person's (the carried SGTH): the part of "
              "the gap below the shoulder, which no girdle removes. *Shoulder residual*: the "
              "girdle's shoulder centre against its target (its two joints cannot change the "
              "distance from the sternoclavicular joint, which the carried SGTH does; a "
              "constant part of it does not move the paths, which are taken relative to "
              "their start).", "",
              "### Per trial", "",
              "| participant | trial | fingertip plain / girdle [mm] | palm plain / girdle [mm] "
              "| protraction [deg] | elevation [deg] | at a limit at onset, plain | at a limit "
              "at onset, girdle |", "|---|---|---|---|---|---|---|---|"]
    for t in trials:
        pr, el = t.girdle_range_deg["clavicle_protraction"], t.girdle_range_deg[
            "clavicle_elevation"]
        lines.append(
            f"| {t.subject} | {t.trial} | {t.fingertip_mm['plain']:.1f} / "
            f"{t.fingertip_mm['girdle']:.1f} | {t.palm_mm['plain']:.1f} / "
            f"{t.palm_mm['girdle']:.1f} | {pr[0]:.1f} .. {pr[1]:.1f} | {el[0]:.1f} .. "
            f"{el[1]:.1f} | {', '.join(t.at_limits['plain']) or '–'} | "
            f"{', '.join(t.at_limits['girdle']) or '–'} |")
    counts = {}
    for label in ("plain", "girdle"):
        c: dict[str, int] = {}
        for t in trials:
            for joint in t.at_limits[label]:
                key = joint.replace("right_", "").replace("left_", "")
                c[key] = c.get(key, 0) + 1
        counts[label] = c
    lines += ["", "Joints at or outside a limit at onset (both sides pooled, of "
              f"{len(trials)} trials): plain "
              + (", ".join(f"{k} {v}" for k, v in sorted(counts['plain'].items())) or "none")
              + "; girdle "
              + (", ".join(f"{k} {v}" for k, v in sorted(counts['girdle'].items())) or "none")
              + ".", "",
              "### Lab angles with the girdle", "",
              "r and RMS of the converted angle against the lab's "
              "(`UE_ADL_ANGLES`), median (min .. max) over the trials; *mean diff* = converted − "
              "lab. *girdle*: the shoulder columns from the thoraco-humeral angles (upper arm "
              "relative to the thorax in the shoulder's joint sequence); *girdle, GH joints*: "
              "from the manikin's gleno-humeral joints.", "",
              "*capture, acromion*: no manikin, the capture's humerus relative to the acromion "
              "cluster's segment (instead of the thorax) split in the same sequence, "
              "static-referred (shoulder columns only).", "",
              "| participant | lab column | r plain | r girdle | r girdle, GH joints | r capture, "
              "acromion | RMS plain [deg] | RMS girdle [deg] | RMS girdle, GH joints [deg] | "
              "RMS capture, acromion [deg] | mean diff plain [deg] | mean diff girdle | mean "
              "diff girdle, GH joints | mean diff capture, acromion |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    columns = list(UE_ADL_ANGLES)
    for name, ts in groups:
        for column in columns:
            got = [t for t in ts if column in t.conventions.get("plain", {})]
            if not got:
                continue

            def vals(label, attr, got=got, column=column):
                return [getattr(t.conventions[label][column], attr) for t in got
                        if column in t.conventions.get(label, {})]

            labels = ("plain", "girdle", "girdle-gh", "acromion")
            cells = ([_med_r(vals(la, "correlation")) for la in labels]
                     + [_med(vals(la, "rms")) for la in labels]
                     + [_med(vals(la, "mean_difference")) for la in labels])
            lines.append(f"| {name} | {column} | " + " | ".join(cells) + " |")
    scap = [(c, j) for c in _SCAP_COLUMNS for j in _GIRDLE_JOINTS]
    if any(key in t.scap for t in trials for key in scap):
        lines += ["", "The lab's scapular columns against the girdle's joints (Pearson r over "
                  "the lab frames, median (min .. max); the lab's scapular convention is not "
                  "documented):", "",
                  "| participant | " + " | ".join(f"{c} ~ {j.replace('clavicle_', '')}"
                                                   for c, j in scap) + " |",
                  "|---|" + "---|" * len(scap)]
        for name, ts in groups:
            lines.append(f"| {name} | " + " | ".join(
                _med_r([t.scap.get(key, float('nan')) for t in ts]) for key in scap) + " |")
    lines.append("")
    return lines
