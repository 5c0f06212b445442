"""DP over rho_2: sliding window max, optimum vs brute force, time-set passes vs direct DP, grids."""


import numpy as np
import pytest

from mcdpr_sim.robot import default_robot
from planners.dp import optimal_path, solve, window_max
from planners.maps import build_maps
from planners.task import task_from_dict
from planners.timesets import time_sets


def small_task(points=4, t_step=1.0, rho_step=0.2, t_max=10.0, mass=(1.0, 2.5), dwell=0.0):
    return task_from_dict({
        "name": "small", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
        "segments": [{"mass": mass[0], "points": points}, {"mass": mass[1], "points": points}],
        "time": {"t_max": t_max, "t_step": t_step, "dwell": dwell}, "planner": {"rho_step": rho_step}})


ROBOT = default_robot()
V = ROBOT.bases[ROBOT.active_base].rho_dot_max


def test_window_max_matches_brute_force():
    rng = np.random.default_rng(0)
    for _ in range(100):
        R, N = rng.integers(1, 5), rng.integers(1, 30)
        A = rng.normal(size=(R, N))
        A[rng.random((R, N)) < 0.3] = -np.inf
        w = rng.integers(0, 40, R)
        ref = np.array([[A[r, max(0, i - w[r]) : i + w[r] + 1].max() for i in range(N)] for r in range(R)])
        assert np.array_equal(window_max(A, w), ref)


def brute(g, w, start=0):
    """Best sum over every grid path from ``start`` with |step| <= w_k (exhaustive depth-first)."""
    K, N = g.shape
    best = [-np.inf, None]

    def go(k, r, acc, path):
        if k == K:
            if acc > best[0]:
                best[:] = [acc, tuple(path)]
            return
        for q in range(max(0, r - w[k]), min(N, r + w[k] + 1)):
            if np.isfinite(g[k, q]):
                go(k + 1, q, acc + g[k, q], path + [q])

    if np.isfinite(g[0, start]):
        go(1, start, g[0, start], [start])
    return best[0], best[1]


def test_optimal_path_matches_brute_force_random():
    rng = np.random.default_rng(1)
    for _ in range(30):
        K, N = 5, 5
        g = rng.normal(size=(K, N))
        g[rng.random((K, N)) < 0.25] = -np.inf
        w = rng.integers(0, 3, K)
        val, path = optimal_path(g, w, start=0)
        ref, _ = brute(g, w)
        if np.isfinite(ref):
            assert val == pytest.approx(ref, rel=1e-12)
            assert path[0] == 0 and all(abs(path[k] - path[k - 1]) <= w[k] for k in range(1, K))
            assert sum(g[k, path[k]] for k in range(K)) == pytest.approx(val, rel=1e-12)
        else:
            assert val == -np.inf


def test_solve_on_real_maps_matches_brute_force():
    task = small_task(points=4, rho_step=0.25)
    maps = build_maps(ROBOT, task, reachable=False, workers=1)
    from planners.dp import stage_weights, step_cells
    n_feasible = 0
    for times in [(10.0, 10.0), (8.0, 2.0), (6.0, 1.0)]:
        sc = solve(maps, times, V)
        n_feasible += sc.feasible
        mu, nu = maps.at(times)
        g = np.where(nu >= 0, stage_weights(maps)[:, None] * mu, -np.inf)
        ref, _ = brute(g, step_cells(maps, times, V, 0.0))
        assert (sc.f2 == pytest.approx(ref, rel=1e-12)) if np.isfinite(ref) else not sc.feasible
    assert n_feasible >= 1


@pytest.fixture(scope="module")
def maps_small():
    task = small_task(points=6, rho_step=0.05, t_step=1.0)
    return task, build_maps(ROBOT, task, workers=1)


def test_time_sets_equal_direct_dp(maps_small):
    """Forward-per-t1 / backward-per-t2 combination = the DP solved per pair."""
    task, maps = maps_small
    ts = time_sets(maps, task, V)
    assert ts.any_feasible
    for i, t1 in enumerate(ts.t1):
        for j, t2 in enumerate(ts.t2):
            sc = solve(maps, (t1, t2), V)
            assert sc.feasible == ts.feasible[i, j]
            if sc.feasible:
                assert sc.f2 == pytest.approx(ts.f2[i, j], rel=1e-12)


def test_reachable_pruning_changes_nothing(maps_small):
    task, maps = maps_small
    full = build_maps(ROBOT, task, reachable=False, workers=1)
    assert full.n_configurations > maps.n_configurations
    a, b = time_sets(maps, task, V), time_sets(full, task, V)
    assert np.array_equal(a.feasible, b.feasible)
    assert np.allclose(a.f2[a.feasible], b.f2[b.feasible], rtol=1e-12)


def test_nested_grid_refinement_is_monotone():
    """Halving h keeps every scheme admissible: feasible set grows, f2 does not drop."""
    task = small_task(points=6, t_step=1.0)
    coarse = time_sets(build_maps(ROBOT, task, rho_step=0.1, workers=1), task, V)
    fine = time_sets(build_maps(ROBOT, task, rho_step=0.05, workers=1), task, V)
    assert np.all(fine.feasible >= coarse.feasible)
    f = coarse.feasible
    assert np.all(fine.f2[f] >= coarse.f2[f] - 1e-9)   # rounding of the same sums


def test_workers_give_identical_maps():
    task = small_task(points=4, rho_step=0.01)
    a = build_maps(ROBOT, task, workers=1, chunk=500)
    b = build_maps(ROBOT, task, workers=2, chunk=500)
    assert np.array_equal(a.mu.a, b.mu.a) and np.array_equal(a.nu.x_hi, b.nu.x_hi)
