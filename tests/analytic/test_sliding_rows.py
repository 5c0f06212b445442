"""Friction-held bases and dynamic base equilibrium in the analysis: sliding rows, base
accelerations, the fast AWS against the generic projection, the distributions, ray exits
through sliding facets, and bad input."""

import dataclasses
import tomllib

import numpy as np
import pytest
from support import sample_configs, sample_wrenches

from mcdpr_sim.analytic import geometry, statics
from mcdpr_sim.analytic.aws import Status, aws, capacity_margin, tension_set
from mcdpr_sim.analytic.boundary import ray_exits
from mcdpr_sim.analytic.inputs import AnalyticInputError
from mcdpr_sim.analytic.projection import capacity_margin_generic
from mcdpr_sim.control.tension import Status as TStatus
from mcdpr_sim.control.tension import distribute
from mcdpr_sim.robot import resolve_robot, shipped_robot_names
from mcdpr_sim.robot.description import ROBOTS_DIR, RobotFileError, robot_from_dict

# Both AWS methods are exact; they differ by round-off on wrenches of ~100 N (~1e-13 N). The
# issue asks for agreement to 1e-9.
MU_TOL = 1e-9
# Closed form vs QP: the QP (Clarabel, tolerances ~1e-8 relative) on tensions of ~100 N.
QP_TOL = 1e-6


def _robot(name: str, friction, base_mass=None, accel_max=None):
    """A shipped robot's file with friction (one value per base) and, optionally, other base masses."""
    with open(ROBOTS_DIR / f"{name}.toml", "rb") as f:
        d = tomllib.load(f)
    for b, mu in zip(d["bases"], friction):
        if mu is not None:
            b["friction"] = mu
        if base_mass is not None:
            b["mass"] = base_mass
    return robot_from_dict(d, source=f"{name}+friction")


def _rigid(robot):
    """The same robot with its bases held rigidly (no friction)."""
    return dataclasses.replace(robot, bases=tuple(dataclasses.replace(b, friction=None) for b in robot.bases))


#: Three robots with sliding rows that bind within their tension limits (mu_f 0.2 .. 0.8), and the
#: wrench scale of a sample that mixes inside and outside points.
ROBOTS = {
    "fastkit_8kg_mu0.2": (lambda: _robot("planar_fastkit", (0.2, 0.3), base_mass=8.0), 0.4),
    "light_bases_mu0.5": (lambda: _robot("light_bases", (0.5, 0.5)), 1.0),
    "asymmetric_mu0.8_0.3": (lambda: _robot("asymmetric", (0.8, 0.3)), 1.0),
}


def _configs(robot, rng, n):
    rho, pose = sample_configs(rng, n)
    if robot.name == "asymmetric":                      # its bases stand at 0.2 m and 2.0 .. : shift the sample
        rho = rho + np.array([0.2, 0.0])
        pose[:, 0] = np.clip(pose[:, 0], 0.8, rho[:, 1] - 0.8)
    return rho, pose


def test_sliding_rows_match_the_ground_reactions_and_the_compiled_rows():
    robot = ROBOTS["light_bases_mu0.5"][0]()
    rng = np.random.default_rng(3)
    rho, pose = _configs(robot, rng, 50)
    tau = rng.uniform(0, 200, (50, 4))
    acc = np.stack([np.zeros(50), rng.uniform(-3, 3, 50)], -1)
    hs = statics.base_halfspaces(robot, rho, pose, acc)
    names = statics.base_row_names(robot)
    assert names[4:] == ("mb1 slide -x", "mb1 slide +x", "mb2 slide -x", "mb2 slide +x")
    gr = statics.ground_reactions(robot, rho, pose, tau, acc)
    N = gr.normal_left + gr.normal_right
    viol = np.einsum("nkq,nq->nk", hs.G, tau) - hs.h           # <= 0 where the base holds
    for j in range(2):
        mu = robot.bases[j].friction
        np.testing.assert_allclose(viol[:, 4 + 2 * j], gr.horizontal[:, j] - mu * N[:, j], atol=1e-9)
        np.testing.assert_allclose(viol[:, 5 + 2 * j], -gr.horizontal[:, j] - mu * N[:, j], atol=1e-9)
    # The compiled rows of the fast method are the same rows, unit-normalised.
    ts = tension_set(robot, rho, pose, base_accel=acc)
    norm = np.linalg.norm(hs.G, axis=-1)
    np.testing.assert_allclose(ts.G, hs.G / norm[..., None], atol=1e-12)
    np.testing.assert_allclose(ts.h, hs.h / norm, atol=1e-10)


