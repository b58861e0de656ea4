"""The viewer's controls, as plain data: the keys and mouse table, and the timeline's geometry and hit test.

The help panel (:mod:`.overlay`) and the README list :data:`CONTROLS`; the state's mouse
handling (:mod:`.state`) and the overlay's drawing share the scrubber's place
(:func:`timeline_rect`) and what a click on it means (:func:`on_timeline`,
:func:`timeline_frame`), in window units.
"""

from __future__ import annotations

# (keys, what they do): the help panel and the README's table.
CONTROLS = (
    ("Left drag", "orbit around the target"),
    ("Right drag", "pan (target and eye together)"),
    ("Wheel", "zoom (eye toward / away from target)"),
    ("Drop .bvh", "open, replacing what is shown"),
    ("Ctrl + drop", "add to what is shown (up to 8)"),
    ("Click timeline", "scrub to a frame"),
    ("1 / 2 / 3", "lines / boxes (Phong) / capsules + shadow"),
    ("Space", "play / pause"),
    ("Left / Right", "one frame back / forward"),
    ("Shift + Left/Right", "ten frames back / forward"),
    ("Home / End", "first / last frame of the range"),
    ("[ / ]", "slower / faster (0.1x to 4x)"),
    ("l", "loop on / off"),
    ("b / e / x", "range begins here / ends here / clear"),
    ("v", "perspective / orthographic"),
    ("f", "frame the figures as they are now"),
    ("k", "camera moves with the figure / stays put"),
    ("t", "follow a joint (the root at first)"),
    ("j / Shift + j", "follow the next / previous joint"),
    ("c", "front, side, top views in turn"),
    ("Keypad 1 / 3 / 7", "front / side / top view"),
    ("r", "reset the camera"),
    ("Tab", "select the next motion"),
    ("o", "side by side / overlaid"),
    ("g", "ground on / off"),
    ("n", "joint names"),
    ("h", "hide / show the overlay"),
    ("i", "IK mode on / off (edits the shown frame)"),
    ("IK: Left drag a joint", "pull it; its chain follows (elsewhere: orbit)"),
    ("IK: p / Shift + p", "pin / unpin the clicked joint / unpin all"),
    ("IK: - / =", "chain: up to a pinned joint, or 1, 2, ... parents"),
    ("IK: u or Ctrl + z", "undo the last drag"),
    ("Ctrl + s", "write the IK edits to NAME_ik.bvh (or --ik-output)"),
    ("? or F1", "this help"),
    ("Esc or q", "quit"),
)

# kinema play's (a live character: no playback, no files, no IK)
PLAY_CONTROLS = (
    ("W A S D / arrows", "walk away, left, toward, right (from the camera)"),
    ("Shift", "run"),
    ("Gamepad left stick", "walk and run (how far it is pushed)"),
    ("i", "the feature vectors: the query and the matched frame"),
    ("Left drag", "orbit around the character"),
    ("Wheel", "zoom"),
    ("1 / 2 / 3", "lines / boxes / capsules"),
    ("g", "ground on / off"),
    ("h", "hide / show the overlay"),
    ("? or F1", "this help"),
    ("Esc or q", "quit"),
)

# the timeline, in window units: a margin either side, its bottom this far above the window's
TIMELINE_MARGIN, TIMELINE_BOTTOM, TIMELINE_HEIGHT = 16.0, 14.0, 16.0
TIMELINE_GRAB = (4.0, 6.0)  # a click this close to the timeline (x, y) still grabs it


def timeline_rect(size: tuple[float, float]) -> tuple[float, float, float, float]:
    """The scrubber's ``(x0, y0, x1, y1)`` in a window of ``size`` (y down)."""
    w, h = size
    bottom = h - TIMELINE_BOTTOM
    return TIMELINE_MARGIN, bottom - TIMELINE_HEIGHT, w - TIMELINE_MARGIN, bottom


def on_timeline(size: tuple[float, float], x: float, y: float) -> bool:
    """Whether a click at ``(x, y)`` grabs the timeline (a few units' slack around it)."""
    x0, y0, x1, y1 = timeline_rect(size)
    gx, gy = TIMELINE_GRAB
    return x0 - gx <= x <= x1 + gx and y0 - gy <= y <= y1 + gy


def timeline_frame(size: tuple[float, float], x: float, num_frames: int) -> int:
    """The frame (0-based) under ``x`` on the timeline; beyond its ends, the first or last."""
    x0, _, x1, _ = timeline_rect(size)
    t = min(max((x - x0) / max(x1 - x0, 1.0), 0.0), 1.0)
    return int(round(t * (max(num_frames, 1) - 1)))
