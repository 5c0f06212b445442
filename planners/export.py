"""Plan file: a versioned, self-describing JSON record of one planned motion.

Consumed by the simulator: it follows ``points.rho`` (base positions) and
``points.pose`` (platform), and compares ``points.mu`` / ``points.nu`` with what
it measures. A plan names the robot it was made for (name, file path, SHA-256 of
the file, and a fingerprint of the parsed parameters); ``check_robot`` rejects a
plan for another robot.

Schema ``mcdpr-sim/plan`` version 1 (SI units, paper frame)::

    schema, schema_version, created_by
    robot:   name, path, file_sha256, fingerprint, active_base {index, name}
    task:    Task.to_dict() (path points, masses, time law, RWS/RTS boxes, grid)
    times:   segments [t1, t2] s, dwell s, total s
    objectives: f1 s (t1 + t2), f2 (Eq. 35)
    grid:    rho_step m
    points:  per path point k (K entries each):
             k, segment, time s, dt s, pose [x, y, phi], velocity, acceleration,
             wrench [N, N, N m] (required), rho [m per base], rho_dot [m/s per base],
             beta (active base position, m), mu, nu
    checks:  speed_ok, bounds_ok, start_ok (what the planner verified)

With an acceleration bound (``planners.accel``; the robot's active base has a finite
``accel_max``) the plan also holds ``base_motion`` {model, accel_max m/s^2}, per point
``beta_dot`` (knot speed, m/s) and ``beta_ddot`` (the constant acceleration on the interval
into the point, m/s^2; 0 at k = 0 and at rests), and the checks ``accel_ok`` (|beta_ddot| <=
accel_max and |beta_dot| <= rho_dot_max), ``c1_ok`` (the points follow from the knot speeds:
beta_k - beta_{k-1} = (beta_dot_{k-1} + beta_dot_k) dt / 2, so the piecewise-quadratic motion is
C1 and passes through them) and ``rest_ok`` (at rest at the start, the junctions and the end),
all evaluated by ``check_base_motion`` at every step. ``mu`` is then the worst case over base
accelerations in [-accel_max, accel_max] (what the DP optimised); ``mu_at_accel`` is the margin
at the plan's own accelerations (the smaller of those on the intervals either side of the point,
``margins_at_accel``), and ``margin_ok`` checks mu_at_accel >= mu (up to MARGIN_TOL).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from mcdpr_sim import jsonio
from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.tomlfile import decode_utf8, read_file_bytes, short_repr

from .dp import Scheme
from .task import MAX_MOTION_S, Task
from .trajectory import PathSamples, trajectory

SCHEMA = "mcdpr-sim/plan"
SCHEMA_VERSION = 1
#: Slack (m) on the per-step base displacement |d rho| <= rho_dot_max dt when checking a
#: scheme: grid schemes meet it exactly up to rounding. The simulator accepts plans with a
#: looser 1e-6 m/s x dt (``sim.SPEED_TOL``), so every exported plan is accepted.
SPEED_TOL = 1e-9
#: Relative slack on |beta_ddot| <= accel_max and |beta_dot| <= rho_dot_max: grid schemes meet them
#: in whole speed levels; what remains is one rounding of level * quantum and the 1e-9-cell slack of
#: the speed-level floor (``planners.accel.speed_levels``: at most 2e-9 relative).
ACCEL_RTOL = 1e-8
#: Slack (m) on the C1 identity beta_k - beta_{k-1} = (beta_dot_{k-1} + beta_dot_k) dt / 2: both sides
#: are grid positions (rho_min + i h, h ~ 1e-4 m) up to rounding (~1e-15 m).
POSITION_TOL = 1e-9
#: Slack (N) on mu_at_accel >= mu: both are exact margins from the same half-spaces, which the
#: maps fold and prune in a different order (rounding ~1e-12 N on margins of ~10 N).
MARGIN_TOL = 1e-9
#: Decimals (s) of the segment times, total and f1 written: grid times k * t_step carry float
#: noise (0.1 * 68 = 6.800000000000001); no time grid is finer than 1 ns.
TIME_DECIMALS = 9
#: Largest plan file read (bytes). A plan holds ~500 bytes per path point; the task limits
#: (``planners.task``) allow 2 x 10,000 points, ~10 MB. A larger file is not a plan.
MAX_PLAN_BYTES = 64 * 2**20
#: The simulator's step (s) and the floats its log keeps per step (restated here for the size in
#: the message: ``mcdpr_sim.sim`` imports this module, not the other way round). A plan may last
#: at most ``planners.task.MAX_MOTION_S`` (1 h: 3.6e6 steps, a log of ~1.7 GB; the paper's last 2-20 s).
SIM_STEP_S = 1e-3
LOG_FLOATS_PER_STEP = 60
#: Per-point lists every plan holds (``plan_dict``), each with one entry per path point.
POINT_KEYS = ("time", "pose", "velocity", "acceleration", "rho", "beta", "mu", "nu")


class PlanFileError(InputError):
    """A plan file is malformed, of an unknown schema version, or made for another robot."""


def robot_fingerprint(robot: Robot) -> str:
    """SHA-256 of the robot's parsed parameters (canonical JSON; ignores comments and layout).

    How the simulator models the cables (``cable_model``, ``winches``) is left out: a plan is the
    same motion for either model, and the fingerprints of robots without them stay as they were.
    """
    d = dataclasses.asdict(robot)
    for key in ("source", "cable_model", "winches"):
        d.pop(key, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _file_sha(path: str) -> str:
    p = Path(path)
    return hashlib.sha256(p.read_bytes()).hexdigest() if path and p.is_file() else ""


def check_base_motion(beta: np.ndarray, beta_dot: np.ndarray, dt: np.ndarray, rest_in: np.ndarray,
                      rho_dot_max: float, accel_max: float) -> dict[str, Any]:
    """Check a piecewise-quadratic base motion at every step (see the module docstring).

    beta [K] m, beta_dot [K] m/s (knot speeds), dt [K] s (interval into each point; 0 at k = 0),
    rest_in [K] bool (the interval into the point is a junction or dwell: the base rests through it).
    Returns {accel_ok, c1_ok, rest_ok, beta_ddot [K] m/s^2, max_accel m/s^2, max_speed m/s,
    c1_error m} with the tolerances ACCEL_RTOL and POSITION_TOL.
    """
    beta, u, dt = (np.asarray(x, float) for x in (beta, beta_dot, dt))
    rest_in = np.asarray(rest_in, bool)
    K = len(beta)
    move = (dt > 0) & ~rest_in
    move[0] = False
    k = np.flatnonzero(move)
    acc = np.zeros(K)
    acc[k] = (u[k] - u[k - 1]) / dt[k]
    c1 = np.abs(beta[k] - beta[k - 1] - 0.5 * (u[k - 1] + u[k]) * dt[k])
    held = np.flatnonzero(~move[1:]) + 1                    # rests and zero-length intervals: no motion
    rest_pts = np.unique(np.concatenate([[0, K - 1], np.flatnonzero(rest_in), np.flatnonzero(rest_in) - 1]))
    rest_pts = rest_pts[(rest_pts >= 0) & (rest_pts < K)]
    speed = float(np.abs(u).max(initial=0.0))
    amax = float(np.abs(acc).max(initial=0.0))
    return {
        "accel_ok": bool(amax <= accel_max * (1 + ACCEL_RTOL) and speed <= rho_dot_max * (1 + ACCEL_RTOL)),
        "c1_ok": bool(np.all(c1 <= POSITION_TOL) and np.all(np.abs(beta[held] - beta[held - 1]) <= POSITION_TOL)),
        "rest_ok": bool(np.all(u[rest_pts] == 0.0)),
        "beta_ddot": acc, "max_accel": amax, "max_speed": speed, "c1_error": float(c1.max(initial=0.0)),
    }


def margins_at_accel(robot: Robot, task: Task, rho: np.ndarray, pose: np.ndarray, wrench: np.ndarray,
                     beta_ddot: np.ndarray) -> np.ndarray:
    """Capacity margin [K] (Eq. 23, over the task's RWS box) at each point with the active base's
    acceleration on each side of it: min(mu(a_in), mu(a_out)), a_in = beta_ddot[k] (the interval
    into k), a_out = beta_ddot[k + 1] (0 after the last point). rho [K, p] m, pose [K, 3],
    wrench [K, 3] required (N, N, N m), beta_ddot [K] m/s^2. Negative outside the AWS (a plan file
    holds finite numbers only)."""
    K = len(rho)
    box = np.asarray(task.rws_box, float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    verts = wrench[:, None, :] + (signs * box)[None] if box.any() else wrench[:, None, :]
    a_out = np.append(beta_ddot[1:], 0.0)
    acc = np.zeros((2 * K, robot.n_bases))
    acc[:, robot.active_base] = np.concatenate([beta_ddot, a_out])
    mu = np.asarray(capacity_margin(robot, np.concatenate([rho, rho]), np.concatenate([pose, pose]),
                                    np.concatenate([verts, verts]), base_accel=acc).mu, float)
    return np.minimum(mu[:K], mu[K:])


def plan_common(robot: Robot, task: Task, samples: PathSamples, tr, times, f2: float, rho, rho_dot, beta, mu, nu,
                rho_step, *, created_by: str, label: str, active: dict, units: dict | None = None) -> dict[str, Any]:
    """The plan dict's parts every planner writes (module docstring): schema, robot (with the
    ``active`` entries), task, times, objectives, grid, units (plus ``units``) and the per-point
    arrays; the caller adds its checks. tr: the time law at the plan's times (``trajectory``)."""
    K = samples.n_points
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "created_by": created_by,
        "label": label,
        "robot": {"name": robot.name, "path": robot.source, "file_sha256": _file_sha(robot.source),
                  "fingerprint": robot_fingerprint(robot), **active},
        "task": task.to_dict(),
        "times": {"segments": [round(float(t), TIME_DECIMALS) for t in times], "dwell": task.dwell,
                  "total": round(float(tr.time[-1]), TIME_DECIMALS)},
        "objectives": {"f1": round(float(sum(times)), TIME_DECIMALS), "f2": float(f2)},
        "grid": {"rho_step": rho_step},
        "units": {"time": "s", "pose": "m, m, rad", "velocity": "m/s, m/s, rad/s",
                  "acceleration": "m/s^2, m/s^2, rad/s^2", "wrench": "N, N, N m", "rho": "m", **(units or {}),
                  "mu": "N (mixed N, N m: Eq. 23)", "nu": "m/s (mixed m/s, rad/s: Eq. 33)"},
        "points": {
            "k": list(range(K)),
            "segment": samples.segment.tolist(),
            "time": tr.time.tolist(),
            "dt": tr.dt.tolist(),
            "pose": tr.pose.tolist(),
            "velocity": tr.velocity.tolist(),
            "acceleration": tr.acceleration.tolist(),
            "wrench": tr.wrench.tolist(),
            "mass": samples.mass.tolist(),
            "rho": np.asarray(rho).tolist(),
            "rho_dot": np.asarray(rho_dot).tolist(),
            "beta": np.asarray(beta).tolist(),
            "mu": np.asarray(mu).tolist(),
            "nu": np.asarray(nu).tolist(),
        },
    }


