"""Efficiency maps (pruned lines over 1/T^p) against the exact analytic margins."""

import numpy as np
import pytest

from mcdpr_sim.analytic.ats import twist_margin
from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.robot import default_robot
from planners.maps import build_maps
from planners.task import task_from_dict
from planners.trajectory import path_samples, quintic, trajectory

ROBOT = default_robot()


def task_with(box=(0.0, 0.0, 0.0), rts=(0.0, 0.0, 0.0), rho_step=0.1, points=8):
    return task_from_dict({
        "name": "t", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
        "segments": [{"mass": 1.0, "points": points}, {"mass": 2.5, "points": points}],
        "time": {"t_max": 10.0, "t_step": 0.1}, "rws": {"box": list(box)}, "rts": {"box": list(rts)},
        "planner": {"rho_step": rho_step}})


def exact(task, maps, times, rws_vertices=None):
    tr = trajectory(maps.samples, times)
    K, N = len(tr.time), len(maps.rho_grid)
    rho = np.zeros((K, N, 2))
    rho[..., 1] = maps.rho_grid
    pose = np.broadcast_to(tr.pose[:, None], (K, N, 3))
    w = np.broadcast_to(tr.wrench[:, None], (K, N, 3)) if rws_vertices is None else rws_vertices(tr, K, N)
    mu = capacity_margin(ROBOT, rho, pose, w).mu
    nu = twist_margin(ROBOT, rho, pose, np.broadcast_to(tr.twist[:, None], (K, N, 3)))
    return mu, nu


@pytest.mark.parametrize("times", [(6.0, 1.0), (10.0, 4.6), (0.7, 0.3), (8.4, 1.1)])
def test_maps_equal_exact_margins_where_feasible_and_sign_everywhere(times):
    task = task_with()
    maps = build_maps(ROBOT, task, reachable=False, workers=1)
    mu, nu = maps.at(times)
    mu_x, nu_x = exact(task, maps, times)
    # nu is only computed where the wrench is feasible at some grid time (elsewhere it is moot).
    need = maps.mu.x_lo <= maps.mu.x_hi
    assert np.array_equal(mu >= 0, mu_x >= 0) and np.array_equal((nu >= 0)[need], (nu_x >= 0)[need])
    f = mu > -np.inf
    # Same half-spaces evaluated two ways: agreement to rounding of ~50 N values.
    assert np.allclose(mu[f], mu_x[f], atol=1e-9)
    g = nu > -np.inf
    assert np.allclose(nu[g], nu_x[g], atol=1e-12)


def test_rws_box_margin_is_min_over_box_vertices():
    h = np.array([2.0, 3.0, 0.2])
    task = task_with(box=h, rho_step=0.2)
    maps = build_maps(ROBOT, task, reachable=False, workers=1)
    corners = np.array(np.meshgrid(*[[-1, 1]] * 3, indexing="ij")).reshape(3, -1).T * h   # (8, 3)

    def verts(tr, K, N):
        return np.broadcast_to(tr.wrench[:, None, None, :] + corners, (K, N, 8, 3))

    mu, _ = maps.at((8.0, 2.0))
    mu_x, _ = exact(task, maps, (8.0, 2.0), verts)
    assert np.array_equal(mu >= 0, mu_x >= 0)
    f = mu > -np.inf
    assert f.any() and np.allclose(mu[f], mu_x[f], atol=1e-9)


def test_quintic_is_rest_to_rest_and_points_do_not_depend_on_time():
    s, ds, dds = quintic(np.array([0.0, 1.0]))
    assert np.allclose(s, [0, 1]) and np.allclose(ds, 0) and np.allclose(dds, 0)
    task = task_with()
    smp = path_samples(task)
    a, b = trajectory(smp, (2.0, 3.0)), trajectory(smp, (7.0, 1.0))
    assert np.array_equal(a.pose, b.pose)
    assert a.time[-1] == pytest.approx(5.0) and b.time[-1] == pytest.approx(8.0)
    # Required wrench at rest is the weight held up: (0, m g, 0) (DESIGN.md sign).
    assert np.allclose(a.wrench[0], [0, 9.81, 0]) and np.allclose(a.wrench[-1], [0, 2.5 * 9.81, 0])
    # Finite-difference check of the sampled velocity (uniform tau, central difference).
    tr = trajectory(path_samples(task_with(points=2001)), (2.0, 3.0))
    v_fd = np.gradient(tr.pose[:2001, 0], tr.time[:2001])
    assert np.allclose(v_fd[1:-1], tr.velocity[1:2000, 0], atol=1e-5)


def test_path_sampling_variant():
    t = task_from_dict({"name": "t", "path": {"points": [[0.55, 0.8], [1.4, 1.5]]},
                        "segments": [{"mass": 1.0, "points": 11}], "time": {"sampling": "path"}})
    smp = path_samples(t)
    d = np.linalg.norm(np.diff(smp.pose[:, :2], axis=0), axis=1)
    assert np.allclose(d, d[0])              # uniform in path length
