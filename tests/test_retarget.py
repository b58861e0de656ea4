"""Retargeting (issue 15) judged from outside: pairs of corpus files from different tools, run through
``kinema retarget``, the result read back by the test's own BVH reader and forward kinematics
(:mod:`tests._retarget_judge`), the source's positions from Blender's oracle. Roles are named by
hand per file (``BODIES``), so neither kinema's role finder nor its FK nor its quality report is
the judge.

The figures, per pair (the issue's "How it will be judged"):

- ``limbs``: each side's upper arm, forearm, thigh and shin point as the source's (after the
  smallest rotation between the up axes): median <= 5 deg, p95 <= 15 deg, at the oracle's frames;
- ``path``: the hips' horizontal path is the source's times the leg-length ratio, within 10%;
- ``drift``: ankles and toes planted in the source (within 3 cm of their floor level, slower than
  0.3 m/s) move at most 1 cm (p90) in the result while the source's contact lasts;
- ``height``: during the source's contacts the lowest foot point is as high above the target's
  floor as the source's is above its own, within 2 cm (p90);
- ``hierarchy``: OUT.bvh's HIERARCHY lines are the target file's, token for token;
- ``frames``: OUT.bvh has the source's frame count and Frame Time;
- ``turns``: no limb flips: between two frames, each side's shoulder, elbow, hip and knee joint turns
  in the world (the angle of its rotation, twist included, which bone directions do not show) at
  most 20 deg more than the source's joint of that role ever does.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from kinema import cli

from . import _retarget_judge as judge
from .conftest import corpus_file, oracle_path

# (source, target, frames of the source used (None: all)): the schemes, units, up axes and rest poses
PAIRS = {
    "games105-mixamo": ("games105_walk_forward.bvh", "mixamo_Joe_Walk-In-Circle.bvh", None),  # m -> cm
    "xia-makehuman": ("xia_angry_13_000.bvh", "makehuman_tpose.bvh", None),  # CMU units -> dm, Y->Z up, T->A
    "pybvh-lafan1": ("pybvh_bvh_test1.bvh", "lafan1_bvhtools_test.bvh", None),  # Z->Y up, inches -> cm
    "bandai-mocopi": ("bandai2_walk_elderly_004.bvh", "mocopi_MCPM_20230806_154241.BVH", 300),  # positions everywhere
    "perfume-noitom": ("perfume_A_test.bvh", "noitom_PNS.bvh", 300),  # a target with no frames
    "cmu-video2bvh": ("cmu_05_02.bvh", "video2bvh_cxk.bvh", 300),  # CMU units -> mm, Y->Z up
    "hyu-ipi": ("hyu_cse4020_sample-walk.bvh", "ipi_default_ipi_rig.bvh", None),  # m -> cm
    "opencollar-games105": ("opencollar_walk-run.bvh", "games105_walk60.bvh", None),  # inches -> m
    # pairs that failed once: HYU's level feet 3-4 cm above its floor (height 3.37 cm), CMU's dancer on one
    # tiptoe, the other foot lifted (height 2.82 cm), Perfume's foot rising within its contact (drift 1.84 cm)
    "hyu-mixamo": ("hyu_cse4020_sample-walk.bvh", "mixamo_Joe_Walk-In-Circle.bvh", None),
    "cmu-lafan1": ("cmu_05_02.bvh", "lafan1_bvhtools_test.bvh", 300),
    "perfume-lafan1": ("perfume_A_test.bvh", "lafan1_bvhtools_test.bvh", 300),
}
FIGURES = ("hierarchy", "frames", "limbs", "path", "drift", "height", "turns")

# checks that fail on the current code: (pair, figure) -> what was measured (each a strict xfail). None now:
# games105-mixamo (drift 4.64 cm, height 2.26 cm) and perfume-noitom (drift 1.58 cm) pass since a foot is
# held for the whole of its contact, heel strike and heel rise within it included, a long toe bone no
# longer digs in at toe-off (lifting the figure, and its planted foot, with it) and a target foot with no
# toe joint has its toes' End Site held; their sources drift 3.76 and 2.80 cm by this measure themselves.
KNOWN_FAILURES: dict[tuple[str, str], str] = {}


def _clip(path: Path, frames: int | None, folder: Path) -> Path:
    """The file, or its first ``frames`` frames written by cutting its text (no kinema involved)."""
    if frames is None:
        return path
    text = path.read_bytes().decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    head, motion = text.split("\nMOTION\n", 1)
    lines = [ln for ln in motion.split("\n") if ln.strip()]
    out = [ln for ln in lines[:2]]
    out[0] = f"Frames: {frames}"
    out += lines[2 : 2 + frames]
    clipped = folder / path.name
    clipped.write_text(head + "\nMOTION\n" + "\n".join(out) + "\n")
    return clipped


def source_positions(name: str, bvh: judge.Bvh, body: judge.Body) -> tuple[np.ndarray, np.ndarray]:
    """The source's joint and End Site positions in every frame: Blender's oracle where it has every frame,
    else the judge's FK, checked against the oracle on the frames it has."""
    oracle = np.load(oracle_path(corpus_file(name)))
    n = len(bvh.values)
    idx = oracle["frame_indices"]
    pos, _, ends = judge.fk(bvh, add=body.add)
    if len(idx) >= n and np.array_equal(idx[:n], np.arange(n)):
        pos, oracle_ends = oracle["positions"][:n].astype(np.float64), oracle["end_positions"][:n].astype(np.float64)
        # a zero-length End Site Blender altered (NaN) is at its joint
        ends = np.where(np.isnan(oracle_ends), pos[:, bvh.end_parents], oracle_ends)
        return pos, ends
    inside = idx[idx < n]
    size = np.ptp(oracle["positions"][0], axis=0).max()
    assert np.abs(pos[inside] - oracle["positions"][: len(inside)]).max() < 1e-4 * size, "the judge's FK is off"
    return pos, ends


