"""What a synthesized motion did against what was asked: :class:`Synthesis` and its
:meth:`~Synthesis.summary`, the numbers ``kinema synth --report`` writes.

Everything is measured on the output motion itself, the way the database measures its clips:
its ground frames (:func:`.features.ground_frames`, same joints and smoothing) give the actual
root velocity (central differences) and facing; the foot-skating ratio is
:func:`kinema.ik.metrics.skating_ratio` from the database's floor; a root jump is a second
difference of the body joint's path; idle jitter is :func:`.metrics.idle_jitter` over the frames
the control has stood still for a second (:meth:`.control.Control.standing`), against the
database's slowest frames (:func:`.metrics.slowest_frames`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..body.ground import ground_coordinates, velocities, wrap_angle
from ..figure import UpAxis
from ..ik import metrics as ik_metrics
from ..ik.contacts import joint_speeds
from ..motion import Motion
from ..skeleton import Skeleton
from . import metrics
from .control import RESPONSE_TIME, STILL_TIME, Control
from .database import Clip
from .features import Joints, ground_frames

JITTER_GOAL = 2.0  # idle jitter within this many times the database's slowest frames


class Reference(Protocol):
    """What a report measures a motion against: a matching :class:`~.database.Database`, or a learned
    controller's :class:`kinema.learn.Model` (which keeps its database's measures). The skeleton, feature
    joints, up axis, unit (metres per file unit), rate and ground-frame smoothing the motion is measured
    with; the floor, foot skating, peak joint speeds ``(J,)`` (m/s) and slowest frames it is compared
    with; the clips and rows, and which clip and frame a row is."""

    @property
    def skeleton(self) -> Skeleton: ...
    @property
    def joints(self) -> Joints: ...
    @property
    def up(self) -> UpAxis: ...
    @property
    def metres_per_unit(self) -> float: ...
    @property
    def fps(self) -> float: ...
    @property
    def smoothing(self) -> float: ...
    @property
    def floor(self) -> float: ...
    @property
    def skating(self) -> float: ...
    @property
    def peak_speed(self) -> np.ndarray: ...
    @property
    def slowest_speed(self) -> float: ...
    @property
    def clips(self) -> Sequence[Clip]: ...
    @property
    def num_rows(self) -> int: ...
    def where(self, row: int) -> tuple[str, int]: ...


def measure(db: Reference, motion: Motion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The actual ground velocity ``(F, 2)`` (m/s, ground axes in X, Y, Z order), facing ``(F,)`` (degrees)
    and world joint positions ``(F, J, 3)`` of a motion on the database's skeleton."""
    pos = motion.world().positions
    place, heading = ground_frames(pos, db.joints, db.up, motion.fps, db.smoothing)
    velocity = velocities(place, motion.fps, central=True) * db.metres_per_unit
    return ground_coordinates(velocity, db.up), np.degrees(heading), pos


def _stats(values: np.ndarray) -> dict[str, float]:
    if not len(values):
        return {"median": 0.0, "p90": 0.0, "max": 0.0}
    return {
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "max": float(np.max(values)),
    }


def _quality(db: Reference, motion: Motion, pos: np.ndarray, standing: np.ndarray) -> dict:
    """Foot skating, root jumps, the fastest joint and idle jitter of a motion, with their definitions."""
    feet = [db.skeleton.names[j] for j in db.joints.contacts]
    skating = ik_metrics.skating_ratio(motion, feet, up=db.up, metres_per_unit=db.metres_per_unit, ground=db.floor)
    jumps = metrics.root_jumps(pos[:, db.joints.hips], db.metres_per_unit)
    speeds = joint_speeds(pos * db.metres_per_unit, motion.fps)
    ratio = speeds.max(axis=0, initial=0.0) / np.where(db.peak_speed > 0, db.peak_speed, np.inf)
    slowest = db.slowest_speed
    jitter = metrics.idle_jitter(speeds, standing)
    return {
        "skating_ratio": {
            "result": skating,
            "database": db.skating,
            "definition": "kinema.ik.metrics.skating_ratio from the database's floor: the share of frame pairs "
            "at 20 frames/s in which a foot joint below 5 cm moves across the ground faster than 0.5 m/s, in "
            "the pair and over 5 frames (guided-motion-diffusion's calculate_skating_ratio)",
        },
        "root_jump_m": {
            "max": float(jumps.max(initial=0.0)),
            "definition": "second difference of the body joint's path: how far a frame lands from where "
            "the two before it were heading",
        },
        "peak_speed_ratio": {
            "max": float(ratio.max(initial=0.0)),
            "joint": db.skeleton.names[int(np.argmax(ratio))] if len(ratio) else "",
            "definition": "each joint's largest speed over its largest speed in the database",
        },
        "idle_jitter_m_per_s": {
            "result": jitter,
            "database_slowest": slowest,
            "goal": JITTER_GOAL * slowest,
            "frames": int(np.count_nonzero(standing)),
            "definition": f"the 95th percentile of every joint's speed over the frames in which the control has "
            f"stood still for {STILL_TIME:g} s or more; the database's slowest frames: the 5th percentile over "
            f"its frames of each frame's 95th-percentile joint speed; the goal is {JITTER_GOAL:g} times that",
        },
    }


