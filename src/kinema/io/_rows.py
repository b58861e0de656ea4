"""Fast parsing of the MOTION rows: NumPy's C text parser, on both cores for large files.

The rows are parsed with ``numpy.loadtxt`` (C, exact float conversion). NumPy holds
the GIL while it parses, so threads do not help; for a large block on Linux the
first half is parsed in a forked child process while this process parses the
second, and the child sends its rows back through a pipe straight into the result
array. Anything irregular (a bad token, a row of the wrong length, a child that
fails) returns None, and the caller's exact row-by-row parser reports it.
"""

from __future__ import annotations

import io
import os
import struct
import sys
import warnings

import numpy as np

PARALLEL_MIN_BYTES = 4 << 20
_HEADER = struct.Struct("<qq")  # status, rows


def _workers() -> int:
    env = os.environ.get("KINEMA_READ_WORKERS")
    if env and env.strip() in {str(n) for n in range(1, 65)}:
        return max(1, int(env))
    return min(2, os.cpu_count() or 1)


class RowSource:
    """Where the rows are: the bytes of a file, or the file itself (never read whole)."""

    def __init__(self, where: bytes | str | os.PathLike) -> None:
        self.where = where

    @property
    def size(self) -> int:
        return len(self.where) if isinstance(self.where, bytes) else os.path.getsize(self.where)

    def open_at(self, pos: int) -> io.BufferedIOBase:
        stream = io.BytesIO(self.where) if isinstance(self.where, bytes) else open(self.where, "rb")  # noqa: SIM115
        stream.seek(pos)
        return stream

    def read(self, start: int, stop: int | None = None) -> bytes:
        if isinstance(self.where, bytes):
            return self.where[start:stop]
        with self.open_at(start) as f:
            return f.read() if stop is None else f.read(stop - start)

    def find_line_start(self, pos: int) -> int:
        """The start of the first line that begins at or after ``pos`` (0 if none)."""
        with self.open_at(pos) as f:
            window = f.read(1 << 16)
        nl = window.find(b"\n")
        return pos + nl + 1 if nl >= 0 else 0


def _loadtxt(stream: io.BufferedIOBase) -> np.ndarray | None:
    """Rows of a stream from where it stands, or None if NumPy refuses them."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            return np.loadtxt(stream, dtype=np.float64, comments=None, ndmin=2, encoding="latin-1")
    except (ValueError, UserWarning):
        return None


def parse_rows(source: RowSource, start: int, channels: int) -> np.ndarray | None:
    """All rows from byte ``start`` on as a ``(rows, channels)`` array, or None when irregular."""
    if isinstance(source.where, bytes):
        data = source.where
        if data.find(b"\r", start) >= 0 and data.count(b"\r", start) != data.count(b"\r\n", start):
            # lone CRs end lines too; NumPy only knows LF and CRLF (same-length replace)
            source, start = RowSource(data[start:].replace(b"\r", b"\n")), 0
    # (from a file, a lone CR makes NumPy refuse the rows and the exact parser takes over)
    if source.size - start >= PARALLEL_MIN_BYTES and _workers() > 1 and sys.platform.startswith("linux"):
        rows = _parse_in_two_processes(source, start, channels)
    else:
        with source.open_at(start) as stream:
            rows = _loadtxt(stream)
    if rows is None or (rows.size and rows.shape[1] != channels):
        return None
    return rows.reshape(-1, channels)


def _parse_in_two_processes(source: RowSource, start: int, channels: int) -> np.ndarray | None:
    mid = source.find_line_start(start + (source.size - start) // 2)
    if mid <= start:
        with source.open_at(start) as stream:
            return _loadtxt(stream)
    import fcntl  # POSIX only, like fork

    read_fd, write_fd = os.pipe()
    try:  # a larger pipe means fewer trips through the kernel (Linux only; best effort)
        fcntl.fcntl(write_fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
    except OSError:
        pass
    with warnings.catch_warnings():
        # Python 3.12+ warns about fork() in a process with threads; the child only
        # parses numbers and writes to a pipe, touching no lock another thread may hold.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # child: parse the first half, send it, exit without cleanup
        status = 1
        try:
            os.close(read_fd)
            rows = _loadtxt(io.BytesIO(source.read(start, mid)))
            ok = rows is not None and rows.shape[1:] == (channels,)
            _write_all(write_fd, _HEADER.pack(0 if ok else 1, len(rows) if ok else 0))
            if ok:
                _write_all(write_fd, memoryview(np.ascontiguousarray(rows)).cast("B"))
            status = 0
        finally:
            os._exit(status)
    os.close(write_fd)
    reaped = False
    try:
        with source.open_at(mid) as stream:
            second = _loadtxt(stream)
        header = _read_exactly(read_fd, bytearray(_HEADER.size))
        if header is None:
            return None
        status, n_first = _HEADER.unpack(header)
        if status != 0 or second is None or (second.size and second.shape[1] != channels):
            return None
        second = second.reshape(-1, channels)
        out = np.empty((n_first + len(second), channels))
        if _read_exactly(read_fd, memoryview(out[:n_first]).cast("B")) is None:
            return None
        out[n_first:] = second
        os.waitpid(pid, 0)
        reaped = True
        return out
    finally:
        os.close(read_fd)
        if not reaped:
            try:
                os.kill(pid, 9)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass


def _read_exactly(fd: int, buffer: bytearray | memoryview) -> bytearray | memoryview | None:
    """Fill ``buffer`` from ``fd``; None if the other end closed first."""
    view = memoryview(buffer).cast("B")
    got = 0
    while got < len(view):
        n = os.readv(fd, [view[got:]])
        if n == 0:
            return None
        got += n
    return buffer


def _write_all(fd: int, buffer: bytes | memoryview) -> None:
    view = memoryview(buffer)
    while view:
        view = view[os.write(fd, view) :]
