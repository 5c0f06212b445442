"""Robot description: frozen dataclasses loaded from TOML (SI units).

Paper frame (Rasheed et al. 2018): x horizontal, y up, moments about z,
counter-clockwise positive. Every base-local point is given relative to the base
reference point, which lies on the ground at x = rho_j (the base position).
Every platform-local point is given in the platform frame, origin at the
platform reference point P.

Cable order is the order of the ``[[cables]]`` tables; the default robot lists
base 1's cables first, then base 2's (tau11, tau21, tau12, tau22 in the paper).

How the simulator models the cables is the file's ``cable_model`` (``"ideal"``, the default: a
force source; ``"elastic"``: winch-driven elastic cables), with an optional top-level ``[winch]``
table and per-cable ``winch = {...}`` overrides whose keys are the ``robot.winch.WinchParams``
fields (SI units; defaults and reasons there). The analysis and the planner never read them.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.shipped import ROBOTS_DIR
from mcdpr_sim.robot.tomlfile import check_keys, checked_name, checked_number, load_toml, short_repr
from mcdpr_sim.robot.winch import CABLE_MODELS, DEFAULT_WINCH, WINCH_KEYS, WinchParamError, WinchParams, resolve_params

ROLES = ("passive", "active")
# Keys each table of a robot file may hold (exits and attachments tables are named by the user).
ROBOT_KEYS = ("name", "gravity", "platform", "bases", "cables", "cable_model", "winch")
PLATFORM_KEYS = ("mass", "inertia", "attachments")
BASE_KEYS = ("name", "role", "mass", "cog", "contacts", "exits", "rho", "rho_min", "rho_max", "rho_dot_max",
             "friction", "accel_max", "drive_force_max")
CABLE_KEYS = ("name", "base", "exit", "attachment", "tau_min", "tau_max", "speed_max", "winch")

# Plausibility limits (SI units). Beyond them the float maths overflows (squares of 1e300) or the
# numbers describe no planar lab robot; the shipped robots sit three or more orders of magnitude
# inside. A value past a limit is a typo (a unit slip, a missing decimal point), not a design.
MAX_LENGTH_M = 1e3         # any coordinate or base position (m)
MAX_MASS_KG = 1e6          # base and platform masses (kg)
MAX_INERTIA = 1e6          # platform inertia (kg m^2)
MAX_TENSION_N = 1e7        # cable tension limits (N)
MAX_SPEED = 1e3            # cable and base speed limits (m/s)
MAX_FRICTION = 10.0        # Coulomb coefficient of a base's feet on the ground (a rubber wheel is ~1)
MAX_ACCEL = 1e3            # base acceleration bound (m/s^2)
MAX_GRAVITY = 100.0        # gravity (m/s^2): ten times the Earth's
MAX_WINCH_VALUE = 1e9      # any winch number (SI): a 100 mm steel rope's EA is ~1e9 N; the rest is far smaller
#: Cables of the two-base planner (``planners.two_bases``): one degree of redundancy per active base.
#: With 4 cables the analysis and the distribution take their closed forms (``analytic.aws``).
PLANNER_CABLES = 4
MIN_CABLES, MAX_CABLES, MAX_CABLES_PER_BASE = 4, 8, 4   # the analysis, simulator, validation (require_supported)


class RobotFileError(InputError):
    """A robot description is malformed or inconsistent.

    The message names the offending field (``bases[1].mass``) and the fix.
    """


@dataclass(frozen=True)
class Base:
    """One mobile base.

    Attributes
    ----------
    name : str
    role : "passive" (held, rho fixed) or "active" (driven along x).
    mass : float, kg.
    cog : (x, y) m, centre of gravity, base-local.
    contacts : tuple of (x, y) m, ground contact points, base-local, y = 0.
    exits : dict name -> (x, y) m, cable exit points, base-local.
    rho : float, m, position (fixed for a passive base, initial for an active one).
    rho_min, rho_max : float, m, position bounds.
    rho_dot_max : float, m/s, speed bound (0 for a passive base).
    friction : float or None, Coulomb coefficient mu_f of the feet (all feet summed: no slip is
        |H| <= mu_f N). None: the base is held rigidly along x (the paper's model, no sliding rows).
    accel_max : float, m/s^2, bound on |rho_ddot| of an active base (inf: the paper's quasi-static
        planning, the base may change speed instantly; 0 for a passive base).
    drive_force_max : float, N, the drive's force limit of an active base in the simulator (inf:
        unlimited; 0 for a passive base).
    """

    name: str
    role: str
    mass: float
    cog: tuple[float, float]
    contacts: tuple[tuple[float, float], ...]
    exits: dict[str, tuple[float, float]]
    rho: float
    rho_min: float
    rho_max: float
    rho_dot_max: float
    friction: float | None = None
    accel_max: float = math.inf
    drive_force_max: float = math.inf

    @property
    def is_active(self) -> bool:
        return self.role == "active"

    @property
    def slides(self) -> bool:
        """True when the base is held by friction (sliding rows), False when held rigidly."""
        return self.friction is not None


@dataclass(frozen=True)
class Platform:
    """The moving platform (3 DoF: x, y, phi).

    Attributes
    ----------
    mass : float, kg (nominal; a task may change it per segment).
    inertia : float, kg m^2 about z through P.
    attachments : dict name -> (x, y) m, platform-frame attachment points.
    """

    mass: float
    inertia: float
    attachments: dict[str, tuple[float, float]]


@dataclass(frozen=True)
class Cable:
    """A cable from a base exit point to a platform attachment point.

    tau_min, tau_max in N; speed_max in m/s (|d length / dt| bound).
    """

    name: str
    base: str
    exit: str
    attachment: str
    tau_min: float
    tau_max: float
    speed_max: float


@dataclass(frozen=True)
class Robot:
    """A planar MCDPR: bases, platform, cables, gravity (m/s^2, acts along -y).

    cable_model : how the simulator models the cables, one of ``robot.winch.CABLE_MODELS``.
    winches : the file's winch parameters, one ``WinchParams`` per cable in cable order (the
        ``[winch]`` table with the cable's ``winch`` overrides; unresolved: None fields follow the
        cable), or () for the defaults; ``winch_params()`` resolves them.
    """

    name: str
    gravity: float
    bases: tuple[Base, ...]
    platform: Platform
    cables: tuple[Cable, ...]
    source: str = field(default="", compare=False)
    cable_model: str = CABLE_MODELS[0]
    winches: tuple[WinchParams, ...] = ()

    # Derived arrays used by the batched maths (computed once, read-only).
    @cached_property
    def arrays(self) -> "RobotArrays":
        return RobotArrays.from_robot(self)

    @property
    def n_bases(self) -> int:
        return len(self.bases)

    @property
    def n_cables(self) -> int:
        return len(self.cables)

    def base_index(self, name: str) -> int:
        for j, b in enumerate(self.bases):
            if b.name == name:
                return j
        raise KeyError(name)

    @property
    def active_bases(self) -> tuple[int, ...]:
        """Indices of the active bases, in base order (() when all are passive)."""
        return tuple(j for j, b in enumerate(self.bases) if b.is_active)

    @property
    def active_base(self) -> int | None:
        """Index of the (single) active base, or None when all are passive.

        Raises RobotFileError on a robot with several active bases (two degrees of kinematic
        redundancy): the callers of this property plan or drive one base; use ``active_bases``."""
        idx = self.active_bases
        if len(idx) > 1:
            src = f"{self.source}: " if self.source else ""
            names = ", ".join(repr(self.bases[j].name) for j in idx)
            raise RobotFileError(f"{src}bases: robot {self.name!r} has {len(idx)} active bases ({names}) but this "
                                 "command handles one active base; make all bases but one passive, or use the "
                                 "two-active-base planner (planners.two_bases)")
        return idx[0] if idx else None

    def default_rho(self) -> np.ndarray:
        """Base positions (p,) in m from the file (``rho`` of each base)."""
        return np.array([b.rho for b in self.bases], dtype=float)

    def winch_params(self) -> tuple[WinchParams, ...]:
        """Resolved winch parameters (q,), cable order (``robot.winch.resolve_params``); raises
        WinchParamError when they do not fit the cables (a file's are checked on loading)."""
        return resolve_params(self, self.winches or DEFAULT_WINCH)


@dataclass(frozen=True)
class RobotArrays:
    """Robot constants as arrays, shapes in brackets (q cables, p bases).

    exit_local [q, 2] m (base-local), attach_local [q, 2] m (platform frame),
    cable_base [q] int, tau_min/tau_max [q] N, speed_max [q] m/s,
    base_mass [p] kg, cog_local [p, 2] m, contact_x [p, 2] m (leftmost, rightmost
    ground contact, base-local), rho_dot_max [p] m/s, rho_min/rho_max [p] m,
    friction [p] (mu_f; 0 for a rigidly held base), slides [p] bool (base held by friction),
    accel_max [p] m/s^2 (inf: unbounded, 0: passive).
    """

    exit_local: np.ndarray
    attach_local: np.ndarray
    cable_base: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    speed_max: np.ndarray
    base_mass: np.ndarray
    cog_local: np.ndarray
    contact_x: np.ndarray
    rho_dot_max: np.ndarray
    rho_min: np.ndarray
    rho_max: np.ndarray
    gravity: float
    friction: np.ndarray
    slides: np.ndarray
    accel_max: np.ndarray

    @staticmethod
    def from_robot(robot: Robot) -> "RobotArrays":
        bidx = {b.name: j for j, b in enumerate(robot.bases)}
        arrs = dict(
            exit_local=np.array([robot.bases[bidx[c.base]].exits[c.exit] for c in robot.cables], float),
            attach_local=np.array([robot.platform.attachments[c.attachment] for c in robot.cables], float),
            cable_base=np.array([bidx[c.base] for c in robot.cables], int),
            tau_min=np.array([c.tau_min for c in robot.cables], float),
            tau_max=np.array([c.tau_max for c in robot.cables], float),
            speed_max=np.array([c.speed_max for c in robot.cables], float),
            base_mass=np.array([b.mass for b in robot.bases], float),
            cog_local=np.array([b.cog for b in robot.bases], float),
            contact_x=np.array(
                [[min(x for x, _ in b.contacts), max(x for x, _ in b.contacts)] for b in robot.bases], float
            ),
            rho_dot_max=np.array([b.rho_dot_max for b in robot.bases], float),
            rho_min=np.array([b.rho_min for b in robot.bases], float),
            rho_max=np.array([b.rho_max for b in robot.bases], float),
            gravity=float(robot.gravity),
            friction=np.array([b.friction or 0.0 for b in robot.bases], float),
            slides=np.array([b.slides for b in robot.bases], bool),
            accel_max=np.array([b.accel_max for b in robot.bases], float),
        )
        for v in arrs.values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        return RobotArrays(**arrs)


# --------------------------------------------------------------------------- loading


def _fail(field_name: str, problem: str, fix: str) -> RobotFileError:
    return RobotFileError(f"{field_name}: {problem}; {fix}")


def _get(table: dict, key: str, where: str) -> Any:
    if key not in table:
        raise _fail(f"{where}.{key}" if where else key, "missing", f"add '{key} = ...' to the robot file")
    return table[key]


def _name(table: dict, key: str, where: str) -> str:
    return checked_name(_get(table, key, where), f"{where}.{key}" if where else key, RobotFileError)


def _number(table: dict, key: str, where: str, *, minimum: float | None = None,
            strictly: bool = False, default: float | None = None, maximum: float | None = None) -> float:
    name = f"{where}.{key}" if where else key
    if key not in table and default is not None:
        return float(default)
    return checked_number(_get(table, key, where), name, RobotFileError, minimum=minimum, strictly=strictly,
                          maximum=maximum)


def _point(v: Any, name: str) -> tuple[float, float]:
    if (not isinstance(v, (list, tuple)) or len(v) != 2
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)):
        raise _fail(name, f"expected a point [x, y] in m, got {short_repr(v)}", "write two numbers, e.g. [0.35, 2.0]")
    if max(abs(v[0]), abs(v[1])) > MAX_LENGTH_M:
        raise _fail(name, f"{short_repr(v)} lies more than {MAX_LENGTH_M:g} m from its origin",
                    "give the point in m (not mm), within the robot")
    return (float(v[0]), float(v[1]))


