"""AWS and capacity margin: fast Fourier-Motzkin method vs generic projection,
properties (feasible tensions map inside; positive margin has tensions), and
degenerate configurations."""

import numpy as np
import pytest
from scipy.optimize import linprog
from support import sample_configs, sample_wrenches, variant

from mcdpr_sim.analytic.aws import Status, aws, capacity_margin, tension_set
from mcdpr_sim.analytic.projection import aws_generic_one, capacity_margin_generic
from mcdpr_sim.robot import default_robot

# Both methods are exact; they differ by floating-point round-off on wrenches of
# ~100 N (~1e-13 N). The issue asks for agreement to 1e-9.
MU_TOL = 1e-9
# Facet equality: unit normals to 1e-7 and offsets to 1e-7 N, looser than MU_TOL
# because Qhull's facet equations come from 3 vertices (conditioning ~ 1e-9).
FACET_TOL = 1e-7

ROBOTS = {
    "default": default_robot,                       # heavy bases: tipping never binds
    "light": lambda: variant(base_mass=8.0),        # tipping faces cut the AWS
    "pretension": lambda: variant(base_mass=12.0, tau_min=5.0, tau_max=60.0),
}
#: Wrench sample scale per robot, so that each sample mixes inside and outside points.
WRENCH_SCALE = {"default": 1.0, "light": 0.4, "pretension": 0.6}


def _facets(normals, offsets):
    keep = np.isfinite(offsets)
    return normals[keep], offsets[keep]


def _same_facet_sets(a, b):
    (na, oa), (nb, ob) = a, b
    if len(na) != len(nb):
        return False
    for n, o in zip(na, oa):
        if not (np.abs(nb - n).max(-1) + np.abs(ob - o) < FACET_TOL).any():
            return False
    return True


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_fast_and_generic_agree_on_facets_and_margin(name):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(10)
    n = 400                                   # x 3 robots = 1200 configurations
    rho, pose = sample_configs(rng, n)
    w = sample_wrenches(rng, n, WRENCH_SCALE[name])
    fast = capacity_margin(robot, rho, pose, w)
    mu_g, st_g = capacity_margin_generic(robot, rho, pose, w)
    np.testing.assert_array_equal(fast.status, st_g)
    ok = fast.status == Status.OK
    np.testing.assert_allclose(fast.mu[ok], mu_g[ok], rtol=0, atol=MU_TOL)
    inside = (fast.mu > 0).mean()
    assert 0.2 < inside < 0.8, f"sample should mix inside and outside points, got {inside:.2f} inside"
    exact = aws(robot, rho, pose, exact=True)
    box_only = aws(robot, rho, pose, tipping=False, exact=True)
    n_tipping_facets = 0
    for i in range(n):
        g = aws_generic_one(robot, rho[i], pose[i])
        f = _facets(exact.halfspaces.normals[i], exact.halfspaces.offsets[i])
        assert _same_facet_sets(f, (g.halfspaces.normals, g.halfspaces.offsets)), f"config {i}"
        n_tipping_facets += not _same_facet_sets(f, _facets(box_only.halfspaces.normals[i],
                                                             box_only.halfspaces.offsets[i]))
    if name != "default":
        assert n_tipping_facets > n // 4, "tipping should change the AWS of light-base robots"


def test_fast_margin_with_rws_box():
    """A box RWS (8 vertices) gives the min over vertices, same as the generic method."""
    robot = variant(base_mass=8.0)
    rng = np.random.default_rng(11)
    rho, pose = sample_configs(rng, 100)
    centre = sample_wrenches(rng, 100, scale=0.5)
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * [2.0, 2.0, 0.5]
    rws = centre[:, None, :] + corners
    fast = capacity_margin(robot, rho, pose, rws)
    mu_g, _ = capacity_margin_generic(robot, rho, pose, rws)
    np.testing.assert_allclose(fast.mu, mu_g, atol=MU_TOL)
    single = np.min([capacity_margin(robot, rho, pose, rws[:, v]).mu for v in range(8)], axis=0)
    np.testing.assert_allclose(fast.mu, single, atol=MU_TOL)


def _feasible_tensions(robot, rho, pose, w):
    """LP: is there tau with W tau = w, C tau <= d? (independent of both AWS methods)"""
    ts = tension_set(robot, rho, pose)
    res = linprog(np.zeros(4), A_ub=ts.C, b_ub=ts.d, A_eq=ts.W, b_eq=w, bounds=[(None, None)] * 4,
                  method="highs")
    return res.status == 0


@pytest.mark.parametrize("name", ["default", "light"])
def test_feasible_tensions_map_inside(name):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(12)
    rho, pose = sample_configs(rng, 3000)
    tau = rng.uniform(robot.arrays.tau_min, robot.arrays.tau_max, (3000, 4))
    ts = tension_set(robot, rho, pose)
    ok = (np.einsum("nmq,nq->nm", ts.C, tau) <= ts.d).all(-1)
    assert ok.sum() > 300
    w = np.einsum("nij,nj->ni", ts.W, tau)
    mu = capacity_margin(robot, rho[ok], pose[ok], w[ok]).mu
    assert (mu >= -1e-9).all(), mu.min()     # on the boundary at worst (round-off)


@pytest.mark.parametrize("name", ["default", "light"])
def test_margin_sign_matches_lp_feasibility(name):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(13)
    rho, pose = sample_configs(rng, 300)
    w = sample_wrenches(rng, 300, WRENCH_SCALE[name])
    mu = capacity_margin(robot, rho, pose, w).mu
    clear = np.abs(mu) > 1e-6                          # the LP's own tolerance is ~1e-9
    for i in np.flatnonzero(clear):
        assert _feasible_tensions(robot, rho[i], pose[i], w[i]) == (mu[i] > 0), (i, mu[i])
    assert (mu[clear] > 0).any() and (mu[clear] < 0).any()


