"""The placo comparator scheme: the same stack in placo's KinematicsSolver (level 1 hard)."""

from __future__ import annotations

import numpy as np
import pytest

import hqp

pytest.importorskip("placo", reason='placo is not installed (pip install "hqp[bench]")')


def paper_tasks(robot, q, offset=(0.12, 0.1, 0.1)):
    """The paper's three tasks toward a reachable target: TCP, hand orientation, gaze."""
    palm = robot.frame_pose(q, "right_palm")
    target = palm.translation + np.asarray(offset)
    T = hqp.make_task("translation", "right_palm", target=target, gain=0.3)
    O = hqp.make_task("orientation", "right_hand",
                      target=palm.rotation @ hqp.geometry.exp3([0.0, 0.3, 0.2]), gain=0.3)
    G = hqp.make_task("gaze", "head", target=target, mode="axis", gain=0.3)
    return T, O, G


def errors(robot, tasks):
    return [float(np.linalg.norm(t.compute(robot).error)) for t in tasks]


def test_paper_tasks_hard_level_met_and_errors_decrease(manikin):
    """100 closed-loop steps: level 1 (hard) has residual ~0 each step; every error falls."""
    q = hqp.manikin_rest_configuration(manikin)
    tasks = paper_tasks(manikin, q)
    scheme = hqp.make_scheme("placo", manikin, [[t] for t in tasks])
    manikin.update(q)
    start = errors(manikin, tasks)
    history = []
    for _ in range(100):
        res = scheme.step(q)
        assert res.scheme == "placo" and np.all(np.isfinite(res.dq))
        assert res.levels[0].residual <= 1e-9
        assert [lv.status for lv in res.levels] == ["placo"] * 3
        q = manikin.integrate(q, res.dq)
        history.append(errors(manikin, tasks))
    history = np.array(history)
    assert np.all(np.diff(history[:, 0]) <= 1e-12)  # the hard translation never backs off
    assert np.all(history[-1] < 1e-3 * np.asarray(start))
    assert history[-1, 0] < 1e-8


def test_report_uses_hqp_jacobians_and_projected_singular_values(manikin):
    """The report measures residuals with hqp's Jacobians and σ of J_i in the null space above."""
    q = hqp.manikin_rest_configuration(manikin)
    tasks = paper_tasks(manikin, q)
    scheme = hqp.make_scheme("placo", manikin, [[t] for t in tasks])
    res = scheme.step(q)
    stack = hqp.make_scheme("stack", manikin, [[t] for t in tasks]).step(q)
    levels = res.problem.levels  # what the step solved
    for lv, rep, ref in zip(levels, res.levels, stack.levels, strict=True):
        assert rep.residual == pytest.approx(np.linalg.norm(lv.J @ res.dq - lv.dx), abs=1e-15)
        np.testing.assert_allclose(rep.singular_values, ref.singular_values, atol=1e-10)
        assert rep.rank == ref.rank and not rep.filtered
    assert [lv.dim for lv in res.levels] == [3, 3, 2]  # axis-align: placo's gaze has rank 2


def test_joints_are_mapped_by_name(manikin, rng):
    """A hard full posture at gain 1 gives δq = q* − q in hqp's joint order."""
    q = manikin.random_configuration(rng, margin=0.3)
    q_ref = manikin.random_configuration(rng, margin=0.3)
    posture = hqp.make_task("posture", target=q_ref)
    dq = hqp.make_scheme("placo", manikin, [[posture]]).step(q).dq
    np.testing.assert_allclose(dq, q_ref - q, atol=1e-9)


def test_joint_limits_hold_while_a_soft_target_pulls_beyond_them(manikin):
    """A soft hand target 2 m behind: joints stop at their limits (1e-9), never past them."""
    q = hqp.manikin_rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    G = hqp.make_task("gaze", "head", target=palm + [0.5, 0.0, 0.0], mode="axis", gain=0.5)
    T = hqp.make_task("translation", "right_palm", target=palm + [-2.0, -1.0, 0.5], gain=1.0)
    scheme = hqp.make_scheme("placo", manikin, [[G], [T]])
    reached = False
    for _ in range(60):
        res = scheme.step(q)
        q = manikin.integrate(q, res.dq)
        assert manikin.limit_violation(q).max() <= 1e-9
        reached |= bool(res.levels[0].active_bounds)
    assert reached  # some joints did end on their limits


