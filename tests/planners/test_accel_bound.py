"""Acceleration bound on the active base (planners.accel): DP vs brute force, exact feasibility of
the plans at every step, worst-case maps, a_max = inf unchanged, bad input."""

import dataclasses
import math

import numpy as np
import pytest

from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.robot import ROBOTS_DIR, default_robot, load_robot
from mcdpr_sim.robot.errors import InputError
from planners.accel import (
    PathLevels,
    optimal_path_accel,
    path_levels,
    segment_values_accel,
    segment_values_accel_reference,
    solve_accel,
)
from planners.dp import solve, stage_weights
from planners.export import check_base_motion, plan_dict
from planners.maps import build_maps
from planners.planner import PlanningError, plan_task
from planners.task import TaskFileError, default_task, task_from_dict
from planners.timesets import time_sets

ROBOT = default_robot()
J = ROBOT.active_base
V = ROBOT.bases[J].rho_dot_max


def with_accel(robot, accel_max):
    bases = list(robot.bases)
    bases[robot.active_base] = dataclasses.replace(bases[robot.active_base], accel_max=accel_max)
    return dataclasses.replace(robot, bases=tuple(bases))


def small_task(points=6, t_step=1.0, rho_step=0.05, t_max=10.0, mass=(1.0, 2.5), dwell=0.0, sampling="time"):
    return task_from_dict({
        "name": "small", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
        "segments": [{"mass": mass[0], "points": points}, {"mass": mass[1], "points": points}],
        "time": {"t_max": t_max, "t_step": t_step, "dwell": dwell, "sampling": sampling},
        "planner": {"rho_step": rho_step}})


@pytest.fixture(scope="module")
def small_maps():
    """Maps of a small task for a = 0.05 m/s^2: on its 50 mm grid the levels (speed 4, change 0..2 per
    point) exercise ramps, cruise and the van Herk window (cells 59, points 6 per segment)."""
    task = small_task()
    return task, build_maps(with_accel(ROBOT, 0.05), task, workers=1)


# --------------------------------------------------------------------------- DP = brute force


def brute_accel(g, lv, start=0):
    """Best sum over every level sequence: j_0 = 0, |j_k| <= jm_k, |j_k - j_{k-1}| <= ca_k, cell step
    j_{k-1} + j_k (a rest interval: same cell, level 0), cells on the grid (exhaustive)."""
    K, N = g.shape
    best = -np.inf

    def go(k, i, j, acc):
        nonlocal best
        if k == K:
            if j == 0:
                best = max(best, acc)
            return
        if lv.rest_in[k]:
            cand = [(i, 0)] if j == 0 else []
        else:
            cand = [(i + j + j2, j2) for j2 in range(-lv.jm[k], lv.jm[k] + 1) if abs(j2 - j) <= lv.ca[k]]
        for i2, j2 in cand:
            if 0 <= i2 < N and np.isfinite(g[k, i2]):
                go(k + 1, i2, j2, acc + g[k, i2])

    if np.isfinite(g[0, start]):
        go(1, start, 0, g[0, start])
    return best


def random_levels(rng, K, cv, ca, junction):
    rest_in = np.zeros(K, bool)
    ends = [0, K - 1]
    if junction:
        rest_in[junction] = True
        ends += [junction - 1, junction]
    first, jm = 0, np.zeros(K, np.int64)
    for seg_end in ([junction - 1, K - 1] if junction else [K - 1]):
        p = np.arange(seg_end - first + 1)
        jm[first: seg_end + 1] = np.minimum(cv, np.minimum(ca * p, ca * (seg_end - first - p)))
        first = seg_end + 1
    return PathLevels(dt=np.ones(K), quantum=np.ones(K), jm=jm, ca=np.full(K, ca, np.int64), rest_in=rest_in,
                      JM=int(jm.max()))


