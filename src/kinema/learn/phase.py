"""The phase: where a frame is in its walking cycle, from the foot contacts; and the phase function.

**Phase** (Holden, Komura and Saito 2017, section 4): 0 where the left foot touches down, pi where
the right one does, linear in frames between those events. Foot-downs are the first frames of
:func:`kinema.ik.detect_contacts`'s contacts of each foot's contact joint (the database's
``contact``). While the character stands (its ground frame moves slower than
:data:`STANDING_SPEED` m/s) the phase advances at a slow constant rate, one cycle in
:data:`STANDING_CYCLE` seconds, so that a standing pose still has a phase to move on from.
Phases here are unwrapped (radians, increasing); the network sees them modulo 2 pi.

**Phase function** (the paper's equation 2): the network's weights are a cubic Catmull-Rom spline
through 4 control points spaced a quarter cycle apart, closed around the cycle.
:func:`catmull_rom` gives each control point's share at a phase; it is written once for any
array module (``xp``: NumPy for inference, ``jax.numpy`` for training).
"""

from __future__ import annotations

from typing import Any

import numpy as np

TAU = 2.0 * np.pi
STANDING_SPEED = 0.15  # m/s: a ground frame slower than this stands
STANDING_CYCLE = 2.0  # seconds: the phase's one cycle while standing
MIN_STEP = 0.1  # seconds: a foot-down this soon after the last one is contact flicker, not a step
CONTROL_POINTS = 4


def foot_downs(contact: np.ndarray) -> np.ndarray:
    """The frames ``(F, 2)`` where each foot's contact starts (a contact already there at frame 0 is none)."""
    contact = np.asarray(contact, dtype=bool)
    out = np.zeros_like(contact)
    out[1:] = contact[1:] & ~contact[:-1]
    return out


def contact_phase(
    contact: np.ndarray,
    standing: np.ndarray,
    fps: float,
    *,
    standing_cycle: float = STANDING_CYCLE,
    min_step: float = MIN_STEP,
) -> np.ndarray:
    """The unwrapped phase ``(F,)`` (radians) of one clip from its foot contacts ``(F, 2)`` (left, right)
    and which frames stand ``(F,)``; see the module's description.

    A foot-down while standing is no step. Between two steps, the standing frames advance at the
    standing rate and the others share what is left to the next step's phase: the first value past
    that it may take (0 for a left foot-down, pi for a right one, modulo 2 pi). Before the first
    step and after the last, frames move at the nearest span's rate (the standing rate without steps).
    """
    contact = np.asarray(contact, dtype=bool)
    standing = np.asarray(standing, dtype=bool)
    frames = len(contact)
    still = TAU / (standing_cycle * fps)  # radians per frame while standing
    downs = foot_downs(contact) & ~standing[:, None]
    frame, foot = np.nonzero(downs)  # sorted by frame; at one frame, left first
    steps: list[tuple[int, float]] = []
    for f, k in zip(frame.tolist(), foot.tolist()):  # a loop over steps: each continues the last
        if steps and f - steps[-1][0] < min_step * fps:
            continue
        target = np.pi * k
        if not steps:
            steps.append((f, target))
            continue
        a, phi = steps[-1]
        base = phi + still * np.count_nonzero(standing[a:f])
        steps.append((f, base + (target - base) % TAU or TAU))  # the next value past base; never stay
    rate = np.full(frames, still)  # radians from each frame to the next
    if not steps:
        return np.arange(frames) * still
    walking = ~standing
    for (a, phi), (b, psi) in zip(steps[:-1], steps[1:]):  # a loop over spans between steps
        moving = np.flatnonzero(walking[a:b]) + a
        base = phi + still * (b - a - len(moving))
        rate[moving] = (psi - base) / len(moving)  # len > 0: frame a steps, so it does not stand
    first, last = steps[0][0], steps[-1][0]
    head = rate[first] if len(steps) > 1 else still
    tail = rate[last - 1] if len(steps) > 1 else still
    rate[:first][walking[:first]] = head
    rate[last:][walking[last:]] = tail
    phase = np.concatenate([[0.0], np.cumsum(rate[:-1])])
    return phase - phase[first] + steps[0][1]


def catmull_rom(phase: Any, xp: Any = np) -> Any:
    """Each control point's share ``(..., 4)`` of the weights at ``phase (...)`` (radians): the paper's
    cubic Catmull-Rom spline, ``w = 4 p / 2 pi mod 1`` between control points ``k1`` and ``k2``, where
    ``k_n = floor(4 p / 2 pi) + n - 1 mod 4``::

        a_k1 + w (a_k2 - a_k0) / 2 + w^2 (a_k0 - 5/2 a_k1 + 2 a_k2 - 1/2 a_k3)
             + w^3 (3/2 a_k1 - 3/2 a_k2 + 1/2 a_k3 - 1/2 a_k0)

    ``xp`` is the array module (``numpy`` or ``jax.numpy``); the shares sum to 1."""
    p = xp.asarray(phase)
    t = CONTROL_POINTS * xp.mod(p, TAU) / TAU
    whole = xp.floor(t)
    w = (t - whole)[..., None]
    k1 = whole.astype(xp.int32) % CONTROL_POINTS
    shares = xp.concatenate(
        [
            -0.5 * w + w**2 - 0.5 * w**3,  # k0
            1.0 - 2.5 * w**2 + 1.5 * w**3,  # k1
            0.5 * w + 2.0 * w**2 - 1.5 * w**3,  # k2
            -0.5 * w**2 + 0.5 * w**3,  # k3
        ],
        axis=-1,
    )
    points = (k1[..., None] + xp.arange(-1, CONTROL_POINTS - 1)) % CONTROL_POINTS  # k0..k3
    onehot = points[..., :, None] == xp.arange(CONTROL_POINTS)  # (..., n, point)
    return (shares[..., :, None] * onehot).sum(axis=-2)


def blend(control: np.ndarray, phase: float | np.ndarray) -> np.ndarray:
    """The weights at ``phase``: control points ``(4, ...)`` blended by :func:`catmull_rom` (one phase or many,
    leading the result's axes)."""
    shares = catmull_rom(phase)
    return np.tensordot(shares, np.asarray(control), axes=([-1], [0]))
