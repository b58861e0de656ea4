"""Mirroring and root edits on real corpus clips."""

from __future__ import annotations

import numpy as np
import pytest

from kinema import Skeleton, editing
from kinema.editing.mirror import lateral_axis, mirror_pairs
from kinema.editing.root import body_joint, body_transform, up_vector
from kinema.errors import EditError
from kinema.figure import figure_height, guess_up_axis

from ._editing_support import CLIPS, assert_same_motion, assert_written_cleanly, clip, ground_of, height, twist


@pytest.mark.parametrize("name", CLIPS + ["mixamo_Joe_Walk-In-Circle.bvh", "ipi_default_ipi_rig.bvh"])
def test_mirroring_twice_returns_the_input(name):
    m = clip(name, 300)
    once = editing.mirror(m)
    assert_same_motion(editing.mirror(once), m)
    assert_written_cleanly(once)


@pytest.mark.parametrize(
    "name,expect",
    [
        ("cmu_12_01.bvh", [("LeftUpLeg", "RightUpLeg"), ("LHipJoint", "RHipJoint"), ("LThumb", "RThumb")]),
        ("games105_walk60.bvh", [("lHip", "rHip"), ("lWrist", "rWrist")]),
        ("mocopi_MCPM_20230806_154241.BVH", [("l_up_leg", "r_up_leg"), ("l_hand", "r_hand")]),
        ("bandai2_walk_elderly_004.bvh", [("Hand_L", "Hand_R"), ("UpperLeg_L", "UpperLeg_R")]),
        ("mixamo_Joe_Walk-In-Circle.bvh", [("mixamorig7:LeftHand", "mixamorig7:RightHand")]),
        ("ipi_default_ipi_rig.bvh", [("LThigh", "RThigh")]),
        ("makehuman_walk1.bvh", [("UpLeg_L", "UpLeg_R"), ("__Clavicle_L", "__Clavicle_R")]),
    ],
)
def test_pairs_are_found_from_names(name, expect):
    m = clip(name, 2)
    perm = mirror_pairs(m.skeleton)
    names = m.skeleton.names
    for left, right in expect:
        if left not in names:
            pytest.skip(f"{left} not in {name}: {names}")
        assert names[perm[names.index(left)]] == right
    spine = [j for j, n in enumerate(names) if "spine" in n.lower() or n.lower().startswith(("neck", "head"))]
    assert all(perm[j] == j for j in spine)
    assert np.array_equal(perm[perm], np.arange(len(names)))


def test_pairs_from_other_conventions_and_given():
    names = ("root", "hip_l", "hip_r", "Arm.L", "Arm.R", "L_Toe", "R_Toe", "lhumerus", "rhumerus", "lowerback", "Spine")
    parents = [-1, 0, 0, 0, 0, 1, 2, 0, 0, 0, 0]
    skel = Skeleton(names, parents, np.zeros((11, 3)), [()] * 11)
    perm = mirror_pairs(skel)
    assert [names[p] for p in perm] == [
        "root",
        "hip_r",
        "hip_l",
        "Arm.R",
        "Arm.L",
        "R_Toe",
        "L_Toe",
        "rhumerus",
        "lhumerus",
        "lowerback",
        "Spine",
    ]
    perm = mirror_pairs(skel, [("lowerback", "Spine")])
    assert names[perm[names.index("lowerback")]] == "Spine"
    with pytest.raises(ValueError, match="no joint named 'nope' in the skeleton"):
        mirror_pairs(skel, [("nope", "Spine")])


@pytest.mark.parametrize("name", ["cmu_12_01.bvh", "games105_walk60.bvh", "perfume_ofxBvh_perfume.bvh"])
def test_mirror_reflects_the_world_motion(name):
    m = clip(name, 300)
    perm = mirror_pairs(m.skeleton)
    n = lateral_axis(m.skeleton, perm)
    out = editing.mirror(m)
    reflect = np.eye(3) - 2 * np.outer(n, n)
    want = m.world().positions[:, perm] @ reflect
    got = out.world().positions
    root = m.skeleton.roots[0]
    np.testing.assert_allclose(got[:, root], want[:, root], atol=1e-9 * height(m))  # the root path reflects exactly
    # the joints too, up to the rig's own left/right asymmetry in its OFFSETs
    rest = m.skeleton.rest_world().positions
    asym = np.abs(rest[perm] @ reflect - rest).max()
    assert np.median(np.linalg.norm(got - want, axis=-1)) < 0.02 * height(m) + 2 * asym
    # the root's world orientation is reflected too: R -> S R S
    r = m.world().rotations[:, root]
    np.testing.assert_allclose(out.world().rotations[:, root], reflect @ r @ reflect, atol=1e-9)


def test_mirror_plane_can_be_given():
    m = clip("cmu_12_01.bvh", 100)
    out = editing.mirror(m, normal="Z", point=[0, 0, 5.0])
    root = m.world().positions[:, 0]
    np.testing.assert_allclose(out.world().positions[:, 0, 2], 10.0 - root[:, 2], atol=1e-9)
    assert_same_motion(editing.mirror(out, normal=[0, 0, 1], point=[0, 0, 5.0]), m)


