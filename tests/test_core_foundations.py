"""The core's one way of doing things: one FK for every input form, read-only motions,
skeleton equality, the up-axis value type, and the thread policy."""

from __future__ import annotations

import subprocess
import sys
import threading
import warnings

import numpy as np
import pytest

import kinema
from kinema import Motion, Skeleton, UpAxis, _blocks
from kinema import rotations as rot
from kinema.figure import up_axis


@pytest.fixture(scope="module")
def walk():
    return kinema.read_bvh(kinema.sample_path())


# -- forward kinematics ------------------------------------------------------------


def test_fk_of_quaternions_matrices_and_motion_agree(walk):
    skel = walk.skeleton
    ends = {"end_parents": skel.end_parents, "end_offsets": skel.end_offsets}
    want = walk.world()
    by_matrix = kinema.forward_kinematics(skel.parents, walk.local_rotations(), walk.local_translations(), **ends)
    by_quat = kinema.forward_kinematics(skel.parents, walk.local_quaternions(), walk.local_translations(), **ends)
    for pose in (by_matrix, by_quat):
        np.testing.assert_allclose(pose.positions, want.positions, atol=1e-9)
        np.testing.assert_allclose(pose.rotations, want.rotations, atol=1e-12)
        np.testing.assert_allclose(pose.end_positions, want.end_positions, atol=1e-9)
    # End Sites are points fixed in their joints' frames
    np.testing.assert_allclose(want.end_positions, want.point(skel.end_parents, skel.end_offsets), atol=1e-9)


def test_fk_matches_scipy_composition_and_broadcasts():
    rng = np.random.default_rng(0)
    parents = np.array([-1, 0, 1, 1, 3, -1, 5])
    local = rng.normal(size=(4, 5, len(parents), 4))
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    trans = rng.normal(size=(len(parents), 3))  # no leading axes: broadcast against the rotations'
    pose = kinema.forward_kinematics(parents, local, trans)
    assert pose.positions.shape == (4, 5, len(parents), 3) and pose.rotations.shape == (4, 5, len(parents), 3, 3)
    from scipy.spatial.transform import Rotation

    for a, b in [(0, 0), (3, 4)]:
        world_r, world_p = [], []
        for j, p in enumerate(parents):
            r = Rotation.from_quat(np.roll(local[a, b, j], -1))
            if p < 0:
                world_r.append(r)
                world_p.append(trans[j])
            else:
                world_p.append(world_p[p] + world_r[p].apply(trans[j]))
                world_r.append(world_r[p] * r)
        np.testing.assert_allclose(pose.positions[a, b], world_p, atol=1e-12)
        np.testing.assert_allclose(pose.rotations[a, b], [r.as_matrix() for r in world_r], atol=1e-12)


def test_fk_of_no_frames_and_of_many_blocks(walk):
    empty = walk[0:0].world()
    assert empty.positions.shape == (0, walk.skeleton.num_joints, 3)
    long = walk[np.arange(5000) % walk.num_frames]  # more than one block of frames
    np.testing.assert_allclose(long.world().positions[4999], walk.world().positions[4999 % walk.num_frames])


def _mixed_skeleton() -> Skeleton:
    """Every kind of joint the Euler decoding groups: orders of 3, 2 and 1 axes, a joint
    without channels, an order shared by joints that are not neighbours, position channels
    on a root and on a child, two roots, End Sites."""
    channels = (
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
        ("Xrotation", "Yrotation", "Zrotation"),
        ("Zrotation", "Yrotation", "Xrotation"),
        (),
        ("Zrotation", "Xrotation", "Yrotation"),
        ("Yrotation",),
        ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation"),
        ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"),
    )
    offsets = np.random.default_rng(3).normal(size=(len(channels), 3))
    return Skeleton(
        tuple("abcdefgh"), [-1, 0, 1, 2, 0, 4, 5, -1], offsets, channels, [3, 6, 7], [[0, 1, 0], [1, 0, 0], [0, 0, 1]]
    )


