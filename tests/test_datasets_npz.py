"""NPZ files written the same way every time (kinema.io._npz), readable by numpy, mappable by offset."""

from __future__ import annotations

import errno
import hashlib
import io
import os
import shutil
import subprocess
import time
import zipfile
import zlib

import numpy as np
import pytest

import kinema
from kinema.io import _npz
from kinema.io._npz import ALIGN, Streamed, crc32_concat, crc32_concat_many, crc32_shift, npz_members, write_arrays


def _arrays():
    rng = np.random.default_rng(7)
    return {
        "positions": rng.normal(size=(50, 4, 3)),
        "names": np.array(["Hips", "LeftUpLeg", "Spine"]),
        "fps": np.float64(120.0),
        "flags": rng.uniform(size=(50, 2)) > 0.5,
        "small": np.arange(5, dtype=np.int32),
    }


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_same_arrays_same_bytes_whatever_the_clock(tmp_path, monkeypatch):
    write_arrays(tmp_path / "a.npz", _arrays())
    # zipfile stamps entries with time.localtime() unless told otherwise: move the clock by years
    later = time.localtime(time.time() + 3 * 365 * 86400)
    monkeypatch.setattr(time, "localtime", lambda *_: later)
    write_arrays(tmp_path / "b.npz", _arrays())
    assert _digest(tmp_path / "a.npz") == _digest(tmp_path / "b.npz")
    for info in zipfile.ZipFile(tmp_path / "a.npz").infolist():
        assert info.date_time == (1980, 1, 1, 0, 0, 0)
        assert info.compress_type == zipfile.ZIP_STORED


def test_numpy_reads_it_and_every_array_is_aligned_and_mappable(tmp_path):
    path = tmp_path / "a.npz"
    arrays = _arrays()
    written = write_arrays(path, arrays)
    loaded = np.load(path)
    assert list(loaded.files) == list(arrays)
    members = npz_members(path)
    assert written == members  # what the writer says it wrote is what the file holds, CRCs too
    with zipfile.ZipFile(path) as zf:
        assert [m.crc for m in members.values()] == [i.CRC for i in zf.infolist()]
    for name, array in arrays.items():
        np.testing.assert_array_equal(loaded[name], array)
        info = members[name]
        assert info.offset % ALIGN == 0
        assert (info.dtype, info.shape) == (array.dtype, array.shape)
        if array.ndim:
            mapped = np.memmap(path, dtype=info.dtype, mode="r", offset=info.offset, shape=info.shape)
            np.testing.assert_array_equal(mapped, array)


def test_streamed_member_equals_the_concatenation(tmp_path):
    parts = [np.full((n, 3), float(n)) for n in (4, 0, 7)]
    buffer = io.BytesIO()
    write_arrays(buffer, {"x": Streamed(np.dtype(np.float64), (11, 3), iter(parts))})
    np.testing.assert_array_equal(np.load(io.BytesIO(buffer.getvalue()))["x"], np.concatenate(parts))
    with pytest.raises(ValueError, match="chunks hold"):
        write_arrays(io.BytesIO(), {"x": Streamed(np.dtype(np.float64), (12, 3), iter(parts))})


def test_zip64_members_stay_aligned_and_readable(tmp_path, monkeypatch):
    """Members and offsets past 2 GiB take ZIP64 fields; shrink the limit to see them without 2 GiB."""
    monkeypatch.setattr(_npz, "ZIP64_LIMIT", 1000)
    path = tmp_path / "big.npz"
    arrays = {"a": np.arange(300.0), "b": np.arange(10.0), "c": np.ones((40, 9))}
    write_arrays(path, arrays)
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None  # every CRC checks
        infos = zf.infolist()
        assert [i.file_size > 1000 or i.header_offset > 1000 for i in infos] == [True, True, True]
    for name, info in npz_members(path).items():
        assert info.offset % ALIGN == 0
        mapped = np.memmap(path, dtype=info.dtype, mode="r", offset=info.offset, shape=info.shape)
        np.testing.assert_array_equal(mapped, arrays[name])
    assert {k: v.tolist() for k, v in np.load(path).items()} == {k: v.tolist() for k, v in arrays.items()}
    if shutil.which("unzip"):  # Info-ZIP, a reader we did not write
        proc = subprocess.run(["unzip", "-t", str(path)], capture_output=True, text=True)
        assert proc.returncode == 0 and "No errors detected" in proc.stdout, proc.stdout + proc.stderr


@pytest.mark.programs("unzip")  # Info-ZIP's, a reader we did not write
def test_info_zip_reads_what_we_write(tmp_path):
    path = tmp_path / "a.npz"
    write_arrays(path, _arrays())
    proc = subprocess.run(["unzip", "-t", str(path)], capture_output=True, text=True)
    assert proc.returncode == 0 and "No errors detected" in proc.stdout, proc.stdout + proc.stderr
    listing = subprocess.run(["unzip", "-Z", "-l", str(path)], capture_output=True, text=True).stdout
    assert "positions.npy" in listing and "80-Jan-01 00:00" in listing
    proc = subprocess.run(["unzip", "-p", str(path), "names.npy"], capture_output=True)
    assert np.load(io.BytesIO(proc.stdout)).tolist() == ["Hips", "LeftUpLeg", "Spine"]


