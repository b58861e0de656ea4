"""Body roles: which joint of a skeleton is the hips, the head, the left foot ...

The roles (:data:`ROLES`) are the trunk (``hips``, ``spine``, ``chest``, ``neck``, ``head``) and,
on each side, the arm (``shoulder``, ``upper_arm``, ``forearm``, ``hand``) and the leg (``thigh``,
``shin``, ``foot``, ``toe``). ``shoulder`` is the clavicle; ``foot`` the ankle joint; ``toe`` the
joint at the ball of the foot.

:func:`find_roles` reads the body plan from the hierarchy first, then labels it from the names:

1. **Topology.** Each joint's *reach* is the longest chain of links below it (OFFSET lengths, End
   Sites included). A *limb* of a joint is a child whose link and reach make at least a quarter of
   the figure's (a leg, an arm, the trunk; never a finger, a toe or an eye). From the root down,
   the first joint with two limbs or more is the **hips**: the two limbs most alike in reach are the
   legs, and the one that branches again is the spine (a rig whose legs hang from a joint of their
   own below the pelvis, as MakeHuman's, is read the same way). Up the spine, the first joint with
   limbs again is the **chest**: the two most alike are the arms; the rest, or the longest child
   left, is the neck. Each limb's joints are followed from where it leaves the trunk to its tip.
2. **Names.** Along each limb, the roles are given in order (thigh before shin before foot before
   toe; shoulder, upper arm, forearm, hand) to the joints whose names say them best
   (:mod:`kinema.body.names`: every naming scheme of the BVH corpus, SMPL, Mixamo, MotionBuilder
   and HumanIK, Xsens, Noitom, mocopi, MakeHuman, GAMES-105, UE and Rigify). Sides come from the
   names (``Left``, ``r``, ``_L``, ``.R``).
3. **Topology again, where the names say nothing:** the thigh and shin are the two consecutive
   links alike and longest; the hand is where the fingers branch; a side is left when it lies
   along ``up x forward`` (up from the hips to the head, forward along the toes, else the knees).

A role a skeleton does not have is absent. The caller can give any role (``given``: role to joint
name, or to ``None`` for none); :meth:`Roles.summary` says how each was found.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType

import numpy as np

from ..errors import JointError, RoleError, suggest
from ..motion import Motion
from ..skeleton import Skeleton
from . import names as _names

TRUNK = ("hips", "spine", "chest", "neck", "head")
ARM = ("shoulder", "upper_arm", "forearm", "hand")
LEG = ("thigh", "shin", "foot", "toe")
SIDES = ("left", "right")
ROLES = TRUNK + tuple(f"{s}_{r}" for s in SIDES for r in ARM + LEG)
_LIMB_SHARE = 0.25  # a limb's link and reach, as a share of the figure's reach


@dataclass(frozen=True)
class Roles:
    """The joint of each role a skeleton has (indices), and how each was found.

    ``how[role]`` is ``"name"`` (its name says it), ``"topology"`` (its place in the hierarchy),
    or ``"given"``. ``plan`` is what the hierarchy showed: ``"humanoid"`` (legs, spine, arms),
    ``"legs"``, ``"trunk"``, or ``"names"`` (no body plan: the names alone).
    """

    joint_names: tuple[str, ...]
    joints: Mapping[str, int]
    how: Mapping[str, str]
    plan: str
    notes: tuple[str, ...] = field(default=())

    def __contains__(self, role: object) -> bool:
        return role in self.joints

    def __getitem__(self, role: str) -> int:
        """The joint of ``role``; a :class:`~kinema.errors.RoleError` when the skeleton has none."""
        if role not in self.joints:
            if role not in ROLES:
                raise RoleError(f"no role {role!r}{suggest(role, ROLES)}: the roles are {', '.join(ROLES)}")
            raise RoleError(f"no {role.replace('_', ' ')} found: give it as {role}=JOINT")
        return self.joints[role]

    def get(self, role: str, default: int | None = None) -> int | None:
        """The joint of ``role``, or ``default`` when the skeleton has none."""
        return self.joints.get(role, default)

    def name(self, role: str) -> str:
        """The name of ``role``'s joint."""
        return self.joint_names[self[role]]

    @property
    def feet(self) -> list[tuple[int, int | None]]:
        """``(foot, toe)`` of each side that has a foot, left first (``toe`` None when it has none)."""
        return [(self.joints[f"{s}_foot"], self.joints.get(f"{s}_toe")) for s in SIDES if f"{s}_foot" in self.joints]

    def summary(self) -> dict:
        """Every role found, its joint and how, in :data:`ROLES` order; with the plan and notes."""
        return {
            "plan": self.plan,
            "roles": {
                role: {"joint": self.joint_names[j], "how": self.how[role]}
                for role in ROLES
                if (j := self.joints.get(role)) is not None
            },
            "missing": [role for role in ROLES if role not in self.joints],
            "notes": list(self.notes),
        }


