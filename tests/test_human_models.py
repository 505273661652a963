"""Models of human reaching from the motor-control literature (hqp.human.models)."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize

import hqp
import hqp.errors
import hqp.human
from hqp.human.body import rest_configuration
from hqp.human.geometry import minimum_jerk
from hqp.human.models import (
    HumanModel,
    ModelNotFound,
    ReachProblem,
    get_model,
    load_models,
    minimum_jerk_trajectory,
)
from hqp.human.models.composite import CompositeCost, hand_path_rms, simplex_grid
from hqp.human.models.end_posture import EndPosture, predict_end_posture
from hqp.human.models.geodesic import geodesic_path, path_energy
from hqp.human.models.transcription import solve_optimal_control


def _link(name: str, mass: float, com: tuple, inertia: float) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/>'
            f'<mass value="{mass}"/><inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" '
            f'iyz="0" izz="{inertia}"/></inertial></link>')


def _joint(name: str, parent: str, child: str, xyz: tuple, axis: str) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>'
            f'<axis xyz="{axis}"/><limit lower="-3" upper="3" effort="100" velocity="10"/>'
            '</joint>')


def planar_arm(com2: float, axis: str = "0 0 1") -> hqp.Robot:
    """Two links of 0.3 m turning about ``axis``; link 2's centre of mass at ``com2``."""
    urdf = ('<robot name="arm"><link name="base"/>'
            + _joint("right_shoulder", "base", "upper", (0, 0, 0), axis)
            + _link("upper", 2.0, (0.15, 0, 0), 0.02)
            + _joint("right_elbow", "upper", "fore", (0.3, 0, 0), axis)
            + _link("fore", 1.5, (com2, 0, 0), 0.015)
            + '<joint name="right_palm_fixed" type="fixed"><parent link="fore"/>'
              '<child link="right_palm"/><origin xyz="0.3 0 0"/></joint><link name="right_palm"/>'
            + "</robot>")
    return hqp.Robot.from_urdf_string(urdf)


def pendulum(axis: str) -> hqp.Robot:
    """One link of 2 kg, centre of mass 0.2 m out along x, turning about ``axis``."""
    urdf = ('<robot name="p"><link name="base"/>'
            + _joint("right_joint", "base", "bar", (0, 0, 0), axis)
            + _link("bar", 2.0, (0.2, 0, 0), 0.01) + "</robot>")
    return hqp.Robot.from_urdf_string(urdf)


def _problem(robot, q0, q1, duration=0.8, dt=0.02, **kw):
    return ReachProblem(robot=robot, q0=np.array(q0, float), duration=duration, dt=dt,
                        q1=np.array(q1, float), **kw)


# ------------------------------------------------------------------ plugins
def test_builtin_models_register_through_the_entry_point_group():
    models = load_models()
    assert {"geodesic", "torque-change", "composite", "end-posture"} <= set(models)
    for name, model in models.items():
        assert isinstance(model, HumanModel) and model.name == name and model.description
    with pytest.raises(ModelNotFound, match="geodesic"):
        get_model("geodesik")


def test_benchmark_registry_reads_the_group():
    from hqp_benchmarks.human.models import MODELS

    for name in load_models():
        assert name in MODELS and MODELS[name].description


@pytest.mark.parametrize("kwargs", [{"duration": -1.0}, {"dt": 0.0}, {"duration": 0.1, "dt": 1.0},
                                    {"hand": "middle"}, {"joints": ["nope"]},
                                    {"position": np.zeros(2)}])
def test_bad_problem_raises(kwargs):
    robot = planar_arm(0.15)
    args = {"robot": robot, "q0": np.zeros(2), "duration": 0.5, "dt": 0.01, **kwargs}
    with pytest.raises(hqp.errors.InvalidInputError):
        ReachProblem(**args)


def test_models_need_an_end_posture_and_known_params():
    robot = planar_arm(0.15)
    p = ReachProblem(robot=robot, q0=np.zeros(2), duration=0.5, dt=0.05)
    for name in ("geodesic", "torque-change", "composite"):
        with pytest.raises(hqp.errors.InvalidInputError, match="q1"):
            get_model(name)(p)
    with pytest.raises(hqp.errors.InvalidInputError, match="parameters"):
        get_model("geodesic")(_problem(robot, [0, 0], [1, 1]), speed=2.0)
    with pytest.raises(hqp.errors.InvalidInputError):
        solve_optimal_control(_problem(robot, [0, 0], [1, 1]), {"jerk": -1.0})
    with pytest.raises(hqp.errors.InvalidInputError):
        solve_optimal_control(_problem(robot, [0, 0], [1, 1]), {"snap": 1.0})


