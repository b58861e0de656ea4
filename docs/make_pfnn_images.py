"""Make the picture of the README's "Learned character control" section.

    python docs/make_pfnn_images.py [MODEL.npz]   # needs matplotlib; reads ../shared

Writes docs/images/pfnn_paths.png: the benchmark's 60 s control (benchmarks/bench_pfnn.py) walked by
motion matching over LaFAN1's four-minute walk and by a phase-functioned network trained on the same
clip (default: the benchmark's model, benchmarks/out/pfnn_lafan.npz), side by side: the root's path
on the ground against the desired one (velocities integrated), and the ground speed over time.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kinema  # noqa: E402
from kinema.learn import read_model  # noqa: E402
from kinema.learn.runtime import synthesize as pfnn  # noqa: E402
from kinema.synthesis import build_database, synthesize  # noqa: E402
from kinema.synthesis.report import measure  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "benchmarks"))
from bench_pfnn import LAFAN, START, control  # noqa: E402

OUT = HERE / "images"
plt.rcParams.update({"figure.dpi": 80, "font.size": 9, "axes.grid": True, "grid.alpha": 0.3})


def main() -> None:
    model_path = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parent / "benchmarks" / "out" / "pfnn_lafan.npz"
    model = read_model(model_path)
    clip = kinema.read_bvh(LAFAN)[START:]
    db = build_database([clip], ["lafan1_walk.bvh"])
    c = control()
    results = {"motion matching": synthesize(db, c), "pfnn (phase-functioned network)": pfnn(model, c)}
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.2), gridspec_kw={"height_ratios": [2.2, 1]})
    for k, (name, result) in enumerate(results.items()):
        s = result.summary()
        velocity, _ = c.at(result.motion.times)
        desired = np.concatenate([[[0.0, 0.0]], np.cumsum(velocity, axis=0)[:-1] * db.frame_time])
        actual_v, _, pos = measure(result.db, result.motion)
        hips = pos[:, db.joints.hips] * db.metres_per_unit
        actual = np.concatenate([[[0.0, 0.0]], np.cumsum(actual_v, axis=0)[:-1] * db.frame_time]) + hips[0, [0, 2]]
        ax = axes[0, k]
        ax.plot(desired[:, 0], desired[:, 1], "--", color="0.45", lw=1.5, label="desired (velocities integrated)")
        ax.plot(actual[:, 0], actual[:, 1], color="#1f77b4", lw=1.8, label="the character's ground frame")
        for key in c.keys[1:]:
            i = int(round(key.time * db.fps))
            ax.plot(*actual[i], "o", color="#d62728", ms=4)
            ax.annotate(f"{key.time:g} s", actual[i], textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set(xlabel="x (m)", ylabel="z (m)", aspect="equal")
        ax.set_title(
            f"{name}\nmedian errors {s['velocity_error_m_per_s']['median']:.2f} m/s, "
            f"{s['facing_error_deg']['median']:.1f} deg\nskating {100 * s['skating_ratio']['result']:.1f}% "
            f"(clips {100 * s['skating_ratio']['database']:.1f}%); idle jitter "
            f"{s['idle_jitter_m_per_s']['result']:.2f} m/s (goal {s['idle_jitter_m_per_s']['goal']:.2f})",
            fontsize=8,
        )
        ax.legend(loc="best", fontsize=7)
        ax = axes[1, k]
        t = result.motion.times
        ax.plot(t, np.linalg.norm(velocity, axis=1), "--", color="0.45", lw=1.2, label="desired speed")
        ax.plot(t, np.linalg.norm(actual_v, axis=1), color="#1f77b4", lw=1.2, label="ground speed")
        ax.set(xlabel="time (s)", ylabel="m/s", ylim=(0, 2.0))
        ax.legend(loc="upper right", fontsize=7)
    fig.suptitle(
        "The same 60 s control on LaFAN1's four-minute walk:\nidle, walks with turns, a stop, a slow walk, "
        "a stop, walks, a 12 s idle",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(OUT / "pfnn_paths.png")
    plt.close(fig)
    print(OUT / "pfnn_paths.png")


if __name__ == "__main__":
    main()
