"""Where a ray of platform twists leaves the ATS, and through which speed limits.

The twin of ``boundary`` (the AWS) for the twist set (``ats``, paper §4, Eq. 24-33). For the
twist t(s) = s d (from rest; d a direction in twist space, m/s, m/s, rad/s per unit of s) the
exit scale is s* = min over ATS facets with n.d > 0 of h / (n.d). An ATS facet of the fast
method is the projection of the face of the lifted set {(t, lam)} (lam the active base's
speed) where one row is tight (a row free of lam: a cable of a passive base) or two are (a
Fourier-Motzkin pair), and the rows say what the simulator should show at the boundary:

=================  =====================================  ==================================
row (ats order)    condition, tight                        name, sense, kind
=================  =====================================  ==================================
0 .. q-1           ldot_i = +speed_max_i                   "<cable> speed", "pay out",
                                                           "speed saturation"
q .. 2q-1          ldot_i = -speed_max_i                   "<cable> speed", "reel in",
                                                           "speed saturation"
2q+2k, 2q+2k+1     rho_dot_j = +/- rho_dot_max_j           "<base> speed", "+x" / "-x",
                   (j the k-th active base)                "base speed bound"
=================  =====================================  ==================================

(one active base: k = 0 only; several: the rows of each, ``ats.elimination_pairs`` and
``ats.slot_rows`` map a fast-method slot to its rows).

with ldot_i = u_i,x rho_dot_j - (W^T t)_i the cable's length rate (``ats.cable_rates``; u from
the attachment to the exit, positive ldot pays out). A cable row predicts the winch of that
cable at its speed limit (speed saturation); a base row says that the active base is at its
speed bound there, so the cable it pairs with cannot be helped any further.

``base``: ``"free"`` is the ATS of ``ats`` (the active bases move within their speed bounds,
passive bases still); ``"held"`` holds every base (rho_dot = 0): only the cable rows, the ATS of
a robot whose bases are all braked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic import inputs
from mcdpr_sim.analytic.ats import _lifted, ats, slot_rows
from mcdpr_sim.analytic.aws import Status
from mcdpr_sim.analytic.geometry import cable_geometry, wrench_matrix_from
from mcdpr_sim.robot import Robot

#: Base models of ``twist_ray_exits``: the active base free within its speed bound, or held.
BASES = ("free", "held")

#: |n.d| below this (relative to |d|) is parallel to the facet: the ray never crosses it.
_PARALLEL = 1e-12


@dataclass(frozen=True)
class TwistRayExit:
    """s_star (scale of d, e.g. m/s for a unit translation; inf if the ray never leaves, 0 when
    the ATS is not OK), the twist there (3,) (m/s, m/s, rad/s), the base speeds (p,) m/s at the
    exit (an active base's is unique where its row or a pair with it is tight; else the middle of
    its feasible interval ``rho_dot_range`` (m/s), the first active base's; ``rho_dot_ranges``
    holds one interval per active base, in ``robot.active_bases`` order; held bases 0), the tight
    row names (e.g.
    ("c12 speed", "mb2 speed")), their senses ("pay out" / "reel in" for a cable, "+x" / "-x"
    for a base), kinds ("speed saturation" / "base speed bound") and the ATS status."""

    s_star: float
    twist: np.ndarray
    rho_dot: np.ndarray
    rho_dot_range: tuple[float, float]
    constraints: tuple[str, ...]
    senses: tuple[str, ...]
    kinds: tuple[str, ...]
    status: int
    rho_dot_ranges: tuple[tuple[float, float], ...] = ()

    @property
    def cables(self) -> tuple[str, ...]:
        """Names of the cables whose speed limit is tight at the exit (the predicted speed events)."""
        return tuple(n.rsplit(" ", 1)[0] for n, k in zip(self.constraints, self.kinds) if k == "speed saturation")


def _row(robot: Robot, row: int) -> tuple[str, str, str]:
    """Name, sense and kind of a row of ``ats._lifted`` (module doc)."""
    q = robot.n_cables
    if row < 2 * q:
        return f"{robot.cables[row % q].name} speed", "pay out" if row < q else "reel in", "speed saturation"
    act = robot.active_bases
    k = (row - 2 * q) // 2
    base = robot.bases[act[k]].name if k < len(act) else "base"
    return f"{base} speed", "+x" if (row - 2 * q) % 2 == 0 else "-x", "base speed bound"


def _args(robot, rho, pose, direction, base):
    rho, pose = inputs.configuration(robot, rho, pose)
    d = inputs.points(direction, "direction", inputs.TWIST_UNITS)
    if d.shape != (3,) or np.ndim(rho) != 1 or np.ndim(pose) != 1:
        raise inputs.AnalyticInputError(f"twist_ray_exits takes one configuration and one direction: direction (3,), "
                                        f"rho (p,), pose (3,); got {d.shape}, {np.shape(rho)}, {np.shape(pose)}")
    if base not in BASES:
        raise inputs.AnalyticInputError(f"base: {base!r} is not a base model; use one of {', '.join(BASES)}")
    return rho, pose, d


def _crossings(N: np.ndarray, h: np.ndarray, d: np.ndarray) -> np.ndarray:
    """s where s d meets each half-space n.t <= h (inf where n.d <= 0 or the slot is unused)."""
    nd = N @ d
    hit = np.isfinite(h) & (nd > _PARALLEL * max(float(np.abs(d).max()), np.finfo(float).tiny))
    s = np.full(h.shape, np.inf)
    with np.errstate(over="ignore"):              # a subnormal direction: s* overflows to inf, rightly
        np.divide(h, nd, out=s, where=hit)
    return s


def twist_ray_exits(robot: Robot, rho: np.ndarray, pose: np.ndarray, direction: np.ndarray,
                    *, base: str = "free") -> list[TwistRayExit]:
    """Every ATS facet the twist ray s d crosses at s > 0, by increasing s (one configuration).

    rho (p,) m, pose (3,), direction (3,) (m/s, m/s, rad/s per unit of s); ``base`` "free" or
    "held" (module doc). The first is where the ray leaves the ATS; the runner-up says how close
    it passes to an edge where two facets meet (two different speed limits reached together).
    Empty when the ATS is not OK or the ray never leaves (d = 0).
    """
    rho, pose, d = _args(robot, rho, pose, direction, base)
    p = robot.n_bases
    if base == "held":
        geo = cable_geometry(robot, rho, pose)
        if geo.degenerate.any():
            return []
        At = wrench_matrix_from(geo).T                                    # (q, 3): ldot = -At t
        N = np.concatenate([-At, At])
        h = np.concatenate([robot.arrays.speed_max, robot.arrays.speed_max])
        s = _crossings(N, h, d)
        out = []
        for r in np.argsort(s, kind="stable"):
            if not np.isfinite(s[r]):
                break
            name, sense, kind = _row(robot, int(r))
            out.append(TwistRayExit(float(s[r]), s[r] * d, np.zeros(p), (0.0, 0.0), (name,), (sense,), (kind,),
                                    int(Status.OK)))
        return out
    A = ats(robot, rho, pose, exact=True)
    if A.status != Status.OK:
        return []
    s = _crossings(A.halfspaces.normals, A.halfspaces.offsets, d)
    M, dv, _ = _lifted(robot, rho, pose)                                  # rows M [t, lam] <= dv
    act = robot.active_bases
    out = []
    for slot in np.argsort(s, kind="stable"):
        if not np.isfinite(s[slot]):
            break
        rows = slot_rows(robot, int(slot))
        t = s[slot] * d
        rho_dot = np.zeros(p)
        rng = (0.0, 0.0)
        ranges = []
        for k, j in enumerate(act):
            # Base j's feasible speeds at t: M[:, :3] t + M[:, 3 + k] lam_k <= dv over the rows
            # holding lam_k (each row holds one base's speed at most: ats module doc).
            b, r = M[:, 3 + k], dv - M[:, :3] @ t
            up, down = b > 1e-12, b < -1e-12
            hi = float(np.min(r[up] / b[up])) if up.any() else np.inf
            lo = float(np.max(r[down] / b[down])) if down.any() else -np.inf
            lo, hi = min(lo, hi), max(lo, hi)                             # touching: equal up to round-off
            ranges.append((lo, hi))
            rho_dot[j] = 0.5 * (lo + hi)
        if ranges:
            rng = ranges[0]
        named = [_row(robot, r) for r in rows]
        out.append(TwistRayExit(float(s[slot]), t, rho_dot, rng, tuple(x[0] for x in named),
                                tuple(x[1] for x in named), tuple(x[2] for x in named), int(A.status),
                                tuple(ranges)))
    return out


def twist_ray_exit(robot: Robot, rho: np.ndarray, pose: np.ndarray, direction: np.ndarray,
                   *, base: str = "free") -> TwistRayExit:
    """Exit of the twist ray s d (s >= 0) from the ATS at one configuration (``twist_ray_exits``).

    s_star = 0 with the ATS status when the ATS is not OK (a degenerate cable); inf when the ray
    never leaves (d = 0).
    """
    exits = twist_ray_exits(robot, rho, pose, direction, base=base)
    if exits:
        return exits[0]
    rho, pose, _ = _args(robot, rho, pose, direction, base)
    if base == "held":
        status = int(Status.DEGENERATE_CABLE if cable_geometry(robot, rho, pose).degenerate.any() else Status.OK)
    else:
        status = int(ats(robot, rho, pose).status)
    return TwistRayExit(0.0 if status != Status.OK else np.inf, np.zeros(3), np.zeros(robot.n_bases), (0.0, 0.0),
                        (), (), (), status)
