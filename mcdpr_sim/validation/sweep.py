"""Design sweep: the planner and the simulation of its plan per robot design (grid or Latin hypercube).

A sweep file (``scenarios/sweeps/*.toml``) names a base robot (``scenarios/robots``), a task
(``scenarios/tasks``), a method and ranges of design parameters (``PARAMETERS``):

* ``base_mass`` (kg): every base's mass;
* ``exit_upper_y``, ``exit_lower_y`` (m): the height of every base's highest / lowest cable exit;
* ``foot_span`` (m): the distance between a base's outermost contacts, scaled about its centre of
  gravity (the other contacts scale with them);
* ``tau_max`` (N): every cable's upper tension limit.

``method = "grid"``: every combination of each parameter's ``values`` (or ``n`` points of
[lo, hi]); ``method = "lhs"``: ``designs`` points of a seeded Latin hypercube
(``scipy.stats.qmc.LatinHypercube(d, seed=seed)``) scaled to each [lo, hi].

Per design (``DesignCase``, one case of the campaign engine ``campaign.run_cases``; the design's
robot table travels with the case and enters its key): the planner (``planners.planner.plan_task``;
``quick``: t step 0.5 s with the exact-window rho step, ``QUICK_T_STEP``) gives t1_min, t2_min
(each minimal over the feasible time set), the fastest feasible pair, the best f2 (the largest over
the feasible set, P3's) and the Pareto plans; the plan ``simulate`` (P1: the fastest) is exported
(``planners.export``) and run closed loop (``sim.run_plan``, the design robot in MuJoCo): the events
per cause, the first one, the stop. A design the robot loader refuses, or for which the planner finds
no plan (``PlanningError``), is a row with its reason (not a failure of the sweep).

Outputs (``run_sweep``; default ``renders/sweep``): ``cases/`` (cache), ``sweep.csv``, ``report.md``
(what ran, on how many workers, how long, the table), ``sweep_times.png`` (t1_min and t2_min against
each parameter, designs with simulated events marked), ``sweep_f2.png`` (best f2 against each
parameter), ``summary.json``.

Cost (measured on this machine, 2 shared cores): the quick planner takes about 1 s per design once
its kernels are compiled (numba, cached on disk), the P1 plan (about 7 s of motion) 1-2 s to
simulate. Measured on 2 workers (LocalCluster): the default sweep (``default.toml``, 4 designs, quick
grid) 10.6-11 s with numba's kernels cached, 31-34 s in a fresh tree (each worker compiles them);
the LHS sweep (``lhs.toml``, 12 designs, full grid) 125 s and, with the cores shared, 192 s (16-29 s
of CPU per design, most of it the full grid's time sets). The full planner grid (t step 0.1 s,
exact rho step) is about 5x the quick one per design.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcdpr_sim import jsonio
from mcdpr_sim.robot import ROBOTS_DIR, TASKS_DIR, robot_from_dict
from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.tomlfile import (
    check_keys,
    checked_name,
    checked_number,
    load_toml,
    short_repr,
)

from . import kinds
from .cases import case_dict, robot_named
from .commands import SWEEP_OUT as DEFAULT_OUT
from .commands import add_sweep_parser, run_alone
from .study import robot_to_dict

KIND = "design"
CODE_FILES = ("mcdpr_sim/validation/sweep.py", "mcdpr_sim/validation/study.py", "mcdpr_sim/validation/kinds.py")
#: Parameters of a design: name -> (what, unit).
PARAMETERS = {"base_mass": ("every base's mass", "kg"), "exit_upper_y": ("highest exit height", "m"),
              "exit_lower_y": ("lowest exit height", "m"), "foot_span": ("contact span", "m"),
              "tau_max": ("every cable's tau_max", "N")}
SWEEP_KEYS = ("name", "robot", "task", "method", "designs", "seed", "quick", "simulate", "cables", "parameters")
PARAM_KEYS = ("values", "lo", "hi", "n")
METHODS = ("grid", "lhs")
LABELS = ("P1", "P2", "P3")
MAX_DESIGNS = 10_000
#: Planner grid of ``quick``: t step 0.5 s with the exact-window rho step (None: ``maps.exact_rho_step``,
#: 2.0 mm at 0.5 s). Not the paper case's quick grid (rho step 10 mm): there a base moving at most
#: 0.2 m/s x 0.1 s between points is frozen, and the FASTKIT's t1_min reads 7.5 s instead of the
#: 5.0 s of the full grid; with exact windows the quick grid gives 5.0 s / 1.0 s (full: 5.0 / 0.9 s)
#: in about 1 s per design (full grid: about 5 s).
QUICK_RHO_STEP, QUICK_T_STEP = None, 0.5


class SweepFileError(InputError):
    """A sweep file is malformed; names the field and the fix."""


@dataclass(frozen=True)
class Sweep:
    name: str
    robot: str
    task: str
    method: str
    designs: tuple[tuple[tuple[str, float], ...], ...]
    quick: bool = True
    simulate: str = "P1"
    cables: str = "ideal"
    seed: int = 0
    source: str = ""


def _fail(name: str, problem: str, fix: str) -> SweepFileError:
    return SweepFileError(f"{name}: {problem}; {fix}")


def _param(v, where: str, method: str) -> tuple[list[float] | None, tuple[float, float] | None, int | None]:
    t = check_keys(v, PARAM_KEYS, where, SweepFileError)
    num = lambda x, n: checked_number(x, n, SweepFileError, minimum=0.0, strictly=True, maximum=1e6)
    if "values" in t:
        if method == "lhs" or any(k in t for k in ("lo", "hi", "n")):
            raise _fail(where, "values is for a grid alone", "give either values = [...] (method = \"grid\") or lo, hi")
        vals = t["values"]
        if not isinstance(vals, list) or not vals:
            raise _fail(f"{where}.values", f"expected a non-empty list, got {short_repr(vals)}", "write e.g. [150.0, 40.0]")
        return [num(x, f"{where}.values[{i}]") for i, x in enumerate(vals)], None, None
    for k in ("lo", "hi"):
        if k not in t:
            raise _fail(f"{where}.{k}", "missing", "give values = [...] or both lo and hi (SI units)")
    lo, hi = num(t["lo"], f"{where}.lo"), num(t["hi"], f"{where}.hi")
    if lo > hi:
        raise _fail(f"{where}.lo", f"lo = {lo:g} > hi = {hi:g}", "give lo <= hi")
    n = t.get("n", 2)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100:
        raise _fail(f"{where}.n", f"expected a whole number in [1, 100], got {short_repr(n)}", "write e.g. n = 3")
    if method == "lhs" and "n" in t:
        raise _fail(f"{where}.n", "n is for a grid", "set the number of designs with designs = ... (method = \"lhs\")")
    return None, (lo, hi), n


def sweep_from_dict(data: dict, source: str = "") -> Sweep:
    """Build and check a Sweep (its design list) from a parsed TOML table (``load_sweep``)."""
    check_keys(data, SWEEP_KEYS, "", SweepFileError)
    name = checked_name(data.get("name", Path(source).stem or "sweep"), "name", SweepFileError)
    robot = checked_name(data.get("robot", "planar_fastkit"), "robot", SweepFileError)
    known = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))
    if robot not in known:
        raise _fail("robot", f"unknown robot {robot!r}", f"use one of {', '.join(known)}")
    n_active = len(robot_named(robot).active_bases)
    if n_active != 1:                    # each design is planned by planners.planner (one active base)
        raise _fail("robot", f"robot {robot!r} has {n_active} active bases but a sweep plans with one",
                    "sweep a robot with one active base (e.g. planar_fastkit)")
    task = checked_name(data.get("task", "paper_pick_place"), "task", SweepFileError)
    tasks = sorted(p.stem for p in TASKS_DIR.glob("*.toml"))
    if task not in tasks:
        raise _fail("task", f"unknown task {task!r}", f"use one of {', '.join(tasks)}")
    method = checked_name(data.get("method", "grid"), "method", SweepFileError)
    if method not in METHODS:
        raise _fail("method", f"unknown method {method!r}", f"use one of {', '.join(METHODS)}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail("seed", f"expected a whole number >= 0, got {short_repr(seed)}", "write e.g. seed = 1")
    quick = data.get("quick", True)
    if not isinstance(quick, bool):
        raise _fail("quick", f"expected true or false, got {short_repr(quick)}", "write quick = true (the quick grid)")
    label = checked_name(data.get("simulate", "P1"), "simulate", SweepFileError)
    if label not in LABELS:
        raise _fail("simulate", f"unknown plan {label!r}", f"use one of {', '.join(LABELS)}")
    cables = checked_name(data.get("cables", "ideal"), "cables", SweepFileError)
    if cables not in ("ideal", "elastic"):
        raise _fail("cables", f"unknown cable model {cables!r}", "use ideal or elastic")
    params = check_keys(data.get("parameters", {}), tuple(PARAMETERS), "parameters", SweepFileError)
    if not params:
        raise _fail("parameters", "no parameter to sweep", f"add a [parameters] table with one of {', '.join(PARAMETERS)}")
    parsed = {k: _param(v, f"parameters.{k}", method) for k, v in params.items()}
    names = sorted(parsed)
    if method == "grid":
        axes = [parsed[k][0] if parsed[k][0] is not None else
                np.linspace(*parsed[k][1], parsed[k][2]).tolist() for k in names]
        count = math.prod(len(a) for a in axes)
        if count > MAX_DESIGNS:
            raise _fail("parameters", f"the grid has {count} designs (> {MAX_DESIGNS})", "use fewer values or method = \"lhs\"")
        designs = [tuple(zip(names, map(float, combo))) for combo in itertools.product(*axes)]
    else:
        n = data.get("designs", 8)
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_DESIGNS:
            raise _fail("designs", f"expected a whole number in [1, {MAX_DESIGNS}], got {short_repr(n)}", "write e.g. designs = 12")
        from scipy.stats import qmc
        u = qmc.LatinHypercube(d=len(names), seed=seed).random(n)
        lo = np.array([parsed[k][1][0] for k in names])
        hi = np.array([parsed[k][1][1] for k in names])
        designs = [tuple(zip(names, map(float, lo + row * (hi - lo)))) for row in u]
    return Sweep(name=name, robot=robot, task=task, method=method, designs=tuple(designs), quick=quick,
                 simulate=label, cables=cables, seed=seed, source=source)


def load_sweep(path) -> Sweep:
    """Load a sweep file (TOML). Raises SweepFileError, one line naming the field and the fix."""
    return load_toml(path, SweepFileError, "sweep", "scenarios/sweeps/default.toml", sweep_from_dict)


def design_robot(base: dict, params: dict) -> dict:
    """The robot table ``base`` (``study.robot_to_dict``) with the design ``params`` applied (module doc)."""
    d = json.loads(json.dumps(base))
    for b in d["bases"]:
        if "base_mass" in params:
            b["mass"] = params["base_mass"]
        ys = {k: v[1] for k, v in b["exits"].items()}
        if "exit_upper_y" in params:
            b["exits"][max(ys, key=ys.get)][1] = params["exit_upper_y"]
        if "exit_lower_y" in params:
            b["exits"][min(ys, key=ys.get)][1] = params["exit_lower_y"]
        if "foot_span" in params:
            xs = [c[0] for c in b["contacts"]]
            k = params["foot_span"] / (max(xs) - min(xs))
            cx = b["cog"][0]
            for c in b["contacts"]:
                c[0] = cx + (c[0] - cx) * k
    if "tau_max" in params:
        for c in d["cables"]:
            c["tau_max"] = params["tau_max"]
    d["name"] = f"{d['name']}_design"
    return d


@dataclass(frozen=True)
class DesignCase:
    """One design of a sweep: base robot and task names, index, the parameters (JSON object, SI
    units), the design robot (JSON table), planner grid, plan to simulate, cable model, code digest."""

    robot: str
    task: str
    sweep: str
    index: int
    params: str
    design: str
    quick: bool
    simulate: str
    cables: str
    code: str
    kind: str = KIND

    @property
    def name(self) -> str:
        return f"{self.robot}/design/{self.sweep}/d{self.index}"


def sweep_cases(sweep: Sweep) -> list[DesignCase]:
    """One case per design, in the sweep's order."""
    code = kinds.source_digest(*CODE_FILES)
    base = robot_to_dict(robot_named(sweep.robot))
    return [DesignCase(sweep.robot, sweep.task, sweep.name, i, json.dumps(dict(p), sort_keys=True),
                       json.dumps(design_robot(base, dict(p)), sort_keys=True), sweep.quick, sweep.simulate,
                       sweep.cables, code)
            for i, p in enumerate(sweep.designs)]


