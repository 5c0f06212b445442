"""Model-mismatch study: how much predicted margin a robot needs when its model is a few per cent off.

The analysis (margins, boundary s*) and the controller use the NOMINAL robot (its file); the MuJoCo
plant is a PERTURBED robot (masses, centres of gravity, contact points, friction, cable stiffness,
winch torque limits drawn from the distributions of a study file, seeded). The study reports, per
event type, the probability of an event against the predicted margin (a calibration curve with
Clopper-Pearson bands) and the margin needed for a chosen risk.

Case design (``MismatchCase``; one simulation per case, every case an independent draw)
--------------------------------------------------------------------------------------
A case is a robot, a configuration (rho, pose) and a wrench direction d drawn as the static
campaign draws them (``cases.sample_configuration``, ``cases.sample_direction``: away from singular
poses, the platform's weight w0 inside the AWS by >= 1 N), an evaluation fraction f drawn uniformly in
the study's ``fractions`` [f_lo, f_hi] (default [0.8, 1.0]) and one perturbed robot (the plant).

* Prediction (nominal robot, tipping mode, analytic: never reads the simulation): the exit s* of
  the ray w0 + s d from the AWS with tipping (``static.predict_tipping_mode``) and the evaluated
  wrench w_f = w0 + f s* d, which the nominal analysis calls safe (f <= 1). Its **predicted
  margin** is the nominal capacity margin mu(w_f) (N; ``analytic.aws.capacity_margin``: signed
  distance of w_f to the AWS facets with unit normals in (F_x, F_y, M_z), paper Eq. 23);
  ``ray_margin`` = 1 - f (the ray's remaining share of s*) is kept beside it. mu is the margin of
  the best tension distribution, not of the one the controller applies, so each event type also
  gets the margin the nominal controller's own distribution keeps (``distribution_margins``, the
  least along the program's path s in [0, f s*]): ``tipping_reserve`` (the share of its
  cable-free static load that a base's unloading foot keeps; the distribution aims for 5 %,
  ``control.tension.TIPPING_MARGIN``), ``slack_N`` (tau - tau_min of the cables it holds above
  their floor) and ``saturation_N`` (tau_max - tau). ``TYPE_MARGIN`` says which margin each type
  is calibrated against; every type is also calibrated against mu (``vs_mu``) and 1 - f (``vs_ray``).
* Simulation (``simulate_plant``): the controller (tension distribution, tipping mode, PD hold) is
  the nominal robot's, the MuJoCo model the plant's: the bases braked, the wrench ramped from w0 (held
  0.1 s) fast to (f_lo - 0.05) s* in 0.3 s, then at the static campaign's slow rate (0.32 s* per s)
  to f s*, then HELD at w_f for ``T_EVAL`` = 0.3 s (a base past its tipping point has lifted a foot
  by then: the detector needs 0.2 mm, ~0.1-0.2 s).
* **Event**: the run has an event of a controller cause (``static.CONTROLLER_CAUSES``: tipping,
  slack, saturation, infeasible; ``sim.events``: physics for tipping and for elastic cables'
  slack and saturation, the nominal controller's own infeasibility at the measured state) with an
  onset after the elastic start-up (``static.T_STARTUP``), anywhere on the way to w_f or while it
  is held. Its **type** is the first such event's cause; ``onset_s_rel`` is the ramp's s at the
  onset over s*. "Event of type k" is "the first event is of type k": the types partition "any
  event". A run stopped by an instability is left out of the statistics (counted as "unstable").

So each case answers "the nominal analysis says w_f is safe by mu(w_f); held on the perturbed robot,
does anything happen?". An event at f < 1 is a margin the model mismatch ate. The fraction is drawn
per case (not read off one ramp at several levels) so that the Bernoulli samples of a calibration
bin are independent, as its binomial confidence band assumes.

What a perturbation does in the plant (``perturb_robot``; ``PERTURB_FIELDS``): ``base_mass``,
``cog_x``, ``cog_y`` per base; ``contact_x`` per contact point; ``friction`` per base that has one
(others ignore it); ``axial_stiffness`` (EA) and ``torque_max`` (the winch motor's torque limit,
a factor on the nominal one) per cable, elastic cables only. Known limitation: the winch loop
(``control.winch.WinchController``) reads its constants from the model it drives, so it knows the
plant's EA and torque limit; the stiffness draw changes the cable dynamics and stretch, not the
loop's compensation.

Statistics (``validation.calibration``): bins of equal count over the predicted margin; per bin the
event rate k / n and its two-sided Clopper-Pearson band at ``confidence`` (0.95); "monotone within
band" (``monotone_within_band``): a non-increasing curve fits in every bin's band. The margin for
risk r is the smallest predicted margin m such that among the cases with margin >= m the one-sided
upper Clopper-Pearson bound of the event rate is <= r (None: none shows it; with no event a 95 %
bound needs n >= 299 cases for 1 %).

Cost (measured 2026-12-15 on this machine, 2 cores shared with other work; the report's "Cost" line
gives each run's): a case is 1.1-1.9 s of simulated time (1.17 s on average) and 0.11-0.17 s of CPU
once numba's kernels are cached. The default study (``scenarios/studies/default.toml``, 2 robots x 12
draws) takes 10 s on 2 workers (23 s in a fresh tree, where every worker compiles the kernels). The
large study (``scenarios/studies/large.toml``, 2 robots x 1000 draws, elastic cables): 2,000 cases,
all simulated, none crashed or unstable, in 121-190 s wall on a 2-worker LocalCluster (three runs:
121, 143, 190 s; 10.7-16.8 cases/s; 0.11-0.17 s CPU per case), so a 40,000-case study is about
40-65 min on these 2 cores. Its result: the curves of every type are monotone within their 95 %
bands; for 1 % risk (95 % upper bound) a base needs a tipping reserve >= 0.051 of its foot load
(367 cases above, no event; at the distribution's own 5 % target 3.2 % of 1,088 cases tip) and the
cables held above their floor >= 1.29 N (422 cases above, no event); no capacity-margin threshold
shows 1 %: 2.5 % of the cases with mu in [2.0, 6.6] N have an event.

Files: ``run_study(path, out_dir)`` writes ``cases/<key>.json`` (the campaign cache,
``campaign.run_cases``: restartable, any engine it offers), ``summary.json``, ``report.md``,
``calibration.png``, ``calibration_mu.png``, ``calibration_by_robot.png``, ``onsets.png`` under
``out_dir`` (default ``renders/study``; ``study_report``). Command line: ``add_study_parser``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcdpr_sim import jsonio
from mcdpr_sim.robot import ROBOTS_DIR, Robot, robot_from_dict
from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.tomlfile import (
    check_keys,
    checked_name,
    checked_number,
    load_toml,
    short_repr,
)

from . import kinds
from .calibration import (
    calibration,
    margin_for_risk,
    monotone_within_band,
)
from .cases import (
    case_dict,
    robot_named,
    sample_configuration,
    sample_direction,
    weight_wrench,
)
from .commands import QUICK_DRAWS, add_study_parser, run_alone
from .commands import STUDY_OUT as DEFAULT_OUT

KIND = "mismatch"
#: The modules whose source computes a mismatch result (hashed into a case's ``code``).
CODE_FILES = ("mcdpr_sim/validation/study.py", "mcdpr_sim/validation/kinds.py")
#: Normal draws are truncated at this many standard deviations (redrawn beyond): what bounds a
#: normal perturbation, so that a mass drawn with rel_sd < 1 / TRUNC_SD stays positive.
TRUNC_SD = 4.0
#: Ramp (units of s*, and s): fast to (f_lo - FAST_BELOW) s* in T_FAST, then at SLOW_RATE s* per s to
#: f s* (``static``'s slow phase: (1.06 - 0.90) s* in 0.5 s), then held T_EVAL.
T_HOLD, T_FAST, FAST_BELOW, SLOW_RATE, T_EVAL = 0.1, 0.3, 0.05, 0.32, 0.3
#: Event types of the report, in order ("any": any of them).
EVENT_TYPES = ("tipping", "slack", "saturation", "infeasible")
CABLES = ("ideal", "elastic")


class StudyFileError(InputError):
    """A study file is malformed or asks for impossible perturbations; names the field and the fix."""


# --------------------------------------------------------------------------- study file

STUDY_KEYS = ("name", "seed", "draws", "fractions", "bins", "risk", "confidence", "robots", "perturb")
ROBOT_KEYS = ("name", "cables", "draws")
#: Perturbed quantities: field -> (what, unit, strictly positive, applies to).
PERTURB_FIELDS = {
    "base_mass": ("a base mass", "kg", True, "base"),
    "cog_x": ("a base's centre of gravity x", "m", False, "base"),
    "cog_y": ("a base's centre of gravity height", "m", False, "base"),
    "contact_x": ("a contact point's x", "m", False, "contact"),
    "friction": ("a base's friction coefficient", "", True, "friction base"),
    "axial_stiffness": ("a cable's stiffness EA", "N", True, "elastic cable"),
    "torque_max": ("a winch's torque limit", "N m", True, "elastic cable"),
}
DIST_KEYS = ("dist", "rel_sd", "sd", "rel", "lo", "hi")
DISTS = ("normal", "uniform")


@dataclass(frozen=True)
class Dist:
    """A perturbation: ``normal`` (``rel_sd``: value (1 + rel_sd z); ``sd``: value + sd z, SI units;
    z standard normal truncated at +-TRUNC_SD) or ``uniform`` (``rel``: value (1 + rel u), u in
    [-1, 1]; ``lo``, ``hi``: value + U(lo, hi), SI units)."""

    dist: str
    scale: float          # rel_sd, sd or rel
    relative: bool
    lo: float = 0.0
    hi: float = 0.0

    def extremes(self, value: float) -> tuple[float, float]:
        """Smallest and largest value a draw can give from ``value``."""
        if self.dist == "normal":
            d = TRUNC_SD * self.scale * (abs(value) if self.relative else 1.0)
            return value - d, value + d
        if self.relative:
            d = self.scale * abs(value)
            return value - d, value + d
        return value + self.lo, value + self.hi

    def draw(self, value: float, rng: np.random.Generator) -> float:
        if self.dist == "normal":
            z = rng.standard_normal()
            while abs(z) > TRUNC_SD:
                z = rng.standard_normal()
            return float(value * (1.0 + self.scale * z) if self.relative else value + self.scale * z)
        if self.relative:
            return float(value * (1.0 + self.scale * rng.uniform(-1.0, 1.0)))
        return float(value + rng.uniform(self.lo, self.hi))

    def describe(self) -> str:
        if self.dist == "normal":
            return f"normal, {'rel_sd' if self.relative else 'sd'} = {self.scale:g}"
        return f"uniform, rel = {self.scale:g}" if self.relative else f"uniform, [{self.lo:g}, {self.hi:g}]"


@dataclass(frozen=True)
class RobotEntry:
    name: str
    cables: str
    draws: int


@dataclass(frozen=True)
class Study:
    """A parsed study file (``load_study``); ``perturb``: field -> Dist (``PERTURB_FIELDS``)."""

    name: str
    seed: int
    robots: tuple[RobotEntry, ...]
    fractions: tuple[float, float]
    perturb: tuple[tuple[str, Dist], ...]
    bins: int = 8
    risk: float = 0.01
    confidence: float = 0.95
    source: str = ""

    @property
    def n_cases(self) -> int:
        return sum(r.draws for r in self.robots)


def _fail(name: str, problem: str, fix: str) -> StudyFileError:
    return StudyFileError(f"{name}: {problem}; {fix}")


def _int(v, name: str, minimum: int, maximum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(name, f"expected a whole number, got {short_repr(v)}", f"write an integer >= {minimum}")
    if not minimum <= v <= maximum:
        raise _fail(name, f"{v} is outside [{minimum}, {maximum}]", f"use a value in [{minimum}, {maximum}]")
    return v


def _dist(v, where: str) -> Dist:
    t = check_keys(v, DIST_KEYS, where, StudyFileError)
    if "dist" not in t:
        raise _fail(f"{where}.dist", "missing", "add dist = \"normal\" or \"uniform\" (e.g. {dist = \"normal\", "
                    "rel_sd = 0.03}})")
    d = checked_name(t["dist"], f"{where}.dist", StudyFileError)
    if d not in DISTS:
        raise _fail(f"{where}.dist", f"unknown distribution {d!r}", f"use one of {', '.join(DISTS)}")
    given = [k for k in ("rel_sd", "sd", "rel", "lo", "hi") if k in t]
    allowed = {"normal": (("rel_sd",), ("sd",)), "uniform": (("rel",), ("lo", "hi"))}[d]
    if tuple(given) not in allowed:
        forms = " or ".join("{" + ", ".join(f"{k} = ..." for k in a) + "}" for a in allowed)
        raise _fail(where, f"a {d} distribution takes {forms}, got {', '.join(given) or 'no scale'}",
                    "give exactly one of them (SI units for sd, lo, hi)")
    num = lambda k: checked_number(t[k], f"{where}.{k}", StudyFileError, minimum=0.0, maximum=1e6)
    if d == "normal":
        return Dist(d, num(given[0]), given[0] == "rel_sd")
    if given == ["rel"]:
        return Dist(d, num("rel"), True)
    lo = checked_number(t["lo"], f"{where}.lo", StudyFileError, maximum=1e6)
    hi = checked_number(t["hi"], f"{where}.hi", StudyFileError, maximum=1e6)
    if lo > hi:
        raise _fail(f"{where}.lo", f"lo = {lo:g} > hi = {hi:g}", "give lo <= hi (offsets in SI units)")
    return Dist(d, 0.0, False, lo, hi)


def _robot_entry(v, where: str, default_draws: int) -> RobotEntry:
    t = check_keys(v, ROBOT_KEYS, where, StudyFileError)
    if "name" not in t:
        raise _fail(f"{where}.name", "missing", "add name = \"light_bases\" (a robot of scenarios/robots)")
    name = checked_name(t["name"], f"{where}.name", StudyFileError)
    known = sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))
    if name not in known:
        raise _fail(f"{where}.name", f"unknown robot {name!r}", f"use one of {', '.join(known)}")
    cables = checked_name(t.get("cables", "ideal"), f"{where}.cables", StudyFileError)
    if cables not in CABLES:
        raise _fail(f"{where}.cables", f"unknown cable model {cables!r}", f"use one of {', '.join(CABLES)}")
    draws = _int(t.get("draws", default_draws), f"{where}.draws", 1, 1_000_000)
    return RobotEntry(name, cables, draws)


def _check_possible(field: str, dist: Dist, robots: list[Robot], where: str, perturb: dict) -> None:
    """StudyFileError unless every draw of ``field`` keeps the robots physical (module doc)."""
    what, unit, positive, _ = PERTURB_FIELDS[field]
    lo0 = dist.extremes(1.0)[0] if dist.relative else None
    for r in robots:
        if field == "base_mass":
            values = [b.mass for b in r.bases]
        elif field == "friction":
            values = [b.friction for b in r.bases if b.friction is not None]
        elif field == "cog_y":
            values = [b.cog[1] for b in r.bases]
        elif field in ("axial_stiffness", "torque_max"):
            values = [getattr(p, field) for p in r.winch_params()]    # the winch values the draw starts from
        else:
            values = []
        for v in values:
            low = dist.extremes(v)[0]
            if (positive and low <= 0.0) or (field == "cog_y" and low < 0.0):
                bound = "> 0" if positive else ">= 0"
                how = (f"a factor down to {lo0:.3g}" if lo0 is not None else f"{v:g} {unit} down to {low:.3g} {unit}")
                raise _fail(where, f"{dist.describe()} can make {what} of robot {r.name!r} {'negative' if low < 0 else 'zero'} "
                            f"({how}{f'; normal draws reach +-{TRUNC_SD:g} sd' if dist.dist == 'normal' else ''})",
                            f"use a narrower distribution (the value must stay {bound})")
    if field in ("cog_x", "contact_x"):
        reach = sum(max(abs(x) for x in perturb[f].extremes(0.0)) for f in ("cog_x", "contact_x") if f in perturb
                    if not perturb[f].relative)
        for r in robots:
            for b in r.bases:
                xs = [c[0] for c in b.contacts]
                room = min(b.cog[0] - min(xs), max(xs) - b.cog[0])
                rel = sum(perturb[f].extremes(1.0)[1] - 1.0 for f in ("cog_x", "contact_x")
                          if f in perturb and perturb[f].relative) * max(abs(x) for x in xs + [b.cog[0]])
                if reach + rel >= room:
                    raise _fail(where, f"{dist.describe()} can move the centre of gravity of base {b.name!r} of robot "
                                f"{r.name!r} out of its support ({reach + rel:.3g} m of cog and contact offsets "
                                f"against {room:.3g} m of room)", "use a narrower distribution")


def study_from_dict(data: dict, source: str = "") -> Study:
    """Build and check a Study from a parsed TOML table (``load_study``)."""
    check_keys(data, STUDY_KEYS, "", StudyFileError)
    name = checked_name(data.get("name", Path(source).stem or "study"), "name", StudyFileError)
    seed = _int(data.get("seed", 0), "seed", 0, 2**63 - 1)
    draws = _int(data.get("draws", 10), "draws", 1, 1_000_000)
    if "robots" not in data:
        raise _fail("robots", "missing", "add one [[robots]] table per robot (name = \"light_bases\")")
    rl = data["robots"]
    if not isinstance(rl, list) or not rl:
        raise _fail("robots", f"expected an array of [[robots]] tables, got {short_repr(rl)}",
                    "write one [[robots]] table per robot")
    robots = tuple(_robot_entry(v, f"robots[{i}]", draws) for i, v in enumerate(rl))
    fr = data.get("fractions", [0.8, 1.0])
    if (not isinstance(fr, list) or len(fr) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in fr)):
        raise _fail("fractions", f"expected [f_lo, f_hi], got {short_repr(fr)}", "write e.g. fractions = [0.8, 1.0]")
    f_lo, f_hi = (checked_number(x, f"fractions[{i}]", StudyFileError) for i, x in enumerate(fr))
    if not (FAST_BELOW < f_lo < f_hi <= 1.0):
        raise _fail("fractions", f"[{f_lo:g}, {f_hi:g}] is not within ({FAST_BELOW:g}, 1] with f_lo < f_hi",
                    "evaluate nominally safe wrenches: fractions of s* with f_lo < f_hi <= 1, e.g. [0.8, 1.0]")
    bins = _int(data.get("bins", 8), "bins", 1, 100)
    risk = checked_number(data.get("risk", 0.01), "risk", StudyFileError, minimum=0.0, strictly=True, maximum=0.5)
    conf = checked_number(data.get("confidence", 0.95), "confidence", StudyFileError, minimum=0.5, maximum=0.9999)
    pt = check_keys(data.get("perturb", {}), tuple(PERTURB_FIELDS), "perturb", StudyFileError)
    perturb = {k: _dist(v, f"perturb.{k}") for k, v in pt.items()}
    nominal = [robot_named(r.name) for r in robots]
    for k, d in perturb.items():
        _check_possible(k, d, nominal, f"perturb.{k}", perturb)
    return Study(name=name, seed=seed, robots=robots, fractions=(f_lo, f_hi),
                 perturb=tuple(sorted(perturb.items())), bins=bins, risk=risk, confidence=conf, source=source)


def load_study(path) -> Study:
    """Load a study file (TOML). Raises StudyFileError, one line naming the field and the fix."""
    return load_toml(path, StudyFileError, "study", "scenarios/studies/default.toml", study_from_dict)


# --------------------------------------------------------------------------- robots as data


def robot_to_dict(robot: Robot) -> dict:
    """The robot as the plain table ``robot_from_dict`` reads (a robot file's content, SI units)."""
    def base(b):
        d = {"name": b.name, "role": b.role, "mass": b.mass, "cog": list(b.cog),
             "contacts": [list(c) for c in b.contacts], "exits": {k: list(v) for k, v in b.exits.items()},
             "rho": b.rho, "rho_min": b.rho_min, "rho_max": b.rho_max, "rho_dot_max": b.rho_dot_max}
        if b.friction is not None:
            d["friction"] = b.friction
        if b.is_active:
            for key in ("accel_max", "drive_force_max"):
                if math.isfinite(getattr(b, key)):
                    d[key] = getattr(b, key)
        return d

    cables = []
    for i, c in enumerate(robot.cables):
        d = {"name": c.name, "base": c.base, "exit": c.exit, "attachment": c.attachment,
             "tau_min": c.tau_min, "tau_max": c.tau_max, "speed_max": c.speed_max}
        if robot.winches:
            d["winch"] = {k: v for k, v in dataclasses.asdict(robot.winches[i]).items() if v is not None}
        cables.append(d)
    return {"name": robot.name, "gravity": robot.gravity, "cable_model": robot.cable_model,
            "platform": {"mass": robot.platform.mass, "inertia": robot.platform.inertia,
                         "attachments": {k: list(v) for k, v in robot.platform.attachments.items()}},
            "bases": [base(b) for b in robot.bases], "cables": cables}


def perturb_robot(nominal: Robot, study: Study, cables: str, rng: np.random.Generator) -> tuple[dict, dict]:
    """(plant robot dict, the draws) for one case: every field of ``study.perturb`` that applies
    (``PERTURB_FIELDS``), drawn in a fixed order (field name, then element), so the same generator
    state gives the same robot. The draws are reported as factors (relative) or offsets (SI)."""
    d = robot_to_dict(nominal)
    d["cable_model"] = cables
    P = dict(study.perturb)
    draws: dict[str, list[float]] = {}

    def put(field, old):
        new = P[field].draw(old, rng)
        draws.setdefault(field, []).append(new / old if P[field].relative and old != 0 else new - old)
        return new
    params = nominal.winch_params() if cables == "elastic" else ()
    for field in sorted(P):
        if field == "base_mass":
            for b in d["bases"]:
                b["mass"] = put(field, b["mass"])
        elif field in ("cog_x", "cog_y"):
            k = 0 if field == "cog_x" else 1
            for b in d["bases"]:
                b["cog"][k] = put(field, b["cog"][k])
        elif field == "contact_x":
            for b in d["bases"]:
                for c in b["contacts"]:
                    c[0] = put(field, c[0])
        elif field == "friction":
            for b in d["bases"]:
                if "friction" in b:
                    b["friction"] = put(field, b["friction"])
        elif cables == "elastic":               # axial_stiffness, torque_max: per cable
            for c, p in zip(d["cables"], params):
                w = c.setdefault("winch", {})
                if field == "axial_stiffness":
                    w["axial_stiffness"] = put(field, p.axial_stiffness)
                else:
                    # The winch checks torque_max >= r tau_max: the plant's cable carries the
                    # tension its motor can pull (tau_max only bounds the winch there; the
                    # nominal controller keeps commanding up to the nominal tau_max).
                    w["torque_max"] = put(field, p.torque_max)
                    c["tau_max"] = min(c["tau_max"], w["torque_max"] / p.drum_radius)
                    w["break_force"] = p.break_force
    return d, draws


# --------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class MismatchCase:
    """One model-mismatch case (module doc): nominal robot name and cable model, study name, seed and
    draw index, rho (p,) m, pose (3,), direction (3,) (N, N, N m per unit of s), evaluation fraction
    f of s*, the slow phase's start fraction, the plant robot (JSON of its table) and the code digest."""

    robot: str
    cables: str
    study: str
    seed: int
    index: int
    rho: tuple[float, ...]
    pose: tuple[float, float, float]
    direction: tuple[float, float, float]
    fraction: float
    slow_from: float
    plant: str
    code: str
    kind: str = KIND

    @property
    def name(self) -> str:
        model = "" if self.cables == "ideal" else f"/{self.cables}"
        return f"{self.robot}{model}/mismatch/{self.study}/s{self.seed}i{self.index}"


def study_cases(study: Study, quick: bool = False) -> list[MismatchCase]:
    """The study's cases: per robot entry r and draw i a generator seeded with (seed, r, i) draws the
    configuration, the direction, the fraction and the plant, in that order (reproducible; adding
    draws does not change the earlier ones). ``quick``: at most QUICK_DRAWS per robot."""
    code = kinds.source_digest(*CODE_FILES)
    f_lo, f_hi = study.fractions
    out = []
    for r_i, entry in enumerate(study.robots):
        nominal = robot_named(entry.name)
        n = min(entry.draws, QUICK_DRAWS) if quick else entry.draws
        for i in range(n):
            rng = np.random.default_rng([study.seed, r_i, i])
            rho, pose = sample_configuration(nominal, rng)
            d = sample_direction(rng)
            f = float(rng.uniform(f_lo, f_hi))
            plant, _ = perturb_robot(nominal, study, entry.cables, rng)
            try:
                robot_from_dict(json.loads(json.dumps(plant)))
            except InputError as exc:
                raise StudyFileError(f"perturb: draw {i} of robot {entry.name!r} gives no valid robot ({exc}); "
                                     "use narrower distributions") from None
            out.append(MismatchCase(entry.name, entry.cables, study.name, study.seed, r_i * 1_000_000 + i,
                                    tuple(map(float, rho)), tuple(map(float, pose)), tuple(map(float, d)), f,
                                    f_lo - FAST_BELOW, json.dumps(plant, sort_keys=True), code))
    return out


# --------------------------------------------------------------------------- running one case


def mismatch_ramp(w0, d, s_star: float, fraction: float, slow_from: float):
    """The case's wrench program (module doc): a ``static.BoundaryRamp`` to fraction s*, then held."""
    from .static import BoundaryRamp
    s_fast, s_end = slow_from * s_star, fraction * s_star
    return BoundaryRamp(tuple(map(float, w0)), tuple(map(float, d)), s_fast, s_end, t_hold=T_HOLD, t_fast=T_FAST,
                        t_slow=max((fraction - slow_from) / SLOW_RATE, 1e-3))


def simulated_duration(case: MismatchCase) -> float:
    """s of simulated time of a case (its ramp, then the T_EVAL hold)."""
    return T_HOLD + T_FAST + max((case.fraction - case.slow_from) / SLOW_RATE, 1e-3) + T_EVAL


def simulate_plant(nominal: Robot, plant: Robot, rho, pose, wrench, duration: float, cables: str):
    """``sim.run_scenario`` (tipping mode, bases braked, platform held) with the MuJoCo model built
    from ``plant`` and the controller, reference and margins from ``nominal`` (module doc).

    Uses the runner's ``_ScenarioSource`` and ``_run`` (its model-agnostic loop); a ``plant=`` option
    of ``run_scenario`` would replace this function (proposed in the study's note)."""
    from mcdpr_sim import mjcf
    from mcdpr_sim.control.controller import Controller
    from mcdpr_sim.control.tension import Mode
    from mcdpr_sim.mjcf import winch as mjwinch
    from mcdpr_sim.sim import runner
    opts = runner.SimOptions(cable_model=cables)
    opts = dataclasses.replace(opts, controller=dataclasses.replace(opts.controller, mode=Mode.TIPPING, tau_ref=None))
    rho, pose = np.asarray(rho, float), np.asarray(pose, float)
    source = runner._ScenarioSource(nominal, rho, pose, wrench)
    if cables == "ideal":
        model = mjcf.build_model(plant, rho, pose, options=opts.physics)
    else:
        spec = mjcf.build_spec(plant, rho, pose, scene=True, options=opts.physics)
        ctrl = Controller(nominal, opts.controller)
        p_ref, v_ref, w_ff, m, inertia, *_ = source.at(0.0)
        w = ctrl.wrench(pose, np.zeros(3), p_ref, v_ref, w_ff, m, inertia)
        mjwinch.add_winches(spec, plant, tension0=np.maximum(ctrl.tensions(rho, pose, w).tau, 0.0))
        model = spec.compile()
    n_steps = round(float(duration) / float(model.opt.timestep))

    def brakes(model, data, idx):
        for j in range(nominal.n_bases):
            mjcf.set_brake(model, data, idx, j, True, float(rho[j]))
    inputs = {"rho": rho.tolist(), "pose": pose.tolist(), "mode": "tipping", "plant": plant.name}
    return runner._run(nominal, model, source, n_steps, opts, inputs, "scenario", None, brakes)


#: Points of the wrench program's path [0, f s*] at which the nominal distribution's margins are taken.
N_PATH = 41


def distribution_margins(robot: Robot, rho, pose, w0, d, s_end: float) -> dict:
    """The nominal controller's own margins along the case's wrench path w0 + s d, s in [0, s_end]
    (N_PATH points; analytic, module doc): its tensions (``control.Controller.tensions``, tipping
    mode, as the simulation's controller), ``slack_N`` = min (tau - tau_min) over the cables held
    above their floor (by more than ``static.COMMAND_TOL_N``: a cable the distribution puts at tau_min
    was released on purpose, and the events do not call that slack; none held: max tau_max), ``saturation_N`` =
    min (tau_max - tau) and ``tipping_reserve`` = min over the tipping rows of (h - G tau) / h, the
    share of its cable-free static load that the foot that would lift still carries (1: no cable
    load, 0: on the verge), each the least along the path (an event anywhere on the way to w_f counts);
    ``tau_N`` and ``status``: the distribution at w_f = w0 + s_end d."""
    from mcdpr_sim.analytic.statics import tipping_halfspaces
    from mcdpr_sim.control.controller import Controller, ControllerConfig
    from mcdpr_sim.control.tension import Mode

    from .static import COMMAND_TOL_N
    ctrl = Controller(robot, dataclasses.replace(ControllerConfig(), mode=Mode.TIPPING))
    rho, pose = np.asarray(rho, float), np.asarray(pose, float)
    a = robot.arrays
    ths = tipping_halfspaces(robot, rho, pose)
    G, h = np.asarray(ths.G, float), np.asarray(ths.h, float)
    slack, sat, reserve, sol = math.inf, math.inf, math.inf, None
    for s in np.linspace(0.0, s_end, N_PATH):
        sol = ctrl.tensions(rho, pose, np.asarray(w0, float) + s * np.asarray(d, float))
        tau = np.asarray(sol.tau, float)
        room = tau - a.tau_min
        held = room > COMMAND_TOL_N                 # a cable at its floor was released on purpose
        slack = min(slack, float(room[held].min()) if held.any() else slack)
        sat = min(sat, float((a.tau_max - tau).min()))
        reserve = min(reserve, float(((h - G @ tau) / h).min()))
    slack = slack if math.isfinite(slack) else float(a.tau_max.max())
    return {"tau_N": np.asarray(sol.tau, float).tolist(), "status": int(sol.status), "slack_N": slack,
            "saturation_N": sat, "tipping_reserve": reserve}


def run_mismatch_case(case: MismatchCase) -> dict:
    """Predict on the nominal robot, simulate on the plant, classify (module doc); a JSON-ready dict."""
    from mcdpr_sim.analytic.aws import capacity_margin

    from .static import CONTROLLER_CAUSES, T_STARTUP, predict_tipping_mode
    t_wall = time.perf_counter()
    nominal = dataclasses.replace(robot_named(case.robot), cable_model=case.cables)
    plant = robot_from_dict(json.loads(case.plant))
    rho, pose, d = np.array(case.rho), np.array(case.pose), np.array(case.direction)
    w0 = weight_wrench(nominal)
    pred = predict_tipping_mode(nominal, rho, pose, w0, d)
    out = {"case": case_dict(case), "name": case.name, "kind": KIND}
    s_star = float(pred["s"])
    mu_start = float(capacity_margin(nominal, rho, pose, w0, tipping=True).mu)
    predicted = {"s": s_star, "rows": pred["rows"], "kinds": pred["kinds"], "mu_start_N": mu_start,
                 "mu_eval_N": None, "ray_margin": 1.0 - case.fraction}
    out["predicted"] = predicted
    if not (math.isfinite(s_star) and s_star > 0):
        out["skipped"] = "the ray never leaves the AWS" if not math.isfinite(s_star) else "degenerate AWS (s* = 0)"
        out["wall_s"] = time.perf_counter() - t_wall
        return out
    w_f = w0 + case.fraction * s_star * d
    predicted["mu_eval_N"] = float(capacity_margin(nominal, rho, pose, w_f, tipping=True).mu)
    predicted["distribution"] = distribution_margins(nominal, rho, pose, w0, d, case.fraction * s_star)
    ramp = mismatch_ramp(w0, d, s_star, case.fraction, case.slow_from)
    res = simulate_plant(nominal, plant, rho, pose, ramp, ramp.t_end + T_EVAL, case.cables)
    evs = sorted((e for e in res.events if e.cause in CONTROLLER_CAUSES and e.onset >= T_STARTUP),
                 key=lambda e: (e.onset, e.time))
    first = evs[0] if evs else None
    out["simulated"] = {
        "event": first is not None, "cause": None if first is None else first.cause.value,
        "subject": None if first is None else first.subject, "detail": None if first is None else first.detail,
        "onset_s_rel": None if first is None else float(ramp.s_at(first.onset) / s_star),
        "time": None if first is None else float(first.onset),
        "causes": sorted({e.cause.value for e in evs}),
        "stop": dataclasses.asdict(res.stop), "events": [e.to_dict() for e in res.events[:8]],
        "tracking_error_max_m": float(res.tracking_error().max()) if len(res.log["time"]) else 0.0,
    }
    out["valid"] = res.stop.reason != "instability"
    out["wall_s"] = time.perf_counter() - t_wall
    return out


def _schema() -> dict:
    """Schema of a mismatch result (``campaign``'s mini-language: "fin" a finite number, Opt(x) null or x...)."""
    from .campaign import Opt
    ev = {"cause": "str", "subject": "str", "time": "fin", "step": "int", "point": "int", "onset": "fin",
          "end": Opt("fin"), "detail": "str"}
    return {"case": "object", "name": "str", "kind": "str", "key": "str", "wall_s": "fin",
            "predicted": {"s": "fin|inf", "rows": ["str"], "kinds": ["str"], "mu_start_N": "num",
                          "mu_eval_N": Opt("fin"), "ray_margin": "fin",
                          "distribution?": {"tau_N": ["fin"], "status": "int", "slack_N": "fin",
                                            "saturation_N": "fin", "tipping_reserve": "fin"}},
            "skipped?": "str", "valid?": "bool",
            "simulated?": {"event": "bool", "cause": Opt("str"), "subject": Opt("str"), "detail": Opt("str"),
                           "onset_s_rel": Opt("fin"), "time": Opt("fin"), "causes": ["str"],
                           "stop": {"reason": "str", "time": "fin", "step": "int", "detail": "str"},
                           "events": [ev], "tracking_error_max_m": "fin"}}


def check_mismatch_result(r, case: MismatchCase, key: str) -> dict:
    """``r`` if it is a complete, self-consistent result of ``case`` under ``key``; else ``campaign.Rejected``."""
    from .campaign import Rejected
    kinds.check_common(r, case, key, _schema())
    p, sim = r["predicted"], r.get("simulated")
    if ("skipped" in r) == (sim is not None) or (sim is None) != ("valid" not in r):
        raise Rejected("inconsistent", "skipped must be set exactly when nothing was simulated")
    if not math.isclose(p["ray_margin"], 1.0 - case.fraction, rel_tol=1e-12, abs_tol=1e-15):
        raise Rejected("inconsistent", "predicted.ray_margin != 1 - fraction")
    if sim is not None:
        if sim["event"] != (sim["cause"] is not None) or (sim["cause"] is None) != (sim["onset_s_rel"] is None):
            raise Rejected("inconsistent", "simulated.event, cause and onset disagree")
        if sim["cause"] is not None and sim["cause"] not in sim["causes"]:
            raise Rejected("inconsistent", "simulated.cause is not among simulated.causes")
        if p["mu_eval_N"] is None or "distribution" not in p:
            raise Rejected("inconsistent", "a simulated case without predicted.mu_eval_N or distribution")
    return r


kinds.register(kinds.CaseKind(KIND, MismatchCase, run_mismatch_case, check_mismatch_result))


# --------------------------------------------------------------------------- the study


#: The predicted margin each event type is calibrated against (module doc): column, label, unit.
TYPE_MARGIN = {"any": ("margin", "capacity margin mu(w_f)", "N"),
               "tipping": ("tipping_reserve", "least tipping reserve of the nominal distribution on the path",
                           "share of foot load"),
               "slack": ("slack_N", "least tau - tau_min of the held cables, nominal distribution, on the path", "N"),
               "saturation": ("saturation_N", "least min(tau_max - tau) of the nominal distribution on the path", "N"),
               "infeasible": ("margin", "capacity margin mu(w_f)", "N")}


def _table(results: list[dict]) -> dict[str, np.ndarray]:
    """Arrays of the simulated, valid results: robot, margins (mu N, ray, the distribution's), event,
    type of the first event, onset (s / s*)."""
    rows = [r for r in results if "simulated" in r and r.get("valid")]
    dist = lambda k: np.array([r["predicted"]["distribution"][k] for r in rows], float)
    return {"robot": np.array([r["case"]["robot"] + ("" if r["case"]["cables"] == "ideal" else "/" + r["case"]["cables"])
                               for r in rows], dtype=object),
            "margin": np.array([r["predicted"]["mu_eval_N"] for r in rows], float),
            "ray": np.array([r["predicted"]["ray_margin"] for r in rows], float),
            "tipping_reserve": dist("tipping_reserve"), "slack_N": dist("slack_N"),
            "saturation_N": dist("saturation_N"),
            "event": np.array([r["simulated"]["event"] for r in rows], bool),
            "type": np.array([r["simulated"]["cause"] or "" for r in rows], dtype=object),
            "onset": np.array([r["simulated"]["onset_s_rel"] if r["simulated"]["onset_s_rel"] is not None else np.nan
                               for r in rows], float)}


def _curves(x, ev, study: Study) -> dict:
    cal = calibration(x, ev, study.bins, study.confidence)
    return {"calibration": cal.as_dict(), "monotone_within_band": monotone_within_band(cal),
            "margin_for_risk": margin_for_risk(x, ev, study.risk, study.confidence)}


def summarise(study: Study, results: list[dict]) -> dict:
    """Per event type (and "any"), pooled ("all") and per robot: the calibration against the type's
    own predicted margin (``TYPE_MARGIN``), against mu (``vs_mu``) and against the ray margin
    (``vs_ray``), each with its margin for the study's risk."""
    T = _table(results)
    out = {"cases": len(results), "simulated": len(T["event"]),
           "skipped": sum("skipped" in r for r in results),
           "errors": sum("error" in r for r in results),
           "error_messages": [f"{r.get('name')}: {r['error']}" for r in results if "error" in r][:5],
           "invalid": sum(("simulated" in r) and not r.get("valid") for r in results),
           "events": {t: int(np.sum(T["type"] == t)) for t in EVENT_TYPES}, "types": {},
           "margins": {t: {"column": c, "label": lab, "unit": u} for t, (c, lab, u) in TYPE_MARGIN.items()}}
    out["events"]["any"] = int(T["event"].sum())
    for t in ("any",) + EVENT_TYPES:
        ev = T["event"] if t == "any" else T["type"] == t
        if t != "any" and not ev.any():
            continue
        per = {}
        for label, sel in [("all", np.ones(len(ev), bool))] + [(rb, T["robot"] == rb) for rb in sorted(set(T["robot"]))]:
            if not sel.any():
                continue
            per[label] = {**_curves(T[TYPE_MARGIN[t][0]][sel], ev[sel], study),
                          "vs_mu": _curves(T["margin"][sel], ev[sel], study),
                          "vs_ray": _curves(T["ray"][sel], ev[sel], study),
                          "n": int(sel.sum()), "k": int(ev[sel].sum())}
        out["types"][t] = per
    return out


def run_study(study_path, out_dir=None, workers: int | None = None, progress: bool = True, quick: bool = False,
              scheduler: str | None = None) -> dict:
    """Load the study file, run (or resume) its cases on ``campaign.run_cases``, write the report
    and figures under ``out_dir`` (default renders/study); return the summary (also summary.json)."""
    from .campaign import CacheStats, run_cases
    kinds.install()               # idempotent: the engine routes this kind even if campaign was reloaded
    t0 = time.perf_counter()
    study = load_study(study_path)
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    out.mkdir(parents=True, exist_ok=True)
    cases = study_cases(study, quick=quick)
    t_cases = time.perf_counter() - t0
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(cases)))
    stats = CacheStats()
    t1 = time.perf_counter()
    # The engine's keywords beyond (workers, progress, stats) only when asked (older engines lack them).
    extra = {"scheduler": scheduler} if scheduler else {}
    results = run_cases(cases, out / "cases", workers=n_workers, progress=progress, stats=stats, **extra)
    t_run = time.perf_counter() - t1
    summary = summarise(study, results)
    cpu = sum(r.get("wall_s", 0.0) for r in results)
    computed = stats.as_dict()["recomputed"]
    summary.update({
        "study": study.name, "study_file": str(study_path), "seed": study.seed, "quick": bool(quick),
        "robots": [dataclasses.asdict(r) for r in study.robots], "fractions": list(study.fractions),
        "perturb": {k: d.describe() for k, d in study.perturb}, "risk": study.risk, "confidence": study.confidence,
        "workers": n_workers, "cache": stats.as_dict(),
        "runtime_s": {"total": time.perf_counter() - t0, "build_cases": t_cases, "run_cases": t_run, "cases_cpu": cpu},
        "cost": {"cases_per_s": computed / t_run if computed and t_run > 0 else None,
                 "cpu_s_per_case": cpu / max(len(results), 1),
                 "simulated_s_per_case": float(np.mean([simulated_duration(c) for c in cases])) if cases else 0.0},
    })
    from .study_report import write_study_report
    summary["figures"] = write_study_report(out, study, summary, _table(results))
    jsonio.write_atomic(out / "summary.json", jsonio.dumps(summary, indent=1))
    return summary


# --------------------------------------------------------------------------- command line


def cmd_study(args) -> int:
    """Run ``mcdpr study``; InputErrors propagate (the command line prints them as one line, exit 2)."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise StudyFileError(f"--out: {out} is not a folder; give a folder for the report")
    quiet = bool(getattr(args, "quiet", False))
    s = run_study(args.study, out, workers=args.workers, progress=not quiet, quick=args.quick,
                  scheduler=getattr(args, "scheduler", None))
    rt = s["runtime_s"]
    print(f"study {s['study']}: {s['cases']} cases ({s['simulated']} simulated, {s['events']['any']} with events) on "
          f"{s['workers']} workers in {rt['total']:.1f} s; report {out / 'report.md'}")
    return 0


def main(argv=None) -> int:
    """``python -m mcdpr_sim.validation.study STUDY.toml``: the subcommand alone (``commands.run_alone``)."""
    return run_alone(add_study_parser, "study", argv)


if __name__ == "__main__":
    sys.exit(main())
