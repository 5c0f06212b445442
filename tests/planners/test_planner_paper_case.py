"""Smoke run of the paper case in quick mode: summary, figures, plan files."""

import json

from mcdpr_sim.robot import default_robot
from planners.export import load_plan
from planners.paper_case import run_paper_case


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
