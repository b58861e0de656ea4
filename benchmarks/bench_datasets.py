#!/usr/bin/env python3
"""Datasets benchmark: folders of clips to feature arrays, serial vs a local pool vs Dask, beside pybvh.

    python benchmarks/bench_datasets.py [--files 1000] [--small-files 756] [--memory 100] [--repeat 3]
                                        [--no-peers] [--no-dask] [--no-dask-trim]
                                        [--scaling-only | --features-only] [--json PATH]

Two inputs, made in a temporary folder that is removed afterwards:

* ``big``: the BVH corpus (``../shared/bvh-corpus``, 54 real files from many tools, one malformed)
  tiled to ``--files`` files in one folder (symbolic links; mocopi's ``.BVH`` named ``.bvh`` so
  pybvh's pattern sees them too);
* ``small``: the corpus's files under 400 KB (37 files from 20 tools, 96 KB on average) copied
  round robin to ``--small-files`` files, where a file's own work is short and what each file
  costs besides (sending it to a worker, its result back, its manifest row) shows.

Each run is a fresh process timing ``kinema.datasets.run_batch`` (reading, features, writing every
clip's NPZ, the manifest and the combined datasets): serial (``workers=1``), a local pool of 2
spawned processes (``workers=2``, start-up included), and a Dask ``LocalCluster`` of 2 worker
processes with one thread each (started, and kinema imported on its workers, before the clock: a
cluster is already running when a user points a batch at it; its workers read and write the files
themselves, as on shared storage; stopped between runs, as its idle workers use CPU). The Dask runs
are made twice: with the workers started as the README advises (without Dask's
``MALLOC_TRIM_THRESHOLD_=65536``, which costs kinema's array code about 45% more CPU, and without
the workers' statistical profiler, which samples every thread's stack every 10 ms), and with
Dask's defaults. Also:
``--features rotations_6d`` serial, the closest to what the peer computes; the parent's peak
resident memory at ``--memory`` files and at ``--files`` (goal: flat); and pybvh (PyPI, in the
peers' own virtual environment ``benchmarks/out/peers``, >= 0.9 for these functions):
``read_bvh_directory`` then ``batch_to_numpy(representation="6d")`` per skeleton (it needs one
skeleton per call), in memory, writing nothing. It reads fewer of the files than kinema (it skips
what it cannot read: 242 of the 1,000), so the 6D goal compares kinema on the files pybvh reads
(the names its warnings give), the same work for both; on all 1,000 files the times and the frames
per second are printed too.

Goals (issue 14): 2 workers, pool and Dask, >= 1.6x serial on both inputs; kinema's 6D batch,
written, faster than pybvh's in memory. The machine's load is printed before and after: on a
shared 2-core machine another busy process takes the second core the workers need.
``--scaling-only`` runs only what the first goal needs (serial, pool, Dask), ``--features-only``
only what the second does (the 6D serial run and pybvh), ``--no-dask-trim`` leaves out the Dask
runs with Dask's default worker environment, and ``--json PATH`` also writes the results, ratios
and load averages as JSON (``bench_goals.py`` runs this script so).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CORPUS = Path(os.environ.get("KINEMA_BVH_CORPUS", ROOT.parent / "shared" / "bvh-corpus"))
PEERS = HERE / "out" / "peers"
SMALL_BYTES = 400_000  # the small-files input: corpus files under this size

# the peak resident memory of this process since it started: VmHWM is per address space, so unlike
# ru_maxrss it does not include what the launching process held when it forked this one
PEAK = """
import resource
def peak_bytes():
    try:
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
"""

KINEMA_RUN = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
import kinema.datasets as d
src, out, workers, scheduler, features = sys.argv[1:6]
options = d.Options("features", features=features.split(","))
t = time.perf_counter()
report = d.run_batch(src, out, options, workers=int(workers), scheduler=scheduler or None)
seconds = time.perf_counter() - t
me = resource.getrusage(resource.RUSAGE_SELF)
kids = resource.getrusage(resource.RUSAGE_CHILDREN)
summary = report.summary()
print(json.dumps({
    "seconds": seconds,
    "files": summary["files"],
    "frames": summary["frames"],
    "failed": summary["failed_files"],
    "peak_bytes": peak_bytes(),
    "cpu": me.ru_utime + me.ru_stime,
    "children_cpu": kids.ru_utime + kids.ru_stime,
}))
"""

