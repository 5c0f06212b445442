"""Dynamic base statics, simulated (issue 13, item 4): a base start/stop case.

The platform is held at rest at a fixed pose while the active base runs a rest-to-rest
trapezoidal speed profile (``sim.runner.BaseTrapezoid``) at |a| = its ``accel_max``: it starts, cruises
and stops, each speed change a step in acceleration. At every step the measured normal force of
each extreme foot (``mj_contactForce``, summed per foot: the log's ``foot_force``) is compared with
the analytic ground reactions (``analytic.statics.ground_reactions``) at the measured
configuration and tensions:

* dynamic: ``base_accel`` = the base's measured acceleration (the d'Alembert force -m_b a_b at its
  centre of gravity; the forward difference of the logged speed, i.e. the acceleration MuJoCo
  integrated over that step, the step whose contact forces are logged);
* planned: ``base_accel`` = the profile's acceleration (what a planner would use; the drive lags
  it by its 10 Hz bandwidth at each step in acceleration);
* quasi-static: ``base_accel`` = 0 (the paper's model).

Errors are fractions of the base's weight m_b g, the largest over every foot of every base and
every step of the run after the model's initial settle (``SETTLE_S``; the base's start and stop
included), and at the steps of the largest measured acceleration. Nothing of the analysis enters
the simulation: the comparison is after the run.

Measured (mujoco 4.0.1, ``planar_fastkit_friction``, mb2 moved 0.3 m at 0.5 m/s^2 and 0.2 m/s
from rho = (0, 2) m, the platform at (1, 1, 0); ``tests/validation/test_base_dynamics.py``):
dynamic 0.016 % of the weight at the start (its first step, where the drive's overshoot takes
the acceleration to 0.57 m/s^2) and 0.014 % at the stop; with the planned acceleration 0.32 %;
quasi-static 2.87 % at the start and 2.55 % at the stop (m a h / d = 2.5 % plus the overshoot). The old rigid hold's position servo on the same motion
reads 82 %: at the start one of its frictionless feet leaves the floor for a step (the base
pitches on its soft contacts, the transient the validation report's Findings describe); the
wheel drive, a force source, does not excite it.
"""

from __future__ import annotations

import math

import numpy as np

from mcdpr_sim import mjcf
from mcdpr_sim.analytic.statics import ground_reactions
from mcdpr_sim.robot import Robot
from mcdpr_sim.sim.runner import BaseTrapezoid, SimOptions, run_base_motion

#: Default case: the friction-held planar FASTKIT, mb2 moved 0.3 m at its speed bound from rho = (0, 2) m.
DEFAULT_RHO = (0.0, 2.0)
DEFAULT_POSE = (1.0, 1.0, 0.0)
DEFAULT_DISTANCE = 0.3
#: s: the run starts with the cables at 0 N and the feet just touching the floor; the contacts
#: load within ~50 ms (their 4 ms time constant) while the tensions rise to the platform's, a
#: transient of the model's start, not of the base's dynamics (up to 56 % of the weight in its
#: first steps, below 1e-7 after 0.1 s). It is left out; the base starts 0.1 s after it.
SETTLE_S = 0.2


def foot_force_errors(robot: Robot, res, planned_accel, j: int, settle_s: float = SETTLE_S):
    """Measured extreme-foot normal forces of a run against ``ground_reactions`` at the measured
    configuration and tensions, after ``settle_s``: (a_meas (n, p) m/s^2, errors (n, p) as
    fractions of each base's weight with the measured, the planned (``planned_accel(t)`` of base
    j, m/s^2) and no base acceleration, times (n,) s)."""
    L, names = res.log, res.header["names"]
    dt = res.header["dt"]
    # Forces logged at step n held the state at t_n; the acceleration they produced is (v_{n+1} - v_n) / dt.
    k0, v = int(round((settle_s - L["time"][0]) / dt)), L["rho_dot"]
    n = len(v) - 1
    sel = slice(k0, n)
    a_meas = (v[k0 + 1:] - v[sel]) / dt
    rho_l, pose_l, tau_l = L["rho"][sel], L["pose"][sel], L["tau"][sel]
    a_plan = np.zeros_like(a_meas)
    a_plan[:, j] = [planned_accel(t) for t in L["time"][sel]]
    feet = L["foot_force"][sel]
    left, right = feet[:, names["foot_left"]], feet[:, names["foot_right"]]
    weight = robot.arrays.base_mass * robot.gravity

    def error(acc):
        gr = ground_reactions(robot, rho_l, pose_l, tau_l, base_accel=acc)
        return np.maximum(np.abs(left - gr.normal_left), np.abs(right - gr.normal_right)) / weight   # (n, p)

    return a_meas, error(a_meas), error(a_plan), error(None), L["time"][sel]


