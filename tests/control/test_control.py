"""Controller: gains, feedforward sign, references (exactness, C1, speed bound), fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcdpr_sim.control.controller import (
    BaseReference,
    Controller,
    ControllerConfig,
    PDGains,
    PoseReference,
    drive_command,
    required_wrench,
    wrap_angle,
)
from mcdpr_sim.control.tension import Mode, Status
from mcdpr_sim.robot import default_robot
from planners.task import default_task
from planners.trajectory import path_samples, quintic, trajectory


def test_gains_from_bandwidth():
    g = PDGains()
    w = 2 * math.pi * 3.0
    np.testing.assert_allclose(g.kp, [w * w] * 3)
    np.testing.assert_allclose(g.kd, [2 * w] * 3)
    # The values quoted in the module docstring.
    assert round(float(g.kp[0]), 1) == 355.3 and round(float(g.kd[0]), 2) == 37.70
    g2 = PDGains(bandwidth_hz=1.0, rotation_bandwidth_hz=2.0, damping_ratio=0.5)
    np.testing.assert_allclose(g2.kd, [2 * math.pi, 2 * math.pi, 4 * math.pi])  # 2 zeta omega = omega


def test_required_wrench_sign_and_plan_agreement():
    # At rest the cables carry the weight upwards (DESIGN.md: w = [m (a - g), 0], g = (0, -9.81)).
    np.testing.assert_allclose(required_wrench(2.0, 0.1, np.zeros(3), 9.81), [0.0, 19.62, 0.0])
    np.testing.assert_allclose(required_wrench(1.0, 0.5, np.array([1.0, -9.81, 2.0]), 9.81), [1.0, 0.0, 1.0])
    # The feedforward built from the reference equals the planner's required wrench at its points.
    task = default_task()
    s = path_samples(task)
    tr = trajectory(s, (6.0, 2.0), 0.0)
    ref = PoseReference(tr.time, tr.pose, tr.velocity, tr.acceleration, s.mass)
    for k in range(1, s.n_points - 1, 7):
        if tr.time[k] == tr.time[k + 1]:
            continue
        p, v, a, kk, m = ref.at(float(tr.time[k]))
        np.testing.assert_allclose(required_wrench(m, 0.0, a, 9.81)[:2], tr.wrench[k, :2], atol=1e-9)


def test_pose_reference_reproduces_the_quintic_law_between_points():
    """Quintic Hermite on sub-intervals of a quintic is exact: compare with the closed-form law."""
    task = default_task()
    s = path_samples(task)
    times = (6.0, 2.0)
    tr = trajectory(s, times, 0.0)
    ref = PoseReference(tr.time, tr.pose, tr.velocity, tr.acceleration, s.mass)
    rng = np.random.default_rng(3)
    seg = task.segments
    for t in rng.uniform(0.0, sum(times), 200):
        i = 0 if t < times[0] else 1
        T = times[i]
        tau = (t - (0.0 if i == 0 else times[0])) / T
        sv, ds, dds = quintic(tau)
        d = np.subtract(seg[i].end, seg[i].start)
        p, v, a, k, m = ref.at(float(t))
        np.testing.assert_allclose(p[:2], np.add(seg[i].start, sv * d), atol=1e-10)
        np.testing.assert_allclose(v[:2], ds * d / T, atol=1e-9)
        np.testing.assert_allclose(a[:2], dds * d / T ** 2, atol=1e-8)
        assert m == seg[i].mass
    # Before the start and after the end: the end poses at rest.
    p, v, a, k, m = ref.at(-1.0)
    np.testing.assert_allclose(p, tr.pose[0]) and np.testing.assert_allclose(v, 0)
    p, v, a, k, m = ref.at(100.0)
    np.testing.assert_allclose(p, tr.pose[-1])
    assert k == s.n_points - 1 and np.all(a == 0)


def _random_plan(rng, n, v_max):
    dt = rng.choice([0.0, 0.02, 0.05, 0.16], n - 1, p=[0.05, 0.3, 0.3, 0.35])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    step = rng.uniform(-1, 1, n - 1) * v_max * dt * rng.choice([0.0, 1.0], n - 1)
    step = np.where(rng.uniform(size=n - 1) < 0.3, np.sign(step) * v_max * dt, step)    # at the bound
    rho = 2.0 + np.concatenate([[0.0], np.cumsum(step)])
    return t, np.stack([np.zeros(n), rho], -1)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0.02, 0.05, 0.1, 0.3]))
def test_base_reference_is_c1_and_within_the_speed_bound(seed, width):
    rng = np.random.default_rng(seed)
    v_max = 0.2
    t, rho = _random_plan(rng, 40, v_max)
    ref = BaseReference(t, rho, width)
    ts = np.linspace(-0.5, t[-1] + 0.5, 1501)
    x = np.array([ref.at(float(tt))[0] for tt in ts])
    v = np.array([ref.at(float(tt))[1] for tt in ts])
    # Speed bound (never above the plan's largest secant speed <= v_max).
    assert np.abs(v).max() <= v_max * (1 + 1e-9)
    # The speed is the derivative of the position: the trapezoid of v matches the difference of x
    # up to the trapezoid error at a kink of v (acceleration change <= 4 v_max / width).
    h = float(np.diff(ts).max())
    np.testing.assert_allclose(np.diff(x, axis=0), 0.5 * (v[1:] + v[:-1]) * np.diff(ts)[:, None],
                               atol=4 * v_max / width * h * h / 4)
    # C1: the speed is Lipschitz with constant 2 v_max / width (no jumps).
    assert np.abs(np.diff(v, axis=0)).max() <= 2 * v_max / width * np.diff(ts).max() * (1 + 1e-6) + 1e-12
    # Passive base: constant.
    assert np.all(x[:, 0] == 0.0) and np.all(v[:, 0] == 0.0)
    # At the points: within |delta v| width / 8 (corner cutting), exact where the speed is steady.
    keep = np.concatenate([np.diff(t) > 0, [True]])
    tk, xk = t[keep], rho[keep, 1]
    sl = np.concatenate([[0.0], np.diff(xk) / np.diff(tk), [0.0]])
    for i in range(len(tk)):
        if (i > 0 and tk[i] - tk[i - 1] < width / 2) or (i + 1 < len(tk) and tk[i + 1] - tk[i] < width / 2):
            continue                      # neighbouring corners overlap: the bound is per isolated corner
        dev = abs(ref.at(float(tk[i]))[0][1] - xk[i])
        assert dev <= abs(sl[i + 1] - sl[i]) * width / 8 + 1e-12


def test_base_reference_refuses_infinite_speed():
    with pytest.raises(ValueError, match="infinite base speed"):
        BaseReference([0.0, 1.0, 1.0], [[0.0, 1.1], [0.0, 1.2], [0.0, 1.3]])


def test_drive_command_and_wrap():
    assert drive_command(2.0, 0.1, 100.0, 10.0) == pytest.approx(2.01)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_controller_feedback_direction_and_fallback():
    robot = default_robot()
    ctl = Controller(robot, ControllerConfig())
    ref = np.array([1.0, 1.0, 0.0])
    w_ff = required_wrench(1.0, 0.0108, np.zeros(3), 9.81)
    # On the reference: the feedforward; below it: more upward force (Kp m e).
    np.testing.assert_allclose(ctl.wrench(ref.copy(), np.zeros(3), ref, np.zeros(3), w_ff, 1.0, 0.0108), w_ff)
    w = ctl.wrench(ref - [0.0, 0.001, 0.0], np.zeros(3), ref, np.zeros(3), w_ff, 1.0, 0.0108)
    assert w[1] - w_ff[1] == pytest.approx(ctl.kp[1] * 0.001)
    rho = np.array([0.0, 2.0])
    sol = ctl.tensions(rho, ref, w_ff)
    assert sol.status == Status.FEASIBLE and sol.residual < 1e-9
    # An impossible request: the closest feasible tensions, within the limits, status says so.
    bad = ctl.tensions(rho, ref, np.array([0.0, 500.0, 0.0]))
    assert bad.status == Status.INFEASIBLE
    assert np.all(bad.tau >= -1e-9) and np.all(bad.tau <= 45.0 + 1e-9)
    assert {"c11 upper", "c21 upper", "c12 upper", "c22 upper"} & set(bad.active)
    classic = Controller(robot, ControllerConfig(mode=Mode.CLASSIC))
    assert classic.mode is Mode.CLASSIC
