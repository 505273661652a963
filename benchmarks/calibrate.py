"""``python -m hqp_benchmarks calibrate``: tune the filters toward the captured LI and DI.

The paper tuned its thresholds by hand ("by tuning the thresholds, these figures
show that it is easy to obtain similar path in translation"). Here the search
is explicit and reported. Parameters: the translation level's threshold ε_T and
damping λ_T, the orientation level's ε_R and λ_R, and the hqp joint-limit gain
k_lim. Objective: the relative RMS distance of the simulated LI and DI of E→A
and D→F to the captured values (E→A 4.16 % / 40.6 %, D→F 10.16 % / 10.6 %),
plus a penalty when the hand does not reach the movement's end target (a
filter strong enough to keep the hand from ever arriving would otherwise
"deviate" for free, since LI and DI are measured against the path's own
ends)::

    d = sqrt(mean_4 ((simulated − captured) / captured)²
             + mean_4 max(0, end error / tolerance − 1)²)

with tolerances of 5 mm for the TCP and 3° for the orientation at the end of
each movement (after its settle phase).

Search: a coarse grid over (ε_T, λ_T, ε_R, λ_R), then coordinate refinement of
all five parameters by ×/÷ a factor that shrinks, then the sensitivity of the
best point (the objective at ±20 % of each parameter). Evaluations run on any
:class:`concurrent.futures.Executor` (a 2-process pool by default).
"""

from __future__ import annotations

import datetime
import itertools
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field

import numpy as np

import hqp

from . import paper
from .progress import Progress
from .runs import RunSpec, Settings, run_one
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


