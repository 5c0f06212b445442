"""Available Wrench Set with base equilibrium and capacity margin mu (Eq. 16, 23).

Fast exact method for one degree of redundancy (q = 4 cables, 3 DoF): every
tension giving wrench w is tau = W^+ w + lam k, k spanning ker W. The tension
limits and the base tipping half-spaces (both linear in tau) become linear in
(w, lam); eliminating the scalar lam (Fourier-Motzkin) gives the AWS as
half-spaces in wrench space, vectorised over configurations.

The margin over all those half-spaces is exact for wrenches inside the AWS (a
redundant half-space is never closer than the facets). Outside it is only a
lower bound, so configurations whose margin is not positive get an exact pass:
the vertices of the tension polytope (a product of one small polygon per base,
because a base's tipping rows involve only its own cables) are enumerated, and a
half-space is a facet iff the face where its two (or one) tension rows are tight
maps by W onto a 2-D set. Incidence is tested in tension space, row by row,
relative to that row's range over the polytope; dimension from the images by W
of tension *edges* (differences of vertices), each against its own size. No
tolerance rests on one wrench-space scale, so cables of 1e-3 N and 1e12 N can
share a robot (an earlier wrench-space test with tolerance 1e-9 x tau_max |W|
called the AWS of one 1.3e10 N cable FLAT, mu = -inf).
The inner loops (lifted rows, the margin over all pairs, the exterior facet
search, vertex enumeration) are compiled (``_polytope_kernels``, ``_tension_set_kernels``); the arrays around them
stay numpy. One configuration instead runs the whole chain, exact pass included, in one
compiled call (``_tension_set_kernels.margin_one``, a few us: same kernels, same results). ``benchmarks/bench_aws.py`` measures it against the generic projection.

Units: wrench rows are (f_x N, f_y N, m N m); margins mix N and N m as in the paper.

Accepted range (``check_tension_limits``, AnalyticInputError beyond it, naming the cable):
|tau_min|, |tau_max| <= TAU_LIMIT = 1e12 N, and each range tau_max - tau_min either 0 or
at least MIN_RELATIVE_RANGE = 1e-9 of the cable's largest |tension|. Positions, wrenches
and twists have bounds too (``geometry``: POSITION_LIMIT, VECTOR_LIMIT). Within them mu
agrees with the generic projection and with exact rational arithmetic to 1e-12 of
max(S, |mu|), S the largest generator |W_i| max|tau_i| (tests/analytic/test_aws.py);
round-off is of order 1e-16 of that.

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

from mcdpr_sim.analytic import _polytope_kernels, _tension_set_kernels, geometry, inputs, statics
from mcdpr_sim.analytic.geometry import MIN_CABLE_LENGTH, TAU_LIMIT, VECTOR_LIMIT
from mcdpr_sim.analytic.polytope import (
    HalfSpaces,
    eliminate_scalar_unchecked,
    enumerate_vertices,
    vertex_sets,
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
# TAU_LIMIT (geometry, 1e12 N): the largest accepted |tau_min|, |tau_max| of a cable. Up to
# it results are checked against the generic projection and an exact rational reference
# (tests/analytic/test_aws.py); beyond it ``tension_set`` raises AnalyticInputError.
#: A cable's tension range tau_max - tau_min must be 0 (a fixed tension) or at least
#: this fraction of its largest |tension|: a narrower range is below what the
#: tension-space rank tests resolve (their round-off grows as |tau| / range).
MIN_RELATIVE_RANGE = 1e-9
#: The tension polytope's extent along a cable below this fraction of the cable's
#: tension (e.g. a tipping limit squeezing it) counts as a fixed tension.
SNAP_REL = 1e-9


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


def check_tension_limits(robot: Robot) -> None:
    """Raise AnalyticInputError unless every cable's tension limits are usable.

    Accepted: tau_min and tau_max finite with |tau| <= TAU_LIMIT (1e12 N), and
    tau_max - tau_min either <= 0 (a fixed tension, or an empty set: status EMPTY)
    or at least MIN_RELATIVE_RANGE (1e-9) times max(|tau_min|, |tau_max|).
    The message names the cable, the value and the bound.
    """
    for i, c in enumerate(robot.cables):
        where = f"robot {robot.name!r}, cable {c.name!r} (cables[{i}])"
        for key in ("tau_min", "tau_max"):
            v = getattr(c, key)
            try:
                ok = bool(np.isfinite(v)) and abs(v) <= TAU_LIMIT
            except TypeError:
                ok = False
            if not ok:
                raise inputs.AnalyticInputError(
                    f"{where}: {key} = {v!r} N; tension limits must be finite with |{key}| <= {TAU_LIMIT:g} N "
                    f"(the analytic model is verified up to that bound)")
        width, mag = c.tau_max - c.tau_min, max(abs(c.tau_min), abs(c.tau_max))
        if 0.0 < width < MIN_RELATIVE_RANGE * mag:
            raise inputs.AnalyticInputError(
                f"{where}: tau_max - tau_min = {width!r} N is narrower than {MIN_RELATIVE_RANGE:g} x "
                f"{mag!r} N, which float64 cannot resolve; set tau_min = tau_max (a fixed tension) or widen the range")


def base_constants(robot: Robot) -> np.ndarray:
    """The kernels' per-base constants (p, 7) (``_tension_set_kernels.BC_*``): contacts, cog,
    weight N, mass kg, mu_f (0 for a rigidly held base)."""
    a = robot.arrays
    return np.ascontiguousarray(np.column_stack([a.contact_x[:, 0], a.contact_x[:, 1], a.cog_local[:, 0],
                                                 a.cog_local[:, 1], a.base_mass * a.gravity, a.base_mass,
                                                 np.where(a.slides, a.friction, 0.0)]), dtype=float)


def tension_set(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool = True,
                base_accel=None) -> TensionSet:
    """Tension limits and, when ``tipping``, base equilibrium at configurations (rho, pose):
    the tipping rows and, for friction-held bases, the sliding rows (``statics.base_row_names``),
    with base accelerations base_accel (..., p) m/s^2 along +x (None: quasi-static).

    W and the unit base rows come from a compiled loop (``_tension_set_kernels.tension_rows``) that
    follows ``geometry.cable_geometry`` and ``statics.base_halfspaces_from`` step by step
    (tests compare them); a row whose arms all vanish keeps its bare sign test 0 <= h.
    Raises AnalyticInputError for bad rho / pose / base_accel and for tension limits outside
    ``check_tension_limits``.
    """
    check_tension_limits(robot)
    a = robot.arrays
    q, p = robot.n_cables, robot.n_bases
    rho, pose = geometry.configuration(robot, rho, pose)
    acc = statics.base_accelerations(robot, base_accel)
    batch = geometry.batch_shape(("rho", rho, 1), ("pose", pose, 1), ("base_accel", acc, 1))
    n = int(np.prod(batch))
    flat = lambda x, k: np.ascontiguousarray(np.broadcast_to(x, batch + (k,)).reshape(n, k))  # noqa: E731
    W, G, h, degenerate = _tension_set_kernels.tension_rows(
        flat(rho, p), flat(pose, 3), flat(acc, p), a.exit_local, a.attach_local, a.cable_base, base_constants(robot),
        bool(tipping), MIN_CABLE_LENGTH)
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
    so |k| / |W|_F^3 is a scale-free rank test. W is first divided by its largest
    |entry| (k's direction does not change), so no scale of W overflows or underflows.
    W must be finite with shape (..., 3, 4) (else AnalyticInputError naming W).
    """
    W = geometry.array_arg(W, "W", (3, 4), "wrench matrix", np.inf)
    top = np.abs(W).max((-2, -1), initial=0.0)
    W = W / np.where(top > 0, top, 1.0)[..., None, None]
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
        pts = vertex_sets(_wrenches(rws_vertices, "rws_vertices"), self.status.shape, "rws_vertices")
        mu = self.halfspaces.margin_unchecked(pts)
        return np.where(self.status == Status.OK, mu, -np.inf)


