"""How well a retargeted motion follows its source: the figures ``kinema retarget`` prints.

All lengths are metres (each file's unit guess or the given one), angles degrees, and the source
is compared in the target's world (turned by the plan's up-axis conversion):

* **limbs**: for each mapped bone (a mapped joint to the one mapped joint below it: upper arm,
  forearm, thigh, shin, foot, spine, neck ...), the angle between the source's and the result's bone
  directions, per frame: median and 95th percentile (the hips' and the chest's bones to their
  several children apart, as ``trunk``: pelvis and shoulder widths differ between bodies);
* **contacts**: during each of the source's foot contacts (those in which the source's foot is planted,
  not sliding), how far each planted joint of the result moves from where it was on the contact's
  first frame, per frame: 90th percentile and maximum;
* **feet height**: the feet's lowest point (ankles, toes and their End Sites) above each figure's
  ground, result minus source, during the source's contacts and over all frames (float > 0, sink < 0);
* **penetration**: how far the result's feet go below the target's ground, and in how many frames;
* **root path**: the hips' path over the ground (horizontal length) of each, and the result's over
  the source's divided by the leg-length ratio (1 when the path is the source's scaled);
* **reference postures**: whether each reference pose is a T-pose or an A-pose (the upper arms'
  angle below the horizontal: under 20 degrees T, 20 to 65 A, more "arms down").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body import SIDES, UpAxis
from ..ik.contacts import Contacts, runs
from ..kinematics import WorldPose
from ..motion import Motion
from .feet import foot_points, lowest_points, target_contacts
from .transfer import Reference, RetargetPlan


@dataclass(frozen=True)
class Retargeted:
    """A retargeted motion with what made it: the plan, the source, the source's planted contacts (None
    when none could be found; contacts in which the source's foot slides are left out), whether they
    were kept, the notes of what could not be done as asked, and the frames each of the target's foot
    joints was pinned (``held``: an ankle is let go where its leg no longer reaches it and its toe holds)."""

    motion: Motion
    source: Motion
    plan: RetargetPlan
    contacts: Contacts | None
    kept: bool
    source_ground: float
    notes: tuple[str, ...]
    held: Contacts | None = None  # the target's foot joints and the frames each was pinned

    def summary(self) -> dict:
        """The quality report (:func:`kinema.retargeting.quality`)."""
        return quality(self)


def reference_posture(ref: Reference, roles) -> dict:
    """``{"posture": "T" | "A" | "arms down" | "arms up" | "unknown", "arm_drop_deg": ...}`` of a reference
    pose: the upper arms' mean angle below the plane across the trunk (hips to neck or head, so a rest
    pose that lies down is read as it stands)."""
    top = roles.get("neck", roles.get("head", roles.get("chest")))
    hips = roles.get("hips")
    if top is None or hips is None:
        return {"posture": "unknown", "arm_drop_deg": None}
    trunk = ref.positions[top] - ref.positions[hips]
    trunk = trunk / (np.linalg.norm(trunk) or 1.0)
    drops = []
    for side in SIDES:
        a, b = roles.get(f"{side}_upper_arm"), roles.get(f"{side}_forearm")
        if a is None or b is None:
            continue
        d = ref.positions[b] - ref.positions[a]
        n = np.linalg.norm(d)
        if n > 0:
            drops.append(-np.degrees(np.arcsin(np.clip(d @ trunk / n, -1, 1))))
    if not drops:
        return {"posture": "unknown", "arm_drop_deg": None}
    drop = float(np.mean(drops))
    name = "arms up" if drop < -20 else "T" if drop < 20 else "A" if drop < 65 else "arms down"
    return {"posture": name, "arm_drop_deg": round(drop, 2)}


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    c = np.sum(a * b, axis=-1) / np.maximum(na * nb, 1e-300)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _stats(x: np.ndarray, q: float) -> dict:
    if not len(x):
        return {"median": 0.0, f"p{q:g}": 0.0, "max": 0.0}
    return {"median": float(np.median(x)), f"p{q:g}": float(np.percentile(x, q)), "max": float(np.max(x))}


def bone_angles(done: Retargeted, source: WorldPose, result: WorldPose) -> tuple[dict, dict, dict]:
    """Per mapped bone ``"joint>joint"`` (role names where they have one), the angle (degrees) per frame
    between the source's bone, turned into the target's world, and the result's: ``(limbs, trunk)``,
    the limbs the bones of joints with one mapped joint below them, the trunk those of the hips and the
    chest (to the thighs, the spine, the neck, the shoulders). Bones of no length on either side
    (CMU's hip joints sit on the hips) have no direction and are left out. And ``feet``: each foot's and
    toe's bone against the direction it was given (:func:`~.transfer._flat_feet`), with the median angle
    of that direction from the source's bone (the two feet's difference in pitch)."""
    jm, plan = done.plan.joint_map, done.plan
    role_of = {j: r for r, j in jm.target_roles.joints.items()}
    limbs, trunk, feet = {}, {}, {}
    for seg in plan.segments:
        for s_end, t_end in seg.ends:
            if t_end < 0:
                continue
            a = (source.positions[:, s_end] - source.positions[:, seg.source]) @ plan.conversion.T
            b = result.positions[:, t_end] - result.positions[:, seg.joint]
            if np.linalg.norm(jm.source.offsets[s_end]) == 0 or np.linalg.norm(jm.target.offsets[t_end]) == 0:
                continue
            name = f"{role_of.get(seg.joint, jm.target.names[seg.joint])}>{role_of.get(t_end, jm.target.names[t_end])}"
            if seg.source_local is not None:  # a foot's bone: its own pitch, against the direction it takes
                want = np.einsum("fij,j->fi", source.rotations[:, seg.source], seg.source_local) @ plan.conversion.T
                feet[name] = (_angles(want, b), float(np.median(_angles(a, want))))
                continue
            (limbs if len(seg.ends) == 1 else trunk)[name] = _angles(a, b)
    return limbs, trunk, feet


def _drift(contacts: Contacts, result: WorldPose, metres_per_unit: float) -> dict:
    """Each joint's distance from where it was on the first frame of each of its contact runs, every frame."""
    drift = {}
    for k, name in enumerate(contacts.joints):
        j = contacts.indices[k]
        d = [
            np.linalg.norm(result.positions[a:b, j] - result.positions[a, j], axis=-1)
            for a, b in runs(contacts.contact[:, k])
        ]
        drift[name] = np.concatenate(d) * metres_per_unit if d else np.zeros(0)
    every = np.concatenate(list(drift.values())) if drift else np.zeros(0)
    return {"all": _stats(every, 90), **{name: _stats(d, 90) for name, d in drift.items()}}


