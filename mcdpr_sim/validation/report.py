"""Campaign summary (numbers) and report (``report.md`` + PNG figures) for a reader new to the code.

``summarise(results)`` -> dict: case counts, event-type agreement, onset error
statistics (median, 95th percentile, worst) and their resolution (``onset_resolution``: one ramp
step and the interpolated onsets' resolution relative to s*, the spread of the ramp phases), every
mismatch with its likely cause,
trajectory comparisons, measured-vs-analytic margin statistics, and ``elastic``
(``summarise_elastic``): the elastic-cable cases per robot, (a) measured slack / torque limit,
(b) the controller's infeasible onset, (c) the platform's departure, each cable's event against
its predicted boundary, the issue's must-show checks, the sag against the ideal twin.
``write_report(out_dir, summary, results)`` writes ``report.md`` and the figures, each to a
temporary file in the same folder renamed into place (a killed run leaves no half file).
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from mcdpr_sim import jsonio
from mcdpr_sim.sim.events import ONSET_RESOLUTION_STEP

from .static import DT, S_END, S_FAST, S_REACH_MAX, T_SLOW
from .tolerances import TOL


def _static_ok(r: dict) -> tuple[bool, bool]:
    err = r.get("onset_error_rel")
    onset_ok = err is not None and abs(err) <= TOL.onset_rel
    return bool(r.get("rows_match")), onset_ok


def explain(r: dict) -> str:
    """A likely cause of a static mismatch, from what the case recorded."""
    p, s = r.get("predicted", {}), r.get("simulated", {})
    gap = p.get("gap_rel")
    if r.get("error"):
        return f"the case crashed: {r['error']}"
    if s.get("s") is None:
        return ("no event up to 1.06 s*: the simulated boundary lies beyond the ramp "
                f"(stop: {s.get('stop', {}).get('reason')})")
    if gap is not None and gap < TOL.grazing_rel:
        return (f"ray grazing an edge: the runner-up facet ({_rows(p.get('runner_up_rows'))}) is only "
                f"{100 * gap:.2f} % farther, within the onset tolerance")
    if s.get("cause") == "tipping" and r["case"]["mode"] == "tipping" and _cables(r) == "elastic":
        return ("elastic cables: the base's tipping row is tight at the boundary, and beyond it the winch loops' "
                f"tensions (not the distribution's) lift its foot in MuJoCo ({s.get('subject')} {s.get('detail')}, "
                f"dated to when the foot force reached zero, {_pct(r.get('onset_error_rel'))} from s*); the simulator "
                "names the lifted foot's row only")
    if s.get("cause") == "tipping" and r["case"]["mode"] == "tipping":
        c = s.get("controller_s")
        ctl = (f"; the controller still reported the predicted boundary at {_pct((c - p['s']) / p['s'])} from s*"
               if c is not None else "")
        return ("dynamics: the distribution held this base at exactly zero tipping margin (its tipping row tight "
                "while feasible), its foot carried 0 N from the start and the base crept up until the lift-off "
                f"detector fired ({s.get('subject')} {s.get('detail')}); lift-off is dated back to when the "
                "force first reached zero" + ctl)
    if set(p.get("rows", [])) != set(s.get("rows", [])) and s.get("rows"):
        return "different facet: the simulated rows are not those predicted (see rows)"
    return "onset outside the tolerance (see error)"


def _cables(r: dict) -> str:
    return r.get("case", {}).get("cables", "ideal")


def _stats(x) -> dict:
    """n, median, max |x| (worst) and min / max of a list of numbers (None when empty)."""
    a = np.array([v for v in x if v is not None], float)
    if not a.size:
        return {"n": 0, "median": None, "worst": None, "min": None, "max": None}
    return {"n": int(a.size), "median": float(np.median(a)), "worst": float(np.abs(a).max()),
            "min": float(a.min()), "max": float(a.max())}


def _twin_key(c: dict) -> tuple:
    return (c["robot"], c["mode"], c["seed"], c["config"], c["direction_index"])


def explain_elastic(r: dict, c: dict) -> str:
    """A likely cause of an elastic cable row whose event misses its boundary (``summarise_elastic``)."""
    el, p = r["elastic"], r["predicted"]
    gap = p.get("gap_rel")
    ref = "s*" if c["reference"] == "s_star" else f"s*_phys = {el['s_physical_rel']:.3f} s*"
    if c["reference"] == "s_star" and gap is not None and gap < TOL.grazing_rel:
        return f"ray grazing an edge: the runner-up facet ({_rows(p.get('runner_up_rows'))}) is only {_pct(gap)} farther"
    if c["event_rel"] is None:
        reach = r["ramp"]["s_end"] / p["s"]
        if c["reference"] == "s_physical" and not el["s_physical_rel"] < reach:
            return (f"the physical boundary {ref} lies beyond the ramp's end ({reach:.3f} s*, capped at "
                    f"{S_REACH_MAX:g} x 1.06 s*); up to there the cable kept at least {c['min_tension_beyond_N']:.2f} N")
        if c["kind"] == "slack":
            return (f"no slack: beyond s* the cable kept at least {c['min_tension_beyond_N']:.2f} N up to the ramp's "
                    f"end ({reach:.3f} s*); the platform's drift kept it taut under the winch's length loop, and "
                    "another cable or base took the loss (see the case's events)")
        if c["max_torque_beyond_rel"] >= 0.99:
            return (f"no saturation event: beyond s* the cable carried up to {c['max_tension_beyond_N']:.2f} N and its "
                    f"motor up to {_pct(c['max_torque_beyond_rel'])} of its torque limit, at the limit in effect but "
                    "a hair below the clamp the event asks for (the winch's length loop asked slightly less than "
                    f"r tau_max) up to the ramp's end ({reach:.3f} s*)")
        return (f"no winch saturation: beyond s* the motor stayed at most {_pct(c['max_torque_beyond_rel'])} of its "
                f"torque limit (cable up to {c['max_tension_beyond_N']:.2f} N) up to the ramp's end ({reach:.3f} s*): "
                "the platform's drift unloaded it, and the loss of authority shows elsewhere (departure, the other "
                "row's event)")
    if c["reference"] == "s_physical" and sorted(el["physical_rows"]) != sorted(p["rows"]):
        return (f"the physical facet at {ref} has other rows ({', '.join(el['physical_rows'])}); beyond s* only the "
                "winch loops hold the platform, so which cable unloads first is theirs, not an optimum's")
    if c["reference"] == "s_physical":
        drift = _um(c["pose_error_at_event_m"])
        if c["event_error_rel"] > 0:
            return (f"slack at {c['event_rel']:.3f} s*, past {ref}: beyond s* only the winch length loops hold the "
                    f"platform, which has drifted {drift} from its reference by then, and the AWS at the drifted pose "
                    "is not the reference's (dynamics add to it)")
        return (f"slack at {c['event_rel']:.3f} s*, before {ref}: beyond s* only the winch length loops hold the "
                "platform, and the tensions they settle on are not the extreme ones that reach the boundary "
                f"(platform drift then {drift})")
    if c["kind"] == "saturation":
        return (f"the motor reached its clamp only at {c['event_rel']:.3f} s*: from s* the cable carried "
                f"{c['tension_at_boundary_N']:.2f} N (commanded {c['command_at_boundary_N']:.2f} N), at the limit in "
                "effect, while the winch's length loop asked a hair less torque than r tau_max until the drift "
                "stretched the cable")
    return f"onset {_pct(c['event_error_rel'])} from {ref} (see the case's events)"


def summarise_elastic(ran: list[dict]) -> dict:
    """The elastic-cable cases (``static.elastic_checks``) per robot, with their ideal twins (module doc).

    Scales are s / s*. ``lower``: slack rows; ``upper``: saturation rows; ``event_error``: the cable's
    event against its reference boundary; ``measured``: (a) the first measured slack (tension below
    the threshold) or torque limit; ``released_before``: slack rows the distribution had put at
    tau_min before s* (their event is then the infeasible onset, (b)); ``infeasible``: (b) - 1;
    ``departure``: (c) - 1, elastic and ideal twin; ``must_show``: the issue's checks."""
    el = [r for r in ran if _cables(r) == "elastic" and "elastic" in r]
    twins = {_twin_key(r["case"]): r for r in ran if _cables(r) == "ideal"}
    by_robot: dict = {}
    mismatches = []
    early = []
    for r in el:
        e, rob = r["elastic"], r["case"]["robot"]
        d = by_robot.setdefault(rob, {"cases": 0, "lower_cases": 0, "rows": {"slack": [], "saturation": []},
                                      "infeasible": [], "departure": [], "departure_ideal": [], "first_slack": [],
                                      "s_physical": [], "floor_lost": [], "baseline": [], "baseline_ideal": [],
                                      "sag": [], "uncompensated": [], "stretch": [], "shift_measured": [],
                                      "shift_uncompensated": [], "not_predicted": 0})
        d["cases"] += 1
        d["lower_cases"] += any(c["kind"] == "slack" for c in e["cables"])
        for c in e["cables"]:
            if c["reference"] == "none":              # the physical facet has other rows: nothing predicted
                d["not_predicted"] += 1
                continue
            d["rows"][c["kind"]].append(c)
            if c["event_error_rel"] is None or abs(c["event_error_rel"]) > TOL.elastic_onset_rel:
                mismatches.append({"name": r["name"], "row": c["row"], "reference": c["reference"],
                                   "event_rel": c["event_rel"], "event_error_rel": c["event_error_rel"],
                                   "cause": explain_elastic(r, c)})
            if c["kind"] == "slack" and c["floor_lost_rel"] is not None:
                d["floor_lost"].append(c["floor_lost_rel"] - 1.0)
        if e["first_slack_rel"] is not None and e["first_slack_rel"] < TOL.early_slack_rel:
            early.append({"name": r["name"], "first_slack_rel": e["first_slack_rel"]})
        d["first_slack"].append(e["first_slack_rel"])
        d["infeasible"].append(None if e["s_infeasible_rel"] is None else e["s_infeasible_rel"] - 1.0)
        dep = r["departure"]["s_rel"]
        d["departure"].append(None if dep is None else dep - 1.0)
        d["baseline"].append(r["departure"]["baseline_m"])
        tw = twins.get(_twin_key(r["case"]))
        if tw is not None and "departure" in tw:
            dep_i = tw["departure"]["s_rel"]
            d["departure_ideal"].append(None if dep_i is None else dep_i - 1.0)
            d["baseline_ideal"].append(tw["departure"]["baseline_m"])
        if math.isfinite(e["s_physical_rel"]) and e["s_physical_rel"] != 1.0:
            d["s_physical"].append(e["s_physical_rel"] - 1.0)
        sg = e["sag"]
        d["sag"].append(sg["measured_m"])
        d["uncompensated"].append(sg["uncompensated_m"])
        d["stretch"].append(sg["stretch_max_m"])
        d["shift_measured"].append(sg["s_shift_measured_rel"])
        d["shift_uncompensated"].append(sg["s_shift_uncompensated_rel"])
    robots = {}
    e_thr = el[0]["elastic"]["threshold_N"] if el else 0.0
    for rob, d in by_robot.items():
        low, up = d["rows"]["slack"], d["rows"]["saturation"]

        def ok(cs):
            return sum(c["event_error_rel"] is not None and abs(c["event_error_rel"]) <= TOL.elastic_onset_rel
                       for c in cs)
        robots[rob] = {
            "cases": d["cases"], "lower_cases": d["lower_cases"], "rows_not_predicted": d["not_predicted"],
            "lower": {"rows": len(low), "within_tol": ok(low), "no_event": sum(c["event_rel"] is None for c in low),
                      "references": sorted({c["reference"] for c in low}),
                      "event_error": _stats([c["event_error_rel"] for c in low]),
                      "event_vs_s_star": _stats([None if c["event_rel"] is None else c["event_rel"] - 1.0 for c in low]),
                      "measured": _stats([c["measured_rel"] for c in low]),
                      "released_before": sum(c["command_rel"] is not None and c["command_rel"] < 1.0 - 1e-3
                                             for c in low),
                      "slack_at_boundary": sum(c["tension_at_boundary_N"] < e_thr for c in low),
                      "tension_at_boundary_N": _stats([c["tension_at_boundary_N"] for c in low]),
                      "floor_lost": _stats(d["floor_lost"])},
            "upper": {"rows": len(up), "within_tol": ok(up), "no_event": sum(c["event_rel"] is None for c in up),
                      "event_error": _stats([c["event_error_rel"] for c in up]),
                      "event_vs_s_star": _stats([None if c["event_rel"] is None else c["event_rel"] - 1.0 for c in up]),
                      "measured": _stats([c["measured_rel"] for c in up]),
                      "tension_at_boundary_N": _stats([c["tension_at_boundary_N"] for c in up])},
            "infeasible": _stats(d["infeasible"]),
            "departure": _stats(d["departure"]), "departure_ideal": _stats(d["departure_ideal"]),
            "departed_before_boundary": sum(x is not None and x < 0 for x in d["departure"]),
            "first_slack": _stats(d["first_slack"]),
            "s_physical": _stats(d["s_physical"]),
            "sag": {"baseline_m": _stats(d["baseline"]), "baseline_ideal_m": _stats(d["baseline_ideal"]),
                    "held_m": _stats(d["sag"]), "stretch_max_m": _stats(d["stretch"]),
                    "uncompensated_m": _stats(d["uncompensated"]),
                    "s_shift_measured_rel": _stats(d["shift_measured"]),
                    "s_shift_uncompensated_rel": _stats(d["shift_uncompensated"])},
        }
    # The must-show: slack within 2 % of s* on every lower-limit case of >= 3 robots (those
    # whose lower limit is physical, tau_min = 0: reference s*), no slack event below 0.9 s*.
    passing = sorted(rob for rob, x in robots.items()
                     if x["lower"]["rows"] and x["lower"]["references"] == ["s_star"]
                     and x["lower"]["within_tol"] == x["lower"]["rows"])
    return {"cases": len(el), "threshold_N": el[0]["elastic"]["threshold_N"] if el else None,
            "robots": robots, "mismatches": mismatches, "early_slack": early,
            "must_show": {"robots_all_lower_within_tol": passing, "at_least_three_robots": len(passing) >= 3,
                          "no_slack_below": TOL.early_slack_rel, "early_slack_cases": len(early),
                          "tolerance_rel": TOL.elastic_onset_rel}}


