"""DeepMimic's imitation environment, PPO and ``kinema physics train|imitate``.

The reward terms are checked against values worked out here from MuJoCo's own kinematics (joint
anchors and axes, body positions, the centre of mass) and the paper's kernels; every saved run is
replayed by tests/_replay.py (MuJoCo's API only).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from kinema.cli import main

from ._replay import assert_honest
from .conftest import mocap_file

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is not installed: pip install 'kinema[physics]'")
gymnasium = pytest.importorskip("gymnasium", reason="Gymnasium is not installed: pip install 'kinema[physics]'")

from kinema.physics import ImitationEnv  # noqa: E402
from kinema.physics.imitation import WEIGHTS, reward_terms  # noqa: E402

CLIP = "games105_walk_forward.bvh"  # 1 s at 100 fps


@pytest.fixture(scope="module")
def env():
    e = ImitationEnv(str(mocap_file(CLIP)))
    yield e
    e.close()


def _at_reference(env, step: int):
    """The environment reset to the reference's state at ``step``, and an MjData of that state."""
    env.reset(options={"step": step})
    ref = mujoco.MjData(env.model)
    ref.qpos[:] = env.ref_q[step]
    ref.qvel[:] = env.ref_v[step]
    mujoco.mj_forward(env.model, ref)
    return ref


def _changed(env) -> dict:
    env._kinematics()
    return reward_terms(env.pose(), env.reference_pose())


def _joint(env, name: str) -> tuple[int, int, int]:
    j = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, name)
    return j, int(env.model.jnt_qposadr[j]), int(env.model.jnt_dofadr[j])


def test_in_the_reference_state_every_term_is_one(env):
    _at_reference(env, 30)
    terms = _changed(env)
    for k in WEIGHTS:
        assert terms[k] == pytest.approx(1.0, abs=1e-9)
    assert terms["reward"] == pytest.approx(1.0)
    assert sum(WEIGHTS.values()) == pytest.approx(1.0)


def test_pose_term_two_hinges_turned(env):
    # a hinge turned by d turns its body's local rotation by d (whatever hinge of the joint it is)
    _at_reference(env, 30)
    _, knee, _ = _joint(env, "lKnee_Xrotation")
    _, elbow, _ = _joint(env, "rElbow_Yrotation")
    env.data.qpos[knee] += 0.3
    env.data.qpos[elbow] -= 0.2
    terms = _changed(env)
    assert terms["pose"] == pytest.approx(np.exp(-2 * (0.3**2 + 0.2**2)), rel=1e-9)
    assert terms["com"] < 1.0 and terms["vel"] == pytest.approx(1.0)


def test_velocity_term(env):
    _at_reference(env, 30)
    _, _, knee = _joint(env, "lKnee_Xrotation")
    env.data.qvel[knee] += 1.5
    env.data.qvel[env.root_v + 4] -= 0.5  # the root's angular velocity counts; its linear velocity does not
    env.data.qvel[env.root_v + 0] += 3.0
    terms = _changed(env)
    assert terms["vel"] == pytest.approx(np.exp(-0.1 * (1.5**2 + 0.5**2)), rel=1e-9)
    assert terms["pose"] == pytest.approx(1.0) and terms["end"] == pytest.approx(1.0)


def test_centre_of_mass_term_and_ends_relative_to_the_root(env):
    _at_reference(env, 30)
    env.data.qpos[env.root_q : env.root_q + 3] += [0.1, -0.05, 0.0]  # the whole body moved
    terms = _changed(env)
    assert terms["com"] == pytest.approx(np.exp(-10 * (0.1**2 + 0.05**2)), rel=1e-9)
    assert terms["end"] == pytest.approx(1.0) and terms["pose"] == pytest.approx(1.0)
    weighted = 0.65 + 0.1 + 0.15 + 0.1 * np.exp(-10 * 0.0125)
    assert terms["reward"] == pytest.approx(weighted, rel=1e-9)


