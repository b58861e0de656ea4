"""The camera frames the figure: every corpus file, every up axis, in renders and in the window.

A figure is found in a picture by its colour (the first motion's orange, against the grey ground
and grid and the blue-grey background): it has to be there, clear of the picture's edges, and
where the camera was fitted to that one pose (a PNG), fill a good part of the picture. The pixels
are the judge, not the camera's arithmetic. Up axes that are wrong for a file make figures lie
down, stand on their heads or travel up into the sky; the camera still has to show them.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import kinema
from kinema import editing
from kinema.errors import BVHError

from .conftest import bvh_files, corpus_file, offscreen_fixture

pytest.importorskip("moderngl")
from kinema.viewer.offscreen import Offscreen  # noqa: E402
from kinema.viewer.scene import Figure  # noqa: E402
from kinema.viewer.state import ViewerState  # noqa: E402

W, H = 160, 120
UPS = ("auto", "+x", "-x", "+y", "-y", "+z", "-z")

pytestmark = pytest.mark.usefixtures("mesa_cache")


offscreen = offscreen_fixture((W, H))


def figure_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of the figure's orange (lit or in shade): red well over blue, green well under red.

    The ground and grid are grey, the background blue-grey, a link to a static root grey,
    ``kinema play``'s trajectories yellow and blue: none of them passes.
    """
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return (r - b > 40) & (r > 1.6 * b) & (g < 0.8 * r)


def assert_framed(image: np.ndarray, what: str, *, fills: float = 0.0) -> None:
    """The figure is in the picture, not cut by its edges, and (``fills``) spans that part of it at least."""
    mask = figure_pixels(image)
    assert mask.sum() >= 12, f"{what}: no figure in the picture ({mask.sum()} pixels of it)"
    ys, xs = np.nonzero(mask)
    h, w = mask.shape
    extent = f"x {xs.min()}..{xs.max()} of {w}, y {ys.min()}..{ys.max()} of {h}"
    assert xs.min() > 0 and ys.min() > 0 and xs.max() < w - 1 and ys.max() < h - 1, (
        f"{what}: the figure is cut by the picture's edge ({extent})"
    )
    span = max((xs.max() - xs.min() + 1) / w, (ys.max() - ys.min() + 1) / h)
    assert span >= fills, f"{what}: the figure spans {span:.0%} of the picture, not the {fills:.0%} a fit gives"


def shown(fig: Figure, mode: str) -> ViewerState:
    state = ViewerState(size=(W, H), mode=mode, out=lambda text: None)
    state.set_figures([fig])
    state.show_overlay = False
    return state


def in_the_window(offscreen: Offscreen, fig: Figure, what: str) -> None:
    """``kinema view``: the start camera, then playing (the camera moving with the figure)."""
    state = shown(fig, "lines")  # the window's default mode
    assert_framed(offscreen.render(state), f"kinema view {what}: the start camera")
    if fig.num_frames > 1:
        state.key("space")
        state.tick(0.6 * fig.motion.duration)
        assert_framed(offscreen.render(state), f"kinema view {what}: playing, frame {state.playback.frame}")


def in_renders(offscreen: Offscreen, fig: Figure, what: str) -> None:
    """``kinema render``'s camera (its default options): a PNG of the rest pose, of one frame, and a clip."""
    state = shown(fig, "capsules")  # the render's default mode
    state.aim(None)
    assert_framed(offscreen.render(state), f"kinema render {what}: the rest pose", fills=0.5)
    if not fig.num_frames:
        return
    middle = fig.num_frames // 2
    state.aim(np.array([float(middle)]))
    assert_framed(offscreen.render(state), f"kinema render {what} --frame {middle}", fills=0.5)
    step = max(fig.motion.fps / 30.0, 1.0)  # a video's frames: at most 30 per second
    positions = np.arange(0.0, fig.num_frames - 1 + 1e-9, step)
    state.aim(positions)
    for pos in positions[[0, -1]]:
        state.playback.position = float(pos)
        state.move_camera()
        assert_framed(offscreen.render(state), f"kinema render {what} to MP4, frame {pos:g}")


def assert_framed_with_every_up_axis(offscreen: Offscreen, motion: kinema.Motion, name: str) -> None:
    for up in UPS:
        fig = Figure(motion, name, up=None if up == "auto" else up)
        in_the_window(offscreen, fig, f"{name} --up {up}")
        in_renders(offscreen, fig, f"{name} --up {up}")


