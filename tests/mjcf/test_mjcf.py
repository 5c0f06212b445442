"""The MuJoCo model is the same robot as the analytic model, measured.

Analytic side: mcdpr_sim.analytic.geometry / statics. Simulated side: mcdpr_sim.mjcf (built
from the robot description only). Tension distributions are found here, test-side
(scipy linprog), never by the simulator.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
import scipy.optimize as so
from scipy.linalg import null_space

from mcdpr_sim import mjcf
from mcdpr_sim.analytic import geometry, statics
from mcdpr_sim.robot import default_robot

ROBOTS = mjcf.MODEL_ROBOTS


@dataclasses.dataclass(frozen=True)
class Tol:
    """Tolerances, each with its reason."""

    #: Tendon length and W: both are the same closed-form geometry evaluated in
    #: double precision (MuJoCo: site positions through body frames), O(1) numbers.
    kinematics: float = 1e-9
    #: Foot normal forces vs analytic ground reactions, as a fraction of the base
    #: weight (the issue's requirement). Measured: about 1e-6 of the weight.
    foot_force: float = 1e-3
    #: Sim-side tipping moments at the exact configuration: same geometry, as above,
    #: relative to the base weight moment.
    moment_exact: float = 1e-9
    #: Tipping onset error vs the analytic limit, relative to the base weight moment
    #: about the pivot (issue aim: 1 %). Measured about 0.007 %; the bound leaves room
    #: for the bisection resolution and the 1 s hold.
    onset: float = 1e-3
    #: Margin, fraction of the weight moment, by which a base held below its limit
    #: must not lift and above it must lift (10x the onset tolerance).
    onset_margin: float = 1e-2


TOL = Tol()


def robot_named(name):
    return mjcf.committed_robot(name)[0]


def weight_moment(robot):
    """Weight moment of each base about its extreme contacts (p, 2) in N m (>0)."""
    a = robot.arrays
    return a.base_mass[:, None] * a.gravity * np.abs(a.cog_local[:, [0]] - a.contact_x)


def hold_tensions(robot, rho, pose):
    """A feasible distribution with W tau = -platform weight wrench, tau in limits, bases standing.

    Midpoint of the min-sum and max-sum vertices of the LP (both feasible, so is the
    midpoint; it stays off the bounds). None when infeasible.
    """
    W = geometry.wrench_matrix(robot, rho, pose)
    w = np.array([0.0, robot.platform.mass * robot.gravity, 0.0])   # W tau + m g = 0, g = (0, -9.81)
    ths = statics.tipping_halfspaces(robot, rho, pose)
    a = robot.arrays
    sol = []
    for sign in (1.0, -1.0):
        res = so.linprog(sign * np.ones(robot.n_cables), A_eq=W, b_eq=w, A_ub=ths.G, b_ub=ths.h,
                         bounds=list(zip(a.tau_min, a.tau_max)), method="highs")
        if res.status != 0:
            return None
        sol.append(res.x)
    return 0.5 * (sol[0] + sol[1])


def random_configurations(robot, rng, n, *, min_length=0.05):
    """n seeded (rho, pose) the generator accepts, cables >= min_length (away from singular)."""
    out = []
    a = robot.arrays
    while len(out) < n:
        rho = rng.uniform(a.rho_min, a.rho_max)
        pose = mjcf.default_pose(robot, rho) + rng.uniform([-0.3, -0.5, -0.3], [0.3, 0.4, 0.3])
        try:
            mjcf.validate_configuration(robot, rho, pose)
        except mjcf.ModelBuildError:
            continue
        if geometry.cable_lengths(robot, rho, pose).min() < min_length:
            continue
        out.append((rho, pose))
    return out


def warnings_of(data):
    return {mujoco.mjtWarning(i).name: int(data.warning[i].number) for i in range(len(data.warning))
            if data.warning[i].number}


# --------------------------------------------------------------------------- structure


@pytest.mark.parametrize("name", ROBOTS)
def test_counts_pinned_and_every_element_named(name):
    robot = robot_named(name)
    m = mjcf.build_model(robot)
    p, q = robot.n_bases, robot.n_cables
    n_active = sum(b.is_active for b in robot.bases)
    n_feet = sum(len(b.contacts) for b in robot.bases)
    n_exits = sum(len(b.exits) for b in robot.bases)
    assert (m.nbody, m.njnt, m.nq, m.nv) == (1 + p + 1, 3 * (p + 1), 3 * (p + 1), 3 * (p + 1))
    assert (m.ntendon, m.nu, m.neq, m.nkey) == (q, q + n_active, p, 1)
    assert m.ngeom == 1 + n_feet + 2 * p + 1          # floor, feet, chassis + mast per base, plate
    assert m.nsite == n_exits + len(robot.platform.attachments)
    assert (m.ncam, m.nlight) == (2, 1)
    if name == "planar_fastkit":                       # the paper robot, pinned in numbers
        assert (m.nbody, m.njnt, m.ntendon, m.nu, m.neq, m.ngeom, m.nsite) == (4, 9, 4, 5, 2, 10, 8)
    kinds = {"body": (m.nbody, mujoco.mjtObj.mjOBJ_BODY), "joint": (m.njnt, mujoco.mjtObj.mjOBJ_JOINT),
             "geom": (m.ngeom, mujoco.mjtObj.mjOBJ_GEOM), "site": (m.nsite, mujoco.mjtObj.mjOBJ_SITE),
             "tendon": (m.ntendon, mujoco.mjtObj.mjOBJ_TENDON),
             "actuator": (m.nu, mujoco.mjtObj.mjOBJ_ACTUATOR), "equality": (m.neq, mujoco.mjtObj.mjOBJ_EQUALITY),
             "camera": (m.ncam, mujoco.mjtObj.mjOBJ_CAMERA), "light": (m.nlight, mujoco.mjtObj.mjOBJ_LIGHT),
             "key": (m.nkey, mujoco.mjtObj.mjOBJ_KEY), "material": (m.nmat, mujoco.mjtObj.mjOBJ_MATERIAL),
             "texture": (m.ntex, mujoco.mjtObj.mjOBJ_TEXTURE)}
    for kind, (n, obj) in kinds.items():
        names = [mujoco.mj_id2name(m, obj, i) for i in range(1 if kind == "body" else 0, n)]
        assert all(names), f"unnamed {kind}: {names}"
        assert len(set(names)) == len(names), f"duplicate {kind} names: {names}"
    idx = mjcf.model_index(m, robot)                  # every helper name resolves
    assert len(idx.tendon) == q and idx.platform_body > 0 and idx.floor_geom >= 0
    for cam in mjcf.CAMERAS:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, cam) >= 0


@pytest.mark.parametrize("name", ROBOTS)
def test_steps_with_deterministic_controls_without_warnings(name):
    robot = robot_named(name)
    m = mjcf.build_model(robot)
    idx = mjcf.model_index(m, robot)
    rho, pose = robot.default_rho(), mjcf.default_pose(robot)
    tau = hold_tensions(robot, rho, pose)
    assert tau is not None, "the initial configuration of every committed robot must be holdable"

    def run():
        d = mjcf.make_data(m)
        trace = []
        for k in range(400):
            t = k * m.opt.timestep
            d.ctrl[idx.tension_actuator] = tau * (1.0 + 0.05 * math.sin(2 * math.pi * 2.0 * t))
            for j, b in enumerate(robot.bases):
                if b.is_active:
                    d.ctrl[idx.drive_actuator[j]] = b.rho + 0.01 * math.sin(2 * math.pi * 1.0 * t)
            mujoco.mj_step(m, d)
            trace.append(d.qpos.copy())
        return d, np.array(trace)

    d1, tr1 = run()
    d2, tr2 = run()
    assert warnings_of(d1) == {}
    assert np.all(np.isfinite(tr1))
    assert np.array_equal(tr1, tr2)                   # deterministic: bit-identical reruns


# --------------------------------------------------------------------------- kinematics


@pytest.mark.parametrize("name", ROBOTS)
def test_tendon_lengths_and_jacobian_match_analytic(name):
    robot = robot_named(name)
    m = mjcf.build_model(robot)
    d = mjcf.make_data(m)
    idx = mjcf.model_index(m, robot)
    rng = np.random.default_rng(3)
    worst_len = worst_W = 0.0
    for rho, pose in random_configurations(robot, rng, 40):
        mjcf.set_configuration(m, d, idx, rho, pose)
        L = geometry.cable_lengths(robot, rho, pose)
        W = geometry.wrench_matrix(robot, rho, pose)
        worst_len = max(worst_len, np.abs(mjcf.tendon_lengths(d, idx) - L).max())
        worst_W = max(worst_W, np.abs(mjcf.wrench_matrix(m, d, idx) - W).max())
        # The sim's own tipping moments (MuJoCo positions, masses, motor forces) = Eq. 7.
        tau = rng.uniform(0.0, robot.arrays.tau_max)
        d.ctrl[idx.tension_actuator] = tau
        mujoco.mj_forward(m, d)
        ml, mr = statics.tipping_moments(robot, rho, pose, tau)
        sl, sr = mjcf.tipping_moments(m, d, idx)
        scale = weight_moment(robot).max()
        assert np.allclose(sl, ml, atol=TOL.moment_exact * scale, rtol=0)
        assert np.allclose(sr, mr, atol=TOL.moment_exact * scale, rtol=0)
    assert worst_len < TOL.kinematics, worst_len
    assert worst_W < TOL.kinematics, worst_W


# --------------------------------------------------------------------------- statics


def hold_drift_bound(robot, model, rho, pose, tau, T):
    """Bound (m, rad) on the platform drift while held for T s by exact analytic tensions.

    The tensions balance the platform exactly at the nominal geometry; it moves only
    because the soft holds of the bases (foot contacts, brakes) settle. A MuJoCo
    soft constraint with time constant tc (= 4 dt here), damping ratio z and
    impedance d rests at the violation r_ss = (1 - d) a0 / (d k) with
    k = d / (d_max tc z)^2, a0 the acceleration it cancels, at most
    3 (m_b g + sum tau_b) / m_b at a foot (3: the rotational share of the inverse
    inertia at the foot, < 1.5 for these bases, doubled). Differential sink of the two
    feet tilts the base: exits move by up to r_ss (1 + h_exit / half-span). The
    platform follows its exits with a gain below 10 (cable length over platform
    size), and an unstable mode of the constant-tension equilibrium (rate lam from
    the analytic stiffness) can amplify the offset by cosh(lam T).
    """
    o = mjcf.DEFAULT_OPTIONS
    tc, z = o.foot_solref
    dmin, dmax = o.foot_solimp[:2]
    assert tc == pytest.approx(4 * model.opt.timestep)
    a = robot.arrays
    r_max = 0.0
    for j in range(robot.n_bases):
        sel = a.cable_base == j
        a0 = 3.0 * (a.base_mass[j] * a.gravity + tau[sel].sum()) / a.base_mass[j]
        d = dmin                                  # violation << solimp width: d(r) = dmin
        r_ss = (1 - d) * a0 * (dmax * tc * z) ** 2 / d ** 2
        halfspan = 0.5 * (a.contact_x[j, 1] - a.contact_x[j, 0])
        r_max = max(r_max, r_ss * (1 + a.exit_local[sel, 1].max() / halfspan))
    # Linearised platform dynamics under constant tensions: M x'' = -K x.
    h = 1e-6
    K = np.zeros((3, 3))
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = h
        K[:, k] = -(geometry.wrench_matrix(robot, rho, pose + dp) @ tau
                    - geometry.wrench_matrix(robot, rho, pose - dp) @ tau) / (2 * h)
    Minv = np.diag(1 / np.array([robot.platform.mass, robot.platform.mass, robot.platform.inertia]))
    ev = np.linalg.eigvals(Minv @ K).real
    lam = math.sqrt(max(0.0, -ev.min()))
    half = np.abs(a.attach_local).max()
    dx = 10.0 * r_max * math.cosh(lam * T)
    return dx, dx / half


HOLD_T = 0.1   # s: 100 steps; long enough to settle the contacts (tc = 4 ms), short against
               # the unstable mode of an open-loop constant-tension hold (e-folding >= 39 ms)


@pytest.mark.parametrize("name", ROBOTS)
def test_held_platform_stays_and_foot_forces_match_ground_reactions(name):
    robot = robot_named(name)
    rng = np.random.default_rng(11)
    cases = [(robot.default_rho(), mjcf.default_pose(robot))]
    for rho, pose in random_configurations(robot, rng, 40, min_length=0.2):
        if hold_tensions(robot, rho, pose) is not None:
            cases.append((rho, pose))
        if len(cases) == 4:
            break
    assert len(cases) == 4, "not enough holdable configurations sampled"
    weight = robot.arrays.base_mass * robot.gravity
    d_span = robot.arrays.contact_x[:, 1] - robot.arrays.contact_x[:, 0]
    for rho, pose in cases:
        tau = hold_tensions(robot, rho, pose)
        m = mjcf.build_model(robot, rho, pose)
        d = mjcf.make_data(m)
        idx = mjcf.model_index(m, robot)
        for j in range(robot.n_bases):
            mjcf.set_brake(m, d, idx, j, True)       # park the active base too: a static test
        d.ctrl[idx.tension_actuator] = tau
        for _ in range(round(HOLD_T / m.opt.timestep)):
            mujoco.mj_step(m, d)
        assert warnings_of(d) == {}
        dx, dphi = hold_drift_bound(robot, m, rho, pose, tau, HOLD_T)
        drift = mjcf.platform_pose(d, idx) - pose
        assert np.abs(drift[:2]).max() < dx, (drift, dx)
        assert abs(drift[2]) < dphi, (drift, dphi)
        gr = statics.ground_reactions(robot, rho, pose, tau)
        nl, nr = mjcf.base_normal_forces(m, d, idx)
        assert np.all(np.abs(nl - gr.normal_left) < TOL.foot_force * weight), (nl, gr.normal_left)
        assert np.all(np.abs(nr - gr.normal_right) < TOL.foot_force * weight), (nr, gr.normal_right)
        # Tipping moments (Eq. 7): the sim's own, and those its contact forces imply.
        ml, mr = statics.tipping_moments(robot, rho, pose, tau)
        sl, sr = mjcf.tipping_moments(m, d, idx)
        tol = TOL.foot_force * weight * d_span
        assert np.all(np.abs(sl - ml) < tol) and np.all(np.abs(sr - mr) < tol)
        assert np.all(np.abs(-nr * d_span - ml) < tol) and np.all(np.abs(nl * d_span - mr) < tol)


# --------------------------------------------------------------------------- tipping

LIFT_CLEARANCE = 1e-4   # m: 100x the rest penetration (~1e-6 m), far below a real tip
LIFT_PERSIST = 20       # steps (20 ms) the clearance must last: never trust one step
ONSET_HOLD_T = 1.0      # s per trial: an excess of 0.01 % of the weight moment lifts
                        # a light base well past LIFT_CLEARANCE within it


def internal_force_ramp(robot, rho, pose):
    """tau(lam) = tau0 + lam k holds the platform for every lam (k spans ker W).

    Returns tau0, k, the analytic lam* where the first base tipping constraint
    binds, its row in the tipping half-spaces, and d(margin)/d(lam) of that row.
    """
    W = geometry.wrench_matrix(robot, rho, pose)
    tau0 = np.linalg.pinv(W) @ np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    k = null_space(W)[:, 0]
    k = k if k.sum() > 0 else -k                     # lam up = more internal tension
    ths = statics.tipping_halfspaces(robot, rho, pose)
    Gk, slack = ths.G @ k, ths.h - ths.G @ tau0
    lam = np.where(Gk > 1e-12, slack / np.where(Gk > 1e-12, Gk, 1.0), np.inf)
    row = int(np.argmin(lam))
    return tau0, k, float(lam[row]), row, float(Gk[row])


def foot_lifts(m, d, idx, tau, foot, base, pivot_right):
    """Hold tensions tau for ONSET_HOLD_T; True once the foot stays clear LIFT_PERSIST steps
    with the base tilted the predicted way (about the right contact: clockwise)."""
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.eq_active[idx.brake_equality] = 1
    d.ctrl[idx.tension_actuator] = tau
    run = 0
    for _ in range(round(ONSET_HOLD_T / m.opt.timestep)):
        mujoco.mj_step(m, d)
        gap = mujoco.mj_geomDistance(m, d, int(idx.foot_geom[foot]), idx.floor_geom, 1.0, None)
        tilt = d.qpos[idx.base_qpos[base, 2]]
        run = run + 1 if gap > LIFT_CLEARANCE and (tilt < 0) == pivot_right else 0
        if run >= LIFT_PERSIST:
            return True
    return False


ONSET_CASES = [("light_bases", (0.15, -0.3, 0.05), 0), ("light_bases", (-0.2, 0.1, -0.05), 1),
               ("asymmetric", (0.1, -0.2, 0.0), 0)]


@pytest.mark.parametrize("name,offset,tipping_base", ONSET_CASES)
def test_base_lifts_beyond_analytic_tipping_limit_not_below(name, offset, tipping_base, record_property):
    robot = robot_named(name)
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho) + np.array(offset)
    tau0, k, lam_star, row, dmargin = internal_force_ramp(robot, rho, pose)
    j, pivot_right = row // 2, row % 2 == 1
    assert j == tipping_base
    a = robot.arrays
    tau_star = tau0 + lam_star * k
    assert np.all(tau_star >= a.tau_min) and np.all(tau_star <= a.tau_max), "tipping must bind within limits"
    m = mjcf.build_model(robot, rho, pose)
    d = mjcf.make_data(m)
    idx = mjcf.model_index(m, robot)
    foot = idx.foot_left[j] if pivot_right else idx.foot_right[j]
    Mw = weight_moment(robot)[j, 1 if pivot_right else 0]
    dlam = Mw / dmargin                               # lam step that moves the margin by Mw
    below = tau0 + (lam_star - TOL.onset_margin * dlam) * k
    above = tau0 + (lam_star + TOL.onset_margin * dlam) * k
    assert not foot_lifts(m, d, idx, below, foot, j, pivot_right)
    assert foot_lifts(m, d, idx, above, foot, j, pivot_right)
    # Bisection for the simulated onset (resolution 0.02 / 2^12 of the weight moment).
    lo, hi = lam_star - TOL.onset_margin * dlam, lam_star + TOL.onset_margin * dlam
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if foot_lifts(m, d, idx, tau0 + mid * k, foot, j, pivot_right) else (mid, hi)
    err = (0.5 * (lo + hi) - lam_star) / dlam         # fraction of the weight moment
    tb = a.cable_base == j
    err_tension = (0.5 * (lo + hi) - lam_star) * np.linalg.norm(k[tb]) / np.linalg.norm(tau_star[tb])
    record_property("onset_error_weight_moment", float(err))
    record_property("onset_error_tension", float(err_tension))
    print(f"\n{name} base {robot.bases[j].name}: onset error {100 * err:+.4f} % of the weight moment, "
          f"{100 * err_tension:+.4f} % of the base's cable tensions")
    assert abs(err) < TOL.onset


# --------------------------------------------------------------------------- bad input


def test_platform_wider_than_exit_gap_is_refused():
    robot = default_robot()
    wide = dataclasses.replace(robot.platform, attachments={k: (3 * x, y) for k, (x, y)
                                                            in robot.platform.attachments.items()})
    bad = dataclasses.replace(robot, platform=wide)
    with pytest.raises(mjcf.ModelBuildError, match=r"platform\.attachments: .*cannot hang between its exits"):
        mjcf.build_spec(bad)


def test_platform_outside_exits_is_refused():
    robot = default_robot()
    with pytest.raises(mjcf.ModelBuildError, match=r"pose: .*cannot hang between its exits"):
        mjcf.build_spec(robot, pose=np.array([-0.5, 1.0, 0.0]))
    with pytest.raises(mjcf.ModelBuildError, match=r"pose: .*between the ground and the highest exit"):
        mjcf.build_spec(robot, pose=np.array([0.55, 2.5, 0.0]))


def test_overlapping_bases_are_refused():
    robot = default_robot()
    # Allowed active range reaching into the passive base.
    b2 = dataclasses.replace(robot.bases[1], rho_min=0.5)
    bad = dataclasses.replace(robot, bases=(robot.bases[0], b2))
    with pytest.raises(mjcf.ModelBuildError, match=r"bases\[1\]\.rho_min: .*overlap"):
        mjcf.build_spec(bad, rho=np.array([0.0, 1.1]))
    with pytest.raises(mjcf.ModelBuildError, match=r"rho: .*overlap"):
        mjcf.build_spec(bad, rho=np.array([0.0, 0.6]))


def test_zero_length_cable_is_refused():
    robot = default_robot()
    # Put platform corner 'upper_left' exactly on mb1's lower exit (0.35, 0.75).
    pose = np.array([0.35 + 0.15, 0.75 - 0.10, 0.0])
    with pytest.raises(mjcf.ModelBuildError, match=r"cables\[1\]: cable 'c21' has length"):
        mjcf.build_spec(robot, pose=pose)


def test_bad_shapes_and_bounds_are_refused():
    robot = default_robot()
    with pytest.raises(mjcf.ModelBuildError, match=r"^rho: "):
        mjcf.build_spec(robot, rho=np.array([0.0]))
    with pytest.raises(mjcf.ModelBuildError, match=r"^rho\[1\]: .*outside"):
        mjcf.build_spec(robot, rho=np.array([0.0, 5.0]))
    with pytest.raises(mjcf.ModelBuildError, match=r"^pose: "):
        mjcf.build_spec(robot, pose=np.array([0.5, np.nan, 0.0]))
    assert issubclass(mjcf.ModelBuildError, ValueError)


def test_contact_options_scenario_runs(capsys):
    """Smoke run of the measurement script quoted in PhysicsOptions (about 3 s)."""
    import runpy
    from pathlib import Path
    runpy.run_path(str(Path(__file__).resolve().parents[2] / "scenarios" / "mjcf_contact_options.py"),
                   run_name="__main__")
    out = capsys.readouterr().out
    assert out.count("tipping onset error") == 4 and "nan" not in out
