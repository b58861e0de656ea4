#!/usr/bin/env python3
"""Data-driven synthesis benchmark: databases, search, synthesis, motion graphs, the steered character.

    python benchmarks/bench_synthesis.py [--repeat 3] [--no-peers] [--only TEXT]

1. Database build time: the mocap-db's four usable clips and LaFAN1's four minutes of walking
   (``lafan1_bvhtools_test.bvh`` from frame 100, after its T-pose), both with mirror images.
2. Search time per query (one query at a time, as synthesis asks): LaFAN1's features replicated
   to 30,000 and 500,000 rows, KD-tree and brute force. Goal: at most 2 ms at 30,000 rows. And on
   LaFAN1's own rows, near a row's features with its clip's 1/3 s around it left out (the matcher's
   search: a second, wider query when the nearest is inside).
3. Frames synthesized per second: a scripted 60 s control (starts, stops, turns) on both databases.
4. Motion-graph build time on the whole four-minute LaFAN1 clip (goal under 30 s) and on the
   mocap-db, side by side with fairmotion's ``MotionGraph.construct`` on the same clips (its own
   virtual environment, benchmarks/out/fairmotion, created on first use with ``--no-deps``:
   fairmotion 0.0.4 pins torch 1.4, which its motion graph does not import; its
   ``Skeleton.num_end_effectors`` reads ``Joint.child_joint``, which its ``Joint`` calls
   ``child_joints``, so the worker aliases the one to the other before it constructs a graph).
5. ``kinema play`` frames per second on the mocap-db in a real glfw window under Xvfb (buffer
   swaps included), W held, in each drawing mode (boxes, as it starts). Goal: 60. (An offscreen
   context's ``finish`` here returns before llvmpipe has rasterized, so offscreen rates overstate.)

Times are the best of ``--repeat`` runs; the machine's load is printed before and after.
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

import numpy as np
from _bench import best, play_window

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[1] / "shared"
MOCAP = SHARED / "mocap-db"
LAFAN = SHARED / "bvh-corpus" / "lafan1_bvhtools_test.bvh"
CLIPS = [
    "games105_idle.bvh",
    "games105_walkF.bvh",
    "games105_walk_and_turn_left.bvh",
    "games105_walk_and_turn_right.bvh",
]
PEER = HERE / "out" / "fairmotion"

FAIRMOTION = """
import json, logging, sys, time
logging.disable(logging.INFO)
from fairmotion.core import velocity
from fairmotion.data import bvh
from fairmotion.ops import motion as motion_ops
from fairmotion.tasks.motion_graph import motion_graph as graph
from fairmotion.utils import utils
from fairmotion.core import motion as fm_motion
# fairmotion 0.0.4 (PyPI) counts end effectors through Joint.child_joint, which its Joint names child_joints
fm_motion.Joint.child_joint = property(lambda joint: joint.child_joints)
fps, scale, files = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3:]
loading = time.perf_counter()
y, z = utils.str_to_axis("y"), utils.str_to_axis("z")
motions = [bvh.load(f, scale=scale, v_up_skel=y, v_face_skel=z, v_up_env=y) for f in files]  # in metres
fps = motions[0].fps  # fairmotion's reading of the rate (it rounds 0.016667 s to 60 frames/s)
motions = [m if abs(m.fps - fps) < 0.01 * fps else motion_ops.resample(m, fps) for m in motions]
skel = motions[0].skel
with_velocity = []
for m in motions:
    m.set_skeleton(skel)
    with_velocity.append(velocity.MotionWithVelocity.from_motion(m))
began = time.perf_counter()
loaded = began - loading
mg = graph.MotionGraph(motions=with_velocity, motion_files=files, skel=skel, fps=fps)
# the weights and threshold of fairmotion's own motion_graph/main.py; one worker: the same cores as kinema
mg.construct(w_joint_pos=8.0, w_joint_vel=2.0, w_root_pos=0.5, w_root_vel=1.5, w_ee_pos=3.0, w_ee_vel=1.0,
             w_trajectory=1.0, diff_threshold=5.0, num_workers=1)
mg.reduce(method="scc")
print(json.dumps({"seconds": time.perf_counter() - began, "load_s": loaded, "nodes": mg.graph.number_of_nodes(),
                  "edges": mg.graph.number_of_edges()}))
