"""Two-active-base planner (planners.two_bases): the 2-D window DP against brute force, the time
sets against whole-path solves, the plan file the simulator loads, and the loader's checks."""

import copy
import dataclasses
import itertools
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mcdpr_sim.robot import load_robot, robot_from_dict
from mcdpr_sim.robot.description import RobotFileError
from mcdpr_sim.sim.runner import load_checked_plan
from planners import _two_bases_kernels as k2
from planners.dp import optimal_path
from planners.export import write_plan
from planners.task import task_from_dict
from planners.two_bases import (
    TwoBasePlanningError,
    build_two_base_maps,
    check_two_base_plannable,
    optimal_path_2d,
    plan_dict_two,
    plan_two_bases,
    solve_two,
    step_windows,
)

HERE = Path(__file__).resolve().parents[2] / "scenarios" / "two_bases"
ROBOT_FILE = HERE.parent / "robots" / "two_active.toml"


def robot():
    return load_robot(ROBOT_FILE)


def tiny_task(**time):
    """Left pick, right place; 5 points per segment, 1 s time grid: h = 0.05 m, 31 x 59 cells."""
    return task_from_dict({
        "name": "tiny_two_bases", "path": {"points": [[0.55, 0.8], [0.3, 1.2], [1.2, 0.8]], "phi": 0.0},
        "segments": [{"name": "pick", "mass": 1.0, "points": 5}, {"name": "place", "mass": 2.5, "points": 5}],
        "time": {"law": "quintic", "sampling": "time", "t_max": [6.0, 6.0], "t_step": 1.0, "dwell": 0.0, **time},
    })


@pytest.fixture(scope="module")
def tiny():
    r, t = robot(), tiny_task()
    return r, t, plan_two_bases(r, t)


def _brute_force(g, w1, w2, start):
    """Best sum over every grid path respecting both windows (the definition)."""
    K, N1, N2 = g.shape
    cells = list(itertools.product(range(N1), range(N2)))
    best, arg = -np.inf, None
    for path in itertools.product(cells, repeat=K):
        if start is not None and path[0] != start:
            continue
        if any(abs(path[k][0] - path[k - 1][0]) > w1[k] or abs(path[k][1] - path[k - 1][1]) > w2[k]
               for k in range(1, K)):
            continue
        v = sum(g[k][path[k]] for k in range(K))
        if v > best:
            best, arg = v, path
    return best, arg


@pytest.mark.parametrize("seed", range(6))
def test_dp_optimum_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    K, N1, N2 = 4, 3, 3
    g = rng.normal(size=(K, N1, N2))
    g[rng.uniform(size=g.shape) < 0.3] = -np.inf
    w1, w2 = rng.integers(0, 2, K), rng.integers(0, 2, K)
    w1[0] = w2[0] = 0
    start = None if seed % 2 else (int(rng.integers(N1)), int(rng.integers(N2)))
    ref, _ = _brute_force(g, w1, w2, start)
    val, path = optimal_path_2d(g, w1, w2, start)
    if not np.isfinite(ref):
        assert val == -np.inf and (path == -1).all()
        return
    assert val == pytest.approx(ref, abs=1e-12)
    assert sum(g[k][tuple(path[k])] for k in range(K)) == pytest.approx(ref, abs=1e-12)
    d = np.abs(np.diff(path, axis=0))
    assert (d[:, 0] <= w1[1:]).all() and (d[:, 1] <= w2[1:]).all()
    if start is not None:
        assert tuple(path[0]) == start


def test_window_max_2d_is_the_rectangle_maximum():
    rng = np.random.default_rng(7)
    V = rng.normal(size=(9, 13))
    V[rng.uniform(size=V.shape) < 0.4] = -np.inf
    out, tmp = np.empty_like(V), np.empty_like(V)
    for w1, w2 in ((0, 0), (1, 2), (3, 0), (20, 20)):
        k2.window_max_2d(V, w1, w2, out, tmp)
        np.testing.assert_array_equal(out, k2.window_max_2d_reference(V, w1, w2))


def test_2d_dp_with_one_base_frozen_equals_the_1d_dp(tiny):
    """Base 1 pinned to its start cell: the 2-D DP is the one-base DP of planners.dp on that slice."""
    r, t, plan = tiny
    maps = plan.maps
    times = (4.0, 3.0)
    mu, nu = maps.at(times)
    from planners.dp import stage_weights
    g = np.where(nu >= 0, stage_weights(maps)[:, None, None] * mu, -np.inf)
    w1, w2 = step_windows(maps, (0.2, 0.2), times, 0.0)
    s1, s2 = maps.start
    pinned = np.full_like(g, -np.inf)
    pinned[:, s1] = g[:, s1]
    v2, p2 = optimal_path_2d(pinned, w1, w2, maps.start)
    v1, p1 = optimal_path(g[:, s1], w2, start=s2)
    assert v2 == pytest.approx(v1, abs=1e-9)
    if np.isfinite(v1):
        np.testing.assert_array_equal(p2[:, 1], p1)


