"""Shared fixtures: the manikin, a published URDF (UR5), seeded generators."""

from __future__ import annotations

import contextlib
import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import hqp
import hqp.human
from hqp.plugins import make_backend
from hqp.qp import QpBackend, QpResult
from hqp.robot import example_robot_urdf

REPO = Path(__file__).resolve().parents[1]
UE_ADL = REPO.parent / "shared" / "data" / "ue-adl"


@pytest.fixture(scope="session")
def manikin() -> hqp.Robot:
    return hqp.human.manikin()


@pytest.fixture(scope="session")
def ur5() -> hqp.Robot:
    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path)


def with_collision_geometry(relative: str) -> hqp.Robot:
    """A robot of example-robot-data with its collision geometry (skips when absent)."""
    path = example_robot_urdf(relative)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    # package://example-robot-data/... resolves against the folder above the distribution's
    share = path.split("/example-robot-data/")[0]
    return hqp.Robot.from_urdf(path, package_dirs=[share])


def talos_half_sitting() -> tuple[hqp.Robot, np.ndarray]:
    """Talos on a free-flyer in its SRDF's half-sitting posture, without collision geometry
    (skips when example-robot-data is absent): the robot and q0 (nq,)."""
    path = example_robot_urdf("talos_data/robots/talos_reduced.urdf")
    srdf = example_robot_urdf("talos_data/srdf/talos.srdf")
    if path is None or srdf is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True, geometry=False)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    return robot, np.array(robot.model.referenceConfigurations["half_sitting"])


@pytest.fixture(scope="session")
def panda() -> hqp.Robot:
    """Franka Panda with its collision geometry (spheres and cylinders)."""
    return with_collision_geometry("panda_description/urdf/panda_collision.urdf")


@pytest.fixture(scope="session")
def ur5_collision() -> hqp.Robot:
    """UR5 with its collision geometry (meshes)."""
    return with_collision_geometry("ur_description/urdf/ur5_robot.urdf")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20121205)


@contextlib.contextmanager
def installed_example(tmp_path_factory, folder: str):
    """pip-install ``examples/<folder>`` into a private site folder on sys.path (offline)."""
    target = tmp_path_factory.mktemp("site")
    cmd = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
           "--no-build-isolation", "--target", str(target), str(REPO / "examples" / folder)]
    subprocess.run(cmd, check=True, capture_output=True)
    sys.path.insert(0, str(target))
    importlib.invalidate_caches()
    try:
        yield target
    finally:
        sys.path.remove(str(target))
        importlib.invalidate_caches()


class FlakyBackend(QpBackend):
    """proxsuite, except that the calls numbered in ``fail_at``, and every call from number
    ``fail_from`` on, report a failure (an injected back-end failure)."""

    def __init__(self, name: str = "flaky", fail_at=(), fail_from: int | None = None):
        self.name = name
        self.inner = make_backend("proxsuite")
        self.fail_at = set(fail_at)
        self.fail_from = fail_from
        self.calls = 0

    def solve(self, H, g, C, l, u, x0=None):  # noqa: E741 - the QP's standard names
        self.calls += 1
        if self.calls in self.fail_at or (self.fail_from is not None
                                          and self.calls >= self.fail_from):
            return QpResult(x=None, success=False, status="injected failure")
        return self.inner.solve(H, g, C, l, u, x0)


def far_reach(robot):
    """A hand target 1 m ahead at gain 1: level 1's unconstrained step leaves the bounds."""
    q = hqp.human.rest_configuration(robot)
    palm = robot.frame_pose(q, "right_palm").translation
    T = hqp.make_task("translation", "right_palm", target=palm + [1.0, -0.3, 0.2])
    G = hqp.make_task("gaze", "head", target=palm + [1.0, -0.3, 0.2], gain=0.5)
    return q, [[T], [G]]


def random_pose(rng: np.random.Generator) -> pin.SE3:
    """A pose drawn from ``rng`` (``pin.SE3.Random`` draws from a global C generator that
    no seed controls, which made tests depend on the order they ran in)."""
    rotation = pin.exp3(rng.normal(size=3))
    return pin.SE3(rotation, rng.uniform(-1.0, 1.0, 3))


def random_metric(rng: np.random.Generator, n: int, kind: int) -> np.ndarray | None:
    """A joint-space metric W for ``n`` joints: ``kind`` 0 none (identity), 1 diagonal
    (weights in [0.3, 3]), 2 full symmetric positive definite (eigenvalues ≥ 0.5)."""
    if kind == 0:
        return None
    if kind == 1:
        return rng.uniform(0.3, 3.0, n)
    A = rng.normal(size=(n, n))
    return A @ A.T / n + 0.5 * np.eye(n)
