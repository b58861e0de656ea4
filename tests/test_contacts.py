"""Feet, contacts and the skating metrics, on real files and on motions made to measure (foot locking is
judged in test_footlock.py)."""

from __future__ import annotations

import numpy as np
import pytest

import kinema
from kinema import editing, ik
from kinema.ik import metrics

from .conftest import corpus_file


@pytest.mark.parametrize(
    "name, feet",
    [
        ("cmu_12_01.bvh", [("LeftFoot", "LeftToeBase"), ("RightFoot", "RightToeBase")]),
        ("lafan1_bvhtools_test.bvh", [("LeftFoot", "LeftToe"), ("RightFoot", "RightToe")]),
        ("games105_walk60.bvh", [("lAnkle", "lToeJoint"), ("rAnkle", "rToeJoint")]),
        ("bandai2_walk_elderly_004.bvh", [("Foot_L", "Toes_L"), ("Foot_R", "Toes_R")]),
        (
            "mixamo_Joe_Walk-In-Circle.bvh",
            [("mixamorig7:LeftFoot", "mixamorig7:LeftToeBase"), ("mixamorig7:RightFoot", "mixamorig7:RightToeBase")],
        ),
        ("mocopi_MCPM_20230806_154241.BVH", [("l_foot", "l_toes"), ("r_foot", "r_toes")]),
        ("ipi_default_ipi_rig.bvh", [("LFoot", "LToe"), ("RFoot", "RToe")]),
        ("perfume_A_test.bvh", [("LeftAnkle", "LeftToe"), ("RightAnkle", "RightToe")]),
        ("hyu_cse4020_sample-walk.bvh", [("LeftFoot", None), ("RightFoot", None)]),
        ("makehuman_walk1.bvh", [("Foot_L", "Toe_L"), ("Foot_R", "Toe_R")]),
        ("lafan1resolved_Geno_bind.bvh", [("LeftFoot", "LeftToeBase"), ("RightFoot", "RightToeBase")]),
    ],
)
def test_feet_are_found_by_name(name, feet):
    skel = kinema.read_bvh(corpus_file(name)).skeleton
    found = [(skel.names[a], None if t is None else skel.names[t]) for a, t in ik.find_feet(skel)]
    assert found == feet


def test_contacts_are_stated_in_metres_whatever_the_unit():
    m = kinema.read_bvh(kinema.sample_path())
    c = ik.detect_contacts(m)
    for name in c.joints:
        share = c.of(name).mean()
        assert 0.2 < share < 0.8 and len(c.intervals(name)) >= 2
    bigger = editing.scale(m, 100.0)  # the same walk in a unit 100 times smaller
    c2 = ik.detect_contacts(bigger, metres_per_unit=c.metres_per_unit / 100.0)
    assert np.array_equal(c.contact, c2.contact)


