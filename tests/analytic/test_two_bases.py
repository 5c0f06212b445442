"""Two active bases (issue 17, item 3): the ATS with two base speeds eliminated in turn.

References, independent of ``ats._project``: the convex hull (scipy Qhull) of the lifted
polytope's vertices projected to twist space (the generic vertex-enumeration approach: every
projected facet is a hull facet), and an LP over both base speeds for membership. One active
base must give what the code gave before (bit-identical): its original lifted rows and single
all-pairs elimination are restated here.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from mcdpr_sim.analytic.ats import (
    _lifted,
    ats,
    elimination_pairs,
    kinematic_matrices,
    slot_rows,
    twist_margin,
)
from mcdpr_sim.analytic.aws import Status
from mcdpr_sim.analytic.geometry import cable_geometry, wrench_matrix_from
from mcdpr_sim.analytic.polytope import (
    _all_pairs,
    eliminate_scalar_unchecked,
    enumerate_vertices,
    normalise_rows,
)
from mcdpr_sim.analytic.twist_boundary import twist_ray_exit
from mcdpr_sim.control.base_speed import base_speeds
from mcdpr_sim.robot import default_robot, load_robot

TWO = Path(__file__).resolve().parents[2] / "scenarios" / "robots" / "two_active.toml"


def two_active():
    return load_robot(TWO)


def _configs(rng, n):
    """Seeded configurations of the two-active robot: both bases within their bounds, the platform
    between the inner exits with 5 cm to spare (away from degenerate cables)."""
    rho1 = rng.uniform(-1.5, 0.0, n)
    rho2 = rng.uniform(1.1, 4.0, n)
    lo, hi = rho1 + 0.35 + 0.15 + 0.05, rho2 - 0.35 - 0.15 - 0.05
    x = lo + rng.uniform(0, 1, n) * (hi - lo)
    pose = np.stack([x, rng.uniform(0.3, 1.8, n), rng.uniform(-0.1, 0.1, n)], -1)
    return np.stack([rho1, rho2], -1), pose


def _hull_margin(robot, rho, pose, t):
    """min over hull facets of h - n.t: the vertices of the lifted set (t, lam_1, lam_2),
    projected to t, then Qhull. (Tolerance: Qhull's facets are exact to ~1e-12 here.)"""
    M, d, _ = _lifted(robot, rho, pose)
    x, ok = enumerate_vertices(M, d)
    hull = ConvexHull(x[ok][:, :3])
    n, h = hull.equations[:, :3], -hull.equations[:, 3]            # n.t <= h, n unit
    return float(np.min(h - n @ t))


def _lp_feasible(robot, rho, pose, t):
    """Some (lam_1, lam_2) within the speed bounds keeps every cable within its speed limit."""
    A, B = kinematic_matrices(robot, rho, pose)
    act = list(robot.active_bases)
    cols, s, base = B[:, act], robot.arrays.speed_max, -A @ t
    res = linprog(np.zeros(len(act)), A_ub=np.concatenate([cols, -cols]), b_ub=np.concatenate([s - base, s + base]),
                  bounds=[(-robot.arrays.rho_dot_max[j], robot.arrays.rho_dot_max[j]) for j in act], method="highs")
    return res.status == 0


def test_loader_accepts_two_active_bases_and_active_base_refuses():
    r = two_active()
    assert r.active_bases == (0, 1)
    with pytest.raises(Exception, match="2 active bases"):
        r.active_base
    assert default_robot().active_bases == (1,) and default_robot().active_base == 1


def test_slots_are_few_and_map_to_rows():
    r = two_active()
    steps = elimination_pairs(r)
    assert [len(p) for p in steps] == [30, 30]                     # 6 rows per base, ordered pairs
    m = 2 * r.n_cables + 4
    A = ats(r, np.array([-0.5, 2.0]), np.array([1.0, 1.0, 0.0]))
    assert A.halfspaces.offsets.shape == (m + 60,)
    assert slot_rows(r, 0) == (0,) and len(slot_rows(r, m + 59)) == 2


def test_exact_ats_equals_the_hull_of_projected_vertices():
    r = two_active()
    rng = np.random.default_rng(170)
    rho, pose = _configs(rng, 60)
    t = rng.uniform(-3.0, 3.0, (60, 3)) * [1, 1, 3]
    exact = ats(r, rho, pose, exact=True)
    assert (exact.status == Status.OK).all()
    nu = exact.margin(t)
    ref = np.array([_hull_margin(r, rho[i], pose[i], t[i]) for i in range(60)])
    np.testing.assert_allclose(nu, ref, atol=1e-9)
    fast = ats(r, rho, pose).margin(t)
    inside = ref > 0
    assert inside.sum() > 10 and (~inside).sum() > 10
    np.testing.assert_allclose(fast[inside], ref[inside], atol=1e-9)  # exact where >= 0
    assert (fast[~inside] <= 1e-12).all()                              # its sign outside
    np.testing.assert_allclose(twist_margin(r, rho, pose, t), ref, atol=1e-9)


def test_membership_agrees_with_an_lp_over_both_base_speeds():
    r = two_active()
    rng = np.random.default_rng(171)
    rho, pose = _configs(rng, 200)
    t = rng.uniform(-3.0, 3.0, (200, 3)) * [1, 1, 3]
    nu = twist_margin(r, rho, pose, t)
    clear = np.abs(nu) > 1e-7
    assert (nu[clear] > 0).sum() > 30 and (nu[clear] < 0).sum() > 30
    for i in np.flatnonzero(clear):
        assert _lp_feasible(r, rho[i], pose[i], t[i]) == (nu[i] > 0), i


def test_second_base_speed_enlarges_the_ats():
    """Holding mb1 (the paper robot) gives a subset: nu can only grow with mb1 free."""
    two, one = two_active(), default_robot()
    rng = np.random.default_rng(172)
    rho, pose = _configs(rng, 300)
    t = rng.uniform(-2.0, 2.0, (300, 3))
    nu2 = twist_margin(two, rho, pose, t)
    nu1 = twist_margin(one, rho, pose, t)
    assert (nu2 >= nu1 - 1e-12).all()
    assert (nu2 > nu1 + 1e-6).mean() > 0.2


def _old_one_base_ats(robot, rho, pose):
    """The one-active-base fast ATS as written before two bases (restated for the regression)."""
    a = robot.arrays
    geo = cable_geometry(robot, rho, pose)
    At = np.swapaxes(wrench_matrix_from(geo), -1, -2)
    j = robot.active_base
    e = geo.u[..., 0] * (a.cable_base == j)
    batch = geo.length.shape[:-1]
    s = np.broadcast_to(a.speed_max, batch + (robot.n_cables,))
    M = np.concatenate([np.concatenate([-At, e[..., None]], -1), np.concatenate([At, -e[..., None]], -1),
                        np.broadcast_to(np.array([[0, 0, 0, 1.0], [0, 0, 0, -1.0]]), batch + (2, 4))], -2)
    d = np.concatenate([s, s, np.full(batch + (2,), a.rho_dot_max[j])], -1)
    M, d, _ = normalise_rows(M, d)
    return eliminate_scalar_unchecked(M[..., :3], M[..., 3], d, _all_pairs(M.shape[-2]), batch)


def test_one_active_base_is_bit_identical():
    r = default_robot()
    rng = np.random.default_rng(173)
    rho, pose = _configs(rng, 500)
    rho[:, 0] = 0.0
    old = _old_one_base_ats(r, rho, pose)
    new = ats(r, rho, pose).halfspaces
    assert np.array_equal(old.normals, new.normals) and np.array_equal(old.offsets, new.offsets)
    assert np.array_equal(old.infeasible, new.infeasible)


def test_twist_ray_and_base_speeds_name_both_bases():
    r = two_active()
    rho, pose = np.array([-0.5, 2.0]), np.array([0.9, 1.0, 0.0])
    ex = twist_ray_exit(r, rho, pose, np.array([1.0, 0.0, 0.0]))
    assert ex.status == Status.OK and np.isfinite(ex.s_star) and len(ex.rho_dot_ranges) == 2
    for (lo, hi), j in zip(ex.rho_dot_ranges, r.active_bases):
        assert lo <= ex.rho_dot[j] <= hi and abs(ex.rho_dot[j]) <= r.bases[j].rho_dot_max + 1e-12
    assert any(n.startswith(("mb1", "mb2", "c")) for n in ex.constraints)
    v = base_speeds(r, rho, pose, 0.5 * ex.s_star * np.array([1.0, 0.0, 0.0]))
    assert (np.abs(v) <= 0.2 + 1e-12).all() and np.count_nonzero(v) == 2
