"""Tests of the motion-capture readers and segment-orientation extraction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hqp.errors import CaptureFormatError, MarkerMissingError
from hqp.human.playback import (
    AnatomicalFrames,
    BvhMotion,
    MarkerData,
    bvh_from_rotations,
    elbow_angles,
    fill_gaps,
    read_bvh,
    read_lab_angles,
    read_subject_info,
    read_vicon_csv,
    rigid_fit,
    segment_orientations,
    write_bvh,
)
from hqp_benchmarks.data import UE_ADL_TRIALS, default_data_dir

#: The vendored UE-ADL subset (always present: these tests never skip).
DATA = default_data_dir()
ADL = DATA / "ADL001"
#: The full database beside the checkout, for trials not vendored (optional).
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ue-adl"
needs_data = pytest.mark.skipif(
    not (ADL / "ADL001_static.csv").is_file(),
    reason=f"the vendored UE-ADL subset is missing from {DATA} (a broken checkout)",
)
needs_shared = pytest.mark.skipif(
    not (SHARED / "ADL001" / "ADL001DR1.csv").is_file(),
    reason=f"ADL001DR1 is not vendored and the full UE-ADL database is not at {SHARED}",
)
TRIALS = ["ADL001_static", *(f"ADL001{code}" for code in UE_ADL_TRIALS)]


# ------------------------------------------------------------------ helpers
def vicon_text(names: list[str], positions_mm: np.ndarray, rate: float = 100.0,
               subject: str = "S", unit: str = "mm") -> str:
    """A Vicon 'Trajectories' export of (k, n, 3) positions; NaN becomes an empty cell."""
    k, n, _ = positions_mm.shape
    lines = ["Trajectories", f"{rate:g}",
             ",," + ",".join(f"{subject}:{m},," for m in names),
             "Frame,Sub Frame," + ",".join(["X,Y,Z"] * n),
             ",," + ",".join([unit] * 3 * n)]
    for f in range(k):
        cells = ["" if np.isnan(v) else f"{v:.6f}" for v in positions_mm[f].ravel()]
        lines.append(f"{f + 1},0," + ",".join(cells))
    return "\n".join(lines) + "\n"


def small_capture(k: int = 6) -> tuple[list[str], np.ndarray]:
    names = ["A", "B", "C"]
    pos = np.arange(k * 9, dtype=float).reshape(k, 3, 3) * 10.0
    pos[2, 1] = np.nan  # marker B unseen in frame 3
    return names, pos


def rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def cluster(centre: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return centre + rng.uniform(-0.04, 0.04, size=(4, 3))


def reference_body(seed: int = 0) -> dict[str, np.ndarray]:
    """Marker positions [m] of a subject in the reference posture (x forward, y left, z up).

    Arms hang, elbows straight, palms facing the thighs (radius in front of the ulna).
    The left side is the mirror image of the right.
    """
    rng = np.random.default_rng(seed)
    right = {
        "GTH": np.array([0.0, -0.20, 0.40]), "LEP": np.array([0.0, -0.23, 0.10]),
        "MEP": np.array([0.0, -0.17, 0.10]), "SPR": np.array([0.02, -0.20, -0.15]),
        "SPU": np.array([-0.02, -0.20, -0.15]), "FB": np.array([0.0, -0.20, -0.24]),
    }
    centres = {"SHO": [0.0, -0.20, 0.46], "UAR": [0.0, -0.25, 0.25],
               "LAR": [0.0, -0.24, -0.02], "HAN": [-0.01, -0.23, -0.20]}
    for stem, c in centres.items():
        for i, p in enumerate(cluster(np.array(c), rng), start=1):
            right[f"{stem}{i}"] = p
    mirror = np.array([1.0, -1.0, 1.0])
    body = {"STRN": np.array([0.09, 0.0, 0.33])}
    for name, p in right.items():
        body[f"R{name}"] = p
        body[f"L{name}"] = p * mirror
    return body


def marker_data(body: dict[str, np.ndarray], k: int = 1) -> MarkerData:
    names = sorted(body)
    pos = np.repeat(np.stack([body[n] for n in names])[None], k, axis=0)
    return MarkerData(100.0, np.arange(1, k + 1), names, "S", pos)


def moved_trial(alpha: float, gamma: float, side: str = "R",
                cluster_share: float = 1.0) -> MarkerData:
    """Reference body with the elbow flexed by alpha and the forearm pronated by gamma [deg].

    The forearm cluster turns by only ``cluster_share * gamma`` about the forearm axis
    (skin lagging the radius); the hand takes the full gamma. Landmarks are removed, as in
    the dynamic UE-ADL trials.
    """
    body = reference_body()
    s = side
    ejc = (body[f"{s}LEP"] + body[f"{s}MEP"]) / 2
    sign = 1.0 if s == "R" else -1.0  # right pronation is +z (radius to the midline)

    def move(share: float) -> np.ndarray:
        # Flexion about -y, then pronation about the forearm's own axis.
        return rot("y", -alpha) @ rot("z", sign * share * gamma)

    distal = {f"{s}{c}{i}": share for c, share in (("LAR", cluster_share), ("HAN", 1.0))
              for i in range(1, 5)}
    distal.update({f"{s}{m}": 1.0 for m in ("SPR", "SPU", "FB")})
    for m, share in distal.items():
        body[m] = ejc + move(share) @ (body[m] - ejc)
    for m in ("GTH", "LEP", "MEP", "SPR", "SPU"):
        body[f"{s}{m}"] = np.full(3, np.nan)
    return marker_data(body, k=3)


def proper(r: np.ndarray, tol: float = 1e-9) -> bool:
    eye = np.einsum("kji,kjl->kil", r, r)
    return bool(np.allclose(eye, np.eye(3), atol=tol) and np.allclose(np.linalg.det(r), 1.0))


# ---------------------------------------------------------- real data tests
@needs_data
@pytest.mark.parametrize("trial", TRIALS)
def test_real_csv_rate_markers_and_metres(trial):
    """Each ADL001 export reads at 100 Hz with ~49 markers in metres of plausible size."""
    data = read_vicon_csv(ADL / f"{trial}.csv")
    assert data.rate == 100.0 and data.subject == "ADL001"
    assert 45 <= len(data.names) <= 55 and data.positions.shape == (len(data.frames),
                                                                    len(data.names), 3)
    finite = data.positions[np.isfinite(data.positions)]
    assert finite.size > 0 and np.abs(finite).max() < 3.0 and np.abs(finite).max() > 0.05


@needs_shared
def test_real_drinking_trial_reads_from_the_full_database():
    """ADL001DR1 (not vendored) reads from ../shared like the vendored trials."""
    data = read_vicon_csv(SHARED / "ADL001" / "ADL001DR1.csv")
    assert data.rate == 100.0 and data.subject == "ADL001"
    assert np.isnan(data.marker("RLEP")).all() and data.gaps("RUAR1") == []


def test_vendored_subset_is_whole_files_of_the_database_layout():
    """The vendored folder holds the licence, a README, the subject sheet and, per trial,
    the capture and its angles file, in the database's layout (``<id>/<id><code>.csv``)."""
    assert (DATA / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")
    readme = (DATA / "README.md").read_text(encoding="utf-8")
    assert "MIT" in readme and "--data" in readme
    assert (DATA / "ADLinfo.xlsx").is_file()
    for code in UE_ADL_TRIALS:
        assert (ADL / f"ADL001{code}.csv").is_file() and (ADL / f"ADL001{code}angles.csv").is_file()
    total = sum(p.stat().st_size for p in DATA.rglob("*") if p.is_file())
    assert total < 5_000_000, f"the vendored subset is {total / 1e6:.1f} MB"
    if (SHARED / "ADL001").is_dir():  # unmodified copies of the database's files
        for p in ADL.iterdir():
            assert p.read_bytes() == (SHARED / "ADL001" / p.name).read_bytes(), p.name


@needs_data
def test_real_dynamic_trial_lacks_landmarks_as_nan():
    """In a dynamic trial the calibration landmarks are NaN throughout and reported as one gap."""
    data = read_vicon_csv(ADL / "ADL001FR1.csv")
    assert np.isnan(data.marker("RLEP")).all()
    assert data.gaps("RLEP") == [(0, len(data.frames))]
    assert data.gaps("RUAR1") == []


@needs_data
def test_real_static_trial_has_landmarks():
    """The static trial holds the epicondyles and styloids in every frame."""
    static = read_vicon_csv(ADL / "ADL001_static.csv")
    for name in ("RLEP", "RMEP", "RSPR", "RSPU", "RGTH", "STRN"):
        assert static.valid(name).all(), name


@needs_data
def test_real_segment_orientations_are_proper_rotations():
    """On ADL001FR1 the arm segments are tracked in most frames with proper rotations."""
    static = read_vicon_csv(ADL / "ADL001_static.csv")
    trial = read_vicon_csv(ADL / "ADL001FR1.csv")
    so = segment_orientations(static, trial, side="R")
    k = len(trial.frames)
    for seg in ("upper_arm", "forearm", "hand"):
        rep = so.report[seg]
        assert rep.tracked + rep.skipped == k and rep.tracked >= 0.9 * k
        ok = so.tracked(seg)
        assert proper(so.rotations[seg][ok])
        assert rep.rms_residual < 0.005  # clusters stay rigid to a few mm


@needs_data
def test_real_elbow_flexion_follows_lab_angles():
    """Elbow flexion relative to the static posture matches the lab's within 10 deg RMS."""
    static = read_vicon_csv(ADL / "ADL001_static.csv")
    frames = AnatomicalFrames.from_static(static, "R", segments=("upper_arm", "forearm"))
    zero = elbow_angles(frames.frames["upper_arm"].rotation, frames.frames["forearm"].rotation)
    so = frames.track(read_vicon_csv(ADL / "ADL001FR1.csv"))
    ours = np.degrees(elbow_angles(so.rotations["upper_arm"], so.rotations["forearm"])[:, 0]
                      - zero[0])
    lab = read_lab_angles(ADL / "ADL001FR1angles.csv")["elbow flexion-extension"]
    # The lab file starts at movement onset, which is not given: best alignment.
    rms = min(np.sqrt(np.mean((ours[o:o + len(lab)] - lab) ** 2))
              for o in range(len(ours) - len(lab) + 1))
    assert rms < 10.0


@needs_data
def test_real_segment_orientations_export_to_bvh(tmp_path):
    """ADL001FR1's thorax-to-hand orientations survive a BVH write and read."""
    static = read_vicon_csv(ADL / "ADL001_static.csv")
    so = segment_orientations(static, read_vicon_csv(ADL / "ADL001FR1.csv"), world="subject")
    names = ["thorax", "upper_arm", "forearm", "hand"]
    offsets = np.zeros((4, 3))
    for j in range(1, 4):  # each origin in its parent's frame, at the first frame
        parent, child = names[j - 1], names[j]
        offsets[j] = so.rotations[parent][0].T @ (so.origins[child][0] - so.origins[parent][0])
    motion = bvh_from_rotations(names, [-1, 0, 1, 2], offsets, so.origins["thorax"],
                                so.rotations, 1 / so.rate)
    write_bvh(tmp_path / "fr1.bvh", motion)
    back = read_bvh(tmp_path / "fr1.bvh").world_rotations()
    for n in names:
        np.testing.assert_allclose(back[n], so.rotations[n], atol=1e-9)


@needs_data
def test_real_subject_info():
    """ADLinfo.xlsx gives ADL001's height [m], mass [kg] and arm lengths [m]."""
    info = read_subject_info(DATA / "ADLinfo.xlsx", "ADL001")
    assert info["height"] == pytest.approx(1.702) and info["mass"] == pytest.approx(96.0)
    assert info["right_upper_arm_length"] == pytest.approx(0.325)
    assert info["start_hand"] == "R"


# ------------------------------------------------------------ vicon reader
def test_read_vicon_converts_mm_and_keeps_gaps(tmp_path):
    """Positions come back in metres with NaN where a cell was empty."""
    names, pos = small_capture()
    path = tmp_path / "t.csv"
    path.write_text(vicon_text(names, pos))
    data = read_vicon_csv(path)
    assert data.names == names and data.subject == "S" and data.frames.tolist() == [1, 2, 3,
                                                                                    4, 5, 6]
    np.testing.assert_allclose(data.positions, pos / 1000.0, rtol=1e-12)
    assert data.gaps("B") == [(2, 3)] and data.has("C") and not data.has("D")


def test_read_vicon_accepts_metres_and_stops_at_next_section(tmp_path):
    """A file in metres is not rescaled, and a following 'Model Outputs' section is ignored."""
    names, pos = small_capture()
    text = vicon_text(names, pos, unit="m") + "\nModel Outputs\n100\n,,S:Angle,,\n"
    path = tmp_path / "t.csv"
    path.write_text(text)
    np.testing.assert_allclose(read_vicon_csv(path).positions, pos, rtol=1e-12)


def test_read_vicon_truncated_file(tmp_path):
    """A file cut in the middle of a row raises CaptureFormatError naming file and line."""
    names, pos = small_capture()
    text = vicon_text(names, pos)
    path = tmp_path / "cut.csv"
    path.write_text(text[: text.index("4,0,") + 12])
    with pytest.raises(CaptureFormatError, match=r"cut\.csv, line 9: .*truncated") as err:
        read_vicon_csv(path)
    assert err.value.line == 9


def test_read_vicon_unknown_header(tmp_path):
    """An unknown first line raises CaptureFormatError at line 1."""
    path = tmp_path / "bad.csv"
    path.write_text("Trajectorys\n100\n")
    with pytest.raises(CaptureFormatError, match=r"bad\.csv, line 1: .*'Trajectorys'"):
        read_vicon_csv(path)


def test_read_vicon_ragged_row(tmp_path):
    """A row with a missing field raises CaptureFormatError with its line number."""
    names, pos = small_capture()
    lines = vicon_text(names, pos).splitlines()
    lines[7] = lines[7].rsplit(",", 1)[0]  # frame 3 loses its last cell
    path = tmp_path / "ragged.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CaptureFormatError, match=r"ragged\.csv, line 8: row has 10 fields"):
        read_vicon_csv(path)


def test_read_vicon_unknown_unit(tmp_path):
    """A unit other than mm, cm or m raises CaptureFormatError at the units line."""
    names, pos = small_capture()
    path = tmp_path / "in.csv"
    path.write_text(vicon_text(names, pos, unit="in"))
    with pytest.raises(CaptureFormatError, match=r"line 5: unknown length unit"):
        read_vicon_csv(path)


def test_missing_marker_lists_close_names():
    """Asking for an absent marker raises MarkerMissingError suggesting close names."""
    data = marker_data(reference_body())
    with pytest.raises(MarkerMissingError, match="RSHO1"):
        data.marker("RSH01")


# --------------------------------------------------------------- gap filling
def test_fill_gaps_exact_on_linear_motion():
    """Short interior gaps of a linear trajectory are filled exactly."""
    t = np.arange(50.0)
    x = np.column_stack([2 * t + 1, -t, 0.5 * t])
    holed = x.copy()
    holed[10:14] = np.nan
    holed[30, 1] = np.nan
    filled, report = fill_gaps(holed, max_gap=5)
    np.testing.assert_allclose(filled, x, atol=1e-12)
    assert report.filled == [(10, 14), (30, 31)] and report.unfilled == []


def test_fill_gaps_reports_long_and_edge_gaps():
    """Gaps longer than max_gap or at the ends stay NaN and are reported."""
    x = np.arange(40.0)[:, None] * np.ones(3)
    x[0:2] = np.nan
    x[10:25] = np.nan
    filled, report = fill_gaps(x, max_gap=10)
    assert report.unfilled == [(0, 2), (10, 25)] and report.n_unfilled == 17
    assert np.isnan(filled[10:25]).all() and np.isnan(filled[:2]).all()


# ----------------------------------------------------------------- rigid fit
def test_rigid_fit_recovers_motion_with_noise():
    """A cluster moved by a known (R, t) plus 0.1 mm noise gives back R and t."""
    rng = np.random.default_rng(1)
    ref = rng.uniform(-0.05, 0.05, size=(4, 3))
    r_true = Rotation.random(random_state=2).as_matrix()
    t_true = np.array([0.3, -0.1, 0.8])
    cur = ref @ r_true.T + t_true + rng.normal(scale=1e-4, size=ref.shape)
    r, t = rigid_fit(ref, cur)
    assert np.degrees(np.linalg.norm(Rotation.from_matrix(r.T @ r_true).as_rotvec())) < 0.5
    assert np.linalg.norm(t - t_true) < 1e-3


def test_rigid_fit_ignores_nan_marker():
    """With one marker NaN the other three still give the exact motion."""
    ref = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=float)
    r_true = rot("xyz", [20, -30, 50])
    cur = ref @ r_true.T + 1.0
    cur[1] = np.nan
    r, t = rigid_fit(ref, cur)
    np.testing.assert_allclose(r, r_true, atol=1e-12)
    np.testing.assert_allclose(t, np.ones(3), atol=1e-12)


