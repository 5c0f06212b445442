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
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from mcdpr_sim import jsonio
from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.errors import InputError

from .dp import Scheme
from .task import Task
from .trajectory import PathSamples, trajectory

SCHEMA = "mcdpr-sim/plan"
SCHEMA_VERSION = 1
#: Slack (m) on the per-step base displacement |d rho| <= rho_dot_max dt when checking a
#: scheme: grid schemes meet it exactly up to rounding. The simulator accepts plans with a
#: looser 1e-6 m/s x dt (``sim.SPEED_TOL``), so every exported plan is accepted.
SPEED_TOL = 1e-9
#: Decimals (s) of the segment times, total and f1 written: grid times k * t_step carry float
#: noise (0.1 * 68 = 6.800000000000001); no time grid is finer than 1 ns.
TIME_DECIMALS = 9


class PlanFileError(InputError):
    """A plan file is malformed, of an unknown schema version, or made for another robot."""


def robot_fingerprint(robot: Robot) -> str:
    """SHA-256 of the robot's parsed parameters (canonical JSON; ignores comments and layout)."""
    d = dataclasses.asdict(robot)
    d.pop("source", None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _file_sha(path: str) -> str:
    p = Path(path)
    return hashlib.sha256(p.read_bytes()).hexdigest() if path and p.is_file() else ""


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
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "created_by": "planners.export",
        "label": label,
        "robot": {"name": robot.name, "path": robot.source, "file_sha256": _file_sha(robot.source),
                  "fingerprint": robot_fingerprint(robot), "active_base": {"index": j, "name": b.name}},
        "task": task.to_dict(),
        "times": {"segments": [round(float(t), TIME_DECIMALS) for t in scheme.times], "dwell": task.dwell,
                  "total": round(float(tr.time[-1]), TIME_DECIMALS)},
        "objectives": {"f1": round(float(sum(scheme.times)), TIME_DECIMALS), "f2": float(scheme.f2)},
        "grid": {"rho_step": rho_step},
        "units": {"time": "s", "pose": "m, m, rad", "velocity": "m/s, m/s, rad/s",
                  "acceleration": "m/s^2, m/s^2, rad/s^2", "wrench": "N, N, N m", "rho": "m",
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
            "rho": rho.tolist(),
            "rho_dot": rho_dot.tolist(),
            "beta": scheme.beta.tolist(),
            "mu": scheme.mu.tolist(),
            "nu": scheme.nu.tolist(),
        },
        "checks": {"speed_ok": speed_ok, "bounds_ok": bounds_ok, "start_ok": start_ok},
    }


def write_plan(path: str | Path, plan: dict[str, Any]) -> Path:
    """Write a plan dict as JSON (atomically, through a unique temporary file: concurrent
    writers never share one; no half-written file on error)."""
    return jsonio.write_atomic(path, json.dumps(plan, indent=1, allow_nan=False))


def load_plan(path: str | Path, robot: Robot | None = None) -> dict[str, Any]:
    """Read and validate a plan file; with ``robot``, also check it was made for that robot."""
    path = Path(path)
    if not path.is_file():
        raise PlanFileError(f"{path}: no such plan file")
    try:
        plan = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(plan, dict) or plan.get("schema") != SCHEMA:
        raise PlanFileError(f"{path}: not a plan file (schema {plan.get('schema') if isinstance(plan, dict) else None!r}, "
                            f"expected {SCHEMA!r})")
    if plan.get("schema_version") != SCHEMA_VERSION:
        raise PlanFileError(f"{path}: schema_version {plan.get('schema_version')!r} is not supported "
                            f"(this reader knows {SCHEMA_VERSION}); re-export the plan")
    pts = plan.get("points", {})
    if not isinstance(pts, dict):
        raise PlanFileError(f"{path}: points must be a table of per-point lists, got {type(pts).__name__}; "
                            "re-export the plan")
    if not isinstance(plan.get("robot", {}), dict):
        raise PlanFileError(f"{path}: robot must be a table (name, fingerprint), got "
                            f"{type(plan['robot']).__name__}; re-export the plan")
    k = pts.get("k", [])
    K = len(k) if isinstance(k, list) else 0
    for key in ("time", "pose", "velocity", "acceleration", "rho", "beta", "mu", "nu"):
        v = pts.get(key, [])
        if not isinstance(v, list) or len(v) != K or K == 0:
            n = len(v) if isinstance(v, list) else type(v).__name__
            raise PlanFileError(f"{path}: points.{key} has {n} entries, expected a list of {K} (> 0)")
    if robot is not None:
        check_robot(plan, robot, where=str(path))
    return plan


def check_robot(plan: dict[str, Any], robot: Robot, where: str = "plan") -> None:
    """Raise PlanFileError unless the plan was made for ``robot`` (same parameters)."""
    want = plan.get("robot", {}).get("fingerprint")
    have = robot_fingerprint(robot)
    if want != have:
        raise PlanFileError(f"{where}: made for robot {plan.get('robot', {}).get('name')!r} "
                            f"(fingerprint {str(want)[:12]}...), not for {robot.name!r} ({have[:12]}...); "
                            "plan again for this robot")
