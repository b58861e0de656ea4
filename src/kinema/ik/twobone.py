"""Analytic two-bone IK (hip-knee-ankle, shoulder-elbow-wrist), every frame at once.

For each frame the law of cosines gives the knee angle that puts the ankle at the target's
distance from the hip; the leg then turns about the hip, the smallest turn that carries the
hip-ankle line onto the hip-target line. The knee bends about the limb's hinge: one axis
per clip in the upper bone's frame, the mean normal of the hip-knee-ankle plane weighted by
how clearly each frame bends, so a smooth target path gives a smooth motion and the knee
never flips, even where the original limb is straight or overextended (there the plane's
own normal is noise). A pole (a point the knee
should point toward) turns the leg about the hip-target line instead. Bone lengths never
change; a target farther than the two bones reach gets the straight limb pointing at it.
No loop over frames: every step is one NumPy operation over the clip.
"""

from __future__ import annotations

import numpy as np

from ..errors import IKError
from ..figure import figure_height
from ..motion import Motion
from ._chains import JointRef, encode_rotations, joint_index, require_rotations, rows_of, subskeleton
from ._geometry import apply, between, rotation_about, transpose, unit
from ._result import IKResult, Target, warn_unreached


def frame_range(motion: Motion, frames: slice | range | tuple[int, int] | None) -> np.ndarray:
    """The frames a solver works on, as a sorted array of indices (a contiguous run)."""
    if frames is None:
        return np.arange(motion.num_frames)
    if isinstance(frames, tuple):
        frames = slice(*frames)
    if isinstance(frames, range):
        frames = slice(frames.start, frames.stop, frames.step)
    idx = np.arange(motion.num_frames)[frames]
    if len(idx) > 1 and np.any(np.diff(idx) != 1):
        raise ValueError("frames must be a contiguous run (a slice with step 1)")
    return idx


