"""Motion matching on the two databases the issue names: scripted control, standing still, inertialization,
determinism.

Synthesis is not judged by its own measures: each test writes the output BVH, reads it back and
measures it with what ``_synthesis_support`` writes for the purpose (forward kinematics with scipy's
Rotation, central differences, guided-motion-diffusion's skating ratio, a centred-window ground
velocity and hip-line facing), against the same measures of the clips the database was built from.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

import kinema
from kinema.rotations import angular_velocity, quat_from_axis_angle, quat_mul
from kinema.synthesis import build_database
from kinema.synthesis.control import Control, ControlKey
from kinema.synthesis.controller import MotionMatcher, Settings, synthesize
from kinema.synthesis.inertialization import HALF, Inertializer, decay

from ._synthesis_support import (
    MOCAP_CLIPS,
    clip_reference,
    ground_motion,
    key,
    lafan_database,
    mocap_database,
    mocap_paths,
    rig,
    script,
    skating,
    speeds,
    world_positions,
)

DATABASES = {
    "mocap-db": (mocap_database, 1.2, 0.9),  # walking speed and a slower walk (m/s)
    "lafan1": (lafan_database, 1.3, 0.8),
}


def _key_times(control: Control) -> np.ndarray:
    return np.array([k.time for k in control.keys])


def _since_key(control: Control, times: np.ndarray) -> np.ndarray:
    """Seconds since the key in force at each time."""
    starts = _key_times(control)
    return times - starts[np.searchsorted(starts, times, side="right") - 1]


def _played(name: str, motion: kinema.Motion, tmp_path) -> types.SimpleNamespace:  # noqa: ANN001
    """The motion written to a BVH, read back and measured here: world positions in metres, joint speeds,
    the body's ground velocity and facing."""
    path = tmp_path / f"{name}.bvh"
    kinema.write_bvh(motion, path)
    back = kinema.read_bvh(path)
    r = rig(name)
    pos = world_positions(back) * r.metres_per_unit
    body = back.skeleton.names.index(r.body)
    hips = r.index(back, r.hips)
    velocity, facing = ground_motion(pos, body, (hips[0], hips[1]), back.fps)
    return types.SimpleNamespace(
        motion=back, pos=pos, speeds=speeds(pos, back.fps), velocity=velocity, facing=facing, body=body
    )


@pytest.fixture(scope="module", params=sorted(DATABASES))
def scripted(request, mocap_db, corpus, tmp_path_factory):
    make, walk, slow = DATABASES[request.param]
    db = make()
    result = synthesize(db, script(walk, slow))
    out = _played(request.param, result.motion, tmp_path_factory.mktemp(request.param))
    return request.param, db, result, out


def test_scripted_control_follows_the_input(scripted):
    name, db, result, out = scripted
    control = result.control
    assert out.motion.num_frames == round(60 * db.fps) and out.motion.frame_time == db.frame_time
    times = out.motion.times
    want_v, want_f = control.at(times)
    settled = _since_key(control, times) >= 0.5
    v_err = np.linalg.norm(out.velocity - want_v, axis=1)[settled]
    f_err = np.abs((out.facing - want_f + 180) % 360 - 180)[settled]
    assert np.median(v_err) < 0.25, (name, np.median(v_err))
    assert np.median(f_err) < 20, (name, np.median(f_err))
    # the summary's own measure (smoothed ground frames) says much the same
    s = result.summary()
    assert abs(s["velocity_error_m_per_s"]["median"] - np.median(v_err)) < 0.1
    assert abs(s["facing_error_deg"]["median"] - np.median(f_err)) < 5


def test_scripted_control_skates_no_more_than_its_database(scripted):
    name, db, result, out = scripted
    ref = clip_reference(name)
    r = rig(name)
    up = kinema.guess_up_axis(out.motion).axis
    skated, pairs = skating(out.pos[:, r.index(out.motion, r.toes)], out.motion.fps, up, ref["floor"])
    assert 0 < ref["skating"] < 0.5  # the measure sees the clips' own skating: it can fail
    assert skated / pairs <= ref["skating"] + 0.02, (name, skated / pairs, ref["skating"])
    s = result.summary()["skating_ratio"]
    assert s["result"] == pytest.approx(skated / pairs, abs=0.01) and s["database"] == pytest.approx(ref["skating"])


