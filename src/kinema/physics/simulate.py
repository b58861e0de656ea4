"""Simulating the character: stable PD tracking of a clip, the root's "hand of god", standing balance.

:func:`track` steps MuJoCo at the character's timestep (600 Hz by default) and computes the
stable PD torques at every physics step (control at 600 Hz), toward the reference at that
instant: the clip's ``qpos`` (:mod:`.qpos`) interpolated between its frames (linearly, the
roots' orientations by slerp; the clip itself runs at its own rate, e.g. 30 Hz), held at the
last frame past the clip's end, with velocities by finite differences
(:func:`~kinema.physics.dynamics.finite_differences`, low-passed at ``cutoff`` Hz). Frames
whose geometry goes under the ground are raised out of it for tracking (a foot pressed into
the floor would push the character up); errors are measured against the clip as it is.

**Stable PD** (Tan, Liu and Turk, "Stable proportional-derivative controllers", IEEE CG&A
2011): each degree of freedom's torque is
``tau = -kp (q + dt qdot - qref) - kd (qdot + dt qddot - qdotref)``, the position error taken
one step ahead and the damping on the next step's velocity. MuJoCo's Euler integrator treats
joint damping implicitly (it solves ``(M + dt D) qddot = ...``), so the simulated model's joint
damping is set to ``kd`` and the motors apply the rest, ``-kp (q + dt qdot - qref) + kd qdotref``:
together exactly the stable PD torque, with the same step's contact forces in ``qddot`` (Tan
et al. leave them out). The motors clip at the character's ``torque_limit``; the implicit
damping is not clipped. **Feed-forward**: the joint torques the clip needs by inverse dynamics
(:func:`~kinema.physics.dynamics.plausibility`, the ground's share taken out) are added, so the
legs carry the body rather than the feedback's errors.

**Assistance** (``assist="root"``): the same stable PD on the root's free joint toward the
reference root (force in the world, torque in the root's frame; ``kp = M w^2``,
``kd = 2 zeta M w`` with ``M`` the body's mass for the translation and its inertia about the
root, in the rest pose, for the rotation; ``w`` as the joints' unless ``assist_frequency``),
plus the inverse dynamics' root residual as feed-forward: the "hand of god" of course labs.
Where the body hangs from a root that does not carry it (Bandai-Namco's ``joint_Root`` on the
floor, the hips below it with position channels: :func:`kinema.body.roles.body_joint`), the
slides down to the body joint are the hand of god's too: their stable PD acts unclipped, as an
applied force, not through their human-scale motors (a force between the floor joint and the
hips, inside the body: the assistance reported is still the root's, which holds the floor joint
against it). Its force and torque are reported (mean and peak).

**Balance** (``assist="none"``): no external force. A horizontal virtual force at the centre of
mass, ``F = kp (c_ref - c) - kd v`` (``kp = M (2 pi f_b)^2``, ``kd = 2 M (2 pi f_b)``, ``f_b =
balance_frequency``), and a torque turning the root towards the reference's orientation (twice
that frequency, the body's inertia), are realized through the legs whose feet touch the ground
by the Jacobian transpose at each foot's contact point (``tau = -J^T (F, T) / n`` on the joints
from the root to that foot), on top of the stable PD tracking and its feed-forward, at every
physics step. It keeps a standing character up and takes the pushes
its feet can take (no stepping: a push beyond them is reported as a fall).

A push (``Push(time, force)``, newtons in the file's axes) acts on the root body's centre of
mass for ``PUSH_SECONDS``. The character **falls** when its centre of mass sinks below half
the reference's height or its root tilts more than 60 degrees from the reference's orientation;
the report says when (the first such output frame).

**Instability.** When MuJoCo finds a NaN, infinite or huge position, velocity or acceleration it
resets its state (the character would jump to the origin); :func:`track` then stops with a
:class:`~kinema.errors.PhysicsError` saying when and at which joint. MuJoCo also reports it through
its own warning handler, by default printed and appended to ``MUJOCO_LOG.TXT`` in the current
directory; kinema leaves that handler alone (``mujoco.set_mju_user_warning`` is the caller's).

The physics loop is sequential (each step needs the last); the reference, the errors and the
output motion are computed for whole arrays.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..body.roles import body_joint
from ..errors import PhysicsError
from ..kinematics import forward_kinematics
from ..motion import Motion
from ..rotations import matrix_from_quat, quat_inv, quat_mul, slerp
from .character import Character
from .controls import ControlRecord, output_steps, skeleton_text
from .dof import ancestry
from .dynamics import centre_of_mass, copy_model, finite_differences, plausibility
from .export import build_model, mjcf, require_mujoco
from .qpos import local_from_qpos, motion_from_qpos, qpos_from_motion

PUSH_SECONDS = 0.1
ASSISTS = ("root", "none")
_FALL_HEIGHT = 0.5  # of the reference's centre-of-mass height
_FALL_TILT = np.radians(60.0)
_CHUNK = 600  # physics steps whose reference is interpolated at once
_BAD_STATE = {"mjWARN_BADQPOS": "position", "mjWARN_BADQVEL": "velocity", "mjWARN_BADQACC": "acceleration"}


@dataclass(frozen=True)
class Push:
    """A force of ``force`` newtons (file axes) on the root body from ``time`` seconds for ``PUSH_SECONDS``."""

    time: float
    force: np.ndarray


@dataclass(frozen=True)
class Tracking:
    """What :func:`track` did: the simulated motion and how far it was from the reference."""

    character: Character
    motion: Motion  # the simulated motion, on the reference's skeleton, at the reference's frame rate
    qpos: np.ndarray  # (frames, nq) simulated, at the output frames
    joint_error: np.ndarray  # (frames, J) metres: simulated joint position minus the reference's
    root_error: np.ndarray  # (frames,) metres
    root_angle_error: np.ndarray  # (frames,) radians
    assist_force: np.ndarray  # (frames,) newtons: the hand of god's force magnitude (0 without)
    assist_torque: np.ndarray  # (frames,) newton-metres
    fell: bool
    fall_time: float | None
    seconds: float  # simulated
    wall: float  # wall-clock seconds the simulation loop took
    steps: int
    assist: str
    pushes: tuple[Push, ...] = ()
    controls: ControlRecord | None = None  # with save_controls: the run as replayable controls
    peak_torque: np.ndarray | None = None  # (dofs,) with save_controls: the largest |motor torque| per dof
    peak_passive: np.ndarray | None = None  # (dofs,) and of the joints' own damping (passive)

    @property
    def real_time_ratio(self) -> float:
        """Simulated seconds per wall-clock second (above 1: faster than real time)."""
        return self.seconds / self.wall if self.wall > 0 else float("inf")

    def summary(self) -> dict:
        """The report as plain data (JSON-ready): tracking errors in centimetres."""
        c = self.character
        per_joint = self.joint_error.mean(axis=0) * 100 if len(self.joint_error) else np.zeros(c.skeleton.num_joints)
        return {
            "assist": self.assist,
            "seconds": self.seconds,
            "frames": int(len(self.qpos)),
            "fps": self.motion.fps,
            "physics_hz": 1.0 / c.timestep,
            "control_hz": 1.0 / c.timestep,
            "reference_hz": self.motion.fps,
            "steps": self.steps,
            "wall_seconds": self.wall,
            "real_time_ratio": self.real_time_ratio,
            "mean_joint_error_cm": float(self.joint_error.mean() * 100) if self.joint_error.size else 0.0,
            "max_joint_error_cm": float(self.joint_error.max() * 100) if self.joint_error.size else 0.0,
            "joint_error_cm": {n: float(e) for n, e in zip(c.skeleton.names, per_joint)},
            "root_error_cm": {
                "mean": float(self.root_error.mean() * 100) if len(self.root_error) else 0.0,
                "max": float(self.root_error.max() * 100) if len(self.root_error) else 0.0,
            },
            "root_angle_error_deg": {
                "mean": float(np.degrees(self.root_angle_error.mean())) if len(self.root_angle_error) else 0.0,
                "max": float(np.degrees(self.root_angle_error.max())) if len(self.root_angle_error) else 0.0,
            },
            "assist_force_n": _stats(self.assist_force),
            "assist_torque_nm": _stats(self.assist_torque),
            "assist_force_bw": _stats(self.assist_force / c.weight),
            "fell": self.fell,
            "fall_time": self.fall_time,
            "pushes": [{"time": p.time, "force_n": [float(x) for x in p.force]} for p in self.pushes],
            "body_mass_kg": c.total_mass,
            "metres_per_unit": c.metres_per_unit,
            "up_axis": c.up.name,
        } | _torque_report(c, self.peak_torque, self.peak_passive)


def _torque_report(c: Character, actuator: np.ndarray | None, passive: np.ndarray | None) -> dict:
    """Peak torques per dof (N m; N for a slide) beside the limits, when they were recorded."""
    if actuator is None or passive is None:
        return {}
    names = c.dof_names()
    return {
        "peak_torque_nm": {n: float(v) for n, v in zip(names, actuator)},
        "peak_passive_torque_nm": {n: float(v) for n, v in zip(names, passive)},
        "torque_limit_nm": {n: float(v) for n, v in zip(names, c.torque_limit)},
        "peak_torque_fraction_of_limit": float(np.max(actuator / c.torque_limit)) if len(names) else 0.0,
    }


def _stats(x: np.ndarray) -> dict:
    return {"mean": float(x.mean()) if len(x) else 0.0, "peak": float(x.max()) if len(x) else 0.0}


class _Reference:
    """The reference ``qpos``/``qvel`` at any time: frames interpolated, the last one held past the end."""

    def __init__(self, character: Character, motion: Motion, cutoff: float | None, model: Any) -> None:
        self.c = character
        self.q = qpos_from_motion(character, motion)
        first = plausibility(character, motion, cutoff=cutoff, model=model)
        # feet the clip puts under the ground would be pressed into it: the reference is raised out of it
        self.lift = np.maximum(character.ground - first.lowest_point, 0.0)
        for a in character.root_qpos.values():
            self.q[:, a + 2] += self.lift
        self.v, _ = finite_differences(character, self.q, motion.frame_time, cutoff)
        self.ff = plausibility(character, motion, cutoff=cutoff, model=model, qpos=self.q).generalized
        # past the clip's end the last frame is held still: its static torques
        still = np.repeat(self.q[-1:], 3, axis=0)
        self.ff_still = plausibility(character, motion[:3], cutoff=None, model=model, qpos=still).generalized[1]
        self.com = centre_of_mass(character, self.q)
        self.fps = motion.fps
        self.frames = motion.num_frames
        self.quats = [(a + 3, a + 7) for a in character.root_qpos.values()]

    def at(self, times: np.ndarray, clip: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``qpos``, ``qvel``, feed-forward generalized forces and centre of mass at ``times``; ``clip``: the
        clip's own root height (not raised out of the ground)."""
        u = np.clip(np.asarray(times, dtype=np.float64) * self.fps, 0, self.frames - 1)
        i0 = np.minimum(np.floor(u).astype(np.int64), max(self.frames - 2, 0))
        i1 = np.minimum(i0 + 1, self.frames - 1)
        w = (u - i0)[:, None]
        q = self.q[i0] * (1 - w) + self.q[i1] * w
        for a, b in self.quats:
            q[:, a:b] = slerp(self.q[i0, a:b], self.q[i1, a:b], w[:, 0])
        if clip:
            for a in self.c.root_qpos.values():
                q[:, a + 2] -= self.lift[i0] * (1 - w[:, 0]) + self.lift[i1] * w[:, 0]
        v = self.v[i0] * (1 - w) + self.v[i1] * w
        ff = self.ff[i0] * (1 - w) + self.ff[i1] * w
        com = self.com[i0] * (1 - w) + self.com[i1] * w
        past = np.asarray(times) * self.fps > self.frames - 1
        v[past] = 0.0  # held still past the end
        ff[past] = self.ff_still
        return q, v, ff, com


