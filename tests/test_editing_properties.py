"""Properties on generated motions (random postures on a real rig), with hypothesis choosing the cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinema import editing
from kinema.editing import timing
from kinema.editing.root import body_joint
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
    # the joints below the body (the body's own rotation is mixed in its ground frame, without its heading)
    below = np.setdiff1d(np.arange(a.skeleton.num_joints), a.skeleton.chain(body_joint(a)))
    qa, qb, qm = (decode(x)[0][:, below] for x in (a, b, out))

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
    # the way there and back interpolates between frames: it errs by a fraction of one frame's change
    original = m.local_rotations()
    step = np.abs(np.diff(original, axis=0)).max()
    assert np.abs(back.local_rotations()[:n] - original[:n]).max() < 0.2 * step


def random_path(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    """A DTW-like monotone path from (0, 0) to (n - 1, m - 1): runs of steps in a, in b or in both, some long."""
    path, i, j = [(0, 0)], 0, 0
    while (i, j) != (n - 1, m - 1):  # a loop over path cells (a test's small path)
        di, dj = [(1, 0), (0, 1), (1, 1)][rng.integers(3)]
        for _ in range(int(rng.geometric(0.2))):
            i, j = min(i + di, n - 1), min(j + dj, m - 1)
            if path[-1] != (i, j):
                path.append((i, j))
    return np.array(path)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.floats(0.2, 5.0), st.sampled_from([24.0, 60.0, 120.0]))
def test_time_warp_fit_is_strictly_increasing_bounded_and_pinned(seed, ratio, fps):
    """Whatever the staircase, the fitted warp increases strictly, keeps its slope to [1/3, 3] (or to the
    uniform stretch when the clips' lengths differ more), and maps first to first and last to last."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 400))
    m = max(2, int(round((n - 1) * ratio)) + 1)
    path = random_path(rng, n, m)
    ft_a, ft_b = 1 / fps, 1 / 50
    span_a, span_b = (n - 1) * ft_a, (m - 1) * ft_b
    times = np.arange(n) * ft_a
    f = timing.fit_time_warp(path[:, 0] * ft_a, path[:, 1] * ft_b, span_a, span_b, times)
    assert f[0] == 0.0
    assert f[-1] == pytest.approx(span_b, rel=1e-12, abs=1e-12)
    slope = np.diff(f) / ft_a
    r = span_b / span_a
    lo, hi = min(1 / timing.SLOPE_LIMIT, r), max(timing.SLOPE_LIMIT, r)
    assert slope.min() >= lo * (1 - 1e-9) and slope.max() <= hi * (1 + 1e-9)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(2, 30), st.floats(0.05, 0.95))
def test_bounded_quadratic_matches_scipy(seed, size, where):
    """The active-set solve (and its SLSQP fallback) finds scipy's constrained optimum (trust-constr)."""
    from scipy.optimize import Bounds, LinearConstraint, minimize

    rng = np.random.default_rng(seed)
    a = rng.normal(size=(size + 3, size))
    gram = a.T @ a + 1e-3 * np.eye(size)
    rhs = gram @ rng.uniform(-1.0, 5.0, size)  # an unconstrained optimum often outside the bounds
    w = rng.uniform(0.5, 1.5, size)
    lo, hi = 1 / 3, 3.0
    total = (lo + where * (hi - lo)) * w.sum()
    ref = minimize(
        lambda d: 0.5 * d @ gram @ d - rhs @ d,
        np.full(size, total / w.sum()),
        jac=lambda d: gram @ d - rhs,
        hess=lambda d: gram,
        method="trust-constr",
        bounds=Bounds(lo, hi),
        constraints=[LinearConstraint(w[None], total, total)],
        options={"gtol": 1e-12, "xtol": 1e-14, "maxiter": 5000},
    )

    def objective(d):
        return 0.5 * d @ gram @ d - rhs @ d

    for max_iter in (50, 0):  # 0: the fallback (bounded least squares)
        d = timing.bounded_quadratic(gram, rhs, w, total, lo, hi, max_iter=max_iter)
        assert d.min() >= lo and d.max() <= hi
        assert w @ d == pytest.approx(total, rel=1e-12)
        assert objective(d) <= objective(ref.x) + 1e-6 * max(1.0, abs(objective(ref.x)))
