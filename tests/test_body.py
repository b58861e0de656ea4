"""Body roles and the ground frame (kinema.body), judged against skeletons whose roles are known by
construction (tests/_bodies.py: one body in the naming schemes of SMPL, Mixamo, HumanIK, Xsens,
Noitom, mocopi, MakeHuman, GAMES-105, UE5, 3ds Max Biped, Rigify, VRM and Character Creator), against
the naming conventions of the corpus's tools written out here by hand, and against analytic cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

import kinema
from kinema.body import (
    ROLES,
    UpAxis,
    facing,
    find_roles,
    ground_axes,
    heading,
    heading_vectors,
    headings,
    on_ground,
    velocities,
    yaw_quat,
)
from kinema.cli import main
from kinema.errors import JointError, RoleError
from kinema.rotations import matrix_from_quat

from . import _bodies as bodies
from .conftest import BVH_CORPUS, DATA, require_corpus

pytestmark = pytest.mark.filterwarnings("ignore::kinema.BVHWarning")


def _found(skeleton: kinema.Skeleton, roles: kinema.body.Roles) -> dict[str, str]:
    return {role: skeleton.names[j] for role, j in roles.joints.items()}


@pytest.mark.parametrize("scheme", sorted(bodies.SCHEMES))
def test_every_naming_scheme_gives_the_roles_the_body_was_built_with(scheme):
    names = bodies.SCHEMES[scheme]
    skel, _ = bodies.skeleton(names)
    expected = bodies.expected_roles(names, bodies.EXPECTED_CHANGES.get(scheme))
    roles = find_roles(skel)
    assert _found(skel, roles) == expected
    assert roles.plan == "humanoid"
    limbs = [r for r in expected if r.startswith(("left_", "right_"))]
    assert all(roles.how[r] == "name" for r in limbs), {r: roles.how[r] for r in limbs}


def _plain(names: dict[str, str], mirrored: bool = False) -> tuple[kinema.Skeleton, dict[str, str]]:
    """The Mixamo-named body renamed Joint0, Joint1 ... (optionally mirrored left to right in
    space, so that only geometry can tell the sides), and the roles it was built with."""
    skel, _ = bodies.skeleton(names)
    expected = bodies.expected_roles(names)
    plain = tuple(f"Joint{k}" for k in range(len(skel)))
    rename = dict(zip(skel.names, plain))
    offsets = skel.offsets * ([-1, 1, 1] if mirrored else [1, 1, 1])
    out = kinema.Skeleton(plain, skel.parents, offsets, skel.channels, skel.end_parents, skel.end_offsets)
    swap = {"left_": "right_", "right_": "left_"}
    want = {}
    for role, joint in expected.items():
        if mirrored and role.startswith(tuple(swap)):
            side = next(s for s in swap if role.startswith(s))
            role = swap[side] + role[len(side) :]
        want[role] = rename[joint]
    return out, want


@pytest.mark.parametrize("mirrored", [False, True], ids=["as built", "mirrored"])
def test_names_that_say_nothing_give_the_roles_by_topology_and_the_sides_by_geometry(mirrored):
    skel, expected = _plain(bodies.SCHEMES["mixamo"], mirrored)
    roles = find_roles(skel)
    assert _found(skel, roles) == expected
    assert set(roles.how.values()) == {"topology"}
    assert any("geometry" in note for note in roles.notes)


def test_a_rest_pose_laid_along_one_axis_tells_the_sides_from_the_frames():
    """Bandai-Namco lays every bone of its rest pose along +X and puts the real offsets in position
    channels on every joint: its frames stand, and only they can tell left from right."""
    skel, expected = _plain(bodies.SCHEMES["mixamo"], mirrored=True)
    lengths = np.linalg.norm(skel.offsets, axis=1, keepdims=True)
    position = ("Xposition", "Yposition", "Zposition")
    laid = kinema.Skeleton(skel.names, skel.parents, lengths * [1.0, 0, 0],
                           tuple(position + ("Zrotation", "Xrotation", "Yrotation") for _ in skel.names),
                           skel.end_parents, skel.end_offsets)  # fmt: skip
    values = np.zeros((3, laid.num_channels))
    for j in range(len(laid)):
        values[:, laid.channel_starts[j] : laid.channel_starts[j] + 3] = skel.offsets[j]
    motion = kinema.Motion(laid, values, 1 / 30)
    assert np.allclose(motion.world().positions[0], skel.rest_world().positions)
    assert _found(laid, find_roles(motion)) == expected
    alone = find_roles(laid)
    assert any("neither names nor geometry" in note for note in alone.notes)


def test_given_roles_take_the_place_of_what_is_found():
    skel = kinema.read_bvh(kinema.sample_path()).skeleton
    roles = find_roles(skel, {"left_foot": "LeftToeBase", "left_toe": None, "head": "Neck1"})
    assert roles.name("left_foot") == "LeftToeBase" and roles.how["left_foot"] == "given"
    assert "left_toe" not in roles and roles.get("left_toe") is None
    assert roles.name("head") == "Neck1"
    assert roles.name("right_foot") == "RightFoot"
    with pytest.raises(RoleError, match=r"no left toe found: give it as left_toe=JOINT"):
        roles["left_toe"]
    with pytest.raises(RoleError, match=r"no role 'left_fot' \(did you mean 'left_foot'\?\)"):
        find_roles(skel, {"left_fot": "LeftFoot"})
    with pytest.raises(JointError, match=r"left_foot=LeftFot: no joint named 'LeftFot' \(did you mean 'LeftFoot'\?\)"):
        find_roles(skel, {"left_foot": "LeftFot"})


# The corpus's naming conventions, written out from each tool's skeleton (not from kinema's output):
# for each family of files, the joint of each role (None: the skeleton has none).
_FAMILIES = {
    ("cmu_", "cmu-altconv_", "xia_", "jalderson_TARZAN"): dict(
        hips="Hips", spine="LowerBack", chest="Spine1", neck="Neck", head="Head", left_shoulder="LeftShoulder",
        left_upper_arm="LeftArm", left_forearm="LeftForeArm", left_hand="LeftHand", left_thigh="LeftUpLeg",
        left_shin="LeftLeg", left_foot="LeftFoot", left_toe="LeftToeBase", right_hand="RightHand",
        right_foot="RightFoot", right_toe="RightToeBase",
    ),
    ("bandai", "bvhio_test_bandai"): dict(
        hips="Hips", head="Head", left_shoulder="Shoulder_L", left_upper_arm="UpperArm_L", left_forearm="LowerArm_L",
        left_hand="Hand_L", left_thigh="UpperLeg_L", left_shin="LowerLeg_L", left_foot="Foot_L", left_toe="Toes_L",
        right_foot="Foot_R", right_hand="Hand_R",
    ),
    ("games105_",): dict(
        hips="RootJoint", head="torso_head", neck=None, left_shoulder="lTorso_Clavicle", left_upper_arm="lShoulder",
        left_forearm="lElbow", left_hand="lWrist", left_thigh="lHip", left_shin="lKnee", left_foot="lAnkle",
        left_toe="lToeJoint", right_foot="rAnkle", right_hand="rWrist",
    ),
    ("perfume_",): dict(
        left_shoulder="LeftCollar", left_upper_arm="LeftShoulder", left_forearm="LeftElbow", left_hand="LeftWrist",
        left_thigh="LeftHip", left_shin="LeftKnee", left_foot="LeftAnkle", left_toe="LeftToe", head="Head",
    ),
    ("opencollar_alt", "opencollar_nadu", "opencollar_lying", "opencollar_couples", "opencollar_oc_stand"): dict(
        hips="hip", head="head", neck="neck", chest="chest", left_shoulder="lCollar", left_upper_arm="lShldr",
        left_forearm="lForeArm", left_hand="lHand", left_thigh="lThigh", left_shin="lShin", left_foot="lFoot",
        left_toe=None, right_foot="rFoot",
    ),
    ("mocopi_",): dict(
        hips="root", neck="neck_1", head="head", left_shoulder="l_shoulder", left_upper_arm="l_up_arm",
        left_forearm="l_low_arm", left_hand="l_hand", left_thigh="l_up_leg", left_shin="l_low_leg",
        left_foot="l_foot", left_toe="l_toes",
    ),
    ("mixamo_Joe",): {
        "hips": "mixamorig7:Hips", "head": "mixamorig7:Head", "left_hand": "mixamorig7:LeftHand",
        "left_foot": "mixamorig7:LeftFoot", "left_toe": "mixamorig7:LeftToeBase",
    },
    ("makehuman_tpose", "makehuman_face"): {
        "hips": "root", "head": "head", "neck": "neck01", "left_shoulder": "clavicle.L",
        "left_upper_arm": "upperarm01.L", "left_forearm": "lowerarm01.L", "left_hand": "wrist.L",
        "left_thigh": "upperleg01.L", "left_shin": "lowerleg01.L", "left_foot": "foot.L", "right_foot": "foot.R",
    },
    ("makehuman_walk1",): {
        "hips": "Root", "head": "Head", "neck": "Neck", "left_shoulder": "Clavicle_L", "left_upper_arm": "UpArm_L",
        "left_hand": "Hand_L", "left_thigh": "UpLeg_L", "left_shin": "LoLeg_L", "left_foot": "Foot_L",
        "left_toe": "Toe_L",
    },
    ("ipi_",): {
        "hips": "Hip", "left_shoulder": "LClavicle", "left_upper_arm": "LShoulder", "left_forearm": "LForearm",
        "left_hand": "LHand", "left_thigh": "LThigh", "left_shin": "LShin", "left_foot": "LFoot", "left_toe": "LToe",
    },
    ("noitom_",): {"hips": "Hips", "left_foot": "LeftFoot", "left_toe": None, "left_hand": "LeftHand", "head": "Head"},
}  # fmt: skip


def _family(name: str) -> dict[str, str | None] | None:
    return next((want for prefixes, want in _FAMILIES.items() if name.startswith(prefixes)), None)


def _corpus_files() -> list[str]:
    if BVH_CORPUS.is_dir():
        return sorted(p.name for p in BVH_CORPUS.iterdir() if p.suffix.lower() == ".bvh" and _family(p.name))
    return sorted(p.name for p in DATA.glob("*.bvh") if _family(p.name))


@pytest.mark.parametrize("name", _corpus_files())
def test_corpus_roles_follow_each_tool_s_naming_convention(name):
    path = BVH_CORPUS / name if BVH_CORPUS.is_dir() else DATA / name
    skel = kinema.read_bvh(path).skeleton
    roles = find_roles(skel)
    for role, joint in _family(name).items():
        got = roles.get(role)
        assert (None if got is None else skel.names[got]) == joint, (name, role)


def test_every_readable_corpus_file_has_roles_or_says_why():
    corpus = require_corpus()
    for path in sorted(corpus.glob("*.[bB][vV][hH]")):
        try:
            motion = kinema.read_bvh(path)
        except kinema.BVHError:
            continue
        roles = find_roles(motion)
        summary = roles.summary()
        assert set(summary["roles"]) | set(summary["missing"]) == set(ROLES), path.name
        skel = motion.skeleton
        for side in ("left", "right"):  # a limb's roles go down the hierarchy, one joint each
            for limb in (("shoulder", "upper_arm", "forearm", "hand"), ("thigh", "shin", "foot", "toe")):
                found = [roles[f"{side}_{r}"] for r in limb if f"{side}_{r}" in roles]
                for upper, lower in zip(found, found[1:]):
                    assert upper in skel.ancestors(lower), (path.name, skel.names[upper], skel.names[lower])
        if roles.plan == "names":
            assert roles.notes, path.name


# -- the ground frame ----------------------------------------------------------------------------


@pytest.mark.parametrize("up", ["+x", "+y", "+z", "-y"])
def test_ground_axes_are_right_handed_about_up(up):
    axis = UpAxis.parse(up)
    forward, left = ground_axes(axis)
    assert np.allclose(np.cross(forward, left), axis.vector)
    assert forward @ axis.vector == 0 and left @ axis.vector == 0


def test_headings_and_heading_vectors_are_inverse_and_turn_counter_clockwise_seen_from_above():
    up = UpAxis.parse("y")
    h = np.linspace(-3, 3, 13)
    assert np.allclose(headings(heading_vectors(h, up), up), h)
    # a quarter turn from forward (+Z for Y up) is left (+X), as a right-hand turn about +Y does
    assert np.allclose(heading_vectors(np.pi / 2, up), [1, 0, 0])
    assert np.allclose(matrix_from_quat(yaw_quat(np.pi / 2, up)) @ [0, 0, 1], [1, 0, 0])
    assert np.allclose(on_ground([[1.0, 2.0, 3.0]], up), [[1.0, 0.0, 3.0]])


def test_facing_and_heading_of_a_body_walking_a_circle_are_the_circle_s_tangent():
    """The Mixamo-named body turned about +Y by a known angle per frame faces that angle."""
    skel, _ = bodies.skeleton(bodies.SCHEMES["mixamo"])
    motion = bodies.walk(skel, seconds=2.0, fps=30.0, speed=0.0)
    turn = np.linspace(0.0, 3 * np.pi, motion.num_frames)  # one and a half turns
    local = motion.local_rotations()
    local[:, 0] = matrix_from_quat(yaw_quat(turn, UpAxis.parse("y"))) @ local[:, 0]
    turned = motion.with_local(rotations=local)
    roles = find_roles(turned)
    up = UpAxis.parse("y")
    pose = turned.world()
    assert np.allclose(heading(pose, roles, up), turn, atol=1e-9)
    expected = np.stack([np.sin(turn), np.zeros_like(turn), np.cos(turn)], axis=1)
    assert np.allclose(facing(pose, roles, up), expected, atol=1e-9)


def test_velocities_integrate_back_exactly_and_central_ones_are_exact_on_a_parabola():
    fps = 30.0
    t = np.arange(20) / fps
    x = np.stack([t**2, 3 * t, np.ones_like(t)], axis=1)
    forward = velocities(x, fps)
    assert np.allclose(x[0] + np.concatenate([[0 * x[0]], np.cumsum(forward[:-1], axis=0) / fps]), x)
    central = velocities(x, fps, central=True)
    assert np.allclose(central[1:-1, 0], 2 * t[1:-1])  # exact for a parabola inside
    assert np.allclose(central[:, 1], 3.0)
    assert np.array_equal(velocities(x[:1], fps), np.zeros((1, 3)))


# -- the skeleton's hierarchy helpers --------------------------------------------------------------


def test_ancestors_chain_and_subtree_agree_with_walking_parents_by_hand():
    skel = kinema.read_bvh(kinema.sample_path()).skeleton
    parents = skel.parents.tolist()
    for j in range(len(skel)):
        above, p = [], parents[j]
        while p != -1:
            above.append(p)
            p = parents[p]
        assert skel.ancestors(j) == tuple(above)
        assert skel.chain(j) == above[::-1] + [j]
        below = [k for k in range(len(skel)) if k == j or j in skel.ancestors(k)]
        assert skel.subtree(j).tolist() == below
    foot = skel.index("LeftFoot")
    assert [skel.names[k] for k in skel.chain(foot, top=skel.index("LeftUpLeg"))] == [
        "LeftUpLeg",
        "LeftLeg",
        "LeftFoot",
    ]
    with pytest.raises(ValueError, match="is not above"):
        skel.chain(foot, top=skel.index("RightFoot"))


# -- kinema roles ---------------------------------------------------------------------------------


def test_kinema_roles_prints_each_role_and_how_it_was_found(capsys):
    assert main(["roles"]) == 0
    out = capsys.readouterr().out
    assert "Body plan: humanoid" in out
    assert "left_foot        LeftFoot       name" in out
    assert "hips             Hips           topology" in out


def test_kinema_roles_json_and_given_roles(capsys, tmp_path):
    assert main(["roles", "--json", "--role", "left_toe=", "--role", "head=Neck1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["roles"]["head"] == {"joint": "Neck1", "how": "given"}
    assert "left_toe" in report["missing"]
    assert report["roles"]["right_toe"] == {"joint": "RightToeBase", "how": "name"}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["roles", "--role", "left_fot=LeftFoot"], "no role 'left_fot' (did you mean 'left_foot'?)"),
        (["roles", "--role", "left_foot=LeftFot"], "left_foot=LeftFot: no joint named 'LeftFot'"),
        (["roles", "missing.bvh"], "missing.bvh: cannot read"),
    ],
)
def test_kinema_roles_mistakes_are_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
