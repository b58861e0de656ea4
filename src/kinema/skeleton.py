"""The skeleton: a static joint hierarchy (the link transformations L).

A skeleton is stored as flat arrays: joint ``names``, a ``parents`` array in
which every parent precedes its children (``-1`` marks a root; several roots
are allowed), each joint's ``offsets`` from its parent in the parent's frame,
and each joint's ``channels`` in file order. End Sites (end effectors' tips)
are flat arrays too: owning joint, offset and the optional name some files give.
Lengths are in the file's own units.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import JointError, suggest
from .kinematics import WorldPose, forward_kinematics

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
CHANNEL_NAMES = POSITION_CHANNELS + ROTATION_CHANNELS


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint hierarchy with offsets, channel layout and End Sites."""

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_parents: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    end_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    end_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "names", tuple(str(n) for n in self.names))
        set_(self, "channels", tuple(tuple(c) for c in self.channels))
        set_(self, "parents", np.asarray(self.parents, dtype=np.int64).reshape(-1))
        set_(self, "offsets", np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3))
        set_(self, "end_parents", np.asarray(self.end_parents, dtype=np.int64).reshape(-1))
        set_(self, "end_offsets", np.asarray(self.end_offsets, dtype=np.float64).reshape(-1, 3))
        end_names = tuple(self.end_names) or ("",) * len(self.end_parents)
        set_(self, "end_names", tuple(str(n) for n in end_names))
        for array in (self.parents, self.offsets, self.end_parents, self.end_offsets):
            array.flags.writeable = False
        n = len(self.names)
        if not (len(self.parents) == len(self.offsets) == len(self.channels) == n):
            raise ValueError("names, parents, offsets and channels must have one entry per joint")
        if len(set(self.names)) != n:
            raise ValueError("joint names must be unique")
        if np.any(self.parents >= np.arange(n)) or np.any(self.parents < -1):
            raise ValueError("every parent must precede its children (parents[j] < j, -1 for a root)")
        if len(self.end_offsets) != len(self.end_parents) or len(self.end_names) != len(self.end_parents):
            raise ValueError("end_parents, end_offsets and end_names must have one entry per End Site")
        if np.any((self.end_parents < 0) | (self.end_parents >= n)):
            raise ValueError("every End Site must belong to a joint")
        for name, chans in zip(self.names, self.channels):
            if any(c not in CHANNEL_NAMES for c in chans) or len(set(chans)) != len(chans):
                raise ValueError(f"joint {name!r}: channels must be distinct names from {CHANNEL_NAMES}, got {chans}")

    def __len__(self) -> int:
        return len(self.names)

    def __eq__(self, other: object) -> bool:
        """Skeletons are equal when their joints, offsets, channels and End Sites are."""
        if not isinstance(other, Skeleton):
            return NotImplemented
        return self is other or (
            self.names == other.names
            and self.channels == other.channels
            and self.end_names == other.end_names
            and np.array_equal(self.parents, other.parents)
            and np.array_equal(self.offsets, other.offsets)
            and np.array_equal(self.end_parents, other.end_parents)
            and np.array_equal(self.end_offsets, other.end_offsets)
        )

    def __hash__(self) -> int:
        return hash((self.names, self.channels, self.offsets.tobytes(), self.end_offsets.tobytes()))

    def __repr__(self) -> str:
        return f"Skeleton({len(self)} joints, {len(self.end_parents)} End Sites, {self.num_channels} channels)"

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; a :class:`~kinema.errors.JointError` (a ``KeyError``) if none is."""
        try:
            return self.names.index(name)
        except ValueError:
            raise JointError(f"no joint named {name!r}{suggest(name, self.names)}") from None

    @cached_property
    def roots(self) -> np.ndarray:
        """Indices of the joints without a parent."""
        return np.flatnonzero(self.parents < 0)

    @cached_property
    def child_lists(self) -> tuple[tuple[int, ...], ...]:
        """Each joint's children, in index order."""
        kids: list[list[int]] = [[] for _ in range(len(self))]
        for j, p in enumerate(self.parents.tolist()):
            if p >= 0:
                kids[p].append(j)
        return tuple(tuple(k) for k in kids)

    def ancestors(self, joint: int) -> tuple[int, ...]:
        """The joints above ``joint``: its parent first, up to its root (empty for a root)."""
        out = []
        j = int(self.parents[joint])
        while j >= 0:
            out.append(j)
            j = int(self.parents[j])
        return tuple(out)

    def chain(self, joint: int, top: int | None = None) -> list[int]:
        """The joints from ``top`` (default: ``joint``'s root) down to ``joint``, both included.

        ``top`` must be ``joint`` or one of its ancestors."""
        above = self.ancestors(joint)
        if top is None:
            return [*above[::-1], joint]
        if top == joint:
            return [joint]
        if top not in above:
            raise ValueError(f"joint {self.names[top]!r} is not above {self.names[joint]!r}")
        return [*above[: above.index(top) + 1][::-1], joint]

    def subtree(self, joint: int) -> np.ndarray:
        """``joint`` and every joint below it, in index order."""
        inside = np.zeros(len(self), bool)
        inside[joint] = True
        for j in range(joint + 1, len(self)):
            p = self.parents[j]
            inside[j] = p >= 0 and inside[p]
        return np.flatnonzero(inside)

    def children(self, joint: int) -> np.ndarray:
        """Indices of the joints whose parent is ``joint``."""
        return np.flatnonzero(self.parents == joint)

    @cached_property
    def depths(self) -> np.ndarray:
        """Number of links from each joint up to its root (roots have depth 0)."""
        depth = np.zeros(len(self), dtype=np.int64)
        for j, p in enumerate(self.parents):
            if p >= 0:
                depth[j] = depth[p] + 1
        return depth

    @cached_property
    def channel_starts(self) -> np.ndarray:
        """Column of each joint's first channel in a motion row."""
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)

    @cached_property
    def num_channels(self) -> int:
        """Values per motion row (the sum of all joints' channel counts)."""
        return sum(len(c) for c in self.channels)

    @cached_property
    def rotation_orders(self) -> tuple[str, ...]:
        """Each joint's rotation axes in channel order, e.g. ``"ZYX"`` (``""`` for none)."""
        return tuple("".join(c[0] for c in chans if c in ROTATION_CHANNELS) for chans in self.channels)

    @cached_property
    def position_channels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(joints, axes, columns)`` of every position channel."""
        rows = [
            (j, POSITION_CHANNELS.index(c), self.channel_starts[j] + k)
            for j, chans in enumerate(self.channels)
            for k, c in enumerate(chans)
            if c in POSITION_CHANNELS
        ]
        joints, axes, cols = (np.array(x, dtype=np.int64) for x in zip(*rows)) if rows else (np.zeros(0, np.int64),) * 3
        return joints, axes, cols

    @cached_property
    def rotation_groups(self) -> tuple[tuple[str, np.ndarray, np.ndarray], ...]:
        """Joints grouped by rotation order: ``(order, joints (n,), columns (n, len(order)))``."""
        groups: dict[str, list[tuple[int, list[int]]]] = {}
        for j, chans in enumerate(self.channels):
            cols = [self.channel_starts[j] + k for k, c in enumerate(chans) if c in ROTATION_CHANNELS]
            if cols:
                groups.setdefault(self.rotation_orders[j], []).append((j, cols))
        return tuple(
            (order, np.array([j for j, _ in rows], dtype=np.int64), np.array([c for _, c in rows], dtype=np.int64))
            for order, rows in groups.items()
        )

    @cached_property
    def joints_without_rotation(self) -> np.ndarray:
        """Joints with no rotation channel (their rotation is always the identity)."""
        return np.flatnonzero([not order for order in self.rotation_orders])

    @cached_property
    def end_effectors(self) -> np.ndarray:
        """Joints that carry an End Site or have no children."""
        has_child = np.zeros(len(self), bool)
        has_child[self.parents[self.parents >= 0]] = True
        marked = ~has_child
        marked[self.end_parents] = True
        return np.flatnonzero(marked)

    def rest_world(self) -> WorldPose:
        """The rest pose in world space (identity rotations, every joint at its OFFSET), no frame axis.

        Computed once per skeleton (it is immutable) and shared: its arrays are read-only."""
        return self._rest_world

    @cached_property
    def _rest_world(self) -> WorldPose:
        rest = forward_kinematics(
            self.parents,
            np.broadcast_to(np.eye(3), (len(self), 3, 3)),
            self.offsets,
            end_parents=self.end_parents,
            end_offsets=self.end_offsets,
        )
        for array in (rest.positions, rest.rotations, rest.end_positions):
            array.flags.writeable = False
        return rest
