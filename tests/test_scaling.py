"""The manikin scaled from a static trial's markers (hqp.human.scaling)."""

from pathlib import Path

import numpy as np
import pytest

import hqp
import hqp.errors
import hqp.human
from hqp.human.body import SEGMENT_LENGTHS, segment_lengths
from hqp.human.playback import MarkerData, read_vicon_csv, segment_orientations
from hqp.human.scaling import (
    fingertip_in_hand,
    fingertip_point,
    measure_segments,
    scaled_manikin,
    scaling_residuals,
)

DATA = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "ue-adl"
TRUE = {"upper_arm": 0.301, "forearm": 0.236, "hand": 0.192, "biacromial": 0.377}


def _synthetic_static(robot: hqp.Robot, q: np.ndarray, frames: int = 3) -> MarkerData:
    """Landmarks of both arms placed on ``robot`` at ``q`` (manikin world, metres)."""
    points = {}
    for side, s in (("right", "R"), ("left", "L")):
        ua = robot.frame_pose(q, f"{side}_upper_arm")
        fa = robot.frame_pose(q, f"{side}_forearm")
        hand = robot.frame_pose(q, f"{side}_hand")
        points[f"{s}GTH"] = ua.translation
        # epicondyles 4 cm either side of the elbow centre, styloids 2.5 cm
        across = fa.rotation[:, 1]
        points[f"{s}LEP"] = fa.translation - 0.04 * across
        points[f"{s}MEP"] = fa.translation + 0.04 * across
        points[f"{s}SPR"] = hand.translation + 0.025 * hand.rotation[:, 1]
        points[f"{s}SPU"] = hand.translation - 0.025 * hand.rotation[:, 1]
        points[f"{s}FTP"] = fingertip_point(robot, q, side)
        points[f"{s}FB"] = hand.translation + 0.1 * hand.rotation[:, 0]
    names = list(points)
    pos = np.repeat(np.array([points[n] for n in names])[None], frames, axis=0)
    return MarkerData(rate=100.0, frames=np.arange(frames), names=names, subject="",
                      positions=pos)


def test_segment_lengths_default_and_override():
    default = segment_lengths(1.8)
    assert default == pytest.approx({k: r * 1.8 for k, r in SEGMENT_LENGTHS.items()})
    over = segment_lengths(1.8, {"forearm": 0.3})
    assert over["forearm"] == 0.3 and over["hand"] == default["hand"]
    robot = hqp.human.manikin(1.8, lengths={"forearm": 0.3})
    q = robot.neutral()
    elbow = robot.frame_pose(q, "right_forearm").translation
    wrist = robot.frame_pose(q, "right_hand").translation
    assert np.linalg.norm(wrist - elbow) == pytest.approx(0.3, abs=1e-12)


@pytest.mark.parametrize("bad", [{"shin": 0.4}, {"hand": -0.1}, {"hand": float("nan")},
                                 {"hand": 19.0}, [("hand", 0.2)]])
def test_bad_lengths_raise(bad):
    with pytest.raises(hqp.errors.InvalidInputError):
        hqp.human.manikin(1.75, lengths=bad)


@pytest.mark.parametrize("posture", ["neutral", "rest"])
def test_scaling_recovers_known_lengths(posture):
    truth = hqp.human.manikin(1.70, lengths=TRUE)
    q = truth.neutral() if posture == "neutral" else hqp.human.rest_configuration(truth)
    static = _synthetic_static(truth, q)
    scaling = measure_segments(static, stature=1.70)
    assert scaling.lengths == pytest.approx(TRUE, abs=1e-12)
    assert scaling.unmeasured == ("trunk",)
    assert scaling.scale_factors["hand"] == pytest.approx(TRUE["hand"] / (0.108 * 1.70))

    scaled, _ = scaled_manikin(static, {"height": 1.70}, carrying=False)
    default = hqp.human.manikin(1.70)
    for side in ("R", "L"):
        fitted = scaling_residuals(scaled, static, q, side, np.eye(3))
        assert max(fitted.distance.values()) < 1e-9
        assert fitted.lengths == pytest.approx({k: TRUE[k] for k in fitted.lengths}, abs=1e-12)
        # the stature manikin in the same posture misses the landmarks
        assert max(scaling_residuals(default, static, q, side, np.eye(3)).distance.values()) \
            > 0.01


