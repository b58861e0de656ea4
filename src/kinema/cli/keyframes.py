"""The ``kinema keyframes`` and ``kinema plot`` subcommands (matplotlib is imported only when plotting)."""

from __future__ import annotations

import argparse
import os

import numpy as np

from ..errors import suggest
from ..io._output import output_path
from ..io.keyframe_file import read_keyframes
from ..keyframes import Keyframes
from ..motion import Motion
from .options import (
    CommandError,
    add_bvh_output_options,
    add_command,
    add_fps_option,
    add_read_options,
    check_output,
    count,
    load,
    number,
    user_errors,
    write_motion,
    writing,
    written,
)

_KEYFRAME_SUFFIXES = (".toml", ".json")


def _bake(kf: Keyframes, args: argparse.Namespace, start: float = 0.0) -> Motion:
    with user_errors(args.file):
        return kf.bake(args.fps, start=start, end=args.end)


def cmd_keyframes(args: argparse.Namespace) -> int:
    if not args.output.lower().endswith(".bvh"):
        raise CommandError(f"{args.output}: expected an output ending in .bvh")
    check_output(args.output)
    kf = read_keyframes(args.file)
    motion = _bake(kf, args)
    write_motion(motion, args, f", {len(kf.times)} key times, {len(kf.keyed_joints)} joints keyed")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    try:
        import matplotlib
    except ImportError:
        raise CommandError('kinema plot needs matplotlib: pip install "kinema[plot]"') from None
    if args.output:
        _check_image_output(args.output)
    key_times = None
    start = max(args.start, 0.0)
    if args.file.lower().endswith(_KEYFRAME_SUFFIXES):
        kf = read_keyframes(args.file)
        motion = _bake(kf, args, start=start)
        key_times = {name: kf.key_times(name) for name in kf.keyed_joints}
        root = motion.skeleton.names[motion.skeleton.roots[0]]
        if len(kf.root_translation_times):
            key_times[root] = sorted(set(key_times.get(root, [])) | set(kf.root_translation_times))
    else:
        motion = load(args.file, args)
        first = int(np.ceil(start / motion.frame_time - 1e-9)) if motion.frame_time > 0 else 0
        last = motion.num_frames if args.end is None else int(np.floor(args.end / motion.frame_time + 1e-9)) + 1
        motion = motion[first:last]
        start = first * motion.frame_time
        if motion.num_frames == 0:
            raise CommandError(f"{args.file}: no frames between {args.start:g} s and the end")
    names = motion.skeleton.names
    joints = args.joint or [names[motion.skeleton.roots[0]]]
    for joint in joints:
        if joint not in names:
            raise CommandError(
                f"{args.file}: no joint named {joint!r}{suggest(joint, names)} "
                f"(kinema info {args.file} lists the joints)"
            )
        if not motion.skeleton.channels[names.index(joint)]:
            raise CommandError(f"{args.file}: joint {joint!r} has no channels to plot")
    from ..plotting import plot_channels

    title = f"{os.path.basename(args.file)}: {', '.join(joints)}"
    options = dict(key_times=key_times, title=title, start=start)
    if args.output:
        fig = plot_channels(motion, joints, **options)
        with writing(args.output), output_path(args.output) as tmp:
            fig.savefig(tmp, dpi=args.dpi)
        written(args.output)
        return 0
    import matplotlib.pyplot as plt

    if matplotlib.get_backend().lower() in ("agg", "pdf", "ps", "svg", "cairo", "template"):
        raise CommandError("no window can be opened here (no display); write a file with -o OUT.png")
    fig = plt.figure(figsize=(8, 1.2 + 2.2 * 2 * len(joints)), layout="constrained")
    plot_channels(motion, joints, figure=fig, **options)
    plt.show()
    return 0


def _check_image_output(path: str) -> None:
    """An image format matplotlib writes, named by the extension; a path that can be written."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in formats:
        found = f"Format {ext!r} is not supported" if ext else "no extension"
        raise CommandError(
            f"{path}: cannot write: {found}; expected an image ending in " + ", ".join("." + f for f in sorted(formats))
        )
    check_output(path)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``keyframes`` and ``plot`` subcommands to the ``kinema`` parser."""
    p = add_command(
        sub,
        "keyframes",
        cmd_keyframes,
        "bake a keyframe file (TOML or JSON) to BVH",
        "Interpolate the key postures of a keyframe file (step, linear or smooth, with easing) and "
        "write the baked motion as BVH.",
        examples=("kinema keyframes examples/wave.toml -o wave.bvh --fps 60",),
    )
    p.add_argument("file", metavar="KEYS.toml", help="keyframe file: TOML, or JSON when it ends in .json")
    add_bvh_output_options(p)
    _add_bake_options(p)

    p = add_command(
        sub,
        "plot",
        cmd_plot,
        "plot a joint's channel curves over time",
        "Draw joints' channel curves (rotations in degrees, positions in file units) against time, "
        "to an image with -o or in a window. A keyframe file (.toml, .json) is baked first and its keys marked.",
        examples=("kinema plot walk.bvh --joint RightArm --joint RightForeArm -o arm.png",),
    )
    p.add_argument("file", metavar="FILE", help="FILE.bvh, or a keyframe file KEYS.toml / KEYS.json")
    p.add_argument(
        "-j", "--joint", action="append", metavar="NAME", help="joint to plot (repeat for several; default: the root)"
    )
    p.add_argument("-o", "--output", metavar="OUT.png", help="image to write (PNG, SVG, PDF...); default: a window")
    p.add_argument("--dpi", type=count, default=110, help="resolution of the image (default 110)")
    p.add_argument("--start", type=number, default=0.0, metavar="SECONDS", help="plot from this time (default 0)")
    _add_bake_options(p, plot=True)
    add_read_options(p)


def _add_bake_options(p: argparse.ArgumentParser, plot: bool = False) -> None:
    add_fps_option(p, ("keyframe files: " if plot else "") + "frame rate to bake at (default: the file's fps, or 30)")
    p.add_argument(
        "--end",
        type=number,
        default=None,
        metavar="SECONDS",
        help="plot until this time (default: the end; for a keyframe file the last key)"
        if plot
        else "bake until this time (default: the last key)",
    )
