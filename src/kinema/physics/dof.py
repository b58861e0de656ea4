"""The character's degrees of freedom besides the roots' free joints, and their coordinates.

Every channel of a non-root BVH joint is one MuJoCo joint: a slide per position channel, then a
hinge per rotation channel, in the file's channel order, bodies depth-first (MuJoCo's numbering
of nested bodies). :mod:`.character` describes the character with them and :mod:`.qpos` maps
motions onto them; this module needs neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion
from ..rotations import euler_unroll
from ..skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, Skeleton


@dataclass(frozen=True)
class Dof:
    """One degree of freedom besides the roots' free joints: a MuJoCo hinge or slide joint."""

    name: str  # "{joint}_{channel}", e.g. "LeftArm_Zrotation"
    joint: int  # the BVH joint (and body) it moves
    kind: str  # "hinge" or "slide"
    axis: int  # 0, 1, 2: X, Y, Z of the joint's frame (a slide: of its parent's frame)
    column: int  # its channel's column in the motion's values


def body_order(skeleton: Skeleton) -> tuple[int, ...]:
    """Joints depth-first from each root, children in index order: the order MuJoCo numbers nested bodies."""
    order: list[int] = []
    stack = [int(r) for r in skeleton.roots[::-1]]
    kids = skeleton.child_lists
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids[j]))
    return tuple(order)


def skeleton_dofs(skeleton: Skeleton) -> tuple[Dof, ...]:
    """The hinges and slides of ``skeleton``, in MuJoCo's order (each body's slides, then its hinges)."""
    out: list[Dof] = []
    starts = skeleton.channel_starts
    for j in body_order(skeleton):
        if skeleton.parents[j] < 0:
            continue  # a free joint
        chans = skeleton.channels[j]
        name = skeleton.names[j]
        for kind, names in (("slide", POSITION_CHANNELS), ("hinge", ROTATION_CHANNELS)):
            for k, c in enumerate(chans):
                if c in names:
                    out.append(Dof(f"{name}_{c}", j, kind, names.index(c), int(starts[j] + k)))
    return tuple(out)


def ancestry(parents: np.ndarray) -> np.ndarray:
    """``(J, J)`` bool: ``[j, a]`` when joint ``a`` is ``j`` or one of its ancestors (parents precede children)."""
    n = len(parents)
    out = np.eye(n, dtype=bool)
    for j in range(n):  # sequential: a joint's row is its parent's plus itself
        p = parents[j]
        if p >= 0:
            out[j] |= out[p]
    return out


def qpos_from_motion_dofs(motion: Motion, dofs: tuple[Dof, ...], scale: float) -> np.ndarray:
    """The hinge and slide coordinates ``(frames, len(dofs))`` of ``motion``.

    Hinges in radians, continuous in time (:func:`~kinema.rotations.euler_unroll`); slides in
    metres (``scale`` per file unit) from the OFFSET.
    """
    skel = motion.skeleton
    out = np.empty((motion.num_frames, len(dofs)))
    column = {d.column: k for k, d in enumerate(dofs)}
    for order, _joints, cols in skel.rotation_groups:
        hit = np.array([[c in column for c in row] for row in cols])
        rows = np.flatnonzero(hit.all(axis=1))
        if not len(rows):
            continue  # the roots' rotations are in their free joints
        angles = euler_unroll(motion.values[:, cols[rows]], order, degrees=True, axis=0)  # (F, n, k)
        targets = np.array([[column[c] for c in cols[r]] for r in rows])
        out[:, targets] = np.radians(angles)
    slides = [(k, d) for k, d in enumerate(dofs) if d.kind == "slide"]
    if slides:
        joints = np.array([d.joint for _, d in slides])
        axes = np.array([d.axis for _, d in slides])
        translations = motion.local_translations()
        out[:, [k for k, _ in slides]] = (translations[:, joints, axes] - skel.offsets[joints, axes]) * scale
    return out
