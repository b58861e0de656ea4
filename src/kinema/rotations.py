"""Rotation conversions, vectorized over any leading axes (``...``).

Conventions, stated once for the whole package:

* Angles are in **radians** unless a function takes ``degrees=True``.
* Rotation matrices act on column vectors: ``v_parent = R @ v_local``.
* Quaternions are **scalar first**, ``(w, x, y, z)``, unit length.
* Euler orders in **upper case are intrinsic**, as in BVH: ``order="ZXY"`` means
  ``R = Rz(a0) @ Rx(a1) @ Ry(a2)``, i.e. the channels are applied in the order
  they are listed. Lower case is **extrinsic**, with scipy's meaning: ``"zxy"``
  rotates about the fixed axes z, then x, then y, ``R = Ry(a2) @ Rx(a1) @ Rz(a0)``.
  An order may have 1 to 3 axes (BVH joints with one or two rotation channels).
* Axis-angle is a rotation vector: unit axis times angle (radians).
* The 6D representation (Zhou et al. 2019) is the first two columns of the
  matrix, ``(..., 6)`` as ``[c0x, c0y, c0z, c1x, c1y, c1z]``.

* Angular velocity is a rotation vector per second in the **world** (the parent's) frame,
  ``q1 = exp(w dt) q0``, unless a function takes ``body=True``: then in the rotation's own
  frame, ``q1 = q0 exp(w dt)`` (:func:`angular_velocity`, :func:`rotation_vector_rate`).

Everything is written in NumPy so that it broadcasts and stays fast; matrix to Euler angles
uses closed forms with the gimbal-locked case handled (tested against scipy); matrix to
quaternion goes through ``scipy.spatial.transform`` (Shepperd's method).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def _check_order(order: str) -> str:
    """An intrinsic (upper-case) order, checked."""
    if (
        not isinstance(order, str)
        or not 1 <= len(order) <= 3
        or any(a not in _AXIS_INDEX for a in order)
        or any(x == y for x, y in zip(order, order[1:]))
    ):
        raise ValueError(
            "Euler order must be 1 to 3 of the letters X, Y, Z (intrinsic) or x, y, z (extrinsic), "
            f"no axis twice in a row, got {order!r}"
        )
    return order


def _intrinsic(order: str) -> tuple[str, bool]:
    """``(intrinsic order, extrinsic?)``: an extrinsic order is the intrinsic one reversed,
    with the angles reversed too (``"xyz"`` with ``(a, b, c)`` is ``"ZYX"`` with ``(c, b, a)``)."""
    if isinstance(order, str) and order.islower():
        return _check_order(order[::-1].upper()), True
    return _check_order(order), False


def matrix_from_euler(angles: np.ndarray, order: str, *, degrees: bool = False) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from Euler angles ``(..., len(order))``."""
    order, extrinsic = _intrinsic(order)
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1:] != (len(order),):
        raise ValueError(f"angles must end in an axis of {len(order)} for order {order!r}, got {angles.shape}")
    if extrinsic:
        angles = angles[..., ::-1]
    out = np.empty(angles.shape[:-1] + (3, 3))
    euler_matrix_into(np.moveaxis(out, (-2, -1), (0, 1)), np.moveaxis(angles, -1, 0), order, degrees=degrees)
    return out


