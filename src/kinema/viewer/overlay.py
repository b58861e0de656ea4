"""The overlay's layout, as plain data: text lines, rectangles and the timeline, in pixels.

Nothing here needs OpenGL: :func:`layout` says what goes where for a
:class:`~.state.ViewerState` (status lines, timeline, help panel, error, joint names;
the timeline's geometry and the keys' table are :mod:`.controls`'), and
:class:`GlyphAtlas` turns text into textured quads. The renderer only uploads the
result and draws it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from .controls import CONTROLS, timeline_rect

if TYPE_CHECKING:
    from .state import ViewerState

Colour = tuple[float, float, float, float]

TEXT = (0.95, 0.95, 0.95, 1.0)
DIM_TEXT = (0.9, 0.9, 0.9, 0.9)
HINT = (0.8, 0.8, 0.8, 0.8)
LABEL = (1.0, 1.0, 0.85, 0.9)
PANEL = (0.0, 0.0, 0.0, 0.45)
TRACK = (0.0, 0.0, 0.0, 0.5)
RANGE = (0.45, 0.45, 0.5, 0.8)
HANDLE = (1.0, 0.8, 0.3, 1.0)
HELP_PANEL = (0.05, 0.05, 0.07, 0.85)
HELP_TITLE = (1.0, 0.8, 0.3, 1.0)
HELP_KEY = (1.0, 0.9, 0.6, 1.0)
HELP_TEXT = (0.92, 0.92, 0.92, 1.0)
ERROR_PANEL = (0.5, 0.05, 0.05, 0.85)
ERROR_TEXT = (1.0, 1.0, 1.0, 1.0)


class Text(NamedTuple):
    """A line of text with its top left corner at ``(x, y)`` pixels."""

    text: str
    x: float
    y: float
    colour: Colour


class Rect(NamedTuple):
    """A filled rectangle from ``(x0, y0)`` to ``(x1, y1)`` pixels (y down)."""

    x0: float
    y0: float
    x1: float
    y1: float
    colour: Colour


class Metrics(Protocol):
    """What layout needs of a font: a line's height and a text's width, in pixels."""

    height: float

    def width(self, text: str) -> float: ...


# -- the whole overlay ---------------------------------------------------------------
def layout(
    state: ViewerState,
    size: tuple[int, int],
    font: Metrics,
    *,
    fps: float | None = None,
    ui_scale: float = 1.0,
    interactive: bool = True,
) -> list[Text | Rect]:
    """Everything the overlay draws for ``state`` in a framebuffer of ``size`` pixels, back to front.

    ``size`` may be larger than the window's own (high-DPI): the timeline keeps its place
    relative to the window, where the mouse finds it. ``interactive`` is the window: it
    adds what only a window has (the ``? help`` hint); renders leave it out.
    """
    width, height = size
    s = width / max(state.size[0], 1)  # framebuffer pixels per window unit
    lh = font.height + 2 * ui_scale
    pad = 8 * ui_scale
    items: list[Text | Rect] = []
    if state.show_labels:
        items += joint_labels(state, size, font, ui_scale)
    if state.show_overlay:
        lines = state.status_lines(fps, interactive=interactive)
        w = max(font.width(t) for t in lines) + 2 * pad
        items.append(Rect(0, 0, w, len(lines) * lh + 2 * pad, PANEL))
        items += [Text(line, pad, pad + k * lh, TEXT) for k, line in enumerate(lines)]
        if state.figures and state.show_timeline:
            items += timeline(state, s, font, lh, interactive)
    if state.show_help and interactive:
        items += help_panel(size, font, lh, pad, state.controls)
    if state.error:
        msg = "error: " + state.error
        w = font.width(msg) + 2 * pad
        y = height - 3 * lh - 40 * s
        items += [Rect(pad, y, pad + w, y + lh + pad, ERROR_PANEL), Text(msg, 2 * pad, y + pad / 2, ERROR_TEXT)]
    return items


def timeline(state: ViewerState, s: float, font: Metrics, lh: float, interactive: bool) -> list[Text | Rect]:
    """The scrubber: track, play range, handle at the shown frame, and the frame and time above it."""
    x0, y0, x1, y1 = (v * s for v in timeline_rect(state.size))
    clock = state.playback
    last = max(clock.num_frames - 1, 1)
    rx0, rx1 = x0 + (x1 - x0) * clock.start / last, x0 + (x1 - x0) * clock.end / last
    hx = x0 + (x1 - x0) * (clock.position / last if state.animated else 0.0)
    items: list[Text | Rect] = [
        Rect(x0, y0, x1, y1, TRACK),
        Rect(rx0, y0 + 3 * s, rx1, y1 - 3 * s, RANGE),
        Rect(hx - 3 * s, y0 - 3 * s, hx + 3 * s, y1 + 3 * s, HANDLE),
    ]
    if interactive and not state.show_help:
        hint = "? help"
        items.append(Text(hint, x1 - font.width(hint), y0 - lh - 2 * s, HINT))
    items.append(Text(state.where(), x0, y0 - lh - 2 * s, DIM_TEXT))
    return items


def help_panel(
    size: tuple[int, int], font: Metrics, lh: float, pad: float, controls: Sequence[tuple[str, str]] | None = None
) -> list[Text | Rect]:
    """Keys and mouse in a panel at the middle: one column, or two when the window is too short for one.

    ``controls`` are ``(keys, what they do)`` pairs (default: the viewer's).
    """
    if controls is None:
        controls = CONTROLS
    width, height = size
    fit = max(int((height - 2 * pad) // lh) - 1, 1)
    columns = 1 if len(controls) <= fit else 2
    per = -(-len(controls) // columns)
    kw = max(font.width(k) for k, _ in controls) + 2 * pad
    col_w = kw + max(font.width(d) for _, d in controls) + 2 * pad
    w, h = columns * col_w + pad, (per + 1) * lh + 2 * pad
    x, y = max((width - w) / 2, 0), max((height - h) / 2, 0)
    items: list[Text | Rect] = [Rect(x, y, x + w, y + h, HELP_PANEL)]
    items.append(Text("Keys and mouse", x + pad, y + pad, HELP_TITLE))
    for k, (key, what) in enumerate(controls):
        xx, yy = x + pad + (k // per) * col_w, y + pad + (k % per + 1) * lh
        items += [Text(key, xx, yy, HELP_KEY), Text(what, xx + kw, yy, HELP_TEXT)]
    return items


def joint_labels(state: ViewerState, size: tuple[int, int], font: Metrics, ui_scale: float) -> list[Text]:
    """Each joint's name beside it, where it projects in front of the camera and inside the view."""
    width, height = size
    items: list[Text] = []
    for fig, pts in state.poses():
        joints = pts[: fig.motion.skeleton.num_joints]
        homo = np.c_[joints, np.ones(len(joints))] @ state.camera.view_projection(width / max(height, 1)).T
        ok = homo[:, 3] > 1e-6
        ndc = homo[:, :2] / np.where(ok, homo[:, 3], 1.0)[:, None]
        px, py = (ndc[:, 0] + 1) * width / 2, (1 - ndc[:, 1]) * height / 2
        for name, x, y, good in zip(fig.motion.skeleton.names, px, py, ok, strict=True):
            if good and -50 < x < width and 0 < y < height:
                items.append(Text(name, x + 5 * ui_scale, y - font.height / 2, LABEL))
    return items


# -- text as quads ----------------------------------------------------------------------
class GlyphAtlas:
    """Printable ASCII drawn with Pillow's bundled font into one greyscale image, and text as quads on it.

    :attr:`image` is what the renderer uploads as a texture; one spare cell is solid
    white (:attr:`white`), so rectangles and text share one shader.
    """

    def __init__(self, size: int = 14) -> None:
        from PIL import Image, ImageDraw, ImageFont

        font = ImageFont.load_default(size=size)
        chars = [chr(c) for c in range(32, 127)]
        ascent, descent = font.getmetrics()
        self.height = ascent + descent
        self.advance = np.array([font.getlength(ch) for ch in chars], np.float32)
        self.cell = int(math.ceil(max(font.getbbox(ch)[2] for ch in chars))) + 2
        cols = 16
        rows = math.ceil((len(chars) + 1) / cols)
        image = Image.new("L", (cols * self.cell, rows * self.height), 0)
        draw = ImageDraw.Draw(image)
        for k, ch in enumerate(chars):
            draw.text(((k % cols) * self.cell, (k // cols) * self.height), ch, font=font, fill=255)
        self.cols = cols
        spare = len(chars)  # an unused cell, filled white: solid rectangles sample it
        sx, sy = (spare % cols) * self.cell, (spare // cols) * self.height
        draw.rectangle([sx, sy, sx + self.cell - 1, sy + self.height - 1], fill=255)
        self.size = image.size  # (width, height) in pixels
        self.white = ((sx + self.cell / 2) / image.size[0], (sy + self.height / 2) / image.size[1])
        self.image = np.asarray(image, np.uint8)

    def width(self, text: str) -> float:
        return float(self.advance[self._codes(text)].sum())

    @staticmethod
    def _codes(text: str) -> np.ndarray:
        codes = np.frombuffer(text.encode("ascii", "replace"), np.uint8).astype(np.int64) - 32
        return np.where((codes < 0) | (codes > 94), 31, codes)  # '?' for anything else

    def text_quads(self, text: str, x: float, y: float, colour: Colour) -> np.ndarray:
        """Two triangles per visible character ``(6n, 8)``: pixel position, atlas uv, RGBA; ``(x, y)``: top left."""
        codes = self._codes(text)
        left = x + np.concatenate([[0.0], np.cumsum(self.advance[codes])[:-1]])
        keep = codes != 0  # spaces draw nothing
        codes, left = codes[keep], left[keep]
        if len(codes) == 0:
            return np.zeros((0, 8), np.float32)
        width = np.minimum(np.ceil(self.advance[codes]) + 2, self.cell)  # the glyph, not the whole cell
        u0 = (codes % self.cols) * self.cell / self.size[0]
        v0 = (codes // self.cols) * self.height / self.size[1]
        dv = self.height / self.size[1]
        corners = np.array([[0, 0], [1, 0], [0, 1], [0, 1], [1, 0], [1, 1]], np.float32)
        out = np.empty((len(codes), 6, 8), np.float32)
        out[:, :, 0] = left[:, None] + corners[:, 0] * width[:, None]
        out[:, :, 1] = y + corners[:, 1] * self.height
        out[:, :, 2] = u0[:, None] + corners[:, 0] * (width / self.size[0])[:, None]
        out[:, :, 3] = v0[:, None] + corners[:, 1] * dv
        out[:, :, 4:] = colour
        return out.reshape(-1, 8)

    def rect_quad(self, rect: Rect) -> np.ndarray:
        """A solid rectangle ``(6, 8)``, sampling the atlas's white cell."""
        x0, y0, x1, y1, colour = rect
        pts = np.array([[x0, y0], [x1, y0], [x0, y1], [x0, y1], [x1, y0], [x1, y1]], np.float32)
        out = np.empty((6, 8), np.float32)
        out[:, :2], out[:, 2:4], out[:, 4:] = pts, self.white, colour
        return out

    def vertices(self, items: Sequence[Text | Rect]) -> np.ndarray:
        """The overlay's triangles ``(V, 8)`` for the UI shader, in drawing order."""
        parts = [self.rect_quad(i) if isinstance(i, Rect) else self.text_quads(*i) for i in items]
        return np.concatenate(parts) if parts else np.zeros((0, 8), np.float32)
