"""Validation cases: what is simulated, as plain frozen data with a stable hash.

A **static case** holds one configuration (rho, pose) of one robot braked in place
and ramps the required wrench along a ray w0 + s d from the platform's weight
wrench w0 = [0, m g, 0] (inside the AWS) past the analytic boundary. Its mode is
the controller's tension mode:

* ``"tipping"``: the distribution respects the cable limits and the base tipping
  half-spaces, so the controller reports the AWS facet it hits (slack, saturation,
  or a base's tipping face);
* ``"classic"``: cable limits only (tensions nearest tau_min), so a light base
  physically tips in MuJoCo.

Its ``cables`` is the simulator's cable model (``sim.SimOptions.cable_model``): ``"ideal"``
force sources (the analysis's idealisation) or ``"elastic"`` winch-driven elastic cables, whose
slack and saturation are physics (measured tension, winch torque) and whose platform can depart
from its reference when the cables lose authority (``static``). An elastic group draws the same
configurations and directions as the ideal group of its robot and mode (same seed), so that each
elastic case has an ideal twin.

A **trajectory case** runs a plan file (``planners.export``) of the default robot or, issue 17, of
six_cables and two_active (``TRAJECTORY_TASKS``: the task each robot plans).

Configurations are drawn with ``np.random.default_rng(seed)`` (``sample_static_cases``)
away from singular poses: the platform's corners stay 0.15 m off the exit lines, the
platform 0.25 m above the ground and 0.2 m below the lowest upper exit, and the weight
wrench must be inside the AWS by ``MIN_START_MARGIN``. Directions are uniform on the
unit sphere of (F_x, F_y, M_z / L) with L = ``MOMENT_ARM`` (0.15 m, the platform's
half width): d = (u_x, u_y, L u_z), so force and moment facets are both hit.

Each case's ``ramp_phase`` (``ramp_phases``: a golden-ratio sequence from the seed, evenly spread
over [0, 1)) places the predicted boundary at a different point within a simulation step, so that
the onset errors measure the agreement, not the step (``static.step_offset``).

``case_key`` hashes a case's inputs (its ramp phase included) with the code version
(``code_version``: the source of the analytic and simulation modules and of this package's case
runners), the robot file and the MuJoCo version: a cached result is reused only when all of them
are unchanged.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from mcdpr_sim import mjcf
from mcdpr_sim.analytic.aws import capacity_margin
from mcdpr_sim.robot import ROBOTS_DIR, Robot, load_robot

#: The robot of the quick campaign's plans, and the task each robot of the trajectory campaign plans
#: (``scenarios/tasks/``). Issue 17: six_cables (three cables a base: the planner's exact-facet maps,
#: the active-set distribution) on the paper task; two_active (both bases driven: ``planners.two_bases``)
#: on a left pick, since the paper task's grids are too fine for its two-base maps.
TRAJECTORY_ROBOT = "planar_fastkit"
TRAJECTORY_TASKS = {TRAJECTORY_ROBOT: "paper_pick_place.toml", "six_cables": "paper_pick_place.toml",
                    "two_active": "two_active_left_pick.toml"}
#: Robots whose plans the full campaign runs (the quick one: the default robot only).
TRAJECTORY_ROBOTS = tuple(TRAJECTORY_TASKS)

#: Robots of the static campaign, the modes run on each and the cable model (DESIGN.md: tipping
#: binds only on the light bases; the tension floor robot has tau_min = 5 N). A group is
#: (robot, mode) or (robot, mode, cables); cables defaults to "ideal". The elastic groups run the
#: cable facets (slack, saturation) with physical cables on four robots, tipping mode (the
#: controller's facets are the analysis's), paired with the ideal groups (module doc). The friction
#: groups (issue 13) hold the bases by friction alone (``mjcf`` "friction" holds): in classic mode
#: a base physically slides (a measured displacement) or tips; in tipping mode the distribution
#: keeps every base in its friction cone and reports the sliding facet. Three robots, mu_f 0.2-0.5.
#: six_cables (issue 17): three cables per base, the AWS of ``analytic.aws_any``, the active-set
#: distribution. two_active: the paper robot with both bases driven (issue 17).
GROUPS: tuple[tuple[str, ...], ...] = (
    ("planar_fastkit", "tipping"),
    ("tension_floor", "tipping"),
    ("light_bases", "tipping"),
    ("light_bases", "classic"),
    ("asymmetric", "tipping"),
    ("asymmetric", "classic"),
    ("planar_fastkit", "tipping", "elastic"),
    ("tension_floor", "tipping", "elastic"),
    ("light_bases", "tipping", "elastic"),
    ("asymmetric", "tipping", "elastic"),
    ("light_bases_friction", "classic"),
    ("light_bases_friction", "tipping"),
    ("asymmetric_friction", "classic"),
    ("wide_bases_friction", "classic"),
    ("wide_bases_friction", "tipping"),
    ("six_cables", "tipping"),
    ("six_cables", "classic"),
    ("two_active", "tipping"),
)
#: Cable models of a case (``sim.runner``'s).
CABLES = ("ideal", "elastic")
#: m, lever arm that scales the moment axis of the direction sphere.
MOMENT_ARM = 0.15
#: N (mixed N, N m), the weight wrench must be at least this far inside the AWS.
MIN_START_MARGIN = 1.0
#: m, corner clearance to the exit lines; m, platform height bounds (see module doc).
EXIT_CLEARANCE = 0.15
Y_MIN, TOP_CLEARANCE = 0.25, 0.2
PHI_MAX = 0.3                      # rad

_ROOT = Path(__file__).resolve().parents[2]
#: Modules whose source defines a case result (hashed into code_version).
_CODE = {"static": ("mcdpr_sim/*.py", "mcdpr_sim/robot/*.py", "mcdpr_sim/analytic/*.py", "mcdpr_sim/mjcf/*.py",
                    "mcdpr_sim/control/*.py", "mcdpr_sim/sim/*.py", "mcdpr_sim/validation/cases.py",
                    "mcdpr_sim/validation/static.py",
                    "mcdpr_sim/validation/margins.py", "planners/*.py"),
         "trajectory": ("mcdpr_sim/validation/trajectory.py",)}


@lru_cache(maxsize=None)
def robot_named(name: str) -> Robot:
    """The robot ``scenarios/robots/<name>.toml`` (cached per process)."""
    return load_robot(ROBOTS_DIR / f"{name}.toml")


@lru_cache(maxsize=None)
def code_version(kind: str = "static") -> str:
    """SHA-256 (first 16 hex) of the source that computes a case result of this kind, and the MuJoCo version."""
    h = hashlib.sha256(mujoco.__version__.encode())
    for pattern in _CODE["static"] + (_CODE["trajectory"] if kind == "trajectory" else ()):
        for p in sorted(_ROOT.glob(pattern)):
            h.update(p.relative_to(_ROOT).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class StaticCase:
    """One static boundary case (module doc). rho (p,) m, pose (3,) m, m, rad, direction (3,)
    N, N, N m per unit of s; ramp_phase in [0, 1): where within a simulation step the ramp reaches
    the predicted boundary (``static.step_offset``; 0.5, half a step after one, was every case's
    before ``ramp_phases``). ``name`` is readable and unique within a campaign."""

    robot: str
    mode: str
    seed: int
    config: int
    rho: tuple[float, ...]
    pose: tuple[float, float, float]
    direction: tuple[float, float, float]
    direction_index: int = 0
    cables: str = "ideal"
    ramp_phase: float = 0.5
    kind: str = "static"

    @property
    def name(self) -> str:
        model = "" if self.cables == "ideal" else f"/{self.cables}"
        return f"{self.robot}/{self.mode}{model}/s{self.seed}c{self.config}d{self.direction_index}"


@dataclass(frozen=True)
class TrajectoryCase:
    """One plan run: the plan file, its SHA-256, the robot's name, a label and whether the
    planner's margins say events are expected (a plan outside the feasible time set)."""

    plan_path: str
    plan_sha256: str
    robot: str
    label: str
    expect_events: bool
    kind: str = "trajectory"

    @property
    def name(self) -> str:
        return f"{self.robot}/plan/{self.label}"


