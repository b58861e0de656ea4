"""The core's up-axis and unit guesses (kinema.figure) against the truth: tests/data/corpus_axes.tsv, the up
axis and unit of every corpus and mocap-db file as renders of them show it (reviewed by eye, see its header).

Every real file there is checked: the guess from the motion, the guess from the rest pose alone (where the
rest pose stands), and the height the unit guess gives. Files that are not present (a plain clone has only
tests/data's) are not collected; mocap-db rows skip without the mocap-db, as conftest does for missing data.
"""

from __future__ import annotations

import csv
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import kinema
from kinema.figure import UpAxis, figure_height, guess_units, guess_up_axis

from . import _bodies as bodies
from .conftest import BVH_CORPUS, DATA, bvh_files, mocap_file

TABLE = DATA / "corpus_axes.tsv"
MOCAP = "mocap-db/"
PERSON = (1.2, 2.2)  # metres: the height a person's unit guess must give
CREATURE_FACTOR = 2.0  # a creature's guessed metres per unit within this factor of the table's

pytestmark = pytest.mark.filterwarnings("ignore::kinema.BVHWarning")  # the corpus's odd files say what is odd


def _table() -> dict[str, dict[str, str]]:
    with open(TABLE, newline="") as f:
        lines = [line for line in f if not line.startswith("#")]
    return {row["file"]: row for row in csv.DictReader(lines, delimiter="\t")}


ROWS = _table()
PRESENT = [p.name for p in bvh_files()]  # the corpus's files, or tests/data's on a plain clone
READABLE = [name for name in PRESENT if name in ROWS and ROWS[name]["up"]]
MOCAP_ROWS = [name for name in ROWS if name.startswith(MOCAP)]
CHECKED = READABLE + MOCAP_ROWS


def _path(name: str) -> Path:
    if name.startswith(MOCAP):
        return mocap_file(name[len(MOCAP) :])
    return next(p for p in bvh_files() if p.name == name)


@cache
def _motion(name: str) -> kinema.Motion:
    return kinema.read_bvh(_path(name))


def _why(name: str) -> str:
    row = ROWS[name]
    return f"{name}: the renders show {row['up']} ({row['note']})"


def test_the_table_covers_every_file_present():
    missing = [name for name in PRESENT if name not in ROWS]
    assert not missing, f"add these files to {TABLE.name} (render them and look): {missing}"
    for name, row in ROWS.items():
        assert row["up"] == "" or str(UpAxis.parse(row["up"])) == row["up"], name
        assert row["rest_lies_down"] in ("yes", "no", ""), name


def test_every_table_row_names_a_corpus_file(corpus):
    rows = [name for name in ROWS if not name.startswith(MOCAP)]
    assert sorted(rows) == sorted(p.name for p in bvh_files()), f"{TABLE.name} and {BVH_CORPUS} list other files"


def test_rows_without_an_up_axis_are_unreadable_files(corpus):
    for name in [n for n in PRESENT if n in ROWS and not ROWS[n]["up"]]:
        with pytest.raises(kinema.BVHError):
            kinema.read_bvh(_path(name))


@pytest.mark.parametrize("name", CHECKED)
def test_up_axis_guessed_from_the_motion(name):
    assert str(guess_up_axis(_motion(name))) == ROWS[name]["up"], _why(name)


@pytest.mark.parametrize("name", [n for n in CHECKED if ROWS[n]["rest_lies_down"] == "no"])
def test_up_axis_guessed_from_the_rest_pose_alone(name):
    """A file's rest pose, with no motion to go by, is enough where it stands."""
    assert str(guess_up_axis(_motion(name).rest_pose())) == ROWS[name]["up"], _why(name)


