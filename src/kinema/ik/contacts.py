"""Feet and their ground contacts.

**Feet** are the body roles' (:func:`kinema.body.find_roles`): each side's foot (the ankle
joint) and toe, left first; or the ankles given, each with the toe role below it.

**Contacts** (:func:`detect_contacts`): a joint touches down when it is less than ``height``
metres above its own planted level (its median height over the frames it stands still, so an
ankle, which never comes closer to the floor than the foot is thick, is judged like a toe, and
a few frames below the floor do not set the level) and moves slower than ``speed`` metres per
second; a median filter of ``window`` seconds removes flicker. A contact lasts until the joint
is clearly moving (faster than ``RELEASE`` times ``speed``: a foot leaving the ground is not one
hesitating on it) or has risen ``lift`` metres above where it touched down (a heel rising
slowly has left the ground all the same). Metres go through the core's unit guess unless
``metres_per_unit`` is given. Foot locking (:mod:`kinema.ik.footlock`) holds the feet still
during these contacts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..body import names
from ..body.ground import velocities
from ..body.roles import SIDES, find_roles
from ..errors import IKError
from ..figure import UpAxis, guess_units, up_axis
from ..kinematics import WorldPose
from ..motion import Motion
from ..skeleton import Skeleton
from ._chains import JointRef, joint_index


def find_feet(skeleton: Skeleton, feet: Sequence[JointRef] | None = None) -> list[tuple[int, int | None]]:
    """``(ankle, toe)`` for each foot, left first (``toe`` None when the foot has none).

    By default the body roles' feet and toes; ``feet`` names the ankle joints instead, each
    with the toe role below it (or the first joint below it whose name says toe).
    """
    roles = find_roles(skeleton)
    if feet is None:
        if not roles.feet:
            raise IKError(
                "no foot joints found (kinema roles FILE shows the body roles found): name the ankles with feet="
            )
        return roles.feet
    toes = [t for t in (roles.get(f"{s}_toe") for s in SIDES) if t is not None]
    toes += [j for j, n in enumerate(skeleton.names) if names.score(n, "toe") >= 3]
    out = []
    for f in feet:
        ankle = joint_index(skeleton, f)
        below = [t for t in toes if ankle in skeleton.ancestors(t)]
        out.append((ankle, min(below, key=lambda t: skeleton.depths[t]) if below else None))
    return out


RELEASE = 1.1  # a contact ends once its joint moves faster than this many times the speed that starts one
_STILL = 0.25  # a joint stands still below this share of the contact speed (its planted level is measured there)


def _majority(flags: np.ndarray, frames: int) -> np.ndarray:
    """The median filter of booleans ``(F, ...)`` over an odd number of ``frames``: true where most of
    the window is, the first and last frames repeated beyond the ends (scipy's ``mode="nearest"``)."""
    half = frames // 2
    padded = np.concatenate([np.repeat(flags[:1], half, 0), flags, np.repeat(flags[-1:], half, 0)]).astype(np.int32)
    counts = np.cumsum(np.concatenate([np.zeros_like(padded[:1]), padded]), axis=0)
    return counts[frames:] - counts[:-frames] > half


def _median_frames(fps: float, seconds: float) -> int:
    n = max(1, int(round(seconds * fps)))
    return n + 1 - n % 2  # odd


@dataclass(frozen=True)
class Contacts:
    """Which joints touch the ground in which frames, and the thresholds that said so."""

    joints: tuple[str, ...]
    contact: np.ndarray  # (F, K) bool
    levels: np.ndarray  # (K,) each joint's planted height along up (file units)
    up: UpAxis
    metres_per_unit: float
    height: float  # metres above the planted level
    speed: float  # metres per second
    window: float  # seconds of median filter
    lift: float  # metres a joint may rise above where it touched down
    indices: tuple[int, ...] = field(default=())

    def of(self, joint: str) -> np.ndarray:
        """The contact flags ``(F,)`` of one joint."""
        return self.contact[:, self.joints.index(joint)]

    def intervals(self, joint: str) -> list[tuple[int, int]]:
        """The contacts of one joint as ``(start, stop)`` frame runs."""
        return runs(self.of(joint))

    def summary(self) -> dict:
        return {
            "thresholds": {
                "height_m": self.height,
                "height_reference": "above each joint's median height while it stands still "
                f"(slower than {_STILL * self.speed:g} m/s)",
                "speed_m_per_s": self.speed,
                "release_speed_m_per_s": RELEASE * self.speed,
                "median_filter_s": self.window,
                "lift_m": self.lift,
                "lift_reference": "above the joint's height where the contact began",
            },
            "joints": {
                name: {"contact_frames": int(self.contact[:, k].sum()), "contacts": len(self.intervals(name))}
                for k, name in enumerate(self.joints)
            },
        }


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of each run of True in a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def joint_speeds(positions: np.ndarray, fps: float) -> np.ndarray:
    """Speed of points ``(F, K, 3)`` per frame ``(F, K)`` in units per second (the core's central
    differences, :func:`kinema.body.velocities`)."""
    return np.linalg.norm(velocities(positions, fps, central=True), axis=-1)


def detect_contacts(
    motion: Motion,
    joints: Sequence[JointRef] | None = None,
    *,
    height: float = 0.05,
    speed: float = 0.4,
    window: float = 0.1,
    lift: float = 0.03,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
    pose: WorldPose | None = None,
) -> Contacts:
    """Ground contacts of the feet (ankles and toes, found by name) or of ``joints`` (see the module's description).

    A contact starts where a joint is less than ``height`` metres above its planted level and
    slower than ``speed`` m/s (after a median filter of ``window`` seconds), lasts while it stays
    that low and no faster than ``RELEASE`` times ``speed``, and ends once it rises ``lift``
    metres above where it touched down; contacts shorter than ``window`` go unless the clip cuts them.
    """
    skel = motion.skeleton
    if joints is None:
        idx = [j for a, t in find_feet(skel) for j in (a, t) if j is not None]
    else:
        idx = [joint_index(skel, j) for j in joints]
    axis = up_axis(motion, up)
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(motion, axis).metres_per_unit
    pos = (motion.world() if pose is None else pose).positions[:, idx]
    h = pos[..., axis.axis] * axis.sign
    v = joint_speeds(pos, motion.fps) * mpu
    levels = planted_levels(h, v < _STILL * speed)
    low = (h - levels) * mpu < height
    contact = low & (v < speed)
    if len(contact):
        contact = _majority(contact, _median_frames(motion.fps, window))
        contact = _until_lifted(_carried(contact, low & (v < RELEASE * speed)), h * mpu, lift)
        contact = _without_flicker(contact, window * motion.fps)
    return Contacts(
        tuple(skel.names[j] for j in idx), contact, levels, axis, mpu, height, speed, window, lift, tuple(idx)
    )


def planted_levels(heights: np.ndarray, still: np.ndarray) -> np.ndarray:
    """Each joint's planted level ``(K,)``: its median height ``(F, K)`` over the frames it stands ``still``
    (its 1st percentile where it never does)."""
    if not len(heights):
        return np.zeros(heights.shape[1:])
    levels = np.percentile(heights, 1, axis=0)
    some = still.any(axis=0)
    levels[some] = np.nanmedian(np.where(still[:, some], heights[:, some], np.nan), axis=0)
    return levels


def _run_starts(mask: np.ndarray) -> np.ndarray:
    """For each frame of ``mask`` ``(F, K)``, the first frame of its run of True (``-1`` where False)."""
    f = np.arange(len(mask))[:, None]
    begins = mask & ~np.vstack([np.zeros((1, mask.shape[1]), bool), mask[:-1]])
    return np.where(mask, np.maximum.accumulate(np.where(begins, f, -1), axis=0), -1)


def _carried(contact: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """``contact`` ``(F, K)`` carried forward through the frames that ``hold`` right after it (hysteresis)."""
    f = np.arange(len(contact))[:, None]
    last_contact = np.maximum.accumulate(np.where(contact, f, -1), axis=0)
    last_break = np.maximum.accumulate(np.where(hold | contact, -1, f), axis=0)
    return contact | (hold & (last_contact > last_break))


def _until_lifted(contact: np.ndarray, heights: np.ndarray, lift: float) -> np.ndarray:
    """Each run of ``contact`` ``(F, K)`` cut where the joint has risen ``lift`` (metres, like ``heights``)
    above its height at the run's first frame."""
    f = np.arange(len(contact))[:, None]
    start = _run_starts(contact)
    touched = np.take_along_axis(heights, np.maximum(start, 0), axis=0)
    risen = contact & (heights - touched > lift)
    first_risen = np.maximum.accumulate(np.where(risen, f, -1), axis=0)
    return contact & ~(first_risen >= start)


def _without_flicker(contact: np.ndarray, frames: float) -> np.ndarray:
    """``contact`` ``(F, K)`` without its runs shorter than ``frames`` (a run the clip's ends cut stays)."""
    out = contact.copy()
    n = len(contact)
    for k in range(contact.shape[1]):
        for a, b in runs(contact[:, k]):
            if b - a < frames and a > 0 and b < n:
                out[a:b, k] = False
    return out
