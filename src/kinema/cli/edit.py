"""``kinema edit``: the editing operations on BVH files, one subcommand each."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import numpy as np

from ..editing import blending, root, timing, warping
from ..editing.mirror import mirror as mirror_motion
from ..errors import BVHError, KinemaError
from ..io._output import output_path
from ..io.bvh import write_bvh
from ..motion import Motion
from ..rotations import quat_from_euler
from .options import (
    CommandError,
    add_precision_option,
    add_read_options,
    add_up_option,
    check_output,
    floats,
    load,
    positive,
    vec3,
    write_report,
    writing,
)

_Formatter = argparse.RawDescriptionHelpFormatter


def _guard(run: Callable[[argparse.Namespace], Motion]) -> Callable[[argparse.Namespace], int]:
    """Run an edit and write its result as BVH.

    The library's errors (:class:`~kinema.errors.KinemaError`) and the options' own become
    one line naming the operation; a file that cannot be read keeps its ``FILE:LINE:COL``
    message; anything else is a bug and shows its traceback.
    """

    def wrapped(args: argparse.Namespace) -> int:
        check_output(args.output)
        try:
            motion = run(args)
        except BVHError:
            raise
        except (KinemaError, argparse.ArgumentTypeError) as exc:
            raise CommandError(f"kinema edit {args.edit}: {exc}") from None
        with writing(args.output):
            write_bvh(motion, args.output, precision=args.precision)
        print(f"wrote {args.output} ({motion.num_frames} frames at {motion.fps:g} fps)", file=sys.stderr)
        return 0

    return wrapped


def _slice(args: argparse.Namespace) -> Motion:
    m = load(args.file, args)
    if args.start_time is not None or args.stop_time is not None:
        if args.start is not None or args.stop is not None:
            raise CommandError("give frames (--start/--stop) or times (--start-time/--stop-time), not both")
        return timing.slice_time(m, args.start_time or 0.0, args.stop_time)
    return timing.slice_frames(m, args.start, args.stop, args.step)


def _concat(args: argparse.Namespace) -> Motion:
    return blending.concatenate([load(f, args) for f in args.files], blend=args.blend, align_root=not args.no_align)


def _resample(args: argparse.Namespace) -> Motion:
    return timing.resample(load(args.file, args), args.fps, translation=args.translation)


def _timewarp(args: argparse.Namespace) -> Motion:
    m = load(args.file, args)
    if (args.speed is None) == (args.keys is None):
        raise CommandError("give one of --speed or --keys")
    keys = None if args.keys is None else np.array([floats(p, 2) for p in args.keys.split(";")])
    return timing.time_warp(m, speed=args.speed, keys=keys, fps=args.fps, translation=args.translation)


def _align(args: argparse.Namespace) -> Motion:
    if args.warp:
        check_output(args.warp)
    a, b = load(args.reference, args), load(args.file, args)
    result = timing.dtw_align(a, b, translation=args.translation)
    if args.warp:
        with writing(args.warp), output_path(args.warp) as tmp:
            np.savetxt(
                tmp,
                np.column_stack([a.times, result.source_times]),
                delimiter=",",
                header="time,source_time",
                comments="",
            )
    return result.aligned


def _blend(args: argparse.Namespace) -> Motion:
    motions = [load(f, args) for f in args.files]
    weights = None if args.weights is None else floats(args.weights)
    return blending.blend(
        motions, weights, method=args.method, align=args.align, align_root=args.align_root, translation=args.translation
    )


def _transition(args: argparse.Namespace) -> Motion:
    a, b = load(args.first, args), load(args.second, args)
    return blending.transition(a, b, args.frames, align_root=not args.no_align, method=args.method)


def _parse_key(text: str, what: str) -> tuple[int, str, str]:
    parts = text.split(":", 2)
    if len(parts) != 3:
        raise CommandError(f"{what} {text!r}: expected FRAME:JOINT:X,Y,Z")
    try:
        return int(parts[0]), parts[1], parts[2]
    except ValueError:
        raise CommandError(f"{what} {text!r}: FRAME must be an integer") from None


def _warp(args: argparse.Namespace) -> Motion:
    m = load(args.file, args)
    keys = []
    for text in args.pose or []:
        try:
            frame, source = (int(x) for x in text.split("="))
        except ValueError:
            raise CommandError(f"--pose {text!r}: expected FRAME=SOURCE_FRAME") from None
        if not 0 <= source < m.num_frames:
            raise CommandError(f"--pose {text!r}: source frame outside the motion's {m.num_frames} frames")
        keys.append(warping.Key.whole(frame, m.posture(source)))
    if args.move:
        world = m.world().positions
    for text in args.move or []:
        frame, joint, vec = _parse_key(text, "--move")
        j = m.skeleton.index(joint)
        if not 0 <= frame < m.num_frames:
            raise CommandError(f"--move {text!r}: frame outside the motion's {m.num_frames} frames")
        keys.append(warping.Key.at(frame, joint, world[frame, j] + vec3(vec)))
    for text in args.at or []:
        frame, joint, vec = _parse_key(text, "--at")
        keys.append(warping.Key.at(frame, joint, vec3(vec)))
    for text in args.angles or []:
        frame, joint, vec = _parse_key(text, "--angles")
        order = m.skeleton.rotation_orders[m.skeleton.index(joint)]
        if not order:
            raise CommandError(f"--angles {text!r}: joint {joint!r} has no rotation channels")
        try:
            angles = floats(vec, len(order))
        except argparse.ArgumentTypeError as exc:
            raise CommandError(f"--angles {text!r}: {exc} (the joint's channels are {', '.join(order)})") from None
        keys.append(warping.Key.local(frame, joint, rotation=quat_from_euler(angles, order, degrees=True)))
    if not keys:
        raise CommandError("give at least one key: --pose, --move, --at or --angles")
    return warping.motion_warp(m, keys, radius=args.radius, chain=args.chain)


def _mirror(args: argparse.Namespace) -> Motion:
    pairs = [tuple(p.split(",")) for p in args.pair or []]
    if any(len(p) != 2 for p in pairs):
        raise CommandError("--pair expects LEFT,RIGHT")
    normal = args.normal
    if normal is not None and normal.strip("+-").upper() not in ("X", "Y", "Z"):
        normal = vec3(normal)
    return mirror_motion(load(args.file, args), pairs=pairs, normal=normal)


def _translate(args: argparse.Namespace) -> Motion:
    return root.translate(load(args.file, args), args.by)


def _rotate(args: argparse.Namespace) -> Motion:
    return root.rotate(load(args.file, args), args.degrees, up=args.up)


def _scale(args: argparse.Namespace) -> Motion:
    return root.scale(load(args.file, args), args.factor, up=args.up, trajectory_only=args.trajectory)


def _in_place(args: argparse.Namespace) -> Motion:
    return root.in_place(load(args.file, args), up=args.up)


def _footlock(args: argparse.Namespace) -> Motion:
    from ..ik.footlock import foot_lock

    if args.report:
        check_output(args.report)
    feet = [f.strip() for f in args.feet.split(",") if f.strip()] if args.feet else None
    ground = None if args.no_ground else ("auto" if args.ground is None else args.ground)
    result = foot_lock(
        load(args.file, args),
        feet=feet,
        blend=args.blend,
        ground=ground,
        height=args.height,
        speed=args.speed,
        up=args.up,
        metres_per_unit=args.metres_per_unit,
    )
    if args.report:
        write_report(args.report, {"file": args.file, "output": args.output, **result.summary()})
    return result.motion


def _command(sub, name: str, run: Callable, help: str, example: str) -> argparse.ArgumentParser:
    p = sub.add_parser(
        name,
        help=help,
        description=help[0].upper() + help[1:] + ".",
        epilog=f"example:\n  {example}",
        formatter_class=_Formatter,
    )
    p.set_defaults(run=_guard(run), edit=name)
    return p


def _output(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="OUT.bvh")
    add_precision_option(p)
    add_read_options(p)


def _translation(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--translation",
        choices=("linear", "cubic"),
        default="linear",
        help="interpolation of translations (rotations are always slerped)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``kinema edit`` and its subcommands to the main parser's subparsers."""
    edit = sub.add_parser(
        "edit",
        help="edit motions: slice, concat, resample, time warp, blend, warp, mirror, footlock, ...",
        description="Edit BVH motions; every subcommand reads BVH and writes a new BVH file.",
        epilog="example:\n  kinema edit resample walk.bvh --fps 30 -o walk30.bvh",
        formatter_class=_Formatter,
    )
    ops = edit.add_subparsers(dest="edit", required=True, metavar="OPERATION")

    p = _command(
        ops,
        "slice",
        _slice,
        "keep a range of frames or of time",
        "kinema edit slice walk.bvh --start 100 --stop 400 -o part.bvh\n"
        "  kinema edit slice walk.bvh --start-time 1.5 --stop-time 3 -o part.bvh",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--start", type=int, default=None, help="first frame (0-based)")
    p.add_argument("--stop", type=int, default=None, help="frame to stop before")
    p.add_argument("--step", type=int, default=1, help="keep every STEP-th frame")
    p.add_argument("--start-time", type=float, default=None, metavar="SECONDS")
    p.add_argument("--stop-time", type=float, default=None, metavar="SECONDS")
    _output(p)

    p = _command(
        ops,
        "concat",
        _concat,
        "play clips one after another, each continuing the last one's root position and heading",
        "kinema edit concat walk.bvh run.bvh --blend 20 -o walk_run.bvh",
    )
    p.add_argument("files", nargs="+", metavar="FILE.bvh")
    p.add_argument("--blend", type=int, default=0, metavar="FRAMES", help="cross-fade this many frames at each seam")
    p.add_argument("--no-align", action="store_true", help="keep every clip where it is (no root alignment)")
    _output(p)

    p = _command(
        ops,
        "resample",
        _resample,
        "change the frame rate (slerp for rotations)",
        "kinema edit resample walk.bvh --fps 30 -o walk30.bvh",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--fps", type=float, required=True)
    _translation(p)
    _output(p)

    p = _command(
        ops,
        "timewarp",
        _timewarp,
        "retime a motion by a speed factor or by (source, output) time keys",
        "kinema edit timewarp walk.bvh --speed 0.5 -o slow.bvh\n"
        "  kinema edit timewarp walk.bvh --keys '0,0;1,2;4,3' -o retimed.bvh  "
        "# source 1 s plays at 2 s, 4 s at 3 s",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--speed", type=float, default=None, help="playback speed (2 = twice as fast)")
    p.add_argument(
        "--keys",
        default=None,
        metavar="S,T;S,T;...",
        help="source time S shown at output time T, both increasing (monotone cubic between keys)",
    )
    p.add_argument("--fps", type=float, default=None, help="output frame rate (default: the input's)")
    _translation(p)
    _output(p)

    p = _command(
        ops,
        "align",
        _align,
        "time-align FILE to REFERENCE by dynamic time warping on poses",
        "kinema edit align walk.bvh walk_fast.bvh -o aligned.bvh --warp warp.csv",
    )
    p.add_argument("reference", metavar="REFERENCE.bvh")
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--warp", default=None, metavar="WARP.csv", help="also write the time map (time, source_time)")
    _translation(p)
    _output(p)

    p = _command(
        ops,
        "blend",
        _blend,
        "weighted blend of motions of one skeleton",
        "kinema edit blend walk.bvh limp.bvh --weights 0.7,0.3 --align dtw -o mix.bvh",
    )
    p.add_argument("files", nargs="+", metavar="FILE.bvh")
    p.add_argument("--weights", default=None, metavar="W,W,...", help="one weight per file (default: equal)")
    p.add_argument(
        "--method",
        choices=blending.BLEND_METHODS,
        default="slerp",
        help="incremental slerp or normalized weighted quaternion average",
    )
    p.add_argument(
        "--align",
        choices=blending.ALIGN_METHODS,
        default="none",
        help="time alignment first: none (equal times), duration (stretch to the first), dtw",
    )
    p.add_argument(
        "--align-root",
        action="store_true",
        help="start every clip where and as the first one starts (ground position and heading)",
    )
    _translation(p)
    _output(p)

    p = _command(
        ops,
        "transition",
        _transition,
        "go from FIRST to SECOND, cross-fading over some frames",
        "kinema edit transition walk.bvh run.bvh --frames 30 -o walk_to_run.bvh",
    )
    p.add_argument("first", metavar="FIRST.bvh")
    p.add_argument("second", metavar="SECOND.bvh")
    p.add_argument("--frames", type=int, required=True, help="length of the cross-fade in frames")
    p.add_argument("--method", choices=blending.BLEND_METHODS, default="slerp")
    p.add_argument("--no-align", action="store_true", help="do not continue the root position and heading")
    _output(p)

    p = _command(
        ops,
        "warp",
        _warp,
        "motion warping: hit key postures, keep the detail elsewhere",
        "kinema edit warp walk.bvh --move 120:LeftHand:0,10,0 --pose 300=250 --radius 0.4 -o warped.bvh\n"
        "  kinema edit warp walk.bvh --angles 200:LeftLeg:0,0,80 -o knee.bvh  # LeftLeg channels Z,Y,X",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument(
        "--pose",
        action="append",
        metavar="FRAME=SOURCE",
        help="at FRAME, the whole posture of frame SOURCE (repeatable)",
    )
    p.add_argument(
        "--move",
        action="append",
        metavar="FRAME:JOINT:DX,DY,DZ",
        help="at FRAME, move JOINT by this world offset (IK; repeatable)",
    )
    p.add_argument(
        "--at",
        action="append",
        metavar="FRAME:JOINT:X,Y,Z",
        help="at FRAME, put JOINT at this world position (IK; repeatable)",
    )
    p.add_argument(
        "--angles",
        action="append",
        metavar="FRAME:JOINT:A,B,C",
        help="at FRAME, JOINT's rotation channels (degrees, in its channel order; repeatable)",
    )
    p.add_argument("--radius", type=float, default=0.5, metavar="SECONDS", help="reach of each key (default 0.5)")
    p.add_argument("--chain", type=int, default=2, help="ancestors moved by a position key (default 2)")
    _output(p)

    p = _command(
        ops,
        "mirror",
        _mirror,
        "swap left and right",
        "kinema edit mirror walk.bvh -o mirrored.bvh --pair lclavicle,rclavicle",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--pair", action="append", metavar="LEFT,RIGHT", help="a joint pair the names do not reveal")
    p.add_argument(
        "--normal",
        default=None,
        metavar="AXIS",
        help="mirror plane normal: X, Y, Z or x,y,z (default: the skeleton's lateral axis)",
    )
    _output(p)

    p = _command(
        ops,
        "footlock",
        _footlock,
        "hold the feet still during their ground contacts (Kovar et al. 2002) and above the ground",
        "kinema edit footlock walk.bvh -o locked.bvh --report footlock.json\n"
        "  kinema edit footlock walk.bvh -o locked.bvh --feet LeftFoot,RightFoot --blend 0.3",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--feet", default=None, metavar="A,B", help="the ankle joints (default: found by name)")
    p.add_argument("--report", default=None, metavar="r.json", help="write contacts and drift before/after as JSON")
    p.add_argument("--blend", type=positive, default=0.2, metavar="SECONDS", help="fade in/out around contacts (0.2)")
    p.add_argument(
        "--height",
        type=positive,
        default=0.05,
        metavar="M",
        help="contact: metres above the joint's planted level (0.05)",
    )
    p.add_argument("--speed", type=positive, default=0.4, metavar="M/S", help="contact: slower than this (0.4 m/s)")
    p.add_argument(
        "--metres-per-unit",
        type=positive,
        default=None,
        metavar="M",
        help="length of one file unit in metres (default: guessed from the figure's height)",
    )
    p.add_argument(
        "--ground",
        type=float,
        default=None,
        metavar="H",
        help="ground height along up, file units (default: 0 when the feet come within 10 cm of it, else their "
        "lowest level)",
    )
    p.add_argument("--no-ground", action="store_true", help="do not keep the feet above the ground")
    add_up_option(p)
    _output(p)

    p = _command(
        ops,
        "translate",
        _translate,
        "move the whole motion",
        "kinema edit translate walk.bvh --by 0,0,100 -o moved.bvh",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--by", type=vec3, required=True, metavar="X,Y,Z")
    _output(p)

    p = _command(
        ops,
        "rotate",
        _rotate,
        "turn the motion about the up axis (through the root's first position)",
        "kinema edit rotate walk.bvh --degrees 90 -o turned.bvh",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--degrees", type=float, required=True)
    add_up_option(p)
    _output(p)

    p = _command(
        ops,
        "scale",
        _scale,
        "scale the character and its motion (or only the root's travel)",
        "kinema edit scale walk.bvh --factor 2.54 -o walk_cm.bvh",
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--factor", type=float, required=True)
    p.add_argument("--trajectory", action="store_true", help="scale only the root's travel on the ground")
    add_up_option(p)
    _output(p)

    p = _command(
        ops,
        "inplace",
        _in_place,
        "remove the root's travel on the ground (motion in place)",
        "kinema edit inplace walk.bvh -o treadmill.bvh",
    )
    p.add_argument("file", metavar="FILE.bvh")
    add_up_option(p)
    _output(p)
