"""Checks of the arguments of the public analytic functions: shapes and finiteness.

A NaN or inf in a configuration or a wrench used to come out as mu = +inf with status OK or
as NaN tensions labelled feasible; a wrench of the wrong length was read past its end by a
compiled kernel. Every public entry point (geometry, AWS, ATS, tension distribution, ray
exits) checks its arguments here first and raises ``AnalyticInputError`` naming the
argument, the expected shape and the units.
"""

from __future__ import annotations

import numpy as np

from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.errors import InputError

POSE_UNITS = "platform x (m), y (m), phi (rad)"
WRENCH_UNITS = "f_x (N), f_y (N), moment (N m)"
TWIST_UNITS = "v_x (m/s), v_y (m/s), omega (rad/s)"


class AnalyticInputError(InputError):
    """An argument of an analytic function has the wrong shape or is not finite."""


def _array(x, name: str, expected: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise AnalyticInputError(f"{name}: expected numbers of shape {expected}, got {x!r:.80}") from None
    return a


def _finite(a: np.ndarray, name: str, units: str) -> np.ndarray:
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise AnalyticInputError(f"{name}: must be finite ({units}), got {a[tuple(bad)]} at index "
                                 f"{tuple(int(i) for i in bad)}")
    return a


def configuration(robot: Robot, rho, pose) -> tuple[np.ndarray, np.ndarray]:
    """rho (..., p) in m and pose (..., 3) as float arrays; raises AnalyticInputError."""
    p = robot.n_bases
    rho = _array(rho, "rho", f"(..., {p})")
    pose = _array(pose, "pose", "(..., 3)")
    if rho.shape[-1:] != (p,):
        raise AnalyticInputError(f"rho: expected shape (..., {p}), base positions in m (one per base of "
                                 f"{robot.name!r}), got shape {rho.shape}")
    if pose.shape[-1:] != (3,):
        raise AnalyticInputError(f"pose: expected shape (..., 3), {POSE_UNITS}, got shape {pose.shape}")
    return _finite(rho, "rho", "m"), _finite(pose, "pose", POSE_UNITS)


def points(x, name: str, units: str) -> np.ndarray:
    """One vector (..., 3) or vertex sets (..., V, 3) of wrenches or twists, finite."""
    a = _array(x, name, "(..., 3) or (..., V, 3)")
    if a.shape[-1:] != (3,):
        raise AnalyticInputError(f"{name}: expected shape (..., 3) or (..., V, 3), {units}, got shape {a.shape}")
    return _finite(a, name, units)


#: Slack (m) on the base bounds and the ground: positions read from text or computed by a
#: planner carry rounding noise of ~1e-15 m, far below any physical tolerance.
CONFIG_TOL = 1e-9


def check_configuration(robot: Robot, rho, pose) -> None:
    """Raise AnalyticInputError unless (rho (p,), pose (3,)) is a physically possible configuration.

    The analytic functions stay permissive (sweeps cross these limits on purpose); commands that
    evaluate one configuration given by a user call this first. Rules (positions in m, paper frame):

    * each rho[j] within [rho_min, rho_max] of base j (a passive base: at its fixed rho), with
      CONFIG_TOL of slack;
    * no two bases overlap: their ground contact spans [rho_j + min x, rho_j + max x] do not
      intersect (touching is allowed);
    * the platform is not below the floor: its lowest attachment point (world frame, after the
      rotation by phi) is at y >= 0; the attachments are the platform's only known outline. (The
      margins ignore a floor: below it they would come out as an answer, e.g. mu > 0 at y = -0.5.)
    * no cable has zero length (an attachment on its exit point: the cable has no direction; the
      AWS functions return status DEGENERATE_CABLE with mu = -inf there).

    A platform outside the region between the bases is *not* refused: the margins there are
    finite and negative (no tension holds it), a meaningful answer, not a degenerate one.
    """
    from mcdpr_sim.analytic.geometry import MIN_CABLE_LENGTH, cable_geometry  # geometry imports this module

    p = robot.n_bases
    rho, pose = configuration(robot, rho, pose)
    if rho.shape != (p,) or pose.shape != (3,):
        raise AnalyticInputError(f"rho, pose: expected one configuration, shapes ({p},) and (3,), got {rho.shape} "
                                 f"and {pose.shape}")
    for j, b in enumerate(robot.bases):
        if not (b.rho_min - CONFIG_TOL <= rho[j] <= b.rho_max + CONFIG_TOL):
            bounds = (f"held at rho = {b.rho:g} m (passive)" if not b.is_active
                      else f"bounded to [rho_min, rho_max] = [{b.rho_min:g}, {b.rho_max:g}] m")
            raise AnalyticInputError(f"rho[{j}] = {rho[j]:g} m: base {b.name!r} is {bounds}; give a position "
                                     "within its bounds")
    a = robot.arrays
    lo, hi = rho + a.contact_x[:, 0], rho + a.contact_x[:, 1]
    order = np.argsort(rho, kind="stable")
    for j0, j1 in zip(order, order[1:]):
        if lo[j1] < hi[j0] - CONFIG_TOL:
            raise AnalyticInputError(
                f"rho = {rho.tolist()}: bases {robot.bases[j0].name!r} and {robot.bases[j1].name!r} overlap (contact "
                f"spans [{lo[j0]:g}, {hi[j0]:g}] and [{lo[j1]:g}, {hi[j1]:g}] m); move them apart")
    c, s = np.cos(pose[2]), np.sin(pose[2])
    local = np.array(list(robot.platform.attachments.values()), float)
    y_low = pose[1] + (s * local[:, 0] + c * local[:, 1]).min()
    if y_low < -CONFIG_TOL:
        raise AnalyticInputError(f"pose = {pose.tolist()}: the platform's lowest attachment is at y = {y_low:.4g} m, "
                                 f"below the floor (y = 0); raise the platform to y >= {pose[1] - y_low:.4g} m")
    geo = cable_geometry(robot, rho, pose)
    short = np.flatnonzero(geo.length < MIN_CABLE_LENGTH)
    if short.size:
        cab = robot.cables[int(short[0])]
        raise AnalyticInputError(f"pose = {pose.tolist()}: cable {cab.name!r} has zero length (attachment "
                                 f"{cab.attachment!r} on exit {cab.exit!r} of base {cab.base!r}): it has no direction; "
                                 "move the platform off the exit point")
