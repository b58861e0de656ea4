"""Carrying a motion from one humanoid skeleton to another: world rotation differences, not Euler values.

Conventions. Both skeletons have a *reference pose*
(:func:`~kinema.retargeting.retarget.choose_reference`): a frame the caller names, or the first of
the rest pose (every rotation zero), the first frame and the middle frame that shows a humanoid
standing (LAFAN1's and Bandai Namco's rest poses lie along one axis; for a target motion its first
frame comes before its rest pose). The source's world is turned into the target's by the smallest
rotation ``C`` that takes the source's up axis to the target's (Z-up ``(x, y, z)`` becomes Y-up
``(x, z, -y)``, as Blender's importer does), so facing is kept; lengths are scaled by ``k``, the
ratio of the leg lengths (hip to ankle along the leg's bones), which also converts the units.

1. **Reference alignment.** The target's reference pose is turned, joint by joint from the root
   down, so that each mapped bone (a mapped joint to the mapped joints below it, or to its tip for
   a hand, a foot, a toe) points where the source's does in its reference pose: a T-pose target
   takes an A-pose source's arms, a bone along X takes a bone along Y. One segment turns by the
   smallest rotation; several (the hips to the thighs and the spine, the chest to the neck and the
   shoulders) by the best rotation of them all (Kabsch). Twist stays the target's.
2. **Transfer.** Each mapped joint's world rotation is the source's world rotation *difference*
   from its reference pose, carried into the target's world onto the aligned reference:
   ``G_t = C R_s Rref_s^T C^T A_t``. Then each frame, each mapped bone is turned the smallest
   rotation that puts it along the source's bone (a source with joints between two mapped ones
   bends along them), so every mapped limb points as the source's does.
3. **Unmapped joints.** A target joint between two mapped ones (extra spine joints, a hip joint
   below the pelvis) takes an equal share of the rotation between them (a fractional power of the
   relative rotation); any other (fingers, a tail, a root above the hips) keeps its reference
   pose's local rotation.
4. **Root.** The target's hips follow the source's hips, turned by ``C`` and scaled by ``k``, on
   the target's ground (height 0 along its up axis, unless its own frames stand elsewhere); the
   root's position channels move so the hips are there. Then the figure goes up or down by the one
   height that puts its feet' lowest point (ankles, toes and their End Sites) as high above the
   ground as the source's during the source's contacts.

Every step is whole-clip NumPy; the loops run over joints, never over frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..body import SIDES, TRUNK, UpAxis
from ..body.roles import _reach
from ..errors import RetargetError
from ..figure import guess_units, up_axis
from ..ik._geometry import apply, between, transpose, unit
from ..kinematics import WorldPose
from ..motion import Motion
from ..rotations import axis_angle_from_matrix, matrix_from_axis_angle
from ..skeleton import Skeleton
from .mapping import JointMap

_TIP_ROLES = ("hand", "foot", "toe")  # mapped ends whose bone to their tip is aligned (not the head)


@dataclass(frozen=True)
class Reference:
    """A skeleton's reference pose, no frame axis: world ``positions``/``rotations`` ``(J, 3)``/``(J, 3, 3)``,
    local ``rotations``/``translations``, and the figure's up axis and units."""

    posture: Motion  # one frame
    frame: int | None  # the frame of the file it is, None for the rest pose
    positions: np.ndarray
    rotations: np.ndarray
    local_rotations: np.ndarray
    local_translations: np.ndarray
    up: UpAxis
    metres_per_unit: float

    @property
    def skeleton(self) -> Skeleton:
        return self.posture.skeleton

    def world(self) -> WorldPose:
        return self.posture.world()


def rest_motion(skeleton: Skeleton) -> Motion:
    """The rest pose of ``skeleton`` as a one-frame motion (30 fps)."""
    return Motion(skeleton, np.zeros((0, skeleton.num_channels)), 1 / 30).rest_pose()


def reference(
    body: Skeleton | Motion,
    frame: int | None = None,
    *,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
) -> Reference:
    """The reference pose of ``body``: its ``frame``, or (None) its rest pose. The up axis and units are
    guessed from all of ``body``'s frames unless given."""
    motion = rest_motion(body) if isinstance(body, Skeleton) else body
    if frame is not None:
        if not -motion.num_frames <= frame < motion.num_frames:
            raise RetargetError(
                f"reference frame {frame}: the motion has {motion.num_frames} frames (0 to {motion.num_frames - 1})"
            )
        frame = frame % motion.num_frames
        posture = motion[frame]
    else:
        posture = motion.rest_pose()
    whole = motion if motion.num_frames else posture
    axis = up_axis(whole, up)
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(whole, axis).metres_per_unit
    pose = posture.world()
    return Reference(
        posture,
        frame,
        pose.positions[0],
        pose.rotations[0],
        posture.local_rotations()[0],
        posture.local_translations()[0],
        axis,
        mpu,
    )


