"""Dynamic programme over the active base position rho_2 (paper problem (43), inner level).

For fixed segment times the best redundancy scheme beta solves

    max  sum_k g_k(beta_k),   g_k(r) = (m_s / n_s) mu_k(r)  (f2, Eq. 35), -inf if mu_k < 0 or nu_k < 0
    s.t. beta_0 = rho_min                                   (undeployed start, Eq. 41)
         |beta_k - beta_{k-1}| <= rho_dot_max dt_k           (speed bound, Eq. 40)
         rho_min <= beta_k <= rho_max                        (Eq. 39)

on a uniform grid of step h. On the grid the speed bound is a window of
w_k = floor(rho_dot_max dt_k / h) cells, so every grid scheme respects the bound
exactly; refining the grid by halving h only adds schemes (the results converge
from below, monotonically: see ``planners.convergence``).

The value recursion V_k = g_k + windowmax(V_{k-1}, w_k) needs a sliding-window
maximum with a different window per row (one row per segment time): a sparse
table (max over 2^j cells) answers each window with two look-ups.

Segments couple only through rho_2 at the junction (pick point), so a forward
pass per t1 over segment 1 and a backward pass per t2 over segment 2 give f2 of
every (t1, t2) pair as max_r [V1_t1(r) + U2_t2(r)] (``planners.timesets``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .maps import EfficiencyMaps

#: Slack (in cells) when converting a speed-bound distance to whole cells: v dt / h
#: that is an integer up to rounding must count as that integer.
CELL_RTOL = 1e-9


def window_cells(distance: np.ndarray, h: float) -> np.ndarray:
    """Whole cells (int) within ``distance`` (m) on a grid of step h (m)."""
    return np.floor(np.asarray(distance, float) / h + CELL_RTOL).astype(int)


def window_max(V: np.ndarray, w: np.ndarray) -> np.ndarray:
    """out[r, i] = max V[r, i - w_r : i + w_r + 1] (clipped to the grid).

    V : [R, N] values (-inf allowed); w : [R] int >= 0 half-widths in cells.
    """
    V = np.asarray(V, float)
    R, N = V.shape
    w = np.broadcast_to(np.asarray(w, int), (R,))
    wmax = int(w.max(initial=0))
    if wmax == 0:
        return V.copy()
    wmax = min(wmax, N)
    w = np.minimum(w, wmax)
    P = np.full((R, N + 2 * wmax), -np.inf)
    P[:, wmax : wmax + N] = V
    jr = np.floor(np.log2(2 * w + 1)).astype(int)           # level per row
    out = np.empty_like(V)
    level, span = P, 1
    idx = np.arange(N)
    for j in range(int(jr.max()) + 1):
        rows = np.flatnonzero(jr == j)
        if rows.size:
            lo = idx[None, :] + (wmax - w[rows])[:, None]
            hi = idx[None, :] + (wmax + w[rows] - span + 1)[:, None]
            L = level[rows]
            out[rows] = np.maximum(np.take_along_axis(L, lo, 1), np.take_along_axis(L, hi, 1))
        if j < jr.max():
            level = np.maximum(level[:, :-span], level[:, span:])
            span *= 2
    return out


def forward_values(g: np.ndarray, w: np.ndarray, V0: np.ndarray | None = None) -> np.ndarray:
    """Value at the last point [R, N]: V_0 = g_0 (+ V0), V_k = g_k + windowmax(V_{k-1}, w_k).

    g : [R, n, N] stage values; w : [R, n] cells allowed into point k (w[:, 0] unused).
    V0 : [R, N] optional value entering point 0 (e.g. 0 at the start cell, -inf elsewhere).
    """
    V = g[:, 0] if V0 is None else g[:, 0] + V0
    for k in range(1, g.shape[1]):
        V = g[:, k] + window_max(V, w[:, k])
    return V


def backward_values(g: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Value at the first point [R, N] of a free-end pass: U_k = g_k + windowmax(U_{k+1}, w_{k+1})."""
    U = g[:, -1]
    for k in range(g.shape[1] - 2, -1, -1):
        U = g[:, k] + window_max(U, w[:, k + 1])
    return U


