"""Shared helpers for the editing tests: corpus clips and comparisons."""

from __future__ import annotations

import io
from functools import cache

import numpy as np
import pytest

import kinema
from kinema.figure import figure_height

from .conftest import corpus_file

# Real clips with different frame rates (120, 60, 50, 40, 30), rotation orders, up axes and rigs.
CLIPS = [
    "cmu_12_01.bvh",  # CMU walk, 120 fps, ZYX, +Y up
    "games105_walk60.bvh",  # 60 fps
    "mocopi_MCPM_20230806_154241.BVH",  # 50 fps
    "perfume_ofxBvh_perfume.bvh",  # 40 fps dance, YXZ
    "pybvh_bvh_test1.bvh",  # 30 fps, +Z up, mixed rotation orders
    "bandai2_walk_elderly_004.bvh",  # 30 fps, position channels on every joint, mm
]


@cache
def _read(name: str) -> kinema.Motion:
    return kinema.read_bvh(corpus_file(name))


def clip(name: str, frames: int | None = None) -> kinema.Motion:
    """A corpus clip (optionally its first ``frames`` frames); a fresh copy, so tests cannot share edits."""
    m = _read(name)
    return m if frames is None else m[:frames]


def height(m: kinema.Motion) -> float:
    """The rest pose's height along the up axis (its largest extent for rigs lying flat, such as 4-joint toys)."""
    return max(figure_height(m), float(np.ptp(m.skeleton.rest_world().points(), axis=0).max()))


def world_error(a: kinema.Motion, b: kinema.Motion) -> np.ndarray:
    """Per-frame largest joint distance between two motions of one skeleton."""
    pa, pb = a.world().positions, b.world().positions
    return np.linalg.norm(pa - pb, axis=-1).max(axis=-1)


def rotation_error(a: kinema.Motion, b: kinema.Motion) -> float:
    """Largest difference of local rotation matrices (all frames and joints)."""
    return float(np.abs(a.local_rotations() - b.local_rotations()).max())


def assert_same_motion(a: kinema.Motion, b: kinema.Motion, tol: float = 1e-9) -> None:
    """Same frame count, frame time, local rotations and world positions (relative to the height)."""
    assert a.num_frames == b.num_frames
    assert a.frame_time == pytest.approx(b.frame_time)
    assert rotation_error(a, b) < tol
    assert world_error(a, b).max() < tol * height(a)


def assert_written_cleanly(m: kinema.Motion) -> None:
    """The motion round-trips through BVH exactly, and its Euler curves have no jumps over 180 degrees."""
    buf = io.StringIO()
    kinema.write_bvh(m, buf)
    back = kinema.parse_bvh(buf.getvalue().encode(), offsets=m.offset_rule)
    np.testing.assert_array_equal(back.values, m.values)
    assert back.frame_time == m.frame_time
    for _, _, cols in m.skeleton.rotation_groups:
        if m.num_frames > 1:
            assert np.abs(np.diff(m.values[:, cols.ravel()], axis=0)).max() < 180.0


def metres_per_unit(m: kinema.Motion) -> float:
    """Metres per unit of ``m``'s file: the core's unit guess."""
    from kinema.figure import guess_units

    return guess_units(m).metres_per_unit


def peak_speeds(m: kinema.Motion, metres: float, *, ground_only: bool = False) -> tuple[float, float]:
    """Peak speeds in m/s from frame to frame: of the body joint (the hips, see ``editing.root.body_joint``) and of
    any joint. ``ground_only`` measures the body's travel on the ground plane alone (a cut's seam is one step)."""
    from kinema.editing.root import body_joint, up_vector

    if m.num_frames < 2:
        return 0.0, 0.0
    p = m.world().positions
    step = np.diff(p, axis=0)
    body = step[:, body_joint(m)]
    if ground_only:
        body = ground_of(body, up_vector(m))
    scale = metres / m.frame_time
    return float(np.linalg.norm(body, axis=-1).max() * scale), float(np.linalg.norm(step, axis=-1).max() * scale)


# The ground frame written out here from its definitions (kinema.body.ground's docstring), not with
# kinema's own functions, so that tests of edits measure them independently.


def ground_of(points: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Points with their component along the unit vector ``up`` removed."""
    points = np.asarray(points, dtype=np.float64)
    return points - (points @ up)[..., None] * up


def twist(quats: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The turn about ``up`` (radians, unwrapped over frames) of rotations ``(F, 4)`` (w, x, y, z)."""
    return np.unwrap(2.0 * np.arctan2(quats[..., 1:] @ up, quats[..., 0]), axis=0)


def turn_about(vectors: np.ndarray, angle: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Vectors ``(F, ..., 3)`` turned by ``angle (F,)`` radians about the unit vector ``up`` (Rodrigues)."""
    a = np.asarray(angle, dtype=np.float64).reshape((-1,) + (1,) * (np.ndim(vectors) - 1))
    v = np.asarray(vectors, dtype=np.float64)
    return v * np.cos(a) + np.cross(up, v) * np.sin(a) + up * (v @ up)[..., None] * (1 - np.cos(a))


def thighs(m: kinema.Motion) -> tuple[int, int]:
    """The left and right thigh joints of the test clips' skeletons, by their tools' names."""
    for left, right in (("LeftUpLeg", "RightUpLeg"), ("lHip", "rHip")):
        if left in m.skeleton.names:
            return m.skeleton.index(left), m.skeleton.index(right)
    raise AssertionError(f"no thighs known for {m.skeleton.names[:5]}")


def hip_heading(positions: np.ndarray, left: int, right: int, up_axis: int) -> np.ndarray:
    """The heading (radians, unwrapped) of a body facing ``(left - right) x up`` in world positions
    ``(F, J, 3)``, from the ground's forward axis (the axis after up in X, Y, Z) toward its left
    axis (``up x forward``)."""
    up = np.eye(3)[up_axis]
    forward = np.eye(3)[(up_axis + 1) % 3]
    left_axis = np.cross(up, forward)
    facing = np.cross(positions[:, left] - positions[:, right], up)
    return np.unwrap(np.arctan2(facing @ left_axis, facing @ forward))
