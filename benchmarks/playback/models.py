"""``python -m hqp_benchmarks human-models``: the scaled manikin and the literature models.

For every UE-ADL participant of ``--data`` (default the vendored subset):

1. the manikin scaled to the person from the static trial
   (:func:`hqp.human.scaling.scaled_manikin`): the segment lengths against
   the stature ratios, and the landmark residuals of the played-back static
   posture;
2. every forward and across reach played back (thorax still, ``hqp`` scheme
   so the postures keep the joint limits) on the stature manikin and on the
   scaled one, from onset to offset (3 % of the peak fingertip speed): the
   played-back palm path and the manikin's fingertip point against the
   person's fingertip marker (RMS at equal arc length, relative to the start,
   the human benchmark's comparison);
3. the models of :mod:`hqp.human.models` on the scaled manikin beside joint
   minimum jerk, against the played-back reach: hand-path RMS [mm] against
   the played-back palm, LI of the simulated palm path, joint-trajectory RMS
   and end-posture RMS [deg] over the arm's joints. Fitted models
   (composite weights by inverse optimal control, the end-posture prior)
   are fitted on one participant and tested on the other.

Writes ``human_models.md`` and ``human_models.json`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hqp.errors import HqpError
from hqp.human import metrics
from hqp.human.models import ReachProblem, get_model, minimum_jerk_trajectory
from hqp.human.models.composite import CompositeCost, hand_path_rms
from hqp.human.models.end_posture import EndPosture
from hqp.human.playback import (
    adapt,
    manikin_for_subject,
    read_subject_info,
    read_vicon_csv,
    segment_orientations,
)
from hqp.human.scaling import fingertip_point, scaled_manikin, scaling_residuals

from ..common.cli import Study, study_main
from ..data import default_data_dir
from ..human.compare import path_distance
from ..human.trials import list_subjects, list_trials
from .capture import first_movement

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "human_models"


@dataclass
class Reach:
    """One played-back reach on one manikin."""

    subject: str
    trial: str
    hand: str
    task: str
    rate: float
    tip: np.ndarray
    q: np.ndarray

    def problem(self, robot, with_reference: bool = False) -> ReachProblem:
        """The reach as a :class:`ReachProblem` (end posture and end hand pose)."""
        end = self.q[-1]
        return ReachProblem(
            robot=robot, q0=self.q[0], duration=(len(self.q) - 1) / self.rate,
            dt=1.0 / self.rate, hand=self.hand, q1=end,
            position=robot.frame_pose(end, f"{self.hand}_palm").translation,
            rotation=robot.frame_pose(end, f"{self.hand}_hand").rotation, task=self.task,
            reference=self.q if with_reference else None)


def play_reach(robot, spec) -> Reach:
    """Play one trial's first movement back on ``robot`` (module docstring, 2)."""
    m = first_movement(spec)
    q = adapt(robot, m.rotations, side=spec.hand, rate=m.trial.rate, scheme="hqp").q
    return Reach(spec.subject, spec.trial, spec.hand, spec.task, float(m.trial.rate),
                 m.tip[m.onset:m.offset + 1], q)


def _palm(robot, q: np.ndarray, hand: str) -> np.ndarray:
    return np.array([robot.frame_pose(qk, f"{hand}_palm").translation for qk in q])


def _arm(robot, hand: str) -> list[int]:
    return [i for i, n in enumerate(robot.joint_names) if n.startswith(f"{hand}_")]


def fidelity(robot, reach: Reach) -> dict[str, float]:
    """Played-back palm and manikin fingertip vs the fingertip marker, RMS [mm]."""
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    palm = (_palm(robot, reach.q, reach.hand) - 0) @ thorax
    tip_model = np.array([fingertip_point(robot, qk, reach.hand) for qk in reach.q]) @ thorax
    tip = reach.tip @ thorax
    return {"palm_mm": path_distance(palm - palm[0], tip - tip[0])[0],
            "fingertip_point_mm": path_distance(tip_model - tip_model[0], tip - tip[0])[0]}


def scaling_section(data: Path, subject: str) -> tuple[dict, object, object]:
    """Scaling table, landmark residuals (stature vs scaled), and both robots."""
    info = read_subject_info(data / "ADLinfo.xlsx", subject)
    static = read_vicon_csv(data / subject / f"{subject}_static.csv")
    scaled, scaling = scaled_manikin(static, info)
    stature = manikin_for_subject(info)
    residuals = {}
    for side in ("R", "L"):
        so = segment_orientations(static, static, side=side, world="subject", thorax="still")
        hand = "right" if side == "R" else "left"
        for name, robot in (("stature", stature), ("scaled", scaled)):
            q = adapt(robot, so, side=hand, scheme="hqp").q
            d = [scaling_residuals(robot, static, qk, side, so.world_rotation).distance
                 for qk in q]
            residuals[f"{side} {name}"] = {k: 1e3 * float(np.mean([x[k] for x in d]))
                                           for k in d[0]}
    return {"table": scaling.table(), "lengths": scaling.lengths,
            "factors": scaling.scale_factors, "residuals_mm": residuals,
            "stature": float(info["height"])}, stature, scaled


