"""A simulated character made from a BVH skeleton: bodies, joints, masses, geometry and gains.

:func:`build_character` turns a :class:`~kinema.Motion`'s skeleton into a :class:`Character`,
a plain description (NumPy arrays, no MuJoCo) that :mod:`kinema.physics.export` writes as
MJCF or URDF and :mod:`kinema.physics.qpos` maps motions onto.

Conventions:

* **Axes and units.** MuJoCo's world is Z-up and in metres. The file's up axis
  (:func:`kinema.figure.up_axis`, given or guessed) is turned onto +Z by the smallest rotation
  (:meth:`kinema.UpAxis.rotation_to`), and lengths are scaled by the file's unit
  (:func:`kinema.figure.guess_units`, or ``metres_per_unit``). The rotation is applied to the
  roots only (their free joints' pose), so every other body's frame, relative to its parent,
  is the BVH joint's frame; gravity is -Z.
* **Bodies and joints.** One body per BVH joint, named after it, its frame the joint's frame.
  A root gets a free joint (named after it); every other joint gets a slide joint per position
  channel (``{joint}_Xposition``, along that axis of the parent's frame, measured from the
  OFFSET) and then a hinge per rotation channel, in channel order (``{joint}_Zrotation``...).
  MuJoCo composes a body's joints left to right, as BVH composes its channels, so a ZXY joint's
  three hinges are exactly ``Rz Rx Ry``, and 1- and 2-channel joints are exact too; a ball
  joint would be exact only for three channels and needs quaternion coordinates. The hinge
  angles are Euler angles, so the tracking controller's coordinates meet gimbal lock where the
  middle angle of a 3-channel joint reaches +-90 degrees; the clips it tracks rarely do.
  Joints without channels are welded to their parent. End Sites become sites.
* **Masses and inertias** from de Leva (1996), Table 4 (:mod:`.anthropometry`), for a body of
  ``total_mass`` (70 kg by default): each segment's mass is split among the joints that carry
  it in proportion to their bones' lengths; each bone's centre of mass lies at the table's
  fraction of its length for the limbs (upper arm, forearm, thigh, shank) and at its middle
  for segments that rigs split into several bones (trunk, head and neck, hand, foot); its
  inertia from the table's radii of gyration times its length, no less than its capsule's.
* **Geometry.** A capsule per bone (joint to child or End Site), its radius a fraction of the
  figure's height per segment (``RADII``); a joint without a bone gets a ball. A root with one
  child and no End Site (Bandai-Namco's ``joint_Root`` on the floor under the hips) only
  carries the figure: it has no shape and the offset to its child is no bone. Capsules collide
  with the ground only, not with each other. Each foot gets a sole box (heel to toe joint, and toe to tip) fitted to the
  clip: flat on the ground at the frame where the ankle is lowest, no less than 2% and no
  more than 6% of the figure's height below the ankle; the foot's capsules then do not touch
  the ground, the soles do, and the bone down to the ankle stops one radius short of it.
* **Gains** for the stable PD controller: each degree of freedom's stiffness is
  ``kp = I w^2`` and damping ``kd = 2 zeta I w``, with ``I`` the inertia of everything the
  joint carries about its centre (the trace of the subtree's inertia tensor over 3, in the
  rest pose; for a slide joint the subtree's mass), ``w = 2 pi frequency`` (10 Hz). A leg carries the
  whole body in stance, so its joints' ``I`` is at least the body's mass at a tenth of its
  height, ``M (H / 10)^2``. Each dof's armature (rotor inertia) is 1% of its ``I``, which
  keeps the lightest joints (fingers, toes) stable at the 600 Hz timestep.
* **Torque limits** of human scale: DeepMimic's humanoid (Peng et al. 2018,
  ``data/characters/humanoid3d.txt``, 45 kg) caps the chest and hips at 200 N m, the knees at
  150, the ankles at 90, the shoulders at 100, the elbows at 60 and the neck at 50 (its wrists
  are welded). Each hinge takes its segment's (``TORQUE_LIMITS``: trunk joints the chest's,
  head and neck the neck's, hands and fingers half the elbow's, toes the ankle's) times
  ``total_mass / 45 kg`` (torques of a body of the same build scale with its mass and size;
  mass alone is the plain choice), times ``torque_scale``; a slide joint (position channels
  below a root) takes the body's weight in newtons. A 70 kg body: hips 311 N m, knees 233, ankles 140.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from ..body.roles import find_roles
from ..errors import PhysicsError
from ..figure import Z_UP, UpAxis, figure_height, guess_units, up_axis
from ..motion import Motion
from ..skeleton import Skeleton
from .anthropometry import DE_LEVA_1996, classify, segment_masses
from .dof import Dof, body_order, qpos_from_motion_dofs, skeleton_dofs

GRAVITY = 9.81
# capsule radius of each segment's bones, as a fraction of the figure's height
RADII = {
    "head": 0.05,
    "trunk": 0.06,
    "upper_arm": 0.025,
    "forearm": 0.02,
    "hand": 0.018,
    "thigh": 0.04,
    "shank": 0.03,
    "foot": 0.02,
}
SINGLE_BONE = ("upper_arm", "forearm", "thigh", "shank")  # segments a rig carries on one bone
LEGS = ("thigh", "shank", "foot")
# N m at each segment's proximal joint: DeepMimic's humanoid3d (TorqueLim), for its 45 kg body
TORQUE_LIMITS = {
    "trunk": 200.0,
    "head": 50.0,
    "thigh": 200.0,
    "shank": 150.0,
    "foot": 90.0,
    "upper_arm": 100.0,
    "forearm": 60.0,
    "hand": 30.0,  # welded in DeepMimic: half the elbow's
}
TORQUE_MASS = 45.0  # kg: DeepMimic's humanoid, whose limits TORQUE_LIMITS are
_SAMPLES = 64  # frames looked at to place the geometry
_MIN_BONE = 0.01  # of the height: the least bone length a body's mass share counts


@dataclass(frozen=True)
class Geom:
    """A collision shape in its body's frame (metres): a capsule ``start``-``end`` of ``radius``,
    a sphere at ``start``, or a box centred at ``start`` with axes ``rotation`` and ``half`` sizes."""

    joint: int
    kind: str  # "capsule", "sphere" or "box"
    start: np.ndarray
    end: np.ndarray | None = None
    radius: float = 0.0
    rotation: np.ndarray | None = None
    half: np.ndarray | None = None
    contact: bool = True  # touches the ground
    name: str = ""


@dataclass(frozen=True, eq=False)
class Character:
    """Everything a simulator needs to know of a BVH skeleton (metres, kilograms, seconds; Z up).

    Arrays are per BVH joint unless said otherwise; ``dofs`` lists the hinge and slide joints
    in MuJoCo's order (bodies depth-first as nested in the model, each body's slides then
    hinges), ``kp``, ``kd``, ``torque_limit`` and ``armature`` follow it.
    """

    skeleton: Skeleton
    offset_rule: str
    up: UpAxis
    metres_per_unit: float
    rotation: np.ndarray  # (3, 3): file axes to MuJoCo's (the up axis onto +Z)
    height: float  # metres
    total_mass: float
    table: str
    segments: tuple[str, ...]
    masses: np.ndarray  # (J,)
    coms: np.ndarray  # (J, 3) centre of mass in the body's frame
    inertias: np.ndarray  # (J, 3, 3) about the centre of mass, in the body's frame
    bones: np.ndarray  # (J, 3) each joint's translation from its parent (metres; the clip's median)
    geoms: tuple[Geom, ...]
    dofs: tuple[Dof, ...]
    kp: np.ndarray
    kd: np.ndarray
    torque_limit: np.ndarray
    armature: np.ndarray
    ranges: np.ndarray | None  # (dofs, 2) joint limits, or None
    body_inertia: float = 0.0  # the whole body's inertia about its root in the rest pose (trace / 3), kg m^2
    ground: float = 0.0  # height of the ground plane (metres, along +Z)
    frequency: float = 10.0
    damping_ratio: float = 1.0
    timestep: float = 1 / 600
    friction: float = 1.0
    name: str = "character"

    @cached_property
    def body_order(self) -> tuple[int, ...]:
        """The joints in the order MuJoCo numbers their bodies (depth-first)."""
        return body_order(self.skeleton)

    @cached_property
    def site_names(self) -> tuple[str, ...]:
        """One name per End Site: its own, else ``{joint}_end``, made unique."""
        names: list[str] = []
        used: set[str] = set()
        for p, n in zip(self.skeleton.end_parents.tolist(), self.skeleton.end_names):
            base = n or f"{self.skeleton.names[p]}_end"
            name, k = base, 1
            while name in used:
                k += 1
                name = f"{base}{k}"
            used.add(name)
            names.append(name)
        return tuple(names)

    # -- layout of MuJoCo's state vectors ------------------------------------------------
    @cached_property
    def _layout(self) -> tuple[dict[int, int], dict[int, int], np.ndarray, np.ndarray, int, int]:
        """qpos and qvel addresses of each root's free joint and of each dof (MuJoCo's order)."""
        by_joint = self.dofs_of
        root_q: dict[int, int] = {}
        root_v: dict[int, int] = {}
        dof_q = np.zeros(len(self.dofs), np.int64)
        dof_v = np.zeros(len(self.dofs), np.int64)
        nq = nv = 0
        for j in self.body_order:
            if self.skeleton.parents[j] < 0:
                root_q[j], root_v[j] = nq, nv
                nq, nv = nq + 7, nv + 6
            for k in by_joint.get(j, []):
                dof_q[k], dof_v[k] = nq, nv
                nq, nv = nq + 1, nv + 1
        return root_q, root_v, dof_q, dof_v, nq, nv

    @property
    def nq(self) -> int:
        return self._layout[4]

    @property
    def nv(self) -> int:
        return self._layout[5]

    @property
    def root_qpos(self) -> dict[int, int]:
        """qpos address of each root's free joint (position 3, then quaternion w x y z)."""
        return self._layout[0]

    @property
    def root_qvel(self) -> dict[int, int]:
        """qvel address of each root's free joint (linear velocity in the world, angular in the body's frame)."""
        return self._layout[1]

    @property
    def dof_qpos(self) -> np.ndarray:
        """qpos address of each dof, in ``dofs`` order."""
        return self._layout[2]

    @property
    def dof_qvel(self) -> np.ndarray:
        """qvel address of each dof, in ``dofs`` order: the actuated degrees of freedom."""
        return self._layout[3]

    @cached_property
    def dofs_of(self) -> dict[int, list[int]]:
        """Each moving joint's dofs (indices into ``dofs``), in their order."""
        out: dict[int, list[int]] = {}
        for k, d in enumerate(self.dofs):
            out.setdefault(d.joint, []).append(k)
        return out

    @cached_property
    def geoms_of(self) -> dict[int, list[Geom]]:
        """Each joint's geoms."""
        out: dict[int, list[Geom]] = {}
        for g in self.geoms:
            out.setdefault(g.joint, []).append(g)
        return out

    @cached_property
    def feet(self) -> list[tuple[int, int | None]]:
        """``(ankle, toe)`` joints of each foot: the body roles' (toe None where a foot has none)."""
        return find_roles(self.skeleton).feet

    @property
    def weight(self) -> float:
        """The body's weight in newtons."""
        return self.total_mass * GRAVITY

    def dof_names(self) -> list[str]:
        return [d.name for d in self.dofs]


