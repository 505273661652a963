"""``python -m hqp_benchmarks calibrate``: tune the filters toward the paper or the capture.

Parameters: the translation level's threshold ε_T and damping λ_T, the
orientation level's ε_R and λ_R, and the hqp joint-limit gain k_lim (the paper
tuned its thresholds by hand and does not publish them). Both targets measure
LI/DI on each movement's trajectory window, the settle phase excluded
(:func:`hqp_benchmarks.paper.outcome.movement_window`), and penalise an end
error above 5 mm / 3° after settling (a filter that keeps the hand from
arriving would otherwise "deviate" for free: LI and DI are measured against
the path's own ends). ``--target``:

``paper`` (default)
    The paper's *simulated* Tables II (E→A) and III (D→F), stack of tasks,
    cases 1-4: 16 numbers, scheme ``stack``, the sequence (7) up to E→A::

        d = sqrt(mean_16 ((simulated − paper) / paper)²
                 + mean_8 max(0, end error / tolerance − 1)²
                 + mean_8 max(0, (share of steps with σ1 damped − 0.5) / 0.5)²)

    the last term over the translation and orientation levels of the four
    cases: a threshold above every singular value of its level costs 1, one
    that damps σ1 in at most half of the steps nothing, so the filters act near
    their threshold as in the paper. Writes ``calibration_paper.md`` /
    ``.json`` (shipped as ``settings/paper.json``).

``capture``
    The captured LI/DI of E→A and D→F (4.16 % / 40.6 %, 10.16 % / 10.6 %), hqp
    case 2: ``d = sqrt(mean_4 ((simulated − captured) / captured)² + mean_4 max(0,
    end error / tolerance − 1)²)``. Writes ``calibration.md`` / ``.json``
    (shipped as ``settings/capture.json``).

Search: a coarse grid (a product of values per parameter), then coordinate
refinement of all five parameters by ×/÷ a factor that shrinks, then the
sensitivity of the best point (the objective at ±20 % of each parameter).
Evaluations run through :func:`~hqp_benchmarks.common.parallel.run_parallel`
(a 2-process pool by default, or any :class:`concurrent.futures.Executor`).
"""

from __future__ import annotations

import datetime
import functools
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
from tqdm import tqdm

import hqp
import hqp.human
import hqp.human.geometry
import hqp.human.metrics

from ..common.parallel import make_executor, run_parallel
from ..common.tables import DASH, markdown, percent, table
from . import published
from .outcome import fit_inputs
from .runs import RunSpec, Settings, order_code, run_one
from .scenario import Scenario

PARAMETERS = ("translation_threshold", "translation_damping", "orientation_threshold",
              "orientation_damping", "limit_gain")
"""The calibrated parameters, in order."""

#: Bounds of each parameter (a search never leaves them). The thresholds stay
#: within (or just above) the range of their level's singular values (paper
#: §V.B: translation 0.27-1.1, orientation 0.75-2.3), so that, as in the
#: paper, a filter acts when a singular value falls below it rather than
#: slowing every direction all the time.
BOUNDS = {"translation_threshold": (0.05, 1.2), "translation_damping": (0.02, 5.0),
          "orientation_threshold": (0.1, 2.5), "orientation_damping": (0.02, 10.0),
          "limit_gain": (0.05, 1.0)}

#: The coarse grid (full mode).
GRID = {"translation_threshold": (0.45, 0.7, 1.0), "translation_damping": (0.3, 1.0),
        "orientation_threshold": (1.4, 2.2), "orientation_damping": (1.0, 3.0)}

#: The coarse grid of the paper target (around the quick search's ε_T 0.5, λ_T 0.6,
#: ε_O 2.2, λ_O 1.0, with orientation thresholds inside the level's σ range).
PAPER_GRID = {"translation_threshold": (0.35, 0.5, 0.7), "translation_damping": (0.3, 0.6, 1.2),
              "orientation_threshold": (1.4, 1.8, 2.2), "orientation_damping": (0.5, 1.0, 2.0)}

