"""The validation campaign: build the cases, run them (cached, on a Dask cluster), summarise, report.

``run_campaign(out_dir, quick=False, workers=None, progress=True, size=None, groups=GROUPS,
scheduler=None, shard=None) -> dict`` writes under ``out_dir`` (default ``renders/validation``):

* ``cases/<key>.json``: one finished case (``cases.case_key``: a hash of its inputs,
  its robot file and the code version). A restarted campaign loads these and runs
  only the missing ones; a changed input or source file gives a new key.
* ``cases/<key>.claim``: while a case runs, who runs it (``try_claim``; below).
* ``plans/``: the plans of the trajectory campaign (planner output, re-exported
  short-time variants).
* ``campaign.json``: the campaign's definition (size, groups, seed, every case and its key),
  which ``merge_campaign`` rebuilds the report from.
* ``summary.json``, ``report.md`` and the PNG figures (``report``), each written to a
  temporary file in the same folder and renamed, so a killed run never leaves one half written.

Where the cases run (``engine``): ``workers`` = 1 in this process, in order, without Dask
(deterministic; tests and debugging); more, a ``LocalCluster`` of that many processes (default:
every core); ``scheduler`` (an address), an existing Dask cluster of any size. One task per case;
results stream back as they finish and the results are the same, case by case, whichever runs
them. The worker writes the case's file itself and the client checks it (``check_cached``), writing
the result it received if the file is not there (a worker that could not write). Ctrl-C cancels
the tasks and closes the cluster; every case already written stays, and a rerun loads it. A
worker whose code or robot files are not the client's (its ``case_key`` of a case differs) returns
an error for the case instead of a result filed under a key that does not describe it.
Scripts that run a LocalCluster need ``if __name__ == "__main__":`` (the workers are spawned
processes, which import the main module).

Claims: before a case runs, its worker creates ``cases/<key>.claim`` (``O_CREAT | O_EXCL``: one
creator wins) holding host, pid, process start time and time, checks the cache again, runs,
writes the result and removes the claim. A case another live campaign has claimed is not run
twice: the campaign waits for its file (polls the cache every ``CLAIM_POLL_S``) and loads it, so
two campaigns in one folder (two terminals, two hosts on a shared filesystem) share the work. A
claim is stale, and taken over, when its process is gone (same host: no process with that pid and
start time), when it is older than ``STALE_CLAIM_S`` (other hosts: their processes cannot be
seen), when it is unreadable and older than ``CLAIM_WRITE_S`` (its writer died mid-write), or
when it is this campaign's own (a token per ``run_cases`` call): a task that Dask runs again because
its worker died, on whatever host.

Shards, for batch systems that run commands, not a scheduler: ``shard=(i, n)`` runs only the
cases with index % n == i in the campaign's (deterministic) case list, writes their files, and
no report; ``merge_campaign(out_dir)`` then builds ``summary.json`` and ``report.md`` from
``campaign.json`` and the cache alone, and refuses (``CampaignError``: one line naming how many
cases are missing and the shard command to run) until every case is there. Every shard plans
the trajectory cases itself; the planner is deterministic, so the plans, and their keys, are
the same in every shard.

The cache is not trusted (``check_cached``). A file is used only if it is a JSON
object whose ``key`` is its file stem, whose ``case`` rebuilds the very case asked
for (same dataclass, same recomputed ``case_key``), whose name and kind match, that
has its kind's schema (``SCHEMAS``: required fields, types, finite numbers except where
the producers write NaN or Infinity) and whose derived fields agree with the fields
they are derived from (``_consistency``). A cached crash (an ``"error"`` result) is
retried. Anything else is recomputed, one warning per rejected file (logger ``mcdpr.validation``) says why,
and ``summary["cache"]`` counts them: ``{"loaded", "recomputed", "rejected": {reason:
count}, "temp_files_removed"}``, and ``"waited"`` (of the recomputed, those another campaign
ran and this one loaded) when there were any. A freshly computed result that fails its own schema
becomes an error result (reported, and retried on the next run), so producers and
schema cannot drift apart silently.

Stale temporary files: at the start of a campaign, files of the ``jsonio.write_atomic``
pattern (``.<name>.<8 random characters>.tmp``) older than ``STALE_TMP_S`` (1 hour) are
deleted from the output folder, ``cases/`` and ``plans/``, and so are stale claims in ``cases/``;
nothing else is ever deleted. A writer holds its temporary file for milliseconds, so an hour-old
one was left by a killed process, while a campaign running beside this one in the same folder
keeps its live ones (and its claims: their processes are alive).

Sizes: quick = 2 configurations x 2 directions per ideal-cable group, 1 x 2 per elastic group
(``Size.elastic``), and one Pareto plan plus one short-time plan (t2 = 0.4 s) on the planner's
quick grid (about a minute on 2 cores); full = 12 x 6 per group (432 ideal and 288 elastic static
cases) and every Pareto plan (P1-P3) plus three short-time plans (t2 = 0.8 s: only nu < 0;
0.45 s and 0.4 s: mu < 0) on the planner's full grid, for the default robot and, issue 17, for
six_cables (paper task) and two_active (``scenarios/tasks/two_active_left_pick.toml``), whose plans lie
in ``plans/<robot>/`` (``trajectory.TRAJECTORY_TASKS``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import json
import logging
import math
import os
import re
import socket
import stat
import time
import uuid
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mcdpr_sim import jsonio
from mcdpr_sim.robot.errors import InputError

from .cases import (
    GROUPS,
    TRAJECTORY_ROBOT,
    TRAJECTORY_ROBOTS,
    StaticCase,
    TrajectoryCase,
    case_dict,
    case_key,
    code_version,
    group_parts,
    group_seed_offsets,
    robot_named,
    sample_static_cases,
)
from .engine import open_engine
from .margins import weight_moment
from .static import (
    CONTROLLER_CAUSES,
    kind_of,
    lifted_foot,
    physical_limits_robot,
    ramp_for,
    run_static_case,
    step_offset,
)
from .tolerances import TOL

#: Notices (rejected cache files, shared folders): WARNING on logger ``mcdpr.validation``, one line
#: each; the command line shows them as ``mcdpr: ...`` and hides them under ``-q``.
LOG = logging.getLogger("mcdpr.validation")
DEFAULT_OUT = Path("renders") / "validation"     # of the current directory
SEED = 2024
#: Bytes; a cached case is a few kB (static) or ~100 kB (trajectory, thinned series): 40x that.
MAX_CACHE_BYTES = 4 * 2**20
#: s; a temporary file of the atomic writer older than this was left by a killed run (module doc).
STALE_TMP_S = 3600.0
#: ``jsonio.write_atomic``'s temporary names: tempfile.mkstemp(prefix=".<name>.", suffix=".tmp").
TMP_PATTERN = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")
#: s; a claim older than this is stale whoever holds it: 40x the longest case (a full-grid trajectory
#: case, ~90 s on one core), and the only test for a claim of another host, whose pids are not ours to see.
STALE_CLAIM_S = 3600.0
#: s; a claim file with no readable record this old was left by a writer killed between create and write.
CLAIM_WRITE_S = 60.0
#: s; how often a campaign looks for the file of a case another campaign is running.
CLAIM_POLL_S = 0.5


@dataclass(frozen=True)
class Size:
    """Campaign size: configurations and directions per group, planner grid, short-time plans;
    ``elastic``: (configurations, directions) per elastic-cable group (None: as the others);
    ``robots``: the robots whose plans run (``trajectory.TRAJECTORY_TASKS``)."""

    n_configs: int
    n_directions: int
    quick_planner: bool
    pareto_labels: tuple[str, ...]
    short_t2: tuple[float, ...]
    elastic: tuple[int, int] | None = None
    robots: tuple[str, ...] = (TRAJECTORY_ROBOT,)

    def of(self, cables: str) -> tuple[int, int]:
        """(configurations, directions) of a group with this cable model."""
        return self.elastic if cables == "elastic" and self.elastic is not None else (self.n_configs, self.n_directions)


QUICK = Size(2, 2, True, ("P1",), (0.4,), elastic=(1, 2))
FULL = Size(12, 6, False, ("P1", "P2", "P3"), (0.8, 0.45, 0.4), robots=TRAJECTORY_ROBOTS)


def static_cases(size: Size, seed: int = SEED, groups=GROUPS) -> list[StaticCase]:
    """Every static case of the campaign. Group g is seeded with seed + g, or with the seed of the
    first group of the same robot and mode (``cases.group_seed_offsets``: an elastic group draws its
    ideal twin's configurations and directions)."""
    out = []
    for group, off in zip(groups, group_seed_offsets(groups)):
        robot, mode, cables = group_parts(group)
        n_configs, n_directions = size.of(cables)
        out += sample_static_cases(robot, mode, seed + off, n_configs, n_directions, cables)
    return out


#: Case kinds beyond "static" and "trajectory" (``register_kind``): kind -> (case class, run, check).
EXTRA_KINDS: dict[str, tuple[type, object, object]] = {}


def register_kind(kind: str, cls: type, run, check) -> None:
    """Add a case kind to the engine: ``run(case) -> dict`` computes a result (in a worker), and
    ``check(result, case, key) -> result`` trusts one or raises ``Rejected`` (``check_result``'s
    role for it); ``cls`` rebuilds its cases (``rebuild_case``). A worker registers a kind when it
    unpickles a case of it (its class's module registers on import). Used by ``study``, ``sweep``."""
    EXTRA_KINDS[kind] = (cls, run, check)


def run_case(case) -> dict:
    """Run one case of any kind (picklable entry point of the workers)."""
    extra = EXTRA_KINDS.get(getattr(case, "kind", None))
    if extra is not None:
        return extra[1](case)
    if case.kind == "static":
        return run_static_case(case)
    from .trajectory import run_trajectory_case
    return run_trajectory_case(case)


# --------------------------------------------------------------------------- result schema
#
# Scalar types: "fin" a finite number; "fin|inf" finite or +Infinity (a boundary the ray
# never reaches); "num" any number, NaN and +-Infinity included (margins that are undefined:
# mu = nu = -inf at a degenerate state, a plan point's null mu read as NaN); "int", "bool",
# "str", "object" (any JSON object). Opt(t): null or t; [t]: a list of t; Matrix(t): a list of
# equally long lists of t; a dict: an object with these fields ("name?" optional; other fields
# are allowed and ignored: nothing reads them).


@dataclass(frozen=True)
class Opt:
    spec: object


@dataclass(frozen=True)
class Matrix:
    spec: object


def _is_num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


_SCALARS = {
    "fin": (lambda x: _is_num(x) and math.isfinite(x), "a finite number"),
    "fin|inf": (lambda x: _is_num(x) and (math.isfinite(x) or x == math.inf), "a finite number or Infinity"),
    "num": (_is_num, "a number"),
    "int": (lambda x: isinstance(x, int) and not isinstance(x, bool), "an integer"),
    "bool": (lambda x: isinstance(x, bool), "true or false"),
    "str": (lambda x: isinstance(x, str), "a string"),
    "object": (lambda x: isinstance(x, dict), "an object"),
}

_STOP = {"reason": "str", "time": "fin", "step": "int", "detail": "str"}
_EVENT = {"cause": "str", "subject": "str", "time": "fin", "step": "int", "point": "int", "onset": "fin",
          "end": Opt("fin"), "detail": "str"}
_TIP_MARGINS = {"max_abs_Nm": Opt("fin"), "max_rel": Opt("fin"), "p95_rel": Opt("fin"), "median_rel": Opt("fin"),
                "samples": {"measured": Matrix("fin"), "analytic": Matrix("fin")}}
_COMMON = {"case": "object", "name": "str", "kind": "str", "key": "str", "wall_s": "fin"}

#: Schema of a result of each kind: the fields ``static.run_static_case`` and
#: ``trajectory.run_trajectory_case`` write. A static case the prediction skips (its
#: ``predicted.s`` is not a positive finite boundary) has ``skipped`` and none of ``STATIC_SIMULATED``.
SCHEMAS: dict[str, dict] = {
    "static": {
        **_COMMON,
        "predicted": {"s": "fin|inf", "rows": ["str"], "kinds": ["str"], "runner_up_s": Opt("fin"),
                      "runner_up_rows": ["str"], "gap_rel": Opt("fin"), "status": "int", "standing_at_w0?": "bool"},
        "skipped?": "str",
    },
    "trajectory": {
        **_COMMON,
        "label": "str", "expect_events": "bool",
        "times": {"segments": ["fin"], "dwell": "fin", "total": "fin"},
        "stop": _STOP, "events": [_EVENT],
        "mu_track_max_abs": Opt("fin"), "mu_points_max_abs": Opt("fin"),
        "predicted": {"t_mu": Opt("fin"), "t_nu": Opt("fin"), "rows": ["str"], "kinds": ["str"],
                      "plan_point": Opt("int"), "plan_point_time": Opt("fin"), "mu_min": "num", "nu_min": "num"},
        "simulated": {"time": Opt("fin"), "rows": ["str"], "kinds": ["str"], "cause": Opt("str"),
                      "point": Opt("int"), "subject?": "str", "detail?": "str"},
        "event_expected": "bool", "event_seen": "bool", "event_agree": "bool",
        "onset_error_s?": "fin", "rows_match?": "bool", "kind_match?": "bool",
        "other_events": ["str"],
        "tip_margins": _TIP_MARGINS, "tip_margins_inertia": _TIP_MARGINS,
        "series": {"t": ["fin"], "mu_measured": ["num"], "mu_predicted": ["num"], "nu_measured": ["num"],
                   "nu_predicted": ["num"], "plan_t": ["fin"], "plan_mu": ["num"],
                   "tip_measured": Matrix("fin"), "tip_analytic": Matrix("fin"),
                   "tension_margin_measured": ["fin"], "tension_margin_analytic": ["fin"]},
        "tracking_error_max_m": Opt("fin"),
    },
}
#: Fields of a static case that was simulated (not skipped). Scales in ``departure`` and
#: ``elastic`` are s / s* (1 = the predicted boundary; ``static``'s module doc).
STATIC_SIMULATED = {
    "ramp": {"s_fast": "fin", "s_end": "fin", "t_slow": "fin", "phase?": "fin", "t0?": "fin"},
    "simulated": {"stop": _STOP, "events": [_EVENT], "s": Opt("fin"), "rows": ["str"], "kinds": ["str"],
                  "cause": Opt("str"), "controller_s?": Opt("fin"), "time?": "fin", "detected?": "fin",
                  "subject?": "str", "detail?": "str"},
    "onset_error_rel": Opt("fin"), "rows_exact": "bool", "rows_match": "bool", "extra_rows": ["str"],
    "kind_match": "bool",
    "foot_check?": [{"row": "str", "foot": "str", "force_at_onset_N": "fin", "force_rel": "fin",
                     "s_unload": Opt("fin")}],
    "tip_margins": {**_TIP_MARGINS, "rocking_fraction": "fin"},
    "tracking_error_max_m": "fin", "weight_moment_Nm": ["fin"],
    "departure": {"threshold_m": "fin", "baseline_m": "fin", "baseline_mean_m": "fin", "s_rel": Opt("fin"),
                  "s_rel_lost": Opt("fin"), "error_at_end_m": "fin"},
    "elastic?": {
        "s_physical_rel": "fin|inf", "physical_rows": ["str"], "threshold_N": "fin",
        "cables": [{"row": "str", "cable": "str", "kind": "str", "command_rel": Opt("fin"),
                    "measured_rel": Opt("fin"), "floor_lost_rel": Opt("fin"), "event_rel": Opt("fin"),
                    "reference": "str", "event_error_rel": Opt("fin"), "tension_at_boundary_N": "fin",
                    "command_at_boundary_N": "fin", "min_tension_beyond_N": "fin", "max_tension_beyond_N": "fin",
                    "max_torque_beyond_rel": "fin",
                    "pose_error_at_event_m": Opt("fin")}],
        "s_infeasible_rel": Opt("fin"), "first_slack_rel": Opt("fin"), "first_saturation_rel": Opt("fin"),
        "sag": {"measured_m": "fin", "measured_phi_rad": "fin", "stretch_max_m": "fin", "uncompensated_m": "fin",
                "uncompensated_phi_rad": "fin", "s_shift_measured_rel": Opt("fin"),
                "s_shift_uncompensated_rel": Opt("fin")},
    },
}


class Rejected(Exception):
    """A cached file or a result that cannot be used: ``reason`` (a short category, counted in
    ``summary["cache"]["rejected"]``) and ``detail`` (what exactly)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason, self.detail = reason, detail


def _short(x) -> str:
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def check_schema(x, spec, where: str = "result") -> None:
    """Raise ``Rejected("schema", ...)`` unless x has the schema ``spec`` (see the comment above SCHEMAS)."""
    if isinstance(spec, Opt):
        if x is not None:
            check_schema(x, spec.spec, where)
    elif isinstance(spec, str):
        ok, what = _SCALARS[spec]
        if not ok(x):
            raise Rejected("schema", f"{where} must be {what}, not {_short(x)}")
    elif isinstance(spec, list):
        if not isinstance(x, list):
            raise Rejected("schema", f"{where} must be a list, not {_short(x)}")
        for i, v in enumerate(x):
            check_schema(v, spec[0], f"{where}[{i}]")
    elif isinstance(spec, Matrix):
        check_schema(x, [[spec.spec]], where)
        if len({len(row) for row in x}) > 1:
            raise Rejected("schema", f"{where} must have rows of one length")
    else:
        if not isinstance(x, dict):
            raise Rejected("schema", f"{where} must be an object, not {_short(x)}")
        for k, sub in spec.items():
            name, optional = (k[:-1], True) if k.endswith("?") else (k, False)
            if name in x:
                check_schema(x[name], sub, f"{where}.{name}")
            elif not optional:
                raise Rejected("schema", f"{where} has no field {name!r}")


# --------------------------------------------------------------------------- derived fields


def _close(a, b) -> bool:
    """Same number up to round-off (a derived float recomputed from its inputs is bit-identical;
    1e-9 relative is far below anything the report prints)."""
    if a is None or b is None:
        return a is b
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _kinds(rows) -> list[str]:
    return sorted({kind_of(r) for r in rows})


def _require(cond: bool, what: str) -> None:
    if not cond:
        raise Rejected("inconsistent", what)


def _static_consistency(r: dict, case: StaticCase) -> None:
    p = r["predicted"]
    s_star = p["s"]
    boundary = math.isfinite(s_star) and s_star > 0
    _require(("skipped" in r) != boundary, "skipped must be set exactly when predicted.s is not a positive finite "
             f"boundary (s = {s_star}, skipped = {r.get('skipped')!r})")
    _require(p["kinds"] == _kinds(p["rows"]), "predicted.kinds are not those of predicted.rows")
    if p["gap_rel"] is not None:
        _require(p["runner_up_s"] is not None and math.isfinite(s_star) and s_star != 0
                 and _close(p["gap_rel"], (p["runner_up_s"] - s_star) / s_star),
                 "predicted.gap_rel != (runner_up_s - s) / s")
    else:
        _require(p["runner_up_s"] is None or not boundary, "predicted.gap_rel is null with a runner-up facet")
    if not boundary:
        return
    check_schema(r, STATIC_SIMULATED)
    el = r.get("elastic")
    _require((el is not None) == (case.cables == "elastic"), "elastic must be present exactly for an elastic-cable case")
    ramp = ramp_for((0.0, 0.0, 0.0), case.direction, s_star,
                    None if el is None else el["s_physical_rel"] * s_star)
    _require(all(_close(r["ramp"][k], getattr(ramp, k)) for k in ("s_fast", "s_end", "t_slow")),
             "ramp is not the one its boundaries give (static.ramp_for)")
    if "t0" in r["ramp"]:
        _require(r["ramp"].get("phase") == case.ramp_phase
                 and _close(r["ramp"]["t0"], step_offset(ramp, s_star, case.ramp_phase)),
                 "ramp phase / t0 are not the case's (static.step_offset)")
    sim = r["simulated"]
    _require(sim["kinds"] == _kinds(sim["rows"]), "simulated.kinds are not those of simulated.rows")
    _require(sorted(p["rows"]) == p["rows"] and sorted(sim["rows"]) == sim["rows"], "rows are not sorted")
    if sim["s"] is None:
        _require(sim["cause"] is None and not sim["rows"] and r["onset_error_rel"] is None,
                 "no simulated onset, yet a cause, rows or an onset error")
    else:
        for k in ("time", "detected", "subject", "detail", "controller_s"):
            _require(k in sim, f"simulated.{k} missing with a simulated onset")
        _require(sim["cause"] in {c.value for c in CONTROLLER_CAUSES}, f"simulated.cause {sim['cause']!r}")
        _require(_close(sim["s"], ramp.s_at(sim["time"])), "simulated.s is not the ramp's scale at simulated.time")
        _require(_close(r["onset_error_rel"], (sim["s"] - s_star) / s_star),
                 "onset_error_rel != (simulated.s - predicted.s) / predicted.s")
    P, S = set(p["rows"]), set(sim["rows"])
    _require(r["rows_exact"] == (S == P), "rows_exact disagrees with the rows")
    _require(r["rows_match"] == (bool(S) and P <= S), "rows_match disagrees with the rows")
    _require(r["extra_rows"] == sorted(S - P), "extra_rows disagree with the rows")
    _require(r["kind_match"] == (bool(sim["kinds"]) and set(p["kinds"]) <= set(sim["kinds"])),
             "kind_match disagrees with the kinds")
    robot = robot_named(case.robot)
    feet = r.get("foot_check")
    _require((feet is not None) == (case.mode == "tipping" and sim["s"] is not None),
             "foot_check must be present exactly for a tipping-mode case with a simulated onset")
    if feet is not None:
        _require([f["row"] for f in feet] == [x for x in p["rows"] if kind_of(x) == "tipping"],
                 "foot_check rows are not the predicted tipping rows")
        for f in feet:
            base = f["row"].split()[0]
            _require(f["foot"] == f"{base} {lifted_foot(f['row'])}", f"foot_check foot of {f['row']!r}")
            weight = robot.bases[robot.base_index(base)].mass * robot.gravity
            _require(_close(f["force_rel"], f["force_at_onset_N"] / weight), "foot_check force_rel != force / m_b g")
    _require(len(r["weight_moment_Nm"]) == robot.n_bases
             and all(_close(a, float(b)) for a, b in zip(r["weight_moment_Nm"], weight_moment(robot))),
             "weight_moment_Nm is not the robot's")
    _tip_consistency(r["tip_margins"], "tip_margins")
    _require(0.0 <= r["tip_margins"]["rocking_fraction"] <= 1.0, "tip_margins.rocking_fraction outside [0, 1]")
    dep = r["departure"]
    _require(dep["threshold_m"] == TOL.departure_m and 0.0 <= dep["baseline_mean_m"] <= dep["baseline_m"],
             "departure: threshold or baseline")
    if el is not None:
        _elastic_consistency(el, p, sim, robot)


def _elastic_consistency(el: dict, p: dict, sim: dict, robot) -> None:
    """Derived fields of a result's ``elastic`` block (``static.elastic_checks``)."""
    rows = [x for x in p["rows"] if kind_of(x) != "tipping"]
    _require([c["row"] for c in el["cables"]] == rows, "elastic.cables are not the predicted cable rows")
    _require(el["physical_rows"] == sorted(el["physical_rows"]), "elastic.physical_rows are not sorted")
    names = {c.name for c in robot.cables}
    phys = physical_limits_robot(robot)
    for c in el["cables"]:
        _require(c["cable"] == c["row"].split()[0] and c["cable"] in names and c["kind"] == kind_of(c["row"]),
                 f"elastic.cables: cable or kind of {c['row']!r}")
        i = [x.name for x in robot.cables].index(c["cable"])
        a, b = robot.cables[i], phys.cables[i]
        physical = a.tau_min == b.tau_min if c["kind"] == "slack" else a.tau_max == b.tau_max
        want = ("s_star" if physical or el["s_physical_rel"] == 1.0 else
                "s_physical" if c["row"] in el["physical_rows"] else "none")
        _require(c["reference"] == want, f"elastic.cables: reference {c['reference']!r} of {c['row']!r}, not {want!r}")
        ref = {"s_star": 1.0, "s_physical": el["s_physical_rel"], "none": math.nan}[want]
        if c["event_rel"] is None or not math.isfinite(ref):
            _require(c["event_error_rel"] is None, f"elastic.cables: an event error of {c['row']!r} without an event")
        else:
            _require(_close(c["event_error_rel"], c["event_rel"] / ref - 1.0),
                     f"elastic.cables: event_error_rel of {c['row']!r} != event_rel / reference - 1")
        _require(c["floor_lost_rel"] is None or c["kind"] == "slack", "elastic.cables: floor_lost_rel of a saturation row")
        _require((c["pose_error_at_event_m"] is None) == (c["event_rel"] is None),
                 f"elastic.cables: pose_error_at_event_m of {c['row']!r} without an event, or none with one")
    if sim.get("controller_s") is not None:
        _require(_close(el["s_infeasible_rel"], sim["controller_s"] / p["s"]),
                 "elastic.s_infeasible_rel != simulated.controller_s / predicted.s")


def _tip_consistency(t: dict, where: str) -> None:
    stats = [t["median_rel"], t["p95_rel"], t["max_rel"]]
    if t["max_abs_Nm"] is None:
        _require(all(v is None for v in stats) and not t["samples"]["measured"] and not t["samples"]["analytic"],
                 f"{where}: statistics without samples")
        return
    _require(all(v is not None for v in stats) and stats[0] <= stats[1] * (1 + 1e-12) + 1e-15
             and stats[1] <= stats[2] * (1 + 1e-12) + 1e-15 and t["max_abs_Nm"] >= 0,
             f"{where}: median <= p95 <= max does not hold")
    m, a = t["samples"]["measured"], t["samples"]["analytic"]
    _require(len(m) == len(a) and (not m or len(m[0]) == len(a[0])), f"{where}: samples of different shapes")


def _trajectory_consistency(r: dict, case: TrajectoryCase) -> None:
    p, sim = r["predicted"], r["simulated"]
    _require(r["label"] == case.label and r["expect_events"] == case.expect_events, "label / expect_events")
    _require(p["kinds"] == _kinds(p["rows"]), "predicted.kinds are not those of predicted.rows")
    _require(sim["kinds"] == _kinds(sim["rows"]), "simulated.kinds are not those of simulated.rows")
    _require((sim["time"] is None) == (sim["cause"] is None), "simulated.time and simulated.cause")
    if sim["cause"] is not None:
        _require(sim["cause"] in {c.value for c in CONTROLLER_CAUSES} and "subject" in sim and "detail" in sim,
                 f"simulated event {sim['cause']!r}")
    _require((p["plan_point"] is None) == (p["plan_point_time"] is None), "plan_point and plan_point_time")
    _require(r["event_expected"] == (p["t_mu"] is not None), "event_expected disagrees with predicted.t_mu")
    _require(r["event_seen"] == (sim["cause"] is not None), "event_seen disagrees with the simulated event")
    both = r["event_expected"] and r["event_seen"]
    _require(r["event_agree"] == (abs(r["onset_error_s"]) <= TOL.traj_onset_s if both
                                  else r["event_expected"] == r["event_seen"]), "event_agree")
    for k in ("onset_error_s", "rows_match", "kind_match"):
        _require((k in r) == both, f"{k} must be present exactly when an event was both predicted and seen")
    if both:
        _require(_close(r["onset_error_s"], sim["time"] - p["t_mu"]), "onset_error_s != simulated.time - t_mu")
        _require(r["rows_match"] == (set(p["rows"]) <= set(sim["rows"])), "rows_match disagrees with the rows")
        _require(r["kind_match"] == (set(p["kinds"]) <= set(sim["kinds"])), "kind_match disagrees with the kinds")
    s = r["series"]
    n = len(s["t"])
    _require(all(len(s[k]) == n for k in ("mu_measured", "mu_predicted", "nu_measured", "nu_predicted",
                                          "tip_measured", "tip_analytic", "tension_margin_measured",
                                          "tension_margin_analytic")), "series of different lengths")
    _require(len(s["plan_t"]) == len(s["plan_mu"]), "series.plan_t and series.plan_mu of different lengths")
    _tip_consistency(r["tip_margins"], "tip_margins")
    _tip_consistency(r["tip_margins_inertia"], "tip_margins_inertia")


def rebuild_case(kind: str, d: dict):
    """The case whose ``cases.case_dict`` is ``d`` (TypeError if its fields are not the dataclass's)."""
    cls = EXTRA_KINDS[kind][0] if kind in EXTRA_KINDS else StaticCase if kind == "static" else TrajectoryCase
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def check_result(r, case, key: str) -> dict:
    """r if it is a complete, self-consistent result of ``case`` stored under ``key`` (module doc);
    else raise ``Rejected``.

    Checks, in order: an object; not a crash record; the schema of the case's kind; ``r["key"]``
    is ``key``; name and kind; ``r["case"]`` rebuilds ``case`` (and ``case_key`` recomputed from
    it is ``key``); the derived fields, recomputed from the fields they derive from. A kind of
    ``register_kind`` has its own check."""
    extra = EXTRA_KINDS.get(getattr(case, "kind", None))
    if extra is not None:
        return extra[2](r, case, key)
    if not isinstance(r, dict):
        what = {list: "array", str: "string", int: "number", float: "number", bool: "boolean"}.get(type(r), "null")
        raise Rejected("not an object", f"a JSON {what}")
    if "error" in r:
        raise Rejected("cached error", f"the case crashed last time ({_short(r['error'])}): retried")
    check_schema(r, SCHEMAS[case.kind])
    if r["key"] != key:
        raise Rejected("key mismatch", f"key {_short(r['key'])} stored under {key}")
    if r["name"] != case.name or r["kind"] != case.kind:
        raise Rejected("case mismatch", f"holds {r['kind']} {r['name']!r}, not {case.kind} {case.name!r}")
    try:
        rebuilt = rebuild_case(case.kind, r["case"])
    except TypeError as exc:
        raise Rejected("case mismatch", f"case fields: {exc}") from None
    if case.kind == "trajectory":          # where the plan lies is not part of the key
        rebuilt = dataclasses.replace(rebuilt, plan_path=case.plan_path)
    if rebuilt != case or case_key(rebuilt) != key:
        raise Rejected("case mismatch", "its case inputs are not this case's")
    try:
        (_static_consistency if case.kind == "static" else _trajectory_consistency)(r, case)
    except (LookupError, TypeError, ValueError, ArithmeticError) as exc:   # e.g. a row naming no base of the robot
        raise Rejected("inconsistent", f"{type(exc).__name__}: {_short(str(exc))}") from None
    return r


def check_cached(path: Path, case) -> dict:
    """The result cached at ``path`` (``<case_key(case)>.json``) if it can be trusted; else raise ``Rejected``."""
    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode):
            raise Rejected("unreadable", "not a regular file")
        if st.st_size > MAX_CACHE_BYTES:
            raise Rejected("too large", f"{st.st_size} bytes > {MAX_CACHE_BYTES}")
        raw = path.read_bytes()
    except OSError as exc:
        raise Rejected("unreadable", f"{type(exc).__name__}: {exc}") from None
    try:
        r = json.loads(raw.decode("utf-8"))     # NaN / Infinity accepted: the cache writes them (_write)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise Rejected("not JSON", f"{type(exc).__name__}: {_short(str(exc))}") from None
    return check_result(r, case, path.stem)


