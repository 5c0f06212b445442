"""Acceleration-bounded redundancy scheme: a DP over (rho_2, rho_2_dot) per path point.

With ``accel_max`` A finite on the active base, the scheme beta(t) must be C1 with
|beta_ddot| <= A and |beta_dot| <= v = rho_dot_max, at rest at the start, at each junction
(the pick point, through its dwell) and at the end. The trajectory class is piecewise
quadratic: constant acceleration a_k on each path interval [t_{k-1}, t_k] of length dt,

    beta_dot_k = beta_dot_{k-1} + a_k dt,   beta_k = beta_{k-1} + (beta_dot_{k-1} + beta_dot_k) dt / 2,

which is C1 by construction, its speed is linear on each interval (so |beta_dot| <= v on
the knots bounds it everywhere) and its acceleration is a_k. On the rho_2 grid of step h
the knot speeds are quantised to levels j of 2 h / dt (per segment: the points are uniform
in time, so dt is one value per segment time):

    beta_dot = j 2 h / dt,   cell step  i_k - i_{k-1} = j_{k-1} + j_k,   a_k = (j_k - j_{k-1}) 2 h / dt^2,
    |j| <= c_v = floor(v dt / (2 h)),   |j_k - j_{k-1}| <= c_a = floor(A dt^2 / (2 h)).

Every grid scheme therefore meets the bounds exactly (integer arithmetic; the export
re-checks them on the plan, ``planners.export.check_base_motion``). The DP value over
states (cell i, level j) is V_k(i', j') = g_k(i') + max over |j - j'| <= c_a of
V_{k-1}(i' - j - j', j); the predecessors of (i', j') lie on the diagonal i + j = i' - j'
of the previous point, so storing V by diagonal makes each step a sliding-window max
along contiguous rows (``planners._kernels.accel_segment_pass``): O(cells x levels) per
point, levels ~ v dt / h.

Why this scheme and not a smoothing of the speed-bounded (window) DP: a smoothed window
path moves the base between the grid cells the DP evaluated, so its margins are no longer
the ones it optimised (they must be recomputed, and can be negative), and the smoothing
is optimal for nothing. The (rho, rho_dot) DP optimises over its class and every scheme
it returns is exactly feasible on the grid it was computed on.

Rest at each junction keeps the paper's decomposition: the segments couple only through
rho_2 at the pick point, so a forward pass per t1 and a backward pass per t2 (the
reversed time pass: same recursion with the speed's sign flipped) still give f2 of
every (t1, t2) pair (``planners.timesets``). The platform itself rests there (quintic
rest-to-rest law); with a dwell the base rests through it (no window).

Margins: the maps of a robot with finite A (``planners.maps.build_maps``) are the worst
case over base accelerations a_b in [-A, A] at every point: the AWS half-spaces'
normals do not depend on a_b and their offsets are affine in it, so the worst case of
each is min(o_l(+A), o_l(-A)) and the margin is min_a mu(a) over the whole interval
(mu is a min of affine functions of a_b). A scheme's one-sided accelerations at a point
lie in [-A, A], so its margins are at least the ones the DP uses.

Quantisation: the DP's speed and acceleration bounds are c_v 2 h / dt <= v and
c_a 2 h / dt^2 <= A. On a short segment (small dt) c_a can be 0 (A dt^2 < 2 h): the base
then rests throughout that segment. Halving h doubles both counts: results converge
from below as h -> 0, as the window DP's do. With A = inf the planner uses the window DP
(``planners.dp``) unchanged (the paper's quasi-static model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _kernels as _k
from .dp import CELL_RTOL, Scheme, stage_weights
from .maps import EfficiencyMaps, PlanSizeError

#: Largest back-pointer buffer (entries) one scheme may use: (cells reachable x speed levels) per
#: point; the paper case at t1 = t2 = 10 s needs ~5e7 (50 MB at one byte each).
MAX_BACK_ENTRIES = 5e8


def speed_levels(v: float, dt, h: float) -> np.ndarray:
    """c_v = floor(v dt / (2 h)) (int): the largest speed level |j| for a step dt (s), v in m/s, h in m.

    A product that is a whole number up to rounding counts as that number (``dp.CELL_RTOL``): the
    level speed c_v 2 h / dt then exceeds v by at most a relative 2e-9 (the export's tolerance)."""
    return np.floor(v * np.asarray(dt, float) / (2.0 * h) + CELL_RTOL).astype(np.int64)


def accel_levels(A: float, dt, h: float, cv) -> np.ndarray:
    """c_a = floor(A dt^2 / (2 h)) (int), capped at 2 c_v (any change of level is allowed then).

    No rounding slack here: c_a 2 h / dt^2 <= A up to one rounding of the product."""
    dt = np.asarray(dt, float)
    cv = np.asarray(cv, np.int64)
    if math.isinf(A):
        return 2 * cv
    x = np.floor(A * dt * dt / (2.0 * h))
    return np.minimum(x, 2 * cv).astype(np.int64)


def segment_step(maps: EfficiencyMaps, seg: int) -> float:
    """dtau (normalised time between points) of segment ``seg``; ValueError unless uniform.

    The level quantum 2 h / dt must be one value per segment time: points uniform in time
    (``sampling = "time"``)."""
    k = maps.samples.points_of(seg)[1:]
    d = maps.samples.dtau[k]
    if len(d) and not np.allclose(d, d[0], rtol=1e-12, atol=0.0):
        raise ValueError("an acceleration bound needs path points uniform in time (time.sampling = \"time\"): "
                         "the speed levels are quantised per segment time")
    return float(d[0]) if len(d) else 0.0


def _levels(maps: EfficiencyMaps, seg: int, T, v: float, A: float):
    dt = segment_step(maps, seg) * np.asarray(T, float)
    cv = speed_levels(v, dt, maps.rho_step)
    return dt, cv, accel_levels(A, dt, maps.rho_step, cv)


def segment_values_accel(maps: EfficiencyMaps, seg: int, T: np.ndarray, v: float, A: float, *, forward: bool,
                         start: bool = False, need: tuple[int, int] | None = None) -> np.ndarray:
    """[len(T), N] value at the segment's last (forward) or first (backward) point, at rest there,
    for each segment time T (s): the acceleration-bounded analogue of ``timesets.segment_values``.

    The pass starts at rest (at rho_min only with ``start``); the backward pass is the forward
    recursion over the reversed points (time reversal flips the speed's sign; the bounds are
    symmetric). need = (lo, hi): only cells lo..hi of the result are wanted (exact there; states
    that cannot end in them are dropped, other cells may read -inf); default all. Computed by
    ``planners._kernels.accel_segment_pass`` (bit-identical to ``segment_values_accel_reference``)."""
    from .timesets import _check_range
    k_all = maps.samples.points_of(seg)
    T = np.asarray(T, float)
    order = k_all if forward else k_all[::-1]
    _, cv, ca = _levels(maps, seg, T, v, A)
    mu, nu = maps.mu, maps.nu
    return _k.accel_segment_pass(mu.a, mu.b, mu.x_lo, mu.x_hi, mu.n_lines.astype(np.int64),
                                 nu.a, nu.b, nu.x_lo, nu.x_hi, nu.n_lines.astype(np.int64),
                                 maps.n_computed.astype(np.int64), stage_weights(maps).astype(float),
                                 np.ascontiguousarray(order, np.int64), _check_range(mu, T), _check_range(nu, T),
                                 cv, ca, bool(forward and start),
                                 *((0, len(maps.rho_grid) - 1) if need is None else (int(need[0]), int(need[1]))))


def segment_values_accel_reference(maps: EfficiencyMaps, seg: int, T: np.ndarray, v: float, A: float, *,
                                   forward: bool, start: bool = False) -> np.ndarray:
    """``segment_values_accel`` by direct enumeration of every (state, predecessor) pair (the
    definition; small problems only)."""
    k_all = maps.samples.points_of(seg)
    order = k_all if forward else k_all[::-1]
    weight = stage_weights(maps)
    T = np.asarray(T, float)
    _, cvs, cas = _levels(maps, seg, T, v, A)
    N, n = len(maps.rho_grid), len(order)
    out = np.full((len(T), N), -np.inf)
    for r, (t, cv, ca) in enumerate(zip(T, cvs, cas)):
        def stage(k, t=t):
            mu = maps.mu.evaluate(np.array([k]), np.array([t]), maps.n_computed[k])[0, 0]
            nu = maps.nu.evaluate(np.array([k]), np.array([t]), maps.n_computed[k])[0, 0]
            return np.where(nu >= 0, weight[k] * mu, -np.inf)

        g = stage(order[0])
        V = np.full((N, 2 * cv + 1), -np.inf)               # V[i, j + cv]
        V[: 1 if start else N, cv] = g[: 1 if start else N]
        jm_prev = 0
        for p in range(1, n):
            g = stage(order[p])
            jm = min(cv, ca * p, ca * (n - 1 - p))
            Vn = np.full_like(V, -np.inf)
            for i2 in range(N):
                if g[i2] == -np.inf:
                    continue
                for j2 in range(-jm, jm + 1):
                    best = -np.inf
                    for j1 in range(max(-jm_prev, j2 - ca), min(jm_prev, j2 + ca) + 1):
                        i1 = i2 - j1 - j2
                        if 0 <= i1 < N:
                            best = max(best, V[i1, j1 + cv])
                    if best > -np.inf:
                        Vn[i2, j2 + cv] = g[i2] + best
            V, jm_prev = Vn, jm
        out[r] = V[:, cv]
    return out


@dataclass(frozen=True)
class PathLevels:
    """The level structure of one full path (all K points) for given segment times.

    dt [K] s (interval into point k; 0 at k = 0), quantum [K] m/s (speed of one level at k:
    2 h / dt of its segment), jm [K] largest |level| (0 at rest: start, junctions, end),
    ca [K] largest level change into k, rest_in [K] bool (the interval into k is a junction
    or dwell: same cell, at rest), JM = max jm.
    """

    dt: np.ndarray
    quantum: np.ndarray
    jm: np.ndarray
    ca: np.ndarray
    rest_in: np.ndarray
    JM: int


def path_levels(maps: EfficiencyMaps, times, v: float, A: float, dwell: float = 0.0) -> PathLevels:
    """``PathLevels`` of the task's points for segment times ``times`` (n_seg,) s."""
    s = maps.samples
    K = s.n_points
    dt, quantum = np.zeros(K), np.zeros(K)
    jm, ca = np.zeros(K, np.int64), np.zeros(K, np.int64)
    rest_in = np.zeros(K, bool)
    rest_in[s.first[1:]] = True
    for seg in range(s.n_segments):
        k = s.points_of(seg)
        d, cv, c = _levels(maps, seg, [times[seg]], v, A)
        d, cv, c = float(d[0]), int(cv[0]), int(c[0])
        p = np.arange(len(k))
        jm[k] = np.minimum(cv, np.minimum(c * p, c * (len(k) - 1 - p)))
        ca[k] = c
        dt[k[1:]] = d
        quantum[k] = 2.0 * maps.rho_step / d if d > 0 else 0.0
    dt[s.first[1:]] = dwell
    return PathLevels(dt=dt, quantum=quantum, jm=jm, ca=ca, rest_in=rest_in, JM=int(jm.max(initial=0)))


def optimal_path_accel(g: np.ndarray, lv: PathLevels, start: int = 0, details: bool = False):
    """Best grid scheme for stage values g [K, N] (-inf: forbidden) under the levels ``lv``.

    Returns (value, cells [K] int, levels [K] int); value -inf and cells -1 if none. With
    ``details`` also (dead, lo [K], hi [K]): the first point with no live state (-1: none) and
    the cells of live states per point. Raises PlanSizeError (an InputError) if the back-pointers
    would exceed MAX_BACK_ENTRIES.
    """
    K, N = g.shape
    J = 2 * lv.JM + 1
    imax = np.empty(K, np.int64)
    imax[0] = N - 1 if start < 0 else start
    for p in range(1, K):
        step = 0 if lv.rest_in[p] else lv.jm[p - 1] + lv.jm[p]
        imax[p] = min(N - 1, imax[p - 1] + step)
    size = (imax + 2 * lv.JM + 1) * J
    if size.sum() > MAX_BACK_ENTRIES:
        raise PlanSizeError(f"the acceleration-bounded scheme needs {size.sum():.3g} back-pointers (limit "
                         f"{MAX_BACK_ENTRIES:.0e}); use a coarser planner.rho_step or shorter segment times")
    boff = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
    dtype = np.uint8 if J <= 255 else (np.int16 if J <= 32767 else np.int64)
    back = np.zeros(int(size.sum()), dtype)
    bslo = np.full(K, -lv.JM, np.int64)
    val, cells, levels, dead, lo, hi = _k.accel_path(np.ascontiguousarray(g, float), lv.jm, lv.ca, lv.rest_in,
                                                     int(start), lv.JM, back, boff, bslo)
    if details:
        return float(val), cells, levels, int(dead), lo, hi
    return float(val), cells, levels


def motion(maps: EfficiencyMaps, cells: np.ndarray, levels: np.ndarray, lv: PathLevels):
    """(beta [K] m, beta_dot [K] m/s, beta_ddot [K] m/s^2) of a grid scheme: positions, knot speeds
    and the constant acceleration on the interval into each point (0 at k = 0 and at rests)."""
    beta = maps.rho_grid[cells]
    beta_dot = levels * lv.quantum
    beta_ddot = np.zeros(len(cells))
    move = (~lv.rest_in) & (lv.dt > 0)
    move[0] = False
    k = np.flatnonzero(move)
    beta_ddot[k] = (levels[k] - levels[k - 1]) * lv.quantum[k] / lv.dt[k]
    return beta, beta_dot, beta_ddot


def solve_accel(maps: EfficiencyMaps, times, v: float, A: float, dwell: float = 0.0) -> Scheme:
    """Optimal acceleration-bounded scheme for segment times ``times`` (n_seg,) s (module docstring)."""
    times = tuple(float(t) for t in times)
    mu, nu = maps.at(times)
    g = np.where(nu >= 0, stage_weights(maps)[:, None] * mu, -np.inf)
    lv = path_levels(maps, times, v, A, dwell)
    f2, cells, levels = optimal_path_accel(g, lv, start=0)
    K = len(cells)
    if not np.isfinite(f2):
        nan = np.full(K, np.nan)
        return Scheme(times, False, -np.inf, cells, nan, nan, nan.copy(), diagnose_accel(maps, g, lv, v, A),
                      accel_max=A)
    ks = np.arange(K)
    beta, beta_dot, beta_ddot = motion(maps, cells, levels, lv)
    return Scheme(times, True, f2, cells, beta, mu[ks, cells], nu[ks, cells], beta_dot=beta_dot,
                  beta_ddot=beta_ddot, accel_max=A)


def diagnose_accel(maps: EfficiencyMaps, g: np.ndarray, lv: PathLevels, v: float, A: float) -> str:
    """Why no acceleration-bounded scheme exists: the first path point that no bounded scheme
    (from rho_min at rest, through feasible points, able to stop at the junctions and the end)
    reaches, the cells feasible there and the cells the base can be in."""
    K = g.shape[0]
    ok = np.where(np.isfinite(g), 0.0, -np.inf)
    _, _, _, dead, _, _ = optimal_path_accel(ok, lv, start=0, details=True)
    if dead < 0:
        return ""
    k = dead
    free = ok.copy()
    free[k:] = 0.0                                     # every cell allowed from k on: where can the base be?
    _, _, _, _, lo, hi = optimal_path_accel(free, lv, start=0, details=True)
    grid = maps.rho_grid
    x, y = maps.samples.pose[k, :2]
    feas = grid[np.isfinite(g[k])]
    span = f"feasible only for rho_2 in [{feas.min():.3f}, {feas.max():.3f}] m" if feas.size else "no rho_2 is feasible"
    if lo[k] <= hi[k]:
        reach = f"can only be in [{grid[lo[k]]:.3f}, {grid[hi[k]]:.3f}] m there"
    else:
        reach = "cannot be anywhere there"
    seg = int(maps.samples.segment[k])
    d = lv.dt[k] if lv.dt[k] > 0 else lv.dt[min(k + 1, K - 1)]
    q = 2.0 * maps.rho_step / d ** 2 if d > 0 else float("nan")
    return (f"path point k={k} (x={x:.3f} m, y={y:.3f} m): {span}, but the base (from rho_min at rest, "
            f"|rho_dot| <= {v:g} m/s, |rho_ddot| <= a_max = {A:g} m/s^2, at rest at the pick point and the end, "
            f"through feasible points) {reach}; on this grid segment {seg + 1} changes speed in steps of "
            f"{q:.3g} m/s^2, {int(lv.ca[k])} allowed per point")
