"""Tension distribution: cable tensions tau (N) for a demanded platform wrench w.

Problem (paper reference [5], Rasheed et al., "Tension distribution algorithm for
planar MCDPRs"): at a configuration (rho, pose) find tau (q,) with

    W tau = w                       (wrench the cables exert on the platform)
    C tau <= d                      (rows: q upper limits, q lower limits, then in the
                                     default mode 2 tipping rows per base, see aws.tension_set)

and among the solutions pick the one **closest to the middle of the cable ranges**,

    minimise |tau - tau_ref|^2,   tau_ref = (tau_min + tau_max) / 2   (N)

Why this objective: a controller wants tensions away from both limits (a slack
cable loses authority, a saturated one leaves no room for feedback), and the
objective is strictly convex, so the optimum is unique and Lipschitz-continuous
in w and in the configuration: commanded tensions never jump. The minimum
2-norm (tau_ref = 0) drives cables to tau_min, i.e. towards slack; the midpoint
of the feasible lambda interval has no QP counterpart for q > 4. Any other
reference can be passed as ``tau_ref`` (both solvers use it the same way).

Tipping margin (``Mode.TIPPING``, option ``tipping_margin``, default ``TIPPING_MARGIN`` =
0.05; 0 gives the plain problem above). The optimum above is often clipped onto a
tipping row while the wrench is well inside the AWS: the base then stands with one foot
at 0 N. The margin changes that *choice*, never the feasibility. A unit tipping row
C_m tau <= d_m is the moment balance about one contact divided by |G_m| (m), and
|d_m| |G_m| = m_b g |x_cog - x_contact| is the base weight's moment about that contact;
the slack d_m - C_m tau times |G_m| is the tipping-moment slack (N m), i.e. the normal
force of the other foot times the contact span. The rows tightened by a fraction s,

    C_m tau <= d_m - s |d_m|      (tipping rows; cable-limit rows unchanged),

keep a tipping-moment slack of at least s m_b g |x_cog - x_contact| (s = 0.05: the foot
that would lift keeps >= 5 % of its cable-free static load). The distribution takes
s* = the largest s <= tipping_margin for which the tightened set still meets W tau = w
and solves the problem above on the tightened rows; if s* <= 0 (the exact set is empty)
nothing changes (status, fallback, AWS agreement). So: where the full margin fits, the
closest-to-tau_ref tensions with every base keeping 5 % (the plain choice when it
already keeps 5 %); in the thin band near the AWS boundary where it does not, the single
point that keeps the largest equal fraction s* in (0, 0.05) (s* -> 0 at the AWS
boundary). Taking the largest feasible s rather than falling back to the exact rows
keeps the tensions continuous in w (the fallback to the exact interval would jump by
about s |d_m| / |C_m k| at the band's edge) and keeps every base off its row strictly
inside the AWS. On the 1-D line, s* is a min over row pairs (``_graded``); the QP path
gets it from an LP (max s) and then solves the QP on the tightened rows.

Modes: ``Mode.TIPPING`` (default) adds the base tipping half-spaces;
``Mode.CLASSIC`` keeps only the cable limits (classic CDPR distribution), so a
light base can be tipped on purpose.

Solvers (same problem, same optimum):

* ``solve_closed_form`` (q = 4, one degree of redundancy): tau = tau0 + lam k with
  tau0 a particular solution and k the unit kernel of W. Row m gives
  a_m lam <= b_m (a_m = C_m k, b_m = d_m - C_m tau0); the feasible interval is
  [lo, hi] = [max_{a<0} b/a, min_{a>0} b/a], and lam* = clip(k . (tau_ref - tau0), lo, hi).
  Scalar inputs take a lean fast path (tens of microseconds); a leading batch
  axis is vectorised.
* ``solve_active_set`` (any q >= 4): the same QP by an exact, compiled active-set
  enumeration in the (q - 3)-dimensional kernel of W (``_active_set_kernels``; tens of
  microseconds for q = 6), with the closed form's infeasible fallback.
* ``solve_qp`` (any q): the same QP in cvxpy, solved by Clarabel (milliseconds; the
  cross-check).

Infeasible requests (no tau meets W tau = w and C tau <= d) get the **closest
feasible tensions**, lexicographically:

1. minimise the wrench error |W tau - w| (2-norm, N and N m mixed as in the
   capacity margin) subject to C tau <= d, i.e. W tau is the Euclidean
   projection of w on the AWS;
2. among those, the tensions closest to tau_ref.

If even C tau <= d is empty (a base that cannot stand under the cable limits),
the tipping rows are dropped from the fallback and reported as violated. The
closed form computes step 1 exactly by Wolfe's minimum-norm-point algorithm on
the images W v of the vertices v of the tension polytope (a finite, exact
active-set method) and step 2 on the 1-D fibre tau + mu k, compiled
(``_distribution_kernels.fallback``, ~40 us; ``_fallback_reference`` is the numpy
version, ~0.5 ms, kept as the reference the tests hold it to within 1e-9 N). The
QP solver solves the two steps as two QPs. The status is then INFEASIBLE and the
tensions always satisfy C tau <= d: a controller can always send them.

Status (never an exception or NaN for a configuration; ValueError for bad shapes):

================  ============================================================
FEASIBLE          W tau = w and C tau <= d (within FEAS_TOL)
INFEASIBLE        no such tau; the fallback above
SINGULAR          rank W < 3 (aligned cables): tau from the fallback (least wrench
                  error within the constraints), no tie-break along a kernel
DEGENERATE_CABLE  a cable has zero length (no direction); tau as for the other
                  statuses, ``residual`` tells whether w was met
================  ============================================================

Constraint rows are unit-normalised in tension space (aws.tension_set), so slacks
and ``violation`` are in N.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from enum import Enum, IntEnum
from functools import lru_cache

import numpy as np

from mcdpr_sim.analytic import inputs
from mcdpr_sim.analytic.aws import SINGULAR_TOL as _SINGULAR_TOL
from mcdpr_sim.analytic.aws import base_constants, kernel_vector, tension_set
from mcdpr_sim.analytic.statics import base_row_names
from mcdpr_sim.robot import Robot

#: Constraint violation (N, rows unit-normalised) still counted as feasible; round-off
#: on tensions of ~100 N is ~1e-13 N, so 1e-9 N only absorbs arithmetic error.
FEAS_TOL = 1e-9
#: A row is reported active when its slack d - C tau is below this (N). Looser than
#: FEAS_TOL so that the QP's interior-point answer (accurate to ~1e-9 N) reports the
#: same rows as the closed form.
ACTIVE_TOL = 1e-7
#: |C_m k| below this: row m is parallel to the solution line (it bounds no lambda).
PARALLEL_TOL = 1e-12
#: Tipping safety margin of the default mode (fraction, see "Tipping margin" in the module
#: doc): the distribution keeps, where it can, at least this fraction of each base's
#: gravity moment about each contact as tipping-moment slack. Choice only, never feasibility.
TIPPING_MARGIN = 0.05


class Status(IntEnum):
    FEASIBLE = 0
    INFEASIBLE = 1
    SINGULAR = 2
    DEGENERATE_CABLE = 3


class Mode(str, Enum):
    """Which constraints the distribution respects."""

    TIPPING = "tipping"    # cable limits and base tipping (default)
    CLASSIC = "classic"    # cable limits only (classic CDPR)


# --------------------------------------------------------------------------- problem


@dataclass(frozen=True)
class TensionProblem:
    """The constraint data of a distribution at one configuration or a batch.

    W (..., 3, q) (N per N, m), C (..., m, q) unit rows, d (..., m) N, tau_ref (..., q) N,
    degenerate (...) bool (a zero-length cable), names (m,) of the rows:
    ``"<cable> upper"``, ``"<cable> lower"``, ``"<base> left tipping"``, ``"<base> right tipping"``.
    """

    W: np.ndarray
    C: np.ndarray
    d: np.ndarray
    tau_ref: np.ndarray
    degenerate: np.ndarray
    names: tuple[str, ...]
    mode: Mode
    tipping_margin: float = TIPPING_MARGIN

    @property
    def margin_weight(self) -> np.ndarray:
        """c (..., m) N: row m is tightened to C_m tau <= d_m - s c_m (module doc, "Tipping
        margin"); |d_m| on the tipping rows, 0 on the cable-limit rows."""
        c = np.abs(self.d)
        c[..., :self.n_box_rows] = 0.0
        return c

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.d.shape[:-1]

    @property
    def n_cables(self) -> int:
        return self.W.shape[-1]

    @property
    def n_box_rows(self) -> int:
        return 2 * self.W.shape[-1]


def row_names(robot: Robot, mode: Mode = Mode.TIPPING) -> tuple[str, ...]:
    """Names of the constraint rows, in the order of aws.tension_set."""
    names = [f"{c.name} upper" for c in robot.cables] + [f"{c.name} lower" for c in robot.cables]
    if Mode(mode) is Mode.TIPPING:
        names += base_row_names(robot)
    return tuple(names)


def _check_margin(tipping_margin) -> float:
    m = float(tipping_margin)
    if not (math.isfinite(m) and m >= 0.0):
        raise ValueError(f"tipping_margin must be a finite fraction >= 0; got {tipping_margin!r}")
    return m


def tension_problem(robot: Robot, rho: np.ndarray, pose: np.ndarray, mode: Mode = Mode.TIPPING,
                    tau_ref: np.ndarray | None = None, tipping_margin: float = TIPPING_MARGIN,
                    base_accel=None) -> TensionProblem:
    """Constraint data at configurations rho (..., p) m, pose (..., 3) (x m, y m, phi rad).

    tau_ref (q,) or (..., q) N defaults to the middle of each cable's range.
    tipping_margin (fraction >= 0, TIPPING mode only; 0 = no margin): module doc.
    base_accel (..., p) m/s^2 along +x (None: quasi-static): the bases' d'Alembert forces in
    the tipping and sliding rows (``statics`` module doc).
    """
    mode = Mode(mode)
    tipping_margin = _check_margin(tipping_margin)
    rho, pose = inputs.configuration(robot, rho, pose)
    ts = tension_set(robot, rho, pose, tipping=mode is Mode.TIPPING, base_accel=base_accel)
    a = robot.arrays
    ref = 0.5 * (a.tau_min + a.tau_max) if tau_ref is None else np.asarray(tau_ref, float)
    if ref.shape[-1:] != (robot.n_cables,):
        raise ValueError(f"tau_ref must be (..., {robot.n_cables}) N; got shape {ref.shape}")
    ref = np.broadcast_to(ref, ts.d.shape[:-1] + (robot.n_cables,))
    return TensionProblem(W=ts.W, C=ts.C, d=ts.d, tau_ref=ref, degenerate=ts.degenerate_cable,
                          names=row_names(robot, mode), mode=mode,
                          tipping_margin=tipping_margin if mode is Mode.TIPPING else 0.0)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class TensionSolution:
    """One distribution (qpsolvers-like Solution).

    status : Status.
    tau : (q,) N, always finite and within the constraints used (see module doc).
    wrench : (3,) achieved wrench W tau (N, N, N m).
    residual : |W tau - w| (mixed N / N m, 2-norm).
    violation : max(0, max_m (C tau - d)_m) in N (> 0 only when C tau <= d is empty).
    slack : (m,) d - C tau in N.
    active : names of the rows with slack below ACTIVE_TOL.
    solver : "closed_form" or "qp".
    """

    status: Status
    tau: np.ndarray
    wrench: np.ndarray
    residual: float
    violation: float
    slack: np.ndarray
    active: tuple[str, ...]
    solver: str

    @property
    def found(self) -> bool:
        """True when the demanded wrench is met within the constraints."""
        return self.status == Status.FEASIBLE

    def primal_residual(self) -> float:
        """max(|W tau - w|, constraint violation), as qpsolvers' Solution."""
        return max(self.residual, self.violation)

    def is_feasible(self, eps: float = 1e-7) -> bool:
        return self.primal_residual() <= eps


@dataclass(frozen=True)
class TensionBatch:
    """Distributions over a batch (...): arrays with the batch axes leading.

    status (...) int Status codes, tau (..., q) N, wrench (..., 3), residual (...),
    violation (...) N, slack (..., m) N, active_mask (..., m) bool, names (m,).
    ``batch[i]`` (flat index or tuple) gives a TensionSolution.
    """

    status: np.ndarray
    tau: np.ndarray
    wrench: np.ndarray
    residual: np.ndarray
    violation: np.ndarray
    slack: np.ndarray
    active_mask: np.ndarray
    names: tuple[str, ...]
    solver: str

    @property
    def found(self) -> np.ndarray:
        return self.status == Status.FEASIBLE

    def __getitem__(self, i) -> TensionSolution:
        return TensionSolution(status=Status(int(self.status[i])), tau=self.tau[i], wrench=self.wrench[i],
                               residual=float(self.residual[i]), violation=float(self.violation[i]),
                               slack=self.slack[i], active=tuple(n for n, a in zip(self.names, self.active_mask[i]) if a),
                               solver=self.solver)


def _finish(status, tau, W, C, d, w, names, solver) -> TensionSolution:
    wrench = W @ tau
    slack = d - C @ tau
    e = wrench - w
    return TensionSolution(status=Status(status), tau=tau, wrench=wrench,
                           residual=math.sqrt(float(e @ e)),
                           violation=float(max(0.0, -slack.min())), slack=slack,
                           active=tuple(n for n, s in zip(names, slack) if s <= ACTIVE_TOL), solver=solver)


def _check(problem: TensionProblem, w: np.ndarray) -> np.ndarray:
    if not isinstance(problem, TensionProblem):
        raise ValueError(f"expected a TensionProblem (see tension_problem), got {type(problem).__name__}")
    w = inputs.points(w, "w", inputs.WRENCH_UNITS)
    if w.ndim > len(problem.batch_shape) + 1:
        raise inputs.AnalyticInputError(f"w: expected one wrench per configuration, shape {problem.batch_shape + (3,)}"
                                        f" ({inputs.WRENCH_UNITS}), got shape {w.shape}")
    try:
        if w.shape != problem.batch_shape + (3,):
            w = np.broadcast_to(w, problem.batch_shape + (3,))
    except ValueError:
        raise ValueError(f"wrench batch {w.shape[:-1]} does not match the configurations' {problem.batch_shape}") from None
    return w


# --------------------------------------------------------------------------- closed form (q = 4)


def _interval(a: np.ndarray, b: np.ndarray):
    """Feasible lambda interval of a lam <= b over the last axis: lo, hi, parallel rows' min b."""
    pos, neg = a > PARALLEL_TOL, a < -PARALLEL_TOL
    r = b / np.where(pos | neg, a, 1.0)
    hi = np.where(pos, r, np.inf).min(-1)
    lo = np.where(neg, r, -np.inf).max(-1)
    par = np.where(pos | neg, np.inf, b).min(-1)
    return lo, hi, par


def _particular(W: np.ndarray, w: np.ndarray, singular: np.ndarray) -> np.ndarray:
    """tau0 = W^T (W W^T)^-1 w (..., q); zero where singular."""
    M = W @ np.swapaxes(W, -1, -2)
    M = np.where(singular[..., None, None], np.eye(3), M)
    y = np.linalg.solve(M, w[..., None])
    return np.where(singular[..., None], 0.0, (np.swapaxes(W, -1, -2) @ y)[..., 0])


def _pick(lo, hi, par, lam_ref, a, b):
    """lam* and feasibility, exact interval first, then within FEAS_TOL."""
    feas = (lo <= hi) & (par >= 0.0)
    lam = np.clip(lam_ref, lo, np.maximum(hi, lo))
    lo_t, hi_t, par_t = _interval(a, b + FEAS_TOL)
    near = ~feas & (lo_t <= hi_t) & (par_t >= 0.0)
    lam = np.where(near, np.clip(0.5 * (lo + hi), lo_t, np.maximum(hi_t, lo_t)), lam)
    return np.where(np.isfinite(lam), lam, 0.0), feas | near


def _graded(a, b, c, margin):
    """Tipping margin on the lambda line (module doc, "Tipping margin"), over the last axis.

    Rows a lam <= b - s c (c >= 0: |d| on tipping rows, 0 on cable limits). Returns s* (...),
    the largest s <= margin for which the tightened interval is non-empty (negative where
    the exact interval is empty), and that interval lo, hi (...). A pair (i: a_i > 0,
    j: a_j < 0) needs g - s e >= 0, g = b_i/a_i - b_j/a_j, e = c_i/a_i - c_j/a_j >= 0; a
    row parallel to the line needs b - s c >= 0.
    """
    pos, neg = a > PARALLEL_TOL, a < -PARALLEL_TOL
    A = np.where(pos | neg, a, 1.0)
    rb, rc = b / A, c / A
    g = rb[..., :, None] - rb[..., None, :]
    e = rc[..., :, None] - rc[..., None, :]
    pair = pos[..., :, None] & neg[..., None, :] & (e > 0.0)
    s = np.where(pair, g / np.where(pair, e, 1.0), np.inf).min((-2, -1))
    par = ~(pos | neg) & (c > 0.0)
    s = np.minimum(s, np.where(par, b / np.where(par, c, 1.0), np.inf).min(-1))
    s = np.minimum(margin, s)
    lo, hi, _ = _interval(a, b - np.where(np.isfinite(s), s, 0.0)[..., None] * c)
    return s, lo, hi


def _det3(a, b, c) -> float:
    """det[a b c] of three 3-vectors (Python floats)."""
    return (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))