# --------------------------------------------------------------------------- running


@dataclass
class CacheStats:
    """What ``run_cases`` did with the cache: results loaded, absent, rejected (by reason); ``waited``:
    of those it had to get, the ones another campaign beside it ran (their claims) and it loaded."""

    loaded: int = 0
    missing: int = 0
    rejected: Counter = field(default_factory=Counter)
    temp_files_removed: int = 0
    waited: int = 0

    def as_dict(self) -> dict:
        d = {"loaded": self.loaded, "recomputed": self.missing + sum(self.rejected.values()),
             "rejected": dict(sorted(self.rejected.items())), "temp_files_removed": self.temp_files_removed}
        if self.waited:                             # only where a campaign shared the folder
            d["waited"] = self.waited
        return d


def _write(path: Path, result: dict) -> None:
    try:
        jsonio.write_atomic(path, json.dumps(result, allow_nan=True))   # the cache keeps NaN as NaN
    except OSError as exc:                          # e.g. a folder in the way: the campaign goes on uncached
        LOG.warning("validation cache: could not write %s: %s", path, exc)


# --------------------------------------------------------------------------- claims (module doc)


def _claim_path(path: Path) -> Path:
    return path.with_suffix(".claim")


def _process_started(pid: int) -> float | None:
    """Start time of process ``pid`` (s since the epoch); None if there is none; NaN if not ours to see."""
    import psutil  # a dependency of distributed

    try:
        return psutil.Process(pid).create_time()
    except psutil.NoSuchProcess:
        return None
    except psutil.Error:                            # AccessDenied and the like: it exists
        return math.nan


