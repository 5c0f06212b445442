"""The numba kernels' first-run compilation: said, shown, done in parallel, then cached.

numba compiles each kernel on its first call and keeps the machine code (``cache=True``) in
``__pycache__`` beside the module, or under ``$NUMBA_CACHE_DIR``. On a fresh clone that is
one to two minutes of CPU inside the first plan, simulation and campaign (whose Dask workers
would each compile the same kernels again); ``warm_up`` does it up front, after one line saying
what is happening, with one progress step per layer, and does nothing (not even the line) when
every kernel of the layers asked for is already cached.

With more than one layer to compile and more than one core, the layers compile in that many
worker processes at once (fresh interpreters, ``_worker_main``: each writes numba's cache; their
cache reads and writes go through one file lock, as numba's index is not safe for two processes
writing one kernel's entries at once); the calling process then loads the machine code from the
cache on first use, as a later run does.

Each command warms the layers it runs (``mcdpr plan``: analytic and planner; ``mcdpr simulate``:
analytic and control; ``mcdpr paper`` and ``mcdpr validate``: all four). A layer counts as cached
when the kernels its warm-up compiled last time (listed in a small file beside numba's cache of
each module, ignored once the source changes) are all in numba's cache; with no such list
(a fresh clone, a changed source), every kernel of its modules counts. A kernel no warm-up calls
(a reference, another robot's path: ``mcdpr plan`` / ``simulate`` of a robot with other than 4
cables or two active bases, outside a campaign) is compiled on its first call, as numba does
(the planner's map workers find it compiled before they fork), and never makes each run warm up
again. To add a kernel module: list it under its layer in ``KERNEL_MODULES`` and
have that layer's warm-up (``WARM_UPS``) call its kernels (``tests/test_compiled.py`` checks each
module has kernels warmed).
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os

#: The modules whose numba kernels each layer's warm-up compiles. "validation": the kernels only the
#: campaign's other robots reach (the six-cable robot's active-set distribution, the shifting AWS of
#: the robots with more than four cables or two active bases, batched for the planner), and the
#: argument types of the campaign's own calls. In the order the layers start compiling in (in
#: parallel: the longest first; validation last, as it calls the analytic and control kernels too
#: and finds more of them cached by then).
KERNEL_MODULES = {
    "planner": ("planners._kernels", "planners._fused_kernels"),
    "analytic": ("mcdpr_sim.analytic._polytope_kernels", "mcdpr_sim.analytic._tension_set_kernels"),
    "control": ("mcdpr_sim.control._distribution_kernels", "mcdpr_sim.control._loop_kernels"),
    "validation": ("mcdpr_sim.analytic._shifting_kernels", "mcdpr_sim.control._active_set_kernels"),
}

LOG = logging.getLogger("mcdpr.compiled")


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


def _stamp(module_name: str) -> list:
    st = os.stat(importlib.import_module(module_name).__file__)
    return [st.st_mtime, st.st_size]            # numba's own stamp of a source file: its index is kept while it holds


def _marker(module_name: str):
    """The file beside numba's cache of ``module_name`` that lists the kernels its layer's warm-up
    compiled (None: numba's private cache API moved)."""
    from pathlib import Path

    try:
        path = Path(_dispatchers(module_name)[0]._cache._cache_path)
    except Exception:
        return None
    return path / f"{module_name}.warm-up.json"


def _warmed_kernels(module_name: str) -> set[str] | None:
    """The kernels of ``module_name`` its layer's warm-up compiled on the current source; None: unknown
    (no warm-up yet, or the source changed since): then every kernel of the module counts."""
    import json

    try:
        rec = json.loads(_marker(module_name).read_text())
        return set(rec["kernels"]) if rec["stamp"] == _stamp(module_name) else None
    except Exception:                      # absent, unreadable or no cache path
        return None


def _record_warmed(layer: str) -> None:
    """After ``layer``'s warm-up: note, per module, the kernels now cached. A kernel no warm-up calls
    (one only another robot's path or a reference uses) then no longer makes every run warm up again."""
    import json

    for m in KERNEL_MODULES[layer]:
        marker = _marker(m)
        if marker is None:
            continue
        names = sorted(d.py_func.__name__ for d in _dispatchers(m) if _cached(d))
        tmp = marker.with_name(f"{marker.name}.{os.getpid()}.tmp")
        try:
            marker.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(json.dumps({"stamp": _stamp(m), "kernels": names}))
            os.replace(tmp, marker)
        except OSError:                    # a read-only cache: the next run checks every kernel, as before
            pass


def uncached_kernels(layer: str, every: bool = False) -> list[str]:
    """The kernels (``module.name``) of ``layer`` with no entry in numba's cache: of those its warm-up
    compiled last time (``every``: of all, whatever the warm-up calls)."""
    out = []
    for m in KERNEL_MODULES[layer]:
        warmed = None if every else _warmed_kernels(m)
        out += [f"{m}.{d.py_func.__name__}" for d in _dispatchers(m)
                if (warmed is None or d.py_func.__name__ in warmed) and not _cached(d)]
    return out


def uncached_layers(layers=None) -> list[str]:
    """The layers (KERNEL_MODULES keys; of ``layers`` if given) with at least one kernel not in numba's cache."""
    return [layer for layer in KERNEL_MODULES if (layers is None or layer in layers) and uncached_kernels(layer)]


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


def _warm_validation() -> None:
    """One static case of each group of the quick campaign (its robots, modes and cable models), run
    as a campaign worker runs it, the results discarded (nothing is written); and the batched AWS
    facets the planner uses for the six-cable robot (the full campaign's trajectory cases)."""
    import math

    import numpy as np

    from mcdpr_sim.analytic.aws_any import worst_case_halfspaces
    from mcdpr_sim.validation.campaign import QUICK, static_cases
    from mcdpr_sim.validation.cases import robot_named
    from mcdpr_sim.validation.static import run_static_case

    done: set = set()
    for case in static_cases(QUICK):
        group = (case.robot, case.mode, case.cables)
        if group not in done and "skipped" not in run_static_case(case):   # skipped: no simulation, the next one
            done.add(group)
    robot = robot_named("six_cables")
    worst_case_halfspaces(robot, np.stack([robot.default_rho()] * 2), np.array([[1.0, 1.0, 0.0]] * 2),
                          robot.active_base, math.inf)


WARM_UPS = {"analytic": _warm_analytic, "control": _warm_control, "planner": _warm_planner,
            "validation": _warm_validation}


def _warm_layer(layer: str) -> None:
    WARM_UPS[layer]()
    _record_warmed(layer)


def jobs_default() -> int:
    """The worker processes ``warm_up`` uses: the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                 # not on Linux
        return os.cpu_count() or 1


def _lock_path(what: str) -> str:
    """A lock file per user, numba cache location and purpose, in the temporary directory."""
    import hashlib
    import tempfile
    from pathlib import Path

    where = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).resolve().parents[1])
    tag = hashlib.sha1(where.encode()).hexdigest()[:12]
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return os.path.join(tempfile.gettempdir(), f"mcdpr-{what}-{uid}-{tag}.lock")


@contextlib.contextmanager
def _locked(path: str):
    """An exclusive lock on the file ``path`` (POSIX ``flock``; elsewhere none) while in the block."""
    try:
        import fcntl
    except ImportError:                    # not POSIX: no lock (and warm_up uses one process)
        yield
        return
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _serialise_cache_io(lock_path: str) -> None:
    """Make this process's numba cache reads and writes hold the file lock at ``lock_path`` (a
    write reads the index, names its data file after the entries it found, then writes both: two
    processes adding entries to one kernel at once could otherwise drop an entry or, worse, point
    one entry at the other's machine code)."""
    from numba.core.caching import IndexDataCacheFile

    save, load = IndexDataCacheFile.save, IndexDataCacheFile.load

    def locked_save(self, key, data):
        with _locked(lock_path):
            return save(self, key, data)

    def locked_load(self, key):
        with _locked(lock_path):
            return load(self, key)

    IndexDataCacheFile.save, IndexDataCacheFile.load = locked_save, locked_load


def _cache_io_lockable() -> bool:
    """Whether ``_serialise_cache_io`` finds numba's (private) cache file class; if numba moved it,
    ``warm_up`` compiles in one process instead."""
    try:
        from numba.core.caching import IndexDataCacheFile
    except ImportError:
        return False
    return callable(getattr(IndexDataCacheFile, "save", None)) and callable(getattr(IndexDataCacheFile, "load", None))


def _worker_main(argv: list[str]) -> int:
    """A worker process of ``warm_up`` (``python -c ...``): warms each layer named on a line of stdin,
    then says its name on a line of the stdout it started with (the warm-ups' own prints go to
    stderr); ends at the end of stdin."""
    import sys

    _serialise_cache_io(_lock_path("numba-cache"))
    # The replies keep a copy of the pipe; file descriptor 1 itself goes to stderr, so that output
    # at C level (MuJoCo's warnings) cannot be read as a reply.
    reply = os.fdopen(os.dup(1), "w")
    sys.stdout.flush()
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    for line in sys.stdin:
        _warm_layer(line.strip())
        print(line.strip(), file=reply, flush=True)
    return 0


_WORKER = "import sys; from mcdpr_sim.compiled import _worker_main; sys.exit(_worker_main(sys.argv[1:]))"


def _warm_parallel(todo: list[str], jobs: int, bar) -> None:
    """The layers of ``todo``, in order, on ``jobs`` worker processes (fresh interpreters, not
    multiprocessing: nothing of the caller's ``__main__`` is imported again), each taking the next
    layer when it is done with one. Their output goes to files, shown only if one fails
    (RuntimeError naming the layer, once the others are done)."""
    import selectors
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[1])      # mcdpr_sim and planners sit side by side here
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
    queue, failed = list(todo), []
    with tempfile.TemporaryDirectory(prefix="mcdpr-compile-") as tmp, selectors.DefaultSelector() as sel:
        workers = []

        def give(proc) -> None:            # the next layer, or the end of its input
            if queue and not failed:
                proc.current = queue.pop(0)
                proc.stdin.write(proc.current + "\n")
                proc.stdin.flush()
            else:
                proc.current = None
                proc.stdin.close()

        try:
            for i in range(jobs):
                log = open(os.path.join(tmp, f"worker{i}.log"), "w+")
                proc = subprocess.Popen([sys.executable, "-c", _WORKER], env=env, text=True,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log)
                proc.log = log
                workers.append(proc)
                sel.register(proc.stdout, selectors.EVENT_READ, proc)
                give(proc)
            while sel.get_map():
                for key, _ in sel.select():
                    proc = key.data
                    if proc.stdout.readline().strip() == proc.current:
                        bar.update()
                        give(proc)
                        continue
                    sel.unregister(proc.stdout)      # its output ended: done, or the warm-up raised
                    if proc.wait() or proc.current is not None:
                        proc.log.seek(0)
                        failed.append((proc.current, proc.returncode, proc.log.read()[-2000:].strip()))
        finally:
            for proc in workers:           # Ctrl-C or an error here: the workers end with this process
                if proc.poll() is None:
                    proc.kill()
                proc.wait()
                for f in (proc.stdin, proc.stdout, proc.log):
                    if not f.closed:
                        f.close()
    if failed:
        raise WarmUpError(failed)


