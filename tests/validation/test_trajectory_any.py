"""Trajectory cases of the issue-17 robots (six_cables: three cables a base; two_active: both bases
driven) on tiny tasks: planned, exported under plans/<robot>/, simulated, and their results pass the
campaign's schema and consistency checks (``campaign.check_result``) with the margins compared."""

import numpy as np
import pytest

from mcdpr_sim.analytic import statics
from mcdpr_sim.validation import campaign, cases
from mcdpr_sim.validation.cases import robot_named
from mcdpr_sim.validation.tolerances import TOL
from mcdpr_sim.validation.trajectory import run_trajectory_case, trajectory_cases

# Tiny grids (a few seconds of planning): points per segment, t_step s, rho_step m (None: exact).
TINY = {"six_cables": ([[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]], 8, 0.5, 0.05),
        "two_active": ([[0.55, 0.80], [0.30, 1.20], [1.20, 0.80]], 5, 1.0, None)}


def _tiny_task(folder, name):
    points, n, t_step, rho_step = TINY[name]
    rho = f"rho_step = {rho_step}" if rho_step else 'rho_step = "exact"'
    text = f"""name = "tiny_{name}"
[path]
points = {points}
phi = 0.0
[[segments]]
mass = 1.0
points = {n}
[[segments]]
mass = 2.5
points = {n}
[time]
t_max = [6.0, 6.0]
t_step = {t_step}
[planner]
{rho}
"""
    path = folder / f"tiny_{name}.toml"
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def any_cases(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tasks")
    mp = pytest.MonkeyPatch()
    for name in TINY:
        mp.setitem(cases.TRAJECTORY_TASKS, name, _tiny_task(folder, name))
    try:
        out = trajectory_cases(tmp_path_factory.mktemp("plans"), quick=False, labels=("P1",), short_t2=(),
                               workers=1, robots=tuple(TINY))
    finally:
        mp.undo()
    return out


def test_plans_of_each_robot_lie_in_its_own_folder(any_cases):
    assert [(c.robot, c.label) for c in any_cases] == [("six_cables", "six_cables_P1"), ("two_active", "two_active_P1")]
    for c in any_cases:
        assert f"/{c.robot}/{c.label}.json" in c.plan_path and c.name == f"{c.robot}/plan/{c.label}"


@pytest.mark.parametrize("robot", list(TINY))
def test_trajectory_case_runs_and_its_margins_agree(any_cases, robot):
    (c,) = [x for x in any_cases if x.robot == robot]
    r = run_trajectory_case(c)
    key = cases.case_key(c)
    campaign.check_result({**r, "key": key}, c, key)               # the cache schema holds
    print(f"\n{c.name}: events {r['simulated']}, predicted {r['predicted']['t_mu']}, mu track "
          f"{r['mu_track_max_abs']}, points {r['mu_points_max_abs']}, tracking {r['tracking_error_max_m']:.3g} m")
    assert r["stop"]["reason"] == "completed" and not r["expect_events"]
    assert r["predicted"]["t_mu"] is None and np.isfinite(r["predicted"]["mu_min"])
    sim = r["simulated"]
    if robot == "two_active":                 # 150 kg bases: nothing binds, the margins track
        assert r["event_agree"] and sim["cause"] is None
        assert r["mu_track_max_abs"] <= TOL.mu_track_abs
        return
    # six_cables' 8 kg active base, planned quasi-statically (accel_max = inf), lifts a foot when its
    # reference starts at full speed: the d'Alembert force m a at the cog exceeds its ~1.4 N m tipping
    # margin. The plan's mu (a_b = 0) cannot see it, but the analytic tipping margin with the base's
    # measured inertia (series tip_analytic) is negative on that row before the onset: the physics
    # agrees with the analysis; the quasi-static plan is what disagrees (a finite accel_max removes it).
    if sim["cause"] is None:                  # no tip: then the margins must track, as two_active's
        assert r["event_agree"] and r["mu_track_max_abs"] <= TOL.mu_track_abs
    else:
        assert sim["cause"] == "tipping" and sim["subject"] == "mb2"
        row = [n for n in statics.base_row_names(robot_named(robot)) if "tipping" in n].index(sim["rows"][0])
        t, tip = np.array(r["series"]["t"]), np.array(r["series"]["tip_analytic"])
        assert tip[t <= sim["time"] + 0.02, row].min() < 0