#: Starting point of the paper target when the settings given are the capture fit.
PAPER_START = {"translation_threshold": 0.5, "translation_damping": 0.6,
               "orientation_threshold": 2.2, "orientation_damping": 1.0, "limit_gain": 0.5}

#: The targets of ``--target``.
TARGETS = ("paper", "capture")

#: Cases the paper tabulates (Tables II-III).
PAPER_CASES = (1, 2, 3, 4)

#: Filtered levels whose activity the paper objective penalises.
FILTERED_LEVELS = ("translation", "orientation")

#: Share of steps with σ1 damped above which the activity penalty starts.
ALWAYS_ON = 0.5

#: The grid in --quick mode.
QUICK_GRID = {"translation_threshold": (0.5, 0.9)}

TARGET_MOVES = ("E→A", "D→F")
SENSITIVITY = 0.2

#: Objective differences below this count as ties (the earlier point, closer to
#: the start, is kept) and parameters that move the objective less are no
#: longer refined: k_lim, for one, changes it by ~1e-5 (bounds are rarely active).
TIE = 1e-3

#: End-of-movement tolerances of the penalty: TCP [m], orientation [rad].
END_TOLERANCE = (0.005, math.radians(3.0))


class CalibrationError(hqp.errors.HqpError):
    """No evaluation of the calibration succeeded."""


@dataclass(frozen=True)
class Evaluation:
    """One point of the search.

    Attributes:
        params: Parameter name → value.
        metrics: Movement → (LI, DI), fractions; empty when the run failed.
        ends: Movement → (TCP error [m], orientation error [rad]) to the
            target at the movement's end.
        distance: The objective (inf when the run failed).
        error: Why the run failed.
        activity: ``"<case> <level>"`` → share of trajectory steps damped
            per direction (σ1, σ2, σ3) (paper target).

    For the paper target the keys of ``metrics`` and ``ends`` are
    ``"<case> <movement>"`` (``"2 E→A"``).
    """

    params: dict
    metrics: dict = field(default_factory=dict)
    ends: dict = field(default_factory=dict)
    distance: float = math.inf
    error: str = ""
    activity: dict = field(default_factory=dict)


@dataclass
class CalibrationResult:
    """What :func:`run_calibration` found and wrote."""

    path: str
    best: Evaluation
    start: Evaluation
    evaluations: list[Evaluation]
    sensitivity: dict[str, tuple[float, float]]
    elapsed: float
    failures: list[Evaluation]


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else 0.0


def _end_penalties(ends: Iterable[tuple[float, float]]) -> list[float]:
    """max(0, error / tolerance − 1)² of each TCP and orientation end error."""
    return [max(0.0, err / tol - 1.0) ** 2 for e in ends
            for err, tol in zip(e, END_TOLERANCE, strict=True)]


def distance(metrics: dict, ends: dict | None = None) -> float:
    """The capture objective: relative RMS distance to the captured LI/DI, plus the end penalty.

    Args:
        metrics: Movement → (LI, DI) for E→A and D→F.
        ends: Movement → (TCP error [m], orientation error [rad]) at the end.
    """
    moves = [m for m in TARGET_MOVES if m in metrics]
    sims = [s for m in moves for s in metrics[m]]
    if not moves or not np.all(np.isfinite(sims)):
        return math.inf
    caps = [c for m in moves for c in published.CAPTURED[m]]
    terms = [((s - c) / c) ** 2 for s, c in zip(sims, caps, strict=True)]
    penalties = _end_penalties((ends or {}).get(m, (0.0, 0.0)) for m in moves)
    return math.sqrt(_mean(terms) + _mean(penalties))


def paper_terms(metrics: dict) -> dict[str, tuple[float, float]]:
    """``"<case> <movement>"`` → relative errors (LI, DI) to the paper's simulated values."""
    return {f"{c} {m}": tuple((s - r) / r for s, r in zip(
                metrics[f"{c} {m}"], published.STACK_SIMULATED[c][m], strict=True))
            for c in PAPER_CASES for m in TARGET_MOVES if f"{c} {m}" in metrics}


