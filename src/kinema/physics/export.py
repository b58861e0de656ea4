"""The character as MJCF (MuJoCo's XML) or URDF, and a clip as ``qpos`` per frame.

:func:`mjcf` and :func:`urdf` are text, built without MuJoCo; :func:`build_model` compiles a
character with MuJoCo (the ``physics`` extra). :func:`write_qpos` writes a clip's ``qpos`` as an
``.npz`` that :func:`read_qpos` (or ``numpy.load``) reads. The MJCF has everything :mod:`.character`
describes, plus a ground plane (friction ``character.friction``), gravity -Z, the timestep,
one motor per hinge and slide (gear 1, control and force range +-``torque_limit``, human-scale; ``user``
holds its stable-PD gains ``kp kd``) and, with limits, joint ranges.

URDF has no multi-axis joints and no free joint: a BVH joint with k channels becomes a chain
of k URDF joints through k - 1 links named ``{joint}__{channel}`` (0.1 g each, taken from the
joint's own link, so the masses still sum to the total), a root is the base link, free in
MuJoCo's URDF loader (``<mujoco><compiler fusestatic="false"/></mujoco>`` keeps every link a
body). Capsules become a cylinder and two spheres; sole boxes stay boxes.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import PhysicsError
from ..io._npz import read_members, write_arrays
from ..io._output import output_path
from ..motion import Motion
from ..rotations import euler_from_matrix, quat_from_matrix
from .character import GRAVITY, Character, Geom
from .qpos import qpos_from_motion

if TYPE_CHECKING:
    import mujoco

_LINK_MASS = 1e-4  # kg: each intermediate URDF link of a multi-channel joint


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v: Any) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=np.float64).reshape(-1))


def _full_inertia(i: np.ndarray) -> str:
    return _vec([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])


def _mjcf_geom(parent: ET.Element, g: Geom, rgba: str) -> None:
    attrs = {"rgba": rgba}
    if not g.contact:
        attrs.update(contype="0", conaffinity="0")
    if g.name:
        attrs["name"] = g.name
    if g.kind == "capsule":
        attrs.update(type="capsule", fromto=_vec(np.concatenate([g.start, g.end])), size=_num(g.radius))
    elif g.kind == "sphere":
        attrs.update(type="sphere", pos=_vec(g.start), size=_num(g.radius))
    else:
        attrs.update(type="box", pos=_vec(g.start), quat=_vec(quat_from_matrix(g.rotation)), size=_vec(g.half))
    ET.SubElement(parent, "geom", attrs)


_COLOURS = {"foot": "0.35 0.45 0.6 1", "hand": "0.85 0.7 0.55 1", "head": "0.85 0.7 0.55 1"}


@dataclass(frozen=True)
class Servos:
    """Position servos in place of the motors (MuJoCo's ``position`` actuators): per dof, ``ctrl`` is the
    target, the force ``kp (ctrl - q) - kv qdot`` clipped at the character's ``torque_limit``."""

    kp: np.ndarray
    kv: np.ndarray
    ctrlrange: np.ndarray  # (dofs, 2)


def mjcf(
    character: Character,
    *,
    joint_damping: np.ndarray | None = None,
    servos: Servos | None = None,
    integrator: str = "Euler",
) -> str:
    """The character as an MJCF document (see the module's description).

    For a simulation's own model: ``joint_damping`` gives each dof (``dofs`` order) that damping (the
    stable PD's implicit half), ``servos`` replaces the motors by position servos, ``integrator``
    is MuJoCo's.
    """
    c = character
    root, world = _mjcf_world(c, integrator)
    _mjcf_bodies(world, c, joint_damping)
    _mjcf_actuators(root, c, servos)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


def _mjcf_world(c: Character, integrator: str) -> tuple[ET.Element, ET.Element]:
    """The document's options, defaults and assets, and its world body with the light and the floor."""
    root = ET.Element("mujoco", model=c.name)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(
        root,
        "option",
        timestep=_num(c.timestep),
        gravity=_vec([0, 0, -GRAVITY]),
        integrator=integrator,
        cone="elliptic",
    )
    ET.SubElement(root, "size", nuser_actuator="2")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="1280", offheight="720")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", damping="0", limited="false")
    friction = f"{_num(c.friction)} 0.005 0.0001"
    ET.SubElement(default, "geom", contype="1", conaffinity="0", condim="3", friction=friction)
    ET.SubElement(default, "site", size=_num(0.01 * c.height), rgba="1 0.3 0.3 1")
    assets = ET.SubElement(root, "asset")
    ET.SubElement(
        assets,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        rgb1=".75 .75 .75",
        rgb2=".6 .6 .6",
        width="256",
        height="256",
    )
    ET.SubElement(assets, "material", name="grid", texture="grid", texrepeat="8 8", reflectance="0")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos=_vec([0, 0, 4 * c.height]), dir="0 0 -1", directional="true")
    ET.SubElement(
        world,
        "geom",
        name="floor",
        type="plane",
        size="0 0 1",
        pos=_vec([0, 0, c.ground]),
        material="grid",
        contype="1",
        conaffinity="1",
        condim="3",
    )

    return root, world


