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
The inner loops (lifted rows, the margin over all pairs, the exterior facet
search, vertex enumeration) are compiled (``_polytope_kernels``, ``_tension_set_kernels``); the arrays around them
stay numpy. ``benchmarks/bench_aws.py`` measures it against the generic projection.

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
from functools import cached_property, lru_cache

import numpy as np

from mcdpr_sim.analytic import _polytope_kernels, _tension_set_kernels, inputs
from mcdpr_sim.analytic.geometry import MIN_CABLE_LENGTH
from mcdpr_sim.analytic.polytope import (
    HalfSpaces,
    as_vertex_sets,
    eliminate_scalar,
    enumerate_vertices,
    facet_mask,
    is_flat,
)
from mcdpr_sim.robot import Robot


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
    """Tension constraints at a batch of configurations (q cables, p bases).

    W (..., 3, q); tau_min, tau_max (..., q) N; base equilibrium G tau <= h with
    unit rows G (..., 2p, q) and h (..., 2p) N m / m (no rows without tipping);
    degenerate_cable (...). ``C``, ``d`` stack them all as C tau <= d: q upper
    limits, q lower limits, then the tipping rows (left, right contact per base).
    """

    W: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    G: np.ndarray
    h: np.ndarray
    degenerate_cable: np.ndarray

    @property
    def n_box_rows(self) -> int:
        return 2 * self.W.shape[-1]

    @cached_property
    def C(self) -> np.ndarray:
        q = self.W.shape[-1]
        eye = np.broadcast_to(np.eye(q), self.G.shape[:-2] + (q, q))
        return np.concatenate([eye, -eye, self.G], -2)

    @cached_property
    def d(self) -> np.ndarray:
        return np.concatenate([self.tau_max, -self.tau_min, self.h], -1)

    def subset(self, sel: np.ndarray) -> "TensionSet":
        """The configurations at flat batch indices ``sel`` (a 1-D batch)."""
        nb, size = self.degenerate_cable.ndim, self.degenerate_cable.size
        f = lambda x: x.reshape((size,) + x.shape[nb:])[sel]  # noqa: E731
        return TensionSet(*(f(x) for x in (self.W, self.tau_min, self.tau_max, self.G, self.h,
                                          self.degenerate_cable)))


def tension_set(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool = True) -> TensionSet:
    """Tension limits and, when ``tipping``, base equilibrium at configurations (rho, pose).

    W and the unit tipping rows come from a compiled loop (``_tension_set_kernels.tension_rows``) that
    follows ``geometry.cable_geometry`` and ``statics.tipping_halfspaces_from`` step by step
    (tests compare them); a row whose arms all vanish keeps its bare sign test 0 <= h.
    """
    a = robot.arrays
    q, p = robot.n_cables, robot.n_bases
    rho, pose = inputs.configuration(robot, rho, pose)
    batch = np.broadcast_shapes(rho.shape[:-1], pose.shape[:-1])
    n = int(np.prod(batch))
    flat = lambda x, k: np.ascontiguousarray(np.broadcast_to(x, batch + (k,)).reshape(n, k))  # noqa: E731
    W, G, h, degenerate = _tension_set_kernels.tension_rows(
        flat(rho, p), flat(pose, 3), a.exit_local, a.attach_local, a.cable_base, a.contact_x, a.cog_local[:, 0].copy(),
        a.base_mass * a.gravity, bool(tipping), MIN_CABLE_LENGTH)
    t = G.shape[1]
    return TensionSet(W=W.reshape(batch + (3, q)), tau_min=np.broadcast_to(a.tau_min, batch + (q,)),
                      tau_max=np.broadcast_to(a.tau_max, batch + (q,)), G=G.reshape(batch + (t, q)),
                      h=h.reshape(batch + (t,)), degenerate_cable=degenerate.reshape(batch))