@pytest.mark.parametrize("cv, ca, junction", [(2, 1, 0), (2, 2, 0), (3, 1, 4), (2, 4, 3), (1, 0, 0), (3, 2, 4)])
def test_optimal_path_accel_matches_brute_force(cv, ca, junction):
    rng = np.random.default_rng(10 * cv + ca)
    n_found = 0
    for _ in range(12):
        K, N = 7, 9
        g = rng.normal(size=(K, N))
        g[rng.random((K, N)) < 0.2] = -np.inf
        g[0, 0] = abs(rng.normal())                       # the start cell is feasible
        lv = random_levels(rng, K, cv, ca, junction)
        val, cells, levels = optimal_path_accel(g, lv, start=0)
        ref = brute_accel(g, lv)
        if not np.isfinite(ref):
            assert val == -np.inf and (cells == -1).all()
            continue
        n_found += 1
        assert val == pytest.approx(ref, rel=1e-12, abs=1e-12)
        # The returned path is one the brute force admits, and its value is the sum of its stages.
        assert cells[0] == 0 and levels[0] == 0 and levels[-1] == 0
        for k in range(1, K):
            if lv.rest_in[k]:
                assert cells[k] == cells[k - 1] and levels[k] == levels[k - 1] == 0
            else:
                assert cells[k] - cells[k - 1] == levels[k - 1] + levels[k]
                assert abs(levels[k]) <= lv.jm[k] and abs(levels[k] - levels[k - 1]) <= lv.ca[k]
        assert sum(g[k, cells[k]] for k in range(K)) == pytest.approx(val, rel=1e-12)
    assert n_found >= 3


def test_solve_on_real_maps_matches_brute_force(small_maps):
    _, maps = small_maps
    for times in [(10.0, 10.0), (8.0, 4.0), (9.0, 6.0)]:
        sc = solve(maps, times, V)
        mu, nu = maps.at(times)
        g = np.where(nu >= 0, stage_weights(maps)[:, None] * mu, -np.inf)
        ref = brute_accel(g, path_levels(maps, times, V, maps.accel_max))
        assert sc.feasible == np.isfinite(ref)
        if sc.feasible:
            assert sc.f2 == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("seg, forward, start", [(0, True, True), (1, False, False), (0, False, False)])
def test_segment_pass_kernel_is_the_reference(small_maps, seg, forward, start):
    task, maps = small_maps
    T = task.time_grid(seg)
    V_k = segment_values_accel(maps, seg, T, V, maps.accel_max, forward=forward, start=start)
    V_r = segment_values_accel_reference(maps, seg, T, V, maps.accel_max, forward=forward, start=start)
    assert np.isfinite(V_r).any()
    assert np.array_equal(V_k, V_r)                      # bit-identical: same sums, exact maxima
    # Pruned to the cells a junction needs: exact there.
    lo, hi = 20, 30
    V_n = segment_values_accel(maps, seg, T, V, maps.accel_max, forward=forward, start=start, need=(lo, hi))
    assert np.array_equal(V_n[:, lo: hi + 1], V_r[:, lo: hi + 1])


def test_time_sets_agree_with_the_schemes(small_maps):
    task, maps = small_maps
    ts = time_sets(maps, task, V)
    assert ts.feasible.any()
    for i, j in zip(*np.nonzero(ts.feasible)):
        if (i + j) % 7:
            continue
        sc = solve(maps, (ts.t1[i], ts.t2[j]), V)
        assert sc.feasible and sc.f2 == pytest.approx(ts.f2[i, j], rel=1e-12)
    for i, j in zip(*np.nonzero(~ts.feasible)):
        if (i + j) % 5 == 0:
            assert not solve(maps, (ts.t1[i], ts.t2[j]), V).feasible


def test_bound_only_restricts(small_maps):
    """Every bounded scheme is a speed-bounded one with smaller margins: f2 <= the window DP's."""
    task, maps = small_maps
    free = build_maps(ROBOT, task, workers=1)
    ts_a, ts_0 = time_sets(maps, task, V), time_sets(free, task, V)
    assert not (ts_a.feasible & ~ts_0.feasible).any()
    both = ts_a.feasible
    assert (ts_a.f2[both] <= ts_0.f2[both] + 1e-12).all()


# --------------------------------------------------------------------------- exact feasibility of the plans


