"""Options shared by the ``kinema`` commands: one parser per kind of flag, and the one-line error.

Every command that reads BVH takes ``--offsets``/``--strict`` from here, every command that
writes BVH ``--precision``, every command with an up axis ``--up``; numbers such as ``X,Y,Z``
are parsed by :func:`floats`. Input and output paths go through :func:`load`,
:func:`check_output` and :func:`writing`, so a bad path is one line in every command.
Nothing here imports a heavy extra (GL, matplotlib).
"""

from __future__ import annotations

import argparse
import contextlib
import json
from collections.abc import Iterator

import numpy as np

from ..figure import UpAxis
from ..io._output import check_writable, output_path
from ..io.bvh import read_bvh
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


def check_output(path: str) -> None:
    """Fail now, in one line, if the output ``path`` cannot be written: before the work that makes it."""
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


def positive(text: str) -> float:
    """A number greater than zero (``--metres-per-unit``, thresholds)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def count(text: str) -> int:
    """A whole number of at least 1 (``--chain``, ``--iterations``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return value


def write_report(path: str, report: dict) -> None:
    """``report`` as JSON at ``path``, whole or not at all."""
    with writing(path), output_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