def test_scaling_one_side_and_missing_marker():
    truth = hqp.human.manikin(1.70, lengths=TRUE)
    static = _synthetic_static(truth, truth.neutral())
    right = measure_segments(static, 1.70, sides=("R",))
    assert "biacromial" not in right.lengths and "biacromial" in right.unmeasured
    gone = MarkerData(static.rate, static.frames, static.names, "",
                      np.where(np.array([n == "LFTP" for n in static.names])[None, :, None],
                               np.nan, static.positions))
    with pytest.raises(hqp.errors.HqpError, match="LFTP"):
        measure_segments(gone, 1.70)
    with pytest.raises(hqp.errors.InvalidInputError):
        measure_segments(static, 1.70, sides=("X",))
    with pytest.raises(hqp.errors.InvalidInputError):
        scaled_manikin(static, {"height": 1.7}, lengths={"hand": 0.2})


def test_scaled_vendored_static_improves_the_elbow():
    """On the vendored ADL001 static trial the scaled manikin puts the elbow centre closer."""
    static = read_vicon_csv(DATA / "ADL001" / "ADL001_static.csv")
    info = {"height": 1.702, "mass": 96.0, "gender": "F"}
    scaled, scaling = scaled_manikin(static, info)
    stature = hqp.human.manikin(1.702, mass=96.0, sex="female")
    so = segment_orientations(static, static, side="R", world="subject", thorax="still")
    q_scaled = hqp.human.playback.adapt(scaled, so, side="right").q[0]
    q_stature = hqp.human.playback.adapt(stature, so, side="right").q[0]
    r_scaled = scaling_residuals(scaled, static, q_scaled, "R", so.world_rotation)
    r_stature = scaling_residuals(stature, static, q_stature, "R", so.world_rotation)
    assert r_scaled.distance["elbow"] < r_stature.distance["elbow"]
    # the measured right upper arm is the mean of both sides on the manikin
    assert scaling.lengths["upper_arm"] == pytest.approx(
        np.mean([scaling.per_side[s]["upper_arm"] for s in "RL"]))


@pytest.mark.parametrize("side", ["right", "left"])
def test_carrying_angle_reads_back_through_the_elbow_decomposition(side):
    from hqp.human.playback import elbow_angles, segment_rotations

    robot = hqp.human.manikin(1.7, carrying_angle=0.4)
    q = robot.neutral()
    q[robot.joint_index_v(f"{side}_elbow_flexion")] = 0.7
    q[robot.joint_index_v(f"{side}_forearm_pronation")] = 0.3
    q[robot.joint_index_v(f"{side}_shoulder_flexion")] = 0.5
    rots = segment_rotations(robot, q[None], ["upper_arm", "forearm"], side)
    angles = elbow_angles(rots["upper_arm"][0], rots["forearm"][0], side[0].upper())
    assert angles == pytest.approx([0.7, 0.4, 0.3], abs=1e-12)
    # the segment lengths are kept along the tilted forearm
    e = robot.frame_pose(q, f"{side}_forearm").translation
    w = robot.frame_pose(q, f"{side}_hand").translation
    assert np.linalg.norm(w - e) == pytest.approx(0.146 * 1.7)


@pytest.mark.parametrize("bad", [-0.1, 0.8, float("nan"), "0.2", True])
def test_bad_carrying_angle_raises(bad):
    with pytest.raises(hqp.errors.InvalidInputError, match="carrying_angle"):
        hqp.human.manikin(1.7, carrying_angle=bad)


