"""Shared pieces of the synthesis tests: the two databases the issue names, and a scripted control."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.spatial.transform import Rotation

import kinema
from kinema.synthesis import database
from kinema.synthesis.control import Control, ControlKey

from .conftest import corpus_file, mocap_file

# the mocap-db clips long enough to have a 1 s future (walk_forward is 1 s, run_forward 0.75 s)
MOCAP_CLIPS = (
    "games105_idle.bvh",
    "games105_walkF.bvh",
    "games105_walk_and_turn_left.bvh",
    "games105_walk_and_turn_right.bvh",
)
LAFAN = "lafan1_bvhtools_test.bvh"
LAFAN_START = 100  # LaFAN1 takes begin in a T-pose (frames 0-80 here); the published demos cut it too


def mocap_paths() -> list[str]:
    return [str(mocap_file(name)) for name in MOCAP_CLIPS]


@cache
def mocap_database() -> database.Database:
    """The mocap-db's four usable clips with their mirror images (60 fps, metres, Y up)."""
    paths = mocap_paths()
    return database.build_database([kinema.read_bvh(p) for p in paths], list(MOCAP_CLIPS), mirror=True)


@cache
def lafan_clip() -> kinema.Motion:
    return kinema.read_bvh(corpus_file(LAFAN))[LAFAN_START:]


@cache
def lafan_database() -> database.Database:
    """LaFAN1's four minutes of walking (after the T-pose) with the mirror image (30 fps, centimetres)."""
    return database.build_database([lafan_clip()], [LAFAN], mirror=True)


def key(time: float, speed: float, facing: float) -> ControlKey:
    """A key walking at ``speed`` m/s toward ``facing`` degrees (velocity along the facing, Y-up)."""
    f = np.radians(facing)
    return ControlKey(time, (speed * np.sin(f), speed * np.cos(f)), facing)


def script(walk: float, slow: float) -> Control:
    """60 s of starts, stops, turns (90, 120, 180 degrees) and speed changes."""
    keys = (
        key(0, 0, 0),
        key(2, walk, 0),
        key(8, walk, 90),
        key(14, 0, 90),
        key(17, walk, 90),
        key(22, walk, -30),
        key(28, walk, 150),
        key(34, 0, 150),
        key(37, slow, 60),
        key(43, walk, 60),
        key(48, walk, -90),
        key(54, 0, -90),
    )
    return Control(60.0, keys)


# -- measures written here, independent of what synthesis measures itself with ------------------------
def world_positions(motion: kinema.Motion) -> np.ndarray:
    """World joint positions ``(F, J, 3)`` from a motion's channel values by BVH's rules, with scipy's
    Rotation (not kinema's kinematics): a joint's rotation channels compose in file order about its own
    turned axes (intrinsic), its position channels replace its OFFSET's coordinates (kinema's default)."""
    skel, values, frames = motion.skeleton, motion.values, motion.num_frames
    assert motion.offset_rule == "replace"
    rotations: list[Rotation] = []
    out = np.zeros((frames, skel.num_joints, 3))
    column = 0
    for j, channels in enumerate(skel.channels):
        local = np.tile(np.asarray(skel.offsets[j], dtype=np.float64), (frames, 1))
        axes, angles = "", []
        for name in channels:
            if name.endswith("position"):
                local[:, "XYZ".index(name[0])] = values[:, column]
            else:
                axes += name[0].upper()
                angles.append(values[:, column])
            column += 1
        turn = Rotation.from_euler(axes, np.stack(angles, 1), degrees=True) if axes else Rotation.identity(frames)
        parent = int(skel.parents[j])
        assert parent < j
        if parent < 0:
            rotations.append(turn)
            out[:, j] = local
        else:
            rotations.append(rotations[parent] * turn)
            out[:, j] = out[:, parent] + rotations[parent].apply(local)
    return out


def speeds(positions: np.ndarray, fps: float) -> np.ndarray:
    """Point speeds ``(F, J)`` per second by central differences (one-sided at the ends)."""
    return np.linalg.norm(np.gradient(positions, axis=0), axis=-1) * fps


def at_rate(positions: np.ndarray, fps: float, rate: float) -> np.ndarray:
    """Positions ``(F, ...)`` linearly interpolated at ``rate`` frames per second from the first frame on."""
    t = np.arange(len(positions)) / fps
    u = np.arange(0.0, t[-1] + 1e-9, 1.0 / rate)
    flat = positions.reshape(len(positions), -1)
    out = np.stack([np.interp(u, t, flat[:, k]) for k in range(flat.shape[1])], 1)
    return out.reshape((len(u),) + positions.shape[1:])


