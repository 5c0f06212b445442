"""Closed-loop MuJoCo simulation of a plan or of a static wrench scenario, with a compact log.

Two entry points, one loop (``control`` for the controller, ``events`` for the events):

* ``run_plan(robot, plan_path)``: loads the planner's plan file (``planners.export``),
  rejects it with ``PlanError`` (a ``PlanFileError``) if it is corrupt, for another
  robot (fingerprint of the parsed parameters), outside the base bounds or speed
  bounds, or if a passive base moves in it; builds the MuJoCo model at the plan's
  first configuration (``mjcf.build_model``) and tracks the plan (platform pose,
  active base rho_2(t)); the platform mass follows the plan's per-point mass (the
  object picked at the junction is added to the platform body: ``body_mass`` and
  ``body_inertia`` scaled by the same ratio), as the controller's model does.
* ``run_scenario(robot, rho, pose, wrench, mode)``: static hold / wrench ramp. Every
  base is braked at rho, the platform is held at pose by the same PD, and the
  required wrench follows the program ``wrench(t)`` (N, N, N m), e.g. ``WrenchRamp``:
  an external load ``f_ext = -w(t) - m g`` is applied to the platform
  (``xfrc_applied``), so the cables must exert exactly w(t) to hold it. Used by the
  validation campaigns: tipping and slack onsets under a slowly growing wrench.
* ``run_twist_ramp(robot, rho, pose, direction, rate, base=...)``: a twist ramp. The platform
  is asked to move from pose along a fixed twist direction at a speed growing linearly
  (``TwistRamp``: s(t), the pose its integral, the orientation held for a translation), its
  required wrench the rigid body's (``required_wrench``); the active base is either held (every
  base braked) or free within its speed bound, its speed then chosen each instant by
  ``control.base_speed.base_speeds`` (the speed that keeps its cables furthest from their
  speed limits; ``TwistRampReference``). With elastic cables the winches saturate in speed
  where the demanded cable speed passes their limit: the simulated counterpart of the twist
  margin nu (ATS, ``analytic.twist_boundary``).

* ``run_base_motion(robot, rho, pose, profile)``: base start/stop (issue 13). The platform is held
  at pose while the active base follows a ``BaseTrapezoid`` (rest-to-rest, |a| = accel): the
  simulated side of the dynamic base statics (``validation.base_dynamics``).

Bases (``SimOptions.physics.base_hold``, ``mjcf.base_holds``; default ``"auto"``: by friction where
the robot file gives a base ``friction``, rigidly otherwise, so robots without friction run exactly
as before and ``"rigid"`` reproduces the old runs of a friction robot's file):

* rigid: passive bases braked by a stiff joint equality, the active base on its position servo
  (``control.drive_command``); a base can tip but not slide.
* friction: a passive base stands on its Coulomb feet, nothing else holds it (its brake is not
  engaged, not even by ``run_scenario``); the active base rolls on wheels driven by a force
  (``control.WheelDrive``: PD on rho_ref(t) with the reference acceleration and its cables' pull
  as feedforward, clamped to drive_force_max) through the wheels' traction limit mu_f N, N its
  measured foot normal forces of the previous step (``_Wheels``). Sliding is then physics: the
  ``sliding`` event (``sim.sliding``) comes from the measured base positions.

Cables (``SimOptions.cable_model``, default the robot file's ``cable_model``):

* ``"ideal"``: each cable is a pull-only tendon motor whose force is the commanded tension
  (``mjcf.build_model``); the log's ``tau`` is the motor's applied force, i.e. the command
  clipped to [0, tau_max].
* ``"elastic"``: winch-driven elastic cables (``mjcf.winch.add_winches``, the robot file's winch
  parameters), the drums started in equilibrium with the controller's first distribution (the
  run starts at rest). Each step the winch controller (``control.winch.WinchController``) turns
  the distribution's tau into drum torques, tracking the cable lengths and rates of the
  reference (``CableKinematics`` at the *measured* base positions, the reference base speeds,
  pose, twist and acceleration: the length loop must not fight the base servo's lag), and
  ``WinchDrive.step`` (the drive's speed limit, the motor's torque limit) replaces ``mj_step``.
  The log's ``tau`` is then the *measured* tension (the cable's spring-damper force, from
  MuJoCo's tendon length and velocity), never the command; the events come from it
  (``events``).

Loop (dt = the model's timestep, 1 ms): read the measured state (qpos, qvel) -> stop
cleanly if it is not finite, diverging or tilted past ``stop_tilt_rad`` -> reference
-> controller (tension distribution at the measured state) -> ctrl (elastic: the winch
controller's drum torques) -> ``mj_step`` (elastic: ``WinchDrive.step``) ->
read what that step applied (tensions, contact forces, lengths, clearances: MuJoCo
leaves them at the pre-integration state, i.e. at the logged time) -> stop on any
MuJoCo warning (auto-reset disabled, so nothing is silently reset). MuJoCo's own report
of a warning (``mju_warning``: by default a line on stdout and a ``MUJOCO_LOG.TXT`` in the
current folder) goes to Python's ``warnings`` as a ``MujocoWarning`` instead
(``install_warning_handler``, run at import unless a handler is already set). Cost per step
(``benchmarks/bench_sim.py``): the distribution is the compiled closed form
(``tension.FastDistributor``); foot normal forces are read from ``efc_force`` (the
values mj_contactForce gives), the state columns of the log are filled from the
per-step qpos / qvel copies after the loop.

Log (per step, N steps; paper frame, SI units; names in the header):

==============  ========  ======================================================
time            (N,)      s
point           (N,)      path point index (last point with time <= t; -1 scenario)
pose, pose_ref  (N, 3)    m, m, rad (measured, reference)
twist, twist_ref (N, 3)   m/s, m/s, rad/s
rho, rho_ref    (N, p)    m; rho_dot (N, p) m/s; tilt (N, p) rad (CCW)
qpos            (N, nq)   MuJoCo qpos at t (replays: ``replay``, ``render``)
tau             (N, q)    N, applied by the motors (ideal) / measured (elastic); length (N, q) m
foot_force      (N, F)    N normal; foot_clearance (N, F) m (mj_geomDistance)
w_ff, w_cmd     (N, 3)    N, N, N m: required (feedforward) and commanded wrench
w_dist          (N, 3)    W tau of the distribution (analytic, measured configuration)
residual        (N,)      |W tau - w_cmd|; status (N,) tension.Status; active (N, m) rows
m_tip_left/right (N, p)   N m, analytic tipping moments (Eq. 7) at the measured state
                          with the applied tensions (stands while left <= 0 <= right)
margin_step     (M,)      steps where the margins were computed (every margin_stride)
mu, mu_cables   (M,)      capacity margin of w_ff at the measured state with / without
                          base tipping (aws.capacity_margin); nu (M,) twist margin of
                          the measured twist (ats.twist_margin)
elastic cables only:
tau_cmd         (N, q)    N, the distribution's tensions (the winch controller's input)
winch_speed     (N, q)    rad/s, drum speeds at t (positive reeling in)
winch_speed_ref (N, q)    rad/s, the drum speeds the reference asks for
winch_torque    (N, q)    N m, motor torques applied in the step (after the torque limit)
free_length     (N, q)    m, unstretched exit-attachment cable lengths at t
speed_limited   (N, q)    bool, the drive cut the torque to hold the speed limit
friction-held bases only (``names["base_hold"]``):
drive_force     (N, p)    N, drive force applied along +x (after the traction limit; 0: no drive)
traction_limit  (N, p)    N, the wheels' traction mu_f N at that step (0: no wheel drive)
traction_limited (N, p)   bool, the drive asked for more than the traction (wheels spinning)
rho_dot_ref     (N, p)    m/s, the reference base speeds
foot_tangential (N, F)    N, the floor's force on each foot along +x (friction)
==============  ========  ======================================================

The file is an ``.npz`` (zip, deflate) with a ``header`` entry (UTF-8 JSON: schema,
units, names, input hashes, options, events, stop) written atomically (temp file,
then rename) with fixed zip timestamps: the same inputs give byte-identical files.
"""

from __future__ import annotations

import hashlib
import json
import math
import time as _time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from mcdpr_sim import mjcf
from mcdpr_sim.analytic.ats import twist_margin
from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.analytic.statics import tipping_moments
from mcdpr_sim.control import _loop_kernels as lk
from mcdpr_sim.control.base_speed import base_speeds
from mcdpr_sim.control.controller import (
    BaseReference,
    Controller,
    ControllerConfig,
    PoseReference,
    WheelDrive,
    drive_command,
    required_wrench,
)
from mcdpr_sim.control.tension import Mode, row_names
from mcdpr_sim.control.winch import CableKinematics, WinchController
from mcdpr_sim.mjcf import frames
from mcdpr_sim.mjcf import winch as mjwinch
from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.winch import CABLE_MODELS, params_summary
from mcdpr_sim.sim.events import DEFAULT_THRESHOLDS, Event, Thresholds, detect_events, instability_event

# The plan file format belongs to the planner (planners/export.py): read it with its own loader.
from mcdpr_sim.sim.logs import LOG_SCHEMA, LOG_VERSION, write_log
from planners.export import PlanFileError, check_robot, load_plan, robot_fingerprint

#: Base-bound slack (m) and speed-bound slack (m/s) when checking a plan (planner rounding).
BOUND_TOL = 1e-9
SPEED_TOL = 1e-6

UNITS = {
    "time": "s", "pose": "m, m, rad", "twist": "m/s, m/s, rad/s", "rho": "m", "rho_dot": "m/s", "tilt": "rad",
    "tau": "N", "length": "m", "foot_force": "N", "foot_clearance": "m", "wrench": "N, N, N m",
    "m_tip": "N m", "mu": "N (mixed N, N m)", "nu": "m/s (mixed m/s, rad/s)",
}
#: Units of the elastic model's extra columns (added to the header's units in such runs).
WINCH_UNITS = {"tau_cmd": "N", "winch_speed": "rad/s", "winch_speed_ref": "rad/s", "winch_torque": "N m",
               "free_length": "m", "speed_limited": "bool"}


#: Units of the friction-held bases' extra columns (runs with a base held by friction).
FRICTION_UNITS = {"drive_force": "N", "traction_limit": "N", "rho_dot_ref": "m/s", "foot_tangential": "N",
                  "traction_limited": "bool"}


#: Base modes of a twist ramp (``run_twist_ramp``): the active base free within its speed bound, or held.
BASE_MODES = ("free", "held")


class PlanError(PlanFileError):
    """A plan the simulator refuses: corrupt, for another robot, or outside the base bounds."""


class MujocoWarning(RuntimeWarning):
    """A warning MuJoCo reported (e.g. "Nan, Inf or huge value in QACC"); the run also stops on it."""


def _mujoco_warning(message: str) -> None:
    try:                    # called from C: never let an exception (a -W error filter) escape
        warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)
    except Exception:       # noqa: BLE001, S110 - the run's own instability stop still reports it
        pass


def install_warning_handler() -> bool:
    """Route MuJoCo's warnings (``mju_warning``) to ``warnings.warn(MujocoWarning)``.

    Without a handler MuJoCo prints them on stdout (into the JSON a command prints) and appends
    them to ``MUJOCO_LOG.TXT`` in the current folder. A handler someone else set is kept.
    Returns True when this one is installed.
    """
    get = getattr(mujoco, "get_mju_user_warning", None)
    set_ = getattr(mujoco, "set_mju_user_warning", None)
    if set_ is None or (get is not None and get() not in (None, _mujoco_warning)):
        return False
    set_(_mujoco_warning)
    return True