def foot_on_a_path(path: np.ndarray, fps: float = 100.0) -> kinema.Motion:
    """A leg whose foot follows ``path`` ``(F, 3)`` (metres, Y up): the root carries it, nothing turns."""
    skel = kinema.Skeleton(
        names=("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot"),
        parents=np.array([-1, 0, 1, 2]),
        offsets=np.array([[0, 0, 0], [0.1, 0, 0], [0, -0.45, 0], [0, -0.4, 0]]),
        channels=(("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),)
        + (("Zrotation", "Xrotation", "Yrotation"),) * 3,
    )
    values = np.zeros((len(path), skel.num_channels))
    values[:, :3] = path - np.array([0.1, -0.85, 0.0])
    return kinema.Motion(skel, values, 1.0 / fps)


def test_contacts_on_a_foot_made_to_measure():
    """At 100 fps: resting, rising slowly (1.1 mm a frame, a heel lifting), swept on fast (1 m/s) and set down.

    The contact lasts while the foot rises slowly, until it is more than 3 cm (``lift``) above where it
    touched down (frame 78: 3.08 cm); the next starts on the first frame whose central difference is slow
    (131: frame 130's reaches back into the last fast step)."""
    t = np.arange(200)
    y = np.where(t < 50, 0.0, np.where(t < 100, 0.0011 * (t - 50), np.where(t < 130, 0.055 * (130 - t) / 30, 0.0)))
    x = np.clip(t - 100, 0, 30) * 0.01
    m = foot_on_a_path(np.stack([x, y, np.zeros(200)], axis=-1))
    c = ik.detect_contacts(m, ["LeftFoot"], up="y", metres_per_unit=1.0)
    assert c.intervals("LeftFoot") == [(0, 78), (131, 200)]
    assert c.levels[0] == pytest.approx(0.0)  # its height while it stands still
    # its drift over each contact: the slow rise to 2.97 cm (frame 77), then none
    np.testing.assert_allclose(metrics.contact_drift(m, c)["LeftFoot"], [27 * 0.0011, 0.0], atol=1e-12)


def test_a_contact_ends_once_the_foot_is_clearly_moving():
    """A foot at rest speeds up to 0.42 m/s (above the 0.4 m/s that starts a contact, below the 0.44 that
    ends one: it stays) and later to 0.5 m/s (it leaves); at 100 fps, 4.2 mm then 5 mm a frame. Frame 79's
    central difference already averages in the first 5 mm step (0.46 m/s)."""
    t = np.arange(120)
    steps = np.where(t < 40, 0.0, np.where(t < 80, 0.0042, 0.005))
    x = np.concatenate([[0.0], np.cumsum(steps[1:])])
    m = foot_on_a_path(np.stack([x, np.zeros(120), np.zeros(120)], axis=-1))
    c = ik.detect_contacts(m, ["LeftFoot"], up="y", metres_per_unit=1.0)
    assert c.intervals("LeftFoot") == [(0, 79)]


# -- the metrics on motions made to measure ------------------------------------------------------------


def sliding_foot(speed: float, height: float, seconds: float = 2.0, fps: float = 20.0) -> kinema.Motion:
    """A foot on a leg whose root slides along x at ``speed`` m/s with the toe ``height`` m above the ground."""
    skel = kinema.Skeleton(
        names=("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe"),
        parents=np.array([-1, 0, 1, 2, 3]),
        offsets=np.array([[0, 0, 0], [0.1, 0, 0], [0, -0.45, 0], [0, -0.4, 0], [0, -0.05, 0.1]]),
        channels=(("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),)
        + (("Zrotation", "Xrotation", "Yrotation"),) * 4,
    )
    n = int(seconds * fps)
    values = np.zeros((n, skel.num_channels))
    values[:, 0] = speed * np.arange(n) / fps
    values[:, 1] = 0.9 + height
    return kinema.Motion(skel, values, 1.0 / fps)


def test_skating_ratio_follows_the_reference_definition():
    kw = {"feet": ["LeftToe"], "up": "y", "metres_per_unit": 1.0}
    assert metrics.skating_ratio(sliding_foot(0.0, 0.01), **kw) == 0.0
    # 1 m/s at 1 cm: every frame pair skates; even the window's zero-padded ends average 3/5 m/s > 0.5
    assert metrics.skating_ratio(sliding_foot(1.0, 0.01), **kw) == 1.0
    # 0.55 m/s: the two pairs at each end average 0.33 and 0.44 m/s with the zero padding, so they do not count
    m = sliding_foot(0.55, 0.01)
    assert metrics.skating_ratio(m, **kw) == pytest.approx((m.num_frames - 1 - 4) / (m.num_frames - 1))
    assert metrics.skating_ratio(sliding_foot(1.0, 0.06), **kw) == 0.0  # above 5 cm: not in contact
    # a 60 fps clip is resampled to 20 fps first: the same answer
    assert metrics.skating_ratio(sliding_foot(1.0, 0.01, fps=60.0), **kw) == 1.0


def test_height_weighted_skate_is_zhang_2018():
    kw = {"feet": ["LeftToe"], "up": "y", "metres_per_unit": 1.0, "threshold": 0.025}
    v, h = 0.8, 0.0125
    assert metrics.height_weighted_skate(sliding_foot(v, h), **kw) == pytest.approx(v * (2 - 2**0.5))
    assert metrics.height_weighted_skate(sliding_foot(v, 0.0), **kw) == pytest.approx(v)
    assert metrics.height_weighted_skate(sliding_foot(v, 0.03), **kw) == 0.0


def test_metrics_state_units_and_thresholds():
    m = kinema.read_bvh(kinema.sample_path())
    info = metrics.metrics(m)
    assert info["units"]["lengths"] == "metres" and info["units"]["unit_guess"] == "unknown"
    assert info["foot_skating_ratio"]["height_threshold_m"] == 0.05
    assert info["foot_skating_ratio"]["feet"] == ["LeftToeBase", "RightToeBase"]
    assert 0 <= info["foot_skating_ratio"]["value"] <= 1
    assert set(info["joints"]) == set(m.skeleton.names)
    assert all(v["peak_speed_m_per_s"] >= 0 for v in info["joints"].values())
    assert (
        set(info["contacts"]["joints"])
        == set(info["contact_drift_m"])
        == {"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"}
    )


@pytest.mark.parametrize("frames", [1, 3, 5, 13])
def test_the_contacts_majority_filter_is_scipys_median_filter_of_booleans(frames):
    """The detector's filter (numpy, so that reading contacts does not import scipy) against
    ``scipy.ndimage.median_filter`` with ``mode="nearest"``, on random flags and clips shorter than it."""
    from scipy.ndimage import median_filter

    from kinema.ik.contacts import _majority

    rng = np.random.default_rng(frames)
    for length in (1, 2, frames // 2 + 1, frames, 200):
        flags = rng.random((length, 4)) < rng.uniform(0.2, 0.8)
        expected = median_filter(flags.astype(np.uint8), size=(frames, 1), mode="nearest") > 0
        np.testing.assert_array_equal(_majority(flags, frames), expected, err_msg=f"{length} frames")
