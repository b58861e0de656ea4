"""Matching features per frame, in the character's ground frame.

The *ground frame* of a frame (Holden's "simulation bone") is where the character stands and
which way it faces: its hips projected onto the ground plane, facing the way the core's ground
frame says (:mod:`kinema.body.ground`: perpendicular to the line from the right thigh to the
left thigh), both smoothed over a fifth of a second so that the sway of each step does not
shake it. Headings are the core's (from the ground plane's forward axis).

The features of a frame (Clavet 2016; Holden et al. 2020), all in that frame's ground frame and
in metres (through the core's unit guess): both feet's positions and velocities, the hips'
velocity, and the root's future positions and facing directions at three horizons (1/3, 2/3
and 1 s). Frames too close to their clip's end to have the last horizon are not *valid*: the
search never returns them. Every group is normalised by its spread and weighted
(:data:`DEFAULT_WEIGHTS`). Everything here works on whole clips at once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..body.ground import UpAxis, facing_across, ground_axes, headings, on_ground, to_heading_frame, velocities
from ..body.roles import find_roles
from ..errors import JointError
from ..motion import Motion
from ..skeleton import Skeleton
from .errors import SynthesisError

HORIZONS = (1 / 3, 2 / 3, 1.0)  # seconds ahead of the trajectory samples
SMOOTHING = 0.2  # seconds: the Gaussian that smooths the ground frame's path and facing
FOOT_GROUPS = ("left_foot_position", "right_foot_position", "left_foot_velocity", "right_foot_velocity")
GROUPS = (*FOOT_GROUPS, "hips_velocity", "trajectory_position", "trajectory_direction")
DEFAULT_WEIGHTS = {
    "left_foot_position": 0.75,
    "right_foot_position": 0.75,
    "left_foot_velocity": 1.0,
    "right_foot_velocity": 1.0,
    "hips_velocity": 1.0,
    "trajectory_position": 1.0,
    "trajectory_direction": 1.5,
}
ROLES = ("left_foot", "right_foot", "left_toe", "right_toe", "left_thigh", "right_thigh", "hips")


@dataclass(frozen=True)
class Joints:
    """The joints the features follow (indices into the skeleton): body roles
    (:mod:`kinema.body.roles`); toes are ``-1`` when a leg has none."""

    left_foot: int
    right_foot: int
    left_toe: int
    right_toe: int
    left_thigh: int
    right_thigh: int
    hips: int

    def names(self, skeleton: Skeleton) -> dict[str, str]:
        """Each role's joint name (roles without a joint left out)."""
        return {role: skeleton.names[j] for role in ROLES if (j := getattr(self, role)) >= 0}

    @property
    def contacts(self) -> tuple[int, int]:
        """The joints that touch the ground: each foot's toe, or its ankle where it has none."""
        return (
            self.left_toe if self.left_toe >= 0 else self.left_foot,
            self.right_toe if self.right_toe >= 0 else self.right_foot,
        )


def find_joints(motion: Motion, given: Mapping[str, str] | None = None) -> Joints:
    """The feature joints of ``motion``'s skeleton: its body roles (:func:`kinema.body.find_roles`),
    those ``given`` (role -> joint name) in their place."""
    given = dict(given or {})
    unknown = sorted(set(given) - set(ROLES))
    if unknown:
        raise SynthesisError(f"unknown joint role {unknown[0]!r}: roles are {', '.join(ROLES)}")
    try:
        roles = find_roles(motion, given)
    except JointError as exc:
        raise SynthesisError(str(exc)) from None
    missing = [r for r in ROLES if r not in roles and not r.endswith("_toe")]
    if missing:
        raise SynthesisError(
            f"no {missing[0].replace('_', ' ')} found (kinema roles FILE shows the body roles found); "
            f"give it as {missing[0]}=JOINT"
        )
    joints = Joints(**{role: int(roles.get(role, -1)) for role in ROLES})
    if joints.left_foot == joints.right_foot or joints.left_thigh == joints.right_thigh:
        raise SynthesisError("the left and right feet (and thighs) must be different joints")
    return joints


def ground_frames(
    positions: np.ndarray, joints: Joints, up: UpAxis, fps: float, smoothing: float = SMOOTHING
) -> tuple[np.ndarray, np.ndarray]:
    """Ground positions ``(F, 3)`` (file units, on the plane through the origin) and unwrapped
    headings ``(F,)`` of a clip's world joint positions ``(F, J, 3)``, smoothed over ``smoothing``
    seconds (a Gaussian's standard deviation; 0 for none)."""
    place = on_ground(positions[:, joints.hips], up)
    facing = facing_across(positions[:, joints.left_thigh] - positions[:, joints.right_thigh], up)
    sigma = smoothing * fps
    if sigma > 0 and len(positions) > 1:
        place = gaussian_filter1d(place, sigma, axis=0, mode="nearest")
        facing = gaussian_filter1d(facing, sigma, axis=0, mode="nearest")
    return place, np.unwrap(headings(facing, up))


