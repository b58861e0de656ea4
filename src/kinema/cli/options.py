"""Options shared by the ``kinema`` commands: one parser per kind of flag, and the one-line error.

A subcommand is made by :func:`add_command` (a group of them by :func:`add_group`), so every
``--help`` shows its examples alike. Every command that reads BVH takes ``--offsets``/``--strict``
from here, every command that writes BVH ``-o``/``--precision``, and each flag that several
commands take (``--up``, ``--metres-per-unit``, ``--ground``, ``--fps``, ``--report``, ``--json``,
``--role``, ``--size``) has its one adder here. Values are parsed by one function per kind:
:func:`number` (finite), :func:`positive`, :func:`count` and :func:`whole`, :func:`floats` and
:func:`vec3` (``X,Y,Z``), :func:`joint_names` (``A,B``), :func:`size` (``WxH``). Input and output
paths go through :func:`load`, :func:`reading`, :func:`read_number_rows`, :func:`check_output` and
:func:`writing` (:func:`write_motion` for a BVH result, :func:`write_report` for JSON), so a bad
path is one line in every command; :func:`user_errors` puts the command's name before the
library's errors. Nothing here imports a heavy extra (GL, matplotlib).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..errors import BVHError, KinemaError
from ..figure import UpAxis
from ..io._output import check_writable, output_path
from ..io.bvh import write_bvh
from ..io.formats import read_motion
from ..motion import Motion

if TYPE_CHECKING:
    from ..retargeting import RetargetMap

Command = Callable[[argparse.Namespace], int]


class CommandError(Exception):
    """A user's mistake the command line finds itself: printed as one line, exit status 2.

    Errors from the library are :class:`~kinema.errors.KinemaError` and are shown the same way.
    """


# -- subcommands ---------------------------------------------------------------------------------------------------


def add_command(
    sub: argparse._SubParsersAction,
    name: str,
    run: Command | None,
    summary: str,
    description: str | None = None,
    examples: Sequence[str] = (),
) -> argparse.ArgumentParser:
    """The subcommand ``name``: its line in the list of commands, its description (default: the line)
    and examples in ``--help``, and the function that runs it (``None`` for a group: :func:`add_group`)."""
    epilog = None
    if examples:
        epilog = ("examples:" if len(examples) > 1 else "example:") + "".join(f"\n  {e}" for e in examples)
    parser = sub.add_parser(
        name,
        help=summary,
        description=description or summary[0].upper() + summary[1:] + ".",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    if run is not None:
        parser.set_defaults(run=run)
    return parser


def add_group(
    sub: argparse._SubParsersAction,
    name: str,
    summary: str,
    description: str,
    examples: Sequence[str] = (),
    what: str = "COMMAND",
) -> argparse._SubParsersAction:
    """The command ``name`` made of subcommands (``kinema edit OPERATION ...``): where to add them."""
    parser = add_command(sub, name, None, summary, description, examples)
    return parser.add_subparsers(dest=f"{name}_command", required=True, metavar=what)


# -- values --------------------------------------------------------------------------------------------------------


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def number(text: str) -> float:
    """A finite number (an angle, a height, a time)."""
    value = _float(text)
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive(text: str) -> float:
    """A number greater than zero (``--metres-per-unit``, ``--fps``, thresholds)."""
    value = _float(text)
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def non_negative(text: str) -> float:
    """A number of at least zero (a time that may be none: ``--hold``)."""
    value = _float(text)
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a number of at least 0, got {text!r}")
    return value


def _whole_number(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least {least}, got {text!r}")
    return value


def count(text: str) -> int:
    """A whole number of at least 1 (``--chain``, ``--iterations``, ``--step``)."""
    return _whole_number(text, 1)


def whole(text: str) -> int:
    """A whole number of at least 0 (a frame count such as ``--frames``, ``--blend``; ``--precision``)."""
    return _whole_number(text, 0)


def floats(text: str, n: int | None = None) -> np.ndarray:
    """Comma-separated numbers (exactly ``n`` of them when given)."""
    try:
        values = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(values) != n:
        raise argparse.ArgumentTypeError(f"expected {n} comma-separated numbers, got {text!r}")
    return values


def vec3(text: str) -> np.ndarray:
    """``X,Y,Z``: a vector of three numbers."""
    return floats(text, 3)


def joint_names(text: str) -> list[str]:
    """``A,B,...``: joint names (checked against the skeleton by the library, which suggests the closest)."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated joint names, got {text!r}")
    return names


