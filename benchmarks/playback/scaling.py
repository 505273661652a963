"""The scaled-manikin section of ``python -m hqp_benchmarks playback --scaled``.

:func:`scaled_section` writes, for each participant, the segment lengths
measured on the static trial (:mod:`hqp.human.scaling`) and, for every trial
played back, the RMS distance between the played-back palm path and the
person's fingertip-marker path over the first movement (onset to offset,
both relative to their start, resampled at equal arc length, in the static
thorax frame), beside the same on the stature manikin when given.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hqp.human.scaling import SegmentScaling

from ..human.compare import path_distance

__all__ = ["palm_to_fingertip_mm", "scaled_section"]


def palm_to_fingertip_mm(robot, tp, q: np.ndarray | None = None) -> float:
    """Palm vs fingertip RMS [mm] over a :class:`TrialPlayback`'s first movement.

    Args:
        robot: The manikin the posture ``q`` belongs to.
        tp: The trial's play-back (onset, offset, side, fingertip path).
        q: The played-back trajectory on ``robot`` (k, nq) [rad]; default
            ``tp.playback.q``.
    """
    a, b = tp.onset, tp.offset
    side = "right" if tp.side == "R" else "left"
    q = tp.playback.q if q is None else q
    palm = np.array([robot.frame_pose(qk, f"{side}_palm").translation for qk in q[a:b + 1]])
    tip = tp.fingertip[a:b + 1]
    return path_distance(palm - palm[0], tip - tip[0])[0]


def scaled_section(scalings: Mapping[str, SegmentScaling],
                   distances: Mapping[str, Mapping[str, float]],
                   stature_distances: Mapping[str, Mapping[str, float]] | None = None
                   ) -> list[str]:
    """Markdown lines: the scaling tables and the palm-to-fingertip distances.

    Args:
        scalings: Participant -> its :class:`SegmentScaling`.
        distances: Participant -> trial -> palm-to-fingertip RMS [mm] (scaled).
        stature_distances: The same on the stature manikin, or None.
    """
    lines = ["## The manikin scaled to the person (static-trial marker pairs)", "",
             "Segment lengths from the static trial (`hqp.human.scaling.scaled_manikin`: "
             "SGTH–EJC, EJC–WJC, WJC–SFTP, RGTH–LGTH; mean of both sides; the trunk has no "
             "marker pair and keeps its stature ratio) and the elbow's carrying angle "
             "(`measure_carrying_angle`), built into the manikin's elbow. Only orientations are "
             "played back, so the lengths change the hand path, not the joint angles; the "
             "carrying angle tilts the forearm frame and so changes the elbow, forearm and "
             "wrist angles: every table below is the scaled manikin's. The stature manikin's "
             "distances come from its own play-back of the same trials.", ""]
    for subject, scaling in scalings.items():
        lines += [f"### {subject}", ""] + scaling.table() + [""]
        d = distances.get(subject, {})
        if not d:
            continue
        med = float(np.median(list(d.values())))
        line = (f"Played-back palm vs fingertip marker over the first movement, RMS: median "
                f"{med:.1f} mm ({min(d.values()):.1f} .. {max(d.values()):.1f}) over "
                f"{len(d)} trials")
        if stature_distances and stature_distances.get(subject):
            s = stature_distances[subject]
            line += (f"; stature manikin median {float(np.median(list(s.values()))):.1f} mm "
                     f"({min(s.values()):.1f} .. {max(s.values()):.1f})")
        lines += [line + ".", ""]
    return lines