def run_design_case(case: DesignCase) -> dict:
    """Plan and simulate one design (module doc); a JSON-ready dict."""
    from mcdpr_sim.sim.runner import SimOptions, run_plan
    from planners.export import plan_dict, write_plan
    from planners.paper_case import fastest_pair
    from planners.planner import plan_task
    from planners.task import load_task
    t_wall = time.perf_counter()
    out = {"case": case_dict(case), "name": case.name, "kind": KIND, "params": json.loads(case.params),
           "valid": False, "reason": None, "planner": None, "simulated": None}
    try:
        robot = robot_from_dict(json.loads(case.design))
    except InputError as exc:
        out["reason"] = f"invalid design: {' '.join(str(exc).split())}"
        out["wall_s"] = time.perf_counter() - t_wall
        return out
    task = load_task(TASKS_DIR / f"{case.task}.toml")
    if case.quick:
        task = dataclasses.replace(task, rho_step=QUICK_RHO_STEP, t_step=QUICK_T_STEP)
    t0 = time.perf_counter()
    try:
        res = plan_task(robot, task, workers=1)
    except InputError as exc:                       # PlanningError and the planner's input checks
        out["reason"] = f"no plan: {' '.join(str(exc).split())[:300]}"
        out["wall_s"] = time.perf_counter() - t_wall
        return out
    ts = res.time_sets
    sel = {s.label: s for s in res.selection}
    f2 = np.where(ts.feasible, ts.f2, -np.inf)
    out["planner"] = {"t1_min_s": float(ts.t1_min), "t2_min_s": float(ts.t2_min), "fastest": fastest_pair(ts),
                      "best_f2": float(f2.max()), "feasible_pairs": int(ts.feasible.sum()), "pairs": int(ts.feasible.size),
                      "selected": {k: {"t1_s": float(s.t1), "t2_s": float(s.t2), "f2": float(s.f2)} for k, s in sel.items()},
                      "wall_s": time.perf_counter() - t0}
    out["valid"] = True
    s = sel[case.simulate]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mcdpr_sweep_") as tmp:
        path = write_plan(Path(tmp) / f"{case.simulate}.json",
                          plan_dict(robot, task, res.maps.samples, res.schemes[case.simulate], res.maps.rho_step,
                                    label=case.simulate))
        sim = run_plan(robot, path, options=SimOptions(cable_model=case.cables))
    counts: dict[str, int] = {}
    for e in sim.events:
        counts[e.cause.value] = counts.get(e.cause.value, 0) + 1
    first = min(sim.events, key=lambda e: e.onset) if sim.events else None
    out["simulated"] = {"label": case.simulate, "t1_s": float(s.t1), "t2_s": float(s.t2),
                        "events": dict(sorted(counts.items())), "n_events": len(sim.events),
                        "first": None if first is None else {"cause": first.cause.value, "subject": first.subject,
                                                            "time": float(first.onset), "detail": first.detail},
                        "stop": sim.stop.reason, "duration_s": float(sim.log["time"][-1]) if len(sim.log["time"]) else 0.0,
                        "tracking_error_max_m": float(sim.tracking_error().max()) if len(sim.log["time"]) else 0.0,
                        "wall_s": time.perf_counter() - t0}
    out["wall_s"] = time.perf_counter() - t_wall
    return out