def euler_matrix_into(
    out: np.ndarray, angles: np.ndarray, order: str, work: np.ndarray | None = None, *, degrees: bool = False
) -> None:
    """``matrix_from_euler`` written into ``out`` ``(3, 3, ...)`` (entries first, any strides),
    from angles given axis first (``angles[n]`` is the n-th angle of ``order``).

    Right-multiplying by an elementary rotation about axis a mixes the other two
    columns i, k of every row: ``col_i' = c col_i + s col_k``, ``col_k' = c col_k - s col_i``.
    Starting from the identity, entries still 0 or 1 are known, and the terms they
    would multiply are skipped. ``order`` is intrinsic. ``work`` ``(2 len(order) + 5, ...)``
    holds the cosines, sines and intermediate terms (allocated when not given), so that
    blocks of frames can reuse it.
    """
    order = _check_order(order)
    shape, axes = out.shape[2:], len(order)
    work = np.empty((2 * axes + 5,) + shape) if work is None else work
    cos, sin, terms = work[:axes], work[axes : 2 * axes], work[2 * axes :]
    if not degrees:
        np.cos(angles, out=cos)
        np.sin(angles, out=sin)
    elif math.prod(shape) < 4096:  # few angles: all axes at once, in a third of the calls
        _cos_sin_degrees(angles, cos, sin, np.empty((5, axes) + shape))
    else:  # one axis at a time: a third of the work arrays
        for n in range(axes):
            _cos_sin_degrees(angles[n, ...], cos[n, ...], sin[n, ...], terms)
    products = terms[:2]
    known: list[list[float | None]] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # None: in `out`
    for n, axis in enumerate(order):
        a = _AXIS_INDEX[axis]
        for r in range(3):
            _turn(out[r], known[r], (a + 1) % 3, (a + 2) % 3, cos[n], sin[n], products)
    for r in range(3):
        for c in range(3):
            if known[r][c] is not None:
                out[r, c] = known[r][c]


_STEP = 45 / 512  # degrees between table entries: 4,096 to the turn, exact in binary


def _cos_sin_tables() -> tuple[np.ndarray, np.ndarray]:
    """Sine and cosine of ``k * _STEP`` degrees for k in 0..4095, from the first eighth of
    the turn by symmetry (so multiples of 90 degrees are exactly 0 and 1). The C library's ``sin`` and
    ``cos``, not NumPy's vectorised loops, whose accuracy varies with the version and the machine (NumPy
    1.24's SVML ``sin`` on AVX-512 was 3 ulps off): the table's error is every angle's."""
    radians = [math.radians(k * _STEP) for k in range(513)]
    first_sin = np.array([math.sin(a) for a in radians])  # 0..45 degrees
    first_cos = np.array([math.cos(a) for a in radians])
    quarter_sin = np.concatenate([first_sin, first_cos[511:0:-1]])  # 0..90 degrees less a step: 1,024
    quarter_cos = np.concatenate([first_cos, first_sin[511:0:-1]])
    sin = np.concatenate([quarter_sin, quarter_cos, -quarter_sin, -quarter_cos])  # + 90 degrees: (s, c) -> (c, -s)
    cos = np.concatenate([quarter_cos, -quarter_sin, -quarter_cos, quarter_sin])
    return sin + 0.0, cos + 0.0  # + 0.0: no -0.0 entries


_SIN_TABLE, _COS_TABLE = _cos_sin_tables()


_MINIMUM: Any = np.minimum  # the ufuncs' reduce with ``initial`` (numpy 2.5's stubs do not accept it)
_MAXIMUM: Any = np.maximum


def _cos_sin_degrees(angles: np.ndarray, cos: np.ndarray, sin: np.ndarray, work: np.ndarray) -> None:
    """Cosine and sine of ``angles`` in degrees, into ``cos`` and ``sin``; ``work`` ``(5, ...)``.

    The angle is split exactly into a multiple ``k`` of ``_STEP`` and a remainder ``r`` below
    0.044 degrees (``k * _STEP`` is exact while ``k * 45 < 2**53``, and then so is
    ``a - k * _STEP``, a small multiple of the smaller of the two ulps; beyond ``|k| = 2**46``
    whole turns go first, by the exact ``fmod``), so whole turns and right angles cost no
    accuracy, unlike rounding ``a * pi / 180`` first.
    Then ``sin(a) = S + (S (cos r - 1) + C sin r)`` with ``S, C`` from a table and ``r``
    short Taylor series (their next terms are below 1e-21): within 2 ulps, and 3x faster
    than NumPy's scalar ``sin`` and ``cos`` on float64.
    """
    k, x, z, sin_r = (work[i, ...] for i in range(4))
    index = work[4, ...].view(np.int64)
    np.multiply(angles, 1 / _STEP, out=k)
    np.rint(k, out=k)
    limit = 2.0**46
    if -limit < _MINIMUM.reduce(k, axis=None, initial=0.0) and _MAXIMUM.reduce(k, axis=None, initial=0.0) < limit:
        np.copyto(index, k, casting="unsafe")
    else:  # huge angles, infinity or NaN: whole turns out first (fmod is exact), any index for NaN
        angles = np.fmod(angles, 360.0)
        np.rint(np.multiply(angles, 1 / _STEP, out=k), out=k)
        with np.errstate(invalid="ignore"):
            np.copyto(index, k, casting="unsafe")
    index &= len(_SIN_TABLE) - 1
    np.subtract(angles, np.multiply(k, _STEP, out=x), out=x)
    x *= np.pi / 180.0  # the remainder in radians
    np.multiply(x, x, out=z)
    np.multiply(z, 1 / 120, out=sin_r)  # sin r = r + r^3 (-1/6 + r^2/120)
    sin_r -= 1 / 6
    sin_r *= z
    sin_r *= x
    sin_r += x
    np.multiply(z, 1 / 24, out=x)  # cos r - 1 = r^2 (-1/2 + r^2/24)
    x -= 0.5
    x *= z
    np.take(_SIN_TABLE, index, out=sin, mode="clip")  # clip: unbuffered (the indices are in range)
    np.take(_COS_TABLE, index, out=cos, mode="clip")
    np.multiply(sin, x, out=z)  # S (cos r - 1) + C sin r
    z += np.multiply(cos, sin_r, out=k)
    np.multiply(cos, x, out=k)  # C (cos r - 1) - S sin r
    k -= np.multiply(sin, sin_r, out=x)
    sin += z
    cos += k