install_warning_handler()


# --------------------------------------------------------------------------- options and results


@dataclass(frozen=True)
class SimOptions:
    """Run options.

    controller : tension mode, PD gains, tension reference.
    thresholds : event thresholds (``events.Thresholds``).
    settle_s : s simulated after the plan's last point (holding the end pose).
    margin_stride : compute mu / nu every this many steps (after the run, batched).
    base_smooth_s : s, smoothing width of the base reference (``control.BaseReference``).
    stop_tilt_rad : stop the run when a base tilts past this (it has fallen; 0.3 rad).
    max_speed : stop as diverging when any |qvel| exceeds this (m/s or rad/s).
    physics : ``mjcf.PhysicsOptions`` of the model.
    cable_model : ``"ideal"`` or ``"elastic"`` (module doc); None: the robot file's.
    fused : run the fused loop (``_simulate_fused``: references precomputed for all steps, PD +
        distribution + actuator commands in one compiled call); False runs the per-step Python
        path (``_simulate_stepwise``), the reference the fused loop is tested against
        (bit-identical logs, ``tests/sim/test_fused_loop.py``). Not written to the header.
    on_step : None, or ``f(model, data, t)`` called after every step (t the step's time, s): a live
        viewer (``mcdpr view --live``). It runs the per-step path; it must not change the state.
        Not written to the header.
    """

    controller: ControllerConfig = ControllerConfig()
    thresholds: Thresholds = DEFAULT_THRESHOLDS
    settle_s: float = 0.5
    margin_stride: int = 10
    base_smooth_s: float = 0.1
    stop_tilt_rad: float = 0.3
    max_speed: float = 50.0
    physics: mjcf.PhysicsOptions = mjcf.DEFAULT_OPTIONS
    cable_model: str | None = None
    fused: bool = True
    on_step: Callable | None = None


def cable_model_of(robot: Robot, opts: SimOptions) -> str:
    """The run's cable model: ``opts.cable_model``, else the robot file's; ValueError if unknown."""
    model = robot.cable_model if opts.cable_model is None else opts.cable_model
    if model not in CABLE_MODELS:
        raise ValueError(f"cable_model: unknown cable model {model!r}; use one of {', '.join(CABLE_MODELS)}")
    return model


@dataclass(frozen=True)
class Stop:
    """Why the run ended: 'completed', 'fallen' (a base tilted past stop_tilt_rad) or
    'instability'; at time s (the last logged step + dt) and step."""

    reason: str
    time: float
    step: int
    detail: str = ""


@dataclass(frozen=True)
class SimResult:
    """A run: per-step arrays (module doc), header dict, events, stop, log path (None if not written),
    and wall-clock timings (s) of the loop, the controller and the post-processing."""

    log: dict
    header: dict
    events: list[Event]
    stop: Stop
    path: Path | None = None
    timings: dict = field(default_factory=dict)

    def tracking_error(self) -> np.ndarray:
        """Platform position error |p_ref - p| (N,) m."""
        e = self.log["pose_ref"][:, :2] - self.log["pose"][:, :2]
        return np.hypot(e[:, 0], e[:, 1])

    def events_of(self, cause) -> list[Event]:
        return [e for e in self.events if e.cause == cause]


# --------------------------------------------------------------------------- plans


@dataclass(frozen=True)
class Plan:
    """A checked plan: arrays (K points) and provenance.

    time (K,) s, pose/velocity/acceleration (K, 3), mass (K,) kg, rho (K, p) m,
    sha256 of the file, data (the parsed JSON), path.
    """

    time: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    mass: np.ndarray
    rho: np.ndarray
    sha256: str
    data: dict
    path: str


def _arr(pts: dict, key: str, shape: tuple, where: str) -> np.ndarray:
    try:
        a = np.asarray(pts[key], float)
    except (KeyError, TypeError, ValueError):
        raise PlanError(f"{where}: points.{key} is missing or not numeric; re-export the plan") from None
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise PlanError(f"{where}: points.{key} has shape {a.shape} (expected {shape}) or non-finite entries; "
                        "re-export the plan")
    return a


def check_plan(plan: dict, robot: Robot, where: str = "plan") -> dict:
    """Arrays of a parsed plan after checking it against ``robot``; raises PlanError.

    Checks: made for this robot (``planners.export.check_robot``), numeric and finite
    arrays of consistent length, non-decreasing times, every base within
    [rho_min, rho_max], passive bases at their fixed rho, the active base within its
    speed bound between points, positive masses, a platform between the exits at the
    first point (``mjcf.validate_configuration``).
    """
    try:
        check_robot(plan, robot, where=where)
    except PlanFileError as exc:
        raise PlanError(str(exc)) from None
    pts = plan.get("points")
    if not isinstance(pts, dict) or not isinstance(pts.get("time"), list) or not pts["time"]:
        raise PlanError(f"{where}: no points.time; re-export the plan")
    K, p = len(pts["time"]), robot.n_bases
    a = {"time": _arr(pts, "time", (K,), where), "pose": _arr(pts, "pose", (K, 3), where),
         "velocity": _arr(pts, "velocity", (K, 3), where), "acceleration": _arr(pts, "acceleration", (K, 3), where),
         "mass": _arr(pts, "mass", (K,), where), "rho": _arr(pts, "rho", (K, p), where)}
    if np.any(np.diff(a["time"]) < 0) or a["time"][0] < 0:
        raise PlanError(f"{where}: points.time must start at >= 0 s and never decrease; re-export the plan")
    if np.any(a["mass"] <= 0):
        raise PlanError(f"{where}: points.mass must be > 0 kg")
    dt = np.diff(a["time"])
    for j, b in enumerate(robot.bases):
        r = a["rho"][:, j]
        if not b.is_active and np.any(np.abs(r - b.rho) > BOUND_TOL):
            k = int(np.flatnonzero(np.abs(r - b.rho) > BOUND_TOL)[0])
            raise PlanError(f"{where}: passive base {b.name!r} moves in the plan (rho = {r[k]:.6g} m at k={k}, "
                            f"fixed at {b.rho} m); a passive base holds")
        bad = np.flatnonzero((r < b.rho_min - BOUND_TOL) | (r > b.rho_max + BOUND_TOL))
        if bad.size:
            k = int(bad[0])
            raise PlanError(f"{where}: base {b.name!r} at rho = {r[k]:.6g} m at point k={k} is outside its bounds "
                            f"[{b.rho_min}, {b.rho_max}] m ({bad.size} points); plan again within the bounds")
        dr = np.abs(np.diff(r))
        fast = np.flatnonzero(dr > b.rho_dot_max * dt + SPEED_TOL * np.maximum(dt, 1e-3))
        if fast.size:
            k = int(fast[0])
            v = dr[k] / dt[k] if dt[k] > 0 else math.inf
            raise PlanError(f"{where}: base {b.name!r} moves {dr[k]:.6g} m in {dt[k]:.6g} s between points "
                            f"{k} and {k + 1} ({v:.4g} m/s > rho_dot_max = {b.rho_dot_max} m/s)")
    try:
        mjcf.validate_configuration(robot, a["rho"][0], a["pose"][0])
    except mjcf.ModelBuildError as exc:
        raise PlanError(f"{where}: first point cannot be simulated: {exc}") from None
    return a


def load_checked_plan(path, robot: Robot) -> Plan:
    """Read a plan file (``planners.export.load_plan``) and ``check_plan`` it; raises PlanError."""
    path = Path(path)
    try:
        data = load_plan(path)
    except PlanFileError as exc:
        raise PlanError(str(exc)) from None
    except (UnicodeDecodeError, OSError) as exc:
        raise PlanError(f"{path}: cannot be read as a plan file ({exc})") from None
    a = check_plan(data, robot, where=str(path))
    return Plan(**a, sha256=hashlib.sha256(path.read_bytes()).hexdigest(), data=data, path=str(path))


# --------------------------------------------------------------------------- wrench programs


@dataclass(frozen=True)
class WrenchRamp:
    """w(t) = w0 + rate * clip(t - t_start, 0, t_stop - t_start) * direction (N, N, N m).

    w0 (3,), direction (3,) (used as given: scale it for mixed units), rate per s,
    t_start s (hold w0 before), t_stop s (hold after; inf = keep ramping).
    """

    w0: tuple[float, float, float]
    direction: tuple[float, float, float]
    rate: float
    t_start: float = 0.0
    t_stop: float = math.inf

    def __call__(self, t: float) -> np.ndarray:
        s = min(max(t - self.t_start, 0.0), self.t_stop - self.t_start)
        return np.asarray(self.w0, float) + self.rate * s * np.asarray(self.direction, float)

    def at_times(self, t: np.ndarray) -> np.ndarray:
        """w at every time of t (N,) s: (N, 3), the same values as ``__call__`` per time."""
        s = np.minimum(np.maximum(np.asarray(t, float) - self.t_start, 0.0), self.t_stop - self.t_start)
        return np.asarray(self.w0, float) + (self.rate * s)[:, None] * np.asarray(self.direction, float)

    def time_of(self, w_along: float) -> float:
        """Time (s) at which the ramp has advanced ``w_along`` (units of rate * s) along direction."""
        return self.t_start + w_along / self.rate


@dataclass(frozen=True)
class TwistRamp:
    """Speed program s(t) along a fixed twist direction: rest until t_start, then a jerk-limited
    start (the acceleration ds/dt grows linearly from 0 to ``rate`` over ``t_blend``), then
    ds/dt = rate: s(t) = rate (t - t_start - t_blend / 2) after the blend.

    direction (3,) (m/s, m/s, rad/s per unit of s: a unit translation makes s a speed in m/s),
    rate (units of s per s: m/s^2 for a unit translation), t_start s, t_blend s (>= 0; 0 is a
    step in acceleration). ``speed``, ``distance`` (its integral) and ``acceleration`` give s,
    its integral and ds/dt at t; the twist is s d, the pose pose0 + distance d.
    """

    direction: tuple[float, float, float]
    rate: float
    t_start: float = 0.1
    t_blend: float = 0.05

    def speed(self, t: float) -> float:
        tau, tb, a = t - self.t_start, self.t_blend, self.rate
        if tau <= 0.0:
            return 0.0
        if tau < tb:
            return a * tau * tau / (2.0 * tb)
        return a * (tau - 0.5 * tb)

    def distance(self, t: float) -> float:
        tau, tb, a = t - self.t_start, self.t_blend, self.rate
        if tau <= 0.0:
            return 0.0
        if tau < tb:
            return a * tau ** 3 / (6.0 * tb)
        return a * (tb * tb / 6.0 + 0.5 * ((tau - 0.5 * tb) ** 2 - 0.25 * tb * tb))

    def acceleration(self, t: float) -> float:
        tau, tb = t - self.t_start, self.t_blend
        if tau <= 0.0:
            return 0.0
        return self.rate * (tau / tb if tau < tb else 1.0)

    def time_of(self, s: float) -> float:
        """Time (s) at which the speed reaches s (> 0)."""
        tb, a = self.t_blend, self.rate
        if s >= 0.5 * a * tb:
            return self.t_start + s / a + 0.5 * tb
        return self.t_start + math.sqrt(2.0 * tb * s / a)


