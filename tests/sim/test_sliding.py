"""Sliding of friction-held bases in closed-loop runs (issue 13): the sliding event (base, direction,
onset against the analytic Coulomb limit), the wheel drive, the rigid option and the log.

Sliding cases: ``light_bases_friction`` (20 kg bases, mu_f = 0.2) at its file configuration, the
platform's required wrench ramped along +-x in the classic distribution nearest zero tension (as
the tipping tests do): the tensions grow on one side until that side's base slides toward the
platform. The analytic onset s* is where the distribution's tensions at the nominal configuration
make |H| = mu_f N (``analytic.statics.ground_reactions``), found by bisection; the run never reads it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.analytic.statics import ground_reactions, sliding_row_name
from mcdpr_sim.control.tension import Mode, distribute
from mcdpr_sim.robot import resolve_robot
from mcdpr_sim.sim import logs, runner
from mcdpr_sim.sim.events import DEFAULT_THRESHOLDS, Cause
from mcdpr_sim.sim.sliding import DEFAULT_SLIDING, sliding_events

#: Issue 13: the onset within 2 % of s* (measured ~0.1 %), no slip below 0.9 s*.
ONSET_TOL = 0.02
NO_SLIP_BELOW = 0.9
#: Before the onset the measured ground reactions are statics: N and H within 1e-4 of the weight
#: (measured ~1e-7; the soft contacts' transients at the ramp's start decay in ~20 ms).
REACTION_TOL = 1e-4
#: s: the runs start with the cables at 0 N and the feet just touching; the contacts load and the
#: wheel drive catches the cables' first pull (its 10 Hz servo settles within ~0.15 s; the active
#: base moves ~20 um meanwhile). Compared from there on.
SETTLE_T = 0.2


def _slip_excess(robot, rho, pose, w, tau_ref):
    """|H| - mu_f N (p,) N of the classic distribution's tensions for wrench w at (rho, pose)."""
    tau = distribute(robot, rho, pose, w, mode=Mode.CLASSIC, tau_ref=tau_ref).tau
    gr = ground_reactions(robot, rho, pose, tau)
    return np.abs(gr.horizontal) - robot.arrays.friction * (gr.normal_left + gr.normal_right)


def _s_star(robot, rho, pose, w0, d, tau_ref, s_max=200.0):
    """(s*, base) where the first base's no-slip row binds along w0 + s d (bisection to 1e-9)."""
    S = np.linspace(0.0, s_max, 2001)
    ex = np.array([_slip_excess(robot, rho, pose, w0 + s * d, tau_ref) for s in S])
    k = int(np.flatnonzero((ex > 0).any(1))[0])
    j = int(np.argmax(ex[k]))
    lo, hi = S[k - 1], S[k]
    while hi - lo > 1e-9:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _slip_excess(robot, rho, pose, w0 + mid * d, tau_ref)[j] > 0 else (mid, hi)
    return 0.5 * (lo + hi), j


#: (wrench direction along x, the base that slides, toward, the ramp's phase against the 1 ms step:
#: DESIGN.md, onsets, so that the two cases do not read the same sub-step point).
SLIDE_CASES = [(+1.0, "mb2", "-x", 0.0), (-1.0, "mb1", "+x", 0.43)]


@pytest.fixture(scope="module", params=SLIDE_CASES, ids=["push +x: mb2 slides -x", "push -x: mb1 slides +x"])
def slide_run(request):
    sign, base, direction, phase = request.param
    robot = resolve_robot("light_bases_friction")
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho)
    w0 = np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    d = np.array([sign, 0.0, 0.0])
    tau_ref = np.zeros(4)
    s_star, j = _s_star(robot, rho, pose, w0, d, tau_ref)
    # From 0.8 s* to s* in 1.6 s (2.5 % of s* per 0.2 s), then beyond.
    s0, rate = 0.8 * s_star, 0.125 * s_star
    ramp = runner.WrenchRamp(tuple(w0 + s0 * d), tuple(d), rate, t_start=0.3 + phase * 1e-3)
    t_star = ramp.time_of(s_star - s0)
    res = runner.run_scenario(robot, rho, pose, ramp, mode=Mode.CLASSIC, duration=t_star + 0.5, tau_ref=tau_ref)
    return dict(robot=robot, rho=rho, pose=pose, res=res, ramp=ramp, s0=s0, s_star=s_star, t_star=t_star,
                j=j, base=base, direction=direction)


