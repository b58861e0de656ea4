"""Make the before-and-after pictures of the README's "Motion editing" section.

    python docs/make_editing_images.py   # needs matplotlib; reads the shared corpus

Writes small PNGs to docs/images/editing_*.png.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kinema  # noqa: E402
from kinema import editing  # noqa: E402
from kinema.editing.root import body_transform, ground, up_vector  # noqa: E402

HERE = Path(__file__).resolve().parent
OUT = HERE / "images"
CORPUS = HERE.parents[1] / "shared" / "bvh-corpus"
MOCAP_DB = HERE.parents[1] / "shared" / "mocap-db"
plt.rcParams.update({"figure.dpi": 80, "font.size": 9, "axes.grid": True, "grid.alpha": 0.3})


def read(name: str) -> kinema.Motion:
    return kinema.read_bvh(CORPUS / name)


def top(m: kinema.Motion, joint: int = 0) -> np.ndarray:
    """Ground-plane (x, z) path of a joint for Y-up clips."""
    p = m.world().positions[:, joint]
    return p[:, [0, 2]]


def stick(ax, m: kinema.Motion, frame: int, axes=(0, 1), **style) -> None:
    p = m.world().positions[frame][:, list(axes)]
    for j, parent in enumerate(m.skeleton.parents):
        if parent >= 0:
            ax.plot(*np.stack([p[parent], p[j]]).T, **style)


def save(fig, name: str) -> None:
    fig.tight_layout()
    fig.savefig(OUT / f"editing_{name}.png")
    plt.close(fig)
    print(OUT / f"editing_{name}.png")


def concat() -> None:
    a = read("cmu_12_01.bvh")
    b = editing.translate(editing.rotate(read("cmu_05_02.bvh"), 100), [30, 0, -10])  # elsewhere, turned
    out = editing.concatenate([a, b], blend=30)
    fig, ax = plt.subplots(1, 2, figsize=(8, 3.2))
    ax[0].plot(*top(a).T, label="walk (cmu_12_01)")
    ax[0].plot(*top(b).T, label="second clip (cmu_05_02, moved)")
    ax[0].set_title("before: two clips, each where it was shot")
    k = a.num_frames
    ax[1].plot(*top(out)[: k - 30].T, label="first clip")
    ax[1].plot(*top(out)[k - 31 : k].T, "k", lw=3, label="30-frame blend")
    ax[1].plot(*top(out)[k - 1 :].T, label="second clip, aligned")
    ax[1].set_title("after: concat --blend 30")
    for x in ax:
        x.set_aspect("equal", "datalim")
        x.legend(fontsize=7)
        x.set_xlabel("x")
        x.set_ylabel("z")
    save(fig, "concat")


def resample() -> None:
    m = read("cmu_12_01.bvh")[120:240]
    j = m.skeleton.index("LeftLeg")  # channels Z, Y, X: the knee bends about X
    down = editing.resample(m, 30)
    up = editing.resample(down, 240, translation="cubic")
    fig, ax = plt.subplots(figsize=(6, 2.8))
    ax.plot(m.times, m.euler(j)[:, 2], "k.", ms=3, label="original, 120 fps")
    ax.plot(down.times, down.euler(j)[:, 2], "o", mfc="none", label="resample --fps 30")
    ax.plot(up.times, up.euler(j)[:, 2], "-", lw=1, label="then --fps 240 (slerp)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("LeftLeg knee angle (deg)")
    ax.legend(fontsize=7)
    save(fig, "resample")


def timewarp() -> None:
    m = read("cmu_12_01.bvh")
    ft = m.frame_time
    keys = [(0, 0), (120 * ft, 240 * ft), (480 * ft, 360 * ft)]
    out = editing.time_warp(m, keys=keys)
    j = m.skeleton.index("RightUpLeg")
    speed = np.linspace(0.6, 1.8, m.num_frames)
    fast = editing.time_warp(m, speed=speed, fps=60)
    result = editing.dtw_align(m, fast)
    fig, ax = plt.subplots(1, 3, figsize=(12, 2.8))
    ax[0].plot(m.times, m.euler(j)[:, 1], label="original")
    ax[0].plot(out.times, out.euler(j)[:, 1], label="timewarp --keys '0,0;1,2;4,3'")
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("RightUpLeg angle (deg)")
    ax[0].legend(fontsize=7)
    ax[1].plot(m.times, result.source_times, label="DTW warp (align)")
    # where each original frame lands in the sped-up copy: the integral of 1 / speed
    truth = np.concatenate([[0], np.cumsum(0.5 * (1 / speed[1:] + 1 / speed[:-1]) * ft)])
    ax[1].plot(m.times, truth, "k--", lw=1, label="true time map")
    ax[1].set_xlabel("time in the original (s)")
    ax[1].set_ylabel("time in the sped-up copy (s)")
    ax[1].legend(fontsize=7)
    # two different walks: the DTW path keeps to a slope constraint; the warp is a smooth fit with slopes in [1/2, 2]
    a, b = (kinema.read_bvh(MOCAP_DB / f) for f in ("games105_walkF.bvh", "games105_walk_and_turn_left.bvh"))
    walks = editing.dtw_align(a, b)
    ax[2].plot(*walks.path_times.T, ".", color="0.6", ms=2, label="DTW path (Sakoe-Chiba P = 1)")
    ax[2].plot(a.times, walks.source_times, label="fitted warp (slope 1/2 to 2)")
    ax[2].set_xlabel("time in walkF (s)")
    ax[2].set_ylabel("time in walk_and_turn_left (s)")
    ax[2].set_title("games105 walks: path and warp")
    ax[2].legend(fontsize=7)
    save(fig, "timewarp")


def blend() -> None:
    a, b = read("cmu_12_01.bvh"), read("cmu_05_02.bvh")
    mid = editing.blend([a, b], [0.5, 0.5], align="duration")
    fig, ax = plt.subplots(1, 3, figsize=(12, 2.8))
    j = a.skeleton.index("LeftUpLeg")
    for m, label in ((a, "A: walk (cmu_12_01)"), (b, "B: cmu_05_02"), (mid, "blend A B --align duration")):
        ax[0].plot(m.times / m.times[-1], m.euler(j)[:, 1], label=label)
    ax[0].set_xlabel("phase (each clip's time / its length)")
    ax[0].set_ylabel("LeftUpLeg angle (deg)")
    ax[0].legend(fontsize=7)
    walk, other = read("cmu_12_01.bvh"), read("cmu_05_02.bvh")
    tr = editing.transition(walk, other, 60)
    k = walk.num_frames
    ax[1].plot(*top(tr)[: k - 60].T, label="A")
    ax[1].plot(*top(tr)[k - 61 : k].T, "k", lw=3, label="transition --frames 60")
    ax[1].plot(*top(tr)[k - 1 :].T, label="B")
    ax[1].set_aspect("equal", "datalim")
    ax[1].set_title("root path, top view")
    ax[1].legend(fontsize=7)
    # a walk and a copy turned 90 degrees and moved: mixed in the hips' ground frame, one walk between them
    w = kinema.read_bvh(MOCAP_DB / "games105_walkF.bvh")
    turned = editing.rotate(editing.translate(w, [1.5, 0, 0]), 90)
    both = editing.blend([w, turned], [0.5, 0.5])
    for m, label in ((w, "walkF"), (turned, "walkF turned 90, moved"), (both, "blend 0.5, 0.5")):
        ax[2].plot(*top(m).T, label=label)
    ax[2].set_aspect("equal", "datalim")
    ax[2].set_title("blend of two directions: hips, top view")
    ax[2].legend(fontsize=7)
    save(fig, "blend")


def warp() -> None:
    m = read("cmu_12_01.bvh")[2:]  # the clip's first two frames are a capture glitch
    j = m.skeleton.index("RightHand")
    pos = m.world().positions
    keys = [
        editing.Key.at(150, "RightHand", pos[150, j] + [0, 6, 0]),
        editing.Key.at(330, "RightHand", pos[330, j] + [0, -3, 3]),
    ]
    out = editing.motion_warp(m, keys, radius=0.4)
    fig, ax = plt.subplots(1, 2, figsize=(8, 3))
    ax[0].plot(m.times, pos[:, j, 1], label="original")
    ax[0].plot(out.times, out.world().positions[:, j, 1], label="warp --move 150:RightHand:0,6,0 ...")
    ax[0].plot([k.frame * m.frame_time for k in keys], [k.position[1] for k in keys], "ko", label="keys")
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("RightHand height")
    ax[0].legend(fontsize=7)
    stick(ax[1], m, 150, axes=(2, 1), color="0.6")
    stick(ax[1], out, 150, axes=(2, 1), color="C1")
    ax[1].plot(keys[0].position[2], keys[0].position[1], "ko")
    ax[1].set_aspect("equal", "datalim")
    ax[1].set_title("frame 150: before (grey), after")
    save(fig, "warp")


def mirror_root() -> None:
    m = read("cmu_12_01.bvh")
    mi = editing.mirror(m)
    fig, ax = plt.subplots(1, 2, figsize=(8, 3.2))
    f = 200
    stick(ax[0], m, f, axes=(0, 1), color="C0")
    shift = editing.translate(mi, [12, 0, 0])
    stick(ax[0], shift, f, axes=(0, 1), color="C1")
    lh = m.skeleton.index("LeftHand")
    ax[0].plot(*m.world().positions[f, lh, :2], "C0o")
    ax[0].plot(*shift.world().positions[f, mi.skeleton.index("RightHand"), :2], "C1o")
    ax[0].set_aspect("equal", "datalim")
    ax[0].set_title("mirror: original (left), mirrored; dot = hand")
    walk = read("games105_walk60.bvh")
    up = up_vector(walk)
    for motion, label in (
        (walk, "original"),
        (editing.rotate(walk, 90), "rotate --degrees 90"),
        (editing.translate(walk, [1, 0, -1]), "translate --by 1,0,-1"),
        (editing.scale(walk, 0.5, trajectory_only=True), "scale --factor 0.5 --trajectory"),
        (editing.in_place(walk), "inplace"),
    ):
        _, p = body_transform(motion, motion.local_quaternions(), motion.local_translations())
        g = ground(p, up)
        ax[1].plot(g[:, 0], g[:, 2], ".-" if label == "inplace" else "-", ms=6, label=label)
    ax[1].set_aspect("equal", "datalim")
    ax[1].set_title("root edits: hips path, top view")
    ax[1].legend(fontsize=7)
    save(fig, "mirror_root")


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    for make in (concat, resample, timewarp, blend, warp, mirror_root):
        make()
