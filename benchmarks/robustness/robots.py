"""The robustness benchmark's robots: defined in :mod:`hqp_benchmarks.common.robots`."""

from ..common.robots import ROBOTS, LoadedRobot, RobotSpec, available_robots, load

__all__ = ["ROBOTS", "LoadedRobot", "RobotSpec", "available_robots", "load"]
