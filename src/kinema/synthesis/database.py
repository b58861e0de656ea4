"""A motion-matching database: clips of one skeleton as poses in their ground frames, with features.

Every frame of every clip is a *row*: its local joint rotations and translations with the roots
expressed in the frame's own ground frame (:mod:`.features`), the ground frame's step and turn to
the next frame (seen from the frame itself), and its features. Synthesis plays rows one after
another and puts them in the world by integrating those steps and turns, so a clip plays the
same wherever the character stands. Building is whole-array per clip; the one loop is over clips.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..body.ground import to_heading_frame
from ..editing.mirror import lateral_axis, mirror_pairs
from ..editing.mirror import mirror as mirror_motion
from ..editing.root import move_roots
from ..editing.sampling import decode_as, encode, joint_order
from ..editing.timing import resample
from ..errors import EditError, RetargetError
from ..figure import UpAxis, guess_units, up_axis
from ..ik.contacts import detect_contacts, joint_speeds
from ..io._npz import read_members, write_arrays
from ..kinematics import forward_kinematics
from ..motion import Motion
from ..retargeting import Retargeter
from ..skeleton import Skeleton
from . import metrics
from .errors import SynthesisError, SynthesisWarning
from .features import (
    DEFAULT_WEIGHTS,
    GROUPS,
    HORIZONS,
    ROLES,
    SMOOTHING,
    Joints,
    clip_features,
    find_joints,
    ground_frames,
    horizon_frames,
    normalization,
)

FORMAT = "kinema-matching-database"
VERSION = 2  # 2: the body roles' names (left_thigh, right_thigh for left_hip, right_hip)
REST_DISTANCE = 0.1  # metres: a ground frame that stays this near from a row on stands still (standing sways)
REST_TURN = np.radians(5.0)
STILL_RATIO = 1.5  # a row whose joints move at most this many times the slowest frames' speed is still


def skeleton_arrays(skeleton: Skeleton, prefix: str = "skeleton_") -> dict[str, np.ndarray]:
    """A skeleton as plain arrays for an ``.npz`` (no pickles): see :func:`skeleton_from_arrays`."""
    return {
        prefix + "names": np.array(skeleton.names, dtype=str),
        prefix + "parents": skeleton.parents,
        prefix + "offsets": skeleton.offsets,
        prefix + "channels": np.array(json.dumps(skeleton.channels)),
        prefix + "end_parents": skeleton.end_parents,
        prefix + "end_offsets": skeleton.end_offsets,
        prefix + "end_names": np.array(skeleton.end_names, dtype=str),
    }


def skeleton_from_arrays(data: Mapping[str, np.ndarray], prefix: str = "skeleton_") -> Skeleton:
    """The skeleton :func:`skeleton_arrays` stored."""
    return Skeleton(
        names=tuple(str(n) for n in data[prefix + "names"]),
        parents=data[prefix + "parents"],
        offsets=data[prefix + "offsets"],
        channels=tuple(tuple(c) for c in json.loads(str(data[prefix + "channels"]))),
        end_parents=data[prefix + "end_parents"],
        end_offsets=data[prefix + "end_offsets"].reshape(-1, 3),
        end_names=tuple(str(n) for n in data[prefix + "end_names"]),
    )


@dataclass(frozen=True)
class Clip:
    """One clip of a database as it was read: a name and whether it is a mirrored copy."""

    name: str
    mirrored: bool = False

    @property
    def label(self) -> str:
        """The name, with `` (mirrored)`` for a mirrored copy."""
        return self.name + (" (mirrored)" if self.mirrored else "")


@dataclass(eq=False)
class Database:
    """Rows of poses in their ground frames, with features; see the module's description.

    Lengths are in the clips' file units (``metres_per_unit`` converts them), angles in radians.
    Arrays: ``quats (N, J, 4)`` and ``trans (N, J, 3)`` local transforms, roots in the row's ground
    frame; ``place (N, 3)`` and ``heading (N,)`` the ground frame in its clip's own world; ``step
    (N, 3)`` and ``turn (N,)`` the ground frame's move to the next row of its clip, seen from the row
    (the last row of a clip repeats the one before); ``raw (N, D)`` unnormalised features, ``valid
    (N,)`` the rows with a future, ``offset`` and ``scale (D,)`` the normalisation; ``starts (K + 1,)``
    the first row of each clip and the row count.
    """

    skeleton: Skeleton
    offset_rule: str
    frame_time: float
    up: UpAxis
    metres_per_unit: float
    joints: Joints
    clips: tuple[Clip, ...]
    starts: np.ndarray
    quats: np.ndarray
    trans: np.ndarray
    place: np.ndarray
    heading: np.ndarray
    step: np.ndarray
    turn: np.ndarray
    reference: np.ndarray  # channel values of the first clip's first frame: the Euler branch of the output
    raw: np.ndarray
    valid: np.ndarray
    offset: np.ndarray
    scale: np.ndarray
    contact: np.ndarray  # (N, 2) whether each foot's contact joint is on the ground (kinema.ik.detect_contacts)
    foot_speed: np.ndarray  # (N, 2) their speeds across the ground in the row's clip, metres per second
    floor: float  # the lowest height the contact joints reach (file units): skating is measured from it
    skating: float  # the clips' own foot-skating ratio (:func:`.metrics.pooled_skating_ratio`)
    peak_speed: np.ndarray  # each joint's largest speed in the clips, metres per second (J,)
    horizons: tuple[float, ...] = HORIZONS
    smoothing: float = SMOOTHING
    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))

    # -- sizes -------------------------------------------------------------------------------
    @property
    def num_rows(self) -> int:
        return len(self.quats)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @cached_property
    def features(self) -> np.ndarray:
        """Normalised features ``(N, D)``: ``(raw - offset) / scale``."""
        return (self.raw - self.offset) / self.scale

    @cached_property
    def clip_of(self) -> np.ndarray:
        """Each row's clip ``(N,)``."""
        return np.repeat(np.arange(len(self.clips)), np.diff(self.starts))

    @cached_property
    def next_row(self) -> np.ndarray:
        """The row after each row in its clip, or -1 at a clip's end ``(N,)``."""
        nxt = np.arange(1, self.num_rows + 1)
        nxt[self.starts[1:] - 1] = -1
        return nxt

    @cached_property
    def at_rest(self) -> np.ndarray:
        """The rows ``(N,)`` from which their clip stands still to its end: its ground frame stays within
        :data:`REST_DISTANCE` and :data:`REST_TURN` of where it is, from the row (or, nearer the end than
        the last horizon, from that horizon before the end) on. The future their features see is then
        the one they have, with or without the last horizon ahead."""
        out = np.zeros(self.num_rows, dtype=bool)
        ahead = int(horizon_frames(self.fps, self.horizons)[-1])
        for a, b in zip(self.starts[:-1], self.starts[1:]):  # a loop over clips; each is whole-array
            place, heading = self.place[a:b] * self.metres_per_unit, self.heading[a:b]
            first = np.minimum(np.arange(b - a), max(b - a - 1 - ahead, 0))  # where each row's span starts
            top = [np.maximum.accumulate(x[::-1])[::-1][first] for x in (place, heading)]
            low = [np.minimum.accumulate(x[::-1])[::-1][first] for x in (place, heading)]
            reach = np.linalg.norm(np.maximum(top[0] - place, place - low[0]), axis=1)
            turn = np.maximum(top[1] - heading, heading - low[1])
            out[a:b] = (reach <= REST_DISTANCE) & (turn <= REST_TURN)
        return out

    @cached_property
    def clip_positions(self) -> np.ndarray:
        """World joint positions ``(N, J, 3)`` of every row where it is in its clip's own world (file units)."""
        q, t = self.world_transforms(self.quats, self.trans, self.place, self.heading)
        return forward_kinematics(self.skeleton.parents, q, t).positions

    @cached_property
    def joint_speeds(self) -> np.ndarray:
        """Every row's joint speeds ``(N, J)`` in its clip, metres per second (central differences)."""
        pos = self.clip_positions
        parts = [pos[a:b] for a, b in zip(self.starts[:-1], self.starts[1:])]
        return np.concatenate([joint_speeds(p * self.metres_per_unit, self.fps) for p in parts])

    @property
    def slowest_speed(self) -> float:
        """What the database's slowest frames move at (m/s): :func:`.metrics.slowest_frames` of its rows."""
        return metrics.slowest_frames(self.joint_speeds)

    def where(self, row: int) -> tuple[str, int]:
        """The clip name and the frame in it (0-based, at the database's rate) of a row."""
        k = int(self.clip_of[row])
        return self.clips[k].label, int(row - self.starts[k])

    def typical_speeds(self) -> tuple[float, float]:
        """A walk and a run (m/s): the median and the 95th percentile of the ground speeds of the rows that
        move faster than 0.3 m/s (1 m/s for both when none does)."""
        speed = np.linalg.norm(self.step, axis=1) * self.fps * self.metres_per_unit
        moving = speed[self.valid & (speed > 0.3)]
        if not len(moving):
            return 1.0, 1.0
        return float(np.median(moving)), float(np.percentile(moving, 95))

    @cached_property
    def still(self) -> np.ndarray:
        """The rows ``(N,)`` whose 95th-percentile joint speed is at most :data:`STILL_RATIO` times the
        slowest frames' (:attr:`slowest_speed`): where a character asked to stand can stay."""
        return np.percentile(self.joint_speeds, metrics.JITTER_PERCENTILE, axis=1) <= STILL_RATIO * self.slowest_speed

    @cached_property
    def still_index(self):  # noqa: ANN201 - .search.FeatureIndex or None
        """The nearest-neighbour index over the valid rows that are :attr:`still` (None if there are none)."""
        from .search import FeatureIndex

        rows = np.flatnonzero(self.valid & self.still)
        return FeatureIndex(self.features, rows) if len(rows) else None

    @cached_property
    def template(self) -> Motion:
        """A one-frame motion of the database's skeleton: what output motions are encoded like."""
        return Motion(self.skeleton, self.reference[None], self.frame_time, offset_rule=self.offset_rule)

    @cached_property
    def index(self):  # noqa: ANN201 - .search.FeatureIndex, imported when first searched
        """The nearest-neighbour index over the valid rows' features."""
        from .search import FeatureIndex

        return FeatureIndex(self.features, np.flatnonzero(self.valid))

    # -- poses in the world ---------------------------------------------------------------
    def world_transforms(
        self, quats: np.ndarray, trans: np.ndarray, place: np.ndarray, heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Local transforms ``(F, J, ...)`` of poses in their ground frames, put at ground frames
        ``place (F, 3)`` / ``heading (F,)`` in the world."""
        return move_roots(quats, trans, self.skeleton.roots, heading, np.zeros(3), place, self.up.vector)

    def motion(self, quats: np.ndarray, trans: np.ndarray, place: np.ndarray, heading: np.ndarray) -> Motion:
        """A motion of the database's skeleton and rate from poses and their ground frames."""
        q, t = self.world_transforms(quats, trans, place, heading)
        return encode(self.template, q, t, self.frame_time)

    def clip_motion(self, k: int) -> Motion:
        """Clip ``k`` as the database holds it (resampled, mirrored), where it was in its own world."""
        a, b = self.starts[k], self.starts[k + 1]
        return self.motion(self.quats[a:b], self.trans[a:b], self.place[a:b], self.heading[a:b])

    def positions(self, rows: np.ndarray | slice) -> np.ndarray:
        """World joint positions ``(n, J, 3)`` of rows, each in its own ground frame (at the origin, heading 0)."""
        return forward_kinematics(self.skeleton.parents, self.quats[rows], self.trans[rows]).positions

    # -- files ---------------------------------------------------------------------------------
    def to_arrays(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The database as JSON-able metadata and plain arrays (what :func:`write_database` writes)."""
        meta = {
            "offset_rule": self.offset_rule,
            "frame_time": self.frame_time,
            "up": self.up.name,
            "metres_per_unit": self.metres_per_unit,
            "joints": self.joints.names(self.skeleton),
            "clips": [[c.name, c.mirrored] for c in self.clips],
            "floor": self.floor,
            "skating": self.skating,
            "horizons": list(self.horizons),
            "smoothing": self.smoothing,
            "weights": self.weights,
        }
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        return meta, {**arrays, **skeleton_arrays(self.skeleton)}

    @classmethod
    def from_arrays(cls, meta: Mapping, arrays: Mapping[str, np.ndarray]) -> Database:
        """The database :meth:`to_arrays` described."""
        skeleton = skeleton_from_arrays(arrays)
        joints = Joints(**{r: skeleton.names.index(meta["joints"][r]) if r in meta["joints"] else -1 for r in ROLES})
        return cls(
            skeleton=skeleton,
            offset_rule=meta["offset_rule"],
            frame_time=float(meta["frame_time"]),
            up=UpAxis.parse(meta["up"]),
            metres_per_unit=float(meta["metres_per_unit"]),
            joints=joints,
            clips=tuple(Clip(n, bool(m)) for n, m in meta["clips"]),
            floor=float(meta["floor"]),
            skating=float(meta["skating"]),
            horizons=tuple(meta["horizons"]),
            smoothing=float(meta["smoothing"]),
            weights=dict(meta["weights"]),
            **{k: arrays[k] for k in _ARRAYS},
        )


_ARRAYS = ("reference", "starts", "quats", "trans", "place", "heading", "step", "turn", "raw", "valid", "offset")
_ARRAYS += ("scale", "peak_speed", "contact", "foot_speed")


def write_database(db: Database, path: str | os.PathLike) -> None:
    """Write a database to one ``.npz`` (no pickles; written whole or not at all)."""
    meta, arrays = db.to_arrays()
    write_archive(path, {"format": FORMAT, "version": VERSION, **meta}, arrays)


def read_database(path: str | os.PathLike) -> Database:
    """A database :func:`write_database` wrote; a file that is not one is a :class:`SynthesisError`."""
    meta, arrays = read_archive(path, FORMAT, VERSION, "matching database")
    return Database.from_arrays(meta, arrays)


def write_archive(path: str | os.PathLike, meta: Mapping, arrays: Mapping[str, np.ndarray]) -> None:
    """Metadata (as JSON) and arrays in one ``.npz``, written whole or not at all (databases and graphs)."""
    write_arrays(path, {"meta": np.array(json.dumps(meta)), **arrays})


def read_archive(path: str | os.PathLike, fmt: str, version: int, what: str) -> tuple[dict, dict[str, np.ndarray]]:
    """The metadata and arrays :func:`write_archive` wrote, checked to be of format ``fmt`` and ``version``."""
    name = os.fspath(path)
    arrays = read_members(name, f"kinema {what}", SynthesisError)
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, json.JSONDecodeError):
        raise SynthesisError(f"{name}: not a kinema {what} (an .npz without kinema's metadata)") from None
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise SynthesisError(f"{name}: not a kinema {what} (format {found!r})")
    if meta.get("version") != version:
        raise SynthesisError(f"{name}: {what} version {meta.get('version')}, expected {version}")
    return meta, arrays


def _same_skeleton(ref: Motion, other: Motion, ref_name: str, name: str) -> None:
    try:
        joint_order(ref, other)
    except EditError:
        a, b = ref.skeleton, other.skeleton
        detail = (
            f"{b.num_joints} joints, {ref_name} has {a.num_joints}"
            if a.num_joints != b.num_joints
            else "its joint names or hierarchy differ"
        )
        raise SynthesisError(
            f"{name}: not the skeleton of {ref_name} ({detail}): a database holds clips of one skeleton "
            "(give a target skeleton to retarget the clips onto: --skeleton TARGET.bvh, build_database(skeleton=))"
        ) from None


def onto_skeleton(
    clips: Sequence[Motion], names: Sequence[str], target: Skeleton | Motion | Retargeter
) -> list[Motion]:
    """Each clip on ``target``'s skeleton: as it is when it has the target's joint names and hierarchy (in
    any order), else retargeted onto it (:class:`kinema.retargeting.Retargeter`: one plan per source
    skeleton; give one to choose its map and reference frame); a clip that cannot be is a
    :class:`SynthesisError`."""
    retargeter = target if isinstance(target, Retargeter) else Retargeter(target)
    target = retargeter.target
    template = target if isinstance(target, Motion) else Motion(target, np.zeros((0, target.num_channels)), 1 / 30)
    out = []
    for clip, name in zip(clips, names):  # a loop over clips; each is whole-array
        try:
            joint_order(template, clip)
            out.append(clip)
            continue
        except EditError:
            pass
        try:
            out.append(retargeter(clip).motion)
        except RetargetError as exc:
            raise SynthesisError(f"{name}: cannot retarget onto the target skeleton: {exc}") from None
    return out


@dataclass(frozen=True)
class _Plan:
    """What :func:`build_database` was asked, checked: the reference clip, its up axis, unit, rate and joints."""

    ref: Motion
    up: UpAxis
    mpu: float
    rate: float
    joints: Joints
    horizons: tuple[float, ...]
    weights: dict[str, float]
    smoothing: float
    lateral: np.ndarray | None  # the mirror plane's normal, when mirroring


def _plan(
    clips: list[Motion],
    names: list[str],
    mirror: bool,
    fps: float | None,
    joints: Mapping[str, str] | None,
    up: UpAxis | str | None,
    metres_per_unit: float | None,
    horizons: Sequence[float],
    weights: Mapping[str, float] | None,
    smoothing: float,
) -> _Plan:
    """Check the arguments of :func:`build_database` and settle what the clips leave open."""
    if not clips:
        raise SynthesisError("a database needs at least one clip")
    if len(names) != len(clips):
        raise SynthesisError(f"{len(names)} names for {len(clips)} clips")
    if sorted(horizons) != list(horizons) or not all(h > 0 for h in horizons):
        raise SynthesisError(f"horizons must be positive and increasing, got {list(horizons)}")
    weights = {**DEFAULT_WEIGHTS, **dict(weights or {})}
    unknown = sorted(set(weights) - set(GROUPS))
    if unknown:
        raise SynthesisError(f"unknown feature group {unknown[0]!r}: groups are {', '.join(GROUPS)}")
    ref = clips[0]
    for clip, name in zip(clips, names):
        _same_skeleton(ref, clip, names[0], name)
    axis = up_axis(ref, up)
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(ref, axis).metres_per_unit
    rate = float(fps) if fps is not None else ref.fps
    if not rate > 0:
        raise SynthesisError(f"fps must be positive, got {fps}")
    found = find_joints(ref, joints)
    lateral = None
    if mirror:  # the plane the rest pose is symmetric in (its joints' offsets mirror there); it must stand upright
        try:
            lateral = lateral_axis(ref.skeleton, mirror_pairs(ref.skeleton))
        except EditError as exc:
            raise SynthesisError(f"cannot mirror {names[0]}: {exc}") from None
        if abs(lateral @ axis.vector) > 0.5:
            raise SynthesisError(f"cannot mirror {names[0]}: its rest pose's left-right axis is the up axis")
    return _Plan(ref, axis, float(mpu), rate, found, tuple(float(h) for h in horizons), weights, smoothing, lateral)


def _entries(clips: list[Motion], names: list[str], plan: _Plan, require_future: bool) -> list[tuple[Motion, Clip]]:
    """The clips at the plan's rate with their mirror images; with ``require_future``, a clip too short
    to have a future is left out with a :class:`SynthesisWarning` (an error, and no warning, if none is left)."""
    last = int(horizon_frames(plan.rate, plan.horizons)[-1])
    at_rate = [
        c if not c.num_frames or abs(c.fps - plan.rate) <= 1e-6 * plan.rate else resample(c, plan.rate) for c in clips
    ]
    for clip, name in zip(at_rate, names):
        if clip.num_frames < 2:
            raise SynthesisError(f"{name}: {clip.num_frames} frame(s) is too short to have a future")
    short = [require_future and clip.num_frames - 1 < last for clip in at_rate]
    if all(short):
        k = int(np.argmax([c.num_frames / c.fps for c in clips]))
        raise SynthesisError(
            f"no clip is long enough to have a future (the longest, {names[k]}, is "
            f"{clips[k].num_frames / clips[k].fps:.2f} s): a matching database needs clips longer than the "
            f"last horizon ({plan.horizons[-1]:g} s)"
        )
    entries: list[tuple[Motion, Clip]] = []
    for clip, name, left_out in zip(at_rate, names, short):  # a loop over clips
        if left_out:
            warnings.warn(SynthesisWarning(f"{name}: {_too_short(clip, plan)}; left out"), stacklevel=3)
            continue
        entries.append((clip, Clip(name)))
        if plan.lateral is not None:
            entries.append((mirror_motion(clip, normal=plan.lateral), Clip(name, True)))
    return entries


def _too_short(clip: Motion, plan: _Plan) -> str:
    seconds = clip.num_frames / clip.fps
    return f"{seconds:.2f} s is too short to have a future (the last horizon is {plan.horizons[-1]:g} s)"


def _clip_rows(clip: Motion, plan: _Plan) -> dict[str, np.ndarray]:
    """One clip's rows (whole-array): poses in their ground frames, steps and turns, features, the contact
    joints' world positions ``feet`` and each joint's largest speed ``speed``."""
    ref, axis, rate = plan.ref, plan.up, plan.rate
    q, t = decode_as(ref, clip)
    pos = forward_kinematics(ref.skeleton.parents, q, t).positions
    place, heading = ground_frames(pos, plan.joints, axis, rate, plan.smoothing)
    raw, valid = clip_features(pos, place, heading, plan.joints, axis, rate, plan.mpu, plan.horizons)
    lq, lt = move_roots(q, t, ref.skeleton.roots, -heading, place, -place, axis.vector)
    step = np.diff(place, axis=0)
    turn = np.diff(heading)
    return {
        "quats": lq,
        "trans": lt,
        "place": place,
        "heading": heading,
        "step": to_heading_frame(np.concatenate([step, step[-1:]]), heading, axis),
        "turn": np.concatenate([turn, turn[-1:]]),
        "raw": raw,
        "valid": valid,
        "feet": pos[:, list(plan.joints.contacts)],
        "speed": joint_speeds(pos * plan.mpu, rate).max(axis=0),
    }


def build_database(
    clips: Sequence[Motion],
    names: Sequence[str] | None = None,
    *,
    mirror: bool = False,
    fps: float | None = None,
    joints: Mapping[str, str] | None = None,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
    horizons: Sequence[float] = HORIZONS,
    weights: Mapping[str, float] | None = None,
    smoothing: float = SMOOTHING,
    require_future: bool = True,
    skeleton: Skeleton | Motion | Retargeter | None = None,
) -> Database:
    """A matching database from clips of one skeleton, or of several retargeted onto ``skeleton``.

    ``names`` label the clips (in reports; default ``clip0``, ...). ``mirror`` adds each clip's
    mirror image (:func:`kinema.editing.mirror`, in the upright plane the rest pose is symmetric
    in). Clips at another rate than ``fps`` (default the first clip's) are resampled to it
    (:func:`kinema.editing.resample`). The up axis and the unit are the core's guesses for the
    first clip unless given; ``joints`` names feature joints by role (see
    :func:`.features.find_joints`). One skeleton means the same joint names and hierarchy (any
    joint order); poses are stored in the first clip's joint order and the output uses its
    skeleton. A clip too short to have a future (no longer than the last horizon) is left out with
    a :class:`SynthesisWarning` naming it, a :class:`SynthesisError` when no clip is left; with
    ``require_future`` false (a motion graph's clips need no future) every clip stays.

    With ``skeleton`` (a :class:`~kinema.Skeleton`, or a motion whose first standing frame is its
    reference pose, as for :func:`kinema.retarget`), clips of other skeletons are retargeted onto it
    first (:func:`onto_skeleton`; a :class:`kinema.retargeting.Retargeter` there chooses the joint map
    and the target's reference frame); the up axis and unit are then the target's.
    """
    clips = list(clips)
    names = [f"clip{k}" for k in range(len(clips))] if names is None else [str(n) for n in names]
    if skeleton is not None and len(names) == len(clips):
        clips = onto_skeleton(clips, names, skeleton)
    plan = _plan(clips, names, mirror, fps, joints, up, metres_per_unit, horizons, weights, smoothing)
    entries = _entries(clips, names, plan, require_future)
    parts = [_clip_rows(clip, plan) for clip, _ in entries]  # a loop over clips; each is whole-array

    def joined(key: str) -> np.ndarray:
        return np.concatenate([p[key] for p in parts])

    raw, valid = joined("raw"), joined("valid")
    offset, scale = normalization(raw, valid, plan.weights, plan.horizons)
    floor = metrics.floor_height([p["feet"] for p in parts], plan.up)
    feet = [plan.ref.skeleton.names[j] for j in plan.joints.contacts]
    # kinema.ik's contact detection: near the joint's own planted level, slow, median-filtered
    found = [detect_contacts(clip, feet, up=plan.up, metres_per_unit=plan.mpu).contact for clip, _ in entries]
    return Database(
        skeleton=plan.ref.skeleton,
        reference=np.array(plan.ref.values[0]),
        offset_rule=plan.ref.offset_rule,
        frame_time=1.0 / plan.rate,
        up=plan.up,
        metres_per_unit=plan.mpu,
        joints=plan.joints,
        clips=tuple(info for _, info in entries),
        starts=np.concatenate([[0], np.cumsum([len(p["raw"]) for p in parts])]).astype(np.int64),
        **{key: joined(key) for key in ("quats", "trans", "place", "heading", "step", "turn")},
        raw=raw,
        valid=valid,
        offset=offset,
        scale=scale,
        contact=np.concatenate(found),
        foot_speed=np.concatenate([metrics.ground_speeds(p["feet"], plan.rate, plan.up, plan.mpu) for p in parts]),
        floor=floor,
        skating=metrics.pooled_skating_ratio([clip for clip, _ in entries], feet, plan.up, plan.mpu, floor),
        peak_speed=np.max([p["speed"] for p in parts], axis=0),
        horizons=plan.horizons,
        smoothing=float(smoothing),
        weights=plan.weights,
    )
