"""Channel curves of joints over time, the curves an animator looks at (matplotlib, imported on use).

Install the extra with ``pip install "kinema[plot]"``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from .motion import Motion
from .skeleton import POSITION_CHANNELS

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

# Curve-editor colours: X red, Y green, Z blue.
_COLORS = {"X": "#d62728", "Y": "#2ca02c", "Z": "#1f77b4"}


def plot_channels(
    motion: Motion,
    joints: Sequence[str | int],
    *,
    key_times: Mapping[str, Sequence[float]] | None = None,
    title: str | None = None,
    start: float = 0.0,
    figure: Figure | None = None,
) -> Figure:
    """Plot each joint's channel curves against time: rotations (degrees) and positions in separate panels.

    ``key_times`` maps joint names to times to mark with dots on that joint's curves
    (for a baked keyframe animation). Draws on ``figure`` if given, else on a new
    ``matplotlib.figure.Figure`` (no window, no pyplot), and returns it. ``start`` is the
    time of the motion's first frame (for a clip cut from a longer one).
    """
    from matplotlib.figure import Figure

    skel = motion.skeleton
    indices = [skel.index(j) if isinstance(j, str) else int(j) for j in joints]
    panels = []  # (joint, kind, columns, channel names)
    for j in indices:
        first, chans = skel.channel_starts[j], skel.channels[j]
        for kind, is_position in (("rotation", False), ("position", True)):
            picked = [(first + k, c) for k, c in enumerate(chans) if (c in POSITION_CHANNELS) == is_position]
            if picked:
                panels.append((j, kind, [p[0] for p in picked], [p[1] for p in picked]))
    if not panels:
        raise ValueError("the joints have no channels to plot")
    fig = figure if figure is not None else Figure(figsize=(8, 1.2 + 2.2 * len(panels)), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    times = start + motion.times
    for ax, (j, kind, cols, names) in zip(axes, panels, strict=True):
        name = skel.names[j]
        marks = np.asarray((key_times or {}).get(name, ()), dtype=np.float64)
        marks = marks[(marks >= times[0] - 1e-9) & (marks <= times[-1] + 1e-9)]
        for col, channel in zip(cols, names, strict=True):
            curve = motion.values[:, col]
            ax.plot(times, curve, color=_COLORS[channel[0]], lw=1.6, label=channel)
            if len(marks):
                ax.plot(marks, np.interp(marks, times, curve), "o", color=_COLORS[channel[0]], ms=4)
        for t in marks:
            ax.axvline(t, color="0.85", lw=0.8, zorder=0)
        ax.set_ylabel(f"{name}\n{'degrees' if kind == 'rotation' else 'units'}")
        ax.grid(True, color="0.93")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small", frameon=False)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return fig