def test_sliding_event_names_base_and_direction_onset_within_2_percent(slide_run, record_property):
    c = slide_run
    robot, res = c["robot"], c["res"]
    assert robot.bases[c["j"]].name == c["base"]
    ev = res.events_of(Cause.SLIDING)
    assert [(e.subject, e.detail.split(":")[0]) for e in ev] == [(c["base"], sliding_row_name(c["base"],
                                                                                              c["direction"]))]
    e = ev[0]
    s_on = c["s0"] + (e.onset - c["ramp"].t_start) * c["ramp"].rate
    err = s_on / c["s_star"] - 1.0
    # The same onset as a force: the analytic |H| / (mu_f N) at the measured onset's wrench.
    w_on = c["ramp"](e.onset)
    tau = distribute(robot, c["rho"], c["pose"], w_on, mode=Mode.CLASSIC, tau_ref=np.zeros(4)).tau
    gr = ground_reactions(robot, c["rho"], c["pose"], tau)
    j = c["j"]
    force_err = abs(gr.horizontal[j]) / (robot.bases[j].friction * (gr.normal_left[j] + gr.normal_right[j])) - 1
    record_property("onset_error_s", float(err))
    record_property("onset_error_force", float(force_err))
    print(f"\n{c['base']} slides {c['direction']}: onset {e.onset:.4f} s vs t* {c['t_star']:.4f} s, "
          f"s error {100 * err:+.3f} %, |H|/(mu_f N) - 1 = {100 * force_err:+.3f} %, detected at {e.time:.4f} s")
    assert abs(err) < ONSET_TOL and abs(force_err) < ONSET_TOL
    assert e.time >= e.onset
    # The only event, and nothing moved below 0.9 s*.
    assert [x.cause for x in res.events] == [Cause.SLIDING], res.events
    L = res.log
    early = (L["time"] >= SETTLE_T) & (L["time"] <= c["ramp"].time_of(NO_SLIP_BELOW * c["s_star"] - c["s0"]))
    disp = L["rho"][early] - L["rho_ref"][early]
    assert np.abs(disp - disp[0]).max() < DEFAULT_SLIDING.departure_m


def test_measured_ground_reactions_match_the_statics_before_the_onset(slide_run):
    """Foot normal and tangential forces (mj_contactForce, summed per base; the active base's
    tangential force is its drive's) against ground_reactions at the measured state."""
    c = slide_run
    robot, L = c["robot"], c["res"].log
    sel = (L["time"] >= SETTLE_T) & (L["time"] < c["t_star"])
    gr = ground_reactions(robot, L["rho"][sel], L["pose"][sel], L["tau"][sel])
    fb = np.asarray(c["res"].header["names"]["foot_base"])
    N = np.stack([L["foot_force"][sel][:, fb == j].sum(1) for j in range(2)], -1)
    H = np.stack([L["foot_tangential"][sel][:, fb == j].sum(1) for j in range(2)], -1) + L["drive_force"][sel]
    weight = robot.arrays.base_mass * robot.gravity
    assert np.abs(N - (gr.normal_left + gr.normal_right)).max() < REACTION_TOL * weight.min()
    assert np.abs(H - gr.horizontal).max() < REACTION_TOL * weight.min()
    active = robot.active_base
    assert np.all(L["foot_tangential"][sel][:, fb == active] == 0.0)   # wheels: no sliding friction
    assert not L["traction_limited"][sel].any()


