"""Foot locking and the ground fix.

**Foot locking** (:func:`foot_lock`), after Kovar, Schreiner and Gleicher, "Footskate cleanup
for motion capture editing" (SCA 2002), holds whichever part of each foot is on the ground
(:func:`~kinema.ik.contacts.detect_contacts`' contacts of the ankle and the toe) where it
touched down: the ankle from heel strike, the toe from when it comes to rest on the held foot,
both while both are down (the foot turned so they stay), the toe alone once the heel lifts (the
foot rolling on it back to its own orientation: never more than a quarter faster than the foot
turns in the clip, but fast enough that the heel leaves the ground at the contacts' release
speed) and likewise the heel alone when the toe lifts first. Each held joint stays exactly
where it was on its first held frame. Outside the contacts the change fades in and out over
``blend`` seconds with a ramp flat at both ends, so a foot reaches its plant and leaves it at the
clip's own speed: the lock stops a foot only where it holds it, and a detector of the result
sees the contacts that were held, not longer ones slowed down on their way in or out. The legs
are solved with analytic two-bone IK (:mod:`kinema.ik.twobone`); the root goes down, smoothly and
never less than needed, where a planted leg would have to stretch past 98.5% of its length; the
feet's joints (ankles, toes; not the End Sites at the toe tips, which follow toe joints mocap
rarely measures) are kept above the ground plane. Only the legs' rotations and the root's
position change; every joint above the hips keeps its channels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..body.roles import body_joint
from ..errors import IKError
from ..figure import UpAxis, guess_units, up_axis
from ..kinematics import WorldPose
from ..motion import Motion
from ..rotations import matrix_from_quat, quat_mul, quat_normalize, quat_rotate, slerp
from ._chains import JointRef, encode_rotations, position_columns, require_rotations
from ._geometry import apply, between_quat, transpose, unit
from .contacts import RELEASE, Contacts, detect_contacts, find_feet, joint_speeds, runs
from .metrics import contact_drift
from .twobone import solve_two_bone

# share of its length a re-solved leg may stretch to. The knee's angle goes as the square root of the leg's
# missing length, so near straight any wobble of the hip-ankle distance is amplified (x3.5 at 99%, x14 at
# 99.94%, where Xia's strutting stance legs are): no exemption for legs the original holds straighter
_EXTENSION = 0.985
_CATCH_UP = 0.25  # a lifted foot rolls back to its orientation at most this much faster than it turns in the clip
_ROLL_TIME = 0.5  # seconds within which it has rolled back
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class FootLock:
    """A foot-locked motion, the contacts it held, and what it changed."""

    motion: Motion
    original: Motion
    contacts: Contacts
    feet: tuple[tuple[str, str | None], ...]
    root_lowered: np.ndarray  # (F,) file units the root went down
    lifted: np.ndarray  # (F, feet) file units each foot was raised to stay above the ground
    unreached: np.ndarray  # (F, feet) True where a leg could not reach its plant
    ground: float

    def summary(self) -> dict:
        """Contacts, drift during contacts before and after (metres), root lowering and lifting."""
        mpu = self.contacts.metres_per_unit
        before = contact_drift(self.original, self.contacts)
        after = contact_drift(self.motion, self.contacts)

        def stats(d: np.ndarray) -> dict:
            if not len(d):
                return {"median": 0.0, "p90": 0.0, "max": 0.0}
            return {"median": float(np.median(d)), "p90": float(np.percentile(d, 90)), "max": float(d.max())}

        return {
            "units": "metres",
            "metres_per_unit": mpu,
            "ground_height_file_units": self.ground,
            **self.contacts.summary(),
            "drift_during_contacts": {
                name: {"before": stats(before[name]), "after": stats(after[name])} for name in self.contacts.joints
            },
            "root_lowered_max_m": float(self.root_lowered.max(initial=0.0) * mpu),
            "feet_lifted_max_m": float(self.lifted.max(initial=0.0) * mpu),
            "frames_a_leg_could_not_reach": int(self.unreached.any(axis=1).sum()),
        }


@dataclass(frozen=True)
class _FootTarget:
    """Where one foot's ankle goes and how the foot turns, per frame (world)."""

    shift: np.ndarray  # (F, 3) the ankle's displacement
    turn: np.ndarray  # (F, 3, 3) the foot's world turn
    held: np.ndarray  # (F,) frames the foot is planted
    lifted: np.ndarray  # (F,) how far it was raised to stay above the ground


