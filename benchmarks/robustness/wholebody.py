"""Whole-body robustness: standing floating-base robots under the hqp scheme, checked in pinocchio.

Each robot of :data:`ROBOTS` stands in its SRDF's ``half_sitting`` posture with the
README's stack (:func:`stack`: feet, support and self-collision | hand | gaze | posture,
public API only) and reaches near and out-of-reach targets at the scheme's defaults and
with ``max_joint_step`` 0.1 and 0.02 rad; then the same without ``self_collision``
(robot ``"<name> w/o self_collision"``: every task then in the fused native step).
After every step, :class:`Checker` measures with pinocchio alone the feet's drift,
the support and clearance slacks and the joint-limit excess (:func:`markdown` says
how). Only ``scheme.step`` is timed; the benchmark adds no projection or correction of
its own, and asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd
import pinocchio as pin
from scipy.spatial import ConvexHull

import hqp

from ..common.robots import WHOLE_BODY as ROBOTS
from ..common.robots import WholeBodyRobot, srdf_geometry
from ..common.robots import load_standing as load
from ..common.tables import markdown as markdown_table
from ..common.tables import write_csv as write_frame

MIN_DISTANCE = 0.01
"""Clearance of every watched collision pair [m]."""
ACTIVATION = 0.05
"""Pairs closer than this get a self-collision row [m]."""
STEP_LIMITS = (None, 0.1, 0.02)
"""``max_joint_step`` of the runs [rad]; None: the scheme's default."""
GOAL = {"foot_m": 1e-6, "foot_rad": 1e-6, "bound": -1e-6, "limit": 0.0, "p99_ms": 10.0,
        "p999_ms": 10.0}
"""What the defaults should reach: feet drift, support and clearance slack, limit excess,
p99 and p99.9 step time (wall clock)."""
WITHOUT_COLLISION = " w/o self_collision"
"""Suffix of the robot name of the runs whose stack has no ``self_collision`` (their
clearance is measured, not a goal)."""
FULL = {"steps": 100, "near": 6, "far": 4}
"""Steps per episode and targets per robot of the full run."""
QUICK = {"steps": 10, "near": 1, "far": 1}
"""The same for ``--quick``."""
NEAR_BOX = (np.array([0.05, -0.25, -0.3]), np.array([0.2, 0.0, 0.05]))
"""Near hand targets: offsets [m] from the hand's start, uniform in this world box."""
FAR_OFFSETS = (np.array([0.3, -1.2, -0.5]), np.array([1.2, 0.0, 0.2]),
               np.array([-0.2, -1.0, 0.6]), np.array([0.8, -0.8, -0.9]))
"""Out-of-reach hand targets: offsets [m] from the hand's start."""


@dataclass
class Episode:
    """One reach: what the checks measured after each step."""

    robot: str
    limit: float | None
    kind: str
    steps: int = 0
    foot_m: float = 0.0
    foot_rad: float = 0.0
    support: float = np.inf
    clearance: float = np.inf
    limit_excess: float = 0.0
    hand_start: float = 0.0
    hand_end: float = 0.0
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    statuses: Counter = field(default_factory=Counter)
    start_support: float = 0.0
    start_clearance: float = 0.0


