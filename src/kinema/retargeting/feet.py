"""The feet of a retargeting: their points, the ground under them, and the source's contacts on the target."""

from __future__ import annotations

import numpy as np

from ..body import UpAxis
from ..ik.contacts import Contacts
from ..kinematics import WorldPose
from ..skeleton import Skeleton
from .mapping import JointMap


def ground_height(low: np.ndarray, metres_per_unit: float) -> float:
    """A figure's ground in file units, from its feet's lowest point in each frame (``low`` ``(F,)``,
    :func:`lowest_points`): height 0 when the feet walk on it (the median lowest point within 5 cm of
    it), else where the feet are lowest (the 5th percentile: a file whose figure stands above or below
    0 has its floor there)."""
    return 0.0 if abs(float(np.median(low))) * metres_per_unit < 0.05 else float(np.percentile(low, 5))


def foot_points(skeleton: Skeleton, roles) -> tuple[list[int], list[int]]:
    """The feet's joints (ankles, toes) and the End Sites below them (indices into End Sites)."""
    joints = [j for a, t in roles.feet for j in (a, t) if j is not None]
    below = set()
    for j in joints:
        below.update(int(x) for x in skeleton.subtree(j))
    sites = [k for k, p in enumerate(skeleton.end_parents) if int(p) in below]
    return sorted(below), sites


def lowest_points(pose: WorldPose, joints: list[int], sites: list[int], up: UpAxis) -> np.ndarray:
    """The height along ``up`` of the lowest of the given joints and End Sites, per frame ``(F,)``."""
    pts = [pose.positions[:, joints]]
    if sites:
        pts.append(pose.end_positions[:, sites])
    return (np.concatenate(pts, axis=1) @ up.vector).min(axis=1)


def target_contacts(
    jm: JointMap, up: UpAxis, metres_per_unit: float, positions: np.ndarray, found: Contacts
) -> Contacts:
    """The source's contacts on the target's feet: each target ankle and toe takes the flags of the source
    joint it follows (a toe the source has none of, its ankle's)."""
    t_to_s = jm.source_of()
    names, idx, flags = [], [], []
    for (ta, tt), (sa, _) in zip(jm.target_roles.feet, jm.source_roles.feet):
        for t in (ta, tt):
            if t is None:
                continue
            s = t_to_s.get(t, sa)
            s_name = jm.source.names[s]
            if s_name not in found.joints:
                s_name = jm.source.names[sa]
            names.append(jm.target.names[t])
            idx.append(t)
            flags.append(found.of(s_name))
    contact = np.stack(flags, axis=1) if flags else np.zeros((len(positions), 0), bool)
    heights = positions[:, idx] @ up.vector
    levels = np.array(
        [np.median(heights[contact[:, k], k]) if contact[:, k].any() else heights[:, k].min() for k in range(len(idx))]
    )
    return Contacts(
        tuple(names),
        contact,
        levels,
        up,
        metres_per_unit,
        found.height,
        found.speed,
        found.window,
        found.lift,
        tuple(idx),
    )