def _per_frame(result: Synthesis, want: tuple[np.ndarray, np.ndarray], actual: tuple[np.ndarray, np.ndarray]) -> dict:
    db = result.db
    per_frame: dict[str, Sequence] = {
        "time": np.round(result.motion.times, 6).tolist(),
        "desired_velocity": np.round(want[0], 6).tolist(),
        "actual_velocity": np.round(actual[0], 6).tolist(),
        "desired_facing": np.round(want[1], 4).tolist(),
        "actual_facing": np.round(actual[1], 4).tolist(),
    }
    where = [db.where(int(r)) for r in result.rows]
    per_frame["clip"] = [w[0] for w in where]
    per_frame["clip_frame"] = [w[1] for w in where]
    if result.search_ms is not None:
        per_frame["search_ms"] = np.round(result.search_ms, 4).tolist()
    return per_frame


def summary(result: Synthesis, *, frames: bool = False) -> dict:
    """:meth:`Synthesis.summary`: errors count from :data:`.control.RESPONSE_TIME`
    after each key on; ``frames`` adds ``per_frame``: the desired and actual root velocity and facing,
    the database row shown (clip and frame) and the search time."""
    db, motion, control = result.db, result.motion, result.control
    velocity, facing, pos = measure(db, motion)
    times = motion.times
    want_v, want_f = control.at(times)
    settled = control.settled(times)
    v_err = np.linalg.norm(velocity - want_v, axis=1)
    f_err = np.abs(np.degrees(wrap_angle(np.radians(facing - want_f))))
    out = {
        "method": result.method,
        "frames": int(motion.num_frames),
        "fps": float(motion.fps),
        "duration_s": float(control.duration),
        "response_time_s": RESPONSE_TIME,
        "velocity_error_m_per_s": _stats(v_err[settled]),
        "facing_error_deg": _stats(f_err[settled]),
        **_quality(db, motion, pos, control.standing(times)),
        "database": {"clips": [c.label for c in db.clips], "rows": int(db.num_rows), "fps": float(db.fps)},
    }
    if result.search_ms is not None and result.searched is not None and result.searched.any():
        took = result.search_ms[result.searched]
        out["search_ms"] = {"count": int(result.searched.sum()), **_stats(took), "mean": float(took.mean())}
    if frames:
        out["per_frame"] = _per_frame(result, (want_v, want_f), (velocity, facing))
    return out


@dataclass(eq=False)
class Synthesis:
    """A synthesized motion, the database (or model: a :class:`Reference`) and control that made it, and
    what happened per frame.

    ``rows (F,)`` is the database row shown at each frame; ``searched (F,)`` marks the frames that
    searched and ``search_ms (F,)`` how long each took (None where nothing searched per frame: a
    motion-graph walk plans instead); ``method`` says how it was made. The control's left-out
    facings are filled in (:func:`resolve_facing`). :meth:`summary` measures it.
    """

    db: Reference
    control: Control
    motion: Motion
    rows: np.ndarray
    searched: np.ndarray | None = None
    search_ms: np.ndarray | None = None
    method: str = "matching"

    def summary(self, *, frames: bool = False) -> dict:
        """What the motion did against the control, as plain data (JSON-ready; see :mod:`.report`):
        errors, foot skating, root jumps, joint speeds, idle jitter; ``frames`` adds ``per_frame``."""
        return summary(self, frames=frames)