def _mjcf_bodies(world: ET.Element, c: Character, joint_damping: np.ndarray | None) -> None:
    """One body per joint (parents first), with its joints, inertia, geoms and End Site sites."""
    skel = c.skeleton
    dofs_of, geoms_of = c.dofs_of, c.geoms_of
    elements: dict[int, ET.Element] = {}
    for j in c.body_order:
        p = int(skel.parents[j])
        parent = world if p < 0 else elements[p]
        offset = np.zeros(3) if p < 0 else skel.offsets[j] * c.metres_per_unit  # a root's pose is its free joint's
        body = ET.SubElement(parent, "body", name=skel.names[j], pos=_vec(offset))
        elements[j] = body
        if p < 0:
            ET.SubElement(body, "freejoint", name=skel.names[j])
        for k in dofs_of.get(j, []):
            d = c.dofs[k]
            axis = np.eye(3)[d.axis]
            attrs = {"name": d.name, "type": d.kind, "axis": _vec(axis), "armature": _num(c.armature[k])}
            if joint_damping is not None:
                attrs["damping"] = _num(joint_damping[k])
            if c.ranges is not None:
                attrs.update(limited="true", range=_vec(c.ranges[k]))
            ET.SubElement(body, "joint", attrs)
        ET.SubElement(
            body, "inertial", pos=_vec(c.coms[j]), mass=_num(c.masses[j]), fullinertia=_full_inertia(c.inertias[j])
        )
        rgba = _COLOURS.get(c.segments[j], "0.8 0.55 0.4 1")
        for g in geoms_of.get(j, []):
            _mjcf_geom(body, g, rgba)
        for e in np.flatnonzero(skel.end_parents == j):
            ET.SubElement(body, "site", name=c.site_names[e], pos=_vec(skel.end_offsets[e] * c.metres_per_unit))


def _mjcf_actuators(root: ET.Element, c: Character, servos: Servos | None) -> None:
    """One motor per dof (or a position servo with ``servos``), its force bounded by the torque limit."""
    actuators = ET.SubElement(root, "actuator")
    for k, d in enumerate(c.dofs):
        limit = _vec([-c.torque_limit[k], c.torque_limit[k]])
        if servos is None:
            attrs = {"ctrlrange": limit}
        else:
            attrs = {"kp": _num(servos.kp[k]), "kv": _num(servos.kv[k]), "ctrlrange": _vec(servos.ctrlrange[k])}
        ET.SubElement(
            actuators,
            "motor" if servos is None else "position",
            name=d.name,
            joint=d.name,
            gear="1",
            forcerange=limit,
            user=_vec([c.kp[k], c.kd[k]]),
            **attrs,
        )


def _rpy(rotation: np.ndarray) -> str:
    """URDF's roll, pitch, yaw (fixed axes X, Y, Z) of a rotation matrix."""
    return _vec(euler_from_matrix(rotation, "xyz"))