def _points_table(v: Any, name: str) -> dict[str, tuple[float, float]]:
    if not isinstance(v, dict) or not v:
        raise _fail(name, f"expected a table of named points, got {short_repr(v)}",
                    "write e.g. { upper = [0.35, 2.0] }")
    return {checked_name(k, f"{name} (a key)", RobotFileError): _point(p, f"{name}.{k}") for k, p in v.items()}


def _position(table: dict, key: str, where: str, default: float | None = None) -> float:
    """A base position (m) within MAX_LENGTH_M of the origin."""
    v = _number(table, key, where, default=default)
    if abs(v) > MAX_LENGTH_M:
        raise _fail(f"{where}.{key}", f"{v:g} m is more than {MAX_LENGTH_M:g} m from the origin",
                    "give the base position in m (not mm)")
    return v


def _tables(data: dict, key: str, what: str) -> list:
    """The array of tables ``key`` ([[bases]], [[cables]]), non-empty."""
    v = _get(data, key, "")
    if not isinstance(v, list):
        raise _fail(key, f"expected an array of [[{key}]] tables, got {short_repr(v)}",
                    f"write one [[{key}]] table per {what}")
    if not v:
        raise _fail(key, f"no [[{key}]] tables", f"add one [[{key}]] table per {what}")
    return v


