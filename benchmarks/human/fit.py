"""Cross-validated fit of a model's free parameters.

The objective is the median, over the training subjects' trials, of the
hand-path RMS distance [mm] between the simulated and the played-back palm
paths (:func:`hqp_benchmarks.human.compare.path_distance`). The fit is a
grid search over :attr:`Model.grid`; each fold trains on one group of
subjects and reports the same objective on the others.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

import hqp

from .models import Model, grid_points

OBJECTIVE = "path_rms_mm"


def variant_label(model: str, params: dict[str, float]) -> str:
    """A variant's label, e.g. ``'pull {"gain": 0.1}'``."""
    return f"{model} {json.dumps(params, sort_keys=True)}"


def fit_variants(models: list[Model]) -> list[tuple[str, str, dict[str, float]]]:
    """Every (label, model, params) of the fitted models' grids."""
    return [(variant_label(m.name, p), m.name, p) for m in models for p in grid_points(m)]


def _score(trials: list[dict[str, Any]], subjects: list[str], label: str) -> float | None:
    values = [t["simulated"][label][OBJECTIVE] for t in trials
              if t["subject"] in subjects and label in t.get("simulated", {})
              and t["simulated"][label][OBJECTIVE] is not None]
    return float(np.median(values)) if values else None


def cross_validate(model: Model, trials: list[dict[str, Any]], folds: list[list[str]]
                   ) -> list[dict[str, Any]]:
    """Fit ``model`` on each fold's subjects, test on the other subjects.

    Args:
        model: A model with a non-empty grid.
        trials: :func:`evaluate_trial` results holding every grid variant.
        folds: Training subject groups, e.g. ``[["ADL001"], ["ADL002"]]``.

    Returns:
        One dict per fold: ``train``, ``test`` (subject lists), ``params``
        (best), ``train_mm``, ``test_mm`` (objective, best params),
        ``default_test_mm`` (objective on the test subjects, default params),
        ``grid`` (params and train objective of every point).

    Raises:
        hqp.errors.InvalidInputError: The model has nothing to fit or no variant
            was evaluated.
    """
    if not model.grid:
        raise hqp.errors.InvalidInputError(f"model {model.name!r} has no free parameter to fit")
    everyone = sorted({t["subject"] for t in trials})
    out = []
    for train in folds:
        test = [s for s in everyone if s not in train]
        grid = []
        for p in grid_points(model):
            score = _score(trials, train, variant_label(model.name, p))
            if score is not None:
                grid.append({"params": p, "train_mm": score})
        if not grid:
            raise hqp.errors.InvalidInputError(f"no variant of {model.name!r} ran on {train}")
        best = min(grid, key=lambda g: g["train_mm"])
        out.append({"model": model.name, "train": list(train), "test": test,
                    "params": best["params"], "train_mm": best["train_mm"],
                    "test_mm": _score(trials, test, variant_label(model.name, best["params"])),
                    "default_test_mm": _score(trials, test, model.name), "grid": grid})
    return out
