"""SAMCON: sampling-based control that tracks a clip with joint torques alone (no assistance).

Liu, Yin, van de Panne, Shao and Xu, "Sampling-based contact-rich motion control" (SIGGRAPH
2010), with the sampling distribution of Liu, Hu, van de Panne and Yin's "Improving sampling-based
motion control" (Eurographics 2015) simplified to a CMA-style update per segment:

* The clip is cut into segments of ``segment`` seconds (0.1). The character is driven by PD servos
  (MuJoCo ``position`` actuators: force ``kp (u - q) - kv qdot`` clipped at the human-scale torque
  limits, the ``implicitfast`` integrator, 600 Hz; ``kp`` and ``kv`` the character's stable-PD gains
  brought to ``frequency`` for the legs and trunk); the target ``u`` of each step is the reference's
  pose one step ahead, plus ``kv / kp`` times its velocity (so the force is PD toward the reference's
  position and velocity), plus the segment's **correction**, one offset per hinge held over the
  segment (the arms and head corrected a tenth as much, the trunk half: ``SPREAD``).
* For each segment, ``samples`` corrections are drawn, in ``iterations`` rounds, from a normal
  distribution (mean: the corrections the kept candidates used last; spread ``sigma`` radians),
  each simulated from the saved state of one of the ``keep`` best candidates so far (round robin).
  After each round the distribution moves toward its best quarter (their weighted mean and spread,
  as CMA-ES's rank-mu update does for a diagonal covariance). The ``keep`` best ends of the segment
  are kept; a candidate whose pelvis has dropped below 60% of the reference's height is dropped. A
  segment whose best cost is over twice the median of the last ten gets ``samples`` more; when every
  sample of a segment has fallen, or the best cost is above ``lost_cost`` (the character is going
  astray), SAMCON goes back two segments and samples them twice as densely (up to 4 times the
  samples; at most ``MAX_RETRIES`` times or a tenth of the segments, after which a costly segment is
  kept and a fallen one is an error).
* **Cost** at the segment's end: pose (each body's orientation relative to the root, squared
  angle), root orientation and position, end effectors (feet, hands, head; relative to the root),
  centre of mass (position and velocity) and balance (the centre of mass relative to the feet,
  horizontally), each against the reference in metres and radians (weights ``COST_WEIGHTS``).
* **Start**: the clip's first smooth frame, with its (8 Hz low-passed) finite-difference velocity. Leading
  frames that jump (some hinge faster than ``JUMP`` times the clip's median) are skipped, not smoothed: a
  filter only spreads the jump over the next frames' velocities. The bundled CMU 12_01 (frame 0 a glitch)
  was lost at 0.3 s; from frame 1 it keeps its feet for 2 s.
* At the end the best path is followed back and its controls re-simulated in **one straight run**
  from the initial state: the states were saved and restored with ``mjSTATE_INTEGRATION`` (the
  solver's warm start included), so the straight run is the sampled one bit for bit, and its
  :class:`~kinema.physics.controls.ControlRecord` replays exactly.

**Parallel**: the samples of a round run in ``workers`` threads of this process, one ``MjData`` per
thread: MuJoCo releases the GIL inside ``mj_step``, and the Python between steps is one array copy.
No process is forked or spawned. How much a second thread gains depends on the machine being free:
``benchmarks/bench_samcon.py`` measures threads against spawned processes. Deterministic: the same
call gives the same result whatever ``workers`` is (the random draws come from ``seed``, the order of
the results from the samples').
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..body.roles import find_roles
from ..errors import PhysicsError
from ..kinematics import forward_kinematics
from ..motion import Motion
from .character import Character
from .controls import ControlRecord, output_steps, skeleton_text
from .export import Servos, build_model, mjcf, require_mujoco
from .qpos import local_from_qpos, motion_from_qpos, qpos_from_motion
from .simulate import Tracking, _errors, _lowest_geom, _Reference

SEGMENT_SECONDS = 0.1
FALL_HEIGHT = 0.6  # of the reference's pelvis height: below it a candidate has fallen
COST_WEIGHTS = {
    "pose": 1.0,  # per body, squared radians
    "root_rotation": 2.0,
    "root_position": 10.0,  # squared metres
    "end_effectors": 10.0,
    "com": 10.0,
    "com_velocity": 0.2,  # squared m/s
    "balance": 20.0,
}
# the corrections' spread per segment, of ``sigma``: the legs and trunk keep the balance, the arms and
# head mostly follow (Liu et al. sample every joint; fewer dimensions need fewer samples)
SPREAD = {
    "thigh": 1.0,
    "shank": 1.0,
    "foot": 1.0,
    "trunk": 0.5,
    "head": 0.1,
    "upper_arm": 0.1,
    "forearm": 0.1,
    "hand": 0.1,
}
STIFF = ("upper_arm", "forearm", "hand", "head")  # servos at the character's own frequency: they follow
MAX_RETRIES = 8  # times SAMCON may go back (at least; a tenth of the segments for a longer clip)
LOST_COST = 0.3  # a best cost above this is a character going astray: SAMCON goes back
JUMP = 10.0  # a first frame whose hinges move this many times the clip's median speed is a glitch: skipped
_MARGIN = 1.0  # radians beyond the clip's range a servo's target may go (slides: a tenth of the height)


@dataclass(frozen=True)
class Samcon:
    """What :func:`samcon` did: the tracking (as :func:`~kinema.physics.track` reports it, with its control
    record) and the sampler's own numbers."""

    tracking: Tracking
    segment_cost: np.ndarray  # (segments,) the chosen path's cost at each segment's end
    samples: np.ndarray  # (segments,) samples simulated per segment
    workers: int
    wall: float  # seconds, sampling and the straight run
    exact: bool  # the straight run reproduced the sampled path's final state bit for bit
    fitted_error: np.ndarray  # (frames, J) metres after one rigid fit of the whole run onto the clip
    pelvis_ratio: np.ndarray  # (frames,) the root's height over the reference's
    retries: int = 0  # times it went back after losing the character
    skipped: int = 0  # the clip's first frames skipped as glitches (``_leading_jumps``)

    def summary(self) -> dict:
        t = self.tracking
        out = t.summary()
        per_frame = self.fitted_error.mean(axis=1) if self.fitted_error.size else np.zeros(0)
        out.update(
            method="samcon",
            segments=len(self.segment_cost),
            segment_seconds=t.seconds / max(len(self.segment_cost), 1),
            segment_cost=[float(x) for x in self.segment_cost],
            samples=int(self.samples.sum()),
            samples_per_segment=[int(x) for x in self.samples],
            retries=self.retries,
            skipped_frames=self.skipped,
            workers=self.workers,
            wall_seconds=self.wall,
            straight_run_exact=self.exact,
            fitted_mean_joint_error_cm=float(per_frame.mean() * 100) if len(per_frame) else 0.0,
            fitted_max_frame_error_cm=float(per_frame.max() * 100) if len(per_frame) else 0.0,
            min_pelvis_height_ratio=float(self.pelvis_ratio.min()) if len(self.pelvis_ratio) else 1.0,
        )
        return out


