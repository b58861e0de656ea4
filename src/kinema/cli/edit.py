"""``kinema edit``: the editing operations on BVH files, one subcommand each, from one table.

Each row of :data:`OPERATIONS` names an operation, says what it does with examples,
lists its arguments and gives the function that runs it. Arguments of one kind are one
adder (:data:`FILE`, :data:`TRANSLATION`, ...) whose values the shared parsers of
:mod:`.options` check, so every operation reads them alike.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..editing import blending, root, timing, warping
from ..editing.mirror import mirror as mirror_motion
from ..editing.sampling import TRANSLATION_METHODS
from ..io._output import output_path
from ..motion import Motion
from ..rotations import quat_from_euler
from .options import (
    CommandError,
    add_bvh_output_options,
    add_command,
    add_fps_option,
    add_ground_option,
    add_group,
    add_metres_per_unit_option,
    add_read_options,
    add_report_option,
    add_up_option,
    check_output,
    count,
    floats,
    joint_names,
    load,
    number,
    positive,
    user_errors,
    vec3,
    whole,
    write_motion,
    write_report,
    writing,
    written,
)

Adder = Callable[[argparse.ArgumentParser], object]
Edited = Motion | tuple[Motion, str]  # the edited motion, and what to add to the line that reports it


def arg(*flags: str, **options: object) -> Adder:
    """An argument of an operation: :meth:`argparse.ArgumentParser.add_argument`'s flags and options."""
    return lambda p: p.add_argument(*flags, **options)


@dataclass(frozen=True)
class Operation:
    """One ``kinema edit`` subcommand: what it does, examples, its arguments, and the function that runs it."""

    name: str
    help: str
    examples: tuple[str, ...]
    arguments: tuple[Adder, ...]
    run: Callable[[argparse.Namespace], Edited]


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


def time_keys(text: str) -> np.ndarray:
    """``--keys S,T;S,T;...``: (source, output) time pairs ``(K, 2)``."""
    return np.array([floats(pair, 2) for pair in text.split(";")])


def _timewarp(args: argparse.Namespace) -> Motion:
    m = load(args.file, args)
    if (args.speed is None) == (args.keys is None):
        raise CommandError("give one of --speed or --keys")
    return timing.time_warp(m, speed=args.speed, keys=args.keys, fps=args.fps, translation=args.translation)


def _align(args: argparse.Namespace) -> Edited:
    check_output(args.warp)
    a, b = load(args.reference, args), load(args.file, args)
    result = timing.dtw_align(a, b, translation=args.translation, slope_limit=args.slope_limit)
    if args.warp:
        with writing(args.warp), output_path(args.warp) as tmp:
            np.savetxt(
                tmp,
                np.column_stack([a.times, result.source_times]),
                delimiter=",",
                header="time,source_time",
                comments="",
            )
        written(args.warp, f" ({a.num_frames} rows: time, source_time)")
    low, high = result.slopes
    return result.aligned, f", warp slope {low:.3g} to {high:.3g}, limit {args.slope_limit:g}"