#: One 1 ms step of the static ramps' slow phase, relative to s* (``static``: 0.032 %).
STEP_REL = DT * (S_END - S_FAST) / T_SLOW


def onset_resolution(ran: list[dict]) -> dict:
    """How finely the static onsets are resolved: one ramp step (``step_rel``) and the interpolated
    onsets' resolution (``resolution_rel``, ``sim.events.ONSET_RESOLUTION_STEP`` of a step), relative
    to s*; the ramp phases of the cases run (``cases.ramp_phases``): how many distinct, their range
    and the widest gap they leave on the step (1 when all share one phase)."""
    ph = np.sort(np.unique([float(r["case"].get("ramp_phase", 0.5)) for r in ran]))
    gap = float(np.diff(np.r_[ph, ph[0] + 1.0]).max()) if ph.size else None
    return {"step_rel": STEP_REL, "resolution_rel": ONSET_RESOLUTION_STEP * STEP_REL,
            "resolution_step": ONSET_RESOLUTION_STEP, "phases": int(ph.size),
            "phase_min": float(ph[0]) if ph.size else None, "phase_max": float(ph[-1]) if ph.size else None,
            "phase_gap_max": gap}


def summarise(results: list[dict]) -> dict:
    static = [r for r in results if r.get("kind") == "static"]
    ran = [r for r in static if "skipped" not in r and "error" not in r]
    skipped = [r for r in static if "skipped" in r]
    errors = [r for r in results if "error" in r]
    errs = np.array([abs(r["onset_error_rel"]) for r in ran if r.get("onset_error_rel") is not None])
    rows_ok = sum(_static_ok(r)[0] for r in ran)
    exact = sum(bool(r.get("rows_exact")) for r in ran)
    kind_ok = sum(bool(r.get("kind_match")) for r in ran)
    both = sum(all(_static_ok(r)) for r in ran)
    mismatches = [{"name": r["name"], "predicted": r["predicted"]["rows"], "simulated": r["simulated"].get("rows"),
                   "onset_error_rel": r.get("onset_error_rel"), "cause": explain(r)}
                  for r in ran if not all(_static_ok(r))]
    extra = [{"name": r["name"], "predicted": r["predicted"]["rows"], "extra_rows": r.get("extra_rows"),
              "gap_rel": r["predicted"].get("gap_rel")} for r in ran if r.get("rows_match") and not r.get("rows_exact")]
    by_group: dict = {}
    for r in ran:
        g = f"{r['case']['robot']} / {r['case']['mode']}" + ("" if _cables(r) == "ideal" else f" / {_cables(r)}")
        d = by_group.setdefault(g, {"cases": 0, "agree": 0, "kinds": {}, "errors": []})
        d["cases"] += 1
        d["agree"] += all(_static_ok(r))
        for k in r["predicted"]["kinds"]:
            d["kinds"][k] = d["kinds"].get(k, 0) + 1
        if r.get("onset_error_rel") is not None:
            d["errors"].append(abs(r["onset_error_rel"]))
    for d in by_group.values():
        e = np.array(d.pop("errors"))
        d["median_error_rel"] = float(np.median(e)) if e.size else None
        d["worst_error_rel"] = float(e.max()) if e.size else None
    feet = [f for r in ran for f in r.get("foot_check", [])]
    # Physical sliding: classic mode (the distribution ignores the base rows), a friction-held base
    # slides in MuJoCo; its onset is the measured base displacement (``sim.sliding``).
    slide = [r for r in ran if r["case"]["mode"] == "classic" and r["predicted"]["kinds"] == ["sliding"]]
    slide_err = [r["onset_error_rel"] for r in slide if r.get("onset_error_rel") is not None]
    tip = [r["tip_margins"]["max_rel"] for r in ran if r.get("tip_margins", {}).get("max_rel") is not None]
    traj = [r for r in results if r.get("kind") == "trajectory" and "error" not in r]
    tsum = []
    for r in traj:
        tsum.append({"label": r["label"], "times": r["times"]["segments"], "expect_events": r["expect_events"],
                     "predicted_t_mu": r["predicted"]["t_mu"], "predicted_t_nu": r["predicted"]["t_nu"],
                     "predicted_rows": r["predicted"]["rows"], "simulated_t": r["simulated"]["time"],
                     "simulated_cause": r["simulated"]["cause"], "simulated_rows": r["simulated"]["rows"],
                     "onset_error_s": r.get("onset_error_s"), "rows_match": r.get("rows_match"),
                     "event_agree": r["event_agree"], "mu_track_max_abs": r["mu_track_max_abs"],
                     "mu_points_max_abs": r["mu_points_max_abs"], "tracking_error_max_m": r["tracking_error_max_m"],
                     "tip_margin_max_rel": r["tip_margins"]["max_rel"],
                     "tip_margin_inertia_max_rel": r.get("tip_margins_inertia", {}).get("max_rel"),
                     "tip_margin_inertia_p95_rel": r.get("tip_margins_inertia", {}).get("p95_rel"),
                     "other_events": r["other_events"]})
    return {
        "static": {
            "cases": len(static), "ran": len(ran), "skipped": len(skipped),
            "skip_reasons": sorted({r["skipped"] for r in skipped}),
            "rows_agree": rows_ok, "rows_exact": exact, "kind_agree": kind_ok,
            "agree": both, "agreement_rate": both / len(ran) if ran else None,
            "type_agreement_rate": rows_ok / len(ran) if ran else None,
            "onset_error_rel": {"median": float(np.median(errs)) if errs.size else None,
                                "p95": float(np.percentile(errs, 95)) if errs.size else None,
                                "worst": float(errs.max()) if errs.size else None,
                                "within_tol": int((errs <= TOL.onset_rel).sum()), "n": int(errs.size)},
            "onset_resolution": onset_resolution(ran),
            "by_group": by_group, "mismatches": mismatches, "extra_rows": extra,
            "foot_check": {"n": len(feet),
                           "max_force_rel": max((f["force_rel"] for f in feet), default=None),
                           "within_tol": sum(f["force_rel"] <= TOL.foot_force_rel for f in feet),
                           "unloaded_before_boundary": sum((f["s_unload"] or 0) < 0.999 * 1 for f in feet
                                                           if f["s_unload"] is not None)},
            "tip_margin_rel": {"median": float(np.median(tip)) if tip else None,
                               "worst": float(np.max(tip)) if tip else None, "n": len(tip)},
            "sliding": {"n": len(slide), "robots": sorted({r["case"]["robot"] for r in slide}),
                        "agree": sum(all(_static_ok(r)) for r in slide),
                        "named": sum(bool(r.get("rows_exact")) for r in slide),
                        "median_error_rel": float(np.median(np.abs(slide_err))) if slide_err else None,
                        "worst_error_rel": float(np.max(np.abs(slide_err))) if slide_err else None,
                        "earliest_rel": float(1.0 + min(slide_err)) if slide_err else None,
                        "facets_reported": sum(1 for r in ran if r["case"]["mode"] == "tipping"
                                               and "sliding" in r["predicted"]["kinds"])},
        },
        "elastic": summarise_elastic(ran),
        "trajectory": tsum,
        "errors": [{"name": r.get("name"), "error": r["error"]} for r in errors],
        "tolerances": {k: getattr(TOL, k) for k in TOL.__dataclass_fields__},
    }


