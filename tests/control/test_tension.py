"""Tension distribution: closed form (q = 4) vs QP (cvxpy + Clarabel), properties of
the optimum, the infeasible fallback, the classic (no tipping) mode, bad input."""

import dataclasses

import numpy as np
import pytest
from support import sample_configs, sample_wrenches, variant

from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.analytic.statics import tipping_moments
from mcdpr_sim.control.tension import (
    ACTIVE_TOL,
    FEAS_TOL,
    TIPPING_MARGIN,
    Mode,
    Status,
    distribute,
    solve_closed_form,
    solve_qp,
    tension_problem,
)
from mcdpr_sim.robot import default_robot

# Closed form vs QP: the issue asks for 1e-6 N. The closed form is exact to round-off
# (~1e-13 N); Clarabel at tolerances 1e-11 lands within ~1e-8 N.
AGREE_TOL = 1e-6
# W tau = w: the closed form adds tau0 + lam k, round-off on ~100 N wrenches ~1e-13.
WRENCH_TOL = 1e-9
# Fallback tensions: Clarabel's least-squares step is accurate to ~sqrt(gap tolerance)
# (~1e-5 N) where the projection on the AWS lands on an edge with a weakly active row
# (a multiplier near zero); typically the two agree to ~1e-7 N.
FALLBACK_TOL = 1e-4
# Wrenches this close to the AWS boundary (margin in N / N m) are ambiguous for an
# interior-point solver; agreement on feasibility is asserted away from it.
BOUNDARY = 1e-6

ROBOTS = {
    "default": default_robot,                              # heavy bases: tipping never binds
    "light": lambda: variant(base_mass=8.0),               # tipping binds
    "pretension": lambda: variant(tau_min=5.0, tau_max=60.0),
}
N_QP = 400          # per robot: the QP takes 1-3 ms a solve (test budget ~30 s)
N_CF = 3000         # per robot: the closed form is vectorised


def _feasible_requests(robot, rng, n, mode=Mode.TIPPING, tipping_margin=TIPPING_MARGIN):
    """n configurations with wrenches W tau of tensions tau drawn inside C tau <= d."""
    rho, pose, tau = [], [], []
    a = robot.arrays
    while sum(len(t) for t in tau) < n:
        r, p = sample_configs(rng, n)
        prob = tension_problem(robot, r, p, mode)
        t = rng.uniform(a.tau_min, a.tau_max, (n, robot.n_cables))
        ok = (np.einsum("bmq,bq->bm", prob.C, t) <= prob.d).all(-1)
        rho.append(r[ok]), pose.append(p[ok]), tau.append(t[ok])
    rho, pose, tau = (np.concatenate(x)[:n] for x in (rho, pose, tau))
    prob = tension_problem(robot, rho, pose, mode, tipping_margin=tipping_margin)
    return rho, pose, prob, np.einsum("bij,bj->bi", prob.W, tau)


def _one(prob, i):
    """The i-th configuration of a batched problem as an unbatched one."""
    return dataclasses.replace(prob, W=prob.W[i], C=prob.C[i], d=prob.d[i], tau_ref=prob.tau_ref[i],
                               degenerate=prob.degenerate[i])


@pytest.mark.parametrize("margin", [TIPPING_MARGIN, 0.0])
@pytest.mark.parametrize("name", ROBOTS)
def test_closed_form_matches_qp_on_feasible_wrenches(name, margin):
    robot = ROBOTS[name]()
    _, _, prob, w = _feasible_requests(robot, np.random.default_rng(1), N_QP, tipping_margin=margin)
    assert prob.tipping_margin == margin
    cf = solve_closed_form(prob, w)
    qp = solve_qp(prob, w)
    assert (cf.status == Status.FEASIBLE).all() and (qp.status == Status.FEASIBLE).all()
    assert np.abs(cf.tau - qp.tau).max() <= AGREE_TOL