def _z_onto(v: np.ndarray) -> np.ndarray:
    """A rotation taking +Z onto the direction of ``v``."""
    z = v / np.linalg.norm(v)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _urdf_shapes(link: ET.Element, g: Geom) -> None:
    shapes: list[tuple[np.ndarray, np.ndarray, str, dict[str, str]]] = []
    if g.kind == "capsule":
        v = g.end - g.start
        length = float(np.linalg.norm(v))
        rot = _z_onto(v)
        shapes.append((g.start + v / 2, rot, "cylinder", {"radius": _num(g.radius), "length": _num(length)}))
        shapes += [(p, np.eye(3), "sphere", {"radius": _num(g.radius)}) for p in (g.start, g.end)]
    elif g.kind == "sphere":
        shapes.append((g.start, np.eye(3), "sphere", {"radius": _num(g.radius)}))
    else:
        shapes.append((g.start, g.rotation, "box", {"size": _vec(2 * g.half)}))
    for pos, rot, kind, attrs in shapes:
        for tag in ("visual", "collision") if g.contact else ("visual",):
            element = ET.SubElement(link, tag)
            ET.SubElement(element, "origin", xyz=_vec(pos), rpy=_rpy(rot))
            shape = ET.SubElement(element, "geometry")
            ET.SubElement(shape, kind, attrs)


def urdf(character: Character) -> str:
    """The character as a URDF document (see the module's description)."""
    c, skel = character, character.skeleton
    robot = ET.Element("robot", name=c.name)
    extension = ET.SubElement(robot, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true", balanceinertia="false")
    roots = [int(r) for r in skel.roots]
    if len(roots) > 1:
        ET.SubElement(robot, "link", name="base")  # one tree: the roots hang from a base by floating joints
    dofs_of, geoms_of = c.dofs_of, c.geoms_of
    for j in c.body_order:
        name = skel.names[j]
        ks = dofs_of.get(j, [])
        own_mass = c.masses[j] - _LINK_MASS * max(len(ks) - 1, 0)
        link = ET.SubElement(robot, "link", name=name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(c.coms[j]), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_num(own_mass))
        i = c.inertias[j] * own_mass / c.masses[j]
        ET.SubElement(
            inertial,
            "inertia",
            ixx=_num(i[0, 0]),
            ixy=_num(i[0, 1]),
            ixz=_num(i[0, 2]),
            iyy=_num(i[1, 1]),
            iyz=_num(i[1, 2]),
            izz=_num(i[2, 2]),
        )
        for g in geoms_of.get(j, []):
            _urdf_shapes(link, g)
        p = int(skel.parents[j])
        if p < 0:
            if len(roots) > 1:
                joint = ET.SubElement(robot, "joint", name=name, type="floating")
                ET.SubElement(joint, "parent", link="base")
                ET.SubElement(joint, "child", link=name)
            continue
        chain = [skel.names[p]] + [f"{name}__{c.dofs[k].name[len(name) + 1 :]}" for k in ks[:-1]] + [name]
        for between in chain[1:-1]:
            mid = ET.SubElement(robot, "link", name=between)
            inertial = ET.SubElement(mid, "inertial")
            ET.SubElement(inertial, "mass", value=_num(_LINK_MASS))
            tiny = _num(_LINK_MASS * (0.01 * c.height) ** 2)
            ET.SubElement(inertial, "inertia", ixx=tiny, ixy="0", ixz="0", iyy=tiny, iyz="0", izz=tiny)
        if not ks:
            joint = ET.SubElement(robot, "joint", name=f"{name}_fixed", type="fixed")
            ET.SubElement(joint, "origin", xyz=_vec(skel.offsets[j] * c.metres_per_unit), rpy="0 0 0")
            ET.SubElement(joint, "parent", link=chain[0])
            ET.SubElement(joint, "child", link=name)
            continue
        for n, k in enumerate(ks):
            d = c.dofs[k]
            kind = "prismatic" if d.kind == "slide" else ("revolute" if c.ranges is not None else "continuous")
            joint = ET.SubElement(robot, "joint", name=d.name, type=kind)
            offset = skel.offsets[j] * c.metres_per_unit if n == 0 else np.zeros(3)
            ET.SubElement(joint, "origin", xyz=_vec(offset), rpy="0 0 0")
            ET.SubElement(joint, "parent", link=chain[n])
            ET.SubElement(joint, "child", link=chain[n + 1])
            ET.SubElement(joint, "axis", xyz=_vec(np.eye(3)[d.axis]))
            if kind != "continuous":
                lo, hi = c.ranges[k] if c.ranges is not None else (-10.0 * c.height, 10.0 * c.height)
                ET.SubElement(
                    joint, "limit", lower=_num(lo), upper=_num(hi), effort=_num(c.torque_limit[k]), velocity="100"
                )
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"


def _write_text(path: str | os.PathLike, text: str) -> None:
    with output_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)


