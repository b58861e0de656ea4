"""Fast, exact text for the MOTION rows: numbers formatted with NumPy, block by block.

Python formats about five million floats a second; a long clip has tens of millions.
Here each block of rows is formatted with array arithmetic (NumPy releases the GIL,
so blocks run on every core), as aligned columns of plain decimals.

Exactness: a value ``a`` is written with ``K`` decimals as the integer
``M = round(a * 10**K)`` with the point put in. When ``M < 2**53`` the reader's
correctly rounded ``M / 10**K`` is what one IEEE division gives here, so checking
``M / 10**K == a`` proves the text reads back as the same double. Each column uses
the smallest ``K <= 9`` for which that holds in the block; blocks where it cannot
hold (values computed in code with 17 significant digits, NaN, huge numbers) are
written with Python's shortest round-trip ``repr`` instead. With a fixed
``precision`` the same arithmetic writes that many decimals and needs no check.

Every array a block needs comes from a :class:`~kinema._blocks.Scratch`, so a thread
formatting block after block reuses the same memory instead of faulting in new pages.
"""

from __future__ import annotations

import numpy as np

from .._blocks import Scratch

_MAX_DECIMALS = 9
_LIMIT = 1e7  # integer parts below this keep M below 2**53 with 9 decimals
_SPACE, _MINUS, _POINT, _NEWLINE, _ZERO = 32, 45, 46, 10, 48
_WHOLE = 8  # bytes of the integer part's field: a sign and up to 7 digits