class Checker:
    """Independent checks of level 1 in pinocchio (fresh data, no hqp)."""

    def __init__(self, robot: hqp.Robot, spec: WholeBodyRobot, srdf: str, q0: np.ndarray):
        self.robot, self.spec = robot, spec
        model = robot.model
        self.data = model.createData()
        pin.framesForwardKinematics(model, self.data, q0)
        self.feet = [model.getFrameId(f) for f in spec.feet]
        self.start = [pin.SE3(self.data.oMf[f]) for f in self.feet]
        corners = np.array([self.data.oMf[f].act(np.array(c)) for f in self.feet
                            for c in spec.sole])[:, :2]
        hull = ConvexHull(corners)
        self.polygon = corners[hull.vertices]  # counter-clockwise
        geom = srdf_geometry(robot, srdf)
        self.geom, self.gdata = geom, pin.GeometryData(geom)
        # Pairs already closer than the clearance at the start (hulls of neighbouring
        # links that overlap in half-sitting): the stack excludes them, so does the check.
        pin.computeDistances(model, model.createData(), geom, self.gdata, q0)
        objects = geom.geometryObjects
        self.excluded = [(objects[p.first].name, objects[p.second].name)
                         for p, r in zip(geom.collisionPairs, self.gdata.distanceResults,
                                         strict=True) if r.min_distance < MIN_DISTANCE]
        for k in reversed(range(len(geom.collisionPairs))):
            if self.gdata.distanceResults[k].min_distance < MIN_DISTANCE:
                geom.removeCollisionPair(geom.collisionPairs[k])
        self.gdata = pin.GeometryData(geom)
        self.pairs = len(geom.collisionPairs)

    def feet_drift(self, q: np.ndarray) -> tuple[float, float]:
        """Largest foot position drift [m] and rotation angle [rad] from the start."""
        pin.framesForwardKinematics(self.robot.model, self.data, q)
        m = r = 0.0
        for f, T0 in zip(self.feet, self.start, strict=True):
            T = self.data.oMf[f]
            m = max(m, float(np.linalg.norm(T.translation - T0.translation)))
            r = max(r, float(np.linalg.norm(pin.log3(T0.rotation.T @ T.rotation))))
        return m, r

    def support(self, q: np.ndarray) -> float:
        """CoM ground projection's smallest distance to a polygon edge less the margin [m].

        ≥ 0: the constraint holds.
        """
        c = pin.centerOfMass(self.robot.model, self.robot.model.createData(), q)[:2]
        worst = np.inf
        for a, b in zip(self.polygon, np.roll(self.polygon, -1, axis=0), strict=True):
            t = (b - a) / np.linalg.norm(b - a)
            worst = min(worst, t[0] * (c[1] - a[1]) - t[1] * (c[0] - a[0]))
        return float(worst) - self.spec.margin

    def clearance(self, q: np.ndarray) -> float:
        """Smallest signed distance [m] of the SRDF pairs less the clearance."""
        pin.computeDistances(self.robot.model, self.robot.model.createData(), self.geom,
                             self.gdata, q)
        return float(min(r.min_distance for r in self.gdata.distanceResults)) - MIN_DISTANCE


def stack(robot: hqp.Robot, spec: WholeBodyRobot, srdf: str, q0: np.ndarray,
          target: np.ndarray, kind: str, exclude: Sequence[tuple[str, str]] = (),
          collision: bool = True) -> tuple[hqp.Stack, hqp.Task]:
    """The four levels (module doc) and the hand task, for a hand target (3,) [m].

    ``exclude``: geometry-name pairs the self-collision task does not watch;
    ``collision``: False leaves the self-collision task out.
    """
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q0, f), label=f)
            for f in spec.feet]
    support = hqp.make_task("com_support", list(spec.feet), np.array(spec.sole),
                            margin=spec.margin, q=q0)
    clearance = hqp.make_task("self_collision", min_distance=MIN_DISTANCE,
                              activation=ACTIVATION, srdf=srdf, exclude=exclude)
    if kind == "near":
        pose = pin.SE3(robot.frame_pose(q0, spec.hand))
        pose.translation = target
        hand = hqp.make_task("frame", spec.hand, target=pose, gain=0.5, label="hand")
    else:
        hand = hqp.make_task("translation", spec.hand, target=target, gain=0.5, label="hand")
    gaze = hqp.make_task("gaze", spec.head, target=target, gain=0.5, label="gaze")
    posture = hqp.make_task("posture", target=q0, gain=0.1)
    first = feet + [support, clearance] if collision else feet + [support]
    return hqp.Stack([first, [hand], [gaze], [posture]]), hand


