"""The ``mcdpr`` command: one subcommand per main job.

    mcdpr paper     the paper case end to end, outputs under ./renders/
    mcdpr margin    capacity and twist margins of one configuration (JSON)
    mcdpr plan      plan a task (efficiency maps, DP, time sets, Pareto, plans)
    mcdpr simulate  run a plan in MuJoCo under the closed-loop controller (log + JSON)
    mcdpr render    MP4 video (and a PNG still) of a simulation log
    mcdpr view      look at a plan or a log in MuJoCo's interactive viewer (needs a display)
    mcdpr validate  predicted margins against simulated events: campaign and report
    mcdpr models    write the MuJoCo models (MJCF) of the shipped robots, or of your robot files
    mcdpr study     model-mismatch study: event probability against the predicted margin
    mcdpr sweep     design sweep: planner and simulation per robot design

``simulate``, ``render`` and ``view`` take the robot from the plan or log (which record it)
when ``--robot`` is not given.

Exit status: 0 done; 1 a simulation went unstable (simulate); 2 bad input (one line on
stderr naming the input and the fix); 141 (128 + SIGPIPE, what a shell shows for a
command killed by SIGPIPE) when the reader of stdout went away (``mcdpr ... | head -1``):
then nothing more is printed, and files already written (a log) are kept.
Every output path is checked before the work starts.

Results go to stdout, everything else to stderr through the ``mcdpr`` logger (``logging``;
its children: ``mcdpr.compiled``, ``mcdpr.paper``, ``mcdpr.planners``), before or after the
subcommand: by default progress bars and notices (WARNING: the ``--quick`` note, the first-run
compile notice); ``-q``/``--quiet`` neither (results and errors only); ``-v``/``--verbose`` also
each stage (INFO: inputs resolved, model built, steps simulated, files written, with timings).
Errors are one line whatever the verbosity.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import re
import stat
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mcdpr_sim import __version__, jsonio
from mcdpr_sim.compiled import WarmUpError, warm_up
from mcdpr_sim.render.gl import check_requested_backend
from mcdpr_sim.robot import resolve_robot
from mcdpr_sim.robot.errors import InputError

#: Every default output goes under ./renders of the current directory.
RENDERS = Path("renders")

#: Exit status when stdout's reader closed the pipe (128 + SIGPIPE).
EXIT_BROKEN_PIPE = 141

#: The command's logger; the library's modules log to its children (``mcdpr.compiled``, ...).
LOG = logging.getLogger("mcdpr")

#: Logger level of -q, the default and -v: notices are WARNING, stage messages INFO.
LEVELS = {-1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO}


class UsageError(InputError):
    """Bad command-line input: the message is printed as one line."""


class _StdoutClosed(Exception):
    """The reader of stdout went away (internal: main exits quietly with EXIT_BROKEN_PIPE)."""


def _emit(text: str) -> None:
    """Print ``text`` on stdout and flush it; a closed pipe raises _StdoutClosed."""
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise _StdoutClosed from None


#: A plain decimal number: digits, an optional fraction and exponent. Not '1_0' (Python's
#: float reads 10), 'nan', 'inf', '0x1p3', or non-ASCII digits.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _floats(text: str, n: int, what: str, unit: str) -> np.ndarray:
    parts = [v.strip() for v in text.split(",")]
    vals = [float(v) for v in parts] if all(_NUMBER.fullmatch(v) for v in parts) else []
    if len(vals) != n or not np.isfinite(vals).all():
        raise UsageError(f"--{what}: expected {n} comma-separated numbers in {unit}, got {text!r}")
    return np.array(vals)


def _count(text: str) -> int:
    """argparse type of a count of processes: a whole number >= 1."""
    if not re.fullmatch(r"\+?[0-9]+", text.strip()) or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1, got {text!r} "
                                         "(leave --workers out to use every core)")
    return int(text)


# --------------------------------------------------------------------------- output paths


def _nearest_folder(p: Path, what: str, text: str) -> Path:
    """The nearest existing ancestor of p, which must be a folder this process can create files in."""
    for anc in p.parents:
        try:
            st = anc.stat()
        except FileNotFoundError:
            continue
        except NotADirectoryError:          # an ancestor above is a file: found below
            continue
        except OSError as exc:
            raise UsageError(f"{what} {text!r}: cannot look at {anc} ({exc.strerror}); choose another path")
        if not stat.S_ISDIR(st.st_mode):
            raise UsageError(f"{what} {text!r} is under {anc}, which is a file, not a folder; choose a path "
                             "in a folder")
        try:                                # the only sure test (root, read-only mounts, /proc)
            fd, probe = tempfile.mkstemp(prefix=".mcdpr-probe-", dir=anc)
        except OSError as exc:
            raise UsageError(f"{what} {text!r}: cannot create files in {anc} ({exc.strerror}); choose a "
                             "writable folder") from None
        os.close(fd)
        os.unlink(probe)
        return anc
    raise UsageError(f"{what} {text!r}: no folder of it exists; choose another path")   # pragma: no cover


def _check_text(text: str | None, what: str, example: str) -> Path:
    if text is None or not text.strip():
        raise UsageError(f"{what}: empty path; give one, e.g. {what}={example}")
    if "\x00" in text:
        raise UsageError(f"{what} {text!r}: a path cannot hold a NUL character")
    p = Path(os.path.abspath(text))
    try:
        too_long = any(len(os.fsencode(part)) > 255 for part in p.parts)
    except UnicodeError:
        raise UsageError(f"{what} {text!r}: not a file name this system can encode") from None
    if too_long:
        raise UsageError(f"{what} {text!r}: a file or folder name is longer than 255 bytes; shorten it")
    return p


def _stat(p: Path, what: str, text: str, kind: str) -> os.stat_result | None:
    """os.stat of p, None if it does not exist; UsageError if it cannot be looked at."""
    try:
        return p.stat()
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise UsageError(f"{what} {text!r}: cannot look at it ({exc.strerror}); choose another {kind}") from None


def _output_path(text: str | None, what: str, suffix: str) -> Path:
    """The absolute path of an output file, checked before any work; raises UsageError.

    Refused, each with the fix: '' (or blank), a name without ``suffix`` (e.g. ``.npz``), an
    existing folder or non-regular file (a FIFO, a device) at the path, a path under a regular
    file, a folder this process cannot create files in. An existing regular file is kept until
    the new one is complete (outputs are written to a temporary file and renamed). The path is
    absolute, so ``pipe:1.mp4`` is a file named that, never an ffmpeg protocol.
    """
    example = f"out{suffix}"
    p = _check_text(text, what, example)
    if text.endswith(("/", os.sep)):
        raise UsageError(f"{what} {text!r} names a folder; give a file path, e.g. {what}={text}{example}")
    st = _stat(p, what, text, "path")
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise UsageError(f"{what} {text!r} is a folder; give a file path, e.g. {what}={os.path.join(text, example)}")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise UsageError(f"{what} {text!r} is not a regular file (a device, pipe or socket); give a file path")
    if p.suffix.lower() != suffix:
        raise UsageError(f"{what} {text!r}: expected a {suffix} file name, e.g. {what}={p.stem or 'out'}{suffix}")
    _nearest_folder(p, what, text)
    return p


def _output_folder(text: str | None, what: str) -> Path:
    """The absolute path of an output folder, checked before any work; raises UsageError.

    Refused: '' (or blank), an existing file at the path, a path under a regular file, a
    folder this process cannot create files in. A missing folder is fine (made later).
    """
    p = _check_text(text, what, "renders/out")
    st = _stat(p, what, text, "folder")
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise UsageError(f"{what} {text!r} is a file, not a folder; give a folder (it is made if missing)")
    if st is not None:                      # an existing folder: outputs go in it
        _nearest_folder(p / "x", what, text)
    else:
        _nearest_folder(p, what, text)
    return p


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


# --------------------------------------------------------------------------- robots recorded in plans and logs

_ROBOT_NAME = re.compile(r"[A-Za-z0-9_.-]+")


def _recorded_robot(path, name, fingerprint, what: str):
    """The robot a plan or log records: its robot file, else the shipped robot of its name (the
    candidates ``path``: (kind 'file' | 'name', text) in the order to try), the first with the
    recorded fingerprint; else the first that loads (its parameters differ: the plan or log check
    that follows says so, as with --robot); else UsageError asking for --robot.

    The file goes first for plans (a plan records the file it was made from), the name first for
    logs (a log records the robot it simulated: an elastic variant shares the plan's fingerprint).
    """
    from mcdpr_sim.robot import ROBOTS_DIR
    from planners.export import robot_fingerprint

    loaded = []
    for kind, c in path:
        if not isinstance(c, str) or not c:
            continue
        f = Path(c) if kind == "file" else (ROBOTS_DIR / f"{c}.toml" if _ROBOT_NAME.fullmatch(c) else None)
        if f is None or not f.is_file():
            continue
        try:
            robot = resolve_robot(f)
        except InputError:
            continue
        if fingerprint is None or robot_fingerprint(robot) == fingerprint:
            return robot
        loaded.append(robot)
    if loaded:
        return loaded[0]
    raise UsageError(f"{what} was made with robot {name!r}, whose file is not here with the same parameters; "
                     "pass --robot NAME|FILE with the robot of the run")


def _robot_of_plan(plan_path: str):
    """The robot a plan file was made for (``robot.path``, then ``robot.name``)."""
    from planners.export import load_plan

    rec = load_plan(plan_path).get("robot", {})
    return _recorded_robot([("file", rec.get("path")), ("name", rec.get("name"))], rec.get("name"),
                           rec.get("fingerprint"), f"plan {plan_path!r}")


def _robot_of_log(header: dict, log_path: str):
    """The robot a log was simulated with (its ``inputs.robot_name``, then its plan's robot file)."""
    inputs = header.get("inputs", {})
    cands = [("name", inputs.get("robot_name"))]
    plan_path = inputs.get("plan_path")
    if isinstance(plan_path, str) and plan_path and Path(plan_path).is_file():
        try:
            from planners.export import load_plan
            cands.append(("file", load_plan(plan_path).get("robot", {}).get("path")))
        except InputError:
            pass
    return _recorded_robot(cands, inputs.get("robot_name"), inputs.get("robot_fingerprint"), f"log {log_path!r}")


def _video_options(a) -> dict:
    """fps, width, height and camera of --fps, --size, --camera (UsageError when malformed)."""
    from mcdpr_sim.render.offscreen import parse_size

    try:
        width, height = parse_size(a.size)
    except ValueError as exc:
        raise UsageError(f"--size: {exc}") from None
    from mcdpr_sim.mjcf.names import CAMERAS
    from mcdpr_sim.render.offscreen import FIT_CAMERA

    cameras = (FIT_CAMERA,) + CAMERAS
    if a.camera not in cameras:
        raise UsageError(f"--camera {a.camera!r}: not a camera; use one of {', '.join(cameras)}")
    return dict(fps=float(a.fps), width=width, height=height, camera=a.camera)


def _fps(text: str) -> float:
    """argparse type of --fps: a plain positive number."""
    if not _NUMBER.fullmatch(text.strip()) or not (0 < float(text) <= 240):
        raise argparse.ArgumentTypeError(f"expected a frame rate from 1 to 240 frames per s, got {text!r}")
    return float(text)


def _speed(text: str) -> float:
    """argparse type of view's --speed: a plain number from 0.01 to 100 (x real time)."""
    if not _NUMBER.fullmatch(text.strip()) or not (0.01 <= float(text) <= 100):
        raise argparse.ArgumentTypeError(f"expected a playback speed from 0.01 to 100 (x real time), got {text!r}")
    return float(text)


def cmd_margin(a) -> int:
    from mcdpr_sim.analytic.ats import twist_margin
    from mcdpr_sim.analytic.aws import Status, capacity_margin
    from mcdpr_sim.analytic.inputs import check_configuration

    robot = resolve_robot(a.robot)
    LOG.info("margin: robot %s (%s)", robot.name, robot.source)
    rho = _floats(a.rho, robot.n_bases, "rho", "m (one per base)")
    pose = _floats(a.pose, 3, "pose", "m, m, rad (x, y, phi)")
    w = _floats(a.wrench, 3, "wrench", "N, N, N m") if a.wrench is not None else \
        np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    t = _floats(a.twist, 3, "twist", "m/s, m/s, rad/s") if a.twist is not None else np.zeros(3)
    check_configuration(robot, rho, pose)        # overlapping bases, rho out of bounds, platform in the floor
    t0 = time.perf_counter()
    m = capacity_margin(robot, rho, pose, w, tipping=not a.no_tipping)
    nu = float(twist_margin(robot, rho, pose, t))
    LOG.info("margin: mu and nu computed in %.3f s", time.perf_counter() - t0)
    out = {"robot": robot.name, "rho_m": rho.tolist(), "pose": pose.tolist(), "wrench_N": w.tolist(),
           "twist": t.tolist(), "mu": float(m.mu), "aws_status": Status(int(m.status)).name,
           "nu": nu}
    _emit(jsonio.dumps(out, indent=2))
    return 0


def _quick_notice(task_file: str | None) -> None:
    """A notice (WARNING, one line on stderr unless -q): --quick replaces the task's grid steps."""
    from planners.paper_case import QUICK_RHO_STEP, QUICK_T_STEP
    from planners.task import default_task, load_task

    task = load_task(task_file) if task_file else default_task()
    rho = "exact" if task.rho_step is None else f"{task.rho_step:g} m"
    LOG.warning("note: --quick replaces the task's grids (rho_step %s, t_step %g s) by %g m and %g s; leave "
                "--quick out to plan on the task's own", rho, task.t_step, QUICK_RHO_STEP, QUICK_T_STEP)


def _warm_up(a, layers) -> None:
    """compiled.warm_up of the layers the command runs, its bar hidden under -q, its time said under -v."""
    t0 = time.perf_counter()
    try:
        done = warm_up(layers, progress=not a.quiet)
    except WarmUpError as exc:             # one line; the workers' logs under -v
        LOG.debug("%s", exc.log)
        print(f"mcdpr: error: {exc} (-v shows the workers' logs)", file=sys.stderr)
        raise SystemExit(1) from None
    except KeyboardInterrupt:              # what was compiled is cached: the next run goes on from there
        print("mcdpr: interrupted while compiling the numba kernels (what was compiled is cached)", file=sys.stderr)
        raise SystemExit(130) from None
    if done:
        LOG.info("compiled the numba kernels (%s) in %.1f s", ", ".join(done), time.perf_counter() - t0)


def cmd_plan(a) -> int:
    _output_folder(a.out, "--out")
    import dataclasses

    from planners.__main__ import main as planners_main
    from planners.__main__ import preflight
    from planners.task import default_task, load_task

    task = load_task(a.task) if a.task else default_task()
    if a.robot is not None:                 # --robot overrides the task's robot
        task = dataclasses.replace(task, robot=str(resolve_robot(a.robot).source))
    from planners.paper_case import robot_for

    robot = robot_for(task)
    if len(robot.active_bases) == 2:        # two degrees of kinematic redundancy: the two-base planner
        return _plan_two_bases(a, robot, task)
    preflight(task, quick=a.quick, convergence=a.convergence)    # refusals first
    LOG.info("plan: task %s, robot %s, output under %s", a.task or "the paper case (default)",
             task.robot or "planar_fastkit (default)", a.out)
    if a.quick:
        _quick_notice(a.task)
    _warm_up(a, ("analytic", "planner"))
    argv = (["--out", a.out] + (["--quick"] if a.quick else []) + (["--task", a.task] if a.task else [])
            + (["--robot", a.robot] if a.robot is not None else [])
            + ([] if a.convergence else ["--no-convergence"]) + (["--quiet"] if a.quiet else []))
    return planners_main(argv)


def _plan_two_bases(a, robot, task) -> int:
    """``mcdpr plan`` for a robot with two active bases (``planners.two_bases``): OUT/plans/P1..P3.json
    and OUT/summary.json (t1_min, t2_min, the selected pairs, timings), printed as JSON."""
    import dataclasses

    from planners.export import write_plan
    from planners.paper_case import QUICK_T_STEP
    from planners.two_bases import check_two_base_plannable, plan_dict_two, plan_two_bases

    if a.quick:
        task = dataclasses.replace(task, t_step=QUICK_T_STEP)
    check_two_base_plannable(robot, task)    # refusals (one line) before any work
    LOG.info("plan: two active bases (%s), task %s, output under %s", robot.name, task.name, a.out)
    t0 = time.perf_counter()
    res = plan_two_bases(robot, task)
    out = Path(a.out)
    plans = {}
    for s in res.selection:
        plans[s.label] = str(write_plan(out / "plans" / f"{s.label}.json",
                                        plan_dict_two(robot, task, res.maps, res.schemes[s.label], s.label)))
    ts = res.time_sets
    summary = {"robot": robot.name, "task": task.name, "active_bases": [robot.bases[j].name for j in robot.active_bases],
               "t1_min_s": ts.t1_min, "t2_min_s": ts.t2_min, "feasible_pairs": int(ts.feasible.sum()),
               "pairs": int(ts.feasible.size),
               "selected": {s.label: {"t1_s": s.t1, "t2_s": s.t2, "f1_s": s.f1, "f2": s.f2, "plan": plans[s.label]}
                            for s in res.selection},
               "timings_s": res.timings, "wall_s": time.perf_counter() - t0}
    jsonio.write_atomic(out / "summary.json", jsonio.dumps(summary, indent=1))
    _emit(jsonio.dumps(summary, indent=2))
    return 0


def _save_log(out: Path, res) -> tuple[Path, str | None]:
    """Write the run's log to out; if that fails after all (the folder went away, the disk is full),
    to a temporary file instead: (path written, the error line to print, or None)."""
    from mcdpr_sim.sim.logs import write_log

    try:
        return write_log(out, res.header, res.log), None
    except OSError as exc:
        fd, rescue = tempfile.mkstemp(prefix="mcdpr-run-", suffix=".npz")
        os.close(fd)
        path = write_log(rescue, res.header, res.log)
        return path, (f"--out {str(out)!r}: the log could not be written ({exc.strerror or exc}); the run is saved "
                      f"at {path} instead: move it where you want it")


def cmd_simulate(a) -> int:
    out = _output_path(a.out, "--out", ".npz")
    video = _output_path(a.video, "--video", ".mp4") if a.video is not None else None
    vopts = _video_options(a)
    robot = resolve_robot(a.robot) if a.robot is not None else None
    if not Path(a.plan).is_file():
        raise UsageError(f"no such plan file {a.plan!r}; make one with `mcdpr plan` (renders/planner/plans/P1.json)")
    if _same_file(out, Path(a.plan)):
        raise UsageError(f"--out {a.out!r} is the plan file itself; give the log another path")
    if robot is None:                        # the plan records its robot
        robot = _robot_of_plan(a.plan)
    from mcdpr_sim.sim.events import Cause
    from mcdpr_sim.sim.runner import load_checked_plan, run_plan

    load_checked_plan(a.plan, robot)         # a refused plan: its error before the backend check
    options = _sim_options(a, robot)
    LOG.info("simulate: plan %s, robot %s (%s), log %s", a.plan, robot.name, robot.source, out)
    if video is not None:                    # no GL library at all: say so before the run, not after
        from mcdpr_sim.render.offscreen import require_libraries
        require_libraries(a.gl)
    _warm_up(a, ("analytic", "control"))
    t0 = time.perf_counter()
    res = run_plan(robot, a.plan, out=None, options=options)
    LOG.info("simulate: model built and %d steps simulated (%s cables) in %.1f s (loop %.1f s, controller %.1f s, "
             "post-processing %.1f s)", len(res.log["time"]), res.header["cable_model"], time.perf_counter() - t0,
             res.timings.get("loop_s", 0.0), res.timings.get("controller_s", 0.0),
             res.timings.get("postprocess_s", 0.0))
    path, save_error = _save_log(out, res)
    LOG.info("simulate: wrote %s", path)
    err, mu, t = res.tracking_error(), res.log["mu"], res.log["time"]
    summary = {"log": str(path), "cable_model": res.header["cable_model"], "stop": res.stop.reason, "steps": int(len(t)),
               "tracking_error_max_m": err.max() if err.size else None,
               "mu_min_measured": mu.min() if mu.size else None,
               "events": [e.to_dict() for e in res.events],
               "real_time_factor": (t[-1] - t[0]) / res.timings["loop_s"] if len(t) > 1 else None}
    if video is not None:
        from mcdpr_sim.render.offscreen import RenderBackendError
        from mcdpr_sim.render.replay import render_run
        t0 = time.perf_counter()
        try:
            summary["video"] = str(render_run(robot, res.log, res.events, video, backend=a.gl, **vopts).path)
        except RenderBackendError as exc:
            raise RenderBackendError(f"{exc}; the log is saved at {path}: render it later with "
                                     f"`mcdpr render {path}`") from None
        LOG.info("simulate: wrote %s in %.1f s", summary["video"], time.perf_counter() - t0)
    _emit(jsonio.dumps(summary, indent=2))
    if save_error:
        raise UsageError(save_error)
    return 1 if any(e.cause == Cause.INSTABILITY for e in res.events) else 0


def _sim_options(a, robot):
    """SimOptions of ``--cables`` and ``--bases`` (None: the robot file's choices), checked against
    the robot before anything runs (``--bases friction`` needs every base's friction)."""
    import dataclasses

    from mcdpr_sim import mjcf
    from mcdpr_sim.sim.runner import SimOptions

    opts = SimOptions(cable_model=a.cables)
    if getattr(a, "bases", None):
        opts = dataclasses.replace(opts, physics=dataclasses.replace(opts.physics, base_hold=a.bases))
    mjcf.base_holds(robot, opts.physics)
    return opts


def cmd_render(a) -> int:
    out = _output_path(a.out, "--out", ".mp4") if a.out is not None else None
    vopts = _video_options(a)
    from mcdpr_sim.sim.logs import log_events, read_log

    robot = resolve_robot(a.robot) if a.robot is not None else None
    log_path = Path(a.log)
    header, log = read_log(log_path)
    if out is None:
        out = _output_path(str(log_path.with_suffix(".mp4")), "the video (LOG with .mp4; or give --out)", ".mp4")
    still = _output_path(str(out.with_suffix(".png")), "the still (the video path with .png)", ".png")
    for p in (out, still):
        if _same_file(p, log_path):
            raise UsageError(f"{p} is the log itself; give --out another .mp4 path")
    from planners.export import robot_fingerprint

    inputs = header["inputs"]
    if robot is None:                        # the log records its robot
        robot = _robot_of_log(header, a.log)
    if inputs.get("robot_fingerprint") != robot_fingerprint(robot):
        raise UsageError(f"{a.log} was simulated with robot {inputs.get('robot_name')!r}, not "
                         f"{robot.name!r}; pass --robot with the robot of the run")
    events = log_events(header, a.log)
    LOG.info("render: log %s (%d steps, %d events), robot %s (%s)", a.log, len(log["time"]), len(events),
             robot.name, robot.source)
    from mcdpr_sim.render.offscreen import require_libraries
    from mcdpr_sim.render.replay import check_replayable, render_run
    from mcdpr_sim.sim.runner import install_warning_handler

    install_warning_handler()                 # MuJoCo's warnings: Python warnings, not ./MUJOCO_LOG.TXT
    t0 = time.perf_counter()
    model = check_replayable(robot, log, a.log)
    LOG.info("render: model built in %.1f s", time.perf_counter() - t0)
    require_libraries(a.gl)
    t0 = time.perf_counter()
    res = render_run(robot, log, events, out, still=still, backend=a.gl, progress=not a.quiet, model=model,
                     **vopts)
    LOG.info("render: wrote %s and %s (%d frames, %s) in %.1f s", res.path, still, res.n_frames, res.backend,
             time.perf_counter() - t0)
    _emit(jsonio.dumps({"video": str(res.path), "still": str(still), "backend": res.backend,
                        "frames": res.n_frames, "size": [res.width, res.height], "fps": res.fps,
                        "robot": robot.name}, indent=2))
    return 0


def cmd_view(a) -> int:
    target = Path(a.target)
    if target.suffix.lower() not in (".json", ".npz"):
        raise UsageError(f"{a.target!r}: give a plan file (.json, from `mcdpr plan`) or a simulation log (.npz, "
                         "from `mcdpr simulate`)")
    if not target.is_file():
        raise UsageError(f"no such file {a.target!r}; make a plan with `mcdpr plan` or a log with `mcdpr simulate`")
    from mcdpr_sim.view import check_display, live, play

    if a.live and target.suffix.lower() != ".json":
        raise UsageError(f"--live runs a plan's controller in the viewer; {a.target!r} is a log: drop --live "
                         "(a log is replayed)")
    check_display()                           # headless: one line, exit 2, before any work
    robot = resolve_robot(a.robot) if a.robot is not None else None
    from mcdpr_sim.render.replay import check_replayable
    from mcdpr_sim.sim.runner import install_warning_handler

    install_warning_handler()
    if target.suffix.lower() == ".json":
        from mcdpr_sim.sim.runner import load_checked_plan, run_plan

        robot = robot or _robot_of_plan(a.target)
        load_checked_plan(a.target, robot)
        LOG.info("view: plan %s, robot %s (%s)", a.target, robot.name, robot.source)
        _warm_up(a, ("analytic", "control"))
        if a.live:
            return live(robot, a.target, _sim_options(a, robot), speed=a.speed, title=str(a.target))
        LOG.warning("view: running %s in closed loop first (a few seconds)", a.target)
        t0 = time.perf_counter()
        res = run_plan(robot, a.target, out=None, options=_sim_options(a, robot))
        LOG.info("view: %d steps simulated in %.1f s", len(res.log["time"]), time.perf_counter() - t0)
        log, title = res.log, f"{a.target}: closed-loop run, {res.stop.reason}, {len(res.events)} events"
    else:
        from mcdpr_sim.sim.logs import read_log
        from planners.export import robot_fingerprint

        header, log = read_log(target)
        robot = robot or _robot_of_log(header, a.target)
        if header["inputs"].get("robot_fingerprint") != robot_fingerprint(robot):
            raise UsageError(f"{a.target} was simulated with robot {header['inputs'].get('robot_name')!r}, not "
                             f"{robot.name!r}; pass --robot with the robot of the run")
        title = f"{a.target}: {len(header.get('events', []))} events"
        LOG.info("view: log %s (%d steps), robot %s (%s)", a.target, len(log["time"]), robot.name, robot.source)
    model = check_replayable(robot, log, a.target)
    return play(robot, model, log, speed=a.speed, title=title)


def cmd_validate(a) -> int:
    from mcdpr_sim.validation import campaign, engine

    shard = campaign.parse_shard(a.shard) if a.shard is not None else None    # bad input: before anything
    if a.merge and (shard is not None or a.scheduler is not None):
        raise UsageError("--merge runs no case (it builds the report from OUT/cases alone): drop "
                         + ("--shard" if shard is not None else "--scheduler"))
    out = _output_folder(a.out, "--out")
    if a.merge:
        summary = campaign.merge_campaign(out, quick=True if a.quick else None)
        LOG.info("validate: merged %d shards of %s", summary["engine"]["merged_shards"], out)
        return _print_validation(a, out, summary)
    if a.scheduler is not None:
        n = engine.check_scheduler(a.scheduler)      # unreachable: one line, before anything starts
        if n == 0:
            LOG.warning("validate: the scheduler at %s has no workers yet: the cases wait until one joins "
                        "(`dask worker %s`)", a.scheduler, a.scheduler)
        LOG.info("validate: the scheduler at %s has %d workers", a.scheduler, n)
        out = out.resolve()                          # the workers elsewhere need not share this cwd
    from mcdpr_sim.validation import run_campaign

    # before the workers start: they load the compiled cache (trajectory cases: the planner's too)
    _warm_up(a, ("analytic", "control", "planner", "validation"))
    LOG.info("validate: %s campaign, output under %s", "quick" if a.quick else "full", out)
    where = {k: v for k, v in (("scheduler", a.scheduler), ("shard", shard)) if v is not None}
    t0 = time.perf_counter()
    try:
        summary = run_campaign(out, quick=a.quick, workers=a.workers, progress=not a.quiet, **where)
    except KeyboardInterrupt:       # Ctrl-C: the engine cancelled the tasks and closed the cluster
        print(f"mcdpr: validate: interrupted; the finished cases are kept in {out / 'cases'}: run the same "
              "command again to go on", file=sys.stderr)
        return 130                  # 128 + SIGINT, what a shell shows for a command stopped by Ctrl-C
    LOG.info("validate: campaign done in %.1f s; wrote %s", time.perf_counter() - t0, out)
    if "shard" in summary:          # a shard writes cases, not the report
        if a.json:
            _emit(jsonio.dumps(summary, indent=2))
        else:
            (i, n), c = summary["shard"], summary["cache"]
            crashed = f", {summary['crashed']} crashed" if summary["crashed"] else ""
            _emit(f"validation: shard {i}/{n}: {summary['cases']} of {summary['of']} cases in {out / 'cases'} "
                  f"({c['loaded']} loaded, {c['recomputed']} computed{crashed}); when every shard is done: "
                  f"mcdpr validate --merge --out {a.out}")
        return 0
    return _print_validation(a, out, summary)


def _print_validation(a, out: Path, summary: dict) -> int:
    """The summary of a campaign on stdout: JSON with --json, else the table and one line."""
    from mcdpr_sim.validation.report import console_summary

    if a.json:                      # for scripts: the summary alone, strict JSON (also in OUT/summary.json)
        _emit(jsonio.dumps(summary, indent=2))
    else:
        report = out / "report.md"
        try:
            report = report.relative_to(Path.cwd())       # as the user would type it
        except ValueError:
            pass
        _emit(console_summary(summary, report))
    return 0


def cmd_models(a) -> int:
    out = _output_folder(a.out, "--out")
    if a.robots:                            # the user's own robots: checked (every file) before writing
        from mcdpr_sim.mjcf.files import write_model_files

        robots = [resolve_robot(r) for r in a.robots]
        for robot in robots:
            LOG.info("models: robot %s (%s)", robot.name, robot.source)
        names = [r.name for r in robots]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise UsageError(f"robots {dup} appear twice (each writes OUT/<name>/); give each robot once")
        for robot, text in zip(robots, a.robots):
            _emit(f"wrote {write_model_files(robot, out, source=text)}")
        return 0
    from mcdpr_sim.mjcf import regenerate_models

    for folder in regenerate_models(out):
        _emit(f"wrote {folder}")
    return 0


def cmd_paper(a) -> int:
    out = _output_folder(a.out, "--out")
    from mcdpr_sim.paper import run_paper

    _warm_up(a, ("analytic", "control", "planner") + (() if a.no_validate else ("validation",)))
    run_paper(out, quick=a.quick, render=not a.no_render, validate=not a.no_validate, progress=not a.quiet)
    return 0


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (``UsageError``, printed by ``main``).

    argparse reads a value starting with '-' (``--rho -1,2``) as an option, and says
    "expected one argument": the message then says to write ``--rho=-1,2``.
    """

    _argv: tuple[str, ...] = ()

    def parse_known_args(self, args=None, namespace=None):
        self._argv = tuple(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message):
        m = re.match(r"argument (-[-\w]+)(?:/[-\w]+)*: expected one argument", message)
        if m:
            opt = m.group(1)
            argv = self._argv
            for i, tok in enumerate(argv[:-1]):
                if len(tok) > 2 and tok.startswith("--") and opt.startswith(tok) and argv[i + 1].startswith("-"):
                    message += f" (a value starting with '-' reads as an option: write {opt}={argv[i + 1]})"
                    break
            else:
                message += f" (write {opt}=VALUE)"
        cmd = self.prog.removeprefix("mcdpr").strip()
        where = f"{cmd}: " if cmd else ""
        raise UsageError(f"{where}{message} (see `{self.prog} --help`)")


def _add_verbosity(p: argparse.ArgumentParser) -> None:
    """-q/--quiet and -v/--verbose (dest ``verbosity``: -1, 1; absent: 0), on the command and on every
    subcommand so that either place works. Their default is SUPPRESS: a subcommand's own default
    would overwrite a -q given before it (``mcdpr -q plan``)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1, default=argparse.SUPPRESS,
                   help="no progress bars and no notices on stderr: results (stdout) and errors only")
    g.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=1, default=argparse.SUPPRESS,
                   help="also say on stderr what each stage did (inputs, model, steps, files) and how long it took")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="mcdpr", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_verbosity(ap)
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
    p.add_argument("--robot", help="robot name or .toml (default: the task's robot, else planar_fastkit); "
                                   "overrides the task file's robot")
    p.add_argument("--quick", action="store_true", help="coarse grids (replace the task's rho_step and t_step; "
                                                         "says so on stderr)")
    conv = p.add_mutually_exclusive_group()
    conv.add_argument("--convergence", action="store_true",
                      help="also run the rho_2 grid-convergence study (about 30 s more; writes convergence.txt)")
    conv.add_argument("--no-convergence", dest="convergence", action="store_false",
                      help="skip the grid-convergence study (the default)")
    p.set_defaults(fn=cmd_plan)

    p = sub.add_parser("simulate", help="run a plan file in MuJoCo under the closed-loop controller",
                       description="Simulate a plan (from `mcdpr plan`) at 1 kHz; write the log (.npz) and print "
                                   "a JSON summary: events, tracking error, mu at the measured state.")
    p.add_argument("plan", help="plan file (JSON), e.g. renders/planner/plans/P1.json")
    p.add_argument("--robot", help="robot name or .toml (default: the robot the plan records; must match it)")
    p.add_argument("--out", default=str(RENDERS / "sim" / "run.npz"), help="log file (.npz)")
    p.add_argument("--cables", choices=["ideal", "elastic"],
                   help="cable model: ideal force sources or winch-driven elastic cables (default: the robot "
                        "file's cable_model)")
    p.add_argument("--bases", choices=["auto", "rigid", "friction"],
                   help="base holds: rigid (brakes and a position servo, the paper's model), friction (Coulomb "
                        "feet, a wheel drive with force and traction limits) or auto (default: friction where "
                        "the robot file gives a base 'friction')")
    p.add_argument("--video", help="also render an MP4 here")
    _add_video_options(p)
    p.set_defaults(fn=cmd_simulate)

    p = sub.add_parser("render", help="MP4 video and PNG still of a simulation log",
                       description="Replay a log: cables coloured by tension, margins and events overlaid.")
    p.add_argument("log", help="simulation log (.npz) from `mcdpr simulate`")
    p.add_argument("--robot", help="robot name or .toml of the run (default: the robot the log records)")
    p.add_argument("--out", help="video path (default: the log path with .mp4)")
    _add_video_options(p)
    p.set_defaults(fn=cmd_render)

    p = sub.add_parser("view", help="look at a plan or a log in MuJoCo's interactive viewer (needs a display)",
                       description="Open MuJoCo's viewer on a plan (run first in closed loop, as `mcdpr "
                                   "simulate` runs it, then played in real time; with --live the controller runs "
                                   "in the viewer) or on a log (replayed). Needs a display; headless it says so "
                                   "and exits with status 2.")
    p.add_argument("target", help="a plan file (.json, from `mcdpr plan`) or a simulation log (.npz)")
    p.add_argument("--robot", help="robot name or .toml (default: the one the plan or log records)")
    p.add_argument("--cables", choices=["ideal", "elastic"], help="cable model of a plan's run "
                                                                  "(default: the robot file's)")
    p.add_argument("--bases", choices=["auto", "rigid", "friction"],
                   help="base holds: rigid (brakes and a position servo, the paper's model), friction (Coulomb "
                        "feet, a wheel drive with force and traction limits) or auto (default: friction where "
                        "the robot file gives a base 'friction')")
    p.add_argument("--speed", type=_speed, default=1.0, help="playback speed, x real time (default 1)")
    p.add_argument("--live", action="store_true", help="a plan: run the controller inside the viewer, step by "
                                                       "step, paced to --speed (then replay the run)")
    p.set_defaults(fn=cmd_view)

    p = sub.add_parser("validate", help="validation campaign: predicted margins vs simulated events, report",
                       description="Static boundary and trajectory campaigns over several robots; parallel "
                                   "(a Dask LocalCluster, or --scheduler), restartable (Ctrl-C stops with status "
                                   "130 and keeps the finished cases), shardable (--shard, then --merge); report "
                                   "under OUT.")
    p.add_argument("--out", default=str(RENDERS / "validation"), help="output folder")
    p.add_argument("--quick", action="store_true", help="a representative subset (about a minute)")
    p.add_argument("--workers", type=_count, help="processes, a whole number >= 1 (default: all cores): 1 runs "
                                                  "the cases in this process, more on a Dask LocalCluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the cases on the Dask cluster at ADDRESS (e.g. "
                                                          "tcp://host:8786, from `dask scheduler`); OUT must be on a "
                                                          "filesystem every worker sees, at the same path")
    p.add_argument("--shard", metavar="I/N", help="run only shard I of N (the cases whose index is I modulo N) "
                                                  "and write them to OUT/cases, no report; then --merge")
    p.add_argument("--merge", action="store_true", help="after every shard has run: build summary.json and "
                                                        "report.md from OUT/cases alone, running nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (for scripts) instead of the "
                                                       "table and summary line; it is in OUT/summary.json either way")
    p.set_defaults(fn=cmd_validate)

    p = sub.add_parser("models", help="write the MJCF models of the shipped robots or of your robot files",
                       description="Write OUT/<robot>/ (robot XML, scene XML, README) for each ROBOT given (a "
                                   "shipped name or a .toml path), or for every committed model robot.")
    p.add_argument("robots", nargs="*", metavar="ROBOT", help="robot names or .toml files (default: the committed "
                                                              "model robots, as `make models` writes them)")
    p.add_argument("--out", default=str(RENDERS / "models"),
                   help="output folder (default renders/models; `make models` passes --out models)")
    p.set_defaults(fn=cmd_models)
    from mcdpr_sim.validation.commands import add_study_parser, add_sweep_parser

    add_study_parser(sub)
    add_sweep_parser(sub)
    for p in sub.choices.values():
        _add_verbosity(p)
    return ap


