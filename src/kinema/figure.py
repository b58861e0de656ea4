"""The figure a skeleton makes in the world: which way is up, how tall it stands, what unit it is in.

BVH files do not say which axis points up or what their lengths measure. kinema guesses
both here, once, and every part of it (``kinema info``, the viewer and renders, editing)
uses these guesses; a caller that knows better passes its own :class:`UpAxis` or scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body.ground import Y_UP, Z_UP, UpAxis
from .body.roles import SIDES, Roles, find_roles
from .kinematics import WorldPose
from .motion import Motion
from .skeleton import Skeleton

__all__ = ["Y_UP", "Z_UP", "Units", "UpAxis", "figure_height", "guess_units", "guess_up_axis", "up_axis"]


_SAMPLES = 16  # frames looked at for where the figure stands
_UPRIGHT = 0.5  # cosine: a rest pose stands upright when its torso lines up with its legs within 60 degrees
_CONTACT = 0.05  # End Sites this close (a fraction of the figure's size) to its lowest plane touch it
_FLOOR = 0.04  # a point this close (a fraction of the figure's size) to the floor touches it


def _ends(roles: Roles) -> tuple[int | None, list[int]]:
    """The figure's top (its head, else neck, chest, spine) and its feet (feet and toes) by role."""
    top = next((roles[r] for r in ("head", "neck", "chest", "spine") if r in roles), None)
    feet = [roles[f"{s}_{r}"] for s in SIDES for r in ("foot", "toe") if f"{s}_{r}" in roles]
    return top, feet


def _axis_of(direction: np.ndarray) -> UpAxis:
    """The signed coordinate axis nearest ``direction`` (+Y for a zero vector)."""
    if not np.any(direction):
        return Y_UP
    axis = int(np.argmax(np.abs(direction)))
    return UpAxis(axis, 1 if direction[axis] > 0 else -1)


def _ground_contact(rest: WorldPose) -> UpAxis | None:
    """The signed axis whose lowest plane three End Sites or more touch, more than any other
    axis's (a creature standing on its legs), or None."""
    points, ends = rest.points(), rest.end_positions
    if len(points) < 2:
        return None
    size = float(np.ptp(points, axis=0).max())
    lowest = np.concatenate([points, -points], axis=1).min(axis=0)  # along +X +Y +Z -X -Y -Z
    touching = np.sum(np.concatenate([ends, -ends], axis=1) <= lowest + _CONTACT * size, axis=0)
    best = int(np.argmax(touching))
    if touching[best] < 3 or np.sum(touching == touching[best]) > 1:
        return None
    return UpAxis(best % 3, 1 if best < 3 else -1)


def _extent(rest: WorldPose) -> UpAxis:
    """The axis along which the rest pose extends most, pointing from the root into the figure."""
    points = rest.points()
    if len(points) < 2:
        return Y_UP
    axis = int(np.argmax(np.ptp(points, axis=0)))
    return UpAxis(axis, -1 if points[:, axis].mean() < rest.positions[0, axis] else 1)


def _sample_points(motion: Motion) -> tuple[np.ndarray, np.ndarray]:
    """World positions of joints ``(K, J, 3)`` and End Sites ``(K, E, 3)`` at up to
    ``_SAMPLES`` evenly spaced frames (the rest pose alone for a motion without frames)."""
    if motion.num_frames == 0:
        rest = motion.skeleton.rest_world()
        return rest.positions[None], rest.end_positions[None]
    frames = np.unique(np.linspace(0, motion.num_frames - 1, min(_SAMPLES, motion.num_frames)).round().astype(int))
    pose = motion[frames].world()
    return pose.positions, pose.end_positions


def _floor_spread(points: np.ndarray, up: UpAxis) -> float:
    """How much the lowest point of postures ``(K, N, 3)`` moves up and down if ``up`` is up: the
    range of their lowest heights from the 10th to the 90th percentile, as a share of the
    figure's size. On the real floor it stays put (a foot on the ground in every step); along
    another axis it follows the path or the swing of a limb."""
    heights = (points[..., up.axis] * up.sign).min(axis=1)
    size = float(np.median(np.ptp(points, axis=1).max(axis=1))) or 1.0
    return float(np.percentile(heights, 90) - np.percentile(heights, 10)) / size