def _triangle_area(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Area of triangles with sides ``a``, ``b``, ``c``: Kahan's stable form of Heron's formula (0 if degenerate)."""
    x = np.sort(np.stack([a, b, c]), axis=0)[::-1]
    a, b, c = x[0], x[1], x[2]
    prod = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    return 0.25 * np.sqrt(np.maximum(prod, 0.0))


def solve_two_bone(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    target: np.ndarray,
    rh: np.ndarray,
    rk: np.ndarray,
    *,
    pole: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """New world rotations of the upper ``rh`` and lower ``rk`` bone's joints ``(F, 3, 3)``, and the end's position.

    ``a``, ``b``, ``c`` are the world positions of the three joints ``(F, 3)``, ``target`` where
    the end should go; ``pole`` optional points ``(F, 3)`` the middle joint should point toward.
    """
    ab, bc = b - a, c - b
    l1, l2 = np.linalg.norm(ab, axis=-1), np.linalg.norm(bc, axis=-1)
    ac = c - a
    # the bend axis: the limb's hinge, one axis per clip in the upper joint's frame (the mean normal of the
    # hip-knee-ankle plane there, weighted by the squared sine of the bend, so frames bent clearly decide and
    # frames bent the other way, a knee overextended, count against). Not each frame's own plane normal: near
    # straight that is noise, and on a knee with three rotation channels it swings tens of degrees within a
    # few frames as the limb passes straight sideways; a knee re-solved to bend more than the original would
    # swing its knee sideways with it. The hinge turns with the upper bone, so the knee bends one way, about
    # an axis as smooth as the hip's rotation; any axis across the upper bone reproduces the original posture
    # for the original target (the component of the lower bone along it is kept).
    n = np.cross(ab, bc)
    sin = np.linalg.norm(n, axis=-1) / np.maximum(l1 * l2, 1e-300)
    n_local = apply(transpose(rh), unit(n))
    hinge = np.sum((n_local * (sin * sin)[..., None]).reshape(-1, 3), axis=0)
    if not np.any(sin > 1e-6):  # a limb straight in every frame: bend about the upper joint's x axis (z along it)
        bone = unit(apply(transpose(rh), ab).reshape(-1, 3)[0])
        hinge = np.array([0.0, 0.0, 1.0]) if abs(bone[0]) > 0.99 else np.array([1.0, 0.0, 0.0])
    elif not np.any(unit(hinge)):  # bent both ways alike: the most bent frame's axis
        hinge = n_local.reshape(-1, 3)[int(np.argmax(sin))]
    n = apply(rh, np.broadcast_to(unit(hinge), n_local.shape))
    n = unit(n - np.sum(n * ab, axis=-1, keepdims=True) * ab / np.maximum(l1**2, 1e-300)[..., None])

    to_target = target - a
    dist = np.linalg.norm(to_target, axis=-1)
    u_t = np.where((dist > 1e-12 * (l1 + l2))[..., None], unit(to_target), unit(ac))
    # turns about n keep each bone's component along n: solve the triangle in the plane normal to n
    off = np.sum(bc * n, axis=-1)
    ab_p, bc_p = ab, bc - off[..., None] * n
    l1p, l2p = l1, np.linalg.norm(bc_p, axis=-1)
    reach = np.clip(np.sqrt(np.maximum(dist**2 - off**2, 0.0)), np.abs(l1p - l2p), l1p + l2p)
    ac_p = ab_p + bc_p
    # signed angles about n: from a->c to a->b at the upper joint (negative for a limb bent about +n), and the
    # bend from the upper bone's direction to the lower's; atan2 keeps full precision near a straight limb
    hip0 = np.arctan2(np.sum(np.cross(ac_p, ab_p) * n, axis=-1), np.sum(ac_p * ab_p, axis=-1))
    bend0 = np.arctan2(np.sum(np.cross(ab_p, bc_p) * n, axis=-1), np.sum(ab_p * bc_p, axis=-1))
    area4 = 4.0 * _triangle_area(l1p, l2p, reach)
    hip1 = -np.arctan2(area4, l1p**2 + reach**2 - l2p**2)
    bend1 = np.pi - np.arctan2(area4, l1p**2 + l2p**2 - reach**2)
    q_hip = rotation_about(n, hip1 - hip0)
    q_knee = rotation_about(n, bend1 - bend0)
    c1 = a + apply(q_hip, ab) + apply(q_knee, apply(q_hip, bc))
    q_aim = between(c1 - a, u_t)
    rh_new = q_aim @ q_hip @ rh
    rk_new = q_aim @ q_knee @ q_hip @ rk
    if pole is not None:  # turn about the hip-target line so the middle joint points at the pole
        knee = apply(q_aim @ q_hip, ab)
        k_perp = knee - np.sum(knee * u_t, axis=-1, keepdims=True) * u_t
        p = pole - a
        p_perp = p - np.sum(p * u_t, axis=-1, keepdims=True) * u_t
        ok = (np.linalg.norm(k_perp, axis=-1) > 1e-9 * l1) & (np.linalg.norm(p_perp, axis=-1) > 1e-9 * l1)
        twist = np.where(ok[..., None, None], between(k_perp, p_perp), np.eye(3))
        rh_new, rk_new = twist @ rh_new, twist @ rk_new
    end = a + apply(rh_new @ transpose(rh), ab) + apply(rk_new @ transpose(rk), bc)
    return rh_new, rk_new, end


def two_bone(
    motion: Motion,
    joint: JointRef,
    target: np.ndarray,
    *,
    pole: np.ndarray | None = None,
    orientation: np.ndarray | None = None,
    keep_orientation: bool = True,
    frames: slice | range | tuple[int, int] | None = None,
    warn: bool = True,
) -> IKResult:
    """Put ``joint`` (an ankle, a wrist) at ``target`` by turning its parent and grandparent.

    ``target`` is a world position ``(3,)`` or one per frame solved ``(F, 3)``, in file units.
    ``pole`` optional point(s) the middle joint should point toward (default: keep the
    original bend plane). The end joint keeps its world orientation (``keep_orientation``)
    or takes ``orientation`` (a world quaternion or matrix, one or per frame). Frames outside
    ``frames`` (default all) are unchanged. Out-of-reach targets give the straight limb
    toward them and an :class:`~kinema.ik.IKWarning` saying how far short it fell.
    """
    skel = motion.skeleton
    j = joint_index(skel, joint)
    k = int(skel.parents[j])
    h = int(skel.parents[k]) if k >= 0 else -1
    if h < 0:
        raise IKError(f"two_bone: joint {skel.names[j]!r} needs a parent and a grandparent")
    turned = [h, k] + ([j] if keep_orientation or orientation is not None else [])
    require_rotations(skel, turned, "two_bone")
    idx = frame_range(motion, frames)
    n = len(idx)
    goal = Target(skel.names[j], target, orientation)
    t = goal.positions(n)
    if t is None:
        raise IKError("two_bone: the target needs a position")
    chain = np.array(skel.chain(j), dtype=np.int64)
    sub, cols = subskeleton(skel, chain)
    part = Motion(sub, rows_of(motion.values, idx)[:, cols], motion.frame_time, offset_rule=motion.offset_rule)
    pose = part.world()
    ih, ik, ij = len(chain) - 3, len(chain) - 2, len(chain) - 1
    rot, pos = pose.rotations, pose.positions
    pole_pts = None if pole is None else np.broadcast_to(np.asarray(pole, dtype=np.float64), (n, 3))
    rh, rk, end = solve_two_bone(pos[:, ih], pos[:, ik], pos[:, ij], t, rot[:, ih], rot[:, ik], pole=pole_pts)
    rp = rot[:, ih - 1] if ih > 0 else np.broadcast_to(np.eye(3), (n, 3, 3))
    local = [transpose(rp) @ rh, transpose(rh) @ rk]
    if len(turned) == 3:
        world_end = goal.rotations(n) if orientation is not None else rot[:, ij]
        local.append(transpose(rk) @ world_end)
    values = motion.values.copy()
    if n:
        c, v = encode_rotations(motion, turned, np.stack(local, axis=1), idx)
        values[idx[:, None], c] = v
    out = motion.replace(values=values)
    height = figure_height(motion) or 1.0
    residual = np.linalg.norm(end - t, axis=-1)[:, None]
    angle = np.full((n, 1), np.nan)
    result = IKResult(out, (skel.names[j],), idx, residual, angle, 1e-6 * height, "two-bone")
    if warn:
        warn_unreached(result, height)
    return result