def paper_distance(metrics: dict, ends: dict | None = None,
                   activity: dict | None = None) -> float:
    """The paper objective (module docstring): Tables II-III, end and always-on penalties.

    Args:
        metrics: ``"<case> <movement>"`` → (LI, DI), fractions.
        ends: Same keys → (TCP error [m], orientation error [rad]) at the end.
        activity: ``"<case> <level>"`` → (3,) share of steps damped per direction.

    Returns:
        d ≥ 0; inf when a value is missing or not finite.
    """
    rel = paper_terms(metrics)
    if len(rel) < len(PAPER_CASES) * len(TARGET_MOVES):
        return math.inf
    terms = [x * x for pair in rel.values() for x in pair]
    if not np.all(np.isfinite(terms)):
        return math.inf
    always = [max(0.0, (float(a[0]) - ALWAYS_ON) / (1.0 - ALWAYS_ON)) ** 2
              for a in (activity or {}).values() if np.isfinite(a[0])]
    return math.sqrt(_mean(terms) + _mean(_end_penalties((ends or {}).values()))
                     + _mean(always))


def parameters_of(settings: Settings) -> dict[str, float]:
    """The calibrated parameters of a :class:`Settings`."""
    return {"translation_threshold": settings.translation.threshold,
            "translation_damping": settings.translation.max_damping,
            "orientation_threshold": settings.orientation.threshold,
            "orientation_damping": settings.orientation.max_damping,
            "limit_gain": settings.limit_gain}


def apply(settings: Settings, params: dict[str, float]) -> Settings:
    """``settings`` with the calibrated parameters set (the global filter follows ε_T, λ_T)."""
    t = {"threshold": params["translation_threshold"],
         "max_damping": params["translation_damping"],
         "profile": settings.translation.profile}
    o = {"threshold": params["orientation_threshold"],
         "max_damping": params["orientation_damping"],
         "profile": settings.orientation.profile}
    return settings.replace(translation=t, orientation=o, global_filter=dict(t),
                            limit_gain=params["limit_gain"])


# -------------------------------------------------------------- evaluation
@functools.cache
def _robot():
    robot = hqp.human.manikin(stature=1.75)
    return robot, hqp.human.rest_configuration(robot)


@dataclass(frozen=True)
class _Job:
    """Everything a worker needs (picklable)."""

    settings_json: str
    scenario: Scenario
    scheme: str
    case: int
    quick: bool
    target: str = "capture"


def evaluate(params: dict[str, float], job: _Job) -> Evaluation:
    """Simulate with ``params`` and score E→A and D→F (run in a worker)."""
    robot, q_rest = _robot()
    settings = apply(Settings.from_json(job.settings_json), params)
    # Full mode: the sequence (7) up to E→A, so both movements start from the
    # posture the benchmark reaches them in. Quick: each from rest.
    sequences = ((("D", "F"), ("E", "A")) if job.quick
                 else (tuple(job.scenario.sequence[:job.scenario.sequence.index("A") + 1]),))
    cases = PAPER_CASES if job.target == "paper" else (job.case,)
    metrics, ends, activity = {}, {}, {}
    try:
        for case in cases:
            spec = RunSpec(job.scheme, case)
            prefix = f"{case} " if job.target == "paper" else ""
            for seq in sequences:
                rec = run_one(spec, robot, q_rest, job.scenario, settings, sequence=seq)
                m, e, a = fit_inputs(rec, job.scenario, prefix, TARGET_MOVES, FILTERED_LEVELS)
                metrics.update(m)
                ends.update(e)
                if job.target == "paper" and seq == sequences[-1]:
                    activity.update(a)
    except hqp.errors.HqpError as exc:
        return Evaluation(dict(params), error=f"{type(exc).__name__}: {exc}")
    d = (paper_distance(metrics, ends, activity) if job.target == "paper"
         else distance(metrics, ends))
    return Evaluation(dict(params), metrics, ends, d, activity=activity)


