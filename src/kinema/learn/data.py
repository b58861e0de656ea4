"""Training data for a phase-functioned network: inputs, outputs and phases of every frame of a database.

Everything comes from a matching database (:func:`kinema.synthesis.build_database`, built with
``require_future=False`` so short clips stay): its clips at one rate, mirrored copies, the body
roles, ground frames (:mod:`kinema.synthesis.features`: the hips on the ground, facing across the
thighs, smoothed) and foot contacts (:func:`kinema.ik.detect_contacts`). Lengths are metres (the
database's unit guess), angles radians, rates per second; "the character's frame" is a frame's
ground frame, positions and vectors in it as :func:`kinema.body.to_heading_frame` sees them.

A row ``t`` of a clip (every frame but its first) predicts frame ``t`` from frame ``t - 1``, as in
Holden, Komura and Saito (2017):

* **inputs**: the trajectory of frame ``t``, :data:`TRAJECTORY` points from 1 s before to 5/6 s
  after it, a sixth of a second apart (12 at any rate), their positions (forward, left) and
  facings (cos, sin of the turn) in frame ``t``'s ground frame; then frame ``t - 1``'s joint
  positions and velocities (backward differences) in its own ground frame. Beyond a clip's ends,
  the trajectory goes on at the clip's ground velocity and turn rate over its nearest quarter second.
* **outputs**: the ground frame's velocity (forward, left) and turn rate from ``t`` to ``t + 1``,
  seen from ``t`` (the database's ``step`` and ``turn``, per second); the phase's rate; both
  feet's contacts (0 or 1); the future trajectory, :data:`FUTURE` points after ``t`` in ``t``'s
  ground frame (what the runtime blends with the user's); frame ``t``'s joint positions,
  velocities and local rotations (6D: :func:`kinema.rotations.sixd_from_matrix`, the roots'
  in the ground frame).
* **phase**: :func:`.phase.contact_phase` of the clip, standing where its ground frame moves slower
  than :data:`.phase.STANDING_SPEED`.

The one loop is over clips; each clip is whole-array.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..body.ground import ground_axes, to_heading_frame, velocities
from ..rotations import matrix_from_quat, sixd_from_matrix
from ..synthesis.database import Database
from ..synthesis.features import trajectory_columns
from .phase import STANDING_SPEED, TAU, contact_phase

TRAJECTORY = np.arange(-6, 6)  # trajectory samples, in sixths of a second from the frame (-1 s to +5/6 s)
FUTURE = np.arange(1, 6)  # the future samples the network predicts
SAMPLE_TIME = 1.0 / 6.0  # seconds between trajectory samples
EDGE_TIME = 0.25  # seconds at a clip's end whose mean velocity carries its trajectory beyond it
STD_FLOOR = 1e-2  # the smallest standard deviation a feature is normalised by (its own unit)
VALIDATION_BLOCK = 1.0  # seconds: rows are held out for validation in blocks this long


def input_layout(num_joints: int) -> dict[str, int]:
    """The input groups and their sizes, in order."""
    k = len(TRAJECTORY)
    return {
        "trajectory_position": 2 * k,
        "trajectory_direction": 2 * k,
        "joint_position": 3 * num_joints,
        "joint_velocity": 3 * num_joints,
    }


def output_layout(num_joints: int) -> dict[str, int]:
    """The output groups and their sizes, in order."""
    k = len(FUTURE)
    return {
        "root_velocity": 2,
        "root_turn": 1,
        "phase_rate": 1,
        "contacts": 2,
        "trajectory_position": 2 * k,
        "trajectory_direction": 2 * k,
        "joint_position": 3 * num_joints,
        "joint_velocity": 3 * num_joints,
        "joint_rotation": 6 * num_joints,
    }


def groups(layout: Mapping[str, int]) -> dict[str, slice]:
    """Each group's columns."""
    out, start = {}, 0
    for name, size in layout.items():
        out[name] = slice(start, start + size)
        start += size
    return out


