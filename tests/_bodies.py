"""Skeletons made for the tests: one humanoid body in the naming schemes of the tools people use, a
four-legged animal, and clips of them that walk. Every joint's role is known by construction, so
the role finder and the up-axis guess are judged against what the skeleton was built to be.

The humanoid stands in a T-pose, Y up, facing +Z, its left side along +X, 1.75 m tall, in metres.
"""

from __future__ import annotations

import numpy as np

import kinema
from kinema import rotations as rot

# key -> (parent key, offset in metres); ".L" keys are the left side, mirrored for ".R"
_BODY = {
    "reference": (None, (0.0, 0.0, 0.0)),
    "root": ("reference", (0.0, 0.0, 0.0)),
    "pelvis": ("root", (0.0, 0.98, 0.0)),
    "spine1": ("pelvis", (0.0, 0.10, -0.01)),
    "spine2": ("spine1", (0.0, 0.12, 0.0)),
    "spine3": ("spine2", (0.0, 0.13, 0.01)),
    "neck": ("spine3", (0.0, 0.14, 0.0)),
    "neck2": ("neck", (0.0, 0.05, 0.0)),
    "head": ("neck2", (0.0, 0.06, 0.02)),
    "head_top": ("head", (0.0, 0.17, 0.0)),
    "hipjoint.L": ("pelvis", (0.05, -0.03, 0.0)),
    "thigh.L": ("hipjoint.L", (0.05, -0.04, 0.0)),
    "thigh_twist.L": ("thigh.L", (0.0, -0.20, 0.0)),
    "shin.L": ("thigh.L", (0.0, -0.44, 0.0)),
    "foot.L": ("shin.L", (0.0, -0.42, 0.0)),
    "toe.L": ("foot.L", (0.0, -0.05, 0.13)),
    "toe_end.L": ("toe.L", (0.0, 0.0, 0.06)),
    "collar.L": ("spine3", (0.03, 0.10, 0.0)),
    "upper_arm.L": ("collar.L", (0.14, 0.0, 0.0)),
    "upper_arm_twist.L": ("upper_arm.L", (0.14, 0.0, 0.0)),
    "forearm.L": ("upper_arm.L", (0.28, 0.0, 0.0)),
    "hand.L": ("forearm.L", (0.25, 0.0, 0.0)),
    "finger1.L": ("hand.L", (0.09, 0.0, 0.02)),
    "finger2.L": ("finger1.L", (0.04, 0.0, 0.0)),
    "thumb.L": ("hand.L", (0.03, 0.0, 0.04)),
}
# the key each role is, in every scheme (a scheme names the joint it has for the key)
ROLE_KEYS = {
    "hips": "pelvis",
    "spine": "spine1",
    "chest": "spine3",
    "neck": "neck",
    "head": "head",
    **{f"{s}_{r}": f"{r}.{s[0].upper()}" for s in ("left", "right") for r in ("upper_arm", "forearm", "hand")},
    **{f"{s}_shoulder": f"collar.{s[0].upper()}" for s in ("left", "right")},
    **{f"{s}_{r}": f"{r}.{s[0].upper()}" for s in ("left", "right") for r in ("thigh", "shin", "foot", "toe")},
}


def _sided(names: dict[str, str], left: str, right: str) -> dict[str, str]:
    """A scheme's names: mid-line keys as given, each ``.L`` key's name also for ``.R`` with the
    side marker ``left`` replaced by ``right``."""
    out = {}
    for key, name in names.items():
        if key.endswith(".L"):
            out[key] = name
            out[key[:-2] + ".R"] = name.replace(left, right)
        else:
            out[key] = name
    return out


def _camel(prefix: str = "") -> dict[str, str]:
    """HumanIK / MotionBuilder / Mixamo / Noitom style: Hips, Spine, LeftUpLeg, LeftForeArm ..."""
    n = {
        "pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2", "neck": "Neck", "head": "Head",
        "thigh.L": "LeftUpLeg", "shin.L": "LeftLeg", "foot.L": "LeftFoot", "toe.L": "LeftToeBase",
        "collar.L": "LeftShoulder", "upper_arm.L": "LeftArm", "forearm.L": "LeftForeArm", "hand.L": "LeftHand",
        "finger1.L": "LeftHandIndex1", "finger2.L": "LeftHandIndex2", "thumb.L": "LeftHandThumb1",
    }  # fmt: skip
    return _sided({k: prefix + v for k, v in n.items()}, "Left", "Right")