def test_carrying_angle_from_the_vendored_static_puts_the_wrist_back():
    static = read_vicon_csv(DATA / "ADL001" / "ADL001_static.csv")
    info = {"height": 1.702, "mass": 96.0, "gender": "F"}
    straight, _ = scaled_manikin(static, info, carrying=False)
    carrying, scaling = scaled_manikin(static, info)
    assert 0.2 < scaling.carrying_angle < 0.6  # people's are 0.1-0.4 rad extended
    so = segment_orientations(static, static, side="R", world="subject", thorax="still")
    out = {}
    for name, robot in (("straight", straight), ("carrying", carrying)):
        q = hqp.human.playback.adapt(robot, so, side="right").q[0]
        out[name] = scaling_residuals(robot, static, q, "R", so.world_rotation).distance
    assert out["carrying"]["wrist"] < 0.5 * out["straight"]["wrist"]


def test_playback_scaled_section_reports_the_palm_distance():
    from types import SimpleNamespace

    from hqp_benchmarks.playback.scaling import palm_to_fingertip_mm, scaled_section

    robot = hqp.human.manikin(1.7)
    q = np.repeat(hqp.human.rest_configuration(robot)[None], 5, axis=0)
    q[:, robot.joint_index_v("right_shoulder_flexion")] += np.linspace(0.0, 0.5, 5)
    palm = np.array([robot.frame_pose(qk, "right_palm").translation for qk in q])
    tp = SimpleNamespace(onset=0, offset=4, side="R", playback=SimpleNamespace(q=q),
                         fingertip=palm + np.array([0.3, 0.0, 0.0]))
    assert palm_to_fingertip_mm(robot, tp) == pytest.approx(0.0, abs=1e-9)  # offsets cancel
    tp.fingertip = palm * np.array([1.0, 1.0, 0.0])  # flattened: the paths differ
    assert palm_to_fingertip_mm(robot, tp) > 1.0
    truth = hqp.human.manikin(1.70, lengths=TRUE)
    scaling = measure_segments(_synthetic_static(truth, truth.neutral()), 1.70)
    text = "\n".join(scaled_section({"S1": scaling}, {"S1": {"FR1": 12.0, "AR1": 20.0}},
                                    {"S1": {"FR1": 30.0, "AR1": 40.0}}))
    assert "median 16.0 mm" in text and "stature manikin median 35.0 mm" in text
    assert "| upper_arm |" in text


@pytest.mark.parametrize("posture", ["neutral", "rest"])
def test_fingertip_marker_is_registered_on_the_hand(posture):
    """A marker off the hand's axis (index finger, dorsal) is found in the hand frame and
    carried by the scaled manikin's hand, as OpenSim attaches markers to bodies."""
    local = {"right": np.array([0.181, 0.013, 0.009]), "left": np.array([0.181, -0.017, 0.004])}
    truth = hqp.human.manikin(1.70, lengths={**TRUE, "hand": float(np.linalg.norm(local["right"]))})
    q = truth.neutral() if posture == "neutral" else hqp.human.rest_configuration(truth)
    static = _synthetic_static(truth, q)
    names, pos = list(static.names), static.positions.copy()
    for side, s, radial in (("right", "R", -1.0), ("left", "L", 1.0)):
        hand = truth.frame_pose(q, f"{side}_hand")
        # the radial styloid on the thumb side: the hand frame's -y (right) / +y (left)
        for name, k in ((f"{s}SPR", radial), (f"{s}SPU", -radial)):
            pos[:, names.index(name)] = hand.translation + 0.025 * k * hand.rotation[:, 1]
        pos[:, names.index(f"{s}FTP")] = hand.translation + hand.rotation @ local[side]
    static = MarkerData(rate=100.0, frames=static.frames, names=names, subject="",
                        positions=pos)
    for side, s in (("right", "R"), ("left", "L")):
        assert fingertip_in_hand(static, s) == pytest.approx(local[side], abs=1e-12)
    scaled, _ = scaled_manikin(static, {"height": 1.70}, carrying=False)
    for side, s in (("right", "R"), ("left", "L")):
        marker = pos[0, names.index(f"{s}FTP")]
        assert fingertip_point(scaled, q, side) == pytest.approx(marker, abs=1e-9)
        # without the registration the point is on the hand's axis: 1-2 cm off
        plain, _ = scaled_manikin(static, {"height": 1.70}, carrying=False, fingertips=False)
        assert np.linalg.norm(fingertip_point(plain, q, side) - marker) > 0.01


