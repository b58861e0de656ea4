"""Skeleton and Motion: derived views, forward kinematics, motions built from transforms,
and round trip of generated skeletons and motions."""

from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import kinema
from kinema import Motion, Skeleton
from kinema import rotations as rot
from kinema.figure import Units, figure_height, guess_units, guess_up_axis
from kinema.skeleton import CHANNEL_NAMES

from .conftest import corpus_file


@pytest.fixture(scope="module")
def walk():
    return kinema.read_bvh(kinema.sample_path())


def naive_fk(motion, frame):
    """Textbook FK for one frame: T = J0 L1 J1 L2 J2 ..., as 4x4 matrices, one joint at a time."""
    skel = motion.skeleton
    local_r = motion.local_rotations()[frame]
    local_t = motion.local_translations()[frame]
    world = []
    for j, p in enumerate(skel.parents):
        link = np.eye(4)
        link[:3, 3] = local_t[j]  # L: the offset (with position channels)
        joint = np.eye(4)
        joint[:3, :3] = local_r[j]  # J: the joint's rotation
        world.append((world[p] if p >= 0 else np.eye(4)) @ link @ joint)
    return np.array(world)


def test_sample_is_the_cmu_walk(walk):
    assert walk.num_frames == 524 and walk.skeleton.num_joints == 31
    assert walk.fps == pytest.approx(120, rel=1e-3)
    assert walk.duration == pytest.approx(524 * 0.0083333)


def test_fk_matches_textbook_product(walk):
    pose = walk.world()
    for frame in (0, 100, 523):
        world = naive_fk(walk, frame)
        np.testing.assert_allclose(pose.positions[frame], world[:, :3, 3], atol=1e-9)
        np.testing.assert_allclose(pose.rotations[frame], world[:, :3, :3], atol=1e-12)
        ends = world[walk.skeleton.end_parents] @ np.append(walk.skeleton.end_offsets, np.ones((7, 1)), 1)[..., None]
        np.testing.assert_allclose(pose.end_positions[frame], ends[:, :3, 0], atol=1e-9)


def test_point_attached_to_a_link(walk):
    pose = walk.world()
    head = walk.skeleton.index("Head")
    end = list(walk.skeleton.end_parents).index(head)
    np.testing.assert_allclose(pose.point(head, walk.skeleton.end_offsets[end]), pose.end_positions[:, end], atol=1e-12)
    np.testing.assert_allclose(pose.point(head, [0, 0, 0]), pose.positions[:, head])
    t = pose.transforms()
    assert t.shape == (524, 31, 4, 4)
    np.testing.assert_allclose(t[..., :3, 3], pose.positions)


def test_views_do_not_copy_the_file_again(walk):
    assert walk.local_rotations().shape == (524, 31, 3, 3)
    q = walk.local_quaternions()
    assert q.shape == (524, 31, 4)
    np.testing.assert_allclose(rot.matrix_from_quat(q), walk.local_rotations(), atol=1e-12)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) > 0)
    np.testing.assert_array_equal(walk.root_translations(), walk.values[:, :3])
    np.testing.assert_array_equal(walk.euler("Hips"), walk.values[:, 3:6])


def test_posture_and_rest_pose(walk):
    p = walk.posture(10)
    assert p.num_frames == 1
    np.testing.assert_array_equal(p.values[0], walk.values[10])
    np.testing.assert_allclose(p.world().positions[0], walk.world().positions[10])
    rest = walk.rest_pose().world()
    skeleton_rest = walk.skeleton.rest_world()
    np.testing.assert_allclose(rest.positions[0], skeleton_rest.positions)
    np.testing.assert_allclose(rest.end_positions[0], skeleton_rest.end_positions)
    np.testing.assert_allclose(rest.rotations[0], np.broadcast_to(np.eye(3), (31, 3, 3)))
    with pytest.raises(IndexError):
        walk.posture(524)


def test_rest_pose_of_a_file_with_position_channels_on_every_joint(corpus):
    m = kinema.read_bvh(corpus_file("bandai1_bow_active_001.bvh"))
    np.testing.assert_allclose(m.rest_pose().world().positions[0], m.skeleton.rest_world().positions)


def test_with_local_round_trip_and_continuity(walk, tmp_path):
    # smooth rotations whose middle Euler angle passes beyond 90 degrees and whose
    # outer angles run past 180: scipy's canonical angles jump by 180 and 360 there
    t = np.linspace(0, 1, walk.num_frames)[:, None]
    curves = np.stack(
        [200 * t - 40 + np.arange(31), 160 * np.sin(3 * t + 0.01 * np.arange(31)), 500 * t + 0 * np.arange(31)], axis=-1
    )
    rotations = rot.matrix_from_euler(curves, "ZYX", degrees=True)
    edited = walk.with_local(rotations=rotations)
    np.testing.assert_allclose(edited.local_rotations(), rotations, atol=1e-9)
    np.testing.assert_array_equal(edited.values[:, :3], walk.values[:, :3])
    path = tmp_path / "edited.bvh"
    kinema.write_bvh(edited, path)
    again = kinema.read_bvh(path)
    np.testing.assert_allclose(again.world().positions, edited.world().positions, atol=1e-9)
    angles = again.values[:, 3:]
    assert np.abs(np.diff(angles, axis=0)).max() < 10  # no 180- or 360-degree jumps
    assert again.skeleton.channels == walk.skeleton.channels  # each joint's own order