def foot_lock(
    motion: Motion,
    *,
    feet: Sequence[JointRef] | None = None,
    contacts: Contacts | None = None,
    blend: float = 0.2,
    ground: float | str | None = "auto",
    height: float = 0.05,
    speed: float = 0.4,
    window: float = 0.1,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
) -> FootLock:
    """Hold each foot still during its contacts (see the module's description).

    ``feet`` names the ankle joints (default: found by name); ``contacts`` overrides the
    detection (``height``, ``speed``, ``window`` as in :func:`detect_contacts`). ``blend`` is
    how long (seconds) a change takes to fade in and out around a contact. ``ground`` is the
    height of the ground plane along the up vector in file units, ``"auto"`` (height 0 when the
    feet come within 10 cm of it, else the feet's own lowest level: some files stand above or
    below 0), or None (do not keep feet above it).
    """
    if motion.num_frames == 0:
        raise IKError("foot locking needs a motion with frames")
    skel = motion.skeleton
    pairs = find_feet(skel, feet)
    legs = _legs(skel, pairs)
    axis = up_axis(motion, up)
    pose = motion.world()
    if contacts is None:
        joints = [j for a, t in pairs for j in (a, t) if j is not None]
        contacts = detect_contacts(
            motion,
            joints,
            height=height,
            speed=speed,
            window=window,
            up=axis,
            metres_per_unit=metres_per_unit,
            pose=pose,
        )
    if isinstance(ground, str):
        if ground != "auto":
            raise IKError(f"ground must be a height, 'auto' or None, got {ground!r}")
        ground = _ground_level(pose, pairs, axis, contacts.metres_per_unit)
    ramp = blend * motion.fps
    targets = [_foot_target(pose.positions, a, toe, contacts, skel, ramp, motion.fps, ground, axis) for a, toe in pairs]
    drop = _root_drop(pose.positions, legs, targets, axis.vector, ramp)
    values = _lower_root(motion, pose, drop, axis.vector)
    values, unreached = _solve_legs(motion, pose, legs, targets, -drop[:, None] * axis.vector, values)
    return FootLock(
        motion.replace(values=values),
        motion,
        contacts,
        tuple((skel.names[a], None if t is None else skel.names[t]) for a, t in pairs),
        drop,
        np.stack([t.lifted for t in targets], axis=1),
        unreached,
        0.0 if ground is None else float(ground),
    )


def keep_above_ground(
    motion: Motion,
    *,
    feet: Sequence[JointRef] | None = None,
    ground: float | str = "auto",
    blend: float = 0.2,
    up: UpAxis | str | None = None,
    metres_per_unit: float | None = None,
) -> FootLock:
    """Only the ground penetration fix of :func:`foot_lock`: feet (ankles, toes) raised where they are below
    the ground plane, with a smooth lift that is never less than needed; nothing is planted."""
    if motion.num_frames == 0:
        raise IKError("the ground fix needs a motion with frames")
    pairs = find_feet(motion.skeleton, feet)
    axis = up_axis(motion, up)
    mpu = metres_per_unit if metres_per_unit is not None else guess_units(motion, axis).metres_per_unit
    idx = [j for a, t in pairs for j in (a, t) if j is not None]
    none = Contacts(
        tuple(motion.skeleton.names[j] for j in idx),
        np.zeros((motion.num_frames, len(idx)), bool),
        np.zeros(len(idx)),
        axis,
        mpu,
        0.0,
        0.0,
        0.0,
        0.0,
        tuple(idx),
    )
    return foot_lock(
        motion, feet=[a for a, _ in pairs], contacts=none, blend=blend, ground=ground, up=axis, metres_per_unit=mpu
    )


# -- the phases of foot_lock ------------------------------------------------------------------------------


def _legs(skel, pairs: list[tuple[int, int | None]]) -> list[tuple[int, int, int]]:
    """``(hip, knee, ankle)`` of each foot, each with three rotation channels."""
    legs = []
    for a, _ in pairs:
        k = int(skel.parents[a])
        h = int(skel.parents[k]) if k >= 0 else -1
        if h < 0:
            raise IKError(f"foot {skel.names[a]!r} needs a knee and a hip above it")
        require_rotations(skel, [h, k, a], "foot locking")
        legs.append((h, k, a))
    return legs


