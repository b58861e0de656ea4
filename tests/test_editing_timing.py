"""Slicing, resampling, time warping and DTW alignment on real corpus clips."""

from __future__ import annotations

import numpy as np
import pytest

import kinema
from kinema import editing
from kinema.errors import EditError

from ._editing_support import CLIPS, assert_same_motion, assert_written_cleanly, clip, height, world_error
from .conftest import corpus_file


@pytest.mark.parametrize("name", CLIPS)
def test_resample_to_the_same_rate_returns_the_motion(name):
    m = clip(name, 400)
    before = m.values.copy()
    out = editing.resample(m, m.fps)
    assert_same_motion(out, m)
    # the first frame's numbers come back too (the Euler branch of the input is continued)
    np.testing.assert_allclose(out.values[0], m.values[0], atol=1e-6)
    np.testing.assert_array_equal(m.values, before)  # the input is not changed
    assert_written_cleanly(out)


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("translation", ["linear", "cubic"])
def test_up_then_down_returns_the_motion(name, translation):
    m = clip(name, 300)
    # an exact multiple: the original frames are among the new ones
    back = editing.resample(editing.resample(m, 4 * m.fps, translation=translation), m.fps, translation=translation)
    assert_same_motion(back, m, tol=1e-8)
    # a rate that is no multiple: the way back interpolates between interpolated frames
    up = editing.resample(m, 2.37 * m.fps, translation=translation)
    assert_written_cleanly(up)
    back = editing.resample(up, m.fps, translation=translation)
    n = min(back.num_frames, m.num_frames)
    err = world_error(back[:n], m[:n])
    assert np.median(err) < 0.01 * height(m)
    assert np.percentile(err, 95) < 0.03 * height(m)


def test_resample_halves_and_doubles_frame_counts():
    m = clip("games105_walk60.bvh")  # 60 fps
    down = editing.resample(m, 30)
    assert down.fps == pytest.approx(30)
    assert down.num_frames == (m.num_frames - 1) * m.frame_time * 30 // 1 + 1
    # every second frame of the original, within rounding of the file's frame time
    assert world_error(down, m[::2][: down.num_frames]).max() < 0.01 * height(m)
    assert_written_cleanly(down)


def test_slice_by_frames_and_by_time():
    m = clip("cmu_12_01.bvh")
    part = editing.slice_frames(m, 100, 200)
    np.testing.assert_array_equal(part.values, m.values[100:200])
    every = editing.slice_frames(m, step=3)
    assert every.frame_time == pytest.approx(3 * m.frame_time)
    timed = editing.slice_time(m, 1.0, 2.0)
    t = m.times
    np.testing.assert_array_equal(timed.values, m.values[(t >= 1.0 - 1e-12) & (t < 2.0 - 1e-12)])
    assert timed.duration == pytest.approx(1.0, abs=m.frame_time)


@pytest.mark.parametrize("name", CLIPS)
def test_identity_time_map_returns_the_motion(name):
    m = clip(name, 300)
    end = (m.num_frames - 1) * m.frame_time
    assert_same_motion(editing.time_warp(m, keys=[(0.0, 0.0), (end, end)]), m)
    assert_same_motion(editing.time_warp(m, speed=1.0), m)
    assert_same_motion(editing.time_warp(m, source_times=m.times), m)


def test_time_keys_put_source_postures_at_output_times():
    m = clip("cmu_12_01.bvh")  # 4.36 s
    ft = m.frame_time
    frames = [(0, 0), (120, 240), (480, 360)]  # slow first, then fast (about 1 s to 2 s, 4 s to 3 s)
    out = editing.time_warp(m, keys=[(s * ft, t * ft) for s, t in frames])
    assert out.num_frames == 361
    for s, t in frames:
        assert world_error(out[t], m[s]).max() < 1e-9 * height(m)
    assert_written_cleanly(out)
    with pytest.raises(ValueError, match=r"time keys need two or more \(source, output\) pairs, both increasing"):
        editing.time_warp(m, keys=[(0, 0), (2, 1), (1, 2)])


def test_speed_curve_changes_duration():
    m = clip("perfume_ofxBvh_perfume.bvh")
    fast = editing.time_warp(m, speed=2.0)
    assert fast.num_frames == pytest.approx(m.num_frames / 2, abs=1)
    ramp = editing.time_warp(m, speed=np.linspace(0.5, 2.0, m.num_frames))
    assert ramp.fps == pytest.approx(m.fps)
    assert_written_cleanly(ramp)


