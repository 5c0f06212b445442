"""Videos of simulated runs: a ``sim.SimResult`` (or a log file) replayed by ``render``.

The model is rebuilt from the robot and the run's first configuration, exactly as
the simulator built it, and the logged MuJoCo qpos is replayed; cables are coloured
by the logged tensions, the feet carry arrows of their logged normal forces, the overlay
shows mu / nu at the measured state and the events the run detected; an object the plan picks
up (the platform mass the simulator logged above the nominal one) is drawn waiting at the
pick-up point, then carried under the platform. The planned path is
the plan's platform path: given, else the log's reference pose (``pose_ref``) of a plan run
(``planned_path_of``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mcdpr_sim import mjcf
from mcdpr_sim.render.offscreen import (FIT_CAMERA, OverlayEvent, RenderLog, RenderResult, render_still,
                                        render_video)
from mcdpr_sim.robot import Robot


def payload_of(robot: Robot, log: dict) -> np.ndarray | None:
    """The carried object's mass (T,) kg per step: the platform mass the simulator set
    (``platform_mass``, a plan's picked object) above the robot's nominal platform; None when
    the log has no such column or nothing is ever carried."""
    m = log.get("platform_mass")
    if m is None or np.ndim(m) != 1 or len(m) != len(log["time"]):
        return None
    extra = np.asarray(m, float) - robot.platform.mass
    return extra if np.any(extra > 1e-9 * robot.platform.mass) else None


def render_log(result_log: dict, events, planned_path: np.ndarray | None = None, stride: int = 1,
               payload: np.ndarray | None = None) -> RenderLog:
    """RenderLog from a simulation log (per-step arrays) and its events, every ``stride`` steps;
    payload (T,) kg per step (``payload_of``) or None.

    mu / nu are computed every few steps by the simulator; between them the last value holds.
    """
    L = result_log
    sel = np.arange(0, len(L["time"]), max(int(stride), 1))
    t = L["time"][sel]
    ms = L["margin_step"]
    k = np.clip(np.searchsorted(ms, sel, side="right") - 1, 0, max(len(ms) - 1, 0))
    mu = L["mu"][k] if len(ms) else np.full(len(sel), np.nan)
    nu = L["nu"][k] if len(ms) else np.full(len(sel), np.nan)
    ev = [OverlayEvent(float(e.onset if e.onset is not None else e.time), e.cause.value,
                       f"{e.subject} {e.detail}".strip()) for e in events]
    ff = L.get("foot_force")
    ff = None if ff is None or np.ndim(ff) != 2 or len(ff) != len(L["time"]) else np.asarray(ff)[sel]
    return RenderLog(time=t, qpos=L["qpos"][sel], tensions=L["tau"][sel], mu=mu, nu=nu, events=ev,
                     planned_path=np.zeros((0, 2)) if planned_path is None else planned_path, foot_force=ff,
                     payload=None if payload is None else np.asarray(payload, float)[sel])


#: A reference path shorter than this (m, end to end over the run) is a hold, not a path.
MIN_PATH_EXTENT = 1e-3


def planned_path_of(log: dict) -> np.ndarray | None:
    """The planned platform path (K, 2) m of a run: the log's reference pose ``pose_ref`` (the plan
    the controller followed, interpolated at 1 kHz), None when the reference does not move
    (a static scenario) or the log has none."""
    ref = log.get("pose_ref")
    if ref is None or np.ndim(ref) != 2 or np.shape(ref)[1] < 2 or len(ref) < 2:
        return None
    xy = np.asarray(ref, float)[:, :2]
    if not np.all(np.isfinite(xy)) or np.ptp(xy, axis=0).max() < MIN_PATH_EXTENT:
        return None
    return xy


def _model_for(robot: Robot, log: dict):
    """The run's model: a log with drum columns (``free_length``) was run with winch-driven cables,
    whose drum joints are part of its qpos."""
    if "free_length" not in log:
        return mjcf.build_model(robot, log["rho"][0], log["pose"][0])
    from mcdpr_sim.mjcf.winch import add_winches

    spec = mjcf.build_spec(robot, log["rho"][0], log["pose"][0])
    # tension0 only sets the keyframe and the drums' zero; the replay sets every qpos itself.
    add_winches(spec, robot, tension0=np.maximum(np.asarray(log["tau_cmd"][0], float), 0.0)
                if "tau_cmd" in log and len(log["tau_cmd"]) else None)
    return spec.compile()


def check_replayable(robot: Robot, log: dict, where="log"):
    """The model of a run after checking that its log can be replayed; raises ``logs.LogFileError``.

    A log read by ``logs.read_log`` has consistent shapes; a replay also needs at least one
    step, strictly increasing finite times, finite qpos with the model's nq columns, the
    robot's cable count of tensions and a first configuration the model can be built at.
    """
    from mcdpr_sim.sim.logs import FIX, LogFileError

    t, qpos, tau = np.asarray(log["time"]), np.asarray(log["qpos"]), np.asarray(log["tau"])
    if t.ndim != 1 or len(t) < 1:
        raise LogFileError(f"{where}: the log has no steps (the run stopped before its first step); "
                           f"nothing to render; {FIX}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise LogFileError(f"{where}: the log's times are not finite and strictly increasing; {FIX}")
    if qpos.ndim != 2 or not np.all(np.isfinite(qpos)):
        raise LogFileError(f"{where}: the log's qpos holds NaN or inf; it cannot be replayed; {FIX}")
    if tau.ndim != 2 or tau.shape[1] != robot.n_cables:
        raise LogFileError(f"{where}: the log has {tau.shape[1:]} tension columns, robot {robot.name!r} "
                           f"has {robot.n_cables} cables; pass --robot with the robot of the run")
    try:
        model = _model_for(robot, log)
    except mjcf.ModelBuildError as exc:
        raise LogFileError(f"{where}: its first configuration cannot be built ({exc}); {FIX}") from None
    if qpos.shape[1] != model.nq:
        raise LogFileError(f"{where}: the log's qpos has {qpos.shape[1]} columns, the model of robot "
                           f"{robot.name!r} has nq = {model.nq}; pass --robot with the robot of the run")
    return model


def render_run(robot: Robot, log: dict, events, out_path: str | Path, *, planned_path="log",
               still: str | Path | None = None, still_time: float | None = None, camera: str = FIT_CAMERA,
               backend: str | None = None, progress: bool = False, model=None, fps: float = 30,
               width: int = 640, height: int = 480, labels: bool = True) -> RenderResult:
    """MP4 of a run under ``out_path`` (and optionally a PNG still at ``still_time``).

    planned_path : (K, 2) m platform path to draw; ``"log"`` (default) the log's reference path
        (``planned_path_of``); None draws none.
    model : the run's model (from ``check_replayable``); default: rebuilt from the log's first configuration.
    camera, fps, width, height, labels : as ``offscreen.render_video``.
    """
    model = _model_for(robot, log) if model is None else model
    if isinstance(planned_path, str) and planned_path == "log":
        planned_path = planned_path_of(log)
    rl = render_log(log, events, planned_path, payload=payload_of(robot, log))
    res = render_video(robot, model, rl, out_path, camera=camera, backend=backend, progress=progress, fps=fps,
                       width=width, height=height, labels=labels)
    if still is not None:
        render_still(robot, model, rl, still, time=still_time, camera=camera, backend=backend, width=width,
                     height=height, labels=labels)
    return res
