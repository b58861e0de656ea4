"""Physics-based characters (kinema.physics): export exactness on the corpus, masses, MuJoCo and its URDF
loader, inverse dynamics against physics we know, tracking, standing balance, pushes.

MuJoCo is the ``physics`` extra (in ``test`` too, so CI runs these); without it the tests skip.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import kinema
from kinema.errors import BVHError, PhysicsError
from kinema.physics import (
    build_character,
    build_model,
    mjcf,
    motion_from_qpos,
    qpos_from_motion,
    read_qpos,
    urdf,
    write_mjcf,
    write_qpos,
)
from kinema.physics.anthropometry import DE_LEVA_1996, classify
from kinema.physics.character import GRAVITY

from .conftest import bvh_files, corpus_file

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is not installed: pip install 'kinema[physics]'")

TOLERANCE = 1e-4  # metres: the exactness bound
ROOT = Path(__file__).resolve().parents[1]


def _read(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the corpus's quirks are the reader's tests
        return kinema.read_bvh(path, **kwargs)


def _sample(motion, count=6):
    if motion.num_frames == 0:
        return motion.rest_pose()
    return motion[np.unique(np.linspace(0, motion.num_frames - 1, min(count, motion.num_frames)).round().astype(int))]


def _mujoco_points(model, character, qpos) -> np.ndarray:
    """MuJoCo's kinematics of each ``qpos`` row: its bodies named after the joints, then its End Site
    sites, ``(frames, J + E, 3)`` in metres."""
    data = mujoco.MjData(model)
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in character.skeleton.names]
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in character.site_names]
    assert min(bodies + sites + [0]) >= 0, "a body or site is not named after its joint"
    out = np.empty((len(qpos), len(bodies) + len(sites), 3))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        out[k] = np.concatenate([data.xpos[bodies], data.site_xpos[sites]])
    return out


def _kinema_points(character, motion) -> np.ndarray:
    """The core's FK of ``motion``, joints then End Sites, in MuJoCo's world (metres, Z up)."""
    pose = motion.world()
    return (
        np.concatenate([pose.positions, pose.end_positions], axis=1) @ character.rotation.T * character.metres_per_unit
    )


def _worst_error(character, motion) -> float:
    """Largest distance (m) between MuJoCo's bodies and sites, set from qpos, and kinema's FK."""
    model = build_model(character)
    mujocos = _mujoco_points(model, character, qpos_from_motion(character, motion))
    return float(np.abs(mujocos - _kinema_points(character, motion)).max())


@pytest.mark.parametrize("path", bvh_files(), ids=lambda p: p.name)
def test_qpos_puts_every_body_at_kinemas_fk(path):
    """Exactness: qpos from the clip, MuJoCo's kinematics, every body and End Site at the core's FK (1e-4 m);
    and back: the motion of a qpos puts every joint where MuJoCo's kinematics of that qpos does."""
    try:
        motion = _read(path)
    except BVHError:
        pytest.skip(f"{path.name} is unreadable on purpose")
    character = build_character(motion)
    sample = _sample(motion)
    model = build_model(character)
    qpos = qpos_from_motion(character, sample)
    mujocos = _mujoco_points(model, character, qpos)
    assert np.abs(mujocos - _kinema_points(character, sample)).max() < TOLERANCE
    for dof, adr in zip(character.dofs, character.dof_qpos):  # MuJoCo numbers the state as we do
        assert model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, dof.name)] == adr
    back = motion_from_qpos(character, qpos, sample.frame_time, reference=sample)
    assert back.skeleton == motion.skeleton
    assert np.abs(_kinema_points(character, back) - mujocos).max() < TOLERANCE


@pytest.mark.parametrize("name", ["makehuman_walk1.bvh", "makehuman_tpose.bvh", "lafan1resolved_Geno_bind.bvh"])
def test_exact_with_position_channels_added_to_offsets(name):
    motion = _read(corpus_file(name), offsets="add")
    character = build_character(motion)
    assert any(d.kind == "slide" for d in character.dofs) or name == "makehuman_walk1.bvh"
    assert _worst_error(character, _sample(motion)) < TOLERANCE


