"""Feature arrays (kinema.datasets.features) and clip preparation (harmonize, upright,
conform_frame_rate) on real files.

Positions are checked against the core's forward kinematics and Blender's (the corpus oracles), 6D
rotations against the local rotation matrices and scipy's Euler matrices (1e-12), contacts against a
figure whose feet are planted, sliding and held up by construction, velocities against their definitions, the root
velocity by integrating it back and by turning and moving the clip (it must not change), the upright
turn against the rotation of every world point, harmonizing by reordering real rigs' joints.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kinema
from kinema import editing
from kinema.body import velocities
from kinema.datasets import compute_features, harmonize, parse_features, root_velocity, upright
from kinema.datasets.prepare import conform_frame_rate, skeleton_signature
from kinema.errors import DatasetError
from kinema.figure import UpAxis, guess_units, guess_up_axis
from kinema.rotations import matrix_from_sixd

from ._editing_support import ground_of, hip_heading, thighs, turn_about
from .conftest import corpus_file, mocap_file, oracle_path

pytestmark = pytest.mark.filterwarnings("ignore::kinema.BVHWarning")

CLIPS = [
    "cmu_12_01.bvh",
    "bandai2_walk_elderly_004.bvh",
    "pybvh_bvh_test1.bvh",
    "opencollar_walk-run.bvh",
    "mocopi_MCPM_20230806_154241.BVH",
    "games105_walk60.bvh",
    "truebones_Crab-dance-long.bvh",
]


def _features(motion, **kw):
    up = guess_up_axis(motion)
    mpu = guess_units(motion, up).metres_per_unit
    arrays, notes = compute_features(motion, up=up, metres_per_unit=mpu, **kw)
    return arrays, up, mpu


@pytest.mark.parametrize("name", CLIPS)
def test_positions_are_the_cores_fk_in_metres_and_agree_with_blender(name):
    path = corpus_file(name)
    motion = kinema.read_bvh(path)
    arrays, up, mpu = _features(motion)
    np.testing.assert_array_equal(arrays["positions"], motion.world().positions * mpu)
    assert arrays["positions"].dtype == np.float64
    oracle = np.load(oracle_path(path))
    frames = oracle["frame_indices"]
    size = np.ptp(oracle["positions"].reshape(-1, 3), axis=0).max()
    np.testing.assert_allclose(arrays["positions"][frames], oracle["positions"] * mpu, rtol=0, atol=1e-4 * size * mpu)
    assert list(arrays["joint_names"]) == list(motion.skeleton.names)
    np.testing.assert_array_equal(arrays["offsets"], motion.skeleton.offsets * mpu)
    assert float(arrays["fps"]) == motion.fps


@pytest.mark.parametrize("name", CLIPS)
def test_rotations_6d_round_trip_to_the_local_matrices(name):
    motion = kinema.read_bvh(corpus_file(name))
    arrays, _, _ = _features(motion, features=["rotations_6d"])
    local = motion.local_rotations()
    sixd = arrays["rotations_6d"]
    assert sixd.shape == local.shape[:2] + (6,)
    np.testing.assert_array_equal(sixd[..., :3], local[..., :, 0])  # Zhou et al.: the first two columns
    np.testing.assert_array_equal(sixd[..., 3:], local[..., :, 1])
    assert np.abs(matrix_from_sixd(sixd) - local).max() <= 1e-12


@pytest.mark.parametrize("name", CLIPS)
def test_rotations_6d_are_scipys_euler_matrices(name):
    """Each joint's rotation channels, in the order the file lists them, are intrinsic Euler angles (BVH's
    convention): scipy's matrices of them, first two columns, match the feature."""
    motion = kinema.read_bvh(corpus_file(name))
    sixd = _features(motion, features=["rotations_6d"])[0]["rotations_6d"]
    skel = motion.skeleton
    for j, channels in enumerate(skel.channels):
        axes = [(k, c[0].upper()) for k, c in enumerate(channels) if c.lower().endswith("rotation")]
        if not axes:
            np.testing.assert_array_equal(sixd[:, j], np.broadcast_to([1.0, 0, 0, 0, 1, 0], sixd[:, j].shape))
            continue
        angles = motion.values[:, [skel.channel_starts[j] + k for k, _ in axes]]
        matrices = Rotation.from_euler("".join(a for _, a in axes), angles, degrees=True).as_matrix()
        expected = np.concatenate([matrices[:, :, 0], matrices[:, :, 1]], axis=1)
        np.testing.assert_allclose(sixd[:, j], expected, rtol=0, atol=1e-12)


