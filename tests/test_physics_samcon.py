"""SAMCON (kinema.physics.samcon): a second of a LaFAN1 walk tracked with joint torques alone, judged as
the issue judges (never falls, joint error after a rigid fit), its control record replayed in independent
code (tests/_replay.py) with every rule kept; the same result on any number of workers; the command line."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import kinema
from kinema.cli import main
from kinema.errors import PhysicsError
from kinema.physics import build_character
from kinema.physics.samcon import samcon

from ._replay import assert_honest
from .conftest import corpus_file

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is not installed: pip install 'kinema[physics]'")

WALK = "lafan1_bvhtools_test.bvh"  # LaFAN1 (Ubisoft La Forge), a 4-minute walk at 30 fps


@pytest.fixture(scope="module")
def walk():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = kinema.read_bvh(corpus_file(WALK))
    return motion, build_character(motion)


def _kinematic_error(character, record: dict, motion) -> np.ndarray:
    """Per output frame, the mean distance (metres) of MuJoCo's bodies at the replayed states from the clip's
    joints by the core's FK, after one rigid fit (Kabsch): measured without SAMCON's own numbers."""
    model = mujoco.MjModel.from_xml_string(str(record["mjcf"]))
    data = mujoco.MjData(model)
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in character.skeleton.names]
    dt, fps = float(record["timestep"]), float(record["fps"])
    frames = int(np.floor((len(record["qpos"]) - 1) * dt * fps + 1e-9))
    steps = np.round(np.arange(frames) / fps / dt).astype(int)
    sim = []
    for q in record["qpos"][steps]:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        sim.append(data.xpos[bodies].copy())
    a = np.array(sim).reshape(-1, 3)
    b = (motion.world().positions[:frames] @ character.rotation.T * character.metres_per_unit).reshape(-1, 3)
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((b - cb).T @ (a - ca))
    r = u @ np.diag([1, 1, np.sign(np.linalg.det(u @ vt))]) @ vt
    return np.linalg.norm((a - ca) @ r.T + cb - b, axis=1).reshape(frames, -1).mean(axis=1)


def test_a_second_of_walking_without_assistance(walk, tmp_path):
    motion, character = walk
    result = samcon(character, motion, seconds=1.0, samples=60, keep=8, workers=2)
    summary = result.summary()
    assert result.exact and summary["straight_run_exact"]
    assert summary["segments"] == 10 and len(summary["segment_cost"]) == 10
    # 60 a segment, more where a segment is hard or SAMCON went back
    assert summary["samples"] == sum(summary["samples_per_segment"]) >= 600
    assert min(summary["samples_per_segment"]) >= 60
    assert not result.tracking.fell and summary["min_pelvis_height_ratio"] >= 0.6
    path = tmp_path / "walk.npz"
    result.tracking.controls.save(path)
    record = assert_honest(mujoco, path)  # replays bit for bit, every rule kept, forces within their ranges
    assert record["method"] == "samcon" and record["ctrl"].shape == (600, len(character.dofs))
    # judged by the measures, computed here from the replayed states and the clip
    per_frame = _kinematic_error(character, record, motion)
    assert per_frame.mean() < 0.06 and per_frame.max() < 0.15, (per_frame.mean(), per_frame.max())
    np.testing.assert_allclose(per_frame.mean() * 100, summary["fitted_mean_joint_error_cm"], atol=0.5)
    # human-scale torques: the peaks reported are the replay's, none beyond its joint's limit
    peak = np.array([summary["peak_torque_nm"][n] for n in character.dof_names()])
    np.testing.assert_allclose(peak, record["peak_force"], rtol=1e-12)
    assert np.all(peak <= character.torque_limit * (1 + 1e-12)) and peak.max() <= 311.2


def test_the_same_result_on_any_number_of_workers(walk):
    motion, character = walk
    one = samcon(character, motion, seconds=0.2, samples=12, keep=4, workers=1, seed=3)
    two = samcon(character, motion, seconds=0.2, samples=12, keep=4, workers=2, seed=3)
    assert np.array_equal(one.tracking.controls.ctrl, two.tracking.controls.ctrl)
    assert np.array_equal(one.segment_cost, two.segment_cost)
    other = samcon(character, motion, seconds=0.2, samples=12, keep=4, workers=2, seed=4)
    assert not np.array_equal(one.tracking.controls.ctrl, other.tracking.controls.ctrl)


def test_bad_arguments_are_physics_errors(walk):
    motion, character = walk
    for kwargs, message in (
        ({"samples": 0}, "samples"),
        ({"workers": 0}, "workers"),
        ({"seconds": -1.0}, "seconds"),
        ({"samples": 2, "iterations": 3}, "at least iterations"),
    ):
        with pytest.raises(PhysicsError, match=message):
            samcon(character, motion, **kwargs)


def summary_samples(report) -> int:
    return json.loads(report.read_text())["samples"]


def test_cli_samcon_report_and_replay(tmp_path, capsys):
    clip = str(corpus_file(WALK))
    out, report, ctrl = tmp_path / "sim.bvh", tmp_path / "r.json", tmp_path / "ctrl.npz"
    args = ["physics", "track", clip, "--assist", "none", "--method", "samcon", "--seconds", "0.3", "--start", "2"]
    args += ["--samples", "16", "--workers", "2", "-o", str(out), "--report", str(report), "--save-controls", str(ctrl)]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert f"SAMCON {summary_samples(report)} samples in 3 segments" in err
    summary = json.loads(report.read_text())
    assert summary["method"] == "samcon" and summary["start"] == 2.0 and min(summary["samples_per_segment"]) >= 16
    assert set(summary["peak_torque_nm"]) == set(summary["torque_limit_nm"])
    assert_honest(mujoco, ctrl)
    assert main(["physics", "replay", str(ctrl), "-o", str(tmp_path / "again.bvh")]) == 0
    assert (tmp_path / "again.bvh").read_bytes() == out.read_bytes()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--method", "samcon"], "give --assist none"),
        (["--method", "samcon", "--assist", "none", "--start", "-1"], "--start -1"),
    ],
)
def test_cli_mistakes_are_one_line_and_exit_2(tmp_path, capsys, extra, message):
    out = tmp_path / "sim.bvh"
    assert main(["physics", "track", str(corpus_file(WALK)), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_cli_workers_must_be_one_or_more(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["physics", "track", str(corpus_file(WALK)), "-o", str(tmp_path / "s.bvh"), "--workers", "0"])
    assert (
        stop.value.code == 2 and "argument --workers: expected a whole number of at least 1" in capsys.readouterr().err
    )


def test_a_first_frame_that_jumps_is_skipped(walk):
    """The bundled CMU 12_01's frame 0 turns the left arm 1.4 rad in 1/120 s (a glitch, not a pose): SAMCON
    starts from frame 1. The LaFAN1 walk starts smoothly and keeps its first frame."""
    from kinema.physics.qpos import qpos_from_motion
    from kinema.physics.samcon import _leading_jumps

    motion, character = walk
    assert _leading_jumps(character, motion) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cmu = kinema.read_bvh(kinema.sample_path())
    cmu_character = build_character(cmu)
    assert _leading_jumps(cmu_character, cmu) == 1
    assert _leading_jumps(cmu_character, cmu[1:]) == 0
    result = samcon(cmu_character, cmu, seconds=0.2, samples=12, keep=4, workers=2)
    assert result.skipped == 1 and result.summary()["skipped_frames"] == 1
    q = qpos_from_motion(cmu_character, cmu)[:, cmu_character.dof_qpos]  # it starts in frame 1's pose
    np.testing.assert_allclose(result.tracking.controls.qpos0[cmu_character.dof_qpos], q[1], atol=1e-9)


def test_the_command_says_which_frame_it_started_from(tmp_path, capsys):
    """The written BVH begins at the first smooth frame: the command's line says so (not only the report)."""
    out = tmp_path / "s.bvh"
    argv = ["physics", "track", kinema.sample_path(), "--assist", "none", "--method", "samcon", "--seconds", "0.1"]
    assert main([*argv, "--samples", "8", "-o", str(out)]) == 0
    assert "from clip frame 1 (the first frames jump: skipped)" in capsys.readouterr().err


