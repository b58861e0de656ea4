"""The ground frame: which way is up, the ground plane, where a character faces, how fast it moves.

Conventions, stated once for all of kinema:

- **Up** is a signed coordinate axis (:class:`UpAxis`); the **ground plane** is the plane through
  the origin normal to it, and :func:`on_ground` projects onto it.
- The ground plane's **forward** axis is the coordinate axis after up in the cycle X, Y, Z (Z for a
  Y-up world, X for a Z-up one, Y for X-up), and **left** is ``up x forward`` (X for Y-up, Y for
  Z-up): :func:`ground_axes`. A **heading** ``h`` (radians) faces ``cos(h) forward + sin(h) left``,
  a turn by ``h`` about up, counter-clockwise seen from above.
- A character **faces** perpendicular to the line from its right thigh to its left thigh (the hip
  line), on the ground: ``(left_thigh - right_thigh) x up``. A skeleton without both thighs faces
  along its shoulders' line the same way, and one without either along its hips joint's world
  rotation applied to the forward axis (the twist of the root about up).
- **Velocities** are finite differences along frames times the frame rate (:func:`velocities`):
  forward differences (``x[t+1] - x[t]``, the last frame repeating the one before, so that
  summing them integrates back exactly), or central ones (one-sided at the ends).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import WorldPose
from ..rotations import quat_rotate
from .roles import Roles

_AXES = "XYZ"


@dataclass(frozen=True)
class UpAxis:
    """A signed coordinate axis: ``axis`` 0, 1, 2 for X, Y, Z and ``sign`` +1 or -1."""

    axis: int
    sign: int = 1

    def __post_init__(self) -> None:
        if self.axis not in (0, 1, 2) or self.sign not in (1, -1):
            raise ValueError(f"an up axis is axis 0, 1 or 2 with sign +1 or -1, got {self.axis}, {self.sign}")

    @classmethod
    def parse(cls, text: str | UpAxis) -> UpAxis:
        """``"y"``, ``"+Y"``, ``"-z"``, ``"Z"`` ... as an :class:`UpAxis` (an UpAxis passes through)."""
        if isinstance(text, UpAxis):
            return text
        s = str(text).strip().upper()
        sign = -1 if s[:1] == "-" else 1
        letter = s[1:] if s[:1] in "+-" else s
        if len(letter) != 1 or letter not in _AXES:
            raise ValueError(f"an up axis is x, y or z, optionally signed (+z, -y), got {text!r}")
        return cls(_AXES.index(letter), sign)

    @property
    def name(self) -> str:
        """``"+Y"``, ``"-Z"``, ..."""
        return ("+" if self.sign > 0 else "-") + _AXES[self.axis]

    def __str__(self) -> str:
        return self.name

    @property
    def vector(self) -> np.ndarray:
        """The unit vector ``(3,)``."""
        v = np.zeros(3)
        v[self.axis] = self.sign
        return v

    def rotation_to(self, other: UpAxis | str) -> np.ndarray:
        """The smallest rotation ``(3, 3)`` that turns this axis into ``other`` (a half turn about
        the first axis perpendicular to both when they are opposite)."""
        a, b = self.vector, UpAxis.parse(other).vector
        if np.allclose(a, b):
            return np.eye(3)
        if np.allclose(a, -b):
            perpendicular = np.eye(3)[0 if self.axis != 0 else 2]
            return 2.0 * np.outer(perpendicular, perpendicular) - np.eye(3)
        k = np.cross(a, b)  # unit, as a and b are perpendicular unit axes
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return np.eye(3) + kx + kx @ kx


Y_UP = UpAxis(1, 1)
Z_UP = UpAxis(2, 1)


def ground_axes(up: UpAxis) -> tuple[np.ndarray, np.ndarray]:
    """The ground plane's forward and left axes ``(3,)`` (see the module's description)."""
    forward = np.zeros(3)
    forward[(up.axis + 1) % 3] = 1.0
    return forward, np.cross(up.vector, forward)


def up_vector(up: UpAxis | np.ndarray) -> np.ndarray:
    """The unit vector ``(3,)`` of an up axis (a vector passes through)."""
    return up.vector if isinstance(up, UpAxis) else np.asarray(up, dtype=np.float64)


def on_ground(points: np.ndarray, up: UpAxis | np.ndarray) -> np.ndarray:
    """Points ``(..., 3)`` projected onto the ground plane through the origin (their up part removed)."""
    u = up_vector(up)
    points = np.asarray(points, dtype=np.float64)
    return points - (points @ u)[..., None] * u


def heading_vectors(heading: np.ndarray | float, up: UpAxis) -> np.ndarray:
    """The facing directions ``(..., 3)`` of headings (radians)."""
    forward, left = ground_axes(up)
    h = np.asarray(heading, dtype=np.float64)[..., None]
    return np.cos(h) * forward + np.sin(h) * left


def headings(directions: np.ndarray, up: UpAxis) -> np.ndarray:
    """Headings (radians, in ``(-pi, pi]``) of directions ``(..., 3)``, from their ground part."""
    forward, left = ground_axes(up)
    directions = np.asarray(directions, dtype=np.float64)
    return np.arctan2(directions @ left, directions @ forward)


def facing_across(across: np.ndarray, up: UpAxis) -> np.ndarray:
    """Facing directions ``(..., 3)``, unit and on the ground, of a body whose right-to-left line
    (right thigh to left thigh) is ``across (..., 3)``: ``across x up`` (forward where it is along up)."""
    return _unit_on_ground(np.cross(across, up.vector), up)


def facing(pose: WorldPose, roles: Roles, up: UpAxis) -> np.ndarray:
    """Where the character faces in each frame: unit vectors ``(..., 3)`` on the ground (see the
    module's description; a frame whose line lies along up faces forward)."""
    for pair in (("left_thigh", "right_thigh"), ("left_upper_arm", "right_upper_arm")):
        if all(role in roles for role in pair):
            across = pose.positions[..., roles[pair[0]], :] - pose.positions[..., roles[pair[1]], :]
            return facing_across(across, up)
    hips = roles.get("hips", 0)
    return _unit_on_ground(pose.rotations[..., hips, :, :] @ ground_axes(up)[0], up)


def _unit_on_ground(direction: np.ndarray, up: UpAxis) -> np.ndarray:
    direction = on_ground(direction, up)
    length = np.linalg.norm(direction, axis=-1, keepdims=True)
    return np.where(length > 1e-12, direction / np.where(length > 0, length, 1.0), ground_axes(up)[0])


def heading(pose: WorldPose, roles: Roles, up: UpAxis) -> np.ndarray:
    """The heading of each frame ``(F,)``, radians, unwrapped over frames: :func:`facing`'s."""
    return np.unwrap(headings(facing(pose, roles, up), up), axis=0)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles (radians) moved by whole turns into ``[-pi, pi)``: the shorter turn between headings."""
    return (np.asarray(angle, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def to_heading_frame(vectors: np.ndarray, heading: np.ndarray, up: UpAxis) -> np.ndarray:
    """World vectors ``(F, ..., 3)`` seen from ground frames of heading ``(F,)``: turned by minus
    the heading, so that the frame's facing is the forward axis."""
    q = yaw_quat(-np.asarray(heading, dtype=np.float64), up)
    q = q.reshape(q.shape[:1] + (1,) * (np.ndim(vectors) - 2) + (4,))
    return quat_rotate(q, vectors)


def ground_coordinates(vectors: np.ndarray, up: UpAxis) -> np.ndarray:
    """World vectors' components ``(..., 2)`` along the two axes other than up, in X, Y, Z order
    (X and Z for Y up): how files give points and velocities on the ground."""
    return np.asarray(vectors, dtype=np.float64)[..., [a for a in range(3) if a != up.axis]]


def from_ground_coordinates(coordinates: np.ndarray, up: UpAxis) -> np.ndarray:
    """3D world vectors ``(..., 3)`` on the ground from :func:`ground_coordinates`."""
    c = np.asarray(coordinates, dtype=np.float64)
    out = np.zeros(c.shape[:-1] + (3,))
    out[..., [a for a in range(3) if a != up.axis]] = c
    return out


def yaw_quat(angle: np.ndarray | float, up: UpAxis | np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` (w, x, y, z) turning by ``angle`` radians about up."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * up_vector(up)], axis=-1)


def velocities(x: np.ndarray, fps: float, central: bool = False) -> np.ndarray:
    """Per-frame rates of ``x`` (frames first) at ``fps``: forward differences by default, central
    ones with ``central=True`` (see the module's description). One frame has rate zero."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) < 2:
        return np.zeros_like(x)
    if central:
        return np.gradient(x, axis=0) * fps
    out = np.empty_like(x)
    np.subtract(x[1:], x[:-1], out=out[:-1])
    out[:-1] *= fps
    out[-1] = out[-2]
    return out
