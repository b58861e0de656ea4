"""``retarget``: a humanoid's motion on another humanoid's skeleton, its contacts kept.

The transfer (:mod:`.transfer`) puts every mapped limb along the source's and the hips on the
source's path scaled by the leg-length ratio; toes whose tips would reach deeper below their toe
joints than the source's are bent up (:func:`_toes_no_deeper`); the figure then goes up or down,
frame by frame during the source's contacts, so its feet's lowest joints and End Sites stand as
high above the target's ground as the source's above its own (:func:`_ground_rise`). Then, unless
``contacts=False``, the feet planted in the source (:func:`kinema.ik.detect_contacts` on the
source, its ankles and toes; contacts in which the source's own foot slides are left out) are
pinned for as long as the source's contacts last, the legs re-solved by analytic two-bone IK
(:mod:`.limbs`); with ``keep=("hands",)`` the wrists follow the source's wrist paths, turned and
scaled as the root's, by two-bone IK of the arms. Many clips onto one target: :class:`Retargeter`.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from collections.abc import Mapping, Sequence

import numpy as np

from ..body import SIDES, UpAxis
from ..body.ground import velocities
from ..errors import IKError, RetargetError
from ..ik import detect_contacts
from ..ik._geometry import between_quat
from ..ik.contacts import Contacts, runs
from ..kinematics import WorldPose, forward_kinematics
from ..motion import Motion
from ..rotations import matrix_from_quat
from ..skeleton import Skeleton
from .feet import foot_points, ground_height, lowest_points, target_contacts
from .limbs import fade, pin_foot, reach, within_reach
from .mapping import RetargetMap, map_joints, require_humanoid
from .quality import Retargeted
from .transfer import (
    Reference,
    RetargetPlan,
    local_rotations,
    mover,
    plan,
    reference,
    root_translations,
    world_rotations,
    world_to_local,
)

KEEP = ("hands",)
_UPRIGHT = 0.5  # cos 60 deg: a trunk stands when hips-to-head is within 60 deg of up


def _check_keep(keep: Sequence[str]) -> None:
    for k in keep:
        if k not in KEEP:
            raise RetargetError(f"keep {k!r}: expected one of {', '.join(KEEP)}")


def _as_map(map: RetargetMap | Mapping | None) -> RetargetMap | None:
    if map is None or isinstance(map, RetargetMap):
        return map
    return RetargetMap.from_table(map)


def check_standing(ref: Reference, roles, what: str) -> None:
    """A :class:`~kinema.errors.RetargetError` unless ``ref`` shows a trunk standing over legs that reach
    the ground: names alone do not make a biped (a quadruped rigged with biped names has them)."""
    up = ref.up.vector
    pos = ref.positions
    hips = pos[roles["hips"]]
    top = pos[roles.get("head", roles.get("neck", roles.get("chest", roles["hips"])))]
    trunk = top - hips
    length = float(np.linalg.norm(trunk))
    feet = np.array([pos[roles[f"{s}_foot"]] for s in SIDES])
    hands = np.array([pos[roles[f"{s}_hand"]] for s in SIDES])
    leg = float(np.mean([np.linalg.norm(pos[roles[f"{s}_thigh"]] - pos[roles[f"{s}_foot"]]) for s in SIDES]))
    standing = length > 0 and float(trunk @ up) >= _UPRIGHT * length
    over = float((hips - feet.mean(axis=0)) @ up) >= 0.5 * leg
    feet_low = float((feet @ up).max()) < float((hands @ up).min()) + 0.25 * leg
    if not (standing and over and feet_low):
        where = "its reference pose" + (f" (frame {ref.frame})" if ref.frame is not None else " (the rest pose)")
        shape = (
            "the trunk does not stand up"
            if not standing
            else "the hips are not over the feet"
            if not over
            else "the hands reach lower than the feet"
        )
        raise RetargetError(
            f"{what}: not a standing humanoid in {where} along {ref.up} ({shape}): "
            "an animal or a prop? If it is a humanoid, name a standing frame (--target-frame / --source-frame) "
            "or the up axis, or give the roles in a map file (--map)"
        )


def retarget(
    motion: Motion,
    target: Skeleton | Motion,
    map: RetargetMap | Mapping | None = None,
    contacts: bool = True,
    *,
    target_frame: int | None = None,
    source_frame: int | None = None,
    keep: Sequence[str] = (),
    up: str | None = None,
    target_up: str | None = None,
    metres_per_unit: float | None = None,
    target_metres_per_unit: float | None = None,
) -> Motion:
    """``motion`` on the ``target`` skeleton (see :mod:`kinema.retargeting`); :func:`retarget_motion` also
    returns what made it.

    ``target`` is a skeleton (its rest pose is the reference pose) or a motion (its frame
    ``target_frame``, by default the first, is the reference pose). ``map`` overrides roles on either
    side and pairs further joints (:class:`~kinema.retargeting.RetargetMap` or its table). ``contacts``
    keeps the source's planted feet planted; ``keep=("hands",)`` keeps the wrists' paths. ``up`` and
    ``metres_per_unit`` (and ``target_``) override the guesses. The result has the target's skeleton
    and the source's frame count and frame time.
    """
    return retarget_motion(
        motion,
        target,
        map,
        contacts,
        target_frame=target_frame,
        source_frame=source_frame,
        keep=keep,
        up=up,
        target_up=target_up,
        metres_per_unit=metres_per_unit,
        target_metres_per_unit=target_metres_per_unit,
    ).motion


def retarget_motion(
    motion: Motion,
    target: Skeleton | Motion,
    map: RetargetMap | Mapping | None = None,
    contacts: bool = True,
    *,
    target_frame: int | None = None,
    source_frame: int | None = None,
    keep: Sequence[str] = (),
    up: str | None = None,
    target_up: str | None = None,
    metres_per_unit: float | None = None,
    target_metres_per_unit: float | None = None,
) -> Retargeted:
    """:func:`retarget`, returning the :class:`Retargeted` (the motion, its plan and contacts, the notes)."""
    if motion.num_frames == 0:
        raise RetargetError("the source motion has no frames")
    the_plan = make_plan(
        motion,
        target,
        map,
        target_frame=target_frame,
        source_frame=source_frame,
        up=up,
        target_up=target_up,
        metres_per_unit=metres_per_unit,
        target_metres_per_unit=target_metres_per_unit,
    )
    return apply_plan(the_plan, motion, contacts=contacts, keep=keep)


def make_plan(
    motion: Motion,
    target: Skeleton | Motion,
    map: RetargetMap | Mapping | None = None,
    *,
    target_frame: int | None = None,
    source_frame: int | None = None,
    up: str | None = None,
    target_up: str | None = None,
    metres_per_unit: float | None = None,
    target_metres_per_unit: float | None = None,
) -> RetargetPlan:
    """The plan from ``motion``'s skeleton to ``target`` (reusable for every clip of one skeleton)."""
    user = _as_map(map)
    joint_map = map_joints(motion, target, user)
    require_humanoid(joint_map.source_roles, "source")
    require_humanoid(joint_map.target_roles, "target")
    if isinstance(target, Motion) and target.num_frames == 0:
        target = target.skeleton
    src_ref = choose_reference(motion, source_frame, joint_map.source_roles, "source", up, metres_per_unit, False)
    tgt_ref = choose_reference(
        target, target_frame, joint_map.target_roles, "target", target_up, target_metres_per_unit, True
    )
    t_ground = 0.0
    if isinstance(target, Motion) and target.num_frames > 1:
        joints, sites = foot_points(target.skeleton, joint_map.target_roles)
        low = lowest_points(target.world(), joints, sites, tgt_ref.up)
        t_ground = ground_height(low, tgt_ref.metres_per_unit)
    if mover(joint_map.target, joint_map.target_roles["hips"]) is None:
        raise RetargetError(
            "target: no joint from its root to its hips has position channels, so it cannot follow the source's path"
        )
    s_stand = _standing_rest(motion, joint_map.source_roles, src_ref)
    t_stand = _standing_rest(target, joint_map.target_roles, tgt_ref)
    return plan(joint_map, src_ref, tgt_ref, t_ground, s_stand, t_stand)


