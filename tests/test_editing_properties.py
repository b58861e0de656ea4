"""Properties on generated motions (random postures on a real rig), with hypothesis choosing the cases."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from kinema import editing
from kinema.editing.sampling import decode, encode

from ._editing_support import assert_same_motion, assert_written_cleanly, clip

SETTINGS = settings(max_examples=20, deadline=None)


def random_motion(seed: int, frames: int = 40, name: str = "pybvh_bvh_test1.bvh", spread: float = 120.0):
    """A corpus rig (mixed rotation orders) with smooth random channel curves, some near gimbal lock."""
    base = clip(name, 1)
    rng = np.random.default_rng(seed)
    knots = rng.uniform(-spread, spread, size=(6, base.skeleton.num_channels))
    t = np.linspace(0, 5, frames)
    values = np.stack([np.interp(t, np.arange(6), k) for k in knots.T], axis=1)
    values[:, rng.integers(0, values.shape[1], 4)] = 90.0  # exact gimbal angles in a few channels
    return base.replace(values=values, frame_time=1 / rng.choice([24, 30, 50, 120]))


@SETTINGS
@given(st.integers(0, 2**32 - 1))
def test_encode_decode_round_trip(seed):
    m = random_motion(seed)
    q, t = decode(m)
    out = encode(m, q, t)
    assert_same_motion(out, m)
    assert_written_cleanly(out)


@SETTINGS
@given(st.integers(0, 2**32 - 1))
def test_mirror_twice_on_random_postures(seed):
    m = random_motion(seed, name="cmu_12_01.bvh")
    assert_same_motion(editing.mirror(editing.mirror(m)), m)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 1.0))
def test_slerp_blend_divides_the_angle(seed, w):
    a = random_motion(seed)
    b = random_motion(seed + 1).replace(frame_time=a.frame_time)
    out = editing.blend([a, b], [1.0 - w, w])
    qa, qb, qm = (decode(x)[0] for x in (a, b, out))

    def angle(p, q):
        return 2 * np.arccos(np.clip(np.abs(np.sum(p * q, axis=-1)), 0.0, 1.0))

    np.testing.assert_allclose(angle(qa, qm), w * angle(qa, qb), atol=1e-6)
    np.testing.assert_allclose(angle(qm, qb), (1 - w) * angle(qa, qb), atol=1e-6)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.floats(0.3, 3.0))
def test_time_warp_by_speed_then_back(seed, speed):
    m = random_motion(seed, frames=60, spread=40.0)
    there = editing.time_warp(m, speed=speed, fps=m.fps * 8)  # dense, so the way back interpolates little
    back = editing.time_warp(there, speed=1.0 / speed, fps=m.fps)
    n = min(back.num_frames, m.num_frames)
    assert abs(back.num_frames - m.num_frames) <= 1
    assert np.abs(back.local_rotations()[:n] - m.local_rotations()[:n]).max() < 0.02
