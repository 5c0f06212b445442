"""Efficiency maps mu(k, rho_2) and nu(k, rho_2) for any segment time (paper Figs. 6-8).

The AWS and ATS half-spaces depend on the configuration (path point k, active
base position rho_2) only. They are computed once per configuration with the
analytic core's batched ``aws`` / ``ats`` and folded with the time law:

    mu_k(rho_2; T) = min_l (o_l - |n_l| . h - n_l . w_k(T)),  w_k(T) = c_k + e_k x,  x = T^-2
                   = min_l (a_l - b_l x)

(``h`` the RWS box half-widths: the box vertex farthest along n_l is w + |n_l| h),
and likewise nu_k(rho_2; T) = min_l (a'_l - b'_l y), y = 1 / T. So each
configuration carries a few lines in x; evaluating every time is one small min.

Exactness: the fast (Fourier-Motzkin) half-spaces give mu exactly where mu >= 0
and its exact sign elsewhere (``mcdpr_sim.analytic.aws``), which is all the planner
uses: the feasible x interval [x_lo, x_hi] (all lines >= 0) is exact, and inside
it the minimum over the lines is the exact margin. Outside it a map value is -inf.
Other cable counts (5 to 8): the exact AWS facets by hyperplane shifting
(``analytic.aws_any.worst_case_halfspaces``), so the same holds.

Pruning (exact): the x range of the time grid, clipped to the feasible interval,
is cut into pieces [u0, u1]; on a piece the lower envelope E(x) <= U :=
min_l max(f_l(u0), f_l(u1)), so a line whose minimum over the piece exceeds U is
never the minimum there. Lines dropped on every piece are dropped; typically a
few of the ~32 AWS half-spaces (4 cables) survive. The survivors then pass an exact envelope
test (``_on_envelope``). ``lines_reference`` is the numpy definition of the fold and
both stages; ``_lines`` runs the compiled ``planners._kernels.fold_lines``
(bit-identical, tested), and ``MarginLines.evaluate`` the compiled evaluation.

Fused path (4 cables, the default there): ``_fused`` computes a batch's AWS and ATS half-spaces
and folds them into lines in one compiled pass (``planners._fused_kernels.map_lines``: the same
kernels on block-sized scratch, no (C, 156, 3) arrays), bit-identical to the staged
``_aws_halfspaces`` + ``_lines`` of ``_work`` (tests/planners/test_fused_maps.py), about twice as
fast. Other cable counts always take the staged path. The fused workers write each
configuration's lines straight into the maps' layout in memory shared with the parent
(``build_maps(shared=...)``, ``_fused_kernels.map_lines_into`` and ``compact_lines``): nothing is
pickled back or assembled serially (bit-identical to the batches' assembly,
tests/planners/test_shared_maps_and_scheme.py).

Base acceleration: with a finite ``accel_max`` A on the active base the AWS is taken at the
worst base acceleration in [-A, A] (``_aws_halfspaces``: the d'Alembert force -m_b a_b at the
base's cog enters the tipping and sliding rows; the half-spaces' normals do not depend on a_b
and their offsets are affine in it, so the worst case of each offset is min(o(+A), o(-A)), and
mu the minimum over the interval), since the acceleration-bounded schemes (``planners.accel``)
use accelerations in that interval. A = inf keeps the paper's quasi-static maps (a_b = 0).

Grid: rho_2 = rho_min + i h with h = ``exact_rho_step`` (every speed-bound window a
whole number of cells) unless the task or the caller gives a step.
"""

from __future__ import annotations

import math
import mmap
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic.ats import ats
from mcdpr_sim.analytic.aws import Status, aws
from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.errors import InputError

from . import _kernels as _k
from .task import Task, round_up_text
from .trajectory import PathSamples, path_samples

#: Lines whose interval minimum is within this (relative) of the envelope bound are kept.
#: Keeping a redundant line is harmless; this only guards the test against rounding.
PRUNE_RTOL = 1e-9
#: Pieces of the time range tested separately when pruning (more pieces: fewer lines kept).
PRUNE_PIECES = 16
#: Line slots per map cell of the shared layout the fused workers write into (``build_maps``): the
#: shipped robots keep at most 7 mu and 3 nu lines; a cell keeping more makes ``build_maps``
#: recompute the maps by batches (same results, slower).
SHARED_LINES_MU, SHARED_LINES_NU = 12, 8