def plan_dict(robot: Robot, task: Task, samples: PathSamples, scheme: Scheme, rho_step: float,
              label: str = "") -> dict[str, Any]:
    """The plan as plain data (see module docstring). Raises ValueError for an infeasible scheme."""
    if not scheme.feasible:
        raise ValueError(f"no plan to export for times {scheme.times} s: {scheme.reason}")
    tr = trajectory(samples, scheme.times, task.dwell)
    j = robot.active_base
    K = samples.n_points
    rho = np.broadcast_to(robot.default_rho(), (K, robot.n_bases)).copy()
    rho[:, j] = scheme.beta
    drho = np.diff(rho, axis=0, prepend=rho[:1])
    with np.errstate(divide="ignore", invalid="ignore"):
        rho_dot = np.where(tr.dt[:, None] > 0, drho / tr.dt[:, None], 0.0)
    b = robot.bases[j]
    speed_ok = bool(np.all(np.abs(drho[:, j]) <= b.rho_dot_max * tr.dt + SPEED_TOL))
    bounds_ok = bool(np.all((scheme.beta >= b.rho_min - 1e-12) & (scheme.beta <= b.rho_max + 1e-12)))
    start_ok = bool(abs(scheme.beta[0] - b.rho_min) <= 1e-12)
    plan = plan_common(robot, task, samples, tr, scheme.times, scheme.f2, rho, rho_dot, scheme.beta, scheme.mu,
                       scheme.nu, rho_step, created_by="planners.export", label=label,
                       active={"active_base": {"index": j, "name": b.name}})
    plan["checks"] = {"speed_ok": speed_ok, "bounds_ok": bounds_ok, "start_ok": start_ok}
    if scheme.beta_dot is not None:
        rest_in = np.zeros(K, bool)
        rest_in[samples.first[1:]] = True
        chk = check_base_motion(scheme.beta, scheme.beta_dot, tr.dt, rest_in, b.rho_dot_max, scheme.accel_max)
        plan["base_motion"] = {"model": "piecewise quadratic: constant acceleration per interval, C1, at rest at "
                               "the start, the junctions and the end", "accel_max": float(scheme.accel_max)}
        plan["points"]["beta_dot"] = np.asarray(scheme.beta_dot, float).tolist()
        plan["points"]["beta_ddot"] = chk["beta_ddot"].tolist()
        mu_a = margins_at_accel(robot, task, rho, tr.pose, tr.wrench, chk["beta_ddot"])
        plan["points"]["mu_at_accel"] = mu_a.tolist()
        plan["units"].update(beta_dot="m/s", beta_ddot="m/s^2", mu_at_accel="N (mixed N, N m: Eq. 23)")
        plan["checks"].update(accel_ok=chk["accel_ok"], c1_ok=chk["c1_ok"], rest_ok=chk["rest_ok"],
                              margin_ok=bool(np.all(mu_a >= scheme.mu - MARGIN_TOL)))
    return plan


