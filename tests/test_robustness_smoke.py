"""Smoke test of ``python -m hqp_benchmarks robustness --quick``: the files and their structure.

No timing thresholds: the benchmark measures, the test checks what it wrote.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

import hqp

robustness = pytest.importorskip("hqp_benchmarks.robustness")
from hqp_benchmarks.__main__ import main as bench_main  # noqa: E402
from hqp_benchmarks.common.robots import available_robots  # noqa: E402
from hqp_benchmarks.robustness.episodes import KINDS, draw_episode, run_episode  # noqa: E402
from hqp_benchmarks.robustness.report import ALL, COLUMNS  # noqa: E402


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("robustness")
    status = bench_main(["robustness", "--quick", "--quiet", "--workers", "0", "--out", str(out)])
    return status, out


def test_quick_run_writes_one_row_per_backend_and_robot(quick_run):
    status, out = quick_run
    assert status == 0
    with open(out / "robustness.csv", newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == COLUMNS
        rows = list(reader)
    backends, robots = hqp.plugins.available("backend"), available_robots()
    assert "manikin" in robots
    keys = [(r["backend"], r["robot"]) for r in rows]
    assert sorted(keys) == sorted((b, r) for b in backends for r in [*robots, ALL])
    for r in rows:
        steps, exceptions = int(r["steps"]), int(r["exceptions"])
        assert steps > 0 and 0 <= exceptions <= steps
        typed = sum(int(t.rsplit(":", 1)[1]) for t in r["exception_types"].split(";") if t)
        assert typed == exceptions
        assert int(r["inside_starts"]) + int(r["outside_starts"]) == int(r["episodes"])
        assert float(r["step_time_median_ms"]) <= float(r["step_time_p99_ms"])
    for b in backends:
        per_robot = [r for r in rows if r["backend"] == b and r["robot"] != ALL]
        total = next(r for r in rows if r["backend"] == b and r["robot"] == ALL)
        for col in ("episodes", "steps", "exceptions", "nan_steps", "degraded_steps"):
            assert int(total[col]) == sum(int(r[col]) for r in per_robot)
    # Every back-end ran the same episodes: the same number per robot.
    assert len({(r["robot"], r["episodes"]) for r in rows}) == len(robots) + 1


def test_quick_report_names_the_command_machine_tables_and_verdict(quick_run):
    _, out = quick_run
    text = (out / "robustness.md").read_text(encoding="utf-8")
    assert "python -m hqp_benchmarks robustness --quick" in text
    assert "## Machine" in text and "## Verdict" in text
    assert "Recommended default back-end" in text
    for b in hqp.plugins.available("backend"):
        assert f"## `{b}`" in text


def test_episodes_are_reproducible_and_cover_every_task_kind():
    a, b = draw_episode("manikin", 3, 7), draw_episode("manikin", 3, 7)
    assert a.kinds == b.kinds and (a.q0 == b.q0).all() and a.metric == b.metric
    kinds = {k for i in range(40) for k in draw_episode("manikin", 0, i).kinds}
    assert kinds == set(KINDS)
    outside = [draw_episode("manikin", 0, i).outside.size > 0 for i in range(40)]
    assert any(outside) and not all(outside)


def test_an_episode_counts_every_step_it_attempts():
    draw = draw_episode("manikin", 0, 1)
    stats = run_episode(draw, hqp.plugins.available("backend")[0], 12)
    assert stats.steps == len(stats.step_times) + sum(stats.exceptions.values())
    assert stats.steps <= 12 and (stats.steps == 12 or stats.ended_early)


def test_the_limit_counters_see_a_scheme_that_ignores_the_limits(monkeypatch):
    import hqp_benchmarks.robustness.episodes as episodes

    if "panda" not in available_robots():
        pytest.skip("example-robot-data is not installed")

    make = hqp.make_scheme
    monkeypatch.setattr(episodes.hqp, "make_scheme",
                        lambda *a, **k: make(*a, joint_limits=False, **k))
    inside = outside = False
    for i in range(10):  # panda episodes 0 and 2 leave / move further out without limits
        stats = run_episode(draw_episode("panda", 0, i), hqp.plugins.available("backend")[0], 100)
        if stats.inside_start and stats.violation_steps:
            inside = stats.violation_max > 1e-9
        if not stats.inside_start and stats.recovery_increase > 1e-9:
            outside = True
    assert inside and outside


def test_quick_report_has_the_whole_body_section(quick_run):
    """The whole-body section: a row per standing robot and step limit, in the report and in
    robustness_wholebody.csv, every check a finite number."""
    _, out = quick_run
    text = (out / "robustness.md").read_text(encoding="utf-8")
    assert "## Whole body: standing floating-base robots" in text
    with open(out / "robustness_wholebody.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert {r["max_joint_step"] for r in rows} == {"default", "0.1", "0.02"}
    assert "talos" in {r["robot"] for r in rows}
    for r in rows:
        assert int(r["steps"]) > 0
        for col in ("feet drift m", "support slack m", "clearance slack m", "p99 ms"):
            assert np.isfinite(float(r[col])), (r["robot"], col)


def test_the_totals_count_each_episode_once_per_robot_and_once_overall():
    """aggregate() on hand-made episodes: every column against numbers worked out by hand."""
    from collections import Counter

    from hqp_benchmarks.robustness.episodes import EpisodeStats
    from hqp_benchmarks.robustness.report import aggregate, ranking

    def episode(robot, backend, **kw):
        return EpisodeStats(robot, backend, 0, **kw)

    stats = [
        episode("a", "x", steps=10, exceptions=Counter({"E[s: t]": 2}), ended_early=True,
                violation_max=0.5, violation_steps=3, tangent_excess=0.2,
                tangent_excess_steps=1, step_times=np.array([1e-3, 3e-3])),
        episode("a", "x", steps=5, inside_start=False, recovery_increase=0.1,
                still_outside=True, nan=1, degraded=2, step_times=np.array([2e-3])),
        episode("b", "x", steps=7, inside_start=False, recovery_increase=1e-12,
                exceptions=Counter({"E[s: t]": 1, "F": 4}), fallbacks=3, retried=1),
        episode("a", "y", steps=10, step_times=np.array([5e-3])),
        episode("b", "y", steps=7),
    ]
    rows = aggregate(stats, ["x", "y"], ["a", "b"]).set_index(["backend", "robot"])
    a, b, total = rows.loc[("x", "a")], rows.loc[("x", "b")], rows.loc[("x", ALL)]
    assert (a.episodes, a.steps, a.exceptions, a.exception_types) == (2, 15, 2, "E[s: t]:2")
    assert (a.episodes_ended, a.degraded_steps, a.nan_steps) == (1, 2, 1)
    assert (a.inside_starts, a.outside_starts, a.still_outside_episodes) == (1, 1, 1)
    assert (a.bound_violation_max_rad, a.bound_violation_steps) == (0.5, 3)
    assert (a.recovery_worst_increase_rad, a.recovery_increase_episodes) == (0.1, 1)
    assert a.failures == 2 + 1 + 3 + 1 + 1
    assert a.step_time_median_ms == pytest.approx(2.0)
    assert (b.exception_types, b.recovery_increase_episodes) == ("E[s: t]:1;F:4", 0)
    assert (b.fallbacks, b.retried_levels, b.failures) == (3, 1, 5)
    assert b.step_time_median_ms == 0.0  # no successful step
    assert (total.episodes, total.steps, total.exceptions, total.failures) == (3, 22, 7, 13)
    assert total.exception_types == "E[s: t]:3;F:4"
    assert total.step_time_median_ms == pytest.approx(2.0)
    assert rows.loc[("y", ALL)].failures == 0
    assert list(ranking(rows.reset_index()).backend) == ["y", "x"]


def test_the_whole_body_summary_takes_the_worst_of_each_check():
    """summarize() on hand-made episodes: worst checks per robot and step limit, the goal."""
    from collections import Counter

    from hqp_benchmarks.robustness.wholebody import Episode, cells, summarize

    def ep(limit, kind, **kw):
        return Episode("r", limit, kind, **kw)

    eps = [ep(None, "near", steps=3, foot_m=1e-7, support=0.01, clearance=0.02, hand_end=0.02,
              times=[1e-3, 2e-3], cpu=[1e-3, 1e-3], statuses=Counter(ok=3)),
           ep(None, "far", steps=2, foot_m=2e-6, support=-0.5, clearance=0.01, hand_end=0.3,
              times=[4e-3], cpu=[2e-3], statuses=Counter(ok=1, degraded=1)),
           ep(0.1, "far", steps=1, hand_end=0.4, times=[0.02], cpu=[0.02],
              statuses=Counter(ok=1))]
    rows = summarize(eps)
    assert list(rows.limit) == ["default", "0.1"]
    d = rows.iloc[0]
    assert (d.episodes, d.steps, d.foot_m, d.support, d.clearance) == (2, 5, 2e-6, -0.5, 0.01)
    assert d.p50_ms == pytest.approx(2.0) and d.max_ms == pytest.approx(4.0)
    assert d.cpu_max_ms == pytest.approx(2.0)  # the CPU time's max, not the wall clock's
    assert d.p999_ms == pytest.approx(np.percentile([1.0, 2.0, 4.0], 99.9))
    assert rows.iloc[1].p999_ms == pytest.approx(20.0)  # one step: its time
    # two slow steps of 1,000: the p99 meets the goal, the p99.9 does not
    tail = summarize([ep(None, "near", steps=1000, support=0.01, clearance=0.01,
                         times=[1e-3] * 998 + [0.05] * 2, cpu=[1e-3] * 1000,
                         statuses=Counter(ok=1000))]).iloc[0]
    assert tail.p99_ms == pytest.approx(1.0) and tail.p999_ms > 10.0
    assert tail.goal == "missed: p99.9"
    assert d.near_end_cm == pytest.approx(2.0) and d.far_end_cm == pytest.approx(30.0)
    assert d.statuses == "degraded 1, ok 4"
    assert d.goal == "missed: feet m, support"
    assert rows.iloc[1].goal == "—" and np.isnan(rows.iloc[1].near_end_cm)
    table = cells(rows)
    assert list(table.iloc[0])[:4] == ["r", "default", "2", "5"]
    assert table.iloc[1]["near: worst hand error cm"] == "nan"


def test_the_whole_body_section_without_any_standing_robot_is_an_empty_table(tmp_path):
    """No example-robot-data: no episode, the header alone in the table and the CSV."""
    from hqp_benchmarks.robustness.wholebody import HEADER, markdown, summarize, write_csv

    rows = summarize([])
    assert rows.empty
    lines = markdown(rows, 10)
    rule = "|" + "---|" * len(HEADER)
    assert lines[-3:] == [rule, "", "Start slacks (support, clearance) [m]: ."]
    write_csv(tmp_path / "wb.csv", rows)
    assert (tmp_path / "wb.csv").read_text(encoding="utf-8").strip() == ",".join(HEADER)