def _closed_form_fast(W, C, d, ref, w, degenerate, names, margin=0.0) -> TensionSolution:
    """Scalar fast path in Python floats (numpy's per-call overhead dominates at this size).

    Relies on the row order of TensionProblem: q upper-limit rows (+I), q lower-limit
    rows (-I), then general rows. Falls back to the numpy path for anything but a
    feasible request at a regular configuration.
    """
    cols = W.T.tolist()
    kk = [_det3(cols[1], cols[2], cols[3]), -_det3(cols[0], cols[2], cols[3]),
          _det3(cols[0], cols[1], cols[3]), -_det3(cols[0], cols[1], cols[2])]
    nk = math.sqrt(kk[0] * kk[0] + kk[1] * kk[1] + kk[2] * kk[2] + kk[3] * kk[3])
    fro = math.sqrt(sum(x * x for col in cols for x in col))
    if degenerate or nk <= _SINGULAR_TOL * max(fro, 1e-300) ** 3:
        return _closed_form_one(W, C, d, ref, w, degenerate, names, margin)
    # Particular solution: zero on the cable with the largest |k_i| (best-conditioned 3 x 3), Cramer.
    i0 = max(range(4), key=lambda i: abs(kk[i]))
    M = [cols[j] for j in range(4) if j != i0]
    wl = w.tolist()
    det = _det3(M[0], M[1], M[2])
    x = [_det3(wl, M[1], M[2]) / det, _det3(M[0], wl, M[2]) / det, _det3(M[0], M[1], wl) / det]
    tau0 = x[:i0] + [0.0] + x[i0:]
    k = [v / nk for v in kk]
    dl = d.tolist()
    rl = ref.tolist()
    lo, hi = -math.inf, math.inf
    rows = [(k[i], dl[i] - tau0[i]) for i in range(4)] + [(-k[i], dl[4 + i] + tau0[i]) for i in range(4)]
    for Cm, dm in zip(C[8:].tolist(), dl[8:]):
        rows.append((Cm[0] * k[0] + Cm[1] * k[1] + Cm[2] * k[2] + Cm[3] * k[3],
                     dm - (Cm[0] * tau0[0] + Cm[1] * tau0[1] + Cm[2] * tau0[2] + Cm[3] * tau0[3])))
    for a, b in rows:
        if a > PARALLEL_TOL:
            hi = min(hi, b / a)
        elif a < -PARALLEL_TOL:
            lo = max(lo, b / a)
        elif b < 0.0:
            return _closed_form_one(W, C, d, ref, w, degenerate, names, margin)
    if not lo <= hi:
        return _closed_form_one(W, C, d, ref, w, degenerate, names, margin)
    if margin > 0.0 and len(dl) > 8:                     # tipping margin (_graded, row by row)
        cl = [0.0] * 8 + [abs(x) for x in dl[8:]]
        up, dn = [], []
        s = margin
        for (a, b), c in zip(rows, cl):
            if a > PARALLEL_TOL:
                up.append((b / a, c / a))
            elif a < -PARALLEL_TOL:
                dn.append((b / a, c / a))
            elif c > 0.0:
                s = min(s, b / c)
        for bi, ci in up:
            for bj, cj in dn:
                e = ci - cj
                if e > 0.0:
                    s = min(s, (bi - bj) / e)
        if s > 0.0:
            lo, hi = -math.inf, math.inf
            for (a, b), c in zip(rows, cl):
                if a > PARALLEL_TOL:
                    hi = min(hi, (b - s * c) / a)
                elif a < -PARALLEL_TOL:
                    lo = max(lo, (b - s * c) / a)
            hi = max(hi, lo)
    lam = sum(k[i] * (rl[i] - tau0[i]) for i in range(4))
    lam = min(max(lam, lo), hi)
    tau = np.array([tau0[i] + lam * k[i] for i in range(4)])
    return _finish(Status.FEASIBLE, tau, W, C, d, w, names, "closed_form")


