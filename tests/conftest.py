"""Shared fixtures: the manikin, a published URDF (UR5), seeded generators."""

from __future__ import annotations

import contextlib
import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hqp
from hqp.robot import example_robot_urdf

REPO = Path(__file__).resolve().parents[1]
UE_ADL = REPO.parent / "shared" / "data" / "ue-adl"


@pytest.fixture(scope="session")
def manikin() -> hqp.Robot:
    return hqp.manikin()


@pytest.fixture(scope="session")
def ur5() -> hqp.Robot:
    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path)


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
