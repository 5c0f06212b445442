"""The paper case end to end (``mcdpr paper`` / ``make demo``).

Stage 1, planning (paper §5-6): efficiency maps, optimal base schemes, time
sets, Pareto front, P1-P3 plans and figures under ``<out>/planner``. Each stage
prints its wall time; ``<out>/paper_summary.json`` collects the results.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from tqdm import tqdm


def run_paper(out: Path, quick: bool = False) -> dict:
    from planners.paper_case import run_paper_case

    out.mkdir(parents=True, exist_ok=True)
    stages: dict[str, float] = {}
    t0 = time.perf_counter()
    with tqdm(desc="plan: efficiency maps", unit="cfg") as bar:
        plan = run_paper_case(out / "planner", quick=quick, progress=bar.update, convergence=False)
    stages["plan_s"] = time.perf_counter() - t0
    summary = {"planner": plan, "stages_s": stages}
    (out / "paper_summary.json").write_text(json.dumps(summary, indent=2, default=str))
    print(f"planner: t1_min = {plan['t1_min_s']} s, t2_min = {plan['t2_min_s']} s "
          f"({stages['plan_s']:.1f} s); outputs under {out}")
    return summary
