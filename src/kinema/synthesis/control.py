"""Control files: what a scripted character is asked to do, key by key.

Control files (``kinema synth --control``) are JSON::

    {"duration": 30, "keys": [{"time": 0, "velocity": [0.0, 1.2], "facing": 90}, ...]}

Keys hold from their time to the next key's (sorted by time). ``velocity`` is metres per second
along the ground plane's two axes in X, Y, Z order (``[vx, vz]`` for a Y-up database, ``[vx, vy]``
for a Z-up one); ``facing`` is degrees (:func:`kinema.body.ground_axes`: for Y-up, ``(sin f, 0, cos f)``,
a right-hand turn about +Y from +Z), and when left out the direction of the velocity (or, standing
still, the facing before).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..body.ground import UpAxis, from_ground_coordinates, ground_axes
from ..errors import suggest
from .errors import SynthesisError

TOP_FIELDS = ("duration", "keys")
KEY_FIELDS = ("time", "velocity", "facing")
RESPONSE_TIME = 0.5  # seconds after a key during which the errors are not counted
STILL_TIME = 1.0  # seconds a stop takes: idle jitter counts from this long after a key that stands still


@dataclass(frozen=True)
class ControlKey:
    """From ``time`` on: move at ``velocity`` (m/s, two ground components) facing ``facing`` (degrees)."""

    time: float
    velocity: tuple[float, float]
    facing: float


@dataclass(frozen=True)
class Control:
    """A scripted input: keys held piecewise constant for ``duration`` seconds."""

    duration: float
    keys: tuple[ControlKey, ...]

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The desired velocity ``(F, 2)`` (m/s) and facing ``(F,)`` (degrees) at ``times``."""
        starts = np.array([k.time for k in self.keys])
        k = np.maximum(np.searchsorted(starts, np.asarray(times), side="right") - 1, 0)
        velocity = np.array([key.velocity for key in self.keys])[k]
        facing = np.array([key.facing for key in self.keys])[k]
        return velocity, facing

    def settled(self, times: np.ndarray, response: float = RESPONSE_TIME) -> np.ndarray:
        """Which ``times`` are ``response`` seconds or more past the last key (the errors there count)."""
        starts = np.array([k.time for k in self.keys])
        k = np.searchsorted(starts, np.asarray(times), side="right") - 1
        return (k >= 0) & (np.asarray(times) - starts[np.maximum(k, 0)] >= response - 1e-9)

    def standing(self, times: np.ndarray, still: float = STILL_TIME) -> np.ndarray:
        """Which ``times`` the control has asked to stand still for ``still`` seconds or more (zero velocity,
        that long past the key that asked it): where idle jitter is measured."""
        velocity, _ = self.at(times)
        return ~np.any(velocity, axis=1) & self.settled(times, still)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def control_from_data(data: Any, source: str = "<control>") -> Control:
    """A :class:`Control` from a parsed control file; a :class:`SynthesisError` names what is wrong."""

    def fail(message: str) -> SynthesisError:
        return SynthesisError(f"{source}: {message}")

    def unknown(table: Mapping, allowed: Sequence[str], where: str) -> None:
        extra = [k for k in table if k not in allowed]
        if extra:
            hint = suggest(str(extra[0]), allowed)
            raise fail(f"{where}unknown field {extra[0]!r}{hint}; expected {', '.join(allowed)}")

    if not isinstance(data, dict):
        raise fail(f"expected an object with 'duration' and 'keys', found {type(data).__name__}")
    unknown(data, TOP_FIELDS, "")
    duration = data.get("duration")
    if not _number(duration) or not duration > 0:
        raise fail(f"expected 'duration' = seconds (a number > 0), got {duration!r}")
    keys = data.get("keys")
    if not isinstance(keys, list) or not keys:
        raise fail('expected \'keys\' = a list of {"time", "velocity", "facing"} objects')
    out: list[ControlKey] = []
    for i, key in enumerate(keys):
        where = f"keys[{i}]: "
        if not isinstance(key, dict):
            raise fail(f"{where}expected an object with a time and a velocity, found {key!r}")
        unknown(key, KEY_FIELDS, where)
        t = key.get("time")
        if not _number(t) or not t >= 0:
            raise fail(f"{where}expected 'time' = seconds (a number >= 0), got {t!r}")
        if out and t <= out[-1].time:
            raise fail(f"{where}keys must be sorted by time: time {t:g} comes after {out[-1].time:g} (keys[{i - 1}])")
        v = key.get("velocity")
        if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v)):
            raise fail(f"{where}expected 'velocity' = [a, b] metres per second along the ground, got {v!r}")
        f = key.get("facing")
        if f is not None and not _number(f):
            raise fail(f"{where}expected 'facing' = degrees, got {f!r}")
        out.append(ControlKey(float(t), (float(v[0]), float(v[1])), float("nan") if f is None else float(f)))
    return Control(float(duration), tuple(out))


def read_control(path: str | os.PathLike) -> Control:
    """Read a JSON control file (see the module's description)."""
    name = os.fspath(path)
    with open(name, "rb") as f:  # OSError propagates: the command line names the path
        data = f.read()
    try:
        table = json.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise SynthesisError(f"{name}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise SynthesisError(f"{name}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    return control_from_data(table, name)


def resolve_facing(control: Control, up: UpAxis) -> Control:
    """The control with every left-out facing filled in (degrees): the direction of the key's velocity,
    or standing still, the facing of the key before (0 for a first key)."""
    forward, left = ground_axes(up)
    keys, before = [], 0.0
    for key in control.keys:  # a loop over keys: each may continue the one before
        facing = key.facing
        if math.isnan(facing):
            v = from_ground_coordinates(np.array(key.velocity), up)
            moving = float(np.linalg.norm(v)) > 1e-9
            facing = math.degrees(math.atan2(v @ left, v @ forward)) if moving else before
        keys.append(ControlKey(key.time, key.velocity, facing))
        before = facing
    return Control(control.duration, tuple(keys))


def sample_control(control: Control, clips: Any) -> tuple[Control, np.ndarray, np.ndarray]:
    """A scripted control as the frames a character on ``clips`` (a database or a learned model: its
    ``up``, ``fps`` and ``frame_time``) plays it: the control with its facings resolved
    (:func:`resolve_facing`), and its ground velocities ``(F, 2)`` (m/s) and facings ``(F,)`` (degrees) at
    each of the ``round(duration * fps)`` output frames (at least one)."""
    control = resolve_facing(control, clips.up)
    frames = max(int(round(control.duration * clips.fps)), 1)
    velocity, facing = control.at(np.arange(frames) * clips.frame_time)
    return control, velocity, facing
