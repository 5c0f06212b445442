"""Hostile robot files for friction-held bases (issue 13): each case mutates the shipped
``planar_fastkit_friction`` file (mu_f 0.5, accel_max 0.5 m/s^2, drive_force_max 300 N) and runs
``mcdpr margin``; each must end with exit 2 and one stderr line naming the file and the field."""

from __future__ import annotations

import pytest
from test_robot_files import base, cable

from mcdpr_sim.robot import ROBOTS_DIR

TEXT = (ROBOTS_DIR / "planar_fastkit_friction.toml").read_text()
ARGS = ["--rho", "0,2", "--pose", "1,1,0"]
MU = "friction = 0.5            # mu_f of the feet (all feet summed: no slip while |H| <= mu_f N)"

CASES = {
    "friction negative": (base(0, MU, "friction = -0.5"), ("bases[0].friction", "> 0")),
    "friction zero": (base(0, MU, "friction = 0.0"), ("bases[0].friction", "> 0")),
    "friction a string": (base(1, "friction = 0.5", 'friction = "0.5"'), ("bases[1].friction", "number")),
    "friction nan": (base(1, "friction = 0.5", "friction = nan"), ("bases[1].friction", "finite")),
    "friction implausible": (base(0, MU, "friction = 50.0"), ("bases[0].friction", "plausible")),
    "accel_max zero": (base(1, "accel_max = 0.5", "accel_max = 0.0"), ("bases[1].accel_max", "> 0")),
    "accel_max negative": (base(1, "accel_max = 0.5", "accel_max = -0.5"), ("bases[1].accel_max", "> 0")),
    "accel_max beyond traction": (base(1, "accel_max = 0.5", "accel_max = 6.0"),
                                  ("bases[1].accel_max", "more traction than mu_f g")),
    "drive_force_max zero": (base(1, "drive_force_max = 300.0", "drive_force_max = 0.0"),
                             ("bases[1].drive_force_max", "> 0")),
    "drive_force_max negative": (base(1, "drive_force_max = 300.0", "drive_force_max = -300.0"),
                                 ("bases[1].drive_force_max", "> 0")),
    "accel_max on a passive base": (base(0, MU, MU + "\naccel_max = 0.5"), ("bases[0].accel_max", "passive")),
    "friction cannot hold the minimum tensions": (
        lambda t: cable(1, "tau_min = 0.0", "tau_min = 40.0")(cable(0, "tau_min = 0.0", "tau_min = 40.0")(
            base(0, "mass = 150.0", "mass = 10.0")(t))), ("bases[0].friction", "cannot hold")),
}


def test_unmutated_friction_file_runs(hostile, tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(TEXT)
    out = hostile(["margin", "--robot", path, *ARGS])
    assert out.rc == 0, out.err


@pytest.mark.parametrize("case", sorted(CASES))
def test_hostile_friction_file_gives_one_line_naming_the_field(case, hostile, tmp_path):
    make, needles = CASES[case]
    path = tmp_path / "robot.toml"
    path.write_text(make(TEXT))
    out = hostile(["margin", "--robot", path, *ARGS])
    out.assert_clean_error(str(path), *needles)
    assert out.out == ""
