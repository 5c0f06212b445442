"""``python -m planners [--quick] [--out DIR] [--task FILE] [--no-convergence]``: the paper case."""

from __future__ import annotations

import argparse
import json
import sys

from tqdm import tqdm

from .paper_case import run_paper_case
from .planner import PlanningError
from .task import TaskFileError, load_task


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m planners", description=__doc__)
    ap.add_argument("--out", default="renders/planner", help="output folder (default renders/planner)")
    ap.add_argument("--quick", action="store_true", help="coarse grids for a fast smoke run")
    ap.add_argument("--task", default=None, help="task TOML (default scenarios/tasks/paper_pick_place.toml)")
    ap.add_argument("--no-convergence", action="store_true", help="skip the grid-convergence study")
    a = ap.parse_args(argv)
    try:
        task = load_task(a.task) if a.task else None
        bar = tqdm(desc="efficiency maps (configurations)", unit="cfg")
        summary = run_paper_case(a.out, quick=a.quick, task=task, progress=bar.update,
                                 convergence=False if a.no_convergence else None)
        bar.close()
    except (PlanningError, TaskFileError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sel = summary["selected"]
    print(f"robot {summary['robot']}, task {summary['task']}, rho_2 step {summary['rho_step_m'] * 1e3:.2f} mm, "
          f"time step {summary['t_step_s']} s")
    print(f"minimum feasible t1 = {summary['t1_min_s']:.1f} s, t2 = {summary['t2_min_s']:.1f} s "
          f"({summary['feasible_pairs']} of {summary['pairs']} pairs feasible)")
    for k, s in sel.items():
        print(f"{k}: t1 = {s['t1_s']:.1f} s, t2 = {s['t2_s']:.1f} s, f1 = {s['f1_s']:.1f} s, f2 = {s['f2']:.3f}; "
              f"rho_2 {s['beta_start_m']:.3f} -> {s['beta_pick_m']:.3f} (pick) -> {s['beta_end_m']:.3f} m; "
              f"plan {s['plan']}")
    for r in summary.get("convergence", []):
        print("grid", json.dumps(r))
    print("figures:", ", ".join(summary["figures"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
