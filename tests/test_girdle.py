"""The opt-in shoulder girdle: manikin(girdle=True), its scaling and its play-back."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hqp
from hqp.errors import InvalidInputError, ShapeError
from hqp.human.body import (
    FRAME_NAMES,
    GIRDLE_JOINT_NAMES,
    JOINT_NAMES,
    default_clavicle,
    manikin,
    manikin_urdf,
    rest_configuration,
)
from hqp.human.playback import MarkerData, adapt, segment_rotations
from hqp.human.playback.girdle import shoulder_centre_displacement, thoracohumeral_angles
from hqp.human.scaling import measure_clavicle, scaled_manikin

H = 1.75


@pytest.fixture(scope="module")
def plain() -> hqp.Robot:
    return manikin()


@pytest.fixture(scope="module")
def girdle() -> hqp.Robot:
    return manikin(girdle=True)


def _q(robot: hqp.Robot, **angles: float) -> np.ndarray:
    q = np.zeros(robot.nq)
    for name, value in angles.items():
        q[robot.joint_names.index(name)] = value
    return q


# ------------------------------------------------------------------ the model
def test_default_manikin_is_the_papers_23_dof(plain):
    """Without the option: 23 dof, 58 frames, the palm where the stature ratios put it."""
    assert plain.nq == plain.nv == 23 and plain.joint_names == list(JOINT_NAMES)
    assert plain.model.nframes == 58
    assert not any("clavicle" in f for f in plain.frame_names)
    # q = 0: shoulder (0, -0.1295 H, 0.288 H), arm straight down 0.332 H, palm 0.4 x hand
    # down and 0.1 x hand towards +y (volar, right hand).
    palm = plain.frame_pose(np.zeros(23), "right_palm").translation
    expected = (0.0, -0.1295 * H + 0.0108 * H, 0.288 * H - 0.332 * H - 0.0432 * H)
    np.testing.assert_allclose(palm, expected, atol=1e-12)
    assert manikin_urdf() == manikin_urdf(girdle=False)


def test_girdle_joints_order_and_limits(girdle):
    """27 dof: each arm's chain starts with protraction then elevation, cited ranges."""
    assert girdle.nq == girdle.nv == 27 and girdle.joint_names == list(GIRDLE_JOINT_NAMES)
    assert [n for n in GIRDLE_JOINT_NAMES if n not in JOINT_NAMES] == [
        "right_clavicle_protraction", "right_clavicle_elevation",
        "left_clavicle_protraction", "left_clavicle_elevation"]
    for side in ("right", "left"):
        i = girdle.joint_names.index(f"{side}_clavicle_protraction")
        j = girdle.joint_names.index(f"{side}_clavicle_elevation")
        assert (i, j) == (girdle.joint_names.index(f"{side}_shoulder_flexion") - 2, i + 1)
        np.testing.assert_allclose(np.degrees([girdle.lower[i], girdle.upper[i]]), [-30, 30])
        np.testing.assert_allclose(np.degrees([girdle.lower[j], girdle.upper[j]]), [-10, 45])
    assert all(f in girdle.frame_names for f in FRAME_NAMES)
    assert {"right_clavicle", "left_clavicle"} <= set(girdle.frame_names)


def test_girdle_at_zero_puts_every_frame_where_the_plain_manikin_has_it(plain, girdle):
    rng = np.random.default_rng(3)
    for _ in range(5):
        qp = rng.uniform(plain.lower, plain.upper)
        qg = np.zeros(27)
        for k, name in enumerate(JOINT_NAMES):
            qg[girdle.joint_names.index(name)] = qp[k]
        for frame in plain.frame_names:
            if frame in girdle.frame_names:
                np.testing.assert_allclose(girdle.frame_pose(qg, frame).homogeneous,
                                           plain.frame_pose(qp, frame).homogeneous, atol=1e-12)
    np.testing.assert_allclose(rest_configuration(girdle)[[9, 10, 18, 19]], 0.0)


