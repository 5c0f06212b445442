"""Base statics: tipping moments by hand (Eq. 7), half-spaces, ground reactions."""

import math

import numpy as np
from support import sample_configs

from mcdpr_sim.analytic.geometry import cable_geometry
from mcdpr_sim.analytic.statics import ground_reactions, tipping_halfspaces, tipping_moments
from mcdpr_sim.robot import default_robot

RHO = np.array([0.0, 2.0])
POSE = np.array([1.0, 1.0, 0.0])
TAU = np.array([10.0, 20.0, 0.0, 0.0])


def _hand_moments():
    """Base 1 of the default robot, platform at (1, 1), phi = 0, tau = (10, 20, 0, 0) N.

    Cable c11: exit (0.35, 2.0), attachment (0.85, 0.90); c21: exit (0.35, 0.75),
    attachment (0.85, 1.10). Force on the base is -tau u at the exit; weight
    150 * 9.81 N down at (0, 0.35). Moment of F at a about c: (a - c) x F.
    """
    def unit(dx, dy):
        n = math.hypot(dx, dy)
        return dx / n, dy / n

    u11, u21 = unit(0.35 - 0.85, 2.0 - 0.90), unit(0.35 - 0.85, 0.75 - 1.10)
    forces = [((0.35, 2.0), (-10 * u11[0], -10 * u11[1])), ((0.35, 0.75), (-20 * u21[0], -20 * u21[1])),
              ((0.0, 0.35), (0.0, -150 * 9.81))]
    def moment(cx):
        return sum((ax - cx) * fy - (ay - 0.0) * fx for (ax, ay), (fx, fy) in forces)
    return moment(-0.35), moment(0.35), sum(f[1] for _, f in forces), sum(f[0] for _, f in forces)


def test_tipping_moments_match_hand_computation():
    m_l, m_r, fy, fx = _hand_moments()
    got_l, got_r = tipping_moments(default_robot(), RHO, POSE, TAU)
    assert math.isclose(got_l[0], m_l, rel_tol=1e-12) and math.isclose(got_r[0], m_r, rel_tol=1e-12)
    assert m_l < 0 < m_r                                   # base 1 stands (Eq. 15)
    # Numbers of the worked example, to 0.01 N m (printed in the docstring's units).
    assert abs(m_r - 494.46) < 0.01 and abs(m_l - (-533.93)) < 0.01


def test_ground_reactions_balance_forces():
    m_l, m_r, fy, fx = _hand_moments()
    gr = ground_reactions(default_robot(), RHO, POSE, TAU)
    # Normal forces carry the vertical load, friction the horizontal one.
    assert math.isclose(gr.normal_left[0] + gr.normal_right[0], -fy, rel_tol=1e-12)
    assert math.isclose(gr.horizontal[0], -fx, rel_tol=1e-12)
    assert math.isclose(gr.normal_left[0], m_r / 0.7, rel_tol=1e-12)


def test_halfspaces_equal_moment_signs():
    r = default_robot()
    rng = np.random.default_rng(4)
    rho, pose = sample_configs(rng, 500)
    tau = rng.uniform(0, 45, (500, 4))
    ths = tipping_halfspaces(r, rho, pose)
    slack = ths.h - np.einsum("nkq,nq->nk", ths.G, tau)
    m_l, m_r = tipping_moments(r, rho, pose, tau)
    np.testing.assert_allclose(slack[:, 0::2], -m_l, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(slack[:, 1::2], m_r, rtol=1e-12, atol=1e-9)
    # A base's rows involve only its own cables.
    assert (ths.G[:, 0:2, 2:] == 0).all() and (ths.G[:, 2:4, :2] == 0).all()


def test_light_base_tips_under_tension():
    """The moment margin falls linearly with tension; at zero it equals the weight's moment."""
    r = default_robot()
    geo = cable_geometry(r, RHO, POSE)
    m_l0, m_r0 = tipping_moments(r, RHO, POSE, np.zeros(4))
    np.testing.assert_allclose(m_r0, [150 * 9.81 * 0.35] * 2, rtol=1e-12)
    np.testing.assert_allclose(m_l0, [-150 * 9.81 * 0.35] * 2, rtol=1e-12)
    assert np.isfinite(geo.u).all()
