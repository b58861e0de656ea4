"""Shared pieces of the synthesis tests: the two databases the issue names, and a scripted control."""

from __future__ import annotations

from functools import cache

import numpy as np

import kinema
from kinema.synthesis import database
from kinema.synthesis.controller import Control, ControlKey

from .conftest import corpus_file, mocap_file

# the mocap-db clips long enough to have a 1 s future (walk_forward is 1 s, run_forward 0.75 s)
MOCAP_CLIPS = (
    "games105_idle.bvh",
    "games105_walkF.bvh",
    "games105_walk_and_turn_left.bvh",
    "games105_walk_and_turn_right.bvh",
)
LAFAN = "lafan1_bvhtools_test.bvh"
LAFAN_START = 100  # LaFAN1 takes begin in a T-pose (frames 0-80 here); the published demos cut it too


def mocap_paths() -> list[str]:
    return [str(mocap_file(name)) for name in MOCAP_CLIPS]


@cache
def mocap_database() -> database.Database:
    """The mocap-db's four usable clips with their mirror images (60 fps, metres, Y up)."""
    paths = mocap_paths()
    return database.build_database([kinema.read_bvh(p) for p in paths], list(MOCAP_CLIPS), mirror=True)


@cache
def lafan_clip() -> kinema.Motion:
    return kinema.read_bvh(corpus_file(LAFAN))[LAFAN_START:]


@cache
def lafan_database() -> database.Database:
    """LaFAN1's four minutes of walking (after the T-pose) with the mirror image (30 fps, centimetres)."""
    return database.build_database([lafan_clip()], [LAFAN], mirror=True)


def key(time: float, speed: float, facing: float) -> ControlKey:
    """A key walking at ``speed`` m/s toward ``facing`` degrees (velocity along the facing, Y-up)."""
    f = np.radians(facing)
    return ControlKey(time, (speed * np.sin(f), speed * np.cos(f)), facing)


def script(walk: float, slow: float) -> Control:
    """60 s of starts, stops, turns (90, 120, 180 degrees) and speed changes."""
    keys = (
        key(0, 0, 0),
        key(2, walk, 0),
        key(8, walk, 90),
        key(14, 0, 90),
        key(17, walk, 90),
        key(22, walk, -30),
        key(28, walk, 150),
        key(34, 0, 150),
        key(37, slow, 60),
        key(43, walk, 60),
        key(48, walk, -90),
        key(54, 0, -90),
    )
    return Control(60.0, keys)
