"""Sub-step onset resolution: onsets interpolated within the 1 ms step from the measured quantity
(``sim.events``), and static ramps whose phase against the step differs from case to case
(``cases.ramp_phases``, ``static.step_offset``), so that the onset errors are measurements."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.control.tension import Status, row_names
from mcdpr_sim.robot import default_robot
from mcdpr_sim.sim.events import ONSET_RESOLUTION_STEP, Cause, detect_events
from mcdpr_sim.validation import campaign, cases, report
from mcdpr_sim.validation.static import (
    DT,
    predict_classic_mode,
    predict_tipping_mode,
    ramp_for,
    run_static_case,
    step_offset,
)
from mcdpr_sim.validation.tolerances import TOL

N = 400
#: s, a crossing time between two steps (0.2 s + 0.3721 of a step): what the onsets must recover.
T_CROSS = 0.2 + 0.3721 * DT
#: s; the interpolation is exact for a linear quantity: only round-off is left.
EXACT_S = 1e-6


def _names(robot):
    idx = mjcf.model_index(mjcf.build_model(robot), robot)
    a = robot.arrays
    return {"cables": [c.name for c in robot.cables], "bases": [b.name for b in robot.bases],
            "rows": list(row_names(robot)), "foot_base": idx.foot_base.tolist(), "foot_left": idx.foot_left.tolist(),
            "foot_right": idx.foot_right.tolist(), "tau_min": a.tau_min.tolist(), "tau_max": a.tau_max.tolist()}


def _log(robot, names):
    """A quiet run: every foot loaded, tensions mid-range, feasible, the request met exactly."""
    q, F, m = robot.n_cables, len(names["foot_base"]), len(names["rows"])
    w = np.tile([0.0, 9.81, 0.0], (N, 1))
    return {"time": np.arange(N) * DT, "point": np.zeros(N, int), "pose": np.zeros((N, 3)),
            "pose_ref": np.zeros((N, 3)),
            "tilt": np.zeros((N, robot.n_bases)), "foot_clearance": np.full((N, F), -1e-6),
            "foot_force": np.full((N, F), 500.0), "tau": np.full((N, q), 20.0), "status": np.zeros(N, np.int8),
            "active": np.zeros((N, m), bool), "w_ff": w.copy(), "w_cmd": w.copy(), "w_dist": w.copy()}


def test_tipping_onset_is_where_the_foot_force_crosses_zero():
    """A foot force falling linearly through zero at T_CROSS (clamped at 0 N from the next step, as a
    contact reads it) is dated to T_CROSS, not to the first unloaded step."""
    robot = default_robot()
    names = _names(robot)
    log = _log(robot, names)
    t = log["time"]
    right = names["foot_right"][1]
    log["foot_force"][:, right] = np.maximum(2000.0 * (T_CROSS - t), 0.0)     # N: 2 N per step
    log["foot_clearance"][250:, right] = 1e-3
    log["tilt"][240:, 1] = 1e-3                                               # rocks onto its left foot
    (ev,) = detect_events(log, names, DT)
    assert (ev.cause, ev.subject, ev.step) == (Cause.TIPPING, "mb2", 250)
    assert abs(ev.onset - T_CROSS) < EXACT_S, ev.onset - T_CROSS
    assert t[200] < ev.onset < t[201]                  # the step-quantised onset was t[201]


def test_ideal_slack_and_infeasible_onsets_are_where_the_request_leaves_the_set():
    """The request crosses a facet (outward normal n) at T_CROSS; the distribution stops on it and the
    held platform's PD answers the unmet wrench from the next step on: the onsets are T_CROSS (the
    command's excess over the feedforward's growth; the residual |W tau - w_cmd| alone reads late)."""
    robot = default_robot()
    names = _names(robot)
    log = _log(robot, names)
    t = log["time"]
    k = int(np.searchsorted(t, T_CROSS))                      # first step beyond the facet
    n = np.array([0.6, 0.8, 0.0])
    excess = np.maximum(50.0 * (t - T_CROSS), 0.0)            # N: 0.05 N per step beyond the facet
    log["w_ff"] += excess[:, None] * n
    pd = np.where(t >= t[k], 1e-2 * ((t - t[k]) / DT) ** 2, 0.0)    # N, the answer to the wrench unmet from k on
    log["w_cmd"] = log["w_ff"] + pd[:, None] * n
    log["status"][k:] = Status.INFEASIBLE
    log["active"][k:, names["rows"].index("c21 lower")] = True
    ev = {e.cause: e for e in detect_events(log, names, DT)}
    assert set(ev) == {Cause.SLACK, Cause.INFEASIBLE} and ev[Cause.SLACK].subject == "c21"
    for e in ev.values():
        assert e.step == k and abs(e.onset - T_CROSS) < EXACT_S, (e.cause, e.onset - T_CROSS)
    # The residual's own trend would not: the PD term makes it grow faster than the request.
    r = np.linalg.norm(log["w_cmd"] - log["w_dist"], axis=1)
    assert abs(t[k] - r[k] / (r[k + 1] - r[k]) * DT - T_CROSS) > 0.05 * DT
    # Without the wrench columns, or already infeasible the step before: the first step.
    for key in ("w_ff", "w_cmd", "w_dist"):
        bare = {x: v for x, v in log.items() if x != key}
        assert all(e.onset == t[k] for e in detect_events(bare, names, DT) if e.cause != Cause.TRACKING)
    log["status"][k - 1] = Status.INFEASIBLE       # another row first: the slack row's onset is its step
    ev = {e.cause: e for e in detect_events(log, names, DT)}
    assert ev[Cause.SLACK].onset == t[k] and ev[Cause.INFEASIBLE].onset == t[k - 1]


def test_ideal_saturation_onset_from_the_request():
    """Saturation (upper row) takes the same estimate."""
    robot = default_robot()
    names = _names(robot)
    log = _log(robot, names)
    t = log["time"]
    k = int(np.searchsorted(t, T_CROSS))
    log["w_ff"][:, 0] += np.maximum(30.0 * (t - T_CROSS), 0.0)
    log["w_cmd"] = log["w_ff"].copy()
    log["status"][k:] = Status.INFEASIBLE
    log["active"][k:, names["rows"].index("c22 upper")] = True
    sat = [e for e in detect_events(log, names, DT) if e.cause == Cause.SATURATION]
    assert [e.subject for e in sat] == ["c22"] and abs(sat[0].onset - T_CROSS) < EXACT_S


# --------------------------------------------------------------------------- ramp phases


def test_ramp_phases_differ_spread_and_enter_the_case_key():
    cs = cases.sample_static_cases("light_bases", "tipping", 5, 4, 3)
    phases = [c.ramp_phase for c in cs]
    assert len(set(phases)) == len(cs) and all(0.0 <= p < 1.0 for p in phases)
    gaps = np.diff(np.r_[np.sort(phases), min(phases) + 1.0])
    assert gaps.max() < 2.0 / len(cs)                           # evenly spread over the step
    assert phases == [c.ramp_phase for c in cases.sample_static_cases("light_bases", "tipping", 5, 4, 3)]
    assert phases[:6] == [c.ramp_phase for c in cases.sample_static_cases("light_bases", "tipping", 5, 2, 3)]
    elastic = cases.sample_static_cases("light_bases", "tipping", 5, 4, 3, "elastic")
    assert [c.ramp_phase for c in elastic] == phases            # the elastic twin has the same ramp
    assert phases != [c.ramp_phase for c in cases.sample_static_cases("light_bases", "tipping", 6, 4, 3)]
    c = cs[0]
    assert cases.case_dict(c)["ramp_phase"] == c.ramp_phase
    other = dataclasses.replace(c, ramp_phase=(c.ramp_phase + 0.25) % 1.0)
    assert cases.case_key(other) != cases.case_key(c)
    assert cases.case_key(dataclasses.replace(other, ramp_phase=c.ramp_phase)) == cases.case_key(c)


@pytest.mark.parametrize("phase", [0.0, 0.1, 0.5, 0.77, 0.999])
def test_step_offset_puts_the_boundary_at_its_phase(phase):
    ramp = ramp_for((0.0, 9.81, 0.0), (1.0, 0.0, 0.0), 12.3)
    t0 = step_offset(ramp, 12.3, phase)
    assert abs(t0) <= DT / 2 + 1e-15
    steps = (ramp.time_of(12.3) - t0) / DT                      # s* in steps of the simulation's grid
    assert steps - math.floor(steps + 1e-9) == pytest.approx(phase, abs=1e-6)
    if phase == 0.5:
        assert t0 == 0.0                                        # the grid of the ramps before phases


# --------------------------------------------------------------------------- real simulations


def _pick(robot_name: str, mode: str, kinds: list[str]) -> cases.StaticCase:
    """The first light_bases case whose predicted facet has exactly these kinds, far from an edge."""
    robot = cases.robot_named(robot_name)
    w0 = cases.weight_wrench(robot)
    for c in cases.sample_static_cases(robot_name, mode, 7, 6, 4):
        args = (robot, np.array(c.rho), np.array(c.pose), w0, np.array(c.direction))
        p = predict_tipping_mode(*args) if mode == "tipping" else predict_classic_mode(*args, robot.arrays.tau_min)
        far = p["gap_rel"] is None or p["gap_rel"] > 5 * TOL.grazing_rel
        if math.isfinite(p["s"]) and p["s"] > 0 and p["kinds"] == kinds and far:
            return c
    raise AssertionError(f"no {robot_name}/{mode} case with kinds {kinds}")


#: (mode, predicted kinds, simulated cause): a base physically tipping (classic distribution) and a
#: cable needed below its minimum (the controller's infeasible onset names the slack row).
REAL = (("classic", ["tipping"], "tipping"), ("tipping", ["slack"], "infeasible"))


@pytest.mark.parametrize("mode,kinds,cause", REAL, ids=[r[0] + "-" + r[1][0] for r in REAL])
def test_interpolated_onset_is_within_a_fraction_of_a_step_of_s_star(mode, kinds, cause):
    """On light_bases, at two ramp phases: the onset is within a tenth of a step of the analytic s*, and
    the two phases agree to ONSET_RESOLUTION_STEP (the step-quantised onset moved with the phase)."""
    c = _pick("light_bases", mode, kinds)
    step_rel = None
    onsets = []
    for phase in (0.05, 0.6):
        cp = dataclasses.replace(c, ramp_phase=phase)
        r = run_static_case(cp)
        campaign.check_result({**r, "key": cases.case_key(cp)}, cp, cases.case_key(cp))   # the cache schema holds
        s_star, sim = r["predicted"]["s"], r["simulated"]
        assert sim["cause"] == cause and r["rows_match"], sim
        step_rel = DT * (r["ramp"]["s_end"] - r["ramp"]["s_fast"]) / r["ramp"]["t_slow"] / s_star    # s* per step
        err_steps = r["onset_error_rel"] / step_rel
        print(f"\n{r['name']} phase {phase}: onset error {100 * r['onset_error_rel']:+.6f} % of s* "
              f"({err_steps:+.4f} step), detected {sim['detected']:.4f} s")
        assert abs(err_steps) < 0.1
        onsets.append(err_steps)
        assert r["ramp"]["phase"] == phase and r["ramp"]["t0"] == step_offset(ramp_for(
            (0, 0, 0), cp.direction, s_star), s_star, phase)
    assert abs(onsets[0] - onsets[1]) < ONSET_RESOLUTION_STEP, onsets


# --------------------------------------------------------------------------- report


def test_report_states_the_resolution_and_prints_measured_errors():
    ran = [{"case": {"ramp_phase": p}} for p in (0.1, 0.4, 0.7)]
    res = report.onset_resolution(ran)
    assert res["phases"] == 3 and res["phase_gap_max"] == pytest.approx(0.4)
    assert res["step_rel"] == pytest.approx(3.2e-4) and res["resolution_rel"] == pytest.approx(3.2e-7)
    line = report._resolution_line(res)
    assert "interpolated within the 1 ms step" in line and "foot's normal force" in line
    assert "resolution ~0.000032 % of s*" in line and "[0.100, 0.700]" in line
    one = report._resolution_line(report.onset_resolution(ran[:1] * 2))
    assert "one phase" in one                                  # hand-built cases sharing a phase: said so
    # Errors far below the 0.001 % that three decimals show keep two significant digits.
    assert report._pct_err(9.7e-7) == "0.000097 %" and report._pct_err(1.6e-4) == "0.016 %"
    assert report._pct_err(-1.93e-5) == "-0.0019 %" and report._pct_err(None) == "-"
