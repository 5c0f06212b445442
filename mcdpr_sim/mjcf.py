"""Robot description -> MuJoCo model (``mujoco.MjSpec`` and MJCF files).

The MuJoCo world is built from the robot description alone (never from analytic
results) so that the two worlds can be checked against each other.

Model layout (names from the helpers below, frames in ``frames.py``)
------------------------------------------------------------------
- ``floor``: ground plane (scene part; feet carry the contact parameters).
- one body per base, named after it, origin on the ground at x = rho_j, joints
  ``<base>_x`` (slide x), ``<base>_y`` (slide z = paper y), ``<base>_tilt`` (hinge
  on -y = paper CCW, at ground level so a force on the slide x acts like wheel
  traction: along the ground, no moment about the contacts). Mass and centre of
  gravity from the description; one sphere foot ``<base>_foot<k>`` per contact
  point, its lowest point on the contact point; a site ``<base>_exit_<exit>`` per
  exit point.
- ``platform`` body, joints ``platform_x``, ``platform_y``, ``platform_phi``,
  mass and inertia from the description, a site ``platform_<attachment>`` per
  attachment point. It touches nothing: only the cables hold it.
- one spatial tendon ``cable_<cable>`` per cable (exit site -> attachment site) and
  a pull-only motor ``tension_<cable>`` (gear -1, ctrl = tension in N, ctrlrange
  [0, tau_max]). ``tau_min`` is *not* the lower ctrl bound: a cable can go slack
  (tension 0) physically; keeping tau >= tau_min is the tension controller's job.
- the active base: a position servo ``drive_<base>`` on ``<base>_x`` (ctrl = the
  commanded rho in m, ctrlrange [rho_min, rho_max], stiffness kp = m w^2 and
  damping kv = 2 zeta m w from the base mass at ``PhysicsOptions.drive_hz``). The
  damping acts on the joint velocity, so to follow rho(t) without lag command
  ``ctrl = rho_ref + (kv / kp) * rho_dot_ref``. Force unlimited: traction limits
  are the controller's business.
- every base: a joint equality ``brake_<base>`` holding ``<base>_x`` at its rho (a
  stiff hold). Engaged from the start on passive bases; on the active base it is a
  parking brake, released at the start (``set_brake`` engages it and moves its hold
  point).
- a keyframe ``initial`` (qpos and ctrl of the initial configuration), a camera
  ``platform_track`` on the platform (follows its position) and, in the scene
  part, a camera ``overview`` (fixed, frames the whole robot over its rho range).

Joint ``ref`` values make every slide's qpos the world coordinate (rho_j, x, y) and
every hinge's qpos the paper CCW angle; ``mj_resetData`` gives the initial qpos
except a non-zero initial phi, but leaves the drive's ctrl at 0 (clamped to
rho_min): reset with the keyframe (``make_data``).

Public API: ``build_spec``, ``build_model``, ``make_data``, ``model_index`` and the
name helpers, the MjData readers (``tendon_lengths``, ``wrench_matrix``,
``cable_tensions``, ``platform_pose``, ``base_positions``, ``base_tilt``,
``foot_normal_forces``, ``base_normal_forces``, ``foot_clearance``,
``tipping_moments``), ``set_brake``, ``set_configuration``, ``validate_configuration``,
``write_model_files`` and ``main`` (``python -m mcdpr_sim.mjcf`` regenerates models/).

Contact and solver options (``PhysicsOptions``): see its docstring for the
measured reasons.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .errors import InputError
from . import frames
from .geometry import cable_geometry, cross2
from .robot import ROBOTS_DIR, Robot, load_robot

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

    def drive_gains(self, mass: float) -> tuple[float, float]:
        """Position-servo gains (kp N/m, kv N s/m) of a base of ``mass`` kg (6 significant digits)."""
        w = 2.0 * math.pi * self.drive_hz
        return _sig(mass * w * w), _sig(2.0 * self.drive_damping_ratio * mass * w)


DEFAULT_OPTIONS = PhysicsOptions()

#: Cables shorter than this (m) at the initial configuration are refused.
MIN_MODEL_CABLE_LENGTH = 1e-6

# --------------------------------------------------------------------------- names

PLATFORM_BODY = "platform"
PLATFORM_JOINTS = ("platform_x", "platform_y", "platform_phi")
FLOOR_GEOM = "floor"
INITIAL_KEY = "initial"
CAMERAS = ("overview", "platform_track")


def base_joint_names(base: str) -> tuple[str, str, str]:
    """(slide x, slide y, tilt) joint names of a base."""
    return (f"{base}_x", f"{base}_y", f"{base}_tilt")


def foot_geom_name(base: str, k: int) -> str:
    """Geom name of the k-th contact foot (order of ``contacts`` in the file)."""
    return f"{base}_foot{k}"


def exit_site_name(base: str, exit_name: str) -> str:
    return f"{base}_exit_{exit_name}"


def attachment_site_name(attachment: str) -> str:
    return f"platform_{attachment}"


def tendon_name(cable: str) -> str:
    return f"cable_{cable}"


def tension_actuator_name(cable: str) -> str:
    return f"tension_{cable}"


def drive_actuator_name(base: str) -> str:
    return f"drive_{base}"


def brake_equality_name(base: str) -> str:
    return f"brake_{base}"


@dataclass(frozen=True)
class ModelIndex:
    """MuJoCo ids and addresses of the robot's elements in a compiled model.

    Shapes: q cables, p bases, F feet in total. ``tendon``, ``tension_actuator``,
    ``exit_site``, ``attach_site`` [q]; ``base_body`` [p]; ``base_qpos``,
    ``base_dof`` [p, 3] (x, y, tilt); ``platform_qpos``, ``platform_dof`` [3];
    ``foot_geom``, ``foot_base`` [F]; ``foot_left``, ``foot_right`` [p] positions in
    ``foot_geom`` of each base's extreme contacts; ``drive_actuator`` [p] (-1: none);
    ``brake_equality`` [p]; ``platform_body``, ``floor_geom`` (-1 when the
    model has no floor).
    """

    tendon: np.ndarray
    tension_actuator: np.ndarray
    exit_site: np.ndarray
    attach_site: np.ndarray
    base_body: np.ndarray
    base_qpos: np.ndarray
    base_dof: np.ndarray
    platform_body: int
    platform_qpos: np.ndarray
    platform_dof: np.ndarray
    foot_geom: np.ndarray
    foot_base: np.ndarray
    foot_left: np.ndarray
    foot_right: np.ndarray
    drive_actuator: np.ndarray
    brake_equality: np.ndarray
    floor_geom: int


def model_index(model: mujoco.MjModel, robot: Robot) -> ModelIndex:
    """Resolve the ids of ``robot``'s elements in ``model`` by name (KeyError if missing)."""
    def oid(kind, name):
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise KeyError(f"model has no {kind.name[4:].lower()} named {name!r}")
        return i
    J, B, G, S, T, A, E = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM,
                           mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_ACTUATOR,
                           mujoco.mjtObj.mjOBJ_EQUALITY)
    bjoints = np.array([[oid(J, n) for n in base_joint_names(b.name)] for b in robot.bases], int).reshape(-1, 3)
    pjoints = np.array([oid(J, n) for n in PLATFORM_JOINTS], int)
    feet, fbase, fl, fr = [], [], [], []
    for j, b in enumerate(robot.bases):
        xs = [x for x, _ in b.contacts]
        start = len(feet)
        feet += [oid(G, foot_geom_name(b.name, k)) for k in range(len(b.contacts))]
        fbase += [j] * len(b.contacts)
        fl.append(start + int(np.argmin(xs)))
        fr.append(start + int(np.argmax(xs)))
    drive = [oid(A, drive_actuator_name(b.name)) if b.is_active else -1 for b in robot.bases]
    brake = [oid(E, brake_equality_name(b.name)) for b in robot.bases]
    out = ModelIndex(
        tendon=np.array([oid(T, tendon_name(c.name)) for c in robot.cables], int),
        tension_actuator=np.array([oid(A, tension_actuator_name(c.name)) for c in robot.cables], int),
        exit_site=np.array([oid(S, exit_site_name(c.base, c.exit)) for c in robot.cables], int),
        attach_site=np.array([oid(S, attachment_site_name(c.attachment)) for c in robot.cables], int),
        base_body=np.array([oid(B, b.name) for b in robot.bases], int),
        base_qpos=model.jnt_qposadr[bjoints],
        base_dof=model.jnt_dofadr[bjoints],
        platform_body=oid(B, PLATFORM_BODY),
        platform_qpos=model.jnt_qposadr[pjoints],
        platform_dof=model.jnt_dofadr[pjoints],
        foot_geom=np.array(feet, int),
        foot_base=np.array(fbase, int),
        foot_left=np.array(fl, int),
        foot_right=np.array(fr, int),
        drive_actuator=np.array(drive, int),
        brake_equality=np.array(brake, int),
        floor_geom=mujoco.mj_name2id(model, G, FLOOR_GEOM),
    )
    for v in vars(out).values():
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return out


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


