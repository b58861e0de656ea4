"""Motions as MuJoCo generalized coordinates (``qpos``) and back, for every frame at once.

A root's free joint holds its world position (metres, Z up) and orientation quaternion
(w, x, y, z): the file's pose turned by the character's up rotation and scaled. A slide joint
holds its channel's displacement from the OFFSET in metres; a hinge its channel's angle in
radians, made continuous in time by the core's :func:`~kinema.rotations.euler_unroll` (the
same rotations, without 360-degree jumps or Euler branch flips, so velocities by finite
differences mean something). Back from ``qpos``, the joints' rotations and translations go
through the core's encoder (:meth:`kinema.Motion.with_local`) onto the skeleton's own channels.
"""

from __future__ import annotations

import numpy as np

from ..errors import PhysicsError
from ..motion import Motion
from ..rotations import (
    matrix_from_euler,
    matrix_from_quat,
    quat_from_euler,
    quat_from_matrix,
    quat_mul,
    quat_unroll,
)
from .character import Character
from .dof import qpos_from_motion_dofs


def _root_quaternions(motion: Motion, root: int) -> np.ndarray:
    """The root's local rotation ``(frames, 4)`` from its channels, continuous in time."""
    skel = motion.skeleton
    for order, joints, cols in skel.rotation_groups:
        hit = np.flatnonzero(joints == root)
        if len(hit):
            q = quat_from_euler(motion.values[:, cols[hit[0]]], order, degrees=True)
            return quat_unroll(q, axis=0)
    return np.tile([1.0, 0.0, 0.0, 0.0], (motion.num_frames, 1))


def qpos_from_motion(character: Character, motion: Motion) -> np.ndarray:
    """MuJoCo's ``qpos`` ``(frames, nq)`` for every frame of ``motion`` (on the character's skeleton)."""
    if motion.skeleton != character.skeleton:
        raise PhysicsError("the motion's skeleton is not the character's")
    qpos = np.empty((motion.num_frames, character.nq))
    qpos[:, character.dof_qpos] = qpos_from_motion_dofs(motion, character.dofs, character.metres_per_unit)
    rot, scale = character.rotation, character.metres_per_unit
    up_quat = quat_from_matrix(rot)
    translations = motion.local_translations()
    for root, adr in character.root_qpos.items():
        qpos[:, adr : adr + 3] = translations[:, root] @ rot.T * scale
        quat = quat_mul(up_quat, _root_quaternions(motion, root))
        qpos[:, adr + 3 : adr + 7] = quat_unroll(quat, axis=0)
    return qpos


def local_from_qpos(character: Character, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations ``(frames, J, 3, 3)`` and translations ``(frames, J, 3)`` (file units) of ``qpos``."""
    skel = character.skeleton
    qpos = np.asarray(qpos, dtype=np.float64).reshape(-1, character.nq)
    frames = len(qpos)
    rotations = np.broadcast_to(np.eye(3), (frames, skel.num_joints, 3, 3)).copy()
    translations = np.broadcast_to(skel.offsets, (frames, skel.num_joints, 3)).copy()
    scale = character.metres_per_unit
    hinges: dict[int, list[int]] = {}
    for k, d in enumerate(character.dofs):
        if d.kind == "hinge":
            hinges.setdefault(d.joint, []).append(k)
        else:
            translations[:, d.joint, d.axis] += qpos[:, character.dof_qpos[k]] / scale
    by_order: dict[str, list[tuple[int, list[int]]]] = {}
    for j, ks in hinges.items():
        order = "".join("XYZ"[character.dofs[k].axis] for k in ks)
        by_order.setdefault(order, []).append((j, ks))
    for order, rows in by_order.items():
        joints = [j for j, _ in rows]
        adr = character.dof_qpos[np.array([ks for _, ks in rows])]  # (n, k)
        rotations[:, joints] = matrix_from_euler(qpos[:, adr], order)
    for root, adr in character.root_qpos.items():
        rotations[:, root] = character.rotation.T @ matrix_from_quat(qpos[:, adr + 3 : adr + 7])
        translations[:, root] = qpos[:, adr : adr + 3] @ character.rotation / scale
    return rotations, translations


def motion_from_qpos(
    character: Character, qpos: np.ndarray, frame_time: float, *, reference: Motion | None = None
) -> Motion:
    """The motion on the character's skeleton whose frames are ``qpos`` ``(frames, nq)``.

    Encoded by the core (:meth:`kinema.Motion.with_local`): each joint's channels in its own
    order, continuous, on the Euler branch nearest ``reference``'s first frame when given.
    Joints without the channels to express a transform keep the part they can.
    """
    rotations, translations = local_from_qpos(character, qpos)
    blank = Motion(
        character.skeleton,
        np.zeros((len(rotations), character.skeleton.num_channels)),
        frame_time,
        offset_rule=character.offset_rule,
    )
    ref = reference.values[0] if reference is not None and reference.num_frames else None
    return blank.with_local(rotations, translations, reference=ref)