def test_scripted_control_has_no_root_jump(scripted):
    name, db, result, out = scripted
    body = out.pos[:, out.body]
    jumps = np.linalg.norm(body[2:] - 2 * body[1:-1] + body[:-2], axis=-1)
    assert jumps.max() < 0.05, (name, jumps.max())
    # the clips' own bodies, measured the same way, are the scale the 5 cm is set against
    r = rig(name)
    own = []
    for clip in r.clips:
        b = world_positions(clip)[:, clip.skeleton.names.index(r.body)] * r.metres_per_unit
        own.append(np.linalg.norm(b[2:] - 2 * b[1:-1] + b[:-2], axis=-1).max())
    assert max(own) < 0.05


def test_scripted_control_never_speeds_a_joint_past_the_database(scripted):
    name, db, result, out = scripted
    ratio = out.speeds.max(axis=0) / clip_reference(name)["peak"]
    assert ratio.max() <= 1.2, (name, out.motion.skeleton.names[int(np.argmax(ratio))], ratio.max())


def test_scripted_control_stops_and_turns(scripted):
    """Where the control stands still the character stands (slower than 0.2 m/s), where it walks it walks."""
    name, db, result, out = scripted
    speed = np.linalg.norm(out.velocity, axis=1)
    t = out.motion.times
    standing = ((t > 15) & (t < 17)) | (t > 56)
    walking = (t > 5) & (t < 8)
    assert np.median(speed[standing]) < 0.2, name
    assert np.median(speed[walking]) > 0.8, name
    # the 180-degree turn at 28 s is made: two seconds later it faces 150 degrees
    late = (t > 30) & (t < 34)
    assert np.median(np.abs((out.facing[late] - 150 + 180) % 360 - 180)) < 20, name


def test_scripted_control_stands_still(scripted):
    """From a second after each stop of the script, the joints' 95th-percentile speed (from the written BVH)
    is within twice the database's slowest frames' (Settings.hold_still: LaFAN1's walk pauses briefly and
    fidgets; without it, 0.45 m/s against 0.21)."""
    name, db, result, out = scripted
    t = out.motion.times
    velocity, _ = result.control.at(t)
    standing = ~np.any(velocity, axis=1) & (_since_key(result.control, t) >= 1.0)
    jitter = np.percentile(out.speeds[standing], 95)
    assert standing.sum() > 5 * db.fps
    assert jitter <= 2 * clip_reference(name)["slowest"], (name, jitter, clip_reference(name)["slowest"])


def _stand_walk_stand() -> Control:
    """Stand 2 s, walk 3 s, turn right and walk 3 s, stand 2 s: the issue's reproduction."""
    return Control(10.0, (key(0, 0, 0), key(2, 1.2, 0), key(5, 1.2, 90), key(8, 0, 90)))


def test_standing_still_does_not_stutter(mocap_db, tmp_path):
    """The issue's case: idle, walks, turns and their mirrors, a control that stands 2 s at each end. The
    output played the idle clip's frames 140-145 over and over (joints up to 0.26 m/s). Now, from a second
    after the control stands, the joints' 95th-percentile speed stays within twice the database's slowest
    frames', and no joint is faster than twice the idle clip's fastest (0.075 m/s)."""
    db = mocap_database()
    control = _stand_walk_stand()
    result = synthesize(db, control)
    out = _played("mocap-db", result.motion, tmp_path)
    times = out.motion.times
    velocity, _ = control.at(times)
    standing = ~np.any(velocity, axis=1) & (_since_key(control, times) >= 1.0)
    assert abs(standing.sum() - 2 * db.fps) <= 2  # the second before the walk and the last second
    still = out.speeds[standing]
    jitter = np.percentile(still, 95)
    ref = clip_reference("mocap-db")
    assert jitter <= 2 * ref["slowest"], (jitter, ref["slowest"])
    idle = world_positions(rig("mocap-db").clips[0])
    assert speeds(idle, db.fps).max() < 0.075
    assert still.max() < 2 * 0.075, still.max()
    # the summary reports the same figures
    s = result.summary()["idle_jitter_m_per_s"]
    assert s["result"] == pytest.approx(jitter, rel=0.05) and s["frames"] == standing.sum()
    assert s["database_slowest"] == pytest.approx(ref["slowest"], rel=0.05)
    assert s["goal"] == pytest.approx(2 * s["database_slowest"])
    # and no jump lands near where it left in the same clip (a stutter): 1/3 s is the window left out
    rows = result.rows
    held = rows[1:] == rows[:-1]  # Settings.hold_still: the last still frame stays while the control stands
    assert not np.any(velocity[1:][held])
    jumped = np.flatnonzero((rows[1:] != rows[:-1] + 1) & ~held)
    src, dst = rows[jumped], rows[jumped + 1] - 1  # the row a search left and the one it found
    same = db.clip_of[src] == db.clip_of[dst]
    assert len(jumped) > 0 and np.all(np.abs(dst - src)[same] > db.fps / 3)