@pytest.mark.parametrize("margin", [TIPPING_MARGIN, 0.0])
@pytest.mark.parametrize("name", ROBOTS)
def test_closed_form_solutions_are_exact_and_optimal(name, margin):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(2)
    _, _, prob, w = _feasible_requests(robot, rng, N_CF, tipping_margin=margin)
    res = solve_closed_form(prob, w)
    assert (res.status == Status.FEASIBLE).all()
    assert np.isfinite(res.tau).all()
    assert res.residual.max() <= WRENCH_TOL
    assert res.violation.max() <= FEAS_TOL
    # The rows the optimum is judged against: the tipping rows tightened by the margin
    # where that leaves room (module doc, "Tipping margin"); elsewhere s* fixes one point.
    d = prob.d.copy()
    d[:, 8:] -= margin * np.abs(prob.d[:, 8:])
    lo, hi = _margin_interval(prob, w, margin)
    room = lo <= hi
    assert room.mean() > 0.9
    if name == "light":                                    # tipping binds for a good share
        tight = (d - np.einsum("bmq,bq->bm", prob.C, res.tau))[:, 2 * robot.n_cables:] <= ACTIVE_TOL
        assert tight.any(-1).mean() > 0.2
    # Optimality: the objective |tau - tau_ref|^2 does not decrease along +-k
    # wherever that move stays feasible (1-D convex problem: a local test suffices).
    from mcdpr_sim.analytic.aws import kernel_vector
    k, _ = kernel_vector(prob.W)
    f0 = ((res.tau - prob.tau_ref) ** 2).sum(-1)
    for step in (1e-4, -1e-4):
        t = res.tau + step * k
        ok = (np.einsum("bmq,bq->bm", prob.C, t) <= d).all(-1) & room
        f = ((t - prob.tau_ref) ** 2).sum(-1)
        assert (f[ok] >= f0[ok] - 1e-9).all()
    # The scalar fast path gives the same tensions as the batch.
    for i in rng.choice(N_CF, 200, replace=False):
        one = solve_closed_form(_one(prob, i), w[i])
        assert one.status == Status.FEASIBLE
        assert np.abs(one.tau - res.tau[i]).max() <= 1e-9
        assert set(one.active) == set(res[i].active)


@pytest.mark.parametrize("name", ROBOTS)
def test_feasibility_matches_aws_and_qp(name):
    robot = ROBOTS[name]()
    rng = np.random.default_rng(3)
    n = 1500
    rho, pose = sample_configs(rng, n)
    scale = {"default": 1.0, "light": 0.4, "pretension": 1.0}[name]
    w = sample_wrenches(rng, n, scale)
    prob = tension_problem(robot, rho, pose)
    cf = solve_closed_form(prob, w)
    mu = capacity_margin(robot, rho, pose, w).mu
    clear = np.abs(mu) > BOUNDARY
    assert 0.1 < (mu > 0).mean() < 0.9                     # the sample mixes both cases
    assert ((cf.status == Status.FEASIBLE) == (mu > 0))[clear].all()
    # The tipping margin moves choices only: the same statuses and the same fallback as without it.
    old = solve_closed_form(tension_problem(robot, rho, pose, tipping_margin=0.0), w)
    assert np.array_equal(cf.status, old.status)
    assert np.array_equal(cf.tau[cf.status != Status.FEASIBLE], old.tau[old.status != Status.FEASIBLE])
    inf = cf.status == Status.INFEASIBLE
    # Fallback: within the constraints, and |W tau - w| is at least the distance
    # to the most violated facet plane (-mu); a feasible wrench is met exactly.
    assert cf.violation[inf].max() <= FEAS_TOL
    assert (cf.residual[inf] >= -mu[inf] - 1e-9).all()
    assert cf.residual[~inf].max() <= WRENCH_TOL
    # QP on a subset: same status, same tensions, also for the fallback.
    sub = rng.choice(np.flatnonzero(clear), N_QP, replace=False)
    for i in sub:
        qp = solve_qp(_one(prob, i), w[i])
        assert qp.status == cf.status[i]
        if qp.status == Status.FEASIBLE:
            assert np.abs(qp.tau - cf.tau[i]).max() <= AGREE_TOL
            continue
        # Fallback: the same least wrench error (the QP's objective accuracy), the same
        # tensions to FALLBACK_TOL, the same active rows up to near ties.
        assert qp.residual == pytest.approx(cf.residual[i], abs=1e-7, rel=1e-7)
        assert np.abs(qp.tau - cf.tau[i]).max() <= FALLBACK_TOL, (i, qp.tau, cf.tau[i])
        differ = [prob.names.index(r) for r in set(qp.active) ^ set(cf[i].active)]
        assert (np.maximum(qp.slack[differ], cf.slack[i][differ]) <= FALLBACK_TOL).all()


