"""DeepMimic's imitation task (Peng et al. 2018) on kinema's characters, as a Gymnasium environment.

:class:`ImitationEnv` makes a simulated character (:func:`~kinema.physics.build_character`,
MuJoCo) imitate a clip, with nothing helping it: every force that acts on it comes from its
actuators through ``data.ctrl`` (so a run can be saved and replayed), the root is free.

* **Actions** at ``control_hz`` (30 Hz), simulation at ``physics_hz`` (1200 Hz, 40 steps per
  action): one PD target per hinge and slide, held through the control step (as the paper's).
  The action is a correction in ``[-1, 1]`` times ``action_scale`` (radians for hinges; a tenth
  of it in metres for slides) on the reference's angles in the middle of the step: the zero
  action is PD toward the reference, the baseline. The PD is MuJoCo's position actuators
  (:class:`~kinema.physics.export.Servos`: ``kp`` and ``kv`` the character's stable-PD gains at
  ``gain_hz``, 5 Hz; MuJoCo's ``implicitfast`` integrator takes the damping implicitly), their
  force bounded by the character's human-scale ``torque_limit``.
* **Observations** (Peng et al. section 5): the root's height; each body's position relative to
  the root, its orientation (6D: two columns of its matrix), its linear and angular velocity,
  all in the character's heading frame (the root's yaw taken out); the phase, the time
  in the clip over its length (held at 1 past its end); and the **target**: the reference's
  bodies (positions and 6D orientations) at the next :data:`TARGET_STEPS` control steps, in the
  simulated root's heading frame and relative to it, so the policy sees how far the character
  has drifted, lagged or turned from the reference in the world (the target observations of
  the authors' later code and of MimicKit's DeepMimic environment, ``enable_tar_obs``, Peng
  2025). The layout is :data:`OBSERVATIONS`, kept in a policy's file (:func:`check_policy`).
* **Reward** ``r = 0.65 r_pose + 0.1 r_vel + 0.15 r_end + 0.1 r_com`` (section 6):
  ``r_pose = exp(-2 sum_j |q_ref_j (-) q_j|^2)``, the angles of the bodies' local rotations
  (the root's in the world) from the reference's; ``r_vel = exp(-0.1 sum |qdot_ref - qdot|^2)``
  over the joints' velocities (MuJoCo's generalized velocities of the hinges and slides, and the
  root's angular velocity); ``r_end = exp(-40 sum_e |p_ref_e - p_e|^2)`` over the hands and
  feet, relative to the root in the heading frame (as the authors' code measures them);
  ``r_com = exp(-10 |c_ref - c|^2)``, the centre of mass in the world. :func:`reward_terms`
  computes them.
* **Reference state initialisation**: an episode starts at a random time of the clip, in the
  reference's state there (raised out of the ground as :func:`~kinema.physics.track` raises it).
  **Early termination** when a torso or head geom touches the ground (or MuJoCo finds the
  state unstable), and when the bodies stray from the reference's, on average, more than
  ``termination_distance`` (:data:`TERMINATION_DISTANCE`, 0.4 m) in the world: the tracking
  ("pose") termination of PHC (Luo et al. 2023: the joints 0.5 m from the reference on
  average) and MimicKit (``pose_termination``), which stops training on hopeless drifted
  states. An episode that reaches the clip's end (or ``seconds``) is truncated.

The reference (the clip's ``qpos`` interpolated at every physics step, velocities by low-passed
finite differences, see :mod:`.simulate`) and its bodies' poses are computed once for the whole
clip; a step is one ``mj_step`` call of 40 physics steps and a few array operations.

Gymnasium's registry: ``gymnasium.make("kinema.physics.gym:kinema/Imitation-v0", clip=...)``
imports :mod:`kinema.physics.gym`, whose import registers the id (nothing else in kinema
touches Gymnasium's registry), or call :func:`register` yourself.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import PhysicsError
from ..motion import Motion
from ..rotations import quat_inv, quat_mul, sixd_from_matrix
from .character import build_character
from .controls import ControlRecord, output_steps, skeleton_text
from .export import Servos, mjcf, require_mujoco
from .simulate import _Reference

WEIGHTS = {"pose": 0.65, "vel": 0.1, "end": 0.15, "com": 0.1}
SCALES = {"pose": 2.0, "vel": 0.1, "end": 40.0, "com": 10.0}
ENV_ID = "kinema/Imitation-v0"
_FALL_SEGMENTS = ("trunk", "head")
_END_ROLES = ("left_hand", "right_hand", "left_foot", "right_foot")
TARGET_STEPS = (1, 2)  # the control steps ahead whose reference pose the policy sees
_SURVIVAL_HEIGHT = 0.6  # of the reference's pelvis height: below it, the character has fallen
TERMINATION_DISTANCE = 0.4  # metres: an episode ends when the bodies stray this far from the reference (mean)
# the observation's layout, kept in a policy file's meta: a policy for another layout is refused
OBSERVATIONS = "kinema-imitation-2: height, phase, bodies (position, 6D, velocity, angular velocity), targets 1 2"


try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # the physics extra has it
    raise PhysicsError("Gymnasium is not installed: pip install 'kinema[physics]' (or pip install gymnasium)") from None


@dataclass(frozen=True)
class Pose:
    """What the reward compares, for one instant: local body rotations, joint velocities, hands and feet
    relative to the root (heading frame), centre of mass (world)."""

    local: np.ndarray  # (B, 4) quaternions w x y z: each body's rotation in its parent's (the root's in the world)
    qvel: np.ndarray  # (n,) the hinges' and slides' velocities and the root's angular velocity
    ends: np.ndarray  # (E, 3) metres
    com: np.ndarray  # (3,) metres


def reward_terms(sim: Pose, ref: Pose) -> dict[str, float]:
    """DeepMimic's four imitation terms of ``sim`` against ``ref`` and their weighted sum (``"reward"``)."""
    rel = quat_mul(quat_inv(ref.local), sim.local)
    angle = 2 * np.arccos(np.clip(np.abs(rel[:, 0]), 0.0, 1.0))
    errors = {
        "pose": float(np.sum(angle**2)),
        "vel": float(np.sum((ref.qvel - sim.qvel) ** 2)),
        "end": float(np.sum((ref.ends - sim.ends) ** 2)),
        "com": float(np.sum((ref.com - sim.com) ** 2)),
    }
    out = {k: float(np.exp(-SCALES[k] * e)) for k, e in errors.items()}
    out["reward"] = sum(WEIGHTS[k] * out[k] for k in WEIGHTS)
    return out