def episode(robot: hqp.Robot, spec: WholeBodyRobot, srdf: str, q0: np.ndarray,
            check: Checker, target: np.ndarray, kind: str, limit: float | None,
            steps: int, collision: bool = True) -> Episode:
    """One reach from ``q0``: ``steps`` steps of the hqp scheme, checked after each."""
    levels, hand = stack(robot, spec, srdf, q0, target, kind, check.excluded, collision)
    options = {} if limit is None else {"max_joint_step": limit}
    scheme = hqp.make_scheme("hqp", robot, levels, **options)
    name = spec.name if collision else spec.name + WITHOUT_COLLISION
    out = Episode(name, limit, kind, start_support=check.support(q0),
                  start_clearance=check.clearance(q0))
    robot.update(q0)
    out.hand_start = out.hand_end = float(np.linalg.norm(hand.compute(robot).error[:3]))
    q = q0.copy()
    for _ in range(steps):
        start, cpu = time.perf_counter(), time.thread_time()
        try:
            res = scheme.step(q)
        except hqp.errors.HqpError as exc:
            out.statuses[type(exc).__name__] += 1
            break
        out.times.append(time.perf_counter() - start)
        out.cpu.append(time.thread_time() - cpu)
        out.statuses[res.status] += 1
        q = robot.integrate(q, res.dq)
        out.steps += 1
        m, r = check.feet_drift(q)
        out.foot_m, out.foot_rad = max(out.foot_m, m), max(out.foot_rad, r)
        out.support = min(out.support, check.support(q))
        out.clearance = min(out.clearance, check.clearance(q))
        out.limit_excess = max(out.limit_excess, float(robot.limit_violation(q).max()))
    robot.update(q)
    out.hand_end = float(np.linalg.norm(hand.compute(robot).error[:3]))
    return out


def targets(robot: hqp.Robot, spec: WholeBodyRobot, q0: np.ndarray, near: int, far: int,
            rng: np.random.Generator) -> list[tuple[str, np.ndarray]]:
    """Seeded hand targets (kind, position (3,) [m]): ``near`` near ones, ``far`` out of reach."""
    start = robot.frame_pose(q0, spec.hand).translation
    out = [("near", start + rng.uniform(*NEAR_BOX)) for _ in range(near)]
    out += [("far", start + FAR_OFFSETS[k % len(FAR_OFFSETS)]) for k in range(far)]
    return out


def run(names: Sequence[str] = tuple(ROBOTS), *, steps: int, near: int, far: int,
        seed: int = 0, progress: bool = False
        ) -> tuple[list[Episode], dict[str, tuple[int, int]]]:
    """Every robot's targets at every step limit of :data:`STEP_LIMITS`.

    Returns:
        The episodes, and per robot the watched and excluded pair counts.
    """
    episodes, pairs = [], {}
    for name in names:
        spec = ROBOTS[name]
        loaded = load(spec)
        if loaded is None:
            if progress:
                print(f"wholebody: {name} skipped (example-robot-data lacks it)", file=sys.stderr)
            continue
        robot, q0, srdf = loaded
        check = Checker(robot, spec, srdf, q0)
        pairs[name] = (check.pairs, len(check.excluded))
        rng = np.random.default_rng(seed)
        reaches = targets(robot, spec, q0, near, far, rng)
        for collision in (True, False):
            for kind, target in reaches:
                for limit in STEP_LIMITS:
                    episodes.append(episode(robot, spec, srdf, q0, check, target, kind, limit,
                                            steps, collision))
                    if progress:
                        e = episodes[-1]
                        print(f"wholebody: {e.robot} {kind} max_joint_step={limit}: {e.steps} "
                              f"steps, feet {e.foot_m:.1e} m, support {e.support:+.1e}, "
                              f"clearance {e.clearance:+.1e}, p50 {_ms(e.times, 50):.2f} ms",
                              file=sys.stderr)
    return episodes, pairs


def _ms(times: Sequence[float], percentile: float) -> float:
    return float(np.percentile(times, percentile) * 1e3) if len(times) else float("nan")


def _times(percentile: float, column: str = "times"):
    """A reduction of a group: ``percentile`` of its episodes' step times [ms]."""
    return column, lambda s: _ms([t for e in s for t in e], percentile)