def test_end_effector_term_a_turned_elbow_moves_the_hand_on_a_circle(env):
    ref = _at_reference(env, 30)
    j, elbow, _ = _joint(env, "rElbow_Yrotation")
    d = 0.4
    env.data.qpos[elbow] += d
    # the wrist turns about the elbow hinge's axis: it moves 2 r sin(d / 2), r its distance from the axis
    wrist = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, "rWrist")
    axis, anchor = ref.xaxis[j], ref.xanchor[j]
    p = ref.xpos[wrist] - anchor
    r = np.linalg.norm(p - (p @ axis) * axis)
    moved = 2 * r * np.sin(d / 2)
    terms = _changed(env)
    assert r > 0.1
    assert terms["end"] == pytest.approx(np.exp(-40 * moved**2), rel=1e-9)
    assert terms["pose"] == pytest.approx(np.exp(-2 * d**2), rel=1e-9)


def test_the_environment_passes_gymnasiums_checker(env):
    from gymnasium.utils.env_checker import check_env

    with pytest.warns(UserWarning, match="infinity"):  # observations are unbounded
        check_env(env, skip_render_check=True)


def test_reference_state_initialisation_and_phase(env):
    starts = set()
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        s = env.step_index
        starts.add(s)
        assert np.array_equal(env.data.qpos, env.ref_q[s]) and np.array_equal(env.data.qvel, env.ref_v[s])
        assert obs[1] == pytest.approx(s * env.dt / env.phase_seconds)
        assert info["time"] == pytest.approx(s * env.dt)
    assert len(starts) > 1  # random starts
    obs, _ = env.reset(options={"step": 0})
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert env.step_index == 3 * 40 and info["time"] == pytest.approx(0.1)  # 30 Hz actions, 1200 Hz physics
    assert 0 < reward <= 1 and not terminated and not truncated


def test_early_termination_when_the_torso_touches_the_ground(env):
    from kinema.rotations import quat_mul

    env.reset(options={"step": 0})
    q = env.data.qpos[env.root_q + 3 : env.root_q + 7].copy()
    env.data.qpos[env.root_q + 3 : env.root_q + 7] = quat_mul([np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0], q)
    env.data.qpos[env.root_q + 2] = 0.12  # lying on its side: the trunk's capsules (9.4 cm) on the floor
    env.data.qvel[:] = 0
    mujoco.mj_forward(env.model, env.data)
    _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and info["fell"] and not truncated
    env.reset(options={"step": 0})
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert not terminated and not info["fell"] and not info["strayed"]


def test_early_termination_when_the_body_strays_from_the_reference():
    clip = str(mocap_file(CLIP))
    for limit, ends in ((0.4, True), (None, False)):
        e = ImitationEnv(clip, termination_distance=limit)
        e.reset(options={"step": 0})
        e.data.qpos[e.root_q : e.root_q + 2] += [0.35, 0.35]  # 49 cm sideways, standing as the reference
        mujoco.mj_forward(e.model, e.data)
        _, _, terminated, _, info = e.step(np.zeros(e.action_space.shape))
        assert terminated == ends and info["strayed"] == ends and not info["fell"]
        assert info["distance"] == pytest.approx(np.hypot(0.35, 0.35), abs=0.05)
        e.close()


def _target_positions(env, obs):
    """The target observations' body positions ``(steps ahead, B, 3)`` (the observation's tail)."""
    from kinema.physics.imitation import TARGET_STEPS

    nb = len(env.bodies)
    tail = obs[len(obs) - 9 * nb * len(TARGET_STEPS) :]
    return tail[: 3 * nb * len(TARGET_STEPS)].reshape(len(TARGET_STEPS), nb, 3)


