"""Augmentation: new clips from a clip, each a small pure function on the core, reproducible from a seed.

Each function takes a motion and a seed (an int, or a ``numpy.random.Generator``), draws its
parameters from ``numpy.random.default_rng(seed)`` and returns the new motion with the
parameters it drew (a dict, for the manifest); the same motion and seed always give the same
clip, and the input is never changed.

* :func:`left_right_mirror` (recipe ``mirror``): left and right swapped
  (:func:`kinema.editing.mirror`; no randomness).
* :func:`random_rotation` (``rotate``): turned about the up axis by an angle drawn from
  ``degrees`` (uniform), about the body's first ground point (:func:`kinema.editing.rotate`).
* :func:`random_speed` (``speed``): played faster or slower by a factor drawn log-uniformly
  from ``factors`` (:func:`kinema.editing.time_warp`, same frame rate, more or fewer frames).
* :func:`random_translation` (``translate``): moved on the ground plane by a point drawn
  uniformly from a disc of ``radius`` metres (:func:`kinema.editing.translate`).
* :func:`random_noise` (``noise``): Gaussian noise on rotations (each joint's local rotation
  turned by a rotation vector with ``rotation_degrees`` standard deviation per component) and
  on positions (each position channel's translation, ``position_metres`` per component).
* :func:`random_frame_drop` (``drop``): each frame after the first dropped with probability
  ``rate``; the rest keep the clip's frame time (a capture that lost frames).

A recipe such as ``mirror,rotate:4`` (:func:`parse_recipe`) asks a batch for augmented copies:
``rotate:4`` is four rotated copies, each with its own seed drawn from the batch seed, the
clip's path and the copy's place in the recipe (:func:`copy_seed`), so any copy can be made
again alone: ``random_rotation(motion, seed)`` with the seed the manifest records.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..editing import mirror, root, timing
from ..editing.sampling import decode, encode
from ..errors import DatasetError, suggest
from ..figure import UpAxis, guess_units, up_axis
from ..motion import Motion
from ..rotations import quat_from_axis_angle, quat_mul

Seed = int | np.random.Generator


def _rng(seed: Seed) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def left_right_mirror(motion: Motion, seed: Seed | None = None) -> tuple[Motion, dict]:
    """The clip mirrored left to right (the seed is not used: there is nothing to draw)."""
    return mirror(motion), {}


def random_rotation(
    motion: Motion, seed: Seed, *, degrees: tuple[float, float] = (-180.0, 180.0), up: UpAxis | str | None = None
) -> tuple[Motion, dict]:
    """The clip turned about the up axis by an angle drawn uniformly from ``degrees``; and the angle."""
    angle = float(_rng(seed).uniform(*degrees))
    return root.rotate(motion, angle, up=up), {"degrees": angle}


def random_speed(motion: Motion, seed: Seed, *, factors: tuple[float, float] = (0.8, 1.25)) -> tuple[Motion, dict]:
    """The clip played ``factor`` times as fast (drawn log-uniformly from ``factors``); and the factor."""
    lo, hi = factors
    if not 0 < lo <= hi:
        raise DatasetError(f"speed factors must be positive and increasing, got {factors}")
    factor = float(np.exp(_rng(seed).uniform(np.log(lo), np.log(hi))))
    return timing.time_warp(motion, speed=factor), {"factor": factor}


def random_translation(
    motion: Motion,
    seed: Seed,
    *,
    radius: float = 1.0,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
) -> tuple[Motion, dict]:
    """The clip moved on the ground plane by a point drawn uniformly from a disc of ``radius`` metres;
    and the offset in metres."""
    axis = up_axis(motion, up)
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(motion, axis).metres_per_unit
    rng = _rng(seed)
    r, t = radius * np.sqrt(rng.uniform()), rng.uniform(0.0, 2.0 * np.pi)
    offset = np.zeros(3)
    a, b = (k for k in range(3) if k != axis.axis)
    offset[a], offset[b] = r * np.cos(t), r * np.sin(t)
    return root.translate(motion, offset / mpu), {"offset_m": offset.tolist()}


def random_noise(
    motion: Motion,
    seed: Seed,
    *,
    rotation_degrees: float = 1.0,
    position_metres: float = 0.01,
    metres_per_unit: float | None = None,
) -> tuple[Motion, dict]:
    """The clip with Gaussian noise on every local rotation and every position channel's translation.

    A joint's rotation ``q`` becomes ``q * exp(e)`` for a rotation vector ``e`` with
    ``rotation_degrees`` standard deviation per component; each translation that a position
    channel carries moves by ``position_metres`` per component. Joints without the channels for
    part of the noise keep the part they can express.
    """
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(motion).metres_per_unit
    rng = _rng(seed)
    quats, trans = decode(motion)
    shake = rng.normal(0.0, np.radians(rotation_degrees), size=quats.shape[:-1] + (3,))
    quats = quat_mul(quats, quat_from_axis_angle(shake))
    moved = np.unique(motion.skeleton.position_channels[0])
    trans[:, moved] += rng.normal(0.0, position_metres / mpu, size=(len(trans), len(moved), 3))
    return encode(motion, quats, trans), {"rotation_degrees": rotation_degrees, "position_metres": position_metres}


def random_frame_drop(motion: Motion, seed: Seed, *, rate: float = 0.1) -> tuple[Motion, dict]:
    """The clip with each frame after the first dropped with probability ``rate``; and how many went."""
    if not 0 <= rate < 1:
        raise DatasetError(f"the frame drop rate must be at least 0 and less than 1, got {rate}")
    keep = _rng(seed).uniform(size=motion.num_frames) >= rate
    keep[:1] = True
    kept = np.flatnonzero(keep)
    return motion[kept], {"dropped": int(motion.num_frames - len(kept))}


AUGMENTATIONS: dict[str, Callable[..., tuple[Motion, dict]]] = {  # by recipe name
    "mirror": left_right_mirror,
    "rotate": random_rotation,
    "speed": random_speed,
    "translate": random_translation,
    "noise": random_noise,
    "drop": random_frame_drop,
}
_NEEDS_UP = ("rotate", "translate")
_NEEDS_UNITS = ("translate", "noise")
MAX_COPIES = 1000


@dataclass(frozen=True)
class Recipe:
    """One item of a recipe: ``count`` copies made with the augmentation ``name``."""

    name: str
    count: int = 1

    def tag(self, k: int) -> str:
        """The name of copy ``k`` (0-based) in output file names: ``mirror``, ``rotate3``."""
        return self.name if self.count == 1 else f"{self.name}{k + 1}"

    def __str__(self) -> str:
        return self.name if self.count == 1 else f"{self.name}:{self.count}"


def parse_recipe(text: str | None) -> tuple[Recipe, ...]:
    """``"mirror,rotate:4"`` as recipes; ``DatasetError`` for an unknown name or a bad count."""
    if not text or not text.strip():
        return ()
    out: list[Recipe] = []
    for item in text.split(","):
        item = item.strip()
        name, _, count_text = item.partition(":")
        name = name.strip()
        if name not in AUGMENTATIONS:
            raise DatasetError(
                f"unknown augmentation {name!r}{suggest(name, AUGMENTATIONS)}; expected NAME or NAME:COUNT "
                f"with NAME one of {', '.join(AUGMENTATIONS)}"
            )
        count = 1
        if count_text:
            try:
                count = int(count_text)
            except ValueError:
                raise DatasetError(f"{item!r}: the count after ':' must be a whole number of copies") from None
        if not 1 <= count <= MAX_COPIES:
            raise DatasetError(f"{item!r}: the count must be 1 to {MAX_COPIES} copies")
        if name == "mirror" and count != 1:
            raise DatasetError(f"{item!r}: mirroring makes one copy (there is nothing to draw); give 'mirror'")
        if any(r.name == name for r in out):
            raise DatasetError(f"{name!r} is in the recipe twice; give it once with a count ({name}:N)")
        out.append(Recipe(name, count))
    return tuple(out)


def copy_seed(seed: int, path: str, recipe: Recipe, k: int) -> int:
    """The seed of copy ``k`` of ``recipe`` for the clip at ``path``: the same on every machine and run."""
    text = f"{seed}\n{path}\n{recipe.name}\n{k}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") >> 1


def apply(
    recipe: Recipe, motion: Motion, seed: int, *, up: UpAxis | str | None = None, metres_per_unit: float | None = None
) -> tuple[Motion, dict]:
    """One copy by ``recipe``'s augmentation with ``seed`` (the clip's up axis and scale passed on)."""
    options: dict = {}
    if recipe.name in _NEEDS_UP:
        options["up"] = up
    if recipe.name in _NEEDS_UNITS:
        options["metres_per_unit"] = metres_per_unit
    return AUGMENTATIONS[recipe.name](motion, seed, **options)


def describe(tag: str, seed: int, params: dict) -> str:
    """The manifest's recipe of one copy: ``rotate2 seed=123 degrees=-36.52``."""
    words = [tag] + ([] if tag == "mirror" else [f"seed={seed}"])
    for key, value in params.items():
        if isinstance(value, list):
            value = ",".join(f"{v:.6g}" for v in value)
        elif isinstance(value, float):
            value = f"{value:.6g}"
        words.append(f"{key}={value}")
    return " ".join(words)
