"""Exported plans: bounds, start, speed bound, exact mu/nu >= 0 along the plan, robot check."""

import dataclasses
import json

import numpy as np
import pytest

from mcdpr_sim.analytic.ats import twist_margin
from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.robot import default_robot
from planners.export import PlanFileError, check_robot, load_plan, plan_dict, write_plan
from planners.planner import plan_task
from planners.task import task_from_dict

ROBOT = default_robot()
#: Margins are recomputed from the same analytic half-spaces: rounding only.
MARGIN_TOL = 1e-9


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    task = task_from_dict({
        "name": "small", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
        "segments": [{"mass": 1.0, "points": 12}, {"mass": 2.5, "points": 12}],
        "time": {"t_max": 10.0, "t_step": 0.5}, "planner": {"rho_step": 0.01}})
    res = plan_task(ROBOT, task, workers=1)
    out = tmp_path_factory.mktemp("plans")
    paths = {}
    for s in res.selection:
        p = plan_dict(ROBOT, task, res.maps.samples, res.schemes[s.label], res.maps.rho_step, s.label)
        paths[s.label] = write_plan(out / f"{s.label}.json", p)
    return task, res, paths


def test_every_exported_scheme_respects_bounds_start_and_speed(planned):
    task, res, paths = planned
    b = ROBOT.bases[ROBOT.active_base]
    assert len(paths) == 3
    for path in paths.values():
        p = load_plan(path, ROBOT)
        beta = np.array(p["points"]["beta"])
        dt = np.array(p["points"]["dt"])
        assert beta[0] == b.rho_min                                  # undeployed start (Eq. 41)
        assert np.all((beta >= b.rho_min) & (beta <= b.rho_max))     # Eq. 39
        assert np.all(np.abs(np.diff(beta)) <= b.rho_dot_max * dt[1:] + 1e-12)   # Eq. 40 at every step
        rho = np.array(p["points"]["rho"])
        assert np.all(rho[:, 0] == ROBOT.bases[0].rho)              # passive base still (Eq. 37)
        assert all(p["checks"].values())


def test_exact_margins_along_exported_plans_are_nonnegative(planned):
    _, _, paths = planned
    for path in paths.values():
        p = load_plan(path)
        pts = p["points"]
        rho, pose = np.array(pts["rho"]), np.array(pts["pose"])
        mu = capacity_margin(ROBOT, rho, pose, np.array(pts["wrench"])).mu
        nu = twist_margin(ROBOT, rho, pose, np.array(pts["velocity"]))
        assert np.all(mu >= -MARGIN_TOL) and np.all(nu >= -MARGIN_TOL)
        assert np.allclose(mu, pts["mu"], atol=1e-9) and np.allclose(nu, pts["nu"], atol=1e-9)
        # f2 of Eq. 35 from the exported margins.
        seg, mass = np.array(pts["segment"]), np.array(pts["mass"])
        f2 = sum(mass[seg == s][0] * np.mean(mu[seg == s]) for s in np.unique(seg))
        assert f2 == pytest.approx(p["objectives"]["f2"], rel=1e-9)


def test_plan_is_self_describing_and_rejects_another_robot(planned, tmp_path):
    _, _, paths = planned
    p = json.loads(paths["P1"].read_text())
    assert p["schema"] == "mcdpr-sim/plan" and p["schema_version"] == 1
    assert p["robot"]["name"] == ROBOT.name and len(p["robot"]["file_sha256"]) == 64
    other = dataclasses.replace(ROBOT, bases=(dataclasses.replace(ROBOT.bases[0], mass=50.0),) + ROBOT.bases[1:])
    with pytest.raises(PlanFileError, match="made for robot"):
        check_robot(p, other)
    with pytest.raises(PlanFileError, match="made for robot"):
        load_plan(paths["P1"], other)
    p["schema_version"] = 99
    bad = tmp_path / "v99.json"
    bad.write_text(json.dumps(p))
    with pytest.raises(PlanFileError, match="schema_version"):
        load_plan(bad)


def test_infeasible_scheme_is_not_exported(planned):
    task, res, _ = planned
    from planners.dp import solve
    sc = solve(res.maps, (0.5, 0.5), ROBOT.bases[1].rho_dot_max)
    assert not sc.feasible and "path point k=" in sc.reason
    with pytest.raises(ValueError, match="no plan to export"):
        plan_dict(ROBOT, task, res.maps.samples, sc, res.maps.rho_step)


def test_plan_file_times_carry_no_float_noise(planned, tmp_path):
    """Grid times k * 0.1 s are 6.800000000000001 as floats: the plan writes 6.8 (and f1, total alike)."""
    task, res, _ = planned
    from planners.dp import solve
    times = (0.1 * 68, 0.1 * 9)
    assert repr(times[0]) == "6.800000000000001"                      # the noise this guards against
    sc = solve(res.maps, times, ROBOT.bases[ROBOT.active_base].rho_dot_max, task.dwell)
    assert sc.feasible
    path = write_plan(tmp_path / "noisy.json", plan_dict(ROBOT, task, res.maps.samples, sc, res.maps.rho_step))
    p = json.loads(path.read_text())
    assert p["times"]["segments"] == [6.8, 0.9] and p["times"]["total"] == 7.7 and p["objectives"]["f1"] == 7.7
    head = path.read_text().split('"points"')[0]                       # everything but the per-point lists
    assert "00000000" not in head and "99999999" not in head


def test_concurrent_plan_writes_never_collide(tmp_path):
    """write_plan used one fixed temp name: concurrent writers of one plan failed (25 of 600)."""
    from concurrent.futures import ThreadPoolExecutor

    from planners.export import write_plan

    path = tmp_path / "plans" / "P1.json"
    plans = [{"schema": "x", "i": i} for i in range(200)]
    with ThreadPoolExecutor(8) as pool:
        list(pool.map(lambda p: write_plan(path, p), plans))
    assert json.loads(path.read_text())["i"] in range(200)
    assert list(path.parent.iterdir()) == [path]          # no temporary file left behind
