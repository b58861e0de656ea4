"""Blending, transitions and concatenation on real corpus clips."""

from __future__ import annotations

import numpy as np
import pytest

from kinema import editing
from kinema.editing.root import body_transform, up_vector
from kinema.errors import EditError

from ._editing_support import (
    CLIPS,
    assert_same_motion,
    assert_written_cleanly,
    clip,
    ground_of,
    height,
    hip_heading,
    twist,
    world_error,
)


@pytest.mark.parametrize("name", CLIPS)
@pytest.mark.parametrize("method", ["slerp", "average"])
def test_weight_zero_or_one_returns_an_input(name, method):
    m = clip(name, 300)
    other = editing.time_warp(m, speed=0.8)[: m.num_frames]  # the same skeleton, other postures
    assert_same_motion(editing.blend([m, other], [1.0, 0.0], method=method), m)
    assert_same_motion(editing.blend([m, other], [0.0, 1.0], method=method), other)
    three = editing.blend([m, other, editing.mirror(m)], [0.0, 1.0, 0.0], method=method)
    assert_same_motion(three, other)


@pytest.mark.parametrize("method", ["slerp", "average"])
def test_half_blend_lies_between_the_inputs(method):
    a = clip("cmu_12_01.bvh", 300)
    b = editing.mirror(a)
    mid = editing.blend([a, b], [0.5, 0.5], method=method)
    qa, qb, qm = (m.local_quaternions()[:, 1:] for m in (a, b, mid))  # below the root (mixed in the body frame)
    # the blended rotation is halfway: equal angles to both inputs
    ang = lambda p, q: 2 * np.arccos(np.clip(np.abs(np.sum(p * q, axis=-1)), 0, 1))  # noqa: E731
    np.testing.assert_allclose(ang(qm, qa), ang(qm, qb), atol=1e-6 if method == "slerp" else 0.05)
    up = up_vector(a)
    # the root's height is the mean height; its path on the ground starts between the two starts
    np.testing.assert_allclose(mid.root_translations() @ up, 0.5 * (a.root_translations() + b.root_translations()) @ up)
    g = ground_of(mid.root_translations()[0], up)
    np.testing.assert_allclose(g, 0.5 * ground_of(a.root_translations()[0] + b.root_translations()[0], up), atol=1e-9)
    assert_written_cleanly(mid)


@pytest.mark.parametrize("name", ["games105_walk60.bvh", "cmu_12_01.bvh", "bandai2_walk_elderly_004.bvh"])
@pytest.mark.parametrize("method", ["slerp", "average"])
def test_blending_a_clip_with_itself_turned_and_moved_is_the_clip(name, method):
    """The clips are mixed in the body's ground frame: a copy walking elsewhere in another direction
    changes where the blend walks, not how (averaging world positions would slide, turning the path)."""
    a = clip(name, 240)
    u = up_vector(a)
    h = height(a)
    b = editing.rotate(editing.translate(a, 0.8 * h * (np.ones(3) - u)), 110.0)
    mid = editing.blend([a, b], [0.5, 0.5], method=method)
    # the same motion, rigidly moved: every frame's joints at the same distances from the first frame's body
    pa, pm = a.world().positions, mid.world().positions
    da = np.linalg.norm(pa - pa[:1, :1], axis=-1)
    dm = np.linalg.norm(pm - pm[:1, :1], axis=-1)
    np.testing.assert_allclose(dm, da, atol=1e-6 * h)
    # it starts halfway between the two starts, turned halfway (55 degrees) from the first
    q0, p0 = body_transform(a, a.local_quaternions()[:1], a.local_translations()[:1])
    q1, p1 = body_transform(mid, mid.local_quaternions()[:1], mid.local_translations()[:1])
    _, pb = body_transform(b, b.local_quaternions()[:1], b.local_translations()[:1])
    np.testing.assert_allclose(ground_of(p1, u), ground_of(0.5 * (p0 + pb), u), atol=1e-9 * h)
    assert twist(q1, u)[0] - twist(q0, u)[0] == pytest.approx(np.radians(55.0), abs=1e-9)
    # with align_root it starts where and as the first clip does: the first clip itself
    assert_same_motion(editing.blend([a, b], [0.5, 0.5], method=method, align_root=True), a, tol=1e-8)


