"""The planner for 5 to 8 cables (one active base): maps from the exact AWS facets of
``analytic.aws_any`` against the independent per-configuration margin, the facet branch against
the fast path on a 4-cable robot, and a plan end to end."""

import numpy as np
import pytest

from mcdpr_sim.analytic.ats import twist_margin
from mcdpr_sim.analytic.aws_any import capacity_margin_any, worst_case_halfspaces
from mcdpr_sim.robot import default_robot
from mcdpr_sim.robot.description import ROBOTS_DIR, load_robot
from planners.maps import _aws_halfspaces, _lines, build_maps
from planners.planner import check_plannable, plan_task
from planners.task import task_from_dict
from planners.trajectory import trajectory

SIX = load_robot(ROBOTS_DIR / "six_cables.toml")
#: The maps fold the same exact facets with the time law: agreement to round-off of ~100 N values.
MU_TOL = 1e-9


def task_with(box=(0.0, 0.0, 0.0), rho_step=0.1, points=8, t_step=0.1):
    return task_from_dict({
        "name": "t", "path": {"points": [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]},
        "segments": [{"mass": 1.0, "points": points}, {"mass": 2.5, "points": points}],
        "time": {"t_max": 10.0, "t_step": t_step}, "rws": {"box": list(box)}, "rts": {"box": [0.0, 0.0, 0.0]},
        "planner": {"rho_step": rho_step}})


def _exact(robot, maps, times, box, accel_max):
    tr = trajectory(maps.samples, times)
    K, N = len(tr.time), len(maps.rho_grid)
    rho = np.broadcast_to(robot.default_rho(), (K, N, robot.n_bases)).copy()
    rho[..., robot.active_base] = maps.rho_grid
    pose = np.broadcast_to(tr.pose[:, None], (K, N, 3))
    corners = np.array(np.meshgrid(*[[-1, 1]] * 3, indexing="ij")).reshape(3, -1).T * np.asarray(box)
    w = np.broadcast_to(tr.wrench[:, None, None, :] + corners, (K, N, 8, 3))
    if np.isinf(accel_max):
        mu = capacity_margin_any(robot, rho, pose, w).mu
    else:
        acc = np.zeros_like(rho)
        acc[..., robot.active_base] = accel_max
        mu = np.minimum(capacity_margin_any(robot, rho, pose, w, base_accel=acc).mu,
                        capacity_margin_any(robot, rho, pose, w, base_accel=-acc).mu)
    nu = twist_margin(robot, rho, pose, np.broadcast_to(tr.twist[:, None], (K, N, 3)))
    return mu, nu


@pytest.mark.parametrize("times, box, accel_max", [((6.0, 1.0), (0.0, 0.0, 0.0), np.inf),
                                                   ((3.0, 2.0), (2.0, 3.0, 0.2), np.inf),
                                                   ((6.0, 1.5), (0.0, 0.0, 0.0), 1.0)])
def test_six_cable_maps_equal_the_exact_margin(times, box, accel_max):
    maps = build_maps(SIX, task_with(box=box, rho_step=0.25, points=6), reachable=False, workers=1,
                      accel_max=accel_max)
    mu, nu = maps.at(times)
    mu_x, nu_x = _exact(SIX, maps, times, box, accel_max)
    f = mu > -np.inf
    assert 0.2 < f.mean() < 0.95                                    # feasible and infeasible cells
    np.testing.assert_allclose(mu[f], mu_x[f], rtol=0, atol=MU_TOL)
    assert np.all(mu_x[~f] < MU_TOL)                                # same sign elsewhere
    need = maps.mu.x_lo <= maps.mu.x_hi                             # nu is computed there only
    assert np.array_equal((nu >= 0)[need], (nu_x >= 0)[need])


def test_facet_branch_gives_the_fast_paths_intervals_on_four_cables():
    robot = default_robot()
    maps = build_maps(robot, task_with(rho_step=0.1), reachable=False, workers=1)
    s = maps.samples
    K, N = s.n_points, len(maps.rho_grid)
    kk, rr = np.repeat(np.arange(K), N), np.tile(np.arange(N), K)
    rho = np.zeros((K * N, 2))
    rho[:, 1] = maps.rho_grid[rr]
    c, e = s.wrench_affine()
    for A in (np.inf, 2.0):
        fast = _lines(*_aws_halfspaces(robot, rho, s.pose[kk], 1, A), c[kk], e[kk], np.zeros(3), (0.01, 100.0), 2)
        facet = _lines(*worst_case_halfspaces(robot, rho, s.pose[kk], 1, A), c[kk], e[kk], np.zeros(3),
                       (0.01, 100.0), 2)
        ok = fast[2] <= fast[3]
        assert 0.2 < ok.mean() < 0.95
        np.testing.assert_array_equal(ok, facet[2] <= facet[3])
        # Interval ends are ratios a / b of the same facets: relative round-off.
        np.testing.assert_allclose(facet[2][ok], fast[2][ok], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(facet[3][ok], fast[3][ok], rtol=1e-9, atol=1e-12)


def test_six_cables_plan_end_to_end():
    task = task_with(rho_step=0.05, t_step=0.5)
    check_plannable(SIX, task)
    res = plan_task(SIX, task, workers=1)
    assert res.time_sets.any_feasible and {"P1", "P2", "P3"} <= set(res.schemes)
    for sc in res.schemes.values():
        assert sc.feasible and np.all(np.isfinite(sc.beta)) and np.all(sc.mu >= 0)


def test_planner_takes_eight_cables_and_refuses_no_active_base():
    import dataclasses

    from support import many_cable_robot

    from mcdpr_sim.robot.errors import InputError
    robot = many_cable_robot(8)
    assert robot.n_cables == 8
    check_plannable(robot, task_with())                             # 8 cables, 4 a base: taken
    with pytest.raises(InputError, match="no active base"):
        check_plannable(dataclasses.replace(robot, bases=tuple(dataclasses.replace(b, role="passive")
                                                                for b in robot.bases)), task_with())


@pytest.mark.parametrize("robot", ["six_cables", "two_active"])
def test_cli_margin_takes_the_issue17_robots(robot, capsys):
    import json

    from mcdpr_sim.cli import main
    assert main(["margin", "--robot", robot, "--rho", "0,2", "--pose", "1,1,0", "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["aws_status"] == "OK" and out["mu"] > 0


def test_cli_refuses_five_cables_on_a_base_at_load_time(tmp_path, capsys):
    from mcdpr_sim.cli import main
    text = (ROBOTS_DIR / "six_cables.toml").read_text()
    # Move c12 and c32 (exits "upper" and "middle", which mb1 has too) to mb1: 5 cables on one base.
    for name in ("c12", "c32"):
        moved = text.replace(f'name = "{name}"\nbase = "mb2"', f'name = "{name}"\nbase = "mb1"')
        assert moved != text, f"{name} not found on mb2 in six_cables.toml"
        text = moved
    bad = tmp_path / "five_on_a_base.toml"
    bad.write_text(text)
    for argv in (["plan", "--robot", str(bad), "--out", str(tmp_path / "p")],
                 ["margin", "--robot", str(bad), "--rho", "0,2", "--pose", "1,1,0"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "carries 5 cables" in err and "Traceback" not in err