def _schema() -> dict:
    from .campaign import Opt
    return {"case": "object", "name": "str", "kind": "str", "key": "str", "wall_s": "fin", "params": "object",
            "valid": "bool", "reason": Opt("str"),
            "planner": Opt({"t1_min_s": "fin", "t2_min_s": "fin", "fastest": Opt("object"), "best_f2": "fin",
                            "feasible_pairs": "int", "pairs": "int", "selected": "object", "wall_s": "fin"}),
            "simulated": Opt({"label": "str", "t1_s": "fin", "t2_s": "fin", "events": "object", "n_events": "int",
                              "first": Opt("object"), "stop": "str", "duration_s": "fin",
                              "tracking_error_max_m": "fin", "wall_s": "fin"})}


def check_design_result(r, case: DesignCase, key: str) -> dict:
    """``r`` if it is a complete, self-consistent result of ``case`` under ``key``; else ``campaign.Rejected``."""
    from .campaign import Rejected
    kinds.check_common(r, case, key, _schema())
    if r["valid"] != (r["planner"] is not None) or r["valid"] == (r["reason"] is not None):
        raise Rejected("inconsistent", "valid, planner and reason disagree")
    if r["params"] != json.loads(case.params):
        raise Rejected("inconsistent", "params are not the case's")
    sim = r["simulated"]
    if sim is not None and sim["n_events"] != sum(sim["events"].values()):
        raise Rejected("inconsistent", "simulated.n_events != the sum of the counts")
    return r


