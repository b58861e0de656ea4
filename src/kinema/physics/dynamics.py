"""How physically plausible a clip is: inverse dynamics of the character playing it.

:func:`plausibility` runs MuJoCo's inverse dynamics (``mj_inverse``) on every frame, with
velocities and accelerations by finite differences of the clip's ``qpos`` (central: the
half-step velocities ``v(t+1/2) = (q(t+1) - q(t)) / dt``, in MuJoCo's velocity space, are
averaged for ``v(t)`` and differenced for ``a(t)``; no smoothing). Contacts are left out of
that call, so its root force and torque are the whole external wrench the motion needs
(weight included). The ground then supplies what it can:

* **contact**: a point of the character's collision geometry (the lowest point of each
  capsule's end spheres, the bottom corners of the sole boxes) within ``contact_height`` of the
  ground touches it; the support region is the convex hull of the touching points;
* the ground's force is the needed force projected onto the friction cone (``mu``,
  ``character.friction``), applied at the centre of pressure that makes the needed
  horizontal moment vanish, moved into the support region if it lies outside; the moment
  about the vertical is free (friction), as are forces when nothing touches: none.

What the ground cannot supply is the **root residual**: the force and torque an invisible
hand would have to apply at the root (reported per frame, in newtons and newton-metres and
as multiples of the body's weight, torque per weight in metres: how far outside the feet the
centre of pressure would have to be). Joint torques are the inverse dynamics' minus what the
ground's force does through each joint (split among the touching bodies by inverse distance
to the centre of pressure, their points shifted together so the split keeps the centre of
pressure); a joint's torque is the norm of its hinges' generalized forces.

Feet below the ground: frames in which a foot's geometry (its sole boxes, else its capsules)
goes deeper than ``tolerance`` under the ground. Foot skating: the inverse kinematics
package's measures (:mod:`kinema.ik.metrics`), the foot-skating ratio of motion-diffusion work
and Zhang et al.'s (2018) height-weighted skate, on the toe joints found by name (none for a
skeleton without feet by name).

The loop over frames is one ``mj_inverse`` call per frame (MuJoCo's API works on one state
at a time); everything else is whole arrays.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..errors import IKError
from ..ik.metrics import foot_points, height_weighted_skate, skating_ratio
from ..kinematics import WorldPose, forward_kinematics
from ..motion import Motion
from ..rotations import axis_angle_from_quat, matrix_from_quat, quat_inv, quat_mul
from .character import Character
from .dof import ancestry
from .export import build_model, require_mujoco
from .qpos import local_from_qpos, qpos_from_motion

_DIRECTIONS = 32  # of the support function that measures the distance to the support region
HALF_POWER = 0.1325  # sqrt(ln 2 / 2) / pi: a Gaussian of this many seconds over f passes half the power at f Hz


def finite_differences(
    character: Character, qpos: np.ndarray, dt: float, cutoff: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations ``(frames, nv)`` of ``qpos`` ``(frames, nq)`` by central differences.

    Free joints: the linear velocity in the world and the angular velocity in the body's
    frame (MuJoCo's convention) from consecutive quaternions. The first and last frames take
    their neighbour's one-sided values. With ``cutoff`` (Hz) the half-step velocities are
    low-passed first, as biomechanics smooths motion capture before differentiating it: a
    Gaussian filter (no lag) of standard deviation ``0.1325 / cutoff`` seconds, whose response
    is down to half power at ``cutoff``.
    """
    frames = len(qpos)
    vel = np.zeros((frames, character.nv))
    acc = np.zeros((frames, character.nv))
    if frames < 2:
        return vel, acc
    half = np.empty((frames - 1, character.nv))
    half[:, character.dof_qvel] = np.diff(qpos[:, character.dof_qpos], axis=0) / dt
    for root, q in character.root_qpos.items():
        v = character.root_qvel[root]
        half[:, v : v + 3] = np.diff(qpos[:, q : q + 3], axis=0) / dt
        quat = qpos[:, q + 3 : q + 7]
        half[:, v + 3 : v + 6] = axis_angle_from_quat(quat_mul(quat_inv(quat[:-1]), quat[1:])) / dt
    if cutoff is not None:
        from scipy.ndimage import gaussian_filter1d  # here: scipy.ndimage is slow to import

        half = gaussian_filter1d(half, HALF_POWER / cutoff / dt, axis=0, mode="nearest")
    vel[1:-1] = 0.5 * (half[1:] + half[:-1])
    vel[0], vel[-1] = half[0], half[-1]
    if frames >= 3:
        acc[1:-1] = np.diff(half, axis=0) / dt
        acc[0], acc[-1] = acc[1], acc[-2]
    return vel, acc


