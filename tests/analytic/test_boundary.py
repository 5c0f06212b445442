"""Ray exits from the AWS: the scale where mu crosses zero and the constraints named."""

import numpy as np
import pytest
from scipy.optimize import linprog
from support import sample_configs, variant

from mcdpr_sim.analytic.aws import capacity_margin, tension_set
from mcdpr_sim.analytic.boundary import ray_exit
from mcdpr_sim.robot import default_robot


@pytest.mark.parametrize("robot", [default_robot(), variant(base_mass=8.0)], ids=["default", "light"])
def test_exit_scale_is_where_mu_crosses_zero_and_names_tight_rows(robot):
    rng = np.random.default_rng(30)
    rho, pose = sample_configs(rng, 60)
    w0 = np.array([0.0, 9.81, 0.0])
    kinds = set()
    for i in range(60):
        if capacity_margin(robot, rho[i], pose[i], w0).mu <= 0.05:
            continue
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        ex = ray_exit(robot, rho[i], pose[i], w0, d)
        assert np.isfinite(ex.s_star) and ex.s_star > 0
        before = capacity_margin(robot, rho[i], pose[i], w0 + 0.999 * ex.s_star * d).mu
        after = capacity_margin(robot, rho[i], pose[i], w0 + 1.001 * ex.s_star * d).mu
        assert before > 0 > after
        # The named rows are tight for the tensions that produce the exit wrench (LP, independent).
        ts = tension_set(robot, rho[i], pose[i])
        res = linprog(np.zeros(4), A_ub=ts.C, b_ub=ts.d, A_eq=ts.W, b_eq=ex.wrench, bounds=[(None, None)] * 4)
        assert res.status == 0
        slack = ts.d - ts.C @ res.x
        names = [f"{c.name} upper" for c in robot.cables] + [f"{c.name} lower" for c in robot.cables] + \
                [f"{b.name} {side} tipping" for b in robot.bases for side in ("left", "right")]
        for n in ex.constraints:
            assert slack[names.index(n)] < 1e-6, (n, slack)
        kinds.update(ex.kinds)
    assert {"saturation", "slack"} <= kinds
    if robot.bases[0].mass < 100:
        assert "tipping" in kinds