def _claimant(campaign: str | None = None) -> dict:
    pid = os.getpid()
    return {"host": socket.gethostname(), "pid": pid, "started": _process_started(pid), "time": time.time(),
            "campaign": campaign}


def _read_claim(cp: Path) -> tuple[dict | None, os.stat_result] | None:
    """(record, or None if unreadable; stat) of the claim file ``cp``; None if there is none."""
    try:
        st = os.lstat(cp)
    except OSError:                                 # none (or none this process may look at)
        return None
    try:
        raw = cp.read_bytes()[:4096] if stat.S_ISREG(st.st_mode) else b""
    except FileNotFoundError:
        return None
    except OSError:
        raw = b""
    try:
        rec = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return None, st
    ok = (isinstance(rec, dict) and isinstance(rec.get("host"), str) and isinstance(rec.get("pid"), int)
          and isinstance(rec.get("started"), (int, float, type(None))) and isinstance(rec.get("time"), (int, float)))
    return (rec if ok else None), st


def claim_is_stale(rec: dict | None, st: os.stat_result, now: float | None = None,
                   campaign: str | None = None) -> bool:
    """Whether a claim (``_read_claim``) may be taken over: its process gone, or too old (module doc);
    or taken by ``campaign`` itself: a campaign runs one task per case at a time, so its own claim
    was left by an earlier try of the same task, whose worker died (Dask then runs it again)."""
    age = (time.time() if now is None else now) - st.st_mtime
    if rec is None:
        return age > CLAIM_WRITE_S
    if age > STALE_CLAIM_S or (campaign is not None and rec.get("campaign") == campaign):
        return True
    if rec["host"] != socket.gethostname():         # another host's processes: only the age tells
        return False
    started = _process_started(rec["pid"])
    if started is None:
        return True
    # The same pid with another start time is a new process that reused the pid (start times tick
    # at 10 ms: the same process reads the same value every time).
    return rec["started"] is not None and math.isfinite(started) and abs(started - rec["started"]) > 0.01


