"""Making clips alike before their features are taken: one joint order, one up axis, one frame rate.

* :func:`harmonize`: a clip's joints put in a reference skeleton's order, matched by name
  (exactly, then through aliases, then ignoring case and a namespace prefix such as
  ``mixamorig:``); joints the reference lacks may be dropped only where nothing the reference
  has hangs below them. Anything else is a :class:`~kinema.errors.DatasetError` with the reason.
* :func:`upright`: a clip turned so that another axis points up, exactly: the turn between two
  coordinate axes maps each axis onto an axis, so every channel is relabelled (``Zrotation``
  becomes ``Yrotation``, negated where the axis flips) and every OFFSET turned; no angle is
  re-encoded and no rounding is added.
* :func:`conform_frame_rate`: the clip at the batch's frame rate (:func:`kinema.editing.resample`).
* :func:`skeleton_signature`: what the manifest groups clips by (joint names and hierarchy).
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from collections.abc import Mapping, Sequence

import numpy as np

from ..editing import timing
from ..errors import DatasetError, suggest
from ..figure import UpAxis
from ..motion import Motion
from ..skeleton import Skeleton

_AXES = "XYZ"
_SEPARATORS = re.compile(r"[\s_.\-]+")


def skeleton_signature(names: Sequence[str], parents: Sequence[int] | np.ndarray) -> str:
    """12 hex digits of SHA-1 over the joint names and parents, in order.

    Clips of one signature have the same joints in the same hierarchy (their bone lengths and
    channel layouts may differ), so their features stack into one array.
    """
    text = "\n".join(f"{name}\t{int(parent)}" for name, parent in zip(names, np.asarray(parents).tolist()))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:12]


def name_key(name: str) -> str:
    """A joint name compared loosely: without a namespace prefix (``mixamorig7:``), separators or case."""
    return _SEPARATORS.sub("", name.rsplit(":", 1)[-1]).lower()


def _match(names: Sequence[str], ref_names: Sequence[str], aliases: Mapping[str, Sequence[str]]) -> list[int | None]:
    """For each reference joint, the clip joint that is it (or None)."""
    exact = {n: j for j, n in enumerate(names)}
    loose: dict[str, int | None] = {}
    for j, n in enumerate(names):
        k = name_key(n)
        loose[k] = None if k in loose else j  # two joints with one loose name: neither matches loosely
    found: list[int | None] = []
    for r in ref_names:
        candidates = [r, *aliases.get(r, ())]
        hit = next((exact[c] for c in candidates if c in exact), None)
        if hit is None:
            hit = next((loose[name_key(c)] for c in candidates if loose.get(name_key(c)) is not None), None)
        found.append(hit)
    return found


def harmonize(
    motion: Motion,
    ref_names: Sequence[str],
    ref_parents: Sequence[int] | np.ndarray,
    aliases: Mapping[str, Sequence[str]] | None = None,
) -> tuple[Motion, list[str]]:
    """``motion`` with its joints renamed and reordered to the reference's, and notes on what changed.

    ``aliases`` maps a reference joint name to other names it goes by in the clips (a name map for
    a corpus's naming schemes). Every reference joint must be found, with the reference's parent;
    a clip joint the reference does not have is dropped if no matched joint lies below it (a
    Mixamo rig's eyes), else the clip fails. Offsets, channels and End Sites stay the clip's own.
    """
    skel = motion.skeleton
    ref_names = tuple(ref_names)
    ref_parents = np.asarray(ref_parents, dtype=np.int64)
    found = _match(skel.names, ref_names, aliases or {})
    missing = [r for r, j in zip(ref_names, found) if j is None]
    if missing:
        first = missing[0]
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise DatasetError(
            f"does not match the reference skeleton: no joint {first!r}{suggest(first, skel.names)}{more}"
        )
    perm = np.array(found, dtype=np.int64)
    first_of: dict[int, int] = {}
    for r, j in enumerate(perm.tolist()):
        if j in first_of:
            raise DatasetError(
                f"does not match the reference skeleton: {skel.names[j]!r} matches both "
                f"{ref_names[first_of[j]]!r} and {ref_names[r]!r}"
            )
        first_of[j] = r
    for r, j in enumerate(perm):
        want = int(perm[ref_parents[r]]) if ref_parents[r] >= 0 else -1
        if int(skel.parents[j]) != want:
            have = skel.names[skel.parents[j]] if skel.parents[j] >= 0 else "no parent"
            should = ref_names[ref_parents[r]] if ref_parents[r] >= 0 else "no parent"
            raise DatasetError(
                f"does not match the reference skeleton: joint {skel.names[j]!r} hangs from {have!r}, "
                f"the reference's {ref_names[r]!r} from {should!r}"
            )
    # every matched joint hangs from the match of its reference parent, so the joints left over
    # (dropped) carry none of the matched ones: their subtrees go whole
    kept = np.zeros(len(skel), bool)
    kept[perm] = True
    dropped = np.flatnonzero(~kept)
    notes = []
    if len(dropped):
        listed = ", ".join(skel.names[j] for j in dropped[:3]) + (" ..." if len(dropped) > 3 else "")
        notes.append(f"dropped {len(dropped)} joints the reference lacks ({listed})")
    if tuple(skel.names) == ref_names and not len(dropped):
        return motion, notes
    renamed = sum(skel.names[j] != r for j, r in zip(perm, ref_names))
    if renamed:
        notes.append(f"renamed {renamed} joints to the reference's names")
    ends = np.flatnonzero(kept[skel.end_parents])
    new_index = np.full(len(skel), -1, dtype=np.int64)
    new_index[perm] = np.arange(len(perm))
    new = Skeleton(
        names=ref_names,
        parents=ref_parents,
        offsets=skel.offsets[perm],
        channels=tuple(skel.channels[j] for j in perm),
        end_parents=new_index[skel.end_parents[ends]],
        end_offsets=skel.end_offsets[ends],
        end_names=tuple(skel.end_names[e] for e in ends),
    )
    starts = skel.channel_starts
    columns = np.concatenate(
        [np.arange(starts[j], starts[j] + len(skel.channels[j]), dtype=np.int64) for j in perm]
        or [np.zeros(0, np.int64)]
    )
    return Motion(new, motion.values[:, columns], motion.frame_time, offset_rule=motion.offset_rule), notes


def upright(motion: Motion, up: UpAxis | str, target: UpAxis | str = "y") -> Motion:
    """``motion`` (whose up axis is ``up``) turned so that ``target`` points up, exactly.

    The turn ``C = up.rotation_to(target)`` maps each coordinate axis onto a signed axis, so each
    joint's rotation ``R`` becomes ``C R C^T`` (a rotation about axis ``a`` by ``t`` is one about
    ``C a``) and each translation ``t`` becomes ``C t``: channels are relabelled and negated where
    their axis flips, OFFSETs and End Sites are turned. World positions become ``C p`` and the
    rest pose stands along ``target`` too.
    """
    up, target = UpAxis.parse(up), UpAxis.parse(target)
    turn = up.rotation_to(target)
    if np.array_equal(turn, np.eye(3)):
        return motion
    skel = motion.skeleton
    signs = np.ones(skel.num_channels)
    channels = []
    column = 0
    for chans in skel.channels:
        renamed = []
        for c in chans:
            image = turn[:, _AXES.index(c[0])]
            axis = int(np.argmax(np.abs(image)))
            renamed.append(_AXES[axis] + c[1:])
            signs[column] = image[axis]
            column += 1
        channels.append(tuple(renamed))
    turned = dataclasses.replace(
        skel, offsets=skel.offsets @ turn.T, end_offsets=skel.end_offsets @ turn.T, channels=tuple(channels)
    )
    return Motion(turned, motion.values * signs, motion.frame_time, offset_rule=motion.offset_rule)


def conform_frame_rate(motion: Motion, fps: float) -> Motion:
    """The clip at ``fps``: resampled (:func:`kinema.editing.resample`) unless it is at that rate already;
    a clip without frames just takes the rate."""
    if motion.num_frames == 0:
        return motion.replace(frame_time=1.0 / fps)
    if abs(motion.fps - fps) <= 1e-9 * fps:
        return motion
    return timing.resample(motion, fps)
