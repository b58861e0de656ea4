"""Acclaim ASF/AMC (the CMU database's own format): skeleton (``.asf``) and motion (``.amc``).

The transform chain, as the Acclaim specification and CMU define it. Every bone b has an
``axis`` rotation C (its angles about the fixed X, Y, Z axes, applied in the order of the
axis line's letters: ``axis 0 0 20 XYZ`` is ``C = Rz(20) Ry(0) Rx(0)``) and, each frame, a
dof rotation M (the AMC values, applied in the order of the ``dof`` line about fixed axes:
``dof rx ry rz`` is ``M = Rz Ry Rx``). Its rotation relative to its parent is ``C M C⁻¹``, and
its segment, ``direction × length`` in the global frame of the rest pose, starts where its
parent's ends::

    W_b = W_parent · C_b · M_b · C_b⁻¹
    start_b = end_parent + W_parent · t_b          (t_b: the bone's tx ty tz dofs, global axes)
    end_b = start_b + W_b · direction_b · (length_b + l_b)

The root is a bone of no length at ``position`` + its ``tx ty tz`` values, whose C comes from
``orientation`` (in the root's ``axis`` order) and whose M from the rotations of its ``order``.

In a kinema :class:`~kinema.Skeleton` each bone is a joint at its start, and its frame is the
global frame of the rest pose turned by ``W_b``; so a joint's OFFSET is its parent bone's
``direction × length``, the rest pose has every rotation the identity (as in CMU's BVH
conversions), and the End Site of a leaf bone is at its ``direction × length``. A joint's
rotation channels hold ``C M C⁻¹`` as Euler angles: when C is the identity these are the AMC
values themselves (the dof letters reversed, ``dof rx ry rz`` as ``Zrotation Yrotation
Xrotation``), otherwise the product is converted into three channels, which the matrices
reproduce to rounding. Translations (``tx ty tz``, a parent's ``l``) become position channels
holding OFFSET plus the translation. A leaf bone with an ``l`` dof gets a joint ``NAME_end`` at
its moving end.

Units: lengths are the file's divided by ``:units length`` (``length 0.45`` in CMU files: one
file unit is 1/0.45 inches, so kinema's lengths are in inches), and angles are degrees.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from .._blocks import map_blocks
from ..errors import FormatError, JointError, suggest
from ..motion import Motion
from ..rotations import euler_from_matrix, euler_unroll, matrix_from_euler
from ..skeleton import POSITION_CHANNELS, Skeleton
from ._output import output_path

PathLike = str | os.PathLike

#: The dof tokens of the Acclaim format: rotations and translations about/along X, Y, Z, and ``l`` (length).
DOFS = ("rx", "ry", "rz", "tx", "ty", "tz", "l")
_AXIS = {"x": 0, "y": 1, "z": 2}
_NO_NAME = re.compile(r"[\s#(),]")  # whitespace, comments and the characters ASF reads as whitespace


@dataclass(frozen=True)
class AcclaimBone:
    """One bone as the ASF file defines it (the root too, as a bone of no length named ``root``).

    Lengths are in kinema's units (the file's divided by ``:units length``), angles in degrees.
    ``direction`` is a unit vector (the file's, normalized). ``axis`` holds the angles about X, Y
    and Z; ``axis_order`` the letters in the order those rotations apply about fixed axes.
    ``limits`` has one ``(low, high)`` row per dof (``±inf`` for none given).
    """

    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dof: tuple[str, ...]
    limits: np.ndarray
    id: int | None = None

    def __post_init__(self) -> None:
        for array in (self.direction, self.axis, self.limits):
            array.flags.writeable = False

    @property
    def axis_matrix(self) -> np.ndarray:
        """C: the rotation from the bone's axis frame to the global frame, ``(3, 3)``."""
        angles = [self.axis[_AXIS[a]] for a in self.axis_order.lower()]
        return matrix_from_euler(np.array(angles), self.axis_order.lower(), degrees=True)


@dataclass(frozen=True)
class AcclaimSkeleton:
    """An ASF file read: kinema's :class:`~kinema.Skeleton` and the Acclaim bones it was made from.

    ``bones[j]`` is the bone of joint ``j`` (``bones[0]`` the root); joints after the bones are
    the moving ends of leaf bones with an ``l`` dof. ``units`` are the file's ``:units``
    (``mass``, ``length`` multipliers and ``angle``), ``position`` the root's, in kinema's units.
    """

    skeleton: Skeleton
    bones: tuple[AcclaimBone, ...]
    position: np.ndarray
    units: dict = field(default_factory=dict)
    name: str = ""
    source: str = ""

    def bone(self, name: str) -> AcclaimBone:
        """The bone called ``name``; a :class:`~kinema.errors.JointError` (with the closest name) if none is."""
        for b in self.bones:
            if b.name == name:
                return b
        raise JointError(f"no bone named {name!r} in {self.source}{suggest(name, [b.name for b in self.bones])}")


# -- reading -------------------------------------------------------------------------------------------------------


def _text(path: PathLike) -> str:
    """A file's text: UTF-8 (a byte order mark skipped), else Latin-1 (old files)."""
    try:
        with open(path, encoding="utf-8-sig") as f:
            return f.read()
    except UnicodeDecodeError:
        with open(path, encoding="latin-1") as f:
            return f.read()


def _lines(text: str) -> Iterator[tuple[int, list[str]]]:
    """``(line number, tokens)`` of each line that has any: ``#`` comments cut, commas and parentheses as spaces."""
    table = str.maketrans(",()", "   ")
    for number, line in enumerate(text.splitlines(), 1):
        if "#" in line:
            line = line.split("#", 1)[0]
        if "," in line or "(" in line or ")" in line:
            line = line.translate(table)
        tokens = line.split()
        if tokens:
            yield number, tokens


class _Source:
    def __init__(self, path: PathLike) -> None:
        self.path = os.fspath(path)

    def error(self, line: int, message: str) -> FormatError:
        return FormatError(f"{self.path}:{line}: {message}")

    def number(self, line: int, token: str, what: str) -> float:
        try:
            value = float(token)
        except ValueError:
            raise self.error(line, f"expected {what}, got {token!r}") from None
        if np.isnan(value):
            raise self.error(line, f"expected {what}, got {token!r}")
        return value

    def numbers(self, line: int, tokens: list[str], n: int, what: str) -> list[float]:
        if len(tokens) != n:
            raise self.error(line, f"expected {n} numbers ({what}), got {len(tokens)}")
        return [self.number(line, t, what) for t in tokens]


@dataclass
class _BoneText:
    line: int
    name: str | None = None
    id: int | None = None
    direction: list[float] | None = None
    length: float | None = None
    axis: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    axis_order: str = "XYZ"
    dof: tuple[str, ...] = ()
    limits: list[tuple[float, float]] = field(default_factory=list)
    limits_line: int = 0


def _order_letters(src: _Source, line: int, token: str) -> str:
    letters = token.upper()
    if sorted(letters) != ["X", "Y", "Z"]:
        raise src.error(line, f"expected a rotation order of the letters X, Y, Z (such as XYZ), got {token!r}")
    return letters


def _dofs(src: _Source, line: int, tokens: list[str], what: str) -> tuple[str, ...]:
    out = []
    for t in tokens:
        d = t.lower()
        if d not in DOFS:
            raise src.error(line, f"unknown dof {t!r} in {what} (expected some of rx ry rz tx ty tz l)")
        if d in out:
            raise src.error(line, f"dof {t!r} appears twice in {what}")
        out.append(d)
    return tuple(out)


@dataclass
class _AsfText:
    """What the lines of an ASF file said, section by section, before the skeleton is built from it."""

    units: dict = field(default_factory=lambda: {"mass": 1.0, "length": 1.0, "angle": "deg"})
    root: dict = field(default_factory=dict)
    bones: list[_BoneText] = field(default_factory=list)
    children: dict[str, list[str]] = field(default_factory=dict)
    parent_of: dict[str, str] = field(default_factory=dict)
    hierarchy_lines: dict[str, int] = field(default_factory=dict)
    name: str = ""
    bone: _BoneText | None = None  # the bone between begin and end
    in_hierarchy: bool = False
    seen_hierarchy: bool = False


_SECTIONS = (":version", ":name", ":units", ":documentation", ":root", ":bonedata", ":hierarchy", ":skin")


def read_asf(path: PathLike) -> AcclaimSkeleton:
    """The skeleton of an Acclaim ``.asf`` file (its kinema :class:`~kinema.Skeleton` is ``.skeleton``).

    Honours ``:units`` (``length`` divides every length, ``angle deg`` or ``rad``; ``mass`` is kept),
    the root's ``order``, ``axis``, ``position`` and ``orientation``, each bone's ``direction``,
    ``length``, ``axis`` (with its order), ``dof`` (any order, any subset, or none) and ``limits``, and
    ``:hierarchy``. Bad input is a :class:`~kinema.errors.FormatError` naming ``FILE:LINE``.
    """
    src = _Source(path)
    asf = _AsfText()
    section = None
    last = 0
    for line, tokens in _lines(_text(path)):
        last = line
        word = tokens[0]
        if word.startswith(":"):
            if asf.bone is not None:
                raise src.error(line, f"expected 'end' to close the bone begun on line {asf.bone.line}")
            section = word.lower()
            if section not in _SECTIONS:
                raise src.error(line, f"unknown section {word!r} (expected one of {', '.join(_SECTIONS)})")
            if section == ":name":
                asf.name = " ".join(tokens[1:])
            if section == ":root":
                asf.root.setdefault("line", line)
            asf.seen_hierarchy |= section == ":hierarchy"
        elif section == ":units":
            _units_line(src, asf.units, line, tokens)
        elif section == ":root":
            _root_line(src, asf.root, line, tokens)
        elif section == ":bonedata":
            _bone_line(src, asf, line, tokens)
        elif section == ":hierarchy":
            _hierarchy_line(src, asf, line, tokens)
        elif section not in (":documentation", ":skin", ":version", ":name"):
            raise src.error(line, f"expected a section such as :root or :bonedata, got {word!r}")
    if asf.bone is not None:
        raise src.error(last, f"expected 'end' to close the bone begun on line {asf.bone.line}")
    if "line" not in asf.root:
        raise src.error(max(last, 1), "expected a :root section")
    if asf.bones and not asf.seen_hierarchy:
        raise src.error(last, "expected a :hierarchy section saying which bone hangs from which")
    return _build(src, asf.units, asf.root, asf.bones, asf.children, asf.hierarchy_lines, asf.name)


def _units_line(src: _Source, units: dict, line: int, tokens: list[str]) -> None:
    key = tokens[0].lower()
    if len(tokens) != 2:
        raise src.error(line, f"expected 'mass', 'length' or 'angle' and one value, got {' '.join(tokens)!r}")
    if key == "angle":
        unit = {"degree": "deg", "degrees": "deg", "radian": "rad", "radians": "rad"}.get(tokens[1].lower())
        unit = unit or tokens[1].lower()
        if unit not in ("deg", "rad"):
            raise src.error(line, f"expected 'angle deg' or 'angle rad', got {tokens[1]!r}")
        units["angle"] = unit
    elif key in ("mass", "length"):
        value = src.number(line, tokens[1], f"the {key} multiplier")
        if not (np.isfinite(value) and value > 0):
            raise src.error(line, f"expected a positive {key} multiplier, got {tokens[1]!r}")
        units[key] = value
    else:
        raise src.error(line, f"expected 'mass', 'length' or 'angle' in :units, got {tokens[0]!r}")


def _root_line(src: _Source, root: dict, line: int, tokens: list[str]) -> None:
    key = tokens[0].lower()
    if key == "order":
        root["order"] = _dofs(src, line, tokens[1:], "the root's order")
        if "l" in root["order"]:
            raise src.error(line, "the root has no length: 'l' cannot be in its order")
    elif key == "axis":
        if len(tokens) != 2:
            raise src.error(line, "expected 'axis' and a rotation order such as XYZ")
        root["axis"] = _order_letters(src, line, tokens[1])
    elif key in ("position", "orientation"):
        root[key] = src.numbers(line, tokens[1:], 3, f"the root's {key}")
    else:
        raise src.error(line, f"expected order, axis, position or orientation in :root, got {tokens[0]!r}")


def _bone_line(src: _Source, asf: _AsfText, line: int, tokens: list[str]) -> None:
    key = tokens[0].lower()
    bone = asf.bone
    if key == "begin":
        if bone is not None:
            raise src.error(line, f"expected 'end' to close the bone begun on line {bone.line}")
        asf.bone = _BoneText(line)
    elif bone is None:
        raise src.error(line, f"expected 'begin' to start a bone, got {tokens[0]!r}")
    elif key == "end":
        _end_bone(src, bone, line)
        asf.bones.append(bone)
        asf.bone = None
    elif key == "name":
        if len(tokens) != 2:
            raise src.error(line, "expected 'name' and one name")
        bone.name = tokens[1]
    elif key == "id":
        bone.id = int(src.number(line, tokens[1], "a bone id")) if len(tokens) == 2 else None
    elif key == "direction":
        bone.direction = src.numbers(line, tokens[1:], 3, "a direction X Y Z")
    elif key == "length":
        bone.length = src.numbers(line, tokens[1:], 1, "a length")[0]
    elif key == "axis":
        if len(tokens) != 5:
            raise src.error(line, "expected 'axis', three angles and a rotation order such as XYZ")
        bone.axis = src.numbers(line, tokens[1:4], 3, "axis angles")
        bone.axis_order = _order_letters(src, line, tokens[4])
    elif key == "dof":
        bone.dof = _dofs(src, line, tokens[1:], f"bone {bone.name or '?'!r}'s dof")
    elif key == "limits":
        bone.limits_line = line
        bone.limits.append(_limit(src, line, tokens[1:]))
    elif key in ("bodymass", "cofmass"):
        pass  # the skin's mass properties: nothing of the motion
    elif bone.limits and len(tokens) == 2:
        bone.limits.append(_limit(src, line, tokens))  # a further (low high) pair of limits
    else:
        raise src.error(
            line, f"expected id, name, direction, length, axis, dof, limits or end in a bone, got {tokens[0]!r}"
        )


def _end_bone(src: _Source, bone: _BoneText, line: int) -> None:
    """A bone's ``end``: it must have had a name, a direction and a length, and a limit per dof if any."""
    if bone.name is None:
        raise src.error(line, f"the bone begun on line {bone.line} has no name (expected 'name NAME')")
    for what, missing in (("direction", bone.direction is None), ("length", bone.length is None)):
        if missing:
            raise src.error(line, f"bone {bone.name!r} has no {what} (expected '{what} ...' before 'end')")
    if bone.limits and len(bone.limits) != len(bone.dof):
        raise src.error(
            bone.limits_line,
            f"bone {bone.name!r} has {len(bone.dof)} dof but {len(bone.limits)} limits "
            "(expected one (low high) pair per dof)",
        )


def _hierarchy_line(src: _Source, asf: _AsfText, line: int, tokens: list[str]) -> None:
    word = tokens[0]
    key = word.lower()
    if key == "begin":
        asf.in_hierarchy = True
    elif key == "end":
        asf.in_hierarchy = False
    elif not asf.in_hierarchy:
        raise src.error(line, f"expected 'begin' in :hierarchy, got {word!r}")
    else:
        for child in tokens[1:]:
            if child in asf.parent_of:
                raise src.error(line, f"bone {child!r} has two parents ({asf.parent_of[child]!r} and {word!r})")
            asf.parent_of[child] = word
            asf.hierarchy_lines[child] = line
        asf.children.setdefault(word, []).extend(tokens[1:])
        asf.hierarchy_lines.setdefault(word, line)


def _limit(src: _Source, line: int, tokens: list[str]) -> tuple[float, float]:
    if len(tokens) != 2:
        raise src.error(line, f"expected a limit (low high), got {' '.join(tokens)!r}")
    low, high = (src.number(line, t, "a limit (a number or inf)") for t in tokens)
    return low, high


def _build(
    src: _Source,
    units: dict,
    root: dict,
    texts: list[_BoneText],
    children: dict[str, list[str]],
    hierarchy_lines: dict[str, int],
    name: str,
) -> AcclaimSkeleton:
    length = float(units["length"])
    to_deg = 1.0 if units["angle"] == "deg" else 180.0 / np.pi
    by_name: dict[str, _BoneText] = {}
    for t in texts:
        assert t.name is not None
        if t.name in by_name or t.name.lower() == "root":
            raise src.error(t.line, f"bone name {t.name!r} is used twice (or is the root's)")
        by_name[t.name] = t
    for parent, kids in children.items():
        for n in [parent, *kids]:
            if n != "root" and n not in by_name:
                raise src.error(hierarchy_lines.get(n, 0), f"unknown bone {n!r} in :hierarchy{suggest(n, by_name)}")
    order = ["root"]  # depth first from the root, children in the order :hierarchy lists them
    stack = list(reversed(children.get("root", [])))
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(children.get(n, [])))
    if len(order) != len(set(order)):
        raise src.error(hierarchy_lines.get(order[-1], 0), "the :hierarchy has a loop")
    for t in texts:
        if t.name not in order:
            raise src.error(t.line, f"bone {t.name!r} is not in the :hierarchy (expected it below the root)")

    def limits(t: _BoneText) -> np.ndarray:
        rows = np.array(t.limits, dtype=np.float64).reshape(-1, 2) if t.limits else np.zeros((0, 2))
        if not len(rows):
            rows = np.tile([-np.inf, np.inf], (len(t.dof), 1))
        scale = np.array([to_deg if d[0] == "r" else 1.0 / length for d in t.dof])
        return rows * scale[:, None]

    root_bone = AcclaimBone(
        "root",
        np.zeros(3),
        0.0,
        np.array(root.get("orientation", [0.0, 0.0, 0.0])) * to_deg,
        root.get("axis", "XYZ"),
        root.get("order", ()),
        np.tile([-np.inf, np.inf], (len(root.get("order", ())), 1)),
    )
    bones = [root_bone]
    for n in order[1:]:
        t = by_name[n]
        assert t.direction is not None and t.length is not None
        bones.append(
            AcclaimBone(
                n,
                _unit(np.array(t.direction)),
                t.length / length,
                np.array(t.axis) * to_deg,
                t.axis_order,
                t.dof,
                limits(t),
                t.id,
            )
        )
    index = {b.name: j for j, b in enumerate(bones)}
    parent_of = {kid: p for p, kids in children.items() for kid in kids}
    parents = [-1] + [index[parent_of[b.name]] for b in bones[1:]]
    position = np.array(root.get("position", [0.0, 0.0, 0.0])) / length
    skeleton = _skeleton(bones, parents, position)
    return AcclaimSkeleton(skeleton, tuple(bones), position, units, name, src.path)


