"""glTF 2.0 out and in: a motion as a skinned, animated armature (``.glb`` binary or ``.gltf`` JSON).

**The file kinema writes.** glTF measures in metres with +Y up; the motion is converted once, with
kinema's up-axis and unit guesses (:func:`~kinema.figure.guess_up_axis`, :func:`~kinema.figure.guess_units`)
or the caller's ``up`` and ``metres_per_unit``: a file point ``p`` becomes ``s C p``, ``C`` the turn
of the file's up onto +Y, ``s`` metres per unit. Local rotations become ``C R C^T`` (a quaternion
``(w, v)`` becomes ``(w, C v)``), local translations ``s C t``.

- Nodes ``0 .. J-1`` are the joints, named after them, their default transform the rest pose (the
  OFFSETs); nodes ``J .. J+E-1`` are the End Sites, leaf nodes named after the End Site (or
  ``JOINT_End``). End Sites are nodes and skin joints so that Blender and Godot give every leaf bone
  its length and direction (a leaf bone without a child gets a guess), and so that a viewer and a
  reader see where each limb ends.
- Each joint's rest orientation turns its local +Y onto its bone, towards the mean of its children
  and End Sites (a joint without one keeps its parent's): Blender's importer draws a bone along its
  +Y, so the armature's bones lie along the limbs. The rest pose is still BVH's (no joint turned);
  only the frames the rotations are measured in differ: a node's rotation is ``B_p^T R B_j``.
- One skin lists every joint and End Site, with inverse bind matrices of the rest pose, so
  importers make an armature.
- One animation: a rotation channel per joint (unit quaternions, float32) and a translation
  channel for every root and every joint with position channels, keyed at the frame times, LINEAR.
- ``mesh="capsules"``: a mesh of capsules along the bones in the rest pose, skinned by linear blend
  skinning. A capsule turns with its bone's joint, and blends smoothly into the bone above at its
  base and into the bones below at its tip, half and half at the joint itself (at most three
  joints weigh on a vertex, the weights sum to one exactly in float32).
- Extras (ignored by other tools) keep what glTF has no place for: each joint's BVH channel layout
  and the frame time, so a file read back has the same channels.

**Reading** (:func:`read_gltf`) takes any glTF 2.0 file with an animated node hierarchy (kinema's,
Blender's exporter's, ...): see its description.
"""

from __future__ import annotations

import base64
import json
import os
import struct
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import FormatError
from ..figure import Y_UP, UpAxis, figure_height, guess_units, up_axis
from ..motion import Motion
from ..rotations import matrix_from_quat, quat_inv, quat_mul, quat_normalize, quat_rotate, slerp
from ..skeleton import Skeleton
from ._output import output_path

PathLike = str | os.PathLike

MESHES = ("capsules", "none")
BUFFERS = ("embed", "file")

_GLB_MAGIC = 0x46546C67  # "glTF"
_JSON_CHUNK = 0x4E4F534A  # "JSON"
_BIN_CHUNK = 0x004E4942  # "BIN\0"
_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963

# the figure: capsule radius as a fraction of the figure's height (no more than a share of the bone's length)
CAPSULE_RADIUS = 0.035
_RADIUS_PER_LENGTH = 0.35
_SEGMENTS = 12  # vertices around a capsule
_CAP_RINGS = 4  # rings of each end's half sphere, its pole apart
_LINK_REACH = 0.3  # a bone from a root longer than this (a fraction of the height) is a link, not a limb
_WEIGHT_STEP = 2.0**-16  # weights are multiples of this, so that they sum to one exactly in float32
# the viewer's orange, sRGB (0.93, 0.55, 0.20), in the linear colour space glTF's baseColorFactor is in
_COLOUR = [0.8481, 0.2633, 0.0331, 1.0]


# -- writing -------------------------------------------------------------------------------------------------------


class _Binary:
    """The one buffer being built: each array a buffer view (4-byte aligned), with its accessors."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, data: np.ndarray, target: int | None = None) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        pad = -self.length % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.length += pad
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.parts.append(raw)
        self.length += len(raw)
        self.views.append(view)
        return len(self.views) - 1

    def accessor(
        self, view: int, component: int, count: int, kind: str, *, offset: int = 0, bounds: np.ndarray | None = None
    ) -> int:
        """An accessor of ``count`` elements of ``kind`` in ``view``; ``bounds`` ``(count, k)`` gives min and max."""
        acc: dict = {"bufferView": view, "componentType": component, "count": int(count), "type": kind}
        if offset:
            acc["byteOffset"] = int(offset)
        if bounds is not None:
            acc["min"] = [_number(v) for v in bounds.min(axis=0)]
            acc["max"] = [_number(v) for v in bounds.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def array(self, data: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        """One array ``(count, k)`` as its own view and accessor."""
        component = {np.float32: _FLOAT, np.uint8: _UBYTE, np.uint16: _USHORT, np.uint32: _UINT}[data.dtype.type]
        flat = data.reshape(len(data), -1)
        return self.accessor(self.view(data, target), component, len(data), kind, bounds=flat if bounds else None)

    def data(self) -> bytes:
        return b"".join(self.parts)


def _number(value: np.generic) -> float | int:
    """A float32 or integer element as the JSON number of the same value (``item()``: a Python int, or
    the float of the same value)."""
    return value.item()


@dataclass(frozen=True)
class _Placement:
    """How file coordinates become glTF's: ``s C p`` (``s`` metres per unit, ``C`` file up onto +Y)."""

    scale: float
    turn: np.ndarray
    height: float  # the figure's height in metres

    def points(self, p: np.ndarray) -> np.ndarray:
        return self.scale * (np.asarray(p, dtype=np.float64) @ self.turn.T)

    def quaternions(self, q: np.ndarray) -> np.ndarray:
        """Rotations ``R`` as ``C R C^T``, both ``(w, x, y, z)``: the axis turns with the points."""
        out = np.empty(q.shape)
        out[..., 1:] = q[..., 1:] @ self.turn.T
        out[..., 0] = q[..., 0]
        return out


def _placement(motion: Motion, up: UpAxis | str | None, metres_per_unit: float | None) -> _Placement:
    up = up_axis(motion, up)
    scale = float(metres_per_unit) if metres_per_unit is not None else guess_units(motion, up).metres_per_unit
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"metres_per_unit must be a positive number, got {metres_per_unit!r}")
    return _Placement(scale, up.rotation_to(Y_UP), figure_height(motion, up) * scale)


def _end_names(motion: Motion) -> list[str]:
    """A unique node name for each End Site: its own name, else ``JOINT_End`` (numbered where taken)."""
    skel = motion.skeleton
    bases = [own or f"{skel.names[joint]}_End" for joint, own in zip(skel.end_parents.tolist(), skel.end_names)]
    return _unique(bases, taken=skel.names)


