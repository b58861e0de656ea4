"""IK mode in the viewer, driven through ViewerState's handlers (no window): click, drag, pin, undo, write."""

from __future__ import annotations

import numpy as np
import pytest

import kinema
from kinema import editing
from kinema.figure import figure_height
from kinema.viewer.controls import CONTROLS
from kinema.viewer.ikmode import warp
from kinema.viewer.state import ViewerState

from .conftest import corpus_file

SIZE = (800, 600)
FRAME = 200  # mid-stride in the bundled walk


def ik_state(path: str | None = None, **kwargs) -> ViewerState:
    """The bundled walk (or ``path``) in IK mode at :data:`FRAME`."""
    state = ViewerState(out=lambda text: None, size=SIZE, **kwargs)
    assert state.open([path or kinema.sample_path()])
    state.key("i")
    assert state.ik.active and state.animated and not state.playback.playing
    state.playback.seek(FRAME)
    state.key("f")  # the figure as it is at that frame fills the view
    return state


def joint(state: ViewerState, name: str) -> int:
    return state.figure.motion.skeleton.index(name)


def shown(state: ViewerState, j: int) -> np.ndarray:
    return state.poses()[0][1][j]


def pixel(state: ViewerState, j: int) -> np.ndarray:
    return state.camera.project(shown(state, j), *state.size)


def click(state: ViewerState, j: int) -> None:
    state.press("left", *pixel(state, j))
    state.release("left")
    assert state.ik.edits().selected == j


def drag(state: ViewerState, j: int, offset: tuple[float, float], steps: int = 8) -> np.ndarray:
    """Press on joint ``j``, move the cursor by ``offset`` pixels in ``steps`` frames, release; the end pixel."""
    start = pixel(state, j)
    state.press("left", *start)
    assert state.ik.dragging
    for t in np.linspace(0, 1, steps + 1)[1:]:
        state.move(*(start + t * np.asarray(offset)))
        state.tick(0.0)  # the window solves once per drawn frame
    state.release("left")
    assert not state.ik.dragging
    return start + np.asarray(offset)


def colour_near(image: np.ndarray, colour: tuple[float, float, float], at: np.ndarray, radius: int = 14) -> int:
    """How many pixels within ``radius`` of pixel ``at`` have about this marker colour (shaded either way)."""
    x, y = (int(round(v)) for v in at)
    patch = image[max(y - radius, 0) : y + radius, max(x - radius, 0) : x + radius].astype(float) / 255
    target = np.asarray(colour)
    hue = patch / np.maximum(patch.max(axis=-1, keepdims=True), 1e-6)  # shading scales the colour
    return int((np.abs(hue - target / target.max()).max(axis=-1) < 0.2).sum())


def world(motion: kinema.Motion, frame: int) -> np.ndarray:
    return motion[frame : frame + 1].world().positions[0]


def test_a_dragged_joint_ends_under_the_cursor_in_the_plane_facing_the_camera():
    state = ik_state()
    fig, hand = state.figure, joint(state, "LeftHand")
    place = shown(state, hand).copy()
    end = drag(state, hand, (60.0, -45.0))
    expected = state.camera.on_plane(*end, *SIZE, place)  # the plane through where the joint was, facing the camera
    assert np.linalg.norm(shown(state, hand) - expected) < 1e-6 * fig.height
    assert np.allclose(pixel(state, hand), end, atol=1e-3)
    assert abs((shown(state, hand) - place) @ state.camera.offset) < 1e-6 * fig.height  # it stayed in that plane
    # the clip itself changed, in the file's units and axes
    assert np.allclose(world(fig.motion, FRAME)[hand], fig.file_points(expected), atol=1e-6 * fig.height / fig.scale)
    assert state.ik.edits().unsaved and FRAME in state.ik.edits().keys


def test_a_press_beside_a_joint_grabs_it_without_a_jump_and_a_press_elsewhere_orbits():
    state = ik_state()
    hand = joint(state, "LeftHand")
    start = pixel(state, hand) + [5.0, 3.0]  # beside the centre, within reach of the click
    before = state.figure.motion.values.copy()
    state.press("left", *start)
    state.move(*start)
    state.tick(0.0)
    state.release()
    assert np.allclose(state.figure.motion.values, before, atol=1e-6)  # grabbed where it was: no jump
    azimuth = state.camera.azimuth
    state.press("left", 5.0, 5.0)  # no joint there: the usual orbit
    assert not state.ik.dragging
    state.move(60.0, 5.0)
    state.release()
    assert state.camera.azimuth != azimuth


