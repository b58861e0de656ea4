"""kinema.fit_positions and ``kinema fit``: motion fitted back to joint positions made from real files.

The positions come from files the fit was not tuned on (the fit was tuned on cmu_05_02,
cmu-altconv_05_06, mixamo_Joe_Walk-In-Circle, bandai2_walk_elderly_004 and pybvh_bvh_test1): at
Blender's sampled frames, from Blender's own forward kinematics (the corpus oracles, a reference
kinema did not write), and over runs of consecutive frames (for noise, jitter and flips) from the
core's forward kinematics. They are turned into metres and +Y up with the unit and up axis that
tests/data/corpus_axes.tsv gives for each file (reviewed by eye, not guessed by kinema). On a plain
clone the package's CMU sample (cmu_12_01) runs; the rest need the corpus.

Measures, defined once:

* error: the distance between a fitted joint (the output's FK, in metres) and the clean position;
* jitter: the mean norm of the third finite difference (jerk per frame cubed) of joint positions
  over all frames and joints, in metres;
* a flip: a frame where a joint that has a position below it turns by more than 30 degrees in world
  space from the frame before while the clean motion's joint turns by less than 15 degrees.
"""

from __future__ import annotations

import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import kinema
from kinema.body import find_roles
from kinema.body.ground import UpAxis
from kinema.errors import FormatError, IKError
from kinema.ik.fit import DEFAULT_SMOOTH, fit, smooth_positions
from kinema.io.positions import read_positions

from .conftest import DATA, corpus_file, oracle_path

FILES = [
    "cmu_12_01.bvh",  # CMU (cgspeed), the package's sample: runs on a plain clone
    "mixamo_Malcolm_Gangnam-Style.bvh",  # Mixamo, units of about half a centimetre
    "lafan1_bvhtools_test.bvh",  # LAFAN1: the rest pose lies flat along +X
    "bandai1_dance-short_normal_001.bvh",  # Bandai-Namco: a root at the origin under hips that travel
    "video2bvh_cxk.bvh",  # Z up, millimetres
]
# Human3.6M's 17 joints by body role, with its names and parents
H36M = (
    ("hips", "Hip", -1),
    ("right_thigh", "RHip", 0),
    ("right_shin", "RKnee", 1),
    ("right_foot", "RFoot", 2),
    ("left_thigh", "LHip", 0),
    ("left_shin", "LKnee", 4),
    ("left_foot", "LFoot", 5),
    ("spine", "Spine", 0),
    ("chest", "Thorax", 7),
    ("neck", "Neck/Nose", 8),
    ("head", "Head", 9),
    ("left_upper_arm", "LShoulder", 8),
    ("left_forearm", "LElbow", 11),
    ("left_hand", "LWrist", 12),
    ("right_upper_arm", "RShoulder", 8),
    ("right_forearm", "RElbow", 14),
    ("right_hand", "RWrist", 15),
)
RUN = 240  # consecutive frames for the noisy, subset and CLI tests


@cache
def axes() -> dict[str, tuple[str, float]]:
    """File -> (true up axis, metres per unit) from tests/data/corpus_axes.tsv."""
    out = {}
    for line in (DATA / "corpus_axes.tsv").read_text().splitlines():
        parts = line.split("\t")
        if line.startswith("#") or parts[0] == "file" or len(parts) < 4 or not parts[3]:
            continue
        out[parts[0]] = (parts[1], float(parts[3]))
    return out


@cache
def clip(name: str) -> kinema.Motion:
    return kinema.read_bvh(corpus_file(name))


def to_metres(name: str, points: np.ndarray) -> np.ndarray:
    """Points in the file's units and axes, in metres with +Y up."""
    up, mpu = axes()[name]
    return points @ UpAxis.parse(up).rotation_to("y").T * mpu


@cache
def oracle(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Blender's FK at its sampled frames: (frame indices, joint positions in the file's units)."""
    with np.load(oracle_path(corpus_file(name)), allow_pickle=False) as data:
        assert list(data["names"]) == list(clip(name).skeleton.names)
        return data["frame_indices"], data["positions"].astype(np.float64)


@cache
def run(name: str) -> tuple[kinema.Motion, np.ndarray]:
    """RUN consecutive frames from a tenth into the clip (past a first T-pose frame) and their clean
    positions in metres (+Y up) by the core's FK."""
    m = clip(name)
    start = m.num_frames // 10
    part = m[start : start + RUN]
    return part, to_metres(name, part.world().positions)


def fitted_metres(name: str, motion: kinema.Motion) -> np.ndarray:
    return to_metres(name, motion.world().positions)


