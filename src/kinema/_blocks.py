"""Work on long motions in blocks of frames, on every core.

NumPy releases the GIL inside its array loops, so threads that each take a block
of frames run in parallel, and blocks small enough to stay in cache are faster
even on one core. This is a loop over blocks, never over frames.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np

BLOCK = 2048  # frames per block: the arrays of one block stay in cache
T = TypeVar("T")


def spans(frames: int, block: int = BLOCK) -> list[tuple[int, int]]:
    """``(start, stop)`` of consecutive blocks covering ``frames``."""
    return [(s, min(s + block, frames)) for s in range(0, frames, block)]


def map_blocks(fn: Callable[[int, int], T], frames: int, block: int = BLOCK) -> Iterator[T]:
    """``fn(start, stop)`` for the blocks of :func:`spans`, results in order, run on all cores."""
    spans_ = spans(frames, block)
    workers = min(len(spans_), os.cpu_count() or 1)
    if workers < 2:
        return iter([fn(a, b) for a, b in spans_])
    with ThreadPoolExecutor(workers) as pool:
        return iter(list(pool.map(lambda span: fn(*span), spans_)))


def by_blocks(fn: Callable[..., np.ndarray], *arrays: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """``fn(*arrays)`` for a function that works frame by frame (axis 0), computed in blocks."""
    frames = len(arrays[0])
    if frames <= block:
        return fn(*arrays)
    return np.concatenate(list(map_blocks(lambda a, b: fn(*(x[a:b] for x in arrays)), frames, block)))