SCHEMES: dict[str, dict[str, str]] = {
    "smpl": _sided(
        {
            "pelvis": "Pelvis",
            "spine1": "Spine1",
            "spine2": "Spine2",
            "spine3": "Spine3",
            "neck": "Neck",
            "head": "Head",
            "thigh.L": "L_Hip",
            "shin.L": "L_Knee",
            "foot.L": "L_Ankle",
            "toe.L": "L_Foot",
            "collar.L": "L_Collar",
            "upper_arm.L": "L_Shoulder",
            "forearm.L": "L_Elbow",
            "hand.L": "L_Wrist",
            "finger1.L": "L_Hand",
        },  # fmt: skip
        "L_",
        "R_",
    ),
    "smpl_lower": _sided(
        {
            "pelvis": "pelvis",
            "spine1": "spine1",
            "spine2": "spine2",
            "spine3": "spine3",
            "neck": "neck",
            "head": "head",
            "thigh.L": "left_hip",
            "shin.L": "left_knee",
            "foot.L": "left_ankle",
            "toe.L": "left_foot",
            "collar.L": "left_collar",
            "upper_arm.L": "left_shoulder",
            "forearm.L": "left_elbow",
            "hand.L": "left_wrist",
            "finger1.L": "left_index1",
        },  # fmt: skip
        "left_",
        "right_",
    ),
    "mixamo": {
        **_camel("mixamorig:"),
        "head_top": "mixamorig:HeadTop_End",
        "toe_end.L": "mixamorig:LeftToe_End",
        "toe_end.R": "mixamorig:RightToe_End",
    },  # fmt: skip
    "mixamo_numbered": _camel("mixamorig12:"),
    "mixamo_underscore": _camel("mixamorig_"),
    "humanik": {
        **_camel("Character1_"),
        "reference": "Character1_Reference",
        **_sided(
            {"thigh_twist.L": "Character1_LeftUpLegRoll", "upper_arm_twist.L": "Character1_LeftArmRoll"},
            "Left",
            "Right",
        ),
    },  # fmt: skip
    "noitom": {**_camel(), "neck2": "Neck1"},
    "xsens": _sided(
        {
            "pelvis": "Pelvis",
            "spine1": "L5",
            "spine2": "L3",
            "spine3": "T8",
            "neck": "Neck",
            "head": "Head",
            "thigh.L": "LeftUpperLeg",
            "shin.L": "LeftLowerLeg",
            "foot.L": "LeftFoot",
            "toe.L": "LeftToe",
            "collar.L": "LeftShoulder",
            "upper_arm.L": "LeftUpperArm",
            "forearm.L": "LeftForeArm",
            "hand.L": "LeftHand",
        },  # fmt: skip
        "Left",
        "Right",
    ),
    "mocopi": _sided(
        {
            "root": "root",
            "pelvis": "torso_1",
            "spine1": "torso_2",
            "spine2": "torso_4",
            "spine3": "torso_7",
            "neck": "neck_1",
            "neck2": "neck_2",
            "head": "head",
            "thigh.L": "l_up_leg",
            "shin.L": "l_low_leg",
            "foot.L": "l_foot",
            "toe.L": "l_toes",
            "collar.L": "l_shoulder",
            "upper_arm.L": "l_up_arm",
            "forearm.L": "l_low_arm",
            "hand.L": "l_hand",
        },  # fmt: skip
        "l_",
        "r_",
    ),
    "makehuman": _sided(
        {
            "pelvis": "root",
            "spine1": "spine05",
            "spine2": "spine03",
            "spine3": "spine01",
            "neck": "neck01",
            "neck2": "neck02",
            "head": "head",
            "hipjoint.L": "pelvis.L",
            "thigh.L": "upperleg01.L",
            "thigh_twist.L": "upperleg02.L",
            "shin.L": "lowerleg01.L",
            "foot.L": "foot.L",
            "toe.L": "toe1-1.L",
            "collar.L": "clavicle.L",
            "upper_arm.L": "upperarm01.L",
            "forearm.L": "lowerarm01.L",
            "hand.L": "wrist.L",
            "finger1.L": "finger3-1.L",
            "finger2.L": "finger3-2.L",
        },  # fmt: skip
        ".L",
        ".R",
    ),
    "games105": {
        "pelvis": "RootJoint",
        "spine1": "pelvis_lowerback",
        "spine3": "lowerback_torso",
        "head": "torso_head",
        "thigh.L": "lHip",
        "shin.L": "lKnee",
        "foot.L": "lAnkle",
        "toe.L": "lToeJoint",
        "collar.L": "lTorso_Clavicle",
        "upper_arm.L": "lShoulder",
        "forearm.L": "lElbow",
        "hand.L": "lWrist",
        "thigh.R": "rHip",
        "shin.R": "rKnee",
        "foot.R": "rAnkle",
        "toe.R": "rToeJoint",
        "collar.R": "rTorso_Clavicle",
        "upper_arm.R": "rShoulder",
        "forearm.R": "rElbow",
        "hand.R": "rWrist",
    },  # fmt: skip
    "ue5": _sided(
        {
            "root": "root",
            "pelvis": "pelvis",
            "spine1": "spine_01",
            "spine2": "spine_03",
            "spine3": "spine_05",
            "neck": "neck_01",
            "neck2": "neck_02",
            "head": "head",
            "thigh.L": "thigh_l",
            "thigh_twist.L": "thigh_twist_01_l",
            "shin.L": "calf_l",
            "foot.L": "foot_l",
            "toe.L": "ball_l",
            "collar.L": "clavicle_l",
            "upper_arm.L": "upperarm_l",
            "upper_arm_twist.L": "upperarm_twist_01_l",
            "forearm.L": "lowerarm_l",
            "hand.L": "hand_l",
            "finger1.L": "index_01_l",
            "finger2.L": "index_02_l",
        },  # fmt: skip
        "_l",
        "_r",
    ),
    "biped": _sided(
        {
            "reference": "Bip01",
            "pelvis": "Bip01 Pelvis",
            "spine1": "Bip01 Spine",
            "spine3": "Bip01 Spine1",
            "neck": "Bip01 Neck",
            "head": "Bip01 Head",
            "head_top": "Bip01 HeadNub",
            "thigh.L": "Bip01 L Thigh",
            "shin.L": "Bip01 L Calf",
            "foot.L": "Bip01 L Foot",
            "toe.L": "Bip01 L Toe0",
            "collar.L": "Bip01 L Clavicle",
            "upper_arm.L": "Bip01 L UpperArm",
            "forearm.L": "Bip01 L Forearm",
            "hand.L": "Bip01 L Hand",
            "finger1.L": "Bip01 L Finger0",
        },  # fmt: skip
        " L ",
        " R ",
    ),
    "rigify": _sided(
        {
            "pelvis": "DEF-spine",
            "spine1": "DEF-spine.001",
            "spine2": "DEF-spine.002",
            "spine3": "DEF-spine.003",
            "neck": "DEF-spine.004",
            "neck2": "DEF-spine.005",
            "head": "DEF-spine.006",
            "thigh.L": "DEF-thigh.L",
            "thigh_twist.L": "DEF-thigh.L.001",
            "shin.L": "DEF-shin.L",
            "foot.L": "DEF-foot.L",
            "toe.L": "DEF-toe.L",
            "collar.L": "DEF-shoulder.L",
            "upper_arm.L": "DEF-upper_arm.L",
            "forearm.L": "DEF-forearm.L",
            "hand.L": "DEF-hand.L",
        },  # fmt: skip
        ".L",
        ".R",
    ),
    "vrm": _sided(
        {
            "pelvis": "J_Bip_C_Hips",
            "spine1": "J_Bip_C_Spine",
            "spine2": "J_Bip_C_Chest",
            "spine3": "J_Bip_C_UpperChest",
            "neck": "J_Bip_C_Neck",
            "head": "J_Bip_C_Head",
            "thigh.L": "J_Bip_L_UpperLeg",
            "shin.L": "J_Bip_L_LowerLeg",
            "foot.L": "J_Bip_L_Foot",
            "toe.L": "J_Bip_L_ToeBase",
            "collar.L": "J_Bip_L_Shoulder",
            "upper_arm.L": "J_Bip_L_UpperArm",
            "forearm.L": "J_Bip_L_LowerArm",
            "hand.L": "J_Bip_L_Hand",
        },  # fmt: skip
        "_L_",
        "_R_",
    ),
    "character_creator": _sided(
        {
            "root": "CC_Base_BoneRoot",
            "pelvis": "CC_Base_Hip",
            "spine1": "CC_Base_Waist",
            "spine2": "CC_Base_Spine01",
            "spine3": "CC_Base_Spine02",
            "neck": "CC_Base_NeckTwist01",
            "neck2": "CC_Base_NeckTwist02",
            "head": "CC_Base_Head",
            "thigh.L": "CC_Base_L_Thigh",
            "shin.L": "CC_Base_L_Calf",
            "foot.L": "CC_Base_L_Foot",
            "toe.L": "CC_Base_L_ToeBase",
            "collar.L": "CC_Base_L_Clavicle",
            "upper_arm.L": "CC_Base_L_Upperarm",
            "forearm.L": "CC_Base_L_Forearm",
            "hand.L": "CC_Base_L_Hand",
        },  # fmt: skip
        "_L_",
        "_R_",
    ),
}
# what differs from ROLE_KEYS in a scheme (its skeleton has another joint there, or none)
EXPECTED_CHANGES: dict[str, dict[str, str | None]] = {
    "games105": {"neck": None},
}
_KEYS = list(_BODY) + [k[:-2] + ".R" for k in _BODY if k.endswith(".L")]


