"""Control records: every simulated result as the controls that made it, replayable by anyone.

A :class:`ControlRecord` (``--save-controls CTRL.npz``) holds the simulated model as MJCF text
(``mjcf``), its ``timestep``, the initial state ``qpos0`` and ``qvel0``, the value set in
``data.ctrl`` before each ``mj_step`` (``ctrl``, ``(steps, nu)``) and the states it went through
(``qpos``, ``(steps + 1, nq)``). Replaying it is: load the model from the XML, set ``qpos0`` and
``qvel0`` in a fresh ``MjData``, and step it with those controls, applying no other force
(:meth:`ControlRecord.replay`); MuJoCo is deterministic, so the replay reproduces ``qpos``.

:meth:`ControlRecord.check_rules` checks the model and controls against the rules of a
simulation without assistance (``assist="none"``): no actuator on a free root, the root joints
without damping, armature, stiffness or friction loss, no equality constraints, mocap bodies,
tendons, gravity compensation or fluid forces, no geometry outside the character but one level
floor, friction at most 2, standard gravity, every control within its actuator's range and every
actuator's force bounded. It returns the rules broken, one line each (none: the run is honest).

To write the states as BVH the record also holds the reference's skeleton as BVH text (its
hierarchy and first frame, ``skeleton``, read with the offsets rule ``offset_rule``), the file's
``up`` axis, ``metres_per_unit`` and the output frame rate ``fps``: :meth:`ControlRecord.motion`
gives the recorded states at that rate, as :func:`~kinema.physics.track` writes them. Plain
arrays and strings only: loading a record never runs code (``numpy.load(allow_pickle=False)``).
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..errors import PhysicsError
from ..io._npz import read_members, write_arrays
from ..motion import Motion

GRAVITY_TOLERANCE = 0.01  # m/s^2 from (0, 0, -9.81)
STANDARD_GRAVITY = 9.81
MAX_FRICTION = 2.0
_ARRAYS = ("timestep", "qpos0", "qvel0", "ctrl", "qpos", "fps", "metres_per_unit")
_TEXTS = ("mjcf", "skeleton", "offset_rule", "up", "method", "assist")


class Replay(NamedTuple):
    """A record replayed: the states and the largest forces seen."""

    qpos: np.ndarray  # (steps + 1, nq)
    actuator_peak: np.ndarray  # (nu,) the largest |actuator force| (N m for a hinge, N for a slide)
    passive_peak: np.ndarray  # (nv,) the largest |passive joint force| (the joints' damping)


def output_steps(steps: int, timestep: float, fps: float) -> np.ndarray:
    """The physics steps whose states are the output frames: frame ``k`` at ``k / fps`` seconds, for every
    frame before the end of ``steps`` steps."""
    frames = int(np.floor(steps * timestep * fps + 1e-9))
    return np.round(np.arange(frames) / fps / timestep).astype(np.int64)


@dataclass(frozen=True, eq=False)
class ControlRecord:
    """A simulation as its model, initial state, controls and states (see the module's description)."""

    mjcf: str
    timestep: float
    qpos0: np.ndarray  # (nq,)
    qvel0: np.ndarray  # (nv,)
    ctrl: np.ndarray  # (steps, nu): data.ctrl before each mj_step
    qpos: np.ndarray  # (steps + 1, nq): the states, qpos0 first
    skeleton: str  # BVH text: the reference's hierarchy and first frame
    offset_rule: str
    up: str
    metres_per_unit: float
    fps: float  # the output motion's frame rate
    method: str = ""  # what made the controls ("stable-pd", "samcon")
    assist: str = "none"

    @property
    def steps(self) -> int:
        return int(len(self.ctrl))

    def save(self, path: str | os.PathLike) -> None:
        """Write the record as an ``.npz`` (whole or not at all)."""
        arrays = {
            "mjcf": np.str_(self.mjcf),
            "timestep": np.float64(self.timestep),
            "qpos0": np.asarray(self.qpos0, np.float64),
            "qvel0": np.asarray(self.qvel0, np.float64),
            "ctrl": np.asarray(self.ctrl, np.float64),
            "qpos": np.asarray(self.qpos, np.float64),
            "skeleton": np.str_(self.skeleton),
            "offset_rule": np.str_(self.offset_rule),
            "up": np.str_(self.up),
            "metres_per_unit": np.float64(self.metres_per_unit),
            "fps": np.float64(self.fps),
            "method": np.str_(self.method),
            "assist": np.str_(self.assist),
        }
        write_arrays(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> ControlRecord:
        """The record saved at ``path``; a file that is not one (damaged, foreign) is one :class:`PhysicsError` line."""
        name = os.fspath(path)
        members = read_members(name, "control record", PhysicsError)
        missing = [k for k in _ARRAYS + _TEXTS if k not in members]
        if missing:
            raise PhysicsError(f"{name}: not a control record (no {', '.join(map(repr, missing))} in the archive)")
        for key in _TEXTS:
            if members[key].shape or members[key].dtype.kind != "U":
                raise PhysicsError(f"{name}: {key} must be a string, got {members[key].dtype} {members[key].shape}")
        for key in ("timestep", "fps", "metres_per_unit"):
            v = members[key]
            if v.shape or v.dtype.kind != "f" or not (np.isfinite(v) and v > 0):
                raise PhysicsError(f"{name}: {key} must be a positive number, got {v!r}")
        for key, ndim in (("qpos0", 1), ("qvel0", 1), ("ctrl", 2), ("qpos", 2)):
            v = members[key]
            if v.ndim != ndim or v.dtype.kind != "f":
                raise PhysicsError(f"{name}: {key} must be {ndim}-D numbers, got {v.dtype} {v.shape}")
        qpos, ctrl, qpos0 = members["qpos"], members["ctrl"], members["qpos0"]
        if len(qpos) != len(ctrl) + 1 or qpos.shape[1] != len(qpos0):
            raise PhysicsError(
                f"{name}: qpos must be (steps + 1, nq) = ({len(ctrl) + 1}, {len(qpos0)}), got {qpos.shape}"
            )
        return cls(
            str(members["mjcf"]),
            float(members["timestep"]),
            qpos0.astype(np.float64),
            members["qvel0"].astype(np.float64),
            ctrl.astype(np.float64),
            qpos.astype(np.float64),
            str(members["skeleton"]),
            str(members["offset_rule"]),
            str(members["up"]),
            float(members["metres_per_unit"]),
            float(members["fps"]),
            str(members["method"]),
            str(members["assist"]),
        )

    def model(self) -> Any:
        """The MuJoCo model of the XML; its size must be the record's."""
        from .export import require_mujoco

        mujoco = require_mujoco()
        try:
            model = mujoco.MjModel.from_xml_string(self.mjcf)
        except ValueError as exc:
            raise PhysicsError(f"the control record's model does not compile: {' '.join(str(exc).split())}") from None
        if model.nq != len(self.qpos0) or model.nv != len(self.qvel0) or model.nu != self.ctrl.shape[1]:
            raise PhysicsError(
                f"the control record's model has nq {model.nq}, nv {model.nv}, nu {model.nu}; its arrays "
                f"{len(self.qpos0)}, {len(self.qvel0)}, {self.ctrl.shape[1]}"
            )
        if model.opt.timestep != self.timestep:
            raise PhysicsError(f"the record's timestep {self.timestep} is not its model's {model.opt.timestep}")
        return model

    def replay(self) -> Replay:
        """Step the model from the initial state with the recorded controls, no other force (sequential: each
        step needs the last). The states, and the largest actuator and passive forces."""
        from .export import require_mujoco

        mujoco = require_mujoco()
        model = self.model()
        data = mujoco.MjData(model)
        data.qpos[:] = self.qpos0
        data.qvel[:] = self.qvel0
        out = np.empty((self.steps + 1, model.nq))
        out[0] = data.qpos
        actuator = np.zeros(model.nu)
        passive = np.zeros(model.nv)
        step = mujoco.mj_step
        for i, u in enumerate(self.ctrl):
            data.ctrl[:] = u
            step(model, data)
            out[i + 1] = data.qpos
            np.maximum(actuator, np.abs(data.actuator_force), out=actuator)
            np.maximum(passive, np.abs(data.qfrc_passive), out=passive)
        return Replay(out, actuator, passive)

    def check_rules(self) -> list[str]:
        """The rules of an unassisted simulation that the model or the controls break (see the module)."""
        return rule_violations(self.model(), self.ctrl)

    def character(self) -> Any:
        """A character of the record's skeleton, enough to turn its states into motion (the geometry and
        masses are those of the skeleton's one frame, not the simulated ones)."""
        from .character import build_character

        return build_character(self.reference(), up=self.up, metres_per_unit=self.metres_per_unit)

    def reference(self) -> Motion:
        """The reference's skeleton and first frame."""
        from ..errors import BVHError
        from ..io.bvh import parse_bvh

        try:
            return parse_bvh(self.skeleton.encode("utf-8"), source="<control record>", offsets=self.offset_rule)
        except (BVHError, ValueError) as exc:
            raise PhysicsError(f"the control record's skeleton is not BVH: {exc}") from None

    def motion(self, qpos: np.ndarray | None = None) -> Motion:
        """The states (``qpos``, default the recorded ones) at the output frame rate, as BVH motion on the
        reference's skeleton."""
        from .qpos import motion_from_qpos

        states = self.qpos if qpos is None else qpos
        c = self.character()
        if c.nq != states.shape[1]:
            raise PhysicsError(f"the control record's skeleton has nq {c.nq}, its states {states.shape[1]}")
        frames = states[output_steps(self.steps, self.timestep, self.fps)]
        return motion_from_qpos(c, frames, 1.0 / self.fps, reference=self.reference())


def skeleton_text(motion: Motion) -> str:
    """BVH text of ``motion``'s skeleton and first frame (exact numbers), for a :class:`ControlRecord`."""
    from ..io.bvh import write_bvh

    out = io.StringIO()
    write_bvh(motion[:1], out)
    return out.getvalue()


def rule_violations(model: Any, ctrl: np.ndarray) -> list[str]:
    """The rules of an unassisted simulation (see the module) that ``model`` and ``ctrl`` ``(steps, nu)`` break."""
    from .export import require_mujoco

    mujoco = require_mujoco()
    out: list[str] = []
    free = int(mujoco.mjtJoint.mjJNT_FREE)
    root_joints = np.flatnonzero(model.jnt_type == free)
    name = lambda kind, i: mujoco.mj_id2name(model, kind, int(i)) or f"#{i}"  # noqa: E731
    joint_name = lambda j: name(mujoco.mjtObj.mjOBJ_JOINT, j)  # noqa: E731
    for a in range(model.nu):
        kind, target = int(model.actuator_trntype[a]), int(model.actuator_trnid[a, 0])
        if kind != int(mujoco.mjtTrn.mjTRN_JOINT):
            out.append(f"actuator {name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)} does not drive a joint")
        elif model.jnt_type[target] == free:
            out.append(f"actuator {name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)} drives the free root {joint_name(target)}")
    for j in root_joints:
        dofs = np.arange(model.jnt_dofadr[j], model.jnt_dofadr[j] + 6)
        for what, values in (
            ("damping", model.dof_damping[dofs]),
            ("armature", model.dof_armature[dofs]),
            ("friction loss", model.dof_frictionloss[dofs]),
            ("stiffness", model.jnt_stiffness[j : j + 1]),
        ):
            if np.any(values != 0):
                out.append(f"the root joint {joint_name(j)} has {what} {np.abs(values).max():g}")
    for what, count in (
        ("equality constraints", model.neq),
        ("mocap bodies", model.nmocap),
        ("tendons", model.ntendon),
        ("explicit contact pairs", model.npair),
    ):
        if count:
            out.append(f"the model has {count} {what}")
    if np.any(model.body_gravcomp != 0):
        out.append("bodies have gravity compensation")
    if model.opt.density != 0 or model.opt.viscosity != 0 or np.any(model.opt.wind != 0):
        out.append("the model has fluid forces (density, viscosity or wind)")
    if model.ngeom and np.any(model.geom_fluid[:, 0] != 0):
        out.append("geoms have fluid interaction")
    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY):
        out.append("gravity is disabled")
    if np.abs(model.opt.gravity - np.array([0.0, 0.0, -STANDARD_GRAVITY])).max() > GRAVITY_TOLERANCE:
        out.append(f"gravity is {list(model.opt.gravity)}, not standard (0, 0, -{STANDARD_GRAVITY})")
    world = np.flatnonzero(model.geom_bodyid == 0)
    level = [g for g in world if model.geom_type[g] == int(mujoco.mjtGeom.mjGEOM_PLANE) and _level(model.geom_quat[g])]
    if len(world) != 1 or len(level) != 1:
        out.append(f"the world has {len(world)} geoms; only one level floor plane may lie outside the character")
    for b in range(1, model.nbody):
        if model.body_parentid[b] == 0 and not (
            model.body_jntnum[b] == 1 and model.jnt_type[model.body_jntadr[b]] == free
        ):
            out.append(f"body {name(mujoco.mjtObj.mjOBJ_BODY, b)} is fixed to the world (not a free character)")
    if model.ngeom and model.geom_friction[:, 0].max() > MAX_FRICTION:
        out.append(f"friction {model.geom_friction[:, 0].max():g} is above {MAX_FRICTION:g}")
    ctrl = np.asarray(ctrl, dtype=np.float64)
    if not np.all(np.isfinite(ctrl)):
        out.append("controls are not all finite")
    for a in range(model.nu):
        label = name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        if not model.actuator_ctrllimited[a]:
            out.append(f"actuator {label} has no control range")
        elif len(ctrl):
            lo, hi = model.actuator_ctrlrange[a]
            if ctrl[:, a].min() < lo or ctrl[:, a].max() > hi:
                used = f"{ctrl[:, a].min():g}..{ctrl[:, a].max():g}"
                out.append(f"actuator {label}'s controls {used} leave its range {lo:g}..{hi:g}")
        if not _force_bounded(mujoco, model, a):
            out.append(f"actuator {label}'s force is not bounded")
    return out


def _level(quat: np.ndarray) -> bool:
    """Whether a plane of orientation ``quat`` faces straight up (its normal +Z)."""
    w, x, y, z = quat
    normal_z = 1 - 2 * (x * x + y * y)
    return bool(normal_z > 1 - 1e-9)


def _force_bounded(mujoco: Any, model: Any, a: int) -> bool:
    """An actuator's force is bounded by its force range, or (a motor) by its gain times its control range."""
    if model.actuator_forcelimited[a]:
        return bool(np.all(np.isfinite(model.actuator_forcerange[a])))
    motor = (
        model.actuator_gaintype[a] == int(mujoco.mjtGain.mjGAIN_FIXED)
        and model.actuator_biastype[a] == int(mujoco.mjtBias.mjBIAS_NONE)
        and model.actuator_dyntype[a] == int(mujoco.mjtDyn.mjDYN_NONE)
    )
    return bool(motor and model.actuator_ctrllimited[a])