PROFILE_RUN = """
import cProfile, json, pstats, sys, time, warnings
warnings.simplefilter("ignore")
import kinema.datasets as d
src, out = sys.argv[1:3]
STAGES = {  # where a 6D batch's time goes, by the functions that do each stage
    "reading the files": ("folders.py", "read_clip"),
    "MD5": ("folders.py", "md5"),
    "parsing BVH": ("bvh.py", "parse_bvh"),
    "up axis and unit guesses": [("figure.py", "guess_up_axis"), ("figure.py", "guess_units")],
    "6D conversion": ("features.py", "local_sixd"),
    "writing the clips' NPZ": ("_npz.py", "write_arrays"),
    "combined dataset": ("combined.py", "write_combined"),
    "manifest (partial and final)": [("manifest.py", "append"), ("manifest.py", "write_manifest")],
}
profile = cProfile.Profile()
t = time.perf_counter()
profile.runcall(d.run_batch, src, out, d.Options("features", features=["rotations_6d"]))
total = time.perf_counter() - t
stats = pstats.Stats(profile).stats
def cumulative(file, name):
    return sum(v[3] for (f, _, n), v in stats.items() if f.endswith(file) and n == name)
stages = {k: sum(cumulative(*w) for w in (v if isinstance(v, list) else [v])) for k, v in STAGES.items()}
print(json.dumps({"total": total, "stages": stages}))
"""

PYBVH_RUN = """
import json, re, sys, time, warnings
warnings.simplefilter("ignore")
import pybvh
src = sys.argv[1]
t = time.perf_counter()
with warnings.catch_warnings(record=True) as skipped:  # one UserWarning per file it skips, naming it
    warnings.simplefilter("always")
    clips = pybvh.read_bvh_directory(src, skip_errors=True)
groups = {}
for clip in clips:  # batch_to_numpy takes clips of one skeleton: the same joints and the same offsets
    key = tuple((node.name, tuple(node.offset)) for node in clip.nodes)
    groups.setdefault(key, []).append(clip)
arrays = [pybvh.batch_to_numpy(group, representation="6d") for group in groups.values()]
seconds = time.perf_counter() - t
me = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({
    "seconds": seconds,
    "files": len(clips),
    "frames": sum(len(a) for group in arrays for a in group),
    "peak_bytes": peak_bytes(),
    "cpu": me.ru_utime + me.ru_stime,
    "version": pybvh.__version__ if hasattr(pybvh, "__version__") else "?",
    "skipped": sorted({m.group(1).rsplit("/", 1)[-1] for w in skipped
                       if (m := re.search(r"skipping (.+?) \\(", str(w.message)))}),
}))
"""


PEER = "big: pybvh read_bvh_directory + batch_to_numpy(6d)"
SIX = "big: serial, rotations_6d only"
SIX_SAME = "big, the files pybvh reads: serial, rotations_6d only"


def same_files(big: Path, folder: Path, skipped: list[str]) -> Path:
    """The files of ``big`` that pybvh read (all but those it skipped), linked into ``folder``: the
    same work for both, so their times compare directly."""
    folder.mkdir(parents=True, exist_ok=True)
    skipped_names = set(skipped)
    for path in sorted(big.iterdir()):
        if path.name not in skipped_names:
            (folder / path.name).symlink_to(path.resolve())
    return folder


def corpus_files() -> list[Path]:
    return sorted(p for p in CORPUS.iterdir() if p.suffix.lower() == ".bvh")


def tile(folder: Path, files: int) -> Path:
    """``files`` links to the corpus's BVH files, round robin, in one folder."""
    sources = corpus_files()
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(files):
        src = sources[k % len(sources)]
        (folder / f"{k:05d}_{src.stem}.bvh").symlink_to(src)
    return folder


def small_files(folder: Path, files: int) -> Path:
    """``files`` copies of the corpus's files under :data:`SMALL_BYTES`, round robin, in one folder."""
    sources = [p for p in corpus_files() if p.stat().st_size < SMALL_BYTES]
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(files):
        src = sources[k % len(sources)]
        shutil.copyfile(src, folder / f"{k:05d}_{src.stem}.bvh")
    return folder