def _offset(key: str) -> np.ndarray:
    base = key[:-2] + ".L" if key.endswith(".R") else key
    off = np.array(_BODY[base][1], dtype=np.float64)
    if key.endswith(".R"):
        off[0] = -off[0]
    return off


def _parent_key(key: str) -> str | None:
    base = key[:-2] + ".L" if key.endswith(".R") else key
    parent = _BODY[base][0]
    if parent is not None and parent.endswith(".L") and key.endswith(".R"):
        parent = parent[:-2] + ".R"
    return parent


def skeleton(names: dict[str, str], *, end_sites: bool = True) -> tuple[kinema.Skeleton, dict[str, str]]:
    """The humanoid with the joints ``names`` maps keys to (the others left out, their offsets
    carried to the joints below), and each role's expected joint name."""
    order = [k for k in _KEYS if k in names]
    order.sort(key=lambda k: _depth(k))
    index = {}
    parents, offsets = [], []
    for key in order:
        off = _offset(key)
        p = _parent_key(key)
        while p is not None and p not in names:
            off = off + _offset(p)
            p = _parent_key(p)
        parents.append(index[p] if p is not None else -1)
        offsets.append(off)
        index[key] = len(index)
    # keep parents before children
    channels = [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")] + [
        ("Zrotation", "Xrotation", "Yrotation")
    ] * (len(order) - 1)
    has_child = set(parents)
    ends = [i for i in range(len(order)) if i not in has_child] if end_sites else []
    # a leaf's End Site reaches where the first joint left out below it would be (the skull's top)
    tips = []
    for i in ends:
        below = [k for k in _KEYS if _parent_key(k) == order[i] and k not in names]
        tips.append(_offset(below[0]) if below else np.array([0.0, 0.05, 0.0]))
    skel = kinema.Skeleton(
        tuple(names[k] for k in order),
        np.array(parents),
        np.array(offsets),
        tuple(channels),
        end_parents=np.array(ends, dtype=np.int64),
        end_offsets=np.array(tips) if ends else np.zeros((0, 3)),
    )
    return skel, expected_roles(names)