def _unit(direction: np.ndarray) -> np.ndarray:
    """A bone's direction as a unit vector (the specification's; files write 6 digits), zero left alone."""
    norm = np.linalg.norm(direction)
    return direction / norm if norm > 0 else direction


def _identity_axis(bone: AcclaimBone) -> bool:
    return not np.any(bone.axis)


def _rotation_layout(bone: AcclaimBone) -> tuple[str, bool]:
    """``(intrinsic order of the joint's rotation channels, baked?)``: the dof letters reversed when the
    axis is the identity (the AMC values are then the channel values), else three axes to hold C M C⁻¹."""
    letters = "".join(d[1] for d in bone.dof if d[0] == "r").upper()[::-1]
    if not letters:
        return "", False
    if _identity_axis(bone):
        return letters, False
    return letters + "".join(a for a in "XYZ" if a not in letters), True


def _skeleton(bones: list[AcclaimBone], parents: list[int], position: np.ndarray) -> Skeleton:
    n = len(bones)
    has_child = np.zeros(n, bool)
    has_child[[p for p in parents if p >= 0]] = True
    names = [b.name for b in bones]
    offsets = [position] + [bones[p].direction * bones[p].length for p in parents[1:]]
    moves = [
        any(d[0] == "t" for d in b.dof) or (parents[j] >= 0 and "l" in bones[parents[j]].dof)
        for j, b in enumerate(bones)
    ]
    channels = [
        (POSITION_CHANNELS if moves[j] else ()) + tuple(f"{a}rotation" for a in _rotation_layout(b)[0])
        for j, b in enumerate(bones)
    ]
    end_parents, end_offsets = [], []
    taken = set(names)
    for j, b in enumerate(bones):
        if has_child[j] or j == 0:
            continue
        if "l" in b.dof:  # the end moves: a joint of its own
            tip = f"{b.name}_end"
            while tip in taken:
                tip += "_"
            taken.add(tip)
            names.append(tip)
            parents.append(j)
            offsets.append(b.direction * b.length)
            channels.append(POSITION_CHANNELS)
        else:
            end_parents.append(j)
            end_offsets.append(b.direction * b.length)
    return Skeleton(
        tuple(names),
        np.array(parents),
        np.array(offsets),
        tuple(channels),
        np.array(end_parents, np.int64),
        np.array(end_offsets).reshape(-1, 3),
    )