def test_playing_on_wins_over_an_equally_good_jump(mocap_db):
    """The idle clip and its mirror image, once and twice over: in the second database every frame has an
    exact copy, as good a match as playing on. With the transition cost the matcher stands as it does in
    the first (it leaves a clip mid-way no more often); without it, it hops between the copies (searching
    while it stands: not held on a still frame)."""
    idle = kinema.read_bvh(mocap_paths()[0])
    once = build_database([idle], ["a.bvh"], mirror=True)
    twice = build_database([idle, idle], ["a.bvh", "b.bvh"], mirror=True)
    control = Control(20.0, (key(0, 0, 0),))

    def mid_clip(db, settings: Settings) -> int:  # noqa: ANN001
        rows = synthesize(db, control, settings).rows
        left = rows[np.flatnonzero(rows[1:] != rows[:-1] + 1)]
        return int(np.count_nonzero(db.next_row[left] >= 0))  # jumps from a row that could play on

    searching = Settings(hold_still=False)  # held on a still frame, standing would search no more
    alone = mid_clip(once, searching)
    assert mid_clip(twice, searching) <= alone + 1
    assert mid_clip(twice, Settings(transition_cost=0.0, hold_still=False)) > alone + 5


def _matcher_motion(db, jump_every: float, settings: Settings, seconds: float = 20.0) -> kinema.Motion:  # noqa: ANN001
    """A matcher standing still, jumping every ``jump_every`` seconds to a row chosen at random (seeded)."""
    rng = np.random.default_rng(7)
    matcher = MotionMatcher(db, settings=settings)
    rows = np.flatnonzero(db.valid)
    every = max(int(round(jump_every * db.fps)), 1)
    frames = [(matcher.quats, matcher.trans, matcher.place, matcher.heading)]
    for f in range(1, int(seconds * db.fps)):
        if f % every == 0:
            matcher.transition_to(int(rng.choice(rows)))
        matcher.step(np.zeros(3), 0.0)
        frames.append((matcher.quats, matcher.trans, matcher.place, matcher.heading))
    q, t, p, h = (np.array(x) for x in zip(*frames))
    return db.motion(q, t, p, h)


def test_inertialized_jumps_to_random_rows_stay_within_the_database_speeds(mocap_db, corpus, tmp_path):
    """The harshest case: a jump every quarter second to a row chosen at random (a real search chooses
    near ones). Every joint stays under 1.2 times its peak speed in the clips, the body never jumps."""
    for name, make in (("mocap-db", mocap_database), ("lafan1", lafan_database)):
        db = make()
        out = _played(name, _matcher_motion(db, 0.25, Settings(search_interval=1e9)), tmp_path)
        assert (out.speeds.max(axis=0) / clip_reference(name)["peak"]).max() <= 1.2, name
        body = out.pos[:, out.body]
        assert np.linalg.norm(body[2:] - 2 * body[1:-1] + body[:-2], axis=-1).max() < 0.05, name


def test_without_the_speed_limit_such_jumps_swing_joints_faster(mocap_db, corpus, tmp_path):
    """The limit is what keeps them: the same jumps with offsets decaying at their half-life alone go past 1.2x."""
    db = lafan_database()
    settings = Settings(search_interval=1e9, speed_limit=None, foot_slide=None)
    out = _played("lafan1", _matcher_motion(db, 8 / db.fps, settings), tmp_path)
    assert (out.speeds.max(axis=0) / clip_reference("lafan1")["peak"]).max() > 1.2


def test_synthesis_is_the_same_every_run(mocap_db):
    db = mocap_database()
    control = script(1.2, 0.9)
    short = Control(12.0, control.keys[:4])
    a, b = synthesize(db, short).motion, synthesize(db, short).motion
    assert np.array_equal(a.values, b.values)


def test_output_is_the_databases_skeleton_and_rate(mocap_db, tmp_path):
    db = mocap_database()
    result = synthesize(db, Control(3.0, script(1.2, 0.9).keys[:2]))
    assert result.motion.skeleton == db.skeleton and result.motion.frame_time == db.frame_time
    path = tmp_path / "out.bvh"
    kinema.write_bvh(result.motion, path)
    back = kinema.read_bvh(path)
    assert np.allclose(world_positions(back), result.motion.world().positions, atol=1e-5)