def test_joint_velocities_are_forward_differences():
    motion = kinema.read_bvh(corpus_file("cmu_12_01.bvh"))
    arrays, _, _ = _features(motion)
    p, v = arrays["positions"], arrays["joint_velocities"]
    np.testing.assert_allclose(v[:-1], (p[1:] - p[:-1]) * motion.fps, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(v[-1], v[-2])
    assert velocities(np.ones((1, 3)), 30.0).tolist() == [[0.0, 0.0, 0.0]]
    assert velocities(np.ones((0, 3)), 30.0).shape == (0, 3)


def test_root_velocity_integrates_back_to_the_body_path():
    """g[t+1] = g[t] + R(h[t]) v[t] / fps from the body joint's first ground point and heading."""
    motion = kinema.read_bvh(corpus_file("cmu_12_01.bvh"))
    arrays, up, mpu = _features(motion)
    v = arrays["root_velocity"]
    u = up.vector
    pos = motion.world().positions
    g = ground_of(pos[:, motion.skeleton.index("Hips")], u) * mpu
    h = hip_heading(pos, *thighs(motion), up_axis=up.axis)
    forward = np.eye(3)[(up.axis + 1) % 3]
    left = np.cross(u, forward)
    step = (v[:, :1] * forward + v[:, 1:2] * left) / motion.fps  # forward and left in the heading frame
    path = g[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(turn_about(step, h, u), axis=0)[:-1]])
    np.testing.assert_allclose(path, g, rtol=0, atol=1e-9)
    turned = h[0] + np.concatenate([[0.0], np.cumsum(v[:-1, 2] / motion.fps)])
    np.testing.assert_allclose(turned, h, rtol=0, atol=1e-9)


def test_root_velocity_does_not_change_when_the_clip_is_turned_or_moved():
    motion = kinema.read_bvh(corpus_file("cmu_12_01.bvh"))
    arrays, up, mpu = _features(motion)
    moved = editing.translate(editing.rotate(motion, 73.0, up=up), np.array([40.0, 0.0, -25.0]))
    again, _, _ = _features(moved)
    np.testing.assert_allclose(again["root_velocity"], arrays["root_velocity"], rtol=0, atol=1e-8)
    world = velocities(again["positions"], motion.fps)[:, 0]  # the world velocities do change
    assert np.abs(world - arrays["joint_velocities"][:, 0]).max() > 0.1


def test_root_velocity_of_a_walk_is_a_walking_speed():
    """mocap-db walks forward in metres at about 1.2 m/s: the ground speed says so, in m/s."""
    motion = kinema.read_bvh(mocap_file("games105_walk_forward.bvh"))
    arrays, _, mpu = _features(motion)
    assert mpu == 1.0
    speed = np.linalg.norm(arrays["root_velocity"][:, :2], axis=1)
    assert 0.8 < speed.mean() < 2.0
    assert np.abs(arrays["root_velocity"][:, 2]).mean() < 1.0  # walking straight: little turning (rad/s)
    assert root_velocity(motion[:0], motion[:0].world(), UpAxis.parse("y"), 1.0).shape == (0, 3)


def test_parse_features():
    assert parse_features(None) == parse_features("all") == parse_features("") == kinema.datasets.FEATURES
    assert parse_features("joint_velocities, positions") == ("positions", "joint_velocities")
    with pytest.raises(DatasetError, match="did you mean 'positions'"):
        parse_features("position")


def _leg(side: str, x: float) -> str:
    return f"""  JOINT {side}UpLeg
  {{
    OFFSET {x} 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT {side}Foot
    {{
      OFFSET 0 -0.9 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT {side}ToeBase
      {{
        OFFSET 0 -0.05 0.1
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {{
          OFFSET 0 0 0.05
        }}
      }}
    }}
  }}
"""


