"""Holding of met tasks: the whole-body stack of the README on two floating-base humanoids.

Level 1: both feet (``frame``), the CoM inside the soles' support polygon
(``com_support``, 2 cm margin) and ``self_collision``; level 2: the right hand
(``translation``); level 3: gaze; level 4: posture; the hqp scheme with its
defaults. Every check is independent of the scheme: feet poses, CoM and limits
from pinocchio on fresh data, the polygon from scipy's convex hull.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

import hqp
import hqp.holding
from hqp.executors.constants import HOLD_TOLERANCE
from hqp.robot import example_robot_urdf

MARGIN = 0.02
CORNERS = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]])
ROBOTS = {
    "talos": ("talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf",
              ("left_sole_link", "right_sole_link"), "gripper_right_base_link", "rgbd_link"),
    "romeo": ("romeo_description/urdf/romeo_small.urdf",
              "romeo_description/srdf/romeo_small.srdf", ("l_sole", "r_sole"), "r_wrist",
              "CameraDepth_frame"),
}
TARGETS = {"reachable": (0.1, -0.15, -0.2), "unreachable": (0.3, -1.2, -0.5)}
"""Hand offsets from its start position [m]."""
STEPS = 12


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def humanoid(request):
    urdf, srdf, soles, hand, head = ROBOTS[request.param]
    path, srdf_path = example_robot_urdf(urdf), example_robot_urdf(srdf)
    if path is None or srdf_path is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf_path, False)
    bent = np.array(robot.model.referenceConfigurations["half_sitting"])
    return request.param, robot, srdf_path, soles, hand, head, bent


def whole_body(robot, srdf, soles, hand, head, q, offset, **options):
    """The README's whole-body stack at ``q`` with the hand target at ``offset``."""
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f), label=f) for f in soles]
    support = hqp.make_task("com_support", list(soles), CORNERS, margin=MARGIN, q=q)
    collision = hqp.make_task("self_collision", srdf=srdf, exclude=in_contact(robot, srdf, q))
    target = robot.frame_pose(q, hand).translation + np.asarray(offset)
    reach = hqp.make_task("translation", hand, target=target, label="hand")
    gaze = hqp.make_task("gaze", head, target=target)
    posture = hqp.make_task("posture", target=q, gain=0.1)
    stack = [feet + [support, collision], [reach], [gaze], [posture]]
    return hqp.make_scheme("hqp", robot, stack, **options)


def in_contact(robot, srdf, q) -> list[tuple[str, str]]:
    """The SRDF-watched pairs already closer than the task's min_distance at ``q`` (Romeo's
    SRDF leaves hip and shoulder hulls touching the body): a user excludes them."""
    probe = hqp.make_task("self_collision", srdf=srdf)
    probe.bind(robot)
    geom = robot.collision_model.copy()
    gdata = pin.GeometryData(geom)
    names = [o.name for o in geom.geometryObjects]
    data = robot.model.createData()
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, q)
    out = []
    for i, j in probe._pairs:
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        d = coal.distance(geom.geometryObjects[i].geometry, gdata.oMg[i],
                              geom.geometryObjects[j].geometry, gdata.oMg[j], req, res)
        if d < probe.min_distance:
            out.append((names[i], names[j]))
    return out


def polygon_margin(robot, q, polygon_xy) -> float:
    """Smallest signed distance [m] of the CoM's ground projection to the polygon's edges."""
    c = pin.centerOfMass(robot.model, robot.model.createData(), q)[:2]
    hull = ConvexHull(polygon_xy)
    # hull.equations: n·x + d <= 0 inside, n unit
    return float(-(hull.equations[:, :2] @ c + hull.equations[:, 2]).max())


def sole_polygon(robot, q, soles) -> np.ndarray:
    pts = []
    for f in soles:
        pose = robot.frame_pose(q, f)
        pts.append(pose.translation + CORNERS @ pose.rotation.T)
    return np.concatenate(pts)[:, :2]


