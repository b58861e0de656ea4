"""Root edits: translate, rotate about the up axis, scale, and in place.

The ground plane is the plane normal to the up axis (guessed unless given). The
*body joint* is the hips: usually the root itself, but some rigs put a static
``Root`` above the hips (see :func:`kinema.body.roles.body_joint`); its ground point is where the
character is, and its heading the core's (:mod:`kinema.body.ground`: the way the hip
line faces). :func:`body_frame` gives both for every frame. Every edit here moves all
roots rigidly (or scales the whole character), so the posture of the body is unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..body.ground import facing_across, ground_axes, headings, on_ground, yaw_quat
from ..body.roles import body_joint, find_roles
from ..errors import EditError
from ..figure import UpAxis, up_axis
from ..kinematics import forward_kinematics
from ..motion import Motion
from ..rotations import quat_from_matrix, quat_mul, quat_rotate
from .sampling import decode, encode, require_frames


def body_transform(motion: Motion, quats: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotation ``(F, 4)`` and position ``(F, 3)`` of the body joint, from local transforms.

    Forward kinematics of the chain from the root down to the body joint alone.
    """
    chain = motion.skeleton.chain(body_joint(motion))
    pose = forward_kinematics(np.arange(len(chain)) - 1, quats[:, chain], trans[:, chain])
    return quat_from_matrix(pose.rotations[:, -1]), pose.positions[:, -1]


def body_frame(
    motion: Motion, quats: np.ndarray, trans: np.ndarray, up: UpAxis | str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The body's ground frame in each frame of local transforms ``(F, J, 4)``, ``(F, J, 3)``: the
    body joint's ground point ``(F, 3)`` and its heading ``(F,)`` (radians, unwrapped), the way the
    core's ground frame faces (:func:`kinema.body.facing`). Forward kinematics of the joints it
    needs alone: the chains down to the body joint and the thighs."""
    up = up_axis(motion, up)
    skel = motion.skeleton
    roles = find_roles(skel)
    b = body_joint(motion)
    wanted = [b, *(roles[r] for r in ("left_thigh", "right_thigh") if r in roles)]
    joints = sorted({j for w in wanted for j in skel.chain(w)})
    index = {j: k for k, j in enumerate(joints)}
    parents = np.array([index.get(int(skel.parents[j]), -1) for j in joints])
    pose = forward_kinematics(parents, quats[:, joints], trans[:, joints])
    place = on_ground(pose.positions[:, index[b]], up)
    if len(wanted) == 3:
        facing = facing_across(pose.positions[:, index[wanted[1]]] - pose.positions[:, index[wanted[2]]], up)
    else:  # no thighs: the body joint's rotation carries the forward axis
        facing = on_ground(pose.rotations[:, index[b]] @ ground_axes(up)[0], up)
    return place, np.unwrap(headings(facing, up), axis=0)


def up_vector(motion: Motion, up: UpAxis | str | None = None) -> np.ndarray:
    """The unit up vector ``(3,)``: ``up`` parsed, or the core's guess when omitted."""
    return up_axis(motion, up).vector


def move_roots(
    quats: np.ndarray,
    trans: np.ndarray,
    roots: np.ndarray,
    angle: np.ndarray | float,
    pivot: np.ndarray,
    shift: np.ndarray,
    up: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Turn all roots by ``angle`` about the vertical line through ``pivot``, then move them by ``shift``.

    ``angle`` is one value or one per frame; ``pivot`` and ``shift`` ``(3,)`` or ``(F, 3)``.
    """
    quats, trans = quats.copy(), trans.copy()
    r = yaw_quat(np.broadcast_to(angle, quats.shape[:1]), up)[:, None]
    pivot = np.asarray(pivot, dtype=np.float64).reshape(-1, 1, 3)
    shift = np.asarray(shift, dtype=np.float64).reshape(-1, 1, 3)
    quats[:, roots] = quat_mul(r, quats[:, roots])
    trans[:, roots] = quat_rotate(r, trans[:, roots] - pivot) + pivot + shift
    return quats, trans


def _check_root_channels(motion: Motion, rotation: bool = False) -> None:
    skel = motion.skeleton
    has_pos = np.isin(skel.roots, skel.position_channels[0])
    if not np.all(has_pos):
        raise EditError("root edits need position channels on the root")
    if rotation and any(len(skel.rotation_orders[r]) < 3 for r in skel.roots):
        raise EditError("turning the root needs three rotation channels on the root")


def translate(motion: Motion, offset: np.ndarray) -> Motion:
    """The motion moved by ``offset`` ``(3,)`` in world units."""
    _check_root_channels(motion)
    quats, trans = decode(motion)
    trans[:, motion.skeleton.roots] += np.asarray(offset, dtype=np.float64)
    return encode(motion, quats, trans)


def rotate(
    motion: Motion, degrees: float, *, up: UpAxis | str | None = None, pivot: np.ndarray | None = None
) -> Motion:
    """The motion turned by ``degrees`` about the up axis through ``pivot`` (default: the body's first ground point)."""
    _check_root_channels(motion, rotation=True)
    require_frames(motion, what="rotate")
    u = up_vector(motion, up)
    quats, trans = decode(motion)
    pivot = on_ground(body_transform(motion, quats, trans)[1][0], u) if pivot is None else np.asarray(pivot, float)
    quats, trans = move_roots(quats, trans, motion.skeleton.roots, np.radians(degrees), pivot, np.zeros(3), u)
    return encode(motion, quats, trans)


def scale(motion: Motion, factor: float, *, up: UpAxis | str | None = None, trajectory_only: bool = False) -> Motion:
    """The motion scaled by ``factor`` about the body joint's first ground point.

    By default the whole character scales (OFFSETs, End Sites and all translations),
    a unit change that keeps the motion's look; ``trajectory_only=True`` scales only
    the root's travel on the ground plane (its height and the skeleton unchanged).
    """
    if not factor > 0:
        raise EditError(f"scale factor must be positive, got {factor}")
    _check_root_channels(motion)
    require_frames(motion, what="scale")
    u = up_vector(motion, up)
    roots = motion.skeleton.roots
    quats, trans = decode(motion)
    g = on_ground(body_transform(motion, quats, trans)[1], u)
    if trajectory_only:
        trans[:, roots] += (factor - 1.0) * (g - g[:1])[:, None]
        return encode(motion, quats, trans)
    skel = motion.skeleton
    scaled = dataclasses.replace(skel, offsets=skel.offsets * factor, end_offsets=skel.end_offsets * factor)
    values = motion.values.copy()
    cols = skel.position_channels[2]
    values[:, cols] *= factor
    out = motion.replace(skeleton=scaled, values=values)
    return translate(out, (1.0 - factor) * g[0])


def in_place(motion: Motion, *, up: UpAxis | str | None = None) -> Motion:
    """The motion with travel on the ground plane removed: the body joint stays above the origin.

    Height above the ground and all rotations (heading included) are kept.
    """
    _check_root_channels(motion)
    u = up_vector(motion, up)
    quats, trans = decode(motion)
    roots = motion.skeleton.roots
    trans[:, roots] -= on_ground(body_transform(motion, quats, trans)[1], u)[:, None]
    return encode(motion, quats, trans)
