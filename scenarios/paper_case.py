"""The paper case end to end: plan, simulate the selected Pareto solutions, render, validate.

    .venv/bin/python scenarios/paper_case.py        (same as `mcdpr paper`)
"""

import os
from pathlib import Path

# --- knobs -------------------------------------------------------------------------------
SHORT = os.environ.get("MCDPR_SHORT") == "1"         # smoke mode (tests): coarse grids, no render
OUT = Path(os.environ.get("MCDPR_OUT", "renders"))   # outputs
QUICK = SHORT                                        # planner grids: 10 mm / 0.5 s instead of 1 mm / 0.1 s
RENDER = not SHORT                                   # MP4 videos of P1-P3
VALIDATE = not SHORT                                 # quick validation campaign
# -----------------------------------------------------------------------------------------

from mcdpr_sim.paper import run_paper  # noqa: E402

summary = run_paper(OUT, quick=QUICK, render=RENDER, validate=VALIDATE)
