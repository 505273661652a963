"""Tests of the benchmark suite: the paper's scene, the CLI, failures and calibration."""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import hqp
import hqp.human
from hqp_benchmarks.__main__ import main
from hqp_benchmarks.paper import published
from hqp_benchmarks.paper.calibrate import paper_distance, run_calibration
from hqp_benchmarks.paper.outcome import (
    filter_activity,
    movement_metrics,
    movement_window,
    settle_phases,
    start_steps,
)
from hqp_benchmarks.paper.report import SECTIONS, _same
from hqp_benchmarks.paper.runs import (
    SETTINGS_DIR,
    RunSpec,
    Settings,
    load_settings,
    run_one,
    settings_names,
)
from hqp_benchmarks.paper.scenario import Placement, Scenario

TABLE_I = {"A": (-25, 30, 90), "B": (0, 25, 45), "C": (30, 29, -45),
           "D": (-30, 0, 90), "E": (0, 0, 45), "F": (30, 0, -45)}


# ------------------------------------------------------------------ scene
def test_scenario_points_are_table_i():
    """The scene's points are Table I exactly, in the paper's cm and degrees."""
    assert Scenario().points == {k: tuple(float(v) for v in p) for k, p in TABLE_I.items()}
    assert published.POINTS == Scenario().points


def test_sequence_is_paper_sequence_7():
    """The sequence is E→B→D→F→C→E→A→F."""
    assert Scenario().sequence == ("E", "B", "D", "F", "C", "E", "A", "F")
    assert published.MOVEMENTS == ("E→B", "B→D", "D→F", "F→C", "C→E", "E→A", "A→F")


def test_placement_maps_paper_coordinates_and_back():
    """World positions map back to the paper's (X, Y) [cm]; X is the subject's right."""
    pl = Placement(origin=(0.3, -0.1), height=0.2, yaw=10.0)
    for X, Y, _ in TABLE_I.values():
        np.testing.assert_allclose(pl.to_paper(pl.to_world(X, Y))[0], (X, Y), atol=1e-12)
    flat = Placement(origin=(0.3, -0.1), height=0.2)
    np.testing.assert_allclose(flat.to_world(30, 0), (0.3, -0.4, 0.2))  # right = world -y
    np.testing.assert_allclose(flat.to_world(0, 25), (0.55, -0.1, 0.2))  # away = world +x


def test_hand_orientation_is_a_yaw_of_the_grasp():
    """Between two points the hand orientation differs by a pure yaw of Δθ."""
    sc = Scenario()
    RA, RE = sc.waypoint("A").rotation, sc.waypoint("E").rotation
    axis_angle = hqp.human.geometry.log3(RE.T @ RA)
    world_axis = RE @ axis_angle
    np.testing.assert_allclose(world_axis, (0, 0, math.radians(45)), atol=1e-12)
    fingers = sc.waypoint("D").rotation[:, 0]  # θ = +90°: fingers to the left (world +y)
    np.testing.assert_allclose(fingers, (0, 1, 0), atol=1e-12)


def test_settings_round_trip_through_json():
    """Settings.to_json then from_json gives equal settings."""
    st = Settings().replace(limit_gain=0.3, translation={"threshold": 0.5, "max_damping": 0.2})
    assert Settings.from_json(st.to_json()) == st


def test_settings_load_by_name_and_by_path(tmp_path):
    """'paper' (the default) and 'capture' load by name; a path loads too; they differ."""
    assert {"paper", "capture"} <= set(settings_names())
    paper_st, capture_st = load_settings("paper"), load_settings("capture")
    assert load_settings() == paper_st == Settings()
    assert capture_st != paper_st
    assert capture_st.orientation.threshold == pytest.approx(2.5)  # the former default
    path = tmp_path / "mine.json"
    path.write_text(capture_st.replace(limit_gain=0.25).to_json(), encoding="utf-8")
    assert load_settings(str(path)).limit_gain == pytest.approx(0.25)
    assert load_settings(os.path.join(SETTINGS_DIR, "paper.json")) == paper_st


def test_an_unknown_settings_name_says_which_names_exist():
    """A name that is neither shipped nor a file: InvalidInputError listing the names."""
    with pytest.raises(hqp.errors.InvalidInputError) as info:
        load_settings("nonesuch")
    assert "paper" in str(info.value) and "capture" in str(info.value)