def find_asf(amc: PathLike) -> str:
    """The ``.asf`` beside an ``.amc``: the same name's (as :func:`write_amc` writes them), the subject's
    (``11.asf`` for ``11_01.amc``: everything before the last ``_NN``), or the only ``.asf`` in its folder;
    else a :class:`~kinema.errors.FormatError`."""
    path = os.fspath(amc)
    folder, file = os.path.split(path)
    stem = os.path.splitext(file)[0]
    try:
        names = os.listdir(folder or ".")
    except OSError:
        names = []
    skeletons = {n.lower(): n for n in names if n.lower().endswith(".asf")}
    prefix = re.match(r"^(.*)_\d+$", stem)
    for candidate in [stem] + ([prefix.group(1)] if prefix else []):
        hit = skeletons.get(candidate.lower() + ".asf")
        if hit is not None:
            return os.path.join(folder, hit)
    if len(skeletons) == 1:
        return os.path.join(folder, next(iter(skeletons.values())))
    expected = f"{prefix.group(1)}.asf" if prefix else f"{stem}.asf"
    found = f" ({len(skeletons)} .asf files there)" if skeletons else ""
    raise FormatError(
        f"{path}: no skeleton found: expected {expected} beside it or the only .asf in its folder{found}; "
        "name it with --asf"
    )


