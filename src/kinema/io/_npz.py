"""NPZ files that are the same bytes every time, with members that can be memory-mapped.

For arrays written in pieces (a dataset larger than memory), in parallel, and mapped in place.
The ZIP structure is written here (PKWARE's APPNOTE: local headers, central directory, ZIP64
records for members or files past 2 GiB), so that a member's place in the file is known before
its bytes are: :func:`plan` lays the members out, and their data can then be written by several
processes at once (:func:`write_member`) before :func:`finish` writes the headers with their
CRCs. :func:`write_arrays` does all three in order. A member copied together from other files'
arrays gets its CRC from theirs (:func:`crc32_combine`, zlib's algorithm): its bytes are never
read back, and :func:`write_member` copies them inside the kernel where it can
(``copy_file_range``; on NFS 4.2 the server copies them itself).

Every member is stored uncompressed, dated 1980-01-01 00:00 (the earliest a ZIP entry can hold;
also what ``zipfile`` gives the members ``numpy.savez`` writes), with fixed permissions, in the
order given; its array data starts on a 64-byte boundary of the file (the local header is padded
with an alignment extra field, as Android's zipalign does), so :func:`npz_members` can say where
each array lies and a reader can map it with ``numpy.memmap``. ``numpy.load``, ``zipfile`` and
``unzip`` read these files as any other NPZ.
"""

from __future__ import annotations

import errno
import io
import math
import os
import re
import struct
import zipfile
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import BinaryIO

import numpy as np

from ._output import output_path

ALIGN = 64  # array data starts at a multiple of this many bytes from the start of the file
FIXED_DATE = (1980, 1, 1, 0, 0, 0)
ZIP64_LIMIT = (1 << 31) - 1  # sizes and offsets past this get ZIP64 fields (zipfile's own limit)
_DOS_DATE, _DOS_TIME = (0 << 9) | (1 << 5) | 1, 0  # 1980-01-01 00:00:00
_VERSION, _VERSION_ZIP64 = 20, 45  # "version needed to extract": 2.0, and 4.5 for ZIP64
_MADE_BY = (3 << 8) | _VERSION_ZIP64  # Unix, spec 4.5
_ATTRIBUTES = 0o100644 << 16  # a regular file, rw-r--r--
_ALIGN_EXTRA_ID = 0xD935  # zipalign's extra field: 2 bytes of alignment, then padding
_LOCAL = struct.Struct("<IHHHHHIIIHH")  # 30 bytes
_CENTRAL = struct.Struct("<IHHHHHHIIIHHHHHII")  # 46 bytes
_END = struct.Struct("<IHHHHIIH")  # 22 bytes
_END64 = struct.Struct("<IQHHIIQQQQ")  # 56 bytes
_LOCATOR64 = struct.Struct("<IIQI")  # 20 bytes
_COPY = 1 << 20  # bytes copied at a time


@dataclass(frozen=True)
class Streamed:
    """An array written in pieces: ``chunks``, one after another, are the bytes of the ``shape``
    array of ``dtype`` in C order (for example clips concatenated along their first axis); each is
    an array (converted to ``dtype``) or raw bytes (``bytes``, ``bytearray``, ``memoryview``)."""

    dtype: np.dtype
    shape: tuple[int, ...]
    chunks: Iterable[np.ndarray | bytes | bytearray | memoryview]


def npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    """The ``.npy`` header (magic, version, dict, padding) of a C-ordered array."""
    header = {"descr": np.lib.format.dtype_to_descr(np.dtype(dtype)), "fortran_order": False, "shape": tuple(shape)}
    out = io.BytesIO()
    try:
        np.lib.format.write_array_header_1_0(out, header)
    except ValueError:  # a header longer than 65535 bytes (a huge structured dtype)
        out = io.BytesIO()
        np.lib.format.write_array_header_2_0(out, header)
    return out.getvalue()


# CRC-32 arithmetic (as zlib's crc32_combine, which Python's zlib module does not expose): a CRC is
# a polynomial over GF(2), bit-reflected (bit 31 is x^0), and n more bytes after a piece multiply its
# CRC by x^(8n) modulo the CRC polynomial; so the CRC of pieces one after another follows from theirs
_CRC_POLY = 0xEDB88320


def _multmodp(a: int, b: np.ndarray | int) -> np.ndarray | int:
    """``a * b`` modulo the CRC polynomial, for one ``a`` and one or many ``b`` (uint64)."""
    out = b ^ b  # zero, of b's kind
    m = 1 << 31
    while m:
        if a & m:
            out ^= b
        b = (b >> 1) ^ (_CRC_POLY * (b & 1))  # times x
        m >>= 1
    return out