def _sample(motion: Motion) -> Motion:
    """Up to ``_SAMPLES`` frames spread over the clip (the rest pose for a motion without frames)."""
    if motion.num_frames == 0:
        return motion.rest_pose()
    frames = np.unique(np.linspace(0, motion.num_frames - 1, min(_SAMPLES, motion.num_frames)).round().astype(int))
    return motion[frames]


def _bone_inertia(m: float, v: np.ndarray, com_fraction: float, k_perp: float, k_long: float, r: float):
    """(centre of mass, inertia about it) of a bone of mass ``m`` along ``v`` from the body's origin."""
    length = float(np.linalg.norm(v))
    i_long = m * max((k_long * length) ** 2, r * r / 2)
    i_perp = m * max((k_perp * length) ** 2, (3 * r * r + length * length) / 12)
    u = v / length if length > 0 else np.zeros(3)
    return com_fraction * v, i_perp * np.eye(3) + (i_long - i_perp) * np.outer(u, u)


def _bone_vectors(skeleton: Skeleton, bones: np.ndarray, ends: np.ndarray, carried: np.ndarray, j: int) -> list:
    """The bones joint ``j``'s body carries: to each child and End Site, but not to a child a root only carries."""
    kids = [c for c in skeleton.child_lists[j] if not carried[c]]
    return [bones[c] for c in kids] + [ends[e] for e in np.flatnonzero(skeleton.end_parents == j)]