"""


def databases(repeat: int) -> dict:
    import kinema
    from kinema.synthesis import build_database

    mocap = [kinema.read_bvh(MOCAP / c) for c in CLIPS]
    lafan = kinema.read_bvh(LAFAN)[100:]
    t_mocap, db_mocap = best(lambda: build_database(mocap, CLIPS, mirror=True), repeat)
    t_lafan, db_lafan = best(lambda: build_database([lafan], [LAFAN.name], mirror=True), repeat)
    print(
        f"database build: mocap-db {db_mocap.num_rows} rows in {t_mocap * 1e3:.0f} ms; "
        f"LaFAN1 {db_lafan.num_rows} rows in {t_lafan * 1e3:.0f} ms"
    )
    return {"mocap": db_mocap, "lafan": db_lafan, "times": {"mocap_s": t_mocap, "lafan_s": t_lafan}}


def search(db, repeat: int, queries: int = 2000) -> dict:
    from kinema.synthesis.search import FeatureIndex

    rng = np.random.default_rng(0)
    base = db.features[db.valid]
    out = {}
    for rows in (30_000, 500_000):
        table = np.resize(base, (rows, base.shape[1]))  # replicated features
        began = time.perf_counter()
        index = FeatureIndex(table, np.arange(rows))
        built = time.perf_counter() - began
        q = table[rng.integers(0, rows, queries)] + rng.normal(scale=0.3, size=(queries, table.shape[1]))

        def one_by_one(q: np.ndarray = q, index: FeatureIndex = index) -> None:
            for x in q:
                index.nearest(x)

        t_tree, _ = best(one_by_one, repeat)
        few = q[:100]

        def brute(few: np.ndarray = few, table: np.ndarray = table) -> None:
            for x in few:  # every distance, one query at a time
                int(np.argmin(np.einsum("nd,nd->n", table - x, table - x)))

        t_brute, _ = best(brute, 1)
        per_tree, per_brute = t_tree / queries * 1e3, t_brute / len(few) * 1e3
        out[rows] = {"tree_ms": per_tree, "brute_ms": per_brute, "build_s": built}
        print(
            f"search at {rows} rows ({table.shape[1]} features): KD-tree {per_tree:.3f} ms/query, brute force "
            f"{per_brute:.2f} ms/query ({per_brute / per_tree:.0f}x), tree built in {built:.2f} s"
            + ("   (goal <= 2 ms)" if rows == 30_000 else "")
        )
    out["window"] = search_around(db, repeat, queries)
    return out


def search_around(db, repeat: int, queries: int) -> dict:
    """As the matcher searches: near a row's own features, the rows of its clip within 1/3 s left out."""
    rng = np.random.default_rng(1)
    rows = np.flatnonzero(db.valid)
    at = rng.choice(rows, queries)
    q = db.features[at] + rng.normal(scale=0.05, size=(queries, db.features.shape[1]))
    w = int(round(db.fps / 3))
    spans = [(int(max(a - w, db.starts[db.clip_of[a]])), int(a + w + 1)) for a in at]

    def plain() -> None:
        for x in q:
            db.index.nearest(x)

    def around() -> None:
        for x, span in zip(q, spans):
            db.index.nearest(x, span)

    t_plain, _ = best(plain, repeat)
    t_around, _ = best(around, repeat)
    inside = np.mean([db.index.nearest(x)[0] in range(*span) for x, span in zip(q, spans)])
    out = {"plain_ms": t_plain / queries * 1e3, "window_ms": t_around / queries * 1e3, "first_inside": float(inside)}
    print(
        f"search at {db.num_rows} rows leaving out 1/3 s around the row: {out['window_ms']:.3f} ms/query "
        f"({out['plain_ms']:.3f} ms without; the nearest was inside the window for {100 * inside:.0f}% of queries)"
    )
    return out


def synthesis(dbs: dict, repeat: int) -> dict:
    from kinema.synthesis import Control, ControlKey, synthesize

    def key(t: float, speed: float, facing: float) -> ControlKey:
        f = np.radians(facing)
        return ControlKey(t, (speed * np.sin(f), speed * np.cos(f)), facing)

    out = {}
    for name, walk, slow in (("mocap", 1.2, 0.9), ("lafan", 1.3, 0.8)):
        db = dbs[name]
        keys = [(0, 0, 0), (2, walk, 0), (8, walk, 90), (14, 0, 90), (17, walk, 90), (22, walk, -30)]
        keys += [(28, walk, 150), (34, 0, 150), (37, slow, 60), (43, walk, 60), (48, walk, -90), (54, 0, -90)]
        control = Control(60.0, tuple(key(*k) for k in keys))
        seconds, result = best(lambda db=db, control=control: synthesize(db, control), repeat)
        s = result.summary()
        rate = result.motion.num_frames / seconds
        out[name] = {"frames_per_s": rate, **{k: s[k] for k in ("velocity_error_m_per_s", "facing_error_deg")}}
        out[name] |= {"skating": s["skating_ratio"], "root_jump_m": s["root_jump_m"]["max"]}
        out[name]["peak_speed_ratio"] = s["peak_speed_ratio"]["max"]
        v, f, sk = s["velocity_error_m_per_s"]["median"], s["facing_error_deg"]["median"], s["skating_ratio"]
        print(
            f"synthesis {name}: {result.motion.num_frames} frames in {seconds:.2f} s = {rate:.0f} frames/s; "
            f"median errors {v:.3f} m/s, {f:.1f} deg; skating {100 * sk['result']:.1f}% "
            f"(database {100 * sk['database']:.1f}%); largest root jump {100 * s['root_jump_m']['max']:.2f} cm; "
            f"fastest joint {s['peak_speed_ratio']['max']:.2f}x its database peak"
        )
    return out


