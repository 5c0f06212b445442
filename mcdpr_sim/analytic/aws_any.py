"""Capacity margin for any number of cables q >= 4: hyperplane shifting over per-base polytopes.

The AWS is the image W(P) of the tension polytope P = {tau : limits, base rows}. Each base
row (tipping, sliding) involves only its own base's cables, so P is a product of one small
polytope P_j per base (``aws._tension_vertices`` uses the same fact). Then, exactly:

* every facet of W(P) is the image of a face of P whose image is 2-D, spanned by the images
  of two of its edges; an edge of P is an edge of one P_j (the other blocks at a vertex).
  So the facet normals are among the cross products n = W e_a x W e_b of the images of the
  blocks' edges (``_shifting_kernels._edge_images``: vertices with their tight rows, an edge
  being a pair whose common tight rows hold no third vertex), both orientations;
* the offset of the supporting plane of normal n is the support of P along W^T n, a sum of
  per-block maxima over the blocks' vertices (hyperplane shifting, generalised from the box
  of a classic CDPR to tipping and sliding rows);
* that plane is a facet iff the exposed face (per block, the vertices at the maximum)
  maps onto a 2-D set: only facets enter mu, so mu is exact inside and outside the AWS, as
  the fast method's exact pass (mu = min over RWS vertices and facets of h - n . w).

The cost grows with the blocks' edges (tens for 3 cables per base with four base rows), not
with C(m, q) vertex candidates and a hull as in the generic projection, which stays the
independent reference (``projection``, tests/analytic/test_aws_any.py, benchmarks/bench_aws_any.py).
``aws_facets`` lists the facets of a whole batch in one compiled call (``facets_batch``: ~60 us a
configuration of six_cables on this machine's core), for the planner's efficiency maps of any q
(``worst_case_halfspaces``, used by ``planners.maps._aws_halfspaces`` for q != 4).
Statuses and values as ``aws``: DEGENERATE_CABLE, SINGULAR (rank W < 3 by SVD, relative
``aws.SINGULAR_TOL``), EMPTY (a base polytope without vertex), FLAT (edge images spanning
less than 3-D): mu = -inf, never NaN.
"""

from __future__ import annotations

import math
from functools import lru_cache
from itertools import combinations

import numpy as np

from mcdpr_sim.analytic import _shifting_kernels, geometry, inputs, statics
from mcdpr_sim.analytic.aws import AWS, SINGULAR_TOL, Margin, Status, tension_set
from mcdpr_sim.analytic.polytope import HalfSpaces, vertex_sets
from mcdpr_sim.robot import Robot


def row_blocks(robot: Robot, tipping: bool) -> np.ndarray:
    """The base (block) of each row of ``aws.tension_set``'s C: a cable's limit rows belong to
    its base, tipping rows 2j, 2j+1 to base j, then the sliding pairs of the friction-held bases."""
    jb = robot.arrays.cable_base
    rows = [jb, jb]
    if tipping:
        rows.append(np.repeat(np.arange(robot.n_bases), 2))
        rows.append(np.repeat(np.flatnonzero(robot.arrays.slides), 2))
    return np.concatenate(rows).astype(np.int64)