@pytest.mark.parametrize("name", ["cmu_12_01.bvh", "games105_walk60.bvh", "bandai2_walk_elderly_004.bvh"])
@pytest.mark.parametrize("stretch", [1.25, 0.7])
def test_dtw_recovers_a_time_stretch(name, stretch):
    m = clip(name, 360)
    b = editing.time_warp(m, speed=1.0 / stretch)
    result = editing.dtw_align(m, b)
    assert np.all(np.diff(result.path, axis=0) >= 0)
    inner = slice(len(m) // 10, -len(m) // 10)  # the ends of a path may stall
    err = np.abs(result.source_times - stretch * m.times)[inner]
    assert np.median(err) < 1.0 * b.frame_time
    assert err.max() < 4.0 * b.frame_time
    assert result.aligned.num_frames == m.num_frames
    assert np.median(world_error(result.aligned, m)) < 0.01 * height(m)
    assert_written_cleanly(result.aligned)


def test_dtw_recovers_a_nonuniform_warp_across_frame_rates():
    m = clip("cmu_12_01.bvh")  # 120 fps
    end = (m.num_frames - 1) * m.frame_time
    keys = [(0.0, 0.0), (1.5, 1.0), (end, end + 0.5)]
    b = editing.time_warp(m, keys=keys, fps=50)  # a different frame rate as well
    result = editing.dtw_align(m, b)
    expected = np.interp(m.times, [s for s, _ in keys], [t for _, t in keys])
    from scipy.interpolate import PchipInterpolator

    expected = PchipInterpolator([t for _, t in keys], [s for s, _ in keys])
    # invert numerically: the output time at which b shows source time t
    grid = np.linspace(0, end + 0.5, 20001)
    truth = np.interp(m.times, expected(grid), grid)
    inner = slice(len(m) // 10, -len(m) // 10)
    assert np.median(np.abs(result.source_times - truth)[inner]) < 1.5 / 50


def test_biovision_offset_rule_is_kept():
    """Under offsets="add" the channels are written relative to the OFFSET again."""
    m = kinema.read_bvh(corpus_file("hyu_cse4020_sample-walk.bvh"), offsets="add")
    out = editing.resample(m, m.fps)
    assert out.offset_rule == "add"
    assert_same_motion(out, m)
    np.testing.assert_allclose(out.values[:, :3], m.values[:, :3], atol=1e-9)
    assert_written_cleanly(editing.time_warp(m, speed=0.7))


def test_dtw_refuses_tables_too_large_to_hold():
    m = clip("cmu_06_13.bvh")  # 4906 frames
    with pytest.raises(ValueError, match="resample"):
        editing.dtw_align(m, editing.concatenate([m, m]))


def _sakoe_chiba_paths(n: int, m: int, runs: int, diagonals: int) -> list[list[tuple[int, int]]]:
    """Every path from (0, 0) to (n - 1, m - 1) that keeps to Sakoe and Chiba's slope constraint P = diagonals / runs,
    enumerated: steps (1, 0), (0, 1), (1, 1); a step along an axis either continues a run along that axis shorter
    than ``runs``, or follows a diagonal step with ``diagonals`` diagonal steps since the last run (or no run yet)."""
    paths = []

    def walk(path, last_axis, run_length, since_run):  # a test's brute force: recursion over every step
        i, j = path[-1]
        if (i, j) == (n - 1, m - 1):
            paths.append(path)
            return
        if i + 1 < n and j + 1 < m:
            walk([*path, (i + 1, j + 1)], None, 0, since_run + 1)
        for axis, (di, dj) in enumerate([(1, 0), (0, 1)]):
            if i + di >= n or j + dj >= m:
                continue
            if last_axis == axis and run_length < runs:
                walk([*path, (i + di, j + dj)], axis, run_length + 1, 0)
            elif last_axis is None and since_run >= diagonals:
                walk([*path, (i + di, j + dj)], axis, 1, 0)

    walk([(0, 0)], None, 0, diagonals)  # free at the start
    return paths


@pytest.mark.parametrize("steps", [(1, 1), (2, 1), (1, 2), (3, 2)])
def test_dtw_with_a_slope_constraint_finds_the_cheapest_allowed_path(steps):
    """On small random cost matrices the DP's path is the cheapest of all the paths the constraint allows."""
    from kinema.editing.timing import dtw_path

    rng = np.random.default_rng(sum(steps))
    checked = refused = 0
    for _ in range(60):
        n, m = rng.integers(2, 8, size=2)
        cost = rng.random((n, m))
        allowed = _sakoe_chiba_paths(n, m, *steps)
        if not allowed:
            with pytest.raises(EditError, match="slope limit"):
                dtw_path(cost, steps)
            refused += 1
            continue
        costs = [sum(cost[c] for c in p) for p in allowed]
        path, total = dtw_path(cost, steps)
        assert total == pytest.approx(min(costs), rel=1e-12)
        assert [tuple(c) for c in path.tolist()] in allowed
        assert cost[tuple(path.T)].sum() == pytest.approx(total, rel=1e-12)
        checked += 1
    assert checked > 30 and refused > 0


@pytest.mark.parametrize("limit,steps", [(2.0, (1, 1)), (3.0, (2, 1)), (1.5, (1, 2)), (2.5, (3, 2)), (2.2, (1, 1))])
def test_slope_limits_as_sakoe_chiba_constraints(limit, steps):
    """P = n / m: at most m steps along one clip, then n diagonal ones; the largest slope 1 + m / n within the limit."""
    from kinema.editing.timing import slope_steps

    assert slope_steps(limit) == steps
    for bad in (1.1, np.inf, np.nan):
        with pytest.raises(EditError, match=f"the slope limit must be a number of at least 1.25, got {bad}"):
            slope_steps(bad)
