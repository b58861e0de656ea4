"""A smoke test of the real window under Xvfb: start, drop a corpus file, play, switch modes, quit."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap

import pytest

import kinema

from .conftest import corpus_file

pytest.importorskip("glfw")
pytestmark = [
    pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb is not installed (apt-get install xvfb)"),
    pytest.mark.usefixtures("mesa_cache"),
]


@pytest.fixture(scope="module")
def display():
    """A private X server; its display number is chosen by Xvfb itself (-displayfd)."""
    read, write = os.pipe()
    proc = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    if not number:
        proc.kill()
        pytest.fail("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


KINEMA = [sys.executable, "-c", "import sys; from kinema.cli import main; sys.exit(main())"]

SCRIPT = textwrap.dedent("""
    import sys, glfw, numpy as np
    from kinema.viewer.app import ViewerApp
    from kinema.viewer.state import ViewerState

    state = ViewerState()
    app = ViewerApp(state, size=(480, 320))
    assert app.ctx.version_code >= 330, app.ctx.version_code
    app.on_drop(app.window, [sys.argv[1]])                      # what a drop delivers: absolute paths
    assert state.figure.name == "games105_walk60.bvh", state.figure
    press = lambda key, mods=0: app.on_key(app.window, key, 0, glfw.PRESS, mods)
    ft = state.figure.motion.frame_time
    press(glfw.KEY_SPACE)
    for _ in range(12):
        app.step(ft)                                            # one Frame Time of wall clock per step
    assert state.playback.frame == 12, state.playback.frame
    shots = {}
    for key, mode in ((glfw.KEY_2, "boxes"), (glfw.KEY_3, "capsules"), (glfw.KEY_1, "lines")):
        press(key)
        app.step(0.0)
        assert state.mode == mode
        shots[mode] = app.screenshot()
    assert all(s.std() > 3 for s in shots.values())
    assert (shots["lines"] != shots["capsules"]).sum() > 200
    press(glfw.KEY_SLASH, glfw.MOD_SHIFT)
    app.step(0.0)
    assert state.show_help
    app.on_drop(app.window, [sys.argv[2]])                      # a bad file: a message, not a crash
    app.step(0.0)
    assert state.error and state.figure.name == "games105_walk60.bvh"
    glfw.set_window_size(app.window, 400, 300)
    for _ in range(20):                                         # the X server resizes asynchronously
        app.step(0.0)
        if glfw.get_framebuffer_size(app.window) == (400, 300):
            break
    shot = app.screenshot()
    assert shot.shape == (300, 400, 3) and state.size == (400, 300), (shot.shape, state.size)
    assert shot.std() > 3
    press(glfw.KEY_ESCAPE)
    assert glfw.window_should_close(app.window)
    app.close()
    print("window ok")
""")


def test_window_drop_play_modes_quit(display, corpus, tmp_path):
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            SCRIPT,
            str(corpus_file("games105_walk60.bvh")),
            str(corpus_file("jalderson_kick_MALFORMED.bvh")),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "window ok" in result.stdout
    assert "File: games105_walk60.bvh" in result.stdout and "Joints: 20" in result.stdout


def test_kinema_view_opens_the_bundled_sample(display, tmp_path):
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    result = subprocess.run(
        [*KINEMA, "view", "--seconds", "1", "--mode", "capsules"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    motion = kinema.read_bvh(kinema.sample_path())
    assert "File: cmu_12_01.bvh" in result.stdout
    assert f"Frames: {motion.num_frames}" in result.stdout and "FPS: 120" in result.stdout


def test_kinema_view_without_display_is_one_line_exit_2(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [*KINEMA, "view", "--seconds", "0.1"], env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