def _margin_interval(prob, w, margin):
    """Feasible lambda interval (lo, hi) of every row, with the tipping rows tightened by margin
    times their gravity moment (unit-row offsets |d|), straight from C, d and the kernel."""
    from mcdpr_sim.analytic.aws import kernel_vector
    k, _ = kernel_vector(prob.W)
    tau0 = np.einsum("bji,bj->bi", prob.W, np.linalg.solve(prob.W @ np.swapaxes(prob.W, -1, -2), w[..., None])[..., 0])
    d = prob.d.copy()
    d[:, 8:] -= margin * np.abs(prob.d[:, 8:])
    a = np.einsum("bmq,bq->bm", prob.C, k)
    b = d - np.einsum("bmq,bq->bm", prob.C, tau0)
    r = b / np.where(a == 0.0, 1.0, a)
    return np.where(a < 0, r, -np.inf).max(-1), np.where(a > 0, r, np.inf).min(-1)


def _moment_slack(robot, rho, pose, tau):
    """Tipping-moment slack (..., 2p) N m (left, right contact per base; >= 0 standing) and the
    base weight's moment about each contact, m_b g |x_cog - x_contact| (..., 2p) N m."""
    m_l, m_r = tipping_moments(robot, rho, pose, tau)
    slack = np.stack([-m_l, m_r], -1).reshape(m_l.shape[:-1] + (-1,))
    a = robot.arrays
    arm = np.abs(a.cog_local[:, 0, None] - a.contact_x)                    # (p, 2) m, frame of the base
    return slack, (a.base_mass * a.gravity)[:, None] * arm


def test_tipping_margin_keeps_light_bases_off_their_tipping_rows():
    """Light bases: where the interval with every tipping row tightened by TIPPING_MARGIN of
    its gravity moment is non-empty, each base keeps that much tipping-moment slack (N m,
    from statics, not from the rows); without the margin many sit exactly on a row. Where
    it is empty the base keeps the largest fraction s* < margin the cable limits allow."""
    robot = variant(base_mass=8.0)
    rho, pose, prob, w = _feasible_requests(robot, np.random.default_rng(8), 3000)
    res = solve_closed_form(prob, w)
    old = solve_closed_form(tension_problem(robot, rho, pose, tipping_margin=0.0), w)
    assert res.found.all() and old.found.all()
    assert res.residual.max() <= WRENCH_TOL and res.violation.max() <= FEAS_TOL
    lo, hi = _margin_interval(prob, w, TIPPING_MARGIN)
    room = lo <= hi
    assert 0.5 < room.mean() < 1.0                        # both cases occur
    slack, moment = _moment_slack(robot, rho, pose, res.tau)
    need = TIPPING_MARGIN * moment.reshape(-1)
    assert (slack[room] >= need - 1e-9).all()
    slack0, _ = _moment_slack(robot, rho, pose, old.tau)
    on_row = (slack0[room] <= 1e-7).any(-1)
    assert on_row.mean() > 0.1                            # the old choice sat on a tipping row
    # The unit rows say the same: slack d - C tau >= margin |d| on each tipping row.
    assert (res.slack[room][:, 8:] >= TIPPING_MARGIN * np.abs(prob.d[room][:, 8:]) - 1e-9).all()
    # No room for the full margin: the fraction kept is s* in (0, margin), strictly positive
    # for wrenches strictly inside the AWS, and no choice moved where it had the margin already.
    frac = (res.slack[~room][:, 8:] / np.abs(prob.d[~room][:, 8:])).min(-1)
    assert (frac > 0.0).all() and (frac < TIPPING_MARGIN).all()
    frac0 = (old.slack[:, 8:] / np.abs(prob.d[:, 8:])).min(-1)
    kept = frac0 >= TIPPING_MARGIN
    assert np.abs(res.tau[kept] - old.tau[kept]).max() <= 1e-9


