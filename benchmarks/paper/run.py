"""Run the whole experiment and write its outputs (data, figures, animations, report).

Every run is independent: a run that fails (an :class:`hqp.errors.HqpError` from a
step, or a scheme that cannot be built) is recorded as such, its partial data
are kept, and the other runs go on. Output problems (a folder that cannot be
written, a missing optional library) are collected too; the caller turns
them into a non-zero exit status.
"""

from __future__ import annotations

import os
import time
import traceback
from pathlib import Path

from tqdm import tqdm

import hqp
import hqp.human
from hqp.human.simulate import SimulationError

from .outcome import Experiment, RunResult
from .runs import RunSpec, RunUnavailable, Settings, default_runs, load_settings, run_one
from .scenario import (
    Scenario,
    UnreachablePlacement,
    check_reachability,
    require_reachable,
)

QUICK_SEQUENCE = ("E", "A")
"""``--quick``: rest → E, then the single movement E→A."""


def prepare_output(out: str) -> None:
    """Create the output folders and check they can be written.

    Raises:
        OSError: With a message naming the folder and the reason.
    """
    try:
        for sub in ("", "data", "figures", "animations"):
            os.makedirs(os.path.join(out, sub), exist_ok=True)
        probe = os.path.join(out, ".write-test")
        with open(probe, "w", encoding="utf-8") as f:
            f.write("ok")
        os.remove(probe)
    except OSError as exc:
        raise OSError(f"cannot write results to {out!r}: {exc.strerror or exc}") from exc


def run_experiment(out: str, settings: Settings | None = None, scenario: Scenario | None = None,
                   quick: bool = False, runs: list[RunSpec] | None = None,
                   figures: bool = True, animations: bool = True, show_progress: bool = True,
                   command: str = "", settings_source: str = "") -> Experiment:
    """Run every scheme and case, write data, figures, animations and the report.

    Args:
        out: Output folder (created; must be writable, see :func:`prepare_output`).
        settings: Filters, gains and timing; the ``paper`` settings
            (:func:`~hqp_benchmarks.paper.runs.load_settings`) if None.
        scenario: The scene; :class:`Scenario` defaults if None.
        quick: Only the movement E→A (after rest → E), for smoke tests.
        runs: The runs; :func:`default_runs` if None.
        figures: Write the PNG figures.
        animations: Write the meshcat HTML animations.
        show_progress: Draw a progress bar on stderr.
        command: The command line, for the report.
        settings_source: Where the settings came from (a name such as
            ``"paper"`` or a file), for the report; empty means ``"paper"``.

    Returns:
        The :class:`Experiment`; ``report.md`` has been written into ``out``.

    Raises:
        OSError: The output folder cannot be written.
    """
    start = time.perf_counter()
    if not settings_source:
        settings_source = "paper" if settings is None else "a Settings object passed in"
    settings = settings or load_settings("paper")
    scenario = scenario or Scenario()
    prepare_output(out)
    robot = hqp.human.manikin(stature=1.75)
    q_rest = hqp.human.rest_configuration(robot)
    sequence = QUICK_SEQUENCE if quick else scenario.sequence
    exp = Experiment(out=out, mode="quick" if quick else "paper", settings=settings,
                     scenario=scenario, sequence=tuple(sequence), robot=robot, q_rest=q_rest,
                     command=command, settings_source=settings_source)
    specs = runs if runs is not None else default_runs(settings)
    bar = tqdm(total=len(specs) + 1, desc="hqp-bench", unit="run", disable=not show_progress,
               postfix="reachability")
    exp.reach = check_reachability(robot, scenario, q_rest)
    try:
        require_reachable(exp.reach)
    except UnreachablePlacement as exc:
        exp.reach_error = str(exc)
        exp.problems.append(f"unreachable placement: {exc}")
    for spec in specs:
        bar.update(1)
        bar.set_postfix_str(spec.label)  # the run now running
        exp.results.append(_run(exp, spec))
    bar.update(1)
    bar.set_postfix_str("writing outputs")
    bar.close()
    _save_data(exp)
    if figures:
        from .figures import write_figures

        _guard(exp, "figures", lambda: write_figures(exp))
    if animations:
        from .figures import write_animations

        _guard(exp, "animations", lambda: write_animations(exp))
    _guard(exp, "settings.json", lambda: Path(out, "settings.json").write_text(
        settings.to_json() + "\n", encoding="utf-8"))
    exp.elapsed = time.perf_counter() - start
    from .report import render

    _guard(exp, "report.md", lambda: Path(out, "report.md").write_text(render(exp),
                                                                        encoding="utf-8"))
    return exp


def _run(exp: Experiment, spec: RunSpec) -> RunResult:
    t0 = time.perf_counter()
    seq = exp.sequence if exp.mode == "quick" else None
    try:
        rec = run_one(spec, exp.robot, exp.q_rest, exp.scenario, exp.settings, sequence=seq)
    except RunUnavailable as exc:
        return RunResult(spec, "unavailable", error=str(exc), seconds=time.perf_counter() - t0)
    except SimulationError as exc:
        return RunResult(spec, "failed", recording=exc.recording,
                         error=f"{type(exc.cause).__name__}: {exc.cause}", movement=exc.movement,
                         row=exc.step, seconds=time.perf_counter() - t0)
    except hqp.errors.HqpError as exc:  # building the scheme or the tasks failed
        return RunResult(spec, "failed", error=f"{type(exc).__name__}: {exc}",
                         seconds=time.perf_counter() - t0)
    except Exception as exc:  # a bug: keep the other runs, say so loudly
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return RunResult(spec, "failed", error=f"unexpected {tb}",
                         seconds=time.perf_counter() - t0)
    return RunResult(spec, "ok", recording=rec, seconds=time.perf_counter() - t0)


def _save_data(exp: Experiment) -> None:
    for r in exp.results:
        if r.recording is None:
            continue
        name = r.spec.label + (".partial" if r.status != "ok" else "") + ".npz"
        path = os.path.join(exp.out, "data", name)
        try:
            r.recording.save(path)
            r.data_file = os.path.join("data", name)
        except OSError as exc:
            exp.problems.append(f"could not write {path}: {exc}")


def _guard(exp: Experiment, what: str, fn) -> None:
    """Run an output step; record (not raise) what goes wrong."""
    try:
        fn()
    except ImportError as exc:
        exp.problems.append(f"{what} skipped: {exc}")
    except OSError as exc:
        exp.problems.append(f"could not write {what}: {exc}")
    except Exception as exc:  # a plotting bug must not lose the data and report
        exp.problems.append(f"{what} failed: {type(exc).__name__}: {exc}")


__all__ = ["Experiment", "RunResult", "prepare_output", "run_experiment"]
