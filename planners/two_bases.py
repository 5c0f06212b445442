"""The planner for two active bases (issue 17, item 3: two degrees of kinematic redundancy).

The one-base planner (``planners.dp``, ``planners.timesets``) searches rho_2 per path point; here
both bases move, each within its own speed bound, and the problem is, for segment times T:

    max  sum_k g_k(rho_1,k, rho_2,k),  g_k = (m_s / n_s) mu_k  (f2, Eq. 35), -inf if mu_k < 0 or nu_k < 0
    s.t. (rho_1,0, rho_2,0) = the file's rho of each base      (undeployed start)
         |rho_j,k - rho_j,k-1| <= rho_dot_max_j dt_k, j = 1, 2   (speed bounds)
         rho_min_j <= rho_j,k <= rho_max_j

the objective and the feasibility notion of ``planners.dp`` (mu >= 0 and nu >= 0 at every point).

What is decomposed, and why it is exact
---------------------------------------
* Nothing between the bases: mu and nu depend on both positions at once (the AWS and ATS of a
  configuration), so the DP state is the pair (rho_1, rho_2) on a 2-D grid, not one base after the
  other (a base-by-base or alternating search would be a heuristic, and can miss the optimum).
* The speed-bound window is a rectangle (|d rho_1| <= w_1 and |d rho_2| <= w_2 cells are separate
  bounds), so its maximum separates into two 1-D sliding maxima (``_two_bases_kernels``): the DP
  value is unchanged, the cost per point is O(N1 N2 (w1 + w2)) instead of O(N1 N2 w1 w2).
* The segments couple only through (rho_1, rho_2) at the pick point, as in ``planners.timesets``:
  one forward pass per t1 over segment 1 and one backward pass per t2 over segment 2 give f2 of
  every (t1, t2) as max over junction cells of V1[t1] + U2[t2].
* Time is folded into lines per configuration (``planners.maps``: mu = min_l (a_l - b_l T^-2),
  nu = min_l (a'_l - b'_l / T), the same exact fold and pruning, ``maps._lines``): the AWS (batched
  ``analytic.aws.aws``) and the ATS (``analytic.ats.ats``, both base speeds eliminated) are computed
  once per (path point, rho_1, rho_2), for every segment time. The exported plan's mu and nu are
  recomputed with ``capacity_margin`` / ``twist_margin`` at its configurations and must agree.

Grid (what "coarse" means here)
-------------------------------
Base j's grid is anchored at its start, cut to the positions it can reach within the time bounds
(rho_dot_max_j (t1_max + t2_max + dwell) either side: exact), step h_j = rho_dot_max_j t_step / lcm(n_s - 1) (the
exact-window step of ``maps.exact_rho_step``, per base): every window floor(v_j dt / h_j) is then
a whole number of cells, so the grid speed bound is the physical one. The cost scales as
K N1 N2 (maps) and n_t K N1 N2 (w1 + w2) (time sets), so the case runs on a coarse task: few
path points per segment (11) and a coarse time grid (t_step = 0.5 s), i.e. h = 0.01 m for
0.2 m/s (``scenarios/two_bases_case.py`` reports the sizes and wall times). The dwell window
floors (conservative) unless v dwell / h is whole.

Acceleration bounds (finite ``accel_max``) are not planned here: such robots are refused.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcdpr_sim.analytic.ats import ats, twist_margin
from mcdpr_sim.analytic.aws import aws, capacity_margin
from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.description import PLANNER_CABLES, require_supported
from mcdpr_sim.robot.errors import InputError

from . import _two_bases_kernels as _k2
from .dp import CELL_RTOL, stage_weights, window_cells
from .export import SPEED_TOL, plan_common
from .maps import MarginLines, _lines, time_variable_ranges
from .pareto import Front, Solution, front, select
from .task import Task, check_time_grid, require_plannable
from .timesets import TimeSets
from .trajectory import PathSamples, path_samples, trajectory

#: Configurations per AWS/ATS batch (memory ~ chunk * 156 * 3 * 8 bytes for the AWS).
CHUNK = 8192
#: Map cells (path points x rho_1 cells x rho_2 cells) one run may compute: ~1 min of AWS/ATS on
#: one core of this machine (~6 us per configuration, ``maps.MAX_CONFIGURATIONS``' measure).
MAX_CONFIGURATIONS = 1e7


class TwoBasePlanningError(InputError):
    """The robot or task cannot be planned with two active bases; the message says why."""


@dataclass(frozen=True)
class TwoBaseMaps:
    """mu and nu over (path point k, rho_1 cell, rho_2 cell) for every segment time of the task grid.

    active : (j1, j2) the active bases' indices; grids : their positions (N1,), (N2,) m;
    steps : (h1, h2) m; start : (i1, i2) the start cell (the file's rho); rho_fixed (p,) m the
    passive bases'; mu, nu : ``maps.MarginLines`` over flattened cells c = i1 * N2 + i2;
    n_configurations : AWS/ATS evaluations; timings : s per stage.
    """

    samples: PathSamples
    active: tuple[int, int]
    grids: tuple[np.ndarray, np.ndarray]
    steps: tuple[float, float]
    start: tuple[int, int]
    rho_fixed: np.ndarray
    mu: MarginLines
    nu: MarginLines
    n_configurations: int
    timings: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.grids[0]), len(self.grids[1])

    def at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """mu [K, N1, N2] and nu [K, N1, N2] for segment times (n_seg,) s; -inf where violated."""
        times = np.asarray(times, float)
        K, (N1, N2) = self.samples.n_points, self.shape
        mu, nu = np.empty((K, N1 * N2)), np.empty((K, N1 * N2))
        for s in range(self.samples.n_segments):
            k = self.samples.points_of(s)
            mu[k] = self.mu.evaluate(k, times[s: s + 1])[0]
            nu[k] = self.nu.evaluate(k, times[s: s + 1])[0]
        return mu.reshape(K, N1, N2), nu.reshape(K, N1, N2)

    def stage_values(self, seg: int, T: np.ndarray) -> np.ndarray:
        """g [m, n, N1, N2] on segment ``seg`` for times T (m,) s: weighted mu, -inf where mu < 0 or nu < 0."""
        k = self.samples.points_of(seg)
        mu = self.mu.evaluate(k, T)
        nu = self.nu.evaluate(k, T)
        g = np.where(nu >= 0, stage_weights(self)[k][None, :, None] * mu, -np.inf)
        return g.reshape(g.shape[:2] + self.shape)

    def rho_of(self, index: np.ndarray) -> np.ndarray:
        """Base positions (..., p) m of grid cells index (..., 2) = (i1, i2)."""
        index = np.asarray(index, int)
        rho = np.broadcast_to(self.rho_fixed, index.shape[:-1] + (len(self.rho_fixed),)).copy()
        rho[..., self.active[0]] = self.grids[0][index[..., 0]]
        rho[..., self.active[1]] = self.grids[1][index[..., 1]]
        return rho


def exact_steps(robot: Robot, task: Task) -> tuple[float, float]:
    """Exact-window grid steps (h1, h2) m of the two active bases (module doc)."""
    n = math.lcm(*[s.n_points - 1 for s in task.segments])
    return tuple(robot.bases[j].rho_dot_max * task.t_step / n for j in robot.active_bases)


def base_grid(robot: Robot, j: int, h: float, reach: float = math.inf) -> tuple[np.ndarray, int]:
    """Grid (N,) m of base j anchored at its start rho within [rho_min, rho_max] and within ``reach``
    (m) of the start (cells beyond are never reached within the time bounds: dropping them is exact),
    and the start's index."""
    b = robot.bases[j]
    below = int(math.floor(min(b.rho - b.rho_min, reach) / h + 1e-9))
    above = int(math.floor(min(b.rho_max - b.rho, reach) / h + 1e-9))
    return b.rho + h * np.arange(-below, above + 1), below


def reach_of(robot: Robot, task: Task) -> tuple[float, float]:
    """How far (m) each active base can get from its start within the task's time bounds."""
    T = sum(s.t_max for s in task.segments) + task.dwell * (len(task.segments) - 1)
    return tuple(robot.bases[j].rho_dot_max * T for j in robot.active_bases)


def check_two_base_plannable(robot: Robot, task: Task, steps: tuple[float, float] | None = None
                             ) -> tuple[float, float]:
    """Raise TwoBasePlanningError (or the task's errors) unless ``plan_two_bases`` can run; the steps."""
    require_supported(robot, "the two-base planner", (PLANNER_CABLES, PLANNER_CABLES))
    src = f"{robot.source}: " if robot.source else ""
    if len(robot.active_bases) != 2:
        raise TwoBasePlanningError(f"{src}robot {robot.name!r} has {len(robot.active_bases)} active bases; the "
                                   "two-base planner needs exactly 2 (one: planners.planner)")
    for j in robot.active_bases:
        if math.isfinite(robot.bases[j].accel_max):
            raise TwoBasePlanningError(f"{src}bases[{j}].accel_max = {robot.bases[j].accel_max:g} m/s^2: the "
                                       "two-base planner plans the paper's quasi-static bases only; remove accel_max")
    require_plannable(task, "the two-base planner")
    check_time_grid(task)
    h = exact_steps(robot, task) if steps is None else tuple(float(x) for x in steps)
    n = task.n_points * np.prod([len(base_grid(robot, j, hj, rj)[0])
                                 for j, hj, rj in zip(robot.active_bases, h, reach_of(robot, task))])
    if n > MAX_CONFIGURATIONS:
        raise TwoBasePlanningError(f"task {task.name!r}: {n:.3g} map cells (points x rho_1 x rho_2 cells at steps "
                                   f"{h[0]:.3g}, {h[1]:.3g} m) exceed {MAX_CONFIGURATIONS:.0e}; use fewer path "
                                   "points (segments.points) or a coarser time.t_step")
    return h


def build_two_base_maps(robot: Robot, task: Task, steps: tuple[float, float] | None = None,
                        chunk: int = CHUNK) -> TwoBaseMaps:
    """Efficiency-map lines over every (path point, rho_1, rho_2) of the grid (module doc)."""
    h = check_two_base_plannable(robot, task, steps)
    t0 = time.perf_counter()
    samples = path_samples(task, robot.gravity)
    act = robot.active_bases
    (g1, s1), (g2, s2) = (base_grid(robot, j, hj, rj) for j, hj, rj in zip(act, h, reach_of(robot, task)))
    K, N1, N2 = samples.n_points, len(g1), len(g2)
    N = N1 * N2
    kk = np.repeat(np.arange(K), N)
    cc = np.tile(np.arange(N), K)
    rho_fixed = robot.default_rho()
    c, e = samples.wrench_affine()
    v = samples.twist_affine()
    x_mu, x_nu = time_variable_ranges(task)
    rws_box, rts_box = np.array(task.rws_box, float), np.array(task.rts_box, float)
    parts = []
    for i in range(0, len(kk), chunk):
        k, cell = kk[i: i + chunk], cc[i: i + chunk]
        rho = np.broadcast_to(rho_fixed, (len(k), len(rho_fixed))).copy()
        rho[:, act[0]], rho[:, act[1]] = g1[cell // N2], g2[cell % N2]
        pose = samples.pose[k]
        A = aws(robot, rho, pose)
        mu = _lines(A.halfspaces.normals, A.halfspaces.offsets, A.status, c[k], e[k], rws_box, x_mu, 2)
        del A
        need = mu[2] <= mu[3]                      # nu only where the wrench is feasible at some time
        C = len(k)
        nu = (np.full((C, 1), np.inf), np.zeros((C, 1)), np.full(C, np.inf), np.full(C, -np.inf))
        if need.any():
            T = ats(robot, rho[need], pose[need])
            part = _lines(T.halfspaces.normals, T.halfspaces.offsets, T.status, np.zeros_like(v[k[need]]),
                          v[k[need]], rts_box, x_nu, 1)
            L = part[0].shape[1]
            nu = (np.full((C, L), np.inf), np.zeros((C, L)), nu[2], nu[3])
            for dst, src in zip(nu, part):
                dst[need] = src
        parts.append((slice(i, i + C), mu, nu))

    def assemble(idx: int, power: int, x_range) -> MarginLines:
        L = max(p[idx][0].shape[1] for p in parts)
        a = np.full((K, N, L), np.inf)
        b = np.zeros((K, N, L))
        lo, hi = np.full((K, N), np.inf), np.full((K, N), -np.inf)
        for p in parts:
            sl, (pa, pb, plo, phi) = p[0], p[idx]
            a[kk[sl], cc[sl], : pa.shape[1]] = pa
            b[kk[sl], cc[sl], : pb.shape[1]] = pb
            lo[kk[sl], cc[sl]], hi[kk[sl], cc[sl]] = plo, phi
        return MarginLines(a, b, lo, hi, power, x_range, np.isfinite(a).sum(-1).max(-1))

    maps = TwoBaseMaps(samples=samples, active=(act[0], act[1]), grids=(g1, g2), steps=(h[0], h[1]),
                       start=(s1, s2), rho_fixed=rho_fixed, mu=assemble(1, 2, x_mu), nu=assemble(2, 1, x_nu),
                       n_configurations=len(kk))
    maps.timings["maps"] = time.perf_counter() - t0
    return maps


# --------------------------------------------------------------------------- the DP


def _speeds(robot: Robot, maps: TwoBaseMaps) -> tuple[float, float]:
    return tuple(float(robot.bases[j].rho_dot_max) for j in maps.active)


def step_windows(maps: TwoBaseMaps, v: tuple[float, float], times, dwell: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells [K] each base may move into each point: floor(v_j dt_k / h_j) (0 at k = 0)."""
    s = maps.samples
    dt = s.dtau * np.asarray(times, float)[s.segment]
    dt[s.first[1:]] = dwell
    w = [window_cells(vj * dt, hj) for vj, hj in zip(v, maps.steps)]
    for x in w:
        x[0] = 0
    return w[0], w[1]


def optimal_path_2d(g: np.ndarray, w1: np.ndarray, w2: np.ndarray, start: tuple[int, int] | None
                    ) -> tuple[float, np.ndarray]:
    """Best grid path of one problem: (value, cells [K, 2]); -inf and -1 when none.

    g [K, N1, N2] stage values (-inf forbidden), w1, w2 [K] windows into each point, start (i1, i2)
    the cell of point 0 (None: free). Ties: the predecessor that moves the bases least (Chebyshev,
    then sum of cells)."""
    g = np.ascontiguousarray(g, float)
    K = g.shape[0]
    s1, s2 = (-1, -1) if start is None else start
    V = _k2.value_table(g, np.asarray(w1, np.int64), np.asarray(w2, np.int64), int(s1), int(s2))
    best = float(V[-1].max())
    if not np.isfinite(best):
        return -np.inf, np.full((K, 2), -1)
    path = np.empty((K, 2), int)
    path[-1] = np.unravel_index(int(np.argmax(V[-1])), V[-1].shape)
    N1, N2 = g.shape[1:]
    for k in range(K - 1, 0, -1):
        i, c = path[k]
        lo1, hi1, lo2, hi2 = max(0, i - w1[k]), min(N1, i + w1[k] + 1), max(0, c - w2[k]), min(N2, c + w2[k] + 1)
        seg = V[k - 1, lo1:hi1, lo2:hi2]
        a, b = np.nonzero(seg == seg.max())
        a, b = a + lo1, b + lo2
        cost = np.maximum(np.abs(a - i), np.abs(b - c)) * (N1 + N2 + 1) + np.abs(a - i) + np.abs(b - c)
        m = int(np.argmin(cost))
        path[k - 1] = (a[m], b[m])
    return best, path


@dataclass(frozen=True)
class TwoBaseScheme:
    """Optimal motion of both bases for given segment times, or why there is none.

    times (n_seg,) s; feasible; f2 (Eq. 35, -inf if infeasible); index [K, 2] grid cells (-1);
    beta [K, 2] m (rho_1, rho_2 per point; nan); mu, nu [K] along it from the maps (nan); reason."""

    times: tuple[float, ...]
    feasible: bool
    f2: float
    index: np.ndarray
    beta: np.ndarray
    mu: np.ndarray
    nu: np.ndarray
    reason: str = ""


def solve_two(maps: TwoBaseMaps, robot: Robot, times, dwell: float = 0.0) -> TwoBaseScheme:
    """Optimal two-base scheme for segment times ``times`` (n_seg,) s (module doc)."""
    times = tuple(float(t) for t in times)
    mu, nu = maps.at(times)
    g = np.where(nu >= 0, stage_weights(maps)[:, None, None] * mu, -np.inf)
    w1, w2 = step_windows(maps, _speeds(robot, maps), times, dwell)
    f2, idx = optimal_path_2d(g, w1, w2, maps.start)
    K = len(idx)
    if not np.isfinite(f2):
        nan = np.full(K, np.nan)
        ok = ((mu >= 0) & (nu >= 0)).reshape(K, -1).any(1)
        first = int(np.flatnonzero(~ok)[0]) if (~ok).any() else -1
        why = (f"path point k={first}: no (rho_1, rho_2) of the grid has mu >= 0 and nu >= 0" if first >= 0 else
               "every point has feasible cells, but the bases cannot reach them in time from their start")
        return TwoBaseScheme(times, False, -np.inf, idx, np.full((K, 2), np.nan), nan, nan.copy(), why)
    ks = np.arange(K)
    beta = np.stack([maps.grids[0][idx[:, 0]], maps.grids[1][idx[:, 1]]], -1)
    return TwoBaseScheme(times, True, f2, idx, beta, mu[ks, idx[:, 0], idx[:, 1]], nu[ks, idx[:, 0], idx[:, 1]])


def _segment_windows(maps: TwoBaseMaps, seg: int, T: np.ndarray, v) -> tuple[np.ndarray, np.ndarray]:
    """Windows [m, n] into each point of segment ``seg`` for times T (m,) s (column 0: 0)."""
    k = maps.samples.points_of(seg)
    dtau = maps.samples.dtau[k]
    out = []
    for vj, hj in zip(v, maps.steps):
        w = np.floor(vj * T[:, None] * dtau[None, :] / hj + CELL_RTOL).astype(np.int64)
        w[:, 0] = 0
        out.append(np.ascontiguousarray(w))
    return out[0], out[1]


def two_base_time_sets(maps: TwoBaseMaps, robot: Robot, task: Task) -> TimeSets:
    """f2 of the best two-base scheme for every (t1, t2) of the task's grid (``planners.timesets``)."""
    if maps.samples.n_segments != 2:
        raise TwoBasePlanningError(f"time sets need a two-segment task; {task.name!r} has "
                                   f"{maps.samples.n_segments}: solve per time tuple with solve_two")
    t0 = time.perf_counter()
    v = _speeds(robot, maps)
    t1, t2 = task.time_grid(0), task.time_grid(1)
    g1 = np.ascontiguousarray(maps.stage_values(0, t1))
    a1, b1 = _segment_windows(maps, 0, t1, v)
    V1 = _k2.forward_2d(g1, a1, b1, maps.start[0], maps.start[1])
    del g1
    g2 = np.ascontiguousarray(maps.stage_values(1, t2))
    a2, b2 = _segment_windows(maps, 1, t2, v)
    U2 = _k2.backward_2d(g2, a2, b2)
    del g2
    wd = [int(window_cells(vj * task.dwell, hj)) for vj, hj in zip(v, maps.steps)]
    if any(wd):
        W, tmp = np.empty(maps.shape), np.empty(maps.shape)
        for r in range(len(t2)):
            _k2.window_max_2d(np.ascontiguousarray(U2[r]), wd[0], wd[1], W, tmp)
            U2[r] = W
    f2 = _k2.pair_max(V1.reshape(len(t1), -1), U2.reshape(len(t2), -1))
    feasible = np.isfinite(f2)
    transition = np.array([t2[np.argmax(row)] if row.any() else np.nan for row in feasible])
    maps.timings["time_sets"] = time.perf_counter() - t0
    return TimeSets(t1=t1, t2=t2, f2=f2, feasible=feasible, transition=transition, t_step=task.t_step)


@dataclass(frozen=True)
class TwoBasePlan:
    """Everything ``plan_two_bases`` found; timings in s per stage."""

    maps: TwoBaseMaps
    time_sets: TimeSets
    front: Front
    selection: list[Solution]
    schemes: dict[str, TwoBaseScheme]
    timings: dict


def plan_two_bases(robot: Robot, task: Task, steps: tuple[float, float] | None = None) -> TwoBasePlan:
    """Maps -> time sets -> Pareto front -> P1, P2, P3 and their schemes, for a two-active-base robot."""
    maps = build_two_base_maps(robot, task, steps)
    ts = two_base_time_sets(maps, robot, task)
    if not ts.any_feasible:
        slow = (float(ts.t1[-1]), float(ts.t2[-1]))
        raise TwoBasePlanningError(f"task {task.name!r}: no feasible (t1, t2) on the grid; at {slow} s: "
                                   f"{solve_two(maps, robot, slow, task.dwell).reason}")
    t0 = time.perf_counter()
    fr = front(ts)
    sel = select(ts, fr)
    schemes = {s.label: solve_two(maps, robot, (s.t1, s.t2), task.dwell) for s in sel}
    maps.timings["pareto_and_schemes"] = time.perf_counter() - t0
    return TwoBasePlan(maps, ts, fr, sel, schemes, dict(maps.timings))


# --------------------------------------------------------------------------- plan file


def _box_vertices(center: np.ndarray, box) -> np.ndarray:
    """Vertices (K, V, 3) of the boxes center (K, 3) +- box (V = 8, or 1 for a point box)."""
    box = np.asarray(box, float)
    if not box.any():
        return center[:, None, :]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return center[:, None, :] + (signs * box)[None]


def plan_dict_two(robot: Robot, task: Task, maps: TwoBaseMaps, scheme: TwoBaseScheme, label: str = ""
                  ) -> dict[str, Any]:
    """The plan as plain data, schema ``planners.export`` (version 1) for two active bases.

    As ``export.plan_dict`` writes, with: robot.active_base the first active base and
    robot.active_bases both ({index, name}); points.beta [K][2] (rho_1, rho_2 per point, m); grid
    {rho_step: [h1, h2] m}; points.mu / points.nu recomputed exactly at the plan's configurations
    (``capacity_margin`` / ``twist_margin``), and checks.margins_agree that they match the maps
    (1e-9 relative) beside speed_ok (both bounds), bounds_ok and start_ok."""
    if not scheme.feasible:
        raise ValueError(f"no plan to export for times {scheme.times} s: {scheme.reason}")
    samples = maps.samples
    tr = trajectory(samples, scheme.times, task.dwell)
    rho = maps.rho_of(scheme.index)
    drho = np.diff(rho, axis=0, prepend=rho[:1])
    with np.errstate(divide="ignore", invalid="ignore"):
        rho_dot = np.where(tr.dt[:, None] > 0, drho / tr.dt[:, None], 0.0)
    act = maps.active
    bs = [robot.bases[j] for j in act]
    speed_ok = all(bool(np.all(np.abs(drho[:, j]) <= b.rho_dot_max * tr.dt + SPEED_TOL)) for j, b in zip(act, bs))
    bounds_ok = all(bool(np.all((rho[:, j] >= b.rho_min - 1e-12) & (rho[:, j] <= b.rho_max + 1e-12)))
                    for j, b in zip(act, bs))
    start_ok = all(abs(rho[0, j] - b.rho) <= 1e-12 for j, b in zip(act, bs))
    mu = np.asarray(capacity_margin(robot, rho, tr.pose, _box_vertices(tr.wrench, task.rws_box)).mu, float)
    nu = np.asarray(twist_margin(robot, rho, tr.pose, _box_vertices(tr.twist, task.rts_box)), float)
    agree = bool(np.allclose(mu, scheme.mu, rtol=1e-9, atol=1e-9) and np.allclose(nu, scheme.nu, rtol=1e-9, atol=1e-9))
    plan = plan_common(robot, task, samples, tr, scheme.times, scheme.f2, rho, rho_dot, scheme.beta, mu, nu,
                       [float(h) for h in maps.steps], created_by="planners.two_bases", label=label,
                       active={"active_base": {"index": act[0], "name": bs[0].name},
                               "active_bases": [{"index": j, "name": b.name} for j, b in zip(act, bs)]},
                       units={"beta": "m"})
    plan["checks"] = {"speed_ok": speed_ok, "bounds_ok": bounds_ok, "start_ok": bool(start_ok),
                      "margins_agree": agree}
    return plan