def test_dynamic_statics_balance_forces_and_moments_independently():
    """Newton-Euler on the base itself, with the ground reactions of ``ground_reactions``: the
    net force is m a along x and 0 along y, the net moment about the cog is 0."""
    robot = ROBOTS["light_bases_mu0.5"][0]()
    rng = np.random.default_rng(4)
    rho, pose = _configs(robot, rng, 20)
    tau = rng.uniform(0, 200, (20, 4))
    acc = rng.uniform(-3, 3, (20, 2))
    gr = statics.ground_reactions(robot, rho, pose, tau, acc)
    geo = geometry.cable_geometry(robot, rho, pose)
    a = robot.arrays
    for j in range(2):
        own = a.cable_base == j
        F = -(tau[:, own, None] * geo.u[:, own]).sum(1)                   # cables on the base
        m, (gx, gy) = a.base_mass[j], a.cog_local[j]
        cx = rho[:, j, None] + a.contact_x[j]                              # (n, 2) left, right
        fx = F[:, 0] + gr.horizontal[:, j]
        fy = F[:, 1] + gr.normal_left[:, j] + gr.normal_right[:, j] - m * a.gravity
        np.testing.assert_allclose(fx, m * acc[:, j], atol=1e-9)
        np.testing.assert_allclose(fy, 0.0, atol=1e-9)
        g = np.stack([rho[:, j] + gx, np.full(20, gy)], -1)
        M = (cx[:, 0] - g[:, 0]) * gr.normal_left[:, j] + (cx[:, 1] - g[:, 0]) * gr.normal_right[:, j] \
            + g[:, 1] * gr.horizontal[:, j]
        for i in np.flatnonzero(own):
            Fi = -tau[:, i, None] * geo.u[:, i]
            M += geometry.cross2(geo.exits[:, i] - g, Fi)
        np.testing.assert_allclose(M, 0.0, atol=1e-9)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_fast_aws_with_sliding_agrees_with_the_generic_projection(name):
    make, scale = ROBOTS[name]
    robot = make()
    rng = np.random.default_rng(11)
    n = 350                                             # x 3 robots = 1050 configurations
    rho, pose = _configs(robot, rng, n)
    w = sample_wrenches(rng, n, scale)
    acc = np.stack([np.zeros(n), rng.uniform(-2, 2, n)], -1)
    acc[: n // 3] = 0.0                                 # a third quasi-static
    fast = capacity_margin(robot, rho, pose, w, base_accel=acc)
    mu_g, st_g = capacity_margin_generic(robot, rho, pose, w, base_accel=acc)
    np.testing.assert_array_equal(fast.status, st_g)
    ok = fast.status == Status.OK
    assert ok.mean() > 0.9
    np.testing.assert_allclose(fast.mu[ok], mu_g[ok], rtol=0, atol=MU_TOL)
    inside = (fast.mu > 0).mean()
    assert 0.1 < inside < 0.9, f"sample should mix inside and outside points, got {inside:.2f} inside"
    # The sliding rows bind: without them (rigid bases) the margin is larger somewhere.
    rigid = capacity_margin(_rigid(robot), rho, pose, w, base_accel=acc)
    assert (rigid.mu[ok] > fast.mu[ok] + 1e-6).mean() > 0.05
    # One configuration at a time (the scalar compiled path) gives the same numbers, bit for bit.
    for i in range(0, n, 35):
        one = capacity_margin(robot, rho[i], pose[i], w[i], base_accel=acc[i])
        assert one.status == fast.status[i] and (one.mu == fast.mu[i] or (np.isinf(one.mu) and np.isinf(fast.mu[i])))


def test_offsets_are_affine_in_the_base_acceleration_and_normals_fixed():
    robot = ROBOTS["light_bases_mu0.5"][0]()
    rng = np.random.default_rng(5)
    rho, pose = _configs(robot, rng, 40)
    A = [aws(robot, rho, pose, base_accel=np.array([0.0, a])) for a in (0.0, 1.0, 2.5)]
    n0, o0 = A[0].halfspaces.normals, A[0].halfspaces.offsets
    fin = np.isfinite(o0)
    for res in A[1:]:
        np.testing.assert_array_equal(res.halfspaces.normals, n0)
    with np.errstate(invalid="ignore"):                 # inf - inf on the invalid half-spaces
        slope = A[1].halfspaces.offsets - o0
    np.testing.assert_allclose(A[2].halfspaces.offsets[fin], (o0 + 2.5 * slope)[fin], atol=1e-9)


def test_closed_form_and_qp_agree_with_sliding_rows():
    robot = ROBOTS["light_bases_mu0.5"][0]()
    rng = np.random.default_rng(6)
    rho, pose = _configs(robot, rng, 60)
    w = sample_wrenches(rng, 60, 0.3)
    acc = np.stack([np.zeros(60), rng.uniform(-2, 2, 60)], -1)
    cf = distribute(robot, rho, pose, w, base_accel=acc, tipping_margin=0.0)
    qp = distribute(robot, rho, pose, w, base_accel=acc, solver="qp", tipping_margin=0.0)
    feas = (cf.status == TStatus.FEASIBLE) & (qp.status == TStatus.FEASIBLE)
    assert feas.sum() >= 20
    np.testing.assert_allclose(cf.tau[feas], qp.tau[feas], atol=QP_TOL)
    # The distributed tensions keep every base inside its friction cone.
    gr = statics.ground_reactions(robot, rho[feas], pose[feas], cf.tau[feas], acc[feas])
    N = gr.normal_left + gr.normal_right
    assert (np.abs(gr.horizontal) <= np.array([0.5, 0.5]) * N + 1e-9).all()
    # The compiled scalar path equals the batched closed form.
    for i in np.flatnonzero(feas)[:10]:
        one = distribute(robot, rho[i], pose[i], w[i], base_accel=acc[i], tipping_margin=0.0)
        np.testing.assert_allclose(one.tau, cf.tau[i], atol=1e-9)


def test_ray_exit_through_a_sliding_facet_names_base_and_direction():
    """Pull the platform toward -x: the left base's cables drag it toward +x (toward the
    platform) until friction gives out ("mb1 slide +x"); toward +x the right base slides -x."""
    robot = _robot("light_bases", (0.1, 0.1))
    rho, pose = np.array([0.0, 3.0]), np.array([1.0, 0.6, 0.0])
    w0 = np.array([0.0, robot.platform.mass * 9.81, 0.0])
    seen = set()
    for d in ([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]):
        ex = ray_exits(robot, rho, pose, w0, np.array(d))[0]
        assert "sliding" in ex.kinds, ex
        name = [c for c, k in zip(ex.constraints, ex.kinds) if k == "sliding"][0]
        base, direction = name.split()[0], name.split()[-1]
        # At the exit the distributed tensions put that base on its friction cone, pushed toward `direction`.
        sol = distribute(robot, rho, pose, w0 + 0.999 * (ex.wrench - w0), tipping_margin=0.0)
        gr = statics.ground_reactions(robot, rho, pose, sol.tau)
        j = robot.base_index(base)
        N = gr.normal_left[j] + gr.normal_right[j]
        # The cables' horizontal pull on the base is -H: its sign is the sliding direction.
        assert np.sign(-gr.horizontal[j]) == (1 if direction == "+x" else -1)
        assert abs(gr.horizontal[j]) > 0.95 * 0.1 * N
        seen.add(name)
    assert seen == {"mb1 slide +x", "mb2 slide -x"}


def test_rigid_bases_are_unchanged():
    """A robot without friction has no sliding rows and the margin does not depend on them."""
    rng = np.random.default_rng(8)
    for name in shipped_robot_names():
        robot = _rigid(resolve_robot(name))
        assert not any(" slide " in r for r in statics.base_row_names(robot))
        assert tension_set(robot, robot.default_rho(), np.array([1.0, 1.0, 0.0])).G.shape[-2] == 2 * robot.n_bases
    robot = ROBOTS["light_bases_mu0.5"][0]()
    rho, pose = _configs(robot, rng, 30)
    w = sample_wrenches(rng, 30)
    # Friction so high that it never binds: the margin of the rigid robot, to round-off.
    sticky = dataclasses.replace(robot, bases=tuple(dataclasses.replace(b, friction=10.0) for b in robot.bases))
    np.testing.assert_allclose(capacity_margin(sticky, rho, pose, w).mu, capacity_margin(_rigid(robot), rho, pose, w).mu,
                               atol=1e-9)


def test_bad_base_accelerations_are_named():
    robot = ROBOTS["light_bases_mu0.5"][0]()
    rho, pose = np.array([0.0, 3.0]), np.array([1.5, 1.0, 0.0])
    for bad in ([0.0, np.nan], [0.0, 1e9], [1.0], "x"):
        with pytest.raises(AnalyticInputError, match="base_accel"):
            capacity_margin(robot, rho, pose, np.zeros(3), base_accel=bad)
        with pytest.raises(AnalyticInputError, match="base_accel"):
            tension_set(robot, rho, pose, base_accel=bad)


@pytest.mark.parametrize("field, value, match", [
    ("friction", -0.3, "friction"), ("friction", 0.0, "friction"), ("friction", "high", "friction"),
    ("accel_max", 0.0, "accel_max"), ("accel_max", -1.0, "accel_max"), ("accel_max", 4.0, "accel_max"),
    ("drive_force_max", 0.0, "drive_force_max"),
])
def test_bad_friction_fields_are_refused_at_load_time(field, value, match):
    with open(ROBOTS_DIR / "light_bases.toml", "rb") as f:
        d = tomllib.load(f)
    d["bases"][1]["friction"] = 0.3
    d["bases"][1][field] = value                    # accel_max 4 > mu_f g = 2.9 m/s^2
    with pytest.raises(RobotFileError, match=rf"bases\[1\]\.{match}"):
        robot_from_dict(d)


def test_a_base_friction_cannot_hold_at_rest_is_refused():
    with open(ROBOTS_DIR / "light_bases.toml", "rb") as f:
        d = tomllib.load(f)
    d["bases"][0]["friction"] = 0.1                 # 8 kg: 7.8 N of friction against 2 x 10 N of pretension
    for c in d["cables"]:
        c["tau_min"] = 10.0
    with pytest.raises(RobotFileError, match=r"bases\[0\]\.friction.*minimum tensions"):
        robot_from_dict(d)
    d["bases"][0]["accel_max"] = 1.0
    with pytest.raises(RobotFileError, match=r"bases\[0\]\.accel_max.*passive"):
        robot_from_dict(d)