def _wrenches(x, name: str) -> np.ndarray:
    """Wrench vertex sets (..., V, 3) or wrenches (..., 3): finite, |entries| <= VECTOR_LIMIT."""
    return geometry.bounded(inputs.points(x, name, inputs.WRENCH_UNITS), name, VECTOR_LIMIT, inputs.WRENCH_UNITS)


def _scale(ts: TensionSet) -> np.ndarray:
    """Wrench-set scale (...) in N: the largest generator |W_i| max(|tau_min_i|, |tau_max_i|).

    No absolute floor, so tolerances built on it follow the robot's tension scale."""
    tau = np.maximum(np.abs(ts.tau_max), np.abs(ts.tau_min))
    return (np.sqrt((ts.W * ts.W).sum(-2)) * tau).max(-1)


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
    k: np.ndarray          # (..., 4) the unit kernel vector whose signs fixed the row order

    def halfspaces(self) -> HalfSpaces:
        return eliminate_scalar_unchecked(self.A, self.b, self.d, self.pairs, self.status.shape)

    def subset(self, sel: np.ndarray) -> "_Lifted":
        nb, size = self.status.ndim, self.status.size
        f = lambda x: x.reshape((size,) + x.shape[nb:])[sel]  # noqa: E731
        return _Lifted(f(self.A), f(self.b), f(self.d), self.pairs, f(self.status), self.n_tip, f(self.k))


