"""Cable geometry and W: virtual work against finite differences of cable lengths."""

import numpy as np
from support import sample_configs

from mcdpr_sim.analytic.ats import cable_rates, kinematic_matrices
from mcdpr_sim.analytic.geometry import cable_geometry, cable_lengths, wrench_matrix
from mcdpr_sim.robot import default_robot

# Central differences with h = 1e-6 m: truncation ~ h^2 |l'''| ~ 1e-12, round-off
# ~ eps |l| / h ~ 1e-10; 1e-8 leaves margin for both.
H, FD_TOL = 1e-6, 1e-8


def test_wrench_matrix_is_minus_length_gradient():
    """Virtual work: tau . dl = -w . dx, so dl/dpose = -W^T (pose rate (x, y, phi))."""
    r = default_robot()
    rho, pose = sample_configs(np.random.default_rng(1), 200)
    W = wrench_matrix(r, rho, pose)
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = H
        grad = (cable_lengths(r, rho, pose + dp) - cable_lengths(r, rho, pose - dp)) / (2 * H)
        np.testing.assert_allclose(grad, -W[:, k, :], atol=FD_TOL)


def test_base_motion_jacobian_matches_finite_differences():
    r = default_robot()
    rho, pose = sample_configs(np.random.default_rng(2), 100)
    _, B = kinematic_matrices(r, rho, pose)
    for j in range(2):
        dr = np.zeros(2)
        dr[j] = H
        grad = (cable_lengths(r, rho + dr, pose) - cable_lengths(r, rho - dr, pose)) / (2 * H)
        np.testing.assert_allclose(grad, B[:, :, j], atol=FD_TOL)


def test_cable_rates_match_time_derivative():
    r = default_robot()
    rng = np.random.default_rng(3)
    rho, pose = sample_configs(rng, 50)
    twist = rng.uniform(-0.5, 0.5, (50, 3))
    rho_dot = np.stack([np.zeros(50), rng.uniform(-0.2, 0.2, 50)], -1)
    num = (cable_lengths(r, rho + H * rho_dot, pose + H * twist)
           - cable_lengths(r, rho - H * rho_dot, pose - H * twist)) / (2 * H)
    np.testing.assert_allclose(cable_rates(r, rho, pose, twist, rho_dot), num, atol=FD_TOL)


def test_geometry_broadcasts_and_units():
    r = default_robot()
    geo = cable_geometry(r, np.array([0.0, 2.0]), np.zeros((5, 7, 3)) + [1.0, 1.0, 0.0])
    assert geo.u.shape == (5, 7, 4, 2) and geo.length.shape == (5, 7, 4)
    np.testing.assert_allclose(np.linalg.norm(geo.u, axis=-1), 1.0, atol=1e-15)
    # Upper exit of base 1 at (0.35, 2.0); lower-left corner at (0.85, 0.9): length sqrt(0.5^2 + 1.1^2).
    np.testing.assert_allclose(geo.length[0, 0, 0], np.hypot(0.5, 1.1), rtol=1e-15)


def test_platform_on_exit_point_is_flagged_not_nan():
    r = default_robot()
    # Put the lower-left corner (-0.15, -0.10) exactly on base 1's upper exit (0.35, 2.0).
    geo = cable_geometry(r, np.array([0.0, 2.0]), np.array([0.5, 2.1, 0.0]))
    assert geo.degenerate.tolist() == [True, False, False, False]
    assert np.isfinite(geo.u).all() and np.isfinite(wrench_matrix(r, np.array([0.0, 2.0]),
                                                                  np.array([0.5, 2.1, 0.0]))).all()
