"""The playback clock: wall-clock seconds in, a (fractional) frame position out.

At speed 1 the shown frame advances by one each time the file's Frame Time has
passed in wall-clock time, however often the render loop asks; at other speeds
the position is fractional and the viewer slerps between the two nearest frames.
"""

from __future__ import annotations

import math

SPEEDS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 4.0)


class Playback:
    """Play, pause, step, loop and scrub through ``num_frames`` frames ``frame_time`` seconds apart."""

    def __init__(self, num_frames: int, frame_time: float) -> None:
        self.num_frames = max(int(num_frames), 1)
        self.frame_time = float(frame_time) if frame_time > 0 else 1 / 30
        self.playing = False
        self.loop = True
        self.speed = 1.0
        self.start = 0
        self.end = self.num_frames - 1
        self.position = 0.0  # in frames, within [start, end]
        self.smooth: bool | None = None  # show fractional positions; None: only off the file's rate

    # -- range ---------------------------------------------------------------
    def set_range(self, start: int | None = None, end: int | None = None) -> None:
        """Play frames ``start..end`` (inclusive); ``None`` keeps that end where it is."""
        last = self.num_frames - 1
        self.start = min(max(int(self.start if start is None else start), 0), last)
        self.end = min(max(int(self.end if end is None else end), self.start), last)
        self.position = min(max(self.position, self.start), self.end)

    # -- the clock -------------------------------------------------------------
    @property
    def frame(self) -> int:
        """The frame shown: the last one whose time has come."""
        return int(math.floor(self.position + 1e-9))

    @property
    def fraction(self) -> float:
        """How far past :attr:`frame` the clock is, in ``[0, 1)``."""
        return max(self.position - self.frame, 0.0)

    @property
    def time(self) -> float:
        """Seconds since frame 0 of the shown position."""
        return self.position * self.frame_time

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` of wall-clock time pass (only while playing)."""
        if not self.playing or seconds <= 0:
            return
        self.position += seconds * self.speed / self.frame_time
        span = self.end - self.start + 1
        if self.position >= self.end + 1 or (not self.loop and self.position > self.end):
            if self.loop and span > 0:
                self.position = self.start + (self.position - self.start) % span
            else:
                self.position = float(self.end)
                self.playing = False

    def toggle(self) -> None:
        """Start or pause; starting from the end of a non-looping range goes back to its start."""
        if not self.playing and not self.loop and self.frame >= self.end:
            self.position = float(self.start)
        self.playing = not self.playing

    # -- stepping --------------------------------------------------------------
    def seek(self, frame: float) -> None:
        """Show ``frame`` (clamped to the range)."""
        self.position = float(min(max(frame, self.start), self.end))

    def step(self, frames: int) -> None:
        """Move by whole frames from the shown one (wrapping when looping), and pause."""
        self.playing = False
        target = self.frame + frames
        if self.loop:
            span = self.end - self.start + 1
            target = self.start + (target - self.start) % span
        self.seek(target)

    def home(self) -> None:
        self.seek(self.start)

    def end_frame(self) -> None:
        self.seek(self.end)

    # -- speed -----------------------------------------------------------------
    def faster(self) -> None:
        """Next speed up in :data:`SPEEDS` (4x at most)."""
        self.speed = next((s for s in SPEEDS if s > self.speed + 1e-9), SPEEDS[-1])

    def slower(self) -> None:
        """Next speed down in :data:`SPEEDS` (0.1x at least)."""
        self.speed = next((s for s in reversed(SPEEDS) if s < self.speed - 1e-9), SPEEDS[0])

    @property
    def shown(self) -> float:
        """The position to draw: the whole frame at the file's rate, else the fractional one (slerped)."""
        smooth = abs(self.speed - 1.0) > 1e-9 if self.smooth is None else self.smooth
        return self.position if smooth else float(self.frame)