def test_pinned_feet_stay_while_the_body_leans_to_reach():
    state = ik_state()
    fig = state.figure
    feet = [joint(state, "LeftFoot"), joint(state, "RightFoot")]
    for foot in feet:
        click(state, foot)
        state.key("p")
    assert state.ik.edits().pins == set(feet)
    original = world(fig.motion, FRAME)
    hand = joint(state, "RightHand")
    state.key("=")  # chain = 1: only the forearm would move ...
    state.key("-")  # ... back to the chain up to the pinned joints: the body leans over the held feet
    assert state.ik.chain is None
    drag(state, hand, (-140.0, 60.0))
    height = figure_height(fig.motion)
    after = world(fig.motion, FRAME)
    assert np.abs(after[feet] - original[feet]).max() < 1e-9 * height
    assert np.linalg.norm(after[0] - original[0]) > 0.01 * height  # the hips (the root) moved
    reached = np.linalg.norm(shown(state, hand) - state.camera.on_plane(*pixel(state, hand), *SIZE, shown(state, hand)))
    assert reached < 1e-6 * fig.height
    hl = state.ik.highlight()
    assert set(feet) <= set(hl.pins.tolist()) and 0 in hl.chain_joints  # the chain runs through the root


def test_the_chain_keys_choose_how_many_parents_move():
    state = ik_state()
    names = state.figure.motion.skeleton.names
    hand = joint(state, "LeftHand")
    click(state, hand)
    assert [names[j] for j in state.ik.highlight().chain_joints] == ["LeftShoulder", "LeftArm", "LeftForeArm"]  # limb
    state.key("=")
    assert [names[j] for j in state.ik.highlight().chain_joints] == ["LeftForeArm"]
    before = state.figure.motion.values.copy()
    drag(state, hand, (25.0, 25.0))
    skel = state.figure.motion.skeleton
    key = state.ik.edits().keys[FRAME].values[0]
    changed = {
        skel.names[j]
        for j in range(skel.num_joints)
        for c in skel.channel_starts[j] + np.arange(len(skel.channels[j]))
        if key[c] != before[FRAME, c]
    }
    assert changed == {"LeftForeArm"}
    state.key("=")
    assert [names[j] for j in state.ik.highlight().chain_joints] == ["LeftArm", "LeftForeArm"]
    # a pinned parent ends the chain: it turns, its place stays
    click(state, joint(state, "LeftArm"))
    state.key("p")
    for _ in range(5):
        state.key("=")
    click(state, hand)
    assert [names[j] for j in state.ik.highlight().chain_joints] == ["LeftArm", "LeftForeArm"]
    for _ in range(12):
        state.key("-")
    assert state.ik.chain is None


def test_a_pinned_hand_stays_while_its_elbow_is_dragged():
    state = ik_state()
    fig = state.figure
    hand, elbow = joint(state, "LeftHand"), joint(state, "LeftForeArm")
    click(state, hand)
    state.key("p")
    original = world(fig.motion, FRAME)
    drag(state, elbow, (15.0, 10.0))
    after = world(fig.motion, FRAME)
    assert np.abs(after[hand] - original[hand]).max() < 1e-9 * figure_height(fig.motion)
    assert np.linalg.norm(after[elbow] - original[elbow]) > 0.01 * figure_height(fig.motion)


def test_dragging_the_root_with_nothing_pinned_moves_the_whole_figure():
    state = ik_state()
    before = state.poses()[0][1].copy()
    drag(state, 0, (40.0, 0.0))
    moved = state.poses()[0][1] - before
    assert np.linalg.norm(moved[0]) > 0.05 * state.figure.height
    assert np.allclose(moved, moved[0], atol=1e-9)


def test_undo_takes_back_each_drag_and_restores_the_clip():
    state = ik_state()
    fig = state.figure
    original = fig.motion.values.copy()
    shown_before = fig.frames.copy()
    hand, foot = joint(state, "LeftHand"), joint(state, "RightFoot")
    drag(state, hand, (40.0, -30.0))
    once = fig.motion.values.copy()
    state.key("right", shift=True)  # ten frames on: a second key within the first one's reach
    drag(state, foot, (-20.0, -20.0))
    assert not np.array_equal(fig.motion.values, once)
    state.key("z", ctrl=True)
    assert np.array_equal(fig.motion.values, once)
    assert state.playback.frame == FRAME + 10  # undo shows the frame it changed
    state.key("u")
    assert np.array_equal(fig.motion.values, original)
    assert np.allclose(fig.frames, shown_before)
    state.key("u")
    assert state.error == "IK: nothing to undo"


