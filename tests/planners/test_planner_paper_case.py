"""The paper case: a quick-mode smoke run (summary, figures, plan files) and its full-grid Pareto front."""

import json

import numpy as np

from mcdpr_sim.robot import default_robot
from planners.export import load_plan, plan_dict, write_plan
from planners.paper_case import run_paper_case
from planners.planner import plan_task
from planners.task import default_task


def test_quick_paper_case(tmp_path):
    s = run_paper_case(tmp_path, quick=True, convergence=False)
    assert 4.0 <= s["t1_min_s"] <= 8.0 and 0.5 <= s["t2_min_s"] <= 2.0     # coarse grid: near 6 s and 1 s
    assert set(s["selected"]) == {"P1", "P2", "P3"}
    for sel in s["selected"].values():
        assert sel["f2"] > 0 and sel["beta_start_m"] == 1.1
        load_plan(sel["plan"], default_robot())
    for f in s["figures"]:
        assert (tmp_path / f.split("/")[-1]).stat().st_size > 10_000
    assert json.loads((tmp_path / "summary.json").read_text())["task"] == "paper_pick_place"


def _grid_times(plan):
    """The grid times a plan file writes: segment times, total, f1 (s)."""
    return plan["times"]["segments"] + [plan["times"]["total"], plan["objectives"]["f1"]]


def test_paper_case_front_has_no_dominated_point(tmp_path):
    """Full paper grid (t_step 0.1 s, where k * 0.1 carries float noise): with f1 compared on the
    integer grid no front point dominates another, P1 is not dominated by any feasible pair, and
    the plan files write the grid times without noise (6.8, not 6.800000000000001)."""
    robot, task = default_robot(), default_task()
    res = plan_task(robot, task, workers=1)
    ts, fr = res.time_sets, res.front
    k = np.rint(ts.t1[fr.i1] / task.t_step) + np.rint(ts.t2[fr.i2] / task.t_step)   # f1 in grid steps
    o = fr.order
    for a in o:
        dominates = (k[o] <= k[a]) & (fr.f2[o] >= fr.f2[a]) & ((k[o] < k[a]) | (fr.f2[o] > fr.f2[a]))
        assert not dominates.any(), (ts.t1[fr.i1[a]], ts.t2[fr.i2[a]], fr.f2[a])
    p1 = res.selection[0]
    assert fr.f2[k == k[o[0]]].max() == p1.f2                      # best f2 at the least total time
    for s in res.selection:
        p = plan_dict(robot, task, res.maps.samples, res.schemes[s.label], res.maps.rho_step, s.label)
        path = write_plan(tmp_path / f"{s.label}.json", p)
        written = json.loads(path.read_text())
        for t in _grid_times(written):
            assert repr(t) == repr(round(t, 9)), (s.label, t)
        assert written["objectives"]["f1"] == s.f1
