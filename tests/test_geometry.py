"""Tests of hqp.human.geometry: SO(3) maps, distances, geodesics and time laws."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from hqp.errors import HqpError, InvalidInputError, NonFiniteError, ShapeError
from hqp.human import geometry as geo


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20120611)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return Rotation.random(random_state=rng).as_matrix()


def random_axis(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def brute_force_distance(R: np.ndarray, R0: np.ndarray, R1: np.ndarray) -> float:
    """Minimum over s of angle(R(s), R): 2001 samples, then a bounded 1-D refinement."""
    s = np.linspace(0.0, 1.0, 2001)
    path = Rotation.from_matrix(geo.geodesic(R0, R1, s))
    angles = (path.inv() * Rotation.from_matrix(R)).magnitude()
    i = int(np.argmin(angles))
    lo, hi = s[max(i - 1, 0)], s[min(i + 1, s.size - 1)]
    res = minimize_scalar(
        lambda t: geo.rotation_angle(geo.geodesic(R0, R1, t), R),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-12},
    )
    return float(min(angles[i], res.fun))


# ---------------------------------------------------------------- exp / log
def test_log_inverts_exp(rng):
    """log3(exp3(ω)) = ω for rotation vectors with ‖ω‖ < π."""
    for _ in range(50):
        omega = random_axis(rng) * rng.uniform(0.0, np.pi - 1e-3)
        np.testing.assert_allclose(geo.log3(geo.exp3(omega)), omega, atol=1e-12)


def test_exp_inverts_log(rng):
    """exp3(log3(R)) = R for random rotations."""
    for _ in range(50):
        R = random_rotation(rng)
        np.testing.assert_allclose(geo.exp3(geo.log3(R)), R, atol=1e-12)


# ---------------------------------------------------------------- distances
def test_rotation_angle_is_symmetric(rng):
    """rotation_angle(R0, R1) = rotation_angle(R1, R0)."""
    for _ in range(20):
        R0, R1 = random_rotation(rng), random_rotation(rng)
        assert geo.rotation_angle(R0, R1) == pytest.approx(geo.rotation_angle(R1, R0), abs=1e-12)


def test_rotation_angle_of_known_axis_angle(rng):
    """R1 = R0·exp(θu) is at angle θ from R0, whatever R0 and u."""
    for theta in (0.0, 1e-7, 0.3, 1.0, 2.5, np.pi - 1e-6):
        R0 = random_rotation(rng)
        R1 = R0 @ geo.exp3(theta * random_axis(rng))
        assert geo.rotation_angle(R0, R1) == pytest.approx(theta, abs=1e-9)


def test_frobenius_and_nuclear_are_multiples_of_angle(rng):
    """‖log(R0ᵀR1)‖_F = √2·θ and the nuclear norm = 2·θ, computed from the matrix."""
    for _ in range(20):
        R0, R1 = random_rotation(rng), random_rotation(rng)
        theta = geo.rotation_distance(R0, R1, "angle")
        assert theta == pytest.approx(geo.rotation_angle(R0, R1), abs=1e-14)
        assert geo.rotation_distance(R0, R1, "frobenius") == pytest.approx(np.sqrt(2) * theta)
        assert geo.rotation_distance(R0, R1, "nuclear") == pytest.approx(2 * theta)


# ------------------------------------------------------------------ geodesic
def test_geodesic_hits_its_end_points(rng):
    """geodesic(R0, R1, 0) = R0 and geodesic(R0, R1, 1) = R1, scalar and array s."""
    R0, R1 = random_rotation(rng), random_rotation(rng)
    np.testing.assert_allclose(geo.geodesic(R0, R1, 0.0), R0, atol=1e-12)
    np.testing.assert_allclose(geo.geodesic(R0, R1, 1.0), R1, atol=1e-12)
    ends = geo.geodesic(R0, R1, np.array([0.0, 1.0]))
    assert ends.shape == (2, 3, 3)
    np.testing.assert_allclose(ends, np.stack([R0, R1]), atol=1e-12)


def test_geodesic_has_constant_speed(rng):
    """angle(R(s0), R(s1)) = |s1 − s0|·θ along the geodesic."""
    for _ in range(10):
        R0, R1 = random_rotation(rng), random_rotation(rng)
        theta = geo.rotation_angle(R0, R1)
        s0, s1 = rng.uniform(0.0, 1.0, size=2)
        got = geo.rotation_angle(geo.geodesic(R0, R1, s0), geo.geodesic(R0, R1, s1))
        assert got == pytest.approx(abs(s1 - s0) * theta, abs=1e-10)


def test_straight_line_interpolates_linearly():
    """straight_line gives p0 + s(p1 − p0) with shape (3,) or (k, 3)."""
    p0, p1 = np.array([0.0, 0.25, 0.1]), np.array([-0.25, 0.3, 0.1])
    np.testing.assert_allclose(geo.straight_line(p0, p1, 0.5), 0.5 * (p0 + p1))
    pts = geo.straight_line(p0, p1, np.linspace(0, 1, 5))
    assert pts.shape == (5, 3)
    np.testing.assert_allclose(pts[[0, -1]], np.stack([p0, p1]))


# ------------------------------------------------------- distance to the arc
def test_distance_to_geodesic_matches_brute_force(rng):
    """The closed form equals dense sampling + refinement on 60 random triples."""
    errors = []
    for i in range(60):
        R0, R1 = random_rotation(rng), random_rotation(rng)
        if i % 2:  # half near the arc, to exercise the interior branch
            R = geo.geodesic(R0, R1, rng.uniform()) @ geo.exp3(0.3 * rng.normal(size=3))
        else:
            R = random_rotation(rng)
        errors.append(abs(geo.distance_to_geodesic(R, R0, R1) - brute_force_distance(R, R0, R1)))
    assert max(errors) < 1e-6


def test_distance_to_geodesic_is_zero_on_the_arc(rng):
    """Points R(s) of the geodesic are at distance 0 from it."""
    R0, R1 = random_rotation(rng), random_rotation(rng)
    path = geo.geodesic(R0, R1, np.linspace(0.0, 1.0, 101))
    np.testing.assert_allclose(geo.distance_to_geodesic(path, R0, R1), 0.0, atol=1e-10)


@pytest.mark.parametrize("beyond_end", [False, True])
def test_distance_beyond_the_arc_is_to_the_nearer_end(rng, beyond_end):
    """On the geodesic's extension past an end, the distance is the angle to that end."""
    for _ in range(10):
        R0 = random_rotation(rng)
        u, theta = random_axis(rng), rng.uniform(0.2, 1.5)
        R1 = R0 @ geo.exp3(theta * u)
        t = rng.uniform(0.05, 0.5)  # t·θ < (π − θ)/2 keeps the near end nearer
        R = R1 @ geo.exp3(t * theta * u) if beyond_end else R0 @ geo.exp3(-t * theta * u)
        assert geo.distance_to_geodesic(R, R0, R1) == pytest.approx(t * theta, abs=1e-10)