_X2N = [1 << 30]  # x^(2^k): x^1, x^2, x^4, ...; x^(2^32) is x^(2^0) again, x's order being 2^32 - 1
for _ in range(31):
    _X2N.append(int(_multmodp(_X2N[-1], _X2N[-1])))


@lru_cache(maxsize=1)
def _x2n_tables() -> np.ndarray:
    """``(32, 4, 256)``: ``x^(2^k)`` times each byte value at each of a CRC's four byte places, for
    every ``k``; the product is linear in the other factor, so it is the xor of its four bytes' entries.
    Each byte place's table is the xors of its eight one-bit products (one :func:`_multmodp` pass for all)."""
    a = np.array(_X2N, dtype=np.uint64)[:, None]  # (32 k, 1)
    b = np.uint64(1) << np.arange(32, dtype=np.uint64)[None, :]  # one-bit values; byte place j's: bits 8j..8j+7
    one_bit = np.zeros((32, 32), dtype=np.uint64)  # a * b, as _multmodp, for every pair at once
    for m in range(31, -1, -1):
        one_bit ^= np.where(a & np.uint64(1 << m), b, np.uint64(0))
        b = (b >> np.uint64(1)) ^ (np.uint64(_CRC_POLY) * (b & np.uint64(1)))  # times x
    tables = np.zeros((32, 4, 1), dtype=np.uint64)
    for bit in range(8):  # entries 0 .. 2^bit - 1 known: the next as many have this bit set too
        tables = np.concatenate([tables, tables ^ one_bit[:, bit::8, None]], axis=2)
    return tables


def _times_x2n(k: int, b: np.ndarray) -> np.ndarray:
    """``x^(2^k) * b`` modulo the CRC polynomial for many ``b`` (uint64 below 2^32): four lookups."""
    t = _x2n_tables()[k]
    byte = np.uint64(0xFF)
    return (
        t[0][b & byte] ^ t[1][(b >> np.uint64(8)) & byte] ^ t[2][(b >> np.uint64(16)) & byte] ^ t[3][b >> np.uint64(24)]
    )


def crc32_shift(crcs: np.ndarray | Sequence[int], lengths: np.ndarray | Sequence[int]) -> np.ndarray:
    """Each CRC times ``x^(8 n)``, ``n`` its length: what a piece's CRC becomes when ``n`` bytes follow it,
    before theirs is added (``zlib.crc32(A + B) == crc32_shift([crc32(A)], [len(B)])[0] ^ crc32(B)``)."""
    p = np.array(crcs, dtype=np.uint64).reshape(-1)
    n = np.array(lengths, dtype=np.uint64).reshape(-1)
    k = 3  # 8n = n * 2^3
    while n.any():
        odd = (n & np.uint64(1)).astype(bool)
        if odd.any():
            p[odd] = _times_x2n(k % 32, p[odd])
        n >>= np.uint64(1)
        k += 1
    return p


def crc32_concat(crcs: np.ndarray | Sequence[int], lengths: np.ndarray | Sequence[int]) -> int:
    """The CRC-32 of pieces one after another, from each piece's CRC-32 and length (none of their bytes)."""
    return int(crc32_concat_many(crcs, lengths, [len(lengths)])[0])  # 0 for no pieces


def crc32_concat_many(
    crcs: np.ndarray | Sequence[int], lengths: np.ndarray | Sequence[int], counts: np.ndarray | Sequence[int]
) -> np.ndarray:
    """:func:`crc32_concat` of several runs of pieces at once: the pieces are given one run after
    another, ``counts`` says how many each run has; one CRC per run (0 for a run of none). One
    pass of array arithmetic for every run, however many: a run's cost is its pieces, not a call."""
    n = np.asarray(lengths, dtype=np.uint64).reshape(-1)
    counts = np.asarray(counts, dtype=np.int64).reshape(-1)
    ends = np.cumsum(counts)
    if len(n) != (ends[-1] if len(ends) else 0):
        raise ValueError(f"{len(n)} pieces, but the runs' counts add up to {ends[-1] if len(ends) else 0}")
    out = np.zeros(len(counts), dtype=np.uint64)
    if not len(n):
        return out
    total = np.cumsum(n)  # the bytes after a piece, in its run: its run's total to there minus its own
    after = total[np.repeat(ends - 1, counts)] - total
    shifted = crc32_shift(crcs, after)
    filled = counts > 0
    out[filled] = np.bitwise_xor.reduceat(shifted, (ends - counts)[filled])
    return out


