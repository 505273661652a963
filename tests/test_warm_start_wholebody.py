"""Warm start on a whole-body step: a reused scheme and a cold one give the same δq.

Talos standing with the whole-body stack of the robustness benchmark (feet,
support polygon and self-collision | hand toward an out-of-reach target |
gaze | posture), at the scheme's defaults. Each step is solved twice at the
same configuration and previous step: warm (as a control loop runs it) and
with the warm start dropped; the cold answer is also checked against the
numpy reference executor.
"""

from __future__ import annotations

import numpy as np
import pytest

import hqp

wholebody = pytest.importorskip("hqp_benchmarks.robustness.wholebody")


@pytest.mark.xfail(strict=True, reason=(
    "known defect: on the third and fourth step the warm step's hand level ends 1.6e-7 above "
    "its optimum (reported 'optimal'), δq 1.7e-5 rad from the cold and reference answers on "
    "the same problem; the native core's solve_hqp alone on that problem reproduces it with "
    "the step's warm start (suspect: the warm point's KKT acceptance in active_set.hpp)"))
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
    q, worst = q0.copy(), []
    for _ in range(4):
        prev = scheme.dq_prev
        warm = scheme.step(q)
        warm_next = scheme.warm
        scheme.dq_prev, scheme.warm = prev, None
        cold = scheme.step(q)
        reference.dq_prev = prev
        exact = reference.step(q)
        assert np.max(np.abs(cold.dq - exact.dq)) < 1e-9
        worst.append(float(np.max(np.abs(warm.dq - cold.dq))))
        scheme.dq_prev, scheme.warm = warm.dq, warm_next
        q = robot.integrate(q, warm.dq)
    assert max(worst) < 1e-9, worst