def write_plan(path: str | Path, plan: dict[str, Any]) -> Path:
    """Write a plan dict as JSON (atomically, through a unique temporary file: concurrent
    writers never share one; no half-written file on error)."""
    return jsonio.write_atomic(path, json.dumps(plan, indent=1, allow_nan=False))


def load_plan(path: str | Path, robot: Robot | None = None) -> dict[str, Any]:
    """Read and validate a plan file; with ``robot``, also check it was made for that robot.

    Raises PlanFileError (one line naming the file, the field and the fix) for a missing file, a
    folder, a file over MAX_PLAN_BYTES, text that is not UTF-8 or not JSON (or nested too deeply),
    a top level that is not an object, another schema or version, per-point lists of the wrong
    length, and times that are not finite, start below 0, decrease or last beyond MAX_MOTION_S.
    """
    path = Path(path)
    raw = read_file_bytes(path, PlanFileError, "plan", "renders/planner/plans/P1.json", MAX_PLAN_BYTES)
    text = decode_utf8(raw, path, PlanFileError, "plan")
    try:
        plan = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc}); give a plan file written by `mcdpr plan`") from None
    except RecursionError:
        raise PlanFileError(f"{path}: arrays or objects nested too deeply to parse; a plan file nests a few "
                            "levels: give a plan file written by `mcdpr plan`") from None
    except ValueError as exc:              # an integer of more than 4300 digits
        raise PlanFileError(f"{path}: not a usable plan ({str(exc).split(';')[0]}); re-export the plan") from None
    if not isinstance(plan, dict):
        raise PlanFileError(f"{path}: not a plan file: the top level is a JSON {_json_type(plan)}, expected an "
                            f"object with schema {SCHEMA!r}; give a plan file written by `mcdpr plan`")
    if plan.get("schema") != SCHEMA:
        raise PlanFileError(f"{path}: schema {short_repr(plan.get('schema'))} is not a plan file's (expected "
                            f"{SCHEMA!r}); give a plan file written by `mcdpr plan`")
    if plan.get("schema_version") != SCHEMA_VERSION:
        raise PlanFileError(f"{path}: schema_version {short_repr(plan.get('schema_version'))} is not supported "
                            f"(this reader knows {SCHEMA_VERSION}); re-export the plan")
    if not isinstance(plan.get("robot", {}), dict):
        raise PlanFileError(f"{path}: robot must be a table (name, fingerprint), got a JSON "
                            f"{_json_type(plan['robot'])}; re-export the plan")
    pts = plan.get("points")
    if not isinstance(pts, dict):
        raise PlanFileError(f"{path}: points must be an object of per-point lists, got "
                            f"{'nothing' if pts is None else 'a JSON ' + _json_type(pts)}; re-export the plan")
    t = pts.get("time")
    if not isinstance(t, list) or not t:
        raise PlanFileError(f"{path}: points.time must be a non-empty list of times in s, got "
                            f"{short_repr(t)}; re-export the plan")
    K = len(t)
    for key in POINT_KEYS:
        v = pts.get(key)
        if not isinstance(v, list) or len(v) != K:
            n = f"{len(v)} entries" if isinstance(v, list) else ("nothing" if v is None else f"a JSON {_json_type(v)}")
            raise PlanFileError(f"{path}: points.{key} has {n}, expected a list of {K} (one per entry of "
                                "points.time); re-export the plan")
    _check_times(t, path)
    if robot is not None:
        check_robot(plan, robot, where=str(path))
    return plan