def _add_base(spec, base, rho, options):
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


def _add_cables(spec, robot):
    for c in robot.cables:
        t = spec.add_tendon()
        t.name, t.width, t.rgba = tendon_name(c.name), 0.004, _CABLE_RGBA
        t.wrap_site(exit_site_name(c.base, c.exit))
        t.wrap_site(attachment_site_name(c.attachment))
    for c in robot.cables:
        act = spec.add_actuator()
        act.name = tension_actuator_name(c.name)
        act.set_to_motor()
        act.trntype = mujoco.mjtTrn.mjTRN_TENDON
        act.target = tendon_name(c.name)
        act.gear = [frames.TENSION_GEAR, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [0.0, c.tau_max]


def _add_base_holds(spec, robot, rho, options):
    for j, b in enumerate(robot.bases):
        eq = spec.add_equality()
        eq.name = brake_equality_name(b.name)
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.objtype = mujoco.mjtObj.mjOBJ_JOINT
        eq.name1 = base_joint_names(b.name)[0]
        eq.data[:5] = [0.0, 0.0, 0.0, 0.0, 0.0]   # q - qpos0 = data[0]: held at its initial rho
        eq.solref, eq.solimp = list(options.brake_solref), list(options.brake_solimp)
        eq.active = not b.is_active               # the active base's parking brake starts released
        if b.is_active:
            kp, kv = options.drive_gains(b.mass)
            act = spec.add_actuator()
            act.name = drive_actuator_name(b.name)
            act.set_to_position(kp=kp, kv=kv)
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
    x0, x1, ytop = _workspace_box(robot)
    floor = spec.worldbody.add_geom()
    floor.name, floor.type, floor.material = FLOOR_GEOM, mujoco.mjtGeom.mjGEOM_PLANE, "grid"
    floor.size = _sig([max(5.0, x1 - x0), 2.0, 0.05])
    floor.pos = _sig([0.5 * (x0 + x1), 0.0, 0.0])
    floor.contype, floor.conaffinity = 0, 1
    light = spec.worldbody.add_light()
    light.name, light.pos, light.dir = "top", _sig([0.5 * (x0 + x1), -2.0, ytop + 3.0]), [0.0, 0.5, -1.0]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.castshadow = False
    # Cameras on -y looking along +y (x right, z up: the paper picture), 45 deg fovy, 4:3.
    quat = _CAMERA_QUAT
    t = math.tan(math.radians(45.0) / 2.0)
    w, h = (x1 - x0) + 0.4, ytop + 0.4
    dist = 1.05 * max(w / 2 / (t * 4 / 3), h / 2 / t)
    cam = spec.worldbody.add_camera()
    cam.name, cam.pos, cam.quat, cam.fovy = "overview", _sig([0.5 * (x0 + x1), -dist, 0.5 * ytop]), quat, 45.0


def _add_keyframe(spec, robot, rho, pose):
    key = spec.add_key()
    key.name = INITIAL_KEY
    qpos = []
    for j in range(robot.n_bases):
        qpos += [rho[j], 0.0, 0.0]
    qpos += [pose[0], pose[1], pose[2]]
    key.qpos = qpos
    ctrl = [0.0] * robot.n_cables + [rho[j] for j, b in enumerate(robot.bases) if b.is_active]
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
               scene: bool = True, options: PhysicsOptions = DEFAULT_OPTIONS) -> mujoco.MjSpec:
    """MjSpec of ``robot`` at the initial configuration (rho (p,) m, pose (3,) m, m, rad).

    rho defaults to the file's ``rho``, pose to ``default_pose``. ``scene=False``
    leaves out the floor, lights and cameras (the ``<robot>.xml`` part). Raises
    ModelBuildError for input MuJoCo would silently mishandle.
    """
    rho = robot.default_rho() if rho is None else _checked_rho(robot, rho)
    pose = default_pose(robot, rho) if pose is None else np.asarray(pose, float)
    validate_configuration(robot, rho, pose, options)
    spec = mujoco.MjSpec()
    _configure(spec, robot, options)
    for j, b in enumerate(robot.bases):
        _add_base(spec, b, float(rho[j]), options)
    _add_platform(spec, robot, pose)
    _add_cables(spec, robot)
    _add_base_holds(spec, robot, rho, options)
    _add_keyframe(spec, robot, rho, pose)
    if scene:
        _add_scene(spec, robot)
    return spec