@dataclass
class _Candidate:
    state: np.ndarray  # mjSTATE_INTEGRATION
    cost: float
    parent: int  # index into the previous segment's kept candidates (-1: the start)
    correction: np.ndarray  # (dofs,) the correction of the segment that led here


def samcon(
    character: Character,
    motion: Motion,
    *,
    seconds: float | None = None,
    samples: int = 200,
    keep: int = 20,
    iterations: int = 2,
    sigma: float = 0.05,
    lost_cost: float = LOST_COST,
    segment: float = SEGMENT_SECONDS,
    workers: int = 1,
    seed: int = 0,
    frequency: float = 5.0,
    cutoff: float | None = 8.0,
    progress: Callable[[int, int, float], None] | None = None,
) -> Samcon:
    """Track ``motion`` (from its first smooth frame) for ``seconds`` by SAMCON (see the module's description).

    ``samples`` per segment in ``iterations`` rounds, ``keep`` candidates kept, corrections of spread
    ``sigma`` radians at first, ``workers`` threads; the servos' natural ``frequency`` (Hz: the character's
    gains scaled to it for the legs and trunk, softer than its stable PD's, so that a correction of
    ``sigma`` is a torque of the limits' scale rather than beyond them; the arms and head, which follow,
    keep the character's own). ``progress(segment, segments, cost)`` after each
    segment. The result's ``tracking.controls`` is the straight run's control record.

    A clip whose first frames jump (``_leading_jumps``) is tracked from the first frame after them
    (the result's ``skipped``): such a frame is no pose a body passes through, and starting from it with
    its finite-difference velocity starts the character falling (the bundled CMU 12_01's left arm
    turns 1.4 rad between frames 0 and 1, its centre of mass drops 4 cm: lost at 0.3 s).
    """
    _checked(character, motion, seconds, samples, keep, iterations, sigma, segment, workers)
    skipped = _leading_jumps(character, motion)
    motion = motion[skipped:]
    duration = _checked(character, motion, seconds, samples, keep, iterations, sigma, segment, workers)
    sampler = _Sampler(character, motion, duration, segment, frequency, cutoff, sigma, iterations, workers, seed)
    began = time.perf_counter()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        history, retries = sampler.search(pool, samples, keep, lost_cost, progress)
    return sampler.result(motion, _best_path(history), retries, began, skipped)


