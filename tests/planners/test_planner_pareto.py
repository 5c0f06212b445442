"""Pareto front on the time grid: f1 = t1 + t2 compares in whole steps, not as float sums."""

import numpy as np
import pytest

from planners.pareto import front, select
from planners.timesets import TimeSets, grid_index

T_STEP = 0.1


def synthetic(cells):
    """TimeSets on the 0.1 s grid (t = 0.1 k, as ``Task.time_grid`` builds it), feasible at ``cells``:
    {(k1, k2): f2}."""
    t1, t2 = T_STEP * np.arange(1, 101), T_STEP * np.arange(1, 21)
    f2 = np.full((len(t1), len(t2)), -np.inf)
    for (k1, k2), v in cells.items():
        f2[k1 - 1, k2 - 1] = v
    feasible = np.isfinite(f2)
    transition = np.array([t2[np.argmax(r)] if r.any() else np.nan for r in feasible])
    return TimeSets(t1=t1, t2=t2, f2=f2, feasible=feasible, transition=transition, t_step=T_STEP)


def test_equal_totals_from_float_sums_compare_equal():
    """5.3 + 0.9 and 5.2 + 1.0 are both 6.2 s (as floats 6.200000000000001 and 6.2): the larger f2
    wins, the other is dominated (it was on the front and chosen as P1)."""
    assert T_STEP * 53 + T_STEP * 9 != T_STEP * 52 + T_STEP * 10     # the float trap this guards against
    ts = synthetic({(52, 10): 15.43, (53, 9): 17.09, (100, 9): 34.2})
    fr = front(ts)
    on = {(int(ts.k1[fr.i1[i]]), int(ts.k2[fr.i2[i]])) for i in fr.order}
    assert on == {(53, 9), (100, 9)}                                   # (52, 10) is dominated
    p1, _, p3 = select(ts, fr)
    assert (p1.i1, p1.i2) == (52, 8) and p1.f2 == 17.09
    assert p1.f1 == 6.2 and p3.f1 == 10.9                              # f1 on the grid, no float noise


def test_equal_total_and_equal_f2_are_both_on_the_front():
    ts = synthetic({(52, 10): 20.0, (53, 9): 20.0, (40, 9): 10.0})
    fr = front(ts)
    assert fr.order.size == 3 and fr.k[fr.order].tolist() == [49, 62, 62]


def test_grid_index_rejects_times_off_the_grid():
    assert grid_index(T_STEP * np.arange(1, 101), T_STEP).tolist() == list(range(1, 101))
    with pytest.raises(ValueError, match="not multiples"):
        grid_index(np.array([0.1, 0.25]), T_STEP)
