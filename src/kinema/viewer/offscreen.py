"""Headless rendering through EGL (no display): PNG stills, GIF and MP4 clips.

The same :class:`~.renderer.Renderer` as the window draws into an offscreen
framebuffer; Mesa's software rasterizer (llvmpipe) serves machines without a GPU.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import moderngl
import numpy as np

from ..errors import RenderError
from ..io._output import output_path
from .renderer import Renderer
from .state import ViewerState


def create_context() -> moderngl.Context:
    """A standalone OpenGL 3.3 core context: EGL first (no display needed), then the platform default."""
    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            return moderngl.create_standalone_context(require=330, **kwargs)
        except Exception as exc:  # noqa: BLE001 - each backend fails in its own way
            errors.append(f"{kwargs.get('backend', 'default')}: {exc}")
    raise RenderError("no OpenGL 3.3 context (install Mesa's EGL, e.g. libegl1 libgl1-mesa-dri): " + "; ".join(errors))


class Offscreen:
    """An offscreen framebuffer of a fixed size with a renderer bound to it."""

    def __init__(self, size: tuple[int, int] = (1280, 720), ctx: moderngl.Context | None = None) -> None:
        self.ctx = ctx or create_context()
        self.size = (int(size[0]), int(size[1]))
        with self.ctx:  # another context may have been made current since this one was created
            self.fbo = self.ctx.framebuffer(
                color_attachments=[self.ctx.renderbuffer(self.size, 4)],
                depth_attachment=self.ctx.depth_renderbuffer(self.size),
            )
            self.renderer = Renderer(self.ctx)

    def render(self, state: ViewerState, fps: float | None = None, *, interactive: bool = False) -> np.ndarray:
        """The state drawn as an RGB image ``(height, width, 3)`` uint8, top row first.

        The overlay (when ``state.show_overlay``) is a render's: no ``? help`` hint and no
        playing or paused, unless ``interactive`` asks for the window's.
        """
        state.resize(*self.size)
        with self.ctx:  # draw into this context's framebuffer whichever context was current
            self.renderer.draw(state, self.fbo, self.size, fps, interactive=interactive)
            raw = self.fbo.read(components=3, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(self.size[1], self.size[0], 3)[::-1]

    def release(self) -> None:
        with self.ctx:
            self.fbo.release()
        self.ctx.release()


def frame_positions(state: ViewerState, start: int, end: int, fps: float | None) -> np.ndarray:
    """The selected motion's frame positions from ``start`` to ``end`` sampled at ``fps`` (its own rate if ``None``)."""
    clock = state.playback
    if fps is None or abs(fps * clock.frame_time - 1) < 1e-6:
        return np.arange(start, end + 1, dtype=np.float64)
    step = 1.0 / (fps * clock.frame_time)
    return np.arange(start, end + 1e-9, step)


def render_clip(state: ViewerState, offscreen: Offscreen, positions: np.ndarray) -> Iterator[np.ndarray]:
    """Images of the selected motion at each frame position (slerped between frames).

    The camera moves as the window's does (:meth:`~.state.ViewerState.move_camera`): with the
    figure, or with the followed joint, unless it was told to hold still.
    """
    clock = state.playback
    state.animated = True
    clock.smooth = True
    for pos in positions:
        clock.position = float(pos)
        state.move_camera()
        yield offscreen.render(state)


def write_images(
    path: str, images: Iterator[np.ndarray], fps: float, progress: Callable[[int], None] | None = None
) -> None:
    """Write frames to ``.gif`` or ``.mp4`` (H.264 through imageio-ffmpeg); ``progress(1)`` after each.

    The file is written whole or not at all: stopped midway, it leaves the old file or none.
    """
    import imageio.v2 as imageio

    ext = os.path.splitext(path)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise RenderError(f"{path}: expected a video ending in .gif or .mp4")
    with output_path(path) as tmp:
        if ext == ".mp4":
            # x264's "veryfast" preset leaves the cores to the software rasterizer
            writer = imageio.get_writer(
                tmp,
                fps=fps,
                codec="libx264",
                quality=7,
                macro_block_size=8,
                pixelformat="yuv420p",
                ffmpeg_log_level="error",
                ffmpeg_params=["-preset", "veryfast"],
            )
        else:
            writer = imageio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0)
        with writer:
            for image in images:
                writer.append_data(image)
                if progress is not None:
                    progress(1)


def write_png(path: str, image: np.ndarray) -> None:
    """Write an RGB image as PNG, whole or not at all."""
    from PIL import Image

    with output_path(path) as tmp:
        Image.fromarray(image).save(tmp, optimize=True)
