"""Damped least squares IK on any chain or tree, in the motion's own channels.

The unknowns are the BVH channel values of the joints that move: rotation channels (in
radians) and, on the way from an effector to a held joint through the hierarchy, the
position channels (in figure heights, so a turn and a shift weigh alike). Each channel's
Jacobian column is its world axis: ``u x (p_e - p_j)`` for an effector's position and ``u``
for its orientation, ``u`` being the axis the channel turns about at that moment (the
parent's world frame times the channels before it). Channels that do not move keep their
numbers exactly, moved ones stay continuous (small steps from the original), and joint
limits are boxes on the unknowns.

Held joints are a task of higher priority: each step first keeps them where they were
(least-norm correction), then reaches the targets in the null space of that task (the
task-priority scheme of Nakamura, Hanafusa and Yoshikawa, 1987), so a held foot stays put
to machine precision even while a target is out of reach. Damping adapts frame by frame
(Levenberg-Marquardt: a step that lowers the error is taken and the damping relaxed, one
that does not is refused and the damping raised).

Frames: with ``start="original"`` (default) every frame starts from its own original
posture, so all frames are solved at once (one batched linear solve per iteration,
vectorized over frames, effectors and channels) and a smooth original with a smooth
target path gives a smooth result. ``start="previous"`` starts each frame from the
previous frame's solution, which is sequential over frames by nature (a Python loop over
frames, vectorized within each).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import IKError
from ..figure import figure_height
from ..motion import Motion
from ..rotations import axis_angle_from_matrix, matrix_from_euler
from ._chains import (
    JointRef,
    closure,
    joint_index,
    limb,
    nearest,
    path,
    position_columns,
    rotation_columns,
    subskeleton,
)
from ._geometry import transpose
from ._result import IKResult, Target, warn_unreached
from .limits import Limits, parse_limits

_AXES = {"X": 0, "Y": 1, "Z": 2}
_FLOOR = 1e-14  # least damping (squared): keeps the system solvable where a column vanishes (a zero-length bone)
_GROUPED_AXES = 256  # frames: up to this many, the Jacobian's axes come in one product per prefix of channels
_HOLD_STEPS = 30  # at most this many held-joints-only steps after the loop (two or three, more near a straight limb)


@dataclass
class _Dofs:
    cols: np.ndarray  # column of each unknown in the sub-motion's values
    joint: np.ndarray  # sub index of its joint
    rot: np.ndarray  # True for a rotation channel, False for a position channel
    axis: np.ndarray  # 0, 1, 2
    prefix: list[tuple[int, str, int]]  # (sub joint, order, k): rotation channels come after the first k of order
    weight: np.ndarray
    low: np.ndarray  # bounds in channel units (degrees, file units)
    high: np.ndarray


class DLSProblem:
    """Effectors, held joints and unknowns of one skeleton, set up once and solved on any frames."""

    def __init__(
        self,
        motion: Motion,
        targets: Sequence[Target],
        *,
        fixed: Sequence[JointRef] = (),
        hold_orientation: bool = False,
        joints: Sequence[JointRef] | None = None,
        chain: int | None = None,
        weights: Mapping[str | int, float] | None = None,
        limits: Limits | None = None,
    ) -> None:
        skel = motion.skeleton
        self.motion = motion
        self.targets = list(targets)
        self.effectors, self.held = _effectors_and_held(skel, self.targets, fixed)
        self.hold_orientation = hold_orientation
        moving, shifting = self._moving(joints, chain)
        self.height = figure_height(motion) or 1.0
        rel = closure(skel, list(moving) + self.effectors + self.held)
        self.sub, self.cols = subskeleton(skel, rel)
        where = {int(j): k for k, j in enumerate(rel)}
        self.rel = rel
        self.sub_eff = np.array([where[e] for e in self.effectors], dtype=np.int64)
        self.sub_held = np.array([where[h] for h in self.held], dtype=np.int64)
        self.dofs = self._unknowns(moving, shifting, where, weights, limits)
        self.anc = self._moved_by()
        self.sub_values = motion.values[:, self.cols]
        self._axis_plan = self._plan_axes()

    # -- set-up phases ---------------------------------------------------------
    def _moving(self, joints: Sequence[JointRef] | None, chain: int | None) -> tuple[set[int], set[int]]:
        """The joints whose channels are unknowns, and those of them whose position channels are too
        (on the way through the hierarchy from an effector to a held joint, above where the two meet)."""
        skel = self.motion.skeleton
        shifting: set[int] = set()
        if joints is not None:
            moving = {joint_index(skel, j) for j in joints}
        else:
            moving = set()
            for e, t in zip(self.effectors, self.targets):
                moving.update(limb(skel, e) if chain is None else nearest(skel, e, chain))
                if t.orientation is not None:
                    moving.add(e)
            for h in self.held:
                for e in self.effectors:
                    between, common = path(skel, e, h)
                    moving.update(between)
                    shifting.update(j for j in between if j == common or j in skel.ancestors(common))
                if self.hold_orientation:
                    moving.add(h)
        if not moving:
            raise IKError("no joint to move: give joints= or a longer chain")
        return moving, shifting

    def _unknowns(
        self,
        moving: set[int],
        shifting: set[int],
        where: dict[int, int],
        weights: Mapping[str | int, float] | None,
        limits: Limits | None,
    ) -> _Dofs:
        """One unknown per rotation channel of a moving joint (and position channel of a shifting one),
        with its weight and bounds; joints weighted 0 do not move."""
        skel = self.motion.skeleton
        weight_of = {joint_index(skel, k): float(v) for k, v in (weights or {}).items()}
        limit = parse_limits(skel, limits)
        bad = [j for j in limit if j not in moving]
        col_of = {int(c): k for k, c in enumerate(self.cols)}
        rows: list[tuple] = []  # (column, sub joint, rotation, axis, weight, low, high, prefix)
        for j in sorted(moving):
            w = weight_of.get(j, 1.0)
            if w <= 0:
                continue
            order = skel.rotation_orders[j]
            low, high = limit.get(j, (np.full(len(order), -np.inf), np.full(len(order), np.inf)))
            for k, c in enumerate(rotation_columns(skel, j)):
                rows.append((col_of[int(c)], where[j], True, _AXES[order[k]], w, low[k], high[k], (where[j], order, k)))
            if j in shifting:
                for a, c in zip(*position_columns(skel, j)):
                    rows.append((col_of[int(c)], where[j], False, int(a), w, -np.inf, np.inf, (where[j], "", 0)))
        if not rows:
            raise IKError("the joints to move have no channels")
        if bad:
            raise IKError(f"limits given for joints that do not move: {', '.join(skel.names[j] for j in bad)}")
        cols, jnt, rot, axis, wts, lo, hi, prefix = zip(*rows)
        arrays = [np.array(v) for v in (cols, jnt, rot, axis)]
        return _Dofs(*arrays, list(prefix), np.array(wts), np.array(lo), np.array(hi))

    def _moved_by(self) -> np.ndarray:
        """``anc[i, d]``: unknown ``d`` moves point ``i`` (the effectors, then the held joints)."""
        points = np.concatenate([self.sub_eff, self.sub_held])
        parents = self.sub.parents
        anc = np.zeros((len(points), len(self.dofs.cols)), dtype=bool)
        for i, p in enumerate(points):
            chain_up = set()
            q = int(p)
            while q >= 0:
                chain_up.add(q)
                q = int(parents[q])
            anc[i] = [int(jj) in chain_up for jj in self.dofs.joint]
        return anc

    def _plan_axes(self) -> tuple:
        """For the Jacobian: unknowns whose axis is their parent's frame's (a joint's first rotation channel,
        a position channel), and the others grouped by the channels before them (their columns: (n, k))."""
        par = np.array([int(self.sub.parents[s]) for s, _, _ in self.dofs.prefix], dtype=np.int64)
        later = np.array([bool(r and kk) for r, (_, _, kk) in zip(self.dofs.rot, self.dofs.prefix)], dtype=bool)
        direct = np.flatnonzero(~later)
        groups: dict[str, list[int]] = {}
        for k in np.flatnonzero(later).tolist():
            _, order, kk = self.dofs.prefix[k]
            groups.setdefault(order[:kk], []).append(k)
        after = [
            (prefix, np.array(ks), par[ks], np.stack([self.dofs.cols[k - len(prefix) : k] for k in ks]))
            for prefix, ks in groups.items()
        ]
        return (direct, par[direct]), after

    # -- evaluation ------------------------------------------------------------
    def _pose(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pose = Motion(self.sub, values, self.motion.frame_time, offset_rule=self.motion.offset_rule).world()
        return pose.positions, pose.rotations

    def _errors(
        self, pos: np.ndarray, rot: np.ndarray, goals: dict, frames: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Target rows, held rows (dimensionless), and per target distance (units) and angle (radians)."""
        n = len(frames)
        rows, dist, ang = [], np.full((n, len(self.targets)), np.nan), np.full((n, len(self.targets)), np.nan)
        for i, (s, t) in enumerate(zip(self.sub_eff, self.targets)):
            w = np.sqrt(t.weight)
            if goals["pos"][i] is not None:
                d = goals["pos"][i][frames] - pos[:, s]
                dist[:, i] = np.linalg.norm(d, axis=-1)
                rows.append(w * d / self.height)
            if goals["rot"][i] is not None:
                r = axis_angle_from_matrix(goals["rot"][i][frames] @ transpose(rot[:, s]))
                ang[:, i] = np.linalg.norm(r, axis=-1)
                rows.append(w * r)
        held = []
        for i, s in enumerate(self.sub_held):
            held.append((goals["held_pos"][i][frames] - pos[:, s]) / self.height)
            if self.hold_orientation:
                held.append(axis_angle_from_matrix(goals["held_rot"][i][frames] @ transpose(rot[:, s])))
        e2 = np.concatenate(rows, axis=-1)
        e1 = np.concatenate(held, axis=-1) if held else np.zeros((n, 0))
        return e2, e1, dist, ang

    def _axes_each(self, values: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Each unknown's world axis ``(B, n, 3)``: its parent's frame times the joint's channels before it.

        One product per unknown, on every frame at once: the faster way for many frames.
        """
        d = self.dofs
        b = len(values)
        parents = self.sub.parents
        axes = np.empty((b, len(d.cols), 3))
        for k, (s, order, kk) in enumerate(d.prefix):
            p = int(parents[s])
            frame = rot[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (b, 3, 3))
            if d.rot[k] and kk:
                first = d.cols[k - kk : k]  # the channels before this one, same joint
                frame = frame @ matrix_from_euler(values[:, first], order[:kk], degrees=True)
            axes[:, k] = frame[:, :, d.axis[k]]
        return axes

    def _axes_grouped(self, values: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The same as :meth:`_axes_each`, one product for all unknowns after the same channels.

        A few calls instead of one per unknown: the faster way for a few frames (a drag in the
        viewer solves one); for thousands the gathered frames cost more than the calls saved.
        """
        d = self.dofs
        axes = np.empty((len(values), len(d.cols), 3))
        (ks, parent), after = self._axis_plan
        root = parent < 0
        axes[:, ks] = np.moveaxis(rot[:, parent, :, d.axis[ks]], 0, 1)  # the parent frame's column
        axes[:, ks[root]] = np.eye(3)[d.axis[ks[root]]]
        for prefix, ks, parent, first in after:
            turn = matrix_from_euler(values[:, first], prefix, degrees=True)  # (B, n, 3, 3)
            column = np.take_along_axis(turn, d.axis[ks][None, :, None, None], axis=3)  # (B, n, 3, 1)
            turned = (rot[:, np.maximum(parent, 0)] @ column)[..., 0]
            root = parent < 0
            turned[:, root] = column[..., 0][:, root]
            axes[:, ks] = turned
        return axes

    def _jacobian(self, values: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jacobians of the target rows and the held rows ``(B, m, n)`` (per radian, per figure height)."""
        d = self.dofs
        b = len(values)
        axes = self._axes_grouped(values, rot) if b <= _GROUPED_AXES else self._axes_each(values, rot)
        joint_pos = pos[:, d.joint]  # (B, n, 3)
        rot_dof = d.rot

        def rows_for(i: int, s: int, position: bool, orientation: bool, w: float) -> list[np.ndarray]:
            out = []
            if position:
                lever = pos[:, s][:, None, :] - joint_pos
                col = np.where(rot_dof[None, :, None], np.cross(axes, lever) / self.height, axes)
                out.append(w * np.swapaxes(col * self.anc[i][None, :, None], 1, 2))
            if orientation:
                ori = np.where(rot_dof[None, :, None], axes, 0.0) * self.anc[i][None, :, None]
                out.append(w * np.swapaxes(ori, 1, 2))
            return out

        ne = len(self.sub_eff)
        rows: list[np.ndarray] = []
        for i, (s, t) in enumerate(zip(self.sub_eff, self.targets)):
            rows += rows_for(i, int(s), t.position is not None, t.orientation is not None, float(np.sqrt(t.weight)))
        held: list[np.ndarray] = []
        for i, s in enumerate(self.sub_held):
            held += rows_for(ne + i, int(s), True, self.hold_orientation, 1.0)
        j2 = np.concatenate(rows, axis=1)
        j1 = np.concatenate(held, axis=1) if held else np.zeros((b, 0, len(d.cols)))
        return j2, j1

    def _step(
        self, j2: np.ndarray, e2: np.ndarray, j1: np.ndarray, e1: np.ndarray, lam: np.ndarray, free: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The damped, prioritized step in the unknowns' solver units ``(B, n)``, and its held-joints part."""
        w = self.dofs.weight[None, :] * free
        j2w = j2 * w[:, None, :]
        n = j2.shape[-1]
        if j1.shape[1]:
            j1w = j1 * w[:, None, :]
            a1 = j1w @ transpose(j1w) + 1e-14 * np.eye(j1.shape[1])
            x1 = np.linalg.solve(a1, np.concatenate([e1[..., None], j1w], axis=-1))
            d1 = (transpose(j1w) @ x1[..., :1])[..., 0]
            null = np.eye(n) - transpose(j1w) @ x1[..., 1:]
            r2 = e2 - (j2w @ d1[..., None])[..., 0]
            j2n = j2w @ null
            a2 = j2n @ transpose(j2n) + np.maximum(lam**2, _FLOOR)[:, None, None] * np.eye(j2.shape[1])
            d2 = (transpose(j2n) @ np.linalg.solve(a2, r2[..., None]))[..., 0]
            return (d1 + d2) * w, d1 * w
        a2 = j2w @ transpose(j2w) + np.maximum(lam**2, _FLOOR)[:, None, None] * np.eye(j2.shape[1])
        step = (transpose(j2w) @ np.linalg.solve(a2, e2[..., None]))[..., 0]
        return step * w, None

    def _to_channels(self, step: np.ndarray) -> np.ndarray:
        return np.where(self.dofs.rot, np.degrees(step), step * self.height)

    # -- solving ---------------------------------------------------------------
    def goals(self, frames: np.ndarray, targets: Sequence[Target] | None = None) -> dict:
        """Targets per solved frame (indexed by position in ``frames``), and the held joints' original places."""
        n = len(frames)
        targets = self.targets if targets is None else self.retarget(targets)
        goals: dict = {"pos": [t.positions(n) for t in targets], "rot": [t.rotations(n) for t in targets]}
        if len(self.sub_held):
            pos, rot = self._pose(self.sub_values[frames])
            goals["held_pos"] = [pos[:, s] for s in self.sub_held]
            goals["held_rot"] = [rot[:, s] for s in self.sub_held]
        return goals

    def retarget(self, targets: Sequence[Target]) -> list[Target]:
        """``targets`` checked to ask what the set-up ones ask: the same effectors in the same order,
        each with a position and/or orientation where the set-up one has it (weights stay the set-up ones')."""
        out = list(targets)
        same = len(out) == len(self.targets) and all(
            joint_index(self.motion.skeleton, new.joint) == e
            and (new.position is None) == (old.position is None)
            and (new.orientation is None) == (old.orientation is None)
            for new, old, e in zip(out, self.targets, self.effectors)
        )
        if not same:
            raise IKError("new targets must be for the same effectors, with the same kinds of goal, in the same order")
        return out

    def motion_of(self, sub_values: np.ndarray, frames: np.ndarray) -> Motion:
        """The motion with the solved channels of ``frames`` (from :meth:`solve`) written in; the rest unchanged."""
        values = self.motion.values.copy()
        cols = self.cols[self.dofs.cols]
        values[np.asarray(frames)[:, None], cols] = sub_values[:, self.dofs.cols]
        return self.motion.replace(values=values)

    def solve(
        self,
        frames: np.ndarray,
        *,
        start: str = "original",
        max_iterations: int = 100,
        tolerance: float = 1e-12,
        initial: np.ndarray | None = None,
        targets: Sequence[Target] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solve ``frames``; returns the sub-motion values ``(F, C)``, distances ``(F, T)`` and angles ``(F, T)``.

        ``initial``: sub-motion values to start from (default the motion's own). ``targets``:
        new places for the same effectors (see :meth:`retarget`), so one problem, set up once,
        serves a target that moves (a joint dragged in the viewer); held joints stay where
        they are in the motion the problem was set up with.
        """
        goals = self.goals(frames, targets)
        values = self.sub_values[frames].copy() if initial is None else initial.copy()
        d = self.dofs
        values[:, d.cols] = np.clip(values[:, d.cols], d.low, d.high)
        if start == "original":
            return self._solve_batch(values, goals, np.arange(len(frames)), max_iterations, tolerance)
        if start != "previous":
            raise IKError(f"start must be 'original' or 'previous', got {start!r}")
        dist = np.empty((len(frames), len(self.targets)))
        ang = np.empty_like(dist)
        for k in range(len(frames)):  # sequential by nature: each frame starts where the last one ended
            if k:
                values[k, d.cols] = values[k - 1, d.cols]
            v, dd, aa = self._solve_batch(values[k : k + 1], goals, np.array([k]), max_iterations, tolerance)
            values[k], dist[k], ang[k] = v[0], dd[0], aa[0]
        return values, dist, ang

    def _solve_batch(
        self, values: np.ndarray, goals: dict, rows: np.ndarray, max_iterations: int, tolerance: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.dofs
        values = values.copy()
        b = len(values)
        pos, rot = self._pose(values)
        e2, e1, dist, ang = self._errors(pos, rot, goals, rows)
        lam = np.full(b, 1e-2)
        free = np.ones((b, len(d.cols)))
        active = np.arange(b)
        held_tol = tolerance
        held_err = np.max(np.abs(e1), -1, initial=0.0)  # each frame's, as last taken
        for _ in range(max_iterations):
            worst_held = np.max(np.abs(e1), -1, initial=0.0)
            done = (np.max(np.abs(e2), -1, initial=0.0) <= tolerance) | (lam > 1e8)
            done &= worst_held <= held_tol
            keep = ~done
            if not keep.any():
                break
            active, pos, rot, e2, e1, lam, free = (
                active[keep],
                pos[keep],
                rot[keep],
                e2[keep],
                e1[keep],
                lam[keep],
                free[keep],
            )
            cur = values[active]
            j2, j1 = self._jacobian(cur, pos, rot)
            full, held_part = self._step(j2, e2, j1, e1, lam, free)
            step = self._to_channels(full)
            trial = cur.copy()
            trial[:, d.cols] += step
            # a channel at its limit that the step pushes further out is left out of the next step
            x = trial[:, d.cols]
            blocked = ((x < d.low) & (step < 0)) | ((x > d.high) & (step > 0))
            trial[:, d.cols] = np.clip(x, d.low, d.high)
            tpos, trot = self._pose(trial)
            te2, te1, tdist, tang = self._errors(tpos, trot, goals, rows[active])
            # a step is taken when it lowers the error; the held joints' drift it may leave (second order)
            # is corrected by the next step's first part
            h_now, h_new = np.sum(e1**2, -1), np.sum(te1**2, -1)
            better = (np.sum(te2**2, -1) + h_new < np.sum(e2**2, -1) + h_now) | (h_new < 0.25 * h_now)
            if held_part is not None and not better.all():
                # a refused step still corrects the held joints (undamped, they are always within reach)
                fix = ~better
                corr = cur[fix].copy()
                corr[:, d.cols] = np.clip(corr[:, d.cols] + self._to_channels(held_part[fix]), d.low, d.high)
                cpos, crot = self._pose(corr)
                ce2, ce1, cdist, cang = self._errors(cpos, crot, goals, rows[active[fix]])
                useful = np.sum(ce1**2, -1) < h_now[fix]
                sel = np.flatnonzero(fix)[useful]
                trial[sel], tpos[sel], trot[sel] = corr[useful], cpos[useful], crot[useful]
                te2[sel], te1[sel], tdist[sel], tang[sel] = ce2[useful], ce1[useful], cdist[useful], cang[useful]
                take = better.copy()
                take[sel] = True
            else:
                take = better
            lam = np.where(better, np.maximum(lam * 0.3, 1e-12), lam * 4.0)
            free = np.where(blocked & better[:, None], 0.0, np.where(better[:, None], 1.0, free))
            values[active[take]] = trial[take]
            pos = np.where(take[:, None, None], tpos, pos)
            rot = np.where(take[:, None, None, None], trot, rot)
            e2 = np.where(take[:, None], te2, e2)
            e1 = np.where(take[:, None], te1, e1)
            dist[active[take]] = tdist[take]
            ang[active[take]] = tang[take]
            held_err[active[take]] = np.max(np.abs(te1[take]), -1, initial=0.0)
        if len(self.sub_held):
            self._back_to_held(values, goals, rows, dist, ang, held_err > held_tol, held_tol)
        return values, dist, ang

    def _back_to_held(
        self,
        values: np.ndarray,
        goals: dict,
        rows: np.ndarray,
        dist: np.ndarray,
        ang: np.ndarray,
        off: np.ndarray,
        tolerance: float,
    ) -> None:
        """Put held joints the loop left off their places back, in place: steps of the held task alone.

        With a target out of reach, the loop may take a step that trades a held joint's place
        for the target's (it weighs their errors together) and then stop at its iteration
        limit. A held joint is always within reach: a few undamped Gauss-Newton steps of the
        first task bring it back (the target's distance changes a little, and is measured again).
        """
        d = self.dofs
        bad = np.flatnonzero(off)
        for k in range(_HOLD_STEPS + 1):
            if not len(bad):
                return
            cur = values[bad]
            pos, rot = self._pose(cur)
            e2, e1, dist[bad], ang[bad] = self._errors(pos, rot, goals, rows[bad])
            still = np.max(np.abs(e1), -1, initial=0.0) > tolerance
            if k == _HOLD_STEPS or not still.any():
                return
            bad, cur, pos, rot, e2, e1 = bad[still], cur[still], pos[still], rot[still], e2[still], e1[still]
            j2, j1 = self._jacobian(cur, pos, rot)
            _, held = self._step(j2, e2, j1, e1, np.ones(len(bad)), np.ones((len(bad), len(d.cols))))
            assert held is not None
            cur[:, d.cols] = np.clip(cur[:, d.cols] + self._to_channels(held), d.low, d.high)
            values[bad] = cur


def _effectors_and_held(skeleton, targets: Sequence[Target], fixed: Sequence[JointRef]) -> tuple[list[int], list[int]]:
    """The targets' joints and the held joints, each named once and never both."""
    if not targets:
        raise IKError("give at least one target")
    effectors = [joint_index(skeleton, t.joint) for t in targets]
    if len(set(effectors)) != len(effectors):
        raise IKError("two targets name the same joint")
    held = [joint_index(skeleton, f) for f in fixed]
    for h in held:
        if h in effectors:
            raise IKError(f"joint {skeleton.names[h]!r} is both a target and held")
    return effectors, held


def dls(
    motion: Motion,
    targets: Sequence[Target],
    *,
    fixed: Sequence[JointRef] = (),
    hold_orientation: bool = False,
    joints: Sequence[JointRef] | None = None,
    chain: int | None = None,
    weights: Mapping[str | int, float] | None = None,
    limits: Limits | None = None,
    frames: np.ndarray | None = None,
    start: str = "original",
    max_iterations: int = 100,
    warn: bool = True,
) -> IKResult:
    """Damped least squares IK (see the module's description); frames outside ``frames`` are unchanged."""
    problem = DLSProblem(
        motion,
        targets,
        fixed=fixed,
        hold_orientation=hold_orientation,
        joints=joints,
        chain=chain,
        weights=weights,
        limits=limits,
    )
    idx = np.arange(motion.num_frames) if frames is None else np.asarray(frames, dtype=np.int64)
    sub_values, dist, ang = problem.solve(idx, start=start, max_iterations=max_iterations)
    names = tuple(motion.skeleton.names[e] for e in problem.effectors)
    result = IKResult(problem.motion_of(sub_values, idx), names, idx, dist, ang, 1e-6 * problem.height, "dls")
    if warn:
        warn_unreached(result, problem.height)
    return result