def _lift(robot: Robot, rho: np.ndarray, pose: np.ndarray, tipping: bool,
          base_accel=None) -> tuple[TensionSet, _Lifted]:
    q = robot.n_cables
    if q != 4:
        raise ValueError(f"the fast AWS half-spaces need 4 cables (one degree of redundancy), the robot has "
                         f"{q}; capacity_margin takes any q >= 4 (aws_any), aws_generic_one gives the facets")
    ts = tension_set(robot, rho, pose, tipping, base_accel)
    batch = ts.degenerate_cable.shape
    n, t = ts.degenerate_cable.size, ts.G.shape[-2]
    flat = lambda x, *tail: np.ascontiguousarray(np.broadcast_to(x, batch + tail).reshape((n,) + tail))  # noqa: E731
    # tau = W^+ w + lam k: a row c tau <= e becomes (c W^+) w + (c k) lam <= e (compiled loop).
    A, b, d, singular, k = _tension_set_kernels.lifted_rows(flat(ts.W, 3, 4), flat(ts.G, t, 4), flat(ts.h, t),
                                                            flat(ts.tau_min, 4), flat(ts.tau_max, 4), SINGULAR_TOL)
    m = A.shape[1]
    A, b, d, singular = A.reshape(batch + (m, 3)), b.reshape(batch + (m,)), d.reshape(batch + (m,)), \
        singular.reshape(batch)
    status = np.full(ts.degenerate_cable.shape, Status.OK, dtype=np.int8)
    status[singular] = Status.SINGULAR
    status[ts.degenerate_cable] = Status.DEGENERATE_CABLE
    return ts, _Lifted(A, b, d, _fm_pairs(q, ts.G.shape[-2]), status, ts.G.shape[-2], k.reshape(batch + (4,)))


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


