"""A standing humanoid (Talos, floating base) reaches low and far to its right.

Four strict levels under hard joint limits (the hqp scheme):

1. both feet fixed (``frame`` tasks, 6 rows each), the centre of mass inside
   the support polygon of the soles (``com_support``, a 3 cm margin) and
   self-collision avoidance (``self_collision``: every pair the SRDF does not
   disable, rows for pairs closer than 5 cm, 1 cm clearance);
2. the right gripper's pose (``frame``) to a target low and far to the side:
   it must bend and lean;
3. gaze of the head on the gripper target;
4. posture (half-sitting).

Two runs: a reachable target, and one out of reach that the hand is
stretched toward. Prints, over every step, the worst foot drift, the CoM's
smallest margin to the support polygon, the smallest clearance of any
SRDF-filtered pair (computed independently with ``pin.computeDistances``),
the largest joint-limit excess and the final hand error.

The scheme holds level 1 at every step, not only to first order: after each
step it Newton-projects the tasks it kept met (feet, support polygon,
clearance) back onto their targets and bounds and folds that into
``result.dq`` (``hold=True``, the hqp default; :mod:`hqp.holding`).
Collision geometry is the convex hull of each mesh (``Robot.from_urdf``'s
default, ``collision="convex"``): a hull contains its mesh, so a hull
clearance is a lower bound of the mesh clearance, and the 883 Talos pairs
cost ~1.5 ms instead of ~0.5 s for the meshes. One choice here makes the
motion settle:

* The trust region (``max_joint_step``, at most 0.05 rad) adapts to how well
  the linear model predicted the hand's progress: halved when the achieved
  decrease of the hand error is under a quarter of the predicted one (the
  step is rejected if the hand moved away), doubled back when over three
  quarters; once the hand is there, halved when a step turns back on the
  previous one. With a fixed 0.05 rad region the out-of-reach run ends in a
  two-step cycle: the left arm, which only moves the CoM for the lean,
  swings by the full region every step.

Run: ``python examples/humanoid_reach.py [--steps N] [--html PATH]``
(headless; needs ``example-robot-data``; meshcat for ``--html``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

import hqp
from hqp import visualize
from hqp.robot import example_robot_urdf

URDF = "talos_data/robots/talos_reduced.urdf"
SRDF = "talos_data/srdf/talos.srdf"
FEET = ("left_sole_link", "right_sole_link")
SOLE = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]])
"""Sole corners in each sole frame (4, 3) [m] (Talos' soles are 0.2 × 0.1 m)."""
HAND = "gripper_right_base_link"
HEAD = "rgbd_link"
MARGIN = 0.03
"""CoM margin inside the support polygon [m]."""
MIN_DISTANCE = 0.01
"""Clearance of every watched collision pair [m]."""
ACTIVATION = 0.05
"""Pairs closer than this get a row [m]."""
MAX_JOINT_STEP = 0.05
"""Largest trust region [rad per step], small beside ``ACTIVATION − MIN_DISTANCE``."""
MIN_JOINT_STEP = 1e-3
"""Smallest trust region the adaptation goes down to [rad per step]."""
TARGETS = {"reachable": (0.15, -0.35, -0.45), "out of reach": (0.3, -1.2, -0.5)}
"""Gripper offsets from its half-sitting position [m] (forward, left, up)."""


class MissingRobotData(hqp.errors.HqpError):
    """example-robot-data is not installed."""


def load_talos() -> tuple[hqp.Robot, np.ndarray, str]:
    """Talos with a free-flyer, convex-hull collision geometry and its half-sitting posture.

    Returns:
        The robot, the half-sitting configuration (nq,) and the SRDF path.

    Raises:
        MissingRobotData: example-robot-data is not installed.
    """
    path, srdf = example_robot_urdf(URDF), example_robot_urdf(SRDF)
    if path is None or srdf is None:
        raise MissingRobotData(f"the humanoid example needs {URDF} from example-robot-data, "
                               "which is not installed; install it with "
                               "`pip install example-robot-data`")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    return robot, np.array(robot.model.referenceConfigurations["half_sitting"]), srdf


@dataclasses.dataclass
class Problem:
    """The humanoid problem's tasks (``benchmarks/speed/humanoid.py`` builds the same)."""

    feet: list[hqp.Task]
    support: hqp.Task
    collision: hqp.Task | None
    hand: hqp.Task
    gaze: hqp.Task
    posture: hqp.Task

    def stack(self) -> hqp.Stack:
        """The four levels."""
        first = self.feet + [self.support] + ([self.collision] if self.collision else [])
        return hqp.Stack([first, [self.hand], [self.gaze], [self.posture]])


def make_problem(robot: hqp.Robot, q0: np.ndarray, srdf: str | None,
                 offset: Sequence[float], collision: bool = True,
                 hand_max_step: float | None = None) -> Problem:
    """The tasks for a gripper target at ``offset`` (3,) [m] from its position at ``q0``.

    The gripper target keeps its start orientation. ``collision=False``
    drops the self-collision rows; ``hand_max_step`` is the hand task's
    ``max_step`` (None: its default).
    """
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q0, f), gain=1.0, label=f)
            for f in FEET]
    support = hqp.make_task("com_support", list(FEET), SOLE, margin=MARGIN, q=q0)
    pairs = (hqp.make_task("self_collision", min_distance=MIN_DISTANCE, activation=ACTIVATION,
                           srdf=srdf) if collision else None)
    target = pin.SE3(robot.frame_pose(q0, HAND))
    target.translation = target.translation + np.asarray(offset, float)
    hand = hqp.make_task("frame", HAND, target=target, gain=0.5, label="hand",
                         max_step=hand_max_step)
    gaze = hqp.make_task("gaze", HEAD, target=target.translation, gain=0.5, label="gaze")
    posture = hqp.make_task("posture", target=q0, gain=0.1)
    return Problem(feet, support, pairs, hand, gaze, posture)


