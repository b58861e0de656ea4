"""The motion: a skeleton's channel values over time (the joint transformations J).

A :class:`Motion` holds a :class:`~kinema.skeleton.Skeleton`, the frame time in
seconds and the channel values as a ``(frames, channels)`` float64 array, exactly
as a BVH MOTION block lists them (rotations in degrees, positions in the file's
units). Everything else (local translations and rotations, world poses) is derived
from those values on demand.

**Position channels and OFFSET.** With ``offset_rule="replace"`` (the default,
and what Blender, BVHView and bvhio do) a position channel's value takes the
place of that component of the joint's OFFSET; with ``"add"`` (the original
Biovision description) it is added to the OFFSET.
"""

from __future__ import annotations

import numpy as np

from ._blocks import Scratch, map_blocks, spans
from .kinematics import WorldPose, world_from_blocks
from .rotations import (
    euler_from_matrix,
    euler_matrix_into,
    euler_unroll,
    matrix_from_quat,
    quat_from_euler,
    quat_unroll,
)
from .skeleton import Skeleton

OFFSET_RULES = ("replace", "add")


def frozen(values: np.ndarray) -> np.ndarray:
    """``values`` as a read-only float64 array (a view when it already is float64, else a copy)."""
    out = np.asarray(values, dtype=np.float64)
    if out is values:
        out = out.view()
    out.flags.writeable = False
    return out


