"""The paper case on friction-held bases: re-planned with the acceleration bound, flown in MuJoCo.

The paper's pick-and-place task on ``planar_fastkit_friction.toml`` (mu_f = 0.5 on both bases,
accel_max = 0.5 m/s^2 on mb2, drive force limit 300 N): the planner's maps carry the sliding rows
and the worst base acceleration in [-a_max, a_max] (``planners.accel``); each selected plan (P1-P3)
is simulated with the bases held by friction alone (the passive base's locked wheels, the
active base's wheel drive, ``sim.runner``) and its extreme-foot normal forces are compared
with the dynamic statics at every step, the base's start and stop included
(``validation.base_dynamics.plan_foot_forces``).

Writes ``renders/friction_plans/`` (the planner's outputs, ``summary.json`` and ``table.md``).
Run: ``.venv/bin/python scenarios/friction_plans.py [--quick]`` (quick: the planner's coarse grids).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from mcdpr_sim.robot import ROBOTS_DIR, load_robot
from mcdpr_sim.validation.base_dynamics import plan_foot_forces
from planners.paper_case import run_paper_case
from planners.task import default_task

ROBOT_FILE = ROBOTS_DIR / "planar_fastkit_friction.toml"
OUT = Path("renders/friction_plans")
#: Foot forces within this fraction of the base weight of the dynamic statics (the issue's bound).
FOOT_TOL = 0.005


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the planner's coarse grids (a smoke run)")
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    out = Path(a.out)
    robot = load_robot(ROBOT_FILE)
    task = dataclasses.replace(default_task(), robot=str(ROBOT_FILE))
    t0 = time.perf_counter()
    plan = run_paper_case(out, quick=a.quick, task=task, convergence=False)
    t_plan = time.perf_counter() - t0
    runs = {}
    for label, sel in plan["selected"].items():
        t0 = time.perf_counter()
        r = plan_foot_forces(robot, sel["plan"])
        r.update(t1_s=sel["t1_s"], t2_s=sel["t2_s"], seconds=time.perf_counter() - t0)
        runs[label] = r
    summary = {"robot": robot.name, "accel_max": robot.bases[robot.active_base].accel_max,
               "t1_min_s": plan["t1_min_s"], "t2_min_s": plan["t2_min_s"], "fastest_pair": plan["fastest_pair"],
               "plan_seconds": t_plan, "runs": runs, "foot_tol": FOOT_TOL}
    lines = ["| plan | t1, t2 (s) | events | max base accel (m/s^2) | foot forces vs dynamic statics | "
             "vs quasi-static | with the planned accel | tracking (mm) |", "|---|---|---|---|---|---|---|---|"]
    for label, r in runs.items():
        lines.append(f"| {label} | {r['t1_s']:g}, {r['t2_s']:g} | {', '.join(r['events']) or 'none'} | "
                     f"{r['max_accel_measured']:.2f} | {100 * r['dynamic']:.3f} % | {100 * r['quasi_static']:.3f} % | "
                     f"{100 * r['planned']:.3f} % | {1e3 * r['tracking_error_max_m']:.2f} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "summary_friction.json").write_text(json.dumps(summary, indent=1))
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
