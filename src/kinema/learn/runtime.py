"""Driving a trained phase-functioned network, one frame at a time, in NumPy.

Each frame (:meth:`PFNNController.step`), as in the paper's runtime:

1. The user's input (a desired ground velocity and facing) moves a
   :class:`kinema.synthesis.controller.TrajectorySpring` kept at the character; its predicted
   positions and headings at the future samples are the *desired* trajectory.
2. The future the network predicted last frame is blended toward it, sample ``k`` of ``K`` by
   ``1 - (1 - k / K) ** bias``: the near future stays the character's, the far future is the
   user's (the paper's trajectory blending).
3. The input is that trajectory with the last second of the character's own ground frames,
   seen from its ground frame now, and the pose the network gave last frame (its joint positions,
   with ``smooth`` < 1, mixed with the ones before moved on by its velocities); the network (NumPy,
   :meth:`.model.Model.predict`) gives this frame's pose, its root motion, phase rate, contacts
   and its future.
4. The pose is shown (local rotations from 6D, the roots at their predicted positions, other
   joints at their offsets), and the ground frame and phase are integrated to the next frame,
   scaled by how much the user asks to stand (the paper's runtime: a stand amount ``s`` that
   follows whether the desired speed is under :data:`.phase.STANDING_SPEED`, the root moving by
   ``(1 - s) ** 0.25`` of the network's motion and the phase by ``0.1 + 0.9`` times that), so a
   character asked to stand stops and its phase nearly halts.

Sequential by nature (each frame continues the last): a loop over frames, each whole-array over joints.
Positions are file units in the world, metres in the network's data (:mod:`.data`).
"""

from __future__ import annotations

import math

import numpy as np

from ..body.ground import ground_axes, to_heading_frame, wrap_angle, yaw_quat
from ..editing.root import move_roots
from ..editing.sampling import decode, encode
from ..motion import Motion
from ..rotations import matrix_from_sixd, quat_from_matrix, quat_rotate
from ..synthesis.controller import TrajectorySpring
from ..synthesis.features import trajectory_columns
from .data import FUTURE, SAMPLE_TIME, TRAJECTORY, groups
from .model import Model
from .phase import STANDING_SPEED

BIAS = 2.0  # the trajectory blend's exponent: larger follows the user sooner
# The share of the network's joint positions in those fed back (and the roots shown); the rest is the last ones
# moved on by the predicted velocities (the paper's runtime mixes half and half). Trained frame by frame (six
# GAMES-105 clips, 1.5 min) it was no clear gain; with rollouts (LaFAN1's walk, 12 min, the 60 s test script)
# 0.4 against 1: velocity error 0.123 against 0.142 m/s, the largest root step 0.013 against 0.031 m (the
# network's hips jump when the input turns sharply), peak joint speed 1.05 against 1.44x the clips', idle
# jitter 0.148 against 0.159 m/s, skating 0.153 against 0.172; 0.3 steps less (0.007 m, on the benchmark's
# control) but stands less still (0.141 against 0.105 m/s), 0.5 steps more (0.017 m).
SMOOTH = 0.4
# Seconds foot locking fades in and out around a contact. On bench_pfnn.py's control (the 12 min LaFAN1 model)
# kinema.ik.foot_lock's 0.2 left skating 3.3% but moved a leg 1.22x faster than the clips; 0.3: 1.9%, 1.16x.
LOCK_BLEND = 0.3
STAND_HALFLIFE = 0.2  # seconds: the stand amount's half-life toward whether the user asks to stand


