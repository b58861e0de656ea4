"""Data-driven character animation: motion matching and motion graphs over clips of one skeleton.

* :mod:`.database`: a matching database from clips (mirrored copies, one frame rate),
  :func:`build_database`, written to and read from one ``.npz`` (:func:`write_database`,
  :func:`read_database`); :mod:`.features`: the matching features per frame, in the character's
  ground frame; :mod:`.search`: exact nearest neighbours (a KD-tree, equal to brute force).
* :mod:`.controller`: the user's input, a spring-smoothed future trajectory
  (:class:`~.controller.TrajectorySpring`), and :class:`MotionMatcher` (search every few frames,
  inertialized transitions: :mod:`.inertialization`); :func:`synthesize` drives it with a control
  file's keys and returns a :class:`Synthesis`, whose :meth:`~Synthesis.summary` (:mod:`.report`)
  says how well it followed them, against a :class:`~.report.Reference` (a database, or a learned
  model's measures). :class:`Character` is what steers a character frame by frame (the matcher, or
  :class:`kinema.learn.PFNNController`): what ``kinema play`` drives.
* :mod:`.graph`: motion graphs (Kovar, Gleicher and Pighin 2002): transitions, random walks, path
  following; :func:`build_graph`, :func:`write_graph`, :func:`read_graph`.
* :mod:`.metrics`: foot skating, root jumps, speeds, idle jitter.

Playback is sequential by nature (each frame continues the last); building databases and graphs is
whole-array. Mistakes are :class:`SynthesisError`; a clip left out of a database is a :class:`SynthesisWarning`.
"""

from .control import Control, ControlKey, read_control
from .controller import Character, MotionMatcher, Settings, synthesize
from .database import Database, build_database, read_database, write_database
from .errors import SynthesisError, SynthesisWarning
from .graph import MotionGraph, build_graph, read_graph, write_graph
from .report import Reference, Synthesis

__all__ = [
    "Character",
    "Control",
    "ControlKey",
    "Database",
    "MotionGraph",
    "MotionMatcher",
    "Reference",
    "Settings",
    "Synthesis",
    "SynthesisError",
    "SynthesisWarning",
    "build_database",
    "build_graph",
    "read_control",
    "read_database",
    "read_graph",
    "synthesize",
    "write_database",
    "write_graph",
]