def _heading(rot: np.ndarray, axis: int) -> np.ndarray:
    """The rotation about +Z ``(..., 3, 3)`` that turns +X onto the root's ``axis`` projected on the ground."""
    f = rot[..., :, axis]
    yaw = np.arctan2(f[..., 1], f[..., 0])
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(yaw.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


class ImitationEnv(gymnasium.Env):
    """DeepMimic's imitation of ``clip`` (a :class:`~kinema.Motion` or a file :func:`kinema.io.read_motion`
    reads) from ``start`` to ``end`` seconds; see :mod:`kinema.physics.imitation`.

    ``seconds``: the episode's longest (default the segment's; past its end the reference holds its
    last frame, and an episode started in the segment runs on into that hold; the random starts are all
    in the segment); ``phase_seconds``: the length the phase is measured over (default the segment's);
    ``gain_hz``: the PD gains' natural frequency; ``character_options``: more of
    :func:`~kinema.physics.build_character`'s arguments (``up``, ``total_mass``...).
    ``random_start``: reference state initialisation (else every episode starts at the clip's start).
    ``termination_distance``: metres, the bodies' mean distance from the reference's (world) that ends an
    episode (None: only a fall ends it).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        clip: Motion | str | os.PathLike,
        *,
        start: float = 0.0,
        end: float | None = None,
        seconds: float | None = None,
        phase_seconds: float | None = None,
        control_hz: float = 30.0,
        physics_hz: float = 1200.0,
        gain_hz: float = 5.0,
        action_scale: float = 0.5,
        random_start: bool = True,
        termination_distance: float | None = TERMINATION_DISTANCE,
        character_options: dict[str, Any] | None = None,
    ) -> None:
        mujoco = require_mujoco()
        self.mujoco = mujoco
        motion = segment(clip, start, end)
        substeps = physics_hz / control_hz
        if not (np.isfinite(substeps) and substeps >= 1 and abs(substeps - round(substeps)) < 1e-9):
            raise PhysicsError(f"physics_hz must be a whole multiple of control_hz, got {physics_hz}, {control_hz}")
        self.substeps = int(round(substeps))
        self.dt = 1.0 / physics_hz
        self.motion = motion
        options = dict(character_options or {})
        c = build_character(motion, timestep=self.dt, frequency=gain_hz, **options)
        self.character = c
        length = (motion.num_frames - 1) * motion.frame_time  # the segment's first frame to its last
        self.duration = length if seconds is None else float(seconds)
        self.phase_seconds = length if phase_seconds is None else float(phase_seconds)
        self.random_start = random_start
        self.termination_distance = None if termination_distance is None else float(termination_distance)
        self.action_scale = float(action_scale)
        self.scale = np.array([1.0 if d.kind == "hinge" else 0.1 for d in c.dofs]) * self.action_scale
        # the reference at every physics step, the last frame held past the clip's end
        self.steps = int(round(self.duration * physics_hz))
        self.clip_steps = min(int(round(length * physics_hz)), self.steps)  # the reference's own, the rest held
        base_xml = mjcf(c)
        base = mujoco.MjModel.from_xml_string(base_xml)
        ref = _Reference(c, motion, 8.0, base)
        self.reference = ref
        times = np.arange(self.steps + 1) * self.dt
        self.ref_q, self.ref_v, _, _ = ref.at(times)
        targets = self.ref_q[:, c.dof_qpos]
        margin = 1.01 * self.scale
        ctrl_range = np.stack([targets.min(axis=0) - margin, targets.max(axis=0) + margin], axis=1)
        self.xml = mjcf(c, servos=Servos(c.kp, c.kd, ctrl_range), integrator="implicitfast")
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.ref_ctrl = targets
        self.ctrl_range = ctrl_range
        self._layout()
        self.ref_pose, self.ref_body_pos, self.ref_body_mat = self._reference_poses()
        nu = len(c.dofs)
        self.action_space = spaces.Box(-1.0, 1.0, (nu,), np.float32)
        self.step_index = 0
        obs = self._observation()
        self.observation_space = spaces.Box(-np.inf, np.inf, obs.shape, np.float64)

    # -- setup ----------------------------------------------------------------------------
    def _layout(self) -> None:
        m, c, mujoco = self.model, self.character, self.mujoco
        skel = c.skeleton
        names = [skel.names[j] for j in c.body_order]
        self.bodies = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in names], np.int64)
        self.parents = np.array([m.body_parentid[b] if m.body_parentid[b] != 0 else -1 for b in self.bodies], np.int64)
        root = int(skel.roots[0])
        self.root_body = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, skel.names[root]))
        self.root_q, self.root_v = c.root_qpos[root], c.root_qvel[root]
        self.vel_index = np.concatenate([c.dof_qvel, np.arange(self.root_v + 3, self.root_v + 6)])
        from ..body.roles import find_roles

        roles = find_roles(skel)
        pelvis = skel.names[roles["hips"] if "hips" in roles else root]
        self.pelvis = names.index(pelvis)  # of self.bodies
        ends = [roles[r] for r in _END_ROLES if r in roles]
        if not ends:
            raise PhysicsError("the character has no hands or feet to imitate (no end effectors found)")
        self.end_bodies = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, skel.names[j]) for j in ends], np.int64
        )
        falls = np.array([c.segments[j] in _FALL_SEGMENTS for j in range(len(skel))])
        body_of_joint = {skel.names[j]: j for j in range(len(skel))}
        self.fall_geom = np.zeros(m.ngeom, bool)
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            if b == 0:
                continue
            j = body_of_joint.get(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b))
            self.fall_geom[g] = j is not None and bool(falls[j]) and m.geom_contype[g] > 0
        self.floor = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor"))
        # the root's most horizontal axis gives its heading
        mat = self._root_matrix(self.ref_q[0])
        self.heading_axis = int(np.argmin(np.abs(mat[2])))

    def pelvis_down(self) -> bool:
        """Whether the pelvis is now below 60% of the reference's height above the ground (fallen, as
        :func:`imitate` judges survival)."""
        s, ground = min(self.step_index, self.steps), self.character.ground
        height = self.data.xpos[self.bodies[self.pelvis], 2] - ground
        return bool(height < _SURVIVAL_HEIGHT * (self.ref_body_pos[s, self.pelvis, 2] - ground))

    def _root_matrix(self, qpos: np.ndarray) -> np.ndarray:
        from ..rotations import matrix_from_quat

        return matrix_from_quat(qpos[self.root_q + 3 : self.root_q + 7])

    def _reference_poses(self) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
        """The reference's local rotations, hands and feet, centre of mass at every physics step (what the
        reward compares), and its bodies' world positions ``(steps, B, 3)`` and rotation matrices
        ``(steps, B, 3, 3)`` (the target observations and the tracking termination)."""
        mujoco, m = self.mujoco, self.model
        d = mujoco.MjData(m)
        n, nb = len(self.ref_q), len(self.bodies)
        local = np.empty((n, nb, 4))
        ends = np.empty((n, len(self.end_bodies), 3))
        com = np.empty((n, 3))
        pos, mat = np.empty((n, nb, 3)), np.empty((n, nb, 3, 3))
        for s in range(n):  # one kinematics pass per reference instant, once per environment
            d.qpos[:] = self.ref_q[s]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            local[s], ends[s], com[s] = self._pose_parts(d)
            pos[s], mat[s] = d.xpos[self.bodies], d.xmat[self.bodies].reshape(nb, 3, 3)
        return [local, ends, com], pos, mat

    def _pose_parts(self, d: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xquat = d.xquat[self.bodies]
        parent = np.where(self.parents[:, None] >= 0, d.xquat[np.maximum(self.parents, 0)], [1.0, 0, 0, 0])
        local = quat_mul(quat_inv(parent), xquat)
        rot = d.xmat[self.root_body].reshape(3, 3)
        heading = _heading(rot, self.heading_axis)
        ends = (d.xpos[self.end_bodies] - d.xpos[self.root_body]) @ heading
        return local, ends, d.subtree_com[self.root_body].copy()

    # -- what the reward and the policy see ---------------------------------------------------
    def pose(self) -> Pose:
        """The simulated character's :class:`Pose` now (after :meth:`step` or :meth:`reset`)."""
        local, ends, com = self._pose_parts(self.data)
        return Pose(local, self.data.qvel[self.vel_index].copy(), ends, com)

    def reference_pose(self, step: int | None = None) -> Pose:
        """The reference's :class:`Pose` at physics step ``step`` (default: now)."""
        s = min(self.step_index if step is None else step, self.steps)
        local, ends, com = (x[s] for x in self.ref_pose)
        return Pose(local, self.ref_v[s, self.vel_index], ends, com)

    def _observation(self) -> np.ndarray:
        d = self.data
        rot = d.xmat[self.root_body].reshape(3, 3)
        heading = _heading(rot, self.heading_axis)
        origin = d.xpos[self.root_body]
        pos = (d.xpos[self.bodies] - origin) @ heading
        mats = heading.T @ d.xmat[self.bodies].reshape(-1, 3, 3)
        # body velocities from MuJoCo's com-based ones: v(p) = v_c + w x (p - c)
        w = d.cvel[self.bodies, :3]
        v = d.cvel[self.bodies, 3:] + np.cross(w, d.xpos[self.bodies] - d.subtree_com[self.root_body])
        phase = min(self.step_index * self.dt / self.phase_seconds, 1.0) if self.phase_seconds > 0 else 1.0
        # the reference's pose at the next control steps, in the simulated root's heading frame: where the
        # policy should take the body, its drift from the reference in the world included
        ahead = np.minimum(self.step_index + self.substeps * np.asarray(TARGET_STEPS), self.steps)
        target_pos = (self.ref_body_pos[ahead] - origin) @ heading
        target_mat = heading.T @ self.ref_body_mat[ahead]
        return np.concatenate(
            [
                [origin[2] - self.character.ground, phase],
                pos.ravel(),
                sixd_from_matrix(mats).ravel(),
                (v @ heading).ravel(),
                (w @ heading).ravel(),
                target_pos.ravel(),
                sixd_from_matrix(target_mat).ravel(),
            ]
        )

    def tracking_distance(self) -> float:
        """The bodies' mean distance from the reference's now, in the world (metres)."""
        s = min(self.step_index, self.steps)
        return float(np.linalg.norm(self.data.xpos[self.bodies] - self.ref_body_pos[s], axis=1).mean())

    def _kinematics(self) -> None:
        """Bring positions, centres of mass and velocities up to date with the state (mj_step leaves
        them at the step before)."""
        m, d, mujoco = self.model, self.data, self.mujoco
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)

    def _fallen(self) -> bool:
        d = self.data
        n = d.ncon
        if n == 0:
            return False
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        return bool(np.any((g1 == self.floor) & self.fall_geom[g2] | (g2 == self.floor) & self.fall_geom[g1]))

    # -- Gymnasium's API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        last = max(self.steps - self.substeps, 0)
        if "step" in options:
            s0 = int(np.clip(options["step"], 0, last))
        elif "time" in options:
            s0 = int(np.clip(round(float(options["time"]) / self.dt), 0, last))
        elif self.random_start:  # anywhere in the clip's segment, never in the hold past its end
            s0 = int(self.np_random.integers(0, max(self.clip_steps - self.substeps, 0) + 1))
        else:
            s0 = 0
        m, d, mujoco = self.model, self.data, self.mujoco
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.ref_q[s0]
        d.qvel[:] = self.ref_v[s0]
        noise = float(options.get("velocity_noise", 0.0))
        if noise > 0:  # a perturbed start: Gaussian noise on every velocity (rad/s, m/s), from reset's seed
            d.qvel[:] += self.np_random.normal(0.0, noise, m.nv)
        d.ctrl[:] = self.ref_ctrl[s0]
        mujoco.mj_forward(m, d)
        self.step_index = s0
        return self._observation(), {"time": s0 * self.dt}

    def targets(self, action: np.ndarray) -> np.ndarray:
        """The PD targets ``(nu,)`` held through the next control step for ``action`` (clipped to [-1, 1]): the
        reference's in the middle of the step plus the correction."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * self.scale
        mid = min(self.step_index + self.substeps // 2, self.steps)
        return np.clip(self.ref_ctrl[mid] + a, self.ctrl_range[:, 0], self.ctrl_range[:, 1])

    def step(self, action: np.ndarray, record: list | None = None):
        """Gymnasium's step; ``record``: a list to append each physics step's ``(ctrl, qpos after)`` to."""
        m, d, mujoco = self.model, self.data, self.mujoco
        targets = self.targets(action)
        d.ctrl[:] = targets
        if record is None:
            mujoco.mj_step(m, d, nstep=self.substeps)
        else:
            for _ in range(self.substeps):  # the same steps, each state kept
                mujoco.mj_step(m, d)
                record.append((targets, d.qpos.copy()))
        self.step_index += self.substeps
        self._kinematics()
        unstable = bool(d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number) or not np.all(np.isfinite(d.qpos))
        terms = reward_terms(self.pose(), self.reference_pose())
        fell = self._fallen()
        distance = self.tracking_distance()
        strayed = self.termination_distance is not None and not distance <= self.termination_distance
        terminated = unstable or fell or strayed
        truncated = not terminated and self.step_index >= self.steps
        info = {k: terms[k] for k in WEIGHTS} | {
            "time": self.step_index * self.dt,
            "fell": fell,
            "strayed": strayed,
            "distance": distance,
        }
        obs = self._observation()
        if unstable:
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        return obs, (0.0 if unstable else terms["reward"]), terminated, truncated, info


def segment(clip: Motion | str | os.PathLike, start: float = 0.0, end: float | None = None) -> Motion:
    """The clip's frames from ``start`` to ``end`` seconds (default its last), at least two."""
    if not isinstance(clip, Motion):
        from ..io.formats import read_motion

        clip = read_motion(clip)
    if end is not None and end <= start:
        raise PhysicsError(f"the segment's end {end:g} s must be after its start {start:g} s")
    first = int(round(start * clip.fps))
    last = clip.num_frames if end is None else int(round(end * clip.fps)) + 1
    if not (0 <= first < clip.num_frames - 1) or min(last, clip.num_frames) - first < 2:
        raise PhysicsError(
            f"the segment {start:g} to {end if end is not None else clip.duration:g} s holds fewer than 2 of the "
            f"clip's frames ({clip.num_frames} frames, {clip.duration:.2f} s)"
        )
    return clip[first : min(last, clip.num_frames)]