# -- the inertializer on its own ----------------------------------------------------------------------
def test_decay_halves_a_released_offset_in_one_half_life():
    x, v = decay(np.array([1.0]), np.array([0.0]), 0.2, 0.2)
    assert x[0] == pytest.approx(0.5, abs=1e-12)
    assert (1 + HALF) * np.exp(-HALF) == pytest.approx(0.5, abs=1e-15)
    # exact for any step: two half steps make one whole
    x1, v1 = decay(*decay(np.array([0.3]), np.array([2.0]), 0.1, 0.05), 0.1, 0.05)
    x2, v2 = decay(np.array([0.3]), np.array([2.0]), 0.1, 0.1)
    assert np.allclose([x1, v1], [x2, v2], atol=1e-12)


def test_inertializer_keeps_pose_and_velocity_continuous_and_fades_out(mocap_db):
    db = mocap_database()
    dt = db.frame_time
    a, b = int(db.starts[2]) + 100, int(db.starts[5]) + 5  # mid-walk, to the start of a mirrored turn
    inert = Inertializer(db.skeleton.num_joints, 0.1)
    src = (
        db.quats[a],
        angular_velocity(db.quats[a - 1], db.quats[a], dt),
        db.trans[a],
        (db.trans[a] - db.trans[a - 1]) / dt,
    )
    dst = (
        db.quats[b],
        angular_velocity(db.quats[b], db.quats[b + 1], dt),
        db.trans[b],
        (db.trans[b + 1] - db.trans[b]) / dt,
    )
    inert.transition(src, dst)
    shown = inert.apply(db.quats[b], db.trans[b])  # at the jump: the pose that was shown
    assert np.allclose(np.abs(np.sum(shown[0] * db.quats[a], axis=-1)), 1.0, atol=1e-9)
    assert np.allclose(shown[1], db.trans[a], atol=1e-12)
    # an instant later it moves on as it was moving (the new clip's own motion plus the offset's), not as
    # the new clip does: the velocity is continuous through the jump
    h = 1e-6
    state = inert.state()
    q_in = quat_mul(quat_from_axis_angle(dst[1] * h), db.quats[b])  # the new clip an instant on
    soon = inert.update(q_in, db.trans[b] + dst[3] * h, h)
    assert np.abs(angular_velocity(shown[0], soon[0], h) - src[1]).max() < 1e-3 * max(1.0, np.abs(src[1]).max())
    assert np.abs((soon[1] - shown[1]) / h - src[3]).max() < 1e-3 * max(1.0, np.abs(src[3]).max())
    inert.restore(state)
    inert.update(db.quats[b + 1], db.trans[b + 1], dt)
    for f in range(2, int(2.0 / dt)):
        last = inert.update(db.quats[b + f], db.trans[b + f], dt)
    assert np.allclose(last[1], db.trans[b + f], atol=1e-6 / db.metres_per_unit)
    assert inert.settled(db.metres_per_unit)


def test_a_z_up_database_maps_velocity_and_facing_onto_its_ground(mocap_db):
    """The mocap-db turned to stand along +Z: velocity [vx, vy] is along X and Y, facing 0 is +X, 90 is +Y."""
    from kinema.figure import UpAxis
    from kinema.rotations import quat_from_matrix, quat_rotate

    turn = UpAxis.parse("y").rotation_to("z")
    q_turn = quat_from_matrix(turn)
    clips = []
    for path in mocap_paths():
        m = kinema.read_bvh(path)
        q, t = m.local_quaternions(), m.local_translations()
        root = m.skeleton.roots[0]
        q[:, root] = quat_mul(q_turn, q[:, root])
        t[:, root] = quat_rotate(q_turn, t[:, root])
        clips.append(m.with_local(q, t))
    db = build_database(clips, list(MOCAP_CLIPS), mirror=True, up="z")
    assert db.up == UpAxis.parse("z")
    names = db.skeleton.names
    hips = (names.index("lHip"), names.index("rHip"))
    for velocity, facing, axis in (((1.2, 0.0), 0.0, 0), ((0.0, 1.2), 90.0, 1)):
        control = Control(8.0, (ControlKey(0.0, velocity, facing),))
        result = synthesize(db, control)
        pos = world_positions(result.motion)
        body = pos[:, names.index("RootJoint")]
        moved = body[-1] - body[int(2 * db.fps)]  # after the start, six seconds of walking
        assert moved[axis] > 0.7 * 1.2 * 5.5 and abs(moved[1 - axis]) < 0.25 * moved[axis], (facing, moved)
        v, f = ground_motion(pos, names.index("RootJoint"), hips, db.fps, up="z")
        settled = result.motion.times >= 0.5
        assert np.median(np.linalg.norm(v - velocity, axis=1)[settled]) < 0.25
        assert np.median(np.abs((f - facing + 180) % 360 - 180)[settled]) < 20
