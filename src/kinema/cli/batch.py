"""``kinema batch features|convert|stats``: a folder of clips to training data, other formats or statistics.

A thin wrapper over :func:`kinema.datasets.run_batch`. Exit status: 0 when every clip was made;
``10 + N`` when N clips failed (the manifest's ``failed`` rows; N up to 100, so 110 means 100 or
more); 2 for a mistake in the command; 3 when the worker pool stopped (a worker killed:
``--resume`` continues); 1 for a bug.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures.process import BrokenProcessPool

from ..datasets import augment, features
from ..datasets.batch import Progress as BatchProgress
from ..datasets.batch import run_batch
from ..datasets.executors import check_reachable
from ..datasets.folders import md5, read_clip
from ..datasets.jobs import FORMATS, Options
from ..errors import DatasetError
from .options import (
    CommandError,
    add_metres_per_unit_option,
    add_precision_option,
    add_read_options,
    add_retarget_options,
    add_seed_option,
    load,
    positive,
    retarget_map,
    up_axis,
    workers,
)
from .progress import Progress

_Formatter = argparse.RawDescriptionHelpFormatter
FAILED_BASE = 10  # exit status 10 + N: N clips failed
MAX_REPORTED = 100
STOPPED = 3


class _Bar:
    """The batch's progress on the command line's one bar: files done, frames per second, failures."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.bar: Progress | None = None
        self.state: BatchProgress | None = None

    def __call__(self, state: BatchProgress) -> None:
        if self.bar is None:
            self.bar = Progress(state.files, self.label, unit="file")
        rate = state.frames / state.seconds if state.seconds > 0 else 0.0
        self.bar.update(state.done - self.bar.done, note=f"{rate:,.0f} frames/s, {state.failed} failed")
        self.state = state

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _aliases(path: str | None) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """``--joint-map MAP.json``: reference joint name -> the other names it goes by (a string or a list)."""
    if path is None:
        return ()
    try:
        with open(path, encoding="utf-8") as f:
            table = json.load(f)
    except OSError as exc:
        raise CommandError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        where = f":{exc.lineno}:{exc.colno}" if isinstance(exc, json.JSONDecodeError) else ""
        raise CommandError(f"{path}{where}: invalid JSON: {getattr(exc, 'msg', exc)}") from None
    ok = isinstance(table, dict) and all(
        isinstance(v, str) or (isinstance(v, list) and all(isinstance(n, str) for n in v)) for v in table.values()
    )
    if not ok:
        raise CommandError(
            f"{path}: expected a JSON object of reference joint names to other names, "
            '{"Hips": ["hip", "pelvis"], ...}'
        )
    return tuple((str(k), (v,) if isinstance(v, str) else tuple(v)) for k, v in table.items())


def _options(args: argparse.Namespace) -> Options:
    command = args.batch
    kwargs: dict = {"command": command, "file_up": args.file_up, "offsets": args.offsets, "strict": args.strict}
    try:
        if command in ("features", "convert"):
            kwargs["augment"] = augment.parse_recipe(args.augment)
            kwargs.update(fps=args.fps, up=args.up, seed=args.seed, aliases=_aliases(args.joint_map))
            if args.skeleton:
                ref = load(args.skeleton, args)
                kwargs["reference"] = (ref.skeleton.names, tuple(ref.skeleton.parents.tolist()))
                kwargs["reference_md5"] = md5(read_clip(args.skeleton))
                kwargs.update(skeleton=args.skeleton, retarget=args.retarget, target_frame=args.target_frame)
                user = retarget_map(args)
                if user is not None:
                    kwargs["retarget_map"] = json.dumps(user.as_table(), sort_keys=True)
            elif args.joint_map:
                raise CommandError("--joint-map names joints of --skeleton's file: give --skeleton REF.bvh too")
            elif not args.retarget:
                raise CommandError("--no-retarget is about --skeleton's file: give --skeleton REF.bvh too")
            elif args.map is not None or args.target_frame is not None:
                raise CommandError("--map and --target-frame are about retargeting: give --skeleton REF.bvh too")
        if command == "features":
            kwargs.update(features=features.parse_features(args.features), dtype=args.dtype)
            kwargs["metres_per_unit"] = args.metres_per_unit
        if command == "convert":
            kwargs.update(format=args.format, precision=args.precision)
    except DatasetError as exc:
        flag = "--features" if "feature" in str(exc) else "--augment"
        raise CommandError(f"{flag}: {exc}") from None
    return Options(**kwargs)


def cmd_batch(args: argparse.Namespace) -> int:
    options = _options(args)
    if args.scheduler and args.workers != 1:
        raise CommandError("give --workers (a local pool) or --scheduler (a Dask cluster), not both")
    if args.scheduler:
        check_reachable(args.scheduler)
    bar = _Bar(f"kinema batch {args.batch}")
    try:
        report = run_batch(
            args.input,
            args.output,
            options,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            overwrite=args.overwrite,
            pattern=args.glob,
            progress=bar,
        )
    except BrokenProcessPool:
        bar.close()
        done = f"{bar.state.done} of {bar.state.files} files done; " if bar.state else ""
        print(
            f"kinema batch {args.batch}: the worker pool stopped (a worker process died: killed, or out of memory); "
            f"{done}run again with --resume to finish",
            file=sys.stderr,
        )
        return STOPPED
    except OSError as exc:  # the output folder cannot be made or written
        bar.close()
        raise CommandError(f"{exc.filename or args.output}: cannot write: {exc.strerror or exc}") from None
    bar.close()
    done = report.summary()
    failed = done["failed_clips"]
    print(
        f"{done['files']} files: {done['made']} made, {done['skipped']} skipped (done before), "
        f"{done['failed_files']} failed ({failed} of {done['clips']} clips); {done['frames']} frames in "
        f"{done['seconds']:.1f} s {done['executor']}; wrote {_listed(args.output, done['written'])}",
        file=sys.stderr,
    )
    return FAILED_BASE + min(failed, MAX_REPORTED) if failed else 0


