"""``kinema play``: a character you steer, animated live by motion matching (:mod:`kinema.synthesis`) or
a learned controller (:mod:`kinema.learn`).

:class:`PlayState` is a :class:`~.state.ViewerState` whose one figure is driven by a
:class:`~kinema.synthesis.controller.Character` instead of a clip (a
:class:`~kinema.synthesis.MotionMatcher` over a database, or a :class:`~kinema.learn.PFNNController`
of a trained model): W A S D or the arrows (relative to the camera) set the desired velocity, Shift
runs, a gamepad's left stick does the same; the camera follows the character. The ground shows the
desired trajectory (the trajectory spring's point, yellow) and the one the character takes (the
matched clip's or the network's, blue) as arrows; the HUD what it does (the matched clip and frame
and the search time, or the phase); ``i`` shows motion matching's feature vectors.
:class:`.play_app.PlayApp` is the window.

The character steps at its frame rate (sequential by nature); the window draws as fast as it can
and shows the character between its last two frames.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property

import numpy as np

from ..body.ground import ground_axes, heading_vectors
from ..kinematics import forward_kinematics
from ..synthesis import MotionMatcher
from ..synthesis.controller import Character
from ..synthesis.database import Database
from ..synthesis.features import group_sizes
from .controls import PLAY_CONTROLS
from .scene import FOLLOW_SMOOTHING, Figure
from .state import ViewerState

DESIRED = (0.95, 0.9, 0.25)  # the trajectory spring's (yellow)
MATCHED = (0.3, 0.75, 1.0)  # the matched clip's (blue)


class PlayState(ViewerState):
    """The viewer's state with a live character: input in, motion matching, a pose to draw out."""

    def __init__(
        self,
        source: Database | Character,
        *,
        walk_speed: float | None = None,
        run_speed: float | None = None,
        size: tuple[int, int] = (1280, 720),
        mode: str = "boxes",
    ) -> None:
        """``source``: a database (steered by motion matching) or any :class:`Character`."""
        self.matcher: Character = MotionMatcher(source) if isinstance(source, Database) else source
        self.db = db = self.matcher.reference  # type: ignore[assignment]
        super().__init__(up=db.up, scale=db.metres_per_unit, mode=mode, size=size, out=lambda text: None)
        walk, run = db.typical_speeds()
        self.walk_speed = walk_speed or walk
        self.run_speed = run_speed or run
        self.held: set[str] = set()
        self.shift = False
        self.stick = np.zeros(2)  # a gamepad's left stick (x right, y down), set by the window
        self.poll: Callable[[], None] | None = None
        self.show_features = False
        self.show_timeline = False
        self.controls = PLAY_CONTROLS
        self.frames = 0  # frames synthesized
        self._clock = 0.0
        self.desired_velocity = np.zeros(3)  # file units per second
        self.desired_heading = 0.0
        figure = Figure(db.template, "character", up=db.up, scale=db.metres_per_unit)
        self.lift = np.array([0.0, -db.floor * db.metres_per_unit, 0.0])  # the database's floor at y = 0
        self._pose = self._previous = self._points()
        self._lean = np.median(self._pose, axis=0) - self.standing()  # the body's middle from its ground frame
        self.set_figures([figure])
        self.animated = True

    # -- the character -----------------------------------------------------------------------------
    def _points(self) -> np.ndarray:
        """The character's joints and End Sites ``(N, 3)`` now, in display space."""
        q, t = self.matcher.world_pose()
        skel = self.db.skeleton
        pose = forward_kinematics(skel.parents, q, t, end_parents=skel.end_parents, end_offsets=skel.end_offsets)
        return self._display(pose.points())

    def _display(self, points: np.ndarray) -> np.ndarray:
        """Database world points ``(..., 3)`` in display space (metres, Y up, the floor at 0)."""
        return points @ self._matrix.T + self.lift

    @cached_property
    def _matrix(self) -> np.ndarray:
        """Database world directions ``(3, 3)`` to display space: scaled, and the database's up turned to Y."""
        return self.db.metres_per_unit * self.db.up.rotation_to("y")

    @property
    def playing(self) -> bool:
        return bool(self.figures)  # the character moves by itself: draw continuously

    def poses(self) -> list[tuple[Figure, np.ndarray]]:
        fraction = min(max(self._clock / self.db.frame_time, 0.0), 1.0)
        return [(self.figures[0], self._previous + (self._pose - self._previous) * fraction)]

    def anchor(self) -> np.ndarray:
        """Where the character is: its ground frame, raised to the middle of its body.

        The camera moves with it. The ground frame moves smoothly by construction; how far the
        body's middle is from it (about the hip height, sideways too for a character read with
        another up axis than its clips' own, which turns about its ground frame) is smoothed over
        :data:`FOLLOW_SMOOTHING` seconds, so steps do not shake the camera and it does not lag.
        """
        return self.standing() + self._lean

    def standing(self) -> np.ndarray:
        """Where the character stands: its ground frame ``(3,)``, in display space."""
        return self._display(self.matcher.place)

    def home_camera(self) -> None:
        cam = self.camera
        cam.ortho = False
        cam.elevation = math.radians(28.0)  # from above enough to see the trajectories on the ground
        fig = self.figures[0]
        points = np.concatenate([self._pose, self.anchor()[None]])
        reach = np.r_[np.full(len(self._pose), fig.reach), self._reach]
        cam.fit(points, self.aspect, margin=1.3, radius=reach)
        cam.set_home()
        self._home_anchor = self._anchor = self.anchor()

    @cached_property
    def _reach(self) -> float:
        """How far (display metres) any pose of the database (or the first pose shown) reaches from the middle of
        its body (1 m at least), End Sites and what is drawn around the joints included."""
        db, skel = self.db, self.db.skeleton
        if isinstance(db, Database):
            quats, trans = db.quats, db.trans
        else:
            q, t = self.matcher.world_pose()
            quats, trans = q[None], t[None] - self.matcher.place
        ends = {"end_parents": skel.end_parents, "end_offsets": skel.end_offsets}
        pose = forward_kinematics(skel.parents, quats, trans, **ends)
        rows = pose.points() @ self._matrix.T
        middle = np.median(pose.positions @ self._matrix.T, axis=1, keepdims=True)
        return max(1.0, float(np.linalg.norm(rows - middle, axis=-1).max()) + self.figures[0].reach)

    # -- input ---------------------------------------------------------------------------------------
    def hold(self, name: str, down: bool) -> None:
        """A movement key went down or up (``w``, ``a``, ``s``, ``d``, ``up``, ``left``, ``down``, ``right``)."""
        if down:
            self.held.add(name)
        else:
            self.held.discard(name)

    def key(self, name: str, *, shift: bool = False, ctrl: bool = False) -> bool:
        if name == "i":
            self.show_features = not self.show_features
            return True
        if name in ("space", "left", "right", "home", "end", "[", "]", "b", "e", "x", "tab", "o", "f", "t", "j", "k"):
            return False  # the clip viewer's playback keys mean nothing here
        return super().key(name, shift=shift, ctrl=ctrl)

    def steering(self) -> tuple[float, float]:
        """The input as (right, away) on the ground from the camera, each in [-1, 1]."""
        right = float("d" in self.held or "right" in self.held) - float("a" in self.held or "left" in self.held)
        away = float("w" in self.held or "up" in self.held) - float("s" in self.held or "down" in self.held)
        length = math.hypot(right, away)
        if length > 1:
            right, away = right / length, away / length
        if length == 0 and np.linalg.norm(self.stick) > 0.2:  # a dead zone around the stick's centre
            stick = self.stick * min(1.0, float(np.linalg.norm(self.stick))) / float(np.linalg.norm(self.stick))
            right, away = float(stick[0]), float(-stick[1])
        return right, away

    def desired(self) -> tuple[np.ndarray, float]:
        """The desired velocity (file units per second, the database's world) and heading (radians)."""
        right, away = self.steering()
        cam = self.camera
        forward = np.array([-math.sin(cam.azimuth), 0.0, -math.cos(cam.azimuth)])  # from the eye, on the ground
        direction = away * forward + right * cam.right
        amount = float(np.linalg.norm(direction))
        if amount < 1e-6:
            return np.zeros(3), self.desired_heading
        speed = (self.run_speed if self.shift else self.walk_speed) * min(amount, 1.0)
        world = self.db.up.rotation_to("y").T @ (direction / amount)  # display directions back to the file's
        fwd, left = ground_axes(self.db.up)
        heading = math.atan2(float(world @ left), float(world @ fwd))
        return world * speed / self.db.metres_per_unit, heading

    # -- time ------------------------------------------------------------------------------------------
    def tick(self, seconds: float) -> None:
        """Let wall-clock time pass: step the matcher at the database's rate; the camera follows."""
        if self.poll is not None:
            self.poll()
        dt = self.db.frame_time
        self._clock += min(seconds, 0.25)  # a stall (a window drag) does not make the character run off
        while self._clock >= dt:
            self._clock -= dt
            self.desired_velocity, self.desired_heading = self.desired()
            self.matcher.step(self.desired_velocity, self.desired_heading)
            self.frames += 1
            self._previous, self._pose = self._pose, self._points()
        follow = 1.0 - math.exp(-min(seconds, 0.25) / FOLLOW_SMOOTHING)  # the same smoothing at any frame rate
        self._lean += follow * (np.median(self._pose, axis=0) - self.standing() - self._lean)
        self.move_camera()

    # -- what is drawn ---------------------------------------------------------------------------------
    def scene_lines(self) -> np.ndarray:
        """The desired and the matched trajectory as arrows on the ground (vertex pairs, display space)."""
        m = self.matcher
        lines = []
        for (positions, headings), colour in (
            (m.desired_trajectory(self.desired_velocity, self.desired_heading), DESIRED),
            (m.predicted_trajectory(), MATCHED),
        ):
            pts = self._display(positions)
            pts[:, 1] = 0.01
            facing = heading_vectors(headings, self.db.up) @ self.db.up.rotation_to("y").T
            for a, b in zip(pts[:-1], pts[1:]):
                lines += [(a, colour), (b, colour)]
            for p, f in zip(pts, facing):  # an arrow head along each sample's facing
                tip = p + 0.25 * f
                side = np.cross([0.0, 1.0, 0.0], f)
                lines += [(p, colour), (tip, colour)]
                lines += [(tip, colour), (tip - 0.08 * f + 0.05 * side, colour)]
                lines += [(tip, colour), (tip - 0.08 * f - 0.05 * side, colour)]
        out = np.empty((len(lines), 6), np.float32)
        for k, (p, c) in enumerate(lines):
            out[k, :3], out[k, 3:] = p, c
        return out

    def status_lines(self, fps: float | None = None, *, interactive: bool = True) -> list[str]:
        db, m = self.db, self.matcher
        speed = float(np.linalg.norm(m.ground_velocity)) * db.metres_per_unit
        lines = [
            m.status(),
            f"speed {speed:.2f} m/s   asked {np.linalg.norm(self.desired_velocity) * db.metres_per_unit:.2f} m/s"
            + ("   running" if self.shift else "")
            + (f"   {fps:.0f} fps" if fps else ""),
            "W A S D / arrows to walk, Shift to run, i features, ? help",
        ]
        if self.show_features and isinstance(self.matcher, MotionMatcher):
            lines += self.feature_lines(self.matcher)
        return lines

    def feature_lines(self, m: MotionMatcher) -> list[str]:
        """The last query and the matched row's features, group by group (normalised)."""
        db = m.db
        out, start = [], 0
        for group, size in group_sizes(db.horizons).items():
            q = m.last_query[start : start + size]
            f = db.features[m.row][start : start + size]
            out.append(f"{group:22s} query {np.array2string(q, precision=2, suppress_small=True)}")
            out.append(f"{'':22s} match {np.array2string(f, precision=2, suppress_small=True)}")
            start += size
        return out
