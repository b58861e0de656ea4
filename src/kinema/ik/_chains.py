"""Joints, chains and sub-skeletons: the bookkeeping every solver shares.

A solver works on the joints that matter to it: the effectors, the joints it moves and
their ancestors. :func:`sub_motion` cuts those out of a motion as a motion of their own
(same channels, same offset rule), so the core's forward kinematics and Euler encoder run
on a few joints instead of the whole skeleton.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..errors import IKError
from ..motion import Motion
from ..skeleton import ROTATION_CHANNELS, Skeleton

JointRef = int | str


def joint_index(skeleton: Skeleton, joint: JointRef) -> int:
    """The index of ``joint`` (a name or an index); a :class:`~kinema.errors.JointError` names the closest joint."""
    if isinstance(joint, str):
        return skeleton.index(joint)
    j = int(joint)
    if not 0 <= j < skeleton.num_joints:
        raise IKError(f"joint index {j} is outside the skeleton's {skeleton.num_joints} joints")
    return j


def closure(skeleton: Skeleton, joints: Iterable[int]) -> np.ndarray:
    """``joints`` and all their ancestors, sorted (so every parent precedes its children)."""
    out: set[int] = set()
    for j in joints:
        out.update(skeleton.chain(j))
    return np.array(sorted(out), dtype=np.int64)


def rotation_columns(skeleton: Skeleton, joint: int) -> np.ndarray:
    """The motion columns of ``joint``'s rotation channels, in channel order."""
    start = skeleton.channel_starts[joint]
    return np.array(
        [start + k for k, c in enumerate(skeleton.channels[joint]) if c in ROTATION_CHANNELS], dtype=np.int64
    )


def position_columns(skeleton: Skeleton, joint: int) -> tuple[np.ndarray, np.ndarray]:
    """``(axes, columns)`` of ``joint``'s position channels."""
    joints, axes, cols = skeleton.position_channels
    hit = joints == joint
    return axes[hit], cols[hit]


def require_rotations(skeleton: Skeleton, joints: Sequence[int], method: str) -> None:
    """Raise :class:`IKError` unless every joint has three rotation channels (the rotation solvers need them)."""
    for j in joints:
        if len(skeleton.rotation_orders[j]) != 3:
            raise IKError(
                f"{method}: joint {skeleton.names[j]!r} has {len(skeleton.rotation_orders[j])} rotation channels, "
                "this solver needs 3 on every joint it turns (method='dls' works with any channels)"
            )


def subskeleton(skeleton: Skeleton, joints: np.ndarray) -> tuple[Skeleton, np.ndarray]:
    """The skeleton of an ancestor-closed, sorted set of ``joints``, and the motion columns it keeps."""
    joints = np.asarray(joints, dtype=np.int64)
    where = {int(j): k for k, j in enumerate(joints)}
    parents = [where[int(p)] if p >= 0 else -1 for p in skeleton.parents[joints]]
    cols = np.concatenate(
        [skeleton.channel_starts[j] + np.arange(len(skeleton.channels[j])) for j in joints] or [np.zeros(0, np.int64)]
    ).astype(np.int64)
    sub = Skeleton(
        names=tuple(skeleton.names[j] for j in joints),
        parents=np.array(parents, dtype=np.int64),
        offsets=skeleton.offsets[joints],
        channels=tuple(skeleton.channels[j] for j in joints),
    )
    return sub, cols


def sub_motion(motion: Motion, sub: Skeleton, cols: np.ndarray, values: np.ndarray | None = None) -> Motion:
    """The motion of the sub-skeleton ``sub`` (columns ``cols`` of ``values``, default the motion's own)."""
    rows = motion.values if values is None else values
    return Motion(sub, rows[:, cols], motion.frame_time, offset_rule=motion.offset_rule)


def rows_of(values: np.ndarray, frames: np.ndarray | None) -> np.ndarray:
    """``values[frames]``, as a view when ``frames`` is a contiguous run (no copy of every column)."""
    if frames is None:
        return values
    frames = np.asarray(frames)
    if len(frames) and frames[-1] - frames[0] == len(frames) - 1 and np.all(np.diff(frames) == 1):
        return values[int(frames[0]) : int(frames[-1]) + 1]
    return values[frames]


def encode_rotations(
    motion: Motion, joints: Sequence[int], rotations: np.ndarray, frames: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """New channel values for some joints' rotations, through the core's Euler encoder.

    ``rotations`` are local rotations of ``joints`` at ``frames`` (a contiguous run, default all),
    matrices ``(F, n, 3, 3)`` or quaternions ``(F, n, 4)``. Returns ``(columns, values)``:
    continuous Euler angles on the branch of the motion's values at the first frame, so a
    rotation that did not change writes back (to rounding) the numbers it was read with.
    """
    skel = motion.skeleton
    joints = [int(j) for j in joints]
    sub = Skeleton(
        names=tuple(skel.names[j] for j in joints),
        parents=-np.ones(len(joints), dtype=np.int64),
        offsets=np.zeros((len(joints), 3)),
        channels=tuple(tuple(c for c in skel.channels[j] if c in ROTATION_CHANNELS) for j in joints),
    )
    cols = np.concatenate([rotation_columns(skel, j) for j in joints]).astype(np.int64)
    part = Motion(sub, rows_of(motion.values, frames)[:, cols], motion.frame_time, offset_rule=motion.offset_rule)
    return cols, part.with_local(rotations=rotations).values


def limb(skeleton: Skeleton, joint: int) -> list[int]:
    """The ancestors of ``joint`` up to the joint where its limb meets the rest of the body.

    Walks up from the parent while each joint has one child: a hand gives forearm, upper arm
    and clavicle (stopping below the chest, where the neck and the other arm branch off).
    Nearest first. At least the parent, when there is one.
    """
    kids = skeleton.child_lists
    out: list[int] = []
    p = int(skeleton.parents[joint])
    while p >= 0:
        out.append(p)
        parent = int(skeleton.parents[p])
        if parent < 0 or len(kids[parent]) != 1:
            break
        p = parent
    return out


def path(skeleton: Skeleton, a: int, b: int) -> tuple[list[int], int]:
    """The joints on the way from ``a`` up to their lowest common ancestor and down to ``b``, and that ancestor.

    ``a`` and ``b`` themselves are left out; the common ancestor is included.
    """
    up_a, up_b = skeleton.chain(a), skeleton.chain(b)
    if up_a[0] != up_b[0]:
        raise IKError(f"joints {skeleton.names[a]!r} and {skeleton.names[b]!r} are in different hierarchies")
    k = 0
    while k < min(len(up_a), len(up_b)) and up_a[k] == up_b[k]:
        k += 1
    common = up_a[k - 1]
    joints = [j for j in up_a[k - 1 :] + up_b[k:] if j not in (a, b)]
    return joints, common


def nearest(skeleton: Skeleton, joint: int, count: int) -> list[int]:
    """The ``count`` nearest ancestors of ``joint`` that have rotation channels, nearest first."""
    out = [a for a in skeleton.ancestors(joint) if skeleton.rotation_orders[a]][:count]
    if not out:
        raise IKError(f"joint {skeleton.names[joint]!r} has no ancestor with rotation channels to move it")
    return out
