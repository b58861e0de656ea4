"""Small vector helpers the solvers share, vectorized over leading axes."""

from __future__ import annotations

import numpy as np

from ..rotations import matrix_from_quat, quat_from_axis_angle, quat_normalize


def unit(v: np.ndarray, eps: float = 1e-300) -> np.ndarray:
    """``v / |v|`` along the last axis (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, eps)


def between_quat(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation ``(..., 4)`` (a unit quaternion) turning direction ``u`` into direction ``v``.

    Opposite directions turn half a turn about an axis perpendicular to ``u``; a zero vector
    gives the identity.
    """
    u, v = unit(np.asarray(u, dtype=np.float64)), unit(np.asarray(v, dtype=np.float64))
    c = np.sum(u * v, axis=-1, keepdims=True)
    q = np.concatenate([1.0 + c, np.cross(u, v)], axis=-1)
    opposite = (1.0 + c[..., 0]) < 1e-12
    if np.any(opposite):
        # any axis perpendicular to u: cross with the world axis u is least aligned with
        pick = np.eye(3)[np.argmin(np.abs(u), axis=-1)]
        perp = unit(np.cross(u, pick))
        q = np.where(opposite[..., None], np.concatenate([np.zeros_like(c), perp], axis=-1), q)
    zero = (np.linalg.norm(u, axis=-1) == 0) | (np.linalg.norm(v, axis=-1) == 0)
    q = np.where(zero[..., None], np.array([1.0, 0.0, 0.0, 0.0]), q)
    return quat_normalize(q)


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`between_quat` as rotation matrices ``(..., 3, 3)``."""
    return matrix_from_quat(between_quat(u, v))


def rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` by ``angle`` (radians, ``(...)``) about unit ``axis`` ``(..., 3)``."""
    return matrix_from_quat(quat_from_axis_angle(np.asarray(axis) * np.asarray(angle)[..., None]))


def apply(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``r @ v`` for matrices ``(..., 3, 3)`` and vectors ``(..., 3)``."""
    return np.einsum("...ij,...j->...i", r, v)


def transpose(r: np.ndarray) -> np.ndarray:
    return np.swapaxes(r, -1, -2)
