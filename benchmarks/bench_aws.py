"""Benchmark: AWS with base tipping + capacity margin, fast method vs generic projection.

Both measured in the same run on the same configurations (one core: BLAS threads pinned
to 1), for the default robot (rigidly held bases: tipping rows) and for light friction-held
bases (tipping and sliding rows, random active-base accelerations). Prints configurations
per second and the ratio.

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
from mcdpr_sim.analytic.geometry import wrench_matrix  # noqa: E402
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


def per_call_us(fn, n=2000) -> float:
    """Best of 5 runs of n calls, microseconds per call."""
    fn()
    return min(timed(lambda: [fn() for _ in range(n)]) for _ in range(5)) / n * 1e6


def single_call(robot) -> tuple[float, float, float]:
    """One configuration (rho (2,), pose (3,), one wrench): capacity_margin inside and far outside
    the AWS, and one numpy wrench_matrix call at the same configuration (the baseline), in us."""
    rho, pose = np.array([0.0, 3.0]), np.array([1.5, 1.0, 0.0])
    w_in, w_out = np.array([0.0, 25.0, 0.0]), np.array([0.0, 1e4, 0.0])
    assert capacity_margin(robot, rho, pose, w_in).mu > 0 > capacity_margin(robot, rho, pose, w_out).mu
    return (per_call_us(lambda: capacity_margin(robot, rho, pose, w_in)),
            per_call_us(lambda: capacity_margin(robot, rho, pose, w_out)),
            per_call_us(lambda: wrench_matrix(robot, rho, pose)))


def friction_robot():
    """The default layout with 8 kg bases on feet of mu_f = 0.3: sliding rows bind within 45 N."""
    import copy
    import tomllib

    from mcdpr_sim.robot.description import ROBOTS_DIR, robot_from_dict
    with open(ROBOTS_DIR / "planar_fastkit.toml", "rb") as f:
        d = copy.deepcopy(tomllib.load(f))
    for b in d["bases"]:
        b["mass"], b["friction"] = 8.0, 0.3
    return robot_from_dict(d, source="bench: friction")


def measure(label, robot, rho, pose, w, acc, args):
    """Print the fast method's and the generic projection's throughput on the same sample."""
    def fast():
        out = np.empty(args.n)
        for s in range(0, args.n, args.chunk):
            sl = slice(s, s + args.chunk)
            out[sl] = capacity_margin(robot, rho[sl], pose[sl], w[sl], base_accel=None if acc is None else acc[sl]).mu
        return out

    def fast_sign():
        for s in range(0, args.n, args.chunk):
            sl = slice(s, s + args.chunk)
            aws(robot, rho[sl], pose[sl], base_accel=None if acc is None else acc[sl]).margin(w[sl])

    ng = args.n_generic
    acc_g = None if acc is None else acc[:ng]
    mu_fast = fast()                       # warm-up: compiles the kernels
    # Interleave the methods so that load from other processes hits both alike; best of 3 each.
    t_fast = t_sign = t_gen = np.inf
    for _ in range(3):
        t_fast = min(t_fast, timed(fast))
        t_sign = min(t_sign, timed(fast_sign))
        t_gen = min(t_gen, timed(lambda: capacity_margin_generic(robot, rho[:ng], pose[:ng], w[:ng],
                                                                 base_accel=acc_g)))
    rate_fast, rate_sign, rate_gen = args.n / t_fast, args.n / t_sign, ng / t_gen
    mu_gen, _ = capacity_margin_generic(robot, rho[:ng], pose[:ng], w[:ng], base_accel=acc_g)
    ok = np.isfinite(mu_gen)
    err = np.abs(mu_fast[:ng][ok] - mu_gen[ok]).max()
    inside = (mu_fast > 0).mean()
    print(f"{label}, capacity margin, one core, {inside:.0%} of wrenches inside")
    print(f"  fast exact (Fourier-Motzkin + facet pass): {rate_fast:12,.0f} configurations/s  ({args.n} in {t_fast:.2f} s)")
    print(f"  fast, sign-exact half-spaces only:         {rate_sign:12,.0f} configurations/s")
    print(f"  generic projection (vertices + Qhull):     {rate_gen:12,.0f} configurations/s  ({ng} in {t_gen:.2f} s)")
    print(f"  speed-up fast / generic:                   {rate_fast / rate_gen:12,.0f} x")
    print(f"  max |mu_fast - mu_generic| on {ok.sum()} configurations: {err:.2e}")
    return rate_fast, rate_gen


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000, help="configurations for the fast method")
    ap.add_argument("--n-generic", type=int, default=1000, help="configurations for the generic method")
    ap.add_argument("--chunk", type=int, default=50_000, help="batch size of the fast method")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    rho, pose = sample_configs(rng, args.n)
    w = required_wrenches(rng, args.n)
    robot = default_robot()
    rates = measure("default robot (rigid holds: tipping rows)", robot, rho, pose, w, None, args)
    acc = np.stack([np.zeros(args.n), rng.uniform(-2.0, 2.0, args.n)], -1)
    measure("8 kg bases on mu_f = 0.3 (tipping + sliding rows, |a_b2| <= 2 m/s^2)", friction_robot(),
            rho, pose, 0.3 * w, acc, args)
    t_in, t_out, t_wm = single_call(robot)
    print(f"  single call capacity_margin: {t_in:.1f} us inside, {t_out:.1f} us outside; numpy wrench_matrix "
          f"{t_wm:.1f} us (ratios {t_in / t_wm:.2f}, {t_out / t_wm:.2f}; goal <= 0.3)")
    return rates


if __name__ == "__main__":
    main()
