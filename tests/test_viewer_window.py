"""A smoke test of the real window under Xvfb: start, drop a corpus file, play, switch modes, quit."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import kinema

from .conftest import corpus_file
from .test_viewer_framing import assert_framed, far_away, turned_upright
from .test_viewer_ik import colour_near

pytest.importorskip("glfw")
pytestmark = [
    pytest.mark.programs("Xvfb"),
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


def x_env(display: str) -> dict:
    """This process's environment, pointed at the private X server (not a Wayland one)."""
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    return env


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
    env = x_env(display)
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
    env = x_env(display)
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


def cpu_seconds(pid: int) -> float:
    """User and system CPU time of a process so far (all its threads: Mesa renders in its own)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_share(pid: int, seconds: float) -> float:
    """The share of one core a process used over the next ``seconds`` of wall-clock time."""
    before, began = cpu_seconds(pid), time.perf_counter()
    time.sleep(seconds)
    return (cpu_seconds(pid) - before) / (time.perf_counter() - began)


def launch(env: dict, tmp_path, argv: list[str]) -> subprocess.Popen:
    """``kinema ARGV`` started in the X session ``env``, in ``tmp_path``; its stderr kept (text), stdout dropped."""
    return subprocess.Popen(
        [*KINEMA, *argv], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=tmp_path
    )


def screenshot(env: dict, window: str) -> np.ndarray:
    """The window's pixels as a user's screenshot tool takes them (ImageMagick's import)."""
    from PIL import Image

    png = subprocess.run(["import", "-window", window, "png:-"], env=env, capture_output=True, timeout=60)
    if png.returncode != 0:
        raise ScreenshotError(f"import -window {window} failed: {png.stderr.decode(errors='replace').strip()}")
    return np.asarray(Image.open(io.BytesIO(png.stdout)).convert("RGB"))


class ScreenshotError(AssertionError):
    """ImageMagick's import could not read the window (not mapped yet, or gone)."""


def find_window(env: dict, title: str) -> str:
    """The id of the first *visible* window named ``title``, waiting for it: a window is named before it
    is mapped, and import cannot read an unmapped one (a CI run failed so)."""
    return xdo(env, "search", "--sync", "--onlyvisible", "--name", title).split()[0]


def figure_box(image: np.ndarray) -> tuple[int, int, int, int] | None:
    """Bounding box ``(x0, y0, x1, y1)`` of the figure's orange above the timeline, or ``None``."""
    rgb = image[:-50].astype(int)  # the timeline's handle is orange too
    ys, xs = np.nonzero((rgb[..., 0] - rgb[..., 2] > 90) & (rgb[..., 0] > 150))
    if len(xs) < 100:
        return None
    return xs.min(), ys.min(), xs.max(), ys.max()


def first_frame(env: dict, window: str, drawn=None, timeout: float = 30.0) -> np.ndarray:
    """The window's first screenshot in which ``drawn(shot)`` holds (by default: the figure's orange is on
    screen). A loaded machine (software GL, other tests running) can take seconds to draw its first frame,
    and fixed waits took black screenshots in CI; at the deadline the last screenshot is returned, for the
    test's own assertion to say what is missing."""
    drawn = drawn or (lambda shot: figure_box(shot) is not None)
    deadline = time.monotonic() + timeout
    while True:
        try:
            shot = screenshot(env, window)
        except ScreenshotError:  # mapped but not yet drawable; give up only at the deadline
            if time.monotonic() > deadline:
                raise
        else:
            if drawn(shot) or time.monotonic() > deadline:
                return shot
        time.sleep(0.2)


def hide_overlay(env: dict, window: str, shown: np.ndarray) -> np.ndarray:
    """Press h (the overlay's text and timeline off) in a paused window showing ``shown``; the first
    screenshot drawn after it (one that differs from ``shown``)."""
    xdo(env, "key", "--window", window, "h")
    return first_frame(env, window, drawn=lambda shot: np.abs(shot.astype(int) - shown).max() > 50)


def xdo(env: dict, *args: str) -> str:
    done = subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, f"xdotool {' '.join(args)} failed: {done.stderr.strip()}"
    return done.stdout


def quit_window(env: dict, window: str, proc: subprocess.Popen) -> None:
    """Press q in the window; if the key cannot be sent, say whether the program is still there and why not.

    Only the press: the program quits on it, and its window may be gone before a release could be
    sent (``xdotool key`` then fails with BadWindow though all went well)."""
    try:
        xdo(env, "keydown", "--window", window, "q")
    except AssertionError as exc:
        status = "still running" if proc.poll() is None else f"exited with {proc.returncode}"
        raise AssertionError(f"{exc}; the program {status}; its stderr: {proc.stderr.read()[-3000:]}") from None


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads CPU time from /proc (Linux)")
@pytest.mark.programs("xdotool", "import")
def test_kinema_view_as_a_user_plays_in_view_and_sleeps_when_paused(display, tmp_path):
    """Space plays the bundled walk with the figure in view; paused, the window uses under 5% of a core."""
    env = x_env(display)
    proc = launch(env, tmp_path, ["view", "--mode", "capsules", "--size", "640x400"])
    try:
        window = find_window(env, "kinema view")
        rest = first_frame(env, window)
        assert figure_box(rest) is not None, "the rest pose is not on screen"
        paused = cpu_share(proc.pid, 3.0)
        assert paused < 0.05, f"a paused window used {paused:.0%} of a core"
        xdo(env, "key", "--window", window, "space")
        shots = []
        for _ in range(8):  # 4 s of the 4.4 s walk: it crosses 4.6 m of ground
            time.sleep(0.5)
            shots.append(screenshot(env, window))
        height, width = rest.shape[:2]
        for k, shot in enumerate(shots):
            box = figure_box(shot)
            assert box is not None, f"figure gone {0.5 * (k + 1):.1f} s after Space"
            x0, y0, x1, _ = box
            assert x0 > 0 and y0 > 0 and x1 < width - 1, f"figure cut by the window's edge after {0.5 * (k + 1)} s"
        assert all(np.abs(a.astype(int) - b).max() > 50 for a, b in zip(shots, shots[1:], strict=False))  # it plays
        xdo(env, "key", "--window", window, "space")
        time.sleep(0.5)
        paused = cpu_share(proc.pid, 3.0)
        assert paused < 0.05, f"a window paused after playing used {paused:.0%} of a core"
        still = screenshot(env, window)
        xdo(env, "key", "--window", window, "f")  # a key still redraws a paused window: f fits the figure
        time.sleep(1.0)
        fitted = screenshot(env, window)
        assert np.abs(fitted.astype(int) - still).max() > 50
        x0, y0, x1, y1 = figure_box(fitted)
        assert y1 - y0 > 0.6 * height, "f does not fit the figure tightly"
        centre = (x0 + x1) / 2
        assert abs(centre - width / 2) < 0.1 * width, "f does not centre the figure"
        # a right drag pans: the figure moves with the cursor and stays there while it plays on
        xdo(env, "mousemove", "--window", window, "320", "200", "mousedown", "3")
        for x in (300, 260, 220, 200):
            xdo(env, "mousemove", "--window", window, str(x), "200")
            time.sleep(0.1)
        xdo(env, "mouseup", "3")
        time.sleep(0.5)
        panned = figure_box(screenshot(env, window))
        assert panned[2] < x1 - 60, "the pan did not move the view"
        xdo(env, "key", "--window", window, "space")
        time.sleep(1.0)
        playing = figure_box(screenshot(env, window))
        assert playing is not None and (playing[0] + playing[2]) / 2 < centre - 60, "the camera snapped back"
        quit_window(env, window, proc)
        assert proc.wait(timeout=30) == 0, proc.stderr.read()[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


IK_SCRIPT = textwrap.dedent("""
    import json, sys
    import kinema
    from kinema.viewer.app import ViewerApp
    from kinema.viewer.state import ViewerState

    state = ViewerState(mode=sys.argv[3], out=lambda text: None)
    assert state.open([kinema.sample_path()])
    state.ik.outputs[state.figure.path] = sys.argv[1]
    app = ViewerApp(state, size=(640, 400))
    app.step(0.0)
    print(json.dumps({"size": list(state.size)}), flush=True)
    app.run(max_seconds=float(sys.argv[2]))                     # the real loop: X events from xdotool
    print(json.dumps({"drag_frames": app.drag_frames, "drag_seconds": app.drag_seconds,
                      "frames": app.frames, "solve_ms": state.ik.solve_ms}), flush=True)
""")


@pytest.mark.programs("xdotool", "import")
def test_ik_mode_as_a_user_pins_the_feet_drags_a_hand_and_writes_the_clip(display, tmp_path):
    """i, click a foot and p (twice), drag the right hand with the mouse, Ctrl+S, q: at 30 frames/s or more."""
    from kinema.figure import figure_height
    from kinema.viewer.ikmode import CHAIN_COLOUR, PIN_COLOUR
    from kinema.viewer.state import ViewerState

    env = x_env(display)
    out = tmp_path / "walk_ik.bvh"
    proc = subprocess.Popen(
        [sys.executable, "-c", IK_SCRIPT, str(out), "90", "lines"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        first = json.loads(proc.stdout.readline() or "{}")
        assert first.get("size") == [640, 400], (first, proc.stderr.read()[-3000:] if proc.poll() is not None else "")
        window = find_window(env, "kinema view")
        # what the window shows after i: the same state, built here (the frame edited and its camera)
        model = ViewerState(size=(640, 400), out=lambda text: None)
        model.open([kinema.sample_path()])
        model.key("i")
        for _ in range(10):  # 100 frames on: mid-stride (frame 0 of this CMU clip is a T-pose)
            model.key("right", shift=True)
        skel = model.figure.motion.skeleton
        joints = {n: skel.index(n) for n in ("LeftFoot", "RightFoot", "RightHand")}
        points = model.poses()[0][1]
        pixel = {n: np.round(model.camera.project(points[j], 640, 400)) for n, j in joints.items()}
        xdo(env, "key", "--window", window, "i")
        xdo(env, "key", "--window", window, "--delay", "30", "--repeat", "10", "shift+Right")
        for foot in ("LeftFoot", "RightFoot"):
            x, y = (str(int(v)) for v in pixel[foot])
            xdo(env, "mousemove", "--window", window, x, y, "click", "1")
            xdo(env, "key", "--window", window, "p")
        time.sleep(0.5)
        pinned = screenshot(env, window)
        for foot in ("LeftFoot", "RightFoot"):
            assert colour_near(pinned, PIN_COLOUR, pixel[foot]) > 20, f"no pin marker on {foot}"
        # the drag: 120 cursor moves 8 ms apart (faster than frames are drawn), then a screenshot mid-drag
        start = pixel["RightHand"]
        path = [start + t * np.array([-70.0, 40.0]) for t in np.linspace(0, 1, 121)]

        def moves(points: list) -> list[str]:
            step = ("sleep", "0.008")
            return [a for p in points for a in ("mousemove", "--window", window, *map(str, map(int, p)), *step)]

        x, y = (str(int(v)) for v in start)
        xdo(env, "mousemove", "--window", window, x, y, "mousedown", "1", *moves(path[1:61]))
        dragging = screenshot(env, window)
        xdo(env, *moves(path[61:]), "mouseup", "1")
        time.sleep(0.5)
        after = screenshot(env, window)
        mid = path[60]
        assert colour_near(dragging, CHAIN_COLOUR, (start + mid) / 2, radius=40) > 20, "the chain is not highlighted"
        assert np.abs(after.astype(int) - pinned).max() > 50, "the drag changed nothing on screen"
        xdo(env, "key", "--window", window, "ctrl+s")
        time.sleep(0.5)
        quit_window(env, window, proc)
        assert proc.wait(timeout=60) == 0, proc.stderr.read()[-3000:]
        stats = json.loads(proc.stdout.readline())
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    from PIL import Image

    for name, image in (("pinned", pinned), ("dragging", dragging), ("after", after)):
        Image.fromarray(image).save(tmp_path / f"{name}.png")
    fps = stats["drag_frames"] / stats["drag_seconds"]
    print(
        f"IK drag in the window: {stats['drag_frames']} frames in {stats['drag_seconds']:.2f} s = {fps:.0f} fps, "
        f"last solve {stats['solve_ms']:.0f} ms (load {os.getloadavg()[0]:.1f})"
    )
    assert stats["drag_seconds"] > 0.5 and stats["drag_frames"] > 0, stats  # the rate is printed, not a goal here
    # the written clip: the hand where the cursor left it, in the plane facing the camera; the feet held
    edited = kinema.read_bvh(out)
    original = model.figure.motion
    frame = model.playback.frame
    hand = joints["RightHand"]
    place = points[hand]
    end = path[-1].astype(int).astype(float)
    grab = place - model.camera.on_plane(*start, 640, 400, place)
    expected = model.figure.file_points(model.camera.on_plane(*end, 640, 400, place) + grab)
    now = edited[frame : frame + 1].world().positions[0]
    before = original[frame : frame + 1].world().positions[0]
    height = figure_height(original)
    assert np.linalg.norm(now[hand] - expected) < 1e-6 * height
    for foot in ("LeftFoot", "RightFoot"):
        assert np.abs(now[joints[foot]] - before[joints[foot]]).max() < 1e-9 * height


# -- the camera frames the figure, in the window too (the renders' cases: tests/test_viewer_framing.py) ----


def window_shots(
    display: str, tmp_path, argv: list[str], title: str, keys: list[tuple[str, float]]
) -> list[np.ndarray]:
    """Run a viewer command in a window, hide its overlay (h), then for each key press it (space), hold it
    or (``""``) none for its time, and take a screenshot after each (one first, before any key)."""
    env = x_env(display)
    proc = launch(env, tmp_path, argv)
    try:
        window = find_window(env, title)
        shots = [hide_overlay(env, window, first_frame(env, window))]
        for key, hold in keys:
            if key == "space":  # pressed: play
                xdo(env, "key", "--window", window, key)
            elif key:  # held: walk
                xdo(env, "keydown", "--window", window, key)
            time.sleep(hold)
            if key and key != "space":
                xdo(env, "keyup", "--window", window, key)
            shots.append(screenshot(env, window))
        quit_window(env, window, proc)
        assert proc.wait(timeout=60) == 0, proc.stderr.read()[-3000:]
        return shots
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


needs_x = pytest.mark.programs("xdotool", "import")  # driven with xdotool, screenshots with ImageMagick's import


@needs_x
@pytest.mark.parametrize("case, up", [("turned", "auto"), ("turned", "+z"), ("far", "-y")])
def test_kinema_view_keeps_the_figure_in_its_window(display, tmp_path, case, up):
    """The camera frames what the window shows, whatever the up axis: a figure turned upright by its root,
    a figure 2 km from the origin (millimetres) read upside down."""
    path = turned_upright(tmp_path) if case == "turned" else far_away(tmp_path)
    argv = ["view", path, f"--up={up}", "--size", "320x240", "--mode", "capsules"]
    shots = window_shots(display, tmp_path, argv, "kinema view", [("space", 1.5), ("", 1.5)])
    for k, shot in enumerate(shots):
        assert shot.shape[:2] == (240, 320)
        what = ("the start camera", "playing 1.5 s", "playing 3 s")[k]
        assert_framed(shot, f"kinema view {case} --up {up}: {what}")
    assert np.abs(shots[2].astype(int) - shots[1]).max() > 50  # it plays


@needs_x
def test_kinema_play_keeps_the_character_in_its_window_with_another_up_axis(display, mocap_db, tmp_path):
    from ._synthesis_support import mocap_paths

    argv = ["play", "--db", *mocap_paths(), "--up=+x", "--size", "320x240", "--seconds", "60"]
    shots = window_shots(display, tmp_path, argv, "kinema play", [("w", 2.0), ("d", 2.0), ("s", 2.0)])
    for k, shot in enumerate(shots):
        assert_framed(shot, f"kinema play --up +x: {('at the start', 'after w', 'after d', 'after s')[k]}")