@contextlib.contextmanager
def _folder_lock(folder: Path):
    """An exclusive flock on ``folder`` (best effort: a filesystem without flock goes without).
    Serialises the removal of claims, so a claim taken a moment ago is never removed as stale."""
    import fcntl

    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        fd = None
    try:
        if fd is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        if fd is not None:
            os.close(fd)                            # releases the lock


def _remove_if_unchanged(cp: Path, st: os.stat_result) -> bool:
    """Remove the claim file ``cp`` if it is still the one ``st`` describes; whether it was removed."""
    with _folder_lock(cp.parent):
        try:
            now = os.lstat(cp)
        except FileNotFoundError:
            return False
        if (now.st_ino, now.st_mtime_ns, now.st_size) != (st.st_ino, st.st_mtime_ns, st.st_size):
            return False                            # released and claimed again meanwhile: a live claim
        with contextlib.suppress(FileNotFoundError):
            os.unlink(cp)
        return True


def try_claim(path: Path, campaign: str | None = None) -> dict | None:
    """Claim the case cached at ``path`` for this process, on behalf of ``campaign`` (a token of the
    ``run_cases`` call; module doc). None: this process holds the claim now (or the folder takes no
    files: the case runs unclaimed, as it would run uncached); otherwise the record ({"host", "pid",
    "started", "time", "campaign"}; {} if unreadable) of the live holder."""
    cp = _claim_path(path)
    holder: dict = {}
    for _ in range(5):                              # each retry follows a claim released or removed as stale
        try:
            fd = os.open(cp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            seen = _read_claim(cp)
            if seen is None:
                continue
            rec, st = seen
            if not claim_is_stale(rec, st, campaign=campaign):
                return rec if rec is not None else {}
            holder = rec or {}
            _remove_if_unchanged(cp, st)
            continue
        except OSError:
            return None
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(_claimant(campaign)))
        return None
    return holder