def test_with_local_in_other_channel_orders(corpus):
    m = kinema.read_bvh(corpus_file("pybvh_bvh_test1.bvh"))  # four different rotation orders
    spin = rot.matrix_from_euler(
        np.stack([np.linspace(0, 540, m.num_frames)] * 3, axis=-1) * [1, 0, 0], "XYZ", degrees=True
    )
    rotations = spin[:, None] @ m.local_rotations()
    edited = m.with_local(rotations=rotations)
    np.testing.assert_allclose(edited.local_rotations(), rotations, atol=1e-9)
    assert edited.values[:, 3:].max() > 360 or edited.values[:, 3:].min() < -360  # unwrapped, not wrapped


def test_from_local(walk):
    built = Motion.from_local(walk.skeleton, walk.local_rotations(), walk.local_translations(), walk.frame_time)
    np.testing.assert_allclose(built.world().positions, walk.world().positions, atol=1e-9)
    still = Motion.from_local(walk.skeleton, walk.local_rotations()[:5])
    np.testing.assert_allclose(still.local_translations(), np.broadcast_to(walk.skeleton.offsets, (5, 31, 3)))


def test_slicing(walk):
    clip = walk[100:200]
    assert clip.num_frames == 100 and clip.frame_time == walk.frame_time
    np.testing.assert_array_equal(clip.values, walk.values[100:200])
    assert walk[[0, 5]].num_frames == 2


def test_up_axis_and_units_guesses(corpus):
    assert str(guess_up_axis(kinema.read_bvh(corpus_file("makehuman_walk1.bvh")))) == "+Z"
    assert str(guess_up_axis(kinema.read_bvh(corpus_file("cmu_01_01.bvh")))) == "+Y"
    m = kinema.read_bvh(corpus_file("games105_walk60.bvh"))
    assert guess_units(m) == Units("metres", 1.0)
    assert guess_units(kinema.read_bvh(corpus_file("ipi_default_ipi_rig.bvh"))).name == "centimetres"
    # the root stays on the ground while the hips walk away: measure from the hips
    assert str(guess_up_axis(kinema.read_bvh(corpus_file("bandai2_walk_elderly_004.bvh")))) == "+Y"
    lying = kinema.read_bvh(corpus_file("lafan1_bvhtools_test.bvh"))  # its rest pose lies down
    up = guess_up_axis(lying)
    assert np.ptp(lying.skeleton.rest_world().points()[:, up.axis]) < 10 < 150 < figure_height(lying, up)


def test_skeleton_validation():
    with pytest.raises(ValueError, match="precede"):
        Skeleton(("a", "b"), [1, -1], np.zeros((2, 3)), ((), ()))
    with pytest.raises(ValueError, match="unique"):
        Skeleton(("a", "a"), [-1, 0], np.zeros((2, 3)), ((), ()))
    with pytest.raises(ValueError, match="channels"):
        Skeleton(("a",), [-1], np.zeros((1, 3)), (("Wrotation",),))
    with pytest.raises(ValueError, match="values must be"):
        Motion(Skeleton(("a",), [-1], np.zeros((1, 3)), (("Xrotation",),)), np.zeros((3, 2)), 0.1)


# -- generated skeletons and motions round-trip through BVH ---------------------

names = st.text(alphabet=st.sampled_from("abcXYZ019_:-."), min_size=1, max_size=8)


@st.composite
def motions(draw):
    joints = draw(st.integers(1, 8))
    parents = [-1] + [draw(st.integers(-1, j - 1)) if j else -1 for j in range(1, joints)]
    # BVH lists joints depth first; build that order from the random tree
    kids = {j: [k for k in range(joints) if parents[k] == j] for j in range(-1, joints)}
    order = []
    stack = list(reversed(kids[-1]))
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    index = {j: n for n, j in enumerate(order)}
    parents = [index[parents[j]] if parents[j] >= 0 else -1 for j in order]
    joint_names = draw(st.lists(names, min_size=joints, max_size=joints, unique=True))
    channels = [tuple(draw(st.permutations(CHANNEL_NAMES))[: draw(st.integers(0, 6))]) for _ in range(joints)]
    floats = st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False)
    offsets = np.array(draw(st.lists(st.tuples(floats, floats, floats), min_size=joints, max_size=joints)))
    ends = sorted(draw(st.lists(st.integers(0, joints - 1), max_size=3)))
    end_names = [draw(st.sampled_from(["", "tip", "Site_end"])) for _ in ends]
    skeleton = Skeleton(joint_names, parents, offsets, channels, ends, np.ones((len(ends), 3)) * 0.5, end_names)
    frames = draw(st.integers(0, 5))
    values = np.array(
        draw(
            st.lists(
                st.lists(floats, min_size=skeleton.num_channels, max_size=skeleton.num_channels),
                min_size=frames,
                max_size=frames,
            )
        ),
        dtype=np.float64,
    ).reshape(frames, skeleton.num_channels)
    frame_time = draw(st.floats(1e-4, 1.0))
    return Motion(skeleton, values, frame_time)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(motions())
