"""hqp.step_batch: many independent schemes stepped in one call, across threads.

Eight schemes on two robots (the manikin and a 7-dof arm, four copies each,
different targets), stepped in closed loops serially (``threads=1``) and on
two threads: every result — δq, status, executor, level reports, warm start,
next configuration — is bit-identical. Schemes sharing state are refused
before anything steps.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import hqp
import hqp.human
from hqp.errors import ConcurrentUseError, ConfigurationError, InvalidInputError, NonFiniteError
from hqp.robot import example_robot_urdf

STEPS = 40


def _panda() -> hqp.Robot:
    path = example_robot_urdf("panda_description/urdf/panda.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path, geometry=False)


def _manikin_scheme(robot, q, rng):
    palm = robot.frame_pose(q, "right_palm").translation
    T = hqp.make_task("translation", "right_palm", target=palm + rng.uniform(-0.2, 0.2, 3))
    O = hqp.make_task("orientation", "right_hand",
                      target=pin.exp3(rng.uniform(-0.8, 0.8, 3))
                      @ robot.frame_pose(q, "right_hand").rotation)
    G = hqp.make_task("gaze", "head", target=palm + [0.3, 0.0, 0.0])
    return hqp.make_scheme("hqp", robot, [[T], [O], [G]]), (T, O, G)


def _panda_scheme(robot, q, rng):
    hand = robot.frame_pose(q, "panda_hand")
    T = hqp.make_task("translation", "panda_hand",
                      target=hand.translation + rng.uniform(-0.4, 0.4, 3))
    O = hqp.make_task("orientation", "panda_hand",
                      target=pin.exp3(rng.uniform(-0.5, 0.5, 3)) @ hand.rotation)
    P = hqp.make_task("posture", target=q)
    return hqp.make_scheme("hqp", robot, [[T], [O], [P]]), (T, O, P)


def _fleet(seed: int, n: int = 8, panda=_panda, panda_scheme=_panda_scheme):
    """``n`` schemes (manikins and pandas in turn), each on its own robot, and their q."""
    rng = np.random.default_rng(seed)
    manikin, arm = hqp.human.manikin(), panda()
    schemes, tasks, qs = [], [], []
    for i in range(n):
        base, make = (manikin, _manikin_scheme) if i % 2 == 0 else (arm, panda_scheme)
        robot = base.copy()
        q = (hqp.human.rest_configuration(robot) if base is manikin
             else np.clip(pin.neutral(robot.model), robot.lower + 0.3, robot.upper - 0.3))
        scheme, ts = make(robot, q, rng)
        schemes.append(scheme)
        tasks.append(ts)
        qs.append(q)
    return schemes, tasks, qs


def _run(threads: int, seed: int = 3):
    schemes, tasks, qs = _fleet(seed)
    history = []
    for k in range(STEPS):
        for ts in tasks:  # the targets move every step
            ts[0].set_target(ts[0].target + 0.002 * np.array([np.sin(k / 5), np.cos(k / 7), 0]))
        results = hqp.step_batch(schemes, qs, threads=threads)
        qs = [s.robot.integrate(q, r.dq) for s, q, r in zip(schemes, qs, results, strict=True)]
        history.append((results, [q.copy() for q in qs]))
    return schemes, history


def test_two_threads_give_the_serial_results_bit_for_bit():
    _, serial = _run(1)
    schemes, threaded = _run(2)
    assert all(s.warm is not None for s in schemes)
    executors = set()
    for k, ((rs, qs), (rt, qt)) in enumerate(zip(serial, threaded, strict=True)):
        for i, (a, b) in enumerate(zip(rs, rt, strict=True)):
            where = f"step {k}, scheme {i}"
            assert np.array_equal(a.dq, b.dq), where
            assert np.array_equal(qs[i], qt[i]), where
            assert (a.status, a.executor) == (b.status, b.executor), where
            executors.add(b.executor)
            assert np.array_equal(a.warm.working, b.warm.working), where
            assert np.array_equal(a.warm.lengths, b.warm.lengths), where
            for la, lb in zip(a.levels, b.levels, strict=True):
                assert (la.name, la.rank, la.status, la.active_bounds, la.residual) == \
                    (lb.name, lb.rank, lb.status, lb.active_bounds, lb.residual), where
                assert np.array_equal(la.singular_values, lb.singular_values), where
    assert any(e.startswith("native (fused step") for e in executors), executors


def test_a_batch_is_the_schemes_own_steps():
    schemes, _, qs = _fleet(5)
    twins, _, _ = _fleet(5)
    batch = hqp.step_batch(schemes, qs, threads=2)
    for scheme, twin, q, result in zip(schemes, twins, qs, batch, strict=True):
        alone = twin.step(q)
        assert np.array_equal(result.dq, alone.dq)
        # the robot is at q afterwards, as after Scheme.step
        fid = scheme.robot.frame_id("right_palm" if scheme.robot.nq == 23 else "panda_hand")
        assert np.array_equal(scheme.robot.frame_placement(fid).homogeneous,
                              twin.robot.frame_placement(fid).homogeneous)


def test_shared_state_is_refused_before_anything_steps():
    schemes, tasks, qs = _fleet(7)
    shared_task = hqp.make_scheme("hqp", schemes[2].robot.copy(), [[tasks[2][0]]])
    with pytest.raises(ConcurrentUseError, match=r"schemes\[2\] and schemes\[8\] share a task"):
        hqp.step_batch([*schemes, shared_task], [*qs, qs[2]])
    own = hqp.make_scheme("hqp", schemes[0].robot,
                          [[hqp.make_task("translation", "right_palm", target=[0.4, 0, 0.1])]])
    with pytest.raises(ConcurrentUseError, match=r"schemes\[0\] and schemes\[8\] share a robot"):
        hqp.step_batch([*schemes, own], [*qs, qs[0]])
    with pytest.raises(ConcurrentUseError, match=r"schemes\[1\] and schemes\[2\] share a scheme"):
        hqp.step_batch([schemes[0], schemes[1], schemes[1]], qs[:3], threads=1)
    assert all(s.warm is None for s in schemes)  # nothing stepped


def test_bad_input_is_refused_and_leaves_every_scheme_untouched():
    schemes, _, qs = _fleet(9)
    bad = list(qs)
    bad[5] = np.full_like(qs[5], np.nan)
    with pytest.raises(NonFiniteError, match=r"qs\[5\]"):
        hqp.step_batch(schemes, bad)
    bad[5] = qs[5][:-1]
    with pytest.raises(ConfigurationError, match=r"qs\[5\]"):
        hqp.step_batch(schemes, bad)
    with pytest.raises(InvalidInputError, match="one configuration per scheme"):
        hqp.step_batch(schemes, qs[:7])
    for threads in (0, -1, 1.5, True, "2"):
        with pytest.raises(InvalidInputError, match="threads"):
            hqp.step_batch(schemes, qs, threads=threads)
    with pytest.raises(InvalidInputError, match="schemes built on a robot"):
        hqp.step_batch([schemes[0], "hqp"], qs[:2])
    assert all(s.warm is None and s.dq_prev is None for s in schemes)
    assert hqp.step_batch([], [], threads=2) == []