def _json_type(v: Any) -> str:
    return {dict: "object", list: "array", str: "string", bool: "boolean", type(None): "null"}.get(
        type(v), "number")


def _check_times(t: list, path: Path) -> None:
    """points.time: finite numbers, from >= 0 s, never decreasing, ending within MAX_MOTION_S."""
    for k, x in enumerate(t):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x):
            raise PlanFileError(f"{path}: points.time[{k}] = {short_repr(x)} is not a finite time in s; "
                                "re-export the plan")
    a = np.asarray(t, float)
    if a[0] < 0 or np.any(np.diff(a) < 0):
        k = 0 if a[0] < 0 else int(np.flatnonzero(np.diff(a) < 0)[0]) + 1
        raise PlanFileError(f"{path}: points.time[{k}] = {a[k]:g} s: times must start at >= 0 s and never "
                            "decrease; re-export the plan")
    if a[-1] > MAX_MOTION_S:
        steps = a[-1] / SIM_STEP_S
        gib = steps * LOG_FLOATS_PER_STEP * 8 / 2**30
        raise PlanFileError(f"{path}: points.time ends at {a[-1]:.4g} s: simulating it takes {steps:.3g} steps of "
                            f"{SIM_STEP_S * 1e3:g} ms and a log of about {gib:.3g} GiB (limit {MAX_MOTION_S:g} s of "
                            "motion); plan shorter segment times (time.t_max) or check that the times are in s")


def check_robot(plan: dict[str, Any], robot: Robot, where: str = "plan") -> None:
    """Raise PlanFileError unless the plan was made for ``robot`` (same parameters)."""
    want = plan.get("robot", {}).get("fingerprint")
    have = robot_fingerprint(robot)
    if want != have:
        raise PlanFileError(f"{where}: made for robot {plan.get('robot', {}).get('name')!r} "
                            f"(fingerprint {str(want)[:12]}...), not for {robot.name!r} ({have[:12]}...); "
                            "plan again for this robot")
