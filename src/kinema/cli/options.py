"""Options shared by the ``kinema`` commands: one parser per kind of flag, and the one-line error.

Every command that reads BVH takes ``--offsets``/``--strict`` from here, every command that
writes BVH ``-o``/``--precision``, every command with an up axis ``--up``; numbers such as
``X,Y,Z`` are parsed by :func:`floats`, counts by :func:`count` and :func:`whole`, sizes by
:func:`positive`. Input and output paths go through :func:`load`, :func:`check_output` and
:func:`writing` (:func:`write_motion` for a BVH result), so a bad path is one line in every
command; :func:`user_errors` puts the command's name before the library's errors.
Nothing here imports a heavy extra (GL, matplotlib).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Iterator

import numpy as np

from ..errors import BVHError, KinemaError
from ..figure import UpAxis
from ..io._output import check_writable, output_path
from ..io.bvh import read_bvh, write_bvh
from ..motion import Motion


class CommandError(Exception):
    """A user's mistake the command line finds itself: printed as one line, exit status 2.

    Errors from the library are :class:`~kinema.errors.KinemaError` and are shown the same way.
    """


def add_read_options(parser: argparse.ArgumentParser) -> None:
    """``--offsets`` and ``--strict``, for every command that reads BVH."""
    parser.add_argument(
        "--offsets",
        choices=("replace", "add"),
        default="replace",
        help="how position channels combine with OFFSET: replace the component (default; Blender, "
        "Mixamo, LAFAN1, MotionBuilder) or add to it (original Biovision reading)",
    )
    parser.add_argument("--strict", action="store_true", help="treat every warning about the file as an error")


def add_precision_option(parser: argparse.ArgumentParser) -> None:
    """``--precision N``, for every command that writes BVH."""
    parser.add_argument(
        "--precision",
        type=int,
        default=None,
        metavar="N",
        help="decimals for BVH output (default: the shortest text that reads back exactly)",
    )


def add_bvh_output_options(parser: argparse.ArgumentParser) -> None:
    """``-o OUT.bvh`` (required) and ``--precision``, for every command whose result is a BVH file."""
    parser.add_argument("-o", "--output", required=True, metavar="OUT.bvh")
    add_precision_option(parser)


def up_axis(text: str) -> UpAxis | None:
    """``--up``: ``y``, ``+z``, ``-Z``... as an :class:`~kinema.UpAxis`; ``auto`` as ``None`` (guessed)."""
    if text.strip().lower() == "auto":
        return None
    try:
        return UpAxis.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_up_option(parser: argparse.ArgumentParser) -> None:
    """``--up AXIS``, for every command that needs the file's up axis."""
    parser.add_argument(
        "--up",
        type=up_axis,
        default=None,
        metavar="AXIS",
        help="the file's up axis: y, z, -z, ... or auto (default: guessed)",
    )


def role_pair(text: str) -> tuple[str, str | None]:
    """``ROLE=JOINT`` (``ROLE=`` for none): one body role given by the user."""
    role, sep, joint = text.partition("=")
    if not sep or not role.strip():
        raise argparse.ArgumentTypeError(f"expected ROLE=JOINT (ROLE= for none), got {text!r}")
    return role.strip(), joint.strip() or None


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


def load(path: str, args: argparse.Namespace) -> Motion:
    """Read a BVH file with the common ``--offsets``/``--strict`` options."""
    try:
        return read_bvh(path, offsets=args.offsets, strict=args.strict)
    except OSError as exc:
        raise CommandError(f"{path}: cannot read: {exc.strerror or exc}") from None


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


def report_written(path: str, motion: Motion, details: str = "") -> None:
    """``wrote PATH (N frames at F fps...)`` on stderr: the line every command that writes a motion ends with."""
    print(f"wrote {path} ({motion.num_frames} frames at {motion.fps:g} fps{details})", file=sys.stderr)


def write_motion(motion: Motion, args: argparse.Namespace, details: str = "") -> None:
    """``motion`` as BVH at ``args.output`` with ``args.precision``, whole or not at all, and the line saying so."""
    with writing(args.output):
        write_bvh(motion, args.output, precision=args.precision)
    report_written(args.output, motion, details)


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


def positive(text: str) -> float:
    """A number greater than zero (``--metres-per-unit``, thresholds)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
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
    """A whole number of at least 0 (a frame count such as ``--frames``, ``--blend``)."""
    return _whole_number(text, 0)


def write_report(path: str, report: dict) -> None:
    """``report`` as JSON at ``path``, whole or not at all."""
    with writing(path), output_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