def _evaluate_or_record(params: dict[str, float], job: _Job) -> Evaluation:
    """:func:`evaluate`, with any exception recorded in the evaluation: the search goes on."""
    try:
        return evaluate(params, job)
    except Exception as exc:  # noqa: BLE001 - a crashed evaluation is a result of the search
        return Evaluation(dict(params), error=f"{type(exc).__name__}: {exc}")


# -------------------------------------------------------------------- search
def _clip(name: str, value: float) -> float:
    lo, hi = BOUNDS[name]
    return float(min(max(value, lo), hi))


def _key(params: dict[str, float]) -> tuple:
    return tuple(round(params[n], 9) for n in PARAMETERS)


class _Search:
    def __init__(self, executor: Executor | None, job: _Job, budget: int, bar: tqdm):
        self.executor, self.job, self.budget, self.bar = executor, job, budget, bar
        self.done: dict[tuple, Evaluation] = {}

    @property
    def left(self) -> int:
        return self.budget - len(self.done)

    def run(self, candidates: Iterable[dict[str, float]],
            limit: int | None = None) -> list[Evaluation]:
        """Evaluate new candidates (at most ``limit``, within the budget), in parallel."""
        unique: dict[tuple, dict[str, float]] = {}
        for c in candidates:
            if _key(c) not in self.done:
                unique.setdefault(_key(c), c)
        cap = self.left if limit is None else min(self.left, limit)
        fresh = list(unique.values())[:max(cap, 0)]
        out = run_parallel(_evaluate_or_record, [(c, self.job) for c in fresh],
                           executor=self.executor, workers=1)
        for c, ev in zip(fresh, out, strict=True):
            self.done[_key(c)] = ev
            self.bar.set_postfix_str(f"best {self.best.distance:.3f}", refresh=False)
            self.bar.update(1)
        return out

    def get(self, params: dict[str, float]) -> Evaluation | None:
        return self.done.get(_key(params))

    @property
    def best(self) -> Evaluation:
        """The first evaluation within :data:`TIE` of the smallest distance."""
        if not self.done:
            return Evaluation({})
        low = min(e.distance for e in self.done.values())
        return next(e for e in self.done.values() if e.distance <= low + TIE)