def expected_roles(names: dict[str, str], changes: dict[str, str | None] | None = None) -> dict[str, str]:
    """Each role's joint name in a scheme, from the keys the roles are by construction."""
    out = {}
    for role, key in ROLE_KEYS.items():
        key = (changes or {}).get(role, key)
        if key is not None and key in names:
            out[role] = names[key]
    return out


def _depth(key: str) -> int:
    d, p = 0, _parent_key(key)
    while p is not None:
        d, p = d + 1, _parent_key(p)
    return d


def walk(skel: kinema.Skeleton, *, seconds: float = 4.0, fps: float = 30.0, speed: float = 1.2,
         legs: tuple[tuple[str, str], ...] = (), phase: tuple[float, ...] = (0.0, np.pi)) -> kinema.Motion:  # fmt: skip
    """A plain walk along the skeleton's own forward (+Z): the root moves at ``speed`` units/s and
    bobs, and each ``(thigh, shin)`` pair of ``legs`` swings and bends at 1 Hz with its ``phase``."""
    frames = int(round(seconds * fps))
    t = np.arange(frames) / fps
    values = np.zeros((frames, skel.num_channels))
    root = int(skel.roots[0])
    start = skel.channel_starts[root]
    values[:, start : start + 3] = skel.offsets[root] + np.stack(
        [np.zeros(frames), 0.01 * np.sin(4 * np.pi * t), speed * t], axis=1
    )
    for (thigh, shin), ph in zip(legs, phase):
        for name, amplitude, bias in ((thigh, 25.0, 0.0), (shin, 30.0, 30.0)):
            j = skel.index(name)
            col = skel.channel_starts[j] + skel.channels[j].index("Xrotation")
            swing = np.sin(2 * np.pi * t + ph)
            values[:, col] = -amplitude * swing if name == thigh else bias + amplitude * np.maximum(swing, 0)
    return kinema.Motion(skel, values, 1.0 / fps)