def model_scores(robot, reach: Reach, q: np.ndarray) -> dict[str, float]:
    """Hand-path RMS [mm], LI [%], joint RMS over the reach and at its end [deg]."""
    problem = reach.problem(robot, with_reference=True)
    arm = _arm(robot, reach.hand)
    palm = _palm(robot, q, reach.hand)
    d = np.degrees(q[:, arm] - reach.q[:, arm])
    return {"path_mm": 1e3 * hand_path_rms(problem, q),
            "li": 100.0 * float(metrics.linearity_index(palm)),
            "joint_rms_deg": float(np.sqrt(np.mean(d ** 2))),
            "end_rms_deg": float(np.sqrt(np.mean(d[-1] ** 2)))}


FIXED = ("joint-mj", "geodesic", "torque-change", "end-posture")


def run_models(robot, reach: Reach, composite_params: dict | None = None,
               prior: EndPosture | None = None, fixed: Sequence[str] = FIXED
               ) -> dict[str, dict]:
    """The ``fixed`` models on one reach, and the fitted ones when given."""
    out, problem = {}, reach.problem(robot)
    for name in fixed:
        start = time.perf_counter()
        try:
            q = (minimum_jerk_trajectory(problem) if name == "joint-mj"
                 else get_model(name)(problem))
        except HqpError as exc:  # a model failure is reported, not fatal
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        out[name] = {**model_scores(robot, reach, q), "seconds": time.perf_counter() - start}
    if composite_params is not None:
        start = time.perf_counter()
        q = CompositeCost()(problem, **composite_params)
        out["composite (fitted)"] = {**model_scores(robot, reach, q),
                                     "seconds": time.perf_counter() - start}
    if prior is not None:
        start = time.perf_counter()
        q = prior(problem, prior=1.0)
        out["end-posture prior (fitted)"] = {**model_scores(robot, reach, q),
                                             "seconds": time.perf_counter() - start}
    return out


def _median(rows: list[dict], model: str, key: str) -> float:
    vals = [r[model][key] for r in rows if model in r and key in r[model]]
    return float(np.median(vals)) if vals else float("nan")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the ``human-models`` command."""
    parser.add_argument("--data", type=Path, default=default_data_dir())
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--subjects", nargs="+", default=None)
    parser.add_argument("--every", type=int, default=1,
                        help="take every n-th reach of each participant (list order: FL, FR, "
                             "AL, AR, by repetition), to bound the run time")
    parser.add_argument("--fit-trials", type=int, default=4,
                        help="training reaches per participant for the composite's inverse "
                             "optimal control (its grid is solved on each)")
    parser.add_argument("--steps", type=int, default=2, help="simplex grid divisions")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the analysis (module docstring); 0 on success, 2 without data."""
    return study_main(HUMAN_MODELS, argv)