def test_tipping_margin_keeps_tensions_continuous():
    """Along a wrench ray through the band where the full margin no longer fits, the tensions
    change at most in proportion to the wrench step (no jump at the band's edge)."""
    robot = variant(base_mass=8.0)
    rng = np.random.default_rng(9)
    rho, pose, prob, w = _feasible_requests(robot, rng, 40)
    worst = 0.0
    seen = 0
    for i in range(len(w)):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        s = np.linspace(0.0, 30.0, 3001)
        ws = w[i] + s[:, None] * direction
        n = len(s)
        pr = tension_problem(robot, np.tile(rho[i], (n, 1)), np.tile(pose[i], (n, 1)))
        res = solve_closed_form(pr, ws)
        ok = res.found
        lo, hi = _margin_interval(pr, ws, TIPPING_MARGIN)
        band = ok & ~(lo <= hi)
        seen += band.any()
        pair = ok[1:] & ok[:-1]
        step = np.abs(np.diff(res.tau, axis=0)).max(-1)[pair] / (s[1] - s[0])
        worst = max(worst, step.max(initial=0.0))
    assert seen >= 5
    assert worst < 50.0                                   # N of tension per N of wrench, smooth


def test_tipping_margin_options():
    robot = variant(base_mass=8.0)
    rho, pose, w = np.array([0.0, 2.5]), np.array([1.2, 1.0, 0.1]), np.array([5.0, 15.0, 0.5])
    for bad in (-0.1, np.nan, np.inf):
        with pytest.raises(ValueError, match="tipping_margin"):
            distribute(robot, rho, pose, w, tipping_margin=bad)
    # CLASSIC has no tipping rows: the margin changes nothing.
    a = distribute(robot, rho, pose, w, mode=Mode.CLASSIC)
    b = distribute(robot, rho, pose, w, mode=Mode.CLASSIC, tipping_margin=0.3)
    assert np.array_equal(a.tau, b.tau)
    assert tension_problem(robot, rho, pose, Mode.CLASSIC).tipping_margin == 0.0
    # The controller passes its option through.
    from mcdpr_sim.control.controller import Controller, ControllerConfig
    ctl = Controller(robot, ControllerConfig(tipping_margin=0.0))
    ref = distribute(robot, rho, pose, w, tipping_margin=0.0)
    assert np.array_equal(ctl.tensions(rho, pose, w).tau, ref.tau)
    assert Controller(robot).tipping_margin == TIPPING_MARGIN


def test_classic_mode_can_tip_a_light_base_default_mode_does_not():
    robot = variant(base_mass=8.0)
    rho, pose, prob, w = _feasible_requests(robot, np.random.default_rng(4), 1000)
    safe = solve_closed_form(prob, w)
    classic = distribute(robot, rho, pose, w, mode=Mode.CLASSIC)
    assert safe.found.all() and classic.found.all()        # both meet the wrench
    assert classic.residual.max() <= WRENCH_TOL
    def standing(tau):
        m_l, m_r = tipping_moments(robot, rho, pose, tau)
        return ((m_l <= 1e-7) & (m_r >= -1e-7)).all(-1)
    assert standing(safe.tau).all()
    tips = ~standing(classic.tau)
    assert tips.mean() > 0.1                               # the middle tensions tip light bases often
    # Where the classic tensions tip a base, the default mode holds a tipping row at its
    # margin (tightened by TIPPING_MARGIN of its gravity moment) or closer.
    held = safe.slack[:, 8:] <= TIPPING_MARGIN * np.abs(prob.d[:, 8:]) + ACTIVE_TOL
    assert held[tips].any(-1).all()