def test_rigid_fit_two_markers_returns_none():
    """Two valid markers cannot fix a rotation: the fit returns None."""
    ref = np.eye(4, 3)
    cur = ref.copy()
    cur[2:] = np.nan
    assert rigid_fit(ref, cur) is None


def test_rigid_fit_coplanar_is_not_a_reflection():
    """A planar cluster, where Kabsch can return a reflection, gives det R = +1."""
    ref = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], dtype=float)
    r_true = rot("z", 170) @ rot("x", 80)
    r, _ = rigid_fit(ref, ref @ r_true.T)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r, r_true, atol=1e-10)


# -------------------------------------------------------- segment frames
def test_reference_posture_gives_documented_frames():
    """In the reference posture arm frames are the identity and the hand has x down, z medial."""
    body = marker_data(reference_body())
    hand = {"R": np.column_stack([[0, 0, -1], [-1, 0, 0], [0, 1, 0]]),
            "L": np.column_stack([[0, 0, -1], [1, 0, 0], [0, -1, 0]])}
    for side in "RL":
        so = segment_orientations(body, body, side=side)
        for seg in ("thorax", "shoulder", "upper_arm", "forearm"):
            np.testing.assert_allclose(so.rotations[seg][0], np.eye(3), atol=1e-9)
        np.testing.assert_allclose(so.rotations["hand"][0], hand[side], atol=1e-9)


