"""Physics benchmark: export, inverse dynamics, simulation speed and tracking error (issue 10).

    python benchmarks/bench_physics.py [--repeat 3] [--seconds 10]

Inputs: the corpus (``KINEMA_BVH_CORPUS``, default ../shared/bvh-corpus) and the mocap-db
(``KINEMA_MOCAP_DB``). Reported, best of ``--repeat`` where timed:

* export: building the character, writing MJCF and MuJoCo compiling it, per file;
* inverse dynamics (``kinema physics check``'s work after export) on the corpus's 4-minute
  30 fps LaFAN1 walk: seconds and frames per second (goal: under 1 s);
* simulation: physics steps per second and the real-time ratio of ``track`` (stable PD at every
  600 Hz step), next to a bare ``mj_step`` loop of the same model with no controller (the peer:
  MuJoCo alone), so the ratio shows what the controller costs;
* tracking error on corpus and mocap-db walks with the root assisted and without (unassisted
  locomotion falls: its error is until the fall, and the fall time is shown); the goal is a
  mean joint error under 5 cm with assistance.

The machine's load average is printed before and after: the CPU is shared.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

import numpy as np
from _bench import best

import kinema
from kinema.physics import Push, build_character, build_model, mjcf, plausibility, qpos_from_motion, track

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(os.environ.get("KINEMA_BVH_CORPUS") or ROOT.parent / "shared" / "bvh-corpus")
MOCAP = Path(os.environ.get("KINEMA_MOCAP_DB") or ROOT.parent / "shared" / "mocap-db")
LONG = CORPUS / "lafan1_bvhtools_test.bvh"
WALKS = [
    CORPUS / "lafan1_bvhtools_test.bvh",
    CORPUS / "cmu_12_01.bvh",
    CORPUS / "games105_walk60.bvh",
    CORPUS / "hyu_cse4020_sample-walk.bvh",
    CORPUS / "mixamo_Joe_Walk-In-Circle.bvh",
    CORPUS / "bandai2_walk_elderly_004.bvh",
    MOCAP / "games105_walk_forward.bvh",
    MOCAP / "games105_walk_and_turn_left.bvh",
]
IDLE = MOCAP / "games105_idle.bvh"


def read(path: Path) -> kinema.Motion:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return kinema.read_bvh(path)


def export(motion: kinema.Motion):  # noqa: ANN201
    """What ``kinema physics export`` does, plus MuJoCo compiling the model."""
    character = build_character(motion)
    mjcf(character)
    build_model(character)
    return character


def bare_steps(model, qpos: np.ndarray, steps: int) -> float:  # noqa: ANN001
    """Steps per second of MuJoCo alone: mj_step in a loop from ``qpos``, controls zero."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--seconds", type=float, default=10.0, help="seconds of each walk to track")
    a = p.parse_args(argv)
    print(f"load average before: {os.getloadavg()}")

    print("\nexport (build + MJCF + compile), best of", a.repeat)
    for path in [
        LONG,
        CORPUS / "cmu_12_01.bvh",
        CORPUS / "mixamo_Joe_Walk-In-Circle.bvh",
        CORPUS / "makehuman_tpose.bvh",
    ]:
        if not path.exists():
            continue
        motion = read(path)
        seconds, character = best(lambda m=motion: export(m), a.repeat)
        print(
            f"  {path.name:36s} {motion.skeleton.num_joints:4d} joints "
            f"{len(mjcf(character)) / 1024:7.1f} KiB  {seconds * 1e3:7.1f} ms"
        )

    if LONG.exists():
        motion = read(LONG)
        character = build_character(motion)
        model = build_model(character)
        cpu = time.process_time()
        seconds, result = best(lambda: plausibility(character, motion, model=model), a.repeat)
        cpu = (time.process_time() - cpu) / a.repeat
        print(
            f"\ninverse dynamics, {LONG.name} ({motion.num_frames} frames, {motion.duration / 60:.1f} min at "
            f"{motion.fps:.0f} fps): {seconds:.3f} s best, {motion.num_frames / seconds:,.0f} frames/s, "
            f"{cpu:.3f} s CPU per run (goal < 1 s)"
        )
        s = result.summary()
        print(
            f"  residual force mean {s['residual_force_bw']['mean']:.4f} BW, "
            f"peak {s['residual_force_bw']['peak']:.3f} BW;"
            f" feet below ground {s['feet_below_ground_frames']} frames"
        )

        clip = motion[: int(a.seconds * motion.fps)]
        seconds, run = best(lambda: track(character, clip, assist="root", model=model), 1)
        bare = bare_steps(model, qpos_from_motion(character, clip[:1])[0], 3000)
        print(
            f"\nsimulation, {a.seconds:g} s of {LONG.name}, assist root: {run.steps / run.wall:,.0f} steps/s "
            f"(600 Hz physics and control), real time x{run.real_time_ratio:.1f}; whole call {seconds:.2f} s"
        )
        print(
            f"  peer, bare mj_step loop of the same model: {bare:,.0f} steps/s; "
            f"the controller costs x{bare / (run.steps / run.wall):.2f}"
        )

    if IDLE.exists():
        idle = read(IDLE)
        c = build_character(idle)
        run = track(c, idle, assist="none", seconds=10.0)
        print(
            f"\nbalance, {IDLE.name}, assist none, 10 s: fell {run.fell}, mean joint error "
            f"{run.joint_error.mean() * 100:.2f} cm, {run.steps / run.wall:,.0f} steps/s, "
            f"real time x{run.real_time_ratio:.1f}"
        )
        for force in (100.0, 150.0, 300.0, 600.0):
            for label, direction in (("x", (1.0, 0.0, 0.0)), ("z", (0.0, 0.0, 1.0))):
                pushed = track(c, idle, assist="none", seconds=8.0, pushes=[Push(3.0, force * np.array(direction))])
                state = f"fell at {pushed.fall_time:.2f} s" if pushed.fell else "recovered"
                print(f"  push {force:4.0f} N along file {label} at 3 s for 0.1 s: {state}")

    print(
        f"\ntracking {a.seconds:g} s of walks (mean joint error, cm; root error, cm; "
        "hand of god mean/peak, body weights)"
    )
    for path in WALKS:
        if not path.exists():
            continue
        motion = read(path)
        clip = motion[: int(a.seconds * motion.fps)]
        character = build_character(motion)
        model = build_model(character)
        rows = []
        for assist in ("root", "none"):
            run = track(character, clip, assist=assist, model=model)
            s = run.summary()
            until = slice(0, int(run.fall_time * motion.fps) if run.fell else None)
            error = run.joint_error[until].mean() * 100 if run.joint_error[until].size else float("nan")
            fell = f"fell at {run.fall_time:.2f} s" if run.fell else "stood"
            extra = (
                f" assist {s['assist_force_bw']['mean']:.2f}/{s['assist_force_bw']['peak']:.2f}"
                if assist == "root"
                else ""
            )
            rows.append(
                f"{assist}: {error:6.2f} (root {s['root_error_cm']['mean']:5.2f}) {fell}{extra}, "
                f"x{run.real_time_ratio:.0f}"
            )
        print(f"  {path.name:36s} " + " | ".join(rows))
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