class WarmUpError(RuntimeError):
    """A warm-up worker failed: ``failures`` [(layer, exit status, the end of its log)]; the message is
    one line (each layer and its log's last line), ``log`` the ends of the logs."""

    def __init__(self, failures: list):
        self.failures = failures
        self.log = "\n\n".join(f"[{layer}]\n{text}" for layer, _, text in failures)
        last = [(text.splitlines() or ["no output"])[-1] for _, _, text in failures]
        super().__init__("compiling the numba kernels failed in a worker process: " + "; ".join(
            f"{layer} (exit {rc}): {line}" for (layer, rc, _), line in zip(failures, last)))


def warm_up(layers=("analytic", "control", "planner", "validation"), progress: bool = True,
            jobs: int | None = None) -> list[str]:
    """Compile (and cache) the kernels of ``layers`` that numba has not cached; returns the layers
    compiled. ``jobs``: worker processes (default ``jobs_default()``; 1: in this process, one layer
    after the other). Logs one notice first (WARNING, logger ``mcdpr.compiled``: one stderr line,
    hidden by ``mcdpr -q``), and shows a progress bar, only if there is work. Another process
    warming up the same numba cache (``pytest -n 2``: each test worker) is waited for first: what
    it compiled is then cached here too."""
    if not uncached_layers(layers):
        return []
    with _locked(_lock_path("warm-up")):
        todo = uncached_layers(layers)
        if not todo:
            return []
        jobs = min(len(todo), jobs_default() if jobs is None else max(1, int(jobs)))
        if os.name != "posix" or not _cache_io_lockable():   # no lock: one process (numba's own behaviour)
            jobs = 1
        LOG.warning("first run here: compiling the numba kernels (%s; in %s, about a minute; once: they are "
                    "cached for later runs)", ", ".join(todo), f"{jobs} processes" if jobs > 1 else "one process")
        from tqdm import tqdm

        with tqdm(total=len(todo), desc="compile kernels", unit="layer", disable=not progress) as bar:
            if jobs > 1:
                _warm_parallel(todo, jobs, bar)
            else:
                for layer in todo:
                    _warm_layer(layer)
                    bar.update()
    return todo