@dataclass(frozen=True)
class BaseTrapezoid:
    """Rest-to-rest trapezoidal speed profile of a base: at rest until t_start, then the speed
    grows at ``accel`` (m/s^2) to ``speed`` (m/s), holds it, and falls at ``accel`` to rest after
    ``distance`` (m, signed: the direction of travel); triangular when the distance is too short
    to reach the speed. ``state(t)`` gives (displacement m, speed m/s, acceleration m/s^2)."""

    distance: float
    speed: float
    accel: float
    t_start: float = 0.2

    def __post_init__(self):
        if not (math.isfinite(self.distance) and self.speed > 0 and self.accel > 0
                and math.isfinite(self.speed) and math.isfinite(self.accel) and self.t_start >= 0):
            raise ValueError(f"BaseTrapezoid: need a finite distance, speed > 0 m/s, accel > 0 m/s^2 and t_start "
                             f">= 0 s; got {self}")

    @property
    def phases(self) -> tuple[float, float]:
        """(acceleration time, cruise time) in s."""
        D = abs(self.distance)
        ta = min(self.speed / self.accel, math.sqrt(D / self.accel))
        return ta, max(D - self.accel * ta * ta, 0.0) / (self.accel * ta) if ta > 0 else 0.0

    @property
    def t_end(self) -> float:
        ta, tc = self.phases
        return self.t_start + 2 * ta + tc

    def state(self, t: float) -> tuple[float, float, float]:
        sgn = math.copysign(1.0, self.distance)
        a, (ta, tc) = self.accel, self.phases
        v = a * ta
        u = t - self.t_start
        if u <= 0:
            return 0.0, 0.0, 0.0
        if u < ta:
            return sgn * 0.5 * a * u * u, sgn * a * u, sgn * a
        x1 = 0.5 * a * ta * ta
        if u < ta + tc:
            return sgn * (x1 + v * (u - ta)), sgn * v, 0.0
        w = u - ta - tc
        if w < ta:
            return sgn * (x1 + v * tc + v * w - 0.5 * a * w * w), sgn * (v - a * w), -sgn * a
        return self.distance, 0.0, 0.0


# --------------------------------------------------------------------------- sources (references per step)


class PlanReference:
    """References of a plan at time t (s): pose, twist, required wrench, mass, inertia,
    point index, base positions and speeds (``at``), as the controller follows them;
    ``acc`` (3,) m/s^2, m/s^2, rad/s^2 is the reference acceleration of the last ``at``."""

    point_valid = True

    def __init__(self, robot: Robot, plan: Plan, smooth_s: float):
        self.pose_ref = PoseReference(plan.time, plan.pose, plan.velocity, plan.acceleration, plan.mass)
        self.base_ref = BaseReference(plan.time, plan.rho, smooth_s)
        self.g = float(robot.gravity)
        self.m0, self.I0 = robot.platform.mass, robot.platform.inertia
        self.acc = np.zeros(3)

    def at(self, t):
        p, v, a, k, m = self.pose_ref.at(t)
        self.acc = a
        inertia = self.I0 * m / self.m0
        w = required_wrench(m, inertia, a, self.g)
        rho, rho_dot = self.base_ref.at(t)
        return p, v, w, m, inertia, k, rho, rho_dot, None

    def base_acceleration(self, t) -> np.ndarray:
        """Reference base accelerations (p,) m/s^2 at t (a wheel drive's feedforward)."""
        return self.base_ref.acceleration(t)

    def precompute(self, times: np.ndarray) -> dict:
        """``at`` (and ``acc``, ``base_acceleration``) at every time of times (N,) s, vectorised:
        a ``_reference_table`` dict (the fused loop's references, the same values as ``at``)."""
        p, v, a, k, m = self.pose_ref.at_times(times)
        inertia = self.I0 * m / self.m0
        w = np.stack([m * a[:, 0], m * (a[:, 1] + self.g), inertia * a[:, 2]], -1)   # required_wrench
        rho, rho_dot = self.base_ref.at_times(times)
        return {"pose": p, "twist": v, "w_ff": w, "mass": m, "inertia": inertia, "point": k, "rho": rho,
                "rho_dot": rho_dot, "f_ext": None, "acc": a, "base_acc": self.base_ref.acceleration_times(times)}


class _ScenarioSource:
    point_valid = False

    def __init__(self, robot: Robot, rho, pose, wrench: Callable[[float], np.ndarray]):
        self.pose = np.asarray(pose, float)
        self.rho = np.asarray(rho, float)
        self.wrench = wrench
        self.m, self.I = robot.platform.mass, robot.platform.inertia
        self.weight = np.array([0.0, self.m * robot.gravity, 0.0])
        self.zero = np.zeros(3)
        self.acc = self.zero                  # held still: no reference acceleration
        self.zp = np.zeros(len(self.rho))

    def at(self, t):
        w = np.asarray(self.wrench(t), float)
        # External load that the cables must balance: w + m g + f_ext = 0.
        f_ext = self.weight - w
        return self.pose, self.zero, w, self.m, self.I, -1, self.rho, self.zp, f_ext

    def base_acceleration(self, t) -> np.ndarray:
        return self.zp

    def precompute(self, times: np.ndarray) -> dict:
        """``at`` at every time of times (N,) s (``_reference_table``): the wrench program by its
        ``at_times`` when it has one (``WrenchRamp``), else called per time, before the loop."""
        N = len(times)
        prog = getattr(self.wrench, "at_times", None)
        if prog is not None:
            w = np.asarray(prog(times), float)
        else:
            w = np.array([np.asarray(self.wrench(t), float) for t in np.asarray(times).tolist()]).reshape(N, 3)
        return {"pose": np.broadcast_to(self.pose, (N, 3)), "twist": np.zeros((N, 3)), "w_ff": w,
                "mass": np.full(N, float(self.m)), "inertia": np.full(N, float(self.I)),
                "point": np.full(N, -1, np.int64), "rho": np.broadcast_to(self.rho, (N, len(self.rho))),
                "rho_dot": np.zeros((N, len(self.rho))), "f_ext": self.weight - w, "acc": np.zeros((N, 3)),
                "base_acc": np.zeros((N, len(self.rho)))}


class BaseMotionReference:
    """The platform held at rest at pose (its weight the required wrench) while the active base
    follows ``profile`` (``BaseTrapezoid``) from rho (p,) m; passive bases still."""

    point_valid = False

    def __init__(self, robot: Robot, rho, pose, profile: BaseTrapezoid):
        j = robot.active_base
        if j is None:
            raise ValueError(f"robot {robot.name!r} has no active base to move")
        self.j, self.profile = j, profile
        self.rho, self.pose = np.asarray(rho, float), np.asarray(pose, float)
        self.m, self.I = robot.platform.mass, robot.platform.inertia
        self.w = np.array([0.0, self.m * robot.gravity, 0.0])
        self.zero = np.zeros(3)
        self.acc = self.zero

    def _base(self, t):
        x, v, a = self.profile.state(t)
        rho, rho_dot, acc = self.rho.copy(), np.zeros(len(self.rho)), np.zeros(len(self.rho))
        rho[self.j] += x
        rho_dot[self.j], acc[self.j] = v, a
        return rho, rho_dot, acc

    def base_acceleration(self, t) -> np.ndarray:
        return self._base(t)[2]

    def at(self, t):
        rho, rho_dot, _ = self._base(t)
        return self.pose, self.zero, self.w, self.m, self.I, -1, rho, rho_dot, None

    def precompute(self, times: np.ndarray) -> dict:
        """``at`` at every time of times (N,) s (``_reference_table``), evaluated before the loop."""
        return _tabulate(self, times)