# ----------------------------------------------------------------- geodesic
def test_geodesic_is_the_straight_joint_line_when_m_is_constant():
    # link 2's centre of mass on the elbow axis: M(q) does not depend on q
    robot = planar_arm(com2=0.0)
    data = robot.model.createData()
    m_a = pin.crba(robot.model, data, np.array([0.0, 0.0]))
    m_b = pin.crba(robot.model, data, np.array([0.3, 1.7]))
    assert np.allclose(m_a, m_b)
    p = _problem(robot, [-0.4, 0.2], [0.9, 1.5])
    q = get_model("geodesic")(p)
    s = np.asarray(minimum_jerk(p.times / p.duration))
    straight = p.q0 + np.outer(s, p.q1 - p.q0)
    assert np.abs(q - straight).max() < 1e-9
    assert q.shape == (p.samples, 2)


def test_geodesic_matches_a_direct_minimisation_of_path_energy():
    robot = planar_arm(com2=0.2)
    p = _problem(robot, [-0.6, 0.3], [0.8, 2.0])
    n = 16
    s = np.linspace(0.0, 1.0, n + 1)
    gamma = geodesic_path(p, steps=80)
    geo = gamma(s)
    straight = p.q0 + np.outer(s, p.q1 - p.q0)

    def energy(x):
        path = np.vstack([p.q0, x.reshape(n - 1, 2), p.q1])
        return path_energy(p, path)

    direct = minimize(energy, straight[1:-1].ravel(), method="BFGS", options={"gtol": 1e-10})
    path = np.vstack([p.q0, direct.x.reshape(n - 1, 2), p.q1])
    assert energy(geo[1:-1].ravel()) < energy(straight[1:-1].ravel())
    # the shooting's path and the directly minimised polygon agree to the discretisation error
    assert np.abs(path - geo).max() < 2e-2
    assert np.abs(geo - straight).max() > 0.05  # curved: the test could fail
    assert gamma.end_error < 1e-9


# ---------------------------------------------------------- torque change
def test_minimum_torque_change_of_a_pure_inertia_is_minimum_jerk():
    # turning about the vertical: gravity gives no torque, τ = I q̈
    robot = pendulum("0 0 1")
    p = _problem(robot, [-0.5], [1.0], duration=0.6, dt=0.01)
    start = np.array([[0.8], [-0.3], [0.2], [0.6]])  # far from the minimum-jerk quintic
    res = solve_optimal_control(p, {"torque_change": 1.0}, knots=4, initial=start)
    assert res.success
    assert np.abs(res.q - minimum_jerk_trajectory(p)).max() < 1e-6
    assert res.costs["torque_change"] == pytest.approx(res.costs_minimum_jerk["torque_change"],
                                                       rel=1e-8)


def test_minimum_torque_change_against_gravity_beats_minimum_jerk():
    robot = pendulum("0 1 0")  # swings in a vertical plane
    p = _problem(robot, [-0.3], [1.2], duration=0.7, dt=0.01)
    q = get_model("torque-change")(p)
    res = solve_optimal_control(p, {"torque_change": 1.0})
    assert res.costs["torque_change"] < 0.99 * res.costs_minimum_jerk["torque_change"]
    mj = minimum_jerk_trajectory(p)
    assert np.abs(q - mj).max() > 1e-3
    # rest to rest, ends held
    assert q[0] == pytest.approx(p.q0) and q[-1] == pytest.approx(p.q1, abs=1e-12)
    v = np.gradient(q[:, 0], p.dt)
    assert abs(v[0]) < 0.05 and abs(v[-1]) < 0.05
    assert (q >= robot.lower).all() and (q <= robot.upper).all()


def test_composite_of_jerk_alone_is_minimum_jerk():
    robot = planar_arm(0.2)
    p = _problem(robot, [0.1, 0.4], [0.9, 1.4])
    start = np.array([[0.5, 0.2], [0.3, 1.0], [0.9, 0.5], [0.2, 1.3]])
    res = solve_optimal_control(p, {"jerk": 1.0}, initial=start)
    assert np.abs(res.q - minimum_jerk_trajectory(p)).max() < 1e-6