def foot_drift(robot, q, soles, start) -> tuple[float, float]:
    """Largest foot position [m] and rotation [rad] error from its start pose (pinocchio)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    lin = ang = 0.0
    for f, pose in zip(soles, start, strict=True):
        now = data.oMf[robot.model.getFrameId(f)]
        lin = max(lin, float(np.linalg.norm(now.translation - pose.translation)))
        ang = max(ang, float(np.linalg.norm(pin.log3(pose.rotation.T @ now.rotation))))
    return lin, ang


def run(robot, scheme, q, soles, steps=STEPS):
    """Closed loop; yields (q, result) after each step."""
    for _ in range(steps):
        result = scheme.step(q)
        q = robot.integrate(q, result.dq)
        yield q, result


@pytest.mark.parametrize("start", ["neutral", "bent"])
@pytest.mark.parametrize("target", sorted(TARGETS))
def test_feet_support_and_limits_hold_at_every_step(humanoid, start, target):
    """Default options: at every step the feet are within 1e-6 m and 1e-6 rad of their start,
    the CoM at least margin − 1e-6 inside the polygon, no joint past its limit, and the status
    names no level-1 task."""
    name, robot, srdf, soles, hand, head, bent = humanoid
    q = robot.neutral() if start == "neutral" else bent.copy()
    scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS[target])
    start_poses = [robot.frame_pose(q, f) for f in soles]
    polygon = sole_polygon(robot, q, soles)
    assert polygon_margin(robot, q, polygon) > MARGIN  # the start is inside
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    worst_lin = worst_ang = 0.0
    held_any = False
    for qi, result in run(robot, scheme, q, soles):
        lin, ang = foot_drift(robot, qi, soles, start_poses)
        worst_lin, worst_ang = max(worst_lin, lin), max(worst_ang, ang)
        assert lin < 1e-6 and ang < 1e-6, (name, lin, ang, result.status)
        assert polygon_margin(robot, qi, polygon) >= MARGIN - 1e-6
        assert np.all(qi[7:] >= lower[7:] - 1e-9) and np.all(qi[7:] <= upper[7:] + 1e-9)
        assert not any(s in result.status for s in (*soles, "com_support")), result.status
        held_any = held_any or "hold" in result.extras
    assert held_any
    # the hold is not a no-op: without it the same first step drifts far beyond 1e-6
    q0 = robot.neutral() if start == "neutral" else bent.copy()
    free = whole_body(robot, srdf, soles, hand, head, q0, TARGETS[target], hold=False)
    q1 = robot.integrate(q0, free.step(q0).dq)
    assert max(foot_drift(robot, q1, soles, start_poses)) > 1e-4


def test_held_step_is_folded_into_dq(humanoid):
    """``result.dq`` is the whole displacement: integrating it lands on the held configuration
    (the feet within the hold tolerance), and the step before holding is kept in extras."""
    name, robot, srdf, soles, hand, head, bent = humanoid
    q = bent.copy()
    scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS["reachable"])
    start = [robot.frame_pose(q, f) for f in soles]
    result = scheme.step(q)
    report = result.extras["hold"]
    assert set(soles) <= set(report.tasks) and report.iterations >= 1 and not report.not_held
    assert max(report.errors[f] for f in soles) <= HOLD_TOLERANCE
    assert not np.array_equal(result.extras["step_dq"], result.dq)
    lo, hi = result.problem.lower, result.problem.upper
    assert np.all(result.dq >= lo - 1e-12) and np.all(result.dq <= hi + 1e-12)
    assert max(foot_drift(robot, robot.integrate(q, result.dq), soles, start)) < 1e-6
    assert max(foot_drift(robot, robot.integrate(q, result.extras["step_dq"]), soles,
                          start)) > 1e-4


def test_a_hold_it_cannot_make_is_named(humanoid):
    """With no projection allowed (hold_iterations=0) or no time for one (time_budget), the
    first step from the bent start leaves the feet off and the status names both feet; the
    step returned is finite and inside its joint bounds."""
    name, robot, srdf, soles, hand, head, bent = humanoid
    for options, prefix in (({"hold_iterations": 0}, "degraded: not held: "),
                            ({"time_budget": 1e-9}, "degraded: budget")):
        q = bent.copy()
        scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS["reachable"], **options)
        result = scheme.step(q)
        assert result.status.startswith(prefix), result.status
        assert all(f in result.status for f in soles), result.status
        lo, hi = result.problem.lower, result.problem.upper
        assert np.all(np.isfinite(result.dq))
        assert np.all(result.dq >= lo - 1e-12) and np.all(result.dq <= hi + 1e-12)
        drift = max(foot_drift(robot, robot.integrate(q, result.dq), soles,
                               [robot.frame_pose(q, f) for f in soles]))
        assert drift > HOLD_TOLERANCE
        assert all(result.extras["hold"].errors[f] > HOLD_TOLERANCE
                   for f in result.extras["hold"].not_held)


def test_a_met_task_a_higher_level_moves_is_not_held():
    """A task met before the step that a higher level moves on purpose is not held and raises
    no alarm: the left sole's frame task (level 2) is met, the level-1 translation of the same
    frame asks for 0.5 mm up; the step keeps level 1 and the status does not name level 2."""
    path = example_robot_urdf(ROBOTS["talos"][0])
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    q = robot.neutral()
    pose = robot.frame_pose(q, "left_sole_link")
    left = hqp.make_task("frame", "left_sole_link", target=pose, label="left")
    lift = hqp.make_task("translation", "left_sole_link",
                         target=pose.translation + [0.0, 0.0, 1e-3], gain=0.5, label="lift")
    hand = hqp.make_task("translation", "gripper_right_base_link", target=[0.3, -0.6, -0.4])
    scheme = hqp.make_scheme("hqp", robot, [[lift], [left], [hand]])
    result = scheme.step(q)
    assert "left" not in result.extras.get("hold", hqp.holding.HoldReport((), {}, 0, (), "")).tasks
    assert "left" not in result.status
    q1 = robot.integrate(q, result.dq)
    assert robot.frame_pose(q1, "left_sole_link").translation[2] - pose.translation[2] > 1e-4


def test_linearity_check_that_gives_up_says_so():
    """Talos stretching for an out-of-reach hand target from its bent start: with no re-solve
    allowed, the steps whose linearity check disagrees say so (level and scales) instead of
    "ok"; with re-solves, a step the check scaled reports each level's scale in extras and,
    when it still gave up, in the status."""
    urdf, srdf, soles, hand, head = ROBOTS["talos"]
    path, srdf = example_robot_urdf(urdf), example_robot_urdf(srdf)
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    seen = {0: [], 4: []}
    for tries in seen:
        q = np.array(robot.model.referenceConfigurations["half_sitting"])
        scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS["unreachable"],
                            linearity_tries=tries)
        for _, result in run(robot, scheme, q, soles, steps=8):
            seen[tries].append(result)
    gave_up = [r for r in seen[0] if "linearity check gave up" in r.status]
    assert gave_up
    for r in gave_up:
        assert r.status.startswith("degraded: linearity check gave up at level ")
        assert "linearity_scale" not in r.extras  # zero re-solves: nothing was scaled
    scaled = [r for r in seen[4] if "linearity_scale" in r.extras]
    assert scaled
    for r in scaled:
        if "gave up" in r.status:
            shown = ", ".join(f"{t:g}" for t in r.extras["linearity_scale"])
            assert f"level scales {shown}" in r.status


def test_com_support_binds_at_the_first_step():
    """A com_support task without q= on a robot never updated binds at the scheme's first
    step, at that step's configuration (the polygon of the soles there)."""
    path = example_robot_urdf(ROBOTS["talos"][0])
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    soles = ["left_sole_link", "right_sole_link"]
    q = robot.neutral()
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f)) for f in soles]
    support = hqp.make_task("com_support", soles, CORNERS, margin=MARGIN)
    scheme = hqp.make_scheme("hqp", robot, [feet + [support]])
    assert support.polygon is None
    result = scheme.step(q)
    assert support.dim == 4 and np.all(np.isfinite(result.dq))
    expected = sole_polygon(robot, q, soles)
    hull = expected[ConvexHull(expected).vertices]
    assert {tuple(np.round(v, 12)) for v in support.polygon} == \
        {tuple(np.round(v, 12)) for v in hull}