# -- geometry ------------------------------------------------------------------------------------


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotations ``Q`` ``(..., 3, 3)`` that best turn the unit directions of ``a`` onto those of
    ``b`` (``(..., n, 3)``, least squares; one direction: the smallest such rotation)."""
    if a.shape[-2] == 1:
        return between(a[..., 0, :], b[..., 0, :])
    h = np.einsum("...ni,...nj->...ij", unit(b), unit(a))
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    return u @ vt


def _power(r: np.ndarray, t: float) -> np.ndarray:
    """The rotations ``r`` ``(..., 3, 3)`` to the power ``t`` (the same axis, ``t`` times the angle)."""
    return matrix_from_axis_angle(axis_angle_from_matrix(r) * t)


# -- the plan ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Segment:
    """One mapped bone: from target joint ``joint`` (source ``source``) to ``ends`` below it.

    ``target_local`` ``(n, 3)`` are the bones in the target joint's frame; each end is a mapped joint
    ``(source joint, target joint)`` or, for a tip, ``(-1, -1)`` with ``source_tip`` the source bone
    in its joint's frame. A foot's and a toe's bone follows ``source_local`` instead, a direction in the
    source joint's frame (:func:`_flat_feet`)."""

    joint: int
    source: int
    ends: tuple[tuple[int, int], ...]
    target_local: np.ndarray
    source_tip: np.ndarray | None
    source_local: np.ndarray | None = None


def _links(skeleton: Skeleton) -> np.ndarray:
    return np.linalg.norm(skeleton.offsets, axis=1)


def _tip(skeleton: Skeleton, reach: np.ndarray, joint: int) -> np.ndarray | None:
    """The bone below a mapped end (a hand, a foot): to the child that reaches farthest, else its longest
    End Site; None when it has neither."""
    kids = skeleton.child_lists[joint]
    if kids:
        link = np.linalg.norm(skeleton.offsets[list(kids)], axis=1)
        best = max(kids, key=lambda c: (link[kids.index(c)] + reach[c], -c))
        v = skeleton.offsets[best]
    else:
        sites = skeleton.end_offsets[skeleton.end_parents == joint]
        if not len(sites):
            return None
        v = sites[np.argmax(np.linalg.norm(sites, axis=1))]
    return v if np.linalg.norm(v) > 0 else None


def nearest_mapped_ancestor(skeleton: Skeleton, joint: int, mapped: set[int] | dict) -> int | None:
    return next((a for a in skeleton.ancestors(joint) if a in mapped), None)


def segments(joint_map: JointMap, source_ref: Reference, target_ref: Reference) -> list[Segment]:
    """The mapped bones of :func:`plan` (see :class:`Segment`), target parents first."""
    src_skel, tgt_skel = joint_map.source, joint_map.target
    t_to_s = joint_map.source_of()
    roles = {j: r for r, j in joint_map.target_roles.joints.items()}
    s_reach, t_reach = _reach(src_skel, _links(src_skel)), _reach(tgt_skel, _links(tgt_skel))
    below: dict[int, list[int]] = {t: [] for t in t_to_s}
    for t in t_to_s:
        top = nearest_mapped_ancestor(tgt_skel, t, t_to_s)
        if top is not None:
            below[top].append(t)
    out = []
    for t, s in sorted(t_to_s.items()):
        ends = []
        for e in below[t]:
            se = t_to_s[e]
            if nearest_mapped_ancestor(src_skel, se, set(t_to_s.values())) == s:
                ends.append((se, e))
        pt, rt = target_ref.positions, target_ref.rotations
        if ends:
            local = np.array([apply(transpose(rt[t]), pt[e] - pt[t]) for _, e in ends])
            keep = np.linalg.norm(local, axis=1) > 1e-9 * (1 + np.abs(pt).max())
            ends = [x for x, k in zip(ends, keep) if k]
            if ends:
                out.append(Segment(t, s, tuple(ends), local[keep], None))
            continue
        role = roles.get(t, "")
        if not any(role.endswith(r) for r in _TIP_ROLES) and t in roles:
            continue
        tt, ts = _tip(tgt_skel, t_reach, t), _tip(src_skel, s_reach, s)
        if tt is not None and ts is not None:
            out.append(Segment(t, s, ((-1, -1),), tt[None], ts))
    return out