kinds.register(kinds.CaseKind(KIND, DesignCase, run_design_case, check_design_result))


# --------------------------------------------------------------------------- table, figures, report

COLUMNS = ("design", "t1_min_s", "t2_min_s", "fastest_t1_s", "fastest_t2_s", "best_f2", "sim_plan", "sim_events",
           "first_event", "stop", "reason")


def table_rows(sweep: Sweep, results: list[dict]) -> list[dict]:
    """One row per design: its parameters, the planner's numbers, the simulated events."""
    rows = []
    for i, r in enumerate(results):
        p, s = r.get("planner") or {}, r.get("simulated") or {}
        f = p.get("fastest") or {}
        row = {"design": i, **dict(sweep.designs[i]),          # the design's own parameters, whatever happened
               "t1_min_s": p.get("t1_min_s"), "t2_min_s": p.get("t2_min_s"), "fastest_t1_s": f.get("t1_s"),
               "fastest_t2_s": f.get("t2_s"), "best_f2": p.get("best_f2"), "sim_plan": s.get("label"),
               "sim_events": s.get("n_events"),
               "first_event": (s.get("first") or {}).get("cause") if s else None, "stop": s.get("stop"),
               "reason": r.get("reason") or r.get("error")}
        rows.append(row)
    return rows


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if v is None else (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _cell(v) -> str:
    return "-" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v).replace("|", "/")