def case_dict(case) -> dict:
    """Plain-data form of a case (JSON)."""
    return json.loads(json.dumps(asdict(case)))


def case_key(case) -> str:
    """Hash (24 hex) of the case's inputs, its robot file and the code version."""
    d = case_dict(case)
    if case.kind == "trajectory":
        d.pop("plan_path")                     # the plan's content (sha) matters, not where it lies
    robot_file = (ROBOTS_DIR / f"{case.robot}.toml").read_bytes()
    blob = json.dumps(d, sort_keys=True).encode() + hashlib.sha256(robot_file).digest() + code_version(case.kind).encode()
    return hashlib.sha256(blob).hexdigest()[:24]


def weight_wrench(robot: Robot) -> np.ndarray:
    """w0 = [0, m g, 0] (N, N, N m): the wrench the cables exert to hold the platform still."""
    return np.array([0.0, robot.platform.mass * robot.gravity, 0.0])


def _exit_x(robot: Robot, rho: np.ndarray) -> list[np.ndarray]:
    return [rho[j] + np.array([e[0] for e in b.exits.values()]) for j, b in enumerate(robot.bases)]


def sample_configuration(robot: Robot, rng: np.random.Generator, max_tries: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """One configuration (rho (p,), pose (3,)) away from singular poses (module doc)."""
    att = np.array(list(robot.platform.attachments.values()))
    half_w = float(np.abs(att[:, 0]).max())
    for _ in range(max_tries):
        rho = np.array([rng.uniform(b.rho_min, b.rho_max) if b.is_active else b.rho for b in robot.bases])
        ex = _exit_x(robot, rho)
        order = np.argsort(rho)
        x_lo = ex[order[0]].max() + EXIT_CLEARANCE + half_w
        x_hi = ex[order[-1]].min() - EXIT_CLEARANCE - half_w
        y_top = min(max(e[1] for e in b.exits.values()) for b in robot.bases) - TOP_CLEARANCE
        if x_hi <= x_lo or y_top <= Y_MIN:
            continue
        pose = np.array([rng.uniform(x_lo, x_hi), rng.uniform(Y_MIN, y_top), rng.uniform(-PHI_MAX, PHI_MAX)])
        try:
            mjcf.validate_configuration(robot, rho, pose)
        except mjcf.ModelBuildError:
            continue
        mu = capacity_margin(robot, rho, pose, weight_wrench(robot), tipping=True).mu
        if float(mu) >= MIN_START_MARGIN:
            return rho, pose
    raise RuntimeError(f"{robot.name}: no configuration with the weight inside the AWS in {max_tries} draws; "
                       "check the robot file (platform mass vs tension limits)")


def sample_direction(rng: np.random.Generator) -> np.ndarray:
    """d = (u_x, u_y, L u_z), u uniform on the unit sphere (module doc)."""
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    return np.array([u[0], u[1], MOMENT_ARM * u[2]])


#: Stream of the phase draw (``ramp_phases``), apart from the configurations' and directions'.
PHASE_STREAM = 1
#: The golden ratio's fractional part: the phases n * GOLDEN mod 1 stay evenly spread for every n.
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def ramp_phases(seed: int, n: int) -> list[float]:
    """n ramp phases in [0, 1) of a group (``StaticCase.ramp_phase``): u + k GOLDEN mod 1 for case k,
    u drawn from the seed. Evenly spread (the first n leave no gap wider than 1.9 / n on the
    circle, n < 2000), so the boundaries fall all over the step; the first n of a longer group are
    the same (a campaign grown in configurations keeps its cached cases)."""
    u = float(np.random.default_rng([seed, PHASE_STREAM]).random())
    return [(u + k * GOLDEN) % 1.0 for k in range(n)]


def sample_static_cases(robot_name: str, mode: str, seed: int, n_configs: int, n_directions: int,
                        cables: str = "ideal") -> list[StaticCase]:
    """n_configs x n_directions seeded cases of one robot, mode and cable model (deterministic in
    the seed; the cable model does not change the draw, so an elastic case has its ideal twin's
    configuration, direction and ramp phase)."""
    robot = robot_named(robot_name)
    rng = np.random.default_rng(seed)
    phases = ramp_phases(seed, n_configs * n_directions)
    out = []
    for c in range(n_configs):
        rho, pose = sample_configuration(robot, rng)
        for i in range(n_directions):
            d = sample_direction(rng)
            out.append(StaticCase(robot_name, mode, seed, c, tuple(map(float, rho)), tuple(map(float, pose)),
                                  tuple(map(float, d)), i, cables, phases[c * n_directions + i]))
    return out


def group_parts(group) -> tuple[str, str, str]:
    """(robot, mode, cables) of a GROUPS entry ((robot, mode) means ideal cables); ValueError otherwise."""
    g = tuple(group)
    if len(g) not in (2, 3) or not all(isinstance(x, str) for x in g):
        raise ValueError(f"a campaign group is (robot, mode) or (robot, mode, cables), got {group!r}")
    robot, mode, cables = g if len(g) == 3 else (*g, "ideal")
    if cables not in CABLES:
        raise ValueError(f"group {group!r}: unknown cable model {cables!r}; use one of {', '.join(CABLES)}")
    return robot, mode, cables


def group_seed_offsets(groups) -> list[int]:
    """Seed offset of each group: its index, except that a group whose (robot, mode) an earlier
    group already has takes that group's offset (the same draws: an elastic case's ideal twin)."""
    first: dict[tuple[str, str], int] = {}
    out = []
    for g, group in enumerate(groups):
        robot, mode, _ = group_parts(group)
        out.append(first.setdefault((robot, mode), g))
    return out