def test_friction_log_columns_read_back(tmp_path):
    robot = resolve_robot("planar_fastkit_friction")
    rho, pose = np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0])
    w = np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    res = runner.run_scenario(robot, rho, pose, lambda t: w, duration=0.2, out=tmp_path / "run.npz")
    header, arrays = logs.read_log(res.path)
    assert header["names"]["base_hold"] == ["friction", "friction"]
    assert header["units"]["drive_force"] == "N" and header["options"]["physics"]["base_hold"] == "auto"
    for key in logs.FRICTION_ARRAYS:
        np.testing.assert_array_equal(arrays[key], res.log[key])
    assert res.events == []
    # The passive base holds on friction alone: its brake is off, its feet carry its cables' pull.
    fb = np.asarray(header["names"]["foot_base"])
    assert abs(res.log["rho"][-1, 0] - rho[0]) < 1e-5
    assert res.log["foot_tangential"][-1, fb == 0].sum() < -1.0
    assert np.all(np.abs(res.log["drive_force"][:, 1]) <= robot.bases[1].drive_force_max)


def test_rigid_option_reproduces_the_frictionless_robot_run():
    """base_hold = 'rigid' on the friction robot: the same run as the paper robot, array for array."""
    fr, plain = resolve_robot("planar_fastkit_friction"), resolve_robot("planar_fastkit")
    rho, pose = np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0])
    ramp = runner.WrenchRamp((0.0, 9.81, 0.0), (1.0, 0.0, 0.0), 20.0, t_start=0.1)
    rigid = runner.SimOptions(physics=dataclasses.replace(mjcf.DEFAULT_OPTIONS, base_hold="rigid"))
    a = runner.run_scenario(fr, rho, pose, ramp, duration=0.4, options=rigid)
    b = runner.run_scenario(plain, rho, pose, ramp, duration=0.4)
    assert set(a.log) == set(b.log) and "base_hold" not in a.header["names"]
    for key in b.log:
        if key != "active":
            np.testing.assert_array_equal(a.log[key], b.log[key], err_msg=key)
    # The friction robot's distribution also has its no-slip rows (none active here): compare by name.
    rows_a, rows_b = a.header["names"]["rows"], b.header["names"]["rows"]
    np.testing.assert_array_equal(a.log["active"][:, [rows_a.index(r) for r in rows_b]], b.log["active"])
    assert not a.log["active"][:, [i for i, r in enumerate(rows_a) if r not in rows_b]].any()
    assert [x.to_dict() for x in a.events] == [x.to_dict() for x in b.events]


def test_active_base_wheels_slip_when_the_start_asks_more_than_traction():
    """light_bases_friction at rho = (0, 2) m: mb2's cables already take ~80 % of its traction.
    Starting at 0.5 m/s^2 (10 N more) the distribution, which carries the planned base
    acceleration in its sliding rows, eases the cables' pull: no slip. Starting at 2.5 m/s^2,
    more than mu_f g = 1.96 m/s^2, no tension helps: the wheels spin, a sliding event against
    the command."""
    robot = resolve_robot("light_bases_friction")
    gentle = runner.run_base_motion(robot, (0.0, 2.0), (1.0, 1.0, 0.0), runner.BaseTrapezoid(0.3, 0.2, 0.5, t_start=0.3))
    assert gentle.events_of(Cause.SLIDING) == [], gentle.events
    profile = runner.BaseTrapezoid(0.3, 0.4, 2.5, t_start=0.3)
    res = runner.run_base_motion(robot, (0.0, 2.0), (1.0, 1.0, 0.0), profile)
    ev = res.events_of(Cause.SLIDING)
    assert [(e.subject, e.detail.split(":")[0]) for e in ev][:1] == [("mb2", "mb2 slide -x")], res.events
    assert profile.t_start <= ev[0].onset < profile.t_start + 0.05       # as the base starts
    L = res.log
    k = int(np.searchsorted(L["time"], ev[0].onset))
    assert L["traction_limited"][k:k + 20, 1].any()
    assert np.all(np.abs(L["drive_force"][:, 1]) <= L["traction_limit"][:, 1] + 1e-9)


