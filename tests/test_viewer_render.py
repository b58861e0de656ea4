"""Offscreen renders through EGL: what is drawn lands where forward kinematics says."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import kinema
from kinema.cli import main
from kinema.figure import figure_height

from .conftest import corpus_file, offscreen_fixture, shipped_files

pytest.importorskip("moderngl")
from kinema.viewer.state import ViewerState  # noqa: E402

W, H = 320, 240
KINEMA = [sys.executable, "-c", "import sys; from kinema.cli import main; sys.exit(main())"]

pytestmark = pytest.mark.usefixtures("mesa_cache")


offscreen = offscreen_fixture((W, H))


def scene(*paths, mode="lines", overlay=False) -> ViewerState:
    state = ViewerState(mode=mode, out=lambda text: None)
    state.open([str(p) for p in paths] or [kinema.sample_path()])
    state.show_overlay = overlay
    return state


def background(offscreen, state) -> np.ndarray:
    """The same render with no figure drawn (grid, ground and overlay as they were)."""
    state.poses = lambda: []
    try:
        return offscreen.render(state).astype(int)
    finally:
        del state.poses


def changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 12


def near_segments(px: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """Mask of pixels within ``radius`` of any 2D segment a-b."""
    yy, xx = np.mgrid[0:H, 0:W]
    p = np.stack([xx, yy], -1).reshape(-1, 1, 2) + 0.5
    d = b - a
    t = np.clip(((p - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-9), 0, 1)
    dist = np.linalg.norm(p - (a + t[..., None] * d), axis=-1).min(axis=1)
    return (dist <= radius).reshape(H, W)


@pytest.mark.parametrize("name", sorted(shipped_files()))  # real files a plain clone has: two conversions
@pytest.mark.parametrize("mode", ["lines", "boxes"])
def test_joints_are_drawn_where_fk_projects_them(offscreen, mode, name):
    state = scene(corpus_file(name), mode=mode)
    state.key("right", shift=True)  # frame 10: a posed, not rest, skeleton
    state.camera.frame(state.poses()[0][1].min(0), state.poses()[0][1].max(0))
    bg = background(offscreen, state)
    image = offscreen.render(state)
    diff = changed(image, bg)
    fig, pts = state.poses()[0]
    expected = fig.motion.world().positions[10] @ fig.matrix.T + fig.offset
    assert np.allclose(pts[: fig.motion.skeleton.num_joints], expected)
    px = state.camera.project(pts, W, H)
    hits = [diff[max(int(y) - 2, 0) : int(y) + 3, max(int(x) - 2, 0) : int(x) + 3].any() for x, y in px]
    assert np.mean(hits) >= 0.95, f"{np.mean(hits):.2f} of joints drawn at their projected position"
    # pixels far from every projected bone are the background
    a, b = fig.segments(px)
    far = ~near_segments(px, a, b, radius=12)
    assert diff.any() and far.sum() > 0.5 * W * H
    assert diff[far].mean() < 0.002


def test_rest_pose_and_frame_differ(offscreen):
    state = scene()
    rest = offscreen.render(state)
    state.key("right", shift=True)
    state.key("right", shift=True)
    assert changed(offscreen.render(state), rest).sum() > 100


def test_modes_differ(offscreen):
    state = scene()
    state.key("right", shift=True)
    images = {}
    for key in "123":
        state.key(key)
        images[state.mode] = offscreen.render(state)
    for a, b in (("lines", "boxes"), ("boxes", "capsules"), ("lines", "capsules")):
        assert changed(images[a], images[b]).sum() > 200, (a, b)


def test_orthographic_differs_from_perspective(offscreen):
    state = scene(mode="boxes")
    persp = offscreen.render(state)
    state.key("v")
    ortho = offscreen.render(state)
    assert changed(persp, ortho).sum() > 200
    state.key("v")
    assert not changed(offscreen.render(state), persp).any()


def figure_extent(offscreen, state) -> tuple[int, int]:
    bg = background(offscreen, state)
    diff = changed(offscreen.render(state), bg)
    ys, xs = np.nonzero(diff)
    return ys.max() - ys.min(), xs.max() - xs.min()


def test_centimetre_and_metre_files_fill_a_similar_part_of_the_image(offscreen, corpus):
    heights = []
    for name in ("bvhtoolbox_test_mocapbank.bvh", "games105_walk60.bvh"):  # cm-like and m-like in MANIFEST
        state = scene(corpus_file(name), mode="boxes")
        state.camera.target = np.array([0.0, 0.9, 0.0])
        state.camera.distance = 4.0
        raw = figure_height(kinema.read_bvh(corpus_file(name)))
        heights.append((figure_extent(offscreen, state)[0], raw))
    (h_cm, raw_cm), (h_m, raw_m) = heights
    assert raw_cm > 50 * raw_m  # the files really are in very different units
    assert 0.8 < h_cm / h_m < 1.25 and h_m > 0.3 * H


def test_z_up_file_is_drawn_upright(offscreen, corpus):
    state = scene(corpus_file("makehuman_tpose.bvh"), mode="boxes")
    state.camera.view("front")
    state.frame_all()
    state.camera.view("front")
    tall, wide = figure_extent(offscreen, state)
    assert tall > 0.5 * H  # a T-pose seen from the front, standing: as tall as it is wide
    assert 0.6 < tall / wide < 1.6


def test_several_motions_capsules_shadow_and_overlay(offscreen, corpus):
    state = scene(corpus_file("games105_walk60.bvh"), corpus_file("cmu_05_02.bvh"), mode="capsules", overlay=True)
    state.frame_all()
    state.key("space")
    state.tick(0.5)
    image = offscreen.render(state)
    bg = background(offscreen, state)
    assert changed(image, bg).sum() > 500
    colours = {tuple(np.round(f.colour, 2)) for f in state.figures}
    assert len(colours) == 2
    state.show_labels = state.show_help = True
    assert changed(offscreen.render(state), image).sum() > 1000  # labels and help panel are drawn
    state.error = "broken.bvh:3:1: expected ROOT"
    assert changed(offscreen.render(state), image).sum() > 1000


def test_render_cli_png_gif_mp4(tmp_path, corpus):
    imageio = pytest.importorskip("imageio.v3")
    png = tmp_path / "walk.png"
    assert main(["render", "-o", str(png), "--size", "160x120", "--frame", "30"]) == 0
    image = imageio.imread(png)
    assert image.shape[:2] == (120, 160) and image.std() > 5
    gif = tmp_path / "walk.gif"
    assert (
        main(
            [
                "render",
                str(corpus_file("games105_walk60.bvh")),
                "-o",
                str(gif),
                "--size",
                "96x64",
                "--start",
                "0",
                "--end",
                "11",
                "--mode",
                "lines",
            ]
        )
        == 0
    )
    assert len(imageio.imread(gif, index=None)) == 6  # a 60 fps file at GIF's default 30 fps
    assert (
        main(
            [
                "render",
                str(corpus_file("games105_walk60.bvh")),
                "-o",
                str(gif),
                "--size",
                "96x64",
                "--start",
                "0",
                "--end",
                "11",
                "--fps",
                "60",
            ]
        )
        == 0
    )
    assert len(imageio.imread(gif, index=None)) == 12
    mp4 = tmp_path / "walk.mp4"
    assert (
        main(
            [
                "render",
                str(corpus_file("games105_walk60.bvh")),
                str(corpus_file("cmu_12_01.bvh")),
                "-o",
                str(mp4),
                "--size",
                "128x96",
                "--start",
                "5",
                "--end",
                "24",
                "--follow",
            ]
        )
        == 0
    )
    frames = _ffmpeg_frames(mp4)
    assert len(frames) == 10 and frames[0].shape[:2] == (96, 128)  # 20 frames of a 60 fps file at 30 fps


def test_an_mp4_shows_the_pictures_the_renderer_draws_top_up(offscreen, tmp_path):
    """The video's frames are the offscreen renders of the same frames (less what H.264 loses), not turned over."""
    from kinema.viewer.offscreen import frame_positions, render_clip

    mp4 = tmp_path / "walk.mp4"
    assert main(["render", "-o", str(mp4), "--size", f"{W}x{H}", "--start", "100", "--end", "140"]) == 0
    frames = _ffmpeg_frames(mp4)
    state = ViewerState(mode="capsules", size=(W, H), out=lambda text: None)
    state.open([kinema.sample_path()])
    state.show_overlay = False
    positions = frame_positions(state, 100, 140, 30.0)  # the 120 fps sample at a video's 30
    state.aim(positions)
    drawn = list(render_clip(state, offscreen, positions))
    assert len(frames) == len(drawn) == 11
    for video, image in zip(frames, drawn, strict=True):
        error = np.abs(video.astype(int) - image).mean()
        assert error < 3.0, error  # the same picture
        assert np.abs(video.astype(int) - image[::-1]).mean() > 5 * error  # and not upside down


