"""Play-back position options: the trunk's translation and the person's joint centres.

A synthetic person *is* a manikin: its markers (sternum, acromion, arm and hand
clusters, the static landmarks, the fingertip) ride on the manikin's frames
along a known trajectory, so the play-back with the position options must
give that trajectory back.
"""

from __future__ import annotations

import numpy as np
import pytest

import hqp
from hqp.errors import InvalidInputError, ShapeError
from hqp.human.playback import MarkerData, adapt, segment_orientations, segment_rotations
from hqp.human.playback.centres import joint_centre_targets, sternum_displacement
from hqp.human.scaling import fingertip_point

FINGERTIP = np.array([0.18, 0.012, 0.008])  # in the right hand frame [m]
#: Cluster markers in their segment frame [m] (not coplanar).
CLUSTER = np.array([[0.03, 0.0, -0.10], [-0.03, 0.01, -0.12], [0.0, 0.035, -0.15],
                    [0.015, -0.025, -0.18]])
HAND_CLUSTER = np.array([[0.04, 0.0, 0.02], [0.06, 0.02, 0.025], [0.05, -0.02, 0.03],
                         [0.07, 0.0, 0.035]])


@pytest.fixture(scope="module")
def person() -> hqp.Robot:
    return hqp.human.manikin(1.70, fingertips={"right": FINGERTIP})


def _markers(robot: hqp.Robot, q_traj: np.ndarray) -> MarkerData:
    """The UE-ADL marker set of the right arm (and both acromion clusters) riding on ``robot``."""
    rows = []
    for q in q_traj:
        p: dict[str, np.ndarray] = {}
        thorax = robot.frame_pose(q, "thorax")
        p["STRN"] = thorax.translation + thorax.rotation @ np.array([0.08, 0.0, 0.12])
        for side, s in (("right", "R"), ("left", "L")):
            shoulder = robot.frame_pose(q, f"{side}_shoulder").translation
            for k, off in enumerate(CLUSTER, start=1):
                p[f"{s}SHO{k}"] = shoulder + thorax.rotation @ (0.4 * off + [0, 0, 0.08])
        ua, fa, hand = (robot.frame_pose(q, f"right_{f}") for f in ("upper_arm", "forearm",
                                                                   "hand"))
        p["RGTH"] = ua.translation
        p["RLEP"] = fa.translation - 0.04 * ua.rotation[:, 1]
        p["RMEP"] = fa.translation + 0.04 * ua.rotation[:, 1]
        p["RSPR"] = hand.translation - 0.025 * hand.rotation[:, 1]
        p["RSPU"] = hand.translation + 0.025 * hand.rotation[:, 1]
        p["RFB"] = hand.translation + 0.1 * hand.rotation[:, 0]
        p["RFTP"] = fingertip_point(robot, q, "right")
        for stem, frame, local in (("UAR", ua, CLUSTER), ("LAR", fa, CLUSTER),
                                   ("HAN", hand, HAND_CLUSTER)):
            for k, off in enumerate(local, start=1):
                p[f"R{stem}{k}"] = frame.translation + frame.rotation @ off
        rows.append(p)
    names = list(rows[0])
    positions = np.array([[row[n] for n in names] for row in rows])
    return MarkerData(rate=100.0, frames=np.arange(len(rows)), names=names, subject="",
                      positions=positions)


def _trajectory(robot: hqp.Robot, frames: int = 10, lean: float = 0.15) -> np.ndarray:
    """From q = 0: the trunk translated (lumbar flexion, thoracic counter-flexion: the
    thorax keeps its orientation) while the right arm reaches."""
    t = np.linspace(0.0, 1.0, frames)[:, None]
    q = np.zeros((frames, robot.nq))
    change = {"lumbar_flexion": lean, "thoracic_flexion": -lean,
              "right_shoulder_flexion": 0.9, "right_shoulder_abduction": 0.2,
              "right_shoulder_rotation": 0.3, "right_elbow_flexion": 0.8,
              "right_forearm_pronation": 0.4, "right_wrist_flexion": 0.2,
              "right_wrist_deviation": 0.1}
    for name, value in change.items():
        q[:, robot.joint_names.index(name)] = (t * value)[:, 0]
    # well off the straight elbow, where the position levels' damped steps converge slowly
    q[:, robot.joint_names.index("right_elbow_flexion")] += 0.6
    return q


def _relative_path(p: np.ndarray) -> np.ndarray:
    return p - p[0]


