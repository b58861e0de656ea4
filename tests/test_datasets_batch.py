"""``kinema batch``, run as a user runs it: serial, a local pool and a real Dask cluster give the same bytes.

The input is a folder of real corpus files in subfolders, with a malformed file, a dangling link
(unreadable), a FIFO named .bvh (never opened: it would block) and, when not root, a file without read
permission. Runs go through ``python -m kinema`` in a fresh process; the Dask cluster (two worker
processes) is started once for the module by the test itself.
"""

from __future__ import annotations

import csv
import fcntl
import importlib.util
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest

import kinema
import kinema.datasets.combined
import kinema.datasets.jobs
from kinema.cli import main
from kinema.datasets import Options, find_clips, read_dataset, read_manifest, run_batch, write_combined
from kinema.datasets.executors import CHUNK_BYTES, CHUNK_ITEMS, DaskExecutor, PoolExecutor, chunks
from kinema.datasets.manifest import COLUMNS

from .conftest import BVH_CORPUS, require_corpus

pytestmark = pytest.mark.filterwarnings("ignore::kinema.BVHWarning")

SUBSET = {
    "cmu/cmu_12_01.bvh": "cmu_12_01.bvh",
    "cmu/xia_angry_13_000.bvh": "xia_angry_13_000.bvh",
    "games/games105_walk60.bvh": "games105_walk60.bvh",
    "games/games105_walk_forward.bvh": "games105_walk_forward.bvh",
    "games/games105_run_forward.bvh": "games105_run_forward.bvh",
    "games/deeper/jalderson_kick_MALFORMED.bvh": "jalderson_kick_MALFORMED.bvh",
    "pybvh_bvh_test1.bvh": "pybvh_bvh_test1.bvh",  # Z up
    "sl/opencollar_walk-run.bvh": "opencollar_walk-run.bvh",  # CR line endings
    "sl/opencollar_oc_stand_boy01.bvh": "opencollar_oc_stand_boy01.bvh",  # the reader warns
    "bvhio_tests_example.bvh": "bvhio_tests_example.bvh",  # 2 frames
    "noitom_PNS.bvh": "noitom_PNS.bvh",  # no frames
    "mocopi/mocopi_MCPM_20230806_154241.BVH": "mocopi_MCPM_20230806_154241.BVH",  # upper-case extension
}
ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


def _make_input(folder: Path, files: dict[str, str], copies: int = 1) -> Path:
    corpus = require_corpus()
    for k in range(copies):
        for rel, name in files.items():
            target = folder / (f"copy{k}/{rel}" if copies > 1 else rel)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(corpus / name, target)
    return folder


@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> Path:
    folder = _make_input(tmp_path_factory.mktemp("clips"), SUBSET)
    (folder / "gone.bvh").symlink_to(folder / "no-such-file.bvh")  # unreadable: a dangling link
    os.mkfifo(folder / "fifo.bvh")  # opening it would wait for a writer forever
    (folder / "notes.txt").write_text("not a clip")
    (folder / "loop").symlink_to(folder, target_is_directory=True)  # a link loop the walk must not follow
    if not ROOT:
        locked = folder / "locked.bvh"
        shutil.copyfile(require_corpus() / "games105_walk60.bvh", locked)
        locked.chmod(0)
    return folder


UNREADABLE = 3 if ROOT else 4  # the malformed file, the dangling link, the FIFO (and the locked file)


def status_of(out: Path) -> int:
    """The exit status a batch must give: 10 + the failed rows of its manifest, or 0."""
    failed = sum(r["status"] == "failed" for r in read_manifest(out / "manifest.csv"))
    return 10 + min(failed, 100) if failed else 0


def kinema_cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "kinema", *args], capture_output=True, text=True, **kw)


def kinema_main(capsys, *args: str) -> tuple[int, str]:
    """``kinema ARGS`` in this process (no interpreter to start): its exit status and stderr."""
    capsys.readouterr()
    try:
        status = main(list(args))
    except SystemExit as exc:  # argparse's own usage errors
        status = exc.code
    return status, capsys.readouterr().err