@pytest.mark.parametrize("path", bvh_files(), ids=lambda p: p.name)
def test_every_file_is_framed_with_every_up_axis(offscreen, path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the files' own quirks, reported elsewhere
        if "MALFORMED" in path.name:  # the corpus's one broken file: nothing to show
            with pytest.raises(BVHError):
                kinema.read_bvh(path)
            return
        motion = kinema.read_bvh(path)
    assert_framed_with_every_up_axis(offscreen, motion, path.name)


def test_a_figure_turned_upright_by_its_root_rotation_is_framed(offscreen):
    """Rest pose Y-up, every frame turned Z-up by the root's rotation (as some exporters write): either
    axis, and every other, shows it."""
    walk = kinema.read_bvh(corpus_file("cmu_05_02.bvh"))
    turned = editing.rotate(walk, 90.0, up="x", pivot=np.zeros(3))  # +Y to +Z, about the X axis
    names = turned.skeleton.names
    world = turned.world().positions
    feet_to_head = world[:, names.index("Head")] - world[:, [names.index("LeftFoot"), names.index("RightFoot")]].mean(1)
    assert np.all(feet_to_head[:, 2] > 0.9 * np.linalg.norm(feet_to_head, axis=1))  # the frames stand along +Z
    rest = turned.skeleton.rest_world().positions
    assert rest[names.index("Head"), 1] - rest[names.index("LeftFoot"), 1] > 0  # the rest pose along +Y
    assert_framed_with_every_up_axis(offscreen, turned, "cmu_05_02 turned Z-up")


@pytest.mark.parametrize(
    "name, offset",
    [
        ("video2bvh_cxk.bvh", (2.0e6, -1.0e6, 5.0e5)),  # millimetres: 2 km away, 1 km down
        ("games105_walk60.bvh", (1500.0, 300.0, -800.0)),  # metres: 1.5 km away, 300 m up
    ],
)
def test_a_figure_far_from_the_origin_is_framed(offscreen, name, offset):
    motion = editing.translate(kinema.read_bvh(corpus_file(name)), np.array(offset))
    assert_framed_with_every_up_axis(offscreen, motion, f"{name} moved by {offset}")


# -- the commands: kinema render's files, kinema view's and kinema play's windows ----------------------
def turned_upright(tmp_path) -> str:
    """cmu_05_02 with every frame turned Z-up by its root's rotation, as a file."""
    path = tmp_path / "turned.bvh"
    kinema.write_bvh(
        editing.rotate(kinema.read_bvh(corpus_file("cmu_05_02.bvh")), 90.0, up="x", pivot=np.zeros(3)), path
    )
    return str(path)


def far_away(tmp_path) -> str:
    """video2bvh_cxk (millimetres, Z up) 2 km from the origin, as a file."""
    path = tmp_path / "far.bvh"
    motion = kinema.read_bvh(corpus_file("video2bvh_cxk.bvh"))
    kinema.write_bvh(editing.translate(motion, np.array([2.0e6, -1.0e6, 5.0e5])), path)
    return str(path)


def elephant(tmp_path) -> str:
    """A four-legged animal longer than it is tall, Z up (tests/_bodies.py), as a file."""
    from . import _bodies as bodies

    path = tmp_path / "elephant.bvh"
    kinema.write_bvh(bodies.quadruped("animal", up="z"), path)
    return str(path)


def video_frames(path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    with imageio.get_reader(str(path), format="ffmpeg") as reader:
        return list(reader.iter_data())


@pytest.mark.parametrize("up", ["auto", "+z", "-x"])
def test_kinema_render_frames_the_figure(tmp_path, up):
    from PIL import Image

    from kinema.cli import main

    size = ["--size", f"{W}x{H}", f"--up={up}"]
    files = (("turned", turned_upright(tmp_path)), ("far", far_away(tmp_path)), ("elephant", elephant(tmp_path)))
    for name, path in files:
        png = tmp_path / f"{name}.png"
        assert main(["render", path, "-o", str(png), "--frame", "60", *size]) == 0
        image = np.asarray(Image.open(png).convert("RGB"))
        assert_framed(image, f"kinema render {name} --up {up}", fills=0.5)
        if name == "turned" and up in ("auto", "+z"):  # standing, not lying: much taller than wide
            ys, xs = np.nonzero(figure_pixels(image))
            assert np.ptp(ys) > 1.5 * np.ptp(xs), f"kinema render {name} --up {up}: the figure is not upright"
        mp4 = tmp_path / f"{name}.mp4"
        assert main(["render", path, "-o", str(mp4), "--start", "0", "--end", "119", "--fps", "10", *size]) == 0
        frames = video_frames(mp4)
        assert len(frames) >= 10  # 120 frames at 10 per second of the clip: 10 for a 120 fps file
        for k, image in enumerate(frames):
            assert_framed(image, f"kinema render {name} --up {up} to MP4, picture {k}")


def test_a_render_told_its_target_holds_still_and_still_shows_the_figure(tmp_path):
    """--target: the camera stays there; the distance is the one that shows every frame of the clip."""
    from kinema.cli import main

    mp4 = tmp_path / "walk.mp4"
    walk = str(corpus_file("cmu_05_02.bvh"))
    args = ["render", walk, "-o", str(mp4), "--size", f"{W}x{H}", "--target", "0,1,0", "--fps", "4"]
    assert main(args) == 0
    frames = video_frames(mp4)
    for k, image in enumerate(frames):
        assert_framed(image, f"kinema render --target 0,1,0, frame {k} of {len(frames)}")
    boxes = [np.nonzero(figure_pixels(f))[1].mean() for f in frames]
    assert np.ptp(boxes) > 0.2 * W  # the figure walks across a camera that stays put


@pytest.mark.parametrize("up", UPS)
def test_kinema_play_keeps_the_character_in_view_with_every_up_axis(offscreen, mocap_db, up):
    """The live character, steered away, to the right and back, read with each up axis."""
    from kinema.synthesis import database
    from kinema.viewer.play import PlayState

    from ._synthesis_support import MOCAP_CLIPS, mocap_paths

    clips = [kinema.read_bvh(p) for p in mocap_paths()]
    state = PlayState(database.build_database(clips, list(MOCAP_CLIPS), up=None if up == "auto" else up), size=(W, H))
    state.show_overlay = False
    assert_framed(offscreen.render(state), f"kinema play --up {up}: at the start")
    for key in ("w", "d", "s"):
        state.hold(key, True)
        for tick in range(1, 21):
            state.tick(0.1)
            if tick % 5 == 0:
                assert_framed(offscreen.render(state), f"kinema play --up {up}: {key} held {0.1 * tick:.1f} s")
        state.hold(key, False)