def test_an_unknown_filter_profile_is_refused_where_the_settings_are_read(tmp_path):
    """A settings file naming an unregistered profile: InvalidInputError at load, naming it."""
    path = tmp_path / "bogus.json"
    path.write_text(json.dumps({"orientation": {"threshold": 0.3, "max_damping": 1.0,
                                                "profile": "bogus"}}), encoding="utf-8")
    with pytest.raises(hqp.errors.InvalidInputError, match="'bogus'.*continuous"):
        load_settings(str(path))


def test_the_settings_files_ship_with_the_package():
    """The installed distribution carries every benchmarks/settings/*.json as
    hqp_benchmarks/settings/ (its RECORD, editable or not)."""
    from importlib import metadata

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    dist = next(d for d in metadata.distributions(name="hqp")
                if d.read_text("INSTALLER") is not None)
    files = {str(f) for f in dist.files or []}
    shipped = sorted(f for f in os.listdir(os.path.join(root, "benchmarks", "settings"))
                     if f.endswith(".json"))
    assert shipped
    for name in shipped:
        assert f"hqp_benchmarks/settings/{name}" in files, name
    assert os.path.samefile(SETTINGS_DIR, os.path.join(root, "benchmarks", "settings"))


def test_paper_distance_is_zero_on_the_papers_own_values():
    """The paper objective vanishes at the tabulated values and grows away from them."""
    metrics = {f"{c} {m}": v for c, moves in published.STACK_SIMULATED.items()
               for m, v in moves.items()}
    assert paper_distance(metrics) == pytest.approx(0.0)
    off = dict(metrics, **{"2 E→A": (2 * metrics["2 E→A"][0], metrics["2 E→A"][1])})
    assert paper_distance(off) == pytest.approx(math.sqrt(1.0 / 16))
    always_on = {"2 orientation": (1.0, 1.0, 1.0), "2 translation": (0.2, 0.5, 1.0)}
    assert paper_distance(metrics, activity=always_on) == pytest.approx(math.sqrt(0.5))
    assert paper_distance({"2 E→A": (0.01, 0.01)}) == math.inf  # values missing


def test_pattern_tolerance_accepts_the_papers_pairs_and_rejects_the_old_gap():
    """'≈' holds for the paper's cases 1/2 and 3/4 and fails for 6.2 % vs 1.5 % (issue 13)."""
    for move in ("E→A", "D→F"):
        for i in (0, 1):
            sim = published.STACK_SIMULATED
            assert _same(sim[1][move][i], sim[2][move][i])
            assert _same(sim[3][move][i], sim[4][move][i])
    assert not _same(0.062, 0.015)


@pytest.fixture(scope="module")
def settle_pair():
    """hqp case 3 over rest → E → A with the settle phases on (10) and off (0)."""
    robot = hqp.human.manikin(stature=1.75)
    q0 = hqp.human.rest_configuration(robot)
    st = load_settings("paper")
    on = run_one(RunSpec("hqp", 3), robot, q0, Scenario(), st, sequence=("E", "A"))
    off = run_one(RunSpec("hqp", 3), robot, q0, Scenario(), st.replace(settle_max_steps=0),
                  sequence=("E", "A"))
    return on, off


def test_the_lidi_window_excludes_the_settle_phase(settle_pair):
    """The window is the trajectory steps plus the state they reached; no settle row inside."""
    on, off = settle_pair
    assert settle_phases(on)["rest→E"] > 0 and settle_phases(off)["rest→E"] == 0
    for rec in (on, off):
        sl = movement_window(rec, "rest→E")
        assert not rec.settling[sl][:-1].any()
        assert sl.stop - sl.start == load_settings("paper").first_steps + 1
    # Same start, same trajectory steps: with or without the settle phase the window is the
    # same path, so LI/DI agree exactly (they would not if the settle rows were counted).
    a, b = movement_metrics(on, "rest→E"), movement_metrics(off, "rest→E")
    assert a.li == pytest.approx(b.li, abs=1e-12) and a.di == pytest.approx(b.di, abs=1e-12)
    assert start_steps(on) == start_steps(off)
    assert start_steps(on)["E→A"] == load_settings("paper").first_steps + 1