def _figures(out: Path, sweep: Sweep, rows: list[dict]) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .study_report import _save
    names = [k for k, _ in sweep.designs[0]] if sweep.designs else []
    figs = []
    ok = [r for r in rows if r["t1_min_s"] is not None]
    bad = [r for r in rows if r["t1_min_s"] is None]
    n = max(len(names), 1)
    for fname, keys in (("sweep_times.png", (("t1_min_s", "t1_min (s)", "tab:blue"), ("t2_min_s", "t2_min (s)", "tab:green"))),
                        ("sweep_f2.png", (("best_f2", "best f2 (kg N)", "tab:purple"),))):
        fig, axes = plt.subplots(len(keys), n, figsize=(3.3 * n, 2.9 * len(keys) + 0.5), squeeze=False)
        for row, (key, ylabel, colour) in enumerate(keys):
            for ax, pn in zip(axes[row], names):
                x = np.array([r[pn] for r in ok], float)
                y = np.array([r[key] for r in ok], float)
                ev = np.array([bool(r["sim_events"]) for r in ok], bool)
                ax.scatter(x[~ev], y[~ev], color=colour, marker="o", s=30, label="no simulated event")
                if ev.any():
                    ax.scatter(x[ev], y[ev], color="tab:red", marker="x", s=50, label="simulated events")
                if bad:
                    lo = float(np.min(y)) if y.size else 0.0
                    ax.scatter([r[pn] for r in bad], [lo] * len(bad), color="tab:red", marker="v", s=40,
                               label="no plan / invalid")
                ax.set_xlabel(f"{pn} ({PARAMETERS[pn][1]})")
                ax.set_ylabel(ylabel)
                ax.grid(alpha=0.3)
            axes[row][0].legend(fontsize=7)
        fig.suptitle(f"sweep {sweep.name}: {len(rows)} designs of {sweep.robot} ({sweep.method}, "
                     f"{'quick' if sweep.quick else 'full'} planner grid; plan {sweep.simulate} simulated)", fontsize=10)
        fig.tight_layout()
        figs.append(_save(fig, out / fname))
        plt.close(fig)
    return figs


