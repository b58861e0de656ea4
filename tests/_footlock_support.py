"""The foot-locking tests' own contact detector and drift measure, written from the issue's definition with
numpy (kinema.ik is not called to measure), and the true units of the corpus files.

A toe or an ankle is planted while it is within 3 cm of its planted height (its median height over the
frames it stands still, slower than 0.1 m/s) and slower than 0.4 m/s (central differences) for at least
4 frames; a contact's drift is the largest displacement of the planted joint from where it was on the
contact's first frame. Lengths are in metres through the units tests/data/corpus_axes.tsv records for each
file (read off renders), not through kinema's guess.
"""

from __future__ import annotations

import csv
from functools import cache

import numpy as np

import kinema

from .conftest import DATA


@cache
def true_axes() -> dict[str, tuple[np.ndarray, float]]:
    """Up vector and metres per unit of each file, from tests/data/corpus_axes.tsv (mocap-db files by bare name)."""
    with open(DATA / "corpus_axes.tsv", newline="") as f:
        rows = csv.DictReader((line for line in f if not line.startswith("#")), delimiter="\t")
        out = {}
        for row in rows:
            if row["up"] and row["metres_per_unit"]:
                up = np.zeros(3)
                up["XYZ".index(row["up"][1])] = 1.0 if row["up"][0] == "+" else -1.0
                out[row["file"].removeprefix("mocap-db/")] = (up, float(row["metres_per_unit"]))
    return out


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True in a 1-D boolean array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def central_speeds(points: np.ndarray, fps: float) -> np.ndarray:
    """Speeds ``(F, K)`` of points ``(F, K, 3)``: central differences inside, one-sided at the ends."""
    v = np.empty(points.shape[:2])
    v[1:-1] = np.linalg.norm(points[2:] - points[:-2], axis=-1) * fps / 2.0
    v[0] = np.linalg.norm(points[1] - points[0], axis=-1) * fps
    v[-1] = np.linalg.norm(points[-1] - points[-2], axis=-1) * fps
    return v


def planted(points: np.ndarray, up: np.ndarray, fps: float) -> np.ndarray:
    """The issue's contacts ``(F, K)`` of points ``(F, K, 3)`` in metres (see the module's description)."""
    heights = points @ up
    speed = central_speeds(points, fps)
    contact = np.zeros(heights.shape, bool)
    for k in range(heights.shape[1]):
        level = np.median(heights[speed[:, k] < 0.1, k])
        candidate = (np.abs(heights[:, k] - level) < 0.03) & (speed[:, k] < 0.4)
        for a, b in true_runs(candidate):
            if b - a >= 4:
                contact[a:b, k] = True
    return contact


def drift_mm(points: np.ndarray, contact: np.ndarray) -> list[np.ndarray]:
    """For each point, each contact's drift in millimetres."""
    return [
        np.array(
            [np.linalg.norm(points[a:b, k] - points[a, k], axis=-1).max() * 1000 for a, b in true_runs(contact[:, k])]
        )
        for k in range(contact.shape[1])
    ]


# the ankle and toe of each foot, by rig (named here, not found by kinema): LaFAN1, GAMES-105, CMU
RIGS = (
    ("LeftFoot", "LeftToe", "RightFoot", "RightToe"),
    ("lAnkle", "lToeJoint", "rAnkle", "rToeJoint"),
    ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"),
)


def foot_points(m: kinema.Motion, metres: float) -> np.ndarray:
    """World positions (metres) of the left ankle, left toe, right ankle, right toe ``(F, 4, 3)``."""
    names = set(m.skeleton.names)
    rig = next(r for r in RIGS if names.issuperset(r))
    return m.world().positions[:, [m.skeleton.index(n) for n in rig]] * metres
