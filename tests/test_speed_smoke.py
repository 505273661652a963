"""Smoke test of the speed benchmark: a tiny run writes its tables.

No timing assertions: the times depend on the machine and its load.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

import hqp
import hqp.human
from hqp_benchmarks import speed
from hqp_benchmarks.speed import batch, chain, look_at, problems, profile, solvers
from hqp_benchmarks.speed import floor as speed_floor

STEPS = 30


def test_quick_run_writes_the_tables(tmp_path, capsys):
    rc = speed.main(["--quick", "--steps", str(STEPS), "--warmup", "5", "--out", str(tmp_path)])
    assert rc == 0

    md = (tmp_path / "speed.md").read_text(encoding="utf-8")
    for heading in ("## Machine", "## One problem, every solver", "## Targets",
                    "## Growth with the number of levels", "## Growth with the number of dof",
                    "## How far hqp is from the floor", "## Batches (`hqp.step_batch`)",
                    "## What limits them"):
        assert heading in md
    assert f"### {problems.ARM}" in md and f"| {problems.ARM} |" in md  # its floor row
    for row in ("| stack |", "| hqp |", "| global |", "| placo |", "| pink (daqp) |"):
        assert row in md

    with open(tmp_path / "speed.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert {r["section"] for r in rows} == {"main", "levels", "dof"}
    main = [r for r in rows if r["section"] == "main"]
    for solver in ("stack", "hqp", "global", "placo", "pink (daqp)"):
        ours = [r for r in main if r["solver"] == solver]
        # the free reach, the reach at the limits and the 7-dof arm
        assert [r["case"] for r in ours][2:] == [problems.ARM] and len(ours) == 3
        for r in ours:
            assert r["status"] == "ok"
            assert int(r["steps"]) == STEPS
            assert float(r["median_us"]) > 0 and float(r["cpu_median_us"]) > 0
            if not (solver == "global" and r["case"] == problems.ARM):
                # it tracks (a loose sanity bound; global's one weighted level trades the
                # arm's hand position for its posture)
                assert float(r["pos_err_mm"]) < 50, (solver, r["case"])
    arm = [r for r in main if r["case"] == problems.ARM]
    assert {int(r["nv"]) for r in arm} == {7}
    # hqp's floor: the native step alone, and the cascade inside it (both measured; how
    # they compare is a timing, which a loaded machine may invert)
    for r in rows:
        if r["solver"] == "hqp" and r["section"] in ("main", "levels"):
            assert float(r["floor_cascade_us"]) > 0 and float(r["floor_step_us"]) > 0, r
        elif r["solver"] != "hqp":
            assert r["floor_step_us"] == r["floor_cascade_us"] == ""
    levels = [r for r in rows if r["section"] == "levels" and r["solver"] == "hqp"]
    assert [int(r["case"]) for r in levels] == [1, 2, 3, 4, 5, 6]
    dof = {int(r["nv"]) for r in rows if r["section"] == "dof"}
    assert {23, 60} <= dof

    with open(tmp_path / "speed_profile.csv", newline="", encoding="utf-8") as f:
        phases = list(csv.DictReader(f))
    assert {r["scheme"] for r in phases} >= {"stack", "hqp"}
    assert {r["phase"] for r in phases} >= {text for _key, text in profile.PHASES}

    out = capsys.readouterr().out
    assert "median µs" in out and "where the step goes" in out
    assert "1 thread(s)" in out and "2 thread(s)" in out


def test_batch_section_counts_every_scheme_step():
    problem = problems.manikin_problem(40).with_levels(3)
    run = batch.run_batch(problem, batch_steps=6, warmup=2, rounds=2, schemes=3)
    assert run.batch_steps == 6 and run.executors == {"native (fused step)"}
    for threads in batch.THREADS:
        assert sum(run.steps[threads]) == 18 and run.rate(threads) > 0


def test_floor_times_the_native_step_and_its_cascade():
    problem = problems.arm_problem(40)
    if problem is None:
        pytest.skip("example-robot-data is not installed")
    floor = speed_floor.measure_floor(solvers.hqp_factory(problem), steps=5, warmup=3)
    assert floor.reason == "" and len(floor.step_ns) == 5 and len(floor.cascade_ns) == 5
    # Both measured (no comparison of the two: they are separate calls, and on a loaded
    # machine either can take longer).
    assert floor.median("cascade") > 0 and floor.median("step") > 0
    pipeline = speed_floor.measure_floor(
        lambda: solvers.HqpRunner(problem, "hqp", "hqp", time_budget=1e9), steps=2, warmup=1)
    assert pipeline.reason and not pipeline.step_ns  # no fused step: no floor


def test_profile_phases_come_from_the_schemes_timing_hook():
    """A short profile of stack: the hook's phases, all timed (q ⊕ δq is the step's own)."""
    problem = problems.manikin_problem(40).with_levels(3)
    prof = profile.profile_scheme("stack", solvers.stack_factory(problem), steps=10, warmup=5,
                                  top=5)
    keys = [key for key, _text in profile.PHASES]
    assert set(hqp.timing.PHASES) <= set(keys) and "integrate" not in keys
    assert list(prof.phases) == [k for k in keys if k in prof.phases]  # step order
    for phase in ("kinematics", "assemble", "limits", "solve"):
        assert prof.phases[phase] > 0, phase
    assert prof.phases["qp"] == 0.0  # stack solves no QP
    assert prof.timed_mean > 0 and prof.plain_mean > 0 and prof.steps == 10
    assert prof.qp_fraction == 0.0 and len(prof.top) == 5


def test_runner_sets_only_the_scheme_timer_and_moves_to_q_next():
    problem = problems.manikin_problem(20).with_levels(3)
    runner = solvers.hqp_factory(problem)()
    timer = hqp.StepTimer()
    runner.time_phases(timer)
    assert runner.scheme.timer is timer
    for _ in range(3):
        q = runner.q
        runner.step()
        np.testing.assert_array_equal(runner.q, runner.robot.integrate(q, runner.result.dq))
    assert timer.steps == 3 and "integrate" not in timer.calls
    assert set(timer.total_ns) >= set(hqp.timing.PHASES)
    assert timer.total_ns["assemble"] > 0 and timer.total_ns["solve"] > 0
    runner.time_phases(None)
    runner.step()
    assert timer.steps == 3 and runner.scheme.timer is None


def test_options():
    args = speed.parse_args(["--quick"])
    assert (args.steps, args.warmup, args.rounds) == (200, 20, 4)
    args = speed.parse_args(["--steps", "2500", "--only", "table", "--only", "profile"])
    assert args.steps == 2500 and args.warmup == 200 and args.sections == ("table", "profile")


def test_chain_model_matches_its_urdf():
    """The 60-dof chain built in pinocchio and the URDF given to placo are one model."""
    import pinocchio as pin

    model = chain.chain_model(60)
    other = pin.buildModelFromXML(chain.chain_urdf(60))
    assert (model.nq, model.nv) == (other.nq, other.nv) == (60, 60)
    q = np.random.default_rng(0).uniform(-1.0, 1.0, 60)
    poses = []
    for m in (model, other):
        data = m.createData()
        pin.framesForwardKinematics(m, data, q)
        poses.append([data.oMf[m.getFrameId(name)] for name in ("tip", "eye")])
    for a, b in zip(*poses, strict=True):
        assert np.allclose(a.homogeneous, b.homogeneous, atol=1e-12)


def test_look_at_task_jacobian_matches_finite_differences():
    """The pink look-at task used as pink's gaze has the Jacobian of its error."""
    pink = pytest.importorskip("pink")
    import hqp

    robot = hqp.human.manikin()
    q = hqp.human.rest_configuration(robot)
    task = look_at.LookAtTask("head", cost=1.0, roll=0.1)
    task.set_target([0.5, -0.2, 0.1])

    def at(qq):
        return pink.Configuration(robot.model, robot.model.createData(), qq)

    J = task.compute_jacobian(at(q))
    h = 1e-6
    fd = np.column_stack([(task.compute_error(at(q + h * e)) - task.compute_error(at(q - h * e)))
                          / (2 * h) for e in np.eye(robot.nv)])
    assert np.allclose(J, fd, atol=1e-6)