def release_claim(path: Path) -> None:
    """Remove this process's claim of the case cached at ``path`` (not one that another took over)."""
    cp = _claim_path(path)
    seen = _read_claim(cp)
    me = _claimant()
    if seen is not None and seen[0] is not None and all(seen[0].get(k) == me[k] for k in ("host", "pid", "started")):
        _remove_if_unchanged(cp, seen[1])


def clean_stale_claims(cache_dir: Path) -> list[Path]:
    """Remove the stale claims (``claim_is_stale``) in ``cache_dir``, left by killed campaigns; returns them."""
    removed = []
    try:
        entries = [e for e in os.scandir(cache_dir) if e.name.endswith(".claim")]
    except OSError:
        return removed
    for e in entries:
        cp = Path(e.path)
        seen = _read_claim(cp)
        if seen is not None and claim_is_stale(*seen) and _remove_if_unchanged(cp, seen[1]):
            removed.append(cp)
    return removed


# --------------------------------------------------------------------------- the tasks


class Outcome(enum.Enum):
    """What a task did with its case (``_work``)."""

    RAN = "ran"              # claimed, ran, wrote the result
    FOUND = "found"          # claimed, and found it written meanwhile (by a campaign beside this one)
    CLAIMED = "claimed"      # another live campaign holds its claim: not run


