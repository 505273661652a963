"""Tests of motion adaptation and play-back (paper §IV.B) on the manikin."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hqp
import hqp.human
from hqp.errors import HqpError, InvalidInputError, ShapeError
from hqp.human.geometry import exp3
from hqp.human.metrics import linearity_index
from hqp.human.playback import (
    PLAYBACK_SEGMENTS,
    SegmentNotFound,
    UntrackedSegmentError,
    adapt,
    manikin_bvh,
    manikin_for_subject,
    read_bvh,
    read_subject_info,
    recording_from_trajectory,
    segment_rotations,
    write_bvh,
)
from hqp_benchmarks.data import default_data_dir

#: The vendored UE-ADL subset (always present: these tests never skip).
DATA = default_data_dir()
#: The full database beside the checkout (ADL002, all trials), optional.
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue-adl"
needs_data = pytest.mark.skipif(
    not (DATA / "ADL001" / "ADL001_static.csv").is_file(),
    reason=f"the vendored UE-ADL subset is missing from {DATA} (a broken checkout)",
)
needs_shared = pytest.mark.skipif(
    not (SHARED / "ADL002" / "ADL002_static.csv").is_file(),
    reason=f"ADL002 is not vendored and the full UE-ADL database is not at {SHARED}",
)
RATE = 100.0
FRAMES = 50


# ------------------------------------------------------------------ fixtures
def simulate_reach(robot: hqp.Robot, frames: int = FRAMES) -> np.ndarray:
    """A short closed-loop reach of the right hand by the stack scheme, q of shape (k, nq)."""
    q = hqp.human.rest_configuration(robot)
    palm0 = robot.frame_pose(q, "right_palm").translation
    hand0 = robot.frame_pose(q, "right_hand").rotation
    target = palm0 + np.array([0.25, 0.10, 0.08])  # [m] forward, inwards, up
    orient = hqp.make_task("orientation", "right_hand", target=hand0, gain=0.15)
    reach = hqp.make_task("translation", "right_palm", target=target, gain=0.15)
    gaze = hqp.make_task("gaze", "head", target=target, gain=0.15)
    # A strong translation filter bends the path, so LI is not trivially zero; the gaze
    # level turns the head, so the neck joints move too.
    stack = hqp.Stack([hqp.Level([orient]), hqp.Level([reach], filter=hqp.Filter(0.6, 0.4)),
                       hqp.Level([gaze])])
    scheme = hqp.make_scheme("stack", robot, stack)
    out = [q]
    for _ in range(frames - 1):
        q = robot.integrate(q, scheme.step(q).dq)
        out.append(q)
    return np.array(out)


@pytest.fixture(scope="module")
def original():
    robot = hqp.human.manikin(stature=1.85)
    return robot, simulate_reach(robot)


@pytest.fixture(scope="module")
def small():
    return hqp.human.manikin(stature=1.65)


@pytest.fixture(scope="module")
def replayed(original, small):
    robot, q = original
    played = adapt(small, segment_rotations(robot, q, PLAYBACK_SEGMENTS), rate=RATE)
    return played


def palm_path(robot: hqp.Robot, q_traj: np.ndarray) -> np.ndarray:
    return np.array([robot.frame_pose(q, "right_palm").translation for q in q_traj])


# ---------------------------------------------------------------- round trip
def test_round_trip_recovers_every_joint(original, replayed):
    """A 1.85 m reach played back on a 1.65 m manikin gives back all 23 joint angles."""
    _, q = original
    np.testing.assert_allclose(replayed.q, q, atol=1e-7)


def test_round_trip_residuals_vanish(replayed):
    """Every segment's orientation residual is below 1e-6 rad in every frame."""
    for seg in PLAYBACK_SEGMENTS:
        assert np.nanmax(replayed.residual[seg]) < 1e-6, seg
    assert replayed.converged.all() and not replayed.skipped.any()


def test_round_trip_keeps_hand_path_linearity(original, small, replayed):
    """The played-back hand path has the original's linearity index (LI is scale-free)."""
    robot, q = original
    li_original = linearity_index(palm_path(robot, q))
    li_played = linearity_index(palm_path(small, replayed.q))
    assert li_original > 0.01  # the filter did bend the path
    assert li_played == pytest.approx(li_original, abs=1e-6)


