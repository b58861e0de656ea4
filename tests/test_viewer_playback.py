"""The playback clock: frames advance by Frame Time in wall-clock time, loop, speed, range."""

import pytest

from kinema.viewer.playback import SPEEDS, Playback


def run(clock: Playback, seconds: float, tick: float) -> None:
    for _ in range(round(seconds / tick)):
        clock.advance(tick)


def test_advances_by_frame_time_not_per_loop_iteration():
    clock = Playback(100, 1 / 30)
    clock.toggle()
    # a 60 Hz render loop: two iterations per 30 fps frame
    seen = []
    for _ in range(12):
        clock.advance(1 / 60)
        seen.append(clock.frame)
    assert seen == [0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6]
    # a slow render loop (10 Hz) skips frames to keep to wall-clock time
    fast = Playback(1000, 1 / 120)
    fast.toggle()
    run(fast, 1.0, 0.1)
    assert fast.frame == 120


def test_whole_frames_at_native_speed_fractions_otherwise():
    clock = Playback(100, 0.1)
    clock.toggle()
    clock.advance(0.25)
    assert clock.frame == 2 and clock.shown == 2.0
    clock.speed = 0.5
    clock.advance(0.1)
    assert clock.shown == pytest.approx(3.0)
    clock.advance(0.05)
    assert clock.shown == pytest.approx(3.25)


def test_loops_after_last_frame_and_stops_without_loop():
    clock = Playback(10, 0.1)
    clock.toggle()
    clock.advance(0.95)
    assert clock.frame == 9
    clock.advance(0.1)
    assert clock.frame == 0 and clock.playing
    clock.loop = False
    clock.advance(5.0)
    assert clock.frame == 9 and not clock.playing
    clock.toggle()  # play again from the start
    assert clock.playing and clock.frame == 0


def test_paused_does_not_advance_and_space_toggles():
    clock = Playback(10, 0.1)
    clock.advance(1.0)
    assert clock.frame == 0
    clock.toggle()
    clock.advance(0.3)
    clock.toggle()
    clock.advance(0.3)
    assert clock.frame == 3


def test_speed_range_and_effect():
    clock = Playback(1000, 0.01)
    for _ in range(20):
        clock.faster()
    assert clock.speed == 4.0 == SPEEDS[-1]
    for _ in range(20):
        clock.slower()
    assert clock.speed == pytest.approx(0.1)
    clock.speed = 2.0
    clock.toggle()
    clock.advance(0.5)
    assert clock.frame == 100


def test_steps_home_end_and_range():
    clock = Playback(50, 0.1)
    clock.step(1)
    assert clock.frame == 1
    clock.step(10)
    assert clock.frame == 11
    clock.step(-20)
    assert clock.frame == 41  # wraps when looping
    clock.end_frame()
    assert clock.frame == 49
    clock.home()
    assert clock.frame == 0
    clock.set_range(10, 19)
    assert clock.frame == 10
    clock.toggle()
    clock.advance(1.05)
    assert clock.frame == 10  # 10 frames of the range, then back to its start
    clock.loop = False
    clock.step(100)
    assert clock.frame == 19
