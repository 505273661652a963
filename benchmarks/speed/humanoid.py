"""The standing-humanoid problem of the speed benchmark and its solvers' rows.

Talos (``talos_reduced.urdf``, free-flyer base, 38 velocity dof) from half-sitting, as
``examples/humanoid_reach.py``: feet held, the CoM inside the soles' support polygon,
self-collision over the SRDF's pairs (convex hulls), the right gripper tracking a target
that glides low and far to the right then circles, the head looking at it, a posture.
``hqp`` (four strict levels), ``pink`` (one weighted QP, its ``SelfCollisionBarrier``)
and ``placo`` (its ``KinematicsSolver`` with its own CoM-polygon and self-collision
constraints), each also without its collision rows; :func:`report_lines` writes what each
row holds and how. Only the step is timed; :class:`HumanoidChecks` checks the reached
configurations with pinocchio alone, every 5 steps, untimed.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

import hqp
from hqp.collision import convex_hulls
from hqp.robot import example_robot_urdf

from ..common import placo_driver
from ..common.pink_driver import PinkDriver, pink
from ..common.placo_driver import GAZE_POINT, SightPointGaze, placo
from ..common.placo_driver import REGULARIZATION as PLACO_REGULARIZATION
from ..common.robots import WHOLE_BODY, srdf_geometry
from ..common.tables import frame, table
from ..common.tables import write_csv as write_frame
from .look_at import LookAtTask
from .runners import PinkStep, PlacoStep, Runner, priority_weight
from .tables import fmt, ratio
from .timing import Case, Timing, measure

try:  # pink's barriers (pin-pink >= 3.1); the pink rows say "unavailable" without them
    from pink import barriers
except ImportError:  # pragma: no cover - depends on the environment
    barriers = None

TALOS = WHOLE_BODY["talos"]
"""Talos standing: its files, feet, soles, support margin, hand and head frames."""
FEET, HAND, HEAD, MARGIN = TALOS.feet, TALOS.hand, TALOS.head, TALOS.margin
SOLE = np.array(TALOS.sole)
"""Sole corners in each sole frame (4, 3) [m]."""
MIN_DISTANCE = 0.01
"""Clearance of every pair [m]."""
ACTIVATION = 0.05
"""hqp rows / placo trigger: pairs closer than this [m]."""
MAX_JOINT_STEP = 0.05
"""hqp's trust region [rad per step]."""
OFFSET = np.array([0.15, -0.35, -0.45])
"""Where the hand target glides to, from the gripper's half-sitting position [m]."""
RAMP = 60
"""Steps of the glide (smoothstep), inside the warm-up of a normal run."""
CIRCLE = (0.05, 100)
"""Radius [m] and period [steps] of the circle the target then follows (y-z plane)."""
PINK_PAIRS = 24
"""Closest pairs pink's barrier keeps rows for (of all it computes; hqp had 19–21 rows
closer than its 5 cm activation on this run)."""
PLACO_POSTURE = 1e-4
"""Weight of placo's joints (posture) task."""
STEPS, WARMUP = 300, 60
"""Timed and warm-up steps of this section (at most; fewer with ``--steps``/``--warmup``)."""

HQP = "hqp"
HQP_NO_COLLISION = "hqp, no self_collision"
HQP_PROJECTED = "hqp + feet projection"
PINK = "pink (daqp)"
PINK_NO_BARRIER = "pink (daqp), no barrier"
PLACO = "placo"
PLACO_NO_COLLISION = "placo, no self-collision"


@dataclass
class HumanoidProblem:
    """The standing-humanoid problem.

    Attributes:
        name: Case name.
        robot: Talos with a free-flyer and convex-hull collision geometry.
        q0: Half-sitting configuration (nq,).
        srdf: The SRDF path.
        urdf_path: The URDF path.
        feet: Foot frame -> its start pose.
        hands: Hand target poses per step (K,) of pin.SE3.
        gazes: Gaze target points per step (K, 3) [m]: from 1 m ahead of the eyes onto the
            hand target during the glide.
        polygon: Support polygon (4, 2) [m], counter-clockwise.
        geometry: Collision model with the SRDF-filtered pairs (the checks' pairs).
    """

    name: str
    robot: hqp.Robot
    q0: np.ndarray
    srdf: str
    urdf_path: str
    feet: dict[str, pin.SE3]
    hands: list[pin.SE3]
    gazes: np.ndarray
    polygon: np.ndarray
    geometry: pin.GeometryModel

    def rows(self, collision: bool = True) -> int:
        """Task rows at the start (hqp's count; self_collision's changes with the step)."""
        robot = self.robot
        task = hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION, srdf=self.srdf)
        task.bind(robot)
        robot.update(self.q0)
        return 12 + 4 + (task.dim if collision else 0) + 6 + 3 + robot.nv

    def pair_frames(self) -> list[tuple[str, str]]:
        """The checked pairs as (link, link) names (placo's pair file)."""
        frames = self.robot.model.frames
        objs = self.geometry.geometryObjects
        return [(frames[objs[p.first].parentFrame].name, frames[objs[p.second].parentFrame].name)
                for p in self.geometry.collisionPairs]


