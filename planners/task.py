"""Pick-and-place task description (TOML, SI units), paper §5-6.

A task is a polyline path of straight segments (platform orientation ``phi``
held constant), the moving mass on each segment, the time law, the number of
path points per segment, the time bounds of the search, and the required sets:

* RWS: a box of disturbance wrench (half-widths ``rws_box`` in N, N, N m)
  around the nominal required wrench ``w = [m (a - g), 0]``; all zero (the
  default) makes the RWS a point.
* RTS: a box of twist (half-widths ``rts_box`` in m/s, m/s, rad/s) around the
  platform's twist along the path; all zero (the default) makes it a point.

Example (``scenarios/tasks/paper_pick_place.toml``)::

    name = "paper_pick_place"
    robot = "../robots/planar_fastkit.toml"    # relative to the task file
    [path]
    points = [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]
    phi = 0.0
    [[segments]]
    name = "pick"
    mass = 1.0
    points = 50
    [[segments]]
    name = "place"
    mass = 2.5
    points = 50
    [time]
    law = "quintic"
    t_max = [10.0, 10.0]
    t_step = 0.1
    dwell = 0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mcdpr_sim.robot import TASKS_DIR
from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.tomlfile import check_keys, checked_number, load_toml

TIME_LAWS = ("quintic",)
SAMPLINGS = ("time", "path")
# Keys each table of a task file may hold: the top level, then each named table.
TASK_KEYS = ("name", "robot", "path", "segments", "time", "rws", "rts", "planner")
TABLE_KEYS = {
    "path": ("points", "phi"),
    "segments": ("name", "mass", "points"),
    "time": ("law", "sampling", "t_max", "t_step", "dwell"),
    "rws": ("box",),
    "rts": ("box",),
    "planner": ("rho_step",),
}


class TaskFileError(InputError):
    """A task description is malformed; the message names the field and the fix."""


@dataclass(frozen=True)
class Segment:
    """One straight segment of the path.

    Attributes
    ----------
    name : str
    start, end : (x, y) m, world frame.
    mass : float, kg, moving mass (platform plus payload) on this segment.
    n_points : int, path points on the segment, both ends included.
    t_max : float, s, upper bound of the segment time in the search.
    """

    name: str
    start: tuple[float, float]
    end: tuple[float, float]
    mass: float
    n_points: int
    t_max: float

    @property
    def length(self) -> float:
        """Segment length (m)."""
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class Task:
    """A pick-and-place task (see module docstring).

    Attributes
    ----------
    name : str
    segments : tuple of Segment, in path order (end of one = start of next).
    phi : float, rad, constant platform orientation.
    time_law : "quintic" (rest-to-rest, zero velocity and acceleration at both ends).
    sampling : "time" (points uniform in normalised time, default) or "path"
        (uniform in path length). Either way the point positions do not
        depend on the segment time, so AWS/ATS are computed once.
    t_step : float, s, spacing of the segment-time grid (t = t_step, 2 t_step, ...).
    dwell : float, s, pause at each junction (pick); the base may move
        rho_dot_max * dwell during it.
    rws_box : (3,) half-widths of the disturbance wrench box (N, N, N m).
    rts_box : (3,) half-widths of the twist box (m/s, m/s, rad/s).
    rho_step : float or None, m, grid step of the active base position; None (the
        default, ``rho_step = "exact"`` or no ``[planner]`` entry in the file) lets the
        planner use the exact-window step ``planners.maps.exact_rho_step``; a number
        is used as given (windows then floor: results may depend on it).
    robot : str, robot file path ('' = the default robot), resolved relative to
        the task file.
    source : str, path of the task file ('' when built in code).
    """

    name: str
    segments: tuple[Segment, ...]
    phi: float = 0.0
    time_law: str = "quintic"
    sampling: str = "time"
    t_step: float = 0.1
    dwell: float = 0.0
    rws_box: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rts_box: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rho_step: float | None = None
    robot: str = ""
    source: str = field(default="", compare=False)

    @property
    def n_points(self) -> int:
        """Total number of path points k2 (junction points appear once per segment)."""
        return sum(s.n_points for s in self.segments)

    def time_grid(self, segment: int) -> np.ndarray:
        """Segment-time grid (n,) in s: t_step, 2 t_step, ..., up to t_max of the segment."""
        n = int(math.floor(self.segments[segment].t_max / self.t_step + 1e-9))
        return self.t_step * np.arange(1, n + 1)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON/TOML friendly), as written into plan files."""
        return {
            "name": self.name,
            "robot": self.robot,
            "path": {"points": [list(self.segments[0].start)] + [list(s.end) for s in self.segments],
                     "phi": self.phi},
            "segments": [{"name": s.name, "mass": s.mass, "points": s.n_points} for s in self.segments],
            "time": {"law": self.time_law, "sampling": self.sampling,
                     "t_max": [s.t_max for s in self.segments], "t_step": self.t_step, "dwell": self.dwell},
            "rws": {"box": list(self.rws_box)},
            "rts": {"box": list(self.rts_box)},
            "planner": {"rho_step": "exact" if self.rho_step is None else self.rho_step},
        }


# --------------------------------------------------------------------------- parsing


def _fail(name: str, problem: str, fix: str) -> TaskFileError:
    return TaskFileError(f"{name}: {problem}; {fix}")


def _num(v: Any, name: str, *, minimum: float | None = None, strictly: bool = False) -> float:
    return checked_number(v, name, TaskFileError, minimum=minimum, strictly=strictly)


