"""What joint names say about the body: a side, and which part of a limb or the trunk a joint is.

Names are read the way people write them in the tools that make motion files: a namespace or rig
prefix first (``mixamorig7:``, ``mixamorig_``, ``Bip01``, ``DEF-``, ``ORG_``, ``CC_Base_``,
``J_Bip_L_``, Second Life's ``m``), then words joined by case changes, separators or digits
(``LeftUpLeg``, ``l_up_leg``, ``UpperLeg_L``, ``upperleg01.R``, ``lToeJoint``, ``LHipJoint``).
A side is a word (``Left``, ``right``) or a lone letter (``L``, ``r``, ``.L``); what remains,
lower-cased and run together, is the joint's *stem* (``upleg``, ``hipjoint``, ``toebase``).

A stem scores for the roles it can stand for (:data:`SCORES`): higher is more specific. Some words
mean different joints in different schemes: "shoulder" is the clavicle in Mixamo and HumanIK but
the upper arm in SMPL and Biovision files (which call the clavicle "collar"); "foot" is the ankle
in most schemes but the toe in SMPL (below ``L_Ankle``). The scores leave that to the order of the
joints along a limb (:mod:`kinema.body.roles` assigns each limb's roles in order, maximising the
total score), so that the more specific word wins where both are present.
"""

from __future__ import annotations

import re
from functools import lru_cache

# rig prefixes that say nothing of the body part
_PREFIX = re.compile(
    r"^(?:.*[:|])?"  # a namespace (mixamorig7:, Character1:, a Maya path)
    r"(?:mixamorig\d*_|character\d*_|cc_base_|j_bip_|bip0*1?\s*|b_|def[-_.]|org[-_.]|mch[-_.]|bn_|jnt_|bone_)*",
    re.IGNORECASE,
)
_WORDS = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
LEFT_WORDS = frozenset({"left", "l", "lft"})
RIGHT_WORDS = frozenset({"right", "r", "rt", "rgt"})
_NOISE = frozenset({"m", "c", "bn", "def", "org", "jnt", "bip", "joint", "jt", "j", "bone", "b"})
# stems of joints that carry no role of their own: tips (like an End Site), twist and helper bones
_EXTRA = re.compile(r"(end|top|nub|tip|site|roll|twist|share|helper|adjust|corrective|pole|target|ik|null)$")

# role -> (pattern on the stem, score); the first pattern that matches a stem gives its score
SCORES: dict[str, tuple[tuple[re.Pattern[str], int], ...]] = {
    "neck": ((re.compile(r"neck(base|lower|upper|twist)?"), 2),),
    "head": ((re.compile(r"head|skull|cranium"), 3),),
    "shoulder": (
        (re.compile(r".*(collar|clavicle|clav|scapula)"), 3),
        (re.compile(r"shoulder|shldrbase"), 2),
    ),
    "upper_arm": (
        (re.compile(r"(up|upper)arm|humerus|shldr|bicep|arm"), 3),
        (re.compile(r"shoulder"), 1),
    ),
    "forearm": ((re.compile(r"forearm|(low|lower|lo)arm|elbow|radius|ulna"), 3),),
    "hand": (
        (re.compile(r"wrist|carpal"), 3),
        (re.compile(r"hand|palm"), 2),
    ),
    "thigh": (
        (re.compile(r"(up|upper)leg|thigh|femur"), 3),
        (re.compile(r"hip"), 1),  # a sided hip (LeftHip, lHip, L_Hip); CMU's LHipJoint sits above LeftUpLeg
    ),
    "shin": (
        (re.compile(r"(low|lower|lo)leg|shin|calf|knee|tibia|crus"), 3),
        (re.compile(r"leg"), 2),
    ),
    "foot": (
        (re.compile(r"ankle|tarsus"), 3),
        (re.compile(r"foot|heel"), 2),
    ),
    "toe": (
        (re.compile(r"toes?(base)?|ball|forefoot"), 3),
        (re.compile(r"foot|metatarsal"), 1),  # SMPL's L_Foot (below L_Ankle); MakeHuman's metatarsals
    ),
}


@lru_cache(maxsize=8192)
def words(name: str) -> tuple[str, ...]:
    """A joint name's words, lower-cased, after any rig prefix (``"mixamorig:LeftUpLeg"`` ->
    ``("left", "up", "leg")``; names are read once and remembered)."""
    rest = _PREFIX.sub("", name) or name
    return tuple(w.lower() for w in _WORDS.findall(rest))


@lru_cache(maxsize=8192)
def side(name: str) -> int:
    """+1 for a left joint, -1 for a right one, 0 when the name says neither."""
    found = {1 if w in LEFT_WORDS else -1 for w in words(name) if w in LEFT_WORDS or w in RIGHT_WORDS}
    if not found:  # a side glued into a word: "mHandMiddle1Left", "LeftHandThumb1" already split
        low = name.lower()
        found = {1 for w in ("left",) if w in low} | {-1 for w in ("right",) if w in low}
    return found.pop() if len(found) == 1 else 0


@lru_cache(maxsize=8192)
def stem(name: str) -> str:
    """The name's words other than its side, rig noise and digits, run together (``"upleg"``)."""
    kept = [w for w in words(name) if w not in LEFT_WORDS and w not in RIGHT_WORDS and w not in _NOISE]
    kept = [w for w in kept if not w.isdigit()]
    return "".join(kept)


@lru_cache(maxsize=8192)
def is_extra(name: str) -> bool:
    """A joint whose name marks it a tip, twist, IK or helper bone (``HeadTop_End``, ``LeftUpLegRoll``,
    ``ik_hand_gun``, MakeHuman's static ``__UpLeg_L`` above ``UpLeg_L``); Character Creator's
    ``NeckTwist01`` is its neck."""
    s = stem(name)
    if s.startswith("neck"):
        return bool(re.search(r"(end|top|nub|tip|site)$", s))
    return name.startswith("__") or words(name)[:1] == ("ik",) or bool(_EXTRA.search(s))


@lru_cache(maxsize=8192)
def score(name: str, role: str) -> int:
    """How strongly ``name`` says it is the joint of ``role`` (a role without its side, such as
    ``"upper_arm"``): 0 when it says nothing."""
    s = stem(name)
    if not s or is_extra(name):
        return 0
    return next((points for pattern, points in SCORES[role] if pattern.fullmatch(s)), 0)
