"""SAMCON benchmark (issue 18): threads against processes for the samples, and the judged walk.

    python benchmarks/bench_samcon.py [--seconds 10] [--start 0] [--samples 200] [--workers 2] [--skip-walk]

Inputs: the corpus's LaFAN1 walk (``KINEMA_BVH_CORPUS``, default ../shared/bvh-corpus).

* **Parallelism**: the same work, ``--parallel-samples`` samples of one 0.1 s segment (60 physics steps
  each, from saved ``mjSTATE_INTEGRATION`` states), run in 1 and 2 threads of this process (one
  ``MjData`` each, what :func:`kinema.physics.samcon.samcon` does) and in a pool of 2 spawned processes
  (each compiling the model from its XML once; the states and controls pickled to them and back):
  samples per second, best of ``--repeat``. The threads' results must equal the processes' bit for bit.
* **The judged run**: ``kinema physics track --method samcon`` of ``--seconds`` of the walk: mean joint error
  after one rigid fit, the worst frame's, the lowest pelvis height over the reference's, the wall time,
  the samples, whether the straight run and the record's replay are exact and the rules kept, peak torques.

The machine's load average is printed before and after: the CPU is shared.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(os.environ.get("KINEMA_BVH_CORPUS") or ROOT.parent / "shared" / "bvh-corpus")
WALK = CORPUS / "lafan1_bvhtools_test.bvh"

_WORKER: dict = {}


def _init(xml: str) -> None:
    import mujoco

    _WORKER["model"] = model = mujoco.MjModel.from_xml_string(xml)
    _WORKER["data"] = mujoco.MjData(model)


def _simulate(model, data, state: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    mujoco.mj_setState(model, data, state, spec)
    for row in ctrl:
        data.ctrl[:] = row
        mujoco.mj_step(model, data)
    out = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, out, spec)
    return out


def _in_process(job: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    return _simulate(_WORKER["model"], _WORKER["data"], *job)


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def parallelism(samples: int, repeat: int) -> None:
    import mujoco

    import kinema
    from kinema.physics import build_character
    from kinema.physics.export import Servos, mjcf
    from kinema.physics.qpos import qpos_from_motion

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = kinema.read_bvh(WALK)[:60]
    c = build_character(motion)
    q = qpos_from_motion(c, motion)[:, c.dof_qpos]
    lo, hi = q.min(0) - 1, q.max(0) + 1
    xml = mjcf(c, servos=Servos(c.kp * 0.25, c.kd * 0.5, np.stack([lo, hi], 1)), integrator="implicitfast")
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos_from_motion(c, motion)[0]
    data.qpos[2] += 0.02
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    rng = np.random.default_rng(0)
    base = np.repeat(q[:1], 60, axis=0)
    jobs = [(state, np.clip(base + 0.1 * rng.standard_normal(q.shape[1]), lo, hi)) for _ in range(samples)]

    def threads(n: int) -> list[np.ndarray]:
        datas = [mujoco.MjData(model) for _ in range(n)]
        with ThreadPoolExecutor(n) as pool:
            parts = list(pool.map(lambda w: [_simulate(model, datas[w], *j) for j in jobs[w::n]], range(n)))
        out: list[np.ndarray] = [np.empty(0)] * samples
        for w, part in enumerate(parts):
            for k, r in enumerate(part):
                out[w + k * n] = r
        return out

    results = {}
    for label, n in (("1 thread", 1), ("2 threads", 2)):
        best = np.inf
        for _ in range(repeat):
            t = time.perf_counter()
            results[label] = threads(n)
            best = min(best, time.perf_counter() - t)
        print(f"{label:>22}: {samples / best:7.1f} samples/s ({samples * 60 / best:8.0f} steps/s)")
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    t = time.perf_counter()
    with ProcessPoolExecutor(2, mp_context=context, initializer=_init, initargs=(xml,)) as pool:
        list(pool.map(_in_process, jobs[:2]))  # started and compiled
        started = time.perf_counter() - t
        best = np.inf
        for _ in range(repeat):
            t = time.perf_counter()
            results["processes"] = list(pool.map(_in_process, jobs, chunksize=max(samples // 8, 1)))
            best = min(best, time.perf_counter() - t)
    print(
        f"{'2 spawned processes':>22}: {samples / best:7.1f} samples/s ({samples * 60 / best:8.0f} steps/s; "
        f"{started:.2f} s to start them)"
    )
    same = all(np.array_equal(a, b) for a, b in zip(results["2 threads"], results["processes"]))
    print(f"threads and processes give the same states bit for bit: {same}")


def walk(args: argparse.Namespace) -> None:
    import json
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out, report, ctrl = Path(tmp, "sim.bvh"), Path(tmp, "r.json"), Path(tmp, "ctrl.npz")
        command = [sys.executable, "-m", "kinema", "physics", "track", str(WALK), "--assist", "none"]
        command += ["--method", "samcon", "--seconds", str(args.seconds), "--start", str(args.start)]
        command += ["--samples", str(args.samples), "--workers", str(args.workers)]
        command += ["-o", str(out), "--report", str(report), "--save-controls", str(ctrl)]
        t = time.perf_counter()
        subprocess.run(command, check=True)
        wall = time.perf_counter() - t
        s = json.loads(report.read_text())
        from kinema.physics import ControlRecord

        record = ControlRecord.load(ctrl)
        replayed = record.replay()
        exact = bool(np.array_equal(replayed.qpos, record.qpos))
        broken = record.check_rules()
    print(
        f"SAMCON {s['seconds']:.1f} s of {WALK.name} from {args.start:g} s: {s['samples']} samples "
        f"({args.samples} per segment), {s['wall_seconds']:.0f} s sampling on {s['workers']} workers "
        f"({wall:.0f} s for the whole command)"
    )
    print(
        f"  mean joint error after a rigid fit {s['fitted_mean_joint_error_cm']:.2f} cm (goal <= 6), worst frame "
        f"{s['fitted_max_frame_error_cm']:.2f} cm (goal <= 15); without the fit {s['mean_joint_error_cm']:.2f} cm"
    )
    print(f"  lowest pelvis height / reference's {s['min_pelvis_height_ratio']:.3f} (goal >= 0.6); fell: {s['fell']}")
    print(f"  straight run exact: {s['straight_run_exact']}; replay exact: {exact}; rules broken: {broken or 'none'}")
    peaks = s["peak_torque_nm"]
    top = sorted(peaks, key=lambda n: -peaks[n])[:8]
    print(
        "  peak torques (N m, limit): " + ", ".join(f"{n} {peaks[n]:.0f} ({s['torque_limit_nm'][n]:.0f})" for n in top)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--start", type=float, default=0.0)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--parallel-samples", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--skip-walk", action="store_true")
    args = parser.parse_args()
    print(f"load average before: {_load()} ({os.cpu_count()} CPUs)")
    parallelism(args.parallel_samples, args.repeat)
    if not args.skip_walk:
        walk(args)
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    main()
