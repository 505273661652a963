"""examples/humanoid_reach.py: a standing Talos reaches low and far to its right under
feet, support-polygon and self-collision constraints at level 1 (checked independently)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import REPO

import hqp
from hqp.robot import example_robot_urdf

SCRIPT = REPO / "examples" / "humanoid_reach.py"


def _load_example():
    spec = importlib.util.spec_from_file_location("humanoid_reach", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["humanoid_reach"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def hr():
    if example_robot_urdf("talos_data/robots/talos_reduced.urdf") is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return _load_example()


@pytest.fixture(scope="module")
def talos(hr):
    robot, q0, srdf = hr.load_talos()
    return robot, q0, srdf, hr.srdf_geometry(robot, srdf)


@pytest.fixture(scope="module")
def runs(hr, talos):
    robot, q0, srdf, check = talos
    return {name: hr.reach(robot, q0, srdf, offset, steps=160, check=check)
            for name, offset in hr.TARGETS.items()}


def test_check_watches_the_tasks_pairs(hr, talos):
    """The independent clearance check covers exactly the pairs the self_collision task
    watches (SRDF-disabled and adjacent pairs removed), and the SRDF removed some."""
    robot, q0, srdf, (geom, _) = talos
    task = hqp.make_task("self_collision", min_distance=0.01, srdf=srdf)
    task.bind(robot)
    names = robot.collision_model.geometryObjects
    watched = {frozenset((names[i].name, names[j].name)) for i, j in task._pairs}
    checked = {frozenset((names[p.first].name, names[p.second].name))
               for p in geom.collisionPairs}
    assert watched == checked and len(checked) > 100
    everything = robot.collision_model.copy()
    everything.addAllCollisionPairs()
    assert len(everything.collisionPairs) > len(checked)


def test_hulls_replace_meshes_and_bound_them(hr, talos):
    """The robot loaded as the example loads it (``Robot.from_urdf`` defaults) has convex
    collision geometry only (hull or primitive), and a hull pair's distance is at most its
    meshes' distance (``collision="mesh"``; the hull contains the mesh)."""
    robot, q0, srdf, _ = talos
    assert all(type(o.geometry).__name__ != "BVHModelOBBRSS"
               for o in robot.collision_model.geometryObjects)
    meshes = hqp.Robot.from_urdf(example_robot_urdf(hr.URDF), floating_base=True,
                                 collision="mesh")
    a, b = "torso_2_link_0", "arm_right_2_link_0"
    for model in (meshes.collision_model, robot.collision_model):
        model.addCollisionPair(pin.CollisionPair(model.getGeometryId(a), model.getGeometryId(b)))
    d = []
    for r in (meshes, robot):
        gdata = pin.GeometryData(r.collision_model)
        pin.computeDistances(r.model, r.model.createData(), r.collision_model, gdata, q0)
        d.append(gdata.distanceResults[-1].min_distance)
    assert 0.0 < d[1] <= d[0] + 1e-9


@pytest.mark.parametrize("name", ["reachable", "out of reach"])
def test_level_one_holds_at_every_step(name, runs, hr):
    """At every step: feet within 1e-6 m / rad of their start, the CoM (pinocchio) inside the
    support polygon with its margin (less 1e-6 m), every SRDF pair at least min_distance
    apart less 1e-6 m (pin.computeDistances; the scheme holds the clearance rows to 1e-6,
    -8.9e-7 is reached), joint limits held, nothing NaN."""
    run = runs[name]
    assert np.all(np.isfinite(run.qs))
    assert run.feet.max() < 1e-6
    assert run.support.min() > -1e-6
    assert run.clearance.min() > -1e-6
    assert run.limits.max() <= 1e-9


