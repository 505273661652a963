"""Tests of hqp.human.metrics on hand-built paths and Jacobians with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hqp.errors import BoundsError, HqpError, InvalidInputError, ShapeError
from hqp.human import geometry as geo
from hqp.human import metrics


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(8)


def rz(angle: float) -> np.ndarray:
    return geo.exp3(np.array([0.0, 0.0, angle]))


def rx(angle: float) -> np.ndarray:
    return geo.exp3(np.array([angle, 0.0, 0.0]))


def yaw_with_roll_bump(yaw_end: float, beta: float, k: int = 201) -> np.ndarray:
    """R(s) = Rz(s·Φ)·Rx(β·sin(πs)) for k samples of s in [0, 1] (k odd keeps s = 0.5)."""
    s = np.linspace(0.0, 1.0, k)
    return np.stack([rz(si * yaw_end) @ rx(beta * np.sin(np.pi * si)) for si in s])


# ------------------------------------------------------------ linearity index
def test_li_of_a_straight_path_is_zero():
    """Points on the chord, unevenly spaced, give LI = 0."""
    s = np.array([0.0, 0.05, 0.3, 0.31, 0.9, 1.0])
    path = geo.straight_line([0.0, 0.25, 0.0], [-0.25, 0.3, 0.1], s)
    assert metrics.linearity_index(path) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("phi", [0.2, 1.0, 2.0])
def test_li_of_a_circular_arc_is_sagitta_over_chord(phi):
    """An arc of radius r and angle φ has LI = r(1 − cos(φ/2)) / (2r·sin(φ/2))."""
    r = 0.4
    t = np.linspace(-phi / 2, phi / 2, 101)  # odd: the midpoint is sampled
    path = np.column_stack([r * np.cos(t), r * np.sin(t), np.full_like(t, 0.7)])
    expected = r * (1 - math.cos(phi / 2)) / (2 * r * math.sin(phi / 2))
    assert metrics.linearity_index(path) == pytest.approx(expected, rel=1e-12)


def test_li_segment_and_line_differ_when_the_path_overshoots():
    """Overshooting the end point counts only in the "segment" reference."""
    path = np.array([[0.0, 0.0, 0.0], [1.5, 0.1, 0.0], [1.0, 0.0, 0.0]])
    assert metrics.linearity_index(path, reference="line") == pytest.approx(0.1)
    assert metrics.linearity_index(path, reference="segment") == pytest.approx(math.hypot(0.5, 0.1))


def test_li_uses_given_end_points():
    """Explicit start and end replace path[0] and path[-1]."""
    path = np.array([[0.0, 0.1, 0.0], [0.5, 0.2, 0.0], [1.0, 0.1, 0.0]])
    li = metrics.linearity_index(path, start=[0.0, 0.0, 0.0], end=[2.0, 0.0, 0.0])
    assert li == pytest.approx(0.2 / 2.0)


def test_li_is_nan_for_a_closed_path():
    """A path that ends where it started has an undefined LI (NaN)."""
    path = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 0.0], [0.0, 0.0, 0.0]])
    assert math.isnan(metrics.linearity_index(path))
    assert metrics.max_position_deviation(path) == pytest.approx(math.hypot(0.1, 0.1))


# ------------------------------------------------------------ deviation index
def test_di_of_a_sampled_geodesic_is_zero(rng):
    """Samples of the geodesic between two orientations give DI = 0."""
    R0, R1 = (Rotation.random(2, random_state=rng).as_matrix())
    path = geo.geodesic(R0, R1, geo.minimum_jerk(np.linspace(0, 1, 50)))
    assert metrics.deviation_index(path) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("yaw_end", "beta"), [(np.pi / 4, 0.05), (3 * np.pi / 4, 0.3)])
def test_di_of_a_roll_bump_on_a_yaw_geodesic(yaw_end, beta):
    """Yaw 0 → Φ with a roll bump β·sin(πs) about the moving x axis has DI = β/Φ.

    The geodesic from I to Rz(Φ) is {Rz(t), t in [0, Φ]}. For R(s) = Rz(sΦ)Rx(γ),
    Rz(t)ᵀR(s) = Rz(δ)Rx(γ) with δ = sΦ − t, whose quaternion has scalar part
    cos(δ/2)cos(γ/2), so its angle is 2·arccos|cos(δ/2)cos(γ/2)|, smallest (= |γ|)
    at δ = 0, i.e. t = sΦ, which lies on the arc. Hence dr_max = max|β sin(πs)| = β
    (at s = 0.5, sampled), DT = Φ, and DI = β/Φ.
    """
    path = yaw_with_roll_bump(yaw_end, beta)
    assert metrics.max_orientation_deviation(path) == pytest.approx(beta, rel=1e-12)
    assert metrics.deviation_index(path) == pytest.approx(beta / yaw_end, rel=1e-12)


def test_di_does_not_depend_on_the_metric():
    """DI is the same for "angle", "frobenius" and "nuclear" (the factor cancels)."""
    path = yaw_with_roll_bump(1.0, 0.2)
    di = metrics.deviation_index(path, metric="angle")
    assert metrics.deviation_index(path, metric="frobenius") == pytest.approx(di, rel=1e-12)
    assert metrics.deviation_index(path, metric="nuclear") == pytest.approx(di, rel=1e-12)


def test_di_is_nan_for_equal_end_orientations():
    """A path returning to its start orientation has an undefined DI (NaN)."""
    path = np.stack([rz(0.0), rz(0.3) @ rx(0.1), rz(0.0)])
    assert math.isnan(metrics.deviation_index(path))
    assert metrics.max_orientation_deviation(path) == pytest.approx(
        geo.rotation_angle(np.eye(3), path[1])
    )


def test_path_deviation_gathers_li_di_and_their_parts():
    """path_deviation reports LI, DI and the absolute distances consistently."""
    rotations = yaw_with_roll_bump(0.8, 0.1, k=11)
    positions = geo.straight_line([0, 0, 0], [0.3, 0, 0], np.linspace(0, 1, 11))
    positions[5, 1] = 0.012
    dev = metrics.path_deviation(positions, rotations)
    assert (dev.d_max, dev.length) == pytest.approx((0.012, 0.3))
    assert (dev.dr_max, dev.angle) == pytest.approx((0.1, 0.8))
    assert (dev.li, dev.di) == pytest.approx((0.04, 0.125))


# ------------------------------------------------------------ singular values
def test_singular_values_without_metric_match_numpy(rng):
    """With W = None or W = I, the singular values are numpy's, descending."""
    J = rng.normal(size=(6, 9))
    expected = np.linalg.svd(J, compute_uv=False)
    np.testing.assert_allclose(metrics.singular_values(J), expected, rtol=1e-12)
    np.testing.assert_allclose(metrics.singular_values(J, np.eye(9)), expected, rtol=1e-12)