def test_translation_offset_maps_to_the_frame_at_the_tcp(manikin):
    """right_hand plus the palm offset is the right_palm origin: it maps, others raise."""
    q = hqp.manikin_rest_configuration(manikin)
    offset = manikin.frame_pose(q, "right_hand").actInv(
        manikin.frame_pose(q, "right_palm")).translation
    T = hqp.make_task("translation", "right_hand", target=np.zeros(3), offset=offset)
    assert hqp.make_scheme("placo", manikin, [[T]])._tcp_frame(T) == "right_palm"
    bad = hqp.make_task("translation", "right_hand", target=np.zeros(3), offset=(0.01, 0, 0.02))
    with pytest.raises(hqp.UnsupportedTaskError, match="TCP offset"):
        hqp.make_scheme("placo", manikin, [[bad]])


def test_inequality_task_is_unsupported(manikin):
    """placo is handed no inequality task: half_space raises UnsupportedTaskError."""
    table = hqp.make_task("half_space", "right_palm", normal=(0, 0, 1), point=(0, 0, 0.5))
    reach = hqp.make_task("translation", "right_palm", target=[0.4, -0.2, 0.6])
    with pytest.raises(hqp.UnsupportedTaskError, match="hqp"):
        hqp.make_scheme("placo", manikin, [[reach], [table]])


def test_unknown_task_type_is_unsupported(manikin):
    """A task type placo has no equivalent for raises UnsupportedTaskError naming it."""

    class Height(hqp.Task):
        name = "frame_height"
        dim = 1

        def compute(self, robot):
            return hqp.TaskTerm(np.zeros(1), np.zeros((1, robot.nv)))

    with pytest.raises(hqp.UnsupportedTaskError, match="frame_height"):
        hqp.make_scheme("placo", manikin, [[Height()]])


def test_infeasible_hard_level_raises_no_solution_found(manikin):
    """A rank-deficient hard level (the same point twice, two targets) raises NoSolutionFound."""
    q = hqp.manikin_rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    a = hqp.make_task("translation", "right_palm", target=palm + [0.1, 0, 0])
    b = hqp.make_task("translation", "right_palm", target=palm + [0, 0.1, 0])
    scheme = hqp.make_scheme("placo", manikin, [[a, b]])
    with pytest.raises(hqp.NoSolutionFound) as info:
        scheme.step(q)
    assert info.value.level == 1 and info.value.backend == "placo"
    T, O, G = paper_tasks(manikin, q)  # a fresh placo scheme still works afterwards
    assert np.all(np.isfinite(hqp.make_scheme("placo", manikin, [[T], [O]]).step(q).dq))


def test_options_are_validated(manikin):
    """Bad weights, a metric or a null-space term are rejected with InvalidInputError."""
    q = hqp.manikin_rest_configuration(manikin)
    stack = [[t] for t in paper_tasks(manikin, q)]
    scheme = hqp.make_scheme("placo", manikin, stack, weights=[1.0, 0.5])
    assert scheme.level_weights == [1.0, 1.0, 0.5]
    assert hqp.make_scheme("placo", manikin, stack).level_weights == [1.0, 1.0, 1e-2]
    for kwargs in ({"weights": [1.0]}, {"weights": [1.0, -1.0]}, {"weight_ratio": 0.0},
                   {"W": "inertia"}, {"null_space": lambda robot, q: np.zeros(robot.nv)}):
        with pytest.raises(hqp.InvalidInputError):
            hqp.make_scheme("placo", manikin, stack, **kwargs)


@pytest.mark.parametrize("roll", [0.0, 0.25, -0.3])
def test_look_at_rotation_zeroes_every_gaze_row(manikin, roll):
    """The head orientation handed to placo in look_at mode makes all three gaze rows zero."""
    from hqp.schemes.placo_ import look_at_rotation

    rng = np.random.default_rng(7)
    gaze = hqp.make_task("gaze", "head", target=[0.5, -0.2, 0.1], roll=roll,
                         sight_axis=[1.0, 0.0, -0.5])
    gaze.bind(manikin)
    for _ in range(5):
        manikin.update(manikin.random_configuration(rng, margin=0.1))
        eye = manikin.frame_placement(gaze.frame_id).translation
        R = look_at_rotation(gaze, eye)
        n = R.T @ (gaze.target - eye)
        n /= np.linalg.norm(n)
        rows = [gaze.lateral_axis @ n, gaze.up_axis @ n, (R @ gaze.lateral_axis)[2] - roll]
        np.testing.assert_allclose(rows, 0.0, atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