def test_filter_activity_is_the_share_of_directions_below_threshold(settle_pair):
    """α² > 0 exactly where σ < ε; the paper thresholds never sit above every σ of a level."""
    rec, _ = settle_pair
    st = load_settings("paper")
    for level, eps in (("translation", st.translation.threshold),
                       ("orientation", st.orientation.threshold)):
        share = filter_activity(rec, level)
        assert share.shape == (3,) and np.all((share >= 0) & (share <= 1))
        i = rec.level_index(level)
        rows = np.zeros(len(rec), bool)
        rows[rec.movement_starts()[1]:] = True
        rows &= rec.applied & ~rec.settling
        sigma = rec.level_singular_values[rows, i, :3]
        np.testing.assert_allclose(share, (sigma < eps).mean(axis=0), atol=1e-12)
        assert share[0] < 1.0, level
        assert np.all(np.diff(share) >= 0)  # smaller singular values are damped more often


# -------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def quick_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    code = main(["--quick", "--out", str(out), "--quiet"])
    return out, code


def test_quick_run_writes_every_report_section(quick_out):
    """python -m hqp_benchmarks --quick writes report.md with every section heading."""
    out, code = quick_out
    report = (out / "report.md").read_text(encoding="utf-8")
    for heading in SECTIONS:
        assert heading in report, heading
    assert code in (0, 1)  # 1 only if the concurrently developed placo run fails


def test_quick_report_prints_patterns_activity_settle_and_dr_max(quick_out):
    """The report prints the pattern verdicts, the filter activity, settle phases and dr_max."""
    out, _ = quick_out
    report = (out / "report.md").read_text(encoding="utf-8")
    patterns = report.split("## The paper's qualitative patterns")[1].split("\n## ")[0]
    rows = [r for r in patterns.splitlines() if "E→A LI of cases 3–4 above cases 1–2" in r]
    assert len(rows) == 2 and all("**holds**" in r or "**does not hold**" in r for r in rows)
    assert patterns.count("rotation σ above translation σ") == 8
    activity = report.split("## Filter activity")[1].split("\n## ")[0]
    for label in ("stack-1", "stack-4", "hqp-2"):
        assert f"| {label} |" in activity
    assert "dr_max ours" in report and "settle phases used all of their" in report
    assert "`paper` settings" in report and "What limits the fit" in report


def test_quick_run_writes_the_figures_data_and_animations(quick_out):
    """The figures, the npz data and the meshcat HTML files exist and are named in the report."""
    out, _ = quick_out
    report = (out / "report.md").read_text(encoding="utf-8")
    for name in ("hand_paths", "global_singular_values", "level_singular_values",
                 "orientation_E-A", "li_di"):
        path = out / "figures" / f"{name}.png"
        assert path.stat().st_size > 1000, name
        assert f"figures/{name}.png" in report
    assert (out / "data" / "stack-2.npz").exists()
    html = (out / "animations" / "stack.html").read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html and "handle_command_bytearray" in html


def test_quick_run_data_load_back(quick_out):
    """Each npz file written by the run loads as a Recording."""
    out, _ = quick_out
    rec = hqp.human.simulate.Recording.load(out / "data" / "hqp-3.npz")
    assert rec.movement_names == ["rest→E", "E→A"]
    assert rec.meta["run"] == "hqp-3"


def _inject_failure(monkeypatch, scheme_name: str, after: int):
    real = hqp.make_scheme

    def make_scheme(name, robot, stack, **kwargs):
        scheme = real(name, robot, stack, **kwargs)
        if name == scheme_name:
            inner, calls = scheme.step, {"n": 0}

            def step(q):
                calls["n"] += 1
                if calls["n"] > after:
                    raise hqp.errors.NoSolutionFound("injected QP failure", level=1,
                                                     status="injected")
                return inner(q)

            scheme.step = step
        return scheme

    monkeypatch.setattr(hqp, "make_scheme", make_scheme)


def test_a_failing_scheme_gives_nonzero_exit_names_it_and_keeps_the_rest(
        tmp_path, monkeypatch, capsys):
    """A scheme raising mid-run: exit ≠ 0, the scheme and movement are named, others kept."""
    _inject_failure(monkeypatch, "global", after=30)
    code = main(["--quick", "--out", str(tmp_path), "--quiet", "--runs", "stack-2,global",
                 "--no-animations"])
    assert code != 0
    err = capsys.readouterr().err
    assert "global" in err and "E→A" in err and "injected QP failure" in err
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "scheme **global**" in report and "**E→A**" in report
    assert (tmp_path / "data" / "stack-2.npz").exists()
    assert (tmp_path / "data" / "global.partial.npz").exists()
    assert (tmp_path / "figures" / "hand_paths.png").exists()