def test_wrench_outside_through_a_lower_tension_facet_names_that_cable():
    """w = W tau_b + eps n: tau_b has cable i at tau_min and one other row j tight with
    the opposite sign along k (so W tau_b is on the AWS boundary), n the outward normal
    of that Fourier-Motzkin facet. The fallback returns tau_b and names cable i lower."""
    from mcdpr_sim.analytic.aws import kernel_vector
    robot = default_robot()
    rng = np.random.default_rng(5)
    names = [c.name for c in robot.cables]
    a = robot.arrays
    rho, pose = sample_configs(rng, 40)
    done = 0
    for r, p in zip(rho, pose):
        prob = tension_problem(robot, r, p)
        k, _ = kernel_vector(prob.W)
        i = int(rng.integers(4))
        for j in range(8):                                 # rows: 0-3 upper, 4-7 lower
            cj = j % 4
            if cj == i or (-k[i]) * prob.C[j] @ k >= -1e-3:
                continue
            tau_b = 0.5 * (a.tau_min + a.tau_max)
            tau_b[i] = a.tau_min[i]
            tau_b[cj] = a.tau_max[cj] if j < 4 else a.tau_min[cj]
            slack = prob.d - prob.C @ tau_b
            if np.sort(slack)[2] < 1.0:                    # only rows i-lower and j tight
                continue
            Wp = np.linalg.pinv(prob.W)
            ai, aj = -k[i], prob.C[j] @ k
            n = Wp.T @ (abs(aj) * prob.C[4 + i] + abs(ai) * prob.C[j])
            n /= np.linalg.norm(n)
            w = prob.W @ tau_b + 0.5 * n
            assert capacity_margin(robot, r, p, w).mu < 0
            for res in (solve_closed_form(prob, w), solve_qp(prob, w)):
                assert res.status == Status.INFEASIBLE
                assert f"{names[i]} lower" in res.active
                assert set(res.active) == {f"{names[i]} lower", prob.names[j]}
                assert np.abs(res.tau - tau_b).max() <= AGREE_TOL
                assert res.residual == pytest.approx(0.5, abs=1e-6)
            done += 1
            break
    assert done >= 10


def test_empty_tension_set_keeps_cable_limits_and_reports_tipping():
    # Very light bases under 20 N pretension: no tension both meets the limits and
    # keeps them standing. The fallback respects the limits and reports the violation.
    robot = variant(base_mass=0.5, tau_min=20.0, tau_max=60.0)
    rho, pose = sample_configs(np.random.default_rng(6), 30)
    w = np.tile([0.0, 9.81, 0.0], (30, 1))
    prob = tension_problem(robot, rho, pose)
    cf = solve_closed_form(prob, w)
    empty = cf.violation > FEAS_TOL
    assert empty.any()
    assert (cf.status[empty] == Status.INFEASIBLE).all()
    assert (cf.slack[empty][:, :8] >= -FEAS_TOL).all()     # cable limits hold
    assert np.isfinite(cf.tau).all()
    for i in np.flatnonzero(empty)[:5]:
        qp = solve_qp(_one(prob, i), w[i])
        assert qp.status == Status.INFEASIBLE
        assert np.abs(qp.tau - cf.tau[i]).max() <= AGREE_TOL


def test_singular_and_degenerate_configurations_give_finite_tensions():
    robot = default_robot()
    prob = tension_problem(robot, [0.0, 2.0], [1.0, 1.0, 0.0])
    W = prob.W.copy()
    W[2] = 0.0                                             # no moment authority: rank 2
    sing = dataclasses.replace(prob, W=W)
    for solve in (solve_closed_form, solve_qp):
        res = solve(sing, [0.0, 9.81, 0.5])
        assert res.status == Status.SINGULAR
        assert np.isfinite(res.tau).all() and res.violation <= FEAS_TOL
        assert res.residual == pytest.approx(0.5, abs=1e-6)   # the moment cannot be met
    # Platform corner on base 1's upper exit point: a cable of zero length.
    res = distribute(robot, [0.0, 2.0], [0.5, 2.1, 0.0], [0.0, 9.81, 0.0])
    assert res.status == Status.DEGENERATE_CABLE
    assert np.isfinite(res.tau).all() and np.isfinite(res.residual)
    batch = distribute(robot, [[0.0, 2.0], [0.0, 2.0]], [[0.5, 2.1, 0.0], [1.0, 1.0, 0.0]], [0.0, 9.81, 0.0])
    assert list(batch.status) == [Status.DEGENERATE_CABLE, Status.FEASIBLE]


