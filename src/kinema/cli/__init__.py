"""The ``kinema`` command line: thin wrappers over the library, at the edge.

One module per command group registers its subcommands (:mod:`.info`: info, export;
:mod:`.view`: view, render; :mod:`.keyframes`: keyframes, plot; :mod:`.edit`: edit ...; :mod:`.ik`: ik, metrics;
:mod:`.retarget`: retarget; :mod:`.fit`: fit;
:mod:`.synthesis`: synth, graph, play; :mod:`.learn`: learn pfnn; :mod:`.physics`: physics;
:mod:`.batch`: batch features, convert, stats);
the options they share are parsed in :mod:`.options`. The library never imports this package.

Exit status: 0 done; 2 a user's mistake or bad input (one line on stderr: the library's
:class:`~kinema.errors.KinemaError`, a :class:`CommandError`, a path that cannot be read
or written); 1 a bug, with its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence

from .. import __version__
from ..errors import KinemaError
from ..io.bvh import BVHWarning
from . import batch, edit, fit, ik, info, keyframes, learn, physics, retarget, synthesis, view
from .options import CommandError

__all__ = ["CommandError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``kinema`` parser with every command; no heavy extra (GL, matplotlib) is imported."""
    parser = argparse.ArgumentParser(prog="kinema", description="Skeletal character animation: BVH tools.")
    parser.add_argument("--version", action="version", version=f"kinema {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    info.register(sub)
    view.register(sub)
    keyframes.register(sub)
    edit.register(sub)
    ik.register(sub)
    retarget.register(sub)
    fit.register(sub)
    synthesis.register(sub)
    learn.register(sub)
    physics.register(sub)
    batch.register(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    prefix = "warning: " if issubclass(category, BVHWarning) else f"{category.__name__}: "
    print(prefix + str(message), file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``kinema`` with ``argv`` (default: the process's arguments) and return the exit status.

    A bug is not caught: Python prints its traceback and exits with status 1.
    """
    args = build_parser().parse_args(argv)
    shown = warnings.showwarning
    warnings.showwarning = _show_warning  # "warning: FILE:LINE:COL: ..." without Python's source line
    try:
        return args.run(args)
    except (KinemaError, CommandError) as exc:  # a user's mistake or bad input; anything else is a bug
        print(exc, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `kinema info | head`: the reader left, nothing is wrong
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        warnings.showwarning = shown  # main() may run inside another program (tests, notebooks)
