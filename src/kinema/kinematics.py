"""Forward kinematics: the global frame of every link, T = J0 L1 J1 L2 J2 ...

Each joint's local transform is a rotation ``R_j`` and a translation ``t_j`` (the
OFFSET, with any position channels applied). Its global frame is its parent's
frame times the local one::

    R_world[j] = R_world[p] @ R_j
    p_world[j] = p_world[p] + R_world[p] @ t_j

An End Site is a point fixed in its joint's frame: ``R_world[j] @ offset + p_world[j]``.

This module is kinema's one implementation of that product. It runs over blocks of
frames on kinema's thread pool (:mod:`kinema._blocks`), each block in a frames-last
layout in which every matrix entry is one contiguous run of frames, with one short
loop over ``parents``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._blocks import BLOCK, Scratch, map_blocks
from .rotations import matrix_from_quat

# FK's blocks of frames: 2,040, not 2,048. Runs of 2,048 float64 lie 16 KiB apart, all in one
# cache set, and the transpose from frames-last to frames-first, which reads every run of a
# block at once, then evicts what it is about to read (30% slower); 2,040 keeps them 255
# cache lines apart and every array contiguous.
FK_BLOCK = BLOCK - 8

# fills one block's local transforms, frames last: local(start, stop, rotations (J, 3, 3, n), translations (J, 3, n))
LocalBlock = Callable[[int, int, np.ndarray, np.ndarray], None]


@dataclass(frozen=True)
class WorldPose:
    """World positions and orientations of every joint and End Site.

    Arrays have the leading axes of the motion they came from (frames first):
    ``positions (..., J, 3)``, ``rotations (..., J, 3, 3)``,
    ``end_positions (..., E, 3)``, and ``end_rotations (..., E, 3, 3)`` (an End Site
    turns with its joint).
    """

    positions: np.ndarray
    rotations: np.ndarray
    end_positions: np.ndarray
    end_parents: np.ndarray

    @property
    def end_rotations(self) -> np.ndarray:
        return self.rotations[..., self.end_parents, :, :]

    def points(self) -> np.ndarray:
        """Joints then End Sites, ``(..., J + E, 3)``: every point a figure is drawn through."""
        return np.concatenate([self.positions, self.end_positions], axis=-2)

    def point(self, joint: int | np.ndarray, local_point: np.ndarray) -> np.ndarray:
        """World position of a point given in ``joint``'s local frame, for every frame."""
        return transform_points(self.rotations, self.positions, joint, local_point)

    def transforms(self) -> np.ndarray:
        """Homogeneous 4x4 global transforms ``(..., J, 4, 4)``."""
        t = np.zeros(self.rotations.shape[:-2] + (4, 4))
        t[..., :3, :3] = self.rotations
        t[..., :3, 3] = self.positions
        t[..., 3, 3] = 1.0
        return t


def forward_kinematics(
    parents: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    *,
    end_parents: np.ndarray | None = None,
    end_offsets: np.ndarray | None = None,
) -> WorldPose:
    """The world pose from local rotations and translations.

    ``rotations`` are matrices ``(..., J, 3, 3)`` or unit quaternions ``(..., J, 4)``,
    ``translations`` ``(..., J, 3)``; leading axes broadcast. ``parents[j] < j`` must
    hold (``-1`` for roots). End Sites, when given, are ``end_parents (E,)`` with
    ``end_offsets (E, 3)`` in their joint's frame.
    """
    parents = np.asarray(parents, dtype=np.int64)
    rotations = np.asarray(rotations, dtype=np.float64)
    translations = np.asarray(translations, dtype=np.float64)
    joints = len(parents)
    quats = rotations.shape[-1] == 4
    rot_lead = rotations.shape[:-2] if quats else rotations.shape[:-3]
    lead = np.broadcast_shapes(rot_lead, translations.shape[:-2])
    rot_tail = (joints, 4) if quats else (joints, 3, 3)
    rot = np.broadcast_to(rotations, lead + rot_tail).reshape((-1,) + rot_tail)
    trans = np.broadcast_to(translations, lead + (joints, 3)).reshape(-1, joints, 3)

    def local(start: int, stop: int, rotations: np.ndarray, translations: np.ndarray) -> None:
        r = matrix_from_quat(rot[start:stop]) if quats else rot[start:stop]
        rotations[...] = r.transpose(1, 2, 3, 0)
        translations[...] = trans[start:stop].transpose(1, 2, 0)

    pose = world_from_blocks(parents, len(trans), local, end_parents, end_offsets)
    return WorldPose(
        pose.positions.reshape(lead + pose.positions.shape[1:]),
        pose.rotations.reshape(lead + pose.rotations.shape[1:]),
        pose.end_positions.reshape(lead + pose.end_positions.shape[1:]),
        pose.end_parents,
    )