def load_robot(path: str) -> hqp.Robot:
    """Talos with a free-flyer and convex-hull collision geometry (``from_urdf``'s default).

    One per runner: ``Robot.copy`` would reload the meshes.
    """
    return hqp.Robot.from_urdf(path, floating_base=True)


def humanoid_problem(horizon: int) -> HumanoidProblem | None:
    """The problem with ``horizon`` target samples; None without example-robot-data."""
    path, srdf = example_robot_urdf(TALOS.urdf), example_robot_urdf(TALOS.srdf)
    if path is None or srdf is None:
        return None
    robot = load_robot(path)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    q0 = np.array(robot.model.referenceConfigurations["half_sitting"])
    feet = {f: pin.SE3(robot.frame_pose(q0, f)) for f in FEET}
    start = pin.SE3(robot.frame_pose(q0, HAND))
    k = np.arange(horizon)
    a = np.clip(k / RAMP, 0.0, 1.0)
    a = a * a * (3.0 - 2.0 * a)
    radius, period = CIRCLE
    th = 2.0 * np.pi * np.maximum(k - RAMP, 0) / period
    circle = radius * np.stack([np.zeros_like(th), np.sin(th), 1.0 - np.cos(th)], axis=1)
    points = start.translation + a[:, None] * OFFSET + circle
    hands = [pin.SE3(start.rotation, p) for p in points]
    eye = robot.frame_pose(q0, HEAD)
    ahead = eye.translation + eye.rotation[:, 0] + eye.rotation[:, 1:] @ [0.02, 0.02]
    gazes = (1.0 - a[:, None]) * ahead + a[:, None] * points
    support = hqp.make_task("com_support", list(FEET), SOLE, margin=MARGIN, q=q0)
    support.bind(robot)
    return HumanoidProblem("Talos standing (floating base)", robot, q0, srdf, path, feet,
                           hands, gazes, support.polygon, srdf_geometry(robot, srdf))


class HumanoidChecks:
    """The untimed checks of a configuration (pinocchio only, independent of the solvers)."""

    def __init__(self, problem: HumanoidProblem):
        self.problem = problem
        self.model = problem.robot.model
        self.data = self.model.createData()
        self.gdata = pin.GeometryData(problem.geometry)
        self.ids = {f: self.model.getFrameId(f) for f in (*FEET, HAND, HEAD)}

    def __call__(self, q: np.ndarray, k: int) -> tuple[float, ...]:
        """The checks of ``q`` against step ``k``'s targets.

        Returns:
            Hand position [mm], orientation [deg], gaze [deg], limit excess
            [deg], foot drift [mm or mrad], CoM margin less :data:`MARGIN`
            [mm], clearance less :data:`MIN_DISTANCE` [mm].
        """
        model, data, p = self.model, self.data, self.problem
        pin.framesForwardKinematics(model, data, q)
        hand, target, look = data.oMf[self.ids[HAND]], p.hands[k], p.gazes[k]
        pos = 1e3 * float(np.linalg.norm(hand.translation - target.translation))
        ori = float(np.degrees(np.linalg.norm(pin.log3(target.rotation.T @ hand.rotation))))
        eye = data.oMf[self.ids[HEAD]]
        d = look - eye.translation
        c = float(eye.rotation[:, 0] @ d / max(np.linalg.norm(d), 1e-12))
        gaze = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
        limits = float(np.degrees(p.robot.limit_violation(q).max()))
        drift = max(1e3 * float(np.abs(pin.log6(p.feet[f].actInv(data.oMf[self.ids[f]]))
                                       .vector).max()) for f in FEET)
        com = pin.centerOfMass(model, data, q)[:2]
        poly = p.polygon
        margin = np.inf
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            t = (b - a) / np.linalg.norm(b - a)
            margin = min(margin, t[0] * (com[1] - a[1]) - t[1] * (com[0] - a[0]))
        pin.computeDistances(model, data, p.geometry, self.gdata, q)
        clear = min(r.min_distance for r in self.gdata.distanceResults)
        return (pos, ori, gaze, limits, drift, 1e3 * (margin - MARGIN),
                1e3 * (clear - MIN_DISTANCE))