def _turn(
    v: np.ndarray, known: list[float | None], i: int, k: int, c: np.ndarray, s: np.ndarray, products: np.ndarray
) -> None:
    """``(v[i], v[k]) <- (c v[i] + s v[k], c v[k] - s v[i])`` in place.

    ``known[n]`` is the value of ``v[n]`` when that is the constant 0 or 1 (``v[n]``
    itself then unset), else None; products with a known 0 or 1 are skipped.
    """
    x, y = known[i], known[k]
    if x == 0.0 and y == 0.0:
        return
    vx, vy = v[i, ...], v[k, ...]  # views, also of 0-d entries
    if x is None and y is None:
        np.multiply(vx, s, out=products[0, ...])
        np.multiply(vy, s, out=products[1, ...])
        vx *= c
        vx += products[1, ...]
        vy *= c
        vy -= products[0, ...]
    elif x is None:  # y is 0 or 1
        np.multiply(vx, s, out=vy)
        if y == 0.0:
            np.negative(vy, out=vy)
        else:
            np.subtract(c, vy, out=vy)
        vx *= c
        if y == 1.0:
            vx += s
    elif y is None:  # x is 0 or 1
        np.multiply(vy, s, out=vx)
        if x == 1.0:
            vx += c
        vy *= c
        if x == 1.0:
            vy -= s
    elif x == 1.0 and y == 0.0:
        np.copyto(vx, c)
        np.negative(s, out=vy)
    elif x == 0.0 and y == 1.0:
        np.copyto(vx, s)
        np.copyto(vy, c)
    else:
        raise AssertionError(f"a row of a rotation cannot hold {x} and {y}")
    known[i] = known[k] = None


def euler_from_matrix(matrix: np.ndarray, order: str, *, degrees: bool = False) -> np.ndarray:
    """Euler angles ``(..., len(order))`` from rotation matrices ``(..., 3, 3)``.

    The middle angle is in ``[-90, 90]`` degrees, the others in ``(-180, 180]``; at
    gimbal lock the last angle is 0. For orders of fewer than three axes the
    rotation is projected: the angles of a three-axis decomposition that starts with
    ``order`` are kept and the rest dropped, which is exact whenever the rotation
    is representable. (For an extrinsic order the same holds of the reversed angles.)
    """
    order, extrinsic = _intrinsic(order)
    if extrinsic:
        return euler_from_matrix(matrix, order, degrees=degrees)[..., ::-1]
    matrix = np.asarray(matrix, dtype=np.float64)
    full = (order + "".join(a for a in "XYZ" if a not in order))[:3]
    if len(set(full)) < 3:  # proper Euler angles such as ZXZ
        return _proper_euler_from_matrix(matrix, full, degrees)[..., : len(order)]
    i, j, k = (_AXIS_INDEX[a] for a in full)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders such as XYZ
    r = matrix
    cos_middle = np.hypot(r[..., i, i], r[..., i, j])
    middle = np.arctan2(sign * r[..., i, k], cos_middle)
    locked = cos_middle < 1e-9
    first = np.where(
        locked,
        np.arctan2(sign * r[..., k, j], r[..., j, j]),
        np.arctan2(-sign * r[..., j, k], r[..., k, k]),
    )
    last = np.where(locked, 0.0, np.arctan2(-sign * r[..., i, j], r[..., i, i]))
    angles = np.stack([first, middle, last], axis=-1)[..., : len(order)]
    return np.degrees(angles) if degrees else angles