def run_calibration(out: str, settings: Settings | None = None,
                    scenario: Scenario | None = None, quick: bool = False,
                    budget: int | None = None, workers: int = 2,
                    executor: Executor | None = None, scheme: str | None = None, case: int = 2,
                    show_progress: bool = True, command: str = "",
                    target: str = "capture") -> CalibrationResult:
    """Search the filter parameters and write the calibration's Markdown and JSON.

    Files: ``calibration.md`` / ``calibration.json`` for the capture target,
    ``calibration_paper.md`` / ``calibration_paper.json`` for the paper target.

    Args:
        out: Output folder (created).
        settings: Starting settings (their other fields are kept).
        scenario: The scene.
        quick: Tiny grid and short runs (D→F and E→A each from rest).
        budget: Maximum number of evaluations, the sensitivity included
            (default 60 for capture, 160 for paper, 12 with ``quick``).
        workers: Size of the default process pool (0: run inline).
        executor: Any Executor to use instead of the default pool (not shut down).
        scheme: ``"hqp"`` or ``"stack"``; default ``"stack"`` for the paper
            target (its tables are the stack of tasks), ``"hqp"`` for capture.
        case: Priority order (1-4) of the capture target (the paper target
            simulates all four).
        show_progress: Progress bar on stderr.
        command: The command line, for the report.
        target: ``"paper"`` or ``"capture"`` (see the module docstring).

    Raises:
        OSError: ``out`` cannot be written.
        CalibrationError: Every evaluation failed.
        hqp.errors.InvalidInputError: An unknown target.
    """
    if target not in TARGETS:
        raise hqp.errors.InvalidInputError(
            f"calibration target {target!r} is unknown; expected one "
                                    f"of {', '.join(TARGETS)}")
    start_time = time.perf_counter()
    settings = settings or Settings()
    scenario = scenario or Scenario()
    scheme = scheme or ("stack" if target == "paper" else "hqp")
    if budget is None:
        budget = 12 if quick else (160 if target == "paper" else 60)
    budget = max(1, int(budget))
    os.makedirs(out, exist_ok=True)
    stem = "calibration_paper" if target == "paper" else "calibration"
    path = os.path.join(out, stem + ".md")
    with open(path, "a", encoding="utf-8"):
        pass  # fail now, not after the search, if the folder is not writable
    job = _Job(settings.to_json(), scenario, scheme, case, quick, target)
    pools = ExitStack()
    if executor is None and workers > 0:
        executor = pools.enter_context(make_executor(workers=workers))
    where = type(executor).__name__ if executor is not None else "this process"
    bar = tqdm(total=budget, desc="calibrate", unit="run", disable=not show_progress)
    search = _Search(executor, job, budget, bar)
    try:
        start_params = parameters_of(settings)
        start = search.run([start_params])[0]
        if target == "paper" and not quick:
            search.run([dict(PAPER_START)])
        grid = QUICK_GRID if quick else (PAPER_GRID if target == "paper" else GRID)
        search.run(_grid(start_params, grid))
        reserve = len(PARAMETERS) * 2
        factor = 1.35
        active = list(PARAMETERS)
        while search.left > reserve and factor > 1.04 and active:
            centre = search.best
            trial = search.run(_neighbours(centre.params, factor, active),
                               limit=search.left - reserve)
            # A parameter whose two neighbours score like the centre has (almost) no
            # effect here (e.g. k_lim when bounds are rarely active): stop spending on it.
            for name in list(active):
                near = [search.get(p) for p in _neighbours(centre.params, factor, [name])]
                if all(e is not None and abs(e.distance - centre.distance) < TIE
                       for e in near):
                    active.remove(name)
            if not trial or search.best is centre:
                factor = math.sqrt(factor)
        best = search.best
        if not np.isfinite(best.distance):
            raise CalibrationError(
                "every calibration run failed; first error: "
                + next((e.error for e in search.done.values() if e.error), "unknown"))
        sens_points = _neighbours(best.params, 1.0 + SENSITIVITY, relative=True)
        search.run(sens_points)
    finally:
        bar.close()
        pools.close()
    found = [search.get(p) for p in sens_points]
    sensitivity = {n: tuple(e.distance if e else math.nan for e in found[2 * i:2 * i + 2])
                   for i, n in enumerate(PARAMETERS)}
    evaluations = list(search.done.values())
    failures = [e for e in evaluations if e.error]
    result = CalibrationResult(path, best, start, evaluations, sensitivity,
                               time.perf_counter() - start_time, failures)
    with open(path, "w", encoding="utf-8") as f:
        f.write(render(result, job, where, budget, command))
    with open(os.path.join(out, stem + ".json"), "w", encoding="utf-8") as f:
        json.dump({"settings": asdict(apply(settings, best.params)),
                   "distance": best.distance, "metrics": best.metrics, "ends": best.ends,
                   "activity": best.activity, "target": target,
                   "scheme": scheme, "case": case if target == "capture" else list(PAPER_CASES),
                   "quick": quick}, f, indent=2)
    return result


def _grid(base: dict[str, float], grid: dict[str, Sequence[float]]) -> list[dict[str, float]]:
    """``base`` at every point of the grid (a DataFrame row per point, last name fastest)."""
    points = pd.MultiIndex.from_product(list(grid.values()), names=list(grid)).to_frame()
    return [dict(base, **{n: float(v) for n, v in row.items()})
            for row in points.to_dict("records")]


def _neighbours(centre: dict[str, float], factor: float, names: Sequence[str] = PARAMETERS,
                relative: bool = False) -> list[dict[str, float]]:
    """Each parameter multiplied and divided by ``factor`` (or ×(1 ± (factor − 1)))."""
    out = []
    for name in names:
        if relative:
            values = (centre[name] * (2.0 - factor), centre[name] * factor)
        else:
            values = (centre[name] / factor, centre[name] * factor)
        for v in values:
            out.append(dict(centre, **{name: _clip(name, v)}))
    return out