def _closed_form_one(W, C, d, ref, w, degenerate, names, margin=0.0) -> TensionSolution:
    """Scalar numpy path: W (3, 4), C (m, 4), d (m,), ref (4,), w (3,); margin: tipping margin."""
    k, singular = kernel_vector(W)
    if singular:
        tau, _ = _fallback(W, C, d, w, ref, None, 2 * W.shape[1])
        return _finish(Status.SINGULAR, tau, W, C, d, w, names, "closed_form")
    tau0 = W.T @ np.linalg.solve(W @ W.T, w)
    a = C @ k
    b = d - C @ tau0
    lo, hi, par = _interval(a, b)
    lam, ok = _pick(lo, hi, par, k @ (ref - tau0), a, b)
    status = Status.DEGENERATE_CABLE if degenerate else Status.FEASIBLE
    if ok and lo <= hi and par >= 0.0 and margin > 0.0 and len(d) > 2 * W.shape[1]:
        c = np.abs(d)
        c[:2 * W.shape[1]] = 0.0
        s, lo_s, hi_s = _graded(a, b, c, margin)
        if s > 0.0:
            lam = float(np.clip(k @ (ref - tau0), lo_s, max(hi_s, lo_s)))
    if ok:
        return _finish(status, tau0 + lam * k, W, C, d, w, names, "closed_form")
    tau, _ = _fallback(W, C, d, w, ref, k, 2 * W.shape[1])
    return _finish(Status.DEGENERATE_CABLE if degenerate else Status.INFEASIBLE, tau, W, C, d, w, names,
                   "closed_form")