def centre_of_mass(character: Character, qpos: np.ndarray) -> np.ndarray:
    """The whole body's centre of mass ``(frames, 3)`` (metres, MuJoCo's world) for ``qpos`` ``(frames, nq)``."""
    c = character
    pose = forward_kinematics(c.skeleton.parents, *local_from_qpos(c, qpos))
    rot = c.rotation @ pose.rotations  # (F, J, 3, 3)
    centres = np.matmul(rot, c.coms[:, :, None])[..., 0] + pose.positions @ c.rotation.T * c.metres_per_unit
    return np.einsum("j,fja->fa", c.masses, centres) / c.masses.sum()


@dataclass(frozen=True)
class ContactPoints:
    """Points of the character's collision geometry: ``joints (P,)``, ``local (P, 3)`` in the body's
    frame, ``drop (P,)`` how far below that point (world -Z) the surface reaches (a sphere's radius)."""

    joints: np.ndarray
    local: np.ndarray
    drop: np.ndarray
    feet: np.ndarray  # (P,) bool: a foot's point


def contact_points(character: Character) -> ContactPoints:
    """The points :func:`plausibility` tests against the ground (see the module's description)."""
    joints, local, drop, feet = [], [], [], []
    has_sole = {g.joint for g in character.geoms if g.kind == "box"}
    foot_joints = {j for j, s in enumerate(character.segments) if s == "foot"}
    for g in character.geoms:
        is_foot = g.joint in foot_joints
        if g.kind == "box":
            corners = np.array([[sx, sy, -1.0] for sx in (-1, 1) for sy in (-1, 1)]) * g.half  # the sole's
            joints += [g.joint] * 4
            local += list(g.start + corners @ g.rotation.T)
            drop += [0.0] * 4
            feet += [True] * 4
            continue
        if not g.contact:
            continue
        ends = [g.start] if g.kind == "sphere" else [g.start, g.end]
        for p in ends:
            joints.append(g.joint)
            local.append(p)
            drop.append(g.radius)
            feet.append(is_foot and g.joint not in has_sole)
    return ContactPoints(
        np.array(joints, np.int64),
        np.array(local, dtype=np.float64).reshape(-1, 3),
        np.array(drop, dtype=np.float64),
        np.array(feet, bool),
    )


