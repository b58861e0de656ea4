"""Make the pictures of the README's "Data-driven synthesis" section.

    python docs/make_synthesis_images.py   # needs matplotlib and the view extra; reads ../shared

Writes docs/images/synthesis_paths.png (the root path of a scripted 60 s control against the
desired path, on both databases), docs/images/synthesis_turn.png (a strip of the character turning
90 degrees while it walks, rendered by the viewer) and docs/images/synthesis_play.png (the steered
character in ``kinema play``, with its desired and matched trajectories).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import kinema  # noqa: E402
from kinema.body.ground import ground_coordinates  # noqa: E402
from kinema.synthesis import Control, ControlKey, build_database, synthesize  # noqa: E402
from kinema.synthesis.features import ground_frames  # noqa: E402

HERE = Path(__file__).resolve().parent
OUT = HERE / "images"
SHARED = HERE.parents[1] / "shared"
CLIPS = [
    "games105_idle.bvh",
    "games105_walkF.bvh",
    "games105_walk_and_turn_left.bvh",
    "games105_walk_and_turn_right.bvh",
]
plt.rcParams.update({"figure.dpi": 80, "font.size": 9, "axes.grid": True, "grid.alpha": 0.3})


def key(t: float, speed: float, facing: float) -> ControlKey:
    f = np.radians(facing)
    return ControlKey(t, (speed * np.sin(f), speed * np.cos(f)), facing)


def script(walk: float, slow: float) -> Control:
    keys = [(0, 0, 0), (2, walk, 0), (8, walk, 90), (14, 0, 90), (17, walk, 90), (22, walk, -30)]
    keys += [(28, walk, 150), (34, 0, 150), (37, slow, 60), (43, walk, 60), (48, walk, -90), (54, 0, -90)]
    return Control(60.0, tuple(key(*k) for k in keys))


def databases() -> dict:
    mocap = build_database([kinema.read_bvh(SHARED / "mocap-db" / c) for c in CLIPS], CLIPS, mirror=True)
    lafan = kinema.read_bvh(SHARED / "bvh-corpus" / "lafan1_bvhtools_test.bvh")[100:]
    return {
        "mocap-db (4 clips + mirrors, 60 fps)": (mocap, script(1.2, 0.9)),
        "LaFAN1 walking (4 min + mirror, 30 fps)": (build_database([lafan], ["lafan1"], mirror=True), script(1.3, 0.8)),
    }


def paths(dbs: dict) -> dict:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    results = {}
    for ax, (name, (db, control)) in zip(axes, dbs.items()):
        result = synthesize(db, control)
        results[name] = result
        s = result.summary()
        velocity, _ = control.at(result.motion.times)
        desired = np.concatenate([[[0.0, 0.0]], np.cumsum(velocity, axis=0)[:-1] * db.frame_time])
        place, _ = ground_frames(result.motion.world().positions, db.joints, db.up, db.fps, db.smoothing)
        actual = ground_coordinates(place * db.metres_per_unit, db.up)
        ax.plot(desired[:, 0], desired[:, 1], "--", color="0.45", lw=1.5, label="desired (velocities integrated)")
        ax.plot(actual[:, 0], actual[:, 1], color="#1f77b4", lw=1.8, label="root of the synthesized motion")
        for k in control.keys[1:]:
            i = int(round(k.time * db.fps))
            ax.plot(*actual[i], "o", color="#d62728", ms=4)
            ax.annotate(f"{k.time:g} s", actual[i], textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.set(xlabel="x (m)", ylabel="z (m)", aspect="equal")
        ax.set_title(
            f"{name}\nmedian errors {s['velocity_error_m_per_s']['median']:.2f} m/s, "
            f"{s['facing_error_deg']['median']:.1f} deg; skating {100 * s['skating_ratio']['result']:.1f}% "
            f"(clips {100 * s['skating_ratio']['database']:.1f}%)",
            fontsize=8,
        )
        ax.legend(loc="best", fontsize=7)
    fig.suptitle("A scripted 60 s control (starts, stops, turns of 90, 120 and 180 degrees, a slower walk)")
    fig.tight_layout()
    fig.savefig(OUT / "synthesis_paths.png")
    plt.close(fig)
    print(OUT / "synthesis_paths.png")
    return results


def turn_strip(db, result) -> None:
    """The 90-degree turn at 8 s, seen from one fixed direction, a panel every 0.3 s."""
    from PIL import Image

    from kinema.viewer.offscreen import Offscreen
    from kinema.viewer.scene import Figure
    from kinema.viewer.state import ViewerState

    state = ViewerState(up=db.up, mode="capsules", out=lambda text: None)
    state.set_figures([Figure(result.motion, "synthesized", up=db.up, scale=db.metres_per_unit)])
    state.show_overlay = False
    state.animated = True
    state.playback.smooth = True
    cam = state.camera
    cam.azimuth, cam.elevation, cam.distance = np.radians(200.0), np.radians(25.0), 3.6
    off = Offscreen((260, 300))
    panels = []
    times = np.arange(7.4, 10.61, 0.4)
    try:
        for t in times:
            frame = t * db.fps
            state.playback.position = float(frame)
            here = state.figure.points(frame)
            cam.target = np.array([here[0, 0], 0.85, here[0, 2]])
            panels.append(Image.fromarray(off.render(state)))
    finally:
        off.release()
    strip = Image.new("RGB", (sum(p.width for p in panels), panels[0].height + 20), (43, 46, 51))
    from PIL import ImageDraw

    draw = ImageDraw.Draw(strip)
    for k, (p, t) in enumerate(zip(panels, times)):
        strip.paste(p, (k * p.width, 20))
        draw.text((k * p.width + 8, 3), f"{t:.1f} s", fill=(230, 230, 230))
    strip.save(OUT / "synthesis_turn.png", optimize=True)
    print(OUT / "synthesis_turn.png")


def play_picture(db) -> None:
    from kinema.viewer.offscreen import Offscreen, write_png
    from kinema.viewer.play import PlayState

    state = PlayState(db, size=(960, 540))
    state.hold("w", True)
    for _ in range(150):
        state.tick(1 / 60)
    state.hold("w", False)
    state.hold("d", True)
    for _ in range(25):
        state.tick(1 / 60)
    off = Offscreen((960, 540))
    try:
        write_png(str(OUT / "synthesis_play.png"), off.render(state, interactive=True))
    finally:
        off.release()
    print(OUT / "synthesis_play.png")


if __name__ == "__main__":
    dbs = databases()
    results = paths(dbs)
    name = next(iter(dbs))
    turn_strip(dbs[name][0], results[name])
    play_picture(dbs[name][0])
