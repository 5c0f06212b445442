"""Benchmark: closed loop at 1 kHz, fused and per-step, vs raw mj_step of the same model, same run.

The paper case planned with the planner's quick grid for a 15 s task (t1 = 10 s,
t2 = 5 s), simulated with ``sim.run_plan`` on one core (BLAS threads pinned to 1) for three
robots: the default one (ideal cables), the same with winch-driven elastic cables
(``SimOptions(cable_model="elastic")``) and the friction robot
(``scenarios/robots/planar_fastkit_friction.toml``: wheel drive, bases on Coulomb feet; its own
plan). Each is run with the fused loop (``SimOptions(fused=True)``, the default: references
precomputed, PD + distribution + actuator commands in one compiled call) and the per-step Python
loop (``fused=False``), interleaved so both see the same machine load, best of ``--repeats``.
Prints per robot the loop's time per step of both, the raw ``mj_step`` time of the same model
with constant controls (measured in the same run), the ratio of each to raw ``mj_step``, and the
real-time factors; then the details of the fused runs (controller share, margins, whole run).
Goals: issue 15, closed loop <= 3x raw mj_step; issues 5 and 12, real-time factor >= 10.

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

from mcdpr_sim import mjcf  # noqa: E402
from mcdpr_sim.control.tension import distribute  # noqa: E402
from mcdpr_sim.robot import ROBOTS_DIR, default_robot, load_robot  # noqa: E402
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


def raw_mj_step(robot, plan_path, n_steps: int, options) -> float:
    """Steps per second of mj_step on the run's model (``sim._build``, the runner's own builder),
    hanging tensions held constant (elastic: the drums holding them, the keyframe's controls)."""
    p = sim.load_checked_plan(plan_path, robot)
    t0 = -round(0.5 * options.base_smooth_s / options.physics.timestep) * options.physics.timestep
    source = sim.PlanReference(robot, p, options.base_smooth_s)
    model = sim._build(robot, p.rho[0], p.pose[0], options, source, t0)
    data = mjcf.make_data(model)
    idx = mjcf.model_index(model, robot)
    if sim.cable_model_of(robot, options) == "ideal":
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
    default = default_robot()
    friction = load_robot(ROBOTS_DIR / "planar_fastkit_friction.toml")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "default").mkdir()
        (tmp / "friction").mkdir()
        plans = {"default": make_plan(default, tuple(args.times), tmp / "default"),
                 "friction": make_plan(friction, tuple(args.times), tmp / "friction")}
        cases = {"ideal (default robot)": (default, plans["default"], sim.SimOptions(cable_model="ideal")),
                 "elastic (default robot)": (default, plans["default"], sim.SimOptions(cable_model="elastic")),
                 "friction robot": (friction, plans["friction"], sim.SimOptions())}
        for robot, plan, opts in cases.values():                    # warm-up (imports, numba)
            for fused in (True, False):
                sim.run_plan(robot, plan, duration=0.2, options=dataclasses.replace(opts, fused=fused))
        best, rates = {}, {}
        for _ in range(args.repeats):                 # interleaved: every loop sees the same machine load
            for name, (robot, plan, opts) in cases.items():
                rate = raw_mj_step(robot, plan, 5000, opts)
                rates[name] = max(rates.get(name, 0.0), rate)
                for fused in (True, False):
                    t = time.perf_counter()
                    res = sim.run_plan(robot, plan, out=tmp / "log.npz",
                                       options=dataclasses.replace(opts, fused=fused))
                    total = time.perf_counter() - t
                    key = (name, fused)
                    if key not in best or res.timings["loop_s"] < best[key][0].timings["loop_s"]:
                        best[key] = (res, total)
        dist_us = distribution_us(default, best[("ideal (default robot)", True)][0])
    print(f"closed loop, paper case t = {tuple(args.times)} s, 1 kHz, best of {args.repeats} (fused, per-step and "
          "raw mj_step (5000 steps, same model) interleaved in the same run)")
    print(f"  distribution alone (tension.distribute, scalar path): {dist_us:.1f} us")
    head = (f"  {'case':24s} {'steps':>6s} {'fused':>9s} {'per-step':>9s} {'mj_step':>8s} {'fused/raw':>9s} "
            f"{'step/raw':>9s} {'RTF fused':>9s} {'RTF step':>9s} {'speedup':>8s}")
    print(head)
    print("  " + "-" * (len(head) - 2))
    for name in cases:
        rf, rs = best[(name, True)][0], best[(name, False)][0]
        steps, dt = rf.timings["steps"], rf.header["dt"]
        uf, us = rf.timings["loop_s"] / steps * 1e6, rs.timings["loop_s"] / rs.timings["steps"] * 1e6
        raw = 1e6 / rates[name]
        print(f"  {name:24s} {steps:6d} {uf:7.1f}us {us:7.1f}us {raw:6.1f}us {uf / raw:8.2f}x {us / raw:8.2f}x "
              f"{1e6 * dt / uf:8.1f}x {1e6 * dt / us:8.1f}x {us / uf:7.2f}x")
    print("  (us per step; ratios to raw mj_step; RTF = simulated / wall time of the loop; goal: fused <= 3x raw)")
    for name in cases:
        res, total = best[(name, True)]
        steps = res.timings["steps"]
        loop = res.timings["loop_s"]
        ctrl_us = res.timings["controller_s"] / steps * 1e6
        print(f"{name}, fused loop")
        print(f"  controller / step   {ctrl_us:8.1f} us   (compiled step: checks, PD, distribution, commands"
              + ("; winch IK and controller" if "elastic" in name else "")
              + ("; wheel drive" if "friction" in name else "") + ")")
        print(f"  rest of the loop    {loop / steps * 1e6 - ctrl_us - 1e6 / rates[name]:8.1f} us   (mj_step excluded: "
              "records, foot forces, clearances" + (", the winch drive" if "elastic" in name else "") + ")")
        print(f"  references          {res.timings['references_s']:8.3f} s   (every step's, before the loop; "
              "not in the loop time)")
        print(f"  margins after run   {res.timings['postprocess_s']:8.3f} s   (mu, mu_cables, nu every "
              f"{sim.SimOptions().margin_stride} steps; tipping moments)")
        print(f"  whole run_plan      {total:8.3f} s   (model build, references, loop, margins, events, log file)")


if __name__ == "__main__":
    main()
