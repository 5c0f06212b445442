"""The bi-objective planner of the paper (problem (43)) end to end, with input checks.

``plan_task(robot, task)`` runs: workspace check -> efficiency maps -> reachability
check -> time sets over the (t1, t2) grid -> Pareto front -> P1, P2, P3 with their
optimal schemes. Inputs that cannot give a plan raise ``PlanningError`` whose
message names the failing path points and why (never an empty result).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.description import MAX_CABLES, MIN_CABLES, require_supported
from mcdpr_sim.robot.errors import InputError

from .dp import Scheme, solve
from .maps import (
    EfficiencyMaps,
    PlanSizeError,
    WorkEstimate,
    build_maps,
    check_accel_max,
    check_work,
)
from .pareto import Front, Solution, front, select
from .task import Task, TaskFileError, check_time_grid, require_plannable
from .timesets import TimeSets, time_sets
from .trajectory import path_samples


class PlanningError(InputError):
    """No plan exists for this robot and task; the message says which points fail and why."""


def _fmt_points(samples, ks) -> str:
    shown = ", ".join(f"k={k} ({samples.pose[k, 0]:.3f}, {samples.pose[k, 1]:.3f}) m" for k in ks[:6])
    return shown + (f" and {len(ks) - 6} more" if len(ks) > 6 else "")


def check_workspace(robot: Robot, task: Task) -> None:
    """Raise PlanningError if a path point puts the platform outside the exit points' box.

    Cables only pull towards their exit points: with the platform (any attachment)
    left of every exit, right of every exit, above the highest or below the ground,
    no tension balances its weight at rest, whatever rho_2.
    """
    samples = path_samples(task, robot.gravity)
    a = robot.arrays
    j = robot.active_base
    rho_lo, rho_hi = robot.default_rho(), robot.default_rho()
    rho_lo[j], rho_hi[j] = robot.bases[j].rho_min, robot.bases[j].rho_max
    ex_lo = a.exit_local[:, 0] + rho_lo[a.cable_base]
    ex_hi = a.exit_local[:, 0] + rho_hi[a.cable_base]
    x_min, x_max = min(ex_lo.min(), ex_hi.min()), max(ex_lo.max(), ex_hi.max())
    y_max = a.exit_local[:, 1].max()
    c, s = np.cos(samples.pose[:, 2]), np.sin(samples.pose[:, 2])
    ax = samples.pose[:, None, 0] + c[:, None] * a.attach_local[None, :, 0] - s[:, None] * a.attach_local[None, :, 1]
    ay = samples.pose[:, None, 1] + s[:, None] * a.attach_local[None, :, 0] + c[:, None] * a.attach_local[None, :, 1]
    bad = (ax.min(1) < x_min) | (ax.max(1) > x_max) | (ay.max(1) > y_max) | (ay.min(1) < 0.0)
    if bad.any():
        ks = np.flatnonzero(bad)
        raise PlanningError(
            f"task {task.name!r}: the path leaves the workspace at {len(ks)} of {samples.n_points} points: "
            f"{_fmt_points(samples, ks)}; the platform must stay within x in [{x_min:.3f}, {x_max:.3f}] m "
            f"(exit points over rho_2 in [{rho_lo[j]:.2f}, {rho_hi[j]:.2f}] m) and y in [0, {y_max:.3f}] m; "
            "move the path points (path.points) inside")


def check_reachable(maps: EfficiencyMaps, task: Task) -> None:
    """Raise PlanningError for path points where no computed rho_2 is feasible at any grid time."""
    any_mu = (maps.mu.x_lo <= maps.mu.x_hi).any(1)
    any_nu = (maps.nu.x_lo <= maps.nu.x_hi).any(1)
    bad = ~(any_mu & any_nu)
    if bad.any():
        ks = np.flatnonzero(bad)
        why = []
        if (~any_mu).any():
            why.append(f"the wrench (mu < 0) at {_fmt_points(maps.samples, np.flatnonzero(~any_mu))}")
        if (~any_nu).any():
            why.append(f"the twist (nu < 0) at {_fmt_points(maps.samples, np.flatnonzero(~any_nu))}")
        raise PlanningError(
            f"task {task.name!r}: {len(ks)} path points are unreachable: no rho_2 the base can reach "
            f"(from {maps.rho_grid[0]:.3f} m within the time bounds) is feasible for any segment time on the "
            f"grid; failing: {'; '.join(why)}. Move these points, lighten the load (segments.mass) or "
            "lengthen the time bounds (time.t_max)")


def check_plannable(robot: Robot, task: Task, *, rho_step: float | None = None) -> WorkEstimate:
    """Raise an InputError (naming the field and the fix) unless ``plan_task`` can solve this robot
    and task within the size limits; cheap (no map is computed). Returns the work estimate.

    Checks: the robot is supported (4 to 8 cables, ``require_supported``) and has an active base whose
    ``accel_max`` is > 0 (``maps.check_accel_max``; finite: the points must be uniform in time); the task
    has two segments (``require_plannable``) and a usable time grid (``check_time_grid``, again:
    ``--quick`` replaces t_step); the maps and time sets fit the limits (``maps.check_work``); the
    path stays in the workspace (``check_workspace``).
    """
    # Any cable count the analysis takes: the maps of q != 4 use the exact facets of ``analytic.aws_any``.
    require_supported(robot, "the planner", (MIN_CABLES, MAX_CABLES))
    if robot.active_base is None:
        src = f"{robot.source}: " if robot.source else ""
        raise PlanningError(f"{src}robot {robot.name!r} has no active base: nothing to plan (all bases passive); "
                            "set role = 'active' on one base")
    A = check_accel_max(robot)
    try:
        require_plannable(task)
        check_time_grid(task)
        if math.isfinite(A) and task.sampling != "time":
            raise TaskFileError(f"time.sampling: {task.sampling!r} spaces the path points unevenly in time, but "
                                f"the acceleration bound of base {robot.bases[robot.active_base].name!r} "
                                f"(accel_max = {A:g} m/s^2) is planned on points uniform in time; use "
                                "sampling = \"time\"")
        est = check_work(robot, task, rho_step)
    except (TaskFileError, PlanSizeError) as exc:        # name the task file, as its loader does
        raise type(exc)(f"{task.source}: {exc}" if task.source else str(exc)) from None
    check_workspace(robot, task)
    return est


@dataclass(frozen=True)
class PlanResult:
    """Everything the planner found; ``timings`` in s per stage."""

    maps: EfficiencyMaps
    time_sets: TimeSets
    front: Front
    selection: list[Solution]
    schemes: dict[str, Scheme]
    timings: dict[str, float] = field(default_factory=dict)


def plan_task(robot: Robot, task: Task, *, rho_step: float | None = None, workers: int = 2,
              progress=None) -> PlanResult:
    """Solve problem (43) for a two-segment task (see module docstring). Raises PlanningError, and
    (before any work) the InputErrors of ``check_plannable``."""
    check_plannable(robot, task, rho_step=rho_step)
    timings = {}
    t0 = time.perf_counter()
    maps = build_maps(robot, task, rho_step=rho_step, workers=workers, progress=progress)
    timings["maps"] = time.perf_counter() - t0
    check_reachable(maps, task)
    v = robot.bases[robot.active_base].rho_dot_max
    t0 = time.perf_counter()
    ts = time_sets(maps, task, v)
    timings["time_sets"] = time.perf_counter() - t0
    if not ts.any_feasible:
        slow = (float(ts.t1[-1]), float(ts.t2[-1]))
        sc = solve(maps, slow, v, task.dwell)
        raise PlanningError(
            f"task {task.name!r}: no feasible time pair on the grid t1, t2 in [{ts.t1[0]:.2f}, {ts.t1[-1]:.2f}] x "
            f"[{ts.t2[0]:.2f}, {ts.t2[-1]:.2f}] s; at the slowest times {slow} s: {sc.reason}")
    t0 = time.perf_counter()
    fr = front(ts)
    sel = select(ts, fr)
    schemes = {s.label: solve(maps, (s.t1, s.t2), v, task.dwell) for s in sel}
    timings["pareto_and_schemes"] = time.perf_counter() - t0
    return PlanResult(maps=maps, time_sets=ts, front=fr, selection=sel, schemes=schemes, timings=timings)
