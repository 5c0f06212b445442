"""Where a ray of wrenches leaves the AWS, and through which constraints.

For w(s) = w0 + s d (w0 inside the AWS, d a direction in wrench space), the exit
scale is s* = min over facets with n.d > 0 of (h - n.w0) / (n.d), and the facet
hit names the tension-set constraints that are tight there: an AWS facet of the
fast method is the projection of the face where two constraint rows are tight
(a Fourier-Motzkin pair) or one row parallel to the kernel. Those rows say what
the simulator should show at the boundary: a cable at its upper limit
(saturation), a cable at its lower limit (slack), a base contact unloading
(tipping), or a friction-held base's ground reaction leaving its friction cone
(sliding, row "<base> slide +x" when the base would slide toward +x).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdpr_sim.analytic import inputs
from mcdpr_sim.analytic.aws import Status, _fm_pairs, aws, kernel_vector, tension_set
from mcdpr_sim.analytic.statics import base_row_names
from mcdpr_sim.robot import Robot


@dataclass(frozen=True)
class RayExit:
    """s_star (dimensionless scale of d; inf if the ray never leaves), the wrench there
    (N, N, N m), the tight constraint names (e.g. ("c11 upper", "mb2 right tipping")),
    the event kinds they predict ("saturation", "slack", "tipping", "sliding") and the AWS status."""

    s_star: float
    wrench: np.ndarray
    constraints: tuple[str, ...]
    kinds: tuple[str, ...]
    status: int


def _row_name(robot: Robot, row: int, k: np.ndarray, n_tip: int) -> tuple[str, str]:
    """Name and kind of a row of the lifted order [box b>=0 (q), tipping (n_tip), box b<=0 (q)]."""
    q = robot.n_cables
    if q <= row < q + n_tip:
        name = base_row_names(robot)[row - q]
        return name, "sliding" if " slide " in name else "tipping"
    c = row if row < q else row - q - n_tip
    upper = (k[c] >= 0) == (row < q)
    return f"{robot.cables[c].name} {'upper' if upper else 'lower'}", "saturation" if upper else "slack"


def ray_exits(robot: Robot, rho: np.ndarray, pose: np.ndarray, w0: np.ndarray, direction: np.ndarray,
              *, tipping: bool = True, base_accel=None) -> list[RayExit]:
    """Every AWS facet the ray w0 + s d crosses at s > 0, by increasing s (one configuration).

    The first is where the ray leaves the AWS; the runner-up tells how close the ray
    passes to an edge where two facets meet. Empty when the AWS is not OK or the ray
    never leaves. base_accel (p,) m/s^2 (None: quasi-static).
    """
    rho, pose = inputs.configuration(robot, rho, pose)
    w0 = inputs.points(w0, "w0", inputs.WRENCH_UNITS)
    d = inputs.points(direction, "direction", inputs.WRENCH_UNITS)
    if w0.shape != (3,) or d.shape != (3,) or np.ndim(rho) != 1 or np.ndim(pose) != 1:
        raise inputs.AnalyticInputError(f"ray_exits takes one configuration and one ray: w0 (3,), direction (3,), "
                                        f"rho (p,), pose (3,); got {w0.shape}, {d.shape}, {np.shape(rho)}, "
                                        f"{np.shape(pose)}")
    if robot.n_cables != 4:
        return _ray_exits_any(robot, rho, pose, w0, d, tipping, base_accel)
    A = aws(robot, rho, pose, tipping=tipping, exact=True, base_accel=base_accel)
    if A.status != Status.OK:
        return []
    N, h = A.halfspaces.normals, A.halfspaces.offsets
    nd = N @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(np.isfinite(h) & (nd > 1e-12), (h - N @ w0) / nd, np.inf)
    ts = tension_set(robot, rho, pose, tipping, base_accel)
    k, _ = kernel_vector(ts.W)
    n_tip = ts.G.shape[-2]
    m = 2 * robot.n_cables + n_tip
    pairs = _fm_pairs(robot.n_cables, n_tip)
    out = []
    for l in np.argsort(s, kind="stable"):
        if not np.isfinite(s[l]):
            break
        rows = (int(l),) if l < m else tuple(int(r) for r in pairs[l - m])
        named = [_row_name(robot, r, k, n_tip) for r in rows]
        out.append(RayExit(float(s[l]), w0 + s[l] * d, tuple(n for n, _ in named), tuple(kd for _, kd in named),
                           int(A.status)))
    return out


def _kind(name: str) -> str:
    if name.endswith(" upper"):
        return "saturation"
    if name.endswith(" lower"):
        return "slack"
    return "sliding" if " slide " in name else "tipping"


def _ray_exits_any(robot: Robot, rho, pose, w0, d, tipping: bool, base_accel) -> list[RayExit]:
    """``ray_exits`` for q != 4: the facets of ``aws_any.facets_any`` (each with the rows tight on
    its whole face), duplicates merged."""
    from mcdpr_sim.analytic.aws_any import facets_any

    N, h, rows, status = facets_any(robot, rho, pose, tipping=tipping, base_accel=base_accel)
    if status != Status.OK:
        return []
    nd = N @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(nd > 1e-12, (h - N @ w0) / nd, np.inf)
    out, seen = [], set()
    for f in np.argsort(s, kind="stable"):
        if not np.isfinite(s[f]):
            break
        key = (round(float(s[f]), 12), rows[f])
        if key in seen:
            continue
        seen.add(key)
        out.append(RayExit(float(s[f]), w0 + s[f] * d, rows[f], tuple(_kind(n) for n in rows[f]), int(status)))
    return out


def ray_exit(robot: Robot, rho: np.ndarray, pose: np.ndarray, w0: np.ndarray, direction: np.ndarray,
             *, tipping: bool = True, base_accel=None) -> RayExit:
    """Exit of the ray w0 + s d (s >= 0) from the AWS at one configuration (rho (p,), pose (3,)).

    s_star = 0 with the AWS status when the AWS is degenerate; inf when the ray never leaves.
    """
    exits = ray_exits(robot, rho, pose, w0, direction, tipping=tipping, base_accel=base_accel)
    if exits:
        return exits[0]
    status = int(aws(robot, rho, pose, tipping=tipping, base_accel=base_accel).status)
    w0 = np.asarray(w0, float).copy()
    return RayExit(0.0 if status != Status.OK else np.inf, w0, (), (), status)
