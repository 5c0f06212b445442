"""Dynamic base statics (issue 13, item 4): a base started and stopped at its accel_max shows the
foot normal forces of the d'Alembert statics, where the quasi-static model misses them."""

from __future__ import annotations

import pytest

from mcdpr_sim.robot import resolve_robot
from mcdpr_sim.validation.base_dynamics import base_start_stop

#: Issue 13: within 0.5 % of the base weight throughout, start and stop included (measured 0.016 %).
DYNAMIC_TOL = 0.005


@pytest.fixture(scope="module")
def fastkit_case():
    return base_start_stop(resolve_robot("planar_fastkit_friction"))


def test_foot_forces_follow_the_dynamic_statics_within_half_a_percent(fastkit_case, record_property):
    r = fastkit_case
    for key in ("dynamic", "planned", "quasi_static", "quasi_static_at_peak", "max_accel_measured"):
        record_property(key, r[key])
    print(f"\n{r['robot']} {r['base']} at {r['accel']} m/s^2 (measured up to {r['max_accel_measured']:.3f}): "
          f"dynamic {100 * r['dynamic']:.4f} %, with the planned acceleration {100 * r['planned']:.3f} %, "
          f"quasi-static {100 * r['quasi_static']:.3f} % of the weight")
    assert r["stop"] == "completed" and r["events"] == [] and r["hold"] == ["friction", "friction"]
    assert r["dynamic"] < DYNAMIC_TOL
    # The quasi-static model misses m a h / d = 150 * 0.5 * 0.35 / 0.7 N = 2.5 % of the weight (and
    # the drive's overshoot at the start); reported, and it must be the larger error.
    assert r["quasi_static"] > 0.02 > 4 * r["dynamic"]
    assert r["max_accel_measured"] >= r["accel"]
    for phase in ("start", "stop"):                       # at the start and at the stop alike
        e = r["phases"][phase]
        print(f"  {phase}: dynamic {100 * e['dynamic']:.4f} %, quasi-static {100 * e['quasi_static']:.3f} %")
        assert e["dynamic"] < DYNAMIC_TOL < e["quasi_static"]


def test_bad_acceleration_is_refused():
    robot = resolve_robot("planar_fastkit")                 # accel_max = inf (the paper's planning)
    with pytest.raises(ValueError, match="accel: the base's acceleration must be finite and > 0"):
        base_start_stop(robot)
    with pytest.raises(ValueError, match="accel"):
        base_start_stop(resolve_robot("planar_fastkit_friction"), accel=-0.5)
