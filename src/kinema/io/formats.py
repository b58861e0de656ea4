"""One reader for every motion file kinema knows, chosen by the file's suffix.

Commands and the viewer read through :func:`read_motion`, so a format added here is accepted
everywhere a BVH file is. Each format's own reader stays its public entry point
(:func:`~kinema.io.bvh.read_bvh`); this module only dispatches.
"""

from __future__ import annotations

import os

from ..errors import FormatError
from ..motion import Motion
from .acclaim import read_amc
from .bvh import parse_bvh, read_bvh
from .gltf import read_gltf

PathLike = str | os.PathLike

#: The suffixes :func:`read_motion` reads, lower case.
MOTION_SUFFIXES: tuple[str, ...] = (".bvh", ".amc", ".glb", ".gltf")


def motion_suffix(path: PathLike) -> str:
    """The lower-case suffix of ``path`` if kinema reads motions from such files; else :class:`FormatError`."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in MOTION_SUFFIXES:
        raise FormatError(f"{os.fspath(path)}: expected a motion file ending in {', '.join(MOTION_SUFFIXES)}")
    return ext


def read_motion(
    path: PathLike,
    *,
    offsets: str = "replace",
    strict: bool = False,
    asf: PathLike | None = None,
    amc_fps: float | None = None,
) -> Motion:
    """The motion in ``path``, read by the reader its suffix names.

    ``offsets`` and ``strict`` are :func:`~kinema.io.bvh.read_bvh`'s, for BVH files. For an Acclaim
    ``.amc``, ``asf`` names its skeleton (default: found beside it, :func:`~kinema.io.acclaim.find_asf`)
    and ``amc_fps`` is its frame rate, which AMC files do not store (``None``: the rate kinema's writer
    states in the file, else 120, the CMU database's). glTF
    files (``.glb``, ``.gltf``) are read by :func:`~kinema.io.gltf.read_gltf` (their first animation).
    """
    ext = motion_suffix(path)
    if ext == ".amc":
        return read_amc(path, asf, fps=amc_fps)
    if ext in (".glb", ".gltf"):
        return read_gltf(path)
    return read_bvh(path, offsets=offsets, strict=strict)


def parse_motion(
    data: bytes, path: PathLike, *, source: str | None = None, offsets: str = "replace", strict: bool = False
) -> Motion:
    """The motion of the file ``path`` whose bytes ``data`` were read already (a batch hashes them).

    A BVH file is parsed from ``data``, its messages naming ``source`` (default ``path``); another
    format is read from ``path`` by its reader, since what it needs may lie beside it (a glTF file's
    buffers, an AMC file's skeleton), and its messages name ``path``.
    """
    if motion_suffix(path) == ".bvh":
        return parse_bvh(data, source=source or os.fspath(path), offsets=offsets, strict=strict)
    return read_motion(path, offsets=offsets, strict=strict)
