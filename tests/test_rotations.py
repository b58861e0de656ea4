"""Property tests for the rotation conversions, checked against scipy and against each other."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from kinema import rotations as rot

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
angles3 = arrays(np.float64, (5, 3), elements=st.floats(-720, 720, allow_nan=False))
unit_quats = arrays(np.float64, (6, 4), elements=st.floats(-1, 1, allow_nan=False)).filter(
    lambda q: np.all(np.linalg.norm(q, axis=-1) > 0.1)
)


def is_rotation(m):
    return np.allclose(m @ np.swapaxes(m, -1, -2), np.eye(3), atol=1e-9) and np.allclose(np.linalg.det(m), 1)


@pytest.mark.parametrize("order", ORDERS)
@given(angles=angles3)
def test_euler_to_matrix_matches_scipy_intrinsic(order, angles):
    ours = rot.matrix_from_euler(angles, order, degrees=True)
    theirs = Rotation.from_euler(order, angles, degrees=True).as_matrix()
    np.testing.assert_allclose(ours, theirs, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_order_means_channels_applied_in_listed_order(order):
    angles = np.array([30.0, -50.0, 70.0])
    expected = np.eye(3)
    for axis, a in zip(order, angles):
        expected = expected @ rot.matrix_from_euler([a], axis, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_euler(angles, order, degrees=True), expected, atol=1e-12)
    # a single axis rotation is the textbook one
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    np.testing.assert_allclose(rot.matrix_from_euler([30.0], "Z", degrees=True), [[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.mark.parametrize("order", ORDERS)
@given(angles=angles3)
def test_euler_round_trip_gives_same_rotation(order, angles):
    m = rot.matrix_from_euler(angles, order, degrees=True)
    back = rot.euler_from_matrix(m, order, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_euler(back, order, degrees=True), m, atol=1e-9)


@pytest.mark.parametrize("order", ["X", "ZX", "YZ"])
def test_fewer_axes_round_trip(order):
    angles = np.random.default_rng(1).uniform(-80, 80, (20, len(order)))
    m = rot.matrix_from_euler(angles, order, degrees=True)
    np.testing.assert_allclose(rot.euler_from_matrix(m, order, degrees=True), angles, atol=1e-9)


@given(q=unit_quats)
def test_quaternion_matrix_round_trip(q):
    q = rot.quat_normalize(q)
    m = rot.matrix_from_quat(q)
    assert is_rotation(m)
    back = rot.quat_from_matrix(m)
    # q and -q are the same rotation
    assert np.allclose(np.abs(np.sum(back * q, axis=-1)), 1, atol=1e-9)
    np.testing.assert_allclose(m, Rotation.from_quat(np.roll(q, -1, axis=-1)).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
@given(angles=angles3)
def test_quat_from_euler_agrees_with_matrix(order, angles):
    q = rot.quat_from_euler(angles, order, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_quat(q), rot.matrix_from_euler(angles, order, degrees=True), atol=1e-12)


@given(q=unit_quats, v=arrays(np.float64, (6, 3), elements=st.floats(-10, 10, allow_nan=False)))
def test_quat_mul_and_rotate(q, v):
    q = rot.quat_normalize(q)
    p = rot.quat_normalize(np.roll(q, 1, axis=0))
    np.testing.assert_allclose(
        rot.matrix_from_quat(rot.quat_mul(q, p)), rot.matrix_from_quat(q) @ rot.matrix_from_quat(p), atol=1e-12
    )
    np.testing.assert_allclose(rot.quat_rotate(q, v), (rot.matrix_from_quat(q) @ v[..., None])[..., 0], atol=1e-9)
    np.testing.assert_allclose(rot.quat_mul(q, rot.quat_inv(q)), np.tile([1.0, 0, 0, 0], (6, 1)), atol=1e-12)


@given(v=arrays(np.float64, (6, 3), elements=st.floats(-3, 3, allow_nan=False)))
def test_axis_angle_round_trip(v):
    m = rot.matrix_from_axis_angle(v)
    np.testing.assert_allclose(m, Rotation.from_rotvec(v).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(rot.matrix_from_axis_angle(rot.axis_angle_from_matrix(m)), m, atol=1e-9)


@given(q=unit_quats)
def test_sixd_round_trip(q):
    m = rot.matrix_from_quat(q)
    six = rot.sixd_from_matrix(m)
    assert six.shape == (6, 6)
    np.testing.assert_allclose(rot.matrix_from_sixd(six), m, atol=1e-12)


@given(q=unit_quats, t=st.floats(0, 1))
def test_slerp_matches_scipy_and_endpoints(q, t):
    from scipy.spatial.transform import Slerp

    a, b = rot.quat_normalize(q[:3]), rot.quat_normalize(q[3:])
    np.testing.assert_allclose(np.abs(np.sum(rot.slerp(a, b, 0.0) * a, -1)), 1, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(rot.slerp(a, b, 1.0) * b, -1)), 1, atol=1e-9)
    for k in range(3):
        if abs(np.dot(a[k], b[k])) < 1e-6:  # half a turn apart: both ways round are shortest
            continue
        pair = Rotation.from_quat(np.roll(np.stack([a[k], b[k]]), -1, axis=-1))
        expected = Slerp([0, 1], pair)([t]).as_matrix()[0]
        np.testing.assert_allclose(rot.matrix_from_quat(rot.slerp(a[k], b[k], t)), expected, atol=1e-7)


def test_quat_unroll_removes_sign_flips():
    rng = np.random.default_rng(0)
    angles = np.cumsum(rng.normal(0, 3, (200, 3)), axis=0)
    q = rot.quat_from_euler(angles, "ZYX", degrees=True)
    flipped = q * rng.choice([-1.0, 1.0], size=(200, 1))
    unrolled = rot.quat_unroll(flipped)
    assert np.all(np.sum(unrolled[1:] * unrolled[:-1], axis=-1) > 0)
    np.testing.assert_allclose(np.abs(unrolled), np.abs(q))


@pytest.mark.parametrize("order", ORDERS)
def test_euler_unroll_is_continuous_and_same_rotation(order):
    # a smooth rotation whose middle angle passes beyond 90 degrees: scipy's canonical
    # decomposition jumps by 180/360 degrees there, the unrolled curve must not.
    t = np.linspace(0, 1, 400)
    angles = np.stack([200 * t - 40, 160 * np.sin(3 * t), 500 * t], axis=-1)
    m = rot.matrix_from_euler(angles, order, degrees=True)
    raw = rot.euler_from_matrix(m, order, degrees=True)
    assert np.abs(np.diff(raw, axis=0)).max() > 90  # the problem exists
    unrolled = rot.euler_unroll(raw, order, degrees=True)
    assert np.abs(np.diff(unrolled, axis=0)).max() < 15
    np.testing.assert_allclose(rot.matrix_from_euler(unrolled, order, degrees=True), m, atol=1e-9)


def test_shapes_broadcast_over_leading_axes():
    angles = np.zeros((2, 3, 4, 3))
    assert rot.matrix_from_euler(angles, "XYZ").shape == (2, 3, 4, 3, 3)
    assert rot.quat_from_euler(angles, "XYZ").shape == (2, 3, 4, 4)
    assert rot.euler_from_matrix(np.broadcast_to(np.eye(3), (2, 3, 3, 3)), "ZXY").shape == (2, 3, 3)
    assert rot.quat_from_matrix(np.zeros((0, 3, 3))).shape == (0, 4)


def test_bad_order_is_a_clear_error():
    with pytest.raises(ValueError, match="Euler order"):
        rot.matrix_from_euler([1, 2, 3], "XYW")
    with pytest.raises(ValueError, match="angles must end"):
        rot.matrix_from_euler([1, 2], "XYZ")


@pytest.mark.parametrize("order", ORDERS)
def test_euler_from_matrix_matches_scipy_and_handles_gimbal_lock(order):
    rng = np.random.default_rng(3)
    angles = rng.uniform([-180, -90, -180], [180, 90, 180], (500, 3))
    angles[:20, 1] = 90.0  # gimbal lock
    angles[20:40, 1] = -90.0
    angles[40:60, 1] = 90.0 - 1e-7  # next to it
    m = rot.matrix_from_euler(angles, order, degrees=True)
    ours = rot.euler_from_matrix(m, order, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_euler(ours, order, degrees=True), m, atol=1e-9)
    assert np.all(np.abs(ours[:, 1]) <= 90) and np.all(np.abs(ours[:, [0, 2]]) <= 180)
    free = slice(60, None)
    theirs = Rotation.from_matrix(m[free]).as_euler(order, degrees=True)
    np.testing.assert_allclose(ours[free], theirs, atol=1e-7)


@pytest.mark.parametrize("order", ["ZXZ", "XYX", "YZY", "ZYZ", "XZX", "YXY", "zxz", "xyx"])
def test_proper_euler_orders_match_scipy_and_round_trip(order):
    rng = np.random.default_rng(5)
    angles = rng.uniform([-180, 0, -180], [180, 180, 180], (300, 3))
    angles[:10, 1] = 0.0  # gimbal lock, both ways
    angles[10:20, 1] = 180.0
    m = Rotation.from_euler(order, angles, degrees=True).as_matrix()
    ours = rot.euler_from_matrix(m, order, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_euler(ours, order, degrees=True), m, atol=1e-9)
    free = slice(20, None)  # away from gimbal lock the angles are unique: scipy's
    theirs = Rotation.from_matrix(m[free]).as_euler(order, degrees=True)
    np.testing.assert_allclose(ours[free], theirs, atol=1e-7)
    assert np.all((ours[:, 1] >= 0) & (ours[:, 1] <= 180))


@pytest.mark.parametrize("order", [o.lower() for o in ORDERS])
@given(angles=angles3)
def test_lower_case_orders_are_extrinsic_as_in_scipy(order, angles):
    theirs = Rotation.from_euler(order, angles, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_euler(angles, order, degrees=True), theirs.as_matrix(), atol=1e-12)
    q = rot.quat_from_euler(angles, order, degrees=True)
    np.testing.assert_allclose(rot.matrix_from_quat(q), theirs.as_matrix(), atol=1e-12)
    back = rot.euler_from_matrix(theirs.as_matrix(), order, degrees=True)
    again = Rotation.from_euler(order, back, degrees=True).as_matrix()
    np.testing.assert_allclose(again, theirs.as_matrix(), atol=1e-9)
    # and the same rotation as the reversed intrinsic order with reversed angles
    np.testing.assert_allclose(
        rot.matrix_from_euler(angles, order, degrees=True),
        rot.matrix_from_euler(angles[:, ::-1], order[::-1].upper(), degrees=True),
        atol=1e-12,
    )


def test_extrinsic_unroll_keeps_the_rotations():
    t = np.linspace(0, 1, 200)
    angles = np.stack([400 * t - 200, 150 * np.sin(3 * t), 720 * t], axis=-1)
    wrapped = rot.euler_from_matrix(rot.matrix_from_euler(angles, "zxy", degrees=True), "zxy", degrees=True)
    smooth = rot.euler_unroll(wrapped, "zxy", degrees=True)
    assert np.abs(np.diff(smooth, axis=0)).max() < 10
    want = rot.matrix_from_euler(angles, "zxy", degrees=True)
    np.testing.assert_allclose(rot.matrix_from_euler(smooth, "zxy", degrees=True), want, atol=1e-9)


def test_mixed_case_orders_are_refused():
    with pytest.raises(ValueError, match="intrinsic.*extrinsic"):
        rot.matrix_from_euler([1, 2, 3], "Xyz")


def test_angular_velocity_in_either_frame_against_scipy():
    """World: q1 = exp(w dt) q0; body: q1 = q0 exp(w dt), composed by scipy's Rotation."""
    rng = np.random.default_rng(3)
    q0 = Rotation.random(50, random_state=4)
    w = rng.normal(size=(50, 3))
    dt = 0.1
    world = Rotation.from_rotvec(w * dt) * q0
    body = q0 * Rotation.from_rotvec(w * dt)
    wxyz = lambda r: np.roll(r.as_quat(), 1, axis=-1)  # noqa: E731
    assert np.allclose(rot.angular_velocity(wxyz(q0), wxyz(world), dt), w, atol=1e-9)
    assert np.allclose(rot.angular_velocity(wxyz(q0), wxyz(body), dt, body=True), w, atol=1e-9)


