"""The price of realism: the paper case re-planned with an acceleration bound on the active base.

For each a_max (m/s^2) the planner (``planners.planner.plan_task``) solves the paper's
pick-and-place task on the friction-held FASTKIT (``scenarios/robots/planar_fastkit_friction.toml``:
mu_f = 0.5 on both bases, so the maps carry the sliding rows too) with that bound on base mb2:
the scheme is C1 with |rho_ddot| <= a_max (``planners.accel``) and the maps are the worst case
over base accelerations in [-a_max, a_max]. a_max = inf is the paper's quasi-static model (the
window DP, unchanged); the rigid-hold FASTKIT at inf is the paper case itself.

Writes ``renders/planner/accel_bound.md``: t1_min, t2_min, the fastest feasible pair (least
f1 = t1 + t2, then best f2), the most robust pair (best f2) and the feasible share of the (t1, t2) grid.
``--quick`` (10 mm grid) is a smoke run only: on it the acceleration comes in steps of
2 h / dt^2 ~ 0.5 m/s^2 at t = 10 s, so the bounded rows measure the grid, not the robot.

Run: ``.venv/bin/python scenarios/accel_bound_table.py [--quick] [--out FILE]``
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

from mcdpr_sim.robot import ROBOTS_DIR, default_robot, load_robot
from planners.maps import exact_rho_step
from planners.paper_case import QUICK_RHO_STEP, QUICK_T_STEP, fastest_pair
from planners.planner import PlanningError, plan_task
from planners.task import default_task

# Knobs.
ROBOT_FILE = ROBOTS_DIR / "planar_fastkit_friction.toml"
ACCEL_MAX = (math.inf, 2.0, 1.0, 0.5, 0.25)          # m/s^2
OUT = Path("renders/planner/accel_bound.md")


def with_accel(robot, accel_max: float):
    """The robot with its active base's accel_max replaced (m/s^2; inf: unbounded)."""
    bases = list(robot.bases)
    bases[robot.active_base] = dataclasses.replace(bases[robot.active_base], accel_max=accel_max)
    return dataclasses.replace(robot, bases=tuple(bases))


def row(robot, task, label: str) -> dict:
    """One line of the table: the planner's summary numbers for this robot (or why none)."""
    t0 = time.perf_counter()
    try:
        res = plan_task(robot, task)
    except PlanningError as exc:
        return {"label": label, "error": str(exc), "seconds": time.perf_counter() - t0}
    ts = res.time_sets
    p3 = next(s for s in res.selection if s.label == "P3")
    return {"label": label, "t1_min": ts.t1_min, "t2_min": ts.t2_min, "fastest": fastest_pair(ts),
            "robust": (p3.t1, p3.t2, p3.f2), "feasible": int(ts.feasible.sum()), "pairs": int(ts.feasible.size),
            "seconds": time.perf_counter() - t0}


def table(rows: list[dict], ref: dict) -> str:
    """Markdown table; the price of realism against the first row."""
    head = ("| robot, a_max (m/s^2) | t1_min (s) | t2_min (s) | fastest pair (t1, t2) s: f1 s, f2 | "
            "most robust (t1, t2) s: f2 | feasible pairs | f1 over the quasi-static (s) | plan time (s) |\n"
            "|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['label']} | - | - | no plan: {r['error']} | | | | {r['seconds']:.1f} |")
            continue
        f = r["fastest"]
        extra = f["f1_s"] - ref["fastest"]["f1_s"]
        lines.append(f"| {r['label']} | {r['t1_min']:.1f} | {r['t2_min']:.1f} | ({f['t1_s']:.1f}, {f['t2_s']:.1f}): "
                     f"{f['f1_s']:.1f}, {f['f2']:.2f} | ({r['robust'][0]:.1f}, {r['robust'][1]:.1f}): "
                     f"{r['robust'][2]:.2f} | {r['feasible']} / {r['pairs']} | {extra:+.1f} | {r['seconds']:.1f} |")
    return "\n".join(lines)


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse grids (10 mm, 0.5 s): a smoke run")
    ap.add_argument("--out", default=str(OUT), help=f"markdown file (default {OUT})")
    ap.add_argument("--refine", type=int, default=1,
                    help="rho_2 step h* / REFINE (exact windows for any power of 2; the bounded DP's speed and "
                         "acceleration steps shrink as h: its results converge from below)")
    a = ap.parse_args(argv)
    task = default_task()
    friction = load_robot(ROBOT_FILE)
    if a.quick:
        task = dataclasses.replace(task, rho_step=QUICK_RHO_STEP, t_step=QUICK_T_STEP)
    elif a.refine > 1:
        task = dataclasses.replace(task, rho_step=exact_rho_step(friction, task) / a.refine)
    rows = [row(default_robot(), task, "planar_fastkit (rigid hold), inf")]
    for A in ACCEL_MAX:
        rows.append(row(with_accel(friction, A), task, f"{friction.name}, {A:g}"))
    h = exact_rho_step(friction, task) if task.rho_step is None else task.rho_step
    grid = "quick grids (rho step 10 mm, t step 0.5 s)" if a.quick else \
        f"the rho_2 step h = {h * 1e3:.4f} mm (h* / {a.refine}, exact windows), t step 0.1 s"
    text = (f"# Paper case with an acceleration bound on base mb2\n\n"
            f"Task `{task.name}` on {grid}; robot `{ROBOT_FILE.name}` (mu_f = 0.5) with accel_max replaced per row. "
            "Base at rest at the start, the pick point and the end; |rho_dot| <= 0.2 m/s; maps: worst case over "
            "base accelerations in [-a_max, a_max]. The last columns: the fastest pair's f1 over the quasi-static "
            "row's (the price of realism) and the wall time of the plan.\n\n" + table(rows, rows[1]) + "\n")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return text


if __name__ == "__main__":
    main()