@dataclass(frozen=True)
class Plausibility:
    """Per-frame results of :func:`plausibility` (SI units; see the module's description)."""

    character: Character
    fps: float
    needed_force: np.ndarray  # (F, 3) the whole external force the motion needs (world)
    needed_torque: np.ndarray  # (F, 3) ... and torque about the root (world)
    residual_force: np.ndarray  # (F, 3) what the ground cannot supply
    residual_torque: np.ndarray  # (F, 3)
    ground_force: np.ndarray  # (F, 3)
    centre_of_pressure: np.ndarray  # (F, 3), NaN without contact
    contact: np.ndarray  # (F,) bool: anything touches the ground
    joint_torques: np.ndarray  # (F, J) N m: norm of each joint's hinge torques
    joint_forces: np.ndarray  # (F, J) N: norm of each joint's slide forces (position channels)
    generalized: np.ndarray  # (F, nv): every dof's generalized force with the ground's part taken out
    # (for the roots' free joints: the residual, force in the world and torque in the root's frame)
    lowest_foot: np.ndarray  # (F,) height of the lowest foot point above the ground (m)
    lowest_point: np.ndarray  # (F,) height of the character's lowest point (any geometry) above the ground
    skating: dict | None  # kinema.ik.metrics' foot skating of the clip, None without feet found by name
    contact_height: float
    tolerance: float
    seconds: float = 0.0  # time the analysis took (after the model was built)

    @property
    def weight(self) -> float:
        return self.character.weight

    @property
    def residual_force_bw(self) -> np.ndarray:
        """Root residual force per frame, in body weights."""
        return np.linalg.norm(self.residual_force, axis=1) / self.weight

    @property
    def residual_torque_bw(self) -> np.ndarray:
        """Root residual torque per frame over the body's weight (metres)."""
        return np.linalg.norm(self.residual_torque, axis=1) / self.weight

    @property
    def feet_below(self) -> np.ndarray:
        """Frames in which a foot is deeper than the tolerance under the ground."""
        return self.lowest_foot < -self.tolerance

    def summary(self, *, frames: bool = False) -> dict:
        """The report as plain data (JSON-ready); ``frames`` adds the per-frame series."""
        skel = self.character.skeleton
        force, torque = self.residual_force_bw, self.residual_torque_bw
        n = len(force)

        def stats(x: np.ndarray) -> dict:
            if not len(x):
                return {"mean": 0.0, "peak": 0.0, "peak_frame": None}
            k = int(np.argmax(x))
            return {"mean": float(x.mean()), "peak": float(x[k]), "peak_frame": k, "peak_time": k / self.fps}

        peaks = self.joint_torques.max(axis=0) if n else np.zeros(skel.num_joints)
        typical = np.percentile(self.joint_torques, 99, axis=0) if n else np.zeros(skel.num_joints)
        forces = self.joint_forces.max(axis=0) if n else np.zeros(skel.num_joints)
        moving = {d.joint for d in self.character.dofs if d.kind == "hinge"}
        sliding = {d.joint for d in self.character.dofs if d.kind == "slide"}
        out = {
            "frames": n,
            "fps": self.fps,
            "seconds": self.seconds,
            "body_mass_kg": self.character.total_mass,
            "body_weight_n": self.weight,
            "height_m": self.character.height,
            "metres_per_unit": self.character.metres_per_unit,
            "up_axis": self.character.up.name,
            "residual_force_bw": stats(force),
            "residual_torque_bw_m": stats(torque),
            "residual_force_n": stats(force * self.weight),
            "residual_torque_nm": stats(torque * self.weight),
            "contact_frames": int(self.contact.sum()),
            "joint_torque_peak_nm": {skel.names[j]: float(peaks[j]) for j in sorted(moving)},
            "joint_torque_p99_nm": {skel.names[j]: float(typical[j]) for j in sorted(moving)},
            "joint_force_peak_n": {skel.names[j]: float(forces[j]) for j in sorted(sliding)},
            "feet_below_ground_frames": int(self.feet_below.sum()),
            "deepest_foot_m": float(-min(self.lowest_foot.min(), 0.0)) if n else 0.0,
            "tolerance_m": self.tolerance,
            "contact_height_m": self.contact_height,
            "foot_skating": self.skating,
        }
        if frames:
            out["per_frame"] = {
                "residual_force_bw": np.round(force, 5).tolist(),
                "residual_torque_bw_m": np.round(torque, 5).tolist(),
                "contact": self.contact.astype(int).tolist(),
                "lowest_foot_m": np.round(self.lowest_foot, 5).tolist(),
            }
        return out


