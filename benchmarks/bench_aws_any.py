"""Benchmark: capacity margin for q = 4 .. 8 cables, per-base hyperplane shifting (``aws_any``)
against the generic projection (every C(m, q) vertex candidate + Qhull), same configurations,
same run, one core. Prints configurations/s and the largest difference.

    .venv/bin/python benchmarks/bench_aws_any.py [--n 300] [--n-generic 20]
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

from mcdpr_sim.analytic.aws import capacity_margin  # noqa: E402
from mcdpr_sim.analytic.projection import capacity_margin_generic  # noqa: E402


def best_of(fn, k=3) -> float:
    t = np.inf
    for _ in range(k):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="configurations per robot")
    ap.add_argument("--n-generic", type=int, default=20, help="of those, for the generic projection")
    args = ap.parse_args(argv)
    print(f"{'robot':<32} {'method cfg/s':>14} {'generic cfg/s':>14} {'ratio':>7} {'max |dmu|':>10}")
    for q, mu in ((4, None), (5, None), (6, None), (6, 0.4), (8, None), (8, 0.4)):
        robot = many_cable_robot(q, base_mass=8.0, friction=mu)
        rng = np.random.default_rng(q)
        rho, pose = sample_configs(rng, args.n)
        w = sample_wrenches(rng, args.n, 0.4)
        m = capacity_margin(robot, rho, pose, w)                      # warm-up (compiles)
        t = best_of(lambda: capacity_margin(robot, rho, pose, w))
        ng = args.n_generic if q < 8 else max(2, args.n_generic // 10)   # C(24, 8) candidates: seconds each
        t_g = best_of(lambda: capacity_margin_generic(robot, rho[:ng], pose[:ng], w[:ng]), 1)
        g, gs = capacity_margin_generic(robot, rho[:ng], pose[:ng], w[:ng])
        ok = gs == 0
        err = np.abs(m.mu[:ng][ok] - g[ok]).max() if ok.any() else float("nan")
        label = f"{q} cables, 8 kg bases" + (f", mu_f {mu}" if mu else "") + (" (fast FM)" if q == 4 else "")
        print(f"{label:<32} {args.n / t:>14,.0f} {ng / t_g:>14,.1f} {args.n / t / (ng / t_g):>7,.0f} {err:>10.1e}")


if __name__ == "__main__":
    main()