def test_target_observations_are_the_reference_ahead_in_the_characters_heading_frame(env):
    from scipy.spatial.transform import Rotation

    from kinema.physics.imitation import TARGET_STEPS

    s = 30
    obs, _ = env.reset(options={"step": s})
    d = mujoco.MjData(env.model)
    root = env.data.xpos[env.root_body].copy()
    forward = env.data.xmat[env.root_body].reshape(3, 3)[:, env.heading_axis]
    yaw = Rotation.from_euler("z", np.arctan2(forward[1], forward[0]))
    for k, ahead in enumerate(TARGET_STEPS):  # MuJoCo's bodies in the reference's state a control step on
        d.qpos[:] = env.ref_q[s + 40 * ahead]
        mujoco.mj_kinematics(env.model, d)
        want = yaw.inv().apply(d.xpos[env.bodies] - root)
        np.testing.assert_allclose(_target_positions(env, obs)[k], want, atol=1e-9)
    # the character 1 m off to the side of the reference sees it: every target 1 m the other way
    env.reset(options={"step": s})
    env.data.qpos[env.root_q] += 1.0
    mujoco.mj_forward(env.model, env.data)
    moved = _target_positions(env, env._observation())
    np.testing.assert_allclose(
        moved - _target_positions(env, obs), np.broadcast_to(yaw.inv().apply([-1.0, 0, 0]), moved.shape), atol=1e-9
    )


def test_an_episode_that_reaches_the_clips_end_is_truncated(env):
    env.reset(options={"step": env.steps - 40})
    _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
    assert truncated and not terminated


def test_episodes_run_on_into_the_hold_past_the_clips_end_but_never_start_there():
    clip = mocap_file(CLIP)
    held = ImitationEnv(str(clip), end=0.5, seconds=1.0)  # half a second of clip, half a second held
    try:
        assert held.clip_steps == 600 and held.steps == 1200
        starts = []
        for seed in range(40):
            held.reset(seed=seed)
            starts.append(held.step_index)
        assert max(starts) <= 600 - 40 < 1200 - 40 and len(set(starts)) > 10
        np.testing.assert_array_equal(held.ref_q[600:], np.broadcast_to(held.ref_q[600], (601, held.model.nq)))
        obs, _ = held.reset(options={"step": 600 - 40})
        for _ in range(2):  # on past the clip's end (600), not truncated there
            obs, _, _, truncated, _ = held.step(np.zeros(held.action_space.shape))
            assert not truncated
        assert held.step_index == 640 and obs[1] == 1.0  # the phase held at 1
    finally:
        held.close()


