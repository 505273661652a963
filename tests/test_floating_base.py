"""Floating-base robots (Talos from example-robot-data with a free-flyer), collision geometry,
the centre of mass, MJCF loading, and pickling."""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_pose

import hqp
from hqp.limits import StepBounds
from hqp.robot import example_robot_urdf

TALOS = "talos_data/robots/talos_reduced.urdf"
GRIPPERS = ["gripper_left_joint", "gripper_right_joint"]


def talos_path() -> str:
    path = example_robot_urdf(TALOS)
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return path


@pytest.fixture(scope="module")
def talos() -> hqp.Robot:
    return hqp.Robot.from_urdf(talos_path(), floating_base=True)


def test_free_flyer_dimensions_and_unbounded_base(talos):
    """nq = nv + 1, the base's 7 q entries unbounded (quaternion too), the legs bounded;
    StepBounds leaves the base's 6 tangent dims free and bounds every other dof."""
    assert talos.floating_base and talos.nq == talos.nv + 1
    assert talos.model.joints[1].shortname() == "JointModelFreeFlyer"
    assert np.all(np.isneginf(talos.lower[:7])) and np.all(np.isposinf(talos.upper[:7]))
    assert np.all(np.isfinite(talos.lower[7:])) and np.all(np.isfinite(talos.upper[7:]))
    bounds = StepBounds(talos, dt=0.01)
    q = talos.neutral()
    lo, hi = bounds(q)
    assert np.all(np.isneginf(lo[:6])) and np.all(np.isposinf(hi[:6]))
    assert np.all(np.isfinite(lo[6:])) and np.all(np.isfinite(hi[6:]))
    assert np.all(lo <= 0) and np.all(hi >= 0)


def test_random_and_checked_configurations(talos, rng):
    """random_configuration gives a unit quaternion and a finite base; check_configuration
    refuses a quaternion of the wrong norm, saying how to fix it."""
    for _ in range(20):
        q = talos.random_configuration(rng, margin=0.05)
        assert np.all(np.isfinite(q)) and abs(np.linalg.norm(q[3:7]) - 1) < 1e-12
        assert np.all(np.abs(q[:3]) <= 1.0)
        assert np.all(talos.limit_violation(q) == 0)
        talos.check_configuration(q)
    bad = q.copy()
    bad[3:7] *= 2.0
    with pytest.raises(hqp.errors.ConfigurationError, match="normalise"):
        talos.check_configuration(bad)


def test_collision_geometry_loaded_and_placed(talos, rng):
    """The COLLISION geometry (52 meshes) is loaded through the default package folders, and
    collision_data is placed at the last update (same as pin.updateGeometryPlacements)."""
    geom = talos.collision_model
    assert isinstance(geom, pin.GeometryModel) and geom.ngeoms > 10
    q = talos.random_configuration(rng)
    talos.update(q)
    gd = talos.collision_data
    ref = pin.GeometryData(geom)
    pin.updateGeometryPlacements(talos.model, talos.model.createData(), geom, ref, q)
    for k in range(geom.ngeoms):
        assert np.allclose(gd.oMg[k].homogeneous, ref.oMg[k].homogeneous, atol=1e-12)
    q2 = talos.random_configuration(rng)
    talos.update(q2)  # lazily re-placed at the next access
    pin.updateGeometryPlacements(talos.model, talos.model.createData(), geom, ref, q2)
    assert np.allclose(talos.collision_data.oMg[3].homogeneous, ref.oMg[3].homogeneous)


def test_missing_meshes_say_package_dirs(tmp_path):
    """A URDF whose meshes cannot be found raises ModelError naming the mesh and package_dirs;
    geometry=False skips the geometry."""
    text = open(talos_path(), encoding="utf-8").read()
    path = tmp_path / "talos.urdf"
    path.write_text(text)
    with pytest.raises(hqp.errors.ModelError, match="package_dirs") as info:
        hqp.Robot.from_urdf(path, floating_base=True)
    assert ".STL" in str(info.value)
    robot = hqp.Robot.from_urdf(path, floating_base=True, geometry=False)
    assert robot.collision_model is None and robot.collision_data is None
    share = talos_path().split("example-robot-data")[0]
    robot = hqp.Robot.from_urdf(path, floating_base=True, package_dirs=[share])
    assert robot.collision_model is not None