def find_roles(body: Skeleton | Motion, given: Mapping[str, str | None] | None = None) -> Roles:
    """The roles of ``body``'s skeleton (see the module's description).

    ``body`` is a skeleton, or a motion whose frames stand in for a rest pose that lies flat (every
    bone along one axis, as LAFAN1's) when a side must be told by geometry. ``given`` maps roles to
    joint names (``None``: the skeleton has no such joint); they take the place of what is found.
    """
    skeleton = body.skeleton if isinstance(body, Motion) else body
    if not given and (not isinstance(body, Motion) or not lies_flat(skeleton)):
        return _skeleton_roles(skeleton)  # the frames are not needed: found once per skeleton
    given = dict(given or {})
    for role, joint in given.items():
        if role not in ROLES:
            raise RoleError(f"no role {role!r}{suggest(role, ROLES)}: the roles are {', '.join(ROLES)}")
        if joint is not None and joint not in skeleton.names:
            raise JointError(f"{role}={joint}: no joint named {joint!r}{suggest(joint, skeleton.names)}")
    finder = _Finder(skeleton, body if isinstance(body, Motion) else None)
    joints, how = finder.find()
    for role, joint in given.items():
        joints.pop(role, None)
        how.pop(role, None)
        if joint is not None:
            joints[role], how[role] = skeleton.index(joint), "given"
    return Roles(skeleton.names, MappingProxyType(joints), MappingProxyType(how), finder.plan, tuple(finder.notes))


@lru_cache(maxsize=64)
def body_joint(body: Skeleton | Motion) -> int:
    """The joint that carries the character: the first root, or below it while a lone child has position
    channels of its own. Rigs such as Bandai-Namco's put a static ``joint_Root`` on the floor above
    ``Hips``; the hips (with position channels of their own) are then the body joint."""
    skel = body.skeleton if isinstance(body, Motion) else body
    with_position = set(skel.position_channels[0].tolist())
    j = int(skel.roots[0])
    while True:
        children = np.flatnonzero(skel.parents == j)
        if len(children) != 1 or int(children[0]) not in with_position:
            return j
        j = int(children[0])


@lru_cache(maxsize=64)
def _skeleton_roles(skeleton: Skeleton) -> Roles:
    finder = _Finder(skeleton, None)
    joints, how = finder.find()
    return Roles(skeleton.names, MappingProxyType(joints), MappingProxyType(how), finder.plan, tuple(finder.notes))


def lies_flat(skeleton: Skeleton) -> bool:
    """Whether the rest pose lies along a line (every bone along one axis), so only frames can
    tell a side by geometry."""
    spans = np.sort(np.ptp(skeleton.rest_world().positions, axis=0))
    return bool(spans[1] < 0.05 * max(spans[2], 1e-12))


