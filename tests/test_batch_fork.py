"""A batch in a process forked after a batch ran: the child's batches run and agree."""

from __future__ import annotations

import multiprocessing
import sys

import numpy as np
import pytest

import hqp

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="fork is POSIX")


def _schemes(n: int) -> tuple[list[hqp.Scheme], list[np.ndarray]]:
    schemes, qs = [], []
    for k in range(n):
        robot = hqp.human.manikin()
        q = hqp.human.rest_configuration(robot)
        hand = robot.frame_pose(q, "right_palm").translation + [0.05, -0.02 * k, 0.03]
        task = hqp.make_task("translation", "right_palm", target=hand)
        schemes.append(hqp.make_scheme("hqp", robot, [[task]]))
        qs.append(q)
    return schemes, qs


def _batch_dq(threads: int) -> list[bytes]:
    schemes, qs = _schemes(4)
    return [r.dq.tobytes() for r in hqp.step_batch(schemes, qs, threads=threads)]


def _child(queue) -> None:
    queue.put(_batch_dq(2))


def test_a_forked_child_runs_its_batches() -> None:
    parent = _batch_dq(2)  # the pool's workers exist in the parent before the fork
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_child, args=(queue,))
    child.start()
    got = queue.get(timeout=120)
    child.join(timeout=60)
    assert child.exitcode == 0
    assert got == parent == _batch_dq(1)
