"""Edits must not tear the motion: the peak speeds of every edit's output stay within what the edit implies.

Speeds are measured from frame to frame in metres per second (the core's unit guess): the body
joint's (the hips) and the fastest joint's. The bound of each edit follows from what it does, from
the inputs' own peak speeds: a slice or a rigid move keeps them; a time warp multiplies them by its
largest slope (the speed-up); a blend stays within its time-aligned inputs'; a cross-fade adds the
rate of change of its weight times how far apart the two postures are. Edits that sample between
frames (slerp of local rotations) move joints along arcs, a little longer than the chords their
input's frame-to-frame speed measures, so they get ``SAMPLED`` slack; the others are exact.
Real clips: the mocap-db locomotion clips and a handful of corpus files (other rigs, rates, units,
up axes), 2-second slices so the whole file runs in a few seconds.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import kinema
from kinema import editing
from kinema.editing.root import body_joint, body_transform, up_vector
from kinema.editing.timing import KNOT_SPACING, SLOPE_LIMIT, time_map_from_keys
from kinema.rotations import quat_from_axis_angle, quat_mul

from ._editing_support import ground_of, hip_heading, metres_per_unit, peak_speeds, thighs, turn_about
from .conftest import corpus_file, mocap_file

EXACT = 1.0 + 1e-9
SAMPLED = 1.10  # slack for sampling between frames (arcs against chords)
SECONDS = 2.0

# name: (where, file, first frame); each clip is SECONDS long from there
SOURCES = {
    "walkF_turned": (mocap_file, "games105_walkF.bvh", 50),  # later in the walk, turned 170 degrees and moved
    "walkF": (mocap_file, "games105_walkF.bvh", 0),  # 60 fps, metres
    "turn_left": (mocap_file, "games105_walk_and_turn_left.bvh", 100),  # 100 fps
    "turn_right": (mocap_file, "games105_walk_and_turn_right.bvh", 0),
    "run": (mocap_file, "games105_run_forward.bvh", 0),  # 45 frames: shorter than SECONDS
    "cmu": (corpus_file, "cmu_12_01.bvh", 10),  # 120 fps, unknown unit; its first frames are a capture glitch
    "cmu_05": (corpus_file, "cmu_05_02.bvh", 0),
    "lafan": (corpus_file, "lafan1_bvhtools_test.bvh", 1800),  # 30 fps, cm, the rest pose lies down
    "lafan_later": (corpus_file, "lafan1_bvhtools_test.bvh", 3000),
    "bandai": (corpus_file, "bandai2_walk_elderly_004.bvh", 0),  # mm, a static root above the hips
    "pybvh": (corpus_file, "pybvh_bvh_test1.bvh", 0),  # +Z up, mixed rotation orders
    "perfume": (corpus_file, "perfume_ofxBvh_perfume.bvh", 0),  # 40 fps dance
}
SINGLE = ["walkF", "turn_left", "run", "cmu", "lafan", "bandai", "pybvh", "perfume"]
PAIRS = [
    ("walkF", "walkF_turned"),  # averaging world positions slid (0.3 m/s), slerping near-opposite hips flipped (38 m/s)
    ("walkF", "turn_left"),  # the issue's case: 60 and 100 fps, one walking straight, one turning
    ("turn_left", "turn_right"),
    ("turn_right", "walkF"),
    ("walkF", "run"),
    ("cmu", "cmu_05"),
    ("lafan", "lafan_later"),
]


@cache
def clip(name: str) -> kinema.Motion:
    """A SECONDS-long slice of a source clip (motions are read-only: tests cannot share edits)."""
    find, file, first = SOURCES[name]
    m = kinema.read_bvh(find(file))
    m = m[first : first + int(round(SECONDS * m.fps)) + 1]
    return editing.rotate(editing.translate(m, [1.0, 0.0, 0.5]), 170.0) if name == "walkF_turned" else m


@cache
def _peaks(name: str) -> tuple[float, float, float]:
    """The clip's peak body, joint and body-on-the-ground speeds (m/s)."""
    m = clip(name)
    metres = metres_per_unit(m)
    return (*peak_speeds(m, metres), peak_speeds(m, metres, ground_only=True)[0])


def assert_within(out: kinema.Motion, metres: float, root: float, joints: float, slack: float) -> None:
    got_root, got_joints = peak_speeds(out, metres)
    assert got_root <= root * slack + 1e-9, f"body {got_root:.3f} m/s, implied at most {root:.3f} (x{slack})"
    assert got_joints <= joints * slack + 1e-9, f"joints {got_joints:.3f} m/s, implied at most {joints:.3f} (x{slack})"


