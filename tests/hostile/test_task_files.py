"""Hostile task files: each case is a small mutation of the shipped paper task, run through
``mcdpr plan --quick``; each must end with exit 2, one stderr line naming the file or field and the
fix, before any heavy work, and leave the files already in the output folder as they were.

Cases by class: type confusion, unreadable files, bad robot references, segment counts the
planner cannot handle, sizes beyond the limits (time grid, path points, rho_2 grid, motion
length, a robot whose grid would need GiB), and meaningless geometry or magnitudes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest
from conftest import snapshot, then

from mcdpr_sim.robot import ROBOTS_DIR, TASKS_DIR

ROBOT_FILE = ROBOTS_DIR / "planar_fastkit.toml"
ROBOT_LINE = 'robot = "../robots/planar_fastkit.toml"'
TEXT = (TASKS_DIR / "paper_pick_place.toml").read_text().replace(ROBOT_LINE, f"robot = {str(ROBOT_FILE)!r}")
assert str(ROBOT_FILE) in TEXT
ROBOT_TEXT = ROBOT_FILE.read_text()
POINTS = "points = [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60]]"


def sub(old: str, new: str, n: int = 0) -> Callable[[str], str]:
    """Replace the n-th occurrence of ``old`` (which must exist)."""
    def f(text: str) -> str:
        i = -1
        for _ in range(n + 1):
            i = text.index(old, i + 1)
        return text[:i] + new + text[i + len(old):]
    return f


class OnPath:
    """A case that writes the task file itself: fn(path, tmp_path)."""

    def __init__(self, fn):
        self.fn = fn


def with_robot(mutate: Callable[[str], str]) -> OnPath:
    """The task, pointing at a mutated copy of the FASTKIT robot file."""
    def f(path: Path, tmp: Path) -> None:
        robot = tmp / "robot.toml"
        robot.write_text(mutate(ROBOT_TEXT))
        path.write_text(TEXT.replace(str(ROBOT_FILE), str(robot)))
    return OnPath(f)


def robot_path(value: str) -> OnPath:
    """The task with ``robot = <value>`` (TOML text; {tmp} is the test's folder)."""
    line = f"robot = {str(ROBOT_FILE)!r}"
    return OnPath(lambda path, tmp: path.write_text(TEXT.replace(line, "robot = " + value.format(tmp=tmp))))


def segments_table(text: str) -> str:
    """Replace the two [[segments]] tables by a single [segments] table."""
    start, end = text.index("[[segments]]"), text.index("[time]")
    return text[:start] + '[segments]\nname = "pick"\nmass = 1.0\n\n' + text[end:]


# Five more cables (nine: over the 8 the analysis and the planners take), spread so no base carries more than 4.
EXTRA_CABLES = "".join(f'\n[[cables]]\nname = "c{i}"\nbase = "mb{1 + i % 2}"\nexit = "upper"\n'
                       f'attachment = "upper_{"left" if i % 2 else "right"}"\n'
                       'tau_min = 0.0\ntau_max = 45.0\nspeed_max = 2.0\n' for i in range(5, 10))
THIRD_SEGMENT = '[[segments]]\nname = "back"\nmass = 1.0\npoints = 50\n\n[time]'

# name: (mutation of the text or OnPath writer, needles of the one stderr line)
CASES: dict[str, tuple[object, tuple[str, ...]]] = {
    # --- type confusion ---
    "path.points string": (sub(POINTS, 'points = "P0 P1 P2"'), ("path.points", "need 2 to")),
    "path point too short": (sub(POINTS, "points = [[0.55, 0.80], [1.40], [1.80, 0.60]]"),
                             ("path.points[1]", "2 numbers")),
    "path coordinate string": (sub(POINTS, 'points = [[0.55, 0.80], ["1.40", 1.50], [1.80, 0.60]]'),
                               ("path.points[1][0]", "number")),
    "path = 3": (sub("[path]\n", "path = 3\n[pathx]\n"), ("pathx", "unknown key")),
    "segments = [1, 2]": (lambda t: (t[:t.index("[[segments]]")] + t[t.index("[time]"):]).replace(
                              "[path]", "segments = [1, 2]\n[path]", 1),
                          ("segments[0]", "[[segments]] table")),
    "segments a table": (segments_table, ("segments",)),
    "mass string": (sub("mass = 1.0", 'mass = "1 kg"'), ("segments[0].mass", "number")),
    "points float": (sub("points = 50", "points = 50.0", 1), ("segments[1].points", "integer")),
    "points boolean": (sub("points = 50", "points = true", 1), ("segments[1].points", "integer")),
    "segment name number": (sub('name = "pick"', "name = 1"), ("segments[0].name", 'name = "..."')),
    "t_max string": (sub("t_max = [10.0, 10.0]", 't_max = "10"'), ("time.t_max", "number")),
    "t_max wrong length": (sub("t_max = [10.0, 10.0]", "t_max = [10.0]"), ("time.t_max", "2 numbers")),
    "t_step list": (sub("t_step = 0.1 ", "t_step = [0.1]"), ("time.t_step", "number")),
    "law list": (sub('law = "quintic"', 'law = ["quintic"]'), ("time.law", "quintic")),
    "sampling number": (sub('sampling = "time"', "sampling = 1"), ("time.sampling", "unknown sampling")),
    "rws.box scalar": (sub("box = [0.0, 0.0, 0.0]", "box = 0.0"), ("rws.box", "3 numbers")),
    "rts.box two numbers": (sub("box = [0.0, 0.0, 0.0]", "box = [0.0, 0.0]", 1), ("rts.box", "3 numbers")),
    "rho_step word": (sub('rho_step = "exact"', 'rho_step = "fine"'), ("planner.rho_step", "exact")),
    "rho_step list": (sub('rho_step = "exact"', "rho_step = [0.01]"), ("planner.rho_step", "number")),
    "robot number": (robot_path("3"), ("robot:", "file path")),
    "task name table": (sub('name = "paper_pick_place"', "name = { a = 1 }"), ("name:", 'name = "..."')),
    "misspelt key": (sub("t_step = 0.1 ", "t_stepp = 0.1"), ("time.t_stepp", "did you mean 't_step'")),
    # --- the file itself ---
    "not UTF-8": (OnPath(lambda p, tmp: p.write_bytes(TEXT.encode().replace(b"pick", b"p\xe9ck", 1))),
                  ("not UTF-8",)),
    "deep nesting": (lambda t: t + "x = " + "[" * 5000 + "]" * 5000 + "\n", ("nested too deeply",)),
    "a folder": (OnPath(lambda p, tmp: p.mkdir()), ("is a folder",)),
    "too large": (lambda t: t + ("#" * 1000 + "\n") * 1100, ("too large",)),
    "huge integer": (sub("points = 50", "points = " + "5" * 5000), ("not a usable TOML value",)),
    # --- the robot it names ---
    "robot is a folder": (robot_path("'{tmp}'"), ("is a folder", "robot file")),
    "robot file missing": (robot_path("'{tmp}/none.toml'"), ("none.toml", "no such robot file")),
    "robot with 9 cables": (with_robot(lambda t: t + EXTRA_CABLES), ("cables:", "9 cables", "4 to 8")),
    "robot exit below ground": (with_robot(sub("lower = [0.35, 0.75]", "lower = [0.35, -0.75]")),
                                ("bases[0].exits.lower", "below the ground")),
    "robot without an active base": (with_robot(then(sub('role = "active"', 'role = "passive"'),
                                                     sub("rho = 1.1                 # m, undeployed start\n"
                                                         "rho_min = 1.1\nrho_max = 4.0\n"
                                                         "rho_dot_max = 0.2         # m/s\n", "rho = 1.1\n"))),
                                     ("no active base", "role = 'active'")),
    # --- segment counts ---
    "3 segments": (then(sub(POINTS, "points = [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60], [1.0, 1.0]]"),
                        sub("[time]", THIRD_SEGMENT), sub("t_max = [10.0, 10.0]", "t_max = 5.0")),
                   ("segments:", "3 segments", "exactly 2")),
    "1 segment": (then(sub(POINTS, "points = [[0.55, 0.80], [1.40, 1.50]]"),
                       lambda t: t[:t.index("[[segments]]", t.index("[[segments]]") + 1)] + t[t.index("[time]"):],
                       sub("t_max = [10.0, 10.0]", "t_max = 10.0")),
                  ("segments:", "1 segment", "exactly 2")),
    "segments fewer than path": (sub(POINTS, "points = [[0.55, 0.80], [1.40, 1.50], [1.80, 0.60], [1.0, 1.0]]"),
                                 ("segments:", "3 segments but 2")),
    # --- sizes ---
    "t_step 1e-5": (sub("t_step = 0.1 ", "t_step = 1e-5"), ("time.t_step", "GiB", "use t_step >=")),
    "t_step 1e-3": (sub("t_step = 0.1 ", "t_step = 1e-3"), ("time.t_step", "tuples", "use t_step >=")),
    "points 1e8": (sub("points = 50", "points = 100000000"), ("segments[0].points", "at most")),
    "rho_step 1e-9": (sub('rho_step = "exact"', "rho_step = 1e-9"), ("planner.rho_step", ">= 1e-06")),
    "t_max 1e6": (sub("t_max = [10.0, 10.0]", "t_max = 1e6"), ("time.t_max", "plausible")),
    "motion longer than an hour": (sub("t_max = [10.0, 10.0]", "t_max = [3000.0, 3000.0]"),
                                   ("time.t_max", "6000 s", "3600 s")),
    "dwell a day": (sub("dwell = 0.0", "dwell = 86400.0"), ("time.dwell", "plausible")),
    "t_max below the quick step": (sub("t_max = [10.0, 10.0]", "t_max = [0.3, 10.0]"), ("time.t_max[0]", "0.5 s")),
    "robot on a 1 km rail": (with_robot(then(sub("rho_max = 4.0", "rho_max = 1000.0"),
                                             sub("rho_dot_max = 0.2", "rho_dot_max = 500.0"))),
                             ("planner.rho_step", "configurations", "GiB")),
    # --- meaningless geometry and magnitudes ---
    "repeated path point": (sub(POINTS, "points = [[0.55, 0.80], [0.55, 0.80], [1.80, 0.60]]"),
                            ("path.points[1]", "zero length")),
    "path above the exits": (sub(POINTS, "points = [[0.55, 0.80], [1.40, 2.60], [1.80, 0.60]]"),
                             ("leaves the workspace", "path.points")),
    "path point in mm": (sub(POINTS, "points = [[1550.0, 800.0], [1.40, 1.50], [1.80, 0.60]]"),
                         ("path.points[0]", "not mm")),
    "phi in degrees": (sub("phi = 0.0", "phi = 90.0"), ("path.phi", "turn")),
    "mass 1e9": (sub("mass = 2.5", "mass = 1e9"), ("segments[1].mass", "plausible")),
    "negative t_max": (sub("t_max = [10.0, 10.0]", "t_max = [-1.0, 10.0]"), ("time.t_max[0]", "> 0")),
    "zero t_step": (sub("t_step = 0.1 ", "t_step = 0.0"), ("time.t_step", "> 0")),
}


def _write(tmp_path: Path, make) -> Path:
    path = tmp_path / "task.toml"
    if isinstance(make, OnPath):
        make.fn(path, tmp_path)
    else:
        path.write_text(make(TEXT))
    return path


def _out_with_old_files(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    (out / "plans").mkdir(parents=True)
    (out / "plans" / "P1.json").write_text('{"an": "older plan"}\n')
    (out / "summary.json").write_text('{"an": "older summary"}\n')
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_task_file_gives_one_line_and_keeps_outputs(case, hostile, tmp_path):
    make, needles = CASES[case]
    path = _write(tmp_path, make)
    out = _out_with_old_files(tmp_path)
    before = snapshot(out)
    res = hostile(["plan", "--quick", "--task", path, "--out", out])
    res.assert_clean_error(*needles)
    assert snapshot(out) == before
