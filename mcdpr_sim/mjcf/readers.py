"""Readers of MjData in the paper frame: cable lengths and tensions, the simulator's own W,
platform pose, base positions and tilt, foot forces, clearances and tipping moments."""

from __future__ import annotations

import mujoco
import numpy as np

from mcdpr_sim.analytic.geometry import cross2
from mcdpr_sim.mjcf import frames
from mcdpr_sim.mjcf.names import ModelIndex


def tendon_lengths(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Cable (tendon) lengths (q,) in m, as of the last mj_forward/mj_step."""
    return data.ten_length[idx.tendon].copy()


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense tendon Jacobian (ntendon, nv), d length / d qvel."""
    # MuJoCo 4.x keeps the sparse layout in MjModel; 3.x in MjData, or ten_J is dense there.
    layout = model if hasattr(model, "ten_J_rownnz") else data
    if layout is data and data.ten_J.size == model.ntendon * model.nv:
        return np.array(data.ten_J).reshape(model.ntendon, model.nv)
    J = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(J, data.ten_J, layout.ten_J_rownnz, layout.ten_J_rowadr, layout.ten_J_colind)
    return J


def wrench_matrix(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """The simulator's own W (3, q): ``-J[:, platform dofs].T`` in the paper frame."""
    J = tendon_jacobian(model, data)
    return frames.wrench_matrix_from_tendon_jacobian(J[np.ix_(idx.tendon, idx.platform_dof)])


def cable_tensions(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Tensions (q,) in N the tendon motors applied in the last step."""
    return frames.tension_from_actuator_force(data.actuator_force[idx.tension_actuator])


def platform_pose(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Platform pose (3,) (x m, y m, phi rad CCW)."""
    return data.qpos[idx.platform_qpos].copy()


def base_positions(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Base positions rho (p,) in m (slide x qpos = world x of the hinge)."""
    return data.qpos[idx.base_qpos[:, 0]].copy()


def base_tilt(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Base tilt angles (p,) in rad, paper CCW (0 upright; > 0 rocks onto the left foot)."""
    return data.qpos[idx.base_qpos[:, 2]].copy()


def foot_normal_forces(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Normal force (F,) in N the floor pushes on each foot (0 when not touching)."""
    out = np.zeros(len(idx.foot_geom))
    pos = {int(g): k for k, g in enumerate(idx.foot_geom)}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        k = pos.get(int(c.geom1), pos.get(int(c.geom2)))
        if k is None or c.efc_address < 0:
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        out[k] += f6[0]
    return out


def base_normal_forces(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> tuple[np.ndarray, np.ndarray]:
    """Normal forces (left (p,), right (p,)) in N at each base's extreme contacts."""
    f = foot_normal_forces(model, data, idx)
    return f[idx.foot_left], f[idx.foot_right]


def foot_clearance(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex,
                   distmax: float = 1.0) -> np.ndarray:
    """Signed foot-floor distance (F,) in m (mj_geomDistance; < 0 is penetration)."""
    if idx.floor_geom < 0:
        raise ValueError("the model has no floor geom; build it with scene=True")
    return np.array([mujoco.mj_geomDistance(model, data, int(g), idx.floor_geom, distmax, None)
                     for g in idx.foot_geom])


def tipping_moments(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's tipping moments (m_Cl (p,), m_Cr (p,)) in N m (paper Eq. 7, CCW +).

    Computed from MuJoCo's own state only: body mass and centre of mass
    (``xipos``), the lowest points of the extreme feet, the exit and attachment
    site positions and the tensions the tendon motors applied. The base stands
    while m_Cl <= 0 <= m_Cr.
    """
    g = float(-model.opt.gravity[2])
    p = len(idx.base_body)
    tau = cable_tensions(data, idx)
    ex = frames.point_from_mj(data.site_xpos[idx.exit_site])
    att = frames.point_from_mj(data.site_xpos[idx.attach_site])
    vec = ex - att
    u = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
    feet = frames.point_from_mj(data.geom_xpos[idx.foot_geom])
    feet[:, 1] -= model.geom_size[idx.foot_geom, 0]
    cable_base = np.array([int(np.flatnonzero(idx.base_body == model.site_bodyid[s])[0]) for s in idx.exit_site])
    out = []
    for col in (idx.foot_left, idx.foot_right):
        m = np.zeros(p)
        for j in range(p):
            c = feet[col[j]]
            b = idx.base_body[j]
            cog = frames.point_from_mj(data.xipos[b])
            m[j] = cross2(cog - c, np.array([0.0, -model.body_mass[b] * g]))
            sel = cable_base == j
            m[j] += np.sum(cross2(c - ex[sel], tau[sel, None] * u[sel]))
        out.append(m)
    return out[0], out[1]



def foot_contact_forces(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> tuple[np.ndarray, np.ndarray]:
    """Ground forces on each foot (normal (F,), tangential (F,)) in N, paper frame.

    normal: the floor's push along +y (= ``foot_normal_forces``, 0 when not touching); tangential:
    its force on the foot along +x (friction; 0 on a frictionless foot). From ``mj_contactForce``
    rotated out of the contact frame, signed as the force on the foot whichever geom it is.
    """
    normal, tangential = np.zeros(len(idx.foot_geom)), np.zeros(len(idx.foot_geom))
    pos = {int(g): k for k, g in enumerate(idx.foot_geom)}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        k1, k2 = pos.get(int(c.geom1)), pos.get(int(c.geom2))
        k = k2 if k2 is not None else k1
        if k is None or c.efc_address < 0:
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        # Contact-frame force on geom2 (the normal points from geom1 to geom2); frame rows: axes.
        world = np.asarray(c.frame).reshape(3, 3).T @ f6[:3]
        if k2 is None:                           # the foot is geom1: it feels the opposite force
            world = -world
        normal[k] += f6[0]
        tangential[k] += world[0]
    return normal, tangential