@dataclass(frozen=True)
class Normalization:
    """Per-feature statistics: ``x = (raw - mean) / std``; ``std`` is at least :data:`STD_FLOOR`, divided
    by its group's weight (a smaller weight: the network hears the group less)."""

    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray


def normalization(
    x: np.ndarray,
    y: np.ndarray,
    rows: np.ndarray,
    layout: Mapping[str, int],
    weights: Mapping[str, float] | None = None,
) -> Normalization:
    """The statistics of the inputs ``x`` and outputs ``y`` over ``rows`` (the training rows);
    ``weights`` (input group -> weight, default 1) weighs the input groups (the paper hears the
    trajectory more than the previous pose by such weights)."""
    xs = np.maximum(x[rows].std(axis=0), STD_FLOOR)
    for name, cols in groups(layout).items():
        xs[cols] /= float((weights or {}).get(name, 1.0))
    ys = np.maximum(y[rows].std(axis=0), STD_FLOOR)
    return Normalization(x[rows].mean(axis=0), xs, y[rows].mean(axis=0), ys)


@dataclass(eq=False)
class TrainingData:
    """Every row's raw inputs ``x (N, Din)`` and outputs ``y (N, Dout)``, its phase ``(N,)`` (radians,
    in ``[0, 2 pi)``), its clip in the database ``(N,)`` and frame in it ``(N,)``; each clip's unwrapped
    phase per frame (``clip_phase``, a list over the database's clips) and which frames stand."""

    db: Database
    x: np.ndarray
    y: np.ndarray
    phase: np.ndarray
    clip: np.ndarray
    frame: np.ndarray
    clip_phase: list[np.ndarray] = field(default_factory=list)
    clip_standing: list[np.ndarray] = field(default_factory=list)

    @property
    def input_layout(self) -> dict[str, int]:
        return input_layout(self.db.skeleton.num_joints)

    @property
    def output_layout(self) -> dict[str, int]:
        return output_layout(self.db.skeleton.num_joints)

    @property
    def num_rows(self) -> int:
        return len(self.x)

    def validation_rows(self, share: float, seed: int = 0) -> np.ndarray:
        """Which rows ``(N,)`` to hold out: ``share`` of the blocks of :data:`VALIDATION_BLOCK` seconds,
        picked from ``seed``; a clip and its mirror image hold out the same blocks (a mirrored row would
        otherwise be its twin in training)."""
        names = [c.name for c in self.db.clips]
        source = np.array([sorted(set(names)).index(n) for n in names])[self.clip]
        block = (self.frame / (VALIDATION_BLOCK * self.db.fps)).astype(np.int64)
        keys, which = np.unique(np.stack([source, block], axis=1), axis=0, return_inverse=True)
        count = int(round(share * len(keys)))
        if share > 0:
            count = min(max(count, 1), len(keys) - 1)
        held = np.random.default_rng(seed).permutation(len(keys))[:count]
        return np.isin(which.reshape(-1), held)