def ensure_peer() -> str | None:
    exe = PEER / "bin" / "python"
    if not exe.exists():
        print(f"creating {PEER} with fairmotion from PyPI (--no-deps) ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(PEER)], check=True)
        for args in (["--no-deps", "fairmotion"], ["numpy", "scipy", "matplotlib", "networkx", "tqdm"]):
            if subprocess.run([str(exe), "-m", "pip", "install", "-q", *args]).returncode != 0:
                return None
    return str(exe)


def graphs(repeat: int, peers: bool) -> dict:
    import kinema
    from kinema.synthesis import build_database, build_graph

    out = {}
    sets = {"lafan": ([LAFAN], 30.0), "mocap": ([MOCAP / c for c in CLIPS], None)}
    for name, (paths, _) in sets.items():
        clips = [kinema.read_bvh(p) for p in paths]
        db = build_database(clips, [p.name for p in paths], require_future=False)
        seconds, g = best(lambda db=db: build_graph(db), repeat)
        out[name] = {"kinema_s": seconds, "frames": db.num_rows, "transitions": g.num_transitions}
        print(
            f"graph build {name}: {db.num_rows} frames in {seconds:.2f} s, {g.num_transitions} transitions, "
            f"{int(g.keep.sum())} frames in the component" + ("   (goal < 30 s)" if name == "lafan" else "")
        )
    if not peers:
        return out
    exe = ensure_peer()
    if exe is None:
        print("fairmotion: could not be installed")
        return out
    for name, (paths, fps) in sets.items():
        rate = fps or kinema.read_bvh(paths[0]).fps
        with tempfile.TemporaryDirectory() as tmp:
            # the same clips at one rate: fairmotion's resample fails on the 100 fps clip (alpha out of range)
            same = []
            for p in paths:
                clip = kinema.read_bvh(p)
                if abs(clip.fps - rate) > 1e-3:
                    p = Path(tmp) / p.name
                    kinema.write_bvh(kinema.editing.resample(clip, rate), p)
                same.append(str(p))
            mpu = kinema.guess_units(kinema.read_bvh(paths[0])).metres_per_unit  # fairmotion's weights are for metres
            proc = subprocess.run([exe, "-c", FAIRMOTION, str(rate), str(mpu), *same], capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"fairmotion {name}: failed: {proc.stderr.strip().splitlines()[-1:]}")
            continue
        fm = json.loads(proc.stdout.strip().splitlines()[-1])
        out[name]["fairmotion"] = fm
        print(
            f"fairmotion graph construct {name}: {fm['seconds']:.2f} s ({fm['nodes']} nodes of 1.5 s, "
            f"{fm['edges']} edges after pruning; loading and velocities {fm['load_s']:.1f} s more) "
            f"= {fm['seconds'] / out[name]['kinema_s']:.1f}x kinema's time"
        )
    return out


def play_window_rate(seconds: float = 8.0, size: str = "1280x720", mode: str = "boxes") -> float | None:
    """``kinema play`` on the clips in a real window, W held: the frame rate it reports."""
    line = play_window(["--db", *(str(MOCAP / c) for c in CLIPS), "--mirror", "--mode", mode], seconds, size)
    if line is None:
        print("play window: skipped (no DISPLAY and no Xvfb)")
        return None
    drawn = float(line.split("drew ")[1].split("(")[1].split(" per")[0])
    print(f"play window (glfw on Xvfb, {size}, {mode}, buffer swaps, W held): {line}")
    return drawn


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-peers", action="store_true")
    parser.add_argument("--only", default="", help="db, search, synth, graph, play (comma-separated)")
    args = parser.parse_args()
    only = set(filter(None, args.only.split(","))) or {"db", "search", "synth", "graph", "play"}
    print(f"load average before: {os.getloadavg()} on {os.cpu_count()} cores")
    if only & {"db", "search", "synth"}:
        dbs = databases(args.repeat)
        if "search" in only:
            search(dbs["lafan"], args.repeat)
        if "synth" in only:
            synthesis(dbs, args.repeat)
    if "graph" in only:
        graphs(args.repeat, not args.no_peers)
    if "play" in only:  # kinema play in its own process, under a private X server
        for mode in ("boxes", "capsules", "lines"):
            play_window_rate(mode=mode)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
