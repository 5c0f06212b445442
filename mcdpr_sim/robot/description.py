"""Robot description: frozen dataclasses loaded from TOML (SI units).

Paper frame (Rasheed et al. 2018): x horizontal, y up, moments about z,
counter-clockwise positive. Every base-local point is given relative to the base
reference point, which lies on the ground at x = rho_j (the base position).
Every platform-local point is given in the platform frame, origin at the
platform reference point P.

Cable order is the order of the ``[[cables]]`` tables; the default robot lists
base 1's cables first, then base 2's (tau11, tau21, tau12, tau22 in the paper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.shipped import ROBOTS_DIR
from mcdpr_sim.robot.tomlfile import check_keys, checked_number, load_toml

ROLES = ("passive", "active")
# Keys each table of a robot file may hold (exits and attachments tables are named by the user).
ROBOT_KEYS = ("name", "gravity", "platform", "bases", "cables")
PLATFORM_KEYS = ("mass", "inertia", "attachments")
BASE_KEYS = ("name", "role", "mass", "cog", "contacts", "exits", "rho", "rho_min", "rho_max", "rho_dot_max")
CABLE_KEYS = ("name", "base", "exit", "attachment", "tau_min", "tau_max", "speed_max")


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

    @property
    def is_active(self) -> bool:
        return self.role == "active"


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
    """A planar MCDPR: bases, platform, cables, gravity (m/s^2, acts along -y)."""

    name: str
    gravity: float
    bases: tuple[Base, ...]
    platform: Platform
    cables: tuple[Cable, ...]
    source: str = field(default="", compare=False)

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
    def active_base(self) -> int | None:
        """Index of the (single) active base, or None when all are passive."""
        idx = [j for j, b in enumerate(self.bases) if b.is_active]
        return idx[0] if idx else None

    def default_rho(self) -> np.ndarray:
        """Base positions (p,) in m from the file (``rho`` of each base)."""
        return np.array([b.rho for b in self.bases], dtype=float)


@dataclass(frozen=True)
class RobotArrays:
    """Robot constants as arrays, shapes in brackets (q cables, p bases).

    exit_local [q, 2] m (base-local), attach_local [q, 2] m (platform frame),
    cable_base [q] int, tau_min/tau_max [q] N, speed_max [q] m/s,
    base_mass [p] kg, cog_local [p, 2] m, contact_x [p, 2] m (leftmost, rightmost
    ground contact, base-local), rho_dot_max [p] m/s, rho_min/rho_max [p] m.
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
    v = _get(table, key, where)
    if not isinstance(v, str):
        raise _fail(f"{where}.{key}", f"expected a name, got {v!r}", f"write {key} = \"...\" (a quoted string)")
    return v


def _number(table: dict, key: str, where: str, *, minimum: float | None = None,
            strictly: bool = False, default: float | None = None) -> float:
    name = f"{where}.{key}" if where else key
    if key not in table and default is not None:
        return float(default)
    return checked_number(_get(table, key, where), name, RobotFileError, minimum=minimum, strictly=strictly)


def _point(v: Any, name: str) -> tuple[float, float]:
    if (not isinstance(v, (list, tuple)) or len(v) != 2
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)):
        raise _fail(name, f"expected a point [x, y] in m, got {v!r}", "write two numbers, e.g. [0.35, 2.0]")
    return (float(v[0]), float(v[1]))


def _points_table(v: Any, name: str) -> dict[str, tuple[float, float]]:
    if not isinstance(v, dict) or not v:
        raise _fail(name, "expected a table of named points", "write e.g. { upper = [0.35, 2.0] }")
    return {k: _point(p, f"{name}.{k}") for k, p in v.items()}


