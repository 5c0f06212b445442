"""PNG figures in the manner of the paper's Figs. 4-8 (readable on their own).

* ``time_sets_figure``: feasible (coloured by f2) and unfeasible (grey) (t1, t2), the
  transition curve and the selected solutions (Fig. 4).
* ``pareto_figure``: all feasible (f1, f2), the Pareto front, P1-P3 (Fig. 5).
* ``efficiency_map_figure``: mu over (path point, rho_2) for one solution, white where a
  constraint fails, the optimal scheme beta in red (Figs. 6-8).
* ``base_trajectory_figure``: rho_2 and its speed against time for the selected plans.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .pareto import Front, Solution  # noqa: E402
from .timesets import TimeSets  # noqa: E402

COLOURS = {"P1": "tab:red", "P2": "tab:orange", "P3": "tab:purple"}


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def time_sets_figure(ts: TimeSets, sel: list[Solution], path: Path, title: str = "") -> Path:
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    f2 = np.where(ts.feasible, ts.f2, np.nan).T
    dt1, dt2 = ts.t1[1] - ts.t1[0], ts.t2[1] - ts.t2[0]
    ext = (ts.t1[0] - dt1 / 2, ts.t1[-1] + dt1 / 2, ts.t2[0] - dt2 / 2, ts.t2[-1] + dt2 / 2)
    ax.imshow(np.where(ts.feasible, np.nan, 1.0).T, origin="lower", extent=ext, cmap="Greys", vmin=0, vmax=3,
              aspect="auto")
    im = ax.imshow(f2, origin="lower", extent=ext, cmap="viridis", aspect="auto")
    fig.colorbar(im, ax=ax, label="f2 (Eq. 35), kg·N")
    ax.plot(ts.t1, ts.transition, "k-", lw=1.5, label="transition curve (min feasible t2)")
    for s in sel:
        ax.plot(s.t1, s.t2, "o", color=COLOURS.get(s.label, "r"), mec="k", ms=8, label=f"{s.label} ({s.t1:.1f} s, {s.t2:.1f} s)")
    ax.set_xlabel("t1, pick segment time (s)")
    ax.set_ylabel("t2, place segment time (s)")
    ax.set_title(title or "Feasible (coloured) and unfeasible (grey) time sets")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def pareto_figure(fr: Front, sel: list[Solution], path: Path, title: str = "") -> Path:
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.plot(fr.f1, fr.f2, ".", color="tab:green", ms=3, label="feasible solutions")
    ax.plot(fr.f1[fr.order], fr.f2[fr.order], "o-", color="tab:blue", ms=4, label="Pareto front")
    for s in sel:
        ax.plot(s.f1, s.f2, "o", color=COLOURS.get(s.label, "r"), mec="k", ms=9,
                label=f"{s.label}: f1 = {s.f1:.1f} s, f2 = {s.f2:.2f}")
    ax.set_xlabel("f1 = t1 + t2, total time (s)  [minimise]")
    ax.set_ylabel("f2, mass-weighted mean capacity margin (kg·N)  [maximise]")
    ax.set_title(title or "Performance space: feasible solutions and Pareto front")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def efficiency_map_figure(mu: np.ndarray, rho_grid: np.ndarray, beta: np.ndarray, path: Path,
                          title: str, split: int | None = None) -> Path:
    """mu [K, N] (-inf where a constraint fails: drawn white), scheme beta [K] m."""
    K = mu.shape[0]
    fig, ax = plt.subplots(figsize=(7.0, 4.8))
    m = np.ma.masked_invalid(np.where(np.isfinite(mu), mu, np.nan)).T
    dr = rho_grid[1] - rho_grid[0]
    im = ax.imshow(m, origin="lower", aspect="auto", cmap="jet",
                   extent=(0.5, K + 0.5, rho_grid[0] - dr / 2, rho_grid[-1] + dr / 2))
    fig.colorbar(im, ax=ax, label="capacity margin mu (N)")
    ax.plot(np.arange(1, K + 1), beta, "r-", lw=2.2, label="optimal scheme beta (rho_2)")
    if split is not None:
        ax.axvline(split + 0.5, color="k", ls="--", lw=0.8, label="pick (mass changes)")
    ax.set_xlabel("path point number k")
    ax.set_ylabel("active base position rho_2 (m)")
    ax.set_title(title + "\nwhite: mu < 0 or nu < 0 (wrench or twist infeasible)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)


def base_trajectory_figure(plans: dict[str, dict], path: Path) -> Path:
    """rho_2 (m) and its speed (m/s) against time for exported plans {label: plan dict}."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    for label, p in plans.items():
        t = np.array(p["points"]["time"])
        j = p["robot"]["active_base"]["index"]
        beta = np.array(p["points"]["beta"])
        v = np.array(p["points"]["rho_dot"])[:, j]
        c = COLOURS.get(label)
        a1.plot(t, beta, "-", color=c, label=f"{label} (t1 = {p['times']['segments'][0]:.1f} s, "
                f"t2 = {p['times']['segments'][1]:.1f} s)")
        a2.step(t, v, where="pre", color=c)
    vmax = None
    for p in plans.values():
        vmax = p.get("_rho_dot_max", vmax)
    a1.set_ylabel("rho_2 (m)")
    a1.set_title("Active base trajectory of the selected plans")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_ylabel("rho_2 speed (m/s)")
    a2.set_xlabel("time (s)")
    a2.grid(alpha=0.3)
    return _save(fig, path)