def test_composite_fit_recovers_the_generating_weights():
    robot = planar_arm(0.2, axis="0 1 0")  # gravity loads the arm
    model = CompositeCost()
    truth = {"w_jerk": 0.0, "w_torque_change": 0.0, "w_effort": 1.0, "w_energy": 0.0}
    problems = []
    for q0, q1 in (([0.1, 0.4], [0.9, 1.4]), ([-0.5, 1.0], [0.4, 0.3])):
        p = _problem(robot, q0, q1, dt=0.04)
        p.reference = model(p, **truth)
        problems.append(p)
    default = np.median([hand_path_rms(p, model(p)) for p in problems])
    model.fit(problems, steps=1)
    assert {k: v for k, v in model.params.items() if k != "knots"} == truth
    fitted = np.median([hand_path_rms(p, model(p)) for p in problems])
    assert fitted < 1e-9 < default
    # the four corners of the simplex and the starting weights
    assert len(model.fitted) == len(simplex_grid(1)) + 1 == 5


# --------------------------------------------------------------- end posture
@pytest.fixture(scope="module")
def manikin():
    return hqp.human.manikin(1.7)


def _manikin_problem(robot, q_true, **kw):
    q0 = hqp.human.rest_configuration(robot)
    return ReachProblem(
        robot=robot, q0=q0, duration=0.6, dt=0.05, hand="right",
        position=robot.frame_pose(q_true, "right_palm").translation,
        rotation=robot.frame_pose(q_true, "right_hand").rotation, **kw)


def _reach_posture(robot):
    q = hqp.human.rest_configuration(robot)
    for name, value in (("right_shoulder_flexion", 0.9), ("right_shoulder_abduction", 0.3),
                        ("right_shoulder_rotation", 0.2), ("right_elbow_flexion", 0.8),
                        ("right_forearm_pronation", 0.6), ("right_wrist_flexion", 0.1)):
        q[robot.joint_index_v(name)] = value
    return q


def test_end_posture_inertia_reaches_the_hand_pose_at_least_cost(manikin):
    q_true = _reach_posture(manikin)
    p = _manikin_problem(manikin, q_true)
    q1 = predict_end_posture(p, "inertia")
    assert np.linalg.norm(manikin.frame_pose(q1, "right_palm").translation - p.position) < 1e-6
    assert np.linalg.norm(pin.log3(p.rotation.T @ manikin.frame_pose(q1, "right_hand").rotation)
                          ) < 1e-6
    M = pin.crba(manikin.model, manikin.model.createData(), p.q0)
    M = np.triu(M) + np.triu(M, 1).T
    J = p.indices
    W = M[np.ix_(J, J)]

    def cost(q):
        return (q - p.q0)[J] @ W @ (q - p.q0)[J]

    assert cost(q1) <= cost(q_true) + 1e-9
    assert (q1 >= manikin.lower - 1e-9).all() and (q1 <= manikin.upper + 1e-9).all()
    untouched = np.setdiff1d(np.arange(manikin.nq), J)
    assert np.array_equal(q1[untouched], p.q0[untouched])


def test_end_posture_prior_fitted_on_one_posture_returns_it(manikin):
    q_true = _reach_posture(manikin)
    train = [_manikin_problem(manikin, q_true, q1=q_true, task="forward") for _ in range(3)]
    model = EndPosture().fit(train)
    p = _manikin_problem(manikin, q_true, task="forward")
    q = model(p, prior=1.0)
    assert np.abs(q[-1] - q_true).max() < 1e-4
    assert q.shape == (p.samples, manikin.nq) and np.array_equal(q[0], p.q0)
    with pytest.raises(hqp.errors.InvalidInputError, match="prior"):
        EndPosture()(p, prior=1.0)


def test_unreachable_hand_pose_is_a_typed_failure(manikin):
    q_true = _reach_posture(manikin)
    p = _manikin_problem(manikin, q_true)
    p.position = p.position + np.array([2.0, 0.0, 0.0])
    with pytest.raises(hqp.errors.HqpError, match="hand pose"):
        predict_end_posture(p, "inertia")


