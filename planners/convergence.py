"""Grid convergence of the redundancy planner in the rho_2 step h.

On a grid of step h the speed bound allows floor(rho_dot_max dt / h) cells per
step. For an arbitrary h the floor slows the base down (default task, h = 1 mm,
t1 = 5 s: v dt = 2.04 mm -> 2 cells, 2 % of the speed lost; up to ~4 % on the grid)
and the results depend on h (t1_min 5.2 s at 1 mm, 5.1 s at 0.5 mm).

The default step ``planners.maps.exact_rho_step`` h* = v t_step / lcm(n_s - 1)
makes every window exact: v dt / h* is an integer for every segment time of the
grid, and so is it for h* / 2, h* / 4, ... On exact grids the DP's speed bound is
the physical one, so refining only adds intermediate rho_2 values: the feasible
set and f2 can change only by the sampling of the margins in rho_2 (a grid path
through floor(beta / h) is admissible whenever beta is, with each point moved by
less than h), not by a slower base. ``grid_convergence`` measures it: t1_min,
t2_min, the feasible pairs, f2 at the paper's P1-P3 times and the selected
P1-P3 on each grid; ``exact_steps`` gives h*, h* / 2, ...
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from mcdpr_sim.robot import Robot

from .maps import build_maps, exact_rho_step
from .pareto import front, select
from .task import Task
from .timesets import time_sets

#: The paper's P1, P2, P3 (t1, t2) in s, tracked on every grid.
PAPER_PROBES = ((8.4, 1.1), (9.7, 1.1), (10.0, 4.6))


@dataclass(frozen=True)
class ConvergenceRow:
    """Results on one grid: step h (m), exact (every window whole cells), configurations,
    min t1/t2 (s), feasible pairs, f2 at the probe pairs, best f2 over the grid, the
    selected P1-P3 as (label, t1 s, t2 s, f2), wall time (s)."""

    h: float
    exact: bool
    n_configurations: int
    t1_min: float
    t2_min: float
    n_feasible: int
    f2_probes: tuple[float, ...]
    f2_max: float
    selected: tuple[tuple[str, float, float, float], ...]
    seconds: float

    def as_dict(self) -> dict:
        return {"h_mm": self.h * 1e3, "exact": self.exact, "configurations": self.n_configurations,
                "t1_min_s": self.t1_min, "t2_min_s": self.t2_min, "feasible_pairs": self.n_feasible,
                "f2_probes": list(self.f2_probes), "f2_max": self.f2_max,
                "selected": [{"label": s, "t1_s": a, "t2_s": b, "f2": f} for s, a, b, f in self.selected],
                "seconds": self.seconds}


def exact_steps(robot: Robot, task: Task, halvings: int = 1) -> tuple[float, ...]:
    """h*, h* / 2, ..., h* / 2^halvings (m): the exact-window step and its refinements."""
    h = exact_rho_step(robot, task)
    return tuple(h / 2**i for i in range(halvings + 1))


def windows_exact(robot: Robot, task: Task, h: float, tol: float = 1e-9) -> bool:
    """True if v dt / h is a whole number for every point step and every segment time of the grid."""
    from .trajectory import path_samples
    v = robot.bases[robot.active_base].rho_dot_max
    s = path_samples(task, robot.gravity)
    for seg in range(len(task.segments)):
        k = s.points_of(seg)[1:]
        q = v * task.time_grid(seg)[:, None] * s.dtau[k][None, :] / h
        if np.any(np.abs(q - np.round(q)) > tol * np.maximum(1.0, q)):
            return False
    q = v * task.dwell / h
    return bool(abs(q - round(q)) <= tol * max(1.0, q))


def grid_convergence(robot: Robot, task: Task, steps=None, probes=PAPER_PROBES,
                     workers: int = 2, solved=None) -> list[ConvergenceRow]:
    """Solve the time sets on each rho_2 step (m) and report the summary numbers.

    steps : default ``exact_steps(robot, task)`` (h* and h* / 2).
    probes : (t1, t2) pairs whose f2 is tracked (default: the paper's P1, P2, P3).
    solved : optional (maps, time_sets) already computed on one of the steps (reused).
    """
    v = robot.bases[robot.active_base].rho_dot_max
    rows = []
    for h in (exact_steps(robot, task) if steps is None else steps):
        t0 = time.perf_counter()
        if solved is not None and np.isclose(h, solved[0].rho_step, rtol=1e-12, atol=0.0):
            maps, ts = solved
        else:
            maps = build_maps(robot, task, rho_step=h, workers=workers)
            ts = time_sets(maps, task, v)
        f2p = []
        for a, b in probes:
            i, j = int(np.argmin(np.abs(ts.t1 - a))), int(np.argmin(np.abs(ts.t2 - b)))
            f2p.append(float(ts.f2[i, j]))
        sel = ()
        if ts.any_feasible:
            sel = tuple((s.label, s.t1, s.t2, s.f2) for s in select(ts, front(ts)))
        rows.append(ConvergenceRow(h, windows_exact(robot, task, h), maps.n_configurations, ts.t1_min,
                                   ts.t2_min, int(ts.feasible.sum()), tuple(f2p), float(ts.f2.max()), sel,
                                   time.perf_counter() - t0))
    return rows


def convergence_table(rows: list[ConvergenceRow]) -> str:
    """Plain-text table of the rows (one line per grid)."""
    lines = ["h (mm)   exact  configs   t1_min  t2_min  feasible  f2 at paper P1-P3 times     selected P1-P3: (t1, t2) f2"]
    for r in rows:
        sel = "  ".join(f"{s} ({a:.1f}, {b:.1f}) {f:.4f}" for s, a, b, f in r.selected)
        lines.append(f"{r.h * 1e3:7.4f}  {'yes' if r.exact else 'no ':>5}  {r.n_configurations:7d}  {r.t1_min:6.1f}  "
                     f"{r.t2_min:6.1f}  {r.n_feasible:8d}  " + " ".join(f"{f:8.4f}" for f in r.f2_probes)
                     + f"  {sel}")
    return "\n".join(lines)
