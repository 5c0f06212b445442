"""The paper case re-planned with the acceleration bound on friction-held bases and flown in
MuJoCo (issue 13, item 4): no events, foot forces within 0.5 % of the base weight of the dynamic
statics throughout, and the quasi-static prediction measurably worse (quick planner grids)."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_replanned_paper_plans_fly_on_friction_without_events(tmp_path):
    spec = importlib.util.spec_from_file_location("friction_plans", ROOT / "scenarios" / "friction_plans.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    summary = mod.main(["--quick", "--out", str(tmp_path)])
    assert summary["accel_max"] == 0.5 and summary["runs"]
    for label, r in summary["runs"].items():
        assert r["events"] == [] and r["stop"] == "completed", (label, r)
        assert r["dynamic"] <= mod.FOOT_TOL, (label, r["dynamic"])
        assert r["quasi_static"] > 5 * r["dynamic"]            # the d'Alembert force is what the statics need
    assert (tmp_path / "table.md").is_file()