def test_bad_hold_options_are_refused():
    path = example_robot_urdf(ROBOTS["talos"][0])
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    stack = [[hqp.make_task("posture", target=robot.neutral())]]
    for bad in ({"hold_iterations": -1}, {"hold_iterations": 1.5}, {"time_budget": 0.0},
                {"linearity_tries": True}):
        with pytest.raises(hqp.errors.InvalidInputError):
            hqp.make_scheme("hqp", robot, stack, **bad)


G1 = "g1_description/urdf/g1_29dof_rev_1_0.urdf"
G1_FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
G1_SOLE = np.array([[0.12, 0.03, -0.03], [0.12, -0.03, -0.03], [-0.05, 0.03, -0.03],
                    [-0.05, -0.03, -0.03]])
"""Contact corners under G1's ankle-roll frames [m] (a conservative 17 x 6 cm rectangle)."""


@pytest.mark.parametrize("offset", [(0.1, -0.1, -0.1), (0.5, -1.0, -0.4)],
                         ids=["reachable", "unreachable"])
def test_feet_hold_on_a_held_out_humanoid(offset):
    """G1 (not used while tuning the holding; no SRDF, so every geometry pair is watched) from
    bent knees, the README's whole-body stack at the defaults: the feet within 1e-6 m and 1e-6
    rad of their start at every step, measured by pinocchio on fresh data."""
    path = example_robot_urdf(G1)
    if path is None:
        pytest.skip("example-robot-data has no G1")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    model = robot.model
    q = pin.neutral(model)
    for joint, angle in (("hip_pitch", -0.3), ("knee", 0.6), ("ankle_pitch", -0.3)):
        for side in ("left", "right"):
            q[model.joints[model.getJointId(f"{side}_{joint}_joint")].idx_q] = angle
    probe = hqp.make_task("self_collision")
    probe.bind(robot)
    robot.update(q)
    touching = [pair for pair, d in zip(probe.pairs, probe.distances(robot), strict=True)
                if d < probe.min_distance]
    feet = [hqp.make_task("frame", f, target=robot.frame_pose(q, f), label=f) for f in G1_FEET]
    support = hqp.make_task("com_support", list(G1_FEET), G1_SOLE, margin=0.01, q=q)
    collision = hqp.make_task("self_collision", exclude=touching)
    target = robot.frame_pose(q, "right_rubber_hand").translation + np.asarray(offset)
    reach = hqp.make_task("translation", "right_rubber_hand", target=target, gain=0.5)
    gaze = hqp.make_task("gaze", "head_link", target=target, gain=0.5)
    posture = hqp.make_task("posture", target=q, gain=0.1)
    scheme = hqp.make_scheme("hqp", robot, [feet + [support, collision], [reach], [gaze],
                                            [posture]])
    start = [robot.frame_pose(q, f) for f in G1_FEET]
    drifts = []
    for qi, result in run(robot, scheme, q, G1_FEET):
        drifts.append(foot_drift(robot, qi, G1_FEET, start))
        assert not any(f in result.status for f in G1_FEET), result.status
    lin, ang = np.max(drifts, axis=0)
    assert lin < 1e-6 and ang < 1e-6, f"G1 feet drift {lin:.2e} m, {ang:.2e} rad"


