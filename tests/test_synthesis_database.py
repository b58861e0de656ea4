"""Matching databases: joints by name on every humanoid rig, ground frames, features, mirror, resampling,
saving, and the search (equal to brute force)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import kinema
from kinema.body import heading_vectors
from kinema.editing.mirror import lateral_axis
from kinema.synthesis import database, features, search
from kinema.synthesis.errors import SynthesisError, SynthesisWarning

from ._synthesis_support import MOCAP_CLIPS, lafan_clip, lafan_database, mocap_database, mocap_paths
from .conftest import corpus_file, mocap_file

# one file of each humanoid naming scheme in the corpus, with the joints the features must find
RIGS = {
    "cmu_12_01.bvh": ("LeftFoot", "RightFoot", "LeftToeBase", "LeftUpLeg", "RightUpLeg"),
    "lafan1_bvhtools_test.bvh": ("LeftFoot", "RightFoot", "LeftToe", "LeftUpLeg", "RightUpLeg"),
    "games105_walk60.bvh": ("lAnkle", "rAnkle", "lToeJoint", "lHip", "rHip"),
    "mixamo_Joe_Walk-In-Circle.bvh": (
        "mixamorig7:LeftFoot",
        "mixamorig7:RightFoot",
        "mixamorig7:LeftToeBase",
        "mixamorig7:LeftUpLeg",
        "mixamorig7:RightUpLeg",
    ),
    "bandai2_walk_elderly_004.bvh": ("Foot_L", "Foot_R", "Toes_L", "UpperLeg_L", "UpperLeg_R"),
    "mocopi_MCPM_20230806_154241.BVH": ("l_foot", "r_foot", "l_toes", "l_up_leg", "r_up_leg"),
    "assimp_Boxing_Toes.bvh": ("LeftAnkle", "RightAnkle", "LeftToes", "LeftHip", "RightHip"),
    "ipi_default_ipi_rig.bvh": ("LFoot", "RFoot", "LToe", "LThigh", "RThigh"),
    "makehuman_walk1.bvh": ("Foot_L", "Foot_R", "Toe_L", "UpLeg_L", "UpLeg_R"),
    "opencollar_walk-run.bvh": ("lFoot", "rFoot", None, "lThigh", "rThigh"),
    "perfume_A_test.bvh": ("LeftAnkle", "RightAnkle", "LeftToe", "LeftHip", "RightHip"),
    "hyu_cse4020_sample-walk.bvh": ("LeftFoot", "RightFoot", None, "LeftUpLeg", "RightUpLeg"),
}


def _read(name: str) -> kinema.Motion:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return kinema.read_bvh(corpus_file(name))


@pytest.mark.parametrize("name", sorted(RIGS))
def test_feature_joints_are_found_by_name_on_every_rig(name, corpus):
    m = _read(name)
    joints = features.find_joints(m)
    found = joints.names(m.skeleton)
    left_foot, right_foot, left_toe, left_thigh, right_thigh = RIGS[name]
    assert (found["left_foot"], found["right_foot"]) == (left_foot, right_foot)
    assert found.get("left_toe") == left_toe
    assert (found["left_thigh"], found["right_thigh"]) == (left_thigh, right_thigh)
    # facing from the hips is forward: the toes point the way the figure faces, the figure walks that way
    if m.num_frames > 30 and left_toe is not None:
        up = kinema.guess_up_axis(m)
        pos = m.world().positions
        place, heading = features.ground_frames(pos, joints, up, m.fps)
        toe = pos[:, [joints.left_toe, joints.right_toe]] - pos[:, [joints.left_foot, joints.right_foot]]
        toe = toe.mean(axis=1) - (toe.mean(axis=1) @ up.vector)[:, None] * up.vector
        facing = heading_vectors(heading, up)
        assert np.median(np.sum(toe * facing, axis=1) / np.linalg.norm(toe, axis=1)) > 0.5


def test_joints_can_be_given_and_mistakes_are_named(corpus):
    m = _read("cmu_12_01.bvh")
    j = features.find_joints(m, {"left_foot": "LeftToeBase", "right_foot": "RightToeBase"})
    assert m.skeleton.names[j.left_foot] == "LeftToeBase"
    with pytest.raises(SynthesisError, match="did you mean 'LeftFoot'"):
        features.find_joints(m, {"left_foot": "LeftFot"})
    with pytest.raises(SynthesisError, match="unknown joint role 'left_knee'"):
        features.find_joints(m, {"left_knee": "LeftLeg"})
    crab = _read("truebones_Crab-dance-long.bvh")
    with pytest.raises(SynthesisError, match="left foot"):
        features.find_joints(crab)


def test_database_rows_features_and_futures(mocap_db):
    db = mocap_database()
    sizes = [kinema.read_bvh(p).num_frames for p in mocap_paths()]
    sizes[2] = int(np.floor((sizes[2] - 1) * 0.01 * db.fps + 1e-6)) + 1  # turn_left is 100 fps: resampled
    assert list(np.diff(db.starts)) == [n for n in sizes for _ in range(2)]  # each clip and its mirror
    assert db.raw.shape == (db.num_rows, 27) and np.isfinite(db.features).all()
    # a row is valid when its clip has a second (the last horizon) after it
    ahead = int(round(db.fps))
    for k in range(len(db.clips)):
        a, b = db.starts[k], db.starts[k + 1]
        assert db.valid[a : b - ahead].all() and not db.valid[b - ahead : b].any()
    # the normalised features of the valid rows have each group's spread near its weight
    f = db.features[db.valid]
    assert np.abs(f.mean(axis=0)).max() < 1e-9
    traj = f[:, -6:].std(axis=0).mean()
    assert traj == pytest.approx(db.weights["trajectory_direction"], rel=1e-9)


def test_database_plays_its_clips_back(mocap_db):
    db = mocap_database()
    for k, clip in enumerate(db.clips):
        if clip.mirrored or clip.name == "games105_walk_and_turn_left.bvh":
            continue
        original = kinema.read_bvh(mocap_file(clip.name))
        perm = [original.skeleton.names.index(n) for n in db.skeleton.names]
        again = db.clip_motion(k).world().positions
        assert np.allclose(again, original.world().positions[:, perm], atol=1e-9)


def test_mirrored_clips_are_mirror_images(corpus):
    db = lafan_database()
    a, b = db.clip_motion(0), db.clip_motion(1)
    pa, pb = a.world().positions, b.world().positions
    pairs = kinema.editing.mirror_pairs(db.skeleton)
    lateral = lateral_axis(db.skeleton, pairs)
    reflect = np.eye(3) - 2 * np.outer(lateral, lateral)
    assert np.abs(pb - (pa @ reflect)[:, pairs]).max() < 1e-3  # LaFAN's rest offsets are symmetric to 10 um
    assert abs(lateral @ db.up.vector) == 0  # an upright plane: the mirror image stands on the ground


def test_database_is_written_to_and_read_from_one_npz(mocap_db, tmp_path):
    db = mocap_database()
    path = tmp_path / "db.npz"
    database.write_database(db, path)
    back = database.read_database(path)
    for name in ("quats", "trans", "raw", "valid", "offset", "scale", "starts", "step", "turn", "contact"):
        assert np.array_equal(getattr(back, name), getattr(db, name)), name
    assert back.skeleton == db.skeleton and back.clips == db.clips and back.joints == db.joints
    assert back.up == db.up and back.frame_time == db.frame_time and back.skating == db.skating
    (tmp_path / "bad.npz").write_bytes(b"not an archive")
    with pytest.raises(SynthesisError, match="not a kinema matching database"):
        database.read_database(tmp_path / "bad.npz")


def test_a_clip_too_short_for_a_future_is_left_out_with_a_warning(mocap_db):
    """The mocap-db's run is one 0.75 s cycle, shorter than the last horizon (1 s): it is left out, with a
    warning naming it, once (its mirror image goes with it); only when no clip is left is it an error."""
    walk = kinema.read_bvh(mocap_file("games105_walkF.bvh"))
    run = kinema.read_bvh(mocap_file("games105_run_forward.bvh"))
    with pytest.warns(SynthesisWarning) as caught:
        db = database.build_database([walk, run], ["walk.bvh", "run.bvh"], mirror=True)
    assert [str(w.message) for w in caught] == [
        "run.bvh: 0.75 s is too short to have a future (the last horizon is 1 s); left out"
    ]
    assert [c.label for c in db.clips] == ["walk.bvh", "walk.bvh (mirrored)"] and db.num_rows == 2 * walk.num_frames
    cut = walk[: int(walk.fps)]  # a second of the walk: one frame short of a 1 s future
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the error alone says it: no warning before it
        with pytest.raises(SynthesisError, match=r"no clip is long enough.*the longest, cut\.bvh"):
            database.build_database([cut, run], ["cut.bvh", "run.bvh"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a motion graph's clips need no future: nothing is left out
        assert database.build_database([walk, run], require_future=False).num_rows == walk.num_frames + run.num_frames


def test_database_errors(mocap_db, corpus):
    walk = kinema.read_bvh(mocap_file("games105_walkF.bvh"))
    with pytest.raises(SynthesisError, match=r"lafan\.bvh: not the skeleton of walk\.bvh \(22 joints"):
        database.build_database([walk, lafan_clip()], ["walk.bvh", "lafan.bvh"])
    with pytest.raises(SynthesisError, match="unknown feature group"):
        database.build_database([walk], weights={"hands": 1.0})


def test_rows_at_rest_are_those_standing_still_to_their_clips_end(mocap_db):
    """The idle clip's ground frame moves 2 mm in its last second: its rows there stand still to its end and may
    play on; the walks' last second covers a metre and none does."""
    db = mocap_database()
    last = int(round(db.fps))
    for k, clip in enumerate(db.clips):
        tail = slice(db.starts[k + 1] - last, db.starts[k + 1])
        assert db.at_rest[tail].all() == ("idle" in clip.name) and db.at_rest[tail].any() == ("idle" in clip.name)


