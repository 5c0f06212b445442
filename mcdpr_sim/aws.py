"""Available Wrench Set with base equilibrium and capacity margin mu (Eq. 16, 23).

Fast exact method for one degree of redundancy (q = 4 cables, 3 DoF): every
tension giving wrench w is tau = W^+ w + lam k, k spanning ker W. The tension
limits and the base tipping half-spaces (both linear in tau) become linear in
(w, lam); eliminating the scalar lam (Fourier-Motzkin) gives the AWS as
half-spaces in wrench space, vectorised over configurations.

The margin over all those half-spaces is exact for wrenches inside the AWS (a
redundant half-space is never closer than the facets). Outside it is only a
lower bound, so configurations whose margin is not positive get an exact pass:
vertices of the tension polytope (a product of one small polygon per base,
because a base's tipping rows involve only its own cables) are mapped by W and
only half-spaces whose plane holds three non-collinear vertices are kept.

Units: wrench rows are (f_x N, f_y N, m N m); margins mix N and N m as in the paper.

Status and margin of degenerate cases (never an exception, never NaN):

=================  =====================================================  ========
status             meaning                                                mu
=================  =====================================================  ========
OK                 full-dimensional AWS                                    finite
EMPTY              no tension meets the limits and base equilibrium       -inf
SINGULAR           rank W < 3 (aligned cables): the AWS is flat           -inf
DEGENERATE_CABLE   a cable of zero length (platform on an exit point)     -inf
FLAT               W has full rank but the AWS has no interior            -inf
                   (e.g. tau_min = tau_max on several cables)
=================  =====================================================  ========
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .geometry import cable_geometry, wrench_matrix_from
from .polytope import HalfSpaces, eliminate_scalar, enumerate_vertices, facet_mask, is_flat
from .robot import Robot
from .statics import tipping_halfspaces_from


class Status(IntEnum):
    OK = 0
    EMPTY = 1
    SINGULAR = 2
    DEGENERATE_CABLE = 3
    FLAT = 4


#: |k| / |W|_F^3 below this: W is numerically rank-deficient (k = product of singular values).
SINGULAR_TOL = 1e-9


@dataclass(frozen=True)
class TensionSet:
    """Tension constraints C tau <= d at a batch of configurations.

    C (..., m, q) with unit rows, d (..., m) in N; rows: q upper limits, q lower
    limits, then (with tipping) 2 per base (left, right contact; statics.py).
    Also W (..., 3, q) and the cable-degeneracy flag (...).
    """

    C: np.ndarray
    d: np.ndarray
    W: np.ndarray
    degenerate_cable: np.ndarray
    n_box_rows: int


def tension_set(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool = True) -> TensionSet:
    """Build C tau <= d (tension limits, and base equilibrium when ``tipping``)."""
    a = robot.arrays
    q = robot.n_cables
    geo = cable_geometry(robot, rho, pose)
    batch = geo.length.shape[:-1]
    W = wrench_matrix_from(geo)
    eye = np.eye(q)
    C = [np.broadcast_to(eye, batch + (q, q)), np.broadcast_to(-eye, batch + (q, q))]
    d = [np.broadcast_to(a.tau_max, batch + (q,)), np.broadcast_to(-a.tau_min, batch + (q,))]
    if tipping:
        ths = tipping_halfspaces_from(robot, rho, geo)
        # Unit rows; a row whose arms all vanish keeps its bare sign test 0 <= h.
        n = np.linalg.norm(ths.G, axis=-1)
        s = np.where(n > 0, n, 1.0)
        C.append(ths.G / s[..., None])
        d.append(ths.h / s)
    return TensionSet(C=np.concatenate(C, -2), d=np.concatenate(d, -1), W=W,
                      degenerate_cable=geo.degenerate.any(-1), n_box_rows=2 * q)


def kernel_vector(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit kernel vector k (..., 4) of W (..., 3, 4) by cofactors, and a singular flag (...).

    k_i = (-1)^i det(W without column i); |k| is the product of W's singular values.
    """
    cols = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]
    k = np.stack([(-1) ** i * np.linalg.det(W[..., :, c]) for i, c in enumerate(cols)], -1)
    nk = np.linalg.norm(k, axis=-1)
    fro = np.linalg.norm(W, axis=(-2, -1))
    singular = nk <= SINGULAR_TOL * np.maximum(fro, 1e-300) ** 3
    return k / np.where(singular, 1.0, nk)[..., None], singular