@dataclass(frozen=True)
class Entry:
    """Where one member goes: its local header at ``offset``, its ``.npy`` header, then ``nbytes`` of data."""

    name: str  # the array's name (the member is name + ".npy")
    npy: bytes
    nbytes: int
    offset: int
    zip64: bool
    pad: int

    @property
    def filename(self) -> bytes:
        return (self.name + ".npy").encode("utf-8")

    @property
    def size(self) -> int:
        """The member's bytes: the ``.npy`` header and the data."""
        return len(self.npy) + self.nbytes

    def extra(self) -> bytes:
        align = struct.pack("<HHH", _ALIGN_EXTRA_ID, 2 + self.pad, ALIGN) + b"\0" * self.pad
        return align + (struct.pack("<HHQQ", 1, 16, self.size, self.size) if self.zip64 else b"")

    @property
    def npy_offset(self) -> int:
        """Where the ``.npy`` header starts (right after the local header)."""
        return self.offset + _LOCAL.size + len(self.filename) + len(self.extra())

    @property
    def data_offset(self) -> int:
        return self.npy_offset + len(self.npy)

    @property
    def end(self) -> int:
        return self.data_offset + self.nbytes

    def local_header(self, crc: int) -> bytes:
        size = 0xFFFFFFFF if self.zip64 else self.size
        flags = 0x800 if not self.filename.isascii() else 0  # UTF-8 names
        version = _VERSION_ZIP64 if self.zip64 else _VERSION
        fixed = _LOCAL.pack(
            0x04034B50, version, flags, 0, _DOS_TIME, _DOS_DATE, crc, size, size, len(self.filename), len(self.extra())
        )
        return fixed + self.filename + self.extra()


def plan(members: Sequence[tuple[str, np.dtype, tuple[int, ...]]]) -> list[Entry]:
    """Lay out members ``(name, dtype, shape)`` one after another, each array's data aligned."""
    entries: list[Entry] = []
    offset = 0
    for name, dtype, shape in members:
        dtype = np.dtype(dtype)
        if dtype.hasobject:
            raise ValueError("object arrays cannot be written (they would need pickle)")
        header = npy_header(dtype, tuple(shape))
        nbytes = math.prod(shape) * dtype.itemsize
        zip64 = len(header) + nbytes > ZIP64_LIMIT or offset > ZIP64_LIMIT
        fixed = _LOCAL.size + len((name + ".npy").encode("utf-8")) + 6 + (20 if zip64 else 0)
        pad = -(offset + fixed + len(header)) % ALIGN
        entry = Entry(name, header, nbytes, offset, zip64, pad)
        entries.append(entry)
        offset = entry.end
    return entries


def write_data(f: BinaryIO, entry: Entry, chunks: Iterable[np.ndarray | bytes | bytearray | memoryview]) -> int:
    """Write ``entry``'s ``.npy`` header and data at its place in ``f``; the member's CRC-32."""
    f.seek(entry.npy_offset)
    f.write(entry.npy)
    crc = zlib.crc32(entry.npy)
    written = 0
    for chunk in chunks:
        if isinstance(chunk, np.ndarray):
            view = np.ascontiguousarray(chunk).reshape(-1).data.cast("B")
        else:
            view = memoryview(chunk).cast("B")
        f.write(view)
        crc = zlib.crc32(view, crc)
        written += view.nbytes
    if written != entry.nbytes:
        raise ValueError(f"member {entry.name!r}: its chunks hold {written} bytes, its shape needs {entry.nbytes}")
    return crc


def write_member(path: str | os.PathLike, entry: Entry, sources: Sequence[tuple[str, int, int]]) -> None:
    """Write ``entry``'s ``.npy`` header into the file at ``path`` (made by :func:`allocate`) and copy its
    data from ``sources``, ``(file, offset, nbytes)`` one after another. Processes may write different
    members of one file at once. The bytes are copied inside the kernel where it can (never through
    this process's memory) and not read: the member's CRC comes from the sources' (:func:`crc32_concat`)."""
    with open(path, "r+b", buffering=0) as f:
        f.seek(entry.npy_offset)
        f.write(entry.npy)
        at = entry.data_offset
        for source, offset, nbytes in sources:
            with open(source, "rb", buffering=0) as src:
                _copy_range(src, f, offset, at, nbytes)
            at += nbytes
        if at != entry.end:
            raise ValueError(
                f"member {entry.name!r}: its sources hold {at - entry.data_offset} bytes, not {entry.nbytes}"
            )


