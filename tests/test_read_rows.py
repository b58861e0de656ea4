"""The MOTION rows parser: exact values or a refusal, against ``float()`` and the exact parser's rules.

The fast path (array arithmetic on whole chunks) and its ``loadtxt`` fallback must give
every value bit for bit as ``float()`` does, or refuse (return None: the exact row-by-row
parser then reads the rows or reports what is wrong). They must never accept a text that
parser would reject, and must accept every regular one.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import kinema
from kinema.io import _rows

from .conftest import corpus_file

# the exact parser's rules (kinema.io.bvh): lines end at CRLF, CR or LF; values split on whitespace
_NUMBER = re.compile(rb"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)\Z", re.IGNORECASE)
_LINE_BREAK = re.compile(rb"\r\n|\r|\n")


def expected(text: bytes, channels: int) -> np.ndarray | None:
    """What the rows must read as: every line holds ``channels`` numbers or nothing, else None."""
    values = []
    for line in _LINE_BREAK.split(text):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != channels or not all(_NUMBER.match(f) for f in fields):
            return None
        values.extend(float(f) for f in fields)
    return np.array(values).reshape(-1, channels)


def parse(text: bytes, channels: int, expected_rows: int | None = None) -> np.ndarray | None:
    rows = text.count(b"\n") + 1 if expected_rows is None else expected_rows
    return _rows.parse_rows(_rows.RowSource(text), 0, channels, rows)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit (NaN matches NaN, and -0.0 only matches -0.0)."""
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


