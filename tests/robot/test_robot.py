"""Robot description: the default file loads; malformed files name the field and the fix."""

import copy

import numpy as np
import pytest
from support import default_dict

from mcdpr_sim.robot import RobotFileError, default_robot, load_robot, robot_from_dict


def test_default_robot_matches_design():
    r = default_robot()
    assert [c.name for c in r.cables] == ["c11", "c21", "c12", "c22"]
    assert r.active_base == 1 and r.bases[0].role == "passive"
    a = r.arrays
    np.testing.assert_allclose(a.exit_local, [[0.35, 2.0], [0.35, 0.75], [-0.35, 2.0], [-0.35, 0.75]])
    np.testing.assert_allclose(a.attach_local, [[-0.15, -0.1], [-0.15, 0.1], [0.15, -0.1], [0.15, 0.1]])
    np.testing.assert_allclose(a.base_mass, [150.0, 150.0])
    np.testing.assert_allclose(a.tau_max, 45.0)
    assert (r.bases[1].rho_min, r.bases[1].rho_max, r.bases[1].rho_dot_max) == (1.1, 4.0, 0.2)


def _mutate(fn):
    d = copy.deepcopy(default_dict())
    fn(d)
    return d


BAD = {
    "negative mass": (lambda d: d["bases"][0].update(mass=-5.0), "bases[0].mass"),
    "tau_min > tau_max": (lambda d: d["cables"][2].update(tau_min=50.0), "cables[2].tau_min"),
    "missing cable table": (lambda d: d.pop("cables"), "cables"),
    "base without cable": (lambda d: d.update(cables=d["cables"][:2]), "carries no cable"),
    "unknown base": (lambda d: d["cables"][1].update(base="mb9"), "cables[1].base"),
    "unknown exit": (lambda d: d["cables"][0].update(exit="top"), "cables[0].exit"),
    "unknown attachment": (lambda d: d["cables"][3].update(attachment="nose"), "cables[3].attachment"),
    "missing mass": (lambda d: d["bases"][1].pop("mass"), "bases[1].mass"),
    "string number": (lambda d: d["platform"].update(mass="1 kg"), "platform.mass"),
    "contact above ground": (lambda d: d["bases"][0].update(contacts=[[-0.35, 0.1], [0.35, 0.0]]), "contacts[0]"),
    "cog outside support": (lambda d: d["bases"][0].update(cog=[0.5, 0.35]), "bases[0].cog"),
    "rho outside bounds": (lambda d: d["bases"][1].update(rho=5.0), "bases[1].rho"),
    "inverted rho bounds": (lambda d: d["bases"][1].update(rho_min=4.5), "bases[1].rho_min"),
    "unknown role": (lambda d: d["bases"][1].update(role="driven"), "bases[1].role"),
    # Two active bases load (planners.two_bases); ranges that let them collide still do not.
    "two active bases that can overlap": (lambda d: d["bases"][0].update(role="active", rho_min=-1.0, rho_max=0.5,
                                                                          rho_dot_max=0.1), "bases[0].rho_max"),
    "overlapping bases": (lambda d: d["bases"][1].update(rho=0.5, rho_min=0.5), "overlap"),
    "duplicate cable": (lambda d: d["cables"][1].update(name="c11"), "cables[1].name"),
    "zero tau_max": (lambda d: d["cables"][0].update(tau_max=0.0), "cables[0].tau_max"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_robot_names_field(case):
    fn, field = BAD[case]
    with pytest.raises(RobotFileError) as exc:
        robot_from_dict(_mutate(fn))
    msg = str(exc.value)
    assert field in msg, msg
    assert ";" in msg  # problem; fix


def _rename(table: dict, old: str, new: str) -> None:
    table[new] = table.pop(old)


# Misspelled keys and wrong types: (mutation, field path named, suggestion in the message).
BAD_KEYS = {
    "platform.intertia": (lambda d: d["platform"].update(intertia=0.5), "platform.intertia", "'inertia'"),
    "gravty": (lambda d: d.update(gravty=1.62), "gravty", "'gravity'"),
    "platfrom table": (lambda d: _rename(d, "platform", "platfrom"), "platfrom", "'platform'"),
    "cable table": (lambda d: _rename(d, "cables", "cable"), "cable", "'cables'"),
    "bases[1].rho_dot_mx": (lambda d: _rename(d["bases"][1], "rho_dot_max", "rho_dot_mx"),
                            "bases[1].rho_dot_mx", "'rho_dot_max'"),
    "bases[0].cogg": (lambda d: d["bases"][0].update(cogg=[0.0, 0.3]), "bases[0].cogg", "'cog'"),
    "cables[2].tau_mx": (lambda d: d["cables"][2].update(tau_mx=10.0), "cables[2].tau_mx", "'tau_max'"),
    "cables[0].atachment": (lambda d: _rename(d["cables"][0], "attachment", "atachment"),
                            "cables[0].atachment", "'attachment'"),
    "bases = [1, 2]": (lambda d: d.update(bases=[1, 2]), "bases[0]", "[[bases]] table"),
    "cables = strings": (lambda d: d.update(cables=["c11", "c21", "c12", "c22"]), "cables[0]", "[[cables]] table"),
    "platform = [1]": (lambda d: d.update(platform=[1.0]), "platform", "[platform] table"),
    "base = ['mb2']": (lambda d: d["cables"][2].update(base=["mb2"]), "cables[2].base", 'base = "..."'),
    "exit = 1": (lambda d: d["cables"][1].update(exit=1), "cables[1].exit", 'exit = "..."'),
    "role = ['active']": (lambda d: d["bases"][1].update(role=["active"]), "bases[1].role", 'role = "..."'),
}


@pytest.mark.parametrize("case", sorted(BAD_KEYS))
def test_unknown_keys_and_wrong_types_name_key_and_fix(case):
    fn, field, suggestion = BAD_KEYS[case]
    with pytest.raises(RobotFileError) as exc:
        robot_from_dict(_mutate(fn))
    msg = str(exc.value)
    assert msg.startswith(f"{field}: "), msg
    assert suggestion in msg, msg
    assert "\n" not in msg


def test_shipped_robots_load():
    from mcdpr_sim.robot import resolve_robot, shipped_robot_names

    for name in shipped_robot_names():
        assert resolve_robot(name).name == name


def test_bad_file_paths(tmp_path):
    with pytest.raises(RobotFileError, match="no such robot file"):
        load_robot(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(RobotFileError, match="not valid TOML"):
        load_robot(bad)


def test_arrays_are_read_only():
    a = default_robot().arrays
    with pytest.raises(ValueError):
        a.tau_max[0] = 1.0


def test_resolve_robot_by_name_from_any_directory(monkeypatch):
    """A shipped name resolves wherever the user stands, even in models/ (which has a folder
    of that name); an unknown name lists the shipped robots."""
    from mcdpr_sim.robot import MODELS_DIR, RobotFileError, resolve_robot, shipped_robot_names

    monkeypatch.chdir(MODELS_DIR)
    assert resolve_robot("planar_fastkit").name == "planar_fastkit"
    with pytest.raises(RobotFileError, match="unknown robot 'nope'; give a .toml path or one of: asymmetric"):
        resolve_robot("nope")
    assert {"planar_fastkit", "light_bases", "tension_floor", "asymmetric"} <= set(shipped_robot_names())


# --- hostile-input fixes: the loader names the field; the commands' limits are explicit ---

GEOMETRY = {
    "exit below ground": (lambda d: d["bases"][1]["exits"].update(lower=[-0.35, -0.1]), "bases[1].exits.lower"),
    "cog below ground": (lambda d: d["bases"][0].update(cog=[0.0, -0.01]), "bases[0].cog"),
    "cog on the support edge": (lambda d: d["bases"][0].update(cog=[-0.35, 0.35]), "bases[0].cog"),
    "every cable on one point": (lambda d: [c.update(attachment="lower_left") for c in d["cables"]],
                                 "platform.attachments"),
    "bases can meet within bounds": (lambda d: d["bases"][1].update(rho_min=0.6), "bases[1].rho_min"),
    "coordinate in mm": (lambda d: d["platform"]["attachments"].update(lower_left=[-150.0, -1100.0]),
                         "platform.attachments.lower_left"),
    "tension 1e300": (lambda d: d["cables"][1].update(tau_max=1e300), "cables[1].tau_max"),
    "robot name not a string": (lambda d: d.update(name=["x"]), "name"),
    "base name with a newline": (lambda d: d["bases"][0].update(name="mb\n1"), "bases[0].name"),
    "bases a table": (lambda d: d.update(bases={"name": "mb1"}), "bases"),
}


@pytest.mark.parametrize("case", sorted(GEOMETRY))
def test_meaningless_geometry_and_values_are_refused(case):
    fn, field = GEOMETRY[case]
    with pytest.raises(RobotFileError) as exc:
        robot_from_dict(_mutate(fn))
    msg = str(exc.value)
    assert msg.startswith(f"{field}: "), msg
    assert "\n" not in msg


def _five_cables(d):
    extra = dict(d["cables"][3], name="c5", attachment="lower_right")
    d["cables"].append(extra)


def test_cable_counts_load_within_the_supported_range(tmp_path):
    """robot_from_dict and load_robot(supported=False) keep any count (the generic projection
    handles it); load_robot takes 4 to 8 cables (the analysis, the simulator, the planner), the two-base
    planner exactly 4."""
    from support import DEFAULT_FILE

    from mcdpr_sim.robot.description import require_supported

    d = _mutate(_five_cables)
    r = robot_from_dict(d)
    assert r.n_cables == 5
    assert require_supported(r) is r
    with pytest.raises(RobotFileError, match=r"^cables: robot 'planar_fastkit' has 5 cables but the two-base "
                                             r"planner handles exactly 4"):
        require_supported(r, "the two-base planner", (4, 4))
    extra = "".join(f'\n[[cables]]\nname = "c{k}"\nbase = "mb2"\nexit = "upper"\nattachment = "lower_right"\n'
                    f"tau_min = 0.0\ntau_max = 45.0\nspeed_max = 2.0\n" for k in range(5, 10))
    f = tmp_path / "nine.toml"
    f.write_text(DEFAULT_FILE.read_text() + extra)
    assert load_robot(f, supported=False).n_cables == 9
    with pytest.raises(RobotFileError, match=rf"^{f}: cables: .*9 cables but mcdpr handles 4 to 8"):
        load_robot(f)
    assert require_supported(default_robot()) is not None


def test_three_bases_keep_loading():
    """The margins handle any number of bases (only the cable count is limited)."""
    d = default_dict()
    b3 = copy.deepcopy(d["bases"][0])
    b3.update(name="mb3", rho=6.0, exits={"upper": [-0.35, 2.0], "lower": [-0.35, 0.75]})
    d["bases"].append(b3)
    d["cables"][3]["base"] = "mb3"
    r = robot_from_dict(d)
    assert r.n_bases == 3 and r.n_cables == 4


@pytest.mark.parametrize("content, match", [
    (b'name = "\xff"\n', r"not UTF-8 text \(byte 0xff at offset 8\)"),
    (b"x = " + b"[" * 5000 + b"]" * 5000, "nested too deeply"),
    (b"x = " + b"7" * 5000, "not a usable TOML value"),
    (b"# " + b"x" * (1 << 20), "too large for a robot file"),
])
def test_unreadable_robot_files_name_the_file(tmp_path, content, match):
    f = tmp_path / "r.toml"
    f.write_bytes(content)
    with pytest.raises(RobotFileError, match=match) as exc:
        load_robot(f)
    assert str(exc.value).startswith(f"{f}: ") and "\n" not in str(exc.value)


def test_a_folder_is_not_a_robot_file(tmp_path):
    from mcdpr_sim.robot import resolve_robot

    (tmp_path / "r.toml").mkdir()
    with pytest.raises(RobotFileError, match="is a folder, not a robot file"):
        load_robot(tmp_path / "r.toml")
    with pytest.raises(RobotFileError, match="is a folder"):
        resolve_robot(tmp_path)


def test_messages_stay_on_one_line_for_odd_keys_and_long_values():
    d = default_dict()
    d["platform"]["a\nb"] = 1
    with pytest.raises(RobotFileError) as exc:
        robot_from_dict(d)
    assert "\n" not in str(exc.value) and "unknown key" in str(exc.value)
    d = default_dict()
    d["platform"]["mass"] = [[[[list(range(1000))]]]]
    with pytest.raises(RobotFileError) as exc:
        robot_from_dict(d)
    assert len(str(exc.value)) < 200


# --- cable model and winches (issue 12) ---


def test_winch_tables_merge_per_cable_and_resolve_against_the_cable():
    """The [winch] table applies to every cable, a cable's own winch keys override it; the limits
    left out follow the cable (tau_max r, speed_max / r); neither changes the plan fingerprint."""
    from planners.export import robot_fingerprint

    d = default_dict()
    d["cable_model"] = "elastic"
    d["winch"] = {"drum_radius": 0.025, "axial_stiffness": 2e5}
    d["cables"][2]["winch"] = {"torque_margin": 1.5, "drum_radius": 0.03}
    robot = robot_from_dict(d)
    assert robot.cable_model == "elastic" and len(robot.winches) == 4
    p = robot.winch_params()
    assert [w.drum_radius for w in p] == [0.025, 0.025, 0.03, 0.025]
    assert all(w.axial_stiffness == 2e5 for w in p)
    assert p[0].torque_max == pytest.approx(45.0 * 0.025) and p[0].speed_max == pytest.approx(2.0 / 0.025)
    assert p[2].torque_max == pytest.approx(45.0 * 0.03 * 1.5)
    assert robot_fingerprint(robot) == robot_fingerprint(default_robot())
    assert default_robot().cable_model == "ideal" and default_robot().winches == ()