class PFNNController:
    """A trained model driven frame by frame (see the module's description). ``place`` and ``heading``
    are where the character's ground frame starts; velocities in :meth:`step` are file units per
    second in the world, headings radians."""

    def __init__(
        self,
        model: Model,
        *,
        place: np.ndarray | None = None,
        heading: float = 0.0,
        bias: float = BIAS,
        smooth: float = SMOOTH,
        velocity_halflife: float = 0.27,
        rotation_halflife: float = 0.27,
    ) -> None:
        self.model, self.bias, self.smooth = model, float(bias), float(smooth)
        self.dt = model.frame_time
        self.up = model.up
        self.place = np.zeros(3) if place is None else np.array(place, dtype=np.float64)
        self.heading = float(heading)
        self.phase = float(model.start_phase)
        self.spring = TrajectorySpring(self.place, heading, velocity_halflife, rotation_halflife)
        j = model.skeleton.num_joints
        xi = groups(model.input_layout)
        self._in, self._out = xi, groups(model.output_layout)
        if model.start_pose is not None:  # metres and m/s, in the ground frame
            start = np.asarray(model.start_pose, dtype=np.float64).reshape(2, j, 3)
            self.positions, self.velocities = start[0].copy(), start[1].copy()
        else:
            self.positions = model.norm.x_mean[xi["joint_position"]].reshape(j, 3).copy()
            self.velocities = np.zeros((j, 3))
        self.contacts = np.zeros(2)
        self.stand = 1.0  # how much the user asks to stand, 0 to 1 (it starts standing)
        self._last_heading, self._last_shift = self.heading, np.zeros(3)
        self.shown_place, self.shown_heading = self.place.copy(), self.heading  # the frame made last
        self.ground_velocity = np.zeros(3)  # file units per second, the world
        self.stride = int(round(SAMPLE_TIME * model.fps))
        back = int(-TRAJECTORY[0]) * self.stride
        self.past_place = np.repeat(self.place[None], back, axis=0)  # the last second's ground frames, oldest first
        self.past_heading = np.full(back, self.heading)
        self.future_times = FUTURE * SAMPLE_TIME
        self.future_place = self.place + np.zeros((len(FUTURE), 3))  # the network's last predicted future (world)
        self.future_heading = np.full(len(FUTURE), self.heading)
        q, t = decode(model.template)
        self.rest_trans = t[0]
        self.quats, self.trans = q[0], t[0].copy()

    # -- the trajectory ---------------------------------------------------------------------------
    def blended_future(self, desired_velocity: np.ndarray, desired_heading: float) -> tuple[np.ndarray, np.ndarray]:
        """The future samples' world positions ``(K, 3)`` and headings ``(K,)``: the network's blended
        toward the spring's (see the module's description)."""
        want_p, want_h = self.spring.predict(desired_velocity, desired_heading, self.future_times)
        k = np.arange(1, len(FUTURE) + 1) / len(FUTURE)
        share = 1.0 - (1.0 - k) ** self.bias
        place = self.future_place + share[:, None] * (want_p - self.future_place)
        heading = self.future_heading + share * wrap_angle(want_h - self.future_heading)
        return place, heading

    def _input(self, future_place: np.ndarray, future_heading: np.ndarray) -> np.ndarray:
        picks = self.stride * TRAJECTORY[TRAJECTORY < 0]  # frames back, negative
        place = np.concatenate([self.past_place[picks], self.place[None], future_place])
        heading = np.concatenate([self.past_heading[picks], [self.heading], future_heading])
        mpu = self.model.metres_per_unit
        local = to_heading_frame((place - self.place)[None], np.array([self.heading]), self.up)[0] * mpu
        traj = trajectory_columns(local, heading - self.heading, self.up)
        return np.concatenate([traj, self.positions.reshape(-1), self.velocities.reshape(-1)])

    # -- one frame ----------------------------------------------------------------------------------
    def step(self, desired_velocity: np.ndarray, desired_heading: float) -> None:
        """Make the frame at the current ground frame, then move the ground frame and phase on by one frame."""
        model, dt, up = self.model, self.dt, self.up
        vd = np.asarray(desired_velocity, dtype=np.float64)
        self.spring.position = self.place.copy()  # the spring starts from the character every frame
        future_place, future_heading = self.blended_future(vd, desired_heading)
        y = model.predict(self._input(future_place, future_heading), self.phase)
        o, j, mpu = self._out, model.skeleton.num_joints, model.metres_per_unit
        predicted = y[o["joint_position"]].reshape(j, 3)
        self.velocities = y[o["joint_velocity"]].reshape(j, 3)
        # fed back: the network's positions mixed with the last ones moved on by the velocities (the paper's
        # runtime), both in this frame's ground frame
        moved = quat_rotate(yaw_quat(self._last_heading - self.heading, up.vector), self.positions) + self._last_shift
        moved = moved + self.velocities * dt
        self.positions = self.smooth * predicted + (1.0 - self.smooth) * moved
        self.contacts = np.clip(y[o["contacts"]], 0.0, 1.0)
        quats = quat_from_matrix(matrix_from_sixd(y[o["joint_rotation"]].reshape(j, 6)))
        trans = self.rest_trans.copy()
        roots = model.skeleton.roots
        trans[roots] = self.positions[roots] / mpu
        self.quats, self.trans = quats, trans
        self.shown_place, self.shown_heading = self.place.copy(), self.heading
        # the network's future, from this frame, in the world
        fut = y[o["trajectory_position"]].reshape(-1, 2)
        fut_dir = y[o["trajectory_direction"]].reshape(-1, 2)
        forward, left = ground_axes(up)
        turn = yaw_quat(self.heading, up.vector)
        self.future_place = self.place + quat_rotate(turn, fut[:, :1] * forward + fut[:, 1:] * left) / mpu
        self.future_heading = self.heading + np.arctan2(fut_dir[:, 1], fut_dir[:, 0])
        # move on: the ground frame by its predicted velocity and turn, the phase by its rate
        asked = float(np.linalg.norm(vd) * mpu < STANDING_SPEED)
        self.stand += (asked - self.stand) * (1.0 - 0.5 ** (dt / STAND_HALFLIFE))
        moving = (1.0 - self.stand) ** 0.25
        v = y[o["root_velocity"]] * moving
        self.past_place = np.concatenate([self.past_place[1:], self.place[None]])
        self.past_heading = np.concatenate([self.past_heading[1:], [self.heading]])
        self._last_heading = self.heading
        self.ground_velocity = quat_rotate(turn, v[0] * forward + v[1] * left) / mpu
        self.place = self.place + self.ground_velocity * dt
        self.heading += float(y[o["root_turn"]][0]) * moving * dt
        self._last_shift = (
            to_heading_frame((self.shown_place - self.place)[None], np.array([self.heading]), up)[0] * mpu
        )  # the last ground frame's origin seen from the new one (metres)
        rate = max(float(y[o["phase_rate"]][0]), 0.0) * (0.1 + 0.9 * moving)
        self.phase = float((self.phase + rate * dt) % (2 * math.pi))
        self.spring.update(vd, desired_heading, dt)

    # -- what kinema play shows (kinema.synthesis.controller.Character) ------------------------------
    @property
    def reference(self) -> Model:
        return self.model

    def desired_trajectory(self, desired_velocity: np.ndarray, desired_heading: float) -> tuple[np.ndarray, np.ndarray]:
        """The spring's predicted positions ``(K + 1, 3)`` and headings from the character, now to the last sample."""
        self.spring.position = self.place.copy()
        times = np.concatenate([[0.0], self.future_times])
        return self.spring.predict(np.asarray(desired_velocity, dtype=np.float64), desired_heading, times)

    def predicted_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """The future the network gave last frame, from the character: positions ``(K + 1, 3)`` and headings."""
        return (
            np.concatenate([self.place[None], self.future_place]),
            np.concatenate([[self.heading], self.future_heading]),
        )

    def status(self) -> str:
        left, right = self.contacts
        return f"pfnn   phase {self.phase:.2f}   standing {self.stand:.2f}   contacts {left:.0f} {right:.0f}"

    def world_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The local transforms ``(J, 4)``, ``(J, 3)`` of the frame made last, its roots in the world."""
        q, t = move_roots(
            self.quats[None],
            self.trans[None],
            self.model.skeleton.roots,
            self.shown_heading,
            np.zeros(3),
            self.shown_place,
            self.up.vector,
        )
        return q[0], t[0]


def motion_of(model: Model, quats: np.ndarray, trans: np.ndarray) -> Motion:
    """A motion of the model's skeleton and rate from local transforms ``(F, J, ...)`` in the world."""
    return encode(model.template, quats, trans, model.frame_time)


