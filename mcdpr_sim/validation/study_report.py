"""Report and figures of a model-mismatch study (``study``): report.md and three PNGs (matplotlib, Agg).

* ``calibration.png``: per event type (and "any"), the event probability against the type's own
  predicted margin (``study.TYPE_MARGIN``) over all robots: the rate per bin with its
  Clopper-Pearson band, the risk line and the margin for that risk; ``calibration_mu.png``: the
  same against the capacity margin mu(w_f) (N).
* ``calibration_by_robot.png``: "any event" per robot, against mu (N) and against the ray margin 1 - f.
* ``onsets.png``: where the events began along the ramp (s at the onset / s*; 1 = the nominal boundary).

Every figure is written to a temporary file and renamed (``jsonio.write_atomic``'s rule).
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np

from mcdpr_sim import jsonio

COLOURS = {"any": "k", "tipping": "tab:red", "slack": "tab:blue", "saturation": "tab:orange",
           "infeasible": "tab:purple"}


def _save(fig, path: Path) -> str:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return str(path)


def _band(ax, cal: dict, colour: str, label: str) -> None:
    c, r, lo, hi, _n = (np.asarray(cal[k], float) for k in ("centre", "rate", "lo", "hi", "n"))
    if not c.size:
        return
    ax.fill_between(c, lo, hi, color=colour, alpha=0.18, step=None, linewidth=0)
    ax.errorbar(c, r, yerr=[r - lo, hi - r], fmt="o-", color=colour, ms=4, lw=1.2, capsize=2, label=label)


def _fmt(x, spec=".3g") -> str:
    return "-" if x is None else format(x, spec)


def write_study_report(out: Path, study, summary: dict, table: dict) -> list[str]:
    """Write report.md and the figures under ``out``; returns the figure paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    types = list(summary["types"])
    risk = summary["risk"]
    n = max(len(types), 1)
    # 1. and 2.: calibration per type over all robots, against the type's own margin and against mu.
    for name, key, own in (("calibration.png", None, True), ("calibration_mu.png", "vs_mu", False)):
        fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.9), squeeze=False)
        for ax, t in zip(axes[0], types):
            d = summary["types"][t]["all"]
            c = d if key is None else d[key]
            m = summary["margins"][t] if own else {"label": "capacity margin mu(w_f)", "unit": "N"}
            _band(ax, c["calibration"], COLOURS.get(t, "k"), f"{t} ({d['k']}/{d['n']})")
            ax.axhline(risk, color="0.4", ls="--", lw=0.8, label=f"risk {risk:g}")
            mr = c["margin_for_risk"]["margin"]
            if mr is not None:
                ax.axvline(mr, color=COLOURS.get(t, "k"), ls=":", lw=1.2, label=f"margin for risk: {mr:.3g}")
            ax.set_title(f"{t}: {'monotone' if c['monotone_within_band'] else 'NOT monotone'} within the "
                         f"{summary['confidence']:.0%} band", fontsize=9)
            ax.set_xlabel(textwrap.fill(f"{m['label']} ({m['unit']})", 48), fontsize=8)
            ax.set_ylabel("probability (first event of this type)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        if not types:
            axes[0][0].text(0.5, 0.5, "no simulated case", ha="center")
        fig.suptitle(f"study {summary['study']}: {summary['simulated']} simulated cases (nominal analysis, perturbed "
                     "plants), Clopper-Pearson bands", fontsize=10)
        fig.tight_layout()
        figs.append(_save(fig, out / name))
        plt.close(fig)

    # 3. any event per robot, against mu and against the ray margin.
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    per = summary["types"].get("any", {})
    cmap = plt.get_cmap("tab10")
    for i, (rb, d) in enumerate(sorted((k, v) for k, v in per.items() if k != "all")):
        _band(axes[0], d["vs_mu"]["calibration"], cmap(i), f"{rb} ({d['k']}/{d['n']})")
        _band(axes[1], d["vs_ray"]["calibration"], cmap(i), rb)
    for ax, xl in zip(axes, ("predicted margin mu(w_f) (N)", "ray margin 1 - f (share of s* left)")):
        ax.axhline(risk, color="0.4", ls="--", lw=0.8)
        ax.set_xlabel(xl)
        ax.set_ylabel("probability of any event")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    figs.append(_save(fig, out / "calibration_by_robot.png"))
    plt.close(fig)

    # 3. onsets.
    fig, ax = plt.subplots(figsize=(6, 3.6))
    on, ty = table["onset"], table["type"]
    bins = np.linspace(min(study.fractions[0] - 0.1, np.nanmin(on) if np.isfinite(on).any() else 0.7), 1.0, 31)
    for t in ("tipping", "slack", "saturation", "infeasible"):
        x = on[(ty == t) & np.isfinite(on)]
        if x.size:
            ax.hist(x, bins=bins, histtype="step", lw=1.5, color=COLOURS[t], label=f"{t} ({x.size})")
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xlabel("onset: ramp scale s / s* (nominal boundary at 1)")
    ax.set_ylabel("cases")
    if not np.isfinite(on).any():
        ax.text(0.5, 0.5, "no event", transform=ax.transAxes, ha="center")
    else:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs.append(_save(fig, out / "onsets.png"))
    plt.close(fig)

    jsonio.write_atomic(out / "report.md", _markdown(study, summary, figs, out))
    return figs


def _markdown(study, s: dict, figs: list[str], out: Path) -> str:
    rt, cost = s["runtime_s"], s["cost"]
    L = [f"# Model-mismatch study `{s['study']}`", "",
         (f"Study file `{s['study_file']}`, seed {s['seed']}{' (quick: at most a few draws per robot)' if s['quick'] else ''}. "
         "Analysis and controller: the nominal robot; MuJoCo plant: a perturbed robot per case "
         "(`mcdpr_sim.validation.study` module doc: case design, margin and event definitions)."), "",
         "## What was run", "",
         "| robot | cable model | draws |", "|---|---|---|"]
    L += [f"| {r['name']} | {r['cables']} | {r['draws']} |" for r in s["robots"]]
    L += ["", f"Evaluation fractions f of s*: U({s['fractions'][0]:g}, {s['fractions'][1]:g}). Perturbations:", ""]
    L += [f"- `{k}`: {v}" for k, v in s["perturb"].items()] or ["- none (the nominal robot itself)"]
    cpc = cost["cases_per_s"]
    L += ["", (f"**Cost**: {s['cases']} cases ({s['simulated']} simulated, {s['skipped']} skipped, {s['invalid']} "
          f"unstable, {s['errors']} crashed) on {s['workers']} workers in {rt['total']:.1f} s wall "
          f"({rt['run_cases']:.1f} s running cases; cache: {s['cache']['loaded']} loaded, {s['cache']['recomputed']} "
          f"computed); {_fmt(cpc, '.3g')} cases/s; {cost['cpu_s_per_case']:.3f} s CPU and "
          f"{cost['simulated_s_per_case']:.2f} s simulated per case."), "",
         *([f"Crashed cases (first {len(s['error_messages'])}; retried on the next run): "
            + "; ".join(s["error_messages"]), ""] if s.get("error_messages") else []),
         "Events (first event per case): " + ", ".join(f"{k} {v}" for k, v in s["events"].items()) + ".", "",
         "## Margin needed for the risk", "",
         (f"Smallest predicted margin above which the one-sided {s['confidence']:.0%} upper Clopper-Pearson bound of "
         f"the event rate is <= {s['risk']:g} (\"-\": no threshold shows it with these cases). Each event type against "
         "its own predicted margin (the nominal controller's distribution at w_f: tipping reserve, cable slack and "
         "saturation room), and against the capacity margin mu (N)."), "",
         ("| event type (robots) | cases | events | own margin | own margin for risk | cases above | events above "
         "| mu for risk (N) | monotone (own / mu) |"), "|---|---|---|---|---|---|---|---|---|"]
    for t, per in s["types"].items():
        unit = s["margins"][t]
        for rb, d in per.items():
            m, mu = d["margin_for_risk"], d["vs_mu"]["margin_for_risk"]
            L.append(f"| {t} ({rb}) | {d['n']} | {d['k']} | {unit['label']} ({unit['unit']}) | {_fmt(m['margin'])} | "
                     f"{m['n']} | {m['k']} | {_fmt(mu['margin'])} | {'yes' if d['monotone_within_band'] else 'NO'} / "
                     f"{'yes' if d['vs_mu']['monotone_within_band'] else 'NO'} |")
    L += ["", "## Calibration (all robots)", ""]
    for t, per in s["types"].items():
        for key, lab in ((None, f"{s['margins'][t]['label']} ({s['margins'][t]['unit']})"),
                         ("vs_mu", "capacity margin mu (N)")):
            d = per["all"] if key is None else per["all"][key]
            c = d["calibration"]
            L += [(f"### {t} against {lab}: {'monotone' if d['monotone_within_band'] else 'NOT monotone'} within the "
                  f"{c['confidence']:.0%} band"), "",
                  "| margin bin | cases | events | rate | band |", "|---|---|---|---|---|"]
            for i in range(len(c["n"])):
                lo, hi = c["edges"][i], c["edges"][i + 1]
                where = f"= {lo:.3g} (point mass)" if hi - lo <= 1e-9 * max(abs(lo), 1.0) else f"[{lo:.3g}, {hi:.3g})"
                L.append(f"| {where} | {c['n'][i]} | {c['k'][i]} | "
                         f"{c['rate'][i]:.3f} | [{c['lo'][i]:.3f}, {c['hi'][i]:.3f}] |")
            L.append("")
    L += ["## Figures", ""] + [f"- `{Path(f).name}`" for f in figs] + [""]
    return "\n".join(L)
