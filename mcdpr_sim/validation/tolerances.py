"""What counts as agreement between the analytic prediction and the simulation, and why.

Every tolerance carries its reason; the campaign summary, the report and the
regression tests read them from here (one place, no nested conditionals).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerance:
    """Agreement tolerances (SI units unless relative)."""

    #: Static onset vs the analytic boundary, relative to s* (the distance of the boundary
    #: from the weight wrench along the ray). The ramp's slow phase moves 0.32 s* per s, so
    #: one 1 ms step is 0.032 % of s*; onsets are interpolated within the step and the ramps'
    #: phases spread over it (resolution ~3e-7 s*, ``sim.events``), and the ideal cases measure
    #: median 0.0001 %, worst 0.002 % (144 cases). 1 % is the issue's target (30 steps of the
    #: ramp), kept: it bounds model differences, not the step.
    onset_rel: float = 0.01
    #: Foot normal force of the predicted tipping contact at the controller's onset,
    #: relative to the base's weight m_b g: at a tipping facet that contact carries nothing
    #: (MuJoCo's static tipping error is 0.006 % of the weight moment, mjcf.PhysicsOptions;
    #: the onset step adds 0.032 % of the ramp). 1 % leaves room for the contact's soft
    #: solver (solref 2-5 ms) still settling under the ramp.
    foot_force_rel: float = 0.01
    #: Measured tipping margin (foot force x contact span) vs the analytic one at the same
    #: state, relative to the base's weight moment m_b g d / 2, while the base stands. The
    #: statics are exact; what is left is the contact solver's softness and the 1 ms lag
    #: between the logged state and the step's contact forces. 1 %.
    tip_margin_rel: float = 0.01
    #: Capacity margin predicted at the plan's reference vs recomputed at the simulator's
    #: measured state (N, mixed N and N m). The platform tracks within ~0.1 mm and the base
    #: within ~3 mm of its plan (tests/sim/test_sim.py); mu changes ~1 N per 10 mm of base
    #: position on the paper case, so 0.5 N.
    mu_track_abs: float = 0.5
    #: Trajectory event time vs the predicted first crossing of mu = 0 at the reference
    #: (s): the crossing moves by the tracking error (~0.1 mm) only; 1 ms of the log's step,
    #: the 20 ms persistence does not delay an infeasible event's start. 10 ms.
    traj_onset_s: float = 0.01
    #: A ray is 'grazing' (two facets almost equally close) when the runner-up facet's exit
    #: is within this relative distance of s*: a 1 % onset error could then pick either.
    grazing_rel: float = 0.01
    #: Elastic cables (issue 12): the onset of a cable's physical slack or winch saturation event vs
    #: the predicted boundary, relative to it (the issue's bound). Beyond one ramp step (0.032 %)
    #: the elastic model adds the tension tracking under the moving load (~0.5 N, the events' slack
    #: threshold) and the winch loops' lag (a few ms: ~0.1 % of s*). 2 %.
    elastic_onset_rel: float = 0.02
    #: No slack event may start below this fraction of s* (the issue's bound): the distribution keeps
    #: every cable at or above its tau_min inside the AWS, so an earlier slack is a physical loss of
    #: tension the analysis does not predict.
    early_slack_rel: float = 0.9
    #: m, departure of the platform from its reference: the pose error (position, and the angle times
    #: ``cases.MOMENT_ARM``) above its own level while held just inside the boundary (the elastic
    #: cables' tracking under the moving load: 10-80 um; ideal: < 1 um). 0.1 mm is above both and
    #: reached within ~1 % of s* after the boundary on the FASTKIT.
    departure_m: float = 1e-4


TOL = Tolerance()


@dataclass(frozen=True)
class TwistTolerance:
    """Agreement and acceptance tolerances of the twist ramps, with their reasons."""

    #: Onset vs s*, relative (the issue's bound). The winch controller feeds the planned drum speed
    #: forward, the drive holds it at its limit within 0.1 % (the event's speed_limit_tol reads the
    #: onset 0.1 % early) and the stretch compensation asks tau / EA (< 0.05 %) more; measured
    #: within 0.1 % of s*.
    onset_rel: float = 0.02
    #: No speed event before this fraction of s* (the issue's "nothing early").
    early: float = 0.9
    #: Runner-up facet beyond s* (relative): closer, two speed limits are reached within the
    #: 2 % bound of each other and the first cable is a coin toss.
    runner_up_rel: float = 0.03
    #: Capacity margin (N) of the reference's required wrench along the ramp: the platform's
    #: acceleration must stay feasible, or slack / saturation would come first.
    mu_min: float = 1.0
    #: The reference's own cable speeds (with its base speed, ``ats.cable_rates``) must first reach a
    #: limit within this (relative to s*) of the ATS exit, on a cable the exit names: only then
    #: does the ramp use the base freedom the ATS credits it with (a rate-limited base may lag
    #: the speed that would keep its cables within their limits). Held bases meet it exactly.
    kinematic_rel: float = 1e-3
    #: Shortest cable (m) and platform clearance inside the exits' span (m) along the ramp: the
    #: stiffest modes of short cables ring at hundreds of Hz (mjcf.winch notes).
    cable_min: float = 0.3
    clearance: float = 0.05


TWIST_TOL = TwistTolerance()