def test_compressed_member_is_refused_by_the_mapper(tmp_path):
    path = tmp_path / "z.npz"
    np.savez_compressed(path, x=np.zeros(100))
    with pytest.raises(ValueError, match="compressed"):
        npz_members(path)
    np.savez(tmp_path / "plain.npz", x=np.arange(3.0))  # numpy's own uncompressed files map too
    info = npz_members(tmp_path / "plain.npz")["x"]
    assert np.memmap(tmp_path / "plain.npz", dtype=info.dtype, mode="r", offset=info.offset, shape=(3,)).tolist() == [
        0.0,
        1.0,
        2.0,
    ]


def test_object_arrays_are_refused():
    with pytest.raises(ValueError, match="object"):
        write_arrays(io.BytesIO(), {"x": np.array([{}, []], dtype=object)})


def test_write_npz_is_deterministic(tmp_path, monkeypatch):
    """kinema export's NPZ (kinema.write_npz, numpy.savez underneath) holds no timestamp: the same clip gives
    the same file (zipfile dates members it opens for writing 1980-01-01), so batch conversions repeat exactly."""
    motion = kinema.read_bvh(kinema.sample_path())
    kinema.write_npz(motion, tmp_path / "a.npz")
    later = time.localtime(time.time() + 86400 * 400)
    monkeypatch.setattr(time, "localtime", lambda *_: later)
    kinema.write_npz(motion, tmp_path / "b.npz")
    assert _digest(tmp_path / "a.npz") == _digest(tmp_path / "b.npz")
    data = np.load(tmp_path / "a.npz")
    assert list(data.files) == [
        "names",
        "parents",
        "frame_time",
        "positions",
        "rotations",
        "end_parents",
        "end_positions",
    ]
    np.testing.assert_array_equal(data["positions"], motion.world().positions)
    for info in zipfile.ZipFile(tmp_path / "a.npz").infolist():
        assert info.date_time == _npz.FIXED_DATE
    positions = npz_members(tmp_path / "a.npz")["positions"]  # its members map too (unaligned)
    mapped = np.memmap(
        tmp_path / "a.npz", dtype=positions.dtype, mode="r", offset=positions.offset, shape=positions.shape
    )
    np.testing.assert_array_equal(mapped, motion.world().positions)


# -- concatenated members: copied, never read, their CRCs from the pieces' --------------------------------------


def test_crc_of_pieces_from_theirs_is_zlibs_crc_of_the_whole():
    rng = np.random.default_rng(3)
    pieces = [rng.bytes(int(n)) for n in (0, 1, 7, 4096, 100_003, 0, 2**20 + 5)]
    assert crc32_concat([zlib.crc32(p) for p in pieces], [len(p) for p in pieces]) == zlib.crc32(b"".join(pieces))
    assert crc32_concat([], []) == 0
    a, b = rng.bytes(1000), rng.bytes(3000)
    assert int(crc32_shift([zlib.crc32(a)], [len(b)])[0]) ^ zlib.crc32(b) == zlib.crc32(a + b)


def test_crcs_of_many_runs_of_pieces_at_once_are_each_runs_own():
    """crc32_concat_many: runs given one after another (empty runs too) each get the CRC of their pieces."""
    rng = np.random.default_rng(4)
    runs = [[rng.bytes(int(n)) for n in rng.integers(0, 5000, size=k)] for k in (3, 0, 1, 6, 0, 0, 2, 40)]
    pieces = [p for run in runs for p in run]
    got = crc32_concat_many([zlib.crc32(p) for p in pieces], [len(p) for p in pieces], [len(r) for r in runs])
    assert [int(c) for c in got] == [zlib.crc32(b"".join(run)) for run in runs]
    assert len(crc32_concat_many([], [], [])) == 0
    with pytest.raises(ValueError):
        crc32_concat_many([1, 2], [3, 4], [1])


@pytest.mark.parametrize("kernel", [True, False])
def test_member_copied_from_clips_files(tmp_path, monkeypatch, kernel):
    """A member copied together from other files' arrays (copy_file_range, or without it through a buffer):
    zipfile's CRC check and numpy read the concatenation; the CRC is computed from the pieces' alone."""
    if not kernel:

        def refuse(*args):
            raise OSError(errno.EXDEV, "cross-device link")

        monkeypatch.setattr(os, "copy_file_range", refuse, raising=False)
    rng = np.random.default_rng(5)
    parts = [rng.normal(size=(n, 4, 6)) for n in (3, 0, 250, 17)]
    files = []
    for k, part in enumerate(parts):
        files.append(tmp_path / f"clip{k}.npz")
        write_arrays(files[-1], {"name": np.array(f"clip{k}"), "x": part})
    members = [npz_members(f)["x"] for f in files]
    entries = _npz.plan([("x", np.dtype(np.float64), (270, 4, 6))])
    target = tmp_path / "all.npz"
    _npz.allocate(target, entries)
    _npz.write_member(target, entries[0], [(str(f), m.offset, m.nbytes) for f, m in zip(files, members)])
    data = np.array([m.crc for m in members], np.uint64) ^ crc32_shift(
        [m.header_crc for m in members], [m.nbytes for m in members]
    )
    crc = crc32_concat([zlib.crc32(entries[0].npy), *data], [len(entries[0].npy), *(m.nbytes for m in members)])
    with open(target, "r+b") as f:
        _npz.finish(f, entries, [crc])
    with zipfile.ZipFile(target) as zf:
        assert zf.testzip() is None
    np.testing.assert_array_equal(np.load(target)["x"], np.concatenate(parts))
    with pytest.raises(ValueError, match="sources hold"):
        _npz.write_member(target, entries[0], [(str(files[0]), members[0].offset, members[0].nbytes)])
