"""Outputs: ``human.json``, ``human.md`` and the figures.

``human.json``::

    {"subjects": [...], "models": [...],
     "skipped": [{"subject", "trial", "reason", "covered"}],
     "trials": [{"subject", "trial", "hand", "task", "playback_kind", "moved_joints",
                 "playback_residual_mm", "onset", "offset",
                 "captured": {"li", "di", "dr_max_deg", "duration_s",
                              "fingertip_peak_speed", "fingertip_backtrack_mm",
                              "playback_rms_mm", "playback_palm_rms_mm",
                              "playback_person_palm_rms_mm",
                              "sternum_travel_mm", "acromion_travel_mm",
                              "playback_converged"},
                 "playback": {<as a simulated entry>},
                 "start": {"aim_onset_deg", "aim_offset_deg", "gaze_start_mm",
                           "at_limits", "outside_limits"},
                 "simulated": {"<model>": {"li", "di", "dr_max_deg", "path_rms_mm",
                                           "path_max_mm", "fingertip_rms_mm",
                                           "fingertip_shoulder_free_rms_mm",
                                           "end_joint_rms_deg", "end_girdle_rms_deg",
                                           "li_rel_error", "di_rel_error", "end_error_mm",
                                           "end_error_deg", "reached", "max_step_mm",
                                           "step_speed_ratio", "backtrack_mm", "jump",
                                           "valid"}}}]}

``captured.playback_rms_mm`` is ``playback.fingertip_rms_mm``: the play-back
measured as every simulation is (the manikin's fingertip point against the
fingertip marker); ``playback_palm_rms_mm`` the played-back palm against the
marker (two points of the hand: a turning hand parts their paths);
``playback_person_palm_rms_mm`` the played-back palm against the person's
palm, the same point carried by the person's hand frame
(:attr:`~.capture.CapturedReach.person_palm`; null where the hand cluster is
lost); ``sternum_travel_mm`` and ``acromion_travel_mm`` how far the person's
sternum marker and acromion cluster move from their onset positions (played
back as position levels by the ``follow`` play-back, not by ``orientations``)
and ``fingertip_shoulder_free_rms_mm`` the fingertip path
RMS with each body's shoulder translation removed (marker relative to the
acromion cluster, the manikin's point relative to its shoulder joint).
``playback_kind`` names the play-back (:data:`.capture.PLAYBACKS`),
``moved_joints`` the joints the models move, ``playback_residual_mm`` the
play-back's position levels' median residuals (empty for ``orientations``)
and ``captured.playback_converged`` its share of converged frames;
``end_joint_rms_deg`` is over the reaching arm's 7 joints on either manikin,
``end_girdle_rms_deg`` over its 2 girdle joints (null without a girdle). LI and DI
in percent; onset/offset are frame numbers of the CSV; a value
that could not be computed is null; the guards are defined in
:mod:`.evaluate`. The fit (cross-validation) goes to ``human_fit.json``.

``human.md`` answers the question per task and hand: each model's reached
and jump-free counts, and over its valid reaches LI, DI, dr_max, |ΔLI| and
|ΔDI| relative to the captured values, the path RMS against the fingertip
and the end-posture RMS, each a median with a bootstrap 95 % confidence
interval; then the ranking by the cross-validated score (:mod:`.fit`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .evaluate import JUMP_BACKTRACK_MM, JUMP_SPEED_RATIO, REACHED_DEG, REACHED_MM
from .fit import GOALS, MIN_VALID, cross_validated_labels, entries, score
from .models import MODELS

CAPTURED_KEYS = ("li", "di", "dr_max_deg", "duration_s", "fingertip_peak_speed",
                 "fingertip_backtrack_mm", "playback_rms_mm", "playback_palm_rms_mm",
                 "playback_person_palm_rms_mm", "sternum_travel_mm", "acromion_travel_mm",
                 "playback_converged")
START_KEYS = ("aim_onset_deg", "aim_offset_deg", "gaze_start_mm", "at_limits", "outside_limits")
SIMULATED_KEYS = ("li", "di", "dr_max_deg", "path_rms_mm", "path_max_mm", "fingertip_rms_mm",
                  "fingertip_shoulder_free_rms_mm",
                  "end_joint_rms_deg", "end_girdle_rms_deg", "li_rel_error", "di_rel_error",
                  "end_error_mm",
                  "end_error_deg", "reached", "max_step_mm", "step_speed_ratio",
                  "backtrack_mm", "jump", "valid")
TRIAL_KEYS = ("subject", "trial", "hand", "task", "playback_kind", "moved_joints",
              "playback_residual_mm", "onset", "offset", "captured", "playback", "start",
              "simulated")
#: Bootstrap resamples of the confidence intervals, and their seed.
BOOTSTRAP, SEED = 2000, 0
#: The groups of the per-task, per-hand tables.
GROUPS = (("forward", "left"), ("forward", "right"), ("across", "left"), ("across", "right"))


def human_json(result: dict[str, Any]) -> dict[str, Any]:
    """The human.json document (module docstring)."""
    models = list(result["models"])
    trials = []
    for t in result["trials"]:
        if "error" in t:
            continue
        trials.append({
            "subject": t["subject"], "trial": t["trial"], "hand": t["hand"], "task": t["task"],
            "onset": int(t["onset"]), "offset": int(t["offset"]),
            "playback_kind": t["playback_kind"], "moved_joints": list(t["moved_joints"]),
            "playback_residual_mm": dict(t["playback_residual_mm"]),
            "captured": {k: t["captured"][k] for k in CAPTURED_KEYS},
            "playback": {k: t["playback"][k] for k in SIMULATED_KEYS},
            "start": {k: t["start"][k] for k in START_KEYS},
            "simulated": {m: {k: t["simulated"][m][k] for k in SIMULATED_KEYS}
                          for m in models if m in t["simulated"]}})
    return {"subjects": list(result["subjects"]), "models": models,
            "skipped": list(result.get("skipped", [])), "trials": trials}


# ------------------------------------------------------------------ statistics
def bootstrap_median(x, n: int = BOOTSTRAP, seed: int = SEED) -> tuple[float, float, float]:
    """(median, 2.5 %, 97.5 %) of the median of ``x`` by a percentile bootstrap.

    Args:
        x: Values (k,); k >= 1.
        n: Resamples.
        seed: Seed of the resampling (the same numbers every run).
    """
    x = np.asarray(x, float)
    rng = np.random.default_rng(seed)
    med = np.median(x[rng.integers(0, x.size, size=(n, x.size))], axis=1)
    lo, hi = np.percentile(med, [2.5, 97.5])
    return float(np.median(x)), float(lo), float(hi)


def _ci(x, digits: int = 1, scale: float = 1.0) -> str:
    """``median [lo, hi]`` (bootstrap 95 %), or – when empty."""
    x = np.asarray([v for v in x if v is not None], float) * scale
    if x.size == 0:
        return "–"
    m, lo, hi = bootstrap_median(x)
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _num(x: float | None, digits: int = 1) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _captured(pairs, key):
    return [t["captured"][key] for t, _ in pairs]


def _sim(pairs, key, valid_only: bool = True):
    return [e[key] for _, e in pairs if e is not None and (e["valid"] or not valid_only)
            and e.get(key) is not None]


def _counts(pairs) -> str:
    n = len(pairs)
    ran = [e for _, e in pairs if e is not None]
    reached = sum(e["reached"] for e in ran)
    free = sum(not e["jump"] for e in ran)
    valid = sum(e["valid"] for e in ran)
    return f"{reached}/{n} | {free}/{n} | {valid}/{n}"


# ------------------------------------------------------------------ markdown
def _table(pairs_by_model: dict[str, list], caption: str) -> list[str]:
    some = next(iter(pairs_by_model.values()), [])
    lines = [caption, "",
             "| model | reached | jump-free | valid | LI [%] | DI [%] | dr_max [deg] | "
             "\\|ΔLI\\|/LI | \\|ΔDI\\|/DI | path RMS to fingertip [mm] | end posture RMS [deg] "
             "|", "|---|---|---|---|---|---|---|---|---|---|---|"]
    lines.append(f"| **captured** ({len(some)}) | | | | {_ci(_captured(some, 'li'))} | "
                 f"{_ci(_captured(some, 'di'))} | {_ci(_captured(some, 'dr_max_deg'))} | | | "
                 f"{_ci(_captured(some, 'playback_rms_mm'))} (play-back) | |")
    back = [(t, t.get("playback")) for t, _ in some]
    if all(e is not None for _, e in back):
        lines.append(f"| *play-back* ({len(back)}) | {_counts(back)} | "
                     f"{_ci(_sim(back, 'li', False))} | {_ci(_sim(back, 'di', False))} | "
                     f"{_ci(_sim(back, 'dr_max_deg', False))} | "
                     f"{_ci(_sim(back, 'li_rel_error', False), 2)} | "
                     f"{_ci(_sim(back, 'di_rel_error', False), 2)} | "
                     f"{_ci(_sim(back, 'fingertip_rms_mm', False))} | "
                     f"{_ci(_sim(back, 'end_joint_rms_deg', False))} |")
    for m, pairs in pairs_by_model.items():
        lines.append(
            f"| {m} | {_counts(pairs)} | {_ci(_sim(pairs, 'li'))} | {_ci(_sim(pairs, 'di'))} | "
            f"{_ci(_sim(pairs, 'dr_max_deg'))} | {_ci(_sim(pairs, 'li_rel_error'), 2)} | "
            f"{_ci(_sim(pairs, 'di_rel_error'), 2)} | {_ci(_sim(pairs, 'fingertip_rms_mm'))} | "
            f"{_ci(_sim(pairs, 'end_joint_rms_deg'))} |")
    return lines


def _cv_pairs(result: dict[str, Any]) -> tuple[dict[str, list], bool]:
    """Per model, (trial, entry) with each reach's cross-validated variant; and whether CV ran."""
    trials = result["trials"]
    folds = result.get("fit", [])
    cv = bool(folds) or bool(result.get("posture_priors"))
    out = {}
    for m in result["models"]:
        labels = cross_validated_labels(m, folds, trials)
        out[m] = entries(trials, labels)
    return out, cv