def aws(robot: Robot, rho: np.ndarray, pose: np.ndarray, *, tipping: bool = True, exact: bool = False,
        base_accel=None) -> AWS:
    """AWS half-spaces by the fast method (q = 4). ``exact`` prunes them to facets (slower).

    rho (..., p) m, pose (..., 3), base_accel (..., p) m/s^2 (None: quasi-static); with
    ``tipping=False`` only the tension limits count (no tipping or sliding rows). The
    half-spaces' normals do not depend on base_accel and their offsets are affine in it
    (a Fourier-Motzkin offset is a fixed positive combination of two rows' offsets).
    """
    ts, lift = _lift(robot, rho, pose, tipping, base_accel)
    hs = lift.halfspaces()
    status = lift.status.copy()
    status[hs.infeasible & (status == Status.OK)] = Status.EMPTY
    res = AWS(hs, status)
    if exact:
        res = _exact(robot, ts, lift, res)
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
    base_c = base_constants(robot)
    verts, mask = np.zeros((B, 1, q)), np.ones((B, 1), bool)
    for j in range(robot.n_bases):
        cab = np.flatnonzero(jb == j)
        own = [_tension_set_kernels.base_row_index(base_c, j, r) for r in range(4 if robot.bases[j].slides else 2)]
        rows = list(cab) + list(q + cab) + ([ts.n_box_rows + r for r in own] if has_tip else [])
        x, ok = _compact(*enumerate_vertices(ts.C[:, rows][:, :, cab], ts.d[:, rows]))
        V, M = verts.shape[1], x.shape[1]
        verts = np.repeat(verts, M, axis=1)
        verts[:, :, cab] = np.tile(x, (1, V, 1))
        mask = np.repeat(mask, M, axis=1) & np.tile(ok, (1, V))
    return verts, mask


@dataclass(frozen=True)
class _TensionPolytope:
    """Vertices of the tension polytope of a 1-D batch B, for the facet and dimension tests.

    tau (B, V, q) N with mask (B, V); W (B, 3, q); ext (B, q) N the polytope's extent
    along each cable; fixed (B, q) cables whose extent is below SNAP_REL of their
    tension (a fixed tension: their round-off adds no dimension); T (B, m, q),
    e (B, m): the tension rows behind the lifted rows (same order); status (B,):
    OK, EMPTY (no vertex) or FLAT (W maps the polytope onto less than 3-D).
    """

    tau: np.ndarray
    mask: np.ndarray
    W: np.ndarray
    fixed: np.ndarray
    ext: np.ndarray
    T: np.ndarray
    e: np.ndarray
    status: np.ndarray

    def kernel_args(self) -> tuple:
        c = np.ascontiguousarray
        return c(self.T), c(self.e), c(self.tau), c(self.mask), c(self.W), c(self.fixed), c(self.ext)


