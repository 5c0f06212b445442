"""Slack demonstration: a demanded wrench leaves the AWS through a lower-tension facet
and the cable that facet names goes slack.

The default robot holds its platform; the required wrench grows along a direction
chosen so that the ray leaves the AWS through a facet where a cable sits at tau_min.
The script prints the analytic exit (scale and constraints, mcdpr_sim.boundary) beside
the simulated events.

    .venv/bin/python scenarios/slack_demo.py
"""

import os
from pathlib import Path

import numpy as np

# --- knobs -------------------------------------------------------------------------------
SHORT = os.environ.get("MCDPR_SHORT") == "1"              # smoke mode (tests): no video
OUT = Path(os.environ.get("MCDPR_OUT", "renders")) / "scenarios" / "slack_demo"
RHO = np.array([0.0, 2.0])                                # m
POSE = np.array([1.0, 1.0, 0.0])                          # m, m, rad
RAMP_TIME = 2.0                                           # s to reach 1.2 x the AWS exit
SEED = 3                                                  # directions tried in this order
RENDER = not SHORT
# -----------------------------------------------------------------------------------------

from mcdpr_sim.analytic.boundary import ray_exit  # noqa: E402
from mcdpr_sim.control.tension import Mode  # noqa: E402
from mcdpr_sim.render.replay import render_run  # noqa: E402
from mcdpr_sim.robot import default_robot  # noqa: E402
from mcdpr_sim.sim import runner as sim  # noqa: E402
from mcdpr_sim.sim.events import Cause  # noqa: E402

robot = default_robot()
w0 = np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
rng = np.random.default_rng(SEED)
for _ in range(100):                                      # a direction whose exit facet is a lower limit only
    d = rng.normal(size=3) * [1.0, 1.0, 0.2]
    d /= np.linalg.norm(d)
    ex = ray_exit(robot, RHO, POSE, w0, d)
    if ex.kinds.count("slack") == 1 and "tipping" not in ex.kinds:
        break
slack_cable = next(n.split()[0] for n, k in zip(ex.constraints, ex.kinds) if k == "slack")
rate = 1.2 * ex.s_star / RAMP_TIME
ramp = sim.WrenchRamp(tuple(w0), tuple(d), rate, t_start=0.2)
t_star = ramp.time_of(ex.s_star)
res = sim.run_scenario(robot, RHO, POSE, ramp, mode=Mode.TIPPING, duration=t_star + 0.3, out=OUT / "log.npz")
print(f"analytic exit at {t_star:.4f} s through {' & '.join(ex.constraints)}: expect {slack_cable} slack")
for e in res.events:
    print(f"simulated: {e.cause.value} {e.subject} at {e.time:.4f} s ({1e3 * (e.time - t_star):+.1f} ms) {e.detail}")
slack = [e for e in res.events_of(Cause.SLACK) if e.subject == slack_cable]
print("agreement:", "yes" if slack else "no")
if RENDER:
    v = render_run(robot, res.log, res.events, OUT / "slack_demo.mp4")
    print(f"video: {v.path}")
