"""Capacity margin for more than 4 cables (``aws_any``, hyperplane shifting over per-base
polytopes) against independent references: the generic projection (every C(m, q) vertex
candidate + Qhull) for q = 5, 6, a hull of the per-base vertex products for q = 8 (the generic
projection's C(24, 8) candidates take seconds per configuration), and the fast method for q = 4."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from support import many_cable_robot, sample_configs, sample_wrenches

from mcdpr_sim.analytic.aws import Status, capacity_margin, tension_set
from mcdpr_sim.analytic.aws_any import aws_facets, capacity_margin_any, facets_any, row_blocks, worst_case_halfspaces
from mcdpr_sim.analytic.polytope import enumerate_vertices
from mcdpr_sim.analytic.projection import capacity_margin_generic

# Both methods are exact; round-off on wrenches of ~100 N is ~1e-13 N. The issue asks for 1e-9.
MU_TOL = 1e-9


def _sample(robot, seed, n, scale=0.4):
    rng = np.random.default_rng(seed)
    rho, pose = sample_configs(rng, n)
    return rho, pose, sample_wrenches(rng, n, scale), np.stack([np.zeros(n), rng.uniform(-2, 2, n)], -1)


@pytest.mark.parametrize("q, friction, n", [(5, None, 500), (6, None, 250), (6, 0.4, 250)])
def test_matches_the_generic_projection(q, friction, n):
    robot = many_cable_robot(q, base_mass=8.0, friction=friction)
    rho, pose, w, acc = _sample(robot, q, n)
    acc = acc if friction else None
    a = capacity_margin(robot, rho, pose, w, base_accel=acc)
    g, gs = capacity_margin_generic(robot, rho, pose, w, base_accel=acc)
    np.testing.assert_array_equal(a.status, gs)
    ok = gs == Status.OK
    assert ok.mean() > 0.9 and 0.2 < (g[ok] > 0).mean() < 0.8     # inside and outside points
    np.testing.assert_allclose(a.mu[ok], g[ok], rtol=0, atol=MU_TOL)


def _product_hull_margin(robot, rho, pose, w, tipping=True):
    """mu by a convex hull of W applied to the products of each base's polytope vertices
    (brute-force enumeration per base), min over the hull's merged facets of h - n . w."""
    ts = tension_set(robot, rho, pose, tipping)
    blocks = row_blocks(robot, tipping)
    jb = robot.arrays.cable_base
    V = np.zeros((1, robot.n_cables))
    for j in range(robot.n_bases):
        cab = np.flatnonzero(jb == j)
        rows = np.flatnonzero(blocks == j)
        x, ok = enumerate_vertices(ts.C[rows][:, cab], ts.d[rows])
        x = x[ok]
        out = np.repeat(V, len(x), axis=0)
        out[:, cab] = np.tile(x, (len(V), 1))
        V = out
    hull = ConvexHull(V @ ts.W.T)
    n, c = hull.equations[:, :3], -hull.equations[:, 3]
    return float((c - n @ w).min())


def test_eight_cables_match_a_hull_of_the_base_vertex_products():
    robot = many_cable_robot(8, base_mass=8.0)
    rho, pose, w, _ = _sample(robot, 8, 500)
    a = capacity_margin(robot, rho, pose, w)
    assert (a.status == Status.OK).all()
    ref = np.array([_product_hull_margin(robot, rho[i], pose[i], w[i]) for i in range(len(w))])
    assert 0.2 < (ref > 0).mean() < 0.8
    np.testing.assert_allclose(a.mu, ref, rtol=0, atol=MU_TOL)


def test_four_cables_match_the_fast_method():
    robot = many_cable_robot(4, base_mass=8.0, friction=0.3)
    rho, pose, w, acc = _sample(robot, 4, 300)
    a = capacity_margin_any(robot, rho, pose, w, base_accel=acc)
    f = capacity_margin(robot, rho, pose, w, base_accel=acc)
    np.testing.assert_array_equal(a.status, f.status)
    ok = f.status == Status.OK
    np.testing.assert_allclose(a.mu[ok], f.mu[ok], rtol=0, atol=MU_TOL)


def test_degenerate_statuses_never_nan():
    robot = many_cable_robot(6)
    rho = np.array([0.0, 3.0])
    exit_point = np.array([0.35, 2.0])                    # c11's exit; its attachment is lower_left
    on_exit = np.array([exit_point[0] + 0.15, exit_point[1] + 0.10, 0.0])
    m = capacity_margin(robot, rho, on_exit, np.zeros(3))
    assert m.status == Status.DEGENERATE_CABLE and m.mu == -np.inf
    # Cables unable to hold the platform up at all: tau_max = 0 leaves a single point: FLAT.
    import dataclasses
    flat = dataclasses.replace(robot, cables=tuple(dataclasses.replace(c, tau_max=0.0) for c in robot.cables))
    m = capacity_margin(flat, rho, np.array([1.5, 1.0, 0.0]), np.zeros(3))
    assert m.status == Status.FLAT and m.mu == -np.inf
    # A batch keeps its shape; every value is finite or -inf.
    rho_b, pose_b, w_b, _ = _sample(robot, 1, 12)
    m = capacity_margin(robot, rho_b.reshape(3, 4, 2), pose_b.reshape(3, 4, 3), w_b.reshape(3, 4, 3))
    assert m.mu.shape == (3, 4) and not np.isnan(m.mu).any()


