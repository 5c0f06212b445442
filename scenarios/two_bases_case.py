"""Two active bases, end to end (issue 17, item 3): plan, compare with one active base, simulate.

Robot ``scenarios/robots/two_active.toml`` (the paper robot with mb1 driven too, rho_1 in
[-1.5, 0] m at 0.2 m/s). Tasks (``scenarios/two_bases/``): ``left_pick_place`` (the pick point
left of mb1's start: both bases must move; one base cannot do it at any time), ``fast_lift``
(a fast loaded descent that a moved mb1 makes shorter) and ``paper_coarse`` (the paper's path on
the coarse grid). Each is planned
by ``planners.two_bases`` and, with mb1 held (the paper robot), by the one-base planner
``planners.planner.plan_task`` on the same task and grid; t1_min / t2_min and wall times go to
a markdown table. The two-base P1 plan is exported, loaded by the simulator's checks and
simulated (``run_plan``: both bases on their drives).

Writes under OUT: summary.md, summary.json, plans/<task>/P1..P3.json, per simulated task
fig_mu_pick_<task>.png (mu at the pick point over (rho_1, rho_2) with the P1 scheme) and
fig_base_trajectories_<task>.png (rho_1(t), rho_2(t), planned and simulated), and
fig_time_sets.png (feasible (t1, t2) coloured by f2, one vs two active bases, every task).
MCDPR_SHORT=1: a tiny task (5 points per segment, 1 s grid) for the smoke test.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mcdpr_sim.robot import load_robot  # noqa: E402
from mcdpr_sim.sim.runner import load_checked_plan, run_plan  # noqa: E402
from planners.export import write_plan  # noqa: E402
from planners.planner import PlanningError, plan_task  # noqa: E402
from planners.task import load_task, task_from_dict  # noqa: E402
from planners.two_bases import plan_dict_two, plan_two_bases  # noqa: E402

# --- knobs
SHORT = os.environ.get("MCDPR_SHORT") == "1"
OUT = Path(os.environ.get("MCDPR_OUT", "renders")) / "two_bases"
CASE_DIR = ROOT / "scenarios" / "two_bases"
ROBOT_FILE = ROOT / "scenarios" / "robots" / "two_active.toml"
TASK_FILES = ("left_pick_place.toml", "fast_lift.toml", "paper_coarse.toml")
SIMULATE = "P1"                               # which selected two-base plan the closed loop follows
SIMULATE_TASKS = ("left_pick_place", "fast_lift")   # tasks whose plans are exported and simulated


def one_active(robot):
    """The same robot with mb1 held at its start (passive): the paper robot."""
    b = robot.bases[0]
    held = dataclasses.replace(b, role="passive", rho_min=b.rho, rho_max=b.rho, rho_dot_max=0.0,
                               accel_max=0.0, drive_force_max=0.0)
    return dataclasses.replace(robot, name=robot.name + "_mb1_held", bases=(held,) + robot.bases[1:])


def tiny_task():
    return task_from_dict({
        "name": "tiny_left_pick", "path": {"points": [[0.55, 0.8], [0.3, 1.2], [1.2, 0.8]], "phi": 0.0},
        "segments": [{"name": "pick", "mass": 1.0, "points": 5}, {"name": "place", "mass": 2.5, "points": 5}],
        "time": {"law": "quintic", "sampling": "time", "t_max": [6.0, 6.0], "t_step": 1.0, "dwell": 0.0}})


def fmt(x):
    return "none" if not np.isfinite(x) else f"{x:.2f}"


def fmt_s(x):
    return "none" if not np.isfinite(x) else f"{x:.2f} s"


def run_task(robot, task):
    t0 = time.perf_counter()
    two = plan_two_bases(robot, task)
    wall_two = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        one = plan_task(one_active(robot), task, workers=1)
        one_ts, why = one.time_sets, ""
    except PlanningError as exc:
        one, one_ts, why = None, None, str(exc).split(";")[0]
    wall_one = time.perf_counter() - t0
    row = {"task": task.name, "t1_min_two": two.time_sets.t1_min, "t2_min_two": two.time_sets.t2_min,
           "t1_min_one": one_ts.t1_min if one_ts else float("nan"),
           "t2_min_one": one_ts.t2_min if one_ts else float("nan"), "one_refused": why,
           "f1_min_two": two.selection[0].f1 if two.selection else float("nan"),
           "f1_min_one": one.selection[0].f1 if one and one.selection else float("nan"),
           "wall_two_s": wall_two, "wall_one_s": wall_one, "two_timings_s": two.timings,
           "grid": {"cells": list(two.maps.shape), "steps_m": list(two.maps.steps),
                    "points": int(two.maps.samples.n_points), "configurations": int(two.maps.n_configurations),
                    "t_step_s": task.t_step},
           "selection_two": [dataclasses.asdict(s) for s in two.selection],
           "selection_one": [dataclasses.asdict(s) for s in one.selection] if one else []}
    return two, one, row


def fig_mu_pick(robot, task, two, path):
    sc = two.schemes[SIMULATE]
    mu, nu = two.maps.at(sc.times)
    k = int(two.maps.samples.first[1]) - 1                 # the pick point (end of segment 1)
    g1, g2 = two.maps.grids
    m = np.where((mu[k] >= 0) & (nu[k] >= 0), mu[k], np.nan)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    im = ax.pcolormesh(g2, g1, m, shading="nearest", cmap="viridis")
    fig.colorbar(im, ax=ax, label="mu at the pick point (N), blank: mu < 0 or nu < 0")
    ax.plot(sc.beta[:, 1], sc.beta[:, 0], "w.-", lw=1, label=f"{SIMULATE} scheme (all points)")
    ax.plot(sc.beta[k, 1], sc.beta[k, 0], "r*", ms=12, label="at the pick point")
    ax.plot(g2[two.maps.start[1]], g1[two.maps.start[0]], "ws", label="start")
    ax.set(xlabel="rho_2 (m)", ylabel="rho_1 (m)", title=f"{task.name}: t1 = {sc.times[0]:g} s, t2 = {sc.times[1]:g} s")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_base_trajectories(robot, task, two, plans, sim, path):
    fig, axs = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for label, sc in two.schemes.items():
        t = np.asarray(plans[label]["points"]["time"])
        for a, j in zip(axs, two.maps.active):
            a.plot(t, sc.beta[:, list(two.maps.active).index(j)], ".-", label=f"{label} planned")
    if sim is not None:
        for a, j in zip(axs, two.maps.active):
            a.plot(sim.log["time"], sim.log["rho"][:, j], "k-", lw=0.8, alpha=0.7, label=f"{SIMULATE} simulated")
    for a, j in zip(axs, two.maps.active):
        b = robot.bases[j]
        a.axhline(b.rho_min, color="grey", ls=":")
        a.axhline(b.rho_max, color="grey", ls=":")
        a.set_ylabel(f"rho of {b.name} (m)")
        a.legend(fontsize=7)
    axs[-1].set_xlabel("time (s)")
    axs[0].set_title(f"{task.name}: base trajectories (two active bases)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_time_sets(results, path):
    fig, axs = plt.subplots(len(results), 2, figsize=(8, 3.6 * len(results)), squeeze=False)
    for row, (task, two, one) in zip(axs, results):
        for a, ts, what in ((row[0], one.time_sets if one else None, "one active base (mb1 held)"),
                            (row[1], two.time_sets, "two active bases")):
            if ts is None:
                a.text(0.5, 0.5, "no feasible (t1, t2):\nthe path leaves the\none-base workspace", ha="center",
                       va="center", transform=a.transAxes)
                t1, t2 = two.time_sets.t1, two.time_sets.t2
                a.set(xlim=(t1[0], t1[-1]), ylim=(t2[0], t2[-1]))
            else:
                f = np.where(ts.feasible, ts.f2, np.nan)
                a.pcolormesh(ts.t1, ts.t2, f.T, shading="nearest", cmap="magma")
                a.axvline(ts.t1_min, color="c", ls="--", lw=1)
                a.set_title(f"t1_min = {fmt(ts.t1_min)} s, t2_min = {fmt(ts.t2_min)} s", fontsize=8)
            a.set(xlabel="t1 (s)", ylabel="t2 (s)")
            a.text(0.02, 0.98, f"{task.name}\n{what}", transform=a.transAxes, va="top", fontsize=8, color="k",
                   bbox=dict(fc="w", alpha=0.7))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    robot = load_robot(ROBOT_FILE)
    tasks = [tiny_task()] if SHORT else [load_task(CASE_DIR / f) for f in TASK_FILES]
    results, rows = [], []
    for task in tasks:
        two, one, row = run_task(robot, task)
        results.append((task, two, one))
        rows.append(row)
        print(f"{task.name}: two active bases t1_min = {fmt_s(row['t1_min_two'])}, t2_min = {fmt_s(row['t2_min_two'])} "
              f"(wall {row['wall_two_s']:.1f} s); one active base t1_min = {fmt_s(row['t1_min_one'])}, "
              f"t2_min = {fmt_s(row['t2_min_one'])}{' (' + row['one_refused'] + ')' if row['one_refused'] else ''}")
    # Export, check and simulate the two-base plans of every task but the paper's (no gain there).
    tracks = {}
    for task, two, one in results:
        if task.name not in SIMULATE_TASKS and not SHORT:
            continue
        plans = {}
        folder = OUT / "plans" / task.name
        folder.mkdir(parents=True, exist_ok=True)
        for label, sc in two.schemes.items():
            plans[label] = plan_dict_two(robot, task, two.maps, sc, label)
            write_plan(folder / f"{label}.json", plans[label])
            assert all(plans[label]["checks"].values()), plans[label]["checks"]
        load_checked_plan(folder / f"{SIMULATE}.json", robot)
        t0 = time.perf_counter()
        sim = run_plan(robot, folder / f"{SIMULATE}.json")
        wall_sim = time.perf_counter() - t0
        L = sim.log
        ok = L["time"] >= 0
        track = {"stop": sim.stop.reason, "wall_s": wall_sim, "sim_time_s": float(L["time"][-1]),
                 "max_pose_error_m": float(np.abs(L["pose"][ok, :2] - L["pose_ref"][ok, :2]).max()),
                 "max_rho_error_m": [float(x) for x in np.abs(L["rho"][ok] - L["rho_ref"][ok]).max(0)],
                 "min_mu_logged": float(np.nanmin(L["mu"])) if len(L["mu"]) else float("nan"),
                 "times": list(two.schemes[SIMULATE].times)}
        tracks[task.name] = track
        print(f"{task.name} {SIMULATE}: simulated {track['sim_time_s']:.2f} s in {wall_sim:.1f} s, stop: "
              f"{track['stop']}, max tracking error {track['max_pose_error_m'] * 1e3:.2f} mm (platform), "
              f"{max(track['max_rho_error_m']) * 1e3:.2f} mm (bases)")
        fig_mu_pick(robot, task, two, OUT / f"fig_mu_pick_{task.name}.png")
        fig_base_trajectories(robot, task, two, plans, sim, OUT / f"fig_base_trajectories_{task.name}.png")
    fig_time_sets(results, OUT / "fig_time_sets.png")
    lines = ["# Two active bases: one vs two (planners.two_bases)", "",
             f"Robot `{ROBOT_FILE.relative_to(ROOT)}`; one active base = the same robot with mb1 held at rho = 0 "
             "(the paper robot), planned by `planners.planner.plan_task` on the same task and grid.", "",
             "| task | t1_min one (s) | t2_min one (s) | fastest t1+t2 one (s) | t1_min two (s) | t2_min two (s) "
             "| fastest t1+t2 two (s) | cells (rho_1 x rho_2) | points | t_step (s) | wall two (s) | wall one (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {fmt(r['t1_min_one'])} | {fmt(r['t2_min_one'])} | {fmt(r['f1_min_one'])} | "
                     f"{fmt(r['t1_min_two'])} | {fmt(r['t2_min_two'])} | {fmt(r['f1_min_two'])} | "
                     f"{r['grid']['cells'][0]} x {r['grid']['cells'][1]} | "
                     f"{r['grid']['points']} | {r['grid']['t_step_s']:g} | {r['wall_two_s']:.1f} | {r['wall_one_s']:.2f} |")
    lines += [""] + [f"- {r['task']}, one active base: {r['one_refused']}" for r in rows if r["one_refused"]]
    lines += ["", "Pareto selections (t1 s, t2 s, f2), two active bases | one active base:", ""]
    for r in rows:
        sel = lambda xs: ", ".join(f"{x['label']} ({x['t1']:g}, {x['t2']:g}, {x['f2']:.2f})" for x in xs) or "none"  # noqa: E731
        lines.append(f"- {r['task']}: {sel(r['selection_two'])} | {sel(r['selection_one'])}")
    lines += ["", f"Two-base stage times (s), {rows[0]['task']}: " +
              ", ".join(f"{k} {v:.2f}" for k, v in rows[0]["two_timings_s"].items()),
              ""]
    for name, track in tracks.items():
        lines.append(f"- Closed loop of {SIMULATE} ({name}, t1, t2 = {track['times']} s): stop `{track['stop']}`, "
                     f"{track['sim_time_s']:.2f} s simulated in {track['wall_s']:.1f} s, max platform tracking error "
                     f"{track['max_pose_error_m'] * 1e3:.2f} mm, max base tracking error "
                     f"{', '.join(f'{x * 1e3:.2f}' for x in track['max_rho_error_m'])} mm (mb1, mb2), min logged mu "
                     f"{track['min_mu_logged']:.2f} N")
    lines.append("")
    (OUT / "summary.md").write_text("\n".join(lines))
    (OUT / "summary.json").write_text(json.dumps({"rows": rows, "closed_loop": tracks}, indent=1, default=float))
    print(f"wrote {OUT / 'summary.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
