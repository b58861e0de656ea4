"""``kinema edit ...`` through ``kinema.cli.main``: outputs are BVH files that say what the library says."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import kinema
from kinema import editing
from kinema.cli import build_parser, main

from ._editing_support import assert_same_motion, assert_written_cleanly, clip, height
from .conftest import corpus_file

# Corpus file names; ``cli_args`` turns them into paths when a test runs (never at import).
WALK = "cmu_12_01.bvh"
WALK60 = "games105_walk60.bvh"
RUN60 = "games105_run_forward.bvh"  # the same rig as WALK60, joints in another order
WALK2 = "cmu_05_02.bvh"  # another CMU subject: same joints, other OFFSETs


def cli_args(*args: str) -> list[str]:
    """Command-line arguments with each bare corpus file name (``NAME.bvh``, no folder) replaced by its path."""
    return [str(corpus_file(a)) if a.lower().endswith(".bvh") and Path(a).name == a else a for a in args]


def run(tmp_path, *args):
    out = tmp_path / "out.bvh"
    assert main(["edit", *cli_args(*args), "-o", str(out)]) == 0
    m = kinema.read_bvh(out)
    assert_written_cleanly(m)
    return m


OPERATIONS = [
    "slice",
    "concat",
    "resample",
    "timewarp",
    "align",
    "blend",
    "transition",
    "warp",
    "mirror",
    "translate",
    "rotate",
    "scale",
    "inplace",
    "footlock",
]


@pytest.mark.parametrize("op", OPERATIONS)
def test_help_shows_an_example(op, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["edit", op, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert re.search(r"^examples?:\n  kinema edit " + op, text, re.M), text


def test_every_operation_is_a_subcommand():
    edit = build_parser()._subparsers._group_actions[0].choices["edit"]
    assert set(edit._subparsers._group_actions[0].choices) == set(OPERATIONS)


def test_slice(tmp_path):
    m = run(tmp_path, "slice", WALK, "--start", "100", "--stop", "250")
    np.testing.assert_array_equal(m.values, clip("cmu_12_01.bvh").values[100:250])
    m = run(tmp_path, "slice", WALK, "--start-time", "1", "--stop-time", "2")
    assert m.num_frames == pytest.approx(120, abs=1)


def test_resample_and_timewarp(tmp_path):
    m = run(tmp_path, "resample", WALK, "--fps", "30")
    assert m.fps == pytest.approx(30) and m.num_frames == 131
    assert_same_motion(m, editing.resample(clip("cmu_12_01.bvh"), 30), tol=1e-9)
    slow = run(tmp_path, "timewarp", WALK, "--speed", "0.5")
    assert slow.num_frames == pytest.approx(2 * 524, abs=2)
    keyed = run(tmp_path, "timewarp", WALK, "--keys", "0,0;1,2;4,3", "--fps", "60")
    assert keyed.fps == pytest.approx(60) and keyed.num_frames == 181


def test_concat_blend_transition(tmp_path):
    a, b = clip("games105_walk60.bvh"), clip("cmu_05_02.bvh")
    m = run(tmp_path, "concat", WALK, WALK2, WALK, "--blend", "10")
    assert m.num_frames == 2 * 524 + b.num_frames - 20
    m = run(tmp_path, "concat", WALK60, RUN60)
    assert m.num_frames == a.num_frames + 45
    m = run(tmp_path, "transition", WALK, WALK2, "--frames", "15")
    assert m.num_frames == 524 + b.num_frames - 15
    m = run(tmp_path, "blend", WALK60, WALK60, "--weights", "0.3,0.7", "--align", "dtw")
    assert_same_motion(m, a, tol=1e-9)
    moved = tmp_path / "moved.bvh"
    kinema.write_bvh(editing.rotate(editing.translate(a, [3.0, 0.0, 1.0]), 40), moved)
    m = run(tmp_path, "blend", WALK60, str(moved), "--align-root")
    assert_same_motion(m, a, tol=1e-9)  # the same walk, once brought back to where the first starts


def test_align_writes_the_warp(tmp_path):
    fast = tmp_path / "fast.bvh"
    kinema.write_bvh(editing.time_warp(clip("games105_walk60.bvh"), speed=1.25), fast)
    warp = tmp_path / "warp.csv"
    m = run(tmp_path, "align", WALK60, str(fast), "--warp", str(warp))
    assert m.num_frames == clip("games105_walk60.bvh").num_frames
    table = np.loadtxt(warp, delimiter=",", skiprows=1)
    inner = table[20:-20]
    np.testing.assert_allclose(inner[:, 1], inner[:, 0] / 1.25, atol=2 / 60)


def test_warp(tmp_path):
    walk = clip("cmu_12_01.bvh")
    m = run(tmp_path, "warp", WALK, "--move", "120:LeftHand:0,5,0", "--pose", "300=250", "--radius", "0.3")
    j = walk.skeleton.index("LeftHand")
    want = walk.world().positions[120, j] + [0, 5, 0]
    assert np.abs(m.world().positions[120, j] - want).max() < 1e-6 * height(walk)
    assert np.abs(m.world().positions[300] - walk.world().positions[250]).max() < 1e-6 * height(walk)
    m = run(tmp_path, "warp", WALK, "--angles", "200:LeftLeg:0,0,80")
    np.testing.assert_allclose(
        m.local_rotations()[200, walk.skeleton.index("LeftLeg")],
        kinema.rotations.matrix_from_euler([0, 0, 80], "ZYX", degrees=True),
        atol=1e-9,
    )


def test_mirror_and_root_edits(tmp_path):
    walk = clip("cmu_12_01.bvh")
    assert_same_motion(run(tmp_path, "mirror", WALK), editing.mirror(walk))
    m = run(tmp_path, "mirror", WALK, "--normal", "Z", "--pair", "LeftArm,RightArm")
    assert_same_motion(m, editing.mirror(walk, normal="Z"))
    m = run(tmp_path, "translate", WALK, "--by", "1,0,-2")
    np.testing.assert_allclose(m.world().positions, walk.world().positions + [1, 0, -2], atol=1e-9)
    assert_same_motion(run(tmp_path, "rotate", WALK, "--degrees", "45"), editing.rotate(walk, 45))
    assert_same_motion(run(tmp_path, "scale", WALK, "--factor", "2.54"), editing.scale(walk, 2.54))
    assert_same_motion(run(tmp_path, "inplace", WALK), editing.in_place(walk))


@pytest.mark.parametrize(
    "args",
    [
        ["warp", WALK, "--move", "120:Nope:0,5,0"],
        ["warp", WALK],
        ["warp", WALK, "--pose", "9999=1"],
        ["warp", WALK, "--angles", "10:LeftLeg:1,2"],
        ["blend", WALK, WALK60],
        ["concat", WALK, "/no/such/file.bvh"],
        ["timewarp", WALK, "--keys", "0,0;2,1;1,2"],
        ["timewarp", WALK],
        ["slice", WALK, "--start", "3", "--start-time", "1"],
        ["mirror", WALK, "--pair", "LeftArm"],
        ["mirror", WALK, "--normal", "1,0"],
        ["transition", WALK, WALK, "--frames", "100000"],
        ["translate", "bvhio_test_bandai-rewritten.bvh", "--by", "1,0,0"],
        ["resample", "jalderson_kick_MALFORMED.bvh", "--fps", "30"],
        ["rotate", "noitom_PNS.bvh", "--degrees", "30"],  # Frames: 0
    ],
)
def test_errors_are_one_line_and_exit_2(tmp_path, capsys, args):
    out = tmp_path / "out.bvh"
    assert main(["edit", *cli_args(*args), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    "args,message",
    [
        (["translate", WALK, "--by", "1,2"], "argument --by: expected 3 comma-separated numbers, got '1,2'"),
        (["resample", WALK, "--fps", "-3"], "argument --fps: expected a positive number, got '-3'"),
        (["blend", WALK, WALK, "--weights", "a,b"], "argument --weights: expected comma-separated numbers, got 'a,b'"),
        (["timewarp", WALK, "--keys", "0,0;1"], "argument --keys: expected 2 comma-separated numbers, got '1'"),
        (
            ["transition", WALK, WALK, "--frames", "-1"],
            "argument --frames: expected a whole number of at least 0, got '-1'",
        ),
        (["align", WALK, WALK, "--slope-limit", "0"], "argument --slope-limit: expected a positive number, got '0'"),
    ],
)
def test_malformed_option_values_are_usage_errors(tmp_path, capsys, args, message):
    """Values the shared option parsers check end as argparse's usage errors: status 2, the error on the last line."""
    with pytest.raises(SystemExit) as exit_:
        main(["edit", *cli_args(*args), "-o", str(tmp_path / "out.bvh")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.splitlines()[-1] == f"kinema edit {args[0]}: error: {message}"
    assert "Traceback" not in err