@dataclass(frozen=True)
class MarginLines:
    """Margin as a function of the time variable x = T^-power at each map cell.

    margin(k, r; x) = min_l (a[k, r, l] - b[k, r, l] x) for x_lo[k, r] <= x <= x_hi[k, r],
    -inf outside (constraint violated, configuration degenerate, or not computed).

    Attributes
    ----------
    a, b : [K, N, L] lines (units of the margin: N / N m for mu, m/s / rad/s for nu).
    x_lo, x_hi : [K, N] feasible interval of x (s^-power); empty (lo > hi) when infeasible.
    power : 2 for mu (acceleration ~ T^-2), 1 for nu (velocity ~ T^-1).
    x_range : (x_min, x_max) the lines are exact for (from the task's time grid).
    n_lines : [K] int, lines in use at each point (slots beyond are +inf padding).
    """

    a: np.ndarray
    b: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    power: int
    x_range: tuple[float, float]
    n_lines: np.ndarray

    def x_of(self, T) -> np.ndarray:
        """x = T^-power for segment times T (...) in s."""
        return np.asarray(T, float) ** (-self.power)

    def _x_checked(self, T) -> np.ndarray:
        x = self.x_of(np.atleast_1d(T))
        lo, hi = self.x_range
        if np.any(x < lo * (1 - 1e-12)) or np.any(x > hi * (1 + 1e-12)):
            raise ValueError(f"segment times {np.atleast_1d(T).tolist()} s lie outside the range the maps "
                             f"were built for (x = T^-{self.power} in [{lo:.6g}, {hi:.6g}]); rebuild the maps "
                             "with that time range")
        return x

    def evaluate(self, k: np.ndarray, T: np.ndarray, n_cols: int | None = None) -> np.ndarray:
        """Margins [m, n, N] at points k (n,) for times T (m,) s; -inf where infeasible.

        n_cols : evaluate only the first n_cols cells (the others are returned as -inf).
        Computed by the compiled ``planners._kernels.evaluate_lines`` (bit-identical to
        ``evaluate_reference``).

        Raises ValueError if a time lies outside the range the lines were pruned for.
        """
        x = self._x_checked(T)
        N = self.a.shape[1]
        c = N if n_cols is None else max(1, min(int(n_cols), N))
        return _k.evaluate_lines(self.a, self.b, self.x_lo, self.x_hi, self.n_lines.astype(np.int64),
                                 np.ascontiguousarray(np.atleast_1d(k), np.int64), np.ascontiguousarray(x), c)

    def evaluate_reference(self, k: np.ndarray, T: np.ndarray, n_cols: int | None = None) -> np.ndarray:
        """``evaluate`` in numpy (the definition)."""
        x = self._x_checked(T)
        L = max(int(self.n_lines[k].max(initial=1)), 1)
        N = self.a.shape[1]
        c = N if n_cols is None else max(1, min(int(n_cols), N))
        a, b = self.a[k, :c, :L], self.b[k, :c, :L]                   # (n, c, L)
        xs = x[:, None, None, None]
        m = (a[None] - b[None] * xs).min(-1)                          # (m, n, c)
        ok = (xs[..., 0] >= self.x_lo[k, :c][None]) & (xs[..., 0] <= self.x_hi[k, :c][None]) & (m >= 0)
        out = np.full((len(x), len(k), N), -np.inf)
        out[..., :c] = np.where(ok, m, -np.inf)
        return out


def lines_reference(normals: np.ndarray, offsets: np.ndarray, status: np.ndarray, c: np.ndarray, e: np.ndarray,
                    box: np.ndarray, x_range: tuple[float, float], power: int):
    """Fold half-spaces (C, L, 3), (C, L) with w = c + e x (C, 3) into pruned lines (numpy definition).

    a_l = o_l - |n_l| . box - n_l . c and b_l = n_l . e (three-term sums left to right);
    [x_lo, x_hi] = {x : a_l - b_l x >= 0 for all l} (empty: x_lo = inf, x_hi = -inf, also
    when the status is not OK); then the two pruning stages of the module docstring on
    [u0, u1] = [x_lo, x_hi] clipped to x_range, with PRUNE_PIECES pieces uniform in
    T = x^(-1/power) (T = 1 / sqrt(x) or 1 / x; x = 1 / (T T) or 1 / T).
    Returns a (C, L'), b (C, L') (kept lines in slot order, padding +inf / 0,
    L' = max(1, most lines kept by a cell)), x_lo (C,), x_hi (C,).
    ``_lines`` computes the same with the compiled ``planners._kernels.fold_lines``.
    """
    # Keep only slots used somewhere in the batch (the FM pair pattern is shared: ~32 of 156).
    cols = np.flatnonzero(np.isfinite(offsets).any(0))
    normals, offsets = normals[:, cols], offsets[:, cols]
    used = np.isfinite(offsets)
    nz = np.where(used[..., None], normals, 0.0)
    n0, n1, n2 = nz[..., 0], nz[..., 1], nz[..., 2]
    absdot = np.abs(n0) * box[0] + np.abs(n1) * box[1] + np.abs(n2) * box[2]
    cdot = n0 * c[:, None, 0] + n1 * c[:, None, 1] + n2 * c[:, None, 2]
    a = np.where(used, offsets - absdot - cdot, np.inf)
    b = n0 * e[:, None, 0] + n1 * e[:, None, 1] + n2 * e[:, None, 2]
    # Feasible x interval: a - b x >= 0 on every line.
    with np.errstate(divide="ignore", invalid="ignore"):
        r = a / b
    x_hi = np.where(used & (b > 0), r, np.inf).min(-1)
    x_lo = np.where(used & (b < 0), r, -np.inf).max(-1)
    flat_bad = (used & (b == 0) & (a < 0)).any(-1) | (status != Status.OK)
    x_lo = np.where(flat_bad, np.inf, x_lo)
    x_hi = np.where(flat_bad, -np.inf, x_hi)
    u0 = np.maximum(x_range[0], x_lo)
    u1 = np.minimum(x_range[1], x_hi)
    empty = u0 > u1
    u0, u1 = np.where(empty, x_range[0], u0), np.where(empty, x_range[0], u1)

    def t_of(x):
        return 1.0 / np.sqrt(x) if power == 2 else 1.0 / x

    # Sub-intervals uniform in T between the clipped ends (exact test per piece).
    T0, T1 = t_of(u1), t_of(np.where(u0 > 0, u0, 1e-300))
    T1 = np.minimum(T1, t_of(x_range[0])) if x_range[0] > 0 else T1
    T = T0[:, None] + (T1 - T0)[:, None] * (np.arange(PRUNE_PIECES + 1) / PRUNE_PIECES)[None, :]
    edges = 1.0 / (T * T) if power == 2 else 1.0 / T
    edges[:, 0], edges[:, -1] = u1, u0
    f = np.where(used[:, None, :], a[:, None, :] - b[:, None, :] * edges[:, :, None], np.inf)   # (C, S+1, L)
    fmax, fmin = np.maximum(f[:, 1:], f[:, :-1]), np.minimum(f[:, 1:], f[:, :-1])
    U = fmax.min(-1, keepdims=True)
    keep = (fmin <= U + PRUNE_RTOL * (np.abs(U) + 1.0)).any(1) & used
    keep &= ~empty[:, None]
    a_out, b_out = _compact(a, b, keep)
    # Exact envelope test on the survivors: line l is kept iff {x in [u0, u1] : f_l <= f_m for all m}
    # is not empty (intersection of half-lines, O(L^2) per cell).
    keep2 = _on_envelope(a_out, b_out, u0, u1) & ~empty[:, None]
    a_out, b_out = _compact(a_out, b_out, keep2)
    x_lo = np.where(empty, np.inf, x_lo)
    x_hi = np.where(empty, -np.inf, x_hi)
    return a_out, b_out, x_lo, x_hi