def test_singular_values_with_diagonal_metric(rng):
    """With W diagonal, they are the singular values of J·W^(-1/2)."""
    J, w = rng.normal(size=(3, 7)), rng.uniform(0.1, 5.0, size=7)
    expected = np.linalg.svd(J / np.sqrt(w), compute_uv=False)
    np.testing.assert_allclose(metrics.singular_values(J, np.diag(w)), expected, rtol=1e-12)


def test_singular_values_with_full_metric(rng):
    """With W full SPD, they are the singular values of J·W^(-1/2) (eigh square root)."""
    J, A = rng.normal(size=(4, 6)), rng.normal(size=(6, 6))
    W = A @ A.T + 0.5 * np.eye(6)
    evals, evecs = np.linalg.eigh(W)
    inv_sqrt = evecs @ np.diag(evals**-0.5) @ evecs.T
    expected = np.linalg.svd(J @ inv_sqrt, compute_uv=False)
    np.testing.assert_allclose(metrics.singular_values(J, W), expected, rtol=1e-10)


def test_manipulability_is_sqrt_det(rng):
    """manipulability(J, W) = sqrt(det(J W⁻¹ Jᵀ)), with and without W."""
    J, w = rng.normal(size=(3, 7)), rng.uniform(0.1, 5.0, size=7)
    assert metrics.manipulability(J) == pytest.approx(math.sqrt(np.linalg.det(J @ J.T)))
    expected = math.sqrt(np.linalg.det(J @ np.diag(1 / w) @ J.T))
    assert metrics.manipulability(J, np.diag(w)) == pytest.approx(expected)