class TwistRampReference:
    """References of a twist ramp (``TwistRamp``) from rho (p,) m, pose (3,) at time t (s), as the
    controller follows them (``at``, the runner's source); ``state(t)`` gives (rho (p,), pose (3,),
    twist (3,), rho_dot (p,)) of the reference alone (for a prediction).

    base ``"held"``: every base at rho, still. ``"free"``: each active base's speed follows
    ``base_speeds(robot, rho(t), pose(t), twist(t))`` (``control.base_speed``: the speed that keeps
    its cables furthest from their speed limits, within its speed bound) through a rate limiter
    of ``base_acc_max`` (m/s^2): that speed is proportional to the platform's, and would ask a
    base for the ramp's acceleration times up to ~1 (13 m/s^2 measured on the asymmetric robot:
    its 6 kg base tipped on its d'Alembert moment at the ramp's start). rho(t) is the exact
    integral of the piecewise-linear speed on the step ``dt`` up to ``t_end`` (linear between
    steps); the base stops at its position bounds. Passive bases still. Platform mass and
    inertia: the robot's.
    """

    point_valid = False

    def __init__(self, robot: Robot, rho, pose, ramp: TwistRamp, base: str, t_end: float, dt: float,
                 base_acc_max: float = 2.0):
        if base not in BASE_MODES:
            raise ValueError(f"base: {base!r} is not a base mode; use one of {', '.join(BASE_MODES)}")
        if not (base_acc_max > 0):
            raise ValueError(f"base_acc_max must be > 0 m/s^2; got {base_acc_max!r}")
        self.robot, self.ramp, self.base = robot, ramp, base
        self.pose0 = np.asarray(pose, float)
        self.d = np.asarray(ramp.direction, float)
        self.m, self.I, self.g = robot.platform.mass, robot.platform.inertia, float(robot.gravity)
        self.acc = np.zeros(3)
        rho = np.asarray(rho, float)
        n = max(int(math.ceil(float(t_end) / dt)), 1) + 2
        self.dt = float(dt)
        self._rho = np.broadcast_to(rho, (n, len(rho))).copy()
        self._rho_dot = np.zeros((n, len(rho)))
        act = robot.active_bases                                # each active base, one at a time
        if base == "free" and act:
            lo = [robot.bases[j].rho_min for j in act]
            hi = [robot.bases[j].rho_max for j in act]
            dv = base_acc_max * dt

            def speed(k, r, prev):
                t = k * dt
                vs = base_speeds(robot, r, self._pose(t), self.ramp.speed(t) * self.d)
                out = []
                for i, j in enumerate(act):
                    v = vs[j]
                    if (r[j] >= hi[i] and v > 0) or (r[j] <= lo[i] and v < 0):
                        v = 0.0                                 # at its bound: the base stops
                    out.append(min(max(v, prev[i] - dv), prev[i] + dv))
                return out

            r, v = rho.copy(), [0.0] * len(act)
            for k in range(n):
                nxt = r.copy()
                for i, j in enumerate(act):
                    self._rho[k, j], self._rho_dot[k, j] = r[j], v[i]
                    nxt[j] = r[j] + dt * v[i]                   # predictor for the next speed
                v1 = speed(k + 1, nxt, v)
                for i, j in enumerate(act):
                    r[j] = min(max(r[j] + 0.5 * dt * (v[i] + v1[i]), lo[i]), hi[i])
                v = v1

    def _pose(self, t: float) -> np.ndarray:
        return self.pose0 + self.ramp.distance(t) * self.d

    def _base(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        x = max(t, 0.0) / self.dt
        k = min(int(x), len(self._rho) - 2)
        f = min(x - k, 1.0)
        return ((1.0 - f) * self._rho[k] + f * self._rho[k + 1],
                (1.0 - f) * self._rho_dot[k] + f * self._rho_dot[k + 1])

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        rho, rho_dot = self._base(t)
        return rho, self._pose(t), self.ramp.speed(t) * self.d, rho_dot

    def base_acceleration(self, t) -> np.ndarray:
        """Reference base accelerations (p,) m/s^2 at t: the speed table's slope over the step."""
        k = min(int(max(t, 0.0) / self.dt), len(self._rho_dot) - 2)
        return (self._rho_dot[k + 1] - self._rho_dot[k]) / self.dt

    def at(self, t):
        rho, rho_dot = self._base(t)
        self.acc = self.ramp.acceleration(t) * self.d
        w = required_wrench(self.m, self.I, self.acc, self.g)
        return self._pose(t), self.ramp.speed(t) * self.d, w, self.m, self.I, -1, rho, rho_dot, None

    def precompute(self, times: np.ndarray) -> dict:
        """``at`` at every time of times (N,) s (``_reference_table``), evaluated before the loop."""
        return _tabulate(self, times)


# --------------------------------------------------------------------------- the loop


_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def _set_platform_mass(model, data, idx, m, inertia):
    """Platform mass (kg) and inertia (kg m^2) in the model, constants recomputed, state kept.

    MuJoCo caches the mass of simple dofs (``dof_M0``): without ``mj_setConst`` gravity
    would see the new mass and the mass matrix the old one. mj_setConst uses ``data``
    as scratch, so the integration state is saved and restored around it.
    """
    b = idx.platform_body
    if model.body_mass[b] == m and np.all(model.body_inertia[b] == inertia):
        return
    state = np.empty(mujoco.mj_stateSize(model, _STATE))
    mujoco.mj_getState(model, data, state, _STATE)
    model.body_mass[b] = m
    model.body_inertia[b] = inertia
    mujoco.mj_setConst(model, data)
    mujoco.mj_setState(model, data, state, _STATE)
    mujoco.mj_forward(model, data)


def _model_sha(model: mujoco.MjModel) -> str:
    buf = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return hashlib.sha256(buf.tobytes()).hexdigest()


def _index(ix) -> slice | np.ndarray:
    """A regular index array as the equivalent slice (views instead of fancy-index copies)."""
    ix = np.asarray(ix, int).reshape(-1)
    if ix.size == 0 or np.any(ix < 0):
        return ix
    step = int(ix[1] - ix[0]) if ix.size > 1 else 1
    if step > 0 and np.array_equal(ix, ix[0] + step * np.arange(ix.size)):
        return slice(int(ix[0]), int(ix[-1]) + 1, step)
    return ix


class _FootForces:
    """``mjcf.foot_normal_forces`` from the contact list and ``efc_force`` directly.

    mj_contactForce's normal component is ``efc_force[efc_address]`` for an elliptic
    cone or a frictionless (dim 1) contact, and the sum of the 2 (dim - 1) pyramid
    forces for a pyramidal cone (mju_decodePyramid, summed in the same order); per
    foot the contacts are added in contact order, as there. Same values, without a
    Python object and a MuJoCo call per contact.
    """

    def __init__(self, model, idx):
        self.foot_of = {int(g): k for k, g in enumerate(idx.foot_geom)}
        self.F = len(idx.foot_geom)
        self.pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        self._idx = idx

    def __call__(self, data) -> list[float]:
        out = [0.0] * self.F
        ncon = data.ncon
        if not ncon:
            return out
        con = data.contact
        geom, adr = con.geom.tolist(), con.efc_address.tolist()
        dim = con.dim.tolist() if self.pyramidal else None
        ef = data.efc_force
        get = self.foot_of.get
        for i in range(ncon):
            g1, g2 = geom[i]
            k = get(g1, get(g2))
            a = adr[i]
            if k is None or a < 0:
                continue
            if dim is None or dim[i] == 1:
                f = float(ef[a])
            else:
                f = 0.0
                for e in ef[a:a + 2 * (dim[i] - 1)].tolist():
                    f += e
            out[k] += f
        return out

    def with_tangential(self, model, data) -> tuple[list[float], list[float]]:
        """(normal (F,), tangential (F,)) N as ``mjcf.foot_contact_forces``: for an elliptic cone or
        a frictionless contact the contact-frame force is ``efc_force[adr:adr + dim]`` (what
        mj_contactForce copies), rotated by the contact frame's x column and signed for the foot;
        a pyramidal cone takes mj_contactForce itself."""
        if self.pyramidal:
            n, t = mjcf.foot_contact_forces(model, data, self._idx)
            return n.tolist(), t.tolist()
        normal, tangential = [0.0] * self.F, [0.0] * self.F
        ncon = data.ncon
        if not ncon:
            return normal, tangential
        con = data.contact
        geom, adr, dim = con.geom.tolist(), con.efc_address.tolist(), con.dim.tolist()
        frame = con.frame
        ef = data.efc_force
        get = self.foot_of.get
        for i in range(ncon):
            g1, g2 = geom[i]
            k2 = get(g2)
            k = get(g1) if k2 is None else k2
            a = adr[i]
            if k is None or a < 0:
                continue
            fn = float(ef[a])
            normal[k] += fn
            if dim[i] >= 3:
                fr = frame[i]
                fx = fn * float(fr[0]) + float(ef[a + 1]) * float(fr[3]) + float(ef[a + 2]) * float(fr[6])
                tangential[k] += fx if k2 is not None else -fx   # the force on geom2; a geom1 foot feels -f
        return normal, tangential


class _Winches:
    """The elastic model's per-step parts: winch constants, drive, controller, inverse kinematics."""

    def __init__(self, model, robot: Robot):
        self.wi = wi = mjwinch.winch_index(model, robot)
        self.drive = mjwinch.WinchDrive(model, wi)
        self.controller = WinchController(wi)
        self.kinematics = CableKinematics(robot)
        self.drum_qpos, self.drum_dof = _index(wi.drum_qpos), _index(wi.drum_dof)
        self.motor = _index(wi.motor_actuator)
        self.radius = np.asarray(wi.radius, float)
        self._drums = [(int(a), int(b), float(r)) for a, b, r in zip(wi.drum_qpos, wi.drum_dof, wi.radius)]

    def angles_speeds(self, qpos_row, qvel_row) -> tuple[list, list]:
        """Drum angles (rad) and speeds (rad/s), (q,) lists, from one step's qpos / qvel copies."""
        return ([qpos_row.item(a) / r for a, _, r in self._drums],
                [qvel_row.item(b) / r for _, b, r in self._drums])


class _Wheels:
    """Friction-held active bases' wheel drives (``control.WheelDrive``) and the wheel model.

    Each step: the drive force command (PD on the base, the reference acceleration and the cables'
    horizontal pull as feedforward, clamped to drive_force_max), then the wheels' traction limit
    mu_f N (physics of the wheel-ground contact: beyond it the wheels spin and transmit mu_f N in
    the command's direction), N the base's measured foot normal forces summed, from the previous
    step (the forces that held it at t - dt: one step of lag, 1 ms against the 10 Hz drive). The
    cables' pull uses the commanded tensions and MuJoCo's site positions (the directions one step
    old, as the normal forces). The run's first two steps have no traction: the model starts with
    the feet just touching the floor (no normal force yet), as a wheel lowered onto the ground.
    """

    def __init__(self, model, data, robot: Robot, idx, holds, physics):
        self.drives = []
        a = robot.arrays
        for j, b in enumerate(robot.bases):
            if not (b.is_active and holds[j] == "friction"):
                continue
            wd = WheelDrive.from_options(b.mass, physics.drive_hz, physics.drive_damping_ratio, b.drive_force_max)
            cab = np.flatnonzero(a.cable_base == j)
            feet = np.flatnonzero(idx.foot_base == j).tolist()
            self.drives.append((j, int(idx.drive_actuator[j]), wd, float(b.friction), cab.tolist(),
                                idx.exit_site[cab].tolist(), idx.attach_site[cab].tolist(), feet))
        self.normal0 = mjcf.foot_contact_forces(model, data, idx)[0]   # at the initial state (make_data)

    def command(self, data, rho, rho_dot, rho_ref, rho_dot_ref, acc_ref, tau, normal, out_force, out_limit,
                out_limited) -> None:
        """Set the drives' ctrl (N) and write the applied force, traction limit (N) and whether it bound."""
        # Python floats: a handful of numbers per step, where numpy's per-call cost would dominate.
        xpos = data.site_xpos.tolist()
        tau = np.asarray(tau).tolist()
        for j, act, wd, mu, cab, ex, att, feet in self.drives:
            pull = 0.0
            for i, e, a in zip(cab, ex, att):
                v = [p - q for p, q in zip(xpos[e], xpos[a])]                 # MuJoCo x is the paper x
                pull += tau[i] * v[0] / math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            f = wd.force(float(rho[j]), float(rho_dot[j]), float(rho_ref[j]), float(rho_dot_ref[j]),
                         float(acc_ref[j]), pull)
            limit = mu * max(sum(normal[k] for k in feet), 0.0)
            applied = min(max(f, -limit), limit)
            data.ctrl[act] = applied
            out_force[j], out_limit[j], out_limited[j] = applied, limit, abs(f) > limit


# --------------------------------------------------------------------------- the fused loop


#: Keys of a reference table (``_reference_table``): per step, what ``source.at`` returns (pose,
#: twist, w_ff, mass, inertia, point, rho, rho_dot, f_ext or None), ``source.acc`` and
#: ``source.base_acceleration``.
_TABLE_KEYS = ("pose", "twist", "w_ff", "mass", "inertia", "point", "rho", "rho_dot", "f_ext", "acc", "base_acc")


def _tabulate(source, times: np.ndarray) -> dict:
    """A reference table of a time-only source by its own ``at`` per time (before the loop)."""
    rows = []
    for t in np.asarray(times, float).tolist():
        p, v, w, m, inertia, k, rho, rho_dot, f_ext = source.at(t)
        rows.append((p, v, w, m, inertia, k, rho, rho_dot, f_ext, np.array(source.acc, float),
                     np.asarray(source.base_acceleration(t), float)))
    N = len(rows)
    out = {}
    for i, key in enumerate(_TABLE_KEYS):
        col = [r[i] for r in rows]
        if key == "f_ext":
            out[key] = None if N == 0 or col[0] is None else np.array(col, float).reshape(N, 3)
        elif key == "point":
            out[key] = np.array(col, np.int64).reshape(N)
        else:
            out[key] = np.array(col, float).reshape((N,) + np.shape(col[0]) if N else (0,))
    return out


def _reference_table(source, times: np.ndarray) -> dict | None:
    """References for every step (``_TABLE_KEYS``) from ``source.precompute(times)``, or None for a
    source without one (or whose ``precompute`` returns None: it depends on the state), which the
    fused loop then asks per step. The table is spot-checked against ``source.at`` at a few times
    (first, last, a spread between): a mismatch (a source changed without its ``precompute``) falls
    back to ``_tabulate``, so the fused loop never follows other references than the per-step path."""
    pre = getattr(source, "precompute", None)
    table = pre(times) if pre is not None else None
    if table is None or len(times) == 0:
        return table
    for n in sorted(set(np.linspace(0, len(times) - 1, 7).astype(int).tolist())):
        t = float(times[n])
        p, v, w, m, inertia, k, rho, rho_dot, f_ext = source.at(t)
        same = (np.array_equal(table["pose"][n], p) and np.array_equal(table["twist"][n], v)
                and np.array_equal(table["w_ff"][n], w) and table["mass"][n] == m
                and table["inertia"][n] == inertia and table["point"][n] == k
                and np.array_equal(table["rho"][n], rho) and np.array_equal(table["rho_dot"][n], rho_dot)
                and (f_ext is None) == (table["f_ext"] is None)
                and (f_ext is None or np.array_equal(table["f_ext"][n], f_ext))
                and np.array_equal(table["acc"][n], source.acc)
                and np.array_equal(table["base_acc"][n], source.base_acceleration(t)))
        if not same:
            return _tabulate(source, times)
    return table


def _pack_references(R: np.ndarray, rows, table: dict, dynamic: bool) -> None:
    """Write table rows (a slice or index) into the kernel's reference matrix R (``_loop_kernels``)."""
    p = table["rho"].shape[-1]
    o = lk.R_RHO
    R[rows, lk.R_POSE:lk.R_POSE + 3] = table["pose"]
    R[rows, lk.R_TWIST:lk.R_TWIST + 3] = table["twist"]
    R[rows, lk.R_WFF:lk.R_WFF + 3] = table["w_ff"]
    R[rows, lk.R_MASS] = table["mass"]
    R[rows, lk.R_INERTIA] = table["inertia"]
    R[rows, o:o + p] = table["rho"]
    R[rows, o + p:o + 2 * p] = table["rho_dot"]
    if dynamic:
        R[rows, o + 2 * p:o + 3 * p] = table["base_acc"]
    if table["f_ext"] is not None:
        fm, tm = frames.wrench_to_mj(table["f_ext"])
        R[rows, o + 3 * p:o + 3 * p + 3] = fm
        R[rows, o + 3 * p + 3:o + 3 * p + 6] = tm
    R[rows, o + 3 * p + 6:o + 3 * p + 9] = table["acc"]


def _fusable(controller: Controller) -> bool:
    """Whether the fused loop's kernel applies: the compiled closed form (4 cables) and a (4,) tau_ref."""
    fast = getattr(controller, "_fast", None)
    return (type(fast).__name__ == "FastDistributor"
            and (controller.tau_ref is None or np.shape(controller.tau_ref) == (4,)))


def _state_stop(data, t: float, n: int, opts: SimOptions, bt) -> Stop | None:
    """The loop's state checks (non-finite, diverging, fallen) in Python: the Stop, or None."""
    qpos, qvel = data.qpos, data.qvel
    s2 = float(qvel.dot(qvel))
    if not math.isfinite(float(qpos.dot(qpos)) + s2) and not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
        return Stop("instability", t, n, "non-finite state (NaN or inf in qpos/qvel)")
    if s2 > opts.max_speed ** 2 * 0.999:
        vmax = float(np.abs(qvel).max())
        if vmax > opts.max_speed:
            return Stop("instability", t, n, f"diverging state: |qvel| = {vmax:.3g} > {opts.max_speed}")
    tilt = qpos[bt]
    if max(abs(x) for x in tilt.tolist()) > opts.stop_tilt_rad:
        return Stop("fallen", t, n, f"base tilt {tilt.tolist()} rad beyond {opts.stop_tilt_rad} rad")
    return None


def _simulate_fused(robot: Robot, model, data, idx, controller: Controller, source, n_steps: int,
                    opts: SimOptions, t0: float = 0.0, winches: _Winches | None = None):
    """The loop with the references of every step computed before it (``_reference_table``) and
    the state checks, PD, distribution and actuator commands of a step in one compiled call
    (``_loop_kernels.control_step``), what the step applied read by another
    (``_loop_kernels.record_step``); the per-step Python left: the platform mass when the plan
    changes it, the numpy distribution where the kernel declines, the winch controller and drive
    (elastic cables), the wheel drive and the tangential foot forces (friction), ``mj_step``.
    Same log as ``_simulate_stepwise``, bit for bit (``tests/sim/test_fused_loop.py``)."""
    dt = float(model.opt.timestep)
    q, p, F = robot.n_cables, robot.n_bases, len(idx.foot_geom)
    nq, nv = model.nq, model.nv
    rows = row_names(robot, controller.mode)
    m_rows = len(rows)
    row_pos = {nm: i for i, nm in enumerate(rows)}
    # Per-step matrices (``_loop_kernels`` module doc), split into the log's columns after the loop.
    S = np.zeros((n_steps, nq + nv))
    rec = np.zeros((n_steps, lk.rec_columns(q, p)))
    meas = np.zeros((n_steps, 2 * q + 3 * F))
    o_st, o_mask, o_df = lk.REC_TAU + q, lk.REC_TAU + q + 1, lk.REC_TAU + q + 2
    Sq, Sv = S[:, :nq], S[:, nq:]
    Lff, Lfc, Lft = meas[:, 2 * q:2 * q + F], meas[:, 2 * q + F:2 * q + 2 * F], meas[:, 2 * q + 2 * F:]
    Ldf, Ltl, Ltlim = rec[:, o_df:o_df + p], rec[:, o_df + p:o_df + 2 * p], rec[:, o_df + 2 * p:o_df + 3 * p]
    o_w = o_df + 3 * p                                 # the winches' columns: torque, speed ref, 1 / L, limited
    Lwtc, Lwsr, Lsl = rec[:, o_w:o_w + q], rec[:, o_w + q:o_w + 2 * q], rec[:, o_w + 3 * q:o_w + 4 * q]
    pq, pv = _index(idx.platform_qpos), _index(idx.platform_dof)
    bx, bv, bt = _index(idx.base_qpos[:, 0]), _index(idx.base_dof[:, 0]), _index(idx.base_qpos[:, 2])
    act = _index(idx.tension_actuator)
    holds = mjcf.base_holds(robot, opts.physics)
    drives = [(j, int(a)) for j, a in enumerate(idx.drive_actuator) if a >= 0 and holds[j] == "rigid"]
    ratio = [float(-model.actuator_biasprm[a, 2]) / float(model.actuator_gainprm[a, 0]) for _, a in drives]  # kv/kp
    wheels = _Wheels(model, data, robot, idx, holds, opts.physics) if "friction" in holds else None
    dynamic = "friction" in holds                      # the distribution's base accelerations (stepwise doc)
    if idx.floor_geom < 0:
        raise ValueError("the model has no floor geom; build it with scene=True")
    feet = [(int(g), idx.floor_geom) for g in idx.foot_geom]
    foot_forces = _FootForces(model, idx)
    foot_geom = np.asarray(idx.foot_geom, np.int64)
    foot_of = np.full(model.ngeom, -1, np.int64)
    foot_of[foot_geom] = np.arange(F)
    # Clearances in the compiled record when every foot is a sphere and the floor a plane (the
    # plane-sphere distance, the same operations as mj_geomDistance's); mj_geomDistance otherwise.
    clearance = bool(np.all(model.geom_type[foot_geom] == mujoco.mjtGeom.mjGEOM_SPHERE)
                     and model.geom_type[idx.floor_geom] == mujoco.mjtGeom.mjGEOM_PLANE)
    # Wheel drives in the compiled step (``_loop_kernels.wheel_drives``: _Wheels.command's operations);
    # the tangential foot forces in the compiled record unless the cone is pyramidal (mj_contactForce).
    wheel_i, wheel_f = [], []
    for j, a_, wdr, mu, cab, ex, att, feet_j in (wheels.drives if wheels is not None else []):
        wheel_i += [j, a_, len(cab), len(feet_j)] + list(cab) + list(ex) + list(att) + list(feet_j)
        wheel_f += [wdr.mass, wdr.kp, wdr.kv, wdr.force_max, mu]
    forces_mode = (lk.FORCES_NORMAL if wheels is None else
                   lk.FORCES_NONE if foot_forces.pyramidal else lk.FORCES_TANGENTIAL)
    winch_i, winch_f = {}, {}
    if winches is not None:
        Lwt = np.zeros((n_steps, q))
        wd, wc, ck = winches.drive, winches.controller, winches.kinematics
        dq, dv, motor, radius = winches.drum_qpos, winches.drum_dof, winches.motor, winches.radius
        zp = [0.0] * p
        # The winch controller and drive in the compiled step (``_loop_kernels.winch_control`` and
        # ``winch_limits``: CableKinematics.lists, WinchController.torque_lists, WinchDrive.step's loops).
        winch_i = {"winch_rows": wd._rows, "cable_j": [c[4] for c in ck._cables]}
        winch_f = {"kinematics": [c[:4] for c in ck._cables], "winch_controller": wc._cables,
                   "winch_drive": wd._consts}
        gains = wc.gains
        winch_c = {"winch": 1, "stretch": gains.compensate_stretch, "friction_ff": gains.friction_feedforward,
                   "inertia_ff": gains.inertia_feedforward}
    # References of every step (time-only sources), in the kernel's layout.
    t_ref = _time.perf_counter()
    times = t0 + np.arange(n_steps) * dt
    table = _reference_table(source, times)
    R = np.zeros((n_steps, lk.ref_columns(p)))
    point = np.full(n_steps, -1, np.int32)
    has_fext = True
    if table is not None:
        _pack_references(R, slice(None), table, dynamic)
        has_fext = table["f_ext"] is not None
        acc_ref, base_acc = table["acc"], table["base_acc"]
        point[:] = table["point"]
    else:                                              # state-dependent source: asked per step
        acc_ref, base_acc = np.zeros((n_steps, 3)), np.zeros((n_steps, p))
    mass, inertia_of = R[:, lk.R_MASS].tolist(), R[:, lk.R_INERTIA].tolist()
    t_ref = _time.perf_counter() - t_ref
    o = lk.R_RHO
    Rp, Rv, Rr, Rrd = R[:, :3], R[:, 3:6], R[:, o:o + p], R[:, o + p:o + 2 * p]
    # The kernels' constants (``_loop_kernels.pack_constants``).
    fast = controller._fast
    (exit_local, attach_local, cable_base, base_c, tau_min, tau_max, tipping, margin, min_length, singular_tol,
     parallel_tol, active_tol, feas_tol, combos, combos_box) = fast._consts
    Ci, Cf = lk.pack_constants(
        {"body": idx.platform_body, "has_fext": has_fext, "write_ctrl": winches is None, "n_drives": len(drives),
         "q": q, "p": p, "m": m_rows, "tipping": tipping, "F": F, "floor": idx.floor_geom, "clearance": clearance,
         "forces": forces_mode, "pyramidal": foot_forces.pyramidal, "n_wheels": len(wheel_f) // 5,
         **(winch_c if winches is not None else {})},
        {"pq": idx.platform_qpos, "pv": idx.platform_dof, "bx": idx.base_qpos[:, 0], "bt": idx.base_qpos[:, 2],
         "act": idx.tension_actuator, "drive_base": [j for j, _ in drives], "drive_actuator": [a for _, a in drives],
         "ten": idx.tendon, "feet": foot_geom, "cable_base": cable_base, "combos": combos, "combos_box": combos_box,
         "foot_of": foot_of, "bv": idx.base_dof[:, 0], "wheels": wheel_i, **winch_i},
        controller._kp + controller._kd + [opts.max_speed, opts.max_speed ** 2, opts.stop_tilt_rad, margin,
                                           min_length, singular_tol, parallel_tol, active_tol, feas_tol],
        {"drive_ratio": ratio, "exit_local": exit_local, "attach_local": attach_local, "base_c": base_c,
         "tau_min": tau_min, "tau_max": tau_max,
         "ref": fast._ref if controller.tau_ref is None else controller.tau_ref,
         "foot_radius": model.geom_size[foot_geom, 0], "wheels": wheel_f,
         "normal0": wheels.normal0 if wheels is not None else np.zeros(F), **winch_f})
    # Live views of MuJoCo's fixed buffers (allocated once by mj_makeData).
    qpos, qvel, ctrl, xfrc = data.qpos, data.qvel, data.ctrl, data.xfrc_applied
    af, tlen, xpos, xmat, sxpos = data.actuator_force, data.ten_length, data.geom_xpos, data.geom_xmat, data.site_xpos
    warn = data.warning.number
    step, record, limits = lk.control_step, lk.record_step, lk.winch_limits
    geom_distance, mj_step = mujoco.mj_geomDistance, mujoco.mj_step
    mj_step1, mj_step2, mj_fwd_actuation = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_fwdActuation
    perf = _time.perf_counter
    m_cur = None
    stop = None
    t_ctrl = 0.0
    wall0 = perf()
    n = 0
    for n in range(n_steps):
        c0 = perf()
        if table is None:                              # the per-step path of a state-dependent source
            t = t0 + n * dt
            p_ref, v_ref, w_ff, m, inertia, k, rho_ref, rho_dot_ref, f_ext = source.at(t)
            acc_ref[n], base_acc[n] = source.acc, source.base_acceleration(t)
            point[n] = k
            one = {"pose": p_ref, "twist": v_ref, "w_ff": w_ff, "mass": m, "inertia": inertia, "rho": rho_ref,
                   "rho_dot": rho_dot_ref, "f_ext": np.zeros(3) if f_ext is None else f_ext,
                   "base_acc": base_acc[n], "acc": acc_ref[n]}
            _pack_references(R, n, one, dynamic)
            mass[n], inertia_of[n] = m, inertia
        if mass[n] != m_cur and not np.count_nonzero(warn):   # the plan's mass changes: after the
            stop = _state_stop(data, t0 + n * dt, n, opts, bt)  # state checks, as the stepwise loop
            if stop is not None:
                break
            _set_platform_mass(model, data, idx, mass[n], inertia_of[n])
            m_cur = mass[n]
        code = step(n, qpos, qvel, ctrl, xfrc, warn, sxpos, S, R, rec, meas, Ci, Cf)
        if code:
            t = t0 + n * dt
            if code == lk.DECLINED:                    # the numpy path (odd inputs, a singular W)
                try:
                    sol = controller.tensions(Sq[n][bx], Sq[n][pq], rec[n, :3], base_acc[n] if dynamic else None)
                except ValueError as exc:              # bad shapes only; reported, never raised
                    stop = Stop("instability", t, n, f"tension distribution failed: {exc}")
                    break
                rec[n, lk.REC_WDIST:lk.REC_WDIST + 3], rec[n, lk.REC_RES] = sol.wrench, sol.residual
                rec[n, lk.REC_TAU:o_st] = sol.tau
                rec[n, o_st], rec[n, o_mask] = int(sol.status), sum(1 << row_pos[nm] for nm in sol.active)
                if winches is None:
                    ctrl[act] = frames.tension_to_ctrl(sol.tau)
                if wheels is not None:                 # the compiled step returned before its wheels
                    wheels.command(data, Sq[n][bx], Sv[n][bv], Rr[n], Rrd[n], base_acc[n], sol.tau,
                                   Lff[n - 1] if n else wheels.normal0, Ldf[n], Ltl[n], Ltlim[n])
            else:
                if code == lk.WARNING:                 # raised by the previous step
                    names = [mujoco.mjtWarning(i).name for i, c in enumerate(data.warning.number) if c > 0]
                    stop = Stop("instability", (t0 + (n - 1) * dt) + dt, n, "MuJoCo warning: " + ", ".join(names))
                elif code == lk.BAD_WRENCH:
                    stop = Stop("instability", t, n, f"non-finite commanded wrench {rec[n, :3].tolist()} "
                                "(reference or program)")
                else:
                    stop = _state_stop(data, t, n, opts, bt) or Stop("instability", t, n, "state check")
                break
        t_ctrl += perf() - c0
        if winches is None:
            mj_step(model, data)
        elif code == 0:                                # the compiled winch control ran: WinchDrive.step
            mj_step1(model, data)
            mj_fwd_actuation(model, data)
            limits(ctrl, af, qvel, rec[n], Ci, Cf)
            mj_step2(model, data)
            Lwt[n] = af[motor]
        else:                                          # a declined step: the Python winch path
            row, vrow = Sq[n], Sv[n]
            lens, ld, ldd = ck.lists(row[bx], Rp[n], Rrd[n], Rv[n], zp, acc_ref[n])
            theta, omega = winches.angles_speeds(row, vrow)
            torque, speed_ref = wc.torque_lists(rec[n, lk.REC_TAU:o_st], lens, ld, theta, omega, ldd)
            wd.step(data, torque)
            Lwtc[n], Lwsr[n], Lwt[n], Lsl[n] = torque, speed_ref, af[motor], wd.speed_limited
        # Record what the step applied at t (tensions, lengths, clearances, foot forces).
        con = data.contact
        record(n, af, tlen, xpos, xmat, con.geom, con.efc_address, con.dim, con.frame, data.efc_force, Ci, Cf, meas)
        if wheels is not None and not forces_mode:     # pyramidal cone: mj_contactForce
            Lff[n], Lft[n] = foot_forces.with_tangential(model, data)
        if not clearance:
            Lfc[n] = [geom_distance(model, data, g, fl, 1.0, None) for g, fl in feet]
    else:
        n = n_steps
        if n and np.count_nonzero(warn):               # a warning of the last step
            names = [mujoco.mjtWarning(i).name for i, c in enumerate(data.warning.number) if c > 0]
            stop = Stop("instability", (t0 + (n - 1) * dt) + dt, n, "MuJoCo warning: " + ", ".join(names))
    if stop is None:
        stop = Stop("completed", t0 + n * dt, n)
    wall = perf() - wall0
    Sq, Sv, R, rec, meas = Sq[:n], Sv[:n], R[:n], rec[:n], meas[:n]
    L = {"time": t0 + np.arange(n) * dt, "pose": Sq[:, pq], "pose_ref": Rp[:n].copy(), "twist": Sv[:, pv],
         "twist_ref": Rv[:n].copy(), "rho": Sq[:, bx], "rho_dot": Sv[:, bv], "rho_ref": Rr[:n].copy(),
         "tilt": Sq[:, bt], "tau": meas[:, :q].copy(), "length": meas[:, q:2 * q].copy(),
         "foot_force": Lff[:n].copy(), "foot_clearance": Lfc[:n].copy(),
         "w_ff": R[:, lk.R_WFF:lk.R_WFF + 3].copy(), "w_cmd": rec[:, lk.REC_WCMD:lk.REC_WCMD + 3].copy(),
         "w_dist": rec[:, lk.REC_WDIST:lk.REC_WDIST + 3].copy(), "residual": rec[:, lk.REC_RES].copy(),
         "qpos": Sq.copy(), "platform_mass": R[:, lk.R_MASS].copy(), "point": point[:n],
         "status": rec[:, o_st].astype(np.int8),
         "active": ((rec[:, o_mask].astype(np.int64)[:, None] >> np.arange(m_rows)) & 1).astype(bool)}
    for key in ("pose", "twist", "rho", "rho_dot", "tilt"):    # own, contiguous arrays (views of S otherwise)
        L[key] = np.array(L[key], float)
    if winches is not None:
        L["tau_cmd"] = rec[:, lk.REC_TAU:o_st].copy()
        L["winch_speed_ref"], L["winch_torque"], L["speed_limited"] = Lwsr[:n].copy(), Lwt[:n], Lsl[:n] != 0.0
    if wheels is not None:
        L["drive_force"], L["traction_limit"] = Ldf[:n].copy(), Ltl[:n].copy()
        L["rho_dot_ref"] = Rrd[:n].copy()
        L["foot_tangential"], L["traction_limited"] = Lft[:n].copy(), Ltlim[:n] != 0.0
    if winches is not None:                            # drum states at t, from the same copies
        L["winch_speed"] = Sv[:, dv] / radius
        L["free_length"] = winches.wi.L0 - Sq[:, dq]
    return L, stop, {"loop_s": wall, "controller_s": t_ctrl, "steps": n, "references_s": t_ref}


def _simulate(robot: Robot, model, data, idx, controller: Controller, source, n_steps: int,
              opts: SimOptions, t0: float = 0.0, winches: _Winches | None = None):
    """The loop (module doc): fused (``_simulate_fused``) unless ``opts.fused`` is False or the
    distributor is not the compiled closed form (robots with other than 4 cables, a tau_ref of
    another shape): then the per-step path (``_simulate_stepwise``). Same logs either way."""
    if opts.fused and opts.on_step is None and _fusable(controller):
        return _simulate_fused(robot, model, data, idx, controller, source, n_steps, opts, t0, winches)
    return _simulate_stepwise(robot, model, data, idx, controller, source, n_steps, opts, t0, winches)


def _simulate_stepwise(robot: Robot, model, data, idx, controller: Controller, source, n_steps: int,
                       opts: SimOptions, t0: float = 0.0, winches: _Winches | None = None):
    """The per-step Python loop (``SimOptions(fused=False)``): the fused loop's reference."""
    on_step = opts.on_step
    dt = float(model.opt.timestep)
    q, p, F = robot.n_cables, robot.n_bases, len(idx.foot_geom)
    rows = row_names(robot, controller.mode)
    m_rows = len(rows)
    L = {k: np.zeros((n_steps,) + s) for k, s in (
        ("time", ()), ("pose", (3,)), ("pose_ref", (3,)), ("twist", (3,)), ("twist_ref", (3,)),
        ("rho", (p,)), ("rho_dot", (p,)), ("rho_ref", (p,)), ("tilt", (p,)), ("tau", (q,)), ("length", (q,)),
        ("foot_force", (F,)), ("foot_clearance", (F,)), ("w_ff", (3,)), ("w_cmd", (3,)), ("w_dist", (3,)),
        ("residual", ()), ("qpos", (model.nq,)), ("platform_mass", ()))}
    L["point"] = np.full(n_steps, -1, np.int32)
    L["status"] = np.zeros(n_steps, np.int8)
    L["active"] = np.zeros((n_steps, m_rows), bool)
    if winches is not None:
        for key in ("tau_cmd", "winch_speed_ref", "winch_torque"):
            L[key] = np.zeros((n_steps, q))
        L["speed_limited"] = np.zeros((n_steps, q), bool)
        wd, wc, ck = winches.drive, winches.controller, winches.kinematics
        dq, dv, motor, radius = winches.drum_qpos, winches.drum_dof, winches.motor, winches.radius
        Ltcmd, Lwsr, Lwt, Lsl = L["tau_cmd"], L["winch_speed_ref"], L["winch_torque"], L["speed_limited"]
        zp = [0.0] * p                                  # the base reference has no acceleration
    row_pos = {n: i for i, n in enumerate(rows)}
    # The measured state is read from the per-step copies of qpos (logged) and qvel (scratch):
    # pose, twist, rho, rho_dot and tilt are views of those rows, and their log columns are
    # filled from them after the loop (the same values, without per-step copies).
    Lqpos = L["qpos"]
    Lqvel = np.zeros((n_steps, model.nv))
    pq, pv = _index(idx.platform_qpos), _index(idx.platform_dof)
    bx, bv, bt = _index(idx.base_qpos[:, 0]), _index(idx.base_dof[:, 0]), _index(idx.base_qpos[:, 2])
    ten, act = _index(idx.tendon), _index(idx.tension_actuator)
    holds = mjcf.base_holds(robot, opts.physics)
    drives = [(j, int(a)) for j, a in enumerate(idx.drive_actuator) if a >= 0 and holds[j] == "rigid"]
    gains = {a: (float(model.actuator_gainprm[a, 0]), float(-model.actuator_biasprm[a, 2])) for _, a in drives}
    drives = [(j, a) + gains[a] for j, a in drives]
    wheels = _Wheels(model, data, robot, idx, holds, opts.physics) if "friction" in holds else None
    # Friction-held bases: the distribution's tipping and sliding rows carry the bases' planned
    # accelerations (their d'Alembert forces, ``analytic.statics``); rigid holds keep the paper's
    # quasi-static rows (old runs reproduce).
    dynamic = "friction" in holds
    if wheels is not None:
        for key, shape in (("drive_force", (p,)), ("traction_limit", (p,)), ("rho_dot_ref", (p,)),
                           ("foot_tangential", (F,))):
            L[key] = np.zeros((n_steps,) + shape)
        L["traction_limited"] = np.zeros((n_steps, p), bool)
        Ldf, Ltl, Lrdr, Lft, Ltlim = (L[k] for k in ("drive_force", "traction_limit", "rho_dot_ref",
                                                      "foot_tangential", "traction_limited"))
    body = idx.platform_body
    foot_forces = _FootForces(model, idx)
    if idx.floor_geom < 0:
        raise ValueError("the model has no floor geom; build it with scene=True")
    feet = [(int(g), idx.floor_geom) for g in idx.foot_geom]
    geom_distance = mujoco.mj_geomDistance
    warnings = data.warning.number                     # a live view of the warning counters
    max_speed2, stop_tilt = opts.max_speed ** 2, opts.stop_tilt_rad
    Lpoint, Lstatus, Lactive, Lres = L["point"], L["status"], L["active"], L["residual"]
    Lpref, Ltref, Lrref, Lwff, Lwcmd, Lwdist = (L[k] for k in ("pose_ref", "twist_ref", "rho_ref", "w_ff",
                                                                "w_cmd", "w_dist"))
    Ltau, Llen, Lff, Lfc, Lmass = L["tau"], L["length"], L["foot_force"], L["foot_clearance"], L["platform_mass"]
    tension_of = frames.tension_from_actuator_force
    perf = _time.perf_counter
    m_cur = None
    stop = None
    t_ctrl = 0.0
    wall0 = perf()
    n = 0
    for n in range(n_steps):
        t = t0 + n * dt
        qpos, qvel = data.qpos, data.qvel
        # Finite and not diverging: the sums of squares are finite and small in the normal case;
        # otherwise the exact tests decide (an overflow alone is not a non-finite state).
        s2 = float(qvel.dot(qvel))
        if not math.isfinite(float(qpos.dot(qpos)) + s2):
            if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
                stop = Stop("instability", t, n, "non-finite state (NaN or inf in qpos/qvel)")
                break
        if s2 > max_speed2 * 0.999:                   # a necessary condition of vmax > max_speed
            vmax = float(np.abs(qvel).max())
            if vmax > opts.max_speed:
                stop = Stop("instability", t, n, f"diverging state: |qvel| = {vmax:.3g} > {opts.max_speed}")
                break
        row, vrow = Lqpos[n], Lqvel[n]
        row[:] = qpos                                  # MuJoCo state at t, for replays (render)
        vrow[:] = qvel
        pose, twist, rho, tilt = row[pq], vrow[pv], row[bx], row[bt]
        if max(abs(x) for x in tilt.tolist()) > stop_tilt:
            stop = Stop("fallen", t, n, f"base tilt {tilt.tolist()} rad beyond {opts.stop_tilt_rad} rad")
            break
        c0 = perf()
        p_ref, v_ref, w_ff, m, inertia, k, rho_ref, rho_dot_ref, f_ext = source.at(t)
        if m != m_cur:
            _set_platform_mass(model, data, idx, m, inertia)
            m_cur = m
        w_cmd = controller.wrench(pose, twist, p_ref, v_ref, w_ff, m, inertia)
        if not math.isfinite(float(w_cmd.dot(w_cmd))) and not np.isfinite(w_cmd).all():
            stop = Stop("instability", t, n, f"non-finite commanded wrench {w_cmd.tolist()} (reference or program)")
            break
        try:
            sol = controller.tensions(rho, pose, w_cmd, source.base_acceleration(t) if dynamic else None)
        except ValueError as exc:                      # bad shapes only; reported, never raised
            stop = Stop("instability", t, n, f"tension distribution failed: {exc}")
            break
        if winches is None:
            data.ctrl[act] = frames.tension_to_ctrl(sol.tau)
        else:
            # Planned cable lengths and rates at the measured base positions (module doc).
            lens, ld, ldd = ck.lists(rho, p_ref, rho_dot_ref, v_ref, zp, source.acc)
            theta, omega = winches.angles_speeds(row, vrow)
            torque, speed_ref = wc.torque_lists(sol.tau, lens, ld, theta, omega, ldd)
        for j, a, kp, kv in drives:
            data.ctrl[a] = drive_command(rho_ref[j], rho_dot_ref[j], kp, kv)
        if wheels is not None:
            wheels.command(data, rho, vrow[bv], rho_ref, rho_dot_ref, source.base_acceleration(t), sol.tau,
                           Lff[n - 1] if n else wheels.normal0, Ldf[n], Ltl[n], Ltlim[n])
            Lrdr[n] = rho_dot_ref
        t_ctrl += perf() - c0
        if f_ext is not None:
            fm, tm = frames.wrench_to_mj(f_ext)
            data.xfrc_applied[body, :3] = fm
            data.xfrc_applied[body, 3:] = tm
        if winches is None:
            mujoco.mj_step(model, data)
        else:
            wd.step(data, torque)
            Ltcmd[n], Lwsr[n], Lwt[n], Lsl[n] = sol.tau, speed_ref, data.actuator_force[motor], wd.speed_limited
        if on_step is not None:
            on_step(model, data, t)
        # Record: the state at t (above) and what the step applied at t.
        Lpoint[n] = k
        Lmass[n] = m_cur
        Lpref[n], Ltref[n], Lrref[n] = p_ref, v_ref, rho_ref
        Ltau[n] = tension_of(data.actuator_force[act])
        Llen[n] = data.ten_length[ten]
        if wheels is None:
            Lff[n] = foot_forces(data)
        else:
            Lff[n], Lft[n] = foot_forces.with_tangential(model, data)
        Lfc[n] = [geom_distance(model, data, g, fl, 1.0, None) for g, fl in feet]
        Lwff[n], Lwcmd[n], Lwdist[n], Lres[n] = w_ff, w_cmd, sol.wrench, sol.residual
        Lstatus[n] = sol.status
        for name in sol.active:
            Lactive[n, row_pos[name]] = True
        if np.count_nonzero(warnings):
            names = [mujoco.mjtWarning(i).name for i, c in enumerate(data.warning.number) if c > 0]
            stop = Stop("instability", t + dt, n + 1, "MuJoCo warning: " + ", ".join(names))
            n += 1
            break
    else:
        n = n_steps
    if stop is None:
        stop = Stop("completed", t0 + n * dt, n)
    wall = perf() - wall0
    L["time"][:n] = t0 + np.arange(n) * dt
    L["pose"][:n], L["rho"][:n], L["tilt"][:n] = Lqpos[:n, pq], Lqpos[:n, bx], Lqpos[:n, bt]
    L["twist"][:n], L["rho_dot"][:n] = Lqvel[:n, pv], Lqvel[:n, bv]
    if winches is not None:                            # drum states at t, from the same copies
        L["winch_speed"] = Lqvel[:, dv] / radius
        L["free_length"] = winches.wi.L0 - Lqpos[:, dq]
    for key in L:
        L[key] = L[key][:n]
    return L, stop, {"loop_s": wall, "controller_s": t_ctrl, "steps": n}


def _postprocess(robot: Robot, L: dict, stride: int) -> float:
    """Margins (every stride steps) and analytic tipping moments, in place; returns the time taken (s)."""
    t0 = _time.perf_counter()
    N = len(L["time"])
    sel = np.arange(0, N, max(int(stride), 1))
    ok = np.isfinite(L["pose"][sel]).all(-1) & np.isfinite(L["rho"][sel]).all(-1)
    sel = sel[ok]
    L["margin_step"] = sel.astype(np.int32)
    if sel.size:
        rho, pose = L["rho"][sel], L["pose"][sel]
        L["mu"] = capacity_margin(robot, rho, pose, L["w_ff"][sel], tipping=True).mu
        L["mu_cables"] = capacity_margin(robot, rho, pose, L["w_ff"][sel], tipping=False).mu
        L["nu"] = twist_margin(robot, rho, pose, L["twist"][sel])
    else:
        L["mu"] = L["mu_cables"] = L["nu"] = np.zeros(0)
    if N:
        ml, mr = tipping_moments(robot, L["rho"], L["pose"], L["tau"])
        L["m_tip_left"], L["m_tip_right"] = ml, mr
    else:
        L["m_tip_left"] = L["m_tip_right"] = np.zeros((0, robot.n_bases))
    return _time.perf_counter() - t0


def _names(robot: Robot, idx, mode: Mode, winches: _Winches | None = None, holds=None) -> dict:
    """Names and per-element constants of the log's columns (``events.detect_events`` reads them);
    with winches also ``cable_model`` and the drums' ``torque_max`` (N m), ``speed_max`` (rad/s),
    ``drum_radius`` (m); with a friction-held base (``holds``) also ``base_hold`` (p,) ("rigid" or
    "friction"), ``friction`` (p,) mu_f (0: none), ``base_mass`` (p,) kg, ``base_active`` (p,) bool."""
    a = robot.arrays
    out = {"cables": [c.name for c in robot.cables], "bases": [b.name for b in robot.bases],
           "rows": list(row_names(robot, mode)),
           "feet": [f"{robot.bases[int(j)].name}_foot{k}" for k, j in
                    zip(_foot_k(idx), idx.foot_base.tolist())],
           "foot_base": idx.foot_base.tolist(), "foot_left": idx.foot_left.tolist(),
           "foot_right": idx.foot_right.tolist(), "tau_min": a.tau_min.tolist(), "tau_max": a.tau_max.tolist()}
    if winches is not None:
        out.update(cable_model="elastic", torque_max=winches.wi.torque_max.tolist(),
                   speed_max=winches.wi.speed_max.tolist(), drum_radius=winches.wi.radius.tolist())
    if holds is not None and "friction" in holds:
        out.update(base_hold=list(holds), friction=[b.friction or 0.0 for b in robot.bases],
                   base_mass=a.base_mass.tolist(), base_active=[b.is_active for b in robot.bases])
    return out


def _foot_k(idx) -> list[int]:
    out, seen = [], {}
    for j in idx.foot_base.tolist():
        out.append(seen.get(j, 0))
        seen[j] = seen.get(j, 0) + 1
    return out


def _options_dict(opts: SimOptions) -> dict:
    d = asdict(replace(opts, on_step=None))
    d.pop("fused", None)         # how the loop runs, not what it computes (the logs are the same)
    d.pop("on_step", None)
    d["controller"]["mode"] = Mode(opts.controller.mode).value
    d["controller"]["kp"] = opts.controller.gains.kp.tolist()
    d["controller"]["kd"] = opts.controller.gains.kd.tolist()
    d["stop_tilt_rad"] = opts.stop_tilt_rad
    return json.loads(json.dumps(d, default=lambda x: list(x) if isinstance(x, tuple) else str(x)))


def _build(robot: Robot, rho, pose, opts: SimOptions, source, t0: float) -> mujoco.MjModel:
    """The run's model at (rho (p,) m, pose (3,)): ideal cables, or winches whose drums start in
    equilibrium with the controller's first distribution (at rest: zero twist), so that the
    measured tensions start at the commanded ones."""
    if cable_model_of(robot, opts) == "ideal":
        return mjcf.build_model(robot, rho, pose, options=opts.physics)
    spec = mjcf.build_spec(robot, rho, pose, scene=True, options=opts.physics)
    controller = Controller(robot, opts.controller)
    p_ref, v_ref, w_ff, m, inertia, *_ = source.at(t0)
    w = controller.wrench(np.asarray(pose, float), np.zeros(3), p_ref, v_ref, w_ff, m, inertia)
    # A distribution keeps tau >= tau_min >= 0; the clip only removes round-off below 0.
    mjwinch.add_winches(spec, robot, tension0=np.maximum(controller.tensions(rho, pose, w).tau, 0.0))
    return spec.compile()


def _run(robot, model, source, n_steps, opts, inputs: dict, kind: str, out, extra_setup=None,
         t0: float = 0.0) -> SimResult:
    data = mjcf.make_data(model)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    idx = mjcf.model_index(model, robot)
    if extra_setup is not None:
        extra_setup(model, data, idx)
    controller = Controller(robot, opts.controller)
    cables = cable_model_of(robot, opts)
    winches = _Winches(model, robot) if cables == "elastic" else None
    L, stop, timings = _simulate(robot, model, data, idx, controller, source, n_steps, opts, t0, winches)
    timings["postprocess_s"] = _postprocess(robot, L, opts.margin_stride)
    names = _names(robot, idx, controller.mode, winches, mjcf.base_holds(robot, opts.physics))
    dt = float(model.opt.timestep)
    events = detect_events(L, names, dt, opts.thresholds)
    if stop.reason == "instability":
        k = int(L["point"][-1]) if len(L["point"]) else -1
        events.append(instability_event(stop.time, stop.step, k, stop.detail))
    header = {
        "schema": LOG_SCHEMA, "schema_version": LOG_VERSION, "kind": kind, "dt": dt, "t0": t0,
        "n_steps": int(len(L["time"])),
        "units": {**UNITS, **(WINCH_UNITS if winches is not None else {}),
                  **(FRICTION_UNITS if "base_hold" in names else {})}, "names": names,
        "cable_model": cables,
        "inputs": {**inputs, "robot_name": robot.name, "model_sha256": _model_sha(model),
                   "mujoco_version": mujoco.__version__},
        "options": _options_dict(opts),
        "events": [e.to_dict() for e in events], "stop": asdict(stop),
    }
    if winches is not None:
        header["winch"] = [params_summary(w) for w in robot.winch_params()]
    path = write_log(out, header, L) if out is not None else None
    return SimResult(log=L, header=header, events=events, stop=stop, path=path, timings=timings)


def run_plan(robot: Robot, plan_path, out=None, options: SimOptions = SimOptions(),
             duration: float | None = None) -> SimResult:
    """Simulate a plan file (module doc) until ``duration`` s of plan time (default: its end + settle_s).

    The run starts at plan time ``-base_smooth_s / 2`` (a lead-in at rest: log times start there).

    Raises PlanError before anything is built or written when the plan is refused.
    """
    plan = load_checked_plan(plan_path, robot)
    cable_model_of(robot, options)
    dt = float(options.physics.timestep)
    # Lead-in: start half a smoothing width before the plan, at rest, so that the smoothed
    # base reference starts from zero speed too (a plan may start with the base moving).
    t0 = -round(0.5 * options.base_smooth_s / dt) * dt
    T = float(plan.time[-1]) + options.settle_s if duration is None else float(duration)
    n_steps = int(round((T - t0) / dt))
    source = PlanReference(robot, plan, options.base_smooth_s)
    model = _build(robot, plan.rho[0], plan.pose[0], options, source, t0)
    inputs = {"plan_path": plan.path, "plan_sha256": plan.sha256, "robot_fingerprint": robot_fingerprint(robot),
              "plan_label": plan.data.get("label", ""), "plan_times": plan.data.get("times", {})}
    return _run(robot, model, source, n_steps, options, inputs, "plan", out, t0=t0)


def run_scenario(robot: Robot, rho, pose, wrench: Callable[[float], np.ndarray], mode: Mode = Mode.TIPPING,
                 duration: float = 1.0, out=None, options: SimOptions = SimOptions(),
                 tau_ref=None) -> SimResult:
    """Static hold / wrench ramp (module doc) at rho (p,) m, pose (3,) for ``duration`` s.

    wrench : callable t (s) -> required wrench (3,) N, N, N m (e.g. WrenchRamp).
    mode : tension mode; tau_ref : optional (q,) N tension reference of the distribution.
    """
    rho = np.asarray(rho, float)
    pose = np.asarray(pose, float)
    w0 = np.asarray(wrench(0.0), float)
    if w0.shape != (3,) or not np.all(np.isfinite(w0)):
        raise ValueError(f"wrench(t) must return a finite (3,) wrench (N, N, N m); got {w0!r}")
    cfg = replace(options.controller, mode=Mode(mode),
                  tau_ref=None if tau_ref is None else tuple(float(x) for x in tau_ref))
    opts = replace(options, controller=cfg)
    source = _ScenarioSource(robot, rho, pose, wrench)
    model = _build(robot, rho, pose, opts, source, 0.0)
    n_steps = int(round(float(duration) / float(model.opt.timestep)))

    holds = mjcf.base_holds(robot, opts.physics)

    def brakes(model, data, idx):
        for j in range(robot.n_bases):
            if holds[j] == "rigid":                   # friction-held bases: friction or their drive hold
                mjcf.set_brake(model, data, idx, j, True, float(rho[j]))

    desc = asdict(wrench) if hasattr(wrench, "__dataclass_fields__") else {"callable": getattr(wrench, "__name__", "?")}
    inputs = {"robot_fingerprint": robot_fingerprint(robot), "rho": rho.tolist(), "pose": pose.tolist(),
              "wrench": json.loads(json.dumps(desc, default=str)), "mode": Mode(mode).value}
    return _run(robot, model, source, n_steps, opts, inputs, "scenario", out, brakes)


def run_twist_ramp(robot: Robot, rho, pose, direction, rate: float, *, duration: float, base: str = "free",
                   t_start: float = 0.1, t_blend: float = 0.05, base_acc_max: float = 2.0, out=None,
                   options: SimOptions = SimOptions()) -> SimResult:
    """Twist ramp (module doc) from rho (p,) m, pose (3,) along ``direction`` (3,) at ``rate`` for
    ``duration`` s.

    direction : twist direction (m/s, m/s, rad/s per unit of s; a unit translation holds the
        orientation and makes s the platform's speed in m/s); rate : ds/dt after the blend
        (``TwistRamp``, which also takes t_start and t_blend, s).
    base : ``"free"`` (the active base within its speed bound, its speed rate-limited to
        ``base_acc_max`` m/s^2: ``TwistRampReference``) or ``"held"`` (every base braked at rho).

    Raises ValueError for a bad base mode or rate, and when the reference leaves the space where
    the model can be built (``mjcf.validate_configuration``: platform between the exits, bases
    within their bounds) before ``duration``.
    """
    rho = np.asarray(rho, float)
    pose = np.asarray(pose, float)
    d = np.asarray(direction, float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.any(d):
        raise ValueError(f"direction must be a finite non-zero (3,) twist direction; got {direction!r}")
    if not (math.isfinite(rate) and rate > 0) or not (t_start >= 0 and t_blend >= 0 and duration > 0):
        raise ValueError(f"rate must be > 0, t_start and t_blend >= 0, duration > 0; got rate={rate!r}, "
                         f"t_start={t_start!r}, t_blend={t_blend!r}, duration={duration!r}")
    ramp = TwistRamp(tuple(float(x) for x in d), float(rate), float(t_start), float(t_blend))
    dt = float(options.physics.timestep)
    source = TwistRampReference(robot, rho, pose, ramp, base, duration, dt, base_acc_max)
    r_end, p_end, *_ = source.state(float(duration))
    try:
        mjcf.validate_configuration(robot, r_end, p_end, options.physics)
    except mjcf.ModelBuildError as exc:
        raise ValueError(f"the twist ramp reaches rho = {r_end.tolist()}, pose = {p_end.tolist()} at "
                         f"{duration} s, where the model cannot be built ({exc}); shorten it") from None
    model = _build(robot, rho, pose, options, source, 0.0)
    n_steps = int(round(float(duration) / dt))

    holds = mjcf.base_holds(robot, options.physics)

    def brakes(model, data, idx):
        if base == "held":
            for j in range(robot.n_bases):
                if holds[j] == "rigid":               # friction-held bases: friction or their drive hold
                    mjcf.set_brake(model, data, idx, j, True, float(rho[j]))

    inputs = {"robot_fingerprint": robot_fingerprint(robot), "rho": rho.tolist(), "pose": pose.tolist(),
              "twist_ramp": json.loads(json.dumps(asdict(ramp))), "base": base, "base_acc_max": float(base_acc_max)}
    return _run(robot, model, source, n_steps, options, inputs, "twist_ramp", out, brakes)


def run_base_motion(robot: Robot, rho, pose, profile: BaseTrapezoid, *, duration: float | None = None,
                    mode: Mode = Mode.TIPPING, out=None, options: SimOptions = SimOptions()) -> SimResult:
    """Base start/stop (issue 13): the platform held at pose (3,) while the active base runs
    ``profile`` from rho (p,) m, for ``duration`` s (default: the profile's end + settle_s).

    Rigidly held passive bases are braked at rho, friction-held ones stand on their feet; the
    active base follows the profile with its drive (the position servo, or the wheel drive when
    held by friction). ValueError when the motion leaves the space where the model can be built.
    """
    rho = np.asarray(rho, float)
    pose = np.asarray(pose, float)
    source = BaseMotionReference(robot, rho, pose, profile)
    T = profile.t_end + options.settle_s if duration is None else float(duration)
    r_end = source._base(profile.t_end)[0]
    try:
        mjcf.validate_configuration(robot, r_end, pose, options.physics)
    except mjcf.ModelBuildError as exc:
        raise ValueError(f"the base motion reaches rho = {r_end.tolist()}, where the model cannot be built "
                         f"({exc}); shorten it") from None
    opts = replace(options, controller=replace(options.controller, mode=Mode(mode)))
    model = _build(robot, rho, pose, opts, source, 0.0)
    n_steps = int(round(T / float(model.opt.timestep)))
    holds = mjcf.base_holds(robot, opts.physics)

    def brakes(model, data, idx):
        for j, b in enumerate(robot.bases):
            if holds[j] == "rigid" and not b.is_active:
                mjcf.set_brake(model, data, idx, j, True, float(rho[j]))

    inputs = {"robot_fingerprint": robot_fingerprint(robot), "rho": rho.tolist(), "pose": pose.tolist(),
              "base_motion": asdict(profile), "mode": Mode(mode).value}
    return _run(robot, model, source, n_steps, opts, inputs, "base_motion", out, brakes)
