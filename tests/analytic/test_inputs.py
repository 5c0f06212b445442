"""Bad numbers never come out as answers: NaN/inf or wrongly shaped arguments to the public
analytic functions raise AnalyticInputError naming the argument; finite arguments never give
NaN, and never +inf with status OK (property tests over random finite and non-finite inputs)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcdpr_sim.analytic.ats import ats, twist_margin
from mcdpr_sim.analytic.aws import Status, aws, capacity_margin
from mcdpr_sim.analytic.boundary import ray_exit
from mcdpr_sim.analytic.geometry import cable_lengths, wrench_matrix
from mcdpr_sim.analytic.inputs import AnalyticInputError
from mcdpr_sim.analytic.statics import tipping_moments
from mcdpr_sim.control.tension import Status as TStatus
from mcdpr_sim.control.tension import distribute
from mcdpr_sim.robot import default_robot

ROBOT = default_robot()
RHO, POSE, W = np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]), np.array([0.0, 9.81, 0.0])
BAD = [np.nan, np.inf, -np.inf]


def _calls():
    """(name, function of (rho, pose, vec)) for every public analytic entry point."""
    return {
        "capacity_margin": lambda r, p, v: capacity_margin(ROBOT, r, p, v),
        "twist_margin": lambda r, p, v: twist_margin(ROBOT, r, p, v),
        "distribute": lambda r, p, v: distribute(ROBOT, r, p, v),
        "distribute_qp": lambda r, p, v: distribute(ROBOT, r, p, v, solver="qp"),
        "ray_exit": lambda r, p, v: ray_exit(ROBOT, r, p, W, v),
        "aws": lambda r, p, v: aws(ROBOT, r, p),
        "ats": lambda r, p, v: ats(ROBOT, r, p),
        "wrench_matrix": lambda r, p, v: wrench_matrix(ROBOT, r, p),
        "cable_lengths": lambda r, p, v: cable_lengths(ROBOT, r, p),
        "tipping_moments": lambda r, p, v: tipping_moments(ROBOT, r, p, np.full(4, 10.0)),
    }


CALLS = _calls()
VEC_CALLS = ("capacity_margin", "twist_margin", "distribute", "distribute_qp", "ray_exit")


@pytest.mark.parametrize("name", sorted(CALLS))
@pytest.mark.parametrize("bad", BAD, ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("where", ["rho", "pose"])
def test_non_finite_configuration_is_named(name, bad, where):
    rho, pose = RHO.copy(), POSE.copy()
    (rho if where == "rho" else pose)[1] = bad
    with pytest.raises(AnalyticInputError, match=f"^{where}: must be finite"):
        CALLS[name](rho, pose, W)


@pytest.mark.parametrize("name", VEC_CALLS)
@pytest.mark.parametrize("vec", [[0.0, 9.81], [0.0, 9.81, 0.0, 1.0], [np.nan, 9.81, 0.0], [0.0, np.inf, 0.0]],
                         ids=["2-entries", "4-entries", "nan", "inf"])
def test_bad_wrench_or_twist_is_named(name, vec):
    with pytest.raises(AnalyticInputError, match=r"expected shape \(\.\.\., 3\)|must be finite"):
        CALLS[name](RHO, POSE, np.array(vec))


@pytest.mark.parametrize("rho, pose", [([0.0, 2.0, 3.0], POSE), ([0.0], POSE), (RHO, [1.0, 1.0]), ("a,b", POSE)],
                         ids=["3-rho", "1-rho", "2-pose", "text"])
def test_wrong_configuration_shapes_are_named(rho, pose):
    with pytest.raises(AnalyticInputError, match=r"^(rho|pose): expected"):
        capacity_margin(ROBOT, rho, pose, W)


finite = st.floats(-1e3, 1e3, allow_nan=False)
anything = st.one_of(st.floats(-1e3, 1e3, allow_nan=False), st.sampled_from(BAD))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(rho2=anything, x=anything, y=anything, phi=anything, fx=anything, fy=anything, m=anything)
def test_margins_never_nan_never_inf_ok(rho2, x, y, phi, fx, fy, m):
    rho, pose, w = np.array([0.0, rho2]), np.array([x, y, phi]), np.array([fx, fy, m])
    if not (np.isfinite(rho).all() and np.isfinite(pose).all() and np.isfinite(w).all()):
        with pytest.raises(AnalyticInputError):
            capacity_margin(ROBOT, rho, pose, w)
        with pytest.raises(AnalyticInputError):
            distribute(ROBOT, rho, pose, w)
        return
    res = capacity_margin(ROBOT, rho, pose, w)
    assert not np.isnan(res.mu) and not (np.isposinf(res.mu) and res.status == Status.OK)
    nu = twist_margin(ROBOT, rho, pose, w * 1e-3)
    assert not np.isnan(nu) and not np.isposinf(nu)
    sol = distribute(ROBOT, rho, pose, w)
    assert np.isfinite(sol.tau).all() or sol.status != TStatus.FEASIBLE