def _oracle(name: str) -> bool:
    """Whether ``name`` is an oracle (given the played-back end posture; not ranked)."""
    model = MODELS.get(name)
    return bool(model is not None and model.oracle)


def _ranking(pairs_by_model: dict[str, list], cv: bool, n_subjects: int) -> list[str]:
    how = ("cross-validated: each reach simulated with the parameters fitted on the other "
           "participant (posture-prior: the prior of the other participant's end postures; models "
           "without free parameters: their defaults)") if cv else (
        "in-sample, default parameters (no cross-validation: run with --fit on two or more "
        f"participants; this run has {n_subjects})")
    lines = [f"Score = mean over the four measures of (median over the valid reaches) / goal "
             f"({', '.join(f'{k} ≤ {v:g}' for k, v in GOALS.items())}); 1.0 meets every goal "
             f"on average, a straight line scores 1.0 on |ΔLI|/LI alone. A model valid on "
             f"fewer than {MIN_VALID:.0%} of the reaches is not ranked. Reaches {how}.", "",
             "| rank | model | valid | score | \\|ΔLI\\|/LI | \\|ΔDI\\|/DI | end posture RMS "
             "[deg] | path RMS to fingertip [mm] | the same, shoulder translation removed "
             "[mm] |",
             "|---|---|---|---|---|---|---|---|---|"]
    scored = {m: score(p) for m, p in pairs_by_model.items()}
    ranked = [m for m in pairs_by_model if not _oracle(m)]
    oracles = [m for m in pairs_by_model if _oracle(m)]
    order = sorted(ranked, key=lambda m: (scored[m] is None, scored[m] or 0.0))
    oracles = sorted(oracles, key=lambda m: (scored[m] is None, scored[m] or 0.0))
    for i, m in enumerate(order + oracles):
        p = pairs_by_model[m]
        valid = sum(1 for _, e in p if e is not None and e["valid"])
        rank = (str(i + 1) if scored[m] is not None else "–") if m in order else "oracle"
        lines.append(f"| {rank} | {m} | {valid}/{len(p)} | {_num(scored[m], 2)} | "
                     f"{_ci(_sim(p, 'li_rel_error'), 2)} | {_ci(_sim(p, 'di_rel_error'), 2)} | "
                     f"{_ci(_sim(p, 'end_joint_rms_deg'))} | "
                     f"{_ci(_sim(p, 'fingertip_rms_mm'))} | "
                     f"{_ci(_sim(p, 'fingertip_shoulder_free_rms_mm'))} |")
    if oracles:
        lines += ["", "*oracle* rows are given the played-back end posture (default "
                  "parameters): they bound what the path model does once the end posture is "
                  "right, and are not ranked. Every ranked model predicts the end posture from "
                  "the end hand pose (the end-posture model's inertia criterion; posture-prior: "
                  "the prior fitted on the other participant) or does not use one."]
    best = next((m for m in order if scored[m] is not None), None)
    lines.append("")
    if best is None:
        lines.append("No model is valid on enough reaches to be ranked.")
        return lines
    p = pairs_by_model[best]
    lines.append(f"**Best: {best}** (score {scored[best]:.2f}). Against the goals, medians over "
                 f"its {sum(1 for _, e in p if e is not None and e['valid'])} valid reaches:")
    for key, goal, what in (("li_rel_error", GOALS["li_rel_error"], "|ΔLI| / captured LI"),
                            ("di_rel_error", GOALS["di_rel_error"], "|ΔDI| / captured DI"),
                            ("end_joint_rms_deg", GOALS["end_joint_rms_deg"],
                             "end-posture RMS [deg]"),
                            ("fingertip_rms_mm", GOALS["fingertip_rms_mm"],
                             "path RMS to the fingertip [mm]")):
        v = _sim(p, key)
        m_ = float(np.median(v)) if v else None
        met = "–" if m_ is None else ("met" if m_ <= goal else "not met")
        lines.append(f"- {what}: {_ci(v, 2)} (goal ≤ {goal:g}: {met})")
    return lines