def _beyond(place: np.ndarray, heading: np.ndarray, at: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The ground frames at frames ``at`` (any integers) of a clip's ``place (F, 3)`` / ``heading (F,)``,
    carried on past its ends at the mean velocity and turn rate of its nearest :data:`EDGE_TIME` seconds."""
    frames = len(place)
    edge = min(max(int(round(EDGE_TIME * fps)), 1), frames - 1)
    inside = np.clip(at, 0, frames - 1)
    before = np.minimum(at, 0)[..., None]
    after = np.maximum(at - (frames - 1), 0)[..., None]
    if edge < 1:
        return place[inside], heading[inside]
    v0, v1 = (place[edge] - place[0]) / edge, (place[-1] - place[-1 - edge]) / edge
    w0, w1 = (heading[edge] - heading[0]) / edge, (heading[-1] - heading[-1 - edge]) / edge
    return place[inside] + before * v0 + after * v1, heading[inside] + before[..., 0] * w0 + after[..., 0] * w1


def _trajectory(place: np.ndarray, heading: np.ndarray, samples: np.ndarray, db: Database) -> np.ndarray:
    """Trajectory columns ``(F, 4K)`` of every frame: samples (in :data:`SAMPLE_TIME` steps) in its ground frame."""
    at = np.arange(len(place))[:, None] + np.round(samples * SAMPLE_TIME * db.fps).astype(np.int64)
    where, facing = _beyond(place, heading, at, db.fps)
    local = to_heading_frame(where - place[:, None], heading, db.up) * db.metres_per_unit
    return trajectory_columns(local, facing - heading[:, None], db.up)


def clip_phase(db: Database, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Clip ``k``'s unwrapped phase ``(F,)`` and which of its frames stand ``(F,)``."""
    a, b = db.starts[k], db.starts[k + 1]
    speed = np.linalg.norm(velocities(db.place[a:b], db.fps, central=True), axis=-1) * db.metres_per_unit
    standing = speed < STANDING_SPEED
    return contact_phase(db.contact[a:b], standing, db.fps), standing


def _clip_rows(db: Database, k: int) -> dict[str, np.ndarray]:
    """Clip ``k``'s rows (whole-array): see the module's description."""
    a, b = db.starts[k], db.starts[k + 1]
    mpu, fps = db.metres_per_unit, db.fps
    place, heading = db.place[a:b], db.heading[a:b]
    local = db.positions(slice(a, b)) * mpu  # (F, J, 3) in each frame's ground frame
    forward = velocities(db.clip_positions[a:b], fps)  # x[t + 1] - x[t], per second
    backward = np.concatenate([forward[:1], forward[:-1]])  # x[t] - x[t - 1]
    velocity = to_heading_frame(backward, heading, db.up) * mpu
    sixd = sixd_from_matrix(matrix_from_quat(db.quats[a:b]))
    phase, standing = clip_phase(db, k)
    fwd, left = ground_axes(db.up)
    step = db.step[a:b] * (mpu * fps)
    n = b - a
    x = np.concatenate(
        [
            _trajectory(place, heading, TRAJECTORY, db)[1:],
            local[:-1].reshape(n - 1, -1),
            velocity[:-1].reshape(n - 1, -1),
        ],
        axis=1,
    )
    rate = np.diff(phase, append=2 * phase[-1] - phase[-2] if n > 1 else phase[-1]) * fps
    y = np.concatenate(
        [
            np.stack([step @ fwd, step @ left], axis=1),
            db.turn[a:b, None] * fps,
            rate[:, None],
            db.contact[a:b].astype(np.float64),
            _trajectory(place, heading, FUTURE, db),
            local.reshape(n, -1),
            velocity.reshape(n, -1),
            sixd.reshape(n, -1),
        ],
        axis=1,
    )[1:]
    return {
        "x": x,
        "y": y,
        "phase": np.mod(phase[1:], TAU),
        "frame": np.arange(1, n),
        "clip_phase": phase,
        "standing": standing,
    }


def prepare(db: Database) -> TrainingData:
    """The training data of every clip of ``db`` (clips of one frame give no rows)."""
    parts = [_clip_rows(db, k) for k in range(len(db.clips))]  # a loop over clips; each is whole-array
    return TrainingData(
        db=db,
        x=np.concatenate([p["x"] for p in parts]),
        y=np.concatenate([p["y"] for p in parts]),
        phase=np.concatenate([p["phase"] for p in parts]),
        clip=np.concatenate([np.full(len(p["x"]), k) for k, p in enumerate(parts)]),
        frame=np.concatenate([p["frame"] for p in parts]),
        clip_phase=[p["clip_phase"] for p in parts],
        clip_standing=[p["standing"] for p in parts],
    )


def training_data(
    clips: Sequence,
    names: Sequence[str] | None = None,
    *,
    mirror: bool = False,
    fps: float | None = None,
    joints: Mapping[str, str] | None = None,
    up: str | None = None,
) -> TrainingData:
    """:func:`prepare` of the database of ``clips`` (:func:`kinema.synthesis.build_database`, every clip kept)."""
    from ..synthesis.database import build_database

    db = build_database(clips, names, mirror=mirror, fps=fps, joints=joints, up=up, require_future=False)
    return prepare(db)
