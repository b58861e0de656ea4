"""``kinema retarget``: a humanoid's motion onto another humanoid skeleton, with its quality report."""

from __future__ import annotations

import argparse

from .options import (
    add_bvh_output_options,
    add_command,
    add_metres_per_unit_option,
    add_read_options,
    add_report_option,
    add_retarget_options,
    add_up_option,
    check_output,
    load,
    metres_per_unit,
    own_hierarchy,
    retarget_map,
    up_axis,
    user_errors,
    whole,
    write_motion,
    write_report,
)


def _stats(s: dict, unit: str, scale: float = 1.0, q: str = "p95") -> str:
    return f"median {s['median'] * scale:.2f}{unit}, {q} {s[q] * scale:.2f}{unit}, max {s['max'] * scale:.2f}{unit}"


def print_report(report: dict) -> None:
    """The quality report as a few lines on the terminal (``--report`` writes all of it as JSON)."""
    for side in ("source", "target"):
        r = report[side]
        drop = "" if r["arm_drop_deg"] is None else f", arms {r['arm_drop_deg']:g} deg below level"
        print(
            f"{side.capitalize()}: up {r['up_axis']}, {r['metres_per_unit']:.4g} m per unit, "
            f"reference {r['reference']}: "
            f"{r['posture']}{' pose' if r['posture'] in ('T', 'A') else ''}{drop}; legs {r['leg_length_m']:.3f} m"
        )
    mapped = [n for n, m in report["mapping"].items() if m["source"] is not None]
    print(
        f"Mapped {len(mapped)} of {len(report['mapping'])} target joints (the rest keep the target's reference "
        f"pose or share their chain's bend); legs' ratio {report['leg_length_ratio']:.3f}"
    )
    limbs = report["limbs_deg"]
    worst = max((k for k in limbs if k != "all"), key=lambda k: limbs[k]["p95"], default=None)
    print(f"Limb directions vs the source: {_stats(limbs['all'], ' deg')}")
    if worst is not None:
        print(f"  least alike: {worst} ({_stats(limbs[worst], ' deg')})")
    if "contact_drift_m" in report:
        kept = "pinned" if report["contacts_kept"] else "not kept (--no-contacts)"
        print(
            f"Feet during the source's contacts ({kept}): "
            f"drift {_stats(report['contact_drift_m']['all'], ' cm', 100, 'p90')}; over the whole contacts, "
            f"heels let go: p90 {report['contact_drift_whole_contacts_m']['all']['p90'] * 100:.2f} cm"
        )
    feet = {k: v for k, v in report["feet_deg"].items() if k != "definition"}
    if feet:
        offsets = ", ".join(f"{k} {v['pitch_offset']:.0f}" for k, v in feet.items())
        print(f"Feet keep their own pitch standing (degrees from the source's bone: {offsets})")
    f = report["feet_height_m"]
    print(f"Feet height vs the source's during contacts: off by {_stats(f['during_contacts'], ' cm', 100)}")
    p = report["penetration_m"]
    print(
        f"Ground penetration: deepest {p['max'] * 100:.2f} cm, {p['frames_below_1cm']} frames below 1 cm "
        f"(source: {p['source_max'] * 100:.2f} cm, {p['source_frames_below_1cm']} frames)"
    )
    r = report["root_path_m"]
    over = "" if r["ratio_over_leg_ratio"] is None else f", {r['ratio_over_leg_ratio']:.3f} of the legs' ratio"
    print(f"Root path over the ground: source {r['source']:.2f} m, result {r['result']:.2f} m{over}")
    for note in report["notes"]:
        print(f"Note: {note}")


def cmd_retarget(args: argparse.Namespace) -> int:
    from ..retargeting import retarget_motion

    check_output(args.output, args.report)
    source = load(args.file, args)
    target = load(args.to, args)
    user = retarget_map(args)
    with user_errors("kinema retarget"):
        done = retarget_motion(
            source,
            target,
            user,
            contacts=args.contacts,
            target_frame=args.target_frame,
            source_frame=args.source_frame,
            keep=args.keep or (),
            up=args.up,
            target_up=args.target_up,
            metres_per_unit=args.metres_per_unit,
            target_metres_per_unit=args.target_metres_per_unit,
        )
        report = done.summary()
    print_report(report)
    lines = own_hierarchy(args.to)  # a BVH TARGET's own HIERARCHY lines, numbers as it writes them
    write_motion(done.motion, args, f", {len(done.motion.skeleton)} joints of {args.to}", hierarchy=lines)
    write_report(args.report, {"source_file": args.file, "target_file": args.to, "output": args.output, **report})
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``retarget`` to the ``kinema`` command's subparsers."""
    p = add_command(
        sub,
        "retarget",
        cmd_retarget,
        "put a humanoid's motion on another humanoid's skeleton",
        "Joints are mapped by body role (kinema roles FILE shows them), bones aligned between the two "
        "reference poses (T or A pose, any bone axes, up axis and units), the root path scaled by the "
        "legs' length, and the source's planted feet kept planted. OUT.bvh has exactly TARGET's "
        "skeleton and SOURCE's frames; the quality report is printed (--report: as JSON).",
        examples=(
            "kinema retarget walk.bvh --to mixamo_character.bvh -o walk_mixamo.bvh",
            "kinema retarget take.bvh --to rig.bvh -o out.bvh --map rig.toml --target-frame 0 --report q.json",
        ),
    )
    p.add_argument("file", metavar="SOURCE.bvh")
    p.add_argument("--to", required=True, metavar="TARGET.bvh", help="the skeleton to retarget to")
    add_bvh_output_options(p)
    add_retarget_options(p)
    p.add_argument(
        "--no-contacts", dest="contacts", action="store_false", help="do not keep the source's planted feet planted"
    )
    p.add_argument(
        "--keep", action="append", choices=("hands",), default=None, help="hands: the wrists keep their world paths"
    )
    p.add_argument(
        "--source-frame",
        type=whole,
        default=None,
        metavar="N",
        help="SOURCE's frame that is its reference pose (default: its rest pose if it stands)",
    )
    add_report_option(p, "the quality report and the joint map")
    add_up_option(p)
    p.add_argument(
        "--target-up", type=up_axis, default=None, metavar="AXIS", help="TARGET's up axis (default: guessed)"
    )
    add_metres_per_unit_option(p)
    p.add_argument(
        "--target-metres-per-unit",
        type=metres_per_unit,
        default=None,
        metavar="M",
        help="TARGET's file unit in metres (default: guessed)",
    )
    add_read_options(p)