@pytest.mark.parametrize("side", ["right", "left"])
def test_girdle_signs_move_the_shoulder_forward_and_up(girdle, side):
    """Protraction moves the shoulder centre forward, elevation up, by |clavicle| x angle."""
    q0 = np.zeros(27)
    p0 = girdle.frame_pose(q0, f"{side}_shoulder").translation
    c = default_clavicle(H)
    a = 0.2
    fwd = girdle.frame_pose(_q(girdle, **{f"{side}_clavicle_protraction": a}),
                            f"{side}_shoulder").translation - p0
    up = girdle.frame_pose(_q(girdle, **{f"{side}_clavicle_elevation": a}),
                           f"{side}_shoulder").translation - p0
    chord = 2 * math.sin(a / 2)
    assert fwd[0] > 0 and abs(fwd[2]) < 1e-12
    assert np.linalg.norm(fwd) == pytest.approx(chord * np.hypot(c[0], c[1]))
    assert up[2] > 0 and abs(up[0]) < 1e-12
    assert np.linalg.norm(up) == pytest.approx(chord * np.hypot(c[1], c[2]))
    # the shoulder moves on a sphere about the SC joint: its distance is the clavicle's
    sc = girdle.frame_pose(q0, f"{side}_clavicle").translation
    for q in (_q(girdle, **{f"{side}_clavicle_protraction": -0.3,
                            f"{side}_clavicle_elevation": 0.5}),):
        d = girdle.frame_pose(q, f"{side}_shoulder").translation - sc
        assert np.linalg.norm(d) == pytest.approx(np.linalg.norm(c))


def test_girdle_left_mirrors_right(girdle):
    rng = np.random.default_rng(5)
    S = np.diag([1.0, -1.0, 1.0])
    for _ in range(3):
        q = np.zeros(27)
        arm = rng.uniform(girdle.lower[9:18], girdle.upper[9:18])
        q[9:18] = arm
        q[18:27] = arm
        r = girdle.frame_pose(q, "right_upper_arm").translation
        left = girdle.frame_pose(q, "left_upper_arm").translation
        np.testing.assert_allclose(left, S @ r, atol=1e-12)


def test_clavicle_argument(girdle):
    c = np.array([-0.03, -0.16, 0.03])
    robot = manikin(girdle=True, clavicle=c)
    q = np.zeros(27)
    d = (robot.frame_pose(q, "right_shoulder").translation
         - robot.frame_pose(q, "right_clavicle").translation)
    np.testing.assert_allclose(d, c, atol=1e-12)
    # the shoulder centre stays where the manikin puts it; only the SC joint moves
    np.testing.assert_allclose(robot.frame_pose(q, "right_shoulder").translation,
                               girdle.frame_pose(q, "right_shoulder").translation, atol=1e-12)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"clavicle": (-0.03, -0.16, 0.03)}, "girdle=True"),
    ({"girdle": True, "clavicle": (0.0, 0.16, 0.0)}, "y < 0"),
    ({"girdle": True, "clavicle": (0.0, -1.6, 0.0)}, "0.05-0.4"),
    ({"girdle": True, "clavicle": (0.0, float("nan"), 0.0)}, "finite"),
    ({"girdle": True, "clavicle": "abc"}, "3 finite"),
    ({"girdle": "yes"}, "True or False"),
    ({"girdle": True, "ranges": {"right_clavicle_elevaton": (0, 1)}}, "clavicle_elevation"),
])
def test_bad_girdle_arguments_raise(kwargs, fragment):
    with pytest.raises(InvalidInputError, match=fragment):
        manikin(**kwargs)


def test_girdle_ranges_override():
    robot = manikin(girdle=True, ranges={"left_clavicle_elevation": (-0.1, 0.2)})
    j = robot.joint_names.index("left_clavicle_elevation")
    assert (robot.lower[j], robot.upper[j]) == (-0.1, 0.2)
    with pytest.raises(InvalidInputError, match="unknown joint"):
        manikin(ranges={"left_clavicle_elevation": (-0.1, 0.2)})  # no girdle, no such joint