def _lines(normals: np.ndarray, offsets: np.ndarray, status: np.ndarray, c: np.ndarray, e: np.ndarray,
           box: np.ndarray, x_range: tuple[float, float], power: int):
    """``lines_reference`` computed by the compiled kernel (bit-identical, see planners._kernels)."""
    a, b, count, x_lo, x_hi = _k.fold_lines(
        np.ascontiguousarray(normals, float), np.ascontiguousarray(offsets, float),
        np.ascontiguousarray(status == Status.OK), np.ascontiguousarray(c, float), np.ascontiguousarray(e, float),
        np.ascontiguousarray(box, float), float(x_range[0]), float(x_range[1]), int(power), PRUNE_PIECES,
        PRUNE_RTOL)
    L = max(int(count.max(initial=0)), 1)
    return a[:, :L].copy(), b[:, :L].copy(), x_lo, x_hi


_JOB: dict | None = None


def _fused_constants(robot: Robot, samples: PathSamples, rho_fixed: np.ndarray, j: int, accel_max: float) -> tuple:
    """The robot's constants for ``_fused_kernels.map_lines`` (4 cables), checked as ``aws`` / ``ats``
    check them: tension limits, and accel_max within ``statics.ACCEL_LIMIT``."""
    from mcdpr_sim.analytic import _tension_set_kernels, geometry, statics
    from mcdpr_sim.analytic import aws as aws_mod
    from mcdpr_sim.analytic.ats import elimination_pairs
    from mcdpr_sim.analytic.polytope import ZERO_TOL

    aws_mod.check_tension_limits(robot)
    if not math.isinf(accel_max):
        acc = np.zeros(robot.n_bases)
        acc[j] = accel_max
        statics.base_accelerations(robot, acc)                       # raises beyond ACCEL_LIMIT
    a = robot.arrays
    c = np.ascontiguousarray
    base_c = aws_mod.base_constants(robot)
    t = int(_tension_set_kernels.n_base_rows(base_c, True))
    # The ATS is numpy's in the staged path: take its attachment vectors (they depend on the pose only).
    K = samples.n_points
    r_np = geometry.cable_geometry(robot, np.broadcast_to(rho_fixed, (K, len(rho_fixed))), samples.pose).r
    return (c(r_np, dtype=float), c(a.exit_local, dtype=float), c(a.attach_local, dtype=float),
            c(a.cable_base, dtype=np.int64), base_c, c(a.tau_min, dtype=float), c(a.tau_max, dtype=float),
            float(geometry.MIN_CABLE_LENGTH), float(aws_mod.SINGULAR_TOL), c(aws_mod._fm_pairs(4, t), dtype=np.int64),
            c(a.speed_max, dtype=float), float(a.rho_dot_max[j]), c(elimination_pairs(robot)[0], dtype=np.int64),
            float(ZERO_TOL))


def _fused(sl: slice):
    """``_work`` for a 4-cable robot by the fused kernel (``planners._fused_kernels``; bit-identical)."""
    from . import _fused_kernels

    J = _JOB
    r_np, exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length, singular_tol, aws_pairs, \
        speed_max, v_max, ats_pairs, zero_tol = J["fused"]
    out = _fused_kernels.map_lines(
        np.ascontiguousarray(J["kk"][sl], np.int64), np.ascontiguousarray(J["rr"][sl], np.int64), J["grid"],
        np.ascontiguousarray(J["rho_fixed"], float), int(J["j"]), np.ascontiguousarray(J["pose"], float), r_np,
        np.ascontiguousarray(J["c"], float), np.ascontiguousarray(J["e"], float), np.ascontiguousarray(J["v"], float),
        np.ascontiguousarray(J["rws_box"], float), np.ascontiguousarray(J["rts_box"], float), np.array(J["x_mu"]),
        np.array(J["x_nu"]), float(J["accel_max"]), exit_local, attach_local, cable_base, base_c, tau_min, tau_max,
        min_length, singular_tol, aws_pairs, speed_max, v_max, ats_pairs, zero_tol, PRUNE_PIECES, PRUNE_RTOL)

    def trim(a, b, count, lo, hi):
        L = max(int(count.max(initial=0)), 1)
        return a[:, :L].copy(), b[:, :L].copy(), lo, hi

    return sl, trim(*out[:5]), trim(*out[5:])


def _fused_shared(sl: slice):
    """``_fused`` writing straight into the job's shared map layout (``_fused_kernels.map_lines_into``);
    returns (sl, largest mu count, largest nu count)."""
    from . import _fused_kernels

    J = _JOB
    r_np, exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length, singular_tol, aws_pairs, \
        speed_max, v_max, ats_pairs, zero_tol = J["fused"]
    m_mu, m_nu = _fused_kernels.map_lines_into(
        J["out"], int(J["N"]), np.ascontiguousarray(J["kk"][sl], np.int64), np.ascontiguousarray(J["rr"][sl], np.int64),
        J["grid"], np.ascontiguousarray(J["rho_fixed"], float), int(J["j"]), np.ascontiguousarray(J["pose"], float),
        r_np, np.ascontiguousarray(J["c"], float), np.ascontiguousarray(J["e"], float),
        np.ascontiguousarray(J["v"], float), np.ascontiguousarray(J["rws_box"], float),
        np.ascontiguousarray(J["rts_box"], float), np.array(J["x_mu"]), np.array(J["x_nu"]), float(J["accel_max"]),
        exit_local, attach_local, cable_base, base_c, tau_min, tau_max, min_length, singular_tol, aws_pairs,
        speed_max, v_max, ats_pairs, zero_tol, PRUNE_PIECES, PRUNE_RTOL)
    return sl, int(m_mu), int(m_nu)