@dataclass(frozen=True)
class RetargetPlan:
    """Everything about two skeletons that the frames do not change: the joint map, both reference
    poses, the world conversion ``conversion`` (source world to target world, rotation only), the
    ``scale`` (target units per source unit), the aligned target reference ``aligned`` ``(J, 3, 3)``
    (world rotations), the mapped bones, and both grounds (heights along each up axis)."""

    joint_map: JointMap
    source_ref: Reference
    target_ref: Reference
    conversion: np.ndarray
    scale: float
    leg_lengths: tuple[float, float]
    aligned: np.ndarray
    segments: tuple[Segment, ...]
    target_ground: float

    def to_target(self, points: np.ndarray, source_ground: float) -> np.ndarray:
        """Source world points ``(..., 3)`` in the target's world: turned, scaled, on the target's ground."""
        u_s, u_t = self.source_ref.up.vector, self.target_ref.up.vector
        return self.scale * apply(self.conversion, points - source_ground * u_s) + self.target_ground * u_t


def leg_length(skeleton: Skeleton, joint_map_roles, ref: Reference) -> float:
    """Hip to ankle along each leg's bones (reference pose), averaged over both legs; file units."""
    lengths = []
    for side in SIDES:
        thigh, foot = joint_map_roles.get(f"{side}_thigh"), joint_map_roles.get(f"{side}_foot")
        if thigh is None or foot is None:
            continue
        chain = skeleton.chain(foot, thigh)
        lengths.append(sum(float(np.linalg.norm(ref.local_translations[j])) for j in chain if j != thigh))
    return float(np.mean(lengths)) if lengths else 0.0


def _flat_feet(
    segs: list[Segment], joint_map: JointMap, source_stand: Reference, target_stand: Reference, conv: np.ndarray
) -> list[Segment]:
    """The foot's and the toe's bones made to keep the sole's pitch: in the standing poses (rest poses
    that stand) both soles are flat on their ground, but a foot's bone (ankle to toe) slopes as the
    foot is built (a high ankle slopes more). Each target foot bone takes the heading of the source's
    and its own pitch there, and keeps that direction in the source foot's frame in every frame, so a
    flat source foot gives a flat target foot (neither toes dug in nor heel floating)."""
    roles = {j: r for r, j in joint_map.target_roles.joints.items()}
    up = target_stand.up.vector
    out = []
    for seg in segs:
        role = roles.get(seg.joint, "")
        if not role.endswith(("_foot", "_toe")) or len(seg.ends) != 1:
            out.append(seg)
            continue
        src = _source_bone(source_stand.positions, source_stand.rotations, seg, 0) @ conv.T
        end = seg.ends[0][1]
        pt, rt = target_stand.positions, target_stand.rotations
        bone = pt[end] - pt[seg.joint] if end >= 0 else apply(rt[seg.joint], seg.target_local[0])
        flat = src - (src @ up) * up
        n, m = np.linalg.norm(flat), np.linalg.norm(bone)
        if n < 1e-9 * (1 + np.linalg.norm(src)) or m == 0:
            out.append(seg)
            continue
        pitch = float(np.clip(bone @ up / m, -1.0, 1.0))
        want = np.sqrt(1 - pitch * pitch) * flat / n + pitch * up
        local = apply(transpose(source_stand.rotations[seg.source]), want @ conv)
        out.append(dataclasses.replace(seg, source_local=local))
    return out