def synthesize(model: Model, control, *, bias: float = BIAS, smooth: float = SMOOTH, foot_lock: bool = False):  # noqa: ANN001, ANN201
    """The model driven by a scripted control (:class:`kinema.synthesis.Control`), from the ground's origin
    facing the first key's facing, as :func:`kinema.synthesis.synthesize` drives motion matching: the
    same frames (``round(duration * fps)``), the same report (:meth:`kinema.synthesis.Synthesis.summary`,
    method ``pfnn``). Deterministic given the model. Sequential by nature (a loop over frames).
    ``foot_lock`` holds the feet still afterwards (:func:`kinema.ik.foot_lock`) during the contacts the
    network gave (above one half), not contacts detected in the motion."""
    from ..body.ground import from_ground_coordinates
    from ..synthesis.control import sample_control
    from ..synthesis.report import Synthesis

    control, velocity, facing = sample_control(control, model)
    frames = len(facing)
    world_velocity = from_ground_coordinates(velocity, model.up) / model.metres_per_unit
    heading = np.radians(facing)
    ctrl = PFNNController(model, heading=float(heading[0]), bias=bias, smooth=smooth)
    j = model.skeleton.num_joints
    quats, trans = np.empty((frames, j, 4)), np.empty((frames, j, 3))
    contacts = np.empty((frames, 2))
    for f in range(frames):  # sequential: each frame continues the last
        ctrl.step(world_velocity[f], float(heading[f]))
        quats[f], trans[f] = ctrl.world_pose()
        contacts[f] = ctrl.contacts
    motion = motion_of(model, quats, trans)
    if foot_lock:
        motion = _locked(model, motion, contacts > 0.5)
    return Synthesis(model, control, motion, np.full(frames, -1), method="pfnn")


def _locked(model: Model, motion: Motion, contact: np.ndarray, blend: float = LOCK_BLEND) -> Motion:
    """``motion`` with the feet held during the network's contacts ``(F, 2)`` (kinema.ik.foot_lock)."""
    from ..ik import foot_lock
    from ..ik.contacts import Contacts, planted_levels

    names = model.skeleton.names
    joints = model.roles
    touching = tuple(joints.get(f"{side}_toe", joints[f"{side}_foot"]) for side in ("left", "right"))
    index = [names.index(n) for n in touching]
    up = model.up
    heights = motion.world().positions[:, index] @ up.vector
    levels = planted_levels(heights, contact)
    found = Contacts(touching, contact, levels, up, model.metres_per_unit, 0.05, 0.4, 0.1, 0.03, tuple(index))
    feet = [joints["left_foot"], joints["right_foot"]]
    mpu = model.metres_per_unit
    return foot_lock(motion, feet=feet, contacts=found, blend=blend, up=up, metres_per_unit=mpu).motion
