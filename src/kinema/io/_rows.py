"""Fast, exact parsing of the MOTION rows, in one process and one thread.

The rows are read in chunks of whole lines straight into one array, sized for the
rows the file declares (and, should it hold more, for its lines, counted once), so
the text and the array are never held whole at once. Each chunk is parsed with
array arithmetic, all tokens at once (no Python loop over values):

- tokens are the runs of bytes above the space character; every line must hold
  ``channels`` of them or none, and no control character but tab, CR and LF may
  appear (the exact parser splits on nothing else);
- each token's last 8 bytes (16 when some token of the chunk is longer) are
  gathered as one window; the bytes before the token and its sign become digit 0,
  and the decimal point is taken out by moving the digits after it down one byte,
  a 0 coming in on top. The window is then ``M`` (no point) or ``10 * M`` (a
  point), ``M`` the token's digits as an integer, read eight digits at a time with
  the SWAR multiply-and-shift steps and checked to be digits only;
- the value is that integer over ``10**K`` or ``10**(K + 1)``, ``K`` the digits
  after the point. With at most 14 digits the integer is below ``10**14 < 2**52``
  and every power of ten used is exact, so one IEEE division gives the correctly
  rounded value of the decimal: bit for bit what ``float()`` and ``numpy.loadtxt``
  give.

A chunk with anything else (exponents, more than 7 decimals, longer tokens,
``nan``/``inf``, a big-endian machine) is parsed by ``numpy.loadtxt`` instead,
which is exact too. Anything irregular (a bad token, a line with the wrong number
of values) returns None, and the caller's exact row-by-row parser reports it.
"""

from __future__ import annotations

import io
import os
import sys

import numpy as np

CHUNK_BYTES = 1 << 17  # text per chunk: the arrays of a chunk stay in cache
_PAD = 16  # spaces before and after a chunk in its buffer, so every window is inside it

_U = np.uint64
_ZEROS = _U(0x3030303030303030)  # '0' in every byte
_POINT = _U(0x1E1E1E1E1E1E1E1E)  # '.' ^ '0' in every byte
_LOW7, _HIGH = _U(0x7F7F7F7F7F7F7F7F), _U(0x8080808080808080)
_NOT_DIGIT = _U(0x7676767676767676)  # + this sets a byte's high bit unless it is 0..9
_AFTER = _U(0x0807060504030201)  # the top byte of (1 << 8j) * this is 8 - j
_M2, _M3 = _U(0x00FF00FF00FF00FF), _U(0x0000FFFF0000FFFF)
_K1, _K2, _K3 = _U(10 * 256 + 1), _U(100 * 65536 + 1), _U(10000 * 2**32 + 1)
_S7, _S8, _S16, _S32 = _U(7), _U(8), _U(16), _U(32)
_E8 = _U(10**8)
_FLOAT_MAGIC = _U(0x4330000000000000)  # the bits of 2**52: integers below it become doubles exactly
_MAX_LENGTH = 14  # token bytes after the sign: 14 digits, or 13 and a point times 10, stay below 2**52


def _keep_masks(words: int) -> np.ndarray:
    """``[length] -> words``: keep the last ``length`` bytes of a window of ``words`` words."""
    size = 8 * words
    masks = np.zeros((size + 1, words), dtype=_U)
    for length in range(size + 1):
        bits = sum(0xFF << (8 * byte) for byte in range(size - length, size))
        masks[length] = [(bits >> (64 * k)) & (2**64 - 1) for k in range(words)]
    return masks


_KEEP = {1: _keep_masks(1), 2: _keep_masks(2)}
_DIVISORS = np.concatenate([10.0 ** np.arange(9), -(10.0 ** np.arange(9))])  # [after + 9 * negative]
_ALLOWED = b"0123456789.+-eEnNaAiIfFtTyY \t\r\n"  # what loadtxt's numbers and our tokens agree on


class RowSource:
    """Where the rows are: the bytes of a file, or the file itself (never read whole).

    Positions count from byte ``skip`` of the file (past a byte order mark).
    """

    def __init__(self, where: bytes | str | os.PathLike, skip: int = 0) -> None:
        self.where, self.skip = where, skip

    @property
    def size(self) -> int:
        whole = len(self.where) if isinstance(self.where, bytes) else os.path.getsize(self.where)
        return whole - self.skip

    def open_at(self, pos: int) -> io.BufferedIOBase:
        stream = io.BytesIO(self.where) if isinstance(self.where, bytes) else open(self.where, "rb")  # noqa: SIM115
        stream.seek(self.skip + pos)
        return stream

    def read(self, start: int) -> bytes:
        """Everything from byte ``start`` on."""
        if isinstance(self.where, bytes):
            return self.where[self.skip + start :]
        with self.open_at(start) as f:
            return f.read()