@pytest.mark.parametrize("name", ["cmu_12_01.bvh", "perfume_ofxBvh_perfume.bvh", "pybvh_bvh_test1.bvh"])
def test_blending_clips_of_other_frame_rates_works_by_time(name):
    """A clip blended with itself at another frame rate (47 fps, not 60) is itself."""
    m = clip(name, 240)
    other = editing.resample(m, 47.0, translation="cubic")
    out = editing.blend([m, other], [0.5, 0.5])
    assert out.fps == pytest.approx(m.fps)
    n = out.num_frames
    assert n >= m.num_frames - m.fps / 47 - 1
    assert np.median(world_error(out, m[:n])) < 0.01 * height(m)
    # duration alignment: a slowed-down copy at another rate blends back onto the original
    slow = editing.time_warp(m, speed=0.75, fps=47.0)
    out = editing.blend([m, slow], [0.5, 0.5], align="duration")
    assert out.num_frames == m.num_frames
    assert np.median(world_error(out, m)) < 0.01 * height(m)


def test_dtw_alignment_before_blending():
    m = clip("games105_walk60.bvh")
    end = (m.num_frames - 1) * m.frame_time
    warped = editing.time_warp(m, keys=[(0, 0), (0.5 * end, 0.3 * end), (end, end)], fps=30)
    plain = editing.blend([m, warped], [0.5, 0.5], align="duration")
    aligned = editing.blend([m, warped], [0.5, 0.5], align="dtw")
    assert np.median(world_error(aligned, m)) < 0.5 * np.median(world_error(plain, m))


def test_blend_rejects_other_skeletons_and_bad_weights():
    a, b = clip("cmu_12_01.bvh", 50), clip("games105_walk60.bvh", 50)
    with pytest.raises(ValueError, match="skeleton"):
        editing.blend([a, b])
    with pytest.raises(ValueError, match="non-negative with a positive sum on every frame"):
        editing.blend([a, a], [0.0, 0.0])
    with pytest.raises(ValueError, match="blend needs two or more motions"):
        editing.blend([a])


def _seam_report(out, a_len, b, frames):
    """Per-frame root travel and heading change around the seam, and the clips' own largest."""
    up = up_vector(out)
    q, t = body_transform(out, out.local_quaternions(), out.local_translations())
    travel = np.linalg.norm(np.diff(ground_of(t, up), axis=0), axis=1)
    turn = np.abs(np.diff(twist(q, up)))
    return travel, turn


@pytest.mark.parametrize(
    "first,second",
    [
        ("cmu_12_01.bvh", "cmu_05_02.bvh"),
        ("games105_walk60.bvh", "games105_walk60.bvh"),
        ("bandai2_walk_elderly_004.bvh", "bandai2_walk_elderly_004.bvh"),
    ],
)
@pytest.mark.parametrize("frames", [0, 20])
def test_concatenation_has_no_jump_at_the_seam(first, second, frames):
    a = clip(first, 300)
    b = editing.rotate(editing.translate(clip(second)[40:300], [50.0, 0.0, -30.0]), 70.0)  # elsewhere, turned
    out = editing.concatenate([a, b], blend=frames)
    assert out.num_frames == a.num_frames + b.num_frames - frames
    travel, turn = _seam_report(out, a.num_frames, b, frames)
    own_travel = max(_seam_report(m, 0, None, 0)[0].max() for m in (a, b))
    own_turn = max(_seam_report(m, 0, None, 0)[1].max() for m in (a, b))
    seam = slice(a.num_frames - frames - 2, a.num_frames + 2)
    # without a window the seam step is one frame of a's own motion; a cross-fade's steps and turns
    # are mixes of both clips' own
    assert travel[seam].max() <= own_travel * (1 + 1e-9) + 1e-9
    assert turn[seam].max() <= own_turn * (1 + 1e-9) + 1e-9
    # away from the seam the second clip moves exactly as before (a rigid move on the ground)
    tail = out[a.num_frames + 5 :]
    b_tail = b[5 + frames :].replace(skeleton=a.skeleton)  # the result is on the first clip's skeleton
    rel = tail.world().positions - tail.world().positions[:, :1]
    rel_b = b_tail.world().positions - b_tail.world().positions[:, :1]
    np.testing.assert_allclose(np.linalg.norm(rel, axis=-1), np.linalg.norm(rel_b, axis=-1), atol=1e-6 * height(a))
    assert_written_cleanly(out)


