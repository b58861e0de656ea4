"""``kinema ik`` (targets for joints, solved over a range of frames) and ``kinema metrics`` (foot skating and more)."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..errors import BVHError, KinemaError
from ..io.bvh import write_bvh
from ..motion import Motion
from .options import (
    CommandError,
    add_precision_option,
    add_read_options,
    add_up_option,
    check_output,
    count,
    load,
    positive,
    write_report,
    writing,
)

_Formatter = argparse.RawDescriptionHelpFormatter


def frame_range(text: str | None, frames: int) -> tuple[int, int]:
    """``--frames A:B`` (either end may be left out) as ``(start, stop)`` within a motion of ``frames`` frames."""
    if text is None:
        return 0, frames
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        start = int(parts[0]) if parts[0].strip() else 0
        stop = int(parts[1]) if parts[1].strip() else frames
    except ValueError:
        raise CommandError(f"--frames {text!r}: expected A:B (frame numbers, 0-based, B not included)") from None
    if not 0 <= start < stop <= frames:
        raise CommandError(
            f"--frames {text!r}: the range must lie within the motion's {frames} frames and not be empty"
        )
    return start, stop


def read_csv_target(path: str, rows: int) -> np.ndarray:
    """An ``x,y,z`` row per frame solved (an optional header line is skipped)."""
    try:
        with open(path, encoding="utf-8-sig") as f:
            lines = f.read().splitlines()
    except OSError as exc:
        raise CommandError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise CommandError(f"{path}: not a text file") from None
    out = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            values = [float(x) for x in line.split(",")]
        except ValueError:
            if not out and number == 1:  # a header
                continue
            raise CommandError(f"{path}:{number}: expected x,y,z (three numbers), got {line.strip()!r}") from None
        if len(values) != 3 or not all(np.isfinite(values)):
            raise CommandError(f"{path}:{number}: expected x,y,z (three finite numbers), got {line.strip()!r}")
        out.append(values)
    if len(out) != rows:
        raise CommandError(f"{path}: {len(out)} rows, but the frames solved are {rows}: give one x,y,z row per frame")
    return np.array(out)


def parse_target(text: str, motion: Motion, rows: int):  # noqa: ANN201 (a kinema.ik.Target)
    """``JOINT=X,Y,Z`` or ``JOINT=path.csv`` as a :class:`kinema.ik.Target` (the joint checked against the skeleton)."""
    from ..ik import Target

    joint, sep, value = text.partition("=")
    if not sep or not joint.strip() or not value.strip():
        raise CommandError(f"--target {text!r}: expected JOINT=X,Y,Z or JOINT=path.csv")
    joint = joint.strip()
    motion.skeleton.index(joint)  # a JointError names the closest joint
    parts = value.split(",")
    try:
        point = np.array([float(x) for x in parts])
    except ValueError:
        point = None
    if point is not None:
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise CommandError(f"--target {text!r}: expected three finite numbers X,Y,Z")
        return Target(joint, point)
    if len(parts) > 1 and not value.lower().endswith(".csv"):
        raise CommandError(f"--target {text!r}: expected X,Y,Z (numbers) or a CSV file")
    return Target(joint, read_csv_target(value, rows))


def cmd_ik(args: argparse.Namespace) -> int:
    from ..ik import solve

    check_output(args.output)
    if args.report:
        check_output(args.report)
    motion = load(args.file, args)
    start, stop = frame_range(args.frames, motion.num_frames)
    try:
        targets = [parse_target(t, motion, stop - start) for t in args.target]
        fixed = [f.strip() for spec in args.fix or [] for f in spec.split(",") if f.strip()]
        for f in fixed:
            motion.skeleton.index(f)
        result = solve(
            motion,
            targets,
            method=args.method,
            fixed=fixed,
            frames=(start, stop),
            chain=args.chain,
            hold_orientation=args.hold_orientation,
            max_iterations=args.iterations,
        )
    except BVHError:
        raise
    except KinemaError as exc:
        raise CommandError(f"kinema ik: {exc}") from None
    with writing(args.output):
        write_bvh(result.motion, args.output, precision=args.precision)
    if args.report:
        report = {"file": args.file, "output": args.output, "units": "file units", **result.summary()}
        write_report(args.report, report)
    worst = np.nanmax(result.residuals) if np.isfinite(result.residuals).any() else 0.0
    print(
        f"wrote {args.output} ({stop - start} frames solved with {args.method}; "
        f"largest residual {worst:.3g} file units)",
        file=sys.stderr,
    )
    return 0


def _print_metrics(info: dict) -> None:
    u = info["units"]
    print(f"File: {info['file']}")
    print(
        f"Frames: {info['frames']} at {info['fps']:g} fps, up {info['up_axis']}, "
        f"lengths in metres ({u['metres_per_unit']:.4g} m per file unit, {u['unit_guess']}), "
        f"ground at height {info['ground_height_file_units']:g} file units"
    )
    r = info["foot_skating_ratio"]
    print(
        f"Foot skating ratio (GMD): {r['value']:.4f}  [{', '.join(r['feet'])}; below {r['height_threshold_m']} m, "
        f"faster than {r['speed_threshold_m_per_s']} m/s at {r['resampled_fps']:g} fps, "
        f"{r['window_frames']}-frame window]"
    )
    s = info["height_weighted_skate"]
    print(f"Height-weighted skate (Zhang et al. 2018): {s['value_m_per_s']:.4f} m/s  [H = {s['H_m']} m]")
    t = info["contacts"]["thresholds"]
    print(
        f"Contacts (below {t['height_m']} m above each joint's planted level, slower than {t['speed_m_per_s']} m/s, "
        f"{t['median_filter_s']} s median filter; ending faster than {t['release_speed_m_per_s']:g} m/s or "
        f"{t['lift_m']} m above where they began):"
    )
    for name, c in info["contacts"]["joints"].items():
        d = info["contact_drift_m"][name]
        print(
            f"  {name}: {c['contact_frames']} frames in {c['contacts']} contacts; drift during contacts "
            f"median {d['median']:.4f} m, 90th percentile {d['p90']:.4f} m, max {d['max']:.4f} m"
        )
    print("Ground penetration:")
    for name, p in info["ground_penetration"].items():
        print(f"  {name}: deepest {p['max_depth_m']:.4f} m, {100 * p['frames_below']:.1f}% of frames below")
    joints = info["joints"]
    fast = sorted(joints, key=lambda n: -joints[n]["peak_speed_m_per_s"])[:5]
    print(
        "Peak speed (m/s) and acceleration (m/s^2), fastest joints: "
        + ", ".join(
            f"{n} {joints[n]['peak_speed_m_per_s']:.2f} / {joints[n]['peak_acceleration_m_per_s2']:.1f}" for n in fast
        )
        + " (every joint in --json)"
    )


def cmd_metrics(args: argparse.Namespace) -> int:
    from ..ik.metrics import metrics

    motion = load(args.file, args)
    feet = [f.strip() for f in args.feet.split(",")] if args.feet else None
    try:
        info = {
            "file": args.file,
            **metrics(motion, feet=feet, up=args.up, metres_per_unit=args.metres_per_unit, ground=args.ground),
        }
    except BVHError:
        raise
    except KinemaError as exc:
        raise CommandError(f"kinema metrics: {exc}") from None
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_metrics(info)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``ik`` and ``metrics`` to the ``kinema`` command's subparsers."""
    from ..ik import METHODS

    p = sub.add_parser(
        "ik",
        help="inverse kinematics: move joints to targets over a range of frames",
        description="Move joints to world targets (file units) on a range of frames; the other frames are "
        "unchanged. A CSV target has one x,y,z row per frame solved.",
        epilog="examples:\n"
        "  kinema ik walk.bvh -o reach.bvh --target RightHand=10,15,5 --frames 100:200\n"
        "  kinema ik walk.bvh -o lean.bvh --target RightHand=path.csv --fix LeftFoot --method dls --report r.json",
        formatter_class=_Formatter,
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("-o", "--output", required=True, metavar="OUT.bvh")
    p.add_argument(
        "--target",
        action="append",
        required=True,
        metavar="JOINT=X,Y,Z|JOINT=path.csv",
        help="a joint and where it should be (repeatable)",
    )
    p.add_argument("--fix", action="append", metavar="JOINT", help="hold a joint where it is (repeatable; dls)")
    p.add_argument("--hold-orientation", action="store_true", help="held joints also keep their orientation")
    p.add_argument(
        "--frames", default=None, metavar="A:B", help="frames to solve, 0-based, B not included (default all)"
    )
    p.add_argument("--method", choices=METHODS, default="dls", help="solver (default dls)")
    p.add_argument(
        "--chain",
        type=count,
        default=None,
        metavar="N",
        help="move each target's N nearest ancestors (default: its limb, up to where it meets the body)",
    )
    p.add_argument("--iterations", type=count, default=None, metavar="N", help="iteration limit (iterative solvers)")
    p.add_argument("--report", default=None, metavar="r.json", help="write residuals and unreached frames as JSON")
    add_precision_option(p)
    add_read_options(p)
    p.set_defaults(run=cmd_ik)

    p = sub.add_parser(
        "metrics",
        help="foot skating, contacts, ground penetration, peak joint speeds",
        description="Foot-skating figures as papers define them (GMD's skating ratio, Zhang et al. 2018's "
        "height-weighted skate), contacts and drift per foot, ground penetration, per-joint peak speed and "
        "acceleration; units and thresholds are printed with them.",
        epilog="example:\n  kinema metrics walk.bvh --json",
        formatter_class=_Formatter,
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("--json", action="store_true", help="print everything as JSON")
    p.add_argument("--feet", default=None, metavar="A,B", help="the joints the skating measures follow (default: toes)")
    p.add_argument(
        "--ground", type=float, default=0.0, metavar="H", help="ground height along up, file units (default 0)"
    )
    p.add_argument(
        "--metres-per-unit",
        type=positive,
        default=None,
        metavar="M",
        help="length of one file unit in metres (default: guessed from the figure's height)",
    )
    add_up_option(p)
    add_read_options(p)
    p.set_defaults(run=cmd_metrics)
