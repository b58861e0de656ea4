"""``kinema synth``, ``kinema graph build|walk|path``: files in, BVH and reports out; mistakes are one line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import kinema
from kinema.cli import main

from ._synthesis_support import MOCAP_CLIPS, ground_motion, mocap_paths, speeds, world_positions
from .conftest import corpus_file, mocap_file

CONTROL = {
    "duration": 8,
    "keys": [
        {"time": 0, "velocity": [0.0, 0.0], "facing": 0},
        {"time": 1, "velocity": [0.0, 1.2]},
        {"time": 4, "velocity": [1.2, 0.0], "facing": 90},
        {"time": 6.5, "velocity": [0.0, 0.0]},
    ],
}
KINEMA = [sys.executable, "-c", "import sys; from kinema.cli import main; sys.exit(main())"]


def _control(tmp_path, data=CONTROL, name="control.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return str(path)


def test_synth_writes_the_motion_and_a_report(mocap_db, tmp_path, capsys):
    out, rep, saved = tmp_path / "out.bvh", tmp_path / "r.json", tmp_path / "db.npz"
    args = ["synth", "--db", *mocap_paths(), "--mirror", "--control", _control(tmp_path), "-o", str(out)]
    assert main([*args, "--report", str(rep), "--save-db", str(saved)]) == 0
    m = kinema.read_bvh(out)
    first = kinema.read_bvh(mocap_file(MOCAP_CLIPS[0]))
    assert m.skeleton == first.skeleton and m.frame_time == first.frame_time
    assert m.num_frames == round(8 * first.fps)
    s = json.loads(rep.read_text())
    assert s["velocity_error_m_per_s"]["median"] < 0.25 and s["facing_error_deg"]["median"] < 20
    assert s["skating_ratio"]["result"] >= 0 and 0 < s["skating_ratio"]["database"] < 1
    assert s["search_ms"]["count"] > 50
    frames = s["per_frame"]
    assert set(frames) >= {"time", "desired_velocity", "actual_velocity", "desired_facing", "actual_facing"}
    assert set(frames) >= {"clip", "clip_frame", "search_ms"}
    assert len(frames["clip"]) == m.num_frames and frames["clip"][0].startswith("games105_")
    # facing left out follows the velocity: [1.2, 0] is +X, 90 degrees; standing keeps the facing before
    assert frames["desired_facing"][int(2 * first.fps)] == pytest.approx(0.0)
    assert frames["desired_facing"][-1] == pytest.approx(90.0)
    # the actual velocity and idle jitter the report gives are what the output file shows (measured here)
    pos = world_positions(m)
    velocity, _ = ground_motion(pos, 0, (m.skeleton.index("lHip"), m.skeleton.index("rHip")), m.fps, window=0.4)
    reported = np.array(frames["actual_velocity"])
    walking = (m.times > 2) & (m.times < 6)
    assert np.median(np.linalg.norm(reported - velocity, axis=1)[walking]) < 0.1
    standing = m.times >= 7.5  # stood still since 6.5 s
    jitter = s["idle_jitter_m_per_s"]
    assert jitter["frames"] == standing.sum()
    assert jitter["result"] == pytest.approx(np.percentile(speeds(pos, m.fps)[standing], 95), rel=0.05)
    # the same every run, and from the saved database too
    again = tmp_path / "again.bvh"
    assert main(["synth", "--db", str(saved), "--control", _control(tmp_path), "-o", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()


def test_synth_by_motion_graph(mocap_db, tmp_path):
    out, rep = tmp_path / "g.bvh", tmp_path / "g.json"
    args = ["synth", "--db", *mocap_paths(), "--control", _control(tmp_path), "-o", str(out), "--method", "graph"]
    assert main([*args, "--report", str(rep)]) == 0
    m = kinema.read_bvh(out)
    r = json.loads(rep.read_text())
    assert r["method"] == "graph" and r["graph"]["transitions"] > 0
    assert m.num_frames == len(r["per_frame"]["clip"])


def test_graph_build_walk_and_path(mocap_db, tmp_path):
    g = tmp_path / "graph.npz"
    assert main(["graph", "build", *mocap_paths(), "-o", str(g), "--mirror"]) == 0
    walk, rep = tmp_path / "walk.bvh", tmp_path / "walk.json"
    assert main(["graph", "walk", str(g), "--seconds", "20", "--seed", "2", "-o", str(walk), "--report", str(rep)]) == 0
    m = kinema.read_bvh(walk)
    assert m.num_frames == round(20 * m.fps)
    assert json.loads(rep.read_text())["root_jump_max_m"] < 0.05
    again = tmp_path / "again.bvh"
    assert main(["graph", "walk", str(g), "--seconds", "20", "--seed", "2", "-o", str(again)]) == 0
    assert again.read_bytes() == walk.read_bytes()
    path = tmp_path / "path.csv"
    path.write_text("x,z\n0,0\n0,4\n3,7\n")  # Y-up: metres along X and Z
    out = tmp_path / "path.bvh"
    assert main(["graph", "path", str(g), "--path", str(path), "-o", str(out)]) == 0
    m = kinema.read_bvh(out)
    hips = m.world().positions[:, 0]
    assert np.linalg.norm(hips[-1, [0, 2]] - [3, 7]) < 2.0


def test_a_short_clip_is_left_out_with_one_line(mocap_db, tmp_path):
    """`kinema synth --db $M/*.bvh`: in the mocap-db's whole folder the one-cycle run (0.75 s) and the 1 s
    walk are too short for a future (the last horizon is 1 s), as is a clip cut to half a second from a
    real one; each is named on one warning line (not again for its mirror image) and the rest make the
    database."""
    walk = kinema.read_bvh(mocap_file("games105_walkF.bvh"))
    short = tmp_path / "half_a_walk.bvh"
    kinema.write_bvh(walk[:30], short)  # 30 frames at 60 frames/s
    every = sorted(str(p) for p in mocap_db.glob("*.bvh")) + [str(short)]
    out, rep = tmp_path / "out.bvh", tmp_path / "r.json"
    args = ["synth", "--db", *every, "--mirror", "--control", _control(tmp_path), "-o", str(out), "--report", str(rep)]
    result = subprocess.run([*KINEMA, *args], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    warned = [line for line in result.stderr.splitlines() if "left out" in line]
    assert [line.split(" s is too short")[0] for line in warned] == [
        "SynthesisWarning: games105_run_forward.bvh: 0.75",
        "SynthesisWarning: games105_walk_forward.bvh: 1.00",
        "SynthesisWarning: half_a_walk.bvh: 0.50",
    ], result.stderr
    clips = json.loads(rep.read_text())["database"]["clips"]
    assert sorted({c.removesuffix(" (mirrored)") for c in clips}) == list(MOCAP_CLIPS)
    assert kinema.read_bvh(out).num_frames == round(8 * walk.fps)


def _fails(args, capsys, *expect):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for text in expect:
        assert text in err, err
    return err


def test_one_line_errors(mocap_db, corpus, tmp_path, capsys):
    clips = mocap_paths()
    out = str(tmp_path / "out.bvh")
    ctrl = _control(tmp_path)
    lafan = str(corpus_file("lafan1_bvhtools_test.bvh"))
    _fails(
        ["synth", "--db", clips[0], lafan, "--control", ctrl, "-o", out], capsys, "lafan1_bvhtools_test.bvh", "skeleton"
    )
    run = str(mocap_file("games105_run_forward.bvh"))
    _fails(["synth", "--db", run, "--control", ctrl, "-o", out], capsys, "games105_run_forward.bvh", "long enough")
    unsorted = {"duration": 5, "keys": [{"time": 2, "velocity": [0, 1]}, {"time": 1, "velocity": [0, 0]}]}
    _fails(
        ["synth", "--db", *clips, "--control", _control(tmp_path, unsorted, "unsorted.json"), "-o", out],
        capsys,
        "sorted by time",
    )
    unknown = {"duration": 5, "keys": [{"time": 0, "velocity": [0, 1], "facnig": 3}]}
    _fails(
        ["synth", "--db", *clips, "--control", _control(tmp_path, unknown, "unknown.json"), "-o", out],
        capsys,
        "unknown field 'facnig'",
        "did you mean 'facing'",
    )
    top = {"duration": 5, "speed": 2, "keys": [{"time": 0, "velocity": [0, 1]}]}
    _fails(
        ["synth", "--db", *clips, "--control", _control(tmp_path, top, "top.json"), "-o", out],
        capsys,
        "unknown field 'speed'",
    )
    _fails(
        ["synth", "--db", *clips, "--control", _control(tmp_path, "{oops", "oops.json"), "-o", out],
        capsys,
        "oops.json:1:2",
    )
    _fails(["synth", "--db", *clips, "--control", str(tmp_path / "none.json"), "-o", out], capsys, "cannot read")
    _fails(["synth", "--db", *clips, "--control", ctrl, "-o", str(tmp_path / "no" / "o.bvh")], capsys, "cannot write")
    _fails(
        ["synth", "--db", *clips, "--control", ctrl, "-o", out, "--role", "left_foot=lAnkel"],
        capsys,
        "did you mean 'lAnkle'",
    )
    g = tmp_path / "g.npz"
    assert main(["graph", "build", clips[1], "-o", str(g)]) == 0
    capsys.readouterr()
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0\n1,one\n")
    _fails(["graph", "path", str(g), "--path", str(bad), "-o", out], capsys, "bad.csv:2:")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xd8")  # was a UnicodeDecodeError's traceback
    _fails(["graph", "path", str(g), "--path", str(binary), "-o", out], capsys, "binary.csv: not a text file")
    _fails(["graph", "walk", ctrl, "--seconds", "2", "-o", out], capsys, "not a kinema motion graph")


def test_help_shows_examples():
    for args in (["synth", "--help"], ["graph", "--help"], ["play", "--help"]):
        result = subprocess.run([*KINEMA, *args], capture_output=True, text=True, timeout=60)
        assert result.returncode == 0 and "\nexample" in result.stdout  # "example:" or "examples:"