@pytest.mark.parametrize("threads", [1, 2])
def test_fk_of_many_blocks_matches_scipy_at_every_block_seam(threads):
    """Blocks reuse their thread's work arrays: nothing of one block may leak into the next
    (the last block is shorter), whatever the channel layout."""
    from kinema.kinematics import FK_BLOCK

    skel = _mixed_skeleton()
    frames = 2 * FK_BLOCK + 301
    rng = np.random.default_rng(4)
    values = rng.uniform(-180, 180, (frames, skel.num_channels))
    motion = Motion(skel, values, 1 / 30)
    try:
        kinema.set_threads(threads)
        pose = motion.world()
    finally:
        kinema.set_threads(None)
    from scipy.spatial.transform import Rotation

    for f in [0, 1, FK_BLOCK - 1, FK_BLOCK, 2 * FK_BLOCK - 1, 2 * FK_BLOCK, frames - 1]:
        world_r, world_p, col = [], [], 0
        for j, p in enumerate(skel.parents):
            names = skel.channels[j]
            row = values[f, col : col + len(names)]
            col += len(names)
            t = skel.offsets[j].copy()
            axes = "".join(n[0] for n in names if n.endswith("rotation"))
            for n, v in zip(names, row):
                if n.endswith("position"):
                    t["XYZ".index(n[0])] = v
            angles = [v for n, v in zip(names, row) if n.endswith("rotation")]
            r = Rotation.from_euler(axes, [angles], degrees=True)[0] if axes else Rotation.identity()  # one rotation
            world_p.append(t if p < 0 else world_p[p] + world_r[p].apply(t))
            world_r.append(r if p < 0 else world_r[p] * r)
        np.testing.assert_allclose(pose.positions[f], world_p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(pose.rotations[f], [r.as_matrix() for r in world_r], rtol=0, atol=1e-14)
        tips = [world_p[j] + world_r[j].apply(np.array(o)) for j, o in zip(skel.end_parents, skel.end_offsets)]
        np.testing.assert_allclose(pose.end_positions[f], tips, rtol=0, atol=1e-12)


# -- motions and skeletons ------------------------------------------------------------


def test_motions_are_read_only_and_derived_motions_cannot_change_their_parent(walk):
    before = walk.values.copy()
    for derived in (walk[10:20], walk.posture(3), walk.replace(frame_time=0.01), walk[[1, 2]], walk.rest_pose()):
        with pytest.raises(ValueError, match="read-only"):
            derived.values[0, 0] = 1e6
    with pytest.raises(ValueError, match="read-only"):
        walk.values[0, 0] = 1e6
    np.testing.assert_array_equal(walk.values, before)
    # a writable array handed to the constructor is copied: later writes to it do not reach the motion
    mine = walk.values.copy()
    m = Motion(walk.skeleton, mine, walk.frame_time)
    mine[0, 0] = 1e6
    assert m.values[0, 0] == before[0, 0]


def test_the_rest_pose_is_computed_once_read_only_and_is_the_sum_of_offsets(walk):
    """A skeleton is immutable, so its rest pose is kept and shared; nobody may change it for the rest.
    Each joint stands at the sum of the OFFSETs down its chain (no rotation: the rest pose's definition)."""
    s = walk.skeleton
    rest = s.rest_world()
    assert s.rest_world() is rest
    for array in (rest.positions, rest.rotations, rest.end_positions):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0
    summed = np.array([s.offsets[s.chain(j)].sum(axis=0) for j in range(len(s))])
    np.testing.assert_allclose(rest.positions, summed, atol=1e-12)
    np.testing.assert_allclose(rest.end_positions, summed[s.end_parents] + s.end_offsets, atol=1e-12)
    np.testing.assert_array_equal(rest.rotations, np.broadcast_to(np.eye(3), rest.rotations.shape))


@pytest.mark.parametrize("frame_time", [0.0, -0.01, float("nan"), float("inf")])
def test_frame_time_must_be_positive(walk, frame_time):
    with pytest.raises(ValueError, match="frame_time"):
        Motion(walk.skeleton, walk.values, frame_time)


def test_a_bvh_frame_time_of_zero_is_a_clear_error(tmp_path):
    text = open(kinema.sample_path()).read().replace("Frame Time: .0083333", "Frame Time: 0")
    path = tmp_path / "zero.bvh"
    path.write_text(text)
    with pytest.raises(kinema.BVHError, match="positive frame time"):
        kinema.read_bvh(path)


def test_skeletons_with_equal_contents_compare_equal(walk):
    again = kinema.read_bvh(kinema.sample_path()).skeleton
    assert again is not walk.skeleton and again == walk.skeleton and hash(again) == hash(walk.skeleton)
    assert len({again, walk.skeleton}) == 1
    s = walk.skeleton
    moved = Skeleton(s.names, s.parents, s.offsets + 1.0, s.channels, s.end_parents, s.end_offsets, s.end_names)
    assert moved != s
    assert s != "not a skeleton"


# -- the up axis ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "axis", "sign"), [("y", 1, 1), ("+Y", 1, 1), ("-z", 2, -1), (" Z ", 2, 1), ("x", 0, 1)]
)
def test_up_axis_parses_in_one_place(text, axis, sign):
    up = UpAxis.parse(text)
    assert (up.axis, up.sign) == (axis, sign)
    assert UpAxis.parse(str(up)) == up and UpAxis.parse(up) is up
    np.testing.assert_array_equal(up.vector, sign * np.eye(3)[axis])


@pytest.mark.parametrize("text", ["", "w", "+", "xy", "++y", "up"])
def test_bad_up_axes_are_refused(text):
    with pytest.raises(ValueError, match="x, y or z"):
        UpAxis.parse(text)


