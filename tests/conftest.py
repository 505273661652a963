"""Shared fixtures: the manikin, a published URDF (UR5), seeded generators."""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import hqp

REPO = Path(__file__).resolve().parents[1]
UE_ADL = REPO.parent / "shared" / "data" / "ue-adl"


def example_robot_urdf(relative: str) -> Path | None:
    """Path of a URDF shipped by the example-robot-data distribution, or None."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        if str(f).endswith(relative):
            return Path(dist.locate_file(f))
    return None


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
