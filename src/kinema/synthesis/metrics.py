"""How good synthesized motion is: foot skating, root jumps, joint speeds and idle jitter.

Foot skating is :func:`kinema.ik.metrics.skating_ratio` (the foot-skating ratio of
motion-diffusion work, as guided-motion-diffusion's reference code computes it: the share of frame
pairs at 20 frames/s in which a foot joint below 5 cm moves across the ground faster than 0.5 m/s),
measured from a floor: HumanML3D puts each clip's lowest joint at 0; here a database's floor is
the lowest height its contact joints reach, and a synthesized result is measured from its
database's floor. :func:`pooled_skating_ratio` is that ratio over several clips taken together
(a database's). Joint speeds are :func:`kinema.ik.contacts.joint_speeds` in metres per second.

Idle jitter (:func:`idle_jitter`) is the 95th percentile of every joint's speed over the frames in
which the control has stood still for a second or more; the database's slowest frames
(:func:`slowest_frames`) are the 5th percentile over its frames of each frame's 95th-percentile
joint speed: what its stillest standing moves at.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..body.ground import on_ground
from ..figure import UpAxis
from ..ik import metrics as ik_metrics
from ..ik.contacts import joint_speeds
from ..motion import Motion


def pooled_skating_ratio(
    motions: Sequence[Motion], feet: Sequence[str], up: UpAxis, metres_per_unit: float, floor: float
) -> float:
    """The foot-skating ratio (0 to 1) of motions taken together: each motion's
    :func:`kinema.ik.metrics.skating_ratio` weighted by its frame pairs at the ratio's 20 frames/s,
    so clips of any length count as their frames do."""
    ratios, pairs = [], []
    for m in motions:  # a loop over clips
        n = len(ik_metrics.resample_positions(np.zeros((m.num_frames, 1)), m.fps, ik_metrics.REFERENCE_FPS))
        ratios.append(ik_metrics.skating_ratio(m, list(feet), up=up, metres_per_unit=metres_per_unit, ground=floor))
        pairs.append(max(n - 1, 0))
    total = sum(pairs)
    return float(np.dot(ratios, pairs) / total) if total else 0.0


def floor_height(clips: Sequence[np.ndarray], up: UpAxis) -> float:
    """The lowest height along ``up`` that the contact joints ``(F, 2, 3)`` of any clip reach (file units)."""
    return float(min(np.min(np.asarray(c) @ up.vector) for c in clips))


def ground_speeds(points: np.ndarray, fps: float, up: UpAxis, metres_per_unit: float) -> np.ndarray:
    """Speeds across the ground (m/s) of points ``(F, ..., 3)`` in file units, by central differences."""
    return joint_speeds(on_ground(points, up) * metres_per_unit, fps)


def root_jumps(path: np.ndarray, metres_per_unit: float) -> np.ndarray:
    """How far each frame's root position ``(F, 3)`` lands from where its last two frames' step
    would take it (the second difference), in metres ``(F - 2,)``: a jump is a large one."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 3:
        return np.zeros(0)
    return np.linalg.norm(path[2:] - 2 * path[1:-1] + path[:-2], axis=-1) * metres_per_unit


JITTER_PERCENTILE = 95.0  # of the joint speeds while the control stands still
SLOWEST_PERCENTILE = 5.0  # of the database's frames, each by its 95th-percentile joint speed


def idle_jitter(speeds: np.ndarray, standing: np.ndarray) -> float | None:
    """The 95th percentile of the joint speeds ``(F, J)`` (m/s) in the ``standing (F,)`` frames (None if none)."""
    still = np.asarray(speeds)[np.asarray(standing, dtype=bool)]
    return float(np.percentile(still, JITTER_PERCENTILE)) if still.size else None


def slowest_frames(speeds: np.ndarray) -> float:
    """The 5th percentile over frames of each frame's 95th-percentile joint speed, of speeds ``(F, J)`` (m/s)."""
    return float(np.percentile(np.percentile(np.asarray(speeds), JITTER_PERCENTILE, axis=1), SLOWEST_PERCENTILE))