@pytest.mark.parametrize("direct", [True, False], ids=["direct", "cascade"])
def test_pinned_projection_is_the_projections_qp_optimum(monkeypatch, direct):
    """Talos under a 0.05 rad trust region, its support row on the margin: the projections the
    holding settles without the QP (the rows the equality correction takes out pinned at their
    bound, accepted on a KKT check; by the direct least-norm solve, or with it off by the
    cascade's equality solves) are as good as the projection's QP on its own terms: inside
    every inequality row and the joint bounds, the held rows met as well, a correction as small
    (to 1e-3 of its squared norm) and the same one to 1e-3 of its size (measured 1e-4: the
    support row is nearly dependent on the feet's, the QP meets rows to its own tolerance);
    and most projections with inequality rows are settled so."""
    urdf, srdf, soles, hand, head = ROBOTS["talos"]
    path, srdf = example_robot_urdf(urdf), example_robot_urdf(srdf)
    if path is None:
        pytest.skip("example-robot-data is not installed")
    robot = hqp.Robot.from_urdf(path, floating_base=True)
    pin.loadReferenceConfigurations(robot.model, srdf, False)
    q = np.array(robot.model.referenceConfigurations["half_sitting"])
    scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS["reachable"],
                        max_joint_step=0.05)
    seen = []  # (projection, correction, whether the projection's QP ran)
    solve, project = hqp.holding._solve, scheme.solve_projection

    def recording(s, proj, warms=None):
        calls = []
        monkeypatch.setattr(s, "solve_projection",
                            lambda p, warm=None: calls.append(p.row_lower is not None)
                            or project(p, warm))
        c = solve(s, proj, warms)
        monkeypatch.delattr(s, "solve_projection")
        seen.append((proj, c, any(calls)))
        return c

    monkeypatch.setattr(hqp.holding, "_solve", recording)
    if not direct:
        monkeypatch.setattr(hqp.holding, "_direct", lambda proj: None)
    for _ in run(robot, scheme, q, soles, steps=8):
        pass
    with_rows = [(p, c, qp) for p, c, qp in seen if p.row_lower is not None]
    pinned = [(p, c) for p, c, qp in with_rows if not qp]
    assert len(pinned) >= len(with_rows) // 2, (len(pinned), len(with_rows))
    for proj, c in pinned:
        qp = project(proj).dq
        eq = np.concatenate([np.full(proj.offsets[i + 1] - proj.offsets[i], proj.level_equality(i))
                             for i in range(proj.k)])
        r, r_qp = proj.J @ c - proj.dx, proj.J @ qp - proj.dx
        # inside every inequality row and the joint bounds
        assert np.all(r[~eq] >= proj.row_lower[~eq] - 1e-10)
        assert np.all(r[~eq] <= proj.row_upper[~eq] + 1e-10)
        assert np.all(c >= proj.lower - 1e-12) and np.all(c <= proj.upper + 1e-12)
        # the held rows met as well as the QP meets them, and a correction as small
        assert float(np.abs(r[eq]).max()) <= max(float(np.abs(r_qp[eq]).max()), 1e-8)
        assert c @ c <= (qp @ qp) * (1 + 1e-3) + 1e-20, (c @ c, qp @ qp)  # measured 1.3e-4
        # and the same correction, to the problem's conditioning (measured 1e-4 of its size)
        assert float(np.abs(c - qp).max()) <= 1e-3 * float(np.abs(qp).max()) + 1e-12


