"""Augmentation (kinema.datasets.augment): reproducible from a seed, pure, and each copy what its definition
says, checked on world positions (the core's forward kinematics, which the corpus tests hold to Blender's)
against the geometry written here: a reflection, a turn (scipy), linear interpolation (numpy), a shift."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kinema
from kinema.datasets import augment
from kinema.datasets.augment import Recipe, copy_seed, parse_recipe
from kinema.errors import DatasetError
from kinema.figure import guess_units

from .conftest import corpus_file

pytestmark = pytest.mark.filterwarnings("ignore::kinema.BVHWarning")

RANDOM = ("rotate", "speed", "translate", "noise", "drop")


@pytest.fixture(scope="module")
def walk():
    return kinema.read_bvh(corpus_file("cmu_12_01.bvh"))


@pytest.mark.parametrize("name", RANDOM)
def test_same_seed_same_clip_other_seed_other_clip(walk, name):
    fn = augment.AUGMENTATIONS[name]
    before = walk.values.copy()
    a, pa = fn(walk, 1234)
    b, pb = fn(walk, 1234)
    c, pc = fn(walk, 99)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.frame_time == b.frame_time and pa == pb
    assert a.values.shape != c.values.shape or not np.array_equal(a.values, c.values)
    np.testing.assert_array_equal(walk.values, before)  # the input is never changed
    g1, g2 = np.random.default_rng(5), np.random.default_rng(5)
    np.testing.assert_array_equal(fn(walk, g1)[0].values, fn(walk, g2)[0].values)  # a Generator works too


def _counterpart(name: str) -> str:
    """CMU's names swapped side for side, written here from the names themselves: LeftArm and RightArm,
    LHipJoint and RHipJoint, LThumb and RThumb."""
    for a, b in (("Left", "Right"), ("Right", "Left")):
        if name.startswith(a):
            return b + name[len(a) :]
    if len(name) > 1 and name[0] in "LR" and name[1].isupper():
        return {"L": "R", "R": "L"}[name[0]] + name[1:]
    return name


def test_left_right_mirror_reflects_every_joint_onto_its_counterpart(walk):
    """The definition, in the world: with S the reflection in the plane x = 0 (CMU's figure is Y up, its sides
    apart along X), the mirrored clip's joint j is turned as S R S, R the clip's counterpart of j's world
    rotation, and its root goes along the reflected path. (Positions below the root follow the skeleton's own
    bone lengths, which are not quite the same on both sides.)"""
    out, params = augment.left_right_mirror(walk, 7)
    assert params == {}
    names = list(walk.skeleton.names)
    pair = [names.index(_counterpart(n)) for n in names]
    assert sum(p != j for j, p in enumerate(pair)) == 24  # twelve pairs of sides
    reflect = np.diag([-1.0, 1.0, 1.0])
    before, after = walk.world(), out.world()
    np.testing.assert_allclose(after.rotations, reflect @ before.rotations[:, pair] @ reflect, rtol=0, atol=1e-9)
    np.testing.assert_allclose(after.positions[:, 0], before.positions[:, 0] @ reflect, rtol=0, atol=1e-9)


def test_random_rotation_turns_every_point_about_the_first_ground_point(walk):
    out, params = augment.random_rotation(walk, 42)
    assert params["degrees"] == np.random.default_rng(42).uniform(-180.0, 180.0)  # the angle drawn
    before = walk.world().positions
    pivot = before[0, 0] * [1.0, 0.0, 1.0]  # the hips' first point on the ground (Y up)
    turn = Rotation.from_rotvec(np.radians(params["degrees"]) * np.array([0.0, 1.0, 0.0]))
    expected = turn.apply((before - pivot).reshape(-1, 3)).reshape(before.shape) + pivot
    np.testing.assert_allclose(out.world().positions, expected, rtol=0, atol=1e-9 * np.ptp(before))


def test_random_speed_samples_the_clip_at_the_drawn_rate(walk):
    """Constant speed s: output frame k is the clip at frame k * s; the root's translation is interpolated
    linearly between frames (numpy's interp here), and the clip lasts 1/s as long."""
    out, params = augment.random_speed(walk, 3)
    s = params["factor"]
    assert 0.8 <= s <= 1.25 and s == pytest.approx(np.exp(np.random.default_rng(3).uniform(np.log(0.8), np.log(1.25))))
    assert out.fps == walk.fps and out.num_frames == pytest.approx(walk.num_frames / s, abs=2)
    at = np.arange(out.num_frames) * s
    root = walk.root_translations()
    expected = np.stack([np.interp(at, np.arange(walk.num_frames), root[:, c]) for c in range(3)], axis=1)
    np.testing.assert_allclose(out.root_translations(), expected, rtol=0, atol=1e-9)
    with pytest.raises(DatasetError):
        augment.random_speed(walk, 3, factors=(1.5, 1.0))


def test_random_translation_moves_every_joint_on_the_ground_within_the_radius(walk):
    out, params = augment.random_translation(walk, 11, radius=2.0)
    offset = np.array(params["offset_m"])
    assert offset[1] == 0.0 and np.linalg.norm(offset) <= 2.0
    mpu = guess_units(walk).metres_per_unit
    moved = (out.world().positions - walk.world().positions) * mpu
    np.testing.assert_allclose(moved, np.broadcast_to(offset, moved.shape), rtol=0, atol=1e-9)


def test_random_noise_has_the_asked_spread(walk):
    out, params = augment.random_noise(walk, 8, rotation_degrees=2.0, position_metres=0.05)
    q0, q1 = walk.local_quaternions(), out.local_quaternions()
    dots = np.abs(np.sum(q0 * q1, axis=-1)).clip(0, 1)
    angles = np.degrees(2 * np.arccos(dots))  # the turn between the noisy and the clean rotation
    joints = np.flatnonzero([len(o) == 3 for o in walk.skeleton.rotation_orders])
    # a rotation vector with sigma s per component turns by s * sqrt(chi2_3): mean 1.596 s
    assert angles[:, joints].mean() == pytest.approx(2.0 * 1.596, rel=0.05)
    mpu = guess_units(walk).metres_per_unit
    shift = (out.root_translations() - walk.root_translations()) * mpu
    assert shift.std() == pytest.approx(0.05, rel=0.1)


def test_random_frame_drop_keeps_order_first_frame_and_frame_time(walk):
    out, params = augment.random_frame_drop(walk, 5, rate=0.25)
    assert out.frame_time == walk.frame_time and out.num_frames == walk.num_frames - params["dropped"]
    assert 0.18 < params["dropped"] / walk.num_frames < 0.32
    np.testing.assert_array_equal(out.values[0], walk.values[0])
    rows = {r.tobytes(): i for i, r in enumerate(walk.values)}
    kept = [rows[r.tobytes()] for r in out.values]
    assert kept == sorted(kept)
    with pytest.raises(DatasetError):
        augment.random_frame_drop(walk, 5, rate=1.0)


def test_recipes():
    assert parse_recipe("mirror,rotate:4") == (Recipe("mirror"), Recipe("rotate", 4))
    assert parse_recipe(" speed : 2 , drop ") == (Recipe("speed", 2), Recipe("drop"))
    assert parse_recipe("") == parse_recipe(None) == ()
    assert [Recipe("rotate", 4).tag(k) for k in range(4)] == ["rotate1", "rotate2", "rotate3", "rotate4"]
    assert Recipe("mirror").tag(0) == "mirror" and str(Recipe("rotate", 4)) == "rotate:4"
    for bad, message in (
        ("rotat:2", "did you mean 'rotate'"),
        ("rotate:x", "whole number"),
        ("rotate:0", "1 to 1000"),
        ("mirror:2", "one copy"),
        ("rotate,rotate:2", "twice"),
    ):
        with pytest.raises(DatasetError, match=message):
            parse_recipe(bad)


def test_copy_seeds_depend_on_seed_path_recipe_and_copy_only():
    r = Recipe("rotate", 4)
    seeds = {copy_seed(0, "a.bvh", r, k) for k in range(4)}
    assert len(seeds) == 4
    assert copy_seed(0, "a.bvh", r, 1) == copy_seed(0, "a.bvh", Recipe("rotate", 9), 1)
    assert copy_seed(0, "a.bvh", r, 1) != copy_seed(1, "a.bvh", r, 1) != copy_seed(0, "b.bvh", r, 1)
    # the same in another interpreter with other string hashes (Python's hash() would not be)
    code = "from kinema.datasets.augment import Recipe, copy_seed; print(copy_seed(0, 'a.bvh', Recipe('rotate', 4), 1))"
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert int(out) == copy_seed(0, "a.bvh", r, 1)
