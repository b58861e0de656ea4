"""One vocabulary for bodies: roles (which joint is the hips, the head, the left foot) and the ground
frame (up, the ground plane, facing, heading, velocities).

Part of kinema's core: it knows nothing of files or screens. Every package that needs "the feet",
"where the character faces" or "how fast a joint moves" asks here (:mod:`.roles`, :mod:`.ground`,
and :mod:`.names` for what joint names say).
"""

from .ground import (
    Y_UP,
    Z_UP,
    UpAxis,
    facing,
    facing_across,
    from_ground_coordinates,
    ground_axes,
    ground_coordinates,
    heading,
    heading_vectors,
    headings,
    on_ground,
    to_heading_frame,
    up_vector,
    velocities,
    wrap_angle,
    yaw_quat,
)
from .roles import ARM, LEG, ROLES, SIDES, TRUNK, Roles, body_joint, find_roles

__all__ = [
    "ARM",
    "LEG",
    "ROLES",
    "SIDES",
    "TRUNK",
    "Y_UP",
    "Z_UP",
    "Roles",
    "UpAxis",
    "body_joint",
    "facing",
    "facing_across",
    "find_roles",
    "from_ground_coordinates",
    "ground_axes",
    "ground_coordinates",
    "heading",
    "heading_vectors",
    "headings",
    "on_ground",
    "to_heading_frame",
    "up_vector",
    "velocities",
    "wrap_angle",
    "yaw_quat",
]