def test_fingertips_bad_input_raises():
    for bad in ({"middle": (0.1, 0, 0)}, {"right": (0.1, 0.0)}, {"right": (0.1, np.nan, 0)},
                [("right", (0.1, 0, 0))], {"right": "tip"}):
        with pytest.raises(hqp.errors.InvalidInputError):
            hqp.human.manikin(1.75, fingertips=bad)


SIDES_APART = {"right_upper_arm": 0.257, "left_upper_arm": 0.214, "right_forearm": 0.226,
               "left_forearm": 0.233, "right_hand": 0.150, "left_hand": 0.171}


@pytest.mark.parametrize("posture", ["neutral", "rest"])
def test_scaling_recovers_known_per_side_lengths(posture):
    """Synthetic markers on a manikin whose arms differ give each side back (ADL002-like)."""
    truth = hqp.human.manikin(1.64, lengths={"biacromial": 0.33, **SIDES_APART})
    q = truth.neutral() if posture == "neutral" else hqp.human.rest_configuration(truth)
    rng = np.random.default_rng(20)
    q[7:] += rng.uniform(-0.2, 0.2, truth.model.nq - 7)  # arms off their neutral
    q = np.clip(q, truth.lower, truth.upper)
    static = _synthetic_static(truth, q)
    scaling = measure_segments(static, stature=1.64)
    for s, side in (("R", "right"), ("L", "left")):
        for key in ("upper_arm", "forearm", "hand"):
            assert scaling.per_side[s][key] == pytest.approx(SIDES_APART[f"{side}_{key}"],
                                                             abs=1e-12)
    mean, apart = (scaled_manikin(static, {"height": 1.64}, carrying=False, per_side=flag)
                   for flag in (False, True))
    assert apart[1].manikin_lengths() == pytest.approx(
        {**mean[1].lengths, **SIDES_APART}, abs=1e-12)
    for s in ("R", "L"):
        fitted = scaling_residuals(apart[0], static, q, s, np.eye(3))
        assert max(fitted.distance.values()) < 1e-9
        # one length for both arms misses the elbow by the sides' half difference
        averaged = scaling_residuals(mean[0], static, q, s, np.eye(3))
        assert averaged.distance["elbow"] == pytest.approx((0.257 - 0.214) / 2, abs=1e-9)
    assert "used per side" in apart[1].table()[0] and "257.0 / 214.0" in "".join(
        apart[1].table())


def test_per_side_carrying_angles_read_back_per_elbow():
    from hqp.human.playback import elbow_angles, segment_rotations

    robot = hqp.human.manikin(1.7, carrying_angle={"right": 0.45, "left": 0.30})
    q = robot.neutral()
    for side, angle in (("right", 0.45), ("left", 0.30)):
        q[robot.joint_index_v(f"{side}_elbow_flexion")] = 0.6
        rots = segment_rotations(robot, q[None], ["upper_arm", "forearm"], side)
        got = elbow_angles(rots["upper_arm"][0], rots["forearm"][0], side[0].upper())
        assert got == pytest.approx([0.6, angle, 0.0], abs=1e-12)


