"""``kinema retarget`` on bad input (exit 2, one line on stderr that names the problem, never a traceback)
and with a map file (it changes the result as it says; ``--report`` says which joint went to which)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import kinema
from kinema import cli

from . import _bodies
from . import _retarget_judge as judge
from .conftest import corpus_file
from .test_retarget_analytic import _skeleton, _walk_with_arms


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A mixamo-named walk (source), a UE5-named skeleton (target) and a quadruped rigged with biped names."""
    folder = tmp_path_factory.mktemp("retarget-cli")
    s_skel, roles = _skeleton("smpl")
    source = _walk_with_arms(s_skel, roles)
    values = source.values.copy()
    toe = s_skel.index(roles["left_toe"])  # the source's left toe and finger curl
    values[:, s_skel.channel_starts[toe] + s_skel.channels[toe].index("Xrotation")] = 30.0
    finger = s_skel.index("L_Hand")
    values[:, s_skel.channel_starts[finger] + s_skel.channels[finger].index("Zrotation")] = -40.0
    kinema.write_bvh(source.replace(values=values), folder / "source.bvh")
    t_skel, _ = _skeleton("mixamo")
    kinema.write_bvh(kinema.Motion(t_skel, np.zeros((1, t_skel.num_channels)), 1 / 30), folder / "target.bvh")
    kinema.write_bvh(_bodies.quadruped("named"), folder / "elephant.bvh")
    return folder


def _fails(capsys, *args) -> str:
    """Run the command, which must exit 2 with one line on stderr; that line."""
    code = cli.main(["retarget", *map(str, args)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_a_crab_target_is_refused(files, capsys):
    line = _fails(
        capsys, files / "source.bvh", "--to", corpus_file("truebones_Crab-dance-long.bvh"), "-o", files / "o.bvh"
    )
    assert "humanoid" in line and ("missing" in line or "stand" in line)
    assert not (files / "o.bvh").exists()


def test_a_quadruped_with_biped_names_is_refused(files, capsys):
    line = _fails(capsys, files / "source.bvh", "--to", files / "elephant.bvh", "-o", files / "o.bvh")
    assert "humanoid" in line and ("missing" in line or "stand" in line), line
    assert not (files / "o.bvh").exists()


def test_a_source_with_no_frames_is_refused(files, capsys):
    line = _fails(capsys, corpus_file("noitom_PNS.bvh"), "--to", files / "target.bvh", "-o", files / "o.bvh")
    assert "no frames" in line


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ('[target]\nleft_tow = "mixamorig:LeftToeBase"\n', ["left_tow", "left_toe"]),  # a bad role name
        ('[target]\nleft_toe = "mixamorig:LeftToeBass"\n', ["LeftToeBass"]),  # no such joint
        ('[joints]\nL_Hand = "mixamorig:LeftHandIndex9"\n', ["LeftHandIndex9"]),  # no such joint
        ('[target]\nleft_toe = "mixamorig:LeftToeBase\n', ["line 2", "column"]),  # invalid TOML
    ],
    ids=["bad-role", "unknown-joint", "unknown-joint-pair", "invalid-toml"],
)
def test_a_bad_map_file_is_refused_with_what_is_wrong(files, capsys, text, says):
    (files / "bad.toml").write_text(text)
    line = _fails(
        capsys, files / "source.bvh", "--to", files / "target.bvh", "-o", files / "o.bvh", "--map", files / "bad.toml"
    )
    assert "bad.toml" in line or "map [" in line  # the file, or the map's table (unknown joints name no file)
    for word in says:
        assert word in line, line


def _run(files, name, *extra):
    out, report = files / f"{name}.bvh", files / f"{name}.json"
    args = ["retarget", str(files / "source.bvh"), "--to", str(files / "target.bvh"), "-o", str(out)]
    assert cli.main([*args, "--report", str(report), *extra]) == 0
    return judge.read(out), json.loads(report.read_text())


def _direction(bvh: judge.Bvh, joint: str, tip: str | None = None) -> np.ndarray:
    """The unit world direction ``(F, 3)`` from ``joint`` to ``tip`` (default: its first child or End Site)."""
    pos, _, ends = judge.fk(bvh)
    j = bvh.index(joint)
    if tip is not None:
        v = pos[:, bvh.index(tip)] - pos[:, j]
    elif bvh.children(j):
        v = pos[:, bvh.children(j)[0]] - pos[:, j]
    else:
        v = ends[:, bvh.end_parents.index(j)] - pos[:, j]
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_a_map_file_overrides_roles_and_pairs_joints_as_it_says(files):
    source = judge.read(files / "source.bvh")
    toe = _direction(source, "L_Foot")
    finger = _direction(source, "L_Hand")
    out, report = _run(files, "plain")
    assert report["mapping"]["mixamorig:LeftToeBase"]["source"] == "L_Foot"
    assert "left_toe" in report["mapping"]["mixamorig:LeftToeBase"]["why"]
    assert judge.angles_deg(toe, _direction(out, "mixamorig:LeftToeBase")).max() < 1.0
    assert report["mapping"]["mixamorig:LeftHandIndex1"]["source"] is None  # no name says L_Hand is a finger

    (files / "map.toml").write_text('[target]\nleft_toe = false\n[joints]\nL_Hand = "mixamorig:LeftHandIndex1"\n')
    mapped, report = _run(files, "mapped", "--map", str(files / "map.toml"))
    toe_map = report["mapping"]["mixamorig:LeftToeBase"]
    assert toe_map["source"] is None, toe_map  # "= false": the target has no left toe, it keeps its pose
    rest = judge.read(files / "target.bvh")
    j = rest.index("mixamorig:LeftToeBase")
    cols = slice(sum(len(c) for c in rest.channels[:j]), sum(len(c) for c in rest.channels[: j + 1]))
    assert np.allclose(mapped.values[:, cols], rest.values[0, cols])
    assert judge.angles_deg(toe, _direction(mapped, "mixamorig:LeftToeBase")).min() > 10  # no longer the source's
    finger_map = report["mapping"]["mixamorig:LeftHandIndex1"]
    assert finger_map == {"source": "L_Hand", "why": "map file"}
    assert judge.angles_deg(finger, _direction(mapped, "mixamorig:LeftHandIndex1")).max() < 1.0


def test_a_target_of_another_format_is_written_on_its_skeleton(tmp_path, capsys):
    """``--to TARGET.glb`` (or .amc): TARGET has no HIERARCHY lines to copy, so kinema writes its skeleton's
    (the BVH lines are only a BVH target's); the result has its joints."""
    sample = kinema.read_bvh(kinema.sample_path())
    kinema.write_gltf(sample[:1], tmp_path / "target.glb", mesh="none")
    target = kinema.read_gltf(tmp_path / "target.glb")
    out = tmp_path / "out.bvh"
    assert cli.main(["retarget", kinema.sample_path(), "--to", str(tmp_path / "target.glb"), "-o", str(out)]) == 0
    capsys.readouterr()
    assert kinema.read_bvh(out).skeleton.names == target.skeleton.names
