"""What a solver is asked (:class:`Target`) and what it answers (:class:`IKResult`)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import IKError
from ..motion import Motion
from ..rotations import matrix_from_quat
from ._chains import JointRef


class IKWarning(UserWarning):
    """A target could not be reached: the solver gave the closest posture it found."""


@dataclass(frozen=True)
class Target:
    """Where an effector joint should be: a world ``position`` and/or a world ``orientation``.

    ``position`` is ``(3,)`` (the same point for every frame solved) or ``(F, 3)`` (one per
    frame solved), in the file's units; ``orientation`` is a unit quaternion (w, x, y, z)
    ``(4,)``/``(F, 4)`` or a rotation matrix ``(3, 3)``/``(F, 3, 3)``: the joint's world frame.
    ``weight`` scales the target against the others (damped least squares).
    """

    joint: JointRef
    position: np.ndarray | None = None
    orientation: np.ndarray | None = None
    weight: float = 1.0

    def positions(self, frames: int) -> np.ndarray | None:
        """The position for each of ``frames`` frames ``(frames, 3)``, or None."""
        if self.position is None:
            return None
        p = np.asarray(self.position, dtype=np.float64)
        if p.shape == (3,):
            return np.broadcast_to(p, (frames, 3))
        if p.shape != (frames, 3):
            raise IKError(f"target position for {self.joint!r} must be (3,) or ({frames}, 3), got {p.shape}")
        return p

    def rotations(self, frames: int) -> np.ndarray | None:
        """The orientation for each of ``frames`` frames as matrices ``(frames, 3, 3)``, or None."""
        if self.orientation is None:
            return None
        r = np.asarray(self.orientation, dtype=np.float64)
        if r.shape[-1] == 4:
            r = matrix_from_quat(r)
        if r.shape == (3, 3):
            return np.broadcast_to(r, (frames, 3, 3))
        if r.shape != (frames, 3, 3):
            raise IKError(f"target orientation for {self.joint!r} must be one rotation or one per frame, got {r.shape}")
        return r


@dataclass(frozen=True)
class IKResult:
    """A solved motion and how close it came.

    ``residuals[k, i]`` is the distance (file units) from effector ``effectors[i]`` to its
    position target at frame ``frames[k]`` after solving (NaN for a target without a
    position); ``angle_residuals`` the same for orientation targets (radians). A distance
    above ``tolerance`` counts as not reached.
    """

    motion: Motion
    effectors: tuple[str, ...]
    frames: np.ndarray
    residuals: np.ndarray
    angle_residuals: np.ndarray
    tolerance: float
    method: str

    def unreached(self, effector: str) -> np.ndarray:
        """The frames (motion indices) where ``effector``'s position target was not reached."""
        r = self.residuals[:, self.effectors.index(effector)]
        return self.frames[np.nan_to_num(r, nan=0.0) > self.tolerance]

    def summary(self) -> dict:
        """Per target: residual mean and max (file units) and the frames that could not reach."""
        out: dict = {
            "method": self.method,
            "frames": [int(self.frames[0]), int(self.frames[-1]) + 1] if len(self.frames) else [0, 0],
            "tolerance": self.tolerance,
            "targets": {},
        }
        for i, name in enumerate(self.effectors):
            r = self.residuals[:, i]
            entry: dict = {}
            if np.isfinite(r).any():
                entry.update(
                    residual_mean=float(np.nanmean(r)),
                    residual_max=float(np.nanmax(r)),
                    unreached_frames=[int(f) for f in self.unreached(name)],
                )
            a = self.angle_residuals[:, i]
            if np.isfinite(a).any():
                entry.update(
                    angle_residual_mean_deg=float(np.degrees(np.nanmean(a))),
                    angle_residual_max_deg=float(np.degrees(np.nanmax(a))),
                )
            out["targets"][name] = entry
        return out


def warn_unreached(result: IKResult, height: float, stacklevel: int = 3) -> None:
    """One :class:`IKWarning` per target that some frame could not reach, saying how far short it fell."""
    for i, name in enumerate(result.effectors):
        r = np.nan_to_num(result.residuals[:, i], nan=0.0)
        bad = r > result.tolerance
        if bad.any():
            short = float(r.max())
            warnings.warn(
                f"{result.method}: target for {name} out of reach in {int(bad.sum())} of {len(r)} frames "
                f"(short by up to {short:.4g} file units, {short / height:.3g} of the figure's height); "
                "the closest posture was kept",
                IKWarning,
                stacklevel=stacklevel,
            )
