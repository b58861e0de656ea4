"""A retargeted result next to its source, as a user looks at them: ``kinema view SOURCE OUT`` and
``kinema render SOURCE OUT``.

The result is in the target's units and up axis, the source in its own (a CMU file in unknown
units beside a Mixamo result in centimetres, a Z-up source beside a Y-up result, a Y-up source
beside a Z-up MakeHuman result). In the picture each figure is a blob of its colour (the first
motion orange, the second blue): two blobs, apart, both standing (taller than wide mid-walk), of
similar height, on one ground. The pixels are the judge, not the layout's arithmetic; the
layout's own rule (neighbours never touch, at any moment) is checked on the figures' points.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

import kinema

from .conftest import corpus_file
from .test_viewer_window import (  # noqa: F401 - the display fixture
    display,
    find_window,
    first_frame,
    hide_overlay,
    launch,
    quit_window,
    screenshot,
    x_env,
    xdo,
)

pytest.importorskip("moderngl")
from kinema.viewer.scene import Figure, layout  # noqa: E402
from kinema.viewer.state import ViewerState  # noqa: E402

pytestmark = pytest.mark.usefixtures("mesa_cache")

KINEMA = [sys.executable, "-c", "import sys; from kinema.cli import main; sys.exit(main())"]

# (source, target): a CMU walk in unknown units onto Mixamo (cm); a Z-up source in millimetres onto
# Mixamo (Y-up); the CMU walk onto MakeHuman (Z-up, decimetres)
PAIRS = {
    "cmu-mixamo": (None, "mixamo_Joe_Walk-In-Circle.bvh"),
    "zup-mm-mixamo": ("video2bvh_cxk.bvh", "mixamo_Joe_Walk-In-Circle.bvh"),
    "cmu-makehuman-zup": (None, "makehuman_tpose.bvh"),
}


def source_path(name: str | None) -> str:
    return kinema.sample_path() if name is None else str(corpus_file(name))


@pytest.fixture(scope="module")
def retargeted(tmp_path_factory) -> dict[str, tuple[str, str]]:
    """Each pair's source and the result of ``kinema retarget`` (run as a user runs it)."""
    pytest.importorskip("kinema.retargeting")
    folder = tmp_path_factory.mktemp("retargeted")
    done = {}
    for case, (source, target) in PAIRS.items():
        src, out = source_path(source), folder / f"{case}.bvh"
        result = subprocess.run(
            [*KINEMA, "retarget", src, "--to", str(corpus_file(target)), "-o", str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert result.returncode == 0, result.stderr[-3000:]
        done[case] = (src, str(out))
    return done


def colour_masks(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first motion's orange and the second's blue (lit or in shade), against the grey ground and
    the blue-grey background."""
    r, g, b = (image[..., k].astype(int) for k in range(3))
    orange = (r - b > 40) & (r > 1.6 * b) & (g < 0.8 * r)
    blue = (b - r > 50) & (b > 1.5 * r) & (b > 90)
    return orange, blue


def box(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def assert_side_by_side(image: np.ndarray, what: str, heights: tuple[float, float], *, standing: bool = True) -> None:
    """Two figures in the picture, the first left of the second with ground between them, both clear of
    the picture's edges, both standing (taller than wide, unless in a T-pose), at the same scale: their
    heights in pixels in the ratio of their ``heights`` in metres, within a quarter (mid-step, and one
    a little nearer the camera than the other: a result does not stride exactly as its source)."""
    orange, blue = colour_masks(image)
    h, w = orange.shape
    for name, mask in (("source (orange)", orange), ("result (blue)", blue)):
        assert mask.sum() > 0.002 * h * w, f"{what}: no {name} figure ({mask.sum()} pixels)"
    (ox0, oy0, ox1, oy1), (bx0, by0, bx1, by1) = box(orange), box(blue)
    shown = f"source x {ox0}..{ox1} y {oy0}..{oy1}, result x {bx0}..{bx1} y {by0}..{by1} of {w}x{h}"
    for x0, y0, x1, y1 in ((ox0, oy0, ox1, oy1), (bx0, by0, bx1, by1)):
        assert x0 > 0 and y0 > 0 and x1 < w - 1 and y1 < h - 1, f"{what}: a figure is cut by the edge ({shown})"
    assert bx0 - ox1 > 0.03 * w, f"{what}: the figures overlap or touch ({shown})"
    oh, bh = oy1 - oy0, by1 - by0
    ratio = (oh / bh) / (heights[0] / heights[1])
    assert 0.75 < ratio < 1.33, (
        f"{what}: {oh} and {bh} px tall, for figures {heights[0]:.2f} and {heights[1]:.2f} m tall ({shown})"
    )
    assert min(oh, bh) > 0.3 * h, f"{what}: the figures are too small to see ({shown})"
    if standing:
        for name, (x0, y0, x1, y1) in (("source", (ox0, oy0, ox1, oy1)), ("result", (bx0, by0, bx1, by1))):
            assert y1 - y0 > 1.3 * (x1 - x0), f"{what}: the {name} does not stand upright ({shown})"
    # one ground: the feet (the lowest pixels) at about the same height in the picture
    assert abs(oy1 - by1) < 0.12 * h, f"{what}: the feet are not on one ground ({shown})"


def render(tmp_path, files: list[str], frame: int | None, name: str, *extra: str) -> np.ndarray:
    from PIL import Image

    out = tmp_path / f"{name}.png"
    argv = [*KINEMA, "render", *files, "-o", str(out), "--size", "480x270", *extra]
    if frame is not None:
        argv += ["--frame", str(frame)]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return np.asarray(Image.open(out).convert("RGB"))


@pytest.mark.parametrize("case", sorted(PAIRS))
def test_kinema_render_shows_source_and_result_side_by_side(retargeted, tmp_path, case):
    files = list(retargeted[case])
    source = kinema.read_bvh(files[0])
    heights = shown_heights(files)
    for frame in (source.num_frames // 3, 2 * source.num_frames // 3):
        image = render(tmp_path, files, frame, f"{case}-{frame}")
        assert_side_by_side(image, f"{case}, frame {frame}", heights)
    image = render(tmp_path, files, None, f"{case}-rest")
    assert_side_by_side(image, f"{case}, rest pose", heights, standing=False)


def shown_heights(files: list[str]) -> tuple[float, float]:
    """How tall the viewer shows each figure, in metres (its unit guessed from the file)."""
    state = ViewerState(out=lambda text: None)
    state.open(files)
    return tuple(f.height for f in state.figures)


@pytest.mark.parametrize("case", sorted(PAIRS))
def test_each_figure_has_its_own_up_axis_and_unit(retargeted, case):
    source, out = (kinema.read_bvh(p) for p in retargeted[case])
    state = ViewerState(out=lambda text: None)
    state.open(list(retargeted[case]))
    src, res = state.figures
    assert (src.up, src.scale) == (Figure(source).up, Figure(source).scale)
    assert (res.up, res.scale) == (Figure(out).up, Figure(out).scale)
    expected = {"cmu-mixamo": ("+Y", "+Y"), "zup-mm-mixamo": ("+Z", "+Y"), "cmu-makehuman-zup": ("+Y", "+Z")}[case]
    assert (str(src.up), str(res.up)) == expected
    for fig in (src, res):
        assert 1.3 < fig.height < 2.3, f"{fig.name}: shown {fig.height:.2f} m tall, not a person's size"
        lowest = fig.frames[:, fig.body, 1].min(axis=1)
        assert abs(np.percentile(lowest, 1)) < 0.03, f"{fig.name}: not on the ground"


def walker(sideways: float, frames: int = 120) -> kinema.Motion:
    """The bundled skeleton in its rest pose (a T-pose), gliding ``sideways`` metres (as shown) along X in 1 s."""
    sample = kinema.read_bvh(kinema.sample_path())
    skel = sample.skeleton
    rotations = np.broadcast_to(np.eye(3), (frames, skel.num_joints, 3, 3))
    trans = np.repeat(skel.offsets[None], frames, axis=0)
    trans[:, 0, 0] += np.linspace(0.0, sideways / Figure(sample).scale, frames)
    return kinema.Motion.from_local(skel, rotations, trans, frame_time=1 / frames)


def test_neighbours_never_touch_while_one_walks_towards_the_other():
    """A figure in a T-pose walking 3 m towards its neighbour's side: the layout keeps them apart at every moment."""
    left, right = Figure(walker(3.0)), Figure(walker(0.0))
    layout([left, right], "side")
    gap = right.frames[:, right.body, 0].min(axis=1) + right.shift[0]
    gap = gap - (left.frames[:, left.body, 0].max(axis=1) + left.shift[0])
    assert gap.min() > 0.2 * max(left.size, right.size), gap.min()
    rest = right.rest_points()[right.body, 0].min() - left.rest_points()[left.body, 0].max()
    assert rest > 0.2 * max(left.size, right.size)


def test_several_side_by_side_start_nearly_from_the_front():
    state = ViewerState(out=lambda text: None)
    state.open([kinema.sample_path()])
    assert np.isclose(np.degrees(state.camera.azimuth), 30.0)
    state.open([kinema.sample_path(), kinema.sample_path()])
    assert np.isclose(np.degrees(state.camera.azimuth), 10.0)


# -- the real window, under Xvfb, driven with xdotool ------------------------------------------------

needs_x = pytest.mark.programs("Xvfb", "xdotool", "import")  # driven with xdotool, screenshots with import


@needs_x
@pytest.mark.parametrize("case", ["cmu-mixamo", "zup-mm-mixamo"])
def test_kinema_view_source_and_result_as_a_user(display, retargeted, tmp_path, case):  # noqa: F811
    """``kinema view SOURCE OUT``: side by side at the start (rest poses), and while Space plays them."""
    from PIL import Image

    env = x_env(display)
    proc = launch(env, tmp_path, ["view", *retargeted[case], "--mode", "capsules", "--size", "640x400"])
    try:
        window = find_window(env, "kinema view")
        # the overlay's text and timeline off (the handle is orange)
        shots = [hide_overlay(env, window, first_frame(env, window))]
        xdo(env, "key", "--window", window, "space")
        for _ in range(4):
            time.sleep(0.8)
            shots.append(screenshot(env, window))
        for k, shot in enumerate(shots):
            Image.fromarray(shot).save(tmp_path / f"window-{k}.png")
        heights = shown_heights(list(retargeted[case]))
        assert_side_by_side(shots[0], f"kinema view {case}: the start (rest poses)", heights, standing=False)
        for k, shot in enumerate(shots[1:], 1):
            assert_side_by_side(shot, f"kinema view {case}: {0.8 * k:.1f} s after Space", heights, standing=False)
        assert np.abs(shots[-1].astype(int) - shots[1]).max() > 50  # it plays
        quit_window(env, window, proc)
        assert proc.wait(timeout=60) == 0, proc.stderr.read()[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