def _proper_euler_from_matrix(matrix: np.ndarray, order: str, degrees: bool) -> np.ndarray:
    """Angles of ``R = Ra(first) Rb(middle) Ra(last)`` (``order`` is ``a b a``), middle in ``[0, pi]``.

    With ``k`` the third axis and ``s = +1`` when ``a, b, k`` is cyclic: ``R[a, a] = cos(middle)``,
    ``R[b, a] = sin(middle) sin(first)``, ``R[k, a] = -s sin(middle) cos(first)``,
    ``R[a, b] = sin(middle) sin(last)``, ``R[a, k] = s sin(middle) cos(last)``. At gimbal lock
    (middle 0 or pi) the last angle is 0 and the first is the whole turn about ``a``.
    """
    a, b = _AXIS_INDEX[order[0]], _AXIS_INDEX[order[1]]
    k = 3 - a - b
    s = 1.0 if (b - a) % 3 == 1 else -1.0
    r = matrix
    sin_middle = np.hypot(r[..., a, b], r[..., a, k])
    middle = np.arctan2(sin_middle, r[..., a, a])
    locked = sin_middle < 1e-9
    first = np.where(locked, np.arctan2(s * r[..., k, b], r[..., b, b]), np.arctan2(r[..., b, a], -s * r[..., k, a]))
    last = np.where(locked, 0.0, np.arctan2(r[..., a, b], s * r[..., a, k]))
    angles = np.stack([first, middle, last], axis=-1)
    return np.degrees(angles) if degrees else angles


def quat_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` (w, x, y, z) with ``w >= 0`` from matrices ``(..., 3, 3)``."""
    matrix = np.asarray(matrix, dtype=np.float64)
    shape = matrix.shape[:-2]
    flat = matrix.reshape(-1, 3, 3)
    if flat.shape[0] == 0:
        return np.zeros(shape + (4,))
    from scipy.spatial.transform import Rotation  # imported when used: scipy.spatial is slow to import

    xyzw = Rotation.from_matrix(flat).as_quat(canonical=True)
    return np.roll(xyzw, 1, axis=-1).reshape(shape + (4,))


def matrix_from_quat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)`` (normalized first)."""
    q = quat_normalize(quat)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def quat_from_euler(angles: np.ndarray, order: str, *, degrees: bool = False) -> np.ndarray:
    """Quaternions ``(..., 4)`` from Euler angles ``(..., len(order))``."""
    order, extrinsic = _intrinsic(order)
    angles = np.asarray(angles, dtype=np.float64)
    if extrinsic:
        angles = angles[..., ::-1]
    half = np.moveaxis(angles, -1, 0) * 0.5
    if degrees:
        cos, sin, work = np.empty_like(half), np.empty_like(half), np.empty((5,) + half.shape)
        _cos_sin_degrees(half, cos, sin, work)
    else:
        cos, sin = np.cos(half), np.sin(half)
    # q times the axis quaternion (c, s e_a): v_a' = c v_a + s w, w' = c w - s v_a,
    # and the other two components i, k mix like matrix columns do.
    quat = np.empty(angles.shape[:-1] + (4,))
    q = np.moveaxis(quat, -1, 0)  # w, x, y, z
    known: list[float | None] = [1.0, 0.0, 0.0, 0.0]
    products = np.empty((2,) + angles.shape[:-1])
    for n, axis in enumerate(order):
        a = _AXIS_INDEX[axis]
        _turn(q, known, 1 + a, 0, cos[n], sin[n], products)
        _turn(q, known, 1 + (a + 1) % 3, 1 + (a + 2) % 3, cos[n], sin[n], products)
    for n, value in enumerate(known):
        if value is not None:
            q[n] = value
    return quat


def euler_from_quat(quat: np.ndarray, order: str, *, degrees: bool = False) -> np.ndarray:
    """Euler angles ``(..., len(order))`` from quaternions ``(..., 4)``."""
    return euler_from_matrix(matrix_from_quat(quat), order, degrees=degrees)


def quat_normalize(quat: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Quaternions scaled to unit length."""
    q = np.asarray(quat, dtype=np.float64)
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), eps)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (rotate by ``b`` first, then ``a``)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_inv(quat: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions (the conjugate)."""
    q = np.array(quat, dtype=np.float64)
    q[..., 1:] *= -1
    return q


def quat_rotate(quat: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate vectors ``(..., 3)`` by unit quaternions ``(..., 4)``."""
    q = np.asarray(quat, dtype=np.float64)
    v = np.asarray(vectors, dtype=np.float64)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_from_axis_angle(axis_angle: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` from rotation vectors ``(..., 3)`` (axis times angle)."""
    v = np.asarray(axis_angle, dtype=np.float64)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle, with its limit 1/2 at angle 0
    scale = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 1e-8, angle, 1.0), 0.5 - angle**2 / 48.0)
    return np.concatenate([np.cos(half), v * scale], axis=-1)


def axis_angle_from_quat(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` with angle in ``[0, pi]`` from quaternions ``(..., 4)``."""
    q = quat_normalize(quat)
    q = np.where(q[..., :1] < 0, -q, q)
    sin_half = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., :1])
    scale = np.where(sin_half > 1e-8, angle / np.where(sin_half > 1e-8, sin_half, 1.0), 2.0)
    return q[..., 1:] * scale