def test_clips_of_another_joint_order_and_rate_join(mocap_db):
    """walk_and_turn_left is 100 fps, run_forward lists its joints in another order: both join."""
    db = mocap_database()
    assert db.clips[4].name == "games105_walk_and_turn_left.bvh"
    assert db.fps == pytest.approx(kinema.read_bvh(mocap_file(MOCAP_CLIPS[0])).fps)


def test_search_equals_brute_force_on_10000_random_queries(corpus):
    db = lafan_database()
    rows = np.flatnonzero(db.valid)
    index = search.FeatureIndex(db.features, rows)
    rng = np.random.default_rng(1)
    near = db.features[rng.choice(rows, 5000)] + rng.normal(scale=0.3, size=(5000, db.raw.shape[1]))
    far = rng.normal(scale=2.0, size=(5000, db.raw.shape[1]))
    queries = np.concatenate([near, far])
    got, dist = index.nearest_many(queries)
    want, best = search.brute_force(db.features, rows, queries)
    assert np.allclose(dist, best, rtol=1e-12, atol=1e-12)
    same = got == want
    # where the rows differ they are equally near (ties), never nearer
    tie = np.isclose(np.linalg.norm(db.features[got] - queries, axis=1), best, rtol=1e-12, atol=1e-12)
    assert np.all(same | tie) and same.mean() > 0.99
    one, d = index.nearest(queries[0])
    assert one == got[0] and d == pytest.approx(dist[0])