def _document(motion: Motion, mesh: str, up: UpAxis | str | None, metres_per_unit: float | None) -> tuple[dict, bytes]:
    """The glTF JSON (without its buffer's ``uri``) and the binary buffer."""
    if mesh not in MESHES:
        raise ValueError(f"mesh must be one of {MESHES}, got {mesh!r}")
    skel = motion.skeleton
    place = _placement(motion, up, metres_per_unit)
    j, e = skel.num_joints, len(skel.end_parents)
    rest = skel.rest_world()
    bin_ = _Binary()

    # nodes: joints, then End Sites, each in its bone's frame (B_j) measured from its parent's (B_p)
    rest_points = place.points(rest.points())
    bones = _bone_turns(skel, rest_points)  # (J, 4), w first
    above = _parent_turns(skel, bones)
    offsets = quat_rotate(quat_inv(above), place.points(skel.offsets))
    turns = quat_mul(quat_inv(above), bones)
    nodes: list[dict] = []
    for k in range(j):
        node: dict = {"name": skel.names[k], "translation": [float(v) for v in offsets[k]]}
        if not np.allclose(turns[k], (1.0, 0.0, 0.0, 0.0), rtol=0.0, atol=1e-15):
            node["rotation"] = [float(v) for v in np.roll(turns[k], -1)]
        kids = [int(c) for c in skel.child_lists[k]] + [j + int(s) for s in np.flatnonzero(skel.end_parents == k)]
        if kids:
            node["children"] = kids
        node["extras"] = {"channels": list(skel.channels[k])}
        nodes.append(node)
    tips = quat_rotate(quat_inv(bones[skel.end_parents]), place.points(skel.end_offsets))
    for name, tip in zip(_end_names(motion), tips):
        nodes.append({"name": name, "translation": [float(v) for v in tip], "extras": {"end_site": True}})
    roots = [int(r) for r in skel.roots]
    if len(roots) > 1:  # a skin's joints need one common root
        nodes.append({"name": "Skeleton", "children": roots})
        roots = [len(nodes) - 1]

    # the skin: inverse bind matrices of the rest pose, [B^T | -B^T p] for a joint or End Site at p
    frame = matrix_from_quat(np.concatenate([bones, bones[skel.end_parents]]))
    inverse = np.zeros((j + e, 4, 4))
    inverse[:, :3, :3] = frame.transpose(0, 2, 1)
    inverse[:, :3, 3] = -np.einsum("nij,nj->ni", inverse[:, :3, :3], rest_points)
    inverse[:, 3, 3] = 1.0
    ibm = inverse.transpose(0, 2, 1).astype(np.float32)  # column-major
    skin = {"joints": list(range(j + e)), "inverseBindMatrices": bin_.array(ibm.reshape(-1, 16), "MAT4")}
    skin["skeleton"] = roots[0]  # the joints' common root

    doc: dict = {
        "asset": {"version": "2.0", "generator": "kinema"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "skins": [skin],
    }
    if mesh == "capsules":
        figure = _capsules(motion, place, rest_points)
        if figure is not None:
            positions, normals, joints, weights, indices = figure
            attributes = {
                "POSITION": bin_.array(positions, "VEC3", _ARRAY_BUFFER, bounds=True),
                "NORMAL": bin_.array(normals, "VEC3", _ARRAY_BUFFER),
                "JOINTS_0": bin_.array(joints, "VEC4", _ARRAY_BUFFER),
                "WEIGHTS_0": bin_.array(weights, "VEC4", _ARRAY_BUFFER),
            }
            primitive = {
                "attributes": attributes,
                "indices": bin_.array(indices.reshape(-1, 1), "SCALAR", _ELEMENT_ARRAY_BUFFER),
                "material": 0,
            }
            doc["meshes"] = [{"name": "figure", "primitives": [primitive]}]
            doc["materials"] = [
                {
                    "name": "figure",
                    "pbrMetallicRoughness": {"baseColorFactor": _COLOUR, "metallicFactor": 0.0, "roughnessFactor": 0.6},
                }
            ]
            nodes.append({"name": "figure", "mesh": 0, "skin": 0})  # a root: parents' transforms do not skin
            doc["scenes"][0]["nodes"].append(len(nodes) - 1)
    if motion.num_frames:
        doc["animations"] = [_animation(motion, place, bones, bin_)]
    doc["buffers"] = [{"byteLength": bin_.length}]
    doc["bufferViews"] = bin_.views
    doc["accessors"] = bin_.accessors
    return doc, bin_.data()


def _bone_turns(skel: Skeleton, rest_points: np.ndarray) -> np.ndarray:
    """Each joint's rest orientation ``(J, 4)`` (w first), glTF space: the shortest turn of +Y onto the
    direction from the joint to the mean of its children and End Sites; a joint without one (a leaf,
    children all at its place) keeps its parent's, a root the identity."""
    n = skel.num_joints
    owner = np.concatenate([skel.parents[skel.parents >= 0], skel.end_parents])
    tips = np.concatenate([np.flatnonzero(skel.parents >= 0), n + np.arange(len(skel.end_parents))])
    sums, counts = np.zeros((n, 3)), np.zeros(n)
    np.add.at(sums, owner, rest_points[tips])
    np.add.at(counts, owner, 1.0)
    d = sums / np.maximum(counts, 1.0)[:, None] - rest_points[:n]
    length = np.linalg.norm(d, axis=1)
    known = length > 1e-6 * (float(np.ptp(rest_points, axis=0).max()) or 1.0)
    d /= np.where(known, length, 1.0)[:, None]
    q = np.stack([1.0 + d[:, 1], d[:, 2], np.zeros(n), -d[:, 0]], axis=-1)  # (1 + y.d, y x d), halved by normalizing
    q[known & (d[:, 1] < -1.0 + 1e-12)] = (0.0, 1.0, 0.0, 0.0)  # straight down: a half turn about X
    q = quat_normalize(q)
    for k in np.flatnonzero(~known):  # parents come first: a joint inherits a direction already settled
        p = skel.parents[k]
        q[k] = q[p] if p >= 0 else (1.0, 0.0, 0.0, 0.0)
    return q


def _parent_turns(skel: Skeleton, bones: np.ndarray) -> np.ndarray:
    """Each joint's parent's rest orientation ``(J, 4)`` (the identity for a root)."""
    return np.where((skel.parents >= 0)[:, None], bones[np.maximum(skel.parents, 0)], (1.0, 0.0, 0.0, 0.0))


def _animation(motion: Motion, place: _Placement, bones: np.ndarray, bin_: _Binary) -> dict:
    """Rotation channels for every joint, translation channels for roots and joints with position channels."""
    skel = motion.skeleton
    frames = motion.num_frames
    times = motion.times.astype(np.float32)
    time_acc = bin_.array(times.reshape(-1, 1), "SCALAR", bounds=True)
    above = quat_inv(_parent_turns(skel, bones))
    # B_p^T (C R C^T) B_j as one linear map of R's quaternion per joint (quaternion products by constants
    # are 4x4 matrices), its rows in glTF's order (x, y, z, w): one batched product over all frames
    basis = np.eye(4)
    axes = np.zeros((4, 4))
    axes[0, 0], axes[1:, 1:] = 1.0, place.turn
    maps = quat_mul(above[:, None], basis).transpose(0, 2, 1) @ quat_mul(basis, bones[:, None]).transpose(0, 2, 1)
    maps = np.roll(maps @ axes, -1, axis=1)  # (J, 4, 4)
    quats = np.einsum("fjb,jab->jfa", motion.local_quaternions(), maps, optimize=True)  # (J, F, 4)
    quats /= np.linalg.norm(quats, axis=-1, keepdims=True)
    rot_view = bin_.view(quats.astype(np.float32))  # one joint's keys after another
    moving = sorted(set(skel.roots.tolist()) | set(skel.position_channels[0].tolist()))
    samplers, channels = [], []
    for k in range(skel.num_joints):
        out = bin_.accessor(rot_view, _FLOAT, frames, "VEC4", offset=k * frames * 16)
        samplers.append({"input": time_acc, "output": out, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": k, "path": "rotation"}})
    if moving:
        trans = quat_rotate(above[moving], place.points(motion.local_translations()[:, moving]))  # (F, M, 3)
        trans_view = bin_.view(trans.transpose(1, 0, 2).astype(np.float32))
        for m, k in enumerate(moving):
            out = bin_.accessor(trans_view, _FLOAT, frames, "VEC3", offset=m * frames * 12)
            samplers.append({"input": time_acc, "output": out, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": k, "path": "translation"}})
    return {"name": "motion", "samplers": samplers, "channels": channels, "extras": {"frame_time": motion.frame_time}}


def _capsule_template() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One capsule's vertices as ``end`` (0 base, 1 tip), ``axial`` and ``radial`` (sin and cos of the
    latitude) and ``angle`` around the axis, with its triangles ``(T, 3)``: a pole, rings, a pole."""
    lat = np.concatenate(
        [np.linspace(-np.pi / 2, 0, _CAP_RINGS + 1)[1:], np.linspace(0, np.pi / 2, _CAP_RINGS + 1)[:-1]]
    )
    rings = len(lat)
    theta = np.arange(_SEGMENTS) * (2 * np.pi / _SEGMENTS)
    end = np.concatenate([[0.0], np.repeat((np.arange(rings) >= _CAP_RINGS).astype(float), _SEGMENTS), [1.0]])
    axial = np.concatenate([[-1.0], np.repeat(np.sin(lat), _SEGMENTS), [1.0]])
    radial = np.concatenate([[0.0], np.repeat(np.cos(lat), _SEGMENTS), [0.0]])
    angle = np.concatenate([[0.0], np.tile(theta, rings), [0.0]])
    s = np.arange(_SEGMENTS)
    nxt = (s + 1) % _SEGMENTS
    ring = 1 + np.arange(rings)[:, None] * _SEGMENTS  # first vertex of each ring
    top = 1 + rings * _SEGMENTS
    bottom_fan = np.stack([np.zeros(_SEGMENTS, int), 1 + nxt, 1 + s], axis=1)
    top_fan = np.stack([np.full(_SEGMENTS, top), ring[-1] + s, ring[-1] + nxt], axis=1)
    a, b = ring[:-1] + s, ring[:-1] + nxt  # (rings - 1, S): a quad a, b, b', a' between neighbouring rings
    quads = np.stack([a, b, b + _SEGMENTS, a, b + _SEGMENTS, a + _SEGMENTS], axis=-1).reshape(-1, 3)
    return end, axial, radial, angle, np.concatenate([bottom_fan, quads, top_fan])


def _smooth(x: np.ndarray) -> np.ndarray:
    """Smoothstep from 0 at ``x <= 0`` to 1 at ``x >= 1``."""
    t = np.clip(x, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _capsules(
    motion: Motion, place: _Placement, rest_points: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The skinned capsule figure in the rest pose (glTF space): positions, normals, joints, weights, indices."""
    skel = motion.skeleton
    n = skel.num_joints
    child = np.flatnonzero(skel.parents >= 0)
    base = np.concatenate([skel.parents[child], skel.end_parents])  # each bone turns with this joint
    tip = np.concatenate([child, n + np.arange(len(skel.end_parents))])  # a joint, or an End Site (>= n)
    start, stop = rest_points[base], rest_points[tip]
    length = np.linalg.norm(stop - start, axis=1)
    height = max(place.height, 1e-9)
    keep = length > 1e-4 * height
    link = (skel.parents[base] < 0) & (length > _LINK_REACH * height)  # a root on the ground far from the hips
    keep &= ~link | (len(base) == 1)
    if not keep.any():
        return None
    linked = np.zeros(n, bool)  # joints hung from their parent by a link: no blending into it
    linked[tip[link & (tip < n)]] = True
    base, tip, start, length = base[keep], tip[keep], start[keep], length[keep]
    direction = (stop[keep] - start) / length[:, None]
    # two axes across each bone: from the coordinate axis least along it
    other = np.eye(3)[np.argmin(np.abs(direction), axis=1)]
    across = np.cross(direction, other)
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    across2 = np.cross(direction, across)
    radius = np.minimum(CAPSULE_RADIUS * height, _RADIUS_PER_LENGTH * length)

    end, axial, radial, angle, triangles = _capsule_template()
    around = np.cos(angle)[None, :, None] * across[:, None] + np.sin(angle)[None, :, None] * across2[:, None]
    along = end[None] * length[:, None] + axial[None] * radius[:, None]  # (B, V): distance from the base joint
    out = (radial[None] * radius[:, None])[..., None]  # (B, V, 1): distance from the axis
    positions = start[:, None] + direction[:, None] * along[..., None] + around * out
    normals = direction[:, None] * axial[None, :, None] + around * radial[None, :, None]

    # weights: the base joint, blending into the bone above near the base and the tip joint near the tip
    blend = np.minimum(1.5 * radius, 0.5 * length)[:, None]
    above = np.where(linked[base], -1, skel.parents[base])
    below = np.where(tip < n, tip, -1)
    w_above = np.where((above >= 0)[:, None], _smooth(0.5 - along / (2 * blend)), 0.0)
    w_below = np.where((below >= 0)[:, None], _smooth(0.5 + (along - length[:, None]) / (2 * blend)), 0.0)
    w_above = np.round(w_above / _WEIGHT_STEP) * _WEIGHT_STEP
    w_below = np.round(w_below / _WEIGHT_STEP) * _WEIGHT_STEP
    weights = np.stack([1.0 - w_above - w_below, w_above, w_below, np.zeros_like(w_above)], axis=-1)
    shape = w_above.shape
    joints = np.stack(
        [
            np.broadcast_to(base[:, None], shape),
            np.where(w_above > 0, above[:, None], 0),
            np.where(w_below > 0, below[:, None], 0),
            np.zeros(shape, np.int64),
        ],
        axis=-1,
    )
    vertices = len(end)
    indices = (triangles[None] + vertices * np.arange(len(base))[:, None, None]).reshape(-1)
    count = len(base) * vertices
    index_type = np.uint16 if count < 0xFFFF else np.uint32  # 65535 is the primitive restart value
    joint_type = np.uint8 if n + len(skel.end_parents) <= 256 else np.uint16
    normals = normals.reshape(-1, 3).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return (
        positions.reshape(-1, 3).astype(np.float32),
        normals,
        joints.reshape(-1, 4).astype(joint_type),
        weights.reshape(-1, 4).astype(np.float32),
        indices.astype(index_type),
    )


def _json_bytes(doc: dict) -> bytes:
    return json.dumps(doc, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")


def glb_bytes(
    motion: Motion, *, mesh: str = "capsules", up: UpAxis | str | None = None, metres_per_unit: float | None = None
) -> bytes:
    """The motion as a binary glTF (GLB) file's bytes: the armature, its animation and (``mesh="capsules"``)
    the skinned capsule figure, in metres with +Y up (see the module's description)."""
    doc, data = _document(motion, mesh, up, metres_per_unit)
    text = _json_bytes(doc)
    text += b" " * (-len(text) % 4)
    data += b"\0" * (-len(data) % 4)
    total = 12 + 8 + len(text) + 8 + len(data)
    return b"".join(
        [
            struct.pack("<III", _GLB_MAGIC, 2, total),
            struct.pack("<II", len(text), _JSON_CHUNK),
            text,
            struct.pack("<II", len(data), _BIN_CHUNK),
            data,
        ]
    )


def write_gltf(
    motion: Motion,
    path: PathLike,
    *,
    mesh: str = "capsules",
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
    buffer: str = "embed",
) -> None:
    """Write the motion as glTF 2.0: ``.glb`` (binary) or ``.gltf`` (JSON).

    A ``.gltf`` file holds its buffer as a base64 data URI (``buffer="embed"``, the default: one
    self-contained file, as ``.glb`` is) or in ``NAME.bin`` beside it (``buffer="file"``).
    ``mesh``, ``up`` and ``metres_per_unit`` are :func:`glb_bytes`'. Files are written whole or
    not at all.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".glb", ".gltf"):
        raise FormatError(f"{path}: expected a glTF file name ending in .glb or .gltf")
    if buffer not in BUFFERS:
        raise ValueError(f"buffer must be one of {BUFFERS}, got {buffer!r}")
    if ext == ".glb":
        data = glb_bytes(motion, mesh=mesh, up=up, metres_per_unit=metres_per_unit)
        with output_path(path) as tmp, open(tmp, "wb") as f:
            f.write(data)
        return
    doc, data = _document(motion, mesh, up, metres_per_unit)
    if buffer == "embed":
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
        with output_path(path) as tmp, open(tmp, "wb") as f:
            f.write(_json_bytes(doc))
        return
    bin_path = os.path.splitext(path)[0] + ".bin"
    doc["buffers"][0]["uri"] = _uri_escape(os.path.basename(bin_path))
    with output_path(bin_path) as tmp_bin, output_path(path) as tmp:
        with open(tmp_bin, "wb") as f:
            f.write(data)
        with open(tmp, "wb") as f:
            f.write(_json_bytes(doc))


def _uri_escape(name: str) -> str:
    """A file name as a relative URI reference (RFC 3986: spaces, ``%``, ``#``... escaped)."""
    from urllib.parse import quote

    return quote(name)


# -- reading -------------------------------------------------------------------------------------------------------

_COMPONENTS: dict[int, type] = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_NORMALIZED: dict[type, float] = {np.int8: 127.0, np.uint8: 255.0, np.int16: 32767.0, np.uint16: 65535.0}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
_ROTATION_ORDER = ("Zrotation", "Xrotation", "Yrotation")  # for joints whose file gives no channel layout
_POSITIONS = ("Xposition", "Yposition", "Zposition")
_CHANNEL_NAMES = _POSITIONS + ("Xrotation", "Yrotation", "Zrotation")


class _Reader:
    """A parsed glTF file: its JSON, its buffers (read when first used), and checks that fail in one line."""

    def __init__(self, path: str) -> None:
        self.path = path
        with open(path, "rb") as f:
            data = f.read()
        self.glb_bin: bytes | None = None
        self.doc = self._parse(data)
        self.buffers: dict[int, bytes] = {}

    def fail(self, message: str) -> FormatError:
        return FormatError(f"{self.path}: {message}")

    def _parse(self, data: bytes) -> dict:
        text = data
        if data[:4] == b"glTF":
            if len(data) < 12:
                raise self.fail("truncated GLB: expected a 12-byte header")
            _, version, length = struct.unpack_from("<III", data)
            if version != 2:
                raise self.fail(f"expected GLB version 2, got {version}")
            if length > len(data):
                raise self.fail(f"truncated GLB: its header says {length} bytes, the file has {len(data)}")
            at, chunks = 12, []
            while at + 8 <= length:
                size, kind = struct.unpack_from("<II", data, at)
                if at + 8 + size > length:
                    raise self.fail(f"truncated GLB: a chunk of {size} bytes at byte {at} runs past the end")
                chunks.append((kind, data[at + 8 : at + 8 + size]))
                at += 8 + size + (-size % 4 if at + 8 + size < length else 0)
            if not chunks or chunks[0][0] != _JSON_CHUNK:
                raise self.fail("damaged GLB: expected its first chunk to be JSON")
            text = chunks[0][1]
            if len(chunks) > 1 and chunks[1][0] == _BIN_CHUNK:
                self.glb_bin = chunks[1][1]
        try:
            doc = json.loads(text.decode("utf-8-sig"))
        except UnicodeDecodeError:
            raise self.fail("expected glTF: a GLB file or UTF-8 JSON") from None
        except json.JSONDecodeError as exc:
            raise self.fail(f"expected glTF JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
        if not isinstance(doc, dict) or not isinstance(doc.get("asset"), dict):
            raise self.fail("expected glTF JSON: an object with an 'asset'")
        version = doc["asset"].get("version")
        if not isinstance(version, str) or not version.startswith("2."):
            raise self.fail(f"expected glTF 2.0, got asset.version {version!r}")
        required = doc.get("extensionsRequired", [])
        for ext in ("EXT_meshopt_compression", "KHR_meshopt_compression"):
            if isinstance(required, list) and ext in required:
                raise self.fail(f"compressed buffers ({ext}) are not supported")
        return doc

    # -- checked access to the JSON ------------------------------------------------------------------------------
    def items(self, key: str) -> list:
        value = self.doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(f"expected '{key}' to be a list of objects")
        return value

    def index(self, obj: dict, key: str, count: int, where: str, required: bool = True) -> int | None:
        value = obj.get(key)
        if value is None and not required:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < count:
            raise self.fail(f"{where}: expected '{key}' to be an index below {count}, got {value!r}")
        return value

    def natural(self, obj: dict, key: str, where: str, default: int | None = None) -> int:
        value = obj.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise self.fail(f"{where}: expected '{key}' to be a whole number, got {value!r}")
        return value

    def numbers(self, obj: dict, key: str, n: int, where: str) -> np.ndarray | None:
        value = obj.get(key)
        if value is None:
            return None
        ok = isinstance(value, list) and len(value) == n
        ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        array = np.array(value, dtype=np.float64) if ok else np.zeros(0)
        if not ok or not np.all(np.isfinite(array)):
            raise self.fail(f"{where}: expected '{key}' to be {n} finite numbers")
        return array

    # -- binary data -----------------------------------------------------------------------------------------------
    def buffer(self, i: int) -> bytes:
        if i in self.buffers:
            return self.buffers[i]
        buffers = self.items("buffers")
        where = f"buffers[{i}]"
        buf = buffers[i]
        length = self.natural(buf, "byteLength", where)
        uri = buf.get("uri")
        if uri is None:
            if i != 0 or self.glb_bin is None:
                raise self.fail(f"{where}: expected a 'uri' (no GLB binary chunk holds it)")
            data = self.glb_bin
        elif not isinstance(uri, str):
            raise self.fail(f"{where}: expected 'uri' to be a string")
        elif uri.startswith("data:"):
            head, _, body = uri.partition(",")
            if not head.endswith(";base64"):
                raise self.fail(f"{where}: expected a base64 data URI")
            try:
                data = base64.b64decode(body, validate=True)
            except ValueError:
                raise self.fail(f"{where}: damaged base64 data URI") from None
        else:
            from urllib.parse import unquote

            file = os.path.join(os.path.dirname(self.path), unquote(uri))
            try:
                with open(file, "rb") as f:
                    data = f.read()
            except OSError as exc:
                raise self.fail(f"{where}: cannot read {file}: {exc.strerror or exc}") from None
        if len(data) < length:
            raise self.fail(f"{where}: expected {length} bytes, found {len(data)}")
        self.buffers[i] = data
        return data

    def _view(self, i: int, where: str) -> tuple[bytes, int, int, int | None]:
        """Buffer view ``i``: its buffer's bytes, byte offset, byte length and stride."""
        views = self.items("bufferViews")
        view = views[i]
        vwhere = f"bufferViews[{i}]"
        buf = self.index(view, "buffer", len(self.items("buffers")), vwhere)
        assert buf is not None
        offset = self.natural(view, "byteOffset", vwhere, 0)
        length = self.natural(view, "byteLength", vwhere)
        stride = view.get("byteStride")
        if stride is not None:
            stride = self.natural(view, "byteStride", vwhere)
        data = self.buffer(buf)
        if offset + length > len(data):
            raise self.fail(f"{vwhere}: expected its {length} bytes at {offset} within the buffer's {len(data)}")
        return data, offset, length, stride

    def _elements(self, view_index: int, offset: int, dtype: type, count: int, width: int, where: str) -> np.ndarray:
        data, start, length, stride = self._view(view_index, where)
        size = np.dtype(dtype).itemsize
        step = stride or size * width
        if count and offset + step * (count - 1) + size * width > length:
            raise self.fail(f"{where}: expected {count} elements within its buffer view's {length} bytes")
        return np.ndarray((count, width), dtype, buffer=data, offset=start + offset, strides=(step, size)).copy()

    def accessor(self, i: int, where: str) -> np.ndarray:
        """Accessor ``i`` as float64 ``(count, width)`` (normalized integers as the floats they stand for)."""
        accessors = self.items("accessors")
        acc = accessors[i]
        where = f"accessors[{i}] ({where})"
        component = acc.get("componentType")
        kind = acc.get("type")
        if component not in _COMPONENTS or kind not in _WIDTHS:
            raise self.fail(f"{where}: expected a known componentType and type, got {component!r}, {kind!r}")
        dtype, width = _COMPONENTS[component], _WIDTHS[kind]
        count = self.natural(acc, "count", where)
        view = self.index(acc, "bufferView", len(self.items("bufferViews")), where, required=False)
        offset = self.natural(acc, "byteOffset", where, 0)
        values: np.ndarray
        if view is None:
            if count * width > 1 << 28:
                raise self.fail(f"{where}: expected a buffer view for its {count} elements")
            values = np.zeros((count, width), dtype)
        else:
            values = self._elements(view, offset, dtype, count, width, where)
        sparse = acc.get("sparse")
        if isinstance(sparse, dict):
            n = self.natural(sparse, "count", where)
            idx, val = sparse.get("indices"), sparse.get("values")
            if not isinstance(idx, dict) or not isinstance(val, dict) or idx.get("componentType") not in _COMPONENTS:
                raise self.fail(f"{where}: damaged sparse accessor")
            views = len(self.items("bufferViews"))
            rows = self._elements(
                self.index(idx, "bufferView", views, where) or 0,
                self.natural(idx, "byteOffset", where, 0),
                _COMPONENTS[idx["componentType"]],
                n,
                1,
                where,
            )[:, 0].astype(np.int64)
            new = self._elements(
                self.index(val, "bufferView", views, where) or 0,
                self.natural(val, "byteOffset", where, 0),
                dtype,
                n,
                width,
                where,
            )
            if np.any(rows >= count):
                raise self.fail(f"{where}: sparse indices past the accessor's {count} elements")
            values[rows] = new
        out = values.astype(np.float64)
        if acc.get("normalized") and dtype in _NORMALIZED:
            out = np.maximum(out / _NORMALIZED[dtype], -1.0)
        if not np.all(np.isfinite(out)):
            raise self.fail(f"{where}: expected finite numbers")
        return out


@dataclass
class _Local:
    """A node's local transform over the frames: translation (F, 3), rotation (F, 3, 3), uniform scale (F,)."""

    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray


def _node_rest(reader: _Reader, node: dict, where: str) -> tuple[np.ndarray, np.ndarray, float]:
    """A node's default translation, rotation (a matrix) and uniform scale."""
    matrix = reader.numbers(node, "matrix", 16, where)
    if matrix is not None:
        m = matrix.reshape(4, 4).T  # column-major
        linear = m[:3, :3]
        scales = np.linalg.norm(linear, axis=0)
        if np.any(scales < 1e-12) or np.linalg.det(linear) < 0:
            raise reader.fail(f"{where}: expected a matrix that turns and scales, not one that flattens or mirrors")
        u, _, vt = np.linalg.svd(linear / scales)
        return m[:3, 3].copy(), u @ vt, float(np.mean(scales))
    t = reader.numbers(node, "translation", 3, where)
    q = reader.numbers(node, "rotation", 4, where)
    s = reader.numbers(node, "scale", 3, where)
    rotation = np.eye(3) if q is None else matrix_from_quat(np.roll(q, 1))
    return (np.zeros(3) if t is None else t), rotation, (1.0 if s is None else float(np.mean(s)))


def _sample(
    keys: np.ndarray, values: np.ndarray, interpolation: str, times: np.ndarray, tol: float, rotation: bool
) -> np.ndarray:
    """A sampler's values ``(len(times), k)`` at ``times``: held before its first key and after its last."""
    n = len(keys)
    if interpolation == "CUBICSPLINE":
        values = values.reshape(n, 3, -1)
        in_tangent, points, out_tangent = values[:, 0], values[:, 1], values[:, 2]
    else:
        points = values
    i = np.clip(np.searchsorted(keys, times + tol, side="right") - 1, 0, n - 1)
    on_key = np.abs(times - keys[i]) <= tol
    if n == 1 or interpolation == "STEP" or on_key.all():  # (every frame on a key: the keys as they are)
        out = points[i]
    else:
        i = np.minimum(i, n - 2)
        gap = keys[i + 1] - keys[i]
        u = np.clip((times - keys[i]) / np.where(gap > 0, gap, 1.0), 0.0, 1.0)
        u[np.abs(times - keys[i]) <= tol] = 0.0  # on a key: its value as it is
        u[np.abs(times - keys[i + 1]) <= tol] = 1.0
        if interpolation == "CUBICSPLINE":
            u2, u3 = u * u, u * u * u
            d = gap[:, None]
            out = (
                (2 * u3 - 3 * u2 + 1)[:, None] * points[i]
                + ((u3 - 2 * u2 + u)[:, None] * d) * out_tangent[i]
                + (-2 * u3 + 3 * u2)[:, None] * points[i + 1]
                + ((u3 - u2)[:, None] * d) * in_tangent[i + 1]
            )
        elif rotation:
            out = slerp(points[i], points[i + 1], u)
        else:
            out = (1 - u)[:, None] * points[i] + u[:, None] * points[i + 1]
    return quat_normalize(out) if rotation else out


def _frame_times(reader: _Reader, keys: list[np.ndarray], extras: object) -> tuple[np.ndarray, float, float]:
    """Uniform frame times covering every channel's keys, the frame time, and how near a key must be to a
    frame to be on it (a ten-thousandth of a frame, or float32's precision of the time, if more).

    The frame time is the one the file's extras give (kinema's) when the keys fit it; else the interval
    the keys lie at whole multiples of (:func:`_key_interval`: keys at multiples of 0.0083333 s stay on
    their frames), a whole frame rate when that fits them too."""
    start = min(float(k[0]) for k in keys)
    end = max(float(k[-1]) for k in keys)
    span = end - start
    slack = 4 * float(np.finfo(np.float32).eps) * max(abs(start), abs(end))
    every = np.unique(np.concatenate(keys))
    gaps = np.diff(every)
    gaps = gaps[gaps > max(slack, 1e-9)]
    given = extras.get("frame_time") if isinstance(extras, dict) else None
    dt = 0.0
    if isinstance(given, (int, float)) and not isinstance(given, bool) and np.isfinite(given) and given > 0:
        if abs(round(span / given) * given - span) <= max(1e-4 * given, slack):
            dt = float(given)
    if not dt and len(gaps):
        dt = _key_interval(every - start, float(np.median(gaps[:64])))
        intervals = round(span / dt)
        whole = round(1 / dt)
        if whole and abs(intervals / whole - span) <= max(1e-4 * dt, slack):
            dt = 1 / whole
    if not dt:
        return np.array([start]), 1 / 30, slack
    frames = int(round(span / dt)) + 1
    if frames > 10_000_000:
        raise reader.fail(f"expected at most 10 million frames at {1 / dt:g} fps, got {frames}")
    return start + np.arange(frames) * dt, dt, max(1e-4 * dt, slack)


def _key_interval(offsets: np.ndarray, guess: float) -> float:
    """The interval ``dt`` that puts key times (``offsets`` from the first, increasing) nearest whole
    multiples of it, by least squares on a span four times longer at each step: float32 times far from
    zero are too coarse for their own gaps to tell it (at 500 s they are 6e-5 s apart)."""
    dt, upto = guess, min(len(offsets), 64)
    while True:
        part = offsets[:upto]
        k = np.round(part / dt)
        if k @ k > 0:
            dt = float(k @ part / (k @ k))
        if upto == len(offsets):
            return dt
        upto = min(len(offsets), 4 * upto)


def read_gltf(path: PathLike, animation: int = 0) -> Motion:
    """The motion of a glTF 2.0 file (``.glb`` or ``.gltf``): its skeleton and animation number ``animation``.

    - **Skeleton:** the joints of the skin the animation moves (without a skin, the nodes it moves),
      in the node hierarchy's order, named after their nodes. A leaf joint no channel moves (and any
      node kinema marked so) is an End Site. Nodes between joints, and above the roots, are folded into
      the joints below them (an armature object's turn and scale). Offsets are the rest translations,
      expressed so that the rest pose has no rotation, as BVH's has: the file's rest pose becomes
      kinema's, and the frames' world positions are the file's.
    - **Motion:** every channel sampled at uniform frame times (see the frame rate below) by its own
      interpolation (LINEAR slerps rotations, STEP holds, CUBICSPLINE is Hermite's). Scale is taken as
      uniform (the mean of its three factors) and scales the translations below it.
    - **Channels:** kinema's own layout when the file has it (node extras; position channels added to
      a joint whose translation moves without them), else three position channels on roots and on
      joints whose translation moves, and ``Zrotation Xrotation Yrotation``.
    - **Frame rate:** kinema's frame time when the file records it, else the median interval between
      keys fitted to their span (a whole rate when that fits too). A file without animations is its
      rest pose, one frame.

    Lengths are the file's (glTF's are metres, +Y up). A file that cannot be read raises a one-line
    :class:`~kinema.errors.FormatError` naming it.
    """
    reader = _Reader(os.fspath(path))
    nodes = reader.items("nodes")
    tree = _forest(reader, nodes)
    channels, extras = _channels(reader, animation, len(nodes))
    joints, ends = _joint_nodes(reader, nodes, tree, channels)
    if channels:
        times, frame_time, tol = _frame_times(reader, [keys for keys, _, _ in channels.values()], extras)
    else:
        times, frame_time, tol = np.zeros(1), 1 / 30, 0.0
    rest, posed = _node_poses(reader, nodes, tree.parent, joints + ends, channels, times, tol)
    rig = _Rig(tree.parent, joints, rest, posed, len(times))
    end_parents, end_offsets, end_names = [], [], []
    for i in ends:
        local, above = rig.folded(i, rest)
        q_p, s_p = rig.world_rest[above]
        end_parents.append(rig.slot[above])
        end_offsets.append(s_p * (q_p @ local.translation[0]))
        name = _node_name(nodes, i)
        end_names.append("" if name == f"{_node_name(nodes, above)}_End" else name)
    skeleton = Skeleton(
        tuple(_unique([_node_name(nodes, i) for i in joints])),
        rig.parents,
        rig.offsets,
        _layouts(nodes, joints, rig),
        end_parents=np.array(end_parents, np.int64),
        end_offsets=np.array(end_offsets).reshape(-1, 3),
        end_names=tuple(end_names),
    )
    return Motion.from_local(skeleton, rig.rotations, rig.translations, frame_time)


@dataclass(frozen=True)
class _Forest:
    """The node hierarchy: each node's parent (-1 for a root), children, and every node depth first."""

    parent: np.ndarray
    kids: list[list[int]]
    order: list[int]


def _forest(reader: _Reader, nodes: list[dict]) -> _Forest:
    n = len(nodes)
    parent = np.full(n, -1, np.int64)
    kids: list[list[int]] = [[] for _ in range(n)]
    for i, node in enumerate(nodes):
        children = node.get("children", [])
        if not isinstance(children, list):
            raise reader.fail(f"nodes[{i}]: expected 'children' to be a list")
        for k in range(len(children)):
            c = reader.index({"c": children[k]}, "c", n, f"nodes[{i}].children[{k}]")
            assert c is not None
            if parent[c] >= 0 or c == i:
                raise reader.fail(f"nodes[{c}]: expected one parent, found it a child of nodes[{parent[c]}] and [{i}]")
            parent[c] = i
            kids[i].append(c)
    order: list[int] = []  # depth first, children in file order
    stack = [i for i in range(n - 1, -1, -1) if parent[i] < 0]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(kids[i]))
    if len(order) != n:
        raise reader.fail("expected a node hierarchy without cycles")
    return _Forest(parent, kids, order)


_Channels = dict[tuple[int, str], tuple[np.ndarray, np.ndarray, str]]


def _channels(reader: _Reader, animation: int, n_nodes: int) -> tuple[_Channels, object]:
    """Animation ``animation``'s channels by (node, path): key times, values (rotations w first), interpolation;
    and the animation's extras."""
    animations = reader.items("animations")
    if isinstance(animation, bool) or not isinstance(animation, int) or not (0 <= animation < max(len(animations), 1)):
        raise reader.fail(f"no animation {animation!r} (the file has {len(animations)})")
    channels: _Channels = {}
    if not animations:
        return channels, None
    anim = animations[animation]
    where = f"animations[{animation}]"
    samplers, chans = anim.get("samplers", []), anim.get("channels", [])
    if not isinstance(samplers, list) or not isinstance(chans, list):
        raise reader.fail(f"{where}: expected lists of samplers and channels")
    n_acc = len(reader.items("accessors"))
    for c, chan in enumerate(chans):
        cwhere = f"{where}.channels[{c}]"
        target = chan.get("target") if isinstance(chan, dict) else None
        if not isinstance(target, dict):
            raise reader.fail(f"{cwhere}: expected a target")
        kind = target.get("path")
        if kind not in ("translation", "rotation", "scale") or target.get("node") is None:
            continue  # morph weights, animation pointers: nothing of a skeleton's
        node = reader.index(target, "node", n_nodes, cwhere)
        s = reader.index(chan, "sampler", len(samplers), cwhere)
        assert node is not None and s is not None
        sampler = samplers[s]
        swhere = f"{where}.samplers[{s}]"
        if not isinstance(sampler, dict):
            raise reader.fail(f"{swhere}: expected an object")
        interpolation = sampler.get("interpolation", "LINEAR")
        if interpolation not in _INTERPOLATIONS:
            raise reader.fail(f"{swhere}: expected interpolation LINEAR, STEP or CUBICSPLINE, got {interpolation!r}")
        keys = reader.accessor(reader.index(sampler, "input", n_acc, swhere) or 0, f"{swhere} input")
        values = reader.accessor(reader.index(sampler, "output", n_acc, swhere) or 0, f"{swhere} output")
        width = 4 if kind == "rotation" else 3
        per_key = 3 if interpolation == "CUBICSPLINE" else 1
        if keys.shape[1] != 1 or not len(keys) or values.shape != (per_key * len(keys), width):
            raise reader.fail(
                f"{swhere}: expected {per_key} {kind} value(s) of {width} numbers for each of its "
                f"{len(keys)} times, got {values.shape[0]} of {values.shape[1]}"
            )
        keys = keys[:, 0]
        if np.any(np.diff(keys) < 0):
            raise reader.fail(f"{swhere}: expected increasing times")
        if kind == "rotation":
            values = np.roll(values, 1, axis=1)  # (x, y, z, w) to kinema's (w, x, y, z)
        channels[(node, kind)] = (keys, values, interpolation)
    return channels, anim.get("extras")


def _joint_nodes(reader: _Reader, nodes: list[dict], tree: _Forest, channels: _Channels) -> tuple[list[int], list[int]]:
    """The joints' and the End Sites' nodes, depth first: the skin's the animation moves most, else the nodes it
    moves and those between them; End Sites are those of them that are leaves no channel moves (or kinema
    marked), and without a skin the bare leaves below the joints."""
    moved = {node for node, _ in channels}
    joint_set: set[int] = set()
    skins = reader.items("skins")
    best = -1
    for s, skin in enumerate(skins):
        listed = skin.get("joints", [])
        if not isinstance(listed, list) or not listed:
            raise reader.fail(f"skins[{s}]: expected a list of joints")
        these = {reader.index({"j": j}, "j", len(nodes), f"skins[{s}].joints") for j in listed}
        if len(these & moved) > best:
            best, joint_set = len(these & moved), {j for j in these if j is not None}
    if not skins:  # the nodes moved, those between them, and the bare leaves below them (End Sites)
        joint_set = set(moved)
        for i in moved:
            path, j = [], int(tree.parent[i])
            while j >= 0 and j not in moved:
                path.append(j)
                j = int(tree.parent[j])
            if j >= 0:
                joint_set.update(path)
        joint_set.update(
            c for i in list(joint_set) for c in tree.kids[i] if not tree.kids[c] and "mesh" not in nodes[c]
        )
    if not joint_set:
        raise reader.fail("expected a skeleton: a skin, or an animation of nodes")

    def is_end(i: int) -> bool:
        has_joint_child = any(c in joint_set for c in tree.kids[i])
        marked = isinstance(nodes[i].get("extras"), dict) and nodes[i]["extras"].get("end_site") is True
        unmoved = not any((i, k) in channels for k in ("translation", "rotation", "scale"))
        return not has_joint_child and (marked or unmoved) and _joint_above(i, tree.parent, joint_set) >= 0

    joints = [i for i in tree.order if i in joint_set and not is_end(i)]
    ends = [i for i in tree.order if i in joint_set and is_end(i)]
    if not joints:
        raise reader.fail("expected a skeleton: every joint of the skin is a leaf no channel moves")
    return joints, ends


def _node_poses(
    reader: _Reader,
    nodes: list[dict],
    parent: np.ndarray,
    wanted: list[int],
    channels: _Channels,
    times: np.ndarray,
    tol: float,
) -> tuple[dict[int, _Local], dict[int, _Local]]:
    """The rest pose (one frame) and the posed local transforms (every frame, or the rest where nothing
    moves) of the ``wanted`` nodes and every node above them."""
    needed: set[int] = set()
    for i in wanted:
        while i >= 0 and i not in needed:
            needed.add(i)
            i = int(parent[i])
    rest: dict[int, _Local] = {}
    posed: dict[int, _Local] = {}
    frames = len(times)
    for i in sorted(needed):
        t0, r0, s0 = _node_rest(reader, nodes[i], f"nodes[{i}]")
        rest[i] = posed[i] = _Local(t0[None], r0[None], np.array([s0]))
        if not any((i, k) in channels for k in ("translation", "rotation", "scale")):
            continue
        if "matrix" in nodes[i]:
            raise reader.fail(
                f"nodes[{i}]: expected translation, rotation and scale, not a matrix, on an animated node"
            )
        t, r, s = np.broadcast_to(t0, (frames, 3)), np.broadcast_to(r0, (frames, 3, 3)), np.full(frames, s0)
        if (i, "translation") in channels:
            keys, values, how = channels[(i, "translation")]
            t = _sample(keys, values, how, times, tol, False)
        if (i, "rotation") in channels:
            keys, values, how = channels[(i, "rotation")]
            r = matrix_from_quat(_sample(keys, values, how, times, tol, True))
        if (i, "scale") in channels:
            keys, values, how = channels[(i, "scale")]
            s = _sample(keys, values, how, times, tol, False).mean(axis=1)
        posed[i] = _Local(np.asarray(t), np.asarray(r), s)
    return rest, posed


class _Rig:
    """The joints' transforms in kinema's terms, from the nodes': with ``Q`` the joints' world rest
    rotations, a joint's rotation is ``Q_p r Q_j^T`` and its translation ``S_p Q_p t`` (``S_p`` its
    parent's world scale), so that the rest pose has no rotation and world positions stay the file's."""

    def __init__(
        self, parent: np.ndarray, joints: list[int], rest: dict[int, _Local], posed: dict[int, _Local], frames: int
    ) -> None:
        self.parent, self.joints = parent, set(joints)
        self.slot = {node: k for k, node in enumerate(joints)}
        self.world_rest: dict[int, tuple[np.ndarray, float]] = {}  # rotation and scale
        for i in joints:
            local, above = self.folded(i, rest)
            q_p, s_p = self.world_rest[above] if above >= 0 else (np.eye(3), 1.0)
            self.world_rest[i] = (q_p @ local.rotation[0], s_p * float(local.scale[0]))
        self.rotations = np.empty((frames, len(joints), 3, 3))
        self.translations = np.empty((frames, len(joints), 3))
        self.parents = np.empty(len(joints), np.int64)
        self.offsets = np.empty((len(joints), 3))
        world_scale: dict[int, np.ndarray] = {}
        for k, i in enumerate(joints):
            local, above = self.folded(i, posed)
            rest_local, _ = self.folded(i, rest)
            q_p, s_p_rest = self.world_rest[above] if above >= 0 else (np.eye(3), 1.0)
            scale_p = world_scale[above] if above >= 0 else np.ones(1)
            world_scale[i] = scale_p * local.scale
            self.parents[k] = self.slot[above] if above >= 0 else -1
            self.rotations[:, k] = np.einsum(
                "ab,fbc,dc->fad", q_p, local.rotation, self.world_rest[i][0], optimize=True
            )
            self.translations[:, k] = scale_p[:, None] * (local.translation @ q_p.T)
            self.offsets[k] = s_p_rest * (q_p @ rest_local.translation[0])

    def folded(self, i: int, pose: dict[int, _Local]) -> tuple[_Local, int]:
        """Node ``i``'s transform relative to the joint above it (or the world), and that joint's node (-1)."""
        above = _joint_above(i, self.parent, self.joints)
        chain = []
        while i != above:
            chain.append(pose[i])
            i = int(self.parent[i])
        out = chain[-1]
        for inner in reversed(chain[:-1]):
            out = _Local(
                out.translation + out.scale[:, None] * np.einsum("fij,fj->fi", out.rotation, inner.translation),
                out.rotation @ inner.rotation,
                out.scale * inner.scale,
            )
        return out, above


def _layouts(nodes: list[dict], joints: list[int], rig: _Rig) -> tuple[tuple[str, ...], ...]:
    """Each joint's channels: kinema's layout if the file has it, else positions where the translation moves."""
    size = float(np.ptp(np.concatenate([rig.translations.reshape(-1, 3), rig.offsets]), axis=0).max()) or 1.0
    layouts = []
    for k, i in enumerate(joints):
        extras = nodes[i].get("extras")
        given = extras.get("channels") if isinstance(extras, dict) else None
        valid = isinstance(given, list) and all(c in _CHANNEL_NAMES for c in given) and len(set(given)) == len(given)
        moves = np.abs(rig.translations[:, k] - rig.offsets[k]).max() > 1e-6 * size
        chans: tuple[str, ...]
        if isinstance(given, list) and valid:
            chans = tuple(given)
            if moves and not any(c in _POSITIONS for c in chans):
                chans = _POSITIONS + chans
            if sum(c not in _POSITIONS for c in chans) not in (0, 3):  # fewer rotation axes than a turn may need
                chans = tuple(c for c in chans if c in _POSITIONS) + _ROTATION_ORDER
        else:
            chans = (_POSITIONS if moves or rig.parents[k] < 0 else ()) + _ROTATION_ORDER
        layouts.append(chans)
    return tuple(layouts)


def _joint_above(i: int, parent: np.ndarray, joints: set[int]) -> int:
    """The nearest joint above node ``i`` (not ``i`` itself), or -1."""
    i = int(parent[i])
    while i >= 0 and i not in joints:
        i = int(parent[i])
    return i


def _node_name(nodes: list[dict], i: int) -> str:
    name = nodes[i].get("name")
    return name if isinstance(name, str) and name.strip() else f"node{i}"


def _unique(names: list[str], taken: Iterable[str] = ()) -> list[str]:
    """Names made unique by numbering repeats (``name.2``, ...), among themselves and the ``taken`` ones."""
    seen: set[str] = set(taken)
    out = []
    for name in names:
        new, k = name, 2
        while new in seen:
            new, k = f"{name}.{k}", k + 1
        seen.add(new)
        out.append(new)
    return out
