"""hqp.step_batch when every scheme takes the fused step: one native batch of steps.

The Python before each native call runs for every scheme, the steps are
queued on one native batch whose threads run them with the GIL released,
and the results are built in order while the later steps run. The results
must be the serial steps bit for bit; a scheme whose fused step hands the
step back to the pipeline (a gaze target at the eye) raises as its own step
would, after the others stepped; a batch with a scheme that runs the
pipeline takes the per-thread path.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_batch import _fleet as fleet

import hqp
import hqp.batch
import hqp.human
from hqp.errors import TaskDefinitionError
from hqp.executors.native.step import EXECUTOR, EXECUTOR_HELD
from hqp.robot import example_robot_urdf

STEPS = 30


def _panda() -> hqp.Robot:
    path = example_robot_urdf("panda_description/urdf/panda.urdf")
    if path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return hqp.Robot.from_urdf(path, geometry=False,
                               locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


def _panda_scheme(robot, q, rng):
    hand = robot.frame_pose(q, "panda_hand_tcp")
    T = hqp.make_task("translation", "panda_hand_tcp",
                      target=hand.translation + rng.uniform(-0.3, 0.3, 3))
    O = hqp.make_task("orientation", "panda_hand_tcp",
                      target=pin.exp3(rng.uniform(-0.5, 0.5, 3)) @ hand.rotation)
    P = hqp.make_task("posture", target=q)
    return hqp.make_scheme("hqp", robot, [[T], [O], [P]]), (T, O, P)


def _fleet(seed: int, n: int = 7):
    """``n`` schemes (manikins and pandas without fingers in turn) that all fuse, and their q."""
    return fleet(seed, n, _panda, _panda_scheme)


class _Counting:
    """Counts the native batches made (which path the batch took)."""

    def __init__(self, run):
        self.run, self.calls = run, 0

    def __call__(self, *args):
        self.calls += 1
        return self.run(*args)


def _run(threads: int, monkeypatch=None, seed: int = 4):
    schemes, tasks, qs = _fleet(seed)
    history = []
    for k in range(STEPS):
        for i, ts in enumerate(tasks):
            if (k + i) % 3:  # some targets move, some stay
                ts[0].set_target(ts[0].target + 0.004 * np.array(
                    [np.sin(k / 5), np.cos(k / 7), 0.5]))
        results = hqp.step_batch(schemes, qs, threads=threads)
        qs = [s.robot.integrate(q, r.dq) for s, q, r in zip(schemes, qs, results, strict=True)]
        history.append((results, [q.copy() for q in qs]))
    return schemes, history


@pytest.mark.parametrize("threads", [2, 3, 7])
def test_one_native_call_gives_the_serial_results_bit_for_bit(threads, monkeypatch):
    counting = _Counting(hqp.batch._kinematics.StepBatch)
    monkeypatch.setattr(hqp.batch._kinematics, "StepBatch", counting)
    _, serial = _run(1)
    assert counting.calls == 0
    _, batched = _run(threads)
    assert counting.calls == STEPS
    for k, ((rs, qs), (rb, qb)) in enumerate(zip(serial, batched, strict=True)):
        for i, (a, b) in enumerate(zip(rs, rb, strict=True)):
            where = f"step {k}, scheme {i}"
            assert b.executor == a.executor and b.executor in (EXECUTOR, EXECUTOR_HELD), where
            assert np.array_equal(a.dq, b.dq), where
            assert np.array_equal(qs[i], qb[i]), where
            assert a.status == b.status, where
            assert np.array_equal(a.warm.working, b.warm.working), where
            assert np.array_equal(a.warm.lengths, b.warm.lengths), where
            assert np.array_equal(a.problem.J, b.problem.J), where
            for la, lb in zip(a.levels, b.levels, strict=True):
                assert (la.name, la.rank, la.status, la.active_bounds, la.residual) == \
                    (lb.name, lb.rank, lb.status, lb.active_bounds, lb.residual), where
                assert np.array_equal(la.singular_values, lb.singular_values), where


def test_a_pipeline_scheme_sends_the_batch_to_the_threads(monkeypatch):
    counting = _Counting(hqp.batch._kinematics.StepBatch)
    monkeypatch.setattr(hqp.batch._kinematics, "StepBatch", counting)
    schemes, _, qs = _fleet(6, n=4)
    twins, _, _ = _fleet(6, n=4)
    schemes[1].timer = twins[1].timer = hqp.StepTimer()  # the pipeline, timed
    results = hqp.step_batch(schemes, qs, threads=2)
    assert counting.calls == 0
    assert results[1].executor == "native" and results[0].executor in (EXECUTOR, EXECUTOR_HELD)
    for twin, q, result in zip(twins, qs, results, strict=True):
        assert np.array_equal(twin.step(q).dq, result.dq)


def test_a_step_handed_back_to_the_pipeline_raises_after_the_others_stepped():
    schemes, tasks, qs = _fleet(8, n=5)
    twins, twin_tasks, _ = _fleet(8, n=5)
    robot = schemes[2].robot
    eye = robot.frame_pose(qs[2], "head").translation
    for ts in (tasks[2], twin_tasks[2]):
        ts[2].set_target(eye)  # the gaze target at the eye: the fused rows fail
    with pytest.raises(TaskDefinitionError, match="coincides with the eye"):
        hqp.step_batch(schemes, qs, threads=2)
    assert schemes[2].warm is None
    for i in (0, 1, 3, 4):
        alone = twins[i].step(qs[i])
        assert np.array_equal(schemes[i].dq_prev, alone.dq), i
        assert np.array_equal(schemes[i].warm.working, alone.warm.working), i
    # the failing scheme is as it was: with a sane target it steps as its twin
    for ts in (tasks[2], twin_tasks[2]):
        ts[2].set_target(eye + [1.0, 0.0, 0.0])
    again = hqp.step_batch(schemes, qs, threads=2)
    assert np.array_equal(again[2].dq, twins[2].step(qs[2]).dq)


def test_the_native_batch_refuses_a_second_read_and_another_thread():
    """Misuse of the native batch raises (no crash, no deadlock) and frees the handles."""
    import threading

    from hqp.executors.native import _kinematics

    schemes, _, qs = _fleet(3, n=2)
    schemes[0].step(qs[0])  # builds the fused step
    fused = schemes[0]._fused_step()
    handle = fused.prepared(schemes[0])
    batch = _kinematics.StepBatch(1)
    index = batch.submit(handle, fused.arguments(schemes[0], qs[0]))
    with pytest.raises(ValueError, match="appears twice"):
        batch.submit(handle, fused.arguments(schemes[0], qs[0]))
    failed = []

    def other_thread():
        try:
            batch.wait(index)
        except RuntimeError as exc:
            failed.append(str(exc))

    worker = threading.Thread(target=other_thread)
    worker.start()
    worker.join()
    assert failed and "thread that made it" in failed[0]
    assert batch.wait(index)[0] == 0  # run, not handed back
    with pytest.raises(RuntimeError, match="read once"):
        batch.wait(index)
    with pytest.raises(IndexError):
        batch.wait(index + 1)
    batch.stop()
    schemes[0].step(qs[0])  # the handle is free again: the scheme steps