def matrix_from_axis_angle(axis_angle: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from rotation vectors ``(..., 3)``."""
    return matrix_from_quat(quat_from_axis_angle(axis_angle))


def axis_angle_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` from rotation matrices ``(..., 3, 3)``."""
    return axis_angle_from_quat(quat_from_matrix(matrix))


def angular_velocity(q0: np.ndarray, q1: np.ndarray, dt: float, *, body: bool = False) -> np.ndarray:
    """The angular velocity ``(..., 3)`` that turns ``q0`` into ``q1`` in ``dt`` seconds: in the
    world frame (``q1 = exp(w dt) q0``), or in ``q0``'s own frame with ``body=True``
    (``q1 = q0 exp(w dt)``)."""
    delta = quat_mul(quat_inv(q0), q1) if body else quat_mul(q1, quat_inv(q0))
    return axis_angle_from_quat(delta) / dt


def rotation_vector_rate(x: np.ndarray, w: np.ndarray, *, body: bool = False) -> np.ndarray:
    """How fast a rotation vector ``x (..., 3)`` changes while its rotation turns at angular
    velocity ``w``: ``J_l(x)^-1 w`` for a world ``w`` (``d exp(x)/dt = [w] exp(x)``), and
    ``J_r(x)^-1 w = J_l(-x)^-1 w`` for a body one, with ``J_l``, ``J_r`` the left and right
    Jacobians of SO(3): ``J_l(x)^-1 = I - [x]/2 + (1 - (t/2) cot(t/2)) / t^2 [x]^2``, ``t = |x|``."""
    x = -np.asarray(x, dtype=np.float64) if body else np.asarray(x, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    t = np.linalg.norm(x, axis=-1, keepdims=True)
    small = t < 1e-3
    safe = np.where(small, 1.0, t)
    k = np.where(small, 1 / 12 + t**2 / 720, (1 - 0.5 * safe / np.tan(0.5 * safe)) / safe**2)
    kw = np.cross(x, w)
    return w - 0.5 * kw + k * np.cross(x, kw)


def sixd_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """The 6D representation ``(..., 6)``: the matrix's first two columns."""
    m = np.asarray(matrix, dtype=np.float64)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def matrix_from_sixd(sixd: np.ndarray) -> np.ndarray:
    """Rotation matrices from 6D vectors by Gram-Schmidt (any two independent columns)."""
    x = np.asarray(sixd, dtype=np.float64)
    a, b = x[..., :3], x[..., 3:]
    c0 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(c0 * b, axis=-1, keepdims=True) * c0
    c1 = b / np.linalg.norm(b, axis=-1, keepdims=True)
    c2 = np.cross(c0, c1)
    return np.stack([c0, c1, c2], axis=-1)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical linear interpolation along the shorter arc; ``t`` broadcasts (``t[..., None]``)."""
    q0, q1 = quat_normalize(q0), quat_normalize(q1)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    close = sin_theta < 1e-6
    safe = np.where(close, 1.0, sin_theta)
    w0 = np.where(close, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(close, t, np.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


def quat_unroll(quat: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip quaternion signs along ``axis`` (time) so neighbours are on the same hemisphere."""
    q = np.moveaxis(np.asarray(quat, dtype=np.float64), axis, 0)
    if q.shape[0] < 2:
        return np.moveaxis(q.copy(), 0, axis)
    flips = np.sum(q[1:] * q[:-1], axis=-1) < 0
    sign = np.concatenate([np.ones((1,) + flips.shape[1:]), np.where(np.cumsum(flips, axis=0) % 2, -1.0, 1.0)])
    return np.moveaxis(q * sign[..., None], 0, axis)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles moved by whole turns into ``[-pi, pi]``."""
    return angle - (2 * np.pi) * np.rint(angle * (0.5 / np.pi))


def euler_unroll(
    angles: np.ndarray,
    order: str,
    *,
    degrees: bool = False,
    axis: int = 0,
    reference: np.ndarray | None = None,
    unroll: bool = True,
) -> np.ndarray:
    """Make an Euler-angle sequence continuous along ``axis`` (time) without changing the rotations.

    Each triple is replaced by the equivalent one (the other Euler branch, and any
    multiple of a full turn per angle) closest to its predecessor, so written
    curves have no 360- or 180-degree jumps. One- and two-axis orders only unwrap.
    With ``reference`` (angles shaped like one time step) the whole curve is then
    moved to the branch and turns nearest it, so an unchanged rotation keeps the
    numbers it was written with. ``unroll=False`` only does that move, for a curve
    that is continuous already.
    """
    order, extrinsic = _intrinsic(order)
    if extrinsic:
        flipped = np.asarray(angles, dtype=np.float64)[..., ::-1]
        ref = None if reference is None else np.asarray(reference, dtype=np.float64)[..., ::-1]
        return euler_unroll(flipped, order, degrees=degrees, axis=axis, reference=ref, unroll=unroll)[..., ::-1]
    a = np.moveaxis(np.array(angles, dtype=np.float64), axis, 0)  # a copy: the caller keeps its angles
    if degrees:
        a = np.radians(a)
    proper = order[0] == order[-1]

    def other_branch(x: np.ndarray) -> np.ndarray:
        alt = x + np.pi
        alt[..., 1] = -x[..., 1] if proper else np.pi - x[..., 1]
        return alt

    def distance(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.sum(np.abs(_wrap(p - q)), axis=-1)

    if unroll and a.shape[0] >= 2 and len(order) == 3:
        alt = other_branch(a)
        switch = distance(a[1:], alt[:-1]) + 1e-9 < distance(a[1:], a[:-1])
        use_alt = np.concatenate([np.zeros((1,) + switch.shape[1:], bool), np.cumsum(switch, axis=0) % 2 == 1])
        a = np.where(use_alt[..., None], alt, a)
    if unroll and a.shape[0] >= 2:  # remove whole-turn jumps between neighbours
        turns = np.rint(np.diff(a, axis=0) * (0.5 / np.pi))
        a[1:] -= (2 * np.pi) * np.cumsum(turns, axis=0)
    if reference is not None and a.shape[0]:
        ref = np.asarray(reference, dtype=np.float64)
        ref = np.radians(ref) if degrees else ref
        if len(order) == 3:  # the other branch of a continuous curve is continuous too
            alt = other_branch(a)
            a = np.where((distance(alt[0], ref) + 1e-9 < distance(a[0], ref))[None, ..., None], alt, a)
        a = a + 2 * np.pi * np.round((ref - a[0]) / (2 * np.pi))
    if degrees:
        a = np.degrees(a)
    return np.moveaxis(a, 0, axis)
