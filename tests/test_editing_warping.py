"""Motion warping (Witkin and Popovic 1995) on real corpus clips."""

from __future__ import annotations

import numpy as np
import pytest

import kinema
from kinema import editing
from kinema.editing import Key
from kinema.editing.mirror import mirror_pairs

from ._editing_support import CLIPS, assert_written_cleanly, clip, height

# (clip, hand or wrist joint, foot or ankle joint)
LIMBS = {
    "cmu_12_01.bvh": ("RightHand", "LeftFoot"),
    "games105_walk60.bvh": ("rWrist", "lAnkle"),
    "perfume_ofxBvh_perfume.bvh": ("RightWrist", "LeftAnkle"),
    "pybvh_bvh_test1.bvh": ("RightHand", "LeftFoot"),
    "bandai2_walk_elderly_004.bvh": ("Hand_R", "Foot_L"),
    "mocopi_MCPM_20230806_154241.BVH": ("r_hand", "l_foot"),
}


def _keys(m, hand, foot):
    """A whole posture borrowed from elsewhere, two single-joint world targets (one pair close in time)."""
    n = m.num_frames
    pos = m.world().positions
    h = height(m)
    sk = m.skeleton
    fh, ff, fp = n // 4, n // 4 + 3, (2 * n) // 3
    jh, jf = sk.index(hand), sk.index(foot)
    return [
        Key.whole(fp, m.posture(min(fp + n // 6, n - 1))),
        Key.at(fh, hand, pos[fh, jh] + np.array([0.08, 0.05, -0.04]) * h),
        Key.at(ff, foot, pos[ff, jf] + np.array([0.0, 0.06, 0.03]) * h),
    ]


def _missing(m, names):
    missing = [n for n in names if n not in m.skeleton.names]
    if missing:
        pytest.skip(f"joint names {missing} not in this rig: {m.skeleton.names}")


@pytest.mark.parametrize("name", CLIPS)
def test_warped_motion_hits_every_key_and_keeps_the_rest(name):
    m = clip(name, 400)
    hand, foot = LIMBS[name]
    _missing(m, (hand, foot))
    keys = _keys(m, hand, foot)
    radius = 0.4
    out = editing.motion_warp(m, keys, radius=radius)
    h = height(m)
    pos, orig = out.world().positions, m.world().positions
    for key in keys:
        if key.posture is not None:
            want = key.posture.world().positions[0]
            np.testing.assert_array_less(np.abs(pos[key.frame] - want), 1e-6 * h)
        else:
            j = m.skeleton.index(key.joint)
            np.testing.assert_array_less(np.abs(pos[key.frame, j] - key.position), 1e-6 * h)
    # the keys changed the motion near them ...
    assert np.abs(pos - orig).max() > 0.03 * h
    # ... and not at all farther than the radius from every key
    frames = np.arange(m.num_frames)
    far = np.all(np.abs(frames[:, None] - np.array([k.frame for k in keys])[None]) >= radius * m.fps, axis=1)
    assert far.sum() > m.num_frames // 4
    np.testing.assert_allclose(pos[far], orig[far], rtol=0, atol=1e-9 * h)
    np.testing.assert_allclose(out.local_rotations()[far], m.local_rotations()[far], rtol=0, atol=1e-9)
    assert_written_cleanly(out)


def test_displacement_is_smooth_and_keeps_detail():
    """Warping adds a smooth curve: the original's frame-to-frame detail survives near the keys."""
    m = clip("cmu_12_01.bvh")
    hand = m.skeleton.index("RightHand")
    target = m.world().positions[200, hand] + np.array([0.0, 3.0, 2.0])
    out = editing.motion_warp(m, [Key.at(200, "RightHand", target)], radius=0.5)
    diff = out.world().positions[:, hand] - m.world().positions[:, hand]
    # the displacement's second difference is small next to the motion's own
    own = np.abs(np.diff(m.world().positions[:, hand], 2, axis=0)).max()
    assert np.abs(np.diff(diff, 2, axis=0)).max() < 0.2 * own
    assert np.linalg.norm(diff[200]) == pytest.approx(np.linalg.norm([0, 3, 2]), rel=1e-6)


def test_local_joint_keys_set_that_joint_only():
    m = clip("xia_neutral_01_000.bvh")
    j = m.skeleton.index("LeftArm")
    q = m.local_quaternions()[250, j]
    out = editing.motion_warp(m, [Key.local(60, "LeftArm", rotation=q)], radius=0.3)
    np.testing.assert_allclose(np.abs(np.sum(out.local_quaternions()[60, j] * q)), 1.0, atol=1e-12)
    others = np.delete(np.arange(m.skeleton.num_joints), j)
    np.testing.assert_allclose(out.local_rotations()[:, others], m.local_rotations()[:, others], atol=1e-9)


def test_both_feet_at_one_frame_and_mirrored_rig():
    """Several position keys at one frame are solved together; works on a mirrored copy too."""
    m = editing.mirror(clip("cmu_12_01.bvh", 300))
    pos = m.world().positions
    perm = mirror_pairs(m.skeleton)
    lf = m.skeleton.index("LeftFoot")
    keys = [
        Key.at(150, "LeftFoot", pos[150, lf] + [0, 2, 0]),
        Key.at(150, int(perm[lf]), pos[150, perm[lf]] + [0, 1, 1]),
    ]
    out = editing.motion_warp(m, keys)
    got = out.world().positions[150]
    assert np.abs(got[lf] - keys[0].position).max() < 1e-6 * height(m)
    assert np.abs(got[perm[lf]] - keys[1].position).max() < 1e-6 * height(m)


def test_bad_keys_are_refused():
    m = clip("cmu_12_01.bvh", 100)
    with pytest.raises(ValueError, match="outside"):
        editing.motion_warp(m, [Key.whole(500, m.posture(0))])
    with pytest.raises(ValueError, match="same"):
        editing.motion_warp(m, [Key.whole(10, m.posture(0)), Key.whole(10, m.posture(1))])
    with pytest.raises(KeyError, match="no joint named 'Nope'"):
        editing.motion_warp(m, [Key.at(10, "Nope", [0, 0, 0])])
    unchanged = editing.motion_warp(m, [])  # no keys: the same motion (motions are read-only, so sharing is safe)
    np.testing.assert_array_equal(unchanged.values, m.values)
    assert not unchanged.values.flags.writeable


def test_out_of_reach_target_warns_and_comes_closest():
    m = clip("games105_walk60.bvh", 120)
    j = m.skeleton.index("rWrist")
    far = m.world().positions[60, j] + np.array([0.0, 10.0, 0.0]) * height(m)
    with pytest.warns(UserWarning, match="out of reach"):
        out = editing.motion_warp(m, [Key.at(60, "rWrist", far)])
    before = np.linalg.norm(m.world().positions[60, j] - far)
    assert np.linalg.norm(out.world().positions[60, j] - far) < before - 0.1 * height(m)


def test_frames_beyond_every_key_keep_their_numbers():
    m = kinema.read_bvh(kinema.sample_path())
    hand = m.skeleton.index("LeftHand")
    target = m.world().positions[200, hand] + [0.0, 2.0, 0.0]
    out = editing.motion_warp(m, [editing.Key.at(200, "LeftHand", target)], radius=0.3)
    changed = np.flatnonzero(np.abs(out.values - m.values).max(axis=1) > 0)
    reach = 0.3 * m.fps
    assert changed.min() > 200 - reach - 1 and changed.max() < 200 + reach + 1  # bit for bit outside
    np.testing.assert_allclose(out.world().positions[200, hand], target, atol=1e-6 * 30)


@pytest.mark.parametrize("key", [Key(5, position=np.zeros(3)), Key(5, rotation=np.array([1.0, 0, 0, 0])), Key(5)])
def test_a_key_without_a_joint_or_posture_is_one_clear_error(key):
    m = kinema.read_bvh(kinema.sample_path())[:50]
    with pytest.raises(kinema.EditError, match="a key needs a posture, or a joint"):
        editing.motion_warp(m, [key])