def feet_error(robot: hqp.Robot, problem: Problem) -> float:
    """Largest foot error component [m or rad] at the robot's last update."""
    return max(float(np.abs(f.evaluate(robot).error).max()) for f in problem.feet)


@dataclasses.dataclass
class Run:
    """What one reach recorded (per step)."""

    qs: np.ndarray
    """Configurations (steps + 1, nq)."""
    feet: np.ndarray
    """Worst foot error component per step [m or rad]."""
    support: np.ndarray
    """Smallest CoM margin to a support-polygon edge per step [m] (independent check)."""
    clearance: np.ndarray
    """Smallest distance minus min_distance of any SRDF pair per step [m]."""
    limits: np.ndarray
    """Largest joint-limit excess per step [rad]."""
    hand: np.ndarray
    """Gripper position error per step [m]."""
    radius: np.ndarray
    """Trust region used per step [rad]."""
    per_step: float
    """Wall time per step, the scheme's holding included [s]."""


def support_margin(robot: hqp.Robot, q: np.ndarray, polygon: np.ndarray) -> float:
    """Signed distance [m] of the CoM's ground projection to the nearest edge of the CCW
    ``polygon`` (k, 2), computed with pinocchio (positive inside)."""
    c = pin.centerOfMass(robot.model, robot.model.createData(), q)[:2]
    worst = np.inf
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        t = (b - a) / np.linalg.norm(b - a)
        worst = min(worst, t[0] * (c[1] - a[1]) - t[1] * (c[0] - a[0]))
    return float(worst)


def srdf_geometry(robot: hqp.Robot, srdf: str) -> tuple[pin.GeometryModel, pin.GeometryData]:
    """A copy of the robot's collision model with every pair on different, non-adjacent
    joints that the SRDF does not disable (the independent check's pairs)."""
    geom = robot.collision_model.copy()
    model = robot.model
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, srdf, False)
    for k in reversed(range(len(geom.collisionPairs))):
        pair = geom.collisionPairs[k]
        j1 = geom.geometryObjects[pair.first].parentJoint
        j2 = geom.geometryObjects[pair.second].parentJoint
        if j1 == j2 or model.parents[j1] == j2 or model.parents[j2] == j1:
            geom.removeCollisionPair(pair)
    return geom, pin.GeometryData(geom)


def clearance(robot: hqp.Robot, geom: pin.GeometryModel, gdata: pin.GeometryData,
              q: np.ndarray) -> float:
    """Smallest signed distance [m] over the pairs of ``geom`` at ``q`` (pinocchio)."""
    data = robot.model.createData()
    pin.computeDistances(robot.model, data, geom, gdata, q)
    return float(min(r.min_distance for r in gdata.distanceResults))


