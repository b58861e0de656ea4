"""kinema.learn: the phase-functioned network's data, phase function, network, training and model files.

The data tests run on the mocap-db's GAMES-105 clips; the phase function is checked against the
paper's formula written out here term by term. Training tests need JAX (the ``learn`` extra) and
skip with a reason without it; everything else is NumPy.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

import kinema
from kinema.body.ground import wrap_angle
from kinema.learn import data as learn_data
from kinema.learn import model as model_file
from kinema.learn import network, phase
from kinema.learn.phase import TAU, foot_downs

from .conftest import mocap_file, need_jax

CLIPS = (
    "games105_idle.bvh",
    "games105_walkF.bvh",
    "games105_walk_and_turn_left.bvh",
    "games105_walk_and_turn_right.bvh",
    "games105_walk_forward.bvh",
    "games105_run_forward.bvh",
)


@cache
def games105() -> learn_data.TrainingData:
    """All six mocap-db clips with their mirror images (60 fps, metres, Y up)."""
    clips = [kinema.read_bvh(mocap_file(name)) for name in CLIPS]
    return learn_data.training_data(clips, list(CLIPS), mirror=True)


def _walking(d: learn_data.TrainingData) -> list[int]:
    return [k for k, c in enumerate(d.db.clips) if not d.clip_standing[k].any()]


# -- phase from contacts ------------------------------------------------------------------------------
def test_phase_increases_and_is_zero_at_left_and_pi_at_right_foot_downs() -> None:
    d = games105()
    db = d.db
    seen = 0
    for k in range(len(db.clips)):
        ph = d.clip_phase[k]
        assert np.all(np.diff(ph) > 0), db.clips[k].label
        downs = foot_downs(db.contact[db.starts[k] : db.starts[k + 1]]) & ~d.clip_standing[k][:, None]
        for foot, want in ((0, 0.0), (1, math.pi)):
            at = ph[downs[:, foot]]
            assert np.allclose(wrap_angle(at - want), 0.0, atol=1e-9), (db.clips[k].label, foot, at)
            seen += len(at)
    assert seen >= 30  # the walks take many steps: the check is not empty


def test_phase_cycles_like_a_walk_and_advances_slowly_while_standing() -> None:
    d = games105()
    db = d.db
    idle = [k for k, c in enumerate(db.clips) if c.name == "games105_idle.bvh"]
    for k in idle:
        assert d.clip_standing[k].all()
        rate = np.diff(d.clip_phase[k]) * db.fps
        assert np.allclose(rate, TAU / phase.STANDING_CYCLE)
    for k in _walking(d):
        seconds = len(d.clip_phase[k]) / db.fps
        cycles = (d.clip_phase[k][-1] - d.clip_phase[k][0]) / TAU
        assert 0.6 < cycles / seconds < 1.6, db.clips[k].label  # a walking or running stride: about 1 per second


def test_mirrored_clips_phase_is_shifted_by_pi() -> None:
    d = games105()
    walks = [k for k in _walking(d) if not d.db.clips[k].mirrored]
    assert len(walks) == 5
    for k in walks:
        assert d.db.clips[k + 1].mirrored and d.db.clips[k + 1].name == d.db.clips[k].name
        shift = wrap_angle(d.clip_phase[k + 1] - d.clip_phase[k] - math.pi)
        assert np.abs(shift).max() < 1e-6, d.db.clips[k].label


def test_contact_phase_by_hand() -> None:
    """Left down at 10, right at 40, left at 70 (30 frames a step at 60 fps), then standing from 80 on."""
    contact = np.zeros((120, 2), bool)
    contact[10:25, 0] = contact[40:55, 1] = contact[70:120, 0] = True
    standing = np.zeros(120, bool)
    standing[80:] = True
    ph = phase.contact_phase(contact, standing, 60.0)
    assert ph[10] == pytest.approx(0.0) and ph[40] == pytest.approx(math.pi) and ph[70] == pytest.approx(TAU)
    assert np.allclose(np.diff(ph[10:70]), math.pi / 30)
    assert np.allclose(np.diff(ph[:11]), math.pi / 30)  # before the first step: the first span's rate
    assert np.allclose(np.diff(ph[80:]), TAU / (phase.STANDING_CYCLE * 60))
    none = phase.contact_phase(np.zeros((5, 2), bool), np.zeros(5, bool), 60.0)
    assert np.allclose(np.diff(none), TAU / (phase.STANDING_CYCLE * 60))


# -- inputs and outputs ---------------------------------------------------------------------------------
def test_rows_shapes_and_layout() -> None:
    d = games105()
    j = d.db.skeleton.num_joints
    assert j == 20
    frames = np.diff(d.db.starts)
    assert d.num_rows == int((frames - 1).sum())  # every frame but each clip's first
    assert d.x.shape == (d.num_rows, 12 * 4 + 6 * j)
    assert d.y.shape == (d.num_rows, 2 + 1 + 1 + 2 + 5 * 4 + 12 * j)
    assert sum(d.input_layout.values()) == d.x.shape[1] and sum(d.output_layout.values()) == d.y.shape[1]
    assert np.isfinite(d.x).all() and np.isfinite(d.y).all()
    assert np.all((d.phase >= 0) & (d.phase < TAU))


def test_inputs_are_the_previous_frame_and_outputs_this_one() -> None:
    """The joint columns of a row's input are the previous row's output columns; the trajectory's
    present sample is the frame itself (no offset, facing ahead); the 6D rotations are unit columns."""
    d = games105()
    xi, yo = learn_data.groups(d.input_layout), learn_data.groups(d.output_layout)
    same = d.clip[1:] == d.clip[:-1]
    for name in ("joint_position", "joint_velocity"):
        assert np.allclose(d.x[1:][same][:, xi[name]], d.y[:-1][same][:, yo[name]])
    pos = d.x[:, xi["trajectory_position"]].reshape(-1, 12, 2)
    direction = d.x[:, xi["trajectory_direction"]].reshape(-1, 12, 2)
    assert np.allclose(pos[:, 6], 0.0) and np.allclose(direction[:, 6], [1.0, 0.0])
    sixd = d.y[:, yo["joint_rotation"]].reshape(-1, 20, 2, 3)
    assert np.allclose(np.linalg.norm(sixd, axis=-1), 1.0)


def test_trajectory_points_where_the_clip_walks() -> None:
    """In a forward walk, the trajectory's last sample is ahead (forward) by about the walking speed x 5/6 s,
    and the first behind by about 1 s of it; the root velocity output says the same speed."""
    d = games105()
    k = [i for i, c in enumerate(d.db.clips) if c.name == "games105_walkF.bvh" and not c.mirrored][0]
    rows = d.clip == k
    xi, yo = learn_data.groups(d.input_layout), learn_data.groups(d.output_layout)
    pos = d.x[rows][:, xi["trajectory_position"]].reshape(-1, 12, 2)
    speed = np.median(np.linalg.norm(d.y[rows][:, yo["root_velocity"]], axis=1))
    assert 0.8 < speed < 2.0
    assert np.median(pos[:, -1, 0]) == pytest.approx(speed * 5 / 6, rel=0.2)
    assert np.median(pos[:, 0, 0]) == pytest.approx(-speed, rel=0.2)


def test_normalization_has_a_floor_and_weights() -> None:
    d = games105()
    rows = np.ones(d.num_rows, bool)
    norm = learn_data.normalization(d.x, d.y, rows, d.input_layout, {"joint_velocity": 0.5})
    cols = learn_data.groups(d.input_layout)
    assert np.all(norm.y_std >= learn_data.STD_FLOOR)
    x_std = np.maximum(d.x.std(axis=0), learn_data.STD_FLOOR)
    assert np.allclose(norm.x_std[cols["joint_velocity"]], x_std[cols["joint_velocity"]] / 0.5)
    assert np.allclose(norm.x_std[cols["joint_position"]], x_std[cols["joint_position"]])
    assert np.allclose(norm.x_mean, d.x.mean(axis=0))


def test_validation_blocks_hold_out_a_clip_and_its_mirror_together() -> None:
    d = games105()
    held = d.validation_rows(0.2, seed=3)
    assert 0.1 < held.mean() < 0.3
    assert np.array_equal(held, d.validation_rows(0.2, seed=3))
    for k in range(0, len(d.db.clips), 2):
        a, b = held[d.clip == k], held[d.clip == k + 1]
        n = min(len(a), len(b))
        assert np.array_equal(a[:n], b[:n])


# -- the phase function ---------------------------------------------------------------------------------
def _paper(alpha: np.ndarray, p: float) -> np.ndarray:
    """Holden, Komura and Saito (2017), equation 2, written out for one phase."""
    w = (4 * p / (2 * math.pi)) % 1.0
    k = [(int(4 * p / (2 * math.pi)) + n - 1) % 4 for n in range(4)]
    a0, a1, a2, a3 = (alpha[i] for i in k)
    return (
        a1
        + w * (0.5 * a2 - 0.5 * a0)
        + w**2 * (a0 - 2.5 * a1 + 2 * a2 - 0.5 * a3)
        + w**3 * (1.5 * a1 - 1.5 * a2 + 0.5 * a3 - 0.5 * a0)
    )


PHASES = np.concatenate([np.linspace(0, TAU, 97, endpoint=False), [0.1, 1.7, 3.3, 6.28, TAU - 1e-9]])


def test_phase_function_is_the_papers_catmull_rom_in_numpy() -> None:
    alpha = np.random.default_rng(0).normal(size=(4, 5, 3))
    got = phase.blend(alpha, PHASES)
    want = np.array([_paper(alpha, p) for p in PHASES])
    assert np.allclose(got, want, atol=1e-12)
    assert np.allclose(phase.catmull_rom(PHASES).sum(axis=-1), 1.0)
    for j in range(4):  # a Catmull-Rom spline passes through its control points, a quarter cycle apart
        assert np.allclose(phase.blend(alpha, j * math.pi / 2), alpha[j])
    assert np.allclose(phase.blend(alpha, PHASES + TAU), want)  # and is periodic


def test_phase_function_is_the_papers_catmull_rom_in_jax() -> None:
    need_jax()
    import jax.numpy as jnp

    alpha = np.random.default_rng(1).normal(size=(4, 7))
    shares = np.asarray(phase.catmull_rom(jnp.asarray(PHASES, dtype=jnp.float32), jnp))
    want = np.array([_paper(alpha, p) for p in PHASES])
    assert np.allclose(shares @ alpha, want, atol=1e-5)


# -- the network ------------------------------------------------------------------------------------------
def test_network_equals_blending_the_weights_first() -> None:
    """The layer computed as a blend of the 4 control points' outputs equals the paper's: the weights
    blended at each sample's phase, then a plain three-layer ELU network."""
    params = network.initial_parameters(9, 16, 5, seed=2)
    rng = np.random.default_rng(3)
    x, p = rng.normal(size=(11, 9)), rng.uniform(0, TAU, 11)
    got = network.forward(params, x, p)
    for n in range(len(x)):
        h = x[n]
        for i in range(3):
            w, b = phase.blend(params[f"w{i}"], p[n]), phase.blend(params[f"b{i}"], p[n])
            h = w @ h + b
            h = np.where(h > 0, h, np.exp(h) - 1) if i < 2 else h
        assert np.allclose(got[n], h, atol=1e-5)