def test_generated_motions_round_trip_exactly(motion):
    buffer = io.StringIO()
    kinema.write_bvh(motion, buffer)
    again = kinema.parse_bvh(buffer.getvalue().encode(), strict=True)
    assert again.skeleton.names == motion.skeleton.names
    assert again.skeleton.channels == motion.skeleton.channels
    assert again.skeleton.end_names == motion.skeleton.end_names
    np.testing.assert_array_equal(again.skeleton.parents, motion.skeleton.parents)
    np.testing.assert_array_equal(again.skeleton.offsets, motion.skeleton.offsets)
    np.testing.assert_array_equal(again.skeleton.end_parents, motion.skeleton.end_parents)
    assert again.frame_time == motion.frame_time
    assert again.values.shape == motion.values.shape and np.array_equal(again.values, motion.values)


@pytest.mark.parametrize("threads", [1, 2])
def test_written_rows_are_every_value_exactly_whatever_each_block_holds(walk, threads):
    """Blocks of rows format on their threads with reused work arrays; Python's float() (not
    kinema's reader) must give back every value bit for bit, -0.0 and NaN included."""
    from kinema import _blocks

    rng = np.random.default_rng(5)
    frames, channels = 2 * _blocks.BLOCK + 777, walk.skeleton.num_channels
    kinds = [
        np.round(rng.uniform(-180, 180, frames), 4),
        np.rint(rng.normal(0, 50, frames)) * np.where(rng.random(frames) < 0.5, -1.0, 1.0) * 0.0,  # +-0
        np.round(rng.uniform(-9_999_999, 9_999_999, frames), 2),  # seven integer digits
        np.round(rng.normal(0, 1e-3, frames), 9),
        np.rint(rng.normal(0, 1e4, frames)),
    ]
    values = np.stack([kinds[c % len(kinds)] for c in range(channels)], axis=1)
    # the middle block needs Python's repr (17 significant digits, NaN, extremes); the others not
    middle = slice(_blocks.BLOCK, 2 * _blocks.BLOCK)
    values[middle, 5] = rng.normal(0, 1, _blocks.BLOCK)
    values[_blocks.BLOCK + 5, 7] = np.nan
    values[_blocks.BLOCK + 6, :3] = [1e-320, -1e300, 5e-324]
    motion = Motion(walk.skeleton, values, walk.frame_time)
    try:
        kinema.set_threads(threads)
        out = io.BytesIO()
        kinema.write_bvh(motion, out)
    finally:
        kinema.set_threads(None)
    text = out.getvalue().decode("ascii")
    rows = text[text.index("Frame Time:") :].splitlines()[1:]
    assert len(rows) == frames
    got = np.array([[float(token) for token in row.split()] for row in rows])
    same = (got == values) & (np.signbit(got) == np.signbit(values))
    assert np.all(same | (np.isnan(got) & np.isnan(values)))


def test_end_site_after_a_child_joint_keeps_its_place():
    data = b"""HIERARCHY
ROOT A
{
OFFSET 0 0 0
CHANNELS 3 Zrotation Xrotation Yrotation
JOINT B
{
OFFSET 0 1 0
CHANNELS 1 Xrotation
End Site
{
OFFSET 0 1 0
}
}
End Site tail
{
OFFSET 0 -1 0
}
}
MOTION
Frames: 1
Frame Time: 0.5
1 2 3 4
"""
    m = kinema.parse_bvh(data)
    assert list(m.skeleton.end_parents) == [1, 0] and m.skeleton.end_names == ("", "tail")
    buffer = io.StringIO()
    kinema.write_bvh(m, buffer)
    again = kinema.parse_bvh(buffer.getvalue().encode())
    assert list(again.skeleton.end_parents) == [1, 0] and again.skeleton.end_names == ("", "tail")


def test_end_effectors_are_the_joints_with_end_sites(walk):
    names = [walk.skeleton.names[j] for j in walk.skeleton.end_effectors]
    assert names == ["LeftToeBase", "RightToeBase", "Head", "LeftHandIndex1", "LThumb", "RightHandIndex1", "RThumb"]