def test_a_low_ankle_stands_on_its_soles():
    """The HYU sample walk's ankles are 4.7 cm above the floor, less than a shank's capsule radius (4.8 cm):
    lowered onto the floor in its first (standing) pose, the figure must first touch it with its soles (MuJoCo's
    own contacts), not with the shanks' round ends (two balls under the ankles: SAMCON lost it at 2.4 s)."""
    from kinema.physics.export import mjcf
    from kinema.physics.qpos import qpos_from_motion

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = kinema.read_bvh(corpus_file("hyu_cse4020_sample-walk.bvh"))[:30]
    character = build_character(motion)
    model = mujoco.MjModel.from_xml_string(mjcf(character))
    data = mujoco.MjData(model)
    root = character.root_qpos[int(character.skeleton.roots[0])]
    q = qpos_from_motion(character, motion)[0]
    for drop in np.arange(0.0, 0.1, 0.001):  # down a millimetre at a time to the first contact
        data.qpos[:] = q
        data.qpos[root + 2] -= drop
        mujoco.mj_forward(model, data)
        if data.ncon:
            break
    touching = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in data.contact.geom[: data.ncon].ravel()}
    assert data.ncon and touching - {"floor"} and all(n == "floor" or str(n).endswith("_sole") for n in touching), (
        touching
    )
