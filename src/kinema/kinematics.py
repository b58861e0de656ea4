"""Forward kinematics: the global frame of every link, T = J0 L1 J1 L2 J2 ...

Each joint's local transform is a rotation ``R_j`` and a translation ``t_j`` (the
OFFSET, with any position channels applied). Its global frame is its parent's
frame times the local one::

    R_world[j] = R_world[p] @ R_j
    p_world[j] = p_world[p] + R_world[p] @ t_j

computed for all frames at once with one short loop over ``parents``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def forward_kinematics(
    parents: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations ``(..., J, 3, 3)`` and positions ``(..., J, 3)`` from local ones.

    ``rotations`` is ``(..., J, 3, 3)`` and ``translations`` ``(..., J, 3)``; leading
    axes broadcast. ``parents[j] < j`` must hold (``-1`` for roots).
    """
    rotations = np.asarray(rotations, dtype=np.float64)
    translations = np.asarray(translations, dtype=np.float64)
    lead = np.broadcast_shapes(rotations.shape[:-3], translations.shape[:-2])
    joints = len(parents)
    rotations = np.broadcast_to(rotations, lead + (joints, 3, 3)).reshape(-1, joints, 3, 3)
    translations = np.broadcast_to(translations, lead + (joints, 3)).reshape(-1, joints, 3)
    # joints-first layout with frames last: every entry is one contiguous run of frames
    world_rot, world_pos = forward_kinematics_soa(
        parents,
        np.ascontiguousarray(rotations.transpose(1, 2, 3, 0)),
        np.ascontiguousarray(translations.transpose(1, 2, 0)),
    )
    return (
        world_rot.transpose(3, 0, 1, 2).reshape(lead + (joints, 3, 3)),
        world_pos.transpose(2, 0, 1).reshape(lead + (joints, 3)),
    )


def forward_kinematics_soa(
    parents: np.ndarray, rotations: np.ndarray, translations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The same product in the layout that makes it fast: ``rotations (J, 3, 3, N)``,
    ``translations (J, 3, N)`` with the N frames last; returns arrays of those shapes."""
    world_rot = np.empty_like(rotations)
    world_pos = np.empty_like(translations)
    for j, p in enumerate(np.asarray(parents).tolist()):
        if p < 0:
            world_rot[j] = rotations[j]
            world_pos[j] = translations[j]
        else:
            parent = world_rot[p]
            # (R_p @ R_j)[r, c] = sum_k R_p[r, k] R_j[k, c], each entry a run of frames
            np.einsum("rkn,kcn->rcn", parent, rotations[j], out=world_rot[j])
            np.sum(parent * translations[j][None, :, :], axis=1, out=world_pos[j])
            world_pos[j] += world_pos[p]
    return world_rot, world_pos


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


def end_site_pose(
    world_rotations: np.ndarray, world_positions: np.ndarray, end_parents: np.ndarray, end_offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World positions and rotations of End Sites (an End Site turns with its joint)."""
    end_rot = world_rotations[..., end_parents, :, :]
    end_pos = transform_points(world_rotations, world_positions, end_parents, end_offsets)
    return end_pos, end_rot