def optimal_path(g: np.ndarray, w: np.ndarray, start: int | None = 0) -> tuple[float, np.ndarray]:
    """Best grid path for one problem: (value, indices [K]); value -inf and indices -1 if none.

    g : [K, N] stage values (-inf = forbidden); w : [K] cells allowed into point k;
    start : the cell of point 0 (None = free start).
    """
    K, N = g.shape
    V = np.empty((K, N))
    V[0] = g[0] if start is None else np.where(np.arange(N) == start, g[0], -np.inf)
    for k in range(1, K):
        V[k] = g[k] + window_max(V[k - 1][None], w[k : k + 1])[0]
    best = float(V[-1].max())
    if not np.isfinite(best):
        return -np.inf, np.full(K, -1)
    path = np.empty(K, int)
    path[-1] = int(np.argmax(V[-1]))
    for k in range(K - 1, 0, -1):
        r = path[k]
        lo, hi = max(0, r - w[k]), min(N, r + w[k] + 1)
        seg = V[k - 1, lo:hi]
        cand = np.flatnonzero(seg == seg.max()) + lo
        path[k - 1] = cand[np.argmin(np.abs(cand - r))]       # ties: move the base least
    return best, path


@dataclass(frozen=True)
class Scheme:
    """Optimal redundancy scheme for given segment times, or why there is none.

    Attributes
    ----------
    times : (n_seg,) s.
    feasible : bool.
    f2 : float, Eq. 35 (-inf if infeasible).
    index : [K] int grid indices (-1 if infeasible); beta : [K] m rho_2 per point (nan if infeasible).
    mu, nu : [K] margins along beta from the maps (nan if infeasible).
    reason : str, '' when feasible, else which point fails and why.
    beta_dot, beta_ddot : [K] m/s, m/s^2, or None: with an acceleration bound (``planners.accel``)
        the knot speeds and the constant acceleration on the interval into each point (the
        scheme is C1, piecewise quadratic); None for the window DP (piecewise linear).
    accel_max : m/s^2, the bound the scheme was planned for (inf: none, the paper's model).
    """

    times: tuple[float, ...]
    feasible: bool
    f2: float
    index: np.ndarray
    beta: np.ndarray
    mu: np.ndarray
    nu: np.ndarray
    reason: str = field(default="")
    beta_dot: np.ndarray | None = None
    beta_ddot: np.ndarray | None = None
    accel_max: float = math.inf


def stage_weights(maps: EfficiencyMaps) -> np.ndarray:
    """(m_s / n_s) [K] kg per point (Eq. 35)."""
    s = maps.samples
    n = np.bincount(s.segment)
    return s.mass / n[s.segment]


def step_cells(maps: EfficiencyMaps, times, rho_dot_max: float, dwell: float) -> np.ndarray:
    """Cells [K] the base may move into each point: floor(rho_dot_max dt_k / h).

    On the default exact-window step (``planners.maps.exact_rho_step``) the floor is exact:
    rho_dot_max dt_k / h is a whole number for every segment time of the task grid."""
    s = maps.samples
    T = np.asarray(times, float)[s.segment]
    dt = s.dtau * T
    dt[s.first[1:]] = dwell
    w = window_cells(rho_dot_max * dt, maps.rho_step)
    w[0] = 0
    return w