def _standing_rest(body: Skeleton | Motion, roles, ref: Reference) -> Reference:
    """The rest pose when it stands (rest poses stand with flat feet), else the reference pose."""
    if ref.frame is None:
        return ref
    rest = reference(body, None, up=ref.up, metres_per_unit=ref.metres_per_unit)
    try:
        check_standing(rest, roles, "")
    except RetargetError:
        return ref
    return rest


def choose_reference(
    body: Skeleton | Motion,
    frame: int | None,
    roles,
    what: str,
    up: str | None,
    metres_per_unit: float | None,
    first_frame_first: bool,
) -> Reference:
    """The reference pose of one side: ``frame`` when given (it must stand), else the first of the rest
    pose, the first frame and the middle frame (the first frame before the rest pose with
    ``first_frame_first``, as for a target motion) that shows a humanoid standing
    (:func:`check_standing`); the error of the first when none does."""
    if frame is not None:
        ref = reference(body, frame, up=up, metres_per_unit=metres_per_unit)
        check_standing(ref, roles, what)
        return ref
    frames = body.num_frames if isinstance(body, Motion) else 0
    candidates: list[int | None] = [None]
    if frames:
        candidates = [0, None] if first_frame_first else [None, 0]
        if frames > 2:
            candidates.append(frames // 2)
    first = reference(body, candidates[0], up=up, metres_per_unit=metres_per_unit)
    error = None
    for c in candidates:
        ref = first if c == candidates[0] else reference(body, c, up=first.up, metres_per_unit=first.metres_per_unit)
        try:
            check_standing(ref, roles, what)
            return ref
        except RetargetError as exc:
            error = error or exc
    assert error is not None
    raise error


BLEND = 0.2  # seconds a pin's shift takes to fade in and out around a contact
_STRETCH = 0.9995  # share of its length a leg may stretch to, to reach its pinned ankle
_SHORT = 0.001  # metres: a leg this far short of its pinned ankle does not reach it
_STRIKE = 0.1  # metres per second: an ankle coming down faster than this as its contact starts strikes


def apply_plan(
    the_plan: RetargetPlan, motion: Motion, *, contacts: bool = True, keep: Sequence[str] = ()
) -> Retargeted:
    """``motion`` (on the plan's source skeleton) on the plan's target skeleton."""
    jm = the_plan.joint_map
    if motion.skeleton != jm.source:
        raise RetargetError("the motion's skeleton is not the plan's source skeleton")
    if motion.num_frames == 0:
        raise RetargetError("the source motion has no frames")
    _check_keep(keep)
    s_ref, t_ref = the_plan.source_ref, the_plan.target_ref
    tgt = jm.target
    notes: list[str] = []
    pose = motion.world()
    s_joints, s_sites = foot_points(jm.source, jm.source_roles)
    s_ground = ground_height(lowest_points(pose, s_joints, s_sites, s_ref.up), s_ref.metres_per_unit)
    world = world_rotations(the_plan, pose)
    hips = the_plan.to_target(pose.positions[:, jm.source_roles["hips"]], s_ground)
    translations = root_translations(the_plan, world, hips)
    found = None
    try:
        found = detect_contacts(motion, up=s_ref.up, metres_per_unit=s_ref.metres_per_unit, pose=pose)
    except IKError as exc:
        notes.append(f"no contacts detected on the source: {exc}")
    held = None
    if found is not None:
        found = planted(found, pose, notes)
    world = _toes_no_deeper(the_plan, world, translations, pose)
    rise = _ground_rise(the_plan, target_pose(tgt, world, translations), pose, found, s_ground, motion.fps)
    mover_joint = mover(tgt, jm.target_roles["hips"])
    assert mover_joint is not None
    translations[:, mover_joint] += world_to_local(tgt, world, mover_joint, rise)
    if contacts and found is not None:
        world, translations, held = _pin_feet(the_plan, world, translations, found, motion.fps, notes)
    if "hands" in keep:
        world = _keep_hands(the_plan, world, translations, pose, s_ground, notes)
    reference_row = t_ref.posture.values[0]
    base = Motion(
        tgt,
        np.repeat(reference_row[None], motion.num_frames, axis=0),
        motion.frame_time,
        offset_rule=t_ref.posture.offset_rule,
    )
    result = base.with_local(local_rotations(tgt, world), translations, reference=reference_row)
    kept = bool(contacts and found is not None)
    return Retargeted(result, motion, the_plan, found, kept, s_ground, tuple(notes), held if kept else None)


def target_pose(skeleton: Skeleton, world: np.ndarray, translations: np.ndarray) -> WorldPose:
    """The target's world pose (joints and End Sites) from its world rotations and local translations,
    by the core's forward kinematics."""
    return forward_kinematics(
        skeleton.parents,
        local_rotations(skeleton, world),
        translations,
        end_parents=skeleton.end_parents,
        end_offsets=skeleton.end_offsets,
    )


def _ground_rise(
    the_plan: RetargetPlan,
    result: WorldPose,
    source_pose: WorldPose,
    found: Contacts | None,
    source_ground: float,
    fps: float,
) -> np.ndarray:
    """The figure's move along the target's up, per frame ``(F, 3)``: during the source's contacts, what
    puts the feet's lowest point (ankles, toes and their End Sites) as high above the target's ground as
    the source's is above its own; between contacts the median of those moves, reached over ``BLEND``
    seconds. Without contacts, the one move that matches the lowest twentieth of the frames.

    The points are the files' own, no heel modelled below a rig's ankle: a source whose joints stand
    above its floor in every step (the HYU course's walk: its toes' End Site 3.3 to 4.4 cm up, the
    foot level where its rest pose slopes it 27 degrees down) has the target's joints stand as high.
    With a heel as far below each ankle as it stands above its toes at rest, the heels matched (within
    0.3 cm), but the joints of a target whose ankle stands higher for its foot stood 2.5 to 3.4 cm above
    the source's (onto Mixamo, Noitom, LaFAN1), and a foot lifted near the floor (CMU 05_02's dancer on
    one tiptoe) set the height by its heel, the planted toe 2.3 cm off the floor."""
    jm = the_plan.joint_map
    s_ref, t_ref = the_plan.source_ref, the_plan.target_ref
    s_joints, s_sites = foot_points(jm.source, jm.source_roles)
    t_joints, t_sites = foot_points(jm.target, jm.target_roles)
    hs = lowest_points(source_pose, s_joints, s_sites, s_ref.up) - source_ground
    ht = lowest_points(result, t_joints, t_sites, t_ref.up) - the_plan.target_ground
    hs, ht = hs * s_ref.metres_per_unit, ht * t_ref.metres_per_unit
    off = (hs - ht) / t_ref.metres_per_unit  # target units
    down = found.contact.any(axis=1) if found is not None and found.contact.size else np.zeros(len(hs), bool)
    if not down.any():
        return np.broadcast_to(
            float(np.median(off[hs <= np.percentile(hs, 5)])) * t_ref.up.vector, result.positions[:, 0].shape
        )
    base = float(np.median(off[down]))
    rise = base + fade((off - base)[:, None], down, BLEND * fps)[:, 0]
    return rise[:, None] * t_ref.up.vector


def _chain(the_plan: RetargetPlan, side: str, roles: tuple[str, str, str]) -> tuple[int, int, int] | None:
    """The target's joints of three roles on one side, when it has them all, each below the one before."""
    r = the_plan.joint_map.target_roles
    joints = [r.get(f"{side}_{x}") for x in roles]
    if None in joints:
        return None
    h, k, a = (int(j) for j in joints)  # type: ignore[arg-type]
    tgt = the_plan.joint_map.target
    if h not in tgt.ancestors(k) or k not in tgt.ancestors(a):
        return None
    return h, k, a


_SLIDING = 0.04  # metres: a source contact whose joint strays farther from its middle is a slide, not a plant


def planted(found: Contacts, source_pose: WorldPose, notes: list[str]) -> Contacts:
    """The source's contacts less those in which the foot slides (strays more than ``_SLIDING`` from where
    it is in the middle of the contact, in the source): those are not planted, and pinning them would
    bend the result's legs away from the source's."""
    contact = found.contact.copy()
    dropped = 0
    for k, j in enumerate(found.indices):
        for a, b in runs(contact[:, k]):
            path = source_pose.positions[a:b, j]
            spread = np.linalg.norm(path - np.median(path, axis=0), axis=-1).max() * found.metres_per_unit
            if spread > _SLIDING:
                contact[a:b, k] = False
                dropped += 1
    if dropped:
        notes.append(f"{dropped} of the source's contacts slide more than {_SLIDING * 100:g} cm: not pinned")
    return dataclasses.replace(found, contact=contact)


def _pin_feet(
    the_plan: RetargetPlan, world: np.ndarray, translations: np.ndarray, found: Contacts, fps: float, notes: list[str]
) -> tuple[np.ndarray, np.ndarray, Contacts]:
    """World rotations and local translations with the legs re-solved so each planted foot is pinned
    (:mod:`.limbs`) for as long as the source's contact lasts, a pinned ankle out of reach raised, or the
    hips lowered where no foot rolls on its toe (:func:`_standing_drop`; not further: on a straight leg
    a centimetre bends the knee by ten degrees, away from the source's); and the frames each target foot
    joint was pinned. The heel is held while it rises within its contact
    (it is on the ground by the detector's measure) until the leg, stretched behind, no longer reaches it:
    from there to the contact's end the foot rolls on its planted toe. A foot with no toe joint has its
    toes' End Site pinned as a toe (a dancer pivoting on a planted foot would turn it about the ankle)."""
    jm = the_plan.joint_map
    tgt = jm.target
    up = the_plan.target_ref.up.vector
    mpu = the_plan.target_ref.metres_per_unit
    pose = target_pose(tgt, world, translations)
    positions = pose.positions
    contacts = target_contacts(jm, the_plan.target_ref.up, mpu, positions, found)
    legs = []
    standing: list[np.ndarray] = []
    rolling: list[np.ndarray] = []
    held = np.zeros_like(contacts.contact)
    none = np.zeros(len(world), bool)
    for i, side in enumerate(SIDES):
        chain = _chain(the_plan, side, ("thigh", "shin", "foot"))
        if chain is None:
            continue
        h, k, ankle = chain
        toe = jm.target_roles.get(f"{side}_toe")
        name = tgt.names[ankle]
        on_ankle = contacts.of(name) if name in contacts.joints else none
        on_toe, toe_path = none, None
        if toe is not None and tgt.names[toe] in contacts.joints:
            on_toe, toe_path = contacts.of(tgt.names[toe]), positions[:, toe]
            held[:, contacts.joints.index(tgt.names[toe])] = on_toe
        elif toe is None and (site := _toe_site(tgt, ankle)) is not None:
            s_toe = jm.source_roles.feet[i][1] if i < len(jm.source_roles.feet) else None
            if s_toe is not None and jm.source.names[s_toe] in found.joints:
                on_toe, toe_path = found.of(jm.source.names[s_toe]), pose.end_positions[:, site]
        length = _STRETCH * (
            np.linalg.norm(positions[:, k] - positions[:, h], axis=-1)
            + np.linalg.norm(positions[:, ankle] - positions[:, k], axis=-1)
        )
        strikes = -(velocities(positions[:, ankle], fps, central=True) @ up) * mpu > _STRIKE
        leg = (positions[:, h], length, up, mpu, strikes)
        shift, turn = pin_foot(positions[:, ankle], toe_path, on_ankle, on_toe, BLEND * fps, leg)
        if toe_path is not None:  # the heel lifts where the leg, stretched behind, no longer reaches it
            goal = positions[:, ankle] + shift
            short = (within_reach(goal, positions[:, h], length, up) - goal) @ up * mpu > _SHORT
            lets_go = _trailing(on_ankle, on_toe & short)
            if lets_go.any():
                on_ankle = on_ankle & ~lets_go
                shift, turn = pin_foot(positions[:, ankle], toe_path, on_ankle, on_toe, BLEND * fps, leg)
        if name in contacts.joints:
            held[:, contacts.joints.index(name)] = on_ankle
        moved = (np.linalg.norm(shift, axis=-1) > 0) | (np.linalg.norm(turn, axis=-1) > 0)
        legs.append((chain, positions[:, ankle] + shift, moved, turn, length))
        standing.append(on_ankle)
        rolling.append(on_toe & ~on_ankle)
    if legs:
        drop = _standing_drop(legs, standing, rolling, positions, up, _PIN_RISE / mpu, _DROP / mpu, BLEND * fps)
        if drop.any():
            mover_joint = mover(tgt, jm.target_roles["hips"])
            assert mover_joint is not None
            translations = translations.copy()
            translations[:, mover_joint] -= world_to_local(tgt, world, mover_joint, drop[:, None] * up)
            positions = positions.copy()
            positions[:, tgt.subtree(mover_joint)] -= drop[:, None, None] * up
    missed = np.zeros(len(world), bool)
    for chain, goal, moved, turn, length in legs:
        goal = within_reach(goal, positions[:, chain[0]], length, up)
        world, miss = reach(tgt, world, positions, chain, goal, moved, turn)
        missed |= miss * mpu > 0.005
    if missed.any():
        notes.append(f"{int(missed.sum())} frames where a leg fell more than 5 mm short of its pinned foot")
    return world, translations, dataclasses.replace(contacts, contact=held)


_PIN_RISE = 0.005  # metres a pinned ankle out of reach rises before the hips go down (no foot rolling)
_DROP = 0.02  # metres the hips may go down for a leg standing on its pinned ankle to reach it


def _standing_drop(
    legs: list,
    standing: list[np.ndarray],
    rolling: list[np.ndarray],
    positions: np.ndarray,
    up: np.ndarray,
    allowed: float,
    most: float,
    blend: float,
) -> np.ndarray:
    """How far the hips go down per frame ``(F,)`` (file units) where a leg stands on its pinned ankle
    (``standing``, per leg) and no foot rolls on its pinned toe alone (``rolling``): as far as the leg
    farthest from its pin needs to reach it, less ``allowed`` (the pin rises that much), by at most
    ``most``; faded in and out over ``blend`` frames. A source foot that rises within its contact (a
    dancer shifting her weight: Perfume's right ankle, 1.9 cm in 7 s) lifts the source's hips with it,
    and the target's leg would not reach its held foot: its pin raised with the hips, the foot drifted
    up 2.2 cm (onto iPi's rig). Going down bends a knee held on its other foot away from the source's:
    the pin rising half a centimetre first keeps that small. A foot rolling on its toe is left to lift
    its heel (:func:`_pin_feet`)."""
    both = np.logical_or.reduce(standing) & ~np.logical_or.reduce(rolling)
    need = np.zeros(len(both))
    if not both.any():
        return need
    for chain, goal, _, _, length in legs:
        d = goal - positions[:, chain[0]]
        v = d @ up
        h2 = np.sum(d * d, axis=-1) - v * v
        room = np.sqrt(np.maximum(length**2 - h2, 0.0))
        need = np.maximum(need, np.where(h2 < length**2, -v - room, 0.0))
    need = np.clip(np.where(both, need - allowed, 0.0), 0.0, most)
    return fade(need[:, None], both, blend)[:, 0]


def _trailing(mask: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """The frames ``hit`` at the end of each run of ``mask`` ``(F,)``: from where ``hit`` holds to the run's end."""
    out = np.zeros_like(mask)
    for a, b in runs(mask):
        miss = np.flatnonzero(~hit[a:b])
        out[a + (int(miss[-1]) + 1 if len(miss) else 0) : b] = True
    return out


def _toe_site(skeleton: Skeleton, ankle: int) -> int | None:
    """The End Site at the toes of a foot with no joint below its ankle (the farthest from it), or None."""
    if any(int(p) == ankle for p in skeleton.parents):
        return None
    sites = [k for k, p in enumerate(skeleton.end_parents) if int(p) == ankle]
    return max(sites, key=lambda k: float(np.linalg.norm(skeleton.end_offsets[k]))) if sites else None


def _toe_tips(skeleton: Skeleton, toe: int, pose: WorldPose, up: np.ndarray) -> np.ndarray:
    """From the toe joint to the lowest point of the toes below it (joints and End Sites), per frame ``(F, 3)``
    (zeros when nothing is below it)."""
    below = [int(j) for j in skeleton.subtree(toe) if j != toe]
    sites = [k for k, p in enumerate(skeleton.end_parents) if int(p) in below or int(p) == toe]
    pts = ([pose.positions[:, below]] if below else []) + ([pose.end_positions[:, sites]] if sites else [])
    if not pts:
        return np.zeros_like(pose.positions[:, toe])
    v = np.concatenate(pts, axis=1) - pose.positions[:, toe, None]
    return v[np.arange(len(v)), np.argmin(v @ up, axis=1)]


def _toes_no_deeper(
    the_plan: RetargetPlan, world: np.ndarray, translations: np.ndarray, source_pose: WorldPose
) -> np.ndarray:
    """World rotations with each target toe bent up (about its toe joint, its heading kept) where its tip
    reaches farther below its toe joint than the source's does below its own (metres). A target whose toe
    bone is longer than the source's (a Mixamo rig's on a GAMES-105 walk) would dig it into the ground at
    each toe-off, and the figure, lifted so its lowest point stays as high as the source's, would drag
    its other, planted foot up with it."""
    jm = the_plan.joint_map
    tgt = jm.target
    pose = target_pose(tgt, world, translations)
    s_up, t_up = the_plan.source_ref.up.vector, the_plan.target_ref.up.vector
    scale = the_plan.source_ref.metres_per_unit / the_plan.target_ref.metres_per_unit
    out = world
    for (_, s_toe), (_, t_toe) in zip(jm.source_roles.feet, jm.target_roles.feet):
        if s_toe is None or t_toe is None:
            continue
        want = np.maximum(-(_toe_tips(jm.source, s_toe, source_pose, s_up) @ s_up) * scale, 0.0)  # target units
        tip = _toe_tips(tgt, t_toe, pose, t_up)
        drop = -(tip @ t_up)
        flat = tip + drop[:, None] * t_up
        wide = np.linalg.norm(flat, axis=-1)
        f = np.flatnonzero((drop > want) & (wide > 1e-9 * np.linalg.norm(tip, axis=-1)))
        if not len(f):
            continue
        length = np.linalg.norm(tip[f], axis=-1)
        down = np.minimum(want[f], length)
        bent = flat[f] / wide[f, None] * np.sqrt(length**2 - down**2)[:, None] - down[:, None] * t_up
        turn = matrix_from_quat(between_quat(tip[f], bent))
        out = out.copy() if out is world else out
        for j in tgt.subtree(t_toe):
            out[f, j] = turn @ out[f, j]
    return out


def _keep_hands(
    the_plan: RetargetPlan,
    world: np.ndarray,
    translations: np.ndarray,
    source_pose: WorldPose,
    source_ground: float,
    notes: list[str],
) -> np.ndarray:
    """The wrists on the source's wrist paths, turned and scaled as the root's (two-bone IK of the arms).

    Where the path is beyond the reach of the target's arm (a target whose arms or trunk are shorter
    for its legs), the wrist goes toward it as far as the arm reaches stretched as the source's: the
    elbow bends as the source's, where pulling the arm straight at the path turned its
    bones up to 26 degrees off the source's (CMU 12_01 onto Mixamo Joe)."""
    jm = the_plan.joint_map
    tgt = jm.target
    positions = target_pose(tgt, world, translations).positions
    s_pos = source_pose.positions
    for side in SIDES:
        chain = _chain(the_plan, side, ("upper_arm", "forearm", "hand"))
        s_chain = [jm.source_roles.get(f"{side}_{r}") for r in ("upper_arm", "forearm", "hand")]
        if chain is None or None in s_chain:
            notes.append(f"{side} hand's path not kept: no upper arm, forearm and hand on both skeletons")
            continue
        sh, el, wr = s_chain
        stretch = np.linalg.norm(s_pos[:, wr] - s_pos[:, sh], axis=-1) / (
            np.linalg.norm(s_pos[:, el] - s_pos[:, sh], axis=-1) + np.linalg.norm(s_pos[:, wr] - s_pos[:, el], axis=-1)
        )
        h, k, a = chain
        arm = np.linalg.norm(positions[:, k] - positions[:, h], axis=-1) + np.linalg.norm(
            positions[:, a] - positions[:, k], axis=-1
        )
        goal = the_plan.to_target(s_pos[:, wr], source_ground)
        away = goal - positions[:, h]
        far = np.linalg.norm(away, axis=-1)
        # beyond reach, the wrist backs off from the straight arm to the source's stretch as the path goes
        # farther (continuous where the path crosses the arm's length); within reach it is on the path
        short = far > arm
        limit = np.where(short, np.maximum(stretch * arm, 2 * arm - far), far)
        goal = positions[:, h] + away * (limit / np.maximum(far, 1e-300))[:, None]
        if short.any():
            notes.append(
                f"{side} hand: {int(short.sum())} frames where the path was beyond the arm's reach: "
                "the wrist goes toward it, the arm stretched as the source's"
            )
        world, miss = reach(tgt, world, positions, chain, goal, np.ones(len(world), bool))
        far = miss * the_plan.target_ref.metres_per_unit > 0.01
        if far.any():
            notes.append(f"{side} hand: {int(far.sum())} frames where the arm fell more than 1 cm short of the path")
    return world


class Retargeter:
    """Many clips onto one target: one plan per source skeleton (with its up axis and unit), made once.

    A plan is kept when it rests on the source skeleton's rest pose; a plan whose reference pose had to
    be a frame of the clip (a rest pose that does not stand) is that clip's alone, so what a clip becomes
    never depends on the clips retargeted before it. At most ``max_plans`` are kept (the least recently
    used go first). Safe to call from several threads (a lock guards the plans; the work is outside it).
    ``map``, ``contacts``, ``target_frame`` and ``keep`` are :func:`retarget`'s.
    """

    def __init__(
        self,
        target: Skeleton | Motion,
        map: RetargetMap | Mapping | None = None,
        *,
        contacts: bool = True,
        target_frame: int | None = None,
        keep: Sequence[str] = (),
        max_plans: int = 64,
    ) -> None:
        self.target = target
        self.map = _as_map(map)
        self.contacts = contacts
        self.target_frame = target_frame
        self.keep = tuple(keep)
        self.max_plans = max_plans
        self._plans: OrderedDict[tuple, RetargetPlan] = OrderedDict()
        self._lock = threading.Lock()

    def plan(self, motion: Motion, up: str | None = None, metres_per_unit: float | None = None) -> RetargetPlan:
        """The plan from ``motion``'s skeleton onto the target (made, or found among those kept)."""
        key = (motion.skeleton, None if up is None else UpAxis.parse(up).name, metres_per_unit)
        with self._lock:
            found = self._plans.get(key)
            if found is not None:
                self._plans.move_to_end(key)
                return found
        made = make_plan(
            motion, self.target, self.map, target_frame=self.target_frame, up=up, metres_per_unit=metres_per_unit
        )
        if made.source_ref.frame is None:  # the rest pose: the skeleton's, whichever clip it came with
            with self._lock:
                self._plans[key] = made
                while len(self._plans) > self.max_plans:
                    self._plans.popitem(last=False)
        return made

    def __call__(self, motion: Motion, up: str | None = None, metres_per_unit: float | None = None) -> Retargeted:
        """``motion`` on the target's skeleton, with its plan and report (:class:`Retargeted`)."""
        if motion.num_frames == 0:
            raise RetargetError("the source motion has no frames")
        return apply_plan(self.plan(motion, up, metres_per_unit), motion, contacts=self.contacts, keep=self.keep)
