"""Control records (kinema.physics.controls): runs saved with ``--save-controls`` replay exactly in
independent code (tests/_replay.py, MuJoCo's API only) and keep the rules of an unassisted run; a record
that breaks them is caught both by kinema and by the independent check; human-scale torque limits; the
``kinema physics replay`` command; a control record read as a motion (``kinema view``)."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

import kinema
from kinema.cli import main
from kinema.errors import PhysicsError
from kinema.physics import ControlRecord, build_character, mjcf, track

from ._replay import assert_honest, broken_rules, load_record, replay
from .conftest import mocap_file

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is not installed: pip install 'kinema[physics]'")


def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return kinema.read_bvh(path)


@pytest.fixture(scope="module")
def idle_run(tmp_path_factory):
    """One second of standing unassisted (stable PD and balance), its controls saved."""
    motion = _read(mocap_file("games105_idle.bvh"))
    character = build_character(motion)
    result = track(character, motion, assist="none", seconds=1.0, save_controls=True)
    path = tmp_path_factory.mktemp("controls") / "idle.npz"
    result.controls.save(path)
    return motion, character, result, path


def test_a_saved_tracking_run_replays_exactly_in_independent_code(idle_run):
    motion, character, result, path = idle_run
    record = assert_honest(mujoco, path)
    assert record["ctrl"].shape == (600, len(character.dofs))
    assert record["qpos"].shape == (601, character.nq)
    # the written motion is those states: every output frame is a recorded state
    steps = np.round(np.arange(len(result.qpos)) / motion.fps / character.timestep).astype(int)
    assert np.array_equal(result.qpos, record["qpos"][steps])
    assert not result.fell
    # the peak torques reported are the replay's
    summary = result.summary()
    peak = np.array([summary["peak_torque_nm"][n] for n in character.dof_names()])
    np.testing.assert_allclose(peak, record["peak_force"], rtol=0, atol=1e-9)


def test_kinemas_replay_and_rules_agree(idle_run):
    _, _, result, path = idle_run
    record = ControlRecord.load(path)
    replayed = record.replay()
    assert np.array_equal(replayed.qpos, result.controls.qpos)
    assert record.check_rules() == []
    assert np.array_equal(record.motion().values, result.motion.values)


def _tampered(record: dict, path, **changes) -> dict:
    out = dict(record) | changes
    np.savez(path, **out)
    return out


@pytest.mark.parametrize(
    ("edit", "kinema_says"),
    [
        (
            lambda x: x.replace(
                "</actuator>", '<motor name="hand" joint="RootJoint" gear="0 0 1 0 0 0" ctrlrange="-1 1"/></actuator>'
            ),
            "drives the free root",
        ),
        (lambda x: x.replace('gravity="0.0 0.0 -9.81"', 'gravity="0.0 0.0 -5.0"'), "gravity"),
        (
            lambda x: x.replace(
                "</worldbody>", '<body name="helper" mocap="true"><geom size="0.1"/></body></worldbody>'
            ),
            "mocap",
        ),
        (
            lambda x: x.replace("</worldbody>", '<geom name="wall" type="box" size="1 1 1" pos="3 0 1"/></worldbody>'),
            "only one level floor",
        ),
        (lambda x: re.sub(r'friction="1\.0 ', 'friction="3.0 ', x, count=1), "friction 3"),
        (
            lambda x: x.replace("<worldbody>", '<worldbody><body name="anchor"/>', 1).replace(
                "</mujoco>", '<equality><weld body1="anchor" body2="RootJoint"/></equality></mujoco>'
            ),
            "equality",
        ),
    ],
)
def test_a_record_that_breaks_a_rule_is_caught_by_kinema_and_by_the_independent_check(
    idle_run, tmp_path, edit, kinema_says
):
    _, _, _, path = idle_run
    record = load_record(path)
    xml = edit(str(record["mjcf"]))
    assert xml != str(record["mjcf"])
    m = mujoco.MjModel.from_xml_string(xml)
    ctrl = np.zeros((len(record["ctrl"]), m.nu))
    ctrl[:, : record["ctrl"].shape[1]] = record["ctrl"]
    bad = _tampered(record, tmp_path / "bad.npz", mjcf=np.str_(xml), ctrl=ctrl)
    assert broken_rules(mujoco, bad)
    if m.nq != len(record["qpos0"]):
        return  # a model of another size: kinema refuses to replay it (below)
    said = " ".join(ControlRecord.load(tmp_path / "bad.npz").check_rules())
    assert kinema_says in said, said


def test_controls_out_of_range_and_unbounded_forces_are_rules_broken(idle_run, tmp_path):
    _, _, _, path = idle_run
    record = load_record(path)
    ctrl = record["ctrl"].copy()
    ctrl[10, 0] = 1e6
    bad = _tampered(record, tmp_path / "bad.npz", ctrl=ctrl)
    assert "a control outside its actuator's range" in broken_rules(mujoco, bad)
    assert any("leave its range" in r for r in ControlRecord.load(tmp_path / "bad.npz").check_rules())
    # and the states no longer replay: the independent replay sees it
    states, _ = replay(mujoco, bad)
    assert not np.array_equal(states, bad["qpos"])
    xml = str(record["mjcf"]).replace("forcerange=", "data-forcerange=").replace("ctrlrange=", "data-ctrlrange=")
    xml = re.sub(r' data-(force|ctrl)range="[^"]*"', "", xml)
    bad = _tampered(record, tmp_path / "free.npz", mjcf=np.str_(xml))
    assert "an actuator force without bound" in broken_rules(mujoco, bad)
    said = ControlRecord.load(tmp_path / "free.npz").check_rules()
    assert any("force is not bounded" in r for r in said) and any("no control range" in r for r in said)


def test_root_damping_is_a_rule_broken(idle_run, tmp_path):
    _, _, _, path = idle_run
    record = load_record(path)
    xml = str(record["mjcf"]).replace(
        '<freejoint name="RootJoint" />', '<joint type="free" name="RootJoint" damping="5"/>'
    )
    assert xml != str(record["mjcf"])
    bad = _tampered(record, tmp_path / "bad.npz", mjcf=np.str_(xml))
    assert "the root has damping, armature or friction loss" in broken_rules(mujoco, bad)
    assert any("has damping" in r for r in ControlRecord.load(tmp_path / "bad.npz").check_rules())


def test_torque_limits_are_human_scale_and_scale_with_mass():
    motion = _read(mocap_file("games105_idle.bvh"))
    for mass in (45.0, 70.0, 90.0):
        c = build_character(motion, total_mass=mass)
        m = mujoco.MjModel.from_xml_string(mjcf(c))
        limit = dict(zip(c.dof_names(), m.actuator_forcerange[:, 1]))
        scale = mass / 45.0  # DeepMimic's humanoid3d: 45 kg
        assert limit["lHip_Xrotation"] == pytest.approx(200 * scale)
        assert limit["lKnee_Xrotation"] == pytest.approx(150 * scale)
        assert limit["rAnkle_Xrotation"] == pytest.approx(90 * scale)
        assert limit["lShoulder_Xrotation"] == pytest.approx(100 * scale)
        assert limit["rElbow_Xrotation"] == pytest.approx(60 * scale)
        assert limit["torso_head_Xrotation"] == pytest.approx(50 * scale)
        assert limit["lowerback_torso_Xrotation"] == pytest.approx(200 * scale)
        assert np.all(m.actuator_forcelimited) and np.array_equal(m.actuator_forcerange, m.actuator_ctrlrange)
    with pytest.raises(PhysicsError, match="torque scale"):
        build_character(motion, torque_scale=0)


def test_saving_controls_needs_an_unassisted_run_without_pushes(idle_run):
    motion, character, _, _ = idle_run
    with pytest.raises(PhysicsError, match="assist none"):
        track(character, motion, assist="root", seconds=0.1, save_controls=True)
    with pytest.raises(PhysicsError, match="no pushes"):
        track(
            character,
            motion,
            assist="none",
            seconds=0.1,
            save_controls=True,
            pushes=[kinema.physics.Push(0.0, np.ones(3))],
        )


def test_cli_track_save_controls_and_replay(tmp_path, capsys):
    clip = str(mocap_file("games105_idle.bvh"))
    sim, ctrl, again = tmp_path / "sim.bvh", tmp_path / "ctrl.npz", tmp_path / "again.bvh"
    args = ["physics", "track", clip, "-o", str(sim), "--assist", "none", "--seconds", "0.5"]
    assert main([*args, "--save-controls", str(ctrl)]) == 0
    assert_honest(mujoco, ctrl)
    capsys.readouterr()
    assert main(["physics", "replay", str(ctrl), "-o", str(again), "--report", str(tmp_path / "r.json")]) == 0
    err = capsys.readouterr().err
    assert "reproduces the recorded states exactly" in err and "obeys every rule" in err
    assert again.read_bytes() == sim.read_bytes()
    # the viewer's one reader takes the record as a motion: the replayed states
    assert np.array_equal(kinema.read_motion(ctrl).values, _read(sim).values)


def test_cli_a_tampered_record_replays_with_exit_1(idle_run, tmp_path, capsys):
    _, _, _, path = idle_run
    record = load_record(path)
    ctrl = record["ctrl"].copy()
    ctrl[5:] *= 0.5
    _tampered(record, tmp_path / "bad.npz", ctrl=ctrl)
    assert main(["physics", "replay", str(tmp_path / "bad.npz"), "-o", str(tmp_path / "x.bvh")]) == 1
    assert "differs from the recorded states" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"not a zip at all", "not a control record (not an .npz archive)"),
        (None, "no 'timestep'"),
        (b"PK\x03\x04 truncated", "not a control record"),
    ],
)
def test_cli_a_bad_control_record_is_one_line_and_exit_2(tmp_path, capsys, content, message):
    path = tmp_path / "bad.npz"
    if content is None:
        np.savez(path, mjcf=np.array("x"))
    else:
        path.write_bytes(content)
    for args in (["physics", "replay", str(path), "-o", str(tmp_path / "x.bvh")], ["info", str(path)]):
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err and str(path) in err, err
    assert not (tmp_path / "x.bvh").exists()


def test_a_pickled_member_is_never_loaded(tmp_path):
    path = tmp_path / "pickle.npz"
    np.savez(
        path,
        **{
            k: np.array([object()], dtype=object)
            for k in (
                "mjcf",
                "timestep",
                "qpos0",
                "qvel0",
                "ctrl",
                "qpos",
                "fps",
                "metres_per_unit",
                "skeleton",
                "offset_rule",
                "up",
                "method",
                "assist",
            )
        },
    )
    with pytest.raises(PhysicsError, match="pickles are never loaded"):
        ControlRecord.load(path)


def test_cli_save_controls_with_the_hand_of_god_is_one_line(tmp_path, capsys):
    clip = str(mocap_file("games105_idle.bvh"))
    out = tmp_path / "sim.bvh"
    assert main(["physics", "track", clip, "-o", str(out), "--save-controls", str(tmp_path / "c.npz")]) == 2
    assert "--assist none" in capsys.readouterr().err
    assert main(["physics", "track", clip, "-o", str(out), "--assist", "none", "--save-controls", "c.txt"]) == 2
    assert "ending in .npz" in capsys.readouterr().err
    assert not out.exists()
