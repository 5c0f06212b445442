"""Available Twist Set and twist margin nu: sampled joint velocities, LP, exactness."""

import numpy as np
from scipy.optimize import linprog
from support import sample_configs

from mcdpr_sim.analytic.ats import ats, cable_rates, kinematic_matrices, twist_margin
from mcdpr_sim.analytic.aws import Status
from mcdpr_sim.robot import default_robot


def _twist_feasible(robot, rho, pose, t):
    """LP over the active base speed: |ldot| <= speed_max and |rho_dot| <= bound (independent of ats.py)."""
    A, B = kinematic_matrices(robot, rho, pose)
    j = robot.active_base
    s = robot.arrays.speed_max
    # ldot = B[:, j] v - A t, with v the active base speed.
    col = B[:, j]
    base = -A @ t
    res = linprog([0.0], A_ub=np.concatenate([col[:, None], -col[:, None]]), b_ub=np.concatenate([s - base, s + base]),
                  bounds=[(-robot.arrays.rho_dot_max[j], robot.arrays.rho_dot_max[j])], method="highs")
    return res.status == 0


def test_twists_from_joint_velocities_are_inside():
    """Sample platform twists and base speeds; where every cable rate is within its
    limit the twist is producible, so nu >= 0."""
    r = default_robot()
    rng = np.random.default_rng(20)
    n = 20000
    rho, pose = sample_configs(rng, n)
    t = rng.uniform(-2.5, 2.5, (n, 3)) * [1, 1, 3]
    v = np.stack([np.zeros(n), rng.uniform(-0.2, 0.2, n)], -1)
    ldot = cable_rates(r, rho, pose, t, v)
    ok = (np.abs(ldot) <= r.arrays.speed_max).all(-1)
    assert ok.sum() > 500
    nu = twist_margin(r, rho[ok], pose[ok], t[ok])
    assert (nu >= -1e-12).all(), nu.min()


def test_twists_outside_have_no_joint_velocities():
    r = default_robot()
    rng = np.random.default_rng(21)
    rho, pose = sample_configs(rng, 400)
    t = rng.uniform(-3.0, 3.0, (400, 3)) * [1, 1, 3]
    nu = twist_margin(r, rho, pose, t)
    clear = np.abs(nu) > 1e-7              # LP tolerance ~1e-9
    assert (nu[clear] < 0).sum() > 50 and (nu[clear] > 0).sum() > 50
    for i in np.flatnonzero(clear):
        assert _twist_feasible(r, rho[i], pose[i], t[i]) == (nu[i] > 0), i


def test_exact_and_fast_agree_inside_and_exact_is_larger_outside():
    r = default_robot()
    rng = np.random.default_rng(22)
    rho, pose = sample_configs(rng, 500)
    t = rng.uniform(-3.0, 3.0, (500, 3))
    fast = ats(r, rho, pose).margin(t)
    exact = ats(r, rho, pose, exact=True).margin(t)
    inside = fast > 0
    np.testing.assert_allclose(exact[inside], fast[inside], atol=1e-12)
    assert (exact[~inside] >= fast[~inside] - 1e-12).all()
    assert (exact[~inside] < 0).all()


def test_base_speed_enlarges_the_ats():
    """With the active base frozen (speed bound ~0) the ATS can only shrink."""
    from support import default_dict

    from mcdpr_sim.robot import robot_from_dict
    d = default_dict()
    d["bases"][1]["rho_dot_max"] = 1e-9
    frozen = robot_from_dict(d)
    r = default_robot()
    rng = np.random.default_rng(23)
    rho, pose = sample_configs(rng, 300)
    t = rng.uniform(-2.0, 2.0, (300, 3))
    assert (twist_margin(r, rho, pose, t) >= twist_margin(frozen, rho, pose, t) - 1e-9).all()


def test_degenerate_cable_status():
    r = default_robot()
    A = ats(r, np.array([0.0, 2.0]), np.array([0.5, 2.1, 0.0]))
    assert A.status == Status.DEGENERATE_CABLE and A.margin(np.zeros(3)) == -np.inf
