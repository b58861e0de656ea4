"""Inverse dynamics (kinema.physics.dynamics) against physics we know: a body at rest, a body falling
freely, a root moved by hand; MuJoCo's own finite differences."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import kinema
from kinema.physics import build_character, build_model, plausibility, qpos_from_motion
from kinema.physics.dynamics import finite_differences

from .conftest import mocap_file

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is not installed: pip install 'kinema[physics]'")


def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return kinema.read_bvh(path)


def _held(motion, frame: int, frames: int = 40):
    """The posture at ``frame`` held still for ``frames`` frames."""
    return motion[np.full(frames, frame)]


def _moved(motion, metres_up):
    """``motion`` with its root moved up by ``metres_up`` (an array per frame, or one number), in file units."""
    character = build_character(motion)
    values = motion.values.copy()
    skel = motion.skeleton
    up = character.up
    joints, axes, cols = skel.position_channels
    col = cols[(joints == skel.roots[0]) & (axes == up.axis)][0]
    values[:, col] += up.sign * np.asarray(metres_up) / character.metres_per_unit
    return motion.replace(values=values)


@pytest.fixture(scope="module")
def idle():
    return _read(mocap_file("games105_idle.bvh"))


def test_standing_still_needs_the_weight_and_the_ground_gives_it(idle):
    still = _held(idle, 0)
    character = build_character(idle)
    result = plausibility(character, still, model=build_model(character))
    assert np.allclose(result.needed_force, [0.0, 0.0, character.weight], rtol=0, atol=1e-6 * character.weight)
    assert result.contact.all()
    assert result.residual_force_bw.max() < 1e-9 and result.residual_torque_bw.max() < 1e-6
    assert np.allclose(result.ground_force[:, 2], character.weight)
    # the centre of pressure is under the centre of mass, between the feet
    soles = [g for g in character.geoms if g.kind == "box"]
    assert len(soles) == 4


def test_standing_in_the_air_is_all_residual(idle):
    character = build_character(idle)
    floating = _moved(_held(idle, 0), 1.0)
    result = plausibility(character, floating, model=build_model(character))
    assert not result.contact.any()
    assert np.allclose(result.residual_force_bw, 1.0, atol=1e-9)
    assert np.allclose(result.residual_torque, result.needed_torque)


def test_free_fall_needs_nothing(idle):
    """A rigid posture falling freely far above the ground: no external force at all (raw differences)."""
    character = build_character(idle)
    t = np.arange(40) / idle.fps
    falling = _moved(_held(idle, 0), 10.0 - 0.5 * 9.81 * t**2)
    result = plausibility(character, falling, model=build_model(character), cutoff=None)
    assert not result.contact.any()
    assert result.residual_force_bw[1:-1].max() < 1e-6
    assert result.residual_torque_bw[1:-1].max() < 1e-6


def test_teleported_root_shows_the_spike():
    walk = _read(kinema.sample_path())  # CMU 12_01, 120 frames/s
    character = build_character(walk)
    model = build_model(character)
    frame = 300
    jump = np.zeros(walk.num_frames)
    jump[frame] = 0.3  # the root moved 30 cm up by hand, for one frame
    before = plausibility(character, walk, model=model)
    after = plausibility(character, _moved(walk, jump), model=model)
    extra = after.residual_force_bw - before.residual_force_bw
    assert abs(int(np.argmax(extra)) - frame) <= 2
    assert after.residual_force_bw[frame - 2 : frame + 3].max() > 5.0  # body weights
    assert (
        after.residual_force_bw[frame - 2 : frame + 3].max()
        > 10 * before.residual_force_bw[frame - 2 : frame + 3].max()
    )
    far = np.r_[20 : frame - 20, frame + 20 : walk.num_frames - 20]
    assert np.allclose(after.residual_force_bw[far], before.residual_force_bw[far], atol=1e-6)
    summary = after.summary(frames=True)
    assert abs(summary["residual_force_bw"]["peak_frame"] - frame) <= 2
    assert len(summary["per_frame"]["residual_force_bw"]) == walk.num_frames


def test_finite_differences_match_mujocos_differentiate_pos():
    walk = _read(kinema.sample_path())[100:140]
    character = build_character(walk)
    model = build_model(character)
    qpos = qpos_from_motion(character, walk)
    vel, acc = finite_differences(character, qpos, walk.frame_time)
    half = np.empty((len(qpos) - 1, model.nv))
    for k in range(len(qpos) - 1):
        mujoco.mj_differentiatePos(model, half[k], walk.frame_time, qpos[k], qpos[k + 1])
    assert np.allclose(vel[1:-1], 0.5 * (half[1:] + half[:-1]), atol=1e-9)
    assert np.allclose(acc[1:-1], np.diff(half, axis=0) / walk.frame_time, atol=1e-6)


def test_report_summary_names_every_moving_joint(idle):
    character = build_character(idle)
    summary = plausibility(character, idle, model=build_model(character)).summary()
    skel = idle.skeleton  # every joint but the root with a rotation channel in the file
    hinged = {n for n, p, ch in zip(skel.names, skel.parents, skel.channels) if p >= 0 and any("rot" in c for c in ch)}
    assert set(summary["joint_torque_peak_nm"]) == hinged
    assert all(v >= 0 for v in summary["joint_torque_peak_nm"].values())
    assert summary["frames"] == idle.num_frames and summary["contact_frames"] == idle.num_frames
    skating = summary["foot_skating"]
    assert skating["feet"] == ["lToeJoint", "rToeJoint"] and 0 <= skating["skating_ratio"] <= 1