def test_time_sets_match_whole_path_solves(tiny):
    r, t, plan = tiny
    ts = plan.time_sets
    assert ts.any_feasible
    for i, j in [(0, 0), (2, 3), (5, 5), (3, 1), (ts.t1.size - 1, 0)]:
        sc = solve_two(plan.maps, r, (ts.t1[i], ts.t2[j]), t.dwell)
        if np.isfinite(ts.f2[i, j]):
            assert sc.feasible and sc.f2 == pytest.approx(ts.f2[i, j], rel=1e-12)
        else:
            assert not sc.feasible and sc.reason


def test_plan_exports_loads_and_respects_both_speed_bounds(tiny, tmp_path):
    r, t, plan = tiny
    for label, sc in plan.schemes.items():
        d = plan_dict_two(r, t, plan.maps, sc, label)
        assert all(d["checks"].values()), d["checks"]
        path = write_plan(tmp_path / f"{label}.json", d)
        p = load_checked_plan(path, r)
        dt = np.diff(p.time)
        for j in r.active_bases:
            b = r.bases[j]
            assert (np.abs(np.diff(p.rho[:, j])) <= b.rho_dot_max * dt + 1e-9).all()
            assert p.rho[0, j] == b.rho
        assert np.ptp(p.rho[:, 0]) > 0 and np.ptp(p.rho[:, 1]) > 0          # both bases move
        assert np.all(np.asarray(d["points"]["mu"]) >= 0) and np.all(np.asarray(d["points"]["nu"]) >= 0)


def test_one_active_base_cannot_do_the_left_pick(tiny):
    """Same robot, mb1 held (the paper robot): the pick point is out of its workspace."""
    from planners.planner import PlanningError, plan_task
    r, t, plan = tiny
    b = r.bases[0]
    one = dataclasses.replace(r, bases=(dataclasses.replace(b, role="passive", rho_min=b.rho, rho_max=b.rho,
                                                            rho_dot_max=0.0, accel_max=0.0, drive_force_max=0.0),
                                        r.bases[1]))
    with pytest.raises(PlanningError, match="leaves the workspace"):
        plan_task(one, t, workers=1)
    assert np.isfinite(plan.time_sets.t1_min)


def test_planner_refuses_what_it_cannot_plan():
    from mcdpr_sim.robot import default_robot
    with pytest.raises(TwoBasePlanningError, match="needs exactly 2"):
        check_two_base_plannable(default_robot(), tiny_task())
    r = robot()
    fast = dataclasses.replace(r, bases=(dataclasses.replace(r.bases[0], accel_max=1.0), r.bases[1]))
    with pytest.raises(TwoBasePlanningError, match="accel_max"):
        build_two_base_maps(fast, tiny_task())
    with pytest.raises(TwoBasePlanningError, match="map cells"):
        check_two_base_plannable(r, tiny_task(t_step=0.01))


def test_loader_accepts_two_active_bases_and_refuses_overlapping_ranges():
    d = tomllib.loads(ROBOT_FILE.read_text())
    r = robot_from_dict(copy.deepcopy(d))
    assert r.active_bases == (0, 1)
    bad = copy.deepcopy(d)
    bad["bases"][0]["rho_max"] = 0.5                      # mb1 could run into mb2 (from 1.1 m)
    with pytest.raises(RobotFileError, match=r"bases\[0\]\.rho_max.*overlap within their bounds"):
        robot_from_dict(bad)
    bad = copy.deepcopy(d)
    bad["bases"][0]["rho_dot_max"] = 0.0
    with pytest.raises(RobotFileError, match="zero speed"):
        robot_from_dict(bad)
    with pytest.raises(RobotFileError, match="2 active bases"):
        r.active_base


def test_case_script_short_mode(tmp_path):
    """scenarios/two_bases_case.py in its smoke mode: table, figures, a simulated plan."""
    import os
    import subprocess
    import sys
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "MCDPR_SHORT": "1", "MCDPR_OUT": str(tmp_path), "MPLBACKEND": "Agg"}
    res = subprocess.run([sys.executable, str(root / "scenarios" / "two_bases_case.py")], cwd=root, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "one active base t1_min = none" in res.stdout and "stop: completed" in res.stdout
    out = tmp_path / "two_bases"
    for f in ("summary.md", "fig_mu_pick_tiny_left_pick.png", "fig_base_trajectories_tiny_left_pick.png",
              "fig_time_sets.png", "plans/tiny_left_pick/P1.json"):
        assert (out / f).is_file(), f


def test_mjcf_drives_both_active_bases():
    import mujoco

    from mcdpr_sim import mjcf
    from mcdpr_sim.mjcf.names import model_index
    r = robot()
    model = mjcf.build_model(r)
    idx = model_index(model, r)
    assert (idx.drive_actuator >= 0).all() and len(set(idx.drive_actuator.tolist())) == 2
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a)) for a in idx.drive_actuator}
    assert names == {mjcf.drive_actuator_name("mb1"), mjcf.drive_actuator_name("mb2")}