def test_round_trip_through_bvh(original, small, tmp_path):
    """The reach exported as a BVH file, read back and played back gives the same joints."""
    robot, q = original
    write_bvh(tmp_path / "reach.bvh", manikin_bvh(robot, q, RATE))
    played = adapt(small, read_bvh(tmp_path / "reach.bvh").world_rotations(), rate=RATE)
    np.testing.assert_allclose(played.q, q, atol=1e-7)


def test_manikin_bvh_reads_back_same_orientations(original, tmp_path):
    """A manikin BVH written by the library reads back to the manikin's segment rotations."""
    robot, q = original
    write_bvh(tmp_path / "reach.bvh", manikin_bvh(robot, q, RATE, order="XYZ"))
    back = read_bvh(tmp_path / "reach.bvh").world_rotations()
    expected = segment_rotations(robot, q, PLAYBACK_SEGMENTS)
    assert set(back) == set(PLAYBACK_SEGMENTS)
    for seg in PLAYBACK_SEGMENTS:
        np.testing.assert_allclose(back[seg], expected[seg], atol=1e-9)


def test_paper_segments_recover_arm_joints(original, small):
    """With the paper's segments only (no abdomen, no head) the arm joints are recovered."""
    robot, q = original
    rots = segment_rotations(robot, q, ("thorax", "upper_arm", "forearm", "hand"))
    played = adapt(small, rots, rate=RATE)
    arm = [small.joint_index_v(f"right_{j}") for j in (
        "shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion",
        "forearm_pronation", "wrist_flexion", "wrist_deviation")]
    np.testing.assert_allclose(played.q[:, arm], q[:, arm], atol=1e-7)
    assert max(np.nanmax(r) for r in played.residual.values()) < 1e-6


def test_nan_frames_are_dropped_and_reported(original, small):
    """A segment NaN in some frames is left out of those frames' stacks and reported."""
    robot, q = original
    rots = segment_rotations(robot, q, PLAYBACK_SEGMENTS)
    rots["hand"][10:13] = np.nan
    played = adapt(small, rots, rate=RATE)
    assert played.missing["hand"].sum() == 3 and np.isnan(played.residual["hand"][10:13]).all()
    assert not played.skipped.any()
    # The other segments still drive their joints in those frames.
    elbow = small.joint_index_v("right_elbow_flexion")
    np.testing.assert_allclose(played.q[10:13, elbow], q[10:13, elbow], atol=1e-7)


def test_first_frame_calibration_absorbs_axis_offsets(original, small):
    """Segment axes rotated by a fixed offset play back exactly with calibration='first_frame'."""
    robot, q = original
    rots = segment_rotations(robot, q, PLAYBACK_SEGMENTS)
    off = exp3([0.3, -0.2, 0.5])
    skewed = {s: r @ off for s, r in rots.items()}
    played = adapt(small, skewed, rate=RATE, calibration="first_frame",
                   calibration_posture=q[0])
    np.testing.assert_allclose(played.q, q, atol=1e-7)
    np.testing.assert_allclose(played.offsets["forearm"], off.T, atol=1e-12)


def test_hqp_scheme_keeps_joint_limits(original):
    """With scheme='hqp' the play-back stays inside joint limits the stack scheme overruns."""
    robot, q = original
    narrow = hqp.human.manikin(stature=1.65,
                         ranges={"right_shoulder_flexion": (np.radians(-30), np.radians(20))})
    rots = segment_rotations(robot, q, PLAYBACK_SEGMENTS)
    assert adapt(narrow, rots, scheme="stack").limit_violations.count > 0
    played = adapt(narrow, rots, scheme="hqp", max_iterations=100)
    assert played.limit_violations.count == 0 and played.converged.all()
    # What the limited shoulder cannot follow is left in the upper-arm residual.
    assert np.nanmax(played.residual["upper_arm"]) > np.radians(10)