def test_reused_evaluations_change_no_number(monkeypatch):
    """The step reuses evaluations: the holding starts from the linearity check's update at
    ``q ⊕ δq``, a next step from the held configuration reuses the hold's update, and
    ``self_collision`` computes its rows once per update. Talos from half-sitting toward an
    out-of-reach hand (large steps: the check and the holding both run): a closed loop with
    every reuse defeated (a fresh update before each step, no candidate handed on, the rows
    recomputed at every call) gives the same steps and statuses to 1e-9 (measured 9e-12).
    Not bit for bit: coal's distance at one configuration depends on its previous queries
    (1.5e-10 m on Talos' hulls), so an evaluation done again is not the same evaluation."""
    urdf, srdf, soles, hand, head = ROBOTS["talos"]
    path, srdf = example_robot_urdf(urdf), example_robot_urdf(srdf)
    if path is None:
        pytest.skip("example-robot-data is not installed")
    runs = []
    for reuse in (True, False):
        robot = hqp.Robot.from_urdf(path, floating_base=True)
        pin.loadReferenceConfigurations(robot.model, srdf, False)
        q = np.array(robot.model.referenceConfigurations["half_sitting"])
        scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS["unreachable"])
        scheme.timer = hqp.StepTimer()  # the pipeline's reuses (the fused step is one call)
        collision = scheme.stack.tasks[3]
        handed_on = []  # at_candidate of every hold
        with monkeypatch.context() as patch:
            hold = hqp.schemes.base.hold

            def recorded(*args, at_candidate=False, reuse=reuse, seen=handed_on, hold=hold,
                         **kwargs):
                seen.append(at_candidate)
                return hold(*args, at_candidate=at_candidate and reuse, **kwargs)
            patch.setattr(hqp.schemes.base, "hold", recorded)
            if not reuse:
                rows = type(collision)._rows_now

                def fresh_rows(task, robot, rows=rows):
                    task._rows = None
                    return rows(task, robot)
                patch.setattr(type(collision), "_rows_now", fresh_rows)
            steps = []
            for _ in range(6):
                if not reuse:
                    robot.update(q.copy())
                result = scheme.step(q)
                steps.append((result.dq.copy(), result.status))
                q = robot.integrate(q, result.dq)
        runs.append((steps, handed_on))
    assert any(runs[0][1])  # the linearity check's update was handed on
    gaps = [float(np.abs(a - b).max()) for (a, _), (b, _) in zip(*(r[0] for r in runs),
                                                                 strict=True)]
    assert max(gaps) <= 1e-9, gaps
    assert [s for _, s in runs[0][0]] == [s for _, s in runs[1][0]]


