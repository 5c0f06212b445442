"""Trajectory cases: the planner's plans run closed loop, margins and events compared.

Plans (``trajectory_cases``): the planner (``planners.planner.plan_task``, paper case,
default robot; ``TRAJECTORY_TASKS`` for the others, two active bases by ``planners.two_bases``)
gives its Pareto selection P1-P3, exported as is (no events expected). Plans outside the
feasible time set keep P1's path and base scheme and shorten the second segment (t2 below the
planner's t2_min; the bases hold on segment 2 at their junction positions, so their speed bounds
still hold); mu and nu are recomputed at every path point (``aws.capacity_margin``, ``ats.twist_margin``) and the plan is written
with the planner's exporter.

Prediction (analytic, from the plan only): the simulator's own references
(``control.PoseReference``, ``control.BaseReference``: the plan's points joined by
quintic Hermite pieces, the base reference smoothed) evaluated on the log's
margin steps give mu and nu at the *reference* state; the predicted event is the
first crossing of mu = 0 (linear between samples 10 ms apart) and the facet
crossed there (``boundary.ray_exit`` along the local wrench change). The
planner's own mu at its points is compared too.

Simulation (``sim.run_plan``): mu and nu at the *measured* state (``log["mu"]``);
the first persistent tipping / slack / saturation / infeasible event and the rows
active at its first step. nu < 0 has no simulated counterpart: the MuJoCo cable
motors have no speed limit (reported, not compared).
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from pathlib import Path

import numpy as np

from mcdpr_sim.analytic.ats import twist_margin
from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.analytic.boundary import ray_exit
from mcdpr_sim.control.tension import distribute
from mcdpr_sim.sim.runner import PlanReference, SimOptions, load_checked_plan, run_plan

from .cases import TRAJECTORY_ROBOT as ROBOT
from .cases import TRAJECTORY_TASKS, TrajectoryCase, case_dict, robot_named
from .margins import tension_margins, tipping_margin_error, tipping_margins
from .static import CONTROLLER_CAUSES, _first_event, _sim_rows, kind_of, seated_steps
from .tolerances import TOL


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()

def _plan_robot(name: str, quick: bool, workers: int):
    """Plan the trajectory task of robot ``name`` (``TRAJECTORY_TASKS``): (robot, task, result with
    .selection, .schemes, .time_sets, .maps, export(scheme, label) -> plan dict, active base indices)."""
    from planners.export import plan_dict
    from planners.paper_case import QUICK_RHO_STEP, QUICK_T_STEP
    from planners.planner import plan_task
    from planners.task import TASKS_DIR, load_task
    from planners.two_bases import plan_dict_two, plan_two_bases

    robot = robot_named(name)
    task = load_task(TASKS_DIR / TRAJECTORY_TASKS[name])
    if len(robot.active_bases) > 1:          # the two-base planner (its grid steps are exact, from t_step)
        if quick:
            task = dataclasses.replace(task, t_step=QUICK_T_STEP)
        res = plan_two_bases(robot, task)
        return robot, task, res, lambda sc, label: plan_dict_two(robot, task, res.maps, sc, label), robot.active_bases
    if quick:
        task = dataclasses.replace(task, rho_step=QUICK_RHO_STEP, t_step=QUICK_T_STEP)
    res = plan_task(robot, task, workers=max(1, workers), progress=None)
    return (robot, task, res, lambda sc, label: plan_dict(robot, task, res.maps.samples, sc, res.maps.rho_step,
                                                           label=label), (robot.active_base,))


def trajectory_cases(plan_dir, quick: bool, labels=("P1", "P2", "P3"), short_t2=(0.8,),
                     workers: int = 2, robots=(ROBOT,)) -> list[TrajectoryCase]:
    """Plan each robot's task (``TRAJECTORY_TASKS``), export the selected Pareto plans and the
    short-t2 variants of P1. The default robot's plans go to plan_dir with labels P1, P1_t2_0.80s, ...;
    another robot's to plan_dir/<robot>/ with labels prefixed by its name (six_cables_P1, ...)."""
    from planners.export import write_plan
    from planners.trajectory import trajectory

    cases = []
    for name in robots:
        robot, task, res, export, active = _plan_robot(name, quick, workers)
        folder = Path(plan_dir) if name == ROBOT else Path(plan_dir) / name
        prefix = "" if name == ROBOT else f"{name}_"
        seen = set()
        for s in res.selection:
            if s.label not in labels or (s.t1, s.t2) in seen:
                continue
            seen.add((s.t1, s.t2))
            path = write_plan(folder / f"{prefix}{s.label}.json", export(res.schemes[s.label], prefix + s.label))
            cases.append(TrajectoryCase(str(path), _sha(path), name, prefix + s.label, False))
        base = res.schemes[res.selection[0].label]
        samples = res.maps.samples
        for t2 in short_t2:
            if t2 >= base.times[1]:
                continue
            times = (base.times[0], float(t2))
            tr = trajectory(samples, times, task.dwell)
            rho = np.broadcast_to(robot.default_rho(), (samples.n_points, robot.n_bases)).copy()
            # Segment 1's base scheme; the bases hold on segment 2 (a shorter t2 must not speed them up).
            k1 = int(samples.first[1])
            beta, index = base.beta.copy(), base.index.copy()
            beta[k1:], index[k1:] = beta[k1 - 1], index[k1 - 1]
            rho[:, list(active)] = beta.reshape(samples.n_points, len(active))
            mu = capacity_margin(robot, rho, tr.pose, tr.wrench).mu
            nu = twist_margin(robot, rho, tr.pose, tr.twist)
            sc = dataclasses.replace(base, times=times, beta=beta, index=index, mu=mu, nu=nu, f2=float("nan"))
            label = f"{prefix}{res.selection[0].label}_t2_{t2:.2f}s"
            p = export(sc, label)
            p["objectives"]["f2"] = None
            p["note"] = (f"outside the feasible time set: {res.selection[0].label}'s path and base scheme with "
                         f"t2 = {t2} s (t2_min = {res.time_sets.t2_min} s); mu, nu recomputed at the points")
            path = write_plan(folder / f"{label}.json", p)
            cases.append(TrajectoryCase(str(path), _sha(path), name, label, bool(mu.min() < 0 or nu.min() < 0)))
    return cases