def _pinv_full_row_rank(W: np.ndarray, singular: np.ndarray) -> np.ndarray:
    """W^T (W W^T)^-1 (..., q, 3); identity-padded where singular (result unused there)."""
    M = W @ np.swapaxes(W, -1, -2)
    M = np.where(singular[..., None, None], np.eye(3), M)
    return np.swapaxes(np.linalg.solve(M, W), -1, -2)


@dataclass(frozen=True)
class AWS:
    """The AWS at a batch of configurations.

    halfspaces : HalfSpaces in wrench space, every valid Fourier-Motzkin
        half-space (facets and redundant ones); with ``exact`` the facets only.
    status : (...) Status codes.
    """

    halfspaces: HalfSpaces
    status: np.ndarray

    def margin(self, rws_vertices: np.ndarray) -> np.ndarray:
        """Capacity margin (...) for RWS vertices (..., V, 3) or one wrench (..., 3).

        Exact where the result is >= 0 (for any half-space set) and everywhere for a
        facet-only (``exact=True``) set; -inf where status is not OK.
        """
        pts = np.asarray(rws_vertices, float)
        if pts.ndim == self.status.ndim + 1:
            pts = pts[..., None, :]
        mu = self.halfspaces.margin(pts)
        return np.where(self.status == Status.OK, mu, -np.inf)


def _scale(ts: TensionSet) -> np.ndarray:
    """Wrench scale (...) for tolerances: largest tension bound times |W|."""
    tau = np.abs(ts.d[..., : ts.n_box_rows]).max(-1)
    return np.maximum(tau, 1.0) * np.maximum(np.abs(ts.W).max((-1, -2)), 1e-12)


def _fast(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool) -> tuple[TensionSet, AWS]:
    if robot.n_cables != 4:
        raise ValueError(f"the fast AWS method needs 4 cables (one degree of redundancy), the robot has "
                         f"{robot.n_cables}; use mcdpr_sim.projection.aws_generic")
    ts = tension_set(robot, rho, pose, tipping)
    k, singular = kernel_vector(ts.W)
    Wp = _pinv_full_row_rank(ts.W, singular)
    hs = eliminate_scalar(ts.C @ Wp, np.einsum("...mq,...q->...m", ts.C, k), ts.d)
    status = np.full(ts.degenerate_cable.shape, Status.OK, dtype=np.int8)
    status[hs.infeasible] = Status.EMPTY
    status[singular] = Status.SINGULAR
    status[ts.degenerate_cable] = Status.DEGENERATE_CABLE
    return ts, AWS(hs, status)


def aws(robot: Robot, rho: np.ndarray, pose: np.ndarray, *, tipping: bool = True, exact: bool = False) -> AWS:
    """AWS half-spaces by the fast method (q = 4). ``exact`` prunes them to facets (slower).

    rho (..., p) m, pose (..., 3); with ``tipping=False`` only the tension limits count.
    """
    ts, res = _fast(robot, rho, pose, tipping)
    if exact:
        res = _exact(robot, ts, res, np.ones(res.status.shape, bool))
    return res