def _parse_base(t: dict, where: str) -> Base:
    check_keys(t, BASE_KEYS, where, RobotFileError)
    name = _name(t, "name", where)
    role = _name(t, "role", where)
    if role not in ROLES:
        raise _fail(f"{where}.role", f"unknown role {role!r}", f"use one of {ROLES}")
    mass = _number(t, "mass", where, minimum=0.0, strictly=True, maximum=MAX_MASS_KG)
    contacts_raw = _get(t, "contacts", where)
    if not isinstance(contacts_raw, list) or len(contacts_raw) < 2:
        got = f"{len(contacts_raw)}" if isinstance(contacts_raw, list) else short_repr(contacts_raw)
        raise _fail(f"{where}.contacts", f"need a list of at least two ground contact points, got {got}",
                    "list them, e.g. [[-0.35, 0.0], [0.35, 0.0]]")
    contacts = tuple(_point(c, f"{where}.contacts[{i}]") for i, c in enumerate(contacts_raw))
    for i, (_, y) in enumerate(contacts):
        if abs(y) > 1e-12:
            raise _fail(f"{where}.contacts[{i}]", f"y = {y} but contact points lie on the ground",
                        "set y = 0.0 (base-local, the base reference point is on the ground)")
    xs = [x for x, _ in contacts]
    if max(xs) - min(xs) <= 0:
        raise _fail(f"{where}.contacts", "contacts coincide: the base has no support width",
                    "give distinct x for the left and right contact points")
    cog = _point(_get(t, "cog", where), f"{where}.cog")
    if not (min(xs) < cog[0] < max(xs)):
        raise _fail(f"{where}.cog", f"x = {cog[0]} is not strictly inside the support [{min(xs)}, {max(xs)}]: "
                    "the base tips (or is on the verge of tipping) under its own weight",
                    "move the centre of gravity between the contacts")
    if cog[1] < 0.0:
        raise _fail(f"{where}.cog", f"y = {cog[1]} m is below the ground (base-local y = 0 is the ground)",
                    "give the height of the centre of gravity above the ground, y >= 0")
    exits = _points_table(_get(t, "exits", where), f"{where}.exits")
    for k, (_, y) in exits.items():
        if y < 0.0:
            raise _fail(f"{where}.exits.{k}", f"y = {y} m is below the ground (base-local y = 0 is the ground)",
                        "give the exit height above the ground, y >= 0")
    rho = _position(t, "rho", where)
    passive = role == "passive"
    rho_min = _position(t, "rho_min", where, default=rho if passive else None)
    rho_max = _position(t, "rho_max", where, default=rho if passive else None)
    rho_dot_max = _number(t, "rho_dot_max", where, minimum=0.0, default=0.0 if passive else None,
                          maximum=MAX_SPEED)
    if rho_min > rho_max:
        raise _fail(f"{where}.rho_min", f"rho_min = {rho_min} > rho_max = {rho_max}", "swap or correct the bounds")
    if not (rho_min <= rho <= rho_max):
        raise _fail(f"{where}.rho", f"{rho} outside [rho_min, rho_max] = [{rho_min}, {rho_max}]",
                    "put the base position inside its bounds")
    if passive and (rho_dot_max != 0.0 or rho_min != rho_max):
        raise _fail(f"{where}.role", "a passive base is held still but has a speed or position range",
                    "set role = 'active' or remove rho_min/rho_max/rho_dot_max")
    if not passive and rho_dot_max == 0.0:
        raise _fail(f"{where}.rho_dot_max", "an active base with zero speed cannot move",
                    "give a positive speed bound in m/s or set role = 'passive'")
    friction = None
    if "friction" in t:
        friction = _number(t, "friction", where, minimum=0.0, strictly=True, maximum=MAX_FRICTION)
    accel_max = drive_force_max = 0.0 if passive else math.inf
    for key in ("accel_max", "drive_force_max"):
        if key in t and passive:
            raise _fail(f"{where}.{key}", "a passive base does not move", f"remove {key} or set role = 'active'")
    if "accel_max" in t:
        accel_max = _number(t, "accel_max", where, minimum=0.0, strictly=True, maximum=MAX_ACCEL)
    if "drive_force_max" in t:
        drive_force_max = _number(t, "drive_force_max", where, minimum=0.0, strictly=True,
                                  maximum=MAX_MASS_KG * MAX_ACCEL)
    return Base(name=name, role=role, mass=mass, cog=cog, contacts=contacts, exits=exits,
                rho=rho, rho_min=rho_min, rho_max=rho_max, rho_dot_max=rho_dot_max,
                friction=friction, accel_max=accel_max, drive_force_max=drive_force_max)


