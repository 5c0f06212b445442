"""Benchmark: the full planning problem end to end, the fused / live-range path against the staged /
full-pass path measured in the same run, and the generic-projection baseline.

Problems (default robot, 2 worker processes):

* default: what ``planners.planner.plan_task`` does with the default task (``mcdpr plan``): 2 x 50
  path points, t1, t2 on the 0.1 s grid up to 10 s, the exact-window rho_2 step
  h* = v t_step / lcm(n_s - 1) = 0.2 * 0.1 / 49 = 0.408 mm (``planners.maps.exact_rho_step``).
  Goal (issue 15): <= 2 s.
* large: 100 points per segment at t_step = 0.05 s (h* = 0.101 mm, ~3.7e6 configurations).
  Goal: <= 10 s.

"new" = ``build_maps(fused=True)`` (``planners._fused_kernels``, the workers writing into shared
memory laid out as the maps) + ``time_sets(live=True)`` + ``solve(compiled=True)``
(``_kernels.window_scheme``); "old" = ``build_maps(fused=False)`` (``_aws_halfspaces`` + ``_lines``,
results pickled back and assembled) + ``time_sets(live=False)`` (full passes, the earlier kernels) +
``solve(compiled=False)`` (numpy). Both must give the same time sets and selected plans (checked here
and in the tests, bit for bit). The load average is printed: on a busy 2-core machine the times
grow and the two worker processes do not help.

Run: ``.venv/bin/python benchmarks/bench_planner.py [--sample 50] [--no-large] [--repeat 3] [--repeat-large 1]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from mcdpr_sim.analytic.projection import capacity_margin_generic
from mcdpr_sim.robot import default_robot
from planners.dp import solve
from planners.maps import build_maps
from planners.pareto import front, select
from planners.task import default_task
from planners.timesets import time_sets

GOALS_S = {"default": 2.0, "large": 10.0}


def large_task(task):
    """100 points per segment at t_step = 0.05 s (issue 15's large problem)."""
    return dataclasses.replace(task, segments=tuple(dataclasses.replace(s, n_points=100) for s in task.segments),
                               t_step=0.05, rho_step=None)


def run(robot, task, new: bool) -> tuple[dict, object, object, list]:
    """plan_task's stages (maps, time sets, Pareto front + schemes); returns (times s, maps, time sets, schemes)."""
    v = robot.bases[robot.active_base].rho_dot_max
    t, cpu = {}, time.process_time()
    t0 = time.perf_counter()
    maps = build_maps(robot, task, workers=2, fused=new)
    t["maps"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ts = time_sets(maps, task, v, live=new)
    t["time sets"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sel = select(ts, front(ts))
    schemes = [solve(maps, (s.t1, s.t2), v, task.dwell, compiled=new) for s in sel]
    t["front + schemes"] = time.perf_counter() - t0
    t["total"] = sum(t.values())
    t["cpu (this process)"] = time.process_time() - cpu
    return t, maps, ts, [(s.label, s.t1, s.t2, s.f2) for s in sel] + [(sc.f2, tuple(sc.index)) for sc in schemes]


def same(a, b) -> bool:
    """Same maps lines, time sets and selection, bit for bit."""
    (_, ma, ta, sa), (_, mb, tb, sb) = a, b
    lines = all(np.array_equal(getattr(getattr(ma, w), f), getattr(getattr(mb, w), f))
                for w in ("mu", "nu") for f in ("a", "b", "x_lo", "x_hi"))
    return (lines and np.array_equal(ta.f2, tb.f2) and np.array_equal(ta.transition, tb.transition, equal_nan=True)
            and sa == sb)


def compare(name: str, robot, task, repeat: int) -> object:
    """Old and new path, alternating, ``repeat`` times each; the fastest run of each is reported
    (on a shared machine the slower runs measure the other jobs)."""
    tiny = dataclasses.replace(task, segments=tuple(dataclasses.replace(s, n_points=6) for s in task.segments),
                               rho_step=0.02)
    run(robot, tiny, new=False), run(robot, tiny, new=True)        # compiled kernels loaded before timing
    old = new = None
    for _ in range(repeat):
        o = run(robot, task, new=False)
        old = o if old is None or o[0]["total"] < old[0]["total"] else old
        del o
        n = run(robot, task, new=True)
        new = n if new is None or n[0]["total"] < new[0]["total"] else new
        del n
    maps, ts = new[1], new[2]
    print(f"\n{name}: {maps.samples.n_points} path points, rho_2 step {maps.rho_step * 1e3:.4f} mm "
          f"({len(maps.rho_grid)} cells), {len(ts.t1)} x {len(ts.t2)} time pairs, {maps.n_configurations} "
          f"configurations; best of {repeat}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"  {'stage':<20} {'old (s)':>8} {'new (s)':>8} {'speed-up':>9}")
    for k in old[0]:
        o, n = old[0][k], new[0][k]
        print(f"  {k:<20} {o:8.2f} {n:8.2f} {o / max(n, 1e-9):8.1f}x")
    goal = GOALS_S[name]
    total = new[0]["total"]
    print(f"  goal <= {goal:.0f} s: {'met' if total <= goal else 'NOT met'} ({total:.2f} s); results identical to "
          f"the old path: {'yes' if same(old, new) else 'NO'}")
    print(f"  result: t1_min = {ts.t1_min:.2f} s, t2_min = {ts.t2_min:.2f} s; "
          + ", ".join(f"{lab} ({t1:.2f}, {t2:.2f}) s f2 = {f2:.3f}" for lab, t1, t2, f2 in new[3][:3]))
    return new


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sample", type=int, default=50, help="configurations timed for the generic baseline (0: skip)")
    ap.add_argument("--no-large", action="store_true", help="skip the large problem (about a minute per repeat)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each path on the default problem (best kept)")
    ap.add_argument("--repeat-large", type=int, default=1, help="runs of each path on the large problem")
    a = ap.parse_args()
    robot, task = default_robot(), default_task()
    times, maps, ts, _ = compare("default", robot, task, max(1, a.repeat))
    if not a.no_large:
        compare("large", robot, large_task(task), max(1, a.repeat_large))
    if a.sample <= 0:
        return
    # Baseline: generic projection per configuration, timed on a seeded sample of the default maps' cells.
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
    print(f"\nbaseline: generic projection {per * 1e3:.2f} ms per configuration (sample of {a.sample}, one process)")
    print(f"  default maps (facets reused over times): {per * maps.n_configurations:8.1f} s for "
          f"{maps.n_configurations} configurations, vs {times['maps']:.2f} s for this planner's maps stage")
    print(f"  projection per (configuration, time):     {per * maps.n_configurations * len(ts.t1):8.1f} s "
          f"(each point at {len(ts.t1)} segment times)")


if __name__ == "__main__":
    main()
