"""Feet and their ground contacts.

**Feet** are found by name: the highest joint of each leg named like a foot or an ankle
(``LeftFoot``, ``lAnkle``, ``Foot_L``, ``l_foot``, ``foot.L``, ``mixamorig:RightFoot`` ...) and
the first joint below it named like a toe (``LeftToeBase``, ``lToeJoint``, ``Toes_L`` ...), or
given.

**Contacts** (:func:`detect_contacts`): a joint is on the ground when it is less than
``height`` metres above its own planted level (its 1st percentile height in the clip, so an
ankle, which never comes closer to the floor than the foot is thick, is judged like a toe)
and moves slower than ``speed`` metres per second; a median filter of ``window`` seconds
removes flicker. Metres go through the core's unit guess unless ``metres_per_unit`` is given.
Foot locking (:mod:`kinema.ik.footlock`) holds the feet still during these contacts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import IKError
from ..figure import UpAxis, guess_units, up_axis
from ..kinematics import WorldPose
from ..motion import Motion
from ._chains import JointRef, joint_index

_ANKLE_WORDS = ("foot", "ankle")
_TOE_WORDS = ("toe",)


def find_feet(skeleton, feet: Sequence[JointRef] | None = None) -> list[tuple[int, int | None]]:
    """``(ankle, toe)`` for each foot (``toe`` None when the foot has no toe joint).

    ``feet`` names the ankle joints; by default they are found by name.
    """
    names = [n.lower() for n in skeleton.names]
    if feet is not None:
        ankles = [joint_index(skeleton, f) for f in feet]
    else:
        cands = {j for j, n in enumerate(names) if any(w in n for w in _ANKLE_WORDS) and "toe" not in n}
        ankles = []
        for j in sorted(cands):
            p, inside = int(skeleton.parents[j]), False
            while p >= 0:
                inside |= p in cands
                p = int(skeleton.parents[p])
            if not inside:
                ankles.append(j)
        if not ankles:
            raise IKError("no foot joints found by name (foot, ankle): name them with feet=")
    out = []
    kids = skeleton.child_lists
    for a in ankles:
        toe, queue = None, list(kids[a])
        while queue and toe is None:
            q = queue.pop(0)
            if any(w in names[q] for w in _TOE_WORDS):
                toe = q
            queue.extend(kids[q])
        out.append((a, toe))
    return out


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
    lift: float  # metres a joint may rise within a contact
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
                "height_reference": "above each joint's 1st-percentile height in the clip",
                "speed_m_per_s": self.speed,
                "median_filter_s": self.window,
                "lift_m": self.lift,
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
    """Speed of points ``(F, K, 3)`` per frame ``(F, K)`` in units per second (central differences)."""
    if len(positions) < 2:
        return np.zeros(positions.shape[:-1])
    return np.linalg.norm(np.gradient(positions, axis=0), axis=-1) * fps


def detect_contacts(
    motion: Motion,
    joints: Sequence[JointRef] | None = None,
    *,
    height: float = 0.05,
    speed: float = 0.4,
    window: float = 0.1,
    lift: float = 0.01,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
    pose: WorldPose | None = None,
) -> Contacts:
    """Ground contacts of the feet (ankles and toes, found by name) or of ``joints``.

    A joint touches the ground in frames where it is less than ``height`` metres above its
    planted level and slower than ``speed`` m/s, after a median filter of ``window`` seconds; each
    contact then keeps only the frames within ``lift`` metres of its lowest point (a heel rising
    off the ground has left it, however slowly it moves), and contacts shorter than ``window`` go.
    """
    from scipy.ndimage import median_filter  # imported when used: scipy.ndimage is slow to import

    skel = motion.skeleton
    if joints is None:
        idx = [j for a, t in find_feet(skel) for j in (a, t) if j is not None]
    else:
        idx = [joint_index(skel, j) for j in joints]
    axis = up_axis(motion, up)
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(motion, axis).metres_per_unit
    pos = (motion.world() if pose is None else pose).positions[:, idx]
    h = pos[..., axis.axis] * axis.sign
    levels = np.percentile(h, 1, axis=0) if len(h) else np.zeros(len(idx))
    low = (h - levels) * mpu < height
    slow = joint_speeds(pos, motion.fps) * mpu < speed
    contact = low & slow
    if len(contact):
        contact = (
            median_filter(contact.astype(np.uint8), size=(_median_frames(motion.fps, window), 1), mode="nearest") > 0
        )
        # a contact lasts while the joint is down: from the strike to the lift-off, within `lift` of its lowest
        for k in range(contact.shape[1]):
            for a, b in runs(contact[:, k]):
                hk = (h[a:b, k] - h[a:b, k].min()) * mpu
                down = np.flatnonzero(hk <= lift)
                contact[a : a + down[0], k] = False
                contact[a + down[-1] + 1 : b, k] = False
            for a, b in runs(contact[:, k]):  # what is left of a contact shorter than the filter is flicker
                if (b - a) < window * motion.fps:
                    contact[a:b, k] = False
    return Contacts(
        tuple(skel.names[j] for j in idx), contact, levels, axis, mpu, height, speed, window, lift, tuple(idx)
    )
