"""Foot locking judged from outside the IK package.

The drift test uses its own contact detector and drift measure (tests/_footlock_support.py, from the
issue's definition, numpy only) on LaFAN1 (four minutes, read from the corpus: its licence allows tests
only) at 30, 60 and 120 fps, the GAMES-105 walks and CMU's walk (the package's sample). The artefact
tests measure what the lock could break, again with numpy on world positions: joint speed peaks, legs
re-solved straighter than the original (knee popping), feet below the ground; and the rolling at toe-off.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import kinema
from kinema import editing, ik
from kinema.ik import metrics

from ._footlock_support import central_speeds, drift_mm, foot_points, planted, true_axes, true_runs
from .conftest import corpus_file, mocap_file

LAFAN = "lafan1_bvhtools_test.bvh"
# (where, file, frame rate to resample to or None): the walks the drift goal is stated for
DRIFT_WALKS = [
    ("corpus", LAFAN, None),  # 30 fps
    ("corpus", LAFAN, 60.0),
    ("corpus", LAFAN, 120.0),
    ("mocap", "games105_walkF.bvh", None),
    ("mocap", "games105_walk_and_turn_left.bvh", None),
    ("mocap", "games105_walk_and_turn_right.bvh", None),  # kept aside while the lock was tuned
    ("mocap", "games105_walk_forward.bvh", None),
    ("corpus", "cmu_12_01.bvh", None),
]
# other walks and steps of the corpus: the artefact tests run on them too
OTHER_WALKS = [
    ("corpus", "cmu_05_02.bvh", None),  # CMU subject 05: slow shuffling steps, the root 20 cm up and down
    ("corpus", "mixamo_Joe_Walk-In-Circle.bvh", None),
    ("corpus", "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh", None),
    ("corpus", "bandai2_walk_elderly_004.bvh", None),
    ("corpus", "hyu_cse4020_sample-walk.bvh", None),
    ("corpus", "xia_neutral_01_000.bvh", None),  # the knee overextends through straight in swing
    ("corpus", "xia_angry_13_000.bvh", None),
    ("corpus", "xia_strutting_01_000.bvh", None),  # stance legs at 99.94% of their length
]
ALL_WALKS = DRIFT_WALKS + OTHER_WALKS


def walk_id(walk: tuple) -> str:
    return walk[1].removesuffix(".bvh") + ("" if walk[2] is None else f"@{walk[2]:g}")


@cache
def locked(where: str, name: str, fps: float | None) -> tuple[kinema.Motion, kinema.Motion]:
    """A walk (resampled when asked) and its foot-locked version, computed once per session."""
    m = kinema.read_bvh(corpus_file(name) if where == "corpus" else mocap_file(name))
    if fps is not None:
        m = editing.resample(m, fps)
    return m, ik.foot_lock(m).motion


def test_the_independent_detector_on_motions_made_to_measure():
    """A point resting 10 frames, sliding 2 mm a frame (0.2 m/s at 100 fps) for 20, then moving off fast."""
    fps = 100.0
    x = np.concatenate([np.zeros(10), 0.002 * np.arange(1, 21), 0.04 + 0.02 * np.arange(1, 21)])
    points = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=-1)[:, None]
    contact = planted(points, np.array([0.0, 1.0, 0.0]), fps)
    # slower than 0.4 m/s through the slide; frame 29's central difference reaches into the fast part
    assert true_runs(contact[:, 0]) == [(0, 29)]
    assert drift_mm(points, contact)[0] == pytest.approx([38.0])  # the slide, to its last slow frame
    high = points + np.array([0.0, 0.05, 0.0]) * (np.arange(len(x)) >= 15)[:, None, None]  # 5 cm up from frame 15
    assert true_runs(planted(high, np.array([0.0, 1.0, 0.0]), fps)[:, 0]) == [(0, 14)]


@pytest.mark.parametrize("walk", DRIFT_WALKS, ids=walk_id)
def test_planted_feet_drift_at_most_5_mm_at_the_90th_percentile(walk):
    m, out = locked(*walk)
    up, metres = true_axes()[walk[1]]
    for motion, goal in ((m, None), (out, 5.0)):
        pts = foot_points(motion, metres)
        drift = drift_mm(pts, planted(pts, up, motion.fps))
        p90 = [float(np.percentile(d, 90)) for d in drift]
        assert min(len(d) for d in drift) >= 1  # every ankle and toe plants in this walk
        if goal is None:
            assert max(p90) > 10.0  # the original skates: the test has something to fix
        else:
            assert max(p90) <= goal, p90


# -- artefacts ----------------------------------------------------------------------------------------


def feet(m: kinema.Motion) -> list[tuple[int, int | None]]:
    """``(ankle, toe)`` of each foot, found by name (test_contacts.py checks the names on real rigs)."""
    return ik.find_feet(m.skeleton)


def extension(m: kinema.Motion) -> np.ndarray:
    """Each leg's hip-to-ankle distance as a share of its thigh and shin ``(F, feet)``."""
    p = m.world().positions
    out = []
    for a, _ in feet(m):
        k = int(m.skeleton.parents[a])
        h = int(m.skeleton.parents[k])
        length = np.linalg.norm(p[:, k] - p[:, h], axis=-1) + np.linalg.norm(p[:, a] - p[:, k], axis=-1)
        out.append(np.linalg.norm(p[:, a] - p[:, h], axis=-1) / length)
    return np.stack(out, axis=1)