def ensure_peers(python: str) -> str | None:
    """The peers' own virtual environment (created on first use) with pybvh >= 0.9."""
    exe = PEERS / "bin" / "python"
    if not exe.exists():
        print(f"creating {PEERS} with pybvh and bvhio from PyPI ...", file=sys.stderr)
        subprocess.run([python, "-m", "venv", str(PEERS)], check=True)
    check = subprocess.run([str(exe), "-c", "import pybvh; pybvh.read_bvh_directory; pybvh.batch_to_numpy"])
    if check.returncode != 0:
        proc = subprocess.run([str(exe), "-m", "pip", "install", "-q", "pybvh>=0.9", "bvhio"])
        if proc.returncode != 0:
            return None
    return str(exe)


def run(python: str, code: str, *args: str) -> dict | None:
    proc = subprocess.run([python, "-c", PEAK + textwrap.dedent(code), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"  failed: {proc.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def process_cpu(pids: list[int]) -> float:
    """CPU seconds (user and system) the processes ``pids`` have used so far (Linux's /proc)."""
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / ticks
        except OSError:
            pass
    return total


def _import_kinema() -> None:
    import kinema.datasets.jobs  # noqa: F401


def start_cluster(untrimmed: bool):
    """A Dask LocalCluster of 2 worker processes with one thread each that has imported kinema.
    ``untrimmed``: its workers start as the README advises, without Dask's ``MALLOC_TRIM_THRESHOLD_=65536``
    (glibc's own default) and without the workers' profiler, else with Dask's defaults."""
    import dask
    from distributed import Client, LocalCluster

    advised = {
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
        "distributed.worker.profile.enabled": False,
    }
    setting = advised if untrimmed else {}
    with dask.config.set(setting):
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50
        )
    cluster.wait_for_workers(2)
    with Client(cluster) as client:
        client.run(_import_kinema)
    return cluster


def report(results: dict[str, dict], args: argparse.Namespace, load_before, load_after) -> None:
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"\ninputs: big, the corpus ({CORPUS.name}) tiled to {args.files} files; small, its files under "
        f"{SMALL_BYTES // 1000} KB copied to {args.small_files} files; cpus this process may use: {cpus}"
    )
    print(
        f"load average before: {' '.join(f'{x:.2f}' for x in load_before)}; "
        f"after: {' '.join(f'{x:.2f}' for x in load_after)}"
    )
    print(
        f"{'run':44s} {'files':>6s} {'seconds':>8s} {'files/s':>8s} {'frames/s':>10s} {'peak MB':>8s} "
        f"{'CPU s':>7s} {'workers':>8s}"
    )
    for name, r in results.items():
        print(
            f"{name:44s} {r['files']:6d} {r['seconds']:8.2f} {r['files'] / r['seconds']:8.1f} "
            f"{r['frames'] / r['seconds']:10.0f} {r['peak_bytes'] / 1e6:8.1f} {r['cpu']:7.1f} "
            f"{r.get('children_cpu', 0.0):8.1f}"
        )
    print("  (CPU s: the batch's own process; workers: its pool's processes, or the Dask workers')")

    def ratio(a: str, b: str, key: str = "seconds") -> str:
        if a not in results or b not in results:
            return "n/a"
        x, y = results[a], results[b]
        return (
            f"{x[key] / y[key]:.2f}x"
            if key == "seconds"
            else f"{(y['frames'] / y['seconds']) / (x['frames'] / x['seconds']):.2f}x"
        )

    print("\nratios (time of the first / time of the second; higher is faster):")
    for label in ("big", "small"):
        serial = f"{label}: serial"
        print(f"  {label:5s} --workers 2 vs serial:   {ratio(serial, f'{label}: --workers 2')}   (goal >= 1.6x)")
        print(f"  {label:5s} Dask 2 workers vs serial: {ratio(serial, f'{label}: Dask, 2 workers')}   (goal >= 1.6x)")
        trimmed = ratio(serial, f"{label}: Dask, 2 workers, Dask's trim")
        print(f"  {label:5s}   with Dask's MALLOC_TRIM_THRESHOLD_=65536: {trimmed}")
    peer, six = PEER, SIX
    print(
        f"  kinema serial (6D, written) vs pybvh (6D, in memory), the files pybvh reads: "
        f"{ratio(peer, SIX_SAME)} in time   (goal > 1x)"
    )
    print(
        f"  kinema serial (6D, written) vs pybvh (6D, in memory), all {args.files} files: {ratio(peer, six)} in "
        f"time, {ratio(peer, six, 'frames')} in frames per second"
    )
    print(f"  kinema serial (all features, written) vs pybvh (6D, in memory): {ratio(peer, 'big: serial')} in time")
    for label, a, b in (
        ("kinema serial", "big: serial", f"{args.memory} files: serial"),
        ("kinema --workers 2", "big: --workers 2", f"{args.memory} files: --workers 2"),
    ):
        if a in results and b in results:
            at_small, at_big = results[b]["peak_bytes"], results[a]["peak_bytes"]
            print(
                f"  parent peak memory, {label}: {at_small / 1e6:.0f} MB at {args.memory} files, "
                f"{at_big / 1e6:.0f} MB at {args.files} ({at_big / at_small:.2f}x)"
            )
    if peer in results:
        print(
            f"  pybvh read {results[peer]['files']} of {args.files} files ({results[peer]['frames']} frames; "
            f"kinema {results[six]['frames'] if six in results else '?'}): it skips what it cannot read"
        )


