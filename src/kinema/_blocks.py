"""kinema's one thread policy: long motions are worked on in blocks of frames, on one shared pool.

NumPy releases the GIL inside its array loops, so threads that each take a block of
frames run in parallel, and blocks small enough to stay in cache are faster even on
one thread. This is a loop over blocks, never over frames.

The pool is created on first use with one thread per CPU this process may use (its
CPU affinity and any cgroup CPU quota, not the machine's core count). The environment
variable ``KINEMA_THREADS`` or :func:`set_threads` changes that number; ``1`` turns the
threads off and every block runs in the calling thread. Work submitted from inside a
pool thread runs in that thread, so nested calls never wait on the pool they run in;
:func:`in_this_thread` does the same for a task on another engine's threads (a Dask worker's).
kinema never forks. It starts processes (always with ``spawn``) only where a caller asks for
workers: :mod:`kinema.datasets`' process pool for a batch over many files, and PPO's environment
workers (``envs`` > 1). SAMCON's ``workers`` are threads of its own call (MuJoCo releases the GIL).
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np
import numpy.typing as npt

BLOCK = 2048  # frames per block: the arrays of one block stay in cache
T = TypeVar("T")

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_threads = 0
_threads: int | None = None  # None: from KINEMA_THREADS or the CPUs this process may use
_worker = threading.local()


@functools.cache
def available_cpus() -> int:
    """CPUs this process may run on: its affinity mask, capped by a cgroup CPU quota.

    Read once, when kinema first needs it (and again in a forked child).
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    quota = _cgroup_quota()
    if quota is not None:
        cpus = min(cpus, max(1, math.ceil(quota)))
    return max(1, cpus)


def _cgroup_quota() -> float | None:
    """The cgroup CPU limit in CPUs (cgroup v2 ``cpu.max`` or v1 ``cfs_quota_us``), or None."""
    try:
        with open("/sys/fs/cgroup/cpu.max") as f:
            quota, period = f.read().split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        pass
    try:
        with open("/sys/fs/cgroup/cpu/cpu.cfs_quota_us") as f:
            quota_us = int(f.read())
        with open("/sys/fs/cgroup/cpu/cpu.cfs_period_us") as f:
            period_us = int(f.read())
        return None if quota_us <= 0 or period_us <= 0 else quota_us / period_us
    except (OSError, ValueError):
        return None


def get_threads() -> int:
    """Threads kinema works with: :func:`set_threads`, else ``KINEMA_THREADS``, else :func:`available_cpus`."""
    if _threads is not None:
        return _threads
    env = os.environ.get("KINEMA_THREADS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            raise ValueError(f"KINEMA_THREADS must be a whole number of threads, got {env!r}") from None
    return available_cpus()


def set_threads(threads: int | None) -> None:
    """Use ``threads`` threads for block work from now on (``1``: none; ``None``: the default).

    The shared pool is replaced; work already running on the old one finishes there.
    """
    global _threads, _pool
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads must be a whole number >= 1 or None, got {threads!r}")
    with _lock:
        _threads = threads
        old, _pool = _pool, None
    if old is not None:
        old.shutdown(wait=False)


def _mark_worker() -> None:
    _worker.active = True


@contextlib.contextmanager
def in_this_thread() -> Iterator[None]:
    """Block work started in this thread runs in this thread while the ``with`` block runs.

    For code that is itself one of many parallel tasks on threads kinema does not own (a Dask
    worker's): the shared pool would put more threads on the CPUs than there are.
    """
    was = getattr(_worker, "active", False)
    _worker.active = True
    try:
        yield
    finally:
        _worker.active = was


def _shared_pool(threads: int) -> ThreadPoolExecutor:
    global _pool, _pool_threads
    with _lock:
        if _pool is None or _pool_threads != threads:
            old = _pool
            _pool = ThreadPoolExecutor(threads, thread_name_prefix="kinema", initializer=_mark_worker)
            _pool_threads = threads
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def _forget_pool_in_child() -> None:  # a forked child has no pool threads: start afresh
    global _pool, _lock
    _pool, _lock = None, threading.Lock()
    available_cpus.cache_clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_in_child)


def spans(frames: int, block: int = BLOCK) -> list[tuple[int, int]]:
    """``(start, stop)`` of consecutive blocks covering ``frames``."""
    return [(s, min(s + block, frames)) for s in range(0, frames, block)]


def map_blocks(fn: Callable[[int, int], T], frames: int, block: int = BLOCK) -> Iterator[T]:
    """``fn(start, stop)`` for the blocks of :func:`spans`, results in order, on the shared pool.

    Every block is submitted at once; each result is there as soon as its block is done, so
    a caller can use it (write it out) while later blocks still run.
    """
    spans_ = spans(frames, block)
    if len(spans_) < 2 or getattr(_worker, "active", False):  # one block: no pool to ask about
        return iter([fn(a, b) for a, b in spans_])
    threads = min(len(spans_), get_threads())
    if threads < 2:
        return iter([fn(a, b) for a, b in spans_])
    return _shared_pool(get_threads()).map(lambda span: fn(*span), spans_)


class Scratch:
    """Work arrays that each thread reuses from block to block, for one call's blocks.

    Every block of a long motion needs the same temporaries. Allocated afresh for each
    block, megabytes a block go back to the kernel when freed (glibc returns large free
    memory) and come back as page faults on the next; here each thread allocates its
    arrays once and later blocks write over them. Made per call, never shared between
    calls: the arrays go with the object. Contents are whatever the last block left.
    """

    def __init__(self) -> None:
        self._local = threading.local()

    def array(self, name: str, shape: tuple[int, ...], dtype: npt.DTypeLike = np.float64) -> np.ndarray:
        """A C-contiguous array ``shape`` of ``dtype`` for this thread, its memory reused under ``name``."""
        buffers = self._local.__dict__  # this thread's own attributes: name -> (bytes, last view)
        raw, last = buffers.get(name, (None, None))
        if last is not None and last.shape == shape and last.dtype == dtype:
            return last  # the same block size as last time (every block but the last)
        size = math.prod(shape) * np.dtype(dtype).itemsize
        if raw is None or raw.size < size:
            raw = np.empty(size, np.uint8)
        view = raw[:size].view(dtype).reshape(shape)
        buffers[name] = (raw, view)
        return view


def by_blocks(fn: Callable[..., np.ndarray], *arrays: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """``fn(*arrays)`` for a function that works frame by frame (axis 0), computed in blocks."""
    frames = len(arrays[0])
    if frames <= block:
        return fn(*arrays)
    return np.concatenate(list(map_blocks(lambda a, b: fn(*(x[a:b] for x in arrays)), frames, block)))