# ---------------------------------------------------------------- scaling
def _synthetic_thorax_markers(robot: hqp.Robot, q: np.ndarray, stature: float,
                              yaw: float, shift: np.ndarray) -> MarkerData:
    """STRN between the SC joints, shoulder clusters, SGTH at the shoulder centres.

    The manikin world (x forward, y left, z up) is turned by ``yaw`` about z and
    shifted, so the scaling must rebuild the thorax axes from the markers.
    """
    sc_r = robot.frame_pose(q, "right_clavicle").translation
    strn = sc_r + np.array([0.0, 0.012 * stature, 0.0])
    points = {"STRN": strn}
    for side, s in (("right", "R"), ("left", "L")):
        centre = robot.frame_pose(q, f"{side}_shoulder").translation
        points[f"{s}GTH"] = centre
        for k, off in enumerate(([0.02, 0, 0.03], [-0.02, 0, 0.03], [0, 0.02, 0.04],
                                 [0, -0.02, 0.04]), start=1):
            points[f"{s}SHO{k}"] = centre + np.array(off)
    c, s_ = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    names = list(points)
    pos = np.array([turn @ points[n] + shift for n in names])
    return MarkerData(rate=100.0, frames=np.arange(3), names=names, subject="",
                      positions=np.repeat(pos[None], 3, axis=0))


@pytest.mark.parametrize("yaw", [0.0, 1.1, -2.5])
def test_scaling_recovers_a_known_clavicle(yaw):
    """A clavicle built into the manikin comes back from synthetic static markers."""
    stature = 1.68
    width = 0.36
    true = np.array([-0.027, -(width / 2 - 0.012 * stature), 0.031])
    robot = manikin(stature=stature, lengths={"biacromial": width}, girdle=True, clavicle=true)
    static = _synthetic_thorax_markers(robot, np.zeros(27), stature, yaw,
                                       np.array([0.4, -1.2, 0.9]))
    got = measure_clavicle(static, stature)
    np.testing.assert_allclose(got.vector, true, atol=1e-9)
    for s in ("R", "L"):
        np.testing.assert_allclose(got.per_side[s], true, atol=1e-9)
        assert got.residual[s] < 1e-9
    one = measure_clavicle(static, stature, sides=("L",))
    np.testing.assert_allclose(one.vector, true, atol=1e-9)


def test_scaling_reports_an_asymmetric_clavicle_as_residual():
    stature = 1.7
    robot = manikin(stature=stature, girdle=True)
    static = _synthetic_thorax_markers(robot, np.zeros(27), stature, 0.3, np.zeros(3))
    names = list(static.names)
    pos = static.positions.copy()
    pos[:, names.index("LGTH"), 2] += 0.01  # left shoulder centre 10 mm higher
    moved = MarkerData(rate=100.0, frames=static.frames, names=names, subject="",
                       positions=pos)
    got = measure_clavicle(moved, stature)
    assert got.residual["R"] == pytest.approx(0.005, abs=1e-9)
    assert got.residual["L"] == pytest.approx(0.005, abs=1e-9)


def test_scaling_bad_input():
    static = _synthetic_thorax_markers(manikin(girdle=True), np.zeros(27), H, 0.0, np.zeros(3))
    with pytest.raises(InvalidInputError):
        measure_clavicle(static, H, sides=("X",))
    names = [n for n in static.names if n != "RGTH"]
    keep = [static.names.index(n) for n in names]
    lost = MarkerData(rate=100.0, frames=static.frames, names=names, subject="",
                      positions=static.positions[:, keep])
    with pytest.raises(hqp.errors.MarkerMissingError, match="RGTH"):
        measure_clavicle(lost, H)
    with pytest.raises(InvalidInputError, match="clavicle"):
        scaled_manikin(static, stature=H, clavicle=(0.0, -0.1, 0.0))


# -------------------------------------------------------------- play-back


@pytest.mark.parametrize("side", ["right", "left"])
def test_thoracohumeral_angles_are_the_plain_shoulder_joints(plain, side):
    rng = np.random.default_rng(11)
    j = plain.joint_names.index(f"{side}_shoulder_flexion")
    q = np.tile(rest_configuration(plain), (20, 1))
    q[:, j] = rng.uniform(-0.8, 2.0, 20)
    q[:, j + 1] = rng.uniform(-0.6, 1.3, 20)
    q[:, j + 2] = rng.uniform(-1.4, 1.1, 20)
    q[:, :6] = rng.uniform(-0.2, 0.2, (20, 6))  # the spine moves the thorax too
    np.testing.assert_allclose(thoracohumeral_angles(plain, q, side), q[:, j:j + 3],
                               atol=1e-10)
    np.testing.assert_allclose(thoracohumeral_angles(plain, q[3], side), q[3, j:j + 3],
                               atol=1e-10)