# --------------------------------------------------------------------------- figures


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _figures(out: Path, results: list[dict]) -> list[str]:
    plt = _plt()
    ran = [r for r in results if r.get("kind") == "static" and r.get("simulated", {}).get("s") is not None]
    figs = []
    if ran:
        kinds = sorted({"+".join(r["predicted"]["kinds"]) for r in ran})
        fig, ax = plt.subplots(figsize=(6, 5))
        for k in kinds:
            sel = [r for r in ran if "+".join(r["predicted"]["kinds"]) == k]
            ax.scatter([r["predicted"]["s"] for r in sel], [r["simulated"]["s"] for r in sel], s=12, label=k)
        m = max(max(r["predicted"]["s"] for r in ran), max(r["simulated"]["s"] for r in ran))
        ax.plot([0, m], [0, m], "k-", lw=0.6)
        ax.set_xlabel("predicted boundary s* (analytic)")
        ax.set_ylabel("simulated onset s")
        ax.set_title("Static cases: onset along the wrench ray")
        ax.legend(title="facet kinds", fontsize=7)
        figs.append(_save(fig, out / "onset_scatter.png"))
        e = np.array([100 * r["onset_error_rel"] for r in ran])
        fig, (ax, zoom) = plt.subplots(1, 2, figsize=(10, 3.5))
        ax.hist(e, bins=error_bins(e, 100 * TOL.onset_rel), log=True)   # log: a lone outlier stays visible
        ax.set_title("Static cases: onset error against the analytic boundary", fontsize=9)
        ax.axvline(-100 * TOL.onset_rel, color="r", lw=0.8)
        ax.axvline(100 * TOL.onset_rel, color="r", lw=0.8, label="tolerance")
        ax.set_xlabel("onset error (s_sim - s*) / s*  (%)")
        ax.set_ylabel("cases (log scale)")
        ax.legend()
        # Interpolated onsets agree far inside one step: at the tolerance's scale they are one bar.
        zoom.hist(e, bins=zoom_bins(e))
        zoom.set_title(f"zoom on the errors (one 1 ms ramp step: {100 * STEP_REL:.3f} %)", fontsize=9)
        zoom.set_xlabel("onset error (%)")
        zoom.set_ylabel("cases")
        figs.append(_save(fig, out / "onset_error_hist.png"))
        meas = [x for r in ran for x in np.ravel(r.get("tip_margins", {}).get("samples", {}).get("measured", []))]
        ana = [x for r in ran for x in np.ravel(r.get("tip_margins", {}).get("samples", {}).get("analytic", []))]
        if meas:
            fig, ax = plt.subplots(figsize=(5, 5))
            ax.scatter(ana, meas, s=3)
            m = max(max(ana), max(meas))
            ax.plot([0, m], [0, m], "k-", lw=0.6)
            ax.set_xlabel("analytic tipping margin -m_Cl or m_Cr (N m)")
            ax.set_ylabel("measured N_r d or N_l d (N m, MuJoCo contacts)")
            ax.set_title("Tipping margins, static cases (bases seated)")
            figs.append(_save(fig, out / "tipping_margins_static.png"))
    el = [r for r in results if r.get("kind") == "static" and "elastic" in r]
    if el:
        figs.append(_elastic_figure(plt, out / "elastic_onsets.png", el))
    for r in results:
        if r.get("kind") != "trajectory" or "series" not in r:
            continue
        s = r["series"]
        fig, axs = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        axs[0].plot(s["t"], s["mu_predicted"], label="mu at the reference (analytic)")
        axs[0].plot(s["t"], s["mu_measured"], "--", label="mu at the measured state (simulator log)")
        axs[0].plot(s["plan_t"], s["plan_mu"], ".", ms=3, label="planner's mu at its points")
        axs[0].axhline(0, color="k", lw=0.5)
        if r["simulated"]["time"] is not None:
            for a in axs:
                a.axvline(r["simulated"]["time"], color="r", lw=0.8)
        axs[0].set_ylabel("capacity margin mu (N)")
        axs[0].legend(fontsize=7)
        tm, ta = np.array(s["tip_measured"]), np.array(s["tip_analytic"])
        for c in range(tm.shape[1]):
            axs[1].plot(s["t"], ta[:, c], lw=0.8)
            axs[1].plot(s["t"], tm[:, c], "--", lw=0.8)
        axs[1].set_ylabel("tipping margins (N m)\nsolid analytic+inertia, dashed feet")
        axs[2].plot(s["t"], s["tension_margin_analytic"], label="analytic (distribution at the reference)")
        axs[2].plot(s["t"], s["tension_margin_measured"], "--", label="applied tensions")
        axs[2].set_ylabel("min tension margin (N)")
        axs[2].set_xlabel("time (s)")
        axs[2].legend(fontsize=7)
        fig.suptitle(f"Plan {r['label']}: t1, t2 = {', '.join(f'{x:g}' for x in r['times']['segments'])} s")
        figs.append(_save(fig, out / f"trajectory_{r['label']}.png"))
    return figs


