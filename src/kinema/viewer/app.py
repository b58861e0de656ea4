"""The interactive window: glfw events in, :class:`~.state.ViewerState` handlers, :class:`~.renderer.Renderer` out."""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable

import glfw
import moderngl
import numpy as np

from ..errors import RenderError
from .renderer import Renderer
from .state import ViewerState

# glfw key codes -> the names ViewerState.key understands
_KEYS = {
    glfw.KEY_SPACE: "space",
    glfw.KEY_LEFT: "left",
    glfw.KEY_RIGHT: "right",
    glfw.KEY_HOME: "home",
    glfw.KEY_END: "end",
    glfw.KEY_LEFT_BRACKET: "[",
    glfw.KEY_RIGHT_BRACKET: "]",
    glfw.KEY_TAB: "tab",
    glfw.KEY_ESCAPE: "escape",
    glfw.KEY_F1: "f1",
    glfw.KEY_KP_1: "front",
    glfw.KEY_KP_3: "side",
    glfw.KEY_KP_7: "top",
    glfw.KEY_MINUS: "-",
    glfw.KEY_EQUAL: "=",
    glfw.KEY_KP_SUBTRACT: "-",
    glfw.KEY_KP_ADD: "=",
}
_KEYS.update({getattr(glfw, f"KEY_{c}"): c for c in "123"})
_KEYS.update({getattr(glfw, f"KEY_{c.upper()}"): c for c in "vftcrogehnlbxqjkipusz"})
DRAG_GAP = 0.25  # seconds: a longer wait between frames of a drag is the mouse resting, not drawing
_BUTTONS = {glfw.MOUSE_BUTTON_LEFT: "left", glfw.MOUSE_BUTTON_RIGHT: "right", glfw.MOUSE_BUTTON_MIDDLE: "middle"}


def key_name(key: int, mods: int) -> str | None:
    """The handler's name for a glfw key (``?`` is Shift + ``/``)."""
    if key == glfw.KEY_SLASH and mods & glfw.MOD_SHIFT:
        return "?"
    return _KEYS.get(key)


def _guarded(handler: Callable) -> Callable:
    """An input handler whose failure becomes a message in the window instead of ending the viewer."""

    @functools.wraps(handler)
    def run(self: ViewerApp, *args: object) -> None:
        try:
            handler(self, *args)
        except Exception as exc:
            self.state.error = f"{type(exc).__name__}: {exc}"
            print(f"kinema view: {self.state.error}", file=sys.stderr)
            self.dirty = True

    return run


def _redraws(handler: Callable) -> Callable:
    """An input handler after which the window is drawn again."""

    @functools.wraps(handler)
    def run(self: ViewerApp, *args: object) -> None:
        handler(self, *args)
        self.dirty = True

    return run


def _glfw_error() -> str:
    _, description = glfw.get_error()
    return description.decode(errors="replace") if description else "glfw could not initialise"


