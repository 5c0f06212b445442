"""Benchmark: the campaign engine, 1 process (no Dask) vs a 2-worker Dask LocalCluster, same run.

Cases: static with ideal cables (every ideal group of ``cases.GROUPS``, CONFIGS x DIRECTIONS each),
static with elastic cables (every elastic group, the same), and the trajectory cases of the
planner's quick grid (P1 and P1 with t2 = 0.4 s; planned once, before the timing). Each engine
runs every case from an empty cache (a folder of its own) through ``campaign.run_cases``:
``workers=1`` in this process, ``workers=2`` on a LocalCluster (start-up included: what a user
waits for). Then, on one more LocalCluster, its start-up (two worker processes importing the
simulator) and the same cases as tasks once it is up (the steady throughput) are timed apart.

Prints, per engine, wall clock and cases/s (the 2-worker one with its start-up and once up) and
the ratio to 1 process; per kind, the time per case (median of the worker-measured ``wall_s``) and
its CPU time (``time.process_time`` around ``run_case``, in this process and on a worker: the cost
on a core of its own, which a shared machine's load does not inflate) and cases/s per worker; the
client's cost
per case (a Dask round trip of an empty task plus the check of the file the worker wrote: the
serial floor of any cluster); and the projected wall clock of a 40,000-case study with the full
campaign's mix of kinds on N machines x C cores: cases x mean worker CPU time per case / (N C), or
the client's floor if that is longer, plus one cluster start-up. The machine is shared: the load
average is printed with the results.

    .venv/bin/python benchmarks/bench_campaign.py [--configs 3] [--directions 4] [--no-trajectory]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from mcdpr_sim.compiled import warm_up
from mcdpr_sim.validation import campaign, engine
from mcdpr_sim.validation.cases import GROUPS, case_key, code_version

STUDY_CASES = 40_000
#: The full campaign's mix (campaign module doc): 432 ideal and 288 elastic static cases, 6 plans.
FULL_MIX = {"static ideal": 432, "static elastic": 288, "trajectory": 6}
MACHINES = (1, 4, 16, 64)
CORES = (2, 16)


def kind(case) -> str:
    return "trajectory" if case.kind == "trajectory" else f"static {case.cables}"


def _noop(x):
    return x


def cpu_of(case) -> float:
    """CPU s (this process's) of one run of ``case``: the cost on a core of its own, whatever the load."""
    t = time.process_time()
    campaign.run_case(case)
    return time.process_time() - t


def timed_run(cases, workers: int, folder: Path) -> tuple[float, list[dict]]:
    code_version.cache_clear()     # hash the source now: the workers about to start read it now too
    t = time.perf_counter()
    results = campaign.run_cases(cases, folder / "cases", workers=workers, progress=False)
    return time.perf_counter() - t, results


def on_cluster(cases, folder: Path, n_noop: int = 300) -> tuple[float, float, float, list[float]]:
    """On one 2-worker LocalCluster: (start-up s: up, and a task per worker that imports the
    simulator done; s to run every case as a task, ``campaign._work``, into an empty cache;
    round trip s per empty task; the worker's CPU s of each case, ``cpu_of``)."""
    (folder / "cases").mkdir(parents=True)
    code_version.cache_clear()
    t = time.perf_counter()
    with engine.open_engine(2) as ex:
        for _ in range(2):
            ex.submit(campaign.static_cases, campaign.Size(1, 1, True, (), ()), name="import")
        while ex.pending:
            list(ex.completed())
        startup = time.perf_counter() - t
        t = time.perf_counter()
        for i, c in enumerate(sorted(cases, key=lambda c: c.kind != "trajectory")):   # as run_cases orders them
            ex.submit(campaign._work, (i, c, (folder / "cases" / f"{case_key(c)}.json").absolute(), "bench"),
                      name="case")
        while ex.pending:
            list(ex.completed())
        steady = time.perf_counter() - t
        t = time.perf_counter()
        for i in range(n_noop):
            ex.submit(_noop, i, name="noop")
        while ex.pending:
            list(ex.completed())
        per_task = (time.perf_counter() - t) / n_noop
        cpu = {}
        for i, c in enumerate(cases):
            ex.submit(cpu_of, c, name="cpu")
        while ex.pending:
            cpu.update({id(c): s for c, s, _ in ex.completed()})
    return startup, steady, per_task, [cpu[id(c)] for c in cases]


def verify_cost(cases, folder: Path) -> float:
    """s per case of the client's check of a cached file (``check_cached``), static cases."""
    paths = [(folder / "cases" / f"{case_key(c)}.json", c) for c in cases if c.kind == "static"]
    paths = [(p, c) for p, c in paths if p.exists()]        # a crashed case may have none
    t = time.perf_counter()
    for p, c in paths:
        campaign.check_cached(p, c)
    return (time.perf_counter() - t) / max(1, len(paths))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--configs", type=int, default=3, help="configurations per group")
    ap.add_argument("--directions", type=int, default=4, help="directions per configuration")
    ap.add_argument("--no-trajectory", action="store_true", help="static cases only (no planning)")
    a = ap.parse_args()

    warm_up(progress=False)
    size = campaign.Size(a.configs, a.directions, True, (), ())
    cases = campaign.static_cases(size, groups=GROUPS)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t_plan = 0.0
        if not a.no_trajectory:
            from mcdpr_sim.validation.trajectory import trajectory_cases
            t = time.perf_counter()
            cases += trajectory_cases(tmp / "plans", True, ("P1",), (0.4,), workers=2)
            t_plan = time.perf_counter() - t
        kinds = sorted({kind(c) for c in cases})
        n_kind = {k: sum(kind(c) == k for c in cases) for k in kinds}
        print(f"{len(cases)} cases ({', '.join(f'{n_kind[k]} {k}' for k in kinds)}); planning {t_plan:.1f} s; "
              f"load average before {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

        wall1, res1 = timed_run(cases, 1, tmp / "one")
        wall2, res2 = timed_run(cases, 2, tmp / "two")
        startup, steady2, per_task, cpu2 = on_cluster(cases, tmp / "steady")
        cpu1 = [cpu_of(c) for c in cases]
        t_verify = verify_cost(cases, tmp / "two")
        same = sum(_text(x) == _text(y) for x, y in zip(res1, res2))
        errors = sum("error" in r for r in res1 + res2)
        load = os.getloadavg()[0]

    n = len(cases)
    print(f"\n{'engine':<34}{'wall s':>9}{'cases/s':>10}{'ratio':>8}")
    print(f"{'1 process (no Dask)':<34}{wall1:9.1f}{n / wall1:10.2f}{1.0:8.2f}")
    print(f"{'LocalCluster, 2 workers':<34}{wall2:9.1f}{n / wall2:10.2f}{wall1 / wall2:8.2f}")
    started = f"  once started ({startup:.1f} s start-up)"
    print(f"{started:<34}{steady2:9.1f}{n / steady2:10.2f}"
          f"{wall1 / steady2:8.2f}")
    print(f"results identical case by case (wall_s aside): {same} of {n}; crashed cases: {errors}; "
          f"load average after {load:.2f}")

    print(f"\nper case (median){'':<1}{'cases':>6}{'wall s, 1 proc':>16}{'wall s, worker':>16}{'CPU s, 1 proc':>15}"
          f"{'CPU s, worker':>15}{'cases/s/worker':>16}")
    per_case = {}
    for k in kinds:
        sel = [j for j, c in enumerate(cases) if kind(c) == k]
        t1 = statistics.median(res1[j]["wall_s"] for j in sel)
        t2 = statistics.median(res2[j]["wall_s"] for j in sel)
        c1 = statistics.median(cpu1[j] for j in sel)
        c2 = statistics.median(cpu2[j] for j in sel)
        per_case[k] = statistics.mean(cpu2[j] for j in sel)       # a core of its own: CPU = wall
        print(f"{k:<18}{n_kind[k]:6d}{t1:16.3f}{t2:16.3f}{c1:15.3f}{c2:15.3f}{1 / max(c2, 1e-9):16.2f}")
    t_client = per_task + t_verify
    print(f"client per case: {1e3 * per_task:.1f} ms Dask round trip + {1e3 * t_verify:.1f} ms checking the file "
          f"= {1e3 * t_client:.1f} ms (at most {1 / t_client:.0f} cases/s whatever the cluster)")

    mix = {k: v for k, v in FULL_MIX.items() if k in per_case}
    mean = sum(per_case[k] * v for k, v in mix.items()) / sum(mix.values())
    cpu = STUDY_CASES * mean
    print(f"\nProjected {STUDY_CASES:,}-case study (mix {', '.join(f'{v} {k}' for k, v in mix.items())}: "
          f"{mean:.3f} worker CPU s per case, {cpu / 3600:.1f} CPU h; one worker per core, each core its own; "
          f"+ {startup:.0f} s start-up):")
    print(f"{'machines':>9}{'cores':>7}{'workers':>9}{'wall':>12}{'  bound by':<12}")
    for c in CORES:
        for m in MACHINES:
            w = m * c
            compute, floor = cpu / w, STUDY_CASES * t_client
            wall = max(compute, floor) + startup
            print(f"{m:9d}{c:7d}{w:9d}{_hms(wall):>12}  {'compute' if compute >= floor else 'the client'}")


def _text(r: dict) -> str:
    return json.dumps({k: v for k, v in r.items() if k != "wall_s"}, sort_keys=True)


def _hms(s: float) -> str:
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.2f} h"


if __name__ == "__main__":       # LocalCluster workers are spawned processes: they import this file
    main()