@pytest.mark.parametrize(
    "name,normal,tilt",
    [
        ("cmu_12_01.bvh", "Y", 90.0),  # +Y up: a mirror in the ground plane stands the figure on its head
        ("cmu_12_01.bvh", [0.0, 1.0, 1.0], 45.0),
        ("cmu_12_01.bvh", [1.0, 0.01, 0.0], np.degrees(np.arctan(0.01))),
        ("pybvh_bvh_test1.bvh", "-Z", 90.0),  # +Z up
    ],
)
def test_a_mirror_plane_that_is_not_upright_is_refused(name, normal, tilt):
    """A left-right mirror in a plane whose normal leans off the ground turns the figure over or tilts it:
    refused, saying by how much (the angle here from the normal's own numbers)."""
    m = clip(name, 50)
    with pytest.raises(EditError) as error:
        editing.mirror(m, normal=normal)
    message = str(error.value)
    assert "\n" not in message and f"{tilt:.3g} degrees from horizontal" in message
    assert f"the up axis is {guess_up_axis(m).name}" in message
    # upright planes are fine; the up axis can be given when the guess is not wanted
    horizontal = [1.0, 0.0, 0.0] if isinstance(normal, list) else "X"
    assert_written_cleanly(editing.mirror(m, normal=horizontal))
    up = "z" if normal == [1.0, 0.01, 0.0] else "x"  # told this is up, the plane is upright
    assert_same_motion(editing.mirror(editing.mirror(m, normal=normal, up=up), normal=normal, up=up), m)


@pytest.mark.parametrize("name", CLIPS)
def test_translate_moves_every_joint(name):
    m = clip(name, 200)
    offset = np.array([10.0, -2.0, 3.5]) * height(m) / 10
    out = editing.translate(m, offset)
    np.testing.assert_allclose(out.world().positions, m.world().positions + offset, atol=1e-9 * height(m))
    np.testing.assert_allclose(out.local_rotations(), m.local_rotations(), atol=1e-12)
    assert_written_cleanly(out)


@pytest.mark.parametrize("name", CLIPS)
def test_rotate_about_the_up_axis(name):
    m = clip(name, 200)
    up = up_vector(m)
    out = editing.rotate(m, 90.0)
    q0, p0 = body_transform(m, m.local_quaternions(), m.local_translations())
    q1, p1 = body_transform(out, out.local_quaternions(), out.local_translations())
    turn = np.angle(np.exp(1j * (twist(q1, up) - twist(q0, up))))  # wrapped to (-pi, pi]
    np.testing.assert_allclose(turn, np.pi / 2, atol=1e-9)
    # heights are kept, ground distances from the pivot are kept
    np.testing.assert_allclose(out.world().positions @ up, m.world().positions @ up, atol=1e-9 * height(m))
    pivot = ground_of(p0[0], up)
    d0 = np.linalg.norm(ground_of(m.world().positions, up) - pivot, axis=-1)
    d1 = np.linalg.norm(ground_of(out.world().positions, up) - pivot, axis=-1)
    np.testing.assert_allclose(d1, d0, atol=1e-9 * height(m))
    assert_same_motion(editing.rotate(out, -90.0), m)
    assert_same_motion(editing.rotate(m, 360.0), m)
    assert_written_cleanly(out)


@pytest.mark.parametrize("name", ["cmu_12_01.bvh", "bandai2_walk_elderly_004.bvh", "pybvh_bvh_test1.bvh"])
def test_scale(name):
    m = clip(name, 200)
    up = up_vector(m)
    body = body_joint(m)
    out = editing.scale(m, 2.0)
    pivot = ground_of(m.world().positions[0, body], up)
    np.testing.assert_allclose(
        out.world().positions - pivot, 2.0 * (m.world().positions - pivot), atol=1e-9 * height(m)
    )
    assert figure_height(out, guess_up_axis(m)) == pytest.approx(2.0 * figure_height(m, guess_up_axis(m)))
    travel = editing.scale(m, 3.0, trajectory_only=True)
    g0, g1 = ground_of(m.world().positions[:, body], up), ground_of(travel.world().positions[:, body], up)
    np.testing.assert_allclose(g1 - g1[0], 3.0 * (g0 - g0[0]), atol=1e-9 * height(m))
    np.testing.assert_allclose(travel.world().positions[:, body] @ up, m.world().positions[:, body] @ up, atol=1e-9)
    assert_written_cleanly(out)


@pytest.mark.parametrize("name", CLIPS)
def test_in_place_removes_ground_travel_only(name):
    m = clip(name, 300)
    up = up_vector(m)
    body = body_joint(m)
    out = editing.in_place(m)
    pos = out.world().positions
    np.testing.assert_allclose(ground_of(pos[:, body], up), 0.0, atol=1e-9 * height(m))
    np.testing.assert_allclose(pos[:, body] @ up, m.world().positions[:, body] @ up, atol=1e-9 * height(m))
    # the posture relative to the body joint is unchanged
    np.testing.assert_allclose(
        pos - pos[:, body : body + 1],
        m.world().positions - m.world().positions[:, body : body + 1],
        atol=1e-9 * height(m),
    )
    assert_written_cleanly(out)


def test_root_edits_refuse_rigs_they_cannot_express():
    m = clip("bvhio_test_bandai-rewritten.bvh", 20)  # ROOT has rotation channels only
    with pytest.raises(ValueError, match="position channels"):
        editing.translate(m, [1.0, 0.0, 0.0])