def _lifted_tension_rows(ts: TensionSet, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows T (B, m, q), offsets e (B, m) of C tau <= d in the lifted order of ``lifted_rows``:
    per cable the row with c k >= 0 (upper limit where k_i >= 0), the tipping rows, then the twins."""
    q, t = ts.W.shape[-1], ts.G.shape[-2]
    B = k.shape[0]
    sgn = np.where(k >= 0, 1.0, -1.0)
    T = np.zeros((B, 2 * q + t, q))
    ar = np.arange(q)
    T[:, ar, ar] = sgn
    T[:, q + t + ar, ar] = -sgn
    T[:, q:q + t] = ts.G
    upper, lower = ts.tau_max, -ts.tau_min
    e = np.concatenate([np.where(sgn > 0, upper, lower), ts.h, np.where(sgn > 0, lower, upper)], -1)
    return T, e


def _tension_polytope(robot: Robot, ts: TensionSet, k: np.ndarray) -> _TensionPolytope:
    """Tension vertices, extents and status (see _TensionPolytope) of a 1-D batch."""
    tv, tmask = _tension_vertices(robot, ts)
    tv = np.ascontiguousarray(tv)
    any_v = tmask.any(-1)
    ext, fixed = _polytope_kernels.tension_extents(tv, tmask, SNAP_REL)
    W = np.ascontiguousarray(ts.W)
    T, e = _lifted_tension_rows(ts, k)
    st = np.full(any_v.shape, Status.OK, dtype=np.int8)
    st[~_polytope_kernels.full_dimensional(tv, tmask, W, fixed)] = Status.FLAT
    st[~any_v] = Status.EMPTY
    return _TensionPolytope(tv, tmask, W, fixed, ext, T, e, st)


def _exact(robot: Robot, ts: TensionSet, lift: _Lifted, res: AWS) -> AWS:
    """Prune res to facets where its status is OK; set EMPTY / FLAT there."""
    batch = res.status.shape
    flat_status = res.status.reshape(-1)
    sel = np.flatnonzero(flat_status == Status.OK)
    if sel.size == 0:
        return res
    sub = lift.subset(sel)
    tp = _tension_polytope(robot, ts.subset(sel), sub.k)
    L = res.halfspaces.offsets.shape[-1]
    normals = res.halfspaces.normals.reshape(-1, L, 3).copy()
    offsets = res.halfspaces.offsets.reshape(-1, L).copy()
    facets = _polytope_kernels.facet_slots(np.ascontiguousarray(sub.A), np.ascontiguousarray(sub.b), sub.pairs,
                                           *tp.kernel_args())
    facets &= np.isfinite(offsets[sel])
    normals[sel] = np.where(facets[..., None], normals[sel], 0.0)
    offsets[sel] = np.where(facets, offsets[sel], np.inf)
    status = flat_status.copy()
    status[sel] = tp.status
    return AWS(HalfSpaces(normals.reshape(res.halfspaces.normals.shape), offsets.reshape(res.halfspaces.offsets.shape),
                          res.halfspaces.infeasible), status.reshape(batch))


def _exact_margin(robot: Robot, ts: TensionSet, lift: _Lifted, rws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact mu (B,) and status (B,) on a 1-D batch: the most violated half-space
    that is a facet (compiled: candidates tried in order of distance)."""
    tp = _tension_polytope(robot, ts, lift.k)
    mu = _polytope_kernels.exact_fm_margin(np.ascontiguousarray(lift.A), np.ascontiguousarray(lift.b),
                                           np.ascontiguousarray(lift.d), lift.pairs, np.ascontiguousarray(rws),
                                           *tp.kernel_args())
    st = tp.status.copy()
    st[(st == Status.OK) & ~np.isfinite(mu)] = Status.FLAT         # no half-space at all: cannot be full-dim
    mu[st != Status.OK] = -np.inf
    return mu, st


@dataclass(frozen=True)
class Margin:
    """Capacity margin mu (...) (N / N m, positive inside) and Status codes (...)."""

    mu: np.ndarray
    status: np.ndarray


class _MarginOne:
    """The robot's constants for ``_tension_set_kernels.margin_one`` (the scalar path of
    ``capacity_margin``), built once per robot; ``None`` from ``of`` where it does not apply
    (not 4 cables, or tension limits that ``check_tension_limits`` refuses: the checked path
    then raises, in its own order)."""

    def __init__(self, robot: Robot):
        from itertools import combinations

        a = robot.arrays
        q, p = robot.n_cables, robot.n_bases
        c = np.ascontiguousarray
        self.p = p
        self.zero_accel = np.zeros(p)
        base_c = base_constants(robot)
        self.head = (c(a.exit_local, dtype=float), c(a.attach_local, dtype=float), c(a.cable_base, dtype=np.int64),
                     base_c, c(a.tau_min, dtype=float), c(a.tau_max, dtype=float))
        self.tail = {}
        for tipping in (False, True):
            t = int(_tension_set_kernels.n_base_rows(base_c, tipping))
            blocks = []
            for j in range(p):
                nc = int((a.cable_base == j).sum())
                own = (4 if robot.bases[j].slides else 2) if tipping else 0
                blocks.append(list(combinations(range(2 * nc + own), nc)))
            combos = np.zeros((p, max(len(b) for b in blocks), max(q, 1)), np.int64)
            for j, blk in enumerate(blocks):
                if blk and blk[0]:
                    combos[j, :len(blk), :len(blk[0])] = blk
            self.tail[tipping] = (bool(tipping), float(MIN_CABLE_LENGTH), float(SINGULAR_TOL), float(SNAP_REL),
                                  float(geometry.POSITION_LIMIT), float(VECTOR_LIMIT), _pair_block_mask(q, t),
                                  c(_fm_pairs(q, t), dtype=np.int64), combos,
                                  np.array([len(b) for b in blocks], np.int64))

    @classmethod
    def of(cls, robot: Robot) -> _MarginOne | None:
        hit = _MARGIN_ONE.get(id(robot))
        if hit is not None and hit[0] is robot:
            return hit[1]
        try:                                     # a frozen robot: its limits are checked once
            check_tension_limits(robot)
            ctx = cls(robot) if robot.n_cables == 4 else None
        except inputs.AnalyticInputError:
            ctx = None
        if len(_MARGIN_ONE) >= 16:
            _MARGIN_ONE.clear()
        _MARGIN_ONE[id(robot)] = (robot, ctx)
        return ctx


#: id(robot) -> (robot, its _MarginOne or None); the robot kept so that an id is not reused.
_MARGIN_ONE: dict[int, tuple[Robot, _MarginOne | None]] = {}


def _floats(x) -> np.ndarray | None:
    """x as a float64 array, None if it is not numbers (the checked path then names it)."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return None


def _plain(x: np.ndarray) -> np.ndarray:
    """x writable and C-contiguous (the kernel's one signature: a read-only view would compile another)."""
    return x if x.flags.c_contiguous and x.flags.writeable else np.array(x)


def _margin_one(robot: Robot, rho, pose, rws_vertices, tipping: bool, base_accel=None) -> Margin | None:
    """``capacity_margin`` at one configuration by one compiled call, or None where it does not
    apply (a batch, other shapes, inputs out of range: the checked path handles them and names
    the error)."""
    rho, pose = _floats(rho), _floats(pose)
    if rho is None or pose is None or rho.ndim != 1 or pose.shape != (3,):
        return None
    ctx = _MarginOne.of(robot)
    rws = _floats(rws_vertices)
    if ctx is None or rws is None or rho.shape != (ctx.p,):
        return None
    acc = ctx.zero_accel if base_accel is None else _floats(base_accel)
    if acc is None or acc.shape != (ctx.p,):
        return None
    if rws.ndim == 1:
        if rws.shape != (3,):
            return None
        rws = rws.reshape(1, 3)
    elif rws.ndim != 2 or rws.shape[1] != 3 or rws.shape[0] == 0:
        return None
    mu, st = _tension_set_kernels.margin_one(_plain(rho), _plain(pose), _plain(acc), _plain(rws), *ctx.head,
                                             *ctx.tail[bool(tipping)])
    if st < 0:
        return None
    res = object.__new__(Margin)                 # = Margin(mu=..., status=...) without the frozen setattr
    res.__dict__["mu"] = np.array(mu)
    res.__dict__["status"] = np.array(st, np.int8)
    return res


def capacity_margin(robot: Robot, rho: np.ndarray, pose: np.ndarray, rws_vertices: np.ndarray,
                    *, tipping: bool = True, base_accel=None) -> Margin:
    """Exact capacity margin mu of RWS vertices (..., V, 3) or one wrench (..., 3) (Eq. 23).

    Inside the AWS the Fourier-Motzkin half-spaces give mu directly; the exact
    facet pass runs only on configurations whose margin is not positive. One
    configuration (rho (p,), pose (3,), rws (3,) or (V, 3)) goes through one compiled
    call (``_tension_set_kernels.margin_one``: the same kernels, bit-identical results).
    Other cable counts (q >= 4) take ``aws_any.capacity_margin_any`` (exact, per-base hyperplane
    shifting). base_accel (..., p) m/s^2 along +x (None: quasi-static): the d'Alembert force of each base
    (``statics`` module doc).
    """
    if robot.n_cables != 4:                      # more redundancy: hyperplane shifting (aws_any)
        from mcdpr_sim.analytic.aws_any import capacity_margin_any
        return capacity_margin_any(robot, rho, pose, rws_vertices, tipping=tipping, base_accel=base_accel)
    res = _margin_one(robot, rho, pose, rws_vertices, tipping, base_accel)
    if res is not None:
        return res
    rws_vertices = _wrenches(rws_vertices, "rws_vertices")
    ts, lift = _lift(robot, rho, pose, tipping, base_accel)
    batch = lift.status.shape
    rws = vertex_sets(rws_vertices, batch, "rws_vertices")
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