# ------------------------------------------------------------------- report
_TITLES = {"paper": "# Calibration of the filters toward the paper's simulated Tables II–III",
           "capture": "# Calibration of the filters toward the captured LI / DI"}

_OBJECTIVES = {
    "paper": "Objective: scheme `{job.scheme}` (the paper's stack of tasks), cases 1–4, {runs}; "
             "LI/DI on each movement's trajectory window (settle phase excluded). "
             "d = sqrt(A + B + C) with A = mean over the 16 tabulated values (LI and DI of E→A "
             "and D→F, cases 1–4) of ((sim − paper) / paper)², B = mean of max(0, end error / "
             "tolerance − 1)² (tolerances 5 mm and 3°, the 8 movement ends after settling) and "
             "C = mean over the translation and orientation levels of the four cases of max(0, "
             "(share of trajectory steps with σ1 damped − {always:g}) / {band:g})² (a threshold "
             "above every singular value of its level costs 1). The global scheme's single "
             "filter follows the translation filter. Bounds: {bounds}. Start of the search: the "
             "settings given and ε_T 0.5, λ_T 0.6, ε_O 2.2, λ_O 1.0 (the issue's quick search), "
             "then a 3⁴ grid, coordinate refinement and the sensitivity.",
    "capture": "Objective: scheme `{job.scheme}`, case {job.case} ({order}); {runs}; LI/DI on "
               "each movement's trajectory window (settle phase excluded). Distance d = "
               "sqrt(mean(((sim − captured) / captured)²) over LI and DI of E→A and D→F "
               "(captured: E→A 4.16 % / 40.6 %, D→F 10.16 % / 10.6 %), plus mean(max(0, end "
               "error / tolerance − 1)²) with tolerances 5 mm and 3° at the end of each of the "
               "two movements, under the square root. The global scheme's single filter follows "
               "the translation filter. Bounds: {bounds}.",
}

_CLOSINGS = {
    "paper": "The best settings ship as `benchmarks/settings/paper.json`, the default of "
             "`python -m hqp_benchmarks` (`--settings paper`).",
    "capture": "Use the best settings with `python -m hqp_benchmarks --settings capture` "
               "(`benchmarks/settings/capture.json`) or `--settings calibration.json` (the file "
               "beside this one).",
}

#: The evaluations table's LI / DI columns: keys of ``Evaluation.metrics`` → column.
_EVALUATION_COLUMNS = {"paper": {"2 E→A": "case 2 E→A LI / DI", "3 E→A": "case 3 E→A LI / DI"},
                       "capture": {m: f"{m} LI / DI" for m in TARGET_MOVES}}


def render(result: CalibrationResult, job: _Job, where: str, budget: int,
           command: str) -> str:
    """calibration.md (capture target) or calibration_paper.md (paper target)."""
    best, target = result.best, job.target
    runs = ("D→F and E→A each simulated from rest (--quick)" if job.quick else
            "the sequence (7) from rest up to and including E→A"
            + (" in each case" if target == "paper" else ""))
    objective = _OBJECTIVES[target].format(
        job=job, runs=runs, always=ALWAYS_ON, band=1 - ALWAYS_ON, order=order_code(job.case),
        bounds=", ".join(f"{n} {lo:g}–{hi:g}" for n, (lo, hi) in BOUNDS.items()))
    lines = [_TITLES[target], "",
             f"Command: `{command or 'python -m hqp_benchmarks calibrate'}`. "
             f"{datetime.datetime.now().astimezone().isoformat(timespec='seconds')}; "
             f"{len(result.evaluations)} evaluations (budget {budget}) on "
             f"{where}, {result.elapsed:.1f} s.", "", objective, "", "## Best settings", ""]
    lines += table(["parameter", "start", "best"],
                   [[n, f"{result.start.params.get(n, math.nan):.4g}",
                     f"{best.params[n]:.4g}"] for n in PARAMETERS])
    lines += _paper_fit(result) if target == "paper" else _capture_fit(result)
    lines += ["", "## Sensitivity", "",
              f"The objective with one parameter at ±{100 * SENSITIVITY:.0f} % of the best "
              f"value (best d = {best.distance:.3f}).", ""]
    sens = pd.DataFrame([(n, lo, hi) for n, (lo, hi) in result.sensitivity.items()],
                        columns=["parameter", "d at −20 %", "d at +20 %"])
    change = (sens[["d at −20 %", "d at +20 %"]] - best.distance).abs().max(axis=1)
    if target == "capture":
        sens["largest change"] = change.map(lambda x: f"{x:+.3f}")
    lines += markdown(sens.map(lambda x: f"{x:.3f}" if isinstance(x, float) else x))
    lines += ["", "## Evaluations (best 15)", ""]
    columns = _EVALUATION_COLUMNS[target]
    lines += table(["d", *PARAMETERS, *columns.values()], [
        [f"{ev.distance:.3f}", *(f"{ev.params[n]:.3g}" for n in PARAMETERS),
         *(f"{percent(m[0])} / {percent(m[1])}" if (m := ev.metrics.get(key)) else ev.error
           or DASH for key in columns)]
        for ev in sorted(result.evaluations, key=lambda e: e.distance)[:15]])
    if result.failures:
        lines += ["", "## Failed evaluations", ""]
        lines += [f"- {e.params}: {e.error}" for e in result.failures]
    return "\n".join(lines + ["", _CLOSINGS[target], ""])


