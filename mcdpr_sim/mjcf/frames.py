"""Paper frame <-> MuJoCo frame: the one place that converts between them.

Paper frame (Rasheed et al. 2018): x horizontal, y up, angles and moments about z,
counter-clockwise (CCW) positive, gravity along -y.

MuJoCo frame: the robot moves in the x-z plane, gravity along -z, rotations about
the y axis. A camera on the -y side looking along +y sees x to the right and z up,
i.e. the paper's picture. A rotation of +theta about +y turns +x towards -z
(clockwise in that picture), so a CCW paper angle phi is a MuJoCo rotation of
-phi about +y, and a paper moment m_z is a MuJoCo torque of -m_z about +y.

The generated model puts every hinge on the axis -y (``HINGE_AXIS``), so a hinge's
qpos *is* the paper CCW angle and its generalised force *is* the paper moment; the
slides use +x and +z, so their qpos are the paper x and y. The joint ``ref``
values make qpos the world coordinate (not the offset from the initial pose).

Cable tension: a ``motor`` on the spatial tendon with ``gear = -1``: ``ctrl`` (and
``actuator_force``, in actuation space) is the tension tau >= 0 (N), the tendon
force is ``gear * ctrl = -tau`` (it pulls,
shortening the tendon) and the generalised force on the platform dofs is
``-J_platform^T tau = W tau`` with J the tendon Jacobian (m per unit dof).
"""

from __future__ import annotations

import numpy as np

#: Joint axes in MuJoCo coordinates (body frame = world orientation at rest).
SLIDE_X_AXIS = (1.0, 0.0, 0.0)   # paper +x
SLIDE_Y_AXIS = (0.0, 0.0, 1.0)   # paper +y is MuJoCo +z
HINGE_AXIS = (0.0, -1.0, 0.0)    # qpos = paper CCW angle (rad)

#: Gear of the tension motor on each cable tendon: ctrl = tension (N), pull-only.
TENSION_GEAR = -1.0


def point_to_mj(p: np.ndarray) -> np.ndarray:
    """Paper points (..., 2) (x, y) in m -> MuJoCo points (..., 3) (x, 0, y) in m."""
    p = np.asarray(p, float)
    return np.stack([p[..., 0], np.zeros_like(p[..., 0]), p[..., 1]], -1)


def point_from_mj(p: np.ndarray) -> np.ndarray:
    """MuJoCo points (..., 3) in m -> paper points (..., 2) (x, z) in m; y is dropped."""
    p = np.asarray(p, float)
    return np.stack([p[..., 0], p[..., 2]], -1)


def gravity_to_mj(g: float) -> np.ndarray:
    """Gravity magnitude g (m/s^2, paper -y) -> MuJoCo gravity vector (3,) (0, 0, -g)."""
    return np.array([0.0, 0.0, -float(g)])


def quat_from_angle(phi: float) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a paper CCW angle phi (rad): rotation -phi about +y."""
    return np.array([np.cos(phi / 2.0), 0.0, -np.sin(phi / 2.0), 0.0])


def angle_from_xmat(xmat: np.ndarray) -> np.ndarray:
    """Paper CCW angle (...) in rad of MuJoCo rotation matrices (..., 9) or (..., 3, 3).

    The body's x axis in world is R[:, 0] = (cos phi, 0, sin phi) for a paper CCW phi.
    """
    R = np.asarray(xmat, float).reshape(np.shape(xmat)[:-1] + (3, 3)) if np.shape(xmat)[-1] == 9 \
        else np.asarray(xmat, float)
    return np.arctan2(R[..., 2, 0], R[..., 0, 0])


def wrench_to_mj(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Paper wrench (..., 3) (f_x N, f_y N, m_z N m) -> MuJoCo (force (..., 3), torque (..., 3))."""
    w = np.asarray(w, float)
    z = np.zeros_like(w[..., 0])
    return np.stack([w[..., 0], z, w[..., 1]], -1), np.stack([z, -w[..., 2], z], -1)


def wrench_from_mj(force: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """MuJoCo force and torque (..., 3) -> paper wrench (..., 3) (f_x, f_y, m_z)."""
    f, t = np.asarray(force, float), np.asarray(torque, float)
    return np.stack([f[..., 0], f[..., 2], -t[..., 1]], -1)


def tension_to_ctrl(tau: np.ndarray) -> np.ndarray:
    """Cable tensions (..., q) in N -> tendon motor ctrl (..., q): identity, by the gear sign."""
    return np.asarray(tau, float).copy()


def tension_from_actuator_force(actuator_force: np.ndarray) -> np.ndarray:
    """MuJoCo ``actuator_force`` of a tension motor -> cable tension (N, >= 0 when pulling).

    ``actuator_force`` is in actuation space (gain * ctrl = ctrl for a motor); the gear
    maps it to the tendon force ``gear * actuator_force = -tau``. So it *is* the tension.
    """
    return np.asarray(actuator_force, float).copy()


def wrench_matrix_from_tendon_jacobian(J_platform: np.ndarray) -> np.ndarray:
    """W (..., 3, q) from the platform columns (..., q, 3) of the tendon Jacobian.

    The tendon force -tau maps to generalised forces ``J^T (-tau)`` on the platform
    dofs (paper x, y, CCW phi by the joint axes above), which is ``W tau``.
    """
    return TENSION_GEAR * np.swapaxes(np.asarray(J_platform, float), -1, -2)