def write_mjcf(character: Character, path: str | os.PathLike) -> None:
    """Write :func:`mjcf` to ``path`` (whole or not at all)."""
    _write_text(path, mjcf(character))


def write_urdf(character: Character, path: str | os.PathLike) -> None:
    """Write :func:`urdf` to ``path`` (whole or not at all)."""
    _write_text(path, urdf(character))


def write_qpos(character: Character, motion: Motion, path: str | os.PathLike) -> np.ndarray:
    """Write the clip as MuJoCo ``qpos`` per frame to an ``.npz``: ``qpos`` ``(frames, nq)``, ``fps``,
    ``metres_per_unit`` (the scale used), ``up`` (the file's up axis, turned onto +Z) and
    ``joint_names`` (MuJoCo's joints in qpos order). Returns the qpos."""
    qpos = qpos_from_motion(character, motion)
    names = [character.skeleton.names[r] for r in character.root_qpos] + character.dof_names()
    write_arrays(
        path,
        {
            "qpos": qpos,
            "fps": np.float64(motion.fps),
            "metres_per_unit": np.float64(character.metres_per_unit),
            "up": np.str_(character.up.name),
            "joint_names": np.array(names),
        },
    )
    return qpos


@dataclass(frozen=True)
class QposClip:
    """A clip as MuJoCo coordinates, as :func:`write_qpos` writes it."""

    qpos: np.ndarray  # (frames, nq)
    fps: float
    metres_per_unit: float  # the scale the file's lengths were turned into metres by
    up: str  # the file's up axis, turned onto +Z
    joint_names: tuple[str, ...]  # MuJoCo's joints in qpos order (a free joint once, for its 7 numbers)


def read_qpos(path: str | os.PathLike) -> QposClip:
    """The clip :func:`write_qpos` wrote to ``path``; a file that is not one is a :class:`PhysicsError`."""
    name = os.fspath(path)
    members = read_members(name, "qpos file", PhysicsError)
    missing = [k for k in ("qpos", "fps", "metres_per_unit", "up", "joint_names") if k not in members]
    if missing:
        raise PhysicsError(f"{name}: not a qpos file (no {', '.join(map(repr, missing))} in the archive)")
    qpos = members["qpos"]
    if qpos.ndim != 2 or qpos.dtype.kind != "f":
        raise PhysicsError(f"{name}: qpos must be numbers of shape (frames, nq), got {qpos.dtype} {qpos.shape}")
    for key in ("fps", "metres_per_unit"):
        value = members[key]
        if value.shape or value.dtype.kind != "f" or not (np.isfinite(value) and value > 0):
            raise PhysicsError(f"{name}: {key} must be a positive number, got {value!r}")
    names = members["joint_names"]
    return QposClip(
        qpos.astype(np.float64),
        float(members["fps"]),
        float(members["metres_per_unit"]),
        str(members["up"]),
        tuple(str(n) for n in names.reshape(-1)),
    )


def require_mujoco() -> Any:
    """The ``mujoco`` module, or a :class:`~kinema.errors.PhysicsError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise PhysicsError("MuJoCo is not installed: pip install 'kinema[physics]' (or pip install mujoco)") from None
    return mujoco


def build_model(character: Character) -> mujoco.MjModel:
    """The character compiled by MuJoCo; checks that MuJoCo numbers its state as the character does."""
    mujoco = require_mujoco()
    try:
        model = mujoco.MjModel.from_xml_string(mjcf(character))
    except ValueError as exc:  # MuJoCo's compiler rejects the model: a skeleton we cannot express
        raise PhysicsError(f"MuJoCo cannot compile the character: {' '.join(str(exc).split())}") from None
    if model.nq != character.nq or model.nv != character.nv:
        raise AssertionError(f"MuJoCo's state size {model.nq}/{model.nv}, ours {character.nq}/{character.nv}")
    return model