def floor(low: np.ndarray, metres: float) -> float:
    """A file's floor from its frames' lowest foot points ``(F,)``: its ground plane (height 0) when its feet
    walk on it (the median lowest point within 5 cm of it), else where its feet are lowest (5th percentile)."""
    return 0.0 if abs(np.median(low)) * metres < 0.05 else float(np.percentile(low, 5))


@cache
def measure(pair: str, folder: str, *options: str) -> dict:
    """Run ``kinema retarget`` on the pair (with ``options``) and measure the result (once per pair)."""
    src_name, tgt_name, frames = PAIRS[pair]
    src_path = _clip(corpus_file(src_name), frames, Path(folder))
    tgt_path = corpus_file(tgt_name)
    out_path, report_path = Path(folder) / "out.bvh", Path(folder) / "report.json"
    rc = cli.main(
        ["retarget", str(src_path), "--to", str(tgt_path), "-o", str(out_path), "--report", str(report_path), *options]
    )
    assert rc == 0
    sb, tb = judge.BODIES[src_name], judge.BODIES[tgt_name]
    src, tgt, out = judge.read(src_path), judge.read(tgt_path), judge.read(out_path)
    s_pos, s_ends = source_positions(src_name, src, sb)
    t_pos, _, t_ends = judge.fk(tgt, add=tb.add)  # the target file's own frames (its rest pose without)
    r_pos, r_rot, r_ends = judge.fk(out)  # a file kinema writes is read as Blender reads it
    s_rot = judge.fk(src, add=sb.add)[1]
    conv = judge.convert(sb.up, tb.up)
    s_up, t_up = judge.UP[sb.up], judge.UP[tb.up]
    m = {"src": src, "tgt": tgt, "out": out, "report": json.loads(report_path.read_text())}

    # limbs, on the oracle's frames (all frames when it has them all)
    sd = judge.bone_directions(src, sb, s_pos)
    rd = judge.bone_directions(out, tb, r_pos)
    m["limbs"] = {}
    for limb in sd:
        a = judge.angles_deg(sd[limb] @ conv.T, rd[limb])
        m["limbs"][limb] = (float(np.median(a)), float(np.percentile(a, 95)))

    # the hips' path against the leg-length ratio (each in its own file units)
    k = judge.leg_length(tgt, tb, t_pos) / judge.leg_length(src, sb, s_pos)
    s_path = judge.horizontal_path(s_pos[:, src.index(sb.hips)], s_up)
    r_path = judge.horizontal_path(r_pos[:, out.index(tb.hips)], t_up)
    m["path"] = (s_path * sb.metres_per_unit, r_path / (s_path * k) if s_path > 0 else np.nan)

    # contacts of the source, the result's drift during them, the feet's height
    ms, mt = sb.metres_per_unit, tb.metres_per_unit
    drift, own, down = [], [], np.zeros(len(s_pos), bool)
    for side in ("left", "right"):
        s_ankle, r_ankle = s_pos[:, src.index(sb.joint(side, "foot"))], r_pos[:, out.index(tb.joint(side, "foot"))]
        s_toe, r_toe = judge.toe_point(src, sb, side, s_pos, s_ends), judge.toe_point(out, tb, side, r_pos, r_ends)
        for s_pt, r_pt in ((s_ankle, r_ankle), (s_toe, r_toe)):
            planted = judge.contacts(s_pt, s_up, ms, src.frame_time)
            down |= planted
            for a, b in judge.runs(planted):
                drift.extend(np.linalg.norm(r_pt[a:b] - r_pt[a], axis=-1) * mt)
                own.extend(np.linalg.norm(s_pt[a:b] - s_pt[a], axis=-1) * ms)
    m["contact_frames"] = int(down.sum())
    m["drift"] = float(np.percentile(drift, 90)) if drift else None
    m["source_drift"] = float(np.percentile(own, 90)) if own else None
    s_low = judge.lowest(src, sb, s_pos, s_ends, s_up)
    r_low = judge.lowest(out, tb, r_pos, r_ends, t_up)
    # the target's floor: where its own frames stand; 0 for a skeleton or a single pose (no floor in it)
    t_floor = floor(judge.lowest(tgt, tb, t_pos, t_ends, t_up), mt) if len(tgt.values) > 1 else 0.0
    s_floor = floor(s_low, ms)
    off = (r_low[down] - t_floor) * mt - (s_low[down] - s_floor) * ms
    m["height"] = (float(np.median(off)), float(np.percentile(np.abs(off), 90))) if down.any() else None

    # the largest turn of each limb joint between two frames, the result's and the source's
    m["turns"] = {}
    for side in ("left", "right"):
        for role in judge.LIMBS:
            s_step = judge.turn_steps_deg(s_rot[:, src.index(sb.joint(side, role))])
            r_step = judge.turn_steps_deg(r_rot[:, out.index(tb.joint(side, role))])
            if len(r_step):
                frame = int(np.argmax(r_step))
                m["turns"][f"{side}_{role}"] = (float(r_step[frame]), float(s_step.max()), frame)
    return m


