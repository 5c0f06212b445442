"""Benchmark: the full default planning problem with and without the base acceleration bound.

Same problem as ``bench_planner.py`` (paper case, t1, t2 on the 0.1 s grid up to 10 s, 100 path
points, the exact-window rho_2 step h* = 0.408 mm, 2 worker processes), solved twice in the same
run: today's quasi-static planner (accel_max = inf: window DP over rho_2, maps at a_b = 0) and the
acceleration-bounded one (``planners.accel``: DP over (rho_2, rho_2_dot), maps the worst case over
a_b in [-a_max, a_max], i.e. two AWS evaluations per configuration). Prints the wall and CPU time
per stage of both, the ratio of the totals (goal: at most 3x) and the results.

The machine is shared: wall times move with its load, so both runs alternate ``--repeat`` times
and the best of each is reported (CPU seconds, all threads and worker processes, beside them).
Numba kernels are compiled (or loaded from the cache) by a warm-up run before any timing.

Run: ``.venv/bin/python benchmarks/bench_planner_accel.py [--accel-max 0.5] [--repeat 2]``
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import resource
import tempfile
import time
from pathlib import Path

from mcdpr_sim.robot import default_robot
from planners.dp import solve
from planners.export import plan_dict, write_plan
from planners.maps import build_maps
from planners.pareto import front, select
from planners.task import default_task, task_from_dict
from planners.timesets import time_sets

GOAL_RATIO = 3.0


def with_accel(robot, accel_max: float):
    """The robot with its active base's accel_max replaced (m/s^2; inf: unbounded)."""
    j = robot.active_base
    bases = list(robot.bases)
    bases[j] = dataclasses.replace(bases[j], accel_max=accel_max)
    return dataclasses.replace(robot, bases=tuple(bases))


def cpu_s() -> float:
    """CPU seconds of this process (all threads) and its finished children (the map workers)."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def run(robot, task) -> tuple[dict, dict, object, list]:
    """Plan end to end; (wall s per stage, CPU s per stage, time sets, selection)."""
    v = robot.bases[robot.active_base].rho_dot_max
    wall, cpu = {}, {}

    def stage(name, fn):
        w0, c0 = time.perf_counter(), cpu_s()
        out = fn()
        wall[name], cpu[name] = time.perf_counter() - w0, cpu_s() - c0
        return out

    maps = stage("maps", lambda: build_maps(robot, task, workers=2))
    ts = stage("time sets", lambda: time_sets(maps, task, v))
    sel = stage("Pareto front + selection", lambda: select(ts, front(ts)))

    def export():
        with tempfile.TemporaryDirectory() as d:
            for s in sel:
                sc = solve(maps, (s.t1, s.t2), v, task.dwell)
                write_plan(Path(d) / f"{s.label}.json",
                           plan_dict(robot, task, maps.samples, sc, maps.rho_step, s.label))

    stage("schemes P1-P3 + export", export)
    return wall, cpu, ts, sel


def warm_up(robot) -> None:
    """Compile (or load) every kernel on a tiny task so no timing includes it."""
    tiny = task_from_dict({"name": "warm", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
                           "segments": [{"mass": 1.0, "points": 4}, {"mass": 2.5, "points": 4}],
                           "time": {"t_max": 4.0, "t_step": 1.0}, "planner": {"rho_step": 0.1}})
    for r in (robot, with_accel(robot, 1.0)):
        maps = build_maps(r, tiny, workers=1)
        ts = time_sets(maps, tiny, r.bases[r.active_base].rho_dot_max)
        solve(maps, (float(ts.t1[-1]), float(ts.t2[-1])), r.bases[r.active_base].rho_dot_max)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--accel-max", type=float, default=0.5, help="m/s^2, the bound of the second run")
    ap.add_argument("--repeat", type=int, default=2, help="alternating runs of each; the best is reported")
    a = ap.parse_args()
    base = default_robot()
    if math.isfinite(base.bases[base.active_base].accel_max):
        raise SystemExit("the default robot has a finite accel_max: the baseline must be the unbounded planner")
    task = dataclasses.replace(default_task(), rho_step=None)
    warm_up(base)
    runs = {"today (a_max = inf)": base, f"a_max = {a.accel_max:g} m/s^2": with_accel(base, a.accel_max)}
    best = {}
    for _ in range(max(1, a.repeat)):
        for name, robot in runs.items():
            wall, cpu, ts, sel = run(robot, task)
            if name not in best or sum(wall.values()) < sum(best[name][0].values()):
                best[name] = (wall, cpu, ts, sel)
    print(f"problem: {task.n_points} path points, rho_2 step h* (exact windows), t1, t2 in "
          f"{len(task.time_grid(0))} x {len(task.time_grid(1))} grid times; best of {max(1, a.repeat)} runs each")
    totals = {}
    for name, (wall, cpu, ts, sel) in best.items():
        totals[name] = sum(wall.values())
        print(f"{name}:")
        for k in wall:
            print(f"  {wall[k]:7.2f} s wall  {cpu[k]:7.2f} s CPU  {k}")
        print(f"  {totals[name]:7.2f} s wall  {sum(cpu.values()):7.2f} s CPU  TOTAL")
        print(f"  result: t1_min = {ts.t1_min:.1f} s, t2_min = {ts.t2_min:.1f} s, {int(ts.feasible.sum())} feasible "
              f"pairs; " + ", ".join(f"{s.label} ({s.t1:.1f}, {s.t2:.1f}) s f2 = {s.f2:.3f}" for s in sel))
    t0, t1 = totals.values()
    ratio = t1 / t0
    print(f"ratio (bounded / today), wall: {ratio:.2f}x (goal <= {GOAL_RATIO:g}x: "
          f"{'met' if ratio <= GOAL_RATIO else 'NOT met'})")


if __name__ == "__main__":
    main()