def _compute(case, path: Path) -> dict:
    """Run ``case``, check the result against its schema, write it to ``path``; the result."""
    t0 = time.perf_counter()
    try:
        result = run_case(case)
    except Exception as exc:                       # a case that crashes is a finding, not a lost campaign
        result = {"name": case.name, "kind": case.kind, "error": f"{type(exc).__name__}: {exc}"}
    result.setdefault("wall_s", time.perf_counter() - t0)
    result["key"] = path.stem
    if "error" not in result:
        try:
            check_result(result, case, path.stem)
        except Rejected as exc:                    # the producer and SCHEMAS disagree: a finding, retried next run
            result = {"name": case.name, "kind": case.kind, "wall_s": result["wall_s"], "key": path.stem,
                      "error": f"result fails the cache schema ({exc})"}
    _write(path, result)
    return result


def _work(args) -> tuple[int, Outcome, dict]:
    """One task (picklable; runs on a worker): (index, case, cache path, campaign token) -> claim the
    case, run it unless its file appeared since the client looked, release the claim. Returns
    (index, outcome, result or the holder's claim record)."""
    i, case, path, campaign = args
    key = case_key(case)
    if key != path.stem:                           # not cached: the next run (on matching code) computes it
        return i, Outcome.RAN, {"name": case.name, "kind": case.kind, "key": path.stem, "wall_s": 0.0,
                                "error": f"the worker's code or robot files are not the client's (its key for the "
                                         f"case is {key}): run the same mcdpr-sim on every worker"}
    holder = try_claim(path, campaign)
    if holder is not None:
        return i, Outcome.CLAIMED, holder
    try:
        if os.path.lexists(path):
            with contextlib.suppress(Rejected):
                return i, Outcome.FOUND, check_cached(path, case)
        return i, Outcome.RAN, _compute(case, path)
    finally:
        release_claim(path)


def load_cached(cases: list, cache_dir: Path, stats: CacheStats | None = None) -> list[dict | None]:
    """The trusted cached result of each case, None where it must be (re)computed (module doc)."""
    stats = stats if stats is not None else CacheStats()
    out: list[dict | None] = []
    for c in cases:
        path = cache_dir / f"{case_key(c)}.json"
        if not os.path.lexists(path):
            stats.missing += 1
            out.append(None)
            continue
        try:
            out.append(check_cached(path, c))
            stats.loaded += 1
        except Rejected as exc:
            stats.rejected[exc.reason] += 1
            LOG.warning("validation cache: %s: rejected, %s: %s; recomputing %s", path, exc.reason, exc.detail, c.name)
            out.append(None)
    return out


def shard_cases(cases: list, shard: tuple[int, int] | None) -> list:
    """The cases of shard (i, n): those whose index in ``cases`` is i modulo n (all, for None)."""
    if shard is None:
        return list(cases)
    i, n = check_shard(shard)
    return [c for k, c in enumerate(cases) if k % n == i]


def _verify(path: Path, case, result: dict) -> None:
    """The client's check of a file a worker wrote; the result it received is written if the file is
    missing or wrong (a worker that could not write there, or sees another folder)."""
    try:
        check_cached(path, case)
    except Rejected as exc:
        LOG.warning("validation cache: %s: %s after its worker wrote it (%s); writing the result the client "
                    "received", path, exc.reason, exc.detail)
        _write(path, result)


_RESUBMIT = object()


def _poll_claimed(case, path: Path):
    """A case another campaign claimed: its result once written, ``_RESUBMIT`` if the claim went
    without one (released unwritten, or stale), else None (still running there)."""
    if os.path.lexists(path):
        with contextlib.suppress(Rejected):
            return check_cached(path, case)
    seen = _read_claim(_claim_path(path))
    return _RESUBMIT if seen is None or claim_is_stale(*seen) else None