def plan_foot_forces(robot: Robot, plan_path, options: SimOptions = SimOptions()) -> dict:
    """A plan run on friction-held bases (``run_plan``): its events and the extreme-foot normal
    forces against the dynamic statics throughout (start and stop of the active base included),
    as fractions of the base weight: ``dynamic`` (measured base acceleration), ``planned`` (the
    reference's), ``quasi_static`` (none); ``max_accel_measured`` m/s^2."""
    from mcdpr_sim.sim.runner import PlanReference, load_checked_plan, run_plan

    j = robot.active_base
    res = run_plan(robot, plan_path, options=options)
    ref = PlanReference(robot, load_checked_plan(plan_path, robot), options.base_smooth_s)
    a_meas, e_dyn, e_plan, e_qs, _ = foot_force_errors(robot, res, lambda t: ref.base_acceleration(t)[j],
                                                        j, settle_s=res.log["time"][0] + SETTLE_S)
    return {"robot": robot.name, "plan": str(plan_path), "events": sorted({e.cause.value for e in res.events}),
            "stop": res.stop.reason, "max_accel_measured": float(np.abs(a_meas[:, j]).max()),
            "dynamic": float(e_dyn.max()), "planned": float(e_plan.max()), "quasi_static": float(e_qs.max()),
            "tracking_error_max_m": float(res.tracking_error().max())}


def base_start_stop(robot: Robot, rho=DEFAULT_RHO, pose=DEFAULT_POSE, *, distance: float = DEFAULT_DISTANCE,
                    accel: float | None = None, speed: float | None = None,
                    options: SimOptions = SimOptions()) -> dict:
    """Run the start/stop case (module doc) and return the measured errors.

    robot : with an active base; accel (m/s^2) defaults to its ``accel_max``, speed (m/s) to its
    ``rho_dot_max``; distance (m, signed). Returns a dict (JSON-ready): ``robot``, ``base``,
    ``accel`` and ``speed`` used, ``max_accel_measured`` (m/s^2), ``weight`` (N per base), errors as
    fractions of the weight: ``dynamic`` (max over the run), ``planned``, ``quasi_static``,
    ``quasi_static_at_peak`` and ``dynamic_at_peak`` (at the steps where |a_measured| is within 5 %
    of its maximum), ``phases`` (``start``: the acceleration phase, ``stop``: the deceleration
    and 0.1 s after; each with ``dynamic``, ``planned``, ``quasi_static``), ``events`` (causes
    seen), ``stop`` (the run's end reason), ``steps``.
    """
    j = robot.active_base
    if j is None:
        raise ValueError(f"robot {robot.name!r} has no active base")
    b = robot.bases[j]
    accel = b.accel_max if accel is None else float(accel)
    speed = b.rho_dot_max if speed is None else float(speed)
    if not (math.isfinite(accel) and accel > 0):
        raise ValueError(f"accel: the base's acceleration must be finite and > 0 m/s^2 (robot file accel_max or "
                         f"the accel argument); got {accel!r}")
    profile = BaseTrapezoid(float(distance), speed, accel, t_start=SETTLE_S + 0.1)
    res = run_base_motion(robot, rho, pose, profile, options=options)
    a_meas, e_dyn, e_plan, e_qs, t = foot_force_errors(robot, res, lambda tt: profile.state(tt)[2], j)
    peak = np.abs(a_meas[:, j]) >= 0.95 * np.abs(a_meas[:, j]).max()
    ta, _ = profile.phases
    windows = {"start": (profile.t_start, profile.t_start + ta), "stop": (profile.t_end - ta, profile.t_end + 0.1)}
    phases = {}
    for key, (lo, hi) in windows.items():
        w = (t >= lo) & (t < hi)
        phases[key] = {"dynamic": float(e_dyn[w].max()), "planned": float(e_plan[w].max()),
                       "quasi_static": float(e_qs[w].max())}
    return {
        "robot": robot.name, "base": b.name, "accel": accel, "speed": speed, "distance": float(distance),
        "hold": list(mjcf.base_holds(robot, options.physics)),
        "max_accel_measured": float(np.abs(a_meas[:, j]).max()),
        "weight": (robot.arrays.base_mass * robot.gravity).tolist(),
        "dynamic": float(e_dyn.max()), "planned": float(e_plan.max()), "quasi_static": float(e_qs.max()),
        "dynamic_at_peak": float(e_dyn[peak].max()), "quasi_static_at_peak": float(e_qs[peak].max()),
        "phases": phases,
        "events": sorted({e.cause.value for e in res.events}), "stop": res.stop.reason, "steps": int(len(t)),
    }