class HumanoidHqpRunner(Runner):
    """hqp's four levels; optionally without self_collision or with the feet projection."""

    def __init__(self, problem: HumanoidProblem, label: str, collision: bool = True,
                 projection: bool = False):
        super().__init__(problem, HumanoidChecks(problem))
        self.label = label
        robot = self.robot = load_robot(problem.urdf_path)
        self.q = problem.q0.copy()
        self.feet = [hqp.make_task("frame", f, target=T, gain=1.0, label=f)
                     for f, T in problem.feet.items()]
        first = [*self.feet, hqp.make_task("com_support", list(FEET), SOLE, margin=MARGIN,
                                           q=problem.q0)]
        if collision:
            first.append(hqp.make_task("self_collision", MIN_DISTANCE, ACTIVATION,
                                       srdf=problem.srdf))
        self.hand = hqp.make_task("frame", HAND, target=problem.hands[0], label="hand")
        self.gaze = hqp.make_task("gaze", HEAD, target=problem.gazes[0])
        posture = hqp.make_task("posture", target=problem.q0, gain=0.1)
        self.scheme = hqp.make_scheme("hqp", robot, [first, [self.hand], [self.gaze],
                                                     [posture]],
                                      max_joint_step=MAX_JOINT_STEP)
        self.projector = (hqp.make_scheme("hqp", robot, [first], max_joint_step=MAX_JOINT_STEP)
                          if projection else None)

    def prepare(self) -> None:
        """Targets of step k."""
        self.hand.set_target(self.problem.hands[self.k])
        self.gaze.set_target(self.problem.gazes[self.k])

    def advance(self) -> None:
        """``scheme.step``, ``q = result.q_next`` (+ up to 3 Newton projections of the feet)."""
        result = self.scheme.step(self.q)
        self.q = result.q_next
        self.result = result
        if self.projector is None:
            return
        for _ in range(3):
            self.robot.update(self.q)
            if max(np.abs(f.evaluate(self.robot).error).max() for f in self.feet) < 1e-9:
                break
            self.q = self.robot.integrate(self.q, self.projector.step(self.q).dq)

    def finish(self) -> None:
        """Count the steps in which a QP / the back-end ran."""
        self.count_qp(self.result)

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        return self.q


class HumanoidPinkRunner(PinkStep):
    """pink's weighted QP with its self-collision barrier (or without)."""

    def __init__(self, problem: HumanoidProblem, label: str, barrier: bool = True):
        super().__init__(problem, HumanoidChecks(problem))
        if pink is None or barriers is None:
            raise RuntimeError("pink (with pink.barriers) is not installed (pip install pin-pink)")
        self.label = label
        model = problem.robot.model
        self.driver = PinkDriver(model, problem.q0, "daqp", geometry=problem.geometry,
                                 barriers=[barriers.SelfCollisionBarrier(
                                     PINK_PAIRS, gain=0.5, d_min=MIN_DISTANCE)]
                                 if barrier else ())
        feet = []
        for f, T in problem.feet.items():
            task = pink.tasks.FrameTask(f, position_cost=1.0, orientation_cost=1.0)
            task.set_target(T)
            feet.append(task)
        com = pink.tasks.ComTask(cost=[1.0, 1.0, 0.0])
        com.set_target(pin.centerOfMass(model, model.createData(), problem.q0))
        cost = [np.sqrt(priority_weight(n)) for n in (2, 3, 4)]
        self.hand = pink.tasks.FrameTask(HAND, position_cost=cost[0], orientation_cost=cost[0])
        self.gaze = LookAtTask(HEAD, cost[1], roll=float(self.driver.rotation(HEAD)[2, 1]))
        posture = pink.tasks.PostureTask(cost=cost[2])
        posture.set_target(problem.q0)
        self.driver.tasks = [*feet, com, self.hand, self.gaze, posture]
        self.setters = [lambda k: self.hand.set_target(problem.hands[k]),
                        lambda k: self.gaze.set_target(problem.gazes[k])]