def _ground_level(pose: WorldPose, pairs: list, axis: UpAxis, mpu: float) -> float:
    """Height 0 when the feet's lowest level (1st percentile) is within 10 cm of it, else that level."""
    joints = [j for a, t in pairs for j in (a, t) if j is not None]
    pts = pose.positions[:, joints] @ axis.vector
    level = float(np.percentile(pts.min(axis=1), 1))
    return 0.0 if abs(level * mpu) < 0.1 else level


def _foot_target(
    P: np.ndarray,
    ankle: int,
    toe: int | None,
    contacts: Contacts,
    skel,
    ramp: float,
    fps: float,
    ground: float | None,
    axis: UpAxis,
) -> _FootTarget:
    """One foot's planted ankle and turn (:func:`_plant`), faded in and out, raised above the ground."""
    n = len(P)
    plant = _plant(P, ankle, toe, contacts, skel, ramp, fps)
    turn = matrix_from_quat(plant.turn)
    foot = P[:, toe] - P[:, ankle] if toe is not None else np.zeros((n, 3))
    shift = plant.shift(foot, turn, ramp)
    lifted = np.zeros(n)
    if ground is not None:  # the foot's joints (ankle, toe) stay above the ground
        u = axis.vector
        pts = [P[:, ankle] + shift] + ([P[:, ankle] + shift + apply(turn, foot)] if toe is not None else [])
        need = np.maximum(0.0, ground - np.min(np.stack([p @ u for p in pts], axis=1), axis=1))
        lifted = _lift(need, plant.known, int(round(ramp)))
        shift = shift + lifted[:, None] * u
    return _FootTarget(shift, turn, plant.known, lifted)


def _root_drop(P: np.ndarray, legs: list, targets: list[_FootTarget], u: np.ndarray, ramp: float) -> np.ndarray:
    """How far (file units, ``(F,)``) the root goes down so every leg reaches its target, smoothly.

    A planted leg may stretch to 98.5% of its length: a knee solved nearer to straight swings fast for a
    small move of the foot ("knee popping"), even where the original leg is straighter (Xia's stance legs
    at 99.94%, swing legs overextending through straight). Where lowering the root does not help (a leg
    reaching out more than 60 degrees from down, a kick: going down x shortens it by less than x/2) and on
    a leg only the ground's lift moves (up: shorter, so the ground fix alone never lowers the root), the leg
    may keep the original's extension.
    """
    drop = np.zeros(len(P))
    for (h, k, a), t in zip(legs, targets):
        full = np.linalg.norm(P[:, k] - P[:, h], axis=-1) + np.linalg.norm(P[:, a] - P[:, k], axis=-1)
        v = P[:, a] + t.shift - P[:, h]
        down = -(v @ u) / np.maximum(np.linalg.norm(v, axis=-1), 1e-300)
        strict = (t.held | (down >= 0.5)) & t.held.any()
        own = np.minimum(np.linalg.norm(P[:, a] - P[:, h], axis=-1), full * (1 - 1e-6))
        reach = np.where(strict, _EXTENSION * full, np.maximum(own, _EXTENSION * full))
        vu = v @ u
        disc = vu**2 - (np.sum(v * v, -1) - reach**2)
        need = np.where(np.sum(v * v, -1) > reach**2, np.where(disc >= 0, -vu - np.sqrt(np.maximum(disc, 0)), -vu), 0.0)
        moved = np.any(t.shift != 0, axis=-1)  # a leg asked for its own ankle reaches it as it is
        drop = np.maximum(drop, np.where(moved & (need > 1e-9 * full), need, 0.0))  # nor is rounding a need
    return _cover(drop, int(round(ramp)))