def test_interior_margin_is_distance_to_boundary():
    """Moving a wrench by mu along the worst normal reaches the boundary: mu there is 0."""
    robot = variant(base_mass=8.0)
    rng = np.random.default_rng(14)
    rho, pose = sample_configs(rng, 200)
    w = sample_wrenches(rng, 200, scale=0.3)
    A = aws(robot, rho, pose, exact=True)
    s = A.halfspaces.offsets - np.einsum("nlk,nk->nl", A.halfspaces.normals, w)
    mu = s.min(-1)
    inside = mu > 0
    l = s.argmin(-1)
    moved = w + mu[:, None] * A.halfspaces.normals[np.arange(200), l]
    np.testing.assert_allclose(capacity_margin(robot, rho, pose, moved).mu[inside], 0.0, atol=1e-9)


def test_degenerate_configurations_give_status_not_nan():
    r = default_robot()
    w = np.array([0.0, 9.81, 0.0])
    # Platform corner on base 1's upper exit: zero-length cable.
    m = capacity_margin(r, np.array([0.0, 2.0]), np.array([0.5, 2.1, 0.0]), w)
    assert m.status == Status.DEGENERATE_CABLE and m.mu == -np.inf
    # Empty tension set: 2 kg bases tip under the pretension tau_min = 40 N alone.
    m = capacity_margin(variant(base_mass=2.0, tau_min=40.0), np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]), w)
    assert m.status == Status.EMPTY and m.mu == -np.inf
    # tau_min = tau_max: a single tension vector, the AWS is a point (flat).
    m = capacity_margin(variant(tau_min=45.0), np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]), w)
    assert m.status == Status.FLAT and m.mu == -np.inf
    g = aws_generic_one(variant(tau_min=45.0), np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]))
    assert g.status == Status.FLAT


def test_rank_deficient_wrench_matrix_is_singular():
    """Attachments collapsed to one point and exits on a line through it: W has rank 2."""
    from support import default_dict

    from mcdpr_sim.robot import robot_from_dict
    d = default_dict()
    d["platform"]["attachments"] = {k: [0.0, 0.0] for k in d["platform"]["attachments"]}
    r = robot_from_dict(d)
    m = capacity_margin(r, np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]), np.array([0.0, 9.81, 0.0]))
    assert m.status == Status.SINGULAR and m.mu == -np.inf
    mu_g, st_g = capacity_margin_generic(r, np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]),
                                         np.array([0.0, 9.81, 0.0]))
    assert st_g[0] == Status.SINGULAR and mu_g[0] == -np.inf


def test_batched_shapes_and_broadcasting():
    r = default_robot()
    pose = np.zeros((4, 5, 3)) + [1.0, 1.0, 0.0]
    m = capacity_margin(r, np.array([0.0, 2.0]), pose, np.array([0.0, 9.81, 0.0]))
    assert m.mu.shape == (4, 5) and np.allclose(m.mu, m.mu[0, 0])
    one = capacity_margin(r, np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]), np.array([0.0, 9.81, 0.0]))
    assert one.mu.shape == () and np.isclose(one.mu, m.mu[0, 0])


from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st

_LIGHT = variant(base_mass=8.0)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.floats(1.6, 4.0), st.floats(0.0, 1.0), st.floats(0.3, 1.9), st.floats(-0.3, 0.3),
       st.lists(st.floats(0.0, 45.0), min_size=4, max_size=4))
def test_property_feasible_tensions_have_nonnegative_margin(rho2, xs, y, phi, tau):
    """Any tensions within limits that keep both bases standing give a wrench with mu >= 0."""
    rho = np.array([0.0, rho2])
    pose = np.array([0.55 + xs * (rho2 - 1.1), y, phi])
    tau = np.array(tau)
    ts = tension_set(_LIGHT, rho, pose)
    assume((ts.C @ tau <= ts.d).all())
    assert capacity_margin(_LIGHT, rho, pose, ts.W @ tau).mu >= -1e-9   # boundary round-off


@pytest.mark.parametrize("tipping", [True, False])
def test_compiled_tension_set_follows_the_numpy_geometry_and_statics(tipping):
    """aws.tension_set (compiled) = geometry.cable_geometry + statics.tipping_halfspaces_from (numpy)."""
    from mcdpr_sim.analytic.geometry import cable_geometry, wrench_matrix_from
    from mcdpr_sim.analytic.statics import tipping_halfspaces_from
    robot = variant(base_mass=8.0)
    rho, pose = sample_configs(np.random.default_rng(40), 500)
    pose[0] = [0.5, 2.1, 0.0]                      # one zero-length cable (corner on an exit)
    rho[0] = [0.0, 2.0]
    ts = tension_set(robot, rho, pose, tipping)
    geo = cable_geometry(robot, rho, pose)
    np.testing.assert_allclose(ts.W, wrench_matrix_from(geo), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ts.degenerate_cable, geo.degenerate.any(-1))
    assert ts.degenerate_cable[0] and not ts.degenerate_cable[1:].any()
    if tipping:
        ths = tipping_halfspaces_from(robot, rho, geo)
        n = np.linalg.norm(ths.G, axis=-1, keepdims=True)
        np.testing.assert_allclose(ts.G, ths.G / np.where(n > 0, n, 1.0), rtol=0, atol=1e-14)
        np.testing.assert_allclose(ts.h, ths.h / np.where(n > 0, n, 1.0)[..., 0], rtol=1e-14)
    else:
        assert ts.G.shape == (500, 0, 4)
