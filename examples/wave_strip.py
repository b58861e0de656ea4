"""Draw the wave example as a strip of stick figures seen from the front (matplotlib).

python examples/wave_strip.py docs/images/wave_strip.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import kinema


def main(out: str) -> None:
    keys = kinema.read_keyframes(Path(__file__).with_name("wave.toml"))
    motion = keys.bake()
    skel, pose = motion.skeleton, motion.world()
    arm = {skel.index(n) for n in ("RightArm", "RightForeArm", "RightHand", "RightFingerBase", "RightHandIndex1")}
    times = [0.0, 0.5, 0.8, 1.1, 1.4, 1.7, 2.0, 2.6, 3.2]
    fig = Figure(figsize=(1.3 * len(times), 2.6), layout="constrained")
    for ax, t in zip(fig.subplots(1, len(times)), times, strict=True):
        f = int(round(t * motion.fps))
        p, ends = pose.positions[f], pose.end_positions[f]
        # the camera looks at the character's front (it faces +Z), so screen x is world X
        bones = [(p[parent], p[j], j in arm) for j, parent in enumerate(skel.parents) if parent >= 0]
        bones += [(p[parent], ends[e], parent in arm) for e, parent in enumerate(skel.end_parents)]
        for a, b, highlight in bones:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="#d62728" if highlight else "0.2", lw=2.2, solid_capstyle="round")
        top = ends[list(skel.end_parents).index(skel.index("Head"))]
        ax.add_patch(_circle(top - np.array([0, 1.0, 0]), 1.1))
        ax.axhline(0, color="0.7", lw=1)
        ax.set(xlim=(-13.5, 10.5), ylim=(-0.5, 27), aspect="equal", title=f"{t:.1f} s")
        ax.axis("off")
    fig.savefig(out, dpi=90)


def _circle(centre: np.ndarray, radius: float):  # noqa: ANN202 - a matplotlib patch
    from matplotlib.patches import Circle

    return Circle((centre[0], centre[1]), radius, fill=False, color="0.2", lw=2)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "wave_strip.png")