def _tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Text as integers whose bytes are the characters (little-endian): the four digits of
    0..9999 (``"0042"``), and for the integer field, by ``digits + 8 * negative``, the mask
    that keeps its last ``digits`` bytes and the spaces and sign before them."""
    n = np.arange(10_000)
    four = (np.stack([n // 1000, n // 100 % 10, n // 10 % 10, n % 10], axis=1) + _ZERO).astype(np.uint8)
    keep, lead = np.zeros(16, "<u8"), np.zeros(16, "<u8")
    for negative in (0, 1):
        for digits in range(1, _WHOLE):
            text = bytearray([_SPACE] * (_WHOLE - digits) + [0] * digits)
            text[_WHOLE - digits - 1] = _MINUS if negative else _SPACE
            lead[digits + 8 * negative] = int.from_bytes(text, "little")
            keep[digits + 8 * negative] = int.from_bytes(bytes(_WHOLE - digits) + b"\xff" * digits, "little")
    return four.view("<u4").ravel(), keep, lead


_FOUR_DIGITS, _KEEP, _LEAD = _tables()


def format_block(block: np.ndarray, precision: int | None = None, scratch: Scratch | None = None) -> np.ndarray:
    """Rows of ``block`` (rows, columns) as ASCII text in a uint8 array: values separated by
    spaces, one row per line. ``scratch`` lends the work arrays (a new one when not given)."""
    text = _format_columns(block, precision, Scratch() if scratch is None else scratch)
    return np.frombuffer(_format_repr(block, precision), np.uint8) if text is None else text


def _format_repr(block: np.ndarray, precision: int | None) -> bytes:
    if precision is None:
        # list repr formats every float in its shortest round-trip form, in C
        return (repr(block.tolist())[2:-2].replace("], [", "\n").replace(",", "") + "\n").encode()
    row = " ".join([f"%.{precision}f"] * block.shape[1])
    return ("\n".join([row] * len(block)) % tuple(block.ravel().tolist()) + "\n").encode()


def _exact(a: np.ndarray, scale: np.ndarray | float) -> np.ndarray:
    """Per column: does every value read back exactly from ``round(a * scale) / scale``?"""
    return np.all(np.rint(a * scale) / scale == a, axis=0)


def _scaled(a: np.ndarray, precision: int | None, scratch: Scratch) -> tuple[np.ndarray, np.ndarray] | None:
    """``(m, decimals)``: the decimals of each column and ``m = round(a * 10**decimals)``, all
    the digits as exact integers; with no ``precision``, the smallest exact decimals, or
    None when some column needs more than 9."""
    m = scratch.array("digits", a.shape)
    if precision is not None:
        if precision > _MAX_DECIMALS:
            return None
        decimals = np.full(a.shape[1], int(precision))
        np.multiply(a, 10.0**decimals, out=m)
        np.rint(m, out=m)
        return m, decimals
    sample = a[:16]
    decimals = np.full(a.shape[1], _MAX_DECIMALS)
    for k in range(_MAX_DECIMALS - 1, -1, -1):  # a first guess from a few rows
        decimals = np.where(_exact(sample, 10.0**k), k, decimals)
    scale = 10.0**decimals
    np.multiply(a, scale, out=m)
    np.rint(m, out=m)
    back = scratch.array("read back", a.shape)
    np.divide(m, scale, out=back)
    same = scratch.array("same", a.shape, np.bool_)
    np.equal(back, a, out=same)
    bad = np.flatnonzero(~same.all(axis=0))
    while bad.size:  # columns the guess was short for: one more decimal at a time
        decimals[bad] += 1
        if decimals.max() > _MAX_DECIMALS:
            return None
        scale_bad = 10.0 ** decimals[bad]
        m[:, bad] = m_bad = np.rint(a[:, bad] * scale_bad)
        bad = bad[~np.all(m_bad / scale_bad == a[:, bad], axis=0)]
    return m, decimals


def _format_columns(block: np.ndarray, precision: int | None, scratch: Scratch) -> np.ndarray | None:
    rows, cols = block.shape
    a = scratch.array("abs", (rows, cols))
    np.abs(block, out=a)
    if rows == 0 or not np.max(a) < _LIMIT:  # also refuses NaN and infinity
        return None
    scaled = _scaled(a, precision, scratch)
    if scaled is None:
        return None
    m, decimals = scaled
    most = int(decimals.max())
    frac_width = -(-most // 4) * 4  # the decimals are written four at a time
    whole, frac = _split(a, m, decimals, frac_width, precision is not None, scratch)
    count = scratch.array("count", (rows, cols), np.int64)  # digits of each integer part
    count[...] = 1
    more = scratch.array("more", (rows, cols), np.bool_)
    t = 1
    while t < 7:
        np.greater_equal(whole, 10**t, out=more)
        if not more.any():
            break
        count += more
        t += 1
    negative = scratch.array("negative", (rows, cols), np.bool_)
    np.signbit(block, out=negative)  # -0.0 keeps its sign

    # One uniform field per value, [pad][sign and 7 digits][.][decimals], then each
    # column keeps only the slice its own values need (see `keep` below).
    point = 1 + _WHOLE
    width = point + 1 + frac_width
    buf = scratch.array("text", (rows, cols * width + 1), np.uint8)
    field = buf[:, : cols * width].reshape(rows, cols, width)
    start = point - count.max(axis=0) - np.any(negative, axis=0)  # first character a column needs
    stop = np.where(decimals > 0, point + 1 + decimals, point)
    start[1:] -= 1  # one space before every column but the first
    if not start.all():  # a column keeps the pad before a 7-digit, negative integer part
        field[:, :, 0] = _SPACE
    _write_digits(field[:, :, 1:point], whole, -(-t // 4), scratch)
    _sign_and_spaces(field[:, :, 1:point], count, negative, scratch)
    field[:, :, point] = _POINT
    _write_digits(field[:, :, point + 1 :], frac, frac_width // 4, scratch)
    buf[:, -1] = _NEWLINE
    at = np.arange(width)
    keep = (np.arange(cols)[:, None] * width + at)[(at >= start[:, None]) & (at < stop[:, None])]
    keep = np.append(keep, cols * width)  # and the line break
    return np.take(buf, keep, axis=1)  # a new array: the caller may keep it while this thread goes on


def _split(
    a: np.ndarray, m: np.ndarray, decimals: np.ndarray, frac_width: int, rounded: bool, scratch: Scratch
) -> tuple[np.ndarray, np.ndarray]:
    """Integer parts and decimal digits of ``m / 10**decimals`` as int64, the decimals
    padded with zeros to ``frac_width`` digits.

    When ``m / 10**decimals == a`` holds (exact decimals) the integer part is ``floor(a)``:
    ``a`` is within half an ulp of ``m / 10**decimals``, which is at least ``10**-9`` from an
    integer, more than half an ulp below ``_LIMIT``. A fixed precision rounds, and ``m`` may
    then carry into the next integer. All values are integers below ``2**53``: exact.
    """
    scale = 10.0**decimals
    floor = scratch.array("floor", a.shape)
    np.floor(a, out=floor)
    np.subtract(m, np.multiply(floor, scale, out=a), out=m)  # m is now the decimals (a is spent)
    if rounded:
        carry = scratch.array("carry", a.shape, np.bool_)
        np.greater_equal(m, scale, out=carry)
        floor += carry
        np.subtract(m, scale, out=m, where=carry)
    m *= 10.0 ** (frac_width - decimals)
    whole = scratch.array("whole", a.shape, np.int64)
    frac = scratch.array("frac", a.shape, np.int64)
    np.copyto(whole, floor, casting="unsafe")
    np.copyto(frac, m, casting="unsafe")
    return whole, frac


def _write_digits(field: np.ndarray, x: np.ndarray, chunks: int, scratch: Scratch) -> None:
    """The last ``4 chunks`` decimal digits of ``x`` (int64, destroyed), zero-padded, into the
    end of ``field`` (..., width), four digits at a time from a table."""
    q = scratch.array("quotient", x.shape, np.int64)
    product = scratch.array("product", x.shape, np.int64)
    text = scratch.array("four digits", x.shape, np.uint32)
    end = field.shape[-1]
    for k in range(chunks):
        if k < chunks - 1:  # x becomes its last four digits, q the rest
            np.floor_divide(x, 10_000, out=q)
            x -= np.multiply(q, 10_000, out=product)
        np.take(_FOUR_DIGITS, x, out=text, mode="clip")  # clip: unbuffered (x is below 10**4)
        field[..., end - 4 * k - 4 : end - 4 * k].view("<u4")[..., 0] = text
        x, q = q, x


def _sign_and_spaces(field: np.ndarray, count: np.ndarray, negative: np.ndarray, scratch: Scratch) -> None:
    """Spaces before the last ``count`` digits of each integer field (..., 8), and its '-'."""
    index = scratch.array("lead index", count.shape, np.int64)
    np.multiply(negative, 8, out=index)
    index += count
    word = scratch.array("integer field", count.shape, np.uint64)
    mask = scratch.array("lead mask", count.shape, np.uint64)
    text = field.view("<u8")[..., 0]
    np.copyto(word, text)
    word &= np.take(_KEEP, index, out=mask, mode="clip")  # clip: unbuffered (the indices are valid)
    word |= np.take(_LEAD, index, out=mask, mode="clip")
    text[...] = word