def ratios(results: dict[str, dict]) -> dict[str, float]:
    """The ratios :func:`report` prints, as numbers (the time of the first / the time of the second)."""
    pairs = {}
    for label in ("big", "small"):
        pairs[f"{label}: --workers 2 vs serial"] = (f"{label}: serial", f"{label}: --workers 2")
        pairs[f"{label}: Dask, 2 workers vs serial"] = (f"{label}: serial", f"{label}: Dask, 2 workers")
        pairs[f"{label}: Dask, 2 workers, Dask's trim vs serial"] = (
            f"{label}: serial",
            f"{label}: Dask, 2 workers, Dask's trim",
        )
    peer = PEER
    pairs["kinema 6D (written) vs pybvh 6D (in memory)"] = (peer, SIX)
    pairs["kinema 6D (written) vs pybvh 6D (in memory), the files pybvh reads"] = (peer, SIX_SAME)
    pairs["kinema all features (written) vs pybvh 6D (in memory)"] = (peer, "big: serial")
    out = {
        name: results[a]["seconds"] / results[b]["seconds"] for name, (a, b) in pairs.items() if {a, b} <= set(results)
    }
    six = SIX
    if {peer, six} <= set(results):
        out["kinema 6D (written) vs pybvh 6D (in memory), frames per second"] = (
            results[six]["frames"] / results[six]["seconds"]
        ) / (results[peer]["frames"] / results[peer]["seconds"])
    return out


