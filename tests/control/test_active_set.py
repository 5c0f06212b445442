"""The compiled active-set distribution (any number of cables) against the cvxpy/Clarabel QP
and, for 4 cables, the closed form: two independent methods for the same optimum."""

import numpy as np
import pytest
from support import many_cable_robot, sample_configs, sample_wrenches

from mcdpr_sim.control.tension import FEAS_TOL, Status, distribute, solve_active_set, tension_problem

# The QP (Clarabel, gaps 1e-11) meets its optimum to ~1e-8 N on tensions of ~45 N; the issue
# asks for agreement to 1e-6 N.
QP_TOL = 1e-6


@pytest.mark.parametrize("q, friction", [(5, None), (6, None), (6, 0.4)])
@pytest.mark.parametrize("margin", [0.0, 0.05])
def test_active_set_equals_the_qp(q, friction, margin):
    robot = many_cable_robot(q, base_mass=8.0, friction=friction)
    rng = np.random.default_rng(q + 10 * bool(friction))
    rho, pose = sample_configs(rng, 60)
    w = sample_wrenches(rng, 60, 0.5)
    a = distribute(robot, rho, pose, w, solver="active_set", tipping_margin=margin)
    b = distribute(robot, rho, pose, w, solver="qp", tipping_margin=margin)
    np.testing.assert_array_equal(a.status, b.status)
    feas = a.status == Status.FEASIBLE
    assert 10 <= feas.sum() <= 50                       # both kinds in the sample
    np.testing.assert_allclose(a.tau[feas], b.tau[feas], atol=QP_TOL)
    # Infeasible: the same closest wrench (the projection on the AWS is unique), tensions in the limits.
    np.testing.assert_allclose(a.wrench[~feas], b.wrench[~feas], atol=QP_TOL)
    assert (a.violation <= FEAS_TOL).all()
    assert a.solver == "active_set"


def test_active_set_equals_the_closed_form_for_four_cables():
    robot = many_cable_robot(4, base_mass=8.0, friction=0.3)
    rng = np.random.default_rng(2)
    rho, pose = sample_configs(rng, 80)
    w = sample_wrenches(rng, 80, 0.5)
    for margin in (0.0, 0.05):
        a = distribute(robot, rho, pose, w, solver="active_set", tipping_margin=margin)
        c = distribute(robot, rho, pose, w, solver="closed_form", tipping_margin=margin)
        np.testing.assert_array_equal(a.status, c.status)
        feas = a.status == Status.FEASIBLE
        np.testing.assert_allclose(a.tau[feas], c.tau[feas], atol=1e-8)
        np.testing.assert_allclose(a.wrench[~feas], c.wrench[~feas], atol=1e-8)


def test_default_solver_takes_any_cable_count():
    robot = many_cable_robot(6)
    rho, pose = np.array([0.0, 3.0]), np.array([1.5, 1.0, 0.0])
    sol = distribute(robot, rho, pose, np.array([0.0, 9.81, 0.0]))
    assert sol.status == Status.FEASIBLE and sol.solver == "active_set"
    np.testing.assert_allclose(tension_problem(robot, rho, pose).W @ sol.tau, [0.0, 9.81, 0.0], atol=1e-9)
    one = solve_active_set(tension_problem(robot, rho, pose), np.array([0.0, 9.81, 0.0]))
    np.testing.assert_array_equal(one.tau, sol.tau)


@pytest.mark.parametrize("friction", [None, 0.4])
def test_compiled_scalar_path_equals_the_batched_active_set(friction):
    from mcdpr_sim.control.tension import GeneralDistributor, fast_distributor

    robot = many_cable_robot(6, base_mass=8.0, friction=friction)
    assert isinstance(fast_distributor(robot), GeneralDistributor)
    rng = np.random.default_rng(7)
    rho, pose = sample_configs(rng, 40)
    w = sample_wrenches(rng, 40, 0.5)
    acc = np.stack([np.zeros(40), rng.uniform(-2, 2, 40)], -1)
    batch = distribute(robot, rho, pose, w, base_accel=acc)
    for i in range(40):
        one = distribute(robot, rho[i], pose[i], w[i], base_accel=acc[i])
        assert one.status == batch.status[i]
        np.testing.assert_allclose(one.tau, batch.tau[i], atol=1e-9)
        np.testing.assert_allclose(one.slack, batch.slack[i], atol=1e-9)
        assert one.active == tuple(n for n, m in zip(batch.names, batch.active_mask[i]) if m)
