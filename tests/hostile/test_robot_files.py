"""Hostile robot files: each case is a small mutation of the shipped planar FASTKIT file, run
through ``mcdpr margin``; each must end with exit 2 and one stderr line naming the file and the
offending field (``bases[1].cog``, ``cables``, ...), before any analytic work.

Cases by class: type confusion (a list, table, string or boolean where another type belongs),
unreadable files (not UTF-8, nested too deeply, a folder, too large, empty, missing), cable counts
the commands cannot handle (3, 5, 204), physically meaningless geometry (exits or a centre of
gravity below the ground, degenerate supports and attachments, overlapping bases) and implausible
magnitudes (unit slips), winches that cannot be built (a stiffness or drum radius that is not
positive, motor limits below what the cable's tau_max and speed_max need, unknown winch keys or
cable models).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest
from conftest import then

from mcdpr_sim.robot import ROBOTS_DIR

TEXT = (ROBOTS_DIR / "planar_fastkit.toml").read_text()
ARGS = ["--rho", "0,2", "--pose", "1,1,0"]


def _nth(text: str, needle: str, n: int) -> int:
    i = -1
    for _ in range(n + 1):
        i = text.index(needle, i + 1)
    return i


def sub(old: str, new: str, n: int = 0) -> Callable[[str], str]:
    """Replace the n-th occurrence of ``old`` (which must exist)."""
    def f(text: str) -> str:
        i = _nth(text, old, n)
        return text[:i] + new + text[i + len(old):]
    return f


def in_table(header: str, j: int, old: str, new: str) -> Callable[[str], str]:
    """Replace the first ``old`` after the j-th ``header`` line ('[[bases]]', '[[cables]]')."""
    def f(text: str) -> str:
        start = _nth(text, header + "\n", j)
        i = text.index(old, start)
        return text[:i] + new + text[i + len(old):]
    return f


def base(j: int, old: str, new: str):
    return in_table("[[bases]]", j, old, new)


def cable(i: int, old: str, new: str):
    return in_table("[[cables]]", i, old, new)


class OnPath:
    """A case that writes the file itself (bytes, a folder, nothing): fn(path)."""

    def __init__(self, fn: Callable[[Path], object]):
        self.fn = fn


HEAD, _, REST = TEXT.partition("[[bases]]\n")
CABLES = ["[[cables]]\n" + c for c in TEXT.split("[[cables]]\n")[1:]]
EXTRA_CABLE = ('\n[[cables]]\nname = "{name}"\nbase = "mb2"\nexit = "upper"\nattachment = "upper_right"\n'
               'tau_min = 0.0\ntau_max = 45.0\nspeed_max = 2.0\n')


def without_cables(*drop: int):
    def f(text: str) -> str:
        head = text.split("[[cables]]\n")[0]
        return head + "".join(c for i, c in enumerate(CABLES) if i not in drop)
    return f


def with_extra_cables(n: int):
    return lambda text: text + "".join(EXTRA_CABLE.format(name=f"extra{i}") for i in range(n))


def without_bases(replacement: str):
    """Drop the [[bases]] tables, put ``replacement`` (a top-level line) before [platform]."""
    def f(text: str) -> str:
        head = text.split("[[bases]]\n")[0]
        cables = text[text.index("[[cables]]\n"):]
        return head.replace("[platform]", replacement + "\n[platform]", 1) + cables
    return f


def without_cable_tables(replacement: str):
    """Drop the [[cables]] tables, put ``replacement`` (a top-level line) before [platform]."""
    def f(text: str) -> str:
        head = text.split("# Crossed")[0]
        return head.replace("[platform]", replacement + "\n[platform]", 1)
    return f


def winch(line: str):
    """A top-level ``[winch]`` table with ``line``, before the [platform] table."""
    return sub("[platform]\n", f"[winch]\n{line}\n\n[platform]\n")


def platform_value(line: str):
    """Replace the [platform] table by a top-level ``platform = ...`` line."""
    def f(text: str) -> str:
        start = text.index("[platform]\n")
        end = text.index("[[bases]]\n")
        return text[:start].replace('gravity = 9.81', f"gravity = 9.81\n{line}", 1) + text[end:]
    return f


# name: (mutation of the text, or a function writing the file; needles of the one stderr line)
CASES: dict[str, tuple[Callable, tuple[str, ...]]] = {
    # --- type confusion: robot files ---
    "cable base is a list": (cable(2, 'base = "mb2"', 'base = ["mb2"]'), ("cables[2].base", 'base = "..."')),
    "bases = [1, 2]": (without_bases("bases = [1, 2]"), ("bases[0]", "[[bases]] table")),
    "bases = table": (without_bases("bases = { name = 'mb1' }"), ("bases:", "array of [[bases]]")),
    "bases = []": (without_bases("bases = []"), ("bases:", "no [[bases]]")),
    "cables = string": (without_cable_tables('cables = "c11"'), ("cables:", "[[cables]]")),
    "cables = ints": (without_cable_tables("cables = [1, 2, 3, 4]"), ("cables[0]", "table")),
    "platform = 3": (platform_value("platform = 3"), ("platform:", "[platform] table")),
    "platform = list": (platform_value("platform = [1.0, 2.0]"), ("platform:", "[platform] table")),
    "platform.mass string": (sub("mass = 1.0", 'mass = "1 kg"'), ("platform.mass", "number")),
    "platform.mass list": (sub("mass = 1.0", "mass = [1.0]"), ("platform.mass", "number")),
    "platform.mass table": (sub("mass = 1.0", "mass = { value = 1.0 }"), ("platform.mass", "number")),
    "attachments = [1, 2]": (sub("attachments = { lower_left = [-0.15, -0.10], upper_left = [-0.15, 0.10], "
                                 "lower_right = [0.15, -0.10], upper_right = [0.15, 0.10] }",
                                 "attachments = [1, 2]"), ("platform.attachments", "table of named points")),
    "attachment point string": (sub("lower_left = [-0.15, -0.10]", 'lower_left = "corner"'),
                                ("platform.attachments.lower_left", "[x, y]")),
    "attachment point 3 numbers": (sub("lower_left = [-0.15, -0.10]", "lower_left = [-0.15, -0.10, 0.0]"),
                                   ("platform.attachments.lower_left", "[x, y]")),
    "attachment point nested": (sub("lower_left = [-0.15, -0.10]", "lower_left = [[-0.15], [-0.10]]"),
                                ("platform.attachments.lower_left", "[x, y]")),
    "base mass boolean": (base(0, "mass = 150.0", "mass = true"), ("bases[0].mass", "number")),
    "contacts string": (base(0, "contacts = [[-0.35, 0.0], [0.35, 0.0]]", 'contacts = "ab"'),
                        ("bases[0].contacts", "at least two")),
    "contacts flat list": (base(0, "contacts = [[-0.35, 0.0], [0.35, 0.0]]", "contacts = [1, 2]"),
                           ("bases[0].contacts[0]", "[x, y]")),
    "contacts table": (base(1, "contacts = [[-0.35, 0.0], [0.35, 0.0]]", "contacts = { a = [0.0, 0.0] }"),
                       ("bases[1].contacts",)),
    "one contact": (base(0, "contacts = [[-0.35, 0.0], [0.35, 0.0]]", "contacts = [[0.0, 0.0]]"),
                    ("bases[0].contacts", "at least two")),
    "exits list": (base(1, "exits = { upper = [-0.35, 2.0], lower = [-0.35, 0.75] }", "exits = [[-0.35, 2.0]]"),
                   ("bases[1].exits", "table of named points")),
    "exit point table": (base(1, "upper = [-0.35, 2.0]", "upper = { x = -0.35 }"), ("bases[1].exits.upper",)),
    "role number": (base(1, 'role = "active"', "role = 1"), ("bases[1].role", 'role = "..."')),
    "role unknown": (base(1, 'role = "active"', 'role = "driven"'), ("bases[1].role", "passive")),
    "base name list": (base(0, 'name = "mb1"', 'name = ["mb1"]'), ("bases[0].name", 'name = "..."')),
    "base name empty": (base(0, 'name = "mb1"', 'name = ""'), ("bases[0].name", "not a usable name")),
    "tau_max string": (cable(0, "tau_max = 45.0", 'tau_max = "45"'), ("cables[0].tau_max", "number")),
    "tau_max list": (cable(0, "tau_max = 45.0", "tau_max = [45.0]"), ("cables[0].tau_max", "number")),
    "exit name table": (cable(1, 'exit = "lower"', "exit = { a = 1 }"), ("cables[1].exit", 'exit = "..."')),
    "attachment name int": (cable(3, 'attachment = "upper_right"', "attachment = 3"),
                            ("cables[3].attachment", 'attachment = "..."')),
    "speed_max nan": (cable(0, "speed_max = 2.0", "speed_max = nan"), ("cables[0].speed_max", "finite")),
    "tau_max inf": (cable(0, "tau_max = 45.0", "tau_max = inf"), ("cables[0].tau_max", "finite")),
    "gravity string": (sub("gravity = 9.81", 'gravity = "9.81"'), ("gravity:", "number")),
    "gravity negative": (sub("gravity = 9.81", "gravity = -9.81"), ("gravity:", "> 0")),
    "robot name table": (sub('name = "planar_fastkit"', "name = { a = 1 }"), ("name:", 'name = "..."')),
    "robot name number": (sub('name = "planar_fastkit"', "name = 3"), ("name:", 'name = "..."')),
    "robot name newline": (sub('name = "planar_fastkit"', 'name = "a\\nb"'), ("name:", "not a usable name")),
    "rho string": (base(1, "rho = 1.1", 'rho = "1.1"'), ("bases[1].rho", "number")),
    "negative speed bound": (base(1, "rho_dot_max = 0.2", "rho_dot_max = -0.2"), ("bases[1].rho_dot_max", ">= 0")),
    "misspelt cable key": (cable(0, "speed_max = 2.0", "speed_max = 2.0\nlenght = 2.0"),
                           ("cables[0].lenght", "unknown key")),
    "key with a newline": (sub("gravity = 9.81", 'gravity = 9.81\n"a\\nb" = 1'), ("unknown key",)),
    # --- the file itself ---
    "not UTF-8": (OnPath(lambda p: p.write_bytes(TEXT.encode().replace(b'"mb1"', b'"mb\xff"'))),
                  ("not UTF-8", "0xff")),
    "UTF-16": (OnPath(lambda p: p.write_bytes(TEXT.encode("utf-16"))), ("not UTF-8",)),
    "deep arrays": (lambda t: t + "x = " + "[" * 5000 + "]" * 5000 + "\n", ("nested too deeply",)),
    "deep inline tables": (lambda t: "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n" + t, ("nested too deeply",)),
    "a folder": (OnPath(lambda p: p.mkdir()), ("is a folder",)),
    "too large": (lambda t: t + ("#" * 1000 + "\n") * 1100, ("too large", "MiB")),
    "empty": (lambda t: "", ("platform:", "missing")),
    "huge integer": (sub("gravity = 9.81", "gravity = " + "9" * 5000), ("not a usable TOML value",)),
    "missing file": (OnPath(lambda p: None), ("no such robot file",)),
    # --- cable counts the commands cannot handle ---
    "3 cables": (without_cables(3), ("cables:", "3 cables", "4 to 8")),
    "9 cables": (with_extra_cables(5), ("cables:", "9 cables", "4 to 8")),
    "204 cables": (with_extra_cables(200), ("cables:", "204 cables", "4 to 8")),
    "base without cables": (without_cables(0, 1), ("cables:", "carries no cable")),
    # --- physically meaningless geometry ---
    "exit below ground": (base(0, "lower = [0.35, 0.75]", "lower = [0.35, -0.75]"),
                          ("bases[0].exits.lower", "below the ground")),
    "cog below ground": (base(1, "cog = [0.0, 0.35]", "cog = [0.0, -0.35]"), ("bases[1].cog", "below the ground")),
    "cog on the support edge": (base(0, "cog = [0.0, 0.35]", "cog = [0.35, 0.35]"),
                                ("bases[0].cog", "strictly inside")),
    "cog outside support": (base(0, "cog = [0.0, 0.35]", "cog = [0.5, 0.35]"), ("bases[0].cog", "tips")),
    "contacts coincide": (base(0, "contacts = [[-0.35, 0.0], [0.35, 0.0]]", "contacts = [[0.1, 0.0], [0.1, 0.0]]"),
                          ("bases[0].contacts", "no support width")),
    "contact above ground": (base(1, "contacts = [[-0.35, 0.0], [0.35, 0.0]]", "contacts = [[-0.35, 0.0], [0.35, 0.2]]"),
                             ("bases[1].contacts[1]", "ground")),
    "every cable on one attachment": (then(*(cable(i, f'attachment = "{a}"', 'attachment = "lower_left"')
                                             for i, a in enumerate(["lower_left", "upper_left", "lower_right",
                                                                    "upper_right"]))),
                                      ("platform.attachments", "same point")),
    "attachments coincide": (sub("attachments = { lower_left = [-0.15, -0.10], upper_left = [-0.15, 0.10], "
                                 "lower_right = [0.15, -0.10], upper_right = [0.15, 0.10] }",
                                 "attachments = { lower_left = [0.0, 0.0], upper_left = [0.0, 0.0], "
                                 "lower_right = [0.0, 0.0], upper_right = [0.0, 0.0] }"),
                             ("platform.attachments", "moment")),
    "bases overlap at rho": (then(base(1, "rho = 1.1", "rho = 0.5"), base(1, "rho_min = 1.1", "rho_min = 0.5")),
                             ("bases:", "overlap")),
    "bases can overlap within bounds": (base(1, "rho_min = 1.1", "rho_min = 0.5"),
                                        ("bases[1].rho_min", "overlap within their bounds")),
    "inverted rho bounds": (base(1, "rho_min = 1.1", "rho_min = 4.5"), ("bases[1].rho_min", "rho_max")),
    "rho outside bounds": (base(1, "rho = 1.1", "rho = 5.0"), ("bases[1].rho", "outside")),
    "passive base with a speed": (base(0, "rho = 0.0", "rho = 0.0\nrho_dot_max = 0.1"), ("bases[0].role", "passive")),
    "two active bases that can overlap": (base(0, 'role = "passive"', 'role = "active"\nrho_min = -1.0\n'
                                                                      'rho_max = 0.5\nrho_dot_max = 0.1'),
                                          ("bases[0].rho_max", "overlap within their bounds")),
    "duplicate base names": (base(1, 'name = "mb2"', 'name = "mb1"'), ("bases[1].name", "duplicate")),
    "unknown base of a cable": (cable(2, 'base = "mb2"', 'base = "mb9"'), ("cables[2].base", "unknown base")),
    "unknown exit of a cable": (cable(0, 'exit = "upper"', 'exit = "top"'), ("cables[0].exit", "no exit")),
    "tau_min above tau_max": (cable(2, "tau_min = 0.0", "tau_min = 50.0"), ("cables[2].tau_min", "tau_max")),
    "zero inertia": (sub("inertia = 0.0108", "inertia = 0.0"), ("platform.inertia", "> 0")),
    # --- implausible magnitudes (unit slips) ---
    "exit in mm": (base(0, "upper = [0.35, 2.0]", "upper = [350.0, 2000.0]"), ("bases[0].exits.upper", "not mm")),
    "tau_max 1e300": (cable(0, "tau_max = 45.0", "tau_max = 1e300"), ("cables[0].tau_max", "plausible")),
    "base mass 1e300": (base(0, "mass = 150.0", "mass = 1e300"), ("bases[0].mass", "plausible")),
    "rho 1e9": (then(base(1, "rho = 1.1", "rho = 1e9"), base(1, "rho_max = 4.0", "rho_max = 2e9")),
                ("bases[1].rho", "from the origin")),
    "gravity 1e4": (sub("gravity = 9.81", "gravity = 1e4"), ("gravity:", "plausible")),
    # --- cable model and winches (issue 12): the physics of a winch that cannot be built ---
    "cable_model misspelt": (sub("gravity = 9.81", 'gravity = 9.81\ncable_model = "elastc"'),
                             ("cable_model:", "did you mean 'elastic'")),
    "cable_model a number": (sub("gravity = 9.81", "gravity = 9.81\ncable_model = 1"), ("cable_model:", "name")),
    "winch stiffness zero": (winch("axial_stiffness = 0.0"), ("winch.axial_stiffness", "> 0", "EA")),
    "cable winch stiffness negative": (cable(2, "speed_max = 2.0", "speed_max = 2.0\nwinch = { axial_stiffness = -1e5 }"),
                                       ("cables[2].winch.axial_stiffness", "> 0")),
    "cable winch drum radius zero": (cable(0, "speed_max = 2.0", "speed_max = 2.0\nwinch = { drum_radius = 0.0 }"),
                                     ("cables[0].winch.drum_radius", "a winch needs a drum")),
    "winch speed below the cable's": (winch("speed_max = 50.0"), ("winch.speed_max", "raise speed_max to >= 100")),
    "winch torque below tau_max": (winch("torque_max = 0.5"), ("winch.torque_max", "raise torque_max to >= 0.9")),
    "winch key misspelt": (winch("drum_radus = 0.02"), ("winch.drum_radus", "did you mean 'drum_radius'")),
    "winch value string": (winch('axial_stiffness = "1e5"'), ("winch.axial_stiffness", "number")),
    "winch = 3": (sub("gravity = 9.81", "gravity = 9.81\nwinch = 3"), ("winch:", "table")),
}


def _write(tmp_path: Path, make) -> Path:
    path = tmp_path / "robot.toml"
    if isinstance(make, OnPath):
        make.fn(path)
    else:
        path.write_text(make(TEXT))
    return path


def test_unmutated_file_runs(hostile, tmp_path):
    """The control: the shipped text written to a file gives a margin (exit 0)."""
    path = _write(tmp_path, lambda t: t)
    out = hostile(["margin", "--robot", path, *ARGS])
    assert out.rc == 0, out.err
    assert '"mu"' in out.out


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_robot_file_gives_one_line_naming_the_field(case, hostile, tmp_path):
    make, needles = CASES[case]
    path = _write(tmp_path, make)
    out = hostile(["margin", "--robot", path, *ARGS])
    out.assert_clean_error(str(path), *needles)
    assert out.out == ""