# ------------------------------------------------------------------ recording
def test_recording_of_a_simulation_matches_simulate(small):
    """recording_from_trajectory on a simulate() run gives its hand path and singular values."""
    from hqp.human.simulate import Waypoint, reach, simulate

    q0 = hqp.human.rest_configuration(small)
    p0 = small.frame_pose(q0, "right_palm").translation
    R0 = small.frame_pose(q0, "right_hand").rotation
    p1 = p0 + np.array([0.2, 0.05, 0.1])

    def tasks():
        return (hqp.make_task("gaze", "head", target=p1),
                hqp.make_task("translation", "right_palm"),
                hqp.make_task("orientation", "right_hand"))

    gaze, tcp, hand = tasks()
    move = reach(Waypoint("a", p0, R0), Waypoint("b", p1, R0), translation=tcp, orientation=hand,
                 gaze=gaze, gaze_from=p1, steps=30)
    sim = simulate(small, hqp.make_scheme("stack", small, [[gaze], [tcp], [hand]]), move, q0)
    gaze, tcp, hand = tasks()
    rec = recording_from_trajectory(small, sim.q, RATE, [[gaze], [tcp], [hand]])
    assert type(rec) is type(sim) and len(rec) == len(sim)
    np.testing.assert_allclose(rec.hand_position, sim.hand_position, atol=1e-12)
    np.testing.assert_allclose(rec.gaze_point, sim.gaze_point, atol=1e-12)
    # Targets differ only by the simulation's tracking error (next sample vs next state).
    np.testing.assert_allclose(rec.global_singular_values, sim.global_singular_values, rtol=1e-3)
    np.testing.assert_allclose(rec.level_singular_values, sim.level_singular_values, rtol=1e-3)


# ----------------------------------------------------------------- bad input
def test_wrong_shape_raises_shape_error(small):
    """An orientation array that is not (k, 3, 3) raises ShapeError."""
    with pytest.raises(ShapeError, match="upper_arm"):
        adapt(small, {"thorax": np.tile(np.eye(3), (4, 1, 1)), "upper_arm": np.eye(3)})


def test_unequal_frame_counts_raise_shape_error(small):
    """Segments with different frame counts raise ShapeError."""
    with pytest.raises(ShapeError, match="frame counts"):
        adapt(small, {"thorax": np.tile(np.eye(3), (4, 1, 1)),
                      "hand": np.tile(np.eye(3), (5, 1, 1))})


def test_unknown_segment_raises_segment_not_found(small):
    """A segment the manikin lacks raises SegmentNotFound, a LookupError naming the valid ones."""
    rots = {"thorax": np.tile(np.eye(3), (4, 1, 1)), "shoulder": np.tile(np.eye(3), (4, 1, 1))}
    with pytest.raises(SegmentNotFound, match="upper_arm") as err:
        adapt(small, rots)
    assert isinstance(err.value, HqpError) and isinstance(err.value, LookupError)


def test_all_nan_segment_raises(small):
    """A segment NaN in every frame raises UntrackedSegmentError naming it."""
    rots = {"thorax": np.tile(np.eye(3), (4, 1, 1)), "forearm": np.full((4, 3, 3), np.nan)}
    with pytest.raises(UntrackedSegmentError, match="forearm"):
        adapt(small, rots)


def test_non_rotation_raises(small):
    """A matrix that is not a rotation (here a reflection) raises InvalidInputError."""
    bad = np.tile(np.diag([1.0, 1.0, -1.0]), (4, 1, 1))
    with pytest.raises(InvalidInputError, match="not a rotation"):
        adapt(small, {"hand": bad})