# -- model files (NumPy only) -------------------------------------------------------------------------------
def _untrained(hidden: int = 16) -> model_file.Model:
    """A model with initial weights and the GAMES-105 data's statistics: no JAX needed."""
    d = games105()
    norm = learn_data.normalization(d.x, d.y, np.ones(d.num_rows, bool), d.input_layout)
    params = network.initial_parameters(d.x.shape[1], hidden, d.y.shape[1], seed=4)
    return model_file.Model.of_database(
        d.db, params, norm, history=np.array([[1.0, 0.5, 0.4]]), settings={"hidden": hidden, "seed": 4}
    )


def test_model_file_round_trip(tmp_path) -> None:
    model = _untrained()
    path = tmp_path / "m.npz"
    model_file.write_model(model, path)
    back = model_file.read_model(path)
    d = games105()
    assert np.array_equal(back.predict(d.x[:50], d.phase[:50]), model.predict(d.x[:50], d.phase[:50]))
    assert back.skeleton.names == model.skeleton.names and np.array_equal(back.skeleton.parents, model.skeleton.parents)
    assert np.allclose(back.skeleton.offsets, model.skeleton.offsets)
    assert back.skeleton.channels == model.skeleton.channels
    assert back.roles == model.roles and back.roles["left_foot"] == "lAnkle"
    assert back.settings == model.settings and back.stats == model.stats
    assert np.array_equal(back.history, model.history) and back.up == model.up
    one = back.predict(d.x[7], d.phase[7])
    assert one.shape == (d.y.shape[1],) and np.allclose(one, back.predict(d.x[7:8], d.phase[7:8])[0])
    with np.load(path, allow_pickle=False) as archive:  # plain arrays only: nothing there needs pickle
        assert all(archive[k].dtype != object for k in archive.files)