def placo_text(problem: HumanoidProblem) -> str:
    """The URDF for placo: meshes resolved to absolute paths, the gaze point link added."""
    text = Path(problem.urdf_path).read_text(encoding="utf-8")
    root = problem.urdf_path[:problem.urdf_path.index("example-robot-data/robots")]
    text = text.replace("package://", root)
    extra = (f'<link name="{GAZE_POINT}"/><joint name="{GAZE_POINT}_joint" type="fixed">'
             f'<parent link="{HEAD}"/><child link="{GAZE_POINT}"/>'
             '<origin xyz="1 0 0" rpy="0 0 0"/></joint>')
    return re.sub(r"</robot>\s*$", extra + "</robot>\n", text)


class HumanoidPlacoRunner(PlacoStep):
    """placo's KinematicsSolver on the floating-base humanoid."""

    def __init__(self, problem: HumanoidProblem, label: str, collision: bool = True):
        super().__init__(problem, HumanoidChecks(problem))
        if placo is None:
            raise RuntimeError("placo is not installed (pip install placo)")
        self.label = label
        self.robot = placo_driver.load_robot(placo_text(problem),
                                             collision_pairs=problem.pair_frames(),
                                             prepare_collision=convex_hulls)
        model, pmodel = problem.robot.model, self.robot.model
        self.slices = []
        for j in range(1, model.njoints):
            a, b = model.joints[j], pmodel.joints[pmodel.getJointId(model.names[j])]
            self.slices.append((slice(a.idx_q, a.idx_q + a.nq), slice(b.idx_q, b.idx_q + b.nq)))
        q = np.array(self.robot.state.q)
        for ours, theirs in self.slices:
            q[theirs] = problem.q0[ours]
        self.robot.state.q = q
        self.robot.update_kinematics()
        s = self.solver = placo.KinematicsSolver(self.robot)
        s.mask_fbase(False)
        s.enable_joint_limits(True)
        # The trust region of hqp as placo's velocity limits (dt = 1: a step is δq).
        s.dt = 1.0
        self.robot.set_velocity_limits(MAX_JOINT_STEP)
        s.enable_velocity_limits(True)
        s.add_regularization_task(PLACO_REGULARIZATION)
        for f, T in problem.feet.items():
            s.add_frame_task(f, np.array(T.homogeneous)).configure(f, "hard", 1.0, 1.0)
        # placo wants the polygon clockwise (counter-clockwise: an infeasible QP).
        polygon = s.add_com_polygon_constraint([np.array(v) for v in problem.polygon[::-1]],
                                               MARGIN)
        polygon.configure("support", "hard", 1.0)
        if collision:
            sc = s.add_avoid_self_collisions_constraint()
            sc.self_collisions_margin = MIN_DISTANCE
            sc.self_collisions_trigger = ACTIVATION
            sc.configure("self collisions", "hard", 1.0)
        # Soft weights: hand 1, gaze 0.1, posture PLACO_POSTURE (a heavier posture pulls the
        # hand off: 1e-2 left it ~9 cm from its target where hqp, strict, reaches it).
        w = [1.0, 0.1, PLACO_POSTURE]
        self.hand = s.add_frame_task(HAND, np.array(problem.hands[0].homogeneous))
        self.hand.configure("hand", "soft", w[0], w[0])
        self.gaze = SightPointGaze(s, self.robot, HEAD, problem.gazes[0], "gaze", "soft", w[1])
        joints = s.add_joints_task()
        names = [model.names[j] for j in range(2, model.njoints)]
        joints.set_joints({n: float(problem.q0[model.joints[model.getJointId(n)].idx_q])
                           for n in names})
        joints.configure("posture", "soft", w[2])
        self.setters = [
            lambda k: setattr(self.hand, "T_world_frame", np.array(problem.hands[k].homogeneous)),
            lambda k: self.gaze.set_target(problem.gazes[k])]

    def configuration(self) -> np.ndarray:
        """See :meth:`Runner.configuration`."""
        q = np.array(self.robot.state.q)
        out = self.problem.q0.copy()
        for ours, theirs in self.slices:
            out[ours] = q[theirs]
        return out


