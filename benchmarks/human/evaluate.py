"""One trial through a list of model variants: the unit of work of the executor.

:func:`evaluate_trial` takes and returns plain, picklable values so that it
runs on a local process pool or on a dask.distributed worker alike.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

import hqp
from hqp.human import metrics

from .capture import CapturedReach, capture_reach, subject_robot
from .compare import arm_joints, in_frame, joint_rms_deg, path_distance, resample_arc_length
from .models import Simulated, get_model
from .trials import TrialSpec

#: A model variant: (label, model name, parameters).
Variant = tuple[str, str, dict[str, float]]


def finite(x: float) -> float | None:
    """``x`` as a float, or None when it is not finite (JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def simulated_metrics(robot: hqp.Robot, reach: CapturedReach, sim: Simulated,
                      thorax: np.ndarray) -> dict[str, float | None]:
    """The ``simulated.<model>`` entry of human.json (LI, DI in percent).

    Args:
        robot: The manikin.
        reach: The captured reach.
        sim: The model's simulation.
        thorax: Thorax rotation (3, 3) at onset: the comparison frame.
    """
    dev = metrics.path_deviation(sim.position, sim.rotation)
    path = in_frame(sim.position, thorax)
    rms, mx = path_distance(path, in_frame(reach.palm, thorax))
    tip_rms, tip_max = path_distance(path, in_frame(reach.fingertip, thorax))
    return {"li": finite(100.0 * dev.li), "di": finite(100.0 * dev.di),
            "dr_max_deg": finite(np.degrees(dev.dr_max)), "path_rms_mm": finite(rms),
            "path_max_mm": finite(mx),
            # beyond human.json's schema (human.md only): against the person's own fingertip
            "fingertip_rms_mm": finite(tip_rms), "fingertip_max_mm": finite(tip_max),
            "end_joint_rms_deg": finite(joint_rms_deg(sim.q[-1], reach.q[-1],
                                                      arm_joints(robot, reach.spec.hand)))}


def outside_limits(robot: hqp.Robot, q: np.ndarray, tol: float = 1e-9) -> list[str]:
    """Names of the joints of ``q`` (nq,) [rad] outside the robot's limits."""
    bad = (q < robot.lower - tol) | (q > robot.upper + tol)
    return [robot.joint_names[i] for i in np.flatnonzero(bad)]


def evaluate_trial(spec: TrialSpec, data: str | Path, variants: list[Variant],
                   paths: bool = True) -> dict[str, Any]:
    """Capture one trial and simulate it with every variant.

    Args:
        spec: The trial.
        data: The data folder.
        variants: (label, model, parameters) to simulate.
        paths: Also return the paths (resampled, thorax frame, mm) for figures.

    Returns:
        ``{"subject", "trial", "hand", "task", "onset", "offset", "captured",
        "simulated": {label: metrics}, "errors": {label: message},
        "paths": {"fingertip", "played-back", label: (n, 3) list} }``;
        ``"error"`` instead of the rest when the capture itself fails.
    """
    head = {"subject": spec.subject, "trial": spec.trial, "hand": spec.hand, "task": spec.task}
    try:
        reach = capture_reach(spec, Path(data))
    except hqp.errors.HqpError as exc:
        return {**head, "error": f"capture failed: {exc}"}
    robot = subject_robot(str(data), spec.subject)
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    fidelity = path_distance(in_frame(reach.palm, thorax), in_frame(reach.fingertip, thorax))
    captured = {**reach.captured(),  # the play-back's own fidelity: human.md only
                "playback_rms_mm": finite(fidelity[0]), "playback_max_mm": finite(fidelity[1])}
    out: dict[str, Any] = {**head, "onset": reach.onset_frame, "offset": reach.offset_frame,
                           "captured": captured, "simulated": {}, "errors": {},
                           "paths": {}, "outside_limits": outside_limits(robot, reach.q[0])}
    if paths:
        out["paths"]["fingertip"] = _path(reach.fingertip, np.eye(3))
        out["paths"]["played-back"] = _path(reach.palm, thorax)
    for label, name, params in variants:
        try:
            sim = get_model(name).simulate(robot, reach, **params)
        except hqp.errors.HqpError as exc:
            out["errors"][label] = f"{type(exc).__name__}: {exc}"
            continue
        out["simulated"][label] = simulated_metrics(robot, reach, sim, thorax)
        if paths:
            out["paths"][label] = _path(sim.position, thorax)
    return out


def _path(p: np.ndarray, rotation: np.ndarray) -> list[list[float]]:
    return (1e3 * resample_arc_length(in_frame(p, rotation), 50)).round(2).tolist()
