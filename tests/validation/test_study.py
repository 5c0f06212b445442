"""Model-mismatch study (``validation.study``): seeded draws, the study file's one-line errors, the
calibration statistics on synthetic data with known probabilities, and a tiny real study end to end
through the campaign engine (``campaign.run_cases``, 2 workers), restarted from its cache."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from mcdpr_sim.robot import robot_from_dict, shipped_robot_names
from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.validation import calibration as C
from mcdpr_sim.validation import study as S
from mcdpr_sim.validation.cases import robot_named

STUDIES = Path(__file__).resolve().parents[2] / "scenarios" / "studies"

TINY = """
name = "tiny"
seed = {seed}
draws = 2
bins = 2
[[robots]]
name = "light_bases"
cables = "elastic"
[[robots]]
name = "asymmetric"
[perturb]
base_mass = {{dist = "normal", rel_sd = 0.03}}
cog_x = {{dist = "normal", sd = 0.01}}
contact_x = {{dist = "uniform", lo = -0.005, hi = 0.005}}
axial_stiffness = {{dist = "normal", rel_sd = 0.1}}
torque_max = {{dist = "uniform", rel = 0.03}}
"""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_study_files_load():
    for name in ("default", "large"):
        st = S.load_study(STUDIES / f"{name}.toml")
        assert st.n_cases >= 2 and st.perturb
    assert S.load_study(STUDIES / "large.toml").n_cases >= 2000        # the issue's >= 2,000-case study


@pytest.mark.parametrize("name", shipped_robot_names())
def test_robot_dict_round_trip(name):
    """The plant is rebuilt in a worker from its table: the table must give the very same robot."""
    r = robot_named(name)
    assert robot_from_dict(json.loads(json.dumps(S.robot_to_dict(r)))) == r


def test_draws_are_seeded(tmp_path):
    a = S.study_cases(S.load_study(_write(tmp_path, TINY.format(seed=3))))
    b = S.study_cases(S.load_study(_write(tmp_path, TINY.format(seed=3), "b.toml")))
    c = S.study_cases(S.load_study(_write(tmp_path, TINY.format(seed=4), "c.toml")))
    assert a == b                                           # same seed: identical draws (plants included)
    assert len(a) == len(c) == 4
    assert all(x.plant != y.plant and x.rho != y.rho for x, y in zip(a, c))      # another seed: other draws
    # The plant differs from the nominal robot, by the drawn amounts, and only where asked.
    plant = json.loads(a[0].plant)
    nominal = S.robot_to_dict(robot_named("light_bases"))
    assert plant["bases"][0]["mass"] != nominal["bases"][0]["mass"]
    assert plant["cable_model"] == "elastic" and "axial_stiffness" in plant["cables"][0]["winch"]
    assert "winch" not in json.loads(a[2].plant)["cables"][0]                  # ideal cables: no winch draws
    # A draw depends on its own seed (seed, robot, index) alone: more draws keep the first ones.
    more = S.study_cases(S.load_study(_write(tmp_path, TINY.format(seed=3).replace("draws = 2", "draws = 3"), "d.toml")))
    assert more[:2] == a[:2]


def test_case_key_changes_with_the_plant(tmp_path):
    import dataclasses

    from mcdpr_sim.validation.cases import case_key
    c = S.study_cases(S.load_study(_write(tmp_path, TINY.format(seed=3))))[0]
    plant = json.loads(c.plant)
    plant["bases"][0]["mass"] *= 1.01
    assert case_key(dataclasses.replace(c, plant=json.dumps(plant, sort_keys=True))) != case_key(c)


BAD = [
    ("seeed = 1", "seeed: unknown key; did you mean 'seed'?"),
    ("[perturb]\nbase_mas = {dist = \"normal\", rel_sd = 0.03}", "perturb.base_mas: unknown key"),
    ("[perturb]\nbase_mass = {dist = \"normal\", rel_sdd = 0.03}", "perturb.base_mass.rel_sdd: unknown key"),
    ("[perturb]\ncog_x = {dist = \"normal\", sd = -0.01}", "perturb.cog_x.sd: must be >= 0.0"),
    ("[perturb]\nbase_mass = {dist = \"uniform\", rel = 1.2}", "perturb.base_mass: uniform, rel = 1.2 can make a base mass"),
    ("[perturb]\nbase_mass = {dist = \"normal\", rel_sd = 0.3}", "perturb.base_mass: normal, rel_sd = 0.3 can make"),
    ("[perturb]\ncog_x = {dist = \"uniform\", lo = 0.01, hi = -0.01}", "perturb.cog_x.lo: lo = 0.01 > hi = -0.01"),
    ("[perturb]\ncog_x = {dist = \"normal\", sd = 0.2}", "perturb.cog_x: normal, sd = 0.2 can move the centre of gravity"),
    ("[perturb]\nfriction = {dist = \"gauss\", rel_sd = 0.1}", "perturb.friction.dist: unknown distribution 'gauss'"),
    ("[perturb]\nfriction = {dist = \"normal\", rel = 0.1}", "perturb.friction: a normal distribution takes"),
    ("fractions = [0.9, 0.8]", "fractions: [0.9, 0.8] is not within"),
]


@pytest.mark.parametrize("extra, message", BAD)
def test_bad_study_file_one_line_error(tmp_path, extra, message):
    head, _, rest = TINY.format(seed=1).partition("[[robots]]")
    text = (head + extra + "\n[[robots]]" + rest) if not extra.startswith("[perturb]") else (
        TINY.format(seed=1).split("[perturb]")[0] + extra + "\n")
    p = _write(tmp_path, text)
    with pytest.raises(S.StudyFileError) as exc:
        S.load_study(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(p)) and message in msg, msg


def test_unknown_robot_and_cli_exit_2(tmp_path, capsys):
    p = _write(tmp_path, TINY.format(seed=1).replace('name = "asymmetric"', 'name = "asymetric"'))
    with pytest.raises(S.StudyFileError, match=r"robots\[1\]\.name: unknown robot 'asymetric'; use one of"):
        S.load_study(p)
    # The subcommand as cli.py will wire it: one line on stderr, exit 2, nothing started.
    assert S.main([str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown robot 'asymetric'" in err
    assert not (tmp_path / "out").exists()
    ap = argparse.ArgumentParser()
    S.add_study_parser(ap.add_subparsers())
    args = ap.parse_args(["study", str(p), "--workers", "2", "--quick"])
    assert args.workers == 2 and args.quick         # args.fn: a light wrapper of S.cmd_study (validation.commands)
    with pytest.raises(InputError):
        args.fn(args)
    with pytest.raises(SystemExit):
        ap.parse_args(["study", str(p), "--workers", "0"])


# --------------------------------------------------------------------------- statistics


def test_clopper_pearson_known_values():
    lo, hi = C.clopper_pearson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** 0.1, rel=1e-9)      # closed form at k = 0
    lo, hi = C.clopper_pearson(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** 0.1, rel=1e-9)
    assert C.upper_bound(0, 299) <= 0.01 < C.upper_bound(0, 298)              # the 1 % / 95 % rule of three


def _synthetic(seed: int, n: int = 6000):
    """Margins U(0, 3); events with known probability 0.5, 0.1, 0 on [0, 1), [1, 2), [2, 3)."""
    rng = np.random.default_rng(seed)
    m = rng.uniform(0.0, 3.0, n)
    p = np.where(m < 1.0, 0.5, np.where(m < 2.0, 0.1, 0.0))
    return m, rng.uniform(size=n) < p, p


def test_calibration_recovers_known_probabilities():
    m, e, _ = _synthetic(0)
    cal = C.calibration(m, e, edges=[0.0, 1.0, 2.0, 3.0])
    assert cal.n.sum() == m.size
    for true, lo, hi in zip((0.5, 0.1, 0.0), cal.lo, cal.hi):
        assert lo <= true <= hi                                   # a 95 % band holds its truth (seeded draw)
    assert np.all(np.diff(cal.rate) <= 0) and C.monotone_within_band(cal)
    q = C.calibration(m, e, bins=6)                              # equal-count bins
    assert abs(int(q.n.max()) - int(q.n.min())) <= 1 and C.monotone_within_band(q)
    # Margin for 1 % risk: above m = 2 there are no events and ~2000 cases (> 299): found at ~2.
    r = C.margin_for_risk(m, e, risk=0.01)
    assert r["k"] == 0 or r["upper"] <= 0.01
    assert 1.9 < r["margin"] < 2.1 and r["n"] >= 299 and r["n_needed_zero_events"] == 299
    # Too few cases to show 1 %: no margin, said as None.
    assert C.margin_for_risk(m[:100], e[:100], risk=0.01)["margin"] is None


def test_monotone_check_flags_an_increasing_rate():
    m, e, _ = _synthetic(1)
    cal = C.calibration(-m, e, edges=[-3.0, -2.0, -1.0, 0.0])     # the same data, margin reversed
    assert not C.monotone_within_band(cal)


# --------------------------------------------------------------------------- end to end


def test_tiny_study_end_to_end(tmp_path):
    """Four real cases (two robots, ideal and elastic cables) on 2 workers; rerun from the cache."""
    p = _write(tmp_path, TINY.format(seed=5))
    out = tmp_path / "study"
    s = S.run_study(p, out, workers=2, progress=False)
    assert s["errors"] == 0, s["error_messages"]
    assert s["cases"] == 4 and s["simulated"] + s["skipped"] == 4
    assert s["workers"] == 2 and s["runtime_s"]["total"] > 0 and s["cache"]["recomputed"] == 4
    for f in ("report.md", "summary.json", "calibration.png", "calibration_mu.png", "calibration_by_robot.png",
              "onsets.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    text = (out / "report.md").read_text()
    assert "workers" in text and "Cost" in text and "{'" not in text
    res1 = {f.name: json.loads(f.read_text()) for f in (out / "cases").glob("*.json")}
    first = [r for r in res1.values() if "simulated" in r]
    assert first and all(r["predicted"]["mu_eval_N"] is not None and "distribution" in r["predicted"] for r in first)
    s2 = S.run_study(p, out, workers=2, progress=False)
    assert s2["cache"]["loaded"] == 4 and s2["cache"]["recomputed"] == 0
    assert s2["types"] == s["types"]
    # Same seed in a fresh folder: the same results, case by case (the simulation is deterministic).
    out3 = tmp_path / "again"
    S.run_study(p, out3, workers=1, progress=False)
    res3 = {f.name: json.loads(f.read_text()) for f in (out3 / "cases").glob("*.json")}
    assert res3.keys() == res1.keys()
    for k, r1 in res1.items():
        a, b = dict(r1), dict(res3[k])
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b, k


def test_friction_draws_only_where_a_base_has_friction(tmp_path):
    st = S.load_study(_write(tmp_path, TINY.format(seed=1).split("[perturb]")[0]
                             + '[perturb]\nfriction = {dist = "uniform", rel = 0.1}\n'))
    d = S.robot_to_dict(robot_named("light_bases"))
    d["bases"][0]["friction"] = 0.8                       # base mb1 on friction, mb2 held rigidly
    nominal = robot_from_dict(d)
    plant, draws = S.perturb_robot(nominal, st, "ideal", np.random.default_rng(0))
    assert 0.72 <= plant["bases"][0]["friction"] <= 0.88 and plant["bases"][0]["friction"] != 0.8
    assert "friction" not in plant["bases"][1] and len(draws["friction"]) == 1
    assert robot_from_dict(plant).bases[0].friction == plant["bases"][0]["friction"]


def test_engine_routes_registered_kinds(monkeypatch):
    """The bridge to the engine (``validation.kinds``): a registered kind reaches its own runner and
    check through ``campaign.run_case`` / ``check_result`` (the engine's registry, or the wrapper of an
    engine without one); installing twice changes nothing; other kinds keep the engine's dispatch."""
    from mcdpr_sim.validation import campaign, kinds
    if hasattr(campaign, "EXTRA_KINDS"):
        monkeypatch.setattr(campaign, "EXTRA_KINDS", dict(campaign.EXTRA_KINDS))
    monkeypatch.setattr(kinds, "KINDS", dict(kinds.KINDS))
    fake = type("Fake", (), {"kind": "fake-kind"})()
    kinds.register(kinds.CaseKind("fake-kind", type(fake), lambda c: {"routed": c.kind}, lambda r, c, k: r))
    kinds.install()
    assert campaign.run_case(fake) == {"routed": "fake-kind"}
    assert campaign.check_result({"x": 1}, fake, "k") == {"x": 1}
    assert S.KIND in kinds.KINDS
    with pytest.raises(AttributeError):             # another kind reaches the engine's own dispatch (a trajectory)
        campaign.run_case(type("Other", (), {"kind": "not-a-kind"})())


def test_point_mass_of_margins_gets_its_own_bin():
    """Half the samples on the distribution's 5 % target (with round-off noise): one bin holds them all."""
    rng = np.random.default_rng(2)
    m = np.concatenate([0.05 + rng.choice([0.0, -1.4e-16, 2e-17], 500), rng.uniform(0.0, 0.9, 500)])
    cal = C.calibration(m, rng.uniform(size=m.size) < 0.1, bins=6)
    atom = np.flatnonzero(np.isclose(cal.edges[:-1], 0.05) & np.isclose(cal.edges[1:], 0.05))
    assert atom.size == 1 and cal.n[atom[0]] == 500 and cal.n.sum() == 1000