def reach(robot: hqp.Robot, q0: np.ndarray, srdf: str, offset: Sequence[float],
          steps: int = 60, max_joint_step: float = MAX_JOINT_STEP,
          check: tuple | None = None, hand_max_step: float | None = None,
          adaptive: bool = True, **options) -> Run:
    """Run one reach from ``q0`` and check level 1 independently after every step.

    Args:
        robot: Talos (:func:`load_talos`).
        q0: Start configuration (nq,).
        srdf: SRDF path (the disabled pairs).
        offset: Gripper target offset (3,) [m].
        steps: Number of steps.
        max_joint_step: The hqp scheme's trust region [rad].
        check: ``srdf_geometry(robot, srdf)``, to reuse between runs.
        hand_max_step: The hand task's ``max_step`` (None: its default).
        adaptive: Adapt the trust region to the hand's achieved progress
            (module docstring); False keeps ``max_joint_step``.
        **options: More hqp scheme options (e.g. ``hold=False``: no holding).

    Returns:
        The recorded :class:`Run`.
    """
    problem = make_problem(robot, q0, srdf, offset, hand_max_step=hand_max_step)
    scheme = hqp.make_scheme("hqp", robot, problem.stack(), max_joint_step=max_joint_step,
                             **options)
    geom, gdata = check or srdf_geometry(robot, srdf)
    problem.support.bind(robot)
    polygon = problem.support.polygon
    q = q0.copy()
    qs, feet, support, clear, limits, hand, radii = [q0.copy()], [], [], [], [], [], []
    radius = max_joint_step
    previous = None  # the last accepted step (nv,)
    start = time.perf_counter()
    for _ in range(steps):
        robot.update(q)
        term = problem.hand.evaluate(robot)
        result = scheme.step(q)
        trial = robot.integrate(q, result.dq)  # the step, level 1 held
        robot.update(trial)
        now = float(np.linalg.norm(problem.hand.evaluate(robot).error))
        was = float(np.linalg.norm(term.error))
        # the linear model's prediction: from the step the scheme solved, before the holding
        linear = result.extras.get("step_dq", result.dq)
        predicted = was - float(np.linalg.norm(term.error + term.jacobian @ linear))
        if adaptive and predicted > 1e-6:
            ratio = (was - now) / predicted
            if ratio < 0.25:  # the linear model is off: smaller steps
                radius = max(0.5 * radius, MIN_JOINT_STEP)
            elif ratio > 0.75:
                radius = min(2.0 * radius, max_joint_step)
            scheme.set_step_limits(max_joint_step=radius)
            if now > was:  # reject a step that moved the hand away (q stays feasible)
                trial = q
        elif adaptive and previous is not None and float(linear @ previous) < 0.0:
            # the hand is there (nothing left to predict) and the step turns back:
            # the joints the lower levels move swing across the region, shrink it
            radius = max(0.5 * radius, MIN_JOINT_STEP)
            scheme.set_step_limits(max_joint_step=radius)
        if trial is not q:
            previous = linear
        q = trial
        robot.update(q)
        qs.append(q.copy())
        radii.append(radius)
        feet.append(feet_error(robot, problem))
        hand.append(float(np.linalg.norm(problem.hand.evaluate(robot).error[:3])))
        support.append(support_margin(robot, q, polygon) - MARGIN)
        clear.append(clearance(robot, geom, gdata, q) - MIN_DISTANCE)
        limits.append(float(robot.limit_violation(q).max()))
    per_step = (time.perf_counter() - start) / max(steps, 1)
    return Run(np.array(qs), np.array(feet), np.array(support), np.array(clear),
               np.array(limits), np.array(hand), np.array(radii), per_step)


def write_animation(robot: hqp.Robot, runs: dict[str, np.ndarray], path: str,
                    stride: int = 2, fps: float = 25.0) -> str:
    """A self-contained meshcat HTML animation of the runs side by side (1.5 m apart).

    :func:`hqp.visualize.export_animation_html`: Talos' own visual meshes,
    the free-flyer base moving, the camera fitted to both runs; opens offline.

    Args:
        robot: The robot.
        runs: Label → configurations (k, nq).
        path: Destination ``.html`` file.
        stride: Keep every ``stride``-th configuration.
        fps: Playback rate [frames/s].

    Returns:
        The path written.
    """
    return visualize.export_animation_html(robot, runs, path, stride=stride, fps=fps,
                                           spacing=1.5)


def main(argv: Sequence[str] | None = None) -> int:
    """Run both reaches, print the checks, optionally write the animation."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="steps per reach")
    parser.add_argument("--html", default=None, help="write a meshcat HTML animation here")
    args = parser.parse_args(argv)
    try:
        robot, q0, srdf = load_talos()
    except MissingRobotData as exc:
        print(exc)
        return 1
    check = srdf_geometry(robot, srdf)
    runs = {}
    for name, offset in TARGETS.items():
        run = reach(robot, q0, srdf, offset, steps=args.steps, check=check)
        runs[name] = run.qs
        print(f"{name:>12}: feet {run.feet.max():.1e}, CoM margin "
              f"{run.support.min() * 1e3:+.3f} mm, clearance {run.clearance.min() * 1e3:+.3f} "
              f"mm, limits {run.limits.max():.1e} rad, hand {run.hand[0] * 100:.1f} -> "
              f"{run.hand[-1] * 100:.2f} cm, {run.per_step * 1e3:.0f} ms per step")
    if args.html:
        print("animation:", write_animation(robot, runs, args.html))
    return 0


if __name__ == "__main__":
    sys.exit(main())