def test_the_written_clip_reads_back_with_the_edit_spread_over_its_neighbours(tmp_path):
    state = ik_state()
    fig = state.figure
    out = tmp_path / "walk_ik.bvh"
    state.ik.outputs[fig.path] = str(out)
    original = fig.motion
    hand = joint(state, "LeftHand")
    drag(state, hand, (35.0, -30.0))
    assert state.ik.unsaved()
    state.key("s", ctrl=True)
    assert state.error is None and not state.ik.unsaved()
    back = kinema.read_bvh(out)
    assert np.array_equal(back.values, fig.motion.values) and back.skeleton == original.skeleton
    # the dragged frame is the edited posture; the frames around it move toward it smoothly
    key = state.ik.edits().keys[FRAME]
    assert np.allclose(back.values[FRAME], key.values[0], atol=1e-9)
    reach = int(state.ik.radius * original.fps)
    rows = np.flatnonzero((back.values != original.values).any(axis=1))
    assert rows.min() >= FRAME - reach and rows.max() <= FRAME + reach and len(rows) > reach  # spread, not one frame

    def steps(m: kinema.Motion) -> np.ndarray:
        """Each joint's largest move from one frame to the next (after frame 0: CMU's first frame is a glitch)."""
        return np.linalg.norm(np.diff(m.world().positions[1:], axis=0), axis=-1).max(axis=0)

    assert (steps(back) <= steps(original) * (1 + 1e-6)).all(), "a frame-to-frame jump larger than the original's"
    # the test can fail: the same posture put into its frame alone pops out of the clip
    popped = original.values.copy()
    popped[FRAME] = key.values[0]
    assert steps(original.replace(values=popped))[hand] > 1.5 * steps(original)[hand]
    # far from the edit, and in channels it does not touch, the numbers are the file's own
    assert np.array_equal(back.values[: FRAME - reach], original.values[: FRAME - reach])
    legs = original.skeleton.channel_starts[joint(state, "RightUpLeg")]
    assert np.array_equal(back.values[:, legs : legs + 3], original.values[:, legs : legs + 3])
    assert "written to" in state.status_lines()[-1]


def test_warp_of_no_keys_is_the_clip_and_of_keys_matches_motion_warp():
    motion = kinema.read_bvh(kinema.sample_path())
    assert warp(motion, {}, 0.5) is motion
    posture = motion[FRAME : FRAME + 1]
    values = posture.values.copy()
    values[0, 3:6] += 5.0  # turn the hips
    arm = motion.skeleton.channel_starts[motion.skeleton.index("LeftArm")]
    values[0, arm] += 25.0  # and one of the upper arm's three angles: its rotation warps as a whole
    keys = {FRAME: posture.replace(values=values)}
    ours = warp(motion, keys, 0.3)
    theirs = editing.motion_warp(motion, [editing.Key.whole(FRAME, keys[FRAME])], radius=0.3)
    assert np.allclose(ours.values, theirs.values, atol=1e-9)
    assert np.allclose(ours.world().positions, theirs.world().positions, atol=1e-9)
    assert not np.array_equal(ours.values[FRAME + 5, arm + 1 : arm + 3], motion.values[FRAME + 5, arm + 1 : arm + 3])


def test_where_edits_are_written_and_a_bad_place_is_a_message(corpus, tmp_path):
    state = ik_state()
    assert state.ik.output_for(state.figure) == "cmu_12_01_ik.bvh"  # the bundled sample: the current directory
    state.key("s", ctrl=True)
    assert state.error == "IK: nothing edited to write"
    path = str(corpus_file("games105_walk60.bvh"))
    other = ik_state(path)
    assert other.ik.output_for(other.figure) == path[: -len(".bvh")] + "_ik.bvh"
    state.ik.outputs[state.figure.path] = str(tmp_path / "no" / "such" / "dir.bvh")
    drag(state, joint(state, "Head"), (10.0, 0.0))
    state.key("s", ctrl=True)
    assert "cannot write" in state.error and state.ik.unsaved()


def test_unwritten_edits_ask_before_quit_or_a_replacing_drop(tmp_path):
    state = ik_state()
    drag(state, joint(state, "LeftHand"), (20.0, 0.0))
    state.key("q")
    assert not state.quit and "not written" in state.error
    state.drop([kinema.sample_path()])
    assert "drop again" in state.error and state.ik.edits().keys  # the edits are still there
    state.drop([kinema.sample_path()])
    assert not state.ik.edits().keys  # asked twice: replaced
    assert state.ik.active and state.animated  # still in IK mode, on a frame of the new figure (not its rest pose)
    drag(state, joint(state, "LeftHand"), (20.0, 0.0))
    state.key("q")
    state.key("q")
    assert state.quit
    saved = ik_state()
    saved.ik.outputs[saved.figure.path] = str(tmp_path / "out.bvh")
    drag(saved, joint(saved, "LeftHand"), (20.0, 0.0))
    saved.key("s", ctrl=True)
    saved.key("escape")
    assert saved.quit  # written: nothing to ask


