"""Closed-loop controller: platform reference, computed-torque PD, tension distribution, base drive.

Signal flow at every control step (1 kHz), all in the paper frame (DESIGN.md):

    reference (pose_ref, twist_ref, acc_ref, mass)  --+
    measured pose, twist (MuJoCo qpos/qvel)  ---------+--> a_cmd = acc_ref + Kd (twist_ref - twist)
                                                      |                    + Kp (pose_ref - pose)
                                                      +--> w_cmd = w_ff + M (a_cmd - acc_ref)
    measured rho, pose  --> tension.distribute(robot, rho, pose, w_cmd, mode)  --> tau (cable motors)
    planned rho(t) (C1, speed-bounded)  --> drive ctrl = rho_ref + (kv / kp) rho_dot_ref

Feedforward. For a plan, ``w_ff = required_wrench(m, I, acc_ref, g)``, the wrench the
cables must exert on a platform of mass m and rotational inertia I (kg m^2) that
follows the reference: ``w = [m (a - g), I alpha]`` with ``g = (0, -gravity)`` (paper
Eq. 2, 12; ``w = W tau``). The platform's reference point is its centre of mass, so
this is the platform's exact rigid-body dynamics (no Coriolis term in the plane).
In a static-hold scenario ``w_ff`` is the scenario's wrench program.

Feedback: computed torque, so the closed-loop error of each platform coordinate obeys
``e'' + Kd e' + Kp e = 0`` whatever the mass: ``Kp = omega^2``, ``Kd = 2 zeta omega``
with ``omega = 2 pi f`` (``PDGains``). Default f = 3 Hz, zeta = 1 (critically damped,
no overshoot) for x, y and phi: Kp = 355.3 s^-2, Kd = 37.70 s^-1. Why 3 Hz: an order
of magnitude below the 1 kHz loop (the 1 ms sample-and-hold delay costs about
2 pi f dt = 1.1 deg of phase margin), a third of the 10 Hz base servo, and a 1 mm
error asks only M Kp e = 0.9 N of a 2.5 kg platform, so feedback keeps the commanded
wrench near the planned one (which the planner kept inside the AWS).

Tension distribution: ``tension.distribute`` at the *measured* configuration, so the
tensions respect the simulated geometry (base where it really is, platform where it
really is). When the request is infeasible the distribution returns the closest
feasible tensions (least wrench error within the cable limits and, in ``Mode.TIPPING``,
the base tipping constraints; see ``tension``), and the controller sends those: the
status, residual and active rows are logged every step, and ``events`` turns them
into slack / saturation / infeasibility events.

Base drive (``BaseReference``): the plan gives the active base's rho at the path
points only. The controller follows the piecewise-linear interpolant of those points
smoothed by a centred moving average of width ``smooth_s`` (a parabolic blend of
that width at each corner). This scheme is C1 in time and its speed is an average of
the plan's segment speeds, so it never exceeds the plan's (speed-bounded) secant
speeds: a cubic or PCHIP interpolant through the points would exceed them by up to
1.5x where the plan runs at the bound. The price is a corner-cutting deviation from
the planned points of at most ``|delta v| smooth_s / 8`` at a corner where the speed
changes by ``delta v`` (5 mm for a full 0.2 m/s reversal with the default 0.1 s;
zero where the speed does not change), and its acceleration is at most
``2 rho_dot_max / smooth_s`` (4 m/s^2; the speed changes of a grid plan are usually
smaller). A narrower window asks the 10 Hz drive for larger accelerations, whose
inertial moment (applied at the base's centre of gravity, the drive force at ground
level) rocks the base on its feet. Passive bases hold (their brake is engaged).

A friction-held active base (``mjcf.PhysicsOptions.base_hold``) has a force drive instead of the
position servo: ``WheelDrive`` (PD on the base with the reference acceleration and the cables'
pull as feedforward, the force clamped to the robot file's ``drive_force_max``); a friction-held
passive base has no brake, its feet's friction holds it.

Platform reference (``PoseReference``): quintic Hermite interpolation of the plan's
per-point pose, velocity and acceleration, i.e. C2 and, for the quintic time law,
exact (a quintic restricted to a sub-interval is reproduced by its own Hermite data).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from mcdpr_sim.control.tension import TIPPING_MARGIN, Mode, TensionSolution, fast_distributor
from mcdpr_sim.robot import Robot

# --------------------------------------------------------------------------- gains


@dataclass(frozen=True)
class PDGains:
    """Computed-torque PD gains from a bandwidth (Hz) and a damping ratio, per coordinate.

    ``kp`` (3,) s^-2 and ``kd`` (3,) s^-1 for (x, y, phi): Kp = omega^2, Kd = 2 zeta omega,
    omega = 2 pi f. The closed-loop error of each coordinate is a second-order system of
    natural frequency f and damping ratio zeta.
    """

    bandwidth_hz: float = 3.0
    rotation_bandwidth_hz: float = 3.0
    damping_ratio: float = 1.0

    @property
    def omega(self) -> np.ndarray:
        """Natural angular frequencies (3,) rad/s for (x, y, phi)."""
        f = np.array([self.bandwidth_hz, self.bandwidth_hz, self.rotation_bandwidth_hz], float)
        return 2.0 * math.pi * f

    @property
    def kp(self) -> np.ndarray:
        return self.omega ** 2

    @property
    def kd(self) -> np.ndarray:
        return 2.0 * self.damping_ratio * self.omega


DEFAULT_GAINS = PDGains()


def required_wrench(mass: float, inertia: float, acc: np.ndarray, gravity: float) -> np.ndarray:
    """Wrench (3,) (N, N, N m) the cables must exert for platform acceleration acc (3,).

    ``w = [m (a - g), I alpha]``, g = (0, -gravity) m/s^2, mass kg, inertia kg m^2 about z.
    """
    return np.array([mass * acc[0], mass * (acc[1] + gravity), inertia * acc[2]])


def wrap_angle(a: float) -> float:
    """Angle (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# --------------------------------------------------------------------------- references


class PoseReference:
    """Platform reference from per-point samples: quintic Hermite between points.

    time (K,) s non-decreasing; pose, velocity, acceleration (K, 3) (m, rad; /s; /s^2);
    mass (K,) kg. Zero-length intervals (a junction without dwell) are skipped. Before
    the first point and after the last the reference holds the end pose at rest.
    ``at(t)`` returns (pose (3,), velocity (3,), acceleration (3,), point index k, mass):
    k is the last point with time <= t (the highest index among equal times), and the
    mass is that point's (an object picked at a junction weighs from the first point
    of the segment that carries it).
    """

    def __init__(self, time, pose, velocity, acceleration, mass):
        self.time = np.asarray(time, float)
        self.pose = np.asarray(pose, float)
        self.velocity = np.asarray(velocity, float)
        self.acceleration = np.asarray(acceleration, float)
        self.mass = np.asarray(mass, float)
        K = len(self.time)
        if not (self.pose.shape == self.velocity.shape == self.acceleration.shape == (K, 3)
                and self.mass.shape == (K,) and K > 0):
            raise ValueError(f"PoseReference: expected time (K,), pose/velocity/acceleration (K, 3), mass (K,); got "
                             f"{self.time.shape}, {self.pose.shape}, {self.velocity.shape}, "
                             f"{self.acceleration.shape}, {self.mass.shape}")
        if np.any(np.diff(self.time) < 0):
            raise ValueError("PoseReference: point times must be non-decreasing")
        self._t = self.time.tolist()
        starts, coef = [], []
        for i in range(K - 1):
            h = self.time[i + 1] - self.time[i]
            if h <= 0.0:
                continue
            starts.append(i)
            coef.append(_hermite5(self.pose[i], self.velocity[i], self.acceleration[i],
                                  self.pose[i + 1], self.velocity[i + 1], self.acceleration[i + 1], h))
        self._start = np.array(starts, int)
        self._coef = np.array(coef).reshape(-1, 6, 3)
        self._tstart = self.time[self._start].tolist() if starts else []
        self._mass = self.mass.tolist()
        self._zero = np.zeros(3)

    @property
    def t_end(self) -> float:
        return float(self.time[-1])

    def point(self, t: float) -> int:
        """Index of the last point with time <= t (0 before the start)."""
        return max(bisect.bisect_right(self._t, t) - 1, 0)

    def at(self, t: float):
        k = self.point(t)
        m = self._mass[k]
        if not self._tstart or t <= self._t[0]:
            return self.pose[0].copy(), self._zero.copy(), self._zero.copy(), k, m
        if t >= self._t[-1]:
            return self.pose[-1].copy(), self._zero.copy(), self._zero.copy(), k, m
        j = max(bisect.bisect_right(self._tstart, t) - 1, 0)
        s = t - self._tstart[j]
        s2, s3 = s * s, s * s * s
        B = np.array([[1.0, s, s2, s3, s3 * s, s3 * s2],
                      [0.0, 1.0, 2 * s, 3 * s2, 4 * s3, 5 * s3 * s],
                      [0.0, 0.0, 2.0, 6 * s, 12 * s2, 20 * s3]])
        pva = B @ self._coef[j]                     # rows: pose, velocity, acceleration
        return pva[0], pva[1], pva[2], k, m

    def at_times(self, t: np.ndarray):
        """``at`` at every time of t (N,) s, vectorised: (pose (N, 3), velocity (N, 3),
        acceleration (N, 3), point index (N,) int, mass (N,)), the same values as ``at`` per time
        (the same operations element by element; the Hermite rows by one stacked matmul)."""
        t = np.asarray(t, float)
        N = len(t)
        k = np.maximum(np.searchsorted(self.time, t, side="right") - 1, 0)
        mass = self.mass[k]
        pose = np.empty((N, 3))
        vel = np.zeros((N, 3))
        acc = np.zeros((N, 3))
        before = np.ones(N, bool) if not self._tstart else t <= self._t[0]
        after = ~before & (t >= self._t[-1])
        pose[before], pose[after] = self.pose[0], self.pose[-1]
        mid = np.flatnonzero(~before & ~after)
        if mid.size:
            ts = t[mid]
            tstart = np.asarray(self._tstart, float)
            j = np.maximum(np.searchsorted(tstart, ts, side="right") - 1, 0)
            s = ts - tstart[j]
            s2, s3 = s * s, s * s * s
            B = np.zeros((mid.size, 3, 6))
            B[:, 0, 0], B[:, 0, 1], B[:, 0, 2], B[:, 0, 3], B[:, 0, 4], B[:, 0, 5] = 1.0, s, s2, s3, s3 * s, s3 * s2
            B[:, 1, 1], B[:, 1, 2], B[:, 1, 3], B[:, 1, 4], B[:, 1, 5] = 1.0, 2 * s, 3 * s2, 4 * s3, 5 * s3 * s
            B[:, 2, 2], B[:, 2, 3], B[:, 2, 4], B[:, 2, 5] = 2.0, 6 * s, 12 * s2, 20 * s3
            pva = np.matmul(B, self._coef[j])
            pose[mid], vel[mid], acc[mid] = pva[:, 0], pva[:, 1], pva[:, 2]
        return pose, vel, acc, k, mass


def _hermite5(p0, v0, a0, p1, v1, a1, h) -> np.ndarray:
    """Coefficients (6, 3) of the quintic with the given end values on [0, h] (power basis in s)."""
    d = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    e = v1 - v0 - a0 * h
    f = a1 - a0
    c3 = (10 * d - 4 * e * h + 0.5 * f * h * h) / h ** 3
    c4 = (-15 * d + 7 * e * h - f * h * h) / h ** 4
    c5 = (6 * d - 3 * e * h + 0.5 * f * h * h) / h ** 5
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5])


