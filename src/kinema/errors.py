"""kinema's exception types: a caller's mistake or bad input, each a :class:`KinemaError`.

Catch :class:`KinemaError` to tell a user's mistake (a malformed file, a joint that does
not exist, an edit that cannot be done) from a bug: anything else kinema raises is a
bug. Each type also derives from the built-in exception it replaces (``ValueError``,
``KeyError``, ``RuntimeError``), so code written against those keeps working.
This module imports nothing from kinema, so every part of it can raise these.
"""

from __future__ import annotations

from collections.abc import Iterable
from difflib import get_close_matches


class KinemaError(Exception):
    """Base of kinema's own errors: the message is one line, fit to show a user as it is."""


class BVHError(KinemaError, ValueError):
    """A BVH file that cannot be read; the message starts with ``FILE:LINE:COL:``."""

    def __init__(self, source: str, line: int, col: int, message: str) -> None:
        super().__init__(f"{source}:{line}:{col}: {message}")
        self.source, self.line, self.col, self.message = source, line, col, message


class FormatError(KinemaError, ValueError):
    """A file of a format other than BVH (glTF, ASF/AMC, joint positions) that cannot be read, or a file name
    whose format kinema does not know; the message starts with ``FILE:`` (``FILE:LINE:`` for text formats)."""


class KeyframeError(KinemaError, ValueError):
    """A key that cannot be set, or a keyframe file that cannot be read."""


class JointError(KinemaError, KeyError):
    """No joint of that name in the skeleton (with the closest name, when one is close)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class RoleError(KinemaError, KeyError):
    """A body role the skeleton has no joint for, or a name that is no role (with the closest one)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class EditError(KinemaError, ValueError):
    """An edit that cannot be done as asked: no frames, skeletons that differ, a bad parameter."""


class IKError(KinemaError, ValueError):
    """An inverse kinematics problem that cannot be posed as asked: a target or chain that does not fit the skeleton."""


class PhysicsError(KinemaError, ValueError):
    """A character that cannot be built or simulated as asked: no MuJoCo, a skeleton it cannot model, a bad value."""


class SynthesisError(KinemaError, ValueError):
    """A database, control file or graph that cannot be built or used as asked (the message is one line)."""


class LearnError(KinemaError, ValueError):
    """A learned controller that cannot be trained or loaded as asked: no JAX, too little data, a damaged
    or foreign model file (the message starts with ``FILE:``)."""


class RetargetError(KinemaError, ValueError):
    """A retargeting that cannot be done as asked: a skeleton with no humanoid body, a map that does not fit."""


class DatasetError(KinemaError, ValueError):
    """A batch over a folder of clips that cannot run as asked: a missing folder, an unknown feature
    or augmentation, a clip that does not match the reference skeleton, an unreachable scheduler."""


class RenderError(KinemaError, RuntimeError):
    """The viewer cannot draw or write as asked: no OpenGL context or window, an unknown output format."""


def suggest(name: str, names: Iterable[str]) -> str:
    """`` (did you mean 'X'?)`` for the closest of ``names`` to a mistyped ``name``, or ``""``."""
    close = get_close_matches(name, list(names), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