def _add_video_options(p) -> None:
    p.add_argument("--gl", choices=["egl", "osmesa", "auto"],
                   help="off-screen GL backend (default $MUJOCO_GL, then auto)")
    p.add_argument("--fps", type=_fps, default=30.0, help="video frames per s (default 30)")
    p.add_argument("--size", default="640x480", help="video size WIDTHxHEIGHT in px, even (default 640x480)")
    p.add_argument("--camera", default="fit", help="fit (default: framed to the run), overview (the whole rho "
                                                   "range) or platform_track (follows the platform)")


def _one_line(exc: BaseException) -> str:
    return "; ".join(ln.strip() for ln in str(exc).splitlines() if ln.strip()) or type(exc).__name__


def _is_gl_error(exc: RuntimeError) -> bool:
    """An error of the off-screen GL setup (the message names the fix), not a bug."""
    return (type(exc).__name__ in ("RenderBackendError", "GLBackendMissing")
            or str(exc).startswith("invalid value for environment variable MUJOCO_GL"))   # mujoco's import


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the exit flush does not fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):    # not a real file (tests capture it)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


@contextlib.contextmanager
def _stderr_log(verbosity: int):
    """Messages of the ``mcdpr`` loggers at LEVELS[verbosity] and above, one line each on stderr
    (``mcdpr: <message>``), for one command; the logger is as it was afterwards."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("mcdpr: %(message)s"))
    level, propagate = LOG.level, LOG.propagate
    LOG.addHandler(handler)
    LOG.setLevel(LEVELS[verbosity])
    LOG.propagate = False                   # a root handler (an application's, pytest's) would print them twice
    try:
        yield
    finally:
        LOG.removeHandler(handler)
        LOG.setLevel(level)
        LOG.propagate = propagate


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (module doc)."""
    try:
        try:
            args = build_parser().parse_args(argv)
            verbosity = getattr(args, "verbosity", 0)
            args.quiet = verbosity < 0          # no progress bars
            with _stderr_log(verbosity):
                check_requested_backend()       # before anything imports mujoco
                rc = args.fn(args)
            sys.stdout.flush()                  # a closed pipe shows here, not at the exit flush
            return rc
        except InputError as exc:             # robot/task/plan/log files, options, paths: names the fix
            print(f"mcdpr: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except RuntimeError as exc:           # no off-screen GL backend: the message names the package
            if not _is_gl_error(exc):
                raise
            print(f"mcdpr: error: {_one_line(exc)}", file=sys.stderr)
            return 2
    except (_StdoutClosed, BrokenPipeError):  # the reader of stdout went away (| head): quiet exit
        _quiet_stdout()
        return EXIT_BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
