"""Benchmark: AWS with base tipping + capacity margin, fast method vs generic projection.

Both measured in the same run on the same configurations of the default robot
(one core: BLAS threads pinned to 1). Prints configurations per second and the ratio.

    .venv/bin/python benchmarks/bench_aws.py [--n 200000] [--n-generic 1000]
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
from support import sample_configs  # noqa: E402

from mcdpr_sim.analytic.aws import aws, capacity_margin  # noqa: E402
from mcdpr_sim.analytic.projection import capacity_margin_generic  # noqa: E402
from mcdpr_sim.robot import default_robot  # noqa: E402


def required_wrenches(rng, n, mass=2.5):
    """w = m (a - g) for random accelerations up to 8 m/s^2: a mix inside and outside the AWS."""
    a = rng.uniform(-8.0, 8.0, (n, 2))
    return np.concatenate([mass * (a + [0.0, 9.81]), np.zeros((n, 1))], -1)


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000, help="configurations for the fast method")
    ap.add_argument("--n-generic", type=int, default=1000, help="configurations for the generic method")
    ap.add_argument("--chunk", type=int, default=50_000, help="batch size of the fast method")
    args = ap.parse_args(argv)
    robot = default_robot()
    rng = np.random.default_rng(0)
    rho, pose = sample_configs(rng, args.n)
    w = required_wrenches(rng, args.n)

    def fast():
        out = np.empty(args.n)
        for s in range(0, args.n, args.chunk):
            out[s:s + args.chunk] = capacity_margin(robot, rho[s:s + args.chunk], pose[s:s + args.chunk],
                                                    w[s:s + args.chunk]).mu
        return out

    def fast_sign():
        for s in range(0, args.n, args.chunk):
            aws(robot, rho[s:s + args.chunk], pose[s:s + args.chunk]).margin(w[s:s + args.chunk])

    ng = args.n_generic
    mu_fast = fast()                       # warm-up: compiles the kernels
    # Interleave the methods so that load from other processes hits both alike; best of 3 each.
    t_fast = t_sign = t_gen = np.inf
    for _ in range(3):
        t_fast = min(t_fast, timed(fast))
        t_sign = min(t_sign, timed(fast_sign))
        t_gen = min(t_gen, timed(lambda: capacity_margin_generic(robot, rho[:ng], pose[:ng], w[:ng])))
    rate_fast, rate_sign, rate_gen = args.n / t_fast, args.n / t_sign, ng / t_gen
    mu_gen, _ = capacity_margin_generic(robot, rho[:ng], pose[:ng], w[:ng])
    ok = np.isfinite(mu_gen)
    err = np.abs(mu_fast[:ng][ok] - mu_gen[ok]).max()
    inside = (mu_fast > 0).mean()
    print(f"default robot, AWS with tipping + capacity margin, one core, {inside:.0%} of wrenches inside")
    print(f"  fast exact (Fourier-Motzkin + facet pass): {rate_fast:12,.0f} configurations/s  ({args.n} in {t_fast:.2f} s)")
    print(f"  fast, sign-exact half-spaces only:         {rate_sign:12,.0f} configurations/s")
    print(f"  generic projection (vertices + Qhull):     {rate_gen:12,.0f} configurations/s  ({ng} in {t_gen:.2f} s)")
    print(f"  speed-up fast / generic:                   {rate_fast / rate_gen:12,.0f} x")
    print(f"  max |mu_fast - mu_generic| on {ok.sum()} configurations: {err:.2e}")
    return rate_fast, rate_gen


if __name__ == "__main__":
    main()
