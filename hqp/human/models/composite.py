"""A composite cost whose weights are fitted by inverse optimal control (Berret et al. 2011).

The rest-to-rest trajectory from q0 to q1 minimising a weighted sum of the
normalised terms of :mod:`hqp.human.models.transcription`: angle jerk,
torque change, effort (∫|τ|²) and kinetic energy (∫ q̇ᵀMq̇), each divided by
its value along joint minimum jerk. Berret et al. (2011) combined angle jerk
with absolute work (and found torque change and energy-like terms in other
mixtures); absolute work, which is not smooth, is left out here, and so are
the singular-value terms of the paper this project reproduces.

Inverse optimal control (:func:`fit_weights`): the weights are chosen on a
grid over the simplex to minimise a score of the model against captured
reaches of training participants (a bilevel problem, the inner level solved
for every weight vector); the caller tests the fitted weights on other
participants.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np

from hqp.errors import InvalidInputError
from hqp.human.models import ReachProblem, _check_params
from hqp.human.models.transcription import TERMS, solve_optimal_control

__all__ = ["CompositeCost", "fit_weights", "hand_path_rms", "simplex_grid"]


class CompositeCost:
    """Weighted composite cost between the end postures (see the module docstring).

    Parameters (``params``): ``w_jerk``, ``w_torque_change``, ``w_effort``,
    ``w_energy`` (>= 0, normalised to sum 1) and ``knots``.
    """

    name = "composite"
    #: Whether the model reads ``problem.q1`` (the end posture).
    needs_end_posture = True
    description = ("composite cost: weighted angle jerk, torque change, effort and kinetic "
                   "energy (Berret et al. 2011), weights fitted by inverse optimal control")

    def __init__(self) -> None:
        self.params: dict[str, float] = {"w_jerk": 0.25, "w_torque_change": 0.25,
                                         "w_effort": 0.25, "w_energy": 0.25, "knots": 4.0}

        self.fitted: list[tuple[dict[str, float], float]] = []
        #: The weight vectors an outside fit (a benchmark's grid search) tries:
        #: the simplex at spacing 1/2, the grid :meth:`fit` uses by default.
        self.grid: tuple[dict[str, float], ...] = tuple(simplex_grid(2))

    def __call__(self, problem: ReachProblem, **params: float) -> np.ndarray:
        """Joint trajectory (k, nq) [rad]; needs ``problem.q1``."""
        p = _check_params(self, params)
        weights = {t: p[f"w_{t}"] for t in TERMS}
        return solve_optimal_control(problem, weights, knots=int(p["knots"])).q

    def fit(self, problems: Sequence[ReachProblem], steps: int = 2) -> CompositeCost:
        """Inverse optimal control on training reaches; sets :attr:`params`, returns self.

        The score of a weight vector is the median over ``problems`` of
        :func:`hand_path_rms` between the model's and the reference
        (captured) hand paths; the grid is :func:`simplex_grid` ``(steps)``
        plus the current weights (so the fit never scores worse on the
        training reaches than the weights it starts from). :attr:`fitted`
        keeps every grid point's (weights, score).

        Raises:
            InvalidInputError: A problem without ``reference`` or ``q1``.
        """
        if any(p.reference is None for p in problems):
            raise InvalidInputError("fit needs every training reach's reference trajectory "
                                    "(ReachProblem.reference)")
        knots = self.params["knots"]

        def score(weights: dict[str, float]) -> float:
            return float(np.median([hand_path_rms(p, self(p, **weights, knots=knots))
                                    for p in problems]))

        current = {k: v / sum(self.params[f"w_{t}"] for t in TERMS)
                   for k, v in self.params.items() if k.startswith("w_")}
        grid = simplex_grid(steps)
        if all(any(abs(g[k] - current[k]) > 1e-12 for k in g) for g in grid):
            grid.append(current)
        best, scores = fit_weights(score, grid)
        self.fitted = list(zip(grid, scores, strict=True))
        self.params = {**best, "knots": knots}
        return self


def hand_path_rms(problem: ReachProblem, q: np.ndarray, samples: int = 100) -> float:
    """RMS distance [m] between the palm paths of ``q`` and of ``problem.reference``.

    Both paths are taken relative to their start and resampled at ``samples``
    points of equal arc length (the comparison of the human benchmark).
    """
    frame = f"{problem.hand}_palm"
    paths = []
    for traj in (q, problem.reference):
        p = np.array([problem.robot.frame_pose(qk, frame).translation for qk in traj])
        p = p - p[0]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        u = np.linspace(0.0, s[-1], samples) if s[-1] > 0 else np.zeros(samples)
        paths.append(np.stack([np.interp(u, s, p[:, a]) for a in range(3)], axis=1))
    return float(np.sqrt(np.mean(np.sum((paths[0] - paths[1]) ** 2, axis=1))))


def simplex_grid(steps: int, terms: Sequence[str] = TERMS) -> list[dict[str, float]]:
    """Weight vectors on the simplex with spacing 1/steps (every term a multiple).

    Args:
        steps: Divisions per unit (>= 1); ``C(steps + n - 1, n - 1)`` points
            for n terms.
        terms: The terms weighted.

    Returns:
        Dicts ``{"w_<term>": weight}`` summing to 1.
    """
    if not (isinstance(steps, int) and steps >= 1):
        raise InvalidInputError(f"steps must be an int >= 1, got {steps!r}")
    n = len(terms)
    out = []
    for combo in itertools.product(range(steps + 1), repeat=n):
        if sum(combo) == steps:
            out.append({f"w_{t}": c / steps for t, c in zip(terms, combo, strict=True)})
    return out


def fit_weights(score: Callable[[dict[str, float]], float],
                grid: Sequence[dict[str, float]]) -> tuple[dict[str, float], list[float]]:
    """The grid point with the lowest training score.

    Args:
        score: Weights -> training score (lower is better), e.g. the median
            hand-path distance over the training reaches.
        grid: Candidate weights (:func:`simplex_grid`).

    Returns:
        ``(best weights, score of every grid point)``.

    Raises:
        InvalidInputError: Empty grid, or no finite score.
    """
    if not grid:
        raise InvalidInputError("the weight grid is empty")
    scores = [float(score(dict(g))) for g in grid]
    finite = [i for i, s in enumerate(scores) if np.isfinite(s)]
    if not finite:
        raise InvalidInputError("no weight vector of the grid gave a finite score")
    best = min(finite, key=lambda i: scores[i])
    return dict(grid[best]), scores
