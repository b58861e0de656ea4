"""CCD and FABRIK on one chain per target, every frame at once.

* **CCD** (cyclic coordinate descent, Wang and Chen 1991): joint by joint from the effector
  toward the chain's base, turn the joint by the smallest rotation that points its
  joint-to-effector line at the target.
* **FABRIK** (Aristidou and Lasenby 2011): move the chain's joint positions backward from the
  target and forward from the fixed base, keeping bone lengths; then turn each joint by the
  smallest rotation that carries its bone onto the new positions (so joints do not twist).
  A target out of reach gives the straight chain pointing at it.

Each frame starts from its original posture, so frames are independent and solved together:
each step is one NumPy operation over all frames (a loop over the chain's joints and the
iterations only). Joint limits (degrees per channel) are applied after every turn, on the
angles nearest the original ones. The chain is the effector's limb (its ancestors up to
where the limb meets the body) or its ``chain`` nearest ancestors.
"""

from __future__ import annotations

import numpy as np

from ..errors import IKError
from ..figure import figure_height
from ..motion import Motion
from ._chains import (
    encode_rotations,
    joint_index,
    limb,
    nearest,
    require_rotations,
    rotation_columns,
    sub_motion,
    subskeleton,
)
from ._geometry import between, transpose, unit
from ._result import IKResult, Target, warn_unreached
from .limits import Limits, clamp_rotation, parse_limits


class _Chain:
    """One effector's chain on a block of frames: world and local transforms it updates in place."""

    def __init__(
        self,
        motion: Motion,
        target: Target,
        frames: np.ndarray,
        chain: int | None,
        limits: dict,
        joints: list[int] | None = None,
    ) -> None:
        skel = motion.skeleton
        self.effector = joint_index(skel, target.joint)
        if joints is not None:
            self.joints = joints
        else:
            self.joints = limb(skel, self.effector) if chain is None else nearest(skel, self.effector, chain)
        turned = list(dict.fromkeys(self.joints + ([self.effector] if target.orientation is not None else [])))
        require_rotations(skel, turned, "this solver")
        self.turned = turned
        path = skel.chain(self.effector)
        sub, cols = subskeleton(skel, np.array(path))
        part = sub_motion(motion, sub, cols, motion.values[frames])
        pose = part.world()
        self.world, self.pos = pose.rotations.copy(), pose.positions.copy()
        self.local = part.local_rotations()
        self.at = {j: k for k, j in enumerate(path)}  # skeleton joint -> position on the path
        self.end = len(path) - 1
        self.limits = {j: limits[j] for j in turned if j in limits}
        self.orders = {j: skel.rotation_orders[j] for j in turned}
        self.reference = {j: motion.values[frames][:, rotation_columns(skel, j)] for j in self.limits}
        self.target = target.positions(len(frames))
        self.orientation = target.rotations(len(frames))

    def parent_world(self, k: int) -> np.ndarray:
        return self.world[:, k - 1] if k > 0 else np.broadcast_to(np.eye(3), self.world[:, 0].shape)

    def turn(self, joint: int, q: np.ndarray) -> None:
        """Turn ``joint`` by world rotation ``q`` ``(F, 3, 3)`` about its position (limits applied)."""
        k = self.at[joint]
        new_local = transpose(self.parent_world(k)) @ q @ self.world[:, k]
        if joint in self.limits:
            lo, hi = self.limits[joint]
            new_local, angles = clamp_rotation(new_local, self.orders[joint], lo, hi, self.reference[joint])
            self.reference[joint] = angles
            q = self.parent_world(k) @ new_local @ transpose(self.world[:, k])
        self.local[:, k] = new_local
        origin = self.pos[:, k][:, None, :]
        below = slice(k, self.end + 1)
        self.world[:, below] = q[:, None] @ self.world[:, below]
        self.world[:, k] = self.parent_world(k) @ new_local  # from the product, so rounding cannot build up
        self.pos[:, below] = origin + np.einsum("fij,fkj->fki", q, self.pos[:, below] - origin)

    def residual(self) -> np.ndarray:
        return np.linalg.norm(self.pos[:, self.end] - self.target, axis=-1)

    def finish(self) -> None:
        if self.orientation is not None:
            k = self.end
            new_local = transpose(self.parent_world(k)) @ self.orientation
            if self.effector in self.limits:
                lo, hi = self.limits[self.effector]
                new_local, _ = clamp_rotation(
                    new_local, self.orders[self.effector], lo, hi, self.reference[self.effector]
                )
            self.local[:, k] = new_local
            self.world[:, k] = self.parent_world(k) @ new_local

    def locals(self) -> np.ndarray:
        return np.stack([self.local[:, self.at[j]] for j in self.turned], axis=1)


