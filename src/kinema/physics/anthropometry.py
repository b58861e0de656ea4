"""Segment masses and inertias of the human body: de Leva (1996), Table 4.

P. de Leva, "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
Journal of Biomechanics 29(9):1223-1230, 1996, Table 4 (the upper half: the segments
defined between joint centres). Per segment and sex: the mass as a percentage of the body's
mass, the centre of mass as a percentage of the segment's length from its proximal end, and
the radii of gyration about the sagittal, transverse and longitudinal axes as percentages of
its length. Head means head and neck; the limbs are counted once per side.

BVH joints are mapped to those segments by their body roles (:func:`classify`); a segment a
skeleton lacks gives its share to the others in proportion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.roles import find_roles
from ..skeleton import Skeleton


@dataclass(frozen=True)
class Segment:
    """One row of de Leva's Table 4 (percentages as fractions)."""

    mass: float  # of the body's mass (one side, for the limbs)
    com: float  # from the proximal joint, of the segment's length
    sagittal: float  # radii of gyration, of the segment's length
    transverse: float
    longitudinal: float


SIDES = {"head": 1, "trunk": 1}  # every other segment is there twice, left and right

DE_LEVA_1996: dict[str, dict[str, Segment]] = {
    "male": {
        "head": Segment(0.0694, 0.5976, 0.362, 0.376, 0.312),
        "trunk": Segment(0.4346, 0.4486, 0.372, 0.347, 0.191),
        "upper_arm": Segment(0.0271, 0.5772, 0.285, 0.269, 0.158),
        "forearm": Segment(0.0162, 0.4574, 0.276, 0.265, 0.121),
        "hand": Segment(0.0061, 0.7900, 0.628, 0.513, 0.401),
        "thigh": Segment(0.1416, 0.4095, 0.329, 0.329, 0.149),
        "shank": Segment(0.0433, 0.4459, 0.255, 0.249, 0.103),
        "foot": Segment(0.0137, 0.4415, 0.257, 0.245, 0.124),
    },
    "female": {
        "head": Segment(0.0668, 0.5894, 0.330, 0.359, 0.318),
        "trunk": Segment(0.4257, 0.4151, 0.357, 0.339, 0.171),
        "upper_arm": Segment(0.0255, 0.5754, 0.278, 0.260, 0.148),
        "forearm": Segment(0.0138, 0.4559, 0.261, 0.257, 0.094),
        "hand": Segment(0.0056, 0.7474, 0.531, 0.454, 0.335),
        "thigh": Segment(0.1478, 0.3612, 0.369, 0.364, 0.162),
        "shank": Segment(0.0481, 0.4416, 0.271, 0.267, 0.093),
        "foot": Segment(0.0129, 0.4014, 0.299, 0.279, 0.139),
    },
}

# the de Leva segment whose bone starts at each role's joint (the clavicle is the trunk's; the head
# segment is the head and neck)
_ROLE_SEGMENTS = {
    "neck": "head",
    "head": "head",
    "upper_arm": "upper_arm",
    "forearm": "forearm",
    "hand": "hand",
    "thigh": "thigh",
    "shin": "shank",
    "foot": "foot",
    "toe": "foot",
}


def classify(skeleton: Skeleton) -> tuple[str, ...]:
    """The de Leva segment of the bone each joint carries.

    A joint with a body role (:func:`kinema.body.find_roles`) starts that role's segment (the thigh
    role the thigh, the shin the shank ...); every other joint carries its parent's segment
    (twist bones their limb's, fingers their hand's, toes their foot's), and a joint with no role
    above it the trunk (the hips, the spine, the clavicles, CMU's ``LHipJoint``).
    """
    start = {}
    for role, j in find_roles(skeleton).joints.items():
        part = role.removeprefix("left_").removeprefix("right_")
        if part in _ROLE_SEGMENTS:
            start[j] = _ROLE_SEGMENTS[part]
    out: list[str] = []
    for j, p in enumerate(skeleton.parents.tolist()):
        out.append(start.get(j, out[p] if p >= 0 else "trunk"))
    return tuple(out)


def segment_masses(segments: tuple[str, ...], weights: np.ndarray, total: float, table: str = "male") -> np.ndarray:
    """Each joint's mass: its segment's share of ``total`` split among the segment's joints by ``weights``.

    Shares come from de Leva's table (the limbs twice, one per side); segments no joint carries
    give theirs to the others in proportion, so the masses always sum to ``total``.
    """
    rows = DE_LEVA_1996[table]
    present = sorted(set(segments))
    share = {s: rows[s].mass * SIDES.get(s, 2) for s in present}
    norm = sum(share.values())
    seg = np.array(segments)
    masses = np.zeros(len(segments))
    for s in present:
        members = seg == s
        w = weights[members]
        masses[members] = total * share[s] / norm * (w / w.sum() if w.sum() > 0 else np.full(len(w), 1 / len(w)))
    return masses * (total / masses.sum())