@pytest.mark.parametrize("body", [False, True], ids=["world", "body"])
@pytest.mark.parametrize("angle", [1e-7, 1e-4, 0.5, 2.5])
def test_rotation_vector_rate_is_the_derivative_of_the_rotation_vector(body, angle):
    """Finite differences of scipy's rotation vectors as the rotation turns at ``w``."""
    rng = np.random.default_rng(5)
    axis = rng.normal(size=(20, 3))
    x = axis / np.linalg.norm(axis, axis=1, keepdims=True) * angle
    w = rng.normal(size=(20, 3))
    h = 1e-6
    turn = Rotation.from_rotvec(w * h)
    moved = (Rotation.from_rotvec(x) * turn) if body else (turn * Rotation.from_rotvec(x))
    numeric = (moved.as_rotvec() - x) / h
    assert np.allclose(rot.rotation_vector_rate(x, w, body=body), numeric, atol=1e-5)


# -- sine and cosine of degrees ----------------------------------------------------------

_PI = "3.14159265358979323846264338327950288419716939937510582097494459"


def _sin_cos_decimal(degrees: float) -> tuple[float, float]:
    """The textbook series at 60 digits, on the exact binary value of ``degrees`` reduced by
    whole turns in decimal arithmetic: an implementation that shares nothing with kinema's."""
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 700  # enough for the exact remainder of any float
        turns = Decimal(degrees) % 360  # Decimal(float) is the float's exact value; the sign stays
        ctx.prec = 60
        pi = Decimal(_PI)
        x = +turns * pi / 180
        x += -2 * pi if x > pi else (2 * pi if x < -pi else 0)
        sin, cos, term_s, term_c = x, Decimal(1), x, Decimal(1)
        for i in range(1, 40):
            term_s = -term_s * x * x / ((2 * i) * (2 * i + 1))
            term_c = -term_c * x * x / ((2 * i - 1) * (2 * i))
            sin, cos = sin + term_s, cos + term_c
        return float(sin), float(cos)


