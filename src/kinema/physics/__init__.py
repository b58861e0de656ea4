"""Physics-based characters: BVH skeletons as MuJoCo models, plausibility by inverse dynamics, tracking.

* :mod:`.character`: :func:`build_character`, the bodies, joints, masses (de Leva 1996),
  geometry and gains of a BVH skeleton (no MuJoCo needed); :mod:`.dof`: its hinges and slides;
* :mod:`.export`: MJCF and URDF text, ``qpos`` files (:func:`write_qpos`, :func:`read_qpos`),
  :func:`build_model` (MuJoCo);
* :mod:`.qpos`: motions as MuJoCo coordinates and back;
* :mod:`.dynamics`: :func:`plausibility`, inverse dynamics of a clip (:class:`Plausibility`);
* :mod:`.simulate`: :func:`track`, stable-PD tracking, the root's "hand of god", balance,
  :class:`Push` (:class:`Tracking`);
* :mod:`.controls`: :class:`ControlRecord`, a run as its model, initial state and controls,
  replayed by MuJoCo alone, and the rules of an unassisted run;
* :mod:`.samcon`: :func:`samcon`, sampling-based tracking with joint torques alone (Liu et al.
  2010, 2015; :class:`Samcon`);
* :mod:`.imitation`: :class:`ImitationEnv`, DeepMimic's imitation task as a Gymnasium environment
  (imported on first use; :mod:`.gym` registers it as ``kinema/Imitation-v0``).

MuJoCo (the ``physics`` extra, ``pip install 'kinema[physics]'``) is imported only by the
functions that run it; without it they raise :class:`~kinema.errors.PhysicsError`.
"""

from ..errors import PhysicsError
from .character import Character, Geom, build_character
from .controls import ControlRecord
from .dof import Dof
from .dynamics import Plausibility, plausibility
from .export import QposClip, build_model, mjcf, read_qpos, urdf, write_mjcf, write_qpos, write_urdf
from .qpos import local_from_qpos, motion_from_qpos, qpos_from_motion
from .samcon import Samcon, samcon
from .simulate import Push, Tracking, track


def __getattr__(name: str) -> object:
    if name == "ImitationEnv":  # Gymnasium is imported only when the environment is asked for
        from .imitation import ImitationEnv

        return ImitationEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Character",
    "ControlRecord",
    "Dof",
    "Geom",
    "ImitationEnv",
    "PhysicsError",
    "Plausibility",
    "Push",
    "QposClip",
    "Samcon",
    "Tracking",
    "build_character",
    "build_model",
    "local_from_qpos",
    "mjcf",
    "motion_from_qpos",
    "plausibility",
    "qpos_from_motion",
    "read_qpos",
    "samcon",
    "track",
    "urdf",
    "write_mjcf",
    "write_qpos",
    "write_urdf",
]
