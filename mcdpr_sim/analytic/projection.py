"""Generic AWS by projection: vertex enumeration + convex hull, any number of cables.

The cross-check and benchmark baseline of the fast method (aws.py), built
independently of it: the base-equilibrium rows (tipping, sliding) come from the
numpy statics (``statics.base_halfspaces``, not the compiled rows of the fast
method), then the vertices of the tension polytope
{tau : limits, base equilibrium} are enumerated by trying every set of q tight constraints,
map them by W, take their convex hull (Qhull) and merge its coplanar
triangles into facets. One configuration at a time.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from mcdpr_sim.analytic import geometry, inputs, statics
from mcdpr_sim.analytic.aws import AWS, Status, check_tension_limits
from mcdpr_sim.analytic.inputs import AnalyticInputError
from mcdpr_sim.analytic.polytope import HalfSpaces, enumerate_vertices, normalise_rows
from mcdpr_sim.robot import Robot

#: Two hull facets with normals and offsets this close (relative) are one facet.
MERGE_TOL = 1e-8


def _merge_facets(eq: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Qhull equations (F, 4) [n, c] with n x + c <= 0 -> unique (normals, offsets)."""
    normals, offsets = [], []
    for n, c in zip(eq[:, :3], -eq[:, 3]):
        if not any(np.abs(n - m).max() < MERGE_TOL and abs(c - o) < MERGE_TOL * scale
                   for m, o in zip(normals, offsets)):
            normals.append(n)
            offsets.append(c)
    return np.array(normals), np.array(offsets)


def _tension_rows(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool, base_accel):
    """W (3, q), C tau <= d (limits, then the unit base rows of ``statics``), degenerate flag."""
    check_tension_limits(robot)
    geo = geometry.cable_geometry(robot, rho, pose)
    W = geometry.wrench_matrix_from(geo)
    a = robot.arrays
    q = robot.n_cables
    C, d = [np.eye(q), -np.eye(q)], [a.tau_max, -a.tau_min]
    if tipping:
        hs = statics.base_halfspaces_from(robot, rho, geo, base_accel)
        G, h, _ = normalise_rows(hs.G, hs.h)
        C.append(G)
        d.append(h)
    return W, np.concatenate(C), np.concatenate(d), bool((geo.length < geometry.MIN_CABLE_LENGTH).any())


def aws_generic_one(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool = True, base_accel=None) -> AWS:
    """AWS facets at one configuration (rho (p,), pose (3,), base_accel (p,) m/s^2 or None) by projection."""
    rho, pose = geometry.configuration(robot, rho, pose)
    if rho.ndim != 1 or pose.ndim != 1:
        raise AnalyticInputError(f"rho, pose: aws_generic_one takes one configuration, shapes ({robot.n_bases},) "
                                 f"and (3,), got {rho.shape} and {pose.shape}; use capacity_margin_generic for a batch")
    W, C, d, degenerate = _tension_rows(robot, rho, pose, tipping, base_accel)
    if degenerate:
        return AWS(HalfSpaces(np.zeros((0, 3)), np.zeros(0), np.bool_(False)), np.int8(Status.DEGENERATE_CABLE))
    empty = AWS(HalfSpaces(np.zeros((0, 3)), np.zeros(0), np.bool_(False)), np.int8(Status.EMPTY))
    if np.linalg.matrix_rank(W, tol=1e-9 * np.abs(W).max()) < 3:
        return AWS(empty.halfspaces, np.int8(Status.SINGULAR))
    x, ok = enumerate_vertices(C, d)
    if not ok.any():
        return empty
    pts = x[ok] @ W.T
    scale = np.abs(pts).max()                   # relative merge tolerance (no absolute floor)
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return AWS(empty.halfspaces, np.int8(Status.FLAT))
    normals, offsets = _merge_facets(hull.equations, scale)
    return AWS(HalfSpaces(normals, offsets, np.bool_(False)), np.int8(Status.OK))


def capacity_margin_generic(robot: Robot, rho: np.ndarray, pose: np.ndarray, rws_vertices: np.ndarray,
                            tipping: bool = True, base_accel=None) -> tuple[np.ndarray, np.ndarray]:
    """mu (N,) and status (N,) over configurations rho (N, p), pose (N, 3), RWS (N, V, 3) or (N, 3),
    base accelerations (N, p) or (p,) m/s^2 (None: quasi-static)."""
    rho, pose = geometry.configuration(robot, rho, pose)
    rho, pose = np.atleast_2d(rho), np.atleast_2d(pose)
    if rho.ndim != 2 or pose.ndim != 2:
        raise AnalyticInputError(f"rho, pose: expected (N, p) and (N, 3) (or one configuration), got shapes "
                                 f"{rho.shape} and {pose.shape}")
    n = geometry.batch_shape(("rho", rho, 1), ("pose", pose, 1))[0]
    rho, pose = np.broadcast_to(rho, (n, rho.shape[-1])), np.broadcast_to(pose, (n, 3))
    rws = geometry.bounded(inputs.points(rws_vertices, "rws_vertices", inputs.WRENCH_UNITS), "rws_vertices",
                           geometry.VECTOR_LIMIT, inputs.WRENCH_UNITS)
    if rws.ndim > 3 or rws.shape[-2:-1] == (0,) and rws.ndim == 3:
        raise AnalyticInputError(f"rws_vertices: expected (N, V, 3) with V >= 1, (N, 3) or (3,), got shape {rws.shape}")
    try:
        rws = np.broadcast_to(rws if rws.ndim == 3 else rws.reshape(-1, 1, 3),
                              (n,) + rws.shape[-2:] if rws.ndim == 3 else (n, 1, 3))
    except ValueError:
        raise AnalyticInputError(f"rws_vertices: shape {rws.shape} does not fit {n} configurations") from None
    acc = np.broadcast_to(statics.base_accelerations(robot, base_accel), (n, robot.n_bases))
    mu, status = np.empty(n), np.empty(n, np.int8)
    for i in range(n):
        res = aws_generic_one(robot, rho[i], pose[i], tipping, acc[i])
        status[i] = res.status
        mu[i] = res.margin(rws[i]) if res.status == Status.OK else -np.inf
    return mu, status
