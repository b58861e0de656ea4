"""``kinema fit``: joint positions (a pose estimator's, a capture's) fitted as a skeleton's motion."""

from __future__ import annotations

import argparse

from ..body.ground import Y_UP
from ..ik.fit import DEFAULT_SMOOTH
from .options import (
    CommandError,
    add_bvh_output_options,
    add_command,
    add_fps_option,
    add_read_options,
    add_report_option,
    check_output,
    load,
    own_hierarchy,
    positive,
    reading,
    up_axis,
    user_errors,
    write_motion,
    write_report,
)


def cmd_fit(args: argparse.Namespace) -> int:
    from ..ik.fit import fit
    from ..io.positions import read_positions

    check_output(args.output, args.report)
    if args.up is None:
        raise CommandError("--up auto: the positions' up axis is not guessed; give it (y, z, -z ...)")
    with reading(args.file):
        data = read_positions(args.file)
    template = load(args.skeleton, args) if args.skeleton else None
    fps = args.fps or data.fps or 30.0
    with user_errors("kinema fit"):
        done = fit(
            data.positions,
            data.names,
            data.parents,
            template,
            fps=fps,
            up=args.up,
            smooth=args.smooth,
            template_up=args.skeleton_up,
        )
    report = done.summary()
    e = report["error_m"]
    what = f"{len(done.pairs)} of {len(done.motion.skeleton)} joints"
    what += f" of {args.skeleton}" if args.skeleton else ""
    print(
        f"Fitted {what} to {len(data.names)} positions: {done.metres_per_unit:.6g} m per unit; "
        f"error median {e['median'] * 1000:.2f} mm, p95 {e['p95'] * 1000:.2f} mm, max {e['max'] * 1000:.2f} mm"
        + (f"; smoothed at {done.cutoff:.3g} Hz" if done.cutoff else "")
    )
    for note in report["notes"]:
        print(f"Note: {note}")
    hierarchy = own_hierarchy(args.skeleton) if args.skeleton else None  # the template's own lines, a BVH's
    write_motion(done.motion, args, f", {len(done.motion.skeleton)} joints", hierarchy=hierarchy)
    write_report(args.report, {"positions_file": args.file, "skeleton_file": args.skeleton, **report})
    return 0


def _cutoff(text: str) -> float | str:
    """``--smooth``: a cutoff in Hz, or ``auto``."""
    return "auto" if text.strip().lower() == "auto" else positive(text)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``fit`` to the ``kinema`` command's subparsers."""
    p = add_command(
        sub,
        "fit",
        cmd_fit,
        "fit a skeleton's motion to joint positions (a pose estimator's 3D joints)",
        "POSITIONS.npz holds 'positions' (frames, joints, 3) in metres, 'names', and optionally 'parents' "
        "(-1 for a root) and 'fps'. With --skeleton, OUT.bvh has exactly TEMPLATE's skeleton (a rest pose is "
        "enough; its unit is measured against the positions' bone lengths), its joints paired with the positions' "
        "by body role and name (any subset, such as Human3.6M's 17); without, the skeleton is built from the names "
        "and parents, each bone its median length, in metres with +Y up. Each frame's rotations come from the "
        "directions to the joints below, limbs twisted into their own plane and kept continuous where straight.",
        examples=(
            "kinema fit poses.npz -o poses.bvh",
            "kinema fit h36m.npz --skeleton cmu_rig.bvh -o fitted.bvh --smooth",
            "kinema fit capture.npz -o out.bvh --up z --fps 60 --smooth 4 --report fit.json",
        ),
    )
    p.add_argument("file", metavar="POSITIONS.npz")
    add_bvh_output_options(p)
    p.add_argument(
        "--skeleton", default=None, metavar="TEMPLATE.bvh", help="the skeleton to fit (any motion file kinema reads)"
    )
    add_fps_option(p, "frame rate of the positions (default: the file's 'fps', else 30)")
    p.add_argument(
        "--up", type=up_axis, default=Y_UP, metavar="AXIS", help="the positions' up axis: y (default), z, -z, ..."
    )
    p.add_argument(
        "--smooth",
        type=_cutoff,
        nargs="?",
        const=DEFAULT_SMOOTH,
        default=None,
        metavar="HZ",
        help="low-pass the positions first (zero-phase Butterworth) at HZ, or at the cutoff Winter's residual "
        "analysis finds in the clip (auto, the flag alone)",
    )
    p.add_argument(
        "--skeleton-up",
        type=up_axis,
        default=None,
        metavar="AXIS",
        help="TEMPLATE's up axis: y, z, -z, ... or auto (default: guessed; +Y for a rest pose lying flat)",
    )
    add_report_option(p, "the errors, the unit and the joint pairs")
    add_read_options(p)