def _body_section(trials: list[dict[str, Any]]) -> list[str]:
    """Play-back fidelity per participant: the fingertip point and the palm vs the marker."""
    lines = ["RMS distance [mm] to the person's fingertip marker path (thorax frame, relative "
             "to the start, equal arc length) of the played-back manikin's fingertip point "
             "(what the models are scored on) and of its palm (the translation task's point, "
             "on the hand's axis, short of the fingertip); the palm against the person's palm "
             "(the same point of the hand, carried by the person's hand frame: a turning hand "
             "parts the palm's path from the fingertip marker's, whatever the posture); how far "
             "the person's sternum marker "
             "and acromion (shoulder) cluster move from their onset positions (the *follow* "
             "play-back follows both with position levels, *orientations* neither), and the "
             "fingertip point's RMS with each body's "
             "shoulder translation removed (marker relative to the acromion cluster's centroid, "
             "the manikin's point relative to its shoulder joint):", "",
             "| participant | reaches | fingertip point [mm] | palm [mm] | palm vs the person's "
             "palm [mm] | sternum travel [mm] | acromion travel [mm] | fingertip point, shoulder "
             "translation removed [mm] |",
             "|---|---|---|---|---|---|---|---|"]
    for subject in sorted({t["subject"] for t in trials}) + [None]:
        some = [t for t in trials if subject is None or t["subject"] == subject]
        tip = [t["captured"]["playback_rms_mm"] for t in some]
        palm = [t["captured"].get("playback_palm_rms_mm") for t in some]
        own = [t["captured"].get("playback_person_palm_rms_mm") for t in some]
        travel = [t["captured"].get("sternum_travel_mm") for t in some]
        acromion = [t["captured"].get("acromion_travel_mm") for t in some]
        free = [t["playback"].get("fingertip_shoulder_free_rms_mm") for t in some]
        lines.append(f"| {subject or 'all'} | {len(some)} | {_ci(tip)} | {_ci(palm)} | "
                     f"{_ci(own)} | {_ci(travel)} | {_ci(acromion)} | {_ci(free)} |")
    return lines + [""] + _playback_lines(trials)