def _crossing(t: np.ndarray, x: np.ndarray) -> tuple[float | None, int | None]:
    """First time x crosses below 0 (linear between samples) and the first sample index below."""
    bad = np.flatnonzero(x < 0)
    if bad.size == 0:
        return None, None
    i = int(bad[0])
    if i == 0 or not np.isfinite(x[i - 1]) or not np.isfinite(x[i]):
        return float(t[i]), i
    return float(t[i - 1] + (t[i] - t[i - 1]) * x[i - 1] / (x[i - 1] - x[i])), i

def reference_states(robot, plan, times: np.ndarray, smooth_s: float):
    """Reference (rho (M, p), pose (M, 3), twist (M, 3), wrench (M, 3)) of a plan at ``times``,
    exactly as the simulator's controller follows it (``sim.PlanReference``)."""
    ref = PlanReference(robot, plan, smooth_s)
    P, V, Wr, R = [], [], [], []
    for t in times:
        p, v, w, *_, rho, _, _ = ref.at(float(t))
        P.append(p)
        V.append(v)
        Wr.append(w)
        R.append(rho)
    return np.array(R), np.array(P), np.array(V), np.array(Wr)

def _thin(x, n=600):
    x = np.asarray(x, float)
    idx = np.unique(np.linspace(0, len(x) - 1, min(n, len(x))).astype(int)) if len(x) else np.zeros(0, int)
    return idx