def _copy_range(src: io.FileIO, dst: io.FileIO, offset: int, at: int, nbytes: int) -> None:
    """``nbytes`` of ``src`` from ``offset`` to ``dst`` at ``at``: ``copy_file_range`` where there is one
    (Linux; on NFS 4.2 the server copies), else through one small buffer."""
    kernel = getattr(os, "copy_file_range", None)
    while nbytes and kernel is not None:
        try:
            got = kernel(src.fileno(), dst.fileno(), nbytes, offset, at)
        except OSError as exc:
            if exc.errno not in (errno.EXDEV, errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, errno.EPERM):
                raise
            kernel = None  # this pair of file systems cannot: copy it here
            break
        if not got:
            raise OSError(errno.EIO, f"ends before its {nbytes} bytes at {offset}", src.name)
        offset, at, nbytes = offset + got, at + got, nbytes - got
    src.seek(offset)
    dst.seek(at)
    buffer = memoryview(bytearray(min(nbytes, _COPY)))
    while nbytes:
        got = src.readinto(buffer[: min(nbytes, _COPY)])
        if not got:
            raise OSError(errno.EIO, f"ends before its {nbytes} bytes at {offset}", src.name)
        dst.write(buffer[:got])
        offset, nbytes = offset + got, nbytes - got


def allocate(path: str | os.PathLike, entries: Sequence[Entry]) -> None:
    """Make ``path`` as long as the members will make it (the central directory follows)."""
    with open(path, "wb") as f:
        f.truncate(entries[-1].end if entries else 0)


