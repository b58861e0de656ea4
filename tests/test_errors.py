"""Errors: the library raises its own types; the CLI shows those (and bad paths) in one line, exit 2,
and a bug with its traceback."""

from __future__ import annotations

import argparse
import dataclasses
import errno
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kinema
import kinema.io._npz as npz_module
import kinema.io.bvh as bvh_module
from kinema import editing
from kinema.cli import build_parser, main
from kinema.errors import BVHError, EditError, JointError, KeyframeError, KinemaError, RenderError

SAMPLE = kinema.sample_path()
WAVE = str(Path(__file__).resolve().parents[1] / "examples" / "wave.toml")
CONTROL = str(Path(__file__).resolve().parents[1] / "examples" / "walk.json")


def test_every_error_is_a_kinema_error_and_the_builtin_it_replaces():
    for cls, builtin in [
        (BVHError, ValueError),
        (KeyframeError, ValueError),
        (EditError, ValueError),
        (JointError, KeyError),
        (RenderError, RuntimeError),
    ]:
        assert issubclass(cls, KinemaError) and issubclass(cls, builtin)
        assert getattr(kinema, cls.__name__) is cls
    assert kinema.KinemaError is KinemaError
    assert kinema.io.BVHError is bvh_module.BVHError is BVHError
    assert kinema.keyframes.KeyframeError is KeyframeError


def test_the_library_raises_its_own_types(tmp_path):
    motion = kinema.read_bvh(SAMPLE)
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n")
    with pytest.raises(BVHError, match=r"bad\.bvh:5:1: expected a number for OFFSET"):
        kinema.read_bvh(bad)
    with pytest.raises(JointError) as joint:
        motion.skeleton.index("Hed")
    assert str(joint.value) == "no joint named 'Hed' (did you mean 'Head'?)"  # no KeyError quotes
    with pytest.raises(EditError, match="step"):
        editing.slice_frames(motion, step=0)
    with pytest.raises(EditError, match="at least one frame"):
        editing.resample(motion[:0], 30)
    skeleton = dataclasses.replace(motion.skeleton, names=("Root",) + motion.skeleton.names[1:])
    renamed = kinema.Motion(skeleton, motion.values, motion.frame_time)
    with pytest.raises(EditError, match="do not share one skeleton"):
        editing.blend([motion, renamed])
    with pytest.raises(EditError, match=r"no joint named 'RightArn' in the skeleton \(did you mean 'RightArm'\?\)"):
        editing.mirror(motion, pairs=[("LeftArm", "RightArn")])
    with pytest.raises(EditError, match="non-zero"):
        editing.mirror(motion, normal=(0.0, 0.0, 0.0))
    with pytest.raises(KeyframeError, match="fps must be a positive number, got -1"):
        kinema.Keyframes(motion.skeleton, fps=-1)


def test_a_bad_video_format_is_a_render_error(tmp_path):
    pytest.importorskip("moderngl")
    from kinema.viewer.offscreen import write_video

    with pytest.raises(RenderError, match="expected a video ending in .gif or .mp4"):  # before any drawing
        write_video(str(tmp_path / "clip.avi"), None, None, np.zeros(1), 30.0)
    assert os.listdir(tmp_path) == []


# --- a bug shows its traceback; a user's mistake is one line ------------------------------------------------

_PATCHED_RUN = """
import importlib
import sys

target = importlib.import_module("{module}")  # the module, even where a function shares its name

def broken(*args, **kwargs):
    raise {error}

target.{name} = broken
from kinema.cli import build_parser, main
sys.exit(main(sys.argv[1:]))
"""


