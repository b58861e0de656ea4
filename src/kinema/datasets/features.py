"""Feature arrays of one clip, for learning: every frame and joint at once.

F frames, J joints, at the clip's frame rate ``fps``; lengths in metres (the file's units times
``metres_per_unit``, from :func:`kinema.guess_units` unless the caller gives it); ``up`` is the
clip's up axis (guessed, given, or the one :func:`~kinema.datasets.prepare.upright` turned it to).

* ``positions`` (F, J, 3), m: world positions of the joints, the core's forward kinematics.
* ``rotations_6d`` (F, J, 6): each joint's local rotation (relative to its parent) as the first
  two columns of its matrix, column 0 then column 1 (Zhou et al., "On the continuity of rotation
  representations in neural networks", CVPR 2019); :func:`kinema.rotations.matrix_from_sixd`
  turns it back.
* ``root_velocity`` (F, 3): the character's motion in its own ground frame. The body joint is
  :func:`kinema.body.roles.body_joint` (the hips); its ground point ``g`` is its world position
  with the up component removed, its heading ``h`` the core's (:func:`kinema.body.heading`: the
  way the hip line faces, radians, unwrapped). Columns 0 and 1 are ``(g[t+1] - g[t]) * fps``
  turned by ``-h[t]`` about ``up`` (m/s), along the ground frame's forward and left axes
  (:func:`kinema.body.ground_axes`); column 2 is ``(h[t+1] - h[t]) * fps`` (rad/s,
  counter-clockwise seen from above). Integrating them from frame 0 gives back the path:
  ``g[t+1] = g[t] + R(h[t]) v[t] / fps``.
* ``joint_velocities`` (F, J, 3), m/s: ``(positions[t+1] - positions[t]) * fps`` in the world.
* ``contacts`` (F, K) bool: the feet (the body roles' feet and toes) on the ground, from the IK
  package's detector (:func:`kinema.ik.contacts.detect_contacts`, its default thresholds: under
  5 cm above the joint's planted level and slower than 0.4 m/s, a 0.1 s median filter); left out,
  with the reason in the notes, for a rig without feet.

Velocities are the core's forward differences (:func:`kinema.body.velocities`), so they integrate
back exactly; the last frame repeats the one before it (zeros for a clip of one frame).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .._blocks import map_blocks
from ..body.ground import ground_axes, heading, on_ground, to_heading_frame, velocities
from ..body.roles import body_joint, find_roles
from ..errors import DatasetError, KinemaError, suggest
from ..figure import UpAxis
from ..ik.contacts import detect_contacts
from ..kinematics import WorldPose
from ..motion import Motion
from ..rotations import euler_matrix_into

FEATURES = ("positions", "rotations_6d", "root_velocity", "joint_velocities", "contacts")
DTYPES = ("float64", "float32")


def parse_features(text: str | Iterable[str] | None) -> tuple[str, ...]:
    """Feature names from ``"all"``, a comma-separated list or names, in :data:`FEATURES` order."""
    if text is None:
        return FEATURES
    items = [t.strip() for t in text.split(",")] if isinstance(text, str) else [str(t).strip() for t in text]
    items = [t for t in items if t]
    if not items or items == ["all"]:
        return FEATURES
    for name in items:
        if name not in FEATURES:
            raise DatasetError(f"unknown feature {name!r}{suggest(name, FEATURES)}; features are {', '.join(FEATURES)}")
    return tuple(f for f in FEATURES if f in items)


_SIXD_BLOCK = 1024  # frames at a time: a block's temporaries stay in cache
_SIXD_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0])


def local_sixd(motion: Motion) -> np.ndarray:
    """``(F, J, 6)``: each joint's local rotation as its matrix's first two columns, column 0 then 1.

    The same numbers as ``sixd_from_matrix(motion.local_rotations())``, made from the Euler
    channels by ``rotations.euler_matrix_into`` (joints grouped by channel order, frames in
    blocks on kinema's block pool): no ``(F, J, 3, 3)`` arrays in between, so less to move.
    """
    skel = motion.skeleton
    out = np.empty((motion.num_frames, skel.num_joints, 6))
    out[:, skel.joints_without_rotation] = _SIXD_IDENTITY

    def block(start: int, stop: int) -> None:
        by_channel = motion.values[start:stop].T
        for order, joints, cols in skel.rotation_groups:
            matrices = np.empty((3, 3, len(joints), stop - start))  # entries first, frames last
            euler_matrix_into(matrices, by_channel[cols.T], order, degrees=True)
            part = matrices[:, :2].transpose(1, 0, 2, 3).reshape(6, len(joints), stop - start)
            out[start:stop, joints] = part.transpose(2, 1, 0)

    for _ in map_blocks(block, motion.num_frames, _SIXD_BLOCK):
        pass
    return out


def root_velocity(motion: Motion, pose: WorldPose, up: UpAxis, metres_per_unit: float) -> np.ndarray:
    """``(F, 3)``: the body joint's ground velocity in its heading frame (m/s, two columns) and its
    heading rate (rad/s); see the module's description."""
    g = on_ground(pose.positions[:, body_joint(motion)], up) * metres_per_unit
    h = heading(pose, find_roles(motion), up) if motion.num_frames else np.zeros(0)
    local = to_heading_frame(velocities(g, motion.fps), h, up)
    forward, left = ground_axes(up)
    out = np.empty((motion.num_frames, 3))
    out[:, 0], out[:, 1] = local @ forward, local @ left
    out[:, 2] = velocities(h, motion.fps)
    return out


def _contacts(motion: Motion, pose: WorldPose, up: UpAxis, metres_per_unit: float) -> tuple[np.ndarray, list[str], str]:
    """Contact flags ``(F, K)`` and the joints' names, or an empty array and why there are none."""
    try:
        found = detect_contacts(motion, up=up, metres_per_unit=metres_per_unit, pose=pose)
    except KinemaError as exc:  # a rig without joints named like feet
        return np.zeros((motion.num_frames, 0), bool), [], f"contacts left out: {exc}"
    return np.asarray(found.contact, dtype=bool), list(found.joints), ""


def compute_features(
    motion: Motion,
    features: Iterable[str] = FEATURES,
    *,
    up: UpAxis | str,
    metres_per_unit: float,
    dtype: str = "float64",
) -> tuple[dict[str, np.ndarray], list[str]]:
    """The feature arrays of ``motion`` (see the module's description) and notes on any left out.

    Besides the features, the arrays hold ``joint_names`` (J,), ``parents`` (J,), ``offsets``
    (J, 3) in metres, ``fps`` (a scalar) and, with contacts, ``contact_joints`` (K,). Float
    features have ``dtype``; one forward kinematics pass serves them all.
    """
    wanted = parse_features(list(features))
    if dtype not in DTYPES:
        raise DatasetError(f"unknown dtype {dtype!r}; expected one of {', '.join(DTYPES)}")
    up = UpAxis.parse(up)
    skel = motion.skeleton
    out: dict[str, np.ndarray] = {}
    notes = []
    if set(wanted) - {"rotations_6d"}:  # everything else is in the world
        pose = motion.world()
        positions = pose.positions * metres_per_unit
    if "positions" in wanted:
        out["positions"] = positions
    if "rotations_6d" in wanted:
        out["rotations_6d"] = local_sixd(motion)
    if "root_velocity" in wanted:
        out["root_velocity"] = root_velocity(motion, pose, up, metres_per_unit)
    if "joint_velocities" in wanted:
        out["joint_velocities"] = velocities(positions, motion.fps)
    out = {k: v.astype(dtype, copy=False) for k, v in out.items()}
    contact_joints: list[str] = []
    if "contacts" in wanted:
        flags, contact_joints, why = _contacts(motion, pose, up, metres_per_unit)
        if why:
            notes.append(why)
        else:
            out["contacts"] = flags
    out["joint_names"] = np.array(skel.names, dtype=str)
    out["parents"] = skel.parents.copy()
    out["offsets"] = skel.offsets * metres_per_unit
    out["fps"] = np.float64(motion.fps)
    if contact_joints:
        out["contact_joints"] = np.array(contact_joints, dtype=str)
    return out, notes