def _playback_lines(trials: list[dict[str, Any]]) -> list[str]:
    """Which play-back, its position levels' residuals and converged share, the moved joints."""
    kinds = sorted({t["playback_kind"] for t in trials})
    levels = sorted({k for t in trials for k in t["playback_residual_mm"]})
    res = ", ".join(f"{k} {_ci([t['playback_residual_mm'].get(k) for t in trials])}"
                    for k in levels)
    moved = sorted({", ".join(n.split("_", 1)[1] for n in t["moved_joints"]) for t in trials})
    return [f"Play-back: {', '.join(kinds)} (`--playback`; *follow*: the girdle manikin, "
            "position levels for the sternum marker, the shoulder centre, the wrist centre and "
            "the fingertip marker above the arm's orientation levels; *orientations*: the "
            "23-dof manikin, segment orientations only). Position levels' median residual per "
            f"reach [mm]: {res or 'none'}; converged frames "
            f"{_ci([t['captured']['playback_converged'] for t in trials], 2)}. The models move "
            f"the reaching arm's {' / '.join(moved)} (`--arm`)."]


def _start_section(trials: list[dict[str, Any]]) -> list[str]:
    aim0 = [t["start"]["aim_onset_deg"] for t in trials]
    aim1 = [t["start"]["aim_offset_deg"] for t in trials]
    gz = [t["start"]["gaze_start_mm"] for t in trials]
    at: dict[str, int] = {}
    for t in trials:
        for j, side in t["start"]["at_limits"].items():
            at[f"{j} ({side})"] = at.get(f"{j} ({side})", 0) + 1
    outside = sum(bool(t["start"]["outside_limits"]) for t in trials)
    n = len(trials)
    lines = ["Every simulation starts from the played-back posture at onset; the gaze starts "
             "where the played-back head looks (its sight line's point nearest the target) and "
             "shifts onto the target, the hand and its orientation start where the played-back "
             "hand is. Played-back head aim (angle of the sight axis to the target, deg): "
             f"onset {_ci(aim0, 2)}, max {max(aim0):.2f}; offset {_ci(aim1, 2)}, max "
             f"{max(aim1):.2f}; gaze start to target {_ci(gz, 1)} mm.",
             "", f"Start postures outside the manikin's limits: {outside} of {n}. Joints *at* a "
             "limit at onset (within 1e-6 rad), reaches:"]
    lines += [f"- {j}: {k}/{n}" for j, k in sorted(at.items(), key=lambda x: -x[1])] or ["- none"]
    return lines