@pytest.mark.parametrize("side", ["R", "L"])
def test_elbow_angles_from_moved_clusters(side):
    """Flexing 90 deg and pronating 30 deg the clusters reads back as those angles, both sides."""
    static = marker_data(reference_body())
    so = segment_orientations(static, moved_trial(90.0, 30.0, side), side=side)
    angles = np.degrees(elbow_angles(so.rotations["upper_arm"], so.rotations["forearm"], side))
    np.testing.assert_allclose(angles, np.tile([90.0, 0.0, 30.0], (3, 1)), atol=1e-6)


@pytest.mark.parametrize(("pronation", "expected"), [("hand", 60.0), ("forearm", 15.0)])
def test_pronation_source(pronation, expected):
    """A lagging forearm cluster reads the hand's pronation with 'hand', its own with 'forearm'."""
    static = marker_data(reference_body())
    trial = moved_trial(80.0, 60.0, cluster_share=0.25)
    so = segment_orientations(static, trial, pronation=pronation)
    angles = np.degrees(elbow_angles(so.rotations["upper_arm"], so.rotations["forearm"]))
    np.testing.assert_allclose(angles, np.tile([80.0, 0.0, expected], (3, 1)), atol=1e-6)


def test_subject_world_removes_lab_heading():
    """world='subject' gives the same rotations whatever the lab's heading."""
    static = marker_data(reference_body())
    trial = moved_trial(40.0, -20.0)
    lab = rot("z", 90.0)  # a lab whose x points to the subject's right (as in UE-ADL)
    turned = [MarkerData(d.rate, d.frames, d.names, d.subject, d.positions @ lab.T)
              for d in (static, trial)]
    a = segment_orientations(static, trial)
    b = segment_orientations(*turned, world="subject")
    for seg in a.rotations:
        np.testing.assert_allclose(b.rotations[seg], a.rotations[seg], atol=1e-9)