def solve_closed_form(problem: TensionProblem, w: np.ndarray) -> TensionSolution | TensionBatch:
    """Exact distribution for q = 4 cables (one degree of redundancy).

    problem : TensionProblem at one configuration (returns a TensionSolution) or a batch
        (...) (returns a TensionBatch); w : (3,) or (..., 3), N, N, N m.
    """
    w = _check(problem, w)
    q = problem.n_cables
    if q != 4:
        raise ValueError(f"the closed form needs 4 cables (one degree of redundancy), the robot has {q}; use solve_qp")
    margin = float(problem.tipping_margin)
    if problem.batch_shape == ():
        return _closed_form_fast(problem.W, problem.C, problem.d, problem.tau_ref, w, bool(problem.degenerate),
                                 problem.names, margin)
    batch = problem.batch_shape
    m = problem.d.shape[-1]
    W = problem.W.reshape(-1, 3, q)
    C = np.broadcast_to(problem.C, batch + (m, q)).reshape(-1, m, q)
    d = problem.d.reshape(-1, m)
    ref = problem.tau_ref.reshape(-1, q)
    wf = w.reshape(-1, 3)
    degen = np.broadcast_to(problem.degenerate, batch).reshape(-1)
    k, singular = kernel_vector(W)
    tau0 = _particular(W, wf, singular)
    a = np.einsum("bmq,bq->bm", C, k)
    b = d - np.einsum("bmq,bq->bm", C, tau0)
    lo, hi, par = _interval(a, b)
    lam_ref = np.einsum("bq,bq->b", k, ref - tau0)
    lam, ok = _pick(lo, hi, par, lam_ref, a, b)
    if margin > 0.0 and m > 2 * q:                       # tipping margin: choice only, ok unchanged
        c = np.abs(d)
        c[:, :2 * q] = 0.0
        s, lo_s, hi_s = _graded(a, b, c, margin)
        use = ok & (lo <= hi) & (par >= 0.0) & (s > 0.0)   # exact interval non-empty
        lam = np.where(use, np.clip(lam_ref, lo_s, np.maximum(hi_s, lo_s)), lam)
    tau = tau0 + lam[:, None] * k
    status = np.where(ok, Status.FEASIBLE, Status.INFEASIBLE).astype(np.int8)
    status[degen] = Status.DEGENERATE_CABLE
    status[singular] = Status.SINGULAR
    for i in np.flatnonzero(~ok | singular):
        tau[i], _ = _fallback(W[i], C[i], d[i], wf[i], ref[i], None if singular[i] else k[i], 2 * q)
    wrench = np.einsum("bij,bj->bi", W, tau)
    slack = d - np.einsum("bmq,bq->bm", C, tau)
    return TensionBatch(status=status.reshape(batch), tau=tau.reshape(batch + (q,)),
                        wrench=wrench.reshape(batch + (3,)),
                        residual=np.linalg.norm(wrench - wf, axis=-1).reshape(batch),
                        violation=np.maximum(0.0, -slack.min(-1)).reshape(batch), slack=slack.reshape(batch + (m,)),
                        active_mask=(slack <= ACTIVE_TOL).reshape(batch + (m,)), names=problem.names,
                        solver="closed_form")


# --------------------------------------------------------------------------- fallback


@lru_cache(maxsize=None)
def _combos(m: int, q: int) -> np.ndarray:
    return np.array(list(itertools.combinations(range(m), q)), dtype=np.int64).reshape(-1, q)


@lru_cache(maxsize=None)
def _vertex_combos(m: int, q: int) -> np.ndarray:
    """_combos(m, q) without the sets holding both limit rows of one cable (i and q + i: rows
    +e_i and -e_i, det exactly 0, never a vertex): the compiled fallback's vertex candidates."""
    cb = _combos(m, q)
    clash = np.zeros(len(cb), bool)
    for i in range(q):
        clash |= (cb == i).any(-1) & (cb == q + i).any(-1)
    return np.ascontiguousarray(cb[~clash])


