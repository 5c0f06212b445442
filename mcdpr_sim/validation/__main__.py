"""``python -m mcdpr_sim.validation [--quick] [--workers N] [--out DIR]``: run the campaign, print the summary."""

from __future__ import annotations

import argparse
import json

from .campaign import DEFAULT_OUT, run_campaign


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mcdpr_sim.validation", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="small campaign (about a minute on 2 cores)")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (cases cached under OUT/cases)")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    s = run_campaign(a.out, quick=a.quick, workers=a.workers, progress=not a.no_progress)
    st = s["static"]
    print(json.dumps({"static_cases": st["cases"], "agreement_rate": st["agreement_rate"],
                      "onset_error_rel": st["onset_error_rel"], "mismatches": len(st["mismatches"]),
                      "trajectory": [(t["label"], t["event_agree"], t["onset_error_s"]) for t in s["trajectory"]],
                      "runtime_s": s["runtime_s"], "report": f"{a.out}/report.md"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