@pytest.mark.parametrize("accel_max", [0.05, 0.2, 1.0])
def test_plans_respect_the_bound_at_every_step(accel_max):
    robot = with_accel(ROBOT, accel_max)
    task = small_task(points=8, rho_step=0.02)
    res = plan_task(robot, task, workers=1)
    assert res.selection
    for s in res.selection:
        sc = res.schemes[s.label]
        p = plan_dict(robot, task, res.maps.samples, sc, res.maps.rho_step, s.label)
        assert all(p["checks"].values()), p["checks"]
        assert p["base_motion"]["accel_max"] == accel_max
        # Re-derive the motion from the plan alone: knots, speeds, constant acceleration per interval.
        beta = np.array(p["points"]["beta"])
        u = np.array(p["points"]["beta_dot"])
        dt = np.array(p["points"]["dt"])
        seg = np.array(p["points"]["segment"])
        moving = (dt > 0) & (np.diff(seg, prepend=seg[0]) == 0)
        k = np.flatnonzero(moving)
        a = (u[k] - u[k - 1]) / dt[k]
        assert np.all(np.abs(a) <= accel_max * (1 + 1e-9))
        assert np.all(np.abs(u) <= V * (1 + 1e-9))
        assert np.allclose(beta[k] - beta[k - 1], 0.5 * (u[k] + u[k - 1]) * dt[k], rtol=0, atol=1e-12)
        assert np.allclose(np.array(p["points"]["beta_ddot"])[k], a, rtol=1e-12, atol=1e-12)
        junction = int(np.flatnonzero(np.diff(seg))[0])
        assert u[0] == u[-1] == u[junction] == u[junction + 1] == 0.0       # rest: start, pick, end
        assert beta[junction] == beta[junction + 1]
        assert sc.beta[0] == robot.bases[J].rho_min


def test_check_base_motion_catches_violations():
    dt = np.array([0.0, 1.0, 1.0, 1.0])
    rest = np.zeros(4, bool)
    ok = check_base_motion([0.0, 0.05, 0.15, 0.2], [0.0, 0.1, 0.1, 0.0], dt, rest, 0.2, 0.1)
    assert ok["accel_ok"] and ok["c1_ok"] and ok["rest_ok"] and ok["max_accel"] == pytest.approx(0.1)
    fast = check_base_motion([0.0, 0.05, 0.15, 0.2], [0.0, 0.1, 0.1, 0.0], dt, rest, 0.2, 0.09)
    assert not fast["accel_ok"]
    jump = check_base_motion([0.0, 0.06, 0.16, 0.21], [0.0, 0.1, 0.1, 0.0], dt, rest, 0.2, 0.1)
    assert not jump["c1_ok"]                                      # points off the quadratic pieces
    moving_end = check_base_motion([0.0, 0.05, 0.15, 0.25], [0.0, 0.1, 0.1, 0.1], dt, rest, 0.2, 0.1)
    assert not moving_end["rest_ok"]


def test_check_base_motion_at_the_boundary():
    """|a| = a_max exactly passes: the tolerance (export.ACCEL_RTOL) is relative rounding slack."""
    dt = np.array([0.0, 1.0, 1.0])
    c = check_base_motion([0.0, 0.05, 0.1], [0.0, 0.1, 0.0], dt, np.zeros(3, bool), 0.2, 0.1)
    assert c["accel_ok"] and c["max_accel"] == 0.1


# --------------------------------------------------------------------------- maps at the scheme's accelerations


def test_maps_are_the_worst_case_over_the_acceleration_interval():
    """Light friction-held bases (sliding and tipping bind): each map cell's mu equals
    min(mu(+A), mu(-A)) of the analytic capacity margin with the d'Alembert force, and it is
    below the quasi-static one somewhere."""
    robot = load_robot(ROBOTS_DIR / "light_bases_friction.toml")
    A = robot.bases[robot.active_base].accel_max
    task = small_task(points=5, rho_step=0.2, mass=(1.0, 1.0))
    maps = build_maps(robot, task, reachable=False, workers=1)
    static = build_maps(with_accel(robot, math.inf), task, reachable=False, workers=1)
    assert maps.accel_max == A and math.isinf(static.accel_max)
    T = (6.0, 6.0)
    mu, _ = maps.at(T)
    mu0, _ = static.at(T)
    from planners.trajectory import trajectory
    w = trajectory(maps.samples, T).wrench
    rng = np.random.default_rng(3)
    ks = rng.integers(0, maps.samples.n_points, 40)
    rs = rng.integers(0, len(maps.rho_grid), 40)
    n_pos = 0
    for k, r in zip(ks, rs):
        rho = maps.rho_fixed.copy()
        rho[maps.active] = maps.rho_grid[r]
        acc = np.zeros_like(rho)
        acc[maps.active] = A
        m = min(capacity_margin(robot, rho, maps.samples.pose[k], w[k], base_accel=s * acc).mu for s in (1, -1))
        m = float(np.asarray(m))
        if m >= 0:
            n_pos += 1
            assert mu[k, r] == pytest.approx(m, rel=1e-9, abs=1e-9)
        else:
            assert mu[k, r] == -np.inf
    assert n_pos >= 5
    both = np.isfinite(mu)
    assert (mu[both] <= mu0[both] + 1e-9).all() and (mu[both] < mu0[both] - 1e-6).any()


