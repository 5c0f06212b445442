"""Time law and path samples: platform pose, twist, acceleration, required wrench.

Each straight segment P_a -> P_b of duration T follows p(t) = P_a + s(t / T) (P_b - P_a)
with the quintic rest-to-rest law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5. Points
are sampled at fixed normalised times tau_k (uniform in tau, or uniform in s), so
their positions do not depend on T, while

    velocity     = (P_b - P_a) s'(tau_k) / T          (linear in 1 / T)
    acceleration = (P_b - P_a) s''(tau_k) / T^2       (linear in 1 / T^2)

and the required wrench of the moving mass m (paper Eq. 2, 12; DESIGN.md sign)

    w_k = [m (a_k - g), 0],  g = (0, -gravity)  ->  w_k = c_k + e_k / T^2,
    c_k = m (0, gravity, 0),  e_k = m ((P_b - P_a) s''(tau_k), 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .task import Task


def quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dtau, d2s/dtau2 of the quintic rest-to-rest law at tau (...) in [0, 1]."""
    tau = np.asarray(tau, float)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


def _quintic_inverse(s: np.ndarray) -> np.ndarray:
    """tau (...) with quintic(tau) = s, by bisection (s is increasing on [0, 1])."""
    lo, hi = np.zeros_like(s), np.ones_like(s)
    for _ in range(60):                     # 2^-60: below float resolution on [0, 1]
        mid = 0.5 * (lo + hi)
        below = quintic(mid)[0] < s
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class PathSamples:
    """The task's path points k = 0..K-1 (time independent), shapes in brackets.

    Attributes
    ----------
    pose : [K, 3] (x m, y m, phi rad).
    segment : [K] int, segment index of each point.
    first : [n_seg] int, index of each segment's first point.
    tau : [K] normalised time in [0, 1] within the segment.
    ds, dds : [K] s'(tau), s''(tau) of the time law.
    direction : [K, 2] m, segment vector P_b - P_a.
    mass : [K] kg, moving mass.
    dtau : [K] tau_k - tau_{k-1} within the segment (0 at a segment's first point).
    gravity : float, m/s^2.
    """

    pose: np.ndarray
    segment: np.ndarray
    first: np.ndarray
    tau: np.ndarray
    ds: np.ndarray
    dds: np.ndarray
    direction: np.ndarray
    mass: np.ndarray
    dtau: np.ndarray
    gravity: float

    @property
    def n_points(self) -> int:
        return len(self.tau)

    @property
    def n_segments(self) -> int:
        return len(self.first)

    def points_of(self, seg: int) -> np.ndarray:
        """Indices (n,) of the points of segment ``seg``."""
        return np.flatnonzero(self.segment == seg)

    # Affine forms used by the maps (one configuration's half-spaces, every time).
    def wrench_affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(c [K, 3], e [K, 3]) with w_k = c_k + e_k / T^2 (N, N, N m; T in s)."""
        K = self.n_points
        c = np.zeros((K, 3))
        c[:, 1] = self.mass * self.gravity
        e = np.zeros((K, 3))
        e[:, :2] = (self.mass * self.dds)[:, None] * self.direction
        return c, e

    def twist_affine(self) -> np.ndarray:
        """v [K, 3] with twist_k = v_k / T (m/s, m/s, rad/s; T in s)."""
        v = np.zeros((self.n_points, 3))
        v[:, :2] = self.ds[:, None] * self.direction
        return v


def path_samples(task: Task, gravity: float = 9.81) -> PathSamples:
    """Sample the task's path (see module docstring); gravity in m/s^2."""
    segs, taus = [], []
    for i, s in enumerate(task.segments):
        u = np.linspace(0.0, 1.0, s.n_points)
        taus.append(u if task.sampling == "time" else _quintic_inverse(u))
        segs.append(np.full(s.n_points, i))
    tau = np.concatenate(taus)
    segment = np.concatenate(segs)
    s, ds, dds = quintic(tau)
    start = np.array([task.segments[j].start for j in segment])
    direction = np.array([np.subtract(task.segments[j].end, task.segments[j].start) for j in segment])
    pose = np.concatenate([start + s[:, None] * direction, np.full((len(tau), 1), task.phi)], 1)
    first = np.concatenate([[0], np.cumsum([x.n_points for x in task.segments])[:-1]])
    dtau = np.diff(tau, prepend=0.0)
    dtau[first] = 0.0
    mass = np.array([task.segments[j].mass for j in segment])
    return PathSamples(pose=pose, segment=segment, first=first, tau=tau, ds=ds, dds=dds,
                       direction=direction, mass=mass, dtau=dtau, gravity=float(gravity))


@dataclass(frozen=True)
class Trajectory:
    """Platform trajectory at the path points for given segment times.

    time [K] s (absolute, junction dwell included), pose [K, 3] (m, m, rad),
    velocity [K, 3] (m/s, m/s, rad/s), acceleration [K, 3] (m/s^2, m/s^2, rad/s^2),
    wrench [K, 3] required wrench (N, N, N m), twist [K, 3] (= velocity), dt [K] s
    (time since the previous point; the dwell at a junction, 0 at k = 0).
    """

    time: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    wrench: np.ndarray
    twist: np.ndarray
    dt: np.ndarray


def segment_time_per_point(samples: PathSamples, times) -> np.ndarray:
    """T_k [K] s: the duration of the segment that holds point k."""
    times = np.asarray(times, float)
    if times.shape != (samples.n_segments,):
        raise ValueError(f"times: expected {samples.n_segments} segment times in s, got {times.tolist()}")
    if not np.all(times > 0):
        raise ValueError(f"times: segment times must be > 0 s, got {times.tolist()}")
    return times[samples.segment]


def trajectory(samples: PathSamples, times, dwell: float = 0.0) -> Trajectory:
    """Platform trajectory for segment times ``times`` (n_seg,) in s and junction dwell (s)."""
    T = segment_time_per_point(samples, times)
    dt = samples.dtau * T
    dt[samples.first[1:]] = dwell
    c, e = samples.wrench_affine()
    v = samples.twist_affine() / T[:, None]
    acc = np.zeros_like(v)
    acc[:, :2] = samples.dds[:, None] * samples.direction / T[:, None] ** 2
    return Trajectory(time=np.cumsum(dt), pose=samples.pose.copy(), velocity=v, acceleration=acc,
                      wrench=c + e / T[:, None] ** 2, twist=v, dt=dt)