def test_distance_to_degenerate_arc_is_angle_to_its_point(rng):
    """When R0 == R1 the distance is the angle from R to R0."""
    R0 = random_rotation(rng)
    for _ in range(10):
        R = random_rotation(rng)
        assert geo.distance_to_geodesic(R, R0, R0) == pytest.approx(
            geo.rotation_angle(R, R0), abs=1e-10
        )


def test_distance_ignores_quaternion_sign(rng):
    """The distance does not depend on the sheet of the double cover (R0 vs q0, −q0)."""
    R0, R1 = random_rotation(rng), random_rotation(rng)
    R = geo.geodesic(R0, R1, 0.4) @ geo.exp3(np.array([0.0, 0.2, 0.0]))
    q = geo.quaternion_from_matrix(np.stack([R, R0, R1]))
    d = geo._arc_distance(q[:1], q[1], q[2])[0]
    for s0 in (1, -1):
        for s1 in (1, -1):
            for s in (1, -1):
                flipped = geo._arc_distance(s * q[:1], s0 * q[1], s1 * q[2])[0]
                assert flipped == pytest.approx(d, abs=1e-12)


def test_distance_of_a_stack_is_elementwise(rng):
    """A (k, 3, 3) stack gives the k single distances, in the chosen metric."""
    R0, R1 = random_rotation(rng), random_rotation(rng)
    stack = Rotation.random(7, random_state=rng).as_matrix()
    single = [geo.distance_to_geodesic(R, R0, R1) for R in stack]
    np.testing.assert_allclose(geo.distance_to_geodesic(stack, R0, R1), single, atol=1e-14)
    np.testing.assert_allclose(
        geo.distance_to_geodesic(stack, R0, R1, metric="frobenius"), np.sqrt(2) * np.array(single)
    )


# ------------------------------------------------------------------ time laws
def test_minimum_jerk_boundary_values():
    """s(0) = 0, s(1) = 1, and ds/dτ = 0 at both ends."""
    assert geo.minimum_jerk(0.0) == 0.0
    assert geo.minimum_jerk(1.0) == pytest.approx(1.0, abs=1e-15)
    assert geo.minimum_jerk_rate(0.0) == 0.0
    assert geo.minimum_jerk_rate(1.0) == 0.0


def test_minimum_jerk_peak_rate_is_1_875_at_half_time():
    """The rate peaks at τ = 0.5 with value 1.875."""
    tau = np.linspace(0.0, 1.0, 10001)
    rate = geo.minimum_jerk_rate(tau)
    assert tau[np.argmax(rate)] == pytest.approx(0.5)
    assert geo.minimum_jerk_rate(0.5) == pytest.approx(1.875, abs=1e-15)


def test_minimum_jerk_rate_is_the_derivative():
    """minimum_jerk_rate matches a central difference of minimum_jerk."""
    tau, h = np.linspace(0.01, 0.99, 50), 1e-6
    numeric = (geo.minimum_jerk(tau + h) - geo.minimum_jerk(tau - h)) / (2 * h)
    np.testing.assert_allclose(geo.minimum_jerk_rate(tau), numeric, atol=1e-8)