def _end_error(end: tuple[float, float]) -> str:
    return f"{1000 * end[0]:.1f} mm, {math.degrees(end[1]):.1f}°"


def _capture_fit(result: CalibrationResult) -> list[str]:
    """The distance and the captured LI/DI beside the best point's (capture target)."""
    best = result.best
    lines = ["", f"Distance: start {result.start.distance:.3f} → best **{best.distance:.3f}**.",
             ""]
    nan2 = (math.nan, math.nan)
    lines += table(["movement", "LI captured", "LI best", "DI captured", "DI best", "end error"],
                   [[m, percent(published.CAPTURED[m][0]), percent(best.metrics.get(m, nan2)[0]),
                     percent(published.CAPTURED[m][1]), percent(best.metrics.get(m, nan2)[1]),
                     _end_error(best.ends.get(m, nan2))] for m in TARGET_MOVES])
    overall = min(result.evaluations, key=lambda e: e.distance)
    if overall.distance < best.distance - TIE:
        lines += ["", f"Note: a sensitivity point is better still (d = {overall.distance:.3f} at "
                  + ", ".join(f"{n} = {overall.params[n]:.3g}" for n in PARAMETERS)
                  + "): the search had not converged within its budget."]
    return lines


def _paper_fit(result: CalibrationResult) -> list[str]:
    """The distance, Tables II–III beside the best point's and its filter activity (paper)."""
    best = result.best
    rel = paper_terms(best.metrics)
    rms = math.sqrt(float(np.mean([x * x for p in rel.values() for x in p]))) if rel else math.nan
    lines = ["", f"Distance: start {result.start.distance:.3f} → best **{best.distance:.3f}** "
             f"(of which the relative RMS distance to the 16 table values, √A = {rms:.3f}).", ""]
    rows = []
    for key, (rl, rd) in rel.items():
        case, move = key.split(" ", 1)
        ref, sim = published.STACK_SIMULATED[int(case)][move], best.metrics[key]
        rows.append([case, move, percent(ref[0]), percent(sim[0]), percent(ref[1]),
                     percent(sim[1]), f"{rl:+.2f} / {rd:+.2f}",
                     _end_error(best.ends.get(key, (math.nan, math.nan)))])
    lines += table(["case", "movement", "LI paper", "LI best", "DI paper", "DI best",
                    "rel. error LI / DI", "end error"], rows)
    lines += ["", "Filter activity at the best point (share of trajectory steps with α² > 0 "
              "per direction, sequence up to E→A without the first movement):", ""]
    return lines + table(["case", "level", "σ1", "σ2", "σ3"],
                         [[*key.split(" ", 1), *(percent(x, 0) for x in a)]
                          for key, a in best.activity.items()])