def _single_ops(m: kinema.Motion, root: float, joints: float, on_ground: float) -> dict:
    """Each edit of one clip: (output, implied body bound, implied joint bound, slack)."""
    end = (m.num_frames - 1) * m.frame_time
    keys = np.array([(0.0, 0.0), (0.3 * end, 0.5 * end), (end, 0.8 * end)])  # slow, then fast
    key_slope = np.diff(time_map_from_keys(keys, m.fps)).max() * m.fps
    ramp = np.linspace(0.5, 2.0, m.num_frames)
    u = up_vector(m)
    h = float(np.ptp(m[0].world().positions[0] @ u))
    return {
        "slice_frames": lambda: (editing.slice_frames(m, 5, None, 3), root, joints, EXACT),
        "slice_time": lambda: (editing.slice_time(m, 0.25, 1.5), root, joints, EXACT),
        "resample_down": lambda: (editing.resample(m, 0.45 * m.fps), root, joints, SAMPLED),
        "resample_up_cubic": lambda: (editing.resample(m, 2.5 * m.fps, translation="cubic"), root, joints, SAMPLED),
        "time_warp_speed": lambda: (editing.time_warp(m, speed=1.7), 1.7 * root, 1.7 * joints, SAMPLED),
        "time_warp_ramp": lambda: (editing.time_warp(m, speed=ramp), 2.0 * root, 2.0 * joints, SAMPLED),
        "time_warp_keys": lambda: (editing.time_warp(m, keys=keys), key_slope * root, key_slope * joints, SAMPLED),
        # exact for a symmetric rig; a rig whose left and right bones differ a little changes a little
        "mirror": lambda: (editing.mirror(m), root, joints, 1.02),
        "translate_rotate": lambda: (
            editing.rotate(editing.translate(m, 0.5 * h * (1 - u)), 70.0),
            root,
            joints,
            EXACT,
        ),
        "scale": lambda: (editing.scale(m, 2.0), 2.0 * root, 2.0 * joints, EXACT),
        # the travel on the ground grows by half: every joint gains at most half the body's ground speed
        "scale_trajectory": lambda: (
            editing.scale(m, 1.5, trajectory_only=True),
            1.5 * root,
            joints + 0.5 * on_ground,
            EXACT,
        ),
        "in_place": lambda: (editing.in_place(m), root, joints + on_ground, EXACT),
    }


SINGLE_OPS = [
    "slice_frames",
    "slice_time",
    "resample_down",
    "resample_up_cubic",
    "time_warp_speed",
    "time_warp_ramp",
    "time_warp_keys",
    "mirror",
    "translate_rotate",
    "scale",
    "scale_trajectory",
    "in_place",
]


@pytest.mark.parametrize("op", SINGLE_OPS)
@pytest.mark.parametrize("name", SINGLE)
def test_one_clip_edits_keep_to_their_speed(name, op):
    m = clip(name)
    root, joints, on_ground = _peaks(name)
    out, root_bound, joint_bound, slack = _single_ops(m, root, joints, on_ground)[op]()
    assert_within(out, metres_per_unit(m), root_bound, joint_bound, slack)


WENDLAND_SLOPE = 2.11  # the largest |d/ds| of the Wendland C2 kernel (1 - s)^4 (4 s + 1), at s = 1/4


@pytest.mark.parametrize("name", SINGLE)
def test_motion_warp_adds_only_its_displacement_speed(name):
    """A rotation key of angle theta, spread over ``radius`` seconds, turns the joint's subtree at most
    ``2.11 theta / radius`` faster: its joints gain at most that times their distance from the joint."""
    m = clip(name)
    root, joints, _ = _peaks(name)
    skel = m.skeleton
    body = body_joint(m)
    below = {c: [k for k in range(skel.num_joints) if _is_below(skel.parents, k, c)] for c in range(skel.num_joints)}
    j = max(np.flatnonzero(skel.parents == body), key=lambda c: len(below[c]))  # the spine, say
    pos = m.world().positions
    reach = float(np.linalg.norm(pos[:, below[j]] - pos[:, j : j + 1], axis=-1).max())
    theta, radius, frame = 0.4, 0.5, m.num_frames // 2
    q = m.local_quaternions()[frame, j]
    turned = quat_mul(q, quat_from_axis_angle(np.array([theta, 0.0, 0.0])))
    out = editing.motion_warp(m, [editing.Key.local(frame, j, rotation=turned)], radius=radius)
    metres = metres_per_unit(m)
    extra = WENDLAND_SLOPE * theta / radius * reach * metres
    assert_within(out, metres, root, joints + extra, SAMPLED)


def _is_below(parents: np.ndarray, k: int, j: int) -> bool:
    while parents[k] >= 0:
        k = int(parents[k])
        if k == j:
            return True
    return False