def _run_patched(module: str, name: str, error: str, *argv: str) -> subprocess.CompletedProcess:
    code = _PATCHED_RUN.format(module=module, name=name, error=error)
    return subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "module, name, error, argv",
    [
        # the old CLI turned every KeyError and ValueError into a "user error", exit 2
        ("kinema.editing.timing", "resample", "KeyError('oops')", ["resample", SAMPLE, "--fps", "30"]),
        (
            "kinema.editing.blending",
            "blend",
            "ValueError('operands could not be broadcast')",
            ["blend", SAMPLE, SAMPLE],
        ),
        ("kinema.editing.mirror", "mirror_pairs", "KeyError(40)", ["mirror", SAMPLE]),  # deep inside an edit
        (
            "kinema.editing.root",
            "translate",
            "ZeroDivisionError('division by zero')",
            ["translate", SAMPLE, "--by", "0,1,0"],
        ),
    ],
)
def test_a_bug_inside_an_edit_shows_its_traceback(tmp_path, module, name, error, argv):
    out = tmp_path / "out.bvh"
    proc = _run_patched(module, name, error, "edit", *argv, "-o", str(out))
    assert proc.returncode == 1, proc.stderr
    assert "Traceback (most recent call last)" in proc.stderr, proc.stderr
    assert proc.stderr.rstrip().splitlines()[-1].startswith(error.split("(")[0] + ":"), proc.stderr
    assert not out.exists()


