"""Viewer benchmarks on this machine's OpenGL (Mesa llvmpipe without a GPU).

1. Interactive frame rate: 6 motions of about 60 joints in capsule mode at 1280x720,
   drawn offscreen by the same Renderer the window uses (no read-back, glFinish per frame).
2. ``kinema render`` to MP4 at 1280x720 (capsules, the defaults) against the clip's real-time
   length: the bundled 120 fps CMU walk (at the default 30 frames/s and at --fps 60) and a
   1,000-frame 30 fps clip; best of 3, each in a fresh process, with the CPU time of kinema and
   of ffmpeg (what real time needs of the cores, whatever else runs: the wall-clock rate is the
   load's as much as the renderer's).

3. The same scene in a real glfw window (Xvfb when there is no display), buffer swaps included.

Run: python benchmarks/bench_viewer.py [fps] [window] [render] [--runs 3] [--goal-only] [--json PATH]
(needs the view extra and the corpus beside the repo). For ``render``: ``--runs`` fresh processes
per clip, ``--goal-only`` renders only the clip of the goal (issue 14: the bundled 120 fps clip at
least real time), ``--json PATH`` also writes its figures as JSON (``bench_goals.py`` reads it).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from _bench import private_display

CORPUS = Path(__file__).resolve().parents[2] / "shared" / "bvh-corpus"
SIX = [  # about 60 joints each (52..75)
    "mixamo_Joe_Walk-In-Circle.bvh",
    "mixamo_Malcolm_Gangnam-Style.bvh",
    "ipi_default_ipi_rig.bvh",
    "truebones_Crab-dance-long.bvh",
    "makehuman_walk1.bvh",
    "lafan1resolved_Geno_bind.bvh",
]


def six_motions():  # noqa: ANN201 - a ViewerState
    """Six motions of about 60 joints each, capsule mode, framed and playing."""
    from kinema.viewer.state import ViewerState

    state = ViewerState(mode="capsules", out=lambda text: None)
    state.open([CORPUS / name for name in SIX])
    state.frame_all()
    state.key("space")
    return state


def frames_per_second(step, seconds: float) -> float:  # noqa: ANN001
    """Call ``step(elapsed_seconds)`` as a render loop would for ``seconds``; frames per second.

    Also prints the CPU time per frame of this process (all llvmpipe threads), which
    other load on the machine changes less than the wall-clock rate.
    """
    for _ in range(5):  # warm up: shader compilation, buffer growth
        step(1 / 60)
    frames, began, cpu = 0, time.perf_counter(), time.process_time()
    last = began
    while time.perf_counter() - began < seconds:
        now = time.perf_counter()
        step(now - last)
        last = now
        frames += 1
    print(f"  cpu time per frame: {(time.process_time() - cpu) / frames * 1000:.1f} ms")
    return frames / (time.perf_counter() - began)


def bench_frame_rate(seconds: float = 5.0, size: tuple[int, int] = (1280, 720)) -> float:
    from kinema.viewer.offscreen import Offscreen

    state = six_motions()
    joints = [f.motion.skeleton.num_joints for f in state.figures]
    off = Offscreen(size)

    def step(elapsed: float) -> None:
        state.tick(elapsed)
        with off.ctx:  # Offscreen leaves no context current: draw into its own
            off.renderer.draw(state, off.fbo, size, 60.0)
            off.ctx.finish()  # wait for the rasterizer, as a buffer swap would

    fps = frames_per_second(step, seconds)
    print(
        f"viewer: {len(joints)} motions ({', '.join(map(str, joints))} joints), capsules, "
        f"{size[0]}x{size[1]}: {fps:.1f} frames/s  (goal 60)"
    )
    return fps


def bench_window(seconds: float = 5.0, size: tuple[int, int] = (1280, 720)) -> float | None:
    """The same scene in a real glfw window (under Xvfb here, started if DISPLAY is unset)."""
    with private_display() as shown:
        if not shown:
            print("window: skipped (no DISPLAY and no Xvfb)")
            return None
        from kinema.viewer.app import ViewerApp

        app = ViewerApp(six_motions(), size=size)
        fps = frames_per_second(app.step, seconds)
        app.close()
        print(f"window (glfw on Xvfb, GLX llvmpipe, incl. buffer swap): {fps:.1f} frames/s")
        return fps


RENDERS = [  # (name, file, frames, extra options)
    ("CMU 12_01, 120 fps, 4.4 s (the bundled sample)", None, None, []),
    ("CMU 12_01, 120 fps, 4.4 s, --fps 60", None, None, ["--fps", "60"]),
    ("Bandai dance, 30 fps, first 1,000 frames", "bandai1_dance-short_normal_001.bvh", 1000, []),
]


def render_once(argv: list[str]) -> tuple[float, float, float]:
    """``kinema render`` in a fresh process: wall-clock seconds, and the CPU seconds of kinema and of its ffmpeg."""
    import resource
    import subprocess

    code = (  # the child reports its ffmpeg's CPU time (a process it waited for)
        "import resource, sys; from kinema.cli import main; status = main(sys.argv[1:]); "
        "c = resource.getrusage(resource.RUSAGE_CHILDREN); print(c.ru_utime + c.ru_stime); sys.exit(status)"
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    ffmpeg = float(proc.stdout.strip().splitlines()[-1])
    return wall, total - ffmpeg, ffmpeg


def bench_render(runs: int = 3, goal_only: bool = False, json_path: Path | None = None) -> float:
    """Best of ``runs`` fresh processes per clip; the real-time factor of the first (the 120 fps clip).

    ``goal_only``: the first clip only; ``json_path``: its figures are written there as JSON too.
    """
    import json
    import os

    import kinema
    from kinema.io.bvh import read_bvh

    first = None
    rows = []
    load_before = os.getloadavg()
    for name, file, frames, extra in RENDERS[:1] if goal_only else RENDERS:
        path = str(CORPUS / file) if file else kinema.sample_path()
        motion = read_bvh(path)
        count = frames or motion.num_frames
        seconds = count * motion.frame_time
        best = None
        for _ in range(runs):
            with tempfile.TemporaryDirectory() as tmp:
                out = str(Path(tmp) / "clip.mp4")
                argv = ["render", path, "-o", out, "--start", "0", "--end", str(count - 1), *extra]
                load = os.getloadavg()[0]
                wall, own, ffmpeg = render_once(argv)
                size = Path(out).stat().st_size
            if best is None or wall < best[0]:
                best = (wall, own, ffmpeg, load, size)
        wall, own, ffmpeg, load, size = best
        factor = seconds / wall
        first = factor if first is None else first
        print(
            f"render {name} to MP4 (1280x720, capsules): {wall:.1f} s for {seconds:.1f} s = {factor:.2f}x real time "
            f"at a load average of {load:.1f}; CPU {own:.1f} s kinema + {ffmpeg:.1f} s ffmpeg = "
            f"{(own + ffmpeg) / seconds:.2f} CPU-seconds per second of video; {size / 1e6:.1f} MB  (goal >= 1x)"
        )
        rows.append(
            {
                "name": name,
                "seconds": wall,
                "video_seconds": seconds,
                "real_time": factor,
                "load": load,
                "cpu_kinema": own,
                "cpu_ffmpeg": ffmpeg,
                "bytes": size,
            }
        )
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        data = {"runs": runs, "load_before": load_before, "load_after": os.getloadavg(), "renders": rows}
        json_path.write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {json_path}", file=sys.stderr)
    return first


if __name__ == "__main__":
    import argparse
    import os
    import subprocess

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("which", nargs="*", help="fps, window and/or render (default: all three)")
    parser.add_argument("--runs", type=int, default=3, help="render: fresh processes per clip (the best is kept)")
    parser.add_argument("--goal-only", action="store_true", help="render: only the bundled 120 fps clip")
    parser.add_argument("--json", type=Path, help="render: also write its figures here as JSON")
    args = parser.parse_args()
    which = args.which or ["fps", "window", "render"]
    if set(which) - {"fps", "window", "render"}:
        parser.error(f"unknown benchmark(s): {', '.join(sorted(set(which) - {'fps', 'window', 'render'}))}")
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if len(which) > 1:  # one process each: an EGL and a GLX context do not share a process well
        options = [f"--runs={args.runs}"] + ["--goal-only"] * args.goal_only
        options += [f"--json={args.json}"] if args.json else []
        for name in which:
            subprocess.run([sys.executable, __file__, name, *(options if name == "render" else [])], check=True)
    elif which[0] == "render":
        bench_render(args.runs, args.goal_only, args.json)
    else:
        {"fps": bench_frame_rate, "window": bench_window}[which[0]]()