def read_amc(amc: PathLike, asf: PathLike | AcclaimSkeleton | None = None, *, fps: float | None = None) -> Motion:
    """The motion of an Acclaim ``.amc`` file on the skeleton of ``asf`` (a path, a :func:`read_asf` result,
    or ``None`` to find it beside the AMC with :func:`find_asf`).

    Bone lines may come in any order within a frame; ``:DEGREES`` or ``:RADIANS`` in the header says the
    angle unit (else the ASF's ``angle``). With ``:FULLY-SPECIFIED`` every bone with dof must appear in
    every frame; without it a missing bone keeps its previous values (zero in the first frame). AMC files
    do not store their frame rate: ``fps`` gives it; ``None`` (the default) takes the frame time kinema's
    writer states in its first line (:func:`write_amc`), else :data:`AMC_FPS` (the CMU database's 120).
    The motion's joints, channels and units are those of :func:`read_asf` (see the module's description).
    """
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise FormatError(f"{os.fspath(amc)}: the frame rate must be a positive number, got {fps!r}")
    if not isinstance(asf, AcclaimSkeleton):
        skeleton = find_asf(amc) if asf is None else os.fspath(asf)
        try:
            asf = read_asf(skeleton)
        except OSError as exc:  # the motion's path is the caller's to report; the skeleton's is ours
            raise FormatError(
                f"{skeleton}: cannot read the skeleton of {os.fspath(amc)}: {exc.strerror or exc}"
            ) from None
    src = _Source(amc)
    text = _text(amc)
    written = _WRITTEN.match(text)
    if fps is not None:
        frame_time = 1.0 / float(fps)
    elif written is not None and float(written.group(1)) > 0:
        frame_time = float(written.group(1))
    else:
        frame_time = 1.0 / AMC_FPS
    first = _FRAME_LINE.search(text)  # the header (comments, keywords) ends at the first frame number
    header = list(_lines(text[: first.start()] if first else text))
    fully, degrees = False, asf.units.get("angle", "deg") == "deg"
    for line, (word, *_) in header:
        key = word.upper()
        if key == ":FULLY-SPECIFIED":
            fully = True
        elif key in (":DEGREES", ":RADIANS"):
            degrees = key == ":DEGREES"
        elif word.startswith(":"):
            raise src.error(line, f"unknown keyword {word!r} (expected :FULLY-SPECIFIED, :DEGREES or :RADIANS)")
        else:
            raise src.error(line, "expected a frame number before the first bone line")
    starts = np.cumsum([0] + [len(b.dof) for b in asf.bones])
    data = _regular_frames(text[first.start() :], asf, starts) if first else None
    if data is None:  # bones in another order from frame to frame, lines left out, or a mistake to report
        data = _frames(src, list(_lines(text))[len(header) :], asf, starts, fully)
    return _motion(asf, data, starts, degrees, frame_time)