def finish(f: BinaryIO, entries: Sequence[Entry], crcs: Sequence[int]) -> None:
    """Write every member's local header (now that its CRC is known) and the central directory."""
    for entry, crc in zip(entries, crcs):
        f.seek(entry.offset)
        f.write(entry.local_header(crc))
    start = entries[-1].end if entries else 0
    f.seek(start)
    directory = bytearray()
    for entry, crc in zip(entries, crcs):
        far = entry.zip64 or entry.offset > ZIP64_LIMIT
        size = 0xFFFFFFFF if far else entry.size
        offset = 0xFFFFFFFF if far else entry.offset
        extra = struct.pack("<HHQQQ", 1, 24, entry.size, entry.size, entry.offset) if far else b""
        flags = 0x800 if not entry.filename.isascii() else 0
        version = _VERSION_ZIP64 if far else _VERSION
        directory += _CENTRAL.pack(
            0x02014B50, _MADE_BY, version, flags, 0, _DOS_TIME, _DOS_DATE, crc, size, size,
            len(entry.filename), len(extra), 0, 0, 0, _ATTRIBUTES, offset,
        )  # fmt: skip
        directory += entry.filename + extra
    count, length = len(entries), len(directory)
    if count >= 0xFFFF or length > ZIP64_LIMIT or start > ZIP64_LIMIT:
        end64 = start + length
        directory += _END64.pack(0x06064B50, 44, _MADE_BY, _VERSION_ZIP64, 0, 0, count, count, length, start)
        directory += _LOCATOR64.pack(0x07064B50, 0, end64, 1)
        directory += _END.pack(0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
    else:
        directory += _END.pack(0x06054B50, 0, 0, count, count, length, start, 0)
    f.write(directory)
    f.truncate()


def _as_member(value: np.ndarray | Streamed) -> Streamed:
    if isinstance(value, Streamed):
        return value
    array = np.asarray(value)
    return Streamed(array.dtype, array.shape, [array])


def write_arrays(file: str | os.PathLike | BinaryIO, members: Mapping[str, np.ndarray | Streamed]) -> dict[str, Member]:
    """Write ``members`` (name -> array) as an NPZ file: ``name.npy`` entries in the order given;
    where each array lies in it (what :func:`npz_members` would read back).

    ``file`` is a path (written whole or not at all) or a seekable binary file. The bytes
    depend only on the names, dtypes, shapes and values: never on the time, the machine or
    the platform. This is kinema's one NPZ writer.
    """
    streamed = {name: _as_member(value) for name, value in members.items()}
    entries = plan([(name, m.dtype, m.shape) for name, m in streamed.items()])

    def write(f: BinaryIO) -> dict[str, Member]:
        base = f.tell()
        if base:  # a file that already holds something: lay out from where it stands
            raise ValueError("write_arrays writes a whole file: give it an empty one")
        crcs = []
        for entry, member in zip(entries, streamed.values()):
            chunks = (
                (np.ascontiguousarray(c, dtype=member.dtype) if isinstance(c, np.ndarray) else c) for c in member.chunks
            )
            crcs.append(write_data(f, entry, chunks))
        finish(f, entries, crcs)
        return {
            e.name: Member(e.data_offset, m.dtype, m.shape, False, crc, zlib.crc32(e.npy))
            for e, m, crc in zip(entries, streamed.values(), crcs)
        }

    if isinstance(file, (str, os.PathLike)):
        with output_path(file) as tmp, open(tmp, "wb") as f:  # whole or not at all
            return write(f)
    return write(file)


@dataclass(frozen=True)
class Member:
    """Where one array of an NPZ file lies: its data ``offset`` from the start of the file; and the
    CRC-32 of the member (its ``.npy`` header and data, as the ZIP records it) and of the header."""

    offset: int
    dtype: np.dtype
    shape: tuple[int, ...]
    fortran_order: bool
    crc: int = 0
    header_crc: int = 0

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * self.dtype.itemsize  # exact Python ints (no int64 overflow either)


def read_members(path: str | os.PathLike, what: str, error: type[Exception]) -> dict[str, np.ndarray]:
    """Every member of the ``.npz`` at ``path``, read with ``allow_pickle=False``: reading a file someone
    shared never runs code. A file that is missing, unreadable, not an ``.npz``, damaged or holding
    pickled objects is one ``error`` line, ``PATH: not a WHAT (why)`` (or ``PATH: cannot read: ...``)."""
    name = os.fspath(path)
    if not os.path.isfile(name):
        raise error(f"{name}: cannot read: no such file")
    if not zipfile.is_zipfile(name):
        with open(name, "rb") as f:
            single = f.read(6) == b"\x93NUMPY"
        why = "a single .npy array, not an .npz archive of arrays by name" if single else "not an .npz archive"
        raise error(f"{name}: not a {what} ({why})")
    try:
        with np.load(name, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except OSError as exc:
        raise error(f"{name}: cannot read: {exc.strerror or exc}") from None
    except (ValueError, EOFError, zipfile.BadZipFile) as exc:
        why = "an object array: pickles are never loaded" if "pickle" in str(exc) else "a damaged .npz archive"
    raise error(f"{name}: not a {what} ({why})")


def npz_members(path: str | os.PathLike) -> dict[str, Member]:
    """The arrays of an NPZ file by name (``.npy`` dropped), where their data lies, and their CRCs.

    Raises ``ValueError`` for a member that is compressed (it cannot be mapped; ``numpy.load``
    still reads it) or is not an ``.npy`` array.
    """
    out = {}
    with open(path, "rb") as f, zipfile.ZipFile(f) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                raise ValueError(f"{os.fspath(path)}: member {info.filename!r} is not a .npy array")
            if info.compress_type != zipfile.ZIP_STORED:
                raise ValueError(f"{os.fspath(path)}: member {info.filename!r} is compressed and cannot be mapped")
            f.seek(info.header_offset)
            fields = _LOCAL.unpack(f.read(_LOCAL.size))
            start = info.header_offset + _LOCAL.size + fields[-2] + fields[-1]
            f.seek(start)
            member = _read_npy_header(f, start)
            f.seek(start)
            header_crc = zlib.crc32(f.read(member.offset - start))
            out[info.filename[: -len(".npy")]] = replace(member, crc=info.CRC, header_crc=header_crc)
    return out


# the header numpy writes for a plain array (what write_arrays writes): read without numpy's literal parser
_PLAIN_HEADER = re.compile(
    rb"\{'descr': '([<>|=][a-zA-Z]\d+)', 'fortran_order': (True|False), 'shape': \(([\d, ]*)\), \} *\n"
)


def _read_npy_header(f: BinaryIO, start: int) -> Member:
    """The array an ``.npy`` member holds, from its header at ``start`` (``f`` positioned there)."""
    head = f.read(10)
    if head[:6] == b"\x93NUMPY" and head[6] == 1:
        length = struct.unpack("<H", head[8:10])[0]
        match = _PLAIN_HEADER.fullmatch(f.read(length))
        if match:
            shape = tuple(int(n) for n in match.group(3).split(b",") if n.strip())
            return Member(start + 10 + length, np.dtype(match.group(1).decode()), shape, match.group(2) == b"True")
    f.seek(start)
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    else:
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    return Member(f.tell(), dtype, tuple(shape), bool(fortran))