def _one_line_error(path) -> str:
    with pytest.raises(kinema.LearnError) as info:
        model_file.read_model(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path) + ":"), message
    return message


def test_damaged_and_foreign_model_files_are_one_line(tmp_path) -> None:
    good = tmp_path / "good.npz"
    model_file.write_model(_untrained(), good)
    raw = good.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(raw[: len(raw) // 2])
    assert "not an .npz" in _one_line_error(cut)
    flipped = bytearray(raw)
    flipped[len(raw) // 3] ^= 0xFF  # inside the weights: the ZIP's CRC says so
    bad = tmp_path / "flipped.npz"
    bad.write_bytes(bytes(flipped))
    _one_line_error(bad)
    text = tmp_path / "text.npz"
    text.write_text("hello")
    _one_line_error(text)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    assert "kinema's metadata" in _one_line_error(other)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, meta=np.array([{"format": "kinema-pfnn-model"}], dtype=object))
    _one_line_error(pickled)  # an object array would need pickle: refused, never loaded
    db_file = tmp_path / "db.npz"
    from kinema.synthesis.database import write_database

    write_database(games105().db, db_file)
    assert "format 'kinema-matching-database'" in _one_line_error(db_file)


def test_play_and_synth_refuse_a_damaged_model_in_one_line(tmp_path, capsys) -> None:
    """``kinema play --model`` and ``synth --method pfnn`` on a file that is not a model: exit 2, one line."""
    pytest.importorskip("glfw", reason="kinema play needs the view extra")
    from kinema.cli import main

    bad = tmp_path / "bad.npz"
    bad.write_text("hello")
    control = tmp_path / "c.json"
    control.write_text('{"duration": 1, "keys": [{"time": 0, "velocity": [0, 0]}]}')
    for argv in (
        ["play", "--model", str(bad), "--seconds", "1"],
        ["synth", "--method", "pfnn", "--model", str(bad), "--control", str(control), "-o", str(tmp_path / "o.bvh")],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith(f"{bad}:"), err
    assert main(["play", "--seconds", "1"]) == 2  # neither --db nor --model
    assert "--model" in capsys.readouterr().err


def test_model_with_wrong_shapes_is_one_line(tmp_path) -> None:
    model = _untrained()
    model.params["w1"] = model.params["w1"][:, :3]
    path = tmp_path / "shapes.npz"
    model_file.write_model(model, path)
    assert "w1 is (4, 3, 16)" in _one_line_error(path)


def test_the_library_and_a_model_need_no_jax(tmp_path) -> None:
    """Reading a model and running the network import no JAX (it is blocked in a fresh interpreter)."""
    path = tmp_path / "m.npz"
    model_file.write_model(_untrained(), path)
    code = (
        "import sys; sys.modules['jax'] = None; sys.modules['optax'] = None\n"
        "import numpy as np, kinema.learn, kinema.learn.model as m\n"
        f"model = m.read_model({str(path)!r})\n"
        "y = model.predict(np.zeros(sum(model.input_layout.values())), 1.0)\n"
        "assert np.isfinite(y).all() and 'jax' not in [k for k, v in sys.modules.items() if v is not None]\n"
        "import kinema.learn.training as t\n"
        "try:\n    t._jax()\nexcept kinema.LearnError as e:\n    print(e)\n"
    )
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "pip install 'kinema[learn]'" in out.stdout


# -- training (JAX) ------------------------------------------------------------------------------------------
def _need_jax() -> None:
    need_jax()


def test_training_loss_falls_on_the_games105_clips() -> None:
    _need_jax()
    from kinema.learn.training import train

    seen = []
    model = train(
        games105(), hidden=128, epochs=10, minutes=None, seed=1, rollout=1, progress=lambda *a: seen.append(a)
    )
    h = model.history
    assert len(h) == 10 and [s[0] for s in seen] == list(range(1, 11))
    assert h[-1, 1] < 0.5 * h[0, 1]  # training loss (normalised MSE) at least halves
    assert h[:, 2].min() < 0.7 * h[0, 2]  # and the held-out blocks' loss falls too
    assert model.settings["best_epoch"] == int(np.argmin(h[:, 2])) + 1
    assert seen[-1][4] == 0.0 and all(s[3] is not None for s in seen)
    # the kept weights are the best epoch's: their validation loss is the history's lowest
    d = games105()
    held = d.validation_rows(0.1, seed=1)
    n = model.norm
    pred = (model.predict(d.x[held], d.phase[held]) - n.y_mean) / n.y_std
    assert np.mean((pred - (d.y[held] - n.y_mean) / n.y_std) ** 2) == pytest.approx(h[:, 2].min(), rel=1e-3)


def test_training_is_deterministic_given_the_seed_and_stops_at_the_budget() -> None:
    _need_jax()
    from kinema.learn.training import train

    d = games105()
    a = train(d, hidden=16, epochs=2, minutes=None, seed=5)
    b = train(d, hidden=16, epochs=2, minutes=None, seed=5)
    assert all(np.array_equal(a.params[k], b.params[k]) for k in a.params)
    c = train(d, hidden=16, epochs=10_000, minutes=0.05, seed=5)  # 3 seconds
    assert 1 <= len(c.history) < 10_000 and c.history[-1, 0] < 3.0 + 2 * np.diff(c.history[:, 0]).max(initial=1)
    with pytest.raises(kinema.LearnError, match="hidden"):
        train(d, hidden=0)
    with pytest.raises(kinema.LearnError, match="noise"):
        train(d, input_noise=-1.0)
    with pytest.raises(kinema.LearnError, match="rollout"):
        train(d, rollout=0)
    noisy = train(d, hidden=16, epochs=2, minutes=None, seed=5, input_noise=0.5)
    assert not np.array_equal(noisy.params["w0"], a.params["w0"])  # the noise is there in training
    assert noisy.settings["input_noise"] == 0.5
    single = train(d, hidden=16, epochs=2, minutes=None, seed=5, rollout=1)
    assert not np.array_equal(single.params["w0"], a.params["w0"]) and a.settings["rollout"] == 8


def test_rollouts_are_runs_of_one_clips_training_rows() -> None:
    """Each rollout starts where 8 rows follow one another in one clip (frames t .. t + 7), all held in training."""
    from kinema.learn.training import windows

    d = games105()
    rows = ~d.validation_rows(0.1, seed=0)
    first = windows(d, rows, 8)
    run = first[:, None] + np.arange(8)
    assert len(first) > 0.5 * rows.sum()
    assert (d.clip[run] == d.clip[first][:, None]).all() and (np.diff(d.frame[run], axis=1) == 1).all()
    assert rows[run].all()
    # and every such run is there: brute force over all rows
    every = [
        i
        for i in range(d.num_rows - 7)
        if len(set(d.clip[i : i + 8])) == 1 and (np.diff(d.frame[i : i + 8]) == 1).all() and rows[i : i + 8].all()
    ]
    assert first.tolist() == every


# -- the runtime (NumPy) --------------------------------------------------------------------------------
def test_runtime_input_is_the_training_rows_input() -> None:
    """Put a controller where a walking clip's frame stands (its last second of ground frames, its future at
    the samples, the previous frame's pose): the input it builds is the training row's, exactly."""
    from kinema.learn import runtime

    d = games105()
    db, model = d.db, _untrained()
    yo = learn_data.groups(d.output_layout)
    k = [i for i, c in enumerate(db.clips) if c.name == "games105_walk_and_turn_left.bvh" and c.mirrored][0]
    a = int(db.starts[k])
    for t in (70, 120, 180):
        ctrl = runtime.PFNNController(model)
        ctrl.place, ctrl.heading = db.place[a + t].copy(), float(db.heading[a + t])
        ctrl.past_place, ctrl.past_heading = db.place[a + t - 60 : a + t], db.heading[a + t - 60 : a + t]
        row = int(np.flatnonzero((d.clip == k) & (d.frame == t))[0])
        ctrl.positions = d.y[row - 1, yo["joint_position"]].reshape(-1, 3)
        ctrl.velocities = d.y[row - 1, yo["joint_velocity"]].reshape(-1, 3)
        ahead = a + t + 10 * np.arange(1, 6)
        assert np.allclose(ctrl._input(db.place[ahead], db.heading[ahead]), d.x[row], atol=1e-9)


def test_runtime_blends_the_future_toward_the_users() -> None:
    from kinema.learn import runtime

    ctrl = runtime.PFNNController(_untrained())
    ctrl.future_place = np.zeros((5, 3))
    want = np.array([0.0, 0.0, 1.5])  # 1.5 m/s along +Z (forward, Y up)
    for _ in range(200):  # let the spring reach the desired velocity
        ctrl.spring.update(want, 0.0, 1 / 60)
    ctrl.spring.position = np.zeros(3)
    place, _ = ctrl.blended_future(want, 0.0)
    times = np.arange(1, 6) / 6
    share = 1 - (1 - np.arange(1, 6) / 5) ** runtime.BIAS
    assert np.allclose(place[:, 2], share * 1.5 * times, atol=1e-6)  # the last sample is the user's alone
    assert np.allclose(place[:, [0, 1]], 0.0)


def test_synth_pfnn_writes_matchings_report(tmp_path, capsys) -> None:
    """``kinema synth --method pfnn`` (an untrained network: NumPy only) writes a BVH and a report with the
    fields of motion matching's, on the same control."""
    import json

    from kinema.cli import main

    model = tmp_path / "m.npz"
    model_file.write_model(_untrained(), model)
    control = tmp_path / "c.json"
    keys = [{"time": 0, "velocity": [0, 0]}, {"time": 1, "velocity": [0, 1.2]}, {"time": 2.5, "velocity": [0, 0]}]
    control.write_text(json.dumps({"duration": 4, "keys": keys}))
    out, rep = tmp_path / "p.bvh", tmp_path / "p.json"
    args = ["synth", "--control", str(control), "-o", str(out), "--report", str(rep)]
    assert main([*args, "--method", "pfnn", "--model", str(model)]) == 0
    motion = kinema.read_bvh(out)
    assert motion.num_frames == 240 and motion.skeleton.names == games105().db.skeleton.names
    pfnn = json.loads(rep.read_text())
    clips = [str(mocap_file(c)) for c in CLIPS[:4]]
    out2, rep2 = tmp_path / "m.bvh", tmp_path / "m.json"
    assert main(["synth", "--db", *clips, "--control", str(control), "-o", str(out2), "--report", str(rep2)]) == 0
    matching = json.loads(rep2.read_text())
    assert pfnn["method"] == "pfnn" and matching["method"] == "matching"
    assert set(pfnn) >= set(matching) - {"search_ms"}
    assert set(pfnn["per_frame"]) >= set(matching["per_frame"]) - {"search_ms"}
    for key in ("skating_ratio", "idle_jitter_m_per_s", "peak_speed_ratio"):
        assert set(pfnn[key]) == set(matching[key])
    assert pfnn["skating_ratio"]["database"] == pytest.approx(games105().db.skating)  # the model's clips: all six
    assert pfnn["database"]["clips"] == [c.label for c in games105().db.clips]
    capsys.readouterr()
    for bad, said in (
        (["--method", "pfnn"], "needs a trained network"),
        (["--method", "pfnn", "--model", str(control)], "not a kinema PFNN model"),
        (["--method", "pfnn", "--model", str(model), "--db", clips[0]], "not --db"),
        (["--method", "pfnn", "--model", str(model), "--save-db", str(tmp_path / "d.npz")], "not --db or --save-db"),
        (["--model", str(model)], "--model is the network of --method pfnn"),
        ([], "needs the clips"),
    ):
        assert main([*args, *bad]) == 2
        err = capsys.readouterr().err
        assert said in err and len(err.strip().splitlines()) == 1, err


def test_learn_cli_trains_and_the_controller_follows_a_walk_and_a_turn(tmp_path, capsys) -> None:
    """``kinema learn pfnn`` for 150 epochs of a small network (about 15 s) on the idle and walking clips, then
    ``kinema synth --method pfnn`` on a walk forward (+Z) and a turn to +X: measured on the written BVH with
    scipy's rotations, the hips go about the asked speed, first along +Z, then along +X. (With the 0.75 s
    running clip too, and no gait cue to tell it apart, a network this small may break into a run after
    the turn.)"""
    _need_jax()
    import json

    from kinema.cli import build_parser, main
    from kinema.learn.training import HIDDEN

    from ._synthesis_support import skating, world_positions

    usage = build_parser()._subparsers._group_actions[0].choices["learn"]  # type: ignore[union-attr]
    assert f"(default {HIDDEN})" in usage._subparsers._group_actions[0].choices["pfnn"].format_help()

    model = tmp_path / "m.npz"
    clips = [str(mocap_file(c)) for c in CLIPS if c != "games105_run_forward.bvh"]
    learn = ["learn", "pfnn", "--db", *clips, "--mirror", "-o", str(model), "--hidden", "64", "--epochs", "150"]
    assert main([*learn, "--minutes", "2", "--seed", "0"]) == 0
    assert "64 hidden units" in capsys.readouterr().err
    trained = model_file.read_model(model)
    assert trained.settings["epochs_run"] == 150 and trained.history[-1, 1] < 0.5 * trained.history[0, 1]
    control = tmp_path / "c.json"
    keys = [{"time": 0, "velocity": [0, 0]}, {"time": 1, "velocity": [0, 1.2]}, {"time": 5, "velocity": [1.2, 0]}]
    control.write_text(json.dumps({"duration": 9, "keys": keys}))
    out = tmp_path / "p.bvh"
    assert main(["synth", "--method", "pfnn", "--model", str(model), "--control", str(control), "-o", str(out)]) == 0
    motion = kinema.read_bvh(out)
    hips = world_positions(motion)[:, 0]
    fps = motion.fps
    walk = hips[int(5 * fps)] - hips[int(3 * fps)]  # 2 s of the straight walk, after the start
    turned = hips[int(9 * fps) - 1] - hips[int(7 * fps)]  # 2 s after the turn
    for step, axis in ((walk, 2), (turned, 0)):
        assert 0.7 * 2.4 < np.linalg.norm(step[[0, 2]]) < 1.3 * 2.4, step
        assert step[axis] > 0.9 * np.linalg.norm(step[[0, 2]]), step  # within 25 degrees of the asked direction
    # --foot-lock holds the feet during the network's contacts: less skating, by guided-motion-diffusion's
    # measure written in the tests (from the floor the feet reach in the clips)
    locked = tmp_path / "locked.bvh"
    synth = ["synth", "--method", "pfnn", "--model", str(model), "--control", str(control)]
    assert main([*synth, "-o", str(locked), "--foot-lock"]) == 0
    toes = [motion.skeleton.names.index(n) for n in ("lToeJoint", "rToeJoint")]
    floor = float(trained.stats["floor"])
    before = skating(world_positions(motion)[:, toes], fps, 1, floor)
    after = skating(world_positions(kinema.read_bvh(locked))[:, toes], fps, 1, floor)
    assert after[0] < 0.5 * before[0] and before[0] > 0, (before, after)


def test_runtime_feeds_back_the_last_positions_moved_on_when_smoothing() -> None:
    """With ``smooth=0`` the positions fed back are the last frame's, moved by the predicted velocities,
    seen from the new ground frame: in the world, the last world positions plus velocity x dt."""
    from kinema.body.ground import yaw_quat
    from kinema.rotations import quat_rotate

    model = _untrained()
    ctrl = runtime_module().PFNNController(model, smooth=0.0, heading=0.3)
    walk = np.array([0.5, 0.0, 1.0])
    for _ in range(3):
        ctrl.step(walk, 0.6)
    mpu, up = model.metres_per_unit, model.up.vector

    def world(c, positions):  # metres in the ground frame of the frame made last -> world metres
        return quat_rotate(yaw_quat(c.shown_heading, up), positions) + c.shown_place * mpu

    before = world(ctrl, ctrl.positions)
    ctrl.step(walk, 0.6)
    after = world(ctrl, ctrl.positions)
    moved = quat_rotate(yaw_quat(ctrl.shown_heading, up), ctrl.velocities) * ctrl.dt
    assert np.allclose(after, before + moved, atol=1e-9)


def runtime_module():  # noqa: ANN201
    from kinema.learn import runtime

    return runtime