def _parse_base(t: dict, where: str) -> Base:
    check_keys(t, BASE_KEYS, where, RobotFileError)
    name = _name(t, "name", where)
    role = _name(t, "role", where)
    if role not in ROLES:
        raise _fail(f"{where}.role", f"unknown role {role!r}", f"use one of {ROLES}")
    mass = _number(t, "mass", where, minimum=0.0, strictly=True)
    contacts_raw = _get(t, "contacts", where)
    if not isinstance(contacts_raw, list) or len(contacts_raw) < 2:
        raise _fail(f"{where}.contacts", "need at least two ground contact points",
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
    if not (min(xs) <= cog[0] <= max(xs)):
        raise _fail(f"{where}.cog", f"x = {cog[0]} lies outside the support [{min(xs)}, {max(xs)}], "
                    "the base tips under its own weight", "move the centre of gravity between the contacts")
    exits = _points_table(_get(t, "exits", where), f"{where}.exits")
    rho = _number(t, "rho", where)
    passive = role == "passive"
    rho_min = _number(t, "rho_min", where, default=rho if passive else None)
    rho_max = _number(t, "rho_max", where, default=rho if passive else None)
    rho_dot_max = _number(t, "rho_dot_max", where, minimum=0.0, default=0.0 if passive else None)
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
    return Base(name=name, role=role, mass=mass, cog=cog, contacts=contacts, exits=exits,
                rho=rho, rho_min=rho_min, rho_max=rho_max, rho_dot_max=rho_dot_max)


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
    tau_min = _number(t, "tau_min", where, minimum=0.0)
    tau_max = _number(t, "tau_max", where, minimum=0.0, strictly=True)
    if tau_min > tau_max:
        raise _fail(f"{where}.tau_min", f"tau_min = {tau_min} N > tau_max = {tau_max} N",
                    "a cable needs tau_min <= tau_max")
    speed = _number(t, "speed_max", where, minimum=0.0, strictly=True)
    return Cable(name=name, base=base, exit=ex, attachment=att, tau_min=tau_min, tau_max=tau_max, speed_max=speed)


def _unique(names: list[str], where: str) -> None:
    seen = set()
    for i, n in enumerate(names):
        if n in seen:
            raise _fail(f"{where}[{i}].name", f"duplicate name {n!r}", "give every entry its own name")
        seen.add(n)


def robot_from_dict(data: dict, source: str = "") -> Robot:
    """Build and validate a Robot from a parsed TOML table (see ``load_robot``)."""
    check_keys(data, ROBOT_KEYS, "", RobotFileError)
    name = str(data.get("name", Path(source).stem if source else "robot"))
    gravity = _number(data, "gravity", "", minimum=0.0, strictly=True, default=9.81)
    pt = check_keys(_get(data, "platform", ""), PLATFORM_KEYS, "platform", RobotFileError)
    platform = Platform(
        mass=_number(pt, "mass", "platform", minimum=0.0, strictly=True),
        inertia=_number(pt, "inertia", "platform", minimum=0.0, strictly=True, default=0.01),
        attachments=_points_table(_get(pt, "attachments", "platform"), "platform.attachments"),
    )
    braw = _get(data, "bases", "")
    if not isinstance(braw, list) or not braw:
        raise _fail("bases", "no [[bases]] tables", "add at least one [[bases]] table")
    bases = tuple(_parse_base(b, f"bases[{j}]") for j, b in enumerate(braw))
    _unique([b.name for b in bases], "bases")
    if sum(b.is_active for b in bases) > 1:
        raise _fail("bases", "more than one active base", "this model has one degree of kinematic redundancy: "
                    "make all bases but one passive")
    craw = _get(data, "cables", "")
    if not isinstance(craw, list) or not craw:
        raise _fail("cables", "no [[cables]] tables", "add one [[cables]] table per cable")
    bmap = {b.name: b for b in bases}
    cables = tuple(_parse_cable(c, f"cables[{i}]", bmap, platform) for i, c in enumerate(craw))
    _unique([c.name for c in cables], "cables")
    for b in bases:
        if not any(c.base == b.name for c in cables):
            raise _fail("cables", f"base {b.name!r} carries no cable", f"add a cable with base = '{b.name}'")
    if len(cables) < 3:
        raise _fail("cables", f"{len(cables)} cables cannot hold a 3-DoF platform",
                    "a planar platform needs at least 3 cables (4 for one degree of redundancy)")
    # Bases must not overlap along x at their own positions (support intervals).
    spans = sorted((b.rho + min(x for x, _ in b.contacts), b.rho + max(x for x, _ in b.contacts), b.name)
                   for b in bases)
    for (l0, r0, n0), (l1, r1, n1) in zip(spans, spans[1:]):
        if l1 < r0:
            raise _fail("bases", f"bases {n0!r} and {n1!r} overlap at their positions rho",
                        "move them apart (rho) so their contact spans do not intersect")
    return Robot(name=name, gravity=gravity, bases=bases, platform=platform, cables=cables, source=source)


def load_robot(path: str | Path) -> Robot:
    """Load a robot description from a TOML file (SI units). Raises RobotFileError."""
    return load_toml(path, RobotFileError, "robot", "scenarios/robots/planar_fastkit.toml", robot_from_dict)


def shipped_robot_names() -> list[str]:
    """Names of the robots shipped with the package (``scenarios/robots/<name>.toml``)."""
    return sorted(f.stem for f in ROBOTS_DIR.glob("*.toml"))


def resolve_robot(name_or_path: str | Path) -> Robot:
    """Load a robot from a ``.toml`` path (relative to the current directory) or a shipped
    robot's name (e.g. ``planar_fastkit``). Raises RobotFileError naming the known robots."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.is_file():
        return load_robot(p)
    candidate = ROBOTS_DIR / f"{name_or_path}.toml"
    if candidate.is_file():
        return load_robot(candidate)
    raise RobotFileError(f"unknown robot {str(name_or_path)!r}; give a .toml path or one of: "
                         f"{', '.join(shipped_robot_names())}")


def default_robot() -> Robot:
    """The planar FASTKIT of the paper case (``scenarios/robots/planar_fastkit.toml``)."""
    return load_robot(ROBOTS_DIR / "planar_fastkit.toml")