def plan(
    joint_map: JointMap,
    source_ref: Reference,
    target_ref: Reference,
    target_ground: float = 0.0,
    source_stand: Reference | None = None,
    target_stand: Reference | None = None,
) -> RetargetPlan:
    """The :class:`RetargetPlan` of two reference poses (see the module's description, step 1);
    ``source_stand`` and ``target_stand`` are poses in which the figures stand with flat feet (by
    default the reference poses), for the feet's pitch."""
    conv = source_ref.up.rotation_to(target_ref.up)
    s_len = leg_length(joint_map.source, joint_map.source_roles, source_ref)
    t_len = leg_length(joint_map.target, joint_map.target_roles, target_ref)
    if s_len <= 0 or t_len <= 0:
        raise RetargetError("the legs have no length in the reference pose: cannot scale the root path")
    segs = segments(joint_map, source_ref, target_ref)
    segs = _flat_feet(segs, joint_map, source_stand or source_ref, target_stand or target_ref, conv)
    by_joint = {s.joint: s for s in segs}
    tgt = joint_map.target
    ps, rs = source_ref.positions, source_ref.rotations
    aligned = np.empty((len(tgt), 3, 3))
    for j in range(len(tgt)):
        p = int(tgt.parents[j])
        w0 = (aligned[p] if p >= 0 else np.eye(3)) @ target_ref.local_rotations[j]
        seg = by_joint.get(j)
        if seg is None:
            aligned[j] = w0
            continue
        a = apply(w0, seg.target_local)
        b = np.array([_source_bone(ps, rs, seg, k) for k in range(len(seg.ends))]) @ conv.T
        aligned[j] = kabsch(a, b) @ w0
    return RetargetPlan(
        joint_map,
        source_ref,
        target_ref,
        conv,
        t_len / s_len,
        (s_len, t_len),
        aligned,
        tuple(segs),
        target_ground,
    )


def _source_bone(positions: np.ndarray, rotations: np.ndarray, seg: Segment, k: int) -> np.ndarray:
    """The source's bone ``k`` of a segment in world space, ``(..., 3)`` for poses ``(..., J, 3)`` (for a
    foot or a toe, the direction its target bone takes)."""
    if seg.source_local is not None:
        return apply(rotations[..., seg.source, :, :], seg.source_local)
    end = seg.ends[k][0]
    if end < 0:
        return apply(rotations[..., seg.source, :, :], seg.source_tip)
    return positions[..., end, :] - positions[..., seg.source, :]


# -- the frames ----------------------------------------------------------------------------------


def world_rotations(the_plan: RetargetPlan, pose: WorldPose) -> np.ndarray:
    """The target's world rotations ``(F, J, 3, 3)`` for the source's world ``pose`` (steps 2 and 3)."""
    jm = the_plan.joint_map
    tgt = jm.target
    n = pose.positions.shape[0]
    conv = the_plan.conversion
    rs_ref = the_plan.source_ref.rotations
    aligned = the_plan.aligned
    pairs = jm.pairs
    world = np.empty((n, len(tgt), 3, 3))
    if pairs:
        s_idx = np.array([s for s, _ in pairs])
        t_idx = np.array([t for _, t in pairs])
        right = transpose(rs_ref[s_idx]) @ conv.T @ aligned[t_idx]  # (M, 3, 3)
        world[:, t_idx] = conv @ pose.rotations[:, s_idx] @ right
    for seg in the_plan.segments:  # each mapped bone along the source's, every frame
        a = np.einsum("fij,nj->fni", world[:, seg.joint], seg.target_local)
        b = np.stack([_source_bone(pose.positions, pose.rotations, seg, k) for k in range(len(seg.ends))], axis=1)
        world[:, seg.joint] = kabsch(a, b @ conv.T) @ world[:, seg.joint]
    mapped = set(jm.source_of())
    trunk = {jm.target_roles[r] for r in TRUNK if r in jm.target_roles}
    unmapped = _unmapped(tgt, mapped, trunk)
    _fill_unmapped(the_plan, world, unmapped)
    if _bend_chains(the_plan, world, pose, unmapped):
        _fill_unmapped(the_plan, world, unmapped)
    return world


def _fill_unmapped(the_plan: RetargetPlan, world: np.ndarray, unmapped: list) -> None:
    """World rotations of the unmapped joints (step 3), parents first, in place."""
    tgt, aligned = the_plan.joint_map.target, the_plan.aligned
    for j, how in unmapped:
        p = int(tgt.parents[j])
        if how is None:
            world[:, j] = (world[:, p] if p >= 0 else np.eye(3)) @ the_plan.target_ref.local_rotations[j]
            continue
        top, bottom, step, steps = how
        rel = transpose(world[:, top]) @ world[:, bottom] @ transpose(aligned[bottom]) @ aligned[top]
        world[:, j] = world[:, top] @ _power(rel, step / steps) @ (transpose(aligned[top]) @ aligned[j])