def test_a_users_mistake_in_an_edit_is_one_line_exit_2(tmp_path):
    out = str(tmp_path / "o.bvh")
    proc = subprocess.run(
        [sys.executable, "-m", "kinema", "edit", "transition", SAMPLE, SAMPLE, "--frames", "600", "-o", out],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr == "kinema edit transition: the blend window must be 0 to 524 frames, got 600\n"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["warp", SAMPLE, "--move", "10:Hed:0,1,0"], "kinema edit warp: no joint named 'Hed' (did you mean 'Head'?)"),
        (["warp", SAMPLE, "--angles", "10:Hed:0,0,0"], "did you mean 'Head'?"),
        (["warp", SAMPLE, "--pose", "10=100000"], "--pose '10=100000': source frame outside the motion's 524 frames"),
        (["mirror", SAMPLE, "--normal", "0,0,0"], "kinema edit mirror: the mirror plane's normal must be a non-zero"),
        (["transition", SAMPLE, SAMPLE, "--frames", "100000"], "kinema edit transition: the blend window must be"),
        (["timewarp", SAMPLE, "--keys", "0,0;2,1;1,2"], "kinema edit timewarp: time keys need two or more"),
        (
            ["mirror", SAMPLE, "--normal", "Y"],
            "kinema edit mirror: the mirror plane's normal [0.0, 1.0, 0.0] is 90 degrees from horizontal "
            "(the up axis is +Y): mirroring in it would turn the figure over",
        ),
        (
            ["align", SAMPLE, SAMPLE, "--slope-limit", "1.1"],
            "kinema edit align: the slope limit must be a number of at least 1.25, got 1.1",
        ),
    ],
)
def test_edit_mistakes_are_one_line(tmp_path, capsys, argv, message):
    assert main(["edit", *argv, "-o", str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert os.listdir(tmp_path) == []


def test_follow_a_mistyped_joint_suggests_the_name(tmp_path, capsys):
    pytest.importorskip("moderngl")
    assert main(["render", SAMPLE, "-o", str(tmp_path / "x.png"), "--follow", "Hed"]) == 2
    err = capsys.readouterr().err
    assert err == "--follow: no joint named 'Hed' in cmu_12_01.bvh (did you mean 'Head'?)\n"


# --- a flag's value: parsed alike wherever the flag is, a bad one is argparse's usage error (exit 2) ---------------

# flags whose meaning differs between commands (so their values do too): frames or seconds (--start, --end,
# --blend), a range, a count or a switch (--frames), a camera target or IK targets (--target), the ground
# hidden or kept (--no-ground)
_MEANINGS_DIFFER = {"--start", "--end", "--blend", "--frames", "--target", "--no-ground"}


def _options(parser: argparse.ArgumentParser, name: str = "kinema"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, subparser in action.choices.items():
                yield from _options(subparser, f"{name} {sub}")
        elif action.option_strings and not isinstance(action, argparse._HelpAction):
            yield name, action


def test_a_flag_parses_alike_in_every_command():
    """One parser per kind of flag: a flag that several commands take is read by one function in all of them."""
    kinds: dict[str, set] = {}
    for _, action in _options(build_parser()):
        flag = action.option_strings[-1]
        if flag not in _MEANINGS_DIFFER:
            kinds.setdefault(flag, set()).add((action.type, type(action), action.dest))
    assert {flag: kind for flag, kind in kinds.items() if len(kind) > 1} == {}
    shared = [flag for flag in kinds if sum(flag in a.option_strings for _, a in _options(build_parser())) > 1]
    assert {"--metres-per-unit", "--fps", "--ground", "--report", "--json", "--size", "--role", "--up"} <= set(shared)
    args = build_parser().parse_args(["render", "-o", "a.png", "--scale", "0.056"])  # the viewer's old name
    assert args.metres_per_unit == 0.056
    assert build_parser().parse_args(["metrics", SAMPLE, "--metres-per-unit", "auto"]).metres_per_unit is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["export", SAMPLE, "-o", "x.bvh", "--precision", "-1"], "--precision: expected a whole number of at least 0"),
        (
            ["edit", "rotate", SAMPLE, "-o", "x.bvh", "--degrees", "nan"],
            "--degrees: expected a finite number, got 'nan'",
        ),
        (["metrics", SAMPLE, "--ground", "inf"], "--ground: expected a finite number, got 'inf'"),
        (["metrics", SAMPLE, "--feet", ","], "--feet: expected comma-separated joint names, got ','"),
        (["physics", "check", SAMPLE, "--metres-per-unit", "0"], "--metres-per-unit: expected a positive number"),
        (["render", SAMPLE, "-o", "x.gif", "--fps", "0"], "--fps: expected a positive number, got '0'"),
        (["keyframes", WAVE, "-o", "x.bvh", "--fps", "-30"], "--fps: expected a positive number, got '-30'"),
        (["plot", SAMPLE, "--dpi", "0"], "--dpi: expected a whole number of at least 1, got '0'"),
        (["play", "--db", SAMPLE, "--size", "8x8"], "--size: size must be between 16 and 8192 pixels each way"),
        (["synth", "--db", SAMPLE, "--control", CONTROL, "-o", "x.bvh", "--role", "left_foot"], "--role: expected"),
    ],
    ids=lambda v: " ".join(v[:2]) if isinstance(v, list) else None,
)
def test_a_bad_flag_value_is_a_usage_error(tmp_path, capsys, monkeypatch, argv, message):
    """Values the shared parsers check end as argparse's usage errors: status 2, the error on the last line;
    before, ``--precision -1`` was a traceback and ``--degrees nan`` wrote a file of NaNs."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err.splitlines()[-1] and "Traceback" not in err, err
    assert os.listdir(tmp_path) == []


# --- every command that writes: an unwritable output is one line and exit 2 -------------------------------

_EDITS = {
    "slice": [SAMPLE, "--stop", "10"],
    "concat": [SAMPLE, SAMPLE],
    "resample": [SAMPLE, "--fps", "30"],
    "timewarp": [SAMPLE, "--speed", "2"],
    "align": [SAMPLE, SAMPLE],
    "blend": [SAMPLE, SAMPLE],
    "transition": [SAMPLE, SAMPLE, "--frames", "10"],
    "warp": [SAMPLE, "--pose", "10=20"],
    "mirror": [SAMPLE],
    "translate": [SAMPLE, "--by", "0,1,0"],
    "rotate": [SAMPLE, "--degrees", "90"],
    "scale": [SAMPLE, "--factor", "2"],
    "inplace": [SAMPLE],
}


def _commands() -> list[tuple[str, list[str], str]]:
    """(name, argv with {out} for the output, output's extension) for every command that writes a file."""
    commands = [
        ("export bvh", ["export", SAMPLE, "-o", "{out}"], ".bvh"),
        ("export npz", ["export", SAMPLE, "-o", "{out}"], ".npz"),
        ("export csv", ["export", SAMPLE, "-o", "{out}"], ".csv"),
        ("render png", ["render", SAMPLE, "-o", "{out}", "--size", "64x48"], ".png"),
        ("render gif", ["render", SAMPLE, "-o", "{out}", "--size", "64x48", "--end", "3"], ".gif"),
        ("render mp4", ["render", SAMPLE, "-o", "{out}", "--size", "64x48", "--end", "3"], ".mp4"),
        ("keyframes", ["keyframes", WAVE, "-o", "{out}"], ".bvh"),
        ("plot", ["plot", SAMPLE, "-o", "{out}"], ".png"),
        ("edit align --warp", ["edit", "align", SAMPLE, SAMPLE, "-o", "{dir}/ok.bvh", "--warp", "{out}"], ".csv"),
    ]
    commands += [(f"edit {op}", ["edit", op, *args, "-o", "{out}"], ".bvh") for op, args in _EDITS.items()]
    # every output of a command that writes several is checked before anything is read or made (a graph
    # that is not there would be "cannot read" if it came first)
    ik = ["ik", SAMPLE, "--target", "RightHand=0,0,0"]
    synth = ["synth", "--db", SAMPLE, "--control", CONTROL]
    several = [
        ("ik", [*ik, "-o", "{out}"], ".bvh"),
        ("ik --report", [*ik, "-o", "{dir}/ok.bvh", "--report", "{out}"], ".json"),
        ("edit footlock --report", ["edit", "footlock", SAMPLE, "-o", "{dir}/ok.bvh", "--report", "{out}"], ".json"),
        ("synth", [*synth, "-o", "{out}"], ".bvh"),
        ("synth --report", [*synth, "-o", "{dir}/ok.bvh", "--report", "{out}"], ".json"),
        ("synth --save-db", [*synth, "-o", "{dir}/ok.bvh", "--save-db", "{out}"], ".npz"),
        ("graph build", ["graph", "build", SAMPLE, "-o", "{out}"], ".npz"),
        ("graph walk", ["graph", "walk", "{dir}/none.npz", "--seconds", "1", "-o", "{out}"], ".bvh"),
        (
            "graph walk --report",
            ["graph", "walk", "{dir}/none.npz", "--seconds", "1", "-o", "{dir}/ok.bvh", "--report", "{out}"],
            ".json",
        ),
        ("graph path", ["graph", "path", "{dir}/none.npz", "--path", "{dir}/none.csv", "-o", "{out}"], ".bvh"),
        ("physics export", ["physics", "export", SAMPLE, "-o", "{out}"], ".xml"),
        ("physics export --motion", ["physics", "export", SAMPLE, "-o", "{dir}/ok.xml", "--motion", "{out}"], ".npz"),
        ("physics check --report", ["physics", "check", SAMPLE, "--report", "{out}"], ".json"),
        ("physics track", ["physics", "track", SAMPLE, "-o", "{out}"], ".bvh"),
        ("physics track --report", ["physics", "track", SAMPLE, "-o", "{dir}/ok.bvh", "--report", "{out}"], ".json"),
    ]
    return commands + several


@pytest.mark.parametrize("where", ["missing folder", "a directory", "under a file"])
@pytest.mark.parametrize("name, argv, ext", _commands(), ids=[c[0] for c in _commands()])
def test_an_unwritable_output_is_one_line_and_exit_2(tmp_path, capsys, name, argv, ext, where):
    if name.startswith("render"):
        pytest.importorskip("moderngl")
    if name == "plot":
        pytest.importorskip("matplotlib")
    work = tmp_path / "work"
    work.mkdir()
    if where == "missing folder":
        out, reason = work / "no" / f"out{ext}", "No such file or directory"
    elif where == "a directory":
        out, reason = work / f"out{ext}", "Is a directory"
        out.mkdir()
    else:
        (work / "file").write_text("")
        out, reason = work / "file" / f"out{ext}", "Not a directory"
    before = sorted(os.listdir(work))
    assert main([a.format(out=out, dir=work) for a in argv]) == 2
    assert capsys.readouterr().err == f"{out}: cannot write: {reason}\n"
    assert sorted(os.listdir(work)) == before  # nothing written, nothing left behind


# --- a write that fails midway loses nothing -----------------------------------------------------------------


def _fail_midway(monkeypatch, module, name):
    """Make ``module.name`` write part of its output and then fail as a full disk does."""
    real = getattr(module, name)

    def partial(f, *args, **kwargs):
        f.write(b"HIERARCHY\nROOT trunc")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(module, name, partial)
    return real


def test_an_edit_over_its_own_input_that_fails_midway_keeps_the_input(tmp_path, capsys, monkeypatch):
    path = tmp_path / "walk.bvh"
    path.write_bytes(Path(SAMPLE).read_bytes())
    _fail_midway(monkeypatch, bvh_module, "_write_rows")
    assert main(["edit", "slice", str(path), "--stop", "10", "-o", str(path)]) == 2
    assert capsys.readouterr().err == f"{path}: cannot write: No space left on device\n"
    assert path.read_bytes() == Path(SAMPLE).read_bytes()
    assert os.listdir(tmp_path) == ["walk.bvh"]  # no temporary file left behind


def test_interrupted_writes_leave_the_old_file(tmp_path, monkeypatch):
    """Ctrl-C after part of the file is out: the old file stays, and no temporary file."""
    motion = kinema.read_bvh(SAMPLE)[:20]

    def bvh_rows(f, *args):
        f.write(b"HIERARCHY\n")
        raise KeyboardInterrupt

    def finish(f, entries, crcs):  # the arrays are out, the ZIP directory not yet
        f.write(b"PK")
        raise KeyboardInterrupt

    def csv_writer(f):
        f.write("Hips.x,")
        raise KeyboardInterrupt

    for write, name, fake in [
        (kinema.write_bvh, "a.bvh", (bvh_module, "_write_rows", bvh_rows)),
        (kinema.write_npz, "a.npz", (npz_module, "finish", finish)),
        (kinema.write_csv, "a.csv", ("csv.writer", csv_writer)),
    ]:
        path = tmp_path / name
        path.write_text("old")
        with monkeypatch.context() as patch:
            patch.setattr(*fake)
            with pytest.raises(KeyboardInterrupt):
                write(motion, path)
        assert path.read_text() == "old" and not [n for n in os.listdir(tmp_path) if n.startswith(".")]
        write(motion, path)  # and then written whole
        assert path.stat().st_size > 100
    assert sorted(os.listdir(tmp_path)) == ["a.bvh", "a.csv", "a.npz"]
    assert kinema.read_bvh(tmp_path / "a.bvh").num_frames == 20
    assert np.load(tmp_path / "a.npz")["positions"].shape == (20, 31, 3)


def test_writes_keep_a_files_mode_and_its_symlink(tmp_path):
    motion = kinema.read_bvh(SAMPLE)[:5]
    target = tmp_path / "target.bvh"
    target.write_text("old")
    target.chmod(0o640)
    link = tmp_path / "link.bvh"
    link.symlink_to(target.name)
    kinema.write_bvh(motion, link)
    assert link.is_symlink() and kinema.read_bvh(target).num_frames == 5
    assert target.stat().st_mode & 0o777 == 0o640
    fresh = tmp_path / "fresh.bvh"
    kinema.write_bvh(motion, fresh)
    umask = os.umask(0)
    os.umask(umask)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_a_full_disk_is_one_line(tmp_path, capsys):
    out = tmp_path / "full.bvh"
    out.symlink_to("/dev/full")  # a device is written directly: every write fails with ENOSPC
    assert main(["export", SAMPLE, "-o", str(out)]) == 2
    assert capsys.readouterr().err == f"{out}: cannot write: No space left on device\n"