def skating(feet: np.ndarray, fps: float, up: int, floor: float) -> tuple[int, int]:
    """Guided-motion-diffusion's foot skating (``calculate_skating_ratio``, Karunratanakul et al. 2023),
    written from its reference code: feet ``(F, 2, 3)`` in metres resampled to 20 frames/s; a frame pair
    skates when a foot is below 5 cm in both frames and moves across the ground faster than 0.5 m/s, in
    the pair and averaged over 5 pairs (zero padded). Returns (skating pairs, pairs)."""
    pts = at_rate(feet, fps, 20.0)
    height = pts[..., up] - floor
    ground = np.delete(pts, up, axis=-1)
    vel = np.linalg.norm(np.diff(ground, axis=0), axis=-1) * 20.0
    avg = uniform_filter1d(vel, size=5, axis=0, mode="constant", origin=0)
    contact = (height[:-1] < 0.05) & (height[1:] < 0.05)
    skate = contact & (vel > 0.5) & (avg > 0.5)
    return int(np.any(skate, axis=1).sum()), len(skate)


def ground_motion(
    positions: np.ndarray, body: int, hips: tuple[int, int], fps: float, up: str = "y", window: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """The body joint's velocity along the ground ``(F, 2)`` (m/s, the ground's axes in X, Y, Z order) and
    facing ``(F,)`` (degrees, the control files' convention), each over ``window`` seconds centred on the
    frame: the move from its start to its end, and the mean facing of the hip line (left minus right hip,
    turned a quarter about up) in it."""
    axis = "xyz".index(up)
    flat = [a for a in range(3) if a != axis]
    n, half = len(positions), max(int(round(window * fps / 2)), 1)
    lo, hi = np.maximum(np.arange(n) - half, 0), np.minimum(np.arange(n) + half, n - 1)
    path = positions[:, body][:, flat]
    velocity = (path[hi] - path[lo]) / ((hi - lo)[:, None] / fps)
    u = np.eye(3)[axis]
    facing = np.cross(positions[:, hips[0]] - positions[:, hips[1]], u)
    sums = np.concatenate([np.zeros((1, 3)), np.cumsum(facing / np.linalg.norm(facing, axis=1, keepdims=True), 0)])
    mean = sums[hi + 1] - sums[lo]
    forward = np.eye(3)[(axis + 1) % 3]
    left = np.cross(u, forward)
    return velocity, np.degrees(np.arctan2(mean @ left, mean @ forward))


@dataclass(frozen=True)
class Rig:
    """What a test measures a database's motion by, named here: the body joint, the hips whose line
    faces, the toes that touch the ground, metres per file unit, and the clips the database was built from."""

    body: str
    hips: tuple[str, str]
    toes: tuple[str, str]
    metres_per_unit: float
    clips: tuple[kinema.Motion, ...]

    def index(self, motion: kinema.Motion, names: Sequence[str]) -> list[int]:
        return [motion.skeleton.names.index(n) for n in names]


@cache
def mocap_rig() -> Rig:
    clips = tuple(kinema.read_bvh(p) for p in mocap_paths())
    return Rig("RootJoint", ("lHip", "rHip"), ("lToeJoint", "rToeJoint"), 1.0, clips)  # GAMES-105 is in metres


@cache
def lafan_rig() -> Rig:
    return Rig("Hips", ("LeftUpLeg", "RightUpLeg"), ("LeftToe", "RightToe"), 0.01, (lafan_clip(),))  # centimetres


def mirrored_name(name: str) -> str:
    """The joint a mirror image swaps ``name`` with (GAMES-105's ``lHip``/``rHip``, LaFAN1's ``LeftFoot``...)."""
    for a, b in (("Left", "Right"), ("Right", "Left")):
        if a in name:
            return name.replace(a, b)
    if len(name) > 1 and name[0] in "lr" and name[1].isupper():
        return ("r" if name[0] == "l" else "l") + name[1:]
    return name


def rig(name: str) -> Rig:
    """The rig of ``"mocap-db"`` or ``"lafan1"``."""
    return {"mocap-db": mocap_rig, "lafan1": lafan_rig}[name]()


@cache
def clip_reference(name: str) -> dict:
    """From the clips themselves (this module's FK): each joint's peak speed (m/s, the larger of it and its
    mirror image's), the floor (the toes' lowest height), the pooled skating ratio from it, and the
    database's slowest frames (the 5th percentile over frames, at 60 frames/s or slower, of each
    frame's 95th-percentile joint speed), all at the database's rate (the clips' slowest)."""
    r = rig(name)
    first = r.clips[0]
    rate = min(c.fps for c in r.clips)
    up = kinema.guess_up_axis(first).axis
    names = first.skeleton.names  # every clip's joints in the first clip's order
    positions = [world_positions(c)[:, r.index(c, names)] * r.metres_per_unit for c in r.clips]
    toes = r.index(first, r.toes)
    floor = min(float(p[:, toes, up].min()) for p in positions)
    counts = np.array([skating(p[:, toes], c.fps, up, floor) for p, c in zip(positions, r.clips)])
    joint_speeds = [speeds(at_rate(p, c.fps, rate), rate) for p, c in zip(positions, r.clips)]
    peak = np.max([s.max(axis=0) for s in joint_speeds], axis=0)
    peak = np.maximum(peak, peak[[names.index(mirrored_name(n)) for n in names]])
    slowest = float(np.percentile(np.concatenate([np.percentile(s, 95, axis=1) for s in joint_speeds]), 5))
    return {"peak": peak, "floor": floor, "skating": counts[:, 0].sum() / counts[:, 1].sum(), "slowest": slowest}