def test_joint_types_follow_the_channels():
    """Hinges in channel order, slides for position channels, a free root, End Sites as sites."""
    motion = _read(corpus_file("bandai1_bow_active_001.bvh"))  # position channels on every joint, ZXY
    character = build_character(motion)
    model = mujoco.MjModel.from_xml_string(mjcf(character))
    skel = motion.skeleton
    assert model.nbody == skel.num_joints + 1 and model.nsite == len(skel.end_parents)
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, skel.names[0])
    assert model.jnt_type[root] == mujoco.mjtJoint.mjJNT_FREE
    j = skel.index("UpperArm_L")
    names = [c for c in skel.channels[j]]
    kinds = {"position": mujoco.mjtJoint.mjJNT_SLIDE, "rotation": mujoco.mjtJoint.mjJNT_HINGE}
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"UpperArm_L_{c}") for c in names]
    positions = [i for i, c in zip(ids, names) if "position" in c]
    rotations = [i for i, c in zip(ids, names) if "rotation" in c]
    assert all(model.jnt_type[i] == kinds["position"] for i in positions)
    assert all(model.jnt_type[i] == kinds["rotation"] for i in rotations)
    axes = [np.eye(3)["XYZ".index(c[0])] for c in names if "rotation" in c]
    assert np.array_equal(model.jnt_axis[rotations], axes)  # in the file's channel order
    assert sorted(positions) == positions and max(positions) < min(rotations)  # slides, then hinges
    assert model.nu == len(character.dofs) and model.opt.gravity[2] == pytest.approx(-GRAVITY)


def test_one_and_two_channel_joints_are_exact():
    motion = _read(corpus_file("bvhio_test_bandai-rewritten.bvh"))  # a root with one rotation channel
    character = build_character(motion)
    assert _worst_error(character, _sample(motion)) < TOLERANCE
    skel = kinema.Skeleton(
        names=("root", "a", "b", "c"),
        parents=np.array([-1, 0, 1, 2]),
        offsets=np.array([[0, 0, 0], [0, 0.3, 0], [0, 0.3, 0], [0, 0.3, 0]]),
        channels=(
            ("Xposition", "Yposition", "Zposition", "Yrotation"),
            ("Xrotation",),
            ("Zrotation", "Xrotation"),
            ("Yrotation", "Zrotation", "Xrotation"),
        ),
        end_parents=np.array([3]),
        end_offsets=np.array([[0, 0.2, 0]]),
    )
    rng = np.random.default_rng(1)
    values = rng.uniform(-170, 170, (20, skel.num_channels))
    values[:, :3] = rng.uniform(-1, 1, (20, 3))
    chain = kinema.Motion(skel, values, 1 / 30)
    c = build_character(chain, up="y", metres_per_unit=1.0)
    assert _worst_error(c, chain) < TOLERANCE


@pytest.mark.parametrize("total, table", [(70.0, "male"), (55.5, "female"), (102.0, "male")])
def test_masses_sum_to_the_total_and_follow_de_leva(total, table):
    motion = _read(corpus_file("lafan1_bvhtools_test.bvh"))
    character = build_character(motion, total_mass=total, table=table)
    model = build_model(character)
    assert model.body_mass.sum() == pytest.approx(total, rel=1e-12)
    assert mujoco.mj_getTotalmass(model) == pytest.approx(total, rel=1e-12)
    rows = DE_LEVA_1996[table]
    norm = sum(r.mass * (1 if s in ("head", "trunk") else 2) for s, r in rows.items())  # the table sums to ~100%
    skel = motion.skeleton
    for joints, segment, sides in (
        (("LeftUpLeg", "RightUpLeg"), "thigh", 2),
        (("LeftLeg", "RightLeg"), "shank", 2),
        (("LeftArm", "RightArm"), "upper_arm", 2),
        (("Neck", "Head"), "head", 1),
    ):
        got = sum(character.masses[skel.index(j)] for j in joints)
        assert got == pytest.approx(total * sides * rows[segment].mass / norm, rel=1e-9)
    assert np.all(np.linalg.eigvalsh(character.inertias) > 0)


def test_segments_found_by_name_across_rigs():
    cases = {
        "lafan1_bvhtools_test.bvh": {
            "LeftShoulder": "trunk",
            "LeftArm": "upper_arm",
            "LeftToe": "foot",
            "Hips": "trunk",
        },
        "perfume_A_test.bvh": {
            "RightCollar": "trunk",
            "RightShoulder": "upper_arm",
            "RightElbow": "forearm",
            "RightWrist": "hand",
            "RightHip": "thigh",
            "RightKnee": "shank",
        },
        "cmu_12_01.bvh": {"LHipJoint": "trunk", "LeftUpLeg": "thigh", "LThumb": "hand", "Neck1": "head"},
        "opencollar_oc_stand_boy01.bvh": {"hip": "trunk", "lShldr": "upper_arm", "lShin": "shank", "abdomen": "trunk"},
    }
    for name, expected in cases.items():
        skel = _read(corpus_file(name)).skeleton
        segments = dict(zip(skel.names, classify(skel)))
        assert {j: segments[j] for j in expected} == expected, name


