"""What the benchmarks share: the best time of a few runs, a display for a real window, ``kinema play`` in one.

Benchmarks run as scripts (``python benchmarks/bench_x.py``), so this folder is on ``sys.path``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from typing import Any

CLI = [sys.executable, "-c", "import sys; from kinema.cli import main; sys.exit(main())"]


def best(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """The best wall time (s) of ``repeat`` calls of ``fn`` and the last call's result: the run least
    slowed by other work on a shared machine."""
    times, out = [], None
    for _ in range(repeat):
        began = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - began)
    return min(times), out


@contextlib.contextmanager
def private_display() -> Iterator[bool]:
    """``DISPLAY`` set for the block: the one there is, or a private Xvfb started for it (False: neither)."""
    if os.environ.get("DISPLAY"):
        yield True
        return
    if shutil.which("Xvfb") is None:
        yield False
        return
    read, write = os.pipe()
    xvfb = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1920x1080x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as pipe:
        os.environ["DISPLAY"] = ":" + pipe.readline().strip()
    try:
        yield True
    finally:
        del os.environ["DISPLAY"]
        xvfb.terminate()
        xvfb.wait()


def play_window(args: list[str], seconds: float = 8.0, size: str = "1280x720") -> str | None:
    """``kinema play ARGS`` in a real glfw window (under a private Xvfb without a display) for ``seconds``,
    W held down by xdotool from when the window is up: the line it closes with ("played N frames ...,
    drew M (R per second) ..."), or None with no display to open it on."""
    with private_display() as shown:
        if not shown:
            return None
        with tempfile.TemporaryDirectory() as tmp:
            proc = subprocess.Popen(
                [*CLI, "play", *args, "--size", size, "--seconds", str(seconds)],
                stderr=subprocess.PIPE,
                text=True,
                cwd=tmp,
            )
            if shutil.which("xdotool"):
                time.sleep(2.0)
                subprocess.run(["xdotool", "search", "--sync", "--name", "kinema play", "keydown", "w"])
            err = proc.communicate(timeout=120)[1]
    return next((x for x in err.splitlines() if x.startswith("played")), err.strip())
