"""``kinema view`` and ``kinema render``: registered on the main parser without importing GL.

moderngl, glfw and imageio are the optional ``view`` extra; they are imported inside
the commands, so ``kinema info`` works without them and a missing extra is one line.
"""

from __future__ import annotations

import argparse
import math
import os
from typing import TYPE_CHECKING

import numpy as np

from ..errors import suggest
from .options import (
    CommandError,
    add_command,
    add_fps_option,
    add_metres_per_unit_option,
    add_read_options,
    add_size_option,
    add_up_option,
    add_window_seconds_option,
    check_output,
    load,
    number,
    positive,
    vec3,
    writing,
    written,
)
from .progress import Progress

if TYPE_CHECKING:  # the viewer's modules stay unimported until a command runs
    from ..viewer.scene import Figure
    from ..viewer.state import ViewerState

MODES = ("lines", "boxes", "capsules")
# a video's frame rate at most, unless --fps says otherwise: a faster clip (CMU's are 120 fps) is
# shown at this rate, every other or fourth frame, and renders at 1280x720 keep up with real time
VIDEO_FPS = 30.0


def _add_scene_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "files",
        nargs="*",
        metavar="FILE",
        help="motion files (BVH, AMC, glTF, a control record CTRL.npz), up to 8 (default: the bundled sample)",
    )
    add_up_option(p)
    add_metres_per_unit_option(p, "--scale")
    p.add_argument(
        "--arrange",
        choices=("side", "overlay"),
        default="side",
        help="several motions side by side (default) or overlaid",
    )
    add_read_options(p)


