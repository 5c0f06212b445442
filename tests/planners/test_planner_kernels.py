"""Compiled planner kernels = their numpy definitions, bit for bit; the exact-window rho_2 step;
grid convergence on a reduced problem."""

import dataclasses

import numpy as np
import pytest

from mcdpr_sim.analytic.ats import ats
from mcdpr_sim.analytic.aws import aws
from mcdpr_sim.robot import default_robot
from planners import _kernels as K
from planners.convergence import exact_steps, grid_convergence, windows_exact
from planners.dp import step_cells, window_max
from planners.maps import _lines, build_maps, exact_rho_step, lines_reference, resolve_rho_step
from planners.task import TaskFileError, default_task, task_from_dict
from planners.timesets import segment_values, segment_values_reference
from planners.trajectory import path_samples

ROBOT = default_robot()
V = ROBOT.bases[ROBOT.active_base].rho_dot_max


def task_of(points=(8, 8), t_step=0.5, rho_step=None, dwell=0.0):
    d = {"name": "t", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
         "segments": [{"mass": 1.0, "points": points[0]}, {"mass": 2.5, "points": points[1]}],
         "time": {"t_max": 10.0, "t_step": t_step, "dwell": dwell}}
    if rho_step is not None:
        d["planner"] = {"rho_step": rho_step}
    return task_from_dict(d)


@pytest.fixture(scope="module")
def halfspaces():
    """AWS and ATS of 3000 seeded configurations of the default path (some outside the workspace)."""
    task = default_task()
    s = path_samples(task, ROBOT.gravity)
    rng = np.random.default_rng(5)
    C = 3000
    k = rng.integers(0, s.n_points, C)
    b = ROBOT.bases[ROBOT.active_base]
    rho = np.broadcast_to(ROBOT.default_rho(), (C, 2)).copy()
    rho[:, 1] = rng.uniform(b.rho_min, b.rho_max, C)
    rho[:50, 1] = b.rho_min                       # undeployed
    pose = s.pose[k].copy()
    pose[50:80, 1] += 2.0                         # above the exit points: no AWS
    c, e = s.wrench_affine()
    return aws(ROBOT, rho, pose), ats(ROBOT, rho, pose), c[k], e[k], s.twist_affine()[k]


@pytest.mark.parametrize("which, box", [("aws", (0.0, 0.0, 0.0)), ("aws", (2.0, 3.0, 0.2)),
                                        ("ats", (0.0, 0.0, 0.0)), ("ats", (0.05, 0.02, 0.1))])
def test_fold_lines_equals_numpy_reference_and_keeps_the_envelope(halfspaces, which, box):
    A, T, c, e, v = halfspaces
    hs, st = (A.halfspaces, A.status) if which == "aws" else (T.halfspaces, T.status)
    cc, ee, power, xr = (c, e, 2, (0.01, 100.0)) if which == "aws" else (np.zeros_like(v), v, 1, (0.1, 10.0))
    args = (hs.normals, hs.offsets, st, cc, ee, np.array(box), xr, power)
    ref, ker = lines_reference(*args), _lines(*args)
    for r, k in zip(ref, ker):
        assert r.shape == k.shape and np.array_equal(r, k)
    a, b, lo, hi = ker
    assert (lo <= hi).any() and ((lo > hi).any() or which == "ats")   # the ATS always holds the zero twist
    # Exactness of the pruning: the kept lines' minimum equals the minimum over all half-spaces.
    used = np.isfinite(hs.offsets)
    nz = np.where(used[..., None], hs.normals, 0.0)
    a_all = np.where(used, hs.offsets - np.abs(nz) @ np.array(box) - np.einsum("cln,cn->cl", nz, cc), np.inf)
    b_all = np.einsum("cln,cn->cl", nz, ee)
    ok = np.flatnonzero(lo <= hi)
    u0, u1 = np.maximum(xr[0], lo[ok]), np.minimum(xr[1], hi[ok])
    for t in np.linspace(0.0, 1.0, 23):
        x = (u0 + t * (u1 - u0))[:, None]
        full = (a_all[ok] - b_all[ok] * x).min(-1)
        kept = (a[ok] - b[ok] * x).min(-1)
        assert np.allclose(kept, full, rtol=1e-9, atol=1e-9)


def test_window_max_rows_equals_window_max():
    rng = np.random.default_rng(2)
    for _ in range(200):
        R, N = rng.integers(1, 6), rng.integers(1, 60)
        A = rng.normal(size=(R, N))
        A[rng.random((R, N)) < 0.3] = -np.inf
        w = rng.integers(0, 80, R)
        assert np.array_equal(K.window_max_rows(A, w.astype(np.int64)), window_max(A, w))


def test_pair_max_equals_numpy():
    rng = np.random.default_rng(4)
    V1, U2 = rng.normal(size=(7, 40)), rng.normal(size=(5, 40))
    V1[rng.random(V1.shape) < 0.5] = -np.inf
    assert np.array_equal(K.pair_max(V1, U2), (V1[:, None, :] + U2[None, :, :]).max(-1))