def test_still_thorax_keeps_static_orientation():
    """thorax='still' keeps the static thorax axes while its origin follows STRN."""
    static = marker_data(reference_body())
    body = reference_body()
    for name in body:
        if name.startswith(("RSHO", "LSHO")):
            body[name] = rot("x", 10.0) @ body[name]  # a shrug that would tilt the fit
    body["STRN"] = body["STRN"] + [0.01, 0.0, 0.0]
    so = segment_orientations(static, marker_data(body), segments=("thorax",), thorax="still")
    np.testing.assert_allclose(so.rotations["thorax"][0], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(so.origins["thorax"][0], body["STRN"], atol=1e-12)


def test_long_gap_reported_and_segment_still_tracked():
    """A cluster marker's long gap is reported; the other three markers keep the segment."""
    static = marker_data(reference_body())
    trial = marker_data(reference_body(), k=40)
    trial.positions[5:30, trial.index("RUAR1")] = np.nan
    trial.positions[10:12, trial.index("RUAR2")] = np.nan
    so = segment_orientations(static, trial, segments=("upper_arm",), max_gap=5)
    rep = so.report["upper_arm"]
    assert rep.long_gaps == {"RUAR1": [(5, 30)]} and rep.filled_gaps == {"RUAR2": [(10, 12)]}
    assert rep.tracked == 40 and rep.skipped == 0


def test_frames_with_two_cluster_markers_are_skipped():
    """Frames where only 2 cluster markers remain are NaN and counted as skipped."""
    static = marker_data(reference_body())
    trial = marker_data(reference_body(), k=40)
    trial.positions[10:14, trial.index("RUAR1")] = np.nan
    trial.positions[10:14, trial.index("RUAR2")] = np.nan
    so = segment_orientations(static, trial, segments=("upper_arm",), max_gap=2)
    assert so.report["upper_arm"].skipped == 4
    assert np.flatnonzero(~so.tracked("upper_arm")).tolist() == [10, 11, 12, 13]
    assert np.isnan(so.rotations["upper_arm"][10:14]).all()


def test_missing_cluster_in_trial_raises():
    """A trial without two of a segment's cluster markers raises naming segment and file."""
    static = marker_data(reference_body())
    body = reference_body()
    del body["RHAN1"], body["RHAN2"]
    trial = marker_data(body)
    trial.path = Path("trial.csv")
    with pytest.raises(MarkerMissingError, match=r"trial\.csv: the hand segment .*RHAN1"):
        segment_orientations(static, trial)


def test_missing_landmark_in_static_raises():
    """A static trial without an epicondyle raises naming the marker and segment."""
    body = reference_body()
    del body["RLEP"]
    with pytest.raises(MarkerMissingError, match=r"'RLEP', needed to define the upper_arm"):
        segment_orientations(marker_data(body), marker_data(reference_body()))


# ---------------------------------------------------------------------- BVH
@pytest.mark.parametrize("order", ["ZXY", "XYZ", "ZYX"])
def test_bvh_round_trip(tmp_path, order):
    """Random rotations written to BVH read back to the same local and world rotations."""
    rng = np.random.default_rng(3)
    names = ["hips", "spine", "arm", "forearm", "leg"]
    parents = [-1, 0, 1, 2, 0]
    k = 8
    world = {n: Rotation.random(k, random_state=i).as_matrix() for i, n in enumerate(names)}
    motion = bvh_from_rotations(names, parents, rng.normal(size=(5, 3)),
                                rng.normal(size=(k, 3)), world, 1 / 120, order=order,
                                end_sites={"forearm": np.array([0.0, -0.3, 0.0])})
    write_bvh(tmp_path / "m.bvh", motion)
    back = read_bvh(tmp_path / "m.bvh")
    got_world, got_local, want_local = back.world_rotations(), back.local_rotations(), \
        motion.local_rotations()
    for n in names:
        np.testing.assert_allclose(got_world[n], world[n], atol=1e-9)
        np.testing.assert_allclose(got_local[n], want_local[n], atol=1e-9)
    assert back.channels[1] == tuple(f"{a}rotation" for a in order)


BVH_TINY = """HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT child
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 0 2
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 0 0 0 0 0 0
1 2 3 90 0 0 0 90 0
"""


def test_bvh_hand_written_world_positions(tmp_path):
    """World positions of a tiny hand-written BVH match the hand computation."""
    path = tmp_path / "tiny.bvh"
    path.write_text(BVH_TINY)
    pos = read_bvh(path).world_positions()
    np.testing.assert_allclose(pos["root"], [[1, 2, 3], [1, 2, 3]], atol=1e-12)
    # Frame 2: root turned 90 deg about z puts the child's (0,1,0) offset along -x.
    np.testing.assert_allclose(pos["child"], [[1, 3, 3], [0, 2, 3]], atol=1e-12)
    # Child turned 90 deg about its x: (0,0,2) -> (0,-2,0), then root z: -> (2,0,0).
    np.testing.assert_allclose(pos["child/end"], [[1, 3, 5], [2, 2, 3]], atol=1e-12)


def test_bvh_unknown_channel(tmp_path):
    """A channel named 'Xspin' raises CaptureFormatError naming file, line and channel."""
    path = tmp_path / "spin.bvh"
    path.write_text(BVH_TINY.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Xspin"))
    with pytest.raises(CaptureFormatError, match=r"spin\.bvh, line 9: unknown channel 'Xspin'"):
        read_bvh(path)


def test_bvh_truncated(tmp_path):
    """A BVH with fewer frame lines than 'Frames:' raises CaptureFormatError."""
    path = tmp_path / "short.bvh"
    path.write_text(BVH_TINY[: BVH_TINY.rindex("1 2 3 90")])
    with pytest.raises(CaptureFormatError, match=r"short\.bvh, line \d+: .*truncated"):
        read_bvh(path)


def test_bvh_motion_rejects_wrong_motion_width():
    """A BvhMotion whose motion columns do not match its channels is refused."""
    with pytest.raises(ValueError, match=r"shape \(k, 3\)"):
        BvhMotion(["a"], [-1], np.zeros((1, 3)), [("Xrotation", "Yrotation", "Zrotation")],
                  0.01, np.zeros((2, 4)))