def test_reachable_target_is_reached_by_bending_and_leaning(runs, talos, hr):
    """The gripper reaches the low, far target (below 0.1 mm), which needs the whole body:
    the base (pelvis) moves and drops, the CoM drops and shifts toward the hand."""
    robot, q0, _, _ = talos
    run = runs["reachable"]
    assert run.hand[0] > 0.4 and run.hand[-1] < 1e-4
    q = run.qs[-1]
    base = robot.difference(q0, q)[:3]
    assert base[2] < -0.1  # the pelvis drops by more than 10 cm
    assert robot.com(q)[1] < robot.com(q0)[1] - 0.05  # the CoM moves toward the right hand


def test_unreachable_target_is_stretched_toward(runs, hr):
    """Out of reach: the hand error falls by more than 40 cm to a standstill (last 20 steps
    within 1e-5 m), ending with the CoM on the edge of its margin (the lean is limited by
    the support polygon), feet and clearance still held."""
    run = runs["out of reach"]
    assert run.hand[-1] < run.hand[0] - 0.4
    assert np.ptp(run.hand[-20:]) < 1e-5
    assert run.hand[-1] > 0.3  # truly out of reach
    assert abs(run.support[-1]) < 1e-6


def test_fixed_trust_region_ends_in_a_cycle(hr, talos):
    """Out of reach with a fixed 0.05 rad trust region, some joint still swings by the whole
    region at every step after 100 steps; the adaptive region settles it (below 1.1e-3)."""
    robot, q0, srdf, check = talos
    fixed = hr.reach(robot, q0, srdf, hr.TARGETS["out of reach"], steps=100, adaptive=False,
                     check=check)
    assert np.abs(np.diff(fixed.qs[-3:], axis=0)).max() > 0.04


def test_adaptive_run_settles(hr, runs):
    """With the adaptive trust region no joint moves more than twice the region's floor
    (``MIN_JOINT_STEP``, 1e-3 rad) in the last steps, against the whole 0.05 rad of the fixed
    region's cycle. The region ends at its floor or one halving above it (1e-3 / 1.56e-3 rad
    measured on the reachable run): a lower level's joints still turn back by the region's
    size without turning the whole step back, which is what halves it, so which of the two
    depends on rounding-level differences of the held corrections."""
    for run in runs.values():
        assert np.abs(np.diff(run.qs[-3:], axis=0)).max() < 2 * hr.MIN_JOINT_STEP + 1e-12
        assert run.radius.max() <= 0.05 + 1e-12


def test_without_holding_the_feet_drift(hr, talos):
    """The step is exact on the feet to first order only: without the scheme's holding
    (``hold=False``) the feet drift far beyond 1e-6 (the holding is what keeps them)."""
    robot, q0, srdf, check = talos
    run = hr.reach(robot, q0, srdf, hr.TARGETS["reachable"], steps=5, hold=False,
                   check=check)
    assert run.feet.max() > 1e-5


def test_script_writes_the_animation(tmp_path, hr):
    """The script runs headless, prints both reaches and writes a non-empty HTML file."""
    out = tmp_path / "humanoid.html"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--steps", "6", "--html", str(out)],
                          capture_output=True, text=True, timeout=300, check=True)
    assert "reachable:" in proc.stdout and "out of reach:" in proc.stdout, proc.stdout
    assert out.stat().st_size > 100_000
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in text


def test_readme_whole_body_example_runs(hr):
    """The README's floating-base example runs: feet held, CoM inside its margin, hand there."""
    import re

    text = (REPO / "README.md").read_text(encoding="utf-8")
    code = re.findall(r"## Whole-body robots\n\n```python\n(.*?)```", text, re.S)[0]
    env: dict = {}
    exec(compile(code, "README.md", "exec"), env)
    robot, q = env["robot"], env["q"]
    robot.update(q)
    assert max(np.abs(f.evaluate(robot).error).max() for f in env["feet"]) < 1e-6
    assert env["support"].distances(robot).min() > 0.03 - 1e-6
    assert np.linalg.norm(env["hand"].evaluate(robot).error) < 1e-3
    assert np.linalg.norm(robot.difference(robot.neutral(), q)[:6]) > 1e-2  # the base moved