def _vertices(C: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distinct vertices (V, q) of {tau : C tau <= d} (C unit rows) by trying every q tight rows."""
    m, q = C.shape
    cb = _combos(m, q)
    Cs, ds = C[cb], d[cb]
    det = np.linalg.det(Cs)
    ok = np.abs(det) > 1e-10
    x = np.linalg.solve(np.where(ok[:, None, None], Cs, np.eye(q)), ds[..., None])[..., 0]
    tol = 1e-9 * np.maximum(1.0, np.abs(d).max())
    ok &= (x @ C.T - d <= tol).all(-1)
    if not ok.any():
        return np.zeros((0, q))
    return np.unique(np.round(x[ok], 10), axis=0)


def _min_norm_point(P: np.ndarray, max_iter: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """Wolfe's algorithm: the point of conv(P) (P (n, 3)) nearest the origin.

    Returns (S, lam): indices of the corral and its convex weights, x = lam @ P[S].
    Finite and exact up to round-off (Wolfe 1976).
    """
    # Work on P / |P|max: the weights lam are scale-free, and K below stays well conditioned
    # (with wrenches of ~10 kN its entries spanned 1 .. 1e9 and lstsq lost every weight).
    P = P / max(1.0, float(np.sqrt((P * P).sum(-1).max())))
    eps = 1e-12
    S = [int(np.argmin((P * P).sum(-1)))]
    lam = np.array([1.0])
    for _ in range(max_iter):
        x = lam @ P[S]
        j = int(np.argmin(P @ x))
        if x @ x - P[j] @ x <= eps or j in S:
            break
        S.append(j)
        lam = np.append(lam, 0.0)
        for _ in range(len(P) + 1):                       # minor cycles
            Q = P[S]
            n = len(S)
            K = np.zeros((n + 1, n + 1))
            K[:n, :n] = Q @ Q.T
            K[:n, n] = K[n, :n] = 1.0
            rhs = np.zeros(n + 1)
            rhs[n] = 1.0
            alpha = np.linalg.lstsq(K, rhs, rcond=None)[0][:n]
            if (alpha > 1e-14).all():
                lam = alpha
                break
            dec = alpha < lam
            theta = min(1.0, float(np.min(lam[dec] / (lam[dec] - alpha[dec])))) if dec.any() else 1.0
            lam = lam + theta * (alpha - lam)
            keep = lam > 1e-14
            keep[int(np.argmax(lam))] = True              # the corral is never empty
            S = [s for s, kp in zip(S, keep) if kp]
            lam = lam[keep] / lam[keep].sum()
    return np.array(S), lam


def _fallback(W, C, d, w, ref, k, n_box) -> tuple[np.ndarray, bool]:
    """Closest feasible tensions (module doc): least wrench error in C tau <= d, then nearest ref.

    Returns (tau, empty) where ``empty`` says C tau <= d had no point and only the
    cable limits (the first n_box rows) were kept. The compiled twin of
    ``_fallback_reference`` (``_distribution_kernels.fallback``: same steps, tolerances and
    tie-break; tests/control/test_fallback.py holds the two to 1e-9 N): ~10x faster.
    """
    from mcdpr_sim.control import _distribution_kernels

    m, q = C.shape
    c = np.ascontiguousarray
    use_k = k is not None
    tau = np.empty(q)
    empty = _distribution_kernels.fallback(c(W, dtype=float), c(C, dtype=float), c(d, dtype=float),
                                           c(w, dtype=float), c(ref, dtype=float),
                                           c(k, dtype=float) if use_k else np.zeros(q), use_k, int(n_box),
                                           _vertex_combos(m, q), _vertex_combos(int(n_box), q), float(PARALLEL_TOL), tau)
    return tau, bool(empty)


def _fallback_reference(W, C, d, w, ref, k, n_box) -> tuple[np.ndarray, bool]:
    """numpy reference of ``_fallback`` (the one the tests compare the compiled kernel with).

    Returns (tau, empty) where ``empty`` says C tau <= d had no point and only the
    cable limits (the first n_box rows) were kept.
    """
    V = _vertices(C, d)
    empty = len(V) == 0
    if empty:
        C, d = C[:n_box], d[:n_box]
        V = _vertices(C, d)
    S, lam = _min_norm_point(V @ W.T - w)
    tau = lam @ V[S]
    if k is not None:                                     # tie-break along the fibre W tau = const
        a = C @ k
        b = d - C @ tau
        lo, hi, _ = _interval(a, np.maximum(b, 0.0))
        if lo <= hi:
            tau = tau + float(np.clip(k @ (ref - tau), min(lo, 0.0), max(hi, 0.0))) * k
    return tau, empty


# --------------------------------------------------------------------------- QP (any q)


#: Clarabel tolerances: tighter than its defaults (1e-8) so the QP agrees with the
#: closed form to 1e-6 N on tensions of tens of N.
CLARABEL_SETTINGS = dict(tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11, tol_ktratio=1e-9, max_iter=200)


@lru_cache(maxsize=None)
def _qp_models(q: int, m: int):
    """DPP cvxpy problems for one (q, m), compiled once and re-solved with new parameters."""
    import cvxpy as cp

    tau = cp.Variable(q)
    W, C, d, w, ref = (cp.Parameter((3, q)), cp.Parameter((m, q)), cp.Parameter(m), cp.Parameter(3), cp.Parameter(q))
    main = cp.Problem(cp.Minimize(cp.sum_squares(tau - ref)), [W @ tau == w, C @ tau <= d])
    # Fallback step 1: least wrench error in the constraints; step 2: nearest ref on that wrench.
    ls = cp.Problem(cp.Minimize(cp.sum_squares(W @ tau - w)), [C @ tau <= d])
    tie = cp.Problem(cp.Minimize(cp.sum_squares(tau - ref)), [W @ tau == w, C @ tau <= d + 1e-9])
    # Tipping margin: the largest s in [0, margin] with W tau = w, C tau <= d - s c feasible.
    s, c, margin = cp.Variable(), cp.Parameter(m, nonneg=True), cp.Parameter(nonneg=True)
    lp = cp.Problem(cp.Maximize(s), [W @ tau == w, C @ tau + s * c <= d, s >= 0, s <= margin])
    return tau, (W, C, d, w, ref), main, ls, tie, (s, c, margin, lp)


def _qp_solve(prob) -> bool:
    import cvxpy as cp

    try:
        with warnings.catch_warnings():          # "may be inaccurate": the status says so
            warnings.simplefilter("ignore")
            prob.solve(solver=cp.CLARABEL, **CLARABEL_SETTINGS)
    except cp.error.SolverError:
        return False
    return prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


#: The QP's margin step: s* from the LP within this of the margin counts as the full margin;
#: below it the tightened set is (nearly) one point, so the QP gets it widened by
#: QP_MARGIN_SLACK N (the interior-point solver needs a non-empty interior).
QP_MARGIN_RTOL = 1e-7
QP_MARGIN_SLACK = 1e-9


def _qp_fresh(W, C, d, w, ref) -> np.ndarray | None:
    """The main QP built with constants (no parameters): Clarabel occasionally cycles to its
    iteration limit on the parametrised (DPP) form of a problem it solves directly."""
    import cvxpy as cp

    x = cp.Variable(W.shape[1])
    prob = cp.Problem(cp.Minimize(cp.sum_squares(x - ref)), [W @ x == w, C @ x <= d])
    return np.array(x.value, float) if _qp_solve(prob) and x.value is not None else None


def _qp_one(W, C, d, ref, w, degenerate, names, margin=0.0) -> TensionSolution:
    q, m = W.shape[1], C.shape[0]
    tau, (pW, pC, pd, pw, pref), main, ls, tie, (ps, pc, pmargin, lp) = _qp_models(q, m)
    s = np.linalg.svd(W, compute_uv=False)
    singular = s[-1] <= 1e-9 * max(s[0], 1e-300) if s.size == 3 else True
    pW.value, pC.value, pd.value, pw.value, pref.value = W, C, d, w, ref
    if margin > 0.0 and m > 2 * q and not singular:
        c = np.abs(d)
        c[:2 * q] = 0.0
        pc.value, pmargin.value = c, margin
        if _qp_solve(lp) and ps.value is not None and float(ps.value) > 0.0:
            s_star = float(ps.value)
            full = s_star >= margin * (1.0 - QP_MARGIN_RTOL)
            t_lp = np.array(tau.value, float)
            pd.value = d - margin * c if full else d - s_star * c + QP_MARGIN_SLACK
            d_t = pd.value
            ok = _qp_solve(main) and tau.value is not None
            t_qp = np.array(tau.value, float) if ok else _qp_fresh(W, C, d_t, w, ref)
            pd.value = d
            st = Status.DEGENERATE_CABLE if degenerate else Status.FEASIBLE
            return _finish(st, t_lp if t_qp is None else t_qp, W, C, d, w, names, "qp")
    if _qp_solve(main) and tau.value is not None:
        st = Status.SINGULAR if singular else (Status.DEGENERATE_CABLE if degenerate else Status.FEASIBLE)
        return _finish(st, np.array(tau.value, float), W, C, d, w, names, "qp")
    ok = _qp_solve(ls) and tau.value is not None
    if not ok:                                            # C tau <= d empty: cable limits only
        n_box = 2 * q
        Cb = np.vstack([C[:n_box], np.zeros((m - n_box, q))])
        db = np.concatenate([d[:n_box], np.ones(m - n_box)])
        pC.value, pd.value = Cb, db
        ok = _qp_solve(ls) and tau.value is not None
    t1 = np.array(tau.value, float) if ok else np.clip(ref, -pd.value[q:2 * q], pd.value[:q])
    pw.value = W @ t1
    t2 = np.array(tau.value, float) if (not singular and _qp_solve(tie) and tau.value is not None) else t1
    st = Status.SINGULAR if singular else (Status.DEGENERATE_CABLE if degenerate else Status.INFEASIBLE)
    return _finish(st, t2, W, C, d, w, names, "qp")


def solve_qp(problem: TensionProblem, w: np.ndarray) -> TensionSolution | TensionBatch:
    """The same distribution as a QP (cvxpy + Clarabel), any number of cables.

    Shapes as solve_closed_form. Slow (milliseconds per configuration): a cross-check
    and the general case, not the control-loop path.
    """
    w = _check(problem, w)
    if problem.batch_shape == ():
        return _qp_one(problem.W, problem.C, problem.d, problem.tau_ref, w, bool(problem.degenerate), problem.names,
                       problem.tipping_margin)
    batch, q, m = problem.batch_shape, problem.n_cables, problem.d.shape[-1]
    W = problem.W.reshape(-1, 3, q)
    C = np.broadcast_to(problem.C, batch + (m, q)).reshape(-1, m, q)
    d, ref, wf = problem.d.reshape(-1, m), problem.tau_ref.reshape(-1, q), w.reshape(-1, 3)
    degen = np.broadcast_to(problem.degenerate, batch).reshape(-1)
    sols = [_qp_one(W[i], C[i], d[i], ref[i], wf[i], bool(degen[i]), problem.names, problem.tipping_margin)
            for i in range(len(d))]
    return _batch_of(sols, batch, q, m, problem.names, "qp")


def _batch_of(sols, batch, q, m, names, solver) -> TensionBatch:
    """A TensionBatch of per-configuration solutions (flat list) with batch shape ``batch``."""
    return TensionBatch(status=np.array([s.status for s in sols], np.int8).reshape(batch),
                        tau=np.array([s.tau for s in sols]).reshape(batch + (q,)),
                        wrench=np.array([s.wrench for s in sols]).reshape(batch + (3,)),
                        residual=np.array([s.residual for s in sols]).reshape(batch),
                        violation=np.array([s.violation for s in sols]).reshape(batch),
                        slack=np.array([s.slack for s in sols]).reshape(batch + (m,)),
                        active_mask=np.array([s.slack <= ACTIVE_TOL for s in sols]).reshape(batch + (m,)),
                        names=names, solver=solver)


# --------------------------------------------------------------------------- any q, compiled


def _block_vertices(C: np.ndarray, d: np.ndarray, q: int) -> np.ndarray:
    """Vertices (V, q) of {C tau <= d}: rows [upper (q), lower (q), base rows], each base row on
    its own base's cables. The polytope is the product of one small polytope per block of
    cables coupled by a row (a base), so their vertices are enumerated per block and combined
    (C(10, 3) candidates per 3-cable base with tipping and sliding rows, not C(20, 6))."""
    extra = C[2 * q:]
    parent = list(range(q))                      # union-find of the cables a row couples
    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i
    for row in extra:
        nz = np.flatnonzero(row != 0.0)
        for j in nz[1:]:
            parent[root(j)] = root(nz[0])
    V = np.zeros((1, q))
    for r0 in sorted({root(i) for i in range(q)}):
        cab = np.array([i for i in range(q) if root(i) == r0])
        rows = [i for i, row in enumerate(extra) if np.any(row[cab] != 0.0)]
        Cb = np.concatenate([C[cab][:, cab], C[q + cab][:, cab], extra[rows][:, cab]])
        db = np.concatenate([d[cab], d[q + cab], d[2 * q + np.array(rows, int)]])
        from mcdpr_sim.control import _distribution_kernels
        Vb = _distribution_kernels.vertices(np.ascontiguousarray(Cb), np.ascontiguousarray(db),
                                            _vertex_combos(len(db), len(cab)))
        if len(Vb) == 0:
            return np.zeros((0, q))
        out = np.repeat(V, len(Vb), axis=0)
        out[:, cab] = np.tile(Vb, (len(V), 1))
        V = out
    return V


def _active_set_one(W, C, d, ref, w, degenerate, names, margin=0.0) -> TensionSolution:
    """One distribution by the compiled active-set method (``_active_set_kernels``), any q >= 4;
    the infeasible fallback as the closed form's (compiled Wolfe step, then the projection
    at the reached wrench); a singular W takes the QP path."""
    from mcdpr_sim.control import _active_set_kernels, _distribution_kernels

    q, m = W.shape[1], C.shape[0]
    c = np.ascontiguousarray
    W, C, d, ref, w = c(W, dtype=float), c(C, dtype=float), c(d, dtype=float), c(ref, dtype=float), c(w, dtype=float)
    cw = np.abs(d)
    cw[:2 * q] = 0.0
    tau = np.empty(q)
    st = _active_set_kernels.distribute_one(W, C, d, w, ref, cw, float(margin), _SINGULAR_TOL, FEAS_TOL,
                                            QP_MARGIN_RTOL, QP_MARGIN_SLACK, tau)
    if st == 2:
        return _qp_one(W, C, d, ref, w, degenerate, names, margin)
    if st == 0:
        return _finish(Status.DEGENERATE_CABLE if degenerate else Status.FEASIBLE, tau, W, C, d, w, names,
                       "active_set")
    V = _block_vertices(C, d, q)
    empty = V.shape[0] == 0
    if empty:                                    # no tension meets every row: the cable limits only
        V = _block_vertices(C[:2 * q], d[:2 * q], q)
    P = V @ W.T - w
    S, lam = _distribution_kernels.min_norm_point(np.ascontiguousarray(P), 1000)
    tau = lam @ V[S]
    rows = 2 * q if empty else m
    near = np.empty(q)                           # tie-break: nearest tau_ref on the reached wrench
    # The rows relaxed to hold tau itself (round-off of the Wolfe step), never beyond.
    d_tie = np.maximum(d[:rows], C[:rows] @ tau)
    if _active_set_kernels.distribute_one(W, C[:rows].copy(), d_tie, W @ tau, ref, np.zeros(rows),
                                          0.0, _SINGULAR_TOL, FEAS_TOL, QP_MARGIN_RTOL, QP_MARGIN_SLACK, near) == 0:
        tau = near
    return _finish(Status.DEGENERATE_CABLE if degenerate else Status.INFEASIBLE, tau, W, C, d, w, names,
                   "active_set")


def solve_active_set(problem: TensionProblem, w: np.ndarray) -> TensionSolution | TensionBatch:
    """The distribution by the compiled active-set method, any number of cables q >= 4 (module doc
    of ``_active_set_kernels``): the QP's optimum to round-off, tens of microseconds per call for
    q = 6. Shapes as solve_closed_form."""
    w = _check(problem, w)
    if problem.batch_shape == ():
        return _active_set_one(problem.W, problem.C, problem.d, problem.tau_ref, w, bool(problem.degenerate),
                               problem.names, problem.tipping_margin)
    batch, q, m = problem.batch_shape, problem.n_cables, problem.d.shape[-1]
    W = problem.W.reshape(-1, 3, q)
    C = np.broadcast_to(problem.C, batch + (m, q)).reshape(-1, m, q)
    d, ref, wf = problem.d.reshape(-1, m), problem.tau_ref.reshape(-1, q), w.reshape(-1, 3)
    degen = np.broadcast_to(problem.degenerate, batch).reshape(-1)
    sols = [_active_set_one(W[i], C[i], d[i], ref[i], wf[i], bool(degen[i]), problem.names, problem.tipping_margin)
            for i in range(len(d))]
    return _batch_of(sols, batch, q, m, problem.names, "active_set")


# --------------------------------------------------------------------------- convenience


_STATUS = (Status.FEASIBLE, Status.INFEASIBLE)      # the compiled kernel's status codes


class _CompiledDistributor:
    """What the compiled scalar distributors share: the robot, mode and margin, the row names, the
    default reference (mid-range tensions) and the kernels' leading robot constants ``_head``."""

    def __init__(self, robot: Robot, mode: Mode, tipping_margin: float):
        from mcdpr_sim.analytic.geometry import MIN_CABLE_LENGTH

        self.robot, self.mode = robot, Mode(mode)
        self.tipping_margin = _check_margin(tipping_margin) if self.mode is Mode.TIPPING else 0.0
        a = robot.arrays
        self._p = robot.n_bases
        self.names = row_names(robot, self.mode)
        self._m = len(self.names)
        self._ref = np.ascontiguousarray(0.5 * (a.tau_min + a.tau_max), dtype=float)
        self._zero_accel = np.zeros(self._p)
        c = np.ascontiguousarray
        self._head = (c(a.exit_local, dtype=float), c(a.attach_local, dtype=float), c(a.cable_base, dtype=np.int64),
                      base_constants(robot), c(a.tau_min, dtype=float), c(a.tau_max, dtype=float),
                      self.mode is Mode.TIPPING, float(self.tipping_margin), float(MIN_CABLE_LENGTH),
                      float(_SINGULAR_TOL))