def guess_up_axis(motion: Motion) -> UpAxis:
    """The signed axis that points up in ``motion``'s world: from the figure's feet to its head.

    The figure's top (head, else neck, chest, spine) and feet (feet and toes) are its body roles
    (:func:`kinema.body.find_roles`: by name, else by the hierarchy). The first of these that applies:

    1. A posture *stands* when every foot is on the other side of the hips from the top. Up is
       the feet-to-top direction of the rest pose if it stands, else the mean one of the frames
       that stand among up to 16 spread over the clip (LAFAN1's and Bandai-Namco's rest poses lay
       every bone along +X, their frames stand). Where the rest pose and the frames stand on
       different axes, the motion decides: the axis on whose floor more separate patches of the
       figure rest over the frames (a figure that lies on its back, as opencollar's, touches its
       floor with its head, back, arms and heels; one that walks upright touches it with its feet,
       while on the other axis it would hang face down in the air, swinging its legs through the
       floor). A rest pose that stands with its torso more than 60 degrees off the line of its
       legs is an animal's on four legs, not a person's T- or A-pose: this rule is skipped.
    2. Ground contact: the axis on whose floor the figure stands on its limbs over the frames, the
       tips of limbs that hang down to it touching it clearly more often than any other axis's floor
       (an animal on four legs walking); else the axis whose lowest plane three End Sites or more
       of the rest pose touch, more than any other axis's (a crab, a rest pose without frames).
    3. The roles tell one end (a pair of legs, a spine and neck): from the feet to the root, or
       from the root to the top, in the rest pose.
    4. The axis of the rest pose's greatest extent, from the root into the figure.
    """
    skeleton = motion.skeleton
    rest = skeleton.rest_world()
    roles = find_roles(skeleton)
    top, feet = _ends(roles)
    points = _sample_points(motion)
    all_points = np.concatenate(points, axis=1)
    if top is not None and feet:
        hips = roles.joints.get("hips", _common_ancestor(skeleton, [top, *feet]))
        standing, upright = _standing(rest.positions[None], top, feet, hips)
        if not len(standing) or upright.all():
            from_frames, _ = _standing(points[0], top, feet, hips)
            candidates = [_axis_of(_mean_direction(d)) for d in (standing, from_frames) if len(d)]
            if len(candidates) == 2 and candidates[0] != candidates[1] and motion.num_frames:
                rest_spread, frame_spread = (_floor_spread(all_points, c) for c in candidates)
                agree = sum(_axis_of(d) == candidates[1] for d in from_frames)
                steady = 4 * agree >= 3 * len(points[0])  # three frames in four stand on that axis
                candidates = candidates[1:] if steady and frame_spread < 0.5 * rest_spread else candidates[:1]
            if candidates:
                return candidates[0]
    contact = _contact_from(motion, all_points) if motion.num_frames else None
    contact = contact or _ground_contact(rest)
    if contact is not None:
        return contact
    if top is not None:
        return _axis_of(rest.positions[top] - rest.positions[0])
    if feet:
        return _axis_of(rest.positions[0] - rest.positions[feet].mean(axis=0))
    return _extent(rest)


def _standing(positions: np.ndarray, top: int, feet: list[int], hips: int) -> tuple[np.ndarray, np.ndarray]:
    """Feet-to-top vectors of the postures ``(K, J, 3)`` that stand (see :func:`guess_up_axis`), and
    whether each of those stands upright (its torso within 60 degrees of its legs' line)."""
    head, soles, middle = positions[:, top], positions[:, feet], positions[:, hips]
    apart = np.all(np.einsum("ki,kfi->kf", head - middle, soles - middle[:, None]) < 0, axis=1)
    torso, legs = head - middle, middle - soles.mean(axis=1)
    norms = np.linalg.norm(torso, axis=1) * np.linalg.norm(legs, axis=1)
    upright = np.einsum("ki,ki->k", torso, legs) > _UPRIGHT * norms
    return (head - soles.mean(axis=1))[apart], upright[apart]


