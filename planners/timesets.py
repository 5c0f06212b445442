"""Feasible and unfeasible time sets over (t1, t2) and the transition curve (paper Fig. 4).

For a two-segment task: one forward pass over segment 1 for every t1 of the grid
(all t1 at once, one row each) gives V1[t1, r], the best weighted margin sum up to
the pick point ending at rho_2 = r; one backward pass over segment 2 for every t2
gives U2[t2, r], the best sum from the pick point starting at r. With the dwell
window at the pick point, f2(t1, t2) = max_r V1[t1, r] + windowmax(U2[t2], w_dwell)[r].

Monotonicity (what physics guarantees, tested in tests/planners/test_planner_timesets.py):
the required twist is v_k / T, and nu is concave in 1/T with nu(0) >= 0 wherever the
ATS holds the origin, so twist feasibility at T implies it at every T' > T; the
required wrench is c_k + e_k / T^2 and mu is concave in 1/T^2, so wrench feasibility
at T implies it at T' > T wherever the static wrench is feasible (mu at rest >= 0);
the base may move farther in a longer segment (the window only widens). Hence, when
every cell a scheme uses is also feasible at rest, the feasible time set is an
up-set: (t1, t2) feasible => (t1', t2') feasible for t1' >= t1, t2' >= t2, and the
transition curve t2_min(t1) does not increase. Cells feasible only in fast motion
exist (an acceleration can help the cables; on the paper case only for T < ~0.6 s,
out of the base's reach), so the up-set is a checked observation there, not a law.
f2 itself need not be monotone, so it is not asserted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from . import _kernels as _k
from .dp import stage_weights, window_cells, window_max
from .maps import EfficiencyMaps
from .task import Task

#: Row groups of the live passes (``_kernels.segment_pass_live``), handed to the threads one at a
#: time: on a shared machine a thread whose core is busy takes fewer groups instead of holding up
#: the pass (measured on the large problem under load ~3.5 on 2 cores: 3.8-4.0 s vs 5.5-5.8 s with
#: one static group per thread). Rows of pair_max_live per hand-out likewise. Results do not depend
#: on either: every row is computed alone.
LIVE_GROUPS = 16
PAIR_ROWS = 8


@dataclass(frozen=True)
class TimeSets:
    """f2 over the (t1, t2) grid.

    t1 [n1] s, t2 [n2] s; f2 [n1, n2] (-inf where no scheme exists);
    feasible [n1, n2] bool; transition [n1] s: the smallest feasible t2 for each t1 (nan if none);
    t_step s: the grid step, every time is k * t_step with k integer (``k1``, ``k2``).
    """

    t1: np.ndarray
    t2: np.ndarray
    f2: np.ndarray
    feasible: np.ndarray
    transition: np.ndarray
    t_step: float

    # Times compare on these integers, not as floats: k * t_step carries rounding noise
    # (0.1 * 53 + 0.1 * 9 != 0.1 * 52 + 0.1 * 10), integers do not.
    @property
    def k1(self) -> np.ndarray:
        """[n1] int: t1 = k1 * t_step."""
        return grid_index(self.t1, self.t_step)

    @property
    def k2(self) -> np.ndarray:
        """[n2] int: t2 = k2 * t_step."""
        return grid_index(self.t2, self.t_step)

    @property
    def any_feasible(self) -> bool:
        return bool(self.feasible.any())

    @property
    def t1_min(self) -> float:
        """Smallest t1 (s) with a feasible t2 (nan if none): one end of the transition curve."""
        rows = np.flatnonzero(self.feasible.any(1))
        return float(self.t1[rows[0]]) if rows.size else float("nan")

    @property
    def t2_min(self) -> float:
        """Smallest t2 (s) with a feasible t1 (nan if none): the other end."""
        cols = np.flatnonzero(self.feasible.any(0))
        return float(self.t2[cols[0]]) if cols.size else float("nan")


def grid_index(t: np.ndarray, t_step: float) -> np.ndarray:
    """Integers k (int64) with t = k * t_step; ValueError for a time off the grid (beyond 1e-9 steps)."""
    t = np.asarray(t, float)
    k = np.rint(t / t_step).astype(np.int64)
    off = np.abs(t / t_step - k) > 1e-9
    if off.any():
        raise ValueError(f"times {t[off][:5].tolist()} s are not multiples of the grid step t_step = {t_step} s")
    return k


def segment_values_reference(maps: EfficiencyMaps, seg: int, T: np.ndarray, v: float, *, forward: bool,
                             start: bool = False) -> np.ndarray:
    """[len(T), N] value at the segment's last (forward) or first (backward) point for each time.

    Forward with ``start``: the pass begins at rho_min only (Eq. 41); otherwise anywhere.
    Stage values are evaluated one point at a time (memory: len(T) * N per point).
    This numpy version defines the result; ``segment_values`` computes it compiled.
    """
    k_all = maps.samples.points_of(seg)
    weight = stage_weights(maps)
    dtau = maps.samples.dtau
    T = np.asarray(T, float)

    def stage(k: int) -> np.ndarray:
        n = maps.n_computed[k]                       # cells beyond are -inf (out of reach)
        mu = maps.mu.evaluate(np.array([k]), T, n)[:, 0]
        nu = maps.nu.evaluate(np.array([k]), T, n)[:, 0]
        return np.where(nu >= 0, weight[k] * mu, -np.inf)

    order = k_all if forward else k_all[::-1]
    V = stage(order[0])
    if forward and start:
        V[:, 1:] = -np.inf                           # undeployed start: rho_2 = rho_min (Eq. 41)
    for prev, k in zip(order[:-1], order[1:]):
        step = k if forward else prev                # the window belongs to the later point
        V = stage(k) + window_max(V, window_cells(v * T * dtau[step], maps.rho_step))
    return V


def _check_range(lines, T: np.ndarray) -> np.ndarray:
    """x = T^-power, with ``MarginLines.evaluate``'s range check."""
    x = lines.x_of(T)
    lo, hi = lines.x_range
    if np.any(x < lo * (1 - 1e-12)) or np.any(x > hi * (1 + 1e-12)):
        lines.evaluate(np.array([0]), T, 1)            # raises the documented ValueError
    return np.ascontiguousarray(x)