def _synthetic(N=400, dt=1e-3, onset_step=150, accel=0.5, active=False, limited=True):
    """A base held until onset_step (fractional) then slipping at ``accel`` toward -x."""
    t = np.arange(N) * dt
    u = np.maximum(t - onset_step * dt, 0.0)
    x, v = -0.5 * accel * u * u, -accel * u
    p = 2
    log = {"time": t, "point": np.full(N, -1), "rho": np.zeros((N, p)), "rho_ref": np.zeros((N, p)),
           "rho_dot": np.zeros((N, p)), "rho_dot_ref": np.zeros((N, p)), "traction_limited": np.zeros((N, p), bool)}
    log["rho"][:, 1], log["rho_dot"][:, 1] = x, v
    log["traction_limited"][:, 1] = limited & (u > 0)
    names = {"bases": ["mb1", "mb2"], "base_hold": ["friction", "friction"], "base_active": [False, active]}
    return log, names, onset_step * dt


def test_detector_onset_within_the_step_and_no_event_for_a_lagging_drive():
    log, names, t_on = _synthetic()
    ev = sliding_events(log, names, 1e-3, DEFAULT_THRESHOLDS)
    assert [(e.cause, e.subject, e.detail.split(":")[0]) for e in ev] == [(Cause.SLIDING, "mb2", "mb2 slide -x")]
    # Speed 0.5 u, linear within the step: it passes 1e-5 m/s 20 us after the onset.
    assert abs(ev[0].onset - (t_on + DEFAULT_SLIDING.departure_speed / 0.5)) < 1e-9
    log, names, t_on = _synthetic(onset_step=150.3)             # mid-step: within that step
    assert abs(sliding_events(log, names, 1e-3, DEFAULT_THRESHOLDS)[0].onset - t_on) < 1e-3
    log, names, _ = _synthetic(active=True, limited=False)      # behind its command, traction not at its limit
    assert sliding_events(log, names, 1e-3, DEFAULT_THRESHOLDS) == []
    log, names, _ = _synthetic(active=True, limited=True)
    assert len(sliding_events(log, names, 1e-3, DEFAULT_THRESHOLDS)) == 1
    names["base_hold"] = ["rigid", "rigid"]                      # rigid holds never slide
    assert sliding_events(log, names, 1e-3, DEFAULT_THRESHOLDS) == []


@pytest.mark.parametrize("cone", ["ELLIPTIC", "PYRAMIDAL"])
def test_loop_foot_forces_equal_mj_contact_force_with_friction(cone):
    """The loop's normal and tangential foot forces (efc_force rotated by the contact frame) are
    mjcf.foot_contact_forces' (mj_contactForce); at rest the feet's friction balances the pull."""
    import mujoco

    robot = resolve_robot("planar_fastkit_friction")
    opts = dataclasses.replace(mjcf.DEFAULT_OPTIONS, cone=int(getattr(mujoco.mjtCone, f"mjCONE_{cone}")))
    m = mjcf.build_model(robot, options=opts)
    d = mjcf.make_data(m)
    idx = mjcf.model_index(m, robot)
    m.body_gravcomp[idx.platform_body] = 1.0
    feet = runner._FootForces(m, idx)
    pull = 100.0                                          # N along +x on mb1, far below mu_f m g = 736 N
    for n in range(300):
        d.qfrc_applied[idx.base_dof[0, 0]] = pull if n >= 100 else 0.0
        mujoco.mj_step(m, d)
        normal, tangential = feet.with_tangential(m, d)
        ref_n, ref_t = mjcf.foot_contact_forces(m, d, idx)
        np.testing.assert_allclose(normal, ref_n, rtol=0, atol=1e-9)
        np.testing.assert_allclose(tangential, ref_t, rtol=0, atol=1e-9)
    fb = idx.foot_base
    assert np.all(ref_n > 0) and abs(ref_t[fb == 0].sum() + pull) < 1e-6 and np.all(ref_t[fb == 1] == 0)