def test_locked_joints_reduce_geometry_consistently():
    """Locking the grippers removes two dofs; every geometry keeps its world placement."""
    full = hqp.Robot.from_urdf(talos_path(), floating_base=True)
    reduced = hqp.Robot.from_urdf(talos_path(), floating_base=True, locked_joints=GRIPPERS)
    assert reduced.nv == full.nv - 2 and reduced.floating_base
    assert reduced.collision_model.ngeoms == full.collision_model.ngeoms
    q_full = full.neutral()
    full.update(q_full)
    keep = [n for n in reduced.model.names[2:]]
    q_red = reduced.neutral()
    for name in keep:
        jf, jr = full.model.getJointId(name), reduced.model.getJointId(name)
        q_red[reduced.model.joints[jr].idx_q] = q_full[full.model.joints[jf].idx_q]
    reduced.update(q_red)
    for k in range(full.collision_model.ngeoms):
        name = full.collision_model.geometryObjects[k].name
        kr = reduced.collision_model.getGeometryId(name)
        assert np.allclose(full.collision_data.oMg[k].homogeneous,
                           reduced.collision_data.oMg[kr].homogeneous, atol=1e-12)


def test_com_against_pinocchio(talos, rng):
    """robot.com(q), robot.com() after update and com_jacobian match pinocchio's
    centerOfMass and jacobianCenterOfMass; the Jacobian matches finite differences through
    pin.integrate (base columns included)."""
    for _ in range(3):
        q = talos.random_configuration(rng)
        data = talos.model.createData()
        c_ref = pin.centerOfMass(talos.model, data, q)
        J_ref = pin.jacobianCenterOfMass(talos.model, talos.model.createData(), q)
        assert np.allclose(talos.com(q), c_ref, atol=1e-12)
        talos.update(q)
        assert np.allclose(talos.com(), c_ref, atol=1e-12)
        assert np.allclose(talos.com_jacobian(), J_ref, atol=1e-12)
        J_fd = np.zeros_like(J_ref)
        h = 1e-6
        for k in range(talos.nv):
            d = np.zeros(talos.nv)
            d[k] = h
            J_fd[:, k] = (talos.com(pin.integrate(talos.model, q, d))
                          - talos.com(pin.integrate(talos.model, q, -d))) / (2 * h)
        assert np.abs(J_fd - J_ref).max() < 1e-6
        # base translation moves the CoM one to one
        assert np.allclose(J_ref[:, :3], talos.frame_pose(q, "root_joint").rotation, atol=1e-12)


def test_pickle_and_copy_keep_base_geometry_and_pairs(rng):
    """A floating-base robot with geometry (and an added collision pair) survives pickling
    and copy(): same model, same placements, same pairs, same last update."""
    robot = hqp.Robot.from_urdf(talos_path(), floating_base=True, locked_joints=GRIPPERS)
    robot.collision_model.addCollisionPair(pin.CollisionPair(0, 20))
    q = robot.random_configuration(rng)
    robot.update(q)
    for other in (pickle.loads(pickle.dumps(robot)), robot.copy()):
        assert other.floating_base and other.nq == robot.nq
        assert np.array_equal(other.q, q)
        assert len(other.collision_model.collisionPairs) == 1
        assert other.collision_model.ngeoms == robot.collision_model.ngeoms
        for k in (0, 7, 20):
            assert np.allclose(other.collision_data.oMg[k].homogeneous,
                               robot.collision_data.oMg[k].homogeneous, atol=1e-12)
        assert np.allclose(other.com(), robot.com())


def test_from_model_and_bad_geometry():
    """from_model wraps a model and a GeometryModel; a wrong geometry type is refused."""
    model = pin.buildSampleModelManipulator()
    geom = pin.buildSampleGeometryModelManipulator(model)
    robot = hqp.Robot.from_model(model, geometry=geom)
    assert robot.collision_model is geom and not robot.floating_base
    with pytest.raises(hqp.errors.ModelError, match="GeometryModel"):
        hqp.Robot.from_model(model, geometry="meshes")


MJCF = """<mujoco model="two_links">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0 0 1">
      <freejoint name="root"/>
      <geom type="box" size="0.1 0.1 0.1" mass="2"/>
      <body name="arm" pos="0 0 0.1">
        <joint name="shoulder" type="hinge" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        <body name="hand" pos="0.3 0 0">
          <joint name="elbow" type="hinge" axis="0 1 0" range="-2 2"/>
          <geom type="sphere" size="0.04" mass="0.5"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_from_mjcf(tmp_path, rng):
    """An MJCF with a freejoint loads as a free-flyer robot with its limits and geometry;
    a frame task's Jacobian matches finite differences on it."""
    path = tmp_path / "two_links.xml"
    path.write_text(MJCF)
    robot = hqp.Robot.from_mjcf(path)
    assert robot.floating_base and robot.nv == 8 and robot.nq == 9
    assert np.allclose(robot.upper[7:], [1.5, 2.0])
    assert robot.collision_model is not None and robot.collision_model.ngeoms == 3
    from hqp.testing import check_task
    task = hqp.make_task("frame", "hand", target=random_pose(rng))
    report = check_task(task, robot, rng=rng, configurations=3)
    assert "jacobian" in report.passed
    with pytest.raises(hqp.errors.ModelError, match="does not exist"):
        hqp.Robot.from_mjcf(tmp_path / "missing.xml")
