#!/usr/bin/env python3
"""Issue 14's speed goals (section 2) in one run: one table of goal, measured ratio, met or not.

    python benchmarks/bench_goals.py [--quick] [--only fk,write,dask,features,mp4] [--json PATH]

Goals (issue 14, section 2):

* FK: kinema >= 10x pybvh, at a load average <= 1; write: kinema >= 5x pybvh
  (``bench_core.py --only FK,write --no-bvhio --joints 0``: 50,000 frames, best of 7 fresh processes);
* a local pool of 2 processes (``--workers 2``) and Dask with 2 local workers each >= 1.6x serial, on the
  1,000-file input and on the 756 small files (``bench_datasets.py --scaling-only --no-dask-trim``, best
  of 3; the Dask runs are the ones with the worker environment the README advises);
* ``kinema batch features --features rotations_6d``, written, faster than pybvh 0.9's in-memory
  ``read_bvh_directory`` + ``batch_to_numpy("6d")`` on the same files: the 758 of the 1,000 that pybvh
  reads (it skips the rest; ``bench_datasets.py --features-only``, best of 3);
* ``kinema render`` to MP4 at 1280x720 of the bundled 120 fps CMU clip at least real time
  (``bench_viewer.py render --goal-only``, best of 3).

Each section is the existing script, run as a fresh process with its own flags and ``--json``; this
script only reads their JSON, so every figure is measured the way the script that owns it measures it
(their own tables go to stderr as they run). The table goes to stdout and, with each section's full
JSON, the wall time it took and the load averages, to ``benchmarks/out/goals.json`` (or ``--json``).
kinema's bytecode is compiled first (as an installed package has it; :func:`compile_bytecode`).
The load average (1, 5, 15 min; ``os.getloadavg``) is taken before and after each section and the
whole run: on the shared 2-core machine other work slows every figure, and a section's own processes
raise the load the next one starts at. The FK goal holds at a load <= 1: its row says so when the
load before it was higher.

``--quick`` is a smoke check, not a measurement: 10,000 frames and best of 3 for FK and write, 300 and
227 files and one round for the datasets (where the pool's and Dask's start-up then weighs more than
on the full inputs), one render: about a minute and a half. The full run takes 10 to 15 minutes on
the 2-core machine, most of it the datasets' three rounds. ``--only`` runs some sections (fk and
write are one section, run together).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "out" / "goals.json"
NAMES = ("fk", "write", "dask", "features", "mp4")

# section: (the goals it measures, script and its flags, extra flags for --quick)
SECTIONS = {
    "core": (
        ("fk", "write"),
        ["bench_core.py", "--no-bvhio", "--joints", "0"],
        ["--frames", "10000", "--repeat", "3"],
    ),
    "dask": (
        ("dask",),
        ["bench_datasets.py", "--scaling-only", "--no-dask-trim"],
        ["--files", "300", "--small-files", "227", "--repeat", "1"],
    ),
    "features": (
        ("features",),
        ["bench_datasets.py", "--features-only"],
        ["--files", "300", "--repeat", "1"],
    ),
    "mp4": (
        ("mp4",),
        ["bench_viewer.py", "render", "--goal-only"],
        ["--runs", "1"],
    ),
}

# goal rows: (--only name, goal, section, where its ratio is in the section's JSON, comparison, target);
# the goal's sizes are the section's own (the full defaults until it has run)
SIZES = {"frames": 50000, "files": 1000, "small_files": 756}
GOALS = [
    ("fk", "FK: kinema vs pybvh, {frames} frames (at load <= 1)", "core", ("ratios", "FK vs pybvh"), ">=", 10.0),
    ("write", "write: kinema vs pybvh, {frames} frames", "core", ("ratios", "write vs pybvh"), ">=", 5.0),
    ("dask", "{files} files: --workers 2 vs serial", "dask", ("ratios", "big: --workers 2 vs serial"), ">=", 1.6),
    (
        "dask",
        "{files} files: Dask, 2 workers vs serial",
        "dask",
        ("ratios", "big: Dask, 2 workers vs serial"),
        ">=",
        1.6,
    ),
    (
        "dask",
        "{small_files} small files: --workers 2 vs serial",
        "dask",
        ("ratios", "small: --workers 2 vs serial"),
        ">=",
        1.6,
    ),
    (
        "dask",
        "{small_files} small files: Dask, 2 workers vs serial",
        "dask",
        ("ratios", "small: Dask, 2 workers vs serial"),
        ">=",
        1.6,
    ),
    (
        "features",
        "batch features 6D (written) vs pybvh, the files it reads",
        "features",
        ("ratios", "kinema 6D (written) vs pybvh 6D (in memory), the files pybvh reads"),
        ">",
        1.0,
    ),
    ("mp4", "MP4 1280x720 of the 120 fps clip vs real time", "mp4", ("renders", 0, "real_time"), ">=", 1.0),
]


def run_section(name: str, quick: bool, work: Path, extra: list[str]) -> dict:
    """One section: its script in a fresh process (its output to stderr), its JSON, the load around it."""
    _, argv, quick_argv = SECTIONS[name]
    path = work / f"{name}.json"
    command = [sys.executable, str(HERE / argv[0]), *argv[1:], *(quick_argv if quick else []), *extra]
    command += ["--json", str(path)]
    print(f"\n== {name}: {' '.join(command[1:])}", file=sys.stderr, flush=True)
    load_before = os.getloadavg()
    began = time.perf_counter()
    proc = subprocess.run(command, stdout=sys.stderr)  # the table goes to stdout alone
    seconds = time.perf_counter() - began
    section = {"command": command[1:], "seconds": seconds, "load_before": load_before, "load_after": os.getloadavg()}
    if proc.returncode != 0 or not path.exists():
        section["error"] = f"exit status {proc.returncode}" if proc.returncode else "no JSON written"
        print(f"== {name}: failed ({section['error']})", file=sys.stderr)
    else:
        section["data"] = json.loads(path.read_text())
    return section


def lookup(data: dict, where: tuple) -> float | None:
    try:
        for key in where:
            data = data[key]
    except (KeyError, IndexError, TypeError):
        return None
    return float(data)


def rows(sections: dict[str, dict], only: set[str]) -> list[dict]:
    out = []
    for name, goal, section, where, op, target in GOALS:
        if name not in only:
            continue
        sec = sections[section]
        sizes = {k: f"{sec.get('data', {}).get(k, v):,}" for k, v in SIZES.items()}
        ratio = lookup(sec["data"], where) if "data" in sec else None
        if ratio is None:
            result = "not measured"
        else:
            result = "met" if (ratio >= target if op == ">=" else ratio > target) else "not met"
            if name == "fk" and sec["load_before"][0] > 1:
                result += " (load > 1)"
        out.append(
            {
                "goal": goal.format(**sizes),
                "target": f"{op} {target:g}x",
                "ratio": ratio,
                "result": result,
                "section": section,
                "load_before": sec["load_before"],
                "load_after": sec["load_after"],
            }
        )
    return out


def _load(load) -> str:  # noqa: ANN001 - a tuple or JSON's list
    return " ".join(f"{x:.2f}" for x in load)


def table(result: dict) -> str:
    lines = [
        f"issue 14 goals{' (--quick: a smoke check, small inputs, noisy)' if result['quick'] else ''}, "
        f"{result['cpus']} cpus, {time.strftime('%Y-%m-%d %H:%M', time.localtime(result['started']))}",
        f"{'goal':50s} {'target':>7s} {'measured':>9s} {'result':18s} {'load before':>15s} {'load after':>15s}",
    ]
    for row in result["rows"]:
        ratio = f"{row['ratio']:.2f}x" if row["ratio"] is not None else "n/a"
        lines.append(
            f"{row['goal']:50s} {row['target']:>7s} {ratio:>9s} {row['result']:18s} "
            f"{_load(row['load_before']):>15s} {_load(row['load_after']):>15s}"
        )
    met = sum(row["result"].startswith("met") for row in result["rows"])
    lines.append(f"{met} of {len(result['rows'])} goals met")
    lines.append("sections (load average 1, 5, 15 min before -> after; wall time):")
    for name, sec in result["sections"].items():
        failed = f"  FAILED: {sec['error']}" if "error" in sec else ""
        lines.append(
            f"  {name:9s} {_load(sec['load_before'])} -> {_load(sec['load_after'])}  {sec['seconds']:7.1f} s{failed}"
        )
    lines.append(
        f"  {'overall':9s} {_load(result['load_before'])} -> {_load(result['load_after'])}  {result['seconds']:7.1f} s"
    )
    return "\n".join(lines)


def compile_bytecode() -> str:
    """Compile kinema's modules as ``pip install`` does, so spawned workers import from bytecode: where
    ``PYTHONDONTWRITEBYTECODE`` is set (as on the development machine) an editable install has none, and
    every worker would compile kinema again at its start (0.2-0.3 s each, measured at load 1)."""
    import compileall

    import kinema

    package = Path(kinema.__file__).parent
    compileall.compile_dir(str(package), quiet=1)
    return str(package)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small inputs and few repeats: a smoke check")
    parser.add_argument("--only", default=",".join(NAMES), help=f"comma-separated goals among {','.join(NAMES)}")
    parser.add_argument("--json", type=Path, default=OUT, help=f"where the table goes as JSON (default {OUT})")
    args = parser.parse_args()
    only = {name.strip() for name in args.only.split(",") if name.strip()}
    if not only or only - set(NAMES):
        parser.error(f"--only takes some of {','.join(NAMES)}")

    result = {"quick": args.quick, "only": sorted(only), "cpus": os.cpu_count(), "started": time.time()}
    result["bytecode_compiled"] = compile_bytecode()
    result["load_before"] = os.getloadavg()
    began = time.perf_counter()
    sections: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="kinema-bench-goals-") as work:
        for name, (goals, _, _) in SECTIONS.items():
            if not only & set(goals):
                continue
            extra = []
            if name == "core":  # bench_core's tasks by name: FK, write or both, in one run
                extra = ["--only", ",".join({"fk": "FK", "write": "write"}[g] for g in goals if g in only)]
            sections[name] = run_section(name, args.quick, Path(work), extra)
    result["seconds"] = time.perf_counter() - began
    result["load_after"] = os.getloadavg()
    result["rows"] = rows(sections, only)
    result["sections"] = sections
    text = table(result)
    print("\n" + text)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