class _Finder:
    """One skeleton's body plan, found in the phases :func:`find_roles` describes."""

    def __init__(self, skeleton: Skeleton, motion: Motion | None) -> None:
        self.skeleton = skeleton
        self.motion = motion
        self.kids = skeleton.child_lists
        self.link = np.linalg.norm(skeleton.offsets, axis=1)
        self.reach = _reach(skeleton, self.link)
        # a branch of helpers only (IK targets, twist bones) is never a limb
        extra = np.array([_names.is_extra(n) for n in skeleton.names], bool)
        self.helper = extra.copy()
        for j in range(len(skeleton) - 1, 0, -1):
            p = skeleton.parents[j]
            if p >= 0 and not self.helper[j]:
                self.helper[p] = False
        self.helper &= extra
        self.plan = "names"
        self.notes: list[str] = []
        self.joints: dict[str, int] = {}
        self.how: dict[str, str] = {}

    # -- topology -------------------------------------------------------------------------------
    def branch(self, child: int) -> float:
        return float(self.link[child] + self.reach[child])

    def limbs(self, joint: int, scale: float | None = None) -> list[int]:
        """The children of ``joint`` that lead to a limb: at least a quarter of ``scale`` (by
        default, of ``joint``'s own reach) in link and reach."""
        share = _LIMB_SHARE * (self.reach[joint] if scale is None else scale)
        return [c for c in self.kids[joint] if self.branch(c) >= share and not self.helper[c]]

    def down_to_branching(self, joint: int, scale: float | None = None) -> int:
        """From ``joint`` down its one limb at a time to the first joint with no limb or several."""
        while len(found := self.limbs(joint, scale)) == 1:
            joint = found[0]
        return joint

    def branches(self, joint: int, scale: float) -> bool:
        """Whether some joint of ``joint``'s subtree has two limbs of ``scale`` or more (an arm does
        not, nor a leg; the trunk does)."""
        return any(len(self.limbs(j, scale)) >= 2 for j in self.skeleton.subtree(joint))

    def path(self, joint: int) -> list[int]:
        """From ``joint`` down its longest chain to a tip."""
        out = [joint]
        while self.kids[out[-1]]:
            out.append(max(self.kids[out[-1]], key=lambda c: (self.branch(c), -c)))
        return out

    def pair(self, limbs: Sequence[int], scale: float) -> tuple[int, int] | None:
        """The two limbs most alike in reach (within 15%) that do not branch again, or None."""
        single = [c for c in limbs if not self.branches(c, scale)]
        pairs = [
            (abs(self.branch(a) - self.branch(b)) / max(self.branch(a), self.branch(b), 1e-12), a, b)
            for i, a in enumerate(single)
            for b in single[i + 1 :]
        ]
        if not pairs:
            return None
        d, a, b = min(pairs)
        return (a, b) if d <= 0.15 else None

    def trunk(self) -> tuple[int, tuple[int, int], int | None] | None:
        """The hips, their two legs and the spine's first joint (None for a rig of legs alone),
        or None when the hierarchy shows no pair of legs."""
        root = int(max(self.skeleton.roots, key=lambda r: self.reach[r]))
        hips = self.down_to_branching(root)
        figure = float(self.reach[hips])
        limbs = self.limbs(hips)
        if figure <= 0 or len(limbs) < 2:
            return None
        legs = self.pair(limbs, figure)
        if legs is not None:
            rest = [c for c in limbs if c not in legs]
            if len(rest) > 2:
                return None  # many legs: no biped (a crab, a spider)
            if len(rest) == 2:
                self.notes.append("a limb besides the legs and the spine at the hips (a tail?)")
            return hips, legs, (max(rest, key=self.branch) if rest else None)
        if len(limbs) == 2:  # legs on a joint of their own (MakeHuman's Hips below Root)
            for a, b in (limbs, limbs[::-1]):
                low = self.down_to_branching(a, figure)
                below = self.limbs(low, figure)
                if len(below) == 2 and (legs := self.pair(below, figure)) is not None:
                    return hips, legs, b
        return None

    def find(self) -> tuple[dict[str, int], dict[str, str]]:
        found = self.trunk()
        if found is None:
            self.notes.append("no pair of legs in the hierarchy: roles from the names alone")
            self.by_names()
            return self.joints, self.how
        hips, legs, spine = found
        figure = float(self.reach[hips])
        self.set("hips", hips, "topology")
        self.plan = "legs"
        leg_paths = [self.path(c) for c in legs]
        arm_paths: list[list[int]] = []
        head_path: list[int] = []
        if spine is not None:
            self.plan = "trunk"
            chest = self.down_to_branching(spine, figure)
            self.set("spine", spine, "topology")
            self.set("chest", chest, "topology")
            if _names.score(self.skeleton.names[chest], "neck"):  # 3ds Max Biped hangs the arms from its neck
                self.set("neck", chest, "name")
            above = self.limbs(chest, figure)
            arms = self.pair(above, figure) if len(above) >= 2 else None
            if arms is not None:
                self.plan = "humanoid"
                arm_paths = [self.path(c) for c in arms]
                rest = [c for c in self.kids[chest] if c not in arms]
                head_path = self.path(max(rest, key=self.branch)) if rest else []
            else:
                head_path = self.path(chest)[1:]
        left, right = self.sides(leg_paths, arm_paths, head_path, hips)
        self.label(leg_paths[left], "left", LEG)
        self.label(leg_paths[right], "right", LEG)
        if arm_paths:
            order = self.arm_sides(arm_paths, leg_paths[left], leg_paths[right], hips, head_path)
            self.label(arm_paths[order[0]], "left", ARM)
            self.label(arm_paths[order[1]], "right", ARM)
        if head_path:
            self.label_head(head_path)
        return self.joints, self.how

    # -- names ----------------------------------------------------------------------------------
    def set(self, role: str, joint: int, how: str) -> None:
        self.joints[role], self.how[role] = int(joint), how

    def side_of(self, path: Sequence[int]) -> int:
        """The side the names along a limb say (+1 left, -1 right, 0 neither or both)."""
        total = sum(_names.side(self.skeleton.names[j]) for j in path)
        return int(np.sign(total))

    def sides(self, legs: list[list[int]], arms: list[list[int]], head: list[int], hips: int) -> tuple[int, int]:
        """Which leg path is the left one (by names, else by geometry): ``(left, right)`` indices."""
        named = [self.side_of(p) for p in legs]
        if named[0] and named[0] == -named[1]:
            return (0, 1) if named[0] > 0 else (1, 0)
        frame = _Geometry(self, hips, legs, head)
        left = frame.left_of(legs[0], legs[1])
        if left is None:
            self.notes.append("left and right told apart by neither names nor geometry: legs in hierarchy order")
            return 0, 1
        self.notes.append("left and right told by geometry (up x forward)")
        return (0, 1) if left else (1, 0)

    def arm_sides(
        self, arms: list[list[int]], left_leg: list[int], right_leg: list[int], hips: int, head: list[int]
    ) -> tuple[int, int]:
        """``(left, right)`` indices of the arm paths: by names, else on the left leg's side."""
        named = [self.side_of(p) for p in arms]
        if named[0] and named[0] == -named[1]:
            return (0, 1) if named[0] > 0 else (1, 0)
        frame = _Geometry(self, hips, [left_leg, right_leg], head)
        pos = frame.positions
        lateral = pos[left_leg].mean(axis=0) - pos[right_leg].mean(axis=0)
        d = pos[arms[0]].mean(axis=0) - pos[arms[1]].mean(axis=0)
        return (0, 1) if float(d @ lateral) >= 0 else (1, 0)

    def label(self, path: list[int], side: str, roles: Sequence[str], fill: bool = True) -> None:
        """Give ``roles`` in order to the joints of a limb ``path``: by names, then (``fill``) by place."""
        names = self.skeleton.names
        scores = np.array([[_names.score(names[j], r) for r in roles] for j in path])
        placed = _ordered(scores)
        if not fill:
            how = "name"
        elif all(p is None for p in placed):
            placed = self.by_place(path, roles)
            how = "topology"
        else:
            placed = _fill(placed, [_names.is_extra(names[j]) for j in path], self.tip_mask(path))
            how = "name"
        for k, (role, at) in enumerate(zip(roles, placed)):
            if at is not None:
                self.set(f"{side}_{role}", path[at], how if scores[at, k] > 0 else "topology")

    def outgoing(self, path: Sequence[int], i: int) -> float:
        """The length of the link below ``path[i]``: to the next joint, or to its longest End Site."""
        if i + 1 < len(path):
            return float(self.link[path[i + 1]])
        sites = self.skeleton.end_offsets[self.skeleton.end_parents == path[i]]
        return float(np.linalg.norm(sites, axis=1).max()) if len(sites) else 0.0

    def tip_mask(self, path: Sequence[int]) -> list[bool]:
        """Joints of a path that are only a tip: a leaf with no End Site and no rotation."""
        skel = self.skeleton
        has_site = set(skel.end_parents.tolist())
        return [not self.kids[j] and j not in has_site and not skel.rotation_orders[j] for j in path]

    def by_place(self, path: list[int], roles: Sequence[str]) -> list[int | None]:
        """Roles along a limb whose names say nothing: the two long links alike (thigh and shin,
        upper arm and forearm), or, for an arm, the hand where the fingers branch."""
        usable = [i for i, tip in enumerate(self.tip_mask(path)) if not tip]
        if len(usable) < 2:
            return [None] * len(roles)
        links = [float(self.link[path[i + 1]]) if i + 1 < len(path) else 0.0 for i in usable]
        if roles == ARM:
            branching = [i for i in usable if len(self.kids[path[i]]) >= 2]
            if branching and branching[0] >= 2:
                hand = branching[0]
                return [hand - 3 if hand >= 3 else None, hand - 2, hand - 1, hand]
        best = max(range(len(usable) - 1), key=lambda k: (2 * min(links[k], links[k + 1]), -k))
        first = usable[best]
        before = [first - 1] if first >= 1 else [None]
        after = [i if i < len(path) and i in usable else None for i in (first + 2, first + 3)]
        if roles == ARM:
            return [before[0], first, first + 1, after[0]]
        return [first, first + 1, *after]

    def label_head(self, path: list[int]) -> None:
        names = self.skeleton.names
        tips = self.tip_mask(path)
        usable = [i for i, tip in enumerate(tips) if not tip and not _names.is_extra(names[path[i]])]
        if not usable:
            return
        scores = np.array([[_names.score(names[path[i]], r) for r in ("neck", "head")] for i in usable])
        placed = _ordered(scores)
        neck, head = (usable[p] if p is not None else None for p in placed)
        how_head = "name" if head is not None else "topology"
        if head is None:  # the joint with the longest link below it: the skull (a lone "neck" too)
            head = max(usable, key=lambda i: (self.outgoing(path, i), i))
        if neck is None and len(usable) >= 2 and usable[0] < head:
            neck = usable[0]
        self.set("head", path[head], how_head)
        if neck is not None:
            self.set("neck", path[neck], "name" if placed[0] is not None else "topology")

    def by_names(self) -> None:
        """Roles from names alone, for a skeleton with no body plan (a partial rig, a single chain):
        each side's limbs along the chain of its deepest joint named for them; the head by name."""
        skel, names = self.skeleton, self.skeleton.names
        for side_sign, side in ((1, "left"), (-1, "right")):
            for roles in (LEG, ARM):
                hits = [
                    j
                    for j, n in enumerate(names)
                    if _names.side(n) == side_sign and any(_names.score(n, r) for r in roles)
                ]
                if hits:
                    self.label(skel.chain(max(hits, key=lambda j: skel.depths[j])), side, roles, fill=False)
        mid = [j for j, n in enumerate(names) if _names.side(n) == 0]
        hips = [j for j in mid if _names.stem(names[j]) in ("hips", "hip", "pelvis")]
        if hips:
            self.set("hips", min(hips, key=lambda j: skel.depths[j]), "name")
        for role in ("head", "neck"):
            hits = [j for j in mid if _names.score(names[j], role)]
            if hits:
                self.set(role, min(hits, key=lambda j: skel.depths[j]), "name")