class FastDistributor(_CompiledDistributor):
    """Compiled scalar path of ``distribute`` for one 4-cable robot and mode (control loops).

    ``__call__(rho (p,), pose (3,), w (3,), tau_ref (4,) or None)`` returns the same
    TensionSolution as ``solve_closed_form(tension_problem(...), w)`` (to round-off,
    tested to 1e-9 N) in a few microseconds: geometry, W, the unit tipping rows and
    the closed form in one numba kernel (``_distribution_kernels.closed_form_config``), the
    infeasible fallback included (``_distribution_kernels.fallback``, tens of microseconds).
    Where that kernel declines (a zero-length cable, singular W), and for inputs of other
    shapes or non-finite inputs, it calls the numpy path, so the answer is always that of
    the closed form.
    """

    def __init__(self, robot: Robot, mode: Mode = Mode.TIPPING, tipping_margin: float = TIPPING_MARGIN):
        from mcdpr_sim.control import _distribution_kernels

        if robot.n_cables != 4:
            raise ValueError(f"the closed form needs 4 cables, the robot has {robot.n_cables}")
        super().__init__(robot, mode, tipping_margin)
        self._kernel = _distribution_kernels.closed_form_config
        self._consts = self._head + (float(PARALLEL_TOL), float(ACTIVE_TOL), float(FEAS_TOL),
                                     _vertex_combos(self._m, 4), _vertex_combos(8, 4))
        self._active = {0: ()}

    def _names_of(self, mask: int) -> tuple[str, ...]:
        act = self._active.get(mask)
        if act is None:
            act = self._active[mask] = tuple(n for i, n in enumerate(self.names) if mask >> i & 1)
        return act

    def __call__(self, rho, pose, w, tau_ref=None, base_accel=None) -> TensionSolution:
        try:
            rho_, pose_, w_ = np.asarray(rho, float), np.asarray(pose, float), np.asarray(w, float)
            ref = self._ref if tau_ref is None else np.asarray(tau_ref, float)
            acc = self._zero_accel if base_accel is None else np.asarray(base_accel, float)
        except (TypeError, ValueError):              # the numpy path says what is wrong
            return solve_closed_form(self._problem(rho, pose, tau_ref, base_accel), w)
        rho, pose, w = rho_, pose_, w_
        # NaN/inf go to the numpy path, which names the argument.
        if (rho.shape == (self._p,) and pose.shape == (3,) and w.shape == (3,) and ref.shape == (4,)
                and acc.shape == (self._p,)
                and all(map(math.isfinite, rho.tolist() + pose.tolist() + w.tolist() + acc.tolist()))):
            out = np.empty(7 + self._m)
            # Writable copies: the kernel types its inputs together, and a read-only view (a
            # broadcast row, say) would not match the others.
            st, res, viol, mask = self._kernel(np.array(rho), np.array(pose), np.array(acc), np.array(w),
                                               np.array(ref), *self._consts, out)
            if st >= 0:
                # = TensionSolution(status=..., ...), without the frozen dataclass's per-field setattr.
                sol = object.__new__(TensionSolution)
                sol.__dict__.update(status=_STATUS[st], tau=out[:4], wrench=out[4:7], residual=res,
                                    violation=viol, slack=out[7:], active=self._names_of(mask),
                                    solver="closed_form")
                return sol
        return solve_closed_form(self._problem(rho, pose, tau_ref, base_accel), w)

    def _problem(self, rho, pose, tau_ref, base_accel=None) -> TensionProblem:
        return tension_problem(self.robot, rho, pose, self.mode, tau_ref, self.tipping_margin, base_accel)