def _limit(a: str, b: str) -> float:
    """The slope limit the clips are aligned with: the default, or 3 where their lengths differ more (a walk onto
    a run cycle), which the default refuses."""
    span_a, span_b = ((clip(n).num_frames - 1) * clip(n).frame_time for n in (a, b))
    return SLOPE_LIMIT if 1 / SLOPE_LIMIT <= span_b / span_a <= SLOPE_LIMIT else 3.0


@cache
def _aligned(a: str, b: str) -> editing.Alignment:
    return editing.dtw_align(clip(a), clip(b), slope_limit=_limit(a, b))


@pytest.mark.parametrize("a,b", PAIRS)
def test_dtw_alignment_is_smooth_and_keeps_to_its_slope(a, b):
    """The issue's case: align jumped wherever the DTW path moved several frames of b at once (70 m/s), then
    fast-forwarded at the old slope limit of 3 (4.0 m/s at the body from a 1.4 m/s walk)."""
    ma, mb = clip(a), clip(b)
    result = _aligned(a, b)
    limit = _limit(a, b)
    slope = np.diff(result.source_times) / ma.frame_time
    assert slope.min() > 0  # strictly increasing
    assert 1 / limit - 1e-9 <= slope.min() and slope.max() <= limit + 1e-9
    assert result.slopes == pytest.approx((slope.min(), slope.max()), rel=1e-12)
    assert result.source_times[0] == 0.0
    assert result.source_times[-1] == pytest.approx((mb.num_frames - 1) * mb.frame_time, abs=1e-9)
    # the path runs from first frames to last, in seconds too
    np.testing.assert_array_equal(result.path_times[0], [0.0, 0.0])
    np.testing.assert_allclose(result.path_times[-1], [ma.times[-1], mb.times[-1]], atol=1e-9)
    assert np.all(np.diff(result.path_times, axis=0) >= 0)
    # smooth: the slope is a quadratic B-spline, knots KNOT_SPACING apart or more, coefficients within the
    # bounds, so it changes by at most 2 (limit - 1/limit) / KNOT_SPACING per second (a staircase jumps by ~1 / frame)
    assert np.abs(np.diff(slope)).max() <= 2 * (limit - 1 / limit) / KNOT_SPACING * ma.frame_time + 1e-9
    root, joints, _ = _peaks(b)
    assert_within(result.aligned, metres_per_unit(ma), limit * root, limit * joints, SAMPLED)


def _slope(a: str, b: str, align: str) -> float:
    """The largest speed-up of clip ``b`` in a blend onto ``a``'s timeline."""
    ma, mb = clip(a), clip(b)
    if align == "none":
        return 1.0
    if align == "duration":
        return (mb.num_frames - 1) * mb.frame_time / ((ma.num_frames - 1) * ma.frame_time)
    return _limit(a, b)


@pytest.mark.parametrize(
    "align,align_root,method",
    [
        ("none", False, "slerp"),
        ("none", True, "average"),
        ("duration", False, "slerp"),
        ("duration", True, "slerp"),
        ("dtw", False, "slerp"),
        ("dtw", True, "slerp"),
        ("dtw", False, "average"),
    ],
)
@pytest.mark.parametrize("a,b", PAIRS)
def test_blend_moves_no_faster_than_its_aligned_inputs(a, b, align, align_root, method):
    """Blends of walks in other directions slid (averaged positions) and flipped (averaged headings);
    with DTW they jumped as the warp did (34 to 60 m/s on the mocap-db walks)."""
    out = editing.blend(
        [clip(a), clip(b)], [0.5, 0.5], align=align, align_root=align_root, method=method, slope_limit=_limit(a, b)
    )
    (ra, ja, _), (rb, jb, _) = _peaks(a), _peaks(b)
    s = _slope(a, b, align)
    assert_within(out, metres_per_unit(clip(a)), max(ra, s * rb), max(ja, s * jb), SAMPLED)


def _body_frame_positions(m: kinema.Motion) -> np.ndarray:
    """Joint positions ``(F, J, 3)`` relative to the body's ground point, turned to heading 0."""
    u = up_vector(m)
    _, body = body_transform(m, m.local_quaternions(), m.local_translations())
    pos = m.world().positions
    h = hip_heading(pos, *thighs(m), up_axis=int(np.argmax(np.abs(u))))
    return turn_about(pos - ground_of(body, u)[:, None], -h, u)


def _fade_speed(a: kinema.Motion, b: kinema.Motion, frames: int) -> float:
    """How fast a cross-fade of ``frames`` frames alone moves a joint: the weight's largest rate
    (smoothstep: 1.5 per window) times the largest distance between the two postures (in units/s)."""
    pa, pb = _body_frame_positions(a)[-frames:], _body_frame_positions(b)[:frames]
    gap = float(np.linalg.norm(pa - pb, axis=-1).max())
    return 1.5 / (frames + 1) / a.frame_time * gap