def _guard_section(result: dict[str, Any]) -> list[str]:
    trials = result["trials"]
    lines = [f"**Reached**: simulated hand at offset within {REACHED_MM:g} mm and "
             f"{REACHED_DEG:g}° of the played-back hand. **Jump-free**: largest per-step hand "
             f"move, as a speed, ≤ {JUMP_SPEED_RATIO:g} × the captured fingertip's peak speed "
             f"(median {_ci([t['captured']['fingertip_peak_speed'] for t in trials], 2)} m/s), "
             f"and backtrack along the start→end direction ≤ {JUMP_BACKTRACK_MM:g} mm (the "
             "captured fingertip's: "
             f"{_ci([t['captured']['fingertip_backtrack_mm'] for t in trials])} mm). **Valid** = "
             "both. Default parameters, every reach (medians [bootstrap 95 % CI]).", "",
             "| model | reached | jump-free | valid | end error [mm] | end error [deg] | "
             "largest step [mm] | step speed / fingertip peak | backtrack [mm] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for m in result["models"]:
        p = entries(trials, m)
        lines.append(f"| {m} | {_counts(p)} | {_ci(_sim(p, 'end_error_mm', False))} | "
                     f"{_ci(_sim(p, 'end_error_deg', False))} | "
                     f"{_ci(_sim(p, 'max_step_mm', False))} | "
                     f"{_ci(_sim(p, 'step_speed_ratio', False), 2)} | "
                     f"{_ci(_sim(p, 'backtrack_mm', False))} |")
    return lines


def markdown(doc: dict[str, Any], result: dict[str, Any], figures: list[str], command: str,
             data: str) -> str:
    """The human.md text."""
    trials, models = result["trials"], doc["models"]
    skipped = result.get("skipped", [])
    counted = [s for s in skipped if s["covered"]]
    lines = [
        "# How human is the simulation? Captured reaches against simulated ones", "",
        f"Generated by `{command.strip()}` on `{data}` in {result['elapsed_s']:.0f} s "
        f"({len(trials)} reaches of {', '.join(doc['subjects'])}; {len(counted)} skipped, "
        f"{len(skipped) - len(counted)} of other activities listed).", "",
        "Each forward and across reach, either hand, from onset to offset at 3 % of the peak "
        "fingertip speed (fingertip low-passed at 10 Hz). **Captured**: fingertip marker LI, "
        "hand-cluster DI and dr_max. **Simulated**: the same reach on the manikin scaled to "
        "the subject (segment lengths, the carrying angle and, for the *follow* play-back, the "
        "clavicle from the static trial's markers, trunk and masses from ADLinfo.xlsx), from "
        "the played-back posture at onset "
        "to the played-back "
        "hand pose at offset, in the captured duration with the capture's time step (10 ms: "
        "the `hqp` and `placo` schemes hold the manikin's joint speed limits), no settle "
        "phase. **End posture**: a model that needs one (joint-mj, geodesic, torque-change, "
        "composite, grouped) gets it predicted from the end hand pose by the end-posture model's "
        "criterion (least kinetic-energy displacement from the onset posture, within the "
        "limits); *posture-prior* predicts it as the posture closest to the other "
        "participant's played-back end postures of the same task (mean and spread per joint, "
        "fitted on the training participant only) that reaches the end hand pose; the "
        "*oracle-* rows are those models given the played-back end posture "
        "instead, shown for comparison and never ranked. **The point compared**: the "
        "manikin's fingertip point (the person's fingertip marker registered in the hand "
        "frame from the static trial and carried by the manikin's hand, as OpenSim attaches "
        "markers to bodies) against the person's fingertip marker, for the simulations and "
        "the play-back alike: the simulated LI and the **path RMS to fingertip** (in the "
        "manikin's thorax frame at onset, each path relative to its start, resampled at 100 "
        "points of equal arc length) are measured on it. The *captured* row gives that "
        "distance for the play-back (the body mismatch every model inherits); the "
        "*play-back* row is the played-back joint path scored as a model is (a model that "
        "reproduces it scores exactly that row). **End "
        "posture**: RMS over the 7 joints of the reaching arm (shoulder, elbow, forearm, wrist; "
        "the girdle's 2 apart), simulated − played-back at offset. |ΔLI|/LI, |ΔDI|/DI: per "
        "reach, relative to the captured value. LI, DI in percent; median [bootstrap 95 % "
        "CI] (2000 resamples, seed 0).", "",
        "## Models", "", "| model | description |", "|---|---|"]
    lines += [f"| {m} | {MODELS[m].description} |" for m in models]
    lines += ["", "## The body: the play-back against the person", ""] + _body_section(trials)
    lines += ["", "## The start", ""] + _start_section(trials)
    lines += ["", "## Only real reaches count: reached and jump guard", ""]
    lines += _guard_section(result)
    pairs, cv = _cv_pairs(result)
    lines += ["", "## Ranking", ""] + _ranking(pairs, cv, len(doc["subjects"]))
    lines += ["", "## Per task and hand", "",
              "Over each model's valid reaches (reached, jump-free); "
              + ("each reach with its cross-validated variant." if cv else
                 "default parameters.")]
    for task, hand in GROUPS:
        sub = {m: [(t, e) for t, e in p if t["task"] == task and t["hand"] == hand]
               for m, p in pairs.items()}
        if any(sub.values()):
            lines += [""] + _table(sub, f"### {task}, {hand} hand")
    lines += [""] + _table(pairs, "### all reaches")
    if result.get("fit"):
        lines += ["", "## Fit and cross-validation", "",
                  "Grid search over each model's free parameters minimising the score on the "
                  "training participant; the chosen parameters tested on the other one "
                  "(score: lower is better; – : not valid on enough reaches).", "",
                  "| model | train | test | fitted parameters | train score | test score | "
                  "test score with defaults |", "|---|---|---|---|---|---|---|"]
        for f in result["fit"]:
            p = ", ".join(f"{k} = {v:g}" for k, v in f["params"].items())
            if not f["fitted"]:
                p += " (defaults: no grid point valid on enough reaches)"
            lines.append(f"| {f['model']} | {', '.join(f['train'])} | {', '.join(f['test'])} | "
                         f"{p} | {_num(f['train_score'], 2)} | {_num(f['test_score'], 2)} | "
                         f"{_num(f['default_test_score'], 2)} |")
    failed = [t for t in trials if t.get("errors")]
    if failed:
        lines += ["", "## Model failures", ""]
        lines += [f"- {t['subject']}{t['trial']}, `{m}`: {why}" for t in failed
                  for m, why in t["errors"].items()]
    if skipped:
        lines += ["", "## Skipped trials", ""]
        lines += [f"- {s['subject']}{s['trial'] or ' (participant)'}: {s['reason']}"
                  + ("" if s["covered"] else " (not counted)") for s in skipped]
    lines += ["", "## Per reach", "", "LI / DI [%] captured and per model (default "
              "parameters); * = not valid (not reached or a jump).", "",
              "| reach | frames | captured | " + " | ".join(models) + " |",
              "|---|---|---|" + "---|" * len(models)]
    for t in trials:
        cells = []
        for m in models:
            e = t["simulated"].get(m)
            cells.append("–" if e is None else f"{_num(e['li'])} / {_num(e['di'])}"
                         + ("" if e["valid"] else " *"))
        lines.append(f"| {t['subject']}{t['trial']} | {t['onset']}–{t['offset']} "
                     f"| {t['captured']['li']:.1f} / {t['captured']['di']:.1f} | "
                     + " | ".join(cells) + " |")
    lines += ["", "## Figures", ""] + [f"- [{f}]({f})" for f in figures]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_STYLES = ("-", "--", "-.", ":")


def figure_paths(result: dict[str, Any], subject: str, path: Path) -> None:
    """Captured and every model's simulated paths, one small multiple per reach.

    Top view (x forward, y left) of the thorax frame at onset, from the start
    [mm]; each model in its own colour and dash with its end point marked, so
    that paths on top of one another stay visible.
    """
    plt = _plt()
    trials = [t for t in result["trials"] if t["subject"] == subject and t.get("paths")]
    models = list(result["models"])
    cmap = plt.get_cmap("tab20")
    cols = 5
    rows = max(1, -(-len(trials) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.2 * rows + 0.8), squeeze=False)
    for ax in axes.flat[len(trials):]:
        ax.axis("off")
    handles = {}
    for ax, t in zip(axes.flat, trials, strict=False):
        for name in ("fingertip", "played-back", *models):
            if name not in t["paths"]:
                continue
            p = np.asarray(t["paths"][name])
            if name in ("fingertip", "played-back"):
                kw = {"color": "k", "ls": "-" if name == "fingertip" else "--", "lw": 1.6}
            else:
                i = models.index(name)
                e = t["simulated"].get(name, {})
                kw = {"color": cmap(i % 20), "ls": _STYLES[i % len(_STYLES)],
                      "lw": 1.0, "alpha": 1.0 if e.get("valid") else 0.45}
            (h,) = ax.plot(p[:, 0], p[:, 1], **kw)
            ax.plot(p[-1, 0], p[-1, 1], "o", color=kw["color"], ms=3, alpha=kw.get("alpha", 1))
            handles.setdefault(name, h)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{t['subject']}{t['trial']} ({t['hand']}, {t['task']})", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.legend(list(handles.values()), list(handles), loc="lower center",
               ncol=min(8, len(handles)), fontsize=7)
    fig.suptitle(f"{subject}: hand paths, top view (x forward, y left) [mm], thorax frame at "
                 "onset, from the start; dots: end points; faint: not valid", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figure_li_di(result: dict[str, Any], path: Path) -> None:
    """Simulated against captured LI and DI, one panel per model (valid filled, others hollow)."""
    plt = _plt()
    models = list(result["models"])
    cols = 4
    rows = max(1, -(-len(models) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 3.1 * rows), squeeze=False)
    top = max([max(t["captured"]["li"], t["captured"]["di"]) for t in result["trials"]]
              + [1.0])
    for ax in axes.flat[len(models):]:
        ax.axis("off")
    for ax, m in zip(axes.flat, models, strict=False):
        for key, colour in (("li", "tab:blue"), ("di", "tab:orange")):
            for valid in (True, False):
                pts = [(t["captured"][key], e[key]) for t, e in entries(result["trials"], m)
                       if e is not None and e[key] is not None and e["valid"] == valid]
                if pts:
                    x, y = np.asarray(pts).T
                    ax.scatter(x, y, s=12, edgecolors=colour,
                               facecolors=colour if valid else "none",
                               label=f"{key.upper()}{'' if valid else ' (not valid)'}")
                    top = max(top, float(y.max()))
        ax.plot([0, top], [0, top], "k:", lw=0.8)
        ax.set_title(m, fontsize=9)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("captured [%]", fontsize=7)
        ax.set_ylabel("simulated [%]", fontsize=7)
    axes.flat[0].legend(fontsize=6)
    fig.suptitle("LI (blue) and DI (orange), simulated against captured, per reach "
                 "(dotted: equal)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_outputs(result: dict[str, Any], out: Path, *, figures: bool = True,
                  command: str = "", data: str = "") -> list[Path]:
    """Write human.json, human_fit.json (with --fit), the figures and human.md.

    Returns:
        The files written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = human_json(result)
    written = [out / "human.json"]
    written[0].write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    if result.get("fit"):
        written.append(out / "human_fit.json")
        written[-1].write_text(json.dumps(result["fit"], indent=1) + "\n", encoding="utf-8")
    names = []
    if figures and result["trials"]:
        for subject in doc["subjects"]:
            name = f"paths_{subject}.png"
            figure_paths(result, subject, out / name)
            names.append(name)
        figure_li_di(result, out / "li_di.png")
        names.append("li_di.png")
        written += [out / n for n in names]
    md = out / "human.md"
    md.write_text(markdown(doc, result, names, command, data), encoding="utf-8")
    return [md, *written]
