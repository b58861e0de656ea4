"""Headless rendering through EGL (no display): PNG stills, GIF and MP4 clips.

The same :class:`~.renderer.Renderer` as the window draws into an offscreen
framebuffer; Mesa's software rasterizer (llvmpipe) serves machines without a GPU.
An MP4's frames go to ffmpeg as GL reads them back (bottom row first; ffmpeg turns them
over and into YUV 4:2:0 faster than a software rasterizer or NumPy would).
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

# H.264 through ffmpeg. x264's "ultrafast" preset at a constant quality of CRF 18 is as near the
# source (by SSIM) as "veryfast" at CRF 15 and costs a quarter of its CPU time, for files 2 to 3
# times larger: a render's cores go to the software rasterizer, not to the encoder.
X264 = ["-preset", "ultrafast", "-crf", "18"]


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
        raw = self.render_rows(state, fps, interactive=interactive)
        return np.frombuffer(raw, np.uint8).reshape(self.size[1], self.size[0], 3)[::-1]

    def render_rows(self, state: ViewerState, fps: float | None = None, *, interactive: bool = False) -> bytes:
        """The state drawn, as GL reads it back: RGB rows of pixels, the bottom row first."""
        state.resize(*self.size)
        with self.ctx:  # draw into this context's framebuffer whichever context was current
            self.renderer.draw(state, self.fbo, self.size, fps, interactive=interactive)
            return self.fbo.read(components=3, alignment=1)

    def release(self) -> None:
        with self.ctx:
            self.fbo.release()
        self.ctx.release()


def frame_positions(state: ViewerState, start: int, end: int, fps: float | None) -> np.ndarray:
    """The selected motion's frame positions from ``start`` to ``end`` sampled at ``fps`` (its own rate if ``None``).

    A rate that is the file's divided by a whole number (to the rounding of its Frame Time:
    0.0083333 s is 120 fps) takes every so many frames exactly; others fall between frames.
    """
    clock = state.playback
    step = 1.0 if fps is None else 1.0 / (fps * clock.frame_time)
    if abs(step - round(step)) < 1e-4 * step:
        step = float(round(step))
    return np.arange(start, end + 1e-6 * step, step)


def render_clip(state: ViewerState, offscreen: Offscreen, positions: np.ndarray) -> Iterator[np.ndarray]:
    """Images of the selected motion at each frame position (slerped between frames).

    The camera moves as the window's does (:meth:`~.state.ViewerState.move_camera`): with the
    figure, or with the followed joint, unless it was told to hold still.
    """
    for _ in _clip(state, positions):
        yield offscreen.render(state)


def _clip(state: ViewerState, positions: np.ndarray) -> Iterator[float]:
    """Show each frame position in turn (the camera moving as in the window)."""
    clock = state.playback
    state.animated = True
    clock.smooth = True
    for pos in positions:
        clock.position = float(pos)
        state.move_camera()
        yield clock.position


def write_video(
    path: str,
    state: ViewerState,
    offscreen: Offscreen,
    positions: np.ndarray,
    fps: float,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Render the selected motion at each frame position into ``.gif`` or ``.mp4``; ``progress(1)`` after each.

    MP4 is H.264 through imageio-ffmpeg (:data:`X264`), fed the rows as GL reads them (ffmpeg
    turns them over); a GIF takes the RGB images. The file is written whole or not at all: stopped midway, it leaves
    the old file or none.
    """
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise RenderError(f"{path}: expected a video ending in .gif or .mp4")
    with output_path(path) as tmp:
        if ext == ".gif":
            import imageio.v2 as imageio

            with imageio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0) as writer:
                for image in render_clip(state, offscreen, positions):
                    writer.append_data(image)
                    if progress is not None:
                        progress(1)
            return
        import imageio_ffmpeg

        writer = imageio_ffmpeg.write_frames(
            tmp,
            offscreen.size,
            fps=fps,
            codec="libx264",
            quality=None,
            macro_block_size=1,  # the sizes are even: no scaling
            ffmpeg_log_level="error",
            output_params=["-vf", "vflip", *X264],
        )
        writer.send(None)  # start ffmpeg
        try:
            for _ in _clip(state, positions):
                writer.send(offscreen.render_rows(state))
                if progress is not None:
                    progress(1)
        finally:
            writer.close()


def write_png(path: str, image: np.ndarray) -> None:
    """Write an RGB image as PNG, whole or not at all."""
    from PIL import Image

    with output_path(path) as tmp:
        Image.fromarray(image).save(tmp, optimize=True)