def test_bad_arguments_raise_value_error():
    robot = default_robot()
    prob = tension_problem(robot, [0.0, 2.0], [1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match=r"^w: expected shape \(\.\.\., 3\)"):
        solve_closed_form(prob, [0.0, 9.81])
    with pytest.raises(ValueError, match="^w: must be finite"):
        solve_closed_form(prob, [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="rho"):
        tension_problem(robot, [0.0, 2.0, 3.0], [1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="tau_ref"):
        tension_problem(robot, [0.0, 2.0], [1.0, 1.0, 0.0], tau_ref=[1.0, 2.0])
    with pytest.raises(ValueError, match="solver"):
        distribute(robot, [0.0, 2.0], [1.0, 1.0, 0.0], [0.0, 9.81, 0.0], solver="lp")
    with pytest.raises(ValueError):
        tension_problem(robot, [0.0, 2.0], [1.0, 1.0, 0.0], mode="sideways")
    five = dataclasses.replace(prob, W=np.zeros((3, 5)))
    with pytest.raises(ValueError, match="4 cables"):
        solve_closed_form(five, [0.0, 9.81, 0.0])
    batch = tension_problem(robot, [[0.0, 2.0]] * 3, [[1.0, 1.0, 0.0]] * 3)
    with pytest.raises(ValueError, match="batch"):
        solve_closed_form(batch, np.zeros((2, 3)))


def test_deterministic():
    robot = variant(base_mass=8.0)
    rng = np.random.default_rng(7)
    rho, pose = sample_configs(rng, 200)
    w = sample_wrenches(rng, 200, 0.4)
    a = distribute(robot, rho, pose, w)
    b = distribute(robot, rho, pose, w)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.status, b.status)


N_FAST = 2000       # per robot and mode: compiled scalar path vs the batched closed form


@pytest.mark.parametrize("mode,margin", [(Mode.TIPPING, TIPPING_MARGIN), (Mode.TIPPING, 0.0),
                                         (Mode.CLASSIC, TIPPING_MARGIN)])
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_scalar_path_equals_batched_closed_form(name, mode, margin):
    """distribute / FastDistributor on one configuration (the control loop's path) vs the
    batched numpy closed form: same status, tensions to 1e-9 N, same wrench, slack, rows."""
    from mcdpr_sim.control import _distribution_kernels as _kernels
    from mcdpr_sim.control.tension import FastDistributor

    robot = ROBOTS[name]()
    rng = np.random.default_rng(11)
    half = N_FAST // 2
    rho_f, pose_f, _, w_f = _feasible_requests(robot, rng, half, mode, margin)  # feasible by construction
    rho_m, pose_m = sample_configs(rng, half)                               # a mix, many infeasible
    w_m = sample_wrenches(rng, half, 0.4 if name == "light" else 1.0)
    rho, pose, w = (np.concatenate(x) for x in ((rho_f, rho_m), (pose_f, pose_m), (w_f, w_m)))
    refs = [None, rng.uniform(robot.arrays.tau_min, robot.arrays.tau_max)]
    fast = FastDistributor(robot, mode, margin)
    for ref in refs:
        prob = tension_problem(robot, rho, pose, mode, ref, margin)
        batch = solve_closed_form(prob, w)
        assert 0.1 < (batch.status == Status.INFEASIBLE).mean() < 0.8      # both cases are exercised
        compiled = 0
        for i in range(len(w)):
            one = fast(rho[i], pose[i], w[i], ref) if i % 2 else distribute(robot, rho[i], pose[i], w[i],
                                                                             mode=mode, tau_ref=ref,
                                                                             tipping_margin=margin)
            assert one.status == batch.status[i], i
            assert np.abs(one.tau - batch.tau[i]).max() <= 1e-9, (i, one.tau, batch.tau[i])
            assert np.abs(one.wrench - batch.wrench[i]).max() <= 1e-9
            assert np.abs(one.slack - batch.slack[i]).max() <= 1e-9
            assert abs(one.residual - batch.residual[i]) <= 1e-9
            assert abs(one.violation - batch.violation[i]) <= 1e-9
            near = np.abs(batch.slack[i] - ACTIVE_TOL) <= 1e-9             # a row at the reporting tolerance
            same = np.array([n in one.active for n in prob.names]) == batch.active_mask[i]
            assert (same | near).all(), (i, one.active)
            assert one.solver == "closed_form"
            st = _kernels.closed_form_config(rho[i], pose[i], fast._zero_accel, w[i], fast._ref if ref is None else ref,
                                             *fast._consts, np.empty(7 + len(prob.names)))[0]
            compiled += st >= 0
            assert st < 0 or st == batch.status[i]                          # it declines the other cases
        # Every feasible or infeasible request is compiled (singular / degenerate ones are not).
        assert compiled == np.isin(batch.status, (Status.FEASIBLE, Status.INFEASIBLE)).sum()


def test_compiled_scalar_path_defers_odd_inputs_to_the_numpy_path():
    robot = default_robot()
    rho, pose, w = np.array([0.0, 2.0]), np.array([1.0, 1.0, 0.0]), np.array([0.0, 9.81, 0.0])
    ref = distribute(robot, rho, pose, w)
    assert ref.status == Status.FEASIBLE
    # Lists, integer arrays and non-contiguous views give the same answer.
    for r, p in (([0, 2], [1, 1, 0]), (np.array([[0.0, 9.0], [2.0, 9.0]])[:, 0], pose)):
        assert np.array_equal(distribute(robot, r, p, w).tau, ref.tau)
    # A zero-length cable, non-finite or mis-shaped inputs: the numpy path's answer or error.
    a = distribute(robot, [0.0, 2.0], [0.5, 2.1, 0.0], w)
    b = solve_closed_form(tension_problem(robot, [0.0, 2.0], [0.5, 2.1, 0.0]), w)
    assert a.status == b.status == Status.DEGENERATE_CABLE and np.array_equal(a.tau, b.tau)
    with pytest.raises(ValueError, match="^w: must be finite"):
        distribute(robot, rho, pose, [0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="rho"):
        distribute(robot, [0.0, 2.0, 3.0], pose, w)
    with pytest.raises(ValueError, match="tau_ref"):
        distribute(robot, rho, pose, w, tau_ref=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"^w: expected shape \(\.\.\., 3\)"):
        distribute(robot, rho, pose, [0.0, 9.81])


def test_fast_path_accepts_read_only_views():
    """Broadcast rows (read-only views) take the compiled path like ordinary arrays."""
    r = default_robot()
    rho = np.broadcast_to(np.array([0.0, 2.0]), (3, 2))[0]
    pose = np.broadcast_to(np.array([1.0, 1.0, 0.0]), (3, 3))[0]
    w = np.broadcast_to(np.array([0.0, 9.81, 0.0]), (3, 3))[0]
    for mode in (Mode.TIPPING, Mode.CLASSIC):
        got = distribute(r, rho, pose, w, mode=mode)
        ref = distribute(r, rho.copy(), pose.copy(), w.copy(), mode=mode)
        np.testing.assert_allclose(got.tau, ref.tau, atol=1e-12)


@pytest.mark.parametrize("name", ["planar_fastkit", "light_bases", "tension_floor"])
def test_far_outside_wrenches_give_the_closest_feasible_tensions(name):
    """Wrenches of 0.1-100 kN, far outside the AWS, never raise (Wolfe's corral used to
    empty: IndexError) and give finite tensions inside the cable limits."""
    from mcdpr_sim.robot import resolve_robot

    robot = resolve_robot(name)
    a = robot.arrays
    rng = np.random.default_rng(7)
    for i in range(400):
        rho = np.array([0.0, rng.uniform(1.6, 4.0)])
        pose = np.array([rng.uniform(0.5, 1.5), rng.uniform(0.4, 1.8), rng.uniform(-0.3, 0.3)])
        w = rng.normal(size=3) * 10 ** rng.uniform(2, 5)
        sol = distribute(robot, rho, pose, w, mode=(Mode.TIPPING, Mode.CLASSIC)[i % 2])
        assert np.isfinite(sol.tau).all()
        assert (sol.tau >= a.tau_min - 1e-6).all() and (sol.tau <= a.tau_max + 1e-6).all()
