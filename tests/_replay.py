"""Independent checks of a control record (``--save-controls``): MuJoCo's API and NumPy only, no kinema.

Every test that saves a run hands its file to :func:`assert_honest`: the file is read with
``numpy.load`` (no pickles), its model compiled from the XML, stepped from ``qpos0``/``qvel0`` with
the recorded controls and nothing else, and the states compared with the recorded ones bit for bit;
the rules of an unassisted run are checked here, written again from the issue's list, not by
calling :meth:`kinema.physics.ControlRecord.check_rules`.
"""

from __future__ import annotations

import numpy as np


def load_record(path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def replay(mujoco, record: dict) -> tuple[np.ndarray, np.ndarray]:
    """The states ``(steps + 1, nq)`` of the record replayed, and every step's actuator forces ``(steps, nu)``."""
    model = mujoco.MjModel.from_xml_string(str(record["mjcf"]))
    assert model.opt.timestep == float(record["timestep"])
    data = mujoco.MjData(model)
    data.qpos[:] = record["qpos0"]
    data.qvel[:] = record["qvel0"]
    ctrl = record["ctrl"]
    states = [data.qpos.copy()]
    forces = []
    for u in ctrl:
        data.ctrl[:] = u
        mujoco.mj_step(model, data)
        states.append(data.qpos.copy())
        forces.append(data.actuator_force.copy())
    return np.array(states), np.array(forces).reshape(len(ctrl), model.nu)


def broken_rules(mujoco, record: dict) -> list[str]:
    """The issue's rules of ``--assist none``, each checked on the compiled model and the controls."""
    m = mujoco.MjModel.from_xml_string(str(record["mjcf"]))
    ctrl = record["ctrl"]
    broken = []
    free = m.jnt_type == mujoco.mjtJoint.mjJNT_FREE
    actuated = m.actuator_trnid[:, 0]
    if np.any(m.actuator_trntype != mujoco.mjtTrn.mjTRN_JOINT) or np.any(free[actuated]):
        broken.append("an actuator drives the free root (or no joint)")
    root_dofs = np.isin(m.dof_jntid, np.flatnonzero(free))
    if np.any(m.dof_damping[root_dofs]) or np.any(m.dof_armature[root_dofs]) or np.any(m.dof_frictionloss[root_dofs]):
        broken.append("the root has damping, armature or friction loss")
    if np.any(m.jnt_stiffness[free]):
        broken.append("the root has stiffness")
    if m.neq or m.nmocap or m.ntendon:
        broken.append("equality constraints, mocap bodies or tendons")
    if np.any(m.body_gravcomp) or m.opt.density or m.opt.viscosity or np.any(m.opt.wind) or np.any(m.geom_fluid[:, 0]):
        broken.append("gravity compensation or fluid forces")
    world_geoms = np.flatnonzero(m.geom_bodyid == 0)
    if len(world_geoms) != 1 or m.geom_type[world_geoms[0]] != mujoco.mjtGeom.mjGEOM_PLANE:
        broken.append("something besides one floor plane outside the character")
    elif not np.allclose(m.geom_quat[world_geoms[0]], [1, 0, 0, 0]):
        broken.append("the floor is not level")
    fixed_to_world = [b for b in range(1, m.nbody) if m.body_parentid[b] == 0 and not free[m.body_jntadr[b]]]
    if fixed_to_world or m.npair:
        broken.append("a body fixed to the world, or explicit contact pairs")
    if m.geom_friction[:, 0].max() > 2:
        broken.append("friction above 2")
    if (
        not np.allclose(m.opt.gravity, [0, 0, -9.81], atol=0.01)
        or m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
    ):
        broken.append("gravity is not standard")
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    if not np.all(m.actuator_ctrllimited) or np.any(ctrl < lo) or np.any(ctrl > hi):
        broken.append("a control outside its actuator's range")
    if not np.all(m.actuator_forcelimited) or not np.all(np.isfinite(m.actuator_forcerange)):
        broken.append("an actuator force without bound")
    return broken


def assert_honest(mujoco, path) -> dict:
    """Replay ``path`` independently: the states must be the recorded ones exactly, every rule kept, and every
    actuator's force within its force range. Returns the record and the peak force per actuator."""
    record = load_record(path)
    states, forces = replay(mujoco, record)
    assert states.shape == record["qpos"].shape
    assert np.array_equal(states, record["qpos"]), f"replay drifts by {np.abs(states - record['qpos']).max()}"
    assert broken_rules(mujoco, record) == []
    m = mujoco.MjModel.from_xml_string(str(record["mjcf"]))
    peak = np.abs(forces).max(axis=0) if len(forces) else np.zeros(m.nu)
    assert np.all(peak <= np.abs(m.actuator_forcerange).max(axis=1) * (1 + 1e-12))
    return record | {"peak_force": peak}