def test_composite_fit_improves_the_score_on_a_vendored_reach():
    from pathlib import Path

    from hqp.human.playback import adapt, read_vicon_csv, segment_orientations
    from hqp.human.scaling import scaled_manikin
    from hqp_benchmarks.playback import fingertip, movement_window, speed

    folder = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "ue-adl" / "ADL001"
    static = read_vicon_csv(folder / "ADL001_static.csv")
    trial = read_vicon_csv(folder / "ADL001FR1.csv")
    robot, _ = scaled_manikin(static, {"height": 1.702, "mass": 96.0, "gender": "F"})
    so = segment_orientations(static, trial, side="R", world="subject", thorax="still")
    a, b = movement_window(speed(fingertip(trial, so.world_rotation), trial.rate))
    q = adapt(robot, {s: r[a:b + 1] for s, r in so.rotations.items() if s != "shoulder"},
              side="right", rate=trial.rate).q
    q = np.clip(q, robot.lower, robot.upper)
    p = ReachProblem(robot=robot, q0=q[0], duration=(len(q) - 1) / trial.rate,
                     dt=1.0 / trial.rate, q1=q[-1], reference=q)
    model = CompositeCost()
    model.params["knots"] = 2.0  # a coarser transcription keeps the test short
    before = hand_path_rms(p, model(p))
    model.fit([p], steps=1)
    after = hand_path_rms(p, model(p))
    scores = [score for _, score in model.fitted]
    assert after == pytest.approx(min(scores)) and after <= before
    assert before == pytest.approx(scores[-1])  # the starting weights were scored too
    assert max(scores) > min(scores)  # the weights matter on a real reach


# ------------------------------------------------------------ grouped composite
def two_pendula() -> hqp.Robot:
    """Two bars hinged on the base, swinging in vertical planes: dynamically decoupled.

    ``right_shoulder_flexion`` (2 kg at 0.2 m) is a proximal joint of the
    grouped composite, ``right_wrist_flexion`` (0.5 kg at 0.05 m) a distal one.
    """
    urdf = ('<robot name="p"><link name="base"/>'
            + _joint("right_shoulder_flexion", "base", "upper", (0, 0, 0), "0 1 0")
            + _link("upper", 2.0, (0.2, 0, 0), 0.01)
            + _joint("right_wrist_flexion", "base", "hand", (0, 0.5, 0), "0 1 0")
            + _link("hand", 0.5, (0.05, 0, 0), 0.001) + "</robot>")
    return hqp.Robot.from_urdf_string(urdf)


def test_grouped_composite_is_torque_change_proximal_and_minimum_jerk_distal():
    """On decoupled joints the cost separates: the proximal joint follows the minimum torque
    change of its pendulum alone, the distal one the minimum-jerk quintic (not its own torque
    change, which gravity bends), whatever the weights."""
    robot = two_pendula()
    p = _problem(robot, [-0.3, -0.3], [1.2, 1.2], duration=0.7, dt=0.01)
    model = get_model("grouped")
    with pytest.raises(hqp.errors.InvalidInputError, match="table=0"):
        model(p)  # the pendula have no hand to keep above a table
    q = model(p, table=0.0)
    alone = solve_optimal_control(
        _problem(robot, [-0.3, -0.3], [1.2, 1.2], duration=0.7, dt=0.01,
                 joints=["right_shoulder_flexion"]), {"torque_change": 1.0}).q
    mj = minimum_jerk_trajectory(p)
    assert np.abs(q[:, 0] - alone[:, 0]).max() < 1e-5
    assert np.abs(q[:, 1] - mj[:, 1]).max() < 1e-6
    assert np.abs(alone[:, 0] - mj[:, 0]).max() > 1e-2  # gravity bends the proximal path
    # torque change on the distal joint would bend it too: the grouping is what keeps it
    both = get_model("torque-change")(p)
    assert np.abs(both[:, 1] - mj[:, 1]).max() > 1e-2
    q_other = model(p, w_proximal_torque_change=0.75, w_distal_jerk=0.25, table=0.0)
    assert np.abs(q_other - q).max() < 1e-5


