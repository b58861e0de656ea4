"""Mirroring a motion left to right.

Joint pairs come from names (``Left``/``Right``, ``L``/``R`` tokens such as
``LHipJoint`` or ``L_Hip``, ``_l``/``_r`` and ``.L``/``.R`` suffixes, CMU's
``lhumerus``/``rhumerus``) or are given. The mirror plane's normal defaults to
the skeleton's lateral axis, the world axis along which paired joints sit apart
in the rest pose. The normal must be horizontal (perpendicular to the up axis): a
mirror swaps left and right, and a plane that is not upright would also turn the
figure over or tilt it, which is never what a left-right mirror is for, so it is
refused. BVH joint frames are aligned with the world in the rest pose, so
reflecting the world motion in a plane with normal ``n`` (``S = I - 2 n n^T``) is,
joint by joint, ``R_j -> S R_pair(j) S`` and ``t_j -> S t_pair(j)``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from ..errors import EditError, suggest
from ..figure import UpAxis, up_axis
from ..motion import Motion
from ..skeleton import Skeleton
from .sampling import decode, encode

_SWAP = {"left": "right", "Left": "Right", "LEFT": "RIGHT", "L": "R", "l": "r"}
_SWAP.update({v: k for k, v in _SWAP.items()})
_PATTERNS = (
    re.compile(r"left|Left|LEFT|right|Right|RIGHT"),  # LeftArm, mixamorig:RightHand
    re.compile(r"(?:^|(?<=[:_.\s\-]))[LlRr](?=[A-Z_.\s\-\d]|$)"),  # LHipJoint, L_Hip, hip_l, Hip.L
    re.compile(r"^[lr](?=[a-z])"),  # lhumerus (CMU ASF names)
)


def _counterpart(name: str, index: dict[str, int]) -> tuple[str, str] | None:
    """The joint named like ``name`` with its side marker swapped, and the marker, if the skeleton has one."""
    for pattern in _PATTERNS:
        for m in pattern.finditer(name):
            other = name[: m.start()] + _SWAP[m.group()] + name[m.end() :]
            if other in index:
                return other, m.group()
    return None


def joint_sides(skeleton: Skeleton) -> np.ndarray:
    """Each joint's side by its name ``(J,)``: +1 left, -1 right, 0 unpaired (the mid-line).

    A joint has a side when it pairs with another by the side markers :func:`mirror_pairs` reads.
    """
    index = {n: j for j, n in enumerate(skeleton.names)}
    sides = np.zeros(len(skeleton.names), dtype=np.int64)
    for j, name in enumerate(skeleton.names):
        found = _counterpart(name, index)
        if found is not None:
            sides[j] = 1 if found[1].lower().startswith("l") else -1
    return sides


def mirror_pairs(skeleton: Skeleton, pairs: Sequence[tuple[str, str]] = ()) -> np.ndarray:
    """The joint each joint swaps with ``(J,)`` (itself for joints on the mid-line).

    Name pairs are found from side markers in the names; ``pairs`` adds or overrides some.
    """
    names = skeleton.names
    index = {n: j for j, n in enumerate(names)}
    perm = np.arange(len(names))
    for j, name in enumerate(names):
        found = _counterpart(name, index)
        if found is not None:
            perm[j] = index[found[0]]
    for left, right in pairs:
        for n in (left, right):
            if n not in index:
                raise EditError(f"no joint named {n!r} in the skeleton{suggest(n, names)}")
        perm[index[left]], perm[index[right]] = index[right], index[left]
    if not np.array_equal(perm[perm], np.arange(len(names))):
        raise EditError("joint pairs must swap joints two by two")
    return perm


def lateral_axis(skeleton: Skeleton, perm: np.ndarray) -> np.ndarray:
    """Unit world axis ``(3,)`` along which paired joints lie apart in the rest pose."""
    rest = skeleton.rest_world().positions
    spread = np.abs(rest - rest[perm]).sum(axis=0)
    if not spread.any():
        raise EditError("no left/right joint pairs found; give pairs or the mirror plane's normal")
    axis = np.zeros(3)
    axis[int(np.argmax(spread))] = 1.0
    return axis


def _normal(normal: str | Sequence[float]) -> np.ndarray:
    if isinstance(normal, str):
        return np.abs(UpAxis.parse(normal).vector)  # a signed axis; the plane is the same either way
    n = np.asarray(normal, dtype=np.float64)
    length = np.linalg.norm(n)
    if n.shape != (3,) or not np.isfinite(length) or length == 0:
        raise EditError(f"the mirror plane's normal must be a non-zero vector of 3 numbers, got {n.ravel().tolist()}")
    return n / length


def _require_horizontal(normal: np.ndarray, up: UpAxis) -> None:
    """Refuse a mirror plane that is not upright: it would turn the figure over (or tilt it)."""
    along_up = float(normal @ up.vector)
    if abs(along_up) > 1e-6:
        tilt = np.degrees(np.arcsin(min(abs(along_up), 1.0)))
        raise EditError(
            f"the mirror plane's normal {np.round(normal, 6).tolist()} is {tilt:.3g} degrees from horizontal "
            f"(the up axis is {up.name}): mirroring in it would turn the figure over; give a normal "
            "perpendicular to the up axis, or the right up axis"
        )


def mirror(
    motion: Motion,
    *,
    pairs: Sequence[tuple[str, str]] = (),
    normal: str | Sequence[float] | None = None,
    point: Sequence[float] = (0.0, 0.0, 0.0),
    up: UpAxis | str | None = None,
) -> Motion:
    """The motion reflected left to right: pairs swap, and the root's path reflects in the plane.

    The plane passes through ``point`` with ``normal`` (an axis name such as ``"X"``
    or a vector; default the skeleton's lateral axis), which must be horizontal:
    perpendicular to ``up`` (default: guessed, see :func:`kinema.figure.up_axis`).
    Mirroring twice returns the input.
    """
    skel = motion.skeleton
    perm = mirror_pairs(skel, pairs)
    n = lateral_axis(skel, perm) if normal is None else _normal(normal)
    _require_horizontal(n, up_axis(motion, up))
    origin = np.asarray(point, dtype=np.float64)
    quats, trans = decode(motion)
    q = quats[:, perm]
    v = q[..., 1:]
    # S R S for the reflection S = I - 2 n n^T is the rotation with quaternion (w, 2 (n.v) n - v)
    q = np.concatenate([q[..., :1], 2.0 * (v @ n)[..., None] * n - v], axis=-1)
    t = trans[:, perm] - 2.0 * (trans[:, perm] @ n)[..., None] * n
    roots = skel.roots
    # a root's translation is a world point: reflect it in the plane through `point`
    t[:, roots] += 2.0 * (origin @ n) * n
    return encode(motion, q, t)