def _drive(engine, todo: list, results: list, stats: CacheStats, bar) -> None:
    """Submit every case, take the results as they come, wait for the cases claimed elsewhere."""
    for item in todo:
        engine.submit(_work, item, name=f"case-{item[2].stem}")
    waiting: dict[int, tuple] = {}                 # index -> task item: claimed by another campaign
    told: set = set()

    def done(i: int, r: dict) -> None:
        results[i] = r
        if bar is not None:
            bar.update()

    while engine.pending or waiting:
        got = False
        for item, out, error in engine.completed(block=not waiting):
            got = True
            i, case, path, _ = item
            if error is not None:                  # the task was lost (its worker died): not cached, so retried
                done(i, {"name": case.name, "kind": case.kind, "key": path.stem, "wall_s": 0.0,
                         "error": f"{type(error).__name__}: {error} (the task was lost, not the case's result)"})
                continue
            _, outcome, payload = out
            if outcome is Outcome.CLAIMED:
                waiting[i] = item
                who = (payload.get("host"), payload.get("pid"))
                if who not in told:
                    told.add(who)
                    LOG.warning("validation: cases are being run by another campaign in this folder (host %s, pid %s): "
                                "waiting for their results instead of running them", *who)
                continue
            if outcome is Outcome.FOUND:
                stats.waited += 1
            elif "error" not in payload:
                _verify(path, case, payload)
            done(i, payload)
        if waiting:
            if not got:
                time.sleep(CLAIM_POLL_S)
            for i, (_, case, path, _) in list(waiting.items()):
                r = _poll_claimed(case, path)
                if r is _RESUBMIT:
                    engine.submit(_work, waiting.pop(i), name=f"case-{path.stem}")
                elif r is not None:
                    del waiting[i]
                    stats.waited += 1
                    done(i, r)


def run_cases(cases: list, cache_dir: Path, workers: int | None = None, progress: bool = True,
              stats: CacheStats | None = None, *, scheduler: str | None = None,
              shard: tuple[int, int] | None = None) -> list[dict]:
    """Results of ``cases`` in order: trusted cached ones loaded, the others run as tasks, each
    claimed while it runs (module doc). ``workers``: 1 runs them in this process, more on a
    LocalCluster of that many processes (default: every core); ``scheduler``: on the Dask cluster
    at that address instead. ``shard`` = (i, n): only ``shard_cases(cases, shard)``, whose results
    are returned. ``stats``, if given, collects what happened to the cache. Ctrl-C
    (KeyboardInterrupt) cancels the tasks and closes the cluster; finished cases stay cached."""
    cases = shard_cases(cases, shard)
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    stats = stats if stats is not None else CacheStats()
    results = load_cached(cases, cache_dir, stats)
    # Absolute paths: a worker elsewhere (a scheduler's) need not share this process's cwd.
    token = uuid.uuid4().hex                        # this call's claims (claim_is_stale)
    todo = [(i, c, (cache_dir / f"{case_key(c)}.json").absolute(), token)
            for i, (c, r) in enumerate(zip(cases, results)) if r is None]
    if not todo:
        return results  # type: ignore[return-value]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    if workers > 1 or scheduler is not None:
        # The long trajectory cases first, so that none is left running alone at the end; the
        # results keep their order (by index) whatever order the tasks finish in.
        todo.sort(key=lambda item: item[1].kind != "trajectory")
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="validation cases", unit="case")
    try:
        with open_engine(workers, scheduler) as engine:
            _drive(engine, todo, results, stats, bar)
    finally:
        if bar is not None:
            bar.close()
    return results  # type: ignore[return-value]


def clean_stale_temp(folders, max_age_s: float = STALE_TMP_S, now: float | None = None) -> list[Path]:
    """Delete the atomic writer's temporary files (``TMP_PATTERN``) older than ``max_age_s`` in
    ``folders`` (not recursive; regular files only, never a link or anything else). Returns them.
    (Stale claims: ``clean_stale_claims``.)"""
    now = time.time() if now is None else now
    removed = []
    for folder in folders:
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            try:
                if (TMP_PATTERN.match(e.name) and e.is_file(follow_symlinks=False)
                        and now - e.stat(follow_symlinks=False).st_mtime > max_age_s):
                    os.unlink(e.path)
                    removed.append(Path(e.path))
            except OSError:                        # gone meanwhile, or not ours to delete
                continue
    return removed


# --------------------------------------------------------------------------- campaigns, shards, merge

#: The campaign's definition under its output folder (module doc; ``merge_campaign`` reads it).
MANIFEST = "campaign.json"
_SHARD = re.compile(r"([0-9]+)/([0-9]+)")


class CampaignError(InputError):
    """A campaign that cannot run or merge as asked (a bad shard, cases missing at the merge)."""


def parse_shard(text: str) -> tuple[int, int]:
    """``--shard`` I/N -> (I, N), whole numbers with 0 <= I < N; else ``CampaignError``."""
    m = _SHARD.fullmatch(text.strip())
    if m is None or not int(m[1]) < int(m[2]):
        raise CampaignError(f"--shard {text!r}: expected I/N, whole numbers with 0 <= I < N (e.g. 0/2 and 1/2: "
                            "two shards that split the cases, then --merge)")
    return int(m[1]), int(m[2])


def check_shard(shard) -> tuple[int, int]:
    """``shard`` as (i, n) with 0 <= i < n; else ``CampaignError``."""
    try:
        i, n = (int(x) if not isinstance(x, bool) and int(x) == x else None for x in shard)
    except (TypeError, ValueError):
        i = n = None
    if i is None or n is None or not 0 <= i < n:
        raise CampaignError(f"shard {shard!r}: expected (i, n), whole numbers with 0 <= i < n")
    return i, n


def _size_block(size: Size, quick: bool, groups) -> dict:
    return {"quick": bool(quick), "n_configs": size.n_configs, "n_directions": size.n_directions,
            "elastic": list(size.of("elastic")), "pareto": list(size.pareto_labels), "short_t2": list(size.short_t2),
            "trajectory_robots": list(size.robots), "groups": [list(g) for g in groups]}


def _write_manifest(out: Path, size: Size, quick: bool, groups, cases: list, shards: int) -> None:
    """``campaign.json``: what was asked and every case with its key (every shard writes the same)."""
    m = {"quick": bool(quick), "size": dataclasses.asdict(size), "groups": [list(g) for g in groups], "seed": SEED,
         "shards": shards, "cases": [{"key": case_key(c), "kind": c.kind, "name": c.name, "case": case_dict(c)}
                                     for c in cases]}
    jsonio.write_atomic(out / MANIFEST, jsonio.dumps(m, indent=1))


def _finish(out: Path, summary: dict, results: list) -> dict:
    from .report import write_report
    write_report(out, summary, results)
    jsonio.write_atomic(out / "summary.json", jsonio.dumps(summary, indent=1))
    return summary


