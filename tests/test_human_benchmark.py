"""The human benchmark (``python -m hqp_benchmarks human``).

Synthetic data everywhere, except the tests marked ``vendored``, which run
on the UE-ADL subset of ``benchmarks/data/ue-adl`` and skip without it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import hqp
import hqp.human
import hqp.human.metrics
from hqp.human.body import rest_configuration
from hqp_benchmarks.human import capture, cli, compare, evaluate, fit, models, report, trials
from hqp_benchmarks.playback import movement_window
from hqp_benchmarks.playback.capture import joints_at_limits

ROOT = Path(__file__).resolve().parents[1]
VENDORED = ROOT / "benchmarks" / "data" / "ue-adl"
needs_vendored = pytest.mark.skipif(
    not (VENDORED / "ADL001" / "ADL001_static.csv").is_file(),
    reason="the vendored UE-ADL subset benchmarks/data/ue-adl is not in this checkout")


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


# --------------------------------------------------------------- captured metrics
def test_li_of_an_l_shaped_and_a_semicircular_path():
    a, b = 0.3, 0.2
    leg1 = np.linspace([0, 0, 0], [a, 0, 0], 50)
    leg2 = np.linspace([a, 0, 0], [a, b, 0], 50)
    L = np.vstack([leg1, leg2])
    # the corner's distance to the line start-end over its length: ab / (a² + b²)
    assert hqp.human.metrics.linearity_index(L) == pytest.approx(a * b / (a * a + b * b), rel=1e-9)
    t = np.linspace(0, np.pi, 201)
    semi = np.stack([0.1 * (1 - np.cos(t)), 0.1 * np.sin(t), 0 * t], axis=1)
    assert hqp.human.metrics.linearity_index(semi) == pytest.approx(0.5, rel=1e-6)
    # resampling at equal arc length keeps the corner (LI unchanged up to sampling)
    r = compare.resample_arc_length(L, 101)
    assert np.linalg.norm(r[60] - [a, 0, 0]) < 1e-9  # arc a of a + b: point 60 of 100
    np.testing.assert_allclose(np.linalg.norm(np.diff(r, axis=0), axis=1), (a + b) / 100,
                               rtol=1e-6)


def test_di_of_a_captured_orientation_path_with_gaps():
    theta, phi = 1.0, 0.2
    t = np.linspace(0, 1, 101)
    R = np.array([_rz(theta * s) @ _rx(phi * np.sin(np.pi * s)) for s in t])
    R[[10, 11, 60]] = np.nan  # untracked samples are left out
    di, dr_max = capture.orientation_deviation(R)
    assert dr_max == pytest.approx(phi, rel=1e-6)  # at s = 0.5, off the z geodesic by phi
    assert di == pytest.approx(phi / theta, rel=1e-6)
    R[1:-1] = np.nan
    R[-1] = R[0]
    with pytest.raises(hqp.errors.InvalidInputError, match="undefined"):
        capture.orientation_deviation(R)


def test_onset_and_offset_at_three_percent_of_peak_speed():
    tau = np.linspace(0, 1, 101)
    bell = 30 * tau ** 2 * (1 - tau) ** 2  # minimum-jerk speed, peak 1.875 at tau = 0.5
    v = np.concatenate([np.zeros(50), bell, np.zeros(30), 0.5 * bell, np.zeros(20)])
    onset, offset = movement_window(v)
    thr = 0.03 * v.max()
    assert v[onset] > thr >= v[onset - 1]
    assert 50 < onset < 60
    assert v[offset] <= thr < v[offset - 1]
    assert 140 < offset < 151  # the first stop, not the second movement's end


# ------------------------------------------------------------------ trials
def test_trials_are_enumerated_from_any_folder_of_the_layout(tmp_path):
    s = tmp_path / "XY9"
    s.mkdir()
    for name in ("XY9_static.csv", "XY9FL2.csv", "XY9FL1.csv", "XY9AR3.csv", "XY9DR1.csv",
                 "XY9FL1angles.csv"):
        (s / name).write_text("")
    (tmp_path / "notes").mkdir()
    found = trials.list_trials(tmp_path)
    assert [t.trial for t in found] == ["FL1", "FL2", "AR3"]
    _, skipped = trials.survey_trials(tmp_path)
    assert [(s.trial, s.covered) for s in skipped] == [("DR1", False)]  # listed, not counted
    assert [(t.hand, t.task) for t in found] == [("left", "forward")] * 2 + [("right", "across")]
    assert found[0].static == s / "XY9_static.csv"
    with pytest.raises(trials.DataNotFound, match="ADL404"):
        trials.list_trials(tmp_path, ["ADL404"])
    with pytest.raises(trials.DataNotFound, match="--data"):
        trials.list_trials(tmp_path / "missing")


# ------------------------------------------------------------------ models
@pytest.fixture(scope="module")
def synthetic():
    """A captured reach built on the manikin: a right-arm joint motion, 40 samples."""
    robot = hqp.human.manikin()
    q0 = rest_configuration(robot)
    q1 = q0.copy()
    for name, d in (("right_shoulder_flexion", 0.6), ("right_elbow_flexion", -0.4),
                    ("right_forearm_pronation", 0.3)):
        q1[robot.joint_index_v(name)] += d
    s = np.linspace(0, 1, 41)
    q = np.array([q0 + (10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5) * (q1 - q0) for x in s])
    palm = np.array([robot.frame_pose(x, "right_palm").translation for x in q])
    rot = np.array([robot.frame_pose(x, "right_hand").rotation for x in q])
    spec = trials.TrialSpec("SYN", "FR1", "right", "forward", Path("SYNFR1.csv"),
                            Path("SYN_static.csv"))
    reach = capture.CapturedReach(
        spec=spec, onset=0, offset=40, onset_frame=1, offset_frame=41, rate=100.0,
        fingertip=palm, hand_rotation=rot, q=q, palm=palm, palm_rotation=rot,
        target=palm[-1], li=hqp.human.metrics.linearity_index(palm),
        di=capture.orientation_deviation(rot)[0],
        dr_max=capture.orientation_deviation(rot)[1],
        look=np.array([capture.look_point(robot, x, palm[-1]) for x in q]),
        sternum=np.array([robot.frame_pose(x, "thorax").translation for x in q]),
        acromion=np.array([robot.frame_pose(x, "right_upper_arm").translation for x in q]),
        person_palm=palm.copy(), playback="orientations",
        arm=capture.arm_joint_names(robot, "right"))
    return robot, reach


def _trial_result(robot, reach, names) -> dict:
    """An evaluate_trial-shaped result of the synthetic reach (the executor's output)."""
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    sim = {n: evaluate.simulated_metrics(robot, reach, models.get_model(n).simulate(robot, reach),
                                         thorax) for n in names}
    back = evaluate.simulated_metrics(robot, reach, evaluate.playback_as_simulated(robot, reach),
                                      thorax)
    captured = {**reach.captured(), "playback_rms_mm": back["fingertip_rms_mm"],
                "playback_max_mm": back["fingertip_max_mm"], "playback_palm_rms_mm": 0.0,
                "playback_person_palm_rms_mm": evaluate.person_palm_rms_mm(reach, thorax),
                "fingertip_peak_speed": reach.fingertip_peak_speed,
                "fingertip_backtrack_mm": evaluate.backtrack_mm(reach.fingertip),
                "sternum_travel_mm": evaluate.travel_mm(reach.sternum),
                "acromion_travel_mm": evaluate.travel_mm(reach.acromion),
                "playback_converged": reach.converged}
    return {"subject": "SYN", "trial": "FR1", "hand": "right", "task": "forward",
            "playback_kind": reach.playback, "moved_joints": list(reach.arm),
            "playback_residual_mm": dict(reach.position_residual_mm),
            "onset": 1, "offset": 41, "captured": captured, "playback": back,
            "start": evaluate.start_report(robot, reach), "simulated": sim,
            "errors": {}, "paths": {}}


@pytest.mark.parametrize("name", models.available_models())
def test_every_model_simulates_a_reach_with_finite_metrics(synthetic, name):
    robot, reach = synthetic
    # pull removes a fixed share of the error per step: give it one that ends in 40 steps
    sim = models.get_model(name).simulate(robot, reach, **({"gain": 0.5} if name == "pull"
                                                           else {}))
    assert sim.position.shape == (reach.steps + 1, 3)
    assert sim.q.shape == (reach.steps + 1, robot.nq)
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    m = evaluate.simulated_metrics(robot, reach, sim, thorax)
    # the schema's keys, and the fingertip max distance that only human.md-side code uses
    assert set(m) == set(report.SIMULATED_KEYS) | {"fingertip_max_mm"}
    assert m.pop("end_girdle_rms_deg") is None  # the 23-dof manikin has no girdle
    assert all(v is not None and np.isfinite(v) for v in m.values()), m
    # from a consistent start (the gaze where the head looks) no trajectory-following model
    # moves the hand faster than the capture allows (pull, at gain 0.5, jumps by design)
    if name != "pull":
        assert m["step_speed_ratio"] <= evaluate.JUMP_SPEED_RATIO, m
    assert m["valid"] == (m["reached"] and not m["jump"])
    # every model starts at the captured posture and gets near the captured end
    assert np.linalg.norm(sim.position[0] - reach.palm[0]) < 1e-9
    assert np.linalg.norm(sim.position[-1] - reach.palm[-1]) < 0.05


def test_the_joint_minimum_jerk_oracle_ends_on_the_played_back_posture(synthetic):
    robot, reach = synthetic
    sim = models.get_model("oracle-joint-mj").simulate(robot, reach)
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    m = evaluate.simulated_metrics(robot, reach, sim, thorax)
    assert m["end_joint_rms_deg"] < 1e-9
    assert m["path_rms_mm"] < 1.0  # the synthetic capture is that very motion


def test_unknown_model_and_parameter_say_what_is_known(synthetic):
    robot, reach = synthetic
    with pytest.raises(hqp.errors.InvalidInputError, match="stack-2"):
        models.get_model("nope")
    with pytest.raises(hqp.errors.InvalidInputError, match="gain"):
        models.get_model("pull").simulate(robot, reach, eps=1.0)


def test_path_distance_of_a_shifted_path():
    t = np.linspace(0, 1, 30)[:, None]
    a = t * np.array([0.3, 0.0, 0.0])
    b = a + np.array([0.0, 0.01, 0.0]) * np.sin(np.pi * t)
    rms, mx = compare.path_distance(a, b)
    assert 0 < rms < mx <= 10.0 + 1e-6
    assert mx == pytest.approx(10.0, rel=0.02)


# ------------------------------------------------------------------ json schema
def _result(synthetic) -> dict:
    robot, reach = synthetic
    trial = _trial_result(robot, reach, ("stack-2", "joint-mj"))
    return {"subjects": ["SYN"], "models": ["stack-2", "joint-mj"], "trials": [trial],
            "skipped": [{"subject": "SYN", "trial": "DR1", "reason": "drinking trial",
                         "covered": False}], "fit": [], "elapsed_s": 1.0}


def _check_schema(doc: dict) -> None:
    assert set(doc) == {"subjects", "models", "skipped", "trials"}
    assert all(isinstance(s, str) for s in doc["subjects"])
    assert all(isinstance(m, str) for m in doc["models"])
    for s in doc["skipped"]:
        assert set(s) == {"subject", "trial", "reason", "covered"} and s["reason"]
    for t in doc["trials"]:
        assert set(t) == set(report.TRIAL_KEYS)
        assert isinstance(t["subject"], str) and isinstance(t["trial"], str)
        assert t["hand"] in ("left", "right") and t["task"] in ("forward", "across")
        assert isinstance(t["onset"], int) and isinstance(t["offset"], int)
        assert t["onset"] < t["offset"]
        assert set(t["captured"]) == set(report.CAPTURED_KEYS)
        assert all(isinstance(v, float) for v in t["captured"].values())
        assert set(t["start"]) == set(report.START_KEYS)
        assert set(t["playback"]) == set(report.SIMULATED_KEYS)
        assert set(t["simulated"]) <= set(doc["models"])
        for entry in t["simulated"].values():
            assert set(entry) == set(report.SIMULATED_KEYS)
            for k, v in entry.items():
                if k in ("reached", "jump", "valid"):
                    assert isinstance(v, bool)
                else:
                    assert v is None or isinstance(v, float)
            assert entry["valid"] == (entry["reached"] and not entry["jump"])


def test_human_json_has_the_documented_schema(synthetic, tmp_path):
    written = report.write_outputs(_result(synthetic), tmp_path, figures=False)
    assert tmp_path / "human.md" in written
    doc = json.loads((tmp_path / "human.json").read_text())
    _check_schema(doc)
    t = doc["trials"][0]
    assert t["trial"] == "FR1" and set(t["simulated"]) == {"stack-2", "joint-mj"}
    # percent, not fractions: the synthetic reach curves the hand by some percent
    assert t["captured"]["li"] == pytest.approx(100 * synthetic[1].li)
    md = (tmp_path / "human.md").read_text()
    assert "| stack-2 |" in md and "Best: " in md and "SYNDR1: drinking trial" in md


# ------------------------------------------------------------------ guards
def test_end_error_and_reached(synthetic):
    robot, reach = synthetic
    pos, rot = reach.palm.copy(), reach.palm_rotation.copy()
    assert evaluate.end_error(pos, rot, reach) == pytest.approx((0.0, 0.0), abs=1e-6)
    pos[-1] += [0.006, 0.0, 0.008]  # 10 mm off
    c, s = np.cos(np.radians(4.0)), np.sin(np.radians(4.0))
    rot[-1] = rot[-1] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    mm, deg = evaluate.end_error(pos, rot, reach)
    assert mm == pytest.approx(10.0, rel=1e-9) and deg == pytest.approx(4.0, rel=1e-6)
    # reached is "<= 10 mm and <= 5 deg": this end is on the bound, a pull that stops short is not
    sim = models.get_model("pull").simulate(robot, reach, gain=0.05)
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    m = evaluate.simulated_metrics(robot, reach, sim, thorax)
    end_mm = 1e3 * np.linalg.norm(sim.position[-1] - reach.palm[-1])
    assert m["end_error_mm"] == pytest.approx(end_mm)
    assert m["reached"] == (m["end_error_mm"] <= 10.0 and m["end_error_deg"] <= 5.0)
    assert end_mm > 10.0 and not m["reached"] and not m["valid"]


def test_jump_guard_flags_a_one_step_jump_and_its_backtrack(synthetic):
    _, reach = synthetic
    smooth = reach.palm.copy()  # minimum-jerk joint motion: the capture itself
    g = evaluate.jump_guard(smooth, reach)
    assert g["step_speed_ratio"] == pytest.approx(1.0, rel=1e-9)  # same path as the fingertip
    assert g["backtrack_mm"] == pytest.approx(0.0, abs=1e-9) and not g["jump"]
    # step 0 jumps 60 % of the way past the end, then comes back 40 mm
    start, end = smooth[0], smooth[-1]
    u = (end - start) / np.linalg.norm(end - start)
    jumped = np.vstack([start, np.linspace(end + 0.04 * u, end, len(smooth) - 1)])
    g = evaluate.jump_guard(jumped, reach)
    step = np.linalg.norm(jumped[1] - jumped[0])
    assert g["max_step_mm"] == pytest.approx(1e3 * step)
    assert g["step_speed_ratio"] == pytest.approx(step * reach.rate
                                                  / reach.fingertip_peak_speed)
    assert g["backtrack_mm"] == pytest.approx(40.0, rel=1e-6)
    assert g["jump"]
    # a backtrack alone (a slow 20 mm overshoot and return) trips it too
    t = np.linspace(0, 1, 401)[:, None]
    far = end + 0.02 * u
    out, back = t[:200] / t[199], t[1:201] / t[200]
    over = np.vstack([start + (far - start) * out, far + (end - far) * back])
    g = evaluate.jump_guard(over, reach)
    assert g["backtrack_mm"] == pytest.approx(20.0, rel=1e-6)
    assert g["step_speed_ratio"] < evaluate.JUMP_SPEED_RATIO and g["jump"]


def test_bootstrap_median_interval():
    x = np.arange(1.0, 22.0)  # median 11
    m, lo, hi = report.bootstrap_median(x)
    assert m == 11.0 and lo < 11.0 < hi and lo >= 1.0 and hi <= 21.0
    assert report.bootstrap_median(x) == (m, lo, hi)  # seeded: the same every run
    assert report.bootstrap_median([3.0]) == (3.0, 3.0, 3.0)


def test_gaze_starts_where_the_played_back_head_looks(synthetic):
    robot, reach = synthetic
    # a capture whose head looks elsewhere at onset than at the target
    look = np.repeat(reach.target[None] + [0.0, 0.3, 0.1], reach.steps + 1, axis=0)
    looking = capture.CapturedReach(**{**reach.__dict__, "look": look})
    assert np.allclose(looking.gaze_start, look[0])
    tasks = models.make_tasks("right", looking.target)
    move = models._paper_movement(robot, looking, tasks)
    gaze = next(tr for tr in move.trajectories if tr.task is tasks.gaze)
    np.testing.assert_allclose(gaze.target(0), look[0], atol=1e-12)
    np.testing.assert_allclose(gaze.final, looking.target, atol=1e-12)
    # the look point of a posture is on the head's sight line, at the target's depth
    q = reach.q[0]
    p = capture.look_point(robot, q, reach.target)
    head = robot.frame_pose(q, "head")
    axis = head.rotation @ np.asarray(capture.SIGHT_AXIS)
    assert np.linalg.norm(np.cross(p - head.translation, axis)) < 1e-12
    assert capture.aim_residual_deg(robot, q, p) == pytest.approx(0.0, abs=1e-5)


@pytest.mark.skipif("placo" not in models.available_models(), reason="placo is not installed")
def test_an_infeasible_start_says_which_joint_blocks_the_hard_level(synthetic):
    robot, reach = synthetic
    # the neck at its flexion limit, the target far below: placo's hard gaze level cannot move
    q = reach.q.copy()
    j = robot.joint_index_v("cervical_flexion")
    q[:, j] = robot.upper[j]
    target = reach.target + [0.0, 0.0, -0.5]
    blocked = capture.CapturedReach(**{**reach.__dict__, "q": q, "target": target,
                                       "look": np.array([capture.look_point(robot, x, target)
                                                         for x in q])})
    with pytest.raises(hqp.errors.HqpError) as info:
        models.get_model("placo").simulate(robot, blocked)
    why = evaluate.explain_failure(info.value, "placo", evaluate.start_report(robot, blocked))
    assert "cervical_flexion at its upper limit" in why and "gaze level" in why


def test_joints_at_a_limit_are_reported(synthetic):
    robot, reach = synthetic
    q = reach.q[0].copy()
    j = robot.joint_index_v("cervical_flexion")
    q[j] = robot.upper[j]
    assert joints_at_limits(robot, q) == {
        **joints_at_limits(robot, reach.q[0]), "cervical_flexion": "upper"}
    assert evaluate.outside_limits(robot, q) == evaluate.outside_limits(robot, reach.q[0])


# ------------------------------------------------------------------ executors
def _square(x: float) -> float:
    return x * x


def test_dask_local_cluster_executor():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as lc:
        with cli.make_executor(lc.scheduler_address) as ex:
            assert [f.result() for f in [ex.submit(_square, x) for x in (1.0, 3.0)]] == [1, 9]


def test_scheduler_unreachable_is_an_error(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_distributed(name, *a, **k):
        if name == "distributed":
            raise ImportError("no distributed")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_distributed)
    with pytest.raises(hqp.errors.MissingDependencyError, match="dask"):
        with cli.make_executor("tcp://127.0.0.1:1"):
            pass


@needs_vendored
def test_vendored_subset_runs_end_to_end_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as lc:
        with cli.make_executor(lc.scheduler_address) as ex:
            result = cli.run(VENDORED, ["ADL001"], ex, models=["stack-2", "joint-mj"],
                             quick=True, progress=False)
    report.write_outputs(result, tmp_path, figures=False)
    doc = json.loads((tmp_path / "human.json").read_text())
    _check_schema(doc)
    assert not [t for t in result["trials"] if "error" in t or t["errors"]]
    assert {t["task"] for t in doc["trials"]} == {"forward", "across"}
    for t in doc["trials"]:
        c = t["captured"]
        assert 0 < c["li"] < 100 and c["di"] > 0 and 0.3 < c["duration_s"] < 5
        assert set(t["simulated"]) == {"stack-2", "joint-mj"}
        # the paper's straight line is straighter than the person's path
        assert t["simulated"]["stack-2"]["li"] < c["li"]


# ------------------------------------------------------------ the path metric
def _replay(robot, r):
    """A user model that reproduces the played-back joint path (as a plugin would)."""
    hand = r.spec.hand
    pos = np.array([robot.frame_pose(q, f"{hand}_palm").translation for q in r.q])
    rot = np.array([robot.frame_pose(q, f"{hand}_hand").rotation for q in r.q])
    return models.Simulated(pos, rot, r.q.copy())


@needs_vendored
@pytest.mark.parametrize("code", ["FR1", "AL1"])
def test_a_model_that_replays_the_played_back_path_scores_the_played_back_row(
        monkeypatch, code):
    monkeypatch.setitem(models.MODELS, "replay", models.Model("replay", "the play-back", _replay))
    spec = next(s for s in trials.list_trials(VENDORED, ["ADL001"]) if s.trial == code)
    out = evaluate.evaluate_trial(spec, VENDORED, [("replay", "replay", {}),
                                                   ("stack-2", "stack-2", {})])
    assert not out["errors"], out["errors"]
    replay, back = out["simulated"]["replay"], out["playback"]
    assert replay == back  # every measure, exactly
    assert out["captured"]["playback_rms_mm"] == replay["fingertip_rms_mm"]
    assert replay["end_joint_rms_deg"] == 0.0 and replay["reached"]
    # the model's fingertip point is what the report compares with the marker, and
    # the played-back path drawn is that point's (not the palm's)
    robot = capture.subject_robot(str(VENDORED), "ADL001")
    reach = capture.capture_reach(spec, VENDORED)
    tip = evaluate.fingertip_path(robot, reach.q, spec.hand)
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    rms, _ = compare.path_distance(compare.in_frame(tip, thorax),
                                   compare.in_frame(reach.fingertip, thorax))
    assert rms == pytest.approx(back["fingertip_rms_mm"], abs=1e-9)
    palm_rms, _ = compare.path_distance(compare.in_frame(reach.palm, thorax),
                                        compare.in_frame(reach.fingertip, thorax))
    assert out["captured"]["playback_palm_rms_mm"] == pytest.approx(palm_rms, abs=1e-9)
    # the same point on the person's hand: the manikin's palm offset in the hand frame
    local = reach.palm_rotation[0].T @ (reach.palm[0] - robot.frame_pose(
        reach.q[0], f"{spec.hand}_hand").translation)
    assert np.linalg.norm(local) > 0.03
    assert np.isfinite(reach.person_palm).all()
    assert out["captured"]["playback_person_palm_rms_mm"] == pytest.approx(
        compare.path_distance(compare.in_frame(reach.palm, thorax),
                              compare.in_frame(reach.person_palm, thorax))[0], abs=1e-9)
    # a straight-line model is scored on the same point: its LI is that of its fingertip
    sim = models.get_model("stack-2").simulate(robot, reach)
    tip_sim = evaluate.fingertip_path(robot, sim.q, spec.hand)
    assert out["simulated"]["stack-2"]["li"] == pytest.approx(
        100 * hqp.human.metrics.linearity_index(tip_sim), rel=1e-9)


def test_a_plugin_grid_of_points_is_fitted_as_listed():
    composite = models.get_model("composite")
    points = models.grid_points(composite)
    assert len(points) == 10  # the simplex of four weights at spacing 1/2
    assert all(sum(p.values()) == pytest.approx(1.0) for p in points)
    labels = [v[0] for v in fit.fit_variants([composite])]
    assert len(labels) == len(set(labels)) == 10
    assert models.get_model("geodesic").grid == ()  # nothing to fit



def test_no_ranked_model_reads_the_played_back_end_posture(synthetic):
    """A perturbed played-back end posture (same end hand pose) leaves every ranked row as it is;
    the oracles, given that posture, follow it."""
    import dataclasses

    robot, reach = synthetic
    q = reach.q.copy()
    for name, d in (("right_shoulder_abduction", 0.2), ("right_wrist_flexion", -0.15),
                    ("left_elbow_flexion", 0.3)):
        q[-1, robot.joint_index_v(name)] += d
    perturbed = dataclasses.replace(reach, q=q)  # palm and hand frame at offset unchanged
    ranked = [n for n in models.available_models() if not models.MODELS[n].oracle]
    oracles = [n for n in models.available_models() if models.MODELS[n].oracle]
    assert {"joint-mj", "geodesic", "torque-change", "composite", "end-posture"} <= set(ranked)
    assert {"oracle-joint-mj", "oracle-geodesic", "oracle-torque-change",
            "oracle-composite"} <= set(oracles)
    for name in ranked:
        params = {"gain": 0.5} if name == "pull" else {}
        a = models.get_model(name).simulate(robot, reach, **params)
        b = models.get_model(name).simulate(robot, perturbed, **params)
        assert np.array_equal(a.q, b.q), name
        assert np.array_equal(a.position, b.position), name
    for name in oracles:
        b = models.get_model(name).simulate(robot, perturbed)
        assert np.abs(b.q[-1] - q[-1]).max() < 1e-6, name


def test_the_predicted_end_posture_reaches_the_end_hand_pose(synthetic):
    robot, reach = synthetic
    q1 = models.predicted_end_posture(robot, reach)
    assert np.linalg.norm(robot.frame_pose(q1, "right_palm").translation - reach.palm[-1]) < 1e-6
    assert np.all(q1 >= robot.lower - 1e-9) and np.all(q1 <= robot.upper + 1e-9)
    sim = models.get_model("joint-mj").simulate(robot, reach)
    assert np.allclose(sim.q[-1], q1, atol=1e-12)
    # the prediction is the end-posture model's own: the two paths coincide
    assert np.allclose(models.get_model("end-posture").simulate(robot, reach).q, sim.q,
                       atol=1e-9)


def test_oracles_are_listed_but_not_ranked(synthetic):
    robot, reach = synthetic
    names = ["joint-mj", "oracle-joint-mj"]
    result = {"subjects": ["SYN"], "models": names, "trials": [_trial_result(robot, reach, names)],
              "skipped": [], "fit": [], "elapsed_s": 0.0}
    text = "\n".join(report._ranking(report._cv_pairs(result)[0], False, 1))
    assert "| oracle | oracle-joint-mj |" in text
    assert "**Best: joint-mj**" in text


def test_shoulder_free_rms_removes_a_shoulder_translation_the_manikin_lacks(synthetic):
    """A person whose shoulder slides 30 mm forward while the manikin's stays put."""
    robot, reach = synthetic
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    tip = evaluate.fingertip_path(robot, reach.q, "right")
    shoulder = np.array([robot.frame_pose(x, "right_upper_arm").translation for x in reach.q])
    slide = np.linspace(0.0, 1.0, len(tip))[:, None] * np.array([0.03, 0.0, 0.0])
    person = capture.CapturedReach(**{**reach.__dict__, "fingertip": tip + slide,
                                      "acromion": shoulder + slide})
    m = evaluate.simulated_metrics(robot, person, evaluate.playback_as_simulated(robot, person),
                                   thorax)
    assert m["fingertip_rms_mm"] > 5.0
    assert m["fingertip_shoulder_free_rms_mm"] == pytest.approx(0.0, abs=1e-6)
    assert evaluate.travel_mm(person.acromion - shoulder) == pytest.approx(30.0)
    # untracked: no number rather than a wrong one
    lost = capture.CapturedReach(**{**person.__dict__, "acromion": None})
    assert evaluate.shoulder_free_rms_mm(robot, lost, tip, reach.q, thorax) is None


# ------------------------------------------------------- fitted on the training participant
def test_posture_prior_model_reaches_the_hand_pose_at_the_prior_and_needs_one(synthetic):
    from hqp.human.models.end_posture import PosturePrior

    robot, reach = synthetic
    arm = [n for n in robot.joint_names if n.startswith("right_")]
    q1 = reach.q[-1][[robot.joint_index_v(n) for n in arm]]
    prior = PosturePrior.from_postures([q1] * 3, ["forward"] * 3,
                                       [n.split("_", 1)[1] for n in arm])
    sim = models.get_model("posture-prior").simulate(robot, reach, prior=prior)
    # the played-back end posture is the prior's mean and reaches the hand pose: it is the answer
    assert np.abs(sim.q[-1] - reach.q[-1]).max() < 1e-4
    assert np.array_equal(sim.q[0], reach.q[0])
    with pytest.raises(hqp.errors.InvalidInputError, match="--fit on two or more"):
        models.get_model("posture-prior").simulate(robot, reach)
    assert "posture-prior" not in models.available_models()  # no default run
    # grouped-prior is the grouped path to that end posture: here the played-back one
    grouped = models.get_model("grouped-prior").simulate(robot, reach, prior=prior)
    oracle = models.get_model("oracle-grouped").simulate(robot, reach)
    assert np.abs(grouped.q[-1] - reach.q[-1]).max() < 1e-4
    assert np.abs(grouped.q - oracle.q).max() < 1e-3
    with pytest.raises(hqp.errors.InvalidInputError, match="--fit on two or more"):
        models.get_model("grouped-prior").simulate(robot, reach)
    # and so is commanded-torque-change-prior the commanded torque change path to it
    commanded = models.get_model("commanded-torque-change-prior").simulate(robot, reach,
                                                                          prior=prior)
    oracle = models.get_model("oracle-commanded-torque-change").simulate(robot, reach)
    assert np.abs(commanded.q - oracle.q).max() < 1e-3


def test_the_posture_prior_of_a_test_participant_comes_from_the_other_only(monkeypatch):
    """The second sweep fits each fold's prior on its training participant's end postures and
    merges the test participant's entries; nothing of the test participant enters its prior."""
    joints = ["shoulder_flexion", "elbow_flexion"]
    done = [{"subject": s, "trial": f"FR{k}", "task": "forward", "simulated": {},
             "errors": {}, "paths": {},
             "end_posture_rad": dict(zip(joints, [base + 0.1 * k, -base], strict=True))}
            for s, base in (("A", 0.2), ("B", 1.0)) for k in (1, 2, 3)]
    specs = [trials.TrialSpec(t["subject"], t["trial"], "right", "forward",
                              Path(f"{t['subject']}{t['trial']}.csv"), Path("static.csv"))
             for t in done]
    seen = {}

    def fake_evaluate(spec, data, variants, paths=True, reach=None, keep_reach=False,
                      playback="follow", arm="arm+girdle"):
        (label, name, params), = variants
        seen[spec.subject] = params["prior"]
        return {"subject": spec.subject, "trial": spec.trial,
                "simulated": {label: {"valid": True}}, "errors": {}, "paths": {}}

    monkeypatch.setattr(cli, "evaluate_trial", fake_evaluate)
    priors = cli._run_trained(["posture-prior"], done, specs, Path("."), [["A"], ["B"]],
                              workers=1)
    for test, train_base in (("B", 0.2), ("A", 1.0)):
        np.testing.assert_allclose(seen[test].mean["forward"], [train_base + 0.2, -train_base])
    assert [p["test"] for p in priors] == [["B"], ["A"]]
    assert all(t["simulated"]["posture-prior"] == {"valid": True} for t in done)


@needs_vendored
def test_the_grouped_fit_lowers_the_training_score_on_vendored_reaches():
    """The grouped composite's inverse-optimal-control fit (grid search, fit.cross_validate):
    the fitted weights score the training reaches at the grid's minimum, below the defaults'
    whenever a grid point beats them, and the weights matter. Two vendored reaches stand for
    two participants."""
    import dataclasses

    grid = ({"w_proximal_torque_change": 0.5, "w_proximal_energy": 0.0, "w_distal_jerk": 0.5,
             "w_distal_energy": 0.0},
            {"w_proximal_torque_change": 0.25, "w_proximal_energy": 0.25,
             "w_distal_jerk": 0.0, "w_distal_energy": 0.5},
            {"w_proximal_torque_change": 0.0, "w_proximal_energy": 0.5, "w_distal_jerk": 0.5,
             "w_distal_energy": 0.0})
    model = dataclasses.replace(models.get_model("grouped"), grid=grid)
    variants = [(label, "grouped", p) for label, _, p in fit.fit_variants([model])]
    done = []
    for code, subject in (("FR1", "A"), ("AL1", "B")):
        spec = next(s for s in trials.list_trials(VENDORED, ["ADL001"]) if s.trial == code)
        out = evaluate.evaluate_trial(spec, VENDORED, [("grouped", "grouped", {}), *variants],
                                      paths=False)
        assert not out["errors"], out["errors"]
        done.append({**out, "subject": subject})
    folds = fit.cross_validate(model, done, [["A"], ["B"]])
    for f in folds:
        # a grid point whose reach is not valid (not reached, or a jump) has no score
        scores = [g["train_score"] for g in f["grid"] if g["train_score"] is not None]
        assert len(scores) >= 2, f["grid"]
        assert f["train_score"] == min(scores)
        default = fit.score(fit.entries([t for t in done if t["subject"] in f["train"]],
                                        "grouped"))
        assert default is None or f["train_score"] <= default
        assert max(scores) > min(scores)  # the weights matter on a real reach


@needs_vendored
def test_the_cheaper_sweep_gives_the_old_entries_exactly():
    """A default variant and the grid point at its defaults share one simulation, and a
    capture handed over from an earlier call gives what capturing again gives."""
    spec = next(s for s in trials.list_trials(VENDORED, ["ADL001"]) if s.trial == "FR1")
    grid = [(fit.variant_label("pull", {"gain": 0.05}), "pull", {"gain": 0.05}),
            (fit.variant_label("pull", {"gain": 0.2}), "pull", {"gain": 0.2})]
    assert evaluate.simulation_key("pull", {}) == evaluate.simulation_key("pull", grid[0][2])
    assert evaluate.simulation_key("pull", {}) != evaluate.simulation_key("pull", grid[1][2])
    assert evaluate.simulation_key("posture-prior", {"prior": object()}) is None
    shared = evaluate.evaluate_trial(spec, VENDORED, [("pull", "pull", {}), *grid],
                                     keep_reach=True)
    reach = shared.pop("reach")
    alone = {label: evaluate.evaluate_trial(spec, VENDORED, [(label, name, p)])
             for label, name, p in [("pull", "pull", {}), *grid]}
    for label, out in alone.items():
        assert shared["simulated"][label] == out["simulated"][label]
        assert shared["paths"][label] == out["paths"][label]
    assert shared["simulated"]["pull"] is not shared["simulated"][grid[0][0]]
    again = evaluate.evaluate_trial(spec, VENDORED, [("pull", "pull", {}), *grid], reach=reach)
    assert again == shared


def test_the_sweep_pool_has_one_blas_thread_per_worker_and_restores_the_environment(
        monkeypatch):
    for name in cli.BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    with cli.sweep_executor(None, 2, None) as ex:
        import os

        seen = ex.submit(os.getenv, "OPENBLAS_NUM_THREADS").result()
    assert seen == "1"
    assert "OPENBLAS_NUM_THREADS" not in os.environ and os.environ["OMP_NUM_THREADS"] == "3"
    with cli.sweep_executor(None, 1, None) as ex:
        assert ex is None


def test_the_palm_is_compared_with_the_same_point_of_the_persons_hand(synthetic):
    """A hand turning about the wrist: the palm parts from the fingertip marker's path but not
    from the person's palm; a lost hand cluster gives no number."""
    robot, reach = synthetic
    thorax = robot.frame_pose(reach.q[0], "thorax").rotation
    assert evaluate.person_palm_rms_mm(reach, thorax) == pytest.approx(0.0, abs=1e-9)
    shifted = capture.CapturedReach(**{**reach.__dict__,
                                       "person_palm": reach.person_palm + [0.02, -0.01, 0.03]})
    assert evaluate.person_palm_rms_mm(shifted, thorax) == pytest.approx(0.0, abs=1e-9)
    bent = reach.person_palm.copy()
    bent[:, 2] += 0.03 * np.sin(np.linspace(0.0, np.pi, len(bent)))
    assert evaluate.person_palm_rms_mm(capture.CapturedReach(
        **{**reach.__dict__, "person_palm": bent}), thorax) > 5.0
    lost = reach.person_palm.copy()
    lost[3] = np.nan
    for gone in (None, lost):
        assert evaluate.person_palm_rms_mm(capture.CapturedReach(
            **{**reach.__dict__, "person_palm": gone}), thorax) is None


# ------------------------------------------------------- the body the study stands on
def test_the_models_move_the_arm_or_the_arm_and_its_girdle():
    girdle, plain = hqp.human.manikin(girdle=True), hqp.human.manikin()
    seven = capture.arm_joint_names(girdle, "left", "arm")
    nine = capture.arm_joint_names(girdle, "left", "arm+girdle")
    assert len(seven) == 7 and all(n.startswith("left_") for n in seven)
    assert not any("clavicle" in n for n in seven)
    assert set(nine) - set(seven) == {"left_clavicle_protraction", "left_clavicle_elevation"}
    assert list(nine) == [n for n in girdle.joint_names if n in nine]  # the model's order
    # without a girdle both are the arm's seven
    assert capture.arm_joint_names(plain, "left", "arm+girdle") == \
        capture.arm_joint_names(plain, "left", "arm")
    for bad in ("legs", "", None):
        with pytest.raises(hqp.errors.InvalidInputError, match="arm must be one of"):
            capture.arm_joint_names(girdle, "left", bad)


def test_an_unknown_playback_or_arm_is_refused_before_any_work(tmp_path):
    spec = trials.TrialSpec("X", "FR1", "right", "forward", tmp_path / "XFR1.csv",
                            tmp_path / "X_static.csv")  # no files: the check comes first
    with pytest.raises(hqp.errors.InvalidInputError, match="playback must be one of"):
        capture.capture_reach(spec, tmp_path, playback="markers")
    with pytest.raises(hqp.errors.InvalidInputError, match="arm must be one of"):
        capture.capture_reach(spec, tmp_path, arm="7")
    with pytest.raises(hqp.errors.InvalidInputError, match="playback must be one of"):
        cli.run(tmp_path, None, playback="markers", progress=False)
    with pytest.raises(SystemExit) as exc:
        cli.build_parser().parse_args(["--playback", "markers"])
    assert exc.value.code == 2


@needs_vendored
def test_the_follow_playback_puts_the_fingertip_on_the_persons():
    """On the girdle manikin with the trunk, shoulder, wrist and fingertip levels the
    played-back fingertip follows the marker within the issue's 15 mm goal, where the
    orientation play-back on the 23-dof manikin does not; the start stays in the limits."""
    spec = next(s for s in trials.list_trials(VENDORED, ["ADL001"]) if s.trial == "FR1")
    rms = {}
    for playback in capture.PLAYBACKS:
        reach = capture.capture_reach(spec, VENDORED, playback)
        robot = capture.subject_robot(str(VENDORED), "ADL001", playback)
        assert reach.q.shape[1] == robot.nq == (27 if playback == "follow" else 23)
        assert not evaluate.outside_limits(robot, reach.q[0])
        thorax = robot.frame_pose(reach.q[0], "thorax").rotation
        sim = evaluate.simulated_metrics(robot, reach,
                                         evaluate.playback_as_simulated(robot, reach), thorax)
        rms[playback] = (sim["fingertip_rms_mm"], evaluate.person_palm_rms_mm(reach, thorax))
        if playback == "follow":
            assert set(reach.position_residual_mm) == {"thorax_translation", "shoulder",
                                                       "wrist", "fingertip"}
            assert len(reach.arm) == 9 and sim["end_girdle_rms_deg"] == 0.0
        else:
            assert reach.position_residual_mm == {} and len(reach.arm) == 7
            assert sim["end_girdle_rms_deg"] is None
    assert rms["follow"][0] <= 15.0 < rms["orientations"][0], rms
    assert rms["follow"][1] < rms["orientations"][1], rms


@needs_vendored
def test_without_its_girdle_the_arm_cannot_reach_the_played_back_end_hand_pose():
    """The person's girdle moves the shoulder in a reach: held at its onset angles, no
    posture of the seven arm joints reaches the played-back end hand pose; with the girdle's
    two the predicted end posture does, and moves no joint outside the nine."""
    from hqp.human.models import ModelFailed

    spec = next(s for s in trials.list_trials(VENDORED, ["ADL001"]) if s.trial == "FR1")
    robot = capture.subject_robot(str(VENDORED), "ADL001", "follow")
    nine = capture.capture_reach(spec, VENDORED, "follow", "arm+girdle")
    q1 = models.predicted_end_posture(robot, nine)
    moved = [robot.joint_index_v(n) for n in nine.arm]
    rest = np.setdiff1d(np.arange(robot.nv), moved)
    np.testing.assert_array_equal(q1[rest], nine.q[0][rest])
    assert np.linalg.norm(robot.frame_pose(q1, "right_palm").translation
                          - nine.palm[-1]) < 1e-5
    seven = capture.capture_reach(spec, VENDORED, "follow", "arm")
    with pytest.raises(ModelFailed, match="no end posture reaches"):
        models.predicted_end_posture(robot, seven)