def _params():
    for pair in PAIRS:
        for figure in FIGURES:
            reason = KNOWN_FAILURES.get((pair, figure))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            yield pytest.param(pair, figure, marks=marks, id=f"{pair}-{figure}")


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    return {pair: str(tmp_path_factory.mktemp(pair)) for pair in PAIRS}


@pytest.mark.parametrize(("pair", "figure"), list(_params()))
def test_corpus_pair(pair, figure, folders):
    m = measure(pair, folders[pair])
    src, tgt, out = m["src"], m["tgt"], m["out"]
    if figure == "hierarchy":
        assert judge.same_hierarchy(out.hierarchy, tgt.hierarchy) is None
    elif figure == "frames":
        assert out.frames == src.frames == len(out.values) == len(src.values)
        assert out.frame_time == pytest.approx(src.frame_time, rel=1e-9, abs=0)
    elif figure == "limbs":
        worst = {k: v for k, v in m["limbs"].items() if v[0] > 5 or v[1] > 15}
        assert not worst, f"limbs off the source's (median, p95 deg): {worst}"
    elif figure == "path":
        metres, ratio = m["path"]
        if metres < 0.3:
            pytest.skip(f"the source's hips travel {metres:.2f} m: too little to judge a path")
        assert abs(ratio - 1) <= 0.10, f"hips' path / (source's x leg ratio) = {ratio:.3f}"
    elif figure == "drift":
        if m["drift"] is None:
            pytest.skip("no planted foot in the source")
        assert m["drift"] <= 0.01, (
            f"planted feet drift {m['drift'] * 100:.2f} cm (p90) over {m['contact_frames']} frames "
            f"(the source's own: {m['source_drift'] * 100:.2f} cm)"
        )
    elif figure == "turns":
        flips = {k: v for k, v in m["turns"].items() if v[0] > v[1] + 20}
        assert not flips, f"limb joints turning at once (deg between frames, the source's most, at frame): {flips}"
    elif figure == "height":
        if m["height"] is None:
            pytest.skip("no planted foot in the source")
        median, p90 = m["height"]
        assert p90 <= 0.02, (
            f"feet off the source's height above its floor: median {median * 100:+.2f} cm, |p90| {p90 * 100:.2f} cm"
        )


