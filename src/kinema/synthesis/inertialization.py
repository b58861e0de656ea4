"""Inertialization: a jump to another clip never pops (Bollo 2016; Holden's spring form).

At a transition the difference between the pose that was shown and the pose the new clip
starts with, and between their velocities, becomes an *offset*; from then on the shown pose is
the new clip plus the offset, and the offset decays to nothing as a critically damped spring
released from it, with a half-life. Rotations are offset on the left (``offset * rotation``,
the offset held as a rotation vector); translations by addition. Positions and velocities are
continuous across the transition; the offset is gone a few half-lives later.

Everything here is per frame and vectorised over joints: playback is sequential by nature.
"""

from __future__ import annotations

import numpy as np

from ..rotations import (
    axis_angle_from_quat,
    quat_from_axis_angle,
    quat_inv,
    quat_mul,
    quat_rotate,
    rotation_vector_rate,
)

# z with (1 + z) exp(-z) = 1/2: a critically damped spring released at rest from x covers half
# the way to its goal in one half-life h when its damping is z / h
HALF = 1.6783469900166605


def damping(halflife: float) -> float:
    """The damping rate (1/s) of a critically damped spring that halves a distance in ``halflife`` seconds."""
    return HALF / max(float(halflife), 1e-9)


def decay(x: np.ndarray, v: np.ndarray, halflife: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A critically damped spring toward 0 (``x'' = -2y x' - y^2 x``) after ``dt`` seconds, exactly:
    ``x(t) = (x0 + (v0 + y x0) t) exp(-y t)``."""
    y = damping(halflife)
    j1 = v + y * x
    e = np.exp(-y * dt)
    return e * (x + j1 * dt), e * (v - y * j1 * dt)


def spring_to(
    x: np.ndarray | float, v: np.ndarray | float, goal: np.ndarray | float, halflife: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """A critically damped spring from ``x`` (moving at ``v``) toward ``goal`` after ``dt`` seconds."""
    d, v = decay(np.asarray(x, dtype=np.float64) - goal, np.asarray(v, dtype=np.float64), halflife, dt)
    return d + goal, v


class Inertializer:
    """Offsets of ``joints`` joints' local rotations and translations, decaying with ``halflife`` seconds."""

    def __init__(self, joints: int, halflife: float = 0.1) -> None:
        self.halflife = float(halflife)
        self.rotation = np.zeros((joints, 3))  # the offset rotations as rotation vectors
        self.spin = np.zeros((joints, 3))  # how fast those vectors change
        self.position = np.zeros((joints, 3))
        self.velocity = np.zeros((joints, 3))

    def transition(
        self,
        src: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        dst: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        """Jump from the pose shown now to another: each is ``(quats (J, 4), angular velocities (J, 3),
        translations (J, 3), velocities (J, 3))``; ``src`` includes the offsets it was shown with."""
        sq, sw, st, sv = src
        dq, dw, dt_, dv = dst
        offset = quat_mul(sq, quat_inv(dq))
        self.rotation = axis_angle_from_quat(offset)  # the shorter way round
        # the offset turns at the difference of the angular velocities; its rotation vector, at that through J^-1
        self.spin = rotation_vector_rate(self.rotation, sw - quat_rotate(offset, dw))
        self.position = st - dt_
        self.velocity = sv - dv

    def advance(self, dt: float) -> None:
        """Let the offsets decay for ``dt`` seconds."""
        self.rotation, self.spin = decay(self.rotation, self.spin, self.halflife, dt)
        self.position, self.velocity = decay(self.position, self.velocity, self.halflife, dt)

    def apply(self, quats: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The shown pose: the new clip's ``quats (J, 4)`` and ``trans (J, 3)`` with the offsets."""
        return quat_mul(quat_from_axis_angle(self.rotation), quats), trans + self.position

    def update(self, quats: np.ndarray, trans: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`advance` by ``dt``, then :meth:`apply` to the new clip's pose."""
        self.advance(dt)
        return self.apply(quats, trans)

    def settled(self, metres_per_unit: float = 1.0) -> bool:
        """Whether the offsets are gone (under 0.01 degree and 0.01 mm, and still)."""
        tiny = 1.7e-4  # radians (and radians per second)
        return bool(
            np.abs(self.rotation).max(initial=0.0) < tiny
            and np.abs(self.spin).max(initial=0.0) < tiny
            and np.abs(self.position).max(initial=0.0) * metres_per_unit < 1e-5
            and np.abs(self.velocity).max(initial=0.0) * metres_per_unit < 1e-5
        )

    def state(self) -> tuple[np.ndarray, ...]:
        """The offsets, to :meth:`restore` later."""
        return self.rotation, self.spin, self.position, self.velocity

    def restore(self, state: tuple[np.ndarray, ...]) -> None:
        self.rotation, self.spin, self.position, self.velocity = state