@pytest.mark.parametrize("a", ["+x", "-x", "+y", "-y", "+z", "-z"])
@pytest.mark.parametrize("b", ["+y", "+z"])
def test_rotation_to_turns_one_axis_into_another(a, b):
    r = UpAxis.parse(a).rotation_to(b)
    np.testing.assert_allclose(r @ UpAxis.parse(a).vector, UpAxis.parse(b).vector, atol=1e-12)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_up_axis_given_or_guessed(walk):
    assert up_axis(walk, "z") == UpAxis(2)
    assert up_axis(walk, None) == up_axis(walk, "auto") == kinema.guess_up_axis(walk)


# -- threads -------------------------------------------------------------------------


def _kinema_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("kinema")]


def test_threads_come_from_one_shared_pool(walk):
    long = walk[np.arange(8000) % walk.num_frames]
    try:
        kinema.set_threads(1)
        serial = long.world().positions
        assert kinema.get_threads() == 1
        kinema.set_threads(2)
        parallel = long.world().positions
        np.testing.assert_array_equal(serial, parallel)
        names = {t.name for t in _kinema_threads()}
        assert 1 <= len(names) <= 2
        long.world()
        assert {t.name for t in _kinema_threads()} == names  # the same pool again, no new threads
    finally:
        kinema.set_threads(None)


def test_scratch_arrays_are_reused_in_one_thread_and_never_shared_between_threads():
    scratch = _blocks.Scratch()
    a = scratch.array("x", (3, 100))
    b = scratch.array("x", (2, 50))  # smaller: the same memory
    assert np.shares_memory(a, b) and b.flags.c_contiguous
    assert not np.shares_memory(a, scratch.array("y", (3, 100)))  # another name
    assert scratch.array("z", (4,), np.int32).dtype == np.int32
    other = []
    worker = threading.Thread(target=lambda: other.append(scratch.array("x", (3, 100))))
    worker.start()
    worker.join()
    assert not np.shares_memory(a, other[0])
    assert not np.shares_memory(a, _blocks.Scratch().array("x", (3, 100)))  # another call's scratch


def test_nested_block_work_runs_in_the_calling_pool_thread():
    try:
        kinema.set_threads(2)
        inner = list(_blocks.map_blocks(lambda a, b: sum(_blocks.map_blocks(lambda c, d: d - c, 5000)), 5000))
        assert inner == [5000, 5000, 5000]
    finally:
        kinema.set_threads(None)


def _run(code: str, **env: str) -> subprocess.CompletedProcess:
    import os

    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **env}, timeout=120
    )


@pytest.mark.skipif(not hasattr(__import__("os"), "sched_setaffinity"), reason="needs Linux CPU affinity")
def test_default_threads_follow_the_cpus_this_process_may_use():
    code = (
        "import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]}); "
        "import kinema; print(kinema.get_threads())"
    )
    proc = _run(code, KINEMA_THREADS="")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "1"


def test_kinema_threads_setting_and_bad_values():
    proc = _run("import kinema; print(kinema.get_threads())", KINEMA_THREADS="3")
    assert proc.stdout.strip() == "3", proc.stderr
    bad = _run("import kinema; kinema.get_threads()", KINEMA_THREADS="many")
    assert bad.returncode != 0 and "KINEMA_THREADS must be a whole number" in bad.stderr
    with pytest.raises(ValueError):
        kinema.set_threads(0)


def test_one_thread_means_no_threads_at_all(walk):
    code = (
        "import threading, numpy as np, kinema; m = kinema.read_bvh(kinema.sample_path()); "
        "m[np.arange(9000) % m.num_frames].world(); "
        "print(sorted(t.name for t in threading.enumerate()))"
    )
    proc = _run(code, KINEMA_THREADS="1")
    assert proc.returncode == 0, proc.stderr
    assert "kinema" not in proc.stdout


def test_importing_kinema_changes_no_global_state():
    code = (
        "import signal, sys, warnings, numpy, scipy.spatial, scipy.interpolate, scipy.optimize; "
        "before = (list(warnings.filters), sys.excepthook, signal.getsignal(2)); "
        "import kinema, kinema.editing; after = (list(warnings.filters), sys.excepthook, signal.getsignal(2)); "
        "print(before == after)"
    )
    proc = _run(code)
    assert proc.stdout.strip() == "True", proc.stderr


def test_reading_and_fk_leave_warning_filters_alone(walk):
    before = list(warnings.filters)
    kinema.read_bvh(kinema.sample_path()).world()
    assert list(warnings.filters) == before


def test_euler_helpers_reject_what_rotations_reject():
    with pytest.raises(ValueError, match="Euler order"):
        rot.quat_from_euler([1.0, 2.0], "QZ")