def diagnose(maps: EfficiencyMaps, mu: np.ndarray, nu: np.ndarray, w: np.ndarray) -> str:
    """Why no scheme exists: the first point that no speed-bounded scheme reaches, and why."""
    K, N = mu.shape
    ok = (mu >= 0) & (nu >= 0)
    reach = np.zeros(N, bool)
    reach[0] = True
    grid = maps.rho_grid
    for k in range(K):
        if k > 0:
            reach = window_max(np.where(reach, 0.0, -np.inf)[None], w[k : k + 1])[0] > -np.inf
        alive = reach & ok[k]
        if not alive.any():
            x, y = maps.samples.pose[k, :2]
            if not ok[k].any():
                which = ("mu < 0 (wrench)" if not (mu[k] >= 0).any() else "") + \
                        (" and " if not (mu[k] >= 0).any() and not (nu[k] >= 0).any() else "") + \
                        ("nu < 0 (twist)" if not (nu[k] >= 0).any() else "")
                if not which:
                    which = "mu >= 0 and nu >= 0 never hold at the same rho_2"
                return (f"path point k={k} (x={x:.3f} m, y={y:.3f} m): no rho_2 in [{grid[0]:.3f}, {grid[-1]:.3f}] m "
                        f"is feasible: {which}")
            fr = grid[ok[k]]
            rr = grid[reach]
            return (f"path point k={k} (x={x:.3f} m, y={y:.3f} m): feasible only for rho_2 in "
                    f"[{fr.min():.3f}, {fr.max():.3f}] m, but the base (from rho_min, speed-bounded, through "
                    f"feasible points) can only be in [{rr.min():.3f}, {rr.max():.3f}] m there")
        reach = alive
    return ""


def solve(maps: EfficiencyMaps, times, rho_dot_max: float, dwell: float = 0.0, *, compiled: bool = True) -> Scheme:
    """Optimal scheme beta for segment times ``times`` (n_seg,) s (see module docstring).

    compiled : the stage values, the DP and the path back in one compiled pass
        (``planners._kernels.window_scheme``, bit-identical: no [K, N] margin arrays); the margins
        are evaluated on the whole grid (``EfficiencyMaps.at``) only to say why no scheme exists.
        False: ``EfficiencyMaps.at`` + ``optimal_path`` (numpy, the definition).

    Maps built for a finite acceleration bound (``EfficiencyMaps.accel_max``) are solved by the
    (rho, rho_dot) DP of ``planners.accel`` instead."""
    if math.isfinite(maps.accel_max):
        from .accel import solve_accel  # accel builds on this module: imported on use
        return solve_accel(maps, times, rho_dot_max, maps.accel_max, dwell)
    times = tuple(float(t) for t in times)
    weight = stage_weights(maps)
    if compiled and np.all(weight > 0):          # window_scheme skips cells on g being finite or -inf
        from . import _kernels as _k

        s = maps.samples
        T = np.asarray(times, float)
        # x per segment as MarginLines.evaluate takes it (with its range check), then per point.
        x_mu = np.concatenate([maps.mu._x_checked(T[i : i + 1]) for i in range(s.n_segments)])[s.segment]
        x_nu = np.concatenate([maps.nu._x_checked(T[i : i + 1]) for i in range(s.n_segments)])[s.segment]
        w = step_cells(maps, times, rho_dot_max, dwell)
        mu_l, nu_l = maps.mu, maps.nu
        f2, idx, mu_p, nu_p = _k.window_scheme(
            mu_l.a, mu_l.b, mu_l.x_lo, mu_l.x_hi, mu_l.n_lines.astype(np.int64), nu_l.a, nu_l.b, nu_l.x_lo, nu_l.x_hi,
            nu_l.n_lines.astype(np.int64), maps.n_computed.astype(np.int64), np.ascontiguousarray(x_mu),
            np.ascontiguousarray(x_nu), np.ascontiguousarray(weight, float), np.ascontiguousarray(w, np.int64), 0)
        if np.isfinite(f2):
            return Scheme(times, True, float(f2), idx.astype(int), maps.rho_grid[idx], mu_p, nu_p)
        mu, nu = maps.at(times)
        nan = np.full(len(idx), np.nan)
        return Scheme(times, False, -np.inf, np.full(len(idx), -1), nan, nan, nan.copy(), diagnose(maps, mu, nu, w))
    mu, nu = maps.at(times)
    g = np.where(nu >= 0, weight[:, None] * mu, -np.inf)
    w = step_cells(maps, times, rho_dot_max, dwell)
    f2, idx = optimal_path(g, w, start=0)
    K = len(idx)
    if not np.isfinite(f2):
        nan = np.full(K, np.nan)
        return Scheme(times, False, -np.inf, idx, nan, nan, nan.copy(), diagnose(maps, mu, nu, w))
    ks = np.arange(K)
    return Scheme(times, True, f2, idx, maps.rho_grid[idx], mu[ks, idx], nu[ks, idx])
