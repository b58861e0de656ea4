"""Reading a dataset for training without holding it in memory: its arrays mapped from the file.

A batch writes ``dataset.npz`` with every member stored uncompressed and its data aligned
(:mod:`kinema.io._npz`), so :func:`read_dataset` maps each array straight from the file
(``numpy.memmap``, read-only): opening costs nothing, a slice reads only its pages, and many
training processes share one copy in the page cache. The same file is an ordinary NPZ for
``numpy.load``, or for anyone without kinema. Why one NPZ rather than a folder of ``.npy``
files: one file to copy, checksum and version, that any NumPy opens, and no half-written folder
when a batch is stopped (it is written whole or not at all, like every kinema output).
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..io._npz import Member, npz_members
from .combined import DATASET
from .features import FEATURES as _FRAME_ARRAYS


def read_dataset(path: str | os.PathLike) -> Dataset:
    """The dataset at ``path``, memory-mapped: a ``dataset.npz``, a batch's output folder (its one
    dataset), or one clip's ``.npz``. Nothing is read but the file's directory until an array is used."""
    path = Path(path)
    if path.is_dir():
        candidates = sorted(path.glob("dataset*.npz"))
        if (path / DATASET).is_file():
            path = path / DATASET
        elif len(candidates) == 1:
            path = candidates[0]
        elif candidates:
            names = ", ".join(c.name for c in candidates)
            raise DatasetError(f"{path}: holds one dataset per skeleton ({names}): read one of them")
        else:
            raise DatasetError(f"{path}: no dataset.npz here (run kinema batch features first)")
    try:
        members = npz_members(path)
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise DatasetError(f"{path}: not a dataset: {exc}") from None
    return Dataset(path, members)


class Dataset(Mapping[str, np.ndarray]):
    """A combined dataset's arrays by name, each memory-mapped read-only; and its clips (made by
    :func:`read_dataset`).

    ``ds["positions"]`` is ``(total frames, J, 3)``; ``ds.clip(i)`` gives clip ``i``'s frames of
    every per-frame array (views into the map); ``ds.names`` the clip names. Works for a single
    clip's ``.npz`` as well (one clip, no ``clip_start``).
    """

    def __init__(self, path: Path, members: dict[str, Member]) -> None:
        self.path = path
        self._members = members
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            try:
                info = self._members[name]
            except KeyError:
                raise KeyError(f"{name!r}: not in {self.path.name} (it has {', '.join(self._members)})") from None
            if info.shape == ():
                self._cache[name] = np.load(self.path)[name]
            else:
                self._cache[name] = np.memmap(
                    self.path,
                    dtype=info.dtype,
                    mode="r",
                    offset=info.offset,
                    shape=info.shape,
                    order="F" if info.fortran_order else "C",
                )
        return self._cache[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._members)

    def __len__(self) -> int:
        return len(self._members)

    @property
    def clip_start(self) -> np.ndarray:
        """``(N + 1,)``: clip ``i`` is frames ``clip_start[i]:clip_start[i + 1]``."""
        if "clip_start" in self._members:
            return np.asarray(self["clip_start"])
        frames = next((self._members[k].shape[0] for k in self._members if k in _FRAME_ARRAYS), 0)
        return np.array([0, frames], dtype=np.int64)

    @property
    def names(self) -> list[str]:
        """The clips' names (their paths, ``+tag`` for augmented copies)."""
        if "clip_names" in self._members:
            return [str(n) for n in self["clip_names"]]
        return [self.path.stem]

    @property
    def num_clips(self) -> int:
        return len(self.clip_start) - 1

    @property
    def frame_arrays(self) -> list[str]:
        """The names of the per-frame arrays (those concatenated along frames)."""
        return [k for k in self._members if k in _FRAME_ARRAYS]

    def clip(self, i: int) -> dict[str, np.ndarray]:
        """Clip ``i``'s frames of every per-frame array, and its ``fps``."""
        start, stop = self.clip_start[i], self.clip_start[i + 1]
        out = {k: self[k][start:stop] for k in self.frame_arrays}
        fps = self["fps"]
        out["fps"] = np.asarray(fps[i] if np.ndim(fps) else fps)
        return out

    def __repr__(self) -> str:
        frames = int(self.clip_start[-1])
        return f"Dataset({str(self.path)!r}: {self.num_clips} clips, {frames} frames, {', '.join(self.frame_arrays)})"
