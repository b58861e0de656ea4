"""Steering: the user's input, the spring that turns it into a future trajectory, and motion matching.

The input is a desired ground velocity and facing (from keys, a stick or a control file). A
:class:`TrajectorySpring` point follows it with critically damped springs (its velocity toward the
desired velocity, its heading toward the desired facing; Holden's "simulation object", a spring and
no physics); its predicted positions and headings at the database's horizons are the trajectory
the search asks for. The character itself moves the way
the played clip moves, pulled gently toward the spring point (Holden's "adjustment", limited
to a share of its own speed so it never slides when standing), and searched again every
``search_interval`` seconds, when the input changes sharply, or at a clip's end. A jump to another
clip is inertialized (:mod:`.inertialization`).
Control files are read by :mod:`.control`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..body.ground import (
    from_ground_coordinates,
    ground_axes,
    to_heading_frame,
    wrap_angle,
    yaw_quat,
)
from ..kinematics import forward_kinematics
from ..rotations import angular_velocity, matrix_from_quat, quat_rotate
from .control import Control, sample_control
from .database import Database
from .errors import SynthesisError
from .features import trajectory_columns
from .inertialization import Inertializer, damping, spring_to
from .report import Reference, Synthesis

STAND_SPEED = 0.05  # m/s: a desired ground speed under this asks to stand
SHARES = np.linspace(1.0, 0.0, 9)  # shares of a frame the inertialization may decay by, fastest first


# -- what steers a character, frame by frame ----------------------------------------------------------
class Character(Protocol):
    """A character steered one frame at a time: :class:`MotionMatcher`, or a learned controller
    (:class:`kinema.learn.PFNNController`); what ``kinema play`` drives. ``reference`` is what its
    motion is made like and measured against (its skeleton, rate, unit, up axis, floor, speeds: a
    :class:`.report.Reference` with ``template`` and ``typical_speeds()``); ``place (3,)`` and
    ``heading`` its ground frame now (file units in the world, radians), ``ground_velocity (3,)``
    its ground frame's velocity in it (file units per second)."""

    @property
    def reference(self) -> Reference: ...

    place: np.ndarray
    heading: float
    ground_velocity: np.ndarray

    def step(self, desired_velocity: np.ndarray, desired_heading: float) -> None:
        """One frame toward a desired ground velocity (file units per second, the world) and heading."""

    def world_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The local transforms ``(J, 4)``, ``(J, 3)`` of the frame shown, its roots in the world."""
        ...

    def desired_trajectory(self, desired_velocity: np.ndarray, desired_heading: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the input steers: positions ``(K + 1, 3)`` and headings ``(K + 1,)`` from now on."""
        ...

    def predicted_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the character itself is going: positions ``(K + 1, 3)`` and headings from now on."""
        ...

    def status(self) -> str:
        """One line on what it does (the clip and frame matched, the phase...)."""
        ...


# -- the trajectory spring -------------------------------------------------------------------------
class TrajectorySpring:
    """Where the user steers: a point whose velocity and heading follow the input through critically
    damped springs (half-lives in seconds). Positions are in file units, headings in radians."""

    def __init__(
        self, place: np.ndarray, heading: float, velocity_halflife: float = 0.27, rotation_halflife: float = 0.27
    ) -> None:
        self.position = np.array(place, dtype=np.float64)
        self.velocity = np.zeros(3)
        self.acceleration = np.zeros(3)
        self.heading = float(heading)
        self.spin = 0.0
        self.velocity_halflife = velocity_halflife
        self.rotation_halflife = rotation_halflife

    def _goal(self, heading: float) -> float:
        return self.heading + float(wrap_angle(heading - self.heading))

    def predict(
        self, desired_velocity: np.ndarray, desired_heading: float, times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(K, 3)`` and headings ``(K,)`` ``times`` seconds ahead if the input stays as it is."""
        t = np.asarray(times, dtype=np.float64)[:, None]
        y = damping(self.velocity_halflife)
        j0 = self.velocity - desired_velocity
        j1 = self.acceleration + y * j0
        e = np.exp(-y * t)
        positions = self.position + desired_velocity * t + j0 * (1 - e) / y + j1 * (1 - e * (1 + y * t)) / y**2
        goal = self._goal(desired_heading)
        yr = damping(self.rotation_halflife)
        x0 = self.heading - goal
        tr = t[:, 0]
        headings = goal + (x0 + (self.spin + yr * x0) * tr) * np.exp(-yr * tr)
        return positions, headings

    def update(self, desired_velocity: np.ndarray, desired_heading: float, dt: float) -> None:
        """Let ``dt`` seconds pass."""
        y = damping(self.velocity_halflife)
        j0 = self.velocity - desired_velocity
        j1 = self.acceleration + y * j0
        e = math.exp(-y * dt)
        self.position = self.position + desired_velocity * dt + j0 * (1 - e) / y + j1 * (1 - e * (1 + y * dt)) / y**2
        self.velocity = desired_velocity + (j0 + j1 * dt) * e
        self.acceleration = (self.acceleration - y * j1 * dt) * e
        heading, spin = spring_to(self.heading, self.spin, self._goal(desired_heading), self.rotation_halflife, dt)
        self.heading, self.spin = float(heading), float(spin)