@pytest.mark.parametrize("name", [n for n in CHECKED if ROWS[n]["rest_lies_down"] == "yes"])
def test_rest_pose_lies_down_where_the_table_says(name):
    """The table's rest_lies_down: the rest pose is short along the up axis, the moving figure tall."""
    motion = _motion(name)
    up = UpAxis.parse(ROWS[name]["up"])
    rest = motion.skeleton.rest_world()
    hips, head = motion.skeleton.index("Hips"), motion.skeleton.index("Head")
    spine = rest.positions[head] - rest.positions[hips]
    assert abs(spine[up.axis]) < 0.1 * np.linalg.norm(spine), f"{name}: the rest pose's spine is not level"
    standing = np.ptp(motion[0].world().points()[0, :, up.axis])
    assert standing > 2 * np.linalg.norm(spine), f"{name}: the first frame does not stand along {up}"


@pytest.mark.parametrize("name", [n for n in CHECKED if ROWS[n]["figure"] == "human"])
def test_unit_guess_makes_a_person_a_person_s_height(name):
    motion = _motion(name)
    up = UpAxis.parse(ROWS[name]["up"])
    units = guess_units(motion, up)
    height = figure_height(motion, up) * units.metres_per_unit
    assert PERSON[0] <= height <= PERSON[1], f"{name}: {units.name} make the figure {height:.2f} m tall"
    assert units.name == ROWS[name]["unit"], f"{name}: guessed {units.name}, the table says {ROWS[name]['unit']}"


@pytest.mark.parametrize("name", [n for n in CHECKED if ROWS[n]["figure"] == "creature"])
def test_unit_guess_gives_a_creature_its_size(name):
    units = guess_units(_motion(name), ROWS[name]["up"])
    ratio = units.metres_per_unit / float(ROWS[name]["metres_per_unit"])
    assert 1 / CREATURE_FACTOR <= ratio <= CREATURE_FACTOR, f"{name}: guessed {units}, the table says {ROWS[name]}"


# Files of the two shapes that broke the guess on unseen data (issue 14), made here: every world point
# of a clip turned by a known rotation, so the true up axis is known by construction.


@pytest.mark.parametrize("names", ["animal", "named", "plain"])
@pytest.mark.parametrize("up", ["y", "z"])
def test_a_four_legged_animal_longer_than_tall_stands_on_its_legs(names, up, tmp_path):
    """An elephant's build (tests/_bodies.py): the rest pose is longer than tall, the head far ahead of
    the hind feet; named like a Truebones animal, with a biped's words (Head, Foot_L, Hand_L), or not
    at all. Up is where its four legs stand, in the motion and in the rest pose alone."""
    kinema.write_bvh(bodies.quadruped(names, up=up), tmp_path / "elephant.bvh")
    motion = kinema.read_bvh(tmp_path / "elephant.bvh")  # as a file from another tool comes
    rest = motion.skeleton.rest_world().points()
    extent = np.ptp(rest, axis=0)
    assert extent[2 if up == "y" else 1] > extent[1 if up == "y" else 2]  # longer than it is tall
    assert str(guess_up_axis(motion)) == f"+{up.upper()}"
    assert str(guess_up_axis(motion.rest_pose())) == f"+{up.upper()}"


def _shipped() -> list[str]:
    return sorted(p.name for p in DATA.glob("*.bvh")) + ["sample"]


@pytest.mark.parametrize("name", _shipped())
def test_a_rest_pose_turned_upright_on_z_by_the_root_in_every_frame_is_z_up(name, tmp_path):
    """The rest pose stands on +Y, but the root's rotation turns the figure upright on +Z in every
    frame (and its path onto the Z-up floor): the frames say where the figure stands."""
    motion = kinema.read_bvh(kinema.sample_path() if name == "sample" else DATA / name)
    kinema.write_bvh(bodies.turned(motion, bodies.Y_TO_Z), tmp_path / "turned.bvh")
    turned = kinema.read_bvh(tmp_path / "turned.bvh")
    world = turned.world().positions
    assert np.allclose(world, motion.world().positions @ bodies.Y_TO_Z.T)  # the figure, turned
    assert str(guess_up_axis(turned.rest_pose())) == "+Y"
    assert str(guess_up_axis(turned)) == "+Z"
    assert str(guess_up_axis(bodies.world_turned(motion, bodies.Y_TO_Z))) == "+Z"