def _parse_cable(t: dict, where: str, bases: dict[str, Base], platform: Platform) -> Cable:
    check_keys(t, CABLE_KEYS, where, RobotFileError)
    name = _name(t, "name", where)
    base = _name(t, "base", where)
    if base not in bases:
        raise _fail(f"{where}.base", f"unknown base {base!r}", f"use one of {sorted(bases)}")
    ex = _name(t, "exit", where)
    if ex not in bases[base].exits:
        raise _fail(f"{where}.exit", f"base {base!r} has no exit {ex!r}", f"use one of {sorted(bases[base].exits)}")
    att = _name(t, "attachment", where)
    if att not in platform.attachments:
        raise _fail(f"{where}.attachment", f"unknown attachment {att!r}",
                    f"use one of {sorted(platform.attachments)}")
    tau_min = _number(t, "tau_min", where, minimum=0.0, maximum=MAX_TENSION_N)
    tau_max = _number(t, "tau_max", where, minimum=0.0, strictly=True, maximum=MAX_TENSION_N)
    if tau_min > tau_max:
        raise _fail(f"{where}.tau_min", f"tau_min = {tau_min} N > tau_max = {tau_max} N",
                    "a cable needs tau_min <= tau_max")
    speed = _number(t, "speed_max", where, minimum=0.0, strictly=True, maximum=MAX_SPEED)
    return Cable(name=name, base=base, exit=ex, attachment=att, tau_min=tau_min, tau_max=tau_max, speed_max=speed)


