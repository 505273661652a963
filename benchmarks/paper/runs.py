"""The runs of the experiment: settings, priority orders, schemes, one simulation each.

A run is a scheme (``stack``, ``hqp``, ``global`` or ``placo``) and, for the
prioritised ones, one of the paper's four priority orders (Tables II-III).
:func:`run_one` builds the tasks, the stack and the scheme, and simulates the
sequence (7) from the rest posture: a first movement from the rest hand pose to
E, then E→B→...→F.

Null space: the analytic schemes get a posture attraction to the rest posture
in the null space of every task (``null_space=PostureAttraction``, the paper's
``P z`` term of eq. 4); ``hqp`` and ``placo`` get the same attraction as a
posture task at the lowest level. It changes neither LI/DI of exactly-met
tasks nor the singular values of the three task levels; it keeps the
redundant joints from drifting over the sequence.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

import hqp
import hqp.human
import hqp.plugins
from hqp.human.simulate import Movement, Recording, reach_sequence, simulate

from . import published
from .scenario import Scenario, Tasks, make_tasks, rest_pose


class RunUnavailable(hqp.errors.HqpError):
    """A scheme cannot be built here (e.g. the placo scheme is not installed)."""


@dataclass(frozen=True)
class FilterSetting:
    """One level's singular-value filter (see :class:`hqp.Filter`).

    Attributes:
        threshold: ε, in the level's singular-value units.
        max_damping: λ_max.
        profile: ``"continuous"`` (Chiaverini) or ``"step"``.
    """

    threshold: float = 0.0
    max_damping: float = 0.0
    profile: str = "continuous"

    def __post_init__(self):
        # refused where the settings are read, not at the first run that builds the filter
        known = hqp.plugins.available("filter_profile")
        if self.profile not in known:
            raise hqp.errors.InvalidInputError(
                f"filter profile {self.profile!r} in the settings is not registered; "
                f"registered: {', '.join(known)}")

    def build(self) -> hqp.Filter | None:
        """The :class:`hqp.Filter`, or None for no filtering."""
        if self.threshold <= 0.0 or self.max_damping <= 0.0:
            return None
        return hqp.Filter(self.threshold, self.max_damping, self.profile)

    def describe(self) -> str:
        """``ε = …, λ_max = …`` or ``none``."""
        if self.build() is None:
            return "none"
        return f"ε = {self.threshold:.3g}, λ_max = {self.max_damping:.3g} ({self.profile})"


@dataclass(frozen=True)
class Settings:
    """Everything a run depends on besides the scheme and the order.

    The defaults are the ``paper`` settings (``benchmarks/settings/paper.json``,
    :func:`load_settings`): the filters fitted to the paper's simulated Tables
    II-III (``python -m hqp_benchmarks calibrate --target paper``, see
    ``benchmarks/results/calibration_paper.md``), with thresholds that leave σ1
    of each filtered level undamped in most steps. The fit toward the captured
    LI/DI is ``load_settings("capture")``. The global scheme's one filter uses
    the translation values. The paper's own thresholds are not published.

    Attributes:
        translation: Filter of the translation level (singular values in m/rad).
        orientation: Filter of the orientation level (rad/rad).
        gaze: Filter of the gaze level.
        global_filter: The single filter of the ``global`` scheme.
        limit_gain: ``hqp`` joint-limit gain k_lim in (0, 1].
        posture_gain: Gain of the posture attraction to the rest posture in
            the null space (0 disables it).
        steps_per_cm: Duration of a movement per cm of straight line (Table VII: 1).
        time_law: ``"minimum_jerk"`` or ``"linear"``.
        gaze_lead: Fraction of each movement over which the gaze moves to the
            next target.
        first_steps: Steps of the first movement, rest → E (Table VII: E→B
            starts at step 20); None for steps-per-cm of its distance.
        settle_tolerance: End of a settle phase: every task error below this [m, rad].
        settle_max_steps: Cap on each settle phase.
        dt: Time per step [s] (labels only).
        metric: ``None`` (identity) or ``"inertia"``.
        placo_case: Priority order handed to placo.
    """

    translation: FilterSetting = field(default_factory=lambda: FilterSetting(0.35, 1.62))
    orientation: FilterSetting = field(
        default_factory=lambda: FilterSetting(1.5090772702449535, 1.35))
    gaze: FilterSetting = field(default_factory=FilterSetting)
    global_filter: FilterSetting = field(default_factory=lambda: FilterSetting(0.35, 1.62))
    limit_gain: float = 0.5
    posture_gain: float = 0.05
    steps_per_cm: float = 1.0
    time_law: str = "minimum_jerk"
    gaze_lead: float = 0.4
    first_steps: int | None = 19
    settle_tolerance: float = 1e-3
    settle_max_steps: int = 10
    dt: float = 0.01
    metric: str | None = None
    placo_case: int = 2

    def replace(self, **changes: Any) -> Settings:
        """A copy with some fields changed (filters may be given as dicts)."""
        for key in ("translation", "orientation", "gaze", "global_filter"):
            if isinstance(changes.get(key), dict):
                changes[key] = FilterSetting(**changes[key])
        return dataclasses.replace(self, **changes)

    def to_json(self) -> str:
        """The settings as JSON (see :meth:`from_json`)."""
        return json.dumps(asdict(self), indent=2)

    @classmethod
    def from_json(cls, text: str) -> Settings:
        """Settings from JSON; missing fields keep their defaults.

        Raises:
            hqp.errors.InvalidInputError: Unknown fields or bad JSON.
        """
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise hqp.errors.InvalidInputError(f"settings are not valid JSON: {exc}") from exc
        if isinstance(data, dict) and isinstance(data.get("settings"), dict):
            data = data["settings"]  # a calibration.json
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise hqp.errors.InvalidInputError(
                f"unknown settings {unknown}; known: {sorted(known)}")
        return cls().replace(**data)


#: Folder of the named settings files shipped with the package (``paper.json``, ...).
SETTINGS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                            "settings")


def settings_names() -> list[str]:
    """Names of the settings files shipped in :data:`SETTINGS_DIR` (``["capture", "paper"]``)."""
    try:
        files = os.listdir(SETTINGS_DIR)
    except OSError:
        return []
    return sorted(f[:-5] for f in files if f.endswith(".json"))


def load_settings(name_or_path: str | os.PathLike | None = None) -> Settings:
    """Settings by name (``"paper"``, ``"capture"``) or from a JSON file.

    ``"paper"`` holds the filters fitted to the paper's simulated Tables II-III
    (``calibrate --target paper``); ``"capture"`` those fitted to the captured
    LI/DI (``calibrate --target capture``). A path may be a ``settings.json``
    or a ``calibration*.json`` written by the benchmark.

    Args:
        name_or_path: A name of :func:`settings_names`, a path to a JSON file,
            or None for ``"paper"``.

    Returns:
        The settings; fields missing from the file keep their defaults.

    Raises:
        hqp.errors.InvalidInputError: Neither a known name nor a readable file, or
            the file's content is not valid settings.
    """
    text = "paper" if name_or_path is None else os.fspath(name_or_path)
    named = os.path.join(SETTINGS_DIR, f"{text}.json")
    path = named if (os.sep not in text and not text.endswith(".json")
                     and os.path.isfile(named)) else text
    try:
        with open(path, encoding="utf-8") as f:
            content = f.read()
    except OSError as exc:
        raise hqp.errors.InvalidInputError(
            f"settings {text!r}: not a settings name ({', '.join(settings_names()) or 'none'}) "
            f"and not a readable file ({exc.strerror or exc}); give one of those names or the "
            "path to a settings.json / calibration.json") from exc
    return Settings.from_json(content)


@dataclass(frozen=True)
class RunSpec:
    """One run: a scheme and (for prioritised schemes) a case of Tables II-III."""

    scheme: str
    case: int | None = None

    @property
    def label(self) -> str:
        """``"stack-2"``, ``"global"``, ..."""
        return self.scheme if self.case is None else f"{self.scheme}-{self.case}"

    @property
    def title(self) -> str:
        """Human-readable name with the order, e.g. ``"stack case 2 (G/T/O)"``."""
        if self.case is None:
            return self.scheme
        return f"{self.scheme} case {self.case} ({order_code(self.case)})"


def order_code(case: int) -> str:
    """``"T/G/O"`` for case 1, and so on."""
    return "/".join(name[0].upper() for name in published.CASES[case])


def default_runs(settings: Settings | None = None) -> list[RunSpec]:
    """The runs of the report: stack and hqp for cases 1-4, one global, one placo."""
    settings = settings or Settings()
    runs = [RunSpec(s, c) for s in ("stack", "hqp") for c in published.CASES]
    return runs + [RunSpec("global"), RunSpec("placo", settings.placo_case)]


def level_filters(settings: Settings) -> dict[str, hqp.Filter | None]:
    """Task name → the filter of its level."""
    return {"translation": settings.translation.build(),
            "orientation": settings.orientation.build(),
            "gaze": settings.gaze.build()}


def build_scheme(spec: RunSpec, robot: hqp.Robot, tasks: Tasks, settings: Settings,
                 q_rest: np.ndarray, dt: float | None = None):
    """The scheme of a run, with its stack of the three tasks.

    Args:
        spec: The scheme and priority case.
        robot: The manikin.
        tasks: The three tasks.
        settings: Filters, gains.
        q_rest: The posture reference of the null space / posture level.
        dt: Time step [s] of the simulation, or None: with it the joint
            speed limits (the URDF's) bound every step of ``hqp`` and
            ``placo``; ``stack`` and ``global`` report their excess
            (:meth:`hqp.Scheme.set_step_limits`).

    Raises:
        RunUnavailable: The scheme is not installed or cannot be built.
        hqp.errors.HqpError: A bad option.
    """
    filters = level_filters(settings)
    case = spec.case if spec.case is not None else 1
    levels = [hqp.Level([tasks.by_name(n)], filter=filters[n], name=n)
              for n in published.CASES[case]]
    W = settings.metric
    posture_on = settings.posture_gain > 0
    if spec.scheme in ("stack", "global"):
        null = hqp.PostureAttraction(q_rest, settings.posture_gain) if posture_on else None
        kwargs: dict[str, Any] = {"W": W, "null_space": null}
        if spec.scheme == "global":
            kwargs["filter"] = settings.global_filter.build()
        scheme = hqp.make_scheme(spec.scheme, robot, hqp.Stack(levels), **kwargs)
        if dt is not None:
            scheme.set_step_limits(limit_gain=settings.limit_gain, dt=dt)
        return scheme
    if posture_on:
        posture = hqp.make_task("posture", target=q_rest, gain=settings.posture_gain,
                                label="posture")
        levels.append(hqp.Level([posture], name="posture"))
    if spec.scheme == "hqp":
        return hqp.make_scheme("hqp", robot, hqp.Stack(levels), W=W,
                               limit_gain=settings.limit_gain, dt=dt)
    try:
        return hqp.make_scheme(spec.scheme, robot, hqp.Stack(levels),
                               **({} if dt is None else {"dt": dt}))
    except (hqp.errors.SchemeNotFound, hqp.errors.PluginError, hqp.errors.UnsupportedTaskError,
            hqp.errors.MissingDependencyError) as exc:
        raise RunUnavailable(f"scheme {spec.scheme!r} is unavailable: {exc}") from exc


def movements(robot: hqp.Robot, q_rest: np.ndarray, scenario: Scenario, tasks: Tasks,
              settings: Settings, sequence: tuple[str, ...] | None = None) -> list[Movement]:
    """Rest → first point, then the sequence, as reach movements."""
    start, look = rest_pose(robot, q_rest, scenario)
    names = sequence if sequence is not None else scenario.sequence
    return reach_sequence(start, [scenario.waypoint(n) for n in names],
                          translation=tasks.translation, orientation=tasks.orientation,
                          gaze=tasks.gaze, gaze_from=look, steps_per_cm=settings.steps_per_cm,
                          time_law=settings.time_law, gaze_lead=settings.gaze_lead,
                          first_steps=settings.first_steps)


def run_one(spec: RunSpec, robot: hqp.Robot, q_rest: np.ndarray, scenario: Scenario,
            settings: Settings, sequence: tuple[str, ...] | None = None) -> Recording:
    """Simulate one run of the experiment.

    Args:
        spec: The scheme and case.
        robot: The manikin.
        q_rest: The rest posture (start of the run, posture reference).
        scenario: The scene.
        settings: Filters, gains, timing.
        sequence: The points to visit (default the scenario's sequence (7)).

    Returns:
        The recording; ``meta`` names the run, the order and the settings.

    Raises:
        RunUnavailable: The scheme cannot be built here.
        hqp.human.simulate.SimulationError: The scheme failed mid-run (holds the
            partial recording).
    """
    tasks = make_tasks(scenario)
    scheme = build_scheme(spec, robot, tasks, settings, q_rest)
    moves = movements(robot, q_rest, scenario, tasks, settings, sequence)
    meta = {"run": spec.label, "title": spec.title, "case": spec.case,
            "order": list(published.CASES[spec.case]) if spec.case else None,
            "settings": asdict(settings), "scenario": scenario.describe()}
    return simulate(robot, scheme, moves, q_rest, dt=settings.dt,
                    settle_tolerance=settings.settle_tolerance,
                    settle_max_steps=settings.settle_max_steps, tcp=tasks.translation,
                    hand=tasks.orientation, gaze=tasks.gaze,
                    global_tasks=[tasks.translation, tasks.orientation, tasks.gaze], meta=meta)