def test_grouped_costs_are_reported_per_group_and_bad_groups_raise():
    robot = two_pendula()
    p = _problem(robot, [-0.3, -0.3], [1.2, 1.2], duration=0.7, dt=0.01)
    groups = {"proximal": ["right_shoulder_flexion"], "distal": ["right_wrist_flexion"]}
    res = solve_optimal_control(p, {("torque_change", "proximal"): 1.0, ("jerk", "distal"): 1.0},
                                groups=groups)
    # the whole arm's jerk is the distal joint's plus the proximal joint's
    jerk_distal = res.costs[("jerk", "distal")]
    assert 0 < jerk_distal < res.costs["jerk"]
    assert res.costs[("torque_change", "proximal")] < res.costs_minimum_jerk[
        ("torque_change", "proximal")]
    for weights, kw, match in (
            ({("jerk", "hand"): 1.0}, {"groups": groups}, "unknown joint group"),
            ({("jerk", "distal"): 1.0}, {"groups": {"distal": ["left_elbow"]}}, "joint group"),
            ({("pull", "distal"): 1.0}, {"groups": groups}, "unknown cost term"),
            ({("jerk", "distal"): -1.0}, {"groups": groups}, ">= 0")):
        with pytest.raises(hqp.errors.InvalidInputError, match=match):
            solve_optimal_control(p, weights, **kw)


def test_grouped_composite_lifts_the_hand_like_torque_change_on_the_manikin(manikin):
    """On the manikin (gravity, de Leva masses) the proximal torque change lifts the palm above
    the chord of a forward reach as minimum torque change does, while joint minimum jerk sags."""
    robot = manikin
    q0 = rest_configuration(robot)
    q1 = q0.copy()
    for name, value in (("right_shoulder_flexion", 0.9), ("right_elbow_flexion", -0.6),
                        ("right_wrist_flexion", 0.3), ("right_forearm_pronation", 0.2)):
        i = robot.joint_index_v(name)
        q1[i] = np.clip(q0[i] + value, robot.lower[i] + 1e-3, robot.upper[i] - 1e-3)
    p = ReachProblem(robot=robot, q0=q0, duration=0.8, dt=0.02, q1=q1)

    def lift(q):  # largest height of the palm above its chord [m]
        x = np.array([robot.frame_pose(qk, "right_palm").translation for qk in q])
        s = np.linspace(0, 1, len(x))[:, None]
        return float(np.max((x - (x[0] + s * (x[-1] - x[0])))[:, 2]))

    grouped, tc = get_model("grouped")(p), get_model("torque-change")(p)
    assert lift(grouped) > 0.5 * lift(tc) > 0
    assert lift(grouped) > lift(minimum_jerk_trajectory(p)) + 0.005


# ------------------------------------------------------------ clearance (a surface)
def test_clearance_keeps_the_hand_above_the_floor_through_its_rest_heights():
    """A 2-link arm in the vertical x-z plane (links of 0.3 m along x, turning about y: the palm
    is at z = −0.3 (sin q₁ + sin(q₁ + q₂))). With the elbow at 1.2 rad and the shoulder from
    0.2 to π − 1.4 both rest heights are −0.6 sin(0.8) cos(0.6) (a floor through them), and the
    minimum-jerk path swings the palm to −0.6 cos(0.6), 14 cm below it. The clearance term keeps
    it on the floor within a few millimetres, its reported penetration is the depth computed by
    hand, and a floor the path never reaches changes nothing."""
    robot = planar_arm(0.15, "0 1 0")
    q0, q1 = [0.2, 1.2], [np.pi - 1.4, 1.2]
    floor = -0.6 * np.sin(0.8) * np.cos(0.6)

    def height(q):  # the palm's height by hand
        return -0.3 * (np.sin(q[:, 0]) + np.sin(q[:, 0] + q[:, 1]))

    p = _problem(robot, q0, q1)
    assert height(np.array([q0, q1])) == pytest.approx([floor, floor], abs=1e-12)
    palm = np.array([robot.frame_pose(qk, "right_palm").translation[2]
                     for qk in np.array([q0, q1])])
    assert palm == pytest.approx([floor, floor], abs=1e-12)
    free = solve_optimal_control(p, {"jerk": 1.0})
    assert free.penetration == 0.0
    assert floor - height(free.q).min() == pytest.approx(floor + 0.6 * np.cos(0.6), abs=1e-3)
    held = solve_optimal_control(p, {"jerk": 1.0}, clearance=["right_palm"])
    depth = max(0.0, float(np.max(floor - height(held.q))))
    assert held.penetration == pytest.approx(depth, abs=1e-12)
    assert depth < 5e-3
    assert np.abs(held.q[[0, -1]] - np.array([q0, q1])).max() < 1e-12
    # a reach whose palm descends monotonically to its end height never passes below the
    # floor: the term is inactive and the optimum is the unconstrained one
    low = _problem(robot, [0.2, 1.2], [0.5, 1.2])
    assert np.abs(solve_optimal_control(low, {"jerk": 1.0}, clearance=["right_palm"]).q
                  - solve_optimal_control(low, {"jerk": 1.0}).q).max() < 1e-9
    with pytest.raises(hqp.errors.InvalidInputError, match="clearance frames"):
        solve_optimal_control(p, {"jerk": 1.0}, clearance=["right_toe"])
    with pytest.raises(hqp.errors.InvalidInputError, match="sequence of frame names"):
        solve_optimal_control(p, {"jerk": 1.0}, clearance="right_palm")