def _mean_direction(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.sum(vectors / np.where(length > 0, length, 1.0), axis=0)


def _common_ancestor(skeleton: Skeleton, joints: list[int]) -> int:
    """The deepest joint above (or at) every one of ``joints``."""
    chains = [skeleton.chain(j) for j in joints]
    common = chains[0][0]
    for links in zip(*chains):
        if len(set(links)) > 1:
            break
        common = links[0]
    return common


def _limb_tips(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """The tips of the figure's limbs as indices into :meth:`WorldPose.points` (End Sites, and
    leaf joints without one), and for each the joint its limb hangs from: the nearest joint
    above it where the hierarchy branches (or the root)."""
    n = len(skeleton)
    has_site = np.zeros(n, bool)
    has_site[skeleton.end_parents] = True
    leaves = [j for j in range(n) if not skeleton.child_lists[j] and not has_site[j]]
    tips = [*leaves, *(n + np.arange(len(skeleton.end_parents)))]
    owners = [*leaves, *skeleton.end_parents.tolist()]
    bases = []
    for j in owners:
        above = skeleton.ancestors(j)
        bases.append(next((a for a in above if len(skeleton.child_lists[a]) >= 2), above[-1] if above else j))
    return np.array(tips, dtype=np.int64), np.array(bases, dtype=np.int64)


def _contact_from(motion: Motion, postures: np.ndarray) -> UpAxis | None:
    """The axis on whose floor the figure stands on its limbs: on average over the postures
    ``(K, J + E, 3)``, one and a half limb tips or more touch the floor (within 4% of the figure's
    size of where most postures' lowest tip is) while their limb hangs down to it from a fifth of
    the figure's size above, at least twice as many as on any other axis; or None."""
    tips, bases = _limb_tips(motion.skeleton)
    if len(tips) < 2:
        return None
    size = float(np.median(np.ptp(postures, axis=1).max(axis=1))) or 1.0
    counts = []
    for axis in range(3):
        for sign in (1, -1):
            h = postures[..., axis] * sign
            floor = np.percentile(h[:, tips].min(axis=1), 10)
            down = (h[:, tips] <= floor + _FLOOR * size) & (h[:, bases] - h[:, tips] >= 0.2 * size)
            counts.append(float(down.sum(axis=1).mean()))
    order = np.argsort(counts)[::-1]
    best, second = counts[order[0]], counts[order[1]]
    if best >= 1.5 and best >= 2 * second:
        return UpAxis(int(order[0]) // 2, 1 if order[0] % 2 == 0 else -1)
    return None


def up_axis(motion: Motion, up: UpAxis | str | None = None) -> UpAxis:
    """``up`` as an :class:`UpAxis`, or :func:`guess_up_axis` of ``motion`` when it is None or ``"auto"``."""
    if up is None or (isinstance(up, str) and up.strip().lower() == "auto"):
        return guess_up_axis(motion)
    return UpAxis.parse(up)


def figure_height(motion: Motion, up: UpAxis | str | None = None) -> float:
    """How tall the figure stands along ``up`` (guessed when omitted), in file units.

    The larger extent of the rest pose and of the first frame (joints and End Sites):
    the first frame counts for files whose rest pose lies down, the rest pose for clips
    that start crouched, sitting or lying.
    """
    up = up_axis(motion, up)
    rest = motion.skeleton.rest_world()
    heights = [np.ptp(rest.points()[:, up.axis]) if rest.points().size else 0.0]
    if motion.num_frames:
        heights.append(np.ptp(motion[0].world().points()[0, :, up.axis]))
    return float(max(heights))


@dataclass(frozen=True)
class Units:
    """A length unit: its name (``"centimetres"``, ..., or ``"unknown"``) and metres per unit."""

    name: str
    metres_per_unit: float


# units a file may measure in, with metres per unit; a person's height picks one (the windows
# below do not overlap: neighbouring units differ by more than 2.2 / 1.2)
_UNITS = (
    ("millimetres", 0.001),
    ("centimetres", 0.01),
    ("inches", 0.0254),
    ("decimetres", 0.1),  # MakeHuman
    ("metres", 1.0),
)
PERSON_HEIGHT = 1.7  # metres: the height an unknown unit is scaled to
_PERSON = (1.2, 2.2)  # metres: the heights a unit must give the figure to be believed


def guess_units(motion: Motion, up: UpAxis | str | None = None) -> Units:
    """The length unit of ``motion``'s file, guessed from the figure's height (:func:`figure_height`).

    The unit that makes the figure a person's height, 1.2 to 2.2 m (at most one does). A figure
    under 1.2 units tall is in metres: in any other unit it would stand under 12 cm (a crab, a
    child). Otherwise the unit is ``"unknown"`` (CMU's converted files stand about 25 units tall,
    a Mixamo rig 392) and the scale the one that makes the figure 1.7 m tall.
    """
    height = figure_height(motion, up)
    for name, metres in _UNITS:
        if _PERSON[0] <= height * metres <= _PERSON[1]:
            return Units(name, metres)
    if 0 < height < _PERSON[0]:
        return Units("metres", 1.0)
    return Units("unknown", PERSON_HEIGHT / height if height > 0 else 1.0)