def test_degrees_give_sine_and_cosine_within_two_ulps_and_exact_right_angles():
    rng = np.random.default_rng(7)
    angles = np.concatenate(
        [
            rng.uniform(-720, 720, 600),
            rng.normal(0, 1e-3, 100),  # tiny angles: the remainder alone
            rng.uniform(-1e9, 1e9, 100),
            np.arange(-720, 721, 7.5),  # right angles, 45 and 7.5 degree steps: exact table entries
            [1e12, -3e13, 1e20, 2.0**43 + 1, -1e300, 1e-300, 179.99999999, 45 / 512 * 0.5],
        ]
    )
    ref = np.array([_sin_cos_decimal(a) for a in angles])
    sin = rot.matrix_from_euler(angles[:, None], "Z", degrees=True)[:, 1, 0]  # Rz[1, 0] = sin
    cos = rot.matrix_from_euler(angles[:, None], "X", degrees=True)[:, 1, 1]  # Rx[1, 1] = cos
    for got, want in ((sin, ref[:, 0]), (cos, ref[:, 1])):
        # the series leaves ~1e-60 where the value is 0: those compare absolutely
        ulps = np.abs(got - want) / np.maximum(np.spacing(np.abs(want)), 1e-40)
        assert ulps.max() <= 2, (angles[np.argmax(ulps)], ulps.max())
    # quaternions take the same path with half the angle: (cos a/2, 0, 0, sin a/2)
    q = rot.quat_from_euler(angles[:, None], "Z", degrees=True)
    want_half = np.array([_sin_cos_decimal(a * 0.5) for a in angles])
    np.testing.assert_allclose(q[:, 0], want_half[:, 1], rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(q[:, 3], want_half[:, 0], rtol=0, atol=2.3e-16)
    right = rot.matrix_from_euler(np.array([[90.0], [180.0], [-270.0], [360.0]]), "Z", degrees=True)
    quarter, half_turn = [[0, -1], [1, 0]], [[-1, 0], [0, -1]]
    np.testing.assert_array_equal(right[:, :2, :2], [quarter, half_turn, quarter, np.eye(2)])


def test_degrees_that_are_not_numbers_stay_not_numbers():
    with np.errstate(invalid="ignore"):
        m = rot.matrix_from_euler(np.array([[np.nan], [np.inf], [-np.inf], [30.0]]), "Y", degrees=True)
    assert np.isnan(m[:3, 0, 0]).all() and np.isnan(m[:3, 0, 2]).all()
    np.testing.assert_allclose(m[3], Rotation.from_euler("Y", 30, degrees=True).as_matrix(), atol=1e-15)