def test_a_known_trunk_translation_is_followed(person):
    """Orientations of a translated trunk plus its displacement give the spine back."""
    q_true = _trajectory(person)
    rots = segment_rotations(person, q_true, ("thorax", "upper_arm", "forearm", "hand"))
    origin = np.array([person.frame_pose(q, "thorax").translation for q in q_true])
    played = adapt(person, rots, thorax_translation=origin - origin[0], initial=q_true[0])
    # the level's vertical row is rank-deficient (the thorax origin moves on a sphere about
    # the lumbar joint), so the damped filter converges to the tolerance, not to 1e-12
    np.testing.assert_allclose(played.q, q_true, atol=1e-4)
    assert np.nanmax(played.position_residual["thorax_translation"]) < 1e-6
    # orientations alone leave the trunk where it started: the hand misses by centimetres
    still = adapt(person, rots, initial=q_true[0])
    tips = [np.array([fingertip_point(person, q, "right") for q in run.q])
            for run in (played, still, type("T", (), {"q": q_true}))]
    assert np.abs(tips[0] - tips[2]).max() < 1e-5
    assert np.abs(tips[1] - tips[2]).max() > 0.02
    assert not still.position_residual


def test_markers_moved_by_a_known_trunk_and_arm_motion_are_followed_to_zero(person):
    """The marker-derived options (sternum, wrist centre, fingertip) recover the motion."""
    q_true = _trajectory(person)
    static, trial = _markers(person, q_true[:1].repeat(3, axis=0)), _markers(person, q_true)
    so = segment_orientations(static, trial, side="R", world="subject", thorax="still")
    d = sternum_displacement(static, trial)
    strn = trial.positions[:, trial.names.index("STRN")]
    np.testing.assert_allclose(d, strn - strn[0], atol=1e-12)  # the subject axes are the world's
    centres = joint_centre_targets(person, static, trial, "R", ("wrist", "fingertip"))
    for frame, target in centres.items():
        own = np.array([person.frame_pose(q, "thorax").actInv(person.frame_pose(q, frame))
                        .translation for q in q_true])
        np.testing.assert_allclose(target, own, atol=1e-9)
    played = adapt(person, so, thorax_translation=d, joint_centres=centres, initial=q_true[0])
    assert played.converged.all()
    tip = np.array([fingertip_point(person, q, "right") for q in played.q])
    np.testing.assert_allclose(_relative_path(tip), _relative_path(trial.positions[
        :, trial.names.index("RFTP")]), atol=1e-6)
    # the trunk and the arm down to the elbow exactly; the forearm twist from the hand
    # (segment_orientations' swing-twist split, not the manikin's wrist sequence) is 0.01 rad
    # off with the wrist flexed and deviated, with or without the position levels
    exact = [person.joint_names.index(n) for n in person.joint_names
             if n.startswith(("lumbar", "thoracic", "right_shoulder", "right_elbow"))]
    np.testing.assert_allclose(played.q[:, exact], q_true[:, exact], atol=1e-5)
    only = adapt(person, so, initial=q_true[0])
    assert np.abs(only.q[:, exact] - q_true[:, exact]).max() > 0.1  # the trunk's lean is lost
    for residual in played.position_residual.values():
        assert np.nanmax(residual) < 1e-8


def test_an_arm_longer_than_the_manikins_stays_as_the_levels_residual(person):
    """A wrist target 2 cm beyond the straight arm's reach, the trunk held: the level keeps
    the 2 cm and meets the direction (the arm points at it)."""
    q_true = _trajectory(person, frames=5)
    rots = segment_rotations(person, q_true, ("thorax",))
    zero = person.neutral()
    reach = sum(np.linalg.norm(person.frame_pose(zero, a).translation
                               - person.frame_pose(zero, b).translation)
                for a, b in (("right_upper_arm", "right_forearm"), ("right_forearm", "right_hand")))
    wrist, directions = [], []
    for q in q_true:
        thorax, shoulder, hand = (person.frame_pose(q, f) for f in ("thorax", "right_upper_arm",
                                                                    "right_hand"))
        u = (hand.translation - shoulder.translation)
        u /= np.linalg.norm(u)
        directions.append(u)
        wrist.append(thorax.actInv(shoulder.translation + (reach + 0.02) * u))
    origin = np.array([person.frame_pose(q, "thorax").translation for q in q_true])
    played = adapt(person, rots, thorax_translation=origin - origin[0],
                   joint_centres={"right_hand": np.array(wrist)}, initial=q_true[0],
                   max_iterations=200)
    # the straight arm is singular: the damped steps stop within a fraction of a millimetre
    np.testing.assert_allclose(played.position_residual["right_hand"], 0.02, atol=5e-4)
    for q, u in zip(played.q, directions, strict=True):
        arm = (person.frame_pose(q, "right_hand").translation
               - person.frame_pose(q, "right_upper_arm").translation)
        assert np.degrees(np.arccos(np.clip(arm @ u / np.linalg.norm(arm), -1, 1))) < 0.5