def test_grouped_composite_puts_the_girdle_with_the_proximal_joints_and_clears_the_table():
    """On the girdle manikin the clavicle pair is proximal (it carries the arm's weight); the
    surface frames are the fingertip point where the manikin has one, else the palm, and the
    wrist."""
    robot = hqp.human.manikin(girdle=True, fingertips={"right": (0.17, 0.0, 0.0)})
    q0 = rest_configuration(robot)
    p = ReachProblem(robot=robot, q0=q0, duration=0.5, dt=0.05, q1=q0)
    model = get_model("grouped")
    groups = model.groups(p)
    assert groups["proximal"][:2] == ["right_clavicle_protraction", "right_clavicle_elevation"]
    assert set(groups["proximal"]) | set(groups["distal"]) == set(p.joints)
    assert model.clearance(p) == ("right_fingertip", "right_hand")
    plain = ReachProblem(robot=hqp.human.manikin(), q0=rest_configuration(hqp.human.manikin()),
                         duration=0.5, dt=0.05)
    assert model.clearance(plain) == ("right_palm", "right_hand")
    assert "right_clavicle_protraction" not in model.groups(plain)["proximal"]


# ------------------------------------------------- commanded torque change (strengths)
def test_commanded_torque_change_of_a_constant_inertia_is_minimum_jerk_at_the_hand_cost():
    """A 2-link arm turning about the vertical with the forearm's centre of mass on the elbow
    axis has a constant, coupled inertia and no velocity terms: τ = M q̈, by hand
    M₁₁ = I₁ + m₁c₁² + I₂ + m₂l₁² = 0.02 + 2·0.15² + 0.015 + 1.5·0.3² = 0.215,
    M₁₂ = M₂₂ = I₂ = 0.015. The commanded torque change ∫ |S⁻¹ M q⃛|² dt is then a constant
    quadratic form of the jerk, so its optimum is minimum jerk, where it is worth
    720/T⁵ · Δᵀ M S⁻² M Δ (∫ s‴² = 720/T⁵ for the quintic s of unit amplitude)."""
    robot = planar_arm(0.0)
    M = np.array([[0.215, 0.015], [0.015, 0.015]])
    data = robot.model.createData()
    for q in ([0.0, 0.0], [0.7, -1.1]):
        assert pin.crba(robot.model, data, np.array(q)) == pytest.approx(M, abs=1e-12)
    q0, q1, T = [0.1, 0.4], [0.9, 1.4], 0.8
    strengths = {"right_shoulder": 50.0, "right_elbow": 5.0}
    p = _problem(robot, q0, q1, duration=T, dt=0.01)
    start = np.array([[0.8, 0.2], [-0.3, 1.0], [0.2, 0.0], [0.6, 1.9]])
    res = solve_optimal_control(p, {"commanded_torque_change": 1.0}, initial=start,
                                strengths=strengths)
    assert res.success
    assert np.abs(res.q - minimum_jerk_trajectory(p)).max() < 1e-6
    delta = np.subtract(q1, q0)
    s_inv = np.diag([1 / 50.0, 1 / 5.0])
    by_hand = 720 / T**5 * delta @ M @ s_inv @ s_inv @ M @ delta
    assert res.costs_minimum_jerk["commanded_torque_change"] == pytest.approx(by_hand, rel=1e-10)
    assert res.costs["commanded_torque_change"] == pytest.approx(by_hand, rel=1e-8)
    # the unscaled torque change of the same path: the same form without S
    assert res.costs["torque_change"] == pytest.approx(
        720 / T**5 * delta @ M @ M @ delta, rel=1e-8)