def _count_lines(source: RowSource, start: int) -> int:
    """Lines from ``start`` on (CRLF, CR and LF each end one), at least 1."""
    lines, last_cr = 1, False
    with source.open_at(start) as f:
        while block := f.read(1 << 20):
            u = np.frombuffer(block, np.uint8)
            cr = u == 13
            lines += int(np.count_nonzero(u == 10)) + int(np.count_nonzero(cr))
            if cr.any():  # a CRLF ends one line, even split between two blocks
                lines -= int(np.count_nonzero(cr[:-1] & (u[1:] == 10))) + int(last_cr and u[0] == 10)
            last_cr = bool(cr[-1])
    return lines


def parse_rows(source: RowSource, start: int, channels: int, expected_rows: int) -> np.ndarray | None:
    """All rows from byte ``start`` on as a ``(rows, channels)`` array, or None when irregular.

    The array is sized for ``expected_rows`` (what the file declares; capped by what its
    size can hold) and, should the file hold more, for its exact count of lines.
    """
    out = _Rows(source, start, channels, expected_rows)
    with source.open_at(start) as stream:
        for buf, n in _chunks(stream):
            if not _parse_chunk(buf, n, channels, out):
                return None
    return out.result()


class _Rows:
    """The result array, filled chunk by chunk."""

    def __init__(self, source: RowSource, start: int, channels: int, expected_rows: int) -> None:
        self.source, self.start, self.channels = source, start, channels
        size = source.size - start
        most = (size + 1) // (2 * channels) + 1  # a row takes at least 2 bytes per value
        self.array = np.empty((max(0, min(expected_rows, most)), channels))
        self.filled = 0  # values written
        self.counted = False

    def space(self, values: int) -> np.ndarray:
        """The next ``values`` places, flat."""
        if self.filled + values > self.array.size and not self.counted:
            # more rows than the file declares: make room for every line there is, once
            self.array.resize((_count_lines(self.source, self.start), self.channels), refcheck=False)
            self.counted = True
        return self.array.reshape(-1)[self.filled : self.filled + values]

    def result(self) -> np.ndarray:
        rows = self.filled // self.channels
        if rows < len(self.array):
            self.array.resize((rows, self.channels), refcheck=False)  # give back what was not used
        return self.array


def _chunks(stream: io.BufferedIOBase):
    """Buffers holding whole lines (at ``_PAD``, with ``_PAD`` spaces on both sides) and their length."""
    size = CHUNK_BYTES
    buf = bytearray(b" " * (size + 2 * _PAD))
    kept = 0  # bytes of an unfinished line carried over to the front
    while True:
        got = stream.readinto(memoryview(buf)[_PAD + kept : _PAD + size])
        end = _PAD + kept + got
        if got == 0:  # end of file: the last line needs no line break
            if kept:
                buf[end : end + _PAD] = b" " * _PAD
                yield buf, kept
            return
        cut = max(buf.rfind(b"\n", _PAD, end), buf.rfind(b"\r", _PAD, end)) + 1
        if cut == 0:
            if end == _PAD + size:  # one line longer than the buffer: make room
                buf.extend(b" " * size)
                size *= 2
            kept = end - _PAD
            continue
        tail = buf[cut:end]
        buf[cut : cut + _PAD] = b" " * _PAD
        yield buf, cut - _PAD
        buf[_PAD : _PAD + len(tail)] = tail
        kept = len(tail)


