"""Shared machinery: a motion as local quaternions and translations, and back; sampling at any times.

Every editing operation works on the joint transformations: unrolled unit
quaternions ``(F, J, 4)`` and local translations ``(F, J, 3)``. :func:`encode`
turns edited transforms back into channel values with continuous Euler angles,
continuing the Euler branch of a reference posture so that an edit that changes
nothing writes (to rounding) the same numbers it read.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from ..motion import Motion
from ..rotations import euler_unroll, matrix_from_quat, quat_normalize, slerp

TRANSLATION_METHODS = ("linear", "cubic")


def decode(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Local quaternions ``(F, J, 4)`` (continuous in time) and translations ``(F, J, 3)``."""
    return motion.local_quaternions(), motion.local_translations()


def encode(
    like: Motion,
    quats: np.ndarray,
    translations: np.ndarray,
    frame_time: float | None = None,
    *,
    anchor: np.ndarray | None = None,
) -> Motion:
    """A motion of ``like``'s skeleton whose channels encode the given local transforms.

    Euler angles are continuous from frame to frame and start on the branch nearest
    ``anchor`` (a row of channel values; default ``like``'s first frame).
    """
    rotations = matrix_from_quat(quats)
    out = like.with_local(rotations, translations) if len(quats) else like.replace(
        values=np.zeros((0, like.skeleton.num_channels)))
    if frame_time is not None:
        out = out.replace(frame_time=frame_time)
    if anchor is None and like.num_frames:
        anchor = like.values[0]
    if anchor is not None and out.num_frames:
        values = out.values
        for order, _, cols in like.skeleton.rotation_groups:
            angles = np.concatenate([anchor[cols][None], values[:, cols]])
            values[:, cols] = euler_unroll(angles, order, degrees=True, axis=0)[1:]
    return out


def frame_positions(motion: Motion, times: np.ndarray) -> np.ndarray:
    """Fractional frame indices of ``times`` (seconds), clamped to the clip."""
    u = np.asarray(times, dtype=np.float64) / motion.frame_time
    return np.clip(u, 0.0, max(motion.num_frames - 1, 0))


def interpolate(
    quats: np.ndarray, translations: np.ndarray, u: np.ndarray, translation: str = "linear"
) -> tuple[np.ndarray, np.ndarray]:
    """Transforms at fractional frames ``u``: slerp between neighbouring frames, lerp or cubic for translations."""
    if translation not in TRANSLATION_METHODS:
        raise ValueError(f"translation must be one of {TRANSLATION_METHODS}, got {translation!r}")
    n = len(quats)
    i0 = np.minimum(np.floor(u).astype(np.int64), max(n - 2, 0))
    i1 = np.minimum(i0 + 1, n - 1)
    a = u - i0
    q = slerp(quats[i0], quats[i1], np.broadcast_to(a[:, None], (len(u), quats.shape[1])))
    if translation == "cubic" and n >= 3:
        t = CubicSpline(np.arange(n), translations, axis=0)(u)
    else:
        t = translations[i0] + (translations[i1] - translations[i0]) * a[:, None, None]
    return q, t


def sample(
    motion: Motion, times: np.ndarray, *, frame_time: float | None = None, translation: str = "linear"
) -> Motion:
    """The motion's postures at arbitrary ``times`` (seconds, clamped to the clip) as a new motion.

    Rotations are slerped between the two nearest frames (on unrolled local
    quaternions), translations interpolated linearly or with a cubic spline.
    The result has ``frame_time`` (default the input's) between its frames.
    """
    if motion.num_frames == 0:
        raise ValueError("cannot sample a motion with no frames")
    quats, trans = decode(motion)
    q, t = interpolate(quats, trans, frame_positions(motion, times), translation)
    return encode(motion, quat_normalize(q), t, frame_time)
