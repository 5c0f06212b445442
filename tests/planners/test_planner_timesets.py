"""Time sets (monotone where physics says so), Pareto front, selection."""

import numpy as np
import pytest

from mcdpr_sim.robot import default_robot
from planners.maps import build_maps
from planners.pareto import front, pareto_mask, select
from planners.task import task_from_dict
from planners.timesets import time_sets

ROBOT = default_robot()
V = ROBOT.bases[ROBOT.active_base].rho_dot_max


@pytest.fixture(scope="module")
def case():
    task = task_from_dict({
        "name": "coarse", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
        "segments": [{"mass": 1.0, "points": 20}, {"mass": 2.5, "points": 20}],
        "time": {"t_max": 10.0, "t_step": 0.5}, "planner": {"rho_step": 0.01}})
    maps = build_maps(ROBOT, task, workers=1)
    return task, maps, time_sets(maps, task, V)


def test_margin_feasibility_is_monotone_in_time_where_physics_says_so(case):
    """nu: the ATS holds the zero twist, nu is concave in 1/T, so feasible at T => at T' > T, always.
    mu: concave in 1/T^2, so the same holds wherever the wrench at rest is feasible."""
    task, maps, ts = case
    nu_some = maps.nu.x_lo <= maps.nu.x_hi
    assert np.all(maps.nu.x_lo[nu_some] <= 0.0)                  # rest (1/T = 0) inside every ATS interval
    T = task.time_grid(0)
    k = np.arange(maps.samples.n_points)
    mu = maps.mu.evaluate(k, T) >= 0                              # (T, K, N), T increasing
    nu = maps.nu.evaluate(k, T) >= 0
    at_rest = maps.mu.x_lo <= 0.0
    assert np.all(nu[1:] >= nu[:-1])
    assert np.all((mu[1:] >= mu[:-1])[:, at_rest])
    # Cells feasible only when moving fast exist (an acceleration can help the cables): no general law.
    assert (~at_rest & (maps.mu.x_lo <= maps.mu.x_hi)).any()


def test_time_set_is_an_up_set_on_the_default_case(case):
    """Observed on the paper case (and implied where every used cell is feasible at rest): the
    dynamic-only cells need T < ~0.6 s, which no scheme from the undeployed start can use."""
    _, _, ts = case
    F = ts.feasible
    assert F.any() and not F.all()
    assert np.all(F[1:, :] >= F[:-1, :]) and np.all(F[:, 1:] >= F[:, :-1])
    tr = ts.transition[np.isfinite(ts.transition)]
    assert np.all(np.diff(tr) <= 0)


def test_pareto_mask_matches_brute_force():
    rng = np.random.default_rng(3)
    f1 = rng.integers(0, 10, 200).astype(float)
    f2 = rng.integers(0, 10, 200).astype(float)
    m = pareto_mask(f1, f2)
    ref = np.array([not np.any((f1 <= f1[i]) & (f2 >= f2[i]) & ((f1 < f1[i]) | (f2 > f2[i])))
                    for i in range(len(f1))])
    assert np.array_equal(m, ref)


def test_selection_is_on_the_front(case):
    _, _, ts = case
    fr = front(ts)
    sel = select(ts, fr)
    assert [s.label for s in sel] == ["P1", "P2", "P3"]
    p1, p2, p3 = sel
    assert p1.f1 == fr.f1[fr.order].min() and p3.f2 == fr.f2.max()
    assert p1.f1 <= p2.f1 <= p3.f1 and p1.f2 <= p2.f2 <= p3.f2
    for s in sel:
        assert ts.feasible[s.i1, s.i2] and ts.f2[s.i1, s.i2] == s.f2


@pytest.mark.parametrize("dwell", [0.0, 0.3])
def test_live_time_sets_equal_the_full_passes(case, dwell):
    """The live-range passes and pair maximum (``time_sets(live=True)``, the default) give the same
    f2, feasible set and transition as the full passes, bit for bit (with a dwell window too)."""
    task, maps, ts = case
    if dwell:
        task = task_from_dict({**task.to_dict(), "time": {**task.to_dict()["time"], "dwell": dwell}})
    live, full = time_sets(maps, task, V), time_sets(maps, task, V, live=False)
    assert np.array_equal(live.f2, full.f2) and np.array_equal(live.feasible, full.feasible)
    assert np.array_equal(live.transition, full.transition, equal_nan=True) and live.feasible.any()