def test_concatenation_continues_position_and_heading():
    a = clip("games105_walk60.bvh")
    b = editing.rotate(clip("games105_walk60.bvh"), 120.0)
    out = editing.concatenate([a, b])
    up = up_vector(a)
    thighs = a.skeleton.index("lHip"), a.skeleton.index("rHip")
    h = hip_heading(out.world().positions, *thighs, up_axis=1)
    k = a.num_frames
    ha = hip_heading(a.world().positions, *thighs, up_axis=1)
    # b's first frame continues a's last step and turn (the way the hips face)
    assert h[k] - h[k - 1] == pytest.approx(ha[-1] - ha[-2], abs=1e-9)
    g = ground_of(out.root_translations(), up)
    ga = ground_of(a.root_translations(), up)
    assert np.linalg.norm(g[k] - g[k - 1]) == pytest.approx(np.linalg.norm(ga[-1] - ga[-2]), abs=1e-9)


def test_transition_crossfades_from_a_to_b():
    a, b = clip("cmu_12_01.bvh", 240), clip("cmu_05_02.bvh", 240)
    out = editing.transition(a, b, 40)
    assert out.num_frames == 440
    np.testing.assert_allclose(out.local_rotations()[:200], a.local_rotations()[:200], atol=1e-9)
    # after the window: b's postures (local rotations below the root are untouched by root alignment)
    np.testing.assert_allclose(out.local_rotations()[240:, 1:], b.local_rotations()[40:, 1:], atol=1e-9)
    assert_written_cleanly(out)


def test_same_rig_with_another_joint_order_and_frame_rate():
    """games105's walk (60 fps), run (60 fps) and walk_forward (100 fps) list their joints in other orders."""
    walk, run = clip("games105_walk60.bvh"), clip("games105_run_forward.bvh")
    fwd = clip("games105_walk_forward.bvh")
    assert walk.skeleton.names != run.skeleton.names
    perm = [fwd.skeleton.names.index(n) for n in walk.skeleton.names]
    out = editing.blend([walk, fwd], [0.0, 1.0])  # fwd's postures, on walk's skeleton and frame rate
    assert out.fps == pytest.approx(walk.fps)
    want = editing.resample(fwd, walk.fps)
    n = min(out.num_frames, want.num_frames)
    np.testing.assert_allclose(out.world().positions[:n], want.world().positions[:n, perm], atol=1e-9 * height(fwd))
    tr = editing.transition(walk, run, 15)
    assert tr.num_frames == walk.num_frames + run.num_frames - 15
    travel, turn = _seam_report(tr, walk.num_frames, run, 15)
    own = max(_seam_report(m, 0, None, 0)[0].max() for m in (walk, run))
    assert travel[walk.num_frames - 20 : walk.num_frames + 2].max() <= own * (1 + 1e-9)
    assert_written_cleanly(tr)
    with pytest.raises(EditError, match="needs a speed-up of 0.328, beyond the slope limit of 2"):
        editing.dtw_align(walk, fwd)  # 3.02 s onto 0.99 s: slower than half speed
    aligned = editing.dtw_align(walk, fwd, slope_limit=3.5)
    assert aligned.aligned.num_frames == walk.num_frames