# -- motion matching -----------------------------------------------------------------------------
@dataclass
class Settings:
    """Motion matching's knobs (seconds unless said).

    ``search_interval``: time between searches. ``ignore_surrounding``: a search never finds the rows
    of the playing clip within this time of the playing row, behind or ahead (Holden's
    ``ignore_surrounding``, 20 frames at 60 frames/s: a jump there is no transition but a stutter,
    the same few frames over and over). ``transition_cost``: the bias toward playing on: a jump must
    bring the features this much nearer (normalised Euclidean distance) than the playing row, which
    competes while it has a future or its clip stands still from it to its end
    (:attr:`.database.Database.at_rest`); ``velocity_change`` (m/s) and
    ``facing_change`` (degrees): an input that moves this much in one frame is a sharp change and
    searches at once. ``halflife``: inertialization; ``velocity_halflife``/``rotation_halflife``: the
    spring point's springs. ``adjustment_halflife``: how fast the character is pulled toward the
    spring point, by at most ``adjustment_ratio`` of its own speed and ``turn_adjustment_ratio``
    of its turn rate (0: turning is left to the clips, since a body turned faster than it turns
    swings its head and hands faster than any clip does); ``clamp`` (m) and ``clamp_angle``
    (degrees): it is never farther than that from it (``None``: no clamp; a clamp drags feet).
    ``sync_halflife``: the spring point is drawn toward the character, halving the gap in this
    time (``None``: never), so a character that fell behind is not asked to run to catch up.
    ``speed_limit``: the inertialization's offsets decay no faster than keeps every joint under this
    multiple of its peak speed in the database (``None``: as fast as their half-life says; a jump
    between clips whose upper bodies differ then swings the head and hands faster than any clip
    does). ``foot_slide`` (m/s): and, where they can, no faster than moves a foot the clip holds on
    the ground this much faster across it than the clip does (``None``: no such limit).
    """

    search_interval: float = 0.1
    transition_cost: float = 0.25
    ignore_surrounding: float = 1 / 3
    velocity_change: float = 0.2
    facing_change: float = 10.0
    halflife: float = 0.1
    velocity_halflife: float = 0.27
    rotation_halflife: float = 0.27
    adjustment_halflife: float = 0.1
    adjustment_ratio: float = 0.1
    turn_adjustment_ratio: float = 0.0
    clamp: float | None = None
    clamp_angle: float | None = None
    sync_halflife: float | None = 0.2
    speed_limit: float | None = 1.1
    foot_slide: float | None = 0.25
    hold_still: bool = True


