"""Benchmark: the compiled active-set distribution (any cable count) against the QP
(cvxpy + Clarabel), same requests, same run; per-call times and agreement.

    .venv/bin/python benchmarks/bench_active_set.py [--n 300]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from support import many_cable_robot, sample_configs, sample_wrenches  # noqa: E402

from mcdpr_sim.control.tension import Status, fast_distributor, solve_active_set, solve_qp, tension_problem  # noqa: E402


def per_call_us(fn, items) -> tuple[np.ndarray, list]:
    """Each item's call time (us, best of 3) and the results."""
    out, times = [], []
    for x in items:
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            r = fn(*x)
            best = min(best, time.perf_counter() - t)
        out.append(r)
        times.append(best * 1e6)
    return np.array(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="requests per robot")
    args = ap.parse_args(argv)
    print("active set: the QP on a built problem; scalar path: configuration to tensions in one compiled call "
          "(the control loop's; 4 cables: the closed form)")
    print(f"{'robot':<31} {'kind':<11} {'n':>4} {'active set us (p50 / p90)':>27} {'scalar us':>10} {'QP us (p50)':>12} "
          f"{'ratio':>6} {'max |dtau| N':>13}")
    for q, mu in ((4, None), (5, None), (6, None), (6, 0.4)):
        robot = many_cable_robot(q, base_mass=8.0, friction=mu)
        rng = np.random.default_rng(q)
        rho, pose = sample_configs(rng, args.n)
        w = sample_wrenches(rng, args.n, 0.5)
        items = [(tension_problem(robot, rho[i], pose[i]), w[i]) for i in range(args.n)]
        solve_active_set(*items[0])
        solve_qp(*items[0])                       # compile the kernels and the DPP problem once
        t_as, a = per_call_us(solve_active_set, items)
        t_qp, b = per_call_us(solve_qp, items)
        fast = fast_distributor(robot)
        fast(rho[0], pose[0], w[0])
        t_fast, _ = per_call_us(fast, [(rho[i], pose[i], w[i]) for i in range(args.n)])
        feas = np.array([s.status == Status.FEASIBLE for s in a])
        label = f"{q} cables, 8 kg bases" + (f", mu_f {mu}" if mu else "")
        for kind, sel in (("feasible", feas), ("infeasible", ~feas)):
            if not sel.any():
                continue
            key = "tau" if kind == "feasible" else "wrench"   # infeasible: the closest wrench is unique
            diff = max(np.abs(getattr(a[i], key) - getattr(b[i], key)).max() for i in np.flatnonzero(sel))
            p50, p90, qp50 = np.percentile(t_as[sel], 50), np.percentile(t_as[sel], 90), np.percentile(t_qp[sel], 50)
            print(f"{label:<31} {kind:<11} {sel.sum():>4} {p50:>14.0f} / {p90:<10.0f} "
                  f"{np.percentile(t_fast[sel], 50):>10.0f} {qp50:>12.0f} "
                  f"{qp50 / p50:>6.0f} {diff:>13.1e}")


if __name__ == "__main__":
    main()
