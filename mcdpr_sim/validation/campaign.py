"""The validation campaign: build the cases, run them in parallel (cached), summarise, report.

``run_campaign(out_dir, quick=False, workers=None, progress=True) -> dict`` writes
under ``out_dir`` (default ``renders/validation``):

* ``cases/<key>.json``: one finished case (``cases.case_key``: a hash of its inputs,
  its robot file and the code version). A restarted campaign loads these and runs
  only the missing ones; a changed input or source file gives a new key.
* ``plans/``: the plans of the trajectory campaign (planner output, re-exported
  short-time variants).
* ``summary.json``, ``report.md`` and the PNG figures (``report``).

Sizes: quick = 2 configurations x 2 directions per (robot, mode) group and one
Pareto plan plus one short-time plan (t2 = 0.4 s) on the planner's quick grid (about a minute on
2 cores); full = 12 x 6 per group (432 static cases) and every Pareto plan (P1-P3)
plus three short-time plans (t2 = 0.8 s: only nu < 0; 0.45 s and 0.4 s: mu < 0) on the
planner's full grid.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from pathlib import Path

from mcdpr_sim import jsonio

from .cases import GROUPS, StaticCase, case_key, sample_static_cases
from .static import run_static_case

DEFAULT_OUT = Path("renders") / "validation"     # of the current directory
SEED = 2024


@dataclass(frozen=True)
class Size:
    """Campaign size: configurations and directions per group, planner grid, short-time plans."""

    n_configs: int
    n_directions: int
    quick_planner: bool
    pareto_labels: tuple[str, ...]
    short_t2: tuple[float, ...]


QUICK = Size(2, 2, True, ("P1",), (0.4,))
FULL = Size(12, 6, False, ("P1", "P2", "P3"), (0.8, 0.45, 0.4))


def static_cases(size: Size, seed: int = SEED, groups=GROUPS) -> list[StaticCase]:
    """Every static case of the campaign (seed + group index seeds each group)."""
    out = []
    for g, (robot, mode) in enumerate(groups):
        out += sample_static_cases(robot, mode, seed + g, size.n_configs, size.n_directions)
    return out


def run_case(case) -> dict:
    """Run one case of either kind (picklable entry point of the workers)."""
    if case.kind == "static":
        return run_static_case(case)
    from .trajectory import run_trajectory_case
    return run_trajectory_case(case)


def _cached(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _write(path: Path, result: dict) -> None:
    jsonio.write_atomic(path, json.dumps(result, allow_nan=True))   # the cache keeps NaN as NaN


def _work(args):
    case, path = args
    t0 = time.perf_counter()
    try:
        result = run_case(case)
    except Exception as exc:                       # a case that crashes is a finding, not a lost campaign
        result = {"name": case.name, "kind": case.kind, "error": f"{type(exc).__name__}: {exc}"}
    result.setdefault("wall_s", time.perf_counter() - t0)
    result["key"] = path.stem
    _write(path, result)
    return result


def run_cases(cases: list, cache_dir: Path, workers: int | None = None, progress: bool = True) -> list[dict]:
    """Results of ``cases`` in order: cached ones loaded, the others run on ``workers`` processes."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    paths = [cache_dir / f"{case_key(c)}.json" for c in cases]
    results: list[dict | None] = [_cached(p) for p in paths]
    todo = [(i, (c, p)) for i, (c, p, r) in enumerate(zip(cases, paths, results)) if r is None]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = None
    if progress and todo:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="validation cases", unit="case")
    if todo:
        if workers == 1:
            done = map(_work, [a for _, a in todo])
            for (i, _), r in zip(todo, done):
                results[i] = r
                bar and bar.update()
        else:
            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
            with ctx.Pool(workers) as pool:
                index = {a[1]: i for i, a in todo}
                for r in pool.imap_unordered(_work, [a for _, a in todo]):
                    results[index[cache_dir / f"{r['key']}.json"]] = r
                    bar and bar.update()
    if bar is not None:
        bar.close()
    return results  # type: ignore[return-value]


def run_campaign(out_dir=None, quick: bool = False, workers: int | None = None, progress: bool = True,
                 size: Size | None = None) -> dict:
    """Run (or resume) the campaign; write the report; return the summary dict (module doc)."""
    from .report import summarise, write_report
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    out.mkdir(parents=True, exist_ok=True)
    size = size or (QUICK if quick else FULL)
    t0 = time.perf_counter()
    cases: list = static_cases(size)
    t_plan = 0.0
    if size.pareto_labels or size.short_t2:
        from .trajectory import trajectory_cases
        tp = time.perf_counter()
        cases += trajectory_cases(out / "plans", size.quick_planner, size.pareto_labels, size.short_t2,
                                  workers=workers or os.cpu_count() or 1)
        t_plan = time.perf_counter() - tp
    results = run_cases(cases, out / "cases", workers, progress)
    summary = summarise(results)
    summary["runtime_s"] = {"total": time.perf_counter() - t0, "planning": t_plan,
                            "cases_cpu": sum(r.get("wall_s", 0.0) for r in results)}
    summary["size"] = {"quick": bool(quick), "n_configs": size.n_configs, "n_directions": size.n_directions,
                       "pareto": list(size.pareto_labels), "short_t2": list(size.short_t2)}
    write_report(out, summary, results)
    jsonio.write_atomic(out / "summary.json", jsonio.dumps(summary, indent=1))
    return summary