def test_out_of_reach_is_the_closest_posture_and_the_overlay_says_so():
    state = ik_state()
    hand = joint(state, "LeftHand")
    click(state, hand)
    state.key("=")
    state.key("=")  # the forearm and upper arm only
    start = pixel(state, hand)
    state.press("left", *start)
    state.move(*(start + [300.0, -200.0]))
    state.tick(0.0)
    assert any("out of reach" in line for line in state.status_lines())
    assert state.ik.highlight().target is not None  # the target is drawn where the cursor pulls
    state.release()
    assert np.isfinite(state.figure.motion.values).all()
    arm = [joint(state, n) for n in ("LeftArm", "LeftForeArm", "LeftHand")]
    p = world(state.figure.motion, FRAME)[arm]
    reach = np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1])
    assert np.linalg.norm(p[2] - p[0]) > 0.999 * reach  # the arm straight toward the target


def test_keys_and_overlay_say_how_ik_mode_works():
    keys = {k for k, _ in CONTROLS}
    assert {"i", "IK: p / Shift + p", "IK: - / =", "IK: u or Ctrl + z", "Ctrl + s"} <= keys
    state = ik_state()
    text = "\n".join(state.status_lines())
    assert "IK (i)" in text and "Ctrl+S" in text
    state.key("p")
    assert "click a joint first" in state.error
    state.key("i")
    assert not state.ik.active and not any("IK (i)" in line for line in state.status_lines())
    assert not state.key("p") and not state.key("u")  # IK's keys do nothing outside IK mode


def test_readme_says_how_ik_works_in_the_viewer():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    assert "### IK in the viewer" in readme and "(docs/images/viewer_ik.png)" in readme
    assert (root / "docs" / "images" / "viewer_ik.png").stat().st_size > 10_000
    for words in ("`i`", "`p`", "`Ctrl + s`", "`--ik-output OUT.bvh`", "`--ik-radius`", "motion_warp"):
        assert words in readme, words


@pytest.mark.parametrize("ortho", [False, True])
def test_camera_ray_is_the_inverse_of_project(ortho):
    state = ik_state()
    cam = state.camera
    cam.ortho = ortho
    cam.orbit(0.7, 0.3)
    points = state.poses()[0][1]
    for p in points[::5]:
        px = cam.project(p, *SIZE)
        assert np.allclose(cam.on_plane(*px, *SIZE, p), p, atol=1e-9)
        origin, direction = cam.ray(*px, *SIZE)
        assert np.allclose(cam.project(origin + 3.0 * direction, *SIZE), px, atol=1e-6)


def test_kinema_view_ik_options_are_checked_before_a_window_opens(tmp_path, capsys):
    from kinema.cli import main

    assert main(["view", "a.bvh", "b.bvh", "--ik-output", "x.bvh"]) == 2
    assert "--ik-output x.bvh: names the output of one FILE" in capsys.readouterr().err
    assert main(["view", "--ik-output", str(tmp_path / "no" / "x.bvh")]) == 2
    assert "cannot write" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["view", "--ik-radius", "0"])
    assert exc.value.code == 2


@pytest.mark.parametrize("mode", ["lines", "boxes", "capsules"])
def test_pins_the_selected_joint_and_the_chain_are_drawn_in_their_colours(mode, mesa_cache):
    pytest.importorskip("moderngl")
    from kinema.viewer.ikmode import CHAIN_COLOUR, PIN_COLOUR, SELECTED_COLOUR
    from kinema.viewer.offscreen import Offscreen

    state = ik_state(mode=mode)
    state.show_overlay = False
    feet = [joint(state, "LeftFoot"), joint(state, "RightFoot")]
    for foot in feet:
        click(state, foot)
        state.key("p")
    hand = joint(state, "RightHand")
    click(state, hand)
    at = {j: pixel(state, j) for j in [*feet, hand]}
    spine = (pixel(state, joint(state, "Spine")) + pixel(state, joint(state, "Spine1"))) / 2
    off = Offscreen(SIZE)
    try:
        image = off.render(state)
        state.key("i")  # out of IK mode: no markers
        plain = off.render(state)
    finally:
        off.release()
    for foot in feet:
        assert colour_near(image, PIN_COLOUR, at[foot]) > 15, (mode, "pin")
        assert colour_near(plain, PIN_COLOUR, at[foot]) == 0
    assert colour_near(image, SELECTED_COLOUR, at[hand]) > 15, (mode, "selected")
    assert colour_near(image, CHAIN_COLOUR, spine, radius=8) > 5, (mode, "chain")  # the chain runs down to the feet
    assert colour_near(plain, CHAIN_COLOUR, spine, radius=8) == 0
