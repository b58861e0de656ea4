"""Learned character control: a phase-functioned network (Holden, Komura and Saito, SIGGRAPH 2017).

* :mod:`.data`: training data from a matching database's clips (:func:`training_data`,
  :func:`prepare`): the trajectory and previous pose in, the next pose, root motion, phase rate,
  contacts and future trajectory out, per-feature :func:`~.data.normalization`, mirrored clips.
* :mod:`.phase`: the phase from the foot contacts (:func:`contact_phase`) and the phase
  function's Catmull-Rom shares (:func:`catmull_rom`, :func:`blend`).
* :mod:`.network`: the network's :func:`~.network.forward` (NumPy, or JAX in training).
* :mod:`.training`: :func:`train` with Adam on JAX (the ``learn`` extra; JAX is imported when it runs).
* :mod:`.model`: a trained :class:`Model` in one ``.npz`` (:func:`write_model`, :func:`read_model`:
  plain arrays, no pickles).
* :mod:`.runtime`: :class:`PFNNController`, one frame at a time, and :func:`synthesize` from a
  control file, with motion matching's report (NumPy only).
* :mod:`.ppo`: proximal policy optimisation for physics imitation (JAX for the update, NumPy for
  acting; :func:`kinema.learn.ppo.train`), its policy file (:func:`write_policy`,
  :func:`read_policy`: plain arrays, so acting needs no JAX).

Mistakes are :class:`~kinema.errors.LearnError`.
"""

from ..errors import LearnError
from .data import Normalization, TrainingData, normalization, prepare, training_data
from .model import Model, read_model, write_model
from .phase import blend, catmull_rom, contact_phase
from .ppo import Policy, PPOSettings, read_policy, write_policy
from .runtime import PFNNController, synthesize
from .training import TrainSettings, train

__all__ = [
    "LearnError",
    "Model",
    "Normalization",
    "PFNNController",
    "PPOSettings",
    "Policy",
    "TrainSettings",
    "TrainingData",
    "blend",
    "catmull_rom",
    "contact_phase",
    "normalization",
    "prepare",
    "read_model",
    "read_policy",
    "synthesize",
    "train",
    "training_data",
    "write_model",
    "write_policy",
]
