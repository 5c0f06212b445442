"""``mcdpr view PLAN.json|LOG.npz``: look at a run in MuJoCo's interactive viewer.

``--live`` (plans): the controller runs in the viewer, step by step (``live``): the window shows
the simulator's own state as it is computed, paced to ``speed`` x real time; when the run ends the
recorded run is played on (``play``). Without it, a plan is first run in closed loop (``sim.runner.run_plan``, the same controller and physics as
``mcdpr simulate``, at about 20x real time: a few seconds), then played; a log is played as
recorded. Playback follows the wall clock (``speed`` x real time) and loops until the window is
closed; the cables take the tension colours of the videos (``render.offscreen.tension_rgba``)
and the viewer's own tools (camera, contact forces, perturbation off) stay available. The model
is the run's, built in memory as the simulator built it.

The viewer needs a display: on Linux ``$DISPLAY`` or ``$WAYLAND_DISPLAY``, and ``MUJOCO_GL``
unset or ``glfw`` (``egl`` / ``osmesa`` are off-screen only). Without one, ``check_display``
raises ``ViewUnavailable`` (an ``InputError``: the command line prints one line and exits with
status 2) naming what is missing and the off-screen alternative, ``mcdpr render``.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.errors import InputError

#: Values of MUJOCO_GL under which mujoco.viewer can open a window.
WINDOW_GL = ("", "glfw", "on", "enable", "enabled", "true", "1")
#: Longest wall-clock gap (s) one viewer frame may skip (a slow window does not jump ahead).
MAX_FRAME_GAP_S = 0.1


class ViewUnavailable(InputError):
    """No window can be opened here; the message says why and what to use instead."""


OFFSCREEN_HINT = ("render a video instead: `mcdpr render LOG.npz` (or `mcdpr simulate PLAN.json "
                  "--video run.mp4`)")


def display_problem(environ=os.environ, platform: str = sys.platform) -> str | None:
    """Why no viewer window can open here (one phrase), or None when one may."""
    gl = environ.get("MUJOCO_GL", "").lower().strip()
    if gl not in WINDOW_GL:
        return f"MUJOCO_GL={gl} selects an off-screen backend; unset it (or set MUJOCO_GL=glfw) to open a window"
    if platform.startswith("linux") and not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        return "no display here ($DISPLAY and $WAYLAND_DISPLAY are unset: a headless machine or an ssh session " \
               "without X forwarding)"
    return None


def check_display(environ=os.environ) -> None:
    """Raise ViewUnavailable when no viewer window can open (``display_problem``)."""
    why = display_problem(environ)
    if why:
        raise ViewUnavailable(f"mcdpr view needs a display: {why}; {OFFSCREEN_HINT}")


def _frame_index(times: np.ndarray, t: float) -> int:
    return int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))


def play(robot: Robot, model, log: dict, *, speed: float = 1.0, title: str = "") -> int:
    """Play ``log`` (qpos, tau, time) on ``model`` in the passive viewer until it is closed; returns 0.

    Raises ViewUnavailable when the window cannot be opened after all (GLFW fails to start).
    """
    import mujoco

    from mcdpr_sim.mjcf import model_index
    from mcdpr_sim.render.offscreen import tension_rgba, tension_scale

    try:
        import mujoco.viewer
    except Exception as exc:              # GLFW missing or unusable: a one-line reason
        raise ViewUnavailable(f"mcdpr view: MuJoCo's viewer cannot start ({type(exc).__name__}: {exc}); "
                              f"{OFFSCREEN_HINT}") from None
    idx = model_index(model, robot)
    a = robot.arrays
    times = np.asarray(log["time"], float)
    qpos, tau = np.asarray(log["qpos"], float), np.asarray(log["tau"], float)
    scale = tension_scale(a.tau_min, a.tau_max, tau)
    data = mujoco.MjData(model)
    try:
        handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False)
    except Exception as exc:
        raise ViewUnavailable(f"mcdpr view: no viewer window could be opened ({type(exc).__name__}: {exc}); "
                              f"{OFFSCREEN_HINT}") from None
    if title:
        print(f"mcdpr view: {title}; close the window to quit", file=sys.stderr)
    with handle as viewer:
        t_run, wall = float(times[0]), time.perf_counter()
        while viewer.is_running():
            now = time.perf_counter()
            t_run += speed * min(now - wall, MAX_FRAME_GAP_S)
            wall = now
            if t_run > times[-1]:
                t_run = float(times[0])          # loop
            i = _frame_index(times, t_run)
            with viewer.lock():
                data.qpos[:] = qpos[i]
                mujoco.mj_forward(model, data)
                model.tendon_rgba[idx.tendon] = tension_rgba(tau[i], a.tau_min, a.tau_max, scale=scale)
            viewer.sync()
            time.sleep(1.0 / 60.0)
    return 0


class _Closed(Exception):
    """The viewer window was closed during a live run."""


class LivePacer:
    """The ``SimOptions.on_step`` of a live run: every FRAME_S of simulated time, the viewer is
    synced with the simulator's state (cables coloured by their tensions) and the run waits for
    the wall clock (``speed`` x real time); a closed window ends the run (``_Closed``)."""

    FRAME_S = 1.0 / 60.0

    def __init__(self, viewer, robot: Robot, model, speed: float = 1.0, clock=time.perf_counter, sleep=time.sleep):
        from mcdpr_sim.mjcf import model_index
        from mcdpr_sim.render.offscreen import tension_scale

        self.viewer, self.robot, self.speed, self.clock, self.sleep = viewer, robot, float(speed), clock, sleep
        self.idx = model_index(model, robot)
        a = robot.arrays
        self.scale = tension_scale(a.tau_min, a.tau_max, None)
        self.t_frame, self.wall0, self.t0, self.frames = None, None, None, 0

    def __call__(self, model, data, t: float) -> None:
        if self.t_frame is not None and t - self.t_frame < self.FRAME_S:
            return
        from mcdpr_sim.mjcf import frames
        from mcdpr_sim.render.offscreen import tension_rgba

        if not self.viewer.is_running():
            raise _Closed()
        if self.t0 is None:
            self.t0, self.wall0 = t, self.clock()
        a = self.robot.arrays
        tau = frames.tension_from_actuator_force(data.actuator_force[self.idx.tension_actuator])
        with self.viewer.lock():
            model.tendon_rgba[self.idx.tendon] = tension_rgba(tau, a.tau_min, a.tau_max, scale=self.scale)
        self.viewer.sync()
        self.frames += 1
        self.t_frame = t
        ahead = (t - self.t0) / self.speed - (self.clock() - self.wall0)
        if ahead > 0:
            self.sleep(min(ahead, MAX_FRAME_GAP_S))


def live(robot: Robot, plan_path, options, *, speed: float = 1.0, title: str = "") -> int:
    """Run ``plan_path`` in closed loop inside the viewer (module doc); then play the recorded run
    until the window is closed. Returns 0. Raises ViewUnavailable when no window can be opened."""
    import dataclasses

    import mujoco

    from mcdpr_sim.sim.runner import run_plan

    try:
        import mujoco.viewer
    except Exception as exc:              # GLFW missing or unusable: a one-line reason
        raise ViewUnavailable(f"mcdpr view: MuJoCo's viewer cannot start ({type(exc).__name__}: {exc}); "
                              f"{OFFSCREEN_HINT}") from None
    state = {}

    def on_step(model, data, t):
        if "pacer" not in state:                      # the run's own model and data, on its first step
            try:
                state["handle"] = mujoco.viewer.launch_passive(model, data, show_left_ui=False)
            except Exception as exc:
                raise ViewUnavailable(f"mcdpr view: no viewer window could be opened ({type(exc).__name__}: "
                                      f"{exc}); {OFFSCREEN_HINT}") from None
            state["pacer"] = LivePacer(state["handle"], robot, model, speed)
        state["pacer"](model, data, t)

    if title:
        print(f"mcdpr view: {title} (live); close the window to quit", file=sys.stderr)
    try:
        res = run_plan(robot, plan_path, out=None, options=dataclasses.replace(options, on_step=on_step))
    except _Closed:
        return 0
    finally:
        if "handle" in state:
            state["handle"].close()
    from mcdpr_sim.render.replay import check_replayable
    return play(robot, check_replayable(robot, res.log, str(plan_path)), res.log, speed=speed, title="")
