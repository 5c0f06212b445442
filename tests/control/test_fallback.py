"""The compiled infeasible fallback (``_distribution_kernels.fallback``) against its numpy
reference (``tension._fallback_reference``): the same tensions on far-outside wrenches, on
wrenches just outside the AWS boundary and on empty tension sets, on every shipped robot,
directly and through the public paths (``distribute`` / FastDistributor, solve_closed_form)."""

import numpy as np
import pytest
from support import sample_configs, variant

from mcdpr_sim.analytic.aws import kernel_vector
from mcdpr_sim.control import tension
from mcdpr_sim.control.tension import (
    FEAS_TOL,
    Mode,
    Status,
    distribute,
    solve_closed_form,
    tension_problem,
)
from mcdpr_sim.robot import ROBOTS_DIR, resolve_robot

# Compiled vs numpy: the same steps, tolerances and tie-break in the same order; they differ
# only in the order of floating-point sums (loops vs BLAS), the 4 x 4 vertex solves (own LU vs
# LAPACK) and the LAPACK build behind lstsq: ~1e-13 relative on the vertices (rounded to
# 1e-10 N in both) and on tensions of ~100 N. 1e-9 N is the bound, far above that.
MATCH_TOL = 1e-9
N_FAR = 100         # per robot (5 shipped robots: 500 far-outside cases)
N_EDGE = 20         # per robot: boundary crossings, each tried at 3 distances outside

#: The shipped 4-cable robots (the closed form's fallback; other counts take the active set's).
ROBOT_NAMES = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml") if resolve_robot(p.stem).n_cables == 4)


def _config(robot, rng):
    """A configuration with the bases 1.6-3.5 m apart, the platform between them."""
    rho = robot.default_rho().copy()
    rho[-1] = rho[0] + rng.uniform(1.6, 3.5)
    pose = np.array([rng.uniform(rho[0] + 0.5, rho[-1] - 0.5), rng.uniform(0.4, 1.8), rng.uniform(-0.3, 0.3)])
    return rho, pose


def _both(prob, w):
    """(compiled, reference) fallback tensions and ``empty`` flags, with the tie-break along
    the kernel and without it (the SINGULAR branch's call)."""
    k, singular = kernel_vector(prob.W)
    assert not singular
    out = []
    for kk in (k, None):
        args = (prob.W, prob.C, prob.d, w, prob.tau_ref, kk, 2 * prob.n_cables)
        out.append((tension._fallback(*args), tension._fallback_reference(*args)))
    return out


def _check_direct(prob, w):
    worst = 0.0
    for (tau, empty), (tau_ref, empty_ref) in _both(prob, w):
        assert empty == empty_ref
        worst = max(worst, float(np.abs(tau - tau_ref).max()))
    assert worst <= MATCH_TOL, worst
    return worst


def _check_public(robot, rho, pose, w, mode, monkeypatch):
    """distribute (FastDistributor, compiled fallback) vs solve_closed_form on the numpy reference."""
    got = distribute(robot, rho, pose, w, mode=mode)
    with monkeypatch.context() as mp:
        mp.setattr(tension, "_fallback", tension._fallback_reference)
        ref = solve_closed_form(tension_problem(robot, rho, pose, mode), w)
    assert got.status == ref.status
    assert np.abs(got.tau - ref.tau).max() <= MATCH_TOL
    assert got.active == ref.active
    return got


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_compiled_fallback_matches_reference_far_outside(name, monkeypatch):
    """Wrenches of 30 N .. 20 kN in random directions (most far outside the AWS)."""
    robot = resolve_robot(name)
    rng = np.random.default_rng(15)
    n_out = 0
    for i in range(N_FAR):
        rho, pose = _config(robot, rng)
        mode = (Mode.TIPPING, Mode.CLASSIC)[i % 2]
        w = rng.normal(size=3)
        w *= 10 ** rng.uniform(1.5, 4.3) / np.linalg.norm(w)
        _check_direct(tension_problem(robot, rho, pose, mode), w)
        n_out += _check_public(robot, rho, pose, w, mode, monkeypatch).status == Status.INFEASIBLE
    assert n_out >= N_FAR // 2                            # the cases do exercise the fallback


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_compiled_fallback_matches_reference_just_outside(name, monkeypatch):
    """Wrenches just past the AWS boundary (relative distance 1e-9, 1e-6, 1e-3 along a ray
    from a feasible wrench), where the projection lands on a facet, an edge or a vertex.
    Not closer: the bisection converges onto the edge of the FEAS_TOL-tolerant interval
    (``tension._pick``), and within round-off (~1e-13 relative) of that edge the compiled and
    the numpy path may take different sides (FEASIBLE within FEAS_TOL vs the fallback, tensions
    ~1e-8 N apart), as the feasible path always could."""
    robot = resolve_robot(name)
    a = robot.arrays
    rng = np.random.default_rng(16)
    done = 0
    while done < N_EDGE:
        rho, pose = _config(robot, rng)
        mode = (Mode.TIPPING, Mode.CLASSIC)[done % 2]
        prob = tension_problem(robot, rho, pose, mode)
        tau = rng.uniform(a.tau_min, a.tau_max)
        if not (prob.C @ tau <= prob.d).all():
            continue
        w0, u = prob.W @ tau, rng.normal(size=3)
        lo, hi = 0.0, 1e4
        if distribute(robot, rho, pose, w0 + hi * u, mode=mode).found:
            continue
        for _ in range(60):                              # bisect the feasibility boundary
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if distribute(robot, rho, pose, w0 + mid * u, mode=mode).found else (lo, mid)
        for t in (hi * (1 + 1e-9), hi * (1 + 1e-6), hi * (1 + 1e-3)):
            w = w0 + t * u
            _check_direct(prob, w)
            _check_public(robot, rho, pose, w, mode, monkeypatch)
        done += 1


def test_compiled_fallback_matches_reference_on_empty_tension_sets(monkeypatch):
    """Bases too light to stand under 20 N pretension: C tau <= d is empty and both keep
    only the cable limits (``empty``), with the same tensions."""
    robot = variant(base_mass=0.5, tau_min=20.0, tau_max=60.0)
    rho, pose = sample_configs(np.random.default_rng(6), 30)
    n_empty = 0
    for r, p in zip(rho, pose):
        prob = tension_problem(robot, r, p)
        for w in ([0.0, 9.81, 0.0], [300.0, -200.0, 10.0]):
            _check_direct(prob, np.array(w))
            n_empty += tension._fallback(prob.W, prob.C, prob.d, np.array(w), prob.tau_ref, None, 8)[1]
            sol = _check_public(robot, r, p, np.array(w), Mode.TIPPING, monkeypatch)
            assert (sol.slack[:8] >= -FEAS_TOL).all()
    assert n_empty > 0


def test_compiled_fallback_is_deterministic():
    robot = resolve_robot("light_bases")
    rng = np.random.default_rng(17)
    for _ in range(20):
        rho, pose = _config(robot, rng)
        prob = tension_problem(robot, rho, pose)
        w = rng.normal(size=3) * 1e4
        k, _ = kernel_vector(prob.W)
        runs = [tension._fallback(prob.W, prob.C, prob.d, w, prob.tau_ref, k, 8)[0] for _ in range(2)]
        assert np.array_equal(runs[0], runs[1])
