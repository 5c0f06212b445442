"""Events of a simulated run: base tipping, cable slack, tension and speed saturation, tracking,
instability.

Every event is a condition that held for at least ``Thresholds.persistence_s`` (20 ms,
20 steps at 1 kHz): one step is never trusted (DESIGN.md, MuJoCo notes). An event
starts at the first step of the persistent run and ends when the condition has been
false for ``release_s`` (hysteresis in time: a flicker does not open a second event).

Conditions, per step, from the run's log (``sim`` writes it). The cable events depend on the
run's cable model (``names["cable_model"]``, absent: ideal). Ideal cables are force sources whose
force is the command, so their events can only restate the controller's; elastic cables are
physics (``mjcf.winch``), and their events come from measured quantities alone: the cable's
spring-damper force, the motor's applied torque, the drum's speed.

================  ==========  =================================================================
cause             subject     condition
================  ==========  =================================================================
tipping           base        one of its extreme feet is off the floor: foot clearance
                              (``mj_geomDistance``) > ``foot_clearance_m`` and |base tilt| >
                              ``tilt_rad``, the tilt turning away from that foot. ``onset`` is
                              when the base last came to rest on its pivot alone (the other
                              extreme foot) before the event: when the last other foot of the
                              base to carry force unloaded (the physical lift-off, comparable to
                              the analytic tipping moment crossing zero), interpolated within
                              the step (``_reached``: the contact clamps the force at 0 N, so
                              the trend of its last two loaded steps is followed to zero). With
                              three or more feet an inner foot unloading earlier is not the onset.
slack             cable       ideal: the distribution was infeasible with the cable's lower-limit
                              row active (its tension is needed below tau_min), or the measured
                              tension is below tau_min - ``tension_tol_N``. ``onset``: when the
                              command left the feasible set (``_left_feasible``), or when the
                              tension crossed that level (``_reached``).
                              elastic: the measured tension is below ``slack_tension_N`` while
                              the winch is not paying out on purpose: the command asks for at
                              least that much, or the distribution could not meet its request
                              (then the command is only the closest feasible one, not an
                              intent: a cable lost there was not released). A feasible command
                              below the threshold is a release on purpose (e.g. the
                              distribution nearest zero tension puts a cable at tau_min = 0).
                              ``onset``: when the measured tension reached zero within the
                              event (a slack cable carries exactly 0 N); when it never did,
                              when it fell below the threshold.
saturation        cable       ideal: the distribution was infeasible with the cable's
                              upper-limit row active, or the measured tension is above
                              tau_max + tol. ``onset``: as for slack.
                              elastic: the winch at its torque limit, the motor's applied
                              torque |winch_torque| >= torque_max (1 - ``torque_limit_tol``),
                              while not there on purpose: the command asks for less than the
                              motor's full torque (r tau_cmd < torque_max), or the
                              distribution could not meet its request. ``onset``: when the
                              torque reached the limit.
speed saturation  cable       elastic only: the drum at its speed limit, |winch_speed| >=
                              speed_max (1 - ``speed_limit_tol``), while the reference asks for
                              more (|winch_speed_ref| > speed_max); once there, the drum stays
                              at its limit while |winch_speed| >= speed_max (1 -
                              ``speed_release_tol``) (hysteresis on the level: single-step dips
                              under a tension transient do not end it). ``onset``: when the
                              speed reached the limit.
infeasible        controller  the distribution was infeasible (any rows; ``detail`` names them):
                              the controller's own request, in either model. ``onset``: when the
                              command left the feasible set (``_left_feasible``).
tracking          platform    |position error| > ``tracking_position_m`` or |phi error| >
                              ``tracking_angle_rad``.
instability       simulation  a MuJoCo warning, a non-finite or diverging state: the run stops
                              at once (no persistence: nothing after it can be trusted).
================  ==========  =================================================================

The elastic events name the cable and carry the measured quantity in ``detail``. Their onset is
interpolated within the event's first step from the measured quantity (``_reached``): the
analytic boundary is a continuous s*, and a step-quantised onset would read a half-step error on
every case. When the quantity was at its limit already before that step, the limit was meant
until then (a cable released to 0 N, or a motor at its full torque, by a feasible distribution
whose request then became infeasible): the onset is when the command left the feasible set,
within that step (``_left_feasible``, below).

Sub-step onsets of the other events, for the same reason (a static ramp moves 0.032 % of s* per
1 ms step). Tipping: the unloading foot's measured normal force, its line through the last two
loaded steps followed to 0 N (``_reached``: the contact clamps it at 0 N at the first unloaded
step, so a line to that sample would always give that step).
Ideal slack / saturation and infeasible (and an elastic limit meant until the request became
infeasible): a boolean status, so the continuous quantity under it (``_request_excess``): how far
the command w_cmd lies beyond the wrench the distribution reached (the residual |W tau - w_cmd|:
zero while feasible, growing with the ramp beyond the boundary), at the first infeasible step,
divided by how much the feedforward request w_ff grows along the same normal in the next step
(``_left_feasible``). The rate comes from the feedforward because the command's own growth also
holds the PD's answer to the wrench left unmet the step before: ~4 % a step faster than the ramp,
which dated onsets up to 0.07 step late, more the earlier in a step the boundary falls. The PD
correction the command held before (larger with elastic cables, whose platform sags) stays in:
the event is the command's. Both estimates are exact for a quantity linear in time over the
steps they use. Resolution, measured on 144 static ramps (validation, the six ideal groups) run
with the boundary half a step after a step and at a phase of its own: the onsets moved by < 0.001
step (7.3e-4 at most, 2.3e-7 s*) with the phase. Without the wrench columns in the log, the onset
of the distribution's events is their first step, as it is when the request was infeasible
already the step before (another row first).

``detect_events`` is a pure function of arrays (vectorised, run after the simulation).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import Enum

import numpy as np


class Cause(str, Enum):
    TIPPING = "tipping"
    SLACK = "slack"
    SATURATION = "saturation"
    SPEED = "speed saturation"
    INFEASIBLE = "infeasible"
    TRACKING = "tracking"
    INSTABILITY = "instability"
    SLIDING = "sliding"           # a friction-held base left its hold (``sim.sliding``)


@dataclass(frozen=True)
class Thresholds:
    """Event thresholds (SI units), with their reasons.

    persistence_s : 20 ms; contact chatter and single-step solver blips are shorter.
    release_s : 20 ms of the condition being false before an event is over.
    foot_clearance_m : 0.2 mm; a loaded foot sits ~1 micron into the floor (solimp 0.99).
    tilt_rad : 2e-4 rad, the tilt that lifts a foot 0.14 mm at a 0.7 m contact span.
    tracking_position_m : 10 mm; tracking_angle_rad : 0.05 rad (about 3 deg).
    tension_tol_N : 1e-6 N; the motors apply ctrl exactly, this only absorbs round-off.

    Elastic cables (module doc):

    slack_tension_N : 0.5 N (1.1 % of the FASTKIT's 45 N): a slack cable carries exactly 0 N, a
        taut one at rest within 6e-3 N of its command and, moving, within about 0.5 N of it
        (``mjcf.winch``'s measurements), so a commanded cable only reads below 0.5 N when it
        has really lost its tension.
    torque_limit_tol : 1e-3 (relative): within 0.1 % of its rating a motor is at its limit (a
        current reading is not finer). MuJoCo clamps the force exactly, but a winch commanded at
        r tau_max by a distribution on its upper row rides its loops a hair below the clamp; at
        1e-6 the campaign missed 5 of 60 FASTKIT saturations (validation, elastic cases).
    speed_limit_tol : 1e-3 (relative); the drive holds the drum within 0.1 % of its speed limit
        (its band leaves out the platform's coupling through the cable damping).
    speed_release_tol : 5e-3 (relative); a drum at its limit stays there down to 0.5 % below it.
        Under a fast tension rise (a saturated pay-out winch stretching its cable by 30 N in 10 ms,
        the asymmetric robot's twist ramps) the drive's band misses the coupling by up to 0.18 %
        for single steps every 15-18 steps, which broke the 20 ms persistence of a drum that was
        at its limit throughout (tests/sim/test_twist_ramp.py).
    """

    persistence_s: float = 0.02
    release_s: float = 0.02
    foot_clearance_m: float = 2e-4
    tilt_rad: float = 2e-4
    tracking_position_m: float = 0.01
    tracking_angle_rad: float = 0.05
    tension_tol_N: float = 1e-6
    slack_tension_N: float = 0.5
    torque_limit_tol: float = 1e-3
    speed_limit_tol: float = 1e-3
    speed_release_tol: float = 5e-3


DEFAULT_THRESHOLDS = Thresholds()


@dataclass(frozen=True)
class Event:
    """One event: cause, subject (base, cable, 'platform', 'controller', 'simulation'),
    time s (first step of the persistent run), step, path point index (-1: none),
    onset s (physical onset where one is defined, else = time), end s (None: still on
    at the end of the run), detail (free text)."""

    cause: Cause
    subject: str
    time: float
    step: int
    point: int
    onset: float
    end: float | None
    detail: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        d["cause"] = self.cause.value
        return d

    @staticmethod
    def from_dict(d: dict) -> "Event":
        return Event(**{**d, "cause": Cause(d["cause"])})


def persistent_runs(cond: np.ndarray, n_on: int, n_off: int) -> list[tuple[int, int | None]]:
    """(start, end) step indices of events in cond (N,) bool.

    An event starts at the first step of a run of >= n_on consecutive true steps; it
    goes on through later true steps until cond has been false for n_off consecutive
    steps (hysteresis); end is the first step of that gap, None if on at the end.
    """
    cond = np.asarray(cond, bool)
    if not cond.any():
        return []
    x = np.concatenate([[False], cond, [False]]).astype(np.int8)
    d = np.diff(x)
    starts, stops = np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()   # stop exclusive
    out: list[list[int]] = []
    for s, e in zip(starts, stops):
        if out and out[-1][1] is not None and s - out[-1][1] < n_off:
            out[-1][1] = e                       # within the release gap: the event goes on
        elif e - s >= n_on:
            out.append([s, e])
    N = len(cond)
    return [(s, e if e < N else None) for s, e in out]


def _steps(th: Thresholds, dt: float) -> tuple[int, int]:
    return max(int(round(th.persistence_s / dt)), 2), max(int(round(th.release_s / dt)), 1)


def _reached(t: np.ndarray, x: np.ndarray, level: float, k: int) -> float:
    """When x (N,) reached ``level`` from below at step k (x[k] >= level > x[k - 1]), within the step.

    Linear between steps k - 1 and k when x[k] is beyond the level; when it sits on it (a clamped
    quantity: a motor torque at its limit, a slack cable's 0 N) the last two samples before are
    extrapolated, so that the onset is where the trend met the level, not the step that clamped
    it. Between t[k - 1] and t[k]; t[k] when there is no step before.
    """
    if k <= 0 or x[k - 1] >= level:
        return float(t[max(k, 0)])
    x0, x1 = float(x[k - 1]), float(x[k])
    if x1 > level:
        frac = (level - x0) / (x1 - x0)
    elif k >= 2 and x0 > x[k - 2]:
        frac = (level - x0) / (x0 - float(x[k - 2]))
    else:
        frac = 1.0
    frac = min(max(frac, 0.0), 1.0)
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


#: Fraction of a step: how far the interpolated onsets of the static ramps moved with the ramp's phase
#: against the step (module doc: at most 7.3e-4 on 144 ramps), i.e. their resolution.
ONSET_RESOLUTION_STEP = 1e-3


def _request_excess(log: dict, infeasible: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """How far the command and the feedforward request lie beyond the wrench the distribution
    reached, w_dist = W tau, along u = (w_cmd - w_dist) / |w_cmd - w_dist| (the outward normal of
    the facet it stopped at): (|w_cmd - w_dist|, u . (w_ff - w_dist)), each (N,) mixed N / N m, 0
    while feasible. None without the log's ``w_ff``, ``w_cmd``, ``w_dist``."""
    if not all(k in log for k in ("w_ff", "w_cmd", "w_dist")):
        return None
    dist = np.asarray(log["w_dist"], float)
    e = np.asarray(log["w_cmd"], float) - dist
    n = np.linalg.norm(e, axis=1)
    u = np.divide(e, n[:, None], out=np.zeros_like(e), where=n[:, None] > 0.0)
    ff = (u * (np.asarray(log["w_ff"], float) - dist)).sum(axis=1)
    return np.where(infeasible, n, 0.0), np.where(infeasible, ff, 0.0)


def _left_feasible(t: np.ndarray, excess: tuple[np.ndarray, np.ndarray] | None, infeasible: np.ndarray,
                   k: int) -> float:
    """When the command left the feasible set, feasible at step k - 1 and not at k, within the step.

    excess: ``_request_excess``; the command's excess at k over the feedforward's growth from k to
    k + 1 (the ramp's rate, module doc) is how long before t[k] it crossed, clamped to [t[k - 1],
    t[k]]. t[k] when excess is None, the request was infeasible at k - 1 too, the feedforward does
    not grow, or k has no step before or after.
    """
    if excess is None or k <= 0 or k + 1 >= len(t) or infeasible[k - 1]:
        return float(t[max(k, 0)])
    cmd, ff = excess
    rate = float(ff[k + 1] - ff[k])
    if not rate > 0.0:
        return float(t[k])
    back = min(float(cmd[k]) / rate, 1.0)               # steps before t[k]
    return float(t[k] - back * (t[k] - t[k - 1]))


def detect_events(log: dict, names: dict, dt: float, thresholds: Thresholds = DEFAULT_THRESHOLDS) -> list[Event]:
    """Events from a run's per-step arrays (sorted by time, then cause).

    log : arrays with N steps: ``time`` (N,) s, ``point`` (N,) int, ``pose``/``pose_ref`` (N, 3),
        ``tilt`` (N, p) rad, ``foot_clearance``/``foot_force`` (N, F) m / N, ``tau`` (N, q) N,
        ``status`` (N,) tension Status codes, ``active`` (N, m) bool rows (tension.row_names order);
        optional ``w_ff``/``w_cmd``/``w_dist`` (N, 3) N, N, N m (absent: the distribution's events
        have step-quantised onsets).
    names : ``cables`` (q,), ``bases`` (p,), ``rows`` (m,), ``foot_base`` (F,) int,
        ``foot_left``/``foot_right`` (p,) int positions in the foot arrays,
        ``tau_min``/``tau_max`` (q,) N; optional ``cable_model`` ("ideal" when absent).
    With ``cable_model = "elastic"`` also log ``tau_cmd`` (N, q) N, ``winch_torque`` (N, q) N m,
    ``winch_speed``/``winch_speed_ref`` (N, q) rad/s and names ``torque_max`` (q,) N m,
    ``speed_max`` (q,) rad/s, ``drum_radius`` (q,) m (``_winch_events``).
    """
    th = thresholds
    n_on, n_off = _steps(th, dt)
    t, point = np.asarray(log["time"]), np.asarray(log["point"])
    N = len(t)
    out: list[Event] = []
    if N == 0:
        return out

    def emit(cause, subject, cond, detail="", onset_fn=None):
        """detail: text, or a function (start, end) -> text; onset_fn: (start, end) -> onset (s)
        (end: the step after the event, N if it lasts to the end)."""
        for s, e in persistent_runs(cond, n_on, n_off):
            stop = N if e is None else e
            onset = onset_fn(s, stop) if onset_fn else float(t[s])
            text = detail(s, stop) if callable(detail) else detail
            out.append(Event(cause, subject, float(t[s]), int(s), int(point[s]), float(onset),
                             None if e is None else float(t[e]), text))

    # Tipping: a foot off the floor and the base tilted away from it.
    tilt, clear, force = np.asarray(log["tilt"]), np.asarray(log["foot_clearance"]), np.asarray(log["foot_force"])
    foot_base = np.asarray(names["foot_base"])
    for j, base in enumerate(names["bases"]):
        left, right = names["foot_left"][j], names["foot_right"][j]
        for side, col, pivot, sign in (("left", left, right, -1.0), ("right", right, left, 1.0)):
            # tilt > 0 is CCW: the base rocks onto its left foot and the right one lifts.
            cond = (clear[:, col] > th.foot_clearance_m) & (sign * tilt[:, j] > th.tilt_rad)
            others = [f for f in np.flatnonzero(foot_base == j) if f != pivot]
            on_pivot_only = (force[:, others] <= 0.0).all(axis=1)

            def lift_off(s, _end, on_pivot_only=on_pivot_only, others=others):
                i = s
                while i > 0 and on_pivot_only[i - 1]:
                    i -= 1
                if i == 0:
                    return float(t[0])
                # The foot (feet) still loaded at step i - 1 unloaded within step i.
                last = [f for f in others if force[i - 1, f] > 0.0]
                return _reached(t, -force[:, last].sum(axis=1), 0.0, i)
            emit(Cause.TIPPING, base, cond, f"{side} foot lifted", lift_off)

    # Slack / saturation / infeasible from the distribution and the measured tensions.
    status, active, tau = np.asarray(log["status"]), np.asarray(log["active"], bool), np.asarray(log["tau"])
    infeasible = status != 0
    excess = _request_excess(log, infeasible)
    rows = list(names["rows"])
    tmin, tmax = np.asarray(names["tau_min"]), np.asarray(names["tau_max"])
    if names.get("cable_model", "ideal") == "elastic":
        _winch_events(log, names, th, t, tau, infeasible, emit)
    else:
        def ideal_onset(x, level):
            # Onset of "x > level (a measured tension past a limit) or infeasible with the row active":
            # from the tension when it started the event, else from the request (module doc).
            return lambda s, _e: _reached(t, x, level, s) if x[s] > level else _left_feasible(t, excess, infeasible, s)
        for i, cab in enumerate(names["cables"]):
            lo, hi = rows.index(f"{cab} lower"), rows.index(f"{cab} upper")
            below, above = tmin[i] - th.tension_tol_N, tmax[i] + th.tension_tol_N
            emit(Cause.SLACK, cab, (infeasible & active[:, lo]) | (tau[:, i] < below), "needed below tau_min",
                 ideal_onset(-tau[:, i], -below))
            emit(Cause.SATURATION, cab, (infeasible & active[:, hi]) | (tau[:, i] > above), "needed above tau_max",
                 ideal_onset(tau[:, i], above))
    for s, e in persistent_runs(infeasible, n_on, n_off):
        seg = active[s:e if e is not None else N]
        which = [r for r, a in zip(rows, seg.any(0)) if a]
        out.append(Event(Cause.INFEASIBLE, "controller", float(t[s]), int(s), int(point[s]),
                         _left_feasible(t, excess, infeasible, s),
                         None if e is None else float(t[e]), "active rows: " + ", ".join(which)))

    # Tracking.
    err = np.asarray(log["pose_ref"]) - np.asarray(log["pose"])
    pos = np.hypot(err[:, 0], err[:, 1])
    ang = np.abs((err[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    emit(Cause.TRACKING, "platform", (pos > th.tracking_position_m) | (ang > th.tracking_angle_rad),
         f"position error > {th.tracking_position_m} m or angle error > {th.tracking_angle_rad} rad")
    from mcdpr_sim.sim.sliding import sliding_events   # builds on this module's Event: imported here
    out += sliding_events(log, names, dt, th)
    out.sort(key=lambda e: (e.time, e.cause.value, e.subject))
    return out


def _winch_events(log: dict, names: dict, th: Thresholds, t: np.ndarray, tau: np.ndarray,
                  infeasible: np.ndarray, emit) -> None:
    """Slack, saturation and speed saturation of elastic cables, from measured quantities (module doc).

    log : ``tau`` (N, q) N measured, ``tau_cmd`` (N, q) N, ``winch_torque`` (N, q) N m,
        ``winch_speed`` / ``winch_speed_ref`` (N, q) rad/s; names : ``torque_max`` (q,) N m,
        ``speed_max`` (q,) rad/s, ``drum_radius`` (q,) m.

    A limit the controller meant (a feasible command at the cable's tau_min = 0, or at the
    motor's full torque) is no event; the onset of one is then when it stopped being meant, the
    request leaving the feasible set (``_onset``).
    """
    tcmd = np.asarray(log["tau_cmd"])
    torque, speed, sref = (np.abs(np.asarray(log[k])) for k in ("winch_torque", "winch_speed", "winch_speed_ref"))
    thr = th.slack_tension_N
    excess = _request_excess(log, infeasible)

    def _onset(x, level, k):
        # When x (N,) reached level at step k (``_reached``); when it was there already, a limit meant
        # until the request became infeasible at k: when the command left the feasible set.
        if 0 < k < len(x) and x[k - 1] >= level and infeasible[k]:
            return _left_feasible(t, excess, infeasible, k)
        return _reached(t, x, level, k)
    for i, cab in enumerate(names["cables"]):
        T = tau[:, i]

        def slack_onset(s, e, T=T):
            # When the cable reached 0 N (a slack cable's exact force) within the event; if it
            # never did, when it fell below the threshold.
            zeros = np.flatnonzero(T[s:e] <= 0.0)
            if zeros.size:
                return _onset(-T, 0.0, s + int(zeros[0]))
            return _onset(-T, -thr, s)

        def slack_detail(s, e, T=T, i=i):
            return (f"measured tension {T[s]:.3g} N (min {T[s:e].min():.3g} N) below {thr:g} N while "
                    f"{tcmd[s, i]:.3g} N was commanded")
        emit(Cause.SLACK, cab, (T < thr) & ((tcmd[:, i] >= thr) | infeasible), slack_detail, slack_onset)

        tlim = float(names["torque_max"][i])
        lim = tlim * (1.0 - th.torque_limit_tol)
        x = torque[:, i]
        meant = float(names["drum_radius"][i]) * tcmd[:, i] >= lim      # the command asks the full torque

        def torque_detail(s, e, x=x, T=T, tlim=tlim):
            return (f"winch torque {x[s]:.4g} N m at its limit {tlim:.4g} N m; measured tension {T[s]:.4g} N "
                    f"(max {T[s:e].max():.4g} N)")
        emit(Cause.SATURATION, cab, (x >= lim) & (~meant | infeasible), torque_detail,
             lambda s, e, x=x, lim=lim: _onset(x, lim, s))

        wlim = float(names["speed_max"][i])
        lim_w = wlim * (1.0 - th.speed_limit_tol)
        w, wr = speed[:, i], sref[:, i]

        def speed_detail(s, e, w=w, wr=wr, wlim=wlim):
            return (f"drum speed {w[s]:.4g} rad/s at its limit {wlim:.4g} rad/s; the reference asks "
                    f"{wr[s]:.4g} rad/s (max {wr[s:e].max():.4g} rad/s)")
        asks = wr > wlim
        at_limit = _latched((w >= lim_w) & asks, (w >= wlim * (1.0 - th.speed_release_tol)) & asks)
        emit(Cause.SPEED, cab, at_limit, speed_detail,
             lambda s, e, w=w, lim_w=lim_w: _reached(t, w, lim_w, s))


def _latched(enter: np.ndarray, stay: np.ndarray) -> np.ndarray:
    """(N,) bool: true from a step where ``enter`` holds (``enter`` implies ``stay``) for as long as
    ``stay`` holds: a level hysteresis (enter at the limit, leave below a looser level)."""
    out = np.zeros(len(stay), bool)
    x = np.concatenate([[False], stay, [False]]).astype(np.int8)
    d = np.diff(x)
    for a, b in zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()):
        first = np.flatnonzero(enter[a:b])
        if first.size:
            out[a + int(first[0]):b] = True
    return out


def instability_event(time: float, step: int, point: int, detail: str) -> Event:
    """The event of a run stopped for instability (no persistence)."""
    return Event(Cause.INSTABILITY, "simulation", float(time), int(step), int(point), float(time), None, detail)
