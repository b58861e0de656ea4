"""The retargeted legs and arms re-solved on the world rotations, before they are written as channels.

**Planted feet.** A target whose bones are not the source's scaled (a longer shin, a wider pelvis)
slides its feet a little even with every bone along the source's. During each of the source's
contacts the foot is *pinned*: by its ankle while the ankle is planted, by its toe while only the
toe is (the heel lifting), each pin where the transfer put that joint over the contact: the ankle at
the middle (the median) of its path, so each pin moves the foot by half its slide at most, but no
lower than the leg reaches on the contact's first frame where the heel strikes (the leg stretched,
the ankle still coming down: a pin it cannot reach would be given up there, the ankle sinking as the
contact starts), by at most
``START_RAISE`` metres (higher, the knee bends away from the source's); the toe at the median of its
place, at the ``TOE_LEVEL`` percentile of its heights (where it rests, not where it comes down or
pivots up).
Between contacts the pin's shift fades out and in over ``blend`` seconds (smootherstep). The legs
reach their pinned ankles by analytic two-bone IK (:func:`kinema.ik.twobone.solve_two_bone`), the
knee bending about the limb's own hinge (one axis per clip in the thigh's frame: no pole, which
near a straight leg lies on the hip-ankle line and flips it), and the foot keeps its world
orientation (turned toward its planted toe while both are down), so the foot and toe bones stay
along the source's and only the thigh and shin turn, as little as the pin needs.

**Hands** (``keep=("hands",)``) the same way: the wrist at the source's wrist path turned and
scaled as the root's (toward it, the arm stretched as the source's, where it is out of reach), the
elbow about its own hinge, the hand's world orientation kept.

Everything here is whole-clip NumPy; the loops run over feet and over each foot's contacts.
"""

from __future__ import annotations

import numpy as np

from ..ik._geometry import between_quat
from ..ik.contacts import runs
from ..ik.twobone import solve_two_bone
from ..rotations import axis_angle_from_quat, matrix_from_axis_angle
from ..skeleton import Skeleton


def _smootherstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6 * u - 15) + 10)


def fade(shift: np.ndarray, known: np.ndarray, frames: float) -> np.ndarray:
    """``shift`` ``(F, 3)`` where ``known``, and in the gaps between known runs a smooth passage: from one
    run's last value to the next's first over a short gap, else each fading to zero over ``frames``."""
    out = np.where(known[:, None], shift, 0.0)
    if not known.any():
        return out
    n = len(shift)
    ramp = max(float(frames), 1.0)
    for a, b in runs(~known):
        left = a - 1 if a > 0 else None
        right = b if b < n else None
        f = np.arange(a, b)
        if left is not None and right is not None and (right - left) <= 2 * ramp:
            u = _smootherstep((f - left) / (right - left))
            out[a:b] = (1 - u)[:, None] * shift[left] + u[:, None] * shift[right]
            continue
        if left is not None:
            out[a:b] += (1 - _smootherstep((f - left) / ramp))[:, None] * shift[left]
        if right is not None:
            out[a:b] += (1 - _smootherstep((right - f) / ramp))[:, None] * shift[right]
    return out


START_RAISE = 0.02  # metres an ankle's pin may be raised to be reached on its contact's first frame
TOE_LEVEL = 40.0  # percentile of its heights over a contact where a toe's pin is