AMC_FPS = 120.0  # an AMC file's frame rate when nothing says otherwise: the CMU database's
# the first line write_amc writes: its frame time, exactly (repr), so a written file reads back at its rate
_WRITTEN = re.compile(r"\A(?:\ufeff)?# AMC written by kinema, [^\n(]*\(frame time ([0-9.eE+-]+) s\)")
_FRAME_LINE = re.compile(r"^[ \t]*[0-9]+[ \t]*\r?$", re.MULTILINE)


def _is_frame_number(tokens: list[str]) -> bool:
    return len(tokens) == 1 and tokens[0].isascii() and tokens[0].isdigit()


def _regular_frames(body: str, asf: AcclaimSkeleton, starts: np.ndarray) -> np.ndarray | None:
    """The dof values ``(frames, D)`` of AMC text (from its first frame number on) in which every frame lists
    each bone with dof once, in the same order, one line each, with consecutive frame numbers (as files are
    written): all frames at once. ``None`` for any other text, which :func:`_frames` reads line by line
    (and reports the line of any mistake)."""
    index = {b.name: j for j, b in enumerate(asf.bones) if b.dof}
    if any(c in body for c in "#(),:") or any(n.isdigit() for n in index):
        return None  # comments or separators to take out, or a name that reads as a frame number
    tokens = body.split()
    pos, names = 1, []  # the first frame's layout: its number, then each bone's name and values
    while pos < len(tokens) and tokens[pos] in index and tokens[pos] not in names:
        names.append(tokens[pos])
        pos += 1 + len(asf.bones[index[tokens[pos]]].dof)
    if len(names) != len(index) or len(tokens) % pos:
        return None
    frames = len(tokens) // pos
    lines = body.splitlines()
    if len(lines) - lines.count("") != frames * (1 + len(names)):
        return None  # a bone line broken in two, or blank lines of spaces: read line by line
    firsts = np.cumsum([1] + [1 + len(asf.bones[index[n]].dof) for n in names])[:-1]
    if any(tokens[c::pos].count(n) != frames for c, n in zip(firsts, names)):
        return None
    data = np.zeros((frames, int(starts[-1])))
    try:  # column by column: every frame's value at one place of the layout (float() of each, in C)
        numbers = np.fromiter(map(int, tokens[::pos]), np.int64, frames)
        for c, n in zip(firsts, names):
            j = index[n]
            for i in range(len(asf.bones[j].dof)):
                data[:, starts[j] + i] = np.fromiter(map(float, tokens[c + 1 + i :: pos]), np.float64, frames)
    except ValueError:
        return None
    if not np.array_equal(numbers, numbers[0] + np.arange(frames)) or np.isnan(data).any():
        return None
    return data


