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
