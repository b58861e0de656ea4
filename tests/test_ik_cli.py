"""``kinema ik``, ``kinema metrics`` and ``kinema edit footlock`` as a user runs them."""

from __future__ import annotations

import json

import numpy as np
import pytest

import kinema
from kinema.cli import main

from ._footlock_support import drift_mm, foot_points, planted, true_axes

SAMPLE = kinema.sample_path()


def test_ik_with_a_point_and_a_csv_target_and_a_report(tmp_path, capsys):
    m = kinema.read_bvh(SAMPLE)
    s = m.skeleton
    world = m.world().positions
    hand, foot = s.index("RightHand"), s.index("LeftFoot")
    path = world[100:150, hand] + np.array([1.0, -1.0, 0.5])
    csv = tmp_path / "hand.csv"
    np.savetxt(csv, path, delimiter=",", header="x,y,z", comments="")
    out, report = tmp_path / "out.bvh", tmp_path / "r.json"
    point = world[100, foot] + np.array([0.0, 1.0, 0.0])
    args = [
        "ik",
        SAMPLE,
        "-o",
        str(out),
        "--target",
        f"RightHand={csv}",
        "--target",
        "LeftFoot=" + ",".join(map(str, point)),
        "--frames",
        "100:150",
        "--report",
        str(report),
    ]
    assert main(args) == 0
    result = kinema.read_bvh(out)
    got = result.world().positions
    h = kinema.figure_height(m)
    assert np.abs(got[100:150, hand] - path).max() < 1e-4 * h  # the written text rounds to its precision
    assert np.abs(got[100:150, foot] - point).max() < 1e-4 * h
    assert np.array_equal(result.values[:100], m.values[:100]) and np.array_equal(result.values[150:], m.values[150:])
    rep = json.loads(report.read_text())
    assert rep["frames"] == [100, 150] and rep["targets"]["RightHand"]["unreached_frames"] == []
    assert rep["targets"]["LeftFoot"]["residual_max"] < 1e-6 * h
    written, report_line = capsys.readouterr().err.splitlines()  # a line per file written
    assert written.startswith(f"wrote {out} (524 frames at 120 fps; 50 frames solved with dls, largest residual ")
    assert report_line == f"wrote {report}"


def test_ik_holds_a_foot(tmp_path):
    m = kinema.read_bvh(SAMPLE)
    s = m.skeleton
    out = tmp_path / "lean.bvh"
    hand = m.world().positions[200, s.index("RightHand")] - np.array([0.0, 6.0, 0.0])
    assert (
        main(
            [
                "ik",
                SAMPLE,
                "-o",
                str(out),
                "--target",
                "RightHand=" + ",".join(map(str, hand)),
                "--fix",
                "LeftFoot",
                "--frames",
                "200:201",
                "--precision",
                "9",
            ]
        )
        == 0
    )
    got = kinema.read_bvh(out).world().positions[200]
    assert np.linalg.norm(got[s.index("RightHand")] - hand) < 1e-6
    assert np.linalg.norm(got[s.index("LeftFoot")] - m.world().positions[200, s.index("LeftFoot")]) < 1e-6


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--target", "RightHnd=1,2,3"], "no joint named 'RightHnd' (did you mean 'RightHand'?)"),
        (["--target", "RightHand=1,2"], "expected three finite numbers"),
        (["--target", "RightHand"], "expected JOINT=X,Y,Z or JOINT=path.csv"),
        (["--target", "RightHand=1,2,3", "--frames", "10:5"], "--frames '10:5'"),
        (["--target", "RightHand=1,2,3", "--fix", "LeftFot"], "did you mean 'LeftFoot'"),
        (["--target", "RightHand=1,2,3", "--fix", "LeftFoot", "--method", "fabrik"], "need method='dls'"),
        (["--target", "RightHand={bad_rows}", "--frames", "0:10"], "3 rows, but the frames solved are 10"),
        (["--target", "RightHand={bad_text}", "--frames", "0:3"], "bad.csv:2: expected x,y,z"),
    ],
)
def test_ik_mistakes_are_one_line_and_exit_2(tmp_path, capsys, extra, message):
    rows = tmp_path / "rows.csv"
    rows.write_text("1,2,3\n1,2,3\n1,2,3\n")
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n1,two,3\n1,2,3\n")
    extra = [e.format(bad_rows=rows, bad_text=bad) for e in extra]
    out = tmp_path / "out.bvh"
    assert main(["ik", SAMPLE, "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_metrics_text_and_json(capsys):
    assert main(["metrics", SAMPLE]) == 0
    text = capsys.readouterr().out
    assert "Foot skating ratio (GMD)" in text and "m/s" in text and "metres" in text
    assert main(["metrics", SAMPLE, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["units"]["lengths"] == "metres"
    assert info["height_weighted_skate"]["H_m"] == 0.025
    assert main(["metrics", SAMPLE, "--feet", "LeftToe"]) == 2
    assert "did you mean 'LeftToeBase'" in capsys.readouterr().err


def test_edit_footlock_writes_the_clip_and_a_report(tmp_path, capsys):
    out, report = tmp_path / "locked.bvh", tmp_path / "fl.json"
    assert main(["edit", "footlock", SAMPLE, "-o", str(out), "--report", str(report)]) == 0
    rep = json.loads(report.read_text())
    assert rep["units"] == "metres" and set(rep["drift_during_contacts"]) == set(rep["joints"])
    locked = kinema.read_bvh(out)
    assert locked.num_frames == kinema.read_bvh(SAMPLE).num_frames
    # the written clip's planted feet, by test_footlock's own detector and measure (the file keeps 6 decimals)
    up, metres = true_axes()["cmu_12_01.bvh"]
    for motion, most in ((kinema.read_bvh(SAMPLE), None), (locked, 5.0)):
        pts = foot_points(motion, metres)
        p90 = max(np.percentile(d, 90) for d in drift_mm(pts, planted(pts, up, motion.fps)))
        assert p90 > 10.0 if most is None else p90 <= most
    assert main(["edit", "footlock", SAMPLE, "-o", str(out), "--feet", "LeftFot,RightFoot"]) == 2
    assert "did you mean 'LeftFoot'" in capsys.readouterr().err


@pytest.mark.parametrize("command", [["ik"], ["metrics"], ["edit", "footlock"]])
def test_help_shows_an_example(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--help"])
    assert exit_.value.code == 0
    assert "example" in capsys.readouterr().out