def _leading_jumps(character: Character, motion: Motion) -> int:
    """How many of the clip's first frames (at most a tenth of a second, and leaving two) jump to the next:
    some hinge moves more than ``JUMP`` times the clip's median per-frame peak speed. A robust measure
    (the median over the clip) of what the clip itself does, so neither its frame rate nor its style
    matters; a low-pass filter would only smear the jump over the next frames' velocities."""
    hinge = np.array([d.kind == "hinge" for d in character.dofs])
    if motion.num_frames < 3 or not hinge.any():
        return 0
    q = qpos_from_motion(character, motion)[:, character.dof_qpos][:, hinge]
    speed = np.abs(np.diff(q, axis=0)).max(axis=1)  # radians per frame, the fastest hinge
    jumps = speed > JUMP * max(float(np.median(speed)), 1e-9)
    limit = min(max(int(round(0.1 * motion.fps)), 1), motion.num_frames - 2)
    skipped = 0
    while skipped < limit and jumps[skipped]:
        skipped += 1
    return skipped


class _Sampler:
    """One SAMCON problem: the servo model, the reference's targets and features, the segments, the
    sampling state (random draws, samples per segment) and a ``MjData`` per worker."""

    def __init__(
        self,
        c: Character,
        motion: Motion,
        duration: float,
        segment: float,
        frequency: float,
        cutoff: float | None,
        sigma: float,
        iterations: int,
        workers: int,
        seed: int,
    ) -> None:
        mujoco = require_mujoco()
        self.mujoco, self.c, self.iterations, self.workers = mujoco, c, iterations, workers
        self.ref = _Reference(c, motion, cutoff, build_model(c))
        self.steps = steps = int(round(duration / c.timestep))
        seg_steps = max(int(round(segment / c.timestep)), 1)
        self.bounds = bounds = np.arange(0, steps, seg_steps).tolist() + [steps]
        q_ref, v_ref, _, _ = self.ref.at(np.arange(steps + 1) * c.timestep)
        # one step ahead, plus kv / kp of the reference's velocity: the servo's force is then
        # kp (q_ref - q) + kv (qdot_ref - qdot), PD toward the reference's position and velocity
        ratio = np.array([1.0 if c.segments[d.joint] in STIFF else frequency / c.frequency for d in c.dofs])
        kp, kv = c.kp * ratio**2, c.kd * ratio
        self.targets = targets = q_ref[1:, c.dof_qpos] + (kv / kp) * v_ref[1:, c.dof_qvel]
        hinge = np.array([d.kind == "hinge" for d in c.dofs])
        margin = np.where(hinge, _MARGIN, 0.1 * c.height)
        self.lo, self.hi = targets.min(axis=0) - margin, targets.max(axis=0) + margin
        self.xml = mjcf(c, servos=Servos(kp, kv, np.stack([self.lo, self.hi], axis=1)), integrator="implicitfast")
        self.model = model = mujoco.MjModel.from_xml_string(self.xml)
        self.spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        self.size = mujoco.mj_stateSize(model, self.spec)
        start = mujoco.MjData(model)
        self.qpos0, self.qvel0 = _initial_state(c, model, start, q_ref[0], v_ref[0])
        self.state0 = np.empty(self.size)
        mujoco.mj_getState(model, start, self.state0, self.spec)
        self.features = _Features(c, model)
        self.want = self.features.reference(q_ref[bounds[1:]], v_ref[bounds[1:]])
        self.datas = [mujoco.MjData(model) for _ in range(workers)]
        self.rng = np.random.default_rng(seed)
        spread = np.array([SPREAD.get(c.segments[d.joint], 1.0) for d in c.dofs])
        self.spread0 = np.where(hinge, sigma, 0.0) * spread
        self.counts = np.zeros(len(bounds) - 1, np.int64)  # samples simulated per segment

    def run(
        self, chunk: list[tuple[np.ndarray, np.ndarray]], data: Any, s0: int, s1: int
    ) -> list[tuple[np.ndarray, dict]]:
        """Simulate steps ``s0:s1`` from each ``(state, correction)`` in ``data``: the end states and features."""
        mujoco, model, spec = self.mujoco, self.model, self.spec
        out = []
        for state, correction in chunk:
            mujoco.mj_setState(model, data, state, spec)
            u = np.clip(self.targets[s0:s1] + correction, self.lo, self.hi)
            for row in u:  # sequential by nature: each step needs the last
                data.ctrl[:] = row
                mujoco.mj_step(model, data)
            end = np.empty(self.size)
            mujoco.mj_getState(model, data, end, spec)
            out.append((end, self.features.measure(data)))
        return out

    def sample(self, pool: ThreadPoolExecutor, k: int, kept: list[_Candidate], n: int) -> list[_Candidate]:
        """``n`` samples of segment ``k`` from the ``kept`` candidates, in ``iterations`` rounds, by cost."""
        s0, s1, workers = self.bounds[k], self.bounds[k + 1], self.workers
        mean = np.mean([cand.correction for cand in kept], axis=0)
        spread = self.spread0.copy()
        out: list[_Candidate] = []
        per_round = max(n // self.iterations, 1)
        for _ in range(self.iterations):
            corrections = mean + spread * self.rng.standard_normal((per_round, len(self.c.dofs)))
            parents = np.arange(per_round) % len(kept)
            jobs = [(kept[p].state, corrections[i]) for i, p in enumerate(parents)]
            chunks = [jobs[w::workers] for w in range(workers)]
            done = list(pool.map(self.run, chunks, self.datas, [s0] * workers, [s1] * workers))
            results: list[tuple[np.ndarray, dict]] = [None] * per_round  # type: ignore[list-item]
            for w, part in enumerate(done):
                for j, r in enumerate(part):
                    results[w + j * workers] = r
            cost = self.features.cost([r[1] for r in results], self.want, k)
            self.counts[k] += per_round
            out += [_Candidate(r[0], float(cost[i]), int(parents[i]), corrections[i]) for i, r in enumerate(results)]
            mean, spread = _update(corrections, cost, mean, self.spread0)
        return sorted(out, key=lambda cand: cand.cost)

    def search(
        self,
        pool: ThreadPoolExecutor,
        samples: int,
        keep: int,
        lost_cost: float,
        progress: Callable[[int, int, float], None] | None,
    ) -> tuple[list[list[_Candidate]], int]:
        """Every segment's kept candidates, going back where the character was lost; and the retries."""
        bounds, timestep = self.bounds, self.c.timestep
        start_candidate = _Candidate(self.state0, 0.0, -1, np.zeros(len(self.c.dofs)))
        segments = len(bounds) - 1
        history: list[list[_Candidate]] = []
        level = np.zeros(segments, np.int64)  # samples * 2**level: raised where the character was lost
        retries = 0
        budget = max(MAX_RETRIES, segments // 10)
        k = 0
        while k < segments:  # sequential by nature: each segment starts from the last one's candidates
            kept = history[k - 1] if k else [start_candidate]
            ranked = self.sample(pool, k, kept, samples * 2 ** int(level[k]))
            recent = [h[0].cost for h in history[-10:]]
            if len(recent) >= 3 and ranked[0].cost > 2 * float(np.median(recent)):  # a hard segment: sample more
                ranked = sorted(ranked + self.sample(pool, k, kept, samples), key=lambda cand: cand.cost)
            alive = [cand for cand in ranked if np.isfinite(cand.cost)][:keep]
            lost = not alive or (alive[0].cost > lost_cost and retries < budget)
            if lost:  # every sample fell, or the best is far off: go back two segments, sample them more densely
                if retries >= budget:
                    raise PhysicsError(
                        f"SAMCON lost the character at {bounds[k + 1] * timestep:.2f} s: every sample fell "
                        f"after {retries} retries (try more samples)"
                    )
                retries += 1
                back = max(k - 2, 0)
                level[back : k + 1] = np.minimum(level[back : k + 1] + 1, 2)
                del history[back:]
                k = back
                continue
            history.append(alive)
            k += 1
            if progress is not None:
                progress(k, segments, alive[0].cost)
        return history, retries

    def result(self, motion: Motion, path: list[_Candidate], retries: int, began: float, skipped: int) -> Samcon:
        """The path's controls re-simulated in one straight run, as a control record, tracking and report."""
        c, bounds, steps = self.c, self.bounds, self.steps
        ctrl = np.concatenate(
            [
                np.clip(self.targets[s0:s1] + cand.correction, self.lo, self.hi)
                for cand, s0, s1 in zip(path, bounds[:-1], bounds[1:])
            ]
        )
        qpos, actuator, passive, final = _straight_run(
            self.mujoco, self.model, self.qpos0, self.qvel0, ctrl, self.spec, self.size
        )
        wall = time.perf_counter() - began
        exact = bool(np.array_equal(final, path[-1].state))
        record = ControlRecord(
            self.xml,
            c.timestep,
            self.qpos0,
            self.qvel0,
            ctrl,
            qpos,
            skeleton_text(motion),
            motion.offset_rule,
            c.up.name,
            c.metres_per_unit,
            motion.fps,
            method="samcon",
            assist="none",
        )
        frames = qpos[output_steps(steps, c.timestep, motion.fps)]
        errors = _errors(c, self.ref, frames, motion.fps)
        tracking = Tracking(
            c,
            motion_from_qpos(c, frames, motion.frame_time, reference=motion),
            frames,
            **errors._asdict(),
            assist_force=np.zeros(len(frames)),
            assist_torque=np.zeros(len(frames)),
            seconds=steps * c.timestep,
            wall=wall,
            steps=steps,
            assist="none",
            controls=record,
            peak_torque=actuator,
            peak_passive=passive[c.dof_qvel],
        )
        fitted, ratio = _judged(c, self.ref, frames, motion.fps)
        cost = np.array([cand.cost for cand in path])
        return Samcon(tracking, cost, self.counts, self.workers, wall, exact, fitted, ratio, retries, skipped)


def _best_path(history: list[list[_Candidate]]) -> list[_Candidate]:
    """The best last candidate's path, followed back segment by segment (each candidate names its parent)."""
    path: list[_Candidate] = []
    i = 0
    for k in range(len(history) - 1, -1, -1):
        cand = history[k][i]
        path.append(cand)
        i = cand.parent
    path.reverse()
    return path


def _checked(
    c: Character,
    motion: Motion,
    seconds: float | None,
    samples: int,
    keep: int,
    iterations: int,
    sigma: float,
    segment: float,
    workers: int,
) -> float:
    if motion.num_frames < 2:
        raise PhysicsError("SAMCON needs a clip of 2 frames or more")
    if motion.skeleton != c.skeleton:
        raise PhysicsError("the motion's skeleton is not the character's")
    duration = motion.duration if seconds is None else float(seconds)
    if not (np.isfinite(duration) and duration > 0):
        raise PhysicsError(f"seconds must be a positive number, got {seconds!r}")
    for label, value in (("samples", samples), ("keep", keep), ("iterations", iterations), ("workers", workers)):
        if int(value) != value or value < 1:
            raise PhysicsError(f"{label} must be a whole number of 1 or more, got {value!r}")
    if samples < iterations:
        raise PhysicsError(f"samples ({samples}) must be at least iterations ({iterations})")
    if not (np.isfinite(sigma) and sigma >= 0 and np.isfinite(segment) and segment > 0):
        raise PhysicsError(f"sigma must be 0 or more and segment positive, got {sigma!r}, {segment!r}")
    return duration


def _initial_state(c: Character, model: Any, data: Any, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference's first state, raised onto the ground if it starts in it."""
    mujoco = require_mujoco()
    data.qpos[:] = q
    data.qvel[:] = v
    mujoco.mj_kinematics(model, data)
    lowest = _lowest_geom(model, data)
    if lowest < c.ground:
        for a in c.root_qpos.values():
            data.qpos[a + 2] += c.ground - lowest
    return data.qpos.copy(), data.qvel.copy()


def _update(
    corrections: np.ndarray, cost: np.ndarray, mean: np.ndarray, spread0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The sampling distribution moved toward the best quarter (CMA-ES's log weights; a diagonal spread
    from the elite's deviations about the old mean, kept between a fifth and twice the first)."""
    finite = np.flatnonzero(np.isfinite(cost))
    if len(finite) < 2:
        return mean, spread0
    elite = finite[np.argsort(cost[finite], kind="stable")][: max(len(finite) // 4, 2)]
    w = np.log(len(elite) + 0.5) - np.log(np.arange(1, len(elite) + 1))
    w /= w.sum()
    new_mean = w @ corrections[elite]
    spread = np.sqrt(w @ (corrections[elite] - mean) ** 2)
    return new_mean, np.clip(spread, 0.2 * spread0, 2.0 * spread0)


def _straight_run(
    mujoco: Any, model: Any, qpos0: np.ndarray, qvel0: np.ndarray, ctrl: np.ndarray, spec: int, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The controls stepped from the initial state in a fresh ``MjData`` (sequential): the states, the peak
    actuator and passive forces, and the final integration state."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos0
    data.qvel[:] = qvel0
    qpos = np.empty((len(ctrl) + 1, model.nq))
    qpos[0] = data.qpos
    actuator, passive = np.zeros(model.nu), np.zeros(model.nv)
    for i, row in enumerate(ctrl):
        data.ctrl[:] = row
        mujoco.mj_step(model, data)
        qpos[i + 1] = data.qpos
        np.maximum(actuator, np.abs(data.actuator_force), out=actuator)
        np.maximum(passive, np.abs(data.qfrc_passive), out=passive)
    final = np.empty(size)
    mujoco.mj_getState(model, data, final, spec)
    return qpos, actuator, passive, final


class _Features:
    """What the cost compares, measured on a simulated ``MjData`` or the reference's states."""

    def __init__(self, c: Character, model: Any) -> None:
        mujoco = require_mujoco()
        self.mujoco, self.c, self.model = mujoco, c, model
        skel = c.skeleton
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in skel.names]
        self.bodies = np.array(ids, np.int64)
        self.root = int(self.bodies[skel.roots[0]])
        roles = find_roles(skel)
        ends = [j for j in (roles.joints.get(r) for r in ("head", "left_hand", "right_hand")) if j is not None]
        feet = [a for a, _ in c.feet] + [t for _, t in c.feet if t is not None]
        self.ends = self.bodies[np.array(ends + feet, np.int64)] if ends + feet else self.bodies[:1]
        self.feet = self.bodies[np.array(feet, np.int64)] if feet else self.bodies[:1]
        self.ref_data = mujoco.MjData(model)

    def measure(self, data: Any) -> dict:
        """The features of ``data``'s current state (its position and velocity stages recomputed)."""
        mujoco = self.mujoco
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)
        mujoco.mj_comVel(self.model, data)
        mujoco.mj_subtreeVel(self.model, data)
        return {
            "root": data.xpos[self.root].copy(),
            "rot": data.xmat[self.bodies].reshape(-1, 3, 3).copy(),
            "ends": data.xpos[self.ends].copy(),
            "feet": data.xpos[self.feet].copy(),
            "com": data.subtree_com[self.root].copy(),
            "vcom": data.subtree_linvel[self.root].copy(),
        }

    def reference(self, q: np.ndarray, v: np.ndarray) -> list[dict]:
        """The features of the reference at each segment's end."""
        out = []
        for qi, vi in zip(q, v):
            self.ref_data.qpos[:] = qi
            self.ref_data.qvel[:] = vi
            out.append(self.measure(self.ref_data))
        return out

    def cost(self, measured: list[dict], want: list[dict], k: int) -> np.ndarray:
        """Each sample's cost at the end of segment ``k`` (infinite for one that fell)."""
        w = want[k]
        stack = {key: np.stack([m[key] for m in measured]) for key in w}
        root = stack["root"]
        r_root = stack["rot"][:, self.c.skeleton.roots[0]]
        rel = np.einsum("nji,nbjk->nbik", r_root, stack["rot"])  # each body relative to the root
        w_root = w["rot"][self.c.skeleton.roots[0]]
        w_rel = np.einsum("ji,bjk->bik", w_root, w["rot"])
        pose = _angle(np.einsum("nbji,bjk->nbik", rel, w_rel)) ** 2
        root_angle = _angle(np.einsum("nji,jk->nik", r_root, w_root)) ** 2
        ends = np.sum(((stack["ends"] - root[:, None]) - (w["ends"] - w["root"])) ** 2, axis=2)
        balance_sim = stack["com"][:, :2] - stack["feet"][:, :, :2].mean(axis=1)
        balance_ref = w["com"][:2] - w["feet"][:, :2].mean(axis=0)
        weights = COST_WEIGHTS
        cost = (
            weights["pose"] * pose.mean(axis=1)
            + weights["root_rotation"] * root_angle
            + weights["root_position"] * np.sum((root - w["root"]) ** 2, axis=1)
            + weights["end_effectors"] * ends.mean(axis=1)
            + weights["com"] * np.sum((stack["com"] - w["com"]) ** 2, axis=1)
            + weights["com_velocity"] * np.sum((stack["vcom"] - w["vcom"]) ** 2, axis=1)
            + weights["balance"] * np.sum((balance_sim - balance_ref) ** 2, axis=1)
        )
        ground = self.c.ground
        fell = (root[:, 2] - ground) < FALL_HEIGHT * (w["root"][2] - ground)
        return np.where(fell | ~np.isfinite(cost), np.inf, cost)


def _angle(r: np.ndarray) -> np.ndarray:
    """The rotation angles of rotation matrices ``(..., 3, 3)``."""
    return np.arccos(np.clip((np.trace(r, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0))


def _judged(c: Character, ref: _Reference, frames: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The issue's measures: joint position errors (metres) after one rigid fit of the whole run onto the clip
    (Kabsch on all frames' joints), and the root's height over the reference's per frame."""
    times = np.arange(len(frames)) / fps
    q_want, _, _, _ = ref.at(times, clip=True)
    parents = c.skeleton.parents
    sim = forward_kinematics(parents, *local_from_qpos(c, frames)).positions * c.metres_per_unit
    want = forward_kinematics(parents, *local_from_qpos(c, q_want)).positions * c.metres_per_unit
    a, b = sim.reshape(-1, 3), want.reshape(-1, 3)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((b - cb).T @ (a - ca))
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    fitted = (a - ca) @ rot.T + cb
    error = np.linalg.norm(fitted - b, axis=1).reshape(sim.shape[:2])
    root = c.root_qpos[int(c.skeleton.roots[0])]
    ratio = (frames[:, root + 2] - c.ground) / np.maximum(q_want[:, root + 2] - c.ground, 1e-9)
    return error, ratio