def size(text: str) -> tuple[int, int]:
    """``WxH``: an image's or a window's width and height in pixels."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size must be between 16 and 8192 pixels each way, got {text!r}")
    return w, h


def up_axis(text: str) -> UpAxis | None:
    """``--up``: ``y``, ``+z``, ``-Z``... as an :class:`~kinema.UpAxis`; ``auto`` as ``None`` (guessed)."""
    if text.strip().lower() == "auto":
        return None
    try:
        return UpAxis.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def metres_per_unit(text: str) -> float | None:
    """``--metres-per-unit``: the length of one file unit in metres; ``auto`` as ``None`` (guessed)."""
    return None if text.strip().lower() == "auto" else positive(text)


def role_pair(text: str) -> tuple[str, str | None]:
    """``ROLE=JOINT`` (``ROLE=`` for none): one body role given by the user."""
    role, sep, joint = text.partition("=")
    if not sep or not role.strip():
        raise argparse.ArgumentTypeError(f"expected ROLE=JOINT (ROLE= for none), got {text!r}")
    return role.strip(), joint.strip() or None


# -- flags that several commands take ------------------------------------------------------------------------------


def workers(text: str) -> int | str:
    """``--workers``: a whole number of at least 1, or ``auto`` (the CPUs this process may use)."""
    return "auto" if text.strip().lower() == "auto" else count(text)


def add_seed_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--seed S``: a whole number, the seed ``what`` is drawn from (default 0)."""
    parser.add_argument("--seed", type=whole, default=0, metavar="S", help=f"the seed {what} (default 0)")


def add_read_options(parser: argparse.ArgumentParser, *, acclaim: bool = True) -> None:
    """``--offsets`` and ``--strict``, for every command that reads BVH; ``--asf`` and ``--amc-fps`` for Acclaim
    ``.amc`` inputs (``--amc-fps``, not ``--fps``: several commands' ``--fps`` is the rate they resample to),
    unless ``acclaim=False`` (a command that reads BVH files only: ``kinema batch``)."""
    parser.add_argument(
        "--offsets",
        choices=("replace", "add"),
        default="replace",
        help="how position channels combine with OFFSET: replace the component (default; Blender, "
        "Mixamo, LAFAN1, MotionBuilder) or add to it (original Biovision reading)",
    )
    parser.add_argument("--strict", action="store_true", help="treat every warning about the file as an error")
    if not acclaim:
        return
    parser.add_argument(
        "--asf",
        default=None,
        metavar="SKELETON.asf",
        help="the skeleton of .amc inputs (default: found beside each, 11.asf for 11_01.amc, "
        "or the only .asf in its folder)",
    )
    parser.add_argument(
        "--amc-fps",
        type=positive,
        default=None,
        metavar="FPS",
        help="frame rate of .amc inputs, which do not store one (default: the rate kinema wrote in the "
        "file's first line, else 120, the CMU database's)",
    )


def add_precision_option(parser: argparse.ArgumentParser) -> None:
    """``--precision N``, for every command that writes BVH."""
    parser.add_argument(
        "--precision",
        type=whole,
        default=None,
        metavar="N",
        help="decimals for BVH output (default: the shortest text that reads back exactly)",
    )


def add_bvh_output_options(parser: argparse.ArgumentParser) -> None:
    """``-o OUT.bvh`` (required) and ``--precision``, for every command whose result is a BVH file."""
    parser.add_argument("-o", "--output", required=True, metavar="OUT.bvh")
    add_precision_option(parser)


def add_retarget_options(parser: argparse.ArgumentParser, target: str = "TARGET") -> None:
    """``--map`` and ``--target-frame``: how clips are retargeted, for every command that retargets."""
    parser.add_argument(
        "--map",
        default=None,
        metavar="MAP.toml",
        help='retargeting: roles of either side ([source], [target]: role = "JOINT") and joint pairs ([joints])',
    )
    parser.add_argument(
        "--target-frame",
        type=whole,
        default=None,
        metavar="N",
        help=f"retargeting: {target}'s frame that is its reference pose (default: its first that stands, "
        "else its rest pose)",
    )


