"""kinema: skeletal character animation in Python.

The core (skeleton, motion, rotations, kinematics, and :mod:`kinema.body`'s body roles and ground
frame) knows nothing about files or
screens; formats live in :mod:`kinema.io`, the command line in :mod:`kinema.cli`.
Operations on motions are packages of their own: :mod:`kinema.editing`, :mod:`kinema.ik`,
:mod:`kinema.retargeting` (:func:`retarget`), fitting joint positions (:func:`fit_positions`, in :mod:`kinema.ik.fit`),
and, imported on first use (``kinema.synthesis`` works without an import line),
:mod:`kinema.synthesis`, :mod:`kinema.learn` (a phase-functioned network; training needs the
``learn`` extra, JAX), :mod:`kinema.physics` (MuJoCo, the ``physics`` extra) and :mod:`kinema.datasets`.
Every error kinema raises for bad input or a caller's mistake is a :class:`KinemaError`
(:mod:`kinema.errors`); anything else is a bug.
"""

import importlib as _importlib
from importlib.resources import files as _files

from . import body, editing, ik, retargeting, rotations
from ._blocks import get_threads, set_threads
from .body import Roles, find_roles
from .errors import (
    BVHError,
    DatasetError,
    EditError,
    FormatError,
    IKError,
    JointError,
    KeyframeError,
    KinemaError,
    LearnError,
    PhysicsError,
    RenderError,
    RetargetError,
    RoleError,
    SynthesisError,
)
from .figure import Units, UpAxis, figure_height, guess_units, guess_up_axis
from .ik.fit import FitResult, fit_positions
from .io import (
    AcclaimSkeleton,
    BVHWarning,
    parse_bvh,
    read_amc,
    read_asf,
    read_bvh,
    read_gltf,
    read_motion,
    write_amc,
    write_bvh,
    write_csv,
    write_gltf,
    write_html,
    write_npz,
)
from .io.keyframe_file import read_keyframes
from .io.positions import JointPositions, read_positions
from .keyframes import Keyframes
from .kinematics import WorldPose, forward_kinematics, transform_points
from .motion import Motion
from .plotting import plot_channels
from .retargeting import retarget
from .skeleton import Skeleton

__version__ = "0.1.0"


def sample_path() -> str:
    """Path of the bundled sample: CMU Graphics Lab motion capture, subject 12, trial 01."""
    return str(_files("kinema") / "data" / "cmu_12_01.bvh")


_LAZY = ("datasets", "learn", "physics", "synthesis")  # heavier packages, imported when first used


def __getattr__(name: str) -> object:
    if name in _LAZY:
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'kinema' has no attribute {name!r}")


__all__ = [
    "AcclaimSkeleton",
    "BVHError",
    "BVHWarning",
    "DatasetError",
    "EditError",
    "FitResult",
    "FormatError",
    "IKError",
    "JointError",
    "JointPositions",
    "KeyframeError",
    "Keyframes",
    "KinemaError",
    "LearnError",
    "Motion",
    "PhysicsError",
    "RenderError",
    "RetargetError",
    "RoleError",
    "Roles",
    "Skeleton",
    "SynthesisError",
    "Units",
    "UpAxis",
    "WorldPose",
    "body",
    "datasets",
    "editing",
    "figure_height",
    "find_roles",
    "fit_positions",
    "forward_kinematics",
    "get_threads",
    "guess_units",
    "guess_up_axis",
    "ik",
    "learn",
    "parse_bvh",
    "physics",
    "plot_channels",
    "read_amc",
    "read_asf",
    "read_keyframes",
    "read_positions",
    "read_bvh",
    "read_gltf",
    "read_motion",
    "retarget",
    "retargeting",
    "rotations",
    "sample_path",
    "set_threads",
    "synthesis",
    "transform_points",
    "write_amc",
    "write_bvh",
    "write_csv",
    "write_gltf",
    "write_html",
    "write_npz",
]