def test_time_laws_clip_tau():
    """τ outside [0, 1] is clipped, for arrays and scalars."""
    np.testing.assert_array_equal(geo.minimum_jerk(np.array([-1.0, 2.0])), [0.0, 1.0])
    np.testing.assert_array_equal(geo.minimum_jerk_rate(np.array([-1.0, 2.0])), [0.0, 0.0])
    assert geo.linear(1.5) == 1.0
    assert isinstance(geo.linear(0.5), float)


def test_time_law_lookup_by_name():
    """time_law returns the named function."""
    assert geo.time_law("minimum_jerk") is geo.minimum_jerk
    assert geo.time_law("linear") is geo.linear


def test_unknown_time_law_lists_the_names():
    """An unknown time-law name raises InvalidInputError naming the valid ones."""
    with pytest.raises(InvalidInputError, match="minimum_jerk.*linear"):
        geo.time_law("min_jerk")


# --------------------------------------------------------- angle sets, quats
def test_yaw_pitch_roll_round_trip(rng):
    """rotation_from_yaw_pitch_roll(yaw_pitch_roll(R)) = R for a stack."""
    stack = Rotation.random(20, random_state=rng).as_matrix()
    back = geo.rotation_from_yaw_pitch_roll(geo.yaw_pitch_roll(stack))
    np.testing.assert_allclose(back, stack, atol=1e-12)


def test_yaw_pitch_roll_is_intrinsic_zyx():
    """rotation_from_yaw_pitch_roll((ψ, θ, φ)) = Rz(ψ)·Ry(θ)·Rx(φ)."""
    yaw, pitch, roll = 0.7, -0.4, 0.2
    expected = (
        geo.exp3(np.array([0.0, 0.0, yaw]))
        @ geo.exp3(np.array([0.0, pitch, 0.0]))
        @ geo.exp3(np.array([roll, 0.0, 0.0]))
    )
    np.testing.assert_allclose(geo.rotation_from_yaw_pitch_roll([yaw, pitch, roll]), expected)
    np.testing.assert_allclose(geo.yaw_pitch_roll(expected), [yaw, pitch, roll])


def test_quaternion_order_is_xyzw():
    """A rotation by α about z has quaternion (0, 0, sin α/2, cos α/2)."""
    alpha = 0.8
    q = geo.quaternion_from_matrix(geo.exp3(np.array([0.0, 0.0, alpha])))
    np.testing.assert_allclose(q, [0.0, 0.0, np.sin(alpha / 2), np.cos(alpha / 2)], atol=1e-15)


def test_quaternion_round_trip_with_nonnegative_w(rng):
    """matrix_from_quaternion inverts quaternion_from_matrix, and w >= 0."""
    stack = Rotation.random(20, random_state=rng).as_matrix()
    q = geo.quaternion_from_matrix(stack)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(geo.matrix_from_quaternion(q), stack, atol=1e-12)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda: geo.log3(np.eye(2)), ShapeError),
        (lambda: geo.exp3(np.zeros(4)), ShapeError),
        (lambda: geo.rotation_angle(np.eye(3), np.zeros((2, 3, 3))), ShapeError),
        (lambda: geo.exp3([np.nan, 0.0, 0.0]), NonFiniteError),
        (lambda: geo.log3(np.full((3, 3), np.inf)), NonFiniteError),
        (lambda: geo.log3(np.eye(3) * 1.01), InvalidInputError),
        (lambda: geo.log3(np.diag([1.0, 1.0, -1.0])), InvalidInputError),
        (lambda: geo.rotation_distance(np.eye(3), np.eye(3), "spectral"), InvalidInputError),
        (lambda: geo.geodesic(np.eye(3), np.eye(3), 1.5), InvalidInputError),
        (lambda: geo.straight_line(np.zeros(3), np.ones(2), 0.5), ShapeError),
        (lambda: geo.minimum_jerk(np.nan), NonFiniteError),
        (lambda: geo.matrix_from_quaternion([0.0, 0.0, 0.0, 2.0]), InvalidInputError),
        (lambda: geo.exp3("abc"), InvalidInputError),
    ],
)
def test_bad_inputs_raise_the_right_error(call, error):
    """Malformed inputs raise the matching HqpError subclass."""
    with pytest.raises(error) as info:
        call()
    assert isinstance(info.value, HqpError)


def test_non_orthonormal_message_says_how_far_and_how_to_fix():
    """The error for a non-rotation reports the orthonormality error and a fix."""
    stack = np.stack([np.eye(3), np.eye(3) + 1e-3])
    with pytest.raises(InvalidInputError, match=r"R\[1\].*RᵀR - I.*re-orthonormalise"):
        geo.distance_to_geodesic(stack, np.eye(3), np.eye(3))


def test_nearly_orthonormal_matrix_is_accepted():
    """A matrix off by less than 1e-6 passes validation."""
    R = geo.exp3(np.array([0.1, 0.2, 0.3])) + 1e-8
    assert geo.rotation_angle(R, R) == pytest.approx(0.0, abs=1e-7)