@pytest.mark.parametrize("walk", DRIFT_WALKS, ids=walk_id)
def test_no_joint_moves_much_faster_than_in_the_clip(walk):
    """Each joint's peak speed stays within 20% of its own in the clip (a knee that pops, a foot that jumps
    to catch up, would not). From the fourth frame: CMU's conversions start with a calibration pose."""
    m, out = locked(*walk)
    _, metres = true_axes()[walk[1]]
    before = central_speeds(m.world().positions[3:] * metres, m.fps).max(axis=0)
    after = central_speeds(out.world().positions[3:] * metres, m.fps).max(axis=0)
    worst = int(np.argmax(after / before))
    assert after[worst] <= 1.2 * before[worst] + 0.05, m.skeleton.names[worst]


@pytest.mark.parametrize("walk", ALL_WALKS, ids=walk_id)
def test_no_leg_is_solved_straighter_than_98_5_percent_or_the_original(walk):
    m, out = locked(*walk)
    assert np.all(extension(out) <= np.maximum(extension(m), 0.985) + 1e-9)


@pytest.mark.parametrize("walk", ALL_WALKS, ids=walk_id)
def test_foot_locking_changes_only_the_legs_and_the_root_position(walk):
    m, out = locked(*walk)
    skel = m.skeleton
    legs = set()
    for a, _ in feet(m):
        k = int(skel.parents[a])
        legs |= {a, k, int(skel.parents[k])}
    body = editing.root.body_joint(m)
    for j, joint in enumerate(skel.names):
        start = skel.channel_starts[j]
        cols = np.arange(start, start + len(skel.channels[j]))
        if j in legs:
            continue
        if j == body:
            cols = np.setdiff1d(cols, skel.position_channels[2])
        assert np.array_equal(out.values[:, cols], m.values[:, cols]), joint
    # bones keep their lengths
    p0, p1 = m.world().positions, out.world().positions
    kids = [j for j in np.flatnonzero(skel.parents >= 0) if j not in set(skel.position_channels[0].tolist())]
    l0 = np.linalg.norm(p0[:, kids] - p0[:, skel.parents[kids]], axis=-1)
    l1 = np.linalg.norm(p1[:, kids] - p1[:, skel.parents[kids]], axis=-1)
    np.testing.assert_allclose(l1, l0, rtol=0, atol=1e-9 * kinema.figure_height(m))


@pytest.mark.parametrize("walk", ALL_WALKS, ids=walk_id)
def test_foot_locking_adds_no_skate(walk):
    m, out = locked(*walk)
    # Zhang et al.'s skate (checked against its definition in test_contacts.py) never rises
    assert metrics.height_weighted_skate(out) <= metrics.height_weighted_skate(m) + 1e-12