def _parse_chunk(buf: bytearray, n: int, channels: int, rows: _Rows) -> bool:
    """Parse the ``n`` bytes of whole lines at ``buf[_PAD:]`` into ``rows``; False if irregular."""
    u = np.frombuffer(buf, np.uint8)
    text = u[_PAD - 1 : _PAD + n + 1]  # with one space before and after
    token = text > 32
    bounds = np.flatnonzero(token[1:] != token[:-1])  # where tokens start and end, in text[1:]
    starts, ends = bounds[0::2].copy(), bounds[1::2]
    count = len(starts)
    control = np.flatnonzero(text < 32)
    kinds = text.take(control)
    is_break = (kinds == 10) | (kinds == 13)
    if not (is_break | (kinds == 9)).all():
        return False  # a control character: not a separator for the exact parser
    if not _lines_hold(control[is_break] - 1, starts, channels):
        return False
    if count == 0:
        return True
    out = rows.space(count)
    if len(out) < count:  # cannot happen (every line was counted); guards the writes below
        return False
    if not (sys.byteorder == "little" and _parse_decimals(buf, text, starts, ends, out)):
        chunk = bytes(buf[_PAD : _PAD + n])
        if chunk.translate(None, _ALLOWED):  # a byte whose meaning loadtxt and we might not agree on
            return False
        try:
            values = np.loadtxt(chunk.decode("ascii").splitlines(), dtype=np.float64, comments=None, ndmin=2)
        except ValueError:
            return False
        if values.shape != (count // channels, channels):
            return False
        out[:] = values.reshape(-1)
    rows.filled += count
    return True


def _lines_hold(breaks: np.ndarray, starts: np.ndarray, channels: int) -> bool:
    """Does every line hold ``channels`` tokens or none? (``breaks``: where the lines end)"""
    before = np.searchsorted(starts, breaks)  # tokens before each line break
    if len(before) == 0:
        return len(starts) in (0, channels)
    per_line = before[1:] - before[:-1]
    return bool(
        before[0] in (0, channels)
        and len(starts) - before[-1] in (0, channels)
        and ((per_line == 0) | (per_line == channels)).all()
    )


def _parse_decimals(buf: bytearray, text: np.ndarray, starts: np.ndarray, ends: np.ndarray, out: np.ndarray) -> bool:
    """Plain decimals (``-12.3456``, ``0``, ``.5``) into ``out``; False, writing nothing, for anything else.

    ``starts`` and ``ends`` are where the tokens start and end, counted from ``buf[_PAD]``.
    """
    first = text[1:].take(starts, mode="wrap")
    negative = first == 45
    length = ends - starts
    length -= negative | (first == 43)
    longest = length.max()
    if longest > _MAX_LENGTH:
        return False
    words = 1 if longest <= 8 else 2  # one word holds most files' numbers (CMU's -177.0070)
    windows: np.ndarray = np.ndarray((len(buf) - _PAD,), f"V{8 * words}", buf, _PAD - 8 * words, (1,))
    w = windows.take(ends, mode="wrap").view(_U).reshape(-1, words)  # the token's last bytes
    w ^= _ZEROS  # digits become 0..9, '.' becomes 0x1E
    w &= _KEEP[words].take(length, axis=0, mode="wrap")  # bytes before the token (or its sign): digit 0
    last = w[:, -1].copy()
    # the point: the exact zero-byte test on last ^ '.', then its place
    x = last ^ _POINT
    point = x & _LOW7
    point += _LOW7
    point |= x
    point |= _LOW7
    np.invert(point, out=point)  # 0x80 exactly where the byte is '.'
    point >>= _S7
    if np.count_nonzero(point) != np.count_nonzero(text == 46):
        return False  # a point outside the last word, or two in one token
    if np.any(length.view(_U) <= np.minimum(point, _U(1))):
        return False  # "-", "+", "." alone: no digit
    after = point * _AFTER  # its top byte: 1 + the digits after the point (0 without one)
    # take the point out: the digits after it move down one byte, a 0 comes in on top
    below = point - _U(1)  # bytes before the point (all of them without one)
    below &= last
    point <<= _S8
    np.negative(point, out=point)  # bytes after the point (none without one)
    point &= last
    point >>= _S8
    point |= below
    w[:, -1] = point
    bad = w + _NOT_DIGIT
    bad |= w
    bad &= _HIGH
    if bad.any():
        return False
    w *= _K1  # eight digits per word to one integer: pairs, fours, eights
    w >>= _S8
    w &= _M2
    w *= _K2
    w >>= _S16
    w &= _M3
    w *= _K3
    w >>= _S32
    if words == 2:
        m = w[:, 0] * _E8
        m += w[:, 1]
    else:
        m = w.reshape(-1)
    m |= _FLOAT_MAGIC
    value = m.view(np.float64)
    value -= 2.0**52  # exact: m < 10**14 < 2**52
    which = negative.view(np.uint8) * np.uint8(9)
    which += after.view(np.uint8)[7::8]
    np.divide(value, _DIVISORS.take(which, mode="wrap"), out=out)
    return True