def humanoid_factories(problem: HumanoidProblem) -> dict:
    """Every row of the humanoid section."""
    return {
        HQP: lambda: HumanoidHqpRunner(problem, HQP),
        HQP_NO_COLLISION: lambda: HumanoidHqpRunner(problem, HQP_NO_COLLISION, collision=False),
        HQP_PROJECTED: lambda: HumanoidHqpRunner(problem, HQP_PROJECTED, projection=True),
        PINK: lambda: HumanoidPinkRunner(problem, PINK),
        PINK_NO_BARRIER: lambda: HumanoidPinkRunner(problem, PINK_NO_BARRIER, barrier=False),
        PLACO: lambda: HumanoidPlacoRunner(problem, PLACO),
        PLACO_NO_COLLISION: lambda: HumanoidPlacoRunner(problem, PLACO_NO_COLLISION,
                                                        collision=False),
    }


HEADER = ["solver", "median µs", "p95 µs", "CPU median µs", "× hqp", "× placo",
          "hand mm", "hand °", "gaze °", "feet drift mm", "CoM margin mm", "clearance mm",
          "limit viol. °", "status"]
"""Columns of the humanoid table (errors: mean hand/gaze; worst drift, margin, clearance)."""

COLUMNS = {"hand mm": (0, "mean"), "hand °": (1, "mean"), "gaze °": (2, "mean"),
           "limit viol. °": (3, "max"), "feet drift mm": (4, "max"),
           "CoM margin mm": (5, "min"), "clearance mm": (6, "min")}
"""Check column -> (index in the sampled tuple, reduction)."""


def check(timing: Timing, column: str) -> float:
    """A check column's value over the sampled steps of ``timing`` (nan if none)."""
    i, how = COLUMNS[column]
    vals = [e[i] for e in timing.errors if len(e) > i and np.isfinite(e[i])]
    if not vals:
        return float("nan")
    return float({"mean": np.mean, "max": np.max, "min": np.min}[how](vals))


def run_humanoid(args: argparse.Namespace, seed: int, log: Callable[[str], None]) -> list[Case]:
    """Measure every row in one interleaved schedule; [] without example-robot-data.

    At most :data:`STEPS` timed steps after at most :data:`WARMUP` warm-up steps.
    """
    steps, warmup = min(args.steps, STEPS), min(args.warmup, WARMUP)
    problem = humanoid_problem(warmup + steps + 1)
    if problem is None:
        log("  humanoid skipped: example-robot-data is not installed")
        return []
    factories = humanoid_factories(problem)
    timings = measure({(problem.name, k): f for k, f in factories.items()}, steps, warmup,
                      args.rounds, seed, log=log)
    timings = {label: timings[(problem.name, label)] for label in factories}
    case = Case("humanoid", problem.name, problem.robot.nv, problem.rows(), timings)
    case.pairs = len(problem.geometry.collisionPairs)  # for the report's text
    return [case]


def table_rows(case: Case) -> list[list[str]]:
    """The humanoid table's cells (:data:`HEADER`)."""
    ref_hqp, ref_placo = case.median(HQP), case.median(PLACO)
    rows = []
    for t in case.timings.values():
        med = t.stat("median")
        rows.append([t.label, fmt(med), fmt(t.stat("p95")), fmt(t.stat("median", "cpu")),
                     fmt(ratio(med, ref_hqp), 2), fmt(ratio(med, ref_placo), 2)]
                    + [fmt(check(t, c), 3 if c in ("feet drift mm", "clearance mm",
                                                   "CoM margin mm") else 2)
                       for c in HEADER[6:13]]
                    + [t.status if t.status != "ok" else f"ok ({len(t.times_ns)} steps)"])
    return rows


def collision_cost(case: Case) -> list[str]:
    """Sentences: the cost of the collision rows per solver (median with − without)."""
    out = []
    for with_, without, what in ((HQP, HQP_NO_COLLISION, "`self_collision` rows"),
                                 (PINK, PINK_NO_BARRIER, "`SelfCollisionBarrier`"),
                                 (PLACO, PLACO_NO_COLLISION, "self-collision constraint")):
        a, b = case.median(with_), case.median(without)
        if np.isfinite(a) and np.isfinite(b):
            out.append(f"- {with_}: the {what} cost {fmt(a - b)} µs per step "
                       f"({fmt(a)} with, {fmt(b)} without, ×{fmt(ratio(a, b), 1)}).")
    return out