def retarget_map(args: argparse.Namespace) -> RetargetMap | None:
    """The ``--map`` file's :class:`~kinema.retargeting.RetargetMap`, or ``None``; a bad file is one line."""
    if args.map is None:
        return None
    from ..retargeting import read_map

    with reading(args.map):
        try:
            return read_map(args.map)
        except KinemaError as exc:  # its message names the file (and the line)
            raise CommandError(str(exc)) from None


def add_report_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--report REPORT.json``: also write ``what`` (the command's figures) as JSON."""
    parser.add_argument("--report", default=None, metavar="REPORT.json", help=f"write {what} as JSON")


def add_json_option(parser: argparse.ArgumentParser, what: str = "the same") -> None:
    """``--json``: print ``what`` as JSON on stdout instead of text."""
    parser.add_argument("--json", action="store_true", help=f"print {what} as JSON")


def add_up_option(parser: argparse.ArgumentParser) -> None:
    """``--up AXIS``, for every command that needs the file's up axis."""
    parser.add_argument(
        "--up",
        type=up_axis,
        default=None,
        metavar="AXIS",
        help="the file's up axis: y, z, -z, ... or auto (default: guessed)",
    )


def add_metres_per_unit_option(parser: argparse.ArgumentParser, *aliases: str) -> None:
    """``--metres-per-unit M``, for every command that measures in metres or shows a figure at a person's size."""
    parser.add_argument(
        "--metres-per-unit",
        *aliases,
        dest="metres_per_unit",
        type=metres_per_unit,
        default=None,
        metavar="M",
        help="length of one file unit in metres, or auto (default: guessed from the figure's height)",
    )


def add_ground_option(parser: argparse.ArgumentParser, default: float | None = 0.0, default_help: str = "0") -> None:
    """``--ground H``: the ground's height along up, in file units."""
    parser.add_argument(
        "--ground",
        type=number,
        default=default,
        metavar="H",
        help=f"ground height along up, file units (default {default_help})",
    )


def add_fps_option(parser: argparse.ArgumentParser, help_text: str, *, required: bool = False) -> None:
    """``--fps FPS``: the frame rate of what the command makes (``help_text`` says what and its default)."""
    parser.add_argument("--fps", type=positive, default=None, required=required, metavar="FPS", help=help_text)


def add_size_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--size WxH``: ``what`` (a window, an image) in pixels, 1280x720 unless given."""
    parser.add_argument("--size", type=size, default=(1280, 720), metavar="WxH", help=f"{what} (default 1280x720)")


def add_window_seconds_option(parser: argparse.ArgumentParser) -> None:
    """``--seconds S`` (hidden): close the window after S seconds, for tests and benchmarks."""
    parser.add_argument("--seconds", type=positive, default=None, help=argparse.SUPPRESS)


def add_roles_option(parser: argparse.ArgumentParser) -> None:
    """``--role ROLE=JOINT`` (repeatable), for every command that finds body roles."""
    parser.add_argument(
        "--role",
        type=role_pair,
        action="append",
        default=[],
        metavar="ROLE=JOINT",
        help="the joint of a body role, where the automatic one is wrong (left_foot=lAnkle; "
        "left_toe= for none); repeat for more",
    )


def given_roles(args: argparse.Namespace) -> dict[str, str | None]:
    """The ``--role`` options as the ``given`` of :func:`kinema.body.find_roles`."""
    return dict(getattr(args, "role", None) or [])


# -- input and output ----------------------------------------------------------------------------------------------


@contextlib.contextmanager
def reading(path: str) -> Iterator[None]:
    """The block reads the input ``path`` (and nothing else): an ``OSError`` is one line, exit 2."""
    try:
        yield
    except OSError as exc:
        raise CommandError(f"{path}: cannot read: {exc.strerror or exc}") from None


def load(path: str, args: argparse.Namespace) -> Motion:
    """Read a motion file (any format :func:`kinema.io.read_motion` knows) with the common read options."""
    with reading(path):
        return read_motion(
            path,
            offsets=args.offsets,
            strict=args.strict,
            asf=getattr(args, "asf", None),
            amc_fps=getattr(args, "amc_fps", None),
        )


def read_number_rows(path: str, columns: int, row: str) -> np.ndarray:
    """A CSV file of ``columns`` finite numbers a line, ``(N, columns)``; blank lines and ``#`` comments
    are skipped, and a first line that is not numbers is a header. ``row`` describes a line in the messages."""
    with reading(path), open(path, encoding="utf-8-sig") as f:
        try:
            lines = f.read().splitlines()
        except UnicodeDecodeError:
            raise CommandError(f"{path}: not a text file") from None
    out: list[list[float]] = []
    for lineno, line in enumerate(lines, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        try:
            values = [float(x) for x in text.split(",")]
        except ValueError:
            if not out and lineno == 1:  # a header
                continue
            values = []
        if len(values) != columns or not np.all(np.isfinite(values)):
            raise CommandError(f"{path}:{lineno}: expected {row}, got {text!r}")
        out.append(values)
    return np.array(out, dtype=np.float64).reshape(-1, columns)


def _cannot_write(path: str, exc: OSError) -> CommandError:
    return CommandError(f"{path}: cannot write: {exc.strerror or exc}")


def check_output(*paths: str | None) -> None:
    """Fail now, in one line, if an output path cannot be written: before the work that makes it (``None``: none)."""
    for path in paths:
        if path is None:
            continue
        try:
            check_writable(path)
        except OSError as exc:
            raise _cannot_write(path, exc) from None


@contextlib.contextmanager
def writing(path: str) -> Iterator[None]:
    """The block writes the output ``path`` (and nothing else): an ``OSError`` is one line, exit 2.

    kinema's writers write a file whole or not at all; wrap another library's writer in
    :func:`kinema.io._output.output_path` too.
    """
    try:
        yield
    except OSError as exc:
        raise _cannot_write(path, exc) from None


def written(path: str, details: str = "") -> None:
    """``wrote PATH`` and ``details`` on stderr: the line that names each file a command writes."""
    print(f"wrote {path}{details}", file=sys.stderr)


def report_written(path: str, motion: Motion, details: str = "") -> None:
    """``wrote PATH (N frames at F fps...)``: the line every command that writes a motion ends with."""
    written(path, f" ({motion.num_frames} frames at {motion.fps:g} fps{details})")


def own_hierarchy(path: str) -> str | None:
    """A BVH file's own HIERARCHY lines (numbers as it writes them), to write a motion on its skeleton with;
    ``None`` for a file of another format (kinema then writes the skeleton's)."""
    if os.path.splitext(path)[1].lower() != ".bvh":
        return None
    from ..io import hierarchy_text

    with reading(path):
        return hierarchy_text(path)


def write_motion(motion: Motion, args: argparse.Namespace, details: str = "", hierarchy: str | None = None) -> None:
    """``motion`` as BVH at ``args.output`` with ``args.precision``, whole or not at all, and the line saying so
    (``hierarchy``: HIERARCHY text to write as it is, see :func:`kinema.io.hierarchy_text`)."""
    with writing(args.output):
        write_bvh(motion, args.output, precision=args.precision, hierarchy=hierarchy)
    report_written(args.output, motion, details)


def write_report(path: str | None, report: dict) -> None:
    """``report`` as JSON at ``path`` (``None``: none), whole or not at all, and ``wrote PATH`` on stderr."""
    if path is None:
        return
    with writing(path), output_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    written(path)


@contextlib.contextmanager
def user_errors(what: str) -> Iterator[None]:
    """The block's user mistakes become one line ``WHAT: message`` (a command's or a file's name), exit status 2.

    The library's errors (:class:`~kinema.errors.KinemaError`) and an option value's
    (``argparse.ArgumentTypeError``, from the parsers here) are a user's; a BVH file that
    cannot be read keeps its own ``FILE:LINE:COL`` message; anything else is a bug and
    shows its traceback.
    """
    try:
        yield
    except BVHError:
        raise
    except (KinemaError, argparse.ArgumentTypeError) as exc:
        raise CommandError(f"{what}: {exc}") from None