def _shared_array(n: int, dtype, shared: bool) -> np.ndarray:
    """(n,) uninitialised; ``shared``: in an anonymous shared mapping that forked workers write into."""
    if not shared or not hasattr(mmap, "MAP_SHARED"):      # no shared mappings (not POSIX): no fork either
        return np.empty(n, dtype)
    mm = mmap.mmap(-1, max(np.dtype(dtype).itemsize * n, 8), flags=mmap.MAP_SHARED)
    return np.frombuffer(mm, dtype, count=n)


def _release_tail(x: np.ndarray, n_keep: int) -> None:
    """Give back the pages of a shared mapping beyond its first n_keep entries (no-op otherwise)."""
    mm = x
    while isinstance(mm, np.ndarray):
        mm = mm.base
    if isinstance(mm, memoryview):               # np.frombuffer keeps a view of the mapping
        mm = mm.obj
    if not isinstance(mm, mmap.mmap) or not hasattr(mmap, "MADV_REMOVE"):
        return
    start = -(-n_keep * x.itemsize // mmap.PAGESIZE) * mmap.PAGESIZE
    if start < len(mm):
        try:
            mm.madvise(mmap.MADV_REMOVE, start, len(mm) - start)
        except OSError:                          # not supported here: the pages stay, nothing else changes
            pass


def _shared_layout(K: int, N: int, shared: bool) -> tuple:
    """The outputs of ``_fused_kernels.map_lines_into`` for K x N cells (flat), shared when asked."""
    C = K * N
    out = []
    for L in (SHARED_LINES_MU, SHARED_LINES_NU):
        out += [_shared_array(C * L, float, shared).reshape(C, L), _shared_array(C * L, float, shared).reshape(C, L),
                _shared_array(C, np.int64, shared), _shared_array(C, float, shared), _shared_array(C, float, shared)]
    return tuple(out)


def _compacted(out: tuple, L: int, W: int, n_comp: np.ndarray, K: int, N: int, power: int,
               x_range) -> MarginLines:
    """MarginLines of a shared layout (a, b (K N, W), count, lo, hi), compacted in place to width L."""
    from . import _fused_kernels

    a, b, count, lo, hi = out
    fa, fb = a.reshape(-1), b.reshape(-1)
    n_lines = np.zeros(K, np.int64)
    _fused_kernels.compact_lines(fa, fb, count, lo, hi, n_comp.astype(np.int64), N, W, L, n_lines)
    _release_tail(fa, K * N * L), _release_tail(fb, K * N * L)
    return MarginLines(fa[:K * N * L].reshape(K, N, L), fb[:K * N * L].reshape(K, N, L), lo.reshape(K, N),
                       hi.reshape(K, N), power, x_range, n_lines)


def _run_batches(work, slices, workers: int, progress) -> list:
    """work(sl) for every batch, in ``workers`` forked processes (the children inherit _JOB)."""
    results = []
    if workers > 1 and len(slices) > 1 and "fork" in mp.get_all_start_methods():
        # Load (or compile, and cache) the kernels once, before the fork: the children then load
        # them, rather than each compiling and writing numba's cache at once.
        work(slice(0, 1))
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as ex:
            for res in ex.map(work, slices):
                results.append(res)
                if progress is not None:
                    progress(res[0].stop - res[0].start)
    else:
        for sl in slices:
            results.append(work(sl))
            if progress is not None:
                progress(sl.stop - sl.start)
    return results


def _work(sl: slice):
    """Lines of the configurations kk[sl], rr[sl] of the current job (see build_maps)."""
    J = _JOB
    k, r = J["kk"][sl], J["rr"][sl]
    rho = np.broadcast_to(J["rho_fixed"], (len(k), len(J["rho_fixed"]))).copy()
    rho[:, J["j"]] = J["grid"][r]
    pose = J["pose"][k]
    normals, offsets, status = _aws_halfspaces(J["robot"], rho, pose, J["j"], J["accel_max"])
    mu = _lines(normals, offsets, status, J["c"][k], J["e"][k], J["rws_box"], J["x_mu"], 2)
    del normals, offsets, status
    # nu only matters where the wrench is feasible at some grid time: skip the ATS elsewhere.
    need = mu[2] <= mu[3]
    C = len(k)
    nu = (np.full((C, 1), np.inf), np.zeros((C, 1)), np.full(C, np.inf), np.full(C, -np.inf))
    if need.any():
        T = ats(J["robot"], rho[need], pose[need])
        v = J["v"][k[need]]
        part = _lines(T.halfspaces.normals, T.halfspaces.offsets, T.status, np.zeros_like(v), v,
                      J["rts_box"], J["x_nu"], 1)
        L = part[0].shape[1]
        nu = (np.full((C, L), np.inf), np.zeros((C, L)), nu[2], nu[3])
        for dst, src in zip(nu, part):
            dst[need] = src
    return sl, mu, nu


def _aws_halfspaces(robot: Robot, rho: np.ndarray, pose: np.ndarray, j: int, accel_max: float):
    """AWS half-spaces (normals (C, L, 3), offsets (C, L), status (C,)) at configurations rho (C, p),
    pose (C, 3): quasi-static (a_b = 0) for accel_max = inf, else the worst case over active-base
    accelerations a_b in [-accel_max, accel_max] (m/s^2).

    The worst case is exact: the normals do not depend on a_b and the offsets are affine in it
    (``mcdpr_sim.analytic.aws.aws``), so min over the interval of each offset is
    min(o_l(+A), o_l(-A)), and the set of wrenches feasible for every a_b in the interval is
    AWS(+A) cap AWS(-A) (tensions for +A and -A combine convexly into tensions for any a_b between:
    the constraints are linear in (tau, a_b)). Its margin is min(mu(+A), mu(-A)) = min_a mu(a).
    Other cable counts: the exact facets by hyperplane shifting (``analytic.aws_any.worst_case_halfspaces``).
    """
    if robot.n_cables != 4:
        from mcdpr_sim.analytic.aws_any import worst_case_halfspaces
        return worst_case_halfspaces(robot, rho, pose, j, accel_max)
    if math.isinf(accel_max):
        A = aws(robot, rho, pose)
        return A.halfspaces.normals, A.halfspaces.offsets, A.status
    acc = np.zeros_like(rho)
    acc[:, j] = accel_max
    hi = aws(robot, rho, pose, base_accel=acc)
    lo = aws(robot, rho, pose, base_accel=-acc)
    n_hi, n_lo = hi.halfspaces.normals, lo.halfspaces.normals
    used = np.isfinite(hi.halfspaces.offsets) & np.isfinite(lo.halfspaces.offsets)
    if not np.array_equal(np.where(used[..., None], n_hi, 0.0), np.where(used[..., None], n_lo, 0.0)):
        raise RuntimeError("analytic.aws: half-space normals changed with base_accel; the worst case over "
                           "[-accel_max, accel_max] is then not min(o(+A), o(-A)) (planners.maps)")
    status = np.where(hi.status == Status.OK, lo.status, hi.status)
    return n_hi, np.minimum(hi.halfspaces.offsets, lo.halfspaces.offsets), status


def _compact(a: np.ndarray, b: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move kept lines (C, L) to the front; drop columns no cell keeps (padding a=+inf, b=0)."""
    n_keep = max(int(keep.sum(-1).max(initial=0)), 1)
    order = np.argsort(~keep, axis=-1, kind="stable")[:, :n_keep]
    kept = np.take_along_axis(keep, order, -1)
    return (np.where(kept, np.take_along_axis(a, order, -1), np.inf),
            np.where(kept, np.take_along_axis(b, order, -1), 0.0))


def _on_envelope(a: np.ndarray, b: np.ndarray, u0: np.ndarray, u1: np.ndarray) -> np.ndarray:
    """(C, L) bool: line l attains min_m (a_m - b_m x) somewhere on [u0, u1] (padding: False)."""
    used = np.isfinite(a)
    af = np.where(used, a, 0.0)
    da = af[:, :, None] - af[:, None, :]                 # f_l - f_m = da - db x <= 0 wanted
    db = b[:, :, None] - b[:, None, :]
    tol = PRUNE_RTOL * (np.abs(af[:, :, None]) + np.abs(af[:, None, :]) + 1.0)
    other = used[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (da - tol) / db
    lo = np.where(other & (db > 0), r, -np.inf).max(-1)
    hi = np.where(other & (db < 0), r, np.inf).min(-1)
    never = (other & (db == 0) & (da - tol > 0)).any(-1)
    return used & ~never & (np.maximum(lo, u0[:, None]) <= np.minimum(hi, u1[:, None]))


@dataclass(frozen=True)
class EfficiencyMaps:
    """mu and nu over (path point k, rho_2 grid) for every segment time of the task grid.

    Attributes
    ----------
    rho_grid : [N] m, active base positions (rho_min + i * rho_step).
    samples : PathSamples, the path points.
    mu, nu : MarginLines for the AWS (power 2) and the ATS (power 1).
    n_computed : [K] int, cells computed per point (cells above are beyond the
        reach of the base from its start within the time bounds; their margins are -inf).
    active : int, index of the active base; rho_fixed [p] m the other bases' positions.
    n_configurations : int, configurations at which the AWS/ATS were computed.
    step : m, the grid step (rho_grid[i] = rho_min + i * step).
    accel_max : m/s^2, the active base's acceleration bound A: mu is the worst case over base
        accelerations in [-A, A] and the DP bounds the acceleration (``planners.accel``);
        inf: the paper's quasi-static model (a_b = 0, window DP).
    """

    rho_grid: np.ndarray
    samples: PathSamples
    mu: MarginLines
    nu: MarginLines
    n_computed: np.ndarray
    active: int
    rho_fixed: np.ndarray
    n_configurations: int
    step: float = 0.0
    accel_max: float = math.inf

    @property
    def rho_step(self) -> float:
        """Grid step (m) the maps were built with."""
        if self.step:
            return self.step
        return float(self.rho_grid[1] - self.rho_grid[0]) if len(self.rho_grid) > 1 else 0.0

    def at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """mu [K, N] and nu [K, N] for segment times ``times`` (n_seg,) s; -inf where violated."""
        times = np.asarray(times, float)
        K = self.samples.n_points
        mu, nu = np.empty((K, len(self.rho_grid))), np.empty((K, len(self.rho_grid)))
        for s in range(self.samples.n_segments):
            k = self.samples.points_of(s)
            mu[k] = self.mu.evaluate(k, times[s : s + 1])[0]
            nu[k] = self.nu.evaluate(k, times[s : s + 1])[0]
        return mu, nu

    def stage_values(self, seg: int, T: np.ndarray) -> np.ndarray:
        """mu [m, n, N] on segment ``seg`` for times T (m,) s, -inf where mu < 0 or nu < 0."""
        k = self.samples.points_of(seg)
        mu = self.mu.evaluate(k, T)
        nu = self.nu.evaluate(k, T)
        return np.where(nu >= 0, mu, -np.inf)


def time_variable_ranges(task: Task) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x_min, x_max) of x = T^-2 (mu's lines) and of y = 1 / T (nu's) over the task's time grids (s)."""
    tgrid = np.concatenate([task.time_grid(s) for s in range(len(task.segments))])
    return ((float(tgrid.max()) ** -2, float(tgrid.min()) ** -2),
            (float(tgrid.max()) ** -1, float(tgrid.min()) ** -1))


def reach_bounds(robot: Robot, task: Task, samples: PathSamples) -> np.ndarray:
    """Upper bound [K] m of rho_2 reachable from rho_min at each point within the time bounds."""
    j = robot.active_base
    v = robot.bases[j].rho_dot_max
    t_before = np.concatenate([[0.0], np.cumsum([s.t_max + task.dwell for s in task.segments])[:-1]])
    t_max = np.array([s.t_max for s in task.segments])
    t_k = t_before[samples.segment] + t_max[samples.segment] * samples.tau
    return robot.bases[j].rho_min + v * t_k


def rho_grid_for(robot: Robot, rho_step: float) -> np.ndarray:
    """Grid [N] m of the active base: rho_min, rho_min + step, ... <= rho_max."""
    b = robot.bases[robot.active_base]
    n = int(np.floor((b.rho_max - b.rho_min) / rho_step + 1e-9)) + 1
    return b.rho_min + rho_step * np.arange(n)


#: Largest refinement tried to make the dwell window exact too (h = exact step / m).
DWELL_REFINE_MAX = 16


def exact_rho_step(robot: Robot, task: Task) -> float:
    """Default grid step (m) of the active base: every speed-bound window is a whole number of cells.

    With points uniform in normalised time (``sampling = "time"``) the base may move
    v dt = v T / (n_s - 1) between points of segment s (v = rho_dot_max, n_s points), and
    the segment times are T = j t_step (j = 1, 2, ...). The step

        h = v t_step / lcm(n_1 - 1, n_2 - 1, ...)

    makes v dt / h = j lcm / (n_s - 1) an integer for every segment and every time of the
    grid, so the window floor(v dt / h) loses nothing: the DP's speed bound is exactly
    the physical one, and any halving h / 2, h / 4, ... is exact as well (used to show
    grid independence, ``planners.convergence``). With a dwell > 0 at the junctions the
    step is divided by the smallest m <= DWELL_REFINE_MAX that makes v dwell / h whole
    too (else that one fixed window floors). With ``sampling = "path"`` the windows are
    not uniform in time and cannot all be exact; the same step is used.

    Default task: v = 0.2 m/s, t_step = 0.1 s, 50 points per segment:
    h = 0.2 * 0.1 / 49 = 0.408 mm.
    """
    v = robot.bases[robot.active_base].rho_dot_max
    h = v * task.t_step / math.lcm(*[s.n_points - 1 for s in task.segments])
    if task.dwell > 0:
        for m in range(1, DWELL_REFINE_MAX + 1):
            q = v * task.dwell / (h / m)
            if abs(q - round(q)) <= 1e-9 * max(1.0, q):
                return h / m
    return h


def resolve_rho_step(robot: Robot, task: Task, rho_step: float | None = None) -> float:
    """The grid step (m) the planner uses: ``rho_step`` if given, else the task's explicit
    ``rho_step``, else ``exact_rho_step(robot, task)``."""
    if rho_step is not None:
        return float(rho_step)
    if task.rho_step is not None:
        return float(task.rho_step)
    return exact_rho_step(robot, task)


# --------------------------------------------------------------------------- size of the work

#: Limits of one planning run, checked before anything is allocated (``check_work``). Measured on
#: this project's 2-core machine: an AWS + ATS configuration takes ~6 us on one core (the paper
#: case at its exact step, 4.5e5 configurations, in ~3 s), a time-set cell ~8 ns.
#: The paper case needs 4.5e5 configurations, ~0.27 GB of maps and 7e7 time-set cells; its finest
#: convergence grid twice that: the limits leave a factor 20 or more.
MAX_CONFIGURATIONS = 2e7          # ~2 minutes of AWS/ATS on one core
MAX_MAP_BYTES = 4 * 2**30         # the assembled lines plus the per-batch results
MAX_TIMESET_CELLS = 5e9           # (path point, time, rho_2 cell) updates: ~40 s
MAX_TIMESET_BYTES = 2 * 2**30
#: Cost of one (cell, speed level) state update of the acceleration-bounded time sets relative to a
#: window-DP cell update (measured on this machine: ~1.8 ns vs ~8 ns).
ACCEL_STATE_COST = 0.25
#: Lines kept per map cell after pruning, for the memory estimate (measured 5-7 for mu and 2-3 for
#: nu on the shipped robots; the estimate is an order of magnitude, not a bound).
EST_LINES_MU, EST_LINES_NU = 8, 4


class PlanSizeError(InputError):
    """A planning run would exceed the work or memory limits; the message gives the estimate and
    the knob to turn."""


@dataclass(frozen=True)
class WorkEstimate:
    """What ``build_maps`` (and, for two segments, ``time_sets``) would compute, before doing it.

    rho_step m; rho_cells, the grid size N; n_points K; configurations, AWS/ATS evaluations;
    map_bytes, memory of the maps; timeset_cells, DP updates of the time sets; timeset_bytes; exact,
    whether the step is the exact-window default (``exact_rho_step``).
    """

    rho_step: float
    rho_cells: float
    n_points: int
    configurations: float
    map_bytes: float
    timeset_cells: float
    timeset_bytes: float
    exact: bool


def estimate_work(robot: Robot, task: Task, rho_step: float | None = None, reachable: bool = True) -> WorkEstimate:
    """Estimate the size of ``build_maps(robot, task, rho_step=..., reachable=...)`` (floats: no huge
    integer or array is made) and of the time sets on its grid."""
    h = resolve_rho_step(robot, task, rho_step)
    b = robot.bases[robot.active_base]
    N = math.floor((b.rho_max - b.rho_min) / h + 1e-9) + 1.0
    K = task.n_points
    if reachable:
        samples = path_samples(task, robot.gravity)          # K points (bounded by the task limits)
        cells = np.floor((reach_bounds(robot, task, samples) - b.rho_min) / h + 1e-9) + 2.0
        C = float(np.minimum(cells, N).sum())
    else:
        C = float(K) * N
    per_cell = 8.0 * (2 * EST_LINES_MU + 2 * EST_LINES_NU + 4)        # a, b per line, x_lo, x_hi; mu and nu
    map_bytes = per_cell * (K * N + C) + 16.0 * C                    # assembled + batch results + kk, rr
    times = [task.segments[s].t_max / task.t_step for s in range(len(task.segments))]
    ts_cells = float(sum(seg.n_points * n * N for seg, n in zip(task.segments, times)))
    ts_bytes = float(sum(8.0 * n * (2 * N + seg.n_points) for seg, n in zip(task.segments, times))
                     + 9.0 * math.prod(times))
    if math.isfinite(b.accel_max):
        # The acceleration-bounded DP (planners.accel) updates (cell, speed level) states, 2 c_v + 1
        # levels per cell (c_v = floor(v dt / 2 h)), each ~ACCEL_STATE_COST of a window-DP cell update;
        # each of its threads holds two state arrays of levels x cells.
        ts_cells, j_max = 0.0, 1.0
        for i, seg in enumerate(task.segments):
            T = task.time_grid(i)
            lv = 2.0 * np.floor(b.rho_dot_max * T / max(seg.n_points - 1, 1) / (2.0 * h) + 1e-9) + 1.0
            ts_cells += float(seg.n_points * N * lv.sum()) * ACCEL_STATE_COST
            j_max = max(j_max, float(lv.max(initial=1.0)))
        ts_bytes += 2 * 2 * 8.0 * j_max * N
    exact = rho_step is None and task.rho_step is None
    return WorkEstimate(rho_step=h, rho_cells=N, n_points=K, configurations=C, map_bytes=map_bytes,
                        timeset_cells=ts_cells, timeset_bytes=ts_bytes, exact=exact)


def _step_text(est: WorkEstimate, task: Task) -> str:
    if est.exact:
        lcm = math.lcm(*[s.n_points - 1 for s in task.segments])
        return (f"planner.rho_step = \"exact\" (v t_step / lcm(points - 1) = {est.rho_step:.3g} m, lcm {lcm} of "
                f"segments.points - 1)")
    return f"planner.rho_step = {est.rho_step:.3g} m"


def check_work(robot: Robot, task: Task, rho_step: float | None = None, reachable: bool = True,
               time_sets: bool = True, what: str = "the efficiency maps") -> WorkEstimate:
    """``estimate_work``, or PlanSizeError stating the estimate and the knob when it exceeds the limits
    (MAX_CONFIGURATIONS, MAX_MAP_BYTES and, with ``time_sets``, MAX_TIMESET_CELLS, MAX_TIMESET_BYTES).
    ``what`` names the computation in the message."""
    est = estimate_work(robot, task, rho_step, reachable)
    b = robot.bases[robot.active_base]
    if est.rho_cells < 2:
        raise PlanSizeError(f"{_step_text(est, task)} leaves 1 grid cell over rho_2 in [{b.rho_min}, {b.rho_max}] m: "
                            f"the base {b.name!r} cannot move; use a step <= {(b.rho_max - b.rho_min) / 2:.3g} m")
    ratio = max(est.configurations / MAX_CONFIGURATIONS, est.map_bytes / MAX_MAP_BYTES)
    if ratio > 1:
        raise PlanSizeError(
            f"{_step_text(est, task)} gives {est.rho_cells:.3g} rho_2 cells x {est.n_points} path points: "
            f"{est.configurations:.3g} configurations and about {est.map_bytes / 2**30:.3g} GiB for {what} "
            f"(limits {MAX_CONFIGURATIONS:.0e} configurations, {MAX_MAP_BYTES / 2**30:.0f} GiB); use planner.rho_step "
            f">= {round_up_text(est.rho_step * ratio * 1.05)} m or fewer segments.points")
    ratio = max(est.timeset_cells / MAX_TIMESET_CELLS, est.timeset_bytes / MAX_TIMESET_BYTES)
    if time_sets and ratio > 1:
        raise PlanSizeError(
            f"time.t_step = {task.t_step:g} s with {_step_text(est, task)} gives time sets of "
            f"{est.timeset_cells:.3g} cell updates and about {est.timeset_bytes / 2**30:.3g} GiB (limits "
            f"{MAX_TIMESET_CELLS:.0e} updates, {MAX_TIMESET_BYTES / 2**30:.0f} GiB); use time.t_step >= "
            f"{round_up_text(task.t_step * ratio * 1.05)} s or a coarser planner.rho_step")
    return est


def build_maps(robot: Robot, task: Task, *, rho_step: float | None = None, reachable: bool = True,
               workers: int = 2, chunk: int = 8192, progress=None,
               accel_max: float | None = None, fused: bool | None = None,
               shared: bool | None = None) -> EfficiencyMaps:
    """Compute the efficiency-map lines for a task (see module docstring).

    Parameters
    ----------
    robot : Robot with exactly one active base.
    task : Task; its time grid bounds the times the maps are valid for.
    rho_step : m, grid step (default: the task's explicit ``rho_step``, else the exact-window
        step ``exact_rho_step``; see ``resolve_rho_step``).
    reachable : compute only cells the base can reach from rho_min within the
        time bounds (results are unchanged: the DP never visits the others).
    workers : processes (fork; 1 = in this process).
    chunk : configurations per batch (memory: ~chunk * 156 * 3 * 8 bytes per worker).
    progress : optional callable(n_done) called after each batch.
    accel_max : m/s^2, the active base's acceleration bound (default: the robot's
        ``Base.accel_max``; inf: quasi-static maps). Finite: the AWS is the worst case over base
        accelerations in [-accel_max, accel_max] (``_aws_halfspaces``; twice the AWS work).
    fused : compute the lines of each batch in one compiled pass (``planners._fused_kernels``;
        bit-identical) instead of the staged ``_aws_halfspaces`` + ``_lines``. Default (None): fused
        for 4 cables; True needs 4 cables. Both run in ``workers`` processes (numba threads were no
        faster on this 2-core machine, and a busy core stalls a static split of the blocks).
    shared : with ``fused``, the workers write each configuration's lines straight into the maps'
        [K, N, L] layout, in memory shared with this process (an anonymous mapping inherited by the
        forked workers; rows of SHARED_LINES_MU / SHARED_LINES_NU slots, compacted in place to the
        width L once it is known: ``_fused_kernels.compact_lines``), so nothing is pickled back or
        assembled here. Default (None): as ``fused``. Bit-identical to the batches' assembly (False);
        a cell keeping more lines than the slots falls back to it.

    Raises PlanSizeError (``check_work``) before allocating anything when the grid is too large.
    """
    if robot.active_base is None:
        raise ValueError(f"robot {robot.name!r} has no active base: there is no kinematic redundancy to plan")
    check_work(robot, task, rho_step, reachable, time_sets=False)      # before anything is allocated
    samples = path_samples(task, robot.gravity)
    h = resolve_rho_step(robot, task, rho_step)
    grid = rho_grid_for(robot, h)
    K, N = samples.n_points, len(grid)
    if reachable:
        n_comp = np.searchsorted(grid, reach_bounds(robot, task, samples) + 1e-9, side="right")
        n_comp = np.clip(n_comp + 1, 1, N)                     # one cell of slack for rounding
    else:
        n_comp = np.full(K, N)
    kk = np.repeat(np.arange(K), n_comp)
    rr = np.concatenate([np.arange(n) for n in n_comp])
    j = robot.active_base
    A = check_accel_max(robot, accel_max)
    rho_fixed = robot.default_rho()
    c, e = samples.wrench_affine()
    v = samples.twist_affine()
    x_mu, x_nu = time_variable_ranges(task)
    rws_box, rts_box = np.array(task.rws_box), np.array(task.rts_box)

    if fused is None:
        fused = robot.n_cables == 4
    elif fused and robot.n_cables != 4:
        raise ValueError(f"fused maps need 4 cables, robot {robot.name!r} has {robot.n_cables}: use fused=False")
    job = dict(robot=robot, kk=kk, rr=rr, grid=grid, rho_fixed=rho_fixed, j=j, pose=samples.pose, c=c, e=e,
               v=v, rws_box=rws_box, rts_box=rts_box, x_mu=x_mu, x_nu=x_nu, accel_max=A)
    if fused:
        job["fused"] = _fused_constants(robot, samples, rho_fixed, j, A)
    slices = [slice(i, min(i + chunk, len(kk))) for i in range(0, len(kk), chunk)]
    if shared is None:
        shared = fused
    elif shared and not fused:
        raise ValueError("shared=True needs the fused maps (fused=True, 4 cables)")
    global _JOB
    if shared:
        out = _shared_layout(K, N, workers > 1 and len(slices) > 1)
        job.update(out=out, N=N)
        _JOB = job
        try:
            results = _run_batches(_fused_shared, slices, workers, progress)
        finally:
            _JOB = None
        m_mu = max((r[1] for r in results), default=0)
        m_nu = max((r[2] for r in results), default=0)
        if m_mu <= SHARED_LINES_MU and m_nu <= SHARED_LINES_NU:
            mu = _compacted(out[:5], max(m_mu, 1), SHARED_LINES_MU, n_comp, K, N, 2, x_mu)
            nu = _compacted(out[5:], max(m_nu, 1), SHARED_LINES_NU, n_comp, K, N, 1, x_nu)
            return EfficiencyMaps(rho_grid=grid, samples=samples, mu=mu, nu=nu, n_computed=n_comp, active=j,
                                  rho_fixed=rho_fixed, n_configurations=len(kk), step=h, accel_max=A)
        del out, results                         # a cell keeps more lines than the layout holds: by batches
        job.pop("out"), job.pop("N")
    _JOB = job
    try:
        results = _run_batches(_fused if fused else _work, slices, workers, progress)
    finally:
        _JOB = None

    def assemble(idx: int, power: int, x_range) -> MarginLines:
        L = max(res[idx][0].shape[1] for res in results)
        # Every entry of a is written once (computed runs, their padding, the cells beyond n_comp):
        # no inf fill first (the largest array of the planner; b's zeros cost nothing until written).
        a = np.empty((K, N, L))
        b = np.zeros((K, N, L))
        lo = np.full((K, N), np.inf)
        hi = np.full((K, N), -np.inf)
        n_lines = np.zeros(K, np.int64)
        for sl, *parts in results:
            pa, pb, plo, phi = parts[idx - 1]
            w = pa.shape[1]
            # A batch is a few runs of one point k with consecutive cells r: copy slices, not scattered cells.
            k_sl = kk[sl]
            cuts = np.concatenate([[0], np.flatnonzero(np.diff(k_sl)) + 1, [len(k_sl)]])
            counts = np.isfinite(pa).sum(-1)
            for i0, i1 in zip(cuts[:-1], cuts[1:]):
                k, r0 = k_sl[i0], rr[sl.start + i0]
                r1 = r0 + (i1 - i0)
                a[k, r0:r1, :w] = pa[i0:i1]
                a[k, r0:r1, w:] = np.inf
                b[k, r0:r1, :w] = pb[i0:i1]
                lo[k, r0:r1] = plo[i0:i1]
                hi[k, r0:r1] = phi[i0:i1]
                n_lines[k] = max(n_lines[k], int(counts[i0:i1].max(initial=0)))
        for k in range(K):
            a[k, n_comp[k]:] = np.inf                # beyond the reach: not computed
        return MarginLines(a, b, lo, hi, power, x_range, n_lines)

    return EfficiencyMaps(rho_grid=grid, samples=samples, mu=assemble(1, 2, x_mu), nu=assemble(2, 1, x_nu),
                          n_computed=n_comp, active=j, rho_fixed=rho_fixed, n_configurations=len(kk), step=h,
                          accel_max=A)


def check_accel_max(robot: Robot, accel_max: float | None = None) -> float:
    """The acceleration bound (m/s^2) to plan with: ``accel_max`` or the active base's
    ``accel_max``; InputError unless it is > 0 (inf allowed: the paper's quasi-static model)."""
    b = robot.bases[robot.active_base]
    A = b.accel_max if accel_max is None else accel_max
    try:
        A = float(A)
    except (TypeError, ValueError):
        A = math.nan
    if not A > 0:
        raise InputError(f"{robot.source + ': ' if robot.source else ''}bases[{robot.active_base}].accel_max = "
                         f"{accel_max if accel_max is not None else b.accel_max!r}: the acceleration bound of base "
                         f"{b.name!r} must be > 0 m/s^2; give a positive bound, or leave it out (inf) for the "
                         "paper's quasi-static model")
    return A