def _horizontal_length(points: np.ndarray, up: UpAxis) -> float:
    steps = np.diff(points, axis=0)
    steps = steps - np.outer(steps @ up.vector, up.vector)
    return float(np.linalg.norm(steps, axis=1).sum())


def quality(done: Retargeted) -> dict:
    """The quality report of a :class:`~kinema.retargeting.Retargeted` (see the module's description)."""
    plan, jm = done.plan, done.plan.joint_map
    s_ref, t_ref = plan.source_ref, plan.target_ref
    s_mpu, t_mpu = s_ref.metres_per_unit, t_ref.metres_per_unit
    source, result = done.source.world(), done.motion.world()
    angles, trunk, feet = bone_angles(done, source, result)
    every = np.concatenate(list(angles.values())) if angles else np.zeros(0)
    report: dict = {
        "frames": done.motion.num_frames,
        "fps": done.motion.fps,
        "source": {
            "up_axis": s_ref.up.name,
            "metres_per_unit": s_mpu,
            "reference": "rest pose" if s_ref.frame is None else f"frame {s_ref.frame}",
            **reference_posture(s_ref, jm.source_roles),
            "leg_length_m": plan.leg_lengths[0] * s_mpu,
        },
        "target": {
            "up_axis": t_ref.up.name,
            "metres_per_unit": t_mpu,
            "reference": "rest pose" if t_ref.frame is None else f"frame {t_ref.frame}",
            **reference_posture(t_ref, jm.target_roles),
            "leg_length_m": plan.leg_lengths[1] * t_mpu,
            "ground_file_units": plan.target_ground,
        },
        "scale_target_units_per_source_unit": plan.scale,
        "leg_length_ratio": plan.leg_lengths[1] * t_mpu / (plan.leg_lengths[0] * s_mpu),
        "limbs_deg": {
            "all": _stats(every, 95),
            **{name: _stats(a, 95) for name, a in angles.items()},
        },
        "trunk_deg": {name: _stats(a, 95) for name, a in trunk.items()},
        "feet_deg": {
            "definition": "each foot bone against the direction it takes: the source's, less the difference of "
            "the two feet's pitch standing (pitch_offset), so flat stays flat",
            **{name: {**_stats(a, 95), "pitch_offset": off} for name, (a, off) in feet.items()},
        },
    }
    s_j, s_s = foot_points(jm.source, jm.source_roles)
    t_j, t_s = foot_points(jm.target, jm.target_roles)
    hs = (lowest_points(source, s_j, s_s, s_ref.up) - done.source_ground) * s_mpu
    ht = (lowest_points(result, t_j, t_s, t_ref.up) - plan.target_ground) * t_mpu
    found = done.contacts
    down = found.contact.any(axis=1) if found is not None and found.contact.size else np.zeros(len(hs), bool)
    report["feet_height_m"] = {
        "definition": "the feet's lowest point (ankles, toes, their End Sites) above the ground, result minus source",
        "during_contacts": _stats(np.abs(ht - hs)[down], 95),
        "all_frames": _stats(np.abs(ht - hs), 95),
        "signed_median_during_contacts": float(np.median((ht - hs)[down])) if down.any() else 0.0,
    }
    if found is not None:
        contacts = target_contacts(jm, t_ref.up, t_mpu, result.positions, found)
        report["contact_drift_m"] = {
            "definition": "distance from where the joint was on the first frame of each run, every frame of "
            "the runs in which it was pinned (the source's contacts, an ankle let go where its leg no longer "
            "reaches it)",
            **_drift(done.held or contacts, result, t_mpu),
        }
        report["contact_drift_whole_contacts_m"] = {
            "definition": "the same over the whole of the source's contacts (a heel let go moves its ankle)",
            **_drift(contacts, result, t_mpu),
        }
    depth = np.maximum(0.0, -ht)
    s_depth = np.maximum(0.0, -hs)
    report["penetration_m"] = {
        "max": float(depth.max(initial=0.0)),
        "frames_below_1cm": int(np.sum(depth > 0.01)),
        "source_max": float(s_depth.max(initial=0.0)),
        "source_frames_below_1cm": int(np.sum(s_depth > 0.01)),
    }
    s_path = _horizontal_length(source.positions[:, jm.source_roles["hips"]], s_ref.up) * s_mpu
    t_path = _horizontal_length(result.positions[:, jm.target_roles["hips"]], t_ref.up) * t_mpu
    moves = s_path >= 0.05  # a clip in place has no path to compare
    ratio = t_path / s_path if moves else None
    report["root_path_m"] = {
        "source": s_path,
        "result": t_path,
        "ratio": ratio,
        "ratio_over_leg_ratio": ratio / report["leg_length_ratio"] if ratio is not None else None,
    }
    report["contacts_kept"] = done.kept
    report["notes"] = list(done.notes)
    report["mapping"] = jm.summary()
    return report