def test_an_unwritable_out_folder_is_a_clear_error(tmp_path, capsys):
    """--out below a regular file: a message naming the folder and exit status 2."""
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    code = main(["--quick", "--out", str(blocker / "results"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "cannot write results" in err and "file.txt" in err


def test_an_unreachable_placement_is_reported_with_nonzero_exit(tmp_path, capsys):
    """Points out of reach: the report names them and the exit status is 3."""
    code = main(["--quick", "--out", str(tmp_path), "--quiet", "--origin", "1.6", "0.0",
                 "--runs", "stack-2", "--no-figures", "--no-animations"])
    assert code == 3
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "Unreachable placement" in report
    assert "out of the right hand's reach" in capsys.readouterr().err


# ------------------------------------------------------------- calibration
def test_calibrate_quick_runs_on_a_thread_pool(tmp_path):
    """run_calibration accepts any Executor and writes calibration.md and .json."""
    with ThreadPoolExecutor(2) as pool:
        result = run_calibration(str(tmp_path), quick=True, budget=4, executor=pool,
                                 show_progress=False)
    assert len(result.evaluations) == 4
    text = (tmp_path / "calibration.md").read_text(encoding="utf-8")
    assert "## Best settings" in text and "## Sensitivity" in text
    data = json.loads((tmp_path / "calibration.json").read_text(encoding="utf-8"))
    assert Settings.from_json(json.dumps(data)).translation.threshold == pytest.approx(
        result.best.params["translation_threshold"])


def test_calibrate_cli_quick_uses_the_default_pool(tmp_path):
    """calibrate --quick (process pool) fits the paper by default, the capture on request."""
    code = main(["calibrate", "--quick", "--out", str(tmp_path), "--budget", "3", "--quiet"])
    assert code == 0
    text = (tmp_path / "calibration_paper.md").read_text(encoding="utf-8")
    assert "Tables II–III" in text and "| 4 | D→F |" in text and "Filter activity" in text
    data = json.loads((tmp_path / "calibration_paper.json").read_text(encoding="utf-8"))
    assert data["target"] == "paper" and data["scheme"] == "stack"
    assert math.isfinite(data["distance"]) and len(data["metrics"]) == 8
    assert not (tmp_path / "calibration.md").exists()
    code = main(["calibrate", "--target", "capture", "--quick", "--out", str(tmp_path),
                 "--budget", "2", "--quiet"])
    assert code == 0
    assert os.path.getsize(tmp_path / "calibration.md") > 500


# -------------------------------------------------------------- animation
def _decode_html(path):
    import base64
    import re

    import umsgpack

    text = open(path, encoding="utf-8").read()
    return [umsgpack.unpackb(base64.b64decode(b))
            for b in re.findall(r'run\("([A-Za-z0-9+/=]+)"\);', text)]


def _quat_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_animation_scene_graph_reproduces_forward_kinematics(tmp_path):
    """Composing the HTML's node transforms and rotation tracks gives pinocchio's joint poses."""
    import pinocchio as pin

    from hqp.human import viz

    robot = hqp.human.manikin()
    q0 = hqp.human.rest_configuration(robot)
    rng = np.random.default_rng(3)
    qs = np.array([q0 + 0.2 * rng.standard_normal(robot.nq) for _ in range(4)])
    path = viz.export_animation_html(robot, {"run": qs}, tmp_path / "a.html",
                                     offsets={"run": (0.0, -1.2, 0.0)})
    cmds = _decode_html(path)
    local = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T
             for c in cmds if c["type"] == "set_transform"}
    anim = next(c for c in cmds if c["type"] == "set_animation")["animations"]
    tracks = {a["path"]: a["clip"]["tracks"][0]["keys"] for a in anim}
    wrist = robot.model.getJointId("right_wrist_deviation")
    chain, j = [], wrist
    while j:
        chain.append(j)
        j = robot.model.parents[j]
    data = robot.model.createData()
    for f, q in enumerate(qs):
        pin.forwardKinematics(robot.model, data, q)
        T = local["/meshcat/run"].copy()
        node = "/meshcat/run"
        for j in reversed(chain):
            node += f"/j{j}"
            M = local[node].copy()
            if node in tracks:
                M[:3, :3] = _quat_matrix(*tracks[node][f]["value"])
            T = T @ M
        expect = data.oMi[wrist].homogeneous.copy()
        expect[1, 3] -= 1.2
        np.testing.assert_allclose(T, expect, atol=1e-5)  # float32 in the file