def _tension_vertices(robot: Robot, ts: TensionSet) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (..., V, q) and mask of the tension polytope, as a product of per-base polytopes."""
    q = robot.n_cables
    jb = robot.arrays.cable_base
    n_tip = ts.C.shape[-2] - ts.n_box_rows
    per_base = []
    for j in range(robot.n_bases):
        cab = np.flatnonzero(jb == j)
        rows = list(cab) + list(q + cab) + ([ts.n_box_rows + 2 * j, ts.n_box_rows + 2 * j + 1] if n_tip else [])
        x, ok = enumerate_vertices(ts.C[..., rows, :][..., cab], ts.d[..., rows])
        per_base.append((cab, x, ok))
    batch = ts.d.shape[:-1]
    verts = np.zeros(batch + (1, q))
    mask = np.ones(batch + (1,), bool)
    for cab, x, ok in per_base:
        V, M = verts.shape[-2], x.shape[-2]
        nv = np.repeat(verts, M, axis=-2)
        nv[..., cab] = np.tile(x, (1,) * len(batch) + (V, 1))
        verts = nv
        mask = np.repeat(mask, M, axis=-1) & np.tile(ok, (1,) * len(batch) + (V,))
    return verts, mask


def _exact(robot: Robot, ts: TensionSet, res: AWS, which: np.ndarray) -> AWS:
    """Prune res to facets where ``which`` (...) holds and status is OK; set EMPTY/FLAT."""
    batch = res.status.shape
    sel = np.flatnonzero(which & (res.status == Status.OK))
    if sel.size == 0:
        return res
    flat = lambda x: x.reshape((-1,) + x.shape[len(batch):])[sel]  # noqa: E731
    sub = TensionSet(flat(ts.C), flat(ts.d), flat(ts.W), flat(ts.degenerate_cable), ts.n_box_rows)
    hs = HalfSpaces(flat(res.halfspaces.normals), flat(res.halfspaces.offsets),
                    flat(res.halfspaces.infeasible))
    tv, tmask = _tension_vertices(robot, sub)
    wv = np.einsum("bij,bvj->bvi", sub.W, tv)
    tol = 1e-9 * _scale(sub)
    facets = facet_mask(hs, wv, tmask, tol)
    st = np.full(sel.shape, Status.OK, dtype=np.int8)
    st[is_flat(wv, tmask, tol)] = Status.FLAT
    st[~tmask.any(-1)] = Status.EMPTY
    normals = res.halfspaces.normals.reshape((-1,) + res.halfspaces.normals.shape[len(batch):]).copy()
    offsets = res.halfspaces.offsets.reshape((-1,) + res.halfspaces.offsets.shape[len(batch):]).copy()
    status = res.status.reshape(-1).copy()
    normals[sel] = np.where(facets[..., None], hs.normals, 0.0)
    offsets[sel] = np.where(facets, hs.offsets, np.inf)
    status[sel] = st
    return AWS(HalfSpaces(normals.reshape(res.halfspaces.normals.shape),
                          offsets.reshape(res.halfspaces.offsets.shape), res.halfspaces.infeasible),
               status.reshape(batch))


@dataclass(frozen=True)
class Margin:
    """Capacity margin mu (...) (N / N m, positive inside) and Status codes (...)."""

    mu: np.ndarray
    status: np.ndarray


def capacity_margin(robot: Robot, rho: np.ndarray, pose: np.ndarray, rws_vertices: np.ndarray,
                    *, tipping: bool = True) -> Margin:
    """Exact capacity margin mu of RWS vertices (..., V, 3) or one wrench (..., 3) (Eq. 23).

    Inside the AWS the fast half-spaces give mu directly; elsewhere the exact
    facet pass runs on those configurations only.
    """
    ts, res = _fast(robot, rho, pose, tipping)
    status = res.status
    mu = res.margin(rws_vertices)
    outside = (status == Status.OK) & (mu <= 1e-9 * _scale(ts))
    if outside.any():
        res = _exact(robot, ts, res, outside)
        mu = np.where(outside, res.margin(rws_vertices), mu)
    return Margin(mu=mu, status=res.status)