def _blend(args: argparse.Namespace) -> Motion:
    return blending.blend(
        [load(f, args) for f in args.files],
        args.weights,
        method=args.method,
        align=args.align,
        align_root=args.align_root,
        translation=args.translation,
        slope_limit=args.slope_limit,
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


def _pose_keys(m: Motion, args: argparse.Namespace) -> list[warping.Key]:
    """``--pose FRAME=SOURCE``: whole postures of other frames."""
    keys = []
    for text in args.pose or []:
        try:
            frame, source = (int(x) for x in text.split("="))
        except ValueError:
            raise CommandError(f"--pose {text!r}: expected FRAME=SOURCE_FRAME") from None
        if not 0 <= source < m.num_frames:
            raise CommandError(f"--pose {text!r}: source frame outside the motion's {m.num_frames} frames")
        keys.append(warping.Key.whole(frame, m.posture(source)))
    return keys


def _position_keys(m: Motion, args: argparse.Namespace) -> list[warping.Key]:
    """``--move FRAME:JOINT:DX,DY,DZ`` (by a world offset) and ``--at FRAME:JOINT:X,Y,Z`` (to a world point)."""
    keys = []
    world = m.world().positions if args.move else None
    for text in args.move or []:
        frame, joint, vec = _parse_key(text, "--move")
        j = m.skeleton.index(joint)
        if not 0 <= frame < m.num_frames:
            raise CommandError(f"--move {text!r}: frame outside the motion's {m.num_frames} frames")
        keys.append(warping.Key.at(frame, joint, world[frame, j] + vec3(vec)))
    for text in args.at or []:
        frame, joint, vec = _parse_key(text, "--at")
        keys.append(warping.Key.at(frame, joint, vec3(vec)))
    return keys


def _angle_keys(m: Motion, args: argparse.Namespace) -> list[warping.Key]:
    """``--angles FRAME:JOINT:A,B,C``: a joint's rotation channels, in degrees and its channel order."""
    keys = []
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
    return keys


def _warp(args: argparse.Namespace) -> Motion:
    m = load(args.file, args)
    keys = _pose_keys(m, args) + _position_keys(m, args) + _angle_keys(m, args)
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
    return mirror_motion(load(args.file, args), pairs=pairs, normal=normal, up=args.up)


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

    check_output(args.report)
    ground = None if args.no_ground else ("auto" if args.ground is None else args.ground)
    result = foot_lock(
        load(args.file, args),
        feet=args.feet,
        blend=args.blend,
        ground=ground,
        height=args.height,
        speed=args.speed,
        up=args.up,
        metres_per_unit=args.metres_per_unit,
    )
    write_report(args.report, {"file": args.file, "output": args.output, **result.summary()})
    return result.motion


# -- the arguments: one adder per kind of argument, shared by the operations that take it ----------------------------

FILE = arg("file", metavar="FILE.bvh")
FILES = arg("files", nargs="+", metavar="FILE.bvh")
TRANSLATION = arg(
    "--translation",
    choices=TRANSLATION_METHODS,
    default="linear",
    help="interpolation of translations (rotations are always slerped)",
)
METHOD = arg(
    "--method",
    choices=blending.BLEND_METHODS,
    default="slerp",
    help="incremental slerp or normalized weighted quaternion average",
)
NO_ALIGN = arg("--no-align", action="store_true", help="keep every clip where it is (do not continue the root's path)")
SLOPE_LIMIT = arg(
    "--slope-limit",
    type=positive,
    default=timing.SLOPE_LIMIT,
    metavar="S",
    help=f"DTW: play a clip at most S times faster or slower (at least 1.25; default {timing.SLOPE_LIMIT:g})",
)

OPERATIONS = (
    Operation(
        "slice",
        "keep a range of frames or of time",
        (
            "kinema edit slice walk.bvh --start 100 --stop 400 -o part.bvh",
            "kinema edit slice walk.bvh --start-time 1.5 --stop-time 3 -o part.bvh",
        ),
        (
            FILE,
            arg("--start", type=int, default=None, help="first frame (0-based)"),
            arg("--stop", type=int, default=None, help="frame to stop before"),
            arg("--step", type=count, default=1, help="keep every STEP-th frame"),
            arg("--start-time", type=number, default=None, metavar="SECONDS"),
            arg("--stop-time", type=number, default=None, metavar="SECONDS"),
        ),
        _slice,
    ),
    Operation(
        "concat",
        "play clips one after another, each continuing the last one's root position and heading",
        ("kinema edit concat walk.bvh run.bvh --blend 20 -o walk_run.bvh",),
        (
            FILES,
            arg("--blend", type=whole, default=0, metavar="FRAMES", help="cross-fade this many frames at each seam"),
            NO_ALIGN,
        ),
        _concat,
    ),
    Operation(
        "resample",
        "change the frame rate (slerp for rotations)",
        ("kinema edit resample walk.bvh --fps 30 -o walk30.bvh",),
        (FILE, lambda p: add_fps_option(p, "the new frame rate", required=True), TRANSLATION),
        _resample,
    ),
    Operation(
        "timewarp",
        "retime a motion by a speed factor or by (source, output) time keys",
        (
            "kinema edit timewarp walk.bvh --speed 0.5 -o slow.bvh",
            "kinema edit timewarp walk.bvh --keys '0,0;1,2;4,3' -o retimed.bvh  # source 1 s plays at 2 s, 4 s at 3 s",
        ),
        (
            FILE,
            arg("--speed", type=positive, default=None, help="playback speed (2 = twice as fast)"),
            arg(
                "--keys",
                type=time_keys,
                default=None,
                metavar="S,T;S,T;...",
                help="source time S shown at output time T, both increasing (monotone cubic between keys)",
            ),
            lambda p: add_fps_option(p, "output frame rate (default: the input's)"),
            TRANSLATION,
        ),
        _timewarp,
    ),
    Operation(
        "align",
        "time-align FILE to REFERENCE by dynamic time warping on poses",
        ("kinema edit align walk.bvh walk_fast.bvh -o aligned.bvh --warp warp.csv",),
        (
            arg("reference", metavar="REFERENCE.bvh"),
            FILE,
            arg("--warp", default=None, metavar="WARP.csv", help="also write the time map (time, source_time)"),
            SLOPE_LIMIT,
            TRANSLATION,
        ),
        _align,
    ),
    Operation(
        "blend",
        "weighted blend of motions of one skeleton",
        ("kinema edit blend walk.bvh limp.bvh --weights 0.7,0.3 --align dtw -o mix.bvh",),
        (
            FILES,
            arg("--weights", type=floats, default=None, metavar="W,W,...", help="one weight per file (default: equal)"),
            METHOD,
            arg(
                "--align",
                choices=blending.ALIGN_METHODS,
                default="none",
                help="time alignment first: none (equal times), duration (stretch to the first), dtw",
            ),
            SLOPE_LIMIT,
            arg(
                "--align-root",
                action="store_true",
                help="start every clip where and as the first one starts (ground position and heading)",
            ),
            TRANSLATION,
        ),
        _blend,
    ),
    Operation(
        "transition",
        "go from FIRST to SECOND, cross-fading over some frames",
        ("kinema edit transition walk.bvh run.bvh --frames 30 -o walk_to_run.bvh",),
        (
            arg("first", metavar="FIRST.bvh"),
            arg("second", metavar="SECOND.bvh"),
            arg("--frames", type=whole, required=True, help="length of the cross-fade in frames"),
            METHOD,
            NO_ALIGN,
        ),
        _transition,
    ),
    Operation(
        "warp",
        "motion warping: hit key postures, keep the detail elsewhere",
        (
            "kinema edit warp walk.bvh --move 120:LeftHand:0,10,0 --pose 300=250 --radius 0.4 -o warped.bvh",
            "kinema edit warp walk.bvh --angles 200:LeftLeg:0,0,80 -o knee.bvh  # LeftLeg channels Z,Y,X",
        ),
        (
            FILE,
            arg("--pose", action="append", metavar="FRAME=SOURCE", help="at FRAME, the posture of frame SOURCE"),
            arg(
                "--move",
                action="append",
                metavar="FRAME:JOINT:DX,DY,DZ",
                help="at FRAME, move JOINT by this world offset (IK; repeatable)",
            ),
            arg(
                "--at",
                action="append",
                metavar="FRAME:JOINT:X,Y,Z",
                help="at FRAME, put JOINT at this world position (IK; repeatable)",
            ),
            arg(
                "--angles",
                action="append",
                metavar="FRAME:JOINT:A,B,C",
                help="at FRAME, JOINT's rotation channels (degrees, in its channel order; repeatable)",
            ),
            arg("--radius", type=positive, default=0.5, metavar="SECONDS", help="reach of each key (default 0.5)"),
            arg("--chain", type=count, default=2, help="ancestors moved by a position key (default 2)"),
        ),
        _warp,
    ),
    Operation(
        "mirror",
        "swap left and right",
        ("kinema edit mirror walk.bvh -o mirrored.bvh --pair lclavicle,rclavicle",),
        (
            FILE,
            arg("--pair", action="append", metavar="LEFT,RIGHT", help="a joint pair the names do not reveal"),
            arg(
                "--normal",
                default=None,
                metavar="AXIS",
                help="mirror plane normal, perpendicular to the up axis: X, Y, Z or x,y,z "
                "(default: the skeleton's lateral axis)",
            ),
            add_up_option,
        ),
        _mirror,
    ),
    Operation(
        "footlock",
        "hold the feet still during their ground contacts (Kovar et al. 2002) and above the ground",
        (
            "kinema edit footlock walk.bvh -o locked.bvh --report footlock.json",
            "kinema edit footlock walk.bvh -o locked.bvh --feet LeftFoot,RightFoot --blend 0.3",
        ),
        (
            FILE,
            arg(
                "--feet",
                type=joint_names,
                default=None,
                metavar="A,B",
                help="the ankle joints (default: found by name)",
            ),
            lambda p: add_report_option(p, "contacts and drift before/after"),
            arg("--blend", type=positive, default=0.2, metavar="SECONDS", help="fade in/out around contacts (0.2)"),
            arg(
                "--height",
                type=positive,
                default=0.05,
                metavar="M",
                help="contact: metres above the joint's planted level (0.05)",
            ),
            arg("--speed", type=positive, default=0.4, metavar="M/S", help="contact: slower than this (0.4 m/s)"),
            add_metres_per_unit_option,
            lambda p: add_ground_option(p, None, "0 when the feet come within 10 cm of it, else their lowest level"),
            arg("--no-ground", action="store_true", help="do not keep the feet above the ground"),
            add_up_option,
        ),
        _footlock,
    ),
    Operation(
        "translate",
        "move the whole motion",
        ("kinema edit translate walk.bvh --by 0,0,100 -o moved.bvh",),
        (FILE, arg("--by", type=vec3, required=True, metavar="X,Y,Z")),
        _translate,
    ),
    Operation(
        "rotate",
        "turn the motion about the up axis (through the root's first position)",
        ("kinema edit rotate walk.bvh --degrees 90 -o turned.bvh",),
        (FILE, arg("--degrees", type=number, required=True), add_up_option),
        _rotate,
    ),
    Operation(
        "scale",
        "scale the character and its motion (or only the root's travel)",
        ("kinema edit scale walk.bvh --factor 2.54 -o walk_cm.bvh",),
        (
            FILE,
            arg("--factor", type=positive, required=True),
            arg("--trajectory", action="store_true", help="scale only the root's travel on the ground"),
            add_up_option,
        ),
        _scale,
    ),
    Operation(
        "inplace",
        "remove the root's travel on the ground (motion in place)",
        ("kinema edit inplace walk.bvh -o treadmill.bvh",),
        (FILE, add_up_option),
        _in_place,
    ),
)


def _edit(operation: Operation) -> Callable[[argparse.Namespace], int]:
    """Run an operation and write its result as BVH; the library's errors name the operation (one line)."""

    def run(args: argparse.Namespace) -> int:
        check_output(args.output)
        with user_errors(f"kinema edit {operation.name}"):
            edited = operation.run(args)
        motion, details = edited if isinstance(edited, tuple) else (edited, "")
        write_motion(motion, args, details)
        return 0

    return run


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``kinema edit`` and a subcommand per row of :data:`OPERATIONS` to the main parser's subparsers."""
    ops = add_group(
        sub,
        "edit",
        "edit motions: slice, concat, resample, time warp, blend, warp, mirror, footlock, ...",
        "Edit BVH motions; every subcommand reads BVH and writes a new BVH file.",
        examples=("kinema edit resample walk.bvh --fps 30 -o walk30.bvh",),
        what="OPERATION",
    )
    for operation in OPERATIONS:
        p = add_command(ops, operation.name, _edit(operation), operation.help, examples=operation.examples)
        for add in operation.arguments:
            add(p)
        add_bvh_output_options(p)
        add_read_options(p)
