"""Measure the contact/solver options of the MJCF generator against the analytic model.

For each option set: foot normal forces vs analytic ground reactions while the
platform is held by analytic tensions (max error, % of the base weight), the
platform drift over the hold, and the tipping-onset error (bisection on the
internal cable force, % of the base weight moment). The chosen set is
``mjcf.DEFAULT_OPTIONS``; the numbers are quoted in ``mjcf.PhysicsOptions``.

Run: ``python scenarios/mjcf_contact_options.py``
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from test_mjcf import foot_lifts, hold_tensions, internal_force_ramp, random_configurations, weight_moment  # noqa: E402

from mcdpr_sim import mjcf
from mcdpr_sim.analytic import statics  # noqa: E402

# --- knobs
ROBOTS = ("planar_fastkit", "light_bases", "asymmetric")
N_CASES = 3            # hold configurations per robot
HOLD_T = 0.1           # s
BISECT = 12            # bisection steps for the onset
ONSET_CASES = (("light_bases", (0.15, -0.3, 0.05)), ("asymmetric", (0.1, -0.2, 0.0)))
O = mjcf.DEFAULT_OPTIONS
VARIANTS = {
    "chosen (frictionless spheres, solref 4 ms, solimp 0.99)": O,
    "solimp MuJoCo default (0.9 0.95)": dataclasses.replace(O, foot_solimp=(0.9, 0.95, 0.001, 0.5, 2.0),
                                                             brake_solimp=(0.9, 0.95, 0.001, 0.5, 2.0)),
    "friction 0.8, elliptic, impratio 100": dataclasses.replace(O, foot_condim=3, foot_friction=0.8),
    "friction 0.8, pyramidal, impratio 1, solref 20 ms (MuJoCo defaults)": dataclasses.replace(
        O, foot_condim=3, foot_friction=0.8, cone=int(mujoco.mjtCone.mjCONE_PYRAMIDAL), impratio=1.0,
        foot_solref=(0.02, 1.0), foot_solimp=(0.9, 0.95, 0.001, 0.5, 2.0)),
}


def hold_errors(robot, options, rng):
    worst_f = worst_drift = 0.0
    weight = robot.arrays.base_mass * robot.gravity
    cases = [(robot.default_rho(), mjcf.default_pose(robot))]
    cases += [c for c in random_configurations(robot, rng, 30, min_length=0.2)
              if hold_tensions(robot, *c) is not None][:N_CASES - 1]
    for rho, pose in cases:
        tau = hold_tensions(robot, rho, pose)
        m = mjcf.build_model(robot, rho, pose, options=options)
        d = mjcf.make_data(m)
        idx = mjcf.model_index(m, robot)
        d.eq_active[idx.brake_equality] = 1
        d.ctrl[idx.tension_actuator] = tau
        for _ in range(round(HOLD_T / m.opt.timestep)):
            mujoco.mj_step(m, d)
        gr = statics.ground_reactions(robot, rho, pose, tau)
        nl, nr = mjcf.base_normal_forces(m, d, idx)
        worst_f = max(worst_f, (np.abs(nl - gr.normal_left) / weight).max(),
                      (np.abs(nr - gr.normal_right) / weight).max())
        worst_drift = max(worst_drift, np.abs(mjcf.platform_pose(d, idx)[:2] - pose[:2]).max())
    return worst_f, worst_drift


def onset_error(robot, offset, options):
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho) + np.array(offset)
    tau0, k, lam, row, dmargin = internal_force_ramp(robot, rho, pose)
    j, pivot_right = row // 2, row % 2 == 1
    m = mjcf.build_model(robot, rho, pose, options=options)
    d = mjcf.make_data(m)
    idx = mjcf.model_index(m, robot)
    foot = idx.foot_left[j] if pivot_right else idx.foot_right[j]
    dlam = weight_moment(robot)[j, 1 if pivot_right else 0] / dmargin
    lo, hi = lam - 0.05 * dlam, lam + 0.05 * dlam
    if foot_lifts(m, d, idx, tau0 + lo * k, foot, j, pivot_right) or \
            not foot_lifts(m, d, idx, tau0 + hi * k, foot, j, pivot_right):
        return float("nan")                       # onset outside +-5 %
    for _ in range(BISECT):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if foot_lifts(m, d, idx, tau0 + mid * k, foot, j, pivot_right) else (mid, hi)
    return (0.5 * (lo + hi) - lam) / dlam


def main():
    for label, opt in VARIANTS.items():
        rng = np.random.default_rng(5)
        f, dr = zip(*(hold_errors(mjcf.committed_robot(n)[0], opt, rng) for n in ROBOTS))
        on = [onset_error(mjcf.committed_robot(n)[0], off, opt) for n, off in ONSET_CASES]
        print(f"{label}:\n  foot force error {100 * max(f):.2e} % of base weight, platform drift "
              f"{max(dr):.2e} m, tipping onset error {', '.join(f'{100 * e:+.4f} %' for e in on)}")


if __name__ == "__main__":
    main()