def _det3(M: np.ndarray) -> np.ndarray:
    """Determinants of (..., 3, 3) by cofactors (batched LAPACK is slower for 3 x 3)."""
    return (M[..., 0, 0] * (M[..., 1, 1] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 1])
            - M[..., 0, 1] * (M[..., 1, 0] * M[..., 2, 2] - M[..., 1, 2] * M[..., 2, 0])
            + M[..., 0, 2] * (M[..., 1, 0] * M[..., 2, 1] - M[..., 1, 1] * M[..., 2, 0]))


def kernel_vector(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit kernel vector k (..., 4) of W (..., 3, 4) by cofactors, and a singular flag (...).

    k_i = (-1)^i det(W without column i); |k| is the product of W's singular values,
    so |k| / |W|_F^3 is a scale-free rank test.
    """
    cols = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]
    k = np.stack([(-1) ** i * _det3(W[..., :, c]) for i, c in enumerate(cols)], -1)
    nk = np.sqrt((k * k).sum(-1))
    fro = np.sqrt((W * W).sum((-2, -1)))
    singular = nk <= SINGULAR_TOL * np.maximum(fro, 1e-300) ** 3
    return k / np.where(singular, 1.0, nk)[..., None], singular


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
        pts = as_vertex_sets(rws_vertices, self.status.ndim)
        mu = self.halfspaces.margin(pts)
        return np.where(self.status == Status.OK, mu, -np.inf)


def _scale(ts: TensionSet) -> np.ndarray:
    """Wrench scale (...) for tolerances: largest tension bound times |W|."""
    tau = np.maximum(np.abs(ts.tau_max).max(-1), np.abs(ts.tau_min).max(-1))
    return np.maximum(tau, 1.0) * np.maximum(np.abs(ts.W).max((-1, -2)), 1e-12)


@lru_cache(maxsize=None)
def _fm_pairs(q: int, n_tip: int) -> np.ndarray:
    """Candidate pairs for rows ordered [box rows with b >= 0 (q), tipping (n_tip), box rows with b <= 0 (q)]."""
    m = 2 * q + n_tip
    return np.array([(i, j) for i in range(q + n_tip) for j in range(q, m)
                     if i != j and not (i < q and j == q + n_tip + i)], dtype=int)


@dataclass(frozen=True)
class _Lifted:
    """The tension set as rows A w + b lam <= d in (wrench, kernel coordinate).

    Row order [box rows with b >= 0 (q), tipping rows, box rows with b <= 0 (q)],
    so ``pairs`` lists only the row pairs that can have opposite signs in b.
    """

    A: np.ndarray
    b: np.ndarray
    d: np.ndarray
    pairs: np.ndarray
    status: np.ndarray
    n_tip: int

    def halfspaces(self) -> HalfSpaces:
        return eliminate_scalar(self.A, self.b, self.d, self.pairs)

    def subset(self, sel: np.ndarray) -> "_Lifted":
        nb, size = self.status.ndim, self.status.size
        f = lambda x: x.reshape((size,) + x.shape[nb:])[sel]  # noqa: E731
        return _Lifted(f(self.A), f(self.b), f(self.d), self.pairs, f(self.status), self.n_tip)


def _lift(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool) -> tuple[TensionSet, _Lifted]:
    q = robot.n_cables
    if q != 4:
        raise ValueError(f"the fast AWS method needs 4 cables (one degree of redundancy), the robot has "
                         f"{q}; use mcdpr_sim.projection.aws_generic_one")
    ts = tension_set(robot, rho, pose, tipping)
    batch = ts.degenerate_cable.shape
    n, t = ts.degenerate_cable.size, ts.G.shape[-2]
    flat = lambda x, *tail: np.ascontiguousarray(np.broadcast_to(x, batch + tail).reshape((n,) + tail))  # noqa: E731
    # tau = W^+ w + lam k: a row c tau <= e becomes (c W^+) w + (c k) lam <= e (compiled loop).
    A, b, d, singular = _tension_set_kernels.lifted_rows(flat(ts.W, 3, 4), flat(ts.G, t, 4), flat(ts.h, t),
                                             flat(ts.tau_min, 4), flat(ts.tau_max, 4), SINGULAR_TOL)
    m = A.shape[1]
    A, b, d, singular = A.reshape(batch + (m, 3)), b.reshape(batch + (m,)), d.reshape(batch + (m,)), \
        singular.reshape(batch)
    status = np.full(ts.degenerate_cable.shape, Status.OK, dtype=np.int8)
    status[singular] = Status.SINGULAR
    status[ts.degenerate_cable] = Status.DEGENERATE_CABLE
    return ts, _Lifted(A, b, d, _fm_pairs(q, ts.G.shape[-2]), status, ts.G.shape[-2])


@lru_cache(maxsize=None)
def _pair_block_mask(q: int, n_tip: int) -> np.ndarray:
    """(q + n_tip, q + n_tip) bool: entry (a, c) is the pair (row a, row q + c) of _fm_pairs."""
    mask = np.zeros((q + n_tip, q + n_tip), bool)
    for i, j in _fm_pairs(q, n_tip):
        mask[i, j - q] = True
    return mask


def _pair_margin(lift: _Lifted, rws: np.ndarray) -> np.ndarray:
    """Margin (...) of RWS vertices (..., V, 3) over all Fourier-Motzkin half-spaces,
    computed by a compiled loop without forming them (the benchmark's hot path)."""
    batch = lift.status.shape
    m = lift.A.shape[-2]
    q = (m - lift.n_tip) // 2
    flat = lambda x: np.ascontiguousarray(x.reshape((lift.status.size,) + x.shape[len(batch):]))  # noqa: E731
    pts = np.broadcast_to(rws, batch + rws.shape[-2:])
    mu = _polytope_kernels.fm_margin(flat(lift.A), flat(lift.b), flat(lift.d), flat(pts),
                            _pair_block_mask(q, lift.n_tip), q)
    return mu.reshape(batch)


def _fast(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool) -> tuple[TensionSet, AWS]:
    ts, lift = _lift(robot, rho, pose, tipping)
    hs = lift.halfspaces()
    status = lift.status.copy()
    status[hs.infeasible & (status == Status.OK)] = Status.EMPTY
    return ts, AWS(hs, status)


def aws(robot: Robot, rho: np.ndarray, pose: np.ndarray, *, tipping: bool = True, exact: bool = False) -> AWS:
    """AWS half-spaces by the fast method (q = 4). ``exact`` prunes them to facets (slower).

    rho (..., p) m, pose (..., 3); with ``tipping=False`` only the tension limits count.
    """
    ts, res = _fast(robot, rho, pose, tipping)
    if exact:
        res = _exact(robot, ts, res)
    return res


def _compact(x: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move true candidates first and drop the all-false tail: (B, M, k), (B, M) -> (B, K, k), (B, K)."""
    order = np.argsort(~ok, axis=-1, kind="stable")
    K = max(int(ok.sum(-1).max(initial=0)), 1)
    order = order[..., :K]
    return np.take_along_axis(x, order[..., None], -2), np.take_along_axis(ok, order, -1)


def _tension_vertices(robot: Robot, ts: TensionSet) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (B, V, q) and mask (B, V) of the tension polytope (batch B): the product of the
    per-base polytopes, since a base's tipping rows involve only its own cables."""
    q = robot.n_cables
    jb = robot.arrays.cable_base
    has_tip = ts.C.shape[-2] > ts.n_box_rows
    B = ts.d.shape[0]
    verts, mask = np.zeros((B, 1, q)), np.ones((B, 1), bool)
    for j in range(robot.n_bases):
        cab = np.flatnonzero(jb == j)
        rows = list(cab) + list(q + cab) + ([ts.n_box_rows + 2 * j, ts.n_box_rows + 2 * j + 1] if has_tip else [])
        x, ok = _compact(*enumerate_vertices(ts.C[:, rows][:, :, cab], ts.d[:, rows]))
        V, M = verts.shape[1], x.shape[1]
        verts = np.repeat(verts, M, axis=1)
        verts[:, :, cab] = np.tile(x, (1, V, 1))
        mask = np.repeat(mask, M, axis=1) & np.tile(ok, (1, V))
    return verts, mask


def _polytope_vertices(robot: Robot, ts: TensionSet):
    """AWS vertex candidates (B, V, 3), mask (B, V), status (B,) and tolerance (B,) of a 1-D batch."""
    tv, tmask = _tension_vertices(robot, ts)
    wv = tv @ np.swapaxes(ts.W, -1, -2)
    tol = 1e-9 * _scale(ts)
    st = np.full(tol.shape, Status.OK, dtype=np.int8)
    st[is_flat(wv, tmask, tol)] = Status.FLAT
    st[~tmask.any(-1)] = Status.EMPTY
    return wv, tmask, st, tol


def _exact(robot: Robot, ts: TensionSet, res: AWS) -> AWS:
    """Prune res to facets where its status is OK; set EMPTY / FLAT there."""
    batch = res.status.shape
    flat_status = res.status.reshape(-1)
    sel = np.flatnonzero(flat_status == Status.OK)
    if sel.size == 0:
        return res
    wv, vmask, st, tol = _polytope_vertices(robot, ts.subset(sel))
    L = res.halfspaces.offsets.shape[-1]
    normals = res.halfspaces.normals.reshape(-1, L, 3).copy()
    offsets = res.halfspaces.offsets.reshape(-1, L).copy()
    hs = HalfSpaces(normals[sel], offsets[sel], np.zeros(sel.size, bool))
    facets = facet_mask(hs, wv, vmask, tol)
    normals[sel] = np.where(facets[..., None], hs.normals, 0.0)
    offsets[sel] = np.where(facets, hs.offsets, np.inf)
    status = flat_status.copy()
    status[sel] = st
    return AWS(HalfSpaces(normals.reshape(res.halfspaces.normals.shape), offsets.reshape(res.halfspaces.offsets.shape),
                          res.halfspaces.infeasible), status.reshape(batch))


def _exact_margin(robot: Robot, ts: TensionSet, lift: _Lifted, rws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact mu (B,) and status (B,) on a 1-D batch: the most violated half-space
    that is a facet (compiled: candidates tried in order of distance)."""
    wv, vmask, st, tol = _polytope_vertices(robot, ts)
    mu = _polytope_kernels.exact_fm_margin(lift.A, lift.b, lift.d, lift.pairs, np.ascontiguousarray(rws), wv, vmask, tol)
    mu[st != Status.OK] = -np.inf
    return mu, st


@dataclass(frozen=True)
class Margin:
    """Capacity margin mu (...) (N / N m, positive inside) and Status codes (...)."""

    mu: np.ndarray
    status: np.ndarray


def capacity_margin(robot: Robot, rho: np.ndarray, pose: np.ndarray, rws_vertices: np.ndarray,
                    *, tipping: bool = True) -> Margin:
    """Exact capacity margin mu of RWS vertices (..., V, 3) or one wrench (..., 3) (Eq. 23).

    Inside the AWS the Fourier-Motzkin half-spaces give mu directly; the exact
    facet pass runs only on configurations whose margin is not positive.
    """
    rws_vertices = inputs.points(rws_vertices, "rws_vertices", inputs.WRENCH_UNITS)
    ts, lift = _lift(robot, rho, pose, tipping)
    batch = lift.status.shape
    rws = as_vertex_sets(rws_vertices, len(batch))
    mu = np.where(lift.status == Status.OK, _pair_margin(lift, rws), -np.inf)
    status = lift.status
    outside = (status == Status.OK) & (mu <= 1e-9 * _scale(ts))
    if outside.any():
        sel = np.flatnonzero(outside)
        pts = np.broadcast_to(rws, batch + rws.shape[-2:]).reshape((-1,) + rws.shape[-2:])[sel]
        mu_ex, st_ex = _exact_margin(robot, ts.subset(sel), lift.subset(sel), pts)
        mu, status = mu.reshape(-1).copy(), status.reshape(-1).copy()
        mu[sel], status[sel] = mu_ex, st_ex
        mu, status = mu.reshape(batch), status.reshape(batch)
    return Margin(mu=mu, status=status)