def test_ray_exits_of_six_cables_match_the_generic_facets_and_the_distribution():
    from mcdpr_sim.analytic.boundary import ray_exits
    from mcdpr_sim.analytic.projection import aws_generic_one
    from mcdpr_sim.control.tension import Status as TStatus
    from mcdpr_sim.control.tension import distribute

    robot = many_cable_robot(6, base_mass=8.0, friction=0.2)
    rng = np.random.default_rng(12)
    rho, pose, _, _ = _sample(robot, 12, 8)
    w0 = np.array([0.0, 9.81, 0.0])
    kinds, rays = set(), 0
    for i in range(8):
        if not capacity_margin(robot, rho[i], pose[i], w0).mu > 0:     # w0 must start inside
            continue
        g = aws_generic_one(robot, rho[i], pose[i])
        for d in rng.normal(size=(3, 3)):
            d /= np.linalg.norm(d)
            ex = ray_exits(robot, rho[i], pose[i], w0, d)[0]
            nd = g.halfspaces.normals @ d
            s_ref = np.min(np.where(nd > 1e-12, (g.halfspaces.offsets - g.halfspaces.normals @ w0) / nd, np.inf))
            assert abs(ex.s_star - s_ref) <= 1e-9 * max(1.0, s_ref)
            inside = distribute(robot, rho[i], pose[i], w0 + 0.999 * (ex.wrench - w0), tipping_margin=0.0)
            outside = distribute(robot, rho[i], pose[i], w0 + 1.001 * (ex.wrench - w0), tipping_margin=0.0)
            assert inside.status == TStatus.FEASIBLE and outside.status == TStatus.INFEASIBLE
            kinds |= set(ex.kinds)
            rays += 1
    assert rays >= 12 and {"slack", "tipping", "sliding"} <= kinds


@pytest.mark.parametrize("q, friction", [(6, None), (8, 0.4), (4, 0.3)])
def test_batched_facets_give_the_exact_margin(q, friction):
    """``aws_facets`` (the batched kernel, copies merged) gives capacity_margin_any's mu and
    status, inside and outside, and the facets of ``facets_any`` up to the merged copies."""
    robot = many_cable_robot(q, base_mass=8.0, friction=friction)
    rho, pose, w, acc = _sample(robot, 10 + q, 200)
    A = aws_facets(robot, rho, pose, base_accel=acc)
    m = capacity_margin_any(robot, rho, pose, w, base_accel=acc)
    np.testing.assert_array_equal(A.status, m.status)
    ok = m.status == Status.OK
    assert ok.mean() > 0.9 and 0.2 < (m.mu[ok] > 0).mean() < 0.8
    np.testing.assert_allclose(A.margin(w)[ok], m.mu[ok], rtol=0, atol=MU_TOL)
    assert np.all(np.isinf(A.halfspaces.offsets[~ok]))                  # no facet unless OK
    i = int(np.flatnonzero(ok)[0])
    N, H, _, _ = facets_any(robot, rho[i], pose[i], base_accel=acc[i])
    used = np.isfinite(A.halfspaces.offsets[i])
    # Every listed facet is one of the merged set (same normal and offset, to round-off).
    dist = np.abs(N[:, None, :] - A.halfspaces.normals[i, used][None]).max(-1) + np.abs(
        H[:, None] - A.halfspaces.offsets[i, used][None]) / 100.0
    assert dist.min(1).max() < 1e-10 and used.sum() <= len(H)


def test_worst_case_facets_are_the_worst_margin_over_the_base_acceleration():
    robot = many_cable_robot(6, base_mass=8.0, friction=0.4)
    rho, pose, w, _ = _sample(robot, 3, 150)
    A = 1.5                                                               # m/s^2 on base 2
    N, H, st = worst_case_halfspaces(robot, rho, pose, 1, A)
    acc = np.zeros_like(rho)
    acc[:, 1] = A
    ref = np.minimum(capacity_margin_any(robot, rho, pose, w, base_accel=acc).mu,
                     capacity_margin_any(robot, rho, pose, w, base_accel=-acc).mu)
    ok = st == Status.OK
    mu = np.where(np.isfinite(H), H - np.einsum("cli,ci->cl", np.where(np.isfinite(H)[..., None], N, 0), w),
                  np.inf).min(-1)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(mu[ok], ref[ok], rtol=0, atol=MU_TOL)
    assert np.all(ref[~ok] == -np.inf)