def _five_phases() -> tuple[kinema.Motion, np.ndarray]:
    """A figure in metres at 30 fps, a second in each of five phases, and whether its feet touch the ground
    in each, by the definition (under 5 cm above their planted level and slower than 0.4 m/s): standing
    (yes), sliding at 1 m/s (no), sliding at 0.2 m/s (yes), held 10 cm up (no), held 3 cm up (yes)."""
    frames = np.arange(150)
    phase = frames // 30
    t = (frames % 30) / 30.0
    x = np.select([phase == 1, phase == 2], [t * 1.0, 1.0 + t * 0.2], default=0.0)
    x[phase >= 3] = 1.2
    y = 0.95 + np.select([phase == 3, phase == 4], [0.10, 0.03], default=0.0)
    values = np.zeros((150, 3 + 3 + 6 * 3))
    values[:, 0], values[:, 1] = x, y
    rows = "\n".join(" ".join(f"{v:.6f}" for v in r) for r in values)
    text = (
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0.95 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        f"{_leg('Left', 0.1)}{_leg('Right', -0.1)}}}\n"
        f"MOTION\nFrames: 150\nFrame Time: {1 / 30:.10f}\n{rows}\n"
    )
    return kinema.parse_bvh(text.encode(), source="five-phases.bvh"), np.isin(phase, [0, 2, 4])


def test_contacts_are_the_feet_on_the_ground_and_slow():
    motion, touching = _five_phases()
    arrays, notes = compute_features(motion, ["contacts"], up="y", metres_per_unit=1.0)
    assert list(arrays["contact_joints"]) == ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"]
    assert arrays["contacts"].dtype == bool and arrays["contacts"].shape == (150, 4) and notes == []
    settled = np.abs(np.arange(150)[:, None] - [30, 60, 90, 120]).min(axis=1) > 2  # away from the phases' edges
    expected = np.broadcast_to(touching[:, None], (150, 4))
    np.testing.assert_array_equal(arrays["contacts"][settled], expected[settled])
    assert "positions" not in arrays and "rotations_6d" not in arrays


def test_contacts_are_left_out_for_a_rig_without_feet():
    motion = kinema.read_bvh(corpus_file("opencollar_StiffNeck.bvh"))  # hips to neck: no legs
    arrays, notes = compute_features(motion, up="y", metres_per_unit=0.0254)
    assert "contacts" not in arrays and "contact_joints" not in arrays
    assert notes == [
        "contacts left out: no foot joints found (kinema roles FILE shows the body roles found): "
        "name the ankles with feet="
    ]