@pytest.mark.parametrize("frames", [10, 30])
@pytest.mark.parametrize("a,b", [p for p in PAIRS if p != ("walkF", "turn_left")])  # one frame rate
def test_transition_moves_no_faster_than_its_clips_and_the_fade(a, b, frames):
    ma, mb = clip(a), clip(b)
    frames = min(frames, mb.num_frames)
    metres = metres_per_unit(ma)
    (ra, ja, _), (rb, jb, _) = _peaks(a), _peaks(b)
    fade = _fade_speed(ma, mb, frames) * metres
    for out in (editing.transition(ma, mb, frames), editing.concatenate([ma, mb], blend=frames)):
        assert_within(out, metres, max(ra, rb) + fade, max(ja, jb) + fade, SAMPLED)


@pytest.mark.parametrize("a,b", PAIRS)
def test_a_cut_steps_as_the_first_clip_last_stepped(a, b):
    """Without a blend window the postures cut, but the body's travel on the ground at the seam is
    one step of the first clip's own: it moves on the ground no faster than the clips do."""
    ma, mb = clip(a), clip(b)
    metres = metres_per_unit(ma)
    bound = max(_peaks(a)[2], _peaks(b)[2]) if ma.frame_time == mb.frame_time else None
    for out in (editing.transition(ma, mb, 0), editing.concatenate([ma, mb])):
        on_ground = peak_speeds(out, metres, ground_only=True)[0]
        if bound is None:  # b resampled onto a's rate first: sampling slack
            bound_here = max(_peaks(a)[2], _peaks(b)[2]) * SAMPLED
        else:
            bound_here = bound * EXACT
        assert on_ground <= bound_here + 1e-9


def _read_back_peaks(path) -> tuple[float, float]:
    """Peak speeds (m/s) of a GAMES-105 file (metres; its root joint is the pelvis) read back from disk, by numpy
    finite differences of the joint positions: the root's, and any joint's."""
    m = kinema.read_bvh(path)
    speed = np.linalg.norm(np.diff(m.world().positions, axis=0), axis=-1) / m.frame_time
    return float(speed[:, 0].max()), float(speed.max())


@pytest.mark.parametrize("limit", [None, "1.5", "3"])
@pytest.mark.parametrize(
    "args",
    [
        ["align"],
        ["blend", "--align", "dtw"],
        ["blend", "--align", "dtw", "--align-root"],
    ],
    ids=["align", "blend-dtw", "blend-dtw-align-root"],
)
def test_the_issue_commands_on_whole_mocap_db_walks(tmp_path, capsys, args, limit):
    """``kinema edit align|blend games105_walkF.bvh games105_walk_and_turn_left.bvh``: the re-timed clip reached
    70 m/s at the body and 79 m/s at a joint, the blends 35 and 42, before the warp was smoothed; then 4.0 and
    13.7 m/s (align) and 2.6 and 8.8 (blend) at the old slope limit of 3 (inputs: 1.5 and 1.4, 3.9 and 4.6). Now
    the speeds stay within the inputs' times the slope limit (slerp's arcs aside)."""
    from kinema.cli import main

    files = [mocap_file("games105_walkF.bvh"), mocap_file("games105_walk_and_turn_left.bvh")]
    out, warp = tmp_path / "out.bvh", tmp_path / "warp.csv"
    extra = ["--warp", str(warp)] if args[0] == "align" else []
    options = [] if limit is None else ["--slope-limit", limit]
    assert main(["edit", args[0], *map(str, files), *args[1:], *options, *extra, "-o", str(out)]) == 0
    bound = 2.0 if limit is None else float(limit)
    (ra, ja), (rb, jb), (root, joints) = (_read_back_peaks(p) for p in (*files, out))
    if args[0] == "align":
        ra = ja = 0.0  # the aligned clip is b alone
    assert root <= max(ra, bound * rb) * SAMPLED, (root, ra, rb)
    assert joints <= max(ja, bound * jb) * SAMPLED, (joints, ja, jb)
    if args[0] == "align":  # the slopes reported are the warp's, as written
        table = np.loadtxt(warp, delimiter=",", skiprows=1)
        slope = np.diff(table[:, 1]) / np.diff(table[:, 0])
        assert 1 / bound - 1e-9 <= slope.min() and slope.max() <= bound + 1e-9
        line = capsys.readouterr().err.strip().splitlines()[-1]
        assert line.endswith(f", warp slope {slope.min():.3g} to {slope.max():.3g}, limit {bound:g})"), line