class CalibrationError(hqp.HqpError):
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
    """

    params: dict
    metrics: dict = field(default_factory=dict)
    ends: dict = field(default_factory=dict)
    distance: float = math.inf
    error: str = ""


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


def distance(metrics: dict, ends: dict | None = None) -> float:
    """The objective: relative RMS distance to the captured LI/DI, plus the end penalty.

    Args:
        metrics: Movement → (LI, DI) for E→A and D→F.
        ends: Movement → (TCP error [m], orientation error [rad]) at the end.
    """
    terms, penalties = [], []
    for move in TARGET_MOVES:
        if move not in metrics:
            continue
        for sim, cap in zip(metrics[move], paper.CAPTURED[move], strict=True):
            if not np.isfinite(sim):
                return math.inf
            terms.append(((sim - cap) / cap) ** 2)
        for err, tol in zip((ends or {}).get(move, (0.0, 0.0)), END_TOLERANCE, strict=True):
            penalties.append(max(0.0, err / tol - 1.0) ** 2)
    if not terms:
        return math.inf
    return math.sqrt(float(np.mean(terms)) + (float(np.mean(penalties)) if penalties else 0.0))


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
_CACHE: dict[str, object] = {}


def _robot():
    if "robot" not in _CACHE:
        robot = hqp.manikin(stature=1.75)
        _CACHE["robot"] = (robot, hqp.manikin_rest_configuration(robot))
    return _CACHE["robot"]


@dataclass(frozen=True)
class _Job:
    """Everything a worker needs (picklable)."""

    settings_json: str
    scenario: Scenario
    scheme: str
    case: int
    quick: bool


def evaluate(params: dict[str, float], job: _Job) -> Evaluation:
    """Simulate with ``params`` and score E→A and D→F (run in a worker)."""
    robot, q_rest = _robot()
    settings = apply(Settings.from_json(job.settings_json), params)
    spec = RunSpec(job.scheme, job.case)
    # Full mode: the sequence (7) up to E→A, so both movements start from the
    # posture the benchmark reaches them in. Quick: each from rest.
    sequences = ((("D", "F"), ("E", "A")) if job.quick
                 else (tuple(job.scenario.sequence[:job.scenario.sequence.index("A") + 1]),))
    metrics, ends = {}, {}
    try:
        for seq in sequences:
            rec = run_one(spec, robot, q_rest, job.scenario, settings, sequence=seq)
            for move in TARGET_MOVES:
                if move in rec.movement_names:
                    d = rec.deviation(move)
                    metrics[move] = (d.li, d.di)
                    last = rec.rows(move).stop - 1
                    goal = job.scenario.waypoint(move.split("→")[1])
                    ends[move] = (
                        float(np.linalg.norm(rec.hand_position[last] - goal.position)),
                        hqp.geometry.rotation_angle(rec.hand_rotation[last], goal.rotation))
    except hqp.HqpError as exc:
        return Evaluation(dict(params), error=f"{type(exc).__name__}: {exc}")
    return Evaluation(dict(params), metrics, ends, distance(metrics, ends))


class _Inline(Executor):
    """Runs every job at once in the calling process."""

    def submit(self, fn, /, *args, **kwargs):
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            f.set_exception(exc)
        return f


# -------------------------------------------------------------------- search
def _clip(name: str, value: float) -> float:
    lo, hi = BOUNDS[name]
    return float(min(max(value, lo), hi))


def _key(params: dict[str, float]) -> tuple:
    return tuple(round(params[n], 9) for n in PARAMETERS)


class _Search:
    def __init__(self, executor: Executor, job: _Job, budget: int, bar: Progress):
        self.executor, self.job, self.budget, self.bar = executor, job, budget, bar
        self.done: dict[tuple, Evaluation] = {}

    @property
    def left(self) -> int:
        return self.budget - len(self.done)

    def run(self, candidates: Iterable[dict[str, float]],
            limit: int | None = None) -> list[Evaluation]:
        """Evaluate new candidates (at most ``limit``, within the budget), in parallel."""
        fresh, seen = [], set()
        for c in candidates:
            k = _key(c)
            if k in self.done or k in seen:
                continue
            seen.add(k)
            fresh.append(c)
        cap = self.left if limit is None else min(self.left, limit)
        fresh = fresh[:max(cap, 0)]
        futures = [self.executor.submit(evaluate, c, self.job) for c in fresh]
        out = []
        for c, fut in zip(fresh, futures, strict=True):
            try:
                ev = fut.result()
            except Exception as exc:  # a worker crashed: record it, keep searching
                ev = Evaluation(dict(c), error=f"{type(exc).__name__}: {exc}")
            self.done[_key(c)] = ev
            out.append(ev)
            self.bar.update(len(self.done), f"best {self.best.distance:.3f}")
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
                    executor: Executor | None = None, scheme: str = "hqp", case: int = 2,
                    show_progress: bool = True, command: str = "") -> CalibrationResult:
    """Search the filter parameters and write ``calibration.md`` and ``calibration.json``.

    Args:
        out: Output folder (created).
        settings: Starting settings (their other fields are kept).
        scenario: The scene.
        quick: Tiny grid and short runs (D→F and E→A each from rest).
        budget: Maximum number of evaluations, the sensitivity included
            (default 60, or 12 with ``quick``).
        workers: Size of the default process pool (0: run inline).
        executor: Any Executor to use instead of the default pool (not shut down).
        scheme: ``"hqp"`` or ``"stack"``.
        case: Priority order (1-4).
        show_progress: Progress bar on stderr.
        command: The command line, for the report.

    Raises:
        OSError: ``out`` cannot be written.
        CalibrationError: Every evaluation failed.
    """
    start_time = time.perf_counter()
    settings = settings or Settings()
    scenario = scenario or Scenario()
    budget = (12 if quick else 60) if budget is None else max(1, int(budget))
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "calibration.md")
    with open(path, "a", encoding="utf-8"):
        pass  # fail now, not after the search, if the folder is not writable
    job = _Job(settings.to_json(), scenario, scheme, case, quick)
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(workers) if workers > 0 else _Inline()
    bar = Progress(budget, "calibrate", enabled=show_progress)
    search = _Search(executor, job, budget, bar)
    try:
        start_params = parameters_of(settings)
        start = search.run([start_params])[0]
        grid = QUICK_GRID if quick else GRID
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
        if own:
            executor.shutdown()
    sensitivity = {}
    for name in PARAMETERS:
        lo = dict(best.params, **{name: _clip(name, best.params[name] * (1 - SENSITIVITY))})
        hi = dict(best.params, **{name: _clip(name, best.params[name] * (1 + SENSITIVITY))})
        ev_lo, ev_hi = search.get(lo), search.get(hi)
        sensitivity[name] = (ev_lo.distance if ev_lo else math.nan,
                             ev_hi.distance if ev_hi else math.nan)
    evaluations = list(search.done.values())
    failures = [e for e in evaluations if e.error]
    result = CalibrationResult(path, best, start, evaluations, sensitivity,
                               time.perf_counter() - start_time, failures)
    with open(path, "w", encoding="utf-8") as f:
        f.write(render(result, job, executor, budget, command))
    with open(os.path.join(out, "calibration.json"), "w", encoding="utf-8") as f:
        json.dump({"settings": asdict(apply(settings, best.params)),
                   "distance": best.distance, "metrics": best.metrics,
                   "scheme": scheme, "case": case, "quick": quick}, f, indent=2)
    return result


def _grid(base: dict[str, float], grid: dict[str, Sequence[float]]) -> list[dict[str, float]]:
    names = list(grid)
    return [dict(base, **dict(zip(names, values, strict=True)))
            for values in itertools.product(*(grid[n] for n in names))]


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
def _pct(x: float) -> str:
    return f"{100 * x:.2f} %" if np.isfinite(x) else "—"


def render(result: CalibrationResult, job: _Job, executor: Executor, budget: int,
           command: str) -> str:
    """calibration.md."""
    best = result.best
    lines = ["# Calibration of the filters toward the captured LI / DI", "",
             f"Command: `{command or 'python -m hqp_benchmarks calibrate'}`. "
             f"{datetime.datetime.now().astimezone().isoformat(timespec='seconds')}; "
             f"{len(result.evaluations)} evaluations (budget {budget}) on "
             f"{type(executor).__name__}, {result.elapsed:.1f} s.", "",
             f"Objective: scheme `{job.scheme}`, case {job.case} "
             f"({'/'.join(n[0].upper() for n in paper.CASES[job.case])}); "
             + ("D→F and E→A each simulated from rest (--quick)" if job.quick else
                "the sequence (7) from rest up to and including E→A")
             + ". Distance d = sqrt(mean(((sim − captured) / captured)²) over LI and DI of "
             "E→A and D→F (captured: E→A 4.16 % / 40.6 %, D→F 10.16 % / 10.6 %), plus "
             "mean(max(0, end error / tolerance − 1)²) with tolerances 5 mm and 3° at the end "
             "of each of the two movements, under the square root. The global scheme's single "
             "filter follows the translation filter. Bounds: "
             + ", ".join(f"{n} {lo:g}–{hi:g}" for n, (lo, hi) in BOUNDS.items()) + ".", "",
             "## Best settings", ""]
    lines += ["| parameter | start | best |", "|---|---|---|"]
    for name in PARAMETERS:
        lines.append(f"| {name} | {result.start.params.get(name, math.nan):.4g} | "
                     f"{best.params[name]:.4g} |")
    lines += ["", f"Distance: start {result.start.distance:.3f} → best **{best.distance:.3f}**.",
              "", "| movement | LI captured | LI best | DI captured | DI best | end error |",
              "|---|---|---|---|---|---|"]
    for move in TARGET_MOVES:
        cap = paper.CAPTURED[move]
        sim = best.metrics.get(move, (math.nan, math.nan))
        end = best.ends.get(move, (math.nan, math.nan))
        lines.append(f"| {move} | {_pct(cap[0])} | {_pct(sim[0])} | {_pct(cap[1])} | "
                     f"{_pct(sim[1])} | {1000 * end[0]:.1f} mm, {math.degrees(end[1]):.1f}° |")
    overall = min(result.evaluations, key=lambda e: e.distance)
    if overall.distance < best.distance - TIE:
        lines += ["", f"Note: a sensitivity point is better still (d = {overall.distance:.3f} at "
                  + ", ".join(f"{n} = {overall.params[n]:.3g}" for n in PARAMETERS)
                  + "): the search had not converged within its budget."]
    lines += ["", "## Sensitivity", "",
              f"The objective with one parameter at ±{100 * SENSITIVITY:.0f} % of the best "
              f"value (best d = {best.distance:.3f}).", "",
              "| parameter | d at −20 % | d at +20 % | largest change |", "|---|---|---|---|"]
    for name, (lo, hi) in result.sensitivity.items():
        change = np.nanmax(np.abs(np.array([lo, hi]) - best.distance)) if np.isfinite(
            [lo, hi]).any() else math.nan
        lines.append(f"| {name} | {lo:.3f} | {hi:.3f} | {change:+.3f} |")
    lines += ["", "## Evaluations (best 15)", "",
              "| d | " + " | ".join(PARAMETERS) + " | E→A LI / DI | D→F LI / DI |",
              "|" + "---|" * (len(PARAMETERS) + 3)]
    for ev in sorted(result.evaluations, key=lambda e: e.distance)[:15]:
        cells = [f"{ev.distance:.3f}"] + [f"{ev.params[n]:.3g}" for n in PARAMETERS]
        for move in TARGET_MOVES:
            m = ev.metrics.get(move)
            cells.append(f"{_pct(m[0])} / {_pct(m[1])}" if m else ev.error or "—")
        lines.append("| " + " | ".join(cells) + " |")
    if result.failures:
        lines += ["", "## Failed evaluations", ""]
        lines += [f"- {e.params}: {e.error}" for e in result.failures]
    lines += ["", "Use the best settings with `python -m hqp_benchmarks --settings "
              "calibration.json` (the file beside this one).", ""]
    return "\n".join(lines)