def _girdle_trajectory(robot: hqp.Robot, side: str, frames: int = 12) -> np.ndarray:
    """Rest posture with the girdle, shoulder, elbow and wrist of ``side`` moving."""
    t = np.linspace(0.0, 1.0, frames)[:, None]
    q = np.tile(rest_configuration(robot), (frames, 1))
    names = [f"{side}_{m}" for m in ("clavicle_protraction", "clavicle_elevation",
                                     "shoulder_flexion", "shoulder_abduction",
                                     "shoulder_rotation", "elbow_flexion",
                                     "forearm_pronation", "wrist_flexion")]
    cols = [robot.joint_names.index(n) for n in names]
    start = q[0, cols]
    change = np.array([0.25, 0.15, 0.5, 0.2, -0.3, -0.4, 0.3, 0.2])
    q[:, cols] = start + t * change
    return q


@pytest.mark.parametrize("side", ["right", "left"])
def test_playback_with_the_girdle_recovers_a_known_girdle_motion(girdle, side):
    """Orientations and the shoulder centre of a girdle motion play back onto that motion."""
    q_true = _girdle_trajectory(girdle, side)
    segs = ("thorax", "upper_arm", "forearm", "hand")
    rots = segment_rotations(girdle, q_true, segs, side)
    zero = q_true[0].copy()
    i = girdle.joint_names.index(f"{side}_clavicle_protraction")
    zero[i:i + 2] = 0.0

    def rel(q):
        return girdle.frame_pose(q, "thorax").actInv(
            girdle.frame_pose(q, f"{side}_shoulder")).translation

    centre = np.array([rel(q) for q in q_true]) - rel(zero)
    played = adapt(girdle, rots, side=side, shoulder_centre=centre, initial=zero)
    np.testing.assert_allclose(played.q, q_true, atol=1e-6)
    assert np.nanmax(played.shoulder_residual) < 1e-8
    assert played.segments == segs and "shoulder" not in played.missing
    # without the shoulder level the orientations are still met, but the upper-arm
    # level spreads its rotation over the girdle too: only the shoulder level pins it
    free = adapt(girdle, rots, side=side, initial=zero)
    assert max(np.nanmax(r) for r in free.residual.values()) < 1e-8
    assert np.abs(free.q[:, i:i + 2] - q_true[:, i:i + 2]).max() > 1e-2
    assert free.shoulder_residual is None


def test_playback_girdle_level_drops_unknown_frames(girdle):
    q_true = _girdle_trajectory(girdle, "right", frames=6)
    rots = segment_rotations(girdle, q_true, ("thorax", "upper_arm"), "right")
    centre = np.zeros((6, 3))
    centre[2] = np.nan
    played = adapt(girdle, rots, shoulder_centre=centre)
    assert np.isnan(played.shoulder_residual[2])
    assert np.isfinite(played.shoulder_residual[[0, 1, 3, 4, 5]]).all()
    assert np.isfinite(played.q).all()


def test_playback_girdle_bad_input(plain, girdle):
    rots = segment_rotations(girdle, _girdle_trajectory(girdle, "right", 4), ("upper_arm",))
    with pytest.raises(InvalidInputError, match="girdle=True"):
        adapt(plain, rots, shoulder_centre=np.zeros((4, 3)))
    with pytest.raises(ShapeError, match=r"\(4, 3\)"):
        adapt(girdle, rots, shoulder_centre=np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match="infinite"):
        adapt(girdle, rots, shoulder_centre=np.full((4, 3), np.inf))
    with pytest.raises(InvalidInputError, match="array"):
        adapt(girdle, rots, shoulder_centre=[["a", 1, 2]] * 4)


def _shoulder_markers(yaw: float = 0.4) -> MarkerData:
    """STRN, both acromion clusters and both SGTH, turned by ``yaw`` in the lab."""
    pts = {"STRN": np.array([0.03, 0.0, 1.2])}
    for s, y in (("R", -1.0), ("L", 1.0)):
        c = np.array([-0.05, 0.15 * y, 1.23])
        pts[f"{s}GTH"] = c + np.array([0.04, 0.04 * y, 0.0])
        for k, off in enumerate(([0.02, 0, 0.01], [-0.02, 0, 0.01], [0, 0.02, 0.02],
                                 [0, -0.02, 0.0]), start=1):
            pts[f"{s}SHO{k}"] = c + np.array(off)
    c_, s_ = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c_, -s_, 0.0], [s_, c_, 0.0], [0.0, 0.0, 1.0]])
    names = list(pts)
    pos = np.array([turn @ pts[n] for n in names])
    return MarkerData(rate=100.0, frames=np.arange(4), names=names, subject="",
                      positions=np.repeat(pos[None], 4, axis=0))


