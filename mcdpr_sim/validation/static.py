"""Static boundary cases: the analytic AWS boundary along a wrench ray vs the simulated onset.

Prediction (analytic, never reads the simulation):

* tipping mode: the exit s* of the ray w0 + s d from the AWS with tipping
  (``boundary.ray_exit``) and the constraint rows tight on the facet crossed
  ("c21 lower", "mb2 left tipping"); also the runner-up facet (the next exit with
  other rows) so that a ray grazing an edge where two facets meet is flagged.
* classic mode: the classic distribution (cable limits only, tensions nearest
  tau_min) does not see the bases; the onset is the first s where its tensions
  break a base's tipping half-space (m_Cl > 0: the base rocks onto its left
  contact and the right foot lifts; m_Cr < 0: the left foot lifts), found on a grid
  then by bisection, or the exit from the cables-only AWS if that comes first.

Simulation (``sim.run_scenario``, bases braked, platform held): the wrench follows
``BoundaryRamp``: hold w0 for 0.1 s, fast to 0.9 s* in 0.3 s, slowly through the
boundary to 1.06 s* in 0.5 s (0.32 s* per s: one 1 ms step is 0.032 % of s*),
then hold. The simulated onset is the first persistent event among tipping /
slack / saturation / infeasible: its ``onset`` (the physical lift-off for
tipping) mapped back to s with the ramp. The simulated rows are the rows active
in the controller's distribution at the first infeasible step, or the tipping
row matching the lifted foot.

Onset resolution: the events interpolate their onsets within the 1 ms step from the measured
quantity (``sim.events``: the unloading foot's normal force; how far the command lies beyond
the wrench the distribution reached; the elastic cable's tension or winch torque), and each case's
``ramp_phase`` (``cases.ramp_phases``) puts s* at its own point within a step: the simulation's
steps fall at t0 + n dt on the ramp's clock (``step_offset``, |t0| <= dt / 2), the ramp reaches s*
``ramp_phase`` of a step after one. Without both, every ideal case read the same +0.016 % (s* half
a step after a step, the onset at the next one); with them the onsets move by < 0.001 step
(3e-7 s*) with the phase (``sim.events``), so the onset errors are measurements. Every time in
a result (``simulated.time``, ``detected``, ``events``) is on the ramp's clock, so
``BoundaryRamp.s_at`` of it is its scale; the log's own clock is t0 behind.

Independent physics checks: at a predicted tipping facet the foot that unloads
(the right one for "left tipping") carries ~0 N in MuJoCo at the onset, and its
normal force extrapolated linearly over the slow phase reaches zero at s_phys;
while the bases stand, measured tipping margins (foot force x span) match the
analytic ones (``margins``). Every case also measures the platform's **departure**
(``departure``): the pose error (position, and the angle times ``cases.MOMENT_ARM``)
while held just inside the boundary (s in [0.97, 0.995] s*: its baseline) and the
first s from that window on where it exceeds the baseline by ``TOL.departure_m`` (0.1 mm):
a cable at its limit leaves the platform without authority in one direction.

Elastic cables (``case.cables == "elastic"``, ``sim.SimOptions.cable_model``): the cables are
winch-driven springs, so slack (measured tension below the events' threshold) and saturation
(the winch motor at its torque limit) are physics. The slow phase then runs through
S_END max(s*, s*_phys) at the same rate, s*_phys the exit from the AWS with the limits the
physics enforces (``physical_limits_robot``: 0 N below, a cable cannot push, while tau_min is
only the controller's floor; the motor's torque_max / r above). ``elastic_checks`` reports, per
cable row of the predicted facet, separately:

(a) ``measured``: the first s where the measured tension is below the slack threshold (a slack
    row) or the winch torque at its limit (a saturation row), whatever the command. Where the
    distribution released the cable to tau_min = 0 on purpose before s* (``command``: the first
    s where the command reached the row's limit), this is that release, not a boundary.
(b) ``s_infeasible``: the controller's first infeasible step. The distribution works on the same
    polytope as the analysis, so this agrees by construction, up to the ramp's timing.
(c) ``departure`` (above): the platform leaving its reference, from the measured pose alone.
and the event of that cable (``events``: a measured slack while the command asked for tension
or was infeasible; a torque limit not asked for): its onset against s* where the row's limit is
physical (tau_min = 0; torque_max = r tau_max: the cable or the motor is at a limit of physics
from s* on), against s*_phys where it is not and the physical facet has the row (tau_min > 0:
the physical cable keeps tension below tau_min, held by the winch's length loop, until the
platform has drifted enough to unload it to 0 N), against nothing ("none") where the physical
facet has other rows. Tensions are read from T_STARTUP on (the model's start-up transient).
With tau_min = 0 a cable released before s* reads its event at (b); only where the row is the
last to bind does the measured tension reach 0 at s* itself. ``sag``: how far the elastic platform sits from its reference while held (the winch
compensates the stretch tau L / EA; without that the platform would sag by about
pinv(W^T) (tau L / EA), the estimate ``uncompensated_m``, within a factor 1.5 of runs with the
compensation off) and how much either sag moves the analytic boundary (``s_shift_*_rel``): what
the analysis would miss by assuming the reference pose.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from mcdpr_sim.analytic.boundary import ray_exit, ray_exits
from mcdpr_sim.analytic.geometry import wrench_matrix
from mcdpr_sim.analytic.statics import OTHER_FOOT, base_halfspaces, base_row_names, tipping_row_name
from mcdpr_sim.control.tension import Mode, distribute
from mcdpr_sim.robot import Robot
from mcdpr_sim.sim.events import DEFAULT_THRESHOLDS, Cause
from mcdpr_sim.sim.runner import SimOptions, run_scenario

from .cases import MOMENT_ARM, StaticCase, case_dict, robot_named, weight_wrench
from .margins import tipping_margin_error, weight_moment
from .tolerances import TOL

#: Ramp shape, in units of the predicted boundary s* and in s (module doc).
S_FAST, S_END = 0.90, 1.06
T_HOLD, T_FAST, T_SLOW = 0.1, 0.3, 0.5
#: s simulated after the slow phase: an infeasible event is reported at its first step
#: (20 ms persistence); a lift-off is detected once the foot is 0.2 mm up (~0.1-0.2 s).
T_AFTER = {"tipping": 0.05, "classic": 0.4}
#: s, the simulation step of every case (``SimOptions``' default physics): the ramp phase's unit.
DT = SimOptions().physics.timestep
#: Classic-mode root search: grid points along [0, s_cable] before bisection.
N_GRID = 400
CONTROLLER_CAUSES = (Cause.TIPPING, Cause.SLACK, Cause.SATURATION, Cause.INFEASIBLE, Cause.SLIDING)
#: A second boundary the slow phase runs through (s*_phys) is reached at most at this many s*.
S_REACH_MAX = 1.6
#: Held window (units of s*): the platform's baseline pose error just inside the boundary.
HOLD_WINDOW = (0.97, 0.995)
#: m, a departure that has certainly happened (reported beside the TOL.departure_m onset).
DEPARTURE_LOST_M = 1e-3
#: N, a command within this of a cable limit is at the limit (the distribution's round-off).
COMMAND_TOL_N = 1e-6
#: s; the elastic model's start-up transient (the bases settle ~14 um into their contacts: a few N
#: on the short cables for ~20 ms, ``mjcf.winch``) is over: tensions are looked at from here on.
T_STARTUP = 0.05


@dataclass(frozen=True)
class BoundaryRamp:
    """w(t) = w0 + s(t) d (N, N, N m); s(t) piecewise linear: 0 until t_hold, s_fast at
    t_hold + t_fast, s_end at t_hold + t_fast + t_slow, then held (units of d)."""

    w0: tuple[float, float, float]
    direction: tuple[float, float, float]
    s_fast: float
    s_end: float
    t_hold: float = T_HOLD
    t_fast: float = T_FAST
    t_slow: float = T_SLOW

    def s_at(self, t: float) -> float:
        t1, t2 = self.t_hold + self.t_fast, self.t_hold + self.t_fast + self.t_slow
        if t <= self.t_hold:
            return 0.0
        if t <= t1:
            return self.s_fast * (t - self.t_hold) / self.t_fast
        return self.s_fast + (self.s_end - self.s_fast) * (min(t, t2) - t1) / self.t_slow

    def time_of(self, s: float) -> float:
        """First time (s) the ramp reaches scale s (inf beyond s_end)."""
        if s <= self.s_fast:
            return self.t_hold + self.t_fast * max(s, 0.0) / self.s_fast
        if s <= self.s_end:
            return self.t_hold + self.t_fast + self.t_slow * (s - self.s_fast) / (self.s_end - self.s_fast)
        return math.inf

    @property
    def t_end(self) -> float:
        return self.t_hold + self.t_fast + self.t_slow

    def __call__(self, t: float) -> np.ndarray:
        return np.asarray(self.w0, float) + self.s_at(t) * np.asarray(self.direction, float)

    def s_of(self, t: np.ndarray) -> np.ndarray:
        """``s_at`` of every time in t (N,) s."""
        t1 = self.t_hold + self.t_fast
        return np.interp(np.asarray(t, float), [self.t_hold, t1, t1 + self.t_slow], [0.0, self.s_fast, self.s_end])


def step_offset(ramp: BoundaryRamp, s_star: float, phase: float, dt: float = DT) -> float:
    """t0 (s, |t0| <= dt / 2): the ramp-clock time of the simulation's first step such that its
    steps t0 + n dt pass s* ``phase`` (in [0, 1)) of a step after one of them. Rounded to 1e-12 s, so
    that phase 0.5 is the unshifted grid of the ramps before phases (s* at 0.7125 s)."""
    t_star = ramp.time_of(s_star)
    k = round((t_star - phase * dt) / dt)
    return round(t_star - (k + phase) * dt, 12) + 0.0          # + 0.0: no -0.0 in the JSON


def ramp_for(w0, d, s_star: float, s_reach: float | None = None) -> BoundaryRamp:
    """The ramp of a case with boundary s_star: fast to S_FAST s*, then at (S_END - S_FAST) s* per
    T_SLOW through S_END s*, or through S_END s_reach when a second boundary s_reach > s* is compared
    too (at most S_REACH_MAX s*; +inf: that far)."""
    reach = s_star if s_reach is None else min(max(float(s_reach), s_star), S_REACH_MAX * s_star)
    if reach == s_star:
        return BoundaryRamp(tuple(w0), tuple(d), S_FAST * s_star, S_END * s_star)
    s_fast, s_end = S_FAST * s_star, S_END * reach
    return BoundaryRamp(tuple(w0), tuple(d), s_fast, s_end, t_slow=T_SLOW * (s_end - s_fast) / ((S_END - S_FAST) * s_star))


# --------------------------------------------------------------------------- prediction


def facet_exits(robot: Robot, rho, pose, w0, d, *, tipping: bool = True) -> list[tuple[float, tuple[str, ...]]]:
    """Every AWS facet the ray w0 + s d crosses at s > 0, as (s, sorted tight row names), by
    increasing s (``boundary.ray_exits``): the runner-up tells how close the ray passes to an edge."""
    return [(e.s_star, tuple(sorted(e.constraints)))
            for e in ray_exits(robot, np.asarray(rho, float), np.asarray(pose, float), w0, d, tipping=tipping)]


def kind_of(row: str) -> str:
    """Event kind a constraint row predicts: 'tipping', 'sliding' ('<base> slide +x'), 'saturation'
    (upper) or 'slack' (lower)."""
    if row.endswith("tipping"):
        return "tipping"
    return "sliding" if " slide " in row else "saturation" if row.endswith("upper") else "slack"


def _runner_up(exits, rows) -> tuple[float | None, list[str]]:
    for s, r in exits:
        if set(r) != set(rows):
            return s, list(r)
    return None, []


def predict_tipping_mode(robot: Robot, rho, pose, w0, d) -> dict:
    """Analytic boundary with the tipping-aware distribution: s*, rows, kinds, runner-up facet."""
    ex = ray_exit(robot, rho, pose, w0, d)
    rows = sorted(ex.constraints)
    s2, rows2 = _runner_up(facet_exits(robot, rho, pose, w0, d), rows)
    return {"s": ex.s_star, "rows": rows, "kinds": sorted({kind_of(r) for r in rows}),
            "runner_up_s": s2, "runner_up_rows": rows2,
            "gap_rel": None if s2 is None or not math.isfinite(ex.s_star) else (s2 - ex.s_star) / ex.s_star,
            "status": ex.status}


def _base_violation(robot: Robot, rho, pose, w, tau_ref) -> np.ndarray:
    """(..., t) G tau - h of the base rows (``statics.base_row_names``: [m_Cl_j, -m_Cr_j] per base j
    in N m, then H - mu_f N, -H - mu_f N per friction-held base in N) at the classic distribution's
    tensions for w (> 0: that base tips or slides)."""
    w = np.asarray(w, float)
    batch = w.shape[:-1]
    # Writable copies: the compiled kernels do not take read-only (broadcast) arrays.
    R = np.array(np.broadcast_to(rho, batch + (robot.n_bases,)))
    P = np.array(np.broadcast_to(pose, batch + (3,)))
    tau = distribute(robot, R, P, np.array(w), mode=Mode.CLASSIC, tau_ref=np.array(tau_ref, float)).tau
    hs = base_halfspaces(robot, R, P)
    return np.einsum("...kq,...q->...k", hs.G, tau) - hs.h


def classic_tipping_onset(robot: Robot, rho, pose, w0, d, tau_ref, s_max: float) -> tuple[float, int] | None:
    """First s in (0, s_max] where the classic distribution tips or slides a base, and the violated
    base row (index into ``statics.base_row_names``); None if it never does."""
    S = np.linspace(0.0, s_max, N_GRID + 1)
    V = _base_violation(robot, rho, pose, w0 + S[:, None] * d, tau_ref).max(-1)
    bad = np.flatnonzero(V > 0)
    if bad.size == 0:
        return None
    i = int(bad[0])
    if i == 0:
        return 0.0, int(np.argmax(_base_violation(robot, rho, pose, w0, tau_ref)))
    lo, hi = S[i - 1], S[i]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _base_violation(robot, rho, pose, w0 + mid * d, tau_ref).max() > 0:
            hi = mid
        else:
            lo = mid
    row = int(np.argmax(_base_violation(robot, rho, pose, w0 + hi * d, tau_ref)))
    return float(hi), row


def tipping_row(robot: Robot, row: int) -> str:
    """Name of base row ``row`` of aws.tension_set: '<base> left|right tipping' (2 j, 2 j + 1), then
    '<base> slide -x|+x' of the friction-held bases."""
    return base_row_names(robot)[row]


def lifted_foot(row_name: str) -> str:
    """The foot that lifts when a tipping row ('<base> <contact> tipping') is crossed."""
    return OTHER_FOOT[row_name.split()[1]]


def predict_classic_mode(robot: Robot, rho, pose, w0, d, tau_ref) -> dict:
    """Analytic onset with the classic distribution: the first base tipping or sliding, or the cable-AWS exit."""
    cab = ray_exit(robot, rho, pose, w0, d, tipping=False)
    exits = facet_exits(robot, rho, pose, w0, d, tipping=False)
    s_cab, rows_cab = cab.s_star, sorted(cab.constraints)
    tip = classic_tipping_onset(robot, rho, pose, w0, d, tau_ref, s_cab) if math.isfinite(s_cab) else None
    if tip is not None and tip[0] <= 0.0:
        return {"s": 0.0, "rows": [tipping_row(robot, tip[1])], "kinds": [kind_of(tipping_row(robot, tip[1]))],
                "runner_up_s": None,
                "runner_up_rows": [], "gap_rel": None, "status": int(cab.status), "standing_at_w0": False}
    if tip is not None:
        s, rows = tip[0], [tipping_row(robot, tip[1])]
        # Runner-up: another base row (tipping, sliding), or the cable exit.
        viol = _base_violation(robot, rho, pose, w0 + s_cab * d, tau_ref)
        s2, rows2 = s_cab, rows_cab
        others = [r for r in range(viol.shape[-1]) if r != tip[1] and viol[r] > 0]
        for r in others:   # bisection of the other rows' own crossings (rare: two bases tipping together)
            lo, hi = s, s_cab
            f = lambda x, r=r: _base_violation(robot, rho, pose, w0 + x * d, tau_ref)[r]   # noqa: E731
            if f(lo) > 0:
                s2, rows2 = s, [tipping_row(robot, r)]
                break
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if f(mid) > 0 else (mid, hi)
            if hi < s2:
                s2, rows2 = hi, [tipping_row(robot, r)]
    else:
        s, rows = s_cab, rows_cab
        s2, rows2 = _runner_up(exits, rows)
    return {"s": s, "rows": rows, "kinds": sorted({kind_of(r) for r in rows}), "runner_up_s": s2,
            "runner_up_rows": rows2, "gap_rel": None if s2 is None or not s > 0 else (s2 - s) / s,
            "status": int(cab.status), "standing_at_w0": True}


def physical_limits_robot(robot: Robot) -> Robot:
    """The robot with the cable limits that winch-driven elastic cables have in physics: 0 N below (a
    cable cannot push; tau_min is the controller's floor) and torque_max / drum_radius above (the
    motor's torque limit; tau_max itself when torque_max = r tau_max, the default)."""
    cables = []
    for c, p in zip(robot.cables, robot.winch_params()):
        top = float(p.torque_max) / float(p.drum_radius)
        cables.append(dataclasses.replace(c, tau_min=0.0, tau_max=c.tau_max if math.isclose(top, c.tau_max, rel_tol=1e-9)
                                          else top))
    return dataclasses.replace(robot, cables=tuple(cables))


def predict_physical(robot: Robot, rho, pose, w0, d, mode: Mode, pred: dict) -> dict:
    """Exit s*_phys of the ray from the AWS with the physical cable limits (``physical_limits_robot``)
    and its rows: where an elastic cable really goes slack or its winch saturates; the prediction
    ``pred`` itself where those limits are the robot's (tipping mode)."""
    phys = physical_limits_robot(robot)
    if mode is Mode.TIPPING and all(a.tau_min == b.tau_min and a.tau_max == b.tau_max
                                    for a, b in zip(robot.cables, phys.cables)):
        return {"s": pred["s"], "rows": list(pred["rows"])}
    ex = ray_exit(phys, rho, pose, w0, d, tipping=mode is Mode.TIPPING)
    return {"s": ex.s_star, "rows": sorted(ex.constraints)}


# --------------------------------------------------------------------------- simulation


def _on_ramp_clock(e, t0: float) -> dict:
    """An event (simulation clock) as a result's dict, its times on the ramp's clock (+ t0, s)."""
    d = e.to_dict()
    d.update(time=e.time + t0, onset=e.onset + t0, end=None if e.end is None else e.end + t0)
    return d


def _first_event(res):
    evs = [e for e in res.events if e.cause in CONTROLLER_CAUSES]
    return min(evs, key=lambda e: (e.onset, e.time)) if evs else None


def _sim_rows(res, ev, robot: Robot) -> tuple[list[str], int | None]:
    """Rows the simulation names for its first event, and the step of its onset."""
    names = res.header["names"]
    t = res.log["time"]
    if ev.cause == Cause.TIPPING:
        lifted = "left" if ev.detail.startswith("left") else "right"     # events.py: "<side> foot lifted"
        return [tipping_row_name(ev.subject, OTHER_FOOT[lifted])], int(np.searchsorted(t, ev.onset))
    if ev.cause == Cause.SLIDING:                                        # sim.sliding: "<base> slide ±x: ..."
        return [ev.detail.split(":")[0].strip()], int(np.searchsorted(t, ev.onset))
    inf = [e for e in res.events if e.cause == Cause.INFEASIBLE]
    e = min(inf, key=lambda e: e.time) if inf else ev
    step = int(e.step)
    rows = [r for r, a in zip(names["rows"], res.log["active"][step]) if a]
    return sorted(rows), step


def _foot_check(robot: Robot, res, ramp: BoundaryRamp, rows: list[str], step: int) -> list[dict]:
    """For each predicted tipping row: the MuJoCo normal force of the feet that unload (every foot
    but the pivot) at the onset step (N, and relative to m_b g), and the scale s_unload where they
    first carried < 0.1 % of m_b g together (0 if they did from the start: a distribution that
    sits on the tipping row while feasible)."""
    names = res.header["names"]
    out = []
    t = res.log["time"]
    for r in rows:
        if kind_of(r) != "tipping":
            continue
        base = r.split()[0]
        j = robot.base_index(base)
        foot = lifted_foot(r)
        pivot = names["foot_left" if foot == "right" else "foot_right"][j]
        others = [f for f, b in enumerate(names["foot_base"]) if b == j and f != pivot]
        N = res.log["foot_force"][:, others].sum(axis=1)      # every foot but the pivot: lift-off at 0
        weight = robot.bases[j].mass * robot.gravity
        k = min(step, len(N) - 1)
        low = np.flatnonzero((t > 0.5 * ramp.t_hold) & (N < 1e-3 * weight))
        out.append({"row": r, "foot": f"{base} {foot}", "force_at_onset_N": float(N[k]),
                    "force_rel": float(N[k] / weight),
                    "s_unload": float(ramp.s_at(t[low[0]])) if low.size else None})
    return out


def seated_steps(res, steps: np.ndarray, clearance_m: float = 5e-6, settle_s: float = 0.05) -> np.ndarray:
    """The steps of ``steps`` where every foot is on the floor (clearance below 5 um; a loaded
    foot sits ~1 um into it) and has been for ``settle_s``: a base held at the verge of tipping
    (its tipping row tight while feasible) creeps up by microns, and when it rocks back the
    landing's contact forces are an impact, not statics."""
    names = res.header["names"]
    c = res.log["foot_clearance"]
    cols = np.concatenate([names["foot_left"], names["foot_right"]])
    up = (c[:, cols] > clearance_m).any(-1)
    n = max(int(round(settle_s / res.header["dt"])), 1)
    recent = np.convolve(up.astype(float), np.ones(n), mode="full")[: len(up)] > 0
    return steps[~recent[steps]]


def pose_error(log: dict) -> np.ndarray:
    """(N,) m: max(|p_ref - p|, MOMENT_ARM |phi_ref - phi|) (the direction sphere's scaling, ``cases``)."""
    e = np.asarray(log["pose_ref"]) - np.asarray(log["pose"])
    ang = np.abs((e[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    return np.maximum(np.hypot(e[:, 0], e[:, 1]), MOMENT_ARM * ang)


def _first(s_rel: np.ndarray, mask: np.ndarray) -> float | None:
    k = np.flatnonzero(mask)
    return float(s_rel[k[0]]) if k.size else None


def departure(log: dict, ramp: BoundaryRamp, s_star: float) -> dict:
    """The platform leaving its reference (module doc): baseline pose error (max, mean) held in
    HOLD_WINDOW, the first s / s* from that window on where it exceeds the baseline by
    TOL.departure_m and where it exceeds DEPARTURE_LOST_M, the error at the end (m). The search
    starts at the window: the fast phase's transient (up to 0.2 mm with elastic cables) has
    settled there, and a departure before it would show in the baseline itself."""
    t = np.asarray(log["time"])
    e = pose_error(log)
    s_rel = ramp.s_of(t) / s_star
    held = (s_rel >= HOLD_WINDOW[0]) & (s_rel <= HOLD_WINDOW[1]) & (t > ramp.t_hold + ramp.t_fast)
    base = float(e[held].max()) if held.any() else 0.0
    after = (s_rel >= HOLD_WINDOW[0]) & (t > ramp.t_hold + ramp.t_fast)
    return {"threshold_m": TOL.departure_m, "baseline_m": base,
            "baseline_mean_m": float(e[held].mean()) if held.any() else 0.0,
            "s_rel": _first(s_rel, after & (e > base + TOL.departure_m)),
            "s_rel_lost": _first(s_rel, after & (e > DEPARTURE_LOST_M)),
            "error_at_end_m": float(e[-1]) if e.size else 0.0}


def _event_rel(res, cause: Cause, subject: str | None, ramp: BoundaryRamp, s_star: float) -> float | None:
    evs = [e for e in res.events if e.cause == cause and (subject is None or e.subject == subject)]
    return ramp.s_at(min(e.onset for e in evs)) / s_star if evs else None


def elastic_checks(robot: Robot, res, ramp: BoundaryRamp, pred: dict, phys: dict, rho, pose, w0, d,
                   mode: Mode) -> dict:
    """The elastic-cable checks of a simulated case (module doc): per cable row of the predicted
    facet (a) ``measured``, the distribution's ``command`` at the limit, ``floor_lost`` (tau_min > 0:
    measured below tau_min - threshold), the cable's ``event`` and its error against its
    ``reference`` and the platform's pose error then (m), the extreme tension (N) and winch torque
    (fraction of torque_max) beyond s*; (b) ``s_infeasible_rel``; the first slack
    and saturation events of any cable; ``sag``. Scales are s / s* (1 = the predicted boundary)."""
    L, names = res.log, res.header["names"]
    th = DEFAULT_THRESHOLDS
    thr = th.slack_tension_N
    s_star = pred["s"]
    t = np.asarray(L["time"])
    s_rel = ramp.s_of(t) / s_star
    a = robot.arrays
    tmax_w, radius = np.asarray(names["torque_max"], float), np.asarray(names["drum_radius"], float)
    phys_rel = phys["s"] / s_star
    k_b = int(min(np.searchsorted(s_rel, 1.0), max(len(t) - 1, 0)))     # first step at or beyond s*
    beyond = s_rel >= 1.0
    live = t >= T_STARTUP
    err = pose_error(L)

    def error_at(rel):
        return None if rel is None else float(err[min(int(np.searchsorted(s_rel, rel)), len(err) - 1)])
    rows = []
    for row in pred["rows"]:
        kind = kind_of(row)
        if kind == "tipping":
            continue
        cab = row.split()[0]
        i = names["cables"].index(cab)
        T, cmd, torque = L["tau"][:, i], L["tau_cmd"][:, i], np.abs(L["winch_torque"][:, i])
        if kind == "slack":
            command = _first(s_rel, live & (cmd <= a.tau_min[i] + COMMAND_TOL_N))
            measured = _first(s_rel, live & (T < thr))
            floor = _first(s_rel, live & (T < a.tau_min[i] - thr)) if a.tau_min[i] > thr else None
            event = _event_rel(res, Cause.SLACK, cab, ramp, s_star)
            physical = a.tau_min[i] == 0.0
        else:
            command = _first(s_rel, live & (cmd >= a.tau_max[i] - COMMAND_TOL_N))
            measured = _first(s_rel, live & (torque >= tmax_w[i] * (1.0 - th.torque_limit_tol)))
            floor = None
            event = _event_rel(res, Cause.SATURATION, cab, ramp, s_star)
            physical = math.isclose(tmax_w[i] / radius[i], a.tau_max[i], rel_tol=1e-9)
        # A row whose limit is physical (tau_min = 0; torque_max = r tau_max) is at that limit from s* on.
        # A floor tau_min > 0 is the controller's: the physics holds the platform on to s*_phys, where the
        # physical facet's rows reach their limits; a row not on it has no prediction.
        if physical or phys_rel == 1.0:
            ref, ref_rel = "s_star", 1.0
        elif row in phys["rows"]:
            ref, ref_rel = "s_physical", phys_rel
        else:
            ref, ref_rel = "none", math.nan
        rows.append({"row": row, "cable": cab, "kind": kind, "command_rel": command, "measured_rel": measured,
                     "floor_lost_rel": floor, "event_rel": event, "reference": ref,
                     "event_error_rel": None if event is None or not math.isfinite(ref_rel) else event / ref_rel - 1.0,
                     "tension_at_boundary_N": float(T[k_b]), "command_at_boundary_N": float(cmd[k_b]),
                     "min_tension_beyond_N": float(T[beyond].min()) if beyond.any() else float(T[-1]),
                     "max_tension_beyond_N": float(T[beyond].max()) if beyond.any() else float(T[-1]),
                     "max_torque_beyond_rel": float(torque[beyond].max() / tmax_w[i]) if beyond.any() else 0.0,
                     "pose_error_at_event_m": error_at(event)})
    return {"s_physical_rel": phys_rel, "physical_rows": phys["rows"], "threshold_N": thr,
            "cables": rows, "s_infeasible_rel": _event_rel(res, Cause.INFEASIBLE, None, ramp, s_star),
            "first_slack_rel": _event_rel(res, Cause.SLACK, None, ramp, s_star),
            "first_saturation_rel": _event_rel(res, Cause.SATURATION, None, ramp, s_star),
            "sag": _sag(robot, L, ramp, s_star, rho, pose, w0, d, mode)}


def _sag(robot: Robot, L: dict, ramp: BoundaryRamp, s_star: float, rho, pose, w0, d, mode: Mode) -> dict:
    """Where the elastic platform sits while held (end of HOLD_WINDOW) and what a sag does to s*."""
    t = np.asarray(L["time"])
    s_rel = ramp.s_of(t) / s_star
    held = np.flatnonzero((s_rel >= HOLD_WINDOW[0]) & (s_rel <= HOLD_WINDOW[1]) & (t > ramp.t_hold + ramp.t_fast))
    k = int(held[-1]) if held.size else len(t) - 1
    EA = np.array([p.axial_stiffness for p in robot.winch_params()])
    stretch = np.asarray(L["tau"][k]) * np.asarray(L["length"][k]) / EA
    dp = -np.linalg.pinv(wrench_matrix(robot, rho, pose).T) @ stretch      # rigid cables lengthened by the stretch
    pose_meas = np.asarray(L["pose"][k], float)
    e = pose_meas - np.asarray(pose, float)

    def shift(p):
        if mode is not Mode.TIPPING:
            return None
        try:
            s = ray_exit(robot, rho, p, w0, d).s_star
        except ValueError:                        # a sagged pose the analysis refuses: no number
            return None
        return float(s / s_star - 1.0) if math.isfinite(s) else None
    return {"measured_m": float(np.hypot(e[0], e[1])), "measured_phi_rad": float(abs(e[2])),
            "stretch_max_m": float(stretch.max()), "uncompensated_m": float(np.hypot(dp[0], dp[1])),
            "uncompensated_phi_rad": float(abs(dp[2])), "s_shift_measured_rel": shift(pose_meas),
            "s_shift_uncompensated_rel": shift(np.asarray(pose, float) + dp)}


def run_static_case(case: StaticCase) -> dict:
    """Predict, simulate and compare one static case; a JSON-ready dict (see the module doc)."""
    t_wall = time.perf_counter()
    robot = robot_named(case.robot)
    rho, pose, d = np.array(case.rho), np.array(case.pose), np.array(case.direction)
    w0 = weight_wrench(robot)
    mode = Mode(case.mode)
    tau_ref = robot.arrays.tau_min.copy() if mode is Mode.CLASSIC else None
    out = {"case": case_dict(case), "name": case.name, "kind": "static"}
    pred = (predict_tipping_mode(robot, rho, pose, w0, d) if mode is Mode.TIPPING
            else predict_classic_mode(robot, rho, pose, w0, d, tau_ref))
    out["predicted"] = pred
    if not (math.isfinite(pred["s"]) and pred["s"] > 0):
        out["skipped"] = ("the ray never leaves the AWS" if not math.isfinite(pred["s"])
                          else "a base already tips at the weight wrench (classic distribution)")
        return out
    s_star = pred["s"]
    elastic = case.cables == "elastic"
    phys = predict_physical(robot, rho, pose, w0, d, mode, pred) if elastic else None
    ramp = ramp_for(w0, d, s_star, phys["s"] if elastic else None)
    t0 = step_offset(ramp, s_star, case.ramp_phase)
    # The program on the simulation's clock (its step n at ramp time t0 + n dt): every log time and
    # event below is on that clock, every time in the result on the ramp's (module doc).
    sim_ramp = dataclasses.replace(ramp, t_hold=ramp.t_hold - t0)
    out["ramp"] = {"s_fast": ramp.s_fast, "s_end": ramp.s_end, "t_slow": ramp.t_slow, "phase": case.ramp_phase,
                   "t0": t0}
    res = run_scenario(robot, rho, pose, sim_ramp, mode=mode, duration=sim_ramp.t_end + T_AFTER[case.mode],
                       tau_ref=tau_ref, options=SimOptions(cable_model=case.cables))
    ev = _first_event(res)
    simd = {"stop": asdict(res.stop), "events": [_on_ramp_clock(e, t0) for e in res.events[:8]]}
    if ev is None:
        simd.update({"s": None, "rows": [], "kinds": [], "cause": None})
        step = len(res.log["time"])
    else:
        rows, step = _sim_rows(res, ev, robot)
        inf = [e for e in res.events if e.cause == Cause.INFEASIBLE]
        simd["controller_s"] = ramp.s_at(min(e.onset for e in inf) + t0) if inf else None
        simd.update({"s": ramp.s_at(ev.onset + t0), "time": ev.onset + t0, "detected": ev.time + t0,
                     "cause": ev.cause.value, "subject": ev.subject, "detail": ev.detail, "rows": rows,
                     "kinds": sorted({kind_of(r) for r in rows})})
    out["simulated"] = simd
    err = None if simd["s"] is None else (simd["s"] - s_star) / s_star
    out["onset_error_rel"] = err
    out["rows_exact"] = set(simd["rows"]) == set(pred["rows"])
    out["rows_match"] = bool(simd["rows"]) and set(pred["rows"]) <= set(simd["rows"])
    out["extra_rows"] = sorted(set(simd["rows"]) - set(pred["rows"]))
    out["kind_match"] = bool(simd["kinds"]) and set(pred["kinds"]) <= set(simd["kinds"])
    # Physics: the predicted tipping contact unloads (tipping mode) ...
    if mode is Mode.TIPPING and ev is not None:
        out["foot_check"] = _foot_check(robot, res, sim_ramp, pred["rows"], step)
    # ... and while the bases stand, the measured tipping margins equal the analytic ones.
    t = res.log["time"]
    t_on = ev.onset if ev is not None else sim_ramp.t_end
    standing = np.flatnonzero((t > sim_ramp.t_hold) & (t < t_on - 0.005))
    seated = seated_steps(res, standing)
    out["tip_margins"] = tipping_margin_error(robot, res.log, res.header["names"], seated)
    out["tip_margins"]["rocking_fraction"] = 1.0 - seated.size / max(standing.size, 1)
    pos_err = res.tracking_error()[standing] if standing.size else np.zeros(1)
    out["tracking_error_max_m"] = float(pos_err.max())
    out["weight_moment_Nm"] = weight_moment(robot).tolist()
    out["departure"] = departure(res.log, sim_ramp, s_star)
    if elastic:
        out["elastic"] = elastic_checks(robot, res, sim_ramp, pred, phys, rho, pose, w0, d, mode)
    out["wall_s"] = time.perf_counter() - t_wall
    return out