def _frames(
    src: _Source, body: list[tuple[int, list[str]]], asf: AcclaimSkeleton, starts: np.ndarray, fully: bool
) -> np.ndarray:
    """The dof values ``(frames, D)`` of AMC lines read one by one: bones in any order, a bone left out keeping
    its values unless the file is ``:FULLY-SPECIFIED``; a mistake is a :class:`FormatError` at its line."""
    bones = asf.bones
    index = {b.name: j for j, b in enumerate(bones) if b.dof}
    dofless = {b.name for b in bones if not b.dof}
    width = int(starts[-1])
    rows: list[list[float]] = []
    frame_lines: list[int] = []
    row: list[float] | None = None
    seen: set[str] = set()
    frame_line = 0
    next_frame: int | None = None

    def close_frame() -> None:
        if row is not None and fully and len(seen) != len(index):
            missing = sorted(set(index) - seen, key=lambda n: index[n])
            raise src.error(frame_line, f"frame has no line for bone {missing[0]!r} (the file is :FULLY-SPECIFIED)")

    for line, tokens in body:
        word = tokens[0]
        if word.startswith(":"):
            raise src.error(line, f"expected a bone line or a frame number, got {word!r}")
        if _is_frame_number(tokens):
            number = int(word)
            if next_frame is not None and number != next_frame:
                raise src.error(line, f"expected frame {next_frame}, got {number}")
            close_frame()
            next_frame = number + 1
            row = list(rows[-1]) if rows else [0.0] * width
            rows.append(row)
            frame_lines.append(line)
            seen = set()
            frame_line = line
            continue
        j = index.get(word)
        if j is None:
            if word in dofless and len(tokens) == 1:
                continue  # a bone without dof, named with no values
            if word in dofless:
                raise src.error(line, f"bone {word!r} has no dof in the ASF, but this line gives it values")
            raise src.error(
                line, f"unknown bone {word!r}{suggest(word, list(index))} (expected a bone of {asf.source})"
            )
        if row is None:
            raise src.error(line, "expected a frame number before the first bone line")
        if word in seen:
            raise src.error(line, f"bone {word!r} appears twice in the frame begun on line {frame_line}")
        seen.add(word)
        dof = bones[j].dof
        if len(tokens) - 1 != len(dof):
            raise src.error(line, f"expected {len(dof)} values for {word!r} ({' '.join(dof)}), got {len(tokens) - 1}")
        row[starts[j] : starts[j + 1]] = [src.number(line, t, f"a value of {word!r}") for t in tokens[1:]]
    close_frame()
    data = np.array(rows, dtype=np.float64).reshape(len(rows), width)
    nan = np.flatnonzero(np.isnan(data).any(axis=1))
    if len(nan):  # float() reads "nan"; a motion cannot hold it
        raise src.error(frame_lines[nan[0]], "expected numbers, got nan in this frame")
    return data


