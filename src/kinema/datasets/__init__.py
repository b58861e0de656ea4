"""Datasets: folders of clips to training data, in one process, on a local pool or a Dask cluster.

* :func:`run_batch` (``kinema batch features|convert|stats``): every BVH file below a folder to
  per-clip feature arrays and a combined ``dataset.npz``, to another format, or to statistics;
  a ``manifest.csv`` row per clip; a file that fails is recorded and the batch goes on; resumable.
* :mod:`.features`: positions (m), local rotations in 6D, root velocity in the character's ground
  frame, joint velocities, foot contacts; :func:`compute_features` for one motion.
* :mod:`.prepare`: :func:`harmonize` (a reference skeleton's joint order), :func:`upright`
  (another up axis, exactly), resampling.
* :mod:`.augment`: mirror, rotate, speed, translate, noise, drop frames, reproducible from a seed.
* :class:`Dataset` (:func:`open_dataset`): a combined dataset memory-mapped for training loops.
* :mod:`.executors`: serial, the local process pool (the one place kinema starts processes,
  always with ``spawn``), Dask (imported only when a scheduler is given).
"""

from . import augment
from .batch import Progress, Report, combine, run_batch, summarize
from .executors import DaskExecutor, PoolExecutor, SerialExecutor, make_executor
from .features import FEATURES, compute_features, parse_features, root_velocity
from .folders import find_clips
from .jobs import Job, Options, Result, process
from .loader import Dataset, open_dataset
from .manifest import COLUMNS, read_manifest
from .prepare import harmonize, resample, skeleton_signature, upright

__all__ = [
    "COLUMNS",
    "FEATURES",
    "DaskExecutor",
    "Dataset",
    "Job",
    "Options",
    "PoolExecutor",
    "Progress",
    "Report",
    "Result",
    "SerialExecutor",
    "augment",
    "combine",
    "compute_features",
    "find_clips",
    "harmonize",
    "make_executor",
    "open_dataset",
    "parse_features",
    "process",
    "read_manifest",
    "resample",
    "root_velocity",
    "run_batch",
    "skeleton_signature",
    "summarize",
    "upright",
]