@lru_cache(maxsize=64)
def _block_combos(cable_base: tuple, row_block: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Candidate vertex row sets of each block: every k of its rows (k its cable count), as
    (p, M, kmax) padded indices into the block's own row list, and the counts (p,)."""
    p = max(cable_base) + 1
    blocks = []
    for j in range(p):
        k = cable_base.count(j)
        blocks.append(list(combinations(range(row_block.count(j)), k)))
    kmax = max(cable_base.count(j) for j in range(p))
    out = np.zeros((p, max(len(b) for b in blocks), kmax), np.int64)
    for j, blk in enumerate(blocks):
        out[j, :len(blk), :len(blk[0])] = blk
    return out, np.array([len(b) for b in blocks], np.int64)


def _prepared(robot: Robot, rho, pose, tipping: bool, base_accel):
    """Flattened W, C, d, degenerate and singular flags, row blocks and combos of a batch."""
    ts = tension_set(robot, rho, pose, tipping, base_accel)
    batch = ts.degenerate_cable.shape
    n, q = ts.degenerate_cable.size, robot.n_cables
    W = np.ascontiguousarray(np.broadcast_to(ts.W, batch + (3, q)).reshape(n, 3, q))
    C = np.ascontiguousarray(np.broadcast_to(ts.C, batch + ts.C.shape[-2:]).reshape((n,) + ts.C.shape[-2:]))
    d = np.ascontiguousarray(np.broadcast_to(ts.d, batch + ts.d.shape[-1:]).reshape(n, -1))
    sv = np.linalg.svd(W, compute_uv=False)
    singular = ~(sv[:, 2] > SINGULAR_TOL * np.maximum(sv[:, 0], 1e-300))
    jb = robot.arrays.cable_base.astype(np.int64)
    blocks = row_blocks(robot, tipping)
    combos, n_combos = _block_combos(tuple(int(j) for j in jb), tuple(int(b) for b in blocks))
    return batch, W, C, d, ts.degenerate_cable.reshape(n), singular, (jb, blocks, combos, n_combos, robot.n_bases)


def row_names(robot: Robot, tipping: bool = True) -> tuple[str, ...]:
    """Names of ``tension_set``'s rows: "<cable> upper", "<cable> lower", then the base rows."""
    names = [f"{c.name} upper" for c in robot.cables] + [f"{c.name} lower" for c in robot.cables]
    return tuple(names + (list(statics.base_row_names(robot)) if tipping else []))


def facets_any(robot: Robot, rho, pose, *, tipping: bool = True, base_accel=None):
    """The AWS facets at one configuration (rho (p,), pose (3,)): unit normals (F, 3), offsets
    (F,) (n . w <= h inside), for each facet the names of the constraint rows tight on the whole
    face of the tension polytope it is the image of, and the status (``aws.Status``)."""
    batch, W, C, d, degenerate, singular, args = _prepared(robot, rho, pose, tipping, base_accel)
    if batch != ():
        raise inputs.AnalyticInputError(f"facets_any takes one configuration, rho ({robot.n_bases},) and pose (3,); "
                                        f"got a batch {batch}")
    if degenerate[0] or singular[0]:
        st = Status.DEGENERATE_CABLE if degenerate[0] else Status.SINGULAR
        return np.zeros((0, 3)), np.zeros(0), [], int(st)
    N, H, R, st = _shifting_kernels.facets_one(W[0], C[0], d[0], *args)
    names = row_names(robot, tipping)
    return N, H, [tuple(names[r] for r in np.flatnonzero(row)) for row in R], int(st)


def capacity_margin_any(robot: Robot, rho, pose, rws_vertices, *, tipping: bool = True,
                        base_accel=None) -> Margin:
    """Exact capacity margin (...) of RWS vertices (..., V, 3) or wrenches (..., 3) at
    configurations rho (..., p), pose (..., 3) (module doc); any q >= 4. Shapes and statuses
    as ``aws.capacity_margin``."""
    rws = geometry.bounded(inputs.points(rws_vertices, "rws_vertices", inputs.WRENCH_UNITS), "rws_vertices",
                           geometry.VECTOR_LIMIT, inputs.WRENCH_UNITS)
    batch, W, C, d, degenerate, singular, args = _prepared(robot, rho, pose, tipping, base_accel)
    rws = vertex_sets(rws, batch, "rws_vertices")
    n = W.shape[0]
    pts = np.ascontiguousarray(np.broadcast_to(rws, batch + rws.shape[-2:]).reshape((n,) + rws.shape[-2:]))
    mu, status = np.full(n, -np.inf), np.empty(n, np.int8)
    for i in range(n):
        if degenerate[i]:
            status[i] = Status.DEGENERATE_CABLE
        elif singular[i]:
            status[i] = Status.SINGULAR
        else:
            mu[i], status[i] = _shifting_kernels.margin_one(W[i], C[i], d[i], pts[i], *args)
    return Margin(mu=mu.reshape(batch), status=status.reshape(batch))


def aws_facets(robot: Robot, rho, pose, *, tipping: bool = True, base_accel=None) -> AWS:
    """The AWS facets at a batch of configurations rho (..., p) m, pose (..., 3), base_accel
    (..., p) m/s^2 (None: quasi-static), any q >= 4: ``facets_any`` compiled over the batch
    (``_shifting_kernels.facets_batch``), copies of a facet merged. Returns an ``aws.AWS`` whose
    half-spaces are exactly the facets (normals (..., L, 3) unit, offsets (..., L), +inf padding to
    the batch's most facets L), so their margin is exact inside and outside; statuses as ``aws``
    (no facet unless OK)."""
    batch, W, C, d, degenerate, singular, args = _prepared(robot, rho, pose, tipping, base_accel)
    N, H, st = _shifting_kernels.facets_batch(W, C, d, degenerate | singular, *args)
    st[singular] = Status.SINGULAR
    st[degenerate] = Status.DEGENERATE_CABLE
    L = H.shape[-1]
    hs = HalfSpaces(N.reshape(batch + (L, 3)), H.reshape(batch + (L,)), np.zeros(batch, bool))
    return AWS(hs, st.reshape(batch))


def worst_case_halfspaces(robot: Robot, rho: np.ndarray, pose: np.ndarray, active: int, accel_max: float):
    """Exact AWS facets for the planner's maps at configurations rho (C, p) m, pose (C, 3), any q:
    normals (C, L, 3), offsets (C, L) (+inf padding), status (C,) int8. Quasi-static (a_b = 0) for
    accel_max = inf; else the facets of AWS(+A) and AWS(-A) together (A = accel_max m/s^2 on the
    base ``active``): the wrenches feasible for every a_b in [-A, A] are AWS(+A) cap AWS(-A) (the
    constraints are linear in (tau, a_b), so tensions for +A and -A combine convexly into tensions
    for any a_b between), and for a point inside both the distance to the boundary of the
    intersection is the smaller of the two margins: min over both facet lists is exact there, and
    its sign exact outside. (With q = 4 the fast method's normals do not move with a_b; here the
    tension polytope's vertices move, so the facets are not shared.)"""
    if math.isinf(accel_max):
        A = aws_facets(robot, rho, pose)
        return A.halfspaces.normals, A.halfspaces.offsets, A.status
    acc = np.zeros_like(np.asarray(rho, float))
    acc[:, active] = accel_max
    hi, lo = aws_facets(robot, rho, pose, base_accel=acc), aws_facets(robot, rho, pose, base_accel=-acc)
    status = np.where(hi.status == Status.OK, lo.status, hi.status).astype(np.int8)
    return (np.concatenate([hi.halfspaces.normals, lo.halfspaces.normals], -2),
            np.concatenate([hi.halfspaces.offsets, lo.halfspaces.offsets], -1), status)


__all__ = ["aws_facets", "capacity_margin_any", "facets_any", "row_blocks", "row_names", "worst_case_halfspaces"]