#: Narrowest histogram bin of the onset errors (% of s*): a tenth of a 1 ms ramp step (0.032 %),
#: so errors that are equal up to rounding (1e-13 apart) share one visible bar.
MIN_BIN_PCT = 0.01
#: Bins across the histogram's view (the errors and the tolerance lines, +-tol_pct).
N_BINS = 60


def error_bins(e_pct, tol_pct: float) -> np.ndarray:
    """Bin edges (%) for onset errors e_pct (%): the view spans the errors and +-tol_pct, each
    bin is view / N_BINS wide but at least MIN_BIN_PCT, and the edges sit on multiples of the
    width (so equal errors never straddle an edge, and a single value gives one visible bar)."""
    e = np.asarray(e_pct, float)
    e = e[np.isfinite(e)]
    half = max(float(np.abs(e).max()) if e.size else 0.0, tol_pct)
    w = max(2 * half / N_BINS, MIN_BIN_PCT)
    lo = math.floor((min(e.min(), -tol_pct) if e.size else -tol_pct) / w) * w
    hi = math.ceil((max(e.max(), tol_pct) if e.size else tol_pct) / w) * w
    return lo + w * np.arange(round((hi - lo) / w) + 2)


#: Bins of the zoomed onset-error histogram (the errors' own range).
N_ZOOM_BINS = 30


def zoom_bins(e_pct) -> np.ndarray:
    """Bin edges (%) over the range of the onset errors e_pct (%) alone, N_ZOOM_BINS of them; errors
    equal up to rounding get one bar a tenth of their size wide (1e-9 % if they are 0)."""
    e = np.asarray(e_pct, float)
    e = e[np.isfinite(e)]
    if not e.size:
        return np.array([-1e-9, 1e-9])
    lo, hi = float(e.min()), float(e.max())
    if hi - lo <= 1e-9 * max(abs(lo), abs(hi), 1e-9):
        half = max(0.05 * abs(lo), 1e-9)
        return np.array([lo - half, hi + half])
    pad = 0.02 * (hi - lo)
    return np.linspace(lo - pad, hi + pad, N_ZOOM_BINS + 1)