def run_trajectory_case(case: TrajectoryCase) -> dict:
    """Simulate a plan and compare its margins and events with the analytic prediction (module doc)."""
    t_wall = time.perf_counter()
    robot = robot_named(case.robot)
    plan = load_checked_plan(case.plan_path, robot)
    opts = SimOptions()
    res = run_plan(robot, case.plan_path, options=opts)
    L, names = res.log, res.header["names"]
    ms = L["margin_step"]
    t = L["time"][ms]
    rho_r, pose_r, twist_r, w_r = reference_states(robot, plan, t, opts.base_smooth_s)
    mu_pred = capacity_margin(robot, rho_r, pose_r, w_r).mu
    nu_pred = twist_margin(robot, rho_r, pose_r, twist_r)
    mu_meas, nu_meas = L["mu"], L["nu"]
    in_plan = (t >= plan.time[0]) & (t <= plan.time[-1])
    ev0 = _first_event(res)
    before = t < (ev0.onset if ev0 is not None else np.inf)     # after an event the state leaves the plan
    both = in_plan & before & np.isfinite(mu_pred) & np.isfinite(mu_meas)
    pts_mu = np.asarray(plan.data["points"]["mu"], float)
    pts_mu_meas = np.interp(plan.time, t, np.where(np.isfinite(mu_meas), mu_meas, np.nan))
    out = {"case": case_dict(case), "name": case.name, "kind": "trajectory", "label": case.label,
           "expect_events": case.expect_events, "times": plan.data["times"],
           "stop": dataclasses.asdict(res.stop), "events": [e.to_dict() for e in res.events[:12]]}
    out["mu_track_max_abs"] = float(np.abs(mu_pred[both] - mu_meas[both]).max()) if both.any() else None
    ok_pts = np.isfinite(pts_mu) & np.isfinite(pts_mu_meas)
    out["mu_points_max_abs"] = float(np.abs(pts_mu[ok_pts] - pts_mu_meas[ok_pts]).max()) if ok_pts.any() else None
    # Predicted events.
    t_mu, i_mu = _crossing(t, np.where(in_plan, mu_pred, np.inf))
    t_nu, _ = _crossing(t, np.where(in_plan, nu_pred, np.inf))
    k_plan = np.flatnonzero(pts_mu < 0)
    pred = {"t_mu": t_mu, "t_nu": t_nu, "rows": [], "kinds": [],
            "plan_point": int(k_plan[0]) if k_plan.size else None,
            "plan_point_time": float(plan.time[k_plan[0]]) if k_plan.size else None,
            "mu_min": float(np.min(mu_pred[in_plan])), "nu_min": float(np.min(nu_pred[in_plan]))}
    if i_mu is not None and i_mu > 0:
        ex = ray_exit(robot, rho_r[i_mu - 1], pose_r[i_mu - 1], w_r[i_mu - 1], w_r[i_mu] - w_r[i_mu - 1])
        pred["rows"] = sorted(ex.constraints)
        pred["kinds"] = sorted({kind_of(r) for r in ex.constraints})
    out["predicted"] = pred
    ev = _first_event(res)
    simd = {"time": None, "rows": [], "kinds": [], "cause": None, "point": None}
    if ev is not None:
        rows, _ = _sim_rows(res, ev, robot)
        simd = {"time": ev.onset, "cause": ev.cause.value, "subject": ev.subject, "detail": ev.detail,
                "rows": rows, "kinds": sorted({kind_of(r) for r in rows}), "point": ev.point}
    out["simulated"] = simd
    out["event_expected"] = t_mu is not None
    out["event_seen"] = ev is not None
    out["event_agree"] = out["event_expected"] == out["event_seen"]
    if t_mu is not None and ev is not None:
        out["onset_error_s"] = ev.onset - t_mu
        out["rows_match"] = set(pred["rows"]) <= set(simd["rows"])
        out["kind_match"] = set(pred["kinds"]) <= set(simd["kinds"])
        # An event far from the predicted onset is another event (e.g. a tip in the lead-in), not
        # the predicted one: it does not count as agreement.
        out["event_agree"] = bool(abs(out["onset_error_s"]) <= TOL.traj_onset_s)
    other = [e for e in res.events if e.cause not in CONTROLLER_CAUSES]
    out["other_events"] = [f"{e.cause.value} {e.subject} at {e.time:.3f} s" for e in other]
    # Measured margins along the plan (tipping from foot forces; tensions) beside the analytic ones.
    seated = seated_steps(res, ms[in_plan & before])
    out["tip_margins"] = tipping_margin_error(robot, L, names, seated)
    out["tip_margins_inertia"] = tipping_margin_error(robot, L, names, seated, inertia=True)
    tau_ana = distribute(robot, rho_r, pose_r, w_r).tau
    lo_m, hi_m = tension_margins(robot, L["tau"][ms])
    lo_a, hi_a = tension_margins(robot, tau_ana)
    tip_m, tip_a = tipping_margins(robot, L, names, inertia=True)
    th = _thin(t)
    out["series"] = {
        "t": t[th].round(4).tolist(), "mu_measured": mu_meas[th].round(5).tolist(),
        "mu_predicted": mu_pred[th].round(5).tolist(), "nu_measured": nu_meas[th].round(5).tolist(),
        "nu_predicted": nu_pred[th].round(5).tolist(),
        "plan_t": plan.time.round(4).tolist(), "plan_mu": pts_mu.round(5).tolist(),
        "tip_measured": tip_m[ms][th].reshape(len(th), -1).round(4).tolist(),
        "tip_analytic": tip_a[ms][th].reshape(len(th), -1).round(4).tolist(),
        "tension_margin_measured": np.minimum(lo_m, hi_m)[th].min(-1).round(4).tolist(),
        "tension_margin_analytic": np.minimum(lo_a, hi_a)[th].min(-1).round(4).tolist(),
    }
    out["tracking_error_max_m"] = float(res.tracking_error().max()) if len(L["time"]) else None
    out["wall_s"] = time.perf_counter() - t_wall
    return out
