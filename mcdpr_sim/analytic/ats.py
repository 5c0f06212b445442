"""Kinematics with moving bases and the Available Twist Set (paper Eq. 24-33).

Cable i of base j has length rate (time derivative of |A_i - B_i|)

    ldot_i = u_i,x rho_dot_j - (W^T t)_i,        t = (p_x dot, p_y dot, omega)

i.e. A t = B qdot with A = W^T (rows [u_i^T, r_i x u_i], Eq. 25) and
B = [B_b, -I] acting on qdot = (rho_dot (p), ldot (q)); B_b[i, j] = u_i,x when
cable i rides on base j (Eq. 30-32, our sign: u points from the platform to
the exit). The paper's u has the opposite sign; with symmetric joint-speed
limits both give the same ATS.

ATS = {t : exists qdot within limits with A t = B qdot}, passive bases still.
With one active base the only free variable beside t is its speed, which is
eliminated exactly (Fourier-Motzkin) as for the AWS. nu is the capacity margin
of the RTS vertices against the ATS facets (Eq. 33), units mixing m/s and rad/s.

Several active bases (two degrees of kinematic redundancy and more): the lifted set lives in
(t, lam_1 .. lam_a), one speed per active base, and each speed is eliminated in turn (last base
first), each a one-variable Fourier-Motzkin step (``polytope.eliminate_scalar``). A cable rides
one base, so lam_k appears only in the rows of base k's cables and its own speed bound: the
pairs of step k are those rows' ordered pairs (indices into the original rows, which every step
keeps in its first slots), and a step's new rows are free of every other speed. The result is
the exact projection with m + sum_k P_k slots (q = 4, two bases with two cables each: 12 + 30 +
30 = 72), not the m^4 of blind repeated elimination. One active base keeps its original code
path (bit-identical results).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic import geometry, inputs
from mcdpr_sim.analytic.aws import Status
from mcdpr_sim.analytic.geometry import VECTOR_LIMIT, cable_geometry, wrench_matrix_from
from mcdpr_sim.analytic.polytope import (
    HalfSpaces,
    _all_pairs,
    eliminate_scalar_unchecked,
    enumerate_vertices,
    facet_mask,
    is_flat,
    normalise_rows,
    vertex_sets,
)
from mcdpr_sim.robot import Robot


def kinematic_matrices(robot: Robot, rho: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A (..., q, 3) and B (..., q, p + q) with A t = B qdot, qdot = (rho_dot, ldot)."""
    geo = cable_geometry(robot, rho, pose)
    A = np.swapaxes(wrench_matrix_from(geo), -1, -2)
    q, p = robot.n_cables, robot.n_bases
    onehot = (robot.arrays.cable_base[:, None] == np.arange(p)[None, :]).astype(float)   # (q, p)
    Bb = geo.u[..., 0][..., :, None] * onehot
    B = np.concatenate([Bb, np.broadcast_to(-np.eye(q), Bb.shape[:-2] + (q, q))], -1)
    return A, B


def _twists(x, name: str) -> np.ndarray:
    """Twists (..., 3) or vertex sets (..., V, 3): finite, |entries| <= VECTOR_LIMIT."""
    return geometry.bounded(inputs.points(x, name, inputs.TWIST_UNITS), name, VECTOR_LIMIT, inputs.TWIST_UNITS)


def cable_rates(robot: Robot, rho: np.ndarray, pose: np.ndarray, twist: np.ndarray,
                rho_dot: np.ndarray) -> np.ndarray:
    """Cable length rates ldot (..., q) in m/s for platform twist (..., 3) and base speeds (..., p).

    twist and rho_dot finite, |entries| <= VECTOR_LIMIT, batch axes broadcasting with the
    configuration's (else AnalyticInputError naming the argument)."""
    p = robot.n_bases
    twist = _twists(twist, "twist")
    rho_dot = geometry.array_arg(rho_dot, "rho_dot", (p,), "base speeds in m/s", VECTOR_LIMIT)
    A, B = kinematic_matrices(robot, rho, pose)
    geometry.batch_shape(("configuration", A, 2), ("twist", twist, 1), ("rho_dot", rho_dot, 1))
    return np.einsum("...qi,...i->...q", B[..., :p], rho_dot) - np.einsum("...qi,...i->...q", A, twist)


@dataclass(frozen=True)
class ATS:
    """ATS half-spaces in twist space (m/s, m/s, rad/s) and Status codes (...)."""

    halfspaces: HalfSpaces
    status: np.ndarray

    def margin(self, rts_vertices: np.ndarray) -> np.ndarray:
        """Twist margin nu (...) for RTS vertices (..., V, 3) or one twist (..., 3); -inf unless OK.

        Exact where >= 0 for any half-space set; exact everywhere with ``exact=True``.
        """
        pts = vertex_sets(_twists(rts_vertices, "rts_vertices"), self.status.shape, "rts_vertices")
        return np.where(self.status == Status.OK, self.halfspaces.margin_unchecked(pts), -np.inf)