def test_robot_without_segment_frame_raises():
    """Playing back onto a robot that lacks a segment's frame raises FrameNotFound."""
    urdf = """<robot name="stick"><link name="base"/><link name="tip"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="tip"/>
      <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    robot = hqp.Robot.from_urdf_string(urdf)
    with pytest.raises(hqp.errors.FrameNotFound, match="right_hand"):
        adapt(robot, {"hand": np.tile(np.eye(3), (4, 1, 1))})


# -------------------------------------------------------------------- stature
def test_stature_from_subject_metadata():
    """manikin_for_subject takes the stature from the metadata and a parameter overrides it."""
    robot = manikin_for_subject({"height": 1.702, "mass": 96.0, "gender": "F"})
    tall = manikin_for_subject({"height": 1.702}, stature=1.9)
    q = np.zeros(robot.nq)
    eye = robot.frame_pose(q, "head").translation[2]
    assert eye / tall.frame_pose(q, "head").translation[2] == pytest.approx(1.702 / 1.9)


def test_no_stature_raises():
    """manikin_for_subject without a height or a stature raises InvalidInputError."""
    with pytest.raises(InvalidInputError, match="stature"):
        manikin_for_subject({"mass": 60.0})


# ------------------------------------------------------------------ real data
@pytest.fixture(scope="module")
def real():
    from hqp_benchmarks.playback import play_trial

    info = read_subject_info(DATA / "ADLinfo.xlsx", "ADL001")
    return play_trial(DATA, "ADL001", "FR1", manikin_for_subject(info))


@needs_data
def test_real_median_residuals_are_finite(real):
    """ADL001FR1 plays back with a finite median residual per segment; thorax and arm exact."""
    med = real.playback.median_residual()
    assert set(med) == {"thorax", "upper_arm", "forearm", "hand"}
    assert all(np.isfinite(v) for v in med.values())
    # 3 shoulder joints match the upper arm exactly; the forearm keeps the carrying angle
    # the manikin's elbow lacks (about 20 degrees for this subject).
    assert med["thorax"] < 1e-6 and med["upper_arm"] < 1e-6
    assert np.radians(10) < med["forearm"] < np.radians(30)


@needs_data
def test_real_elbow_flexion_correlates_with_lab(real):
    """Played-back elbow flexion follows the lab's: correlation > 0.8, finite RMS difference."""
    cmp = real.comparison["elbow_flexion"]
    assert np.isfinite(cmp.rms) and np.isfinite(cmp.rms_static)
    assert cmp.correlation > 0.8
    # Both referred to the static trial the angles agree within 10 degrees RMS.
    assert cmp.rms_static < 10.0


@needs_data
def test_real_pronation_compared_with_lab(real):
    """Played-back pronation tracks the lab's pronation-supination, with the opposite sign."""
    cmp = real.comparison["forearm_pronation"]
    assert np.isfinite(cmp.rms) and np.isfinite(cmp.correlation)
    # The lab's sign convention is the opposite of the manikin's (pronation > 0).
    assert cmp.correlation < -0.8


# ------------------------------------------------------- lab conventions
@pytest.fixture(scope="module")
def vendored():
    """Every vendored trial (both hands, forward and across) played back once."""
    from hqp_benchmarks.data import UE_ADL_TRIALS
    from hqp_benchmarks.playback import play_trial

    robot = manikin_for_subject(read_subject_info(DATA / "ADLinfo.xlsx", "ADL001"))
    return {code: play_trial(DATA, "ADL001", code, robot) for code in UE_ADL_TRIALS}


def test_lab_angle_applies_sign_and_static_zero():
    """lab = sign * (q - static) for zero="static", sign * q for zero="none"."""
    from hqp.human.playback import UE_ADL_ANGLES, LabAngle, lab_angle

    pron = UE_ADL_ANGLES["forearm pronation-supination"]
    assert pron.sign == -1.0 and pron.zero == "static" and pron.twist == "forearm"
    np.testing.assert_allclose(lab_angle(pron, np.array([10.0, 30.0]), 10.0), [0.0, -20.0])
    raw = LabAngle("x", "elbow_flexion", +1.0, zero="none")
    np.testing.assert_allclose(lab_angle(raw, np.array([10.0, 30.0]), 10.0), [10.0, 30.0])
    assert pron.manikin_joint("L") == "left_forearm_pronation"
    assert pron.manikin_joint("right") == "right_forearm_pronation"
    with pytest.raises(HqpError, match="side"):
        pron.manikin_joint("X")


