"""MjSpec construction of the robot's MuJoCo model and the contact/solver options
(``PhysicsOptions``); the layout is described in the package docstring (``mcdpr_sim.mjcf``).

The MuJoCo world is built from the robot description alone (never from analytic
results) so that the two worlds can be checked against each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from mcdpr_sim.analytic.geometry import cable_geometry
from mcdpr_sim.mjcf import frames
from mcdpr_sim.mjcf.names import (
    FLOOR_GEOM,
    INITIAL_KEY,
    PLATFORM_BODY,
    PLATFORM_JOINTS,
    ModelIndex,
    attachment_site_name,
    base_joint_names,
    brake_equality_name,
    drive_actuator_name,
    exit_site_name,
    foot_geom_name,
    tendon_name,
    tension_actuator_name,
)
from mcdpr_sim.robot import Robot
from mcdpr_sim.robot.errors import InputError

# --------------------------------------------------------------------------- errors


class ModelBuildError(InputError):
    """A robot or configuration cannot be turned into a valid MuJoCo model.

    The message names the field (``rho[1]``, ``cables[2]``, ``pose``) and the fix.
    """


def _fail(where: str, problem: str, fix: str) -> ModelBuildError:
    return ModelBuildError(f"{where}: {problem}; {fix}")


#: MJCF written by ``MjSpec.to_xml`` keeps 6 significant digits. Numbers the generator
#: derives (inertia, gains, camera and visual sizes, the default pose) are rounded to
#: that, so the committed files compile to exactly the in-memory model.
XML_DIGITS = 6


def _sig(x):
    """x rounded to XML_DIGITS significant digits (float or sequence of floats)."""
    if np.ndim(x):
        return [float(f"{v:.{XML_DIGITS}g}") for v in np.asarray(x, float).ravel()]
    return float(f"{float(x):.{XML_DIGITS}g}")


# --------------------------------------------------------------------------- options


@dataclass(frozen=True)
class PhysicsOptions:
    """Solver and contact options, chosen for accurate *static* contact forces.

    - dt = 1 ms, ``implicitfast`` (the drive's damping is integrated implicitly,
      stable at the kp of a 10 Hz servo), Newton solver, tolerance 1e-12 so that
      the contact forces converge each step.
    - Feet are spheres (one contact each; boxes give 4 corner contacts and move the
      centre of pressure) of radius ``foot_radius``, frictionless (``condim = 1``):
      the bases ride on wheels, their horizontal reaction is the drive or brake
      force, applied at ground level through the hinge, so the normal forces are
      statically determinate and a driven base is not held back by foot friction.
      ``cone = elliptic`` and ``impratio = 100`` only act if a frictional contact
      is configured (``foot_condim = 3``).
    - ``foot_solref`` time constant 4 dt (>= 2 dt keeps the soft contact stable)
      with critical damping; ``solimp`` d = 0.99 (MuJoCo default 0.9) makes the
      steady-state violation of a soft constraint, (1 - d)/d a0/k, 11x smaller: a
      loaded base sinks about a micron and keeps the analytic geometry. The brakes
      use the same values.
    - Feet have ``priority = 1``: the contact takes all its parameters from the foot,
      whatever the floor geom says.

    Measured by ``scenarios/mjcf_contact_options.py`` (mujoco 4.0.1; foot normal
    force error vs analytic ground reactions with the platform held by analytic
    tensions, % of base weight; tipping onset error, % of the weight moment):

    ==========================================================  ========  =============
    option set                                                  force     onset
    ==========================================================  ========  =============
    chosen (frictionless spheres, solref 4 ms, solimp 0.99)     3.9e-4 %  -0.006 %
    same, solimp MuJoCo default (0.9, 0.95)                     0.19 %    -0.17 %
    friction 0.8, elliptic, impratio 100                        2.4e-4 %  +-0.001 %
    friction 0.8, pyramidal, impratio 1, solref 20 ms, solimp   0.055 %   -0.31 %
    default (MuJoCo defaults)
    ==========================================================  ========  =============

    The frictional elliptic set is as accurate; the frictionless one is kept because
    it models wheels (traction from the drive only) and leaves nothing indeterminate.

    Base holds (``base_hold``, ``base_holds``): ``"rigid"`` is the model above (a passive base
    braked by a stiff joint equality, the active one by a position servo of unlimited force: a
    base can tip but never slide; the paper's model). ``"friction"`` holds a base with a
    ``friction`` coefficient mu_f (robot file) by friction only:

    - a passive base stands on locked wheels: its feet are Coulomb contacts (``condim = 3``,
      friction mu_f; the feet's ``priority`` makes the contact take mu_f, not the max with the
      floor's) and its brake equality is left inactive (still in the model, ``set_brake``);
    - the active base rolls on wheels along x: frictionless feet (no sliding friction along x
      while driven: feet that drag stick-slip and load the feet off by hundreds of per cent,
      DESIGN.md) and a force motor ``drive_<base>`` on its slide (ctrl = the drive force in N,
      ctrlrange +-drive_force_max). The wheels' traction limit |F| <= mu_f N, N the measured
      sum of its foot normal forces, is the simulator's wheel model (``sim.runner``).

    Cone: elliptic with ``impratio = 100`` (measured by ``tests/mjcf/test_friction.py``, mujoco
    4.0.1, a passive base pulled along x at its hinge by a force ramped at 1 % of mu_f N per
    second, the slip onset where its speed passes 1e-5 m/s): onset +0.021 % of mu_f N (150 kg,
    mu_f 0.5) and +0.032 % (20 kg, mu_f 0.2); creep at 90 % of mu_f N 0.6 um in 2 s. The
    pyramidal cone with impratio 1 creeps 250x more at 97 % of mu_f N (39 um in 0.5 s against
    0.16 um): impratio is the ratio of the friction rows' impedance to the normal's, so at 1
    its friction is 100x softer and the base drifts at 8e-5 m/s while it should stick, faster
    than the slip-onset speed. With impratio 100 a pyramid holds about as well (in this plane
    the slip is along one of its edges' axes, where it is exact); the elliptic cone is kept
    because its normal force is one constraint row, which the loop reads directly.
    ``"auto"`` (default) holds each base by friction when it has mu_f and rigidly otherwise, so
    robots without friction build exactly as before.
    """

    timestep: float = 1e-3
    integrator: int = int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    solver: int = int(mujoco.mjtSolver.mjSOL_NEWTON)
    cone: int = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-12
    impratio: float = 100.0
    foot_radius: float = 0.01
    foot_condim: int = 1
    foot_friction: float = 0.0
    foot_solref: tuple[float, float] = (0.004, 1.0)
    foot_solimp: tuple[float, ...] = (0.99, 0.999, 0.001, 0.5, 2.0)
    brake_solref: tuple[float, float] = (0.004, 1.0)
    brake_solimp: tuple[float, ...] = (0.99, 0.999, 0.001, 0.5, 2.0)
    drive_hz: float = 10.0
    drive_damping_ratio: float = 1.0
    base_hold: str = "auto"

    def drive_gains(self, mass: float) -> tuple[float, float]:
        """Position-servo gains (kp N/m, kv N s/m) of a base of ``mass`` kg (6 significant digits)."""
        w = 2.0 * math.pi * self.drive_hz
        return _sig(mass * w * w), _sig(2.0 * self.drive_damping_ratio * mass * w)


DEFAULT_OPTIONS = PhysicsOptions()

#: Values of ``PhysicsOptions.base_hold``: per base by its ``friction``, or every base one way.
BASE_HOLDS = ("auto", "rigid", "friction")


def base_holds(robot: Robot, options: PhysicsOptions = DEFAULT_OPTIONS) -> tuple[str, ...]:
    """How each base (p,) is held: ``"rigid"`` or ``"friction"`` (``PhysicsOptions`` docstring).

    ``"auto"``: by friction where the base has mu_f (``Base.friction``), rigidly otherwise.
    ModelBuildError for an unknown option or ``"friction"`` asked of a base without mu_f.
    """
    hold = options.base_hold
    if hold not in BASE_HOLDS:
        raise _fail("base_hold", f"unknown base hold {hold!r}", f"use one of {', '.join(map(repr, BASE_HOLDS))}")
    if hold == "rigid":
        return ("rigid",) * robot.n_bases
    out = []
    for j, b in enumerate(robot.bases):
        if b.friction is None and hold == "friction":
            raise _fail(f"bases[{j}].friction", f"base {b.name!r} has no friction coefficient but base_hold = "
                        "'friction' holds every base by friction", "give it 'friction = ...' (mu_f) in the robot "
                        "file, or use base_hold = 'auto' (rigid where there is none)")
        out.append("friction" if b.friction is not None else "rigid")
    return tuple(out)

#: Cables shorter than this (m) at the initial configuration are refused.
MIN_MODEL_CABLE_LENGTH = 1e-6



# --------------------------------------------------------------------------- validation


def default_pose(robot: Robot, rho: np.ndarray | None = None) -> np.ndarray:
    """A hanging initial pose (3,) (x m, y m, phi rad) for base positions rho (p,).

    x midway between the innermost exits of the outermost bases (midway over all
    exits with one base), y at the mean exit height, phi = 0; rounded to
    XML_DIGITS significant digits so that the written model is exact.
    """
    rho = robot.default_rho() if rho is None else np.asarray(rho, float)
    a = robot.arrays
    ex = a.exit_local + np.stack([rho[a.cable_base], np.zeros(robot.n_cables)], -1)
    left, right = int(np.argmin(rho)), int(np.argmax(rho))
    if left == right:
        x = 0.5 * (ex[:, 0].min() + ex[:, 0].max())
    else:
        x = 0.5 * (ex[a.cable_base == left, 0].max() + ex[a.cable_base == right, 0].min())
    return np.array([_sig(x), _sig(ex[:, 1].mean()), 0.0])


def _checked_rho(robot: Robot, rho) -> np.ndarray:
    p = robot.n_bases
    rho = np.asarray(rho, float)
    if rho.shape != (p,) or not np.all(np.isfinite(rho)):
        raise _fail("rho", f"expected {p} finite base positions (m), got {rho!r}", f"pass an array of shape ({p},)")
    return rho


def validate_configuration(robot: Robot, rho: np.ndarray, pose: np.ndarray,
                           options: PhysicsOptions = DEFAULT_OPTIONS) -> None:
    """Raise ModelBuildError (naming the field and the fix) for input MuJoCo would mishandle.

    Checks: rho (p,) finite and within each base's bounds; pose (3,) finite; bases
    (with their foot spheres) not overlapping at rho, nor able to overlap within
    their rho bounds; no zero-length cable; the platform able to hang between its
    exits (narrower than the gap between the outermost bases' inner exits,
    attachments inside the exits' span, above the ground and below the highest exit).
    """
    p = robot.n_bases
    rho = _checked_rho(robot, rho)
    pose = np.asarray(pose, float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise _fail("pose", f"expected a finite (x, y, phi) in m, m, rad, got {pose!r}", "pass an array of shape (3,)")
    tol = 1e-12
    for j, b in enumerate(robot.bases):
        if not (b.rho_min - tol <= rho[j] <= b.rho_max + tol):
            raise _fail(f"rho[{j}]", f"base {b.name!r} at {rho[j]} m is outside [rho_min, rho_max] = "
                        f"[{b.rho_min}, {b.rho_max}]", "give a position within the base's bounds")
    r = options.foot_radius
    a = robot.arrays
    order = np.argsort(rho)
    for j0, j1 in zip(order, order[1:]):
        b0, b1 = robot.bases[j0], robot.bases[j1]
        if rho[j0] + a.contact_x[j0, 1] + r > rho[j1] + a.contact_x[j1, 0] - r:
            raise _fail("rho", f"bases {b0.name!r} and {b1.name!r} overlap at rho = {rho.tolist()} "
                        f"(their feet, radius {r} m, intersect)", "move the bases apart")
        if b0.rho_max + a.contact_x[j0, 1] + r > b1.rho_min + a.contact_x[j1, 0] - r:
            jj = j0 if b0.is_active else j1
            field_name = "rho_max" if jj == j0 else "rho_min"
            raise _fail(f"bases[{jj}].{field_name}", f"bases {b0.name!r} and {b1.name!r} can overlap within their "
                        f"rho bounds ({b0.name} up to {b0.rho_max} m, {b1.name} from {b1.rho_min} m)",
                        "tighten the bounds so the contact spans (plus the foot radius) stay apart")
    geo = cable_geometry(robot, rho, pose)
    ex, att = geo.exits, geo.attachments
    for i, c in enumerate(robot.cables):
        if geo.length[i] < MIN_MODEL_CABLE_LENGTH:
            raise _fail(f"cables[{i}]", f"cable {c.name!r} has length {geo.length[i]:.3g} m (< "
                        f"{MIN_MODEL_CABLE_LENGTH} m): its exit and attachment coincide, the tendon has no "
                        "direction", "move the platform (pose) or the exit/attachment point")
    width = att[:, 0].max() - att[:, 0].min()
    if p >= 2:
        left, right = order[0], order[-1]
        gap = ex[a.cable_base == right, 0].min() - ex[a.cable_base == left, 0].max()
        if width >= gap:
            raise _fail("platform.attachments", f"the platform is {width:.4g} m wide but the inner exits of "
                        f"{robot.bases[left].name!r} and {robot.bases[right].name!r} are {gap:.4g} m apart at "
                        f"rho = {rho.tolist()}: it cannot hang between its exits",
                        "move the bases apart (rho) or use a narrower platform")
    if att[:, 0].min() <= ex[:, 0].min() or att[:, 0].max() >= ex[:, 0].max():
        raise _fail("pose", f"platform at {pose.tolist()} reaches outside the exits' span "
                    f"[{ex[:, 0].min():.4g}, {ex[:, 0].max():.4g}] m: it cannot hang between its exits",
                    "put the platform between the bases")
    if att[:, 1].min() <= 0.0 or att[:, 1].max() >= ex[:, 1].max():
        raise _fail("pose", f"platform at {pose.tolist()} is not between the ground and the highest exit "
                    f"({ex[:, 1].max():.4g} m)", "give a height y inside that range")


# --------------------------------------------------------------------------- building

_BASE_RGBA = (0.35, 0.45, 0.6, 1.0)
_FOOT_RGBA = (0.15, 0.15, 0.15, 1.0)
_PLATFORM_RGBA = (0.85, 0.55, 0.2, 1.0)
_CABLE_RGBA = (0.9, 0.9, 0.2, 1.0)
_SITE_RGBA = (0.9, 0.2, 0.2, 1.0)
#: Camera on -y looking along +y, x right and z up (rotation of +90 deg about x).
_CAMERA_QUAT = [1.0, 1.0, 0.0, 0.0]          # the compiler normalises it


def _visual_geom(body, name, size, pos, rgba):
    g = body.add_geom()
    g.name, g.type, g.size, g.pos, g.rgba = name, mujoco.mjtGeom.mjGEOM_BOX, _sig(size), _sig(pos), rgba
    g.contype = g.conaffinity = 0
    g.group = 1
    g.mass = 0.0
    return g


def _add_base(spec, base, rho, options, hold="rigid"):
    body = spec.worldbody.add_body()
    body.name = base.name
    body.pos = frames.point_to_mj((rho, 0.0))
    for name, kind, axis, ref in zip(base_joint_names(base.name),
                                     (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE,
                                      mujoco.mjtJoint.mjJNT_HINGE),
                                     (frames.SLIDE_X_AXIS, frames.SLIDE_Y_AXIS, frames.HINGE_AXIS),
                                     (rho, 0.0, 0.0)):
        jnt = body.add_joint()
        jnt.name, jnt.type, jnt.axis, jnt.pos, jnt.ref = name, kind, axis, [0.0, 0.0, 0.0], ref
    xs = [x for x, _ in base.contacts]
    span = max(xs) - min(xs)
    height = 2.0 * base.cog[1] if base.cog[1] > 0 else 0.1
    body.explicitinertial = True
    body.mass = base.mass
    body.ipos = frames.point_to_mj(base.cog)
    # Inertia of a uniform box span x height (only the dynamics use it, not the statics).
    inertia = _sig(base.mass * (span ** 2 + height ** 2) / 12.0)
    body.inertia = [inertia, inertia, inertia]
    r = options.foot_radius
    _visual_geom(body, f"{base.name}_chassis", [span / 2, 0.1, (height - r) / 2],
                 frames.point_to_mj((0.5 * (min(xs) + max(xs)), r + (height - r) / 2)), _BASE_RGBA)
    top = max(y for _, y in base.exits.values())
    mast_x = float(np.mean([x for x, _ in base.exits.values()]))
    _visual_geom(body, f"{base.name}_mast", [0.02, 0.02, top / 2], frames.point_to_mj((mast_x, top / 2)), _BASE_RGBA)
    for k, (cx, _) in enumerate(base.contacts):
        g = body.add_geom()
        g.name, g.type, g.size, g.pos = foot_geom_name(base.name, k), mujoco.mjtGeom.mjGEOM_SPHERE, [r, 0, 0], \
            frames.point_to_mj((cx, r))
        g.rgba = _FOOT_RGBA
        g.contype, g.conaffinity, g.priority = 1, 0, 1   # feet touch the floor, not each other
        if hold == "friction" and not base.is_active:    # locked wheels: Coulomb feet (class docstring)
            g.condim, g.friction = 3, [float(base.friction), 0.0, 0.0]
        elif hold == "friction":                          # wheels rolling along x: no sliding friction
            g.condim, g.friction = 1, [0.0, 0.0, 0.0]
        else:
            g.condim = options.foot_condim
            g.friction = [options.foot_friction, 0.0, 0.0]
        g.solref, g.solimp = list(options.foot_solref), list(options.foot_solimp)
        g.mass = 0.0
    for ename, pt in base.exits.items():
        s = body.add_site()
        s.name, s.pos, s.size, s.rgba = exit_site_name(base.name, ename), frames.point_to_mj(pt), [0.015, 0, 0], _SITE_RGBA
    return body


def _add_platform(spec, robot, pose):
    pf = robot.platform
    body = spec.worldbody.add_body()
    body.name = PLATFORM_BODY
    body.pos = frames.point_to_mj(pose[:2])
    for name, kind, axis, ref in zip(PLATFORM_JOINTS,
                                     (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE,
                                      mujoco.mjtJoint.mjJNT_HINGE),
                                     (frames.SLIDE_X_AXIS, frames.SLIDE_Y_AXIS, frames.HINGE_AXIS),
                                     (pose[0], pose[1], 0.0)):
        jnt = body.add_joint()
        jnt.name, jnt.type, jnt.axis, jnt.pos, jnt.ref = name, kind, axis, [0.0, 0.0, 0.0], ref
    body.explicitinertial = True
    body.mass = pf.mass
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = [pf.inertia, pf.inertia, pf.inertia]   # only the y entry (paper z) is a dof
    pts = np.array(list(pf.attachments.values()))
    lo, hi = pts.min(0), pts.max(0)
    half = np.maximum((hi - lo) / 2, 0.01)
    _visual_geom(body, "platform_plate", [half[0], 0.05, half[1]],
                 frames.point_to_mj(0.5 * (lo + hi)), _PLATFORM_RGBA)
    for aname, pt in pf.attachments.items():
        s = body.add_site()
        s.name, s.pos, s.size, s.rgba = attachment_site_name(aname), frames.point_to_mj(pt), [0.012, 0, 0], _SITE_RGBA
    # Robot-attached camera (robot file): follows the platform's position, not its rotation.
    cam = body.add_camera()
    cam.name, cam.pos, cam.quat, cam.fovy = "platform_track", [0.0, -1.5, 0.0], _CAMERA_QUAT, 45.0
    cam.mode = mujoco.mjtCamLight.mjCAMLIGHT_TRACK
    return body


def _set_gains(act, gain: float, bias: tuple[float, float, float] | None = None) -> None:
    """Actuator force = gain * ctrl + bias[0] + bias[1] * q + bias[2] * qdot (MJCF ``general``).

    Written out rather than with ``set_to_motor`` / ``set_to_position``, which MuJoCo's
    Python bindings only have since 3.3.1.
    """
    act.dyntype = mujoco.mjtDyn.mjDYN_NONE
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.gainprm[:3] = [gain, 0.0, 0.0]
    act.biastype = mujoco.mjtBias.mjBIAS_NONE if bias is None else mujoco.mjtBias.mjBIAS_AFFINE
    act.biasprm[:3] = [0.0, 0.0, 0.0] if bias is None else list(bias)


def _add_cables(spec, robot):
    for c in robot.cables:
        t = spec.add_tendon()
        t.name, t.width, t.rgba = tendon_name(c.name), 0.004, _CABLE_RGBA
        t.wrap_site(exit_site_name(c.base, c.exit))
        t.wrap_site(attachment_site_name(c.attachment))
    for c in robot.cables:
        act = spec.add_actuator()
        act.name = tension_actuator_name(c.name)
        _set_gains(act, gain=1.0)                 # a motor: force = gear * ctrl
        act.trntype = mujoco.mjtTrn.mjTRN_TENDON
        act.target = tendon_name(c.name)
        act.gear = [frames.TENSION_GEAR, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [0.0, c.tau_max]


def _add_base_holds(spec, robot, rho, options, holds):
    for j, b in enumerate(robot.bases):
        eq = spec.add_equality()
        eq.name = brake_equality_name(b.name)
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
        eq.name1 = base_joint_names(b.name)[0]
        eq.data[:5] = [0.0, 0.0, 0.0, 0.0, 0.0]   # q - qpos0 = data[0]: held at its initial rho
        eq.solref, eq.solimp = list(options.brake_solref), list(options.brake_solimp)
        # The active base's parking brake starts released; a friction-held base has none engaged.
        eq.active = not b.is_active and holds[j] == "rigid"
        if b.is_active and holds[j] == "friction":
            act = spec.add_actuator()
            act.name = drive_actuator_name(b.name)
            _set_gains(act, gain=1.0)                 # a force motor: ctrl = drive force (N) along +x
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.target = base_joint_names(b.name)[0]
            if math.isfinite(b.drive_force_max):
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.ctrlrange = [-b.drive_force_max, b.drive_force_max]
            else:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        elif b.is_active:
            kp, kv = options.drive_gains(b.mass)
            act = spec.add_actuator()
            act.name = drive_actuator_name(b.name)
            _set_gains(act, gain=kp, bias=(0.0, -kp, -kv))   # a position servo with damping kv
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.target = base_joint_names(b.name)[0]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [b.rho_min, b.rho_max]


def _workspace_box(robot: Robot) -> tuple[float, float, float]:
    """(x_min, x_max, y_max) in m covering every base and exit over the rho bounds."""
    a = robot.arrays
    lo = min(b.rho_min + min(x for x, _ in b.contacts) for b in robot.bases)
    hi = max(b.rho_max + max(x for x, _ in b.contacts) for b in robot.bases)
    return lo, hi, float(a.exit_local[:, 1].max())


def _add_scene(spec: mujoco.MjSpec, robot: Robot) -> None:
    """Floor, light and the overview camera (the ``scene.xml`` part)."""
    tex = spec.add_texture()
    tex.name, tex.type, tex.builtin = "grid", mujoco.mjtTexture.mjTEXTURE_2D, mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    tex.rgb1, tex.rgb2, tex.width, tex.height = [0.2, 0.3, 0.4], [0.1, 0.2, 0.3], 300, 300
    mat = spec.add_material()
    mat.name = "grid"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    mat.texrepeat, mat.reflectance = [5, 5], 0.0
    sky = spec.add_texture()
    sky.name, sky.type, sky.builtin = "sky", mujoco.mjtTexture.mjTEXTURE_SKYBOX, mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    sky.rgb1, sky.rgb2, sky.width, sky.height = [0.32, 0.42, 0.52], [0.02, 0.03, 0.05], 64, 384
    x0, x1, ytop = _workspace_box(robot)
    floor = spec.worldbody.add_geom()
    floor.name, floor.type, floor.material = FLOOR_GEOM, mujoco.mjtGeom.mjGEOM_PLANE, "grid"
    # Deep enough along y that a camera framing the robot from the front sees floor to the frame's bottom.
    floor.size = _sig([max(5.0, x1 - x0), 12.0, 0.05])
    floor.pos = _sig([0.5 * (x0 + x1), 0.0, 0.0])
    floor.contype, floor.conaffinity = 0, 1
    light = spec.worldbody.add_light()
    light.name, light.pos, light.dir = "top", _sig([0.5 * (x0 + x1), -2.0, ytop + 3.0]), [0.0, 0.5, -1.0]
    if hasattr(mujoco, "mjtLightType"):        # MuJoCo >= 3.3.3: a light type enum
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    else:                                       # older: a flag
        light.directional = True
    light.castshadow = False
    # Cameras on -y looking along +y (x right, z up: the paper picture), 45 deg fovy, 4:3.
    quat = _CAMERA_QUAT
    t = math.tan(math.radians(45.0) / 2.0)
    w, h = (x1 - x0) + 0.4, ytop + 0.4
    dist = 1.05 * max(w / 2 / (t * 4 / 3), h / 2 / t)
    cam = spec.worldbody.add_camera()
    cam.name, cam.pos, cam.quat, cam.fovy = "overview", _sig([0.5 * (x0 + x1), -dist, 0.5 * ytop]), quat, 45.0


def _add_keyframe(spec, robot, rho, pose, key_tension=None, holds=None):
    key = spec.add_key()
    key.name = INITIAL_KEY
    qpos = []
    for j in range(robot.n_bases):
        qpos += [rho[j], 0.0, 0.0]
    qpos += [pose[0], pose[1], pose[2]]
    key.qpos = qpos
    tau = [0.0] * robot.n_cables if key_tension is None else _sig(key_tension)
    holds = holds or ("rigid",) * robot.n_bases
    # The drive's ctrl: the servo's commanded rho (m), or a friction-held base's drive force (N).
    ctrl = list(tau) + [rho[j] if holds[j] == "rigid" else 0.0 for j, b in enumerate(robot.bases) if b.is_active]
    key.ctrl = ctrl


def _configure(spec, robot, options):
    spec.modelname = robot.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    o = spec.option
    o.timestep = options.timestep
    o.gravity = frames.gravity_to_mj(robot.gravity)
    o.integrator = mujoco.mjtIntegrator(options.integrator)
    o.solver = mujoco.mjtSolver(options.solver)
    o.iterations, o.ls_iterations, o.tolerance = options.iterations, options.ls_iterations, options.tolerance
    o.cone = mujoco.mjtCone(options.cone)
    o.impratio = options.impratio


def build_spec(robot: Robot, rho: np.ndarray | None = None, pose: np.ndarray | None = None, *,
               scene: bool = True, options: PhysicsOptions = DEFAULT_OPTIONS,
               key_tension: np.ndarray | None = None) -> mujoco.MjSpec:
    """MjSpec of ``robot`` at the initial configuration (rho (p,) m, pose (3,) m, m, rad).

    rho defaults to the file's ``rho``, pose to ``default_pose``. ``scene=False``
    leaves out the floor, lights and cameras (the ``<robot>.xml`` part). key_tension (q,) N:
    the tension motors' ctrl in the ``initial`` keyframe (default 0; the committed models
    carry the static tensions of their pose, ``files.static_tensions``, so that they stand in
    a viewer). Raises ModelBuildError for input MuJoCo would silently mishandle.
    """
    rho = robot.default_rho() if rho is None else _checked_rho(robot, rho)
    pose = default_pose(robot, rho) if pose is None else np.asarray(pose, float)
    validate_configuration(robot, rho, pose, options)
    holds = base_holds(robot, options)
    spec = mujoco.MjSpec()
    _configure(spec, robot, options)
    for j, b in enumerate(robot.bases):
        _add_base(spec, b, float(rho[j]), options, holds[j])
    _add_platform(spec, robot, pose)
    _add_cables(spec, robot)
    _add_base_holds(spec, robot, rho, options, holds)
    if key_tension is not None:
        key_tension = np.asarray(key_tension, float)
        if key_tension.shape != (robot.n_cables,) or not np.all(np.isfinite(key_tension)):
            raise _fail("key_tension", f"expected {robot.n_cables} finite tensions (N), got {key_tension!r}",
                        f"pass an array of shape ({robot.n_cables},)")
    _add_keyframe(spec, robot, rho, pose, key_tension, holds)
    if scene:
        _add_scene(spec, robot)
    return spec


def build_model(robot: Robot, rho: np.ndarray | None = None, pose: np.ndarray | None = None, *,
                options: PhysicsOptions = DEFAULT_OPTIONS, key_tension: np.ndarray | None = None) -> mujoco.MjModel:
    """Compiled MjModel (with floor, lights, cameras) of ``robot``; see ``build_spec``."""
    return build_spec(robot, rho, pose, scene=True, options=options, key_tension=key_tension).compile()


def make_data(model: mujoco.MjModel) -> mujoco.MjData:
    """MjData reset to the ``initial`` keyframe, kinematics computed."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, INITIAL_KEY))
    mujoco.mj_forward(model, data)
    return data


def set_brake(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex, base: int,
              engaged: bool, rho: float | None = None) -> None:
    """Engage or release base ``base``'s brake; ``rho`` (m) moves its hold point.

    The hold point lives in ``model.eq_data`` (the joint equality holds
    ``q - qpos0 = eq_data[0]``), so giving ``rho`` edits the model.
    """
    eq = int(idx.brake_equality[base])
    data.eq_active[eq] = bool(engaged)
    if rho is not None:
        model.eq_data[eq, 0] = rho - model.qpos0[idx.base_qpos[base, 0]]


def set_configuration(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex,
                      rho: np.ndarray, pose: np.ndarray) -> None:
    """Put the bases upright at rho (p,) and the platform at pose (3,), at rest; runs mj_forward."""
    data.qpos[idx.base_qpos[:, 0]] = rho
    data.qpos[idx.base_qpos[:, 1]] = 0.0
    data.qpos[idx.base_qpos[:, 2]] = 0.0
    data.qpos[idx.platform_qpos] = pose
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)