class ViewerApp:
    """A glfw window with an OpenGL 3.3 core context showing a :class:`ViewerState`."""

    def __init__(self, state: ViewerState, size: tuple[int, int] = (1280, 720), title: str = "kinema view") -> None:
        glfw.ERROR_REPORTING = "ignore"  # failures become one message below, not Python warnings
        if not glfw.init():
            raise RenderError(f"cannot open a window: {_glfw_error()} (no display? kinema render needs none)")
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.SCALE_TO_MONITOR, True)
        self.window = glfw.create_window(size[0], size[1], title, None, None)
        if not self.window:
            error = _glfw_error()
            glfw.terminate()
            raise RenderError(f"cannot open a window with an OpenGL 3.3 core context: {error}")
        glfw.make_context_current(self.window)
        glfw.swap_interval(0)
        self.ctx = moderngl.create_context(require=330)
        self.state = state
        size = tuple(glfw.get_window_size(self.window))
        if size != tuple(state.size):  # not the window the start camera was fitted to (a window manager's choice)
            state.resize(*size)
            state.home_camera()
        fb_w, _ = glfw.get_framebuffer_size(self.window)
        self.renderer = Renderer(self.ctx, ui_scale=fb_w / max(state.size[0], 1))
        self.frames = 0
        self.fps = 0.0
        self._fps_clock = (time.perf_counter(), 0)
        self.dirty = True  # something changed since the last draw
        self._cursor: tuple[float, float] | None = None  # the cursor at the last motion event
        # frames drawn while a joint is dragged in IK mode, and the wall-clock time between them
        # (pauses of the mouse longer than DRAG_GAP seconds are not frame time)
        self.drag_frames = 0
        self.drag_seconds = 0.0
        self._last_drag_draw: float | None = None
        self._this_drag = [0, 0.0]  # the same for the drag going on (the overlay shows its rate)
        w = self.window
        glfw.set_key_callback(w, self.on_key)
        glfw.set_drop_callback(w, self.on_drop)
        glfw.set_mouse_button_callback(w, self.on_mouse_button)
        glfw.set_cursor_pos_callback(w, self.on_cursor)
        glfw.set_cursor_enter_callback(w, self.on_cursor_enter)
        glfw.set_scroll_callback(w, self.on_scroll)
        glfw.set_window_size_callback(w, self.on_resize)
        glfw.set_window_refresh_callback(w, self.on_refresh)
        glfw.set_window_close_callback(w, self.on_close)

    # -- glfw callbacks (also called directly by tests) ---------------------------------
    @_redraws
    @_guarded
    def on_key(self, window: object, key: int, scancode: int, action: int, mods: int) -> None:
        if action not in (glfw.PRESS, glfw.REPEAT):
            return
        name = key_name(key, mods)
        if name is not None:
            self.state.key(name, shift=bool(mods & glfw.MOD_SHIFT), ctrl=bool(mods & glfw.MOD_CONTROL))
        if self.state.quit:
            glfw.set_window_should_close(self.window, True)

    @_redraws
    @_guarded
    def on_drop(self, window: object, paths: list[str]) -> None:
        ctrl = (
            glfw.get_key(self.window, glfw.KEY_LEFT_CONTROL) == glfw.PRESS
            or glfw.get_key(self.window, glfw.KEY_RIGHT_CONTROL) == glfw.PRESS
        )
        self.state.drop(list(paths), ctrl=ctrl)

    @_redraws
    @_guarded
    def on_mouse_button(self, window: object, button: int, action: int, mods: int) -> None:
        if action == glfw.PRESS and button in _BUTTONS:
            # where the cursor was when the button went down: the last motion event before it (the
            # pointer may have moved on by the time the event is handled)
            x, y = self._cursor if self._cursor is not None else glfw.get_cursor_pos(self.window)
            self.state.press(_BUTTONS[button], x, y)
        elif action == glfw.RELEASE:
            self.state.release(_BUTTONS.get(button))

    @_guarded
    def on_cursor(self, window: object, x: float, y: float) -> None:
        self._cursor = (x, y)
        if self.state.dragging:  # a cursor passing over the window changes nothing
            self.state.move(x, y)
            self.dirty = True

    @_redraws
    def on_close(self, window: object) -> None:
        """The window's close button: asks again first when IK edits are not written."""
        if not self.state._may_discard("quit"):
            glfw.set_window_should_close(self.window, False)

    def on_cursor_enter(self, window: object, entered: int) -> None:
        if not entered:
            self._cursor = None  # back in the window, ask where the pointer is until it moves

    def on_refresh(self, window: object) -> None:
        """The window system lost the window's pixels (uncovered, restored): draw again."""
        self.dirty = True

    @_redraws
    @_guarded
    def on_scroll(self, window: object, dx: float, dy: float) -> None:
        self.state.wheel(dy)

    @_redraws
    @_guarded
    def on_resize(self, window: object, width: int, height: int) -> None:
        self.state.resize(width, height)

    # -- the loop --------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """Whether the picture changes by itself (a motion is playing): draw continuously."""
        return self.state.playing

    @property
    def drag_fps(self) -> float | None:
        """Frames drawn per second while joints were dragged in IK mode (``None`` before any drag)."""
        return self.drag_frames / self.drag_seconds if self.drag_seconds > 0 else None

    def draw(self) -> None:
        """Draw one frame into the window's framebuffer (its own size: high-DPI aware) and show it."""
        size = glfw.get_framebuffer_size(self.window)
        self.state.resize(*glfw.get_window_size(self.window))  # also when no resize event came
        if size[0] > 0 and size[1] > 0:
            self.ctx.screen.viewport = (0, 0, *size)  # the window may have been resized
            frames, seconds = self._this_drag
            dragging = frames / seconds if self.state.ik.dragging and seconds > 0 else None
            shown_fps = self.fps if self.busy else dragging
            self.renderer.draw(self.state, self.ctx.screen, size, shown_fps)
        glfw.swap_buffers(self.window)
        self.dirty = False
        self.frames += 1
        start, count = self._fps_clock
        now = time.perf_counter()
        if self.state.ik.dragging:
            if self._last_drag_draw is None:
                self._this_drag = [0, 0.0]
            elif now - self._last_drag_draw < DRAG_GAP:
                self.drag_frames += 1
                self.drag_seconds += now - self._last_drag_draw
                self._this_drag[0] += 1
                self._this_drag[1] += now - self._last_drag_draw
            self._last_drag_draw = now
        else:
            self._last_drag_draw = None
        if now - start >= 0.5:
            self.fps = (self.frames - count) / (now - start)
            self._fps_clock = (now, self.frames)

    def step(self, seconds: float) -> None:
        """Process events, let ``seconds`` of wall-clock time pass on the clock, and draw."""
        glfw.poll_events()
        self.state.tick(seconds)
        self.draw()

    def run(self, max_seconds: float | None = None, idle_wait: float = 0.5) -> None:
        """The render loop, until the window closes (or ``max_seconds`` have passed).

        While a motion plays, frames are drawn back to back and the clock advances by the
        measured wall-clock time. Paused, the loop sleeps in :func:`glfw.wait_events_timeout`
        and draws only after an event changed something: an idle window costs no CPU.
        """
        began = last = time.perf_counter()
        try:
            while not glfw.window_should_close(self.window):
                was_busy = self.busy
                if was_busy or self.dirty:
                    glfw.poll_events()
                else:
                    wait = idle_wait if max_seconds is None else min(idle_wait, max(began + max_seconds - last, 0))
                    glfw.wait_events_timeout(wait)
                    self._fps_clock = (time.perf_counter(), self.frames)  # idle time is not frame time
                now = time.perf_counter()
                # the time spent waiting for an event while paused is not playing time
                self.state.tick(now - last if was_busy else 0.0)
                last = now
                if self.dirty or self.busy or was_busy:  # was_busy: the last frame of a clip that ended
                    self.draw()
                if max_seconds is not None and now - began >= max_seconds:
                    break
        finally:
            self.close()

    def screenshot(self) -> np.ndarray:
        """The window's framebuffer as an RGB image ``(height, width, 3)``, top row first."""
        width, height = glfw.get_framebuffer_size(self.window)
        raw = self.ctx.screen.read(viewport=(0, 0, width, height), components=3, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(height, width, 3)[::-1]

    def close(self) -> None:
        if self.window:
            glfw.destroy_window(self.window)
            self.window = None
        glfw.terminate()