def _motion(asf: AcclaimSkeleton, data: np.ndarray, starts: np.ndarray, degrees: bool, frame_time: float) -> Motion:
    """Channel values from the AMC's dof values ``(frames, dof)``: see the module's description."""
    skel, bones = asf.skeleton, asf.bones
    length = float(asf.units.get("length", 1.0))
    frames = len(data)
    parents = skel.parents
    values = np.zeros((frames, skel.num_channels))
    translations = np.broadcast_to(skel.offsets, (frames,) + skel.offsets.shape).copy()
    stretch = np.zeros((frames, len(skel)))  # each bone's l
    for j, b in enumerate(bones):
        cols = np.arange(starts[j], starts[j + 1])
        for d, c in zip(b.dof, cols):
            if d[0] == "t":
                translations[:, j, _AXIS[d[1]]] += data[:, c] / length
            elif d == "l":
                stretch[:, j] = data[:, c] / length
    for j in range(len(bones), len(skel)):  # the moving ends of leaf bones with l: position channels only
        p = parents[j]
        translations[:, j] += stretch[:, p, None] * bones[p].direction
        start = int(skel.channel_starts[j])
        values[:, start : start + 3] = translations[:, j]
    for j in range(1, len(bones)):
        p = parents[j]
        if "l" in bones[p].dof:
            translations[:, j] += stretch[:, p, None] * bones[p].direction
    for j, b in enumerate(bones):
        start = int(skel.channel_starts[j])
        chans = skel.channels[j]
        if chans[:3] == POSITION_CHANNELS:
            values[:, start : start + 3] = translations[:, j]
            start += 3
        order, baked = _rotation_layout(b)
        if not order:
            continue
        rot_cols = [int(starts[j]) + k for k, d in enumerate(b.dof) if d[0] == "r"]
        angles = data[:, rot_cols] if degrees else np.degrees(data[:, rot_cols])
        if not baked:
            values[:, start : start + len(order)] = angles[:, ::-1]
            continue
        letters = "".join(b.dof[k][1] for k in range(len(b.dof)) if b.dof[k][0] == "r")
        m = matrix_from_euler(angles, letters, degrees=True)  # about fixed axes, in the dof's order
        c = b.axis_matrix
        local = c @ m @ c.T
        euler = euler_from_matrix(local, order, degrees=True)
        values[:, start : start + 3] = euler_unroll(euler, order, degrees=True, axis=0)
    return Motion(skel, values, frame_time)


# -- writing -------------------------------------------------------------------------------------------------------


@dataclass
class _OutBone:
    name: str
    parent: int  # index into the list of out bones (-1: the root)
    vector: np.ndarray  # direction × length
    joint: int = -1  # the joint it is (-1: a bone without dof that only reaches a child or End Site)


def _check_name(name: str, what: str) -> None:
    if not name or _NO_NAME.search(name) or name.startswith(":") or name.isdigit():
        raise FormatError(
            f"{what} {name!r} cannot be written to ASF/AMC (names must have no spaces, '#', ',', "
            "parentheses, leading ':' and not be a number)"
        )
    if name.lower() in ("begin", "end", "root"):
        raise FormatError(f"{what} {name!r} cannot be written to ASF/AMC ({name!r} is a keyword there)")


def _plan(motion: Motion) -> list[_OutBone]:
    """The bones to write for ``motion``'s skeleton.

    Every joint is a bone with axis 0 0 0 (so its dof values are its channel values) whose segment reaches
    its first child (or its End Site); other children and End Sites hang from bones without dof that reach
    them. The bones are in depth-first order (each after its parent), the root first."""
    skel = motion.skeleton
    if len(skel.roots) != 1:
        raise FormatError(f"an ASF skeleton has one root; this one has {len(skel.roots)}")
    r = int(skel.roots[0])
    for j in range(len(skel)):
        if j != r:
            _check_name(skel.names[j], "joint")
    kids = skel.child_lists
    ends: list[list[int]] = [[] for _ in range(len(skel))]
    for e, p in enumerate(skel.end_parents.tolist()):
        ends[p].append(e)
    taken = set(skel.names)

    def fresh(base: str) -> str:
        base = _NO_NAME.sub("_", base).lstrip(":") or "bone"
        name, k = base, 1
        while name in taken or name.lower() in ("root", "begin", "end"):
            k += 1
            name = f"{base}{k}"
        taken.add(name)
        return name

    out: list[_OutBone] = []
    bone_of = np.full(len(skel), -1)

    def joint_bone(j: int, parent: int) -> None:
        first = kids[j][0] if kids[j] else None
        if first is not None:
            vector = skel.offsets[first]
        elif ends[j]:
            vector = skel.end_offsets[ends[j][0]]
        else:
            vector = np.zeros(3)
        out.append(_OutBone("root" if j == r else skel.names[j], parent, np.array(vector, float), joint=j))
        bone_of[j] = len(out) - 1

    # depth first, so that each bone follows its parent
    stack: list[tuple[int, int]] = [(r, -1)]
    while stack:
        j, parent = stack.pop()
        joint_bone(j, parent)
        me = int(bone_of[j])
        here = out[me].vector if j != r else np.zeros(3)
        pending: list[tuple[int, int]] = []
        for k, c in enumerate(kids[j]):
            if (j != r and k == 0) or np.array_equal(skel.offsets[c], here):
                pending.append((c, me))
                continue
            out.append(_OutBone(fresh(f"{skel.names[j]}_to_{skel.names[c]}"), me, skel.offsets[c] - here))
            pending.append((c, len(out) - 1))
        for k, e in enumerate(ends[j]):
            if j != r and not kids[j] and k == 0:
                continue
            out.append(_OutBone(fresh(f"{skel.names[j]}_end"), me, skel.end_offsets[e] - here))
        stack.extend(reversed(pending))
    return out