def test_shoulder_centre_displacement_carries_the_tubercle_with_the_acromion_cluster():
    from scipy.spatial.transform import Rotation

    static = _shoulder_markers()
    trial = MarkerData(rate=100.0, frames=static.frames, names=list(static.names),
                       subject="", positions=static.positions.copy())
    names = trial.names
    cluster = [names.index(f"RSHO{k}") for k in range(1, 5)]
    gth = static.positions[0, names.index("RGTH")]
    centroid = static.positions[0, cluster].mean(axis=0)
    turn = Rotation.from_rotvec([0.0, 0.0, 0.4]).as_matrix()  # the static thorax yaw
    # frame 1: the cluster shifted 20 mm forward in the thorax; frame 2: turned 0.3 rad
    # about the thorax vertical through its centroid; frame 3: unseen
    trial.positions[1, cluster] += turn @ np.array([0.02, 0.0, 0.0])
    spin = Rotation.from_rotvec([0.0, 0.0, 0.3]).as_matrix()
    trial.positions[2, cluster] = (trial.positions[2, cluster] - centroid) @ spin.T + centroid
    trial.positions[3, cluster] = np.nan
    d = shoulder_centre_displacement(static, trial, "R")
    np.testing.assert_allclose(d[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(d[1], [0.02, 0.0, 0.0], atol=1e-12)
    local = turn.T @ (gth - centroid)
    np.testing.assert_allclose(d[2], spin @ local - local, atol=1e-12)
    assert np.isnan(d[3]).all()
    # the left side did not move
    np.testing.assert_allclose(shoulder_centre_displacement(static, trial, "L")[:3], 0.0,
                               atol=1e-12)
    with pytest.raises(InvalidInputError):
        shoulder_centre_displacement(static, trial, "X")
    with pytest.raises(InvalidInputError):
        shoulder_centre_displacement(static, trial, "R", thorax="moving")


def test_girdle_section_reports_both_bodies_and_pools_the_limits():
    from hqp_benchmarks.playback.girdle import GirdleTrial, girdle_section
    from hqp_benchmarks.playback.run import ConventionComparison

    def conv(r, rms, diff):
        return {"Shoulder flexion-extension": ConventionComparison(
            "Shoulder flexion-extension", "x", r, rms, diff, 5.0, 50)}

    trials = [GirdleTrial(
        subject=s, trial=t, side=t[1], fingertip_mm={"plain": 50.0 + k, "girdle": 38.0 + k},
        palm_mm={"plain": 41.0, "girdle": 28.0}, relative_mm={"plain": 37.0, "girdle": 36.0},
        shoulder_residual_mm=20.0,
        shoulder_travel_mm={"target": 37.0, "girdle": 33.0, "plain": 0.0},
        girdle_range_deg={"clavicle_protraction": (-6.0, 3.0),
                          "clavicle_elevation": (-7.0, -1.0)},
        at_limits={"plain": {f"{'right' if t[1] == 'R' else 'left'}_forearm_pronation":
                             "lower"}, "girdle": {}},
        conventions={"plain": conv(1.0, 23.0, -23.0), "girdle": conv(1.0, 23.0, -23.0),
                     "girdle-gh": conv(1.0, 22.0, -22.0), "acromion": conv(0.99, 3.0, -1.5)},
        scap={("Scap_X", "clavicle_protraction"): 0.9})
        for k, (s, t) in enumerate((("A", "FR1"), ("A", "FL1"), ("B", "FR1")))]
    text = "\n".join(girdle_section(trials))
    assert "| A | 2 | 50.5 (50.0 .. 51.0) | 38.5 (38.0 .. 39.0) |" in text
    assert "| all | 3 | 51.0 (50.0 .. 52.0) | 39.0 (38.0 .. 40.0) |" in text
    assert "plain forearm_pronation 3; girdle none." in text
    assert "-1.5 (-1.5 .. -1.5) |" in text  # the acromion-referred mean difference
    assert "Scap_X ~ protraction" in text