def _elastic_figure(plt, path: Path, el: list[dict]) -> str:
    """Per robot: each cable's event against its boundary (left); (a), (b), (c) against s* (right)."""
    robots = sorted({r["case"]["robot"] for r in el})
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5), sharey=False)
    jit = np.random.default_rng(0)
    for x, rob in enumerate(robots):
        rs = [r for r in el if r["case"]["robot"] == rob]
        for kind, mk, off in (("slack", "o", -0.12), ("saturation", "x", 0.12)):
            y = [100 * c["event_error_rel"] for r in rs for c in r["elastic"]["cables"]
                 if c["kind"] == kind and c["event_error_rel"] is not None]
            axs[0].scatter(x + off + 0.04 * jit.standard_normal(len(y)), y, s=10, marker=mk,
                           label=kind if x == 0 else None, color="C0" if kind == "slack" else "C3")
        for k, (key, lab) in enumerate((("measured", "(a) measured slack"), ("infeasible", "(b) infeasible"),
                                        ("departure", "(c) departure"))):
            if key == "measured":
                y = [100 * (c["measured_rel"] - 1) for r in rs for c in r["elastic"]["cables"]
                     if c["kind"] == "slack" and c["measured_rel"] is not None]
            elif key == "infeasible":
                y = [100 * (r["elastic"]["s_infeasible_rel"] - 1) for r in rs if r["elastic"]["s_infeasible_rel"] is not None]
            else:
                y = [100 * (r["departure"]["s_rel"] - 1) for r in rs if r["departure"]["s_rel"] is not None]
            axs[1].scatter(x + 0.2 * (k - 1) + 0.03 * jit.standard_normal(len(y)), y, s=8, color=f"C{k + 1}",
                           label=lab if x == 0 else None)
    for ax in axs:
        ax.set_xticks(range(len(robots)), robots, rotation=15, fontsize=8)
        ax.axhline(0, color="k", lw=0.5)
    for sgn in (-1, 1):
        axs[0].axhline(sgn * 100 * TOL.elastic_onset_rel, color="r", lw=0.8)
    axs[0].set_ylabel("event onset vs its boundary (%)\n(s*; s*_phys for a slack row with tau_min > 0)")
    axs[0].set_title("Elastic cables: slack / winch saturation events")
    axs[1].set_ylabel("s / s* - 1 (%)")
    axs[1].set_title("(a) measured T < threshold, (b) controller, (c) platform")
    axs[1].set_ylim(-15, 15)
    for ax in axs:
        ax.legend(fontsize=7)
    return _save(fig, path)


def _save(fig, path: Path) -> str:
    """Write fig as PNG to path through a temporary file in the same folder and a rename (the
    temporary name is ``jsonio.write_atomic``'s, so ``campaign.clean_stale_temp`` finds it)."""
    import matplotlib.pyplot as plt
    try:
        fig.tight_layout()
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                fig.savefig(f, format="png", dpi=110)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    finally:
        plt.close(fig)
    return path.name


# --------------------------------------------------------------------------- markdown


def _pct(x) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.3f} %"


