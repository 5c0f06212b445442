"""The numba kernels' first-run compilation: said, shown, then cached.

numba compiles each kernel on its first call and keeps the machine code (``cache=True``) in
``__pycache__`` beside the module, or under ``$NUMBA_CACHE_DIR``. On a fresh clone that is
about a minute of silent work inside the first plan or simulation; ``warm_up`` does it up
front, one progress step per layer, after one line saying what is happening, and does
nothing (not even the line) when every kernel is already cached.
"""

from __future__ import annotations

import importlib
import logging

#: The modules whose numba kernels a paper run calls, with the layer they belong to.
KERNEL_MODULES = {
    "analytic": ("mcdpr_sim.analytic._polytope_kernels", "mcdpr_sim.analytic._tension_set_kernels"),
    "control": ("mcdpr_sim.control._distribution_kernels", "mcdpr_sim.control._loop_kernels"),
    "planner": ("planners._kernels",),
}


def _dispatchers(module_name: str) -> list:
    mod = importlib.import_module(module_name)
    return [v for v in vars(mod).values() if hasattr(v, "py_func") and getattr(v, "_cache", None) is not None
            and getattr(v, "targetoptions", {}).get("inline") != "always"]      # inlined: never compiled alone


def _cached(dispatcher) -> bool:
    """Whether numba's cache index of this kernel has an entry for the current source (numba
    drops the index when the source file changes). Unknown internals count as cached: at
    worst the first run is slower without the notice."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:                      # numba's private cache API moved: say nothing
        return True


def uncached_layers() -> list[str]:
    """The layers (KERNEL_MODULES keys) with at least one kernel not in numba's cache."""
    return [layer for layer, mods in KERNEL_MODULES.items()
            if not all(_cached(d) for m in mods for d in _dispatchers(m))]


def _warm_analytic() -> None:
    import numpy as np

    from mcdpr_sim.analytic.ats import ats, twist_margin
    from mcdpr_sim.analytic.aws import aws, capacity_margin
    from mcdpr_sim.robot import default_robot

    robot = default_robot()
    rho, pose = robot.default_rho(), np.array([1.0, 1.0, 0.0])
    weights = np.array([[0.0, robot.platform.mass * robot.gravity, 0.0], [0.0, 1e4, 0.0]])
    for w in weights:                                # one configuration: the scalar kernel (margin_one)
        capacity_margin(robot, rho, pose, w)
    capacity_margin(robot, np.stack([rho, rho]), np.stack([pose, pose]), weights)   # batched: the same kernels
    aws(robot, rho, pose, exact=True)                # the facet kernels (ray exits, boundary cases)
    ats(robot, rho, pose, exact=True)
    twist_margin(robot, rho, pose, np.zeros(3))


def _warm_control() -> None:
    import numpy as np

    from mcdpr_sim.control.tension import FastDistributor
    from mcdpr_sim.robot import default_robot, resolve_robot
    from mcdpr_sim.sim.runner import SimOptions, run_scenario

    robot = default_robot()
    fast = FastDistributor(robot)
    for w in (np.array([0.0, robot.platform.mass * robot.gravity, 0.0]), np.array([0.0, 1e4, 0.0])):
        fast(robot.default_rho(), np.array([1.0, 1.0, 0.0]), w, None)   # inside; far outside: the fallback
    # The fused closed loop (``_loop_kernels``): a few steps with ideal cables, elastic cables and
    # friction-held bases, each of its paths once.
    pose = np.array([1.0, 1.0, 0.0])
    for r, opts in ((robot, SimOptions()), (robot, SimOptions(cable_model="elastic")),
                    (resolve_robot("planar_fastkit_friction"), SimOptions())):
        weight = np.array([0.0, r.platform.mass * r.gravity, 0.0])
        run_scenario(r, np.array([0.0, 2.0]), pose, lambda t, w=weight: w, duration=0.005, options=opts)


def _warm_planner() -> None:
    import dataclasses

    from planners.paper_case import robot_for
    from planners.planner import PlanningError, plan_task
    from planners.task import default_task

    task = default_task()
    # 4 points a segment, a coarse rho grid; a long dwell: the junction's window kernel too.
    tiny = dataclasses.replace(task, dwell=5.0,
                               segments=tuple(dataclasses.replace(s, n_points=4) for s in task.segments))
    from mcdpr_sim.robot import resolve_robot

    # The rigid robot (the window DP) and a base with accel_max (the (rho, rho_dot) DP, planners.accel).
    for robot in (robot_for(task), resolve_robot("planar_fastkit_friction")):
        try:
            plan_task(robot, tiny, rho_step=0.5, workers=1)
        except PlanningError:              # the kernels ran (and compiled) before any verdict
            pass


WARM_UPS = {"analytic": _warm_analytic, "control": _warm_control, "planner": _warm_planner}


def warm_up(layers=("analytic", "control", "planner"), progress: bool = True) -> list[str]:
    """Compile (and cache) the kernels of ``layers`` that numba has not cached; returns the
    layers compiled. Logs one notice first (WARNING, logger ``mcdpr.compiled``: one stderr line, hidden
    by ``mcdpr -q``), and shows a progress bar, only if there is work."""
    todo = [layer for layer in uncached_layers() if layer in layers]
    if not todo:
        return []
    logging.getLogger("mcdpr.compiled").warning("first run here: compiling the numba kernels (%s; about a minute, "
                                                "once: they are cached for later runs)", ", ".join(todo))
    from tqdm import tqdm

    for layer in tqdm(todo, desc="compile kernels", unit="layer", disable=not progress):
        WARM_UPS[layer]()
    return todo