def turned(motion: kinema.Motion, matrix: np.ndarray) -> kinema.Motion:
    """``motion`` with its root's rotation and position turned by ``matrix`` in every frame, the
    rest pose left as it is (a file whose rest pose stands on one axis and whose frames on another)."""
    skel = motion.skeleton
    local = motion.local_rotations()
    trans = motion.local_translations()
    root = int(skel.roots[0])
    local[:, root] = matrix @ local[:, root]
    trans[:, root] = trans[:, root] @ matrix.T
    return motion.with_local(rotations=local, translations=trans)


def quadruped(names: str = "animal", *, up: str = "y") -> kinema.Motion:
    """A four-legged animal walking along +Z: an elephant's build, 3.3 m long with trunk and tail,
    2.4 m tall at the head, longer than tall, the head far ahead of the hind feet. ``names`` is
    ``"animal"`` (Truebones-like: BN_Spine, BN_Leg_FL ...), ``"named"`` (Head, Foot_L on the hind
    legs, Hand_L on the front ones) or ``"plain"`` (Joint0, Joint1 ...). ``up="z"`` turns the
    whole file to Z up."""
    rows: list[tuple[str, str | None, tuple[float, float, float]]] = [
        ("Pelvis", None, (0.0, 1.9, -0.7)),
        ("Spine1", "Pelvis", (0.0, 0.1, 0.8)),
        ("Spine2", "Spine1", (0.0, 0.05, 0.8)),
        ("Neck", "Spine2", (0.0, 0.1, 0.4)),
        ("Head", "Neck", (0.0, 0.2, 0.5)),
        ("Trunk1", "Head", (0.0, -0.3, 0.3)),
        ("Trunk2", "Trunk1", (0.0, -0.5, 0.1)),
        ("Tail1", "Pelvis", (0.0, 0.0, -0.3)),
        ("Tail2", "Tail1", (0.0, -0.4, -0.1)),
    ]
    for side, x in (("L", 0.35), ("R", -0.35)):
        rows += [
            (f"HindThigh_{side}", "Pelvis", (x, -0.1, 0.0)),
            (f"HindShin_{side}", f"HindThigh_{side}", (0.0, -0.8, 0.05)),
            (f"HindFoot_{side}", f"HindShin_{side}", (0.0, -0.8, -0.05)),
            (f"FrontThigh_{side}", "Spine2", (x, -0.2, 0.0)),
            (f"FrontShin_{side}", f"FrontThigh_{side}", (0.0, -0.9, 0.0)),
            (f"FrontFoot_{side}", f"FrontShin_{side}", (0.0, -0.85, 0.0)),
        ]
    rows = _depth_first(rows)  # as a BVH file lists them
    rename = {
        "animal": lambda n, i: "BN_" + n.replace("HindThigh", "Leg_BL_01").replace("HindShin", "Leg_BL_02")
        .replace("HindFoot", "Leg_BL_03").replace("FrontThigh", "Leg_FL_01").replace("FrontShin", "Leg_FL_02")
        .replace("FrontFoot", "Leg_FL_03"),
        "named": lambda n, i: n.replace("HindThigh_", "UpLeg_").replace("HindShin_", "Leg_")
        .replace("HindFoot_", "Foot_").replace("FrontThigh_", "Arm_").replace("FrontShin_", "ForeArm_")
        .replace("FrontFoot_", "Hand_"),
        "plain": lambda n, i: f"Joint{i}",
    }[names]  # fmt: skip
    order = {name: i for i, (name, _, _) in enumerate(rows)}
    skel = kinema.Skeleton(
        tuple(rename(n, i) for i, (n, _, _) in enumerate(rows)),
        np.array([order[p] if p else -1 for _, p, _ in rows]),
        np.array([o for _, _, o in rows]),
        (("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),)
        + (("Zrotation", "Xrotation", "Yrotation"),) * (len(rows) - 1),
        end_parents=np.array(
            [order["Trunk2"], order["Tail2"]] + [order[f"{k}Foot_{s}"] for k in ("Hind", "Front") for s in "LR"]
        ),
        end_offsets=np.array([[0, -0.4, 0.0], [0, -0.3, 0]] + [[0, -0.12, 0.1]] * 4),
    )  # fmt: skip
    legs = tuple(
        (skel.names[order[f"{k}Thigh_{s}"]], skel.names[order[f"{k}Shin_{s}"]])
        for k, s in (("Hind", "L"), ("Front", "R"), ("Hind", "R"), ("Front", "L"))
    )
    motion = walk(skel, speed=1.0, legs=legs, phase=(0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi))
    return world_turned(motion, Y_TO_Z) if up == "z" else motion


def _depth_first(rows: list[tuple[str, str | None, tuple[float, float, float]]]) -> list:
    """``(name, parent, offset)`` rows reordered so that each joint's subtree follows it."""
    children: dict[str | None, list] = {}
    for row in rows:
        children.setdefault(row[1], []).append(row)
    out: list = []
    stack = list(reversed(children[None]))
    while stack:
        row = stack.pop()
        out.append(row)
        stack.extend(reversed(children.get(row[0], [])))
    return out


Y_TO_Z = rot.matrix_from_euler([90.0, 0.0, 0.0], "XYZ", degrees=True)  # turns +Y onto +Z


def world_turned(motion: kinema.Motion, matrix: np.ndarray) -> kinema.Motion:
    """The whole file turned by ``matrix``: OFFSETs, End Sites, every joint's rotation (conjugated)
    and the root's position, so that every world point of every frame and the rest pose turns."""
    skel = motion.skeleton
    turned_skel = kinema.Skeleton(
        skel.names, skel.parents, skel.offsets @ matrix.T, skel.channels, skel.end_parents,
        skel.end_offsets @ matrix.T, skel.end_names,
    )  # fmt: skip
    local = matrix @ motion.local_rotations() @ matrix.T
    trans = motion.local_translations() @ matrix.T
    return kinema.Motion(turned_skel, np.zeros((motion.num_frames, skel.num_channels)), motion.frame_time).with_local(
        rotations=local, translations=trans
    )
