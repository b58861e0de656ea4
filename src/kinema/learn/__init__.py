"""Learned control: :mod:`.ppo`, proximal policy optimisation (JAX for the update, NumPy for acting).

The policy file (:func:`~.ppo.write_policy`, :func:`~.ppo.read_policy`) is plain arrays, so acting
needs no JAX; :func:`~.ppo.train` imports JAX and optax (the ``learn`` extra) when it runs.
"""

from .ppo import Policy, PPOSettings, read_policy, train, write_policy

__all__ = ["PPOSettings", "Policy", "read_policy", "train", "write_policy"]