def _lifted(robot: Robot, rho, pose):
    """Rows M [t, lam] <= d in (t, active-base speeds lam (a,)); and the cable-degeneracy flag.

    Row order: q cable rows ldot_i <= s_i, q rows -ldot_i <= s_i, then per active base k (in
    ``robot.active_bases`` order) +lam_k <= vmax_k, -lam_k <= vmax_k. With no active base a single
    zero column stands for lam (vmax = 0), as with one."""
    a = robot.arrays
    geo = cable_geometry(robot, rho, pose)
    At = np.swapaxes(wrench_matrix_from(geo), -1, -2)              # (..., q, 3) = W^T
    act = robot.active_bases
    batch = geo.length.shape[:-1]
    s = np.broadcast_to(a.speed_max, batch + (robot.n_cables,))
    if len(act) <= 1:
        j = act[0] if act else None
        e = geo.u[..., 0] * (a.cable_base == j) if j is not None else np.zeros_like(geo.length)
        vmax = a.rho_dot_max[j] if j is not None else 0.0
        # ldot = e lam - W^T t in [-s, s];  |lam| <= vmax.
        M = np.concatenate([
            np.concatenate([-At, e[..., None]], -1),
            np.concatenate([At, -e[..., None]], -1),
            np.broadcast_to(np.array([[0, 0, 0, 1.0], [0, 0, 0, -1.0]]), batch + (2, 4)),
        ], -2)
        d = np.concatenate([s, s, np.full(batch + (2,), vmax)], -1)
    else:
        na = len(act)
        E = geo.u[..., 0][..., :, None] * (a.cable_base[:, None] == np.asarray(act)[None, :])   # (..., q, a)
        bounds = np.zeros((2 * na, 3 + na))
        for k in range(na):
            bounds[2 * k, 3 + k], bounds[2 * k + 1, 3 + k] = 1.0, -1.0
        M = np.concatenate([
            np.concatenate([-At, E], -1),
            np.concatenate([At, -E], -1),
            np.broadcast_to(bounds, batch + bounds.shape),
        ], -2)
        vmax = np.repeat(a.rho_dot_max[list(act)], 2)
        d = np.concatenate([s, s, np.broadcast_to(vmax, batch + (2 * na,))], -1)
    M, d, _ = normalise_rows(M, d)
    return M, d, geo.degenerate.any(-1)


def elimination_pairs(robot: Robot) -> tuple[np.ndarray, ...]:
    """Row pairs (P_k, 2) of each Fourier-Motzkin step of ``ats``, in elimination order (module doc).

    One active base (or none): every ordered pair of the 2q + 2 rows, one step. Several: one step
    per active base, last base first, over the rows of that base's cables and its speed bound."""
    q, act = robot.n_cables, robot.active_bases
    m = 2 * q + 2 * max(len(act), 1)
    if len(act) <= 1:
        return (_all_pairs(m),)
    steps = []
    for k in reversed(range(len(act))):
        cab = np.flatnonzero(robot.arrays.cable_base == act[k])
        rows = np.concatenate([cab, cab + q, [2 * q + 2 * k, 2 * q + 2 * k + 1]]).astype(np.int64)
        steps.append(np.array([(i, j) for i in rows for j in rows if i != j], dtype=np.int64))
    return tuple(steps)


def slot_rows(robot: Robot, slot: int) -> tuple[int, ...]:
    """The rows of ``_lifted`` (one, or a pair) whose combination is ATS slot ``slot`` of the fast method."""
    m = 2 * robot.n_cables + 2 * max(len(robot.active_bases), 1)
    if slot < m:
        return (int(slot),)
    off = m
    for pairs in elimination_pairs(robot):
        if slot < off + len(pairs):
            return tuple(int(r) for r in pairs[slot - off])
        off += len(pairs)
    raise IndexError(f"slot {slot} beyond the {off} slots of the ATS of robot {robot.name!r}")


def _project(robot: Robot, M: np.ndarray, d: np.ndarray, batch: tuple[int, ...]) -> HalfSpaces:
    """Eliminate the base speeds from M [t, lam] <= d (``elimination_pairs``): half-spaces in t."""
    steps = elimination_pairs(robot)
    if len(steps) == 1:
        return eliminate_scalar_unchecked(M[..., :3], M[..., 3], d, steps[0], batch)
    A, off = M, d
    infeasible = np.zeros(batch, bool)
    for pairs in steps:                                   # the last column is the speed eliminated
        hs = eliminate_scalar_unchecked(A[..., :-1], A[..., -1], off, pairs, batch)
        A, off = hs.normals, hs.offsets
        infeasible = infeasible | hs.infeasible
    return HalfSpaces(A, off, infeasible)


def ats(robot: Robot, rho: np.ndarray, pose: np.ndarray, *, exact: bool = False) -> ATS:
    """ATS at configurations rho (..., p), pose (..., 3); ``exact`` prunes to facets."""
    M, d, degenerate = _lifted(robot, rho, pose)
    hs = _project(robot, M, d, degenerate.shape)
    status = np.full(degenerate.shape, Status.OK, dtype=np.int8)
    status[hs.infeasible] = Status.EMPTY
    status[degenerate] = Status.DEGENERATE_CABLE
    if not exact:
        return ATS(hs, status)
    # Vertices of the lifted polytope projected to t; facets hold 3 non-collinear ones.
    x, ok = enumerate_vertices(M, d)
    tv = x[..., :3]
    tol = 1e-9 * np.maximum(np.abs(d).max(-1), 1.0)
    facets = facet_mask(hs, tv, ok, tol)
    flat = is_flat(tv, ok, tol)
    status = np.where((status == Status.OK) & flat, Status.FLAT, status).astype(np.int8)
    return ATS(hs.select(facets), status)


def twist_margin(robot: Robot, rho: np.ndarray, pose: np.ndarray, rts_vertices: np.ndarray) -> np.ndarray:
    """Exact twist margin nu (...) of RTS vertices (..., V, 3) or one twist (..., 3) (Eq. 33)."""
    rts_vertices = _twists(rts_vertices, "rts_vertices")
    fast = ats(robot, rho, pose)
    nu = fast.margin(rts_vertices)
    outside = (fast.status == Status.OK) & (nu <= 1e-9)
    if outside.any():
        nu = np.where(outside, ats(robot, rho, pose, exact=True).margin(rts_vertices), nu)
    return nu