def _support_distance(points: np.ndarray, mask: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance ``(F,)`` of each ``target`` ``(F, 2)`` outside the convex hull of the masked ``points``
    ``(F, P, 2)`` (0 inside), and the nearest point of the hull, by the support function over
    ``_DIRECTIONS`` directions (within a factor cos(pi / 32) of the true distance)."""
    # the touching points of each frame first, so the directions meet only the columns some frame uses
    order = np.argsort(~mask, axis=1, kind="stable")
    width = max(int(mask.sum(axis=1).max()), 1)
    order = order[:, :width]
    pts = np.take_along_axis(points, order[..., None], axis=1)
    keep = np.take_along_axis(mask, order, axis=1)
    angles = np.arange(_DIRECTIONS) * (2 * np.pi / _DIRECTIONS)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (N, 2)
    proj = pts @ u.T  # (F, W, N)
    proj[~keep] = -np.inf
    gap = target @ u.T - proj.max(axis=1)  # (F, N)
    k = np.argmax(gap, axis=1)
    dist = np.maximum(gap[np.arange(len(gap)), k], 0.0)
    dist[~keep.any(axis=1)] = 0.0
    nearest = target - dist[:, None] * u[k]
    return dist, nearest


def foot_skating(character: Character, motion: Motion, pose: WorldPose) -> dict | None:
    """Foot skating of the clip by :mod:`kinema.ik.metrics` (toe joints by name, the character's
    up axis, unit and ground), or None when no feet are found by name."""
    if motion.num_frames < 2:
        return None
    try:
        feet = foot_points(motion)
    except IKError:
        return None
    c = character
    where = {"up": c.up, "metres_per_unit": c.metres_per_unit, "ground": c.ground / c.metres_per_unit, "pose": pose}
    return {
        "feet": [motion.skeleton.names[j] for j in feet],
        "skating_ratio": skating_ratio(motion, feet, **where),
        "height_weighted_skate_m_s": height_weighted_skate(motion, feet, **where),
        "measures": "kinema.ik.metrics: skating_ratio (guided-motion-diffusion's foot-skating ratio) and "
        "height_weighted_skate (Zhang et al. 2018, H = 2.5 cm)",
    }


class _Wrench(NamedTuple):
    """Per frame: the external force and torque the motion needs, what the ground gives and the rest."""

    needed_force: np.ndarray
    needed_torque: np.ndarray
    residual_force: np.ndarray
    residual_torque: np.ndarray
    ground_force: np.ndarray
    centre_of_pressure: np.ndarray
    contact: np.ndarray


def plausibility(
    character: Character,
    motion: Motion,
    *,
    contact_height: float = 0.03,
    tolerance: float = 0.01,
    cutoff: float | None = 8.0,
    model: object | None = None,
    qpos: np.ndarray | None = None,
) -> Plausibility:
    """Inverse dynamics of ``motion`` played by ``character`` (see the module's description).

    ``cutoff`` (Hz) low-passes the velocities (:func:`finite_differences`; None: raw differences).
    ``model`` is the character's compiled MuJoCo model (:func:`~kinema.physics.build_model`),
    built here when omitted; it is not changed (a copy runs without contacts or armature).
    ``qpos`` replaces the clip's own coordinates (:func:`~kinema.physics.qpos_from_motion`),
    e.g. a clip moved by the caller; ``motion`` then gives the frame time only.
    """
    c = character
    base = build_model(c) if model is None else model
    start = time.perf_counter()
    inverse = _inverse_model(base)
    given = qpos is not None
    qpos = qpos_from_motion(c, motion) if qpos is None else np.asarray(qpos, dtype=np.float64)
    qfrc, axes, anchors = _inverse_dynamics(inverse, qpos, *finite_differences(c, qpos, motion.frame_time, cutoff))
    # world poses of the bodies, from the core's FK (equal to MuJoCo's: see the exactness tests)
    pose = forward_kinematics(c.skeleton.parents, *local_from_qpos(c, qpos)) if given else motion.world()
    points = contact_points(c)
    world = _world_points(c, pose, points)
    heights = world[..., 2] - c.ground
    root = int(c.skeleton.roots[0])  # the first root's tree is analysed (a skeleton's further roots are not)
    touching = (heights < contact_height) & ancestry(c.skeleton.parents)[points.joints, root]
    r_root = matrix_from_quat(qpos[:, c.root_qpos[root] + 3 : c.root_qpos[root] + 7])
    wrench, free, pushing = _ground_reaction(c, qpos, qfrc, r_root, world, touching)
    pressing = touching & pushing[:, None]
    generalized = qfrc - _contact_torques(c, inverse, axes, anchors, world, pressing, points.joints, wrench, free)
    rv = c.root_qvel[root]
    generalized[:, rv : rv + 3] = wrench.residual_force
    generalized[:, rv + 3 : rv + 6] = np.einsum("fba,fb->fa", r_root, wrench.residual_torque)
    return Plausibility(
        c,
        motion.fps,
        **wrench._asdict(),
        joint_torques=_per_joint(c, generalized, "hinge"),
        joint_forces=_per_joint(c, generalized, "slide"),
        generalized=generalized,
        lowest_foot=_lowest(heights[:, points.feet] if points.feet.any() else heights),
        lowest_point=_lowest(heights),
        skating=foot_skating(c, motion, pose),
        contact_height=contact_height,
        tolerance=tolerance,
        seconds=time.perf_counter() - start,
    )


def _inverse_model(model: Any) -> Any:
    """A copy of ``model`` for inverse dynamics: no constraints (contacts), no armature."""
    mujoco = require_mujoco()
    inverse = copy_model(model)
    inverse.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    inverse.dof_armature[:] = 0.0
    return inverse


def copy_model(model: Any) -> Any:
    """A copy of a MuJoCo model that the caller may change."""
    return copy.deepcopy(model)


def _inverse_dynamics(
    model: Any, qpos: np.ndarray, vel: np.ndarray, acc: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's ``qfrc_inverse`` ``(F, nv)`` and the joints' world axes and anchors ``(F, njnt, 3)``
    for each frame's state (one ``mj_inverse`` call per frame: MuJoCo works on one state at a time)."""
    mujoco = require_mujoco()
    frames = len(qpos)
    data = mujoco.MjData(model)
    qfrc = np.empty((frames, model.nv))
    axes = np.empty((frames, model.njnt, 3))
    anchors = np.empty((frames, model.njnt, 3))
    run = mujoco.mj_inverse
    q_in, v_in, a_in = data.qpos, data.qvel, data.qacc
    q_out, axis_out, anchor_out = data.qfrc_inverse, data.xaxis, data.xanchor
    for f in range(frames):
        q_in[:] = qpos[f]
        v_in[:] = vel[f]
        a_in[:] = acc[f]
        run(model, data)
        qfrc[f] = q_out
        axes[f] = axis_out
        anchors[f] = anchor_out
    return qfrc, axes, anchors


def _world_points(c: Character, pose: WorldPose, points: ContactPoints) -> np.ndarray:
    """The contact points ``(F, P, 3)`` in MuJoCo's world, each lowered to its surface's bottom."""
    used = np.unique(points.joints)
    rot = c.rotation @ pose.rotations[:, used]  # (F, U, 3, 3)
    pos = pose.positions[:, used] @ c.rotation.T * c.metres_per_unit
    slot = np.searchsorted(used, points.joints)
    world = np.matmul(rot[:, slot], points.local[:, :, None])[..., 0] + pos[:, slot]
    world[..., 2] -= points.drop
    return world


def _ground_reaction(
    c: Character, qpos: np.ndarray, qfrc: np.ndarray, r_root: np.ndarray, world: np.ndarray, touching: np.ndarray
) -> tuple[_Wrench, np.ndarray, np.ndarray]:
    """The root's needed wrench, the ground's share and the residual (see the module's description);
    per frame, the friction's moment about the vertical and whether the ground pushes at all."""
    root = int(c.skeleton.roots[0])
    rv, rq = c.root_qvel[root], c.root_qpos[root]
    needed_force = qfrc[:, rv : rv + 3].copy()
    needed_torque = np.einsum("fab,fb->fa", r_root, qfrc[:, rv + 3 : rv + 6])
    origin = qpos[:, rq : rq + 3]
    contact = touching.any(axis=1)
    ground_force = np.where(contact[:, None], _friction_cone(needed_force, c.friction), 0.0)
    pushing = ground_force[:, 2] > 1e-6 * c.weight
    cop = _centre_of_pressure(c.ground, origin, needed_torque, ground_force, pushing, world, touching)
    moment = np.cross(np.where(pushing[:, None], cop - origin, 0.0), ground_force)
    free = np.where(pushing, needed_torque[:, 2] - moment[:, 2], 0.0)
    residual_torque = needed_torque - moment
    residual_torque[:, 2] -= free
    residual_force = needed_force - ground_force
    wrench = _Wrench(needed_force, needed_torque, residual_force, residual_torque, ground_force, cop, contact)
    return wrench, free, pushing


def _friction_cone(force: np.ndarray, mu: float) -> np.ndarray:
    """Each force ``(F, 3)`` projected onto the friction cone ``|f_xy| <= mu f_z`` (zero below its apex)."""
    fz, ft = force[:, 2], force[:, :2]
    tn = np.linalg.norm(ft, axis=1)
    scale_n = (fz + mu * tn) / (1 + mu * mu)
    side = np.concatenate([ft * (mu * scale_n / np.where(tn > 0, tn, 1.0))[:, None], scale_n[:, None]], axis=1)
    inside = (tn <= mu * fz)[:, None]
    below = (mu * tn <= -fz)[:, None]
    return np.where(inside, force, np.where(below, 0.0, side))


def _centre_of_pressure(
    ground: float,
    origin: np.ndarray,
    needed_torque: np.ndarray,
    ground_force: np.ndarray,
    pushing: np.ndarray,
    world: np.ndarray,
    touching: np.ndarray,
) -> np.ndarray:
    """The point ``(F, 3)`` on the ground where ``ground_force`` cancels the needed horizontal moment about
    ``origin``, moved into the support region; NaN where the ground does not push."""
    fz = np.where(pushing, ground_force[:, 2], 1.0)
    below = ground - origin[:, 2]
    cop = np.empty((len(origin), 3))
    cop[:, 0] = origin[:, 0] - (needed_torque[:, 1] - below * ground_force[:, 0]) / fz
    cop[:, 1] = origin[:, 1] + (needed_torque[:, 0] + below * ground_force[:, 1]) / fz
    cop[:, 2] = ground
    cols = np.flatnonzero(touching.any(axis=0))
    if len(cols) and pushing.any():
        _, nearest = _support_distance(world[:, cols, :2], touching[:, cols], cop[:, :2])
        cop[:, :2] = np.where(pushing[:, None], nearest, cop[:, :2])
    cop[~pushing] = np.nan
    return cop


def _lowest(heights: np.ndarray) -> np.ndarray:
    """The lowest of each frame's point heights ``(F, P)``: ``(F,)``, infinite without points."""
    return heights.min(axis=1) if heights.shape[1] else np.full(len(heights), np.inf)


def _contact_torques(
    c: Character,
    model: Any,
    axes: np.ndarray,
    anchors: np.ndarray,
    world: np.ndarray,
    pressing: np.ndarray,
    joints: np.ndarray,
    wrench: _Wrench,
    free: np.ndarray,
) -> np.ndarray:
    """The generalized forces ``(F, nv)`` the ground's force exerts on the dofs, through contact points
    ``world (F, P, 3)`` on ``joints (P,)``, those ``pressing (F, P)`` taking it (see the module's description)."""
    mujoco = require_mujoco()
    out = np.zeros((len(world), c.nv))
    cols = np.flatnonzero(pressing.any(axis=0))
    if not len(c.dofs) or not len(cols):
        return out
    world, touching, joints = world[:, cols], pressing[:, cols], joints[cols]
    bodies, slot = np.unique(joints, return_inverse=True)
    # each touching body's contact centroid and its share by inverse distance to the centre of pressure
    onehot = np.zeros((len(joints), len(bodies)))
    onehot[np.arange(len(joints)), slot] = 1.0
    weight = touching.astype(float)
    count = weight @ onehot  # (F, B)
    centroid = ((weight[:, :, None] * world).transpose(0, 2, 1) @ onehot).transpose(0, 2, 1)
    centroid /= np.maximum(count, 1)[..., None]
    centroid[..., 2] = c.ground
    cop_safe = np.nan_to_num(wrench.centre_of_pressure)
    dist = np.linalg.norm(centroid - cop_safe[:, None], axis=2)
    share = np.where(count > 0, 1.0 / (dist + 0.01 * c.height), 0.0)
    share /= np.maximum(share.sum(axis=1, keepdims=True), 1e-300)
    shift = cop_safe - (share[:, None, :] @ centroid)[:, 0]
    at = centroid + shift[:, None]  # (F, B, 3): where each body's share pushes, keeping the centre of pressure
    force = share[..., None] * wrench.ground_force[:, None]  # (F, B, 3)
    moment = share * free[:, None]  # (F, B) about +Z

    jnt_of_dof = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, d.name) for d in c.dofs], np.int64)
    ax = axes[:, jnt_of_dof]  # (F, K, 3) world axes and anchors of the dofs
    an = anchors[:, jnt_of_dof]
    moves = ancestry(c.skeleton.parents)[np.ix_(bodies, [d.joint for d in c.dofs])].astype(float)  # (B, K)
    # over the bodies b that dof k moves: hinge a.(sum (x_b - o) x f_b) + a_z sum m_b; slide a.(sum f_b)
    sum_f = (force.transpose(0, 2, 1) @ moves).transpose(0, 2, 1)  # (F, K, 3)
    sum_xf = (np.cross(at, force).transpose(0, 2, 1) @ moves).transpose(0, 2, 1)
    sum_m = moment @ moves  # (F, K)
    hinge = np.array([d.kind == "hinge" for d in c.dofs])
    tau_h = np.einsum("fka,fka->fk", ax, sum_xf - np.cross(an, sum_f)) + ax[..., 2] * sum_m
    tau_s = np.einsum("fka,fka->fk", ax, sum_f)
    out[:, c.dof_qvel] = np.where(hinge[None], tau_h, tau_s)
    return out


def _per_joint(c: Character, generalized: np.ndarray, kind: str) -> np.ndarray:
    """Norm per BVH joint ``(F, J)`` of its ``kind`` dofs' generalized forces."""
    out = np.zeros((len(generalized), c.skeleton.num_joints))
    for k, d in enumerate(c.dofs):
        if d.kind == kind:
            out[:, d.joint] += generalized[:, c.dof_qvel[k]] ** 2
    return np.sqrt(out)


__all__ = ["ContactPoints", "Plausibility", "contact_points", "finite_differences", "plausibility"]