def test_manipulability_is_zero_with_more_rows_than_columns(rng):
    """For m > n, J Jᵀ is singular and the manipulability is 0."""
    assert metrics.manipulability(rng.normal(size=(6, 4))) == 0.0


def test_singular_value_summary_ignores_nan_rows():
    """Mean, min and max per index skip NaN rows; an all-NaN index gives NaN."""
    series = np.array([[3.0, 1.0, np.nan], [np.nan, np.nan, np.nan], [1.0, 0.5, np.nan]])
    summary = metrics.singular_value_summary(series)
    np.testing.assert_allclose(summary["mean"], [2.0, 0.75, np.nan])
    np.testing.assert_allclose(summary["min"], [1.0, 0.5, np.nan])
    np.testing.assert_allclose(summary["max"], [3.0, 1.0, np.nan])


# --------------------------------------------------------------- joint limits
def test_joint_limit_violations_counts_a_hand_built_series():
    """Count, steps, worst excess and its joint match a hand count; tol absorbs round-off."""
    lower, upper = np.array([-1.0, -1.0, -np.inf]), np.array([1.0, 1.0, 2.0])
    q = np.array([
        [0.0, 0.0, 0.0],
        [1.5, 0.0, 0.0],  # joint 0 over by 0.5
        [1.5, -1.2, 3.0],  # joints 0, 1, 2 over by 0.5, 0.2, 1.0
        [1.0 + 1e-12, 0.0, -100.0],  # within tol; joint 2 has no lower limit
    ])
    v = metrics.joint_limit_violations(q, lower, upper)
    assert (v.count, v.steps, v.worst_joint) == (4, 2, 2)
    assert v.worst == pytest.approx(1.0)


def test_joint_limit_violations_none():
    """A series inside its limits reports nothing."""
    v = metrics.joint_limit_violations(np.zeros((5, 2)), [-1, -1], [1, 1])
    assert (v.count, v.steps, v.worst, v.worst_joint) == (0, 0, 0.0, None)


# --------------------------------------------------------------- onsets
def test_movement_onsets_at_three_percent_of_peak():
    """Onsets are the samples rising above 3 % of the peak, not one already moving at 0."""
    speed = np.array([0.9, 0.5, 0.0, 0.0, 0.01, 0.5, 1.0, 0.5, 0.01, 0.0, 0.2, 0.8, 0.1])
    assert metrics.movement_onsets(speed) == [5, 10]
    assert metrics.movement_onsets(np.zeros(4)) == []


# --------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda: metrics.linearity_index(np.zeros((4, 2))), ShapeError),
        (lambda: metrics.linearity_index(np.eye(3), reference="chord"), InvalidInputError),
        (lambda: metrics.deviation_index(np.eye(3)), ShapeError),
        (lambda: metrics.deviation_index(np.stack([np.eye(3)] * 2), metric="l2"),
         InvalidInputError),
        (lambda: metrics.singular_values(np.ones((2, 3)), -np.eye(3)), InvalidInputError),
        (lambda: metrics.singular_values(np.ones((2, 3)), np.triu(np.ones((3, 3)))),
         InvalidInputError),
        (lambda: metrics.singular_values(np.ones((2, 3)), np.eye(2)), ShapeError),
        (lambda: metrics.joint_limit_violations(np.zeros((2, 2)), [1, 0], [0, 1]), BoundsError),
        (lambda: metrics.movement_onsets([0.0, -1.0]), InvalidInputError),
        (lambda: metrics.singular_value_summary(np.ones(3)), ShapeError),
    ],
)
def test_bad_inputs_raise_the_right_error(call, error):
    """Malformed inputs raise the matching HqpError subclass."""
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, HqpError)