def run(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Run the analysis on parsed options (see :func:`main`)."""
    if not (args.data / "ADLinfo.xlsx").is_file():
        print(f"human-models: no UE-ADL data at {args.data}; pass --data DIR")
        return 2
    subjects = args.subjects or list_subjects(args.data)
    command = "python -m hqp_benchmarks human-models" + "".join(
        f" {a}" for a in argv).replace(str(args.data), "DATA")
    result: dict = {"subjects": {}, "command": command}
    reaches: dict[str, list[Reach]] = {}
    robots = {}
    for subject in subjects:
        section, stature, scaled = scaling_section(args.data, subject)
        robots[subject] = scaled
        specs = list_trials(args.data, [subject])[:: args.every]
        rows, reaches[subject] = [], []
        for spec in specs:
            r_scaled = play_reach(scaled, spec)
            r_stature = play_reach(stature, spec)
            reaches[subject].append(r_scaled)
            rows.append({"trial": spec.trial, "task": spec.task, "hand": spec.hand,
                         "stature": fidelity(stature, r_stature),
                         "scaled": fidelity(scaled, r_scaled)})
            print(f"human-models: {subject} {spec.trial} played back", flush=True)
        section["fidelity"] = rows
        result["subjects"][subject] = section
    fixed = {}
    for s in subjects:
        for r in reaches[s]:
            fixed[(s, r.trial)] = run_models(robots[s], r)
            print(f"human-models: {s} {r.trial} fixed models done", flush=True)
    folds = []
    for train in subjects:
        tests = [s for s in subjects if s != train]
        robot = robots[train]
        training = [r.problem(robot, with_reference=True) for r in reaches[train]]
        start = time.perf_counter()
        # spread the fit's reaches over the tasks and hands (list order FL, FR, AL, AR)
        pick = np.linspace(0, len(training) - 1, min(args.fit_trials, len(training)))
        composite = CompositeCost().fit([training[int(round(i))] for i in pick],
                                        steps=args.steps)
        fit_seconds = time.perf_counter() - start
        prior = EndPosture().fit(training)
        fold = {"train": train, "test": tests, "weights": dict(composite.params),
                "grid": composite.fitted, "fit_seconds": fit_seconds,
                "fit_trials": min(args.fit_trials, len(training)),
                "train_rows": [], "test_rows": []}
        for key, subs in (("train_rows", [train]), ("test_rows", tests)):
            for s in subs:
                for r in reaches[s]:
                    row = run_models(robots[s], r, composite.params, prior, fixed=())
                    fold[key].append({"subject": s, "trial": r.trial, **fixed[(s, r.trial)],
                                      **row})
                    print(f"human-models: fold {train} {s} {r.trial} models done", flush=True)
        folds.append(fold)
    result["folds"] = folds
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "human_models.json").write_text(json.dumps(result, indent=1, default=float),
                                                encoding="utf-8")
    (args.out / "human_models.md").write_text(report(result), encoding="utf-8")
    print(f"human-models: wrote {args.out / 'human_models.md'}")
    return 0


def report(result: dict) -> str:
    """``human_models.md`` from the result dict."""
    lines = ["# The scaled manikin and the motor-control models", "",
             f"Command: `{result['command']}`. Generated by `benchmarks/playback/models.py`.", ""]
    lines += ["## Scaling from the static trial", ""]
    for subject, sec in result["subjects"].items():
        lines += [f"### {subject} (stature {sec['stature']:.3f} m)", ""] + sec["table"] + [""]
        lines += ["Landmark residuals of the played-back static trial (mean over its frames; "
                  "each point relative to the shoulder centre, SGTH):", "",
                  "| side, manikin | elbow (EJC) [mm] | wrist (WJC) [mm] | fingertip [mm] |",
                  "|---|---|---|---|"]
        for key, d in sec["residuals_mm"].items():
            lines.append(f"| {key} | {d['elbow']:.1f} | {d['wrist']:.1f} | "
                         f"{d['fingertip']:.1f} |")
        rows = sec["fidelity"]
        med = {f"{m} {k}": float(np.median([r[m][k] for r in rows]))
               for m in ("stature", "scaled") for k in ("palm_mm", "fingertip_point_mm")}
        lines += ["", f"Play-back fidelity over {len(rows)} reaches (median RMS against the "
                  "fingertip marker path, relative to the start, equal arc length):", "",
                  "| manikin | played-back palm [mm] | manikin fingertip point [mm] |",
                  "|---|---|---|",
                  f"| stature | {med['stature palm_mm']:.1f} | "
                  f"{med['stature fingertip_point_mm']:.1f} |",
                  f"| scaled | {med['scaled palm_mm']:.1f} | "
                  f"{med['scaled fingertip_point_mm']:.1f} |", ""]
    lines += ["## Models (scaled manikin), fitted on one participant, tested on the other", "",
              "Medians over the reaches. *path*: hand-path RMS against the played-back palm; "
              "*joint*: arm joint RMS against the played-back trajectory over the reach; *end*: "
              "arm joint RMS at the end (0 for models given the played-back end posture).", ""]
    for fold in result["folds"]:
        w = ", ".join(f"{k[2:]} {v:.2f}" for k, v in fold["weights"].items() if k != "knots")
        lines += [f"### Train {fold['train']}, test {', '.join(fold['test'])}", "",
                  f"Composite weights fitted (grid of {len(fold['grid'])} points on the "
                  f"simplex, {fold['fit_trials']} training reaches, "
                  f"{fold['fit_seconds']:.0f} s): {w}.", "",
                  "| model | train path [mm] | test path [mm] | test LI [%] | test joint [deg] | "
                  "test end [deg] | s per reach |", "|---|---|---|---|---|---|---|"]
        names = [k for k in fold["test_rows"][0] if k not in ("subject", "trial")] \
            if fold["test_rows"] else []
        for m in names:
            lines.append(f"| {m} | {_median(fold['train_rows'], m, 'path_mm'):.1f} | "
                         f"{_median(fold['test_rows'], m, 'path_mm'):.1f} | "
                         f"{_median(fold['test_rows'], m, 'li'):.1f} | "
                         f"{_median(fold['test_rows'], m, 'joint_rms_deg'):.1f} | "
                         f"{_median(fold['test_rows'], m, 'end_rms_deg'):.1f} | "
                         f"{_median(fold['test_rows'], m, 'seconds'):.2f} |")
        errors = {m: r[m]["error"] for r in fold["test_rows"] + fold["train_rows"]
                  for m in names if "error" in r.get(m, {})}
        for m, e in errors.items():
            lines.append(f"\n{m} failed on some reach: {e}")
        lines.append("")
    return "\n".join(lines) + "\n"


HUMAN_MODELS = Study("human-models", "scaled manikin + literature models",
                     __doc__.splitlines()[0], add_arguments, run)

if __name__ == "__main__":
    raise SystemExit(main())
