"""World-space exports: forward-kinematics results as NPZ arrays or a CSV table (each written whole or not at all)."""

from __future__ import annotations

import csv
import os

import numpy as np

from ..motion import Motion
from ._npz import write_arrays
from ._output import output_path


def write_npz(motion: Motion, path: str | os.PathLike) -> None:
    """World positions and rotations of every joint and End Site, all frames.

    Keys: ``names`` (J,), ``parents`` (J,) int, ``frame_time`` float,
    ``positions`` (F, J, 3), ``rotations`` (F, J, 3, 3), ``end_parents`` (E,) int,
    ``end_positions`` (F, E, 3), all float64 in the file's units. As with
    ``numpy.savez``, ``.npz`` is appended to a path without it.
    """
    pose = motion.world()
    skeleton = motion.skeleton
    path = os.fspath(path)
    write_arrays(
        path if path.endswith(".npz") else path + ".npz",
        {
            "names": np.array(skeleton.names, dtype=str),
            "parents": skeleton.parents,
            "frame_time": np.array(motion.frame_time, dtype=np.float64),
            "positions": pose.positions,
            "rotations": pose.rotations,
            "end_parents": skeleton.end_parents,
            "end_positions": pose.end_positions,
        },
    )


def write_csv(motion: Motion, path: str | os.PathLike) -> None:
    """One row per frame, columns ``<joint>.x,<joint>.y,<joint>.z`` of world positions."""
    positions = motion.world().positions.reshape(motion.num_frames, -1)
    with output_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([f"{name}.{axis}" for name in motion.skeleton.names for axis in "xyz"])
        writer.writerows(positions.tolist())
