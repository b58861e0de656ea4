"""Importing this module registers ``kinema/Imitation-v0`` in Gymnasium's registry (and does nothing else).

``gymnasium.make("kinema.physics.gym:kinema/Imitation-v0", clip="walk.bvh")`` imports it for you
(Gymnasium's ``module:id`` form). Nothing else in kinema registers anything: importing
:mod:`kinema` or :mod:`kinema.physics` leaves Gymnasium's registry alone.
"""

from .imitation import ENV_ID, register

register()

__all__ = ["ENV_ID"]
