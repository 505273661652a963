"""Warm start on a whole-body step: a reused scheme and a cold one give the same δq.

Talos standing with the whole-body stack of the robustness benchmark (feet,
support polygon and self-collision | hand toward an out-of-reach target |
gaze | posture), at the scheme's defaults. Each step is solved twice at the
same configuration and previous step: warm (as a control loop runs it) and
with the warm start dropped; the cold answer is also checked against the
numpy reference executor.

The support-polygon and self-collision rows of the first level leave it a
set of optimal points (its free-motion damping excludes inequality rows); the
levels below damp their own step from the point chosen. A warm start that
kept the optimum its guessed working set gave moved them by up to 1.7e-5 rad:
both starts must end on the level's least-norm optimum.
"""

from __future__ import annotations

import numpy as np
import pytest

import hqp

wholebody = pytest.importorskip("hqp_benchmarks.robustness.wholebody")


def test_warm_and_cold_steps_agree_on_a_standing_talos():
    spec = wholebody.ROBOTS["talos"]
    loaded = wholebody.load(spec)
    if loaded is None:
        pytest.skip("example-robot-data is not installed")
    robot, q0, srdf = loaded
    check = wholebody.Checker(robot, spec, srdf, q0)
    kind, target = next(t for t in wholebody.targets(robot, spec, q0, 2, 3,
                                                     np.random.default_rng(0)) if t[0] == "far")
    levels, _hand = wholebody.stack(robot, spec, srdf, q0, target, kind, check.excluded)
    scheme = hqp.make_scheme("hqp", robot, levels)
    reference = hqp.make_scheme("hqp", robot, levels, executor="reference")
    q, worst, warm_qps = q0.copy(), [], 0
    for _ in range(4):
        prev, started = scheme.dq_prev, scheme.warm is not None
        warm = scheme.step(q)
        warm_next = scheme.warm
        scheme.dq_prev, scheme.warm = prev, None
        cold = scheme.step(q)
        reference.dq_prev = prev
        exact = reference.step(q)
        assert np.max(np.abs(cold.dq - exact.dq)) < 1e-9
        worst.append(float(np.max(np.abs(warm.dq - cold.dq))))
        assert warm.status == cold.status
        assert [lv.residual for lv in warm.levels] == pytest.approx(
            [lv.residual for lv in cold.levels], abs=1e-12)
        warm_qps += started and any(not lv.qp_skipped for lv in warm.levels)
        scheme.dq_prev, scheme.warm = warm.dq, warm_next
        q = robot.integrate(q, warm.dq)
    assert warm_qps >= 2  # the warm start had QPs to start
    assert max(worst) < 1e-9, worst
