#!/usr/bin/env python3
"""Learned character control against motion matching, on the same clips and the same control.

    python benchmarks/bench_pfnn.py [--minutes 12] [--model MODEL.npz] [--no-play] [--json OUT.json]

1. Training: ``kinema learn pfnn --db CLIP --minutes M`` (its own process, timed on the wall clock) on
   LaFAN1's four minutes of walking (``lafan1_bvhtools_test.bvh`` from frame 100, after its T-pose,
   written to a temporary BVH; licence: tests and benchmarks only); ``--model`` skips it. The model's size
   against the matching database's (``kinema synth --save-db``'s file of the same clip).
2. The control: 3 s idle, a walk at 1.3 m/s with turns of 90 and 135 degrees while walking, a stop, a slow
   walk at 0.7 m/s, a stop, a walk, and a 12 s final idle (60 s).
3. Motion matching and the network on it (the network with and without ``--foot-lock``), each measured by
   the synthesis report: median velocity and facing errors, foot skating against the clips', the root's
   largest step against the clips' largest (the second difference of the body joint's path), each
   joint's peak speed against the clips', idle jitter against twice the clips' slowest frames, and
   milliseconds per frame (the best of ``--repeat``).
4. ``kinema play --model`` in a real glfw window under Xvfb, W held: frames drawn per second (goal 60).

The machine's load is printed before and after; the table is Markdown, for the README.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from _bench import CLI, best, play_window

HERE = Path(__file__).resolve().parent
LAFAN = HERE.parents[1] / "shared" / "bvh-corpus" / "lafan1_bvhtools_test.bvh"
START = 100  # LaFAN1 takes begin in a T-pose


def control():  # noqa: ANN201 - kinema.synthesis.Control
    """The benchmark's control (see the module's description)."""
    from kinema.synthesis import Control, ControlKey

    def key(t: float, speed: float, facing: float) -> ControlKey:
        f = np.radians(facing)
        return ControlKey(t, (speed * np.sin(f), speed * np.cos(f)), facing)

    keys = [(0, 0, 0), (3, 1.3, 0), (8, 1.3, 90), (13, 1.3, -45), (18, 0, -45), (21, 0.7, 30), (28, 0, 30)]
    keys += [(31, 1.3, 180), (38, 1.3, 90), (48, 0, 90)]
    return Control(60.0, tuple(key(*k) for k in keys))


def root_step(db) -> float:  # noqa: ANN001
    """The clips' largest root step: the body joint's largest second difference (m), clip by clip."""
    from kinema.synthesis import metrics

    pos = db.clip_positions[:, db.joints.hips]
    return max(
        float(metrics.root_jumps(pos[a:b], db.metres_per_unit).max(initial=0.0))
        for a, b in zip(db.starts[:-1], db.starts[1:])
    )


def measured(result, took: float) -> dict:  # noqa: ANN001
    s = result.summary()
    jitter = s["idle_jitter_m_per_s"]
    return {
        "velocity_error_m_per_s": s["velocity_error_m_per_s"]["median"],
        "facing_error_deg": s["facing_error_deg"]["median"],
        "skating": s["skating_ratio"]["result"],
        "skating_clips": s["skating_ratio"]["database"],
        "root_step_m": s["root_jump_m"]["max"],
        "peak_speed_ratio": s["peak_speed_ratio"]["max"],
        "peak_joint": s["peak_speed_ratio"]["joint"],
        "idle_jitter_m_per_s": jitter["result"],
        "idle_goal_m_per_s": jitter["goal"],
        "ms_per_frame": 1e3 * took / s["frames"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=12.0, help="training budget (default 12)")
    parser.add_argument("--model", type=Path, default=None, help="a trained model: skip training")
    parser.add_argument("--out", type=Path, default=HERE / "out" / "pfnn_lafan.npz", help="where training writes")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--no-play", action="store_true")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args()
    import kinema
    from kinema.learn import read_model
    from kinema.learn.runtime import synthesize as pfnn
    from kinema.synthesis import build_database, synthesize, write_database

    print(f"load average before: {os.getloadavg()} on {os.cpu_count()} cores")
    out: dict = {"load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        clip = kinema.read_bvh(LAFAN)[START:]
        path = Path(tmp) / "lafan1_walk.bvh"
        kinema.write_bvh(clip, path)
        db = build_database([clip], ["lafan1_walk.bvh"])
        write_database(db, Path(tmp) / "db.npz")
        out["database_mb"] = (Path(tmp) / "db.npz").stat().st_size / 1e6
        model_path = args.model
        if model_path is None:
            model_path = args.out
            model_path.parent.mkdir(parents=True, exist_ok=True)
            began = time.perf_counter()
            cmd = [*CLI, "learn", "pfnn", "--db", str(path), "--minutes", str(args.minutes), "-o", str(model_path)]
            subprocess.run(cmd, check=True)
            out["training_wall_s"] = time.perf_counter() - began
            out["load_after_training"] = os.getloadavg()
    model = read_model(model_path)
    out["model_mb"] = model_path.stat().st_size / 1e6
    out["training"] = {k: model.settings[k] for k in ("hidden", "epochs_run", "best_epoch", "seconds", "rows")}
    c = control()
    took, result = best(lambda: synthesize(db, c), args.repeat)
    out["matching"] = measured(result, took)
    took, result = best(lambda: pfnn(model, c), args.repeat)
    out["pfnn"] = measured(result, took)
    took, result = best(lambda: pfnn(model, c, foot_lock=True), args.repeat)
    out["pfnn_foot_lock"] = measured(result, took)
    out["clips_root_step_m"] = root_step(db)
    if not args.no_play:
        out["play"] = play_window(["--model", str(model_path)])
    out["load_after"] = os.getloadavg()
    print(json.dumps(out, indent=1))
    rows = [
        ("median velocity error (m/s)", "velocity_error_m_per_s", "{:.3f}"),
        ("median facing error (deg)", "facing_error_deg", "{:.1f}"),
        ("foot skating (clips {clips:.3f})", "skating", "{:.3f}"),
        ("largest root step (m; clips {step:.3f})", "root_step_m", "{:.3f}"),
        ("peak joint speed / clips'", "peak_speed_ratio", "{:.2f}"),
        ("idle jitter (m/s; goal {goal:.3f})", "idle_jitter_m_per_s", "{:.3f}"),
        ("ms per frame", "ms_per_frame", "{:.2f}"),
    ]
    m = out["matching"]
    print("\n| | motion matching | pfnn | pfnn --foot-lock |\n|---|---|---|---|")
    for label, name, fmt in rows:
        text = label.format(clips=m["skating_clips"], step=out["clips_root_step_m"], goal=m["idle_goal_m_per_s"])
        cells = [fmt.format(out[k][name]) for k in ("matching", "pfnn", "pfnn_foot_lock")]
        print(f"| {text} | " + " | ".join(cells) + " |")
    t = out["training"]
    print(
        f"\ntraining: {t['epochs_run']} epochs in {t['seconds']:.0f} s ({t['hidden']} units, {t['rows']} rows)"
        + (f", {out['training_wall_s']:.0f} s on the wall clock" if "training_wall_s" in out else "")
        + f"; model {out['model_mb']:.1f} MB, matching database {out['database_mb']:.1f} MB"
    )
    if out.get("play"):
        print(f"play --model (glfw on Xvfb, 1280x720, W held): {out['play']}")
    print(f"load average after: {out['load_after']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