class Motion:
    """Channel values of a skeleton over time.

    A motion never changes: ``values`` is read-only, and slices, postures and
    :meth:`replace` share it safely. To edit channel values, change a copy
    (``motion.values.copy()``) and make a new motion from it. A writable array given to
    the constructor is copied, so the caller's later writes cannot reach the motion.
    """

    def __init__(
        self, skeleton: Skeleton, values: np.ndarray, frame_time: float, *, offset_rule: str = "replace"
    ) -> None:
        array = np.asarray(values, dtype=np.float64)
        if array.ndim != 2 or array.shape[1] != skeleton.num_channels:
            raise ValueError(f"values must be (frames, {skeleton.num_channels}), got {array.shape}")
        if offset_rule not in OFFSET_RULES:
            raise ValueError(f"offset_rule must be one of {OFFSET_RULES}, got {offset_rule!r}")
        frame_time = float(frame_time)
        if not (np.isfinite(frame_time) and frame_time > 0):
            raise ValueError(f"frame_time must be a positive number of seconds, got {frame_time!r}")
        self.skeleton = skeleton
        self.values = frozen(array.copy() if array.flags.writeable else array)
        self.frame_time = frame_time
        self.offset_rule = offset_rule

    def __repr__(self) -> str:
        return f"Motion({self.num_frames} frames at {self.fps:g} fps, {self.skeleton.num_joints} joints)"

    def __len__(self) -> int:
        return self.num_frames

    def __getitem__(self, frames: slice | int | np.ndarray) -> Motion:
        """The frames selected by a slice, an index array or one index (a posture)."""
        values = self.values[frames]
        if values.ndim == 1:
            values = values[None]
        return self.replace(values=frozen(values))

    def replace(
        self,
        *,
        skeleton: Skeleton | None = None,
        values: np.ndarray | None = None,
        frame_time: float | None = None,
        offset_rule: str | None = None,
    ) -> Motion:
        """A new motion with the given fields changed (the others shared with this one, read-only)."""
        return Motion(
            self.skeleton if skeleton is None else skeleton,
            self.values if values is None else values,
            self.frame_time if frame_time is None else frame_time,
            offset_rule=self.offset_rule if offset_rule is None else offset_rule,
        )

    # -- time ---------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return self.values.shape[0]

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Length in seconds, ``num_frames * frame_time``."""
        return self.num_frames * self.frame_time

    @property
    def times(self) -> np.ndarray:
        """Time of each frame in seconds, starting at 0."""
        return np.arange(self.num_frames) * self.frame_time

    # -- postures -----------------------------------------------------------
    def posture(self, frame: int) -> Motion:
        """The posture at ``frame``, as a one-frame motion."""
        if not -self.num_frames <= frame < self.num_frames:
            raise IndexError(f"frame {frame} out of range for {self.num_frames} frames")
        return self[frame]

    def rest_pose(self) -> Motion:
        """The rest pose as a one-frame motion: no rotation, every joint at its OFFSET.

        That is all channel values zero, except that under ``offset_rule="replace"``
        position channels hold their OFFSET component (the value that leaves it alone).
        """
        values = np.zeros((1, self.skeleton.num_channels))
        if self.offset_rule == "replace":
            joints, axes, cols = self.skeleton.position_channels
            values[0, cols] = self.skeleton.offsets[joints, axes]
        return self.replace(values=frozen(values))

    # -- local transforms (the joint transformations J) ---------------------
    # Local transforms are built frames-last, ``(J, 3, 3, F)`` and ``(J, 3, F)``: every
    # matrix entry is then one contiguous run of frames, the layout forward kinematics
    # is fastest in. The public views transpose them to frames-first.
    def _local_rotations_soa(
        self, values: np.ndarray, out: np.ndarray | None = None, scratch: Scratch | None = None
    ) -> np.ndarray:
        skel = self.skeleton
        n = values.shape[0]
        rotations = np.empty((skel.num_joints, 3, 3, n)) if out is None else out
        scratch = Scratch() if scratch is None else scratch
        still = skel.joints_without_rotation
        if len(still):
            rotations[still] = np.eye(3)[:, :, None]
        channels = scratch.array("channels", (values.shape[1], n))  # each channel one contiguous run of frames
        np.copyto(channels, values.T)
        for order, joints, cols in skel.rotation_groups:
            angles = scratch.array("angles", (len(order), len(joints), n))  # (axis, joint, frame), degrees
            np.take(channels, cols.T, axis=0, out=angles, mode="clip")  # clip: unbuffered (the indices are valid)
            run = _as_slice(joints)  # a contiguous run of joints is written in place
            group = rotations[run] if run is not None else scratch.array("group", (len(joints), 3, 3, n))
            work = scratch.array("euler", (2 * len(order) + 5, len(joints), n))
            euler_matrix_into(group.transpose(1, 2, 0, 3), angles, order, work, degrees=True)
            if run is None:
                rotations[joints] = group
        return rotations

    def _local_translations_soa(
        self, values: np.ndarray, out: np.ndarray | None = None, scratch: Scratch | None = None
    ) -> np.ndarray:
        skel = self.skeleton
        translations = np.empty((skel.num_joints, 3, values.shape[0])) if out is None else out
        translations[...] = skel.offsets[:, :, None]
        joints, axes, cols = skel.position_channels
        moved = (Scratch() if scratch is None else scratch).array("positions", (values.shape[0], len(cols)))
        np.take(values, cols, axis=1, out=moved, mode="clip")
        if self.offset_rule == "replace":
            translations[joints, axes] = moved.T
        else:
            translations[joints, axes] += moved.T
        return translations

    def local_translations(self) -> np.ndarray:
        """Each joint's translation from its parent ``(frames, J, 3)``: OFFSET with position channels applied."""
        return np.ascontiguousarray(self._local_translations_soa(self.values).transpose(2, 0, 1))

    def root_translations(self) -> np.ndarray:
        """The first root's translation ``(frames, 3)``."""
        return self.local_translations()[:, self.skeleton.roots[0]]

    def local_rotations(self) -> np.ndarray:
        """Each joint's rotation relative to its parent, as matrices ``(frames, J, 3, 3)``."""
        return np.ascontiguousarray(self._local_rotations_soa(self.values).transpose(3, 0, 1, 2))

    def local_quaternions(self) -> np.ndarray:
        """Each joint's local rotation as unit quaternions ``(frames, J, 4)``, continuous in time."""
        skel = self.skeleton
        q = np.empty((self.num_frames, skel.num_joints, 4))
        q[:, skel.joints_without_rotation] = (1.0, 0.0, 0.0, 0.0)

        def block(start: int, stop: int) -> None:
            for order, joints, cols in skel.rotation_groups:
                q[start:stop, joints] = quat_from_euler(self.values[start:stop, cols], order, degrees=True)

        for _ in map_blocks(block, self.num_frames):
            pass
        q[:1] *= np.where(q[:1, :, :1] < 0, -1.0, 1.0)  # start with w >= 0, then stay continuous
        return quat_unroll(q, axis=0)

    def euler(self, joint: int | str) -> np.ndarray:
        """One joint's rotation channel values ``(frames, k)`` in degrees, in its channel order."""
        j = self.skeleton.index(joint) if isinstance(joint, str) else joint
        for _, joints, cols in self.skeleton.rotation_groups:
            hit = np.flatnonzero(joints == j)
            if len(hit):
                return self.values[:, cols[hit[0]]]
        return np.zeros((self.num_frames, 0))

    # -- world space ----------------------------------------------------------
    def world(self) -> WorldPose:
        """Forward kinematics: world positions and rotations of all joints and End Sites, all frames."""
        skel = self.skeleton
        scratch = Scratch()

        def local(start: int, stop: int, rotations: np.ndarray, translations: np.ndarray) -> None:
            rows = self.values[start:stop]
            self._local_rotations_soa(rows, rotations, scratch)
            self._local_translations_soa(rows, translations, scratch)

        return world_from_blocks(skel.parents, self.num_frames, local, skel.end_parents, skel.end_offsets)

    # -- building motions from transforms -----------------------------------
    def with_local(
        self,
        rotations: np.ndarray | None = None,
        translations: np.ndarray | None = None,
        *,
        reference: np.ndarray | None = None,
    ) -> Motion:
        """A new motion whose channels encode the given local transforms.

        ``rotations`` are matrices ``(frames, J, 3, 3)`` or quaternions ``(frames, J, 4)``;
        they become each joint's Euler angles in its own channel order, continuous from
        frame to frame and on the branch nearest ``reference`` (a row of channel values;
        by default this motion's first frame, so an unchanged rotation writes back the
        numbers it was read with). ``translations`` ``(frames, J, 3)`` fill the position
        channels. Joints without the channels to express a transform keep the part they
        can express. Omitted arrays keep this motion's values (the frame count must
        then match).
        """
        skel = self.skeleton
        given = [len(a) for a in (rotations, translations) if a is not None]
        frames = given[0] if given else self.num_frames
        if any(n != frames for n in given) or (len(given) < 2 and frames != self.num_frames):
            raise ValueError(
                "rotations and translations must have the same number of frames as each other, "
                "and as this motion when one of them is omitted"
            )
        values = self.values.copy() if frames == self.num_frames else np.zeros((frames, skel.num_channels))
        if reference is None and self.num_frames:
            reference = self.values[0]
        if rotations is not None:
            local = np.asarray(rotations, dtype=np.float64)
            for order, joints, cols in skel.rotation_groups:
                # each block is made continuous on its own (in parallel), then moved onto
                # the branch and turns that continue the block before it
                def curve(a: int, b: int, o: str = order, j: np.ndarray = joints) -> np.ndarray:
                    return _euler_curve(local[a:b, j], o)

                blocks = list(map_blocks(curve, frames))
                ref = None if reference is None else np.asarray(reference, dtype=np.float64)[cols]
                for angles, (start, stop) in zip(blocks, spans(frames)):
                    values[start:stop, cols] = (
                        angles
                        if ref is None
                        else euler_unroll(angles, order, degrees=True, reference=ref, unroll=False)
                    )
                    ref = values[stop - 1, cols]
        if translations is not None:
            translations = np.asarray(translations, dtype=np.float64)
            joints, axes, cols = skel.position_channels
            t = translations[:, joints, axes]
            values[:, cols] = t if self.offset_rule == "replace" else t - skel.offsets[joints, axes]
        return self.replace(values=frozen(values))

    @classmethod
    def from_local(
        cls,
        skeleton: Skeleton,
        rotations: np.ndarray,
        translations: np.ndarray | None = None,
        frame_time: float = 1 / 30,
        *,
        offset_rule: str = "replace",
    ) -> Motion:
        """A motion from local rotations ``(frames, J, 3, 3)`` and translations ``(frames, J, 3)``.

        Without ``translations`` every joint stays at its OFFSET.
        """
        rotations = np.asarray(rotations, dtype=np.float64)
        if translations is None:
            translations = np.broadcast_to(skeleton.offsets, rotations.shape[:-2] + (3,))
        empty = cls(skeleton, np.zeros((len(rotations), skeleton.num_channels)), frame_time, offset_rule=offset_rule)
        return empty.with_local(rotations, translations)


def _as_slice(indices: np.ndarray) -> slice | None:
    """``indices`` as a slice when they are one increasing run ``a, a + 1, ..., b - 1``, else None."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return None


def _euler_curve(rotations: np.ndarray, order: str) -> np.ndarray:
    """Continuous Euler angles in degrees from matrices ``(..., 3, 3)`` or quaternions ``(..., 4)``."""
    if rotations.shape[-1] == 4:
        rotations = matrix_from_quat(rotations)
    return euler_unroll(euler_from_matrix(rotations, order, degrees=True), order, degrees=True, axis=0)