def _markdown(sweep: Sweep, summary: dict, rows: list[dict], figs: list[str]) -> str:
    rt = summary["runtime_s"]
    L = [f"# Design sweep `{sweep.name}`", "",
         (f"Sweep file `{summary['sweep_file']}`: {len(rows)} designs of `{sweep.robot}` ({sweep.method}"
         f"{f', seed {sweep.seed}' if sweep.method == 'lhs' else ''}) on task `{sweep.task}`, planner grid "
         f"{'quick (t step 0.5 s, exact-window rho step)' if sweep.quick else 'full (the task file)'}, plan {sweep.simulate} "
         f"simulated with {sweep.cables} cables."), "",
         (f"**Cost**: {summary['workers']} workers, {rt['total']:.1f} s wall ({rt['run_cases']:.1f} s running designs; "
         f"cache: {summary['cache']['loaded']} loaded, {summary['cache']['recomputed']} computed), "
         f"{rt['cases_cpu']:.1f} s CPU in the designs ({rt['cases_cpu'] / max(len(rows), 1):.2f} s per design)."), "",
         "| " + " | ".join(rows[0]) + " |" if rows else "", "|" + "---|" * (len(rows[0]) if rows else 0)]
    L += ["| " + " | ".join(_cell(v) for v in r.values()) + " |" for r in rows]
    L += ["", ("t1_min, t2_min: each minimal over the feasible time set (together usually infeasible); fastest: the "
          "feasible pair of least t1 + t2; best f2: the largest f2 (Eq. 35) over the feasible set; sim_events: "
          "events of the simulated plan (`sim.events`: tipping, slack, saturation, infeasible, tracking, ...)."), "",
          "## Figures", ""] + [f"- `{Path(f).name}`" for f in figs] + [""]
    return "\n".join(L)


def run_sweep(sweep_path, out_dir=None, workers: int | None = None, progress: bool = True, quick: bool = False,
              scheduler: str | None = None) -> dict:
    """Load the sweep file, run (or resume) its designs on ``campaign.run_cases``, write the table,
    report and figures under ``out_dir`` (default renders/sweep); return the summary. ``quick``:
    the quick planner grid whatever the file says, and at most 2 designs."""
    from .campaign import CacheStats, run_cases
    kinds.install()               # idempotent: the engine routes this kind even if campaign was reloaded
    t0 = time.perf_counter()
    sweep = load_sweep(sweep_path)
    if quick:
        sweep = dataclasses.replace(sweep, quick=True, designs=sweep.designs[:2])
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    out.mkdir(parents=True, exist_ok=True)
    cases = sweep_cases(sweep)
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(cases)))
    stats = CacheStats()
    t1 = time.perf_counter()
    # The engine's keywords beyond (workers, progress, stats) only when asked (older engines lack them).
    extra = {"scheduler": scheduler} if scheduler else {}
    results = run_cases(cases, out / "cases", workers=n_workers, progress=progress, stats=stats, **extra)
    t_run = time.perf_counter() - t1
    rows = table_rows(sweep, results)
    summary = {"sweep": sweep.name, "sweep_file": str(sweep_path), "robot": sweep.robot, "task": sweep.task,
               "method": sweep.method, "quick": sweep.quick, "designs": len(cases), "workers": n_workers,
               "cache": stats.as_dict(), "rows": rows,
               "runtime_s": {"total": 0.0, "run_cases": t_run, "cases_cpu": sum(r.get("wall_s", 0.0) for r in results)}}
    jsonio.write_atomic(out / "sweep.csv", _csv(rows))
    figs = _figures(out, sweep, rows)
    summary["figures"] = figs
    summary["runtime_s"]["total"] = time.perf_counter() - t0
    jsonio.write_atomic(out / "report.md", _markdown(sweep, summary, rows, figs))
    jsonio.write_atomic(out / "summary.json", jsonio.dumps(summary, indent=1))
    return summary


def cmd_sweep(args) -> int:
    """Run ``mcdpr sweep``; InputErrors propagate (the command line prints them as one line, exit 2)."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise SweepFileError(f"--out: {out} is not a folder; give a folder for the report")
    s = run_sweep(args.sweep, out, workers=args.workers, progress=not getattr(args, "quiet", False), quick=args.quick,
                  scheduler=getattr(args, "scheduler", None))
    print(f"sweep {s['sweep']}: {s['designs']} designs on {s['workers']} workers in {s['runtime_s']['total']:.1f} s; "
          f"report {out / 'report.md'}")
    return 0


def main(argv=None) -> int:
    """``python -m mcdpr_sim.validation.sweep SWEEP.toml``: the subcommand alone (``commands.run_alone``)."""
    return run_alone(add_sweep_parser, "sweep", argv)


if __name__ == "__main__":
    sys.exit(main())