class _Geometry:
    """Up and forward of a figure's reference posture, for telling left from right."""

    def __init__(self, finder: _Finder, hips: int, legs: list[list[int]], head: list[int]) -> None:
        self.finder = finder
        self.positions = _reference_positions(finder.skeleton, finder.motion)
        pos = self.positions
        feet = np.array([pos[p[-1]] for p in legs])
        top = pos[head[-1]] if head else None
        up = (top - pos[hips]) if top is not None else (pos[hips] - feet.mean(axis=0))
        self.up = up / (np.linalg.norm(up) or 1.0)
        self.legs = legs

    def forward(self) -> np.ndarray | None:
        """Along the toes (the last link of each leg), else the knees' bend; None if neither shows."""
        pos, up = self.positions, self.up
        toes = [pos[p[-1]] - pos[p[-2]] for p in self.legs if len(p) >= 2]
        bends = [pos[p[len(p) // 2]] - (pos[p[0]] + pos[p[-1]]) / 2 for p in self.legs if len(p) >= 3]
        for vectors in (toes, bends):
            v = np.sum(vectors, axis=0) if vectors else np.zeros(3)
            v = v - (v @ up) * up
            if np.linalg.norm(v) > 1e-6 * (np.abs(pos).max() or 1.0):
                return v / np.linalg.norm(v)
        return None

    def left_of(self, a: list[int], b: list[int]) -> bool | None:
        """Whether path ``a`` lies on the figure's left of path ``b`` (None when unknown)."""
        forward = self.forward()
        if forward is None:
            return None
        d = self.positions[a].mean(axis=0) - self.positions[b].mean(axis=0)
        return bool(d @ np.cross(self.up, forward) > 0)


def _reach(skeleton: Skeleton, link: np.ndarray) -> np.ndarray:
    """The longest chain of links below each joint ``(J,)``, End Sites included."""
    reach = np.zeros(len(skeleton))
    sites = np.linalg.norm(skeleton.end_offsets, axis=1)
    np.maximum.at(reach, skeleton.end_parents, sites)
    for j in range(len(skeleton) - 1, 0, -1):
        p = skeleton.parents[j]
        if p >= 0:
            reach[p] = max(reach[p], link[j] + reach[j])
    return reach


def _reference_positions(skeleton: Skeleton, motion: Motion | None) -> np.ndarray:
    """Joint positions of the rest pose, or of the motion's first frame when the rest pose lies
    along a line (every bone along one axis)."""
    if motion is not None and motion.num_frames and lies_flat(skeleton):
        return motion[0].world().positions[0]
    return skeleton.rest_world().positions


def _ordered(scores: np.ndarray) -> list[int | None]:
    """Positions along a path for each role (columns, in order) that maximise the total score,
    strictly increasing; a role no joint scores for is None. Ties go to the earlier joint."""
    n, m = scores.shape
    # best[i][k]: the best total giving roles k.. to joints i..
    best = np.zeros((n + 1, m + 1))
    for i in range(n - 1, -1, -1):
        for k in range(m - 1, -1, -1):
            take = scores[i, k] + best[i + 1, k + 1] if scores[i, k] > 0 else -1.0
            best[i, k] = max(take, best[i + 1, k], best[i, k + 1])
    out: list[int | None] = [None] * m
    i = k = 0
    while i < n and k < m:
        if scores[i, k] > 0 and scores[i, k] + best[i + 1, k + 1] == best[i, k]:
            out[k], i, k = i, i + 1, k + 1
        elif best[i, k + 1] == best[i, k] and best[i + 1, k] < best[i, k]:
            k += 1
        else:
            i += 1
    return out


def _fill(placed: list[int | None], extra: list[bool], tips: list[bool]) -> list[int | None]:
    """Roles the names left out, in the gaps between the ones they placed: the next usable joint
    after the previous role (or before the next one), when it is free."""
    out = list(placed)
    usable = [not (e or t) for e, t in zip(extra, tips)]
    for k in range(len(out)):
        if out[k] is not None:
            continue
        prev = next((out[q] for q in range(k - 1, -1, -1) if out[q] is not None), None)
        nxt = next((out[q] for q in range(k + 1, len(out)) if out[q] is not None), None)
        lo = 0 if prev is None else prev + 1
        hi = len(usable) if nxt is None else nxt
        free = [i for i in range(lo, hi) if usable[i]]
        if free:
            # with a role placed after the gap, the gap's joint nearest to it; else the first after
            out[k] = free[-1] if nxt is not None and prev is None else free[0]
    return out