def test_pair_max_live_equals_pair_max():
    """Finite ranges of any shape: scattered -inf, rows all -inf, ranges that do not overlap."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        n1, n2, N = rng.integers(1, 8), rng.integers(1, 8), rng.integers(1, 50)
        V1, U2 = rng.normal(size=(n1, N)), rng.normal(size=(n2, N))
        for A in (V1, U2):
            A[rng.random(A.shape) < 0.3] = -np.inf
            for row in A:
                lo, hi = np.sort(rng.integers(0, N + 1, 2))
                row[:lo], row[hi:] = -np.inf, -np.inf
        assert np.array_equal(K.pair_max_live(V1, U2), K.pair_max(V1, U2))


@pytest.fixture(scope="module")
def reduced():
    """Reduced default problem: 8 points per segment, 0.5 s time grid, exact-window step."""
    task = task_of()
    return task, build_maps(ROBOT, task, workers=1)


def test_segment_passes_equal_numpy_reference(reduced):
    task, maps = reduced
    for seg, fw, st in [(0, True, True), (0, True, False), (1, False, False), (1, True, False)]:
        T = task.time_grid(seg)
        ref = segment_values_reference(maps, seg, T, V, forward=fw, start=st)
        assert np.array_equal(segment_values(maps, seg, T, V, forward=fw, start=st), ref)
        assert np.isfinite(ref).any()
    with pytest.raises(ValueError, match="outside the range"):
        segment_values(maps, 0, np.array([0.01]), V, forward=True)


def test_live_segment_pass_equals_the_full_pass(reduced):
    """Live ranges (and the kept cells ``need``) change no value: bit-identical to ``segment_pass``."""
    task, maps = reduced
    N = len(maps.rho_grid)
    for seg, fw, st in [(0, True, True), (0, True, False), (1, False, False), (1, True, False)]:
        T = task.time_grid(seg)
        full = segment_values(maps, seg, T, V, forward=fw, start=st, live=False)
        assert np.array_equal(segment_values(maps, seg, T, V, forward=fw, start=st), full)
        for lo, hi in [(0, N - 1), (N // 3, N // 2), (N // 2, N // 2), (1, 0)]:
            part = segment_values(maps, seg, T, V, forward=fw, start=st, need=(lo, hi))
            assert np.array_equal(part[:, lo:hi + 1], full[:, lo:hi + 1])
            assert np.all((part == full) | (part == -np.inf))


def test_evaluate_equals_numpy_reference(reduced):
    task, maps = reduced
    rng = np.random.default_rng(6)
    for lines, T in [(maps.mu, task.time_grid(0)), (maps.nu, task.time_grid(1)[::3])]:
        for n_cols in [None, 1, 37]:
            k = rng.integers(0, maps.samples.n_points, 5)
            ref = lines.evaluate_reference(k, T, n_cols)
            assert np.array_equal(lines.evaluate(k, T, n_cols), ref) and np.isfinite(ref).any()


def test_default_step_makes_every_window_exact():
    task = default_task()
    h = exact_rho_step(ROBOT, task)
    assert h == pytest.approx(0.2 * 0.1 / 49, rel=1e-15)
    assert resolve_rho_step(ROBOT, dataclasses.replace(task, rho_step=None)) == h
    assert resolve_rho_step(ROBOT, dataclasses.replace(task, rho_step=None), 0.002) == 0.002   # explicit argument
    assert resolve_rho_step(ROBOT, dataclasses.replace(task, rho_step=0.001)) == 0.001          # explicit in the task
    assert windows_exact(ROBOT, task, h) and windows_exact(ROBOT, task, h / 2)
    assert not windows_exact(ROBOT, task, 0.001) and not windows_exact(ROBOT, task, 0.0005)
    # The DP's cells per step equal v dt / h exactly, for every time of the grid (both segments).
    maps = dataclasses.replace(build_maps(ROBOT, task_of(points=(50, 50), t_step=0.1), workers=1), step=h)
    for t in task.time_grid(0):
        for times in [(t, 10.0), (10.0, t)]:
            dt = maps.samples.dtau * np.asarray(times)[maps.samples.segment]
            q = V * dt / h
            assert np.array_equal(step_cells(maps, times, V, 0.0)[1:], np.round(q).astype(int)[1:])
    # Different point counts: lcm of the point steps; a dwell that is a whole number of cells.
    t2 = task_of(points=(50, 26), t_step=0.1)
    assert exact_rho_step(ROBOT, t2) == pytest.approx(0.2 * 0.1 / 1225) and windows_exact(ROBOT, t2, 0.2 * 0.1 / 1225)
    t3 = task_of(points=(8, 8), t_step=0.5, dwell=0.3)
    assert windows_exact(ROBOT, t3, exact_rho_step(ROBOT, t3))


def test_task_rho_step_parsing():
    assert task_of().rho_step is None and task_of(rho_step="exact").rho_step is None
    assert task_of(rho_step=0.004).rho_step == 0.004
    assert task_of().to_dict()["planner"]["rho_step"] == "exact"
    with pytest.raises(TaskFileError, match="planner.rho_step"):
        task_of(rho_step="fine")


def test_convergence_on_the_reduced_problem(reduced):
    """Exact grids h* and h* / 2: same time sets and transition ends, f2 of P1-P3 equal to 1e-3."""
    task, maps = reduced
    rows = grid_convergence(ROBOT, task, exact_steps(ROBOT, task), workers=1)
    a, b = rows
    assert a.exact and b.exact and a.h == maps.rho_step
    assert (a.t1_min, a.t2_min, a.n_feasible) == (b.t1_min, b.t2_min, b.n_feasible)
    assert [s[:3] for s in a.selected] == [s[:3] for s in b.selected]
    assert np.allclose([s[3] for s in a.selected], [s[3] for s in b.selected], rtol=1e-3)
    assert np.allclose(a.f2_probes, b.f2_probes, rtol=1e-3)
    # h* / 2 only adds cells: nothing feasible on h* is lost and f2 does not drop.
    assert all(fb >= fa - 1e-9 for fa, fb in zip(a.f2_probes, b.f2_probes))
    # A finer but inexact step floors the windows: the base is slowed and t1_min grows (5.5 s vs 5.0 s).
    (c,) = grid_convergence(ROBOT, task, (0.01,), workers=1)
    assert not c.exact and c.h < a.h and c.t1_min > a.t1_min