def _vec(v: Any, n: int, name: str, *, minimum: float | None = None) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise _fail(name, f"expected {n} numbers, got {v!r}", f"write a list of {n} numbers")
    return tuple(_num(c, f"{name}[{i}]", minimum=minimum) for i, c in enumerate(v))


def _table(d: dict, key: str) -> dict:
    return check_keys(d.get(key, {}), TABLE_KEYS[key], key, TaskFileError)


def _rho_step(v: Any) -> float | None:
    if v == "exact":
        return None
    if isinstance(v, str):
        raise _fail("planner.rho_step", f"unknown value {v!r}",
                    'write a step in m, or "exact" (the default) for the exact-window step')
    return _num(v, "planner.rho_step", minimum=0.0, strictly=True)


def task_from_dict(data: dict, source: str = "") -> Task:
    """Build and validate a Task from a parsed TOML table (see module docstring)."""
    check_keys(data, TASK_KEYS, "", TaskFileError)
    name = str(data.get("name", Path(source).stem if source else "task"))
    path = _table(data, "path")
    if "points" not in path:
        raise _fail("path.points", "missing", "list the path points, e.g. [[0.55, 0.8], [1.4, 1.5], [1.8, 0.6]]")
    pts_raw = path["points"]
    if not isinstance(pts_raw, list) or len(pts_raw) < 2:
        raise _fail("path.points", f"need at least 2 points, got {pts_raw!r}", "list the start and end of each segment")
    pts = [_vec(p, 2, f"path.points[{i}]") for i, p in enumerate(pts_raw)]
    phi = _num(path.get("phi", 0.0), "path.phi")
    segs_raw = data.get("segments")
    if not isinstance(segs_raw, list) or len(segs_raw) != len(pts) - 1:
        n = 0 if not isinstance(segs_raw, list) else len(segs_raw)
        raise _fail("segments", f"{len(pts)} path points make {len(pts) - 1} segments but {n} [[segments]] "
                    "tables are given", "write one [[segments]] table (mass, points) per segment")
    time = _table(data, "time")
    law = time.get("law", "quintic")
    if law not in TIME_LAWS:
        raise _fail("time.law", f"unknown time law {law!r}", f"use one of {TIME_LAWS}")
    sampling = time.get("sampling", "time")
    if sampling not in SAMPLINGS:
        raise _fail("time.sampling", f"unknown sampling {sampling!r}", f"use one of {SAMPLINGS}")
    t_max_raw = time.get("t_max", 10.0)
    if isinstance(t_max_raw, list):
        t_max = _vec(t_max_raw, len(segs_raw), "time.t_max", minimum=0.0)
    else:
        t_max = (_num(t_max_raw, "time.t_max"),) * len(segs_raw)
    t_step = _num(time.get("t_step", 0.1), "time.t_step", minimum=0.0, strictly=True)
    for i, tm in enumerate(t_max):
        if tm < t_step:
            raise _fail(f"time.t_max[{i}]", f"{tm} s is below the grid step t_step = {t_step} s",
                        "the time bound must allow at least one grid time")
    dwell = _num(time.get("dwell", 0.0), "time.dwell", minimum=0.0)
    segments = []
    for i, s in enumerate(segs_raw):
        where = f"segments[{i}]"
        check_keys(s, TABLE_KEYS["segments"], where, TaskFileError)
        if "mass" not in s:
            raise _fail(f"{where}.mass", "missing", "give the moving mass in kg (platform plus payload)")
        mass = _num(s["mass"], f"{where}.mass", minimum=0.0, strictly=True)
        n = s.get("points", 50)
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise _fail(f"{where}.points", f"expected an integer >= 2, got {n!r}",
                        "give the number of path points on the segment, both ends included")
        if math.dist(pts[i], pts[i + 1]) == 0.0:
            raise _fail(f"path.points[{i + 1}]", f"equals path.points[{i}]: segment {i} has zero length",
                        "remove the repeated point")
        segments.append(Segment(name=str(s.get("name", f"segment{i + 1}")), start=pts[i], end=pts[i + 1],
                                mass=mass, n_points=n, t_max=t_max[i]))
    rws = _table(data, "rws")
    rts = _table(data, "rts")
    planner = _table(data, "planner")
    robot = data.get("robot", "")
    if not isinstance(robot, str):
        raise _fail("robot", f"expected a file path, got {robot!r}", "write robot = \"../robots/<name>.toml\"")
    if robot and source and not Path(robot).is_absolute():
        robot = str((Path(source).parent / robot).resolve())
    return Task(name=name, segments=tuple(segments), phi=phi, time_law=law, sampling=sampling, t_step=t_step,
                dwell=dwell, rws_box=_vec(rws.get("box", [0.0] * 3), 3, "rws.box", minimum=0.0),
                rts_box=_vec(rts.get("box", [0.0] * 3), 3, "rts.box", minimum=0.0),
                rho_step=_rho_step(planner.get("rho_step", "exact")),
                robot=robot, source=source)


def load_task(path: str | Path) -> Task:
    """Load a task from a TOML file (SI units). Raises TaskFileError naming the field."""
    return load_toml(path, TaskFileError, "task", "scenarios/tasks/paper_pick_place.toml", task_from_dict)


def default_task() -> Task:
    """The paper's pick-and-place task (``scenarios/tasks/paper_pick_place.toml``)."""
    return load_task(TASKS_DIR / "paper_pick_place.toml")