def trajectory_columns(local_positions: np.ndarray, turns: np.ndarray, up: UpAxis) -> np.ndarray:
    """The trajectory features ``(..., 4K)``: future positions ``(..., K, 3)`` seen from the present
    ground frame as (forward, left) pairs, then the future facings' (cos, sin) of their turns ``(..., K)``."""
    forward, left = ground_axes(up)
    pos = np.stack([local_positions @ forward, local_positions @ left], axis=-1)
    direction = np.stack([np.cos(turns), np.sin(turns)], axis=-1)
    lead = pos.shape[:-2]
    return np.concatenate([pos.reshape(lead + (-1,)), direction.reshape(lead + (-1,))], axis=-1)


def horizon_frames(fps: float, horizons: Sequence[float] = HORIZONS) -> np.ndarray:
    """The horizons in whole frames at ``fps`` (at least one frame each)."""
    return np.maximum(np.round(np.asarray(horizons, dtype=np.float64) * fps).astype(np.int64), 1)


def group_sizes(horizons: Sequence[float] = HORIZONS) -> dict[str, int]:
    """Columns per feature group, in order."""
    k = len(horizons)
    sizes = {g: 3 for g in (*FOOT_GROUPS, "hips_velocity")}
    return {**sizes, "trajectory_position": 2 * k, "trajectory_direction": 2 * k}


def clip_features(
    positions: np.ndarray,
    place: np.ndarray,
    heading: np.ndarray,
    joints: Joints,
    up: UpAxis,
    fps: float,
    metres_per_unit: float,
    horizons: Sequence[float] = HORIZONS,
) -> tuple[np.ndarray, np.ndarray]:
    """Raw (unnormalised) features ``(F, D)`` of one clip, and which frames have a future ``(F,)``.

    ``positions`` are the clip's world joint positions ``(F, J, 3)``, ``place`` and ``heading``
    its ground frames (:func:`ground_frames`). Velocities are central differences (one-sided at
    the clip's ends) at ``fps``. A frame without the last horizon ahead gets the clip's last
    frame as its future (its row is kept for playback but is not valid for search).
    """
    frames = len(positions)
    feet = positions[:, [joints.left_foot, joints.right_foot]]
    velocity = velocities(positions[:, [joints.left_foot, joints.right_foot, joints.hips]], fps, central=True)
    foot_pos = to_heading_frame(feet - place[:, None], heading, up) * metres_per_unit
    vel = to_heading_frame(velocity, heading, up) * metres_per_unit
    ahead = horizon_frames(fps, horizons)
    future = np.minimum(np.arange(frames)[:, None] + ahead[None], frames - 1)  # (F, K)
    local_future = to_heading_frame(place[future] - place[:, None], heading, up) * metres_per_unit
    traj = trajectory_columns(local_future, heading[future] - heading[:, None], up)
    raw = np.concatenate([foot_pos[:, 0], foot_pos[:, 1], vel[:, 0], vel[:, 1], vel[:, 2], traj], axis=1)
    valid = np.arange(frames) + ahead[-1] <= frames - 1
    return raw, valid


def normalization(
    raw: np.ndarray, valid: np.ndarray, weights: Mapping[str, float], horizons: Sequence[float] = HORIZONS
) -> tuple[np.ndarray, np.ndarray]:
    """Per-column offset and scale ``(D,)``: the valid rows' mean, and each group's spread (the mean of
    its columns' standard deviations) divided by the group's weight (weight 0: the group is left
    out, its columns all 0). A group that does not vary (one standing clip) keeps its spread at 1."""
    rows = raw[valid]
    offset = rows.mean(axis=0)
    scale = np.empty(raw.shape[1])
    start = 0
    for group, size in group_sizes(horizons).items():
        spread = float(rows[:, start : start + size].std(axis=0).mean())
        weight = float(weights.get(group, DEFAULT_WEIGHTS[group]))
        if not weight >= 0:
            raise SynthesisError(f"feature weight {group}={weight}: weights must be 0 or more")
        scale[start : start + size] = (spread if spread > 1e-9 else 1.0) / weight if weight > 0 else np.inf
        start += size
    return offset, scale