def profile(args: argparse.Namespace) -> None:
    """Where the 6D batch's time goes, by stage (cumulative time under cProfile, which slows Python code
    more than NumPy's: the shares are a guide, not a measurement)."""
    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="kinema-bench-datasets-"))
    try:
        res = run(sys.executable, PROFILE_RUN, str(tile(work / "big", args.files)), str(work / "out"))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if res is None:
        return
    print(f"kinema batch features --features rotations_6d, {args.files} files, serial, under cProfile")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in load_before)}")
    for stage, seconds in sorted(res["stages"].items(), key=lambda kv: -kv[1]):
        print(f"  {stage:32s} {seconds:7.2f} s  {100 * seconds / res['total']:5.1f}%")
    rest = res["total"] - sum(res["stages"].values())
    print(
        f"  {'the rest':32s} {rest:7.2f} s  {100 * rest / res['total']:5.1f}%\n  {'in all':32s} {res['total']:7.2f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=1000)
    parser.add_argument("--small-files", type=int, default=756)
    parser.add_argument("--memory", type=int, default=100, help="files for the memory comparison")
    parser.add_argument("--no-peers", action="store_true")
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument("--no-dask-trim", action="store_true", help="no Dask run with Dask's default environment")
    only = parser.add_mutually_exclusive_group()
    only.add_argument(
        "--scaling-only", action="store_true", help="serial, --workers 2 and Dask only (a short run for a quiet moment)"
    )
    only.add_argument("--features-only", action="store_true", help="kinema's 6D batch (serial) and pybvh's only")
    parser.add_argument("--repeat", type=int, default=3, help="rounds of every run (the best of each is kept)")
    parser.add_argument(
        "--profile", action="store_true", help="only where the 6D batch's time goes (cProfile, one run on big)"
    )
    parser.add_argument("--json", type=Path, help="also write the results, ratios and load averages here")
    args = parser.parse_args()
    if not CORPUS.is_dir():
        sys.exit(f"the BVH corpus is not at {CORPUS}: set KINEMA_BVH_CORPUS")

    if args.profile:
        return profile(args)
    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="kinema-bench-datasets-"))
    inputs = {"big": tile(work / "big", args.files)}
    if not args.features_only:
        inputs["small"] = small_files(work / "small", args.small_files)
    memory = tile(work / "memory", args.memory)
    all_features = "positions,rotations_6d,root_velocity,joint_velocities,contacts"
    results: dict[str, dict] = {}
    peer = None if args.no_peers or args.scaling_only else ensure_peers(sys.executable)
    if not args.no_dask and importlib.util.find_spec("distributed") is None:
        print("  Dask is not installed (pip install 'kinema[dask]'): no Dask run", file=sys.stderr)
        args.no_dask = True

    def keep(name: str, res: dict | None) -> None:
        if res and (name not in results or res["seconds"] < results[name]["seconds"]):
            results[name] = res  # the best of the repeats: the run least slowed by other work

    def kinema(name: str, src: Path, workers: int = 1, dask: str = "", features: str = all_features) -> None:
        print(f"  {name} ...", file=sys.stderr, flush=True)
        shutil.rmtree(work / "out", ignore_errors=True)  # every run writes afresh, nothing to replace
        cluster = start_cluster(dask == "untrimmed") if dask else None  # idle otherwise: its workers use CPU
        os.sync()  # every run starts with no other run's writes still to flush
        try:
            pids = [w.pid for w in cluster.workers.values()] if cluster is not None else []
            before = process_cpu(pids)
            address = cluster.scheduler_address if cluster is not None else ""
            res = run(sys.executable, KINEMA_RUN, str(src), str(work / "out"), str(workers), address, features)
            if res and cluster is not None:
                res["children_cpu"] = process_cpu(pids) - before
        finally:
            if cluster is not None:
                cluster.close()
        keep(name, res)

    try:
        # every run once per round, rounds one after another: a busy spell on the shared machine slows
        # one round of everything, and the best of each is kept
        for _ in range(args.repeat):
            for label, src in () if args.features_only else inputs.items():
                kinema(f"{label}: serial", src)
                kinema(f"{label}: --workers 2", src, workers=2)
                if not args.no_dask:
                    kinema(f"{label}: Dask, 2 workers", src, dask="untrimmed")
                    if not args.no_dask_trim:
                        kinema(f"{label}: Dask, 2 workers, Dask's trim", src, dask="default")
            if args.scaling_only:
                continue
            if peer:
                print("  pybvh read_bvh_directory + batch_to_numpy ...", file=sys.stderr, flush=True)
                res = run(peer, PYBVH_RUN, str(inputs["big"]))
                keep(PEER, res)
                if res and "same" not in inputs:
                    inputs["same"] = same_files(inputs["big"], work / "same", res.get("skipped", []))
            kinema(SIX, inputs["big"], features="rotations_6d")
            if "same" in inputs:
                kinema(SIX_SAME, inputs["same"], features="rotations_6d")
            if not args.features_only:
                kinema(f"{args.memory} files: serial", memory)
                kinema(f"{args.memory} files: --workers 2", memory, workers=2)
    finally:
        shutil.rmtree(work, ignore_errors=True)  # the outputs run to gigabytes
    load_after = os.getloadavg()
    report(results, args, load_before, load_after)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        data = {
            "files": args.files,
            "small_files": args.small_files,
            "repeat": args.repeat,
            "load_before": load_before,
            "load_after": load_after,
            "results": results,
            "ratios": ratios(results),
        }
        args.json.write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