def test_strengths_weigh_the_joints_under_gravity_and_only_their_ratios_count():
    """In a vertical plane (gravity, coupled links) equal strengths give minimum torque change;
    a weak elbow bends the path away from it; scaling every strength changes nothing."""
    robot = planar_arm(0.15, "0 1 0")
    p = _problem(robot, [0.2, 1.2], [1.0, 0.4], duration=0.7, dt=0.01)
    tc = solve_optimal_control(p, {"torque_change": 1.0}).q
    equal = solve_optimal_control(p, {"commanded_torque_change": 1.0},
                                  strengths={"right_shoulder": 3.0, "right_elbow": 3.0}).q
    assert np.abs(equal - tc).max() < 1e-6
    weak = solve_optimal_control(p, {"commanded_torque_change": 1.0},
                                 strengths={"right_shoulder": 60.0, "right_elbow": 6.0}).q
    assert np.abs(weak - tc).max() > 1e-2
    scaled = solve_optimal_control(p, {"commanded_torque_change": 1.0},
                                   strengths={"right_shoulder": 600.0, "right_elbow": 60.0}).q
    assert np.abs(scaled - weak).max() < 1e-6


def test_strength_table_and_bad_strengths():
    from hqp.human.models.grouped import DISTAL, PROXIMAL
    from hqp.human.strength import JOINT_STRENGTH, joint_strengths

    assert joint_strengths(["right_elbow_flexion", "left_wrist_flexion"]) == pytest.approx(
        [60.0, 9.65])
    assert set(PROXIMAL + DISTAL) == set(JOINT_STRENGTH)  # every joint the models move
    robot = planar_arm(0.15)
    p = _problem(robot, [0, 0], [1, 1])
    with pytest.raises(hqp.errors.InvalidInputError, match="strengths="):
        solve_optimal_control(p, {"commanded_torque_change": 1.0})  # not the manikin's joints
    with pytest.raises(hqp.errors.InvalidInputError, match="right_elbow"):
        solve_optimal_control(p, {"commanded_torque_change": 1.0},
                              strengths={"right_shoulder": 1.0})
    with pytest.raises(hqp.errors.InvalidInputError, match="> 0"):
        solve_optimal_control(p, {"commanded_torque_change": 1.0},
                              strengths={"right_shoulder": 1.0, "right_elbow": -2.0})
    # without the term the strengths are not read, and the term is not reported
    assert "commanded_torque_change" not in solve_optimal_control(p, {"jerk": 1.0}).costs


def test_commanded_torque_change_on_the_manikin_differs_from_torque_change(manikin):
    """The plugin runs on the manikin's strength table; the wrist's small strength (a tenth of
    the shoulder's) changes the optimum; the table term needs a hand."""
    q0 = rest_configuration(manikin)
    q1 = q0.copy()
    for name, value in (("right_shoulder_flexion", 0.9), ("right_elbow_flexion", -0.6),
                        ("right_wrist_flexion", 0.3)):
        i = manikin.joint_index_v(name)
        q1[i] = np.clip(q0[i] + value, manikin.lower[i] + 1e-3, manikin.upper[i] - 1e-3)
    reach = ReachProblem(robot=manikin, q0=q0, duration=0.6, dt=0.05, q1=q1)
    ctc = get_model("commanded-torque-change")(reach, table=0.0)
    tc = get_model("torque-change")(reach)
    assert ctc[-1] == pytest.approx(q1, abs=1e-12)
    assert np.abs(ctc - tc).max() > 1e-2
    with pytest.raises(hqp.errors.InvalidInputError, match="table=0"):
        get_model("commanded-torque-change")(_problem(two_pendula(), [0, 0], [1, 1]))


def test_benchmark_runs_the_path_models_to_the_posture_prior():
    from hqp_benchmarks.human.models import MODELS

    for name in ("grouped-prior", "commanded-torque-change-prior"):
        assert MODELS[name].trained
    assert "oracle-commanded-torque-change" in MODELS