def run_campaign(out_dir=None, quick: bool = False, workers: int | None = None, progress: bool = True,
                 size: Size | None = None, groups=GROUPS, *, scheduler: str | None = None,
                 shard: tuple[int, int] | None = None) -> dict:
    """Run (or resume) the campaign; write the report; return the summary dict (module doc).
    ``groups``: the (robot, mode) groups of the static campaign (default ``cases.GROUPS``);
    ``workers``, ``scheduler``: where the cases run (``run_cases``); ``shard`` = (i, n) with n > 1:
    only that shard's cases, no report (``merge_campaign`` writes it), and the returned dict says
    what the shard did."""
    from .report import summarise
    shard = None if shard is None else check_shard(shard)
    if shard is not None and shard[1] == 1:         # the one shard of one: the whole campaign
        shard = None
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    out.mkdir(parents=True, exist_ok=True)
    size = size or (QUICK if quick else FULL)
    t0 = time.perf_counter()
    removed = clean_stale_temp([out, out / "cases", out / "plans", out / "shards"]) + clean_stale_claims(out / "cases")
    stats = CacheStats(temp_files_removed=len(removed))
    cases: list = static_cases(size, groups=tuple(groups))
    t_plan = 0.0
    if size.pareto_labels or size.short_t2:
        from .trajectory import trajectory_cases
        tp = time.perf_counter()
        cases += trajectory_cases(out / "plans", size.quick_planner, size.pareto_labels, size.short_t2,
                                  workers=workers or os.cpu_count() or 1, robots=size.robots)
        t_plan = time.perf_counter() - tp
    _write_manifest(out, size, quick, groups, cases, 1 if shard is None else shard[1])
    results = run_cases(cases, out / "cases", workers, progress, stats, scheduler=scheduler, shard=shard)
    runtime = {"total": time.perf_counter() - t0, "planning": t_plan,
               "cases_cpu": sum(r.get("wall_s", 0.0) for r in results)}
    engine = {"workers": None if scheduler else workers or os.cpu_count() or 1, "scheduler": scheduler,
              "shard": None if shard is None else list(shard)}
    if shard is not None:
        done = {"shard": list(shard), "cases": len(results), "of": len(cases),
                "crashed": sum("error" in r for r in results), "runtime_s": runtime, "cache": stats.as_dict(),
                "engine": engine, "host": socket.gethostname(),
                "code_version": {k: code_version(k) for k in sorted({c.kind for c in cases})}}
        (out / "shards").mkdir(exist_ok=True)
        jsonio.write_atomic(out / "shards" / f"{shard[0]}-of-{shard[1]}.json", jsonio.dumps(done, indent=1))
        return done
    summary = summarise(results)
    summary["runtime_s"] = runtime
    summary["size"] = _size_block(size, quick, groups)
    summary["cache"] = stats.as_dict()
    summary["engine"] = engine
    return _finish(out, summary, results)


def _read_manifest(out: Path) -> dict:
    path = out / MANIFEST
    try:
        m = json.loads(path.read_text())
        cases = [rebuild_case(e["kind"], e["case"]) for e in m["cases"]]
        size = Size(**{k: tuple(v) if isinstance(v, list) else v for k, v in m["size"].items()})
        return {**m, "cases": cases, "keys": [e["key"] for e in m["cases"]], "size": size,
                "groups": [tuple(g) for g in m["groups"]]}
    except FileNotFoundError:
        raise CampaignError(f"--merge: no {path}: run the campaign's shards first (`mcdpr validate --out {out} "
                            "--shard 0/2`, then 1/2), then merge") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CampaignError(f"--merge: {path} is unreadable ({type(exc).__name__}: {exc}); run the shards again "
                            "to rewrite it") from None


def _missing_error(out: Path, m: dict, missing: list[int], stale: bool) -> CampaignError:
    """One line: how many cases are missing, in which shards, and the command that runs them."""
    n = int(m.get("shards") or 1)
    quick = " --quick" if m.get("quick") else ""
    if n > 1:
        left = sorted({k % n for k in missing})
        which = f" (shard{'s' if len(left) > 1 else ''} {', '.join(f'{i}/{n}' for i in left)})"
        cmd = f"mcdpr validate --out {out}{quick} --shard {left[0]}/{n}"
        more = " (and the other shards named)" if len(left) > 1 else ""
    else:
        which, cmd, more = "", f"mcdpr validate --out {out}{quick}", ""
    why = ("; the code or a robot file changed since some of them ran (a case's key hashes both)" if stale else "")
    return CampaignError(f"--merge: {len(missing)} of {len(m['cases'])} cases of the campaign in {out} are not in "
                         f"{out / 'cases'}{which}{why}; run `{cmd}`{more}, then merge again")


def merge_campaign(out_dir=None, quick: bool | None = None) -> dict:
    """Build ``summary.json`` and ``report.md`` of the campaign in ``out_dir`` from its ``campaign.json``
    and cached cases alone, running nothing (module doc); return the summary. ``CampaignError`` (one
    line) if a case is missing, or if ``quick`` is given and the campaign is not of that size."""
    from .report import summarise
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    t0 = time.perf_counter()
    m = _read_manifest(out)
    if quick is not None and bool(quick) != bool(m["quick"]):
        raise CampaignError(f"--merge{' --quick' if quick else ''}: the campaign in {out} is the "
                            f"{'quick' if m['quick'] else 'full'} one; {'drop' if quick else 'add'} --quick")
    results, missing, stale = [], [], False
    for k, (c, recorded) in enumerate(zip(m["cases"], m["keys"])):
        key = case_key(c)
        stale |= key != recorded
        path = out / "cases" / f"{key}.json"
        try:
            results.append(check_cached(path, c))
        except Rejected as exc:
            if exc.reason == "cached error":       # the case crashed in its shard: that is its result
                results.append(json.loads(path.read_text()))
            else:
                missing.append(k)
    n = int(m.get("shards") or 1)
    records = []
    for i in range(n):
        with contextlib.suppress(OSError, ValueError):
            records.append(json.loads((out / "shards" / f"{i}-of-{n}.json").read_text()))
    if missing:
        here = {k: code_version(k) for k in ("static", "trajectory")}
        stale |= any(v != here.get(k) for r in records for k, v in (r.get("code_version") or {}).items())
        raise _missing_error(out, m, missing, stale)
    rts = [r.get("runtime_s") or {} for r in records]
    summary = summarise(results)
    # The shards ran side by side (a batch system's slots): the campaign took as long as the longest.
    summary["runtime_s"] = {"total": max([r.get("total") or 0.0 for r in rts], default=0.0),
                            "planning": max([r.get("planning") or 0.0 for r in rts], default=0.0),
                            "cases_cpu": sum(r.get("wall_s", 0.0) for r in results),
                            "merge": time.perf_counter() - t0}
    summary["size"] = _size_block(m["size"], m["quick"], m["groups"])
    summary["cache"] = CacheStats(loaded=len(results)).as_dict()
    summary["engine"] = {"merged_shards": n, "shards_recorded": len(records),
                         "hosts": sorted({r.get("host") for r in records if r.get("host")})}
    return _finish(out, summary, results)