def _pct_err(x) -> str:
    """An onset error (relative) in %, two significant digits at least: interpolated onsets agree to
    far less than the 0.001 % that ``_pct`` shows."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    v = 100 * x
    digits = 3 if v == 0 or abs(v) >= 0.01 else 1 - math.floor(math.log10(abs(v)))
    return f"{v:.{digits}f} %"


def _mm(x) -> str:
    return "-" if x is None else f"{1e3 * x:.3f} mm"


def _um(x) -> str:
    return "-" if x is None else f"{1e6 * x:.1f} um"


def _rows(rows) -> str:
    """Constraint rows as a person reads them: 'c11 upper, c12 upper' ('-' when none)."""
    return ", ".join(map(str, rows)) if rows else "-"


def _seconds(x) -> str:
    """A duration for a person: '42.3 s', '12 min 5 s', '1 h 02 min'."""
    if x is None:
        return "-"
    x = float(x)
    if x < 60:
        return f"{x:.1f} s"
    m, sec = divmod(round(x), 60)
    if m < 60:
        return f"{m} min {sec} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


def _runtime(rt: dict) -> str:
    """``summary["runtime_s"]`` as a sentence."""
    if not rt:
        return "not recorded"
    return (f"{_seconds(rt.get('total'))} wall clock in all, of which {_seconds(rt.get('planning'))} planning the "
            f"trajectory cases; the cases took {_seconds(rt.get('cases_cpu'))} of CPU time summed over the workers "
            "(cached cases count their first run's time)")


def _cache(c: dict) -> str:
    """``summary["cache"]`` (``campaign.CacheStats``) as a sentence."""
    if not c:
        return "not recorded"
    rej = c.get("rejected") or {}
    why = "; ".join(f"{n} {reason}" for reason, n in sorted(rej.items()))
    return (f"{c.get('loaded', 0)} cases loaded from OUT/cases, {c.get('recomputed', 0)} computed (of which "
            f"{sum(rej.values())} replaced a rejected cached file{f': {why}' if why else ''}), "
            f"{c.get('temp_files_removed', 0)} stale temporary files removed")


def _tolerance(k: str, v) -> str:
    return f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}"


def _rel(st: dict, key: str = "median") -> str:
    return _pct(st.get(key)) if st else "-"


def _elastic_section(es: dict | None) -> list[str]:
    """Markdown of ``summarise_elastic``'s numbers (empty without elastic cases)."""
    if not es or not es["cases"]:
        return []
    ms = es["must_show"]
    L = ["## Static cases with elastic cables (winch-driven, issue 12)", "",
         "The same rays, now with physical cables: each cable is a pull-only spring (EA / L) reeled by a "
         "torque- and speed-limited winch (`mjcf.winch`), so a slack cable (measured tension below "
         f"{es['threshold_N']:g} N) and a saturated winch (motor at its "
         "torque limit) are physics, not the controller's verdict. Each elastic case has an ideal twin (same "
         "configuration and ray). Three onsets are kept apart, because only some are independent:",
         "",
         "- **(a) measured**: the first s where the named cable's measured tension falls below the threshold "
         "(slack rows) or its winch torque reaches the limit (saturation rows), whatever was commanded. With "
         "tau_min = 0 the distribution often *releases* the cable to 0 N before s* (it is the first limit its "
         "closest-to-mid tensions meet); (a) then shows that release and that the physical cable follows it, "
         "not the boundary.",
         "- **(b) infeasible**: the controller's first infeasible step. The distribution works on the same "
         "polytope as the analysis: this agrees by construction, up to the ramp's timing.",
         "- **(c) departure**: the platform leaving its reference by "
         f"{1e3 * TOL.departure_m:.1f} mm more than its held error (pose error, angle times 0.15 m), from the "
         "measured pose alone: the cables have lost authority. Dynamics delay it: the unbalanced wrench grows "
         "from zero at s*.",
         "- **event**: the cable's slack / saturation event (`sim.events`: a measured slack while tension was "
         "asked for or the request was infeasible; a torque limit not asked for). With tau_min = 0 and the cable "
         "released before s*, its onset is (b)'s by construction; only where the row binds last does the measured "
         "tension reach 0 N at s* itself. With tau_min > 0 (tension_floor) the lower limit is the controller's "
         "floor, not physics: the physical cable goes slack at s*_phys, the exit from the AWS with the cables' "
         "physical limits (0 N, torque_max / r), and its event is compared with s*_phys; losing the floor "
         "(measured below tau_min - threshold) is what happens at s*.", "",
         f"- must show: slack onset within {_pct(ms['tolerance_rel'])} of s* on every lower-limit case with a "
         f"physical lower limit: **{', '.join(ms['robots_all_lower_within_tol']) or 'no robot'}** "
         f"({'>= 3 robots: yes' if ms['at_least_three_robots'] else 'fewer than 3 robots'}); slack events below "
         f"{ms['no_slack_below']:g} s*: **{ms['early_slack_cases']}**. Read with the 'released before s*' column: "
         "those rows' events sit at (b) by construction; the rows that bind last, and 'measured slack at s*' (the "
         "named cable's measured tension below the threshold at the first step past s*), are the physical part.", "",
         "| robot | cases (lower-limit) | slack event vs reference: within / rows, median, worst | reference | "
         "released before s* | measured slack at s* | (a) measured slack s/s*: min, median | (b) infeasible - 1: median, worst | "
         "saturation event: within / rows, median, worst | (c) departure - 1: elastic median [min, max] / ideal median |"
         " first slack s/s*: min |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for rob, x in sorted(es["robots"].items()):
        lo, up, dep = x["lower"], x["upper"], x["departure"]
        f = lambda v: "-" if v is None else f"{v:.4f}"   # noqa: E731
        L.append(f"| {rob} | {x['cases']} ({x['lower_cases']}) | {lo['within_tol']} / {lo['rows']}, "
                 f"{_rel(lo['event_error'])}, {_rel(lo['event_error'], 'worst')} | {', '.join(lo['references']) or '-'} | "
                 f"{lo['released_before']} / {lo['rows']} | {lo['slack_at_boundary']} / {lo['rows']} | "
                 f"{f(lo['measured']['min'])}, {f(lo['measured']['median'])} | "
                 f"{_rel(x['infeasible'])}, {_rel(x['infeasible'], 'worst')} | {up['within_tol']} / {up['rows']}, "
                 f"{_rel(up['event_error'])}, {_rel(up['event_error'], 'worst')} | {_rel(dep)} [{_rel(dep, 'min')}, "
                 f"{_rel(dep, 'max')}] / {_rel(x['departure_ideal'])} | {f(x['first_slack']['min'])} |")
    fl = [(rob, x) for rob, x in sorted(es["robots"].items()) if x["s_physical"]["n"]]
    for rob, x in fl:
        lo, up, sp = x["lower"], x["upper"], x["s_physical"]
        L += ["", f"**{rob}** (tau_min > 0): s*_phys lies {_rel(sp, 'min')} to {_rel(sp, 'max')} beyond s* (median "
              f"{_rel(sp)}); {x['rows_not_predicted']} rows of the s* facets are not on the physical facet (no "
              f"prediction, left out). The named cable leaves its floor (measured below tau_min - threshold) at s* "
              f"{_pct(lo['floor_lost']['median'])} (median; {_pct(lo['floor_lost']['min'])} to "
              f"{_pct(lo['floor_lost']['max'])}): beyond s* the distribution is infeasible and keeps commanding "
              "tau_min, while the winch's length loop lets the platform drift and the tension fall. The cable reaches "
              f"0 N (its slack event) {_rel(lo['event_error'])} from s*_phys (median; worst "
              f"{_rel(lo['event_error'], 'worst')}; {lo['within_tol']} / {lo['rows']} within "
              f"{_pct(TOL.elastic_onset_rel)}, {lo['no_event']} with no slack up to the ramp's end, capped at "
              f"{S_REACH_MAX:g} x 1.06 s*). The motor limit is physical, so a saturation row is compared with s*: "
              f"{_rel(up['event_error'])} (median; worst {_rel(up['event_error'], 'worst')}; {up['within_tol']} / "
              f"{up['rows']} within {_pct(TOL.elastic_onset_rel)}; {up['no_event']} without an event): the winch is "
              "at its torque limit by command at s*, and its event fires once the infeasible controller's length loop "
              "asks for more, unless the drift unloads that cable. So the physics goes slack near the physical boundary "
              "s*_phys, not at the controller's s*; how near depends on the tensions the winch loops settle on once "
              "the distribution has given up (not the extreme ones the boundary assumes) and on the geometry the "
              "drift changes: this robot's slack is *not* within 2 % of either boundary on every case."]
    L += ["", "### Elastic vs ideal: where the platform sits", "",
          "The winch controller compensates the cable's stretch tau L / EA (`control.winch`), so the platform does "
          "not sag statically; what is left is the tension tracking under the moving load. Pose errors are "
          "max(|dp|, 0.15 m |dphi|) while held in [0.97, 0.995] s*; 'uncompensated' is the sag the stretch would "
          "give with the compensation off (pinv(W^T) tau L / EA; measured runs with it off sit within a factor 1.5 "
          "of this estimate); s shift is the analytic boundary moved by the sag (s* at the sagged pose / s* - 1).", "",
          "| robot | held error elastic: median, max | ideal twin: median, max | at 0.995 s*: median | max stretch "
          "tau L / EA: median, max | uncompensated sag: median, max | s shift, measured: worst | s shift, "
          "uncompensated: worst |", "|---|---|---|---|---|---|---|---|"]
    worst_meas = worst_unc = max_unc = 0.0
    for rob, x in sorted(es["robots"].items()):
        g = x["sag"]
        worst_meas = max(worst_meas, g["s_shift_measured_rel"]["worst"] or 0.0)
        worst_unc = max(worst_unc, g["s_shift_uncompensated_rel"]["worst"] or 0.0)
        max_unc = max(max_unc, g["uncompensated_m"]["max"] or 0.0)
        L.append(f"| {rob} | {_um(g['baseline_m']['median'])}, {_um(g['baseline_m']['max'])} | "
                 f"{_um(g['baseline_ideal_m']['median'])}, {_um(g['baseline_ideal_m']['max'])} | "
                 f"{_um(g['held_m']['median'])} | {_mm(g['stretch_max_m']['median'])}, {_mm(g['stretch_max_m']['max'])} | "
                 f"{_mm(g['uncompensated_m']['median'])}, {_mm(g['uncompensated_m']['max'])} | "
                 f"{_pct(g['s_shift_measured_rel']['worst'])} | {_pct(g['s_shift_uncompensated_rel']['worst'])} |")
    L += ["", f"Should the analysis include the sag? Not with the stretch compensated (the default winch "
          f"controller): the measured sag moves s* by at most {_pct(worst_meas)}. Without the compensation the "
          f"estimated sag (up to {_mm(max_unc)}) would move it by up to {_pct(worst_unc)}, "
          + ("a tenth of the onset tolerance or less: still negligible" if worst_unc <= 0.1 * TOL.elastic_onset_rel
             else f"below the {_pct(TOL.elastic_onset_rel)} onset tolerance but not negligible: an analysis of a "
                  "winch without stretch compensation should evaluate the AWS at the sagged pose")
          + ". The elastic model's real difference is elsewhere: beyond s* the winch length loops keep holding the "
          "platform (departure (c) later than the ideal twin's; where a cable floor is not physical the cable keeps "
          "tension towards s*_phys), and the drift can pull a released cable taut again or unload a saturated one, "
          "so the named cable need not be the one that goes.", "", "### Elastic mismatches", ""]
    if es["mismatches"]:
        L += ["| case | row | reference | event s/s* | error | cause |", "|---|---|---|---|---|---|"]
        for m in es["mismatches"]:
            ev = "-" if m["event_rel"] is None else f"{m['event_rel']:.4f}"
            L.append(f"| {m['name']} | {m['row']} | {m['reference']} | {ev} | {_pct(m['event_error_rel'])} | {m['cause']} |")
    else:
        L.append(f"None: every named cable's event is within {_pct(TOL.elastic_onset_rel)} of its boundary.")
    if es["early_slack"]:
        L += ["", "Slack events below " f"{TOL.early_slack_rel:g} s*: "
              + "; ".join(f"{x['name']} at {x['first_slack_rel']:.3f} s*" for x in es["early_slack"])]
    return L + [""]


def _sliding_lines(sl: dict | None) -> list[str]:
    """The sliding checks (issue 13) of the physics list, empty without friction-held cases."""
    if not sl or not (sl["n"] or sl["facets_reported"]):
        return []
    out = [f"- Sliding facets, bases held by friction alone (mode classic: nothing but friction keeps a base in "
           f"place; onset = the measured base displacement, `sim.sliding`): {sl['n']} cases on "
           f"{len(sl['robots'])} robots ({', '.join(sl['robots'])}), {sl['agree']} agree; the sliding base and "
           f"its direction named in {sl['named']} / {sl['n']}; onset error median {_pct_err(sl['median_error_rel'])}, "
           f"worst {_pct_err(sl['worst_error_rel'])}; the earliest slip at "
           + ("-" if sl["earliest_rel"] is None else f"{sl['earliest_rel']:.4f} s*")
           + (" (no base moved below 0.9 s*)." if sl["earliest_rel"] is None or sl["earliest_rel"] >= 0.9 else
              " (**a base moved below 0.9 s***).")]
    if sl["facets_reported"]:
        out.append(f"- In tipping mode the distribution keeps each friction-held base in its friction cone "
                   f"(sliding rows, `analytic.statics`) and reports the sliding facet itself: "
                   f"{sl['facets_reported']} cases.")
    return out


def _tip_footnote() -> str:
    """What the trajectory table's tipping-margin errors are, relative to what, and why they are large."""
    from .cases import robot_named
    from .margins import weight_moment
    from .trajectory import ROBOT
    wm = weight_moment(robot_named(ROBOT))
    scale = f"{wm.min():.0f} N m" if np.ptp(wm) < 0.5 else f"{wm.min():.0f} to {wm.max():.0f} N m"
    return ("[^tip]: Tipping-margin error: |measured - analytic| of a base's tipping margin (the measured one from "
            "MuJoCo's foot forces times the contact span, the analytic one Eq. 7 at the same state; "
            "`validation/margins.py`), the worst over bases, both contacts and the run's seated steps, divided by "
            f"the base's weight moment m_b g d / 2 ({scale} here: the margin of an unloaded, centred base), not by "
            "the margin itself. 'static' compares with Eq. 7 as the planner uses it, '+inertia' adds the d'Alembert "
            "moment m_b h a of the base's measured acceleration, p95 is the 95th percentile over the steps. "
            "A maximum near or above 100 % is not a failed prediction: it is the short transient at a driven base's "
            "start and stop (its drive accelerates it and it pitches on its soft contacts: see Findings), which "
            "static Eq. 7 does not model; the p95 column is the agreement the rest of the time.")


def _resolution_line(res: dict | None) -> str:
    """The report's statement of the onset resolution (``onset_resolution``)."""
    if not res or not res["phases"]:
        return ""
    spread = (f"the ramps' phases against the step spread over [{res['phase_min']:.3f}, {res['phase_max']:.3f}] "
              f"({res['phases']} distinct, widest gap {res['phase_gap_max']:.3f} of a step; `cases.ramp_phases`)"
              if res["phases"] > 1 else
              f"every case's ramp at one phase against the step ({res['phase_min']:.3f}): the errors share its offset")
    return ("- onset resolution: onsets interpolated within the 1 ms step from the measured quantity (the unloading "
            "foot's normal force for tipping; for slack, saturation and infeasible, how far the command lies beyond "
            f"the wrench the distribution reached, at the ramp's rate; `sim.events`); {spread}. One step of the "
            f"ramp is {_pct(res['step_rel'])} of s*; the interpolated onsets move by less than "
            f"{res['resolution_step']:g} step with the phase: resolution ~{_pct_err(res['resolution_rel'])} of s*, "
            "so the errors above are measurements, not the step.")


def _onset_finding(st: dict) -> str:
    """The findings' line on the static onsets, from the measured errors."""
    e, res = st["onset_error_rel"], st.get("onset_resolution") or {}
    if e["median"] is None:
        return "- No static case had a simulated onset."
    step = res.get("step_rel")
    steps = "" if not step else f" ({e['worst'] / step:.2f} ramp step)"
    how = "interpolation and spread phases" if res.get("phases", 0) > 1 else "interpolation (one ramp phase only)"
    return (f"- Static onsets agree with the analytic boundary to {_pct_err(e['worst'])} of s* at worst{steps}, "
            f"median {_pct_err(e['median'])}: below the ramp's 1 ms step, resolved by {how}. "
            "What is left is measured, not the step: the controller distributes at the measured state, not "
            "at the reference, its command holds the PD's correction, and a physical lift-off comes from soft "
            "contacts.")


def write_report(out_dir, summary: dict, results: list[dict]) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = _figures(out, results)
    st = summary["static"]
    e = st["onset_error_rel"]
    L = ["# Validation: predicted capacity margins against simulated events", ""]
    L += ["Two independent worlds are compared. The **analytic** side computes, from the robot description "
          "alone, the Available Wrench Set (AWS: the wrenches the cables can exert on the platform while every "
          "tension stays in its limits and, optionally, no base tips) and where a wrench ramp leaves it. The "
          "**simulated** side is a MuJoCo model of the same robot (cables as tendons, bases standing on contact "
          "feet) held by a controller; it reports events (a cable needed below its minimum: *slack*; above its "
          "maximum: *saturation*; a foot lifting off: *tipping*; a friction-held base leaving its place: "
          "*sliding*; no feasible tensions: *infeasible*).", ""]
    L += ["## Static boundary cases", "",
          "Each case brakes the bases at a random configuration and ramps the wrench the cables must exert, "
          "w(s) = w0 + s d, from the platform's weight w0 along a random direction d. The analytic boundary s* "
          "is where the ray leaves the AWS and the *facet* crossed names the constraints that bind "
          "(e.g. `c21 lower` = cable c21 at its minimum, `mb2 left tipping` = base mb2 about to pivot on its "
          "left contact). The simulated onset is the first event; its scale s is compared with s*.",
          "Mode *tipping*: the controller respects the base tipping limits (it reports the facet). Mode *classic*: "
          "it ignores them, so a light base really tips in MuJoCo; the analytic prediction is then the first s "
          "where the classic tensions break a base's balance.", ""]
    L += [f"- cases: **{st['cases']}** ({st['ran']} run, {st['skipped']} skipped: {', '.join(st['skip_reasons']) or 'none'})",
          f"- agreement (facet rows and onset within {_pct(TOL.onset_rel)}): **{st['agree']} / {st['ran']}** "
          f"({_pct(st['agreement_rate'])})",
          f"- event type (predicted rows all named by the simulator): {st['rows_agree']} / {st['ran']} "
          f"(exactly the same rows: {st['rows_exact']}); event kind: {st['kind_agree']} / {st['ran']}",
          f"- onset error |s_sim - s*| / s*: median **{_pct_err(e['median'])}**, 95th percentile "
          f"{_pct_err(e['p95'])}, worst **{_pct_err(e['worst'])}** ({e['within_tol']} / {e['n']} within tolerance).",
          _resolution_line(st.get("onset_resolution")), ""]
    L += ["| robot / mode | cases | agree | predicted facet kinds | median error | worst error |", "|---|---|---|---|---|---|"]
    for g, d in st["by_group"].items():
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(d["kinds"].items()))
        L.append(f"| {g} | {d['cases']} | {d['agree']} | {kinds} | {_pct_err(d['median_error_rel'])} | "
                 f"{_pct_err(d['worst_error_rel'])} |")
    L += ["", "### Mismatches", ""]
    if st["mismatches"]:
        L += ["| case | predicted rows | simulated rows | onset error | cause |", "|---|---|---|---|---|"]
        for m in st["mismatches"]:
            L.append(f"| {m['name']} | {', '.join(m['predicted'])} | {', '.join(m['simulated'] or [])} | "
                     f"{_pct_err(m['onset_error_rel'])} | {m['cause']} |")
    else:
        L.append("None: every run case agrees in facet and onset.")
    if st["extra_rows"]:
        L += ["", f"In {len(st['extra_rows'])} cases the simulator named the predicted rows plus others "
              "(the controller's closest-feasible tensions touched a third constraint at the onset step): "
              + "; ".join(f"{x['name']} +{', '.join(x['extra_rows'])} (runner-up facet {_pct(x['gap_rel'])} farther)"
                          for x in st["extra_rows"][:12])]
    fc = st["foot_check"]
    L += ["", "### Physics checks (MuJoCo contacts, independent of the analytic statics)", "",
          f"- Tipping facets ({fc['n']}): the foot that must unload carries at most "
          f"{_pct(fc['max_force_rel'])} of its base's weight at the onset ({fc['within_tol']} / {fc['n']} within "
          f"{_pct(TOL.foot_force_rel)}). Before the boundary the distribution keeps a tipping margin (up to "
          "5 % of the base weight's moment, `tension.TIPPING_MARGIN`), which shrinks to zero only at the AWS "
          "boundary, so the foot unloads exactly there.",
          f"- Measured tipping margins (foot normal force x contact span: N_r d = -m_Cl, N_l d = m_Cr) vs the "
          f"analytic ones at the same state, bases seated: median worst-per-case {_pct(st['tip_margin_rel']['median'])}, "
          f"worst {_pct(st['tip_margin_rel']['worst'])} of the base's weight moment m_b g d / 2 "
          f"({st['tip_margin_rel']['n']} cases).", *_sliding_lines(st.get("sliding")), ""]
    L += _elastic_section(summary.get("elastic"))
    L += ["## Trajectory cases (paper pick-and-place, default robot)", "",
          "The planner's Pareto plans should run without events; plans with a shortened second segment "
          "(outside the feasible time set) should show an event where mu first turns negative. "
          "mu is predicted at the plan's reference and recomputed by the simulator at its measured state.", "",
          "| plan | t1, t2 (s) | predicted mu<0 at (s) | nu<0 at (s) | simulated event | rows pred / sim | onset error | "
          "max abs mu ref vs measured | tipping-margin error, % of the base's weight moment m_b g d / 2 [^tip]: "
          "max static / max +inertia / p95 +inertia |",
          "|---|---|---|---|---|---|---|---|---|"]
    for t in summary["trajectory"]:
        f = lambda x: "-" if x is None else f"{x:.3f}"   # noqa: E731
        ev = "none" if t["simulated_t"] is None else f"{t['simulated_cause']} at {t['simulated_t']:.3f} s"
        oe = "-" if t["onset_error_s"] is None else f"{1e3 * t['onset_error_s']:+.1f} ms"
        L.append(f"| {t['label']} | {', '.join(f'{x:g}' for x in t['times'])} | {f(t['predicted_t_mu'])} | {f(t['predicted_t_nu'])} | {ev} | "
                 f"{', '.join(t['predicted_rows']) or '-'} / {', '.join(t['simulated_rows']) or '-'} | {oe} | "
                 f"{f(t['mu_track_max_abs'])} N | {_pct(t['tip_margin_max_rel'])} / {_pct(t['tip_margin_inertia_max_rel'])} / {_pct(t.get('tip_margin_inertia_p95_rel'))} |")
    L += ["", _tip_footnote(), "",
          "nu < 0 (a cable would need to reel faster than its speed limit) has no simulated counterpart here: "
          "these plans run with ideal cables, whose MuJoCo motors have no speed limit, so such a plan runs without "
          "an event. The elastic cables' winches do have one (speed-saturation events: `sim.events`; the twist "
          "ramps of issue 12 check them against the ATS).", ""]
    L += ["## Findings", "",
          _onset_finding(st),
          "- A distribution that is only clipped by the tipping rows (no margin) holds light bases at exactly "
          "zero tipping margin while the wrench is still feasible: one foot carries 0 N and the base creeps up "
          "by microns until the lift-off detector fires (16 of 432 cases disagreed that way before the "
          "distribution kept a margin). With the margin graded to zero at the boundary, every base stands "
          "seated until the AWS boundary. Measured-vs-analytic margins are compared while all feet are seated "
          "(the fraction excluded is in each case's JSON).",
          "- Along trajectories the analytic tipping moments (paper Eq. 7) are static: while the active base "
          "accelerates, the d'Alembert moment m_b h a of its own mass changes the foot forces by up to about "
          "m_b h a (150 kg x 0.35 m x ~2 m/s^2 = 100 N m at the smoothed speed changes). The worst errors (table: "
          "up to about the weight moment) sit at the base's start and stop: the base pitches on its soft contacts "
          "while its drive accelerates it, a dynamic transient that neither static Eq. 7 nor the rigid-body "
          "correction m_b h a (which does not reduce the maximum) describes; the 95th percentile shows the steady "
          "agreement. Static tipping predictions are therefore valid for a driven base only away from its "
          "acceleration phases (an open item: a dynamic tipping margin).", ""]
    L += ["## Figures", ""] + [f"![{f}]({f})" for f in figs]
    size = summary.get("size", {})
    L += ["", "## Reproduce", "", "```",
          "mcdpr validate            # the full campaign, report under renders/validation/",
          "mcdpr validate --quick    # a representative subset (about a minute)",
          "```", "",
          "Options: `--workers N` (processes, default all cores), `--out DIR` (report, figures and the case cache "
          "OUT/cases: a second run loads the cases it already has), `--json` (the summary as JSON on stdout, for "
          "scripts; it is also written to OUT/summary.json).", "",
          f"This report: {'`--quick`' if size.get('quick') else 'the full campaign'}. "
          f"Runtime: {_runtime(summary.get('runtime_s'))}.", "",
          f"Case cache (`mcdpr_sim/validation/campaign.py`): {_cache(summary.get('cache'))}.", "",
          "Tolerances (reasons in `mcdpr_sim/validation/tolerances.py`): "
          + ", ".join(_tolerance(k, v) for k, v in summary["tolerances"].items()) + "."]
    if summary["errors"]:
        L += ["", "## Cases that crashed", ""] + [f"- {x['name']}: {x['error']}" for x in summary["errors"]]
    return jsonio.write_atomic(out / "report.md", "\n".join(L) + "\n")


