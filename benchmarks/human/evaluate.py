"""One trial through a list of model variants: the unit of work of the executor.

:func:`evaluate_trial` takes and returns plain, picklable values so that it
runs on a local process pool or on a dask.distributed worker alike.

Only real reaches count. Each simulation is checked against two guards:

* **reached**: the simulated hand at offset within :data:`REACHED_MM` of the
  played-back palm and :data:`REACHED_DEG` of its orientation
  (:func:`end_error`);
* **jump-free** (:func:`jump_guard`): its largest per-step hand move, as a
  speed, at most :data:`JUMP_SPEED_RATIO` times the captured fingertip's
  peak speed, and its backtrack (how far the hand comes back along the
  start-to-end direction after having gone further) at most
  :data:`JUMP_BACKTRACK_MM`.

A reach that passes both is *valid*; the report's LI/DI and ranking use the
valid reaches only.

The point compared with the person's fingertip marker is the manikin's
fingertip point (:func:`hqp.human.scaling.fingertip_point`), for the
simulations and for the play-back alike: LI and the path RMS to the
fingertip are measured on it, so a simulation that follows the played-back
joint path scores exactly the *captured* (played-back) row
(:func:`playback_as_simulated`). The palm (the translation task's point)
is compared with the played-back palm only (``path_rms_mm``: same body,
same point).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

import hqp
from hqp.human import metrics
from hqp.human.scaling import fingertip_point

from ..playback.capture import joints_at_limits
from .capture import (
    GIRDLE_JOINTS,
    CapturedReach,
    aim_residual_deg,
    arm_joint_names,
    capture_reach,
    subject_robot,
)
from .compare import in_frame, joint_rms_deg, path_distance, resample_arc_length
from .models import Simulated, get_model
from .trials import TrialSpec

#: A model variant: (label, model name, parameters).
Variant = tuple[str, str, dict[str, float]]
#: End position error [mm] and orientation error [deg] within which a reach is reached.
REACHED_MM, REACHED_DEG = 10.0, 5.0
#: Largest per-step hand speed, as a multiple of the captured fingertip's peak speed.
JUMP_SPEED_RATIO = 2.0
#: Largest backtrack [mm] along the start-to-end direction.
JUMP_BACKTRACK_MM = 10.0


def end_error(position: np.ndarray, rotation: np.ndarray, reach: CapturedReach
              ) -> tuple[float, float]:
    """(position [mm], orientation [deg]) error of a simulated hand at offset.

    Args:
        position: The simulated TCP path [m], (k, 3); its last point counts.
        rotation: The simulated hand orientations, (k, 3, 3).
        reach: The capture: its played-back palm and hand frame at offset.
    """
    mm = 1e3 * float(np.linalg.norm(np.asarray(position)[-1] - reach.palm[-1]))
    r = np.asarray(rotation)[-1].T @ reach.palm_rotation[-1]
    deg = float(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))
    return mm, deg


def backtrack_mm(path: np.ndarray, end: np.ndarray | None = None) -> float:
    """How far [mm] a path comes back along its start-to-end direction.

    The progress ``s_k = (p_k − p_0)·u``, ``u`` the unit vector from the
    start to ``end`` (default the path's last point); the backtrack is the
    largest drop of ``s`` below its running maximum: 0 for a path that never
    moves back, the overshoot for one that jumps past and returns.

    Args:
        path: Positions (k, 3) [m].
        end: The reference end point (3,) [m].
    """
    p = np.asarray(path, float)
    d = (p[-1] if end is None else np.asarray(end, float)) - p[0]
    n = float(np.linalg.norm(d))
    if n == 0.0 or len(p) < 2:
        return 0.0
    s = (p - p[0]) @ (d / n)
    return 1e3 * float(np.max(np.maximum.accumulate(s) - s))


def jump_guard(position: np.ndarray, reach: CapturedReach) -> dict[str, float | bool]:
    """The jump guard of a simulated hand path (see the module docstring).

    Returns:
        ``max_step_mm`` (largest per-step move), ``step_speed_ratio`` (that
        move as a speed over the captured fingertip's peak speed),
        ``backtrack_mm`` (toward the played-back end) and ``jump`` (either
        over its bound).
    """
    p = np.asarray(position, float)
    step = float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0
    ratio = step * reach.rate / max(reach.fingertip_peak_speed, 1e-12)
    back = backtrack_mm(p, reach.palm[-1])
    return {"max_step_mm": 1e3 * step, "step_speed_ratio": ratio, "backtrack_mm": back,
            "jump": bool(ratio > JUMP_SPEED_RATIO or back > JUMP_BACKTRACK_MM)}


def _relative(sim: float | None, cap: float) -> float | None:
    if sim is None or not np.isfinite(sim) or cap <= 0.0:
        return None
    return abs(sim - cap) / cap


def finite(x: float) -> float | None:
    """``x`` as a float, or None when it is not finite (JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def fingertip_path(robot: hqp.Robot, q: np.ndarray, hand: str) -> np.ndarray:
    """The manikin's fingertip point along a joint trajectory ``q`` (k, nq) [m], (k, 3)."""
    return np.array([fingertip_point(robot, qk, hand) for qk in np.asarray(q, float)])


def shoulder_free_rms_mm(robot: hqp.Robot, reach: CapturedReach, tip: np.ndarray,
                         q: np.ndarray, thorax: np.ndarray) -> float | None:
    """Path RMS [mm] to the fingertip marker with each body's shoulder translation removed.

    The marker is taken relative to the acromion cluster's centroid, the
    manikin's fingertip point ``tip`` (k, 3) relative to its shoulder joint
    (the upper-arm frame's origin) along ``q`` (k, nq); then as
    :func:`path_distance`. None without a tracked acromion cluster.
    """
    if reach.acromion is None or not np.isfinite(reach.acromion).all():
        return None
    frame = f"{reach.spec.hand}_upper_arm"
    origin = np.array([robot.frame_pose(qk, frame).translation for qk in q])
    return finite(path_distance(in_frame(tip - origin, thorax),
                                in_frame(reach.fingertip - reach.acromion, thorax))[0])


def playback_as_simulated(robot: hqp.Robot, reach: CapturedReach) -> Simulated:
    """The play-back itself as a simulation: its palm, hand frame and joint path."""
    return Simulated(reach.palm.copy(), reach.palm_rotation.copy(), reach.q.copy())


def simulated_metrics(robot: hqp.Robot, reach: CapturedReach, sim: Simulated,
                      thorax: np.ndarray) -> dict[str, float | None]:
    """The ``simulated.<model>`` entry of human.json (LI, DI in percent).

    LI and the path to the person's fingertip are measured on the manikin's
    fingertip point along ``sim.q`` (the module docstring); the end error
    and the jump guard on the palm (the point the models steer).

    Args:
        robot: The manikin.
        reach: The captured reach.
        sim: The model's simulation.
        thorax: Thorax rotation (3, 3) at onset: the comparison frame.
    """
    tip = fingertip_path(robot, sim.q, reach.spec.hand)
    arm, girdle = end_posture_joints(robot, reach.spec.hand)
    dev = metrics.path_deviation(tip, sim.rotation)
    rms, mx = path_distance(in_frame(sim.position, thorax), in_frame(reach.palm, thorax))
    tip_rms, tip_max = path_distance(in_frame(tip, thorax), in_frame(reach.fingertip, thorax))
    e_mm, e_deg = end_error(sim.position, sim.rotation, reach)
    guard = jump_guard(sim.position, reach)
    reached = bool(e_mm <= REACHED_MM and e_deg <= REACHED_DEG)
    li, di = finite(100.0 * dev.li), finite(100.0 * dev.di)
    return {"li": li, "di": di,
            "dr_max_deg": finite(np.degrees(dev.dr_max)), "path_rms_mm": finite(rms),
            "path_max_mm": finite(mx),
            "fingertip_rms_mm": finite(tip_rms), "fingertip_max_mm": finite(tip_max),
            "fingertip_shoulder_free_rms_mm": shoulder_free_rms_mm(robot, reach, tip, sim.q,
                                                                   thorax),
            "end_joint_rms_deg": finite(joint_rms_deg(sim.q[-1], reach.q[-1], arm)),
            "end_girdle_rms_deg": finite(joint_rms_deg(sim.q[-1], reach.q[-1], girdle))
            if girdle else None,
            "li_rel_error": _relative(li, 100.0 * reach.li),
            "di_rel_error": _relative(di, 100.0 * reach.di),
            "end_error_mm": finite(e_mm), "end_error_deg": finite(e_deg), "reached": reached,
            "max_step_mm": finite(guard["max_step_mm"]),
            "step_speed_ratio": finite(guard["step_speed_ratio"]),
            "backtrack_mm": finite(guard["backtrack_mm"]), "jump": guard["jump"],
            "valid": bool(reached and not guard["jump"])}


def end_posture_joints(robot: hqp.Robot, hand: str) -> tuple[list[int], list[int]]:
    """Velocity indices of the reaching arm's seven joints and of its girdle's (maybe none).

    The end-posture RMS is taken over the seven, whichever joints the
    models move, so that it compares across manikins; the girdle's two
    (on the girdle manikin) have their own.
    """
    names = set(robot.joint_names)
    girdle = [robot.joint_index_v(g.format(side=hand)) for g in GIRDLE_JOINTS
              if g.format(side=hand) in names]
    return [robot.joint_index_v(n) for n in arm_joint_names(robot, hand, "arm")], girdle


def outside_limits(robot: hqp.Robot, q: np.ndarray, tol: float = 1e-9) -> list[str]:
    """Names of the joints of ``q`` (nq,) [rad] outside the robot's limits."""
    bad = (q < robot.lower - tol) | (q > robot.upper + tol)
    return [robot.joint_names[i] for i in np.flatnonzero(bad)]


def start_report(robot: hqp.Robot, reach: CapturedReach) -> dict[str, Any]:
    """The start's consistency: where the played-back head looks, joints at limits.

    Returns:
        ``aim_onset_deg``, ``aim_offset_deg`` (:func:`aim_residual_deg` at
        onset and offset), ``gaze_start_mm`` (look point at onset to the
        target), ``at_limits`` (joint -> "lower"/"upper" at onset) and
        ``outside_limits`` (joint names).
    """
    return {"aim_onset_deg": finite(aim_residual_deg(robot, reach.q[0], reach.target)),
            "aim_offset_deg": finite(aim_residual_deg(robot, reach.q[-1], reach.target)),
            "gaze_start_mm": finite(1e3 * np.linalg.norm(reach.gaze_start - reach.target)),
            "at_limits": joints_at_limits(robot, reach.q[0]),
            "outside_limits": outside_limits(robot, reach.q[0])}


def explain_failure(exc: hqp.errors.HqpError, name: str, start: dict[str, Any]) -> str:
    """The error of a model; when its solver found no solution, what its start holds."""
    msg = f"{type(exc).__name__}: {exc}"
    cause: BaseException | None = exc
    while cause is not None and not isinstance(cause, hqp.errors.NoSolutionFound):
        cause = cause.__cause__
    if cause is not None:
        limits = ", ".join(f"{j} at its {side} limit" for j, side in start["at_limits"].items())
        msg += (f" [the start posture has {limits or 'no joint at a limit'}; the played-back "
                f"head aims {start['aim_onset_deg']:.1f} deg off the target; the model: "
                f"{get_model(name).description}]")
    return msg


def simulation_key(name: str, params: dict[str, Any]) -> str | None:
    """What a variant simulates: the model and its full parameters, or None.

    Two labels with the same key run the same deterministic simulation (a
    model's default variant and the grid point at its defaults), so
    :func:`evaluate_trial` runs it once. None (never shared) when a
    parameter is not a plain number (a fitted prior).
    """
    full = {**get_model(name).params, **params}
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in full.values()):
        return None
    return name + repr(sorted((k, float(v)) for k, v in full.items()))


def evaluate_trial(spec: TrialSpec, data: str | Path, variants: list[Variant],
                   paths: bool = True, reach: CapturedReach | None = None,
                   keep_reach: bool = False, playback: str = "follow",
                   arm: str = "arm+girdle") -> dict[str, Any]:
    """Capture one trial and simulate it with every variant.

    Args:
        spec: The trial.
        data: The data folder.
        variants: (label, model, parameters) to simulate; labels whose model
            and parameters coincide (:func:`simulation_key`) share one
            simulation.
        paths: Also return the paths (resampled, thorax frame, mm) for figures.
        reach: The trial's capture when already made (``keep_reach`` of an
            earlier call): not captured again.
        keep_reach: Also return the capture as ``"reach"`` (for a later call;
            not JSON: the caller removes it).
        playback: The play-back the reach stands on
            (:func:`~hqp_benchmarks.human.capture.capture_reach`); a given
            ``reach`` keeps its own.
        arm: The joints the models move
            (:data:`~hqp_benchmarks.human.capture.ARMS`); a given ``reach``
            keeps its own.

    Returns:
        ``{"subject", "trial", "hand", "task", "playback_kind", "moved_joints",
        "playback_residual_mm", "onset", "offset", "captured",
        "playback" (the play-back's own metrics, :func:`playback_as_simulated`),
        "start", "end_posture_rad" (the reaching arm's played-back end posture,
        unsided joint name -> angle), "simulated": {label: metrics},
        "errors": {label: message},
        "paths": {"fingertip", "played-back", label: (n, 3) list} }``;
        ``"error"`` instead of the rest when the capture itself fails.
    """
    head = {"subject": spec.subject, "trial": spec.trial, "hand": spec.hand, "task": spec.task}
    try:
        reach = reach if reach is not None else capture_reach(spec, Path(data), playback, arm)
        robot = subject_robot(str(data), spec.subject, reach.playback)
    except hqp.errors.HqpError as exc:
        return {**head, "error": f"capture failed: {type(exc).__name__}: {exc}"}
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    # The play-back's own fidelity, measured as every simulation is.
    playback = simulated_metrics(robot, reach, playback_as_simulated(robot, reach), thorax)
    palm = path_distance(in_frame(reach.palm, thorax), in_frame(reach.fingertip, thorax))
    captured = {**reach.captured(),
                "playback_rms_mm": playback["fingertip_rms_mm"],
                "playback_max_mm": playback["fingertip_max_mm"],
                "playback_palm_rms_mm": finite(palm[0]),
                "playback_person_palm_rms_mm": person_palm_rms_mm(reach, thorax),
                "sternum_travel_mm": travel_mm(reach.sternum),
                "acromion_travel_mm": travel_mm(reach.acromion),
                "fingertip_peak_speed": finite(reach.fingertip_peak_speed),
                "fingertip_backtrack_mm": finite(backtrack_mm(reach.fingertip)),
                "playback_converged": finite(reach.converged)}
    start = start_report(robot, reach)
    arm = reach.arm
    out: dict[str, Any] = {**head, "playback_kind": reach.playback, "moved_joints": list(arm),
                           "playback_residual_mm": dict(reach.position_residual_mm),
                           "onset": reach.onset_frame, "offset": reach.offset_frame,
                           "captured": captured, "playback": playback, "start": start,
                           "end_posture_rad": {n.split("_", 1)[1]: float(reach.q[-1][
                               robot.joint_index_v(n)]) for n in arm},
                           "simulated": {},
                           "errors": {}, "paths": {}}
    if paths:
        out["paths"]["fingertip"] = _path(reach.fingertip, thorax)
        out["paths"]["played-back"] = _path(
            fingertip_path(robot, reach.q, spec.hand), thorax)
    done: dict[str, str] = {}  # simulation key -> the label that ran it
    for label, name, params in variants:
        key = simulation_key(name, params)
        if key is not None and key in done:
            first = done[key]
            for part in ("simulated", "errors", "paths"):
                if first in out[part]:
                    entry = out[part][first]
                    out[part][label] = dict(entry) if isinstance(entry, dict) else entry
            continue
        if key is not None:
            done[key] = label
        try:
            sim = get_model(name).simulate(robot, reach, **params)
        except hqp.errors.HqpError as exc:
            out["errors"][label] = explain_failure(exc, name, start)
            continue
        out["simulated"][label] = simulated_metrics(robot, reach, sim, thorax)
        if paths:
            out["paths"][label] = _path(fingertip_path(robot, sim.q, spec.hand), thorax)
    if keep_reach:
        out["reach"] = reach
    return out


def person_palm_rms_mm(reach: CapturedReach, thorax: np.ndarray) -> float | None:
    """Path RMS [mm] of the played-back palm against the person's palm (the same point).

    As :func:`path_distance` in the onset thorax frame; None without a fully
    tracked ``reach.person_palm``.
    """
    if reach.person_palm is None or not np.isfinite(reach.person_palm).all():
        return None
    return finite(path_distance(in_frame(reach.palm, thorax),
                                in_frame(reach.person_palm, thorax))[0])


def travel_mm(path: np.ndarray | None) -> float | None:
    """Largest distance [mm] of a path (k, 3) [m] from its start; None if untracked."""
    if path is None or not np.isfinite(path).all():
        return None
    return finite(1e3 * np.max(np.linalg.norm(path - path[0], axis=1)))


def _path(p: np.ndarray, rotation: np.ndarray) -> list[list[float]]:
    return (1e3 * resample_arc_length(in_frame(p, rotation), 50)).round(2).tolist()