class MotionMatcher:
    """Motion matching over a :class:`.database.Database`, one frame per :meth:`step`.

    Sequential by nature: each frame continues the last one (the clip it plays, the offsets it
    decays, the springs it follows), so this is a loop over frames; each frame's work is
    vectorised over joints. Velocities in :meth:`step` are in file units per second, headings in
    radians (see :func:`kinema.body.ground_axes`).
    """

    def __init__(
        self,
        db: Database,
        *,
        place: np.ndarray | None = None,
        heading: float = 0.0,
        settings: Settings | None = None,
        desired_velocity: np.ndarray | None = None,
    ) -> None:
        self.db = db
        self.settings = s = settings or Settings()
        self.dt = db.frame_time
        self.up = db.up
        self.place = np.zeros(3) if place is None else np.array(place, dtype=np.float64)
        self.heading = float(heading)
        self.spring = TrajectorySpring(self.place, heading, s.velocity_halflife, s.rotation_halflife)
        self.times = np.array(db.horizons)
        self.inert = Inertializer(db.skeleton.num_joints, s.halflife)
        self.step_offset = np.zeros(3)  # inertialized offset of the ground frame's velocity (file units/s)
        self.step_offset_rate = np.zeros(3)
        self.turn_offset = 0.0  # and of its turn rate (rad/s)
        self.turn_offset_rate = 0.0
        first = np.zeros(3) if desired_velocity is None else np.asarray(desired_velocity, dtype=np.float64)
        pose_part = np.zeros(db.raw.shape[1])  # the database's mean pose features, normalised
        query = self._trajectory_query(first, heading, pose_part)
        self.row, _ = db.index.nearest(query)
        self.quats, self.trans = db.quats[self.row].copy(), db.trans[self.row].copy()
        self.spin = np.zeros((db.skeleton.num_joints, 3))
        self.velocity = np.zeros((db.skeleton.num_joints, 3))
        self.ground_velocity = db.step[self.row] / self.dt
        self.turn_rate = float(db.turn[self.row]) / self.dt
        self._timer = s.search_interval  # the first search found this row: the next is an interval on
        self._last_input: tuple[np.ndarray, float] | None = None
        self.searched = False
        self.standing = False  # whether the input asks to stand (Settings.hold_still)
        self.search_seconds = 0.0
        self.last_query = query

    def _trajectory_query(self, desired_velocity: np.ndarray, desired_heading: float, pose: np.ndarray) -> np.ndarray:
        """The normalised query: ``pose``'s normalised pose columns, then the spring's predicted trajectory."""
        db = self.db
        positions, headings = self.spring.predict(desired_velocity, desired_heading, self.times)
        local = (
            to_heading_frame((positions - self.place)[None], np.array([self.heading]), self.up)[0] * db.metres_per_unit
        )
        traj = trajectory_columns(local, headings - self.heading, self.up)
        k = len(traj)
        query = pose.copy()
        query[-k:] = (traj - db.offset[-k:]) / db.scale[-k:]
        return query

    def desired_trajectory(self, desired_velocity: np.ndarray, desired_heading: float) -> tuple[np.ndarray, np.ndarray]:
        """The spring's predicted positions ``(K + 1, 3)`` and headings, from now to the last horizon."""
        times = np.concatenate([[0.0], self.times])
        return self.spring.predict(desired_velocity, desired_heading, times)

    @property
    def reference(self) -> Database:
        return self.db

    def world_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The local transforms ``(J, 4)``, ``(J, 3)`` of the pose shown, its roots in the world."""
        q, t = self.db.world_transforms(self.quats[None], self.trans[None], self.place[None], np.array([self.heading]))
        return q[0], t[0]

    def status(self) -> str:
        clip, frame = self.db.where(self.row)
        return f"matched {clip}   frame {frame}   search {1e3 * self.search_seconds:.2f} ms"

    def predicted_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`matched_trajectory` (:class:`Character`'s name)."""
        return self.matched_trajectory()

    def matched_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the playing clip goes: its future positions ``(K + 1, 3)`` and headings from the character."""
        db = self.db
        k = len(self.times)
        raw = db.raw[self.row]
        pos2 = raw[-4 * k : -2 * k].reshape(k, 2) / db.metres_per_unit
        direction = raw[-2 * k :].reshape(k, 2)
        forward, left = ground_axes(self.up)
        local = pos2[:, :1] * forward + pos2[:, 1:] * left
        q = yaw_quat(self.heading, self.up.vector)
        positions = np.concatenate([[self.place], self.place + quat_rotate(q, local)])
        headings = self.heading + np.concatenate([[0.0], np.arctan2(direction[:, 1], direction[:, 0])])
        return positions, headings

    def step(self, desired_velocity: np.ndarray, desired_heading: float) -> None:
        """One frame: search if it is time, play on, follow the spring point."""
        db, s, dt = self.db, self.settings, self.dt
        vd = np.asarray(desired_velocity, dtype=np.float64)
        sharp = False
        if self._last_input is not None:
            dv = np.linalg.norm(vd - self._last_input[0]) * db.metres_per_unit
            df = abs(float(wrap_angle(desired_heading - self._last_input[1])))
            sharp = dv > s.velocity_change or df > math.radians(s.facing_change)
        self._last_input = (vd, float(desired_heading))
        self.standing = s.hold_still and float(np.linalg.norm(vd)) * db.metres_per_unit < STAND_SPEED
        nxt = int(db.next_row[self.row])
        held = self.standing and bool(db.still[self.row]) and (nxt < 0 or not db.still[nxt])
        settled = self.standing and bool(db.still[self.row])  # standing on a still row: no search until the input moves
        self.searched = sharp or (nxt < 0 and not held) or (self._timer <= 0 and not settled)
        if self.searched:
            self._search(vd, desired_heading)
            nxt = int(db.next_row[self.row])
            held = self.standing and bool(db.still[self.row]) and (nxt < 0 or not db.still[nxt])
        self._timer -= dt
        row = self.row
        self.row = row if held else nxt  # held: stays on the last still frame (see Settings.hold_still)
        before = (self.quats, self.trans, self.place, self.heading)
        # the ground frame moves as the clip does, with the inertialized offset of its velocity
        offset, rate = spring_to(self.step_offset, self.step_offset_rate, 0.0, s.halflife, dt)
        self.step_offset, self.step_offset_rate = offset, rate
        turn_offset, turn_rate = spring_to(self.turn_offset, self.turn_offset_rate, 0.0, s.halflife, dt)
        self.turn_offset, self.turn_offset_rate = float(turn_offset), float(turn_rate)
        velocity = (0.0 if held else db.step[row] / dt) + self.step_offset
        turn = (0.0 if held else float(db.turn[row]) / dt) + self.turn_offset
        q = yaw_quat(self.heading, self.up.vector)
        self.place = self.place + quat_rotate(q, velocity) * dt
        self.heading += turn * dt
        self.ground_velocity, self.turn_rate = velocity, turn
        self.spring.update(vd, desired_heading, dt)
        self._adjust()
        if s.sync_halflife is not None:  # the spring point follows the character (Holden's synchronization)
            u = self.up.vector
            gap = self.place - self.spring.position
            share = 1.0 - 0.5 ** (dt / max(s.sync_halflife, 1e-9))
            self.spring.position = self.spring.position + share * (gap - (gap @ u) * u)
        quats, trans = self._pose(dt, before)
        self.spin = angular_velocity(self.quats, quats, dt)
        self.velocity = (trans - self.trans) / dt
        self.quats, self.trans = quats, trans

    def _search(self, desired_velocity: np.ndarray, desired_heading: float) -> None:
        """Search the database and jump to the row found if it matches better than playing on by more
        than the transition cost. The rows around the playing one in its clip are never found: a jump
        there is no transition, only a stutter (see :class:`Settings`)."""
        db, s = self.db, self.settings
        began = time.perf_counter()
        query = self._trajectory_query(desired_velocity, desired_heading, db.features[self.row])
        index = db.still_index if self.standing and db.still_index is not None else db.index
        best, cost = index.nearest(query, self.surrounding())
        if best < 0:  # every row a search may find is around this one (one short clip)
            best, cost = index.nearest(query)
        self.search_seconds = time.perf_counter() - began
        self.last_query = query
        self._timer = s.search_interval
        # playing on competes while the row has a future or stands still to its clip's end (the features
        # of another row see its clip's end coming, and would stop a walk)
        going = (db.valid[self.row] or db.at_rest[self.row]) and db.next_row[self.row] >= 0
        going = going or (self.standing and bool(db.still[self.row]))  # a still row held on competes
        here = float(np.linalg.norm(query - db.features[self.row])) if going else math.inf
        if best != self.row and cost + s.transition_cost < here:
            self.transition_to(best)

    def surrounding(self) -> tuple[int, int]:
        """The rows ``a`` to ``b - 1`` of the playing clip within ``ignore_surrounding`` seconds of the
        playing row, the row itself included: what a search leaves out."""
        db = self.db
        k = int(db.clip_of[self.row])
        w = int(round(self.settings.ignore_surrounding * db.fps))
        return max(int(db.starts[k]), self.row - w), min(int(db.starts[k + 1]), self.row + w + 1)

    def world_positions(self, quats: np.ndarray | None = None, trans: np.ndarray | None = None) -> np.ndarray:
        """World joint positions ``(J, 3)`` of a pose in the character's ground frame (default: the one shown)."""
        q = self.quats if quats is None else quats
        t = self.trans if trans is None else trans
        return self._world(q[None], t[None], self.place[None], np.array([self.heading]))[0]

    def _world(self, quats: np.ndarray, trans: np.ndarray, place: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """World joint positions ``(n, J, 3)`` of poses ``(n, J, ...)`` in ground frames ``(n, 3)``, ``(n,)``."""
        local = forward_kinematics(self.db.skeleton.parents, quats, trans).positions
        turn = matrix_from_quat(yaw_quat(heading, self.up.vector))  # (n, 3, 3)
        return np.einsum("nij,nkj->nki", turn, local) + place[:, None]

    def _pose(self, dt: float, before: tuple) -> tuple[np.ndarray, np.ndarray]:
        """The pose shown after ``dt``: the new row with the inertialization's offsets decayed, but no
        faster than keeps every joint within ``speed_limit`` of its peak speed in the database and,
        where possible, the feet the clip holds on the ground from sliding (``foot_slide``).

        ``before`` is the pose shown last and its ground frame. Decaying the offsets by a share of
        ``dt`` (the largest of ``SHARES`` that keeps those bounds) slows the blend; the shares are
        tried together, in one call of the core's forward kinematics.
        """
        db, inert, s = self.db, self.inert, self.settings
        state = inert.state()
        row_q, row_t = db.quats[self.row], db.trans[self.row]
        quats, trans = inert.update(row_q, row_t, dt)
        if (s.speed_limit is None and s.foot_slide is None) or inert.settled(db.metres_per_unit):
            return quats, trans
        cq, ct = [quats], [trans]
        for share in SHARES[1:]:  # slower decays, tried together
            inert.restore(state)
            inert.advance(share * dt)
            q, t = inert.apply(row_q, row_t)
            cq.append(q)
            ct.append(t)
        n = len(cq)
        places = np.concatenate([before[2][None], np.repeat(self.place[None], n, axis=0)])
        headings = np.concatenate([[before[3]], np.full(n, self.heading)])
        world = self._world(np.array([before[0], *cq]), np.array([before[1], *ct]), places, headings)
        move = world[1:] - world[0]
        mpu, u = db.metres_per_unit, self.up.vector
        limit = np.inf if s.speed_limit is None else s.speed_limit
        excess = (np.linalg.norm(move, axis=-1) * (mpu / dt) / (limit * db.peak_speed)).max(axis=1)
        ok = excess <= 1.0
        planted = db.contact[self.row]
        if s.foot_slide is not None and planted.any():
            feet = list(db.joints.contacts)
            across = move[:, feet] - (move[:, feet] @ u)[..., None] * u
            slide = np.linalg.norm(across, axis=-1) * (mpu / dt) - db.foot_speed[self.row]
            held = ok & np.all((slide <= s.foot_slide) | ~planted, axis=1)
            if held.any():
                ok = held
        pick = int(np.argmax(ok)) if ok.any() else int(np.argmin(excess))
        inert.restore(state)
        inert.advance(SHARES[pick] * dt)
        return cq[pick], ct[pick]

    def transition_to(self, best: int) -> None:
        """Jump to a valid row (one with a future), inertialized: the next :meth:`step` plays on from it."""
        db, dt = self.db, self.dt
        if not 0 <= best < db.num_rows or not db.valid[best]:
            raise SynthesisError(f"row {best} is not a row the search could return (it has no future)")
        nxt = int(db.next_row[best])  # valid rows have a future: a next row
        dst = (
            db.quats[best],
            angular_velocity(db.quats[best], db.quats[nxt], dt),
            db.trans[best],
            (db.trans[nxt] - db.trans[best]) / dt,
        )
        self.inert.transition((self.quats, self.spin, self.trans, self.velocity), dst)
        self.step_offset = self.ground_velocity - db.step[best] / dt
        self.step_offset_rate = np.zeros(3)
        self.turn_offset = self.turn_rate - float(db.turn[best]) / dt
        self.turn_offset_rate = 0.0
        self.row = best

    def _adjust(self) -> None:
        """Pull the character toward the spring point, by at most a share of its own motion."""
        s, dt, u = self.settings, self.dt, self.up.vector
        gap = self.spring.position - self.place
        gap = gap - (gap @ u) * u
        pull = 1.0 - math.exp(-math.log(2.0) * dt / max(s.adjustment_halflife, 1e-9))
        move = gap * pull
        most = s.adjustment_ratio * float(np.linalg.norm(self.ground_velocity)) * dt
        length = float(np.linalg.norm(move))
        if length > most:
            move *= most / length
        self.place = self.place + move
        turn = float(wrap_angle(self.spring.heading - self.heading)) * pull
        most_turn = s.turn_adjustment_ratio * abs(self.turn_rate) * dt
        self.heading += float(np.clip(turn, -most_turn, most_turn))
        # clamping: never farther than clamp (m) or clamp_angle from the spring point
        gap = self.spring.position - self.place
        gap = gap - (gap @ u) * u
        far = float(np.linalg.norm(gap)) * self.db.metres_per_unit
        if s.clamp is not None and far > s.clamp:
            self.place = self.place + gap * (1.0 - s.clamp / far)
        off = float(wrap_angle(self.spring.heading - self.heading))
        if s.clamp_angle is not None and abs(off) > math.radians(s.clamp_angle):
            self.heading += off - math.copysign(math.radians(s.clamp_angle), off)


# -- scripted synthesis ----------------------------------------------------------------------------
def synthesize(
    db: Database, control: Control, settings: Settings | None = None, *, foot_lock: bool = False
) -> Synthesis:
    """Motion matching driven by a scripted control, from the ground's origin facing the first key's facing.

    The result has the database's skeleton and frame rate and ``round(duration * fps)`` frames;
    it is the same every run. Sequential by nature (a loop over frames, see :class:`MotionMatcher`).
    ``foot_lock`` holds the feet still during their contacts afterwards (
    :func:`kinema.ik.foot_lock`: less skating, at the price of leg speeds the clips may not have).
    """
    control, velocity, facing = sample_control(control, db)
    frames = len(facing)
    world_velocity = from_ground_coordinates(velocity, db.up) / db.metres_per_unit
    heading = np.radians(facing)
    matcher = MotionMatcher(db, heading=float(heading[0]), settings=settings, desired_velocity=world_velocity[0])
    j = db.skeleton.num_joints
    quats, trans = np.empty((frames, j, 4)), np.empty((frames, j, 3))
    place, head = np.empty((frames, 3)), np.empty(frames)
    rows, searched, search_ms = np.empty(frames, np.int64), np.zeros(frames, bool), np.zeros(frames)
    for f in range(frames):  # sequential: each frame continues the last
        if f:
            matcher.step(world_velocity[f], float(heading[f]))
        quats[f], trans[f], place[f] = matcher.quats, matcher.trans, matcher.place
        head[f], rows[f] = matcher.heading, matcher.row
        searched[f], search_ms[f] = matcher.searched, matcher.search_seconds * 1e3 if matcher.searched else 0.0
    motion = db.motion(quats, trans, place, head)
    if foot_lock:
        from ..ik import foot_lock as lock

        names = db.joints.names(db.skeleton)
        feet = [names["left_foot"], names["right_foot"]]
        motion = lock(motion, feet=feet, up=db.up, metres_per_unit=db.metres_per_unit).motion
    return Synthesis(db, control, motion, rows, searched, search_ms)


__all__ = ["MotionMatcher", "Settings", "TrajectorySpring", "synthesize"]