def _ccd(ch: _Chain, iterations: int, tol: float) -> None:
    for _ in range(iterations):
        if ch.residual().max(initial=0.0) <= tol:
            break
        for j in ch.joints:  # from the effector toward the base
            k = ch.at[j]
            ch.turn(j, between(ch.pos[:, ch.end] - ch.pos[:, k], ch.target - ch.pos[:, k]))


def _fabrik(ch: _Chain, iterations: int, tol: float) -> None:
    joints = ch.joints[::-1]  # base first
    idx = [ch.at[j] for j in joints] + [ch.end]
    pts = ch.pos[:, idx].copy()
    lengths = np.linalg.norm(np.diff(pts, axis=1), axis=-1)  # (F, n)
    base = pts[:, 0].copy()
    far = np.linalg.norm(ch.target - base, axis=-1) >= lengths.sum(axis=1)
    for _ in range(iterations):
        if ch.residual().max(initial=0.0) <= tol:
            break
        x = ch.pos[:, idx].copy()
        x[:, -1] = ch.target
        for i in range(len(joints) - 1, -1, -1):  # backward: from the target
            x[:, i] = x[:, i + 1] + lengths[:, i, None] * unit(x[:, i] - x[:, i + 1])
        x[:, 0] = base
        for i in range(len(joints)):  # forward: from the fixed base
            x[:, i + 1] = x[:, i] + lengths[:, i, None] * unit(x[:, i + 1] - x[:, i])
        if far.any():  # out of reach: the straight chain toward the target
            direction = unit(ch.target - base)
            x[far] = (
                base[far][:, None]
                + np.cumsum(np.concatenate([np.zeros((int(far.sum()), 1)), lengths[far]], axis=1), axis=1)[..., None]
                * direction[far][:, None]
            )
        for i, j in enumerate(joints):  # each bone onto its new direction, base first
            k = ch.at[j]
            ch.turn(j, between(ch.pos[:, idx[i + 1]] - ch.pos[:, k], x[:, i + 1] - ch.pos[:, k]))


def iterative(
    motion: Motion,
    target: Target,
    *,
    method: str,
    frames: np.ndarray,
    chain: int | None = None,
    limits: Limits | None = None,
    max_iterations: int = 100,
    warn: bool = True,
) -> IKResult:
    """Solve one target with ``method`` ``"ccd"`` or ``"fabrik"`` on ``frames`` (others unchanged)."""
    if method not in ("ccd", "fabrik"):
        raise IKError(f"method must be 'ccd' or 'fabrik', got {method!r}")
    if target.position is None:
        raise IKError(f"{method}: the target for {target.joint!r} needs a position")
    height = figure_height(motion) or 1.0
    ch = _Chain(motion, target, frames, chain, parse_limits(motion.skeleton, limits))
    (_ccd if method == "ccd" else _fabrik)(ch, max_iterations, 1e-9 * height)
    ch.finish()
    values = motion.values.copy()
    if len(frames):
        cols, v = encode_rotations(motion, ch.turned, ch.locals(), frames)
        values[frames[:, None], cols] = v
    names = (motion.skeleton.names[ch.effector],)
    angle = np.full((len(frames), 1), np.nan)
    result = IKResult(
        motion.replace(values=values), names, frames, ch.residual()[:, None], angle, 1e-3 * height, method
    )
    if warn:
        warn_unreached(result, height)
    return result


def chains_overlap(motion: Motion, targets: list[Target], chain: int | None) -> bool:
    """Whether two targets' chains share a joint (then they cannot be solved one after the other)."""
    seen: set[int] = set()
    for t in targets:
        e = joint_index(motion.skeleton, t.joint)
        joints = set(limb(motion.skeleton, e) if chain is None else nearest(motion.skeleton, e, chain)) | {e}
        if seen & joints:
            return True
        seen |= joints
    return False