def test_hierarchies_section_splits_each_call():
    """The hierarchies section times the whole call, the core's call alone and the cascade
    alone (``_core.time_hqp``) for every timed call, and reports the split."""
    from hqp.executors.native import _core
    from hqp_benchmarks.speed import hierarchies

    run = hierarchies.run_family(hierarchies.FAMILIES[0], count=3, repeats=2, seed=5)
    assert run.problems == 3 and not run.errors and run.worst_gap < 1e-9
    assert len(run.times_ns) == len(run.core_ns) == len(run.cascade_ns) == 6
    assert min(run.core_ns) > 0 and min(run.cascade_ns) > 0
    lines = "\n".join(hierarchies.report_lines([run], "test"))
    assert "| family | whole call µs | core call alone µs | cascade alone µs |" in lines
    assert "| small | " in lines.split("Where the time goes")[1]
    args = (*hierarchies._hqp_arguments(hqp.StepProblem.from_levels(
        hierarchies.random_hierarchy(np.random.default_rng(1), hierarchies.FAMILIES[0]))),
        hierarchies.NO_WARM_START.working, hierarchies.NO_WARM_START.lengths, 0.0,
        hierarchies.TOLERANCES)
    times = _core.time_hqp(*args, 3)
    assert len(times) == 3 and min(times) > 0
    with pytest.raises(ValueError, match="repeats"):
        _core.time_hqp(*args, 0)
