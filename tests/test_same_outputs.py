"""The output comparison behind the benchmarks' bit-identity checks masks times and dates only."""

from __future__ import annotations

import numpy as np

from hqp_benchmarks.common.same_outputs import differences, main


def _write(root, report: str, arrays: dict) -> None:
    root.mkdir()
    (root / "report.md").write_text(report, encoding="utf-8")
    np.savez(root / "run.npz", **arrays)


def test_times_dates_and_folder_are_masked(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    row = "| run | LI | time [s] |\n|---|---|---|\n| stack-1 | 1.62 % | {} |\n"
    _write(a, f"Written to {a} on 2026-12-20T23:44:55+00:00 in 25.3 s.\n" + row.format("0.20"),
           {"q": np.arange(3.0), "step_time": np.array([0.1])})
    _write(b, f"Written to {b} on 2026-12-21T00:01:02+00:00 in 40.5 s.\n" + row.format("0.48"),
           {"q": np.arange(3.0), "step_time": np.array([0.2])})
    assert differences(a, b) == []
    assert main([str(a), str(b)]) == 0


def test_a_changed_number_or_array_is_found(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _write(a, "| run | LI |\n|---|---|\n| stack-1 | 1.62 % |\n", {"q": np.arange(3.0)})
    _write(b, "| run | LI |\n|---|---|\n| stack-1 | 1.63 % |\n", {"q": np.arange(3.0) + 1e-15})
    found = differences(a, b)
    assert found[0] == "report.md: 2 lines" and "run.npz: arrays ['q']" in found
    assert main([str(a), str(b)]) == 1
    assert main([str(a)]) == 2