def test_per_side_scaling_of_the_vendored_static():
    """Each elbow gets its own measured carrying angle, each arm its own lengths."""
    from hqp.human.scaling import measure_carrying_angle

    static = read_vicon_csv(DATA / "ADL001" / "ADL001_static.csv")
    info = {"height": 1.702, "mass": 96.0, "gender": "F"}
    robot, scaling = scaled_manikin(static, info, per_side=True)
    measured = measure_carrying_angle(static)
    assert scaling.manikin_carrying_angle() == pytest.approx(
        {"right": measured["R"], "left": measured["L"]})
    assert abs(measured["R"] - measured["L"]) > np.radians(2)  # the sides differ here
    q = robot.neutral()
    for s, side in (("R", "right"), ("L", "left")):
        e = robot.frame_pose(q, f"{side}_forearm").translation
        w = robot.frame_pose(q, f"{side}_hand").translation
        assert np.linalg.norm(w - e) == pytest.approx(scaling.per_side[s]["forearm"])
    _, mean = scaled_manikin(static, info)
    assert mean.manikin_carrying_angle() == pytest.approx(np.mean(list(measured.values())))


def test_per_side_lengths_keep_the_default_manikin_and_the_masses():
    """Per-side keys only move that side; both arms weigh the same (de Leva fractions)."""
    base = hqp.human.manikin(1.75)
    both = hqp.human.manikin(1.75, lengths={"upper_arm": 0.30})
    left = hqp.human.manikin(1.75, lengths={"upper_arm": 0.30, "left_upper_arm": 0.25})
    q = base.neutral()

    def upper(robot, side):
        return np.linalg.norm(robot.frame_pose(q, f"{side}_forearm").translation
                              - robot.frame_pose(q, f"{side}_upper_arm").translation)

    assert upper(left, "right") == pytest.approx(0.30) and upper(left, "left") == \
        pytest.approx(0.25)
    assert upper(both, "left") == pytest.approx(0.30)
    masses = [sum(i.mass for i in r.model.inertias) for r in (base, both, left)]
    assert masses == pytest.approx([masses[0]] * 3, abs=1e-9)
    # the shorter left upper arm carries its mass closer to the shoulder (de Leva CoM fraction)
    com = {side: left.model.inertias[left.model.getJointId(f"{side}_shoulder_rotation")].lever
           for side in ("right", "left")}
    assert np.linalg.norm(com["left"]) == pytest.approx(np.linalg.norm(com["right"]) * 25 / 30)


@pytest.mark.parametrize("bad", [{"middle_upper_arm": 0.3}, {"left_upper_arm": -0.2},
                                 {"right_trunk": 0.5}])
def test_bad_per_side_lengths_raise(bad):
    with pytest.raises(hqp.errors.InvalidInputError):
        hqp.human.manikin(1.75, lengths=bad)


@pytest.mark.parametrize("bad", [{"right": 0.3}, {"right": 0.3, "left": 0.9},
                                 {"right": 0.3, "middle": 0.2}, {"right": 0.3, "left": True}])
def test_bad_per_side_carrying_angles_raise(bad):
    with pytest.raises(hqp.errors.InvalidInputError, match="carrying_angle"):
        hqp.human.manikin(1.75, carrying_angle=bad)


def test_per_side_with_one_side_measured_and_bad_flag():
    truth = hqp.human.manikin(1.64, lengths={"biacromial": 0.33, **SIDES_APART})
    static = _synthetic_static(truth, truth.neutral())
    robot, scaling = scaled_manikin(static, {"height": 1.64}, sides=("L",), carrying=False,
                                    per_side=True)
    lengths = scaling.manikin_lengths()
    assert lengths["left_upper_arm"] == pytest.approx(0.214)
    assert "right_upper_arm" not in lengths  # the unmeasured right arm takes the common length
    assert lengths["upper_arm"] == pytest.approx(0.214)
    assert scaling.manikin_carrying_angle() == 0.0  # not measured
    q = robot.neutral()
    for side in ("right", "left"):
        assert np.linalg.norm(robot.frame_pose(q, f"{side}_forearm").translation
                              - robot.frame_pose(q, f"{side}_upper_arm").translation) == \
            pytest.approx(0.214)
    for bad in ("yes", 1, None):
        with pytest.raises(hqp.errors.InvalidInputError, match="per_side"):
            scaled_manikin(static, {"height": 1.64}, per_side=bad)