def register() -> None:
    """Register :data:`ENV_ID` in Gymnasium's registry (what importing :mod:`kinema.physics.gym` does)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point="kinema.physics.imitation:ImitationEnv")


def _ppo_settings() -> Any:
    from ..learn.ppo import PPOSettings

    # DeepMimic's discount (0.95), a bigger network than CleanRL's MuJoCo defaults, CleanRL's 2048 samples and
    # 10 epochs per update (screened on games105_walk_and_turn_left, 4 minutes each: 2048 x 10 epochs beat
    # 4096 x 5, 1024 x 10, and a learning rate of 6e-4), the rate annealed to 0 over the budget (as CleanRL's)
    return PPOSettings(
        steps=2048,
        minibatches=8,
        epochs=10,
        gamma=0.95,
        gae_lambda=0.95,
        hidden=(256, 256),
        log_std=-2.0,
        anneal_lr=True,  # with a constant rate the return fell after 40k to 70k samples (README)
    )


IMITATION_PPO = _ppo_settings()
SELECT_EVERY = 5  # updates between the test runs that pick the policy kept (about 15 s of training)
# each candidate is scored on this many deterministic runs, all but the first from a perturbed start (this
# Gaussian noise on the initial velocities, rad/s and m/s). One: scored on eight, the judged policies passed on
# 24 of 56 perturbed starts against 28 with one (README, "Three changes tried")
SELECT_RUNS = 1
SELECT_NOISE = 0.05


def deterministic_return(env: ImitationEnv, policy: Any, runs: int = 1, noise: float = 0.0) -> float:
    """The mean return of ``policy``'s deterministic episodes from the clip's start, under the training's
    own rules: the reward summed over the control steps until the episode ends (a torso or head contact,
    the bodies :data:`TERMINATION_DISTANCE` from the reference's, or the pelvis below 60% of the
    reference's), so it grows with the time the character stays up *and* near the reference in the
    world, not with time spent up but drifted away. The first of ``runs`` episodes starts in the
    reference's state, each other one with Gaussian ``noise`` on the initial velocities (reset seeds 1,
    2, ...: the same perturbations for every policy scored). Sequential: each step needs the last."""
    zero = np.zeros(len(env.ctrl_range))
    total = 0.0
    for k in range(runs):
        options = {"step": 0} | ({"velocity_noise": noise} if k > 0 else {})
        obs, _ = env.reset(seed=k if k > 0 else None, options=options)
        while env.step_index < env.steps:
            obs, reward, terminated, _truncated, _info = env.step(zero if policy is None else policy.act(obs))
            total += reward
            if terminated or env.pelvis_down():
                break
    return total / runs


def train_imitation(make_env: Any, *, envs: int, seconds: float, seed: int = 0, progress: Any = None) -> Any:
    """A policy for ``make_env()`` (an :class:`ImitationEnv`, picklable) by :func:`kinema.learn.ppo.train`
    with :data:`IMITATION_PPO` for ``seconds`` of wall time. Every :data:`SELECT_EVERY` updates the
    policy runs the clip from its start, deterministically, :data:`SELECT_RUNS` times (one start in the
    reference's state, any others perturbed: :func:`deterministic_return`), and the one with the best mean
    return is kept: with a constant learning rate the return of PPO's stochastic training episodes peaked
    within the first 50k samples and then fell (walkF: 13 to 6 per episode over 400k samples); with
    the rate annealed it rises to the end, and the best is then often the last."""
    from ..learn.ppo import train

    judge = make_env(random_start=False)
    try:
        policy, _ = train(
            make_env,
            envs=envs,
            seconds=seconds,
            seed=seed,
            settings=IMITATION_PPO,
            progress=progress,
            select=lambda candidate: deterministic_return(judge, candidate, SELECT_RUNS, SELECT_NOISE),
            select_every=SELECT_EVERY,
        )
    finally:
        judge.close()
    policy.meta["observations"] = OBSERVATIONS
    return policy


def check_policy(policy: Any, env: ImitationEnv, name: str) -> None:
    """Refuse, in one line naming ``name``, a policy (:class:`kinema.learn.ppo.Policy`) that cannot drive
    ``env``: one for another observation layout (an older kinema's) or another skeleton."""
    layout = policy.meta.get("observations")
    if layout != OBSERVATIONS:
        was = "an older kinema's observations (no target observations)" if layout is None else repr(layout)
        raise PhysicsError(
            f"{name}: the policy was trained on {was}, not this kinema's {OBSERVATIONS!r}: train it again "
            "with kinema physics train"
        )
    if policy.obs_mean.shape != env.observation_space.shape:
        raise PhysicsError(
            f"{name}: the policy takes {len(policy.obs_mean)} observations, this clip's character gives "
            f"{env.observation_space.shape[0]} (trained on another skeleton?)"
        )
    if len(policy.low) != env.action_space.shape[0]:
        raise PhysicsError(
            f"{name}: the policy drives {len(policy.low)} joints, this clip's character has {env.action_space.shape[0]}"
        )


@dataclass(frozen=True)
class Imitation:
    """What :func:`imitate` did: every physics step's control and state, and how close it stayed to the clip."""

    motion: Motion  # the simulated motion at the clip's frame rate, on its skeleton
    qpos0: np.ndarray
    qvel0: np.ndarray
    ctrl: np.ndarray  # (steps, nu): data.ctrl before each mj_step
    states: np.ndarray  # (steps + 1, nq)
    frames: np.ndarray  # (frames,) the physics steps whose states are the output frames
    joint_error: np.ndarray  # (frames, J) metres, against the clip
    pelvis_height: np.ndarray  # (frames,) metres above the ground
    reference_pelvis_height: np.ndarray
    survived: float  # seconds until the pelvis fell below 60% of the reference's (all of them: never)
    terminated: float | None  # when a torso or head geom first touched the ground (a training episode's end)
    strayed: float | None  # when the bodies first strayed termination_distance from the reference (another end)
    rewards: np.ndarray  # (control steps,)
    seconds: float
    wall: float
    policy: str  # "none" (PD toward the reference) or the policy's file

    def record(self, env: ImitationEnv) -> ControlRecord:
        """The run as a :class:`~kinema.physics.ControlRecord` (``--save-controls``), replayable by MuJoCo alone."""
        c = env.character
        return ControlRecord(
            env.xml,
            env.dt,
            self.qpos0,
            self.qvel0,
            self.ctrl,
            self.states,
            skeleton_text(env.motion),
            env.motion.offset_rule,
            c.up.name,
            c.metres_per_unit,
            env.motion.fps,
            method="deepmimic" if self.policy != "none" else "pd",
            assist="none",
        )

    def summary(self) -> dict:
        """The report as plain data (JSON-ready; errors in centimetres)."""
        fps = self.motion.fps
        alive = max(int(np.ceil(self.survived * fps - 1e-9)), 1)
        err = self.joint_error
        return {
            "policy": self.policy,
            "seconds": self.seconds,
            "frames": int(len(err)),
            "physics_steps": int(len(self.ctrl)),
            "survived_seconds": self.survived,
            "fell": self.survived < self.seconds,
            "torso_or_head_contact_seconds": self.terminated,
            "strayed_seconds": self.strayed,
            "mean_joint_error_cm": float(err.mean() * 100),
            "mean_joint_error_survived_cm": float(err[:alive].mean() * 100),
            "max_frame_joint_error_cm": float(err.mean(axis=1).max() * 100),
            "mean_reward": float(self.rewards.mean()) if len(self.rewards) else 0.0,
            "wall_seconds": self.wall,
            "real_time_ratio": self.seconds / self.wall if self.wall > 0 else float("inf"),
            "survival_rule": f"pelvis at least {_SURVIVAL_HEIGHT:.0%} of the reference's height",
        }


def imitate(
    env: ImitationEnv, policy: Any | None, *, label: str = "none", velocity_noise: float = 0.0, seed: int | None = None
) -> Imitation:
    """Run ``env`` from the clip's start for its whole length (``seconds``) with ``policy`` (an object with
    ``act(obs)``, e.g. :class:`kinema.learn.ppo.Policy`; None: the zero action, PD toward the reference),
    recording every control and state (sequential: each step needs the last). A torso touching the ground
    does not stop it; it is reported. ``velocity_noise``: start perturbed, Gaussian noise of this deviation
    on every velocity (rad/s, m/s) drawn from ``seed``: one deterministic run is one sample of a policy,
    and tiny changes of the start change where it falls (README)."""
    import time

    from ..body.roles import find_roles
    from ..kinematics import forward_kinematics
    from .qpos import local_from_qpos, motion_from_qpos

    c = env.character
    obs, _ = env.reset(seed=seed, options={"step": 0, "velocity_noise": velocity_noise})
    qpos0, qvel0 = env.data.qpos.copy(), env.data.qvel.copy()
    record: list = []
    rewards = []
    terminated = strayed = None
    zero = np.zeros(env.action_space.shape)
    start = time.perf_counter()
    while env.step_index < env.steps:
        action = zero if policy is None else policy.act(obs)
        obs, reward, _term, _trunc, info = env.step(action, record)
        rewards.append(reward)
        if info["fell"] and terminated is None:
            terminated = env.step_index * env.dt
        if info["strayed"] and strayed is None:
            strayed = env.step_index * env.dt
        if not np.all(np.isfinite(env.data.qpos)):
            break
    wall = time.perf_counter() - start
    ctrl = np.array([u for u, _ in record])
    states = np.concatenate([qpos0[None], np.array([q for _, q in record])])
    steps = len(ctrl)
    fps = env.motion.fps
    frames = output_steps(steps, env.dt, fps)
    qpos = states[frames]
    want, _, _, _ = env.reference.at(frames * env.dt, clip=True)
    parents = c.skeleton.parents
    sim = forward_kinematics(parents, *local_from_qpos(c, qpos)).positions @ c.rotation.T * c.metres_per_unit
    ref = forward_kinematics(parents, *local_from_qpos(c, want)).positions @ c.rotation.T * c.metres_per_unit
    joint_error = np.linalg.norm(sim - ref, axis=2)
    roles = find_roles(c.skeleton)
    pelvis = roles["hips"] if "hips" in roles else int(c.skeleton.roots[0])
    height, ref_height = sim[:, pelvis, 2] - c.ground, ref[:, pelvis, 2] - c.ground
    down = np.flatnonzero(height < _SURVIVAL_HEIGHT * ref_height)
    seconds = steps * env.dt
    return Imitation(
        motion_from_qpos(c, qpos, 1.0 / fps, reference=env.motion),
        qpos0,
        qvel0,
        ctrl,
        states,
        frames,
        joint_error,
        height,
        ref_height,
        float(frames[down[0]] * env.dt) if len(down) else seconds,
        terminated,
        strayed,
        np.array(rewards),
        seconds,
        wall,
        label,
    )
