"""Motion editing: every operation takes motions and returns a new :class:`~kinema.Motion`.

* timing: :func:`slice_frames`, :func:`slice_time`, :func:`resample`, :func:`time_warp`, :func:`dtw_align`
* blending: :func:`blend`, :func:`transition`, :func:`concatenate`
* :func:`motion_warp` with :class:`Key` (Witkin and Popovic 1995)
* :func:`mirror`, and root edits :func:`translate`, :func:`rotate`, :func:`scale`, :func:`in_place`
* :func:`sample`: postures at arbitrary times, the primitive under resampling and time warping
"""

from .blending import blend, concatenate, transition
from .mirror import mirror, mirror_pairs
from .root import in_place, rotate, scale, translate
from .sampling import sample
from .timing import Alignment, dtw_align, resample, slice_frames, slice_time, time_warp
from .warping import Key, motion_warp

__all__ = [
    "Alignment",
    "Key",
    "blend",
    "concatenate",
    "dtw_align",
    "in_place",
    "mirror",
    "mirror_pairs",
    "motion_warp",
    "resample",
    "rotate",
    "sample",
    "scale",
    "slice_frames",
    "slice_time",
    "time_warp",
    "transition",
    "translate",
]