SUMMARY = {
    "episodes": ("steps", "size"), "steps": ("steps", "sum"), "foot_m": ("foot_m", "max"),
    "foot_rad": ("foot_rad", "max"), "support": ("support", "min"),
    "clearance": ("clearance", "min"), "start_support": ("start_support", "min"),
    "start_clearance": ("start_clearance", "min"), "limit_excess": ("limit_excess", "max"),
    "p50_ms": _times(50), "p99_ms": _times(99), "p999_ms": _times(99.9),
    "max_ms": ("times", lambda s: 1e3 * max((t for e in s for t in e), default=np.nan)),
    "cpu_p50_ms": _times(50, "cpu"), "cpu_p99_ms": _times(99, "cpu"),
    "cpu_p999_ms": _times(99.9, "cpu"),
    "cpu_max_ms": ("cpu", lambda s: 1e3 * max((t for e in s for t in e), default=np.nan)),
    "near_end_cm": ("near_end", lambda s: 100 * s.max()),
    "far_end_cm": ("far_end", lambda s: 100 * s.min()),
    "statuses": ("statuses", lambda s: ", ".join(
        f"{k} {v}" for k, v in sorted(sum(s, Counter()).items()))),
}
"""Summary column -> (episode column, reduction over a robot's episodes at one step limit)."""


def summarize(episodes: Sequence[Episode]) -> pd.DataFrame:
    """Per robot and step limit: the worst of each check, step-time percentiles, statuses.

    Returns:
        One row per robot and step limit (``limit``: ``"default"`` or the value), the
        columns of :data:`SUMMARY` and ``goal`` (:func:`goal` at the defaults, else "—").
    """
    frame = pd.DataFrame([{**vars(e), "limit": "default" if e.limit is None else f"{e.limit:g}"}
                          for e in episodes], columns=[f.name for f in fields(Episode)]).assign(
        near_end=lambda d: d.hand_end.where(d.kind == "near"),
        far_end=lambda d: d.hand_end.where(d.kind == "far"))
    rows = frame.groupby(["robot", "limit"], sort=False).agg(**SUMMARY).reset_index()
    rows["goal"] = [goal(r) if r.limit == "default" and not r.robot.endswith(WITHOUT_COLLISION)
                    else "—" for r in rows.itertuples()]
    return rows


def goal(row) -> str:
    """Which of :data:`GOAL` a default-settings row misses ("met" when none)."""
    missed = [name for name, ok in (
        ("feet m", row.foot_m <= GOAL["foot_m"]), ("feet rad", row.foot_rad <= GOAL["foot_rad"]),
        ("support", row.support >= GOAL["bound"]), ("clearance", row.clearance >= GOAL["bound"]),
        ("limits", row.limit_excess <= GOAL["limit"]), ("p99", row.p99_ms <= GOAL["p99_ms"]),
        ("p99.9", row.p999_ms <= GOAL["p999_ms"]))
        if not ok]
    return "met" if not missed else "missed: " + ", ".join(missed)


HEADER = ["robot", "max_joint_step", "episodes", "steps", "feet drift m", "feet drift rad",
          "support slack m", "clearance slack m", "limit excess", "p50 ms", "p99 ms", "p99.9 ms",
          "max ms", "CPU p50 ms", "CPU p99 ms", "CPU p99.9 ms", "CPU max ms",
          "near: worst hand error cm", "far: best hand error cm", "statuses", "goal"]
FORMATS = ["{}", "{}", "{}", "{}", "{:.1e}", "{:.1e}", "{:+.1e}", "{:+.1e}", "{:.1e}",
           "{:.2f}", "{:.2f}", "{:.2f}", "{:.2f}", "{:.2f}", "{:.2f}", "{:.2f}", "{:.2f}",
           "{:.2f}", "{:.1f}", "{}", "{}"]
"""The cells of :data:`HEADER`, from the columns of :func:`summarize` in that order."""


def cells(rows: pd.DataFrame) -> pd.DataFrame:
    """The report's table (:data:`HEADER`) of :func:`summarize`'s rows."""
    columns = ["robot", "limit", *SUMMARY]
    columns.remove("start_support")
    columns.remove("start_clearance")
    return pd.DataFrame({h: rows[c].map(f.format) for h, c, f in
                         zip(HEADER, [*columns, "goal"], FORMATS, strict=True)})