# -- upright -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["pybvh_bvh_test1.bvh", "video2bvh_cxk.bvh"])
def test_upright_turns_a_z_up_file_exactly(name):
    motion = kinema.read_bvh(corpus_file(name))
    assert guess_up_axis(motion) == UpAxis.parse("z")
    turned = upright(motion, "z", "y")
    turn = UpAxis.parse("z").rotation_to("y")
    before, after = motion.world(), turned.world()
    scale = np.ptp(before.positions.reshape(-1, 3), axis=0).max()
    np.testing.assert_allclose(after.positions, before.positions @ turn.T, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(after.end_positions, before.end_positions @ turn.T, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(after.rotations, turn @ before.rotations @ turn.T, rtol=0, atol=1e-12)
    assert guess_up_axis(turned) == UpAxis.parse("y")
    assert guess_units(turned, "y") == guess_units(motion, "z")
    back = upright(turned, "y", "z")
    assert back.skeleton == motion.skeleton
    np.testing.assert_array_equal(back.values, motion.values)  # relabelled channels: nothing re-encoded


def test_upright_handles_upside_down_and_partial_channels():
    motion = kinema.read_bvh(corpus_file("bvhio_test_bandai-rewritten.bvh"))  # a root with rotations only
    for up in ("-y", "x", "-z"):
        turned = upright(motion, "y", up)
        turn = UpAxis.parse("y").rotation_to(up)
        np.testing.assert_allclose(turned.world().positions, motion.world().positions @ turn.T, rtol=0, atol=1e-9)
    assert upright(motion, "y", "y") is motion


# -- harmonize ---------------------------------------------------------------------------------------------


def _by_name(motion):
    pose = motion.world().positions
    return {n: pose[:, j] for j, n in enumerate(motion.skeleton.names)}


def test_harmonize_puts_joints_in_the_reference_order():
    """GAMES-105's three files list the same 20 joints in three orders."""
    ref = kinema.read_bvh(corpus_file("games105_walk60.bvh")).skeleton
    clip = kinema.read_bvh(corpus_file("games105_walk_forward.bvh"))
    assert clip.skeleton.names != ref.names and set(clip.skeleton.names) == set(ref.names)
    out, notes = harmonize(clip, ref.names, ref.parents)
    assert out.skeleton.names == ref.names and np.array_equal(out.skeleton.parents, ref.parents)
    assert notes == []
    assert skeleton_signature(out.skeleton.names, out.skeleton.parents) == skeleton_signature(ref.names, ref.parents)
    before, after = _by_name(clip), _by_name(out)
    for name in ref.names:
        np.testing.assert_allclose(after[name], before[name], rtol=0, atol=1e-12)
    assert len(out.skeleton.end_parents) == len(clip.skeleton.end_parents)
    np.testing.assert_allclose(np.sort(out.world().end_positions, axis=1), np.sort(clip.world().end_positions, axis=1))


def test_harmonize_matches_namespaced_names_and_drops_leaf_joints():
    """Mixamo's rigs differ in their namespace (mixamorig7: / mixamorig:) and Malcolm has eyes Joe lacks."""
    ref = kinema.read_bvh(corpus_file("mixamo_Joe_Walk-In-Circle.bvh")).skeleton
    clip = kinema.read_bvh(corpus_file("mixamo_Malcolm_Gangnam-Style.bvh"))
    out, notes = harmonize(clip, ref.names, ref.parents)
    assert out.skeleton.names == ref.names
    assert any("dropped 2 joints" in n and "Eye" in n for n in notes) and any("renamed" in n for n in notes)
    before = _by_name(clip)
    for j, name in enumerate(ref.names):
        original = "mixamorig:" + name.split(":", 1)[1]
        np.testing.assert_allclose(out.world().positions[:, j], before[original], rtol=0, atol=1e-9)


def test_harmonize_aliases_and_failures():
    cmu = kinema.read_bvh(corpus_file("cmu_12_01.bvh"))
    lafan = kinema.read_bvh(corpus_file("lafan1_bvhtools_test.bvh")).skeleton
    with pytest.raises(DatasetError, match=r"no joint 'LeftToe' \(did you mean 'LeftToeBase'\?\)"):
        harmonize(cmu, lafan.names, lafan.parents)
    aliases = {"LeftToe": ["LeftToeBase"], "RightToe": ["RightToeBase"], "Spine2": ["Neck1"]}
    with pytest.raises(DatasetError, match="hangs from"):  # CMU has LHipJoint between Hips and LeftUpLeg
        harmonize(cmu, lafan.names, lafan.parents, aliases)
    with pytest.raises(DatasetError, match="'Spine1' matches both 'Spine1' and 'Spine2'"):
        harmonize(cmu, lafan.names, lafan.parents, {**aliases, "Spine2": ["Spine1"]})
    hangs = "'LeftUpLeg' hangs from 'LHipJoint', the reference's 'LeftUpLeg' from 'no parent'"
    with pytest.raises(DatasetError, match=hangs):
        harmonize(cmu, ["LeftUpLeg", "LeftLeg"], [-1, 0])


def test_conform_frame_rate_and_frames():
    motion = kinema.read_bvh(corpus_file("cmu_12_01.bvh"))
    out = conform_frame_rate(motion, 30.0)
    assert out.fps == 30.0 and out.num_frames == int(np.floor((motion.num_frames - 1) / motion.fps * 30 + 1e-6)) + 1
    assert conform_frame_rate(out, 30.0) is out
    empty = kinema.read_bvh(corpus_file("noitom_PNS.bvh"))
    assert conform_frame_rate(empty, 30.0).num_frames == 0 and conform_frame_rate(empty, 30.0).fps == 30.0