def _ffmpeg_frames(path) -> list:
    import imageio.v2 as imageio

    with imageio.get_reader(str(path), format="ffmpeg") as reader:
        return list(reader.iter_data())


@pytest.mark.parametrize(
    "argv, message",
    [
        (["render", "-o", "out.jpg"], "expected an output ending in .png, .gif or .mp4"),
        (["render", "missing.bvh", "-o", "out.png"], "missing.bvh: cannot read"),
        (["render", "-o", "out.png", "--frame", "100000"], "--frame 100000"),
        (["render", "-o", "out.mp4", "--start", "10", "--end", "5"], "--start 10 --end 5"),
        (["render", "-o", "out.png", "--follow", "NoSuchJoint"], "no joint named 'NoSuchJoint'"),
        (
            ["render", "-o", "out.mp4", "--frame", "30"],
            "--frame 30: MP4 shows a range: choose it with --start and --end",
        ),
        (["render", "-o", "out.gif", "--frame", "0"], "--frame 0: GIF shows a range"),
        (["render", "-o", "out.png", "--start", "30"], "--start: a PNG shows one frame: choose it with --frame N"),
        (["render", "-o", "out.png", "--end", "9", "--fps", "24"], "--end, --fps: a PNG shows one frame"),
        (["render", "-o", "out.mp4", "--size", "321x240"], "--size 321x240: an MP4's width and height are even"),
    ],
)
def test_render_cli_user_errors_are_one_line_exit_2(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_cli_does_not_import_gl_until_a_viewer_command_runs():
    code = (
        "import sys, kinema.cli; kinema.cli.build_parser(); "
        "assert not {'moderngl', 'glfw', 'imageio'} & set(sys.modules), sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


RENDER_40 = [
    "render",
    "--size",
    f"{W}x{H}",
    "--frame",
    "40",
    "--mode",
    "boxes",
    "--azimuth",
    "60",
    "--elevation",
    "20",
    "--distance",
    "4",
    "--target",
    "0,0.9,0",
]


def viewer_at_frame_40(overlay: bool) -> ViewerState:
    state = scene(mode="boxes", overlay=overlay)
    for _ in range(4):
        state.key("right", shift=True)  # frame 40, as a user would step there
    cam = state.camera
    cam.azimuth, cam.elevation, cam.distance, cam.target = np.radians(60), np.radians(20), 4.0, np.array([0, 0.9, 0])
    return state


def test_render_shows_the_image_the_viewer_would_without_its_hud(offscreen, tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    out = tmp_path / "frame.png"
    assert main([*RENDER_40, "-o", str(out)]) == 0
    image = imageio.imread(out)
    assert changed(image, offscreen.render(viewer_at_frame_40(overlay=False))).mean() < 0.001  # the same pixels
    with_hud = offscreen.render(viewer_at_frame_40(overlay=True))
    assert changed(image, with_hud)[:40, :160].mean() > 0.05  # no status text baked in
    assert changed(image, with_hud)[H - 60 :].mean() > 0.01  # no timeline


def test_render_hud_is_the_viewers_without_the_windows_words(offscreen, tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    out = tmp_path / "hud.png"
    assert main([*RENDER_40, "-o", str(out), "--hud"]) == 0
    image = imageio.imread(out)
    state = viewer_at_frame_40(overlay=True)
    assert changed(image, offscreen.render(state)).mean() < 0.001  # the overlay of a render: no ? help, no paused
    window = offscreen.render(state, interactive=True)
    hint = (slice(H - 60, H - 30), slice(W - 60, W))  # where the window shows "? help"
    assert changed(image, window)[hint].any() and not changed(image, offscreen.render(state))[hint].any()


def test_progress_bar_only_on_a_terminal(tmp_path, corpus):
    """A long render draws a bar on a terminal's stderr; into a pipe or a log, stderr has the one result line."""
    import struct

    fcntl, pty, termios = (pytest.importorskip(m) for m in ("fcntl", "pty", "termios"))  # Unix terminals

    gif = tmp_path / "walk.gif"
    argv = [*KINEMA, "render", str(corpus_file("games105_walk60.bvh")), "-o", str(gif), "--size", "64x48"]
    argv += ["--mode", "lines"]
    piped = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert piped.returncode == 0, piped.stderr
    assert piped.stderr.strip().splitlines() == [f"wrote {gif} (91 frames at 30 fps, 64x48)"]
    main_fd, tty = pty.openpty()
    fcntl.ioctl(tty, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 columns wide
    try:
        on_tty = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=tty, timeout=300)
        os.close(tty)
        out = b""
        while True:
            try:
                chunk = os.read(main_fd, 65536)
            except OSError:  # the terminal closed: all read
                break
            if not chunk:
                break
            out += chunk
    finally:
        os.close(main_fd)
    assert on_tty.returncode == 0
    text = out.decode(errors="replace")
    assert "91/91" in text and "wrote" in text  # the bar reached the end, then the result line


def figure_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of the (only) figure's orange: far redder than the grey ground and the blue-grey background."""
    rgb = image.astype(int)
    return (rgb[..., 0] - rgb[..., 2] > 90) & (rgb[..., 0] > 150)


def assert_figure_in_view(image: np.ndarray, what: str) -> None:
    mask = figure_pixels(image)
    assert mask.sum() > 150, f"{what}: figure not on screen ({mask.sum()} pixels)"
    ys, xs = np.nonzero(mask)
    border = 2
    assert xs.min() >= border and xs.max() < W - border, f"{what}: figure cut at the left or right edge"
    assert ys.min() >= border and ys.max() < H - border, f"{what}: figure cut at the top or bottom edge"


@pytest.mark.parametrize("mode", ["lines", "capsules"])
def test_playing_the_sample_from_the_start_camera_keeps_the_figure_in_view(offscreen, mode):
    state = scene(mode=mode)  # the start camera, as the window opens
    assert_figure_in_view(offscreen.render(state), "rest pose")
    fig = state.figure
    state.key("space")
    step = 4 if mode == "lines" else 16
    while state.playback.frame + step < fig.num_frames:
        state.tick(step * fig.motion.frame_time)
        assert_figure_in_view(offscreen.render(state), f"frame {state.playback.frame}")
    assert state.playback.frame > 0.9 * fig.num_frames


@pytest.mark.parametrize(
    "name, step",
    [("mixamo_Joe_Walk-In-Circle.bvh", 15), ("lafan1_bvhtools_test.bvh", 60), ("cmu_06_13.bvh", 40)],
)
def test_a_figure_that_travels_or_turns_stays_in_view(offscreen, name, step):
    state = scene(corpus_file(name))
    fig = state.figure
    lo, hi = fig.bounds()
    assert max(hi[0] - lo[0], hi[2] - lo[2]) > 2.5  # it really travels
    state.key("space")
    while state.playback.frame + step < fig.num_frames:
        state.tick(step * fig.motion.frame_time)
        assert_figure_in_view(offscreen.render(state), f"{name} frame {state.playback.frame}")


def test_figures_stand_on_the_ground_not_in_it(offscreen):
    """Rest pose and motion: the lowest point at y = 0; in capsule mode the legs are seen, the grid too."""
    state = scene(mode="capsules")
    fig = state.figure
    assert np.isclose(fig.points(None)[:, 1].min(), 0.0)
    lowest = fig.frames[..., 1].min(axis=1)
    assert np.percentile(lowest, 1) == pytest.approx(0.0, abs=1e-9) and lowest.min() > -0.02
    state.camera.view("front")
    state.camera.elevation = np.radians(2.0)  # nearly level: legs under the ground would be hidden
    state.frame_all()
    image = offscreen.render(state)
    pts = state.poses()[0][1]
    px = state.camera.project(pts, W, H)
    feet = [i for i, n in enumerate(fig.motion.skeleton.names) if "Foot" in n]
    mask = figure_pixels(image)
    for i in feet:  # the feet (on the ground, not under it) are drawn
        x, y = px[i].astype(int)
        assert mask[max(y - 3, 0) : y + 4, max(x - 3, 0) : x + 4].any(), fig.motion.skeleton.names[i]
    # the grid's lines are drawn over the checker: bluish grey where the checker is neutral grey
    state.camera.elevation = np.radians(30.0)
    ground = background(offscreen, state)[H // 2 : int(0.9 * H), W // 4 : 3 * W // 4]
    lines = ground[..., 2] - ground[..., 0] >= 6
    assert lines.mean() > 0.01, lines.mean()


@pytest.mark.parametrize("mode", ["boxes", "capsules"])
def test_a_link_from_a_static_root_is_a_thin_line(offscreen, corpus, mode):
    state = scene(corpus_file("bandai1_bow_active_001.bvh"), mode=mode)
    fig = state.figure  # the rest pose: the hips 4.5 m from joint_Root, which sits at the origin
    state.camera.fit(state.poses()[0][1], W / H)  # the root and the body in view
    image = offscreen.render(state)
    bg = background(offscreen, state)
    pts = state.poses()[0][1]
    (b,) = np.flatnonzero(fig.links)
    a, z = state.camera.project(pts[[fig.bone_from[b], fig.bone_to[b]]], W, H)
    t = np.linspace(0.2, 0.8, 40)[:, None]
    along = (a + t * (z - a)).astype(int)
    along = along[(along[:, 0] >= 0) & (along[:, 0] < W) & (along[:, 1] >= 0) & (along[:, 1] < H)]
    assert len(along) > 20
    near = np.zeros((H, W), bool)
    for x, y in along:
        near[max(y - 4, 0) : y + 5, max(x - 4, 0) : x + 5] = True
    drawn = changed(image, bg) & near
    assert drawn.any()  # the line is there
    assert not figure_pixels(image)[near].any()  # but not as a limb in the figure's colour
    length = np.linalg.norm(along[-1] - along[0])
    assert drawn.sum() < 3 * length  # and thin: a pixel or two across