class BaseReference:
    """Base positions rho(t) (p,) m and speeds (p,) m/s: smoothed piecewise-linear (module doc).

    time (K,) s non-decreasing, rho (K, p) m. Equal times must have equal rho (ValueError:
    an infinite speed); ``smooth_s`` is the width (s) of the centred moving average.
    The speed never exceeds the largest |secant speed| of the samples.
    """

    def __init__(self, time, rho, smooth_s: float = 0.1):
        time = np.asarray(time, float)
        rho = np.asarray(rho, float)
        if rho.ndim != 2 or rho.shape[0] != len(time) or len(time) == 0:
            raise ValueError(f"BaseReference: expected time (K,) and rho (K, p); got {time.shape} and {rho.shape}")
        if np.any(np.diff(time) < 0):
            raise ValueError("BaseReference: point times must be non-decreasing")
        if not smooth_s > 0:
            raise ValueError(f"BaseReference: smooth_s must be > 0 s, got {smooth_s}")
        same = np.flatnonzero(np.diff(time) == 0.0)
        if np.any(rho[same + 1] != rho[same]):
            k = int(same[np.flatnonzero((rho[same + 1] != rho[same]).any(-1))[0]])
            raise ValueError(f"BaseReference: points {k} and {k + 1} share time {time[k]} s but rho differs "
                             f"({rho[k].tolist()} vs {rho[k + 1].tolist()} m): an infinite base speed")
        keep = np.concatenate([np.diff(time) > 0, [True]])
        self.t = time[keep]
        self.x = rho[keep]
        self.h = 0.5 * float(smooth_s)
        dt = np.diff(self.t)
        self.slope = np.diff(self.x, axis=0) / dt[:, None] if len(dt) else np.zeros((0, rho.shape[1]))
        # F(t) = integral of the piecewise-linear interpolant (held constant outside), at the nodes.
        self.F = np.concatenate([np.zeros((1, rho.shape[1])),
                                 np.cumsum(0.5 * (self.x[1:] + self.x[:-1]) * dt[:, None], axis=0)])
        self._tl = self.t.tolist()
        self._xl, self._Fl, self._sl = self.x.tolist(), self.F.tolist(), self.slope.tolist()
        self.moving = np.ptp(self.x, axis=0) > 0 if len(self.t) > 1 else np.zeros(rho.shape[1], bool)

    def _xF_list(self, t: float):
        """Interpolant value (p,) and its integral F (p,) at t, in Python floats (lists: faster
        than numpy for a few bases in a 1 kHz loop)."""
        t0, t1 = self._tl[0], self._tl[-1]
        if t <= t0:
            x = self._xl[0]
            return x, [v * (t - t0) for v in x]
        if t >= t1:
            x = self._xl[-1]
            return x, [F + v * (t - t1) for F, v in zip(self._Fl[-1], x)]
        i = bisect.bisect_right(self._tl, t) - 1
        s = t - self._tl[i]
        x, F, sl = self._xl[i], self._Fl[i], self._sl[i]
        return ([v + g * s for v, g in zip(x, sl)],
                [Fi + v * s + 0.5 * g * s * s for Fi, v, g in zip(F, x, sl)])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(rho (p,) m, rho_dot (p,) m/s) at time t (s)."""
        h = self.h
        xa, Fa = self._xF_list(t - h)
        xb, Fb = self._xF_list(t + h)
        h2 = 2 * h
        return (np.array([(b - a) / h2 for a, b in zip(Fa, Fb)]),
                np.array([(b - a) / h2 for a, b in zip(xa, xb)]))

    def _slope_list(self, t: float) -> list[float]:
        """Slope (p,) m/s of the piecewise-linear interpolant at t (0 outside the samples)."""
        if t <= self._tl[0] or t >= self._tl[-1]:
            return [0.0] * len(self._xl[0])
        return self._sl[bisect.bisect_right(self._tl, t) - 1]

    def acceleration(self, t: float) -> np.ndarray:
        """rho_ddot (p,) m/s^2 at time t (s): the derivative of ``at``'s speed (piecewise constant:
        the speed change across the window, over its width)."""
        h = self.h
        return np.array([(b - a) / (2 * h) for a, b in zip(self._slope_list(t - h), self._slope_list(t + h))])

    def _xF_times(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``_xF_list`` at every time of t (N,): (x (N, p), F (N, p)), the same operations."""
        tl, x, F = self.t, self.x, self.F
        t0, t1 = self._tl[0], self._tl[-1]
        xo = np.empty((len(t), x.shape[1]))
        Fo = np.empty_like(xo)
        lo, hi = t <= t0, t >= t1
        hi &= ~lo
        mid = ~lo & ~hi
        xo[lo], Fo[lo] = x[0], x[0] * (t[lo] - t0)[:, None]
        xo[hi], Fo[hi] = x[-1], F[-1] + x[-1] * (t[hi] - t1)[:, None]
        if mid.any():
            tm = t[mid]
            i = np.searchsorted(tl, tm, side="right") - 1
            s = (tm - tl[i])[:, None]
            xi, Fi, g = x[i], F[i], self.slope[i]
            xo[mid] = xi + g * s
            Fo[mid] = Fi + xi * s + 0.5 * g * s * s
        return xo, Fo

    def at_times(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``at`` at every time of t (N,) s, vectorised: (rho (N, p) m, rho_dot (N, p) m/s), the
        same values as ``at`` per time."""
        t = np.asarray(t, float)
        h = self.h
        xa, Fa = self._xF_times(t - h)
        xb, Fb = self._xF_times(t + h)
        h2 = 2 * h
        return (Fb - Fa) / h2, (xb - xa) / h2

    def acceleration_times(self, t: np.ndarray) -> np.ndarray:
        """``acceleration`` at every time of t (N,) s: (N, p) m/s^2, the same values."""
        t = np.asarray(t, float)
        h = self.h

        def slope(u):
            out = np.zeros((len(u), self.x.shape[1]))
            inside = (u > self._tl[0]) & (u < self._tl[-1])
            if inside.any():
                out[inside] = self.slope[np.searchsorted(self.t, u[inside], side="right") - 1]
            return out

        return (slope(t + h) - slope(t - h)) / (2 * h)


def drive_command(rho_ref: float, rho_dot_ref: float, kp: float, kv: float) -> float:
    """Position-servo ctrl (m) that follows rho_ref(t) without lag: rho_ref + (kv / kp) rho_dot_ref."""
    return rho_ref + (kv / kp) * rho_dot_ref


@dataclass(frozen=True)
class WheelDrive:
    """Drive of a friction-held active base on wheels (``mjcf.PhysicsOptions``, base_hold "friction").

    The drive force (N, along +x, at ground level through the wheels) that tracks rho_ref(t):

        F = H_cables + m (a_ref + kv (rho_dot_ref - rho_dot) + kp (rho_ref - rho)),  |F| <= force_max

    H_cables = sum_i tau_i u_x,i (N) over the base's cables, u_i the unit vector from attachment
    to exit: the horizontal force the ground must give the base to balance its cables at rest, so
    that with m a_ref it is the base's d'Alembert equilibrium H = m a + sum tau u_x and the PD only
    corrects errors (no steady error under a constant cable pull). mass kg; kp s^-2 and kv s^-1
    per unit mass (a critically damped second order at the servo's ``drive_hz``, as the rigid
    hold's position servo: ``from_options``); force_max N, the robot file's drive_force_max.
    The wheels' traction limit mu_f N is physics, not the controller's: the simulator applies it.
    """

    mass: float
    kp: float
    kv: float
    force_max: float = math.inf

    @staticmethod
    def from_options(mass: float, drive_hz: float, damping_ratio: float, force_max: float) -> "WheelDrive":
        w = 2.0 * math.pi * drive_hz
        return WheelDrive(float(mass), w * w, 2.0 * damping_ratio * w, float(force_max))

    def force(self, rho: float, rho_dot: float, rho_ref: float, rho_dot_ref: float, acc_ref: float,
              cable_pull: float) -> float:
        """Drive force (N) for the measured rho (m), rho_dot (m/s), the reference rho_ref (m),
        rho_dot_ref (m/s), acc_ref (m/s^2) and cable_pull = H_cables (N); clamped to force_max."""
        f = cable_pull + self.mass * (acc_ref + self.kv * (rho_dot_ref - rho_dot) + self.kp * (rho_ref - rho))
        return min(max(f, -self.force_max), self.force_max)


# --------------------------------------------------------------------------- controller


@dataclass(frozen=True)
class ControllerConfig:
    """Tension mode, PD gains, optional tension reference (q,) N and tipping margin (fraction,
    ``tension.TIPPING_MARGIN``; 0 = none) for the distribution."""

    mode: Mode = Mode.TIPPING
    gains: PDGains = DEFAULT_GAINS
    tau_ref: tuple[float, ...] | None = None
    tipping_margin: float = TIPPING_MARGIN


class Controller:
    """Computed-torque PD on the platform pose + tension distribution (module doc)."""

    def __init__(self, robot: Robot, config: ControllerConfig = ControllerConfig()):
        self.robot = robot
        self.config = config
        self.mode = Mode(config.mode)
        self.kp = config.gains.kp
        self.kd = config.gains.kd
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()
        self.tau_ref = None if config.tau_ref is None else np.asarray(config.tau_ref, float)
        self.gravity = float(robot.gravity)
        # The compiled scalar path (same result as distribute): the closed form for 4 cables, the
        # active set otherwise (microseconds).
        self.tipping_margin = float(config.tipping_margin)
        self._fast = fast_distributor(robot, self.mode, self.tipping_margin)

    def wrench(self, pose, twist, pose_ref, twist_ref, w_ff, mass: float, inertia: float) -> np.ndarray:
        """Commanded wrench (3,) = w_ff + diag(m, m, I) (Kp e + Kd e'), e = reference - measured."""
        # Element by element in Python floats (the same operations as the numpy expression
        # w_ff + [m, m, I] * (kp * e + kd * (twist_ref - twist)), without 3-vector temporaries).
        p, pr, v, vr, wf = (np.asarray(x, float).tolist() for x in (pose, pose_ref, twist, twist_ref, w_ff))
        kp, kd = self._kp, self._kd
        e0, e1, e2 = pr[0] - p[0], pr[1] - p[1], wrap_angle(pr[2] - p[2])
        a0 = kp[0] * e0 + kd[0] * (vr[0] - v[0])
        a1 = kp[1] * e1 + kd[1] * (vr[1] - v[1])
        a2 = kp[2] * e2 + kd[2] * (vr[2] - v[2])
        return np.array([wf[0] + mass * a0, wf[1] + mass * a1, wf[2] + inertia * a2])

    def tensions(self, rho, pose, w_cmd, base_accel=None) -> TensionSolution:
        """Tensions for w_cmd at the measured configuration and base accelerations base_accel (p,)
        m/s^2 (None: quasi-static); the closest feasible ones if infeasible."""
        return self._fast(rho, pose, w_cmd, self.tau_ref, base_accel)