def build_model(robot: Robot, rho: np.ndarray | None = None, pose: np.ndarray | None = None, *,
                options: PhysicsOptions = DEFAULT_OPTIONS) -> mujoco.MjModel:
    """Compiled MjModel (with floor, lights, cameras) of ``robot``; see ``build_spec``."""
    return build_spec(robot, rho, pose, scene=True, options=options).compile()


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


# --------------------------------------------------------------------------- reading MjData


def tendon_lengths(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Cable (tendon) lengths (q,) in m, as of the last mj_forward/mj_step."""
    return data.ten_length[idx.tendon].copy()


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense tendon Jacobian (ntendon, nv), d length / d qvel."""
    J = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(J, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind)
    return J


def wrench_matrix(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """The simulator's own W (3, q): ``-J[:, platform dofs].T`` in the paper frame."""
    J = tendon_jacobian(model, data)
    return frames.wrench_matrix_from_tendon_jacobian(J[np.ix_(idx.tendon, idx.platform_dof)])


def cable_tensions(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Tensions (q,) in N the tendon motors applied in the last step."""
    return frames.tension_from_actuator_force(data.actuator_force[idx.tension_actuator])


def platform_pose(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Platform pose (3,) (x m, y m, phi rad CCW)."""
    return data.qpos[idx.platform_qpos].copy()


def base_positions(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Base positions rho (p,) in m (slide x qpos = world x of the hinge)."""
    return data.qpos[idx.base_qpos[:, 0]].copy()


def base_tilt(data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Base tilt angles (p,) in rad, paper CCW (0 upright; > 0 rocks onto the left foot)."""
    return data.qpos[idx.base_qpos[:, 2]].copy()


def foot_normal_forces(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> np.ndarray:
    """Normal force (F,) in N the floor pushes on each foot (0 when not touching)."""
    out = np.zeros(len(idx.foot_geom))
    pos = {int(g): k for k, g in enumerate(idx.foot_geom)}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        k = pos.get(int(c.geom1), pos.get(int(c.geom2)))
        if k is None or c.efc_address < 0:
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        out[k] += f6[0]
    return out


def base_normal_forces(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> tuple[np.ndarray, np.ndarray]:
    """Normal forces (left (p,), right (p,)) in N at each base's extreme contacts."""
    f = foot_normal_forces(model, data, idx)
    return f[idx.foot_left], f[idx.foot_right]


def foot_clearance(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex,
                   distmax: float = 1.0) -> np.ndarray:
    """Signed foot-floor distance (F,) in m (mj_geomDistance; < 0 is penetration)."""
    if idx.floor_geom < 0:
        raise ValueError("the model has no floor geom; build it with scene=True")
    return np.array([mujoco.mj_geomDistance(model, data, int(g), idx.floor_geom, distmax, None)
                     for g in idx.foot_geom])


def tipping_moments(model: mujoco.MjModel, data: mujoco.MjData, idx: ModelIndex) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's tipping moments (m_Cl (p,), m_Cr (p,)) in N m (paper Eq. 7, CCW +).

    Computed from MuJoCo's own state only: body mass and centre of mass
    (``xipos``), the lowest points of the extreme feet, the exit and attachment
    site positions and the tensions the tendon motors applied. The base stands
    while m_Cl <= 0 <= m_Cr.
    """
    g = float(-model.opt.gravity[2])
    p = len(idx.base_body)
    tau = cable_tensions(data, idx)
    ex = frames.point_from_mj(data.site_xpos[idx.exit_site])
    att = frames.point_from_mj(data.site_xpos[idx.attach_site])
    vec = ex - att
    u = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
    feet = frames.point_from_mj(data.geom_xpos[idx.foot_geom])
    feet[:, 1] -= model.geom_size[idx.foot_geom, 0]
    cable_base = np.array([int(np.flatnonzero(idx.base_body == model.site_bodyid[s])[0]) for s in idx.exit_site])
    out = []
    for col in (idx.foot_left, idx.foot_right):
        m = np.zeros(p)
        for j in range(p):
            c = feet[col[j]]
            b = idx.base_body[j]
            cog = frames.point_from_mj(data.xipos[b])
            m[j] = cross2(cog - c, np.array([0.0, -model.body_mass[b] * g]))
            sel = cable_base == j
            m[j] += np.sum(cross2(c - ex[sel], tau[sel, None] * u[sel]))
        out.append(m)
    return out[0], out[1]


# --------------------------------------------------------------------------- files

#: Robots whose models are committed under models/ (scenarios/robots/<name>.toml).
MODEL_ROBOTS = ("planar_fastkit", "light_bases", "tension_floor", "asymmetric")
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
REGENERATE = "python -m mcdpr_sim.mjcf"


def scene_xml(robot: Robot, robot_file: str) -> str:
    """Text of ``scene.xml``: floor, lights, cameras, and an include of ``robot_file``."""
    spec = mujoco.MjSpec()
    spec.modelname = f"{robot.name} scene"
    _add_scene(spec, robot)
    xml = spec.to_xml()
    head, sep, rest = xml.partition("\n")
    return f'{head}{sep}  <include file="{robot_file}"/>\n\n{rest}'


def robot_xml(robot: Robot, options: PhysicsOptions = DEFAULT_OPTIONS) -> str:
    """Text of ``<robot>.xml``: the robot at its file configuration, no floor/lights/cameras."""
    return build_spec(robot, scene=False, options=options).to_xml()


def _purpose(source: str) -> list[str]:
    """The leading comment block of the robot file (what the robot is for), as text lines."""
    path = Path(__file__).resolve().parent.parent / source
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        out.append(line.lstrip("#").strip())
    return out + [""] if out else []


def _readme(robot: Robot, source: str, model: mujoco.MjModel, options: PhysicsOptions) -> str:
    rho = robot.default_rho()
    pose = default_pose(robot, rho)
    lines = [
        f"# {robot.name}",
        "",
        *_purpose(source),
        f"MuJoCo model of the planar MCDPR described in `{source}`, generated by",
        "`mcdpr_sim/mjcf.py` with `mujoco.MjSpec`. Do not edit: regenerate with",
        "",
        "```",
        REGENERATE,
        "```",
        "",
        "(`tests/test_models_current.py` fails when these files are out of date.)",
        "",
        "| file | contents |",
        "|---|---|",
        f"| `{robot.name}.xml` | the robot: bases, platform, cable tendons, tension motors, base drive/brake, options |",
        "| `scene.xml` | floor, light, cameras (`overview`, `platform_track`), includes the robot |",
        "",
        "## How it was derived",
        "",
        "- Paper frame (x, y up, CCW) maps to MuJoCo's x-z plane with gravity -z; hinges",
        "  turn about -y so their qpos is the paper CCW angle (`mcdpr_sim/frames.py`).",
        "- Slide qpos are world coordinates (joint `ref`), so qpos = (rho_j, 0, tilt_j) per",
        "  base and (x, y, phi) for the platform.",
        f"- Initial configuration (keyframe `initial`): rho = {np.round(rho, 6).tolist()} m,",
        f"  pose = {np.round(pose, 6).tolist()} (m, m, rad).",
        "- Bases: the file's mass and centre of gravity; a sphere foot (radius "
        f"{options.foot_radius} m) per contact point, its lowest point on the contact.",
        "- Cables: a spatial tendon exit site -> attachment site, a `motor` with gear -1:",
        "  ctrl = tension (N), ctrlrange [0, tau_max]; tau_min is kept by the controller.",
        "- Active base: position servo `drive_<base>` on its slide x (ctrl = rho in m);",
        "  every base: joint equality `brake_<base>` holding rho (engaged on passive bases,",
        "  a released parking brake on the active one).",
        f"- Options: dt = {options.timestep} s, implicitfast, Newton, tolerance {options.tolerance:g},",
        f"  elliptic cones, impratio {options.impratio:g}, frictionless feet (condim "
        f"{options.foot_condim}), foot solref {list(options.foot_solref)}, solimp {list(options.foot_solimp)}.",
        "",
        "## Validation",
        "",
        "`tests/test_mjcf.py` checks this model against the analytic model: tendon lengths and",
        "W from the tendon Jacobian to 1e-9, foot normal forces within 0.1 % of the base weight,",
        "tipping moments (Eq. 7) and the tipping onset; the option choice is measured by",
        "`scenarios/mjcf_contact_options.py` (numbers in `mcdpr_sim.mjcf.PhysicsOptions`).",
        "Reset with the `initial` keyframe (`mcdpr_sim.mjcf.make_data`): it also sets the",
        "drive's ctrl to the initial rho (a plain reset leaves ctrl = 0, clamped to rho_min).",
        "",
        "## Counts",
        "",
        f"nbody {model.nbody} (world included), njnt {model.njnt}, nq {model.nq}, ntendon {model.ntendon}, "
        f"nu {model.nu}, neq {model.neq}, ngeom {model.ngeom}, nsite {model.nsite}, ncam {model.ncam}.",
        "",
    ]
    return "\n".join(lines)


def model_files(robot: Robot, source: str, options: PhysicsOptions = DEFAULT_OPTIONS) -> dict[str, str]:
    """The generated files of one model: {relative file name: text}."""
    robot_file = f"{robot.name}.xml"
    model = build_model(robot, options=options)
    return {
        robot_file: robot_xml(robot, options),
        "scene.xml": scene_xml(robot, robot_file),
        "README.md": _readme(robot, source, model, options),
    }


#: MjModel fields that must be identical between the written files and build_model.
COMPARED_FIELDS = (
    "qpos0", "body_pos", "body_quat", "body_mass", "body_inertia", "body_ipos", "body_iquat",
    "jnt_type", "jnt_axis", "jnt_pos", "dof_damping", "dof_armature",
    "geom_type", "geom_pos", "geom_size", "geom_condim", "geom_priority", "geom_friction",
    "geom_solref", "geom_solimp", "geom_contype", "geom_conaffinity",
    "site_pos", "tendon_length0", "actuator_gear", "actuator_gainprm", "actuator_biasprm",
    "actuator_ctrlrange", "actuator_trntype", "eq_data", "eq_active0", "eq_solref", "eq_solimp",
    "key_qpos", "key_ctrl", "cam_pos", "cam_quat", "cam_mode",
)


def model_differences(a: mujoco.MjModel, b: mujoco.MjModel) -> list[str]:
    """Names of COMPARED_FIELDS and options that differ (exact comparison) between two models."""
    out = [f for f in COMPARED_FIELDS if not np.array_equal(getattr(a, f), getattr(b, f))]
    for f in ("timestep", "gravity", "integrator", "solver", "cone", "impratio", "tolerance",
              "iterations", "ls_iterations"):
        if not np.array_equal(getattr(a.opt, f), getattr(b.opt, f)):
            out.append(f"opt.{f}")
    return out


def write_model_files(robot: Robot, out_dir: str | Path, source: str | None = None,
                      options: PhysicsOptions = DEFAULT_OPTIONS) -> Path:
    """Write ``out_dir/<robot.name>/{<robot.name>.xml, scene.xml, README.md}``; returns that folder.

    Raises ModelBuildError when the written scene does not compile to exactly the
    model ``build_model`` gives (a number in the robot file with more digits than
    MJCF keeps).
    """
    folder = Path(out_dir) / robot.name
    folder.mkdir(parents=True, exist_ok=True)
    src = source if source is not None else (robot.source or "(in memory)")
    for name, text in model_files(robot, src, options).items():
        (folder / name).write_text(text)
    diff = model_differences(mujoco.MjModel.from_xml_path(str(folder / "scene.xml")),
                             build_model(robot, options=options))
    if diff:
        raise _fail(src, f"the written MJCF differs from the in-memory model in {diff}",
                    f"write the robot file's numbers with at most {XML_DIGITS} significant digits")
    return folder


def committed_robot(name: str) -> tuple[Robot, str]:
    """(robot, repository-relative source path) of one of MODEL_ROBOTS."""
    return load_robot(ROBOTS_DIR / f"{name}.toml"), f"scenarios/robots/{name}.toml"


def main(argv: list[str] | None = None) -> int:
    """Regenerate every committed model under models/ (``python -m mcdpr_sim.mjcf``)."""
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--out", default=str(MODELS_DIR), help="output folder (default: models/)")
    args = ap.parse_args(argv)
    for name in MODEL_ROBOTS:
        robot, source = committed_robot(name)
        folder = write_model_files(robot, args.out, source)
        print(f"wrote {folder}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