def test_feet_roll_where_the_source_rolls(folders):
    """Held feet still roll: where the source's heel rises while its toe is planted (toe-off), the result's
    does too, and where its toe comes down onto a planted heel (heel strike, from 0.2 s before the heel's
    contact; one struck before the clip starts is left out), the result's toe comes down too; each by at
    least half the source's (a foot held flat through the source's contacts fails)."""
    pair = "games105-mixamo"  # a walk: heel strikes and toe-offs
    m = measure(pair, folders[pair])
    src_name, tgt_name, _ = PAIRS[pair]
    sb, tb = judge.BODIES[src_name], judge.BODIES[tgt_name]
    src, out = m["src"], m["out"]
    s_pos, s_ends = source_positions(src_name, src, sb)
    r_pos, _, r_ends = judge.fk(out)
    s_up, t_up = judge.UP[sb.up], judge.UP[tb.up]
    ms, mt = sb.metres_per_unit, tb.metres_per_unit
    before = int(round(0.2 / src.frame_time))
    rolls = []
    for side in ("left", "right"):
        s_ankle, r_ankle = s_pos[:, src.index(sb.joint(side, "foot"))], r_pos[:, out.index(tb.joint(side, "foot"))]
        s_toe, r_toe = judge.toe_point(src, sb, side, s_pos, s_ends), judge.toe_point(out, tb, side, r_pos, r_ends)
        s_ha, r_ha, s_ht, r_ht = s_ankle @ s_up * ms, r_ankle @ t_up * mt, s_toe @ s_up * ms, r_toe @ t_up * mt
        for a, b in judge.runs(judge.contacts(s_toe, s_up, ms, src.frame_time)):  # toe-off
            rolls.append((f"{side} heel rises, frames {a}-{b}", s_ha[a:b].max() - s_ha[a], r_ha[a:b].max() - r_ha[a]))
        for a, b in judge.runs(judge.contacts(s_ankle, s_up, ms, src.frame_time)):  # heel strike
            if a < before:
                continue  # struck before the clip starts
            k = a - before
            fall = (s_ht[k] - s_ht[k:b].min(), r_ht[k] - r_ht[k:b].min())
            rolls.append((f"{side} toe comes down, frames {k}-{b}", *fall))
    rolled = [r for r in rolls if r[1] > 0.02]
    assert len(rolled) >= 3, rolls  # two toe-offs and a heel strike in the clip
    flat = [(what, round(s * 100, 1), round(r * 100, 1)) for what, s, r in rolled if r < 0.5 * s]
    assert not flat, f"the result's foot does not roll as the source's (cm, source and result): {flat}"


def test_the_pairs_cover_the_schemes_units_axes_and_poses():
    """The pairs above: at least 8 naming schemes, both up axes, cm, m and inch-like units."""
    files = {f for s, t, _ in PAIRS.values() for f in (s, t)}
    schemes = {f.split("_")[0].split("-")[0].rstrip("0123456789") for f in files}
    assert len(schemes) >= 8, schemes
    bodies = [judge.BODIES[f] for f in files]
    assert {b.up for b in bodies} == {"y", "z"}
    assert {0.01, 1.0, 0.0254, judge.CMU_UNIT} <= {b.metres_per_unit for b in bodies}
    assert any(judge.convert(judge.BODIES[s].up, judge.BODIES[t].up)[1, 1] == 0 for s, t, _ in PAIRS.values())
