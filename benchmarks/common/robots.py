"""The example robots of the benchmarks, set up once.

:data:`ROBOTS`: the robustness benchmark's robots, the manikin and
example-robot-data arms (:func:`load`, :func:`available_robots`).
:data:`WHOLE_BODY`: the standing floating-base humanoids (Talos, Romeo) of the
whole-body robustness check and the speed benchmark's humanoid section
(:func:`load_standing`, :func:`srdf_geometry`).

Kinova Jaco (three continuous joints) and Tiago on a planar base (x, y, yaw;
two continuous wheels) cover the joints whose configuration is not one entry
per dof: their steps are checked in the tangent space.

Each robot comes with the frames its tasks may use: hands (translation,
orientation, half-space) and a head (gaze), and a rough workspace (centre and
radius of the hands' reach) from which far targets are drawn.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

import hqp
import hqp.human
from hqp.robot import example_robot_urdf


@dataclass(frozen=True)
class RobotSpec:
    """How to load one robot and which of its frames the tasks use.

    Attributes:
        name: Name in reports.
        load: Builds the :class:`hqp.Robot`; raises or returns None when the
            model is not installed.
        hands: ``(point frame, orientation frame)`` pairs for translation,
            orientation and half-space tasks.
        head: Frame of the gaze task.
        sight: Sight axis of the gaze frame (3,), frame coordinates.
        up: Up axis of the gaze frame (3,), frame coordinates.
    """

    name: str
    load: Callable[[], hqp.Robot | None]
    hands: tuple[tuple[str, str], ...]
    head: str
    sight: tuple[float, float, float] = (1.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


def _urdf(relative: str, locked: Callable[[list[str]], list[str]] | None = None
          ) -> Callable[[], hqp.Robot | None]:
    def load() -> hqp.Robot | None:
        path = example_robot_urdf(relative)
        if path is None:
            return None
        if locked is None:
            return hqp.Robot.from_urdf(path)
        names = hqp.Robot.from_urdf(path).joint_names
        return hqp.Robot.from_urdf(path, locked_joints=locked(names))
    return load


def _planar_base(relative: str) -> Callable[[], hqp.Robot | None]:
    """A mobile robot: the URDF on a planar root joint (pin.JointModelPlanar, nq 4, nv 3)."""
    def load() -> hqp.Robot | None:
        path = example_robot_urdf(relative)
        if path is None:
            return None
        return hqp.Robot.from_model(pin.buildModelFromUrdf(path, pin.JointModelPlanar()))
    return load


def _talos_locked(names: list[str]) -> list[str]:
    """Talos upper body: the legs and the grippers locked (18 dof left)."""
    return [n for n in names if n.startswith("leg_") or n.startswith("gripper_")]


def _panda_locked(names: list[str]) -> list[str]:
    """Panda arm: the two finger joints locked (7 dof left)."""
    return [n for n in names if "finger" in n]


ROBOTS: dict[str, RobotSpec] = {spec.name: spec for spec in (
    RobotSpec("manikin", hqp.human.manikin,
              (("right_palm", "right_hand"), ("left_palm", "left_hand")),
              "head"),
    RobotSpec("ur5", _urdf("ur_description/urdf/ur5_joint_limited_robot.urdf"),
              (("tool0", "tool0"),), "tool0", sight=(0.0, 0.0, 1.0), up=(1.0, 0.0, 0.0)),
    RobotSpec("panda", _urdf("panda_description/urdf/panda.urdf", _panda_locked),
              (("panda_hand_tcp", "panda_hand_tcp"),), "panda_hand", sight=(0.0, 0.0, 1.0),
              up=(1.0, 0.0, 0.0)),
    RobotSpec("talos_upper_body", _urdf("talos_data/robots/talos_reduced.urdf", _talos_locked),
              (("wrist_right_ft_tool_link", "wrist_right_ft_tool_link"),
               ("wrist_left_ft_tool_link", "wrist_left_ft_tool_link")), "head_2_link"),
    # Added last: the episodes of the robots above are drawn as before (seeded by position).
    RobotSpec("kinova", _urdf("kinova_description/robots/kinova.urdf"),
              (("j2s6s200_end_effector", "j2s6s200_end_effector"),), "j2s6s200_end_effector",
              sight=(0.0, 0.0, 1.0), up=(1.0, 0.0, 0.0)),
    RobotSpec("tiago_planar_base", _planar_base("tiago_description/robots/tiago_no_hand.urdf"),
              (("arm_tool_link", "arm_tool_link"),), "head_2_link"),
)}
"""Every robot the benchmark knows, by report name."""


@dataclass
class LoadedRobot:
    """A loaded robot with its workspace.

    Attributes:
        spec: Its :class:`RobotSpec`.
        robot: The hqp robot.
        centre: Mean hand position over random configurations (3,) [m].
        radius: Largest distance of a hand from ``centre`` over them [m].
        bounded: Velocity indices of the joints with finite limits (b,).
    """

    spec: RobotSpec
    robot: hqp.Robot
    centre: np.ndarray
    radius: float
    bounded: np.ndarray


_CACHE: dict[str, LoadedRobot] = {}


def load(name: str) -> LoadedRobot:
    """The robot ``name`` of :data:`ROBOTS`, loaded once per process.

    Raises:
        hqp.errors.ModelError: The model is not installed (example-robot-data missing).
    """
    if name in _CACHE:
        return _CACHE[name]
    spec = ROBOTS[name]
    robot = spec.load()
    if robot is None:
        raise hqp.errors.ModelError(f"robot {name!r} needs example-robot-data, which is not "
                             "installed; pip install example-robot-data or drop the robot "
                             "with --robots")
    rng = np.random.default_rng(0)
    points = np.array([robot.frame_pose(robot.random_configuration(rng), f).translation
                       for _ in range(40) for f, _ in spec.hands])
    centre = points.mean(axis=0)
    radius = float(np.max(np.linalg.norm(points - centre, axis=1)))
    bounded = np.flatnonzero(np.isfinite(robot.lower) & np.isfinite(robot.upper))
    _CACHE[name] = LoadedRobot(spec, robot, centre, radius, bounded)
    return _CACHE[name]


def available_robots() -> list[str]:
    """Names of the robots that load on this machine (example-robot-data ones may not)."""
    out = []
    for name in ROBOTS:
        try:
            load(name)
        except hqp.errors.HqpError:
            continue
        out.append(name)
    return out


@dataclass(frozen=True)
class WholeBodyRobot:
    """A standing robot of example-robot-data and the frames its stack uses.

    Attributes:
        name: Short name.
        urdf: Path of the URDF inside example-robot-data.
        srdf: Path of its SRDF (``half_sitting`` and the disabled pairs).
        feet: The two sole frames.
        sole: Contact corners (4, 3) [m] in each sole frame.
        margin: CoM margin inside the support polygon [m].
        hand: The hand frame.
        head: The gaze frame (its x axis is the line of sight).
    """

    name: str
    urdf: str
    srdf: str
    feet: tuple[str, str]
    sole: tuple
    margin: float
    hand: str
    head: str


WHOLE_BODY = {
    "talos": WholeBodyRobot(
        "talos", "talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf",
        ("left_sole_link", "right_sole_link"),
        ((0.1, 0.05, 0.0), (0.1, -0.05, 0.0), (-0.1, 0.05, 0.0), (-0.1, -0.05, 0.0)), 0.03,
        "gripper_right_base_link", "rgbd_link"),
    "romeo": WholeBodyRobot(
        "romeo", "romeo_description/urdf/romeo_small.urdf",
        "romeo_description/srdf/romeo_small.srdf", ("l_sole", "r_sole"),
        # a conservative 14 x 7 cm rectangle under each sole frame
        ((0.07, 0.035, 0.0), (0.07, -0.035, 0.0), (-0.07, 0.035, 0.0), (-0.07, -0.035, 0.0)),
        0.02, "r_wrist", "CameraLeft_frame"),
}
"""The whole-body robots, by name."""


def load_standing(spec: WholeBodyRobot) -> tuple[hqp.Robot, np.ndarray, str] | None:
    """The robot on a free-flyer, its half-sitting configuration and SRDF; None if absent."""
    path, srdf = example_robot_urdf(spec.urdf), example_robot_urdf(spec.srdf)
    if path is None or srdf is None:
        return None
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    return robot, np.array(robot.model.referenceConfigurations["half_sitting"]), srdf


def srdf_geometry(robot: hqp.Robot, srdf: str) -> pin.GeometryModel:
    """The collision model with the pairs ``self_collision`` watches (a copy).

    Every pair on different, non-adjacent joints that the SRDF does not disable.
    """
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
    return geom
