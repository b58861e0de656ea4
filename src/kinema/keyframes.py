"""Keyframe animation: key postures at given times, interpolated and baked to a :class:`Motion`.

An animator sets **keys**: at a time (seconds), the local rotation of some joints
and, optionally, the root's translation. :class:`Keyframes` keeps one **track**
per joint (the keys that set that joint) and one for the root translation, and
fills in the frames between keys when it is baked to a motion at any frame rate.

Rules, stated once:

* A joint's key sets the joint's whole local rotation (relative to its parent),
  not an offset from anything. Euler angles are in degrees unless
  ``degrees=False``, in the joint's own BVH channel order unless an ``order`` is
  given (intrinsic, as everywhere in kinema: ``"ZYX"`` means ``Rz @ Ry @ Rx``).
* A joint (or the root translation) with **no keys** holds the **base posture**
  for the whole animation: the skeleton's rest pose (no rotation, every joint at
  its OFFSET) unless a one-frame ``base`` motion is given. A track with one key
  holds that key. Before a track's first key it holds the first key, after its
  last key it holds the last.
* A key's ``interpolation`` and ``ease`` describe the segment that **leaves** the
  key, up to the same track's next key:

  - ``"step"``: hold this key's value until the next key (a jump there);
  - ``"linear"``: lerp the translation, slerp the rotation (shorter arc);
  - ``"smooth"``: a C1 cubic Hermite spline through the track's keys with
    automatic shape-preserving tangents (Fritsch-Carlson, as scipy's
    ``PchipInterpolator``; the "auto clamped" tangents of animation packages):
    the curve never overshoots a key, is flat at a key that is a local extreme
    and holds still between equal keys. The first and last keys' tangents follow
    the chord to their neighbour. Rotations use the same Hermite curve on the
    rotation vector relative to each segment's first key, with the angular
    velocity continuous at keys (the construction of scipy's ``RotationSpline``,
    with these tangents instead of its global C2 solve, which overshoots).
    Tangents use all keys of the track, whatever their interpolation, so the
    velocity is continuous at a key between two smooth segments.

  ``ease`` re-times a segment without changing its path, like CSS:
  ``"in"`` starts from rest (zero velocity leaving the key), ``"out"`` comes to
  rest at the next key, ``"in_out"`` (or ``True``) both, ``"none"`` neither. The
  non-eased end keeps the curve's own velocity, so easing never breaks smoothness
  there; ease the segments on both sides of a key for a smooth stop at it.
* Rotations interpolate along the shorter arc: a turn of 180 degrees or more
  between two keys needs a key in between.

Baking evaluates every frame time at once per track (``searchsorted`` plus
vectorized slerp and splines) and writes each joint's Euler angles in its own
channel order, continuous from frame to frame (:meth:`Motion.from_local`).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from .errors import KeyframeError, suggest
from .motion import Motion
from .rotations import (
    axis_angle_from_quat,
    euler_from_matrix,
    matrix_from_euler,
    matrix_from_quat,
    quat_from_axis_angle,
    quat_from_euler,
    quat_from_matrix,
    quat_inv,
    quat_mul,
    rotation_vector_rate,
    slerp,
)
from .skeleton import Skeleton

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

INTERPOLATIONS = ("step", "linear", "smooth")
EASES = ("none", "in", "out", "in_out")

RotationLike: TypeAlias = "Rotation | np.ndarray | Iterable[float]"
"""A rotation for :meth:`Keyframes.set_key`: Euler angles ``(k,)``, a matrix ``(3, 3)``,
a quaternion ``(4,)`` ``(w, x, y, z)`` or a scipy ``Rotation``."""


@dataclass(frozen=True)
class _Key:
    value: np.ndarray  # quaternion (4,) for rotations, (3,) for the root translation
    interpolation: str
    ease: str


def _check_interpolation(interpolation: str) -> str:
    if interpolation not in INTERPOLATIONS:
        raise KeyframeError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}; got {interpolation!r}")
    return interpolation


def _check_ease(ease: str | bool | None) -> str:
    if ease is True:
        return "in_out"
    if ease is None or ease is False:
        return "none"
    if ease not in EASES:
        raise KeyframeError(f"ease must be one of {', '.join(EASES)} (or True/False); got {ease!r}")
    return ease


def _hermite(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cubic Hermite basis functions ``h10, h01, h11`` at ``u`` (``h00`` is not needed: start values are 0)."""
    u2, u3 = u * u, u * u * u
    return u3 - 2 * u2 + u, 3 * u2 - 2 * u3, u3 - u2