def test_feet_end_above_the_ground():
    m, out = locked("corpus", LAFAN, None)
    up, _ = true_axes()[LAFAN]
    heights = lambda motion: (motion.world().positions @ up)[:, [j for a, t in feet(motion) for j in (a, t)]]  # noqa: E731
    assert heights(m).min() < -1.0  # LaFAN1's toes dip more than a centimetre into the floor (height 0)
    assert heights(out).min() >= -1e-6


def test_the_ground_fix_alone_only_lifts_feet():
    m = kinema.read_bvh(corpus_file(LAFAN))[:1500]
    up, _ = true_axes()[LAFAN]
    joints = [j for a, t in feet(m) for j in (a, t)]
    p0, p1 = m.world().positions, ik.keep_above_ground(m).motion.world().positions
    assert (p0[:, joints] @ up).min() < -1.0 and (p1[:, joints] @ up).min() >= -1e-6
    # the ankles move straight up (the toes turn with the foot), never down or sideways: nothing is planted
    ankles = [a for a, _ in feet(m)]
    move = p1[:, ankles] - p0[:, ankles]
    lift = move @ up
    assert lift.min() >= -1e-9 and lift.max() > 1.0
    np.testing.assert_allclose(move - lift[..., None] * up, 0.0, atol=1e-9 * kinema.figure_height(m))
    # a walk whose feet never go below its ground is left as it is
    cmu = kinema.read_bvh(kinema.sample_path())
    np.testing.assert_array_equal(ik.keep_above_ground(cmu).motion.values, cmu.values)


def test_foot_locking_lowers_the_root_only_where_that_helps_a_leg_reach():
    # CMU 05_06 (modern dance) kicks a straight leg to hip height: lowering the root would barely shorten
    # that leg, so its swing keeps the original's extension instead of taking the root down 15 cm
    m = kinema.read_bvh(corpus_file("cmu-altconv_05_06.bvh"))
    out = ik.foot_lock(m).motion
    up, metres = true_axes()["cmu-altconv_05_06.bvh"]
    body = editing.root.body_joint(m)
    lowered = (m.world().positions[:, body] - out.world().positions[:, body]) @ up * metres
    assert lowered.max() < 0.05


def test_the_foot_rolls_at_toe_off_on_its_planted_toe():
    """Heel-strike and toe-off still roll: once the heel lifts (the independent detector no longer plants
    the ankle) the toe stays planted while the heel rises, in most steps, as in the clip."""
    for walk in (("corpus", LAFAN, 60.0), ("mocap", "games105_walk_and_turn_left.bvh", None)):
        m, out = locked(*walk)
        up, metres = true_axes()[walk[1]]
        rises = []
        for motion in (m, out):
            pts = foot_points(motion, metres)
            contact = planted(pts, up, motion.fps)
            rise = []
            for ankle in range(0, pts.shape[1], 2):
                toe = ankle + 1
                for a, b in true_runs(contact[:, toe]):
                    heel_up = [f for f in range(a + 1, b) if not contact[f, ankle] and contact[a:f, ankle].any()]
                    if heel_up:
                        f0, f1 = heel_up[0] - 1, heel_up[-1]
                        rise.append(((pts[f1, ankle] - pts[f1, toe]) - (pts[f0, ankle] - pts[f0, toe])) @ up)
            rises.append(np.array(rise))
        clip, result = rises
        assert len(result) >= 0.8 * len(clip)  # the toe is still down after the heel in as many steps
        assert np.median(result) >= 0.02  # and the heel rises above it (2 cm at the median)


def test_report_says_what_changed():
    m = kinema.read_bvh(kinema.sample_path())
    fl = ik.foot_lock(m)
    rep = fl.summary()
    assert rep["units"] == "metres" and rep["thresholds"]["height_m"] == 0.05
    # the drift it reports before locking is the drift of the original over the lock's own contacts,
    # measured here again from positions
    pos = m.world().positions * rep["metres_per_unit"]
    for k, joint in enumerate(fl.contacts.joints):
        j = m.skeleton.index(joint)
        runs_k = true_runs(fl.contacts.contact[:, k])
        mine = max(np.linalg.norm(pos[a:b, j] - pos[a, j], axis=-1).max() for a, b in runs_k)
        assert rep["drift_during_contacts"][joint]["before"]["max"] == pytest.approx(mine)
        assert rep["joints"][joint]["contacts"] == len(runs_k)