def _winch_table(v: Any, where: str) -> dict[str, float]:
    """A ``[winch]`` table (or a cable's ``winch = {...}``): known keys, finite plausible numbers.
    Their physics (positive stiffness, limits the cable needs) is ``WinchParams.for_cable``'s."""
    t = check_keys(v, WINCH_KEYS, where, RobotFileError)
    return {k: checked_number(x, f"{where}.{k}", RobotFileError, maximum=MAX_WINCH_VALUE) for k, x in t.items()}


def _cable_model(data: dict) -> str:
    if "cable_model" not in data:
        return CABLE_MODELS[0]
    v = _name(data, "cable_model", "")
    if v not in CABLE_MODELS:
        close = difflib.get_close_matches(v, CABLE_MODELS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise _fail("cable_model", f"unknown cable model {short_repr(v)}",
                    f"{hint}use one of {', '.join(repr(m) for m in CABLE_MODELS)}")
    return v


def _winches(data: dict, raw_cables: list, cables: tuple[Cable, ...]) -> tuple[WinchParams, ...]:
    """One WinchParams per cable (the [winch] table, then the cable's own keys over it), each checked
    against its cable; () when the file has no winch tables (the defaults)."""
    top = _winch_table(data["winch"], "winch") if "winch" in data else None
    own = [_winch_table(t["winch"], f"cables[{i}].winch") if "winch" in t else None for i, t in enumerate(raw_cables)]
    if top is None and all(o is None for o in own):
        return ()
    out = []
    for i, (c, o) in enumerate(zip(cables, own)):
        params = WinchParams(**{**(top or {}), **(o or {})})
        try:
            params.for_cable(c, f"cables[{i}].winch" if o else "winch")
        except WinchParamError as exc:
            raise RobotFileError(str(exc)) from None
        out.append(params)
    return tuple(out)


def _unique(names: list[str], where: str) -> None:
    seen = set()
    for i, n in enumerate(names):
        if n in seen:
            raise _fail(f"{where}[{i}].name", f"duplicate name {n!r}", "give every entry its own name")
        seen.add(n)


def robot_from_dict(data: dict, source: str = "") -> Robot:
    """Build and validate a Robot from a parsed TOML table (see ``load_robot``).

    Accepts any number of cables (>= 3) and bases, any of them active (two active bases: the
    analysis, the simulator and ``planners.two_bases``; ``Robot.active_base`` refuses them for the
    one-base commands with one line). The generic projection
    (``mcdpr_sim.analytic.projection``) handles them. The commands take 4 to 8 cables: see
    ``require_supported``, which ``load_robot`` applies.
    """
    check_keys(data, ROBOT_KEYS, "", RobotFileError)
    name = _name(data, "name", "") if "name" in data else (Path(source).stem if source else "robot")
    gravity = _number(data, "gravity", "", minimum=0.0, strictly=True, default=9.81, maximum=MAX_GRAVITY)
    pt = check_keys(_get(data, "platform", ""), PLATFORM_KEYS, "platform", RobotFileError)
    platform = Platform(
        mass=_number(pt, "mass", "platform", minimum=0.0, strictly=True, maximum=MAX_MASS_KG),
        inertia=_number(pt, "inertia", "platform", minimum=0.0, strictly=True, default=0.01, maximum=MAX_INERTIA),
        attachments=_points_table(_get(pt, "attachments", "platform"), "platform.attachments"),
    )
    bases = tuple(_parse_base(b, f"bases[{j}]") for j, b in enumerate(_tables(data, "bases", "mobile base")))
    _unique([b.name for b in bases], "bases")
    bmap = {b.name: b for b in bases}
    raw_cables = _tables(data, "cables", "cable")
    cables = tuple(_parse_cable(c, f"cables[{i}]", bmap, platform) for i, c in enumerate(raw_cables))
    _unique([c.name for c in cables], "cables")
    for b in bases:
        if not any(c.base == b.name for c in cables):
            raise _fail("cables", f"base {b.name!r} carries no cable", f"add a cable with base = '{b.name}'")
    if len(cables) < 3:
        raise _fail("cables", f"{len(cables)} cables cannot hold a 3-DoF platform",
                    "a planar platform needs at least 3 cables (4 for one degree of redundancy)")
    used = {platform.attachments[c.attachment] for c in cables}
    if len(used) < 2:
        raise _fail("platform.attachments", f"every cable ends at the same point {next(iter(used))}: the "
                    "cables cannot exert a moment on the platform (W has rank 2 everywhere)",
                    "attach the cables at two or more distinct points of the platform")
    _check_base_spans(bases)
    _check_friction(bases, cables, gravity)
    cable_model = _cable_model(data)
    winches = _winches(data, raw_cables, cables)
    return Robot(name=name, gravity=gravity, bases=bases, platform=platform, cables=cables, source=source,
                 cable_model=cable_model, winches=winches)


def _check_friction(bases: tuple[Base, ...], cables: tuple[Cable, ...], gravity: float) -> None:
    """A friction-held base must be able to stand at rest and, if active, to accelerate.

    At rest its cables pull at least tau_min each: in the worst direction (all horizontal, all
    lifting) the ground must still hold sum(tau_min) <= mu_f (m g - sum(tau_min)), whatever the
    pose. Accelerating at accel_max needs m a_max <= mu_f m g even with slack cables."""
    for j, b in enumerate(bases):
        if b.friction is None:
            continue
        pull = sum(max(c.tau_min, 0.0) for c in cables if c.base == b.name)
        hold = b.friction * (b.mass * gravity - pull)
        if pull > hold:
            raise _fail(f"bases[{j}].friction", f"mu_f = {b.friction} cannot hold the {b.mass} kg base against its "
                        f"cables' minimum tensions ({pull:g} N in total): friction gives at most {max(hold, 0):g} N",
                        "raise friction or the base mass, or lower the cables' tau_min")
        if b.is_active and math.isfinite(b.accel_max) and b.accel_max > b.friction * gravity:
            raise _fail(f"bases[{j}].accel_max", f"{b.accel_max} m/s^2 needs more traction than mu_f g = "
                        f"{b.friction * gravity:.4g} m/s^2 (friction {b.friction})",
                        "lower accel_max or raise friction")


def _check_base_spans(bases: tuple[Base, ...]) -> None:
    """Bases must not overlap along x (their ground contact spans), neither at their positions
    rho nor anywhere within their bounds [rho_min, rho_max] (they cannot pass through each other)."""
    def span(b: Base, at: float) -> tuple[float, float]:
        return at + min(x for x, _ in b.contacts), at + max(x for x, _ in b.contacts)

    order = sorted(range(len(bases)), key=lambda j: bases[j].rho)
    for j0, j1 in zip(order, order[1:]):
        b0, b1 = bases[j0], bases[j1]
        if span(b1, b1.rho)[0] < span(b0, b0.rho)[1]:
            raise _fail("bases", f"bases {b0.name!r} and {b1.name!r} overlap at their positions rho",
                        "move them apart (rho) so their contact spans do not intersect")
        if span(b1, b1.rho_min)[0] < span(b0, b0.rho_max)[1]:
            jj, key = (j0, "rho_max") if b0.is_active else (j1, "rho_min")
            raise _fail(f"bases[{jj}].{key}", f"bases {b0.name!r} and {b1.name!r} can overlap within their bounds "
                        f"({b0.name!r} up to rho = {b0.rho_max} m, {b1.name!r} from rho = {b1.rho_min} m)",
                        "tighten the bounds so the contact spans stay apart")


def require_supported(robot: Robot, what: str = "mcdpr", cables: tuple[int, int] = (MIN_CABLES, MAX_CABLES)) -> Robot:
    """``robot`` if ``what`` (a command: "the planner", "the simulator", ...) can handle its cable
    count, ``cables`` = (least, most); else RobotFileError with the reason. The analysis, the
    simulator and the validation take MIN_CABLES (4: at least one degree of redundancy) to
    MAX_CABLES (8) cables with at most MAX_CABLES_PER_BASE (4) on a base (the per-base polytopes of
    ``analytic.aws_any``); so does the planner of one active base, the two-base planner takes exactly
    PLANNER_CABLES (4)."""
    q = robot.n_cables
    lo, hi = cables
    src = f"{robot.source}: " if robot.source else ""
    if not lo <= q <= hi:
        span = f"exactly {lo}" if lo == hi else f"{lo} to {hi}"
        why = ("one degree of redundancy for a 3-DoF platform" if lo == hi == PLANNER_CABLES else
               "at least one degree of redundancy for a 3-DoF platform, and the tested range of the analysis")
        raise RobotFileError(f"{src}cables: robot {robot.name!r} has {q} cables but {what} handles {span} ({why}); "
                             f"give {span} [[cables]] tables (other counts: only the library's generic "
                             "projection, mcdpr_sim.analytic.projection)")
    per_base = max(sum(c.base == b.name for c in robot.cables) for b in robot.bases)
    if per_base > MAX_CABLES_PER_BASE:
        raise RobotFileError(f"{src}cables: a base of robot {robot.name!r} carries {per_base} cables but {what} "
                             f"handles at most {MAX_CABLES_PER_BASE} per base; spread them over the bases")
    return robot


def load_robot(path: str | Path, *, supported: bool = True) -> Robot:
    """Load a robot description from a TOML file (SI units). Raises RobotFileError.

    supported : also ``require_supported`` (4 to 8 cables, at most 4 a base), as every command needs;
        False loads any valid robot (for the library's generic projection).
    """
    robot = load_toml(path, RobotFileError, "robot", "scenarios/robots/planar_fastkit.toml", robot_from_dict)
    return require_supported(robot) if supported else robot


def shipped_robot_names() -> list[str]:
    """Names of the robots shipped with the package (``scenarios/robots/<name>.toml``)."""
    return sorted(f.stem for f in ROBOTS_DIR.glob("*.toml"))


def resolve_robot(name_or_path: str | Path, *, supported: bool = True) -> Robot:
    """Load a robot from a ``.toml`` path (relative to the current directory) or a shipped
    robot's name (e.g. ``planar_fastkit``). Raises RobotFileError naming the known robots.
    ``supported``: see ``load_robot``."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.is_file():
        return load_robot(p, supported=supported)
    candidate = ROBOTS_DIR / f"{name_or_path}.toml"
    if candidate.is_file():
        return load_robot(candidate, supported=supported)
    if p.is_dir():
        return load_robot(p, supported=supported)       # raises: a folder, not a robot file
    raise RobotFileError(f"unknown robot {str(name_or_path)!r}; give a .toml path or one of: "
                         f"{', '.join(shipped_robot_names())}")


def default_robot() -> Robot:
    """The planar FASTKIT of the paper case (``scenarios/robots/planar_fastkit.toml``)."""
    return load_robot(ROBOTS_DIR / "planar_fastkit.toml")
