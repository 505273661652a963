"""The human and playback benchmarks on data folders a new user would give them.

Folders in the database's layout built in tmp_path from the vendored subset
(benchmarks/data/ue-adl, ADL001) by copying and renaming its CSVs: trial
codes of every activity, a participant the sheet does not know, a static
trial with a missing marker, a trial without a movement. One test copies a
participant the vendored subset does not hold (ADL002, from the shared
database folder) and skips without it.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import hqp
from hqp_benchmarks.common.parallel import run_parallel
from hqp_benchmarks.common.status import EXIT_SKIPPED, exit_status
from hqp_benchmarks.data import parse_trial_code, trial_files
from hqp_benchmarks.human import cli, trials
from hqp_benchmarks.playback import find_trials, trial_name, trial_side

ROOT = Path(__file__).resolve().parents[1]
VENDORED = ROOT / "benchmarks" / "data" / "ue-adl"
SHARED = Path("/work/shared/data/ue-adl")
needs_vendored = pytest.mark.skipif(
    not (VENDORED / "ADL001" / "ADL001_static.csv").is_file(),
    reason="the vendored UE-ADL subset benchmarks/data/ue-adl is not in this checkout")


def _copy(src_subject: str, dst: Path, subject: str, codes: dict[str, str],
          angles: bool = False, src: Path = VENDORED) -> Path:
    """``dst/<subject>/`` with the static trial and ``codes`` (new code -> source code)."""
    folder = dst / subject
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(src / src_subject / f"{src_subject}_static.csv", folder / f"{subject}_static.csv")
    for new, old in codes.items():
        shutil.copy(src / src_subject / f"{src_subject}{old}.csv", folder / f"{subject}{new}.csv")
        if angles:
            shutil.copy(src / src_subject / f"{src_subject}{old}angles.csv",
                        folder / f"{subject}{new}angles.csv")
    if not (dst / "ADLinfo.xlsx").exists():
        shutil.copy(src / "ADLinfo.xlsx", dst / "ADLinfo.xlsx")
    return folder


def _freeze_marker(path: Path, marker: str) -> None:
    """Hold ``marker`` at its first sample over the whole trial (no movement)."""
    lines = path.read_text(encoding="utf-8-sig").splitlines()
    names = lines[2].split(",")
    col = next(i for i, n in enumerate(names) if n.endswith(f":{marker}"))
    first = None
    for k in range(5, len(lines)):
        cells = lines[k].split(",")
        if len(cells) <= col + 2 or not cells[col]:
            continue
        if first is None:
            first = cells[col:col + 3]
        cells[col:col + 3] = first
        lines[k] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _rename_marker(path: Path, marker: str, new: str) -> None:
    lines = path.read_text(encoding="utf-8-sig").splitlines()
    assert f":{marker}," in lines[2]
    lines[2] = lines[2].replace(f":{marker},", f":{new},")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# ------------------------------------------------------------------ trial codes
def test_every_activity_code_is_read():
    assert [(c.activity, c.side, c.number) for c in map(parse_trial_code, (
        "FR1", "AL3", "DR1", "DL2", "CL4", "CR10"))] == [
        ("forward", "R", 1), ("across", "L", 3), ("drinking", "R", 1), ("drinking", "L", 2),
        ("comb", "L", 4), ("comb", "R", 10)]
    assert [trial_side(c) for c in ("DL1", "CR2", "CL5")] == ["L", "R", "L"]
    assert trial_name("DL1") == "drinking, left hand"
    assert trial_name("CR2") == "combing the hair, right hand"
    for bad in ("XX1", "DR", "FRL1", "fr1", ""):
        with pytest.raises(hqp.errors.InvalidInputError, match="UE-ADL code"):
            parse_trial_code(bad)


@needs_vendored
def test_a_folder_with_every_activity_is_surveyed(tmp_path):
    _copy("ADL001", tmp_path, "ADL001", {"FR1": "FR1", "AL1": "AL1", "DL1": "FL1",
                                         "DR2": "FR1", "CL1": "AL1", "CR3": "AR1",
                                         "XZ1": "FR1"}, angles=True)
    assert set(trial_files(tmp_path, "ADL001")) == {"FR1", "AL1", "DL1", "DR2", "CL1", "CR3",
                                                   "XZ1"}
    # play-back: every code with an angles file, ordered by activity, right hand first
    assert find_trials(tmp_path, "ADL001") == ["FR1", "AL1", "DR2", "DL1", "CR3", "CL1", "XZ1"]
    specs, skipped = trials.survey_trials(tmp_path)
    assert [(s.trial, s.task, s.hand) for s in specs] == [("FR1", "forward", "right"),
                                                          ("AL1", "across", "left")]
    reasons = {s.trial: s for s in skipped}
    assert set(reasons) == {"DL1", "DR2", "CL1", "CR3", "XZ1"}
    assert not reasons["DL1"].covered and "drinking" in reasons["DL1"].reason
    assert not reasons["CR3"].covered and "comb" in reasons["CR3"].reason
    assert reasons["XZ1"].covered and "UE-ADL code" in reasons["XZ1"].reason
    # the trial filter keeps what is named
    specs, skipped = trials.survey_trials(tmp_path, codes=["AL1", "DL1"])
    assert [s.trial for s in specs] == ["AL1"] and [s.trial for s in skipped] == ["DL1"]


# ------------------------------------------------------------------ bad input
@needs_vendored
def test_bad_trials_are_skipped_with_reasons_and_counted(tmp_path):
    _copy("ADL001", tmp_path, "ADL001", {"FR1": "FR1", "FR2": "FR1", "DR1": "FR1"})
    _freeze_marker(tmp_path / "ADL001" / "ADL001FR2.csv", "RFTP")  # the fingertip never moves
    _copy("ADL001", tmp_path, "ADL999", {"FR1": "FR1"})  # not in ADLinfo.xlsx
    _copy("ADL001", tmp_path, "ADL002", {"FR1": "FR1"})  # in the sheet, static lacks RLEP
    _rename_marker(tmp_path / "ADL002" / "ADL002_static.csv", "RLEP", "XLEP")
    out = tmp_path / "out"
    status = cli.main(["--data", str(tmp_path), "--models", "joint-mj", "stack-2",
                       "--workers", "1", "--quiet", "--no-figures", "--out", str(out)])
    doc = json.loads((out / "human.json").read_text())
    skipped = {f"{s['subject']}{s['trial']}": s for s in doc["skipped"]}
    assert set(skipped) == {"ADL001FR2", "ADL001DR1", "ADL999FR1", "ADL002FR1"}
    assert "never moves" in skipped["ADL001FR2"]["reason"]
    assert "ADL999" in skipped["ADL999FR1"]["reason"]
    assert "RLEP" in skipped["ADL002FR1"]["reason"]
    assert not skipped["ADL001DR1"]["covered"]
    # the rest ran, and the exit status counts the three skipped reaches
    assert [(t["subject"], t["trial"]) for t in doc["trials"]] == [("ADL001", "FR1")]
    assert set(doc["trials"][0]["simulated"]) == {"joint-mj", "stack-2"}
    assert status == EXIT_SKIPPED + 3 == exit_status(3)
    md = (out / "human.md").read_text()
    assert "## Skipped trials" in md and "ADL999FR1" in md and "never moves" in md


def test_exit_status():
    assert exit_status(0) == 0 and exit_status(0, failed=True) == 1
    assert exit_status(2, failed=True) == EXIT_SKIPPED + 2 and exit_status(10 ** 6) == 255


# ------------------------------------------------------------------ a new participant
@pytest.mark.skipif(not (SHARED / "ADL002" / "ADL002_static.csv").is_file(),
                    reason="the shared UE-ADL folder with ADL002 is not on this machine")
def test_human_benchmark_on_a_participant_the_vendored_subset_lacks(tmp_path):
    data = tmp_path / "db"
    _copy("ADL002", data, "ADL002", {"FL2": "FL2", "AR3": "AR3", "DR1": "DR1"}, src=SHARED)
    out = tmp_path / "out"
    status = cli.main(["--data", str(data), "--trials", "FL2", "DR1", "--models", "stack-2",
                       "hqp", "--workers", "1", "--quiet", "--out", str(out)])
    assert status == 0  # DR1 is listed, not counted
    doc = json.loads((out / "human.json").read_text())
    assert doc["subjects"] == ["ADL002"]
    assert [t["trial"] for t in doc["trials"]] == ["FL2"]
    assert [s["trial"] for s in doc["skipped"]] == ["DR1"]
    t = doc["trials"][0]
    assert t["hand"] == "left" and t["task"] == "forward"
    # the played-back head aims at the target, so the gaze starts on it: no step-0 jump
    assert t["start"]["aim_onset_deg"] < 1.0
    for m in ("stack-2", "hqp"):
        e = t["simulated"][m]
        assert e["reached"] and not e["jump"], e
        assert e["end_error_mm"] <= 10.0
    assert (out / "paths_ADL002.png").is_file() and (out / "li_di.png").is_file()


# ------------------------------------------------------------------ run_parallel
def _noisy_norm(seed: int, n: int) -> float:
    return float(np.linalg.norm(np.random.default_rng(seed).standard_normal(n)))


def test_run_parallel_serial_pool_and_cluster_agree():
    jobs = [(s, 50 + s) for s in range(7)]
    serial = run_parallel(_noisy_norm, jobs, workers=1)
    assert serial == [_noisy_norm(*j) for j in jobs]
    assert run_parallel(_noisy_norm, jobs, workers=2) == serial  # same values, same order
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as lc:
        assert run_parallel(_noisy_norm, jobs, scheduler=lc.scheduler_address) == serial
    with pytest.raises(hqp.errors.InvalidInputError, match="tuple"):
        run_parallel(_noisy_norm, [3], workers=1)


@needs_vendored
def test_playback_reads_every_code_and_skips_what_it_cannot_play(tmp_path):
    from hqp_benchmarks import playback

    # FL1 renamed as a left drinking trial; a file whose code is no UE-ADL code
    _copy("ADL001", tmp_path, "ADL001", {"DL1": "FL1", "XZ1": "FL1"}, angles=True)
    out = tmp_path / "out"
    status = playback.main(["--data", str(tmp_path), "--no-figures", "--detail",
                            "--out", str(out)])
    assert status == EXIT_SKIPPED + 1  # XZ1
    md = (out / "playback.md").read_text()
    assert "## Skipped" in md and "ADL001XZ1" in md and "UE-ADL code" in md
    assert "DL1" in md.split("## Skipped")[0]  # played back and reported
