"""Foot locking and the ground fix.

**Foot locking** (:func:`foot_lock`), after Kovar, Schreiner and Gleicher, "Footskate cleanup
for motion capture editing" (SCA 2002): during each contact the ankle is held at one plant
position (its mean over the contact; while only the toe is down, the foot is moved so the
toe stays where it was when the heel lifted or will be when it lands), the legs are solved
with analytic two-bone IK (:mod:`kinema.ik.twobone`), the root is lowered where a leg cannot
reach without stretching past 98.5% of its length (smoothly, never less than needed), and the
change is blended in and out around each contact with a cubic ramp that leaves and reaches each
plant at its velocity (or across a short gap from one contact's change to the next one's), so
no new jump appears. The feet's joints (ankles, toes; not the End Sites at the toe tips,
which follow toe joints that mocap rarely measures) are kept above the ground plane. Only the legs' rotations
and the root's position change; every joint above the hips keeps its channels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..editing.root import body_joint
from ..errors import IKError
from ..figure import UpAxis, guess_units, up_axis
from ..kinematics import WorldPose
from ..motion import Motion
from ..rotations import matrix_from_quat
from ._chains import JointRef, encode_rotations, position_columns, require_rotations
from ._geometry import apply, between_quat, transpose, unit
from .contacts import Contacts, detect_contacts, find_feet, runs
from .metrics import contact_drift
from .twobone import solve_two_bone

# share of its length a re-solved leg may stretch to. The knee's angle goes as the square root of the leg's
# missing length, so near straight any wobble of the hip-ankle distance is amplified (x3.5 at 99%, x14 at
# 99.94%, where Xia's strutting stance legs are): no exemption for legs the original holds straighter
_EXTENSION = 0.985
_HEEL_RISE = 0.1  # seconds at least over which the flat foot's turn fades once the heel lifts


def smootherstep(u: np.ndarray) -> np.ndarray:
    """``6u^5 - 15u^4 + 10u^3`` on [0, 1]: a ramp with zero first and second derivatives at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def blend_out(values: np.ndarray, known: np.ndarray, frames: float) -> np.ndarray:
    """``values`` (``(F, ...)``, meaningful where ``known``) carried smoothly into the other frames.

    Each gap is a cubic Hermite curve that leaves the last known value with its slope (so a
    planted foot starts to move from rest) and arrives at the next known value with that
    one's slope; a gap longer than ``2 * frames`` ramps each side to zero (slope zero) over
    ``frames`` frames instead.
    """
    n = len(known)
    out = np.where(known.reshape((n,) + (1,) * (values.ndim - 1)), values, 0.0)
    if not known.any() or known.all():
        return out
    shape = (n,) + (1,) * (values.ndim - 1)
    slope = np.zeros_like(values)
    for a, b in runs(known):  # one-sided slopes at each known run's ends (per frame)
        if b - a >= 2:
            slope[a] = values[a + 1] - values[a]
            slope[b - 1] = values[b - 1] - values[b - 2]
    t = np.arange(n)
    prev = np.maximum.accumulate(np.where(known, t, -1))
    nxt = np.minimum.accumulate(np.where(known, t, n)[::-1])[::-1]
    gap = ~known
    has_p, has_n = prev >= 0, nxt < n
    ip, inx = np.clip(prev, 0, n - 1), np.clip(nxt, 0, n - 1)
    span = (nxt - prev).astype(float)
    short = gap & has_p & has_n & (span <= 2 * frames + 1)
    length = max(float(frames), 1.0)

    def hermite(p0, m0, p1, m1, u, dt):
        u = u.reshape(shape)
        u2, u3 = u * u, u * u * u
        return (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * dt * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * dt * m1

    dt = np.where(short, span, length).reshape(shape)
    bridged = hermite(
        values[ip], slope[ip], values[inx], slope[inx], np.where(short, (t - prev) / np.maximum(span, 1), 0.0), dt
    )
    zero = np.zeros_like(values)
    u_p = np.clip((t - prev) / length, 0.0, 1.0)
    u_n = np.clip((nxt - t) / length, 0.0, 1.0)
    from_prev = np.where((has_p & (u_p < 1)).reshape(shape), hermite(values[ip], slope[ip], zero, zero, u_p, dt), 0.0)
    to_next = np.where((has_n & (u_n < 1)).reshape(shape), hermite(values[inx], -slope[inx], zero, zero, u_n, dt), 0.0)
    filled = np.where(short.reshape(shape), bridged, from_prev + to_next)
    return np.where(gap.reshape(shape), filled, out)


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


def _ground_level(motion: Motion, pose: WorldPose, pairs: list, axis: UpAxis, mpu: float) -> float:
    """Height 0 when the feet's lowest level (1st percentile) is within 10 cm of it, else that level."""
    joints = [j for a, t in pairs for j in (a, t) if j is not None]
    pts = pose.positions[:, joints] @ axis.vector
    level = float(np.percentile(pts.min(axis=1), 1))
    return 0.0 if abs(level * mpu) < 0.1 else level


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
    bridge = blend_out(level, plateau, r)
    excess = np.where(plateau, 0.0, np.maximum(need - bridge, 0.0))
    return np.maximum(bridge, _cover(excess, r))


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

    def report(self) -> dict:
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
    skel = motion.skeleton
    if motion.num_frames == 0:
        raise IKError("foot locking needs a motion with frames")
    pairs = find_feet(skel, feet)
    axis = up_axis(motion, up)
    u = axis.vector
    pose = motion.world()
    if contacts is None:
        contacts = detect_contacts(
            motion,
            [j for a, t in pairs for j in (a, t) if j is not None],
            height=height,
            speed=speed,
            window=window,
            up=axis,
            metres_per_unit=metres_per_unit,
            pose=pose,
        )
    n = motion.num_frames
    ramp = blend * motion.fps
    if isinstance(ground, str):
        if ground != "auto":
            raise IKError(f"ground must be a height, 'auto' or None, got {ground!r}")
        ground = _ground_level(motion, pose, pairs, axis, contacts.metres_per_unit)
    legs = []
    for a, _ in pairs:
        k = int(skel.parents[a])
        h = int(skel.parents[k]) if k >= 0 else -1
        if h < 0:
            raise IKError(f"foot {skel.names[a]!r} needs a knee and a hip above it")
        require_rotations(skel, [h, k, a], "foot locking")
        legs.append((h, k, a))
    P, R = pose.positions, pose.rotations
    shifts = np.zeros((n, len(pairs), 3))
    lifted = np.zeros((n, len(pairs)))
    turns = np.zeros((n, len(pairs), 3, 3))
    held = np.zeros((n, len(pairs)), bool)  # frames each foot is held
    for i, (a, toe) in enumerate(pairs):
        disp, known, turn = _plant(P, a, toe, contacts, skel, ramp, motion.fps)
        turns[:, i] = matrix_from_quat(turn)
        d = blend_out(disp, known, ramp)
        held[:, i] = known
        if ground is not None:  # the foot's joints (ankle, toe) stay above the ground
            pts = [np.zeros((n, 3))] + ([P[:, toe] - P[:, a]] if toe is not None else [])
            feet_pts = [P[:, a] + d + apply(turns[:, i], p) for p in pts]
            need = np.maximum(0.0, ground - np.min(np.stack([p @ u for p in feet_pts], axis=1), axis=1))
            lift = _lift(need, known, int(round(ramp)))
            d = d + lift[:, None] * u
            lifted[:, i] = lift
        shifts[:, i] = d
    # lower the root where a leg cannot reach its target, smoothly and never less than needed
    drop = np.zeros(n)
    for i, (h, k, a) in enumerate(legs):
        # a planted leg may stretch to 98.5% of its length: a knee solved nearer to straight swings fast for
        # a small move of the foot ("knee popping"), even where the original leg is straighter (Xia's stance
        # legs at 99.94%, swing legs overextending through straight). Where lowering the root does not help
        # (a leg reaching out more than 60 degrees from down, a kick: going down x shortens it by less than
        # x/2) and on a leg only the ground's lift moves (up: shorter, so the ground fix alone never lowers
        # the root), the leg may keep the original's extension
        full = np.linalg.norm(P[:, k] - P[:, h], axis=-1) + np.linalg.norm(P[:, a] - P[:, k], axis=-1)
        v = P[:, a] + shifts[:, i] - P[:, h]
        down = -(v @ u) / np.maximum(np.linalg.norm(v, axis=-1), 1e-300)
        strict = (held[:, i] | (down >= 0.5)) & held[:, i].any()
        own = np.minimum(np.linalg.norm(P[:, a] - P[:, h], axis=-1), full * (1 - 1e-6))
        reach = np.where(strict, _EXTENSION * full, np.maximum(own, _EXTENSION * full))
        vu = v @ u
        disc = vu**2 - (np.sum(v * v, -1) - reach**2)
        need = np.where(np.sum(v * v, -1) > reach**2, np.where(disc >= 0, -vu - np.sqrt(np.maximum(disc, 0)), -vu), 0.0)
        drop = np.maximum(drop, np.where(need > 1e-9 * full, need, 0.0))  # rounding of a straight leg is no need
    body = body_joint(motion)
    axes_b, cols_b = position_columns(skel, body)
    if drop.any() and len(cols_b) < 3:
        drop[:] = 0.0  # a root without position channels cannot go down
    drop = _cover(drop, int(round(ramp)))
    values = motion.values.copy()
    if drop.any():
        parent = int(skel.parents[body])
        shift = -drop[:, None] * u  # world
        local = shift if parent < 0 else np.einsum("fji,fj->fi", R[:, parent], shift)
        values[:, cols_b] += local[:, axes_b]
    changed = np.zeros(n, bool)
    unreached = np.zeros((n, len(pairs)), bool)
    down = -drop[:, None] * u
    for i, (h, k, a) in enumerate(legs):
        move = np.any(shifts[:, i] != 0, axis=-1) | (drop > 0) | np.any(turns[:, i] != np.eye(3), axis=(-1, -2))
        if not move.any():
            continue
        target = P[:, a] + shifts[:, i]
        rh, rk, end = solve_two_bone(P[:, h] + down, P[:, k] + down, P[:, a] + down, target, R[:, h], R[:, k])
        unreached[:, i] = move & (
            np.linalg.norm(end - target, axis=-1) > 1e-6 * np.linalg.norm(P[:, k] - P[:, h], axis=-1)
        )
        rp = R[:, int(skel.parents[h])] if skel.parents[h] >= 0 else np.broadcast_to(np.eye(3), (n, 3, 3))
        local = np.stack([transpose(rp) @ rh, transpose(rh) @ rk, transpose(rk) @ turns[:, i] @ R[:, a]], axis=1)
        cols, enc = encode_rotations(motion, [h, k, a], local)
        values[np.flatnonzero(move)[:, None], cols] = enc[move]
        changed |= move
    out = motion.replace(values=values)
    return FootLock(
        out,
        motion,
        contacts,
        tuple((skel.names[a], None if t is None else skel.names[t]) for a, t in pairs),
        drop,
        lifted,
        unreached,
        0.0 if ground is None else float(ground),
    )


def _plant(
    P: np.ndarray, ankle: int, toe: int | None, contacts: Contacts, skel, ramp: float, frames_per_second: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How the foot is planted: the ankle's displacement ``(F, 3)`` (defined where the second array is
    True) and a world turn of the foot ``(F, 4)`` (quaternions, already blended out).

    While only the heel (ankle) is down, the ankle is held at its plant (its mean position over
    the contact). Once the toe is down too it is held where it landed, and the foot turns (the
    smallest turn) so both stay. While only the toe is down the foot rolls on it: the toe stays
    and the turn left over from the flat phase fades out (over the rest of the contact, at least
    ``_HEEL_RISE``), so the foot ends the contact with its own orientation.
    """
    from ..rotations import quat_mul, quat_normalize, quat_rotate, slerp

    n = len(P)
    name_a = skel.names[ankle]
    on_a = contacts.of(name_a) if name_a in contacts.joints else np.zeros(n, bool)
    on_t = np.zeros(n, bool)
    if toe is not None and skel.names[toe] in contacts.joints:
        on_t = contacts.of(skel.names[toe])
    A = P[:, ankle]
    foot = P[:, toe] - A if toe is not None else np.zeros((n, 3))
    disp = np.zeros((n, 3))
    turn = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    known = on_a | on_t
    # a planted foot passes the jitter of its orientation up the leg (a toe held still makes the ankle
    # shake instead), amplified at the knee: while planted the foot's direction is smoothed over about
    # 1/60 s, blended in and out like every other change
    steady = None
    if toe is not None and known.any():
        from scipy.ndimage import gaussian_filter1d

        smooth = gaussian_filter1d(foot, sigma=max(frames_per_second / 60.0, 0.5), axis=0, mode="nearest")
        weight = blend_out(np.ones(n), known, ramp)[:, None]
        used = unit((1 - weight) * unit(foot) + weight * unit(smooth)) * np.linalg.norm(foot, axis=-1, keepdims=True)
        steady = between_quat(foot, used)
        foot = used
    ident = np.array([1.0, 0.0, 0.0, 0.0])

    def hold(frames: np.ndarray, along: np.ndarray) -> np.ndarray:
        """The turns that keep the foot pointing ``along`` (the heel and the toe where they were planted)."""
        return between_quat(foot[frames], np.broadcast_to(along, (len(frames), 3)))

    def fade(along: np.ndarray, frames: np.ndarray, begin: int, length: float) -> np.ndarray:
        # from the turn that would go on holding the foot flat (so the heel leaves the ground from rest)
        # to none, the foot's own orientation
        s = smootherstep((frames - begin + 1) / max(length, 1.0))
        return slerp(hold(frames, along), np.broadcast_to(ident, (len(frames), 4)), s)

    state = on_a.astype(int) + 2 * on_t.astype(int)  # 1 heel, 2 toe, 3 both
    contact_runs = runs(known)
    starts = [float(r[0]) for r in contact_runs[1:]] + [np.inf]  # the last turn may fade past the clip's end
    for (start, stop), next_start in zip(contact_runs, starts):
        heel_runs = runs(on_a[start:stop])
        first = heel_runs[0] if heel_runs else None
        ankle_plant = A[start + first[0] : start + first[1]].mean(axis=0) if first else None
        rolled = False  # the toe has rolled the foot since the ankle was planted
        toe_plant = None
        along, begin, length = None, 0, 1.0  # the flat foot's direction, fading out since frame `begin`
        cuts = np.flatnonzero(np.diff(state[start:stop])) + 1
        bounds = np.concatenate([[0], cuts, [stop - start]]) + start
        for a, b in zip(bounds[:-1], bounds[1:]):
            f = np.arange(a, b)
            kind = state[a]
            if kind & 1 and rolled:  # the heel comes down again where rolling on the toe put it
                ankle_plant = A[a - 1] + disp[a - 1]
                rolled = False
            if kind & 2 and (a == start or not state[a - 1] & 2):
                toe_plant = None  # the toe comes down (again): it is planted where it lands
            if kind == 3:  # both down: hold the ankle, turn the foot to keep the toe
                if toe_plant is None:
                    toe_plant = ankle_plant + (quat_rotate(turn[a - 1], foot[a]) if along is not None else foot[a])
                disp[f] = ankle_plant - A[f]
                along = toe_plant - ankle_plant
                turn[f] = hold(f, along)
                # the turn fades once the heel or the toe lifts: over the rest of the contact, so the foot
                # has its own orientation again when it leaves the ground (a heel held flat through a short
                # toe-off pulls the ankle back and stretches the leg past straight), but over no less than
                # _HEEL_RISE (the heel starts from rest) and no more than the blend time
                rise = max(stop - b, _HEEL_RISE * frames_per_second)
                begin, length = b, min(ramp, next_start - b, rise)
                continue
            if along is not None:
                turn[f] = fade(along, f, begin, length)
            if kind == 1:  # heel only
                disp[f] = ankle_plant - A[f]
            else:  # toe only: roll on the toe
                if toe_plant is None and a > start:  # lands after the heel: where the held foot puts it
                    toe_plant = A[a - 1] + disp[a - 1] + quat_rotate(turn[a - 1], foot[a - 1])
                elif toe_plant is None:  # lands first: its mean position over this stretch
                    toe_plant = (A[f] + foot[f]).mean(axis=0)
                disp[f] = toe_plant - quat_rotate(turn[f], foot[f]) - A[f]
                rolled = True
        if along is not None and stop < begin + length:  # the fade goes on after the foot lifts
            f = np.arange(stop, int(min(np.ceil(begin + length), next_start, n)))
            turn[f] = fade(along, f, begin, length)
    if steady is not None:
        turn = quat_normalize(quat_mul(turn, steady))
    return disp, known, turn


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