def _need_extra() -> None:
    missing = []
    for module in ("moderngl", "glfw", "imageio", "PIL"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise CommandError(
            f"the viewer needs the view extra ({', '.join(missing)} missing): pip install 'kinema[view]'"
        )


def _state(args: argparse.Namespace, mode: str) -> tuple[ViewerState, list[Figure]]:
    from .. import sample_path
    from ..viewer.scene import MAX_FIGURES, Figure
    from ..viewer.state import ViewerState

    paths = args.files or [sample_path()]
    if len(paths) > MAX_FIGURES:
        raise CommandError(f"at most {MAX_FIGURES} motions at once, got {len(paths)}")
    scale = args.metres_per_unit
    state = ViewerState(up=args.up, scale=scale, mode=mode, arrange=args.arrange, offsets=args.offsets, size=args.size)
    figures = [Figure(load(path, args), path, up=args.up, scale=scale) for path in paths]
    state.set_figures(figures)
    return state, figures


def cmd_view(args: argparse.Namespace) -> int:
    if args.ik_output is not None:
        if len(args.files) > 1:
            raise CommandError(f"--ik-output {args.ik_output}: names the output of one FILE, got {len(args.files)}")
        check_output(args.ik_output)
    _need_extra()
    state, figures = _state(args, args.mode)
    state.ik.radius = args.ik_radius
    if args.ik_output is not None:
        state.ik.outputs[figures[0].path] = args.ik_output
    for fig in figures:
        print(fig.describe(), flush=True)
    from ..viewer.app import ViewerApp

    app = ViewerApp(state, size=args.size, title="kinema view")
    app.run(max_seconds=args.seconds)
    return 0


def _aim(state: ViewerState, args: argparse.Namespace, positions: np.ndarray | None) -> None:
    """Point the render's camera (:meth:`~kinema.viewer.state.ViewerState.aim`) as the options say."""
    follow = None
    if args.follow is not None:
        fig = state.figure
        names = fig.motion.skeleton.names
        joint = args.follow or names[0]
        if joint not in names:
            raise CommandError(f"--follow: no joint named {joint!r} in {fig.name}{suggest(joint, names)}")
        follow = names.index(joint)
    state.aim(
        positions,
        follow=follow,
        azimuth=state.start_azimuth if args.azimuth is None else args.azimuth,
        elevation=args.elevation,
        ortho=args.ortho,
        margin=1.4 if args.hud else 1.15,  # room for the HUD's text
        target=args.target,
        distance=args.distance,
    )


def cmd_render(args: argparse.Namespace) -> int:
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in (".png", ".gif", ".mp4"):
        raise CommandError(f"{args.output}: expected an output ending in .png, .gif or .mp4")
    check_output(args.output)
    png = ext == ".png"
    if png and (args.start, args.end, args.fps) != (None, None, None):
        given = ", ".join(
            f for f, v in (("--start", args.start), ("--end", args.end), ("--fps", args.fps)) if v is not None
        )
        raise CommandError(f"{given}: a PNG shows one frame: choose it with --frame N")
    if not png and args.frame is not None:
        raise CommandError(f"--frame {args.frame}: {ext[1:].upper()} shows a range: choose it with --start and --end")
    if ext == ".mp4" and (args.size[0] % 2 or args.size[1] % 2):
        raise CommandError(f"--size {args.size[0]}x{args.size[1]}: an MP4's width and height are even numbers")
    _need_extra()
    state, _ = _state(args, args.mode)
    state.show_overlay = args.hud
    state.show_labels = args.labels
    state.show_ground = args.ground
    fig = state.figure
    from ..viewer.offscreen import Offscreen, frame_positions, render_clip, write_png, write_video

    last = max(fig.num_frames - 1, 0)
    if png:
        if args.frame is not None and not -fig.num_frames <= args.frame < max(fig.num_frames, 1):
            raise CommandError(f"--frame {args.frame}: {fig.name} has frames 0..{last}")
        positions = None if args.frame is None else np.array([float(args.frame % max(fig.num_frames, 1))])
        _aim(state, args, positions)
        offscreen = Offscreen(args.size)  # after every check of the options: a GL context takes a while
        try:
            image = offscreen.render(state) if positions is None else next(render_clip(state, offscreen, positions))
        finally:
            offscreen.release()
        with writing(args.output):
            write_png(args.output, image)
        shown = "rest pose" if positions is None else f"frame {args.frame}"
        written(args.output, f" ({args.size[0]}x{args.size[1]}, {shown})")
        return 0
    start = args.start if args.start is not None else 0
    end = args.end if args.end is not None else last
    if not 0 <= start <= end <= last:
        raise CommandError(f"--start {start} --end {end}: {fig.name} has frames 0..{last}")
    native = fig.motion.fps if math.isfinite(fig.motion.fps) else 30.0
    fps = args.fps or min(native, VIDEO_FPS)
    positions = frame_positions(state, start, end, None if abs(fps - native) < 1e-6 else fps)
    _aim(state, args, positions)
    offscreen = Offscreen(args.size)
    try:
        with writing(args.output), Progress(len(positions), os.path.basename(args.output)) as bar:
            write_video(args.output, state, offscreen, positions, fps, bar.update)
    finally:
        offscreen.release()
    written(args.output, f" ({len(positions)} frames at {fps:.4g} fps, {args.size[0]}x{args.size[1]})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``view`` and ``render`` to the ``kinema`` command's subparsers."""
    from ..viewer.ikmode import DEFAULT_RADIUS  # no GL: the IK mode's editing logic only

    p = add_command(
        sub,
        "view",
        cmd_view,
        "open BVH files in an interactive viewer window",
        "An OpenGL viewer: orbit, pan and zoom, play, scrub, three drawing modes, "
        "several motions at once. Drop .bvh files on the window to open them; press ? for keys.",
        examples=("kinema view walk.bvh run.bvh --mode capsules",),
    )
    _add_scene_options(p)
    p.add_argument("--mode", choices=MODES, default="lines", help="drawing mode at start (keys 1/2/3)")
    add_size_option(p, "window size")
    p.add_argument(
        "--ik-output",
        default=None,
        metavar="OUT.bvh",
        help="where Ctrl+S writes the clip edited in IK mode (default: NAME_ik.bvh beside FILE; "
        "for the bundled sample, in the current directory)",
    )
    p.add_argument(
        "--ik-radius",
        type=positive,
        default=DEFAULT_RADIUS,
        metavar="SECONDS",
        help="seconds either side of a frame edited in IK mode that the change is spread over "
        f"(default {DEFAULT_RADIUS:g})",
    )
    add_window_seconds_option(p)

    p = add_command(
        sub,
        "render",
        cmd_render,
        "render BVH files to PNG, GIF or MP4 without a display",
        "Draw what the viewer shows into an image or video, offscreen (EGL; no display "
        "needed). PNG shows one frame (the rest pose unless --frame); GIF and MP4 a range. "
        "Frames are numbered from 0.",
        examples=("kinema render walk.bvh -o walk.mp4 --start 0 --end 299 --follow",),
    )
    _add_scene_options(p)
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="OUT.png, OUT.gif or OUT.mp4")
    p.add_argument("--frame", type=int, default=None, metavar="N", help="PNG: frame N (0-based); default rest pose")
    p.add_argument("--start", type=int, default=None, metavar="N", help="GIF/MP4: first frame (0-based)")
    p.add_argument("--end", type=int, default=None, metavar="N", help="GIF/MP4: last frame, inclusive")
    add_fps_option(
        p,
        "GIF/MP4 frame rate; other than the file's rate, poses are slerped "
        f"(default: the file's, at most {VIDEO_FPS:g})",
    )
    add_size_option(p, "image size")
    p.add_argument("--mode", choices=MODES, default="capsules", help="drawing mode (default capsules)")
    p.add_argument(
        "--azimuth",
        type=number,
        default=None,
        metavar="DEG",
        help="camera azimuth (default 30; 10 for motions side by side, each at the same scale)",
    )
    p.add_argument("--elevation", type=number, default=15.0, metavar="DEG", help="camera elevation (default 15)")
    p.add_argument("--distance", type=positive, default=None, metavar="M", help="camera distance (default: fit)")
    p.add_argument("--target", type=vec3, default=None, metavar="X,Y,Z", help="camera target (default: fit)")
    p.add_argument(
        "--follow",
        nargs="?",
        const="",
        default=None,
        metavar="JOINT",
        help="keep a joint of the first motion in view (the root if no name)",
    )
    p.add_argument("--ortho", action="store_true", help="orthographic instead of perspective")
    p.add_argument("--labels", action="store_true", help="joint names")
    p.add_argument("--hud", action="store_true", help="include the viewer's text and timeline (default: none)")
    p.add_argument("--no-ground", dest="ground", action="store_false", help="no grid or ground")
