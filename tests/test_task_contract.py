"""The plugin contract, checked on every registered task and two robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import hqp

TASKS = hqp.available_tasks()
ROBOTS = ["manikin", "ur5"]
N_CONFIGURATIONS = 10


def make_example(name, robot, rng):
    task = hqp.task_class(name).example(robot, rng)
    assert task is not None, (
        f"task plugin {name!r} does not implement Task.example(robot, rng); the contract "
        "test needs it to build an instance"
    )
    task.bind(robot)
    return task


def numeric_jacobian(robot, task, q, h=1e-6):
    J = np.zeros((task.dim, robot.nv))
    for k in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[k] = h
        robot.update(pin.integrate(robot.model, q, dq))
        plus = task.compute(robot).error
        robot.update(pin.integrate(robot.model, q, -dq))
        minus = task.compute(robot).error
        J[:, k] = (plus - minus) / (2 * h)
    return J


def test_builtin_tasks_are_registered():
    """The five built-in tasks are discovered through the entry-point group."""
    assert {"translation", "orientation", "gaze", "posture", "half_space"} <= set(TASKS)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", TASKS)
def test_shapes_and_finite(name, robot_name, request, rng):
    """error is (m,), the Jacobian (m, nv), both finite, at random configurations."""
    robot = request.getfixturevalue(robot_name)
    task = make_example(name, robot, rng)
    for _ in range(N_CONFIGURATIONS):
        robot.update(robot.random_configuration(rng, margin=0.05))
        term = task.evaluate(robot)
        assert term.error.shape == (task.dim,)
        assert term.jacobian.shape == (task.dim, robot.nv)
        assert np.all(np.isfinite(term.error)) and np.all(np.isfinite(term.jacobian))


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", TASKS)
def test_compute_into_writes_what_compute_returns(name, robot_name, request, rng):
    """compute_into (the step loop's call) writes compute's error and Jacobian, exactly,
    into strided row views like the stacked level buffers', and returns its bounds."""
    robot = request.getfixturevalue(robot_name)
    task = make_example(name, robot, rng)
    for _ in range(N_CONFIGURATIONS):
        robot.update(robot.random_configuration(rng, margin=0.05))
        term = task.compute(robot)
        m = task.dim
        e_all, J_all = np.full(m + 4, np.nan), np.full((m + 4, robot.nv), np.nan)
        bounds = task.compute_into(robot, e_all[2:2 + m], J_all[2:2 + m])
        np.testing.assert_array_equal(e_all[2:2 + m], term.error)
        np.testing.assert_array_equal(J_all[2:2 + m], term.jacobian)
        assert np.all(np.isnan(e_all[:2])) and np.all(np.isnan(J_all[2 + m:]))
        for got, expected in zip(bounds, (term.lower, term.upper), strict=True):
            assert (got is None) == (expected is None)
            if got is not None:
                np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", TASKS)
def test_jacobian_matches_finite_differences(name, robot_name, request, rng):
    """J equals central finite differences of e through pin.integrate, at 10 configurations."""
    robot = request.getfixturevalue(robot_name)
    task = make_example(name, robot, rng)
    for _ in range(N_CONFIGURATIONS):
        q = robot.random_configuration(rng, margin=0.05)
        robot.update(q)
        J = task.compute(robot).jacobian
        J_num = numeric_jacobian(robot, task, q)
        scale = max(1.0, np.abs(J).max())
        np.testing.assert_allclose(J, J_num, atol=1e-6 * scale, rtol=0,
                                   err_msg=f"{name} on {robot_name}")


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", TASKS)
def test_zero_error_at_target(name, robot_name, request, rng):
    """After set_target_from_configuration(q), the error at q is zero."""
    robot = request.getfixturevalue(robot_name)
    task = make_example(name, robot, rng)
    q = robot.random_configuration(rng, margin=0.05)
    task.set_target_from_configuration(robot, q)
    robot.update(q)
    np.testing.assert_allclose(task.compute(robot).error, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", TASKS)
def test_repr_names_the_class(name, manikin, rng):
    """repr shows the class and its gain and weight."""
    text = repr(make_example(name, manikin, rng))
    assert hqp.task_class(name).__name__ in text and "gain=" in text and "weight=" in text


@pytest.mark.parametrize("name", TASKS)
def test_invalid_gain_and_weight_rejected(name, manikin, rng):
    """gain outside (0, 1] or weight <= 0 raises TaskDefinitionError."""
    task = make_example(name, manikin, rng)
    with pytest.raises(hqp.TaskDefinitionError, match="gain"):
        task.gain = 0.0
    with pytest.raises(hqp.TaskDefinitionError, match="weight"):
        task.weight = -1.0
    assert task.gain > 0 and task.weight > 0  # unchanged after the failed sets
