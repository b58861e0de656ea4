#!/usr/bin/env python3
"""Core benchmark: read, write, forward kinematics and peak memory, side by side with peers.

    python benchmarks/bench_core.py [--frames 50000] [--repeat 7] [--busy 1] [--no-bvhio]
                                    [--only FK,write] [--json PATH]

Input: ``../shared/bench/make_big_bvh.py`` (a CMU skeleton, 31 joints, rows repeated).
Peers (pybvh, bvhio) install from PyPI into their own virtual environment
(``benchmarks/out/peers``), never into kinema's. Every measurement runs in a fresh
process, in one run, the tasks taking turns (so that kinema and its peers meet the same
spells of load), and the best of ``--repeat`` runs is reported, with the machine's load
average before and after (other work on the machine slows every figure).

Goals: read >= 1.2x faster than pybvh in one process (no child process, no thread) and
peak memory while reading <= 2x the float64 channel array (issue 7); FK >= 10x faster than
pybvh at a load average <= 1 and write >= 5x faster than pybvh (issue 14, section 2).
kinema's FK and writer use both cores of the development machine, so other work on the
machine costs them more than the one-thread peers: ``--busy 1`` keeps one core busy with a
spinning process for a second, informative run. CPU seconds (all threads) and minor page
faults are printed beside the wall time. ``--json PATH`` also writes the results, ratios and
load averages as JSON (``bench_goals.py`` reads it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SHARED = ROOT.parent / "shared"
PEERS = HERE / "out" / "peers"

# Each task runs in its own process: `setup` is untimed, `run` is timed, and the
# peak resident memory of `run` above the memory before it is reported too.
TASKS = {
    "numpy floor (loadtxt of MOTION rows)": (
        "kinema",
        """
import io, numpy as np
data = open(PATH, 'rb').read()
start = data.index(b'Frame Time'); start = data.index(b'\\n', start) + 1
block = data[start:]
""",
        "np.loadtxt(io.BytesIO(block), comments=None, ndmin=2)",
    ),
    "kinema read": ("kinema", "import kinema", "kinema.read_bvh(PATH)"),
    "kinema FK": ("kinema", "import kinema; m = kinema.read_bvh(PATH)", "m.world()"),
    "kinema write": ("kinema", "import kinema; m = kinema.read_bvh(PATH)", "kinema.write_bvh(m, OUT)"),
    "pybvh read": ("peers", "import pybvh", "pybvh.read_bvh_file(PATH)"),
    "pybvh FK": ("peers", "import pybvh; b = pybvh.read_bvh_file(PATH)", "b.joint_positions()"),
    "pybvh write": ("peers", "import pybvh; b = pybvh.read_bvh_file(PATH)", "b.write(OUT)"),
    "bvhio read": ("peers", "import bvhio", "bvhio.readAsBvh(PATH)"),
    "bvhio write": ("peers", "import bvhio; b = bvhio.readAsBvh(PATH)", "bvhio.writeBvh(OUT, b)"),
    # bvhio poses one frame at a time in Python: time SUBSET frames and scale up
    "bvhio FK": (
        "peers",
        """
import bvhio
root = bvhio.readAsHierarchy(PATH)
joints = [j for j, *_ in root.layout()]
def fk():
    out = []
    for f in range(SUBSET):
        root.loadPose(f)
        out.append([tuple(j.PositionWorld) for j in joints])
    return out
""",
        "fk()",
    ),
}

WORKER = """
import json, resource, sys, threading, time, gc
PATH, OUT, SUBSET, REPEAT = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
{setup}
def rss():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * resource.getpagesize()
def children_cpu():
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return c.ru_utime + c.ru_stime
gc.collect()
before, children, threads = rss(), children_cpu(), threading.active_count()
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
cpu = time.process_time()
t = time.perf_counter()
result = {run}
best = time.perf_counter() - t
cpu = time.process_time() - cpu
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({{"seconds": best, "cpu": cpu, "peak_bytes": max(0, peak - before), "faults": faults,
                  "children_cpu": children_cpu() - children, "threads": threading.active_count() - threads}}))
"""


def ensure_peers(python: str) -> str | None:
    """The peers' own virtual environment (created on first use)."""
    exe = PEERS / "bin" / "python"
    if not exe.exists():
        print(f"creating {PEERS} with pybvh and bvhio from PyPI ...", file=sys.stderr)
        subprocess.run([python, "-m", "venv", str(PEERS)], check=True)
        proc = subprocess.run([str(exe), "-m", "pip", "install", "-q", "pybvh", "bvhio"])
        if proc.returncode != 0:
            return None
    return str(exe)


