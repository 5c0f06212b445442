"""Benchmark: the full default planning problem end to end, with the generic-projection baseline.

t1, t2 on the task's 0.1 s grid up to 10 s, 100 path points, the converged rho_2 grid: the
exact-window step h* = v t_step / lcm(n_s - 1) = 0.2 * 0.1 / 49 = 0.408 mm
(``planners.maps.exact_rho_step``; h* and h* / 2 give the same results, see
``planners.convergence``), 2 worker processes; ``--rho-step`` overrides it. Prints the time per stage and, in the same run, the time a
per-configuration generic projection (vertex enumeration + convex hull) would need for
the same maps, estimated by timing ``capacity_margin_generic`` on a seeded sample.

Run: ``.venv/bin/python benchmarks/bench_planner.py [--sample 200]``
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from mcdpr_sim.analytic.projection import capacity_margin_generic
from mcdpr_sim.robot import default_robot
from planners.dp import solve
from planners.export import plan_dict, write_plan
from planners.maps import build_maps
from planners.pareto import front, select
from planners.task import default_task
from planners.timesets import time_sets

GOAL_S = 10.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sample", type=int, default=200, help="configurations timed for the generic baseline")
    ap.add_argument("--rho-step", type=float, default=None,
                    help="m (default: the exact-window step h*, whatever the task file says)")
    a = ap.parse_args()
    robot, task = default_robot(), dataclasses.replace(default_task(), rho_step=None)
    v = robot.bases[robot.active_base].rho_dot_max
    stages = {}
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    maps = build_maps(robot, task, rho_step=a.rho_step, workers=2)
    stages["maps (AWS + ATS once per configuration, pruned lines)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ts = time_sets(maps, task, v)
    stages["time sets (forward per t1 + backward per t2, all pairs)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fr = front(ts)
    sel = select(ts, fr)
    stages["Pareto front + selection"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        for s in sel:
            sc = solve(maps, (s.t1, s.t2), v, task.dwell)
            write_plan(Path(d) / f"{s.label}.json", plan_dict(robot, task, maps.samples, sc, maps.rho_step, s.label))
    stages["schemes P1-P3 (DP with backtracking) + export"] = time.perf_counter() - t0
    total = time.perf_counter() - t_all

    n_pairs = ts.f2.size
    print(f"problem: {maps.samples.n_points} path points, rho_2 step {maps.rho_step * 1e3:.4f} mm "
          f"({len(maps.rho_grid)} cells), {len(ts.t1)} x {len(ts.t2)} = {n_pairs} time pairs, "
          f"{maps.n_configurations} configurations (of {maps.samples.n_points * len(maps.rho_grid)} on the full grid)")
    for k, t in stages.items():
        print(f"  {t:7.2f} s  {k}")
    print(f"  {total:7.2f} s  TOTAL (goal <= {GOAL_S:.0f} s: {'met' if total <= GOAL_S else 'NOT met'})")
    print(f"result: t1_min = {ts.t1_min:.1f} s, t2_min = {ts.t2_min:.1f} s; "
          + ", ".join(f"{s.label} ({s.t1:.1f}, {s.t2:.1f}) s f2 = {s.f2:.3f}" for s in sel))

    # Baseline: generic projection per configuration, timed on a seeded sample of the same cells.
    rng = np.random.default_rng(0)
    k = rng.integers(0, maps.samples.n_points, a.sample)
    r = np.array([rng.integers(0, n) for n in maps.n_computed[k]])
    rho = np.broadcast_to(maps.rho_fixed, (a.sample, len(maps.rho_fixed))).copy()
    rho[:, maps.active] = maps.rho_grid[r]
    w = np.zeros((a.sample, 3))
    w[:, 1] = maps.samples.mass[k] * robot.gravity
    t0 = time.perf_counter()
    capacity_margin_generic(robot, rho, maps.samples.pose[k], w)
    per = (time.perf_counter() - t0) / a.sample
    print(f"baseline: generic projection {per * 1e3:.2f} ms per configuration (sample of {a.sample}, one process)")
    print(f"  same maps (facets reused over times): {per * maps.n_configurations:8.1f} s for "
          f"{maps.n_configurations} configurations "
          f"({per * maps.samples.n_points * len(maps.rho_grid):.1f} s on the full grid)")
    print(f"  projection per (configuration, time):  {per * maps.n_configurations * len(ts.t1):8.1f} s "
          f"(each point at {len(ts.t1)} segment times)")
    print(f"  vs this planner's maps stage: {stages['maps (AWS + ATS once per configuration, pruned lines)']:.2f} s")


if __name__ == "__main__":
    main()