def report_lines(cases: Sequence[Case]) -> list[str]:
    """The markdown section of the humanoid cases."""
    if not cases:
        return []
    case = cases[0]
    steps = max((len(t.times_ns) for t in case.timings.values()), default=0)
    lines = ["## Standing humanoid, floating base", "",
             f"Talos (talos_reduced.urdf, free-flyer, {case.nv} velocity dof) from half-sitting, "
             "as `examples/humanoid_reach.py`: feet held, CoM inside the soles' support polygon "
             f"(margin {MARGIN * 100:g} cm), self-collision over the SRDF's "
             f"{_pair_count(case)} pairs (convex hulls of the meshes for every solver, "
             f"{MIN_DISTANCE * 100:g} cm clearance); the right gripper's pose tracks a target "
             f"gliding {np.linalg.norm(OFFSET) * 100:.0f} cm low and to the right over "
             f"{RAMP} steps, then circling there ({CIRCLE[0] * 100:g} cm, {CIRCLE[1]} steps a "
             "lap); the head looks at it (its target glides from 1 m ahead onto the hand's); "
             f"a posture. {steps} timed steps after the warm-up (a section of its own: the "
             "collision rows make a step 2–40 ms). `hqp`: four strict levels (feet + "
             "`com_support` + `self_collision` | hand `frame` | `gaze` | `posture`), joint "
             f"limits hard, trust region {MAX_JOINT_STEP:g} rad; `hqp + feet projection` also "
             "Newton-projects the feet after each step (level 1 alone, up to 3 times, as the "
             "example). `pink`: FrameTasks on the feet (cost 1) and the hand (0.32), ComTask "
             "(x, y cost 1: pink has no support polygon, so it holds the CoM's ground "
             "projection at its start), the look-at task (0.1), PostureTask (0.03), "
             "ConfigurationLimit, and its SelfCollisionBarrier over the same pairs (rows for "
             f"the {PINK_PAIRS} closest, d_min 1 cm, gain 0.5). `placo`: KinematicsSolver "
             "driven directly (hqp's placo scheme maps no inequality task; placo's own "
             "polygon and self-collision constraints here): feet frame tasks "
             "hard, `add_com_polygon_constraint` "
             "(same polygon, given clockwise as placo requires, same margin), "
             "`add_avoid_self_collisions_constraint` (margin 1 cm, trigger 5 cm; the same pairs "
             "via `load_collision_pairs`, the same hulls put into its collision model), hand "
             f"frame task soft (1), sight-point gaze (0.1), joints task ({PLACO_POSTURE:g}), "
             f"regularisation ({PLACO_REGULARIZATION:g}), joint and velocity limits "
             f"(±{MAX_JOINT_STEP:g} rad per step, hqp's trust region), floating base free. "
             "Checks, sampled every 5 timed steps with pinocchio on each solver's "
             "configuration: hand position / orientation and gaze errors (means), the worst "
             "foot drift from its start (max of the log6 components, mm or mrad), the CoM's "
             "smallest margin to the polygon less the 3 cm (negative: inside the polygon but "
             "past the margin), the smallest pair distance less 1 cm (`pin.computeDistances`; "
             "negative: closer than the clearance), the largest joint-limit excess.", ""]
    lines += table(HEADER, table_rows(case)) + [""]
    lines += ["Cost of the collision rows (medians):", ""] + collision_cost(case) + [""]
    return lines


def _pair_count(case: Case) -> str:
    return str(getattr(case, "pairs", "SRDF-filtered"))


def write_csv(path: Path, cases: Sequence[Case]) -> None:
    """``speed_humanoid.csv``: one row per solver with the timings and the checks."""
    rows = [[case.name, label, case.nv, case.rows, len(t.times_ns), f"{t.stat('median'):.2f}",
             f"{t.stat('p95'):.2f}", f"{t.stat('median', 'cpu'):.2f}",
             *[f"{check(t, c):.5f}" for c in COLUMNS], t.status]
            for case in cases for label, t in case.timings.items()]
    write_frame(frame(["case", "solver", "nv", "task_rows_at_start", "steps", "median_us",
                       "p95_us", "cpu_median_us", *[c.replace(" ", "_") for c in COLUMNS],
                       "status"], rows), path)
