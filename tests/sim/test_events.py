"""Event detection: persistence and hysteresis, causes from synthetic logs, clean stops."""

from __future__ import annotations

import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.control.tension import Status, row_names
from mcdpr_sim.robot import default_robot
from mcdpr_sim.sim.events import Cause, Event, Thresholds, detect_events, persistent_runs
from mcdpr_sim.sim.runner import SimOptions, WrenchRamp, run_scenario

DT = 1e-3
N_ON = 20          # Thresholds().persistence_s / DT


def test_one_step_and_short_runs_are_ignored():
    c = np.zeros(200, bool)
    c[10] = True                  # one step
    c[30:49] = True               # 19 steps: just short of 20 ms
    assert persistent_runs(c, N_ON, 20) == []
    c[100:120] = True             # 20 steps: an event from its first step
    assert persistent_runs(c, N_ON, 20) == [(100, 120)]


def test_hysteresis_merges_short_gaps_and_open_end():
    c = np.zeros(300, bool)
    c[50:80] = True
    c[90:95] = True               # gap of 10 < 20 steps: the same event goes on
    c[200:] = True                # on at the end: end None
    assert persistent_runs(c, N_ON, 20) == [(50, 95), (200, None)]


def _names(robot):
    m = mjcf.build_model(robot)
    idx = mjcf.model_index(m, robot)
    a = robot.arrays
    return {"cables": [c.name for c in robot.cables], "bases": [b.name for b in robot.bases],
            "rows": list(row_names(robot)), "foot_base": idx.foot_base.tolist(), "foot_left": idx.foot_left.tolist(),
            "foot_right": idx.foot_right.tolist(), "tau_min": a.tau_min.tolist(), "tau_max": a.tau_max.tolist()}


def _quiet_log(robot, n=400):
    q, p, F, m = robot.n_cables, robot.n_bases, 2 * robot.n_bases, len(row_names(robot))
    return {"time": np.arange(n) * DT, "point": np.zeros(n, int), "pose": np.zeros((n, 3)), "pose_ref": np.zeros((n, 3)),
            "tilt": np.zeros((n, p)), "foot_clearance": np.full((n, F), -1e-6), "foot_force": np.full((n, F), 500.0),
            "tau": np.full((n, q), 20.0), "status": np.zeros(n, np.int8), "active": np.zeros((n, m), bool)}


def test_quiet_log_has_no_events():
    robot = default_robot()
    assert detect_events(_quiet_log(robot), _names(robot), DT) == []


def test_slack_needs_an_infeasible_request_on_the_lower_row():
    robot = default_robot()
    names = _names(robot)
    log = _quiet_log(robot)
    lo = names["rows"].index("c21 lower")
    log["active"][100:200, lo] = True            # at its lower limit but feasible: not slack
    log["tau"][100:200, 1] = 0.0
    assert detect_events(log, names, DT) == []
    log["status"][150:200] = Status.INFEASIBLE   # now its tension is needed below the limit
    ev = detect_events(log, names, DT)
    slack = [e for e in ev if e.cause == Cause.SLACK]
    assert [(e.subject, e.step) for e in slack] == [("c21", 150)]
    assert slack[0].time == pytest.approx(0.150) and slack[0].end == pytest.approx(0.200)
    inf = [e for e in ev if e.cause == Cause.INFEASIBLE]
    assert len(inf) == 1 and "c21 lower" in inf[0].detail
    # A measured tension above tau_max is a saturation even without the distribution's say.
    log = _quiet_log(robot)
    log["tau"][300:, 3] = 45.1
    assert [(e.cause, e.subject) for e in detect_events(log, names, DT)] == [(Cause.SATURATION, "c22")]


def test_tipping_needs_clearance_and_tilt_and_reports_lift_off():
    robot = default_robot()
    names = _names(robot)
    log = _quiet_log(robot)
    right = names["foot_right"][1]
    log["foot_force"][200:, right] = 0.0                 # contact lost at 0.200 s
    log["foot_clearance"][250:, right] = 1e-3            # clear of the floor from 0.250 s
    assert detect_events(log, names, DT) == []           # no tilt: a bouncing foot, not tipping
    log["tilt"][240:, 1] = 1e-3                          # CCW: rocks onto the left foot
    ev = detect_events(log, names, DT)
    assert [(e.cause, e.subject, e.step) for e in ev] == [(Cause.TIPPING, "mb2", 250)]
    assert ev[0].onset == pytest.approx(0.200) and "right foot" in ev[0].detail
    log["tilt"][240:, 1] = -1e-3                         # tilted the other way: inconsistent, no event
    assert detect_events(log, names, DT) == []


def test_tracking_threshold():
    robot = default_robot()
    log = _quiet_log(robot)
    log["pose"][100:, 0] = 0.011
    ev = detect_events(log, _names(robot), DT, Thresholds())
    assert [(e.cause, e.step) for e in ev] == [(Cause.TRACKING, 100)]
    assert Event.from_dict(ev[0].to_dict()) == ev[0]


def _hold(robot, wrench, duration, **kw):
    rho = np.array([0.0, 2.0])
    pose = np.array([1.0, 1.0, 0.0])
    return run_scenario(robot, rho, pose, wrench, duration=duration, **kw)


def test_non_finite_program_stops_cleanly(tmp_path):
    robot = default_robot()
    w0 = np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    res = _hold(robot, lambda t: w0 if t < 0.05 else np.array([np.nan, 0.0, 0.0]), 0.2, out=tmp_path / "nan.npz")
    assert res.stop.reason == "instability" and "non-finite" in res.stop.detail
    assert res.stop.step == 50 and len(res.log["time"]) == 50
    assert [e.cause for e in res.events] == [Cause.INSTABILITY]
    assert (tmp_path / "nan.npz").is_file() and not list(tmp_path.glob(".*tmp"))


def test_diverging_state_stops_cleanly():
    robot = default_robot()
    w0 = (0.0, robot.platform.mass * robot.gravity, 0.0)
    # A 5 N push at 20 ms that the PD answers: with max_speed 1 um/s any motion counts as
    # diverging (the feet settling into the floor at the start already do).
    res = _hold(robot, WrenchRamp(w0, (1.0, 0.0, 0.0), 1e4, t_start=0.02, t_stop=0.0205), 0.3,
                options=SimOptions(max_speed=1e-6))
    assert res.stop.reason == "instability" and "diverging" in res.stop.detail
    assert res.events[-1].cause == Cause.INSTABILITY and np.isfinite(res.log["pose"]).all()