def markdown(rows: pd.DataFrame, steps: int,
             pairs: dict[str, tuple[int, int]] | None = None) -> list[str]:
    """The report section (markdown lines)."""
    lines = ["## Whole body: standing floating-base robots", "",
             "Each robot (free-flyer, convex-hull collision geometry) stands in `half_sitting`: "
             "level 1 both feet (`frame`) + `com_support` + `self_collision` (every SRDF pair, "
             f"{MIN_DISTANCE:g} m clearance, rows within {ACTIVATION:g} m), level 2 the hand "
             "(`frame` toward a near target, `translation` toward one out of reach), level 3 "
             f"`gaze` on the target, level 4 `posture`; {steps} steps per episode, at the "
             "scheme's defaults and with `max_joint_step` 0.1 and 0.02 rad. Checked after "
             "every step in pinocchio, independently of hqp: the feet's drift from their "
             "start poses, the CoM's slack to the support polygon less the margin, the "
             "smallest SRDF pair distance less the clearance (`pin.computeDistances`), the "
             "joint-limit excess. Slack < 0 is a violation. Only `scheme.step` is timed "
             "(wall clock, and the thread's CPU time: the machine is shared; percentiles "
             "over every step of a row's episodes). Pairs already "
             "closer than the clearance in `half_sitting` are excluded (`exclude=`) from the "
             "task and the check. The "
             "goal at the defaults: feet within 1e-6 m and 1e-6 rad, slacks ≥ −1e-6 m, no "
             "limit excess, wall-clock p99 and p99.9 ≤ 10 ms. Rows \"<robot>" + WITHOUT_COLLISION
             + "\": the same "
             "reaches without the `self_collision` task (every task then in the fused native "
             "step; clearance measured, not a goal).", "", *markdown_table(cells(rows))]
    starts = {r.robot: (r.start_support, r.start_clearance) for r in rows.itertuples()
              if not r.robot.endswith(WITHOUT_COLLISION)}
    lines += ["", "Start slacks (support, clearance) [m]: " + "; ".join(
        f"{k} {s:+.3f}, {c:+.3f}" for k, (s, c) in starts.items()) + "."]
    if pairs:
        lines += ["Watched pairs (excluded as overlapping at the start): " + "; ".join(
            f"{k} {n} ({x})" for k, (n, x) in pairs.items()) + "."]
    return lines


def write_csv(path: Path, rows: pd.DataFrame) -> None:
    """One line per robot and step limit."""
    write_frame(cells(rows), path)


def main(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``robustness --wholebody-only``: the section alone, into ``robustness_wholebody.md``.

    Args:
        args: The ``robustness`` options (``quick``, ``seed``, ``quiet``, ``out``).
        argv: The command's arguments, for the command line in the file.
    """
    t0 = time.perf_counter()
    folder = Path(args.out)
    lines = section(quick=args.quick, seed=args.seed, progress=not args.quiet, out=folder)
    command = "python -m hqp_benchmarks robustness --wholebody-only " + " ".join(
        a for a in argv if a != "--wholebody-only")
    text = ["# Whole-body robustness", "", f"Command: `{command.strip()}`; "
            f"{time.perf_counter() - t0:.0f} s.", "", *lines[2:], ""]
    (folder / "robustness_wholebody.md").write_text("\n".join(text), encoding="utf-8")
    print(f"hqp-bench robustness: whole body written to {folder / 'robustness_wholebody.md'}",
          file=sys.stderr)
    return 0


def section(*, quick: bool, seed: int, progress: bool, out: Path) -> list[str]:
    """Run the whole-body episodes and write ``robustness_wholebody.csv`` into ``out``.

    Returns:
        The report section (markdown lines).
    """
    settings = QUICK if quick else FULL
    episodes, pairs = run(steps=settings["steps"], near=settings["near"], far=settings["far"],
                          seed=seed, progress=progress)
    rows = summarize(episodes)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "robustness_wholebody.csv", rows)
    return markdown(rows, settings["steps"], pairs)