class GeneralDistributor(_CompiledDistributor):
    """Compiled scalar path of ``distribute`` for any cable count (control loops of robots with
    more than 4 cables): geometry, W, the unit base rows and the active-set QP in one numba call
    (``_active_set_kernels.distribute_config``), the same TensionSolution as ``solve_active_set``
    on ``tension_problem`` (to round-off). Infeasible requests, a singular W, a zero-length
    cable and odd inputs take that numpy path (its fallback)."""

    def __init__(self, robot: Robot, mode: Mode = Mode.TIPPING, tipping_margin: float = TIPPING_MARGIN):
        from mcdpr_sim.control import _active_set_kernels

        super().__init__(robot, mode, tipping_margin)
        self._q = robot.n_cables
        self._kernel = _active_set_kernels.distribute_config
        self._consts = self._head + (float(FEAS_TOL), float(QP_MARGIN_RTOL), float(QP_MARGIN_SLACK))

    def __call__(self, rho, pose, w, tau_ref=None, base_accel=None) -> TensionSolution:
        try:
            rho_, pose_, w_ = np.array(rho, float), np.array(pose, float), np.array(w, float)
            ref = self._ref.copy() if tau_ref is None else np.array(tau_ref, float)
            acc = self._zero_accel.copy() if base_accel is None else np.array(base_accel, float)
        except (TypeError, ValueError):
            rho_ = None
        if (rho_ is not None and rho_.shape == (self._p,) and pose_.shape == (3,) and w_.shape == (3,)
                and ref.shape == (self._q,) and acc.shape == (self._p,)):
            out = np.empty(self._q + 3 + self._m)
            st, res, viol = self._kernel(rho_, pose_, acc, w_, ref, *self._consts, out)
            if st == 0:
                q = self._q
                slack = out[q + 3:]
                sol = object.__new__(TensionSolution)
                sol.__dict__.update(status=Status.FEASIBLE, tau=out[:q], wrench=out[q:q + 3], residual=res,
                                    violation=viol, slack=slack,
                                    active=tuple(n for n, s in zip(self.names, slack) if s <= ACTIVE_TOL),
                                    solver="active_set")
                return sol
        return solve_active_set(tension_problem(self.robot, rho, pose, self.mode, tau_ref, self.tipping_margin,
                                                base_accel), w)


