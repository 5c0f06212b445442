"""Cable geometry and the wrench matrix W (paper Eq. 3), batched.

Shapes: ``rho`` is (..., p) base positions in m, ``pose`` is (..., 3) platform
pose (x m, y m, phi rad, counter-clockwise). Leading axes broadcast. q cables.

Sign convention: u_i is the unit vector from the platform attachment B_i to the
exit point A_i, so cable i pulls the platform with force tau_i u_i and the base
with -tau_i u_i. The cables exert ``w = W tau`` on the platform; W's column i is
[u_i, r_i x u_i] with r_i = R(phi) b_i the attachment arm in the world frame
(``x^T E^T y`` of the paper is the 2-D cross product x x y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic import inputs
from mcdpr_sim.robot import Robot

#: Cables shorter than this (m) have no defined direction: the platform sits on the exit.
MIN_CABLE_LENGTH = 1e-9


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2-D cross product a_x b_y - a_y b_x over the last axis (= a^T E^T b)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def rotation(phi: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 2, 2) for angles phi (...) in rad."""
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


@dataclass(frozen=True)
class CableGeometry:
    """Cable geometry at a batch of configurations (shapes with q cables).

    exits [..., q, 2] m, attachments [..., q, 2] m (world), r [..., q, 2] m
    (attachment minus P, world), length [..., q] m, u [..., q, 2] unit vector
    attachment -> exit (zero where ``degenerate``), degenerate [..., q] bool
    (length below MIN_CABLE_LENGTH).
    """

    exits: np.ndarray
    attachments: np.ndarray
    r: np.ndarray
    length: np.ndarray
    u: np.ndarray
    degenerate: np.ndarray


def exit_points(robot: Robot, rho: np.ndarray) -> np.ndarray:
    """World exit points (..., q, 2) in m for base positions rho (..., p)."""
    a = robot.arrays
    rho = np.asarray(rho, float)
    ex = np.broadcast_to(a.exit_local, rho.shape[:-1] + a.exit_local.shape).copy()
    ex[..., 0] += rho[..., a.cable_base]
    return ex


def cable_geometry(robot: Robot, rho: np.ndarray, pose: np.ndarray) -> CableGeometry:
    """Cable vectors, lengths and unit directions; see CableGeometry."""
    a = robot.arrays
    rho, pose = inputs.configuration(robot, rho, pose)
    batch = np.broadcast_shapes(rho.shape[:-1], pose.shape[:-1])
    rho = np.broadcast_to(rho, batch + rho.shape[-1:])
    pose = np.broadcast_to(pose, batch + (3,))
    R = rotation(pose[..., 2])                                  # (..., 2, 2)
    r = np.einsum("...ij,qj->...qi", R, a.attach_local)          # (..., q, 2)
    att = pose[..., None, :2] + r
    ex = exit_points(robot, rho)
    vec = ex - att
    length = np.linalg.norm(vec, axis=-1)
    degenerate = length < MIN_CABLE_LENGTH
    u = vec / np.where(degenerate, 1.0, length)[..., None]
    u = np.where(degenerate[..., None], 0.0, u)
    return CableGeometry(exits=ex, attachments=att, r=r, length=length, u=u, degenerate=degenerate)


def wrench_matrix_from(geo: CableGeometry) -> np.ndarray:
    """W (..., 3, q) from a CableGeometry: rows force x, force y (N per N), moment (m)."""
    return np.concatenate([np.swapaxes(geo.u, -1, -2), cross2(geo.r, geo.u)[..., None, :]], axis=-2)


def wrench_matrix(robot: Robot, rho: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Wrench matrix W (..., 3, q): w = W tau is the cables' wrench on the platform (Eq. 3)."""
    return wrench_matrix_from(cable_geometry(robot, rho, pose))


def cable_lengths(robot: Robot, rho: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Cable lengths (..., q) in m."""
    return cable_geometry(robot, rho, pose).length
