"""Benchmark: closed loop at 1 kHz (real-time factor) vs raw mj_step of the same model, same run.

The paper case planned with the planner's quick grid for a 15 s task (t1 = 10 s,
t2 = 5 s), simulated with ``sim.run_plan`` on one core (BLAS threads pinned to 1).
Prints the loop's real-time factor, the controller's time per step (reference, PD
and the tension distribution, which is timed alone too), the raw ``mj_step`` rate of
the same model with constant controls, and the after-run margin computation.
Goal (issue 5): real-time factor >= 10, i.e. the 15 s task in <= 1.5 s.

    .venv/bin/python benchmarks/bench_sim.py [--times 10 5] [--repeats 3]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mcdpr_sim import mjcf
from mcdpr_sim.control.tension import distribute  # noqa: E402
from mcdpr_sim.robot import default_robot  # noqa: E402
from mcdpr_sim.sim import runner as sim  # noqa: E402
from planners.dp import solve  # noqa: E402
from planners.export import plan_dict, write_plan  # noqa: E402
from planners.maps import build_maps  # noqa: E402
from planners.paper_case import QUICK_RHO_STEP  # noqa: E402
from planners.task import default_task  # noqa: E402


def make_plan(robot, times, folder: Path) -> Path:
    task = dataclasses.replace(default_task(), t_step=0.5)
    maps = build_maps(robot, task, rho_step=QUICK_RHO_STEP, workers=1)
    scheme = solve(maps, times, robot.bases[robot.active_base].rho_dot_max, task.dwell)
    if not scheme.feasible:
        raise SystemExit(f"times {times} s are not feasible: {scheme.reason}")
    return write_plan(folder / "bench_plan.json", plan_dict(robot, task, maps.samples, scheme, QUICK_RHO_STEP))


def raw_mj_step(robot, plan_path, n_steps: int) -> float:
    """Steps per second of mj_step on the run's model, hanging tensions held constant."""
    p = sim.load_checked_plan(plan_path, robot)
    model = mjcf.build_model(robot, p.rho[0], p.pose[0])
    data = mjcf.make_data(model)
    idx = mjcf.model_index(model, robot)
    data.ctrl[idx.tension_actuator] = distribute(robot, p.rho[0], p.pose[0], np.array([0.0, 9.81, 0.0])).tau
    t = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return n_steps / (time.perf_counter() - t)


def distribution_us(robot, res, n: int = 3000) -> float:
    """Mean time (us) of one tension distribution at logged states of the run."""
    L = res.log
    sel = np.linspace(0, len(L["time"]) - 1, n).astype(int)
    t = time.perf_counter()
    for i in sel:
        distribute(robot, L["rho"][i], L["pose"][i], L["w_cmd"][i])
    return (time.perf_counter() - t) / n * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--times", type=float, nargs=2, default=(10.0, 5.0), help="segment times t1 t2 (s)")
    ap.add_argument("--repeats", type=int, default=3, help="closed-loop runs (best is reported)")
    args = ap.parse_args(argv)
    robot = default_robot()
    with tempfile.TemporaryDirectory() as tmp:
        plan_path = make_plan(robot, tuple(args.times), Path(tmp))
        sim.run_plan(robot, plan_path, duration=0.2)                          # warm-up (imports, numba)
        best = None
        for _ in range(args.repeats):
            t = time.perf_counter()
            res = sim.run_plan(robot, plan_path, out=Path(tmp) / "log.npz")
            total = time.perf_counter() - t
            if best is None or res.timings["loop_s"] < best[0].timings["loop_s"]:
                best = (res, total)
        res, total = best
        steps = res.timings["steps"]
        sim_s = steps * res.header["dt"]
        loop = res.timings["loop_s"]
        ctrl_us = res.timings["controller_s"] / steps * 1e6
        rate = raw_mj_step(robot, plan_path, steps)
        dist_us = distribution_us(robot, res)
    print(f"closed loop, paper case t = {tuple(args.times)} s: {steps} steps ({sim_s:.2f} s simulated, 1 kHz)")
    print(f"  loop wall time      {loop:8.3f} s   real-time factor {sim_s / loop:6.2f}x   (goal >= 10x)")
    print(f"  per step            {loop / steps * 1e6:8.1f} us")
    print(f"  controller / step   {ctrl_us:8.1f} us   (reference + PD + tension distribution)")
    print(f"  distribution alone  {dist_us:8.1f} us   (tension.distribute, scalar path)")
    print(f"  raw mj_step         {rate:8.0f} steps/s = {1e6 / rate:.1f} us/step "
          f"(real-time factor {rate * res.header['dt']:.0f}x), same model, same run")
    print(f"  rest of the loop    {loop / steps * 1e6 - ctrl_us - 1e6 / rate:8.1f} us   (state reads, logging, contact forces, clearances)")
    print(f"  margins after run   {res.timings['postprocess_s']:8.3f} s   (mu, mu_cables, nu every "
          f"{sim.SimOptions().margin_stride} steps; tipping moments)")
    print(f"  whole run_plan      {total:8.3f} s   (model build, loop, margins, events, log file)")
    if sim_s / loop < 10:
        print(f"  goal not met: the tension distribution takes {dist_us / (loop / steps * 1e6):.0%} of each step")


if __name__ == "__main__":
    main()