def run_once(python: str, name: str, path: Path, out: Path, subset: int) -> dict | None:
    """One fresh process for task ``name``: no warm caches inside the library."""
    _, setup, run = TASKS[name]
    code = WORKER.format(setup=textwrap.dedent(setup).strip(), run=run)
    proc = subprocess.run([python, "-c", code, str(path), str(out), str(subset), "1"], capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"  {name}: failed: {proc.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return None
    return json.loads(proc.stdout.strip().splitlines()[-1])


def best(runs: list[dict]) -> dict:
    return {
        "seconds": min(r["seconds"] for r in runs),
        "cpu": min(r["cpu"] for r in runs),
        "peak_bytes": min(r["peak_bytes"] for r in runs),
        "faults": min(r["faults"] for r in runs),
        "children_cpu": max(r["children_cpu"] for r in runs),
    }


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="kinema-bench-") as work:  # ~150 MB of files: removed at the end
        run_all(Path(work))


def spinners(count: int) -> list[subprocess.Popen]:
    """``count`` processes that keep a core busy each until they are killed."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]


def run_all(work: Path) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=50000)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--subset", type=int, default=200, help="frames for bvhio's per-frame FK (scaled up)")
    parser.add_argument("--no-peers", action="store_true")
    parser.add_argument("--no-bvhio", action="store_true", help="pybvh only (bvhio takes minutes)")
    parser.add_argument("--busy", type=int, default=0, help="cores to keep busy while measuring (informative)")
    parser.add_argument(
        "--only", default="", help="run only the tasks whose name contains one of these texts (comma-separated)"
    )
    parser.add_argument("--joints", type=int, default=20000, help="joints of the hostile header (0: skip it)")
    parser.add_argument("--json", type=Path, help="also write the results, ratios and load averages here")
    args = parser.parse_args()

    busy = spinners(args.busy)
    try:
        measure(args, work)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()


def measure(args: argparse.Namespace, work: Path) -> None:
    load_before = os.getloadavg()
    big = work / "big.bvh"
    subprocess.run(
        [sys.executable, str(SHARED / "bench" / "make_big_bvh.py"), str(big), "--frames", str(args.frames)], check=True
    )
    pythons = {"kinema": sys.executable}
    if not args.no_peers:
        peer = ensure_peers(sys.executable)
        if peer:
            pythons["peers"] = peer

    only = args.only.split(",")
    names = [
        name
        for name, (env, _, _) in TASKS.items()
        if env in pythons and any(o in name for o in only) and not (args.no_bvhio and name.startswith("bvhio"))
    ]
    runs: dict[str, list[dict]] = {name: [] for name in names}
    failed: set[str] = set()  # reported once, not run again
    # round robin: every task once, then every task again, so that each sees the same spells
    # of load on the shared machine; bvhio takes many seconds a call: once is enough for it
    for rep in range(args.repeat):
        for i, name in enumerate(names):
            if name in failed or (rep and name.startswith("bvhio")):
                continue
            one = run_once(pythons[TASKS[name][0]], name, big, work / f"out-{i}.bvh", args.subset)
            if one is None:
                failed.add(name)
                continue
            runs[name].append(one)
            print(f"  {name:40s} {one['seconds']:8.3f} s  (run {rep + 1})", file=sys.stderr)
    results: dict[str, dict] = {}
    for name in names:
        if not runs[name]:
            continue
        res = best(runs[name])
        if name == "bvhio FK":
            res["seconds"] *= args.frames / args.subset
            res["cpu"] *= args.frames / args.subset
            res["note"] = f"measured on {args.subset} frames, scaled"
        results[name] = res
    load_after = os.getloadavg()

    channels = args.frames * 96 * 8
    print(
        f"\ninput: {args.frames} frames x 96 channels, {big.stat().st_size / 1e6:.1f} MB of text; "
        f"float64 channel array {channels / 1e6:.1f} MB; cpus {os.cpu_count()}; best of {args.repeat}"
    )
    print(f"load average (1, 5, 15 min): before {_load(load_before)}, after {_load(load_after)}")
    if args.busy:
        print(f"with {args.busy} core(s) kept busy by a spinning process")
    print(f"{'task':42s} {'seconds':>9s} {'cpu s':>9s} {'peak MB':>9s} {'faults':>8s}")
    for name, res in results.items():
        note = f"  ({res['note']})" if "note" in res else ""
        if res["children_cpu"]:
            note += f"  (child processes: {res['children_cpu']:.3f} cpu s)"
        print(
            f"{name:42s} {res['seconds']:9.3f} {res['cpu']:9.3f} {res['peak_bytes'] / 1e6:9.1f}"
            f" {res['faults']:8d}{note}"
        )

    def ratio(peer: str, ours: str, key: str = "seconds") -> str:
        if peer in results and ours in results:
            return f"{results[peer][key] / results[ours][key]:.2f}x"
        return "n/a"

    if args.json:
        ratios = {
            f"{kind} vs {peer}": results[f"{peer} {kind}"]["seconds"] / results[f"kinema {kind}"]["seconds"]
            for kind in ("read", "FK", "write")
            for peer in ("pybvh", "bvhio")
            if f"{peer} {kind}" in results and f"kinema {kind}" in results
        }
        _write_json(
            args.json,
            {
                "frames": args.frames,
                "repeat": args.repeat,
                "busy": args.busy,
                "load_before": load_before,
                "load_after": load_after,
                "results": results,
                "ratios": ratios,  # peer time / kinema time
            },
        )

    print("\nratios (peer time / kinema time; higher is better for kinema):")
    one = "  NOT ONE PROCESS" if results.get("kinema read", {}).get("children_cpu", 0) else ""
    print(f"  read  vs pybvh:  {ratio('pybvh read', 'kinema read')}   (goal >= 1.2x, one process){one}")
    if "pybvh read" in results and "kinema read" in results:  # both one thread: CPU time shows past the load
        cpu_ratio = results["pybvh read"]["cpu"] / results["kinema read"]["cpu"]
        print(f"  read  vs pybvh in CPU time:  {cpu_ratio:.2f}x")
    print(f"  read  vs bvhio:  {ratio('bvhio read', 'kinema read')}")
    print(f"  read  vs numpy floor: {ratio('numpy floor (loadtxt of MOTION rows)', 'kinema read')}")
    print(f"  FK    vs pybvh:  {ratio('pybvh FK', 'kinema FK')}   (goal >= 10x at a load <= 1)")
    print(f"  FK    vs pybvh in CPU time (kinema's threads summed):  {ratio('pybvh FK', 'kinema FK', 'cpu')}")
    print(f"  FK    vs bvhio:  {ratio('bvhio FK', 'kinema FK')}")
    print(f"  write vs pybvh:  {ratio('pybvh write', 'kinema write')}   (goal >= 5x)")
    print(f"  write vs pybvh in CPU time (kinema's threads summed):  {ratio('pybvh write', 'kinema write', 'cpu')}")
    print(f"  write vs bvhio:  {ratio('bvhio write', 'kinema write')}")
    if "kinema read" in results:
        print(
            f"  peak memory while reading: {results['kinema read']['peak_bytes'] / channels:.2f}x the channel array"
            "   (goal <= 2x)"
        )
    if args.joints and not args.only:
        hostile_headers(args.joints, work, min(args.repeat, 3))
        print(f"load average after the hostile headers: {_load(os.getloadavg())}")


def hostile_headers(joints: int, work: Path, repeat: int) -> None:
    """Read and ``kinema info`` a hierarchy ``joints`` deep whose joints all share one name,
    and one as wide (a root with that many children of one name), each in a fresh process."""
    import time

    cases = {"deep": [-1] + list(range(joints - 1)), "wide": [-1] + [0] * (joints - 1)}
    print(f"\nhostile headers: {joints} joints all named 'Joint' (issue 7: a few seconds each)")
    print(f"{'file':6s} {'MB':>6s} {'read s':>8s} {'info s':>8s}")
    for kind, parents in cases.items():
        path = work / f"{kind}.bvh"
        path.write_bytes(_same_name_file(parents))
        times = []
        for command in (
            [sys.executable, "-W", "ignore", "-c", f"import kinema; kinema.read_bvh({str(path)!r})"],
            [sys.executable, "-m", "kinema", "info", str(path)],
        ):
            best = float("inf")
            for _ in range(repeat):
                start = time.perf_counter()
                subprocess.run(command, check=True, capture_output=True)
                best = min(best, time.perf_counter() - start)
            times.append(best)
        print(f"{kind:6s} {path.stat().st_size / 1e6:6.1f} {times[0]:8.2f} {times[1]:8.2f}")
    print("(each including Python's start and kinema's import)")


def _same_name_file(parents: list[int]) -> bytes:
    children: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents[1:], 1):
        children[p].append(j)
    lines = ["HIERARCHY"]
    stack = [(0, False)]
    while stack:
        j, close = stack.pop()
        if close:
            lines.append("}")
            continue
        lines += [
            ("ROOT" if j == 0 else "JOINT") + " Joint",
            "{",
            "OFFSET 0 1 0",
            "CHANNELS 3 Zrotation Xrotation Yrotation",
        ]
        if not children[j]:
            lines += ["End Site", "{", "OFFSET 0 1 0", "}"]
        stack.append((j, True))
        stack.extend((k, False) for k in reversed(children[j]))
    row = " ".join(["0"] * (3 * len(parents)))
    lines += ["MOTION", "Frames: 2", "Frame Time: 0.033333", row, row]
    return ("\n".join(lines) + "\n").encode()


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {path}", file=sys.stderr)


def _load(load: tuple[float, float, float]) -> str:
    return " ".join(f"{x:.2f}" for x in load)


if __name__ == "__main__":
    main()
