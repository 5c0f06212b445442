"""Design sweep (``validation.sweep``): the grid and the seeded Latin hypercube, the design robot,
the sweep file's one-line errors, and a tiny sweep (2 designs, quick planner grid) end to end on the
campaign engine with 2 workers: planner numbers, simulated events, table, report and figures."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import pytest

from mcdpr_sim.robot import robot_from_dict
from mcdpr_sim.validation import sweep as W
from mcdpr_sim.validation.cases import robot_named
from mcdpr_sim.validation.study import robot_to_dict

SWEEPS = Path(__file__).resolve().parents[2] / "scenarios" / "sweeps"


def _write(tmp_path: Path, text: str, name: str = "w.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_sweeps_and_grid():
    g = W.load_sweep(SWEEPS / "default.toml")
    assert g.method == "grid" and len(g.designs) == 4
    assert {dict(d)["base_mass"] for d in g.designs} == {150.0, 10.0}
    h = W.load_sweep(SWEEPS / "lhs.toml")
    assert h.method == "lhs" and len(h.designs) == 12


def test_lhs_is_seeded_and_stratified(tmp_path):
    text = ('method = "lhs"\ndesigns = 5\nseed = {s}\n[parameters]\nbase_mass = {{lo = 20.0, hi = 150.0}}\n'
            'tau_max = {{lo = 40.0, hi = 60.0}}\n')
    a = W.load_sweep(_write(tmp_path, text.format(s=1), "a.toml")).designs
    b = W.load_sweep(_write(tmp_path, text.format(s=1), "b.toml")).designs
    c = W.load_sweep(_write(tmp_path, text.format(s=2), "c.toml")).designs
    assert a == b and a != c
    m = sorted(dict(d)["base_mass"] for d in a)
    # Latin hypercube: one design in each of the 5 equal strata of [20, 150] kg.
    assert [int((x - 20.0) / 26.0) for x in m] == [0, 1, 2, 3, 4]


def test_design_robot_applies_every_parameter():
    base = robot_to_dict(robot_named("planar_fastkit"))
    d = W.design_robot(base, {"base_mass": 40.0, "exit_upper_y": 2.2, "exit_lower_y": 0.6, "foot_span": 0.5,
                              "tau_max": 60.0})
    r = robot_from_dict(d)
    for b in r.bases:
        assert b.mass == 40.0 and max(e[1] for e in b.exits.values()) == 2.2
        assert min(e[1] for e in b.exits.values()) == 0.6
        xs = [c[0] for c in b.contacts]
        assert max(xs) - min(xs) == pytest.approx(0.5, abs=1e-12)
    assert all(c.tau_max == 60.0 for c in r.cables)
    assert base == robot_to_dict(robot_named("planar_fastkit"))          # the base table is not changed


@pytest.mark.parametrize("text, message", [
    ("metod = \"grid\"\n[parameters]\nbase_mass = {values = [1.0]}", "metod: unknown key; did you mean 'method'?"),
    ("[parameters]\nbase_mas = {values = [1.0]}", "parameters.base_mas: unknown key"),
    ("[parameters]\nbase_mass = {lo = 150.0, hi = 20.0}", "parameters.base_mass.lo: lo = 150 > hi = 20"),
    ("[parameters]\ntau_max = {values = [-5.0]}", "parameters.tau_max.values[0]: must be > 0.0"),
    ("robot = \"fastkit\"\n[parameters]\nbase_mass = {values = [1.0]}", "robot: unknown robot 'fastkit'"),
    ("robot = \"two_active\"\n[parameters]\nbase_mass = {values = [1.0]}",
     "robot: robot 'two_active' has 2 active bases but a sweep plans with one"),
    ("method = \"lhs\"\n[parameters]\nbase_mass = {values = [1.0]}", "parameters.base_mass: values is for a grid"),
    ("[parameters]", "parameters: no parameter to sweep"),
])
def test_bad_sweep_file_one_line_error(tmp_path, text, message):
    p = _write(tmp_path, text + "\n")
    with pytest.raises(W.SweepFileError) as exc:
        W.load_sweep(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(p)) and message in msg, msg


def test_tiny_sweep_end_to_end(tmp_path, capsys):
    """Two designs (150 kg and 40 kg bases) on the quick grid, planner and P1 simulated, 2 workers."""
    p = _write(tmp_path, 'name = "tiny"\n[parameters]\nbase_mass = {values = [150.0, 40.0]}\n')
    out = tmp_path / "sweep"
    ap = argparse.ArgumentParser()
    W.add_sweep_parser(ap.add_subparsers())
    args = ap.parse_args(["sweep", str(p), "--out", str(out), "--workers", "2"])
    assert args.fn(args) == 0
    assert "2 designs on 2 workers" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["designs"] == 2 and s["workers"] == 2 and s["cache"]["recomputed"] == 2
    assert not [r["reason"] for r in s["rows"] if r["reason"]]
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [float(r["base_mass"]) for r in rows] == [150.0, 40.0]
    for r in rows:
        # The paper case's segment times on this grid (t step 0.5 s): t1_min 5.0 s, t2_min 1.0 s.
        assert float(r["t1_min_s"]) == pytest.approx(5.0) and float(r["t2_min_s"]) == pytest.approx(1.0)
        assert float(r["best_f2"]) > 0 and r["sim_plan"] == "P1" and r["stop"] == "completed"
        assert int(r["sim_events"]) >= 0
    for f in ("report.md", "sweep_times.png", "sweep_f2.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0
    assert "workers" in (out / "report.md").read_text()
    s2 = W.run_sweep(p, out, workers=2, progress=False)
    assert s2["cache"]["loaded"] == 2 and s2["rows"] == s["rows"]


def test_cli_bad_file_exit_2(tmp_path, capsys):
    p = _write(tmp_path, "[parameters]\nbase_mass = {lo = 1.0}\n")
    assert W.main([str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "parameters.base_mass.hi: missing" in err
    assert not (tmp_path / "o").exists()