def _median_pins(path: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """For each run of ``mask``, the median of ``path`` ``(F, 3)`` over it, on every frame of the run."""
    pins = np.zeros_like(path)
    for a, b in runs(mask):
        pins[a:b] = np.median(path[a:b], axis=0)
    return pins


def _resting(pins: np.ndarray, path: np.ndarray, mask: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``pins`` ``(F, 3)`` put, run by run of ``mask``, at the ``TOE_LEVEL`` percentile of ``path``'s heights."""
    out = pins.copy()
    for a, b in runs(mask):
        out[a:b] += (np.percentile(path[a:b] @ up, TOE_LEVEL) - pins[a] @ up) * up
    return out


def _reached_at_start(
    pins: np.ndarray,
    mask: np.ndarray,
    hip: np.ndarray,
    length: np.ndarray,
    up: np.ndarray,
    most: float,
    strikes: np.ndarray,
) -> np.ndarray:
    """``pins`` ``(F, 3)`` raised, run by run of ``mask`` that begins on a ``strikes`` frame, as far as the leg
    (``hip`` ``(F, 3)``, its reach ``length`` ``(F,)``) needs to reach the run's pin on its first frame, by at
    most ``most`` (file units)."""
    out = pins.copy()
    for a, b in runs(mask):
        if not strikes[a]:
            continue
        raised = within_reach(pins[a : a + 1], hip[a : a + 1], length[a : a + 1], up)[0]
        out[a:b] += min(max(float((raised - pins[a]) @ up), 0.0), most) * up
    return out


def pin_foot(
    ankle: np.ndarray,
    toe: np.ndarray | None,
    on_ankle: np.ndarray,
    on_toe: np.ndarray,
    blend: float,
    leg: tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """How one foot is pinned (see the module's description): the ankle's shift ``(F, 3)`` and the foot's
    turn as rotation vectors ``(F, 3)``, both faded out between contacts over ``blend`` frames.

    ``ankle``, ``toe`` are the transfer's positions ``(F, 3)``; ``on_ankle``, ``on_toe`` the contacts.
    While the ankle is planted it stays at its pin; while the toe is planted too, the foot turns so
    it points at the toe's pin; while the toe alone is, the foot turns as the transfer turns it
    about the toe's pin (the heel lifting). ``leg``: the hip's path ``(F, 3)``, the leg's reach
    ``(F,)``, the up vector, the metres per file unit and the frames ``(F,)`` a heel strikes on (the
    ankle still coming down), for the pins' heights (without it, the medians of the paths)."""
    median = _median_pins(ankle, on_ankle)
    pin_a = median
    if leg is not None:
        hip, reach_length, up, metres_per_unit, strikes = leg
        pin_a = _reached_at_start(median, on_ankle, hip, reach_length, up, START_RAISE / metres_per_unit, strikes)
    shift_a = fade(pin_a - ankle, on_ankle, blend)
    if toe is None or not on_toe.any():
        return shift_a, np.zeros_like(ankle)
    foot = toe - ankle
    carried = toe + fade(median - ankle, on_ankle, blend)  # the toe moved along with the ankle's slide
    pin_t = _median_pins(carried, on_toe)
    if leg is not None:
        pin_t = _resting(pin_t, carried, on_toe, leg[2])
    both = on_ankle & on_toe
    turn = fade(np.where(both[:, None], axis_angle_from_quat(between_quat(foot, pin_t - pin_a)), 0.0), both, blend / 2)
    turned = np.einsum("fij,fj->fi", matrix_from_axis_angle(turn), foot)
    # the toe on its pin whenever it is planted: with the ankle planted too, the foot points from the
    # ankle's pin at the toe's and the ankle stays where that puts it (its pin, to the foot's length)
    shift = np.where(on_toe[:, None], pin_t - turned - ankle, np.where(on_ankle[:, None], pin_a - ankle, 0.0))
    return fade(shift, on_ankle | on_toe, blend), turn


def within_reach(target: np.ndarray, hip: np.ndarray, length: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``target`` ``(F, 3)`` raised along ``up`` where it lies farther than ``length`` ``(F,)`` from ``hip``
    (a pinned ankle late in its contact, the heel about to lift): the place kept, the height given up."""
    d = target - hip
    v = d @ up
    flat = d - v[:, None] * up
    h2 = np.sum(flat * flat, axis=-1)
    far = np.sum(d * d, axis=-1) > length**2
    lowest = -np.sqrt(np.maximum(length**2 - h2, 0.0))  # the lowest reachable height below the hip
    raised = hip + flat + np.maximum(v, lowest)[:, None] * up
    return np.where((far & (h2 < length**2))[:, None], raised, target)


def reach(
    skeleton: Skeleton,
    world: np.ndarray,
    positions: np.ndarray,
    chain: tuple[int, int, int],
    target: np.ndarray,
    frames: np.ndarray,
    end_turn: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations with the limb ``chain`` (upper, middle, end joint) turned so its end reaches
    ``target`` ``(F, 3)`` on ``frames`` (a mask), the middle joint bending about the limb's hinge and the end's world
    orientation kept (or turned by ``end_turn``, rotation vectors ``(F, 3)``; the joints below it keep
    theirs); and how far each frame's end stayed from its target (file units)."""
    h, k, a = chain
    out = world.copy()
    if end_turn is not None:
        out[:, a] = matrix_from_axis_angle(end_turn) @ world[:, a]
    miss = np.zeros(len(world))
    if not frames.any():
        return out, miss
    f = np.flatnonzero(frames)
    rh, rk = world[f, h], world[f, k]
    new_h, new_k, end = solve_two_bone(positions[f, h], positions[f, k], positions[f, a], target[f], rh, rk)
    turn_h = new_h @ np.swapaxes(rh, -1, -2)
    turn_k = new_k @ np.swapaxes(rk, -1, -2)
    upper = [j for j in skeleton.chain(k, h) if j not in (h, k)]  # joints between (twist bones) turn along
    lower = [j for j in skeleton.chain(a, k) if j not in (k, a)]
    out[f, h], out[f, k] = new_h, new_k
    for j in upper:
        out[f, j] = turn_h @ world[f, j]
    for j in lower:
        out[f, j] = turn_k @ world[f, j]
    miss[f] = np.linalg.norm(end - target[f], axis=-1)
    return out, miss