def test_gymnasium_id_registered_by_its_module_only():
    code = (
        "import gymnasium, kinema, kinema.physics\n"
        "assert 'kinema/Imitation-v0' not in gymnasium.registry\n"
        f"env = gymnasium.make('kinema.physics.gym:kinema/Imitation-v0', clip={str(mocap_file(CLIP))!r})\n"
        "print(env.spec.id, env.action_space.shape[0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["kinema/Imitation-v0", "57"]


# -- PPO ---------------------------------------------------------------------------------------------------------
def test_ppo_learns_the_inverted_pendulum():
    pytest.importorskip("jax", reason="JAX is not installed: pip install 'kinema[learn]'")
    from functools import partial

    from kinema.learn.ppo import train

    policy, curve = train(partial(gymnasium.make, "InvertedPendulum-v5"), samples=20480, seed=1)
    returns = [p.episode_return for p in curve]
    assert returns[0] < 30 and np.mean(returns[-2:]) > 300, returns  # CleanRL's PPO: 1000 by ~100k samples
    assert curve[-1].samples == 20480 and policy.curve.shape == (10, 6)
    env = gymnasium.make("InvertedPendulum-v5")
    obs, _ = env.reset(seed=5)
    upright = 0
    for _ in range(300):  # the deterministic policy, NumPy only
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        if terminated or truncated:
            break
        upright += 1
    assert upright == 300


def test_ppo_returns_the_best_scored_policy_not_the_last():
    pytest.importorskip("jax", reason="JAX is not installed: pip install 'kinema[learn]'")
    from functools import partial

    from kinema.learn.ppo import train

    scores = iter([1.0, 5.0, 2.0, 3.0])  # the second candidate is the best
    seen = []

    def select(candidate):
        seen.append((candidate.actor[0][0].copy(), candidate.obs_mean.copy()))
        return next(scores)

    settings_samples = 4 * 2048
    policy, curve = train(
        partial(gymnasium.make, "InvertedPendulum-v5"), samples=settings_samples, seed=0, select=select, select_every=1
    )
    assert len(seen) == 4 and len(curve) == 4
    np.testing.assert_array_equal(policy.actor[0][0], seen[1][0])
    np.testing.assert_array_equal(policy.obs_mean, seen[1][1])
    assert not np.array_equal(seen[1][0], seen[3][0])  # the last was another policy
    assert policy.meta["kept_samples"] == 2 * 2048 and policy.meta["kept_score"] == 5.0


def test_ppo_learning_rate_annealing_follows_the_budget():
    pytest.importorskip("jax", reason="JAX is not installed: pip install 'kinema[learn]'")
    from dataclasses import replace
    from functools import partial

    from kinema.learn.ppo import PPOSettings, _remaining, train

    assert _remaining(30.0, 120.0, 0, None) == 0.75  # a quarter of the time used
    assert _remaining(0.0, None, 3000, 4000) == 0.25
    assert _remaining(60.0, 120.0, 3000, 4000) == 0.25  # the budget nearer its end decides
    assert _remaining(200.0, 120.0, 0, None) == 0.0
    settings = replace(PPOSettings(), anneal_lr=True)
    _, curve = train(partial(gymnasium.make, "InvertedPendulum-v5"), samples=4096, seed=1, settings=settings)
    assert [p.samples for p in curve] == [2048, 4096]


# -- the command line ----------------------------------------------------------------------------------------------
def test_cli_imitate_with_no_policy_replays_honestly(tmp_path, capsys):
    out, report, ctrl = tmp_path / "sim.bvh", tmp_path / "r.json", tmp_path / "ctrl.npz"
    clip = str(mocap_file("games105_walkF.bvh"))
    args = ["physics", "imitate", clip, "--policy", "none", "--seconds", "1", "--start", "0.5", "-o", str(out)]
    assert main([*args, "--report", str(report), "--save-controls", str(ctrl)]) == 0
    record = assert_honest(mujoco, ctrl)
    assert record["ctrl"].shape == (1200, 57) and record["qpos"].shape == (1201, 64)
    summary = json.loads(report.read_text())
    assert summary["policy"] == "none" and summary["physics_steps"] == 1200
    assert 0 < summary["survived_seconds"] <= 1.0
    capsys.readouterr()
    again = tmp_path / "again.bvh"
    assert main(["physics", "replay", str(ctrl), "-o", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()  # the written BVH is the replayed states


def test_cli_defaults_are_the_environments():
    import inspect

    from kinema.cli import physics as cli
    from kinema.physics.imitation import TERMINATION_DISTANCE

    defaults = {k: v.default for k, v in inspect.signature(ImitationEnv).parameters.items()}
    assert cli.IMITATION_GAIN_HZ == defaults["gain_hz"]
    assert cli.IMITATION_TERMINATION_DISTANCE == TERMINATION_DISTANCE == defaults["termination_distance"]


def test_cli_imitate_perturbed_start_is_seeded_and_replays_honestly(tmp_path):
    clip = str(mocap_file("games105_walkF.bvh"))
    qvel0 = {}
    for name, extra in (("plain", []), ("one", ["--seed", "1"]), ("again", ["--seed", "1"]), ("two", ["--seed", "2"])):
        ctrl, report = tmp_path / f"{name}.npz", tmp_path / f"{name}.json"
        perturb = [] if name == "plain" else ["--perturb", "0.05"]
        args = ["physics", "imitate", clip, "--policy", "none", "--seconds", "0.3", "-o", str(tmp_path / f"{name}.bvh")]
        assert main([*args, *perturb, *extra, "--report", str(report), "--save-controls", str(ctrl)]) == 0
        qvel0[name] = assert_honest(mujoco, ctrl)["qvel0"]
        summary = json.loads(report.read_text())
        assert summary.get("start_velocity_noise") == (None if name == "plain" else 0.05)
    np.testing.assert_array_equal(qvel0["one"], qvel0["again"])  # the same seed, the same start
    assert 0.03 < np.std(qvel0["one"] - qvel0["plain"]) < 0.07
    assert not np.allclose(qvel0["one"], qvel0["two"])


def test_cli_train_writes_a_policy_that_imitate_runs(tmp_path, capsys, monkeypatch):
    pytest.importorskip("jax", reason="JAX is not installed: pip install 'kinema[learn]'")
    from dataclasses import replace

    from kinema.learn.ppo import CURVE_COLUMNS, read_policy
    from kinema.physics import imitation

    # one small update (256 samples), not the 2048 of a real one: this checks the command, not learning
    monkeypatch.setattr(imitation, "IMITATION_PPO", replace(imitation.IMITATION_PPO, steps=256, minibatches=2))
    monkeypatch.setattr(imitation, "SELECT_RUNS", 1)  # the default: scored on imitate's own run alone
    clip = str(mocap_file(CLIP))
    policy = tmp_path / "p.npz"
    assert main(["physics", "train", clip, "-o", str(policy), "--minutes", "0.01", "--end", "0.5"]) == 0
    p = read_policy(policy)
    assert p.meta["observations"] == imitation.OBSERVATIONS
    assert p.curve.shape == (1, len(CURVE_COLUMNS)) and p.curve[0, 0] == 256 and p.meta["clip"] == CLIP
    assert p.meta["phase_seconds"] == pytest.approx(0.5) and p.meta["select_runs"] == 1
    assert p.meta["hold_seconds"] == 0.0  # episodes ended at the segment's end
    assert p.meta["termination_distance"] == imitation.TERMINATION_DISTANCE
    ctrl, report = tmp_path / "ctrl.npz", tmp_path / "r.json"
    args = ["physics", "imitate", clip, "--policy", str(policy), "--seconds", "0.5", "-o", str(tmp_path / "s.bvh")]
    assert main([*args, "--save-controls", str(ctrl), "--report", str(report)]) == 0
    assert_honest(mujoco, ctrl)
    # the policy kept was scored by its deterministic episode of the clip, ended as training ends one
    summary = json.loads(report.read_text())
    assert p.meta["kept_samples"] == 256
    ends = [summary[k] for k in ("torso_or_head_contact_seconds", "strayed_seconds") if summary[k] is not None]
    if not summary["fell"] and not ends:  # the whole run: the reward imitate reports, summed
        steps = summary["physics_steps"] // 40
        assert p.meta["kept_score"] == pytest.approx(summary["mean_reward"] * steps, rel=1e-9)
    else:
        assert 0 < p.meta["kept_score"] < summary["mean_reward"] * summary["physics_steps"] // 40 + 1


def test_pelvis_down_below_60_percent_of_the_reference_height(env):
    env.reset(options={"step": 0})
    assert not env.pelvis_down()
    ground = env.character.ground
    height = env.data.xpos[env.bodies[env.pelvis], 2] - ground
    assert height == pytest.approx(env.ref_body_pos[0, env.pelvis, 2] - ground, abs=1e-9)
    z = env.root_q + 2  # the free joint's height
    env.data.qpos[z] -= 0.39 * height  # 61% of the reference's: up
    env._kinematics()
    assert not env.pelvis_down()
    env.data.qpos[z] -= 0.02 * height  # 59%: down
    env._kinematics()
    assert env.pelvis_down()


def test_selection_scores_perturbed_starts_the_same_for_every_policy(env):
    from kinema.physics.imitation import deterministic_return, imitate

    # a perturbed start: Gaussian noise of the asked deviation on every velocity, from reset's seed
    def start_noise(seed):
        env.reset(seed=seed, options={"step": 0, "velocity_noise": 0.05})
        return env.data.qvel - env.ref_v[0]

    noise = [start_noise(k) for k in (1, 2, 1)]
    assert 0.035 < np.std(np.concatenate(noise[:2])) < 0.065 and len(noise[0]) == env.model.nv
    np.testing.assert_array_equal(noise[0], noise[2])  # seed 1 twice: the same start
    assert not np.allclose(noise[0], noise[1])
    env.reset(options={"step": 0})
    np.testing.assert_array_equal(env.data.qvel, env.ref_v[0])  # no noise asked: the reference's state
    # the unperturbed run alone is imitate's run from the clip's start, its rewards summed to its end
    run = imitate(env, None)
    ends = [t for t in (run.survived, run.terminated, run.strayed) if t is not None]
    up = int(np.ceil(min(ends) / (env.dt * env.substeps) - 1e-9))
    assert deterministic_return(env, None) == pytest.approx(run.rewards[:up].sum(), rel=1e-12)
    # the mean over perturbed runs differs from the one run, and is the same every time it is taken
    four = deterministic_return(env, None, 4, 0.05)
    assert four != pytest.approx(deterministic_return(env, None), rel=1e-6)
    assert four == deterministic_return(env, None, 4, 0.05)


def _damaged_policies(tmp_path):
    from kinema.learn.ppo import init_policy, write_policy
    from kinema.physics.imitation import IMITATION_PPO, OBSERVATIONS

    good = init_policy(4, -np.ones(2), np.ones(2), IMITATION_PPO)
    write_policy(good, tmp_path / "small.npz")
    cut = (tmp_path / "small.npz").read_bytes()
    yield "garbage", b"not a zip", "not a policy file"
    yield "truncated", cut[: len(cut) // 2], "not a policy file"
    np.savez(tmp_path / "other.npz", qpos=np.zeros(3))
    yield "foreign", (tmp_path / "other.npz").read_bytes(), "no format"
    with np.load(tmp_path / "small.npz") as z:
        members = dict(z)
    members["actor_w1"] = members["actor_w1"][:-1]
    np.savez(tmp_path / "shapes.npz", **members)
    yield "shapes", (tmp_path / "shapes.npz").read_bytes(), "do not chain"
    members = {k: np.array(v, dtype=object) if k == "log_std" else v for k, v in dict(members).items()}
    np.savez(tmp_path / "pickle.npz", **members)
    yield "pickle", (tmp_path / "pickle.npz").read_bytes(), "not a policy file"
    yield "old layout", cut, "trained on an older kinema's observations (no target observations)"
    good.meta["observations"] = OBSERVATIONS
    write_policy(good, tmp_path / "small.npz")
    yield "wrong skeleton", (tmp_path / "small.npz").read_bytes(), "takes 4 observations"


def test_cli_a_bad_policy_file_is_one_line_and_exit_2(tmp_path, capsys):
    clip = str(mocap_file(CLIP))
    for label, content, message in list(_damaged_policies(tmp_path)):
        path = tmp_path / f"{label.replace(' ', '_')}.policy.npz"
        path.write_bytes(content)
        out = tmp_path / "x.bvh"
        assert main(["physics", "imitate", clip, "--policy", str(path), "--seconds", "0.2", "-o", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err and str(path) in err, (label, err)
        assert not out.exists()


def test_imitating_with_a_policy_needs_no_jax(tmp_path):
    from kinema.learn.ppo import init_policy, write_policy
    from kinema.physics.imitation import IMITATION_PPO, OBSERVATIONS

    env = ImitationEnv(str(mocap_file(CLIP)))
    policy = init_policy(env.observation_space.shape[0], env.action_space.low, env.action_space.high, IMITATION_PPO)
    policy.meta["observations"] = OBSERVATIONS
    write_policy(policy, tmp_path / "p.npz")
    code = (
        "import sys\n"
        "sys.modules['jax'] = sys.modules['optax'] = None  # importing either fails\n"
        "from kinema.cli import main\n"
        f"sys.exit(main(['physics', 'imitate', {str(mocap_file(CLIP))!r}, '--policy', {str(tmp_path / 'p.npz')!r}, "
        f"'--seconds', '0.3', '-o', {str(tmp_path / 's.bvh')!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "s.bvh").exists()