def ease_time(u: np.ndarray, ease_start: np.ndarray, ease_end: np.ndarray) -> np.ndarray:
    """Re-time segment parameters ``u`` in [0, 1]: a monotone cubic with slope 0 at eased ends, 1 elsewhere.

    ``s(u) = h01(u) + m0 h10(u) + m1 h11(u)`` (cubic Hermite basis) with end slopes
    ``m0 = 0 if ease_start else 1`` and ``m1 = 0 if ease_end else 1``; no easing gives ``s = u``.
    """
    h10, h01, h11 = _hermite(np.asarray(u, dtype=np.float64))
    return h01 + np.where(ease_start, 0.0, 1.0) * h10 + np.where(ease_end, 0.0, 1.0) * h11


def _segments(key_times: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each time: its segment index, its parameter in that segment, and whether it is past the last key."""
    seg = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, len(key_times) - 2)
    t0, t1 = key_times[seg], key_times[seg + 1]
    u = np.clip((times - t0) / (t1 - t0), 0.0, 1.0)
    return seg, u, times >= key_times[-1]


def _auto_tangents(slopes: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Tangents ``(K, D)`` at the keys from the chord slopes ``(K-1, D)``: Fritsch-Carlson inside, chords at the ends.

    Inside, each component is the weighted harmonic mean of the slopes on either side, or 0
    where they differ in sign or one is 0 (a local extreme, or a hold).
    """
    tangents = np.empty((len(slopes) + 1, slopes.shape[1]))
    tangents[0], tangents[-1] = slopes[0], slopes[-1]
    if len(slopes) > 1:
        d0, d1 = slopes[:-1], slopes[1:]
        w0 = (2 * h[1:] + h[:-1])[:, None]
        w1 = (h[1:] + 2 * h[:-1])[:, None]
        den = w0 * d1 + w1 * d0  # harmonic mean (w0 + w1) / (w0 / d0 + w1 / d1), without dividing by tiny slopes
        ok = (d0 * d1 > 0) & (den != 0)
        tangents[1:-1] = np.where(ok, (w0 + w1) * d0 * d1 / np.where(ok, den, 1.0), 0.0)
    return tangents


def _evaluate_track(keys: Mapping[float, _Key], times: np.ndarray, rotation: bool) -> np.ndarray:
    """Values of one track at ``times``: quaternions ``(T, 4)`` or translations ``(T, 3)``."""
    key_times = np.array(sorted(keys), dtype=np.float64)
    ordered = [keys[t] for t in key_times]
    values = np.stack([k.value for k in ordered])
    if len(key_times) == 1:
        return np.repeat(values, len(times), axis=0)
    modes = np.array([INTERPOLATIONS.index(k.interpolation) for k in ordered])
    eases = np.array([k.ease for k in ordered])
    seg, u, after = _segments(key_times, times)
    mode = modes[seg]
    s = ease_time(u, np.isin(eases[seg], ("in", "in_out")), np.isin(eases[seg], ("out", "in_out")))
    out = values[seg].copy()  # step, and the start of every segment
    linear = mode == INTERPOLATIONS.index("linear")
    if linear.any():
        a, b, w = values[seg[linear]], values[seg[linear] + 1], s[linear]
        out[linear] = slerp(a, b, w) if rotation else a + w[:, None] * (b - a)
    smooth = mode == INTERPOLATIONS.index("smooth")
    if smooth.any():
        k, w = seg[smooth], s[smooth]
        h = np.diff(key_times)
        if rotation:  # chords: rotation vectors from each key to the next, the same in both keys' frames
            chords = axis_angle_from_quat(quat_mul(quat_inv(values[:-1]), values[1:]))
        else:
            chords = np.diff(values, axis=0)
        tangents = _auto_tangents(chords / h[:, None], h)
        hk = h[k][:, None]
        start, end = tangents[k] * hk, tangents[k + 1] * hk
        if rotation:  # the end tangent as a rate of change of the rotation vector
            end = rotation_vector_rate(chords[k], end, body=True)
        h10, h01, h11 = (b[:, None] for b in _hermite(w))
        curve = h10 * start + h01 * chords[k] + h11 * end  # from 0 at this key to the chord at the next
        out[smooth] = quat_mul(values[k], quat_from_axis_angle(curve)) if rotation else values[k] + curve
    out[after] = values[-1]
    return out


class Keyframes:
    """Key postures of one skeleton over time, baked to a :class:`Motion` at any frame rate.

    ``base`` is a one-frame motion of the same skeleton whose posture joints without
    keys hold (default: the rest pose). ``fps`` is the frame rate :meth:`bake` uses
    when given none. Keys are set with :meth:`set_key`; the object never changes
    the skeleton, the base motion or the arrays it is given.

    Example (the CMU skeleton, whose channel order is Z Y X)::

        kf = Keyframes(skeleton)
        kf.set_key(0.0, {"RightArm": (0, 0, 0)}, interpolation="smooth", ease="in_out")
        kf.set_key(1.0, "RightArm", (-80, 0, 0))
        motion = kf.bake(fps=60)
    """

    def __init__(self, skeleton: Skeleton, base: Motion | None = None, *, fps: float = 30.0) -> None:
        if base is not None:
            if base.num_frames != 1:
                raise KeyframeError(
                    f"base must be a single posture, got {base.num_frames} frames (use motion.posture(frame))"
                )
            if base.skeleton is not skeleton and base.skeleton.names != skeleton.names:
                raise KeyframeError("base must be a posture of the same skeleton")
        if not 0 < fps < np.inf:
            raise KeyframeError(f"fps must be a positive number, got {fps}")
        self.skeleton = skeleton
        self.base = base
        self.fps = float(fps)
        self._rotations: dict[int, dict[float, _Key]] = {}
        self._root: dict[float, _Key] = {}

    def __repr__(self) -> str:
        return (
            f"Keyframes({len(self.times)} key times, {len(self._rotations)} joints keyed"
            f"{', root translation keyed' if self._root else ''}, {self.skeleton!r})"
        )

    # -- setting keys -------------------------------------------------------
    def set_key(
        self,
        time: float,
        joints: str | int | Mapping[str | int, RotationLike] | None = None,
        rotation: RotationLike | None = None,
        *,
        root_translation: Iterable[float] | None = None,
        interpolation: str = "linear",
        ease: str | bool | None = "none",
        order: str | None = None,
        degrees: bool = True,
    ) -> Keyframes:
        """Key some joints' local rotations and/or the root translation at ``time`` (seconds, >= 0).

        ``joints`` is a mapping of joint names (or indices) to rotations, or one joint
        with its ``rotation``. A rotation is Euler angles in ``order`` (default: the
        joint's channel order; degrees unless ``degrees=False``), a 3x3 matrix, a
        quaternion ``(w, x, y, z)`` or a scipy ``Rotation``. ``root_translation`` is the
        first root's local translation (its position, in file units). A key set again
        at the same time for the same joint replaces it. Returns ``self``.
        """
        time = float(time)
        if not np.isfinite(time) or time < 0:
            raise KeyframeError(f"key time must be a finite number of seconds >= 0, got {time}")
        key = dict(interpolation=_check_interpolation(interpolation), ease=_check_ease(ease))
        if joints is None:
            mapping: Mapping[str | int, RotationLike] = {}
        elif isinstance(joints, Mapping):
            if rotation is not None:
                raise KeyframeError("give either a mapping of joints to rotations, or one joint and its rotation")
            mapping = joints
        else:
            if rotation is None:
                raise KeyframeError(f"set_key({time}, {joints!r}) needs a rotation")
            mapping = {joints: rotation}
        if not mapping and root_translation is None:
            raise KeyframeError(f"the key at {time} s sets nothing: give joints' rotations or a root_translation")
        new = {self._joint(j): self._quaternion(j, r, order, degrees) for j, r in mapping.items()}
        if root_translation is not None:
            if self.skeleton.roots[0] not in self.skeleton.position_channels[0]:
                raise KeyframeError(
                    f"root joint {self.skeleton.names[self.skeleton.roots[0]]!r} has no position "
                    "channels, so its translation cannot be keyed"
                )
            t = np.array(root_translation, dtype=np.float64)
            if t.shape != (3,) or not np.all(np.isfinite(t)):
                raise KeyframeError(f"root_translation must be 3 finite numbers, got {root_translation!r}")
            self._root[time] = _Key(t, **key)
        for j, q in new.items():
            self._rotations.setdefault(j, {})[time] = _Key(q, **key)
        return self

    def _joint(self, joint: str | int) -> int:
        names = self.skeleton.names
        if isinstance(joint, (int, np.integer)):
            if not 0 <= joint < len(names):
                raise KeyframeError(f"joint index {joint} out of range for {len(names)} joints")
            return int(joint)
        if joint not in names:
            raise KeyframeError(f"no joint named {joint!r} in the skeleton{suggest(joint, names)}")
        return names.index(joint)

    def _quaternion(self, joint: str | int, rotation: RotationLike, order: str | None, degrees: bool) -> np.ndarray:
        j = self._joint(joint)
        name, own = self.skeleton.names[j], self.skeleton.rotation_orders[j]
        if not own:
            raise KeyframeError(f"joint {name!r} has no rotation channels, so its rotation cannot be keyed")
        scipy_rotation = getattr(sys.modules.get("scipy.spatial.transform"), "Rotation", None)  # only if imported
        if scipy_rotation is not None and isinstance(rotation, scipy_rotation):
            if not rotation.single:
                raise KeyframeError(f"joint {name!r}: expected one rotation, got {len(rotation)}")
            q = np.roll(rotation.as_quat(), 1)
        else:
            r = np.array(rotation, dtype=np.float64)
            use = order or own
            if not np.all(np.isfinite(r)):
                raise KeyframeError(f"joint {name!r}: rotation must be finite numbers, got {rotation!r}")
            if r.shape == (3, 3):
                q = quat_from_matrix(r)
            elif r.shape == (4,) and np.linalg.norm(r) > 0:
                q = r / np.linalg.norm(r)
            elif r.shape == (len(use),):
                try:
                    q = quat_from_euler(r, use, degrees=degrees)
                except ValueError as exc:
                    raise KeyframeError(f"joint {name!r}: {exc}") from None
            else:
                raise KeyframeError(
                    f"joint {name!r}: expected {len(use)} Euler angles ({use}), a 3x3 matrix or a "
                    f"quaternion (w, x, y, z); got shape {r.shape}"
                )
        if len(own) < 3:  # the joint's channels may not express every rotation
            m = matrix_from_quat(q)
            back = matrix_from_euler(euler_from_matrix(m, own), own)
            if not np.allclose(back, m, atol=1e-9):
                raise KeyframeError(
                    f"joint {name!r} has only the rotation channels {own}, which cannot express this rotation"
                )
        return q

    # -- inspecting ----------------------------------------------------------
    @property
    def times(self) -> np.ndarray:
        """Sorted distinct times at which any key is set."""
        all_times = {t for track in self._rotations.values() for t in track} | set(self._root)
        return np.array(sorted(all_times), dtype=np.float64)

    @property
    def end_time(self) -> float:
        """Time of the last key (0 without keys)."""
        times = self.times
        return float(times[-1]) if len(times) else 0.0

    @property
    def keyed_joints(self) -> tuple[str, ...]:
        """Names of the joints with at least one rotation key, in skeleton order."""
        return tuple(self.skeleton.names[j] for j in sorted(self._rotations))

    def key_times(self, joint: str | int) -> np.ndarray:
        """Sorted times of one joint's rotation keys."""
        return np.array(sorted(self._rotations.get(self._joint(joint), {})), dtype=np.float64)

    @property
    def root_translation_times(self) -> np.ndarray:
        """Sorted times of the root translation's keys."""
        return np.array(sorted(self._root), dtype=np.float64)

    # -- evaluating and baking ----------------------------------------------
    def _base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        if self.base is None:
            return np.broadcast_to(np.eye(3), (self.skeleton.num_joints, 3, 3)), self.skeleton.offsets
        return self.base.local_rotations()[0], self.base.local_translations()[0]

    def evaluate(self, times: Iterable[float]) -> tuple[np.ndarray, np.ndarray]:
        """Local rotations ``(T, J, 3, 3)`` and translations ``(T, J, 3)`` of every joint at ``times`` (seconds)."""
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if times.ndim != 1:
            raise ValueError(f"times must be one-dimensional, got shape {times.shape}")
        base_rotations, base_translations = self._base_pose()
        rotations = np.repeat(base_rotations[None], len(times), axis=0)
        translations = np.repeat(np.asarray(base_translations)[None], len(times), axis=0)
        for j, track in self._rotations.items():
            rotations[:, j] = matrix_from_quat(_evaluate_track(track, times, rotation=True))
        if self._root:
            translations[:, self.skeleton.roots[0]] = _evaluate_track(self._root, times, rotation=False)
        return rotations, translations

    def bake(self, fps: float | None = None, *, start: float = 0.0, end: float | None = None) -> Motion:
        """The animation sampled at ``fps`` (default: ``self.fps``) from ``start`` to ``end`` seconds, both included.

        ``end`` defaults to the last key's time; frame ``n`` of the result is time
        ``start + n / fps`` (a key between two frames shapes the curve but is not itself
        a frame). Joints keep their channel layout; Euler angles are continuous in time.
        """
        fps = self.fps if fps is None else float(fps)
        if not 0 < fps < np.inf:
            raise KeyframeError(f"fps must be a positive number, got {fps}")
        end = self.end_time if end is None else float(end)
        if not (np.isfinite(start) and np.isfinite(end)):
            raise KeyframeError(f"start and end must be finite, got {start} and {end}")
        if end < start:
            raise KeyframeError(f"end ({end} s) is before start ({start} s)")
        frames = int(np.floor((end - start) * fps + 1e-9)) + 1
        times = start + np.arange(frames) / fps
        rotations, translations = self.evaluate(times)
        rule = "replace" if self.base is None else self.base.offset_rule
        return Motion.from_local(self.skeleton, rotations, translations, 1.0 / fps, offset_rule=rule)
