"""Joint positions over time, as a pose estimator or a capture system writes them (an NPZ file).

``POSITIONS.npz`` holds ``positions`` ``(frames, joints, 3)`` in metres, ``names`` ``(joints,)``
(strings), and optionally ``parents`` ``(joints,)`` integers (``-1`` for a root) and ``fps`` (a
number; ``frame_time`` in seconds is read too, as :func:`kinema.write_npz` writes it). It is read
with ``allow_pickle=False``: an NPZ file can carry pickled objects, which run code when loaded.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import FormatError
from ._npz import read_members

PathLike = str | os.PathLike


@dataclass(frozen=True)
class JointPositions:
    """Positions ``(F, J, 3)`` of named joints (metres), with their ``parents`` (``None`` when the
    file gives none) and frame rate (``None`` when it gives none)."""

    positions: np.ndarray
    names: tuple[str, ...]
    parents: np.ndarray | None = None
    fps: float | None = None


def check_positions(
    positions: object, names: object, parents: object = None, where: str = "positions"
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray | None]:
    """``positions`` as float64 ``(F, J, 3)``, ``names`` as J distinct strings and ``parents`` as J
    integers (``-1`` a root, no joint its own ancestor) or None; a :class:`FormatError` starting
    ``where:`` says what was expected."""
    try:
        p = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError):
        raise FormatError(f"{where}: expected 'positions' to be numbers (frames, joints, 3)") from None
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] < 1 or p.shape[1] < 1:
        raise FormatError(f"{where}: expected 'positions' of shape (frames, joints, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        f, j = (int(i) for i in np.argwhere(~np.isfinite(p))[0][:2])
        raise FormatError(f"{where}: 'positions' must be finite numbers, got NaN or infinity at frame {f}, joint {j}")
    n = np.asarray(names)
    if n.ndim != 1 or len(n) != p.shape[1] or not (n.dtype.kind in "US" or len(n) == 0):
        raise FormatError(
            f"{where}: expected 'names' to be {p.shape[1]} strings (one per joint), got {n.dtype} {n.shape}"
        )
    name_list = tuple(x.decode() if isinstance(x, bytes) else str(x) for x in n.tolist())
    if len(set(name_list)) != len(name_list) or any(not x.strip() for x in name_list):
        seen = [x for x in name_list if name_list.count(x) > 1 or not x.strip()]
        raise FormatError(f"{where}: joint names must be distinct and not blank, got {seen[0]!r} twice or blank")
    if parents is None:
        return p, name_list, None
    par = np.asarray(parents)
    if par.ndim != 1 or len(par) != p.shape[1] or par.dtype.kind not in "iu":
        raise FormatError(
            f"{where}: expected 'parents' to be {p.shape[1]} integers (-1 for a root), got {par.dtype} {par.shape}"
        )
    par = par.astype(np.int64)
    bad = np.flatnonzero((par < -1) | (par >= len(par)) | (par == np.arange(len(par))))
    if len(bad):
        j = int(bad[0])
        raise FormatError(
            f"{where}: joint {name_list[j]!r} has parent {int(par[j])}: expected -1 (a root) or another joint's index "
            f"(0 to {len(par) - 1})"
        )
    if not np.any(par < 0):
        raise FormatError(f"{where}: 'parents' has no root (-1): the joints form a loop")
    for j in range(len(par)):  # every chain of parents reaches a root
        k, steps = j, 0
        while k >= 0 and steps <= len(par):
            k, steps = int(par[k]), steps + 1
        if k >= 0:
            raise FormatError(f"{where}: joint {name_list[j]!r}'s parents form a loop: expected a tree")
    return p, name_list, par


def read_positions(path: PathLike) -> JointPositions:
    """The joint positions in the NPZ file ``path`` (see the module's description); a damaged or
    foreign file is a :class:`FormatError` naming the file and what was expected."""
    where = os.fspath(path)
    members = read_members(where, "joint-positions file", FormatError)
    if "positions" not in members or "names" not in members:
        have = ", ".join(sorted(members)) or "nothing"
        raise FormatError(f"{where}: expected arrays 'positions' (frames, joints, 3) and 'names', found {have}")
    positions, names, parents = check_positions(members["positions"], members["names"], members.get("parents"), where)
    fps = None
    for key, invert in (("fps", False), ("frame_time", True)):
        if key in members:
            value = np.asarray(members[key])
            if value.shape not in ((), (1,)) or value.dtype.kind not in "iuf":
                raise FormatError(f"{where}: expected {key!r} to be one number, got {value.dtype} {value.shape}")
            x = float(value.reshape(()))
            if not (np.isfinite(x) and x > 0):
                raise FormatError(f"{where}: expected {key!r} to be a positive number, got {x!r}")
            fps = 1.0 / x if invert else x
            break
    return JointPositions(positions, names, parents, fps)