def test_position_levels_drop_unknown_frames_and_keep_going(person):
    q_true = _trajectory(person, frames=6)
    rots = segment_rotations(person, q_true, ("thorax", "upper_arm"))
    d = np.zeros((6, 3))
    d[2] = np.nan
    played = adapt(person, rots, thorax_translation=d)
    assert np.isnan(played.position_residual["thorax_translation"][2])
    assert np.isfinite(played.q).all()


def test_position_options_bad_input(person):
    q_true = _trajectory(person, frames=4)
    rots = segment_rotations(person, q_true, ("thorax", "upper_arm"))
    with pytest.raises(ShapeError, match=r"\(4, 3\)"):
        adapt(person, rots, thorax_translation=np.zeros((3, 3)))
    with pytest.raises(InvalidInputError, match="infinite"):
        adapt(person, rots, joint_centres={"right_hand": np.full((4, 3), np.inf)})
    with pytest.raises(InvalidInputError, match="thorax"):
        adapt(person, {"upper_arm": rots["upper_arm"]}, thorax_translation=np.zeros((4, 3)))
    with pytest.raises(InvalidInputError, match="position level"):
        adapt(person, rots, joint_centres={"thorax": np.zeros((4, 3))})
    with pytest.raises(InvalidInputError, match="mapping"):
        adapt(person, rots, joint_centres=[np.zeros((4, 3))])
    with pytest.raises(hqp.errors.FrameNotFound):
        adapt(person, rots, joint_centres={"right_thumb": np.zeros((4, 3))})
    static = _markers(person, q_true[:1])
    with pytest.raises(InvalidInputError, match="centres"):
        joint_centre_targets(person, static, static, "R", ("knee",))
    with pytest.raises(InvalidInputError, match="reference"):
        sternum_displacement(static, static, reference="lab")
    with pytest.raises(InvalidInputError, match="side"):
        sternum_displacement(static, static, side="X")


def test_follow_section_pools_the_participants_and_lists_every_option():
    from hqp_benchmarks.playback.follow import BUDGET, VARIANTS, FollowTrial, follow_section
    from hqp_benchmarks.playback.run import ConventionComparison

    trials = []
    for subject, scale, trial in (("P1", 1.0, "FR1"), ("P2", 2.0, "AL1")):
        ft = FollowTrial(subject, trial, {k: scale * (i + 1) for i, k in enumerate(BUDGET)})
        for j, label in enumerate(VARIANTS):
            ft.fingertip_mm[label], ft.palm_mm[label] = scale * (10 - j), scale * (20 - j)
            ft.person_palm_mm[label] = scale * (5 - j)
            ft.residual_mm[label] = {"thorax_translation": 0.5} if j else {}
            if j == 3:  # one participant's level only: pooled over those that have it
                ft.residual_mm[label]["fingertip" if scale == 1.0 else "shoulder"] = 3.0
            ft.converged[label] = 1.0
            ft.conventions[label] = {"elbow flexion-extension": ConventionComparison(
                "elbow flexion-extension", "right_elbow_flexion", 0.9 + 0.01 * j, 4.0 + j,
                0.0, 10.0, 50)}
        trials.append(ft)
    text = "\n".join(follow_section(trials))
    for label in VARIANTS:
        assert f"| all | {label} |" in text
    assert "| P2 | 1 | 2.0 (2.0 .. 2.0) |" in text  # the budget's baseline of P2
    assert "| all | 2 | 1.5 (1.0 .. 2.0) |" in text  # pooled median
    assert "+0.93 (+0.93 .. +0.93)" in text and "thorax_translation 0.5" in text
    assert "fingertip 3.0, shoulder 3.0" in text
    assert "palm vs person's palm" in text
    # P1's last option: fingertip 7, palm vs the marker 17, vs the person's palm 2
    assert "| P1 | FR1 |" in text and "7.0 / 17.0 / 2.0 |" in text


def test_the_persons_palm_is_the_manikins_palm_point_on_the_persons_hand():
    """Carried by hand frames that are the manikin's own, the person's palm is its palm."""
    from types import SimpleNamespace

    import hqp.human
    from hqp_benchmarks.playback.follow import person_point

    robot = hqp.human.manikin(1.7, carrying_angle=0.4)
    rng = np.random.default_rng(3)
    q = np.clip(robot.neutral() + rng.uniform(-0.8, 0.8, (6, robot.model.nq)), robot.lower,
                robot.upper)
    for side, letter in (("right", "R"), ("left", "L")):
        hands = [robot.frame_pose(qk, f"{side}_hand") for qk in q]
        tp = SimpleNamespace(side=letter, orientations=SimpleNamespace(
            origins={"hand": np.array([h.translation for h in hands])},
            rotations={"hand": np.array([h.rotation for h in hands])}))
        palm = np.array([robot.frame_pose(qk, f"{side}_palm").translation for qk in q])
        np.testing.assert_allclose(person_point(tp, robot, f"{side}_palm"), palm, atol=1e-12)