def test_urdf_loads_in_mujocos_urdf_loader(tmp_path):
    motion = _read(corpus_file("cmu_12_01.bvh"))
    character = build_character(motion)
    path = tmp_path / "cmu.urdf"
    path.write_text(urdf(character))
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.body_mass.sum() == pytest.approx(character.total_mass, rel=1e-9)
    skel = motion.skeleton
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in skel.names]
    assert min(bodies) > 0
    # the root is the base (MuJoCo's URDF loader fixes it at the origin): compare in the root's frame
    data = mujoco.MjData(model)
    sample = _sample(motion, 4)
    angles = qpos_from_motion(character, sample)
    pose = sample.world()
    for k in range(sample.num_frames):
        for dof, adr in zip(character.dofs, character.dof_qpos):
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, dof.name)
            data.qpos[model.jnt_qposadr[joint]] = angles[k, adr]
        mujoco.mj_kinematics(model, data)
        rel = (pose.positions[k] - pose.positions[k, 0]) @ pose.rotations[k, 0] * character.metres_per_unit
        assert np.abs(data.xpos[bodies] - data.xpos[bodies[0]] - rel).max() < TOLERANCE


def test_qpos_file_puts_mujocos_bodies_at_kinemas_fk(tmp_path):
    """The qpos file, read back and set frame by frame on the exported MJCF as MuJoCo compiles it from the
    file, puts every body at the core's FK of the clip; its joint names are MuJoCo's, in qpos order."""
    motion = _read(kinema.sample_path())
    character = build_character(motion)
    write_mjcf(character, tmp_path / "walk.xml")
    write_qpos(character, motion, tmp_path / "q.npz")
    clip = read_qpos(tmp_path / "q.npz")
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "walk.xml"))
    assert clip.qpos.shape == (motion.num_frames, model.nq) and clip.fps == pytest.approx(
        1 / 0.0083333
    )  # its Frame Time
    frames = np.arange(0, motion.num_frames, 25)
    mujocos = _mujoco_points(model, character, clip.qpos[frames])
    assert np.abs(mujocos - _kinema_points(character, motion[frames])).max() < TOLERANCE
    by_address = np.argsort(model.jnt_qposadr)
    assert clip.joint_names == tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in by_address)
    assert clip.up == "+Y" and np.load(tmp_path / "q.npz")["qpos"].shape == clip.qpos.shape  # numpy reads it too


def test_a_file_that_is_not_a_qpos_file_is_one_line(tmp_path):
    text, other = tmp_path / "q.npz", tmp_path / "other.npz"
    text.write_text("qpos\n")
    np.savez(other, qpos=np.zeros((2, 7)))
    for path, message in ((text, "not an .npz archive"), (other, "no 'fps'")):
        with pytest.raises(PhysicsError, match=message) as error:
            read_qpos(path)
        assert str(path) in str(error.value) and "\n" not in str(error.value)
    np.savez(other, qpos=np.zeros(3), fps=30.0, metres_per_unit=1.0, up="Y", joint_names=["root"])
    with pytest.raises(PhysicsError, match="shape"):
        read_qpos(other)


def test_the_package_exports_what_its_documentation_names_and_imports_without_a_cycle():
    """kinema.physics' docstring and the README's Physics section name only what ``__all__`` exports; the
    package's modules import each other without a cycle."""
    import kinema.physics as physics

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Physics") : readme.index("## Datasets")]
    named = set(re.findall(r":(?:func|class):`(\w+)`", physics.__doc__))
    for line in re.findall(r"from kinema\.physics import ([\w, ]+)", section):
        named |= {n.strip() for n in line.split(",")}
    assert named and named <= set(physics.__all__) and all(hasattr(physics, n) for n in physics.__all__)
    imports = {}
    for path in (ROOT / "src" / "kinema" / "physics").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 1 and n.module}
        imports[path.stem] = found - {"__init__"}

    def reaches(start, goal, seen=()):
        return any(m == goal or (m not in seen and reaches(m, goal, (*seen, m))) for m in imports.get(start, ()))

    assert [m for m in imports if reaches(m, m)] == []


def test_import_kinema_does_not_import_mujoco():
    code = "import sys, kinema, kinema.physics, kinema.cli; assert 'mujoco' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_without_mujoco_the_error_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(PhysicsError, match="pip install"):
        build_model(build_character(_read(kinema.sample_path())))


def test_a_skeleton_mujoco_rejects_is_one_line():
    skel = kinema.Skeleton(
        names=("world", "a"),  # MuJoCo's world body has that name
        parents=np.array([-1, 0]),
        offsets=np.array([[0.0, 0, 0], [0, 0.5, 0]]),
        channels=(("Xposition", "Yposition", "Zposition", "Zrotation"), ("Xrotation",)),
    )
    character = build_character(kinema.Motion(skel, np.zeros((2, 5)), 1 / 30), up="y", metres_per_unit=1.0)
    with pytest.raises(PhysicsError, match="repeated name 'world'") as error:
        build_model(character)
    assert "\n" not in str(error.value)


def test_bad_parameters_are_physics_errors():
    motion = _read(kinema.sample_path())
    for kwargs in ({"total_mass": 0}, {"table": "child"}, {"metres_per_unit": -1.0}, {"frequency": float("nan")}):
        with pytest.raises(PhysicsError):
            build_character(motion, **kwargs)
