"""``kinema ik`` (targets for joints, solved over a range of frames) and ``kinema metrics`` (foot skating and more)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..motion import Motion
from .options import (
    CommandError,
    add_bvh_output_options,
    add_command,
    add_ground_option,
    add_json_option,
    add_metres_per_unit_option,
    add_read_options,
    add_report_option,
    add_up_option,
    check_output,
    count,
    joint_names,
    load,
    read_number_rows,
    user_errors,
    write_motion,
    write_report,
)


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
    points = read_number_rows(path, 3, "x,y,z (three finite numbers)")
    if len(points) != rows:
        raise CommandError(
            f"{path}: {len(points)} rows, but the frames solved are {rows}: give one x,y,z row per frame"
        )
    return points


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

    check_output(args.output, args.report)
    motion = load(args.file, args)
    start, stop = frame_range(args.frames, motion.num_frames)
    with user_errors("kinema ik"):
        targets = [parse_target(t, motion, stop - start) for t in args.target]
        fixed = [name for names in args.fix or [] for name in names]
        for name in fixed:
            motion.skeleton.index(name)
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
    worst = np.nanmax(result.residuals) if np.isfinite(result.residuals).any() else 0.0
    write_motion(
        result.motion,
        args,
        f"; {stop - start} frames solved with {args.method}, largest residual {worst:.3g} file units",
    )
    write_report(args.report, {"file": args.file, "output": args.output, "units": "file units", **result.summary()})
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
    with user_errors("kinema metrics"):
        found = metrics(motion, feet=args.feet, up=args.up, metres_per_unit=args.metres_per_unit, ground=args.ground)
    info = {"file": args.file, **found}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print_metrics(info)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``ik`` and ``metrics`` to the ``kinema`` command's subparsers."""
    from ..ik import METHODS

    p = add_command(
        sub,
        "ik",
        cmd_ik,
        "inverse kinematics: move joints to targets over a range of frames",
        "Move joints to world targets (file units) on a range of frames; the other frames are "
        "unchanged. A CSV target has one x,y,z row per frame solved.",
        examples=(
            "kinema ik walk.bvh -o reach.bvh --target RightHand=10,15,5 --frames 100:200",
            "kinema ik walk.bvh -o lean.bvh --target RightHand=path.csv --fix LeftFoot --method dls --report r.json",
        ),
    )
    p.add_argument("file", metavar="FILE.bvh")
    add_bvh_output_options(p)
    p.add_argument(
        "--target",
        action="append",
        required=True,
        metavar="JOINT=X,Y,Z|JOINT=path.csv",
        help="a joint and where it should be (repeatable)",
    )
    p.add_argument(
        "--fix",
        type=joint_names,
        action="append",
        metavar="JOINT",
        help="hold joints where they are (A,B; repeatable; dls)",
    )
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
    add_report_option(p, "residuals and unreached frames")
    add_read_options(p)

    p = add_command(
        sub,
        "metrics",
        cmd_metrics,
        "foot skating, contacts, ground penetration, peak joint speeds",
        "Foot-skating figures as papers define them (GMD's skating ratio, Zhang et al. 2018's "
        "height-weighted skate), contacts and drift per foot, ground penetration, per-joint peak speed and "
        "acceleration; units and thresholds are printed with them.",
        examples=("kinema metrics walk.bvh --json",),
    )
    p.add_argument("file", metavar="FILE.bvh")
    add_json_option(p, "everything")
    p.add_argument(
        "--feet",
        type=joint_names,
        default=None,
        metavar="A,B",
        help="the joints the skating measures follow (default: toes)",
    )
    add_ground_option(p)
    add_metres_per_unit_option(p)
    add_up_option(p)
    add_read_options(p)