def _lower_root(motion: Motion, pose: WorldPose, drop: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The motion's values with the body joint ``drop`` lower (a root without position channels stays)."""
    skel = motion.skeleton
    values = motion.values.copy()
    body = body_joint(motion)
    axes, cols = position_columns(skel, body)
    if not drop.any() or len(cols) < 3:
        drop[:] = 0.0
        return values
    parent = int(skel.parents[body])
    shift = -drop[:, None] * u  # world
    local = shift if parent < 0 else np.einsum("fji,fj->fi", pose.rotations[:, parent], shift)
    values[:, cols] += local[:, axes]
    return values


def _solve_legs(
    motion: Motion, pose: WorldPose, legs: list, targets: list[_FootTarget], down: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each leg re-solved (two-bone IK from the lowered hips) where its target or the root moved: the new
    values and where a leg could not reach ``(F, feet)``."""
    skel = motion.skeleton
    P, R = pose.positions, pose.rotations
    n = len(P)
    unreached = np.zeros((n, len(legs)), bool)
    lowered = np.any(down != 0, axis=-1)
    for i, ((h, k, a), t) in enumerate(zip(legs, targets)):
        move = np.any(t.shift != 0, axis=-1) | lowered | np.any(t.turn != np.eye(3), axis=(-1, -2))
        if not move.any():
            continue
        target = P[:, a] + t.shift
        rh, rk, end = solve_two_bone(P[:, h] + down, P[:, k] + down, P[:, a] + down, target, R[:, h], R[:, k])
        miss = np.linalg.norm(end - target, axis=-1) > 1e-6 * np.linalg.norm(P[:, k] - P[:, h], axis=-1)
        unreached[:, i] = move & miss
        rp = R[:, int(skel.parents[h])] if skel.parents[h] >= 0 else np.broadcast_to(np.eye(3), (n, 3, 3))
        local = np.stack([transpose(rp) @ rh, transpose(rh) @ rk, transpose(rk) @ t.turn @ R[:, a]], axis=1)
        cols, enc = encode_rotations(motion, [h, k, a], local)
        values[np.flatnonzero(move)[:, None], cols] = enc[move]
    return values, unreached


# -- planting one foot ------------------------------------------------------------------------------------


@dataclass
class _Plant:
    """One foot's plan, defined on the frames it is held (``known``): the ankle's displacement, the foot's
    world turn (quaternions, already rolled back), and the frames after a contact that ended on the toe."""

    disp: np.ndarray  # (F, 3)
    known: np.ndarray  # (F,) bool
    turn: np.ndarray  # (F, 4)
    toe_last: np.ndarray  # (F,) bool: from the end of a contact that ended on the toe to the next contact

    def shift(self, foot: np.ndarray, turn: np.ndarray, ramp: float) -> np.ndarray:
        """The ankle's displacement on every frame: each contact's change faded out flat from the joint held
        last (the toe leaves the ground at its own speed while the foot still rolls back to its orientation)."""
        by_ankle = _fade(self.disp, self.known, ramp)
        if not self.toe_last.any():
            return by_ankle
        roll = apply(turn, foot) - foot  # how the turn moves the toe
        by_toe = _fade(self.disp + roll, self.known, ramp) - roll
        return np.where(self.toe_last[:, None], by_toe, by_ankle)


def _plant(
    P: np.ndarray, ankle: int, toe: int | None, contacts: Contacts, skel, ramp: float, frames_per_second: float
) -> _Plant:
    """How the foot is planted, contact by contact (sequential within a contact by nature).

    While only the heel (ankle) is down, the ankle is held where it touched down. Once the toe
    is down too it is held where it landed, and the foot turns (the smallest turn) so both stay.
    While only one of them is down the foot rolls on it back to its own orientation
    (:func:`_roll_back`), on the toe after the heel lifts.
    """
    n = len(P)
    name_a = skel.names[ankle]
    on_a = contacts.of(name_a) if name_a in contacts.joints else np.zeros(n, bool)
    on_t = np.zeros(n, bool)
    if toe is not None and skel.names[toe] in contacts.joints:
        on_t = contacts.of(skel.names[toe])
    foot, steady = _steady_foot(P, ankle, toe, on_a | on_t, ramp, frames_per_second)
    if toe is not None:
        on_a, on_t = _settle(P[:, ankle], foot, on_a, on_t, contacts, name_a, skel.names[toe], frames_per_second)
    known = on_a | on_t
    plan = _Plant(np.zeros((n, 3)), known, np.tile(_IDENTITY, (n, 1)), np.zeros(n, bool))
    contact_runs = runs(known)
    ends = [r[0] for r in contact_runs[1:]] + [n]
    leave = np.array([RELEASE * contacts.speed, contacts.lift]) / contacts.metres_per_unit  # file units (per s)
    for (start, stop), end in zip(contact_runs, ends):
        _hold(plan, P[:, ankle], foot, on_a, on_t, (start, stop, end), frames_per_second, leave)
    if steady is not None:
        plan.turn = quat_normalize(quat_mul(plan.turn, steady))
    return plan


def _steady_foot(
    P: np.ndarray, ankle: int, toe: int | None, known: np.ndarray, ramp: float, fps: float
) -> tuple[np.ndarray, np.ndarray | None]:
    """The foot's vector (ankle to toe, ``(F, 3)``), smoothed over about 1/60 s where planted, and the turn
    ``(F, 4)`` from the original's to it (None without a toe). A planted foot passes the jitter of its
    orientation up the leg (a toe held still makes the ankle shake instead), amplified at the knee."""
    n = len(P)
    if toe is None:
        return np.zeros((n, 3)), None
    foot = P[:, toe] - P[:, ankle]
    if not known.any():
        return foot, None
    from scipy.ndimage import gaussian_filter1d

    smooth = gaussian_filter1d(foot, sigma=max(fps / 60.0, 0.5), axis=0, mode="nearest")
    weight = _fade(np.ones(n), known, ramp)[:, None]
    used = unit((1 - weight) * unit(foot) + weight * unit(smooth)) * np.linalg.norm(foot, axis=-1, keepdims=True)
    return used, between_quat(foot, used)


def _settle(
    A: np.ndarray,
    foot: np.ndarray,
    on_a: np.ndarray,
    on_t: np.ndarray,
    contacts: Contacts,
    ankle: str,
    toe: str,
    fps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The contacts of the ankle and the toe, the second of them to land down from when it comes to rest.

    Once the heel is held, the toe no longer moves with the ankle's slide (nor jitters with the foot's turn,
    smoothed where planted): it comes down, slower than in the clip, on the foot turning about the held ankle
    (the heel likewise about a held toe). It is planted from the first frame it is low and slow (the
    contacts' own thresholds) on that held foot, not later; one that never lands by the clip's measure is
    planted where it stays low and slow on the held foot for ``window`` seconds.
    """
    if ankle not in contacts.joints or toe not in contacts.joints:
        return on_a, on_t
    on_a, on_t = on_a.copy(), on_t.copy()
    u, mpu = contacts.up.vector, contacts.metres_per_unit
    for start, stop in runs(on_a | on_t):
        heel_first = bool(on_a[start])
        if heel_first == bool(on_t[start]):
            continue
        later = on_t if heel_first else on_a
        lands = bool(later[start:stop].any())
        land = start + int(np.argmax(later[start:stop])) if lands else stop
        held = A[start] + (0.0 if heel_first else foot[start])
        path = held + (1.0 if heel_first else -1.0) * foot[start : min(land + 1, len(A))]  # on the held foot
        level = contacts.levels[contacts.joints.index(toe if heel_first else ankle)]
        low = (path @ u - level) * mpu < contacts.height
        slow = joint_speeds(path, fps) * mpu < contacts.speed if len(path) > 1 else low
        rest = (low & slow)[: land - start]
        if lands:  # the stretch at rest that runs into its own landing
            moving = np.flatnonzero(~rest)
            later[start + (int(moving[-1]) + 1 if len(moving) else 0) : land] = True
        else:
            for a, b in runs(rest):
                if b - a >= contacts.window * fps:
                    later[start + a : start + b] = True
    return on_a, on_t


def _hold(
    plan: _Plant,
    A: np.ndarray,
    foot: np.ndarray,
    on_a: np.ndarray,
    on_t: np.ndarray,
    span: tuple[int, int, int],
    fps: float,
    leave: np.ndarray,
) -> None:
    """Plan one contact ``[start, stop)`` (the next one starts at ``end``), stretch by stretch of heel, toe or
    both down (see :func:`_plant`); ``leave``: the speed (file units/s) a lifted end leaves the ground at, and how
    far (file units) it rises at that speed at least."""
    start, stop, end = span
    disp, turn = plan.disp, plan.turn

    def hold(frames: np.ndarray, along: np.ndarray) -> np.ndarray:
        """The turns that keep the foot pointing ``along`` (the heel and the toe where they were planted)."""
        return between_quat(foot[frames], np.broadcast_to(along, (len(frames), 3)))

    def roll(frames: np.ndarray) -> None:
        """The turns of a lifted foot rolling back to its own orientation (none once it has)."""
        frames = frames[frames - begin < len(back)]
        turn[frames] = slerp(hold(frames, along), np.broadcast_to(_IDENTITY, (len(frames), 4)), back[frames - begin])

    state = on_a[start:stop].astype(int) + 2 * on_t[start:stop].astype(int)  # 1 heel, 2 toe, 3 both
    ankle_plant = A[start]  # where the heel touches down (used once it is down)
    rolled = False  # the toe has rolled the foot since the ankle was planted
    toe_plant = None
    along, begin, back = None, 0, np.zeros(0)  # the flat foot's direction; how far it rolled back since `begin`
    cuts = np.flatnonzero(np.diff(state)) + 1
    bounds = np.concatenate([[0], cuts, [stop - start]]) + start
    for a, b in zip(bounds[:-1], bounds[1:]):
        f = np.arange(a, b)
        kind = state[a - start]
        if kind & 1 and rolled:  # the heel comes down again where rolling on the toe put it
            ankle_plant = A[a - 1] + disp[a - 1]
            rolled = False
        if kind & 2 and (a == start or not state[a - 1 - start] & 2):
            toe_plant = None  # the toe comes down (again): it is planted where it lands
        if kind == 3:  # both down: hold the ankle, turn the foot to keep the toe
            if toe_plant is None:
                toe_plant = ankle_plant + (quat_rotate(turn[a - 1], foot[a]) if along is not None else foot[a])
            disp[f] = ankle_plant - A[f]
            along = toe_plant - ankle_plant
            turn[f] = hold(f, along)
            # for when the heel or the toe lifts
            begin, back = b, _roll_back(foot, along, b, min(end, b + int(np.ceil(_ROLL_TIME * fps)) + 1), fps, leave)
            continue
        if along is not None:
            roll(f)
        if kind == 1:  # heel only
            disp[f] = ankle_plant - A[f]
        else:  # toe only: roll on the toe
            if toe_plant is None:  # where the foot puts it as it lands (after the heel: on the held foot)
                toe_plant = A[a] + foot[a] if a == start else A[a - 1] + disp[a - 1] + quat_rotate(turn[a], foot[a])
            disp[f] = toe_plant - quat_rotate(turn[f], foot[f]) - A[f]
            rolled = True
    if state[-1] == 2:  # ended on the toe: the toe leaves the ground first, the foot still rolling
        plan.toe_last[stop:end] = True
    if along is not None:  # the foot goes on rolling back after it lifts
        roll(np.arange(stop, end))


def _roll_back(foot: np.ndarray, along: np.ndarray, begin: int, end: int, fps: float, leave: np.ndarray) -> np.ndarray:
    """How far (0 to 1) a foot held pointing ``along`` has rolled back to its own orientation, frame by frame
    from ``begin`` (the first frame after the heel or the toe lifted) to where it has (or ``end``).

    The turn left over only shrinks: each frame by ``_CATCH_UP`` of the clip's own turning (so the foot
    turns no more than that much faster than in the clip), to none within ``_ROLL_TIME``, and at first
    fast enough that the lifted end leaves the one still down at ``leave[0]`` (file units per second) for
    ``leave[1]`` (file units): slower, it would still stand on the ground by the contacts' own measure.
    """
    f = np.arange(begin, end)
    if not len(f):
        return np.zeros(0)
    speed, rise = leave
    left0 = _angle(foot[begin], along)
    theta = _angle(foot[f], along)  # the turn that would keep the foot as it was held
    turning = _angle(foot[f - 1], foot[f])  # the clip's own, per frame
    lifting = np.where(
        f - begin < rise * fps / speed, speed / fps / np.maximum(np.linalg.norm(foot[f], axis=-1), 1e-300), 0
    )
    left = left0 - np.cumsum(np.maximum(_CATCH_UP * turning, lifting))
    left = np.minimum(left, left0 * (1.0 - smootherstep((f - begin + 1) / (_ROLL_TIME * fps))))
    left = np.maximum(np.minimum.accumulate(np.minimum(left, theta)), 0.0)
    done = np.flatnonzero(left == 0.0)
    return np.clip(1.0 - left / np.maximum(theta, 1e-300), 0.0, 1.0)[: done[0] + 1 if len(done) else len(f)]


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The angle (radians) between directions ``u`` and ``v`` (``(N, 3)`` or ``(3,)``)."""
    return np.arccos(np.clip(np.sum(unit(u) * unit(v), axis=-1), -1.0, 1.0))


# -- fades ------------------------------------------------------------------------------------------------


def smootherstep(u: np.ndarray) -> np.ndarray:
    """``6u^5 - 15u^4 + 10u^3`` on [0, 1]: a ramp with zero first and second derivatives at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def _fade(values: np.ndarray, known: np.ndarray, frames: float) -> np.ndarray:
    """``values`` (``(F, ...)``, meaningful where ``known``) carried into the other frames with flat ramps.

    A gap of at most ``2 * frames`` goes from the value before it to the value after it; a longer
    one ramps each side to zero over ``frames`` frames. The ramps (:func:`smootherstep`) are flat
    at both ends, so where ``values`` is a correction the corrected point keeps its own velocity
    at a known run's ends.
    """
    n = len(known)
    shape = (n,) + (1,) * (values.ndim - 1)
    out = np.where(known.reshape(shape), values, 0.0)
    if not known.any() or known.all():
        return out
    t = np.arange(n)
    prev = np.maximum.accumulate(np.where(known, t, -1))
    nxt = np.minimum.accumulate(np.where(known, t, n)[::-1])[::-1]
    ip, inx = np.clip(prev, 0, n - 1), np.clip(nxt, 0, n - 1)
    span = (nxt - prev).astype(float)
    short = (prev >= 0) & (nxt < n) & (span <= 2 * frames + 1)
    length = max(float(frames), 1.0)

    def ramp(u: np.ndarray) -> np.ndarray:
        return smootherstep(u).reshape(shape)

    bridged = values[ip] + (values[inx] - values[ip]) * ramp((t - prev) / np.maximum(span, 1.0))
    from_prev = np.where((prev >= 0).reshape(shape), values[ip] * (1.0 - ramp((t - prev) / length)), 0.0)
    to_next = np.where((nxt < n).reshape(shape), values[inx] * (1.0 - ramp((nxt - t) / length)), 0.0)
    filled = np.where(short.reshape(shape), bridged, from_prev + to_next)
    return np.where(known.reshape(shape), values, filled)


def _cover(need: np.ndarray, frames: int) -> np.ndarray:
    """A smooth curve never below ``need`` ``(F,)``: a running maximum over ``frames``, then a Hann blur as wide."""
    from scipy.ndimage import maximum_filter1d

    if frames < 1 or not need.any():
        return need
    r = int(frames)
    widened = maximum_filter1d(need, size=2 * r + 1, mode="nearest")
    kernel = np.hanning(2 * r + 3)[1:-1]
    kernel /= kernel.sum()
    padded = np.pad(widened, r, mode="edge")
    return np.maximum(np.convolve(padded, kernel, mode="valid"), need)


def _lift(need: np.ndarray, known: np.ndarray, r: int) -> np.ndarray:
    """A smooth lift never below ``need`` ``(F,)`` and constant over each contact (so a plant stays put).

    Each contact gets the largest need within ``2 r`` frames of it, held ``2 r`` frames beyond it
    and then ramped away; needs farther out are covered by :func:`_cover` (which reaches ``2 r``).
    """
    if not need.any():
        return need
    n = len(need)
    plateau = np.zeros(n, bool)
    level = np.zeros(n)
    for a, b in runs(known):
        lo, hi = max(0, a - 2 * r), min(n, b + 2 * r)
        level[lo:hi] = np.maximum(level[lo:hi], need[lo:hi].max())
        plateau[lo:hi] = True
    for a, b in runs(plateau):  # overlapping contacts share one level
        level[a:b] = level[a:b].max()
    bridge = _fade(level, plateau, r)
    excess = np.where(plateau, 0.0, np.maximum(need - bridge, 0.0))
    return np.maximum(bridge, _cover(excess, r))