def _bend_chains(the_plan: RetargetPlan, world: np.ndarray, pose: WorldPose, unmapped: list) -> bool:
    """Turn each mapped trunk joint whose bone runs through joints taking shares (extra spine joints) until
    the bent chain ends along the source's bone (three rounds: the shares change as the joint turns).
    True when some joint was turned."""
    tgt = the_plan.joint_map.target
    shared = {(how[0], how[1]) for _, how in unmapped if how is not None}
    conv, local_t = the_plan.conversion, the_plan.target_ref.local_translations
    turned = False
    for seg in the_plan.segments:
        if len(seg.ends) != 1 or seg.ends[0][1] < 0 or (seg.joint, seg.ends[0][1]) not in shared:
            continue
        s_end, t_end = seg.ends[0]
        path = tgt.chain(t_end, seg.joint)  # top ... bottom
        chain = [(j, how) for j, how in unmapped if how is not None and how[:2] == (seg.joint, t_end)]
        want = (pose.positions[:, s_end] - pose.positions[:, seg.source]) @ conv.T
        for _ in range(3):
            bone = np.zeros_like(want)
            for c in path[1:]:
                bone += apply(world[:, int(tgt.parents[c])], local_t[c])
            world[:, seg.joint] = between(bone, want) @ world[:, seg.joint]
            _fill_unmapped(the_plan, world, chain)
        turned = True
    return turned


def _unmapped(
    skeleton: Skeleton, mapped: set[int], trunk: set[int]
) -> list[tuple[int, tuple[int, int, int, int] | None]]:
    """Each unmapped joint, parents first, with ``(top, bottom, i, k + 1)`` when it is the ``i``-th of ``k``
    joints between mapped ``top`` (a joint of the trunk) and mapped ``bottom`` on one chain (it takes a
    share of the bend), else None. Joints between two of a limb's (MakeHuman's ``upperarm02``, a twist
    bone) keep their reference rotation: the bend between the upper arm and the forearm is the elbow's."""
    out: list[tuple[int, tuple[int, int, int, int] | None]] = []
    for j in range(len(skeleton)):
        if j in mapped:
            continue
        top = nearest_mapped_ancestor(skeleton, j, mapped)
        bottom = None
        if top is not None and top in trunk:
            # the first mapped joint down the chain through j (the one whose chain to top is shortest)
            below = [
                m for m in mapped if j in skeleton.ancestors(m) and nearest_mapped_ancestor(skeleton, m, mapped) == top
            ]
            if below:
                bottom = min(below, key=lambda m: (skeleton.depths[m], m))
        if top is None or bottom is None:
            out.append((j, None))
            continue
        chain = skeleton.chain(bottom, top)  # top ... bottom
        out.append((j, (top, bottom, chain.index(j), len(chain) - 1)))
    return out


def local_rotations(skeleton: Skeleton, world: np.ndarray) -> np.ndarray:
    """Local rotations ``(F, J, 3, 3)`` from world rotations (each joint's parent's inverse times its own)."""
    parents = skeleton.parents
    parent_world = np.where((parents >= 0)[None, :, None, None], world[:, np.maximum(parents, 0)], np.eye(3))
    return transpose(parent_world) @ world


def mover(skeleton: Skeleton, hips: int) -> int | None:
    """The joint whose position channels carry the figure: the first on the chain from the root to the
    hips with all three (the root, or a hips joint below a root that has none); None when none has."""
    joints, _, _ = skeleton.position_channels
    return next((j for j in skeleton.chain(hips) if int(np.sum(joints == j)) == 3), None)


def root_translations(the_plan: RetargetPlan, world: np.ndarray, hips: np.ndarray) -> np.ndarray:
    """Local translations ``(F, J, 3)`` of the target (its reference's), the :func:`mover`'s changed so the
    hips are at ``hips`` ``(F, 3)`` (target world)."""
    tgt = the_plan.joint_map.target
    h = the_plan.joint_map.target_roles["hips"]
    local = np.repeat(the_plan.target_ref.local_translations[None], len(world), axis=0)
    chain = tgt.chain(h)  # root ... hips
    pos = local[:, chain[0]].copy()
    for c in chain[1:]:
        pos = pos + apply(world[:, int(tgt.parents[c])], local[:, c])
    move = mover(tgt, h)
    assert move is not None
    local[:, move] += world_to_local(tgt, world, move, hips - pos)
    return local


def world_to_local(skeleton: Skeleton, world: np.ndarray, joint: int, shift: np.ndarray) -> np.ndarray:
    """A world displacement ``(F, 3)`` of ``joint`` as a change of its local translation (its parent's frame)."""
    p = int(skeleton.parents[joint])
    return shift if p < 0 else apply(transpose(world[:, p]), shift)
