"""Keyframe files, ``kinema keyframes``, the wave example and ``kinema plot``."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kinema
from kinema.cli import main
from kinema.rotations import matrix_from_euler

from .conftest import corpus_file

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "wave.toml"
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")  # no silent overflow or 0/0


def keyframe_file(tmp_path: Path, body: str, name: str = "keys.toml") -> Path:
    """A keyframe file in ``tmp_path`` whose skeleton is the bundled sample, by a path relative to the file."""
    rel = os.path.relpath(kinema.sample_path(), tmp_path).replace("\\", "/")
    path = tmp_path / name
    path.write_text(f'skeleton = "{rel}"\n' + body)
    return path


KEYS = """
fps = 40
interpolation = "smooth"

[[keys]]
time = 0
root_translation = [0, 15, 0]
joints.RightArm = [60, 10, -5]
joints.Head = { angles = [10, 0, 5], order = "XYZ" }

[[keys]]
time = 0.5
ease = "in_out"
interpolation = "linear"
joints.RightArm = [-20, 30, 15]

[[keys]]
time = 1.25
root_translation = [2, 14, 1]
joints.RightArm = [170, -40, 20]
joints.Head = { angles = [-20, 15, 0], order = "XYZ" }
"""


def test_keyframes_command_writes_a_bvh_that_reads_back_through_the_keys(tmp_path: Path, capsys) -> None:
    path = keyframe_file(tmp_path, KEYS)
    out = tmp_path / "out.bvh"
    assert main(["keyframes", str(path), "-o", str(out)]) == 0
    assert "51 frames at 40 fps" in capsys.readouterr().err
    motion = kinema.read_bvh(out)
    skel = motion.skeleton
    assert motion.fps == pytest.approx(40) and motion.num_frames == 51
    rot = motion.local_rotations()
    arm, head = skel.index("RightArm"), skel.index("Head")
    for t, angles in ((0, [60, 10, -5]), (0.5, [-20, 30, 15]), (1.25, [170, -40, 20])):
        np.testing.assert_allclose(rot[round(t * 40), arm], matrix_from_euler(angles, "ZYX", degrees=True), atol=1e-9)
    for t, angles in ((0, [10, 0, 5]), (1.25, [-20, 15, 0])):
        np.testing.assert_allclose(rot[round(t * 40), head], matrix_from_euler(angles, "XYZ", degrees=True), atol=1e-9)
    np.testing.assert_allclose(motion.root_translations()[[0, 50]], [[0, 15, 0], [2, 14, 1]], atol=1e-9)
    # continuous Euler curves: no channel jumps more than the motion itself moves in a frame
    assert np.max(np.abs(np.diff(motion.values, axis=0))) < 15
    # the same as the Python API
    api = kinema.read_keyframes(path).bake()
    np.testing.assert_allclose(motion.values, api.values, atol=1e-9)
    again = tmp_path / "60.bvh"
    assert main(["keyframes", str(path), "-o", str(again), "--fps", "60", "--end", "2"]) == 0
    assert kinema.read_bvh(again).num_frames == 121


def test_json_keyframe_file_is_the_same_as_toml(tmp_path: Path) -> None:
    tomllib = pytest.importorskip("tomllib" if sys.version_info >= (3, 11) else "tomli")
    toml_path = keyframe_file(tmp_path, KEYS)
    table = tomllib.loads(toml_path.read_text())
    json_path = tmp_path / "keys.json"
    json_path.write_text(json.dumps(table, indent=1))
    a = kinema.read_keyframes(toml_path).bake()
    b = kinema.read_keyframes(json_path).bake()
    np.testing.assert_array_equal(a.values, b.values)


def test_base_frame_holds_a_posture_of_the_skeleton_file(tmp_path: Path) -> None:
    path = keyframe_file(
        tmp_path,
        "base = 200\n[[keys]]\ntime = 0\njoints.Head = [0, 0, 30]\n[[keys]]\ntime = 1\njoints.Head = [0, 0, -30]\n",
    )
    baked = kinema.read_keyframes(path).bake(10)
    sample = kinema.read_bvh(kinema.sample_path())
    head = sample.skeleton.index("Head")
    keep = [j for j in range(sample.skeleton.num_joints) if j != head]
    np.testing.assert_allclose(
        baked.local_rotations()[:, keep],
        np.broadcast_to(sample.local_rotations()[200, keep], (11, len(keep), 3, 3)),
        atol=1e-9,
    )
    np.testing.assert_allclose(baked.root_translations()[5], sample.root_translations()[200])


def test_keyframes_on_a_corpus_skeleton(tmp_path: Path) -> None:
    bvh = corpus_file("pybvh_bvh_test1.bvh")  # mixed rotation orders per joint
    skel = kinema.read_bvh(bvh).skeleton
    joint = next(n for n, o in zip(skel.names, skel.rotation_orders, strict=True) if o == "XZY")
    rel = os.path.relpath(bvh, tmp_path).replace("\\", "/")
    path = tmp_path / "k.toml"
    path.write_text(
        f'skeleton = "{rel}"\n[[keys]]\ntime = 0\njoints.{joint} = [0, 0, 0]\n'
        f"[[keys]]\ntime = 1\njoints.{joint} = [30, 60, -10]\n"
    )
    out = tmp_path / "k.bvh"
    assert main(["keyframes", str(path), "-o", str(out)]) == 0
    m = kinema.read_bvh(out)
    np.testing.assert_allclose(m.euler(joint)[-1], [30, 60, -10], atol=1e-9)  # angles in the joint's own order
    np.testing.assert_allclose(m.euler(joint)[15], [15, 30, -5], atol=5)


BAD = [
    (
        "joints.RightFoream = [0, 0, 0]",
        r"keys\[1\] \(time 0\.5\): no joint named 'RightFoream'.*did you mean "
        r"'RightForeArm'",
    ),
    (
        "joints.Head = [0, 0]",
        r"keys\[1\] \(time 0\.5\): joint 'Head': expected 3 angles in degrees \(Z Y X\), got \[0, 0\]",
    ),
    ('joints.Head = "up"', r"joint 'Head': expected 3 angles"),
    ('joints.Head = { angles = [1, 2], order = "XQ" }', r"'order' must be 1 to 3 of the letters X, Y, Z"),
    (
        'interpolation = "cubic"\njoints.Head = [0, 0, 0]',
        r"keys\[1\] \(time 0\.5\): 'interpolation' must be one of "
        r"step, linear, smooth, got 'cubic'",
    ),
    ('ease = "slow"\njoints.Head = [0, 0, 0]', r"'ease' must be one of none, in, out, in_out"),
    ("root_translation = [1, 2]", r"expected 'root_translation' = \[x, y, z\], got \[1, 2\]"),
    ("rotation = 3\njoints.Head = [0, 0, 0]", r"unknown field 'rotation'"),
    ("", r"keys\[1\] \(time 0\.5\): sets nothing"),
]


@pytest.mark.parametrize(("second_key", "message"), BAD)
def test_bad_keys_give_one_line_errors_and_exit_2(tmp_path: Path, capsys, second_key: str, message: str) -> None:
    path = keyframe_file(tmp_path, f"[[keys]]\ntime = 0\njoints.Head = [0, 0, 0]\n[[keys]]\ntime = 0.5\n{second_key}\n")
    assert main(["keyframes", str(path), "-o", str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{path}: "), err
    assert re.search(message, err), err
    assert not (tmp_path / "o.bvh").exists()


BAD_FILES = [
    ("[[keys]\ntime = 0", r"invalid TOML: .*line \d+"),
    ("fps = -2\n[[keys]]\ntime = 0\njoints.Head = [0, 0, 0]", r"'fps' must be a positive number, got -2"),
    ('base = "tpose"\n[[keys]]\ntime = 0\njoints.Head = [0, 0, 0]', r"'base' must be \"rest\" or a frame number"),
    ("frames = 3\n[[keys]]\ntime = 0\njoints.Head = [0, 0, 0]", r"unknown field 'frames'"),
    ("fps = 30", r"no keys: expected \[\[keys\]\] tables"),
    ("[[keys]]\njoints.Head = [0, 0, 0]", r"keys\[0\]: expected 'time' = seconds"),
    ("[[keys]]\ntime = -1\njoints.Head = [0, 0, 0]", r"keys\[0\]: expected 'time' = seconds \(a number >= 0\), got -1"),
    (
        "[[keys]]\ntime = 1\njoints.Head = [0, 0, 0]\n[[keys]]\ntime = 1.0\njoints.Head = [0, 0, 9]",
        r"keys\[1\] \(time 1\): joint 'Head' is keyed twice at 1 s \(also in keys\[0\]\)",
    ),
]


@pytest.mark.parametrize(("body", "message"), BAD_FILES)
def test_bad_files_give_one_line_errors_and_exit_2(tmp_path: Path, capsys, body: str, message: str) -> None:
    path = keyframe_file(tmp_path, body)
    assert main(["keyframes", str(path), "-o", str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{path}"), err
    assert re.search(message, err), err


def test_missing_skeleton_and_files(tmp_path: Path, capsys) -> None:
    path = tmp_path / "k.toml"
    path.write_text('skeleton = "nowhere.bvh"\n[[keys]]\ntime = 0\njoints.Head = [0, 0, 0]\n')
    assert main(["keyframes", str(path), "-o", str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: skeleton 'nowhere.bvh' not found (looked for {tmp_path / 'nowhere.bvh'})" in err
    path.write_text("[[keys]]\ntime = 0\njoints.Head = [0, 0, 0]\n")
    assert main(["keyframes", str(path), "-o", str(tmp_path / "o.bvh")]) == 2
    assert "expected 'skeleton' = the BVH file" in capsys.readouterr().err
    assert main(["keyframes", str(tmp_path / "none.toml"), "-o", str(tmp_path / "o.bvh")]) == 2
    assert "none.toml: cannot read" in capsys.readouterr().err
    bad_json = tmp_path / "k.json"
    bad_json.write_text('{"skeleton": "kinema:sample", "keys": [}')
    assert main(["keyframes", str(bad_json), "-o", str(tmp_path / "o.bvh")]) == 2
    assert f"{bad_json}:1:" in capsys.readouterr().err
    assert main(["keyframes", str(EXAMPLE), "-o", str(tmp_path / "o.npz")]) == 2
    assert "expected an output ending in .bvh" in capsys.readouterr().err
    assert main(["keyframes", str(EXAMPLE), "-o", str(tmp_path / "no" / "o.bvh")]) == 2
    assert "o.bvh: cannot write: No such file or directory" in capsys.readouterr().err


def test_help_shows_examples(capsys) -> None:
    for command in ("keyframes", "plot"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert f"example:\n  kinema {command} " in capsys.readouterr().out


# -- the example ---------------------------------------------------------------------------------------------------


def test_wave_example_waves_the_right_hand(tmp_path: Path) -> None:
    out = tmp_path / "wave.bvh"
    assert main(["keyframes", str(EXAMPLE), "-o", str(out)]) == 0
    motion = kinema.read_bvh(out)
    skel = motion.skeleton
    world = motion.world()
    hand = world.positions[:, skel.index("RightHand")]
    head = world.positions[:, skel.index("Head"), 1]
    hips = world.positions[:, 0, 1]
    t = motion.times
    # starts and ends with the hand down by the hips, and stands on the floor
    assert hand[0, 1] < hips[0] and hand[-1, 1] < hips[-1]
    toes = [list(skel.end_parents).index(skel.index(n)) for n in ("LeftToeBase", "RightToeBase")]
    feet = world.end_positions[:, toes]
    assert abs(feet[..., 1].min()) < 0.5
    # while waving the hand is up by the head and swings side to side at least twice each way
    waving = (t >= 0.8) & (t <= 2.3)
    assert np.all(hand[waving, 1] > head[waving] + 0.5)
    x = hand[waving, 0]
    turns = np.flatnonzero(np.diff(np.sign(np.diff(x))) != 0)
    assert len(turns) >= 4
    assert np.ptp(x) > 2.0  # a visible swing (file units; the skeleton is about 24 tall)
    # the left arm rests (it moves only with the hips' weight shift), and only the keyed joints turn
    left = world.positions[:, skel.index("LeftHand")] - world.positions[:, 0]
    assert np.ptp(left, axis=0).max() < 1e-9
    moving = np.flatnonzero(np.ptp(motion.local_rotations(), axis=0).max(axis=(1, 2)) > 1e-9)
    assert {skel.names[j] for j in moving} == {"RightArm", "RightForeArm", "Head"}


def test_nod_example_json_nods_twice(tmp_path: Path) -> None:
    out = tmp_path / "nod.bvh"
    assert main(["keyframes", str(ROOT / "examples" / "nod.json"), "-o", str(out)]) == 0
    motion = kinema.read_bvh(out)
    skel = motion.skeleton
    world = motion.world()
    top = world.end_positions[:, list(skel.end_parents).index(skel.index("Head"))]
    forward = top[:, 2] - top[0, 2]  # the character faces +Z
    np.testing.assert_allclose(top[:, 0], top[0, 0], atol=1e-9)  # straight down and up, no turning
    peaks = [f for f in range(1, len(forward) - 1) if forward[f - 1] < forward[f] >= forward[f + 1]]
    assert len(peaks) == 2 and all(forward[p] > 1.5 for p in peaks)
    assert forward.min() < -0.3  # and it looks up a little in between
    np.testing.assert_allclose(forward[[0, -1]], 0, atol=1e-9)


# -- plot ----------------------------------------------------------------------------------------------------------


def png_pixels(path: Path) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(path)


@pytest.mark.parametrize("source", ["example", "bvh"])
def test_plot_writes_a_png_with_curves(tmp_path: Path, capsys, source: str) -> None:
    pytest.importorskip("matplotlib")
    file = str(EXAMPLE) if source == "example" else kinema.sample_path()
    out = tmp_path / "curves.png"
    assert main(["plot", file, "--joint", "RightForeArm", "--joint", "Hips", "-o", str(out)]) == 0
    assert out.stat().st_size > 10_000
    pixels = png_pixels(out)[..., :3]
    background = pixels[0, 0]
    assert np.mean(np.any(np.abs(pixels - background) > 0.1, axis=-1)) > 0.02
    # the curves are drawn in the channel colours (X red, Y green, Z blue)
    for rgb in ((0xD6, 0x27, 0x28), (0x2C, 0xA0, 0x2C), (0x1F, 0x77, 0xB4)):
        assert np.any(np.all(np.abs(pixels - np.array(rgb) / 255) < 0.03, axis=-1)), rgb


def test_plot_function_draws_one_line_per_channel_and_marks_keys() -> None:
    pytest.importorskip("matplotlib")
    kf = kinema.read_keyframes(EXAMPLE)
    motion = kf.bake()
    marks = {"RightForeArm": kf.key_times("RightForeArm")}
    fig = kinema.plot_channels(motion, ["RightForeArm", "Hips"], key_times=marks)
    axes = fig.axes
    assert len(axes) == 3  # forearm rotations; hips rotations; hips positions
    curves = [line for line in axes[0].lines if len(line.get_xdata()) == motion.num_frames]
    assert [c.get_label() for c in curves] == ["Zrotation", "Yrotation", "Xrotation"]
    np.testing.assert_allclose(curves[0].get_ydata(), motion.euler("RightForeArm")[:, 0])
    markers = [line for line in axes[0].lines if line.get_marker() == "o"]
    assert len(markers) == 3 and len(markers[0].get_xdata()) == len(kf.key_times("RightForeArm"))
    np.testing.assert_allclose(markers[0].get_ydata(), [8, -70, -37, -103, -37, -103, -70, 8], atol=1e-6)


def test_plot_time_range(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    sample = kinema.read_bvh(kinema.sample_path())
    clip = sample[240:481]  # 2 s to 4 s at 120 fps
    fig = kinema.plot_channels(clip, ["LeftUpLeg"], start=2.0, key_times={"LeftUpLeg": [1.0, 3.0, 5.0]})
    line = fig.axes[0].lines[0]
    np.testing.assert_allclose(line.get_xdata()[[0, -1]], [2.0, 4.0], atol=1e-4)  # frame time 0.008333 s
    np.testing.assert_allclose(line.get_ydata(), clip.euler("LeftUpLeg")[:, 0])
    marks = [m for m in fig.axes[0].lines if m.get_marker() == "o"]
    np.testing.assert_allclose(marks[0].get_xdata(), [3.0])  # only the key inside the range
    for file in (kinema.sample_path(), str(EXAMPLE)):
        out = tmp_path / "range.png"
        assert main(["plot", file, "--joint", "RightForeArm", "--start", "1", "--end", "2.5", "-o", str(out)]) == 0
        assert out.stat().st_size > 5_000


def test_plot_errors(tmp_path: Path, capsys) -> None:
    assert main(["plot", kinema.sample_path(), "--joint", "Hed", "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "no joint named 'Hed' (did you mean 'Head'?)" in err and err.count("\n") == 1
    assert not (tmp_path / "x.png").exists()
    assert main(["plot", kinema.sample_path(), "--start", "100", "-o", str(tmp_path / "x.png")]) == 2
    assert "no frames between 100 s and the end" in capsys.readouterr().err
    assert main(["plot", kinema.sample_path(), "-o", str(tmp_path / "x.xyz")]) == 2
    assert "x.xyz: cannot write: Format 'xyz' is not supported" in capsys.readouterr().err


def test_plot_without_a_display_asks_for_an_output_file(capsys, monkeypatch) -> None:
    matplotlib = pytest.importorskip("matplotlib")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    matplotlib.use("Agg")
    assert main(["plot", kinema.sample_path(), "--joint", "Head"]) == 2
    assert "write a file with -o OUT.png" in capsys.readouterr().err


def test_cli_does_not_import_matplotlib() -> None:
    code = "import sys, kinema.cli; kinema.cli.build_parser(); print('matplotlib' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"