def test_search_leaving_out_a_span_equals_brute_force(corpus):
    """Motion matching's search leaves out the rows around the playing one: the tree's answer outside a span
    is the brute force's over every row outside it, for spans around the query's own row and elsewhere."""
    db = lafan_database()
    rows = np.flatnonzero(db.valid)
    index = search.FeatureIndex(db.features, rows)
    rng = np.random.default_rng(2)
    at = rng.choice(rows, 2000)
    queries = db.features[at] + rng.normal(scale=0.05, size=(2000, db.raw.shape[1]))
    width = rng.integers(1, 40, size=2000)
    spans = np.stack([at - width, at + width + 1], 1)
    spans[1000:] += rng.integers(-500, 500, size=(1000, 1))  # spans that need not hold the nearest row
    want, best = search.brute_force(db.features, rows, queries, exclude=spans)
    got = [index.nearest(q, (int(a), int(b))) for q, (a, b) in zip(queries, spans)]
    found, dist = np.array([g[0] for g in got]), np.array([g[1] for g in got])
    assert np.all((found < spans[:, 0]) | (found >= spans[:, 1]))
    assert np.allclose(dist, best, rtol=1e-12, atol=1e-12)
    assert (found == want).mean() > 0.99
    plain, _ = index.nearest_many(queries[:1000])  # without the span, the nearest is mostly inside it
    assert ((plain >= spans[:1000, 0]) & (plain < spans[:1000, 1])).mean() > 0.9
    # a span over every row leaves nothing
    assert index.nearest(queries[0], (0, db.num_rows)) == (-1, float("inf"))
