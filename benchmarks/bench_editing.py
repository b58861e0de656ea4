"""Benchmark: resample, blend and motion-warp a 50,000-frame clip, as multiples of one FK pass.

    python benchmarks/bench_editing.py [BIG.bvh] [--frames 50000] [--repeat 3]

Without a file it makes one with ../shared/bench/make_big_bvh.py (a CMU clip
repeated). Each figure is the best of ``--repeat`` runs, divided by the best time
of one forward-kinematics pass (``motion.world()``) over the same clip, timed
alternately with it so that a change in the machine's load affects both alike.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import kinema
from kinema import editing

MAKER = Path(__file__).resolve().parents[2] / "shared" / "bench" / "make_big_bvh.py"


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def best_pair(fn, fk, repeat: int) -> tuple[float, float]:
    """Best time of ``fn`` and of ``fk``, run in turn ``repeat`` times."""
    pairs = [(timed(fn), timed(fk)) for _ in range(repeat)]
    return min(p[0] for p in pairs), min(p[1] for p in pairs)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("file", nargs="?", default=None)
    p.add_argument("--frames", type=int, default=50000)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    path = a.file or f"/tmp/kinema_big_{a.frames}.bvh"
    if not Path(path).exists():
        subprocess.run([sys.executable, str(MAKER), path, "--frames", str(a.frames)], check=True)
    motion = kinema.read_bvh(path)
    other = editing.mirror(motion)  # a second motion of the same skeleton
    n = motion.num_frames
    pos = motion.world().positions
    sk = motion.skeleton
    hand, foot = sk.index("RightHand"), sk.index("LeftFoot")
    frames = np.linspace(200, n - 200, 20).astype(int)
    keys = [editing.Key.whole(f, motion.posture(f + 50)) for f in frames[::2]]
    keys += [editing.Key.at(f, "RightHand", pos[f, hand] + [0.0, 2.0, 1.0]) for f in frames[1::4]]
    keys += [editing.Key.at(f + 5, "LeftFoot", pos[f + 5, foot] + [0.0, 1.0, 0.0]) for f in frames[3::4]]

    cases = {
        f"resample {motion.fps:.0f} -> 30 fps": lambda: editing.resample(motion, 30.0),
        f"resample {motion.fps:.0f} -> 240 fps (cubic)": lambda: editing.resample(motion, 240.0, translation="cubic"),
        "blend 2 motions (slerp)": lambda: editing.blend([motion, other], [0.3, 0.7]),
        "blend 2 motions (average)": lambda: editing.blend([motion, other], [0.3, 0.7], method="average"),
        f"motion warp ({len(keys)} keys)": lambda: editing.motion_warp(motion, keys, radius=0.5),
    }
    print(f"{n} frames, {sk.num_joints} joints, {motion.fps:g} fps, best of {a.repeat}")
    print(f"| {'operation':<36} | {'time':>9} | {'FK pass':>9} | {'x FK':>6} |")
    print(f"|{'-' * 38}|{'-' * 10}:|{'-' * 10}:|{'-' * 6}:|")
    for name, fn in cases.items():
        t, fk = best_pair(fn, motion.world, a.repeat)
        print(f"| {name:<36} | {t * 1e3:>6.0f} ms | {fk * 1e3:>6.0f} ms | {t / fk:>5.1f}x |")


if __name__ == "__main__":
    main()
