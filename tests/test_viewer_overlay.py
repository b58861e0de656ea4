"""The overlay's layout without OpenGL: where text lines, the timeline and the help panel go."""

from __future__ import annotations

import numpy as np
import pytest

import kinema
from kinema.viewer import controls, overlay
from kinema.viewer.controls import CONTROLS
from kinema.viewer.overlay import Rect, Text
from kinema.viewer.state import ViewerState


class Mono:
    """A monospace font: 7 pixels a character, 14 a line."""

    height = 14.0

    def width(self, text: str) -> float:
        return 7.0 * len(text)


def sample_state(size=(800, 600)) -> ViewerState:
    state = ViewerState(size=size, out=lambda text: None)
    state.open([kinema.sample_path()])
    return state


def texts(items) -> dict[str, Text]:
    return {i.text: i for i in items if isinstance(i, Text)}


def test_status_lines_stack_inside_their_panel():
    state = sample_state()
    items = overlay.layout(state, (800, 600), Mono())
    panel = items[0]
    assert isinstance(panel, Rect) and (panel.x0, panel.y0) == (0, 0)
    lines = state.status_lines()
    shown = [texts(items)[line] for line in lines]
    ys = [t.y for t in shown]
    assert ys == sorted(ys) and np.allclose(np.diff(ys), Mono.height + 2)  # one line height apart
    for t in shown:
        assert panel.x0 < t.x and t.x + Mono().width(t.text) <= panel.x1
        assert panel.y0 < t.y and t.y + Mono.height <= panel.y1
    assert "? help" in texts(items) and lines[0].endswith("paused")


def test_timeline_track_range_handle_and_hit_test():
    state = sample_state()
    clock = state.playback
    x0, y0, x1, y1 = controls.timeline_rect(state.size)
    assert 0 < x0 < x1 < 800 and 500 < y0 < y1 < 600  # along the bottom of the window
    state.key("right", shift=True)
    state.key("right", shift=True)  # frame 20
    clock.set_range(10, 400)
    items = overlay.layout(state, (800, 600), Mono())
    rects = [i for i in items if isinstance(i, Rect) and i.y0 >= y0 - 4]
    track, span, handle = rects
    assert (track.x0, track.y0, track.x1, track.y1) == (x0, y0, x1, y1)
    last = clock.num_frames - 1
    at = lambda frame: x0 + (x1 - x0) * frame / last  # noqa: E731
    assert span.x0 == pytest.approx(at(10)) and span.x1 == pytest.approx(at(400))
    assert (handle.x0 + handle.x1) / 2 == pytest.approx(at(20))
    assert texts(items)[f"20/{last}  {20 * clock.frame_time:.2f} s"].y < y0  # frame from 0, above the track
    # where a click lands: the middle of the track is the middle frame; the ends clamp
    mid = ((x0 + x1) / 2, (y0 + y1) / 2)
    assert controls.on_timeline(state.size, *mid) and controls.timeline_frame(state.size, mid[0], 524) in (261, 262)
    assert controls.timeline_frame(state.size, x0 - 3, 524) == 0
    assert controls.timeline_frame(state.size, x1 + 3, 524) == 523
    assert not controls.on_timeline(state.size, mid[0], y0 - 20) and not controls.on_timeline(state.size, 400, 300)
    state.press("left", *mid)  # the state's click handling uses the same geometry
    state.release("left")
    assert clock.frame in (261, 262)


def test_high_dpi_framebuffer_draws_the_timeline_where_the_mouse_finds_it():
    state = sample_state(size=(640, 400))
    items = overlay.layout(state, (1280, 800), Mono(), ui_scale=2.0)  # a 2x framebuffer for a 640x400 window
    track = next(i for i in items if isinstance(i, Rect) and i.colour == overlay.TRACK)
    assert np.allclose([track.x0, track.y0, track.x1, track.y1], 2 * np.array(controls.timeline_rect((640, 400))))


@pytest.mark.parametrize("size", [(1280, 720), (640, 300)])
def test_help_panel_lists_every_control_inside_the_window(size):
    state = sample_state(size)
    state.show_help = True
    items = overlay.layout(state, size, Mono())
    shown = texts(items)
    for key, what in CONTROLS:
        assert key in shown and what in shown
        assert shown[what].x > shown[key].x
    panel = next(i for i in items if isinstance(i, Rect) and i.colour == overlay.HELP_PANEL)
    for name in [k for k, _ in CONTROLS] + [w for _, w in CONTROLS]:
        t = shown[name]
        assert panel.x0 <= t.x and t.x + Mono().width(t.text) <= panel.x1 + 1 and t.y + Mono.height <= panel.y1
    columns = {round(shown[k].x) for k, _ in CONTROLS}
    assert len(columns) == (1 if size[1] >= 600 else 2)
    assert "? help" not in shown  # the hint gives way to the panel


def test_a_render_overlay_has_no_window_words():
    state = sample_state()
    state.key("right")
    shown = texts(overlay.layout(state, (800, 600), Mono(), interactive=False))
    assert "? help" not in shown
    assert not any("paused" in t or "playing" in t or "persp" in t for t in shown)
    assert any("frame 1/523" in t for t in shown)
    state.show_help = True
    assert "Keys and mouse" not in texts(overlay.layout(state, (800, 600), Mono(), interactive=False))


def test_joint_names_sit_beside_their_joints():
    state = sample_state()
    state.show_overlay, state.show_labels = False, True
    items = overlay.layout(state, (800, 600), Mono())
    fig, pts = state.poses()[0]
    px = state.camera.project(pts, 800, 600)
    names = fig.motion.skeleton.names
    labels = [i for i in items if isinstance(i, Text)]
    assert {t.text for t in labels} == set(names)
    for t in labels[:5]:
        x, y = px[names.index(t.text)]
        assert t.x == pytest.approx(x + 5) and t.y == pytest.approx(y - Mono.height / 2)


def test_error_message_in_a_panel_above_the_timeline():
    state = sample_state()
    state.error = "broken.bvh:3:1: expected ROOT"
    items = overlay.layout(state, (800, 600), Mono())
    msg = texts(items)["error: broken.bvh:3:1: expected ROOT"]
    panel = next(i for i in items if isinstance(i, Rect) and i.colour == overlay.ERROR_PANEL)
    assert panel.x0 < msg.x and msg.y + Mono.height <= panel.y1 < controls.timeline_rect(state.size)[1]


def test_glyph_atlas_quads():
    pytest.importorskip("PIL")
    atlas = overlay.GlyphAtlas(14)
    assert atlas.image.shape == (atlas.size[1], atlas.size[0]) and atlas.image.max() == 255
    u, v = atlas.white
    assert atlas.image[int(v * atlas.size[1]), int(u * atlas.size[0])] == 255  # rectangles sample solid white
    assert atlas.width("ab") == pytest.approx(atlas.width("a") + atlas.width("b")) and atlas.width("") == 0
    quads = atlas.text_quads("a b", 10, 20, (1, 1, 1, 1))
    assert quads.shape == (12, 8)  # two glyphs; the space draws nothing
    assert quads[:, 0].min() == pytest.approx(10) and quads[:, 1].min() == pytest.approx(20)
    assert quads[:, 1].max() == pytest.approx(20 + atlas.height)
    assert 0 <= quads[:, 2:4].min() and quads[:, 2:4].max() <= 1
    verts = atlas.vertices([Rect(0, 0, 5, 5, (0, 0, 0, 1)), Text("ab", 0, 0, (1, 1, 1, 1))])
    assert verts.shape == (18, 8) and np.allclose(verts[:6, 2:4], atlas.white)