def _listed(folder: str, names: list[str]) -> str:
    """The files a batch wrote, with the per-skeleton datasets counted rather than listed."""
    several = [n for n in names if n.startswith("dataset-")]
    shown = [os.path.join(folder, n) for n in names if n not in several]
    if several:
        shown.append(f"{len(several)} datasets, one per skeleton ({os.path.join(folder, 'dataset-*.npz')})")
    return ", ".join(shown)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="IN_DIR", help="folder of clips (read recursively: *.bvh in any case)")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="folder for manifest.csv and outputs")
    p.add_argument(
        "--workers",
        type=workers,
        nargs="?",
        const="auto",
        default=1,
        metavar="N",
        help="run on a local pool of N worker processes (alone, or N=auto: the CPUs this process may use); "
        "default: in this process",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster: the address of a running scheduler, tcp://HOST:PORT (pip install "
        "'kinema[dask]'); its workers read IN_DIR and write OUT_DIR themselves, at the same paths",
    )
    p.add_argument("--resume", action="store_true", help="skip files whose MD5 and options match OUT_DIR's manifest")
    p.add_argument("--overwrite", action="store_true", help="start afresh over a previous batch in OUT_DIR")
    p.add_argument(
        "--glob",
        metavar="PATTERN",
        help="read the files whose name (or, with a /, relative path) matches PATTERN, any case (default *.bvh)",
    )
    p.add_argument(
        "--file-up", type=up_axis, default=None, metavar="AXIS", help="the files' up axis (default: guessed)"
    )
    add_read_options(p, acclaim=False)  # folders of BVH files


def _shaping(p: argparse.ArgumentParser) -> None:
    """Options that change the clips before they are written: rate, up axis, skeleton, augmentation."""
    p.add_argument("--fps", type=positive, default=None, help="resample every clip to this frame rate first")
    p.add_argument("--up", type=up_axis, default=None, metavar="AXIS", help="turn every clip so AXIS points up (y, z)")
    p.add_argument(
        "--skeleton",
        metavar="REF.bvh",
        help="put every clip on REF's skeleton: its joints in REF's order, matched by name, or else retargeted "
        "onto REF (humanoids; the manifest's retargeted_from column names the clip's own skeleton)",
    )
    p.add_argument("--joint-map", metavar="MAP.json", help='other names of REF\'s joints: {"Hips": ["hip"], ...}')
    p.add_argument(
        "--no-retarget",
        dest="retarget",
        action="store_false",
        help="with --skeleton: match joints by name only (a clip whose joints do not match fails)",
    )
    add_retarget_options(p, "REF")
    p.add_argument(
        "--augment",
        metavar="RECIPE",
        help=f"also write augmented copies, e.g. mirror,rotate:4 (of {', '.join(augment.AUGMENTATIONS)})",
    )
    add_seed_option(p, "augmented copies are drawn from")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``kinema batch`` and its subcommands to the main parser's subparsers."""
    batch = sub.add_parser(
        "batch",
        help="a folder of clips to training data (features), another format (convert) or statistics (stats)",
        description="Run over every BVH file below a folder, in this process, on a local pool of worker "
        "processes or on a Dask cluster; one manifest.csv row per clip, a failed file recorded and the "
        "batch goes on.",
        epilog="examples:\n  kinema batch features mocap/ -o data/ --workers 2 --fps 30 --up y\n"
        "  kinema batch convert mocap/ -o csv/ --format csv\n  kinema batch stats mocap/ -o stats/",
        formatter_class=_Formatter,
    )
    ops = batch.add_subparsers(dest="batch", required=True, metavar="COMMAND")

    p = ops.add_parser(
        "features",
        help="feature arrays per clip and a combined dataset.npz",
        description="Feature arrays per clip (clips/<path>.npz) and combined along frames (dataset.npz): "
        "positions (m), rotations_6d (local), root_velocity (ground frame), joint_velocities, contacts.",
        epilog="example:\n  kinema batch features mocap/ -o data/ --features positions,rotations_6d "
        "--augment mirror,rotate:4",
        formatter_class=_Formatter,
    )
    _common(p)
    p.add_argument(
        "--features",
        default="all",
        metavar="LIST",
        help=f"comma-separated, of {', '.join(features.FEATURES)} (default all)",
    )
    p.add_argument(
        "--dtype", choices=features.DTYPES, default="float64", help="of the float features (default float64)"
    )
    add_metres_per_unit_option(p)
    _shaping(p)
    p.set_defaults(run=cmd_batch)

    p = ops.add_parser(
        "convert",
        help="every clip to NPZ, BVH or CSV",
        description="Every clip to clips/<path>.<format>: npz and csv as kinema export writes them, or bvh.",
        epilog="example:\n  kinema batch convert mocap/ -o bvh30/ --format bvh --fps 30",
        formatter_class=_Formatter,
    )
    _common(p)
    p.add_argument("--format", choices=FORMATS, default="npz", help="the output format (default npz)")
    add_precision_option(p)
    _shaping(p)
    p.set_defaults(run=cmd_batch)

    p = ops.add_parser(
        "stats",
        help="the manifest alone, and summary.json",
        description="The manifest alone, and summary.json: totals, skeleton groups, an fps histogram.",
        epilog="example:\n  kinema batch stats mocap/ -o stats/",
        formatter_class=_Formatter,
    )
    _common(p)
    p.set_defaults(run=cmd_batch)