def test_trial_codes_sides_and_discovery():
    """Trial codes name the hand; the vendored folder lists its subject and 4 trials."""
    from hqp_benchmarks.data import find_subjects
    from hqp_benchmarks.playback import find_trials, trial_side

    assert [trial_side(c) for c in ("FR1", "AL3", "DR1")] == ["R", "L", "R"]
    with pytest.raises(HqpError, match="UE-ADL code"):
        trial_side("XX1")
    assert find_subjects(DATA) == ["ADL001"]
    assert find_trials(DATA, "ADL001") == ["FR1", "FL1", "AR1", "AL1"]


def test_left_trials_play_back_the_left_arm(vendored):
    """A left-hand trial drives the left arm: its right arm stays at rest."""
    tp = vendored["AL1"]
    assert tp.side == "L" and tp.playback.side == "left"
    robot = manikin_for_subject(read_subject_info(DATA / "ADLinfo.xlsx", "ADL001"))
    left = tp.playback.q[:, robot.joint_index_v("left_elbow_flexion")]
    right = tp.playback.q[:, robot.joint_index_v("right_elbow_flexion")]
    assert np.ptp(left) > np.radians(40) and np.ptp(right) < 1e-9


def test_conventions_make_pronation_like_for_like(vendored):
    """In the lab's convention (opposite sign, static zero, forearm-cluster twist) the
    played-back pronation correlates positively with the lab's on every vendored trial,
    both hands, and agrees within 10 deg RMS; the former comparison (hand twist, raw)
    was off by more than 50 deg RMS."""
    for code, tp in vendored.items():
        c = tp.conventions["forearm pronation-supination"]
        assert c.correlation > 0.5 and c.rms < 10.0, (code, c)
        assert tp.comparison["forearm_pronation"].rms > 50.0, code


def test_conventions_elbow_and_shoulder_follow_the_lab(vendored):
    """Elbow flexion (static zero) within 8 deg RMS at r > 0.97; the shoulder's three
    angles keep the table's signs (r > 0.5) on every vendored trial."""
    for code, tp in vendored.items():
        e = tp.conventions["elbow flexion-extension"]
        assert e.correlation > 0.97 and e.rms < 8.0, (code, e)
        for column in ("Shoulder flexion-extension", "Shoulder horiz abd-adduction",
                       "Shoulder internal-external rotation"):
            assert tp.conventions[column].correlation > 0.5, (code, column)
        assert all(np.isfinite(c.rms) for c in tp.conventions.values())


@pytest.mark.skipif(not (SHARED / "ADL002" / "ADL002AL2.csv").is_file(),
                    reason=f"ADL002 is not vendored and the full database is not at {SHARED}")
def test_conventions_hold_on_the_second_participant():
    """On ADL002 (never used to set the table) AL2, where the former hand-twist comparison
    gave r = 0.00, the converted pronation correlates positively with the lab's."""
    from hqp_benchmarks.playback import play_trial

    robot = manikin_for_subject(read_subject_info(SHARED / "ADLinfo.xlsx", "ADL002"))
    tp = play_trial(SHARED, "ADL002", "AL2", robot)
    c = tp.conventions["forearm pronation-supination"]
    assert c.correlation > 0.4 and c.rms < 20.0, c


def test_playback_command_runs_on_any_folder_of_the_layout(tmp_path):
    """``playback --data DIR`` on a copy of one vendored trial writes the report with the
    conventions table; a folder without the data exits with status 2."""
    import shutil

    from hqp_benchmarks.playback import main

    folder = tmp_path / "ue-adl"
    (folder / "ADL001").mkdir(parents=True)
    shutil.copy(DATA / "ADLinfo.xlsx", folder)
    for name in ("ADL001_static.csv", "ADL001FR1.csv", "ADL001FR1angles.csv"):
        shutil.copy(DATA / "ADL001" / name, folder / "ADL001")
    out = tmp_path / "out"
    assert main(["--data", str(folder), "--out", str(out), "--no-figures", "--detail"]) == 0
    text = (out / "playback.md").read_text(encoding="utf-8")
    assert "| forearm pronation-supination | `<side>_forearm_pronation` | -1 | static |" in text
    assert "| ADL001 | FR1 |" in text
    assert main(["--data", str(tmp_path / "nowhere"), "--out", str(out)]) == 2
    assert main(["--data", str(folder), "--trials", "AL1", "--out", str(out)]) == 2
