"""The score of a model, and the cross-validated fit of its free parameters.

The score (lower is better; 1 meets every goal on average) is the mean, over
the four measures of :data:`GOALS`, of the median over the valid reaches
(reached and jump-free, :mod:`.evaluate`) divided by the goal: |ΔLI| and
|ΔDI| relative to the captured value (a straight line scores 1.0 on LI),
the end-posture RMS [deg] and the path RMS against the person's fingertip
[mm]. A model valid on fewer than :data:`MIN_VALID` of the reaches gets no
score (None): the measures of a few lucky reaches do not rank it.

The fit is a grid search over :attr:`Model.grid` on one group of subjects;
each fold trains on one group and tests on the others, and every reach gets
the parameters fitted without it (:func:`cross_validated_labels`).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

import hqp

from .models import Model, grid_points

#: The measures of the score and their goals.
GOALS = {"li_rel_error": 0.25, "di_rel_error": 0.25, "end_joint_rms_deg": 10.0,
         "fingertip_rms_mm": 20.0}
#: Least share of the reaches a model must reach, jump-free, to be scored.
MIN_VALID = 0.5


def variant_label(model: str, params: dict[str, float]) -> str:
    """A variant's label, e.g. ``'pull {"gain": 0.1}'``."""
    return f"{model} {json.dumps(params, sort_keys=True)}"


def fit_variants(models: list[Model]) -> list[tuple[str, str, dict[str, float]]]:
    """Every (label, model, params) of the fitted models' grids."""
    return [(variant_label(m.name, p), m.name, p) for m in models for p in grid_points(m)]


def entries(trials: list[dict[str, Any]], labels: dict[tuple[str, str], str] | str
            ) -> list[tuple[dict[str, Any], dict[str, Any] | None]]:
    """(trial, simulated entry or None) of every trial, for one variant per trial.

    Args:
        trials: :func:`evaluate_trial` results (those with an ``"error"`` left out).
        labels: A variant label, or (subject, trial) -> label.
    """
    out = []
    for t in trials:
        if "error" in t:
            continue
        label = labels if isinstance(labels, str) else labels.get((t["subject"], t["trial"]))
        out.append((t, t["simulated"].get(label) if label is not None else None))
    return out


def score(pairs: list[tuple[dict[str, Any], dict[str, Any] | None]]) -> float | None:
    """The score of (trial, entry) pairs (module docstring), or None."""
    valid = [e for _, e in pairs if e is not None and e.get("valid")]
    if not pairs or len(valid) < MIN_VALID * len(pairs):
        return None
    parts = []
    for key, goal in GOALS.items():
        v = [e[key] for e in valid if e.get(key) is not None]
        if not v:
            return None
        parts.append(float(np.median(v)) / goal)
    return float(np.mean(parts))


def cross_validate(model: Model, trials: list[dict[str, Any]], folds: list[list[str]]
                   ) -> list[dict[str, Any]]:
    """Fit ``model`` on each fold's subjects, test on the other subjects.

    Args:
        model: A model with a non-empty grid.
        trials: :func:`evaluate_trial` results holding every grid variant.
        folds: Training subject groups, e.g. ``[["ADL001"], ["ADL002"]]``.

    Returns:
        One dict per fold: ``model``, ``train``, ``test`` (subject lists),
        ``params`` (best), ``label`` (its variant), ``train_score``,
        ``test_score`` (:func:`score`, best params), ``default_test_score``
        (the test subjects, default params), ``grid`` (params and train
        score of every point that has one).

    Raises:
        hqp.errors.InvalidInputError: The model has nothing to fit.
    """
    if not model.grid:
        raise hqp.errors.InvalidInputError(f"model {model.name!r} has no free parameter to fit")
    everyone = sorted({t["subject"] for t in trials})
    out = []
    for train in folds:
        test = [s for s in everyone if s not in train]
        tr = [t for t in trials if t["subject"] in train]
        te = [t for t in trials if t["subject"] in test]
        grid = []
        for p in grid_points(model):
            s = score(entries(tr, variant_label(model.name, p)))
            grid.append({"params": p, "train_score": s})
        scored = [g for g in grid if g["train_score"] is not None]
        # No point scores (no valid majority): keep the defaults, say so.
        best = min(scored, key=lambda g: g["train_score"]) if scored else None
        label = variant_label(model.name, best["params"]) if best else model.name
        out.append({"model": model.name, "train": list(train), "test": test,
                    "params": best["params"] if best else dict(model.params),
                    "fitted": best is not None, "label": label,
                    "train_score": best["train_score"] if best else None,
                    "test_score": score(entries(te, label)),
                    "default_test_score": score(entries(te, model.name)), "grid": grid})
    return out


def cross_validated_labels(model: str, folds: list[dict[str, Any]],
                           trials: list[dict[str, Any]]) -> dict[tuple[str, str], str]:
    """(subject, trial) -> the variant each reach is scored with.

    A reach of a subject that some fold tests gets that fold's fitted
    variant; every other reach (a model with nothing to fit, or a single
    subject: no fold) gets the defaults (label = the model's name).
    """
    by_subject = {s: f["label"] for f in folds if f["model"] == model for s in f["test"]}
    return {(t["subject"], t["trial"]): by_subject.get(t["subject"], model) for t in trials}