def jitter(x: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(np.diff(x, 3, axis=0), axis=-1)))


def turns(rotations: np.ndarray) -> np.ndarray:
    """Degrees each world rotation ``(F, J, 3, 3)`` turns from the frame before ``(F - 1, J)``."""
    c = (np.einsum("fjik,fjik->fj", rotations[1:], rotations[:-1]) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def flips(fitted: np.ndarray, clean: np.ndarray, joints: list[int]) -> int:
    a, b = turns(fitted)[:, joints], turns(clean)[:, joints]
    return int(np.sum((a > 30) & (b < 15)))


def aimed(skel: kinema.Skeleton, positioned: list[int]) -> list[int]:
    """Joints with a positioned joint below them: the ones whose rotation the positions decide."""
    inside = set(positioned)
    return [j for j in range(len(skel)) if any(int(k) in inside for k in skel.subtree(j)[1:])]


# -- the fits ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", FILES)
def test_exact_skeleton_from_blender_positions(name):
    """Template = the file itself, and its rest pose alone: the fit puts every joint on Blender's FK."""
    m = clip(name)
    frames, positions = oracle(name)
    target = to_metres(name, positions)
    up, mpu = axes()[name]
    for template in (m, m.rest_pose(), m.skeleton):
        done = fit(target, m.skeleton.names, m.skeleton.parents, template, fps=m.fps, template_up=up)
        assert done.motion.skeleton == m.skeleton  # offsets, hierarchy, channels: the template's own
        assert done.metres_per_unit == pytest.approx(mpu, rel=1e-4)  # measured, not guessed
        e = np.linalg.norm(fitted_metres(name, done.motion) - target, axis=-1)
        assert np.median(e) <= 0.002, (name, np.median(e))
        assert np.percentile(e, 95) <= 0.005, (name, np.percentile(e, 95))
        np.testing.assert_allclose(done.errors, e.reshape(done.errors.shape), atol=1e-6)


@pytest.mark.parametrize("name", FILES)
def test_noisy_positions(name):
    """1 cm of Gaussian noise (fixed seed), smoothed at the default (the cutoff from the clip's residuals):
    within 1.5 cm of the clean positions, no more jitter than the clean motion, no flips of the body."""
    part, clean = run(name)
    noisy = clean + np.random.default_rng(16).normal(0.0, 0.01, clean.shape)
    up = axes()[name][0]
    done = fit(
        noisy,
        part.skeleton.names,
        part.skeleton.parents,
        part.rest_pose(),
        fps=part.fps,
        smooth=DEFAULT_SMOOTH,
        template_up=up,
    )
    out = fitted_metres(name, done.motion)
    e = np.linalg.norm(out - clean, axis=-1)
    assert np.median(e) <= 0.015, (name, np.median(e))
    assert jitter(out) <= jitter(clean), (name, jitter(out), jitter(clean))
    # flips of the body's joints (fingers' bones of 3 cm have no direction under 1 cm of noise)
    body = [find_roles(clip(name))[role] for role, _, _ in H36M]
    assert flips(done.motion.world().rotations, part.world().rotations, aimed(part.skeleton, body)) == 0


def h36m_positions(name: str) -> tuple[kinema.Motion, list[int], np.ndarray]:
    part, clean = run(name)
    roles = find_roles(clip(name))
    joints = [roles[role] for role, _, _ in H36M]
    return part, joints, clean[:, joints]


@pytest.mark.parametrize("name", FILES)
def test_h36m_subset(name):
    """Human3.6M's 17 joints (its names, paired by body role) on the whole skeleton: within 5 mm at those
    joints, no flips, the rest keeping their rest rotation."""
    part, joints, target = h36m_positions(name)
    names = [n for _, n, _ in H36M]
    parents = [p for _, _, p in H36M]
    up = axes()[name][0]
    done = fit(target, names, parents, part.rest_pose(), fps=part.fps, template_up=up)
    assert done.pairs == {part.skeleton.names[j]: n for j, n in zip(joints, names)}
    e = np.linalg.norm(fitted_metres(name, done.motion)[:, joints] - target, axis=-1)
    assert np.median(e) <= 0.005, (name, np.median(e))
    assert flips(done.motion.world().rotations, part.world().rotations, aimed(part.skeleton, joints)) == 0
    unpaired = [j for j in range(len(part.skeleton)) if j not in joints and not aimed(part.skeleton, joints).count(j)]
    local = done.motion.local_rotations()[:, unpaired]
    np.testing.assert_allclose(local, np.broadcast_to(np.eye(3), local.shape), atol=1e-9)


@pytest.mark.parametrize("name", FILES)
def test_without_template(name):
    """No template: the bones' lengths are recovered, every joint put on Blender's positions."""
    m = clip(name)
    _, positions = oracle(name)
    target = to_metres(name, positions)
    done = fit(target, m.skeleton.names, m.skeleton.parents, fps=m.fps)
    built = done.motion.skeleton
    assert built.names == m.skeleton.names and np.array_equal(built.parents, m.skeleton.parents)
    true = np.linalg.norm(m.local_translations()[0], axis=1) * axes()[name][1]
    rigid = [j for j in range(len(built)) if built.parents[j] >= 0 and built.names[j] not in done.varying]
    np.testing.assert_allclose(np.linalg.norm(built.offsets[rigid], axis=1), true[rigid], atol=0.002)
    e = np.linalg.norm(done.motion.world().positions - target, axis=-1)
    assert np.median(e) <= 0.002 and np.percentile(e, 95) <= 0.005
    assert len(built.end_parents) == sum(1 for j in range(len(built)) if not built.child_lists[j])


def test_bone_of_varying_length_gets_position_channels():
    """Bandai-Namco's hips travel away from a root that stays at the origin: the hips take their position
    through position channels, with a template and without one."""
    name = "bandai1_dance-short_normal_001.bvh"
    m = clip(name)
    _, positions = oracle(name)
    target = to_metres(name, positions)
    built = fit(target, m.skeleton.names, m.skeleton.parents, fps=m.fps)
    assert built.varying == ("Hips",)
    assert built.motion.skeleton.channels[1][:3] == ("Xposition", "Yposition", "Zposition")
    assert all(len(c) == 3 for c in built.motion.skeleton.channels[2:])  # rigid bones: rotations only
    with_template = fit(target, m.skeleton.names, m.skeleton.parents, m.rest_pose(), fps=m.fps, template_up="y")
    assert with_template.varying == ("Hips",)


def test_unit_is_measured_not_guessed():
    """A CMU clip scaled to a figure 1.4 m tall: the unit is the bones' ratio, whatever the height says."""
    m = clip("cmu_12_01.bvh")
    _, positions = oracle("cmu_12_01.bvh")
    scale = 0.056  # metres per CMU unit (the height guess and corpus_axes say about 0.068)
    done = fit(positions * scale, m.skeleton.names, m.skeleton.parents, m.rest_pose(), fps=m.fps, template_up="y")
    assert done.metres_per_unit == pytest.approx(scale, rel=1e-6)
    assert kinema.guess_units(m).metres_per_unit != pytest.approx(scale, rel=0.05)


def test_z_up_positions():
    """Positions given +Z up (``up="z"``) fit as the same positions given +Y up."""
    m, clean = run("cmu_12_01.bvh")
    z_up = clean @ UpAxis.parse("y").rotation_to("z").T
    a = fit(clean, m.skeleton.names, m.skeleton.parents, m.rest_pose(), fps=m.fps, template_up="y")
    b = fit(z_up, m.skeleton.names, m.skeleton.parents, m.rest_pose(), fps=m.fps, up="z", template_up="y")
    np.testing.assert_allclose(b.motion.world().positions, a.motion.world().positions, atol=1e-9)


def test_straight_arm_does_not_flip():
    """An elbow held straight for a second while the arm swings: the arm's twist carries on, no flip, and
    the arm bends again the way it did."""
    m, _ = run("cmu_12_01.bvh")
    values = m.values.copy()
    skel = m.skeleton
    for joint in ("LeftForeArm", "RightForeArm"):
        cols = skel.channel_starts[skel.index(joint)] + np.arange(3)
        values[60:180, cols] = 0.0  # straight (the rest pose's arm is straight)
        arm = skel.channel_starts[skel.index(joint.replace("Fore", ""))] + np.arange(3)
        values[60:180, arm] += np.linspace(0, 70, 120)[:, None]  # the straight arm sweeps 70 degrees
    straight = m.replace(values=values)
    target = to_metres("cmu_12_01.bvh", straight.world().positions)
    done = fit(target, skel.names, skel.parents, m.rest_pose(), fps=m.fps, template_up="y")
    e = np.linalg.norm(fitted_metres("cmu_12_01.bvh", done.motion) - target, axis=-1)
    assert np.median(e) <= 0.002
    held = slice(61, 179)  # turns between frames that are both straight
    for joint in ("LeftArm", "LeftForeArm", "RightArm", "RightForeArm"):
        j = skel.index(joint)
        fitted, source = turns(done.motion.world().rotations)[held, j], turns(straight.world().rotations)[held, j]
        assert fitted.max() <= source.max() + 5, (joint, fitted.max(), source.max())


def test_euler_angles_are_continuous():
    """The written channels never jump by a turn or a half turn between frames (they are unwrapped)."""
    m, clean = run("cmu_12_01.bvh")
    done = fit(clean, m.skeleton.names, m.skeleton.parents, m.rest_pose(), fps=m.fps, template_up="y")
    _, _, cols = m.skeleton.position_channels
    rot_cols = np.setdiff1d(np.arange(m.skeleton.num_channels), cols)
    assert np.abs(np.diff(done.motion.values[:, rot_cols], axis=0)).max() < 90


def test_smoothing_never_amplifies():
    """The low-pass keeps slow motion and never adds energy: white noise comes out weaker at every frame
    rate, a 0.5 Hz swing unchanged."""
    rng = np.random.default_rng(3)
    for fps in (24.0, 30.0, 60.0, 120.0):
        noise = rng.normal(size=(600, 4, 3))
        out = smooth_positions(noise, fps, DEFAULT_SMOOTH)
        assert np.std(out) < np.std(noise)
        assert jitter(out) < jitter(noise)
        t = np.arange(600) / fps
        swing = np.sin(2 * np.pi * 0.5 * t)[:, None, None] * np.ones((1, 4, 3))
        np.testing.assert_allclose(smooth_positions(swing, fps, DEFAULT_SMOOTH), swing, atol=0.01)
    assert smooth_positions(noise, 30.0, None) is not None
    np.testing.assert_array_equal(smooth_positions(noise, 30.0, None), noise)


def test_caller_mistakes():
    m = clip("cmu_12_01.bvh")
    p = np.zeros((3, len(m.skeleton), 3))
    with pytest.raises(IKError, match="parents"):
        kinema.fit_positions(p, m.skeleton.names)
    with pytest.raises(IKError, match="shape"):
        kinema.fit_positions(p[0], m.skeleton.names, m.skeleton.parents)
    with pytest.raises(IKError, match="no joint"):
        kinema.fit_positions(p[:, :2], ["a", "b"], None, m.rest_pose())
    bad = p.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(IKError, match="frame 1, joint 2"):
        kinema.fit_positions(bad, m.skeleton.names, m.skeleton.parents)


# -- the command ---------------------------------------------------------------------------------------------------


def kinema_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kinema", *args], capture_output=True, text=True, timeout=120)


def write_positions(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def test_cli_fit_with_and_without_template(tmp_path):
    m, clean = run("cmu_12_01.bvh")
    npz = write_positions(
        tmp_path / "pos.npz",
        positions=clean,
        names=np.array(m.skeleton.names),
        parents=m.skeleton.parents,
        fps=np.array(m.fps),
    )
    template = tmp_path / "rest.bvh"
    kinema.write_bvh(m.rest_pose(), template)
    out = tmp_path / "out.bvh"
    report = tmp_path / "fit.json"
    r = kinema_cli("fit", str(npz), "-o", str(out), "--skeleton", str(template), "--report", str(report))
    assert r.returncode == 0, r.stderr
    assert "error median" in r.stdout and f"wrote {out}" in r.stderr
    back = kinema.read_bvh(out)
    assert back.skeleton == m.skeleton and back.num_frames == RUN and back.fps == pytest.approx(m.fps)
    assert out.read_text().split("MOTION")[0] == template.read_text().split("MOTION")[0]  # its HIERARCHY lines
    e = np.linalg.norm(fitted_metres("cmu_12_01.bvh", back) - clean, axis=-1)
    assert np.median(e) <= 0.002
    import json

    assert json.loads(report.read_text())["error_m"]["median"] <= 0.002
    built = tmp_path / "built.bvh"
    r = kinema_cli("fit", str(npz), "-o", str(built), "--smooth")
    assert r.returncode == 0, r.stderr
    assert "smoothed at " in r.stdout
    assert kinema.read_bvh(built).skeleton.names == m.skeleton.names


def test_cli_fit_h36m_onto_a_skeleton(tmp_path):
    part, joints, target = h36m_positions("cmu_12_01.bvh")
    npz = write_positions(
        tmp_path / "h36m.npz",
        positions=target,
        names=np.array([n for _, n, _ in H36M]),
        parents=np.array([p for _, _, p in H36M]),
    )
    out = tmp_path / "out.bvh"
    r = kinema_cli("fit", str(npz), "-o", str(out), "--skeleton", str(corpus_file("cmu_12_01.bvh")), "--fps", "120")
    assert r.returncode == 0, r.stderr
    assert "17 of 31 joints" in r.stdout
    back = kinema.read_bvh(out)
    assert back.fps == pytest.approx(120.0)
    e = np.linalg.norm(fitted_metres("cmu_12_01.bvh", back)[:, joints] - target, axis=-1)
    assert np.median(e) <= 0.005


def _bad_files(tmp_path: Path) -> list[tuple[Path, str]]:
    p = np.zeros((4, 3, 3))
    names = np.array(["Hips", "Spine", "Head"])
    text = tmp_path / "text.npz"
    text.write_text("hello\n")
    damaged = tmp_path / "damaged.npz"
    write_positions(damaged, positions=p, names=names)
    damaged.write_bytes(damaged.read_bytes()[:200])
    nan = p.copy()
    nan[2, 1, 0] = np.nan
    objects = np.array(["a", 1, None], dtype=object)
    return [
        (text, "not an .npz archive"),
        (damaged, ".npz archive"),
        (write_positions(tmp_path / "shape.npz", positions=p[:, :, :2], names=names), "shape (frames, joints, 3)"),
        (write_positions(tmp_path / "nan.npz", positions=nan, names=names), "frame 2, joint 1"),
        (write_positions(tmp_path / "nonames.npz", positions=p), "'positions' (frames, joints, 3) and 'names'"),
        (write_positions(tmp_path / "count.npz", positions=p, names=names[:2]), "3 strings"),
        (write_positions(tmp_path / "parent.npz", positions=p, names=names, parents=np.array([-1, 0, 7])), "parent 7"),
        (write_positions(tmp_path / "loop.npz", positions=p, names=names, parents=np.array([-1, 2, 1])), "loop"),
        (write_positions(tmp_path / "objects.npz", positions=p, names=objects), "pickle"),
        (write_positions(tmp_path / "fps.npz", positions=p, names=names, fps=np.array(-3.0)), "'fps'"),
        (np.save(tmp_path / "single.npy", p) or tmp_path / "single.npy", "a single .npy array"),
    ]


def test_read_positions_bad_files(tmp_path):
    for path, expected in _bad_files(tmp_path):
        with pytest.raises(FormatError) as info:
            read_positions(path)
        message = str(info.value)
        assert message.startswith(f"{path}: ") and expected in message and "\n" not in message, message


def test_cli_bad_input_is_one_line(tmp_path):
    for path, expected in _bad_files(tmp_path)[:4] + [(tmp_path / "missing.npz", "cannot read")]:
        r = kinema_cli("fit", str(path), "-o", str(tmp_path / "out.bvh"))
        assert r.returncode == 2, (path, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"{path}: ") and expected in lines[0], r.stderr
        assert not (tmp_path / "out.bvh").exists()
    good = write_positions(tmp_path / "good.npz", positions=np.zeros((4, 1, 3)), names=np.array(["a"]))
    r = kinema_cli("fit", str(good), "-o", str(tmp_path / "out.bvh"), "--up", "auto")
    assert r.returncode == 2 and r.stderr.strip().startswith("--up auto:"), r.stderr
    no_parents = write_positions(tmp_path / "np.npz", positions=np.zeros((4, 3, 3)), names=np.array(["a", "b", "c"]))
    r = kinema_cli("fit", str(no_parents), "-o", str(tmp_path / "out.bvh"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "parents" in r.stderr


def test_read_positions_fields(tmp_path):
    """``fps`` or ``frame_time``, byte-string names and missing parents all read; the arrays as written."""
    p = np.random.default_rng(1).normal(size=(5, 3, 3))
    names = np.array([b"Hips", b"Spine", b"Head"])
    path = write_positions(tmp_path / "a.npz", positions=p, names=names, frame_time=0.04)
    got = read_positions(path)
    assert got.names == ("Hips", "Spine", "Head") and got.parents is None and got.fps == pytest.approx(25.0)
    np.testing.assert_array_equal(got.positions, p)
    path = write_positions(tmp_path / "b.npz", positions=p, names=np.array(["a", "b", "c"]), parents=[-1, 0, 1])
    got = read_positions(path)
    assert got.fps is None and got.parents.tolist() == [-1, 0, 1]


def test_summary_and_help():
    m, clean = run("cmu_12_01.bvh")
    done = fit(clean, m.skeleton.names, m.skeleton.parents, m.rest_pose(), fps=m.fps, smooth=4.0, template_up="y")
    summary = done.summary()
    assert summary["smoothed_hz"] == 4.0 and summary["frames"] == RUN and summary["error_m"]["median"] < 0.01
    assert summary["pairs"] == {n: n for n in m.skeleton.names}
    r = kinema_cli("fit", "--help")
    assert r.returncode == 0 and "POSITIONS.npz" in r.stdout and "--skeleton" in r.stdout and "examples:" in r.stdout