# --------------------------------------------------------------------------- a_max = inf: unchanged


def test_unbounded_robot_is_the_window_dp(small_maps):
    task, _ = small_maps
    a = build_maps(ROBOT, task, workers=1)
    b = build_maps(with_accel(ROBOT, math.inf), task, workers=1)
    ta, tb = time_sets(a, task, V), time_sets(b, task, V)
    assert math.isinf(a.accel_max) and np.array_equal(ta.f2, tb.f2)
    assert solve(a, (10.0, 10.0), V).beta_dot is None


def test_paper_case_unbounded_is_unchanged():
    """Full paper grid with a_max = inf: the values of the planner before the acceleration bound
    (bit-identical: same operations; t1_min 5.0 s, t2_min 0.9 s, P1-P3 f2 to the last digit)."""
    res = plan_task(ROBOT, default_task(), workers=2)
    ts = res.time_sets
    assert (ts.t1_min, ts.t2_min) == (5.0, 0.9)
    got = {s.label: (round(s.t1, 9), round(s.t2, 9), s.f2) for s in res.selection}
    assert got == {"P1": (5.3, 0.9, 17.094675709523976), "P2": (6.8, 0.9, 31.320069777392938),
                   "P3": (10.0, 0.9, 34.21016730695521)}


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_nonpositive_accel_max_is_refused(bad):
    with pytest.raises(InputError, match=r"accel_max.*> 0 m/s\^2"):
        plan_task(with_accel(ROBOT, bad), small_task())


def test_loader_refuses_nonpositive_accel_max(tmp_path):
    text = (ROBOTS_DIR / "planar_fastkit.toml").read_text().replace(
        'rho_dot_max = 0.2', 'rho_dot_max = 0.2\naccel_max = -0.5', 1)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError, match=r"accel_max"):
        load_robot(f)


def test_path_sampling_is_refused_with_a_bound():
    with pytest.raises(TaskFileError, match=r"time.sampling"):
        plan_task(with_accel(ROBOT, 0.5), small_task(sampling="path"))


def test_impossible_bound_is_a_clear_planning_error():
    """The base must move about 0.85 m from rho_min before the pick; at 1e-3 m/s^2 it cannot move a
    cell of this grid in any segment time: one line naming the point, the reach and a_max."""
    with pytest.raises(PlanningError) as e:
        plan_task(with_accel(ROBOT, 1e-3), small_task())
    msg = str(e.value)
    assert "\n" not in msg and "a_max = 0.001 m/s^2" in msg and "can only be in [1.100, 1.100] m" in msg
    assert "path point k=" in msg


def test_solve_accel_reports_why(small_maps):
    _, maps = small_maps
    sc = solve_accel(maps, (1.0, 1.0), V, maps.accel_max)
    assert not sc.feasible and "path point k=" in sc.reason and "rho_ddot" in sc.reason


def test_accel_bound_table_scenario_smoke(tmp_path, monkeypatch):
    """``scenarios/accel_bound_table.py`` runs (quick grids, two bounds) and writes its table."""
    import importlib.util
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("accel_bound_table", root / "scenarios" / "accel_bound_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod, "ACCEL_MAX", (math.inf, 1.0))
    out = tmp_path / "accel_bound.md"
    text = mod.main(["--quick", "--out", str(out)])
    assert out.read_text() == text and text.count("\n| ") == 4       # header rule + 3 rows
    assert "planar_fastkit_friction, 1 |" in text