_FAST: dict = {}


def fast_distributor(robot: Robot, mode: Mode = Mode.TIPPING,
                     tipping_margin: float = TIPPING_MARGIN) -> FastDistributor | GeneralDistributor:
    """The compiled scalar distributor of (robot, mode, tipping_margin), built once: a
    FastDistributor (closed form) for 4 cables, a GeneralDistributor (active set) otherwise."""
    key = (id(robot), Mode(mode), _check_margin(tipping_margin))
    hit = _FAST.get(key)
    if hit is None or hit[0] is not robot:
        if len(_FAST) > 64:
            _FAST.clear()
        cls = FastDistributor if robot.n_cables == 4 else GeneralDistributor
        hit = _FAST[key] = (robot, cls(robot, mode, tipping_margin))
    return hit[1]


def distribute(robot: Robot, rho: np.ndarray, pose: np.ndarray, w: np.ndarray, *, mode: Mode = Mode.TIPPING,
               solver: str = "auto", tau_ref: np.ndarray | None = None,
               tipping_margin: float = TIPPING_MARGIN, base_accel=None) -> TensionSolution | TensionBatch:
    """Tensions for wrench w (..., 3) at (rho (..., p), pose (..., 3)) and base accelerations
    base_accel (..., p) m/s^2 (None: quasi-static); see the module doc.

    solver : "auto" (default: "closed_form" for 4 cables, "active_set" otherwise),
    "closed_form" (q = 4 only), "active_set" (any q, compiled) or "qp" (cvxpy + Clarabel).
    One configuration of a 4-cable robot takes the compiled path (``FastDistributor``, same
    result). tipping_margin: fraction >= 0 (TIPPING mode; 0 = none), module doc "Tipping margin".
    """
    if solver == "auto":
        solver = "closed_form" if robot.n_cables == 4 else "active_set"
    solvers = {"closed_form": solve_closed_form, "active_set": solve_active_set, "qp": solve_qp}
    if solver not in solvers:
        raise ValueError(f"unknown solver {solver!r}; use one of {sorted(solvers)}")
    one = np.ndim(rho) == 1 and np.ndim(pose) == 1 and (base_accel is None or np.ndim(base_accel) == 1)
    if one and ((solver == "closed_form" and robot.n_cables == 4) or (solver == "active_set" and robot.n_cables != 4)):
        return fast_distributor(robot, mode, tipping_margin)(rho, pose, w, tau_ref, base_accel)
    return solvers[solver](tension_problem(robot, rho, pose, mode, tau_ref, tipping_margin, base_accel), w)
