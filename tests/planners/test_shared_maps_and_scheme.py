"""The shared-layout maps (workers write straight into the [K, N, L] arrays, ``build_maps(shared=True)``)
equal the batches' assembly bit for bit, with and without workers and when a cell keeps more lines
than the layout holds (the fallback); the compiled window DP of ``planners.dp.solve``
(``_kernels.window_scheme``) equals the numpy definition (``EfficiencyMaps.at`` + ``optimal_path``)."""

import dataclasses

import numpy as np
import pytest
from support import assert_same_maps, reduced_task

import planners.maps as maps_mod
from mcdpr_sim.robot import default_robot
from mcdpr_sim.robot.description import load_robot
from mcdpr_sim.robot.shipped import ROBOTS_DIR
from planners.dp import solve
from planners.maps import build_maps
from planners.task import default_task




@pytest.mark.parametrize("name", ["planar_fastkit", "planar_fastkit_friction", "asymmetric"])
def test_shared_layout_equals_the_batches_assembly(name):
    robot = default_robot() if name == "planar_fastkit" else load_robot(ROBOTS_DIR / f"{name}.toml")
    task = reduced_task()
    batches = build_maps(robot, task, workers=1, fused=True, shared=False, chunk=1000)
    assert_same_maps(build_maps(robot, task, workers=1, chunk=1000), batches)        # in this process
    assert_same_maps(build_maps(robot, task, workers=2, chunk=700), batches)         # forked workers, shared memory
    assert_same_maps(build_maps(robot, task, workers=1, fused=False), batches)       # and the staged path
    assert batches.mu.n_lines.max() >= 2 and (batches.n_computed < len(batches.rho_grid)).any()


def test_shared_layout_too_narrow_falls_back(monkeypatch):
    """A cell keeping more lines than SHARED_LINES_* slots: the maps are recomputed by batches."""
    robot, task = default_robot(), reduced_task(points=8)
    ref = build_maps(robot, task, workers=1, shared=False)
    assert ref.mu.a.shape[2] > 2 and ref.nu.a.shape[2] >= 2
    monkeypatch.setattr(maps_mod, "SHARED_LINES_MU", 2)
    assert_same_maps(build_maps(robot, task, workers=2, chunk=500), ref)
    monkeypatch.setattr(maps_mod, "SHARED_LINES_MU", 12)
    monkeypatch.setattr(maps_mod, "SHARED_LINES_NU", 1)
    assert_same_maps(build_maps(robot, task, workers=1), ref)


def test_shared_needs_fused():
    with pytest.raises(ValueError, match="fused"):
        build_maps(default_robot(), reduced_task(points=4), fused=False, shared=True)


def same_scheme(a, b):
    return (a.times == b.times and a.feasible == b.feasible and a.f2 == b.f2 and type(a.f2) is type(b.f2)
            and a.index.dtype == b.index.dtype and np.array_equal(a.index, b.index) and a.reason == b.reason
            and all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True) for f in ("beta", "mu", "nu")))


def test_compiled_scheme_equals_the_numpy_dp():
    robot = default_robot()
    task = reduced_task(points=20, t_step=0.1, rho_step=0.002)
    maps = build_maps(robot, task, workers=1)
    v = robot.bases[robot.active_base].rho_dot_max
    T = task.time_grid(0)
    rng = np.random.default_rng(3)
    pairs = [tuple(T[i] for i in ij) for ij in rng.integers(0, len(T), (12, 2))] + [(T[-1], T[-1]), (T[0], T[0])]
    n_feasible = 0
    for times in pairs:
        for dwell in (0.0, 0.3):
            a, b = solve(maps, times, v, dwell, compiled=False), solve(maps, times, v, dwell)
            assert same_scheme(a, b), (times, dwell)
            n_feasible += a.feasible
    assert 0 < n_feasible < 2 * len(pairs)                 # both outcomes (with their reasons) compared


def test_compiled_scheme_on_the_default_task():
    """The default task's selected times (as ``mcdpr plan`` solves them) and a slow pair."""
    robot, task = default_robot(), default_task()
    maps = build_maps(robot, dataclasses.replace(task, rho_step=0.002), workers=2)
    v = robot.bases[robot.active_base].rho_dot_max
    for times in [(2.0, 1.4), (4.0, 3.0), (10.0, 10.0), (0.5, 0.5)]:
        assert same_scheme(solve(maps, times, v, task.dwell, compiled=False), solve(maps, times, v, task.dwell))