def check(text: bytes, channels: int, expected_rows: int | None = None, regular: bool = False) -> None:
    """The parse is right or a refusal; a ``regular`` text (plain numbers, whole rows) is not refused."""
    want = expected(text, channels)
    got = parse(text, channels, expected_rows)
    if got is not None:
        assert want is not None, text
        assert same(got, want), (text, got, want)
    elif regular:
        assert want is None, text


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of a few lines, so lines cross chunk ends and long lines grow the buffer."""
    monkeypatch.setattr(_rows, "CHUNK_BYTES", 64)


digits = st.text("0123456789", min_size=0, max_size=16)
plain = st.builds(
    lambda sign, whole, point, frac: (sign + whole + point + frac).encode(),
    st.sampled_from(["", "-", "+"]),
    digits,
    st.sampled_from(["", "."]),
    digits,
)
odd = st.sampled_from(
    [
        b"1e5",
        b"-2.5E-3",
        b"1e",
        b"nan",
        b"-inf",
        b"Infinity",
        b"1.2.3",
        b"--1",
        b"1-2",
        b"0x10",
        b"1,5",
        b"\xc2\xa0",
        b"\xa01",
        b"1_0",
        b"+",
        b"-",
        b".",
        b"-.",
        b"\x001",
        b"1\x0b2",
        b"\x0c",
        b"9" * 20,
        b"5.",
    ]
)
token = st.one_of(plain.filter(lambda t: t not in (b"", b"-", b"+")), odd, plain)
separator = st.sampled_from([b" ", b"  ", b"\t", b" \t "])
line_end = st.sampled_from([b"\n", b"\r\n", b"\r", b" \n", b"\n\n", b"\t\r\n"])


@st.composite
def row_texts(draw, channels_max=6):
    channels = draw(st.integers(1, channels_max))
    lines = []
    for _ in range(draw(st.integers(0, 8))):
        count = channels if draw(st.integers(0, 9)) else draw(st.integers(0, channels + 1))
        tokens = [draw(token) for _ in range(count)]
        lines.append(draw(separator).join(tokens) if draw(st.booleans()) else b" ".join(tokens))
    ends = [draw(line_end) for _ in lines]
    text = b"".join(line + end for line, end in zip(lines, ends))
    if draw(st.booleans()) and text:
        text = text.rstrip(b"\r\n")  # no line break after the last row
    return text, channels


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row_texts())
def test_rows_read_exactly_or_are_refused(small_chunks, case):
    text, channels = case
    check(text, channels)


@settings(max_examples=300, deadline=None)
@given(row_texts())
def test_rows_in_one_chunk(case):
    text, channels = case
    check(text, channels)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row_texts(), st.booleans())
def test_regular_rows_are_never_refused(small_chunks, case, one_chunk):
    text, channels = case
    if one_chunk:
        _rows.CHUNK_BYTES = 1 << 17
    plain_text = re.sub(rb"[^0-9.+\-\s]|[\x0b\x0c]", b"", text)  # plain numbers, spaces, tabs, line breaks
    check(plain_text, channels, regular=True)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=64), st.integers(0, 9))
def test_printed_floats_read_back_as_float_does(values, decimals):
    # every way a writer prints a number: fixed decimals, shortest repr, %g
    for fmt in (f"%.{decimals}f", "%r", "%.7g", "%.17g"):
        text = " ".join(fmt % v for v in values).encode() + b"\n"
        check(text, len(values), regular=True)


decimal = st.builds(
    lambda sign, whole, frac, point: (sign + whole + (("." + frac) if point else "")).encode(),
    st.sampled_from(["", "-", "+"]),
    st.text("0123456789", min_size=1, max_size=6),
    st.text("0123456789", min_size=0, max_size=6),
    st.booleans(),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(1, 40), st.lists(decimal, min_size=40, max_size=400), st.sampled_from([b"\n", b"\r\n", b"\r"]))
def test_plain_decimals_take_the_array_path(monkeypatch, channels, tokens, end):
    """Up to 13 characters and 6 decimals: parsed by array arithmetic, not by the loadtxt fallback."""
    taken = []
    parse_decimals = _rows._parse_decimals
    monkeypatch.setattr(_rows, "_parse_decimals", lambda *a: taken.append(parse_decimals(*a)) or taken[-1])
    tokens = tokens[: len(tokens) // channels * channels]
    text = end.join(b" ".join(tokens[k : k + channels]) for k in range(0, len(tokens), channels)) + end
    check(text, channels, regular=True)
    assert taken and all(taken)


@pytest.mark.parametrize(
    "fmt, scale", [("%.4f", 999), ("%.0f", 9e7), ("%.6f", 9e4), ("%.7f", 9e5), ("%.1f", 9e11), ("%.0f", 9e13)]
)
def test_short_and_long_numbers_are_exact(monkeypatch, fmt, scale):
    """Numbers of up to 8 characters (one word per value) and of up to 14 (two words)."""
    taken = []
    parse_decimals = _rows._parse_decimals
    monkeypatch.setattr(_rows, "_parse_decimals", lambda *a: taken.append(parse_decimals(*a)) or taken[-1])
    values = np.random.default_rng(len(fmt) + int(scale) % 97).uniform(-scale, scale, (500, 12))
    text = "\n".join(" ".join(fmt % v for v in row) for row in values).encode() + b"\n"
    check(text, 12, regular=True)
    assert taken and all(taken)


def test_edge_tokens():
    tokens = [
        b"-0",
        b"-0.0",
        b"+0",
        b"0.",
        b".0",
        b"-.5",
        b"+.5",
        b"00012.5000",
        b"9999999999999",
        b"99999999999.9",
        b"-1234567.12345",
        b"0.000001",
        b"-0.0000001",
        b"123456.1234567",
        b"1.",
        b"-1.",
        b"12345678901234",
        b"5.1072e-06",
        b"-1.0557e-17",
        b"1E+05",
        b"-0e5",
        b"1.e3",
        b".5e1",
        b"7E0",
        b"2.5e22",
        b"3e-22",
        b"1e-023",
        b"12345678901234e-8",
    ]
    for t in tokens:
        check(t + b"\n", 1, regular=True)
    check(b" ".join(tokens) + b"\n", len(tokens), regular=True)
    bad = [b"-", b"+", b".", b"-.", b"+.", b"1.2.3", b"--1", b"1-2", b"1e", b"e1", b"0x1", b"1\x002"]
    bad += [b"1e+", b"1e-", b"-e5", b".e5", b"1ee5", b"1e5e5", b"1e5.5", b"1.5e+-3"]  # broken exponents
    for t in bad:
        assert parse(t + b"\n", 1) is None, t


def test_every_value_of_a_real_clip(corpus):
    data = corpus_file("cmu_06_13.bvh").read_bytes()
    body = data[data.index(b"\n", data.index(b"Frame Time")) + 1 :]
    check(body, 96, regular=True)


def test_wrong_frames_count_still_reads_every_row():
    text = b"1 2\n3 4\n5 6\n"
    for declared in (0, 1, 3, 10**9):
        np.testing.assert_array_equal(parse(text, 2, declared), [[1, 2], [3, 4], [5, 6]])


def test_long_line_grows_the_buffer(small_chunks):
    values = np.arange(1000) / 8
    check(" ".join(map(repr, values)).encode() + b"\n" + " ".join(map(repr, -values)).encode(), 1000, regular=True)


# -- one process: no fork, no child, no pipe ------------------------------------------------


@pytest.fixture(scope="module")
def big_clip(tmp_path_factory, corpus):
    """A real clip repeated to about 12 MB (the old reader forked for files of 4 MB or more)."""
    data = corpus_file("cmu_06_13.bvh").read_bytes()
    head, rows = data.split(b"Frame Time: .0083333", 1)
    lines = rows.splitlines()[1:]
    path = tmp_path_factory.mktemp("big") / "big.bvh"
    path.write_bytes(
        head.replace(b"4906", str(4 * len(lines)).encode()) + b"Frame Time: .0083333\n" + b"\n".join(lines * 4) + b"\n"
    )
    return path


def test_reading_never_forks_or_spawns(big_clip, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the reader must stay in one process")

    for name in ("fork", "forkpty", "pipe", "posix_spawn", "posix_spawnp", "spawnv", "system"):
        if hasattr(os, name):
            monkeypatch.setattr(os, name, refuse)
    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
    threads = threading.active_count()
    motion = kinema.read_bvh(big_clip)
    assert motion.num_frames == 4 * 4906 and motion.values.shape == (4 * 4906, 96)
    assert threading.active_count() == threads  # and no threads of its own


def test_reading_works_without_fork(big_clip, tmp_path):
    """Where fork does not exist (Windows) or fails (a container's process limit)."""
    script = (
        f"import os, sys\ndel os.fork\nimport kinema\nm = kinema.read_bvh({str(big_clip)!r})\nprint(m.num_frames)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(4 * 4906)


def test_peak_memory_is_the_array_and_a_chunk(big_clip):
    """The text is never held whole beside the array: peak allocation about one channel array."""
    import tracemalloc

    tracemalloc.start()
    motion = kinema.read_bvh(big_clip)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert big_clip.stat().st_size > motion.values.nbytes * 0.9  # the text alone is about as big
    assert peak < motion.values.nbytes * 1.2 + (8 << 20)