def world_from_blocks(
    parents: np.ndarray,
    frames: int,
    local: LocalBlock,
    end_parents: np.ndarray | None = None,
    end_offsets: np.ndarray | None = None,
) -> WorldPose:
    """The world pose of ``frames`` frames whose local transforms ``local(start, stop, rotations,
    translations)`` writes block by block, in the frames-last layout. Callers that can build
    that layout directly (a motion decoding its Euler channels) skip a transpose. Each
    thread's work arrays are reused from block to block (:class:`~kinema._blocks.Scratch`)."""
    parents = np.asarray(parents, dtype=np.int64)
    order = parents.tolist()
    joints = len(order)
    ends = np.zeros(0, np.int64) if end_parents is None else np.asarray(end_parents, dtype=np.int64)
    tips = np.zeros((0, 3)) if end_offsets is None else np.asarray(end_offsets, dtype=np.float64).reshape(-1, 3)
    rotations = np.empty((frames, joints, 3, 3))
    positions = np.empty((frames, joints, 3))
    end_positions = np.empty((frames, len(ends), 3))
    scratch = Scratch()

    def block(start: int, stop: int) -> None:
        n = stop - start
        local_rot = scratch.array("local rotations", (joints, 3, 3, n))
        local_pos = scratch.array("local translations", (joints, 3, n))
        local(start, stop, local_rot, local_pos)
        world_rot = scratch.array("rotations", (joints, 3, 3, n))
        world_pos = scratch.array("positions", (joints, 3, n))
        for j, p in enumerate(order):
            if p < 0:
                world_rot[j] = local_rot[j]
                world_pos[j] = local_pos[j]
            else:
                parent = world_rot[p]
                # (R_p @ R_j)[r, c] = sum_k R_p[r, k] R_j[k, c], each entry a run of frames
                np.einsum("rkn,kcn->rcn", parent, local_rot[j], out=world_rot[j])
                np.einsum("rkn,kn->rn", parent, local_pos[j], out=world_pos[j])
                world_pos[j] += world_pos[p]
        rotations[start:stop] = world_rot.transpose(3, 0, 1, 2)
        positions[start:stop] = world_pos.transpose(2, 0, 1)
        if len(ends):
            end_positions[start:stop] = _end_sites(scratch, world_rot, world_pos, ends, tips).transpose(2, 0, 1)

    for _ in map_blocks(block, frames, FK_BLOCK):
        pass
    return WorldPose(positions, rotations, end_positions, ends)


def _end_sites(
    scratch: Scratch, world_rot: np.ndarray, world_pos: np.ndarray, ends: np.ndarray, tips: np.ndarray
) -> np.ndarray:
    """End Site positions of one block, frames last ``(E, 3, n)``: ``R[joint] @ offset + p[joint]``."""
    n = world_rot.shape[-1]
    turns = np.take(world_rot, ends, axis=0, out=scratch.array("end turns", (len(ends), 3, 3, n)), mode="clip")
    sites = np.einsum("erkn,ek->ern", turns, tips, out=scratch.array("end sites", (len(ends), 3, n)))
    sites += np.take(world_pos, ends, axis=0, out=scratch.array("end joints", (len(ends), 3, n)), mode="clip")
    return sites  # (clip: np.take then writes straight into `out`; the indices are valid)


def transform_points(
    world_rotations: np.ndarray, world_positions: np.ndarray, joint: int | np.ndarray, points: np.ndarray
) -> np.ndarray:
    """World positions of points attached to links: ``p_world = R[joint] @ point + t[joint]``.

    ``joint`` is one index or an array of them; ``points`` ``(..., 3)`` are in the
    joint's local frame (the frame its children's offsets are given in).
    """
    rot = world_rotations[..., joint, :, :]
    pos = world_positions[..., joint, :]
    points = np.asarray(points, dtype=np.float64)
    return np.matmul(rot, points[..., None])[..., 0] + pos
