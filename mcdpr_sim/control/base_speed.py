"""Base speed distribution: the active base's speed for a demanded platform twist.

The kinematic twin of the tension distribution. A platform twist t asks cable i for the length
rate ``ldot_i = u_i,x rho_dot_j - (W^T t)_i`` (``analytic.ats.cable_rates``; j the base the
cable rides on). Only the active base's speed lam = rho_dot_j is free; it changes the rates of
that base's cables alone. The controller picks

    lam* = argmin over |lam| <= rho_dot_max of  max over the active base's cables i of
           |u_i,x lam - (W^T t)_i| / speed_max_i

i.e. the base speed that keeps its cables' speeds furthest from their limits (in fractions of
each limit). The other cables do not depend on lam, so lam* also minimises the largest fraction
over every cable: whenever some base speed within the bound keeps every cable within its limit,
lam* does. Why this choice: it is continuous in t and in the configuration (a convex
piecewise-linear minimax of one variable), proportional to t while the bound is not reached,
and never asks the base for more than its bound.

Exact: the maximum of V-shaped functions of one variable is convex and piecewise linear, so its
minimum over [-rho_dot_max, rho_dot_max] lies at a kink (where one term is zero or two terms are
equal) or at an end; every candidate is evaluated and the smallest value taken (ties: the
smallest |lam|). Microseconds for four cables; computed from the geometry alone (no ATS).
"""

from __future__ import annotations

import numpy as np

from mcdpr_sim.analytic.geometry import cable_geometry
from mcdpr_sim.robot import Robot

#: |u_i,x| below this (a vertical cable) makes a cable's rate independent of its base's speed.
_VERTICAL = 1e-12


def base_speeds(robot: Robot, rho, pose, twist) -> np.ndarray:
    """Base speeds (p,) m/s for one configuration (rho (p,) m, pose (3,)) and twist (3,) (module doc):
    lam* for each active base, 0 for the others (and for every base when none is active).

    Several active bases: a cable's rate depends on its own base's speed alone, so the minimax
    separates and each active base's lam* is found as for one, from its own cables."""
    rho_dot = np.zeros(robot.n_bases)
    act = [j for j in robot.active_bases if robot.bases[j].rho_dot_max > 0.0]
    if not act:
        return rho_dot
    twist = np.asarray(twist, float)
    geo = cable_geometry(robot, rho, pose)
    a = robot.arrays
    u, r = geo.u, geo.r
    rxu = r[:, 0] * u[:, 1] - r[:, 1] * u[:, 0]
    wt = u[:, 0] * twist[0] + u[:, 1] * twist[1] + rxu * twist[2]          # (W^T t)_i
    for j in act:
        rho_dot[j] = _speed(u, wt, a, j, float(robot.bases[j].rho_dot_max))
    return rho_dot


def _speed(u: np.ndarray, wt: np.ndarray, a, j: int, vmax: float) -> float:
    """lam* of base j (module doc) from the cable directions u (q, 2) and rates (W^T t) (q,)."""
    on = (a.cable_base == j) & (np.abs(u[:, 0]) > _VERTICAL)
    if not on.any():
        return 0.0
    e, c = u[on, 0] / a.speed_max[on], wt[on] / a.speed_max[on]           # fractions: |e lam - c|
    cand = [0.0, vmax, -vmax, *(c / e).tolist()]
    n = len(e)
    for i in range(n):
        for k in range(i + 1, n):
            for sgn in (1.0, -1.0):                                     # e_i lam - c_i = +-(e_k lam - c_k)
                den = e[i] - sgn * e[k]
                if abs(den) > _VERTICAL:
                    cand.append(float((c[i] - sgn * c[k]) / den))
    lam = np.clip(np.array(cand), -vmax, vmax)
    f = np.abs(e[None, :] * lam[:, None] - c[None, :]).max(1)
    best = np.flatnonzero(f <= f.min() * (1.0 + 1e-12) + 1e-15)
    return float(lam[best[np.argmin(np.abs(lam[best]))]])