def segment_values(maps: EfficiencyMaps, seg: int, T: np.ndarray, v: float, *, forward: bool,
                   start: bool = False, live: bool = True, need: tuple[int, int] | None = None) -> np.ndarray:
    """``segment_values_reference`` computed by the compiled ``planners._kernels.segment_pass_live``
    (bit-identical: same operations; each row's work is limited to the cells its windows reach
    from its finite values, rows in parallel, LIVE_GROUPS groups handed out dynamically); ``live=False``: the full pass over every cell
    (``segment_pass``, the earlier kernel, kept as the benchmark's baseline).

    need : (lo, hi) cells; with ``live``, only values at the last point's cells lo..hi are
    wanted: the others are -inf or exact (states that cannot reach lo..hi are dropped)."""
    k_all = maps.samples.points_of(seg)
    T = np.asarray(T, float)
    order = k_all if forward else k_all[::-1]
    dtau = maps.samples.dtau
    w = np.zeros((len(order), len(T)), np.int64)
    for i in range(1, len(order)):
        step = order[i] if forward else order[i - 1]   # the window belongs to the later point
        w[i] = window_cells(v * T * dtau[step], maps.rho_step)
    mu, nu = maps.mu, maps.nu
    args = (mu.a, mu.b, mu.x_lo, mu.x_hi, mu.n_lines.astype(np.int64), nu.a, nu.b, nu.x_lo, nu.x_hi,
            nu.n_lines.astype(np.int64), maps.n_computed.astype(np.int64), stage_weights(maps).astype(float),
            np.ascontiguousarray(order, np.int64), _check_range(mu, T), _check_range(nu, T), w,
            bool(forward and start))
    if not live:
        return _k.segment_pass(*args)
    lo, hi = (0, maps.mu.a.shape[1] - 1) if need is None else need
    with numba.parallel_chunksize(1):            # groups handed out one at a time (a busy core takes fewer)
        return _k.segment_pass_live(*args, int(lo), int(hi),
                                    max(numba.get_num_threads(), LIVE_GROUPS))


def time_sets(maps: EfficiencyMaps, task: Task, rho_dot_max: float, t1: np.ndarray | None = None,
              t2: np.ndarray | None = None, *, live: bool = True) -> TimeSets:
    """f2 of the best scheme for every (t1, t2) of the task's grid (two-segment tasks).

    live : the passes and the pair maximum over the live (finite) cell ranges of each row
        (``segment_values``, ``_kernels.pair_max_live``); False: the full passes (the earlier
        kernels, the benchmark's baseline). Bit-identical either way."""
    if maps.samples.n_segments != 2:
        raise ValueError(f"time sets need a two-segment task (t1, t2); task {task.name!r} has "
                         f"{maps.samples.n_segments} segments: solve it per time tuple with planners.dp.solve")
    t1 = task.time_grid(0) if t1 is None else np.asarray(t1, float)
    t2 = task.time_grid(1) if t2 is None else np.asarray(t2, float)
    grid_index(t1, task.t_step), grid_index(t2, task.t_step)   # fail early: the front compares k, not t
    if math.isfinite(maps.accel_max):
        # Acceleration bound: the base rests at the pick point (and through its dwell), so the
        # segments still couple through rho_2 alone (``planners.accel``).
        from .accel import segment_values_accel
        V1 = segment_values_accel(maps, 0, t1, rho_dot_max, maps.accel_max, forward=True, start=True)
        # Only cells where some t1 ends segment 1 feasibly matter (pair_max): prune the others.
        ends = np.flatnonzero(np.isfinite(V1).any(0))
        need = (int(ends[0]), int(ends[-1])) if ends.size else (0, -1)
        U2 = segment_values_accel(maps, 1, t2, rho_dot_max, maps.accel_max, forward=False, need=need)
    else:
        V1 = segment_values(maps, 0, t1, rho_dot_max, forward=True, start=True, live=live)
        wd = int(window_cells(rho_dot_max * task.dwell, maps.rho_step))
        # pair_max reads U2 (after the dwell window) only where some t1 ends segment 1 feasibly.
        ends = np.flatnonzero(np.isfinite(V1).any(0))
        need = (int(ends[0]) - wd, int(ends[-1]) + wd) if ends.size else (0, -1)
        U2 = segment_values(maps, 1, t2, rho_dot_max, forward=False, live=live, need=need)
        if wd:
            U2 = _k.window_max_rows(U2, np.full(len(t2), wd, np.int64))
    if live:
        with numba.parallel_chunksize(PAIR_ROWS):
            f2 = _k.pair_max_live(V1, U2)                         # max_r V1[i, r] + U2[j, r]
    else:
        f2 = _k.pair_max(V1, U2)
    feasible = np.isfinite(f2)
    transition = np.array([t2[np.argmax(row)] if row.any() else np.nan for row in feasible])
    return TimeSets(t1=t1, t2=t2, f2=f2, feasible=feasible, transition=transition, t_step=task.t_step)