# --------------------------------------------------------------------------- console


def console_summary(summary: dict, report_path) -> str:
    """What ``mcdpr validate`` prints: a short table per static group and trajectory plan, then one
    line a person reads first (cases, how many agree, where the report is)."""
    st, tol = summary["static"], f"{100 * TOL.onset_rel:g} %"
    L = ["static group                          cases  agree  median err  worst err"]
    for g, d in st["by_group"].items():
        L.append(f"{g:<37} {d['cases']:>5}  {d['agree']:>5}  {_pct_err(d['median_error_rel']):>10}  "
                 f"{_pct_err(d['worst_error_rel']):>9}")
    traj = summary["trajectory"]
    if traj:
        L += ["", "plan           t1, t2 (s)    expected  simulated                agree"]
        for t in traj:
            ev = "none" if t["simulated_t"] is None else f"{t['simulated_cause']} at {t['simulated_t']:.3f} s"
            L.append(f"{t['label']:<14} {', '.join(f'{x:g}' for x in t['times']):<13} "
                     f"{'event' if t['expect_events'] else 'none':<9} {ev:<24} {'yes' if t['event_agree'] else 'NO'}")
    n_traj, ok_traj = len(traj), sum(bool(t["event_agree"]) for t in traj)
    line = (f"validation: {st['ran']} static case{'s' if st['ran'] != 1 else ''}, {st['agree']} agree "
            f"(facet and onset within {tol})"
            + (f", {st['skipped']} skipped" if st["skipped"] else "")
            + (f"; {n_traj} trajectory case{'s' if n_traj != 1 else ''}, {ok_traj} agree" if n_traj else "")
            + (f"; {len(summary['errors'])} crashed" if summary.get("errors") else "")
            + f"; report {report_path}")
    return "\n".join(L + ["", line])