def _body_ids(model: Any, names: list[str]) -> np.ndarray:
    mujoco = require_mujoco()
    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names], np.int64)


def _root_gains(c: Character, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and damping of a root's six dofs for the hand of god: the body's mass for the
    translation, its inertia about the root in the rest pose (trace / 3) for the rotation."""
    stiff = np.array([c.total_mass] * 3 + [c.body_inertia] * 3)
    return stiff * omega**2, 2 * c.damping_ratio * stiff * omega


def track(
    character: Character,
    motion: Motion,
    *,
    assist: str = "root",
    seconds: float | None = None,
    pushes: tuple[Push, ...] | list[Push] = (),
    cutoff: float | None = 8.0,
    balance_frequency: float = 1.0,
    assist_frequency: float | None = None,
    feedforward: bool = True,
    model: object | None = None,
    progress: Callable[[float], None] | None = None,
    save_controls: bool = False,
) -> Tracking:
    """Simulate ``character`` tracking ``motion`` for ``seconds`` (default: the clip's length).

    See the module's description for the controllers; ``assist`` is ``"root"`` (the hand of
    god) or ``"none"`` (balance, for standing clips). Returns the simulated motion at the
    clip's frame rate with its errors. Deterministic: the same call gives the same result.
    ``save_controls`` (``assist="none"``, no pushes: a replay applies no force but the controls)
    records the run as a :class:`~kinema.physics.controls.ControlRecord` (``Tracking.controls``)
    and the peak torques.
    """
    require_mujoco()
    c = character
    duration, pushes = _checked(c, motion, assist, seconds, pushes)
    if save_controls and (assist != "none" or pushes):
        raise PhysicsError(
            "saving the controls needs assist none and no pushes: a replay applies no force but the controls"
        )
    base = build_model(c) if model is None else model
    sim, gains, xml = _controlled_model(c, base, assist, assist_frequency)
    ref = _Reference(c, motion, cutoff, base)
    data = _start(c, sim, ref)
    steps = int(round(duration / c.timestep))
    out_steps = output_steps(steps, c.timestep, motion.fps)
    balance = _Balance(c, sim, data, balance_frequency) if assist == "none" else None
    log = _Log.empty(c, steps, data) if save_controls else None
    start = time.perf_counter()
    carried = _carrier_slides(c, motion) if assist == "root" else np.zeros(0, dtype=int)
    recorded, assisted = _simulate(
        c, sim, data, ref, gains, assist, balance, pushes, steps, out_steps, feedforward, progress, log, carried
    )
    wall = time.perf_counter() - start
    controls = (
        None
        if log is None
        else ControlRecord(
            xml,
            c.timestep,
            log.qpos[0].copy(),
            log.qvel0,
            log.ctrl,
            log.qpos,
            skeleton_text(motion),
            motion.offset_rule,
            c.up.name,
            c.metres_per_unit,
            motion.fps,
            method="stable-pd",
            assist=assist,
        )
    )
    return Tracking(
        c,
        motion_from_qpos(c, recorded, motion.frame_time, reference=motion),
        recorded,
        **_errors(c, ref, recorded, motion.fps)._asdict(),
        assist_force=np.linalg.norm(assisted[:, :3], axis=1),
        assist_torque=np.linalg.norm(assisted[:, 3:], axis=1),
        seconds=steps * c.timestep,
        wall=wall,
        steps=steps,
        assist=assist,
        pushes=pushes,
        controls=controls,
        peak_torque=None if log is None else log.actuator,
        peak_passive=None if log is None else log.passive[c.dof_qvel],
    )


@dataclass
class _Log:
    """What a run saving its controls records at every step."""

    ctrl: np.ndarray  # (steps, nu)
    qpos: np.ndarray  # (steps + 1, nq)
    qvel0: np.ndarray
    actuator: np.ndarray  # (nu,) peak |actuator force|
    passive: np.ndarray  # (nv,) peak |passive force|

    @classmethod
    def empty(cls, c: Character, steps: int, data: Any) -> _Log:
        qpos = np.empty((steps + 1, c.nq))
        qpos[0] = data.qpos
        return cls(np.empty((steps, len(c.dofs))), qpos, data.qvel.copy(), np.zeros(len(c.dofs)), np.zeros(c.nv))


def _checked(
    c: Character, motion: Motion, assist: str, seconds: float | None, pushes: tuple[Push, ...] | list[Push]
) -> tuple[float, tuple[Push, ...]]:
    """The duration to simulate and the pushes, or a :class:`PhysicsError` for an argument :func:`track` cannot use."""
    if assist not in ASSISTS:
        raise PhysicsError(f"unknown assist {assist!r}: expected one of {', '.join(ASSISTS)}")
    if motion.num_frames == 0:
        raise PhysicsError("the motion has no frames to track")
    if motion.skeleton != c.skeleton:
        raise PhysicsError("the motion's skeleton is not the character's")
    duration = motion.num_frames * motion.frame_time if seconds is None else float(seconds)
    if not (np.isfinite(duration) and duration > 0):
        raise PhysicsError(f"seconds must be a positive number, got {seconds!r}")
    for p in pushes:
        if not (np.isfinite(p.time) and p.time >= 0 and np.all(np.isfinite(p.force)) and len(p.force) == 3):
            raise PhysicsError(f"a push needs a time >= 0 and three finite force components, got {p}")
    return duration, tuple(pushes)


def _carrier_slides(c: Character, motion: Motion) -> np.ndarray:
    """Indices into ``c.dofs`` of the slides that carry the body from its root down to the body joint
    (:func:`kinema.body.roles.body_joint`): none when the root carries it, as in most rigs."""
    chain = set(c.skeleton.chain(body_joint(motion))[1:])
    return np.array([i for i, d in enumerate(c.dofs) if d.kind == "slide" and d.joint in chain], dtype=int)


def _controlled_model(
    c: Character, base: Any, assist: str, assist_frequency: float | None
) -> tuple[Any, tuple[np.ndarray, np.ndarray], str]:
    """The model to simulate, its joint damping the stable PD's ``kd`` (the implicit half), the gains
    ``(kp, kd)`` per qvel (the joints', and with ``assist="root"`` the roots' hand of god), and, without
    assistance, its MJCF (compiled from it, so a replay of that text is this model)."""
    xml = ""
    if assist == "none":
        xml = mjcf(c, joint_damping=c.kd)
        sim = require_mujoco().MjModel.from_xml_string(xml)
    else:
        sim = copy_model(base)
    sim.opt.timestep = c.timestep
    kp = np.zeros(c.nv)
    kd = np.zeros(c.nv)
    kp[c.dof_qvel] = c.kp
    kd[c.dof_qvel] = c.kd
    if assist == "root":
        frequency = c.frequency if assist_frequency is None else assist_frequency
        rkp, rkd = _root_gains(c, 2 * np.pi * frequency)
        for a in c.root_qvel.values():
            kp[a : a + 6] = rkp
            kd[a : a + 6] = rkd
    sim.dof_damping[:] = kd
    return sim, (kp, kd), xml


def _start(c: Character, sim: Any, ref: _Reference) -> Any:
    """MuJoCo's data at the reference's first frame, raised onto the ground if it starts in it."""
    mujoco = require_mujoco()
    data = mujoco.MjData(sim)
    q0, v0, _, _ = ref.at(np.array([0.0]))
    data.qpos[:] = q0[0]
    data.qvel[:] = v0[0]
    mujoco.mj_kinematics(sim, data)
    lowest = _lowest_geom(sim, data)
    if lowest < c.ground:  # start on the ground, not in it
        for a in c.root_qpos.values():
            data.qpos[a + 2] += c.ground - lowest
    mujoco.mj_forward(sim, data)
    return data


def _simulate(
    c: Character,
    sim: Any,
    data: Any,
    ref: _Reference,
    gains: tuple[np.ndarray, np.ndarray],
    assist: str,
    balance: _Balance | None,
    pushes: tuple[Push, ...],
    steps: int,
    out_steps: np.ndarray,
    feedforward: bool,
    progress: Callable[[float], None] | None,
    log: _Log | None = None,
    carried: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``steps`` physics steps of stable PD (sequential: every step needs the last) and return the
    ``qpos`` at ``out_steps`` and the root wrench ``(frames, 6)`` the hand of god applied the step before;
    ``log`` records every step's controls and state; ``carried`` (indices into the dofs): slides the hand
    of god drives (see the module's description)."""
    mujoco = require_mujoco()
    kp, kd = gains
    dt, act = c.timestep, c.dof_qvel
    root = int(c.skeleton.roots[0])
    rv, rq = c.root_qvel[root], c.root_qpos[root]
    hand = assist == "root"
    carried = np.zeros(0, dtype=int) if carried is None or not hand else carried
    slide_v = act[carried]  # their qvel (and qfrc) indices
    recorded = np.empty((len(out_steps), c.nq))
    assisted = np.zeros((len(out_steps), 6))
    root_body = int(_body_ids(sim, [c.skeleton.names[root]])[0])
    push_force = [(p.time, p.time + PUSH_SECONDS, c.rotation @ np.asarray(p.force, dtype=np.float64)) for p in pushes]
    qpred, err, applied = np.empty(c.nq), np.empty(c.nv), np.zeros(6)
    lo, hi = -c.torque_limit, c.torque_limit
    qpos, qvel, ctrl, xfrc, qfrc = data.qpos, data.qvel, data.ctrl, data.xfrc_applied, data.qfrc_applied
    integrate, difference, step = mujoco.mj_integratePos, mujoco.mj_differentiatePos, mujoco.mj_step
    bad = [data.warning[int(getattr(mujoco.mjtWarning, w))] for w in _BAD_STATE]  # MuJoCo's counts, live
    k_out, checked = 0, 0.0
    for s0 in range(0, steps, _CHUNK):
        s1 = min(s0 + _CHUNK, steps)
        q_ref, v_ref, ff, com_ref = ref.at((np.arange(s0, s1) + 1) * dt)  # targets one step ahead (Tan et al.)
        rot_ref = matrix_from_quat(q_ref[:, rq + 3 : rq + 7]) if balance is not None else None
        now = np.arange(s0, s1) * dt
        pushing = np.zeros((s1 - s0, 3))
        for a, b, f in push_force:
            pushing[(now >= a) & (now < b)] += f
        for i, s in enumerate(range(s0, s1)):
            while k_out < len(out_steps) and out_steps[k_out] == s:
                if any(b.number for b in bad):  # a bad state MuJoCo reset since the last frame
                    _check_stable(sim, data, checked, s * dt)
                checked = s * dt
                recorded[k_out] = qpos
                if hand and s:  # the last step's wrench: applied plus the implicit damping
                    assisted[k_out] = applied - kd[rv : rv + 6] * qvel[rv : rv + 6]
                k_out += 1
            qpred[:] = qpos
            integrate(sim, qpred, qvel, dt)
            difference(sim, err, 1.0, q_ref[i], qpred)  # q + dt qdot - qref, in velocity space
            tau = kd * v_ref[i] - kp * err
            if feedforward:
                tau += ff[i]
            if balance is not None:
                tau[act] += balance.torques(com_ref[i], rot_ref[i])
            ctrl[:] = np.clip(tau[act], lo, hi)
            if hand:
                qfrc[rv : rv + 6] = applied = tau[rv : rv + 6]
                if len(carried):
                    ctrl[carried] = 0.0
                    qfrc[slide_v] = tau[slide_v]
            xfrc[root_body, :3] = pushing[i]
            step(sim, data)
            if log is not None:
                log.ctrl[s] = ctrl
                log.qpos[s + 1] = qpos
                np.maximum(log.actuator, np.abs(data.actuator_force), out=log.actuator)
                np.maximum(log.passive, np.abs(data.qfrc_passive), out=log.passive)
        if progress is not None:
            progress(s1 * dt)
    _check_stable(sim, data, checked, steps * dt)
    recorded[k_out:] = qpos
    return recorded, assisted


def _check_stable(model: Any, data: Any, since: float, until: float) -> None:
    """A :class:`PhysicsError` if MuJoCo has found a bad state (and reset the simulation), which it did after
    ``since`` seconds (the last check) and by ``until``."""
    mujoco = require_mujoco()
    for warning, what in _BAD_STATE.items():
        stat = data.warning[int(getattr(mujoco.mjtWarning, warning))]
        if stat.number:
            joint = (
                int(np.searchsorted(model.jnt_qposadr, stat.lastinfo, side="right")) - 1
                if what == "position"
                else int(model.dof_jntid[stat.lastinfo])
            )
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            raise PhysicsError(
                f"the simulation became unstable between {since:.3f} and {until:.3f} s: MuJoCo found a NaN, "
                f"infinite or huge {what} at joint {name} and reset it"
            )


class _Errors(NamedTuple):
    """The tracking's errors per output frame, and whether and when it fell."""

    joint_error: np.ndarray
    root_error: np.ndarray
    root_angle_error: np.ndarray
    fell: bool
    fall_time: float | None


def _errors(c: Character, ref: _Reference, recorded: np.ndarray, fps: float) -> _Errors:
    """The simulation's errors against the clip, for all output frames at once (the core's FK both ways), and
    the first frame it fell: its centre of mass below half the reference's height, or its root tilted 60 degrees."""
    times = np.arange(len(recorded)) / fps
    q_want, _, _, _ = ref.at(times, clip=True)
    parents = c.skeleton.parents
    sim_pose = forward_kinematics(parents, *local_from_qpos(c, recorded))
    ref_pose = forward_kinematics(parents, *local_from_qpos(c, q_want))
    joint_error = np.linalg.norm(sim_pose.positions - ref_pose.positions, axis=2) * c.metres_per_unit
    ra = c.root_qpos[int(c.skeleton.roots[0])]
    root_error = np.linalg.norm(recorded[:, ra : ra + 3] - q_want[:, ra : ra + 3], axis=1)
    q_rel = quat_mul(quat_inv(q_want[:, ra + 3 : ra + 7]), recorded[:, ra + 3 : ra + 7])
    root_angle = 2 * np.arccos(np.clip(np.abs(q_rel[:, 0]), 0, 1))
    heights = centre_of_mass(c, recorded)[:, 2] - c.ground
    want = centre_of_mass(c, q_want)[:, 2] - c.ground
    r_sim = matrix_from_quat(recorded[:, ra + 3 : ra + 7])
    r_ref = matrix_from_quat(q_want[:, ra + 3 : ra + 7])
    up_in_body = r_ref[:, 2, :]  # the world's +Z in the reference root's frame
    tilt = np.arccos(np.clip(np.einsum("fab,fb->fa", r_sim, up_in_body)[:, 2], -1, 1))
    down = (heights < _FALL_HEIGHT * want) | (tilt > _FALL_TILT)
    fall = int(np.argmax(down)) if down.any() else None
    return _Errors(joint_error, root_error, root_angle, fall is not None, None if fall is None else float(times[fall]))


def _lowest_geom(model: Any, data: Any) -> float:
    """The lowest point of the character's geoms (world Z), after kinematics."""
    low = np.inf
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0 or not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue  # the floor, and shapes that never touch it
        kind, size = model.geom_type[g], model.geom_size[g]
        z = data.geom_xpos[g, 2]
        if kind == 6:  # box: its lowest corner
            r = data.geom_xmat[g].reshape(3, 3)
            z -= np.abs(r[2]) @ size
        elif kind in (2, 3):  # sphere, capsule
            z -= size[0] + (abs(data.geom_xmat[g].reshape(3, 3)[2, 2]) * size[1] if kind == 3 else 0.0)
        low = min(low, z)
    return float(low)


class _Balance:
    """Virtual force at the centre of mass through the stance legs' Jacobian transpose (see the module)."""

    def __init__(self, c: Character, model: Any, data: Any, frequency: float) -> None:
        mujoco = require_mujoco()
        self.mujoco, self.c, self.model, self.data = mujoco, c, model, data
        skel = c.skeleton
        self.root_body = int(_body_ids(model, [skel.names[skel.roots[0]]])[0])
        mass = c.total_mass
        omega = 2 * np.pi * frequency
        self.kp, self.kd = mass * omega**2, 2 * mass * omega
        self.kp_rot = c.body_inertia * (2 * omega) ** 2
        self.kd_rot = 2 * c.body_inertia * (2 * omega)
        self.jacp = np.zeros((3, model.nv))
        self.jacr = np.zeros((3, model.nv))
        self.jcom = np.zeros((3, model.nv))
        carries = ancestry(skel.parents)  # [j, a]: a is j or above it
        moved_by = np.array([d.joint for d in c.dofs], np.int64)
        self.feet = []  # per foot: its body and the dofs from the root to it
        self.owner = np.full(model.ngeom, -1, np.int64)  # the foot each geom belongs to, -1 for none
        for k, (ankle, _toe) in enumerate(c.feet):
            bodies = _body_ids(model, [skel.names[j] for j in np.flatnonzero(carries[:, ankle])])
            self.owner[np.isin(model.geom_bodyid, bodies) & (model.geom_contype > 0)] = k
            chain = np.flatnonzero(carries[ankle, moved_by]) if len(moved_by) else np.zeros(0, np.int64)
            body = int(_body_ids(model, [skel.names[ankle]])[0])
            self.feet.append((body, chain))
        self.dof_v = c.dof_qvel

    def torques(self, com_ref: np.ndarray, rot_ref: np.ndarray) -> np.ndarray:
        """The balance torques of the actuated dofs now, toward the reference's centre of mass and root
        orientation (a rotation matrix)."""
        mujoco, data, model, c = self.mujoco, self.data, self.model, self.c
        out = np.zeros(len(c.dofs))
        ncon = data.ncon
        if ncon == 0:
            return out
        owner = np.maximum(self.owner[data.contact.geom1[:ncon]], self.owner[data.contact.geom2[:ncon]])
        where = data.contact.pos[:ncon]
        stance = []
        for k in np.unique(owner[owner >= 0]).tolist():
            body, chain = self.feet[k]
            stance.append((body, chain, where[owner == k].mean(axis=0)))
        if not stance:
            return out
        com = data.subtree_com[self.root_body]
        mujoco.mj_jacSubtreeCom(model, data, self.jcom, self.root_body)
        vcom = self.jcom @ data.qvel
        force = np.zeros(3)  # horizontal: the weight is carried by the feed-forward torques
        force[:2] = self.kp * (com_ref[:2] - com[:2]) - self.kd * vcom[:2]
        # keep the root's orientation: a torque towards the reference's
        r = data.xmat[self.root_body].reshape(3, 3)
        e = r @ rot_ref.T
        angle_axis = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
        omega = data.cvel[self.root_body, :3]
        torque = -self.kp_rot * angle_axis - self.kd_rot * omega
        share = 1.0 / len(stance)
        for body, chain, point in stance:
            mujoco.mj_jac(model, data, self.jacp, self.jacr, point, body)
            cols = self.dof_v[chain]
            out[chain] -= share * (self.jacp[:, cols].T @ force + self.jacr[:, cols].T @ torque)
        return out
