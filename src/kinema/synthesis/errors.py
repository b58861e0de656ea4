"""The synthesis package's error type (defined with the others, in :mod:`kinema.errors`) and its warning."""

from __future__ import annotations

from ..errors import SynthesisError

__all__ = ["SynthesisError", "SynthesisWarning"]


class SynthesisWarning(UserWarning):
    """Something a database left out and why: a clip too short to have a future (one line, naming it)."""
