"""Grid convergence of the redundancy planner in the rho_2 step h.

On a grid of step h the speed bound allows floor(rho_dot_max dt / h) cells per
step, so a coarse grid slows the base down (at t2 = 1 s, dt = 20 ms: 4 mm per
step). Halving h keeps every old scheme admissible (nested grids, windows at
least double), so the feasible time set can only grow and f2 only increase as h
shrinks: the results converge from below. ``grid_convergence`` measures it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from mcdpr_sim.robot import Robot

from .maps import build_maps
from .task import Task
from .timesets import time_sets


@dataclass(frozen=True)
class ConvergenceRow:
    """Results on one grid: step h (m), configurations, min t1/t2 (s), feasible pairs,
    f2 at the probe pairs, best f2 over the grid, wall time (s)."""

    h: float
    n_configurations: int
    t1_min: float
    t2_min: float
    n_feasible: int
    f2_probes: tuple[float, ...]
    f2_max: float
    seconds: float

    def as_dict(self) -> dict:
        return {"h_mm": self.h * 1e3, "configurations": self.n_configurations, "t1_min_s": self.t1_min,
                "t2_min_s": self.t2_min, "feasible_pairs": self.n_feasible,
                "f2_probes": list(self.f2_probes), "f2_max": self.f2_max, "seconds": self.seconds}


def grid_convergence(robot: Robot, task: Task, steps=(0.008, 0.004, 0.002, 0.001),
                     probes=((8.4, 1.1), (9.7, 1.1), (10.0, 4.6)), workers: int = 2) -> list[ConvergenceRow]:
    """Solve the time sets on each rho_2 step (m) and report the summary numbers.

    ``probes``: (t1, t2) pairs whose f2 is tracked (default: the paper's P1, P2, P3).
    """
    v = robot.bases[robot.active_base].rho_dot_max
    rows = []
    for h in steps:
        t0 = time.perf_counter()
        maps = build_maps(robot, task, rho_step=h, workers=workers)
        ts = time_sets(maps, task, v)
        f2p = []
        for a, b in probes:
            i, j = int(np.argmin(np.abs(ts.t1 - a))), int(np.argmin(np.abs(ts.t2 - b)))
            f2p.append(float(ts.f2[i, j]))
        rows.append(ConvergenceRow(h, maps.n_configurations, ts.t1_min, ts.t2_min, int(ts.feasible.sum()),
                                   tuple(f2p), float(ts.f2.max()), time.perf_counter() - t0))
    return rows
