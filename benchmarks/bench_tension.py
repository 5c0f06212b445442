"""Benchmark: tension distribution, closed form (q = 4) vs QP (cvxpy + Clarabel).

Same run, same configurations and wrenches (one core: BLAS threads pinned to 1).
Prints solves per second of the closed form's scalar fast path (one call per
configuration, as in a 1 kHz control loop), of its batched path, of the infeasible
fallback (scalar), and of the QP, and the ratios. The problem data (W, C, d) are
built beforehand and not timed; the build time per configuration is printed apart.

    .venv/bin/python benchmarks/bench_tension.py [--robot light] [--n 20000] [--n-qp 300]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from support import sample_configs, variant  # noqa: E402

from mcdpr_sim.control.tension import Status, solve_closed_form, solve_qp, tension_problem  # noqa: E402
from mcdpr_sim.robot import default_robot  # noqa: E402

ROBOTS = {"default": default_robot, "light": lambda: variant(base_mass=8.0),
          "pretension": lambda: variant(tau_min=5.0, tau_max=60.0)}


def feasible_requests(robot, rng, n):
    """Configurations and wrenches W tau of tensions tau inside C tau <= d."""
    a = robot.arrays
    rho, pose = sample_configs(rng, 4 * n)
    prob = tension_problem(robot, rho, pose)
    tau = rng.uniform(a.tau_min, a.tau_max, (4 * n, robot.n_cables))
    ok = np.flatnonzero((np.einsum("bmq,bq->bm", prob.C, tau) <= prob.d).all(-1))[:n]
    prob = tension_problem(robot, rho[ok], pose[ok])
    return prob, np.einsum("bij,bj->bi", prob.W, tau[ok])


def one(prob, i):
    return dataclasses.replace(prob, W=prob.W[i], C=prob.C[i], d=prob.d[i], tau_ref=prob.tau_ref[i],
                               degenerate=prob.degenerate[i])


def rate(fn, items):
    t = time.perf_counter()
    out = [fn(*x) for x in items]
    return len(items) / (time.perf_counter() - t), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=ROBOTS, default="light")
    ap.add_argument("--n", type=int, default=20000, help="configurations for the closed form")
    ap.add_argument("--n-qp", type=int, default=300, help="configurations for the QP")
    args = ap.parse_args()
    robot = ROBOTS[args.robot]()
    rng = np.random.default_rng(0)
    prob, w = feasible_requests(robot, rng, args.n)
    n = len(w)
    t = time.perf_counter()
    singles = [one(prob, i) for i in range(n)]
    for i in range(min(n, 2000)):
        tension_problem(robot, [0.0, 2.0], [1.0, 1.0, 0.0])
    build_us = (time.perf_counter() - t) / (n + min(n, 2000)) * 1e6

    scalar, sols = rate(solve_closed_form, list(zip(singles, w)))
    t = time.perf_counter()
    batch = solve_closed_form(prob, w)
    batched = n / (time.perf_counter() - t)
    nq = min(args.n_qp, n)
    solve_qp(singles[0], w[0])                              # compile the DPP problem once
    qp_rate, qsols = rate(solve_qp, list(zip(singles[:nq], w[:nq])))
    # Infeasible requests: scale the feasible wrenches out of the AWS (fallback path).
    nf = min(500, n)
    fb_rate, fsols = rate(solve_closed_form, [(singles[i], 3.0 * w[i] + [0.0, 0.0, 5.0]) for i in range(nf)])

    assert all(s.status == Status.FEASIBLE for s in sols) and batch.found.all()
    diff = max(np.abs(q.tau - s.tau).max() for q, s in zip(qsols, sols[:nq]))
    print(f"robot {args.robot!r}: {n} feasible requests (QP on {nq}); problem build "
          f"{build_us:.0f} us per configuration (not timed below)")
    print(f"closed form, scalar fast path : {scalar:12,.0f} solves/s  ({1e6 / scalar:8.1f} us)")
    print(f"closed form, batched          : {batched:12,.0f} solves/s  ({1e6 / batched:8.2f} us)")
    print(f"closed form, fallback (scalar): {fb_rate:12,.0f} solves/s  ({1e6 / fb_rate:8.1f} us), "
          f"{sum(s.status == Status.INFEASIBLE for s in fsols)}/{nf} infeasible")
    print(f"QP (cvxpy + Clarabel)         : {qp_rate:12,.0f} solves/s  ({1e6 / qp_rate:8.1f} us)")
    print(f"ratio scalar / QP : {scalar / qp_rate:8.0f} x")
    print(f"ratio batched / QP: {batched / qp_rate:8.0f} x")
    print(f"max |tau_closed_form - tau_qp| over {nq}: {diff:.2e} N")


if __name__ == "__main__":
    main()