def _carried(skeleton: Skeleton) -> np.ndarray:
    """Joints whose parent is a root with no other child and no End Site: a frame that only carries the
    figure (Bandai-Namco's joint_Root on the floor under the Hips), so the offset to them is no bone."""
    out = np.zeros(len(skeleton), bool)
    for r in skeleton.roots:
        kids = skeleton.child_lists[r]
        if len(kids) == 1 and not np.any(skeleton.end_parents == r):
            out[kids[0]] = True
    return out


def _mass_properties(
    skeleton: Skeleton,
    segments: tuple[str, ...],
    bones: np.ndarray,
    ends: np.ndarray,
    masses: np.ndarray,
    radii: np.ndarray,
    table: str,
    carried: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Each body's centre of mass and inertia about it, from its bones (see the module's description)."""
    rows = DE_LEVA_1996[table]
    coms = np.zeros((len(skeleton), 3))
    inertias = np.zeros((len(skeleton), 3, 3))
    for j in range(len(skeleton)):
        vectors = [v for v in _bone_vectors(skeleton, bones, ends, carried, j) if np.linalg.norm(v) > 1e-9]
        m, r, row = masses[j], radii[j], rows[segments[j]]
        if not vectors:  # no bone: a ball
            inertias[j] = 0.4 * m * r * r * np.eye(3)
            continue
        lengths = np.array([np.linalg.norm(v) for v in vectors])
        shares = m * lengths / lengths.sum()
        k_perp = 0.5 * (row.sagittal + row.transverse)
        fraction = row.com if segments[j] in SINGLE_BONE else 0.5
        parts = [_bone_inertia(s, v, fraction, k_perp, row.longitudinal, r) for s, v in zip(shares, vectors)]
        com = sum(s * c for s, (c, _) in zip(shares, parts)) / m
        total = np.zeros((3, 3))
        for s, (c, inertia) in zip(shares, parts):
            d = c - com
            total += inertia + s * (d @ d * np.eye(3) - np.outer(d, d))
        coms[j], inertias[j] = com, total
    return coms, inertias


def _subtree_inertia(skeleton: Skeleton, bones: np.ndarray, masses: np.ndarray, coms: np.ndarray, inertias: np.ndarray):
    """For each joint: the mass it carries and the inertia of that subtree about the joint (trace / 3),
    in the rest pose (no rotation, each joint at its clip-median translation)."""
    n = len(skeleton)
    pos = np.zeros((n, 3))
    for j in range(n):
        p = skeleton.parents[j]
        pos[j] = bones[j] + (pos[p] if p >= 0 else 0.0)
    centre = pos + coms
    sub_mass = np.zeros(n)
    sub_inertia = np.zeros(n)
    for j in range(n):  # j and its ancestors carry j
        tr = np.trace(inertias[j]) / 3
        for a in (j, *skeleton.ancestors(j)):
            d = centre[j] - pos[a]
            sub_mass[a] += masses[j]
            sub_inertia[a] += tr + masses[j] * (2.0 / 3.0) * (d @ d)
    return sub_mass, sub_inertia


def _sole_geoms(
    skeleton: Skeleton,
    segments: tuple[str, ...],
    sample: Motion,
    rotation: np.ndarray,
    scale: float,
    height: float,
    ground: float,
) -> list[Geom]:
    """A box under each foot (heel to toe joint) and under each toe (to its tip), flat on the ground
    at the sampled frame where the ankle is lowest (see the module's description)."""
    pose = sample.world()
    pos = pose.positions @ rotation.T * scale  # (K, J, 3) MuJoCo's world
    rot = np.einsum("ab,kjbc->kjac", rotation, pose.rotations)
    ends = pose.end_positions @ rotation.T * scale
    width, thick = 0.055 * height, 0.02 * height
    out: list[Geom] = []

    def tip_of(j: int, k: int) -> np.ndarray | None:
        sites = np.flatnonzero(skeleton.end_parents == j)
        if len(sites):
            return ends[k, sites[0]]
        kids = skeleton.child_lists[j]
        return pos[k, kids[0]] if kids else None

    for ankle, toe in find_roles(skeleton).feet:
        k = int(np.argmin(pos[:, ankle, 2]))
        a = pos[k, ankle]
        t = pos[k, toe] if toe is not None else tip_of(ankle, k)
        if t is None:
            continue
        forward = (t - a) * [1, 1, 0]
        length = float(np.linalg.norm(forward))
        if length < 0.02 * height:
            continue  # a foot that points at the ground: no sole to fit
        forward /= length
        sole = a[2] - np.clip(a[2] - ground, 0.02 * height, 0.06 * height)
        side = np.cross([0.0, 0.0, 1.0], forward)
        axes = np.stack([forward, side, [0.0, 0.0, 1.0]], axis=1)
        pieces = [(ankle, a - 0.4 * length * forward, t)]
        if toe is not None:
            tip = tip_of(toe, k)
            if tip is None or np.linalg.norm((tip - t) * [1, 1, 0]) < 0.01 * height:
                tip = t + 0.35 * length * forward
            pieces.append((toe, t, tip))
        for body, back, front in pieces:
            span = max(float(np.dot(front - back, forward)), 0.01 * height)
            centre = back * [1, 1, 0] + forward * span / 2
            centre[2] = sole + thick / 2
            r_body = rot[k, body]
            out.append(
                Geom(
                    body,
                    "box",
                    r_body.T @ (centre - pos[k, body]),
                    rotation=r_body.T @ axes,
                    half=np.array([span / 2, width / 2, thick / 2]),
                    name=f"{skeleton.names[body]}_sole",
                )
            )
    return out


class _Frame(NamedTuple):
    """The file's axes and unit in MuJoCo's world."""

    up: UpAxis
    metres_per_unit: float
    rotation: np.ndarray  # (3, 3): the file's up axis onto +Z
    height: float  # metres


class _Bodies(NamedTuple):
    """Each body's segment, mass, centre of mass, inertia and translation from its parent."""

    segments: tuple[str, ...]
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    bones: np.ndarray


class _Gains(NamedTuple):
    """The stable PD's gains and each dof's armature, from the inertia each joint carries."""

    kp: np.ndarray
    kd: np.ndarray
    torque_limit: np.ndarray
    armature: np.ndarray
    body_inertia: float


def build_character(
    motion: Motion,
    *,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
    total_mass: float = 70.0,
    table: str = "male",
    ground: float = 0.0,
    frequency: float = 10.0,
    damping_ratio: float = 1.0,
    torque_scale: float = 1.0,
    limits: bool = False,
    timestep: float = 1 / 600,
    friction: float = 1.0,
    name: str = "character",
) -> Character:
    """The simulated character of ``motion``'s skeleton (see the module's description).

    ``up`` is the file's up axis (guessed when omitted), ``metres_per_unit`` its length unit
    (guessed), ``total_mass`` in kilograms, ``table`` de Leva's ``"male"`` or ``"female"`` row,
    ``ground`` the floor's height along the file's up axis in file units (as
    :mod:`kinema.ik.metrics` takes it; ``Character.ground`` is that in metres). The clip places the
    geometry (the median of each joint's translation; the soles) and, with ``limits``, gives
    each hinge and slide the range the clip uses plus 10 degrees (or 10% of the figure's
    height) on either side.
    """
    _check_parameters(motion.skeleton, table, total_mass, frequency, timestep, damping_ratio)
    if not (np.isfinite(torque_scale) and torque_scale > 0):
        raise PhysicsError(f"torque scale must be a positive number, got {torque_scale!r}")
    skeleton = motion.skeleton
    frame = _frame(motion, up, metres_per_unit)
    sample = _sample(motion)
    bodies = _bodies(skeleton, sample, frame, total_mass, table)
    floor = float(ground) * frame.metres_per_unit
    dofs = skeleton_dofs(skeleton)
    gains = _gains(skeleton, dofs, bodies, frame.height, total_mass, frequency, damping_ratio, torque_scale)
    return Character(
        skeleton,
        motion.offset_rule,
        **frame._asdict(),
        **bodies._asdict(),
        geoms=_geoms(skeleton, sample, frame, bodies, floor),
        dofs=dofs,
        **gains._asdict(),
        ranges=_ranges(motion, dofs, frame.metres_per_unit, frame.height) if limits else None,
        total_mass=float(total_mass),
        table=table,
        ground=floor,
        frequency=float(frequency),
        damping_ratio=float(damping_ratio),
        timestep=float(timestep),
        friction=float(friction),
        name=name,
    )


def _check_parameters(
    skeleton: Skeleton, table: str, total_mass: float, frequency: float, timestep: float, damping_ratio: float
) -> None:
    """A :class:`~kinema.errors.PhysicsError` for a parameter :func:`build_character` cannot use."""
    if table not in DE_LEVA_1996:
        raise PhysicsError(f"unknown anthropometric table {table!r}: expected one of {sorted(DE_LEVA_1996)}")
    for label, value in (("total mass", total_mass), ("frequency", frequency), ("timestep", timestep)):
        if not (np.isfinite(value) and value > 0):
            raise PhysicsError(f"{label} must be a positive number, got {value!r}")
    if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
        raise PhysicsError(f"damping ratio must be zero or positive, got {damping_ratio!r}")
    if skeleton.num_joints == 0:
        raise PhysicsError("the skeleton has no joints")


def _frame(motion: Motion, up: UpAxis | str | None, metres_per_unit: float | None) -> _Frame:
    """The file's up axis and unit (given or guessed), the rotation onto +Z, the figure's height in metres."""
    axis = up_axis(motion, up)
    scale = float(metres_per_unit) if metres_per_unit is not None else guess_units(motion, axis).metres_per_unit
    if not (np.isfinite(scale) and scale > 0):
        raise PhysicsError(f"metres per unit must be a positive number, got {metres_per_unit!r}")
    height = figure_height(motion, axis) * scale
    if not height > 0:
        height = max(float(np.ptp(motion.skeleton.rest_world().points(), axis=0).max()) * scale, 1e-3)
    return _Frame(axis, scale, axis.rotation_to(Z_UP), height)


def _bodies(skeleton: Skeleton, sample: Motion, frame: _Frame, total_mass: float, table: str) -> _Bodies:
    """Segments by name, de Leva's masses split by bone length, centres of mass and inertias."""
    bones = np.median(sample.local_translations(), axis=0) * frame.metres_per_unit
    ends = skeleton.end_offsets * frame.metres_per_unit
    segments = classify(skeleton)
    carried = _carried(skeleton)
    lengths = np.array(
        [sum(np.linalg.norm(v) for v in _bone_vectors(skeleton, bones, ends, carried, j)) for j in range(len(skeleton))]
    )
    masses = segment_masses(segments, np.maximum(lengths, _MIN_BONE * frame.height), total_mass, table)
    radii = _radii(segments, frame.height)
    coms, inertias = _mass_properties(skeleton, segments, bones, ends, masses, radii, table, carried)
    return _Bodies(segments, masses, coms, inertias, bones)


def _short(bone: np.ndarray, radius: float) -> np.ndarray:
    """A bone down to an ankle with a sole, stopped one capsule radius short of the ankle (at most halved):
    the sole, not the shank's round end, meets the ground (a clip whose ankles come within a shank's
    radius of the floor, as the HYU sample walk's 4.7 cm, would otherwise stand on two balls)."""
    return bone * max(1.0 - radius / float(np.linalg.norm(bone)), 0.5)


def _radii(segments: tuple[str, ...], height: float) -> np.ndarray:
    """Each body's capsule radius (metres)."""
    return np.array([RADII[s] * height for s in segments])


def _geoms(skeleton: Skeleton, sample: Motion, frame: _Frame, bodies: _Bodies, floor: float) -> tuple[Geom, ...]:
    """A capsule per bone (a ball for a joint without one), then the soles (see the module's description)."""
    segments, height = bodies.segments, frame.height
    soles = _sole_geoms(skeleton, segments, sample, frame.rotation, frame.metres_per_unit, height, floor)
    ends = skeleton.end_offsets * frame.metres_per_unit
    carried = _carried(skeleton)
    radii = _radii(segments, height)
    soled = {g.joint for g in soles}
    geoms: list[Geom] = []
    for j in range(len(skeleton)):
        if skeleton.parents[j] < 0 and any(carried[c] for c in skeleton.child_lists[j]):
            continue  # a root that only carries the figure has no shape
        kids = [c for c in skeleton.child_lists[j] if not carried[c]]  # _bone_vectors' order: these first
        vectors = [
            _short(v, radii[j]) if i < len(kids) and kids[i] in soled else v
            for i, v in enumerate(_bone_vectors(skeleton, bodies.bones, ends, carried, j))
            if np.linalg.norm(v) > 1e-6 * height
        ]
        touches = not (segments[j] == "foot" and soles)  # with soles, no foot capsule touches the ground
        if not vectors:
            geoms.append(Geom(j, "sphere", np.zeros(3), radius=radii[j], contact=touches))
        for v in vectors:
            geoms.append(Geom(j, "capsule", np.zeros(3), end=v, radius=radii[j], contact=touches))
    return tuple(geoms + soles)


def _gains(
    skeleton: Skeleton,
    dofs: tuple[Dof, ...],
    bodies: _Bodies,
    height: float,
    total_mass: float,
    frequency: float,
    damping_ratio: float,
    torque_scale: float,
) -> _Gains:
    """Stable-PD gains ``kp = I w^2``, ``kd = 2 zeta I w`` per dof (``w = 2 pi frequency``) and armatures,
    from the inertia ``I`` each joint carries (a leg's at least ``M (H / 10)^2``); the motors' human-scale
    limits (see the module's description)."""
    sub_mass, sub_inertia = _subtree_inertia(skeleton, bodies.bones, bodies.masses, bodies.coms, bodies.inertias)
    legs = total_mass * (0.1 * height) ** 2  # a leg carries the body in stance
    carried = np.array(
        [
            sub_mass[d.joint]
            if d.kind == "slide"
            else max(sub_inertia[d.joint], legs if bodies.segments[d.joint] in LEGS else 0.0)
            for d in dofs
        ]
    )
    omega = 2 * np.pi * frequency
    kp = carried * omega**2
    return _Gains(
        kp,
        2 * damping_ratio * carried * omega,
        torque_limits(bodies.segments, dofs, total_mass) * torque_scale,
        0.01 * carried,
        float(sub_inertia[skeleton.roots[0]]),
    )


def torque_limits(segments: tuple[str, ...], dofs: tuple[Dof, ...], total_mass: float) -> np.ndarray:
    """Each dof's human-scale limit: its joint's segment's ``TORQUE_LIMITS`` times ``total_mass / TORQUE_MASS``
    (N m) for a hinge, the body's weight (N) for a slide."""
    scale = total_mass / TORQUE_MASS
    return np.array(
        [total_mass * GRAVITY if d.kind == "slide" else TORQUE_LIMITS[segments[d.joint]] * scale for d in dofs]
    )


def _ranges(motion: Motion, dofs: tuple[Dof, ...], scale: float, height: float) -> np.ndarray:
    """Each dof's range over the clip (in qpos units) widened by 10 degrees or 10% of the height."""
    q = qpos_from_motion_dofs(motion, dofs, scale)
    margin = np.array([np.radians(10.0) if d.kind == "hinge" else 0.1 * height for d in dofs])
    if len(q) == 0:
        return np.stack([-np.pi - margin, np.pi + margin], axis=1)
    return np.stack([q.min(axis=0) - margin, q.max(axis=0) + margin], axis=1)