def _dof_values(motion: Motion, bones: list[_OutBone]) -> tuple[list[tuple[str, ...]], np.ndarray, np.ndarray]:
    """Each bone's dof tokens, all dof values ``(frames, D)`` in file order, and the root's position."""
    skel = motion.skeleton
    translations = motion.local_translations()
    dofs: list[tuple[str, ...]] = []
    columns: list[np.ndarray] = []
    for b in bones:
        if b.joint < 0:
            dofs.append(())
            continue
        j = b.joint
        tokens: list[str] = []
        cols: list[np.ndarray] = []
        moving = "".join(c[0].lower() for c in skel.channels[j] if c in POSITION_CHANNELS)
        for a in moving:
            tokens.append("t" + a)
            k = _AXIS[a]
            cols.append(translations[:, j, k] - skel.offsets[j, k])
        order = skel.rotation_orders[j]
        euler = motion.euler(j)  # intrinsic order (no axis twice: channels are distinct): dof letters reversed
        for k in range(len(order) - 1, -1, -1):
            tokens.append("r" + order[k].lower())
            cols.append(euler[:, k])
        dofs.append(tuple(tokens))
        columns.extend(cols)
    values = np.stack(columns, axis=1) if columns else np.zeros((motion.num_frames, 0))
    return dofs, values, skel.offsets[bones[0].joint]


def _num(x: float) -> str:
    return repr(float(x))


def _asf_text(bones: list[_OutBone], dofs: list[tuple[str, ...]], position: np.ndarray, name: str) -> str:
    root_order = " ".join(d.upper() for d in dofs[0])
    out = [
        "# ASF written by kinema: lengths in the BVH file's units, angles in degrees;",
        "# every axis is 0 0 0, so each bone's dof values are its BVH channel values",
        ":version 1.10",
        f":name {name}",
        ":units",
        "  mass 1.0",
        "  length 1.0",
        "  angle deg",
        ":documentation",
        "  kinema",
        ":root",
        f"  order {root_order}",
        "  axis XYZ",
        f"  position {' '.join(_num(v) for v in position)}",
        "  orientation 0 0 0",
        ":bonedata",
    ]
    for k, (b, dof) in enumerate(zip(bones, dofs)):
        if k == 0:
            continue
        length = float(np.linalg.norm(b.vector))
        direction = b.vector / length if length > 0 else np.array([0.0, 0.0, 1.0])
        out += [
            "  begin",
            f"    id {k}",
            f"    name {b.name}",
            f"    direction {' '.join(_num(v) for v in direction)}",
            f"    length {_num(length)}",
            "    axis 0 0 0 XYZ",
        ]
        if dof:
            out.append(f"    dof {' '.join(dof)}")
        out.append("  end")
    out += [":hierarchy", "  begin"]
    kids: dict[int, list[str]] = {}
    for b in bones[1:]:
        kids.setdefault(b.parent, []).append(b.name)
    for k, b in enumerate(bones):
        if k in kids:
            out.append(f"    {b.name} {' '.join(kids[k])}")
    out.append("  end")
    return "\n".join(out) + "\n"


def _amc_frames(bones: list[_OutBone], dofs: list[tuple[str, ...]], values: np.ndarray) -> Iterator[str]:
    """The AMC frames, block by block: a frame number, then one line per bone with dof."""
    template = "%d\n" + "".join(f"{b.name} " + " ".join(["%r"] * len(d)) + "\n" for b, d in zip(bones, dofs) if d)
    frames = len(values)
    numbered = np.concatenate([np.arange(1, frames + 1, dtype=np.float64)[:, None], values], axis=1)

    def block(start: int, stop: int) -> str:
        rows = numbered[start:stop]
        return (template * len(rows)) % tuple(rows.ravel().tolist())

    yield from map_blocks(block, frames)


def write_amc(motion: Motion, amc_path: PathLike, asf_path: PathLike | None = None) -> str:
    """Write ``motion`` as an Acclaim motion ``amc_path`` and its skeleton ``asf_path`` (default: the
    AMC's name with ``.asf``), both whole or neither. Returns the ASF's path.

    Any BVH skeleton with one root: each joint is a bone whose axis is ``0 0 0`` and whose dof are its
    rotation channels reversed (``Zrotation Yrotation Xrotation`` as ``dof rx ry rz``), so the AMC holds
    the BVH values themselves; a joint with position channels gets ``tx ty tz`` dof (its translation
    from where its parent's segment ends). A joint whose children (or End Sites) lie in several
    directions has bones without dof (``A_to_B``, ``A_end``) reaching the others. :func:`read_amc` of the
    files gives back the same world positions. The root's bone is named ``root``, as ASF requires.
    """
    asf_path = os.path.splitext(os.fspath(amc_path))[0] + ".asf" if asf_path is None else os.fspath(asf_path)
    bones = _plan(motion)
    dofs, values, position = _dof_values(motion, bones)
    name = os.path.splitext(os.path.basename(asf_path))[0]
    asf_text = _asf_text(bones, dofs, position, _NO_NAME.sub("_", name) or "kinema")
    with output_path(amc_path) as amc_tmp, output_path(asf_path) as asf_tmp:
        with open(asf_tmp, "w", encoding="utf-8") as f:
            f.write(asf_text)
        with open(amc_tmp, "w", encoding="utf-8") as f:
            f.write(
                f"# AMC written by kinema, {motion.fps:g} frames per second (frame time {motion.frame_time!r} s)\n"
                ":FULLY-SPECIFIED\n:DEGREES\n"
            )
            for text in _amc_frames(bones, dofs, values):
                f.write(text)
    return asf_path