def tree(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` by relative path, with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def assert_same_tree(a: Path, b: Path) -> None:
    ta, tb = tree(a), tree(b)
    assert sorted(ta) == sorted(tb)
    different = [name for name in ta if ta[name] != tb[name]]
    assert different == []


FEATURES = ("features", "--augment", "mirror,rotate:2", "--seed", "3")


@pytest.fixture(scope="module")
def serial(clips, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial") / "out"
    proc = kinema_cli("batch", *FEATURES, str(clips), "-o", str(out))
    assert proc.returncode == status_of(out) == 10 + UNREADABLE + 2, proc.stderr  # noitom's rotated copies fail
    return out


def test_serial_run_records_every_file_and_goes_on(serial, clips):
    rows = read_manifest(serial / "manifest.csv")
    with open(serial / "manifest.csv", newline="") as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    paths = [r["path"] for r in rows]
    assert paths == sorted(paths)
    assert sorted(set(paths)) == find_clips(clips) and "notes.txt" not in paths
    assert not any(p.startswith("loop/") for p in paths)
    by = {(r["path"], r["augment"].split(" ")[0]): r for r in rows}
    bad = by[("games/deeper/jalderson_kick_MALFORMED.bvh", "")]
    assert bad["status"] == "failed"
    assert bad["error"] == (
        "games/deeper/jalderson_kick_MALFORMED.bvh:35:1: expected OFFSET, CHANNELS, JOINT, End Site or '}', found 'z'"
    )
    assert by[("gone.bvh", "")]["error"] == "gone.bvh: cannot read: No such file or directory"
    assert by[("fifo.bvh", "")]["error"] == "fifo.bvh: cannot read: not a regular file"
    if not ROOT:
        assert by[("locked.bvh", "")]["error"] == "locked.bvh: cannot read: Permission denied"
    walk = by[("cmu/cmu_12_01.bvh", "")]
    assert walk["status"] == "ok" and walk["frames"] == "524" and walk["joints"] == "31"
    assert walk["md5"] == "42bd8a9954b8cde926c6eabfc058e25d"  # the corpus MANIFEST.tsv's
    assert walk["output"] == "clips/cmu/cmu_12_01.npz"
    assert by[("cmu/cmu_12_01.bvh", "mirror")]["output"] == "clips/cmu/cmu_12_01+mirror.npz"
    rotate2 = by[("cmu/cmu_12_01.bvh", "rotate2")]
    assert rotate2["augment"].startswith("rotate2 seed=") and "degrees=" in rotate2["augment"]
    warned = by[("sl/opencollar_oc_stand_boy01.bvh", "")]["notes"]  # the lenient reader's warning, FILE:LINE:COL
    assert warned.startswith("warning: sl/opencollar_oc_stand_boy01.bvh:220:1: expected 60 values per frame row")
    empty = by[("noitom_PNS.bvh", "rotate1")]  # no frames to turn: that copy fails, the clip is ok
    assert empty["status"] == "failed" and "at least one frame" in empty["error"]
    assert by[("noitom_PNS.bvh", "")]["status"] == "ok"
    assert all(r["status"] == "ok" for r in rows if r["path"].startswith("games/games105"))
    for r in rows:  # every ok row's output is there and holds its frames
        if r["status"] == "ok":
            data = np.load(serial / r["output"])
            assert data["positions"].shape == (int(r["frames"]), int(r["joints"]), 3)
    assert not (serial / "manifest.partial.csv").exists()


def test_pool_gives_the_same_bytes_and_never_forks(serial, clips, tmp_path, monkeypatch, capsys):
    def refuse(*args, **kwargs):
        raise AssertionError("kinema forked")

    monkeypatch.setattr(os, "fork", refuse)  # the pool's workers are spawned (fork + exec in C), never forked
    out = tmp_path / "pool"
    status, err = kinema_main(capsys, "batch", *FEATURES, str(clips), "-o", str(out), "--workers", "2")
    assert status == status_of(out), err
    assert "on 2 local worker processes" in err
    assert_same_tree(serial, out)


@pytest.fixture(scope="module")
def dask_cluster():
    distributed = pytest.importorskip("distributed", reason="Dask is not installed: pip install 'kinema[dask]'")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
    ) as cluster:
        yield cluster


def test_dask_cluster_gives_the_same_bytes(serial, clips, tmp_path, dask_cluster):
    out = tmp_path / "dask"
    proc = kinema_cli("batch", *FEATURES, str(clips), "-o", str(out), "--scheduler", dask_cluster.scheduler_address)
    assert proc.returncode == status_of(out), proc.stderr
    assert "on the Dask scheduler" in proc.stderr and "(2 worker threads)" in proc.stderr
    assert_same_tree(serial, out)
    # the workers did the work: two processes other than this one and the CLI's
    assert len(dask_cluster.workers) == 2


def test_dask_workers_read_and_write_the_files_themselves(clips, tmp_path, dask_cluster, monkeypatch):
    """On a cluster the batch (here, this process) only schedules and merges: it opens no clip and writes
    none, here made impossible in this process alone; the workers' processes read and write them."""
    args = (Options("convert", format="bvh", fps=30.0),)
    run_batch(clips, tmp_path / "serial", *args)

    def refuse(*a, **kw):
        raise AssertionError("the batch's own process touched a clip")

    for module, name in [
        (kinema.datasets.jobs, "read_clip"),
        (kinema.datasets.jobs, "write_bvh"),
        (kinema.datasets.jobs, "write_arrays"),
        (kinema.datasets.combined, "read_clip_arrays"),
        (kinema.datasets.combined, "_write_member"),
    ]:
        monkeypatch.setattr(module, name, refuse)
    report = run_batch(clips, tmp_path / "dask", *args, scheduler=dask_cluster.scheduler_address)
    assert report.executor.startswith("on the Dask scheduler")
    assert_same_tree(tmp_path / "serial", tmp_path / "dask")
    features = Options("features", augment=kinema.datasets.augment.parse_recipe("mirror"))
    monkeypatch.undo()
    run_batch(clips, tmp_path / "serial-features", features)
    monkeypatch.setattr(kinema.datasets.jobs, "write_arrays", refuse)
    monkeypatch.setattr(kinema.datasets.combined, "_write_member", refuse)  # the datasets' arrays too
    run_batch(clips, tmp_path / "dask-features", features, scheduler=dask_cluster.scheduler_address)
    assert_same_tree(tmp_path / "serial-features", tmp_path / "dask-features")
    executor = DaskExecutor(dask_cluster.scheduler_address)  # workers that do not see a folder: one line, at once
    try:
        with pytest.raises(kinema.DatasetError, match=r"does not see /nowhere/mocap: .* storage every worker sees"):
            executor.check_folders(str(clips), "/nowhere/mocap")
    finally:
        executor.close()


def test_chunks_share_out_the_bytes_and_end_small():
    """Guided self-scheduling: every job once, in order; a chunk holds about a quarter of the bytes left per
    worker, never more than CHUNK_BYTES (beyond its last file) or CHUNK_ITEMS files."""
    rng = np.random.default_rng(2)
    sizes = [int(s) for s in rng.choice([700, 20_000, 400_000, 5_000_000], size=800)]
    jobs = [(k, n) for k, n in enumerate(sizes)]
    total = sum(sizes)
    for workers in (1, 2, 8):
        parts = list(chunks(iter(jobs), total, workers))
        assert [k for part in parts for k in part] == list(range(800))
        left = total
        for part in parts:
            size = sum(sizes[k] for k in part)
            last = sizes[part[-1]]
            assert size - last < min(CHUNK_BYTES, left / (4 * workers)) and len(part) <= CHUNK_ITEMS
            assert size >= min(CHUNK_BYTES, left / (4 * workers)) or len(part) == CHUNK_ITEMS or part is parts[-1]
            left -= size
    small = list(chunks(((k, 700) for k in range(1000)), 700_000, 2))  # 1,000 small files: 63 tasks, not 1,000
    assert [len(p) for p in small[:4]] == [CHUNK_ITEMS] * 4 and len(small) < 70 and len(small[-1]) == 1


def test_chunks_with_a_least_size_keep_a_tail_of_tiny_items_together():
    """The combined datasets' copies: a few large arrays, then many of a few KB (largest first). Without
    ``least`` the guided share shrinks below one tiny array and each becomes a task of its own."""
    sizes = [50_000_000] * 3 + [4_000] * 120
    items = [(k, n) for k, n in enumerate(sizes)]
    plain = list(chunks(iter(items), sum(sizes), 2, most=1 << 28))
    least = list(chunks(iter(items), sum(sizes), 2, most=1 << 28, least=1 << 24))
    assert [k for part in least for k in part] == list(range(len(sizes)))
    assert len(plain) > 20 and [len(p) for p in least] == [1, 1, 1, CHUNK_ITEMS, 120 - CHUNK_ITEMS]
    for part in least[:-1]:
        assert sum(sizes[k] for k in part) >= 1 << 24 or len(part) == CHUNK_ITEMS


def test_the_combined_datasets(serial):
    rows = [r for r in read_manifest(serial / "manifest.csv") if r["status"] == "ok"]
    groups = {r["skeleton"] for r in rows}
    files = sorted(p.name for p in serial.glob("dataset*.npz"))
    assert files == sorted(f"dataset-{g}.npz" for g in groups)
    cmu = [r for r in rows if r["path"].startswith("cmu/")]
    assert len({r["skeleton"] for r in cmu}) == 1  # CMU's and Xia's clips share one skeleton
    ds = read_dataset(serial / f"dataset-{cmu[0]['skeleton']}.npz")
    assert ds.names == [r["path"] + ("+" + r["augment"].split(" ")[0] if r["augment"] else "") for r in cmu]
    assert isinstance(ds["positions"], np.memmap) and not ds["positions"].flags.writeable
    assert ds.clip_start.tolist() == [0, *np.cumsum([int(r["frames"]) for r in cmu]).tolist()]
    for i, r in enumerate(cmu):
        clip = np.load(serial / r["output"])
        part = ds.clip(i)
        for key in ("positions", "rotations_6d", "root_velocity", "joint_velocities"):
            np.testing.assert_array_equal(part[key], clip[key])
        np.testing.assert_array_equal(ds["offsets"][i], clip["offsets"])
        assert float(part["fps"]) == float(clip["fps"])
    assert list(ds["joint_names"]) == list(kinema.read_bvh(BVH_CORPUS / "cmu_12_01.bvh").skeleton.names)
    assert list(ds["contact_joints"]) == ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"]
    assert ds["contacts"].shape == (ds.clip_start[-1], 4) and ds["contacts"].dtype == bool
    plain = np.load(serial / f"dataset-{cmu[0]['skeleton']}.npz")  # an ordinary NPZ too
    np.testing.assert_array_equal(plain["positions"], ds["positions"])
    with pytest.raises(kinema.DatasetError, match="one dataset per skeleton"):
        read_dataset(serial)


def test_one_skeleton_one_dataset_and_resample_upright(clips, tmp_path):
    """--skeleton harmonizes GAMES-105's three joint orders into one dataset.npz; with --no-retarget other rigs
    fail with a reason (without it they are retargeted: tests/test_retarget_pipelines.py)."""
    ref = BVH_CORPUS / "games105_walk60.bvh"
    out = tmp_path / "games"
    shaping = ("--skeleton", str(ref), "--no-retarget", "--fps", "30", "--up", "y")
    proc = kinema_cli("batch", "features", str(clips), "-o", str(out), *shaping)
    rows = {r["path"]: r for r in read_manifest(out / "manifest.csv")}
    games = [p for p in rows if p.startswith("games/games105")]
    assert len(games) == 3 and all(rows[p]["status"] == "ok" and rows[p]["fps"] == "30" for p in games)
    assert rows["cmu/cmu_12_01.bvh"]["error"].startswith("does not match the reference skeleton: no joint 'RootJoint'")
    assert sorted(p.name for p in out.glob("dataset*.npz")) == ["dataset.npz"]
    ds = read_dataset(out)
    assert ds.names == games and list(ds["joint_names"]) == list(kinema.read_bvh(ref).skeleton.names)
    assert proc.returncode == status_of(out)
    # --up y turns the Z-up file upright (said in its notes); --fps resamples
    out2 = tmp_path / "upright"
    kinema_cli("batch", "features", str(clips), "-o", str(out2), "--up", "y", "--fps", "30", "--glob", "pybvh*")
    (row,) = read_manifest(out2 / "manifest.csv")
    assert row["up"] == "+Z" and "turned from +Z up to +Y up" in row["notes"] and row["fps"] == "30"
    positions = np.load(out2 / row["output"])["positions"]
    assert np.ptp(positions[..., 1]) > 1.2 > np.ptp(positions[..., 2])  # standing along Y, about 1.7 m tall


def test_stats_against_the_corpus_manifest(tmp_path):
    """``stats`` over the whole corpus: every row's MD5, frames and joints as the corpus's MANIFEST.tsv has them."""
    corpus = require_corpus()
    out = tmp_path / "stats"
    proc = kinema_cli("batch", "stats", str(corpus), "-o", str(out), "--workers", "2")
    with open(corpus / "MANIFEST.tsv", newline="") as f:
        truth = {r["file"]: r for r in csv.DictReader(f, delimiter="\t")}
    rows = read_manifest(out / "manifest.csv")
    assert sorted(r["path"] for r in rows) == sorted(truth)
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["path"] for r in failed] == ["jalderson_kick_MALFORMED.bvh"] and proc.returncode == 11
    for r in rows:
        t = truth[r["path"]]
        assert r["md5"] == t["md5"]
        if r["status"] == "ok":
            lines = re.search(r"\(values:lines\) \{([^}]*)\}", t["quirks"])  # "{60: 100, 2: 24}": 24 short rows
            counts = dict(tuple(map(int, kv.split(":"))) for kv in lines.group(1).split(",")) if lines else {}
            frames = counts.get(int(t["channels_per_frame"]), int(t["frames"].split()[0]))
            assert int(r["frames"]) == frames, r["path"]
            assert int(r["joints"]) == int(t["joints"])
            assert float(r["fps"]) == pytest.approx(1 / float(t["frame_time"]), rel=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    ok = [r for r in rows if r["status"] == "ok"]
    assert summary["files"] == len(rows) and summary["ok"] == len(ok) and summary["failed"] == 1
    assert summary["frames"] == sum(int(r["frames"]) for r in ok)
    assert sum(g["files"] for g in summary["skeletons"]) == len(ok)
    assert sum(summary["fps"].values()) == len(ok) and summary["fps"]["120"] == 9
    assert summary["failures"][0]["error"].startswith("jalderson_kick_MALFORMED.bvh:35:1:")
    assert not list((out / "clips").glob("*")) if (out / "clips").exists() else True


def test_convert_writes_what_export_writes(clips, tmp_path, capsys):
    for fmt in ("npz", "csv"):
        out = tmp_path / fmt
        kinema_main(capsys, "batch", "convert", str(clips), "-o", str(out), "--format", fmt, "--glob", "cmu/*")
        for name in ("cmu_12_01", "xia_angry_13_000"):
            exported = tmp_path / f"{name}.{fmt}"
            assert kinema_main(capsys, "export", str(clips / "cmu" / f"{name}.bvh"), "-o", str(exported))[0] == 0
            assert (out / "clips" / "cmu" / f"{name}.{fmt}").read_bytes() == exported.read_bytes()
    out = tmp_path / "bvh"
    kinema_main(capsys, "batch", "convert", str(clips), "-o", str(out), "--format", "bvh")
    for r in read_manifest(out / "manifest.csv"):
        if r["status"] == "ok":
            again = kinema.read_bvh(out / r["output"])
            original = kinema.read_bvh(clips / r["path"])
            np.testing.assert_array_equal(again.values, original.values)  # written exactly


# -- resuming -------------------------------------------------------------------------------------------------

TILED = {k: v for k, v in SUBSET.items() if "MALFORMED" not in k}


@pytest.fixture(scope="module")
def tiled(tmp_path_factory) -> tuple[Path, Path]:
    """A bigger input (the subset five times) and its uninterrupted output."""
    folder = _make_input(tmp_path_factory.mktemp("tiled"), TILED, copies=5)
    out = tmp_path_factory.mktemp("tiled-out") / "out"
    assert kinema_cli("batch", "features", str(folder), "-o", str(out)).returncode == 0
    return folder, out


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(c) for c in f.read().split()]


def _pool_workers(pid: int) -> list[int]:
    out = []
    for child in _children(pid):
        with open(f"/proc/{child}/cmdline", "rb") as f:
            if b"spawn_main" in f.read():
                out.append(child)
    return out


def _rows_so_far(out: Path) -> int:
    partial = out / "manifest.partial.csv"
    return max(0, len(partial.read_text().splitlines()) - 1) if partial.exists() else 0


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="finds the pool's processes through Linux's /proc")
@pytest.mark.parametrize("kill", ["pool", "everything"])
def test_resume_after_killing_the_pool_halfway(tiled, tmp_path, kill):
    folder, reference = tiled
    out = tmp_path / "out"
    total = len(find_clips(folder))
    proc = subprocess.Popen(
        [sys.executable, "-m", "kinema", "batch", "features", str(folder), "-o", str(out), "--workers", "2"],
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # a hang below is shown by its threads' stacks; the pool's temporary folder goes in tmp_path (killed
        # whole, the batch cannot remove it)
        env=dict(os.environ, PYTHONFAULTHANDLER="1", TMPDIR=str(tmp_path)),
    )
    deadline = time.monotonic() + 120
    while _rows_so_far(out) < 4 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the batch ended before it could be interrupted"
    if kill == "pool":
        workers = _pool_workers(proc.pid)
        assert len(workers) == 2
        for pid in workers:
            os.kill(pid, signal.SIGKILL)
        try:
            stderr = proc.communicate(timeout=60)[1]
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)  # faulthandler prints every thread's stack
            stacks = proc.communicate()[1][-8000:]
            raise AssertionError(f"the batch hung after its workers were killed:\n{stacks}") from None
        assert proc.returncode == 3
        assert "the worker pool stopped" in stderr and "--resume" in stderr and "Traceback" not in stderr
        assert not list(tmp_path.glob("kinema-pool-*")), "the batch left its pool's results folder behind"
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    done = _rows_so_far(out)
    assert 0 < done < total and not (out / "manifest.csv").exists()
    again = kinema_cli("batch", "features", str(folder), "-o", str(out), "--workers", "2", "--resume")
    assert again.returncode == 0, again.stderr
    skipped = int(again.stderr.split(" skipped")[0].rsplit(", ", 1)[1])
    assert skipped >= done - 2  # rows written before the kill are not made again (a torn last line may be)
    assert_same_tree(reference, out)


def test_resume_redoes_changed_files_and_options(tiled, tmp_path, capsys):
    folder, reference = tiled
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    total = len(find_clips(folder))
    args = ("batch", "features", str(folder), "-o", str(out), "--resume")
    assert f" 0 made, {total} skipped" in kinema_main(capsys, *args)[1]
    changed = folder / "copy0" / "cmu" / "cmu_12_01.bvh"
    data = changed.read_bytes()
    try:
        changed.write_bytes(data + b"\n")  # same motion, other bytes: its MD5 differs
        assert f" 1 made, {total - 1} skipped" in kinema_main(capsys, *args)[1]
    finally:
        changed.write_bytes(data)
    damaged = out / "clips/copy2/games/games105_walk60.npz"  # an output cut short since: made again
    damaged.write_bytes(damaged.read_bytes()[:1000])
    assert f" 2 made, {total - 2} skipped" in kinema_main(capsys, *args)[1]  # and the file changed back
    assert_same_tree(reference, out)
    assert f" {total} made, 0 skipped" in kinema_main(capsys, *args, "--features", "positions")[1]
    assert "rotations_6d" not in np.load(out / "clips/copy1/cmu/cmu_12_01.npz")
    kinema_main(capsys, *args)
    assert_same_tree(reference, out)


# -- the command's errors ----------------------------------------------------------------------------------------


def test_mistakes_are_one_line_and_exit_2(clips, tmp_path, serial, capsys):
    o = str(tmp_path / "o")
    (tmp_path / "m.json").write_text("{}")
    ref = str(BVH_CORPUS / "games105_walk60.bvh")
    bad = str(clips / "games/deeper/jalderson_kick_MALFORMED.bvh")
    broken = '{"Hips": ["hip",]}'
    (tmp_path / "broken.json").write_text(broken)
    try:  # where this Python's json says the mistake is: the trailing comma (3.13) or the bracket after it
        json.loads(broken)
    except json.JSONDecodeError as exc:
        broken_at = f"broken.json:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}"
        assert exc.lineno == 1 and exc.colno in (broken.index(",]") + 1, broken.index(",]") + 2)
    (tmp_path / "wrong.json").write_text('{"Hips": 3}')
    ours = [  # the batch's own checks: exactly one line
        (["features", str(tmp_path / "nowhere"), "-o", o], "nowhere: no such folder"),
        (["features", str(clips), "-o", o, "--features", "position"], "did you mean 'positions'"),
        (["features", str(clips), "-o", o, "--augment", "mirror,rotat:4"], "did you mean 'rotate'"),
        (["features", str(clips), "-o", o, "--augment", "rotate:many"], "whole number of copies"),
        (["features", str(clips), "-o", o, "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
        (["features", str(clips), "-o", o, "--scheduler", "tcp://nohost"], "tcp://HOST:PORT"),
        (["features", str(clips), "-o", str(serial)], "--resume"),
        (["features", str(clips), "-o", o, "--skeleton", str(tmp_path / "x.bvh")], "x.bvh: cannot read"),
        (["features", str(clips), "-o", o, "--skeleton", bad], "jalderson_kick_MALFORMED.bvh:35:1: expected"),
        (["features", str(clips), "-o", o, "--joint-map", str(tmp_path / "m.json")], "give --skeleton REF.bvh"),
        (
            ["features", str(clips), "-o", o, "--skeleton", ref, "--joint-map", str(tmp_path / "broken.json")],
            broken_at,
        ),
        (
            ["features", str(clips), "-o", o, "--skeleton", ref, "--joint-map", str(tmp_path / "wrong.json")],
            "expected a JSON object",
        ),
        (["features", str(clips), "-o", o, "--workers", "2", "--scheduler", "tcp://a:1"], "not both"),
        (["features", str(clips), "-o", "/proc/kinema-out"], "cannot write"),
    ]
    usage = [  # argparse's: the usage, then one line naming the option
        (["features", str(clips), "-o", o, "--workers", "0"], "--workers: expected a whole number of at least 1"),
        (["features", str(clips), "-o", o, "--fps", "-3"], "--fps: expected a positive number"),
        (["convert", str(clips), "-o", o, "--format", "fbx"], "invalid choice: 'fbx'"),
    ]
    for args, message in ours + usage:
        status, err = kinema_main(capsys, "batch", *args)
        lines = err.strip().splitlines()
        assert status == 2 and message in lines[-1] and "Traceback" not in err, (args, err)
        if (args, message) in ours:
            assert len(lines) == 1, err
    assert not (tmp_path / "o").exists()  # nothing was started
    status, err = kinema_main(capsys, "batch", "features", str(clips), "-o", o, "--scheduler", "tcp://127.0.0.1:9")
    assert err.strip() == "tcp://127.0.0.1:9: cannot reach the Dask scheduler: Connection refused"


# -- embedding: processes, threads, imports, the terminal ------------------------------------------------------------


def test_the_pool_spawns_and_its_workers_use_one_thread(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("kinema forked")

    monkeypatch.setattr(os, "fork", refuse)
    pool = PoolExecutor(2)
    try:
        assert pool._pool._mp_context.get_start_method() == "spawn"
        assert [pool._pool.submit(kinema.get_threads).result() for _ in range(4)] == [1, 1, 1, 1]
    finally:
        pool.close()
    assert kinema.get_threads() >= 1  # this process's own setting is untouched


def test_pool_results_come_back_as_files_and_a_dead_worker_stops_the_pool():
    """A worker killed while it wrote a large result into ProcessPoolExecutor's pipe left the pool's
    manager thread reading a message that never ends (the batch hung instead of stopping; seen on
    Python 3.13 with a busy machine): a task sends back only the name of the file its result is in,
    one short write. A worker that dies stops the pool at once, and its folder goes with the pool."""
    from concurrent.futures.process import BrokenProcessPool

    from kinema.datasets.executors import _result_from, _run_in_pool

    pool = PoolExecutor(2)
    try:
        assert sorted(pool.map(bytes, [3, 1 << 22])) == [bytes(3), bytes(1 << 22)]  # 4 MB: 64 pipe buffers
        path = pool._pool.submit(_run_in_pool, bytes, 1 << 22, pool._results).result()
        assert isinstance(path, str) and len(path) < 512 and os.path.dirname(path) == pool._results
        assert _result_from(path) == bytes(1 << 22) and os.listdir(pool._results) == []
        with pytest.raises(BrokenProcessPool):
            list(pool.map(os._exit, [9]))  # the worker dies in its task
    finally:
        pool.close()
    assert not os.path.exists(pool._results)


def test_run_batch_in_python(clips, tmp_path, serial):
    recipe = kinema.datasets.augment.parse_recipe("mirror,rotate:2")
    seen = []
    report = run_batch(clips, tmp_path / "o", Options("features", augment=recipe, seed=3), progress=seen.append)
    assert report.failed_files == UNREADABLE + 1 and report.failed_rows == UNREADABLE + 2
    assert seen[-1].done == seen[-1].files == len(find_clips(clips)) and seen[-1].frames > 0
    rows = read_manifest(tmp_path / "o" / "manifest.csv")
    summary = report.summary()
    assert json.loads(json.dumps(summary)) == summary  # plain data
    assert summary["files"] == len({r["path"] for r in rows}) == summary["made"] and summary["skipped"] == 0
    assert (summary["clips"], summary["failed_clips"]) == (len(rows), sum(r["status"] == "failed" for r in rows))
    assert summary["frames"] == sum(int(r["frames"]) for r in rows if r["status"] == "ok")
    assert summary["written"][0] == "manifest.csv" and summary["executor"] == "in this process"
    assert_same_tree(serial, tmp_path / "o")
    for dataset in (tmp_path / "o").glob("dataset*.npz"):  # written again from the clips' files alone
        dataset.unlink()
    assert sorted(write_combined(tmp_path / "o", rows)) == sorted(summary["written"][1:])
    assert_same_tree(serial, tmp_path / "o")


def test_importing_kinema_imports_no_dask():
    code = (
        "import sys, kinema, kinema.datasets, kinema.cli\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_progress_bar_on_a_terminal_only(tiled, tmp_path):
    folder = tiled[0]  # enough files for the command line's bar (30 or more)
    args = [sys.executable, "-m", "kinema", "batch", "stats", str(folder), "-o"]
    piped = subprocess.run([*args, str(tmp_path / "a")], capture_output=True, text=True)
    assert "\r" not in piped.stderr and len(piped.stderr.strip().splitlines()) == 1
    main_fd, follower = os.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))  # a terminal 160 wide
    try:
        proc = subprocess.run([*args, str(tmp_path / "b")], stdout=subprocess.DEVNULL, stderr=follower)
        os.close(follower)
        follower = -1
        chunks = []
        while True:
            try:
                chunk = os.read(main_fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            chunks.append(chunk)
        text = b"".join(chunks).decode()
    finally:
        os.close(main_fd)
        if follower >= 0:
            os.close(follower)
    assert proc.returncode == 0
    total = len(find_clips(folder))
    assert "\r" in text and f"{total}/{total}" in text and "frames/s, 0 failed" in text, text


def test_glob_and_output_folder_inside_the_input(clips, tmp_path):
    folder = tmp_path / "in"
    shutil.copytree(clips / "games", folder / "games", symlinks=True)
    proc = kinema_cli("batch", "convert", str(folder), "-o", str(folder / "out"), "--format", "bvh")
    assert proc.returncode == 11  # the malformed file
    again = kinema_cli("batch", "convert", str(folder), "-o", str(folder / "out"), "--format", "bvh", "--overwrite")
    rows = read_manifest(folder / "out" / "manifest.csv")
    assert not any(r["path"].startswith("out/") for r in rows) and again.returncode == 11  # its own output is not input
    assert find_clips(folder, "games/games105_w*", exclude=folder / "out") == [
        "games/games105_walk60.bvh",
        "games/games105_walk_forward.bvh",
    ]
    assert find_clips(folder, "*RUN*", exclude=folder / "out") == ["games/games105_run_forward.bvh"]


def test_dask_missing_is_one_line(clips, tmp_path):
    if importlib.util.find_spec("distributed") is not None:
        pytest.skip("Dask is installed here")
    proc = kinema_cli("batch", "stats", str(clips), "-o", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9")
    assert proc.returncode == 2 and "kinema[dask]" in proc.stderr


def test_given_scale_and_up_axis_and_one_clips_file(clips, tmp_path, capsys):
    out = tmp_path / "o"
    status, err = kinema_main(
        capsys,
        "batch",
        "features",
        str(clips),
        "-o",
        str(out),
        "--glob",
        "cmu/cmu_12_01.bvh",
        "--metres-per-unit",
        "0.05",
        "--file-up",
        "y",
        "--dtype",
        "float32",
    )
    assert status == 0, err
    (row,) = read_manifest(out / "manifest.csv")
    assert row["metres_per_unit"] == "0.05" and row["units"] == "unknown" and row["up"] == "+Y"
    motion = kinema.read_bvh(clips / "cmu/cmu_12_01.bvh")
    clip = read_dataset(out / row["output"])  # one clip's file opens like a dataset
    assert clip.names == ["cmu_12_01"] and clip.num_clips == 1 and clip["positions"].dtype == np.float32
    np.testing.assert_array_equal(clip.clip(0)["positions"], (motion.world().positions * 0.05).astype(np.float32))
    assert float(clip.clip(0)["fps"]) == motion.fps
    assert clip["contacts"].dtype == bool  # flags stay flags