def test_warm_projections_give_the_cold_corrections(monkeypatch):
    """The holding's projections start from the working set of the step's last projection of
    the same shape (the pinned solve's for its refinement): Talos from half-sitting toward a
    reachable hand at ``max_joint_step`` 0.05 (every step projects, with support rows pinned),
    the same closed loop with every projection cold gives the same steps to 1e-9 and statuses,
    and the warm run's projections solve fewer active-set iterations."""
    urdf, srdf, soles, hand, head = ROBOTS["talos"]
    path, srdf = example_robot_urdf(urdf), example_robot_urdf(srdf)
    if path is None:
        pytest.skip("example-robot-data is not installed")
    runs = []
    for warm in (True, False):
        robot = hqp.Robot.from_urdf(path, floating_base=True)
        pin.loadReferenceConfigurations(robot.model, srdf, False)
        q = np.array(robot.model.referenceConfigurations["half_sitting"])
        scheme = whole_body(robot, srdf, soles, hand, head, q, TARGETS["reachable"],
                            max_joint_step=0.05)
        scheme.timer = hqp.StepTimer()  # the Python holding's projections (hqp.holding)
        iterations = []
        project = type(scheme).solve_projection

        def counted(s, problem, start=None, warm=warm, seen=iterations, project=project):
            result = project(s, problem, start if warm else None)
            seen.append(sum(lv.iterations for lv in result.levels)
                        + result.extras["regularization"].iterations)
            return result
        steps = []
        with monkeypatch.context() as patch:
            patch.setattr(type(scheme), "solve_projection", counted)
            # the cascade's path, whose warm starts this pins (the direct solve has none)
            patch.setattr(hqp.holding, "_direct", lambda proj: None)
            for _ in range(8):
                result = scheme.step(q)
                steps.append((result.dq.copy(), result.status))
                q = robot.integrate(q, result.dq)
        runs.append((steps, iterations))
    (warm_steps, warm_its), (cold_steps, cold_its) = runs
    assert len(warm_its) == len(cold_its) > 8
    gaps = [float(np.abs(a - b).max()) for (a, _), (b, _) in zip(warm_steps, cold_steps,
                                                                 strict=True)]
    assert max(gaps) <= 1e-9, gaps
    assert [s for _, s in warm_steps] == [s for _, s in cold_steps]
    assert sum(warm_its) < sum(cold_its), (sum(warm_its), sum(cold_its))
