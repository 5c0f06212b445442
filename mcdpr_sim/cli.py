"""The ``mcdpr`` command: one subcommand per main job.

    mcdpr paper     the paper case end to end, outputs under ./renders/
    mcdpr margin    capacity and twist margins of one configuration (JSON)
    mcdpr plan      plan a task (efficiency maps, DP, time sets, Pareto, plans)
    mcdpr simulate  run a plan in MuJoCo under the closed-loop controller (log + JSON)
    mcdpr render    MP4 video (and a PNG still) of a simulation log
    mcdpr validate  predicted margins against simulated events: campaign and report
    mcdpr models    write the MuJoCo models (MJCF) of the shipped robots

Errors in the inputs print one line with the fix and exit with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mcdpr_sim import __version__, jsonio
from mcdpr_sim.render.gl import check_requested_backend
from mcdpr_sim.robot import resolve_robot
from mcdpr_sim.robot.errors import InputError

#: Every default output goes under ./renders of the current directory.
RENDERS = Path("renders")


class UsageError(InputError):
    """Bad command-line input: the message is printed as one line."""


def _floats(text: str, n: int, what: str, unit: str) -> np.ndarray:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n or not np.isfinite(vals).all():
        raise UsageError(f"--{what}: expected {n} comma-separated numbers in {unit}, got {text!r}")
    return np.array(vals)


def cmd_margin(a) -> int:
    from mcdpr_sim.analytic.ats import twist_margin
    from mcdpr_sim.analytic.aws import Status, capacity_margin

    robot = resolve_robot(a.robot)
    rho = _floats(a.rho, robot.n_bases, "rho", "m (one per base)")
    pose = _floats(a.pose, 3, "pose", "m, m, rad (x, y, phi)")
    w = _floats(a.wrench, 3, "wrench", "N, N, N m") if a.wrench else \
        np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    t = _floats(a.twist, 3, "twist", "m/s, m/s, rad/s") if a.twist else np.zeros(3)
    m = capacity_margin(robot, rho, pose, w, tipping=not a.no_tipping)
    out = {"robot": robot.name, "rho_m": rho.tolist(), "pose": pose.tolist(), "wrench_N": w.tolist(),
           "twist": t.tolist(), "mu": float(m.mu), "aws_status": Status(int(m.status)).name,
           "nu": float(twist_margin(robot, rho, pose, t))}
    print(jsonio.dumps(out, indent=2))
    return 0


def cmd_plan(a) -> int:
    from planners.__main__ import main as planners_main

    argv = ["--out", a.out] + (["--quick"] if a.quick else []) + (["--task", a.task] if a.task else [])
    return planners_main(argv)


def cmd_simulate(a) -> int:
    from mcdpr_sim.render.replay import render_run
    from mcdpr_sim.sim.events import Cause
    from mcdpr_sim.sim.runner import run_plan

    robot = resolve_robot(a.robot)
    if not Path(a.plan).is_file():
        raise UsageError(f"no such plan file {a.plan!r}; make one with `mcdpr plan` (renders/planner/plans/P1.json)")
    out = Path(a.out)
    res = run_plan(robot, a.plan, out=out)
    err, mu, t = res.tracking_error(), res.log["mu"], res.log["time"]
    summary = {"log": str(res.path), "stop": res.stop.reason, "steps": int(len(t)),
               "tracking_error_max_m": err.max() if err.size else None,
               "mu_min_measured": mu.min() if mu.size else None,
               "events": [e.to_dict() for e in res.events],
               "real_time_factor": (t[-1] - t[0]) / res.timings["loop_s"] if len(t) > 1 else None}
    if a.video:
        summary["video"] = str(render_run(robot, res.log, res.events, a.video, backend=a.gl).path)
    print(jsonio.dumps(summary, indent=2))
    return 1 if any(e.cause == Cause.INSTABILITY for e in res.events) else 0


def cmd_render(a) -> int:
    from mcdpr_sim.render.replay import render_run
    from mcdpr_sim.sim.events import Event
    from mcdpr_sim.sim.logs import read_log

    robot = resolve_robot(a.robot)
    if not Path(a.log).is_file():
        raise UsageError(f"no such log file {a.log!r}; make one with `mcdpr simulate PLAN --out LOG.npz`")
    try:
        header, log = read_log(a.log)
    except (ValueError, OSError) as exc:
        raise UsageError(f"{a.log}: not a simulation log written by `mcdpr simulate` (.npz): "
                         f"{type(exc).__name__}") from None
    from planners.export import robot_fingerprint

    made_for = header.get("inputs", {}).get("robot_fingerprint")
    if made_for != robot_fingerprint(robot):
        raise UsageError(f"{a.log} was simulated with robot {header.get('inputs', {}).get('robot_name')!r}, not "
                         f"{robot.name!r}; pass --robot with the robot of the run")
    events = [Event.from_dict(e) for e in header["events"]]
    out = Path(a.out) if a.out else Path(a.log).with_suffix(".mp4")
    res = render_run(robot, log, events, out, still=out.with_suffix(".png"), backend=a.gl, progress=True)
    print(jsonio.dumps({"video": str(res.path), "still": str(out.with_suffix(".png")), "backend": res.backend,
                      "frames": res.n_frames}, indent=2))
    return 0


def cmd_validate(a) -> int:
    from mcdpr_sim.validation import run_campaign

    summary = run_campaign(Path(a.out), quick=a.quick, workers=a.workers, progress=True)
    print(jsonio.dumps(summary, indent=2))
    return 0


def cmd_models(a) -> int:
    from mcdpr_sim.mjcf import regenerate_models

    for folder in regenerate_models(Path(a.out)):
        print(f"wrote {folder}")
    return 0


def cmd_paper(a) -> int:
    from mcdpr_sim.paper import run_paper

    run_paper(Path(a.out), quick=a.quick, render=not a.no_render, validate=not a.no_validate)
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="mcdpr", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("paper", help="run the paper case end to end (plan, figures, summary) under renders/",
                       description="Plan the paper's pick-and-place task on the planar FASTKIT, write the figures, "
                                   "the selected Pareto plans and a summary under OUT.")
    p.add_argument("--out", default=str(RENDERS), help="output folder (default renders/)")
    p.add_argument("--quick", action="store_true", help="coarse grids: a smoke run in seconds")
    p.add_argument("--no-render", action="store_true", help="skip the videos")
    p.add_argument("--no-validate", action="store_true", help="skip the validation campaign")
    p.set_defaults(fn=cmd_paper)

    p = sub.add_parser("margin", help="capacity margin mu and twist margin nu of one configuration (JSON)",
                       description="Print mu (AWS with base tipping, Eq. 23) and nu (ATS, Eq. 33) as JSON.")
    p.add_argument("--robot", default="planar_fastkit", help="a shipped robot's name (planar_fastkit, light_bases, ...) or a .toml path")
    p.add_argument("--rho", required=True, help="base positions in m, comma-separated, e.g. 0,2.0")
    p.add_argument("--pose", required=True, help="platform x,y,phi in m, m, rad, e.g. 1.0,1.0,0")
    p.add_argument("--wrench", help="required wrench fx,fy,m in N, N, N m (default: the platform's weight)")
    p.add_argument("--twist", help="required twist vx,vy,omega in m/s, m/s, rad/s (default: 0)")
    p.add_argument("--no-tipping", action="store_true", help="ignore base equilibrium (cable limits only)")
    p.set_defaults(fn=cmd_margin)

    p = sub.add_parser("plan", help="plan a task: maps, optimal base scheme, time sets, Pareto front, plan files",
                       description="Solve the paper's bi-objective problem (43) for a task file.")
    p.add_argument("--task", help="task TOML (default scenarios/tasks/paper_pick_place.toml)")
    p.add_argument("--out", default=str(RENDERS / "planner"), help="output folder")
    p.add_argument("--quick", action="store_true", help="coarse grids")
    p.set_defaults(fn=cmd_plan)

    p = sub.add_parser("simulate", help="run a plan file in MuJoCo under the closed-loop controller",
                       description="Simulate a plan (from `mcdpr plan`) at 1 kHz; write the log (.npz) and print "
                                   "a JSON summary: events, tracking error, mu at the measured state.")
    p.add_argument("plan", help="plan file (JSON), e.g. renders/planner/plans/P1.json")
    p.add_argument("--robot", default="planar_fastkit", help="robot name or .toml (must match the plan)")
    p.add_argument("--out", default=str(RENDERS / "sim" / "run.npz"), help="log file (.npz)")
    p.add_argument("--video", help="also render an MP4 here")
    p.add_argument("--gl", choices=["egl", "osmesa", "auto"], help="off-screen GL backend (default $MUJOCO_GL, then auto)")
    p.set_defaults(fn=cmd_simulate)

    p = sub.add_parser("render", help="MP4 video and PNG still of a simulation log",
                       description="Replay a log: cables coloured by tension, margins and events overlaid.")
    p.add_argument("log", help="simulation log (.npz) from `mcdpr simulate`")
    p.add_argument("--robot", default="planar_fastkit", help="robot name or .toml of the run")
    p.add_argument("--out", help="video path (default: the log path with .mp4)")
    p.add_argument("--gl", choices=["egl", "osmesa", "auto"], help="off-screen GL backend (default $MUJOCO_GL, then auto)")
    p.set_defaults(fn=cmd_render)

    p = sub.add_parser("validate", help="validation campaign: predicted margins vs simulated events, report",
                       description="Static boundary and trajectory campaigns over several robots; parallel, "
                                   "restartable; report under OUT.")
    p.add_argument("--out", default=str(RENDERS / "validation"), help="output folder")
    p.add_argument("--quick", action="store_true", help="a representative subset (about a minute)")
    p.add_argument("--workers", type=int, help="processes (default: all cores)")
    p.set_defaults(fn=cmd_validate)

    p = sub.add_parser("models", help="write the MJCF models of the shipped robots (make models: into models/)",
                       description="Write OUT/<robot>/ (robot XML, scene XML, README) for every model robot.")
    p.add_argument("--out", default=str(RENDERS / "models"),
                   help="output folder (default renders/models; `make models` passes --out models)")
    p.set_defaults(fn=cmd_models)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_requested_backend()           # before anything imports mujoco
        return args.fn(args)
    except InputError as exc:             # robot/task/plan files, options, models: message names the fix
        print(f"mcdpr: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:           # no off-screen GL backend: the message names the package
        if type(exc).__name__ not in ("RenderBackendError", "GLBackendMissing"):
            raise
        print(f"mcdpr: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
